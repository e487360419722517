"""Inverse dynamics by the recursive Newton-Euler algorithm (Featherstone, RBDA Table 5.1).

    tau = M(q) qdd + C(q, qd) qd + gravity_scale * g(q) - sum_i J_i^T f^x_i  (+ joint terms)

Inputs: the packed model (mf, mi: robodyn.model.layout), q, qd, qdd; f^x (nb, 6) the external
forces on the bodies [f; n] in kernel-frame coordinates (used when use_fext); gravity_scale (1:
gravity, 0: none); joint_terms (robodyn.kernels.common). Output: tau (nv,).

Spatial vectors are in body (kernel-frame) coordinates: motions (v, w), forces (f, n). With
X_i = ^iX_lambda(i)(q_i) the parent-to-body transform and a_0 = -gravity_scale * a_g:

    for i = 1 .. N:    v_i = X_i v_lambda(i) + S_i qd_i                     (forward_pass)
                       a_i = X_i a_lambda(i) + S_i qdd_i + v_i x S_i qd_i
    for i = N .. 1:    f_i = I_i a_i + v_i x* I_i v_i - f^x_i + (forces of i's children)
                       tau_i = S_i^T f_i,    f_lambda(i) += X_i^T f_i
"""

from __future__ import annotations

import numpy as np

from ..model.layout import F_PHI, F_PRISMATIC, I_IV, I_NV, I_PARENT, MF_GRAVITY, MI_NB, MI_NQ, MI_NV, offsets
from .common import ONE_SAMPLE, add_joint_terms, finite_row, runtime_false, runtime_one, sample_workspace
from .spatial import (
    BLOCK,
    add,
    body_int,
    body_slot,
    compile_on_first_use,
    cross_force,
    cross_motion,
    force_to_parent,
    inertia_times,
    jit,
    joint_motion,
    joint_transform,
    kernel,
    kernel_signature,
    mat3,
    motion_to_child,
    mul_mtv,
    refresh_trig,
    scale,
    store3,
    store_mat3,
    sub,
    trig_buffers,
    vec3,
)

#: workspace per body: parent_T_body (R row-major, p), velocity v_i, acceleration a_i, and the
#: forces its children passed on
W_R, W_P, W_V, W_A, W_F, W_BODY = offsets(R=9, p=3, v=6, a=6, f=6)


@jit
def forward_pass(mf, mi, q, cq, sq, qd, qdd, gravity_scale, w):
    """Per body: parent_T_body (R, p), velocity v and acceleration a (the base accelerating at
    -gravity_scale * g), into w; the force slots are zeroed for the backward pass."""
    g = vec3(mf, MF_GRAVITY)
    for i in range(mi[MI_NB]):
        R, p = joint_transform(mf, mi, i, q, cq, sq)
        parent = body_int(mi, i, I_PARENT)
        if parent >= 0:
            v, om = motion_to_child(R, p, vec3(w[parent], W_V), vec3(w[parent], W_V + 3))
            av, aw = motion_to_child(R, p, vec3(w[parent], W_A), vec3(w[parent], W_A + 3))
        else:
            v = om = aw = (0.0, 0.0, 0.0)
            av = mul_mtv(R, scale(g, -gravity_scale))
        vj, wj, ajv, ajw = joint_motion(mf, mi, i, qd, qdd)  # S_i qd_i, S_i qdd_i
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
    for i in range(mi[MI_NB] - 1, -1, -1):
        # f_i: the body's own wrench I a + v x* I v - f^x, plus what its children passed on
        v, om = vec3(w[i], W_V), vec3(w[i], W_V + 3)
        o = body_slot(i, F_PHI)
        f, n = inertia_times(mf, o, vec3(w[i], W_A), vec3(w[i], W_A + 3))
        hv, hw = inertia_times(mf, o, v, om)
        gf, gn = cross_force(v, om, hv, hw)
        f, n = add(add(f, gf), vec3(w[i], W_F)), add(add(n, gn), vec3(w[i], W_F + 3))
        if use_fext:
            f, n = sub(f, vec3(fext[i], 0)), sub(n, vec3(fext[i], 3))
        iv = body_int(mi, i, I_IV)
        if body_int(mi, i, I_NV) == 1:  # S^T f: the z force (prismatic) or the z moment (revolute)
            pr = mf[body_slot(i, F_PRISMATIC)]
            tau[iv] = pr * f[2] + (1.0 - pr) * n[2]
        else:  # a free joint: S = 1
            store3(tau, iv, f)
            store3(tau, iv + 3, n)
        parent = body_int(mi, i, I_PARENT)
        if parent >= 0:
            fp, n_p = force_to_parent(mat3(w[i], W_R), vec3(w[i], W_P), f, n)
            for k in range(3):
                w[parent, W_F + k] += fp[k]
                w[parent, W_F + 3 + k] += n_p[k]
    if joint_terms:
        add_joint_terms(mf, mi, qd, qdd, joint_terms, tau)


@kernel
def rnea_batch(mf, mi, Q, V, A, FE, use_fext, gravity_scale, joint_terms, TAU):
    w = np.empty((max(mi[MI_NB], 1), W_BODY))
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


@kernel_signature(ONE_SAMPLE)
def _rnea_one(mf, mi, q, qd, qdd, joint_terms, tau):
    """One sample without external forces."""
    nq, nv = mi[MI_NQ], mi[MI_NV]
    if q.shape[0] != nq or qd.shape[0] != nv or qdd.shape[0] != nv or tau.shape[0] != nv:
        return -2
    if not (finite_row(q) and finite_row(qd) and finite_row(qdd)):
        return 0
    w, fe, cq, sq = sample_workspace(mi, W_BODY, q, 6)
    rnea(mf, mi, q, cq, sq, qd, qdd, fe.reshape(1, 1, 6)[0], runtime_false(mi), runtime_one(mi), joint_terms, tau, w)
    return -1


# the single-sample kernel, compiled when first used
__getattr__ = compile_on_first_use(globals(), rnea_one=_rnea_one)
