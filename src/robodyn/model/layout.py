"""Flat buffers the compiled kernels read a model from, in kernel frames.

Kernels see only three joints: revolute about the local z axis, prismatic along it, and free.
Packing re-expresses a model in *kernel frames*: for a joint with axis a, the kernel frame is
the joint frame turned by a rotation Ra taking z onto a, so that

    user body frame = kernel frame * U,   U = Ra^T * body_offset  (constant per body)

and the placement of a kernel frame in its parent's kernel frame is U_parent * P * Ra. The
joint coordinates are unchanged. Inertial parameters, frames and external forces are mapped
with U exactly (robodyn.model.layout.user_transforms); joint-space results need no mapping.

Integer buffer ``mi``: header [nb, nq, nv, branched], then per body
    [parent, joint code, q index, nq_j, v index, nv_j, 0, 0].
Float buffer ``mf``: header [gx, gy, gz, 0], then per body
    [R_P (9, row-major), p_P (3), phi in the kernel frame (10), prismatic flag, 0],
then per velocity dof [armature, viscous, coulomb, 0].
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .inertia import transform_parameters
from .joints import FREE, PRISMATIC

if TYPE_CHECKING:
    from robodyn.model.model import Model

HI = 4  # int header
BI = 8  # ints per body
I_PARENT, I_CODE, I_IQ, I_NQ, I_IV, I_NV = range(6)

HF = 4  # float header
BF = 24  # floats per body
F_RP, F_PP, F_PHI, F_PRISMATIC = 0, 9, 12, 22
DF = 4  # floats per velocity dof
F_ARMATURE, F_VISCOUS, F_COULOMB = 0, 1, 2


def rotation_z_to(axis: np.ndarray) -> np.ndarray:
    """A rotation taking the z axis onto the unit vector `axis` (identity when axis is z)."""
    a = np.asarray(axis, dtype=float)
    if a[2] < 0.0:  # near -z the formula below cancels: turn half about x first (D z = -z)
        D = np.diag([1.0, -1.0, -1.0])
        return D @ rotation_z_to(D @ a)
    c = float(a[2])
    k = np.array([-a[1], a[0], 0.0])  # z x a (zero for a = z: the identity)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + K + K @ K / (1.0 + c)


def axis_rotations(model: Model) -> np.ndarray:
    """Ra (nb, 4, 4): each joint frame turned so that its z axis is the joint axis."""
    Ra = np.tile(np.eye(4), (model.nbodies, 1, 1))
    for i in range(model.nbodies):
        if model.joint_codes[i] != FREE:
            Ra[i, :3, :3] = rotation_z_to(model.joint_axes[i])
    return Ra


def user_transforms(model: Model, Ra: np.ndarray) -> np.ndarray:
    """U (nb, 4, 4): each body's user frame in its kernel frame."""
    return np.swapaxes(Ra, -1, -2) @ model.body_offsets


def kernel_placements(model: Model, U: np.ndarray, Ra: np.ndarray) -> np.ndarray:
    """Placement (nb, 4, 4) of each kernel frame in its parent's kernel frame (or the world)."""
    P = np.empty((model.nbodies, 4, 4))
    for i in range(model.nbodies):
        parent = model.parents[i]
        Up = U[parent] if parent >= 0 else np.eye(4)
        P[i] = Up @ model.joint_placements[i] @ Ra[i]
    return P


def pack(model: Model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mf, mi, U) of a Model."""
    nb, nv = model.nbodies, model.nv
    Ra = axis_rotations(model)
    U = user_transforms(model, Ra)
    P = kernel_placements(model, U, Ra)
    mi = np.zeros(HI + BI * nb, dtype=np.int64)
    mf = np.zeros(HF + BF * nb + DF * nv)
    branched = any(model.parents[i] != i - 1 for i in range(nb))
    mi[:4] = (nb, model.nq, nv, int(branched))
    mf[:3] = model.gravity
    for i in range(nb):
        b = HI + BI * i
        mi[b : b + 6] = (model.parents[i], model.joint_codes[i], model.q_index[i], model.joint_nq[i],
                         model.v_index[i], model.joint_nv[i])
        f = HF + BF * i
        mf[f + F_RP : f + F_RP + 9] = P[i, :3, :3].ravel()
        mf[f + F_PP : f + F_PP + 3] = P[i, :3, 3]
        mf[f + F_PHI : f + F_PHI + 10] = transform_parameters(model.inertial[i], U[i, :3, :3], U[i, :3, 3])
        mf[f + F_PRISMATIC] = 1.0 if model.joint_codes[i] == PRISMATIC else 0.0
    base = HF + BF * nb
    for k in range(nv):
        d = base + DF * k
        mf[d + F_ARMATURE] = model.armature[k]
        mf[d + F_VISCOUS] = model.viscous[k]
        mf[d + F_COULOMB] = model.coulomb[k]
    return mf, mi, U


def pack_frames(model: Model, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frame buffers: (bodies (nf + nb,) int64, placements (nf + nb, 12): R row-major then p).

    The first nf entries are the model's frames, placed in kernel frames; the last nb are the
    user body frames (body i at U_i), so that kinematics report user body poses.
    """
    nf, nb = model.nframes, model.nbodies
    fb = np.concatenate([np.asarray(model.frame_bodies, dtype=np.int64), np.arange(nb, dtype=np.int64)])
    fT = np.zeros((nf + nb, 12))
    for k in range(nf + nb):
        if k < nf:
            body = model.frame_bodies[k]
            T = model.frame_placements[k] if body < 0 else U[body] @ model.frame_placements[k]
        else:
            T = U[k - nf]
        fT[k, :9] = T[:3, :3].ravel()
        fT[k, 9:] = T[:3, 3]
    return fb, fT
