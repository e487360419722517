"""Motion logs: time, joint positions, optional velocities, joint torques (or motor currents).

Files: CSV (or gzip-compressed CSV, ``.csv.gz``) or Parquet (pyarrow needed) with columns
``t, q_<joint>..., [dq_<joint>...], tau_<joint>...`` named after the model's joints (`columns`
maps other names), or .npz with arrays t, q, [dq], tau. Logs too large for memory are read a
chunk at a time by robodyn.identification.logstream. Motor currents (`current_<joint>`
columns, or any names mapped) become torques with per-joint torque constants. Reading checks
what real logs get wrong, naming the rows and columns:

- a missing column, or rows with the wrong number of fields: error;
- non-increasing time stamps: error (the rows are named);
- rows with NaN or inf: dropped, with a warning naming them (an error above 10 % of the rows);
- positions beyond 100 rad, or torques far beyond the effort limits: error (wrong units);
- too few samples for the parameters: error.
Stale rows, jitter, outliers and gaps are handled by robodyn.identification.preprocess.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from .._files import read_csv, write_csv, write_npz
from .._inputs import model_first
from ..errors import DataError, suggest
from ..model.model import Model

Array = np.ndarray


class IdentificationWarning(UserWarning):
    """Something in the data or the fit that deserves attention but does not stop it."""


@dataclass
class MotionLog:
    """A raw log: t (N,) s, q (N, n) rad or m, dq (N, n) or None, tau (N, n) N m or N."""

    t: Array
    q: Array
    dq: Array | None
    tau: Array
    joint_names: tuple[str, ...]
    source: str = ""
    rows: Array | None = None  # the file's data-row number of each sample (1 = first row after the header)

    def select(self, mask: Array, source: str | None = None) -> "MotionLog":
        """The samples where `mask` (N,) is true, with their row numbers (and a new source label if given)."""
        return MotionLog(self.t[mask], self.q[mask], None if self.dq is None else self.dq[mask], self.tau[mask],
                         self.joint_names, self.source if source is None else source,
                         None if self.rows is None else self.rows[mask])

    def __len__(self) -> int:
        return len(self.t)

    def save(self, path) -> Path:
        """Write the log as CSV (default schema; gzip-compressed for a .gz name) or .npz, atomically."""
        if Path(path).suffix == ".npz":
            arrays = dict(t=self.t, q=self.q, tau=self.tau, joint_names=np.array(self.joint_names))
            if self.dq is not None:
                arrays["dq"] = self.dq
            return write_npz(path, **arrays)
        names = ["t"] + [f"q_{j}" for j in self.joint_names]
        data = [self.t[:, None], self.q]
        if self.dq is not None:
            names += [f"dq_{j}" for j in self.joint_names]
            data.append(self.dq)
        names += [f"tau_{j}" for j in self.joint_names]
        data.append(self.tau)
        return write_csv(path, names, np.hstack(data))


class ColumnPlan:
    """Where a log file's header puts t, q_<joint>, [dq_<joint>], tau_<joint> (or current_<joint>
    times the torque constants); `columns` maps default names to the file's. DataError naming the
    file for a missing column."""

    def __init__(self, model: Model, path, header: list[str], columns: dict[str, str] | None = None,
                 torque_constants: ArrayLike | None = None):
        index = {name: k for k, name in enumerate(header)}
        mapping, joints = columns or {}, model.joint_names

        def column(default: str, required: bool = True) -> int | None:
            name = mapping.get(default, default)
            if name in index:
                return index[name]
            if required:
                raise DataError(f"{path}: " + suggest(name, header, "column") + f" (the log needs {default!r})")
            return None

        self.t = column("t")
        self.q = [column(f"q_{j}") for j in joints]
        dq = [column(f"dq_{j}", required=False) for j in joints]
        self.dq = dq if all(c is not None for c in dq) else None
        tau = [column(f"tau_{j}", required=False) for j in joints]
        self.kt = None
        if all(c is not None for c in tau):
            self.tau = tau
        else:
            if torque_constants is None:
                missing = [f"tau_{j}" for j, c in zip(joints, tau, strict=True) if c is None]
                raise DataError(f"{path}: missing torque columns {missing} (or give currents and torque_constants)")
            self.kt = np.broadcast_to(np.asarray(torque_constants, dtype=float), (len(joints),))
            self.tau = [column(f"current_{j}") for j in joints]
        self.used = sorted({self.t, *self.q, *(self.dq or []), *self.tau})  # the columns read

    def arrays(self, data: Array) -> tuple[Array, Array, Array | None, Array]:
        """(t, q, dq or None, tau) from `data` (N, header columns) as float64."""
        tau = data[:, self.tau] * self.kt if self.kt is not None else data[:, self.tau]
        return (np.asarray(data[:, self.t], float), np.asarray(data[:, self.q], float),
                None if self.dq is None else np.asarray(data[:, self.dq], float), np.asarray(tau, float))


def load_log(model: Model, path: str | os.PathLike, *, columns: dict[str, str] | None = None,
             torque_constants: ArrayLike | None = None, check_units: bool = True) -> MotionLog:
    """Read a log for `model` (see the module docstring).

    The model comes first, as everywhere in robodyn; the old order (path, model) still works for
    one release, with a DeprecationWarning.

    columns: maps the default names (e.g. "tau_panda_joint1") to the file's names.
    torque_constants: per-joint N m / A when the file has currents `current_<joint>` instead of torques.
    """
    model, path = model_first(model, path, "load_log")
    path = Path(path)
    if not path.is_file():
        raise DataError(f"log file not found: {str(path)!r}")
    joints = model.joint_names
    if path.suffix == ".parquet":
        from .logstream import read_whole

        return check_log(model, read_whole(model, path, columns=columns, torque_constants=torque_constants),
                         check_units=check_units)
    if path.suffix == ".npz":
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        missing = [k for k in ("t", "q", "tau") if k not in arrays]
        if missing:
            raise DataError(f"{path}: missing arrays {missing} (need t, q, tau and optionally dq)")
        t, q, tau, dq = arrays["t"], arrays["q"], arrays["tau"], arrays.get("dq")
        for name, arr in (("q", q), ("tau", tau), ("dq", dq)):
            if arr is not None and (arr.ndim != 2 or arr.shape != (len(t), len(joints))):
                raise DataError(f"{path}: array {name} has shape {arr.shape}, expected ({len(t)}, {len(joints)})")
        rows = np.arange(1, len(t) + 1)
    else:
        _, header, data = read_csv(path)
        t, q, dq, tau = ColumnPlan(model, path, header, columns, torque_constants).arrays(data)
        rows = np.arange(1, len(t) + 1)
    log = MotionLog(np.asarray(t, float), np.asarray(q, float), None if dq is None else np.asarray(dq, float),
                    np.asarray(tau, float), joints, str(path), rows)
    return check_log(model, log, check_units=check_units)


def _rows(rows: Array, idx: Array) -> str:
    shown = ", ".join(str(int(r)) for r in rows[idx[:8]])
    return shown + (f" and {len(idx) - 8} more" if len(idx) > 8 else "")


def check_log(model: Model, log: MotionLog, *, check_units: bool = True, min_samples: int | None = None) -> MotionLog:
    """Validate a log for `model` (see the module docstring); returns it with non-finite rows removed.

    The old order (log, model) works for one release, with a DeprecationWarning."""
    model, log = model_first(model, log, "check_log", "log")
    src = f"{log.source}: " if log.source else ""
    n = len(model.joint_names)
    for name, arr in (("q", log.q), ("tau", log.tau), ("dq", log.dq)):
        if arr is not None and (arr.ndim != 2 or arr.shape != (len(log.t), n)):
            raise DataError(f"{src}log {name} has shape {np.shape(arr)}; model {model.name!r} needs "
                            f"({len(log.t)}, {n}) (one column per joint)")
    log, bad = drop_nonfinite(log)
    if len(bad):
        nonfinite_rows(bad, len(log) + len(bad), src, stacklevel=4)
    check_time(log, src)
    need = min_samples if min_samples is not None else 20
    if len(log.t) < need:
        raise DataError(f"{src}only {len(log.t)} samples; identification needs at least {need}")
    if check_units:
        check_log_units(model, log, src)
    return log


def nonfinite_rows(bad: Array, total: int, src: str, stacklevel: int = 3) -> None:
    """The warning for the dropped rows `bad` (their numbers) of `total`; DataError above 10 %."""
    named = _rows(bad, np.arange(len(bad)))
    if len(bad) > 0.1 * total:
        raise DataError(f"{src}{len(bad)} of {total} rows hold NaN or inf (rows {named})")
    warnings.warn(f"{src}dropped {len(bad)} rows with NaN or inf: rows {named}", IdentificationWarning,
                  stacklevel=stacklevel)


def drop_nonfinite(log: MotionLog) -> tuple[MotionLog, Array]:
    """(the log without its rows holding NaN or inf, with row numbers; the dropped rows' numbers)."""
    rows = log.rows if log.rows is not None else np.arange(1, len(log.t) + 1)
    parts = [log.t[:, None], log.q, log.tau] + ([log.dq] if log.dq is not None else [])
    finite = np.all(np.isfinite(np.hstack(parts)), axis=1)
    if np.all(finite):
        return replace(log, rows=rows), rows[:0]
    return replace(log, rows=rows).select(finite), rows[~finite]


def check_time(log: MotionLog, src: str, before: float | None = None) -> None:
    """DataError naming the rows where time does not increase (`before`: the time of the row
    before the log's first, when the log is a chunk of a file)."""
    t = log.t if before is None else np.concatenate([[before], log.t])
    rows = log.rows if before is None else np.concatenate([[log.rows[0] - 1], log.rows])
    dt = np.diff(t)
    if np.any(dt <= 0):
        bad = np.flatnonzero(dt <= 0) + 1
        raise DataError(f"{src}time does not increase at rows {_rows(rows, bad)} "
                        f"(t = {t[bad[0] - 1]:.6g} then {t[bad[0]]:.6g} s)")


def check_log_units(model: Model, log: MotionLog, src: str) -> None:
    """DataError when positions or torques are in the wrong units (beyond 100 rad, 20x the effort limit)."""
    if len(log) == 0:
        return
    qmax = np.abs(log.q).max(axis=0)
    if np.any(qmax > 100.0):
        j = int(np.argmax(qmax))
        raise DataError(f"{src}positions of {log.joint_names[j]!r} reach {qmax[j]:.4g}: not radians or metres "
                        "(degrees or encoder counts?)")
    limit = np.where(np.isfinite(model.effort_limit), model.effort_limit, np.inf)
    tmax = np.abs(log.tau).max(axis=0)
    ratio = tmax / limit
    if np.any(ratio > 20.0):
        j = int(np.argmax(ratio))
        raise DataError(f"{src}torques of {log.joint_names[j]!r} reach {tmax[j]:.4g}, {ratio[j]:.0f}x the effort "
                        f"limit {limit[j]:.4g} N m: not in N m (mN m? motor side?)")
