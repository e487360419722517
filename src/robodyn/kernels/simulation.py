"""Compiled time stepping: integrators, joint limits and the built-in controllers.

One call advances the simulation by a chunk of physics steps. The controller runs every
`control_every` steps and its torque is held in between (zero-order hold); its reference
REF[c] = (q_d, v_d, a_d) and sensor noise NOISE[c] = (dq, dv) are indexed by control step c.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.joints import FREE
from ..model.layout import BI, HI, I_CODE, I_IQ, I_IV
from .dynamics import A_BODY, W_BODY, aba, finite_row, rnea, runtime_false, runtime_one
from .spatial import jit, kernel, mul_mv, quaternion_rotation
from .trig import sincos_block

# integrators
SEMI_IMPLICIT_EULER, RK4 = 0, 1
# controllers: torques from outside (a Python controller or none), joint PID, PD plus gravity,
# computed torque, feedforward (inverse dynamics of the reference) plus PD
CTRL_EXTERNAL, CTRL_PID, CTRL_PD_GRAVITY, CTRL_COMPUTED_TORQUE, CTRL_FEEDFORWARD_PD = 0, 1, 2, 3, 4
# joint position limits
LIMITS_IGNORE, LIMITS_CLAMP, LIMITS_ERROR = 0, 1, 2
# status codes beside "ran to the end" (-1): the state became non-finite, or a limit was hit (error mode)
STATUS_OK, STATUS_NONFINITE, STATUS_LIMIT = -1, 1, 2


@jit
def integrate_configuration(mi, q, v, h, out):
    """out = q (+) h v: coordinates add; a free joint moves along exp(h v) in its body frame."""
    for i in range(mi[0]):
        b = HI + BI * i
        iq, iv = mi[b + I_IQ], mi[b + I_IV]
        if mi[b + I_CODE] != FREE:
            out[iq] = q[iq] + h * v[iv]
            continue
        # SE(3) exponential of the body twist (h v_lin, h w): translation R V(w) v, rotation q * exp(w)
        x, y, z, s = q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6]
        n = 1.0 / math.sqrt(x * x + y * y + z * z + s * s)
        x, y, z, s = x * n, y * n, z * n, s * n
        wx, wy, wz = h * v[iv + 3], h * v[iv + 4], h * v[iv + 5]
        ux, uy, uz = h * v[iv], h * v[iv + 1], h * v[iv + 2]
        th = math.sqrt(wx * wx + wy * wy + wz * wz)
        if th < 1e-8:
            cb, cc = 0.5 - th * th / 24.0, 1.0 / 6.0 - th * th / 120.0
            half_sin = 0.5 - th * th / 48.0
        else:
            cb, cc = (1.0 - math.cos(th)) / (th * th), (th - math.sin(th)) / (th * th * th)
            half_sin = math.sin(0.5 * th) / th
        # V u = u + cb w x u + cc w x (w x u)
        c1 = (wy * uz - wz * uy, wz * ux - wx * uz, wx * uy - wy * ux)
        c2 = (wy * c1[2] - wz * c1[1], wz * c1[0] - wx * c1[2], wx * c1[1] - wy * c1[0])
        tx, ty, tz = ux + cb * c1[0] + cc * c2[0], uy + cb * c1[1] + cc * c2[1], uz + cb * c1[2] + cc * c2[2]
        # rotate by the current orientation into the parent frame
        dp = mul_mv(quaternion_rotation(x, y, z, s), (tx, ty, tz))
        out[iq], out[iq + 1], out[iq + 2] = q[iq] + dp[0], q[iq + 1] + dp[1], q[iq + 2] + dp[2]
        # quaternion product q * (sin(th/2) w/th, cos(th/2))
        ex, ey, ez, es = wx * half_sin, wy * half_sin, wz * half_sin, math.cos(0.5 * th)
        out[iq + 3] = s * ex + x * es + y * ez - z * ey
        out[iq + 4] = s * ey - x * ez + y * es + z * ex
        out[iq + 5] = s * ez + x * ey - y * ex + z * es
        out[iq + 6] = s * es - x * ex - y * ey - z * ez


@jit
def accelerations(mf, mi, q, v, tau, terms, qdd, w, m6, r6, fe, cq, sq):
    """qdd = forward dynamics of the plant at (q, v) under tau."""
    sincos_block(q, cq, sq)
    aba(mf, mi, q, cq, sq, v, tau, fe, runtime_false(mi), terms, qdd, w, m6, r6)


@jit
def control_torque(code, gains, ilimit, cmf, cmi, cterms, q, v, ref, integ, hdt, tau, tau_limit, aux, w, cq, sq,
                   fe):
    """The built-in controller's torque into tau; integ is the PID integral (updated).

    The controller's model (cmf, cmi) gives M, C qd and g through its inverse dynamics, with
    its joint terms `cterms`.
    """
    nv = v.shape[0]
    qd, vd, ad = ref[0], ref[1], ref[2]
    no_fext, unit, no_terms = runtime_false(cmi), runtime_one(cmi), cterms & 0  # see runtime_false
    if code == CTRL_COMPUTED_TORQUE:  # tau = M(q) a_cmd + C(q, qd) qd + g(q), a_cmd = a_d + Kd de + Kp e
        for j in range(nv):
            aux[j] = ad[j] + gains[2, j] * (vd[j] - v[j]) + gains[0, j] * (qd[j] - q[j])
        sincos_block(q, cq, sq)
        rnea(cmf, cmi, q, cq, sq, v, aux[:nv], fe, no_fext, unit, cterms, tau, w)
        return
    if code == CTRL_PD_GRAVITY or code == CTRL_FEEDFORWARD_PD:
        if code == CTRL_PD_GRAVITY:  # g(q)
            zero = aux[nv:]
            for j in range(nv):
                zero[j] = 0.0
            sincos_block(q, cq, sq)
            rnea(cmf, cmi, q, cq, sq, zero, zero, fe, no_fext, unit, no_terms, tau, w)
        else:  # inverse dynamics of the reference
            sincos_block(qd, cq, sq)
            rnea(cmf, cmi, qd, cq, sq, vd, ad, fe, no_fext, unit, cterms, tau, w)
        for j in range(nv):
            tau[j] += gains[0, j] * (qd[j] - q[j]) + gains[2, j] * (vd[j] - v[j])
        return
    # PID with anti-windup: the integral is bounded by ilimit / Ki and frozen while the output
    # saturates in the direction of the error
    for j in range(nv):
        e = qd[j] - q[j]
        u = gains[0, j] * e + gains[1, j] * integ[j] + gains[2, j] * (vd[j] - v[j])
        saturated = (u > tau_limit[j] and e > 0.0) or (u < -tau_limit[j] and e < 0.0)
        if not saturated:
            integ[j] += e * hdt
            if gains[1, j] > 0.0:
                bound = ilimit[j] / gains[1, j]
                integ[j] = min(max(integ[j], -bound), bound)
        tau[j] = gains[0, j] * e + gains[1, j] * integ[j] + gains[2, j] * (vd[j] - v[j])


@jit
def apply_limits(mi, lower, upper, q, v, mode):
    """Joint position limits: clamp (an inelastic stop) or report the first joint beyond one (-1: none)."""
    for i in range(mi[0]):
        b = HI + BI * i
        if mi[b + I_CODE] == FREE:
            continue
        iq, iv = mi[b + I_IQ], mi[b + I_IV]
        if q[iq] < lower[iq]:
            if mode == LIMITS_ERROR:
                return i
            q[iq] = lower[iq]
            v[iv] = max(v[iv], 0.0)
        elif q[iq] > upper[iq]:
            if mode == LIMITS_ERROR:
                return i
            q[iq] = upper[iq]
            v[iv] = min(v[iv], 0.0)
    return -1


@kernel
def simulate_chunk(pmf, pmi, pterms, cmf, cmi, cterms, code, gains, ilimit, tau_limit, lower, upper, limit_mode,
                   integrator, dt, control_every, step0, nsteps, REF, NOISE, tau_external, integ, Q, V, A, TAU, status):
    """Advance steps step0 .. step0 + nsteps - 1; Q[k], V[k] hold the state at step k (given for step0).

    Records A[k] (acceleration at the start of step k) and TAU[k] (applied torque); the controller's
    reference at step k is REF[k // control_every]. status (3,) = [code, step, joint] of the first
    problem, code -1 when the chunk ran to the end. Returns the number of steps taken.
    """
    nq, nv = Q.shape[1], V.shape[1]
    nb = max(pmi[0], cmi[0], 1)
    w = np.empty((nb, max(A_BODY, W_BODY)))  # one workspace for the plant's ABA and the controller's RNEA
    m6, r6, fe = np.empty((6, 6)), np.empty(12), np.zeros((1, 6))
    cq, sq = np.empty(nq), np.empty(nq)
    tau, aux, qm, vm = np.empty(nv), np.empty(2 * nv), np.empty(nq), np.empty(nv)
    k1, k2, k3, k4 = np.empty(nv), np.empty(nv), np.empty(nv), np.empty(nv)
    v2, v3, v4, qs, vsum = np.empty(nv), np.empty(nv), np.empty(nv), np.empty(nq), np.empty(nv)
    hdt = dt * control_every
    status[0] = STATUS_OK
    for k in range(step0, step0 + nsteps):
        q, v = Q[k], V[k]
        if k % control_every == 0:
            c = k // control_every
            if code == CTRL_EXTERNAL:
                for j in range(nv):
                    tau[j] = tau_external[j]
            else:
                for j in range(nq):
                    qm[j] = q[j] + NOISE[c, 0, j]
                for j in range(nv):
                    vm[j] = v[j] + NOISE[c, 1, j]
                control_torque(code, gains, ilimit, cmf, cmi, cterms, qm, vm, REF[c], integ, hdt, tau, tau_limit, aux,
                               w, cq, sq, fe)
            for j in range(nv):
                tau[j] = min(max(tau[j], -tau_limit[j]), tau_limit[j])
            if not finite_row(tau):
                status[0], status[1], status[2] = STATUS_NONFINITE, k, -1
                return k - step0
        for j in range(nv):
            TAU[k, j] = tau[j]
        accelerations(pmf, pmi, q, v, tau, pterms, k1, w, m6, r6, fe, cq, sq)
        for j in range(nv):
            A[k, j] = k1[j]
        qn, vn = Q[k + 1], V[k + 1]
        if integrator == SEMI_IMPLICIT_EULER:
            for j in range(nv):
                vn[j] = v[j] + dt * k1[j]
            integrate_configuration(pmi, q, vn, dt, qn)
        else:
            for j in range(nv):
                v2[j] = v[j] + 0.5 * dt * k1[j]
            integrate_configuration(pmi, q, v, 0.5 * dt, qs)
            accelerations(pmf, pmi, qs, v2, tau, pterms, k2, w, m6, r6, fe, cq, sq)
            for j in range(nv):
                v3[j] = v[j] + 0.5 * dt * k2[j]
            integrate_configuration(pmi, q, v2, 0.5 * dt, qs)
            accelerations(pmf, pmi, qs, v3, tau, pterms, k3, w, m6, r6, fe, cq, sq)
            for j in range(nv):
                v4[j] = v[j] + dt * k3[j]
            integrate_configuration(pmi, q, v3, dt, qs)
            accelerations(pmf, pmi, qs, v4, tau, pterms, k4, w, m6, r6, fe, cq, sq)
            for j in range(nv):
                vn[j] = v[j] + dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
                vsum[j] = (v[j] + 2.0 * v2[j] + 2.0 * v3[j] + v4[j]) / 6.0
            integrate_configuration(pmi, q, vsum, dt, qn)
        if limit_mode != LIMITS_IGNORE:
            joint = apply_limits(pmi, lower, upper, qn, vn, limit_mode)
            if joint >= 0:
                status[0], status[1], status[2] = STATUS_LIMIT, k + 1, joint
                return k + 1 - step0
        if not (finite_row(qn) and finite_row(vn)):
            bad = -1
            for j in range(nv):
                if not math.isfinite(vn[j]):
                    bad = j
                    break
            status[0], status[1], status[2] = STATUS_NONFINITE, k + 1, bad
            return k + 1 - step0
    return nsteps
