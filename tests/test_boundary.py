"""Issue 12 at the public boundary: encodings and file types, numeric inputs, models without
inertias, one default kinematic frame, and the command line's validation and Ctrl-C."""

import gzip
import pickle

import numpy as np
import pytest

import robodyn
from robodyn import DataError, ModelError, cli
from robodyn._files import read_csv, write_csv

PANDA = robodyn.load("panda")
Q = PANDA.random_configuration(seed=1)
V = np.linspace(-1.0, 1.0, 7)
A = np.linspace(0.5, -0.5, 7)

URDF = """<?xml version="1.0" encoding="{encoding}"?>
<robot name="r\u00e9">
  <link name="base"/>
  <link name="l\u00e9"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <joint name="j\u00e9" type="revolute"><parent link="base"/><child link="l\u00e9"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""


# ---------------------------------------------------------------- URDF encodings
@pytest.mark.parametrize("encoding", ["ISO-8859-1", "UTF-16", "UTF-8"])
def test_urdf_file_in_its_declared_encoding_loads(tmp_path, encoding):
    path = tmp_path / "arm.urdf"
    path.write_bytes(URDF.format(encoding=encoding).encode(encoding))
    model = robodyn.Model.from_urdf(path)
    assert model.name == "r\u00e9" and model.joint_names == ("j\u00e9",)
    assert robodyn.Model.from_urdf(path.read_bytes()).joint_names == ("j\u00e9",)


def test_urdf_text_with_a_declared_encoding_loads():
    """A str is already decoded: its declaration's encoding does not apply."""
    assert robodyn.Model.from_urdf(URDF.format(encoding="UTF-16")).joint_names == ("j\u00e9",)


def test_urdf_file_not_in_its_declared_encoding_is_a_urdf_error(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_bytes(URDF.format(encoding="UTF-8").encode("latin-1"))
    with pytest.raises(robodyn.URDFError, match=r"arm\.urdf:\d+: malformed XML"):
        robodyn.Model.from_urdf(path)


# ---------------------------------------------------------------- CSV and .npz files
@pytest.mark.parametrize("content,message", [
    (b"\x89PNG\r\n\x1a\n" + bytes(range(200)), "the file is a PNG image, not a CSV table"),
    (bytes(range(200)), r"the file holds binary data \(NUL bytes\)"),
    ("t,q\n0,1\n".encode("utf-16"), "the file is UTF-16 text"),
    ("t,q\n0,1 \u00b0\n".encode("latin-1"), "byte 8 is not UTF-8 text"),
    (b"t;q_1\n0,5;1,25\n", "the header is separated by ';'"),
    (b't,q_1\n"0","1"\n', r"data row 1, column 't': '\"0\"' is not a number \(quoted\)"),
])
def test_unreadable_csv_names_the_file_and_what_was_expected(tmp_path, content, message):
    path = tmp_path / "log.csv"
    path.write_bytes(content)
    with pytest.raises(DataError, match=rf"log\.csv: {message}.*expected comma-separated UTF-8 text"):
        read_csv(path)


def test_csv_with_a_byte_order_mark_or_quoted_names_reads(tmp_path):
    path = write_csv(tmp_path / "log.csv", ["t", "q_1"], np.array([[0.0, 1.5], [0.1, 2.5]]))
    for text in ("\ufeff" + path.read_text(), '"t","q_1"\n0,1.5\n0.1,2.5\n'):
        path.write_bytes(text.encode("utf-8"))
        _, header, data = read_csv(path)
        assert header == ["t", "q_1"]
        np.testing.assert_array_equal(data, [[0.0, 1.5], [0.1, 2.5]])
    gz = tmp_path / "log.csv.gz"
    gz.write_bytes(gzip.compress(b"\x89PNG\r\n\x1a\n"))
    with pytest.raises(DataError, match=r"log\.csv\.gz: the file is a PNG image"):
        read_csv(gz)


def test_npz_that_is_not_numeric_arrays_is_a_named_data_error(tmp_path):
    from robodyn._files import read_npz

    cases = {"pickled.npz": lambda p: p.write_bytes(pickle.dumps({"t": [1, 2]})),
             "garbage.npz": lambda p: p.write_bytes(b"not an archive at all"),
             "objects.npz": lambda p: np.savez(p, t=np.array([{"x": 1}], dtype=object)),
             "truncated.npz": lambda p: p.write_bytes(b"PK\x03\x04 and then nothing")}
    messages = {"pickled.npz": "a Python pickle, which is never loaded", "garbage.npz": "not a zip archive",
                "objects.npz": "holds Python objects, which are never unpickled",
                "truncated.npz": "not a readable .npz archive"}
    for name, make in cases.items():
        make(tmp_path / name)
        with pytest.raises(DataError, match=rf"{name}: .*{messages[name]}.*expected an \.npz archive"):
            read_npz(tmp_path / name)
    np.savez(tmp_path / "ok.npz", t=np.arange(3.0))
    np.testing.assert_array_equal(read_npz(tmp_path / "ok.npz", ("t",))["t"], [0, 1, 2])
    with pytest.raises(DataError, match=r"ok\.npz: missing arrays \['q'\]; the archive has \['t'\]"):
        read_npz(tmp_path / "ok.npz", ("t", "q"))


# ---------------------------------------------------------------- numeric inputs
FUNCTIONS = {
    "inverse_dynamics": lambda q, v: robodyn.inverse_dynamics(PANDA, q, v, A),
    "forward_dynamics": lambda q, v: robodyn.forward_dynamics(PANDA, q, v, A),
    "mass_matrix": lambda q, v: robodyn.mass_matrix(PANDA, q),
    "kinetic_energy": lambda q, v: robodyn.kinetic_energy(PANDA, q, v),
    "frame_velocity": lambda q, v: robodyn.frame_velocity(PANDA, q, v, "panda_hand"),
    "friction_torques": lambda q, v: robodyn.dynamics.friction_torques(PANDA, v),
}


@pytest.mark.parametrize("name", list(FUNCTIONS))
def test_complex_and_masked_states_are_refused(name):
    fn = FUNCTIONS[name]
    arg = "v" if name == "friction_torques" else "q"
    complex_q, complex_v = (Q + 1e-3j, V) if arg == "q" else (Q, V + 1e-3j)
    with pytest.raises(DataError, match=rf"{arg} holds complex numbers; expected real numbers"):
        fn(complex_q, complex_v)
    mask = np.zeros(7, bool)
    mask[2] = True
    masked_q, masked_v = (np.ma.masked_array(Q, mask), V) if arg == "q" else (Q, np.ma.masked_array(V, mask))
    with pytest.raises(DataError, match=rf"{arg} is a masked array"):
        fn(masked_q, masked_v)


@pytest.mark.parametrize("name", ["kinetic_energy", "friction_torques", "frame_velocity", "inverse_dynamics"])
def test_nan_velocity_is_refused_like_everywhere(name):
    v = V.copy()
    v[3] = np.nan
    with pytest.raises(DataError, match=r"v is not finite: coordinate 'panda_joint4' = nan"):
        FUNCTIONS[name](Q, v)
    with pytest.raises(DataError, match=r"v is not finite in sample 1: coordinate 'panda_joint4'"):
        FUNCTIONS[name](np.stack([Q, Q]), np.stack([V, v]))


def test_normalize_refuses_nan():
    with pytest.raises(DataError, match=r"q is not finite: coordinate 'panda_joint1'"):
        robodyn.normalize(PANDA, np.full(7, np.nan))


# ---------------------------------------------------------------- models without inertias
DH = [[0.0, np.pi / 2, 0.3, 0.0], [0.4, 0.0, 0.0, 0.0], [0.3, 0.0, 0.0, 0.0]]


def test_dh_model_without_inertias_refuses_dynamics_by_name():
    model = robodyn.Model.from_dh(DH)
    assert not model.has_inertia
    q, v = np.array([0.1, 0.2, 0.3]), np.array([0.3, -0.2, 0.1])
    calls = {
        "inverse_dynamics": lambda: robodyn.inverse_dynamics(model, q, v, v),
        "forward_dynamics": lambda: robodyn.forward_dynamics(model, q, v, v),
        "mass_matrix": lambda: robodyn.mass_matrix(model, q),
        "coriolis_matrix": lambda: robodyn.coriolis_matrix(model, q, v),
        "gravity_torques": lambda: robodyn.gravity_torques(model, q),
        "bias_torques": lambda: robodyn.bias_torques(model, q, v),
        "kinetic_energy": lambda: robodyn.kinetic_energy(model, q, v),
        "potential_energy": lambda: robodyn.potential_energy(model, q),
    }
    for name, call in calls.items():
        with pytest.raises(ModelError, match=rf"{name}: model 'dh_robot' has no inertial parameters"):
            call()
    # kinematics and the regressor need no inertias
    assert robodyn.frame_pose(model, q, "tool").shape == (4, 4)
    assert robodyn.joint_torque_regressor(model, q, v, v).shape == (3, 33)  # 10 per body, then armature
    # with inertias the same table has dynamics
    phi = np.tile([1.0, 0.1, 0, 0, 0.02, 0, 0.03, 0, 0, 0.03], 3)
    with_mass = model.with_inertial_parameters(phi)
    np.testing.assert_allclose(robodyn.forward_dynamics(with_mass, q, v, robodyn.inverse_dynamics(with_mass, q, v, v)),
                               v, atol=1e-10)


# ---------------------------------------------------------------- one default frame
@pytest.mark.parametrize("reference", [None, "local", "world", "aligned"])
def test_jacobian_times_velocity_is_the_frame_velocity(reference):
    kw = {} if reference is None else {"reference": reference}
    J = robodyn.frame_jacobian(PANDA, Q, "panda_hand_tcp", **kw)
    np.testing.assert_allclose(J @ V, robodyn.frame_velocity(PANDA, Q, V, "panda_hand_tcp", **kw), atol=1e-12)
    spatial = robodyn.frame_acceleration(PANDA, Q, V, A, "panda_hand_tcp", classical=False, **kw)
    assert spatial.shape == (6,)


def test_default_frame_is_pinocchios_default():
    """computeFrameJacobian and getFrameVelocity default to LOCAL; so do frame_jacobian and frame_velocity."""
    import pinocchio as pin
    from oracle import pin_model

    from robodyn.robots import _DATA

    pm = pin_model(str(_DATA / "panda.urdf"))
    assert pm.nq == PANDA.nq
    data = pm.createData()
    fid = pm.getFrameId("panda_hand_tcp")
    np.testing.assert_allclose(robodyn.frame_jacobian(PANDA, Q, "panda_hand_tcp"),
                               pin.computeFrameJacobian(pm, data, Q, fid), atol=1e-10)
    pin.forwardKinematics(pm, data, Q, V)
    pin.updateFramePlacements(pm, data)
    np.testing.assert_allclose(robodyn.frame_velocity(PANDA, Q, V, "panda_hand_tcp"),
                               pin.getFrameVelocity(pm, data, fid).vector, atol=1e-10)


# ---------------------------------------------------------------- command line
@pytest.mark.parametrize("option,value,message", [
    ("--duration", "0", "argument --duration: must be positive and finite, got 0"),
    ("--dt", "0", "argument --dt: must be positive and finite, got 0"),
    ("--dt=-1e-3", None, "argument --dt: must be positive and finite, got -1e-3"),
    ("--duration", "nan", "argument --duration: must be positive and finite, got nan"),
    ("--harmonics", "1", "argument --harmonics: must be at least 2, got 1"),
    ("--restarts", "0", "argument --restarts: must be at least 1, got 0"),
])
def test_excite_numeric_options_are_checked_before_any_work(capsys, option, value, message):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["excite", "panda", option] + ([value] if value is not None else []))
    assert exit_.value.code == 2 and message in capsys.readouterr().err


def test_excite_step_longer_than_the_trajectory(capsys, tmp_path):
    assert cli.main(["excite", "planar2", "--duration", "1", "--dt", "2", "-o", str(tmp_path / "x.csv")]) == 2
    assert "--dt 2 must be shorter than --duration 1" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_ctrl_c_is_a_named_exit_without_traceback(capsys, monkeypatch):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "cmd_info", interrupted)
    assert cli.main(["info", "panda"]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "robodyn info: interrupted (Ctrl-C)"


def test_inertia_advice_names_only_flags_the_command_has(capsys, tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text('<?xml version="1.0"?>\n<robot name="bad"><link name="a"/>\n<link name="b"><inertial><mass '
                   'value="-1"/></inertial></link>\n<joint name="j" type="continuous"><parent link="a"/><child '
                   'link="b"/></joint></robot>\n')
    assert cli.main(["info", str(bad)]) == 2
    assert "(on the command line: --no-inertia-check)" in capsys.readouterr().err
    assert cli.main(["simulate", str(bad), "-o", str(tmp_path / "sim")]) == 2
    err = capsys.readouterr().err
    assert "bad.urdf:3: link 'b': mass -1 kg is negative" in err
    assert "this command has no --no-inertia-check option" in err and "(on the command line" not in err


def test_urdf_in_an_unknown_encoding_is_a_urdf_error(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_bytes(URDF.format(encoding="klingon").encode("utf-8"))
    with pytest.raises(robodyn.URDFError, match=r"arm\.urdf: unsupported encoding in the XML declaration"):
        robodyn.Model.from_urdf(path)
