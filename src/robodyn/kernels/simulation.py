"""Compiled time stepping in named stages over one workspace (MuJoCo's pipeline order).

Each physics step k runs:

1. position stage     world poses of bodies and geometries, collision detection: contacts
2. velocity stage     body velocities (for the contacts' relative velocities)
3. control stage      the controller's torque at control instants, held in between (zero-order
                      hold) and saturated at the torque limits
4. force stage        passive and constraint forces as body wrenches: soft contact (robodyn.contact)
5. acceleration stage forward dynamics (ABA) under the torque and the wrenches
6. integration stage  semi-implicit Euler, or RK4 in free space; then the joint position limits
                      (a projection: an inelastic stop, or an error)

Stages 1, 2 and 4 run only for models with contact. A new force enters in the force stage and
nowhere else; the integrator knows nothing of where forces come from. The workspace, the
plant, the control law and the record are named tuples of arrays (see `robodyn.simulation.stepper`).
Stages that take them are inlined (jit_inline): passing a tuple of arrays to a compiled call costs
a reference count per array, which per contact or per step adds up to microseconds.
"""

from __future__ import annotations

import math

from ..contact import rigid as rigid_contact
from ..contact import stage as contact_stage
from ..model.joints import FREE
from ..model.layout import I_CODE, I_IQ, I_IV, MI_NB
from .aba import aba
from .common import JOINT_ARMATURE, finite_row, runtime_false, runtime_one
from .rnea import rnea
from .spatial import body_int, jit, jit_inline, kernel, mul_mtv, mul_mv, quaternion_rotation
from .trig import sincos_block

# integrators
SEMI_IMPLICIT_EULER, RK4 = 0, 1
# controllers: torques from outside (a Python controller or none), joint PID, PD plus gravity,
# computed torque, feedforward (inverse dynamics of the reference) plus PD
CTRL_EXTERNAL, CTRL_PID, CTRL_PD_GRAVITY, CTRL_COMPUTED_TORQUE, CTRL_FEEDFORWARD_PD = 0, 1, 2, 3, 4
# joint position limits
LIMITS_IGNORE, LIMITS_CLAMP, LIMITS_ERROR, LIMITS_CONSTRAINT = 0, 1, 2, 3  # constraint: rows of the rigid solver
# status codes beside "ran to the end" (-1): the state became non-finite, a limit was hit (error
# mode), the contact buffers are full (the caller grows them and resumes at that step)
STATUS_OK, STATUS_NONFINITE, STATUS_LIMIT, STATUS_CAPACITY = -1, 1, 2, 3


# ---------------------------------------------------------------- stage 6 helpers: integration
@jit
def integrate_configuration(mi, q, v, h, out):
    """out = q (+) h v: coordinates add; a free joint moves along exp(h v) in its body frame."""
    for i in range(mi[MI_NB]):
        iq, iv = body_int(mi, i, I_IQ), body_int(mi, i, I_IV)
        if body_int(mi, i, I_CODE) != FREE:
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


@kernel
def integrate_batch(mi, Q, V, h, out):
    """out[k] = Q[k] (+) h V[k] for a batch (the one configuration integration of robodyn)."""
    for k in range(Q.shape[0]):
        integrate_configuration(mi, Q[k], V[k], h, out[k])


@jit
def semi_implicit_update(mi, q, v, qdd, dt, qn, vn):
    """Semi-implicit Euler: v+ = v + dt qdd, q+ = q (+) dt v+ for 1-DoF joints. A free joint steps
    its origin's world velocity, v_w+ = v_w + dt a_w with a_w the classical acceleration of the origin
    (R (a + w x v)), and its body angular velocity, w+ = w + dt dw; then p+ = p + dt v_w+ and
    R+ = R exp(dt w+). (Stepping the body-frame linear velocity directly would turn it with an
    explicit rotation each step and add energy to a spinning body.)"""
    for i in range(mi[MI_NB]):
        iq, iv = body_int(mi, i, I_IQ), body_int(mi, i, I_IV)
        if body_int(mi, i, I_CODE) != FREE:
            vn[iv] = v[iv] + dt * qdd[iv]
            qn[iq] = q[iq] + dt * vn[iv]
            continue
        x, y, z, s = q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6]
        n = 1.0 / math.sqrt(x * x + y * y + z * z + s * s)
        R = quaternion_rotation(x * n, y * n, z * n, s * n)
        vb, w = (v[iv], v[iv + 1], v[iv + 2]), (v[iv + 3], v[iv + 4], v[iv + 5])
        ab = (qdd[iv] + w[1] * vb[2] - w[2] * vb[1], qdd[iv + 1] + w[2] * vb[0] - w[0] * vb[2],
              qdd[iv + 2] + w[0] * vb[1] - w[1] * vb[0])
        vw, aw = mul_mv(R, vb), mul_mv(R, ab)
        vw = (vw[0] + dt * aw[0], vw[1] + dt * aw[1], vw[2] + dt * aw[2])
        for r in range(3):
            vn[iv + 3 + r] = v[iv + 3 + r] + dt * qdd[iv + 3 + r]
            qn[iq + r] = q[iq + r] + dt * vw[r]
        # orientation: q * exp(dt w+ / 2), then the new body-frame linear velocity
        wx, wy, wz = dt * vn[iv + 3], dt * vn[iv + 4], dt * vn[iv + 5]
        th = math.sqrt(wx * wx + wy * wy + wz * wz)
        half_sin = 0.5 - th * th / 48.0 if th < 1e-8 else math.sin(0.5 * th) / th
        ex, ey, ez, es = wx * half_sin, wy * half_sin, wz * half_sin, math.cos(0.5 * th)
        x, y, z, s = x * n, y * n, z * n, s * n
        qx = s * ex + x * es + y * ez - z * ey
        qy = s * ey - x * ez + y * es + z * ex
        qz = s * ez + x * ey - y * ex + z * es
        qw = s * es - x * ex - y * ey - z * ez
        qn[iq + 3], qn[iq + 4], qn[iq + 5], qn[iq + 6] = qx, qy, qz, qw
        vb = mul_mtv(quaternion_rotation(qx, qy, qz, qw), vw)
        vn[iv], vn[iv + 1], vn[iv + 2] = vb[0], vb[1], vb[2]


@jit
def apply_limits(mi, lower, upper, q, v, mode):
    """Joint position limits: clamp (an inelastic stop) or report the first joint beyond one (-1: none)."""
    for i in range(mi[MI_NB]):
        if body_int(mi, i, I_CODE) == FREE:
            continue
        iq, iv = body_int(mi, i, I_IQ), body_int(mi, i, I_IV)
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


# ---------------------------------------------------------------- stage 3: control
@jit
def pid_law(gains, ilimit, tau_limit, q, v, ref, integ, hdt, tau):
    """Joint PID with anti-windup into tau; integ (the integral of the error, rad s) is updated.

    The integral is bounded by ilimit / Ki and frozen while the output saturates at tau_limit in
    the direction of the error. The one implementation: the Python PID calls it too.
    """
    qd, vd = ref[0], ref[1]
    for j in range(v.shape[0]):
        e = qd[j] - q[j]
        u = gains[0, j] * e + gains[1, j] * integ[j] + gains[2, j] * (vd[j] - v[j])
        saturated = (u > tau_limit[j] and e > 0.0) or (u < -tau_limit[j] and e < 0.0)
        if not saturated:
            integ[j] += e * hdt
            if gains[1, j] > 0.0:
                bound = ilimit[j] / gains[1, j]
                integ[j] = min(max(integ[j], -bound), bound)
        tau[j] = gains[0, j] * e + gains[1, j] * integ[j] + gains[2, j] * (vd[j] - v[j])


@jit_inline
def control_torque(law, q, v, ref, integ, tau_limit, tau, aux, dyn):
    """The built-in controller's torque into tau (PID integral `integ` updated).

    The controller's model (law.cmf, law.cmi) gives M, C qd and g through its inverse dynamics,
    with its joint terms law.cterms.
    """
    nv = v.shape[0]
    qd, vd, ad = ref[0], ref[1], ref[2]
    gains, cq, sq, fe, w = law.gains, dyn.cq, dyn.sq, dyn.fe, dyn.w
    cmf, cmi, cterms = law.cmf, law.cmi, law.cterms
    no_fext, unit, no_terms = runtime_false(cmi), runtime_one(cmi), cterms & 0  # see runtime_false
    code = law.code
    if code == CTRL_COMPUTED_TORQUE:  # tau = M(q) a_cmd + C(q, qd) qd + g(q), a_cmd = a_d + Kd de + Kp e
        for j in range(nv):
            aux[j] = ad[j] + gains[2, j] * (vd[j] - v[j]) + gains[0, j] * (qd[j] - q[j])
        sincos_block(q, cq, sq)
        rnea(cmf, cmi, q, cq, sq, v, aux[:nv], fe, no_fext, unit, cterms, tau, w)
    elif code == CTRL_PD_GRAVITY or code == CTRL_FEEDFORWARD_PD:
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
    else:
        pid_law(gains, law.ilimit, tau_limit, q, v, ref, integ, law.hdt, tau)


@kernel
def controller_output(law, q, v, ref, integ, tau_limit, tau, ws):
    """One call of a built-in controller from Python (the same law as in the compiled loop)."""
    control_torque(law, q, v, ref, integ, tau_limit, tau, ws.ctrl.aux, ws.dyn)


@jit_inline
def control_stage(law, k, q, v, inputs, tau_limit, ctrl, dyn):
    """At control instants, the controller's torque from the measured state (state + sensor noise),
    saturated, into ctrl.tau (held between instants). False when the torque is not finite."""
    if k % law.control_every != 0:
        return True
    c = k // law.control_every
    nq, nv = law.nq, v.shape[0]  # the controller sees the first law.nq / law.nv coordinates
    tau = ctrl.tau
    if law.code == CTRL_EXTERNAL:
        for j in range(nv):
            tau[j] = inputs.tau_external[j]
    else:
        qm, vm, noise = ctrl.qm, ctrl.vm, inputs.noise
        for j in range(nq):
            qm[j] = q[j] + noise[c, 0, j]
        for j in range(law.nv):
            vm[j] = v[j] + noise[c, 1, j]
        control_torque(law, qm[:nq], vm[: law.nv], inputs.ref[c], ctrl.integ, tau_limit, tau[: law.nv], ctrl.aux, dyn)
        for j in range(law.nv, nv):
            tau[j] = 0.0
    for j in range(nv):
        tau[j] = min(max(tau[j], -tau_limit[j]), tau_limit[j])
    return finite_row(tau)


# ---------------------------------------------------------------- stage 5: acceleration
@jit
def accelerations(mf, mi, terms, q, v, tau, fext, use_fext, qdd, dyn):
    """qdd = forward dynamics of the plant at (q, v) under tau and body wrenches fext (kernel frames)."""
    sincos_block(q, dyn.cq, dyn.sq)
    aba(mf, mi, q, dyn.cq, dyn.sq, v, tau, fext, use_fext, terms, qdd, dyn.w, dyn.m6, dyn.r6)


# ---------------------------------------------------------------- one step
@jit
def contact_step(mf, mi, dt, scene, k, q, v, dyn, contact, log, nlog):
    """Stages 1, 2 and 4 for a model with contact: contacts, soft forces as wrenches
    (contact.forces.fext), the log. STATUS_OK, or STATUS_CAPACITY when a buffer is too small."""
    kin, broad, found, memory, forces = contact
    if scene.record and not contact_stage.log_room(found, log, nlog):
        return STATUS_CAPACITY
    status = contact_stage.contact_forces(mf, mi, scene, q, v, dt, kin, broad, found, memory, forces, dyn.cq, dyn.sq)
    if status == STATUS_OK and scene.record:
        contact_stage.log_contacts(found, k, log, nlog)
    return status


@jit_inline
def rigid_contact_step(plant, scene, k, q, v, tau, qdd, dyn, contact, rig, record):
    """Stages 1, 2, 4 and 5 with rigid contact (robodyn.contact.rigid): the free acceleration, then
    the contact impulses as M^-1 J^T lambda / h added to it; the residuals into record.residuals[k]."""
    kin, broad, found, memory, forces = contact
    if scene.record and not contact_stage.log_room(found, record.contacts, record.ncontacts):
        return STATUS_CAPACITY
    mf, mi, terms = plant.mf, plant.mi, plant.terms
    accelerations(mf, mi, terms, q, v, tau, dyn.fe, runtime_false(mi), qdd, dyn)
    status = rigid_contact.rigid_step(mf, mi, (terms & JOINT_ARMATURE) != 0, plant.dt, scene, kin, broad, found,
                                      memory, rig, q, v, qdd, dyn, plant.lower, plant.upper,
                                      plant.limit_mode == LIMITS_CONSTRAINT)
    if status != STATUS_OK:
        return status
    out = record.residuals[k]
    for j in range(out.shape[0]):
        out[j] = rig.res[j]
    if scene.record:
        contact_stage.log_contacts(found, k, record.contacts, record.ncontacts)
    return STATUS_OK


@jit_inline
def step_rk4(plant, q, v, qn, vn, tau, fe, stages, dyn):
    """Classic fourth-order Runge-Kutta with the torque held over the step (free space)."""
    dt, nv, mf, mi, terms = plant.dt, v.shape[0], plant.mf, plant.mi, plant.terms
    no = runtime_false(mi)
    k1, k2, k3, k4, v2, v3, v4, qs, vsum = stages
    accelerations(mf, mi, terms, q, v, tau, fe, no, k1, dyn)
    for j in range(nv):
        v2[j] = v[j] + 0.5 * dt * k1[j]
    integrate_configuration(mi, q, v, 0.5 * dt, qs)
    accelerations(mf, mi, terms, qs, v2, tau, fe, no, k2, dyn)
    for j in range(nv):
        v3[j] = v[j] + 0.5 * dt * k2[j]
    integrate_configuration(mi, q, v2, 0.5 * dt, qs)
    accelerations(mf, mi, terms, qs, v3, tau, fe, no, k3, dyn)
    for j in range(nv):
        v4[j] = v[j] + dt * k3[j]
    integrate_configuration(mi, q, v3, dt, qs)
    accelerations(mf, mi, terms, qs, v4, tau, fe, no, k4, dyn)
    for j in range(nv):
        vn[j] = v[j] + dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        vsum[j] = (v[j] + 2.0 * v2[j] + 2.0 * v3[j] + v4[j]) / 6.0
    integrate_configuration(mi, q, vsum, dt, qn)


@jit
def first_nonfinite(x):
    for j in range(x.shape[0]):
        if not math.isfinite(x[j]):
            return j
    return -1


@jit_inline
def finish_step(plant, k, v, qn, vn, tau, qdd, record, status):
    """Record the step's torque and acceleration, then joint limits and the finiteness check.
    Returns False (status set) when the run must stop after step k."""
    for j in range(v.shape[0]):
        record.TAU[k, j] = tau[j]
        record.A[k, j] = qdd[j]
    if plant.limit_mode != LIMITS_IGNORE and plant.limit_mode != LIMITS_CONSTRAINT:
        joint = apply_limits(plant.mi, plant.lower, plant.upper, qn, vn, plant.limit_mode)
        if joint >= 0:
            status[0], status[1], status[2] = STATUS_LIMIT, k + 1, joint
            return False
    if not (finite_row(qn) and finite_row(vn)):
        status[0], status[1], status[2] = STATUS_NONFINITE, k + 1, first_nonfinite(vn)
        return False
    return True


@jit_inline
def held_torque(law, k, q, v, inputs, tau_limit, ctrl, dyn, status):
    """Stage 3 for step k (a Python controller's held torque is copied in). False (status set)
    when the torque is not finite."""
    tau = ctrl.tau
    if law.code == CTRL_EXTERNAL:
        for j in range(v.shape[0]):
            tau[j] = min(max(inputs.tau_external[j], -tau_limit[j]), tau_limit[j])
        return True
    if control_stage(law, k, q, v, inputs, tau_limit, ctrl, dyn):
        return True
    status[0], status[1], status[2] = STATUS_NONFINITE, k, -1
    return False


# Three chunk kernels, one per kind of run, so that a program compiles only what it runs (numba
# compiles every branch of a function): free space, soft contact, rigid contact. Each step is
# stage 3 (held_torque), the kind's stages, then finish_step.
@kernel
def simulate_chunk(plant, law, scene, inputs, step0, nsteps, ws, record, status):
    """Free space: advance steps step0 .. step0 + nsteps - 1 (semi-implicit Euler or RK4);
    record.Q[k], record.V[k] hold the state at step k (given for step0). Records A[k] (acceleration
    over step k) and TAU[k] (applied torque).

    status (3,) = [code, step, index] of the first problem (code -1 when the chunk ran to the end;
    index: the velocity coordinate, the joint at its limit, or -1). Returns the steps taken.
    """
    dyn, ctrl, stages = ws.dyn, ws.ctrl, ws.stages
    tau, qdd, fe = ctrl.tau, stages.k1, ws.contact.forces.fext
    no = runtime_false(plant.mi)
    status[0] = STATUS_OK
    for k in range(step0, step0 + nsteps):
        q, v, qn, vn = record.Q[k], record.V[k], record.Q[k + 1], record.V[k + 1]
        if not held_torque(law, k, q, v, inputs, plant.tau_limit, ctrl, dyn, status):
            return k - step0
        if plant.integrator == RK4:
            step_rk4(plant, q, v, qn, vn, tau, fe, stages, dyn)
        else:
            accelerations(plant.mf, plant.mi, plant.terms, q, v, tau, fe, no, qdd, dyn)  # stage 5
            semi_implicit_update(plant.mi, q, v, qdd, plant.dt, qn, vn)  # stage 6
        if not finish_step(plant, k, v, qn, vn, tau, qdd, record, status):
            return k + 1 - step0
    return nsteps


@kernel
def simulate_soft_chunk(plant, law, scene, inputs, step0, nsteps, ws, record, status):
    """Soft contact (semi-implicit Euler): as simulate_chunk, with stages 1, 2 and 4 (contacts and
    their forces as body wrenches) before the acceleration. STATUS_CAPACITY: grow and resume."""
    dyn, ctrl, stages, contact = ws.dyn, ws.ctrl, ws.stages, ws.contact
    tau, qdd, fe, loaded = ctrl.tau, stages.k1, contact.forces.fext, contact.forces.nbody_force
    mf, mi, dt = plant.mf, plant.mi, plant.dt
    status[0] = STATUS_OK
    for k in range(step0, step0 + nsteps):
        q, v, qn, vn = record.Q[k], record.V[k], record.Q[k + 1], record.V[k + 1]
        if not held_torque(law, k, q, v, inputs, plant.tau_limit, ctrl, dyn, status):
            return k - step0
        code = contact_step(mf, mi, dt, scene, k, q, v, dyn, contact, record.contacts, record.ncontacts)
        if code != STATUS_OK:
            status[0], status[1], status[2] = code, k, -1
            return k - step0
        accelerations(mf, mi, plant.terms, q, v, tau, fe, loaded[0] > 0, qdd, dyn)  # stage 5
        semi_implicit_update(mi, q, v, qdd, dt, qn, vn)  # stage 6
        if not finish_step(plant, k, v, qn, vn, tau, qdd, record, status):
            return k + 1 - step0
    return nsteps


@kernel
def simulate_rigid_chunk(plant, law, scene, inputs, step0, nsteps, ws, record, status):
    """Rigid contact (velocity-level time stepping): as simulate_chunk, with the contact impulses
    of robodyn.contact.rigid solved in stages 1-5. STATUS_CAPACITY: grow and resume."""
    dyn, ctrl, stages, contact, rig = ws
    tau, qdd = ctrl.tau, stages.k1
    status[0] = STATUS_OK
    for k in range(step0, step0 + nsteps):
        q, v, qn, vn = record.Q[k], record.V[k], record.Q[k + 1], record.V[k + 1]
        if not held_torque(law, k, q, v, inputs, plant.tau_limit, ctrl, dyn, status):
            return k - step0
        code = rigid_contact_step(plant, scene, k, q, v, tau, qdd, dyn, contact, rig, record)
        if code != STATUS_OK:
            status[0], status[1], status[2] = code, k, -1
            return k - step0
        semi_implicit_update(plant.mi, q, v, qdd, plant.dt, qn, vn)  # stage 6
        if not finish_step(plant, k, v, qn, vn, tau, qdd, record, status):
            return k + 1 - step0
    return nsteps
