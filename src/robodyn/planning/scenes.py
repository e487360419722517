"""Small planar scenes for planning through contact, as robodyn Models with collision geometry
(so that robodyn.simulate can replay a plan) and their candidate contacts.

BoxPush: a box (x, z and pitch joints: a planar floating body) on the ground, and a point finger
(a small sphere on x and z joints) beside it. ArmPush: the same box and a two-link arm (revolute
joints about y, mounted above the ground) whose tip sphere pushes it. Everything moves in the x-z
plane; only the pusher's tip (not the arm's links) can touch the box, in the plan and the replay.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.builder import ModelBuilder
from ..model.model import Model
from .contact import PointOnPlane

TINY = dict(mass=1e-6, inertia=np.eye(3) * 1e-9)  # the massless links of a planar floating body


@dataclass(frozen=True)
class BoxPush:
    """The box-pushing scene's numbers (SI)."""

    width: float = 0.2  # box extent along x, m
    height: float = 0.1  # along z, m
    depth: float = 0.1  # along y, m (for the replay's 3-D box)
    mass: float = 1.0  # kg
    finger_mass: float = 0.5  # kg
    finger_radius: float = 0.01  # m
    mu_ground: float = 0.3
    mu_finger: float = 0.5
    finger_force: float = 10.0  # effort limit of each finger joint, N

    name = "push_box"
    tip = "finger"  # the pusher's frame, the centre of its sphere
    actuated = ("finger_x", "finger_z")

    def _box(self) -> ModelBuilder:
        """The ground, and the box on x, z and pitch joints (massless links between them)."""
        w, hgt, d, m = self.width, self.height, self.depth, self.mass
        b = ModelBuilder(self.name)
        b.add_link("world")
        b.add_geometry("world", "plane", np.eye(4), (), name="ground", friction=self.mu_ground)
        for link in ("box_x", "box_z"):
            b.add_link(link, **TINY)
        b.add_link("box", mass=m, inertia=np.diag([m * (d**2 + hgt**2), m * (w**2 + hgt**2), m * (w**2 + d**2)]) / 12)
        b.add_geometry("box", "box", np.eye(4), (w, d, hgt), name="box", friction=self.mu_ground)
        b.add_joint("box_x", "prismatic", "world", "box_x", axis=(1, 0, 0), lower=-1.0, upper=1.0)
        b.add_joint("box_z", "prismatic", "box_x", "box_z", axis=(0, 0, 1), lower=-0.5, upper=0.5)
        b.add_joint("box_pitch", "revolute", "box_z", "box", axis=(0, 1, 0), lower=-np.pi, upper=np.pi)
        return b

    def model(self) -> Model:
        b = self._box()
        b.add_link("finger_x", **TINY)
        b.add_link("finger", mass=self.finger_mass, inertia=np.eye(3) * 0.4 * self.finger_mass * self.finger_radius**2)
        b.add_geometry("finger", "sphere", np.eye(4), (self.finger_radius,), name="finger", friction=self.mu_finger)
        f = self.finger_force
        b.add_joint("finger_x", "prismatic", "world", "finger_x", axis=(1, 0, 0), lower=-1.0, upper=1.0, effort=f)
        b.add_joint("finger_z", "prismatic", "finger_x", "finger", axis=(0, 0, 1), lower=2 * self.finger_radius,
                    upper=0.5, effort=f)
        b.exclude_contact("box_x", "finger_x")
        return b.build()

    def contacts(self) -> list[PointOnPlane]:
        """Both bottom corners on the ground, and the finger on the box's left face (normal -x)."""
        w, hgt = self.width, self.height
        ground = [PointOnPlane(f"{side}_corner-ground", "box", (sx * w / 2, 0.0, -hgt / 2), None, (0, 0, 0),
                               (0, 0, 1), (1, 0, 0), self.mu_ground) for side, sx in (("left", -1), ("right", 1))]
        finger = PointOnPlane(f"{self.tip}-box", self.tip, (0, 0, 0), "box", (-w / 2, 0, 0), (-1, 0, 0), (0, 0, 1),
                              self.mu_finger, radius=self.finger_radius, extent=hgt / 2)
        return ground + [finger]

    def start(self, model: Model, finger_gap: float = 0.1) -> np.ndarray:
        """The box at rest on the ground at x = 0, the finger `finger_gap` m left of it at mid height."""
        q = np.zeros(model.nv)
        q[model.joint_id("box_z")] = self.height / 2
        q[model.joint_id("finger_x")] = -self.width / 2 - self.finger_radius - finger_gap
        q[model.joint_id("finger_z")] = self.height / 2
        return q


@dataclass(frozen=True)
class ArmPush(BoxPush):
    """The box and a two-link arm in the x-z plane whose tip sphere pushes it (SI)."""

    base: tuple[float, float] = (-0.35, 0.25)  # shoulder (x, z), m
    link_length: float = 0.35  # each link, m
    link_mass: float = 0.5  # each link, kg (a thin rod)
    arm_torque: float = 10.0  # effort limit of each joint, N m

    name = "arm_push"
    tip = "tip"
    actuated = ("shoulder", "elbow")

    def model(self) -> Model:
        b = self._box()
        L, m = self.link_length, self.link_mass
        rod = dict(mass=m, com=(L / 2, 0, 0), inertia=np.diag([1e-6, m * L**2 / 12, m * L**2 / 12]))
        b.add_link("upper_arm", **rod)
        b.add_link("forearm", **rod)
        origin, elbow, tip = np.eye(4), np.eye(4), np.eye(4)
        origin[[0, 2], 3] = self.base
        elbow[0, 3] = tip[0, 3] = L
        t = self.arm_torque
        b.add_joint("shoulder", "revolute", "world", "upper_arm", origin=origin, axis=(0, 1, 0), effort=t)
        b.add_joint("elbow", "revolute", "upper_arm", "forearm", origin=elbow, axis=(0, 1, 0), lower=0.05,
                    upper=np.pi - 0.05, effort=t)
        b.add_link("tip", mass=0.0)
        b.add_joint("tip", "fixed", "forearm", "tip", origin=tip)
        b.add_geometry("tip", "sphere", np.eye(4), (self.finger_radius,), name="tip", friction=self.mu_finger)
        b.exclude_contact("upper_arm", "world")
        return b.build()

    def contacts(self) -> list[PointOnPlane]:
        """The box's corners on the ground, the tip on the box's left face, and the tip on the ground."""
        return super().contacts() + [PointOnPlane("tip-ground", "tip", (0, 0, 0), None, (0, 0, 0), (0, 0, 1),
                                                  (1, 0, 0), self.mu_finger, radius=self.finger_radius)]

    def arm_angles(self, x: float, z: float) -> tuple[float, float]:
        """(shoulder, elbow) in rad putting the tip at world (x, z), elbow up (elbow angle > 0)."""
        dx, dz = x - self.base[0], z - self.base[1]
        L = self.link_length
        c2 = (dx**2 + dz**2 - 2 * L**2) / (2 * L**2)
        if abs(c2) > 1:
            raise ValueError(f"({x}, {z}) is out of the arm's reach")
        q2 = np.arccos(c2)
        # a rotation theta about y takes x to (cos theta, -sin theta) in (x, z)
        q1 = -np.arctan2(dz, dx) - np.arctan2(L * np.sin(q2), L + L * np.cos(q2))
        return float(q1), float(q2)

    def start(self, model: Model, finger_gap: float = 0.1) -> np.ndarray:
        """The box at rest at x = 0, the tip `finger_gap` m left of it at mid height."""
        q = np.zeros(model.nv)
        q[model.joint_id("box_z")] = self.height / 2
        q1, q2 = self.arm_angles(-self.width / 2 - self.finger_radius - finger_gap, self.height / 2)
        q[model.joint_id("shoulder")], q[model.joint_id("elbow")] = q1, q2
        return q
