"""Inverse dynamics (RNEA), mass matrix (CRBA) and forward dynamics (ABA), Featherstone style.

Spatial quantities are in kernel-frame coordinates (see model.layout), motions (v, w) and
forces (f, n), [linear; angular]. Gravity enters as a base acceleration of -g. Joint terms
(flags): JOINT_ARMATURE adds armature * qdd to each torque (and to M), JOINT_FRICTION adds
viscous * qd + coulomb * sign(qd).

Each *_batch kernel loops over samples, a block at a time (trigonometry first), with one
workspace; it returns the index of the first sample whose inputs are not finite (-1 when all
are) and skips that sample. *_one kernels compute one sample and return -2 on a size
mismatch, 0 on non-finite inputs and -1 on success.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types

from ..model.joints import FREE
from ..model.layout import (
    BF,
    BI,
    DF,
    F_ARMATURE,
    F_COULOMB,
    F_PHI,
    F_PRISMATIC,
    F_VISCOUS,
    HF,
    HI,
    I_CODE,
    I_IV,
    I_NV,
    I_PARENT,
)
from .spatial import (
    ARRAY,
    BLOCK,
    F8,
    I8,
    add,
    compile_on_first_use,
    cross,
    cross_force,
    cross_motion,
    dot,
    force_to_parent,
    inertia_times,
    jit,
    jit_signature,
    joint_axis,
    joint_motion,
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
    store_mat3,
    sub,
    transform_inertia_to_parent,
    trig_buffers,
    vec3,
    world_axis,
)
from .trig import sincos_block

JOINT_ARMATURE, JOINT_FRICTION = 1, 2


# Numba compiles a function once per distinct *literal* argument. Callers that would pass the
# constants False or 1.0 pass these run-time values instead, so that rnea and aba compile once.
@jit
def runtime_false(mi):
    return mi[0] < 0


@jit
def runtime_one(mi):
    return 1.0 + 0.0 * mi[0]


@jit
def finite_row(x):
    for j in range(x.shape[0]):
        if not math.isfinite(x[j]):
            return False
    return True


# an explicit signature: called with constant widths, numba would compile one copy per constant
@jit_signature(types.Tuple((types.Array(F8, 2, "C"), ARRAY, ARRAY, ARRAY))(types.Array(I8, 1, "C"), I8, ARRAY, I8))
def sample_workspace(mi, width, q, extra):
    """One allocation for a single-sample call: a (nb, width) workspace, `extra` more floats,
    and cos, sin of q."""
    nb, nq = max(mi[0], 1), q.shape[0]
    n = nb * width
    buf = np.empty(n + extra + 2 * nq)
    cq, sq = buf[n + extra : n + extra + nq], buf[n + extra + nq :]
    sincos_block(q, cq, sq)
    return buf[:n].reshape(nb, width), buf[n : n + extra], cq, sq


@jit
def dof_offset(mi, d):
    return HF + BF * mi[0] + DF * d


@jit
def friction_torque(mf, o, qd):
    s = 0.0 if qd == 0.0 else math.copysign(1.0, qd)
    return mf[o + F_VISCOUS] * qd + mf[o + F_COULOMB] * s


# ---------------------------------------------------------------- RNEA

# workspace columns per body
W_R, W_P, W_V, W_A, W_F = 0, 9, 12, 18, 24
W_BODY = 30


@jit
def forward_pass(mf, mi, q, cq, sq, qd, qdd, gravity_scale, w):
    """Per body: parent_T_body (R, p), velocity v and acceleration a (the base accelerating at
    -gravity_scale * g), into w; the force slots are zeroed for the backward pass."""
    g = vec3(mf, 0)
    for i in range(mi[0]):
        R, p = joint_transform(mf, mi, i, q, cq, sq)
        parent = mi[HI + BI * i + I_PARENT]
        if parent >= 0:
            v, om = motion_to_child(R, p, vec3(w[parent], W_V), vec3(w[parent], W_V + 3))
            av, aw = motion_to_child(R, p, vec3(w[parent], W_A), vec3(w[parent], W_A + 3))
        else:
            v = om = aw = (0.0, 0.0, 0.0)
            av = mul_mtv(R, scale(g, -gravity_scale))
        vj, wj, ajv, ajw = joint_motion(mf, mi, i, qd, qdd)
        v, om = add(v, vj), add(om, wj)
        cv, cw = cross_motion(v, om, vj, wj)
        store_mat3(w[i], W_R, R)
        store3(w[i], W_P, p)
        store3(w[i], W_V, v)
        store3(w[i], W_V + 3, om)
        store3(w[i], W_A, add(add(av, ajv), cv))
        store3(w[i], W_A + 3, add(add(aw, ajw), cw))
        for k in range(6):
            w[i, W_F + k] = 0.0


@jit
def rnea(mf, mi, q, cq, sq, qd, qdd, fext, use_fext, gravity_scale, joint_terms, tau, w):
    """tau = M qdd + C qd + gravity_scale * g - J^T fext (+ joint terms); fext (nb, 6) in kernel frames."""
    forward_pass(mf, mi, q, cq, sq, qd, qdd, gravity_scale, w)
    for i in range(mi[0] - 1, -1, -1):
        # the body's own wrench I a + v x* I v - fext, plus what its children passed on
        v, om = vec3(w[i], W_V), vec3(w[i], W_V + 3)
        o = HF + BF * i + F_PHI
        f, n = inertia_times(mf, o, vec3(w[i], W_A), vec3(w[i], W_A + 3))
        hv, hw = inertia_times(mf, o, v, om)
        gf, gn = cross_force(v, om, hv, hw)
        f, n = add(add(f, gf), vec3(w[i], W_F)), add(add(n, gn), vec3(w[i], W_F + 3))
        if use_fext:
            f, n = sub(f, vec3(fext[i], 0)), sub(n, vec3(fext[i], 3))
        b = HI + BI * i
        iv = mi[b + I_IV]
        if mi[b + I_NV] == 1:  # S^T f: the z force (prismatic) or the z moment (revolute)
            pr = mf[HF + BF * i + F_PRISMATIC]
            tau[iv] = pr * f[2] + (1.0 - pr) * n[2]
        else:
            store3(tau, iv, f)
            store3(tau, iv + 3, n)
        parent = mi[b + I_PARENT]
        if parent >= 0:
            fp, n_p = force_to_parent(mat3(w[i], W_R), vec3(w[i], W_P), f, n)
            for k in range(3):
                w[parent, W_F + k] += fp[k]
                w[parent, W_F + 3 + k] += n_p[k]
    if joint_terms:
        add_joint_terms(mf, mi, qd, qdd, joint_terms, tau)


@jit
def add_joint_terms(mf, mi, qd, qdd, joint_terms, tau):
    """tau += armature * qdd and/or viscous * qd + coulomb * sign(qd), per velocity dof."""
    for d in range(mi[2]):
        o = dof_offset(mi, d)
        if joint_terms & JOINT_ARMATURE:
            tau[d] += mf[o + F_ARMATURE] * qdd[d]
        if joint_terms & JOINT_FRICTION:
            tau[d] += friction_torque(mf, o, qd[d])


@kernel
def rnea_batch(mf, mi, Q, V, A, FE, use_fext, gravity_scale, joint_terms, TAU):
    w = np.empty((max(mi[0], 1), W_BODY))
    cq, sq = trig_buffers(Q)
    bad = -1
    for k in range(Q.shape[0]):
        refresh_trig(Q, k, cq, sq)
        if not (finite_row(Q[k]) and finite_row(V[k]) and finite_row(A[k])):
            bad = k if bad < 0 else bad
            continue
        rnea(mf, mi, Q[k], cq[k % BLOCK], sq[k % BLOCK], V[k], A[k], FE[k if use_fext else 0], use_fext,
             gravity_scale, joint_terms, TAU[k], w)
    return bad


ONE_SAMPLE = types.int64(ARRAY, types.Array(types.int64, 1, "C"), ARRAY, ARRAY, ARRAY, types.int64, ARRAY)


@kernel_signature(ONE_SAMPLE)
def _rnea_one(mf, mi, q, qd, qdd, joint_terms, tau):
    """One sample without external forces."""
    if q.shape[0] != mi[1] or qd.shape[0] != mi[2] or qdd.shape[0] != mi[2] or tau.shape[0] != mi[2]:
        return -2
    if not (finite_row(q) and finite_row(qd) and finite_row(qdd)):
        return 0
    w, fe, cq, sq = sample_workspace(mi, W_BODY, q, 6)
    rnea(mf, mi, q, cq, sq, qd, qdd, fe.reshape(1, 1, 6)[0], runtime_false(mi), runtime_one(mi), joint_terms, tau, w)
    return -1


# ---------------------------------------------------------------- CRBA

# CRBA runs in world coordinates, so that composite inertias add as parameter vectors.
# Workspace per body: world R (9), p (3), composite inertia (10); per dof: world Psi (6).
# (R, p) in columns 0:12, where pose_in_world reads the parent's.
C_R, C_P, C_I = 0, 9, 12
C_BODY = 22


@jit
def crba(mf, mi, q, cq, sq, use_armature, M, w, wd):
    """Joint-space inertia matrix M (nv, nv), full and symmetric (zero between unrelated branches).

    wd (nv, 6) holds the world motion subspace columns.
    """
    nb = mi[0]
    if mi[3]:  # branched tree: entries between unrelated branches stay zero
        M[:, :] = 0.0
    for i in range(nb):
        b = HI + BI * i
        R, p = joint_transform(mf, mi, i, q, cq, sq)
        parent = mi[b + I_PARENT]
        if parent >= 0:
            R, p = pose_in_world(w, parent, R, p)
        store_mat3(w[i], C_R, R)
        store3(w[i], C_P, p)
        I = transform_inertia_to_parent(mf, HF + BF * i + F_PHI, R, p)
        for k in range(10):
            w[i, C_I + k] = I[k]
        for c in range(mi[b + I_NV]):
            sv, sw = world_axis(mf, mi, i, c, R, p)
            d = mi[b + I_IV] + c
            store3(wd[d], 0, sv)
            store3(wd[d], 3, sw)
    for i in range(nb - 1, -1, -1):
        b = HI + BI * i
        for d in range(mi[b + I_IV], mi[b + I_IV] + mi[b + I_NV]):
            f, n = inertia_times(w[i], C_I, vec3(wd[d], 0), vec3(wd[d], 3))
            j = i
            while j >= 0:
                bj = HI + BI * j
                for e in range(mi[bj + I_IV], mi[bj + I_IV] + mi[bj + I_NV]):
                    val = dot(vec3(wd[e], 0), f) + dot(vec3(wd[e], 3), n)
                    M[e, d] = val
                    M[d, e] = val
                j = mi[bj + I_PARENT]
        parent = mi[b + I_PARENT]
        if parent >= 0:
            for k in range(10):
                w[parent, C_I + k] += w[i, C_I + k]
    if use_armature:
        for d in range(mi[2]):
            M[d, d] += mf[dof_offset(mi, d) + F_ARMATURE]


@kernel
def crba_batch(mf, mi, Q, use_armature, M):
    w = np.empty((max(mi[0], 1), C_BODY))
    wd = np.empty((max(mi[2], 1), 6))
    cq, sq = trig_buffers(Q)
    bad = -1
    for k in range(Q.shape[0]):
        refresh_trig(Q, k, cq, sq)
        if not finite_row(Q[k]):
            bad = k if bad < 0 else bad
            continue
        crba(mf, mi, Q[k], cq[k % BLOCK], sq[k % BLOCK], use_armature, M[k], w, wd)
    return bad


@kernel_signature(types.int64(ARRAY, types.Array(types.int64, 1, "C"), ARRAY, types.boolean,
                               types.Array(F8, 2, "C")))
def _crba_one(mf, mi, q, use_armature, M):
    if q.shape[0] != mi[1] or M.shape[0] != mi[2] or M.shape[1] != mi[2]:
        return -2
    if not finite_row(q):
        return 0
    w, wd, cq, sq = sample_workspace(mi, C_BODY, q, 6 * max(mi[2], 1))
    crba(mf, mi, q, cq, sq, use_armature, M, w, wd.reshape(-1, 6))
    return -1


# ---------------------------------------------------------------- ABA

# ABA runs in world coordinates (spatial vectors at the world origin), so that articulated
# inertias add without transforms. Workspace columns per body: world R, p, velocity v,
# velocity-product acceleration c, motion subspace Psi (1-DoF joints), articulated inertia
# blocks A, B, C ([[A, B], [B^T, C]], [linear; angular]), bias force pA, U = IA Psi, 1 / D, u,
# acceleration a.
# A and C are symmetric and stored as (xx, xy, xz, yy, yz, zz). (R, p) in columns 0:12 (pose_in_world).
A_R, A_P, A_V, A_C, A_PSI, A_IA, A_IB, A_IC, A_PA, A_U, A_DINV, A_UU, A_ACC = (
    0, 9, 12, 18, 24, 30, 36, 45, 51, 57, 63, 64, 65)
A_BODY = 71


@jit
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


@jit
def aba(mf, mi, q, cq, sq, qd, tau, fext, use_fext, joint_terms, qdd, w, m6, r6):
    """Forward dynamics qdd = M^-1 (tau - C qd - g + J^T fext - joint terms) in O(n), world frame."""
    nb = mi[0]
    for i in range(nb):
        b = HI + BI * i
        R, p = joint_transform(mf, mi, i, q, cq, sq)
        parent = mi[b + I_PARENT]
        if parent >= 0:
            R, p = pose_in_world(w, parent, R, p)
            vp, wp = vec3(w[parent], A_V), vec3(w[parent], A_V + 3)
        else:
            vp = wp = (0.0, 0.0, 0.0)
        iv = mi[b + I_IV]
        if mi[b + I_CODE] == FREE:
            vj, wj = motion_to_parent(R, p, vec3(qd, iv), vec3(qd, iv + 3))
        else:
            sv, sw = joint_axis(mf, i)
            psi_v, psi_w = motion_to_parent(R, p, sv, sw)
            store3(w[i], A_PSI, psi_v)
            store3(w[i], A_PSI + 3, psi_w)
            vj, wj = scale(psi_v, qd[iv]), scale(psi_w, qd[iv])
        cv, cw = cross_motion(vp, wp, vj, wj)
        v, om = add(vp, vj), add(wp, wj)
        I = transform_inertia_to_parent(mf, HF + BF * i + F_PHI, R, p)
        A, B, C = inertia_blocks(I)
        hv, hw = add(scale(v, I[0]), cross(om, (I[1], I[2], I[3]))), add(sym_mv(C, om), cross((I[1], I[2], I[3]), v))
        pf, pn = cross_force(v, om, hv, hw)
        if use_fext:
            ef, en = force_to_parent(R, p, vec3(fext[i], 0), vec3(fext[i], 3))
            pf, pn = sub(pf, ef), sub(pn, en)
        store_mat3(w[i], A_R, R)
        store3(w[i], A_P, p)
        store3(w[i], A_V, v)
        store3(w[i], A_V + 3, om)
        store3(w[i], A_C, cv)
        store3(w[i], A_C + 3, cw)
        store_sym(w[i], A_IA, A)
        store_mat3(w[i], A_IB, B)
        store_sym(w[i], A_IC, C)
        store3(w[i], A_PA, pf)
        store3(w[i], A_PA + 3, pn)
    for i in range(nb - 1, -1, -1):
        b = HI + BI * i
        parent = mi[b + I_PARENT]
        d0 = mi[b + I_IV]
        if mi[b + I_CODE] == FREE:
            # the articulated inertia passed on is zero and the bias force is tau in world coordinates
            if parent >= 0:
                ff, fn = force_to_parent(mat3(w[i], A_R), vec3(w[i], A_P), vec3(tau, d0), vec3(tau, d0 + 3))
                for k in range(3):
                    w[parent, A_PA + k] += ff[k]
                    w[parent, A_PA + 3 + k] += fn[k]
            continue
        A, B, C = sym6(w[i], A_IA), mat3(w[i], A_IB), sym6(w[i], A_IC)
        pf, pn = vec3(w[i], A_PA), vec3(w[i], A_PA + 3)
        sv, sw = vec3(w[i], A_PSI), vec3(w[i], A_PSI + 3)
        Uv, Uw = block_times(A, B, C, sv, sw)
        D = dot(sv, Uv) + dot(sw, Uw)
        u = tau[d0] - dot(sv, pf) - dot(sw, pn)
        o = dof_offset(mi, d0)
        if joint_terms & JOINT_ARMATURE:
            D += mf[o + F_ARMATURE]
        if joint_terms & JOINT_FRICTION:
            u -= friction_torque(mf, o, qd[d0])
        Dinv = 1.0 / D
        store3(w[i], A_U, Uv)
        store3(w[i], A_U + 3, Uw)
        w[i, A_DINV] = Dinv
        w[i, A_UU] = u
        if parent >= 0:
            A, B, C = sym_rank1_sub(A, Uv, Dinv), rank1_sub(B, Uv, Uw, Dinv), sym_rank1_sub(C, Uw, Dinv)
            ic_v, ic_w = block_times(A, B, C, vec3(w[i], A_C), vec3(w[i], A_C + 3))
            s = u * Dinv
            pa_f = add(add(pf, ic_v), scale(Uv, s))
            pa_n = add(add(pn, ic_w), scale(Uw, s))
            for k in range(6):
                w[parent, A_IA + k] += A[k]
                w[parent, A_IC + k] += C[k]
            for k in range(9):
                w[parent, A_IB + k] += B[k]
            for k in range(3):
                w[parent, A_PA + k] += pa_f[k]
                w[parent, A_PA + 3 + k] += pa_n[k]
    g = vec3(mf, 0)
    for i in range(nb):
        b = HI + BI * i
        parent = mi[b + I_PARENT]
        if parent >= 0:
            av, aw = vec3(w[parent], A_ACC), vec3(w[parent], A_ACC + 3)
        else:
            av, aw = scale(g, -1.0), (0.0, 0.0, 0.0)
        av, aw = add(av, vec3(w[i], A_C)), add(aw, vec3(w[i], A_C + 3))
        d0 = mi[b + I_IV]
        if mi[b + I_CODE] == FREE:
            # a = IA^-1 (tau in world - pA); qdd = the body-frame twist rate of a - a'
            R, p = mat3(w[i], A_R), vec3(w[i], A_P)
            tf, tn = force_to_parent(R, p, vec3(tau, d0), vec3(tau, d0 + 3))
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
                qdd[d0 + r] = dv[r]
                qdd[d0 + 3 + r] = dw[r]
            av, aw = a_v, a_w
        else:
            Uv, Uw = vec3(w[i], A_U), vec3(w[i], A_U + 3)
            acc = w[i, A_DINV] * (w[i, A_UU] - dot(Uv, av) - dot(Uw, aw))
            qdd[d0] = acc
            av, aw = add(av, scale(vec3(w[i], A_PSI), acc)), add(aw, scale(vec3(w[i], A_PSI + 3), acc))
        store3(w[i], A_ACC, av)
        store3(w[i], A_ACC + 3, aw)


@kernel
def aba_batch(mf, mi, Q, V, TAU, FE, use_fext, joint_terms, QDD):
    w = np.empty((max(mi[0], 1), A_BODY))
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
    if q.shape[0] != mi[1] or qd.shape[0] != mi[2] or tau.shape[0] != mi[2] or qdd.shape[0] != mi[2]:
        return -2
    if not (finite_row(q) and finite_row(qd) and finite_row(tau)):
        return 0
    w, scratch, cq, sq = sample_workspace(mi, A_BODY, q, 54)
    m6, r6, fe = scratch[:36].reshape(6, 6), scratch[36:48], scratch[48:].reshape(1, 1, 6)[0]
    aba(mf, mi, q, cq, sq, qd, tau, fe, runtime_false(mi), joint_terms, qdd, w, m6, r6)
    return -1


# single-sample kernels, compiled when first used
__getattr__ = compile_on_first_use(globals(), rnea_one=_rnea_one, crba_one=_crba_one, aba_one=_aba_one)
