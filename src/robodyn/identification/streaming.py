"""Identification samples prepared from a log file a chunk at a time, for logs larger than memory.

    samples = StreamedSamples(model, "log.parquet", chunk_rows=100_000, cutoff=10.0, decimate=5)
    OLS(model).fit(samples)     # one pass over the file; the estimators accept it as they do Samples

Each pass reads the file again (robodyn.identification.logstream) and yields Samples chunks that
equal, to rounding, what robodyn.identification.prepare makes of the whole log:

- stale rows, torque outliers (a running median over 21 rows: each chunk sees its neighbours' 10
  rows), resampling (a grid point needs the two rows around it) and trimming are exact;
- the zero-phase Butterworth filter is recursive, so a chunk is filtered with `context` grid
  points of the log on either side: twice the number of samples over which the filter's slowest
  pole decays by 1e-20 (twice, because the Coulomb column filters the sign of a filtered
  velocity). Beyond that distance the in-memory filter's memory of the rest of the log is below
  rounding; at a segment's ends both filter exactly the same samples. What remains is the
  rounding of the (b, a)-form filter itself, about 1e-11 of the signal at 10 Hz and 1 kHz (1e-9
  for the accelerations, differenced twice): the base parameters of a fit agree to about 1e-10.

Three statistics of the whole log that `prepare` uses are taken from its first `window_rows`
rows instead (default 200,000: 200 s at 1 kHz), so for a longer log the streamed samples differ:
the robust scale of the outlier test, the resampling rate when `rate` is not given (the median
time step) and the cut-off when cutoff="auto". A log of at most `window_rows` rows gives the
in-memory samples to rounding. info["time_step_median"] is the window's.

A pass keeps about `chunk_rows` rows of the log plus the filter's context in memory, and the
first HEAD samples (for the residual correlation and the plots of robodyn identify), whatever
the log's length.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import butter, filtfilt

from ..errors import DataError
from ..model.model import Model
from .data import IdentificationWarning, MotionLog
from .friction import feature as friction_feature
from .logstream import CHUNK_ROWS, LogChunks, concat_logs
from .preprocess import OUTLIER_WINDOW, Samples, outlier_scale, running_median

Array = np.ndarray
HEAD = 50_000  # samples kept from the start of the log
WINDOW_ROWS = 200_000
DEFAULTS = dict(rate=None, cutoff=10.0, order=4, trim=0.2, decimate=1, max_gap=0.05, outlier_mads=8.0,
                min_speed=0.0, features=())  # prepare's


def filter_context(b: Array, a: Array, tol: float = 1e-20) -> int:
    """Grid points on either side of a chunk after which the filter (b, a) applied forward and
    backward, then again to a function of its output, has forgotten the log beyond them: twice
    the samples over which its slowest pole decays by `tol`, plus the differences' stencil."""
    r = float(np.max(np.abs(np.roots(a)))) if len(a) > 1 else 0.0
    decay = int(np.ceil(np.log(tol) / np.log(r))) if 0.0 < r < 1.0 else 1
    return 2 * decay + 4


class StreamedSamples:
    """The identification samples of a log file, prepared a chunk at a time (see the module
    docstring); iterate for Samples chunks in time order. The prepare options are those of
    robodyn.identification.prepare; engine: the CSV parser (see LogChunks). After a pass: len(), `info` (as prepare's), `head` (the
    first HEAD samples as Samples), `tau_rms` and `moving_counts(speed)` (what the checks of
    the estimators need); during one: `fraction` of the file read."""

    def __init__(self, model: Model, path: str | os.PathLike, *, chunk_rows: int = CHUNK_ROWS,
                 columns: dict[str, str] | None = None, torque_constants: ArrayLike | None = None,
                 window_rows: int = WINDOW_ROWS, engine: str = "auto", **prepare_options):
        unknown = sorted(set(prepare_options) - set(DEFAULTS))
        if unknown:
            raise DataError(f"unknown prepare options {unknown}; known: {', '.join(DEFAULTS)}")
        self.options = DEFAULTS | prepare_options
        self.log = LogChunks(model, path, chunk_rows=chunk_rows, columns=columns, torque_constants=torque_constants,
                             engine=engine)
        self.joint_names, self.window_rows = model.joint_names, int(window_rows)
        self.info: dict = {}
        self.head: Samples | None = None
        self._count, self._tau_sq, self._moving = None, None, {}

    @property
    def fraction(self) -> float:
        return self.log.fraction

    def __len__(self) -> int:
        if self._count is None:  # a TypeError, as for any object without a length (list() then asks no more)
            raise TypeError("the number of streamed samples is known after a pass over the log (iterate it first)")
        return self._count

    @property
    def tau_rms(self) -> Array:
        """Per-joint RMS of the samples' torques (after a pass)."""
        return np.sqrt(self._tau_sq / max(len(self), 1))

    def moving_counts(self, speed: float) -> Array:
        """Samples per joint that count (weight > 0) and move at `speed` or faster (after a pass;
        for speed = min_speed or robodyn.identification.checks.MOVING_SPEED)."""
        if speed not in self._moving:
            raise DataError(f"moving samples at {speed:g} were not counted in the pass")
        return self._moving[speed]

    def __iter__(self) -> Iterator[Samples]:
        from .checks import MOVING_SPEED

        n = len(self.joint_names)
        count, tau_sq, head = 0, np.zeros(n), []
        speeds = {MOVING_SPEED, float(self.options["min_speed"] or 0.0) or MOVING_SPEED}
        moving = {s: np.zeros(n, int) for s in speeds}
        prep = _Pipeline(self.log, self.window_rows, self.options)
        for chunk in prep:
            chunk.info = prep.info
            count += len(chunk)
            tau_sq += np.sum(chunk.tau**2, axis=0)
            for s in speeds:
                m = np.abs(chunk.v) >= s
                moving[s] += (m if chunk.weights is None else m & (chunk.weights > 0)).sum(axis=0)
            if sum(map(len, head)) < HEAD:
                head.append(chunk.select(np.arange(len(chunk)) < HEAD - sum(map(len, head))))
            yield chunk
        self.info, self._count, self._tau_sq, self._moving = prep.info, count, tau_sq, moving
        self.head = _concatenate(head, prep.info)


def _concatenate(parts: list[Samples], info: dict) -> Samples:
    cat = lambda xs: np.concatenate(xs) if xs else np.zeros((0, 0))  # noqa: E731
    first = parts[0]
    return Samples(*(cat([getattr(p, k) for p in parts]) for k in ("t", "q", "v", "a", "tau")), first.joint_names,
                   info, cat([p.coulomb for p in parts]),
                   None if first.weights is None else cat([p.weights for p in parts]),
                   {k: cat([p.features[k] for p in parts]) for k in first.features})


class _Pipeline:
    """One pass: log chunks -> stale rows and outliers -> segments on the uniform grid -> filtered,
    differentiated, trimmed and decimated Samples chunks. `info` as prepare's, complete at the end."""

    def __init__(self, log: LogChunks, window_rows: int, options: dict):
        self.log, self.window_rows, self.o = log, window_rows, options
        self.src = f"{log.path}: "
        self.info: dict = {}

    def __iter__(self) -> Iterator[Samples]:
        chunks = iter(self.log)
        window, rows = [], 0
        for chunk in chunks:
            window.append(chunk)
            rows += len(chunk)
            if rows >= self.window_rows:
                break
        if not window:
            raise DataError(f"{self.src}the log has no rows with finite values")
        self._calibrate(concat_logs(window))
        rows_in = _Rows(self)
        grid = _Grid(self)
        filt = _Filter(self)
        for chunk in _chain(window, chunks):
            for piece in grid.add(*rows_in.add(chunk, final=False)):
                yield from filt.add(*piece)
        for piece in grid.add(*rows_in.add(None, final=True)):
            yield from filt.add(*piece)
        for piece in grid.finish():
            yield from filt.add(*piece)
        self._finish(rows_in, grid, filt)

    def _calibrate(self, window: MotionLog) -> None:
        """The outlier scale, the rate and the cut-off from the first rows (see the module docstring)."""
        o = self.o
        self.scale = outlier_scale(window.tau) if o["outlier_mads"] else None
        kept_t, kept_x = _Rows(self).add(window, final=True)
        if len(kept_t) < 2:
            raise DataError(f"{self.src}only {len(kept_t)} samples remain in the first {len(window)} rows after dropping "
                            "stale rows and outliers: the robot hardly moves in this log")
        dt_med = float(np.median(np.diff(kept_t)))
        rate = o["rate"]
        if rate is None:
            rate = 1.0 / dt_med
            rate = float(np.round(rate)) if rate >= 10 else rate
        cutoff, trim = o["cutoff"], o["trim"]
        if cutoff == "auto":
            from .spectrum import motion_cutoff

            dq = kept_x[:, 2 * self.n:] if window.dq is not None else None
            cutoff, self.info["cutoff_rule"] = motion_cutoff(kept_t, kept_x[:, :self.n], dq, rate, o["max_gap"])
            trim = max(trim, 1.0 / cutoff)
        if not (isinstance(cutoff, (int, float)) and np.isfinite(cutoff) and cutoff > 0):
            raise DataError(f"cut-off must be a positive frequency in Hz or 'auto', got {cutoff!r}")
        if cutoff >= 0.5 * rate:
            raise DataError(f"cut-off {cutoff} Hz must be below half the resampling rate {rate} Hz")
        self.rate, self.cutoff, self.trim, self.h = rate, cutoff, trim, 1.0 / rate
        self.b, self.a = butter(o["order"], cutoff / (0.5 * rate))
        pad = 3 * max(len(self.a), len(self.b))
        self.n_trim = int(round(trim * rate))
        self.shortest = 2 * trim * rate + pad + 3  # prepare skips segments of at most this many grid points
        self.context = max(filter_context(self.b, self.a), self.n_trim + 1, int(self.shortest) + 1)
        self.info.update(rate=rate, cutoff=cutoff, order=o["order"], trim=trim, decimate=o["decimate"],
                         time_step_median=dt_med)

    @property
    def n(self) -> int:
        return len(self.log.model.joint_names)

    def _finish(self, rows_in: _Rows, grid: _Grid, filt: _Filter) -> None:
        info, o = self.info, self.o
        kept = rows_in.kept
        if rows_in.seen < 20:
            raise DataError(f"{self.src}only {rows_in.seen} samples; identification needs at least 20")
        if kept < 10:
            raise DataError(f"{self.src}only {kept} samples remain after dropping {rows_in.stale} stale rows and "
                            "outliers: the robot hardly moves in this log")
        if rows_in.outlier_rows:
            shown = rows_in.outlier_rows[:8]
            warnings.warn(f"{self.src}dropped {rows_in.outliers} torque outliers (rows {', '.join(map(str, shown))}"
                          f"{' ...' if rows_in.outliers > 8 else ''})", IdentificationWarning, stacklevel=4)
        if not filt.segments:
            raise DataError(f"{self.src}no segment is long enough to filter and trim ({self.trim} s at each end)")
        info.update(raw_samples=rows_in.seen, stale_rows=rows_in.stale, time_step_max=grid.dt_max,
                    segments=filt.segments, samples=filt.samples, min_speed=o["min_speed"],
                    velocity_source="logged" if grid.has_dq else "differentiated positions",
                    streamed={"chunk_rows": self.log.chunk_rows, "window_rows": self.window_rows,
                              "context": self.context, "engine": self.log.engine})
        if o["outlier_mads"]:
            info["outliers"] = rows_in.outliers
        if o["min_speed"] > 0:
            info["slow_equations_dropped"] = filt.slow


def _chain(first: list, rest) -> Iterator:
    """The items of the list `first` (released as they are yielded), then those of `rest`."""
    first.reverse()
    while first:
        yield first.pop()
    yield from rest


class _Rows:
    """Stale rows and torque outliers, a chunk at a time: a row is decided once the OUTLIER_WINDOW
    // 2 rows after it are known. add() returns the kept rows (t (k,), X (k, 2n or 3n): q, tau, dq)."""

    def __init__(self, pipe: _Pipeline):
        self.pipe, self.half = pipe, OUTLIER_WINDOW // 2
        self.pending: MotionLog | None = None  # rows awaiting their right context
        self.before = None  # the tau of up to `half` decided rows before `pending`
        self.last = None  # the values of the row before `pending` (stale test)
        self.kept = self.stale = self.outliers = self.seen = 0
        self.outlier_rows: list[int] = []

    def add(self, chunk: MotionLog | None, final: bool) -> tuple[Array, Array]:
        logs = [x for x in (self.pending, chunk) if x is not None]
        if not logs:
            return np.zeros(0), np.zeros((0, 0))
        buf = concat_logs(logs)
        ready = len(buf) if final else max(len(buf) - self.half, 0)
        X = np.hstack([buf.q, buf.tau] + ([buf.dq] if buf.dq is not None else []))
        same = np.zeros(len(X), bool)
        same[1:] = np.all(X[1:] == X[:-1], axis=1)
        same[0] = self.last is not None and bool(np.all(X[0] == self.last))
        keep = ~same[:ready]
        if self.pipe.scale is not None:
            ctx = buf.tau if self.before is None else np.vstack([self.before, buf.tau])
            med = running_median(ctx)[len(ctx) - len(buf):][:ready]
            bad = np.any(np.abs(buf.tau[:ready] - med) > self.pipe.o["outlier_mads"] * self.pipe.scale, axis=1) & keep
            self.outliers += int(bad.sum())
            if bad.any() and len(self.outlier_rows) < 8:
                self.outlier_rows += [int(r) for r in buf.rows[:ready][bad][:8]]
            keep &= ~bad
        self.stale += int(same[:ready].sum())
        self.seen += ready
        self.kept += int(keep.sum())
        if ready >= self.half or self.before is None:
            self.before = buf.tau[max(ready - self.half, 0):ready].copy()
        else:
            self.before = np.vstack([self.before, buf.tau[:ready]])[-self.half:]
        if ready:
            self.last = X[ready - 1]
        self.pending = buf.select(np.arange(len(buf)) >= ready) if ready < len(buf) else None
        return buf.t[:ready][keep], X[:ready][keep]


class _Grid:
    """Kept rows -> segments (split at gaps longer than max_gap) resampled on the grid
    t0 + k / rate of each, by linear interpolation (np.arange's points and np.interp's formula).
    add() yields (segment number, first grid index, grid t (m,), values (m, columns), ended)."""

    def __init__(self, pipe: _Pipeline):
        self.pipe, self.h, self.max_gap = pipe, pipe.h, pipe.o["max_gap"]
        self.segment = -1
        self.t0 = self.delta = None
        self.k = 0  # next grid index of the segment
        self.last_t, self.last_x = None, None  # the last kept row (the next bracket's start)
        self.dt_max = 0.0
        self.has_dq = None

    def add(self, t: Array, X: Array) -> Iterator[tuple]:
        if len(t) == 0:
            return
        if self.has_dq is None:
            self.has_dq = X.shape[1] == 3 * self.pipe.n
        if self.last_t is not None:
            t, X = np.concatenate([[self.last_t], t]), np.vstack([self.last_x, X])
        dt = np.diff(t)
        if len(dt):
            self.dt_max = max(self.dt_max, float(dt.max()))
        cuts = np.flatnonzero(dt > self.max_gap) + 1
        bounds = np.concatenate([[0], cuts, [len(t)]])
        for piece, (s, e) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
            if piece > 0:  # a gap: the segment before ended at its last row
                yield from self._end()
            if self.t0 is None:
                self.segment += 1
                self.t0, self.k = float(t[s]), 0
                self.delta = (self.t0 + self.h) - self.t0  # np.arange's step
            ts, xs = t[s:e], X[s:e]
            upper = max(self.k, int((ts[-1] - self.t0) / self.h) + 3)  # past the last grid point before ts[-1]
            g = self.t0 + np.arange(self.k, upper) * self.delta
            yield from self._points(ts, xs, self.k + int(np.searchsorted(g, ts[-1], side="left")), ended=False)
            self.last_t, self.last_x = float(ts[-1]), xs[-1]

    def _points(self, ts: Array, xs: Array, upto: int, ended: bool) -> Iterator[tuple]:
        """The grid points k .. upto - 1, interpolated in the rows (ts, xs) that bracket them."""
        if upto > self.k:
            g = self.t0 + np.arange(self.k, upto) * self.delta
            vals = np.column_stack([np.interp(g, ts, xs[:, j]) for j in range(xs.shape[1])])
            yield self.segment, self.k, g, vals, False
            self.k = upto
        if ended:
            yield self.segment, self.k, np.zeros(0), np.zeros((0, xs.shape[1])), True

    def _end(self) -> Iterator[tuple]:
        """The segment ending at the last kept row: np.arange's length, ceil((t_end - t0) / h)."""
        length = int(np.ceil((self.last_t - self.t0) / self.h))
        ts, xs = np.array([self.last_t]), self.last_x[None]
        yield from self._points(ts, xs, length, ended=True)
        self.t0, self.last_t, self.last_x = None, None, None

    def finish(self) -> Iterator[tuple]:
        if self.t0 is not None:
            yield from self._end()


class _Filter:
    """Grid points of a segment -> filtered and differentiated Samples, `block` at a time with the
    pipeline's context on either side; trimmed and decimated as prepare does."""

    def __init__(self, pipe: _Pipeline):
        # grid points filtered per window beside the context: a chunk's worth, and at least twice the
        # context so that small chunks do not filter mostly context
        self.pipe, self.C = pipe, pipe.context
        self.block = max(pipe.log.chunk_rows, 2 * pipe.context)
        self.segment, self.off, self.done, self.counted = None, 0, 0, False
        self.g, self.x = np.zeros(0), None  # buffered grid times and values of the segment, from index `off`
        self.segments = self.samples = self.slow = 0

    def add(self, segment: int, first: int, g: Array, vals: Array, ended: bool) -> Iterator[Samples]:
        if segment != self.segment:
            self.segment, self.off, self.done, self.g, self.x = segment, 0, 0, np.zeros(0), None
            self.counted = False
        if len(g):
            self.g = np.concatenate([self.g, g])
            self.x = vals if self.x is None else np.vstack([self.x, vals])
        end = self.off + len(self.g)
        while not ended and end - self.done >= self.block + self.C:
            yield from self._emit(self.done + self.block, None)
        if ended and end > self.pipe.shortest:  # prepare skips segments of at most `shortest` grid points
            yield from self._emit(end, end)

    def _emit(self, e: int, length: int | None) -> Iterator[Samples]:
        """Samples of grid points [done, e) of the segment (`length`: its length, when it ended)."""
        p, o = self.pipe, self.pipe.o
        if not self.counted:
            self.segments += 1
            self.counted = True
        s = self.done
        w0 = max(0, s - self.C)
        w1 = length if length is not None else e + self.C
        X = self.x[w0 - self.off: w1 - self.off]
        n = p.n
        b, a, h = p.b, p.a, p.h
        qf, tf = filtfilt(b, a, X[:, :n], axis=0), filtfilt(b, a, X[:, n:2 * n], axis=0)
        vf = filtfilt(b, a, X[:, 2 * n:], axis=0) if X.shape[1] > 2 * n else np.gradient(qf, h, axis=0)
        af = np.gradient(vf, h, axis=0)
        cf = filtfilt(b, a, np.sign(vf), axis=0)
        feats = {k: filtfilt(b, a, friction_feature(k, vf), axis=0) for k in o["features"]}
        idx = np.arange(s, e)
        stop = length - p.n_trim if length is not None else e
        sel = idx[(idx >= p.n_trim) & (idx < stop) & ((idx - p.n_trim) % max(1, int(o["decimate"])) == 0)]
        r = sel - w0
        out = Samples(self.g[sel - self.off], qf[r], vf[r], af[r], tf[r], p.log.model.joint_names, {}, cf[r],
                      features={k: f[r] for k, f in feats.items()})
        if o["min_speed"] > 0:
            out.weights = (np.abs(out.v) >= o["min_speed"]).astype(float)
            self.slow += int((out.weights == 0).sum())
        self.samples += len(out)
        self.done = e
        keep = max(0, e - self.C) - self.off  # the next window's start
        self.g, self.x, self.off = self.g[keep:], self.x[keep:], self.off + keep
        if len(out):
            yield out
