"""Kinematic calibration by nonlinear least squares: measurements -> error parameters -> robot.

Pipeline of :func:`calibrate`:

1. check the measurements against the model (columns, NaN, joint limits, units);
2. register the nominal robot to the data: a rigid fit of base and tool (Kabsch alternated with a
   linear solve for the tool point), then a least-squares fit of the base and tool parameters
   alone; its residuals are the "before" errors;
3. remove the parameters the data cannot identify (:mod:`.identifiability`);
4. solve for the identifiable parameters with scipy.optimize.least_squares (trust region
   reflective, analytic Jacobian, optional bounds). A robust loss (default cauchy; huber,
   soft_l1, arctan) is applied after a plain fit, with the loss scale f_scale = 2 sigma, sigma
   the residual scale from the median absolute residual, re-estimated until it settles.
   Measurements whose leave-one-out residual is beyond the 99.999 % level of sigma^2 chi2(d) are
   outliers; they are left out of a final plain least-squares fit, repeated until the set of
   outliers settles (on clean data nothing is flagged and the result equals the plain fit);
5. model selection on the measurements of that fit (:mod:`.selection`): nested error models in
   excitation order scored by K-fold cross-validation; the chosen one is refitted;
6. standard deviations from the Jacobian at the solution and the residual variance (with a
   robust loss kept to the end: the loss's weights), and parameter correlations.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import least_squares
from scipy.stats import chi2

from .._files import atomic_write_text
from ..errors import DataError
from ..model.model import Model
from ..model.spatial import transform
from .error_models import ErrorModel, Kinematics, chain_path
from .error_models import error_model as _make_error_model
from .identifiability import Identifiability, analyse
from .measurements import Measurements, check_measurements, check_units, residuals
from .plausibility import MAX_NOMINAL_ERROR, CalibrationDataError, check_distinct_poses, check_nominal_fit
from .report import CalibrationReport, PoseErrors, pose_errors
from .selection import ModelSelection, check_rule, excitation_order, select_model

Array = np.ndarray

LOSSES = ("linear", "huber", "soft_l1", "cauchy", "arctan")
"""The robust losses calibrate accepts (scipy.optimize.least_squares' names; default cauchy)."""
MAX_OUTLIER_FRACTION = 0.25  # more outliers than this share of the measurements: the data are refused


# ---------------------------------------------------------------------- registration
def kabsch(P: Array, Y: Array, weights: Array | None = None) -> tuple[Array, Array]:
    """Rotation R and translation b minimising sum w |R P_k + b - Y_k|^2 (P, Y: (N, 3))."""
    w = np.ones(len(P)) if weights is None else np.asarray(weights, dtype=float)
    w = w / w.sum()
    cp, cy = w @ P, w @ Y
    H = ((P - cp) * w[:, None]).T @ (Y - cy)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return R, cy - R @ cp


def _project_rotation(M: Array) -> Array:
    U, _, Vt = np.linalg.svd(M)
    return U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt


def initial_registration(em: ErrorModel, m: Measurements, base_guess: Array | None = None,
                         tool_guess: Array | None = None, iterations: int = 50) -> tuple[Array, Array]:
    """First estimates (base 4x4, tool 4x4) of the nominal robot's registration to the data.

    Unknown base and tool point are found by alternating a rigid (Kabsch) fit of the base with a
    linear least-squares solve for the tool point (and, given the base rotation, the base
    translation); for pose data the tool rotation is the projected mean of the link-to-target
    rotations.
    """
    L = em.with_reference(np.eye(4), np.eye(4)).predict(np.zeros(em.n), m.q)  # world -> link frame
    LR, Lp = L[:, :3, :3], L[:, :3, 3]
    Y = m.position
    B = np.eye(4) if base_guess is None else np.array(base_guess, dtype=float)
    T = np.eye(4) if tool_guess is None else np.array(tool_guess, dtype=float)
    if T.shape == (3,):
        T = transform(p=T)
    n = len(m)
    w = m.weight
    sw = np.repeat(np.sqrt(w), 3)  # per-coordinate square-root weights of the stacked positions
    for _ in range(iterations if (base_guess is None or tool_guess is None) else 0):
        t_old, B_old = T[:3, 3].copy(), B.copy()
        if base_guess is None:
            R, b = kabsch(LR @ T[:3, 3] + Lp, Y, w)
            B = np.eye(4)
            B[:3, :3], B[:3, 3] = R, b
        if tool_guess is None:
            RB = B[:3, :3]
            A = RB @ LR  # (N, 3, 3)
            rhs = Y - Lp @ RB.T
            if base_guess is None:  # unknowns: tool point t and base translation b
                M = np.concatenate([A, np.broadcast_to(np.eye(3), (n, 3, 3))], axis=2).reshape(-1, 6)
                sol = np.linalg.lstsq(M * sw[:, None], rhs.reshape(-1) * sw, rcond=None)[0]
                T[:3, 3], B[:3, 3] = sol[:3], sol[3:]
            else:
                rhs = rhs - B[:3, 3]
                sol = np.linalg.lstsq(A.reshape(-1, 3) * sw[:, None], rhs.reshape(-1) * sw, rcond=None)[0]
                T[:3, 3] = sol
        if np.abs(T[:3, 3] - t_old).max() < 1e-12 and np.abs(B - B_old).max() < 1e-12:
            break
    if m.orientation is not None and (tool_guess is None or np.asarray(tool_guess).shape == (3,)):
        Rk = np.swapaxes(B[:3, :3] @ LR, 1, 2) @ m.orientation  # link -> target rotation per measurement
        T[:3, :3] = _project_rotation(np.einsum("k,kij->ij", w, Rk))
    return B, T


# ---------------------------------------------------------------------- least squares
def _robust_weights(loss: str, r: Array, f_scale: float | None) -> Array:
    """IRLS weights rho'(z) of the residuals r at z = (r / f_scale)^2 (ones for least squares)."""
    if loss == "linear":
        return np.ones_like(r)
    z = (r / f_scale) ** 2
    if loss == "huber":
        return np.where(z <= 1.0, 1.0, 1.0 / np.sqrt(np.maximum(z, 1e-300)))
    if loss == "soft_l1":
        return 1.0 / np.sqrt(1.0 + z)
    if loss == "cauchy":
        return 1.0 / (1.0 + z)
    if loss == "arctan":
        return 1.0 / (1.0 + z**2)
    raise DataError(f"loss must be one of {', '.join(LOSSES)}, got {loss!r}")


SIGMA_FLOOR = 1e-9  # m: residual scale below which data count as noiseless


def _mad_sigma(r: Array) -> float:
    """Residual scale from the median absolute residual (robust to outliers)."""
    return float(1.4826 * np.median(np.abs(r)))


BLOCK_FLOOR = 1e-3  # a block's robust scale is floored at this fraction of the other block's


def _block_scales(res: Array) -> Array:
    """Robust scales (d,) per residual coordinate of res (N, d): the position block's (first 3) and,
    for pose data, the orientation block's; each floored at SIGMA_FLOOR and at BLOCK_FLOOR times
    the larger, so that near-noiseless orientations (noise of 1 urad against a weight of 1 m/rad)
    do not make every position residual look like an outlier."""
    blocks = [slice(0, 3)] + ([slice(3, res.shape[1])] if res.shape[1] > 3 else [])
    s = np.array([max(_mad_sigma(res[:, b]), SIGMA_FLOOR) for b in blocks])
    s = np.maximum(s, BLOCK_FLOOR * s.max())
    return np.concatenate([np.full(b.stop - b.start, v) for b, v in zip(blocks, s)])


def _robust_sigma(r: Array, d: int) -> float:
    """The residual scale for the robust loss from stacked residuals r (N d,): the larger block scale."""
    return float(_block_scales(r.reshape(-1, d)).max())


def _outliers(res: Array, J: Array, used: Array | None = None, level: float = 1e-5) -> tuple[Array, float]:
    """(outlier measurements, noise sigma) from residuals res (N, d) of a fit to the measurements
    `used` (mask, default all) and the Jacobian J (N d, k) of all of them.

    With M = J_used^T J_used, a residual block r_k has covariance sigma^2 (I - J_k M^-1 J_k^T) when
    measurement k was in the fit and sigma^2 (I + J_k M^-1 J_k^T) when it was not (a prediction),
    so the test is r_k^T A_k^-1 r_k / sigma^2 > the 1 - level quantile of chi2(d), the same
    statistic either way (leave-one-out). sigma comes in two stages: from the median absolute
    leverage-corrected residual of the fitted measurements (robust), then, leaving out the gross
    outliers that estimate reveals (level 1e-8), from the mean statistic of the others.
    """
    n, d = res.shape
    used = np.ones(n, dtype=bool) if used is None else np.asarray(used, dtype=bool)
    # each block (position, orientation) brought to the position block's noise scale
    balance = _block_scales(res[used])
    balance = balance[0] / balance
    res = res * balance
    Jb = J.reshape(n, d, -1) * balance[None, :, None]
    Ju = Jb[used].reshape(-1, Jb.shape[2])
    U, s, Vt = np.linalg.svd(Ju, full_matrices=False)
    L = Jb @ (Vt.T / s)  # J_k M^-1/2
    H = L @ np.swapaxes(L, 1, 2)
    sign = np.where(used, -1.0, 1.0)[:, None, None]
    A = np.eye(d) + sign * H + 1e-9 * np.eye(d)
    diag = np.clip(np.diagonal(A, axis1=1, axis2=2), 1e-6, None)
    sigma = max(_mad_sigma((res / np.sqrt(diag))[used]), SIGMA_FLOOR)
    q = np.einsum("ki,ki->k", res, np.linalg.solve(A, res[..., None])[..., 0])  # ~ sigma^2 chi2(d)
    rest = used & (q <= chi2.ppf(1.0 - 1e-8, d) * sigma**2)
    if rest.any():
        sigma = max(float(np.sqrt(np.mean(q[rest]) / d)), SIGMA_FLOOR)
    return np.flatnonzero(q > chi2.ppf(1.0 - level, d) * sigma**2), sigma


class _Problem:
    """Residual and Jacobian of the measurements over the parameters `sel` (others held at p0)."""

    def __init__(self, em: ErrorModel, m: Measurements, p0: Array, sel: Array, orientation_weight: float):
        self.em, self.m, self.p0, self.sel, self.ow = em, m, np.asarray(p0, float), np.asarray(sel), orientation_weight
        self._cache = (None, None, None)

    def full(self, x: Array) -> Array:
        p = self.p0.copy()
        p[self.sel] = x
        return p

    def _eval(self, x):
        key = x.tobytes()
        if self._cache[0] != key:
            E, dx, dphi = self.em.jacobian(self.full(x), self.m.q)
            r, J = residuals(self.m, E, self.ow, dx[:, :, self.sel], dphi[:, :, self.sel])
            self._cache = (key, r.reshape(-1), J.reshape(r.size, len(self.sel)))
        return self._cache[1], self._cache[2]

    def fun(self, x: ArrayLike):
        return self._eval(x)[0]

    def jac(self, x: ArrayLike):
        return self._eval(x)[1]

    def solve(self, x0: ArrayLike, loss: str = "linear", f_scale: float = 1.0,
              bounds: tuple[ArrayLike, ArrayLike] = (-np.inf, np.inf), x_scale: ArrayLike = 1.0, max_nfev: int = 200,
              tol: float = 1e-12):
        """least_squares from x0, solved for the step from x0: TRF's first trust radius is |x0 / x_scale|,
        which for a start a hair from zero (a registration correction of 1e-15) would stall it at x0."""
        x0 = np.asarray(x0, dtype=float)
        lo, hi = (np.broadcast_to(np.asarray(b, dtype=float), x0.shape) - x0 for b in bounds)
        sol = least_squares(lambda d: self.fun(x0 + d), np.zeros_like(x0), jac=lambda d: self.jac(x0 + d),
                            bounds=(lo, hi), method="trf", loss=loss, f_scale=f_scale, x_scale=x_scale,
                            ftol=tol, xtol=tol, gtol=tol, max_nfev=max_nfev)
        sol.x = x0 + sol.x
        return sol


def _bounds(em: ErrorModel, sel: Array, bounds) -> tuple[Array, Array]:
    lo, hi = np.full(len(sel), -np.inf), np.full(len(sel), np.inf)
    pos = {j: k for k, j in enumerate(sel)}
    for pattern, (a, b) in (bounds or {}).items():
        if not a < b:
            raise DataError(f"bounds of {pattern!r}: lower {a} must be below upper {b}")
        for j in em.select(pattern):
            if j in pos:
                lo[pos[j]], hi[pos[j]] = float(a), float(b)
    return lo, hi


# ---------------------------------------------------------------------- result
@dataclass(frozen=True)
class CalibrationResult:
    """The estimated errors, their uncertainty, the residuals before and after, and the robot.

    parameters: full vector over error_model.names (m, rad); estimated: mask of the parameters
    solved for; std: standard deviations (NaN where not estimated); covariance over the estimated
    ones (in error_model order); registration: the parameters of the base/tool-only fit.
    """

    error_model: ErrorModel
    measurements: Measurements
    parameters: Array
    std: Array
    estimated: Array
    covariance: Array
    identifiability: Identifiability
    fixed: tuple[str, ...]
    registration: Array
    residuals_before: Array  # (N, d) weighted residuals of the registered nominal robot
    residuals_after: Array  # (N, d) at the solution
    convergence: dict
    loss: str = "linear"
    f_scale: float | None = None
    sigma: float = float("nan")  # residual scale (m) of the final fit
    outliers: tuple[int, ...] = ()
    orientation_weight: float = 1.0
    outliers_removed: bool = False  # the outliers were left out of the final fit
    selection: ModelSelection | None = None  # how many parameters were kept and why (None: all)
    notes: tuple[str, ...] = ()  # notes on the data (readings slightly beyond joint limits)
    ignored_joints: tuple[str, ...] = ()  # joints off the chain to the frame (not calibrated)

    # ------------------------------------------------------------------ robots
    @property
    def measure(self) -> str:
        return self.error_model.measure

    @property
    def frame(self) -> str:
        return self.error_model.frame

    @property
    def correlations(self) -> tuple[tuple[str, str, float], ...]:
        """Parameter pairs correlated above 0.9 (see Identifiability)."""
        return self.identifiability.correlations

    def kinematics(self) -> Kinematics:
        """The calibrated robot, base (device -> robot base) and tool (link -> target)."""
        return self.error_model.apply(self.parameters)

    def nominal_kinematics(self) -> Kinematics:
        """The nominal robot with the base and tool of the registration-only fit ("before")."""
        return self.error_model.apply(self.registration)

    def calibrated_model(self) -> Model:
        """The corrected robot: errors and joint offsets folded into the joint placements."""
        return self.kinematics().model

    @property
    def base(self) -> Array:
        return self.kinematics().base

    @property
    def tool(self) -> Array:
        return self.kinematics().tool

    def value(self, name: str) -> float:
        """Estimated value of parameter `name` (m or rad); ModelError for an unknown name."""
        return float(self.parameters[self.error_model.index(name)])

    def stdev(self, name: str) -> float:
        """Standard deviation of parameter `name` (m or rad); ModelError for an unknown name."""
        return float(self.std[self.error_model.index(name)])

    # ------------------------------------------------------------------ errors
    def _errors(self, p: Array) -> PoseErrors:
        return pose_errors(self.error_model.predict(p, self.measurements.q), self.measurements)

    @cached_property
    def errors_before(self) -> PoseErrors:
        """Per-measurement errors of the registered nominal robot (unweighted)."""
        return self._errors(self.registration)

    @cached_property
    def errors_after(self) -> PoseErrors:
        """Per-measurement errors of the calibrated robot (unweighted)."""
        return self._errors(self.parameters)

    @property
    def inliers(self) -> Array:
        """Mask of the measurements used in the final fit."""
        mask = np.ones(len(self.measurements), dtype=bool)
        if self.outliers_removed:
            mask[list(self.outliers)] = False
        return mask

    def residual_stats(self) -> dict:
        """Residual statistics before/after over the measurements of the final fit (m, rad)."""
        keep = self.inliers
        sub = lambda e: PoseErrors(e.position[keep], None if e.orientation is None else e.orientation[keep])  # noqa: E731
        return {"before": sub(self.errors_before).stats(), "after": sub(self.errors_after).stats()}

    # ------------------------------------------------------------------ output
    def parameter_table(self) -> list[dict]:
        """The estimated parameters: [{name, value, std, unit}] (m or rad)."""
        em = self.error_model
        return [{"name": em.names[j], "value": float(self.parameters[j]), "std": float(self.std[j]),
                 "unit": em.units[j]} for j in np.flatnonzero(self.estimated)]

    def summary(self) -> str:
        """The calibration in words and tables: data, parameters kept and removed, solver, errors before and after."""
        from ..info import table

        em = self.error_model
        st = self.residual_stats()
        b, a = st["before"], st["after"]
        c = self.convergence
        out = [f"kinematic calibration of {em.model.name!r} ({em.kind} error model) from {len(self.measurements)} "
               f"{self.measure} measurements of frame {self.frame!r}",
               f"{int(self.estimated.sum())} parameters estimated, {len(self.identifiability.removed)} removed as "
               f"unidentifiable, {len(self.fixed)} fixed; loss {self.loss}"
               + (f" (f_scale {1e3 * self.f_scale:.4g} mm)" if self.f_scale else ""),
               f"solver: {c['message']} ({c['nfev']} evaluations, cost {c['cost']:.4g}); "
               f"condition number of the scaled Jacobian {self.identifiability.condition_number:.4g}",
               f"residual RMS position {1e3 * b['rms_position_m']:.4f} mm before -> {1e3 * a['rms_position_m']:.4f} mm "
               f"after (max {1e3 * b['max_position_m']:.4f} -> {1e3 * a['max_position_m']:.4f} mm)"]
        if "rms_orientation_rad" in a:
            out.append(f"residual RMS orientation {1e3 * b['rms_orientation_rad']:.4f} mrad before -> "
                       f"{1e3 * a['rms_orientation_rad']:.4f} mrad after")
        if self.outliers:
            err = self.errors_after.position
            out.append(f"{len(self.outliers)} outlier measurement(s)"
                       + (" left out of the final fit: " if self.outliers_removed else " (kept in the fit): ")
                       + ", ".join(f"{self.measurements.labels[k]} ({1e3 * err[k]:.3f} mm)" for k in self.outliers[:10])
                       + (" ..." if len(self.outliers) > 10 else ""))
        rows = []
        for d in self.parameter_table():
            k = 1e3
            unit = "mm" if d["unit"] == "m" else "mrad"
            rows.append([d["name"], f"{k * d['value']:+.4f}", f"{k * d['std']:.4f}", unit])
        out.append(table(["parameter", "estimate", "std", "unit"], rows, align="lrrl"))
        ident = self.identifiability
        if ident.removed:
            out.append(table(["removed", "why"], [[r.name, r.reason] for r in ident.removed], align="ll"))
        if ident.correlations:
            out.append("correlations above 0.9: " + "; ".join(f"{x} ~ {y} {r:+.3f}" for x, y, r in ident.correlations))
        if self.selection is not None:
            out.append(self.selection.explanation())
            if self.selection.dropped:
                out.append("left at nominal by model selection: " + ", ".join(self.selection.dropped))
        out += self._data_notes()
        return "\n".join(out)

    def _data_notes(self) -> list[str]:
        out = [f"note: {n}" for n in self.notes]
        if self.ignored_joints:
            out.append(f"joints off the chain to {self.frame!r} ignored (they do not move it, not calibrated): "
                       + ", ".join(self.ignored_joints))
        return out

    def to_dict(self) -> dict:
        """Everything calibration.json holds: conventions, base and tool, parameters with std, errors, selection."""
        em = self.error_model
        k = self.kinematics()
        tool = k.tool.copy()
        if self.measure == "position":
            tool[:3, :3] = np.eye(3)
        d = {
            "robot": em.model.name,
            "frame": self.frame,
            "measure": self.measure,
            "error_model": em.kind,
            "length_scale_m": em.length_scale,
            "orientation_weight_m_per_rad": self.orientation_weight,
            "conventions": {
                "base": "pose of the robot base (the model's world frame) in the measuring device's frame: "
                        "x_device = base @ x_base",
                "tool": "pose of the measured target in the frame 'frame' (translation only for position data)",
                "target": "x_device = base @ frame_pose(model.urdf, q, frame) @ tool",
                "parameters": "corrections in m and rad to the nominal robot and to base_reference / "
                              "tool_reference; joint offsets are added to the joint readings",
            },
            "base": k.base.tolist(),
            "tool": tool.tolist(),
            "base_reference": em.base_reference.tolist(),
            "tool_reference": em.tool_reference.tolist(),
            "parameters": self.parameter_table(),
            "unidentifiable": [r.to_dict() for r in self.identifiability.removed],
            "fixed": list(self.fixed),
            "condition_number": self.identifiability.condition_number,
            "correlations": [{"a": a, "b": b, "r": r} for a, b, r in self.identifiability.correlations],
            "residuals": self.residual_stats(),
            "convergence": self.convergence,
            "loss": self.loss,
            "f_scale_m": self.f_scale,
            "sigma_m": self.sigma,
            "outliers": [{"index": int(i), "label": self.measurements.labels[i],
                          "position_error_m": float(self.errors_after.position[i])} for i in self.outliers],
            "outliers_removed": self.outliers_removed,
            "measurements": {"n": len(self.measurements), "source": self.measurements.source},
            "model_selection": None if self.selection is None else self.selection.to_dict(),
            "ignored_joints": list(self.ignored_joints),
            "notes": list(self.notes),
        }
        table = em.dh_table(self.parameters)
        if table is not None:
            d["dh_convention"] = em.dh[0]
            d["dh_table"] = table
        return d

    def write_json(self, path: str | os.PathLike, validation: CalibrationReport | None = None) -> Path:
        """calibration.json (atomic), with the held-out `validation` report when given."""
        d = self.to_dict()
        if validation is not None:
            d["validation"] = validation.to_dict()
        return atomic_write_text(path, json.dumps(_jsonable(d), indent=2, allow_nan=False) + "\n")

    def write(self, out_dir: str | os.PathLike, validation: CalibrationReport | None = None) -> list[Path]:
        """out_dir/model.urdf (the calibrated robot), calibration.json, report.md, residuals.png,
        selection.png (with model selection) and, with a held-out `validation` report,
        validation.png (the report also goes into the JSON and report.md)."""
        from ..identification.output import staged_output
        from .report import report_markdown, write_residual_plot

        out = Path(out_dir)
        with staged_output(out) as stage:
            self.calibrated_model().to_urdf(stage / "model.urdf")
            names = ["model.urdf", self.write_json(stage / "calibration.json", validation).name,
                     write_residual_plot(stage / "residuals.png", self).name]
            if self.selection is not None:
                names.append(self.selection.plot(stage / "selection.png").name)
            if validation is not None:
                names.append(validation.plot(stage / "validation.png").name)
            names.append(atomic_write_text(stage / "report.md", report_markdown(self, validation)).name)
        return [out / n for n in names]


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


# ---------------------------------------------------------------------- calibrate
def calibrate(model: Model, measurements: Measurements, error_model: str | ErrorModel = "auto", *,
              frame: str | None = None, fixed: str | Sequence[str] = (), free: str | Sequence[str] = (),
              bounds: dict | None = None, initial: dict | None = None,
              base_guess: Array | None = None, tool_guess: Array | None = None, loss: str = "cauchy",
              f_scale: float | None = None, orientation_weight: float = 1.0, length_scale: float | None = None,
              rank_tolerance: float = 1e-7, max_evaluations: int = 200, unit_check: bool = True,
              reject_outliers: bool = True, selection: str = "cv", folds: int = 5, seed: int = 0,
              limit_tolerance: float | None = None, max_nominal_error: float = MAX_NOMINAL_ERROR,
              plausibility: bool = True) -> CalibrationResult:
    """Calibrate `model` from `measurements` (position or pose, see :mod:`.measurements`).

    error_model: "joint", "dh", "auto" (see :func:`robodyn.calibration.error_model`) or an ErrorModel.
    frame: the link carrying the target (default: measurements.frame, else the chain's last link).
    fixed / free: parameter names or glob patterns to fix at their initial value / to free.
    bounds: {name or pattern: (lower, upper)} in m or rad. initial: {name: value} starting values.
    base_guess (4x4, device -> robot base) and tool_guess (4x4 or a point in the link frame): known
    approximate set-up; by default both are found from the data. loss: "linear" or a robust loss
    (huber, soft_l1, cauchy, arctan) with scale f_scale (m; default 2 sigma, estimated); with
    reject_outliers the measurements the robust fit flags as outliers are left out of a final
    least-squares fit (on clean data nothing is flagged and the result is the plain fit).
    orientation_weight (m/rad): weight of orientation residuals (position noise / orientation noise).
    selection: how many joint parameters to keep, from the calibration data only (see
    :mod:`.selection`): "cv" (default: of nested models in excitation order, the one of smallest
    `folds`-fold cross-validated error, folds shuffled with `seed`), "cv-1se", "bic" or "none"
    (every identifiable parameter); the dropped ones stay at nominal. limit_tolerance (rad or m): readings this far beyond a joint limit are accepted with a
    note (default: the tolerance the measurements were checked with). Only the joints on the
    chain to the frame are used. Raises DataError for bad measurements (naming the row and column) or too few of them.
    With `plausibility` (default), data that cannot be right raise CalibrationDataError before the fit
    (see :mod:`.plausibility`): the registered nominal robot misses them by more than
    max_nominal_error (m, RMS) or 50 mrad, fewer distinct poses than the identifiable parameters
    need, or more than a quarter of them outliers of the robust fit.
    """
    _check_options(loss, orientation_weight, selection, folds, max_nominal_error)
    em, m = _resolve_error_model(model, measurements, error_model, frame, length_scale)
    notes, on_chain, ignored = _check_data(model, m, em, limit_tolerance, unit_check, tool_guess)
    em = em.with_reference(*initial_registration(em, m, base_guess, tool_guess))
    mask = em.free_mask(fixed, free)
    owners = np.array([p.owner in ("base", "tool") for p in em.parameters])
    d = 3 if em.measure == "position" else 6

    # registration only: the nominal robot's best fit ("before")
    p_reg = _register(em, m, em.vector(initial), np.flatnonzero(mask & owners), orientation_weight, d)
    if plausibility:  # before any fit: can these data be right for this robot?
        check_nominal_fit(em, m, pose_errors(em.predict(p_reg, m.q), m), max_nominal_error)
    ident, sel = _identifiable(em, m, mask, p_reg, orientation_weight, rank_tolerance,
                               [int(model.q_index[i]) for i in on_chain], d)

    # the fit: plain, then robust, then plain again without the outliers
    prob = _Problem(em, m, p_reg, sel, orientation_weight)
    lo, hi = _bounds(em, sel, bounds)
    opts = dict(bounds=(lo, hi), x_scale=em.column_scale()[sel], max_nfev=max_evaluations)
    sol, nfev, fs, sigma = _robust_fit(prob, np.clip(p_reg[sel], lo, hi), loss, f_scale, d, opts)
    # the loss of the fit the covariance comes from: least squares unless a robust fit is kept as it is
    final_loss = "linear" if loss == "linear" or reject_outliers else loss
    outliers, _ = _outliers(sol.fun.reshape(len(m), d), prob.jac(sol.x))
    if plausibility:
        _check_outlier_share(len(outliers), len(m))
    fit = prob
    if loss != "linear" and reject_outliers:
        fit, sol, outliers, more = _refit_inliers(prob, sol.x, outliers, d, opts)
        nfev += more
    chosen = None
    if selection != "none":
        sel, fit, sol, chosen = _select(em, fit, sol, sel, owners, bounds, orientation_weight, max_evaluations,
                                        selection, folds, seed, d)
        prob = _Problem(em, m, p_reg, sel, orientation_weight)

    # uncertainty and output
    cov, std, s2 = _uncertainty(fit, sol.x, final_loss, fs)
    if final_loss == "linear":
        sigma = float(np.sqrt(s2))
    estimated = np.zeros(em.n, dtype=bool)
    estimated[sel] = True
    res_after = prob.fun(sol.x).reshape(len(m), d)
    res_before = residuals(m, em.predict(p_reg, m.q), orientation_weight)
    fixed_names = tuple(n for n, f in zip(em.names, mask) if not f)
    return CalibrationResult(em, m, fit.full(sol.x), std, estimated, cov, ident, fixed_names, p_reg, res_before,
                             res_after, _convergence(sol, nfev, [em.names[j] for j in sel]),
                             loss, fs, sigma, tuple(int(k) for k in outliers), float(orientation_weight),
                             bool(loss != "linear" and reject_outliers), chosen, notes, ignored)


def _check_options(loss: str, orientation_weight: float, selection: str, folds: int,
                   max_nominal_error: float) -> None:
    """DataError for an unknown loss or selection rule, or a non-positive weight or error bound."""
    if loss not in LOSSES:
        raise DataError(f"loss must be one of {', '.join(LOSSES)}, got {loss!r}")
    if not (np.isfinite(orientation_weight) and orientation_weight > 0):
        raise DataError(f"orientation_weight must be positive (m/rad), got {orientation_weight!r}")
    check_rule(selection, folds)
    if not (np.isfinite(max_nominal_error) and max_nominal_error > 0):
        raise DataError(f"max_nominal_error must be a positive length (m), got {max_nominal_error!r}")


def _resolve_error_model(model: Model, m: Measurements, error_model: str | ErrorModel, frame: str | None,
                         length_scale: float | None) -> tuple[ErrorModel, Measurements]:
    """The error model (given, or made for the measurements' kind and frame) and the measurements it
    is fitted to (positions only for a position model of pose data)."""
    if isinstance(error_model, ErrorModel):
        em = error_model
        if em.measure != m.kind:
            if em.measure == "position":
                m = m.positions_only()
            else:
                raise DataError("the error model is for pose data but the measurements have no orientations")
    else:
        em = _make_error_model(model, frame or m.frame, m.kind, error_model, length_scale=length_scale)
    if frame is not None and frame != em.frame:
        raise DataError(f"frame {frame!r} differs from the error model's frame {em.frame!r}")
    return em, m


def _check_data(model: Model, m: Measurements, em: ErrorModel, limit_tolerance: float | None, unit_check: bool,
                tool_guess: Array | None) -> tuple[tuple[str, ...], set[int], tuple[str, ...]]:
    """Check the measurements against the model (and their units against the nominal robot's motion):
    (notes on the data, the bodies on the chain to the frame, the joints off it)."""
    tol = m.limit_tolerance if limit_tolerance is None else float(limit_tolerance)
    notes = check_measurements(model, m, tol, frame=em.frame, warn=False)
    on_chain = set(chain_path(model, em.frame))
    ignored = tuple(model.joint_names[i] for i in range(model.nbodies) if i not in on_chain)
    if unit_check:
        check_units(m, em.with_reference(np.eye(4), tool_guess if tool_guess is not None else np.eye(4))
                    .predict(np.zeros(em.n), m.q)[:, :3, 3])
    return notes, on_chain, ignored


def _register(em: ErrorModel, m: Measurements, p0: Array, sel_reg: Array, orientation_weight: float,
              d: int) -> Array:
    """p0 with the free base and tool parameters `sel_reg` fitted (the nominal robot's registration)."""
    if not len(sel_reg):
        return p0.copy()
    if len(m) * d <= len(sel_reg):
        raise DataError(f"{len(m)} {m.kind} measurements give {len(m) * d} equations, too few even for the "
                        f"{len(sel_reg)} base and tool parameters")
    reg = _Problem(em, m, p0, sel_reg, orientation_weight)
    return reg.full(reg.solve(p0[sel_reg], x_scale=em.column_scale()[sel_reg], max_nfev=100).x)


def _identifiable(em: ErrorModel, m: Measurements, mask: Array, p_reg: Array, orientation_weight: float,
                  rank_tolerance: float, chain_columns: list[int], d: int) -> tuple[Identifiability, Array]:
    """The identifiability analysis and the sorted indices of the parameters kept; DataError when the
    measurements (or their distinct poses) are too few for the identifiable parameters."""
    ident = analyse(em, m.q, mask, p_reg, orientation_weight, m.weight, rank_tolerance)
    structural = [r for r in ident.removed if r.structural]
    n_struct = int(mask.sum()) - len(structural)
    if len(m) * d <= n_struct:
        need = n_struct // d + 1
        raise DataError(f"too few measurements: {len(m)} {m.kind} measurements give {len(m) * d} equations for "
                        f"{n_struct} identifiable parameters; measure at least {need} poses (better {3 * need}), "
                        "or fix parameters")
    check_distinct_poses(m, chain_columns, n_struct, d)
    sel = np.array([em.index(n) for n in ident.kept], dtype=int)
    sel.sort()
    return ident, sel


def _robust_fit(prob: _Problem, x0: Array, loss: str, f_scale: float | None, d: int, opts: dict):
    """A least-squares fit from x0, then (unless loss is "linear") the robust fit with loss scale
    f_scale (default 2 sigma, re-estimated until sigma settles): (solution, evaluations, the loss
    scale used or None, sigma)."""
    sol = prob.solve(x0, **opts)
    nfev = int(sol.nfev)
    fs = None
    sigma = _robust_sigma(sol.fun, d)
    if loss != "linear":
        for _ in range(5):
            fs = float(f_scale) if f_scale is not None else 2.0 * sigma
            sol = prob.solve(sol.x, loss=loss, f_scale=fs, **opts)
            nfev += int(sol.nfev)
            new = _robust_sigma(sol.fun, d)
            settled = abs(new - sigma) <= 0.02 * sigma or f_scale is not None
            sigma = new
            if settled:
                break
    return sol, nfev, fs, sigma


def _check_outlier_share(n_outliers: int, n: int) -> None:
    """CalibrationDataError when more than MAX_OUTLIER_FRACTION of the n measurements are outliers."""
    if n_outliers > MAX_OUTLIER_FRACTION * n:
        raise CalibrationDataError(
            f"{n_outliers} of {n} measurements are outliers of the robust fit (more than "
            f"{MAX_OUTLIER_FRACTION:.0%}): the data do not follow one robot and set-up. Did the device or the robot "
            "base move during the measurements? Calibrate each set-up separately, or check the columns")


def _refit_inliers(prob: _Problem, x_robust: Array, outliers: Array, d: int, opts: dict):
    """Least squares on the measurements that are not `outliers` of the robust fit x_robust (the
    efficient estimate), the test repeated at that fit until the set settles (a good pose is
    re-admitted): (its problem, its solution, the final outliers, evaluations)."""
    m, sel = prob.m, prob.sel
    nfev = 0
    for _ in range(4):
        inliers = np.setdiff1d(np.arange(len(m)), outliers)
        if len(inliers) * d <= len(sel):
            raise DataError(f"{len(outliers)} of {len(m)} measurements are outliers; too few remain for "
                            f"{len(sel)} parameters")
        fit = _Problem(prob.em, m.subset(inliers), prob.p0, sel, prob.ow)
        sol = fit.solve(x_robust, **opts)
        nfev += int(sol.nfev)
        used = np.ones(len(m), dtype=bool)
        used[outliers] = False
        again, _ = _outliers(prob.fun(sol.x).reshape(len(m), d), prob.jac(sol.x), used)
        if np.array_equal(again, outliers):
            break
        outliers = again
    return fit, sol, outliers, nfev


def _uncertainty(fit: _Problem, x: Array, loss: str, f_scale: float | None) -> tuple[Array, Array, float]:
    """Covariance of the fitted parameters at x, the standard deviations of all parameters (NaN where
    not estimated) and the residual variance, with the weights of `loss` (ones for least squares)."""
    r, J = fit._eval(x)
    w = _robust_weights(loss, r, f_scale)
    Jw = J * np.sqrt(w)[:, None]
    dof = max(float(w.sum()) - len(fit.sel), 1.0)
    s2 = float(np.sum(w * r**2) / dof)
    U, s, Vt = np.linalg.svd(Jw, full_matrices=False)
    cov = s2 * (Vt.T / s**2) @ Vt
    std = np.full(fit.em.n, np.nan)
    std[fit.sel] = np.sqrt(np.diag(cov))
    return cov, std, s2


def _convergence(sol, nfev: int, names: list[str]) -> dict:
    """The solver's report of solution `sol` over the parameters `names`."""
    return {"success": bool(sol.success), "status": int(sol.status), "message": str(sol.message),
            "nfev": nfev, "njev": int(sol.njev or 0), "cost": float(sol.cost),
            "optimality": float(sol.optimality),
            "active_bounds": [names[k] for k in np.flatnonzero(sol.active_mask)]}


def _select(em: ErrorModel, fit: "_Problem", sol, sel: Array, owners: Array, bounds, orientation_weight: float,
            max_evaluations: int, rule: str, folds: int, seed: int, d: int):
    """Model selection on the measurements of the final fit `fit` (solution `sol` over `sel`):
    (selected parameter indices, their problem, its solution, the ModelSelection)."""
    data, p_ref = fit.m, fit.full(sol.x)
    p_ref[sel] = fit.p0[sel]  # the registration values of the candidates' parameters

    def fit_subset(local: Array, x0: Array | None):
        idx = sel[local]
        prob = _Problem(em, data, p_ref, idx, orientation_weight)
        lo, hi = _bounds(em, idx, bounds)
        start = np.clip(p_ref[idx] if x0 is None else x0, lo, hi)
        out = prob.solve(start, bounds=(lo, hi), x_scale=em.column_scale()[idx], max_nfev=max_evaluations)
        r, J = prob._eval(out.x)
        return out.x, r, J

    always = owners[sel]
    order = excitation_order(fit.jac(sol.x), em.column_scale()[sel], always)
    names = tuple(em.names[j] for j in sel)
    chosen, local = select_model(fit_subset, names, order, np.flatnonzero(always), len(data), d, rule, folds, seed)
    new = sel[local]
    prob = _Problem(em, data, p_ref, new, orientation_weight)
    lo, hi = _bounds(em, new, bounds)
    x0 = np.clip(fit.full(sol.x)[new], lo, hi)
    out = prob.solve(x0, bounds=(lo, hi), x_scale=em.column_scale()[new], max_nfev=max_evaluations)
    return new, prob, out, chosen
