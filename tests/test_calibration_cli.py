"""`robodyn calibration-poses` and `robodyn calibrate` end to end, on a parser of their own, and
the calibration demo. The oracle is the simulated true robot behind the measurement file."""

import argparse
import json

import numpy as np

import robodyn
from robodyn.calibration import candidate_poses, perturbed_robot, read_poses
from robodyn.calibration.cli import register
from robodyn.calibration.demo import run_calibration_demo
from robodyn.errors import RobodynError

TOOL = [0.05, 0.03, 0.1]


def run(argv) -> int:
    """What robodyn's main does with a subcommand: parse, call, map library errors to exit code 2."""
    parser = argparse.ArgumentParser(prog="robodyn")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except RobodynError as e:
        print(f"robodyn {args.command}: error: {e}")
        return 2


def tracker_base():
    from robodyn.model.spatial import rot_z, transform

    return transform(rot_z(np.radians(-35.0)), (1.8, 0.6, -0.3))


def check_against_truth(out, sim, measure, robot):
    info = json.loads((out / "calibration.json").read_text())
    for key in ("base", "tool", "parameters", "unidentifiable", "frame", "residuals", "convergence"):
        assert key in info
    base, tool = np.array(info["base"]), np.array(info["tool"])
    assert base.shape == tool.shape == (4, 4)
    if measure == "position":
        assert np.array_equal(tool[:3, :3], np.eye(3))  # translation only for position data
    assert all({"name", "value", "std", "unit"} <= set(p) for p in info["parameters"])
    assert all(np.isfinite(p["std"]) and p["std"] > 0 for p in info["parameters"])
    assert all(r["reason"] for r in info["unidentifiable"])
    model = robodyn.load(str(out / "model.urdf"), check_inertia=False)  # any URDF reader's view
    nominal = robodyn.load(robot)
    assert model.joint_names == nominal.joint_names
    Q = candidate_poses(nominal, 500, 77, singularity_margin=None)
    pred = base @ robodyn.frame_pose(model, Q, info["frame"]) @ tool
    true = sim.truth.poses(Q)
    err = np.linalg.norm(pred[:, :3, 3] - true[:, :3, 3], axis=1)
    assert np.sqrt(np.mean(err**2)) < 5e-5
    return info


def test_plan_measure_calibrate_position(tmp_path, capsys):
    poses = tmp_path / "poses.csv"
    assert run(["calibration-poses", "panda", "-n", "50", "-o", str(poses), "--tool", *map(str, TOOL),
                "--candidates", "500"]) == 0
    out = capsys.readouterr().out
    assert "selected 50 of 500 candidate poses" in out and "random" in out
    model = robodyn.load("panda")
    q = read_poses(model, poses)
    assert q.shape == (50, 7) and np.all(q >= model.lower) and np.all(q <= model.upper)
    sim = perturbed_robot(model, 3, base=tracker_base(), tool=TOOL)
    sim.measure(q, "position", seed=4).to_csv(tmp_path / "measurements.csv")
    out_dir = tmp_path / "out"
    assert run(["calibrate", "panda", str(tmp_path / "measurements.csv"), "--measure", "position",
                "-o", str(out_dir)]) == 0
    text = capsys.readouterr().out
    assert "kinematic calibration of 'panda'" in text and "panda_joint1.offset" in text
    info = check_against_truth(out_dir, sim, "position", "panda")
    assert "panda_joint1.offset" in {r["name"] for r in info["unidentifiable"]}
    assert (out_dir / "residuals.png").stat().st_size > 1000


def test_calibrate_pose_data_with_validation_file(tmp_path, capsys):
    model = robodyn.load("puma560")
    poses = tmp_path / "poses.csv"
    assert run(["calibration-poses", "puma560", "-n", "50", "-o", str(poses), "--measure", "pose", "--tool",
                *map(str, TOOL), "--candidates", "500", "--criterion", "noise-amplification"]) == 0
    sim = perturbed_robot(model, 5, tool=TOOL)
    sim.measure(read_poses(model, poses), "pose", seed=6).to_csv(tmp_path / "m.csv")
    sim.measure(candidate_poses(model, 20, 7), "pose", seed=8).to_csv(tmp_path / "check.csv", rotation="rotvec")
    out_dir = tmp_path / "out"
    assert run(["calibrate", "puma560", str(tmp_path / "m.csv"), "--measure", "pose", "-o", str(out_dir),
                "--validation", str(tmp_path / "check.csv")]) == 0
    text = capsys.readouterr().out
    assert "errors on 20 held-out measurements" in text and "joint2.beta" in text
    info = check_against_truth(out_dir, sim, "pose", "puma560")
    assert info["error_model"] == "dh" and info["dh_convention"] == "standard"
    R = np.array(info["tool"])[:3, :3]
    assert np.abs(R - sim.truth.tool[:3, :3]).max() < 1e-3  # the target frame's orientation is found
    v = info["validation"]
    assert v["after"]["rms_position_m"] < 0.1 * v["before"]["rms_position_m"]
    assert (out_dir / "validation.png").exists()


def test_bad_files_are_clean_errors(tmp_path, capsys):
    model = robodyn.load("ur5")
    sim = perturbed_robot(model, 1, tool=TOOL)
    m = sim.measure(candidate_poses(model, 40, 2), "position", seed=3)
    from dataclasses import replace

    replace(m, position=1000 * m.position).to_csv(tmp_path / "mm.csv")
    assert run(["calibrate", "ur5", str(tmp_path / "mm.csv"), "-o", str(tmp_path / "o")]) == 2
    assert "look like millimetres" in capsys.readouterr().out
    assert run(["calibrate", "panda", str(tmp_path / "mm.csv"), "-o", str(tmp_path / "o")]) == 2
    assert "names no joint of model 'panda'" in capsys.readouterr().out
    assert run(["calibrate", "ur5", str(tmp_path / "mm.csv"), "--measure", "pose", "-o", str(tmp_path / "o")]) == 2
    assert "orientation columns" in capsys.readouterr().out
    assert not (tmp_path / "o").exists()


def test_calibration_demo(tmp_path):
    text = run_calibration_demo(str(tmp_path))
    for word in ("selected 50 of 1000", "kinematic calibration of 'panda'", "500 held-out poses",
                 "model.urdf read back"):
        assert word in text
    for name in ("model.urdf", "calibration.json", "residuals.png", "validation.png"):
        assert (tmp_path / name).exists()
    after = json.loads((tmp_path / "calibration.json").read_text())["validation"]["after"]["rms_position_m"]
    assert after < 5e-5
