"""Measurement files and bad input: each error names the problem and where it is."""

import numpy as np
import pytest

import robodyn
from robodyn.calibration import calibrate, measurements, perturbed_robot, read_measurements, select_poses
from robodyn.errors import DataError

TOOL = [0.05, 0.03, 0.1]


@pytest.fixture(scope="module")
def panda():
    return robodyn.load("panda")


@pytest.fixture(scope="module")
def data(panda):
    sim = perturbed_robot(panda, 1, tool=TOOL)
    q = select_poses(panda, 30, measure="pose", tool_reference=TOOL, n_candidates=200, seed=1).q
    return sim.measure(q, "pose", seed=2)


def csv_of(m, path, rotation="quaternion"):
    m.to_csv(path, rotation)
    return path


@pytest.mark.parametrize("rotation", ["quaternion", "rotvec"])
def test_csv_round_trip(panda, data, tmp_path, rotation):
    path = csv_of(data, tmp_path / "m.csv", rotation)
    header = path.read_text().splitlines()[0].split(",")
    assert header[:7] == [f"q_panda_joint{k}" for k in range(1, 8)] and header[7:10] == ["x", "y", "z"]
    assert header[10:] == (["qx", "qy", "qz", "qw"] if rotation == "quaternion" else ["rx", "ry", "rz"])
    back = read_measurements(panda, path)
    assert back.kind == "pose" and len(back) == len(data)
    assert np.array_equal(back.q, data.q) and np.array_equal(back.position, data.position)
    assert np.abs(back.orientation - data.orientation).max() < 1e-12
    assert read_measurements(panda, path, measure="position").kind == "position"
    assert back.labels[0] == f"row 1 (line 2 of {path})"


def test_weights_comments_and_metadata_columns(panda, data, tmp_path):
    lines = data.positions_only().csv_text().splitlines()
    text = "# laser tracker run 3\n" + "id," + lines[0] + ",weight\n"
    text += "\n".join(f"p{k},{line},{1.0 + (k == 0)}" for k, line in enumerate(lines[1:])) + "\n"
    path = tmp_path / "m.csv"
    path.write_text(text)
    m = read_measurements(panda, path)
    assert m.kind == "position" and m.weight[0] == 2.0 and np.all(m.weight[1:] == 1.0)


def _write(tmp_path, text):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    return p


def test_nan_row_names_the_row_and_column(panda, data, tmp_path):
    lines = data.positions_only().csv_text().splitlines()
    cells = lines[5].split(",")
    cells[8] = "nan"
    lines[5] = ",".join(cells)
    path = _write(tmp_path, "\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"row 5 \(line 6 of .*bad.csv\): y is nan"):
        read_measurements(panda, path)
    cells[8] = "1.2.3"
    lines[5] = ",".join(cells)
    with pytest.raises(DataError, match=r"row 5 .*column 'y' holds '1.2.3'"):
        read_measurements(panda, _write(tmp_path, "\n".join(lines) + "\n"))
    q = data.q.copy()
    q[3, 2] = np.nan
    with pytest.raises(DataError, match="measurement 3: q_panda_joint3 is nan"):
        measurements(panda, q, data.position)


def test_joint_values_outside_the_limits(panda, data):
    q = data.q.copy()
    q[7, 3] = 0.5  # panda_joint4 is limited to [-3.07, -0.07]
    with pytest.raises(DataError, match=r"measurement 7: q_panda_joint4 = 0.5 is outside the joint limits "
                                        r"\[-3.0718, -0.0698\] of 'panda_joint4'"):
        measurements(panda, q, data.position)
    with pytest.raises(DataError, match="look like degrees"):
        measurements(panda, np.degrees(data.q), data.position)


def test_millimetres_given_as_metres(panda, data):
    with pytest.raises(DataError, match="look like millimetres"):
        calibrate(panda, measurements(panda, data.q, 1000.0 * data.position))
    with pytest.raises(DataError, match="look like centimetres"):
        calibrate(panda, measurements(panda, data.q, 100.0 * data.position))


def test_too_few_measurements(panda, data):
    few = data.positions_only().subset(np.arange(8))
    with pytest.raises(DataError, match=r"too few measurements: 8 position measurements give 24 equations for "
                                        r"31 identifiable parameters; measure at least 11 poses"):
        calibrate(panda, few)
    with pytest.raises(DataError, match="too few even for the 9 base and tool parameters"):
        calibrate(panda, data.positions_only().subset(np.arange(3)))


def test_columns_that_do_not_match_the_robot(panda, data, tmp_path):
    text = data.positions_only().csv_text()
    ur5 = robodyn.load("ur5")
    with pytest.raises(DataError, match=r"column 'q_panda_joint1' names no joint of model 'ur5'.*another robot"):
        read_measurements(ur5, _write(tmp_path, text))
    with pytest.raises(DataError, match=r"missing joint columns \['q_panda_joint7'\]"):
        read_measurements(panda, _write(tmp_path, text.replace("q_panda_joint7", "q7")))
    with pytest.raises(DataError, match=r"missing position columns \['x'\].*unknown columns \['X'\]"):
        read_measurements(panda, _write(tmp_path, text.replace(",x,", ",X,", 1)))
    with pytest.raises(DataError, match=r"unknown columns \['temperature'\]"):
        read_measurements(panda, _write(tmp_path, text.replace(",z", ",z,temperature", 1).replace("\n", ",20\n")
                                 .replace(",z,temperature,20", ",z,temperature", 1)))
    with pytest.raises(DataError, match=r"missing position columns \['z'\]"):
        read_measurements(panda, _write(tmp_path, text.replace(",z", ",depth", 1)))
    with pytest.raises(DataError, match="duplicate columns"):
        read_measurements(panda, _write(tmp_path, text.replace(",y,", ",x,", 1)))


def test_orientation_columns(panda, data, tmp_path):
    text = data.csv_text()
    with pytest.raises(DataError, match=r"quaternion needs columns qx, qy, qz, qw; missing \['qw'\]"):
        read_measurements(panda, _write(tmp_path, text.replace(",qw", ",w", 1)))
    with pytest.raises(DataError, match="pose measurements need orientation columns"):
        read_measurements(panda, _write(tmp_path, data.positions_only().csv_text()), measure="pose")
    lines = text.splitlines()
    cells = lines[2].split(",")
    cells[-1] = str(2 * float(cells[-1]))
    lines[2] = ",".join(cells)
    with pytest.raises(DataError, match=r"row 2 .*quaternion .* has norm"):
        read_measurements(panda, _write(tmp_path, "\n".join(lines) + "\n"))
    with pytest.raises(DataError, match="not found"):
        read_measurements(panda, tmp_path / "missing.csv")
