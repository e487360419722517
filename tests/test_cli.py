"""The command line: info and demo."""

import robodyn.cli as cli


def test_info_builtin(capsys):
    assert cli.main(["info", "panda"]) == 0
    out = capsys.readouterr().out
    for word in ("panda_joint7", "panda_hand_tcp", "total mass 16.82 kg", "nq = 7", "[-3.072, -0.0698]"):
        assert word in out


def test_info_urdf_path_and_floating_base(capsys):
    path = robodyn_ur5_path()
    assert cli.main(["info", path, "--floating-base"]) == 0
    out = capsys.readouterr().out
    assert "root_joint" in out and "free" in out and "nq = 13" in out


def test_unknown_robot_is_a_clean_error(capsys):
    assert cli.main(["info", "pumma560"]) == 2
    assert "did you mean 'puma560'" in capsys.readouterr().err


def test_demo_runs(capsys, tmp_path):
    assert cli.main(["demo", "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "end-effector" in out and "Jacobian" in out


def robodyn_ur5_path():
    import robodyn

    return robodyn.load("ur5").source


def test_simulate_writes_the_trajectory_and_plots(capsys, tmp_path):
    import robodyn

    assert cli.main(["simulate", "panda", "--controller", "computed-torque", "--trajectory", "minimum-jerk",
                     "--duration", "0.5", "--settle", "0.1", "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "RMS error mrad" in out and "panda_joint7" in out
    traj = robodyn.Trajectory.load(tmp_path / "trajectory.csv")
    assert len(traj) == 601 and traj.controller == "computed-torque"
    assert {p.name for p in tmp_path.glob("*.png")} == {"positions.png", "error.png", "torques.png"}


def test_compare_controllers_prints_the_study(capsys, tmp_path):
    assert cli.main(["compare-controllers", "panda", "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "computed torque reduces the RMS tracking error" in out and "inertia -20%" in out
    assert (tmp_path / "study_errors.png").exists()


def test_bad_simulation_arguments_are_clean_errors(capsys, tmp_path):
    assert cli.main(["simulate", "panda", "--dt", "-1", "-o", str(tmp_path)]) == 2
    assert "dt must be positive" in capsys.readouterr().err
