"""The packed model: the flat buffers compiled kernels read a Model from, in kernel frames.

Kernels see only three joints: revolute about the local z axis, prismatic along it, and free.
Packing re-expresses a model in *kernel frames*: for a joint with axis a, the kernel frame is
the joint frame turned by a rotation Ra taking z onto a, so that

    user body frame = kernel frame * U,   U = Ra^T * body_offset  (constant per body)

and the placement of a kernel frame in its parent's kernel frame is U_parent * P * Ra. The
joint coordinates are unchanged. Inertial parameters, frames and external forces are mapped
with U exactly (:func:`user_transforms`); joint-space results need no mapping.

The buffers are declared once, below, as records of named fields; :func:`offsets` numbers them.

- integer buffer ``mi``: header (MI_*), then one record of BI ints per body (I_*);
- float buffer ``mf``: header (MF_*), then one record of BF floats per body (F_RP ... F_PRISMATIC),
  then one record of DF floats per velocity dof (F_ARMATURE ... F_COULOMB).

Kernels read them through the accessors of robodyn.kernels.spatial (body_int, body_slot,
dof_slot); the layout's integer constants are compile-time constants there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .inertia import transform_matrices
from .joints import FREE, PRISMATIC

if TYPE_CHECKING:
    from robodyn.model.model import Model

Array = np.ndarray


def offsets(*, align: int = 1, **sizes: int) -> tuple[int, ...]:
    """Offsets of a record's fields of the given sizes, in declaration order, then the record's size
    rounded up to a multiple of `align`: ``offsets(a=3, b=1, align=8) == (0, 3, 8)``."""
    out, at = [], 0
    for size in sizes.values():
        out.append(at)
        at += size
    return (*out, -(-at // align) * align)


# ---------------------------------------------------------------- the integer buffer mi
#: header: number of bodies, nq, nv, and 1 when some body's parent is not the body before it
MI_NB, MI_NQ, MI_NV, MI_BRANCHED, HI = offsets(nb=1, nq=1, nv=1, branched=1)
#: per body: parent body (-1: the world), joint code (model.joints), first q index, joint nq,
#: first v index, joint nv
I_PARENT, I_CODE, I_IQ, I_NQ, I_IV, I_NV, BI = offsets(parent=1, code=1, iq=1, nq=1, iv=1, nv=1, align=4)

# ---------------------------------------------------------------- the float buffer mf
#: header: gravity (m/s^2, world frame)
MF_GRAVITY, HF = offsets(gravity=3, align=4)
#: per body: placement (R_P row-major, p_P) of the kernel frame at q = 0 in its parent's, the
#: standard inertial parameters in the kernel frame, 1.0 for a prismatic joint (else 0.0)
F_RP, F_PP, F_PHI, F_PRISMATIC, BF = offsets(R_P=9, p_P=3, phi=10, prismatic=1, align=4)
#: per velocity dof, after the bodies: rotor inertia, viscous and Coulomb friction
F_ARMATURE, F_VISCOUS, F_COULOMB, DF = offsets(armature=1, viscous=1, coulomb=1, align=4)


@dataclass(frozen=True, eq=False)
class PackedModel:
    """The packed form of a :class:`~robodyn.model.model.Model`: what the compiled kernels and
    their Python wrappers read. Built once per model by :func:`pack` (``model.packed``).

    Contract: a function of the model alone, never changed once built. Nothing writes the arrays;
    those passed to kernels stay writable only because numba types read-only arrays as another
    type (a second compilation of every kernel). A model with other dynamic parameters has another
    PackedModel (:meth:`with_floats`), which shares the integer buffer and the frame data.

    mf, mi: the float64 and int64 buffers of this module's layout (C-contiguous).
    user_transforms: U (nb, 4, 4), each body's user frame in its kernel frame (read-only).
    frame_bodies (nf + nb,), frame_placements (nf + nb, 12: R row-major, then p): the model's
    frames placed in the kernel frames of their bodies (-1: the world), then the user body
    frames (body i at U_i), so that kinematics report user body poses.
    parameter_maps: (nb, 10, 10), each body's map from standard parameters in its user frame to
    those in its kernel frame.
    identity_frames: every U is the identity (URDF models): kernel frames are the user frames.
    fast_path: what the single-sample paths of the dynamics functions read in one lookup,
    (mf, mi, nv, (nv, nv)), when they apply (no free joint, some inertia); else None.
    """

    mf: Array
    mi: Array
    user_transforms: Array
    frame_bodies: Array
    frame_placements: Array
    parameter_maps: Array
    identity_frames: bool
    fast_path: tuple[Array, Array, int, tuple[int, int]] | None

    @property
    def nb(self) -> int:
        return int(self.mi[MI_NB])

    @property
    def nq(self) -> int:
        return int(self.mi[MI_NQ])

    @property
    def nv(self) -> int:
        return int(self.mi[MI_NV])

    def body_ints(self) -> Array:
        """A (nb, BI) view of mi's body records (fields I_*)."""
        return self.mi[HI : HI + BI * self.nb].reshape(self.nb, BI)

    def body_floats(self, mf: Array | None = None) -> Array:
        """A (nb, BF) view of the body records (fields F_RP ... F_PRISMATIC) of mf (default: this model's)."""
        mf = self.mf if mf is None else mf
        return mf[HF : HF + BF * self.nb].reshape(self.nb, BF)

    def dof_floats(self, mf: Array | None = None) -> Array:
        """A (nv, DF) view of the velocity dof records (fields F_ARMATURE ... F_COULOMB) of mf (default: this model's)."""
        mf = self.mf if mf is None else mf
        return mf[HF + BF * self.nb :].reshape(self.nv, DF)

    def with_floats(self, mf: Array, has_inertia: bool | None = None) -> PackedModel:
        """This packed model with the float buffer `mf`, of the same layout (other gravity, inertial
        parameters or joint terms); the kinematics are shared. has_inertia: whether some body of
        `mf` has a nonzero parameter, when the caller knows (else it is checked)."""
        if mf.shape != self.mf.shape or mf.dtype != np.float64 or not mf.flags.c_contiguous:
            raise ValueError(f"a float buffer of shape {self.mf.shape} (C-contiguous float64) is needed, got {mf.shape}")
        return PackedModel(mf, self.mi, self.user_transforms, self.frame_bodies, self.frame_placements,
                           self.parameter_maps, self.identity_frames, _fast_path(mf, self.mi, has_inertia))


def _fast_path(mf: Array, mi: Array, has_inertia: bool | None = None) -> tuple[Array, Array, int, tuple[int, int]] | None:
    """PackedModel.fast_path of the buffers (mf, mi)."""
    nb, nv = int(mi[MI_NB]), int(mi[MI_NV])
    if np.any(mi[HI + I_CODE : HI + BI * nb : BI] == FREE):
        return None
    if has_inertia is None:
        has_inertia = bool(np.any(mf[HF : HF + BF * nb].reshape(nb, BF)[:, F_PHI : F_PHI + 10] != 0.0))
    return (mf, mi, nv, (nv, nv)) if has_inertia else None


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


def pack(model: Model) -> PackedModel:
    """The PackedModel of a Model."""
    nb, nv = model.nbodies, model.nv
    Ra = axis_rotations(model)
    U = user_transforms(model, Ra)
    P = kernel_placements(model, U, Ra)
    identity = bool(np.array_equal(U, np.broadcast_to(np.eye(4), U.shape)))
    maps = np.tile(np.eye(10), (nb, 1, 1)) if identity else transform_matrices(U[:, :3, :3], U[:, :3, 3])
    mi = np.zeros(HI + BI * nb, dtype=np.int64)
    mf = np.zeros(HF + BF * nb + DF * nv)
    mi[MI_NB], mi[MI_NQ], mi[MI_NV] = nb, model.nq, nv
    mi[MI_BRANCHED] = any(model.parents[i] != i - 1 for i in range(nb))
    mf[MF_GRAVITY : MF_GRAVITY + 3] = model.gravity
    ints = mi[HI:].reshape(nb, BI)
    for field, values in ((I_PARENT, model.parents), (I_CODE, model.joint_codes), (I_IQ, model.q_index),
                          (I_NQ, model.joint_nq), (I_IV, model.v_index), (I_NV, model.joint_nv)):
        ints[:, field] = values
    bodies = mf[HF : HF + BF * nb].reshape(nb, BF)
    bodies[:, F_RP : F_RP + 9] = P[:, :3, :3].reshape(nb, 9)
    bodies[:, F_PP : F_PP + 3] = P[:, :3, 3]
    bodies[:, F_PHI : F_PHI + 10] = np.matmul(maps, model.inertial[:, :, None])[:, :, 0]  # exact when identity
    bodies[:, F_PRISMATIC] = model.joint_codes == PRISMATIC
    dofs = mf[HF + BF * nb :].reshape(nv, DF)
    for field, values in ((F_ARMATURE, model.armature), (F_VISCOUS, model.viscous), (F_COULOMB, model.coulomb)):
        dofs[:, field] = values
    fb, fT = pack_frames(model, U)
    U.flags.writeable = False
    return PackedModel(mf, mi, U, fb, fT, maps, identity, _fast_path(mf, mi))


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
