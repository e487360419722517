"""The ncp solver's globaliser: de Saxce's fixed point on convex cone QPs, each solved by a
primal-dual interior-point method (the exact Coulomb law as a sequence of convex problems:
Acary, Cadoux, Lemarechal & Malick 2011; the interior-point method of Vandenberghe's CVXOPT
notes, with Nesterov-Todd scaling and Mehrotra's predictor-corrector).

The Coulomb law at every contact is the cone complementarity (see robodyn.contact.coulomb)

    lambda in K,   U + (mu ||U_t||, 0, 0) in K*,   lambda . (U + (mu ||U_t||, 0, 0)) = 0,

with K = {||lambda_t|| <= mu lambda_n}, U = J u + (b, 0, 0) and M (u - u_free) = J^T lambda. With
the term s_c = mu_c ||U_t,c|| held fixed, this is the optimality condition of the convex cone QP

    min_u 1/2 (u - u_free)^T M (u - u_free)   s.t.   J_c u + (b_c + s_c, 0, 0) in K*_c  for every c,

whose multipliers are the impulses. It has a solution for any data (velocities unique, impulses
not when contacts are redundant) and an interior-point method solves it from any start, whatever
the contact modes are: the ncp solver calls it when its active-set method does not converge (a
pile of boxes), then polishes the result's modes (robodyn.contact.ncp). s is then updated from the
new slip, s_c <- mu_c ||U_t,c||, and the QP solved again: a fixed point whose limit is the Coulomb
law's solution (it converges when mu is not too large; on the pile the change in s falls about
3-fold per pass).

The QP in standard conic form: variables u (nv), slacks y_c = D_c (J_c u + b_c + s_c e) in the
second-order cone Q = {||(y1, y2)|| <= y0}, D_c = diag(1, mu_c, mu_c) (so y_c in Q iff the velocity is
in K*_c), and their multipliers z_c in Q with lambda_c = D_c z_c. Each Newton step solves one nv x nv
system (M + sum_c J_c^T D_c W_c^-2 D_c J_c) du = ..., W_c the Nesterov-Todd scaling of (y_c, z_c).
"""

from __future__ import annotations

import math

import numpy as np

from ..kernels.spatial import jit, jit_general
from .trees import lu_factor, lu_solve, rows_axpy, rows_dot, tree_blocks

#: most interior-point iterations of one cone QP
IPM_ITERATIONS = 60
#: most fixed-point passes (cone QPs) of one call
FIXED_POINT_PASSES = 6
#: fraction of the step to the cone boundary taken by the interior-point method
STEP_FRACTION = 0.99
#: the interior-point method stops when its dual residual grows this many times over its lowest
#: (the Newton matrix's rounding: W^-2 grows without bound at contacts that close)
BREAKDOWN = 100.0


def interior_work(nv: int, cap: int):
    """Buffers: H (nv, nv) and pivots (nv,), u, du, rhs, rd (nv,) and, per contact (cap, 3): the
    slack y, multiplier z, scaled point lam (W z), the corrector term, dy, dz, the primal residual,
    the affine directions' scaled products, and (cap, 4) each cone's NT scaling (eta, w0, w1, w2),
    the de Saxce term s (cap,) and the fixed point's best impulses (cap, 3)."""
    e, nvb = np.zeros, max(nv, 1)
    return (e((nvb, nvb)), np.zeros(nvb, dtype=np.int64), e(nvb), e(nvb), e(nvb), e(nvb),
            e((cap, 3)), e((cap, 3)), e((cap, 3)), e((cap, 3)), e((cap, 3)), e((cap, 3)), e((cap, 3)),
            e((cap, 4)), e(cap), e((cap, 3)))


# ---------------------------------------------------------------- the second-order cone
@jit
def jordan(x0, x1, x2, y0, y1, y2):
    """The Jordan product x o y = (x . y, x0 y_t + y0 x_t) of the second-order cone."""
    return x0 * y0 + x1 * y1 + x2 * y2, x0 * y1 + y0 * x1, x0 * y2 + y0 * x2


@jit
def jordan_divide(l0, l1, l2, r0, r1, r2):
    """x with l o x = r (l in the cone's interior): the inverse of l's arrow matrix applied to r."""
    det = l0 * l0 - l1 * l1 - l2 * l2
    lr = l1 * r1 + l2 * r2
    x0 = (l0 * r0 - lr) / det
    c = (lr / l0 - r0) / det
    return x0, r1 / l0 + c * l1, r2 / l0 + c * l2


@jit
def nt_scaling(y0, y1, y2, z0, z1, z2):
    """The Nesterov-Todd scaling W = eta [[w0, w_t^T], [w_t, I + w_t w_t^T / (1 + w0)]] of a pair
    in the cone's interior, W z = W^-1 y: (eta, w0, w1, w2)."""
    ny = math.sqrt(max(y0 * y0 - y1 * y1 - y2 * y2, 1e-300))
    nz = math.sqrt(max(z0 * z0 - z1 * z1 - z2 * z2, 1e-300))
    a0, a1, a2 = y0 / ny, y1 / ny, y2 / ny
    b0, b1, b2 = z0 / nz, z1 / nz, z2 / nz
    g = math.sqrt(max(0.5 * (1.0 + a0 * b0 + a1 * b1 + a2 * b2), 1e-300))
    return math.sqrt(ny / nz), (a0 + b0) / (2.0 * g), (a1 - b1) / (2.0 * g), (a2 - b2) / (2.0 * g)


@jit_general
def scale_by(sc, c, x0, x1, x2, power):
    """W^power x for power 1 or -1 (W^-1 is W with w_t negated and eta inverted)."""
    eta, w0, w1, w2 = sc[c, 0], sc[c, 1], sc[c, 2], sc[c, 3]
    if power < 0:
        eta, w1, w2 = 1.0 / eta, -w1, -w2
    t = w1 * x1 + w2 * x2
    k = x0 + t / (1.0 + w0)
    return eta * (w0 * x0 + t), eta * (x1 + k * w1), eta * (x2 + k * w2)


@jit
def inverse_square(sc, c, x0, x1, x2):
    """W^-2 x = eta^-2 (2 J w w^T J - J) x with J = diag(1, -1, -1)."""
    eta, w0, w1, w2 = sc[c, 0], sc[c, 1], sc[c, 2], sc[c, 3]
    jw = w0 * x0 - w1 * x1 - w2 * x2  # (J w) . x
    f = 1.0 / (eta * eta)
    return f * (2.0 * w0 * jw - x0), f * (-2.0 * w1 * jw + x1), f * (-2.0 * w2 * jw + x2)


@jit
def cone_step(x0, x1, x2, d0, d1, d2):
    """The largest alpha (inf if none) with x + alpha d in the cone, x in its interior."""
    a = d0 * d0 - d1 * d1 - d2 * d2
    b = x0 * d0 - x1 * d1 - x2 * d2
    c = max(x0 * x0 - x1 * x1 - x2 * x2, 0.0)
    alpha = math.inf
    if d0 < 0.0:
        alpha = -x0 / d0
    # (x + t d)^T J (x + t d) = a t^2 + 2 b t + c >= 0
    if a == 0.0:
        if b < 0.0:
            alpha = min(alpha, -c / (2.0 * b))
    else:
        disc = b * b - a * c
        if disc >= 0.0:
            r = math.sqrt(disc)
            q = -(b + r) if b >= 0.0 else -(b - r)  # roots q / a and c / q, without cancellation
            for t in (q / a, c / q if q != 0.0 else math.inf):
                if t > 0.0:
                    alpha = min(alpha, t)
    return alpha


# ---------------------------------------------------------------- one cone QP
@jit
def _residuals(n, J, W, M, mu, ctree, trees, ufree, bias, s, u, y, z, rd, rp):
    """rd = M (u - u_free) - sum_c J_c^T D_c z_c (nv), rp_c = y_c - D_c (J_c u + b_c + s_c e);
    returns (max |rd| / max M_ii (m/s), max |rp|, the mean complementarity y . z / n, and the
    largest y_c . z_c W_nn)."""
    nv = u.shape[0]
    for i in range(nv):
        rd[i] = 0.0
    for t in range(trees.shape[0]):
        lo, hi = trees[t, 0], trees[t, 1]
        for i in range(lo, hi):
            acc = 0.0
            for j in range(lo, hi):
                acc += M[i, j] * (u[j] - ufree[j])
            rd[i] = acc
    worst_p, gap, comp, mmax = 0.0, 0.0, 0.0, 0.0
    for c in range(n):
        t0, t1 = ctree[c, 0], ctree[c, 1]
        rows_axpy(J, c, -z[c, 0], -mu[c] * z[c, 1], -mu[c] * z[c, 2], rd, trees, t0, t1)
        v0, v1, v2 = rows_dot(J, c, u, trees, t0, t1)
        rp[c, 0] = y[c, 0] - (v0 + bias[c, 0] + s[c])
        rp[c, 1] = y[c, 1] - mu[c] * v1
        rp[c, 2] = y[c, 2] - mu[c] * v2
        worst_p = max(worst_p, abs(rp[c, 0]), abs(rp[c, 1]), abs(rp[c, 2]))
        yz = y[c, 0] * z[c, 0] + y[c, 1] * z[c, 1] + y[c, 2] * z[c, 2]
        gap += yz
        comp = max(comp, yz * W[c, 0])
    worst_d = 0.0
    for i in range(nv):
        worst_d = max(worst_d, abs(rd[i]))
        mmax = max(mmax, M[i, i])
    return worst_d / mmax if mmax > 0.0 else worst_d, worst_p, gap / max(n, 1), comp


@jit
def _newton_direction(n, J, mu, ctree, trees, sc, lam, rcor, rd, rp, H, piv, rhs, du, dy, dz):
    """The Newton direction (du, dy, dz) for the complementarity target lam o (W dz + W^-1 dy) = rcor,
    H factorised already: (M + sum J^T D W^-2 D J) du = -rd + sum J^T D W^-2 (rp + W (lam \\ rcor))."""
    nv = du.shape[0]
    for i in range(nv):
        rhs[i] = -rd[i]
    for c in range(n):
        q0, q1, q2 = jordan_divide(lam[c, 0], lam[c, 1], lam[c, 2], rcor[c, 0], rcor[c, 1], rcor[c, 2])
        q0, q1, q2 = scale_by(sc, c, q0, q1, q2, 1)
        dy[c, 0], dy[c, 1], dy[c, 2] = q0, q1, q2  # W (lam \ rcor), kept for dy below
        a0, a1, a2 = inverse_square(sc, c, rp[c, 0] + q0, rp[c, 1] + q1, rp[c, 2] + q2)
        rows_axpy(J, c, a0, mu[c] * a1, mu[c] * a2, rhs, trees, ctree[c, 0], ctree[c, 1])
    for i in range(nv):
        du[i] = rhs[i]
    lu_solve(H, piv, du)
    for c in range(n):  # dz = W^-2 (-D J du + rp + q), q = W (lam \\ rcor); dy = q - W^2 dz = D J du - rp
        v0, v1, v2 = rows_dot(J, c, du, trees, ctree[c, 0], ctree[c, 1])
        q0, q1, q2 = dy[c, 0], dy[c, 1], dy[c, 2]
        a0, a1, a2 = inverse_square(sc, c, -v0 + rp[c, 0] + q0, -mu[c] * v1 + rp[c, 1] + q1, -mu[c] * v2 + rp[c, 2] + q2)
        dz[c, 0], dz[c, 1], dz[c, 2] = a0, a1, a2
        dy[c, 0], dy[c, 1], dy[c, 2] = v0 - rp[c, 0], mu[c] * v1 - rp[c, 1], mu[c] * v2 - rp[c, 2]


@jit
def _step_length(n, y, z, dy, dz):
    """The largest alpha (inf if unbounded) keeping every y + alpha dy and z + alpha dz in the cone."""
    alpha = math.inf
    for c in range(n):
        alpha = min(alpha, cone_step(y[c, 0], y[c, 1], y[c, 2], dy[c, 0], dy[c, 1], dy[c, 2]),
                    cone_step(z[c, 0], z[c, 1], z[c, 2], dz[c, 0], dz[c, 1], dz[c, 2]))
    return alpha


@jit
def cone_qp(n, J, W, M, mu, ctree, trees, ufree, bias, s, u, tol, work):
    """The cone QP above, with the de Saxce term s (n,) fixed, from a cold start (u = u_free, slacks
    and multipliers one unit inside their cones: 1 m/s and 1 m/s / W_nn). Ends when the dual residual
    (m/s), the primal residual (m/s) and the complementarity per contact (as a velocity: sqrt(y . z W_nn))
    are all <= tol, or after IPM_ITERATIONS. u gets the velocity, the multipliers z stay in work.
    Also ends when the dual residual grows BREAKDOWN-fold over its lowest. Returns (iterations, the
    largest of the three measures at the end); iterations -1 when the Newton matrix is singular."""
    H, piv, rhs, du, rd = work[0], work[1], work[2], work[3], work[4]
    y, z, lam, rcor, dy, dz, rp, sc = work[6], work[7], work[8], work[9], work[10], work[11], work[12], work[13]
    nv = u.shape[0]
    for i in range(nv):
        u[i] = ufree[i]
    for c in range(n):
        v0, v1, v2 = rows_dot(J, c, u, trees, ctree[c, 0], ctree[c, 1])
        y0, y1, y2 = v0 + bias[c, 0] + s[c], mu[c] * v1, mu[c] * v2
        lift = max(math.sqrt(y1 * y1 + y2 * y2) - y0, 0.0) + 1.0
        y[c, 0], y[c, 1], y[c, 2] = y0 + lift, y1, y2
        z[c, 0], z[c, 1], z[c, 2] = 1.0 / W[c, 0], 0.0, 0.0
    best_dual = math.inf
    for iteration in range(IPM_ITERATIONS):
        dres, pres, gap, comp = _residuals(n, J, W, M, mu, ctree, trees, ufree, bias, s, u, y, z, rd, rp)
        if max(dres, pres, comp) <= tol:
            return iteration, max(dres, pres, comp)
        if not dres <= BREAKDOWN * best_dual:  # rounding in the Newton matrix (W^-2 grows without bound)
            return iteration, max(dres, pres, comp)
        best_dual = min(best_dual, max(dres, 1e-300))
        for c in range(n):  # scaling and the scaled point
            sc[c, 0], sc[c, 1], sc[c, 2], sc[c, 3] = nt_scaling(y[c, 0], y[c, 1], y[c, 2], z[c, 0], z[c, 1], z[c, 2])
            lam[c, 0], lam[c, 1], lam[c, 2] = scale_by(sc, c, z[c, 0], z[c, 1], z[c, 2], 1)
        _newton_matrix(n, J, M, mu, ctree, trees, sc, H)
        if not lu_factor(H, piv):
            return -1, max(dres, pres, comp)
        for c in range(n):  # affine (predictor) direction: lam o (W dz + W^-1 dy) = -lam o lam
            l0, l1, l2 = jordan(lam[c, 0], lam[c, 1], lam[c, 2], lam[c, 0], lam[c, 1], lam[c, 2])
            rcor[c, 0], rcor[c, 1], rcor[c, 2] = -l0, -l1, -l2
        _newton_direction(n, J, mu, ctree, trees, sc, lam, rcor, rd, rp, H, piv, rhs, du, dy, dz)
        alpha = min(1.0, _step_length(n, y, z, dy, dz))
        after = 0.0
        for c in range(n):
            after += ((y[c, 0] + alpha * dy[c, 0]) * (z[c, 0] + alpha * dz[c, 0])
                      + (y[c, 1] + alpha * dy[c, 1]) * (z[c, 1] + alpha * dz[c, 1])
                      + (y[c, 2] + alpha * dy[c, 2]) * (z[c, 2] + alpha * dz[c, 2]))
        sigma = min(max(after / (gap * max(n, 1)), 0.0), 1.0) ** 3 if gap > 0.0 else 0.0
        for c in range(n):  # corrector: - lam o lam - (W^-1 dy_a) o (W dz_a) + sigma gap e
            a0, a1, a2 = scale_by(sc, c, dy[c, 0], dy[c, 1], dy[c, 2], -1)
            b0, b1, b2 = scale_by(sc, c, dz[c, 0], dz[c, 1], dz[c, 2], 1)
            p0, p1, p2 = jordan(a0, a1, a2, b0, b1, b2)
            rcor[c, 0] += sigma * gap - p0
            rcor[c, 1] -= p1
            rcor[c, 2] -= p2
        _newton_direction(n, J, mu, ctree, trees, sc, lam, rcor, rd, rp, H, piv, rhs, du, dy, dz)
        alpha = min(1.0, STEP_FRACTION * _step_length(n, y, z, dy, dz))
        for i in range(nv):
            u[i] += alpha * du[i]
        for c in range(n):
            for r in range(3):
                y[c, r] += alpha * dy[c, r]
                z[c, r] += alpha * dz[c, r]
    dres, pres, _gap, _comp = _residuals(n, J, W, M, mu, ctree, trees, ufree, bias, s, u, y, z, rd, rp)
    return IPM_ITERATIONS, max(dres, pres)


@jit
def _newton_matrix(n, J, M, mu, ctree, trees, sc, H):
    """H = M (its trees' blocks) + sum_c J_c^T D_c W_c^-2 D_c J_c."""
    tree_blocks(H, M, trees)
    for c in range(n):
        t0, t1 = ctree[c, 0], ctree[c, 1]
        m = mu[c]
        for ki in range(2):
            ti = t0 if ki == 0 else t1
            if ti < 0:
                continue
            for i in range(trees[ti, 0], trees[ti, 1]):
                a0, a1, a2 = inverse_square(sc, c, J[c, 0, i], m * J[c, 1, i], m * J[c, 2, i])
                a1, a2 = m * a1, m * a2
                rows_axpy(J, c, a0, a1, a2, H[i], trees, t0, t1)


# ---------------------------------------------------------------- de Saxce's fixed point
@jit
def desaxce_fixed_point(n, J, W, M, lam, bias, mu, ctree, trees, ufree, u, tol, warm, work):
    """Impulses lam (n, 3) and velocity u solving the Coulomb law through the fixed point on s (see
    the module doc), from s = 0 or, when `warm`, from the slip of the velocity u on entry: up to
    FIXED_POINT_PASSES cone QPs, each to tol / 10, until s changes by at most tol (m/s). Returns
    the passes taken (-1 if a QP's Newton matrix was singular)."""
    z, s = work[7], work[14]
    for c in range(n):
        s[c] = 0.0
        if warm:
            v0, v1, v2 = rows_dot(J, c, u, trees, ctree[c, 0], ctree[c, 1])
            s[c] = mu[c] * math.sqrt(v1 * v1 + v2 * v2)
    passes = 0
    for _ in range(FIXED_POINT_PASSES):
        passes += 1
        iterations, _measure = cone_qp(n, J, W, M, mu, ctree, trees, ufree, bias, s, u, 0.1 * tol, work)
        if iterations < 0:
            return -1
        change = 0.0
        for c in range(n):
            lam[c, 0], lam[c, 1], lam[c, 2] = z[c, 0], mu[c] * z[c, 1], mu[c] * z[c, 2]
            v0, v1, v2 = rows_dot(J, c, u, trees, ctree[c, 0], ctree[c, 1])
            new = mu[c] * math.sqrt(v1 * v1 + v2 * v2)
            change = max(change, abs(new - s[c]))
            s[c] = new
        if change <= tol:
            break
    return passes
