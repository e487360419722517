"""Solvers "pgs" and "lcp": rigid contact with a polyhedral friction cone (Stewart & Trinkle 1996).

The round Coulomb cone ||lambda_t|| <= mu lambda_n is replaced by the pyramid of k edges
d_j = cos(2 pi j / k) t1 + sin(2 pi j / k) t2 (j = 0 .. k-1, the contact frame's tangents):
lambda_t = D beta with beta >= 0 (k edge impulses), sum(beta) <= mu lambda_n, i.e. lambda_t lies in
the regular k-gon of circumradius mu lambda_n inscribed in the round cone's section. At every
contact, with the local velocity U = J u + (b, 0, 0) (see robodyn.contact.rigid):

    U_n                    >= 0  _|_  lambda_n >= 0     (Signorini on the linearised gap)
    D^T U_t + gamma 1      >= 0  _|_  beta     >= 0     (friction along the edges that oppose the slip)
    mu lambda_n - 1^T beta >= 0  _|_  gamma    >= 0     (maximum dissipation: gamma = max_j -d_j . U_t)

and u = u_free + M^-1 sum_c J_c^T lambda_c: a linear complementarity problem in z = [lambda_n, beta,
gamma] per contact, w = A z + q (its matrix is copositive; Anitescu & Potra 1997 show it is solvable
and that Lemke's method processes it). Friction is exact (|lambda_t| = mu lambda_n, against the
slip) when a contact slides along an edge d_j; between two edges it is biased: the friction then sits
on a vertex up to pi / k away from the slip direction, or on a face with magnitude down to
mu lambda_n cos(pi / k) (so with k edges an oblique slide decelerates between mu g cos(pi / k) and
mu g; the slip drifts towards the faces' normals, which are the polygon's stable sliding directions).

"pgs": projected Gauss-Seidel over contacts, each contact's own polyhedral problem solved exactly
(local_polyhedral: take-off, stick inside the polygon, slide on one of its k faces or at one of its
k vertices; every candidate is a 1-3 unknown linear solve checked against the conditions above),
warm-started from last step's impulses projected onto the polygon. "lcp": the whole LCP (n (k + 2)
unknowns for n contacts, the Delassus blocks G_cc' = J_c M^-1 J_c'^T of contacts sharing a tree)
solved by Lemke's complementary pivoting with Harris' two-pass ratio test (robust on the degenerate
problems of redundant contacts in floating point); the warm start is kept when it already satisfies the
tolerance. Lemke's method refuses problems of more than LEMKE_MAX unknowns, and can end on a
secondary ray (numerically degenerate problems: it is then run once more on A + eps I, eps =
1e-9 W_nn on the impulse rows, which makes the impulses' block positive definite; PGS finishes
from that answer to the tolerance) or at its pivot limit: the step is then solved by PGS and its
status column R_STATUS says so (a LemkeWarning after the run names the steps).

Convergence measure, R_NCP (m/s), of both: the LCP's natural residual, zero exactly when the
polyhedral law holds, per contact the largest of |min(W_nn lambda_n, U_n)|, |min(W_nn beta_j,
d_j . U_t + gamma)| and |min(gamma, W_nn (mu lambda_n - 1^T beta))| with beta the decomposition of
lambda_t on the two edges bounding its direction (the least 1^T beta) and gamma = max(0, max_j
-d_j . U_t). The other residual columns are robodyn.contact.coulomb's for the round cone, so they
measure the polygon's approximation of it: the cone violation is 0 (the polygon is inscribed), the
sliding-direction error is the angle between the friction and the slip (0 along an edge).
"""

from __future__ import annotations

import math

import numpy as np

from ..kernels.spatial import jit, jit_general
from .coulomb import NRES as _NRES_EXACT
from .coulomb import R_ITER, R_NCP, residuals, stick_impulse
from .trees import local_velocity, tree_axpy, velocity_from_impulses

#: the residual record's column after robodyn.contact.coulomb's: how the step was solved
R_STATUS = _NRES_EXACT
#: R_STATUS values: solved by the selected method; Lemke ended on a secondary ray, or at its pivot
#: limit, or the problem had more than LEMKE_MAX unknowns (each: the step was solved by PGS instead)
SOLVED, LEMKE_RAY, LEMKE_PIVOTS, LEMKE_TOO_LARGE = 0, 1, 2, 3
#: most unknowns n (k + 2) that Lemke's method takes (its dense tableau: LEMKE_MAX x (2 LEMKE_MAX + 2))
LEMKE_MAX = 240


def lcp_work(cap: int, edges: int, lemke: bool):
    """(edge table (k, 4): d_j, face normal m_j; Lemke's tableau; its basis; a copy of the warm start)."""
    k = int(edges)
    table = np.zeros((k, 4))
    for j in range(k):
        a, b = 2 * np.pi * j / k, 2 * np.pi * (j + 0.5) / k
        table[j] = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    m = min(cap * (k + 2), LEMKE_MAX) if lemke else 1
    return table, np.zeros((m, 2 * m + 2)), np.zeros(m, dtype=np.int64), np.zeros((max(cap, 1), 3))


# ---------------------------------------------------------------- the polygon
@jit
def polygon_project(ln, l1, l2, mu, table):
    """(lambda_n, lambda_t) with lambda_n >= 0 and lambda_t projected onto the k-gon of radius mu lambda_n."""
    k = table.shape[0]
    if ln <= 0.0 or mu <= 0.0:
        return max(ln, 0.0), 0.0, 0.0
    R = mu * ln
    nt = math.sqrt(l1 * l1 + l2 * l2)
    if nt == 0.0:
        return ln, 0.0, 0.0
    phi = math.atan2(l2, l1)
    if phi < 0.0:
        phi += 2.0 * math.pi
    j = int(phi / (2.0 * math.pi / k)) % k
    mx, my = table[j, 2], table[j, 3]
    apothem, half = R * math.cos(math.pi / k), R * math.sin(math.pi / k)
    s = mx * l1 + my * l2
    if s <= apothem:
        return ln, l1, l2
    tau = -my * l1 + mx * l2
    tau = min(max(tau, -half), half)
    return ln, apothem * mx - tau * my, apothem * my + tau * mx


@jit
def sector_split(l1, l2, table):
    """(j, beta_j, beta_j+1): lambda_t on the two edges bounding its direction (the least sum of beta)."""
    k = table.shape[0]
    if l1 == 0.0 and l2 == 0.0:
        return 0, 0.0, 0.0
    phi = math.atan2(l2, l1)
    if phi < 0.0:
        phi += 2.0 * math.pi
    j = int(phi / (2.0 * math.pi / k)) % k
    j1 = (j + 1) % k
    ax, ay, bx, by = table[j, 0], table[j, 1], table[j1, 0], table[j1, 1]
    det = ax * by - ay * bx
    return j, max((l1 * by - l2 * bx) / det, 0.0), max((ax * l2 - ay * l1) / det, 0.0)


@jit
def contact_lcp_residual(wnn, ln, l1, l2, U0, U1, U2, mu, table):
    """The natural residual (m/s) of one contact's polyhedral law (see the module doc)."""
    k = table.shape[0]
    res = abs(min(wnn * ln, U0))
    gamma = 0.0
    for i in range(k):
        gamma = max(gamma, -(table[i, 0] * U1 + table[i, 1] * U2))
    j, bj, bj1 = sector_split(l1, l2, table)
    j1 = (j + 1) % k
    res = max(res, abs(min(wnn * bj, table[j, 0] * U1 + table[j, 1] * U2 + gamma)))
    res = max(res, abs(min(wnn * bj1, table[j1, 0] * U1 + table[j1, 1] * U2 + gamma)))
    return max(res, abs(min(gamma, wnn * (mu * ln - bj - bj1))))


@jit
def lcp_residual(n, J, W, lam, bias, mu, ctree, trees, u, table):
    """The step's largest polyhedral LCP residual (m/s)."""
    worst = 0.0
    for c in range(n):
        U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
        worst = max(worst, contact_lcp_residual(W[c, 0], lam[c, 0], lam[c, 1], lam[c, 2], U[0], U[1], U[2], mu[c],
                                                table))
    return worst


# ---------------------------------------------------------------- one contact, exactly
@jit
def wmul(w, x0, x1, x2):
    """W x for the symmetric 3x3 W held as (nn, n1, n2, 11, 12, 22)."""
    return (w[0] * x0 + w[1] * x1 + w[2] * x2, w[1] * x0 + w[3] * x1 + w[4] * x2,
            w[2] * x0 + w[4] * x1 + w[5] * x2)


@jit
def local_polyhedral(w, rn, r1, r2, mu, table):
    """Exact solution (lambda_n, lambda_1, lambda_2) of one contact's polyhedral law with
    U = W lambda + r: take-off, stick, or slide on a face or at a vertex of the k-gon; the first
    candidate that meets every condition (to rounding), else the one that violates them least."""
    if rn >= 0.0:
        return 0.0, 0.0, 0.0
    if mu <= 0.0:
        return -rn / w[0], 0.0, 0.0
    k = table.shape[0]
    ck, sk = math.cos(math.pi / k), math.sin(math.pi / k)
    scale = abs(rn) + math.sqrt(r1 * r1 + r2 * r2)
    eps = 1e-13 * scale
    # stick: W lambda = -r
    s0, s1, s2 = stick_impulse(w[0], w[1], w[2], w[3], w[4], w[5], rn, r1, r2)
    out = 0.0
    for j in range(k):
        out = max(out, table[j, 2] * s1 + table[j, 3] * s2)
    if s0 >= 0.0 and out <= mu * s0 * ck * (1.0 + 1e-13):
        return s0, s1, s2
    best0, best1, best2, worst = s0, s1, s2, max(-s0, out - mu * s0 * ck) * w[0]
    # slide: candidates in order of distance from the stick impulse's direction
    phi = math.atan2(s2, s1)
    if phi < 0.0:
        phi += 2.0 * math.pi
    j0 = int(phi / (2.0 * math.pi / k)) % k
    for step in range(k):
        for side in range(2):
            if side == 1 and (step == 0 or 2 * step == k):
                continue
            j = (j0 + step) % k if side == 0 else (j0 - step) % k
            j1 = (j + 1) % k
            dx, dy, mx, my = table[j, 0], table[j, 1], table[j, 2], table[j, 3]
            # face j (between edges j and j+1): lambda = ln (1, mu ck m) + tau (0, t), t = m rotated +90 deg
            tx, ty = -my, mx
            a = wmul(w, 1.0, mu * ck * mx, mu * ck * my)
            b = wmul(w, 0.0, tx, ty)
            a11, a12 = a[0], b[0]
            a21, a22 = tx * a[1] + ty * a[2], tx * b[1] + ty * b[2]
            det = a11 * a22 - a12 * a21
            if det != 0.0:
                ln = (-rn * a22 + (tx * r1 + ty * r2) * a12) / det
                tau = (-(tx * r1 + ty * r2) * a11 + rn * a21) / det
                u1 = ln * a[1] + tau * b[1] + r1
                u2 = ln * a[2] + tau * b[2] + r2
                sl = -(mx * u1 + my * u2)
                viol = max(-ln * w[0], (abs(tau) - mu * ln * sk) * w[0], -sl, 0.0)
                l1, l2 = ln * mu * ck * mx + tau * tx, ln * mu * ck * my + tau * ty
                if viol <= eps:
                    return ln, l1, l2
                if viol < worst:
                    best0, best1, best2, worst = ln, l1, l2, viol
            # vertex j: lambda = ln (1, mu d_j)
            a = wmul(w, 1.0, mu * dx, mu * dy)
            if a[0] > 0.0:
                ln = -rn / a[0]
                u1, u2 = ln * a[1] + r1, ln * a[2] + r2
                jm = (j - 1) % k
                # -U_t in the normal cone of the vertex: d_j maximises -U_t . d over the neighbours
                e1 = -(u1 * (dx - table[j1, 0]) + u2 * (dy - table[j1, 1]))
                e2 = -(u1 * (dx - table[jm, 0]) + u2 * (dy - table[jm, 1]))
                viol = max(-e1, -e2, 0.0)
                if viol <= eps:
                    return ln, mu * ln * dx, mu * ln * dy
                if viol < worst:
                    best0, best1, best2, worst = ln, mu * ln * dx, mu * ln * dy, viol
    return best0, best1, best2


@jit
def pgs_sweep(n, J, Y, W, lam, bias, mu, ctree, trees, u, table):
    """One projected Gauss-Seidel sweep with exact local polyhedral solves; the largest W_nn |d lambda| (m/s)."""
    change = 0.0
    for c in range(n):
        t0, t1 = ctree[c, 0], ctree[c, 1]
        U = local_velocity(c, J, u, bias, trees, t0, t1)
        w = W[c]
        l0, l1, l2 = lam[c, 0], lam[c, 1], lam[c, 2]
        r = wmul(w, l0, l1, l2)
        m0, m1, m2 = local_polyhedral(w, U[0] - r[0], U[1] - r[1], U[2] - r[2], mu[c], table)
        d0, d1, d2 = m0 - l0, m1 - l1, m2 - l2
        if d0 != 0.0 or d1 != 0.0 or d2 != 0.0:
            tree_axpy(d0, Y[c, 0], u, trees, t0, t1)
            tree_axpy(d1, Y[c, 1], u, trees, t0, t1)
            tree_axpy(d2, Y[c, 2], u, trees, t0, t1)
            lam[c, 0], lam[c, 1], lam[c, 2] = m0, m1, m2
            change = max(change, w[0] * math.sqrt(d0 * d0 + d1 * d1 + d2 * d2))
    return change


@jit
def pgs(n, J, Y, W, lam, bias, mu, ctree, trees, ufree, u, tol, maxit, table):
    """Sweeps from lam until the LCP residual is <= tol or maxit sweeps; (residual, sweeps)."""
    velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
    r = lcp_residual(n, J, W, lam, bias, mu, ctree, trees, u, table)
    it = 0
    while r > tol and it < maxit:
        change = pgs_sweep(n, J, Y, W, lam, bias, mu, ctree, trees, u, table)
        it += 1
        if change <= tol or it == maxit or it % 8 == 0:
            velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)  # no drift of the running sum
            r = lcp_residual(n, J, W, lam, bias, mu, ctree, trees, u, table)
    return r, it


# ---------------------------------------------------------------- the whole LCP, by Lemke
@jit
def shared_dot(a, b, trees, c0, c1, d0, d1):
    """a . b over the trees shared by contacts with trees (c0, c1) and (d0, d1)."""
    s = 0.0
    for t in (c0, c1):
        if t >= 0 and (t == d0 or t == d1):
            for j in range(trees[t, 0], trees[t, 1]):
                s += a[j] * b[j]
    return s


@jit
def lcp_tableau(n, J, Y, W, bias, mu, ctree, trees, ufree, table, T):
    """T = [I, -A, -1, q] (m = n (k + 2) rows) of the polyhedral LCP w = A z + q, z per contact
    [lambda_n, beta (k), gamma / W_nn] (gamma scaled to the units of an impulse)."""
    k = table.shape[0]
    nz = k + 2
    m = n * nz
    z0, rhs = 2 * m, 2 * m + 1
    for i in range(m):
        for j in range(2 * m + 2):
            T[i, j] = 0.0
        T[i, i] = 1.0
        T[i, z0] = -1.0
    for c in range(n):
        c0, c1 = ctree[c, 0], ctree[c, 1]
        for d in range(n):
            d0, d1 = ctree[d, 0], ctree[d, 1]
            if not ((c0 >= 0 and (c0 == d0 or c0 == d1)) or (c1 >= 0 and (c1 == d0 or c1 == d1))):
                continue
            g00 = shared_dot(J[c, 0], Y[d, 0], trees, c0, c1, d0, d1)
            g01 = shared_dot(J[c, 0], Y[d, 1], trees, c0, c1, d0, d1)
            g02 = shared_dot(J[c, 0], Y[d, 2], trees, c0, c1, d0, d1)
            g10 = shared_dot(J[c, 1], Y[d, 0], trees, c0, c1, d0, d1)
            g11 = shared_dot(J[c, 1], Y[d, 1], trees, c0, c1, d0, d1)
            g12 = shared_dot(J[c, 1], Y[d, 2], trees, c0, c1, d0, d1)
            g20 = shared_dot(J[c, 2], Y[d, 0], trees, c0, c1, d0, d1)
            g21 = shared_dot(J[c, 2], Y[d, 1], trees, c0, c1, d0, d1)
            g22 = shared_dot(J[c, 2], Y[d, 2], trees, c0, c1, d0, d1)
            # rows of c: [n, d_j . t]; columns of d: [e_n, (0, d_i)]
            for a in range(k + 1):
                if a == 0:
                    ra0, ra1, ra2 = g00, g01, g02
                else:
                    x, y = table[a - 1, 0], table[a - 1, 1]
                    ra0, ra1, ra2 = x * g10 + y * g20, x * g11 + y * g21, x * g12 + y * g22
                row = c * nz + a
                T[row, m + d * nz] = -ra0
                for i in range(k):
                    T[row, m + d * nz + 1 + i] = -(ra1 * table[i, 0] + ra2 * table[i, 1])
    for c in range(n):
        s = W[c, 0]
        base = c * nz
        for a in range(1, k + 1):
            T[base + a, m + base + k + 1] = -s
            T[base + k + 1, m + base + a] = s
        T[base + k + 1, m + base] = -s * mu[c]
        c0, c1 = ctree[c, 0], ctree[c, 1]
        vn, v1, v2 = 0.0, 0.0, 0.0
        for t in (c0, c1):
            if t >= 0:
                for j in range(trees[t, 0], trees[t, 1]):
                    vn += J[c, 0, j] * ufree[j]
                    v1 += J[c, 1, j] * ufree[j]
                    v2 += J[c, 2, j] * ufree[j]
        T[base, rhs] = vn + bias[c, 0]
        for a in range(1, k + 1):
            T[base + a, rhs] = table[a - 1, 0] * v1 + table[a - 1, 1] * v2
        T[base + k + 1, rhs] = 0.0
    return m


@jit_general  # r is sometimes the constant -1
def pivot(T, m, r, e):
    width = 2 * m + 2
    p = T[r, e]
    for j in range(width):
        T[r, j] /= p
    T[r, e] = 1.0
    for i in range(m):
        if i != r:
            f = T[i, e]
            if f != 0.0:
                for j in range(width):
                    T[i, j] -= f * T[r, j]
                T[i, e] = 0.0


@jit
def lemke(T, m, basis, max_pivots):
    """Lemke's complementary pivoting on the tableau T = [I, -A, -d, q] (m rows; lcp_tableau gives
    the covering vector d = 1, any d > 0 will do) and Harris' two-pass ratio test (the degenerate problems of redundant
    contacts need it in floating point): the step is the least ratio with every basic variable
    allowed to go delta = 1e-11 max |q| negative, and among the rows within it the leaving one is
    z0's (which ends the run), else the one with the largest pivot. Returns (code, pivots): code 0
    solved (basis[i] >= m: z_(basis[i] - m) = max(T[i, -1], 0)), LEMKE_RAY (no row limits the
    entering variable: a secondary ray) or LEMKE_PIVOTS (max_pivots reached)."""
    z0, rhs = 2 * m, 2 * m + 1
    for i in range(m):
        basis[i] = i
    r, qmin, qbig = -1, 0.0, 0.0
    for i in range(m):
        qbig = max(qbig, abs(T[i, rhs]))
        if T[i, rhs] / -T[i, z0] < qmin:
            r, qmin = i, T[i, rhs] / -T[i, z0]
    if r < 0:
        return 0, 0
    delta = 1e-11 * qbig
    pivot(T, m, r, z0)
    leaving = basis[r]
    basis[r] = z0
    pivots = 1
    while pivots < max_pivots:
        e = leaving + m if leaving < m else leaving - m  # the complement of the variable that left
        big = 0.0
        for i in range(m):
            big = max(big, abs(T[i, e]))
        tol = 1e-12 * big
        theta = math.inf
        for i in range(m):
            a = T[i, e]
            if a > tol:
                theta = min(theta, (max(T[i, rhs], 0.0) + delta) / a)
        if theta == math.inf:
            return LEMKE_RAY, pivots
        r, best = -1, 0.0
        for i in range(m):
            a = T[i, e]
            if a > tol and max(T[i, rhs], 0.0) / a <= theta:
                if basis[i] == z0:
                    r = i
                    break
                if a > best:
                    r, best = i, a
        pivot(T, m, r, e)
        leaving = basis[r]
        basis[r] = e
        pivots += 1
        if leaving == z0:
            return 0, pivots
    return LEMKE_PIVOTS, pivots


@jit
def lemke_impulses(n, T, m, basis, table, lam):
    """lam (n, 3) from the solved tableau: lambda_n and lambda_t = D beta."""
    k = table.shape[0]
    nz = k + 2
    for c in range(n):
        lam[c, 0] = lam[c, 1] = lam[c, 2] = 0.0
    for i in range(m):
        v = basis[i] - m
        if 0 <= v < m:
            c, a = v // nz, v % nz
            x = max(T[i, 2 * m + 1], 0.0)
            if a == 0:
                lam[c, 0] = x
            elif a <= k:
                lam[c, 1] += x * table[a - 1, 0]
                lam[c, 2] += x * table[a - 1, 1]


# ---------------------------------------------------------------- the step
@jit
def solve_polyhedral(n, J, Y, W, lam, bias, mu, ctree, trees, ufree, u, h, tol, maxit, res, work, use_lemke):
    """Solver "lcp" (use_lemke) or "pgs" for one step; lam holds the warm start on entry and the
    impulses on exit, u the velocity after the step; res gets the coulomb residual columns with
    R_NCP the polyhedral LCP residual, R_ITER the sweeps (pgs) or pivots (lcp: of both attempts, plus
    the sweeps of PGS finishing from Lemke's answer; when PGS replaced Lemke, its sweeps) and R_STATUS."""
    table, T, basis, backup = work
    k = table.shape[0]
    for c in range(n):
        lam[c, 0], lam[c, 1], lam[c, 2] = polygon_project(lam[c, 0], lam[c, 1], lam[c, 2], mu[c], table)
    velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
    r = lcp_residual(n, J, W, lam, bias, mu, ctree, trees, u, table)
    it, status = 0, SOLVED
    run_pgs = not use_lemke
    if use_lemke and r > tol:
        m = n * (k + 2)
        if m > T.shape[0]:
            status, run_pgs = LEMKE_TOO_LARGE, True
        else:
            for c in range(n):
                for j in range(3):
                    backup[c, j] = lam[c, j]
            code, it = 0, 0
            for attempt in range(2):  # a ray in floating point: once more, regularised (see the module doc)
                lcp_tableau(n, J, Y, W, bias, mu, ctree, trees, ufree, table, T)
                if attempt == 1:
                    for c in range(n):
                        for a in range(k + 1):
                            i = c * (k + 2) + a
                            T[i, m + i] -= 1e-9 * W[c, 0]
                code, pivots = lemke(T, m, basis, 50 * m + 100)
                it += pivots
                if code == 0:
                    break
            if code == 0:
                lemke_impulses(n, T, m, basis, table, lam)
                velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
                r = lcp_residual(n, J, W, lam, bias, mu, ctree, trees, u, table)
                if r > tol:  # rounding in a long pivot sequence: PGS finishes from Lemke's answer
                    r, sweeps = pgs(n, J, Y, W, lam, bias, mu, ctree, trees, ufree, u, tol, maxit, table)
                    it += sweeps
            else:
                status, run_pgs = code, True
                for c in range(n):
                    for j in range(3):
                        lam[c, j] = backup[c, j]
    if run_pgs and r > tol:
        r, it = pgs(n, J, Y, W, lam, bias, mu, ctree, trees, ufree, u, tol, maxit, table)
    velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
    residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, max(1e3 * tol, 1e-12), res)
    res[R_NCP], res[R_ITER], res[R_STATUS] = r, it, status
    return r
