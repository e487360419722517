"""One step of the simulator's free-space integrators, and its derivatives for iLQR, DDP and tuning.

    q1, v1 = step(model, q, v, tau, dt)                  # exactly what simulate() computes for one step
    Fx, Fu = step_derivatives(model, q, v, tau, dt)      # d x+/d x (2nv, 2nv), d x+/d u (2nv, nv)

The state is x = (q, v) with q taken in its tangent space (nv coordinates, free joints perturbed
in their body frame as robodyn.integrate does: q (+) delta = M(q) exp(delta)), and u = tau. So, to
first order, with dx = (dq, dv) and difference(model, q+, q+') the tangent of the next configuration:

    (difference(q+, q+'), v+' - v+) = Fx dx + Fu du.

Integrators, as in simulate(): "semi-implicit-euler" (robodyn.kernels.simulation.
semi_implicit_update, whose free joints step their origin's world velocity and their body angular
velocity), "rk4" (step_rk4, the torque held over the step) and "implicit-damping" (semi-implicit
Euler with the viscous damping taken implicitly). The step is that of free space without the
simulator's torque saturation and joint position limits (both are non-smooth and left to the
caller); the joint terms follow simulate(): rigid body plus armature, friction=True for the
model's joint friction (its Coulomb part has zero derivative away from v = 0).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._inputs import checked_states, positive
from ..dynamics._common import NDARRAY, NO_FORCES, require_inertia
from ..dynamics.derivatives import NO_OUTPUT, run_derivatives
from ..errors import DataError
from ..kernels import derivatives as _kd
from ..kernels.derivatives import MODE_STEP, MODE_STEP_DERIVATIVES
from ..model.model import Model
from .simulator import INTEGRATORS, _plant_buffers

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


def step(model: Model, q: ArrayLike, v: ArrayLike, tau: ArrayLike, dt: float, *,
         integrator: str = "semi-implicit-euler", friction: bool = False,
         armature: bool = True) -> tuple[Array, Array]:
    """(q+, v+) one step of dt s from (q, v) under tau (N m), as simulate() steps in free space
    (no torque saturation, no joint limits). One sample (nq,), (nv,) or a batch (N, ...)."""
    plant = _plant(model, dt, integrator, friction, armature)
    out = np.empty((1, 1, model.nq)), np.empty((1, 1, model.nv))
    if _one_sample(model, MODE_STEP, q, v, tau, plant, out):
        return out[0][0, 0], out[1][0, 0]
    (Q, V, T), single = _states(model, "step", q, v, tau)
    mf, terms, code, dt = plant
    n = Q.shape[0]
    QN, VN = np.empty((n, 1, model.nq)), np.empty((n, 1, model.nv))
    run_derivatives(model, MODE_STEP, Q, V, T, (QN, VN, NO_OUTPUT), terms=terms, integrator=code, dt=dt, mf=mf)
    return (QN[0, 0], VN[0, 0]) if single else (QN[:, 0], VN[:, 0])


def step_derivatives(model: Model, q: ArrayLike, v: ArrayLike, tau: ArrayLike, dt: float, *,
                     integrator: str = "semi-implicit-euler", friction: bool = False,
                     armature: bool = True) -> tuple[Array, Array]:
    """(Fx, Fu) of one `step`: Fx = d(q+, v+)/d(q, v) (2nv, 2nv), Fu = d(q+, v+)/dtau (2nv, nv),
    or (N, 2nv, 2nv), (N, 2nv, nv) for a batch; configurations in the tangent space (module doc).

    Units: Fx is dimensionless in its q-q and v-v blocks, s in q-v, 1/s in v-q; Fu in s^2/kg m^2
    (rad per N m) for q and s/kg m^2 for v (for a revolute joint).
    """
    plant = _plant(model, dt, integrator, friction, armature)
    nv = model.nv
    out = np.empty((1, 2 * nv, 2 * nv)), np.empty((1, 2 * nv, nv))
    if _one_sample(model, MODE_STEP_DERIVATIVES, q, v, tau, plant, out):
        return out[0][0], out[1][0]
    (Q, V, T), single = _states(model, "step_derivatives", q, v, tau)
    mf, terms, code, dt = plant
    n = Q.shape[0]
    FX, FU = np.empty((n, 2 * nv, 2 * nv)), np.empty((n, 2 * nv, nv))
    run_derivatives(model, MODE_STEP_DERIVATIVES, Q, V, T, (FX, FU, NO_OUTPUT), terms=terms, integrator=code, dt=dt,
                    mf=mf)
    return (FX[0], FU[0]) if single else (FX, FU)
