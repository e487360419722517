"""MJCF (MuJoCo XML) loader: bodies, joints, inertias, collision geoms, defaults and keyframes.

Parsed with defusedxml (entity expansion and external entities are refused); errors are
:class:`robodyn.MJCFError` naming the file, the line and the element. The compiled model agrees
with MuJoCo's (``mujoco.MjModel``) on masses, centres of mass, inertias, kinematics, geom poses,
gravity and joint ranges, and so on the mass matrix.

Mapping to robodyn
    * Each MJCF body is a frame of its own name at the MJCF body frame. A body with one hinge
      (slide) joint becomes a revolute (prismatic) robodyn body whose joint placement puts the
      axis through the joint's ``pos``; a body with several joints becomes a chain of massless
      bodies ``<body>__<joint>`` (one joint each), the last one, named after the MJCF body,
      carrying the mass. Bodies without joints are welded (merged into their parent).
    * Hinge and slide coordinates are ``q = qpos - ref``: the joint's ``ref`` is handled exactly
      (the body is at its file pose at q = 0, as MuJoCo's body is at qpos0), ranges and keyframes
      are shifted by ``ref``. Free joints: ``q = (x, y, z, qx, qy, qz, qw)`` is MuJoCo's
      ``qpos = (x, y, z, qw, qx, qy, qz)`` reordered; the velocity is robodyn's body-frame twist
      (MuJoCo's free-joint linear velocity is in the world frame).
    * Named configurations: "initial" (MuJoCo's qpos0: free bodies at their file pose, other
      joints 0) and one per ``<keyframe><key>`` (unnamed keys: ``key<k>``).
    * Geoms become :class:`robodyn.Geometry` (name: the geom's name or ``<body>_geom<k>``, k
      counting the body's geoms in file order): plane, sphere, capsule, cylinder, box (sizes
      converted to robodyn's full lengths), mesh (the asset's file, joined to ``meshdir``, and
      scale; never opened). Geoms with ``contype = conaffinity = 0`` are visual only: no
      collision geometry, but they count for the inertia as in MuJoCo. ``friction``'s first
      number is mu; other contact parameters (solref, solimp, condim, margins, bitmasks beyond
      "both zero") are not represented.
    * Joint damping -> viscous, frictionloss -> coulomb, armature -> armature, range -> limits.
    * ``<contact><exclude>`` -> contact exclusions; with ``filter_parent`` (MuJoCo's default)
      also every moving body and its moving parent when both have collision geometry.
    * ``balanceinertia`` is not applied: check_inertia reports the bodies it would change.
    * ``<site>`` -> frames (renamed ``<site>_site`` if the name is taken by a body).

Refused (MJCFError): ball joints, free joints below the top level or combined with other
joints, ``<include>``, composite/flexcomp/replicate/attach/plugin elements, hfield and sdf
geoms, primitives fitted to meshes, inertia from mesh geoms (give the body an ``<inertial>``),
``shellinertia``, free-joint alignment (``align``/``alignfree``), ``settotalmass``,
``coordinate="global"``, joints inside ``<frame>``. Mesh geoms keep the file's pose (MuJoCo
re-centres meshes on their inertial frame, so its geom_xpos differs for meshes).

Physics robodyn cannot represent is refused by default and dropped with a warning when
``unsupported="warn"``: equality constraints, tendons, explicit contact pairs, joint springs
(``stiffness``, ``springdamper``), polynomial damping, gravity compensation, damping, armature
or friction loss on free joints, ``boundmass``/``boundinertia``, and ellipsoid collision geoms
(their mass is kept; as collision geometry they are dropped). Actuators, sensors, cameras,
lights, textures, materials and visual settings are ignored silently.

The time step is not part of a Model: read it with :func:`mjcf_timestep`.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..errors import DataError, MJCFError, ModelError, nearest_names
from ..model.builder import ModelBuilder
from ..model.inertia import parameters_from_inertia, physical_violations
from ..model.model import Model
from ..model.spatial import matrix_to_quaternion, quaternion_to_matrix, transform
from .xmltree import Element, XMLParseError, parse_xml

Array = np.ndarray

_ORIENTATIONS = ("quat", "axisangle", "euler", "xyaxes", "zaxis")
_PARTIAL = ("size", "friction")  # numeric attributes an element may give only a prefix of
_EPS = 1e-14  # mjEPS
_IGNORED_TOP = {"visual", "statistic", "actuator", "sensor", "custom", "size", "keyframe", "compiler", "option",
                "asset", "default", "worldbody", "contact", "equality", "tendon", "extension", "deformable"}
_IGNORED_IN_BODY = {"camera", "light"}
_REFUSED_IN_BODY = {"composite", "flexcomp", "replicate", "attach", "plugin", "skin"}
_MUJOCO_GEOM_TYPES = ("plane", "hfield", "sphere", "capsule", "ellipsoid", "cylinder", "box", "mesh", "sdf")


# ---------------------------------------------------------------------- small geometry helpers
def _quat_wxyz_matrix(q: Array) -> Array:
    """Rotation matrix of a (w, x, y, z) quaternion (normalised here)."""
    q = np.asarray(q, dtype=float)
    return quaternion_to_matrix(np.array([q[1], q[2], q[3], q[0]]) / np.linalg.norm(q))


def _axis_angle_matrix(axis: Array, angle: float) -> Array:
    s = math.sin(angle / 2)
    return _quat_wxyz_matrix([math.cos(angle / 2), s * axis[0], s * axis[1], s * axis[2]])


def _z_to_vector(vec: Array) -> Array:
    """MuJoCo's minimal rotation taking +z to the unit vector `vec` (180 deg about x if opposite)."""
    axis = np.cross([0.0, 0.0, 1.0], vec)
    s = np.linalg.norm(axis)
    axis = np.array([1.0, 0.0, 0.0]) if s < 1e-10 else axis / s
    return _axis_angle_matrix(axis, math.atan2(s, vec[2]))


def _geom_mass_inertia(kind: str, size: Array, density: float, mass: float | None) -> tuple[float, Array]:
    """(mass, principal inertia about the geom centre) of a uniform primitive, MuJoCo's formulas.

    `size` is MuJoCo's: radius and half-length for capsule/cylinder, half-sizes for a box, radii
    for an ellipsoid. `mass`, when given, overrides `density`.
    """
    r = size[0]
    if kind == "sphere":
        volume = 4 * math.pi * r**3 / 3
    elif kind == "capsule":
        volume = math.pi * (r * r * 2 * size[1] + 4 * r**3 / 3)
    elif kind == "cylinder":
        volume = math.pi * r * r * 2 * size[1]
    elif kind == "ellipsoid":
        volume = 4 * math.pi * size[0] * size[1] * size[2] / 3
    elif kind == "box":
        volume = 8 * size[0] * size[1] * size[2]
    else:
        return 0.0, np.zeros(3)
    m = density * volume if mass is None else mass
    if kind == "sphere":
        return m, np.full(3, 2 * m * r * r / 5)
    if kind == "capsule":
        h = 2 * size[1]
        ms = m * 4 * r / (4 * r + 3 * h)  # the two hemispheres' share of the mass
        mc = m - ms
        ixx = mc * (3 * r * r + h * h) / 12 + 2 * ms * r * r / 5 + ms * h * (3 * r + 2 * h) / 8
        return m, np.array([ixx, ixx, mc * r * r / 2 + 2 * ms * r * r / 5])
    if kind == "cylinder":
        h = 2 * size[1]
        ixx = m * (3 * r * r + h * h) / 12
        return m, np.array([ixx, ixx, m * r * r / 2])
    a, b, c = size[:3]
    if kind == "ellipsoid":
        return m, m / 5 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    return m, m / 3 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])  # box, half-sizes


# ---------------------------------------------------------------------- parsing context
@dataclass
class _JointInfo:
    name: str
    type: str  # robodyn type
    ref: float  # qpos0 (rad or m); for free joints unused
    free_pose: Array | None = None  # 4x4 world pose of a free body at qpos0


@dataclass
class _Context:
    label: str
    directory: str
    unsupported: str
    degree: bool = True
    eulerseq: str = "xyz"
    inertiafromgeom: str = "auto"
    autolimits: bool = True
    inertiagroup: tuple[int, int] = (0, 5)
    meshdir: str = ""
    defaults: dict = field(default_factory=lambda: {"main": {}})
    meshes: dict = field(default_factory=dict)
    nbody: int = 1
    dropped: list = field(default_factory=list)

    # -------------------------------------------------------------- messages
    def where(self, el: Element) -> str:
        return f"{self.label}:{el.line}"

    def error(self, el: Element, what: str) -> MJCFError:
        name = el.get("name")
        tag = f"<{el.tag} name={name!r}>" if name is not None else f"<{el.tag}>"
        return MJCFError(f"{self.where(el)}: {tag}: {what}")

    def refuse(self, el: Element, what: str) -> None:
        """Physics robodyn cannot represent: an error, or a warning when unsupported='warn'."""
        if self.unsupported == "error":
            raise MJCFError(str(self.error(el, what)) + " (pass unsupported='warn' to drop it with a warning)")
        self.dropped.append(str(self.error(el, what)) + " (dropped)")

    # -------------------------------------------------------------- attributes
    def numbers(self, el: Element, attrs: dict, key: str, n: int | tuple[int, ...],
                default: ArrayLike | None = None) -> Array | None:
        raw = attrs.get(key)
        if raw is None:
            return None if default is None else np.asarray(default, dtype=float)
        try:
            vals = np.array([float(x) for x in raw.split()])
        except ValueError:
            raise self.error(el, f"attribute {key}={raw!r} is not a list of numbers") from None
        counts = (n,) if isinstance(n, int) else n
        if len(vals) not in counts or not np.all(np.isfinite(vals)):
            want = " or ".join(str(c) for c in counts)
            raise self.error(el, f"attribute {key}={raw!r} must be {want} finite number(s)")
        return vals

    def scalar(self, el: Element, attrs: dict, key: str, default: float) -> float:
        v = self.numbers(el, attrs, key, 1)
        return default if v is None else float(v[0])

    def flag(self, el: Element, attrs: dict, key: str, default: str,
             allowed: tuple[str, ...] = ("true", "false")) -> str:
        v = attrs.get(key, default)
        if v not in allowed:
            raise self.error(el, f"attribute {key}={v!r} must be one of {', '.join(allowed)}")
        return v

    def angle(self, x: float) -> float:
        return x * math.pi / 180 if self.degree else x

    def rotation(self, el: Element, attrs: dict) -> Array:
        """Rotation matrix from quat / axisangle / euler / xyaxes / zaxis (at most one)."""
        given = [k for k in _ORIENTATIONS if k in attrs]
        if len(given) > 1:
            raise self.error(el, f"orientation given twice ({', '.join(given)}); use one of them")
        if not given:
            return np.eye(3)
        key = given[0]
        if key == "quat":
            q = self.numbers(el, attrs, key, 4)
            if np.linalg.norm(q) < _EPS:
                raise self.error(el, "quat must be nonzero")
            return _quat_wxyz_matrix(q)
        if key == "axisangle":
            v = self.numbers(el, attrs, key, 4)
            n = np.linalg.norm(v[:3])
            if n < _EPS:
                raise self.error(el, "axisangle axis too small")
            return _axis_angle_matrix(v[:3] / n, self.angle(v[3]))
        if key == "euler":
            v = self.numbers(el, attrs, key, 3)
            R = np.eye(3)
            for ch, a in zip(self.eulerseq, v):
                Ri = _axis_angle_matrix(np.eye(3)["xyz".index(ch.lower())], self.angle(a))
                R = R @ Ri if ch.islower() else Ri @ R  # lower case: moving axes
            return R
        if key == "xyaxes":
            v = self.numbers(el, attrs, key, 6)
            x, y = v[:3], v[3:]
            if np.linalg.norm(x) < _EPS:
                raise self.error(el, "xyaxes: x axis too small")
            x = x / np.linalg.norm(x)
            y = y - x * (x @ y)
            if np.linalg.norm(y) < _EPS:
                raise self.error(el, "xyaxes: y axis too small or parallel to x")
            y = y / np.linalg.norm(y)
            return np.column_stack([x, y, np.cross(x, y)])
        v = self.numbers(el, attrs, key, 3)
        if np.linalg.norm(v) < _EPS:
            raise self.error(el, "zaxis too small")
        return _z_to_vector(v / np.linalg.norm(v))

    def pose(self, el: Element, attrs: dict) -> Array:
        return transform(self.rotation(el, attrs), self.numbers(el, attrs, "pos", 3, (0.0, 0.0, 0.0)))

    # -------------------------------------------------------------- defaults
    def resolved(self, el: Element, childclass: str | None) -> dict:
        """The element's attributes over those of its defaults class."""
        cls = el.get("class") or childclass or "main"
        if cls not in self.defaults:
            raise self.error(el, f"unknown class {cls!r}; {nearest_names(cls, self.defaults)}")
        return _overlay(self.defaults[cls].get(el.tag, {}), el.attrib)


def _overlay(base: dict, top: dict) -> dict:
    """Attributes `top` over `base`: an orientation in `top` replaces any in `base`, and
    size/friction given in part replace only their leading numbers (as MuJoCo reads them)."""
    out = dict(base)
    if any(k in top for k in _ORIENTATIONS):
        for k in _ORIENTATIONS:
            out.pop(k, None)
    for k, v in top.items():
        if k in _PARTIAL and k in out:
            old, new = out[k].split(), v.split()
            v = " ".join(new + old[len(new):])
        out[k] = v
    return out


def _read_source(source) -> tuple[str, str, str]:
    """(xml text, label for messages, directory) from a path or an XML string."""
    if isinstance(source, Path) or (isinstance(source, str) and "<" not in source):
        path = Path(source)
        if not path.is_file():
            raise MJCFError(f"MJCF file not found: {str(path)!r}")
        return path.read_text(encoding="utf-8"), str(path), str(path.parent)
    if isinstance(source, bytes):
        source = source.decode("utf-8")
    return source, "<mjcf string>", os.getcwd()


def _parse(source) -> tuple[Element, str, str]:
    text, label, directory = _read_source(source)
    try:
        root = parse_xml(text)
    except XMLParseError as e:
        line = f":{e.line}" if e.line else ""
        raise MJCFError(f"{label}{line}: {e}") from None
    if root.tag != "mujoco":
        raise MJCFError(f"{label}:{root.line}: <{root.tag}>: the root element must be <mujoco>")
    return root, label, directory


def mjcf_timestep(source: str | bytes | os.PathLike) -> float:
    """The simulation time step (s) of an MJCF file or string: ``<option timestep>``, default 0.002."""
    root, label, _ = _parse(source)
    ctx = _Context(label, "", "error")
    dt = 0.002
    for opt in root.findall("option"):
        dt = ctx.scalar(opt, opt.attrib, "timestep", dt)
    if not dt > 0:
        raise MJCFError(f"{label}: timestep must be positive, got {dt}")
    return dt


# ---------------------------------------------------------------------- the loader
def load_mjcf(source: str | bytes | os.PathLike, *, unsupported: str = "error", check_inertia: bool = True,
              allow_massless: bool = False,
              filter_parent: bool = True, gravity: ArrayLike | None = None) -> Model:
    """Load an MJCF file path or XML string into a Model (see the module docstring for the mapping).

    unsupported: "error" (default) refuses physics robodyn cannot represent (tendons, equality
        constraints, joint springs, ...); "warn" drops it with one warning listing what was dropped.
    check_inertia: raise MJCFError listing every non-physical body inertia (the massless
        intermediate bodies of multi-joint MJCF bodies are always allowed).
    allow_massless: accept other bodies of zero mass and inertia.
    filter_parent: exclude contacts between each body and its moving parent (MuJoCo's default).
    gravity: override the file's gravity (m/s^2).
    """
    if unsupported not in ("error", "warn"):
        raise DataError(f"unsupported must be 'error' or 'warn', got {unsupported!r}")
    root, label, directory = _parse(source)
    ctx = _Context(label, directory, unsupported)
    for el in root.children:
        if el.tag == "include":
            raise ctx.error(el, "<include> is not supported; merge the included file into this one")
        if el.tag not in _IGNORED_TOP:
            raise ctx.error(el, f"unknown or unsupported top-level element <{el.tag}>")
    for el in root.findall("compiler"):
        _compiler(ctx, el)
    g = np.array([0.0, 0.0, -9.81])
    for el in root.findall("option"):
        g = ctx.numbers(el, el.attrib, "gravity", 3, g)
        for flag in el.findall("flag"):
            if flag.get("gravity") == "disable":
                g = np.zeros(3)
    if gravity is not None:
        g = np.asarray(gravity, dtype=float)
    for el in root.findall("default"):
        _defaults(ctx, el, {}, el.get("class") or "main", top=True)
    for el in root.findall("asset"):
        _assets(ctx, el)
    for tag in ("equality", "tendon"):
        for el in root.findall(tag):
            for c in el.children:
                ctx.refuse(c, f"robodyn cannot represent {tag} elements")
    for el in root.findall("deformable"):
        for c in el.children:
            raise ctx.error(c, "deformable objects are not supported")
    for el in root.findall("extension"):
        for c in el.children:
            raise ctx.error(c, "plugins are not supported")

    builder = ModelBuilder(root.get("model") or "mjcf", gravity=g)
    builder.source = label
    builder.add_link("world", where=f"{label}:{root.line}")
    loader = _Loader(ctx, builder)
    for wb in root.findall("worldbody"):
        loader.worldbody(wb)
    loader.finish_sites()
    for el in root.findall("contact"):
        for c in el.children:
            if c.tag == "exclude":
                a, b = c.get("body1"), c.get("body2")
                for n in (a, b):
                    if n not in builder.links:
                        raise ctx.error(c, f"unknown body {n!r}")
                builder.exclude_contact(a, b)
            elif c.tag == "pair":
                ctx.refuse(c, "explicit contact pairs are not represented")
            else:
                raise ctx.error(c, f"unknown contact element <{c.tag}>")
    builder.named_configurations["initial"] = loader.configuration(None)
    for k, key in enumerate(el for kf in root.findall("keyframe") for el in kf.findall("key")):
        qpos = ctx.numbers(key, key.attrib, "qpos", loader.nqpos) if key.get("qpos") is not None else None
        builder.named_configurations[key.get("name") or f"key{k}"] = loader.configuration(qpos)
    try:
        model = builder.build()
    except MJCFError:
        raise
    except ModelError as e:
        raise MJCFError(f"{label}: {e}") from None
    if filter_parent:
        model = loader.parent_exclusions(model)
    if check_inertia:
        problems = []
        for i, name in enumerate(model.body_names):
            if name in loader.intermediate:
                continue
            problems += [f"{loader.where.get(name, label)}: body {name!r}: {p}"
                         for p in physical_violations(model.inertial[i], allow_massless=allow_massless)]
        if problems:
            raise MJCFError(f"{label}: non-physical inertial parameters:\n  " + "\n  ".join(problems)
                            + "\n(pass check_inertia=False to load anyway, allow_massless=True for massless bodies)")
    if ctx.dropped:
        warnings.warn("MJCF physics robodyn cannot represent was dropped:\n  " + "\n  ".join(ctx.dropped),
                      stacklevel=2)
    return model


def _compiler(ctx: _Context, el: Element) -> None:
    a = el.attrib
    ctx.degree = ctx.flag(el, a, "angle", "degree" if ctx.degree else "radian", ("degree", "radian")) == "degree"
    seq = a.get("eulerseq", ctx.eulerseq)
    if len(seq) != 3 or any(c not in "xyzXYZ" for c in seq):
        raise ctx.error(el, f"eulerseq={seq!r} must be 3 characters from x, y, z, X, Y, Z")
    ctx.eulerseq = seq
    ctx.inertiafromgeom = ctx.flag(el, a, "inertiafromgeom", ctx.inertiafromgeom, ("true", "false", "auto"))
    ctx.autolimits = ctx.flag(el, a, "autolimits", "true" if ctx.autolimits else "false") == "true"
    if a.get("coordinate", "local") != "local":
        raise ctx.error(el, "coordinate='global' is not supported (MuJoCo removed it too)")
    if a.get("inertiagrouprange") is not None:
        lo, hi = ctx.numbers(el, a, "inertiagrouprange", 2)
        ctx.inertiagroup = (int(lo), int(hi))
    for key in ("boundmass", "boundinertia"):
        if ctx.scalar(el, a, key, 0.0) > 0:
            ctx.refuse(el, f"{key} is not applied")
    if ctx.flag(el, a, "alignfree", "false") == "true":
        raise ctx.error(el, "alignfree='true' moves free bodies' frames; not supported")
    if ctx.scalar(el, a, "settotalmass", -1.0) > 0:
        raise ctx.error(el, "settotalmass is not supported; scale the model with Model.with_scaled_inertia")
    ctx.meshdir = a.get("meshdir", a.get("assetdir", ctx.meshdir))


def _defaults(ctx: _Context, el: Element, inherited: dict, name: str, top: bool = False) -> None:
    if name in ctx.defaults and not (top and name == "main"):
        raise ctx.error(el, f"defaults class {name!r} is defined twice")
    own = {tag: dict(v) for tag, v in inherited.items()}
    if top and name == "main":
        own = ctx.defaults["main"]
    for c in el.children:
        if c.tag != "default":
            own[c.tag] = _overlay(own.get(c.tag, {}), c.attrib)
    ctx.defaults[name] = own
    for c in el.findall("default"):
        cname = c.get("class")
        if not cname:
            raise ctx.error(c, "nested <default> without a class name")
        _defaults(ctx, c, own, cname)


def _assets(ctx: _Context, el: Element) -> None:
    for c in el.findall("mesh"):
        a = ctx.resolved(c, None)
        file = a.get("file")
        name = a.get("name") or (Path(file).stem if file else None)
        if not name:
            raise ctx.error(c, "mesh without a name or file")
        scale = ctx.numbers(c, a, "scale", 3, (1.0, 1.0, 1.0))
        path = os.path.join(ctx.meshdir, file) if file else None
        ctx.meshes[name] = (path, np.abs(scale))


class _Loader:
    """Walks the body tree, adding links, joints, geometries and sites to a ModelBuilder."""

    def __init__(self, ctx: _Context, builder: ModelBuilder):
        self.ctx = ctx
        self.b = builder
        self.joints: list[_JointInfo] = []
        self.intermediate: set[str] = set()
        self.where: dict[str, str] = {}
        self.sites: list[tuple[str, str, Array]] = []
        self.moving_parent: list[tuple[str, str]] = []  # (MJCF body, nearest moving ancestor)
        self.nqpos = 0
        self.nworldgeoms = 0

    # -------------------------------------------------------------- tree walk
    def collect_geoms(self, container: Element, prefix: Array, childclass: str | None) -> list:
        """(geom element, pose of its container in the body frame, class) of the geoms of a body,
        including those inside its <frame>s, in file order."""
        out = []
        for el in container.children:
            if el.tag == "geom":
                out.append((el, prefix, childclass))
            elif el.tag == "frame":
                out += self.collect_geoms(el, prefix @ self.ctx.pose(el, el.attrib), self.frame_class(el, childclass))
        return out

    def frame_class(self, el: Element, childclass: str | None) -> str | None:
        cc = el.get("childclass") or childclass
        if cc is not None and cc not in self.ctx.defaults:
            raise self.ctx.error(el, f"unknown childclass {cc!r}; {nearest_names(cc, self.ctx.defaults)}")
        return cc

    def children(self, container: Element, link: str, prefix: Array, childclass: str | None, static: bool,
                 moving: str | None) -> None:
        """Sites, frames and child bodies of `container` (geoms are collected separately);
        `prefix` is the container's pose in the frame of `link` (not the identity inside <frame>)."""
        ctx = self.ctx
        for el in container.children:
            if el.tag == "geom":
                continue
            if el.tag == "site":
                self.site(el, link, prefix, childclass)
            elif el.tag == "body":
                self.body(el, link, prefix, childclass, static, moving)
            elif el.tag == "frame":
                self.children(el, link, prefix @ ctx.pose(el, el.attrib), self.frame_class(el, childclass), static,
                              moving)
            elif el.tag in ("joint", "freejoint", "inertial"):
                if container.tag == "worldbody":
                    raise ctx.error(el, f"the world body cannot have <{el.tag}>")
                if container.tag == "frame":
                    raise ctx.error(el, f"<{el.tag}> inside <frame> is not supported; put it in the body")
            elif el.tag in _IGNORED_IN_BODY:
                continue
            elif el.tag in _REFUSED_IN_BODY:
                raise ctx.error(el, f"<{el.tag}> is not supported")
            else:
                raise ctx.error(el, f"unknown element <{el.tag}> in <{container.tag}>")

    def worldbody(self, wb: Element) -> None:
        geoms = self.collect_geoms(wb, np.eye(4), None)
        self.children(wb, "world", np.eye(4), None, True, None)
        self.add_geoms("world", geoms, static=True, name="world", start=self.nworldgeoms)
        self.nworldgeoms += len(geoms)

    def body(self, el: Element, parent_link: str, prefix: Array, childclass: str | None, parent_static: bool,
             moving_parent: str | None) -> None:
        ctx, b = self.ctx, self.b
        name = el.get("name") or f"body{ctx.nbody}"
        ctx.nbody += 1
        if name in b.links:
            raise ctx.error(el, f"body name {name!r} is used twice")
        cc = self.frame_class(el, childclass)
        T = prefix @ ctx.pose(el, el.attrib)
        joints = [c for c in el.children if c.tag in ("joint", "freejoint")]
        if ctx.flag(el, el.attrib, "mocap", "false") == "true" and joints:
            raise ctx.error(el, "a mocap body cannot have joints")
        if ctx.scalar(el, el.attrib, "gravcomp", 0.0) != 0:
            ctx.refuse(el, "gravity compensation (gravcomp) is not represented")
        specs = [self.joint_spec(j, cc, name, k) for k, j in enumerate(joints)]
        geoms = self.collect_geoms(el, np.eye(4), cc)
        phi = self.inertia(el, name, geoms)
        where = ctx.where(el)
        self.where[name] = where
        try:
            moving = self.add_body(el, name, parent_link, T, joints, specs, phi, where, moving_parent)
        except MJCFError:
            raise
        except ModelError as e:
            raise ctx.error(el, str(e)) from None
        if moving == name and moving_parent is not None:
            self.moving_parent.append((name, moving_parent))
        self.children(el, name, np.eye(4), cc, parent_static and not joints, moving)
        self.add_geoms(name, geoms, parent_static and not joints, name)

    def add_body(self, el: Element, name: str, parent_link: str, T: ArrayLike, joints: list[Element], specs: list[dict],
                 phi: ArrayLike, where: str, moving_parent: str | None) -> str | None:
        """Links and joints of one MJCF body; returns the body's moving (weld-root) MJCF body."""
        ctx, b = self.ctx, self.b
        if any(s["type"] == "free" for s in specs):
            j = joints[[s["type"] for s in specs].index("free")]
            if len(specs) > 1:
                raise ctx.error(j, f"a free joint must be the only joint of body {name!r}")
            if parent_link != "world":
                raise ctx.error(j, f"free joint of body {name!r} is not at the top level: its parent is "
                                   f"{parent_link!r}; robodyn free joints move a body relative to the world")
            b.add_link(name, phi, where=where)
            b.add_joint(specs[0]["name"], "free", "world", name, where=ctx.where(j))
            self.joints.append(_JointInfo(specs[0]["name"], "free", 0.0, T))
            self.nqpos += 7
            return name
        if not specs:
            b.add_link(name, phi, where=where)
            b.add_joint(f"{name}__weld", "fixed", parent_link, name, origin=T, where=where)
            return moving_parent
        prev, origin = parent_link, T
        for k, s in enumerate(specs):
            last = k == len(specs) - 1
            link = name if last else f"{name}__{s['name']}"
            if not last:
                if link in b.links:
                    raise ctx.error(joints[k], f"link name {link!r} for the joint's intermediate body is taken")
                self.intermediate.add(link)
            b.add_link(link, phi if last else None, where=where)
            p = s["pos"]
            lo, hi = s["limits"]
            b.add_joint(s["name"], s["type"], prev, link, origin=origin @ transform(None, p), axis=s["axis"],
                        offset=transform(None, -p), lower=lo, upper=hi, viscous=s["damping"],
                        coulomb=s["frictionloss"], armature=s["armature"], where=ctx.where(joints[k]))
            self.joints.append(_JointInfo(s["name"], s["type"], s["ref"]))
            self.nqpos += 1
            prev, origin = link, np.eye(4)
        return name

    def uses_geom_inertia(self, el: Element) -> bool:
        mode = self.ctx.inertiafromgeom
        return mode == "true" or (mode == "auto" and el.find("inertial") is None)

    # -------------------------------------------------------------- joints
    def joint_spec(self, j: Element, childclass: str | None, body: str, k: int) -> dict:
        ctx = self.ctx
        name = j.get("name") or f"{body}_joint{k}"
        if j.tag == "freejoint":
            if j.get("align", "auto") == "true":
                raise ctx.error(j, "free-joint alignment (align='true') moves the body frame; not supported")
            return {"name": name, "type": "free"}
        a = ctx.resolved(j, childclass)
        jtype = a.get("type", "hinge")
        if jtype == "ball":
            raise ctx.error(j, "robodyn cannot represent ball joints; replace it by three hinge joints with "
                               "axes 1 0 0, 0 1 0, 0 0 1 at the same pos")
        if jtype not in ("hinge", "slide", "free"):
            raise ctx.error(j, f"unknown joint type {jtype!r} (hinge, slide, free, ball)")
        stiff = ctx.numbers(j, a, "stiffness", (1, 2, 3), (0.0,))
        if np.any(stiff != 0):
            ctx.refuse(j, "joint stiffness (a spring) is not represented")
        if np.any(ctx.numbers(j, a, "springdamper", 2, (0.0, 0.0)) != 0):
            ctx.refuse(j, "joint springdamper is not represented")
        damping = ctx.numbers(j, a, "damping", (1, 2, 3), (0.0,))
        if np.any(damping[1:] != 0):
            ctx.refuse(j, "polynomial joint damping is not represented (only the linear coefficient is kept)")
        extra = {"damping": float(damping[0]), "frictionloss": ctx.scalar(j, a, "frictionloss", 0.0),
                 "armature": ctx.scalar(j, a, "armature", 0.0)}
        if jtype == "free":
            if a.get("align", "auto") == "true":
                raise ctx.error(j, "free-joint alignment (align='true') moves the body frame; not supported")
            if any(extra.values()):
                ctx.refuse(j, "damping, armature or frictionloss on a free joint is not represented")
            return {"name": name, "type": "free"}
        for key, val in extra.items():
            if val < 0:
                raise ctx.error(j, f"{key} must be non-negative, got {val}")
        hinge = jtype == "hinge"
        scale = self.ctx.angle if hinge else (lambda x: x)
        ref = scale(ctx.scalar(j, a, "ref", 0.0))
        axis = ctx.numbers(j, a, "axis", 3, (0.0, 0.0, 1.0))
        if np.linalg.norm(axis) < 1e-14:
            raise ctx.error(j, f"joint axis {a.get('axis')!r} is too small")
        limited = ctx.flag(j, a, "limited", "auto", ("true", "false", "auto"))
        rng = ctx.numbers(j, a, "range", 2)
        if limited == "auto":
            if rng is not None and not ctx.autolimits:
                raise ctx.error(j, "range without limited='true' while autolimits is false")
            limited = "true" if (rng is not None and ctx.autolimits) else "false"
        lo, hi = -np.inf, np.inf
        if limited == "true":
            if rng is None:
                rng = np.zeros(2)
            if rng[0] >= rng[1]:
                raise ctx.error(j, f"range {a.get('range')!r}: the lower limit must be below the upper limit")
            lo, hi = scale(rng[0]) - ref, scale(rng[1]) - ref
        return {"name": name, "type": "revolute" if hinge else "prismatic", "pos": ctx.numbers(j, a, "pos", 3, (0, 0, 0)),
                "axis": axis, "limits": (lo, hi), "ref": ref, **extra}

    # -------------------------------------------------------------- inertia and geoms
    def geom_shape(self, el: Element, attrs: dict, prefix: Array) -> tuple[str, Array, Array]:
        """(MuJoCo type, MuJoCo size, 4x4 placement in the body frame) of a geom."""
        ctx = self.ctx
        kind = attrs.get("type", "sphere")
        if kind not in _MUJOCO_GEOM_TYPES:
            raise ctx.error(el, f"unknown geom type {kind!r} ({', '.join(_MUJOCO_GEOM_TYPES)})")
        if kind in ("hfield", "sdf"):
            raise ctx.error(el, f"{kind} geoms are not supported")
        if attrs.get("mesh") is not None and kind != "mesh":
            raise ctx.error(el, f"a {kind} fitted to mesh {attrs.get('mesh')!r} is not supported")
        if ctx.flag(el, attrs, "shellinertia", "false") == "true":
            raise ctx.error(el, "shellinertia is not supported")
        size = ctx.numbers(el, attrs, "size", (1, 2, 3), (0.0, 0.0, 0.0))
        size = np.concatenate([size, np.zeros(3 - len(size))])
        fromto = ctx.numbers(el, attrs, "fromto", 6)
        if fromto is not None:
            if kind not in ("capsule", "cylinder", "box", "ellipsoid"):
                raise ctx.error(el, "fromto needs a capsule, cylinder, box or ellipsoid geom")
            if np.any(ctx.numbers(el, attrs, "pos", 3, (0, 0, 0)) != 0):
                raise ctx.error(el, "both pos and fromto given")
            vec = fromto[:3] - fromto[3:]  # MuJoCo's geom z axis points from `to` to `from`
            half = np.linalg.norm(vec) / 2
            if half < _EPS:
                raise ctx.error(el, "fromto points coincide")
            size = np.array([size[0], half, 0.0]) if kind in ("capsule", "cylinder") else np.array([size[0], size[0], half])
            T = transform(_z_to_vector(vec / (2 * half)), (fromto[:3] + fromto[3:]) / 2)
        else:
            T = ctx.pose(el, attrs)
        need = {"sphere": 1, "capsule": 2, "cylinder": 2, "box": 3, "ellipsoid": 3}.get(kind, 0)
        if np.any(size[:need] <= 0):
            raise ctx.error(el, f"a {kind} needs {need} positive size value(s), got size={attrs.get('size', '0 0 0')!r}")
        return kind, size, prefix @ T

    def inertia(self, body: Element, name: str, geoms: list) -> Array:
        """Standard parameters of the MJCF body in its frame, from <inertial> or from its geoms."""
        ctx = self.ctx
        inertial = body.find("inertial")
        if not self.uses_geom_inertia(body):
            if inertial is None:
                return np.zeros(10)
            a = inertial.attrib
            if a.get("pos") is None:
                raise ctx.error(inertial, "missing attribute 'pos'")
            if a.get("mass") is None:
                raise ctx.error(inertial, "missing attribute 'mass'")
            m = ctx.scalar(inertial, a, "mass", 0.0)
            if m < 0:
                raise ctx.error(inertial, f"mass {m} is negative")
            R = ctx.rotation(inertial, a)
            full = ctx.numbers(inertial, a, "fullinertia", 6)
            diag = ctx.numbers(inertial, a, "diaginertia", 3)
            if full is not None and diag is not None:
                raise ctx.error(inertial, "both diaginertia and fullinertia given")
            if full is not None:
                if any(k in a for k in _ORIENTATIONS):
                    raise ctx.error(inertial, "fullinertia and an inertial orientation cannot both be given")
                I = np.array([[full[0], full[3], full[4]], [full[3], full[1], full[5]], [full[4], full[5], full[2]]])
            else:
                I = R @ np.diag(diag if diag is not None else np.zeros(3)) @ R.T
            return parameters_from_inertia(m, ctx.numbers(inertial, a, "pos", 3), I)
        phi = np.zeros(10)
        lo, hi = ctx.inertiagroup
        for el, prefix, cc in geoms:
            a = ctx.resolved(el, cc)
            group = int(ctx.scalar(el, a, "group", 0))
            if not lo <= group <= hi:
                continue
            kind, size, T = self.geom_shape(el, a, prefix)
            mass = ctx.numbers(el, a, "mass", 1)
            density = ctx.scalar(el, a, "density", 1000.0)
            if kind == "mesh":
                if (mass is not None and mass[0] == 0) or (mass is None and density == 0):
                    continue
                raise ctx.error(el, f"the inertia of body {name!r} would come from this mesh, which robodyn does "
                                    "not read; give the body an <inertial> element")
            m, diag = _geom_mass_inertia(kind, size, density, None if mass is None else float(mass[0]))
            if m <= _EPS:
                continue
            R = T[:3, :3]
            phi += parameters_from_inertia(m, T[:3, 3], R @ np.diag(diag) @ R.T)
        return phi

    def add_geoms(self, link: str, geoms: list, static: bool, name: str, start: int = 0) -> None:
        ctx = self.ctx
        for k, (el, prefix, cc) in enumerate(geoms, start):
            a = ctx.resolved(el, cc)
            kind, size, T = self.geom_shape(el, a, prefix)
            gname = el.get("name") or f"{name}_geom{k}"
            visual = int(ctx.scalar(el, a, "contype", 1)) == 0 and int(ctx.scalar(el, a, "conaffinity", 1)) == 0
            if kind == "plane" and not static:
                raise ctx.error(el, "a plane can only belong to the world or a static body")
            if visual:
                continue
            mu = float(ctx.numbers(el, a, "friction", (1, 2, 3), (1.0,))[0])
            if kind == "ellipsoid":
                ctx.refuse(el, "ellipsoid collision geometry is not supported (its mass is kept)")
                continue
            filename = None
            if kind == "plane":
                dims = ()
            elif kind == "sphere":
                dims = (size[0],)
            elif kind in ("capsule", "cylinder"):
                dims = (size[0], 2 * size[1])
            elif kind == "box":
                dims = tuple(2 * size)
            else:  # mesh
                mesh = a.get("mesh")
                if mesh is None:
                    raise ctx.error(el, "a mesh geom needs a mesh attribute")
                if mesh not in ctx.meshes:
                            raise ctx.error(el, f"unknown mesh {mesh!r}; {nearest_names(mesh, ctx.meshes)}")
                filename, dims = ctx.meshes[mesh]
                dims = tuple(dims)
            try:
                self.b.add_geometry(link, kind, T, dims, filename, gname, friction=mu)
            except ModelError as e:
                raise ctx.error(el, str(e)) from None

    def site(self, el: Element, link: str, prefix: Array, childclass: str | None) -> None:
        if el.get("name") is None:
            return
        a = self.ctx.resolved(el, childclass)
        fromto = self.ctx.numbers(el, a, "fromto", 6)
        if fromto is not None:
            vec = fromto[:3] - fromto[3:]
            n = np.linalg.norm(vec)
            R = _z_to_vector(vec / n) if n > _EPS else np.eye(3)
            T = transform(R, (fromto[:3] + fromto[3:]) / 2)
        else:
            T = self.ctx.pose(el, a)
        self.sites.append((el.get("name"), link, prefix @ T))

    def finish_sites(self) -> None:
        taken = set(self.b.links)
        for name, link, T in self.sites:
            fname = name if name not in taken else f"{name}_site"
            taken.add(fname)
            self.b.add_frame(fname, link, T)

    # -------------------------------------------------------------- configurations and contacts
    def configuration(self, qpos: Array | None) -> Array:
        """robodyn q from a MuJoCo qpos (None: qpos0)."""
        q, k = [], 0
        for j in self.joints:
            if j.type == "free":
                if qpos is None:
                    p, quat = j.free_pose[:3, 3], matrix_to_quaternion(j.free_pose[:3, :3])
                else:
                    p, w = qpos[k:k + 3], qpos[k + 3:k + 7]
                    quat = np.array([w[1], w[2], w[3], w[0]]) / np.linalg.norm(w)
                q += [*p, *quat]
                k += 7
            else:
                q.append(0.0 if qpos is None else qpos[k] - j.ref)
                k += 1
        return np.array(q)

    def parent_exclusions(self, model: Model) -> Model:
        """Exclude contacts of each moving body with its moving parent, when both have geometry."""
        with_geometry = {g.body for g in model.geometries}
        pairs = list(model.contact_exclusions)
        for child, parent in self.moving_parent:
            a = int(model.frame_bodies[model.frame_id(child)])
            p = int(model.frame_bodies[model.frame_id(parent)])
            if a != p and a in with_geometry and p in with_geometry and p >= 0:
                pairs.append((p, a))
        return model.replace(contact_exclusions=tuple(pairs)) if len(pairs) != len(model.contact_exclusions) else model
