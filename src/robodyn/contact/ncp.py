"""Solver "ncp": block Gauss-Seidel over contacts with exact local Coulomb solves, and an
active-set direct solve on the contact modes (see robodyn.contact.rigid's module doc)."""

from __future__ import annotations

import math

import numpy as np

from ..kernels.spatial import jit
from .coulomb import R_ITER, cone_projection, local_coulomb, residuals
from .trees import local_velocity, tree_axpy, tree_dot, velocity_from_impulses

#: most unknowns of the direct solve on the contact modes (beyond: Gauss-Seidel alone)
POLISH_ROWS = 192


def polish_work(nv: int, cap: int):
    m = min(3 * cap, POLISH_ROWS)
    e = np.zeros
    return (e((m, m)), e(m), np.zeros((m, 3), dtype=np.int64), e((m, nv)), e((cap, 3)), np.zeros(cap, dtype=np.int64),
            e((cap, 2)))


@jit
def gauss_seidel_sweep(n, J, Y, W, lam, bias, mu, ctree, trees, u):
    """One block Gauss-Seidel sweep with exact local solves; returns the largest W_nn |d lambda| (m/s)."""
    change = 0.0
    for c in range(n):
        t0, t1 = ctree[c, 0], ctree[c, 1]
        U = local_velocity(c, J, u, bias, trees, t0, t1)
        w = W[c]
        l0, l1, l2 = lam[c, 0], lam[c, 1], lam[c, 2]
        rn = U[0] - (w[0] * l0 + w[1] * l1 + w[2] * l2)
        r1 = U[1] - (w[1] * l0 + w[3] * l1 + w[4] * l2)
        r2 = U[2] - (w[2] * l0 + w[4] * l1 + w[5] * l2)
        m0, m1, m2, _ = local_coulomb(w[0], w[1], w[2], w[3], w[4], w[5], rn, r1, r2, mu[c])
        d0, d1, d2 = m0 - l0, m1 - l1, m2 - l2
        if d0 != 0.0 or d1 != 0.0 or d2 != 0.0:
            tree_axpy(d0, Y[c, 0], u, trees, t0, t1)
            tree_axpy(d1, Y[c, 1], u, trees, t0, t1)
            tree_axpy(d2, Y[c, 2], u, trees, t0, t1)
            lam[c, 0], lam[c, 1], lam[c, 2] = m0, m1, m2
            change = max(change, w[0] * math.sqrt(d0 * d0 + d1 * d1 + d2 * d2))
    return change


@jit
def mode_solve(n, J, Y, lam, bias, mu, ctree, trees, ufree, mode, sdir, G, rhs, rows, col):
    """Impulses with every contact held in its mode: 0 free (lambda = 0), 1 stick (U = 0, 3 rows),
    2 slide (U_n = 0, lambda_t = -mu lambda_n d with d = sdir[c], 1 row); a linear system solved
    directly by Gaussian elimination with partial pivoting on G + eps I (eps = 1e-12 max |G_ii|:
    redundant contacts make G singular; eps picks the least-norm impulses and moves velocities by
    eps |lambda|). False when the rows exceed the buffers or a pivot vanishes."""
    m = 0
    for c in range(n):
        need = 3 if mode[c] == 1 else (1 if mode[c] == 2 else 0)
        if m + need > G.shape[0]:
            return False
        for r in range(need):
            rows[m + r, 0], rows[m + r, 1], rows[m + r, 2] = c, r, mode[c]
        m += need
    for c in range(n):
        lam[c, 0] = lam[c, 1] = lam[c, 2] = 0.0
    if m == 0:
        return True
    big_diag = 0.0
    for j in range(m):  # column j: the generalised direction M^-1 J^T e of unknown j
        c, r = rows[j, 0], rows[j, 1]
        col[j, :] = 0.0
        for t in (ctree[c, 0], ctree[c, 1]):
            if t >= 0:
                for d in range(trees[t, 0], trees[t, 1]):
                    col[j, d] = Y[c, r, d]
                    if rows[j, 2] == 2:
                        col[j, d] -= mu[c] * (sdir[c, 0] * Y[c, 1, d] + sdir[c, 1] * Y[c, 2, d])
    for i in range(m):
        c, r = rows[i, 0], rows[i, 1]
        t0, t1 = ctree[c, 0], ctree[c, 1]
        for j in range(m):
            cj = rows[j, 0]
            a0, a1 = ctree[cj, 0], ctree[cj, 1]
            shared = (a0 >= 0 and (a0 == t0 or a0 == t1)) or (a1 >= 0 and (a1 == t0 or a1 == t1))
            G[i, j] = tree_dot(J[c, r], col[j], trees, t0, t1) if shared else 0.0
        rhs[i] = -(tree_dot(J[c, r], ufree, trees, t0, t1) + (bias[c, 0] if r == 0 else 0.0))
        big_diag = max(big_diag, abs(G[i, i]))
    eps = 1e-12 * big_diag
    for i in range(m):
        G[i, i] += eps
    for k in range(m):
        p, big = k, abs(G[k, k])
        for i in range(k + 1, m):
            if abs(G[i, k]) > big:
                p, big = i, abs(G[i, k])
        if big == 0.0:
            return False
        if p != k:
            for j in range(m):
                G[k, j], G[p, j] = G[p, j], G[k, j]
            rhs[k], rhs[p] = rhs[p], rhs[k]
        for i in range(k + 1, m):
            f = G[i, k] / G[k, k]
            if f != 0.0:
                for j in range(k + 1, m):
                    G[i, j] -= f * G[k, j]
                rhs[i] -= f * rhs[k]
    for i in range(m - 1, -1, -1):
        s = rhs[i]
        for j in range(i + 1, m):
            s -= G[i, j] * rhs[j]
        rhs[i] = s / G[i, i]
    for j in range(m):
        c, r = rows[j, 0], rows[j, 1]
        if rows[j, 2] == 2:
            lam[c, 0] = rhs[j]
            lam[c, 1], lam[c, 2] = -mu[c] * rhs[j] * sdir[c, 0], -mu[c] * rhs[j] * sdir[c, 1]
        else:
            lam[c, r] = rhs[j]
    return True


@jit
def polish(n, J, Y, lam, bias, mu, ctree, trees, u, ufree, ncp, G, rhs, rows, col, mode, sdir):
    """An active-set Newton step on the contact modes (Gauss-Seidel is slow on stacks and lets
    redundant contacts' tangential impulses circulate): modes from the iterate (free when unloaded,
    sliding when slipping faster than 1000 times the current residual, else stick), solved by
    mode_solve, then up to 6 passes that move a stick impulse outside its cone to sliding (against
    its tangential impulse), a negative normal impulse to free, and a sliding direction onto the new
    slip. lam is overwritten (projected onto the cones); False when mode_solve fails."""
    for c in range(n):
        U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
        ut = math.sqrt(U[1] * U[1] + U[2] * U[2])
        if lam[c, 0] <= 0.0 and U[0] > 0.0:
            mode[c] = 0
        elif mu[c] > 0.0 and ut > 1e3 * ncp:
            mode[c] = 2
            sdir[c, 0], sdir[c, 1] = U[1] / ut, U[2] / ut
        else:
            mode[c] = 1
    for _ in range(6):
        if not mode_solve(n, J, Y, lam, bias, mu, ctree, trees, ufree, mode, sdir, G, rhs, rows, col):
            return False
        velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
        changed = False
        for c in range(n):
            ln, l1, l2 = lam[c, 0], lam[c, 1], lam[c, 2]
            if mode[c] != 0 and ln < 0.0:
                mode[c], changed = 0, True
            elif mode[c] == 1 and math.sqrt(l1 * l1 + l2 * l2) > mu[c] * ln * (1.0 + 1e-12):
                lt = math.sqrt(l1 * l1 + l2 * l2)
                mode[c], changed = 2, True
                sdir[c, 0], sdir[c, 1] = -l1 / lt, -l2 / lt
            elif mode[c] == 2:
                U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
                ut = math.sqrt(U[1] * U[1] + U[2] * U[2])
                if ut > 0.0 and (U[1] / ut - sdir[c, 0]) ** 2 + (U[2] / ut - sdir[c, 1]) ** 2 > 1e-24:
                    sdir[c, 0], sdir[c, 1] = U[1] / ut, U[2] / ut
                    changed = True
            elif mode[c] == 0:
                U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
                if U[0] < 0.0:
                    mode[c], changed = 1, True
        if not changed:
            break
    for c in range(n):  # into the cones (a mode still wrong is left to Gauss-Seidel)
        lam[c, 0], lam[c, 1], lam[c, 2] = cone_projection(lam[c, 0], lam[c, 1], lam[c, 2], mu[c])
    return True


@jit
def solve_ncp(n, J, Y, W, lam, bias, mu, ctree, trees, ufree, u, h, tol, maxit, res, polish_work):
    """Block Gauss-Seidel to the NCP residual tol (m/s) or maxit sweeps, with a direct solve on the
    contact modes (polish) every 8 sweeps that is kept when it lowers the residual; u the velocity
    after the step."""
    G, rhs, rows, col, backup, mode, sdir = polish_work
    velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
    slip = max(1e3 * tol, 1e-12)
    it = 0
    ncp = residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, slip, res)
    while ncp > tol and it < maxit:
        change = gauss_seidel_sweep(n, J, Y, W, lam, bias, mu, ctree, trees, u)
        it += 1
        if change <= tol or it == maxit or it % 8 == 0:
            velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)  # no drift of the running sum
            ncp = residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, slip, res)
            if ncp > tol and it % 8 == 0 and it < maxit:
                for c in range(n):
                    for r in range(3):
                        backup[c, r] = lam[c, r]
                if polish(n, J, Y, lam, bias, mu, ctree, trees, u, ufree, ncp, G, rhs, rows, col, mode, sdir):
                    velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
                    trial = residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, slip, res)
                    if trial < ncp:
                        ncp = trial
                        continue
                for c in range(n):
                    for r in range(3):
                        lam[c, r] = backup[c, r]
                velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
                ncp = residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, slip, res)
    res[R_ITER] = it
    return ncp
