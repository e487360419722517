"""Solver "relaxed": Anitescu's convex relaxation of the Coulomb law (Anitescu 2006; the cone
complementarity problem of Tasora & Anitescu, solved in Chrono by Mazhar et al.'s APGD).

With the local velocity U = J u + (b, 0, 0) and u = u_free + M^-1 sum_c J_c^T lambda_c (see
robodyn.contact.rigid), every contact satisfies

    lambda in K = {||lambda_t|| <= mu lambda_n},   U in K* = {mu ||U_t|| <= U_n},   lambda . U = 0,

which is the optimality condition of the convex cone QP  min 1/2 lambda^T G lambda + lambda^T r
over lambda in K^n (G = J M^-1 J^T, r = J u_free + b): the de Saxce formulation of the Coulomb law
(robodyn.contact.coulomb) without its mu ||U_t|| term. It has a solution for any data, unique
velocities, and is solved here by block Gauss-Seidel (block coordinate descent on the QP, which
converges for any positive semi-definite G) with each contact's cone QP solved exactly
(local_relaxed), warm-started from last step's impulses, and every 8 sweeps an active-set solve on
the contact modes (free, stick, glide along a direction: one symmetric linear system, kept when it
lowers the residual; Gauss-Seidel alone is slow on stacks).

The price is the law itself: where the Coulomb law slides with U_n = 0, the relaxation slides with
U_t = -s e, lambda_t = mu lambda_n e and U_n = mu s = mu ||U_t||: a sliding contact separates at
mu times its slip speed ("gliding"). A box sliding from v0 on flat ground leaves it in the first
step with vertical velocity mu v1 and slip v1 = (v0 - mu g h) / (1 + mu^2) (tests/test_rigid_solvers.py),
then hops along; sticking contacts (U = 0) are unaffected. The relaxation is consistent as h -> 0
only for the positions (the linearised gap after a step is h mu ||U_t||), not for the velocities.

Convergence measure, R_NCP (m/s): the cone complementarity's natural residual, per contact
W_nn ||lambda - P_K(lambda - U / W_nn)||, zero exactly when the relaxed law holds. The other
columns are robodyn.contact.coulomb's for the exact law, so they show the artefact: the Signorini
residual |min(W_nn lambda_n, U_n)| is the gliding speed mu ||U_t|| of the loaded sliding contacts.
"""

from __future__ import annotations

import math

import numpy as np

from ..kernels.spatial import jit
from .coulomb import R_ITER, R_NCP, cone_projection, residuals, stick_impulse
from .trees import local_velocity, tree_axpy, velocity_from_impulses


@jit
def _glide_eval(phi, w, rn, r1, r2, mu):
    """On the ray lambda = a (1, mu cos phi, mu sin phi): (a, F, dF, s) with a the ray's optimum,
    F = e_perp . (W lambda + r) (zero where the cone QP is stationary along the boundary), its
    derivative in phi, and s the slip speed (U = s (mu, -e) at a solution)."""
    c, sn = math.cos(phi), math.sin(phi)
    # W v, v = (1, mu c, mu s); W E_perp, E_perp = (0, -s, c); W E, E = (0, c, s)
    wv0 = w[0] + mu * (w[1] * c + w[2] * sn)
    wv1 = w[1] + mu * (w[3] * c + w[4] * sn)
    wv2 = w[2] + mu * (w[4] * c + w[5] * sn)
    alpha = wv0 + mu * (c * wv1 + sn * wv2)
    rho = rn + mu * (c * r1 + sn * r2)
    a = -rho / alpha
    perp_wv = -sn * wv1 + c * wv2
    perp_r = -sn * r1 + c * r2
    e_wv = c * wv1 + sn * wv2
    e_r = c * r1 + sn * r2
    perp_w_perp = w[3] * sn * sn - 2.0 * w[4] * sn * c + w[5] * c * c
    F = a * perp_wv + perp_r
    da = -mu * perp_r / alpha + rho * 2.0 * mu * perp_wv / (alpha * alpha)
    dF = da * perp_wv + a * (-e_wv + mu * perp_w_perp) - e_r
    # s = w . U / (1 + mu^2) with w = (mu, -e), U = a W v + r
    s = (mu * (a * wv0 + rn) - (a * e_wv + e_r)) / (1.0 + mu * mu)
    return a, F, dF, s


@jit
def _ray_value(phi, w, rn, r1, r2, mu):
    """The least objective on the ray lambda = a (1, mu cos phi, mu sin phi), a >= 0."""
    c, sn = math.cos(phi), math.sin(phi)
    rho = rn + mu * (c * r1 + sn * r2)
    if rho >= 0.0:
        return 0.0
    alpha = (w[0] + 2.0 * mu * (w[1] * c + w[2] * sn) + mu * mu * (w[3] * c * c + 2.0 * w[4] * c * sn + w[5] * sn * sn))
    return -0.5 * rho * rho / alpha


@jit
def local_relaxed(w, rn, r1, r2, mu):
    """Exact solution (lambda_n, lambda_1, lambda_2) of one contact's cone QP
    min 1/2 lambda^T W lambda + r^T lambda over ||lambda_t|| <= mu lambda_n (W symmetric positive
    definite as (nn, n1, n2, 11, 12, 22)): zero when r is in the dual cone; the unconstrained
    minimiser when it is in the cone; else on the cone's surface, lambda = a (1, mu e(phi)) with phi
    a root of the stationarity F(phi) = 0 that has a > 0 and slip s >= 0 (the KKT point of a convex
    problem, hence the solution): Newton from the unconstrained minimiser's direction, and if that
    fails a scan of the ray optimum's value -rho^2 / (2 alpha) over 64 directions, refined by
    bisection on F around the best one."""
    rt = math.sqrt(r1 * r1 + r2 * r2)
    if mu <= 0.0:
        return max(-rn / w[0], 0.0), 0.0, 0.0
    if rn >= mu * rt:
        return 0.0, 0.0, 0.0
    ln, l1, l2 = stick_impulse(w[0], w[1], w[2], w[3], w[4], w[5], rn, r1, r2)
    lt = math.sqrt(l1 * l1 + l2 * l2)
    if ln >= 0.0 and lt <= mu * ln:
        return ln, l1, l2
    scale = abs(rn) + rt
    phi = math.atan2(l2, l1) if lt > 0.0 else math.atan2(-r2, -r1)
    for _ in range(60):
        a, F, dF, s = _glide_eval(phi, w, rn, r1, r2, mu)
        if dF <= 0.0:
            break
        step = F / dF
        phi -= step
        if abs(step) <= 1e-15:
            break
    a, F, dF, s = _glide_eval(phi, w, rn, r1, r2, mu)
    if a > 0.0 and s >= -1e-12 * scale and abs(F) <= 1e-11 * scale:
        return a, a * mu * math.cos(phi), a * mu * math.sin(phi)
    # scan: the global minimiser of the ray optimum's value (the QP's solution direction)
    nscan = 64
    best, ib = 0.0, -1
    for i in range(nscan):
        value = _ray_value(2.0 * math.pi * i / nscan, w, rn, r1, r2, mu)
        if value < best:
            best, ib = value, i
    if ib < 0:
        return 0.0, 0.0, 0.0
    lo, hi = 2.0 * math.pi * (ib - 1) / nscan, 2.0 * math.pi * (ib + 1) / nscan
    flo = _glide_eval(lo, w, rn, r1, r2, mu)[1]
    for _ in range(200):  # F < 0 below the minimum and > 0 above it
        mid = 0.5 * (lo + hi)
        fm = _glide_eval(mid, w, rn, r1, r2, mu)[1]
        if (fm < 0.0) == (flo < 0.0):
            lo, flo = mid, fm
        else:
            hi = mid
        if hi - lo <= 1e-16:
            break
    phi = 0.5 * (lo + hi)
    for _ in range(3):  # polish
        a, F, dF, s = _glide_eval(phi, w, rn, r1, r2, mu)
        if dF > 0.0 and abs(F / dF) < hi - lo + 1e-12:
            phi -= F / dF
    a = max(_glide_eval(phi, w, rn, r1, r2, mu)[0], 0.0)
    return a, a * mu * math.cos(phi), a * mu * math.sin(phi)


@jit
def relaxed_residual(n, J, W, lam, bias, mu, ctree, trees, u):
    """The step's largest cone complementarity residual W_nn ||lambda - P_K(lambda - U / W_nn)|| (m/s)."""
    worst = 0.0
    for c in range(n):
        U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
        wnn = W[c, 0]
        l0, l1, l2 = lam[c, 0], lam[c, 1], lam[c, 2]
        z = cone_projection(l0 - U[0] / wnn, l1 - U[1] / wnn, l2 - U[2] / wnn, mu[c])
        worst = max(worst, wnn * math.sqrt((l0 - z[0]) ** 2 + (l1 - z[1]) ** 2 + (l2 - z[2]) ** 2))
    return worst


@jit
def relaxed_sweep(n, J, Y, W, lam, bias, mu, ctree, trees, u):
    """One block Gauss-Seidel sweep with exact local cone QPs; the largest W_nn |d lambda| (m/s)."""
    change = 0.0
    for c in range(n):
        t0, t1 = ctree[c, 0], ctree[c, 1]
        U = local_velocity(c, J, u, bias, trees, t0, t1)
        w = W[c]
        l0, l1, l2 = lam[c, 0], lam[c, 1], lam[c, 2]
        rn = U[0] - (w[0] * l0 + w[1] * l1 + w[2] * l2)
        r1 = U[1] - (w[1] * l0 + w[3] * l1 + w[4] * l2)
        r2 = U[2] - (w[2] * l0 + w[4] * l1 + w[5] * l2)
        m0, m1, m2 = local_relaxed(w, rn, r1, r2, mu[c])
        d0, d1, d2 = m0 - l0, m1 - l1, m2 - l2
        if d0 != 0.0 or d1 != 0.0 or d2 != 0.0:
            tree_axpy(d0, Y[c, 0], u, trees, t0, t1)
            tree_axpy(d1, Y[c, 1], u, trees, t0, t1)
            tree_axpy(d2, Y[c, 2], u, trees, t0, t1)
            lam[c, 0], lam[c, 1], lam[c, 2] = m0, m1, m2
            change = max(change, w[0] * math.sqrt(d0 * d0 + d1 * d1 + d2 * d2))
    return change


#: most unknowns of the active-set solve (beyond: Gauss-Seidel alone)
POLISH_ROWS = 192


def relaxed_work(nv: int, cap: int):
    """Buffers of the active-set solve: G (m, m), rhs (m,), rows (m, 2: contact, row), columns
    (m, nv), modes (cap,), glide directions (cap, 2), backup impulses (cap, 3); m = min(3 cap, 192)."""
    m, e = min(3 * cap, POLISH_ROWS), np.zeros
    return (e((m, m)), e(m), np.zeros((m, 2), dtype=np.int64), e((m, max(nv, 1))), np.zeros(cap, dtype=np.int64),
            e((cap, 2)), e((cap, 3)))


@jit
def mode_solve(n, J, Y, lam, bias, mu, ctree, trees, ufree, mode, edir, G, rhs, rows, col):
    """Impulses with each contact held in its mode: 0 free (lambda = 0), 1 stick (U = 0: 3 rows),
    2 glide along e = edir[c] (lambda = a (1, mu e), v . U = 0 with v = (1, mu e): 1 row). The
    system is symmetric positive semi-definite (G = V^T J M^-1 J^T V); it is solved by Cholesky on
    G + eps I, eps = 1e-12 max G_ii (redundant contacts: the least-norm impulses). False when the
    rows exceed the buffers or a pivot vanishes."""
    m = 0
    for c in range(n):
        need = 3 if mode[c] == 1 else (1 if mode[c] == 2 else 0)
        if m + need > G.shape[0]:
            return False
        for r in range(need):
            rows[m + r, 0], rows[m + r, 1] = c, (r if mode[c] == 1 else 3)
        m += need
    for c in range(n):
        lam[c, 0] = lam[c, 1] = lam[c, 2] = 0.0
    if m == 0:
        return True
    for j in range(m):  # column j: the direction v (3: glide) or e_r of contact c, through M^-1 J^T
        c, r = rows[j, 0], rows[j, 1]
        col[j, :] = 0.0
        for t in (ctree[c, 0], ctree[c, 1]):
            if t >= 0:
                for d in range(trees[t, 0], trees[t, 1]):
                    if r == 3:
                        col[j, d] = Y[c, 0, d] + mu[c] * (edir[c, 0] * Y[c, 1, d] + edir[c, 1] * Y[c, 2, d])
                    else:
                        col[j, d] = Y[c, r, d]
    big = 0.0
    for i in range(m):
        c, r = rows[i, 0], rows[i, 1]
        t0, t1 = ctree[c, 0], ctree[c, 1]
        for j in range(m):
            s = 0.0
            for t in (t0, t1):
                if t >= 0:
                    for d in range(trees[t, 0], trees[t, 1]):
                        if r == 3:
                            s += (J[c, 0, d] + mu[c] * (edir[c, 0] * J[c, 1, d] + edir[c, 1] * J[c, 2, d])) * col[j, d]
                        else:
                            s += J[c, r, d] * col[j, d]
            G[i, j] = s
        s = bias[c, 0] if (r == 0 or r == 3) else 0.0
        for t in (t0, t1):
            if t >= 0:
                for d in range(trees[t, 0], trees[t, 1]):
                    if r == 3:
                        s += (J[c, 0, d] + mu[c] * (edir[c, 0] * J[c, 1, d] + edir[c, 1] * J[c, 2, d])) * ufree[d]
                    else:
                        s += J[c, r, d] * ufree[d]
        rhs[i] = -s
        big = max(big, G[i, i])
    eps = 1e-12 * big
    for j in range(m):  # Cholesky, in place (lower), of the symmetrised G + eps I
        s = 0.5 * (G[j, j] + G[j, j]) + eps
        for k in range(j):
            s -= G[j, k] * G[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        G[j, j] = d
        for i in range(j + 1, m):
            s = 0.5 * (G[i, j] + G[j, i])
            for k in range(j):
                s -= G[i, k] * G[j, k]
            G[i, j] = s / d
    for i in range(m):
        s = rhs[i]
        for k in range(i):
            s -= G[i, k] * rhs[k]
        rhs[i] = s / G[i, i]
    for i in range(m - 1, -1, -1):
        s = rhs[i]
        for k in range(i + 1, m):
            s -= G[k, i] * rhs[k]
        rhs[i] = s / G[i, i]
    for j in range(m):
        c, r = rows[j, 0], rows[j, 1]
        if r == 3:
            lam[c, 0] = rhs[j]
            lam[c, 1], lam[c, 2] = mu[c] * rhs[j] * edir[c, 0], mu[c] * rhs[j] * edir[c, 1]
        else:
            lam[c, r] = rhs[j]
    return True


@jit
def polish(n, J, Y, W, lam, bias, mu, ctree, trees, u, ufree, work):
    """An active-set Newton step on the contact modes (Gauss-Seidel is slow on stacks): modes from
    the iterate (free when unloaded and separating, glide when on the cone's surface with a slip,
    along its impulse's direction, else stick), solved by mode_solve, then up to 12 passes that move
    a stick impulse outside its cone to glide, a negative impulse to free, a free contact whose
    velocity leaves K* to stick, a glide whose slip runs with its friction to stick, and a glide
    direction onto the new slip. lam is overwritten (projected onto the cones); False when
    mode_solve fails. (W, the Delassus blocks, is unused: the same signature as the sweeps.)"""
    G, rhs, rows, col, mode, edir, _ = work
    for c in range(n):
        U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
        ut = math.sqrt(U[1] * U[1] + U[2] * U[2])
        lt = math.sqrt(lam[c, 1] * lam[c, 1] + lam[c, 2] * lam[c, 2])
        if lam[c, 0] <= 0.0 and U[0] >= mu[c] * ut:
            mode[c] = 0
        elif mu[c] > 0.0 and ut > 0.0 and lt > 0.0 and lt >= mu[c] * lam[c, 0] * (1.0 - 1e-9):
            mode[c] = 2
            edir[c, 0], edir[c, 1] = lam[c, 1] / lt, lam[c, 2] / lt
        else:
            mode[c] = 1
    for _ in range(12):
        if not mode_solve(n, J, Y, lam, bias, mu, ctree, trees, ufree, mode, edir, G, rhs, rows, col):
            return False
        velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
        changed = False
        for c in range(n):
            l0, l1, l2 = lam[c, 0], lam[c, 1], lam[c, 2]
            if mode[c] != 0 and l0 < 0.0:
                mode[c], changed = 0, True
            elif mode[c] == 1 and math.sqrt(l1 * l1 + l2 * l2) > mu[c] * l0 * (1.0 + 1e-12):
                lt = math.sqrt(l1 * l1 + l2 * l2)
                mode[c], changed = 2, True
                edir[c, 0], edir[c, 1] = l1 / lt, l2 / lt
            elif mode[c] == 2:
                U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
                ut = math.sqrt(U[1] * U[1] + U[2] * U[2])
                if U[1] * edir[c, 0] + U[2] * edir[c, 1] > 0.0:  # slipping with its friction (s < 0): stick
                    mode[c], changed = 1, True
                elif ut > 0.0 and (U[1] / ut + edir[c, 0]) ** 2 + (U[2] / ut + edir[c, 1]) ** 2 > 1e-24:
                    edir[c, 0], edir[c, 1] = -U[1] / ut, -U[2] / ut
                    changed = True
            elif mode[c] == 0:
                U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
                if U[0] < mu[c] * math.sqrt(U[1] * U[1] + U[2] * U[2]):
                    mode[c], changed = 1, True
        if not changed:
            break
    for c in range(n):
        lam[c, 0], lam[c, 1], lam[c, 2] = cone_projection(lam[c, 0], lam[c, 1], lam[c, 2], mu[c])
    return True


@jit
def solve_relaxed(n, J, Y, W, lam, bias, mu, ctree, trees, ufree, u, h, tol, maxit, res, work):
    """Solver "relaxed" for one step: sweeps from the warm start (projected onto the cones) to the
    residual tol (m/s) or maxit iterations, with the active-set solve (polish) every 8 sweeps kept
    when it lowers the residual (each counts one iteration); res gets the coulomb columns, R_NCP the
    relaxed residual and R_ITER the iterations."""
    backup = work[6]
    for c in range(n):
        lam[c, 0], lam[c, 1], lam[c, 2] = cone_projection(lam[c, 0], lam[c, 1], lam[c, 2], mu[c])
    velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
    r = relaxed_residual(n, J, W, lam, bias, mu, ctree, trees, u)
    it = 0
    while r > tol and it < maxit:
        change = relaxed_sweep(n, J, Y, W, lam, bias, mu, ctree, trees, u)
        it += 1
        if change <= tol or it == maxit or it % 8 == 0:
            velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
            r = relaxed_residual(n, J, W, lam, bias, mu, ctree, trees, u)
            if r > tol and it % 8 == 0 and it < maxit:
                for c in range(n):
                    for j in range(3):
                        backup[c, j] = lam[c, j]
                it += 1
                if polish(n, J, Y, W, lam, bias, mu, ctree, trees, u, ufree, work):
                    velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
                    trial = relaxed_residual(n, J, W, lam, bias, mu, ctree, trees, u)
                    if trial < r:
                        r = trial
                        continue
                for c in range(n):
                    for j in range(3):
                        lam[c, j] = backup[c, j]
                velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
    velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
    residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, max(1e3 * tol, 1e-12), res)
    res[R_NCP], res[R_ITER] = r, it
    return r
