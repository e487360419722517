"""Sample designs (uniforms per world, replayable from (seed, index)) and physical inertia sampling.

Designs: "random" gives world i the uniforms of Generator(SeedSequence([seed, i])); "saltelli"
groups worlds in blocks of d + 2 (A, B, and A with column j from B, j = 0..d-1; Saltelli 2010),
block k drawn from SeedSequence([seed, k]), so first-order Sobol indices can be estimated.

Inertias are moved in log-Cholesky coordinates (Rucker and Wensing 2022): the pseudo-inertia
J = U U^T with U = e^alpha [[e^d1, s12, s13, t1], [0, e^d2, s23, t2], [0, 0, e^d3, t3], [0, 0, 0, 1]].
Every real theta = (alpha, d1, d2, d3, s12, s23, s13, t1, t2, t3) gives a positive definite J,
so every sample is a physical rigid body (positive mass, triangle inequality) without rejection.
In these coordinates m = e^(2 alpha), the centre of mass is t, and the shape of the mass
distribution about the centre of mass is (d, s).
"""

from __future__ import annotations

import numpy as np

from ..model.inertia import pseudo_inertia

Array = np.ndarray

SHAPE_COORDINATES = ("d1", "d2", "d3", "s12", "s23", "s13")


def design_size(n: int, d: int, design: str) -> int:
    """Worlds to run for at least n with this design (Saltelli: whole blocks of d + 2)."""
    if design == "saltelli":
        block = d + 2
        return -(-n // block) * block
    return n


def uniforms(seed: int, index: int, d: int, design: str = "random") -> Array:
    """The uniforms (d,) of world `index`: a pure function of (seed, index, d, design)."""
    if design == "random":
        return np.random.default_rng(np.random.SeedSequence([seed, index])).random(d)
    k, j = divmod(index, d + 2)
    ab = np.random.default_rng(np.random.SeedSequence([seed, k, 0x5A17])).random(2 * d)
    A, B = ab[:d], ab[d:]
    if j == 0:
        return A
    if j == 1:
        return B
    row = A.copy()
    row[j - 2] = B[j - 2]
    return row


def world_seed(seed: int, index: int) -> int:
    """The seed of world `index`'s own randomness (sensor noise, ...), 32 bits."""
    return int(np.random.SeedSequence([seed, index, 0xC0FFEE]).generate_state(1)[0])


def log_cholesky(phi: Array) -> Array:
    """theta (10,) of one body's standard parameters phi (10,) (mass must be positive)."""
    J = pseudo_inertia(phi)
    P = np.eye(4)[::-1]
    L = np.linalg.cholesky(P @ J @ P)  # P J P = L L^T  =>  J = (P L P)(P L P)^T, P L P upper triangular
    U = P @ L @ P
    alpha = np.log(U[3, 3])
    U = U / U[3, 3]
    return np.array([alpha, np.log(U[0, 0]), np.log(U[1, 1]), np.log(U[2, 2]), U[0, 1], U[1, 2], U[0, 2],
                     U[0, 3], U[1, 3], U[2, 3]])


def from_log_cholesky(theta: Array) -> Array:
    """Standard parameters phi (10,) of theta (10,): always a physical body."""
    a, d1, d2, d3, s12, s23, s13, t1, t2, t3 = theta
    U = np.exp(a) * np.array([[np.exp(d1), s12, s13, t1], [0.0, np.exp(d2), s23, t2],
                              [0.0, 0.0, np.exp(d3), t3], [0.0, 0.0, 0.0, 1.0]])
    J = U @ U.T
    m, h, S = J[3, 3], J[:3, 3], J[:3, :3]
    I = np.trace(S) * np.eye(3) - S
    return np.array([m, h[0], h[1], h[2], I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]])


def length_scale(theta: Array) -> float:
    """A body's length scale (m) in log-Cholesky coordinates: exp(mean(d)), for the shear terms."""
    return float(np.exp(np.mean(theta[1:4])))
