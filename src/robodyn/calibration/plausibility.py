"""Checks that calibration data can be right, made before anything is fitted or written.

- distinct poses: repeated joint readings add no information; fewer distinct poses than the
  identifiable parameters need is refused (`check_distinct_poses`);
- the registered nominal robot must explain the data to within `max_nominal_error` (m; angles
  within `MAX_NOMINAL_ANGLE` rad): a real robot is within a few millimetres of its nominal
  model once base and tool are registered. Beyond that the data are refused, and the message
  names the likely fix: x, y, z columns swapped (positions mirrored), a quaternion
  in w, x, y, z order (`quaternion="wxyz"`, ``--quaternion wxyz``), or a set-up that moved
  (a large share of the measurements off by a constant offset).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from ..errors import DataError
from ..model.spatial import matrix_to_quaternion, quaternion_to_matrix
from .error_models import ErrorModel
from .measurements import Measurements
from .report import pose_errors

if TYPE_CHECKING:
    from robodyn.calibration.report import PoseErrors

Array = np.ndarray

MAX_NOMINAL_ERROR = 0.02  # m: RMS position error of the registered nominal robot beyond which data are refused
MAX_NOMINAL_ANGLE = 0.05  # rad: the same for the orientation error of pose data
POSE_TOLERANCE = 1e-4  # rad or m: joint readings closer than this in every joint are the same pose


class CalibrationDataError(DataError):
    """The calibration data cannot be right for this robot (names what looks wrong and the fix)."""


def distinct_poses(q: Array, columns: list[int], tol: float = POSE_TOLERANCE) -> int:
    """Number of distinct joint configurations among the rows of q (N, nq), over `columns`."""
    keys = np.round(np.asarray(q)[:, columns] / tol).astype(np.int64)
    return len(np.unique(keys, axis=0))


def check_distinct_poses(m: Measurements, columns: list[int], parameters: int, d: int) -> None:
    """Raise CalibrationDataError when the distinct poses give no more equations (d each) than
    there are identifiable `parameters`."""
    k = distinct_poses(m.q, columns)
    if k * d > parameters:
        return
    need = parameters // d + 1
    repeated = f" ({len(m) - k} of {len(m)} measurements repeat an earlier pose)" if k < len(m) else ""
    raise CalibrationDataError(
        f"only {k} distinct pose{'s' if k != 1 else ''}{repeated} in {m.source or 'the measurements'}: {k * d} equations for {parameters} "
        f"identifiable parameters; measure at least {need} distinct poses (better {3 * need}, e.g. from robodyn "
        "calibration-poses), or fix parameters (--fix)")


def _registered_errors(em: ErrorModel, m: Measurements):
    from .solver import initial_registration

    B, T = initial_registration(em, m)
    return pose_errors(em.with_reference(B, T).predict(np.zeros(em.n), m.q), m)


def _rms(x: Array) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def _mirrored(em: ErrorModel, m: Measurements, rms: float) -> bool:
    """Whether the positions mirrored (one axis negated) fit the nominal robot far better: two x, y,
    z columns swapped or one sign flipped (a base rotation absorbs the rest of any reordering)."""
    trial = _rms(_registered_errors(em, replace(m.positions_only(), position=m.position * [-1.0, 1.0, 1.0])).position)
    return trial < 0.25 * rms and trial < MAX_NOMINAL_ERROR


def alternative_quaternion(R: Array, shift: int) -> Array:
    """Rotations (N, 3, 3) from the same four numbers read in another order: the quaternion
    (x, y, z, w) of R rolled by `shift` (-1: the file was w, x, y, z read as x, y, z, w; +1: the reverse)."""
    return quaternion_to_matrix(np.roll(matrix_to_quaternion(R), shift, axis=-1))


def _better_quaternion(em: ErrorModel, m: Measurements, angle: float) -> str | None:
    """The quaternion order ("wxyz" or "xyzw") under which the orientations fit far better, if any."""
    current = m.quaternion or "xyzw"
    shift, other = (-1, "wxyz") if current == "xyzw" else (1, "xyzw")
    alt = replace(m, orientation=alternative_quaternion(m.orientation, shift))
    trial = _rms(_registered_errors(em, alt).orientation)
    return other if trial < 0.25 * angle and trial < MAX_NOMINAL_ANGLE else None


def check_nominal_fit(em: ErrorModel, m: Measurements, before: PoseErrors,
                      max_nominal_error: float = MAX_NOMINAL_ERROR) -> None:
    """Raise CalibrationDataError when the registered nominal robot misses the data by more than
    `max_nominal_error` (m, RMS) or MAX_NOMINAL_ANGLE (rad, RMS); `before` are its PoseErrors."""
    rms = _rms(before.position)
    angle = _rms(before.orientation) if before.orientation is not None else 0.0
    where = m.source or "the measurements"
    if m.orientation is not None and angle > MAX_NOMINAL_ANGLE:
        better = _better_quaternion(em, m, angle)
        if better is not None:
            raise CalibrationDataError(
                f"{where}: the registered nominal robot misses the measured orientations by {1e3 * angle:.4g} mrad "
                f"RMS, but reading the quaternions in {', '.join(better)} order "
                f"fits them: give quaternion={better!r} (on the command line --quaternion {better})")
    if rms <= max_nominal_error and angle <= MAX_NOMINAL_ANGLE:
        return
    what = (f"{1e3 * rms:.4g} mm RMS in position" if rms > max_nominal_error
            else f"{1e3 * angle:.4g} mrad RMS in orientation")
    if rms > max_nominal_error and _mirrored(em, m, rms):
        hint = ("the measured positions are a mirror image of the robot's motion (a left-handed frame): two of the "
                "x, y, z columns are swapped or one has the wrong sign; put them in x, y, z order with their signs")
    else:
        off = before.position > 3 * np.median(before.position)
        hint = ("wrong units, joint columns in the wrong order, the wrong robot or --frame, or the set-up moved "
                "during the measurements")
        if 0.1 < off.mean() < 0.9:
            hint = (f"{int(off.sum())} of {len(m)} measurements are off far more than the others (the device or "
                    "the robot moved between them?); " + hint)
    raise CalibrationDataError(
        f"{where}: the nominal robot, with base and tool registered to the data, misses them by {what}; a real "
        f"robot is within a few mm of its model. Likely: {hint}. If the robot really is this far off, raise "
        f"max_nominal_error (--max-nominal-error, now {max_nominal_error:g} m)")
