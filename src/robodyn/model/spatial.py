"""Rotations, rigid transforms and twists in numpy (model building and I/O; kernels have their own).

Conventions: rotation matrices map child coordinates to parent coordinates; homogeneous
transforms are 4x4 ``T = [[R, p], [0, 1]]``; quaternions are scalar-last (x, y, z, w);
twists are 6-vectors [linear; angular].
"""

from __future__ import annotations

import numpy as np

Array = np.ndarray


def skew(v: Array) -> Array:
    """The 3x3 cross-product matrix of `v` (shape (..., 3) -> (..., 3, 3))."""
    v = np.asarray(v, dtype=float)
    s = np.zeros(v.shape[:-1] + (3, 3))
    s[..., 0, 1], s[..., 0, 2] = -v[..., 2], v[..., 1]
    s[..., 1, 0], s[..., 1, 2] = v[..., 2], -v[..., 0]
    s[..., 2, 0], s[..., 2, 1] = -v[..., 1], v[..., 0]
    return s


def rot_x(angle: float) -> Array:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> Array:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> Array:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_to_matrix(rpy: Array) -> Array:
    """URDF roll-pitch-yaw (fixed axes x, y, z): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(x) for x in rpy)
    return rot_z(y) @ rot_y(p) @ rot_x(r)


def matrix_to_rpy(R: Array) -> Array:
    """Inverse of rpy_to_matrix; pitch in [-pi/2, pi/2], roll = 0 at the singularity."""
    R = np.asarray(R, dtype=float)
    pitch = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
    if np.hypot(R[0, 0], R[1, 0]) < 1e-12:
        return np.array([0.0, pitch, np.arctan2(-R[0, 1], R[1, 1])])
    return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


def axis_angle_to_matrix(axis: Array, angle: float) -> Array:
    """Rotation by `angle` (rad) about the unit vector `axis` (Rodrigues' formula)."""
    a = np.asarray(axis, dtype=float)
    K = skew(a)
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def so3_exp(w: Array) -> Array:
    """Rotation matrix of rotation vector `w` (shape (..., 3) -> (..., 3, 3))."""
    w = np.asarray(w, dtype=float)
    theta = np.linalg.norm(w, axis=-1)[..., None, None]
    K = skew(w)
    small = theta < 1e-8
    t = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(t) / t)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(t)) / t**2)
    return np.eye(3) + a * K + b * (K @ K)


def so3_log(R: Array) -> Array:
    """Rotation vector of rotation matrix `R` (shape (..., 3, 3) -> (..., 3)), angle in [0, pi]."""
    q = matrix_to_quaternion(R)
    return quaternion_to_rotvec(q)


def quaternion_to_rotvec(q: Array) -> Array:
    """Rotation vector of unit quaternion(s) (x, y, z, w)."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., 3:4] < 0.0, -q, q)
    s = np.linalg.norm(q[..., :3], axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 3])
    small = s < 1e-12
    scale = np.where(small, 2.0 / np.where(q[..., 3] == 0, 1.0, q[..., 3]), angle / np.where(small, 1.0, s))
    return q[..., :3] * scale[..., None]


def quaternion_to_matrix(q: Array) -> Array:
    """Rotation matrix of unit quaternion(s) (x, y, z, w); shape (..., 4) -> (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def matrix_to_quaternion(R: Array) -> Array:
    """Unit quaternion (x, y, z, w), w >= 0, of rotation matrix(es) R (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    flat = R.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for k, m in enumerate(flat):
        tr = m[0, 0] + m[1, 1] + m[2, 2]
        diag = (m[0, 0], m[1, 1], m[2, 2])
        if tr >= max(diag):
            w = 0.5 * np.sqrt(1.0 + tr)
            x, y, z = (m[2, 1] - m[1, 2]) / (4 * w), (m[0, 2] - m[2, 0]) / (4 * w), (m[1, 0] - m[0, 1]) / (4 * w)
        elif diag[0] >= diag[1] and diag[0] >= diag[2]:
            x = 0.5 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
            w, y, z = (m[2, 1] - m[1, 2]) / (4 * x), (m[0, 1] + m[1, 0]) / (4 * x), (m[0, 2] + m[2, 0]) / (4 * x)
        elif diag[1] >= diag[2]:
            y = 0.5 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
            w, x, z = (m[0, 2] - m[2, 0]) / (4 * y), (m[0, 1] + m[1, 0]) / (4 * y), (m[1, 2] + m[2, 1]) / (4 * y)
        else:
            z = 0.5 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
            w, x, y = (m[1, 0] - m[0, 1]) / (4 * z), (m[0, 2] + m[2, 0]) / (4 * z), (m[1, 2] + m[2, 1]) / (4 * z)
        q = np.array([x, y, z, w])
        out[k] = -q if w < 0 else q
    return out.reshape(R.shape[:-2] + (4,))


def quaternion_multiply(a: Array, b: Array) -> Array:
    """Hamilton product a*b of quaternions (x, y, z, w)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def transform(R: Array | None = None, p: Array | None = None) -> Array:
    """4x4 homogeneous transform from rotation `R` (default identity) and translation `p`."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def inverse_transform(T: Array) -> Array:
    """Inverse of homogeneous transform(s) T (shape (..., 4, 4))."""
    T = np.asarray(T, dtype=float)
    R = T[..., :3, :3]
    Rt = np.swapaxes(R, -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def _se3_V(w: Array) -> Array:
    """The left Jacobian of SO(3) that maps a twist's linear part to the translation."""
    theta = np.linalg.norm(w, axis=-1)[..., None, None]
    K = skew(w)
    small = theta < 1e-6
    t = np.where(small, 1.0, theta)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(t)) / t**2)
    c = np.where(small, 1.0 / 6.0 - theta**2 / 120.0, (t - np.sin(t)) / t**3)
    return np.eye(3) + b * K + c * (K @ K)


def se3_exp(xi: Array) -> Array:
    """Homogeneous transform exp(xi) of twist(s) xi = [v; w] (shape (..., 6) -> (..., 4, 4))."""
    xi = np.asarray(xi, dtype=float)
    v, w = xi[..., :3], xi[..., 3:]
    T = np.zeros(xi.shape[:-1] + (4, 4))
    T[..., :3, :3] = so3_exp(w)
    T[..., :3, 3] = np.einsum("...ij,...j->...i", _se3_V(w), v)
    T[..., 3, 3] = 1.0
    return T


def se3_log(T: Array) -> Array:
    """Twist xi = [v; w] with se3_exp(xi) = T (shape (..., 4, 4) -> (..., 6))."""
    T = np.asarray(T, dtype=float)
    w = so3_log(T[..., :3, :3])
    v = np.linalg.solve(_se3_V(w), T[..., :3, 3][..., None])[..., 0]
    return np.concatenate([v, w], axis=-1)
