"""Small inlined helpers on 3-vectors and 3x3 matrices held as tuples (no heap allocation).

A 3x3 matrix is a 9-tuple in row-major order. A spatial motion or force is a pair of 3-tuples
(linear, angular); motions are (v, w) at the frame origin, forces (f, n) with n about the origin.
"""

from __future__ import annotations

import math

from numba import njit

from ..model.joints import FREE, PRISMATIC
from ..model.layout import BF, BI, F_AXIS, F_PP, F_PS, F_RP, F_RS, HF, HI, I_CODE, I_HAS_OFFSET, I_IQ

jit = njit(cache=True, inline="never", nogil=True)

# ---------------------------------------------------------------- 3-vectors


@jit
def vec3(a, i):
    return (a[i], a[i + 1], a[i + 2])


@jit
def store3(a, i, x):
    a[i], a[i + 1], a[i + 2] = x[0], x[1], x[2]


@jit
def add(x, y):
    return (x[0] + y[0], x[1] + y[1], x[2] + y[2])


@jit
def sub(x, y):
    return (x[0] - y[0], x[1] - y[1], x[2] - y[2])


@jit
def scale(x, s):
    return (x[0] * s, x[1] * s, x[2] * s)


@jit
def dot(x, y):
    return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]


@jit
def cross(x, y):
    return (x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0])


# ---------------------------------------------------------------- 3x3 matrices


@jit
def mat3(a, i):
    return (a[i], a[i + 1], a[i + 2], a[i + 3], a[i + 4], a[i + 5], a[i + 6], a[i + 7], a[i + 8])


@jit
def store_mat3(a, i, R):
    for k in range(9):
        a[i + k] = R[k]


@jit
def mul_mv(R, x):
    """R @ x"""
    return (
        R[0] * x[0] + R[1] * x[1] + R[2] * x[2],
        R[3] * x[0] + R[4] * x[1] + R[5] * x[2],
        R[6] * x[0] + R[7] * x[1] + R[8] * x[2],
    )


@jit
def mul_mtv(R, x):
    """R.T @ x"""
    return (
        R[0] * x[0] + R[3] * x[1] + R[6] * x[2],
        R[1] * x[0] + R[4] * x[1] + R[7] * x[2],
        R[2] * x[0] + R[5] * x[1] + R[8] * x[2],
    )


@jit
def mul_mm(A, B):
    """A @ B"""
    return (
        A[0] * B[0] + A[1] * B[3] + A[2] * B[6], A[0] * B[1] + A[1] * B[4] + A[2] * B[7], A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
        A[3] * B[0] + A[4] * B[3] + A[5] * B[6], A[3] * B[1] + A[4] * B[4] + A[5] * B[7], A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
        A[6] * B[0] + A[7] * B[3] + A[8] * B[6], A[6] * B[1] + A[7] * B[4] + A[8] * B[7], A[6] * B[2] + A[7] * B[5] + A[8] * B[8],
    )


@jit
def rotation_about(a, c, s):
    """Rotation by the angle with cosine c and sine s about the unit axis a (Rodrigues)."""
    t = 1.0 - c
    return (
        c + t * a[0] * a[0], t * a[0] * a[1] - s * a[2], t * a[0] * a[2] + s * a[1],
        t * a[0] * a[1] + s * a[2], c + t * a[1] * a[1], t * a[1] * a[2] - s * a[0],
        t * a[0] * a[2] - s * a[1], t * a[1] * a[2] + s * a[0], c + t * a[2] * a[2],
    )


@jit
def quaternion_rotation(x, y, z, w):
    """Rotation matrix of quaternion (x, y, z, w), normalised first."""
    n = 1.0 / math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x * n, y * n, z * n, w * n
    return (
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    )


# ---------------------------------------------------------------- joints


@jit
def joint_transform(mf, mi, i, q):
    """parent_T_body of body i at configuration q: (R 9-tuple, p 3-tuple)."""
    b, f = HI + BI * i, HF + BF * i
    code, iq = mi[b + I_CODE], mi[b + I_IQ]
    RP, p = mat3(mf, f + F_RP), vec3(mf, f + F_PP)
    if code == FREE:
        R = mul_mm(RP, quaternion_rotation(q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6]))
        p = add(p, mul_mv(RP, vec3(q, iq)))
    elif code == PRISMATIC:
        R = RP
        p = add(p, mul_mv(RP, scale(vec3(mf, f + F_AXIS), q[iq])))
    else:
        R = mul_mm(RP, rotation_about(vec3(mf, f + F_AXIS), math.cos(q[iq]), math.sin(q[iq])))
    if mi[b + I_HAS_OFFSET]:
        p = add(p, mul_mv(R, vec3(mf, f + F_PS)))
        R = mul_mm(R, mat3(mf, f + F_RS))
    return R, p


# ---------------------------------------------------------------- spatial algebra


@jit
def motion_to_child(R, p, v, w):
    """A motion (v, w) in parent coordinates, seen in the child frame parent_T_child = (R, p)."""
    return mul_mtv(R, sub(v, cross(p, w))), mul_mtv(R, w)


@jit
def force_to_parent(R, p, f, n):
    """A force (f, n) in child coordinates, seen in the parent frame."""
    fp = mul_mv(R, f)
    return fp, add(mul_mv(R, n), cross(p, fp))


@jit
def cross_motion(v, w, u, x):
    """(v, w) x (u, x) for motions."""
    return add(cross(w, u), cross(v, x)), cross(w, x)


@jit
def cross_force(v, w, f, n):
    """(v, w) x* (f, n) for a motion acting on a force."""
    return cross(w, f), add(cross(w, n), cross(v, f))


@jit
def inertia_times(a, o, v, w):
    """Spatial inertia with standard parameters a[o:o+10] times motion (v, w)."""
    m, h = a[o], (a[o + 1], a[o + 2], a[o + 3])
    Iw = (
        a[o + 4] * w[0] + a[o + 5] * w[1] + a[o + 7] * w[2],
        a[o + 5] * w[0] + a[o + 6] * w[1] + a[o + 8] * w[2],
        a[o + 7] * w[0] + a[o + 8] * w[1] + a[o + 9] * w[2],
    )
    return sub(scale(v, m), cross(h, w)), add(Iw, cross(h, v))
