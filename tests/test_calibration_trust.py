"""Calibration data that cannot be right are refused before anything is written, tiny orientation
noise is not mistaken for outliers, and the output folder is written as a unit."""

from dataclasses import replace

import numpy as np
import pytest

import robodyn
from robodyn.calibration import calibrate, perturbed_robot, read_measurements, select_poses
from robodyn.calibration.plausibility import CalibrationDataError
from robodyn.calibration.workflow import calibrate_files
from robodyn.identification.output import OutputError
from robodyn.model.spatial import matrix_to_quaternion

TOOL = [0.05, 0.03, 0.1]
PANDA = robodyn.load("panda")
pytestmark = pytest.mark.filterwarnings("ignore::robodyn.calibration.CalibrationWarning")


@pytest.fixture(scope="module")
def sim():
    return perturbed_robot(PANDA, 1, tool=TOOL)


@pytest.fixture(scope="module")
def poses():
    return select_poses(PANDA, 50, measure="pose", tool_reference=TOOL, n_candidates=300, seed=1).q


@pytest.fixture(scope="module")
def data(sim, poses):
    return sim.measure(poses, "pose", seed=2)


def test_swapped_position_columns_are_named(data, tmp_path):
    swapped = replace(data, position=data.position[:, [1, 0, 2]]).positions_only()
    with pytest.raises(CalibrationDataError, match=r"mirror image .* two of the x, y, z columns are swapped"):
        calibrate(PANDA, swapped)
    swapped.to_csv(tmp_path / "m.csv")
    with pytest.raises(CalibrationDataError):
        calibrate_files("panda", tmp_path / "m.csv", tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_quaternion_in_wxyz_order(data, sim, poses, tmp_path):
    lines = data.csv_text().splitlines()
    q = matrix_to_quaternion(data.orientation)
    rows = [",".join(line.split(",")[:10] + [repr(float(v)) for v in np.roll(qk, 1)])  # w, x, y, z under qx..qw
            for line, qk in zip(lines[1:], q)]
    path = tmp_path / "wxyz.csv"
    path.write_text("\n".join([lines[0]] + rows) + "\n")
    with pytest.raises(CalibrationDataError, match=r"quaternion='wxyz' \(on the command line --quaternion wxyz\)"):
        calibrate(PANDA, read_measurements(PANDA, path))
    fixed = read_measurements(PANDA, path, quaternion="wxyz")
    assert np.abs(fixed.orientation - data.orientation).max() < 1e-9
    import argparse

    from robodyn.calibration.cli import register

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["calibrate", "panda", str(path), "--quaternion", "wxyz", "-o", str(tmp_path / "o")])
    assert args.quaternion == "wxyz" and args.func(args) == 0
    assert (tmp_path / "o" / "model.urdf").is_file()


def test_half_the_rows_off_by_50_mm(data):
    moved = data.position.copy()
    moved[::2] += [0.05, 0.0, 0.0]
    with pytest.raises(CalibrationDataError, match=r"misses them by \d+(\.\d+)? mm RMS .*set-up moved"):
        calibrate(PANDA, replace(data, position=moved).positions_only())


@pytest.mark.parametrize("distinct", [1, 5])
def test_too_few_distinct_poses(data, distinct):
    rng = np.random.default_rng(5)
    idx = np.repeat(np.arange(distinct), 50 // distinct)
    m = replace(data, q=data.q[idx], position=data.position[idx] + 1e-5 * rng.normal(size=(len(idx), 3)),
                orientation=data.orientation[idx], weight=data.weight[idx], labels=tuple(data.labels[k] for k in idx))
    with pytest.raises(CalibrationDataError, match=rf"only {distinct} distinct pose.*measure at least \d+ distinct"):
        calibrate(PANDA, m)


def test_worse_than_nominal_on_held_out_is_not_written(data, tmp_path):
    train = data.positions_only()
    train.to_csv(tmp_path / "train.csv")
    result = calibrate(PANDA, train)
    held = replace(train, position=result.nominal_kinematics().poses(train.q)[:, :3, 3])  # the nominal robot exactly
    held.to_csv(tmp_path / "held.csv")
    with pytest.raises(CalibrationDataError, match=r"worse than the nominal one .*nothing written"):
        calibrate_files("panda", tmp_path / "train.csv", tmp_path / "out", validation_csv=tmp_path / "held.csv")
    assert not (tmp_path / "out").exists()
    run = calibrate_files("panda", tmp_path / "train.csv", tmp_path / "out", validation_csv=tmp_path / "held.csv",
                          accept_worse=True)
    assert "WARNING: on " in (tmp_path / "out" / "report.md").read_text() and run.files


@pytest.mark.parametrize("noise", [1e-6, 1e-7])
def test_tiny_orientation_noise_is_not_outliers(sim, poses, noise):
    m = sim.measure(poses, "pose", orientation_noise=noise, seed=3)
    result = calibrate(PANDA, m)
    assert len(result.outliers) == 0
    assert result.residual_stats()["after"]["rms_position_m"] < 1.5e-4


def test_calibrate_output_folder_is_one_unit(data, tmp_path, monkeypatch):
    m = data.positions_only()
    m.to_csv(tmp_path / "m.csv")
    out = tmp_path / "out"
    calibrate_files("panda", tmp_path / "m.csv", out, holdout=0.2)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert "validation.png" in before
    from robodyn.calibration import report

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "report_markdown", interrupted)
    with pytest.raises(KeyboardInterrupt):
        calibrate_files("panda", tmp_path / "m.csv", out)
    monkeypatch.undo()
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    calibrate_files("panda", tmp_path / "m.csv", out)  # no held-out data this time
    assert not (out / "validation.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv", "out"]
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="cannot write the output folder"):
        calibrate_files("panda", tmp_path / "m.csv", tmp_path / "file" / "out")
