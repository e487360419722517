"""Standard inertial parameters of rigid bodies: conversions, frame changes and physical checks.

The standard vector of one body is, in Pinocchio's order,
``phi = [m, m*cx, m*cy, m*cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` (kg, kg m, kg m^2), where c is the
centre of mass and I the rotational inertia about the body frame origin, in body coordinates.
"""

from __future__ import annotations

import numpy as np

from .spatial import skew

Array = np.ndarray

PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
# position of each Khalil parameter in the standard (Pinocchio) vector
_KHALIL_FROM_STANDARD = np.array([4, 5, 7, 6, 8, 9, 1, 2, 3, 0])


def inertia_matrix(phi: Array) -> Array:
    """3x3 rotational inertia about the origin from parameter vector(s) phi (..., 10)."""
    phi = np.asarray(phi, dtype=float)
    ixx, ixy, iyy, ixz, iyz, izz = (phi[..., k] for k in range(4, 10))
    return np.stack(
        [np.stack([ixx, ixy, ixz], -1), np.stack([ixy, iyy, iyz], -1), np.stack([ixz, iyz, izz], -1)], -2
    )


def parameters_from_inertia(mass: float, com: Array, inertia_com: Array) -> Array:
    """Standard vector from mass (kg), centre of mass (m) and inertia about the centre of mass."""
    c = np.asarray(com, dtype=float)
    I_o = np.asarray(inertia_com, dtype=float) + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return pack_parameters(mass, mass * c, I_o)


def pack_parameters(mass: float, first_moment: Array, inertia_origin: Array) -> Array:
    """Standard vector from m, h = m c and the inertia about the origin."""
    I = 0.5 * (np.asarray(inertia_origin, dtype=float) + np.asarray(inertia_origin, dtype=float).T)
    h = np.asarray(first_moment, dtype=float)
    return np.array([mass, h[0], h[1], h[2], I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]])


def mass_com_inertia(phi: Array) -> tuple[float, Array, Array]:
    """(mass, centre of mass, inertia about the centre of mass) of one body; com is 0 when m = 0."""
    phi = np.asarray(phi, dtype=float)
    m = float(phi[0])
    c = phi[1:4] / m if m != 0.0 else np.zeros(3)
    I_c = inertia_matrix(phi) - m * (c @ c * np.eye(3) - np.outer(c, c))
    return m, c, I_c


def transform_parameters(phi: Array, R: Array, p: Array) -> Array:
    """Parameters of a body re-expressed in another frame.

    `phi` is given in frame B; frame A holds B with rotation R (A from B) and origin p (in A).
    Returns the parameters about A's origin in A's coordinates. Linear in phi, valid for m = 0.
    """
    phi = np.asarray(phi, dtype=float)
    m, h, I_o = phi[0], phi[1:4], inertia_matrix(phi)
    Rh = R @ h
    P, H = skew(p), skew(Rh)
    I_a = R @ I_o @ R.T - H @ P - P @ H - m * (P @ P)
    return pack_parameters(m, Rh + m * np.asarray(p, dtype=float), I_a)


def transform_matrices(R: Array, p: Array) -> Array:
    """The linear maps (..., 10, 10) of :func:`transform_parameters`: X @ phi == transform_parameters(phi, R, p)
    (to rounding) for rotations R (..., 3, 3) and origins p (..., 3); exactly the identity for (1, 0)."""
    R, p = np.asarray(R, dtype=float), np.asarray(p, dtype=float)
    E = np.eye(10)  # the columns of X are the images of the unit parameter vectors
    R, p = R[..., None, :, :], p[..., None, :]
    m, h, I_o = E[:, 0, None, None], E[:, 1:4], inertia_matrix(E)
    Rh = np.einsum("...ij,...j->...i", R, h)
    P, H = skew(np.broadcast_to(p, Rh.shape)), skew(Rh)
    I_a = R @ I_o @ np.swapaxes(R, -1, -2) - H @ P - P @ H - m * (P @ P)
    I_a = 0.5 * (I_a + np.swapaxes(I_a, -1, -2))
    first = Rh + m[..., 0] * p
    images = np.concatenate([np.broadcast_to(E[:, :1], first.shape[:-1] + (1,)), first,
                             I_a[..., [0, 0, 1, 0, 1, 2], [0, 1, 1, 2, 2, 2]]], axis=-1)
    return np.ascontiguousarray(np.swapaxes(images, -1, -2))


def to_khalil(phi: Array) -> Array:
    """Standard vector(s) (..., 10k) to the SymPyBotics / Khalil order [XX XY XZ YY YZ ZZ MX MY MZ M]."""
    phi = np.asarray(phi, dtype=float)
    blocks = phi.reshape(phi.shape[:-1] + (-1, 10))
    return blocks[..., _KHALIL_FROM_STANDARD].reshape(phi.shape)


def from_khalil(khalil: Array) -> Array:
    """Inverse of to_khalil: Khalil order [XX XY XZ YY YZ ZZ MX MY MZ M] to the standard order."""
    khalil = np.asarray(khalil, dtype=float)
    blocks = khalil.reshape(khalil.shape[:-1] + (-1, 10))
    out = np.empty_like(blocks)
    out[..., _KHALIL_FROM_STANDARD] = blocks
    return out.reshape(khalil.shape)


def pseudo_inertia(phi: Array) -> Array:
    """4x4 pseudo-inertia J = [[0.5 tr(I) 1 - I, h], [h^T, m]] (Wensing et al. 2017)."""
    phi = np.asarray(phi, dtype=float)
    I = inertia_matrix(phi)
    J = np.zeros(phi.shape[:-1] + (4, 4))
    J[..., :3, :3] = 0.5 * np.trace(I, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) - I
    J[..., :3, 3] = phi[..., 1:4]
    J[..., 3, :3] = phi[..., 1:4]
    J[..., 3, 3] = phi[..., 0]
    return J


def physical_violations(phi: Array, allow_massless: bool = False, tol: float = 1e-9) -> list[str]:
    """Reasons why one body's parameters cannot be those of a rigid body (empty when they can).

    Physical means a positive semi-definite pseudo-inertia (Wensing et al. 2017): mass m >= 0, and
    principal moments about the centre of mass that are non-negative and satisfy the triangle
    inequality, within `tol` relative to the body's inertia scale. A point mass (m > 0, zero
    rotational inertia) is physical. m = 0 is reported unless `allow_massless`; even then a
    massless body cannot have a first moment.
    """
    phi = np.asarray(phi, dtype=float)
    if not np.all(np.isfinite(phi)):
        return ["parameters are not finite"]
    m = float(phi[0])
    if m < 0.0:
        return [f"mass {m:g} kg is negative"]
    if m == 0.0:
        if not allow_massless:
            return ["mass 0 kg is not positive"]
        if np.any(np.abs(phi[1:4]) > 0.0):
            return ["mass 0 kg with a nonzero first moment (no centre of mass)"]
        m, I_c = 0.0, inertia_matrix(phi)
        scale = float(np.abs(I_c).max())
    else:
        _, c, I_c = mass_com_inertia(phi)
        scale = max(float(np.abs(inertia_matrix(phi)).max()), m * float(c @ c))
    atol = tol * scale + 1e-300
    eig = np.linalg.eigvalsh(0.5 * (I_c + I_c.T))
    if eig[0] < -atol:
        return ["inertia about the centre of mass is not positive semi-definite "
                f"(principal moments {eig[0]:.4g}, {eig[1]:.4g}, {eig[2]:.4g})"]
    a, b, c3 = eig
    if a + b < c3 - atol:
        return [f"principal moments {a:.4g}, {b:.4g}, {c3:.4g} violate the triangle inequality "
                f"({a:.4g} + {b:.4g} < {c3:.4g})"]
    return []
