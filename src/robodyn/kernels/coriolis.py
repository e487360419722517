"""Coriolis matrix C(q, qd) with C qd = Coriolis/centripetal torques and Mdot - 2C skew-symmetric.

With J_k the world-frame Jacobian of body k and I_k its world-frame spatial inertia,
    C = sum_k J_k^T (I_k Jdot_k + B_k J_k),  B(I, v) = 1/2 [(v x*) I + (I v) xbar* - I (v x)]
(Echeandia and Wensing 2021), where (f xbar*) u = u x* f. The sums over subtrees become
composites Ic, Bc accumulated leaf to root, and for a dof d of body j and a dof e of an
ancestor body (or of j itself):
    C[e, d] = Psi_e . (Ic_j Psidot_d + Bc_j Psi_d)
    C[d, e] = Psidot_e . (Ic_j Psi_d) + Psi_e . (Bc_j^T Psi_d)
with Psi the world motion subspace columns and Psidot = v_body x Psi.

Inputs: the packed model (mf, mi: robodyn.model.layout), q, qd. Output: C (nv, nv), zero
between unrelated branches.
"""

from __future__ import annotations

import numpy as np
from numba import types

from ..model.layout import F_PHI, I_PARENT, MI_BRANCHED, MI_NB, MI_NQ, MI_NV, offsets
from .common import finite_row, sample_workspace
from .spatial import (
    ARRAY,
    BLOCK,
    F8,
    INTS,
    add,
    body_int,
    body_slot,
    compile_on_first_use,
    cross_force,
    cross_motion,
    dofs_of,
    dot,
    free_axis,
    inertia_times,
    jit,
    joint_motion,
    joint_transform,
    kernel,
    kernel_signature,
    motion_to_child,
    motion_to_parent,
    pose_in_world,
    refresh_trig,
    scale,
    store3,
    store_mat3,
    sub,
    transform_inertia_to_parent,
    trig_buffers,
    vec3,
    world_axis,
)

#: workspace per body: world pose (R, p: in columns 0:12, where pose_in_world reads the parent's),
#: the body velocity in body coordinates, the composite world inertia Ic and Bc (6x6, row-major)
K_R, K_P, K_V, K_I, K_B, K_BODY = offsets(R=9, p=3, v=6, Ic=10, Bc=36)
#: workspace per dof: Psi, Psidot
K_PSI, K_PSID, K_DOF = offsets(Psi=6, Psidot=6)


@jit
def matvec6(w, o, v, om, transpose, out):
    """(6x6 matrix stored row-major at w[o:o+36], or its transpose) times the motion (v, om)."""
    x = (v[0], v[1], v[2], om[0], om[1], om[2])
    for r in range(6):
        s = 0.0
        for c in range(6):
            s += (w[o + 6 * c + r] if transpose else w[o + 6 * r + c]) * x[c]
        out[r] = s
    return (out[0], out[1], out[2]), (out[3], out[4], out[5])


@jit
def coriolis(mf, mi, q, cq, sq, qd, C, w, wd, s6):
    nb = mi[MI_NB]
    if mi[MI_BRANCHED]:  # branched tree: entries between unrelated branches stay zero (a chain writes every entry)
        C[:, :] = 0.0
    for i in range(nb):
        R, p = joint_transform(mf, mi, i, q, cq, sq)
        parent = body_int(mi, i, I_PARENT)
        if parent >= 0:
            v, om = motion_to_child(R, p, vec3(w[parent], K_V), vec3(w[parent], K_V + 3))
            R, p = pose_in_world(w, parent, R, p)
        else:
            v = om = (0.0, 0.0, 0.0)
        vj, wj, _, _ = joint_motion(mf, mi, i, qd, qd)
        v, om = add(v, vj), add(om, wj)
        store_mat3(w[i], K_R, R)
        store3(w[i], K_P, p)
        store3(w[i], K_V, v)
        store3(w[i], K_V + 3, om)
        # world-frame quantities: velocity at the world origin, inertia, motion subspace
        vw, ww = motion_to_parent(R, p, v, om)
        Iw = transform_inertia_to_parent(mf, body_slot(i, F_PHI), R, p)
        for k in range(10):
            w[i, K_I + k] = Iw[k]
        d0, d1 = dofs_of(mi, i)
        for d in range(d0, d1):
            sv, sw = world_axis(mf, mi, i, d - d0, R, p)
            store3(wd[d], K_PSI, sv)
            store3(wd[d], K_PSI + 3, sw)
            dv, dw = cross_motion(vw, ww, sv, sw)
            store3(wd[d], K_PSID, dv)
            store3(wd[d], K_PSID + 3, dw)
        # B(I, v) column by column: B e = 1/2 [v x* (I e) + e x* (I v) - I (v x e)]
        Iv_f, Iv_n = inertia_times(w[i], K_I, vw, ww)
        for c in range(6):
            ev, ew = free_axis(c)
            f1, n1 = inertia_times(w[i], K_I, ev, ew)
            f1, n1 = cross_force(vw, ww, f1, n1)
            f2, n2 = cross_force(ev, ew, Iv_f, Iv_n)
            cv, cw = cross_motion(vw, ww, ev, ew)
            f3, n3 = inertia_times(w[i], K_I, cv, cw)
            col_f, col_n = scale(sub(add(f1, f2), f3), 0.5), scale(sub(add(n1, n2), n3), 0.5)
            for r in range(3):
                w[i, K_B + 6 * r + c] = col_f[r]
                w[i, K_B + 6 * (3 + r) + c] = col_n[r]
    for j in range(nb - 1, -1, -1):
        d0, d1 = dofs_of(mi, j)
        for d in range(d0, d1):
            sv, sw = vec3(wd[d], K_PSI), vec3(wd[d], K_PSI + 3)
            dv, dw = vec3(wd[d], K_PSID), vec3(wd[d], K_PSID + 3)
            a_f, a_n = inertia_times(w[j], K_I, dv, dw)
            b_f, b_n = matvec6(w[j], K_B, sv, sw, False, s6)
            f1, n1 = add(a_f, b_f), add(a_n, b_n)
            for e in range(d0, d1):
                C[e, d] = dot(vec3(wd[e], K_PSI), f1) + dot(vec3(wd[e], K_PSI + 3), n1)
            a = body_int(mi, j, I_PARENT)
            if a >= 0:  # the entries with ancestor dofs need Ic Psi_d and Bc^T Psi_d
                f2, n2 = inertia_times(w[j], K_I, sv, sw)
                f3, n3 = matvec6(w[j], K_B, sv, sw, True, s6)
            while a >= 0:
                e0, e1 = dofs_of(mi, a)
                for e in range(e0, e1):
                    pe_v, pe_w = vec3(wd[e], K_PSI), vec3(wd[e], K_PSI + 3)
                    C[e, d] = dot(pe_v, f1) + dot(pe_w, n1)
                    C[d, e] = (dot(vec3(wd[e], K_PSID), f2) + dot(vec3(wd[e], K_PSID + 3), n2)
                               + dot(pe_v, f3) + dot(pe_w, n3))
                a = body_int(mi, a, I_PARENT)
        parent = body_int(mi, j, I_PARENT)
        if parent >= 0:
            for k in range(10):
                w[parent, K_I + k] += w[j, K_I + k]
            for k in range(36):
                w[parent, K_B + k] += w[j, K_B + k]


@kernel
def coriolis_batch(mf, mi, Q, V, C):
    w = np.empty((max(mi[MI_NB], 1), K_BODY))
    wd = np.empty((max(mi[MI_NV], 1), K_DOF))
    s6 = np.empty(6)
    cq, sq = trig_buffers(Q)
    bad = -1
    for k in range(Q.shape[0]):
        refresh_trig(Q, k, cq, sq)
        if not (finite_row(Q[k]) and finite_row(V[k])):
            bad = k if bad < 0 else bad
            continue
        coriolis(mf, mi, Q[k], cq[k % BLOCK], sq[k % BLOCK], V[k], C[k], w, wd, s6)
    return bad


@kernel_signature(types.int64(ARRAY, INTS, ARRAY, ARRAY, types.Array(F8, 2, "C")))
def _coriolis_one(mf, mi, q, qd, C):
    """One sample (status as the other *_one kernels: robodyn.kernels.common)."""
    nv = mi[MI_NV]
    if q.shape[0] != mi[MI_NQ] or qd.shape[0] != nv or C.shape[0] != nv or C.shape[1] != nv:
        return -2
    if not (finite_row(q) and finite_row(qd)):
        return 0
    nd = max(nv, 1) * K_DOF
    w, scratch, cq, sq = sample_workspace(mi, K_BODY, q, nd + 6)
    coriolis(mf, mi, q, cq, sq, qd, C, w, scratch[:nd].reshape(-1, K_DOF), scratch[nd:])
    return -1


# the single-sample kernel, compiled when first used
__getattr__ = compile_on_first_use(globals(), coriolis_one=_coriolis_one)
