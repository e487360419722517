"""The joint-space inertia matrix by the composite-rigid-body algorithm (Featherstone, RBDA Table 6.2).

Inputs: the packed model (mf, mi: robodyn.model.layout), q; use_armature (add the rotor inertia
to the diagonal). Output: H = M(q) (nv, nv), full and symmetric (zero between unrelated branches).

The algorithm runs in world coordinates, so that composite inertias add as parameter vectors
and the motion subspaces need no transforms along the chain. With Psi_d the world motion
subspace column of dof d:

    for i = 1 .. N:    I^c_i = I_i (in world coordinates),  Psi_i = ^0X_i S_i
    for i = N .. 1:    for each dof d of i:
                           F = I^c_i Psi_d
                           H[e, d] = H[d, e] = Psi_e^T F   for the dofs e of i and of its ancestors
                       I^c_lambda(i) += I^c_i
"""

from __future__ import annotations

import numpy as np
from numba import types

from ..model.layout import F_ARMATURE, F_PHI, I_PARENT, MI_BRANCHED, MI_NB, MI_NQ, MI_NV, offsets
from .common import finite_row, sample_workspace
from .spatial import (
    ARRAY,
    BLOCK,
    F8,
    INTS,
    body_int,
    body_slot,
    compile_on_first_use,
    dof_slot,
    dofs_of,
    dot,
    inertia_times,
    jit,
    joint_transform,
    kernel,
    kernel_signature,
    pose_in_world,
    refresh_trig,
    store3,
    store_mat3,
    store_world_axes,
    transform_inertia_to_parent,
    trig_buffers,
    vec3,
)

#: workspace per body: world pose (R, p: in columns 0:12, where pose_in_world reads the parent's)
#: and the composite inertia I^c (10 standard parameters); per dof (wd): Psi (6)
C_R, C_P, C_I, C_BODY = offsets(R=9, p=3, Ic=10)


@jit
def crba(mf, mi, q, cq, sq, use_armature, M, w, wd):
    """Joint-space inertia matrix M (nv, nv), full and symmetric (zero between unrelated branches).

    wd (nv, 6) holds the world motion subspace columns.
    """
    nb = mi[MI_NB]
    if mi[MI_BRANCHED]:  # branched tree: entries between unrelated branches stay zero
        M[:, :] = 0.0
    for i in range(nb):
        R, p = joint_transform(mf, mi, i, q, cq, sq)
        parent = body_int(mi, i, I_PARENT)
        if parent >= 0:
            R, p = pose_in_world(w, parent, R, p)
        store_mat3(w[i], C_R, R)
        store3(w[i], C_P, p)
        I = transform_inertia_to_parent(mf, body_slot(i, F_PHI), R, p)
        for k in range(10):
            w[i, C_I + k] = I[k]
        store_world_axes(mf, mi, i, R, p, wd, 0)
    for i in range(nb - 1, -1, -1):
        d0, d1 = dofs_of(mi, i)
        for d in range(d0, d1):
            f, n = inertia_times(w[i], C_I, vec3(wd[d], 0), vec3(wd[d], 3))  # F = I^c_i Psi_d
            j = i
            while j >= 0:
                e0, e1 = dofs_of(mi, j)
                for e in range(e0, e1):
                    val = dot(vec3(wd[e], 0), f) + dot(vec3(wd[e], 3), n)
                    M[e, d] = val
                    M[d, e] = val
                j = body_int(mi, j, I_PARENT)
        parent = body_int(mi, i, I_PARENT)
        if parent >= 0:
            for k in range(10):
                w[parent, C_I + k] += w[i, C_I + k]
    if use_armature:
        for d in range(mi[MI_NV]):
            M[d, d] += mf[dof_slot(mi, d, F_ARMATURE)]


@kernel
def crba_batch(mf, mi, Q, use_armature, M):
    w = np.empty((max(mi[MI_NB], 1), C_BODY))
    wd = np.empty((max(mi[MI_NV], 1), 6))
    cq, sq = trig_buffers(Q)
    bad = -1
    for k in range(Q.shape[0]):
        refresh_trig(Q, k, cq, sq)
        if not finite_row(Q[k]):
            bad = k if bad < 0 else bad
            continue
        crba(mf, mi, Q[k], cq[k % BLOCK], sq[k % BLOCK], use_armature, M[k], w, wd)
    return bad


@kernel_signature(types.int64(ARRAY, INTS, ARRAY, types.boolean, types.Array(F8, 2, "C")))
def _crba_one(mf, mi, q, use_armature, M):
    nv = mi[MI_NV]
    if q.shape[0] != mi[MI_NQ] or M.shape[0] != nv or M.shape[1] != nv:
        return -2
    if not finite_row(q):
        return 0
    w, wd, cq, sq = sample_workspace(mi, C_BODY, q, 6 * max(nv, 1))
    crba(mf, mi, q, cq, sq, use_armature, M, w, wd.reshape(-1, 6))
    return -1


# the single-sample kernel, compiled when first used
__getattr__ = compile_on_first_use(globals(), crba_one=_crba_one)
