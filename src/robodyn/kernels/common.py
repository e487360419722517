"""What the algorithm kernels share: joint terms, finiteness checks, run-time constants and the
single-sample workspace.

Joint terms (flags, or-ed): JOINT_ARMATURE adds armature * qdd to each torque (and to M),
JOINT_FRICTION adds viscous * qd + coulomb * sign(qd).

Each *_batch kernel loops over samples, a block at a time (trigonometry first), with one
workspace; it returns the index of the first sample whose inputs are not finite (-1 when all
are) and skips that sample. *_one kernels compute one sample and return -2 on a size
mismatch, 0 on non-finite inputs and -1 on success.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types

from ..model.layout import F_ARMATURE, F_COULOMB, F_VISCOUS, MI_NB, MI_NV
from .spatial import ARRAY, F8, I8, INTS, dof_slot, jit, jit_signature
from .trig import sincos_block

JOINT_ARMATURE, JOINT_FRICTION = 1, 2

#: the signature of the single-sample kernels (mf, mi, q, qd, x, joint_terms, out) -> status
ONE_SAMPLE = types.int64(ARRAY, INTS, ARRAY, ARRAY, ARRAY, types.int64, ARRAY)


# Numba compiles a function once per distinct *literal* argument. Callers that would pass the
# constants False or 1.0 pass these run-time values instead, so that rnea and aba compile once.
@jit
def runtime_false(mi):
    return mi[MI_NB] < 0


@jit
def runtime_one(mi):
    return 1.0 + 0.0 * mi[MI_NB]


@jit
def finite_row(x):
    for j in range(x.shape[0]):
        if not math.isfinite(x[j]):
            return False
    return True


# an explicit signature: called with constant widths, numba would compile one copy per constant
@jit_signature(types.Tuple((types.Array(F8, 2, "C"), ARRAY, ARRAY, ARRAY))(INTS, I8, ARRAY, I8))
def sample_workspace(mi, width, q, extra):
    """One allocation for a single-sample call: a (nb, width) workspace, `extra` more floats,
    and cos, sin of q."""
    nb, nq = max(mi[MI_NB], 1), q.shape[0]
    n = nb * width
    buf = np.empty(n + extra + 2 * nq)
    cq, sq = buf[n + extra : n + extra + nq], buf[n + extra + nq :]
    sincos_block(q, cq, sq)
    return buf[:n].reshape(nb, width), buf[n : n + extra], cq, sq


@jit
def friction_torque(mf, mi, d, qd):
    """viscous * qd + coulomb * sign(qd) of velocity dof d at speed qd."""
    s = 0.0 if qd == 0.0 else math.copysign(1.0, qd)
    return mf[dof_slot(mi, d, F_VISCOUS)] * qd + mf[dof_slot(mi, d, F_COULOMB)] * s


@jit
def add_joint_terms(mf, mi, qd, qdd, joint_terms, tau):
    """tau += armature * qdd and/or viscous * qd + coulomb * sign(qd), per velocity dof."""
    for d in range(mi[MI_NV]):
        if joint_terms & JOINT_ARMATURE:
            tau[d] += mf[dof_slot(mi, d, F_ARMATURE)] * qdd[d]
        if joint_terms & JOINT_FRICTION:
            tau[d] += friction_torque(mf, mi, d, qd[d])
