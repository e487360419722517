"""The calibration part of `robodyn demo`: calibrate a simulated, perturbed Panda from 50 poses."""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..robots import load
from .poses import candidate_poses, select_poses
from .report import compare_to_truth
from .simulation import perturbed_robot
from .solver import calibrate


def run_calibration_demo(out_dir: str = "out/demo/calibration", seed: int = 2024) -> str:
    """Simulate a Panda with hidden errors (lengths +-1 mm, angles +-0.1 deg, offsets +-0.2 deg,
    base and tool off by mm), measure a target at 50 selected poses with a 0.05 mm laser tracker,
    calibrate, and compare with the true robot on 500 held-out poses. Writes model.urdf,
    calibration.json and plots to out_dir; returns the printable text."""
    model = load("panda")
    tool = np.array([0.05, 0.03, 0.1])  # nominal target (a tracker ball) on panda_link7, off the last axis
    sim = perturbed_robot(model, seed, tool=tool)
    out = []
    plan = select_poses(model, 50, measure="position", tool_reference=tool, n_candidates=1000, seed=seed)
    out.append(plan.summary())
    data = sim.measure(plan.q, "position", position_noise=5e-5, seed=seed + 1)
    result = calibrate(model, data)
    out.append(result.summary())
    held_out = candidate_poses(model, 500, seed + 2, singularity_margin=None)
    report = compare_to_truth(result, sim.truth, held_out)
    out.append(report.summary())
    files = result.write(Path(out_dir), report)
    files.append(_view(result, Path(out_dir) / "calibration.html"))
    reread = load(str(Path(out_dir) / "model.urdf"))
    urdf_err = _urdf_error(reread, result, sim, held_out)
    out.append(f"model.urdf read back: RMS position error against the true robot {1e3 * urdf_err:.4f} mm "
               "(the calibrated kinematics survive the URDF)")
    out.append("wrote " + ", ".join(str(f) for f in files))
    return "\n\n".join(out)


def _view(result, path: Path) -> Path:
    """The 3-D view of the measured points against the nominal and calibrated predictions."""
    from ..viewer import ViewerWarning, calibration_view

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ViewerWarning)  # the built-in Panda ships no meshes: capsules
        return calibration_view(result, path)


def _urdf_error(reread, result, sim, Q) -> float:
    """RMS target position error (m) of the re-read URDF with the calibrated set-up, against the true robot."""
    P = replace(result.kinematics(), model=reread).positions(Q)
    return float(np.sqrt(np.mean(np.sum((P - sim.truth.positions(Q)) ** 2, axis=1))))
