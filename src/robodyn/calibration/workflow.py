"""File-to-file calibration workflows (what the `robodyn calibration-poses` and `robodyn calibrate`
commands run): plan poses into a CSV; calibrate from a measurement CSV into an output folder."""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..identification.output import check_output
from ..model.model import Model
from .measurements import LIMIT_TOLERANCE, CalibrationWarning, Measurements, read_measurements
from .plausibility import CalibrationDataError
from .poses import PoseSelection, select_poses
from .report import CalibrationReport, validate
from .solver import CalibrationResult, calibrate

Array = np.ndarray


def load_robot(robot: str | Model, mimic: str = "independent") -> Model:
    """A built-in robot by name or a URDF path. Inertias are never checked (calibration needs
    kinematics only). mimic: how the URDF's mimic joints load, "independent" (default: joints
    of their own; off the measured chain they are ignored, on it they need readings), "fixed"
    (locked at zero) or "error"."""
    from ..robots import BUILTIN, load

    if isinstance(robot, Model):
        return robot
    key = str(robot)
    if key in BUILTIN or (key.startswith("chain") and key[5:].isdigit()):
        return load(key)
    return load(key, check_inertia=False, mimic=mimic)


def plan_poses(robot: str | Model, n: int, out_csv: str | os.PathLike | None = None, *, mimic: str = "independent",
               **options) -> PoseSelection:
    """Select n calibration poses (options as :func:`select_poses`) and write them to out_csv."""
    selection = select_poses(load_robot(robot, mimic), n, **options)
    if out_csv is not None:
        selection.to_csv(out_csv)
    return selection


@dataclass(frozen=True)
class CalibrationRun:
    """What :func:`calibrate_files` produced: the result, the held-out report and the files written."""

    result: CalibrationResult
    validation: CalibrationReport | None
    files: tuple[Path, ...]

    def summary(self) -> str:
        out = [self.result.summary()]
        if self.validation is not None:
            out.append(self.validation.summary())
        out.append("wrote " + ", ".join(str(f) for f in self.files))
        return "\n".join(out)


def calibrate_files(robot: str | Model, measurements_csv: str | os.PathLike, out_dir: str | os.PathLike, *,
                    measure: str | None = None,
                    frame: str | None = None, holdout: float = 0.0, validation_csv: str | os.PathLike | None = None,
                    seed: int = 0,
                    mimic: str = "independent", limit_tolerance: float = LIMIT_TOLERANCE,
                    quaternion: str = "xyzw", accept_worse: bool = False, **options) -> CalibrationRun:
    """Calibrate `robot` from a measurement CSV and write the outputs to out_dir as one unit.

    measure: "position", "pose" or None (pose when the file has orientation columns). holdout:
    fraction of the measurements held out (random, seeded) to report errors before/after;
    validation_csv: a separate file of held-out measurements. mimic: see :func:`load_robot`.
    limit_tolerance (rad or m): joint readings this far beyond a limit are accepted with a
    warning. quaternion: "xyzw" or "wxyz", the order of the values in the qx..qw columns.
    Other options go to :func:`calibrate` (model selection uses the calibration measurements
    only, never the held-out ones). out_dir is checked before the fit; nothing is written when
    the calibrated robot is worse than the nominal one on the held-out measurements
    (CalibrationDataError), unless accept_worse (then a warning, also in report.md).
    """
    check_output(out_dir)  # before the fit
    model = load_robot(robot, mimic)
    read = dict(limit_tolerance=limit_tolerance, quaternion=quaternion)
    data: Measurements = read_measurements(model, measurements_csv, measure, frame, **read)
    held = None
    if validation_csv is not None:
        held = read_measurements(model, validation_csv, data.kind, frame, **read)
    elif holdout:
        data, held = data.split(holdout, seed)
    result = calibrate(model, data, frame=frame, **options)
    report = None
    if held is not None:
        report = validate(result, held if held.kind == result.measure else held.positions_only())
        worse = worse_than_nominal(report)
        if worse is not None:
            if not accept_worse:
                raise CalibrationDataError(worse + "; nothing written (accept_worse=True / --accept-worse writes it)")
            warnings.warn(worse, CalibrationWarning, stacklevel=2)
            result = replace(result, notes=result.notes + (f"WARNING: {worse}",))
    files = result.write(out_dir, report)
    return CalibrationRun(result, report, tuple(files))


def worse_than_nominal(report: CalibrationReport) -> str | None:
    """A message when the calibrated robot is worse than the registered nominal one on held-out data."""
    before, after = report.before.rms_position, report.after.rms_position
    if after <= before:
        return None
    return (f"on {report.label} the calibrated robot is worse than the nominal one ({1e3 * after:.4g} mm RMS against "
            f"{1e3 * before:.4g} mm): the calibration data do not support this error model. Measure more, "
            "better spread poses (robodyn calibration-poses), keep fewer parameters (--selection cv-1se or bic, "
            "--fix), or check the held-out data")
