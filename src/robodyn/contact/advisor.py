"""The stability advisor of soft contact: before a run, the largest stable step and the resting
penetration for the law's stiffness and damping and the bodies that can be in contact.

For each movable geometry the advisor puts isotropic springs (normal and tangential: stiffness
k, damping b, linearised for Hunt-Crossley) at its up to four lowest extreme points along gravity
(a box's bottom corners, a capsule's ends, a sphere's centre) and finds the largest dt for which
semi-implicit Euler on M x'' + C x' + K x = 0 (K = sum k J^T J, C = sum b J^T J over those points,
J the point Jacobians (3, nv)) has spectral radius <= 1, by bisection on the iteration matrix.
In a scene with several moving bodies one may rest on others: a chain of bodies on springs has a
fastest mode up to 4 times stiffer per unit mass, so M^-1 is scaled by STACKING there. The contacts
the model already has at q are assembled for the whole model as well (exact for a resting stack),
and the smaller step wins. The smallest effective mass, 1 / lambda_max(J M^-1 J^T), is reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..dynamics import mass_matrix
from ..kinematics import forward_kinematics
from ..model.model import Model
from .jacobian import point_jacobian
from .scene import collision_geometries
from .soft import SoftContact

if TYPE_CHECKING:
    from robodyn.model.model import Geometry

SAFETY = 1.0  # fraction of the stable step beyond which simulate warns
STACKING = 4.0  # M^-1 scale for bodies that may rest on other moving bodies: a chain's fastest mode


def extreme_points(g: Geometry) -> np.ndarray:
    """(m, 3) points of a geometry in its own frame where a contact can sit."""
    if g.kind == "box":
        h = 0.5 * np.asarray(g.size)
        return np.array([[sx * h[0], sy * h[1], sz * h[2]] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    if g.kind in ("capsule", "cylinder"):
        r, half = g.size[0], 0.5 * g.size[1]
        pts = [[0, 0, -half], [0, 0, half]]
        if g.kind == "cylinder":
            pts += [[sx * r, sy * r, sz * half] for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)) for sz in (-1, 1)]
        return np.array(pts, dtype=float)
    return np.zeros((1, 3))


def semi_implicit_stable_step(Minv_K: np.ndarray, Minv_C: np.ndarray, upper: float = 1.0) -> float:
    """Largest h (s) with spectral radius <= 1 of semi-implicit Euler's step on x'' = -A x - B x'
    (A = M^-1 K, B = M^-1 C), by bisection (relative 1e-2)."""
    n = Minv_K.shape[0]
    eye = np.eye(n)

    def stable(h: float):
        S = np.block([[eye - h * h * Minv_K, h * (eye - h * Minv_C)], [-h * Minv_K, eye - h * Minv_C]])
        return np.abs(np.linalg.eigvals(S)).max() <= 1.0 + 1e-9

    lo, hi = 0.0, upper
    if stable(hi):
        return math.inf
    while hi - lo > 1e-2 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


@dataclass
class ContactAdvice:
    """What the advisor found: `stable_dt` (s), the largest stable step of semi-implicit Euler, set by
    the geometry `lightest_geometry`; its smallest effective mass (kg) at a contact point."""

    stiffness: float
    damping: float
    effective_mass: float  # kg, the smallest over the movable geometries
    lightest_geometry: str
    stable_dt: float
    resting_penetration: dict[str, float] = field(default_factory=dict)  # body -> m under its own weight
    initial_penetration: list[tuple[str, str, float]] = field(default_factory=list)  # pairs deeper than expected

    def warnings(self, dt: float) -> list[str]:
        """The warnings for a step of `dt` s: beyond the stable step, bodies starting deep in each other."""
        out = []
        if dt > SAFETY * self.stable_dt:
            out.append(f"dt = {dt:g} s is beyond the soft contact's stable step: {self.stable_dt:.3g} s for "
                       f"stiffness {self.stiffness:g} N/m, damping {self.damping:g} N s/m and the effective mass "
                       f"{self.effective_mass:.3g} kg at geometry {self.lightest_geometry!r}; lower dt, the "
                       "stiffness or the damping")
        for a, b, depth in self.initial_penetration:
            out.append(f"geometries {a!r} and {b!r} start {depth * 1e3:.3g} mm deep in each other")
        return out

    def summary(self) -> str:
        """The law, the smallest effective mass, the largest stable step and the resting penetrations."""
        lines = [f"soft contact: k = {self.stiffness:g} N/m, b = {self.damping:g} N s/m",
                 f"smallest effective mass {self.effective_mass:.4g} kg (geometry {self.lightest_geometry!r})",
                 f"largest stable dt (semi-implicit Euler) {self.stable_dt:.4g} s"]
        lines += [f"resting penetration of {b!r} under its weight on one contact: {d * 1e3:.4g} mm"
                  for b, d in self.resting_penetration.items()]
        return "\n".join(lines)


def advise(model: Model, contact: SoftContact, q: ArrayLike | None = None) -> ContactAdvice:
    """The advice for `model` at configuration q (default: its initial configuration)."""
    q = model.initial_configuration() if q is None else np.asarray(q, dtype=float)
    Minv = np.linalg.inv(mass_matrix(model, q)) if model.nv else np.zeros((0, 0))
    poses = forward_kinematics(model, q).bodies
    down = model.gravity / max(np.linalg.norm(model.gravity), 1e-12)
    weight = float(np.linalg.norm(model.gravity))
    worst = (math.inf, math.inf, "", contact.stiffness, contact.damping)  # (dt, mass, name, k, b)
    seen = {}  # free bodies alike in shape, inertia and contact values give the same answer
    movable = {model.geometries[k].body for k in collision_geometries(model) if model.geometries[k].body >= 0}
    stacking = len(movable) > 1  # a body may come to rest on other moving bodies
    h_contact, in_contact, touching, m_contact = in_contact_step(model, contact, q, Minv, weight)
    for k in collision_geometries(model):
        g = model.geometries[k]
        if g.body < 0 or g.kind == "plane" or k in touching:
            continue
        alone = model.joint_types[g.body] == "free" and model.parents[g.body] < 0 and \
            sum(h.body == g.body for h in model.geometries) == 1
        key = (g.kind, g.size, g.placement.tobytes(), model.inertial[g.body].tobytes(), g.stiffness, g.damping)
        if alone and key in seen:
            continue
        kn = contact.stiffness if g.stiffness is None else g.stiffness
        bn = contact.damping if g.damping is None else g.damping
        kn, bn, _ = contact.linearised(kn, bn, weight * max(model.inertial[g.body, 0], 1e-12))
        kt = kn if contact.tangential_stiffness is None else contact.tangential_stiffness
        bt = bn if contact.tangential_damping is None else contact.tangential_damping
        pts = g.placement[:3, :3] @ extreme_points(g).T + g.placement[:3, 3:4]  # (3, m) body frame
        height = (poses[g.body][:3, :3] @ pts).T @ down
        Js = [point_jacobian(model, q, g.body, pts[:, i]) for i in np.argsort(-height)[:4]]
        dofs = np.flatnonzero(np.any(np.abs(np.vstack(Js)) > 0, axis=0))
        if not dofs.size:
            continue
        stiff = np.diag([kn, kt, kt])  # isotropic enough: the normal and both tangents
        damp = np.diag([bn, bt, bt])
        K = sum(J[:, dofs].T @ stiff @ J[:, dofs] for J in Js)
        C = sum(J[:, dofs].T @ damp @ J[:, dofs] for J in Js)
        sub = Minv[np.ix_(dofs, dofs)] * (STACKING if stacking else 1.0)
        h = semi_implicit_stable_step(sub @ K, sub @ C)
        mass = min(1.0 / max(np.linalg.eigvalsh(J @ Minv @ J.T).max(), 1e-300) for J in Js)
        if alone:
            seen[key] = h
        if h < worst[0]:
            worst = (h, mass, g.name, kn, bn)
    resting = {}
    for i, name in enumerate(model.body_names):
        if model.joint_types[i] == "free" and any(g.body == i for g in model.geometries):
            resting[name] = contact.linearised(contact.stiffness, contact.damping, weight * model.inertial[i, 0])[2]
    if h_contact < worst[0]:
        worst = (h_contact, m_contact, in_contact, contact.stiffness, contact.damping)
    advice = ContactAdvice(worst[3], worst[4], worst[1], worst[2], worst[0], resting)
    advice.initial_penetration = deep_pairs(model, q, resting)
    return advice


def in_contact_step(model: Model, contact: SoftContact, q: ArrayLike, Minv: np.ndarray,
                    weight: float) -> tuple[float, str, set[int], float]:
    """Stable step of the whole model with springs at the contacts it has at q (within 1 mm), a
    geometry in contact, the geometries in contact and the smallest effective mass (kg) at those
    contacts: exact for a scene at rest (a stack couples its bodies)."""
    from .detection import detect_contacts

    found = detect_contacts(model, q, margin=1e-3)
    if not len(found) or not model.nv:
        return math.inf, "", set(), math.inf
    K, C = np.zeros((model.nv, model.nv)), np.zeros((model.nv, model.nv))
    heavy = weight * max(model.inertial[:, 0].max(), 1e-12)
    kn, bn, _ = contact.linearised(contact.stiffness, contact.damping, heavy)
    kt = kn if contact.tangential_stiffness is None else contact.tangential_stiffness
    bt = bn if contact.tangential_damping is None else contact.tangential_damping
    poses = forward_kinematics(model, q).bodies
    lightest = math.inf
    for (a, b), x in zip(found.geometry, found.point):
        J = np.zeros((3, model.nv))
        for sign, g in ((1.0, b), (-1.0, a)):
            body = model.geometries[g].body
            if body >= 0:
                T = poses[body]
                J += sign * point_jacobian(model, q, body, T[:3, :3].T @ (x - T[:3, 3]))
        lightest = min(lightest, 1.0 / max(np.linalg.eigvalsh(J @ Minv @ J.T).max(), 1e-300))
        K += max(kn, kt) * J.T @ J
        C += max(bn, bt) * J.T @ J
    dofs = np.flatnonzero(np.any(K != 0, axis=0))
    sub = Minv[np.ix_(dofs, dofs)]
    h = semi_implicit_stable_step(sub @ K[np.ix_(dofs, dofs)], sub @ C[np.ix_(dofs, dofs)])
    moving = [g for g in found.geometry.ravel().tolist() if model.geometries[g].body >= 0]
    return h, model.geometries[moving[0]].name if moving else "", set(found.geometry.ravel().tolist()), lightest


def deep_pairs(model: Model, q: ArrayLike, resting: dict) -> list[tuple[str, str, float]]:
    """Geometry pairs that start deeper than 10x the deepest resting penetration (at least 1 mm)."""
    from .detection import detect_contacts

    limit = max(10 * max(resting.values(), default=0.0), 1e-3)
    found = detect_contacts(model, q)
    out, seen = [], set()
    for (a, b), gap in zip(found.geometry.tolist(), found.gap.tolist()):
        if -gap > limit and (a, b) not in seen:
            seen.add((a, b))
            out.append((model.geometries[a].name, model.geometries[b].name, -gap))
    return out
