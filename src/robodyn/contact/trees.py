"""Linear algebra on the mass matrix's trees (M is block diagonal over root subtrees) and the
contact velocities of the rigid-contact solvers: U_c = J_c u + (b_c, 0, 0), u = u_free + sum_c Y_c^T lambda_c
with Y_c = M^-1 J_c^T (cap, 3, nv)."""

from __future__ import annotations

import math

from ..kernels.spatial import jit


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
def solve_tree(L, lo, hi, x):
    """x[lo:hi] = (L L^T)^-1 x[lo:hi] for one tree's factor."""
    for i in range(lo, hi):
        s = x[i]
        for k in range(lo, i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(hi - 1, lo - 1, -1):
        s = x[i]
        for k in range(i + 1, hi):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]


@jit
def tree_dot(a, b, trees, t0, t1):
    """a . b over the DoFs of trees t0 and t1 (-1: none)."""
    s = 0.0
    for t in (t0, t1):
        if t >= 0:
            for j in range(trees[t, 0], trees[t, 1]):
                s += a[j] * b[j]
    return s


@jit
def tree_axpy(a, x, y, trees, t0, t1):
    """y += a x over the DoFs of trees t0 and t1."""
    for t in (t0, t1):
        if t >= 0:
            for j in range(trees[t, 0], trees[t, 1]):
                y[j] += a * x[j]


@jit
def velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u):
    """u = u_free + sum_c Y_c^T lambda_c."""
    for j in range(u.shape[0]):
        u[j] = ufree[j]
    for c in range(n):
        for r in range(3):
            tree_axpy(lam[c, r], Y[c, r], u, trees, ctree[c, 0], ctree[c, 1])


@jit
def local_velocity(c, J, u, bias, trees, t0, t1):
    return (tree_dot(J[c, 0], u, trees, t0, t1) + bias[c, 0], tree_dot(J[c, 1], u, trees, t0, t1),
            tree_dot(J[c, 2], u, trees, t0, t1))
