"""Exact Hamiltonian Monte Carlo for a Gaussian restricted to physically consistent bodies.

In whitened coordinates z (x = mu + F z, z ~ N(0, I) before the restriction) each body b's
pseudo-inertia is affine in z, J_b(z) = J0_b + G_b z, and the target is N(0, I) on the convex set
{z : J_b(z) > 0 for every b, h0 + H z > 0} (the linear constraints: friction coefficients that
must stay positive). The Hamiltonian z.z / 2 + v.v / 2 moves z on an ellipse,
z(t) = z cos t + v sin t, so a trajectory is exact (Pakman and Paninski 2014, "Exact Hamiltonian
Monte Carlo for truncated multivariate Gaussians"): it runs for a time T (pi / 2, which alone
would make an independent draw of the untruncated Gaussian) and reflects its velocity off the
boundary of the set where it meets it. Every trajectory keeps its energy, so none is rejected;
the velocity is drawn afresh before each.

The meeting time with body b's boundary is the first root of det J_b(z(t)). With s = tan(t / 2),
(1 + s^2) J_b(t) = K + D s + M s^2 (K = J0 + G z, D = 2 G v, M = J0 - G z), so the root is the
first positive root of a real polynomial of degree 8 in s, isolated by subdividing its Bernstein
form (Descartes' rule of signs) and refined by bisection. A linear constraint's meeting time is
in closed form. At a body's boundary the normal is the gradient of the vanishing eigenvalue,
u^T (dJ / dz) u with u the null vector of J (a column of adj J). Between reflections G z, G v, H z
and H v are rotated with z and v, and a reflection updates G v and H v through G G^T, H G^T and
H H^T, so a bounce costs the seven polynomials and no product with G.

Few compiled functions, on purpose: numba compiles each one and then again inside its callers,
so a helper per formula cost more compile time (13.5 s cold, against 9 s as written here).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

MAX_BOUNCES = 100_000  # per trajectory: beyond, the trajectory is abandoned (counted, the chain stays put)
_DEPTH = 64  # Bernstein subdivisions: intervals down to 2^-64 of the trajectory's remaining time
# the column pairs (c0, c1) of rows 0, 1, their complements (c2, c3) in rows 2, 3, and the sign
_PAIRS = np.array([[0, 1, 2, 3], [0, 2, 1, 3], [0, 3, 1, 2], [1, 2, 0, 3], [1, 3, 0, 2], [2, 3, 0, 1]])
_SIGNS = np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0])
_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(**_JIT)
def _det_polynomial(e, q, top, bottom, prod):
    """q (9,): the coefficients (lowest first) of det E(s) for the 4 x 4 matrix of quadratics
    e (4, 4, 3), by Laplace expansion along the 2 x 2 minors of rows 0, 1 and of rows 2, 3.
    Work arrays top, bottom (5,), prod (9,)."""
    for k in range(9):
        q[k] = 0.0
    for pair in range(6):
        for out, r0, r1, k0, k1 in ((top, 0, 1, _PAIRS[pair, 0], _PAIRS[pair, 1]),
                                    (bottom, 2, 3, _PAIRS[pair, 2], _PAIRS[pair, 3])):
            a, b, c, d = e[r0, k0], e[r1, k1], e[r0, k1], e[r1, k0]  # the minor a b - c d of quadratics
            out[0] = a[0] * b[0] - c[0] * d[0]
            out[1] = (a[0] * b[1] + a[1] * b[0]) - (c[0] * d[1] + c[1] * d[0])
            out[2] = (a[0] * b[2] + a[1] * b[1] + a[2] * b[0]) - (c[0] * d[2] + c[1] * d[1] + c[2] * d[0])
            out[3] = (a[1] * b[2] + a[2] * b[1]) - (c[1] * d[2] + c[2] * d[1])
            out[4] = a[2] * b[2] - c[2] * d[2]
        for k in range(9):
            prod[k] = 0.0
        for i in range(5):
            for j in range(5):
                prod[i + j] += top[i] * bottom[j]
        for k in range(9):
            q[k] += _SIGNS[pair] * prod[k]


@njit(**_JIT)
def first_root(a, n, h, stack_lo, stack_hi, stack_b, c, left, right):
    """The smallest root in (0, h] of the polynomial a[:n] (lowest coefficient first, a[0] > 0), or
    -1.0 when it has none there. Work arrays: stack_lo, stack_hi (_DEPTH + 2,), stack_b
    (_DEPTH + 2, 9), c, left, right (9,)."""
    deg = n - 1
    for j in range(n):  # Bernstein coefficients on [0, h]: b_j = sum_{i <= j} C(j, i) / C(deg, i) a_i h^i
        acc, cji, cdi, hi = 0.0, 1.0, 1.0, 1.0
        for i in range(j + 1):
            acc += cji / cdi * a[i] * hi
            cji = cji * (j - i) / (i + 1)
            cdi = cdi * (deg - i) / (i + 1)
            hi *= h
        stack_b[0, j] = acc
    top = 0
    stack_lo[0], stack_hi[0] = 0.0, 1.0
    while top >= 0:
        lo, hi = stack_lo[top], stack_hi[top]
        for k in range(n):
            c[k] = stack_b[top, k]
        top -= 1
        changes = 0
        for k in range(1, n):
            if (c[k] > 0.0) != (c[k - 1] > 0.0):
                changes += 1
        if changes == 0:
            if c[0] <= 0.0:  # not positive anywhere here (and positive just before): the root is lo
                return lo * h
            continue
        if changes == 1 or hi - lo < 1e-15 or top + 2 >= stack_lo.shape[0]:
            x0, x1 = lo * h, hi * h
            y = 0.0
            for k in range(n - 1, -1, -1):  # Horner: a(x1)
                y = y * x1 + a[k]
            if y > 0.0:  # no crossing (a touch, or rounding)
                continue
            for _ in range(200):  # bisection: a(x0) > 0 >= a(x1)
                xm = 0.5 * (x0 + x1)
                if xm <= x0 or xm >= x1:
                    break
                y = 0.0
                for k in range(n - 1, -1, -1):
                    y = y * xm + a[k]
                if y > 0.0:
                    x0 = xm
                else:
                    x1 = xm
            return x1
        for r in range(n):  # de Casteljau at the midpoint: left and right halves' coefficients
            left[r] = c[0]
            right[n - 1 - r] = c[n - 1 - r]
            for k in range(n - 1 - r):
                c[k] = 0.5 * (c[k] + c[k + 1])
        mid = 0.5 * (lo + hi)
        top += 1
        stack_lo[top], stack_hi[top] = mid, hi
        for k in range(n):
            stack_b[top, k] = right[k]
        top += 1
        stack_lo[top], stack_hi[top] = lo, mid
        for k in range(n):
            stack_b[top, k] = left[k]
    return -1.0


@njit(**_JIT)
def _null_vector(J, u, adj):
    """u: the unit null vector of a (nearly) singular 4 x 4 J of rank 3, the largest column of its
    adjugate (then a multiple of u u^T), by the 2 x 2 minors of its top and bottom rows; False if J
    has a smaller rank. Work array adj (4, 4)."""
    a00, a01, a02, a03 = J[0, 0], J[0, 1], J[0, 2], J[0, 3]
    a10, a11, a12, a13 = J[1, 0], J[1, 1], J[1, 2], J[1, 3]
    a20, a21, a22, a23 = J[2, 0], J[2, 1], J[2, 2], J[2, 3]
    a30, a31, a32, a33 = J[3, 0], J[3, 1], J[3, 2], J[3, 3]
    s0, s1, s2 = a00 * a11 - a10 * a01, a00 * a12 - a10 * a02, a00 * a13 - a10 * a03
    s3, s4, s5 = a01 * a12 - a11 * a02, a01 * a13 - a11 * a03, a02 * a13 - a12 * a03
    c0, c1, c2 = a20 * a31 - a30 * a21, a20 * a32 - a30 * a22, a20 * a33 - a30 * a23
    c3, c4, c5 = a21 * a32 - a31 * a22, a21 * a33 - a31 * a23, a22 * a33 - a32 * a23
    adj[0, 0], adj[0, 1] = a11 * c5 - a12 * c4 + a13 * c3, -a01 * c5 + a02 * c4 - a03 * c3
    adj[0, 2], adj[0, 3] = a31 * s5 - a32 * s4 + a33 * s3, -a21 * s5 + a22 * s4 - a23 * s3
    adj[1, 0], adj[1, 1] = -a10 * c5 + a12 * c2 - a13 * c1, a00 * c5 - a02 * c2 + a03 * c1
    adj[1, 2], adj[1, 3] = -a30 * s5 + a32 * s2 - a33 * s1, a20 * s5 - a22 * s2 + a23 * s1
    adj[2, 0], adj[2, 1] = a10 * c4 - a11 * c2 + a13 * c0, -a00 * c4 + a01 * c2 - a03 * c0
    adj[2, 2], adj[2, 3] = a30 * s4 - a31 * s2 + a33 * s0, -a20 * s4 + a21 * s2 - a23 * s0
    adj[3, 0], adj[3, 1] = -a10 * c3 + a11 * c1 - a12 * c0, a00 * c3 - a01 * c1 + a02 * c0
    adj[3, 2], adj[3, 3] = -a30 * s3 + a31 * s1 - a32 * s0, a20 * s3 - a21 * s1 + a22 * s0
    best, col = -1.0, 0
    for k in range(4):
        norm = adj[0, k] ** 2 + adj[1, k] ** 2 + adj[2, k] ** 2 + adj[3, k] ** 2
        if norm > best:
            best, col = norm, k
    if not best > 0.0:
        return False
    norm = math.sqrt(best)
    for i in range(4):
        u[i] = adj[i, col] / norm
    return True


@njit(**_JIT)
def _matvec(A, x):
    out = np.zeros(A.shape[0])
    for i in range(A.shape[0]):
        acc = 0.0
        for k in range(A.shape[1]):
            acc += A[i, k] * x[k]
        out[i] = acc
    return out


@njit(**_JIT)
def inside(J0, G, h0, H, z):
    """z is strictly inside: every J_b(z) = J0_b + G_b z positive definite (a Cholesky factorisation
    exists) and every h0 + H z positive."""
    Jz = _matvec(G, z)
    A = np.empty((4, 4))
    for b in range(J0.shape[0]):
        for i in range(4):
            for j in range(4):
                A[i, j] = J0[b, i, j] + Jz[16 * b + 4 * i + j]
        for j in range(4):
            s = A[j, j]
            for k in range(j):
                s -= A[j, k] * A[j, k]
            if not s > 0.0:
                return False
            d = math.sqrt(s)
            A[j, j] = d
            for i in range(j + 1, 4):
                s2 = A[i, j]
                for k in range(j):
                    s2 -= A[i, k] * A[j, k]
                A[i, j] = s2 / d
    y = _matvec(H, z)
    for r in range(h0.shape[0]):  # noqa: SIM110  (compiled: a loop)
        if not h0[r] + y[r] > 0.0:
            return False
    return True


@njit(**_JIT)
def _meeting(J0, a, c, h, last, work):
    """(s, body): the first body boundary the trajectory meets within s <= h (body -1: none), or
    (nan, -1) when it is not strictly inside a body (other than `last`, whose boundary it is on).
    work: the arrays of chain."""
    e, q, top, bottom, prod, stack_lo, stack_hi, stack_b, c9, l9, r9 = work
    best, body = np.inf, -1
    for b in range(J0.shape[0]):
        for i in range(4):
            for j in range(4):
                r = 16 * b + 4 * i + j
                e[i, j, 0] = J0[b, i, j] + a[r]
                e[i, j, 1] = 2.0 * c[r]
                e[i, j, 2] = J0[b, i, j] - a[r]
        _det_polynomial(e, q, top, bottom, prod)
        n = 9
        if b == last:  # on this body's boundary: divide out the root at s = 0
            for k in range(8):
                q[k] = q[k + 1]
            n = 8
        if not q[0] > 0.0:  # not inside (or not moving inwards from the boundary)
            return np.nan, -1
        s = first_root(q, n, h if h < best else best, stack_lo, stack_hi, stack_b, c9, l9, r9)
        if s > 0.0 and s < best:
            best, body = s, b
    return best, body


@njit(**_JIT)
def _linear_meeting(h0, y, d, left, last):
    """(t, row): the first time t in (0, left] at which some h0 + y cos t + d sin t reaches 0 (row -1:
    none); row `last` is on its plane at t = 0, and its other root counts."""
    best, row = np.inf, -1
    for r in range(h0.shape[0]):
        R = math.hypot(y[r], d[r])
        if R == 0.0 or -h0[r] / R < -1.0 or -h0[r] / R > 1.0:
            continue
        phi, base = math.atan2(d[r], y[r]), math.acos(-h0[r] / R)
        t1, t2 = (phi + base) % (2.0 * math.pi), (phi - base) % (2.0 * math.pi)
        if r == last:  # drop the root at 0 (or 2 pi, by rounding) that the trajectory starts from
            t1 = t2 if min(t1, 2.0 * math.pi - t1) < min(t2, 2.0 * math.pi - t2) else t1
            t2 = t1
        for t in (t1, t2):
            if 0.0 < t <= left and t < best:
                best, row = t, r
    return best, row


@njit(**_JIT)
def _reflect(J0, G, gram, H, HG, HH, body, row, a, c, d, v, Jb, u, w, adj):
    """Reflect v (with c = G v and d = H v) off `body`'s boundary (where the trajectory is, a = G z)
    or, with body -1, off linear constraint `row`'s plane; False when a body's normal is not found."""
    if body < 0:  # the normal is H[row]
        alpha = 2.0 * d[row] / HH[row, row]
        for k in range(v.shape[0]):
            v[k] -= alpha * H[row, k]
        for k in range(c.shape[0]):
            c[k] -= alpha * HG[row, k]
        for k in range(d.shape[0]):
            d[k] -= alpha * HH[k, row]
        return True
    for i in range(4):
        for j in range(4):
            Jb[i, j] = J0[body, i, j] + a[16 * body + 4 * i + j]
    if not _null_vector(Jb, u, adj):
        return False
    for i in range(4):
        for j in range(4):
            w[4 * i + j] = u[i] * u[j]
    # the normal g = G_b^T w; v.g = (G_b v).w, g.g = w^T (G G^T)_bb w; v -= 2 (v.g) / (g.g) g
    vg, gg = 0.0, 0.0
    for i in range(16):
        vg += c[16 * body + i] * w[i]
        for j in range(16):
            gg += w[i] * gram[16 * body + i, 16 * body + j] * w[j]
    if not gg > 0.0:
        return False
    alpha = 2.0 * vg / gg
    for k in range(v.shape[0]):
        gk = 0.0
        for i in range(16):
            gk += G[16 * body + i, k] * w[i]
        v[k] -= alpha * gk
    for k in range(c.shape[0]):
        gk = 0.0
        for i in range(16):
            gk += gram[k, 16 * body + i] * w[i]
        c[k] -= alpha * gk
    for k in range(d.shape[0]):
        gk = 0.0
        for i in range(16):
            gk += HG[k, 16 * body + i] * w[i]
        d[k] -= alpha * gk
    return True


@njit(**_JIT)
def chain(z, velocities, T, G, gram, J0, H, h0, HG, HH, stats):
    """Run one trajectory of time T per row of `velocities` (n, p) from z (p,), inside; z is updated in
    place and returned. Bodies: G (16 nb, p), the rows of the pseudo-inertias' entries (body b's J
    at rows 16 b + 4 i + j), gram = G G^T, J0 (nb, 4, 4). Linear constraints h0 + H z > 0: H (m, p),
    h0 (m,), HG = H G^T, HH = H H^T (m = 0 for none). stats (3,) int64 += [reflections,
    trajectories abandoned (the chain stays where it was: numerical trouble, or MAX_BOUNCES),
    trajectories]."""
    p = z.shape[0]
    start = np.empty(p)
    work = (np.empty((4, 4, 3)), np.empty(9), np.empty(5), np.empty(5), np.empty(9), np.empty(_DEPTH + 2),
            np.empty(_DEPTH + 2), np.empty((_DEPTH + 2, 9)), np.empty(9), np.empty(9), np.empty(9))
    Jb, u, w, adj = np.empty((4, 4)), np.empty(4), np.empty(16), np.empty((4, 4))
    for it in range(velocities.shape[0]):
        start[:] = z
        v = velocities[it].copy()
        a, c = _matvec(G, z), _matvec(G, v)  # G z, G v, H z and H v, moved with z and v
        y, d = _matvec(H, z), _matvec(H, v)
        left, last, last_row, ok, bounces = T, -1, -1, True, 0
        while True:
            s, body = _meeting(J0, a, c, math.tan(0.5 * left), last, work)
            if s != s:
                ok = False
                break
            t = left if body < 0 else 2.0 * math.atan(s)
            t_row, row = _linear_meeting(h0, y, d, t, last_row)
            if row >= 0:
                t, body = t_row, -1
            cs, sn = math.cos(t), math.sin(t)  # the flow for a time t: (x, y) <- (x cos t + y sin t, y cos t - x sin t)
            for k in range(p):
                z[k], v[k] = z[k] * cs + v[k] * sn, v[k] * cs - z[k] * sn
            if body < 0 and row < 0:
                break
            for k in range(a.shape[0]):
                a[k], c[k] = a[k] * cs + c[k] * sn, c[k] * cs - a[k] * sn
            for k in range(y.shape[0]):
                y[k], d[k] = y[k] * cs + d[k] * sn, d[k] * cs - y[k] * sn
            left -= t
            ok = _reflect(J0, G, gram, H, HG, HH, body, row, a, c, d, v, Jb, u, w, adj)
            last, last_row = body, row
            bounces += 1
            if not ok or bounces > MAX_BOUNCES:
                ok = False
                break
        stats[0] += bounces
        stats[2] += 1
        if not ok or not inside(J0, G, h0, H, z):
            z[:] = start
            stats[1] += 1
    return z
