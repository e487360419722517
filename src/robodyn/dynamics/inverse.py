"""Inverse dynamics by the recursive Newton-Euler algorithm, and the terms built from it.

    tau = M(q) qdd + C(q, qd) qd + g(q) - sum_i J_i^T f_ext_i + armature * qdd [+ viscous * qd + coulomb * sign(qd)]

Convention (shared by inverse_dynamics, forward_dynamics, joint_torque_regressor and simulate):
the rigid body by default, with the rotor inertia (armature) in M, as Pinocchio's rnea/aba do;
the joint friction stored in the model (URDF damping and friction) is opt-in with
``friction=True`` and the armature can be left out with ``armature=False``. So with default
arguments ``inverse_dynamics(model, q, v, a)`` equals Pinocchio's ``rnea`` and
``joint_torque_regressor(model, q, v, a) @ regressor_parameters(model)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._inputs import report_nonfinite
from ..kernels import rnea as kernels
from ..kernels.common import JOINT_ARMATURE, JOINT_FRICTION
from ..kernels.rnea import rnea_batch
from ..model.model import Model
from ._common import NDARRAY, empty, require_inertia, run_state_kernel, state_batches

Array = np.ndarray


def _rnea(model: Model, Q: Array, V: Array, A: Array, single: bool, f_ext: ArrayLike | None, gravity_scale: float,
          terms: int) -> Array:
    """RNEA over batches from `state_batches` (one sample when `single`)."""
    return run_state_kernel(model, rnea_batch, Q, V, A, "a", single, f_ext, gravity_scale, terms)


def inverse_dynamics(model: Model, q: ArrayLike, v: ArrayLike, a: ArrayLike, f_ext: ArrayLike | None = None, *,
                     friction: bool = False, armature: bool = True) -> Array:
    """Joint torques (nv,) or (N, nv) that produce accelerations `a` at state (q, v).

    Rigid body plus armature by default (Pinocchio's rnea); friction=True adds the joint
    friction viscous * qd + coulomb * sign(qd), armature=False drops the rotor inertia.

    f_ext: external spatial forces on the bodies, (nb, 6) or (N, nb, 6), each [force; moment
    about the body origin] in body coordinates.
    """
    terms = (JOINT_FRICTION if friction else 0) | (JOINT_ARMATURE if armature else 0)
    fast = model.packed.fast_path
    # fast path, one sample as contiguous 1-D float64 arrays: the kernel checks sizes and finiteness
    if (fast is not None and f_ext is None and type(q) is NDARRAY and q.ndim == 1 and type(v) is NDARRAY
            and type(a) is NDARRAY):
        mf, mi, nv, _ = fast
        tau = empty(nv)
        try:
            if kernels.rnea_one(mf, mi, q, v, a, terms, tau) == -1:
                return tau
        except TypeError:  # not contiguous 1-D float64: the general path converts
            pass
    require_inertia(model, "inverse_dynamics")
    (Q, V, A), single = state_batches(model, q=q, v=v, a=a)
    return _rnea(model, Q, V, A, single, f_ext, 1.0, terms)


def gravity_torques(model: Model, q: ArrayLike) -> Array:
    """g(q): the torques that hold the robot still against gravity, (nv,) or (N, nv)."""
    require_inertia(model, "gravity_torques")
    (Q,), single = state_batches(model, q=q)
    zeros = np.zeros((Q.shape[0], model.nv))
    return _rnea(model, Q, zeros, zeros, single, None, 1.0, 0)


def bias_torques(model: Model, q: ArrayLike, v: ArrayLike) -> Array:
    """C(q, qd) qd + g(q), (nv,) or (N, nv) (no friction)."""
    require_inertia(model, "bias_torques")
    (Q, V), single = state_batches(model, q=q, v=v)
    return _rnea(model, Q, V, np.zeros_like(V), single, None, 1.0, 0)


def coriolis_torques(model: Model, q: ArrayLike, v: ArrayLike) -> Array:
    """C(q, qd) qd, the Coriolis and centripetal torques, (nv,) or (N, nv)."""
    require_inertia(model, "coriolis_torques")
    (Q, V), single = state_batches(model, q=q, v=v)
    return _rnea(model, Q, V, np.zeros_like(V), single, None, 0.0, 0)


def friction_torques(model: Model, v: ArrayLike) -> Array:
    """viscous * qd + coulomb * sign(qd) per joint, (nv,) or (N, nv)."""
    (V,), single = state_batches(model, v=v)
    report_nonfinite(V, "v", single, model.velocity_names)
    tau = model.viscous * V + model.coulomb * np.sign(V)
    return tau[0] if single else tau
