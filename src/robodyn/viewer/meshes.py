"""Triangle meshes from STL (binary or ASCII), Wavefront OBJ and COLLADA (.dae) files.

Each reader returns a `TriMesh`: vertices (V, 3) float32 in metres (COLLADA's <unit> applied and
its up axis turned to +z) and triangles (T, 3) uint32 indices. Polygons are split into fans.
"""

from __future__ import annotations

import os
import re
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError

Array = np.ndarray
MESH_SUFFIXES = (".stl", ".obj", ".dae")


@dataclass(frozen=True)
class TriMesh:
    """vertices (V, 3) float32 m; triangles (T, 3) uint32 indices into vertices."""

    vertices: Array
    triangles: Array

    def scaled(self, scale: Array) -> TriMesh:
        """A copy with the vertices scaled per axis by `scale` (3,) or a scalar."""
        return TriMesh((self.vertices * np.asarray(scale, dtype=np.float32)).astype(np.float32), self.triangles)

    @property
    def nbytes(self) -> int:
        return int(self.vertices.nbytes + self.triangles.nbytes)


def _mesh(vertices, triangles, where: str) -> TriMesh:
    V = np.asarray(vertices, dtype=np.float32).reshape(-1, 3)
    T = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if len(T) == 0:
        raise DataError(f"{where}: the mesh has no triangles")
    if T.min() < 0 or T.max() >= len(V):
        raise DataError(f"{where}: triangle indices out of range (0..{len(V) - 1})")
    if not np.all(np.isfinite(V)):
        raise DataError(f"{where}: vertex coordinates are not finite")
    return TriMesh(V, T.astype(np.uint32))


def read_mesh(path: str | os.PathLike) -> TriMesh:
    """Read an .stl, .obj or .dae file (DataError for other suffixes or a malformed file)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".stl":
        return read_stl(path)
    if suffix == ".obj":
        return read_obj(path)
    if suffix == ".dae":
        return read_dae(path)
    raise DataError(f"mesh {str(path)!r}: unsupported format {suffix!r} (the viewer reads .stl, .obj and .dae)")


# ---------------------------------------------------------------------- STL
def read_stl(path: str | os.PathLike) -> TriMesh:
    """Binary STL (80-byte header, triangle count, 50 bytes per triangle) or ASCII STL."""
    data = Path(path).read_bytes()
    where = f"STL file {str(path)!r}"
    if len(data) >= 84:
        (n,) = struct.unpack_from("<I", data, 80)
        if len(data) == 84 + 50 * n:
            rows = np.frombuffer(data, dtype=np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")]),
                                 count=n, offset=84)
            V = rows["v"].reshape(-1, 3)
            return _mesh(V, np.arange(len(V)).reshape(-1, 3), where)
    text = data.decode("ascii", errors="replace")
    if not text.lstrip().lower().startswith("solid"):
        raise DataError(f"{where}: neither binary STL (size does not match the triangle count) nor ASCII STL")
    coords = re.findall(r"vertex\s+(\S+)\s+(\S+)\s+(\S+)", text)
    try:
        V = np.array(coords, dtype=float)
    except ValueError:
        raise DataError(f"{where}: a vertex line holds something that is not a number") from None
    if len(V) == 0 or len(V) % 3:
        raise DataError(f"{where}: {len(V)} vertices, not a whole number of triangles")
    return _mesh(V, np.arange(len(V)).reshape(-1, 3), where)


# ---------------------------------------------------------------------- OBJ
def read_obj(path: str | os.PathLike) -> TriMesh:
    """Wavefront OBJ: `v x y z` and `f a b c ...` lines (v/vt/vn forms, negative indices); the rest ignored."""
    where = f"OBJ file {str(path)!r}"
    vertices: list[list[float]] = []
    triangles: list[tuple[int, int, int]] = []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            parts = line.split()
            if not parts:
                continue
            try:
                if parts[0] == "v":
                    vertices.append([float(x) for x in parts[1:4]])
                elif parts[0] == "f":
                    idx = []
                    for p in parts[1:]:
                        k = int(p.split("/")[0])
                        idx.append(k - 1 if k > 0 else len(vertices) + k)
                    triangles += [(idx[0], idx[i], idx[i + 1]) for i in range(1, len(idx) - 1)]
            except (ValueError, IndexError):
                raise DataError(f"{where}:{lineno}: malformed {parts[0]!r} line: {line.strip()!r}") from None
    if any(len(v) != 3 for v in vertices):
        raise DataError(f"{where}: a vertex line has fewer than 3 coordinates")
    return _mesh(vertices, triangles, where)


# ---------------------------------------------------------------------- COLLADA
def _strip(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _children(el, tag: str):
    return [c for c in el if _strip(c.tag) == tag]


def _floats(el) -> Array:
    return np.array((el.text or "").split(), dtype=float)


def _node_transform(node) -> Array:
    """The 4x4 transform of a <node>'s matrix/translate/rotate/scale children, in document order."""
    T = np.eye(4)
    for c in node:
        tag = _strip(c.tag)
        v = _floats(c) if tag in ("matrix", "translate", "rotate", "scale") else None
        if tag == "matrix":
            T = T @ v.reshape(4, 4)
        elif tag == "translate":
            M = np.eye(4)
            M[:3, 3] = v
            T = T @ M
        elif tag == "rotate":
            axis, angle = v[:3] / np.linalg.norm(v[:3]), np.radians(v[3])
            K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
            M = np.eye(4)
            M[:3, :3] = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
            T = T @ M
        elif tag == "scale":
            T = T @ np.diag([*v, 1.0])
    return T


def _dae_geometry(geom, where: str) -> tuple[Array, Array]:
    """(vertices (V, 3), triangles (T, 3)) of one <geometry>'s <mesh>: triangles, polylist, polygons."""
    mesh = _children(geom, "mesh")
    if not mesh:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    mesh = mesh[0]
    sources = {}
    for s in _children(mesh, "source"):
        fa = _children(s, "float_array")
        if fa:
            stride = 3
            for acc in s.iter():
                if _strip(acc.tag) == "accessor":
                    stride = int(acc.get("stride", 3))
            sources[s.get("id")] = _floats(fa[0]).reshape(-1, stride)[:, :3]
    vertex_sources = {}
    for v in _children(mesh, "vertices"):
        for inp in _children(v, "input"):
            if inp.get("semantic") == "POSITION":
                vertex_sources[v.get("id")] = inp.get("source", "").lstrip("#")
    tris = []
    positions = None
    for prim in mesh:
        kind = _strip(prim.tag)
        if kind not in ("triangles", "polylist", "polygons"):
            continue
        inputs = _children(prim, "input")
        stride = 1 + max((int(i.get("offset", 0)) for i in inputs), default=0)
        vin = [i for i in inputs if i.get("semantic") == "VERTEX"]
        if not vin:
            continue
        src = vertex_sources.get(vin[0].get("source", "").lstrip("#"), vin[0].get("source", "").lstrip("#"))
        if src not in sources:
            raise DataError(f"{where}: <{kind}> refers to a missing position source {src!r}")
        if positions is None:
            positions = src
        elif positions != src:
            continue  # one position source per geometry is what robot meshes use
        offset = int(vin[0].get("offset", 0))
        if kind == "polygons":
            polys = [np.array((p.text or "").split(), dtype=np.int64)[offset::stride] for p in _children(prim, "p")]
        else:
            p = np.concatenate([np.array((e.text or "").split(), dtype=np.int64) for e in _children(prim, "p")]
                               or [np.zeros(0, dtype=np.int64)])
            idx = p[offset::stride]
            if kind == "triangles":
                polys = [idx.reshape(-1, 3)]
            else:
                counts = np.concatenate([_floats(e).astype(np.int64) for e in _children(prim, "vcount")]
                                        or [np.zeros(0, dtype=np.int64)])
                starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
                polys = [idx[s:s + c] for s, c in zip(starts, counts, strict=True)]
        for poly in polys:
            if poly.ndim == 2:
                tris.append(poly)
            elif len(poly) >= 3:
                tris.append(np.stack([np.full(len(poly) - 2, poly[0]), poly[1:-1], poly[2:]], axis=1))
    if positions is None:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return sources[positions], np.concatenate(tris) if tris else np.zeros((0, 3), dtype=np.int64)


def read_dae(path: str | os.PathLike) -> TriMesh:
    """COLLADA: the geometries the visual scene instantiates (with their node transforms), or every
    geometry when there is no visual scene; <unit meter> applied, Y_UP and X_UP files turned to Z up."""
    from defusedxml import ElementTree

    where = f"COLLADA file {str(path)!r}"
    try:
        root = ElementTree.parse(str(path)).getroot()
    except ElementTree.ParseError as e:
        raise DataError(f"{where}: {e}") from None
    geometries = {g.get("id"): g for g in root.iter() if _strip(g.tag) == "geometry"}
    unit, up = 1.0, "Z_UP"
    for asset in _children(root, "asset"):
        for u in _children(asset, "unit"):
            unit = float(u.get("meter", 1.0))
        for a in _children(asset, "up_axis"):
            up = (a.text or "Z_UP").strip()
    placed: list[tuple[str, Array]] = []

    def walk(node, T):
        T = T @ _node_transform(node)
        for inst in _children(node, "instance_geometry"):
            placed.append((inst.get("url", "").lstrip("#"), T))
        for child in _children(node, "node"):
            walk(child, T)

    scenes = [s for s in root.iter() if _strip(s.tag) == "visual_scene"]
    for scene in scenes[:1]:
        for node in _children(scene, "node"):
            walk(node, np.eye(4))
    if not placed:
        placed = [(gid, np.eye(4)) for gid in geometries]
    Vs, Ts, n = [], [], 0
    for gid, T in placed:
        if gid not in geometries:
            continue
        V, tri = _dae_geometry(geometries[gid], where)
        if len(tri) == 0:
            continue
        Vs.append(V @ T[:3, :3].T + T[:3, 3])
        Ts.append(tri + n)
        n += len(V)
    if not Ts:
        raise DataError(f"{where}: no triangle geometry found")
    V = np.concatenate(Vs) * unit
    if up == "Y_UP":
        V = V[:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0])  # (x, y, z) -> (x, -z, y): +y up becomes +z up
    elif up == "X_UP":
        V = V[:, [2, 1, 0]] * np.array([-1.0, 1.0, 1.0])  # (x, y, z) -> (-z, y, x): +x up becomes +z up
    return _mesh(V, np.concatenate(Ts), where)
