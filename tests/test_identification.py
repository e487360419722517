"""Identification: base parameters, estimators on simulated data with known parameters, the
physically consistent fit, excitation design, the shared Panda log, files and bad input."""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import robodyn
from robodyn.errors import DataError
from robodyn.identification import (
    OLS,
    WLS,
    IdentificationWarning,
    MotionLog,
    PhysicallyConsistent,
    Regularized,
    design_excitation,
    find_base_parameters,
    identify,
    is_physical,
    load_log,
    prepare,
)
from robodyn.identification.estimators import accumulate
from robodyn.identification.excitation import ExcitationLimits, random_excitation, regressor_condition

#: the shared simulated Panda log with a real log's artefacts (a copy of ../shared/data; see its README)
DATA = Path(__file__).resolve().parent / "data" / "panda-sim-excitation"
PANDA = robodyn.load("panda")


@pytest.mark.parametrize("name,count", [("panda", 43), ("ur5", 36), ("puma560", 36)])
def test_base_parameter_counts(name, count):
    model = robodyn.load(name)
    assert find_base_parameters(model).count == count
    assert find_base_parameters(model, friction=True, offset=True).count == count + 3 * model.nv


def test_base_parameters_are_invariant_under_reparametrisation():
    base = find_base_parameters(PANDA)
    phi = PANDA.inertial_parameters()
    other = phi + base.null_space() @ np.random.default_rng(0).normal(size=len(base.dependent))
    np.testing.assert_allclose(base.from_standard(other), base.from_standard(phi), atol=1e-12)
    Q = PANDA.random_configuration(20, seed=1)
    V, A = np.random.default_rng(2).normal(size=(2, 20, 7))
    tau = lambda p: robodyn.inverse_dynamics(PANDA.with_inertial_parameters(p), Q, V, A, friction=False, armature=False)  # noqa: E731
    np.testing.assert_allclose(tau(other), tau(phi), atol=1e-10)
    # and the base regressor times the base parameters is the torque
    W = base.base_regressor(robodyn.joint_torque_regressor(PANDA, Q, V, A))
    np.testing.assert_allclose(W @ base.from_standard(phi), tau(phi), atol=1e-10)
    # parameters reported as moving no torque really do not
    for name in base.unidentifiable():
        p = phi.copy()
        p[base.names.index(name)] += 0.3
        np.testing.assert_allclose(tau(p), tau(phi), atol=1e-10)


def true_robot(model, seed=3):
    from robodyn.identification.demo import perturbed_plant

    return perturbed_plant(model, seed)


def synthetic_log(plant, reference, duration, rng, rate=1000.0, noise=0.01, bits=20, offsets=None):
    """A log of the plant following `reference` exactly: quantised positions, 1 % torque noise."""
    t = np.arange(0.0, duration, 1.0 / rate)
    q, v, a = reference.evaluate(t)
    tau = robodyn.inverse_dynamics(plant, q, v, a, friction=True, armature=False)
    if offsets is not None:
        tau += offsets
    tau += rng.normal(size=tau.shape) * noise * np.sqrt(np.mean(tau**2, axis=0))
    step = 2 * np.pi / 2**bits
    return MotionLog(t, np.round(q / step) * step, None, tau, plant.joint_names, "synthetic")


@pytest.fixture(scope="module")
def simulated():
    """The UR5 with hidden parameters followed along an optimised excitation, fitted by OLS."""
    model = robodyn.load("ur5")
    plant = true_robot(model)
    rng = np.random.default_rng(4)
    ex = design_excitation(model, period=10.0, harmonics=4, restarts=1, max_iterations=4, seed=1)
    offsets = rng.uniform(-0.3, 0.3, model.nv)
    log = synthetic_log(plant, ex.reference, 20.0, rng, offsets=offsets)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        samples = prepare(log, cutoff=15.0, decimate=5, min_speed=0.05)
        ols = OLS(model).fit(samples)
    return model, plant, offsets, samples, ols, ex


def test_ols_recovers_well_excited_base_parameters(simulated):
    model, plant, offsets, samples, ols, _ = simulated
    res = ols.result_
    full = np.concatenate([plant.inertial_parameters(), plant.viscous, plant.coulomb, offsets])
    truth = res.base.from_standard(full)
    err = res.phi_b - truth
    well = res.relative_std < 0.5  # percent: three standard deviations within 1.5 %
    assert well.sum() >= 6
    assert np.all(np.abs(err[well]) < 0.01 * np.abs(truth[well]))
    # %sigma is honest: the errors are of the size of the reported standard deviations
    z = err / res.std
    assert np.mean(np.abs(z) < 3.0) > 0.9
    assert 0.3 < np.sqrt(np.mean(z**2)) < 3.0
    # the full covariance: its diagonal is the reported variance, and the errors whiten with it
    np.testing.assert_allclose(np.sqrt(np.diag(res.covariance)), res.std, rtol=1e-12)
    np.testing.assert_allclose(np.diag(res.correlation), 1.0, rtol=1e-12)
    whitened = np.linalg.solve(np.linalg.cholesky(res.covariance), err)
    assert 0.3 < np.sqrt(np.mean(whitened**2)) < 3.0
    # friction, recovered too
    for j, name in enumerate(model.joint_names):
        assert abs(res.friction[name]["coulomb"] - plant.coulomb[j]) < 0.05
        assert abs(res.friction[name]["offset"] - offsets[j]) < 0.05


def test_physically_consistent_fit_is_physical_and_predicts_as_well(simulated):
    model, plant, offsets, samples, ols, _ = simulated
    fit, held = samples.split(0.7)
    unconstrained = OLS(model, base=ols.base).fit(fit)
    physical = PhysicallyConsistent(model, base=ols.base).fit(fit)
    standard = physical.result_.standard[: 10 * model.nbodies]
    assert is_physical(standard)
    assert robodyn.Model.validate(physical.result_.identified_model()) == []
    e_free = np.sqrt(np.mean((unconstrained.predict(held) - held.tau) ** 2))
    e_phys = np.sqrt(np.mean((physical.predict(held) - held.tau) ** 2))
    assert e_phys <= 1.05 * e_free


def test_weighted_and_regularised_fits(simulated):
    model, plant, offsets, samples, ols, _ = simulated
    wls = WLS(model, base=ols.base).fit(samples)
    assert np.all(wls.score(samples) < 0.1)
    # WLS minimises the residuals weighted by 1 / sigma_j: no other fit does better on that measure
    w = 1.0 / wls.joint_sigma_
    weighted = lambda est: np.sum(((samples.tau - est.predict(samples)) * w * samples.weights) ** 2)  # noqa: E731
    assert weighted(wls) <= weighted(ols) * (1 + 1e-9)
    # with few samples, the prior holds the estimate near the CAD values where the data are weak
    prior_b = ols.base.from_standard(np.concatenate([model.inertial_parameters(), model.viscous, model.coulomb,
                                                     np.zeros(6)]))
    few = samples.select(np.arange(len(samples)) < 30)  # too little motion to excite every parameter
    with pytest.raises(robodyn.DataError, match="do not excite"):
        OLS(model, base=ols.base).fit(few)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        weak = samples.select(np.arange(len(samples)) < 1500)
        free = OLS(model, base=ols.base).fit(weak).result_.phi_b
        reg = Regularized(model, base=ols.base, strength=1e-2).fit(weak).result_.phi_b
        filled = Regularized(model, base=ols.base, strength=1e-2).fit(few).result_
    assert np.linalg.norm(reg - prior_b) < np.linalg.norm(free - prior_b)
    assert np.all(np.isfinite(filled.phi_b)) and any("prior decides" in w for w in filled.warnings)


def test_chunked_accumulation_equals_one_solve(simulated):
    model, _, _, samples, ols, _ = simulated
    a, b = accumulate(model, ols.base, samples, chunk=137), accumulate(model, ols.base, samples, chunk=100_000, robust=True)
    np.testing.assert_allclose(a.R.T @ a.R, b.R.T @ b.R, rtol=1e-9, atol=1e-9 * np.abs(b.R.T @ b.R).max())
    np.testing.assert_allclose(a.R.T @ a.z, b.R.T @ b.z, rtol=1e-9, atol=1e-9 * np.abs(b.R.T @ b.z).max())
    np.testing.assert_allclose(a.rss, b.rss, rtol=1e-7)


def test_optimised_excitation_beats_random_fivefold(simulated):
    model, _, _, _, ols, ex = simulated
    assert ex.condition * 5 <= ex.random_condition
    limits = ExcitationLimits.of(model)
    ex.reference.check_limits(limits.lower, limits.upper, limits.velocity, limits.acceleration)
    q0, v0, a0 = ex.reference.evaluate(0.0)
    np.testing.assert_allclose(v0, 0.0, atol=1e-12)
    np.testing.assert_allclose(a0, 0.0, atol=1e-12)  # starts (and, periodic, ends) at rest
    rng = np.random.default_rng(9)
    rand = [regressor_condition(model, ex.base, random_excitation(model, q0, 10.0, 4, limits, rng)) for _ in range(7)]
    assert np.median(rand) > 5 * regressor_condition(model, ex.base, ex.reference)


def test_shared_panda_log_end_to_end(tmp_path):
    truth = json.loads((DATA / "truth.json").read_text())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        run = identify(PANDA, DATA / "log.csv.gz", method="physical", out_dir=tmp_path)
    assert run.fit_samples.info["stale_rows"] > 1000  # the log's repeated rows were found and dropped
    true_model = PANDA.with_inertial_parameters(truth["standard_parameters"])
    fr = truth["friction"]
    s = run.fit_samples
    tau_true = robodyn.inverse_dynamics(true_model, s.q, s.v, s.a, friction=False, armature=False)
    tau_true += (np.array([fr[j]["viscous"] for j in PANDA.joint_names]) * s.v
                 + np.array([fr[j]["coulomb"] for j in PANDA.joint_names]) * np.sign(s.v)
                 + np.array([fr[j]["offset"] for j in PANDA.joint_names]))
    pred = run.result.predict(s.q, s.v, s.a)
    assert np.sqrt(np.mean((pred - tau_true) ** 2)) / np.sqrt(np.mean(tau_true**2)) < 0.0015
    for j in PANDA.joint_names:
        assert abs(run.result.friction[j]["coulomb"] - fr[j]["coulomb"]) < 0.05
    # the files
    params = json.loads((tmp_path / "parameters.json").read_text())
    assert len(params["base_parameters"]) == 64 and params["physically_consistent"] is True
    assert set(params["friction"]["panda_joint3"]) == {"viscous", "coulomb", "offset"}
    assert len(params["standard_parameters"]) == 70
    cov = np.array(params["base_parameter_covariance"])
    assert cov.shape == (64, 64) and np.allclose(cov, cov.T)
    model = robodyn.Model.from_urdf(tmp_path / "model.urdf")
    np.testing.assert_allclose(model.inertial_parameters(), params["standard_parameters"], rtol=1e-9, atol=1e-12)
    assert "## Base parameters" in (tmp_path / "report.md").read_text()
    assert (tmp_path / "torques_validation.png").read_bytes()[:4] == b"\x89PNG"


def write_log(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n")
    return path


def panda_log_rows(n=300, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    q = PANDA.named_configurations["home"] + 0.1 * np.sin(t[:, None] * np.arange(1, 8))
    tau = rng.normal(size=(n, 7))
    header = ["t"] + [f"q_{j}" for j in PANDA.joint_names] + [f"tau_{j}" for j in PANDA.joint_names]
    return header, np.column_stack([t, q, tau])


def test_bad_logs_name_the_problem(tmp_path):
    header, rows = panda_log_rows()
    bad_time = rows.copy()
    bad_time[50, 0] = bad_time[48, 0]
    with pytest.raises(robodyn.DataError, match=r"time does not increase at rows 51 \(t = 0.049 then 0.048 s\)"):
        load_log(PANDA, write_log(tmp_path / "a.csv", header, bad_time))
    with pytest.raises(robodyn.DataError, match=r"missing torque columns \['tau_panda_joint7'\]"):
        load_log(PANDA, write_log(tmp_path / "b.csv", header[:-1], rows[:, :-1]))
    lines = (tmp_path / "b.csv").read_text().splitlines()
    lines[10] += ",3.0"
    (tmp_path / "c.csv").write_text("\n".join(lines))
    with pytest.raises(robodyn.DataError, match=r"data row 10 has 15 fields, the header 14"):
        load_log(PANDA, tmp_path / "c.csv", columns={"tau_panda_joint7": "tau_panda_joint6"})
    nan = rows.copy()
    nan[[7, 19], 3] = np.nan
    with pytest.warns(IdentificationWarning, match=r"dropped 2 rows with NaN or inf: rows 8, 20"):
        assert len(load_log(PANDA, write_log(tmp_path / "d.csv", header, nan))) == len(rows) - 2
    units = rows.copy()
    units[:, 8:] *= 1000.0
    units[:, 8] += 90_000.0
    with pytest.raises(robodyn.DataError, match=r"torques of 'panda_joint1' reach .* not in N m"):
        load_log(PANDA, write_log(tmp_path / "e.csv", header, units))
    degrees = rows.copy()
    degrees[:, 1:8] = np.degrees(degrees[:, 1:8]) * 100
    with pytest.raises(robodyn.DataError, match=r"positions of 'panda_joint\d' reach .*\(degrees or encoder counts\?\)"):
        load_log(PANDA, write_log(tmp_path / "f.csv", header, degrees))
    with pytest.raises(robodyn.DataError, match=r"only 5 samples"):
        load_log(PANDA, write_log(tmp_path / "g.csv", header, rows[:5]))


def test_rank_deficient_data_are_never_reported_as_a_fit():
    model = robodyn.load("ur5")
    t = np.arange(0.0, 5.0, 1e-3)
    q = np.zeros((len(t), 6))
    q[:, 1] = 0.3 * np.sin(2 * t)  # only one joint moves
    tau = robodyn.inverse_dynamics(model, q, np.gradient(q, t, axis=0), np.gradient(np.gradient(q, t, axis=0), t, axis=0))
    samples = prepare(MotionLog(t, q, None, tau, model.joint_names))
    with pytest.raises(robodyn.DataError, match=r"do not excite all \d+ base parameters .* no fit reported"):
        OLS(model).fit(samples)


def test_currents_with_torque_constants(tmp_path):
    header, rows = panda_log_rows()
    kt = np.linspace(0.5, 1.1, 7)
    currents = rows.copy()
    currents[:, 8:] /= kt
    header_i = header[:8] + [f"current_{j}" for j in PANDA.joint_names]
    log = load_log(PANDA, write_log(tmp_path / "i.csv", header_i, currents), torque_constants=kt)
    np.testing.assert_allclose(log.tau, rows[:, 8:], atol=1e-9)


def test_compressed_logs_read_like_plain_ones_and_bad_gzip_is_named(tmp_path):
    import gzip

    plain = tmp_path / "log.csv"
    plain.write_bytes(gzip.decompress((DATA / "log.csv.gz").read_bytes()))
    a, b = load_log(PANDA, plain), load_log(PANDA, DATA / "log.csv.gz")
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)
    again = load_log(PANDA, a.save(tmp_path / "again.csv.gz"))  # written compressed, read back exactly
    np.testing.assert_array_equal(again.t, a.t)
    np.testing.assert_array_equal(again.dq, a.dq)
    broken = tmp_path / "broken.csv.gz"
    broken.write_bytes((DATA / "log.csv.gz").read_bytes()[:1000])
    with pytest.raises(DataError, match="broken.csv.gz: not a readable gzip"):
        load_log(PANDA, broken)


def test_predictions_are_made_chunk_by_chunk_in_bounded_memory():
    import tracemalloc

    from robodyn.identification.estimators import base_regressor, predict_torques

    base = find_base_parameters(PANDA, friction=True, offset=True)
    rng = np.random.default_rng(4)
    q, v, a = (rng.uniform(-1, 1, (20_000, 7)) for _ in range(3))
    phi_b = rng.normal(size=len(base.independent))
    tracemalloc.start()
    chunked = predict_torques(PANDA, base, phi_b, q, v, a, chunk=1000)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    whole = base_regressor(PANDA, base, q, v, a)
    assert peak < whole.nbytes / 4  # the whole base regressor is never held
    np.testing.assert_allclose(chunked, whole @ phi_b, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(predict_torques(PANDA, base, phi_b, q[3], v[3], a[3]), chunked[3], rtol=1e-12, atol=1e-12)
