"""Domain randomisation: specs, physical sampling, worlds, scenarios and analysis (no sweeps here)."""

from __future__ import annotations

import dataclasses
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
    late = sc.run(dataclasses.replace(world, latency=4), {"omega": 200.0, "zeta": 0.4})
    assert late.metric > 5 * sc.run(world, {"omega": 200.0, "zeta": 0.4}).metric


def test_tracking_metric_in_one_compiled_pass():
    """The tracking scenario's errors (one compiled pass) against numpy, with NaN and inf entries."""
    from robodyn.randomisation.scenarios import PandaTracking, _tracking_errors

    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(1, 7))
        q_ref, q, tau = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
        for a in (q, tau):
            for _ in range(int(rng.integers(0, 3))):
                a[rng.integers(n), rng.integers(3)] = rng.choice([np.nan, np.inf, -np.inf])
        squares, worst, peak, finite = _tracking_errors(q_ref, q, tau)
        e, applied = q_ref - q, tau[:-1] if n > 1 else tau
        np.testing.assert_allclose(squares, np.einsum("ij,ij->", e, e), rtol=1e-12)
        if np.isfinite(squares):
            assert worst == np.abs(e).max()
        assert (finite == 0.0) == bool(np.isfinite(applied).all())
        if finite == 0.0:
            assert peak == np.abs(applied).max()
    sc = PandaTracking(duration=0.05)
    w = sc.nominal()
    traj, _ = sc.simulate(w)
    out = sc.evaluate(w, traj)
    e = sc._reference.evaluate(traj.t)[0] - traj.q
    assert out.metric == pytest.approx(math.sqrt(np.mean(e**2)), rel=1e-12)
    assert out.extra["max_error_rad"] == np.abs(e).max() and out.extra["peak_torque_nm"] == np.abs(traj.tau[:-1]).max()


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


# ------------------------------------------------------------------ patched models (the runner's fast path)
@pytest.mark.parametrize("scene", ["panda", "incline"])
def test_patched_model_is_the_repacked_model(scene):
    """patched_model rewrites only the changed packed entries: the buffers must be those a full
    Model.replace packs (so the fast path simulates the same plant)."""
    from robodyn.randomisation.world import Payload, patched_model, with_point_payload

    m = robodyn.load("panda") if scene == "panda" else get_scenario("incline")._nominal.model
    rng = np.random.default_rng(3)
    phi = m.inertial * rng.uniform(0.8, 1.2, (m.nbodies, 1))
    joints = 0.0 if m.has_free_joint else 1.0  # a free joint has no friction or armature
    viscous, armature = m.viscous + joints * rng.uniform(0, 0.1, m.nv), m.armature + joints * rng.uniform(0, 0.1, m.nv)
    fast = patched_model(m, inertial=phi, viscous=viscous, armature=armature, gravity=[0.1, 0.0, -9.7])
    full = m.replace(inertial=phi, viscous=viscous, armature=armature, gravity=[0.1, 0.0, -9.7])
    for a, b in zip((fast.packed.mf, fast.packed.mi), (full.packed.mf, full.packed.mi), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)
    assert (fast.packed.fast_path is None) == (full.packed.fast_path is None) and fast.has_inertia == full.has_inertia
    np.testing.assert_array_equal(fast.inertial, full.inertial)
    assert m.packed.mf is not fast.packed.mf and not fast.inertial.flags.writeable
    if scene == "panda":
        q = m.random_configuration(seed=1)
        np.testing.assert_allclose(robodyn.mass_matrix(fast, q), robodyn.mass_matrix(full, q), rtol=1e-12)
        payload = Payload(m.frame_names[-1], 1.7, (0.01, -0.02, 0.05))
        np.testing.assert_allclose(with_point_payload(m, payload).packed.mf,
                                   m.with_payload(payload.frame, payload.mass, payload.com).packed.mf, atol=1e-14)


# ------------------------------------------------------------------ geometry sizes and restitution
def test_geometry_sizes_and_restitution_reach_the_world_and_bounds_are_checked():
    spec = spec_from_dict({"geometry.box.size": {"distribution": "choice", "values": [1.5]},
                           "contact.restitution": {"distribution": "choice", "values": [0.4]}})
    fam = Family(spec, "incline", rigid=True)
    assert set(fam.names) == {"geometry.box.size.x", "geometry.box.size.y", "geometry.box.size.z",
                              "contact.restitution"}
    w = fam.world(0)
    box = next(g for g in w.model.geometries if g.name == "box")
    assert box.size == pytest.approx((0.15, 0.15, 0.15))
    assert w.q0[2] == pytest.approx(0.5 * 0.15 * math.cos(fam.scenario.incline) - 1e-4 * math.cos(fam.scenario.incline),
                                    abs=1e-3)  # finalise rests the larger box on the slope
    assert w.contact_law().restitution == 0.4 and isinstance(w.contact_law(), robodyn.RigidContact)
    with pytest.raises(SpecError, match=r"geometry.box.size.z.*can reach 0 m; it must stay > 0"):
        Family(spec_from_dict({"geometry.box.size.z": {"distribution": "uniform", "low": 0.0, "high": 1.0}}), "incline")
    with pytest.raises(SpecError, match=r"contact.restitution.*can reach 1.2; it must stay <= 1"):
        Family(spec_from_dict({"contact.restitution": {"distribution": "uniform", "low": 0.0, "high": 1.2}}), "incline",
               rigid=True)
    with pytest.raises(SpecError, match=r"restitution is the rigid contact law's.*soft contact.*rigid=True"):
        Family(spec_from_dict({"contact.restitution": {"distribution": "uniform", "low": 0.0, "high": 0.5}}), "incline")


# ------------------------------------------------------------------ models drawn from an identification
def _identification(tmp_path, noise: float = 0.002, samples: int = 400):
    """A synthetic identification of the Panda (inertial parameters and friction) whose estimate is
    the base projection of a physical model well inside the physical cone, with the least-squares
    covariance of `samples` random states at torque noise `noise` (N m), written as parameters.json."""
    import json

    from robodyn.identification import IdentificationResult, find_base_parameters, parameters_json
    from robodyn.identification.estimators import base_regressor

    m = robodyn.load("panda")
    base = find_base_parameters(m, friction=True)
    rng = np.random.default_rng(5)
    q = m.random_configuration(samples, seed=rng)
    v, a = rng.normal(size=(samples, 7)), rng.normal(size=(samples, 7))
    W = base_regressor(m, base, q, v, a).reshape(-1, base.count)
    cov = noise**2 * np.linalg.inv(W.T @ W)
    x = np.concatenate([m.inertial.reshape(-1) * 1.05, np.full(7, 0.5), np.full(7, 1.0)])  # friction well above 0
    phi_b = base.from_standard(x)
    result = IdentificationResult("ols", m, base, phi_b, np.sqrt(np.diag(cov)), 1.0, np.zeros(7), np.zeros(7),
                                  samples, covariance=cov)
    path = tmp_path / "parameters.json"
    path.write_text(json.dumps(parameters_json(result)))
    return m, result, path


def test_identified_family_has_the_identifications_base_covariance(tmp_path):
    from robodyn.randomisation.identified import Identified

    m, result, path = _identification(tmp_path)
    spec = parse_spec(f'seed = 4\n[parameters."payload.mass"]\ndistribution = "uniform"\nlow = 0.5\nhigh = 1.5\n\n'
                      f'[identified]\nparameters = "{path.name}"\nsteps = 5\n', str(tmp_path / "spec.toml"))
    fam = Family(spec, "panda-tracking")
    assert fam.names[0] == "payload.mass" and fam.names[-1] == f"identified.pc{result.base.count - 1}"
    ident = spec.identified
    n = 150
    draws = [fam.realisation(i) for i in range(n)]
    post = spec.identified.posterior(fam.nominal.model)
    assert all(np.all(d.x[post.positive] > 0) for d in draws) and len(post.positive) == 14  # friction >= 0
    for d in draws[:20]:  # every drawn body physical, and the base projection is what the scores say
        assert not any(physical_violations(phi) for phi in d.inertial)
        np.testing.assert_allclose(ident.whitened(ident.base_of(d.x)), d.scores, atol=1e-9)
    z = np.array([d.scores for d in draws])
    var = np.var(z, axis=0, ddof=1)  # the family's base covariance along Sigma's principal axes, over Sigma's
    err = math.sqrt(2.0 / (n - 1))  # the sampling error of one variance ratio
    assert abs(np.median(var) - 1.0) < 3 * err / math.sqrt(8), np.median(var)
    assert np.all(np.abs(var - 1.0) < 4.5 * err), (var.min(), var.max())
    assert np.abs(z.mean(axis=0)).max() < 4.5 / math.sqrt(n)
    assert np.all(np.abs(np.corrcoef(z.T) - np.eye(len(var)))[np.triu_indices(len(var), 1)] < 5 / math.sqrt(n))
    # the world: the drawn inertias plus the spec's payload; replayable from (seed, index)
    w = fam.world(3)
    np.testing.assert_array_equal(w.model.inertial, draws[3].inertial)
    np.testing.assert_array_equal(Family(spec, "panda-tracking").world(3).model.inertial, draws[3].inertial)
    assert w.plant.total_mass == pytest.approx(w.model.total_mass + fam.values(3)[0])
    assert np.isfinite(fam.scenario.run(w).metric)
    np.testing.assert_allclose(w.model.viscous, np.maximum(draws[3].x[[result.base.names.index(f"{j}.viscous")
                                                                        for j in m.joint_names]], 0))
    widened = Identified.from_dict(spec.widened(2.0).identified.to_dict())
    assert widened.scale == 2.0 and widened.digest != ident.digest


def _body(m, c, spread):
    """Standard parameters of a body of mass m, centre of mass c, second moments m * spread about it."""
    S = m * np.diag(spread) + m * np.outer(c, c)
    I = np.trace(S) * np.eye(3) - S
    return np.array([m, *(m * np.asarray(c)), I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]])


def test_exact_hmc_draws_the_truncated_gaussian():
    """The chain's law against exact draws (rejection) of a Gaussian on two bodies' 20 parameters
    restricted to physical bodies and to two half-spaces, where about 1 % of its mass is."""
    from robodyn.model.inertia import pseudo_inertia
    from robodyn.randomisation.exact_hmc import chain, inside

    E = pseudo_inertia(np.eye(10))
    rng = np.random.default_rng(0)
    mu = np.concatenate([_body(1.0, (0.05, 0.0, 0.02), (1e-3, 4e-4, 5e-5)), _body(0.5, (0.0, 0.1, 0.0), (1e-4, 3e-3, 1e-4))])
    sd = 0.3 * np.tile([0.05, 0.005, 0.005, 0.005, 3e-4, 1e-4, 3e-4, 1e-4, 1e-4, 3e-4], 2)
    A = 2.4e-5 * rng.normal(size=(20, 20))
    F = np.linalg.cholesky(np.diag(sd**2) + A @ A.T)  # x = mu + F z, z ~ N(0, I) before the restriction
    G = np.ascontiguousarray(np.einsum("kij,bkp->bijp", E, F.reshape(2, 10, 20)).reshape(32, 20))
    J0 = np.einsum("kij,bk->bij", E, mu.reshape(2, 10))
    H = np.ascontiguousarray(rng.normal(size=(2, 20)))
    h0 = np.array([1.5, 1.0])
    Z = rng.standard_normal((200_000, 20))
    J = J0 + (Z @ G.T).reshape(-1, 2, 4, 4)
    exact = Z[np.all(np.linalg.eigvalsh(J)[..., 0] > 0, axis=1) & np.all(h0 + Z @ H.T > 0, axis=1)]
    assert 0.005 < len(exact) / len(Z) < 0.1
    z, stats, n = exact[0].copy(), np.zeros(3, dtype=np.int64), 8000
    draws = np.empty((n, 20))
    for k, v in enumerate(rng.standard_normal((n, 1, 20))):
        draws[k] = chain(z, v, math.pi / 2, G, G @ G.T, J0, H, h0, H @ G.T, H @ H.T, stats)
    assert stats[1] == 0 and stats[0] > n  # nothing abandoned; the chain met the boundaries
    assert all(inside(J0, G, h0, H, d) for d in draws[::50])
    for stat in (lambda a: a.mean(axis=0), lambda a: a.var(axis=0)):
        err = [np.array([stat(b) for b in np.array_split(a, 40)]).std(axis=0, ddof=1) / math.sqrt(40)
               for a in (draws, exact)]  # batch means: the chain's draws are correlated
        assert np.all(np.abs(stat(draws) - stat(exact)) < 4.5 * np.hypot(*err))


def test_identified_spec_errors_name_key_and_line(tmp_path):
    _, _, path = _identification(tmp_path, samples=100)
    where = str(tmp_path / "spec.toml")
    with pytest.raises(SpecError, match=r"spec.toml:1: \[identified\]: unknown key 'step'.*'steps'"):
        parse_spec(f'[identified]\nparameters = "{path.name}"\nstep = 3\n', where)
    with pytest.raises(SpecError, match=r"\[identified\].*parameters file not found.*nothere.json"):
        parse_spec('[identified]\nparameters = "nothere.json"\n', where)
    with pytest.raises(SpecError, match=r'use design = "random", not \'saltelli\''):
        parse_spec(f'design = "saltelli"\n[identified]\nparameters = "{path.name}"\n', where)
    spec = parse_spec(f'[parameters."mass.panda_link3"]\ndistribution = "uniform"\nlow = 0.9\nhigh = 1.1\n'
                      f'[identified]\nparameters = "{path.name}"\n', where)
    with pytest.raises(SpecError, match=r"line 1.*'mass.panda_link3'.*takes its inertial parameters from \[identified\]"):
        Family(spec, "panda-tracking")


def test_sobol_rng_is_deprecated_for_seed():
    rng = np.random.default_rng(0)
    A, B = rng.random((40, 2)), rng.random((40, 2))
    f = lambda x: x[:, 0] + x[:, 1] ** 2  # noqa: E731
    AB = np.stack([f(np.column_stack([B[:, 0], A[:, 1]])), f(np.column_stack([A[:, 0], B[:, 1]]))], axis=1)
    new = sobol_indices(f(A), f(B), AB, seed=np.random.default_rng(7), bootstrap=50)
    with pytest.warns(DeprecationWarning, match="rng= is deprecated.*seed="):
        old = sobol_indices(f(A), f(B), AB, rng=np.random.default_rng(7), bootstrap=50)
    for a, b in zip(new, old, strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(robodyn.RobodynError, match="give seed= only"):
        sobol_indices(f(A), f(B), AB, seed=3, rng=np.random.default_rng(7), bootstrap=50)
