"""Small inlined helpers on 3-vectors and 3x3 matrices held as tuples (no heap allocation).

A 3x3 matrix is a 9-tuple in row-major order. A spatial motion or force is a pair of 3-tuples
(linear, angular); motions are (v, w) at the frame origin, forces (f, n) with n about the origin.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.core.caching import FunctionCache

from ..model.joints import FREE
from ..model.layout import BF, BI, DF, F_PP, F_PRISMATIC, F_RP, HF, HI, I_CODE, I_IQ, I_IV, I_NV, MI_NB
from .trig import sincos_block

# Decorators. error_model="numpy": float division by zero gives inf/nan instead of a Python
# exception (faster code; inputs are checked at the public boundary). fastmath allows only
# "contract" (fused multiply-add), which changes results by rounding and nothing more.
_OPTIONS = dict(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})


class _CacheOnFirstCompile:
    """numba's on-disk cache of one function, set up when the function first compiles. Setting it
    up checks with a temporary file that the cache directory is writable: about 1 ms a function,
    which over robodyn's few hundred compiled helpers was 0.3 s of every import."""

    def __init__(self, py_func):
        self._py_func, self._cache = py_func, None

    def __getattr__(self, name: str):
        if self._cache is None:
            self._cache = FunctionCache(self._py_func)
        return getattr(self._cache, name)


def _cached_njit(**options):
    """numba.njit(cache=True, **options), with the cache set up on first compilation."""
    decorate = njit(**options)

    def wrap(fn):
        dispatcher = decorate(fn)
        dispatcher._cache = _CacheOnFirstCompile(dispatcher.py_func)
        return dispatcher
    return wrap


_LAZY = {k: v for k, v in _OPTIONS.items() if k != "cache"}
#: small helpers (LLVM inlines them)
jit = _cached_njit(inline="never", **_LAZY)
#: mid-sized helpers on hot paths, inlined in numba's IR (LLVM would not)
jit_inline = _cached_njit(inline="always", **_LAZY)
#: kernels called from Python
kernel = _cached_njit(**_LAZY)

# Helpers that take integer offsets get explicit signatures: called with constant offsets,
# numba would otherwise compile one specialisation per constant (Literal[int]) value.
F8, I8 = types.float64, types.int64
ARRAY = types.Array(F8, 1, "C")
VEC3, MAT3 = types.UniTuple(F8, 3), types.UniTuple(F8, 9)


def kernel_signature(signature):
    """Mark a kernel called from Python to be compiled for exactly `signature`, at its first use
    (see `compile_on_first_use`). Other argument types then raise TypeError at once (no new
    compilation), so a caller can fall back to converting its inputs."""
    def mark(fn):
        fn.signature = signature
        return fn
    return mark


def compile_on_first_use(namespace: dict, **kernels):
    """A module ``__getattr__`` that compiles each of `kernels` (public name -> function marked by
    `kernel_signature`) when the name is first looked up, so that importing robodyn compiles none
    of them and a program pays only for the kernels it calls. Callers look the name up on the
    module (``module.name``), not by ``from module import name`` at import time."""
    def __getattr__(name: str):
        if name not in kernels:
            raise AttributeError(f"module {namespace['__name__']!r} has no attribute {name!r}")
        fn = kernels[name]
        compiled = namespace[name] = njit(fn.signature, **_OPTIONS)(fn)
        return compiled
    return __getattr__


def jit_general(fn):
    """A small helper compiled once per argument types, lazily. Called from compiled code with a
    constant argument (a corner index, row 0, a flag), numba would compile one copy per constant
    (Literal) value; this one types constants as their plain type (int64, bool), so eight calls
    with eight corner indices share one copy. Unlike `jit_signature`, nothing compiles at import."""
    dispatcher = jit(fn)
    typed = dispatcher.get_call_template

    def get_call_template(args, kws):
        return typed(tuple(types.unliteral(a) for a in args), {k: types.unliteral(a) for k, a in kws.items()})

    dispatcher.get_call_template = get_call_template
    return dispatcher


def jit_signature(signature):
    """A small helper compiled for exactly `signature`, lazily: when compiled code first calls it,
    its arguments are typed as the signature's (numba casts the actual ones), so it compiles once.
    Compiling eagerly would load every helper's cache entry, and numba's compiler, at import."""
    def wrap(fn):
        dispatcher = jit(fn)
        typed = dispatcher.get_call_template
        dispatcher.get_call_template = lambda args, kws: typed(signature.args, {})
        return dispatcher
    return wrap


# ---------------------------------------------------------------- the packed model (robodyn.model.layout)
# The header slots (MI_NB ...) and field offsets (I_*, F_*) are module-level integers, constants
# to numba; these accessors name the address arithmetic of a record. The two read in the inner
# loops over ancestors have exact signatures (LLVM inlines them; inlined in numba's IR, the CRBA
# of a 30-joint chain ran 13 % slower); the offset sums are inlined in numba's IR (no compilation
# of their own, a constant field stays a constant).
INTS = types.Array(I8, 1, "C")


@jit_signature(I8(INTS, I8, I8))
def body_int(mi, i, field):
    """Field `field` (I_PARENT, I_CODE, I_IQ, I_NQ, I_IV, I_NV) of body i in the integer buffer."""
    return mi[HI + BI * i + field]


@jit_inline
def body_slot(i, field):
    """Where field `field` (F_RP, F_PP, F_PHI, F_PRISMATIC) of body i starts in the float buffer."""
    return HF + BF * i + field


@jit_inline
def dof_slot(mi, d, field):
    """Where field `field` (F_ARMATURE, F_VISCOUS, F_COULOMB) of velocity dof d is in the float buffer."""
    return HF + BF * mi[MI_NB] + DF * d + field


@jit_signature(types.UniTuple(I8, 2)(INTS, I8))
def dofs_of(mi, i):
    """The velocity dofs [start, stop) of body i's joint."""
    iv = mi[HI + BI * i + I_IV]
    return iv, iv + mi[HI + BI * i + I_NV]

# ---------------------------------------------------------------- 3-vectors


@jit_signature(VEC3(ARRAY, I8))
def vec3(a, i):
    return (a[i], a[i + 1], a[i + 2])


@jit_signature(types.none(ARRAY, I8, VEC3))
def store3(a, i, x):
    a[i], a[i + 1], a[i + 2] = x[0], x[1], x[2]


@jit_signature(types.none(ARRAY, I8, VEC3, VEC3))
def store6(a, i, x, y):
    """a[i:i+6] = the pair (x, y): a spatial vector."""
    store3(a, i, x)
    store3(a, i + 3, y)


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


@jit_signature(MAT3(ARRAY, I8))
def mat3(a, i):
    return (a[i], a[i + 1], a[i + 2], a[i + 3], a[i + 4], a[i + 5], a[i + 6], a[i + 7], a[i + 8])


@jit_signature(types.none(ARRAY, I8, MAT3))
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
def quaternion_rotation(x, y, z, w):
    """Rotation matrix of quaternion (x, y, z, w), normalised first."""
    n = 1.0 / math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x * n, y * n, z * n, w * n
    return (
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    )


# ---------------------------------------------------------------- joints (kernel frames: axis = local z)


@jit_inline
def joint_transform(mf, mi, i, q, cq, sq):
    """parent_T_body of body i in kernel frames: (R 9-tuple, p 3-tuple).

    Revolute: P Rz(q); prismatic: P Tz(q); free: P (quaternion rotation, position). cq, sq hold
    cos and sin of every coordinate of q (trig.sincos_block); revolute and prismatic joints
    share one branch-free formula through the prismatic flag.
    """
    RP, pP = mat3(mf, body_slot(i, F_RP)), vec3(mf, body_slot(i, F_PP))
    iq = body_int(mi, i, I_IQ)
    if body_int(mi, i, I_CODE) == FREE:
        R = mul_mm(RP, quaternion_rotation(q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6]))
        return R, add(pP, mul_mv(RP, vec3(q, iq)))
    pr = mf[body_slot(i, F_PRISMATIC)]
    c = cq[iq] + pr * (1.0 - cq[iq])  # 1 for prismatic joints
    s = sq[iq] * (1.0 - pr)  # 0 for prismatic joints
    lin = pr * q[iq]
    R = (
        RP[0] * c + RP[1] * s, RP[1] * c - RP[0] * s, RP[2],
        RP[3] * c + RP[4] * s, RP[4] * c - RP[3] * s, RP[5],
        RP[6] * c + RP[7] * s, RP[7] * c - RP[6] * s, RP[8],
    )
    return R, (pP[0] + lin * RP[2], pP[1] + lin * RP[5], pP[2] + lin * RP[8])


@jit
def joint_axis(mf, i):
    """Motion subspace (sv, sw) of the 1-DoF joint of body i: z rotation or z translation."""
    pr = mf[body_slot(i, F_PRISMATIC)]
    return (0.0, 0.0, pr), (0.0, 0.0, 1.0 - pr)


@jit
def free_axis(k):
    """Column k (0..5) of a free joint's motion subspace, the identity."""
    return ((1.0 if k == 0 else 0.0, 1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0),
            (1.0 if k == 3 else 0.0, 1.0 if k == 4 else 0.0, 1.0 if k == 5 else 0.0))


@jit_inline
def dof_axis(mf, mi, i, k):
    """Column k of the motion subspace of body i's joint."""
    if body_int(mi, i, I_NV) == 1:
        return joint_axis(mf, i)
    return free_axis(k)


@jit_inline
def joint_motion(mf, mi, i, qd, qdd):
    """S qd and S qdd of body i's joint in its kernel frame: (v, w, av, aw)."""
    iv = body_int(mi, i, I_IV)
    if body_int(mi, i, I_NV) == 1:
        pr = mf[body_slot(i, F_PRISMATIC)]
        return ((0.0, 0.0, pr * qd[iv]), (0.0, 0.0, (1.0 - pr) * qd[iv]),
                (0.0, 0.0, pr * qdd[iv]), (0.0, 0.0, (1.0 - pr) * qdd[iv]))
    return vec3(qd, iv), vec3(qd, iv + 3), vec3(qdd, iv), vec3(qdd, iv + 3)


#: samples per block of the batch kernels (trigonometry is computed a block at a time)
BLOCK = 32


@jit
def trig_buffers(Q):
    """Empty (BLOCK, nq) buffers for the cos and sin of a block of samples of Q (N, nq)."""
    return np.empty((BLOCK, Q.shape[1])), np.empty((BLOCK, Q.shape[1]))


@jit
def refresh_trig(Q, k, cq, sq):
    """At the start of each block (k % BLOCK == 0), fill cq, sq with cos, sin of Q[k:k + BLOCK].

    Row k's values are then cq[k % BLOCK], sq[k % BLOCK]. Q is C-contiguous (N, nq).
    """
    if k % BLOCK == 0:
        k1 = min(Q.shape[0], k + BLOCK)
        n = (k1 - k) * Q.shape[1]
        sincos_block(Q[k:k1].reshape(-1), cq.reshape(-1)[:n], sq.reshape(-1)[:n])


# ---------------------------------------------------------------- spatial algebra


@jit
def motion_to_child(R, p, v, w):
    """A motion (v, w) in parent coordinates, seen in the child frame parent_T_child = (R, p)."""
    return mul_mtv(R, sub(v, cross(p, w))), mul_mtv(R, w)


@jit
def motion_to_parent(R, p, v, w):
    """A motion (v, w) in child coordinates, seen in the parent frame parent_T_child = (R, p)."""
    wp = mul_mv(R, w)
    return add(mul_mv(R, v), cross(p, wp)), wp


@jit
def force_to_parent(R, p, f, n):
    """A force (f, n) in child coordinates, seen in the parent frame."""
    fp = mul_mv(R, f)
    return fp, add(mul_mv(R, n), cross(p, fp))


@jit
def pose_in_world(poses, parent, R, p):
    """The world pose of a body placed at (R, p) in its parent, whose world pose is stored as
    poses[parent, 0:9] (R, row-major) and poses[parent, 9:12] (p)."""
    Rp, pp = mat3(poses[parent], 0), vec3(poses[parent], 9)
    return mul_mm(Rp, R), add(pp, mul_mv(Rp, p))


@jit
def world_axis(mf, mi, i, c, R, p):
    """Column c of body i's motion subspace in world coordinates (at the world origin), body i at (R, p)."""
    sv, sw = dof_axis(mf, mi, i, c)
    return motion_to_parent(R, p, sv, sw)


@jit_inline
def store_world_axes(mf, mi, i, R, p, wd, o):
    """wd[d, o:o+6] = world_axis of each DoF d of body i, body i at (R, p): [linear (3), angular (3)]."""
    d0, d1 = dofs_of(mi, i)
    for d in range(d0, d1):
        sv, sw = world_axis(mf, mi, i, d - d0, R, p)
        store3(wd[d], o, sv)
        store3(wd[d], o + 3, sw)


@jit
def cross_motion(v, w, u, x):
    """(v, w) x (u, x) for motions."""
    return add(cross(w, u), cross(v, x)), cross(w, x)


@jit
def cross_force(v, w, f, n):
    """(v, w) x* (f, n) for a motion acting on a force."""
    return cross(w, f), add(cross(w, n), cross(v, f))


@jit_inline
def inertia_times(a, o, v, w):
    """Spatial inertia with standard parameters a[o:o+10] times motion (v, w)."""
    m, h = a[o], (a[o + 1], a[o + 2], a[o + 3])
    Iw = (
        a[o + 4] * w[0] + a[o + 5] * w[1] + a[o + 7] * w[2],
        a[o + 5] * w[0] + a[o + 6] * w[1] + a[o + 8] * w[2],
        a[o + 7] * w[0] + a[o + 8] * w[1] + a[o + 9] * w[2],
    )
    return sub(scale(v, m), cross(h, w)), add(Iw, cross(h, v))


@jit_signature(types.UniTuple(F8, 10)(ARRAY, I8, MAT3, VEC3))
def transform_inertia_to_parent(a, o, R, p):
    """Standard parameters a[o:o+10] of a body in child coordinates, expressed in the parent
    frame parent_T_child = (R, p): the 10-tuple [m, h, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]."""
    m = a[o]
    h = mul_mv(R, (a[o + 1], a[o + 2], a[o + 3]))
    I = (a[o + 4], a[o + 5], a[o + 7], a[o + 5], a[o + 6], a[o + 8], a[o + 7], a[o + 8], a[o + 9])
    RI = mul_mm(R, I)
    # R I R^T
    J = (
        RI[0] * R[0] + RI[1] * R[1] + RI[2] * R[2], RI[0] * R[3] + RI[1] * R[4] + RI[2] * R[5],
        RI[3] * R[3] + RI[4] * R[4] + RI[5] * R[5], RI[0] * R[6] + RI[1] * R[7] + RI[2] * R[8],
        RI[3] * R[6] + RI[4] * R[7] + RI[5] * R[8], RI[6] * R[6] + RI[7] * R[7] + RI[8] * R[8],
    )  # xx, xy, yy, xz, yz, zz
    # - [h]x[p]x - [p]x[h]x - m [p]x^2, with [a]x[b]x = b a^T - (a.b) 1
    hp = dot(h, p)
    pp = dot(p, p)
    xx = J[0] - 2.0 * (p[0] * h[0] - hp) - m * (p[0] * p[0] - pp)
    yy = J[2] - 2.0 * (p[1] * h[1] - hp) - m * (p[1] * p[1] - pp)
    zz = J[5] - 2.0 * (p[2] * h[2] - hp) - m * (p[2] * p[2] - pp)
    xy = J[1] - (p[0] * h[1] + h[0] * p[1]) - m * p[0] * p[1]
    xz = J[3] - (p[0] * h[2] + h[0] * p[2]) - m * p[0] * p[2]
    yz = J[4] - (p[1] * h[2] + h[1] * p[2]) - m * p[1] * p[2]
    return (m, h[0] + m * p[0], h[1] + m * p[1], h[2] + m * p[2], xx, xy, yy, xz, yz, zz)
