"""Mass matrix by the composite-rigid-body algorithm, and the Coriolis matrix."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..kernels import coriolis
from ..kernels import crba as kernels
from ..kernels.coriolis import coriolis_batch
from ..kernels.crba import crba_batch
from ..model.model import Model
from ._common import NDARRAY, empty, raise_nonfinite, require_inertia, run, state_batches

Array = np.ndarray


def mass_matrix(model: Model, q: ArrayLike, *, armature: bool = True) -> Array:
    """Joint-space inertia matrix M(q), symmetric positive definite, (nv, nv) or (N, nv, nv)."""
    fast = model.packed.fast_path
    if fast is not None and type(q) is NDARRAY and q.ndim == 1:  # fast path: the kernel checks size and finiteness
        mf, mi, _, shape = fast
        M = empty(shape)
        try:
            if kernels.crba_one(mf, mi, q, bool(armature), M) == -1:
                return M
        except TypeError:  # not contiguous 1-D float64: the general path converts
            pass
    require_inertia(model, "mass_matrix")
    (Q,), single = state_batches(model, q=q)
    return _crba(model, Q, single, armature)


def _crba(model: Model, Q: Array, single: bool, armature: bool) -> Array:
    """CRBA over a batch from `state_batches` (one sample when `single`)."""
    mf, mi = model.packed.mf, model.packed.mi
    n = Q.shape[0]
    M = np.empty((n, model.nv, model.nv))
    bad = run(n, lambda s, e: crba_batch(mf, mi, Q[s:e], armature, M[s:e]))
    if bad >= 0:
        raise_nonfinite(model, bad, single, q=Q)
    return M[0] if single else M


def coriolis_matrix(model: Model, q: ArrayLike, v: ArrayLike) -> Array:
    """C(q, qd) (nv, nv) or (N, nv, nv) with C qd the Coriolis/centripetal torques and Mdot - 2C skew."""
    fast = model.packed.fast_path
    if fast is not None and type(q) is NDARRAY and q.ndim == 1 and type(v) is NDARRAY:  # as mass_matrix's
        mf, mi, _, shape = fast
        C = empty(shape)
        try:
            if coriolis.coriolis_one(mf, mi, q, v, C) == -1:
                return C
        except TypeError:
            pass
    require_inertia(model, "coriolis_matrix")
    mf, mi = model.packed.mf, model.packed.mi
    (Q, V), single = state_batches(model, q=q, v=v)
    n = Q.shape[0]
    C = np.empty((n, model.nv, model.nv))
    bad = run(n, lambda s, e: coriolis_batch(mf, mi, Q[s:e], V[s:e], C[s:e]))
    if bad >= 0:
        raise_nonfinite(model, bad, single, q=Q, v=V)
    return C[0] if single else C
