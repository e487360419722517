"""Reference trajectories: q_d(t), qd_d(t), qdd_d(t) for controllers and excitation.

Every reference has ``evaluate(t) -> (q, v, a)`` for a time or an array of times (shapes (n,)
or (N, n)), a ``duration`` and ``check_limits(...)``, which raises a DataError naming the joint,
the limit and the time of the first violation. Constructors check the limits they are given.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._inputs import positive
from ..errors import DataError

if TYPE_CHECKING:
    from robodyn.model.model import Model

Array = np.ndarray


class Reference:
    """Base class: subclasses implement _evaluate(t (N,)) -> (q, v, a) each (N, n)."""

    duration: float

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """(q, v, a) at time(s) t (s): (n,) each for a scalar t, (len(t), n) each for an array."""
        t_arr = np.asarray(t, dtype=float)
        q, v, a = self._evaluate(np.atleast_1d(t_arr).reshape(-1))
        if t_arr.ndim == 0:
            return q[0], v[0], a[0]
        return q, v, a

    def sample(self, dt: float) -> tuple[Array, Array, Array, Array]:
        """(t, q, v, a) on a grid of step dt over [0, duration]."""
        t = np.arange(0.0, self.duration + 0.5 * dt, dt)
        return (t, *self.evaluate(t))

    def save_csv(self, path: str | os.PathLike, dt: float = 1e-3, names: Sequence[str] | None = None) -> Path:
        """Write t, q_<joint>, dq_<joint>, ddq_<joint> sampled every dt s over one duration (atomically)."""
        from .._files import write_csv

        t, q, v, a = self.sample(dt)
        names = names or [str(j) for j in range(q.shape[1])]
        header = ["t"] + [f"{p}_{n}" for p in ("q", "dq", "ddq") for n in names]
        return write_csv(path, header, np.column_stack([t, q, v, a]), fmt="%.12g")

    def check_limits(self, lower: ArrayLike | None = None, upper: ArrayLike | None = None,
                     velocity: ArrayLike | None = None, acceleration: ArrayLike | None = None,
                     names: Sequence[str] | None = None,
                     samples: int = 2001) -> "Reference":
        """Raise DataError at the first sampled violation of a position, velocity or acceleration limit."""
        t = np.linspace(0.0, self.duration, samples)
        q, v, a = self.evaluate(t)
        names = names or [f"joint {j}" for j in range(q.shape[1])]
        n = q.shape[1]
        inf = np.full(n, np.inf)
        checks = []
        if lower is not None or upper is not None:  # a missing side is unbounded
            checks.append(("position", q, -inf if lower is None else lower, inf if upper is None else upper))
        for label, values, bound in (("velocity", v, velocity), ("acceleration", a, acceleration)):
            if bound is not None:  # symmetric bounds
                checks.append((label, values, -np.asarray(bound, dtype=float), bound))
        for label, values, lo, hi in checks:
            lo = np.broadcast_to(np.asarray(lo, dtype=float), (n,))
            hi = np.broadcast_to(np.asarray(hi, dtype=float), (n,))
            bad = (values < lo - 1e-12) | (values > hi + 1e-12)
            if bad.any():
                k, j = np.argwhere(bad)[0]
                raise DataError(f"reference violates the {label} limit of {names[j]!r} at t = {t[k]:.4g} s: "
                                f"{values[k, j]:.6g} outside [{lo[j]:.6g}, {hi[j]:.6g}]")
        return self

    def check_model_limits(self, model: Model, velocity_scale: float = 1.0,
                           acceleration: ArrayLike | None = None) -> "Reference":
        """check_limits against a model's position and (scaled) velocity limits."""
        return self.check_limits(model.lower, model.upper, model.velocity_limit * velocity_scale, acceleration,
                                 names=model.joint_names)


def _vectors(*xs):
    arrs = [np.atleast_1d(np.asarray(x, dtype=float)) for x in xs]
    n = max(a.shape[0] for a in arrs)
    out = []
    for a, x in zip(arrs, xs):
        if a.shape[0] not in (1, n) or a.ndim != 1 or not np.all(np.isfinite(a)):
            raise DataError(f"reference endpoint {x!r} must be finite and have {n} entries")
        out.append(np.broadcast_to(a, (n,)).copy())
    return out


@dataclass
class QuinticReference(Reference):
    """Quintic polynomial from (q0, v0, a0) at t = 0 to (q1, v1, a1) at t = duration, held after."""

    q0: Array
    q1: Array
    duration: float
    v0: Array = 0.0
    v1: Array = 0.0
    a0: Array = 0.0
    a1: Array = 0.0

    def __post_init__(self):
        self.duration = positive("duration", self.duration)
        self.q0, self.q1, self.v0, self.v1, self.a0, self.a1 = _vectors(self.q0, self.q1, self.v0, self.v1, self.a0,
                                                                        self.a1)
        T = self.duration
        # q(s) = c0 + c1 t + ... + c5 t^5 with the six boundary conditions (Craig / Spong)
        A = np.array([[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 2, 0, 0, 0],
                      [1, T, T**2, T**3, T**4, T**5], [0, 1, 2 * T, 3 * T**2, 4 * T**3, 5 * T**4],
                      [0, 0, 2, 6 * T, 12 * T**2, 20 * T**3]])
        self._c = np.linalg.solve(A, np.stack([self.q0, self.v0, self.a0, self.q1, self.v1, self.a1]))

    def _evaluate(self, t):
        tt = np.clip(t, 0.0, self.duration)[:, None]
        c = self._c
        q = c[0] + tt * (c[1] + tt * (c[2] + tt * (c[3] + tt * (c[4] + tt * c[5]))))
        v = c[1] + tt * (2 * c[2] + tt * (3 * c[3] + tt * (4 * c[4] + tt * 5 * c[5])))
        a = 2 * c[2] + tt * (6 * c[3] + tt * (12 * c[4] + tt * 20 * c[5]))
        after = (t > self.duration)[:, None]  # held at q1, at rest, after the end
        return q, np.where(after, 0.0, v), np.where(after, 0.0, a)


def quintic(q0: ArrayLike, q1: ArrayLike, duration: float, v0: ArrayLike = 0.0, v1: ArrayLike = 0.0,
            a0: ArrayLike = 0.0, a1: ArrayLike = 0.0) -> QuinticReference:
    """Point-to-point quintic with given boundary velocities and accelerations (default at rest)."""
    return QuinticReference(q0, q1, duration, v0, v1, a0, a1)


@dataclass
class MinimumJerkReference(Reference):
    """Minimum-jerk point-to-point motion q0 + (q1 - q0)(10 s^3 - 15 s^4 + 6 s^5), s = t / duration."""

    q0: Array
    q1: Array
    duration: float

    def __post_init__(self):
        self.duration = positive("duration", self.duration)
        self.q0, self.q1 = _vectors(self.q0, self.q1)

    def _evaluate(self, t):
        T = self.duration
        s = np.clip(t / T, 0.0, 1.0)[:, None]
        d = self.q1 - self.q0
        q = self.q0 + d * s**3 * (10 - 15 * s + 6 * s**2)
        v = d * 30 * s**2 * (1 - s) ** 2 / T
        a = d * 60 * s * (1 - s) * (1 - 2 * s) / T**2
        return q, v, a


def minimum_jerk(q0: ArrayLike, q1: ArrayLike, duration: float) -> MinimumJerkReference:
    """Minimum-jerk move from q0 to q1 (rad or m, (n,) each) in `duration` s, at rest at both ends:
    q0 + (q1 - q0)(10 s^3 - 15 s^4 + 6 s^5) with s = t / duration; held at q1 afterwards.
    DataError for a duration that is not positive or q0, q1 of different sizes."""
    return MinimumJerkReference(q0, q1, duration)


@dataclass
class ViaPointReference(Reference):
    """Through via points at given times: a quintic spline (C4), at rest at both ends."""

    points: Array  # (K, n)
    times: Array  # (K,) increasing, times[0] = 0

    def __post_init__(self):
        from scipy.interpolate import make_interp_spline

        P = np.asarray(self.points, dtype=float)
        T = np.asarray(self.times, dtype=float)
        if P.ndim != 2 or T.shape != (P.shape[0],) or P.shape[0] < 2:
            raise DataError(f"via points need shape (K, n) with K >= 2 and K times; got {P.shape} and {T.shape}")
        if not (np.all(np.isfinite(P)) and np.all(np.isfinite(T))):
            raise DataError("via points and times must be finite")
        if T[0] != 0.0 or np.any(np.diff(T) <= 0):
            raise DataError(f"via-point times must start at 0 and increase, got {T.tolist()}")
        self.points, self.times, self.duration = P, T, float(T[-1])
        if len(T) >= 3:
            zero = [(1, np.zeros(P.shape[1])), (2, np.zeros(P.shape[1]))]
            self._spline = make_interp_spline(T, P, k=5, bc_type=(zero, zero))
        else:
            self._spline = None
            self._segment = QuinticReference(P[0], P[1], T[1])

    def _evaluate(self, t):
        if self._spline is None:
            return self._segment._evaluate(t)
        tt = np.clip(t, 0.0, self.duration)
        q, v, a = self._spline(tt), self._spline(tt, 1), self._spline(tt, 2)
        after = (t > self.duration)[:, None]
        return q, np.where(after, 0.0, v), np.where(after, 0.0, a)


def via_points(points: ArrayLike, times: ArrayLike) -> ViaPointReference:
    """Through `points` (K, n) (rad or m) at `times` (K,) s, times[0] = 0 and increasing: a quintic
    spline (C4) at rest (zero velocity and acceleration) at both ends, held at the last point
    afterwards; two points give a quintic. DataError for bad shapes, non-finite values or times."""
    return ViaPointReference(points, times)


@dataclass
class FourierReference(Reference):
    """Finite Fourier series (Swevers et al. 1997), per joint i and harmonic l = 1..L:

        q_i(t) = q0_i + sum_l a_il / (w_f l) sin(w_f l t) - b_il / (w_f l) cos(w_f l t)

    with base angular frequency w_f = 2 pi / period. Periodic: starts and ends in the same state.
    """

    q0: Array  # (n,)
    a: Array  # (n, L)
    b: Array  # (n, L)
    period: float
    duration: float | None = None

    def __post_init__(self):
        self.period = positive("period", self.period)
        self.duration = self.period if self.duration is None else positive("duration", self.duration)
        self.q0 = np.asarray(self.q0, dtype=float)
        self.a, self.b = np.asarray(self.a, dtype=float), np.asarray(self.b, dtype=float)
        if self.a.ndim != 2 or self.a.shape != self.b.shape or self.q0.shape != (self.a.shape[0],):
            raise DataError(f"Fourier coefficients need shapes a, b (n, L) and q0 (n,); got {self.a.shape}, "
                            f"{self.b.shape}, {self.q0.shape}")
        if not (np.all(np.isfinite(self.a)) and np.all(np.isfinite(self.b)) and np.all(np.isfinite(self.q0))):
            raise DataError("Fourier coefficients must be finite")

    @property
    def harmonics(self) -> int:
        return self.a.shape[1]

    def _evaluate(self, t):
        wf = 2 * np.pi / self.period
        lw = wf * np.arange(1, self.harmonics + 1)  # (L,)
        arg = t[:, None] * lw[None]  # (N, L)
        s, c = np.sin(arg), np.cos(arg)
        q = self.q0 + (s / lw) @ self.a.T - (c / lw) @ self.b.T
        v = c @ self.a.T + s @ self.b.T
        a = (-s * lw) @ self.a.T + (c * lw) @ self.b.T
        return q, v, a


def fourier_series(q0: ArrayLike, a: ArrayLike, b: ArrayLike, period: float,
                   duration: float | None = None) -> FourierReference:
    """Finite Fourier series per joint (Swevers et al. 1997, see FourierReference): offsets q0 (n,)
    and coefficients a, b (n, L) of the L harmonics of 2 pi / period (s); runs for `duration` s
    (default one period). DataError for inconsistent shapes or a period that is not positive."""
    return FourierReference(q0, a, b, period, duration)


def coefficients_from_shape(x: Array, n: int, L: int) -> tuple[Array, Array]:
    """Fourier coefficients (a, b) (n, L) at rest at t = 0 from a free shape x (2 n (L - 1)):
    a_i1 = -sum_{l>1} a_il (zero velocity), b_i1 = -sum_{l>1} l b_il (zero acceleration)."""
    free = np.asarray(x, dtype=float).reshape(2, n, L - 1)
    a, b = np.zeros((n, L)), np.zeros((n, L))
    a[:, 1:], b[:, 1:] = free[0], free[1]
    a[:, 0] = -a[:, 1:].sum(axis=1)
    b[:, 0] = -(np.arange(2, L + 1) * b[:, 1:]).sum(axis=1)
    return a, b


def reference_from_coefficients(q_start: Array, a: Array, b: Array, period: float) -> FourierReference:
    """The Fourier reference through q_start at t = 0 (offset c = q_start + sum b / (l w))."""
    w = 2 * np.pi / period
    lw = w * np.arange(1, a.shape[1] + 1)
    c = np.asarray(q_start, dtype=float) + (b / lw).sum(axis=1)
    return FourierReference(c, a, b, period)


def scale_to_limits(ref: FourierReference, q_start: Array, lower: ArrayLike, upper: ArrayLike, velocity: ArrayLike,
                    acceleration: ArrayLike,
                    samples: int = 1000, safety: float = 0.99) -> float:
    """The largest factor on (a, b) keeping the sampled motion about q_start within the limits,
    times `safety` (room for the peaks between samples)."""
    t = np.linspace(0.0, ref.period, samples, endpoint=False)
    q, v, a = ref.evaluate(t)
    dq = q - q_start  # the motion about the start pose scales with the coefficients
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(dq.max(0) > 0, (np.asarray(upper) - q_start) / dq.max(0), np.inf)
        down = np.where(dq.min(0) < 0, (np.asarray(lower) - q_start) / dq.min(0), np.inf)
        sv = np.asarray(velocity) / np.abs(v).max(0)
        sa = np.asarray(acceleration) / np.abs(a).max(0)
    return safety * float(np.nanmin(np.concatenate([up, down, sv, sa])))


def fourier_at_rest(q_start: Array, shape: Array, period: float, lower: ArrayLike, upper: ArrayLike,
                    velocity: ArrayLike, acceleration: ArrayLike,
                    harmonics: int) -> FourierReference:
    """A Fourier reference from q_start, at rest at t = 0 and every period, scaled to the limits."""
    n = len(q_start)
    a, b = coefficients_from_shape(shape, n, harmonics)
    s = scale_to_limits(reference_from_coefficients(q_start, a, b, period), q_start, lower, upper, velocity,
                        acceleration)
    return reference_from_coefficients(q_start, s * a, s * b, period)
