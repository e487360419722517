"""A serial chain written as a product of elementary factors, with exact parameter derivatives.

    T(q, p) = F_1 F_2 ... F_M,   each F_k one of
        fixed      a constant 4x4 transform
        joint      Rot(u, q_j) or Trans(u, q_j): the motion of joint coordinate j, unit axis u
        parameter  Rot(u, p_j) or Trans(u, p_j): error parameter j

A parameter factor is a one-parameter subgroup, so its derivative is exact at any value: moving
p_j moves everything after the factor by the unit twist of u at the frame A just after it. For
the end point x (world coordinates) and a small world-axes rotation vector phi of the end frame:

    rotation:     dx/dp_j = (R_A u) x (x - o_A),   dphi/dp_j = R_A u
    translation:  dx/dp_j = R_A u,                 dphi/dp_j = 0

Factors are numpy arrays; a batch of N configurations is evaluated at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..model.spatial import skew

Array = np.ndarray

FIXED, JOINT, PARAMETER = "fixed", "joint", "parameter"


@dataclass(frozen=True)
class Factor:
    """One factor of a chain: kind FIXED (matrix), JOINT or PARAMETER (axis, prismatic, index)."""

    kind: str
    matrix: Array | None = None
    axis: Array | None = None
    prismatic: bool = False
    index: int = -1


def fixed(T: Array) -> Factor:
    return Factor(FIXED, matrix=np.asarray(T, dtype=float))


def joint(axis: Array, prismatic: bool, index: int) -> Factor:
    return Factor(JOINT, axis=np.asarray(axis, dtype=float), prismatic=bool(prismatic), index=int(index))


def parameter(axis: Array, prismatic: bool, index: int) -> Factor:
    return Factor(PARAMETER, axis=np.asarray(axis, dtype=float), prismatic=bool(prismatic), index=int(index))


def elementary(axis: Array, prismatic: bool, value: ArrayLike) -> Array:
    """Rot(axis, value) or Trans(axis, value) as 4x4 (value scalar) or (N, 4, 4) (value (N,))."""
    v = np.asarray(value, dtype=float)
    T = np.zeros(v.shape + (4, 4))
    T[..., 3, 3] = 1.0
    u = np.asarray(axis, dtype=float)
    if prismatic:
        T[..., 0, 0] = T[..., 1, 1] = T[..., 2, 2] = 1.0
        T[..., :3, 3] = v[..., None] * u
        return T
    K = skew(u)
    s, c = np.sin(v)[..., None, None], (1.0 - np.cos(v))[..., None, None]
    T[..., :3, :3] = np.eye(3) + s * K + c * (K @ K)
    return T


def product(factors: list[Factor], p: Array) -> Array:
    """The constant 4x4 product of fixed and parameter factors at parameters p."""
    T = np.eye(4)
    for f in factors:
        if f.kind == FIXED:
            T = T @ f.matrix
        elif f.kind == PARAMETER:
            T = T @ elementary(f.axis, f.prismatic, p[f.index])
        else:
            raise ValueError("product() of a segment that contains a joint")
    return T


def _merged(factors: list[Factor]) -> list[Factor]:
    """Consecutive fixed factors multiplied into one."""
    out: list[Factor] = []
    for f in factors:
        if f.kind == FIXED and out and out[-1].kind == FIXED:
            out[-1] = fixed(out[-1].matrix @ f.matrix)
        else:
            out.append(f)
    return out


class Chain:
    """A product of factors over `n_parameters` parameters and joint coordinates of width nq."""

    def __init__(self, factors: list[Factor], n_parameters: int):
        self.factors = _merged(list(factors))
        self.n_parameters = int(n_parameters)

    def evaluate(self, Q: Array, p: Array, derivatives: bool = True) -> Array | tuple[Array, Array, Array]:
        """End poses E (N, 4, 4) and, with derivatives, dx/dp (N, 3, n) and dphi/dp (N, 3, n).

        Q: (N, nq) joint coordinates (rad or m); p: (n,) parameters (m or rad).
        """
        Q = np.asarray(Q, dtype=float)
        n = Q.shape[0]
        A = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
        if derivatives:
            dirs = np.zeros((n, 3, self.n_parameters))
            origins = np.zeros((n, 3, self.n_parameters))
            rot = np.zeros(self.n_parameters, dtype=bool)
        for f in self.factors:
            if f.kind == FIXED:
                A = A @ f.matrix
            elif f.kind == JOINT:
                A = A @ elementary(f.axis, f.prismatic, Q[:, f.index])
            else:
                A = A @ elementary(f.axis, f.prismatic, p[f.index])
                if derivatives:
                    j = f.index
                    dirs[:, :, j] = A[:, :3, :3] @ f.axis
                    origins[:, :, j] = A[:, :3, 3]
                    rot[j] = not f.prismatic
        if not derivatives:
            return A
        x = A[:, :3, 3]
        lever = x[:, :, None] - origins
        dx = np.where(rot, np.cross(dirs, lever, axis=1), dirs)  # zero for parameters not in the chain
        dphi = np.where(rot, dirs, 0.0)
        return A, dx, dphi
