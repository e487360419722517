"""Physically consistent parameters: every body's pseudo-inertia positive definite.

The pseudo-inertia J = [[Sigma, h], [h^T, m]], Sigma = 1/2 tr(I) 1 - I (Wensing, Kim and Slotine
2017), is positive definite exactly when the body is physical (positive mass, and an inertia
that a density could produce: triangle inequalities included). The log-Cholesky factorisation
(Rucker and Wensing 2022) J = U U^T with

    U = e^alpha [[e^d1, s12, s13, t1], [0, e^d2, s23, t2], [0, 0, e^d3, t3], [0, 0, 0, 1]]

maps any theta = (alpha, d1, d2, d3, s12, s23, s13, t1, t2, t3) to a physical body, so a
constrained fit becomes an unconstrained nonlinear least-squares problem in theta.
"""

from __future__ import annotations

import numpy as np

from ..model.inertia import pseudo_inertia

Array = np.ndarray


def _factor(theta: Array) -> Array:
    """U (..., 4, 4) of log-Cholesky parameters (..., 10)."""
    th = np.asarray(theta, dtype=float)
    alpha, d1, d2, d3, s12, s23, s13, t1, t2, t3 = np.moveaxis(th, -1, 0)
    U = np.zeros(th.shape[:-1] + (4, 4))
    U[..., 0, 0], U[..., 0, 1], U[..., 0, 2], U[..., 0, 3] = np.exp(d1), s12, s13, t1
    U[..., 1, 1], U[..., 1, 2], U[..., 1, 3] = np.exp(d2), s23, t2
    U[..., 2, 2], U[..., 2, 3] = np.exp(d3), t3
    U[..., 3, 3] = 1.0
    return U * np.exp(alpha)[..., None, None]


def _pseudo_to_parameters(J: Array) -> Array:
    """Standard parameters (..., 10) of pseudo-inertias (..., 4, 4) (linear)."""
    S = J[..., :3, :3]
    I = np.trace(S, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) - S
    out = np.empty(J.shape[:-2] + (10,))
    out[..., 0] = J[..., 3, 3]
    out[..., 1:4] = J[..., :3, 3]
    out[..., 4], out[..., 5], out[..., 6] = I[..., 0, 0], I[..., 0, 1], I[..., 1, 1]
    out[..., 7], out[..., 8], out[..., 9] = I[..., 0, 2], I[..., 1, 2], I[..., 2, 2]
    return out


def theta_to_parameters(theta: Array) -> Array:
    """Standard parameters (..., 10) of log-Cholesky parameters (..., 10)."""
    U = _factor(theta)
    return _pseudo_to_parameters(U @ np.swapaxes(U, -1, -2))


# position in U of each log-Cholesky parameter after alpha (d1, d2, d3 on the diagonal)
_ENTRIES = ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))


def theta_jacobian(theta: Array) -> Array:
    """d phi / d theta (nb, 10, 10) for log-Cholesky parameters theta (nb, 10)."""
    th = np.asarray(theta, dtype=float)
    U = _factor(th)
    e = np.exp(th[:, 0])
    dU = np.zeros(th.shape[:1] + (10, 4, 4))
    dU[:, 0] = U  # d/d alpha
    for k, (r, c) in enumerate(_ENTRIES, start=1):
        dU[:, k, r, c] = e * (np.exp(th[:, k]) if k <= 3 else 1.0)
    dJ = dU @ np.swapaxes(U, -1, -2)[:, None] + U[:, None] @ np.swapaxes(dU, -1, -2)
    return np.swapaxes(_pseudo_to_parameters(dJ), -1, -2)


def parameters_to_theta(phi: Array, floor: float = 1e-9) -> Array:
    """Log-Cholesky parameters of a physical body (a non-physical one is first made positive
    definite by raising the pseudo-inertia's eigenvalues to `floor` times its largest)."""
    J = pseudo_inertia(np.asarray(phi, dtype=float))
    w, V = np.linalg.eigh(J)
    w = np.maximum(w, floor * max(w.max(), 1e-12))
    J = (V * w) @ V.T
    # J = U U^T with U upper triangular: the Cholesky factor of the flipped matrix
    P = np.eye(4)[::-1]
    L = np.linalg.cholesky(P @ J @ P)
    U = P @ L @ P
    alpha = np.log(U[3, 3])
    U = U / U[3, 3]
    return np.array([alpha, np.log(U[0, 0]), np.log(U[1, 1]), np.log(U[2, 2]), U[0, 1], U[1, 2], U[0, 2],
                     U[0, 3], U[1, 3], U[2, 3]])


def is_physical(phi: Array, tol: float = 1e-10) -> bool:
    """Every body's pseudo-inertia positive semidefinite (to tol relative to its size)."""
    J = pseudo_inertia(np.asarray(phi, dtype=float).reshape(-1, 10))
    for Jb in J:
        w = np.linalg.eigvalsh(Jb)
        if w[0] < -tol * max(abs(w).max(), 1e-12):
            return False
    return True
