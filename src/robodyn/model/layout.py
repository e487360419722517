"""Flat buffers the compiled kernels read a model from.

A model is packed into one float64 and one int64 array so that a kernel call passes two
arguments for the whole robot. The offsets below are compile-time constants in numba.

Integer buffer ``mi``: header [nb, nq, nv, 0], then per body
    [parent, joint code, q index, nq_j, v index, nv_j, has_offset, 0].
Float buffer ``mf``: header [gx, gy, gz, 0], then per body
    [R_P (9, row-major), p_P (3), R_S (9), p_S (3), axis (3), phi (10), 0, 0, 0]
where parent_T_body(q) = (R_P, p_P) * joint motion(q) * (R_S, p_S), then per velocity dof
    [motion subspace in body coordinates, linear then angular (6), armature, viscous, coulomb, 0].
"""

from __future__ import annotations

import numpy as np

from .joints import FREE, PRISMATIC

HI = 4  # int header
BI = 8  # ints per body
I_PARENT, I_CODE, I_IQ, I_NQ, I_IV, I_NV, I_HAS_OFFSET = range(7)

HF = 4  # float header
BF = 40  # floats per body
F_RP, F_PP, F_RS, F_PS, F_AXIS, F_PHI = 0, 9, 12, 21, 24, 27
DF = 10  # floats per velocity dof
F_S, F_ARMATURE, F_VISCOUS, F_COULOMB = 0, 6, 7, 8


def motion_subspace(code: int, axis: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Motion subspace columns (nv_j, 6) of a joint, in body coordinates [linear; angular]."""
    if code == FREE:
        return np.eye(6)
    R_S, p_S = offset[:3, :3], offset[:3, 3]
    if code == PRISMATIC:
        return np.concatenate([R_S.T @ axis, np.zeros(3)])[None]
    return np.concatenate([R_S.T @ np.cross(axis, p_S), R_S.T @ axis])[None]


def pack(model) -> tuple[np.ndarray, np.ndarray]:
    """(mf, mi) buffers of a Model."""
    nb, nv = model.nbodies, model.nv
    mi = np.zeros(HI + BI * nb, dtype=np.int64)
    mf = np.zeros(HF + BF * nb + DF * nv)
    mi[:4] = (nb, model.nq, nv, 0)
    mf[:3] = model.gravity
    for i in range(nb):
        code = model.joint_codes[i]
        P, S = model.joint_placements[i], model.body_offsets[i]
        has_offset = not np.array_equal(S, np.eye(4))
        b = HI + BI * i
        mi[b : b + 7] = (
            model.parents[i], code, model.q_index[i], model.joint_nq[i],
            model.v_index[i], model.joint_nv[i], int(has_offset),
        )
        f = HF + BF * i
        mf[f + F_RP : f + F_RP + 9] = P[:3, :3].ravel()
        mf[f + F_PP : f + F_PP + 3] = P[:3, 3]
        mf[f + F_RS : f + F_RS + 9] = S[:3, :3].ravel()
        mf[f + F_PS : f + F_PS + 3] = S[:3, 3]
        mf[f + F_AXIS : f + F_AXIS + 3] = model.joint_axes[i]
        mf[f + F_PHI : f + F_PHI + 10] = model.inertial[i]
        for k, s in enumerate(motion_subspace(code, model.joint_axes[i], S)):
            d = HF + BF * nb + DF * (model.v_index[i] + k)
            mf[d + F_S : d + F_S + 6] = s
    base = HF + BF * nb
    for k in range(nv):
        d = base + DF * k
        mf[d + F_ARMATURE] = model.armature[k]
        mf[d + F_VISCOUS] = model.viscous[k]
        mf[d + F_COULOMB] = model.coulomb[k]
    mf.flags.writeable = False
    mi.flags.writeable = False
    return mf, mi


def pack_frames(model) -> tuple[np.ndarray, np.ndarray]:
    """(frame_bodies (nf,) int64, frame placements (nf, 12): R row-major then p)."""
    nf = len(model.frame_names)
    fb = np.asarray(model.frame_bodies, dtype=np.int64).copy()
    fT = np.zeros((nf, 12))
    for k in range(nf):
        T = model.frame_placements[k]
        fT[k, :9] = T[:3, :3].ravel()
        fT[k, 9:] = T[:3, 3]
    fb.flags.writeable = False
    fT.flags.writeable = False
    return fb, fT
