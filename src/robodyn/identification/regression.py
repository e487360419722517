"""The identification regressor at logged states, chunk by chunk: full and base columns, torque
prediction from base parameters, and the accumulated regression of a set of samples."""

from __future__ import annotations

import numpy as np

from ..dynamics import joint_torque_regressor
from ..model.model import Model
from .accumulators import NormalAccumulator, Problem, QRAccumulator
from .base import BaseParameters
from .friction import feature as friction_feature
from .preprocess import Samples

Array = np.ndarray
CHUNK = 10_000  # samples per regressor chunk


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
