"""Replays: a run (or any sequence of configurations) of a model as one self-contained HTML file."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import DataError, suggest
from ..kinematics import forward_kinematics
from ..model.model import Model
from . import frames as _frames
from .html import fixed_bytes, packed, write_page
from .scene import SKELETON_COLOUR, SceneGeometry, free_roots, scene_geometry, warn_user

Array = np.ndarray
VIEW = {"azimuth": float(np.radians(-62.0)), "elevation": float(np.radians(22.0))}
HINT = "drag: orbit · right-drag or shift-drag: pan\nwheel: zoom · double-click: frame all\nspace: play / pause · arrow keys: step"


def nice(x: float) -> float:
    """The largest of 1, 2, 5 times a power of ten not above x (x > 0)."""
    p = 10.0 ** np.floor(np.log10(x))
    return float(max(m * p for m in (1, 2, 5) if m * p <= x * (1 + 1e-9)))


def end_effector(model: Model, which: str | None = "auto") -> tuple[str, int, Array] | None:
    """(name, body, offset (3,) m in the body frame) of the point whose path is drawn: a frame or
    body name, None for no path, or "auto": on the deepest robot body (not below a free joint),
    its frame named like a tool (tcp, tool, ee, tip, hand) or its frame farthest from the body
    origin, or the body origin itself."""
    if which is None:
        return None
    if which != "auto":
        if which in model.frame_names:
            f = model.frame_id(which)
            return which, int(model.frame_bodies[f]), model.frame_placements[f][:3, 3].copy()
        if which in model.body_names:
            return which, model.body_id(which), np.zeros(3)
        raise DataError(suggest(which, list(model.frame_names) + list(model.body_names),
                                f"end-effector frame of model {model.name!r}:"))
    robot = [i for i in range(model.nbodies) if free_roots(model)[i] < 0]
    if not robot:
        return None
    depth = np.zeros(model.nbodies, dtype=int)
    for i in range(model.nbodies):
        depth[i] = depth[model.parents[i]] + 1 if model.parents[i] >= 0 else 0
    leaf = max(robot, key=lambda i: (depth[i], i))
    on = [k for k in range(model.nframes) if model.frame_bodies[k] == leaf]
    tools = [k for k in on if any(w in model.frame_names[k].lower() for w in ("tcp", "tool", "ee", "tip", "hand"))]
    pick = tools or on
    if pick:
        f = max(pick, key=lambda k: (float(np.linalg.norm(model.frame_placements[k][:3, 3])), "tcp" in model.frame_names[k]))
        return model.frame_names[f], leaf, model.frame_placements[f][:3, 3].copy()
    return model.body_names[leaf], leaf, np.zeros(3)


def _poses(model: Model, Q: Array) -> tuple[Array, Array, Array]:
    """World body poses at Q (F, nq): positions (F, nb, 3), quaternions xyzw (F, nb, 4), matrices (F, nb, 4, 4)."""
    T = forward_kinematics(model, Q).bodies.reshape(len(Q), model.nbodies, 4, 4)
    quat = Rotation.from_matrix(T[..., :3, :3].reshape(-1, 3, 3)).as_quat().reshape(len(Q), model.nbodies, 4)
    return T[..., :3, 3], quat, T


def _point(T: Array, body: int, offset: Array) -> Array:
    """World positions (F, 3) of a point fixed in `body` (-1: the world) from body poses T (F, nb, 4, 4)."""
    if body < 0:
        return np.broadcast_to(offset, (T.shape[0], 3)).copy()
    return T[:, body, :3, :3] @ offset + T[:, body, :3, 3]


def _bounds(geometry: SceneGeometry, T: Array, extra: Sequence[Array]) -> tuple[Array, Array, float | None]:
    """(lower (3,), upper (3,) corners m, floor z or None) of the box holding everything drawn over
    the frames (planes aside)."""
    sub = T[np.unique(np.linspace(0, len(T) - 1, min(len(T), 120)).astype(int))]
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)

    def grow(P: Array, r: float) -> None:
        P = P[np.all(np.isfinite(P), axis=1)]
        if len(P):
            lo[:] = np.minimum(lo, P.min(axis=0) - r)
            hi[:] = np.maximum(hi, P.max(axis=0) + r)

    for s in geometry.shapes:
        if s.kind != "plane":
            grow(_point(sub, s.body, s.placement[:3, 3]), s.radius())
    sk = geometry.skeleton
    for body, off in sk.points:
        grow(_point(sub, body, np.asarray(off)), 1.4 * sk.radius)
    for P in extra:
        grow(np.asarray(P, dtype=float).reshape(-1, 3), 0.0)
    if not np.all(np.isfinite(lo)):
        lo, hi = -np.ones(3) * 0.5, np.ones(3) * 0.5
    floor = None
    if not any(s.kind == "plane" for s in geometry.shapes):
        bases = [sk.points[b][1][2] for b in sk.bases]
        floor = float(min(bases)) if bases else float(lo[2])
    return lo, hi, floor


def _shapes(geometry: SceneGeometry, centre: Array, radius: float, step: float) -> tuple[list[dict], list[dict]]:
    shapes, meshes = [], []
    for s in geometry.shapes:
        d = {"name": s.name, "body": int(s.body), "kind": s.kind, "size": [float(x) for x in s.size],
             "pos": s.placement[:3, 3].tolist(), "quat": Rotation.from_matrix(s.placement[:3, :3]).as_quat().tolist(),
             "colour": [float(c) for c in s.colour], "opacity": float(s.opacity), "layer": s.layer}
        if s.kind == "mesh":
            d["mesh"] = len(meshes)
            meshes.append({"vertices": packed(s.mesh.vertices), "triangles": packed(s.mesh.triangles, np.uint32)})
        if s.kind == "plane":  # a square of the infinite plane around the scene, in the plane's frame
            local = np.linalg.solve(s.placement, np.append(centre, 1.0))[:2] if s.body < 0 else np.zeros(2)
            size = step * np.ceil(5.0 * radius / step)
            d["plane"] = {"size": float(size), "step": step, "offset": (np.round(local / step) * step).tolist()}
        shapes.append(d)
    return shapes, meshes


def scene_data(model: Model, Q: Array, times: Array, geometry: SceneGeometry, *, title: str, subtitle: str,
               ee: tuple[str, int, Array] | None = None, ee_reference: Array | None = None,
               contacts: dict | None = None, markers: Sequence[dict] = (), lines: Sequence[dict] = (),
               notes: Sequence[str] = (), extra_points: Sequence[Array] = (), speed: float = 1.0,
               autoplay: bool = False, time_label: str = "t", base: Array | None = None) -> dict:
    """The page data of configurations Q (F, nq) shown at `times` (F,): body poses, shapes, skeleton,
    end-effector path and reference (F, 3), contacts (see frames.contact_frames), marker sets
    ({name, colour, points (n, 3), radius, highlight}) and line sets ({name, colour, a, b}).
    `base` (4, 4) moves the whole model (the calibration's device frame)."""
    pos, quat, T = _poses(model, Q)
    if base is not None:
        T = base @ T
        pos = T[..., :3, 3]
        quat = Rotation.from_matrix(T[..., :3, :3].reshape(-1, 3, 3)).as_quat().reshape(quat.shape)
    path = _point(T, ee[1], ee[2]) if ee is not None else None
    points = list(extra_points) + ([path] if path is not None else []) + ([ee_reference] if ee_reference is not None else [])
    lo, hi, floor = _bounds(geometry, T, points)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.05)
    step = nice(radius / 5)
    shapes, meshes = _shapes(geometry, centre, radius, step)
    sk = geometry.skeleton
    skeleton = {"points": [[b, *off] for b, off in sk.points], "segments": [list(s) for s in sk.segments],
                "joints": list(sk.joints), "bases": list(sk.bases), "radius": sk.radius}
    if base is not None:  # world-fixed skeleton points (robot bases) move with the base too
        skeleton["points"] = [[b, *(base[:3, :3] @ np.asarray(off) + base[:3, 3])] if b < 0 else [b, *off]
                              for b, off in sk.points]
    notes = list(notes) + [f"grid: {step:g} m", HINT]
    data = {
        "title": title, "subtitle": subtitle, "timeLabel": time_label, "posesPerSecond": 1.0,
        "times": packed(times), "bodies": list(model.body_names),
        "pos": packed(pos.reshape(-1)), "quat": packed(quat.reshape(-1)),
        "shapes": shapes, "meshes": meshes, "skeleton": skeleton, "skeletonColour": list(SKELETON_COLOUR),
        "ee": None, "contacts": None, "markers": [], "lines": [],
        "bounds": {"center": centre.tolist(), "lo": lo.tolist(), "hi": hi.tolist(), "radius": radius, "floor": floor, "grid": step,
                   "floorSize": float(step * np.ceil(5.0 * radius / step))},
        "view": VIEW, "speed": float(speed), "autoplay": bool(autoplay), "notes": notes,
    }
    if path is not None:
        data["ee"] = {"name": ee[0], "path": packed(path.reshape(-1)),
                      "reference": packed(ee_reference.reshape(-1)) if ee_reference is not None else None}
    if contacts is not None:
        length = 0.25 * radius
        scale, round_force = _frames.force_scale(contacts["data"][:, 3:6], length)
        data["contacts"] = {"offsets": packed(contacts["offsets"], np.int32), "data": packed(contacts["data"].reshape(-1)),
                            "scale": scale, "clip": 2 * length, "cone": 0.1 * radius, "radius": 0.008 * radius}
        if scale > 0:
            data["notes"].insert(0, f"force arrows: {round_force:g} N per {100 * round_force * scale:.3g} cm "
                                    f"(clipped at {2 * length / scale:.3g} N)")
    for m in markers:
        data["markers"].append({"name": m["name"], "colour": list(m["colour"]), "points": packed(np.reshape(m["points"], -1)),
                                "radius": float(m.get("radius", 0.006 * radius)), "highlight": bool(m.get("highlight"))})
    for ln in lines:
        data["lines"].append({"name": ln["name"], "colour": list(ln["colour"]), "a": packed(np.reshape(ln["a"], -1)),
                              "b": packed(np.reshape(ln["b"], -1))})
    return data


def _reference_configurations(model: Model, q: Array, q_des: Array) -> Array | None:
    """Configurations (F, nq) with the tracked leading coordinates replaced by the reference, NaN rows
    where the reference is missing; None without a reference."""
    if q_des is None or q_des.shape[0] != q.shape[0]:
        return None
    tracked = np.any(np.isfinite(q_des), axis=0)
    if not tracked.any():
        return None
    n = int(np.argmin(tracked)) if not tracked.all() else len(tracked)
    if n == 0 or not np.array_equal(model.q_index[model.v_index < n], model.v_index[model.v_index < n]) or n > model.nq:
        return None  # the tracked coordinates are not plain joints (a free joint among them)
    Q = q.copy()
    Q[:, :n] = q_des[:, :n]
    Q[~np.all(np.isfinite(q_des[:, :n]), axis=1)] = np.nan
    return Q


def animate(model: Model, trajectory, path: str | os.PathLike, *, fps: float = 30.0, max_bytes: float = 20e6,
            end_effector_frame: str | None = "auto", title: str | None = None,
            mesh_dirs: Sequence[str | os.PathLike] = (), speed: float = 1.0, autoplay: bool = False) -> Path:
    """Write a replay of `trajectory` (robodyn.Trajectory) of `model` to the .html file `path`.

    Shows the bodies (URDF visuals, collision primitives, meshes found on disk; capsules between
    joint frames where a body has none), body frames, contact points with force arrows and
    friction cones when the run recorded contacts, and the path of `end_effector_frame` (a frame
    or body name, "auto" or None) against its reference. The run is shown at `fps` frames per
    second of simulated time (interpolated in between), lowered (with a ViewerWarning) so that
    the file stays within `max_bytes`. DataError when the run does not fit the model.
    """
    if Path(path).suffix.lower() not in (".html", ".htm"):
        raise DataError(f"animate: an animation is an .html file, got {str(path)!r}")
    t = np.asarray(trajectory.t, dtype=float)
    q = np.asarray(trajectory.q, dtype=float)
    if q.ndim != 2 or q.shape[1] != model.nq:
        raise DataError(f"animate: the trajectory has {q.shape[-1] if q.ndim == 2 else q.shape} configuration "
                        f"coordinates, model {model.name!r} has nq = {model.nq}")
    names = tuple(getattr(trajectory, "configuration_names", ()) or ())
    if names and names != tuple(model.configuration_names):
        bad = next(i for i, (a, b) in enumerate(zip(names, model.configuration_names, strict=False)) if a != b)
        raise DataError(f"animate: coordinate {bad} of the trajectory is {names[bad]!r}, of model {model.name!r} "
                        f"{model.configuration_names[bad]!r}: the run is of another model")
    if t.shape != (len(q),) or len(t) == 0:
        raise DataError(f"animate: the trajectory has {t.shape} time stamps for {len(q)} configurations")
    if not (np.isfinite(fps) and fps > 0) or not (np.isfinite(max_bytes) and max_bytes > 0):
        raise DataError(f"animate: fps and max_bytes must be positive and finite, got fps={fps!r}, max_bytes={max_bytes!r}")
    if len(t) > 1 and not np.all(np.diff(t) > 0):
        raise DataError(f"animate: time stamps must increase; row {int(np.argmin(np.diff(t) > 0)) + 1} does not")
    ok = np.all(np.isfinite(q), axis=1) & np.isfinite(t)
    if not ok.any():
        raise DataError("animate: no sample of the trajectory has a finite configuration")
    if not ok.all():
        warn_user(f"robodyn.viewer: {int((~ok).sum())} of {len(t)} samples with non-finite configurations "
                  f"skipped (first at t = {t[~ok][0]:.6g} s)")
    rows = np.flatnonzero(ok)
    geometry = scene_geometry(model, mesh_dirs=mesh_dirs)
    ee = end_effector(model, end_effector_frame)
    record = getattr(trajectory, "contacts", None)
    record = record if record is not None and len(record) else None
    duration = float(t[rows[-1]] - t[rows[0]])
    per_step = len(record) / max(len(t), 1) if record is not None else 0.0
    per_frame = _frames.frame_bytes(model.nbodies, ee is not None, min(per_step, _frames.MAX_CONTACTS_PER_FRAME))
    fixed = fixed_bytes() + _frames.BASE64 * geometry.mesh_bytes + 20_000
    rate = _frames.budget_fps(duration, fps, per_frame, fixed, max_bytes)
    pick = rows[_frames.sample_indices(t[rows], rate)]
    Q = q[pick]
    q_des = getattr(trajectory, "q_des", None)
    Qref = _reference_configurations(model, q, np.asarray(q_des, dtype=float)) if q_des is not None else None
    reference = None
    if ee is not None and Qref is not None:
        sel = Qref[pick]
        good = np.all(np.isfinite(sel), axis=1)
        reference = np.full((len(pick), 3), np.nan)
        if good.any():
            reference[good] = _point(_poses(model, sel[good])[2], ee[1], ee[2])
    contacts = None
    if record is not None:
        friction = np.ones(len(record.geometry_names))
        names_g = [g.name for g in model.geometries]
        for k, n in enumerate(record.geometry_names):
            if n in names_g:
                friction[k] = model.geometries[names_g.index(n)].friction
        # the last sample ends the run: no step starts there, so it shows the contacts of the step before
        steps = np.minimum(pick, max(len(t) - 2, 0))
        offsets, cdata, cut = _frames.contact_frames(record, steps, friction)
        contacts = {"offsets": offsets, "data": cdata}
        if cut:
            warn_user(f"robodyn.viewer: {cut} contacts beyond {_frames.MAX_CONTACTS_PER_FRAME} per frame not drawn")
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    shown = f"{rate:g} fps" + (f" (decimated from {fps:g} for the size budget)" if rate < fps else "")
    subtitle = [f"model {model.name}, {duration:.3g} s, {len(t)} samples" + (f" at {1 / dt:.4g} Hz" if dt > 0 else ""),
                f"shown at {shown}, {len(pick)} frames"]
    controller = getattr(trajectory, "controller", "")
    if controller:
        subtitle.append(f"controller: {controller}")
    if record is not None:
        subtitle.append(f"{len(record)} contact rows over the run")
    notes = []
    if geometry.missing:
        notes.append(f"{len(geometry.missing)} mesh file(s) not found: drawn as primitives")
    data = scene_data(model, Q, t[pick], geometry, title=title or f"robodyn replay: {model.name}",
                      subtitle="\n".join(subtitle), ee=ee, ee_reference=reference, contacts=contacts, notes=notes,
                      speed=speed, autoplay=autoplay)
    return write_page(path, data, title or f"robodyn replay: {model.name}")
