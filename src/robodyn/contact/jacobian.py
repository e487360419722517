"""Contact Jacobians: how joint velocities move a point of a body, and the relative velocity at a contact."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._inputs import checked_states
from ..kernels import kinematics as _kin
from ..model.model import Model
from . import collision as col

Array = np.ndarray


def point_jacobian(model: Model, q: ArrayLike, body: int, point: ArrayLike) -> Array:
    """(3, nv): d(world velocity of `point`)/d(v) for a point (m, in the user frame of `body`; -1 the
    world: zeros) moving with the body, in world axes."""
    (Q,), _ = checked_states(model, q=q)
    if body < 0:
        return np.zeros((3, model.nv))
    T = np.eye(4)
    T[:3, 3] = point
    T = model.packed.user_transforms[body] @ T
    fT = np.concatenate([T[:3, :3].ravel(), T[:3, 3]])
    J = np.empty((1, 6, model.nv))
    mf, mi = model.packed.mf, model.packed.mi
    _kin.frame_jacobian(mf, mi, Q[:1], int(body), fT, _kin.REFERENCE_ALIGNED, J)
    return J[0, :3]


def contact_frame(normal: ArrayLike) -> Array:
    """(3, 3) rows [n, t1, t2]: the contact normal and the tangent basis the kernels use."""
    n = np.asarray(normal, dtype=float)
    t1, t2 = col.tangent_basis((float(n[0]), float(n[1]), float(n[2])))
    return np.array([n, t1, t2])


def contact_jacobian(model: Model, q: ArrayLike, geometry_a: int, geometry_b: int, point: ArrayLike,
                     normal: ArrayLike) -> Array:
    """(3, nv) Jacobian of the relative velocity of geometry b with respect to geometry a at world
    `point`, rows along [n, t1, t2] (n from a to b): positive first row = separating."""
    q = np.asarray(q, dtype=float)
    pose = _world_poses(model, q)
    rows = np.zeros((3, model.nv))
    for sign, g in ((1.0, geometry_b), (-1.0, geometry_a)):
        body = model.geometries[g].body
        if body < 0:
            continue
        T = pose[body]
        local = T[:3, :3].T @ (np.asarray(point, dtype=float) - T[:3, 3])
        rows += sign * point_jacobian(model, q, body, local)
    return contact_frame(normal) @ rows


def _world_poses(model: Model, q) -> Array:
    from ..kinematics import forward_kinematics

    return forward_kinematics(model, q).bodies
