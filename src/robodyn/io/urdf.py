"""URDF loader: links, joints, inertials, limits, friction and collision primitives.

Parsed with defusedxml (entity expansion and external entities are refused). Errors name the
file, the line and the element. Meshes are recorded by file name and never opened. Joints may
appear in any order; fixed joints are merged into their parent body.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import ModelError, URDFError
from ..model.builder import ModelBuilder
from ..model.model import Model
from ..model.spatial import rpy_to_matrix, transform
from .xmltree import Element, XMLParseError, parse_xml

_URDF_TYPES = {"revolute": "revolute", "continuous": "continuous", "prismatic": "prismatic",
               "fixed": "fixed", "floating": "free"}


class _Context:
    def __init__(self, label: str):
        self.label = label

    def where(self, el: Element) -> str:
        return f"{self.label}:{el.line}"

    def error(self, el: Element, what: str) -> URDFError:
        return URDFError(f"{self.where(el)}: <{el.tag}{self._name(el)}>: {what}")

    @staticmethod
    def _name(el: Element) -> str:
        n = el.get("name")
        return f" name={n!r}" if n is not None else ""

    def floats(self, el: Element, attr: str, n: int, default=None) -> np.ndarray:
        raw = el.get(attr)
        if raw is None:
            if default is None:
                raise self.error(el, f"missing attribute {attr!r}")
            return np.asarray(default, dtype=float)
        try:
            vals = np.array([float(x) for x in raw.split()])
        except ValueError:
            raise self.error(el, f"attribute {attr}={raw!r} is not {n} number(s)") from None
        if vals.shape != (n,) or not np.all(np.isfinite(vals)):
            raise self.error(el, f"attribute {attr}={raw!r} must be {n} finite number(s)")
        return vals

    def scalar(self, el: Element, attr: str, default=None) -> float:
        raw = el.get(attr)
        if raw is None:
            if default is None:
                raise self.error(el, f"missing attribute {attr!r}")
            return float(default)
        try:
            value = float(raw)
        except ValueError:
            value = np.nan
        if np.isnan(value):
            raise self.error(el, f"attribute {attr}={raw!r} is not a number")
        return value

    def origin(self, parent: Element) -> np.ndarray:
        el = parent.find("origin")
        if el is None:
            return np.eye(4)
        xyz = self.floats(el, "xyz", 3, (0.0, 0.0, 0.0))
        rpy = self.floats(el, "rpy", 3, (0.0, 0.0, 0.0))
        return transform(rpy_to_matrix(rpy), xyz)


def _read_source(source) -> tuple[str, str, str]:
    """(xml text, label for messages, directory) from a path or an XML string."""
    if isinstance(source, Path) or (isinstance(source, str) and "<" not in source):
        path = Path(source)
        if not path.is_file():
            raise URDFError(f"URDF file not found: {str(path)!r}")
        return path.read_text(encoding="utf-8"), str(path), str(path.parent)
    if isinstance(source, bytes):
        source = source.decode("utf-8")
    return source, "<urdf string>", os.getcwd()


def _inertial(ctx: _Context, link: Element) -> np.ndarray | None:
    el = link.find("inertial")
    if el is None:
        return None
    T = ctx.origin(el)
    mass_el = el.find("mass")
    m = 0.0 if mass_el is None else ctx.scalar(mass_el, "value")
    inertia = np.zeros((3, 3))
    iel = el.find("inertia")
    if iel is not None:
        v = {k: ctx.scalar(iel, k, 0.0) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        inertia = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]])
    R, c = T[:3, :3], T[:3, 3]
    from ..model.inertia import parameters_from_inertia, physical_violations

    phi = parameters_from_inertia(m, c, R @ inertia @ R.T)
    return phi, physical_violations(phi, allow_massless=True), ctx.where(el)


def _geometries(ctx: _Context, builder: ModelBuilder, link: Element, name: str) -> None:
    for k, col in enumerate(link.findall("collision")):
        geo = col.find("geometry")
        if geo is None or not geo.children:
            raise ctx.error(col, "collision without a <geometry>")
        shape = geo.children[0]
        T = ctx.origin(col)
        gname = col.get("name") or f"{name}_collision_{k}"
        if shape.tag == "box":
            builder.add_geometry(name, "box", T, ctx.floats(shape, "size", 3), name=gname)
        elif shape.tag == "sphere":
            builder.add_geometry(name, "sphere", T, [ctx.scalar(shape, "radius")], name=gname)
        elif shape.tag in ("cylinder", "capsule"):
            builder.add_geometry(name, shape.tag, T, [ctx.scalar(shape, "radius"), ctx.scalar(shape, "length")], name=gname)
        elif shape.tag == "mesh":
            if shape.get("filename") is None:
                raise ctx.error(shape, "mesh without a filename")
            scale = ctx.floats(shape, "scale", 3, (1.0, 1.0, 1.0))
            builder.add_geometry(name, "mesh", T, scale, filename=shape.get("filename"), name=gname)
        else:
            raise ctx.error(shape, f"unknown geometry {shape.tag!r} (box, sphere, cylinder, capsule, mesh)")


def load_urdf(source, *, floating_base: bool = False, mimic: str = "error", lock: dict | None = None,
              check_inertia: bool = True, allow_massless: bool = False, gravity=(0.0, 0.0, -9.81)) -> Model:
    """Load a URDF file path or XML string into a Model.

    floating_base: put a free joint (nq=7, nv=6) between the world and the root link.
    mimic: "error" (default) refuses mimic joints; "independent" treats them as ordinary joints;
        "fixed" locks them at zero.
    lock: {joint name: value} joints turned into fixed joints at that position (rad or m).
    check_inertia: raise URDFError listing every non-physical inertia (link and line).
    allow_massless: accept merged bodies of zero mass and zero inertia.
    """
    text, label, _ = _read_source(source)
    ctx = _Context(label)
    try:
        root = parse_xml(text)
    except XMLParseError as e:
        line = f":{e.line}" if e.line else ""
        raise URDFError(f"{label}{line}: {e}") from None
    if root.tag != "robot":
        raise ctx.error(root, "the root element must be <robot>")
    builder = ModelBuilder(root.get("name") or "robot", gravity=gravity)
    builder.source = label
    problems = []
    for link in root.findall("link"):
        name = link.get("name")
        if not name:
            raise ctx.error(link, "link without a name")
        parsed = _inertial(ctx, link)
        phi = None
        if parsed is not None:
            phi, violations, where = parsed
            problems += [f"{where}: link {name!r}: {v}" for v in violations]
        builder.add_link(name, phi, where=ctx.where(link))
        _geometries(ctx, builder, link, name)
    for j in root.findall("joint"):
        _add_joint(ctx, builder, j, mimic)
    try:
        for name, value in (lock or {}).items():
            builder.lock_joint(name, value)
        if floating_base:
            root_link = builder._tree()[0]
            world = "universe"  # the world, named as in Pinocchio (URDFs often have a "world" link)
            while world in builder.links:
                world = "_" + world
            builder.add_link(world)
            builder.add_joint("root_joint", "free", world, root_link)
        model = builder.build()
    except URDFError:
        raise
    except ModelError as e:  # structural errors from the builder carry the element's file:line
        raise URDFError(str(e)) from None
    if check_inertia:
        for msg in model.validate(allow_massless=allow_massless):
            problems.append(f"{label}: merged {msg}")
        if problems:
            raise URDFError(
                f"{label}: non-physical inertial parameters:\n  " + "\n  ".join(problems)
                + "\n(pass check_inertia=False to load anyway, allow_massless=True for massless bodies)"
            )
    return model


def _add_joint(ctx: _Context, builder: ModelBuilder, j: Element, mimic: str) -> None:
    name = j.get("name")
    if not name:
        raise ctx.error(j, "joint without a name")
    jtype = j.get("type")
    if jtype not in _URDF_TYPES:
        if jtype == "planar":
            raise ctx.error(j, "planar joints are not supported")
        raise ctx.error(j, f"unknown joint type {jtype!r} (revolute, continuous, prismatic, fixed, floating)")
    parent, child = j.find("parent"), j.find("child")
    if parent is None or parent.get("link") is None:
        raise ctx.error(j, "missing <parent link=...>")
    if child is None or child.get("link") is None:
        raise ctx.error(j, "missing <child link=...>")
    if j.find("mimic") is not None and jtype != "fixed":
        target = j.find("mimic").get("joint")
        if mimic == "error":
            raise ctx.error(j, f"mimic joint (mimics {target!r}) is not supported; load with "
                               "mimic='independent' to treat it as its own joint or mimic='fixed' to lock it")
        if mimic == "fixed":
            jtype = "fixed"
        elif mimic != "independent":
            raise URDFError(f"mimic must be 'error', 'independent' or 'fixed', got {mimic!r}")
    axis_el = j.find("axis")
    axis = (1.0, 0.0, 0.0) if axis_el is None else ctx.floats(axis_el, "xyz", 3)
    limits = {"lower": -np.inf, "upper": np.inf, "velocity": np.inf, "effort": np.inf}
    lim = j.find("limit")
    if lim is not None and jtype in ("revolute", "prismatic"):
        for side in ("lower", "upper"):
            value = ctx.scalar(lim, side, 0.0)
            limits[side] = value if abs(value) < 1e300 else np.copysign(np.inf, value)  # huge: unlimited
    if lim is not None:
        for k in ("velocity", "effort"):
            if lim.get(k) is not None:
                val = ctx.scalar(lim, k)
                limits[k] = val if val > 0 else np.inf  # URDFs use 0 for "not given"
    dyn = j.find("dynamics")
    viscous = ctx.scalar(dyn, "damping", 0.0) if dyn is not None else 0.0
    coulomb = ctx.scalar(dyn, "friction", 0.0) if dyn is not None else 0.0
    try:
        builder.add_joint(name, _URDF_TYPES[jtype], parent.get("link"), child.get("link"),
                          origin=ctx.origin(j), axis=axis, viscous=viscous, coulomb=coulomb,
                          where=ctx.where(j), **limits)
    except URDFError:
        raise
    except ModelError as e:
        raise URDFError(str(e)) from None
