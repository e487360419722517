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


def pieces(samples, chunk: int):
    """Samples pieces of at most `chunk` samples, in order: views of in-memory Samples, or the
    chunks of an iterable of Samples (a robodyn.identification.streaming.StreamedSamples), each
    cut to `chunk`."""
    for part in ([samples] if isinstance(samples, Samples) else samples):
        for s in range(0, len(part), chunk):
            yield _view(part, s, min(len(part), s + chunk))


def _view(x: Samples, s: int, e: int) -> Samples:
    return Samples(x.t[s:e], x.q[s:e], x.v[s:e], x.a[s:e], x.tau[s:e], x.joint_names, x.info,
                   None if x.coulomb is None else x.coulomb[s:e], None if x.weights is None else x.weights[s:e],
                   {k: f[s:e] for k, f in x.features.items()})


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


def support(model: Model, base: BaseParameters) -> list[Array]:
    """For each joint, the regressor columns (base.names order) that can be nonzero in its row:
    those nonzero at three random states (a column that is zero there is zero by structure, as
    the inertial columns of bodies outside the joint's subtree are)."""
    rng = np.random.default_rng(0)
    q = model.random_configuration(3, seed=0)
    v, a = rng.normal(size=(2, 3, model.nv))
    Y = regressor(model, base, q, v, a)
    return [np.flatnonzero(np.any(Y[:, j, :] != 0, axis=0)) for j in range(model.nv)]


def accumulate(model: Model, base: BaseParameters, samples, weights: Array | None = None,
               chunk: int = CHUNK, progress=None, robust: bool = False) -> Problem:
    """The weighted regression of `samples` (Samples, or an iterable of Samples chunks such as
    StreamedSamples) on the base parameters; weights per joint."""
    n = model.nv
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
    acc = QRAccumulator(base.count) if robust else NormalAccumulator(len(base.names), n, support(model, base))
    done, total = 0, len(samples) if isinstance(samples, Samples) else None
    for x in pieces(samples, chunk):
        Y = regressor(model, base, x.q, x.v, x.a, x.coulomb, x.features or None)
        rw = np.broadcast_to(w[None, :], (len(x), n)) if x.weights is None else w[None, :] * x.weights
        if robust:
            W = base.base_regressor(Y) * rw[..., None]
            acc.add(W.reshape(-1, base.count), (x.tau * rw).reshape(-1))
        else:
            acc.add(Y * rw[..., None], x.tau * rw, rw > 0)
        done += len(x)
        if progress is not None:
            progress(done / total if total else min(samples.fraction, 0.999))
    if progress is not None and total is None:
        progress(1.0)
    return acc.problem(base.independent)
