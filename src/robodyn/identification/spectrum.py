"""The low-pass cut-off from the spectrum of the motion, not a fixed 10 Hz.

The motion signals (velocities: logged, or differentiated positions) carry the excitation's
band and then a noise floor; torques are no guide, being broadband from friction's sign
changes. Rule: on the longest segment resampled at `rate`, the Welch power spectrum of each
joint's velocity; the noise floor is its median above rate / 4; the signal band of a joint
ends where 99.5 % of the power above the floor lies below; the cut-off is FACTOR times the
highest band edge over the joints, within [MIN_CUTOFF, 0.4 rate] Hz.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import welch

Array = np.ndarray

FACTOR = 4.0  # cut-off / band edge: a 4th-order filter passes the band edge with 1e-4 loss
MIN_CUTOFF = 1.0  # Hz
POWER = 0.995  # share of the motion's power above the noise floor inside the band


def motion_cutoff(t: Array, q: Array, dq: Array | None, rate: float, max_gap: float = 0.05) -> tuple[float, dict]:
    """(cut-off Hz, how it was chosen) from positions q (N, n) (and velocities dq) at times t (N,) s."""
    gaps = np.flatnonzero(np.diff(t) > max_gap)
    bounds = np.concatenate([[0], gaps + 1, [len(t)]])
    k = int(np.argmax(np.diff(bounds)))
    s, e = bounds[k], bounds[k + 1]
    grid = np.arange(t[s], t[e - 1], 1.0 / rate)
    if len(grid) < 64:
        return 10.0, {"rule": "default 10 Hz: the longest segment is too short for a spectrum"}
    X = dq[s:e] if dq is not None else q[s:e]
    V = np.column_stack([np.interp(grid, t[s:e], X[:, j]) for j in range(X.shape[1])])
    if dq is None:
        V = np.gradient(V, 1.0 / rate, axis=0)
    f, P = welch(V - V.mean(axis=0), fs=rate, nperseg=min(len(grid), int(20 * rate)), axis=0)
    floor = np.median(P[f > rate / 4], axis=0)
    signal = np.maximum(P - floor, 0.0)
    cum = np.cumsum(signal, axis=0)
    edges = np.array([f[np.searchsorted(cum[:, j], POWER * cum[-1, j])] if cum[-1, j] > 0 else 0.0
                      for j in range(P.shape[1])])
    band = float(edges.max())
    cutoff = float(np.clip(FACTOR * band, MIN_CUTOFF, 0.4 * rate))
    return cutoff, {"rule": f"{FACTOR:g} x the motion band edge ({POWER:.1%} of the velocity power above the noise "
                            f"floor), within [{MIN_CUTOFF:g}, {0.4 * rate:g}] Hz",
                    "band_edge_hz": band, "band_edge_per_joint_hz": [float(x) for x in edges],
                    "signal": "logged velocities" if dq is not None else "differentiated positions"}
