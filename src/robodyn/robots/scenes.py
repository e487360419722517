"""Scenes for contact: free boxes and spheres, a ground plane, a Panda with capsule collision
geometry, and the Panda pushing a box. Each is a plain Model (robodyn.Model.combined joins them).

    scene = panda_with_capsules().combined(free_box("box", position=(0.55, 0, 0.05))).combined(ground())
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..model.builder import ModelBuilder
from ..model.model import Model

if TYPE_CHECKING:
    from robodyn.control.references import Reference


def _placement(position=(0.0, 0.0, 0.0), rotation=None) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = position
    if rotation is not None:
        T[:3, :3] = rotation
    return T


def free_box(name: str = "box", size: ArrayLike = (0.1, 0.1, 0.1), mass: float = 1.0,
             position: ArrayLike = (0.0, 0.0, 0.05),
             friction: float = 1.0) -> Model:
    """A uniform box (full extents `size`, m; mass kg) on a free joint, starting at `position` (m)."""
    sx, sy, sz = size
    inertia = mass / 12.0 * np.diag([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2])
    b = ModelBuilder(name)
    b.add_link("world")
    b.add_link(name, mass=mass, inertia=inertia)
    b.add_joint(f"{name}_free", "free", "world", name)
    b.add_geometry(name, "box", np.eye(4), size, name=name, friction=friction)
    q = np.zeros(7)
    q[:3], q[6] = position, 1.0
    b.named_configurations["initial"] = q
    return b.build()


def free_sphere(name: str = "ball", radius: float = 0.05, mass: float = 1.0, position: ArrayLike = (0.0, 0.0, 0.05),
                friction: float = 1.0) -> Model:
    """A uniform sphere (radius m, mass kg) on a free joint, starting at `position` (m)."""
    b = ModelBuilder(name)
    b.add_link("world")
    b.add_link(name, mass=mass, inertia=0.4 * mass * radius**2 * np.eye(3))
    b.add_joint(f"{name}_free", "free", "world", name)
    b.add_geometry(name, "sphere", np.eye(4), [radius], name=name, friction=friction)
    q = np.zeros(7)
    q[:3], q[6] = position, 1.0
    b.named_configurations["initial"] = q
    return b.build()


def incline_rotation(theta: float) -> np.ndarray:
    """(3, 3) rotation by theta (rad) about the world y axis: the frame of a ground tilted downhill +x."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def on_incline(model: Model, theta: float, height: float) -> np.ndarray:
    """Initial configuration of a scene whose first joint is a free body, placed `height` (m) above
    a ground tilted by theta (rad), aligned with it."""
    from scipy.spatial.transform import Rotation

    R = incline_rotation(theta)
    q = model.initial_configuration()
    q[:3] = R @ np.array([0.0, 0.0, height])
    q[3:7] = Rotation.from_matrix(R).as_quat()
    return q


def ground(friction: float = 1.0, incline: float = 0.0, name: str = "ground") -> Model:
    """A static half-space z <= 0, tilted by `incline` (rad) about the world y axis (downhill +x)."""
    R = incline_rotation(incline)
    b = ModelBuilder(name)
    b.add_link("world")
    b.add_geometry("world", "plane", _placement(rotation=R), (), name=name, friction=friction)
    return b.build()


#: Panda links as capsules between joint origins (radius m), hand as a box: coarse, for pushing
_PANDA_CAPSULES = {"panda_link1": ((0, 0, -0.2), (0, 0, 0)), "panda_link2": ((0, 0, 0), (0, -0.316, 0)),
                   "panda_link3": ((0, 0, -0.1), (0.0825, 0, 0)), "panda_link4": ((0, 0, 0), (-0.0825, 0.384, 0)),
                   "panda_link5": ((0, 0, -0.22), (0, 0, 0)), "panda_link6": ((0, 0, 0), (0.088, 0, 0))}


def _capsule_between(a, b) -> tuple[np.ndarray, float]:
    """Placement (z along a -> b, centred) and length of a capsule between points a and b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    length = float(np.linalg.norm(d))
    z = d / length
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    return _placement((a + b) / 2, np.column_stack([x, np.cross(z, x), z])), length


def panda_with_capsules(radius: float = 0.06, friction: float = 0.8) -> Model:
    """The built-in Panda with capsule links and a box hand (0.08 x 0.2 x 0.1 m around the fingers);
    no self-contact (robot bodies are excluded pairwise)."""
    from . import panda

    model = panda().replace(geometries=())  # the URDF's collision meshes are replaced by primitives
    for body, (a, b) in _PANDA_CAPSULES.items():
        T, length = _capsule_between(a, b)
        model = model.with_geometry(body, "capsule", (radius, length), T, name=f"{body}_capsule", friction=friction)
    model = model.with_geometry("panda_link7", "box", (0.08, 0.2, 0.1), _placement((0, 0, 0.16)),
                                name="panda_hand_box", friction=friction)
    for a, b in itertools.combinations(model.body_names, 2):
        model = model.with_contact_exclusion(a, b)
    return model


def reach(model: Model, q: ArrayLike, frame: str, position: ArrayLike, down: bool = True,
          iterations: int = 100) -> np.ndarray:
    """Joint configuration near q putting `frame` at world `position` (m), its z axis pointing
    down when `down` (damped least squares; a model without free joints)."""
    from ..kinematics import frame_jacobian, frame_pose
    from ..model.spatial import so3_log

    q = np.array(q, dtype=float)
    target_R = np.diag([1.0, -1.0, -1.0])
    for _ in range(iterations):
        T = frame_pose(model, q, frame)
        err = np.concatenate([np.asarray(position) - T[:3, 3],
                              so3_log(target_R @ T[:3, :3].T) if down else np.zeros(3)])
        if np.linalg.norm(err) < 1e-10:
            break
        J = frame_jacobian(model, q, frame, reference="aligned")
        dq = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), err)
        q += dq
    return q


def panda_push(box_mass: float = 1.0, friction: float = 0.5) -> Model:
    """The Panda (capsules) over a ground plane with a 0.1 m box in front of it at x = 0.55 m."""
    robot = panda_with_capsules()
    scene = robot.combined(free_box("box", mass=box_mass, position=(0.55, 0.0, 0.05), friction=friction))
    return scene.combined(ground(friction=friction))


def panda_push_motion(duration: float = 2.8) -> tuple[Model, Model, Reference, np.ndarray]:
    """The Panda pushing the box of `panda_push`: (scene, robot, reference, q0). The hand goes above
    the floor behind the box, down to 6 cm, then 0.24 m along +x (the box moves ~0.16 m)."""
    from ..control import via_points

    scene, robot = panda_push(), panda_with_capsules()
    home = robot.named_configurations["home"]
    high = reach(robot, home, "panda_hand_tcp", (0.38, 0.0, 0.25))
    low = reach(robot, high, "panda_hand_tcp", (0.38, 0.0, 0.06))
    pushed = reach(robot, low, "panda_hand_tcp", (0.62, 0.0, 0.06))
    s = duration / 2.8
    ref = via_points([home, high, low, pushed, pushed], [0.0, 0.8 * s, 1.4 * s, 2.4 * s, 2.8 * s])
    q0 = scene.initial_configuration()
    q0[:7] = home
    return scene, robot, ref, q0
