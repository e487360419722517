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

import numpy as np
import scipy.linalg
from scipy.optimize import least_squares

from ..dynamics import regressor_parameters
from ..errors import DataError
from ..model.model import Model
from .accumulators import NormalAccumulator, Problem, QRAccumulator
from .base import BaseParameters, find_base_parameters
from .checks import ADVICE, IdentificationError, motion_message, rank_message
from .data import IdentificationWarning
from .physical import parameters_to_theta, theta_jacobian, theta_to_parameters
from .preprocess import Samples
from .regression import CHUNK, accumulate, base_regressor, pieces, predict_torques, regressor
from .result import IdentificationResult
from .statistics import correlation_inflation, rms, torque_scale
from .streaming import HEAD, StreamedSamples

# accumulators, regression, result and statistics lived here; their names are still importable from here
__all__ = [
    "CHUNK", "ESTIMATORS", "OLS", "WLS", "Estimator", "IdentificationResult", "NormalAccumulator", "PhysicallyConsistent",
    "Problem", "QRAccumulator", "Regularized", "accumulate", "base_regressor", "correlation_inflation",
    "predict_torques", "regressor", "rms", "torque_scale",
]

Array = np.ndarray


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

    def fit(self, samples: Samples | StreamedSamples) -> "Estimator":
        """Fit to in-memory Samples or to a StreamedSamples (one pass over its file, two for WLS)."""
        p, n = self.base.count, self.model.nv
        in_memory = isinstance(samples, Samples)
        if in_memory:
            self._check_count(len(samples))
        weights = self._weights(samples)
        w = np.ones(n) if weights is None else weights
        prob = accumulate(self.model, self.base, samples, weights, self.chunk, self.progress, self.robust)
        if not in_memory:
            self._check_count(len(samples))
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
            rss_j, count_j = self._residual_sums(samples, phi_b)
        rms_j = np.sqrt(rss_j / count_j)
        sigma2 = float(np.sum(rss_j * w**2)) / max(float(np.sum(count_j)) - p, 1.0)
        inflation = self._inflation(samples, phi_b)
        Rinv = scipy.linalg.solve_triangular(prob.R + np.eye(p) * rank_tol * (s[-1] <= rank_tol), np.eye(p))
        std = np.sqrt(inflation * sigma2 * np.sum(Rinv**2, axis=1))
        covariance = inflation * sigma2 * (Rinv @ Rinv.T)  # (R^T R)^-1 = R^-1 R^-T; its diagonal is std^2
        rel = rms_j / (torque_scale(samples.tau) if in_memory else np.maximum(samples.tau_rms, 1e-12))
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

    def _check_count(self, count: int) -> None:
        p, n = self.base.count, self.model.nv
        if count * n < 2 * p:
            raise DataError(f"{count} samples of {n} joints give {count * n} equations for {p} parameters: too few")

    def _residual_sums(self, samples, phi_b: Array) -> tuple[Array, Array]:
        """(per-joint sums of squared residuals over the equations that count, their counts floored at 1)."""
        rss, count = np.zeros(self.model.nv), np.zeros(self.model.nv)
        for x in pieces(samples, self.chunk):
            res = self._residuals(x, phi_b)
            used = np.ones_like(res, bool) if x.weights is None else x.weights > 0
            rss += np.sum((res * used) ** 2, axis=0)
            count += used.sum(axis=0)
        return rss, np.maximum(count, 1)

    def _inflation(self, samples: Samples | StreamedSamples, phi_b: Array, max_samples: int = HEAD) -> float:
        """The residual-correlation factor from a contiguous stretch of at most max_samples samples
        (a stream's first HEAD samples)."""
        if not isinstance(samples, Samples):
            samples = samples.head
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
    """Ordinary least squares on the base parameters: min |tau - W phi_b|^2 (see the module docstring);
    DataError when the samples do not excite every base parameter."""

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
