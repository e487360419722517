"""Kinematic calibration: from measured target positions or poses to a robot accurate to the noise.

    import robodyn
    from robodyn import calibration as cal

    model = robodyn.load("panda")
    plan = cal.select_poses(model, 50, measure="position", tool_reference=[0.05, 0.03, 0.1])
    plan.to_csv("poses.csv")                      # run these on the robot, measure the target
    data = cal.read_measurements(model, "measurements.csv", measure="position")
    result = cal.calibrate(model, data)           # robust (cauchy) by default
    print(result.summary())
    result.write("out")                           # out/model.urdf, out/calibration.json, residuals.png

Modules: error_models (parameters -> corrected robot), measurements (CSV, checks, residuals),
identifiability (what the data can identify and why not), selection (how many parameters the
data support, by cross-validation on the calibration data), solver (least squares, results),
poses (pose selection by observability), report (errors before/after, plots), simulation
(a perturbed "true" robot and its noisy measurements), cli and demo.
"""

from .error_models import ErrorModel, Kinematics, Parameter, default_frame, dh_structure, error_model
from .identifiability import Identifiability, Removed, analyse, identification_jacobian
from .measurements import (
    LIMIT_TOLERANCE,
    CalibrationWarning,
    Measurements,
    check_measurements,
    check_units,
    measurements,
    parse_measurements,
    read_measurements,
)
from .poses import CRITERIA, PoseSelection, candidate_poses, observability_index, read_poses, select_poses
from .report import CalibrationReport, PoseErrors, compare_to_truth, pose_errors, validate, write_error_plot
from .selection import RULES, Candidate, ModelSelection
from .simulation import SimulatedRobot, add_outliers, perturbed_robot
from .solver import LOSSES, CalibrationResult, calibrate, initial_registration, kabsch

__all__ = [
    "CRITERIA", "LIMIT_TOLERANCE", "LOSSES", "RULES", "CalibrationReport", "CalibrationResult", "CalibrationWarning",
    "Candidate", "ModelSelection", "ErrorModel", "Identifiability", "Kinematics",
    "Measurements", "Parameter", "PoseErrors", "PoseSelection", "Removed", "SimulatedRobot", "add_outliers", "analyse",
    "calibrate", "candidate_poses", "check_measurements", "check_units", "compare_to_truth", "default_frame",
    "dh_structure", "error_model", "identification_jacobian", "initial_registration", "kabsch", "measurements",
    "observability_index", "parse_measurements", "perturbed_robot", "pose_errors", "read_measurements", "read_poses",
    "select_poses", "validate", "write_error_plot",
]
