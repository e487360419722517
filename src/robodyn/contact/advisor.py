"""The stability advisor of soft contact: before a run, the largest stable step and the resting
penetration for the law's stiffness and damping and the smallest effective mass in contact.

The effective mass of a geometry is 1 / lambda_max(J M^-1 J^T) over its extreme points (box
corners, segment ends, centres), J the point Jacobian (3, nv): the lightest a contact there can
feel. Semi-implicit Euler on m x'' + b x' + k x = 0 is stable for dt < (-c + sqrt(c^2 + 4 w^2)) / w^2
(w^2 = k/m, c = b/m; robodyn.contact.soft.stable_step). Several simultaneous contacts on one body
(a box on its face) stiffen its rocking modes by up to ~1.25 in frequency, so the warning fires at
0.8 of the single-contact limit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..dynamics import mass_matrix
from ..model.model import Model
from .jacobian import point_jacobian
from .scene import collision_geometries
from .soft import SoftContact, stable_step

SAFETY = 0.8  # fraction of the single-contact limit at which simulate warns


def extreme_points(g) -> np.ndarray:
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


@dataclass
class ContactAdvice:
    """What the advisor found; `stable_dt` (s) is the single-contact limit of semi-implicit Euler."""

    stiffness: float
    damping: float
    effective_mass: float  # kg, the smallest over the movable geometries
    lightest_geometry: str
    stable_dt: float
    resting_penetration: dict[str, float] = field(default_factory=dict)  # body -> m under its own weight
    initial_penetration: list[tuple[str, str, float]] = field(default_factory=list)  # pairs deeper than expected

    def warnings(self, dt: float) -> list[str]:
        out = []
        if dt > SAFETY * self.stable_dt:
            out.append(f"dt = {dt:g} s is beyond the soft contact's stable step: {self.stable_dt:.3g} s for "
                       f"stiffness {self.stiffness:g} N/m, damping {self.damping:g} N s/m and the effective mass "
                       f"{self.effective_mass:.3g} kg at geometry {self.lightest_geometry!r} (warning from "
                       f"{SAFETY:g} of it); lower dt or the stiffness")
        for a, b, depth in self.initial_penetration:
            out.append(f"geometries {a!r} and {b!r} start {depth * 1e3:.3g} mm deep in each other")
        return out

    def summary(self) -> str:
        lines = [f"soft contact: k = {self.stiffness:g} N/m, b = {self.damping:g} N s/m",
                 f"smallest effective mass {self.effective_mass:.4g} kg (geometry {self.lightest_geometry!r})",
                 f"largest stable dt (semi-implicit Euler, one contact) {self.stable_dt:.4g} s"]
        lines += [f"resting penetration of {b!r} under its weight on one contact: {d * 1e3:.4g} mm"
                  for b, d in self.resting_penetration.items()]
        return "\n".join(lines)


def advise(model: Model, contact: SoftContact, q=None) -> ContactAdvice:
    """The advice for `model` at configuration q (default: its initial configuration)."""
    q = model.initial_configuration() if q is None else np.asarray(q, dtype=float)
    Minv = np.linalg.inv(mass_matrix(model, q)) if model.nv else np.zeros((0, 0))
    worst = (np.inf, np.inf, "", contact.stiffness, contact.damping)  # (dt, mass, name, k, b)
    for k in collision_geometries(model):
        g = model.geometries[k]
        if g.body < 0 or g.kind == "plane":
            continue
        kg = contact.stiffness if g.stiffness is None else g.stiffness
        bg = contact.damping if g.damping is None else g.damping
        kt = contact.tangential_stiffness if contact.tangential_stiffness is not None else kg
        bt = contact.tangential_damping if contact.tangential_damping is not None else bg
        body_weight = float(np.linalg.norm(model.gravity)) * max(model.inertial[g.body, 0], 1e-12)
        for p in extreme_points(g):
            x = g.placement[:3, :3] @ p + g.placement[:3, 3]
            J = point_jacobian(model, q, g.body, x)
            lam = np.linalg.eigvalsh(J @ Minv @ J.T).max()
            if lam <= 0:
                continue
            m = 1.0 / lam
            for kk, bb in ((kg, bg), (kt, bt)):
                k_lin, b_lin, _ = contact.linearised(kk, bb, body_weight)
                h = stable_step(k_lin, b_lin, m)
                if h < worst[0]:
                    worst = (h, m, g.name, kk, bb)
    weight = float(np.linalg.norm(model.gravity))
    resting = {}
    for i, name in enumerate(model.body_names):
        if model.joint_types[i] == "free" and any(g.body == i for g in model.geometries):
            resting[name] = contact.linearised(contact.stiffness, contact.damping, weight * model.inertial[i, 0])[2]
    advice = ContactAdvice(worst[3], worst[4], worst[1], worst[2], worst[0], resting)
    advice.initial_penetration = deep_pairs(model, contact, q, resting)
    return advice


def deep_pairs(model: Model, contact: SoftContact, q, resting: dict) -> list[tuple[str, str, float]]:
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
