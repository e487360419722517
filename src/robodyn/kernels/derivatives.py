"""Analytical derivatives of inverse and forward dynamics, of one simulation step, and of a frame Jacobian.

RNEA derivatives (Carpentier and Mansard, "Analytical derivatives of rigid body dynamics
algorithms", RSS 2018), in world coordinates: every spatial quantity is at the world origin, so
that a subtree's inertias, forces and velocity terms add without transforms. For body i with
parent p, world motion subspace columns Psi_k, velocity v_i and acceleration a_i (the base
accelerating at -g):

    dV_k  = v_p x Psi_k                     for a body j in the subtree of k's body, d v_j/dq_k and
    dA_k  = a_p x Psi_k + v_p x dV_k        d a_j/dq_k are these plus the rigid turn Psi_k x (v_j, a_j),
    dAv_k = dV_k + v_i x Psi_k              and d a_j/dqd_k = dAv_k + Psi_k x v_j
    f_i   = I_i a_i + v_i x* I_i v_i - f_ext_i,            F_i = sum of f over the subtree of i
    B_i   = (v_i x*) I_i - I_i (v_i x) + (I_i v_i) xbar*,  (h xbar*) u = u x* h

(the rigid turns cancel in Psi_d . F, which is invariant under a motion of the whole subtree).

With Ic, Bc, F the subtree sums at the deeper body of a pair (dof d of body i, dof k):

    k in i or an ancestor of i:   dtau_d/dq_k = Psi_d . (Ic_i dA_k + Bc_i dV_k)
                                  dtau_d/dv_k = Psi_d . (Ic_i dAv_k + Bc_i Psi_k)
    k in a descendant j of i:     dtau_d/dq_k = Psi_d . (Psi_k x* F_j + Ic_j dA_k + Bc_j dV_k)
                                  dtau_d/dv_k = Psi_d . (Ic_j dAv_k + Bc_j Psi_k)

and M[d, k] = Psi_d . Ic Psi_k. A perturbation of a free joint's configuration is the local
(body-frame) one, M(q + dq) = M(q) exp(dq), whose world screw is the joint's Psi column: the
formulas hold for it unchanged. B is stored as 12 numbers (see `bias_matrix`).

ABA derivatives: dqdd/dq = -M^-1 dtau/dq and dqdd/dv = -M^-1 dtau/dv at a = qdd, dqdd/dtau =
M^-1, with M = L^T D L factorised along the tree (Featherstone's LTDL). The sweeps run at qdd = 0,
which gives M, dtau/dv and the bias torques; qdd = M^-1 (tau - bias) then adds the terms of
dtau/dq that depend on it (add_accelerations), so no separate ABA is needed.

Step derivatives chain these through robodyn.kernels.simulation's semi-implicit Euler update and
RK4 step, in the tangent space of the state (dq, dv) with free joints perturbed locally.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import types, uint64

from ..model.joints import FREE
from ..model.layout import (
    F_ARMATURE,
    F_PHI,
    F_VISCOUS,
    I_CODE,
    I_IQ,
    I_IV,
    I_PARENT,
    MF_GRAVITY,
    MI_BRANCHED,
    MI_NB,
    MI_NQ,
    MI_NV,
    offsets,
)
from . import simulation as sim
from .aba import A_BODY
from .common import JOINT_ARMATURE, JOINT_FRICTION, finite_row, friction_torque
from .spatial import (
    ARRAY,
    BLOCK,
    F8,
    I8,
    MAT3,
    VEC3,
    add,
    body_int,
    body_slot,
    compile_on_first_use,
    cross,
    cross_force,
    cross_motion,
    dof_slot,
    dofs_of,
    dot,
    force_to_parent,
    inertia_times,
    jit,
    jit_inline,
    jit_signature,
    joint_transform,
    kernel,
    kernel_signature,
    mat3,
    mul_mm,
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
    world_axis,
)
from .trig import sincos_block

# workspace per body: world pose R, p; velocity v; acceleration a; composite inertia Ic (10
# standard parameters), composite B (hf, S, hn: 12), composite force F (Ic, Bc, F contiguous);
# the body's own inertia I; an added acceleration da and its subtree force dF (add_accelerations)
D_R, D_P, D_V, D_A, D_I, D_B, D_F, D_I0, D_DA, D_DF, D_BODY = offsets(
    R=9, p=3, v=6, a=6, Ic=10, Bc=12, F=6, I=10, da=6, dF=6)
# workspace per dof: Psi, dV, dA, dAv (6 each); Ic Psi (6) and Bc^T Psi (its angular part, 3)
G_S, G_DV, G_DA, G_DAV, G_Y, G_Z, G_DOF = offsets(Psi=6, dV=6, dA=6, dAv=6, Y=6, Z=3)


# ---------------------------------------------------------------- small helpers


@jit
def skew(x):
    """[x]x as a 9-tuple."""
    return (0.0, -x[2], x[1], x[2], 0.0, -x[0], -x[1], x[0], 0.0)


@jit
def sym_times(S, x):
    """S x for a symmetric S stored as (xx, xy, xz, yy, yz, zz)."""
    return (S[0] * x[0] + S[1] * x[1] + S[2] * x[2],
            S[1] * x[0] + S[3] * x[1] + S[4] * x[2],
            S[2] * x[0] + S[4] * x[1] + S[5] * x[2])


@jit_signature(F8(ARRAY, I8, VEC3, VEC3))
def dot6(w, o, f, n):
    """The stored 6-vector w[o:o+6] dotted with the pair (f, n)."""
    return w[o] * f[0] + w[o + 1] * f[1] + w[o + 2] * f[2] + w[o + 3] * n[0] + w[o + 4] * n[1] + w[o + 5] * n[2]


@jit
def bias_matrix(I, v, om):
    """B = (v x*) I - I (v x) + (I v) xbar* of a world inertia I (10 standard parameters) moving
    with (v, om), as (hf, S, hn): (hf, hn) = I v and

        B (u, uw) = (-2 hf x uw, S uw - hn x uw),   S = 2 (v.c) 1 - c v^T - v c^T + [om]x J - J [om]x

    symmetric (xx, xy, xz, yy, yz, zz), with c the first moment and J the inertia about the origin.
    B does not act on the linear part of a motion."""
    m, c = I[0], (I[1], I[2], I[3])
    J = (I[4], I[5], I[7], I[5], I[6], I[8], I[7], I[8], I[9])
    hf = sub(scale(v, m), cross(c, om))
    hn = add(mul_mv(J, om), cross(c, v))
    K = mul_mm(skew(om), J)
    vc = 2.0 * dot(v, c)
    S = (vc - 2.0 * c[0] * v[0] + 2.0 * K[0], K[1] + K[3] - c[0] * v[1] - v[0] * c[1],
         K[2] + K[6] - c[0] * v[2] - v[0] * c[2], vc - 2.0 * c[1] * v[1] + 2.0 * K[4],
         K[5] + K[7] - c[1] * v[2] - v[1] * c[2], vc - 2.0 * c[2] * v[2] + 2.0 * K[8])
    return hf, S, hn


@jit_signature(types.UniTuple(VEC3, 2)(ARRAY, I8, VEC3))
def bias_times(w, o, uw):
    """B u for the B stored at w[o:o+12] (only the angular part uw of u matters)."""
    hf, hn = vec3(w, o), vec3(w, o + 9)
    S = (w[o + 3], w[o + 4], w[o + 5], w[o + 6], w[o + 7], w[o + 8])
    return scale(cross(hf, uw), -2.0), sub(sym_times(S, uw), cross(hn, uw))


@jit_signature(VEC3(ARRAY, I8, VEC3, VEC3))
def bias_transpose_times(w, o, sv, sw):
    """The angular part of B^T (sv, sw) for the B stored at w[o:o+12] (its linear part is zero)."""
    hf, hn = vec3(w, o), vec3(w, o + 9)
    S = (w[o + 3], w[o + 4], w[o + 5], w[o + 6], w[o + 7], w[o + 8])
    return add(add(scale(cross(hf, sv), 2.0), cross(hn, sw)), sym_times(S, sw))


# ---------------------------------------------------------------- RNEA derivatives


@jit
def forward_sweep(mf, mi, q, cq, sq, qd, qdd, fext, use_fext, w, wd):
    """Root to leaf, per body: world pose, v, a (then body_forces); per dof: Psi, dV, dA, dAv.
    w (nb * D_BODY) and wd (nv * G_DOF) are flat: body i at D_BODY * i, dof d at G_DOF * d."""
    g = vec3(mf, MF_GRAVITY)
    zero = (0.0, 0.0, 0.0)
    for i in range(mi[MI_NB]):
        o = D_BODY * i
        R, p = joint_transform(mf, mi, i, q, cq, sq)
        parent = body_int(mi, i, I_PARENT)
        if parent >= 0:
            op = D_BODY * parent
            Rp = mat3(w, op + D_R)
            R, p = mul_mm(Rp, R), add(vec3(w, op + D_P), mul_mv(Rp, p))
            vp, wp = vec3(w, op + D_V), vec3(w, op + D_V + 3)
            ap, awp = vec3(w, op + D_A), vec3(w, op + D_A + 3)
        else:
            vp, wp, ap, awp = zero, zero, scale(g, -1.0), zero
        store_mat3(w, o + D_R, R)
        store3(w, o + D_P, p)
        d0, d1 = dofs_of(mi, i)
        v, om = vp, wp
        for d in range(d0, d1):
            sv, sw = world_axis(mf, mi, i, d - d0, R, p)
            store6(wd, G_DOF * d + G_S, sv, sw)
            v, om = add(v, scale(sv, qd[d])), add(om, scale(sw, qd[d]))
        a, aw = ap, awp
        for d in range(d0, d1):
            od = G_DOF * d
            sv, sw = vec3(wd, od + G_S), vec3(wd, od + G_S + 3)
            dvv, dvw = cross_motion(vp, wp, sv, sw)
            ev, ew = cross_motion(v, om, sv, sw)  # Psi dot
            av1, aw1 = cross_motion(ap, awp, sv, sw)
            av2, aw2 = cross_motion(vp, wp, dvv, dvw)
            store6(wd, od + G_DV, dvv, dvw)
            store6(wd, od + G_DA, add(av1, av2), add(aw1, aw2))
            store6(wd, od + G_DAV, add(dvv, ev), add(dvw, ew))
            a = add(a, add(scale(sv, qdd[d]), scale(ev, qd[d])))
            aw = add(aw, add(scale(sw, qdd[d]), scale(ew, qd[d])))
        store6(w, o + D_V, v, om)
        store6(w, o + D_A, a, aw)
        body_forces(mf, i, R, p, fext, use_fext, w)


@jit
def body_forces(mf, i, R, p, fext, use_fext, w):
    """Body i's world inertia I, its B and its force f = I a + v x* I v - f_ext, from the pose (R, p)
    and the motion stored in w; the added-force slot dF is zeroed."""
    o = D_BODY * i
    v, om, a, aw = vec3(w, o + D_V), vec3(w, o + D_V + 3), vec3(w, o + D_A), vec3(w, o + D_A + 3)
    I = transform_inertia_to_parent(mf, body_slot(i, F_PHI), R, p)
    for k in range(10):
        w[o + D_I + k] = I[k]
        w[o + D_I0 + k] = I[k]
    for k in range(6):
        w[o + D_DF + k] = 0.0
    hf, S, hn = bias_matrix(I, v, om)
    store3(w, o + D_B, hf)
    for k in range(6):
        w[o + D_B + 3 + k] = S[k]
    store3(w, o + D_B + 9, hn)
    f, n = inertia_times(w, o + D_I, a, aw)
    gf, gn = cross_force(v, om, hf, hn)
    f, n = add(f, gf), add(n, gn)
    if use_fext:
        ef, en = force_to_parent(R, p, vec3(fext[i], 0), vec3(fext[i], 3))
        f, n = sub(f, ef), sub(n, en)
    store6(w, o + D_F, f, n)


@jit
def backward_inertia_terms(mi, w, wd, DV, cv, M, tau):
    """Leaf to root: the subtree composites Ic, Bc, F, and with them M, dtau/dv (into DV[:, cv:cv + nv];
    both independent of the accelerations) and tau = Psi . F, between each dof and the dofs of its
    body and its ancestors."""
    for i in range(mi[MI_NB] - 1, -1, -1):
        parent = body_int(mi, i, I_PARENT)
        o = D_BODY * i
        d0, d1 = dofs_of(mi, i)
        for d in range(d0, d1):
            od = G_DOF * d
            sv, sw = vec3(wd, od + G_S), vec3(wd, od + G_S + 3)
            tau[d] = dot6(w, o + D_F, sv, sw)
            yf, yn = inertia_times(w, o + D_I, sv, sw)  # Ic Psi_d
            z = bias_transpose_times(w, o + D_B, sv, sw)  # Bc^T Psi_d (angular part)
            store6(wd, od + G_Y, yf, yn)
            store3(wd, od + G_Z, z)
            j = i
            while j >= 0:  # k in i or an ancestor
                k0, k1 = dofs_of(mi, j)
                for k in range(k0, k1):
                    ok = G_DOF * k
                    DV[d, cv + k] = dot6(wd, ok + G_DAV, yf, yn) + dot(z, vec3(wd, ok + G_S + 3))
                    m = dot6(wd, ok + G_S, yf, yn)
                    M[d, k] = m
                    M[k, d] = m
                j = body_int(mi, j, I_PARENT)
            if parent < 0:
                continue
            # d as the deeper dof against the dofs e of the strict ancestors
            fb, nb_ = inertia_times(w, o + D_I, vec3(wd, od + G_DAV), vec3(wd, od + G_DAV + 3))
            fc, nc = bias_times(w, o + D_B, sw)
            uf, un = add(fb, fc), add(nb_, nc)
            j = parent
            while j >= 0:
                e0, e1 = dofs_of(mi, j)
                for e in range(e0, e1):
                    DV[e, cv + d] = dot6(wd, G_DOF * e + G_S, uf, un)
                j = body_int(mi, j, I_PARENT)
        if parent >= 0:
            op = D_BODY * parent
            for k in range(D_I, D_F + 6):  # Ic, Bc and F are contiguous
                w[op + k] += w[o + k]


@jit
def backward_configuration_terms(mi, w, wd, DQ, cq):
    """dtau/dq into DQ[:, cq:cq + nv] from the composites left by backward_inertia_terms (and add_accelerations)."""
    for i in range(mi[MI_NB] - 1, -1, -1):
        parent = body_int(mi, i, I_PARENT)
        o = D_BODY * i
        d0, d1 = dofs_of(mi, i)
        for d in range(d0, d1):
            od = G_DOF * d
            yf, yn, z = vec3(wd, od + G_Y), vec3(wd, od + G_Y + 3), vec3(wd, od + G_Z)
            j = i
            while j >= 0:  # k in i or an ancestor
                k0, k1 = dofs_of(mi, j)
                for k in range(k0, k1):
                    ok = G_DOF * k
                    DQ[d, cq + k] = dot6(wd, ok + G_DA, yf, yn) + dot(z, vec3(wd, ok + G_DV + 3))
                j = body_int(mi, j, I_PARENT)
            if parent < 0:
                continue
            sv, sw = vec3(wd, od + G_S), vec3(wd, od + G_S + 3)
            fa, na = cross_force(sv, sw, vec3(w, o + D_F), vec3(w, o + D_F + 3))
            fb, nb_ = inertia_times(w, o + D_I, vec3(wd, od + G_DA), vec3(wd, od + G_DA + 3))
            fc, nc = bias_times(w, o + D_B, vec3(wd, od + G_DV + 3))
            tf, tn = add(add(fa, fb), fc), add(add(na, nb_), nc)
            j = parent
            while j >= 0:
                e0, e1 = dofs_of(mi, j)
                for e in range(e0, e1):
                    DQ[e, cq + d] = dot6(wd, G_DOF * e + G_S, tf, tn)
                j = body_int(mi, j, I_PARENT)


@jit
def add_accelerations(mi, w, wd, qdd):
    """After the sweeps at qdd = 0, the terms that depend on qdd for joint accelerations qdd: each
    body's acceleration grows by da_i = da_p + sum Psi qdd, so dA_k by da_p x Psi_k and the
    composite forces F by the subtree sums of I da."""
    zero = (0.0, 0.0, 0.0)
    for i in range(mi[MI_NB]):
        parent = body_int(mi, i, I_PARENT)
        o = D_BODY * i
        dav, daw = zero, zero
        if parent >= 0:
            dav, daw = vec3(w, D_BODY * parent + D_DA), vec3(w, D_BODY * parent + D_DA + 3)
        av, aw = dav, daw
        d0, d1 = dofs_of(mi, i)
        for d in range(d0, d1):
            od = G_DOF * d
            sv, sw = vec3(wd, od + G_S), vec3(wd, od + G_S + 3)
            cv, cw = cross_motion(dav, daw, sv, sw)
            store6(wd, od + G_DA, add(vec3(wd, od + G_DA), cv), add(vec3(wd, od + G_DA + 3), cw))
            av, aw = add(av, scale(sv, qdd[d])), add(aw, scale(sw, qdd[d]))
        store6(w, o + D_DA, av, aw)
    for i in range(mi[MI_NB] - 1, -1, -1):
        parent = body_int(mi, i, I_PARENT)
        o = D_BODY * i
        f, n = inertia_times(w, o + D_I0, vec3(w, o + D_DA), vec3(w, o + D_DA + 3))
        f, n = add(f, vec3(w, o + D_DF)), add(n, vec3(w, o + D_DF + 3))
        store6(w, o + D_F, add(vec3(w, o + D_F), f), add(vec3(w, o + D_F + 3), n))
        if parent >= 0:
            op = D_BODY * parent
            store6(w, op + D_DF, add(vec3(w, op + D_DF), f), add(vec3(w, op + D_DF + 3), n))


@jit
def add_joint_derivatives(mf, mi, joint_terms, DV, cv, M):
    """Armature on the diagonal of M, viscous friction on that of dtau/dv (DV[:, cv:cv + nv]; Coulomb
    friction's derivative is zero away from v = 0)."""
    for d in range(mi[MI_NV]):
        if joint_terms & JOINT_ARMATURE:
            M[d, d] += mf[dof_slot(mi, d, F_ARMATURE)]
        if joint_terms & JOINT_FRICTION:
            DV[d, cv + d] += mf[dof_slot(mi, d, F_VISCOUS)]


@jit_inline
def rnea_derivatives(mf, mi, q, cq, sq, qd, qdd, fext, use_fext, joint_terms, DQ, DV, M, ws):
    """dtau/dq, dtau/dv (nv, nv) and M = dtau/dqdd of tau = RNEA(q, qd, qdd) - J^T fext (+ joint terms)."""
    if mi[MI_BRANCHED]:  # branched tree: entries between unrelated branches stay zero
        DQ[:, :] = 0.0
        DV[:, :] = 0.0
        M[:, :] = 0.0
    first = mi[MI_NB] * 0  # column 0, not as a literal (numba would compile a specialisation for it)
    forward_sweep(mf, mi, q, cq, sq, qd, qdd, fext, use_fext, ws.w, ws.wd)
    backward_inertia_terms(mi, ws.w, ws.wd, DV, first, M, ws.x)
    backward_configuration_terms(mi, ws.w, ws.wd, DQ, first)
    if joint_terms:
        add_joint_derivatives(mf, mi, joint_terms, DV, first, M)


# ---------------------------------------------------------------- M = L^T D L along the tree


@jit
def dof_parents(mi, lam):
    """lam[d]: the dof before d on the path to the root (-1 for a root dof)."""
    for i in range(mi[MI_NB]):
        d0, d1 = dofs_of(mi, i)
        parent = body_int(mi, i, I_PARENT)
        lam[d0] = dofs_of(mi, parent)[1] - 1 if parent >= 0 else -1
        for d in range(d0 + 1, d1):
            lam[d] = d - 1


@jit
def ltdl(H, lam):
    """Featherstone's LTDL in place: H = L^T D L with L unit lower triangular (below the diagonal of
    H) and D on its diagonal; only entries between a dof and its ancestors are read or written."""
    for k in range(H.shape[0] - 1, -1, -1):
        i = lam[k]
        while i >= 0:
            a = H[k, i] / H[k, k]
            j = i
            while j >= 0:
                H[i, j] -= a * H[k, j]
                j = lam[j]
            H[k, i] = a
            i = lam[i]


@jit
def ltdl_solve(L, lam, X, m):
    """X <- H^-1 X for H factorised by `ltdl`, X flat: nv rows of m numbers. (Unsigned offsets: numba
    wraps negative indices, a check per element that keeps LLVM from vectorising the row updates.)"""
    n = L.shape[0]
    for i in range(n - 1, -1, -1):  # L^T y = x
        j, oi = lam[i], uint64(m * i)
        while j >= 0:
            a, oj = L[i, j], uint64(m * j)
            for c in range(m):
                X[oj + uint64(c)] -= a * X[oi + uint64(c)]
            j = lam[j]
    for i in range(n):  # D
        a, oi = 1.0 / L[i, i], uint64(m * i)
        for c in range(m):
            X[oi + uint64(c)] *= a
    for i in range(n):  # L x = y
        j, oi = lam[i], uint64(m * i)
        while j >= 0:
            a, oj = L[i, j], uint64(m * j)
            for c in range(m):
                X[oi + uint64(c)] -= a * X[oj + uint64(c)]
            j = lam[j]


# ---------------------------------------------------------------- ABA derivatives


DerivativeWork = namedtuple("DerivativeWork", "w wd L lam x S cq sq")
DerivativeWork.__doc__ = ("Scratch of the derivative kernels: the sweeps' per-body and per-dof buffers, the LTDL factor "
                          "L (nv, nv) and the dof parents lam, a joint-sized vector x (forward dynamics: qdd), S "
                          "(nv, 3 nv) for M^-1 [1, dtau/dq, dtau/dv], and (BLOCK, nq) buffers for cos and sin of q.")


@jit
def workspace(mi):
    """A DerivativeWork for the model (two allocations: the floats and the dof parents)."""
    nb, nq, nv = max(mi[MI_NB], 1), max(mi[MI_NQ], 1), max(mi[MI_NV], 1)
    buf = np.empty(nb * D_BODY + nv * G_DOF + 4 * nv * nv + nv + 2 * BLOCK * nq)
    w, rest = buf[: nb * D_BODY], buf[nb * D_BODY :]
    wd, rest = rest[: nv * G_DOF], rest[nv * G_DOF :]
    L, rest = rest[: nv * nv].reshape(nv, nv), rest[nv * nv :]
    S, rest = rest[: 3 * nv * nv].reshape(nv, 3 * nv), rest[3 * nv * nv :]
    x, rest = rest[:nv], rest[nv:]
    cq, sq = rest[: BLOCK * nq].reshape(BLOCK, nq), rest[BLOCK * nq :].reshape(BLOCK, nq)
    lam = np.empty(nv, dtype=np.int64)
    dof_parents(mi, lam)
    return DerivativeWork(w, wd, L, lam, x, S, cq, sq)


@jit
def aba_derivatives(mf, mi, q, cq, sq, qd, tau, fext, use_fext, joint_terms, DQ, DV, MINV, ws):
    """qdd = forward dynamics (q, qd, tau, fext) into ws.x, and dqdd/dq, dqdd/dv, dqdd/dtau = M^-1 (nv, nv).

    The sweeps run at qdd = 0 (giving M, dtau/dv and the bias torques b), then qdd = M^-1 (tau - b),
    then the terms of dtau/dq that depend on qdd are added (add_accelerations): no separate ABA.
    """
    n = MINV.shape[0]
    qdd, L, S = ws.x, ws.L, ws.S  # S: [M^-1, dtau/dq, dtau/dv] (n, 3n), solved in one go
    for d in range(n):
        qdd[d] = 0.0
    if mi[MI_BRANCHED]:
        S[:, :] = 0.0
        L[:, :] = 0.0
    forward_sweep(mf, mi, q, cq, sq, qd, qdd, fext, use_fext, ws.w, ws.wd)
    backward_inertia_terms(mi, ws.w, ws.wd, S, 2 * n, L, qdd)  # qdd <- the bias torques
    if joint_terms:
        add_joint_derivatives(mf, mi, joint_terms, S, 2 * n, L)
    for d in range(n):
        qdd[d] = tau[d] - qdd[d]
        if joint_terms & JOINT_FRICTION:
            qdd[d] -= friction_torque(mf, mi, d, qd[d])
    ltdl(L, ws.lam)
    ltdl_solve(L, ws.lam, qdd, 1)
    add_accelerations(mi, ws.w, ws.wd, qdd)
    backward_configuration_terms(mi, ws.w, ws.wd, S, n)
    for r in range(n):
        for c in range(n):
            S[r, c] = 1.0 if r == c else 0.0
    ltdl_solve(L, ws.lam, S.reshape(-1), 3 * n)
    for r in range(n):
        for c in range(n):
            MINV[r, c] = S[r, c]
            DQ[r, c] = -S[r, n + c]
            DV[r, c] = -S[r, 2 * n + c]


@jit_inline
def dynamics_loop(mf, mi, inverse, Q, V, X, FE, use_fext, joint_terms, D1, D2, D3):
    ws = workspace(mi)
    cq, sq = ws.cq, ws.sq
    bad = -1
    for k in range(Q.shape[0]):
        refresh_trig(Q, k, cq, sq)
        if not (finite_row(Q[k]) and finite_row(V[k]) and finite_row(X[k])):
            bad = k if bad < 0 else bad
            continue
        c, s, fe = cq[k % BLOCK], sq[k % BLOCK], FE[k if use_fext else 0]
        if inverse:  # (dtau/dq, dtau/dv, M) at accelerations X
            rnea_derivatives(mf, mi, Q[k], c, s, V[k], X[k], fe, use_fext, joint_terms, D1[k], D2[k], D3[k], ws)
        else:  # (dqdd/dq, dqdd/dv, M^-1) under torques X
            aba_derivatives(mf, mi, Q[k], c, s, V[k], X[k], fe, use_fext, joint_terms, D1[k], D2[k], D3[k], ws)
    return bad


# ---------------------------------------------------------------- frame Jacobian time derivative

REFERENCE_WORLD, REFERENCE_LOCAL, REFERENCE_ALIGNED = 0, 1, 2  # as robodyn.kernels.kinematics
# workspace per body: world pose (R, p: as pose_in_world reads it) and velocity
J_R, J_P, J_V, J_BODY = offsets(R=9, p=3, v=6)


@kernel
def frame_jacobian_derivative(mf, mi, Q, V, body, fT, reference, J, DJ):
    """Jacobian J (N, 6, nv) of the frame at placement fT on `body` and its time derivative DJ
    along the velocities V, rows [linear; angular], in `reference` (kinematics' convention).

    World columns Psi_k move with their body: dPsi_k/dt = v_k x Psi_k. Aligned rows are
    (Psi_v + Psi_w x p_f, Psi_w), whose derivative adds pdot_f x ... terms; local rows are R_f^T
    times aligned ones, so dJ_local = R_f^T (dJ_aligned - w_f x J_aligned)."""
    nb = max(mi[MI_NB], 1)
    w = np.empty((nb, J_BODY))
    cq, sq = trig_buffers(Q)
    zero = (0.0, 0.0, 0.0)
    for k in range(Q.shape[0]):
        refresh_trig(Q, k, cq, sq)
        q, qd = Q[k], V[k]
        for i in range(mi[MI_NB]):
            R, p = joint_transform(mf, mi, i, q, cq[k % BLOCK], sq[k % BLOCK])
            parent = body_int(mi, i, I_PARENT)
            vv, vw = zero, zero
            if parent >= 0:
                R, p = pose_in_world(w, parent, R, p)
                vv, vw = vec3(w[parent], J_V), vec3(w[parent], J_V + 3)
            d0, d1 = dofs_of(mi, i)
            for d in range(d0, d1):
                sv, sw = world_axis(mf, mi, i, d - d0, R, p)
                vv, vw = add(vv, scale(sv, qd[d])), add(vw, scale(sw, qd[d]))
            store_mat3(w[i], J_R, R)
            store3(w[i], J_P, p)
            store6(w[i], J_V, vv, vw)
        J[k] = 0.0
        DJ[k] = 0.0
        if body < 0:
            continue
        Rb, pb = mat3(w[body], J_R), vec3(w[body], J_P)
        Rf, pf = mul_mm(Rb, mat3(fT, 0)), add(pb, mul_mv(Rb, vec3(fT, 9)))
        vf, wf = vec3(w[body], J_V), vec3(w[body], J_V + 3)
        pf_dot = add(vf, cross(wf, pf))  # velocity of the frame origin
        i = body
        while i >= 0:
            R, p = mat3(w[i], J_R), vec3(w[i], J_P)
            d0, d1 = dofs_of(mi, i)
            for d in range(d0, d1):
                sv, sw = world_axis(mf, mi, i, d - d0, R, p)
                ev, ew = cross_motion(vec3(w[i], J_V), vec3(w[i], J_V + 3), sv, sw)
                if reference == REFERENCE_WORLD:
                    jv, jw, dv, dw = sv, sw, ev, ew
                else:
                    jv, jw = add(sv, cross(sw, pf)), sw
                    dv, dw = add(add(ev, cross(ew, pf)), cross(sw, pf_dot)), ew
                    if reference == REFERENCE_LOCAL:
                        dv, dw = mul_mtv(Rf, sub(dv, cross(wf, jv))), mul_mtv(Rf, sub(dw, cross(wf, jw)))
                        jv, jw = mul_mtv(Rf, jv), mul_mtv(Rf, jw)
                for r in range(3):
                    J[k, r, d], J[k, 3 + r, d] = jv[r], jw[r]
                    DJ[k, r, d], DJ[k, 3 + r, d] = dv[r], dw[r]
            i = body_int(mi, i, I_PARENT)


# ---------------------------------------------------------------- SO(3) and SE(3) helpers


@jit
def exp_coefficients(th):
    """sin(th)/th, b = (1 - cos th)/th^2, c = (th - sin th)/th^3 and beta = b'/th, gamma = c'/th
    (series below th = 1e-2)."""
    if th < 1e-2:
        t2 = th * th
        return (1.0 - t2 / 6.0 + t2 * t2 / 120.0, 0.5 - t2 / 24.0 + t2 * t2 / 720.0,
                1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0, -1.0 / 12.0 + t2 / 180.0 - t2 * t2 / 6720.0,
                -1.0 / 60.0 + t2 / 1260.0 - t2 * t2 / 60480.0)
    s, co = math.sin(th), math.cos(th)
    t2 = th * th
    return (s / th, (1.0 - co) / t2, (th - s) / (t2 * th), (th * s - 2.0 * (1.0 - co)) / (t2 * t2),
            ((1.0 - co) * th - 3.0 * (th - s)) / (t2 * t2 * th))


@jit
def so3_exp_and_jacobian(phi):
    """(exp([phi]x), its right Jacobian Jr = 1 - b [phi]x + c [phi]x^2), 9-tuples."""
    a, b, c, _, _ = exp_coefficients(math.sqrt(dot(phi, phi)))
    K = skew(phi)
    K2 = mul_mm(K, K)
    return combine9(1.0, identity3(), a, K, b, K2), combine9(1.0, identity3(), -b, K, c, K2)


@jit
def combine9(s0, A, s1, B, s2, C):
    """s0 A + s1 B + s2 C for 9-tuples."""
    return (s0 * A[0] + s1 * B[0] + s2 * C[0], s0 * A[1] + s1 * B[1] + s2 * C[1], s0 * A[2] + s1 * B[2] + s2 * C[2],
            s0 * A[3] + s1 * B[3] + s2 * C[3], s0 * A[4] + s1 * B[4] + s2 * C[4], s0 * A[5] + s1 * B[5] + s2 * C[5],
            s0 * A[6] + s1 * B[6] + s2 * C[6], s0 * A[7] + s1 * B[7] + s2 * C[7], s0 * A[8] + s1 * B[8] + s2 * C[8])


@jit
def outer(x, y):
    """x y^T as a 9-tuple."""
    return (x[0] * y[0], x[0] * y[1], x[0] * y[2], x[1] * y[0], x[1] * y[1], x[1] * y[2],
            x[2] * y[0], x[2] * y[1], x[2] * y[2])


@jit_signature(types.none(types.Array(F8, 2, "C"), I8, I8, MAT3, F8))
def store_block(X, r0, c0, A, s):
    """X[r0:r0+3, c0:c0+3] = s A for a 9-tuple A."""
    for r in range(3):
        for c in range(3):
            X[r0 + r, c0 + c] = s * A[3 * r + c]


@jit
def transpose3(A):
    return (A[0], A[3], A[6], A[1], A[4], A[7], A[2], A[5], A[8])


@jit
def identity3():
    return (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


@jit
def se3_integrate_jacobians(u, Aq, Au):
    """For q (+) u = M(q) exp(u) on a free joint, u = (rho, phi) a body twist: the 6x6 Jacobians
    of the result's local tangent with respect to q's local tangent (Aq = Ad(exp(-u))) and to u
    (Au, SE(3)'s right Jacobian), [linear; angular]."""
    rho, phi = (u[0], u[1], u[2]), (u[3], u[4], u[5])
    th = math.sqrt(dot(phi, phi))
    a, b, c, beta, gamma = exp_coefficients(th)
    K, Kr = skew(phi), skew(rho)
    K2 = mul_mm(K, K)
    I3 = identity3()
    R = combine9(1.0, I3, a, K, b, K2)
    V = combine9(1.0, I3, b, K, c, K2)
    Jr = combine9(1.0, I3, -b, K, c, K2)
    pr = cross(phi, rho)
    # d(V rho)/d phi = beta (phi x rho) phi^T - b [rho]x + gamma (phi x (phi x rho)) phi^T
    #                  + c ((phi . rho) 1 + phi rho^T - 2 rho phi^T)
    dV = combine9(beta, outer(pr, phi), -b, Kr, gamma, outer(cross(phi, pr), phi))
    dV = combine9(1.0, dV, c * dot(phi, rho), I3, c, combine9(1.0, outer(phi, rho), -2.0, outer(rho, phi), 0.0, I3))
    Rt = transpose3(R)
    t = mul_mv(V, rho)
    zero9 = (0.0,) * 9
    store_block(Aq, 0, 0, Rt, 1.0)
    store_block(Aq, 0, 3, mul_mm(Rt, skew(t)), -1.0)
    store_block(Aq, 3, 0, zero9, 0.0)
    store_block(Aq, 3, 3, Rt, 1.0)
    store_block(Au, 0, 0, mul_mm(Rt, V), 1.0)
    store_block(Au, 0, 3, mul_mm(Rt, dV), 1.0)
    store_block(Au, 3, 0, zero9, 0.0)
    store_block(Au, 3, 3, Jr, 1.0)


# ---------------------------------------------------------------- step derivatives


@jit
def euler_free_jacobian(v, qdd, iv, dt, Jl):
    """Jl (12, 18): the free joint's semi-implicit Euler update (simulation.semi_implicit_update)
    linearised: rows (dp+, dth+, dvb+, dw+) in the local tangent at q+, columns (dp, dth, dvb, dw,
    dqdd_lin, dqdd_ang). With u = vb + dt (qdd_lin + w x vb), E = exp(dt w+):
        p+ = p + dt R u,  R+ = R E,  vb+ = E^T u,  w+ = w + dt qdd_ang
    (the orientation R itself drops out of the local tangents)."""
    vb, w = vec3(v, iv), vec3(v, iv + 3)
    u = add(vb, scale(add(vec3(qdd, iv), cross(w, vb)), dt))
    wn = add(w, scale(vec3(qdd, iv + 3), dt))
    E, Jr = so3_exp_and_jacobian(scale(wn, dt))
    Et = transpose3(E)
    vbn = mul_mtv(E, u)
    I3 = identity3()
    # g = dth x u + du (dR u = R g), du = (1 + dt [w]x) dvb + dt dqdd_lin - dt [vb]x dw
    G_th, G_vb, G_w = scale9(skew(u), -1.0), add9(I3, scale9(skew(w), dt)), scale9(skew(vb), -dt)
    for r in range(12):
        for c in range(18):
            Jl[r, c] = 0.0
    Vx = skew(vbn)
    store_block(Jl, 0, 0, Et, 1.0)  # dp+ = E^T (dp + dt g)
    store_block(Jl, 0, 3, mul_mm(Et, G_th), dt)
    store_block(Jl, 0, 6, mul_mm(Et, G_vb), dt)
    store_block(Jl, 0, 9, mul_mm(Et, G_w), dt)
    store_block(Jl, 0, 12, Et, dt * dt)
    store_block(Jl, 3, 3, Et, 1.0)  # dth+ = E^T dth + dt Jr dw+
    store_block(Jl, 3, 9, Jr, dt)
    store_block(Jl, 3, 15, Jr, dt * dt)
    store_block(Jl, 6, 3, add9(mul_mm(Vx, Et), mul_mm(Et, G_th)), 1.0)  # dvb+ = vb+ x dth+ + E^T g
    store_block(Jl, 6, 6, mul_mm(Et, G_vb), 1.0)
    store_block(Jl, 6, 9, add9(scale9(mul_mm(Vx, Jr), dt), mul_mm(Et, G_w)), 1.0)
    store_block(Jl, 6, 12, Et, dt)
    store_block(Jl, 6, 15, mul_mm(Vx, Jr), dt * dt)
    store_block(Jl, 9, 9, I3, 1.0)  # dw+ = dw + dt dqdd_ang
    store_block(Jl, 9, 15, I3, dt)


@jit
def scale9(A, s):
    return combine9(s, A, 0.0, A, 0.0, A)


@jit
def add9(A, B):
    return combine9(1.0, A, 1.0, B, 0.0, A)


@jit
def euler_step_derivatives(mi, v, dt, DQ, DV, MINV, qdd, FX, FU, Jl):
    """FX = d(q+, v+)/d(q, v) (2nv, 2nv) and FU = d(q+, v+)/dtau (2nv, nv) of semi-implicit Euler,
    given qdd and its derivatives DQ, DV, MINV at (q, v, tau)."""
    nv = v.shape[0]
    for i in range(mi[MI_NB]):
        d0 = body_int(mi, i, I_IV)
        if body_int(mi, i, I_CODE) != FREE:  # v+ = v + dt qdd, q+ = q + dt v+
            rv = nv + d0
            for c in range(nv):
                FX[rv, c] = dt * DQ[d0, c]
                FX[rv, nv + c] = dt * DV[d0, c]
                FU[rv, c] = dt * MINV[d0, c]
            FX[rv, nv + d0] += 1.0
            for c in range(2 * nv):
                FX[d0, c] = dt * FX[rv, c]
            for c in range(nv):
                FU[d0, c] = dt * FU[rv, c]
            FX[d0, d0] += 1.0
            continue
        euler_free_jacobian(v, qdd, d0, dt, Jl)
        for r in range(12):
            row = d0 + r if r < 6 else nv + d0 + r - 6
            for c in range(nv):
                sq_, sv_, su_ = 0.0, 0.0, 0.0
                for e in range(6):
                    sq_ += Jl[r, 12 + e] * DQ[d0 + e, c]
                    sv_ += Jl[r, 12 + e] * DV[d0 + e, c]
                    su_ += Jl[r, 12 + e] * MINV[d0 + e, c]
                FX[row, c], FX[row, nv + c], FU[row, c] = sq_, sv_, su_
            for e in range(6):
                FX[row, d0 + e] += Jl[r, e]
                FX[row, nv + d0 + e] += Jl[r, 6 + e]


@jit
def integrate_tangent(mi, u, s, T, out, Aq, Au):
    """out (nv, m) = d(q (+) u)/dq [1 0 0] + d(q (+) u)/du s T for tangents T (nv, m) of u / s;
    the columns of [1 0 0] are the first nv (the tangent of q)."""
    nv, m = T.shape
    for i in range(mi[MI_NB]):
        d0 = body_int(mi, i, I_IV)
        if body_int(mi, i, I_CODE) != FREE:
            for c in range(m):
                out[d0, c] = s * T[d0, c]
            out[d0, d0] += 1.0
            continue
        se3_integrate_jacobians(u[d0 : d0 + 6], Aq, Au)
        for r in range(6):
            for c in range(m):
                acc = 0.0
                for e in range(6):
                    acc += Au[r, e] * T[d0 + e, c]
                out[d0 + r, c] = s * acc
            for e in range(6):
                out[d0 + r, d0 + e] += Aq[r, e]


@jit
def stage_tangent(DQ, DV, MINV, Tq, Tv, Tk):
    """Tk = DQ Tq + DV Tv + MINV [0 0 1] (tangents (nv, 3nv) over (dq, dv, dtau))."""
    nv, m = Tq.shape
    for r in range(nv):  # row by row, so that the inner loops run along contiguous rows
        for c in range(m):
            Tk[r, c] = 0.0
        for e in range(nv):
            a, b = DQ[r, e], DV[r, e]
            for c in range(m):
                Tk[r, c] += a * Tq[e, c] + b * Tv[e, c]
        for c in range(nv):
            Tk[r, 2 * nv + c] += MINV[r, c]


@jit
def rk4_step_derivatives(mf, mi, terms, q, v, tau, dt, FX, FU, ws, rk):
    """FX, FU of simulation.step_rk4 (torque held over the step) by forward tangent propagation
    through its four stages. rk: the RK4 scratch (see `rk4_workspace`)."""
    DQ, DV, MINV, Tq, Tv, Tk, Tvn, Tvs, Aq, Au, qs, vs, vprev, usum, cq, sq, fe = rk
    qdd = ws.x
    nv = v.shape[0]
    h = dt
    weights = (1.0, 2.0, 2.0, 1.0)
    steps = (0.5 * h, 0.5 * h, h)
    for r in range(nv):  # stage 1 at (q, v): Tq = [1 0 0], Tv = [0 1 0]
        for c in range(3 * nv):
            Tq[r, c] = 1.0 if c == r else 0.0
            Tv[r, c] = 1.0 if c == nv + r else 0.0
            Tvn[r, c] = Tv[r, c]
            Tvs[r, c] = 0.0
        vs[r] = v[r]
        usum[r] = 0.0
    for j in range(q.shape[0]):
        qs[j] = q[j]
    for stage in range(4):
        sincos_block(qs, cq, sq)
        aba_derivatives(mf, mi, qs, cq, sq, vs, tau, fe, mi[MI_NB] < 0, terms, DQ, DV, MINV, ws)
        stage_tangent(DQ, DV, MINV, Tq, Tv, Tk)
        wk = weights[stage]
        for r in range(nv):
            usum[r] += wk * vs[r] / 6.0
            for c in range(3 * nv):
                Tvn[r, c] += h * wk / 6.0 * Tk[r, c]
                Tvs[r, c] += wk / 6.0 * Tv[r, c]
        if stage == 3:
            break
        hs = steps[stage]
        for r in range(nv):  # the next stage: qs = q (+) hs vs (vs this stage's velocity), vs = v + hs k
            vprev[r] = hs * vs[r]
            vs[r] = v[r] + hs * qdd[r]
        integrate_tangent(mi, vprev, hs, Tv, Tq, Aq, Au)
        sim.integrate_configuration(mi, q, vprev, 1.0, qs)
        for r in range(nv):
            for c in range(3 * nv):
                Tv[r, c] = (1.0 if c == nv + r else 0.0) + hs * Tk[r, c]
    for r in range(nv):
        vprev[r] = h * usum[r]
    integrate_tangent(mi, vprev, h, Tvs, Tq, Aq, Au)
    for r in range(nv):
        for c in range(2 * nv):
            FX[r, c] = Tq[r, c]
            FX[nv + r, c] = Tvn[r, c]
        for c in range(nv):
            FU[r, c] = Tq[r, 2 * nv + c]
            FU[nv + r, c] = Tvn[r, 2 * nv + c]


@jit
def rk4_workspace(mi):
    nq, nv = max(mi[MI_NQ], 1), max(mi[MI_NV], 1)
    e = np.empty
    return (e((nv, nv)), e((nv, nv)), e((nv, nv)), e((nv, 3 * nv)), e((nv, 3 * nv)), e((nv, 3 * nv)), e((nv, 3 * nv)),
            e((nv, 3 * nv)), e((6, 6)), e((6, 6)), e(nq), e(nv), e(nv), e(nv), e(nq), e(nq), np.zeros((1, 6)))


@jit_inline
def step_derivatives_loop(mf, mi, terms, integrator, dt, Q, V, TAU, FX, FU):
    ws = workspace(mi)
    rk = rk4_workspace(mi)
    DQ, DV, MINV, cq, sq, fe = rk[0], rk[1], rk[2], rk[14], rk[15], rk[16]
    Jl = np.empty((12, 18))
    bad = -1
    for k in range(Q.shape[0]):
        if not (finite_row(Q[k]) and finite_row(V[k]) and finite_row(TAU[k])):
            bad = k if bad < 0 else bad
            continue
        if integrator == sim.RK4:
            rk4_step_derivatives(mf, mi, terms, Q[k], V[k], TAU[k], dt, FX[k], FU[k], ws, rk)
            continue
        sincos_block(Q[k], cq, sq)
        aba_derivatives(mf, mi, Q[k], cq, sq, V[k], TAU[k], fe, mi[MI_NB] < 0, terms, DQ, DV, MINV, ws)
        euler_step_derivatives(mi, V[k], dt, DQ, DV, MINV, ws.x, FX[k], FU[k], Jl)
    return bad


# The simulator's stages take their buffers as named tuples (robodyn.simulation.stepper); these
# carry the fields that its free-space step reads.
StepPlant = namedtuple("StepPlant", "mf mi terms integrator dt")
StepDynamics = namedtuple("StepDynamics", "w m6 r6 fe cq sq")
StepStages = namedtuple("StepStages", "k1 k2 k3 k4 v2 v3 v4 qs vsum")


@jit_inline
def step_loop(mf, mi, terms, integrator, dt, Q, V, TAU, QN, VN):
    """One step of simulation's free-space integrator for each sample, by its own stage functions
    (as simulation.simulate_chunk, without torque saturation or joint limits). QN (N, 1, nq), VN (N, 1, nv)."""
    nb, nq, nv = max(mi[MI_NB], 1), Q.shape[1], V.shape[1]
    e = np.empty
    dyn = StepDynamics(e((nb, A_BODY)), e((6, 6)), e(12), np.zeros((1, 6)), e(nq), e(nq))
    stages = StepStages(e(nv), e(nv), e(nv), e(nv), e(nv), e(nv), e(nv), e(nq), e(nv))
    plant = StepPlant(mf, mi, terms, integrator, dt)
    bad = -1
    for k in range(Q.shape[0]):
        if not (finite_row(Q[k]) and finite_row(V[k]) and finite_row(TAU[k])):
            bad = k if bad < 0 else bad
            continue
        if integrator == sim.RK4:
            sim.step_rk4(plant, Q[k], V[k], QN[k, 0], VN[k, 0], TAU[k], dyn.fe, stages, dyn)
        else:
            sim.accelerations(mf, mi, terms, Q[k], V[k], TAU[k], dyn.fe, mi[MI_NB] < 0, stages.k1, dyn)
            sim.semi_implicit_update(mi, Q[k], V[k], stages.k1, dt, QN[k, 0], VN[k, 0])
    return bad


MODE_INVERSE, MODE_FORWARD, MODE_STEP, MODE_STEP_DERIVATIVES = 0, 1, 2, 3

TENSOR = types.Array(F8, 3, "C")
BATCH = types.Array(F8, 2, "C")
SIGNATURE = types.int64(ARRAY, types.Array(I8, 1, "C"), I8, I8, F8, BATCH, BATCH, BATCH, TENSOR, types.boolean, I8,
                        TENSOR, TENSOR, TENSOR)


@jit
def sizes_match(mi, mode, Q, V, X, O1, O2):
    """The batch sizes agree with the model and the mode's outputs."""
    n, nq, nv = Q.shape[0], mi[MI_NQ], mi[MI_NV]
    ok = Q.shape[1] == nq and V.shape[0] == n and V.shape[1] == nv and X.shape[0] == n and X.shape[1] == nv
    if mode == MODE_STEP:
        rows1, cols1, rows2, cols2 = 1, nq, 1, nv
    elif mode == MODE_STEP_DERIVATIVES:
        rows1, cols1, rows2, cols2 = 2 * nv, 2 * nv, 2 * nv, nv
    else:
        rows1, cols1, rows2, cols2 = nv, nv, nv, nv
    return (ok and O1.shape[0] == n and O1.shape[1] == rows1 and O1.shape[2] == cols1 and O2.shape[0] == n
            and O2.shape[1] == rows2 and O2.shape[2] == cols2)


@jit
def quaternions_ok(mi, Q):
    """Every free joint's quaternion in Q (N, nq) has a norm above 1e-9 (_inputs.check_quaternions' test)."""
    for i in range(mi[MI_NB]):
        if body_int(mi, i, I_CODE) != FREE:
            continue
        iq = body_int(mi, i, I_IQ) + 3
        for k in range(Q.shape[0]):
            if not (Q[k, iq] ** 2 + Q[k, iq + 1] ** 2 + Q[k, iq + 2] ** 2 + Q[k, iq + 3] ** 2 > 1e-18):
                return False
    return True


@kernel_signature(SIGNATURE)
def _derivatives_batch(mf, mi, mode, integrator, dt, Q, V, X, FE, use_fext, joint_terms, O1, O2, O3):
    """The one kernel of this module called from Python (one compilation for all of them), by mode:

    MODE_INVERSE   (dtau/dq, dtau/dv, M) into O1, O2, O3 (N, nv, nv) at accelerations X
    MODE_FORWARD   (dqdd/dq, dqdd/dv, M^-1) into O1, O2, O3 under torques X
    MODE_STEP      one step of dt s of `integrator` under torques X: q+, v+ into O1 (N, 1, nq), O2 (N, 1, nv)
    MODE_STEP_DERIVATIVES  FX (N, 2nv, 2nv), FU (N, 2nv, nv) of that step into O1, O2

    FE (N or 1, nb, 6): external wrenches in kernel frames when use_fext (dynamics modes only).
    Returns the first sample whose inputs are not finite (skipped), -1 when all are, -2 when the
    sizes do not match the model, -3 when a free joint's quaternion is zero."""
    if not sizes_match(mi, mode, Q, V, X, O1, O2):
        return -2
    if not quaternions_ok(mi, Q):
        return -3
    if mode <= MODE_FORWARD:
        if O3.shape[0] != Q.shape[0] or O3.shape[1] != mi[MI_NV] or O3.shape[2] != mi[MI_NV]:
            return -2
        return dynamics_loop(mf, mi, mode == MODE_INVERSE, Q, V, X, FE, use_fext, joint_terms, O1, O2, O3)
    if mode == MODE_STEP:
        return step_loop(mf, mi, joint_terms, integrator, dt, Q, V, X, O1, O2)
    return step_derivatives_loop(mf, mi, joint_terms, integrator, dt, Q, V, X, O1, O2)


# compiled when first used
__getattr__ = compile_on_first_use(globals(), derivatives_batch=_derivatives_batch)
