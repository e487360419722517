"""A model's collision geometry packed for the compiled contact stages (robodyn.contact.stage)."""

from __future__ import annotations

import warnings
from collections import namedtuple
from typing import TYPE_CHECKING

import numpy as np

from ..model.model import Model
from . import collision as col
from . import stage as st
from .stage import ContactWork, contact_work, grown  # noqa: F401  (the buffers live beside their kernels)

if TYPE_CHECKING:
    from robodyn.model.model import Geometry

ContactScene = namedtuple("ContactScene", "active record gi gf is_static excluded law")
ContactScene.__doc__ = "Static contact data of one simulation (see robodyn.contact.stage)."
SHAPES = {"plane": col.PLANE, "sphere": col.SPHERE, "capsule": col.CAPSULE, "cylinder": col.CYLINDER, "box": col.BOX}
SHAPE_NAMES = {code: name for name, code in SHAPES.items()}


def kernel_size(g: Geometry) -> tuple[float, float, float]:
    """Model.Geometry sizes to the kernels' (radius, half length) and half extents."""
    if g.kind == "sphere":
        return (g.size[0], 0.0, 0.0)
    if g.kind in ("capsule", "cylinder"):
        return (g.size[0], 0.5 * g.size[1], 0.0)
    if g.kind == "box":
        return tuple(0.5 * s for s in g.size)
    return (0.0, 0.0, 0.0)


def collision_geometries(model: Model, warn: bool = False) -> list[int]:
    """Indices of the geometries that take part in contact (meshes are left out, with a warning when `warn`)."""
    meshes = [g.name for g in model.geometries if g.kind == "mesh"]
    if meshes and warn:
        warnings.warn(f"model {model.name!r}: {len(meshes)} mesh geometries take no part in contact "
                      f"(primitives only): {', '.join(meshes[:5])}{' ...' if len(meshes) > 5 else ''}", stacklevel=3)
    return [k for k, g in enumerate(model.geometries) if g.kind != "mesh"]


def excluded_bodies(model: Model) -> np.ndarray:
    """(nb + 1, nb + 1) uint8, index body + 1: pairs that never touch. A body with itself, parent
    and child (except children of the world, which touch the world's geometry), the world with
    itself, and the model's contact exclusions."""
    nb = model.nbodies
    ex = np.zeros((nb + 1, nb + 1), dtype=np.uint8)
    np.fill_diagonal(ex, 1)
    for i, p in enumerate(model.parents):
        if p >= 0:
            ex[i + 1, p + 1] = ex[p + 1, i + 1] = 1
    for a, b in model.contact_exclusions:
        ex[a + 1, b + 1] = ex[b + 1, a + 1] = 1
    return ex


def pack_scene(model: Model, law: np.ndarray | None, record: bool = True,
               warn: bool = False) -> tuple[ContactScene, list[int]]:
    """The ContactScene of `model` under the law (None: contact off), and the model geometry index
    of each packed geometry (meshes left out, with a warning when `warn`)."""
    ids = collision_geometries(model, warn) if law is not None else []
    ng = len(ids)
    gi = np.zeros((ng, 2), dtype=np.int64)
    gf = np.zeros((ng, st.GF))
    U = model.packed.user_transforms
    for r, k in enumerate(ids):
        g = model.geometries[k]
        T = g.placement if g.body < 0 else U[g.body] @ g.placement  # in the body's kernel frame
        gi[r] = (g.body, SHAPES[g.kind])
        gf[r, st.G_R : st.G_R + 9] = T[:3, :3].ravel()
        gf[r, st.G_P : st.G_P + 3] = T[:3, 3]
        gf[r, st.G_SIZE : st.G_SIZE + 3] = kernel_size(g)
        gf[r, st.G_MU] = g.friction
        gf[r, st.G_K] = np.nan if g.stiffness is None else g.stiffness
        gf[r, st.G_B] = np.nan if g.damping is None else g.damping
    static = gi[:, 0] < 0
    law_arr = np.zeros(st.LAW) if law is None else np.asarray(law, dtype=float)
    scene = ContactScene(bool(ng > 0), bool(record), gi, gf, static, excluded_bodies(model), law_arr)
    return scene, ids


def unsupported_pairs(model: Model, scene: ContactScene, ids: list[int]) -> list[str]:
    """Names of geometry pairs that may touch but whose shapes the narrow phase does not handle."""
    out = []
    gi = scene.gi
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            if scene.excluded[gi[a, 0] + 1, gi[b, 0] + 1] or (gi[a, 0] < 0 and gi[b, 0] < 0):
                continue
            if not col.supported(gi[a, 1], gi[b, 1]):
                ga, gb = model.geometries[ids[a]], model.geometries[ids[b]]
                out.append(f"{ga.name!r} ({ga.kind}) - {gb.name!r} ({gb.kind})")
    return out
