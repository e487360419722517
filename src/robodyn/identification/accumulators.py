"""Accumulators of the least-squares regression tau = W phi_b, a chunk of samples at a time.

NormalAccumulator sums the normal equations per joint (fast, exact per-joint residuals);
QRAccumulator keeps an incremental QR of [W | y] (robust=True: never forms W^T W). Both give a
Problem |R x - z|^2 + rss that the estimators solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.linalg.blas import dsyrk

Array = np.ndarray


class NormalAccumulator:
    """Per-joint sums over the regressor's full columns, G_j = sum Y_j^T Y_j, b_j = sum Y_j^T y_j,
    yy_j = sum y_j^2 (BLAS, fast, no copy of the base columns); `problem(columns)` gives R, z, rss
    as for a QR, and exact per-joint residuals without a second pass over the data.

    R is the Cholesky factor of the column-equilibrated W^T W (scaled back), so |R x - z|^2 is
    the residual sum of squares up to a constant. Squaring the condition number is harmless for
    well-excited data (cond(W) = 1e4 leaves about 8 correct digits); robust=True on the
    estimators selects QRAccumulator, which never forms W^T W.
    """

    def __init__(self, p: int, n: int, support: list[Array] | None = None):
        self.U, self.b = np.zeros((n, p, p)), np.zeros((n, p))  # U: the upper triangles of G_j
        self.yy, self.count = np.zeros(n), np.zeros(n)
        # the columns that can be nonzero in joint j's rows (a joint moves only its subtree): the
        # sums skip the rest, a few times fewer operations on a serial arm
        self.support = [np.arange(p)] * n if support is None else [np.asarray(c) for c in support]
        self.blocks = [np.ix_(c, c) for c in self.support]

    def add(self, Y: Array, y: Array, used: Array) -> None:
        """Y (c, n, p) and y (c, n), already weighted; used (c, n) marks the equations that count."""
        for j, cols in enumerate(self.support):
            Yj = Y[:, j, cols]  # a contiguous copy of the columns that can be nonzero
            self.U[j][self.blocks[j]] += dsyrk(1.0, Yj.T, trans=0, lower=0)  # the upper triangle of Yj^T Yj
            self.b[j, cols] += Yj.T @ y[:, j]
            self.yy[j] += float(y[:, j] @ y[:, j])
            self.count[j] += float(used[:, j].sum())

    @property
    def G(self) -> Array:
        """G_j = sum Y_j^T Y_j (n, p, p)."""
        diag = np.einsum("jii->ji", self.U)
        G = self.U + np.swapaxes(self.U, 1, 2)
        G[:, np.arange(G.shape[1]), np.arange(G.shape[1])] = diag
        return G

    def problem(self, columns: Array) -> "Problem":
        ix = np.ix_(columns, columns)
        full = self.G
        G, b = full.sum(axis=0)[ix], self.b.sum(axis=0)[columns]
        d = np.sqrt(np.maximum(np.diag(G), 1e-300))
        Gs, ridge = G / np.outer(d, d), 0.0
        while True:
            try:
                L = np.linalg.cholesky(Gs + ridge * np.eye(len(columns)))
                break
            except np.linalg.LinAlgError:
                ridge = max(10 * ridge, 1e-15)
        R = L.T * d[None, :]
        z = scipy.linalg.solve_triangular(R.T, b, lower=True)
        rss = max(float(self.yy.sum() - z @ z), 0.0)
        Gj, bj = full[(slice(None),) + ix], self.b[:, columns]
        per_joint = lambda x: np.maximum(self.yy - 2 * bj @ x + np.einsum("i,jik,k->j", x, Gj, x), 0.0)  # noqa: E731
        return Problem(R, z, rss, int(self.count.sum()), per_joint, self.count.copy(), G)


@dataclass
class Problem:
    """A least-squares problem |R x - z|^2 + rss over `rows` equations; per_joint(x) gives each
    joint's weighted residual sum of squares when known (None: compute from the data)."""

    R: Array
    z: Array
    rss: float
    rows: int
    per_joint: object = None
    counts: Array | None = None
    gram: Array | None = None  # W^T W when accumulated as normal equations (for the rank check)


class QRAccumulator:
    """Incremental QR of [W | y]: R (p x p), z = Q^T y (p,) and the residual sum of squares."""

    def __init__(self, p: int):
        self.p, self.T, self.rows = p, np.zeros((0, p + 1)), 0

    def add(self, W: Array, y: Array) -> None:
        M = np.vstack([self.T, np.column_stack([W, y])])
        self.T = scipy.linalg.qr(M, mode="r", check_finite=False)[0][: self.p + 1]
        self.rows += len(y)

    @property
    def R(self) -> Array:
        return np.triu(self.T[: self.p, : self.p])

    @property
    def z(self) -> Array:
        return self.T[: self.p, self.p]

    @property
    def rss(self) -> float:
        return float(self.T[self.p, self.p] ** 2) if self.T.shape[0] > self.p else 0.0

    def problem(self, columns=None) -> Problem:
        return Problem(self.R, self.z, self.rss, self.rows)
