"""Forward kinematics, frame poses, frame Jacobians, velocities and accelerations.

Every function takes one configuration (nq,) or a batch (N, nq) and returns the matching
shape. Twists and Jacobian rows are [linear; angular]. References, as in Pinocchio:

- "world": spatial velocity in world coordinates, linear part taken at the world origin;
- "local": the frame's own coordinates, linear part at the frame origin;
- "aligned": linear velocity of the frame origin and angular velocity, in world axes.

Every function defaults to "local", as Pinocchio's getFrameJacobian, getFrameVelocity and
getFrameAcceleration do, so that ``frame_jacobian(model, q, f) @ v == frame_velocity(model, q, v, f)``
with default arguments. For a world-axes Jacobian of a point (e.g. a tool position), pass "aligned".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from . import _parallel
from ._inputs import checked_states
from .errors import DataError
from .kernels import kinematics as _k
from .model.model import Model

Array = np.ndarray

_REFERENCES = {"world": _k.REFERENCE_WORLD, "local": _k.REFERENCE_LOCAL, "aligned": _k.REFERENCE_ALIGNED}


def _reference(reference: str) -> int:
    try:
        return _REFERENCES[reference]
    except KeyError:
        raise DataError(f"reference must be 'world', 'local' or 'aligned', got {reference!r}") from None


def _configurations(model: Model, q: ArrayLike) -> tuple[Array, bool]:
    (Q,), single = checked_states(model, q=q)
    return Q, single


@dataclass(frozen=True)
class Poses:
    """World poses of every body and frame: ``bodies`` (..., nb, 4, 4), ``frames`` (..., nf, 4, 4)."""

    model: Model
    bodies: Array
    frames: Array

    def __getitem__(self, frame: str | int) -> Array:
        """World pose (..., 4, 4) of a frame by name or index."""
        return self.frames[..., self.model.frame_id(frame), :, :]

    def body(self, name: str | int) -> Array:
        """World pose (..., 4, 4) of a body by name or index."""
        i = name if isinstance(name, (int, np.integer)) else self.model.body_id(name)
        return self.bodies[..., i, :, :]


def forward_kinematics(model: Model, q: ArrayLike) -> Poses:
    """World poses of all bodies and frames at configuration(s) q."""
    Q, single = _configurations(model, q)
    n = Q.shape[0]
    mf, mi = model.packed.mf, model.packed.mi
    fb, fT = model.packed.frame_bodies, model.packed.frame_placements  # the model's frames, then the body frames
    out = np.empty((n, fb.shape[0], 4, 4))
    _parallel.split_run(n, lambda s, e: _k.frame_poses(mf, mi, fb, fT, Q[s:e], out[s:e]))
    frames, bodies = out[:, : model.nframes], out[:, model.nframes :]
    if single:
        bodies, frames = bodies[0], frames[0]
    return Poses(model, bodies, frames)


def _frame(model: Model, frame: str | int) -> tuple[int, Array]:
    k = model.frame_id(frame)
    return int(model.packed.frame_bodies[k]), np.ascontiguousarray(model.packed.frame_placements[k])


def frame_pose(model: Model, q: ArrayLike, frame: str | int) -> Array:
    """World pose of `frame` as a 4x4 matrix (or (N, 4, 4) for a batch)."""
    Q, single = _configurations(model, q)
    body, fT = _frame(model, frame)
    n = Q.shape[0]
    out = np.empty((n, 1, 4, 4))
    mf, mi = model.packed.mf, model.packed.mi
    fb = np.array([body], dtype=np.int64)
    fT2 = fT.reshape(1, 12)
    _parallel.split_run(n, lambda s, e: _k.frame_poses(mf, mi, fb, fT2, Q[s:e], out[s:e]))
    return out[0, 0] if single else out[:, 0]


def frame_jacobian(model: Model, q: ArrayLike, frame: str | int, reference: str = "local") -> Array:
    """Jacobian (6, nv) or (N, 6, nv) of `frame`, rows [linear; angular], in `reference` (default "local")."""
    Q, single = _configurations(model, q)
    body, fT = _frame(model, frame)
    ref = _reference(reference)
    n = Q.shape[0]
    J = np.empty((n, 6, model.nv))
    mf, mi = model.packed.mf, model.packed.mi
    _parallel.split_run(n, lambda s, e: _k.frame_jacobian(mf, mi, Q[s:e], body, fT, ref, J[s:e]))
    return J[0] if single else J


def _frame_motion(model: Model, q: ArrayLike, v: ArrayLike, a: ArrayLike, frame: str | int, reference: str,
                  classical: bool) -> tuple[Array, Array]:
    (Q, V, A), single = checked_states(model, q=q, v=v, a=a)
    body, fT = _frame(model, frame)
    ref = _reference(reference)
    n = Q.shape[0]
    vel, acc = np.empty((n, 6)), np.empty((n, 6))
    mf, mi = model.packed.mf, model.packed.mi
    _parallel.split_run(n, lambda s, e: _k.frame_motion(mf, mi, Q[s:e], V[s:e], A[s:e], body, fT, ref,
                                                        classical, vel[s:e], acc[s:e]))
    return (vel[0], acc[0]) if single else (vel, acc)


def frame_velocity(model: Model, q: ArrayLike, v: ArrayLike, frame: str | int, reference: str = "local") -> Array:
    """Twist (6,) or (N, 6) of `frame`, [linear; angular], in `reference` (default "local")."""
    zero = np.zeros(model.nv)
    return _frame_motion(model, q, v, zero, frame, reference, False)[0]


def frame_acceleration(model: Model, q: ArrayLike, v: ArrayLike, a: ArrayLike, frame: str | int,
                       reference: str = "local", classical: bool = True) -> Array:
    """Acceleration (6,) or (N, 6) of `frame` in `reference` (default "local"; "local" or "aligned" when classical).

    classical=True: the linear part is the acceleration of the frame origin as a point
    (d/dt of its linear velocity); False: the spatial acceleration (derivative of the twist).
    """
    if classical and reference == "world":
        raise DataError("a classical acceleration is the acceleration of a point: use reference 'local' or 'aligned'")
    return _frame_motion(model, q, v, a, frame, reference, classical)[1]
