"""Measurements of a target on the robot: joint readings and the target's position (and orientation).

CSV format (a header row, one measurement per row; lines starting with '#' are comments):

    q_<joint> ...   one column per joint on the chain from the base to the measured frame, rad
                    (or m for prismatic joints); joints off that chain (head, gripper, wheels)
                    do not move the target: their columns may be absent and are ignored
    x, y, z         target position in metres in the measuring device's frame
    qx, qy, qz, qw  target orientation as a unit quaternion (scalar last;   } full pose only,
                    quaternion="wxyz": the four values are w, x, y, z)    }
    rx, ry, rz      or as a rotation vector in rad                         } one of the two
    weight          optional relative weight (inverse variance, default 1)

Columns named id, index, pose, name, label, time, timestamp, comment or note are carried along
and ignored. Any other column is an error (it usually means the file belongs to another robot).

Residual of measurement k (what the solver minimises), weighted by sqrt(weight_k):

    position      x_pred - x_meas                                   (m)
    orientation   lambda * log(R_pred R_meas^T)                     (rad scaled by lambda m/rad)

lambda, the orientation weight, is the ratio of position noise to orientation noise (default 1 m:
an orientation residual of 1 mrad counts like a position residual of 1 mm).

Joint limits: a reading beyond its limit by at most ``limit_tolerance`` (default 5 mrad or 5 mm;
real encoders read slightly past URDF limits) is accepted with a CalibrationWarning naming the
column and the amount; beyond it the reading is refused (wrong units or columns).
"""

from __future__ import annotations

import csv
import io
import os
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from .._files import atomic_write_text
from .._inputs import model_first
from ..errors import DataError, nearest_names
from ..model.model import Model
from ..model.spatial import matrix_to_quaternion, quaternion_to_matrix, skew, so3_exp, so3_log
from .error_models import chain_path, default_frame

Array = np.ndarray

METADATA_COLUMNS = ("id", "index", "pose", "name", "label", "time", "timestamp", "comment", "note")
QUATERNION = ("qx", "qy", "qz", "qw")
QUATERNION_ORDERS = ("xyzw", "wxyz")  # the order of the values in the qx, qy, qz, qw columns
LIMIT_TOLERANCE = 5e-3  # rad or m: readings this far beyond a joint limit are accepted with a warning
"""Default `limit_tolerance` (rad or m): joint readings this far beyond a limit are accepted with a warning."""


class CalibrationWarning(UserWarning):
    """Something in the calibration data that deserves attention but does not stop the fit."""
ROTVEC = ("rx", "ry", "rz")


@dataclass(frozen=True)
class Measurements:
    """N measurements: joint values q (N, nq) in the model's joint order, target positions (N, 3) in
    metres in the device frame, orientations (N, 3, 3) rotation matrices (None for position-only),
    relative weights (N,) (inverse variances), and labels for messages ("line 7 of file.csv")."""

    q: Array
    position: Array
    orientation: Array | None = None
    weight: Array | None = None
    joint_names: tuple[str, ...] = ()
    frame: str | None = None
    source: str = ""
    labels: tuple[str, ...] = ()
    ignored_joints: tuple[str, ...] = ()  # joints off the chain to the measured frame (their values unused)
    notes: tuple[str, ...] = ()  # warnings about the data (readings slightly beyond joint limits)
    limit_tolerance: float = LIMIT_TOLERANCE  # rad or m, the tolerance the joint values were checked with
    quaternion: str | None = None  # how a file's qx, qy, qz, qw values were read: "xyzw" or "wxyz" (None: no file)

    def __post_init__(self):
        n = np.shape(self.q)[0] if np.ndim(self.q) == 2 else -1
        if n < 0:
            raise DataError(f"measurement joint values must be a 2-D array (N, nq), got shape {np.shape(self.q)}")
        if np.shape(self.position) != (n, 3):
            raise DataError(f"measured positions must have shape ({n}, 3), got {np.shape(self.position)}")
        if self.orientation is not None and np.shape(self.orientation) != (n, 3, 3):
            raise DataError(f"measured orientations must have shape ({n}, 3, 3), got {np.shape(self.orientation)}")
        w = np.ones(n) if self.weight is None else np.asarray(self.weight, dtype=float)
        if w.shape != (n,):
            raise DataError(f"measurement weights must have shape ({n},), got {w.shape}")
        object.__setattr__(self, "weight", w)
        if not self.labels:
            object.__setattr__(self, "labels", tuple(f"measurement {k}" for k in range(n)))

    @property
    def kind(self) -> str:
        """"pose" when orientations are present, else "position"."""
        return "position" if self.orientation is None else "pose"

    def __len__(self) -> int:
        return int(np.shape(self.q)[0])

    def subset(self, index: ArrayLike) -> "Measurements":
        """The measurements at integer indices or a boolean mask."""
        idx = np.arange(len(self))[index]
        return replace(self, q=self.q[idx], position=self.position[idx],
                       orientation=None if self.orientation is None else self.orientation[idx],
                       weight=self.weight[idx], labels=tuple(self.labels[k] for k in idx))

    def positions_only(self) -> "Measurements":
        """A copy without the orientations (to calibrate pose data as position data)."""
        return replace(self, orientation=None)

    def split(self, holdout: float, seed: int = 0) -> tuple["Measurements", "Measurements"]:
        """(calibration set, held-out set): a random fraction `holdout` is held out."""
        if not 0.0 < holdout < 1.0:
            raise DataError(f"holdout fraction must be between 0 and 1, got {holdout}")
        n = len(self)
        k = int(round(holdout * n))
        if k < 1 or n - k < 1:
            raise DataError(f"cannot hold out {holdout:.0%} of {n} measurements")
        perm = np.random.default_rng(seed).permutation(n)
        return self.subset(np.sort(perm[k:])), self.subset(np.sort(perm[:k]))

    def csv_text(self, rotation: str = "quaternion") -> str:
        """The measurements as CSV text (see the module docstring); rotation "quaternion" or "rotvec"."""
        names = self.joint_names or tuple(f"joint{k}" for k in range(self.q.shape[1]))
        header = [f"q_{j}" for j in names] + ["x", "y", "z"]
        if self.orientation is not None:
            header += list(QUATERNION if rotation == "quaternion" else ROTVEC)
        weighted = not np.all(self.weight == 1.0)
        if weighted:
            header.append("weight")
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        rot = None
        if self.orientation is not None:
            rot = matrix_to_quaternion(self.orientation) if rotation == "quaternion" else so3_log(self.orientation)
        for k in range(len(self)):
            row = [repr(float(v)) for v in self.q[k]] + [repr(float(v)) for v in self.position[k]]
            if rot is not None:
                row += [repr(float(v)) for v in rot[k]]
            if weighted:
                row.append(repr(float(self.weight[k])))
            w.writerow(row)
        return buf.getvalue()

    def to_csv(self, path: str | os.PathLike, rotation: str = "quaternion") -> Path:
        """Write the measurements as CSV (atomically)."""
        return atomic_write_text(path, self.csv_text(rotation))


# ---------------------------------------------------------------------- construction and checks
def measurements(model: Model, q: ArrayLike, position: ArrayLike, orientation: ArrayLike | None = None,
                 weight: ArrayLike | None = None, frame: str | None = None,
                 check: bool = True, limit_tolerance: float = LIMIT_TOLERANCE) -> Measurements:
    """Measurements from arrays: q (N, nq), position (N, 3) m, orientation (N, 3, 3) rotation
    matrices or (N, 4) quaternions (x, y, z, w), weight (N,). Checked against `model` by default
    (values of joints off the chain to `frame` are not used and not checked)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    position = np.atleast_2d(np.asarray(position, dtype=float))
    if orientation is not None:
        orientation = np.asarray(orientation, dtype=float)
        if orientation.ndim == 2 and orientation.shape[1] == 4:
            orientation = quaternion_to_matrix(orientation / np.linalg.norm(orientation, axis=1, keepdims=True))
    m = Measurements(q, position, orientation, weight, tuple(model.joint_names), frame,
                     ignored_joints=_off_chain(model, frame), limit_tolerance=float(limit_tolerance))
    if check:
        m = replace(m, notes=check_measurements(model, m, limit_tolerance))
    return m


def chain_joints(model: Model, frame: str | None) -> list[int]:
    """Body (= joint) indices on the chain from the base to `frame` (default: the chain's last link)."""
    return chain_path(model, frame or default_frame(model))


def _off_chain(model: Model, frame: str | None) -> tuple[str, ...]:
    on = set(chain_joints(model, frame))
    return tuple(model.joint_names[i] for i in range(model.nbodies) if i not in on)


def check_measurements(model: Model, m: Measurements, limit_tolerance: float = LIMIT_TOLERANCE,
                       frame: str | None = None, warn: bool = True) -> tuple[str, ...]:
    """Raise DataError for a joint count mismatch, NaN values, non-positive weights or joint
    values beyond the model's limits by more than `limit_tolerance` (rad or m), naming the
    measurement, the column and the value. Only the joints on the chain to `frame` (default
    m.frame, else the chain's last link) are checked. Returns notes on readings beyond a limit by
    less than the tolerance (also issued as CalibrationWarning when `warn`)."""
    if m.q.shape[1] != model.nq:
        raise DataError(f"measurements have {m.q.shape[1]} joint values per row but model {model.name!r} has "
                        f"nq = {model.nq} ({', '.join(model.joint_names)})")
    if len(m) == 0:
        raise DataError(f"no measurements{' in ' + m.source if m.source else ''}")
    if not (np.isfinite(limit_tolerance) and limit_tolerance >= 0):
        raise DataError(f"limit_tolerance must be a non-negative number (rad or m), got {limit_tolerance!r}")
    bodies = chain_joints(model, frame or m.frame)
    cols = [int(model.q_index[i]) for i in bodies]
    names = [f"q_{model.joint_names[i]}" for i in bodies]
    bad = np.argwhere(~np.isfinite(m.q[:, cols]))
    if len(bad):
        k, j = bad[0]
        raise DataError(f"{m.labels[k]}: {names[j]} is {m.q[k, cols[j]]} (not a finite number); remove or fix the row")
    bad = np.argwhere(~np.isfinite(m.position))
    if len(bad):
        k, j = bad[0]
        raise DataError(f"{m.labels[k]}: {'xyz'[j]} is {m.position[k, j]} (not a finite number); remove or fix the row")
    if m.orientation is not None:
        bad = np.argwhere(~np.all(np.isfinite(m.orientation), axis=(1, 2)))
        if len(bad):
            raise DataError(f"{m.labels[bad[0][0]]}: the orientation is not finite")
        Rerr = np.abs(m.orientation @ np.swapaxes(m.orientation, 1, 2) - np.eye(3)).max(axis=(1, 2))
        if np.any(Rerr > 1e-6) or np.any(np.linalg.det(m.orientation) < 0):
            k = int(np.argmax(Rerr))
            raise DataError(f"{m.labels[k]}: the orientation is not a rotation matrix")
    bad = np.flatnonzero(~(np.isfinite(m.weight) & (m.weight > 0)))
    if len(bad):
        raise DataError(f"{m.labels[bad[0]]}: weight {m.weight[bad[0]]} must be a positive number")
    notes = []
    for i, c, name in zip(bodies, cols, names):
        notes += _check_limits(model, m, i, c, name, limit_tolerance)
    if warn:
        for note in notes:
            warnings.warn(note, CalibrationWarning, stacklevel=3)
    return tuple(notes)


def _check_limits(model: Model, m: Measurements, i: int, c: int, name: str, tol: float) -> list[str]:
    """Notes on column c's readings beyond joint i's limits by at most tol; DataError beyond."""
    lo, hi, col = model.lower[c], model.upper[c], m.q[:, c]
    beyond = np.maximum(lo - col, col - hi)  # > 0 outside the limits
    outside = beyond > 1e-12
    if not outside.any():
        return []
    prismatic = model.joint_types[i] == "prismatic"
    unit, scale, small = ("m", 1e3, "mm") if prismatic else ("rad", 1e3, "mrad")
    n_out, worst = int(outside.sum()), int(np.argmax(beyond))
    amount = f"{scale * beyond[worst]:.4g} {small}"
    limits = f"[{lo:.6g}, {hi:.6g}] of {model.joint_names[i]!r}"
    if beyond[worst] <= tol:
        return [f"{n_out} reading(s) of {name} lie beyond the joint limits {limits} by up to {amount} "
                f"({m.labels[worst]}: {col[worst]:.6g}); accepted, within the limit tolerance "
                f"{scale * tol:.4g} {small}"]
    first = int(np.flatnonzero(beyond > tol)[0])
    hint = ""
    scaled = np.radians(col)
    if not prismatic and np.max(np.abs(col)) > 2 * np.pi + 0.1 and np.all((scaled >= lo - tol) & (scaled <= hi + tol)):
        hint = " (the values look like degrees; give joint values in radians)"
    raise DataError(f"{m.labels[first]}: {name} = {col[first]:.6g} is outside the joint limits {limits}{hint}; "
                    f"{n_out} row(s) out of limits in this column, up to {amount} beyond, more than the limit "
                    f"tolerance {tol:.4g} {unit} (wrong units or columns? a larger limit_tolerance / "
                    "--limit-tolerance accepts it)")


def check_units(m: Measurements, predicted_positions: Array) -> None:
    """Raise DataError when the measured positions spread over a very different size than the
    nominal robot predicts (millimetres given as metres, or centimetres)."""
    if len(m) < 3:
        return
    spread = lambda P: float(np.sqrt(np.mean(np.sum((P - P.mean(axis=0)) ** 2, axis=1))))  # noqa: E731
    s_meas, s_nom = spread(m.position), spread(predicted_positions)
    big = float(np.max(np.abs(m.position)))
    where = f" in {m.source}" if m.source else ""
    if s_nom < 1e-3:
        if big > 100.0:
            raise DataError(f"measured positions{where} reach {big:.4g}; positions must be in metres "
                            "(they look like millimetres)")
        return
    ratio = s_meas / s_nom
    if ratio > 5.0 or ratio < 0.2:
        unit = ""
        for name, factor in (("millimetres", 1000.0), ("centimetres", 100.0), ("inches", 39.37)):
            if 0.5 < ratio / factor < 2.0:
                unit = f"; they look like {name} (divide by {factor:g})"
                break
        raise DataError(f"measured positions{where} spread over {s_meas:.4g} but the robot's motion at these "
                        f"joint values spans {s_nom:.4g} m: columns x, y, z must be in metres{unit}")


# ---------------------------------------------------------------------- CSV
def _num(text: str, label: str, column: str) -> float:
    t = text.strip()
    if t == "" or t.lower() in ("nan", "na", "null", "none"):
        return float("nan")
    try:
        return float(t)
    except ValueError:
        raise DataError(f"{label}: column {column!r} holds {text!r}, not a number") from None


def read_measurements(model: Model, path: str | os.PathLike, measure: str | None = None, frame: str | None = None,
                      check: bool = True, limit_tolerance: float = LIMIT_TOLERANCE,
                      quaternion: str = "xyzw") -> Measurements:
    """Measurements for `model` from a CSV file with the columns of the module docstring.

    The model comes first, as everywhere in robodyn; the old order (path, model) still works for
    one release, with a DeprecationWarning.

    measure: "position" (orientation columns, if any, are ignored), "pose" (orientation columns
    required) or None (pose when the file has orientation columns). frame: the link carrying the
    target (default: the chain's last link); only joints on the chain to it need columns.
    Checked against `model` (limit_tolerance in rad or m, see the module docstring).
    quaternion: "xyzw" (default) or "wxyz": the order of the values in the columns qx, qy, qz, qw
    (files from scalar-first tools that label them qx..qw).
    """
    model, path = model_first(model, path, "read_measurements")
    path = Path(path)
    if not path.is_file():
        raise DataError(f"measurement file not found: {str(path)!r}")
    text = path.read_text(encoding="utf-8-sig")
    return parse_measurements(model, text, measure, frame, source=str(path), check=check,
                              limit_tolerance=limit_tolerance, quaternion=quaternion)


def parse_measurements(model: Model, text: str, measure: str | None = None, frame: str | None = None,
                       source: str = "<text>", check: bool = True,
                       limit_tolerance: float = LIMIT_TOLERANCE, quaternion: str = "xyzw") -> Measurements:
    """Measurements for `model` from CSV text (see :func:`read_measurements`; the old order
    (text, model) works for one release, with a DeprecationWarning)."""
    model, text = model_first(model, text, "parse_measurements", "text")
    if measure not in (None, "position", "pose"):
        raise DataError(f"measure must be 'position' or 'pose', got {measure!r}")
    if quaternion not in QUATERNION_ORDERS:
        raise DataError(f"quaternion must be one of {', '.join(QUATERNION_ORDERS)}, got {quaternion!r}")
    line_numbers, header, body = _csv_table(text, source)
    where = f"{source}:{line_numbers[0]}"
    chain = _check_joint_columns(model, header, frame, where)
    orient = _orientation_columns(model, header, measure, where)
    if not body:
        raise DataError(f"{source}: no measurement rows after the header")
    labels = tuple(f"row {r + 1} (line {line} of {source})" for r, line in enumerate(line_numbers[1:]))
    Q, P, rot, W = _read_rows(model, header, body, labels, chain, orient)
    R = _orientations(rot, orient, labels, quaternion) if orient else None
    m = Measurements(Q, P, R, W, tuple(model.joint_names), frame, source, labels, _off_chain(model, frame),
                     limit_tolerance=float(limit_tolerance), quaternion=quaternion if orient == "quaternion" else None)
    if check:
        m = replace(m, notes=check_measurements(model, m, limit_tolerance))
    return m


def _csv_table(text: str, source: str) -> tuple[list[int], list[str], list[list[str]]]:
    """(line numbers, header, rows) of CSV text without blank and comment lines."""
    lines = [(k + 1, line) for k, line in enumerate(text.splitlines()) if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise DataError(f"{source}: empty measurement file (expected a header row)")
    rows = list(csv.reader([line for _, line in lines]))
    return [k for k, _ in lines], [h.strip() for h in rows[0]], rows[1:]


def _unknown_columns(model: Model, header: list[str]) -> list[str]:
    """The header's columns that are neither a joint's, a position's, an orientation's, the weight nor metadata."""
    known = {f"q_{j}" for j in model.joint_names} | set("xyz") | set(QUATERNION) | set(ROTVEC) | {"weight"}
    known |= set(METADATA_COLUMNS)
    return [h for h in header if h not in known]


def _check_joint_columns(model: Model, header: list[str], frame: str | None, where: str) -> list[int]:
    """DataError for duplicate columns, q_ columns of no joint, or missing columns of joints on the
    chain to `frame`; the chain's body indices. `where`: "source:line" of the header."""
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise DataError(f"{where}: duplicate columns {dup}")
    joint_cols = [f"q_{j}" for j in model.joint_names]
    for h in header:
        if h.startswith("q_") and h not in joint_cols:
            raise DataError(f"{where}: column {h!r} names no joint of model {model.name!r}; "
                            + nearest_names(h, joint_cols)
                            + " (is this file for another robot?)")
    chain = chain_joints(model, frame)
    on_chain = [model.joint_names[i] for i in chain]
    missing = [f"q_{j}" for j in on_chain if f"q_{j}" not in header]
    if missing:
        unknown = _unknown_columns(model, header)
        found = f"; the file has unknown columns {unknown}" if unknown else ""
        target = f"frame {frame!r}" if frame else f"its last link (frame {default_frame(model)!r})"
        raise DataError(f"{where}: missing joint columns {missing} for model {model.name!r}: "
                        f"these joints move the target (the chain from the base to {target} is "
                        f"{', '.join(on_chain)}){found}")
    return chain


def _orientation_columns(model: Model, header: list[str], measure: str | None, where: str) -> str | None:
    """DataError for missing position columns, incomplete or doubled orientation columns, unknown
    columns, or pose data without orientations; how orientations are read: "quaternion", "rotvec"
    or None (positions only)."""
    unknown = _unknown_columns(model, header)
    found = f"; the file has unknown columns {unknown}" if unknown else ""
    miss_xyz = [c for c in "xyz" if c not in header]
    if miss_xyz:
        raise DataError(f"{where}: missing position columns {miss_xyz} (x, y, z in metres){found}")
    has_quat = [c for c in QUATERNION if c in header]
    has_rv = [c for c in ROTVEC if c in header]
    if has_quat and len(has_quat) < 4:
        raise DataError(f"{where}: orientation quaternion needs columns qx, qy, qz, qw; missing "
                        f"{[c for c in QUATERNION if c not in header]}")
    if has_rv and len(has_rv) < 3:
        raise DataError(f"{where}: rotation vector needs columns rx, ry, rz; missing "
                        f"{[c for c in ROTVEC if c not in header]}")
    if has_quat and has_rv:
        raise DataError(f"{where}: give the orientation either as qx, qy, qz, qw or as rx, ry, rz, not both")
    if unknown:
        raise DataError(f"{where}: unknown columns {unknown}; expected q_<joint> for joints "
                        f"{', '.join(model.joint_names)}, then x, y, z[, qx, qy, qz, qw | rx, ry, rz][, weight]")
    orient = "quaternion" if has_quat else "rotvec" if has_rv else None
    if measure == "pose" and orient is None:
        raise DataError(f"{where}: pose measurements need orientation columns qx, qy, qz, qw "
                        "(or rx, ry, rz); the file has positions only (use --measure position)")
    return None if measure == "position" else orient


def _read_rows(model: Model, header: list[str], body: list[list[str]], labels: tuple[str, ...], chain: list[int],
               orient: str | None) -> tuple[Array, Array, Array | None, Array]:
    """Joint values (N, nq; off-chain joints at the clipped neutral configuration, unused), positions
    (N, 3), raw orientation values (N, 4 or 3; None without) and weights (N,) of the rows."""
    col = {h: k for k, h in enumerate(header)}
    n = len(body)
    Q = np.tile(np.clip(model.neutral_configuration(), model.lower, model.upper), (n, 1))  # off-chain: unused
    P = np.empty((n, 3))
    rot = np.empty((n, 4 if orient == "quaternion" else 3)) if orient else None
    W = np.ones(n)
    for r, (row, label) in enumerate(zip(body, labels)):
        if len(row) != len(header):
            raise DataError(f"{label}: {len(row)} fields but the header has {len(header)} columns")
        for i in chain:
            c = f"q_{model.joint_names[i]}"
            Q[r, model.q_index[i]] = _num(row[col[c]], label, c)
        for j, c in enumerate("xyz"):
            P[r, j] = _num(row[col[c]], label, c)
        if orient:
            for j, c in enumerate(QUATERNION if orient == "quaternion" else ROTVEC):
                rot[r, j] = _num(row[col[c]], label, c)
        if "weight" in col:
            W[r] = _num(row[col["weight"]], label, "weight")
    return Q, P, rot, W


def _orientations(rot: Array, orient: str, labels: tuple[str, ...], quaternion: str) -> Array:
    """Rotation matrices (N, 3, 3) of the raw orientation values: unit quaternions in the order
    `quaternion` (orient "quaternion") or rotation vectors up to pi rad ("rotvec")."""
    bad = np.argwhere(~np.isfinite(rot))
    if len(bad):
        k, j = bad[0]
        c = (QUATERNION if orient == "quaternion" else ROTVEC)[j]
        raise DataError(f"{labels[k]}: {c} is {rot[k, j]} (not a finite number); remove or fix the row")
    if orient == "quaternion":
        norms = np.linalg.norm(rot, axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > 1e-3)
        if len(bad):
            k = int(bad[0])
            raise DataError(f"{labels[k]}: quaternion (qx, qy, qz, qw) has norm {norms[k]:.6g}, not 1 "
                            "(scalar-last unit quaternion expected)")
        unit = rot / norms[:, None]
        return quaternion_to_matrix(unit if quaternion == "xyzw" else np.roll(unit, -1, axis=1))
    if np.max(np.linalg.norm(rot, axis=1)) > np.pi + 1e-6:
        k = int(np.argmax(np.linalg.norm(rot, axis=1)))
        raise DataError(f"{labels[k]}: rotation vector (rx, ry, rz) is longer than pi rad; give it in "
                        "radians")
    return so3_exp(rot)


# ---------------------------------------------------------------------- residuals
def _inverse_left_jacobian(phi: Array) -> Array:
    """J_l^{-1}(phi) of SO(3), (N, 3) -> (N, 3, 3): d log(Exp(d) R) = J_l^{-1}(log R) d."""
    theta = np.linalg.norm(phi, axis=1)[:, None, None]
    K = skew(phi)
    small = theta < 1e-6
    t = np.where(small, 1.0, theta)
    c = np.where(small, 1.0 / 12.0, (1.0 / t**2) - (1.0 + np.cos(t)) / (2.0 * t * np.sin(t)))
    return np.eye(3) - 0.5 * K + c * (K @ K)


def residuals(m: Measurements, poses: Array, orientation_weight: float = 1.0, dx: Array | None = None,
              dphi: Array | None = None) -> Array | tuple[Array, Array]:
    """Weighted residuals (N, d) (d = 3 or 6) of predicted target poses (N, 4, 4), and with the
    pose derivatives dx, dphi (N, 3, n) their Jacobian (N, d, n)."""
    sw = np.sqrt(m.weight)[:, None]
    r = [poses[:, :3, 3] - m.position]
    J = [dx] if dx is not None else None
    if m.orientation is not None:
        phi = so3_log(poses[:, :3, :3] @ np.swapaxes(m.orientation, 1, 2))
        r.append(orientation_weight * phi)
        if dx is not None:
            J.append(orientation_weight * (_inverse_left_jacobian(phi) @ dphi))
    res = np.concatenate(r, axis=1) * sw
    if dx is None:
        return res
    return res, np.concatenate(J, axis=1) * sw[:, :, None]
