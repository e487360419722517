"""Collision detection on a model at one configuration: the contacts a simulation step would see."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._inputs import checked_states
from ..model.model import Model
from . import stage as st
from .scene import contact_work, grown, pack_scene

Array = np.ndarray


@dataclass(frozen=True)
class Contacts:
    """Contacts of one configuration: geometry (n, 2) indices into model.geometries (pair a, b),
    feature (n,), point (n, 3) m and normal (n, 3) from a to b, world; gap (n,) m (negative:
    penetration)."""

    geometry: Array
    feature: Array
    point: Array
    normal: Array
    gap: Array

    def __len__(self) -> int:
        return len(self.gap)


def detect_contacts(model: Model, q: ArrayLike | None = None, margin: float = 0.0) -> Contacts:
    """Every contact between the model's geometries at q (default: initial configuration) with a
    gap below `margin` (m). Pairs on one body, parent and child, and excluded pairs never touch."""
    q = model.initial_configuration() if q is None else q
    (Q,), _ = checked_states(model, q=q)
    law = np.zeros(st.LAW)
    law[st.L_MARGIN] = margin
    scene, ids = pack_scene(model, law)
    ng = len(ids)
    work = contact_work(model.nbodies, ng, max(4 * ng, 4), max(4 * ng, 4))
    mf, mi = model.packed.mf, model.packed.mi
    cq, sq = np.empty(model.nq), np.empty(model.nq)
    while ng and st.detect_once(mf, mi, scene, Q[0], np.zeros(model.nv), work.kin, work.broad, work.found, cq,
                                sq) == st.STATUS_CAPACITY:
        work = grown(work)
    n = int(work.found.ncon[0]) if ng else 0
    c = work.found.contacts[:n]
    idx = np.asarray(ids, dtype=np.int64)
    geometry = idx[work.found.cgeom[:n]] if n else np.zeros((0, 2), dtype=np.int64)
    return Contacts(geometry, c[:, 7].astype(np.int64), c[:, :3].copy(), c[:, 3:6].copy(), c[:, 6].copy())
