"""URDF <visual> elements and mesh file look-up.

The model keeps collision geometry only, so the viewer reads a URDF's visual elements again from
the file the model was loaded from (``model.source``). Each visual hangs on the frame of its link.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..io.xmltree import XMLParseError, parse_xml
from ..model.spatial import rpy_to_matrix, transform

Array = np.ndarray


@dataclass(frozen=True)
class Visual:
    """One <visual>: kind box/sphere/cylinder/capsule/mesh on `link`; placement (4, 4) in the link frame;
    size (m) as in robodyn.Geometry (box: full extents) or a mesh's scale; rgba colour or None."""

    link: str
    kind: str
    placement: Array
    size: tuple[float, ...]
    filename: str | None = None
    rgba: tuple[float, float, float, float] | None = None
    where: str = ""


def _floats(text: str | None, n: int, default: Sequence[float], where: str) -> Array:
    if text is None:
        return np.asarray(default, dtype=float)
    try:
        v = np.array([float(x) for x in text.split()])
    except ValueError:
        v = np.zeros(0)
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise DataError(f"{where}: expected {n} numbers, got {text!r}")
    return v


def _origin(el, where: str) -> Array:
    o = el.find("origin")
    if o is None:
        return np.eye(4)
    return transform(rpy_to_matrix(_floats(o.get("rpy"), 3, (0, 0, 0), where)), _floats(o.get("xyz"), 3, (0, 0, 0), where))


def _rgba(material, named: dict, where: str) -> tuple[float, float, float, float] | None:
    if material is None:
        return None
    color = material.find("color")
    if color is not None:
        return tuple(float(x) for x in _floats(color.get("rgba"), 4, (0.7, 0.7, 0.7, 1.0), where))
    return named.get(material.get("name"))


def urdf_visuals(path: str | os.PathLike) -> list[Visual]:
    """The <visual> elements of a URDF file, in document order (DataError naming file:line when malformed)."""
    label = str(path)
    try:
        root = parse_xml(Path(path).read_bytes())
    except (OSError, XMLParseError) as e:
        raise DataError(f"{label}: cannot read the URDF's visual elements: {e}") from None
    named = {}
    for m in root.findall("material"):
        c = m.find("color")
        if c is not None and m.get("name"):
            named[m.get("name")] = tuple(float(x) for x in _floats(c.get("rgba"), 4, (0.7, 0.7, 0.7, 1), label))
    out = []
    for link in root.findall("link"):
        for vis in link.findall("visual"):
            where = f"{label}:{vis.line}"
            geo = vis.find("geometry")
            if geo is None or not geo.children:
                raise DataError(f"{where}: <visual> of link {link.get('name')!r} without a <geometry>")
            shape = geo.children[0]
            T = _origin(vis, where)
            rgba = _rgba(vis.find("material"), named, where)
            kind, size, filename = shape.tag, (), None
            try:
                if kind == "box":
                    size = tuple(_floats(shape.get("size"), 3, (), where))
                elif kind == "sphere":
                    size = (float(shape.get("radius")),)
                elif kind in ("cylinder", "capsule"):
                    size = (float(shape.get("radius")), float(shape.get("length")))
                elif kind == "mesh":
                    filename = shape.get("filename")
                    if not filename:
                        raise DataError(f"{where}: <mesh> without a filename")
                    size = tuple(_floats(shape.get("scale"), 3, (1, 1, 1), where))
                else:
                    continue  # unknown shapes are not drawn
            except (TypeError, ValueError):
                raise DataError(f"{where}: <{kind}> of link {link.get('name')!r} lacks a numeric size") from None
            out.append(Visual(link.get("name"), kind, T, size, filename, rgba, where))
    return out


def resolve_mesh(filename: str, base_dir: str | os.PathLike | None, search: Sequence[str | os.PathLike] = ()) -> Path | None:
    """The file a URDF or MJCF mesh name points to, or None when it is nowhere to be found.

    package://pkg/rest is looked for as <root>/pkg/rest and <root>/rest for each root among `search`,
    ROS_PACKAGE_PATH, the model file's directory and its parents; file:// and plain paths are taken
    relative to the model file's directory (then `search`).
    """
    roots = [Path(s) for s in search]
    roots += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    if base_dir is not None:
        base = Path(base_dir)
        roots += [base, *list(base.parents)[:4]]
    candidates: list[Path] = []
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        package, _, inner = rest.partition("/")
        for r in roots:
            candidates += [r / package / inner, r / inner]
    else:
        name = filename[len("file://"):] if filename.startswith("file://") else filename
        p = Path(name)
        candidates = [p] if p.is_absolute() else [r / p for r in roots] + [p]
    for c in candidates:
        if c.is_file():
            return c
    return None
