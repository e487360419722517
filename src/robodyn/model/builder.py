"""Build a Model from links and joints, URDF-style: resolve the tree, merge fixed joints.

    b = ModelBuilder("arm")
    b.add_link("base")
    b.add_link("link1", mass=1.0, com=[0, 0, 0.1], inertia=np.diag([1e-2, 1e-2, 1e-3]))
    b.add_joint("joint1", "revolute", "base", "link1", axis=[0, 0, 1], lower=-2, upper=2)
    model = b.build()

The root link becomes the world frame. Fixed joints are merged: a link attached by a fixed
joint joins its parent's body (its inertia lumped exactly) and stays a frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ModelError, suggest
from . import inertia as _inertia
from .joints import JOINT_TYPES
from .model import Geometry, Model

Array = np.ndarray


@dataclass
class LinkSpec:
    name: str
    inertial: Array  # standard parameters in the link frame
    geometries: list = field(default_factory=list)  # (name, kind, placement, size, filename, (mu, k, b))
    where: str = ""


@dataclass
class JointSpec:
    name: str
    type: str
    parent: str
    child: str
    origin: Array  # parent link frame -> joint frame
    axis: Array
    offset: Array  # joint frame after motion -> child link frame
    lower: float
    upper: float
    velocity: float
    effort: float
    viscous: float
    coulomb: float
    armature: float
    where: str = ""


def _where(s: str) -> str:
    return f"{s}: " if s else ""


class ModelBuilder:
    """Collects links and joints, then :meth:`build` makes an immutable :class:`Model`."""

    def __init__(self, name: str = "robot", gravity: ArrayLike = (0.0, 0.0, -9.81)):
        self.name = name
        self.gravity = np.asarray(gravity, dtype=float)
        self.links: dict[str, LinkSpec] = {}
        self.joints: dict[str, JointSpec] = {}
        self.extra_frames: list[tuple[str, str, Array]] = []
        self.named_configurations: dict[str, Array] = {}
        self.contact_exclusions: list[tuple[str, str]] = []
        self.source = ""

    # ------------------------------------------------------------------ input
    def add_link(self, name: str, inertial: Array | None = None, *, mass: float | None = None,
                 com: ArrayLike = (0.0, 0.0, 0.0), inertia: ArrayLike | None = None, where: str = "") -> "ModelBuilder":
        """A link with standard parameters `inertial` (10, about the link origin) or mass/com/inertia (about the com)."""
        if name in self.links:
            raise ModelError(f"{_where(where)}link {name!r} is defined twice (first at {self.links[name].where or 'an earlier call'})")
        if inertial is None:
            if mass is None:
                inertial = np.zeros(10)
            else:
                I_c = np.zeros((3, 3)) if inertia is None else np.asarray(inertia, dtype=float)
                inertial = _inertia.parameters_from_inertia(float(mass), com, I_c)
        inertial = np.asarray(inertial, dtype=float)
        if inertial.shape != (10,) or not np.all(np.isfinite(inertial)):
            raise ModelError(f"{_where(where)}link {name!r}: inertial parameters must be 10 finite numbers")
        self.links[name] = LinkSpec(name, inertial, [], where)
        return self

    def add_geometry(self, link: str, kind: str, placement: Array, size: ArrayLike = (), filename: str | None = None,
                     name: str | None = None, *, friction: float = 1.0, stiffness: float | None = None,
                     damping: float | None = None) -> "ModelBuilder":
        """A collision geometry on `link` at 4x4 `placement` in the link frame (see :class:`robodyn.Geometry`)."""
        if link not in self.links:
            raise ModelError(suggest(link, self.links, "link for a geometry:"))
        spec = self.links[link]
        spec.geometries.append((name or f"{link}_{len(spec.geometries)}", kind, np.asarray(placement, float),
                                tuple(float(s) for s in size), filename, (friction, stiffness, damping)))
        return self

    def exclude_contact(self, link_a: str, link_b: str) -> "ModelBuilder":
        """Links whose bodies never touch each other."""
        for link in (link_a, link_b):
            if link not in self.links:
                raise ModelError(suggest(link, self.links, "link for a contact exclusion:"))
        self.contact_exclusions.append((link_a, link_b))
        return self

    def add_joint(self, name: str, type: str, parent: str, child: str, *, origin: Array | None = None,
                  axis: ArrayLike = (0.0, 0.0, 1.0), offset: Array | None = None, lower: float = -np.inf,
                  upper: float = np.inf, velocity: float = np.inf, effort: float = np.inf,
                  viscous: float = 0.0, coulomb: float = 0.0, armature: float = 0.0,
                  where: str = "") -> "ModelBuilder":
        """A joint moving link `child` relative to link `parent`.

        parent_T_child(q) = origin @ motion(q) @ offset, motion a rotation about or translation
        along the unit `axis` (joint frame), or a free motion for type "free". Types: revolute,
        continuous, prismatic, fixed, free.
        """
        w = _where(where)
        if name in self.joints:
            raise ModelError(f"{w}joint {name!r} is defined twice")
        if type not in JOINT_TYPES and type != "fixed":
            raise ModelError(f"{w}joint {name!r}: " + suggest(type, list(JOINT_TYPES) + ["fixed"], "joint type"))
        ax = np.asarray(axis, dtype=float)
        if type in ("revolute", "continuous", "prismatic"):
            n = np.linalg.norm(ax)
            if ax.shape != (3,) or not np.isfinite(n) or n < 1e-12:
                raise ModelError(f"{w}joint {name!r}: axis {axis!r} is not a nonzero 3-vector")
            ax = ax / n
        if type == "continuous":
            lower, upper = -np.inf, np.inf
        if np.isnan(lower) or np.isnan(upper):
            raise ModelError(f"{w}joint {name!r}: position limits must be numbers, got {lower} and {upper}")
        if lower > upper:
            raise ModelError(f"{w}joint {name!r}: lower limit {lower} exceeds upper limit {upper}")
        for label, val in (("velocity limit", velocity), ("effort limit", effort)):
            if not val > 0:
                raise ModelError(f"{w}joint {name!r}: {label} {val} must be positive")
        for label, val in (("damping", viscous), ("friction", coulomb), ("armature", armature)):
            if not (np.isfinite(val) and val >= 0):
                raise ModelError(f"{w}joint {name!r}: {label} {val} must be finite and non-negative")
        T0 = np.eye(4) if origin is None else np.asarray(origin, dtype=float)
        T1 = np.eye(4) if offset is None else np.asarray(offset, dtype=float)
        for label, T in (("origin", T0), ("offset", T1)):
            if T.shape != (4, 4) or not np.all(np.isfinite(T)):
                raise ModelError(f"{w}joint {name!r}: {label} must be a finite 4x4 transform")
        if type == "free" and not np.array_equal(T1, np.eye(4)):
            raise ModelError(f"{w}joint {name!r}: a free joint cannot have a body offset")
        self.joints[name] = JointSpec(name, type, parent, child, T0, ax, T1, float(lower), float(upper),
                                      float(velocity), float(effort), float(viscous), float(coulomb),
                                      float(armature), where)
        return self

    def add_frame(self, name: str, parent_link: str, placement: Array | None = None) -> "ModelBuilder":
        """Add frame `name` on link `parent_link` at `placement` (4x4, default identity); returns the builder."""
        self.extra_frames.append((name, parent_link, np.eye(4) if placement is None else np.asarray(placement, float)))
        return self

    def lock_joint(self, name: str, value: float = 0.0) -> "ModelBuilder":
        """Turn a 1-DoF joint into a fixed joint at position `value` (rad or m)."""
        if name not in self.joints:
            raise ModelError(suggest(name, self.joints, "joint to lock:"))
        j = self.joints[name]
        if j.type not in ("revolute", "continuous", "prismatic"):
            raise ModelError(f"joint {name!r} of type {j.type} cannot be locked")
        motion = np.eye(4)
        if j.type == "prismatic":
            motion[:3, 3] = j.axis * value
        else:
            from .spatial import axis_angle_to_matrix

            motion[:3, :3] = axis_angle_to_matrix(j.axis, value)
        j.origin = j.origin @ motion @ j.offset
        j.offset = np.eye(4)
        j.type = "fixed"
        return self

    # ------------------------------------------------------------------ tree
    def _tree(self) -> tuple[str, dict[str, JointSpec], dict[str, list[JointSpec]]]:
        """Root link, joint by child link, and child joints by parent link (in insertion order)."""
        parent_joint: dict[str, JointSpec] = {}
        children: dict[str, list[JointSpec]] = {name: [] for name in self.links}
        for j in self.joints.values():
            w = _where(j.where)
            for role, link in (("parent", j.parent), ("child", j.child)):
                if link not in self.links:
                    raise ModelError(f"{w}joint {j.name!r}: " + suggest(link, self.links, f"{role} link"))
            if j.parent == j.child:
                raise ModelError(f"{w}joint {j.name!r} connects link {j.child!r} to itself")
            if j.child in parent_joint:
                other = parent_joint[j.child]
                raise ModelError(
                    f"{w}link {j.child!r} has two parents: joint {other.name!r} (from {other.parent!r}) "
                    f"and joint {j.name!r} (from {j.parent!r})"
                )
            parent_joint[j.child] = j
            children[j.parent].append(j)
        roots = [name for name in self.links if name not in parent_joint]
        if not roots:
            raise ModelError(f"model {self.name!r}: no root link; the joints form a cycle through " + ", ".join(repr(n) for n in self.links))
        if len(roots) > 1:
            raise ModelError(f"model {self.name!r} has {len(roots)} root links {roots}; a model is one tree (connect them with joints)")
        reached, stack = {roots[0]}, [roots[0]]
        while stack:
            for j in children[stack.pop()]:
                reached.add(j.child)
                stack.append(j.child)
        cycle = [n for n in self.links if n not in reached]
        if cycle:
            raise ModelError(f"model {self.name!r}: links {cycle} form a cycle and are not connected to the root {roots[0]!r}")
        return roots[0], parent_joint, children

    def build(self) -> Model:
        """The Model: one body per moving joint in depth-first order, fixed joints merged."""
        root, _, children = self._tree()
        bodies: list[dict] = []
        link_body: dict[str, int] = {root: -1}
        link_T: dict[str, Array] = {root: np.eye(4)}  # link frame in its body frame
        order = []

        stack = list(reversed(children[root]))  # depth-first, children in insertion order
        while stack:
            j = stack.pop()
            body, T = link_body[j.parent], link_T[j.parent]
            if j.type == "fixed":
                link_body[j.child], link_T[j.child] = body, T @ j.origin @ j.offset
            else:
                bodies.append({"joint": j, "parent": body, "placement": T @ j.origin})
                link_body[j.child], link_T[j.child] = len(bodies) - 1, np.eye(4)
            order.append(j.child)
            stack.extend(reversed(children[j.child]))

        nb = len(bodies)
        inertial = np.zeros((nb, 10))
        for name in order:
            b = link_body[name]
            if b >= 0:
                T = link_T[name]
                inertial[b] += _inertia.transform_parameters(self.links[name].inertial, T[:3, :3], T[:3, 3])
        geometries = []
        for name in [root] + order:
            b, T = link_body[name], link_T[name]
            for gname, kind, placement, size, filename, contact in self.links[name].geometries:
                geometries.append(Geometry(gname, b, kind, T @ placement, size, filename, *contact))
        frame_names = [root] + order
        frame_bodies = [link_body[n] for n in frame_names]
        frame_T = [link_T[n] for n in frame_names]
        for fname, parent_link, placement in self.extra_frames:
            if parent_link not in link_body:
                raise ModelError(suggest(parent_link, link_body, f"parent link of frame {fname!r}:"))
            frame_names.append(fname)
            frame_bodies.append(link_body[parent_link])
            frame_T.append(link_T[parent_link] @ placement)
        lower, upper, vel, eff, visc, coul, arm = [], [], [], [], [], [], []
        for b in bodies:
            j = b["joint"]
            nq, nv = JOINT_TYPES[j.type][1:]
            lower += [j.lower] * nq if j.type != "free" else [-np.inf] * 7
            upper += [j.upper] * nq if j.type != "free" else [np.inf] * 7
            vel += [j.velocity] * nv
            eff += [j.effort] * nv
            visc += [j.viscous] * nv
            coul += [j.coulomb] * nv
            arm += [j.armature] * nv
        return Model(
            name=self.name,
            body_names=tuple(b["joint"].child for b in bodies),
            joint_names=tuple(b["joint"].name for b in bodies),
            joint_types=tuple(b["joint"].type for b in bodies),
            parents=np.array([b["parent"] for b in bodies], dtype=np.int64),
            joint_axes=np.array([b["joint"].axis for b in bodies]).reshape(nb, 3),
            joint_placements=np.array([b["placement"] for b in bodies]).reshape(nb, 4, 4),
            body_offsets=np.array([b["joint"].offset for b in bodies]).reshape(nb, 4, 4),
            inertial=inertial,
            lower=np.array(lower), upper=np.array(upper),
            velocity_limit=np.array(vel), effort_limit=np.array(eff),
            viscous=np.array(visc), coulomb=np.array(coul), armature=np.array(arm),
            gravity=self.gravity,
            frame_names=tuple(frame_names),
            frame_bodies=np.array(frame_bodies, dtype=np.int64),
            frame_placements=np.array(frame_T).reshape(-1, 4, 4),
            geometries=tuple(geometries),
            contact_exclusions=tuple((link_body[a], link_body[b]) for a, b in self.contact_exclusions),
            root_name=root,
            named_configurations=dict(self.named_configurations),
            source=self.source,
        )
