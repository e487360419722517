"""Least-squares estimators of the base parameters, behind one small interface.

    est = OLS(model, friction=True, offset=True).fit(samples)
    est.result_.summary(); est.predict(samples); est.score(held_out)

The regression tau = W phi_b (W the base regressor, friction columns included) is accumulated
sample chunk by sample chunk (normal equations, or an incremental QR with robust=True), so
memory is bounded whatever the number of samples. Estimators:

- OLS: ordinary least squares;
- WLS: rows weighted by 1 / sigma_j, sigma_j each joint's residual standard deviation after OLS;
- Regularized: least squares plus strength * (mean diagonal of W^T W) * |phi_b - prior_b|^2,
  pulling poorly excited directions toward a prior (default: the model's CAD values);
- PhysicallyConsistent: every body's pseudo-inertia positive definite (log-Cholesky
  parameters), a full standard parameter set close to the prior where the data say nothing;
  viscous and Coulomb friction kept non-negative.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from scipy.optimize import least_squares

from ..dynamics import joint_torque_regressor, regressor_parameters
from ..errors import DataError
from ..info import table
from ..model.model import Model
from .base import BaseParameters, find_base_parameters
from .checks import ADVICE, IdentificationError, motion_message, rank_message
from .data import IdentificationWarning
from .friction import feature as friction_feature
from .physical import is_physical, parameters_to_theta, theta_jacobian, theta_to_parameters
from .preprocess import Samples

Array = np.ndarray
CHUNK = 10_000  # samples per regressor chunk


class NormalAccumulator:
    """Per-joint sums over the regressor's full columns, G_j = sum Y_j^T Y_j, b_j = sum Y_j^T y_j,
    yy_j = sum y_j^2 (BLAS, fast, no copy of the base columns); `problem(columns)` gives R, z, rss
    as for a QR, and exact per-joint residuals without a second pass over the data.

    R is the Cholesky factor of the column-equilibrated W^T W (scaled back), so |R x - z|^2 is
    the residual sum of squares up to a constant. Squaring the condition number is harmless for
    well-excited data (cond(W) = 1e4 leaves about 8 correct digits); robust=True on the
    estimators selects QRAccumulator, which never forms W^T W.
    """

    def __init__(self, p: int, n: int):
        self.G, self.b = np.zeros((n, p, p)), np.zeros((n, p))
        self.yy, self.count = np.zeros(n), np.zeros(n)

    def add(self, Y: Array, y: Array, used: Array) -> None:
        """Y (c, n, p) and y (c, n), already weighted; used (c, n) marks the equations that count."""
        for j in range(Y.shape[1]):
            Yj = Y[:, j, :]
            self.G[j] += Yj.T @ Yj
            self.b[j] += Yj.T @ y[:, j]
            self.yy[j] += float(y[:, j] @ y[:, j])
            self.count[j] += float(used[:, j].sum())

    def problem(self, columns: Array) -> "Problem":
        ix = np.ix_(columns, columns)
        G, b = self.G.sum(axis=0)[ix], self.b.sum(axis=0)[columns]
        d = np.sqrt(np.maximum(np.diag(G), 1e-300))
        Gs, ridge = G / np.outer(d, d), 0.0
        while True:
            try:
                L = np.linalg.cholesky(Gs + ridge * np.eye(len(columns)))
                break
            except np.linalg.LinAlgError:
                ridge = max(10 * ridge, 1e-15)
        R = L.T * d[None, :]
        z = scipy.linalg.solve_triangular(R.T, b, lower=True)
        rss = max(float(self.yy.sum() - z @ z), 0.0)
        Gj, bj = self.G[(slice(None),) + ix], self.b[:, columns]
        per_joint = lambda x: np.maximum(self.yy - 2 * bj @ x + np.einsum("i,jik,k->j", x, Gj, x), 0.0)  # noqa: E731
        return Problem(R, z, rss, int(self.count.sum()), per_joint, self.count.copy(), G)


@dataclass
class Problem:
    """A least-squares problem |R x - z|^2 + rss over `rows` equations; per_joint(x) gives each
    joint's weighted residual sum of squares when known (None: compute from the data)."""

    R: Array
    z: Array
    rss: float
    rows: int
    per_joint: object = None
    counts: Array | None = None
    gram: Array | None = None  # W^T W when accumulated as normal equations (for the rank check)


class QRAccumulator:
    """Incremental QR of [W | y]: R (p x p), z = Q^T y (p,) and the residual sum of squares."""

    def __init__(self, p: int):
        self.p, self.T, self.rows = p, np.zeros((0, p + 1)), 0

    def add(self, W: Array, y: Array) -> None:
        M = np.vstack([self.T, np.column_stack([W, y])])
        self.T = scipy.linalg.qr(M, mode="r", check_finite=False)[0][: self.p + 1]
        self.rows += len(y)

    @property
    def R(self) -> Array:
        return np.triu(self.T[: self.p, : self.p])

    @property
    def z(self) -> Array:
        return self.T[: self.p, self.p]

    @property
    def rss(self) -> float:
        return float(self.T[self.p, self.p] ** 2) if self.T.shape[0] > self.p else 0.0

    def problem(self, columns=None) -> Problem:
        return Problem(self.R, self.z, self.rss, self.rows)


def _chunks(samples: Samples, chunk: int):
    for s in range(0, len(samples), chunk):
        e = min(len(samples), s + chunk)
        yield s, e


def regressor(model: Model, base: BaseParameters, q, v, a, coulomb=None, features: dict | None = None) -> Array:
    """Y (N, n, p): the full regressor (base.names columns) at the given states.

    coulomb: (N, n) values for the Coulomb friction columns instead of sign(v) (filtered data).
    features: {key: (N, n)} filtered values of the extra friction columns (base.extra); missing
    keys are evaluated at v (unfiltered).
    """
    Y = joint_torque_regressor(model, q, v, a, **base.options)
    if coulomb is not None and base.options.get("friction"):
        cols = [base.names.index(f"{j}.coulomb") for j in model.velocity_names]
        Y[..., np.arange(model.nv), cols] = coulomb
    if base.extra:
        E = np.zeros(Y.shape[:-1] + (len(base.extra),))
        for c, (j, key) in enumerate(base.extra):
            values = features[key] if features is not None and key in features else friction_feature(key, v)
            E[..., j, c] = values[..., j]
        Y = np.concatenate([Y, E], axis=-1)
    return Y


def base_regressor(model: Model, base: BaseParameters, q, v, a, coulomb=None, features: dict | None = None) -> Array:
    """W (N, n, r): the regressor's base columns at the given states (see regressor)."""
    return base.base_regressor(regressor(model, base, q, v, a, coulomb, features))


def _coulomb(samples: Samples, s: int, e: int):
    return None if samples.coulomb is None else samples.coulomb[s:e]


def _features(features: dict | None, s: int, e: int) -> dict | None:
    return None if not features else {k: f[s:e] for k, f in features.items()}


def predict_torques(model: Model, base: BaseParameters, phi_b: Array, q, v, a, coulomb=None,
                    chunk: int = CHUNK, features: dict | None = None) -> Array:
    """W phi_b: torques (N, n), or (n,) for one sample, of base parameters `phi_b` at the states;
    a chunk of samples at a time, so memory does not grow with N beyond the result."""
    if np.ndim(q) == 1:
        return base_regressor(model, base, q, v, a) @ phi_b
    out = np.empty((len(q), model.nv))
    for s in range(0, len(q), chunk):
        e = min(len(q), s + chunk)
        out[s:e] = base_regressor(model, base, q[s:e], v[s:e], a[s:e], None if coulomb is None else coulomb[s:e],
                                  _features(features, s, e)) @ phi_b
    return out


def accumulate(model: Model, base: BaseParameters, samples: Samples, weights: Array | None = None,
               chunk: int = CHUNK, progress=None, robust: bool = False) -> Problem:
    """The weighted regression of `samples` (weights per joint) on the base parameters."""
    n = model.nv
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
    acc = QRAccumulator(base.count) if robust else NormalAccumulator(len(base.names), n)
    for s, e in _chunks(samples, chunk):
        Y = regressor(model, base, samples.q[s:e], samples.v[s:e], samples.a[s:e], _coulomb(samples, s, e),
                      _features(samples.features, s, e))
        rw = np.broadcast_to(w[None, :], (e - s, n)) if samples.weights is None else w[None, :] * samples.weights[s:e]
        if robust:
            W = base.base_regressor(Y) * rw[..., None]
            acc.add(W.reshape(-1, base.count), (samples.tau[s:e] * rw).reshape(-1))
        else:
            acc.add(Y * rw[..., None], samples.tau[s:e] * rw, rw > 0)
        if progress is not None:
            progress(e / len(samples))
    return acc.problem(base.independent)


@dataclass
class IdentificationResult:
    """Estimated base parameters with their statistics; for physically consistent fits also the
    full standard parameters. Friction per joint in `friction` ({joint: {viscous, coulomb, offset}})."""

    method: str
    model: Model
    base: BaseParameters
    phi_b: Array
    std: Array
    cond: float
    residual_rms: Array  # per joint, N m
    relative_residual_rms: Array  # per joint, residual RMS / torque RMS
    samples: int
    standard: Array | None = None  # full parameter vector (base.names order) when physically consistent
    warnings: list = field(default_factory=list)
    noise_correlation: float = 1.0  # variance inflation for correlated residuals, included in std
    # (r, r) covariance of phi_b: noise_correlation * sigma^2 * (W^T W)^-1 of the (weighted) data, so
    # std = sqrt(diag(covariance)). For the regularised and physically consistent fits it is the same
    # least-squares covariance of the data, evaluated with that fit's residual variance (the prior and
    # the constraints are not in it: it is the spread the data alone allow).
    covariance: Array | None = None

    @property
    def correlation(self) -> Array | None:
        """(r, r) correlation matrix of the base parameters (None without a covariance)."""
        if self.covariance is None:
            return None
        d = np.sqrt(np.maximum(np.diag(self.covariance), 1e-300))
        return self.covariance / np.outer(d, d)

    @property
    def relative_std(self) -> Array:
        """%sigma: 100 std / |estimate| (inf where the estimate is 0)."""
        with np.errstate(divide="ignore"):
            return 100.0 * self.std / np.abs(self.phi_b)

    def predict(self, q, v, a, coulomb=None, features: dict | None = None) -> Array:
        """Torques (N, n) of the identified model at the states (coulomb, features: see regressor)."""
        return predict_torques(self.model, self.base, self.phi_b, q, v, a, coulomb, features=features)

    @property
    def friction(self) -> dict:
        names = self.base.names
        full = self.standard if self.standard is not None else self.base.to_standard(self.phi_b)
        out = {}
        for j in self.model.joint_names:
            out[j] = {k: float(full[names.index(f"{j}.{k}")]) if f"{j}.{k}" in names else 0.0
                      for k in ("viscous", "coulomb", "offset")}
        for jn, key in self.base.extra:  # friction features beyond viscous + Coulomb (N m)
            j = self.model.joint_names[jn]
            out[j][key] = float(full[names.index(f"{j}.{key}")])
        return out

    def identified_model(self) -> Model:
        """The model with the identified parameters: the full set for physically consistent
        fits; otherwise the CAD values moved to match the base parameters (not necessarily physical)."""
        prior = np.concatenate([self.model.inertial_parameters(), np.zeros(len(self.base.names) - 10 * self.model.nbodies)])
        full = self.standard if self.standard is not None else self.base.to_standard(self.phi_b, prior)
        phi = full[: 10 * self.model.nbodies]
        fr = self.friction
        return self.model.with_inertial_parameters(phi).with_joint_friction(
            viscous=np.maximum([fr[j]["viscous"] for j in self.model.joint_names], 0.0),
            coulomb=np.maximum([fr[j]["coulomb"] for j in self.model.joint_names], 0.0))

    def parameter_rows(self, width: int | None = None) -> list[list]:
        """[index, estimate, std, %sigma, description (cut to `width`)] per base parameter, formatted."""
        return [[k, f"{self.phi_b[k]:.6g}", f"{self.std[k]:.3g}", f"{self.relative_std[k]:.2f}", d[:width]]
                for k, d in enumerate(self.base.descriptions())]

    def residual_rows(self) -> list[list]:
        """[joint, residual RMS N m, relative %] per joint, formatted."""
        return [[j, f"{r:.4g}", f"{100 * rr:.2f}"] for j, r, rr in
                zip(self.model.joint_names, self.residual_rms, self.relative_residual_rms)]

    def summary(self, rows: int | None = None) -> str:
        head = (f"{self.method}: {self.base.count} base parameters from {self.samples} samples; condition number "
                f"{self.cond:.3g}; rank tolerance {self.base.tolerance:g}; std include a factor "
                f"{np.sqrt(self.noise_correlation):.2f} for correlated residuals")
        out = [head, table(["#", "estimate", "std", "%sigma", "base parameter"], self.parameter_rows(80)[:rows],
                           align="rrrrl"),
               table(["joint", "residual RMS N m", "relative %"], self.residual_rows(), align="lrr")]
        if self.standard is not None:
            out.append("physically consistent: every pseudo-inertia positive definite" if is_physical(
                self.standard[: 10 * self.model.nbodies]) else "WARNING: not physically consistent")
        out += [f"warning: {w}" for w in self.warnings]
        return "\n".join(out)


def correlation_inflation(residual: Array, t: Array, max_lag: int = 100) -> float:
    """Variance factor 1 + 2 sum_k (1 - k/(K+1)) rho_k of the residuals' autocorrelation (Bartlett
    window, K = max_lag), averaged over joints: filtered, densely sampled data have correlated
    errors, and the i.i.d. formula would understate the parameter variances by this factor."""
    dt = np.diff(t)
    breaks = np.flatnonzero(dt > 1.5 * np.median(dt)) if len(dt) else np.array([], int)
    segments = np.split(residual, breaks + 1)
    K = min(max_lag, min(len(seg) for seg in segments) // 4)
    if K < 1:
        return 1.0
    acf = np.zeros((K + 1, residual.shape[1]))
    for seg in segments:
        x = seg - seg.mean(axis=0)
        m = 1 << int(np.ceil(np.log2(2 * len(x))))
        f = np.fft.rfft(x, m, axis=0)
        acf += np.fft.irfft(f * np.conj(f), m, axis=0)[: K + 1]
    rho = acf[1:] / np.maximum(acf[0], 1e-300)
    window = (1.0 - np.arange(1, K + 1) / (K + 1))[:, None]
    return float(max(1.0, np.mean(1.0 + 2.0 * np.sum(window * rho, axis=0))))


class Estimator:
    """fit(samples) -> self (result in .result_), predict, score."""

    method = "estimator"
    needs_full_rank = True  # a prior (regularised, physically consistent fits) fills in unexcited directions

    def __init__(self, model: Model, *, friction: bool = True, offset: bool = True, armature: bool = False,
                 base: BaseParameters | None = None, chunk: int = CHUNK, progress=None, robust: bool = False):
        self.model, self.chunk, self.progress, self.robust = model, chunk, progress, robust
        self.base = base or find_base_parameters(model, friction=friction, offset=offset, armature=armature)
        self.result_: IdentificationResult | None = None

    # subclasses implement _solve(acc) -> (phi_b, standard or None)
    def _weights(self, samples: Samples) -> Array | None:
        return None

    def fit(self, samples: Samples) -> "Estimator":
        p, n = self.base.count, self.model.nv
        if len(samples) * n < 2 * p:
            raise DataError(f"{len(samples)} samples of {n} joints give {len(samples) * n} equations for "
                            f"{p} parameters: too few")
        weights = self._weights(samples)
        w = np.ones(n) if weights is None else weights
        prob = accumulate(self.model, self.base, samples, weights, self.chunk, self.progress, self.robust)
        s = np.linalg.svd(prob.R, compute_uv=False)
        cond = float(s[0] / s[-1]) if s[-1] > 0 else np.inf
        rank_tol = max(1e-10 * s[0], 1e-300)
        notes = []
        message = rank_message(prob.R, [self.base.names[k] for k in self.base.independent], cond, prob.gram)
        motion, still = motion_message(samples)
        if motion is not None and (self.needs_full_rank or still):
            raise IdentificationError("; ".join(filter(None, [motion, message])) + "; no fit reported: " + ADVICE)
        if motion is not None:
            notes.append(motion + ": the prior decides their parameters")
        if message is not None:
            if self.needs_full_rank:
                raise IdentificationError(message + ": no fit reported; excite every joint (robodyn excite) or use a "
                                          "prior (regularized or physical)")
            notes.append(message + ": the prior decides the unexcited directions, whose std is meaningless")
        phi_b, standard = self._solve(prob)
        # residuals: per joint from the accumulated sums, or from a pass over the data (QR path)
        if prob.per_joint is not None:
            rss_j, count_j = prob.per_joint(phi_b) / w**2, np.maximum(prob.counts, 1)
        else:
            res = self._residuals(samples, phi_b)
            used = np.ones_like(res, bool) if samples.weights is None else samples.weights > 0
            rss_j, count_j = np.sum((res * used) ** 2, axis=0), np.maximum(used.sum(axis=0), 1)
        rms_j = np.sqrt(rss_j / count_j)
        sigma2 = float(np.sum(rss_j * w**2)) / max(float(np.sum(count_j)) - p, 1.0)
        inflation = self._inflation(samples, phi_b)
        Rinv = scipy.linalg.solve_triangular(prob.R + np.eye(p) * rank_tol * (s[-1] <= rank_tol), np.eye(p))
        std = np.sqrt(inflation * sigma2 * np.sum(Rinv**2, axis=1))
        covariance = inflation * sigma2 * (Rinv @ Rinv.T)  # (R^T R)^-1 = R^-1 R^-T; its diagonal is std^2
        rel = rms_j / torque_scale(samples.tau)
        if cond > 1e4:
            notes.append(f"condition number {cond:.3g}: the data excite some parameters poorly")
        with np.errstate(divide="ignore"):
            poor = [self.base.names[self.base.independent[k]] for k in np.flatnonzero(100 * std / np.abs(phi_b) > 50)]
        if poor:
            notes.append(f"{len(poor)} base parameters have %sigma above 50 (poorly excited), e.g. {poor[:3]}")
        for note in notes:
            warnings.warn(note, IdentificationWarning, stacklevel=2)
        self.result_ = IdentificationResult(self.method, self.model, self.base, phi_b, std, cond, rms_j, rel,
                                            len(samples), standard, notes, inflation, covariance)
        return self

    def _inflation(self, samples: Samples, phi_b: Array, max_samples: int = 50_000) -> float:
        """The residual-correlation factor from a contiguous stretch of at most max_samples samples."""
        part = samples.select(np.arange(len(samples)) < max_samples) if len(samples) > max_samples else samples
        res = self._residuals(part, phi_b)
        if part.weights is not None:
            res = res * (part.weights > 0)
        return correlation_inflation(res, part.t)

    def _residuals(self, samples: Samples, phi_b: Array) -> Array:
        return samples.tau - predict_torques(self.model, self.base, phi_b, samples.q, samples.v, samples.a,
                                             samples.coulomb, self.chunk, samples.features)

    def predict(self, samples_or_q, v=None, a=None) -> Array:
        if self.result_ is None:
            raise DataError("fit the estimator before predicting")
        if v is None:
            s = samples_or_q
            return self.result_.predict(s.q, s.v, s.a, s.coulomb, s.features)
        return self.result_.predict(samples_or_q, v, a)

    def score(self, samples: Samples) -> Array:
        """Relative RMS torque error per joint on `samples` (0 is perfect)."""
        return rms(samples.tau - self.predict(samples)) / torque_scale(samples.tau)


class OLS(Estimator):
    method = "ordinary least squares"

    def _solve(self, acc):
        return scipy.linalg.solve_triangular(acc.R, acc.z), None


class WLS(OLS):
    """Least squares with each joint's equations weighted by 1 / (its OLS residual standard deviation)."""

    method = "weighted least squares"

    def _weights(self, samples):
        ols = OLS(self.model, base=self.base, chunk=self.chunk, robust=self.robust).fit(samples).result_
        sigma = np.maximum(ols.residual_rms, 1e-12)
        self.joint_sigma_ = sigma
        return 1.0 / sigma


def rms(x: Array) -> Array:
    """Per-joint RMS of x (N, n)."""
    return np.sqrt(np.mean(x**2, axis=0))


def torque_scale(tau: Array) -> Array:
    """Per-joint RMS of the torques tau (N, n), floored at 1e-12 N m: the scale of relative errors."""
    return np.maximum(rms(tau), 1e-12)


def _prior_vector(model: Model, base: BaseParameters, prior: Array | None) -> Array:
    """A full parameter vector (base.names order) for a prior standard parameter set and the
    model's friction and armature; offsets zero."""
    out = np.concatenate([regressor_parameters(model, **base.options), np.zeros(len(base.extra))])
    if prior is not None:
        phi = np.asarray(prior, dtype=float)
        out[: len(phi)] = phi
    return out


class Regularized(Estimator):
    """Least squares pulled toward a prior: + strength * mean(diag(R^T R)) * |phi_b - prior_b|^2."""

    method = "least squares regularised toward the prior"
    needs_full_rank = False

    def __init__(self, model: Model, prior: Array | None = None, strength: float = 1e-4, **kw):
        super().__init__(model, **kw)
        self.prior, self.strength = prior, float(strength)

    def _solve(self, acc):
        prior_b = self.base.from_standard(_prior_vector(self.model, self.base, self.prior))
        mu = self.strength * np.mean(np.sum(acc.R**2, axis=0))
        A = np.vstack([acc.R, np.sqrt(mu) * np.eye(self.base.count)])
        y = np.concatenate([acc.z, np.sqrt(mu) * prior_b])
        return np.linalg.lstsq(A, y, rcond=None)[0], None


class PhysicallyConsistent(Estimator):
    """Every pseudo-inertia positive definite; a full standard parameter set, near `prior`
    (default: the model's CAD values) along directions the data cannot see."""

    method = "physically consistent least squares"
    needs_full_rank = False

    def __init__(self, model: Model, prior: Array | None = None, strength: float = 1e-8, **kw):
        super().__init__(model, **kw)
        self.prior, self.strength = prior, float(strength)

    def _solve(self, acc):
        base, nb = self.base, self.model.nbodies
        p_full = len(base.names)
        B = np.zeros((base.count, p_full))
        B[np.arange(base.count), base.independent] = 1.0
        B[:, base.dependent] = base.K
        prior = _prior_vector(self.model, base, self.prior)
        extra = p_full - 10 * nb
        names = base.names[10 * nb:]
        lower = np.array([0.0 if n.endswith((".viscous", ".coulomb", ".armature")) else -np.inf for n in names])
        scale_data = np.sqrt(np.mean(np.sum(acc.R**2, axis=0)))
        mu = np.sqrt(self.strength) * scale_data
        prior_scale = np.maximum(np.abs(prior), 1e-3 * max(np.abs(prior[:10 * nb]).max(), 1e-9))
        RB = acc.R @ B

        def unpack(x):
            phi = theta_to_parameters(x[: 10 * nb].reshape(nb, 10)).reshape(-1)
            return np.concatenate([phi, x[10 * nb:]])

        def residual(x):
            full = unpack(x)
            return np.concatenate([RB @ full - acc.z, mu * (full - prior) / prior_scale])

        def jacobian(x):
            D = np.zeros((p_full, p_full))
            blocks = theta_jacobian(x[: 10 * nb].reshape(nb, 10))
            for i in range(nb):
                D[10 * i: 10 * i + 10, 10 * i: 10 * i + 10] = blocks[i]
            D[10 * nb:, 10 * nb:] = np.eye(extra)
            return np.vstack([RB @ D, (mu / prior_scale)[:, None] * D])

        # start from the prior projected to a physical body, friction from the unconstrained fit
        ols = np.linalg.lstsq(acc.R, acc.z, rcond=1e-10)[0]
        x0 = np.concatenate([np.concatenate([parameters_to_theta(prior[10 * i: 10 * i + 10]) for i in range(nb)]),
                             np.maximum(base.to_standard(ols, prior)[10 * nb:], lower + 1e-12)])
        bounds = (np.concatenate([np.full(10 * nb, -np.inf), lower]), np.full(10 * nb + extra, np.inf))
        with np.errstate(over="ignore", invalid="ignore"):  # trial steps may overflow exp; they are rejected
            sol = least_squares(residual, x0, jac=jacobian, bounds=bounds, method="trf", x_scale="jac", max_nfev=1000,
                                ftol=1e-10, xtol=1e-10, gtol=1e-10)
        full = unpack(sol.x)
        self.solver_ = sol
        return base.from_standard(full), full


ESTIMATORS = {"ols": OLS, "wls": WLS, "regularized": Regularized, "physical": PhysicallyConsistent}
