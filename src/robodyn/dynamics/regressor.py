"""The joint torque regressor tau = Y(q, qd, qdd) phi, and kinetic and potential energy.

Columns of Y: the standard inertial parameters (10 per body, robodyn's order), then, when
asked, per joint viscous friction, Coulomb friction and a constant offset, then armature;
:func:`regressor_parameter_names` names them and :func:`regressor_parameters` gives the
model's own values in the same order.

The defaults follow inverse_dynamics' convention (rigid body plus armature, friction opt-in):
the armature columns are in by default (``armature=False`` leaves them out, giving Pinocchio's
10-per-body regressor), friction and offset columns are opt-in, so that with default arguments
``joint_torque_regressor(model, q, v, a) @ regressor_parameters(model) == inverse_dynamics(model, q, v, a)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._inputs import report_nonfinite
from ..kernels import regressor as kernels
from ..kernels.regressor import regressor_batch
from ..kinematics import forward_kinematics
from ..model.inertia import PARAMETER_NAMES
from ..model.model import Model
from ._common import NDARRAY, empty, raise_nonfinite, require_inertia, run, state_batches
from .mass import _crba

Array = np.ndarray


def joint_torque_regressor(model: Model, q: ArrayLike, v: ArrayLike, a: ArrayLike, *, friction: bool = False, offset: bool = False,
                           armature: bool = True) -> Array:
    """Y (nv, p) or (N, nv, p) with inverse_dynamics(model, q, v, a, friction=f, armature=r)
    = Y @ regressor_parameters(model, friction=f, armature=r) for the same options.

    friction: append viscous (qd) and Coulomb (sign qd) columns per joint; offset: a constant
    column per joint; armature (default on): a rotor-inertia (qdd) column per joint.
    """
    packed = model.packed
    convert = not packed.identity_frames
    maps = packed.parameter_maps if convert else NO_MAPS
    fast = packed.fast_path
    # fast path, one sample as contiguous 1-D float64 arrays: the kernel checks sizes and finiteness
    if fast is not None and type(q) is NDARRAY and q.ndim == 1 and type(v) is NDARRAY and type(a) is NDARRAY:
        mf, mi, nv, _ = fast
        Y = empty((nv, 10 * model.nbodies + nv * (2 * friction + offset + armature)))
        try:
            if kernels.regressor_one(mf, mi, q, v, a, maps, convert, Y) == -1:
                if Y.shape[1] > 10 * model.nbodies:
                    _joint_columns(Y[None], v[None], a[None], 10 * model.nbodies, friction, offset, armature)
                return Y
        except TypeError:  # not contiguous 1-D float64: the general path converts
            pass
    mf, mi = packed.mf, packed.mi
    (Q, V, A), single = state_batches(model, q=q, v=v, a=a)
    n, nv, p_in = Q.shape[0], model.nv, 10 * model.nbodies
    extra = nv * (2 * friction + offset + armature)
    Y = np.empty((n, nv, p_in + extra))  # the kernel zeroes each sample's block, then fills the first p_in columns
    bad = run(n, lambda s, e: regressor_batch(mf, mi, Q[s:e], V[s:e], A[s:e], maps, convert, Y[s:e]))
    if bad >= 0:
        raise_nonfinite(model, bad, single, q=Q, v=V, a=A)
    if extra:
        _joint_columns(Y, V, A, p_in, friction, offset, armature)
    return Y[0] if single else Y


def _joint_columns(Y: Array, V: Array, A: Array, col: int, friction: bool, offset: bool, armature: bool) -> None:
    """Fill the per-joint columns of Y (N, nv, p) from column `col` on: viscous, Coulomb, offset, armature."""
    nv = V.shape[1]
    diag = np.arange(nv)
    for on, values in ((friction, V), (friction, np.sign(V)), (offset, np.ones_like(V)), (armature, A)):
        if on:
            Y[:, diag, col + diag] = values
            col += nv


NO_MAPS = np.zeros((1, 10, 10))


def regressor_parameter_names(model: Model, *, friction: bool = False, offset: bool = False,
                              armature: bool = True) -> list[str]:
    """Names of the regressor's columns, e.g. 'panda_link1.m', 'panda_joint1.viscous'."""
    names = [f"{body}.{p}" for body in model.body_names for p in PARAMETER_NAMES]
    joints = model.velocity_names
    for on, label in ((friction, "viscous"), (friction, "coulomb"), (offset, "offset"), (armature, "armature")):
        if on:
            names += [f"{j}.{label}" for j in joints]
    return names


def regressor_parameters(model: Model, *, friction: bool = False, offset: bool = False,
                         armature: bool = True) -> Array:
    """The model's parameter vector in the regressor's column order (offsets are zero)."""
    parts = [model.inertial_parameters()]
    for on, values in ((friction, model.viscous), (friction, model.coulomb), (offset, np.zeros(model.nv)),
                       (armature, model.armature)):
        if on:
            parts.append(values)
    return np.concatenate(parts)


def kinetic_energy(model: Model, q: ArrayLike, v: ArrayLike, *, armature: bool = True) -> Array | float:
    """1/2 qd^T M(q) qd (J), a float or (N,); with the rotor inertia unless armature=False."""
    require_inertia(model, "kinetic_energy")
    (Q, V), single = state_batches(model, q=q, v=v)
    report_nonfinite(V, "v", single, model.velocity_names)  # the CRBA kernel sees q only
    M = _crba(model, Q, single, armature).reshape(-1, model.nv, model.nv)
    T = 0.5 * np.einsum("ni,nij,nj->n", V, M, V)
    return float(T[0]) if single else T


def potential_energy(model: Model, q: ArrayLike) -> Array | float:
    """Gravitational potential energy -g . sum_i m_i c_i (J), zero at the world origin; a float or (N,)."""
    require_inertia(model, "potential_energy")
    poses = forward_kinematics(model, q).bodies  # user body frames, (nb, 4, 4) or (N, nb, 4, 4)
    single = poses.ndim == 3
    poses = poses.reshape(-1, model.nbodies, 4, 4)
    m, h = model.inertial[:, 0], model.inertial[:, 1:4]
    weighted_com = m[None, :, None] * poses[..., :3, 3] + np.einsum("nbij,bj->nbi", poses[..., :3, :3], h)
    U = -weighted_com.sum(axis=1) @ model.gravity
    return float(U[0]) if single else U
