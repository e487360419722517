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
