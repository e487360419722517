"""From a raw log to identification samples (q, qd, qdd, tau) on a uniform time grid.

Steps, each documented in the returned `info`:
1. stale rows (every value repeated from the row before, under a new time stamp) are dropped;
2. torque outliers (beyond `outlier_mads` robust deviations from a running median) are dropped;
3. the log is resampled onto a uniform grid at `rate` Hz by linear interpolation (jitter);
   gaps longer than `max_gap` s split it into segments processed separately;
4. positions, velocities (when logged) and torques pass the same zero-phase Butterworth
   low-pass filter (order `order`, cut-off `cutoff` Hz, scipy filtfilt), so torques and motion
   see the same attenuation;
5. velocities (from the filtered log, or the derivative of the filtered positions) and
   accelerations (the derivative of the filtered velocities) by central differences; the
   Coulomb friction regressor, sign(qd), is filtered like the torques ("parallel filtering",
   Gautier 1997), because the torques' friction steps were smoothed by the filter too;
6. `trim` s are removed at each segment's ends (filter edge effects), then every
   `decimate`-th sample is kept;
7. with `min_speed` > 0, the equations of joints slower than it are given zero weight: near
   rest joints stick, where the Coulomb model sign(qd) does not hold.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.signal import butter, filtfilt

from ..errors import DataError
from .data import IdentificationWarning, MotionLog
from .friction import feature as friction_feature

Array = np.ndarray


@dataclass
class Samples:
    """Identification samples: t (N,), q, v, a, tau (N, n); `info` says how they were made."""

    t: Array
    q: Array
    v: Array
    a: Array
    tau: Array
    joint_names: tuple[str, ...]
    info: dict = field(default_factory=dict)
    coulomb: Array | None = None  # the Coulomb regressor (filtered sign of qd); None: sign(v)
    weights: Array | None = None  # (N, n) per joint equation, e.g. 0 where a joint is too slow
    features: dict = field(default_factory=dict)  # {friction feature key: (N, n)}, filtered like the torques

    def __len__(self) -> int:
        return len(self.t)

    def select(self, mask) -> "Samples":
        """The samples where boolean or index `mask` selects (t, q, v, a, tau and their companions)."""
        m = np.asarray(mask)
        return Samples(self.t[m], self.q[m], self.v[m], self.a[m], self.tau[m], self.joint_names, dict(self.info),
                       None if self.coulomb is None else self.coulomb[m], None if self.weights is None else self.weights[m],
                       {k: f[m] for k, f in self.features.items()})

    def split(self, fraction: float = 0.7) -> tuple["Samples", "Samples"]:
        """(first fraction in time, the rest): for fitting and held-out validation."""
        cut = self.t[0] + fraction * (self.t[-1] - self.t[0])
        return self.select(self.t <= cut), self.select(self.t > cut)


def _stale(log: MotionLog) -> Array:
    parts = [log.q, log.tau] + ([log.dq] if log.dq is not None else [])
    X = np.hstack(parts)
    same = np.zeros(len(X), bool)
    same[1:] = np.all(X[1:] == X[:-1], axis=1)
    return same


OUTLIER_WINDOW = 21  # rows of the running median of the outlier test


@njit(cache=True, nogil=True)
def _running_median(x: Array, half: int) -> Array:
    """Each column's median over rows i - half .. i + half, the first and last rows repeated beyond
    the ends (scipy.ndimage.median_filter(x, (2 half + 1, 1), mode="nearest"), which is some
    ten times slower): a sorted window, one value replaced per row."""
    N, n = x.shape
    w = 2 * half + 1
    out = np.empty((N, n))
    win = np.empty(w)
    for j in range(n):
        if N == 0:
            break
        for k in range(w):
            win[k] = x[min(max(k - half, 0), N - 1), j]
        win.sort()
        out[0, j] = win[half]
        for i in range(1, N):
            old = x[min(max(i - 1 - half, 0), N - 1), j]
            p = 0
            while win[p] != old:
                p += 1
            win[p] = x[min(i + half, N - 1), j]
            while p > 0 and win[p - 1] > win[p]:
                win[p - 1], win[p] = win[p], win[p - 1]
                p -= 1
            while p < w - 1 and win[p + 1] < win[p]:
                win[p + 1], win[p] = win[p], win[p + 1]
                p += 1
            out[i, j] = win[half]
    return out


def running_median(x: Array) -> Array:
    """The outlier test's running median (N, n) of x (N, n) over OUTLIER_WINDOW rows ("nearest" ends)."""
    return _running_median(np.ascontiguousarray(x, dtype=float), OUTLIER_WINDOW // 2)


def _deviation(tau: Array) -> Array:
    """|tau - running median of tau over OUTLIER_WINDOW rows| (N, n)."""
    return np.abs(tau - running_median(tau))


def outlier_scale(tau: Array, dev: Array | None = None) -> Array:
    """The outlier test's per-joint robust scale (n,) of torques tau (N, n): 1.4826 times the median
    deviation from the running median, floored for slow, quantised torques whose local deviations
    are mostly zero at 1 % of the torque's standard deviation."""
    dev = _deviation(tau) if dev is None else dev
    return np.maximum(1.4826 * np.median(dev, axis=0), 0.01 * np.std(tau, axis=0)) + 1e-12


def _outliers(tau: Array, mads: float) -> Array:
    dev = _deviation(tau)
    return np.any(dev > mads * outlier_scale(tau, dev), axis=1)


def prepare(log: MotionLog, *, rate: float | None = None, cutoff: float | str = 10.0, order: int = 4, trim: float = 0.2,
            decimate: int = 1, max_gap: float = 0.05, outlier_mads: float = 8.0, min_speed: float = 0.0,
            features: tuple[str, ...] = ()) -> Samples:
    """Identification samples from a raw log (see the module docstring). cutoff: Hz, or "auto"
    (from the motion's spectrum, see robodyn.identification.spectrum; trim is then at least one
    period of the cut-off). features: friction feature keys (robodyn.identification.friction)
    evaluated at the filtered velocity and filtered like the torques, into Samples.features."""
    src = f"{log.source}: " if log.source else ""
    info = {"raw_samples": len(log)}
    keep = ~_stale(log)
    info["stale_rows"] = int((~keep).sum())
    if outlier_mads:
        bad = _outliers(log.tau, outlier_mads) & keep
        if bad.any():
            rows = log.rows[bad] if log.rows is not None else np.flatnonzero(bad) + 1
            warnings.warn(f"{src}dropped {int(bad.sum())} torque outliers (rows {', '.join(map(str, rows[:8]))}"
                          f"{' ...' if len(rows) > 8 else ''})", IdentificationWarning, stacklevel=2)
        keep &= ~bad
        info["outliers"] = int(bad.sum())
    kept = log.select(keep)
    t, q, tau, dq = kept.t, kept.q, kept.tau, kept.dq
    if len(t) < 10:
        raise DataError(f"{src}only {len(t)} samples remain after dropping {info['stale_rows']} stale rows and "
                        f"outliers: the robot hardly moves in this log")
    dt_med = float(np.median(np.diff(t)))
    if rate is None:
        rate = 1.0 / dt_med
        rate = float(np.round(rate)) if rate >= 10 else rate  # whole hertz for usual logging rates
    if cutoff == "auto":
        from .spectrum import motion_cutoff

        cutoff, info["cutoff_rule"] = motion_cutoff(t, q, dq, rate, max_gap)
        trim = max(trim, 1.0 / cutoff)
    if not (isinstance(cutoff, (int, float)) and np.isfinite(cutoff) and cutoff > 0):
        raise DataError(f"cut-off must be a positive frequency in Hz or 'auto', got {cutoff!r}")
    if cutoff >= 0.5 * rate:
        raise DataError(f"cut-off {cutoff} Hz must be below half the resampling rate {rate} Hz")
    info.update(rate=rate, cutoff=cutoff, order=order, trim=trim, decimate=decimate,
                time_step_median=dt_med, time_step_max=float(np.max(np.diff(t))))
    gaps = np.flatnonzero(np.diff(t) > max_gap)
    bounds = np.concatenate([[0], gaps + 1, [len(t)]])
    b, a = butter(order, cutoff / (0.5 * rate))
    pad = 3 * max(len(a), len(b))
    h = 1.0 / rate
    out = {k: [] for k in ("t", "q", "v", "a", "tau", "coulomb", *features)}
    segments = 0
    for s, e in zip(bounds[:-1], bounds[1:]):
        ts = t[s:e]
        grid = np.arange(ts[0], ts[-1], h)
        if len(grid) <= 2 * trim * rate + pad + 3:
            continue
        segments += 1
        interp = lambda X: np.column_stack([np.interp(grid, ts, X[s:e, j]) for j in range(X.shape[1])])  # noqa: E731
        qf = filtfilt(b, a, interp(q), axis=0)
        tf = filtfilt(b, a, interp(tau), axis=0)
        vf = filtfilt(b, a, interp(dq), axis=0) if dq is not None else np.gradient(qf, h, axis=0)
        af = np.gradient(vf, h, axis=0)
        cf = filtfilt(b, a, np.sign(vf), axis=0)
        n_trim = int(round(trim * rate))
        sl = slice(n_trim, len(grid) - n_trim, max(1, int(decimate)))
        for key, val in (("t", grid), ("q", qf), ("v", vf), ("a", af), ("tau", tf), ("coulomb", cf)):
            out[key].append(val[sl])
        for key in features:
            out[key].append(filtfilt(b, a, friction_feature(key, vf), axis=0)[sl])
    if not segments:
        raise DataError(f"{src}no segment is long enough to filter and trim ({trim} s at each end)")
    info["segments"] = segments
    info["velocity_source"] = "logged" if dq is not None else "differentiated positions"
    samples = Samples(*(np.concatenate(out[k]) for k in ("t", "q", "v", "a", "tau")), log.joint_names, info,
                      np.concatenate(out["coulomb"]), features={k: np.concatenate(out[k]) for k in features})
    info["samples"] = len(samples)
    info["min_speed"] = min_speed
    if min_speed > 0:
        # near zero speed joints stick and the sign(qd) friction model fails: drop those equations
        samples.weights = (np.abs(samples.v) >= min_speed).astype(float)
        info["slow_equations_dropped"] = int((samples.weights == 0).sum())
    return samples
