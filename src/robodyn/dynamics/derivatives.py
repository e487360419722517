"""Analytical derivatives of inverse and forward dynamics, and the time derivative of a frame Jacobian.

    dtau_dq, dtau_dv, M = inverse_dynamics_derivatives(model, q, v, a)
    dqdd_dq, dqdd_dv, Minv = forward_dynamics_derivatives(model, q, v, tau)

Carpentier and Mansard's recursive derivatives (RSS 2018) of RNEA, O(n d) for a tree of depth d,
and of ABA through them: dqdd/dq = -M^-1 dtau/dq at a = qdd, dqdd/dv = -M^-1 dtau/dv,
dqdd/dtau = M^-1 (robodyn.kernels.derivatives). Compiled, for one sample or a batch (batch
axis first: (N, nv, nv)), on the threads of robodyn.set_num_threads.

Tangent-space convention (Pinocchio's): a column k of d./dq is the derivative along the k-th
velocity coordinate. For revolute and prismatic joints that is d/dq_k; for a free joint it is the
local (body-frame) perturbation q (+) delta of robodyn.integrate, M(q (+) delta) = M(q) exp(delta)
with delta = [linear; angular] in the body frame, not the derivative with respect to the seven
numbers of its position and quaternion. So ``f(integrate(model, q, eps * e_k)) - f(q) ~ eps * df_dq[:, k]``.

The conventions are those of inverse_dynamics and forward_dynamics: rigid body plus armature by
default (M includes the armature), friction=True adds the joint friction (its viscous part to
dtau/dv; the derivative of Coulomb friction is zero away from v = 0 and taken as zero there),
f_ext are external wrenches (nb, 6) or (N, nb, 6), [force; moment about the body origin] in body
coordinates, which move with their bodies.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import DataError
from ..kernels import derivatives as kernels
from ..kernels.common import JOINT_ARMATURE, JOINT_FRICTION
from ..kernels.derivatives import MODE_FORWARD, MODE_INVERSE, frame_jacobian_derivative
from ..model.model import Model
from ._common import NDARRAY, NO_FORCES, empty, external_forces, raise_nonfinite, require_inertia, run, state_batches

Array = np.ndarray


def _terms(friction: bool, armature: bool) -> int:
    return (JOINT_FRICTION if friction else 0) | (JOINT_ARMATURE if armature else 0)


NO_OUTPUT = np.empty((1, 1, 1))


def run_derivatives(model: Model, mode: int, Q: Array, V: Array, X: Array, outputs: tuple[Array, Array, Array],
                    FE: Array = NO_FORCES, use_fext: bool = False, terms: int = 0, integrator: int = 0,
                    dt: float = 0.0, mf: Array | None = None) -> int:
    """derivatives_batch in `mode` over (Q, V, X) (N, .) into `outputs` (N, ., .), split over threads;
    returns the first sample with non-finite inputs, or -1."""
    mf = model.packed.mf if mf is None else mf
    mi = model.packed.mi
    kernel = kernels.derivatives_batch
    if Q.shape[0] == 1:
        return kernel(mf, mi, mode, integrator, dt, Q, V, X, FE, use_fext, terms, *outputs)
    return run(Q.shape[0], lambda s, e: kernel(mf, mi, mode, integrator, dt, Q[s:e], V[s:e], X[s:e],
                                              FE[s:e] if use_fext else FE, use_fext, terms,
                                              *(o if o is NO_OUTPUT else o[s:e] for o in outputs)))


def _derivatives(model: Model, mode: int, what: str, q: ArrayLike, v: ArrayLike, x: ArrayLike, x_name: str,
                 f_ext: ArrayLike | None, terms: int) -> tuple[Array, Array, Array]:
    """The dynamics derivatives in `mode` for one sample or a batch: three (nv, nv) or (N, nv, nv)."""
    if (f_ext is None and type(q) is NDARRAY and q.ndim == 1 and type(v) is NDARRAY and type(x) is NDARRAY
            and model.has_inertia):
        # one sample as writable contiguous float64 arrays: no conversions (the kernel checks sizes,
        # finiteness and quaternions; its exact signature refuses other arrays; a batch never tries
        # it, as a refused dispatch costs ~0.5 ms)
        mf, mi, nv = model.packed.mf, model.packed.mi, model.nv
        out = empty((3, 1, nv, nv))
        try:
            if kernels.derivatives_batch(mf, mi, mode, 0, 0.0, q[None], v[None], x[None],
                                         NO_FORCES, False, terms, out[0], out[1], out[2]) == -1:
                return out[0, 0], out[1, 0], out[2, 0]
        except TypeError:  # not contiguous writable float64: the general path converts
            pass
    require_inertia(model, what)
    (Q, V, X), single = state_batches(model, **{"q": q, "v": v, x_name: x})
    n, nv = Q.shape[0], model.nv
    FE, use_fext = external_forces(model, f_ext, n, single)
    out = tuple(np.empty((3, n, nv, nv)))  # one block: large enough for huge pages, so fewer page faults
    bad = run_derivatives(model, mode, Q, V, X, out, FE, use_fext, terms)
    if bad >= 0:
        raise_nonfinite(model, bad, single, **{"q": Q, "v": V, x_name: X})
    return tuple(o[0] for o in out) if single else out


def inverse_dynamics_derivatives(model: Model, q: ArrayLike, v: ArrayLike, a: ArrayLike,
                                 f_ext: ArrayLike | None = None, *, friction: bool = False,
                                 armature: bool = True) -> tuple[Array, Array, Array]:
    """(dtau/dq, dtau/dv, M) of inverse_dynamics(model, q, v, a, f_ext), each (nv, nv) or (N, nv, nv).

    Units: N m / rad (or N / m, N m / m ...) for dtau/dq, N m s / rad for dtau/dv, kg m^2 for
    M = dtau/da. Columns are tangent directions (module docstring: free joints are perturbed in
    their body frame, as pinocchio.integrate does). Same options as inverse_dynamics.
    """
    return _derivatives(model, MODE_INVERSE, "inverse_dynamics_derivatives", q, v, a, "a", f_ext,
                        _terms(friction, armature))


def forward_dynamics_derivatives(model: Model, q: ArrayLike, v: ArrayLike, tau: ArrayLike,
                                 f_ext: ArrayLike | None = None, *, friction: bool = False,
                                 armature: bool = True) -> tuple[Array, Array, Array]:
    """(dqdd/dq, dqdd/dv, M^-1) of forward_dynamics(model, q, v, tau, f_ext), each (nv, nv) or (N, nv, nv).

    M^-1 = dqdd/dtau is the inverse of the mass matrix (with the armature unless armature=False).
    Columns are tangent directions (module docstring). Same options as forward_dynamics.
    """
    return _derivatives(model, MODE_FORWARD, "forward_dynamics_derivatives", q, v, tau, "tau", f_ext,
                        _terms(friction, armature))


_REFERENCES = {"world": kernels.REFERENCE_WORLD, "local": kernels.REFERENCE_LOCAL,
               "aligned": kernels.REFERENCE_ALIGNED}


def frame_jacobian_time_derivative(model: Model, q: ArrayLike, v: ArrayLike, frame: str | int,
                                   reference: str = "local") -> Array:
    """dJ/dt (6, nv) or (N, 6, nv) of frame_jacobian(model, q, frame, reference) moving with velocity v.

    Rows [linear; angular], in 1/s times the Jacobian's units; the same references as
    frame_jacobian ("local" by default, "world", "aligned"). So that the frame's spatial
    acceleration is J a + dJ/dt v: frame_acceleration(model, q, v, a, frame, reference,
    classical=False) for "local" and "world".
    """
    from .._inputs import checked_states

    if reference not in _REFERENCES:
        raise DataError(f"reference must be 'world', 'local' or 'aligned', got {reference!r}")
    (Q, V), single = checked_states(model, q=q, v=v)
    k = model.frame_id(frame)
    packed = model.packed
    body, placement = int(packed.frame_bodies[k]), np.ascontiguousarray(packed.frame_placements[k])
    mf, mi = packed.mf, packed.mi
    n = Q.shape[0]
    J, dJ = np.empty((n, 6, model.nv)), np.empty((n, 6, model.nv))
    run(n, lambda s, e: frame_jacobian_derivative(mf, mi, Q[s:e], V[s:e], body, placement, _REFERENCES[reference],
                                                  J[s:e], dJ[s:e]) or -1)
    return dJ[0] if single else dJ
