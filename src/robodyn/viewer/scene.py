"""What to draw of a model: shapes per body (visuals, collision primitives, meshes) and the
fallback skeleton of capsules between joint frames for bodies that have neither."""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..model.joints import FREE
from ..model.model import Model
from .meshes import TriMesh, read_mesh
from .visuals import resolve_mesh, urdf_visuals

Array = np.ndarray

ROBOT_COLOUR = (0.78, 0.80, 0.85)
SKELETON_COLOUR = (0.93, 0.55, 0.16)
WORLD_COLOUR = (0.55, 0.57, 0.60)
GROUND_COLOUR = (0.86, 0.86, 0.83)
FREE_PALETTE = ((0.31, 0.47, 0.65), (0.35, 0.63, 0.31), (0.88, 0.34, 0.35), (0.46, 0.72, 0.70),
                (0.93, 0.79, 0.28), (0.69, 0.48, 0.63), (1.00, 0.62, 0.65), (0.61, 0.46, 0.37))


class ViewerWarning(UserWarning):
    """Something the viewer draws differently from the model file (missing or unreadable meshes)."""


def warn_user(message: str) -> None:
    """A ViewerWarning attributed to the first caller outside robodyn."""
    package = str(Path(__file__).resolve().parents[1])
    level, frame = 2, sys._getframe(1)
    while frame is not None and frame.f_code.co_filename.startswith(package):
        frame, level = frame.f_back, level + 1
    warnings.warn(message, ViewerWarning, stacklevel=level)


@dataclass
class Shape:
    """One drawable: kind plane/box/sphere/capsule/cylinder/mesh on `body` (-1 = world), placement
    (4, 4) in the body frame, size as robodyn.Geometry's (m), colour rgb in [0, 1]; layer "visual"
    layer "bodies" (what is drawn of a body), "collision" (collision shapes of bodies that have
    visuals, off when the page opens) or "ground" (planes)."""

    name: str
    body: int
    kind: str
    size: tuple[float, ...]
    placement: Array
    colour: tuple[float, float, float]
    opacity: float = 1.0
    layer: str = "bodies"
    mesh: TriMesh | None = None

    def radius(self) -> float:
        """Radius (m) of a sphere about the placement origin holding the shape (0 for a plane)."""
        s = self.size
        if self.kind == "sphere":
            return s[0]
        if self.kind == "box":
            return 0.5 * float(np.linalg.norm(s))
        if self.kind == "capsule":
            return s[0] + 0.5 * s[1]
        if self.kind == "cylinder":
            return float(np.hypot(s[0], 0.5 * s[1]))
        if self.kind == "mesh" and self.mesh is not None:
            return float(np.linalg.norm(self.mesh.vertices, axis=1).max())
        return 0.0


@dataclass
class Skeleton:
    """Capsules between joint frames: points (P,) as (body, offset (3,) in its frame; body -1 = world),
    segments (S, 2) point indices, joint markers (point indices), radius (m)."""

    points: list[tuple[int, tuple[float, float, float]]] = field(default_factory=list)
    segments: list[tuple[int, int]] = field(default_factory=list)
    joints: list[int] = field(default_factory=list)
    bases: list[int] = field(default_factory=list)  # points where a robot stands on the world
    radius: float = 0.02


@dataclass
class SceneGeometry:
    """What the viewer draws of a model: its shapes (primitives and meshes per body), the skeleton
    of capsules between joint frames for bodies without a shape, and the mesh files not found."""

    shapes: list[Shape]
    skeleton: Skeleton
    missing: list[str]  # "file (what)" of every mesh that could not be drawn

    @property
    def mesh_bytes(self) -> int:
        return sum(s.mesh.nbytes for s in self.shapes if s.mesh is not None)


def free_roots(model: Model) -> Array:
    """(nb,) int: for each body, the free-joint body at the root of its subtree, or -1 for robot bodies."""
    root = np.full(model.nbodies, -1, dtype=np.int64)
    for i in range(model.nbodies):
        p = model.parents[i]
        root[i] = i if model.joint_codes[i] == FREE else (root[p] if p >= 0 else -1)
    return root


def body_colours(model: Model) -> list[tuple[float, float, float]]:
    """Robot bodies light grey; each free body's subtree one colour of the palette."""
    roots = free_roots(model)
    order = {int(r): k for k, r in enumerate(sorted(set(roots.tolist()) - {-1}))}
    return [ROBOT_COLOUR if r < 0 else FREE_PALETTE[order[int(r)] % len(FREE_PALETTE)] for r in roots]


def _model_file(model: Model) -> Path | None:
    p = Path(model.source) if model.source and "<" not in model.source else None
    return p if p is not None and p.is_file() else None


def _load(filename: str, base: Path | None, search: Sequence[str | os.PathLike], what: str, missing: list[str],
          scale: Sequence[float]) -> TriMesh | None:
    path = resolve_mesh(filename, base, search)
    if path is None:
        missing.append(f"{filename} ({what})")
        return None
    try:
        return read_mesh(path).scaled(np.asarray(scale, dtype=float))
    except (DataError, OSError, ValueError) as e:
        missing.append(f"{filename} ({what}: unreadable, {e})")
        return None


def scene_geometry(model: Model, *, mesh_dirs: Sequence[str | os.PathLike] = (), visuals: bool = True,
                   warn: bool = True) -> SceneGeometry:
    """The shapes of `model`: URDF visuals (when the model came from a URDF file), its collision
    geometry and the meshes whose files are found (under the model file's directory, its parents,
    `mesh_dirs` or ROS_PACKAGE_PATH). Bodies with nothing to draw get the capsule skeleton; a
    ViewerWarning names every mesh file that was not found or not readable."""
    source = _model_file(model)
    base = source.parent if source is not None else None
    colours = body_colours(model)
    colour = lambda b: colours[b] if b >= 0 else WORLD_COLOUR  # noqa: E731
    shapes: list[Shape] = []
    missing: list[str] = []
    incomplete: set[int] = set()  # bodies with a shape that could not be drawn
    if visuals and source is not None and source.suffix.lower() == ".urdf":
        frames = {n: k for k, n in enumerate(model.frame_names)}
        for v in urdf_visuals(source):
            if v.link not in frames:
                continue  # a link the model no longer has (locked away or renamed)
            f = frames[v.link]
            body, T = int(model.frame_bodies[f]), model.frame_placements[f] @ v.placement
            rgb = tuple(v.rgba[:3]) if v.rgba is not None else colour(body)
            alpha = v.rgba[3] if v.rgba is not None else 1.0
            mesh = None
            if v.kind == "mesh":
                mesh = _load(v.filename, base, mesh_dirs, f"visual of link {v.link!r}, {v.where}", missing, v.size)
                if mesh is None:
                    incomplete.add(body)
                    continue
            shapes.append(Shape(f"{v.link} visual", body, v.kind, v.size if v.kind != "mesh" else (),
                                np.asarray(T), rgb, alpha, "bodies", mesh))
    with_visual = {s.body for s in shapes}
    for g in model.geometries:
        mesh = None
        if g.kind == "mesh":
            mesh = _load(g.filename or "", base, mesh_dirs, f"geometry {g.name!r}", missing, g.size)
            if mesh is None:
                if g.body not in with_visual:
                    incomplete.add(g.body)
                continue
        rgb = GROUND_COLOUR if g.kind == "plane" else colour(g.body)
        layer = "ground" if g.kind == "plane" else "collision" if g.body in with_visual else "bodies"
        shapes.append(Shape(g.name, g.body, g.kind, g.size if g.kind != "mesh" else (), g.placement, rgb,
                            0.45 if layer == "collision" else 1.0, layer, mesh))
    # a body whose mesh is missing keeps its skeleton: what is left (a finger pad) does not show the link
    drawn = {s.body for s in shapes if s.kind != "plane"} - incomplete
    skeleton = _skeleton(model, drawn)
    if warn and missing:
        warn_user(f"robodyn.viewer: {len(missing)} mesh file(s) not found or unreadable, drawn as primitives "
                  "(capsules between joint frames where a body has no other shape): " + "; ".join(missing))
    return SceneGeometry(shapes, skeleton, missing)


def _skeleton(model: Model, drawn: set[int]) -> Skeleton:
    """Capsules from each undrawn body's origin to its children's origins and to its own frames;
    a base disc where an undrawn robot root stands on the world."""
    sk = Skeleton()
    if model.nbodies == 0:
        return sk
    from ..kinematics import forward_kinematics

    poses = forward_kinematics(model, model.initial_configuration())
    origin: dict[int, int] = {}
    lengths: list[float] = []

    def point(body: int, offset=(0.0, 0.0, 0.0)) -> int:
        sk.points.append((int(body), tuple(float(x) for x in offset)))
        return len(sk.points) - 1

    def node(body: int) -> int:  # the point at a body's origin, a joint marker
        if body not in origin:
            origin[body] = point(body)
            sk.joints.append(origin[body])
        return origin[body]

    def segment(a: int, b: int, length: float) -> None:
        if length > 1e-6:
            sk.segments.append((a, b))
            lengths.append(length)

    world = [k for k in range(model.nframes) if model.frame_bodies[k] < 0]
    for i in range(model.nbodies):
        p = int(model.parents[i])
        x = poses.bodies[i][:3, 3]
        if model.joint_codes[i] == FREE:
            if i not in drawn:
                node(i)  # a free body with no shape: a marker at its origin
            continue
        if p >= 0 and p not in drawn:
            segment(node(p), node(i), float(np.linalg.norm(x - poses.bodies[p][:3, 3])))
        elif p < 0 and (i not in drawn or -1 not in drawn):  # a robot on the world: a base where it stands
            w = min((model.frame_placements[k][:3, 3] for k in world), key=lambda y: float(np.linalg.norm(y - x)),
                    default=np.zeros(3))
            base = point(-1, w)
            sk.bases.append(base)
            if i not in drawn:
                segment(base, node(i), float(np.linalg.norm(x - w)))
    seen: set[tuple] = set()
    for k in range(model.nframes):
        b = int(model.frame_bodies[k])
        off = model.frame_placements[k][:3, 3]
        key = (b, *np.round(off, 6))
        if b < 0 or b in drawn or key in seen or np.linalg.norm(off) < 1e-6:
            continue
        seen.add(key)
        segment(node(b), point(b, off), float(np.linalg.norm(off)))
    if lengths:
        sk.radius = float(np.clip(0.08 * max(lengths), 0.004, 0.08))  # a Panda: 3 cm
    return sk
