"""Decimation of a run to the frames a replay shows, within a frame rate and a file-size budget.

A replay keeps, per frame, the world pose of every body (position 3 + quaternion 4 float32), the
end-effector position and its reference (3 + 3), and the frame's contacts (10 float32 each:
point, force on geometry b, normal, friction coefficient). Arrays travel base64-encoded, 4/3 of
their bytes.
"""

from __future__ import annotations

import numpy as np

from ..errors import DataError
from .scene import warn_user

Array = np.ndarray

BASE64 = 4.0 / 3.0
CONTACT_FLOATS = 10
MAX_CONTACTS_PER_FRAME = 512
MIN_FPS = 1.0


def sample_indices(t: Array, fps: float) -> Array:
    """Indices (F,) into the sorted sample times t (N,) s nearest to t0, t0 + 1/fps, ..., and the last sample."""
    t = np.asarray(t, dtype=float)
    if len(t) == 1:
        return np.zeros(1, dtype=np.int64)
    n = int(np.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    want = t[0] + np.arange(n) / fps
    i = np.clip(np.searchsorted(t, want), 1, len(t) - 1)
    nearest = np.where(want - t[i - 1] <= t[i] - want, i - 1, i)
    return np.unique(np.concatenate([nearest, [len(t) - 1]])).astype(np.int64)


def frame_bytes(nbodies: int, end_effector: bool, contacts_per_frame: float) -> float:
    """Bytes of the HTML file one frame costs (base64 of the float32 arrays)."""
    floats = 1 + 7 * nbodies + (6 if end_effector else 0) + CONTACT_FLOATS * contacts_per_frame
    return BASE64 * 4 * floats + (BASE64 * 4 if contacts_per_frame else 0)


def budget_fps(duration: float, fps: float, per_frame: float, fixed: float, max_bytes: float) -> float:
    """The frame rate (<= fps) at which `duration` s of frames of `per_frame` bytes and `fixed`
    bytes of the rest fit in max_bytes; a ViewerWarning states a lowered rate, a DataError the
    case that not even MIN_FPS fits."""
    room = max_bytes - fixed
    need = per_frame * (duration * fps + 1)
    if need <= room:
        return fps
    rate = (room / per_frame - 1) / duration if duration > 0 else 0.0
    if rate < MIN_FPS or room <= 0:
        raise DataError(f"animate: {duration:.3g} s cannot fit in max_bytes = {max_bytes / 1e6:.3g} MB at "
                        f"{MIN_FPS:g} fps or more ({fixed / 1e6:.3g} MB of viewer and meshes, {per_frame:.0f} bytes "
                        "per frame): raise max_bytes or drop meshes")
    rate = np.floor(rate * 100) / 100
    warn_user(f"robodyn.viewer: {duration:.3g} s at {fps:g} fps would take {(fixed + need) / 1e6:.3g} MB, over the "
              f"budget of {max_bytes / 1e6:.3g} MB: decimated to {rate:g} fps")
    return float(rate)


def contact_frames(contacts, steps: Array, friction: Array) -> tuple[Array, Array, int]:
    """Per frame (simulation step `steps[k]`) its contacts: offsets (F + 1,) int32 into rows of
    data (M, 10) float32 [point 3 m, force 3 N, normal 3, mu], and how many were cut at
    MAX_CONTACTS_PER_FRAME. The force and normal are those on geometry b of the pair, or on a
    when b is on the world (a box on the ground shows the ground's push up on it).
    `friction` (G,) is mu of each geometry of the record (pair: the larger)."""
    offsets = np.zeros(len(steps) + 1, dtype=np.int32)
    rows = []
    cut = 0
    for k, s in enumerate(steps):
        r = contacts.at_step(int(s))
        cut += max(0, len(r) - MAX_CONTACTS_PER_FRAME)
        r = r[:MAX_CONTACTS_PER_FRAME]
        rows.append(r)
        offsets[k + 1] = offsets[k] + len(r)
    r = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
    data = np.zeros((len(r), CONTACT_FLOATS), dtype=np.float32)
    if len(r):
        g = contacts.geometry[r]
        bodies = np.asarray(contacts.geometry_bodies, dtype=np.int64)
        flip = np.zeros(len(r), dtype=bool)
        if len(bodies):
            flip = (bodies[g[:, 1]] < 0) & (bodies[g[:, 0]] >= 0)
        sign = np.where(flip, -1.0, 1.0)[:, None]
        data[:, 0:3] = contacts.point[r]
        data[:, 3:6] = sign * contacts.force[r]
        data[:, 6:9] = sign * contacts.normal[r]
        data[:, 9] = np.maximum(friction[g[:, 0]], friction[g[:, 1]])
    return offsets, data, cut


def force_scale(forces: Array, length: float) -> tuple[float, float]:
    """(metres per newton, a round force in N) such that the 98th percentile of |forces| (M, 3) is
    drawn `length` m long (the page clips longer arrows at twice that); the round force labels
    the legend."""
    mag = np.linalg.norm(forces, axis=1) if len(forces) else np.zeros(0)
    mag = mag[mag > 0]
    if not len(mag):
        return 0.0, 0.0
    ref = float(np.percentile(mag, 98))
    nice = 10.0 ** np.floor(np.log10(ref))
    nice = next(m * nice for m in (1, 2, 5, 10) if m * nice >= ref * 0.5)
    return length / ref, float(nice)
