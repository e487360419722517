"""What real calibration data bring (issue 13, items 1-3): joint readings slightly past their URDF
limits, URDFs with mimic joints and non-physical inertias, and files that carry only the joints
moving the measured frame. The robot is tests/data/calibration/torso_arm.urdf: a prismatic torso
limited to [0, 0.35] m, a 4-joint arm, a head, wheels and a mimic gripper; the oracle is a
simulated true robot behind the measurement file."""

import argparse
import csv
import json
from pathlib import Path

import numpy as np
import pytest

from robodyn.calibration import calibrate, candidate_poses, measurements, perturbed_robot, read_measurements
from robodyn.calibration.cli import register
from robodyn.calibration.measurements import CalibrationWarning
from robodyn.calibration.workflow import load_robot
from robodyn.errors import DataError, RobodynError, URDFError
from robodyn.io.urdf import load_urdf

URDF = Path(__file__).parent / "data" / "calibration" / "torso_arm.urdf"
CHAIN = ("torso_lift_joint", "arm_joint1", "arm_joint2", "arm_joint3", "arm_joint4")
OFF_CHAIN = ("wheel_l_joint", "wheel_r_joint", "head_pan_joint", "finger_l_joint")
FRAME = "arm_link4"
NOISE = 5e-5


def run(argv) -> int:
    parser = argparse.ArgumentParser(prog="robodyn")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except RobodynError as e:
        print(f"robodyn {args.command}: error: {e}")
        return 2


@pytest.fixture(scope="module")
def robot():
    model = load_urdf(URDF, mimic="fixed", check_inertia=False)
    sim = perturbed_robot(model, 0, frame=FRAME, tool=(0.05, 0.03, 0.1))
    Q = candidate_poses(model, 45, 1, singularity_margin=None)
    Q[:12, model.joint_names.index("torso_lift_joint")] = 0.35  # at the upper limit, as a lifted torso reads
    return model, sim, Q


def write_chain_csv(path, model, sim, Q, overshoot=0.0, columns=CHAIN):
    """A measurement file with q_ columns for `columns` only; the torso readings at its upper limit
    exceed it by `overshoot` m (the true torso stays at the limit)."""
    m = sim.measure(Q, "position", NOISE, seed=2)
    j = model.joint_names.index("torso_lift_joint")
    read = Q.copy()
    read[read[:, j] >= 0.35, j] += overshoot
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([f"q_{c}" for c in columns] + ["x", "y", "z"])
        for k in range(len(Q)):
            w.writerow([repr(float(read[k, model.joint_names.index(c)])) for c in columns]
                      + [repr(float(v)) for v in m.position[k]])
    return path


def test_readings_slightly_beyond_a_limit_are_accepted_with_a_warning(robot):
    model, sim, Q = robot
    m = sim.measure(Q, "position", NOISE, seed=2)
    q = m.q.copy()
    j = model.joint_names.index("torso_lift_joint")
    q[:12, j] = 0.350181  # 0.181 mm beyond the limit 0.35 m
    with pytest.warns(CalibrationWarning, match=r"12 reading\(s\) of q_torso_lift_joint lie beyond the joint limits "
                                                r"\[0, 0.35\] of 'torso_lift_joint' by up to 0.181 mm"):
        data = measurements(model, q, m.position, frame=FRAME)
    assert len(data.notes) == 1
    result = calibrate(model, data, frame=FRAME)
    assert any("0.181 mm" in n for n in result.notes) and "0.181 mm" in result.summary()
    # a gross violation (millimetres given as metres) is refused, naming the row, the amount and the option
    q[3, j] = 350.0
    with pytest.raises(DataError, match=r"measurement 3: q_torso_lift_joint = 350 is outside the joint limits .*"
                                        r"limit tolerance 0.005 m .*--limit-tolerance"):
        measurements(model, q, m.position, frame=FRAME)
    # the tolerance is an option: 0 refuses the 0.181 mm, 1 mm accepts 0.9 mm
    q[3, j] = 0.350181
    with pytest.raises(DataError, match="up to 0.181 mm beyond"):
        measurements(model, q, m.position, frame=FRAME, limit_tolerance=0.0)
    q[3, j] = 0.3509
    with pytest.warns(CalibrationWarning, match="by up to 0.9 mm"):
        measurements(model, q, m.position, frame=FRAME, limit_tolerance=1e-3)
    with pytest.raises(DataError, match="0.9 mm beyond"):
        calibrate(model, measurements(model, q, m.position, frame=FRAME, check=False), frame=FRAME,
                  limit_tolerance=1e-4)


def test_only_the_chain_to_the_measured_frame_needs_columns(robot, tmp_path):
    model, sim, Q = robot
    path = write_chain_csv(tmp_path / "m.csv", model, sim, Q)
    data = read_measurements(model, path, frame=FRAME)
    assert data.ignored_joints == OFF_CHAIN
    result = calibrate(model, data)
    assert set(result.ignored_joints) == set(OFF_CHAIN)
    assert all(n.split(".")[0] in CHAIN + ("base", "tool") for n in result.error_model.names)
    Qh = candidate_poses(model, 200, 5, singularity_margin=None)
    err = np.linalg.norm(result.kinematics().positions(Qh) - sim.truth.positions(Qh), axis=1)
    assert np.sqrt(np.mean(err**2)) < NOISE
    # a file lacking a joint on the chain is refused, naming it
    with pytest.raises(DataError, match=r"missing joint columns \['q_arm_joint2'\] .*move the target.*"
                                        r"frame 'arm_link4'"):
        read_measurements(model, write_chain_csv(tmp_path / "b.csv", model, sim, Q,
                                          columns=tuple(c for c in CHAIN if c != "arm_joint2")), frame=FRAME)


def test_calibration_loads_mimic_joints_and_never_checks_inertias():
    with pytest.raises(URDFError, match="mimic"):
        load_urdf(URDF, check_inertia=False)
    with pytest.raises(URDFError, match="non-physical"):
        load_urdf(URDF, mimic="fixed")
    independent = load_robot(str(URDF))  # default mimic="independent": the right finger is a joint
    fixed = load_robot(str(URDF), "fixed")
    assert "finger_r_joint" in independent.joint_names and "finger_r_joint" not in fixed.joint_names


@pytest.mark.parametrize("mimic", ["independent", "fixed"])
def test_cli_calibrates_the_raw_file(robot, tmp_path, capsys, mimic):
    """The issue's case: torso readings 0.181 mm past the limit, mimic joints, a head with a bad
    inertia, and a file with the torso and arm columns only."""
    model, sim, Q = robot
    path = write_chain_csv(tmp_path / "raw.csv", model, sim, Q, overshoot=1.81e-4)
    out = tmp_path / "out"
    with pytest.warns(CalibrationWarning, match="0.181 mm"):
        assert run(["calibrate", str(URDF), str(path), "--frame", FRAME, "--mimic", mimic, "-o", str(out),
                    "--tool", "0.05", "0.03", "0.1"]) == 0
    text = capsys.readouterr().out
    assert "ignored" in text and "head_pan_joint" in text and "wheel_l_joint" in text and "0.181 mm" in text
    info = json.loads((out / "calibration.json").read_text())
    assert "head_pan_joint" in info["ignored_joints"] and info["notes"]
    report = (out / "report.md").read_text()
    assert "head_pan_joint" in report and "0.181 mm" in report
    assert run(["calibrate", str(URDF), str(path), "--frame", FRAME, "--mimic", "error", "-o", str(out)]) == 2
    assert "mimic" in capsys.readouterr().out
    assert run(["calibrate", str(URDF), str(path), "--frame", FRAME, "--limit-tolerance", "1e-4",
                "-o", str(out)]) == 2
    assert "0.181 mm beyond" in capsys.readouterr().out
