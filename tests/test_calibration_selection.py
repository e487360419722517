"""Model selection from the calibration data only (issue 13, item 4).

The failure reproduced: 35 poses of a Panda whose wrist joints barely move (weakly excited
parameters), 0.5 mm noise per axis, and a backlash-like error on joint 2 (its true angle is the
reading +- b, the sign random per pose, b giving 2 mm at the target) that no error parameter can
model. Held-out poses come from the same robot, measured the same way."""

import json
from dataclasses import replace

import numpy as np
import pytest

import robodyn
from robodyn.calibration import calibrate, compare_to_truth, perturbed_robot, validate
from robodyn.calibration.selection import cv_error, excitation_order
from robodyn.calibration.workflow import calibrate_files
from robodyn.errors import DataError

TOOL = np.array([0.05, 0.03, 0.1])


@pytest.fixture(scope="module")
def panda():
    return robodyn.load("panda")


def wrist_poses(model, n, rng):
    """Random poses with the last three joints within +-0.25 rad of home (weakly excited)."""
    rng = np.random.default_rng(rng)
    q = model.random_configuration(n, rng)
    q[:, 4:] = model.home_configuration()[4:] + rng.uniform(-0.25, 0.25, (n, 3))
    return np.clip(q, model.lower, model.upper)


def backlash_measurements(model, sim, Q, rng, noise=5e-4, at_target=2e-3):
    rng = np.random.default_rng(rng)
    home = model.home_configuration()
    lever = np.linalg.norm(sim.truth.positions(home[None])[0] - robodyn.frame_pose(model, home, "panda_link2")[:3, 3])
    Qt = Q.copy()
    Qt[:, 1] += (at_target / lever) * rng.choice([-1.0, 1.0], len(Q))
    return replace(sim.measure(Qt, "position", noise, seed=rng), q=Q)


def test_selection_beats_the_full_model_on_held_out_poses(panda):
    """Held out, the selected model beats the full one on every seed, against the measurements
    (backlash and noise included, a floor of ~2.2 mm) and against the true geometry."""
    full_err, sel_err, full_geo, sel_geo = [], [], [], []
    for seed in range(3):
        sim = perturbed_robot(panda, seed, tool=TOOL)
        train = backlash_measurements(panda, sim, wrist_poses(panda, 35, 100 + seed), 200 + seed)
        Qh = wrist_poses(panda, 400, 300 + seed)
        held = backlash_measurements(panda, sim, Qh, 400 + seed)
        full = calibrate(panda, train, selection="none")
        chosen = calibrate(panda, train)  # default: 5-fold cross-validation
        cands = chosen.selection.candidates
        assert chosen.selection.rule == "cv" and chosen.estimated.sum() < full.estimated.sum()
        assert cands[-1].n_parameters == full.estimated.sum()
        assert cands[-1].training_rms < cands[-1].cv_rms  # the full model overfits: training error flatters it
        assert all(a.training_rms >= b.training_rms - 1e-9 for a, b in zip(cands, cands[1:]))  # nested
        full_err.append(validate(full, held).after.rms_position)
        sel_err.append(validate(chosen, held).after.rms_position)
        full_geo.append(compare_to_truth(full, sim.truth, Qh).after.rms_position)
        sel_geo.append(compare_to_truth(chosen, sim.truth, Qh).after.rms_position)
        assert sel_err[-1] < full_err[-1] and sel_geo[-1] < full_geo[-1], (seed, sel_err, full_err, sel_geo, full_geo)
    assert np.mean(sel_err) < 0.97 * np.mean(full_err)  # measured 0.95 (3.11 mm against 3.26 mm)
    assert np.mean(sel_geo) < 0.9 * np.mean(full_geo)  # measured 0.80 (1.38 mm against 1.72 mm)


def test_cross_validated_error_of_a_linear_model_equals_explicit_refits():
    rng = np.random.default_rng(0)
    n, d, p = 20, 3, 4
    J = rng.normal(size=(n * d, p))
    y = J @ rng.normal(size=p) + 0.1 * rng.normal(size=n * d)
    x = np.linalg.lstsq(J, y, rcond=None)[0]
    r = J @ x - y  # residual at the fit to all data, as the calibration defines it (predicted - measured)
    folds = np.arange(n) % 4
    e2 = []
    for f in range(4):
        tr = np.repeat(folds != f, d)
        xf = np.linalg.lstsq(J[tr], y[tr], rcond=None)[0]
        e2 += list(np.sum((J[~tr] @ xf - y[~tr]).reshape(-1, d) ** 2, axis=1))
    rms, se = cv_error(r, J, folds, d)
    assert rms == pytest.approx(np.sqrt(np.mean(e2)), rel=1e-10)
    assert 0 < se < rms


def test_excitation_order_puts_weak_and_duplicated_columns_last():
    rng = np.random.default_rng(1)
    J = rng.normal(size=(60, 5))
    J[:, 1] *= 1e-3  # weakly excited
    J[:, 3] = J[:, 0] + 1e-4 * rng.normal(size=60)  # nearly a copy of an always-estimated column
    always = np.array([True, False, False, False, False])
    order = excitation_order(J, np.ones(5), always)
    assert list(order[:2]) in ([2, 4], [4, 2]) and list(order[2:]) == [1, 3]


def test_report_json_and_plot_show_every_candidate(panda, tmp_path):
    sim = perturbed_robot(panda, 0, tool=TOOL)
    data = backlash_measurements(panda, sim, wrist_poses(panda, 35, 7), 8)
    path = data.to_csv(tmp_path / "m.csv")
    run = calibrate_files("panda", path, tmp_path / "out", holdout=0.2, tool_guess=TOOL, folds=4)
    info = json.loads((tmp_path / "out" / "calibration.json").read_text())
    sel = info["model_selection"]
    assert sel["rule"] == "cv" and sel["folds"] == 4
    assert len(sel["candidates"]) == len(run.result.selection.candidates) > 5
    assert all({"parameters", "training_rms_m", "cv_rms_m"} <= set(c) for c in sel["candidates"])
    assert sel["selected_parameters"] == int(run.result.estimated.sum())
    assert set(sel["dropped"]).isdisjoint(p["name"] for p in info["parameters"])
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## Model selection" in report and "CV RMS mm" in report and report.count("\n| ") >= len(sel["candidates"])
    assert (tmp_path / "out" / "selection.png").stat().st_size > 1000
    with pytest.raises(DataError, match="selection must be one of cv, cv-1se, bic, none"):
        calibrate(panda, data, selection="aic")
