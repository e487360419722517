"""Joint torque regressor Y(q, qd, qdd) with tau = Y phi for the standard parameters phi.

Body j's wrench f_j = I_j a_j + v_j x* I_j v_j is linear in its 10 parameters: f_j = A_j phi_j
with A_j (6 x 10). Then tau_d = S_d . sum over the subtree of d's body of X* f_j, so the block
of Y for body j and a dof d of an ancestor i (or j itself) is S_d^T X*_{j->i} A_j: A_j is
carried up the chain, column by column.

Inputs: the packed model (mf, mi: robodyn.model.layout), q, qd, qdd; with `convert`, maps (nb,
10, 10) from user-frame to kernel-frame parameters (PackedModel.parameter_maps). Output: Y (nv,
10 nb), the columns for phi in the user body frames (kernel frames without `convert`).
"""

from __future__ import annotations

import numpy as np
from numba import types

from ..model.layout import I_PARENT, MI_NB, MI_NQ, MI_NV
from .common import finite_row, sample_workspace
from .rnea import W_A, W_BODY, W_P, W_R, W_V, forward_pass
from .spatial import (
    ARRAY,
    BLOCK,
    F8,
    INTS,
    add,
    body_int,
    compile_on_first_use,
    cross_force,
    dof_axis,
    dofs_of,
    dot,
    force_to_parent,
    inertia_times,
    jit,
    kernel,
    kernel_signature,
    mat3,
    refresh_trig,
    store3,
    trig_buffers,
    vec3,
)


@jit
def regressor(mf, mi, q, cq, sq, qd, qdd, Y, w, blk, E, maps, convert, tmp):
    nb = mi[MI_NB]
    forward_pass(mf, mi, q, cq, sq, qd, qdd, 1.0, w)
    for j in range(nb):
        v, om = vec3(w[j], W_V), vec3(w[j], W_V + 3)
        av, aw = vec3(w[j], W_A), vec3(w[j], W_A + 3)
        for c in range(10):
            f, n = inertia_times(E[c], 0, av, aw)
            hv, hw = inertia_times(E[c], 0, v, om)
            gf, gn = cross_force(v, om, hv, hw)
            store3(blk[c], 0, add(f, gf))
            store3(blk[c], 3, add(n, gn))
        if convert:  # columns for the user-frame parameters: blk <- blk @ maps[j]
            for r in range(6):
                for c in range(10):
                    acc = 0.0
                    for k in range(10):
                        acc += blk[k, r] * maps[j, k, c]
                    tmp[c] = acc
                for c in range(10):
                    blk[c, r] = tmp[c]
        i = j
        while i >= 0:
            d0, d1 = dofs_of(mi, i)
            for d in range(d0, d1):
                sv, sw = dof_axis(mf, mi, i, d - d0)
                for c in range(10):
                    Y[d, 10 * j + c] = dot(sv, vec3(blk[c], 0)) + dot(sw, vec3(blk[c], 3))
            parent = body_int(mi, i, I_PARENT)
            if parent >= 0:
                R, p = mat3(w[i], W_R), vec3(w[i], W_P)
                for c in range(10):
                    f, n = force_to_parent(R, p, vec3(blk[c], 0), vec3(blk[c], 3))
                    store3(blk[c], 0, f)
                    store3(blk[c], 3, n)
            i = parent


@kernel
def regressor_batch(mf, mi, Q, V, A, maps, convert, Y):
    """Y (N, nv, >= 10 nb) for states Q, V, A: each sample's block is zeroed and its first 10 nb
    columns filled; returns the first sample with non-finite inputs or -1.

    With `convert`, the columns are for the parameters in the user body frames, maps[j] (10, 10)
    taking body j's user-frame parameters to its kernel-frame ones.
    """
    w = np.empty((max(mi[MI_NB], 1), W_BODY))
    blk = np.empty((10, 6))
    E = np.eye(10)
    tmp = np.empty(10)
    cq, sq = trig_buffers(Q)
    bad = -1
    for k in range(Q.shape[0]):
        refresh_trig(Q, k, cq, sq)
        if not (finite_row(Q[k]) and finite_row(V[k]) and finite_row(A[k])):
            bad = k if bad < 0 else bad
            continue
        Y[k] = 0.0
        regressor(mf, mi, Q[k], cq[k % BLOCK], sq[k % BLOCK], V[k], A[k], Y[k], w, blk, E, maps, convert, tmp)
    return bad


@kernel_signature(types.int64(ARRAY, INTS, ARRAY, ARRAY, ARRAY, types.Array(F8, 3, "C"), types.boolean,
                              types.Array(F8, 2, "C")))
def _regressor_one(mf, mi, q, qd, qdd, maps, convert, Y):
    """One sample: Y (nv, >= 10 nb) zeroed, then its first 10 nb columns filled (status as the
    other *_one kernels: robodyn.kernels.common)."""
    nv = mi[MI_NV]
    if (q.shape[0] != mi[MI_NQ] or qd.shape[0] != nv or qdd.shape[0] != nv or Y.shape[0] != nv
            or Y.shape[1] < 10 * mi[MI_NB]):
        return -2
    if not (finite_row(q) and finite_row(qd) and finite_row(qdd)):
        return 0
    w, scratch, cq, sq = sample_workspace(mi, W_BODY, q, 170)
    blk, E, tmp = scratch[:60].reshape(10, 6), scratch[60:160].reshape(10, 10), scratch[160:]
    E[:, :] = 0.0
    for c in range(10):
        E[c, c] = 1.0
    Y[:, :] = 0.0
    regressor(mf, mi, q, cq, sq, qd, qdd, Y, w, blk, E, maps, convert, tmp)
    return -1


# the single-sample kernel, compiled when first used
__getattr__ = compile_on_first_use(globals(), regressor_one=_regressor_one)
