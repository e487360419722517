"""The manipulator equations as a CasADi graph, built from any fixed-base robodyn Model.

    tau = RNEA(q, v, a) = M(q) a + C(q, v) v + g(q) [+ armature * a]

Featherstone's recursive Newton-Euler algorithm written once over CasADi symbols (SX or MX):
a forward pass of body velocities and accelerations in body coordinates, a backward pass of
forces projected on the joint axes. Spatial vectors are [linear; angular] at the body origin,
as everywhere in robodyn. The model is read in its user form (joint placement, motion, body
offset; inertial parameters about the body origin), not through the compiled kernels, so the
graph is an independent implementation that tests compare with robodyn.inverse_dynamics.

Joints: revolute, continuous and prismatic. Free joints are refused (a planar floating body is a
chain of two prismatic and one revolute joint, as the contact examples build it).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import ModelError
from ..model.model import Model

Sym = ca.SX | ca.MX


def require_joint_chain(model: Model, what: str) -> None:
    """ModelError unless every joint of `model` is revolute, continuous or prismatic."""
    free = [n for n, t in zip(model.joint_names, model.joint_types, strict=True) if t == "free"]
    if free:
        raise ModelError(f"{what}: model {model.name!r} has free joints {free}; planning supports revolute and "
                         "prismatic joints (build a planar floating body from two prismatic and one revolute joint)")


def _cross(a, b):
    return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _rotation(axis: np.ndarray, angle) -> Sym:
    """Rodrigues: rotation by `angle` (rad) about the unit `axis`, a 3x3 CasADi matrix."""
    K = ca.DM([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def body_transforms(model: Model, q: Sym) -> list[tuple[Sym, Sym]]:
    """(R, p) of each body in its parent body's frame: parent_T_body = placement @ motion(q_i) @ offset."""
    out = []
    for i in range(model.nbodies):
        P, O = model.joint_placements[i], model.body_offsets[i]
        qi, a = q[int(model.q_index[i])], model.joint_axes[i]
        if model.joint_types[i] == "prismatic":
            Rj, pj = ca.DM.eye(3), ca.DM(a) * qi
        else:
            Rj, pj = _rotation(a, qi), ca.DM.zeros(3)
        R = ca.DM(P[:3, :3]) @ Rj
        p = ca.DM(P[:3, 3]) + ca.DM(P[:3, :3]) @ pj
        out.append((R @ ca.DM(O[:3, :3]), p + R @ ca.DM(O[:3, 3])))
    return out


def _motion_subspace(model: Model, i: int) -> tuple[np.ndarray, np.ndarray]:
    """S_i = (linear, angular) of joint i's unit motion in body i's coordinates at its origin."""
    O, a = model.body_offsets[i], model.joint_axes[i]
    Rt = O[:3, :3].T
    if model.joint_types[i] == "prismatic":
        return Rt @ a, np.zeros(3)
    return Rt @ np.cross(a, O[:3, 3]), Rt @ a


def world_poses(model: Model, q: Sym) -> list[tuple[Sym, Sym]]:
    """(R, p) of each body frame in the world."""
    local, world = body_transforms(model, q), []
    for i, (R, p) in enumerate(local):
        parent = model.parents[i]
        if parent < 0:
            world.append((R, p))
        else:
            Rp, pp = world[parent]
            world.append((Rp @ R, pp + Rp @ p))
    return world


def frame_transform(model: Model, q: Sym, frame: str | int) -> tuple[Sym, Sym]:
    """(R (3, 3), p (3,) m) of a frame in the world."""
    k = model.frame_id(frame)
    body, T = int(model.frame_bodies[k]), model.frame_placements[k]
    if body < 0:
        return ca.DM(T[:3, :3]), ca.DM(T[:3, 3])
    R, p = world_poses(model, q)[body]
    return R @ ca.DM(T[:3, :3]), p + R @ ca.DM(T[:3, 3])


def frame_position(model: Model, q: Sym, frame: str | int) -> Sym:
    """World position (3,) in m of a frame's origin."""
    return frame_transform(model, q, frame)[1]


def inverse_dynamics(model: Model, q: Sym, v: Sym, a: Sym, armature: bool = True) -> Sym:
    """tau (nv,) in N m or N: RNEA over CasADi symbols (rigid body plus armature, as robodyn's default)."""
    require_joint_chain(model, "planning.symbolic.inverse_dynamics")
    nb = model.nbodies
    X = body_transforms(model, q)
    S = [_motion_subspace(model, i) for i in range(nb)]
    vel, acc, frc = [], [], []
    g = ca.DM(model.gravity)
    for i in range(nb):
        R, p = X[i]
        Rt = R.T
        qd, qdd = v[int(model.v_index[i])], a[int(model.v_index[i])]
        sv, sw = ca.DM(S[i][0]), ca.DM(S[i][1])
        parent = model.parents[i]
        if parent < 0:
            vp, wp, ap, alp = ca.DM.zeros(3), ca.DM.zeros(3), -g, ca.DM.zeros(3)
        else:
            (vp, wp), (ap, alp) = vel[parent], acc[parent]
        vi = Rt @ (vp + _cross(wp, p)) + sv * qd
        wi = Rt @ wp + sw * qd
        # a_i = X a_p + S qdd + v_i x_m (S qd);  X a_p = (R^T (a_p + al_p x p), R^T al_p)
        ai = Rt @ (ap + _cross(alp, p)) + sv * qdd + (_cross(wi, sv) + _cross(vi, sw)) * qd
        ali = Rt @ alp + sw * qdd + _cross(wi, sw) * qd
        phi = model.inertial[i]
        m, h = phi[0], ca.DM(phi[1:4])
        xx, xy, yy, xz, yz, zz = phi[4:]
        inertia = ca.DM([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        # f = I a + v x_f (I v); I (v, w) = (m v + w x h, I w + h x v)
        lin_v, ang_v = m * vi + _cross(wi, h), inertia @ wi + _cross(h, vi)
        f = m * ai + _cross(ali, h) + _cross(wi, lin_v)
        n = inertia @ ali + _cross(h, ai) + _cross(wi, ang_v) + _cross(vi, lin_v)
        vel.append((vi, wi))
        acc.append((ai, ali))
        frc.append([f, n])
    tau = [None] * model.nv
    for i in range(nb - 1, -1, -1):
        f, n = frc[i]
        k = int(model.v_index[i])
        tau[k] = ca.dot(ca.DM(S[i][0]), f) + ca.dot(ca.DM(S[i][1]), n)
        if armature:
            tau[k] = tau[k] + float(model.armature[k]) * a[k]
        parent = model.parents[i]
        if parent >= 0:
            R, p = X[i]
            fw = R @ f
            frc[parent][0] = frc[parent][0] + fw
            frc[parent][1] = frc[parent][1] + R @ n + _cross(p, fw)
    return ca.vertcat(*tau)


def inverse_dynamics_function(model: Model, armature: bool = True) -> ca.Function:
    """A CasADi Function tau = f(q, v, a) over SX, expanded for speed."""
    q, v, a = (ca.SX.sym(s, model.nv) for s in "qva")
    return ca.Function("rnea", [q, v, a], [inverse_dynamics(model, q, v, a, armature)], ["q", "v", "a"], ["tau"])
