"""Forward kinematics, frame Jacobians, velocities and accelerations (kernel frames).

World poses are (R, p): the world rotation of a body's kernel frame and its origin in world
coordinates. Body velocities and accelerations are spatial motions in kernel-frame
coordinates. Frames carry their placement in the kernel frame of their body (layout.pack_frames).
"""

from __future__ import annotations

import numpy as np

from ..model.layout import I_PARENT, MI_NB
from .spatial import (
    BLOCK,
    add,
    body_int,
    cross,
    cross_motion,
    dofs_of,
    jit,
    joint_motion,
    joint_transform,
    kernel,
    mat3,
    motion_to_child,
    mul_mm,
    mul_mtv,
    mul_mv,
    pose_in_world,
    refresh_trig,
    store3,
    store_mat3,
    sub,
    trig_buffers,
    vec3,
    world_axis,
)

REFERENCE_WORLD, REFERENCE_LOCAL, REFERENCE_ALIGNED = 0, 1, 2


@jit
def world_poses(mf, mi, q, cq, sq, pose):
    """Fill pose[i] = [R (9), p (3)] of every body in the world frame."""
    for i in range(mi[MI_NB]):
        R, p = joint_transform(mf, mi, i, q, cq, sq)
        parent = body_int(mi, i, I_PARENT)
        if parent >= 0:
            R, p = pose_in_world(pose, parent, R, p)
        store_mat3(pose[i], 0, R)
        store3(pose[i], 9, p)


@jit
def frame_world_pose(pose, body, fT):
    """World (R, p) of a frame at placement fT (12) on `body` (-1 = world)."""
    Rf, pf = mat3(fT, 0), vec3(fT, 9)
    if body < 0:
        return Rf, pf
    Rb, pb = mat3(pose[body], 0), vec3(pose[body], 9)
    return mul_mm(Rb, Rf), add(pb, mul_mv(Rb, pf))


@jit
def store_homogeneous(out, R, p):
    for r in range(3):
        for c in range(3):
            out[r, c] = R[3 * r + c]
        out[r, 3] = p[r]
        out[3, r] = 0.0
    out[3, 3] = 1.0


@kernel
def frame_poses(mf, mi, frame_bodies, frame_T, Q, out):
    """World poses (N, nf, 4, 4) of frames at placements frame_T (nf, 12) on frame_bodies."""
    pose = np.empty((max(mi[MI_NB], 1), 12))
    cq, sq = trig_buffers(Q)
    for k in range(Q.shape[0]):
        refresh_trig(Q, k, cq, sq)
        world_poses(mf, mi, Q[k], cq[k % BLOCK], sq[k % BLOCK], pose)
        for j in range(frame_bodies.shape[0]):
            R, p = frame_world_pose(pose, frame_bodies[j], frame_T[j])
            store_homogeneous(out[k, j], R, p)


@jit
def express_twist(v, w, Rf, pf, reference):
    """A twist (v at the world origin, w) in world coordinates, in the requested reference."""
    if reference == REFERENCE_WORLD:
        return v, w
    v_point = sub(v, cross(pf, w))  # velocity of the frame origin
    if reference == REFERENCE_ALIGNED:
        return v_point, w
    return mul_mtv(Rf, v_point), mul_mtv(Rf, w)


@kernel
def frame_jacobian(mf, mi, Q, body, fT, reference, J):
    """Jacobians J (N, 6, nv) of the frame at placement fT on `body`, rows [linear; angular]."""
    pose = np.empty((max(mi[MI_NB], 1), 12))
    cq, sq = trig_buffers(Q)
    for k in range(Q.shape[0]):
        refresh_trig(Q, k, cq, sq)
        world_poses(mf, mi, Q[k], cq[k % BLOCK], sq[k % BLOCK], pose)
        J[k] = 0.0
        Rf, pf = frame_world_pose(pose, body, fT)
        i = body
        while i >= 0:
            R, p = mat3(pose[i], 0), vec3(pose[i], 9)
            d0, d1 = dofs_of(mi, i)
            for d in range(d0, d1):
                v, w = world_axis(mf, mi, i, d - d0, R, p)
                v, w = express_twist(v, w, Rf, pf, reference)
                for r in range(3):
                    J[k, r, d] = v[r]
                    J[k, 3 + r, d] = w[r]
            i = body_int(mi, i, I_PARENT)


@jit
def body_motions(mf, mi, q, cq, sq, qd, qdd, pose, vel, acc):
    """World poses and body spatial velocities and accelerations (no gravity)."""
    for i in range(mi[MI_NB]):
        R, p = joint_transform(mf, mi, i, q, cq, sq)
        parent = body_int(mi, i, I_PARENT)
        if parent >= 0:
            v, w = motion_to_child(R, p, vec3(vel[parent], 0), vec3(vel[parent], 3))
            av, aw = motion_to_child(R, p, vec3(acc[parent], 0), vec3(acc[parent], 3))
            R, p = pose_in_world(pose, parent, R, p)
        else:
            v = w = av = aw = (0.0, 0.0, 0.0)
        vj, wj, ajv, ajw = joint_motion(mf, mi, i, qd, qdd)
        v, w = add(v, vj), add(w, wj)
        cv, cw = cross_motion(v, w, vj, wj)
        store3(acc[i], 0, add(add(av, ajv), cv))
        store3(acc[i], 3, add(add(aw, ajw), cw))
        store3(vel[i], 0, v)
        store3(vel[i], 3, w)
        store_mat3(pose[i], 0, R)
        store3(pose[i], 9, p)


@kernel
def frame_motion(mf, mi, Q, V, A, body, fT, reference, classical, vel_out, acc_out):
    """Frame velocity (N, 6) and acceleration (N, 6), rows [linear; angular].

    Local: in frame coordinates; aligned: frame origin, world axes; world: spatial motion at
    the world origin. `classical` adds w x v to the linear acceleration (the acceleration of
    the frame origin as a point) instead of the spatial acceleration.
    """
    n = max(mi[MI_NB], 1)
    pose, vel, acc = np.empty((n, 12)), np.empty((n, 6)), np.empty((n, 6))
    cq, sq = trig_buffers(Q)
    Rf_b, pf_b = mat3(fT, 0), vec3(fT, 9)
    for k in range(Q.shape[0]):
        refresh_trig(Q, k, cq, sq)
        body_motions(mf, mi, Q[k], cq[k % BLOCK], sq[k % BLOCK], V[k], A[k], pose, vel, acc)
        if body < 0:
            vel_out[k] = 0.0
            acc_out[k] = 0.0
            continue
        v, w = motion_to_child(Rf_b, pf_b, vec3(vel[body], 0), vec3(vel[body], 3))
        av, aw = motion_to_child(Rf_b, pf_b, vec3(acc[body], 0), vec3(acc[body], 3))
        if classical:
            av = add(av, cross(w, v))
        Rb = mat3(pose[body], 0)
        Rf = mul_mm(Rb, Rf_b)
        if reference != REFERENCE_LOCAL:
            v, w, av, aw = mul_mv(Rf, v), mul_mv(Rf, w), mul_mv(Rf, av), mul_mv(Rf, aw)
            if reference == REFERENCE_WORLD:
                pf = add(vec3(pose[body], 9), mul_mv(Rb, pf_b))
                v = add(v, cross(pf, w))
                if not classical:
                    av = add(av, cross(pf, aw))
        for r in range(3):
            vel_out[k, r], vel_out[k, 3 + r] = v[r], w[r]
            acc_out[k, r], acc_out[k, 3 + r] = av[r], aw[r]
