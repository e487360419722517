"""Candidate contacts for planning through contact: a point (or sphere) on one body against a plane
on another body or the world, written symbolically so that gaps, velocities and forces have
exact derivatives for the NLP.

For a point p (the sphere's centre, radius r) on frame A and a plane through o with outward unit
normal n and tangent t, both fixed on frame B (world coordinates at configuration q):

    gap         phi(q)   = n . (p - o) - r                        (m; >= 0 is apart)
    contact point c(q)   = p - r n
    velocities  psi_n, psi_t = n . (J_A(c) - J_B(c)) v,  t . (...)  (m/s; J_X(c): the Jacobian of the
                         material point of X at c, so the velocity of A's point relative to B's)
    forces      Q_c(q, lambda_n, lambda_t) = (J_A(c) - J_B(c))^T (lambda_n n + lambda_t t)  (generalised, N m or N)

lambda_n (N) pushes A away from B along n, lambda_t (N) acts on A along t (and the opposite on
B). Planar problems use one tangent (the x-z plane: t in it), so the friction cone is exactly
the two edges +t and -t.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..errors import DataError
from ..model.model import Model
from .symbolic import frame_transform

Array = np.ndarray


@dataclass(frozen=True)
class PointOnPlane:
    """A candidate contact: a sphere of `radius` (m, 0 for a point) at `point` in frame `point_frame`
    against the plane through `origin` with outward `normal` and friction direction `tangent`, in
    frame `plane_frame` (None: the world), Coulomb coefficient `mu`. With `extent`, the plane is
    a face of that half-length along the tangent: force acts only where |s| <= extent, s the contact
    point's coordinate along the tangent from the origin (the gap stays that of the whole plane)."""

    name: str
    point_frame: str | None
    point: tuple[float, float, float]
    plane_frame: str | None
    origin: tuple[float, float, float]
    normal: tuple[float, float, float]
    tangent: tuple[float, float, float]
    mu: float
    radius: float = 0.0
    extent: float | None = None  # half-length (m) of the face along the tangent; None: unbounded

    def check(self, model: Model) -> None:
        """ModelError for a frame not in `model`, DataError for non-orthonormal normal and tangent or negative mu,
        radius."""
        for f in (self.point_frame, self.plane_frame):
            if f is not None:
                model.frame_id(f)  # ModelError naming the frame
        n, t = np.asarray(self.normal, float), np.asarray(self.tangent, float)
        if abs(np.linalg.norm(n) - 1) > 1e-9 or abs(np.linalg.norm(t) - 1) > 1e-9 or abs(n @ t) > 1e-9:
            raise DataError(f"contact {self.name!r}: normal and tangent must be orthogonal unit vectors")
        if not (np.isfinite(self.mu) and self.mu >= 0 and self.radius >= 0):
            raise DataError(f"contact {self.name!r}: mu and radius must be non-negative, got {self.mu}, {self.radius}")


def _pose(model: Model, q, frame: str | None):
    if frame is None:
        return ca.DM.eye(3), ca.DM.zeros(3)
    return frame_transform(model, q, frame)


def _material_jacobian(model: Model, q, frame: str | None, c):
    """Jacobian (3, nv) of the point of `frame`'s body that is at world point c (c held fixed in the body)."""
    if frame is None:
        return ca.SX.zeros(3, model.nv)
    R, p = _pose(model, q, frame)
    local = ca.SX.sym("local", 3)
    J = ca.jacobian(p + R @ local, q)
    return ca.substitute(J, local, R.T @ (c - p))


def kinematics(model: Model, contact: PointOnPlane, q) -> tuple:
    """(phi, n (3,), t (3,), J_rel (3, nv), s) of one contact at symbolic q (SX)."""
    Ra, pa = _pose(model, q, contact.point_frame)
    Rb, pb = _pose(model, q, contact.plane_frame)
    p = pa + Ra @ ca.DM(contact.point)
    n, t = Rb @ ca.DM(contact.normal), Rb @ ca.DM(contact.tangent)
    o = pb + Rb @ ca.DM(contact.origin)
    phi = ca.dot(n, p - o) - contact.radius
    c = p - contact.radius * n
    J = _material_jacobian(model, q, contact.point_frame, c) - _material_jacobian(model, q, contact.plane_frame, c)
    return phi, n, t, J, ca.dot(t, c - o)


def contact_function(model: Model, contacts: list[PointOnPlane]) -> ca.Function:
    """f(q, v, lambda_n, lambda_t) -> (phi, psi_n, psi_t (nc,) each, Q_c (nv,), s (nc,)) as an SX Function."""
    nc = len(contacts)
    q, v = ca.SX.sym("q", model.nv), ca.SX.sym("v", model.nv)
    ln, lt = ca.SX.sym("lambda_n", nc), ca.SX.sym("lambda_t", nc)
    phis, psin, psit, faces, Qc = [], [], [], [], ca.SX.zeros(model.nv)
    for j, c in enumerate(contacts):
        phi, n, t, J, s = kinematics(model, c, q)
        phis.append(phi)
        faces.append(s)
        psin.append(ca.dot(n, J @ v))
        psit.append(ca.dot(t, J @ v))
        Qc = Qc + J.T @ (ln[j] * n + lt[j] * t)
    return ca.Function("contacts", [q, v, ln, lt], [ca.vertcat(*phis), ca.vertcat(*psin), ca.vertcat(*psit), Qc,
                                                    ca.vertcat(*faces)],
                       ["q", "v", "lambda_n", "lambda_t"], ["phi", "psi_n", "psi_t", "Q_c", "s"])


def evaluate(model: Model, contacts: list[PointOnPlane], q: ArrayLike, v: ArrayLike, ln: ArrayLike,
             lt: ArrayLike) -> tuple[Array, ...]:
    """Numeric (phi, psi_n, psi_t, Q_c, s) at knots: q, v (K, nv), ln, lt (K, nc) -> (K, nc) x 3, (K, nv), (K, nc)."""
    f = contact_function(model, contacts)
    K = np.shape(q)[0]
    out = f.map(K)(np.asarray(q).T, np.asarray(v).T, np.asarray(ln).T, np.asarray(lt).T)
    return tuple(np.asarray(x).T for x in out)


def numeric_kinematics(model: Model, contact: PointOnPlane, q: Array, v: Array) -> tuple[float, float, float, Array]:
    """(phi, psi_n, psi_t, J_rel (3, nv)) at one numeric (q, v) from robodyn's own kinematics
    (frame_pose, frame_jacobian): the independent check of `kinematics`."""
    from ..kinematics import frame_jacobian, frame_pose

    def pose(frame):
        return np.eye(4) if frame is None else frame_pose(model, q, frame)

    def point_jacobian(frame, c):
        if frame is None:
            return np.zeros((3, model.nv))
        J = frame_jacobian(model, q, frame, reference="aligned")  # origin velocity and angular velocity, world axes
        r = c - frame_pose(model, q, frame)[:3, 3]
        return J[:3] - np.cross(r, J[3:].T).T  # v_c = v_o + w x r = v_o - r x w

    Ta, Tb = pose(contact.point_frame), pose(contact.plane_frame)
    p = Ta[:3, :3] @ np.asarray(contact.point) + Ta[:3, 3]
    n, t = Tb[:3, :3] @ np.asarray(contact.normal), Tb[:3, :3] @ np.asarray(contact.tangent)
    o = Tb[:3, :3] @ np.asarray(contact.origin) + Tb[:3, 3]
    c = p - contact.radius * n
    J = point_jacobian(contact.point_frame, c) - point_jacobian(contact.plane_frame, c)
    return float(n @ (p - o) - contact.radius), float(n @ J @ v), float(t @ J @ v), J
