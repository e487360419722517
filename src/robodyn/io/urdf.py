"""URDF loader: links, joints, inertials, limits, friction and collision primitives.

Parsed with defusedxml (entity expansion and external entities are refused). Errors name the
file, the line and the element. Meshes are recorded by file name and never opened. Joints may
appear in any order; fixed joints are merged into their parent body.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..errors import DataError, ModelError, URDFError
from ..model.builder import ModelBuilder
from ..model.inertia import parameters_from_inertia, physical_violations
from ..model.model import Model
from ..model.spatial import rpy_to_matrix, transform
from .xmltree import Element, XMLParseError, parse_xml

_URDF_TYPES = {"revolute": "revolute", "continuous": "continuous", "prismatic": "prismatic",
               "fixed": "fixed", "floating": "free"}


class _Context:
    def __init__(self, label: str) -> None:
        self.label = label

    def where(self, el: Element) -> str:
        return f"{self.label}:{el.line}"

    def error(self, el: Element, what: str) -> URDFError:
        return URDFError(f"{self.where(el)}: <{el.tag}{self._name(el)}>: {what}")

    @staticmethod
    def _name(el: Element) -> str:
        n = el.get("name")
        return f" name={n!r}" if n is not None else ""

    def floats(self, el: Element, attr: str, n: int, default: tuple[float, ...] | None = None) -> np.ndarray:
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

    def scalar(self, el: Element, attr: str, default: float | None = None) -> float:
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


def _read_source(source: str | bytes | os.PathLike) -> tuple[bytes | str, str, str]:
    """(XML bytes or text, label for messages, directory) from a path, XML text or XML bytes.

    Files are read as bytes so that the parser honours the encoding the XML declaration names
    (UTF-8 by default, ISO-8859-1, UTF-16 with its byte-order mark, ...).
    """
    if isinstance(source, bytes):
        return source, "<urdf bytes>", os.getcwd()
    if isinstance(source, os.PathLike) or (isinstance(source, str) and "<" not in source):
        path = Path(source)
        if not path.is_file():
            raise URDFError(f"URDF file not found: {str(path)!r}")
        return path.read_bytes(), str(path), str(path.parent)
    return source, "<urdf string>", os.getcwd()


def _inertial(ctx: _Context, link: Element) -> tuple[np.ndarray, list[str], str] | None:
    """(standard parameters in the link frame, physical violations, file:line) of a link's <inertial>."""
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


MIMIC_OPTIONS = ("error", "independent", "fixed")


def load_urdf(source: str | bytes | os.PathLike, *, floating_base: bool = False, mimic: str = "error",
              lock: Mapping[str, float] | None = None, check_inertia: bool = True, allow_massless: bool = False,
              gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)) -> Model:
    """Load a URDF file path, XML string or XML bytes into a Model.

    floating_base: put a free joint (nq=7, nv=6) between the world and the root link.
    mimic: "error" (default) refuses mimic joints; "independent" treats them as ordinary joints;
        "fixed" locks them at zero.
    lock: {joint name: value} joints turned into fixed joints at that position (rad or m).
    check_inertia: refuse (URDFError, every problem with its link and line) what no rigid body can
        be: a negative mass, a pseudo-inertia that is not positive semi-definite (rotational
        inertia violating the triangle inequality, a first moment without mass), and a moving body
        that carries no inertia along its joint, which makes the mass matrix singular. Point masses
        and massless links merged by fixed joints into bodies with mass are accepted; a moving body
        with rotational inertia but no mass loads with a warning.
    allow_massless: accept moving bodies that make the mass matrix singular (add armature later).
    """
    if mimic not in MIMIC_OPTIONS:
        raise DataError(f"mimic must be 'error', 'independent' or 'fixed', got {mimic!r}")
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
        _check_bodies(model, builder, label, problems, allow_massless)
    return model


def _check_bodies(model: Model, builder: ModelBuilder, label: str, problems: list[str], allow_massless: bool) -> None:
    """Raise URDFError for the link `problems` and the singular bodies; warn about massless bodies with inertia."""
    where = {name: spec.where or label for name, spec in builder.links.items()}
    if not allow_massless:
        problems = problems + [f"{where.get(b, label)}: {msg}" for b, msg in model.singular_bodies().items()]
    if problems:
        raise URDFError(
            f"{label}: non-physical inertial parameters:\n  " + "\n  ".join(problems)
            + "\n(pass check_inertia=False to load anyway, allow_massless=True to accept a singular mass matrix)"
        )
    questionable = [f"{where.get(name, label)}: body {name!r} has rotational inertia but no mass"
                    for name, phi in zip(model.body_names, model.inertial, strict=True)
                    if phi[0] == 0.0 and np.any(phi[4:] != 0.0)]
    if questionable:
        warnings.warn(f"{label}: questionable inertial parameters:\n  " + "\n  ".join(questionable), stacklevel=3)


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
            raise DataError(f"mimic must be 'error', 'independent' or 'fixed', got {mimic!r}")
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
