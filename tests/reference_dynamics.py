"""A plain numpy reference for the dynamics that accepts complex numbers: the complex-step oracle.

Featherstone's recursive Newton-Euler algorithm in body coordinates, written from the model's
description alone (parents, joint types and axes, joint placements, body offsets, inertial
parameters, armature, gravity) with 6-vectors [linear; angular] and 4x4 transforms. It shares no
code with robodyn's kernels: every operation is a numpy expression that is analytic in its inputs,
so evaluated at x + i h e_k it returns f(x) + i h df/dx e_k + O(h^2) (Squire and Trapp, "Using
complex variables to estimate derivatives of real functions", SIAM Review 1998). With h = 1e-30
there is no subtraction, hence no cancellation: Im f / h is the derivative to rounding.

Free joints are perturbed in their body frame, as robodyn.integrate and Pinocchio do: the joint
placement of q (+) delta is that of q times exp(delta^), delta = [linear; angular] (the matrix
exponential by its Taylor series, which stays analytic for complex delta).
"""

from __future__ import annotations

import math

import numpy as np


def _cross(x, y):
    """x cross y (np.cross is slow on 3-vectors)."""
    return np.array([x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]])


def _skew(x):
    return np.array([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]], dtype=x.dtype)


def _rotation_about(axis, angle):
    """Rodrigues' rotation about a real unit axis by a (possibly complex) angle."""
    K = _skew(np.asarray(axis, dtype=float))
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * (K @ K)


def _quaternion_matrix(x, y, z, w):
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _se3_exp(delta, terms=24):
    """exp of the twist delta = [linear; angular] as a 4x4 matrix, by the Taylor series (analytic)."""
    X = np.zeros((4, 4), dtype=delta.dtype)
    X[:3, :3], X[:3, 3] = _skew(delta[3:]), delta[:3]
    out, term = np.eye(4, dtype=delta.dtype), np.eye(4, dtype=delta.dtype)
    for k in range(1, terms):
        term = term @ X / k
        out = out + term
    return out


def _transform(R, p):
    T = np.eye(4, dtype=np.result_type(R, p))
    T[:3, :3], T[:3, 3] = R, p
    return T


def motion_to(T, m):
    """A motion 6-vector [v; w] given in frame B expressed in frame A, for T = A_T_B."""
    R, p = T[:3, :3], T[:3, 3]
    w = R @ m[3:]
    return np.concatenate([R @ m[:3] + _cross(p, w), w])


def motion_from(T, m):
    """A motion [v; w] given in frame A expressed in frame B, for T = A_T_B (the inverse of motion_to)."""
    R, p = T[:3, :3], T[:3, 3]
    return np.concatenate([R.T @ (m[:3] - _cross(p, m[3:])), R.T @ m[3:]])


def force_to(T, f):
    """A force [f; n] (moment about B's origin) given in frame B expressed in frame A (moment about A's)."""
    R, p = T[:3, :3], T[:3, 3]
    lin = R @ f[:3]
    return np.concatenate([lin, R @ f[3:] + _cross(p, lin)])


def cross_motion(m, u):
    return np.concatenate([_cross(m[3:], u[:3]) + _cross(m[:3], u[3:]), _cross(m[3:], u[3:])])


def cross_force(m, f):
    return np.concatenate([_cross(m[3:], f[:3]), _cross(m[3:], f[3:]) + _cross(m[:3], f[:3])])


def inertia_times(phi, m):
    """Spatial inertia of the standard parameters phi = [m, mc (3), Ixx, Ixy, Iyy, Ixz, Iyz, Izz]
    (about the body origin) times the motion m = [v; w]."""
    mass, mc = phi[0], phi[1:4]
    J = np.array([[phi[4], phi[5], phi[7]], [phi[5], phi[6], phi[8]], [phi[7], phi[8], phi[9]]])
    v, w = m[:3], m[3:]
    return np.concatenate([mass * v - _cross(mc, w), J @ w + _cross(mc, v)])


def joint_pose(model, i, q, dq):
    """parent_T_body of body i at the tangent point q (+) dq (dq may be complex)."""
    kind, iq, iv = model.joint_types[i], model.q_index[i], model.v_index[i]
    if kind == "free":
        T = _transform(_quaternion_matrix(*q[iq + 3 : iq + 7]), q[iq : iq + 3]) @ _se3_exp(dq[iv : iv + 6])
    else:
        x, axis = q[iq] + dq[iv], model.joint_axes[i]
        if kind == "prismatic":
            T = _transform(np.eye(3), axis * x)
        else:
            T = _transform(_rotation_about(axis, x), np.zeros(3))
    return model.joint_placements[i] @ T @ model.body_offsets[i]


def motion_subspace(model, i):
    """(6, nv_i) columns of body i's joint in its body frame."""
    if model.joint_types[i] == "free":
        if not np.allclose(model.body_offsets[i], np.eye(4)):
            raise ValueError("the reference takes free joints without body offsets")
        return np.eye(6)
    axis = np.asarray(model.joint_axes[i], dtype=float)
    joint = np.concatenate([axis, np.zeros(3)]) if model.joint_types[i] == "prismatic" else \
        np.concatenate([np.zeros(3), axis])
    return motion_from(model.body_offsets[i], joint)[:, None]


def inverse_dynamics(model, q, v, a, f_ext=None, dq=None, gravity=True):
    """tau (nv,) = RNEA(q (+) dq, v, a) minus the joint torques of f_ext (nb, 6) [force; moment about
    the body origin] in body coordinates, plus the armature; complex inputs give complex outputs."""
    dq = np.zeros(model.nv) if dq is None else dq
    g = np.asarray(model.gravity, dtype=float) if gravity else np.zeros(3)
    X, S, vel, acc, f = [], [], [], [], []
    for i in range(model.nbodies):
        T, Si = joint_pose(model, i, q, dq), motion_subspace(model, i)
        p = model.parents[i]
        vp = vel[p] if p >= 0 else np.zeros(6)
        ap = acc[p] if p >= 0 else np.concatenate([-g, np.zeros(3)])  # the base accelerates at -g
        dofs = slice(model.v_index[i], model.v_index[i] + model.joint_nv[i])
        vj = Si @ v[dofs]
        vi = motion_from(T, vp) + vj
        ai = motion_from(T, ap) + Si @ a[dofs] + cross_motion(vi, vj)
        fi = inertia_times(model.inertial[i], ai) + cross_force(vi, inertia_times(model.inertial[i], vi))
        if f_ext is not None:
            fi = fi - f_ext[i]
        X.append(T)
        S.append(Si)
        vel.append(vi)
        acc.append(ai)
        f.append(fi)
    tau = np.zeros(model.nv, dtype=np.result_type(*f))
    for i in range(model.nbodies - 1, -1, -1):
        dofs = slice(model.v_index[i], model.v_index[i] + model.joint_nv[i])
        tau[dofs] = S[i].T @ f[i]
        if model.parents[i] >= 0:
            f[model.parents[i]] = f[model.parents[i]] + force_to(X[i], f[i])
    return tau + np.asarray(model.armature) * a


def mass_matrix(model, q, dq=None):
    """M (nv, nv) by unit accelerations at rest without gravity."""
    zero = np.zeros(model.nv)
    return np.column_stack([inverse_dynamics(model, q, zero, e, dq=dq, gravity=False) for e in np.eye(model.nv)])


def forward_dynamics(model, q, v, tau, f_ext=None, dq=None, M=None):
    """qdd = M^-1 (tau - RNEA(q, v, 0)), complex-capable (a linear solve is analytic); M, when given,
    is the mass matrix at q (+) dq (so that derivatives in v and tau need not rebuild it)."""
    bias = inverse_dynamics(model, q, v, np.zeros(model.nv), f_ext, dq)
    return np.linalg.solve(mass_matrix(model, q, dq) if M is None else M, tau - bias)


def complex_step(f, n, h=1e-30):
    """(m, n): column k is Im f(i h e_k) / h for a function f of a perturbation (n,)."""
    cols = []
    for k in range(n):
        d = np.zeros(n, dtype=complex)
        d[k] = 1j * h
        cols.append(np.imag(f(d)) / h)
    return np.stack(cols, axis=-1)
