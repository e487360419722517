"""Configuration space operations: integrate, difference, neutral and random configurations.

Revolute and prismatic coordinates add. A free joint's configuration is position then unit
quaternion (x, y, z, w) and its velocity is the body-frame twist [v; w]; integrating applies the
SE(3) exponential on the right, M(q1) = M(q0) exp(v dt), as Pinocchio does.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numpy.typing import ArrayLike

from ._inputs import checked_states
from .model.joints import FREE
from .model.model import Model
from .model.spatial import _se3_V, quaternion_multiply, quaternion_to_matrix, quaternion_to_rotvec

Array = np.ndarray


def _free_joints(model: Model) -> Iterator[tuple[int, int]]:
    """(q index, v index) of each free joint."""
    for i in np.flatnonzero(model.joint_codes == FREE):
        yield int(model.q_index[i]), int(model.v_index[i])


def integrate(model: Model, q: ArrayLike, v: ArrayLike, dt: float = 1.0) -> Array:
    """Configuration reached from q moving with velocity v for dt seconds (shape of q). Compiled:
    the simulator's own integration (robodyn.kernels.simulation.integrate_configuration)."""
    from .kernels import simulation as _k

    (Q, V), single = checked_states(model, q=q, v=v)
    out = np.empty_like(Q)
    _k.integrate_batch(model.packed.mi, np.ascontiguousarray(Q), np.ascontiguousarray(V), float(dt), out)
    return out[0] if single else out


def difference(model: Model, q0: ArrayLike, q1: ArrayLike) -> Array:
    """Velocity v (for dt = 1) with integrate(q0, v) = q1 (shape (nv,) or (N, nv))."""
    (Q0, Q1), single = checked_states(model, q0=q0, q1=q1)
    out = np.empty((Q0.shape[0], model.nv))
    simple_q = np.ones(model.nq, bool)
    simple_v = np.ones(model.nv, bool)
    for iq, iv in _free_joints(model):
        simple_q[iq : iq + 7] = False
        simple_v[iv : iv + 6] = False
        a = Q0[:, iq + 3 : iq + 7] / np.linalg.norm(Q0[:, iq + 3 : iq + 7], axis=1, keepdims=True)
        b = Q1[:, iq + 3 : iq + 7] / np.linalg.norm(Q1[:, iq + 3 : iq + 7], axis=1, keepdims=True)
        a_conj = a * np.array([-1.0, -1.0, -1.0, 1.0])
        w = quaternion_to_rotvec(quaternion_multiply(a_conj, b))
        dp = np.einsum("nji,nj->ni", quaternion_to_matrix(a), Q1[:, iq : iq + 3] - Q0[:, iq : iq + 3])
        out[:, iv : iv + 3] = np.linalg.solve(_se3_V(w), dp[..., None])[..., 0]
        out[:, iv + 3 : iv + 6] = w
    out[:, simple_v] = Q1[:, simple_q] - Q0[:, simple_q]
    return out[0] if single else out


def normalize(model: Model, q: ArrayLike) -> Array:
    """q with every free joint's quaternion scaled to unit length."""
    (Q,), single = checked_states(model, q=q)
    Q = Q.copy()
    for iq, _ in _free_joints(model):
        Q[:, iq + 3 : iq + 7] /= np.linalg.norm(Q[:, iq + 3 : iq + 7], axis=1, keepdims=True)
    return Q[0] if single else Q


def neutral_configuration(model: Model) -> Array:
    """Zero joint values and identity quaternions (shape (nq,))."""
    return model.neutral_configuration()


def random_configuration(model: Model, n: int | None = None, seed: np.random.Generator | int | None = None, *,
                         rng: np.random.Generator | int | None = None) -> Array:
    """Configurations drawn uniformly within limits; see :meth:`Model.random_configuration`."""
    if rng is not None:
        from ._inputs import generator

        seed = generator(seed, "random_configuration", rng)
    return model.random_configuration(n, seed)
