"""The robot model: an immutable description of a kinematic tree.

A model has one *body* per moving joint (fixed joints are merged into their parent body) and
named *frames* attached to bodies or to the world (each URDF link is a frame; tool frames can be
added). Body i is moved by joint i relative to its parent body ``parents[i]`` (-1 for the world):

    parent_T_body(q_i) = joint_placements[i] @ joint_motion(q_i) @ body_offsets[i]

For URDF models ``body_offsets`` is the identity (the body frame is the joint frame); for
standard Denavit-Hartenberg tables it carries the constant part of the link transform that
follows the joint, so that the body frame is the link frame of the table.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ModelError, suggest
from . import inertia as _inertia
from .joints import FREE, JOINT_TYPES, joint_code
from .layout import PackedModel, pack

Array = np.ndarray


GEOMETRY_SIZES = {"plane": 0, "sphere": 1, "capsule": 2, "cylinder": 2, "box": 3, "mesh": 3}


@dataclass(frozen=True)
class Geometry:
    """A collision primitive attached to a body (-1 = the world): plane, sphere, capsule, cylinder, box or mesh.

    `placement` is the 4x4 pose in the body frame. `size` (m): () for a plane (the half-space
    below the placement's x-y plane, outward normal +z), (r,) for a sphere, (r, length) for a
    capsule or cylinder along z (length of the cylindrical part), the full extents (x, y, z) of a
    box, the scale of a mesh (`filename` recorded, never opened). `friction` is the Coulomb
    coefficient mu; `stiffness` (N/m) and `damping` (N s/m) override the soft contact law's
    values for contacts of this geometry (the softer of two geometries wins: springs in series).
    """

    name: str
    body: int
    kind: str
    placement: Array
    size: tuple[float, ...]
    filename: str | None = None
    friction: float = 1.0
    stiffness: float | None = None
    damping: float | None = None

    def __post_init__(self):
        where = f"geometry {self.name!r}"
        if self.kind not in GEOMETRY_SIZES:
            raise ModelError(suggest(self.kind, GEOMETRY_SIZES, f"kind of {where}:"))
        size = tuple(float(s) for s in self.size)
        if self.kind == "plane":
            size = ()
        elif len(size) != GEOMETRY_SIZES[self.kind]:
            raise ModelError(f"{where}: a {self.kind} needs {GEOMETRY_SIZES[self.kind]} size values, got {len(size)}")
        if not all(np.isfinite(s) and s > 0 for s in size):
            raise ModelError(f"{where}: {self.kind} sizes must be positive and finite, got {size}")
        T = np.array(self.placement, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ModelError(f"{where}: placement must be a finite 4x4 transform")
        T.flags.writeable = False
        for key in ("friction", "stiffness", "damping"):
            value = getattr(self, key)
            if value is None and key != "friction":
                continue
            if not (np.isfinite(value) and value >= 0):
                raise ModelError(f"{where}: {key} must be finite and non-negative, got {value!r}")
            object.__setattr__(self, key, float(value))
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "placement", T)


def _frozen(a, dtype=float) -> Array:
    a = np.array(a, dtype=dtype)
    a.flags.writeable = False
    return a


class FrozenMapping(Mapping):
    """A read-only name -> read-only array mapping (named configurations)."""

    def __init__(self, items: Mapping[str, ArrayLike] | Iterable[tuple[str, ArrayLike]] = ()):
        self._items = {str(k): _frozen(v) for k, v in dict(items).items()}

    def __getitem__(self, key: str):
        return self._items[key]

    def __iter__(self):
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return f"FrozenMapping({list(self._items)})"


@dataclass(frozen=True, eq=False)
class Model:
    """Immutable kinematic tree with inertias, limits, friction and frames.

    Arrays are per body (length ``nbodies``) unless they say per q or per v coordinate.
    Build one with :meth:`from_urdf`, :meth:`from_dh`, :class:`robodyn.ModelBuilder` or
    :func:`robodyn.load`. Changing anything returns a new model (``with_*`` methods).
    The attributes before ``name`` are derived on construction, not given.
    """

    nq: int = field(init=False, repr=False)  # configuration size
    nv: int = field(init=False, repr=False)  # velocity size
    joint_codes: Array = field(init=False, repr=False)  # (nb,) robodyn.model.joints codes
    joint_nq: Array = field(init=False, repr=False)  # (nb,) configuration size per joint
    joint_nv: Array = field(init=False, repr=False)  # (nb,) velocity size per joint
    q_index: Array = field(init=False, repr=False)  # (nb,) each joint's first configuration coordinate
    v_index: Array = field(init=False, repr=False)  # (nb,) each joint's first velocity coordinate
    has_free_joint: bool = field(init=False, repr=False)
    has_inertia: bool = field(init=False, repr=False)  # False without inertial parameters: dynamics refuse it
    packed: PackedModel = field(init=False, repr=False)  # the flat buffers the compiled kernels read

    name: str
    body_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    parents: Array  # (nb,) int, -1 = world
    joint_axes: Array  # (nb, 3) unit axis in the joint frame (unused for free joints)
    joint_placements: Array  # (nb, 4, 4) parent body frame -> joint frame before motion
    body_offsets: Array  # (nb, 4, 4) joint frame after motion -> body frame
    inertial: Array  # (nb, 10) standard parameters about the body origin
    lower: Array  # (nq,) position limits (rad or m); -inf/inf when unlimited
    upper: Array  # (nq,)
    velocity_limit: Array  # (nv,) rad/s or m/s
    effort_limit: Array  # (nv,) N m or N
    viscous: Array  # (nv,) viscous friction N m s/rad
    coulomb: Array  # (nv,) Coulomb friction N m
    armature: Array  # (nv,) rotor inertia reflected to the joint, kg m^2
    gravity: Array = field(default_factory=lambda: _frozen([0.0, 0.0, -9.81]))
    frame_names: tuple[str, ...] = ()
    frame_bodies: Array = field(default_factory=lambda: _frozen([], int))  # (nf,) -1 = world
    frame_placements: Array = field(default_factory=lambda: _frozen(np.zeros((0, 4, 4))))
    geometries: tuple[Geometry, ...] = ()
    contact_exclusions: tuple[tuple[int, int], ...] = ()  # body pairs (-1 = world) that never touch
    root_name: str = "world"
    named_configurations: Mapping = field(default_factory=dict)  # name -> q (read-only)
    source: str = ""

    # ------------------------------------------------------------------ construction
    def __post_init__(self):
        nb = len(self.body_names)
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        for k in ("joint_axes", "joint_placements", "body_offsets", "inertial", "lower", "upper",
                  "velocity_limit", "effort_limit", "viscous", "coulomb", "armature", "gravity",
                  "frame_placements"):
            set_(k, _frozen(getattr(self, k)))
        set_("parents", _frozen(self.parents, np.int64))
        set_("named_configurations", FrozenMapping(self.named_configurations))
        set_("frame_bodies", _frozen(self.frame_bodies, np.int64))
        for t in self.joint_types:
            if t not in JOINT_TYPES:
                raise ModelError(suggest(t, JOINT_TYPES, "joint type"))
        codes = [joint_code(t) for t in self.joint_types]
        nqs = [JOINT_TYPES[t][1] for t in self.joint_types]
        nvs = [JOINT_TYPES[t][2] for t in self.joint_types]
        set_("joint_codes", _frozen(codes, np.int64))
        set_("joint_nq", _frozen(nqs, np.int64))
        set_("joint_nv", _frozen(nvs, np.int64))
        set_("q_index", _frozen(np.concatenate([[0], np.cumsum(nqs)[:-1]]) if nb else [], np.int64))
        set_("v_index", _frozen(np.concatenate([[0], np.cumsum(nvs)[:-1]]) if nb else [], np.int64))
        set_("nq", int(sum(nqs)))
        set_("nv", int(sum(nvs)))
        expected = {
            "joint_names": (nb,), "joint_types": (nb,), "parents": (nb,), "joint_axes": (nb, 3),
            "joint_placements": (nb, 4, 4), "body_offsets": (nb, 4, 4), "inertial": (nb, 10),
            "lower": (self.nq,), "upper": (self.nq,), "velocity_limit": (self.nv,),
            "effort_limit": (self.nv,), "viscous": (self.nv,), "coulomb": (self.nv,),
            "armature": (self.nv,), "gravity": (3,),
        }
        for k, shape in expected.items():
            got = np.shape(getattr(self, k))
            if tuple(got) != shape:
                raise ModelError(f"model {self.name!r}: {k} has shape {tuple(got)}, expected {shape}")
        for i, p in enumerate(self.parents):
            if not -1 <= p < i:
                raise ModelError(
                    f"model {self.name!r}: body {self.body_names[i]!r} has parent index {p}; "
                    "bodies must be ordered parents first"
                )
        nf = len(self.frame_names)
        if self.frame_bodies.shape != (nf,) or self.frame_placements.shape != (nf, 4, 4):
            raise ModelError(f"model {self.name!r}: frame arrays do not match {nf} frame names")
        for arr_name in ("body_names", "joint_names", "frame_names"):
            names = getattr(self, arr_name)
            if len(set(names)) != len(names):
                dup = sorted({n for n in names if names.count(n) > 1})
                raise ModelError(f"model {self.name!r}: duplicate {arr_name[:-1].replace('_', ' ')}s {dup}")
        for i in np.flatnonzero(self.joint_codes == FREE):
            dofs = slice(self.v_index[i], self.v_index[i] + 6)
            if np.any(self.armature[dofs]) or np.any(self.viscous[dofs]) or np.any(self.coulomb[dofs]):
                raise ModelError(f"model {self.name!r}: free joint {self.joint_names[i]!r} cannot have armature or friction")
        for g in self.geometries:
            if not -1 <= g.body < nb:
                raise ModelError(f"model {self.name!r}: geometry {g.name!r} is on body {g.body}, not one of {nb} bodies")
        pairs = []
        for a, b in self.contact_exclusions:
            if not (-1 <= a < nb and -1 <= b < nb):
                raise ModelError(f"model {self.name!r}: contact exclusion ({a}, {b}) names a body out of range")
            pairs.append((min(int(a), int(b)), max(int(a), int(b))))
        set_("contact_exclusions", tuple(sorted(set(pairs))))
        set_("has_free_joint", bool(np.any(self.joint_codes == FREE)))
        set_("has_inertia", bool(np.any(self.inertial != 0.0)))
        set_("packed", pack(self))

    def replace(self, **changes: Any) -> "Model":
        """A copy of this model with some fields changed (validated as a new model)."""
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ sizes and names
    @property
    def nbodies(self) -> int:
        return len(self.body_names)

    @property
    def njoints(self) -> int:
        return len(self.joint_names)

    @property
    def nframes(self) -> int:
        return len(self.frame_names)

    def body_id(self, name: str) -> int:
        """Index of a body by name (or the body of the joint of that name)."""
        if name in self.body_names:
            return self.body_names.index(name)
        if name in self.joint_names:
            return self.joint_names.index(name)
        raise ModelError(suggest(name, self.body_names, f"body of model {self.name!r}:"))

    def joint_id(self, name: str) -> int:
        """Index of joint `name` (the body it moves); ModelError naming the nearest names if unknown."""
        if name in self.joint_names:
            return self.joint_names.index(name)
        raise ModelError(suggest(name, self.joint_names, f"joint of model {self.name!r}:"))

    def frame_id(self, frame: str | int) -> int:
        """Index of a frame by name (an int is checked and returned)."""
        if isinstance(frame, (int, np.integer)):
            if not 0 <= frame < self.nframes:
                raise ModelError(f"frame index {frame} out of range for model {self.name!r} ({self.nframes} frames)")
            return int(frame)
        if frame in self.frame_names:
            return self.frame_names.index(frame)
        raise ModelError(suggest(str(frame), self.frame_names, f"frame of model {self.name!r}:"))

    @property
    def velocity_names(self) -> tuple[str, ...]:
        """One name per velocity coordinate: the joint name, with a suffix for free joints."""
        names = []
        for j, t in zip(self.joint_names, self.joint_types):
            names += [f"{j}_{c}" for c in ("vx", "vy", "vz", "wx", "wy", "wz")] if t == "free" else [j]
        return tuple(names)

    @property
    def configuration_names(self) -> tuple[str, ...]:
        names = []
        for j, t in zip(self.joint_names, self.joint_types):
            names += [f"{j}_{c}" for c in ("x", "y", "z", "qx", "qy", "qz", "qw")] if t == "free" else [j]
        return tuple(names)

    # ------------------------------------------------------------------ inertial parameters
    @property
    def masses(self) -> Array:
        return self.inertial[:, 0].copy()

    @property
    def total_mass(self) -> float:
        return float(self.inertial[:, 0].sum())

    def inertial_parameters(self) -> Array:
        """Standard parameter vector (10 * nbodies): per body [m, mcx, mcy, mcz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]."""
        return self.inertial.reshape(-1).copy()

    def with_inertial_parameters(self, phi: Array) -> "Model":
        """A new model with standard parameters `phi` (10 * nbodies). Not checked for physical validity."""
        phi = np.asarray(phi, dtype=float)
        if phi.shape not in ((10 * self.nbodies,), (self.nbodies, 10)):
            raise ModelError(
                f"inertial parameters for model {self.name!r} need shape ({10 * self.nbodies},), got {phi.shape}"
            )
        if not np.all(np.isfinite(phi)):
            bad = int(np.flatnonzero(~np.isfinite(phi.reshape(-1)))[0])
            raise ModelError(
                f"inertial parameter {bad} (body {self.body_names[bad // 10]!r}, "
                f"{_inertia.PARAMETER_NAMES[bad % 10]}) is not finite"
            )
        return self.replace(inertial=phi.reshape(self.nbodies, 10))

    def with_payload(self, frame: str, mass: float, com: ArrayLike = (0.0, 0.0, 0.0),
                     inertia: ArrayLike | None = None) -> "Model":
        """A new model with a payload rigidly attached at `frame`: mass (kg), centre of mass in the
        frame (m), rotational inertia about the centre of mass in frame axes (default: a point mass)."""
        k = self.frame_id(frame)
        body = int(self.frame_bodies[k])
        if body < 0:
            raise ModelError(f"frame {frame!r} is fixed to the world; a payload there does not move")
        if not (np.isfinite(mass) and mass > 0):
            raise ModelError(f"payload mass must be positive, got {mass!r}")
        I_c = np.zeros((3, 3)) if inertia is None else np.asarray(inertia, dtype=float)
        if I_c.shape != (3, 3) or np.shape(com) != (3,):
            raise ModelError(f"payload needs a centre of mass of 3 numbers and a 3x3 inertia, got {np.shape(com)} "
                             f"and {I_c.shape}")
        T = self.frame_placements[k]
        phi = _inertia.transform_parameters(_inertia.parameters_from_inertia(float(mass), com, I_c), T[:3, :3], T[:3, 3])
        inertial = self.inertial.copy()
        inertial[body] += phi
        return self.replace(inertial=inertial)

    def with_scaled_inertia(self, factor: float) -> "Model":
        """A new model with every mass and inertia multiplied by `factor` (centres of mass unchanged)."""
        return self.replace(inertial=self.inertial * float(factor))

    def with_gravity(self, gravity: Array) -> "Model":
        """A copy with gravity `gravity` (3,) in m/s^2, world frame; ModelError unless a finite 3-vector."""
        g = np.asarray(gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ModelError(f"gravity must be a finite 3-vector, got {gravity!r}")
        return self.replace(gravity=g)

    def with_joint_friction(self, viscous: Array | None = None, coulomb: Array | None = None) -> "Model":
        """A new model with viscous (N m s/rad) and/or Coulomb (N m) friction per velocity dof."""
        changes = {}
        for key, val in (("viscous", viscous), ("coulomb", coulomb)):
            if val is not None:
                changes[key] = self._per_dof(key, val)
        return self.replace(**changes)

    def with_armature(self, armature: Array) -> "Model":
        """A new model with rotor inertia (kg m^2) per velocity dof."""
        return self.replace(armature=self._per_dof("armature", armature))

    def _per_dof(self, what: str, value) -> Array:
        """A per-dof array from a scalar (applied to every 1-DoF joint) or an (nv,) array."""
        if np.ndim(value) == 0:
            arr = np.zeros(self.nv)
            for i in np.flatnonzero(self.joint_codes != FREE):
                arr[self.v_index[i]] = float(value)
        else:
            arr = np.asarray(value, dtype=float)
        if arr.shape != (self.nv,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise ModelError(f"{what} for model {self.name!r} needs {self.nv} finite non-negative values, got {value!r}")
        return arr

    def with_frame(self, name: str, parent: str, placement: Array | None = None) -> "Model":
        """A new model with a frame `name` fixed to frame or body `parent` at 4x4 `placement`."""
        if name in self.frame_names:
            raise ModelError(f"model {self.name!r} already has a frame {name!r}")
        T = np.eye(4) if placement is None else np.asarray(placement, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ModelError(f"placement of frame {name!r} must be a finite 4x4 transform")
        if parent in self.frame_names:
            k = self.frame_names.index(parent)
            body, T = int(self.frame_bodies[k]), self.frame_placements[k] @ T
        else:
            body = self.body_id(parent) if parent != self.root_name else -1
        return self.replace(
            frame_names=self.frame_names + (name,),
            frame_bodies=np.append(self.frame_bodies, body),
            frame_placements=np.concatenate([self.frame_placements, T[None]]),
        )

    # ------------------------------------------------------------------ collision geometry
    def _attachment(self, where: str) -> tuple[int, Array]:
        """(body, placement in the body frame) of a body, frame or the world by name."""
        if where in (self.root_name, "world"):
            return -1, np.eye(4)
        if where in self.body_names or where in self.joint_names:
            return self.body_id(where), np.eye(4)
        k = self.frame_id(where)
        return int(self.frame_bodies[k]), self.frame_placements[k]

    def with_geometry(self, attach: str, kind: str, size: ArrayLike = (), placement: Array | None = None, *,
                      name: str | None = None,
                      friction: float = 1.0, stiffness: float | None = None, damping: float | None = None) -> "Model":
        """A new model with a collision geometry on body or frame `attach` ("world" for static geometry),
        at 4x4 `placement` in that frame; kind and size as in :class:`Geometry`."""
        body, T = self._attachment(attach)
        P = np.eye(4) if placement is None else np.asarray(placement, dtype=float)
        name = name or f"{attach}_{kind}_{len(self.geometries)}"
        if P.shape != (4, 4):
            raise ModelError(f"geometry {name!r}: placement must be a 4x4 transform, got shape {P.shape}")
        g = Geometry(name, body, kind, T @ P, tuple(np.atleast_1d(np.asarray(size, dtype=float))), None,
                     friction, stiffness, damping)
        return self.replace(geometries=self.geometries + (g,))

    def with_contact_exclusion(self, a: str, b: str) -> "Model":
        """A new model in which bodies (or frames' bodies) `a` and `b` never touch."""
        pair = (self._attachment(a)[0], self._attachment(b)[0])
        return self.replace(contact_exclusions=self.contact_exclusions + (pair,))

    def combined(self, other: "Model", prefix: str = "") -> "Model":
        """One scene of this model and `other` side by side: other's bodies, joints, frames and
        geometries follow this model's (names prefixed by `prefix`), its world frame is this
        world. Named configurations of this model continue with other's initial configuration;
        gravity is this model's."""
        nb = self.nbodies
        shift = lambda idx: np.where(np.asarray(idx) >= 0, np.asarray(idx) + nb, -1)  # noqa: E731
        name = lambda n: prefix + n  # noqa: E731
        keep = [k for k, (f, b) in enumerate(zip(other.frame_names, other.frame_bodies)) if f != other.root_name]
        geometries = tuple(dataclasses.replace(g, name=name(g.name), body=int(shift(g.body))) for g in other.geometries)
        tail = other.initial_configuration()
        named = {k: np.concatenate([v, tail]) for k, v in self.named_configurations.items()}
        if "initial" not in named:
            named["initial"] = np.concatenate([self.initial_configuration(), tail])
        cat = lambda a, b: np.concatenate([a, b])  # noqa: E731
        return Model(
            name=f"{self.name}+{other.name}",
            body_names=self.body_names + tuple(map(name, other.body_names)),
            joint_names=self.joint_names + tuple(map(name, other.joint_names)),
            joint_types=self.joint_types + other.joint_types,
            parents=cat(self.parents, shift(other.parents)),
            joint_axes=cat(self.joint_axes, other.joint_axes).reshape(-1, 3),
            joint_placements=cat(self.joint_placements, other.joint_placements).reshape(-1, 4, 4),
            body_offsets=cat(self.body_offsets, other.body_offsets).reshape(-1, 4, 4),
            inertial=cat(self.inertial, other.inertial).reshape(-1, 10),
            lower=cat(self.lower, other.lower), upper=cat(self.upper, other.upper),
            velocity_limit=cat(self.velocity_limit, other.velocity_limit),
            effort_limit=cat(self.effort_limit, other.effort_limit),
            viscous=cat(self.viscous, other.viscous), coulomb=cat(self.coulomb, other.coulomb),
            armature=cat(self.armature, other.armature), gravity=self.gravity,
            frame_names=self.frame_names + tuple(name(other.frame_names[k]) for k in keep),
            frame_bodies=cat(self.frame_bodies, shift(other.frame_bodies[keep])).astype(np.int64),
            frame_placements=cat(self.frame_placements, other.frame_placements[keep]).reshape(-1, 4, 4),
            geometries=self.geometries + geometries,
            contact_exclusions=self.contact_exclusions + tuple((int(shift(a)), int(shift(b)))
                                                               for a, b in other.contact_exclusions),
            root_name=self.root_name, named_configurations=named, source=self.source,
        )

    def geometry_id(self, name: str) -> int:
        """Index of the geometry `name` in `geometries`; ModelError naming the nearest names if unknown."""
        names = [g.name for g in self.geometries]
        if name in names:
            return names.index(name)
        raise ModelError(suggest(name, names, f"geometry of model {self.name!r}:"))

    # ------------------------------------------------------------------ checks
    def validate(self, allow_massless: bool = False) -> list[str]:
        """Every physical-validity violation of the inertias, one message per problem (empty if valid)."""
        problems = []
        for i, name in enumerate(self.body_names):
            for p in _inertia.physical_violations(self.inertial[i], allow_massless=allow_massless):
                problems.append(f"body {name!r}: {p}")
        return problems

    def check_physical(self, allow_massless: bool = False, where: str = "") -> None:
        """Raise ModelError listing every violation found by :meth:`validate`."""
        problems = self.validate(allow_massless=allow_massless)
        if problems:
            src = f"{where}: " if where else ""
            raise ModelError(
                f"{src}model {self.name!r} has non-physical inertias:\n  " + "\n  ".join(problems)
                + "\n(pass check_inertia=False to load it anyway)"
            )

    def singular_bodies(self) -> dict[str, str]:
        """Bodies whose joint moves no mass, so that M(q) is singular: {body name: message}.

        A leaf body is singular when its joint axis sees no inertia (revolute: no moment of
        inertia about the axis; prismatic: no mass; free: no mass or a zero principal moment). A
        body with children is singular only when it and every body it carries have no mass and no
        inertia. Armature on the joint's dofs makes it regular. Tolerance: 1e-12 of the largest
        inertial parameter of the model.
        """
        tol = 1e-12 * float(np.abs(self.inertial).max(initial=0.0)) + 1e-300
        empty = np.all(np.abs(self.inertial) <= tol, axis=1)
        carried_empty = empty.copy()  # the body and all its descendants have no inertia
        has_child = np.zeros(self.nbodies, bool)
        for i in range(self.nbodies - 1, -1, -1):  # parents come first: children are visited before them
            p = self.parents[i]
            if p >= 0:
                has_child[p] = True
                carried_empty[p] &= carried_empty[i]
        problems = {}
        for i, name in enumerate(self.body_names):
            dofs = slice(self.v_index[i], self.v_index[i] + self.joint_nv[i])
            if np.any(self.armature[dofs] > 0):
                continue
            kind = self.joint_types[i]
            if has_child[i]:
                singular = bool(carried_empty[i])
            elif kind == "prismatic":
                singular = self.inertial[i, 0] <= tol
            elif kind == "free":
                m, _, I_c = _inertia.mass_com_inertia(self.inertial[i])
                singular = m <= tol or np.linalg.eigvalsh(I_c)[0] <= tol
            else:  # revolute: the moment of inertia about the joint axis, in the joint frame
                T = self.body_offsets[i]
                phi = _inertia.transform_parameters(self.inertial[i], T[:3, :3], T[:3, 3])
                axis = self.joint_axes[i]
                singular = float(axis @ _inertia.inertia_matrix(phi) @ axis) <= tol
            if singular:
                what = "it and the bodies it carries have" if has_child[i] else "it has"
                problems[name] = (f"body {name!r} (joint {self.joint_names[i]!r}): {what} no inertia along the "
                                  f"{kind} joint's motion, so the mass matrix is singular")
        return problems

    # ------------------------------------------------------------------ configurations
    def neutral_configuration(self) -> Array:
        """Zero joint values and identity quaternions (shape (nq,))."""
        q = np.zeros(self.nq)
        for i in np.flatnonzero(self.joint_codes == FREE):
            q[self.q_index[i] + 6] = 1.0
        return q

    def initial_configuration(self) -> Array:
        """Where a simulation starts without q0: the named configuration "initial" (an MJCF file's
        qpos0) when the model has one, else the neutral configuration."""
        initial = self.named_configurations.get("initial")
        return np.array(initial) if initial is not None else self.neutral_configuration()

    def home_configuration(self) -> Array:
        """The named configuration "home" when the model has one, else the neutral configuration."""
        home = self.named_configurations.get("home")
        return np.array(home) if home is not None else self.neutral_configuration()

    def random_configuration(self, n: int | None = None, seed: np.random.Generator | int | None = None, *,
                             rng: np.random.Generator | int | None = None) -> Array:
        """Configurations drawn uniformly within limits (shape (nq,) or (n, nq)).

        Unlimited revolute joints draw from [-pi, pi], unlimited prismatic ones from [-1, 1] m,
        free joints a position in [-1, 1]^3 m and a uniformly random unit quaternion.
        seed: an int or a numpy Generator (rng= is its deprecated name).
        """
        from .._inputs import generator

        rng = generator(seed, "random_configuration", rng)
        m = 1 if n is None else int(n)
        q = np.empty((m, self.nq))
        for i, t in enumerate(self.joint_types):
            k = self.q_index[i]
            if t == "free":
                q[:, k : k + 3] = rng.uniform(-1.0, 1.0, (m, 3))
                quat = rng.normal(size=(m, 4))
                q[:, k + 3 : k + 7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
                continue
            default = np.pi if t in ("revolute", "continuous") else 1.0
            lo = self.lower[k] if np.isfinite(self.lower[k]) else -default
            hi = self.upper[k] if np.isfinite(self.upper[k]) else default
            q[:, k] = rng.uniform(lo, hi, m)
        return q[0] if n is None else q

    # ------------------------------------------------------------------ loaders
    @classmethod
    def from_urdf(cls, source: str | bytes | os.PathLike, **options) -> "Model":
        """Load a URDF from a path or an XML string; see :func:`robodyn.io.urdf.load_urdf`."""
        from ..io.urdf import load_urdf

        return load_urdf(source, **options)

    @classmethod
    def from_dh(cls, rows: Sequence[Mapping[str, object] | Sequence[object]], convention: str = "standard",
                **options) -> "Model":
        """Build a serial arm from a Denavit-Hartenberg table; see :func:`robodyn.io.dh.model_from_dh`."""
        from ..io.dh import model_from_dh

        return model_from_dh(rows, convention=convention, **options)

    @classmethod
    def from_mjcf(cls, source: str | bytes | os.PathLike, **options) -> "Model":
        """Load an MJCF scene from a path or an XML string; see :func:`robodyn.io.mjcf.load_mjcf`."""
        from ..io.mjcf import load_mjcf

        return load_mjcf(source, **options)

    def to_urdf(self, path: str | os.PathLike | None = None) -> str:
        """URDF text of this model (written atomically to `path` when given)."""
        from ..io.urdf_writer import write_urdf

        return write_urdf(self, path)

    def to_mjcf(self, path: str | os.PathLike | None = None, **options) -> str:
        """MJCF text of this model (written atomically to `path` when given); options as
        :func:`robodyn.io.mjcf_writer.write_mjcf`."""
        from ..io.mjcf_writer import write_mjcf

        return write_mjcf(self, path, **options)

    # ------------------------------------------------------------------ display
    def summary(self) -> str:
        """A readable description: bodies, joints (type, axis, limits), masses and frames (as `robodyn info`)."""
        from ..info import model_summary

        return model_summary(self)

    def __repr__(self) -> str:
        return f"Model({self.name!r}: {self.nbodies} bodies, nq={self.nq}, nv={self.nv}, {self.nframes} frames)"
