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


def test_info_builtin_floating_base(capsys):
    assert cli.main(["info", "panda", "--floating-base"]) == 0
    assert "root_joint" in capsys.readouterr().out


def test_unknown_robot_is_a_clean_error(capsys):
    assert cli.main(["info", "pumma560"]) == 2
    assert "did you mean 'puma560'" in capsys.readouterr().err


def test_demo_runs(capsys, tmp_path):
    assert cli.main(["demo", "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "end-effector" in out and "Jacobian" in out
    # one 3-D replay per section that simulates: control, contact, identification, calibration
    replays = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*.html"))
    assert replays == ["calibration/calibration.html", "contact/push.html", "control/replay.html",
                       "identify/excitation.html"], replays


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


def test_excite_writes_a_trajectory_within_limits(capsys, tmp_path):
    import numpy as np

    import robodyn

    out = tmp_path / "exc.csv"
    assert cli.main(["excite", "ur5", "--duration", "6", "--harmonics", "3", "--iterations", "1", "--restarts", "1",
                     "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "condition number" in text and "higher" in text
    data = np.genfromtxt(out, delimiter=",", names=True)
    model = robodyn.load("ur5")
    q = np.column_stack([data[f"q_{j}"] for j in model.joint_names])
    assert np.all(q >= model.lower) and np.all(q <= model.upper)
    assert abs(data["dq_shoulder_pan_joint"][0]) < 1e-12  # starts at rest
    assert (tmp_path / "exc.json").exists()


def test_identify_writes_parameters_report_and_urdf(capsys, tmp_path):
    import json
    from pathlib import Path

    log = Path(__file__).resolve().parent / "data" / "panda-sim-excitation" / "log.csv.gz"
    assert cli.main(["identify", "panda", str(log), "--method", "wls", "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "weighted least squares" in out and "validation on" in out
    params = json.loads((tmp_path / "parameters.json").read_text())
    assert params["method"] == "weighted least squares" and len(params["base_parameters"]) == 64
    assert not (tmp_path / "model.urdf").exists()  # only physically consistent fits give a URDF


def test_identify_bad_log_is_a_clean_error(capsys, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,q_a\n0,1\n")
    assert cli.main(["identify", "panda", str(bad), "-o", str(tmp_path / "out")]) == 2
    assert "unknown column 'q_panda_joint1'" in capsys.readouterr().err


def test_progress_bar_redraws_at_a_bounded_rate_and_ends_the_line():
    import io
    import time

    from robodyn.progress import ProgressBar

    out = io.StringIO()
    bar = ProgressBar("run", delay=0.0, stream=out, interval=0.1)
    start = time.perf_counter()
    for k in range(20000):
        bar(k / 20000)
    bar(1.0)
    elapsed = time.perf_counter() - start
    assert out.getvalue().count("\r") <= 2 + elapsed / 0.1  # not one redraw per call
    assert out.getvalue().endswith("\n") and "100.0%" in out.getvalue()


def test_info_loader_flags_for_mimic_joints_and_inertias(capsys):
    """A URDF with a mimic gripper joint and a non-physical head inertia: each refusal names the flag."""
    from pathlib import Path

    path = str(Path(__file__).parent / "data" / "calibration" / "torso_arm.urdf")
    assert cli.main(["info", path]) == 2
    assert "finger_r_joint" in (err := capsys.readouterr().err) and "--mimic independent or --mimic fixed" in err
    assert cli.main(["info", path, "--mimic", "fixed"]) == 2
    assert "'head'" in (err := capsys.readouterr().err) and "--no-inertia-check" in err
    assert cli.main(["info", path, "--mimic", "fixed", "--no-inertia-check"]) == 0
    out = capsys.readouterr().out
    assert "nq = 9" in out and "finger_r_joint" not in out.split("frames")[0]
    assert cli.main(["info", path, "--mimic", "independent", "--no-inertia-check"]) == 0
    assert "nq = 10" in capsys.readouterr().out
    assert cli.main(["info", "puma560", "--mimic", "fixed", "--no-inertia-check"]) == 0  # no URDF: nothing to do


def test_commands_run_with_one_blas_thread_unless_the_caller_chose(monkeypatch):
    from threadpoolctl import threadpool_info

    for var in cli.BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(var, raising=False)
    with cli._blas_threads():
        assert {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"} == {1}
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    with cli._blas_threads() as limits:
        assert limits is None  # the caller's choice stands: nothing is changed
