"""End-to-end calibration against a simulated true robot (the oracle): hidden geometric errors
(lengths +-1 mm, angles +-0.1 deg, joint offsets +-0.2 deg, base and tool off by mm), 50 selected
poses measured with 0.05 mm noise (per axis), 500 held-out poses."""

import numpy as np
import pytest

import robodyn
from robodyn.calibration import (
    add_outliers,
    calibrate,
    candidate_poses,
    compare_to_truth,
    error_model,
    perturbed_robot,
    select_poses,
)
from robodyn.calibration.simulation import SimulatedRobot
from robodyn.errors import ModelError

TOOL = np.array([0.05, 0.03, 0.1])  # nominal target on the last link, off the last joint axis
NOISE = 5e-5  # m, per axis


def ur5_dh():
    from test_calibration_models import ur5_dh as make

    return make()


@pytest.fixture(scope="module")
def robots():
    return {"panda": robodyn.load("panda"), "ur5": robodyn.load("ur5"), "puma560": robodyn.load("puma560"),
            "ur5_dh": ur5_dh()}


@pytest.fixture(scope="module")
def plans(robots):
    """50 poses per robot and measurement type, selected from 1000 candidates."""
    return {(r, m): select_poses(model, 50, measure=m, tool_reference=TOOL, n_candidates=1000, seed=0).q
            for r, model in robots.items() for m in ("position", "pose")}


@pytest.fixture(scope="module")
def held_out(robots):
    return {r: candidate_poses(model, 500, 123, singularity_margin=None) for r, model in robots.items()}


@pytest.mark.parametrize("robot", ["panda", "ur5", "puma560", "ur5_dh"])
@pytest.mark.parametrize("measure", ["position", "pose"])
def test_calibration_reaches_the_noise_floor(robots, plans, held_out, robot, measure):
    model = robots[robot]
    sim = perturbed_robot(model, 0, tool=TOOL)
    data = sim.measure(plans[robot, measure], measure, position_noise=NOISE, seed=1)
    result = calibrate(model, data)
    assert result.convergence["success"]
    assert result.error_model.kind == ("dh" if robot in ("puma560", "ur5_dh") else "joint")
    report = compare_to_truth(result, sim.truth, held_out[robot])
    assert report.before.rms_position > 1e-3  # several millimetres before (after registering base and tool)
    assert report.after.rms_position < NOISE  # below the measurement noise after
    assert report.after.max_position < 4 * NOISE
    if measure == "pose":
        assert report.after.rms_orientation < 0.2 * report.before.rms_orientation
    # the fit's residuals are the noise: per-axis sigma estimated within 20 %
    assert 0.8 * NOISE < result.sigma < 1.2 * NOISE
    assert result.outliers == ()


def test_plain_dh_cannot_represent_the_parallel_axes_of_the_ur5(robots, plans, held_out):
    """The same data with d instead of Hayati's beta leaves the tilt of the parallel axes unmodelled."""
    model = robots["ur5_dh"]
    sim = perturbed_robot(model, 0, tool=TOOL)
    data = sim.measure(plans["ur5_dh", "pose"], "pose", position_noise=NOISE, seed=1)
    hayati = compare_to_truth(calibrate(model, data), sim.truth, held_out["ur5_dh"]).after.rms_position
    plain = compare_to_truth(calibrate(model, data, fixed=("*.beta",), free=("*.d",)), sim.truth,
                             held_out["ur5_dh"]).after.rms_position
    assert hayati < NOISE < 3 * NOISE < plain


def _in_model_truth(model, measure, Q, seed):
    """A true robot made by the calibration's own error model, with the parameters that the
    identifiability analysis removes left at zero (they have no effect; the others would absorb
    them), so that the estimates can be compared with the truth parameter by parameter."""
    em = error_model(model, measure=measure, tool_reference=TOOL)
    # p = 0 is em's reference; every identifiable parameter estimated (no model selection): these
    # tests check the full model's estimates and standard deviations
    ref = dict(base_guess=np.eye(4), tool_guess=em.tool_reference, loss="linear", selection="none")
    first = calibrate(model, SimulatedRobot(model, em.nominal()).measure(Q, measure, NOISE, seed=seed), em, **ref)
    kept = first.estimated
    mag = np.where(np.array(em.units) == "m", 1e-3, np.radians(0.1))
    p_true = np.where(kept, np.random.default_rng(seed).uniform(-1, 1, em.n) * mag, 0.0)
    return em, ref, kept, p_true, SimulatedRobot(model, em.apply(p_true))


@pytest.mark.parametrize("robot,measure", [("panda", "pose"), ("puma560", "position"), ("ur5", "position")])
def test_identifiable_parameters_are_recovered_within_three_sigma(robots, plans, robot, measure):
    """Every estimate lies within 3 standard deviations of the truth. With ~30 parameters one
    of them beyond 3 sigma happens in ~8 % of noise draws even with exact standard deviations, so
    the test allows one there and none beyond 4 sigma, and checks the z-scores are ~N(0, 1)."""
    model = robots[robot]
    Q = plans[robot, measure]
    em, ref, kept, p_true, sim = _in_model_truth(model, measure, Q, 3)
    result = calibrate(model, sim.measure(Q, measure, NOISE, seed=4), em, **ref)
    assert np.array_equal(result.estimated, kept)
    z = (result.parameters - p_true)[kept] / result.std[kept]
    names = np.array(em.names)[kept]
    assert np.sum(np.abs(z) > 3) <= 1, dict(zip(names[np.abs(z) > 3], z[np.abs(z) > 3]))
    assert np.all(np.abs(z) < 4), dict(zip(names[np.abs(z) > 4], z[np.abs(z) > 4]))
    assert 0.6 < np.sqrt(np.mean(z**2)) < 1.4


def test_standard_deviations_cover_the_errors(robots, plans):
    """Over 12 noise draws the fraction of estimates within 3 sigma is ~99.7 % and z has unit RMS."""
    model = robots["puma560"]
    Q = plans["puma560", "position"]
    em, ref, kept, p_true, sim = _in_model_truth(model, "position", Q, 5)
    z = np.array([((r.parameters - p_true) / r.std)[kept] for r in
                  (calibrate(model, sim.measure(Q, "position", NOISE, seed=50 + k), em, **ref) for k in range(12))])
    assert np.mean(np.abs(z) < 3) > 0.985
    assert 0.85 < np.sqrt(np.mean(z**2)) < 1.15


@pytest.mark.parametrize("robot,measure", [("panda", "position"), ("puma560", "pose")])
def test_outliers_are_handled_by_the_robust_loss(robots, plans, held_out, robot, measure):
    model = robots[robot]
    sim = perturbed_robot(model, 5, tool=TOOL)
    clean = sim.measure(plans[robot, measure], measure, position_noise=NOISE, seed=6)
    bad, moved = add_outliers(clean, 0.05, 5e-3, seed=7)  # 5 % of the measurements off by 5 mm
    Qh = held_out[robot]
    rms = lambda res: compare_to_truth(res, sim.truth, Qh).after.rms_position  # noqa: E731
    clean_rms = rms(calibrate(model, clean, loss="linear"))
    robust = calibrate(model, bad, loss="cauchy")
    assert rms(robust) < 2 * clean_rms
    assert rms(calibrate(model, bad, loss="linear")) > 2 * clean_rms  # plain least squares is ruined
    assert set(robust.outliers) == set(moved.tolist()) and robust.outliers_removed
    assert all(bad.labels[k] in robust.summary() for k in moved)


def test_the_tracker_can_stand_anywhere(robots, plans, held_out):
    """Base found from the data: the device 2.5 m away and turned 120 degrees, the target unknown."""
    model = robots["panda"]
    base = np.eye(4)
    base[:3, :3] = robodyn.model.spatial.rot_z(np.radians(120)) @ robodyn.model.spatial.rot_x(0.3)
    base[:3, 3] = (2.0, -1.5, 0.4)
    sim = perturbed_robot(model, 8, base=base, tool=TOOL)
    result = calibrate(model, sim.measure(plans["panda", "position"], "position", NOISE, seed=9))
    assert compare_to_truth(result, sim.truth, held_out["panda"]).after.rms_position < NOISE
    assert np.abs(result.base[:3, 3] - sim.truth.base[:3, 3]).max() < 1e-3
    assert np.abs(result.tool[:3, 3] - sim.truth.tool[:3, 3]).max() < 1e-3


def test_bounds_fixed_parameters_and_summary(robots, plans):
    model = robots["puma560"]
    sim = perturbed_robot(model, 10, tool=TOOL)
    data = sim.measure(plans["puma560", "position"], "position", NOISE, seed=11)
    free = calibrate(model, data)
    v = free.value("joint3.a")
    result = calibrate(model, data, bounds={"joint3.a": (v - 0.4 * abs(v), v - 0.2 * abs(v))} if v > 0 else
                       {"joint3.a": (v + 0.2 * abs(v), v + 0.4 * abs(v))}, fixed=("joint4.alpha",))
    assert "joint3.a" in result.convergence["active_bounds"]
    assert not result.estimated[result.error_model.index("joint4.alpha")]
    assert result.value("joint4.alpha") == 0.0 and "joint4.alpha" in result.fixed
    text = free.summary()
    for word in ("joint2.beta", "joint1.theta", "base.rz", "removed", "residual RMS position"):
        assert word in text
    with pytest.raises(ModelError, match="joint3.alpha"):
        calibrate(model, data, fixed=("joint3.alfa",))
