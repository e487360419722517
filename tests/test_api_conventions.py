"""One coherent API: seeds, the model-first order of readers, one rule for error types, one name
per function. The old spellings keep working for one release with a DeprecationWarning."""

import warnings

import numpy as np
import pytest

import robodyn
from robodyn import DataError, ModelError
from robodyn.calibration import (
    add_outliers,
    calibrate,
    candidate_poses,
    error_model,
    parse_measurements,
    perturbed_robot,
    read_measurements,
    read_poses,
    select_poses,
)
from robodyn.identification import check_log, load_log

PANDA = robodyn.load("panda")
TOOL = [0.05, 0.03, 0.1]


def no_warning(call):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return call()


# ------------------------------------------------------------------ seeds
def test_seed_takes_an_int_or_a_generator_and_rng_is_deprecated():
    a = no_warning(lambda: PANDA.random_configuration(5, seed=3))
    np.testing.assert_array_equal(a, PANDA.random_configuration(5, 3))
    np.testing.assert_array_equal(a, PANDA.random_configuration(5, seed=np.random.default_rng(3)))
    np.testing.assert_array_equal(a, robodyn.random_configuration(PANDA, 5, seed=3))
    with pytest.warns(DeprecationWarning, match=r"random_configuration: rng= is deprecated.*pass seed="):
        old = PANDA.random_configuration(5, rng=3)
    np.testing.assert_array_equal(old, a)
    with pytest.warns(DeprecationWarning, match="rng= is deprecated"):
        np.testing.assert_array_equal(robodyn.random_configuration(PANDA, 5, rng=3), a)
    with pytest.raises(DataError, match="give seed= only"):
        PANDA.random_configuration(5, seed=1, rng=2)
    with pytest.raises(DataError, match="seed must be an int, a numpy Generator or None, got str"):
        PANDA.random_configuration(5, seed="three")


def test_calibration_takes_seed_like_the_rest():
    sim = no_warning(lambda: perturbed_robot(PANDA, seed=2, tool=TOOL))
    with pytest.warns(DeprecationWarning, match="perturbed_robot: rng= is deprecated"):
        old = perturbed_robot(PANDA, rng=2, tool=TOOL)
    assert old.errors == sim.errors
    np.testing.assert_array_equal(no_warning(lambda: candidate_poses(PANDA, 4, seed=5)), candidate_poses(PANDA, 4, 5))
    with pytest.warns(DeprecationWarning, match="candidate_poses: rng="):
        np.testing.assert_array_equal(candidate_poses(PANDA, 4, rng=5), candidate_poses(PANDA, 4, 5))
    plan = no_warning(lambda: select_poses(PANDA, 12, tool_reference=TOOL, n_candidates=40, seed=1))
    with pytest.warns(DeprecationWarning, match="select_poses: rng="):
        np.testing.assert_array_equal(select_poses(PANDA, 12, tool_reference=TOOL, n_candidates=40, rng=1).q, plan.q)
    m = no_warning(lambda: sim.measure(plan.q, seed=4))
    with pytest.warns(DeprecationWarning, match="measure: rng="):
        np.testing.assert_array_equal(sim.measure(plan.q, rng=4).position, m.position)
    moved = no_warning(lambda: add_outliers(m, 0.2, seed=np.random.default_rng(7)))[1]
    with pytest.warns(DeprecationWarning, match="add_outliers: rng="):
        np.testing.assert_array_equal(add_outliers(m, 0.2, rng=7)[1], moved)


# ------------------------------------------------------------------ readers: the model first
@pytest.fixture(scope="module")
def measured():
    sim = perturbed_robot(PANDA, 1, tool=TOOL)
    plan = select_poses(PANDA, 20, tool_reference=TOOL, n_candidates=100, seed=1)
    return plan, sim.measure(plan.q, seed=2)


def test_calibration_readers_take_the_model_first(tmp_path, measured):
    plan, m = measured
    path = m.to_csv(tmp_path / "m.csv")
    new = no_warning(lambda: read_measurements(PANDA, path))
    np.testing.assert_array_equal(new.position, m.position)
    with pytest.warns(DeprecationWarning, match=r"read_measurements\(path, model\) is deprecated.*"
                                               r"read_measurements\(model, path\)"):
        old = read_measurements(path, PANDA, "position")
    assert old.kind == "position" and np.array_equal(old.q, new.q)
    text = path.read_text()
    np.testing.assert_array_equal(no_warning(lambda: parse_measurements(PANDA, text)).position, m.position)
    with pytest.warns(DeprecationWarning, match=r"parse_measurements\(text, model\)"):
        parse_measurements(text, PANDA)
    poses = plan.to_csv(tmp_path / "poses.csv")
    np.testing.assert_array_equal(no_warning(lambda: read_poses(PANDA, poses)), plan.q)
    with pytest.warns(DeprecationWarning, match=r"read_poses\(path, model\)"):
        np.testing.assert_array_equal(read_poses(poses, PANDA), plan.q)
    with pytest.raises(DataError, match="read_poses takes a robodyn Model first, then the path; got str and str"):
        read_poses(str(poses), "panda")


def test_log_readers_take_the_model_first(tmp_path):
    t = np.arange(200) * 1e-3
    q = PANDA.named_configurations["home"] + 0.1 * np.sin(t[:, None] * np.arange(1, 8))
    tau = np.random.default_rng(0).normal(size=(200, 7))
    header = ["t"] + [f"q_{j}" for j in PANDA.joint_names] + [f"tau_{j}" for j in PANDA.joint_names]
    path = tmp_path / "log.csv"
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(map(str, r)) for r in np.column_stack([t, q, tau])))
    log = no_warning(lambda: load_log(PANDA, path))
    with pytest.warns(DeprecationWarning, match=r"load_log\(path, model\)"):
        np.testing.assert_array_equal(load_log(path, PANDA).q, log.q)
    assert len(no_warning(lambda: check_log(PANDA, log))) == len(log)
    with pytest.warns(DeprecationWarning, match=r"check_log\(log, model\)"):
        check_log(log, PANDA)


# ------------------------------------------------------------------ one rule for error types
@pytest.mark.parametrize("call", [
    lambda: select_poses(PANDA, 5, n_candidates=20, criterion="best"),
    lambda: error_model(PANDA, measure="orientation"),
    lambda: error_model(PANDA, kind="screw"),
    lambda: error_model(PANDA, length_scale=-1.0),
    lambda: error_model(PANDA, tool_reference=np.eye(3)),
    lambda: perturbed_robot(PANDA, 0, tool=TOOL).measure(PANDA.random_configuration(3, seed=0), "orientation"),
    lambda: calibrate(PANDA, perturbed_robot(PANDA, 0, tool=TOOL).measure(candidate_poses(PANDA, 30, 0)), loss="l3"),
    lambda: robodyn.simulate(PANDA, None, duration=0.01, integrator="euler"),
    lambda: robodyn.simulate(PANDA, None, duration=0.01, position_limits="bounce"),
    lambda: robodyn.Model.from_dh([], convention="khalil"),
    lambda: robodyn.robots.puma560("khalil"),
    lambda: robodyn.robots.chain(0),
    lambda: robodyn.load("pandaa"),
    lambda: robodyn.load("ur5", mimic="sometimes"),
    lambda: robodyn.Model.from_mjcf("<mujoco/>", unsupported="ignore"),
    lambda: PANDA.to_mjcf(meshes="embed"),
], ids=["criterion", "measure", "error-model-kind", "length_scale", "tool_reference", "simulated-measure", "loss",
        "integrator", "position_limits", "dh-convention", "puma-convention", "chain-length", "robot-name", "mimic",
        "mjcf-unsupported", "mjcf-meshes"])
def test_a_bad_option_is_a_data_error_everywhere(call):
    with pytest.raises(DataError) as info:
        call()
    assert not isinstance(info.value, ModelError)


def test_a_malformed_model_is_a_model_error():
    with pytest.raises(ModelError):
        robodyn.Model.from_urdf("<robot name='r'><link name='a'><inertial><mass value='-1'/>"
                                "<inertia ixx='1' iyy='1' izz='1' ixy='0' ixz='0' iyz='0'/></inertial></link></robot>")
    with pytest.raises(ModelError, match="has no inertial parameters"):
        robodyn.inverse_dynamics(robodyn.Model.from_dh([(0.1, 0.0, 0.0, 0.0)]), [0.0], [0.0], [0.0])


# ------------------------------------------------------------------ one name per function
def test_the_identification_plant_has_its_own_name():
    from robodyn.identification.demo import perturbed_plant
    from robodyn.identification.demo import perturbed_robot as old_name

    plant = no_warning(lambda: perturbed_plant(PANDA, 3))
    with pytest.warns(DeprecationWarning, match="use perturbed_plant"):
        again = old_name(PANDA, 3)
    np.testing.assert_array_equal(again.inertial, plant.inertial)
    assert isinstance(plant, robodyn.Model) and not isinstance(perturbed_robot(PANDA, 3), robodyn.Model)
