"""Which error parameters a set of measurements can identify, and why the others cannot.

The identification Jacobian J (rows: position residuals in m and, for pose data, orientation
residuals times the orientation weight; one column per free parameter) is scaled column by
column to unit norm, which makes metres and radians comparable and the decision independent of
units. A column shorter than the tolerance times the longest (rad columns divided by the
length scale first) has no effect at all. The columns are then taken in the error model's priority order (base, tool, joints from
the base outwards) and orthogonalised (Gram-Schmidt, i.e. a QR factorisation in that order): a
column whose part orthogonal to the columns kept so far is below ``tolerance`` is a combination
of them, so it is removed, and that combination (least squares on the kept columns) is the reason
reported. With the analytic Jacobian exact dependencies leave ~1e-15; identifiable parameters of
the built-in robots leave > 0.1, so the default tolerance 1e-7 sits in a wide gap.

The analysis runs twice: on generic poses (random, within the joint limits) to find parameters no
pose set can identify from this kind of measurement (structural), then on the actual poses to find
those these particular poses do not excite.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DataError
from .error_models import ErrorModel

Array = np.ndarray


@dataclass(frozen=True)
class Removed:
    """A parameter removed as unidentifiable: its column equals `combination` of kept columns
    (coefficients in unit-of-kept per unit-of-removed) up to the relative `residual`."""

    name: str
    reason: str
    structural: bool
    residual: float
    combination: tuple[tuple[str, float], ...]

    def to_dict(self) -> dict:
        """This removal as JSON-ready values (name, reason, structural, residual, combination)."""
        return {"name": self.name, "reason": self.reason, "structural": self.structural,
                "residual": self.residual, "combination": {k: v for k, v in self.combination}}


@dataclass(frozen=True)
class Identifiability:
    """Result of :func:`analyse`: kept and removed parameters, conditioning and correlations."""

    kept: tuple[str, ...]
    removed: tuple[Removed, ...]
    condition_number: float
    singular_values: Array  # of the column-scaled Jacobian of the kept parameters
    correlations: tuple[tuple[str, str, float], ...]  # |r| above the threshold, largest first
    tolerance: float
    n_poses: int
    measure: str

    @property
    def removed_names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.removed)

    def summary(self) -> str:
        """What is identifiable: counts, the condition number, the removed parameters with their reasons and strong
        correlations."""
        from ..info import table

        out = [f"identifiability ({self.measure} data, {self.n_poses} poses): {len(self.kept)} parameters "
               f"identifiable, {len(self.removed)} removed; condition number of the scaled Jacobian "
               f"{self.condition_number:.4g}"]
        if self.removed:
            out.append(table(["removed", "why"], [[r.name, r.reason] for r in self.removed], align="ll"))
        if self.correlations:
            out.append(table(["parameter", "parameter", "correlation"],
                             [[a, b, f"{r:+.3f}"] for a, b, r in self.correlations], align="llr"))
        return "\n".join(out)

    def to_dict(self) -> dict:
        """The analysis as JSON-ready values (kept and removed parameters, condition number, correlations)."""
        return {"kept": list(self.kept), "removed": [r.to_dict() for r in self.removed],
                "condition_number": self.condition_number,
                "correlations": [{"a": a, "b": b, "r": r} for a, b, r in self.correlations],
                "tolerance": self.tolerance, "poses": self.n_poses}


def identification_jacobian(em: ErrorModel, p: Array, Q: Array, orientation_weight: float = 1.0,
                            weights: Array | None = None) -> Array:
    """J (N d, n): derivative of the weighted measurement vector (d = 3 for position, 6 for pose:
    [x (m); orientation_weight * phi (rad)]) with respect to every parameter (m or rad)."""
    _, dx, dphi = em.jacobian(p, Q)
    blocks = [dx] if em.measure == "position" else [dx, orientation_weight * dphi]
    J = np.concatenate(blocks, axis=1)
    if weights is not None:
        J = J * np.sqrt(np.asarray(weights, dtype=float))[:, None, None]
    return J.reshape(-1, em.n)


def _unit_columns(J: Array, tolerance: float) -> tuple[Array, Array]:
    """(J with unit columns, column norms); a column shorter than tolerance times the longest has
    norm 0 (no effect) and is left as it is."""
    norms = np.linalg.norm(J, axis=0)
    norms = np.where(norms > tolerance * norms.max(initial=0.0), norms, 0.0)
    return J / np.where(norms > 0, norms, 1.0), norms


def dependent_columns(J: Array, tolerance: float = 1e-7) -> tuple[list[int], list[tuple[int, float]]]:
    """Columns kept and removed ((index, relative residual)) by ordered Gram-Schmidt on J's unit
    columns. A column shorter than tolerance times the longest (columns in comparable units) has
    no effect and is removed with residual 0."""
    return _gram_schmidt(*_unit_columns(J, tolerance), tolerance)


def _gram_schmidt(Js: Array, norms: Array, tolerance: float) -> tuple[list[int], list[tuple[int, float]]]:
    basis = np.zeros((Js.shape[0], 0))
    kept, removed = [], []
    for j in range(Js.shape[1]):
        c = Js[:, j].copy()
        for _ in range(2):  # twice is enough (Kahan)
            c -= basis @ (basis.T @ c)
        rho = float(np.linalg.norm(c)) if norms[j] > 0 else 0.0
        if rho < tolerance:
            removed.append((j, rho))
        else:
            kept.append(j)
            basis = np.column_stack([basis, c / rho])
    return kept, removed


def _combination(G: Array, norms: Array, scale: Array, j: int, kept: list[int], names) -> tuple[tuple[str, float], ...]:
    """Least-squares coefficients of column j on the kept columns, from the Gram matrix G of the
    unit columns (norms: lengths of the columns scaled by `scale`), in physical units (unit of the
    kept parameter per unit of j); the largest five."""
    if not kept or norms[j] == 0:
        return ()
    a = np.linalg.solve(G[np.ix_(kept, kept)], G[kept, j])  # unit-column coefficients = shares
    coef = a * (norms[j] / scale[j]) / (norms[kept] / scale[kept])
    order = [k for k in np.argsort(-np.abs(a)) if abs(a[k]) > 1e-3][:5]
    return tuple((names[kept[k]], float(coef[k])) for k in order)


def _describe(combo, unit: str, units: dict) -> str:
    if not combo:
        return "it has no effect on the measurements"
    terms = []
    for name, c in combo:
        u = "" if units[name] == unit else f" {units[name]}/{unit}"
        terms.append(f"{c:+.4g}{u} x {name}")
    return "its effect equals " + " ".join(terms)


def _removal_pass(em: ErrorModel, J: Array, candidates: list[int], tolerance: float, reason: str, hint: str,
                  structural: bool) -> tuple[list[int], list[Removed]]:
    """Split `candidates` (columns of J, already column-scaled) into kept indices of J and removed
    parameters, each with the combination of earlier kept parameters its effect equals."""
    names, units = em.names, dict(zip(em.names, em.units))
    cs = em.column_scale()[candidates]
    Js, norms = _unit_columns(J, tolerance)
    kept, rem = _gram_schmidt(Js, norms, tolerance)
    gram = Js.T @ Js
    removed = []
    for j, rho in rem:
        combo = _combination(gram, norms, cs, j, [k for k in kept if k < j], [names[c] for c in candidates])
        name = names[candidates[j]]
        removed.append(Removed(name, f"{reason}: " + _describe(combo, units[name], units) + hint, structural, rho,
                               combo))
    return kept, removed


def analyse(em: ErrorModel, Q: Array, free: Array | None = None, p: Array | None = None,
            orientation_weight: float = 1.0, weights: Array | None = None, tolerance: float = 1e-7,
            generic_poses: int | Array | None = None, correlation_threshold: float = 0.9,
            seed: int = 0, jacobian: Array | None = None) -> Identifiability:
    """Identifiable and unidentifiable parameters among the free ones (mask over em.names).

    Q (N, nq): the poses measured (or planned). generic_poses: random poses for the structural
    pass (a count, an (M, nq) array, or None for max(40, 3 n / d)); 0 skips it. jacobian: the
    caller's identification_jacobian(em, p, Q, orientation_weight, weights), if it has it.
    """
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    free = em.default_free() if free is None else np.asarray(free, dtype=bool)
    p = np.zeros(em.n) if p is None else np.asarray(p, dtype=float)
    idx = list(np.flatnonzero(free))
    if not idx:
        raise DataError("no free calibration parameters to identify")
    names = em.names
    d = 3 if em.measure == "position" else 6
    if generic_poses is None:
        generic_poses = max(40, int(np.ceil(3 * len(idx) / d)))
    removed: list[Removed] = []
    candidates = list(idx)
    if not (isinstance(generic_poses, (int, np.integer)) and generic_poses == 0):
        G = generic_poses if not isinstance(generic_poses, (int, np.integer)) else \
            em.model.random_configuration(int(generic_poses), np.random.default_rng(seed))
        J = identification_jacobian(em, p, G, orientation_weight)[:, candidates] * em.column_scale()[candidates]
        kept, rem = _removal_pass(em, J, candidates, tolerance, f"unidentifiable from {em.measure} data", "", True)
        removed += rem
        candidates = [candidates[k] for k in kept]
    if jacobian is None:
        jacobian = identification_jacobian(em, p, Q, orientation_weight, weights)
    J = jacobian[:, candidates] * em.column_scale()[candidates]
    kept, rem = _removal_pass(em, J, candidates, tolerance, f"not excited by these {len(Q)} poses",
                              " (add poses that move it, or fix it)", False)
    removed += rem
    kept_idx = [candidates[k] for k in kept]
    Jk = J[:, kept]
    Js = Jk / np.linalg.norm(Jk, axis=0)
    s = np.linalg.svd(Js, compute_uv=False)
    cond = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
    corr = []
    if len(kept_idx) > 1 and Js.shape[0] >= Js.shape[1]:
        C = np.linalg.pinv(Js.T @ Js)
        dg = np.sqrt(np.abs(np.diag(C)))
        R = C / np.outer(dg, dg)
        iu = np.triu_indices(len(kept_idx), 1)
        for a, b in zip(*iu):
            if abs(R[a, b]) > correlation_threshold:
                corr.append((names[kept_idx[a]], names[kept_idx[b]], float(R[a, b])))
        corr.sort(key=lambda t: -abs(t[2]))
    order = {n: k for k, n in enumerate(names)}
    removed.sort(key=lambda r: order[r.name])
    return Identifiability(tuple(names[k] for k in kept_idx), tuple(removed), cond, s, tuple(corr), tolerance,
                           len(Q), em.measure)
