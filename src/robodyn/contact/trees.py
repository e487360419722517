"""Linear algebra on the mass matrix's trees (M is block diagonal over root subtrees), a dense LU for
the solvers' nv x nv systems, and the contact velocities of the rigid-contact solvers:
U_c = J_c u + (b_c, 0, 0), u = u_free + sum_c Y_c^T lambda_c with Y_c = M^-1 J_c^T (cap, 3, nv)."""

from __future__ import annotations

import math

from ..kernels.spatial import jit, jit_inline


@jit
def cholesky_trees(M, trees):
    """In-place lower Cholesky factor of each tree's diagonal block of M; False if one is not positive definite."""
    for t in range(trees.shape[0]):
        lo, hi = trees[t, 0], trees[t, 1]
        for j in range(lo, hi):
            s = M[j, j]
            for k in range(lo, j):
                s -= M[j, k] * M[j, k]
            if not s > 0.0:
                return False
            d = math.sqrt(s)
            M[j, j] = d
            for i in range(j + 1, hi):
                s = M[i, j]
                for k in range(lo, j):
                    s -= M[i, k] * M[j, k]
                M[i, j] = s / d
    return True


@jit
def invert_trees(M, trees, Minv):
    """Minv's diagonal blocks = the inverse of each tree's block of M (by its Cholesky factor, in
    Minv's lower triangle first); M is left untouched. False if a block is not positive definite."""
    for t in range(trees.shape[0]):
        lo, hi = trees[t, 0], trees[t, 1]
        for i in range(lo, hi):
            for j in range(lo, i + 1):
                Minv[i, j] = M[i, j]
    if not cholesky_trees(Minv, trees):
        return False
    for t in range(trees.shape[0]):
        lo, hi = trees[t, 0], trees[t, 1]
        for j in range(lo, hi):  # X = L^-1 in place, column by column
            Minv[j, j] = 1.0 / Minv[j, j]
            for i in range(j + 1, hi):
                s = Minv[i, j] * Minv[j, j]
                for k in range(j + 1, i):
                    s += Minv[i, k] * Minv[k, j]
                Minv[i, j] = -s / Minv[i, i]
        for i in range(lo, hi):  # M^-1 = X^T X in place, row by row
            for j in range(lo, i + 1):
                s = 0.0
                for k in range(i, hi):
                    s += Minv[k, i] * Minv[k, j]
                Minv[i, j] = s
        for i in range(lo, hi):
            for j in range(lo, i):
                Minv[j, i] = Minv[i, j]
    return True


@jit_inline
def tree_blocks(H, M, trees):
    """H (nv, nv) = M on the trees' diagonal blocks, zero elsewhere (the start of a primal matrix
    M + sum_c J_c^T (...) J_c, whose contacts couple the trees)."""
    nv = H.shape[0]
    for i in range(nv):
        for j in range(nv):
            H[i, j] = 0.0
    for t in range(trees.shape[0]):
        lo, hi = trees[t, 0], trees[t, 1]
        for i in range(lo, hi):
            for j in range(lo, hi):
                H[i, j] = M[i, j]


@jit
def lu_factor(H, piv):
    """In-place LU factorisation with partial pivoting (zero multipliers skipped: H is block sparse over
    the trees that share contacts); False when a pivot vanishes."""
    nv = H.shape[0]
    for k in range(nv):
        p, big = k, abs(H[k, k])
        for i in range(k + 1, nv):
            if abs(H[i, k]) > big:
                p, big = i, abs(H[i, k])
        if not big > 0.0:
            return False
        piv[k] = p
        if p != k:
            for j in range(nv):
                H[k, j], H[p, j] = H[p, j], H[k, j]
        d = H[k, k]
        for i in range(k + 1, nv):
            f = H[i, k]
            if f != 0.0:
                f /= d
                H[i, k] = f
                for j in range(k + 1, nv):
                    H[i, j] -= f * H[k, j]
    return True


@jit
def lu_solve(H, piv, x):
    """x = H^-1 x with lu_factor's factors."""
    nv = H.shape[0]
    for k in range(nv):
        p = piv[k]
        if p != k:
            x[k], x[p] = x[p], x[k]
    for i in range(nv):
        s = x[i]
        for k in range(i):
            s -= H[i, k] * x[k]
        x[i] = s
    for i in range(nv - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, nv):
            s -= H[i, k] * x[k]
        x[i] = s / H[i, i]


@jit_inline
def contact_rows(J, Y, W, c, Minv, trees, t0, t1):
    """Y[c] = M^-1 J[c]^T (row by row, over the DoFs of trees t0 and t1 with their inverse mass matrices
    Minv) and the 3x3 Delassus block W[c] = J_c M^-1 J_c^T as (nn, n1, n2, 11, 12, 22)."""
    w0 = w1 = w2 = w3 = w4 = w5 = 0.0
    for k in range(2):
        t = t0 if k == 0 else t1
        if t < 0:
            continue
        lo, hi = trees[t, 0], trees[t, 1]
        for i in range(lo, hi):
            y0 = y1 = y2 = 0.0
            for j in range(lo, hi):
                m = Minv[i, j]
                y0 += m * J[c, 0, j]
                y1 += m * J[c, 1, j]
                y2 += m * J[c, 2, j]
            Y[c, 0, i], Y[c, 1, i], Y[c, 2, i] = y0, y1, y2
            j0, j1, j2 = J[c, 0, i], J[c, 1, i], J[c, 2, i]
            w0 += j0 * y0
            w1 += j0 * y1
            w2 += j0 * y2
            w3 += j1 * y1
            w4 += j1 * y2
            w5 += j2 * y2
    W[c, 0], W[c, 1], W[c, 2], W[c, 3], W[c, 4], W[c, 5] = w0, w1, w2, w3, w4, w5


# The helpers below are inlined in numba's IR and fuse the three rows of a contact into one pass
# over its DoFs: measured on 20 contacts of a 5-box stack, separate (not inlined) dot products
# per row took 4-5x as long.
@jit_inline
def tree_axpy(a, x, y, trees, t0, t1):
    """y += a x over the DoFs of trees t0 and t1."""
    for k in range(2):
        t = t0 if k == 0 else t1
        if t >= 0:
            for j in range(trees[t, 0], trees[t, 1]):
                y[j] += a * x[j]


@jit_inline
def rows_dot(A, c, x, trees, t0, t1):
    """(A[c, 0] . x, A[c, 1] . x, A[c, 2] . x) over the DoFs of trees t0 and t1, in one pass."""
    s0 = s1 = s2 = 0.0
    for k in range(2):
        t = t0 if k == 0 else t1
        if t >= 0:
            for j in range(trees[t, 0], trees[t, 1]):
                xj = x[j]
                s0 += A[c, 0, j] * xj
                s1 += A[c, 1, j] * xj
                s2 += A[c, 2, j] * xj
    return s0, s1, s2


@jit_inline
def rows_axpy(A, c, l0, l1, l2, y, trees, t0, t1):
    """y += l0 A[c, 0] + l1 A[c, 1] + l2 A[c, 2] over the DoFs of trees t0 and t1, in one pass."""
    for k in range(2):
        t = t0 if k == 0 else t1
        if t >= 0:
            for j in range(trees[t, 0], trees[t, 1]):
                y[j] += l0 * A[c, 0, j] + l1 * A[c, 1, j] + l2 * A[c, 2, j]


@jit
def velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u):
    """u = u_free + sum_c Y_c^T lambda_c."""
    for j in range(u.shape[0]):
        u[j] = ufree[j]
    for c in range(n):
        rows_axpy(Y, c, lam[c, 0], lam[c, 1], lam[c, 2], u, trees, ctree[c, 0], ctree[c, 1])


@jit_inline
def local_velocity(c, J, u, bias, trees, t0, t1):
    """Contact c's velocity U = J_c u + (b_c, 0, 0) in its frame [n, t1, t2] (m/s)."""
    s0, s1, s2 = rows_dot(J, c, u, trees, t0, t1)
    return s0 + bias[c, 0], s1, s2
