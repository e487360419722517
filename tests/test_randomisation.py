"""Domain randomisation: specs, physical sampling, worlds, scenarios and analysis (no sweeps here)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import robodyn
from robodyn.model.inertia import physical_violations
from robodyn.randomisation import Family, SpecError, SweepResult, get_scenario, parse_spec, spec_from_dict
from robodyn.randomisation.analysis import sensitivity, sobol_indices, spearman, success_by_parameter
from robodyn.randomisation.sampling import from_log_cholesky, log_cholesky, uniforms
from robodyn.randomisation.scenarios import Delayed, Incline

UNIFORM = {"distribution": "uniform", "low": 0.8, "high": 1.2}


# ------------------------------------------------------------------ physical sampling
def test_log_cholesky_round_trip_and_every_theta_is_physical():
    model = robodyn.load("panda")
    for phi in model.inertial:
        if phi[0] > 0:
            theta = log_cholesky(phi)
            np.testing.assert_allclose(from_log_cholesky(theta), phi, rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(theta[7:], phi[1:4] / phi[0], atol=1e-12)  # t is the centre of mass
    rng = np.random.default_rng(0)
    for _ in range(300):  # wide random coordinates, no rejection: every one a rigid body
        theta = rng.normal(0.0, 2.0, 10)
        phi = from_log_cholesky(theta)
        assert not physical_violations(phi, tol=1e-7), theta
        assert phi[0] == pytest.approx(math.exp(2 * theta[0]))


def test_sampled_panda_inertias_are_physical_and_masses_scale():
    spec = spec_from_dict({"mass.*": UNIFORM, "inertia.*": {"distribution": "normal", "mean": 0.0, "std": 0.3},
                           "com.panda_link7": {"distribution": "uniform", "low": -0.02, "high": 0.02}}, seed=5)
    fam = Family(spec, "panda-tracking")
    nominal = fam.nominal.model
    for i in range(10):
        world = fam.world(i)
        values = dict(zip(fam.names, fam.values(i), strict=True))
        for b, name in enumerate(nominal.body_names):
            assert not physical_violations(world.model.inertial[b]), (i, name)
            if f"mass.{name}" in values:
                assert world.model.inertial[b, 0] == pytest.approx(values[f"mass.{name}"] * nominal.inertial[b, 0])
        b7 = nominal.body_id("panda_link7")
        com = world.model.inertial[b7, 1:4] / world.model.inertial[b7, 0]
        nominal_com = nominal.inertial[b7, 1:4] / nominal.inertial[b7, 0]
        np.testing.assert_allclose(com - nominal_com, [values[f"com.panda_link7.{a}"] for a in "xyz"], atol=1e-12)


# ------------------------------------------------------------------ spec parsing and validation
def test_distributions_follow_their_laws():
    rng = np.random.default_rng(1)
    u = rng.random(20000)
    spec = parse_spec("""
[parameters."mass.box"]
distribution = "log-uniform"
low = 0.5
high = 2.0
[parameters."geometry.box.mu"]
distribution = "truncated-normal"
mean = 0.5
std = 0.2
low = 0.3
high = 0.6
[parameters.latency]
distribution = "choice"
values = [0, 1, 3]
weights = [1, 1, 2]
""")
    logu, tn, choice = (p.distribution.ppf(u) for p in spec.parameters)
    assert logu.min() >= 0.5 and logu.max() <= 2.0
    assert np.mean(np.log(logu)) == pytest.approx(0.0, abs=0.02)  # symmetric in log
    assert tn.min() >= 0.3 and tn.max() <= 0.6
    assert np.mean(tn) < 0.5  # the truncation at 0.6 pulls the mean below 0.5
    assert np.mean(choice == 3) == pytest.approx(0.5, abs=0.02)
    assert set(np.unique(choice)) == {0.0, 1.0, 3.0}


def test_spec_errors_name_key_line_and_nearest():
    with pytest.raises(SpecError, match=r"<spec>:3: .*'mass.box'.*unknown key 'distribtion'.*'distribution'"):
        parse_spec('seed = 1\n\n[parameters."mass.box"]\ndistribtion = "uniform"\nlow = 1\nhigh = 2\n')
    with pytest.raises(SpecError, match=r"<spec>:1: unknown key 'sede'.*'seed'"):
        parse_spec("sede = 1\n")
    with pytest.raises(SpecError, match="not valid TOML.*line 2"):
        parse_spec("seed = 1\n[parameters\n")
    with pytest.raises(SpecError, match="changes nothing"):
        parse_spec("seed = 3\n")
    with pytest.raises(SpecError, match="low 2 is above high 1"):
        parse_spec('[parameters."mass.box"]\ndistribution = "uniform"\nlow = 2\nhigh = 1\n')


def test_unknown_parameter_suggests_the_nearest():
    spec = parse_spec('[parameters."mass.panda_lnk3"]\ndistribution = "uniform"\nlow = 0.9\nhigh = 1.1\n')
    with pytest.raises(SpecError, match=r"line 1.*unknown parameter 'mass.panda_lnk3'.*'mass.panda_link3'"):
        Family(spec, "panda-tracking")
    with pytest.raises(SpecError, match="unknown scenario 'panda-trackng'.*'panda-tracking'"):
        get_scenario("panda-trackng")


def test_non_physical_bounds_are_refused_before_any_run():
    with pytest.raises(SpecError, match=r"'mass.box'.*normal.*can reach -inf kg; it must stay > 0"):
        Family(spec_from_dict({"mass.box": {"distribution": "normal", "mean": 1.0, "std": 0.2}}), "incline")
    with pytest.raises(SpecError, match=r"mass.panda_link3.*can reach -1.77\d* kg"):
        Family(spec_from_dict({"mass.panda_link3": {"distribution": "uniform", "low": -5.0, "high": 1.0,
                                                    "mode": "add"}}), "panda-tracking")
    with pytest.raises(SpecError, match="geometry.box.mu.*must stay >= 0"):
        Family(spec_from_dict({"geometry.box.mu": {"distribution": "uniform", "low": -0.1, "high": 0.5}}), "incline")
    with pytest.raises(SpecError, match="changes nothing: scaling a nominal 0"):
        Family(spec_from_dict({"coulomb.*": {**UNIFORM, "mode": "scale"}}), "panda-tracking")
    with pytest.raises(SpecError, match="inertia.box.d1' takes mode add"):
        Family(spec_from_dict({"inertia.box": {**UNIFORM, "mode": "scale"}}), "incline")


def test_contact_stiffness_beyond_the_advisors_stable_step_is_refused():
    spec = spec_from_dict({"contact.stiffness": {"distribution": "uniform", "low": 1.0, "high": 400.0}})
    with pytest.raises(SpecError, match=r"soft contact is unstable.*stable step of .* s, the scenario steps at 0.0005"):
        Family(spec, "incline")
    Family(spec_from_dict({"contact.stiffness": {"distribution": "uniform", "low": 0.5, "high": 2.0}}), "incline")


# ------------------------------------------------------------------ designs and worlds
def test_worlds_replay_from_seed_and_index_and_saltelli_blocks():
    spec = spec_from_dict({"geometry.box.mu": {"distribution": "uniform", "low": 0.2, "high": 0.6},
                           "mass.box": UNIFORM}, seed=9, design="saltelli")
    fam = Family(spec, "incline")
    assert fam.size(10) == 12  # blocks of d + 2 = 4
    np.testing.assert_array_equal(fam.values(6), Family(spec, "incline").values(6))
    A, B, AB0, AB1 = (uniforms(9, 4 + j, 2, "saltelli") for j in range(4))
    np.testing.assert_array_equal(AB0, [B[0], A[1]])
    np.testing.assert_array_equal(AB1, [A[0], B[1]])
    assert not np.allclose(A, B)


def test_world_parameters_reach_the_plant():
    spec = spec_from_dict({
        "geometry.box.mu": {"distribution": "choice", "values": [0.3]},
        "pose.box.yaw": {"distribution": "choice", "values": [0.5]},
        "gravity.z": {"distribution": "choice", "values": [-1.0]},
        "scenario.incline": {"distribution": "choice", "values": [0.25]},
        "contact.damping": {"distribution": "choice", "values": [2.0]},
        "noise.q": {"distribution": "choice", "values": [1e-4]}})
    fam = Family(spec, "incline")
    w = fam.world(0)
    box = next(g for g in w.model.geometries if g.name == "box")
    assert box.friction == 0.3
    assert w.model.gravity[2] == pytest.approx(-10.81)
    assert w.data["incline"] == 0.25 and w.contact.damping == 100.0 and w.noise.q == 1e-4
    plane = next(g for g in w.model.geometries if g.kind == "plane")
    assert plane.placement[0, 2] == pytest.approx(math.sin(0.25))


def test_payload_latency_and_torque_limits():
    spec = spec_from_dict({"payload.mass": {"distribution": "choice", "values": [2.5]},
                           "latency": {"distribution": "choice", "values": [2]},
                           "torque_limit.panda_joint1": {"distribution": "choice", "values": [0.5]}})
    fam = Family(spec, "panda-tracking")
    w = fam.world(0)
    assert w.latency == 2 and w.torque_limits[0] == pytest.approx(43.5)
    assert w.plant.total_mass == pytest.approx(fam.nominal.model.total_mass + 2.5)


# ------------------------------------------------------------------ scenarios
def test_delayed_controller_without_latency_is_the_compiled_one():
    sc = get_scenario("panda-tracking")
    world = sc._nominal
    compiled, _ = sc.simulate(world)
    ctrl = Delayed(sc.controller(), sc.reference(world), world.q0, 7, 0, world.dt, world.duration)
    python = robodyn.simulate(world.plant, ctrl, world.q0, None, world.duration, world.dt, friction=True)
    np.testing.assert_allclose(python.q, compiled.q, atol=1e-12)
    late = sc.run(world.__class__(**{**world.__dict__, "latency": 4}), {"omega": 200.0, "zeta": 0.4})
    assert late.metric > 5 * sc.run(world, {"omega": 200.0, "zeta": 0.4}).metric


@pytest.mark.parametrize("mu, slides", [(0.2, True), (0.6, False)])
def test_incline_agrees_with_tan_theta(mu, slides):
    sc = Incline(incline_deg=20.0)
    spec = spec_from_dict({"geometry.box.mu": {"distribution": "choice", "values": [mu]}})
    out = sc.run(Family(spec, sc).world(0))
    assert out.success and bool(out.extra["slides"]) == slides
    if slides:  # the slide distance is that of a block under g (sin - mu cos) within 15 %
        a = 9.81 * (math.sin(sc.incline) - mu * math.cos(sc.incline))
        assert out.metric == pytest.approx(0.5 * a * sc.duration**2, rel=0.15)


# ------------------------------------------------------------------ analysis on synthetic results
def _synthetic(design: str, n: int, f) -> SweepResult:
    d = 3
    rows = np.array([uniforms(4, i, d, design) for i in range(n)])
    m = f(rows)
    cols = {"index": np.arange(n), "metric": m, "success": m < 0.5, "failed": np.zeros(n, bool),
            "world_seed": np.arange(n)}
    cols.update({f"p{j}": rows[:, j] for j in range(d)})
    meta = {"parameters": ["p0", "p1", "p2"], "design": design, "n": n, "metric": "f", "scenario": "synthetic",
            "seed": 4}
    return SweepResult(cols, meta, Path("."))


def test_sobol_first_order_of_a_known_function():
    # f = x0 + 0.3 x1 (x ~ U(0, 1)): S0 = 1 / 1.09, S1 = 0.09 / 1.09, S2 = 0
    res = _synthetic("saltelli", 5 * 1500, lambda x: x[:, 0] + 0.3 * x[:, 1])
    rows = {r.parameter: r for r in sensitivity(res)}
    assert rows["p0"].sobol == pytest.approx(1 / 1.09, abs=0.08)
    assert rows["p1"].sobol == pytest.approx(0.09 / 1.09, abs=0.04)
    assert rows["p2"].sobol == 0.0 and rows["p2"].total == 0.0  # f ignores x2: exactly zero
    assert rows["p0"].sobol_low < 1 / 1.09 < rows["p0"].sobol_high
    assert rows["p0"].total == pytest.approx(1 / 1.09, abs=0.03)
    assert [r.parameter for r in sensitivity(res)][0] == "p0"


def test_spearman_and_success_by_parameter():
    res = _synthetic("random", 400, lambda x: x[:, 1] - 0.2 * x[:, 2])
    rho = {s.parameter: s.spearman for s in spearman(res)}
    assert rho["p1"] > 0.9 and rho["p2"] < -0.1 and abs(rho["p0"]) < 0.15
    bins = success_by_parameter(res, "p1", bins=4)
    assert bins[0].rate > 0.95 and bins[-1].rate < 0.05
    assert all(b.ci_low <= b.rate <= b.ci_high for b in bins)
    assert sum(b.n for b in bins) == 400


def test_bootstrap_interval_shrinks_with_more_blocks():
    rng = np.random.default_rng(0)
    widths = []
    for K in (50, 800):
        A, B = rng.random((K, 2)), rng.random((K, 2))
        f = lambda x: x[:, 0] ** 2 + x[:, 1]  # noqa: E731
        AB = np.stack([f(np.column_stack([B[:, 0], A[:, 1]])), f(np.column_stack([A[:, 0], B[:, 1]]))], axis=1)
        _, ci, _, _ = sobol_indices(f(A), f(B), AB, bootstrap=200)
        widths.append(ci[1, 0] - ci[0, 0])
    assert widths[1] < 0.5 * widths[0]


def test_widened_spec_is_recorded_as_widened():
    """Workers and replays rebuild a spec from its recorded TOML: the widened family must be in it."""
    from robodyn.randomisation import parse_spec

    spec = spec_from_dict({"mass.*": {"distribution": "uniform", "low": 0.9, "high": 1.1, "mode": "scale"},
                           "latency": {"distribution": "choice", "values": [0, 1, 2]}}, seed=3)
    wide = spec.widened(2.0)
    again = parse_spec(wide.source)
    assert again.seed == wide.seed != spec.seed
    for p, q in zip(wide.parameters, again.parameters, strict=True):
        assert p.name == q.name and p.mode == q.mode
        assert p.distribution.kind == q.distribution.kind
        for k, v in p.distribution.args.items():
            np.testing.assert_allclose(np.asarray(v, float), np.asarray(q.distribution.args[k], float))
    low, high = again.parameters[0].distribution.args["low"], again.parameters[0].distribution.args["high"]
    assert (low, high) == pytest.approx((0.8, 1.2))
