"""simulate(): integrate the forward dynamics of a plant under a controller.

Integrators: "semi-implicit-euler" (symplectic: v += dt qdd, then q moves with the new v),
"rk4" (classic fourth order, torque held over the step) and "implicit-damping" (semi-implicit
Euler with the joint viscous damping taken implicitly, (M + dt D) qdd = tau - h - D v, stable
for stiff damping; MuJoCo's implicit damping does the same).

Joint terms follow inverse_dynamics' convention: the plant is the rigid body with its armature
by default, and the model's joint friction (URDF damping and friction) acts only with
``friction=True`` (pass it to simulate the real plant; "implicit-damping" then takes the viscous
part implicitly); ``armature=False`` drops the rotor inertia.

Joint position limits: "clamp" (default) stops a joint at its limit like an inelastic hard
stop (position clamped, velocity into the limit zeroed; with RigidContact the limits are instead
unilateral constraints of the same complementarity problem as the contacts, robodyn.contact.limits,
so the stop's impulse acts through the whole tree); "error" stops the simulation with a
SimulationError; "ignore" lets joints pass. Torques saturate at the model's effort limits
(torque_limits=True) or at given values.

Built-in controllers and the plant run in compiled code; a Python controller (any callable
tau = f(t, q, v, q_d, v_d, a_d)) is called once per control period. On failure (non-finite
state or torque, a limit in "error" mode, a controller's bad output or exception) a
SimulationError names the time step and joint, and carries what was simulated so far as
`.result`. Ctrl-C stops the run between chunks and returns the partial trajectory (with a
warning; `traj.meta["interrupted"]` is True).

Contact: `contact=SoftContact(...)` turns on collision detection between the model's geometries
and soft contact forces (robodyn.contact); the stability advisor runs first and warns when dt
is beyond its stable limit or bodies start in deep penetration. Every contact of every step is
in `traj.contacts`. Contact runs with the semi-implicit Euler integrators.

`contact=RigidContact(...)` solves rigid contact with exact Coulomb friction at the velocity level
(robodyn.contact.rigid): impulses instead of springs, no stiffness to tune; the solver's residuals
at every step are in `traj.solver`, and a ContactSolverWarning names the steps that missed the
tolerance (a PainleveWarning those in a Painleve configuration).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .._inputs import per_joint, positive
from ..contact import rigid as _rigid
from ..contact.limits import limited_dofs
from ..contact.rigid import RigidContact
from ..contact.scene import grown, pack_scene, unsupported_pairs
from ..contact.soft import SoftContact
from ..contact.stage import LOGW
from ..control.controllers import Controller
from ..control.references import Reference
from ..errors import DataError, SimulationError
from ..kernels import simulation as _k
from ..kernels.common import JOINT_ARMATURE, JOINT_FRICTION
from ..model.layout import F_ARMATURE
from ..model.model import Model
from . import stepper as sp
from .result import ContactRecord, SolverRecord, Trajectory

Array = np.ndarray

INTEGRATORS = {"semi-implicit-euler": _k.SEMI_IMPLICIT_EULER, "rk4": _k.RK4, "implicit-damping": _k.SEMI_IMPLICIT_EULER}
"""The `integrator=` names simulate accepts, each to its kernel code (see the module docstring)."""
LIMITS = {"ignore": _k.LIMITS_IGNORE, "clamp": _k.LIMITS_CLAMP, "error": _k.LIMITS_ERROR}
CHUNK = 2000  # physics steps per compiled call (progress reports and interrupts in between)
MAX_RECORD_BYTES = 8 * 2**30  # the states, accelerations and torques of one run, recorded every step


@dataclass
class SensorNoise:
    """White Gaussian noise on the positions (rad or m) and velocities the controller sees."""

    q: float = 0.0
    v: float = 0.0
    seed: int | None = None

    def __post_init__(self):
        for key in ("q", "v"):
            value = getattr(self, key)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise DataError(f"SensorNoise {key} must be a standard deviation (a number), got {value!r}") from None
            if not (np.isfinite(value) and value >= 0):
                raise DataError(f"SensorNoise {key} must be a finite standard deviation >= 0, got {value!r}")
            setattr(self, key, value)

    def draw(self, n: int, nq: int, nv: int) -> Array:
        """Gaussian noise for n control steps, (n, 2, max(nq, nv)): position noise in [:, 0], velocity in [:, 1]."""
        rng = np.random.default_rng(self.seed)
        out = np.zeros((n, 2, max(nq, nv)))
        if self.q:
            out[:, 0, :nq] = rng.normal(0.0, self.q, (n, nq))
        if self.v:
            out[:, 1, :nv] = rng.normal(0.0, self.v, (n, nv))
        return out


def _state(model: Model, q0, v0) -> tuple[Array, Array]:
    q = model.initial_configuration() if q0 is None else np.array(q0, dtype=float)
    v = np.zeros(model.nv) if v0 is None else np.array(v0, dtype=float)
    if q.shape != (model.nq,) or v.shape != (model.nv,):
        raise DataError(f"initial state needs q0 of shape ({model.nq},) and v0 of shape ({model.nv},), "
                        f"got {q.shape} and {v.shape}")
    for name, x, names in (("q0", q, model.configuration_names), ("v0", v, model.velocity_names)):
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            raise DataError(f"{name} is not finite at {names[bad[0]]!r}")
    return q, v


def _plant_buffers(model: Model, dt: float, implicit: bool, friction: bool, armature: bool):
    mf, mi = model.packed.mf, model.packed.mi
    terms = (JOINT_FRICTION if friction else 0) | (JOINT_ARMATURE if armature else 0)
    if implicit and friction and np.any(model.viscous):
        mf = mf.copy()
        model.packed.dof_floats(mf)[:, F_ARMATURE] = (model.armature if armature else 0.0) + dt * model.viscous
        terms |= JOINT_ARMATURE
    return mf, mi, terms


def _references(reference: Reference | None, q0: Array, nv: int, times: Array, controlled: int | None = None) -> Array:
    """(n, 3, nv) = (q_d, v_d, a_d) at the control instants for the first `controlled` joints
    (default all; q_d = q0 held without a reference); NaN for the coordinates no controller
    tracks and for models whose configuration is not joint-sized."""
    n = nv if controlled is None else controlled
    ref = np.zeros((len(times), 3, nv))
    ref[:, 0, n:] = np.nan
    if reference is None:
        ref[:, 0, :n] = q0[:n] if len(q0) == nv or n < nv else np.nan
        return ref
    q, v, a = reference.evaluate(times)
    if q.shape[1] != n:
        raise DataError(f"reference has {q.shape[1]} joints, the controller drives {n} of the model's {nv} "
                        "velocity coordinates")
    ref[:, 0, :n], ref[:, 1, :n], ref[:, 2, :n] = q, v, a
    return ref


#: a speed (rad/s or m/s) past which a run is taken as unstable: no robot joint or object gets near it
RUNAWAY_SPEED = 1e4


class UnstableRunWarning(UserWarning):
    """A run whose velocities grew past RUNAWAY_SPEED: most often a step too large for the
    controller's gains or the contact stiffness (the run is returned as simulated)."""


def _runaway_warning(model: Model, V: Array, dt: float) -> None:
    """Warn (UnstableRunWarning) naming the first step and velocity past RUNAWAY_SPEED, if any."""
    fast = np.abs(V) > RUNAWAY_SPEED  # NaN compares False
    if not fast.any():
        return
    k = int(np.argmax(fast.any(axis=1)))
    j = int(np.argmax(fast[k]))
    peak = np.nanmax(np.abs(V))
    warnings.warn(f"the run looks unstable: {model.velocity_names[j]!r} reached {V[k, j]:.3g} at step {k} "
                  f"(t = {k * dt:.6g} s), past {RUNAWAY_SPEED:g} (rad/s or m/s), and |v| {peak:.3g} by the end; "
                  f"try a smaller dt (now {dt:g} s), lower gains or softer contact", UnstableRunWarning, stacklevel=3)


def _failure(model: Model, status: Array, dt: float) -> str:
    code, step, joint = (int(x) for x in status)
    where = f"at step {step} (t = {step * dt:.6g} s)"
    if code == _k.STATUS_LIMIT:
        return f"joint {model.joint_names[joint]!r} left its position limits {where}"
    jname = f" in {model.velocity_names[joint]!r}" if joint >= 0 else " in the controller's torque"
    return f"simulation diverged{jname} {where}: the state or torque is not finite"


def _controller(model: Model, controller, pmf, pmi, tau_limit, control_every: int, dt: float):
    """(ControlLaw, built-in?, name) of a controller: built-in ones run compiled, others from Python."""
    builtin = isinstance(controller, Controller) and controller.code != _k.CTRL_EXTERNAL
    if builtin:
        n = controller.controlled_dofs(model)
        law = controller.control_law(n, control_every * dt, control_every, model)
        controller.reset()
        return law, True, controller.name
    if controller is not None and not callable(controller):
        raise DataError(f"controller must be a robodyn controller or a callable, got {type(controller).__name__}")
    law = sp.ControlLaw(_k.CTRL_EXTERNAL, np.zeros((3, model.nv)), np.full(model.nv, np.inf), pmf, pmi, 0,
                        control_every, control_every * dt, model.nq, model.nv)
    name = getattr(controller, "name", getattr(controller, "__name__", "python")) if controller else "none"
    return law, False, name


def _torque_limits(model: Model, torque_limits) -> Array:
    if torque_limits is True:
        return model.effort_limit.copy()
    if torque_limits is False or torque_limits is None:
        return np.full(model.nv, np.inf)
    tau_limit = per_joint(torque_limits, model.nv)
    if tau_limit is None or np.any(np.isnan(tau_limit)) or np.any(tau_limit <= 0):
        raise DataError(f"torque_limits must be positive, one value or {model.nv}, got {torque_limits!r}")
    return tau_limit


def _python_torque(model: Model, controller, name: str, step: int, dt: float, qm, vm, ref) -> Array:
    """The Python controller's torque at `step`, or a SimulationError-ready message (str)."""
    when = f"at step {step} (t = {step * dt:.6g} s)"
    try:
        tau = np.asarray(controller(step * dt, qm, vm, ref[0], ref[1], ref[2]), dtype=float)
    except Exception as e:  # any failure of user code ends the run with what was simulated so far
        return f"controller {name!r} raised {type(e).__name__} {when}: {e}"
    if tau.shape != (model.nv,):
        return f"controller {name!r} returned shape {tau.shape} {when}; expected ({model.nv},)"
    bad = np.flatnonzero(~np.isfinite(tau))
    if bad.size:
        return f"controller {name!r} returned a non-finite torque for {model.velocity_names[bad[0]]!r} {when}"
    return tau


def _contact_setup(model: Model, contact, integrator: str, dt: float, q0: Array, advise_first: bool = True):
    """(ContactScene, packed geometry ids) after the checks and (unless the caller checked the step
    already: `advise_first` False) the stability advice."""
    if contact is None:
        return pack_scene(model, None)
    if not isinstance(contact, (SoftContact, RigidContact)):
        raise DataError(f"contact must be a robodyn.SoftContact, a robodyn.RigidContact or None, got "
                        f"{type(contact).__name__}")
    if integrator == "rk4":
        raise DataError("contact runs with the semi-implicit Euler integrators ('semi-implicit-euler', "
                        "'implicit-damping'); rk4 is for free space")
    scene, ids = pack_scene(model, contact.law_array(), contact.record, warn=True)
    bad = unsupported_pairs(model, scene, ids)
    if bad:
        raise DataError(f"model {model.name!r}: no collision test for the geometry pairs {', '.join(bad[:4])}"
                        f"{' ...' if len(bad) > 4 else ''}; exclude them (Model.with_contact_exclusion) or change a shape")
    if isinstance(contact, RigidContact) or not advise_first:
        return scene, ids
    from ..contact.advisor import advise

    advice = advise(model, contact, q0)
    for message in advice.warnings(dt):
        warnings.warn(message, stacklevel=3)
    return scene, ids


def simulate(model: Model, controller: Controller | Callable | None = None, q0=None, v0=None,
             duration: float = 1.0, dt: float = 1e-3, *, integrator: str = "semi-implicit-euler",
             reference: Reference | None = None, control_dt: float | None = None, noise: SensorNoise | None = None,
             position_limits: str = "clamp", torque_limits=True, friction: bool = False, armature: bool = True,
             contact: SoftContact | RigidContact | None = None, progress: Callable[[float], None] | None = None,
             advise: bool = True) -> Trajectory:
    """Simulate `model` from (q0, v0) for `duration` s with physics step `dt` s (see module doc).

    q0 defaults to the model's initial configuration (an MJCF file's initial pose, else neutral).
    advise: run the soft contact's stability advisor first (False when the caller has checked the
    step for a whole family of runs, as a randomisation sweep does).
    friction: the model's joint friction acts on the plant (off by default: rigid body plus
    armature, as in inverse_dynamics and forward_dynamics).
    """
    duration, dt = positive("duration", duration), positive("dt", dt)
    if integrator not in INTEGRATORS:
        raise DataError(f"integrator must be one of {sorted(INTEGRATORS)}, got {integrator!r}")
    if position_limits not in LIMITS:
        raise DataError(f"position_limits must be one of {sorted(LIMITS)}, got {position_limits!r}")
    control_every = 1
    if control_dt is not None:
        ratio = positive("control_dt", control_dt) / dt
        control_every = int(round(ratio))
        if control_every < 1 or abs(ratio - control_every) > 1e-9 * ratio:
            raise DataError(f"control_dt = {control_dt} must be a whole multiple of dt = {dt}")
    q0, v0 = _state(model, q0, v0)
    nsteps = int(round(duration / dt))
    need = (nsteps + 1) * (model.nq + 3 * model.nv) * 8
    if need > MAX_RECORD_BYTES:
        raise DataError(f"duration = {duration:g} s at dt = {dt:g} s is {nsteps:,} steps: recording them needs "
                        f"{need / 2**30:.1f} GiB (limit {MAX_RECORD_BYTES / 2**30:.0f} GiB); simulate in shorter pieces "
                        "(each run's final state starts the next) or with a larger dt")
    n_ctrl = nsteps // control_every + 1
    ctrl_times = np.arange(n_ctrl) * control_every * dt
    if reference is not None and not isinstance(reference, Reference):
        raise DataError(f"reference must be a robodyn Reference, got {type(reference).__name__}")
    controlled = controller.controlled_dofs(model) if isinstance(controller, Controller) and \
        controller.code != _k.CTRL_EXTERNAL else None
    ref = _references(reference, q0, model.nv, ctrl_times, controlled)
    if isinstance(noise, dict):
        noise = SensorNoise(**noise)
    width = max(model.nq, model.nv)
    noise_arr = noise.draw(n_ctrl, model.nq, model.nv) if noise is not None else np.zeros((n_ctrl, 2, width))
    tau_limit = _torque_limits(model, torque_limits)
    pmf, pmi, pterms = _plant_buffers(model, dt, integrator == "implicit-damping", friction, armature)
    law, builtin, name = _controller(model, controller, pmf, pmi, tau_limit, control_every, dt)
    scene, geometry_ids = _contact_setup(model, contact, integrator, dt, q0, advise)

    # rigid contact runs its stage for the contacts, and for the joint limits when there are no contacts
    limit_rows = limited_dofs(model) if isinstance(contact, RigidContact) and position_limits == "clamp" else 0
    rigid = isinstance(contact, RigidContact) and (scene.active or limit_rows > 0)
    limit_mode = LIMITS[position_limits]
    if rigid and position_limits == "clamp":  # the rigid solver holds the limits as unilateral constraints
        limit_mode = _k.LIMITS_CONSTRAINT
    plant = sp.Plant(pmf, pmi, pterms, model.lower, model.upper, tau_limit, limit_mode, INTEGRATORS[integrator], dt)
    tau_ext = np.zeros(model.nv)
    inputs = sp.Inputs(ref, noise_arr, tau_ext)
    ws = sp.workspace(model.nq, model.nv, model.nbodies, law.cmi[0], ngeom=len(geometry_ids))
    if scene.active:
        ws = sp.with_contact(ws, sp.contact_work(model.nbodies, len(geometry_ids), 16 * len(geometry_ids),
                                                 16 * len(geometry_ids)))
    if rigid:
        ws = ws._replace(rigid=_rigid.rigid_work(model, contact, ws.contact.found.contacts.shape[0] + limit_rows))
    # one compiled loop per kind of run: a program compiles only the kinds it runs
    chunk = _k.simulate_rigid_chunk if rigid else _k.simulate_soft_chunk if scene.active else _k.simulate_chunk
    Q = np.full((nsteps + 1, model.nq), np.nan)
    V = np.full((nsteps + 1, model.nv), np.nan)
    A = np.full((nsteps + 1, model.nv), np.nan)
    TAU = np.full((nsteps + 1, model.nv), np.nan)
    Q[0], V[0] = q0, v0
    log_rows = 4096 if scene.active and scene.record else 1
    record = sp.Record(Q, V, A, TAU, np.empty((log_rows, LOGW)), np.zeros(1, dtype=np.int64),
                       sp.residual_rows(nsteps + 1 if rigid else 1))
    status = np.full(3, -1, dtype=np.int64)

    done, failure, interrupted = 0, None, False
    step = CHUNK if controller is None or builtin else control_every
    try:
        while done < nsteps and failure is None:
            n = min(step, nsteps - done)
            if not builtin and controller is not None:
                c = done // control_every
                tau = _python_torque(model, controller, name, done, dt, Q[done] + noise_arr[c, 0, : model.nq],
                                     V[done] + noise_arr[c, 1, : model.nv], ref[c])
                if isinstance(tau, str):
                    failure = tau
                    break
                tau_ext[:] = tau
            taken = chunk(plant, law, scene, inputs, done, n, ws, record, status)
            done += taken
            if status[0] == _k.STATUS_CAPACITY:
                ws, record = _grow(ws, record, done, nsteps, scene.record)
            elif status[0] != _k.STATUS_OK:
                failure = _failure(model, status, dt) + _contact_culprit(model, record, geometry_ids)
            if progress is not None:
                progress(done / nsteps)
    except KeyboardInterrupt:
        interrupted = True
        warnings.warn(f"simulation interrupted at step {done} (t = {done * dt:.6g} s); returning the partial "
                      "trajectory", stacklevel=2)
    last = done
    DES = np.empty((last + 1, 3, model.nv))
    DES[:last] = ref[np.arange(last) // control_every]  # what the controller was given at each step
    DES[last] = _references(reference, q0, model.nv, np.array([last * dt]), controlled)[0]  # so the final error counts too
    contacts = None
    if scene.active:
        contacts = ContactRecord.from_log(record.contacts[: record.ncontacts[0]], dt,
                                          tuple(model.geometries[k].name for k in geometry_ids),
                                          tuple(int(model.geometries[k].body) for k in geometry_ids),
                                          ("world",) + model.body_names)
    traj = Trajectory(
        t=np.arange(last + 1) * dt, q=Q[: last + 1], v=V[: last + 1], a=A[: last + 1], tau=TAU[: last + 1],
        q_des=DES[: last + 1, 0], v_des=DES[: last + 1, 1], a_des=DES[: last + 1, 2],
        joint_names=model.velocity_names, controller=name,
        meta={"model": model.name, "dt": dt, "integrator": integrator, "control_dt": control_every * dt,
              "interrupted": interrupted},
        configuration_names=model.configuration_names, contacts=contacts,
        solver=SolverRecord.from_rows(contact.solver, contact.tolerance, record.residuals[:last]) if rigid else None,
    )
    if rigid:
        _rigid.convergence_warnings(record.residuals[:last], contact.tolerance, dt, contact.solver)
    if failure is not None:
        raise SimulationError(failure + f"; the {last + 1} samples simulated so far are in .result", traj)
    _runaway_warning(model, V[: last + 1], dt)  # a run that ended in the error above has said it
    return traj


def _contact_culprit(model: Model, record: sp.Record, geometry_ids: list[int]) -> str:
    """'; last contact ...' naming the deepest contact of the last step logged (empty without contacts)."""
    n = int(record.ncontacts[0])
    if n == 0:
        return ""
    log = record.contacts[:n]
    last = log[log[:, 0] == log[-1, 0]]
    row = last[np.argmin(last[:, 10])]
    a, b = (model.geometries[geometry_ids[int(g)]].name for g in row[1:3])
    return (f"; deepest contact at step {int(row[0])}: contact {a!r} - {b!r}, gap {row[10]:.3g} m, "
            f"force {np.linalg.norm(row[11:14]):.3g} N")


def _grow(ws: sp.Workspace, record: sp.Record, done: int, nsteps: int,
          logging: bool) -> tuple[sp.Workspace, sp.Record]:
    """Larger contact buffers (the step that found them too small is then run again). The log grows
    to what the contacts so far predict for the whole run (at least twice its size)."""
    rows, cap = int(record.ncontacts[0]), ws.contact.found.contacts.shape[0]
    if logging and rows + cap > record.contacts.shape[0]:
        predicted = int(1.1 * rows / max(done, 1) * nsteps) + cap
        log = np.empty((max(2 * record.contacts.shape[0], predicted), record.contacts.shape[1]))
        log[:rows] = record.contacts[:rows]
        return ws, record._replace(contacts=log)
    limit_rows = ws.rigid.J.shape[0] - cap  # the rigid buffers' room for joint-limit rows, kept
    ws = sp.with_contact(ws, grown(ws.contact))
    if ws.rigid.params[0] > 0:
        ws = ws._replace(rigid=_rigid.regrown(ws.rigid, ws.contact.found.contacts.shape[0] + limit_rows))
    return ws, record
