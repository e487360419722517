"""Forward dynamics by the articulated-body algorithm, O(n).

    qdd = M(q)^-1 (tau + sum_i J_i^T f_ext_i - C(q, qd) qd - g(q) [- viscous * qd - coulomb * sign(qd)])

with the armature added to M. The convention is inverse_dynamics': rigid body plus armature by
default (Pinocchio's aba), the joint friction opt-in with ``friction=True``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..kernels import aba as kernels
from ..kernels.aba import aba_batch
from ..kernels.common import JOINT_ARMATURE, JOINT_FRICTION
from ..model.model import Model
from ._common import NDARRAY, empty, require_inertia, run_state_kernel, state_batches

Array = np.ndarray


def forward_dynamics(model: Model, q: ArrayLike, v: ArrayLike, tau: ArrayLike, f_ext: ArrayLike | None = None, *,
                     friction: bool = False, armature: bool = True) -> Array:
    """Joint accelerations (nv,) or (N, nv) under torques `tau` at state (q, v).

    Rigid body plus armature by default (the inverse of inverse_dynamics' defaults);
    friction=True subtracts the joint friction, armature=False drops the rotor inertia.
    """
    terms = (JOINT_FRICTION if friction else 0) | (JOINT_ARMATURE if armature else 0)
    fast = model.packed.fast_path
    # fast path, one sample as contiguous 1-D float64 arrays: the kernel checks sizes and finiteness
    if (fast is not None and f_ext is None and type(q) is NDARRAY and q.ndim == 1 and type(v) is NDARRAY
            and type(tau) is NDARRAY):
        mf, mi, nv, _ = fast
        qdd = empty(nv)
        try:
            if kernels.aba_one(mf, mi, q, v, tau, terms, qdd) == -1:
                return qdd
        except TypeError:  # not contiguous 1-D float64: the general path converts
            pass
    require_inertia(model, "forward_dynamics")
    (Q, V, T), single = state_batches(model, q=q, v=v, tau=tau)
    return run_state_kernel(model, aba_batch, Q, V, T, "tau", single, f_ext, terms)
