"""Kinematic calibration: choose poses, measure a target, fit the joint errors, check on new poses.

    python examples/calibration.py [out_dir]

A simulated "true" Panda with hidden errors (joint placements up to 1 mm and 0.1 deg, encoder
offsets up to 0.2 deg, an unknown base pose and tool point) stands in for the real one; a tracker
measures the position of a target on the flange with 50 um noise. 40 poses are chosen from 500
random candidates for observability, calibrated with a robust loss and cross-validated model
selection, then validated on 40 random poses the fit never saw, and against the true robot.
Saves calibration.png: position errors before and after.
"""

from __future__ import annotations

import numpy as np
from _common import output_dir, plt, save

import robodyn
from robodyn.calibration import calibrate, compare_to_truth, perturbed_robot, select_poses, validate

TARGET = (0.05, 0.03, 0.1)  # m, on the flange, off the last joint axis


def main() -> None:
    out = output_dir(__doc__)
    panda = robodyn.load("panda")
    robot = perturbed_robot(panda, seed=3, tool=TARGET)
    plan = select_poses(panda, 40, measure="position", tool_reference=TARGET, n_candidates=500, seed=1)
    print(plan.summary().splitlines()[0])
    measured = robot.measure(plan.q, position_noise=5e-5, seed=2)
    result = calibrate(panda, measured)
    print(result.summary().splitlines()[0])
    held = robot.measure(panda.random_configuration(40, seed=4), position_noise=5e-5, seed=5)
    report = validate(result, held)
    print(report.summary())
    truth = compare_to_truth(result, robot.truth, panda.random_configuration(200, seed=6))
    print(truth.summary())

    fig, ax = plt.subplots(figsize=(5.5, 3.2))
    bins = np.linspace(0.0, 1e3 * report.before.position.max(), 30)
    ax.hist(1e3 * report.before.position, bins=bins, alpha=0.6, label="nominal (registered)")
    ax.hist(1e3 * report.after.position, bins=bins, alpha=0.8, label="calibrated")
    ax.set(xlabel="position error on held-out poses (mm)", ylabel="poses", title="Panda calibration, 40 poses")
    ax.legend()
    save(fig, out, "calibration.png")


if __name__ == "__main__":
    main()
