"""One step of the simulator, and its derivatives for iLQR, DDP and tuning.

    q1, v1 = step(model, q, v, tau, dt)                  # exactly what simulate() computes for one step
    Fx, Fu = step_derivatives(model, q, v, tau, dt)      # d x+/d x (2nv, 2nv), d x+/d u (2nv, nv)
    Fx, Fu = step_derivatives(model, q, v, tau, dt, torque_limits=True, contact=SoftContact(friction="regularized"))

The state is x = (q, v) with q taken in its tangent space (nv coordinates, free joints perturbed
in their body frame as robodyn.integrate does: q (+) delta = M(q) exp(delta)), and u = tau. So, to
first order, with dx = (dq, dv) and difference(model, q+, q+') the tangent of the next configuration:

    (difference(q+, q+'), v+' - v+) = Fx dx + Fu du.

Integrators, as in simulate(): "semi-implicit-euler" (robodyn.kernels.simulation.
semi_implicit_update, whose free joints step their origin's world velocity and their body angular
velocity), "rk4" (step_rk4, the torque held over the step; free space only) and "implicit-damping"
(semi-implicit Euler with the viscous damping taken implicitly). The joint terms follow simulate():
rigid body plus armature, friction=True for the model's joint friction (its Coulomb part has zero
derivative away from v = 0). Joint position limits are not applied (a projection the caller handles).

Torque saturation (torque_limits, as simulate's: True for the model's effort limits, or values;
False, the default here, for none): the step runs under clip(tau, -limit, limit), so Fu's column of
a saturated joint (|tau_j| > limit_j) is zero and Fx is that of the clipped torque. Exactly on the
boundary (|tau_j| == limit_j) clip has two one-sided derivatives, 1 inward and 0 outward; Fu
holds the inward one (the joint counts as unsaturated), the direction an optimiser at the bound can
move.

Soft contact (contact=SoftContact(...)): the step is the simulator's (contact forces from the
state at the start of the step, then semi-implicit Euler), that is the free-space step under
tau + Qc(q, v), Qc the contact forces as joint torques. So Fx = Fx_free + Fu_free dQc/dx with the
analytic dQc/dx of robodyn.contact.soft_derivatives (a plane against spheres, capsules and boxes;
regularized friction; valid while the contact set does not change). Rigid contact has no step
derivatives here: RigidContact raises NotSupportedError (step() itself runs it).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._inputs import checked_states, positive
from ..contact.rigid import RigidContact
from ..contact.soft import SoftContact
from ..contact.soft_derivatives import soft_contact_torques
from ..dynamics._common import NDARRAY, NO_FORCES, require_inertia
from ..dynamics.derivatives import NO_OUTPUT, run_derivatives
from ..errors import DataError, NotSupportedError
from ..kernels import derivatives as _kd
from ..kernels.derivatives import MODE_STEP, MODE_STEP_DERIVATIVES
from ..model.model import Model
from .simulator import INTEGRATORS, _plant_buffers, _torque_limits, simulate

Array = np.ndarray


def _plant(model: Model, dt: float, integrator: str, friction: bool, armature: bool) -> tuple[Array, int, int, float]:
    """(mf, joint terms, integrator code, dt) of the plant simulate() would step."""
    if integrator not in INTEGRATORS:
        raise DataError(f"integrator must be one of {sorted(INTEGRATORS)}, got {integrator!r}")
    dt = positive("dt", dt)
    mf, _, terms = _plant_buffers(model, dt, integrator == "implicit-damping", friction, armature)
    return mf, terms, INTEGRATORS[integrator], dt


def _states(model: Model, what: str, q: ArrayLike, v: ArrayLike, tau: ArrayLike) -> tuple[list[Array], bool]:
    require_inertia(model, what)
    return checked_states(model, q=q, v=v, tau=tau)


def _one_sample(model: Model, mode: int, q: ArrayLike, v: ArrayLike, tau: ArrayLike, plant: tuple,
                out: tuple[Array, Array]) -> bool:
    """The fast path for one sample given as writable contiguous 1-D float64 arrays: True when the
    kernel filled `out` ((1, ., .) each); False to take the general path (which names what is wrong)."""
    if not (type(q) is NDARRAY and type(v) is NDARRAY and type(tau) is NDARRAY and model.has_inertia):
        return False
    mf, terms, code, dt = plant
    try:
        return _kd.derivatives_batch(mf, model.packed.mi, mode, code, dt, q[None], v[None], tau[None], NO_FORCES,
                                     False, terms, out[0], out[1], NO_OUTPUT) == -1
    except TypeError:  # not contiguous writable float64
        return False


def _limits(model: Model, torque_limits: bool | ArrayLike) -> Array | None:
    """The saturation torques (nv,) of `torque_limits` (simulate's meaning), or None for none."""
    if torque_limits is False or torque_limits is None:  # the common case, without arrays
        return None
    limit = _torque_limits(model, torque_limits)
    return None if np.all(np.isinf(limit)) else limit


def _checked_contact(contact: object, integrator: str, what: str) -> SoftContact | RigidContact | None:
    """`contact` when it is None, a SoftContact or a RigidContact with a semi-implicit integrator, else a DataError."""
    if contact is None or isinstance(contact, (SoftContact, RigidContact)):
        if contact is not None and integrator == "rk4":
            raise DataError(f"{what} with contact runs the semi-implicit Euler integrators ('semi-implicit-euler', "
                            "'implicit-damping'); rk4 is for free space")
        return contact
    raise DataError(f"contact must be a robodyn.SoftContact, a robodyn.RigidContact or None, got "
                    f"{type(contact).__name__}")


def step(model: Model, q: ArrayLike, v: ArrayLike, tau: ArrayLike, dt: float, *,
         integrator: str = "semi-implicit-euler", friction: bool = False, armature: bool = True,
         torque_limits: bool | ArrayLike = False, contact: SoftContact | RigidContact | None = None
         ) -> tuple[Array, Array]:
    """(q+, v+) one step of dt s from (q, v) under tau (N m), as simulate() steps (without joint
    position limits): saturated at torque_limits (module doc), with `contact` when given (then by
    simulate() itself). One sample (nq,), (nv,) or a batch (N, ...).

    Note the default: torque_limits=False here (the torque as given, so that an optimiser sees the
    smooth step), where simulate() saturates at the model's effort limits by default; pass
    torque_limits=True to step exactly as simulate() does."""
    plant = _plant(model, dt, integrator, friction, armature)
    contact = _checked_contact(contact, integrator, "step")
    limit = _limits(model, torque_limits)
    out = np.empty((1, 1, model.nq)), np.empty((1, 1, model.nv))
    if limit is None and contact is None and _one_sample(model, MODE_STEP, q, v, tau, plant, out):
        return out[0][0, 0], out[1][0, 0]
    (Q, V, T), single = _states(model, "step", q, v, tau)
    n = Q.shape[0]
    QN, VN = np.empty((n, 1, model.nq)), np.empty((n, 1, model.nv))
    if contact is not None:
        for k in range(n):
            traj = simulate(model, lambda *_, tau=T[k]: tau, Q[k], V[k], duration=plant[3], dt=plant[3],
                            integrator=integrator, position_limits="ignore", torque_limits=torque_limits,
                            friction=friction, armature=armature, contact=contact, advise=False)
            QN[k, 0], VN[k, 0] = traj.q[1], traj.v[1]
    else:
        mf, terms, code, dt = plant
        T = T if limit is None else np.clip(T, -limit, limit)
        run_derivatives(model, MODE_STEP, Q, V, T, (QN, VN, NO_OUTPUT), terms=terms, integrator=code, dt=dt, mf=mf)
    return (QN[0, 0], VN[0, 0]) if single else (QN[:, 0], VN[:, 0])


def step_derivatives(model: Model, q: ArrayLike, v: ArrayLike, tau: ArrayLike, dt: float, *,
                     integrator: str = "semi-implicit-euler", friction: bool = False, armature: bool = True,
                     torque_limits: bool | ArrayLike = False, contact: SoftContact | None = None
                     ) -> tuple[Array, Array]:
    """(Fx, Fu) of one `step`: Fx = d(q+, v+)/d(q, v) (2nv, 2nv), Fu = d(q+, v+)/dtau (2nv, nv),
    or (N, 2nv, 2nv), (N, 2nv, nv) for a batch; configurations in the tangent space (module doc).
    torque_limits: zero columns of Fu for saturated joints; contact: a SoftContact with
    friction="regularized" (RigidContact raises NotSupportedError).

    Units: Fx is dimensionless in its q-q and v-v blocks, s in q-v, 1/s in v-q; Fu in s^2/kg m^2
    (rad per N m) for q and s/kg m^2 for v (for a revolute joint).
    """
    plant = _plant(model, dt, integrator, friction, armature)
    if isinstance(_checked_contact(contact, integrator, "step_derivatives"), RigidContact):
        raise NotSupportedError("step_derivatives through rigid contact (RigidContact) is not supported: its "
                                "impulses solve a complementarity problem whose derivatives are not implemented; use "
                                "contact=SoftContact(friction='regularized') for differentiable contact")
    limit = _limits(model, torque_limits)
    nv = model.nv
    out = np.empty((1, 2 * nv, 2 * nv)), np.empty((1, 2 * nv, nv))
    if limit is None and contact is None and _one_sample(model, MODE_STEP_DERIVATIVES, q, v, tau, plant, out):
        return out[0][0], out[1][0]
    (Q, V, T), single = _states(model, "step_derivatives", q, v, tau)
    mf, terms, code, dt = plant
    n = Q.shape[0]
    if limit is not None:
        inside = np.abs(T) <= limit  # on the boundary: the inward derivative (module doc)
        T = np.clip(T, -limit, limit)
    if contact is not None:
        torques = [soft_contact_torques(model, Q[k], V[k], contact) for k in range(n)]
        T = T + np.array([Qc for Qc, _, _ in torques])
    FX, FU = np.empty((n, 2 * nv, 2 * nv)), np.empty((n, 2 * nv, nv))
    run_derivatives(model, MODE_STEP_DERIVATIVES, Q, V, T, (FX, FU, NO_OUTPUT), terms=terms, integrator=code, dt=dt,
                    mf=mf)
    if contact is not None:  # the contact torques' dependence on the state, through d x+/d tau
        for k, (_, dQ, dV) in enumerate(torques):
            FX[k] += FU[k] @ np.hstack([dQ, dV])
    if limit is not None:
        FU *= inside[:, None, :]
    return (FX[0], FU[0]) if single else (FX, FU)
