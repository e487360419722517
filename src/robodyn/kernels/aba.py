"""Forward dynamics by the articulated-body algorithm (Featherstone, RBDA Table 7.1), O(n).

    qdd = M(q)^-1 (tau - C(q, qd) qd - g(q) + sum_i J_i^T f^x_i - joint terms)

Inputs: the packed model (mf, mi: robodyn.model.layout), q, qd, tau; f^x (nb, 6) the external
forces on the bodies [f; n] in kernel-frame coordinates (used when use_fext); joint_terms
(robodyn.kernels.common: the armature adds to D_i, the friction torque to u_i). Output: qdd (nv,).

The algorithm runs in world coordinates (spatial vectors at the world origin), so that
articulated inertias add without transforms: S_i, v_i, c_i, I^A_i, p^A_i, U_i and a_i are all
world-frame quantities.

    pass 1, i = 1 .. N:  v_i = v_lambda(i) + S_i qd_i,   c_i = v_i x S_i qd_i
                         I^A_i = I_i,   p^A_i = v_i x* I_i v_i - f^x_i
    pass 2, i = N .. 1:  U_i = I^A_i S_i,   D_i = S_i^T U_i,   u_i = tau_i - S_i^T p^A_i
                         I^a = I^A_i - U_i D_i^-1 U_i^T,   p^a = p^A_i + I^a c_i + U_i D_i^-1 u_i
                         I^A_lambda(i) += I^a,   p^A_lambda(i) += p^a
    pass 3, i = 1 .. N:  a' = a_lambda(i) + c_i   (a_0 = -a_g)
                         qdd_i = D_i^-1 (u_i - U_i^T a'),   a_i = a' + S_i qdd_i

A free joint (S_i = 1 in body coordinates, D_i 6x6) takes the same steps in closed form: it passes
I^a = 0 and p^a = tau_i to its parent (free_joint_to_parent) and a_i = (I^A_i)^-1 (tau_i - p^A_i)
(free_joint_acceleration). I^A is stored as the blocks [[A, B], [B^T, C]] ([linear; angular]),
A and C symmetric, as (xx, xy, xz, yy, yz, zz).
"""

from __future__ import annotations

import math

import numpy as np
from numba import types

from ..model.joints import FREE
from ..model.layout import F_ARMATURE, F_PHI, I_CODE, I_IV, I_PARENT, MF_GRAVITY, MI_NB, MI_NQ, MI_NV, offsets
from .common import (
    JOINT_ARMATURE,
    JOINT_FRICTION,
    ONE_SAMPLE,
    finite_row,
    friction_torque,
    runtime_false,
    sample_workspace,
)
from .spatial import (
    ARRAY,
    BLOCK,
    F8,
    I8,
    add,
    body_int,
    body_slot,
    compile_on_first_use,
    cross,
    cross_force,
    cross_motion,
    dof_slot,
    dot,
    force_to_parent,
    jit,
    jit_inline,
    jit_signature,
    joint_axis,
    joint_transform,
    kernel,
    kernel_signature,
    mat3,
    motion_to_child,
    motion_to_parent,
    mul_mtv,
    mul_mv,
    pose_in_world,
    refresh_trig,
    scale,
    store3,
    store6,
    store_mat3,
    sub,
    transform_inertia_to_parent,
    trig_buffers,
    vec3,
)

#: workspace per body: world pose (R, p: in columns 0:12, where pose_in_world reads the parent's),
#: v_i, c_i, S_i (1-DoF joints), I^A_i as blocks A, B, C, p^A_i, U_i, 1 / D_i, u_i, a_i
A_R, A_P, A_V, A_C, A_S, A_IA, A_IB, A_IC, A_PA, A_U, A_DINV, A_UU, A_ACC, A_BODY = offsets(
    R=9, p=3, v=6, c=6, S=6, IA_A=6, IA_B=9, IA_C=6, pA=6, U=6, Dinv=1, u=1, a=6)


@jit
def aba(mf, mi, q, cq, sq, qd, tau, fext, use_fext, joint_terms, qdd, w, m6, r6):
    """Joint accelerations qdd (nv,); w (nb, A_BODY) the workspace, m6 (6, 6) and r6 (12,) scratch
    for free joints."""
    nb = mi[MI_NB]
    for i in range(nb):  # pass 1: velocities, bias accelerations and bias forces
        R, p = joint_transform(mf, mi, i, q, cq, sq)
        parent = body_int(mi, i, I_PARENT)
        if parent >= 0:
            R, p = pose_in_world(w, parent, R, p)
            vp, wp = vec3(w[parent], A_V), vec3(w[parent], A_V + 3)
        else:
            vp = wp = (0.0, 0.0, 0.0)
        iv = body_int(mi, i, I_IV)
        if body_int(mi, i, I_CODE) == FREE:  # S_i qd_i: the body twist qd_i in world coordinates
            vj, wj = motion_to_parent(R, p, vec3(qd, iv), vec3(qd, iv + 3))
        else:
            sv, sw = joint_axis(mf, i)
            sv, sw = motion_to_parent(R, p, sv, sw)
            store6(w[i], A_S, sv, sw)
            vj, wj = scale(sv, qd[iv]), scale(sw, qd[iv])
        cv, cw = cross_motion(vp, wp, vj, wj)  # c_i = v_i x S_i qd_i = v_lambda(i) x S_i qd_i
        v, om = add(vp, vj), add(wp, wj)
        I = transform_inertia_to_parent(mf, body_slot(i, F_PHI), R, p)
        A, B, C = inertia_blocks(I)  # I^A_i = I_i
        h = (I[1], I[2], I[3])
        hv, hw = add(scale(v, I[0]), cross(om, h)), add(sym_mv(C, om), cross(h, v))  # I_i v_i
        pf, pn = cross_force(v, om, hv, hw)
        if use_fext:
            ef, en = force_to_parent(R, p, vec3(fext[i], 0), vec3(fext[i], 3))
            pf, pn = sub(pf, ef), sub(pn, en)
        store_mat3(w[i], A_R, R)
        store3(w[i], A_P, p)
        store6(w[i], A_V, v, om)
        store6(w[i], A_C, cv, cw)
        store_sym(w[i], A_IA, A)
        store_mat3(w[i], A_IB, B)
        store_sym(w[i], A_IC, C)
        store6(w[i], A_PA, pf, pn)
    for i in range(nb - 1, -1, -1):  # pass 2: articulated inertias and bias forces
        parent = body_int(mi, i, I_PARENT)
        d = body_int(mi, i, I_IV)
        if body_int(mi, i, I_CODE) == FREE:
            free_joint_to_parent(w, i, parent, tau, d)
            continue
        A, B, C = sym6(w[i], A_IA), mat3(w[i], A_IB), sym6(w[i], A_IC)
        pf, pn = vec3(w[i], A_PA), vec3(w[i], A_PA + 3)
        sv, sw = vec3(w[i], A_S), vec3(w[i], A_S + 3)
        Uv, Uw = block_times(A, B, C, sv, sw)  # U_i = I^A_i S_i
        D = dot(sv, Uv) + dot(sw, Uw)  # D_i = S_i^T U_i
        u = tau[d] - dot(sv, pf) - dot(sw, pn)  # u_i = tau_i - S_i^T p^A_i
        if joint_terms & JOINT_ARMATURE:
            D += mf[dof_slot(mi, d, F_ARMATURE)]
        if joint_terms & JOINT_FRICTION:
            u -= friction_torque(mf, mi, d, qd[d])
        Dinv = 1.0 / D
        store6(w[i], A_U, Uv, Uw)
        w[i, A_DINV] = Dinv
        w[i, A_UU] = u
        if parent >= 0:  # I^a = I^A_i - U_i D_i^-1 U_i^T, p^a = p^A_i + I^a c_i + U_i D_i^-1 u_i
            A, B, C = sym_rank1_sub(A, Uv, Dinv), rank1_sub(B, Uv, Uw, Dinv), sym_rank1_sub(C, Uw, Dinv)
            ic_v, ic_w = block_times(A, B, C, vec3(w[i], A_C), vec3(w[i], A_C + 3))
            s = u * Dinv
            pa_f, pa_n = add(add(pf, ic_v), scale(Uv, s)), add(add(pn, ic_w), scale(Uw, s))
            for k in range(6):  # added to the parent's I^A and p^A
                w[parent, A_IA + k] += A[k]
                w[parent, A_IC + k] += C[k]
            for k in range(9):
                w[parent, A_IB + k] += B[k]
            for k in range(3):
                w[parent, A_PA + k] += pa_f[k]
                w[parent, A_PA + 3 + k] += pa_n[k]
    g = vec3(mf, MF_GRAVITY)
    for i in range(nb):  # pass 3: accelerations
        parent = body_int(mi, i, I_PARENT)
        if parent >= 0:
            av, aw = vec3(w[parent], A_ACC), vec3(w[parent], A_ACC + 3)
        else:
            av, aw = scale(g, -1.0), (0.0, 0.0, 0.0)  # a_0 = -a_g
        av, aw = add(av, vec3(w[i], A_C)), add(aw, vec3(w[i], A_C + 3))  # a'
        d = body_int(mi, i, I_IV)
        if body_int(mi, i, I_CODE) == FREE:
            av, aw = free_joint_acceleration(w, i, tau, d, av, aw, qdd, m6, r6)
        else:
            Uv, Uw = vec3(w[i], A_U), vec3(w[i], A_U + 3)
            acc = w[i, A_DINV] * (w[i, A_UU] - dot(Uv, av) - dot(Uw, aw))  # qdd_i = D_i^-1 (u_i - U_i^T a')
            qdd[d] = acc
            av, aw = add(av, scale(vec3(w[i], A_S), acc)), add(aw, scale(vec3(w[i], A_S + 3), acc))
        store6(w[i], A_ACC, av, aw)


# ---------------------------------------------------------------- the free joint's steps


@jit_inline
def free_joint_to_parent(w, i, parent, tau, d):
    """Pass 2 for a free joint: S_i has full rank, so I^a = I^A_i - U_i D_i^-1 U_i^T = 0 and
    p^a = p^A_i + U_i D_i^-1 u_i = tau_i (in world coordinates): only the joint's wrench reaches the parent."""
    if parent >= 0:
        ff, fn = force_to_parent(mat3(w[i], A_R), vec3(w[i], A_P), vec3(tau, d), vec3(tau, d + 3))
        for k in range(3):
            w[parent, A_PA + k] += ff[k]
            w[parent, A_PA + 3 + k] += fn[k]


@jit_inline
def free_joint_acceleration(w, i, tau, d, av, aw, qdd, m6, r6):
    """Pass 3 for a free joint: a_i = (I^A_i)^-1 (tau_i - p^A_i) in world coordinates (a Cholesky
    solve in m6, r6), returned; qdd_i = S_i^-1 (a_i - a'), the body-frame rate of the twist, into qdd."""
    R, p = mat3(w[i], A_R), vec3(w[i], A_P)
    tf, tn = force_to_parent(R, p, vec3(tau, d), vec3(tau, d + 3))
    sym_index = (0, 1, 2, 1, 3, 4, 2, 4, 5)
    for r in range(3):
        for c in range(3):
            m6[r, c] = w[i, A_IA + sym_index[3 * r + c]]
            m6[r, 3 + c] = w[i, A_IB + 3 * r + c]
            m6[3 + r, c] = w[i, A_IB + 3 * c + r]
            m6[3 + r, 3 + c] = w[i, A_IC + sym_index[3 * r + c]]
        r6[r] = tf[r] - w[i, A_PA + r]
        r6[3 + r] = tn[r] - w[i, A_PA + 3 + r]
    cholesky_solve6(m6, r6, r6[6:])
    a_v, a_w = vec3(r6, 6), vec3(r6, 9)
    dv, dw = motion_to_child(R, p, sub(a_v, av), sub(a_w, aw))
    for r in range(3):
        qdd[d + r] = dv[r]
        qdd[d + 3 + r] = dw[r]
    return a_v, a_w


# ---------------------------------------------------------------- articulated inertias as 3x3 blocks


@jit_inline
def sym6(a, o):
    """A symmetric 3x3 matrix stored at a[o:o+6] as (xx, xy, xz, yy, yz, zz)."""
    return (a[o], a[o + 1], a[o + 2], a[o + 3], a[o + 4], a[o + 5])


@jit
def sym_mv(S, x):
    """S @ x for a symmetric S (6-tuple)."""
    return (S[0] * x[0] + S[1] * x[1] + S[2] * x[2],
            S[1] * x[0] + S[3] * x[1] + S[4] * x[2],
            S[2] * x[0] + S[4] * x[1] + S[5] * x[2])


@jit
def sym_rank1_sub(S, x, s):
    """S - s x x^T for a symmetric S (6-tuple)."""
    return (S[0] - s * x[0] * x[0], S[1] - s * x[0] * x[1], S[2] - s * x[0] * x[2],
            S[3] - s * x[1] * x[1], S[4] - s * x[1] * x[2], S[5] - s * x[2] * x[2])


@jit
def rank1_sub(M, x, y, s):
    """M - s x y^T for a general 3x3 M (9-tuple)."""
    return (
        M[0] - s * x[0] * y[0], M[1] - s * x[0] * y[1], M[2] - s * x[0] * y[2],
        M[3] - s * x[1] * y[0], M[4] - s * x[1] * y[1], M[5] - s * x[1] * y[2],
        M[6] - s * x[2] * y[0], M[7] - s * x[2] * y[1], M[8] - s * x[2] * y[2],
    )


@jit
def block_times(A, B, C, v, w):
    """[[A, B], [B^T, C]] (v, w) with A, C symmetric (6-tuples) and B a 9-tuple."""
    return add(sym_mv(A, v), mul_mv(B, w)), add(mul_mtv(B, v), sym_mv(C, w))


@jit_signature(types.none(ARRAY, I8, types.UniTuple(F8, 6)))
def store_sym(w, o, S):
    for k in range(6):
        w[o + k] = S[k]


@jit
def inertia_blocks(a):
    """Spatial inertia blocks (m 1, -[h]x, I) of standard parameters a (10-tuple): symmetric, 9, symmetric."""
    m, hx, hy, hz = a[0], a[1], a[2], a[3]
    A = (m, 0.0, 0.0, m, 0.0, m)
    B = (0.0, hz, -hy, -hz, 0.0, hx, hy, -hx, 0.0)  # -[h]x
    C = (a[4], a[5], a[7], a[6], a[8], a[9])
    return A, B, C


@jit
def cholesky_solve6(M, rhs, out):
    """Solve the symmetric positive definite 6x6 system M x = rhs into out (M overwritten)."""
    for j in range(6):
        s = M[j, j]
        for k in range(j):
            s -= M[j, k] * M[j, k]
        s = math.sqrt(s)
        M[j, j] = s
        for i in range(j + 1, 6):
            t = M[i, j]
            for k in range(j):
                t -= M[i, k] * M[j, k]
            M[i, j] = t / s
    for i in range(6):
        t = rhs[i]
        for k in range(i):
            t -= M[i, k] * out[k]
        out[i] = t / M[i, i]
    for i in range(5, -1, -1):
        t = out[i]
        for k in range(i + 1, 6):
            t -= M[k, i] * out[k]
        out[i] = t / M[i, i]


# ---------------------------------------------------------------- kernels called from Python


@kernel
def aba_batch(mf, mi, Q, V, TAU, FE, use_fext, joint_terms, QDD):
    w = np.empty((max(mi[MI_NB], 1), A_BODY))
    m6, r6 = np.empty((6, 6)), np.empty(12)
    cq, sq = trig_buffers(Q)
    bad = -1
    for k in range(Q.shape[0]):
        refresh_trig(Q, k, cq, sq)
        if not (finite_row(Q[k]) and finite_row(V[k]) and finite_row(TAU[k])):
            bad = k if bad < 0 else bad
            continue
        aba(mf, mi, Q[k], cq[k % BLOCK], sq[k % BLOCK], V[k], TAU[k], FE[k if use_fext else 0], use_fext, joint_terms,
            QDD[k], w, m6, r6)
    return bad


@kernel_signature(ONE_SAMPLE)
def _aba_one(mf, mi, q, qd, tau, joint_terms, qdd):
    nq, nv = mi[MI_NQ], mi[MI_NV]
    if q.shape[0] != nq or qd.shape[0] != nv or tau.shape[0] != nv or qdd.shape[0] != nv:
        return -2
    if not (finite_row(q) and finite_row(qd) and finite_row(tau)):
        return 0
    w, scratch, cq, sq = sample_workspace(mi, A_BODY, q, 54)
    m6, r6, fe = scratch[:36].reshape(6, 6), scratch[36:48], scratch[48:].reshape(1, 1, 6)[0]
    aba(mf, mi, q, cq, sq, qd, tau, fe, runtime_false(mi), joint_terms, qdd, w, m6, r6)
    return -1


# the single-sample kernel, compiled when first used
__getattr__ = compile_on_first_use(globals(), aba_one=_aba_one)
