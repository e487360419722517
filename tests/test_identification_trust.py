"""Identification results users can trust: no fit from data that cannot give one, strict JSON,
the output folder as a unit, and choices made by cross-validation that beat OLS held out."""

import json
from pathlib import Path

import numpy as np
import pytest

import robodyn
from robodyn.identification import MotionLog, identify, load_log, prepare
from robodyn.identification.checks import IdentificationError
from robodyn.identification.output import OutputError, json_text

DATA = Path(__file__).resolve().parent / "data" / "panda-sim-excitation"
PANDA = robodyn.load("panda")
pytestmark = pytest.mark.filterwarnings("ignore::robodyn.identification.IdentificationWarning")


def strict_load(text):
    def refuse(name):
        raise ValueError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="module")
def log():
    return load_log(PANDA, DATA / "log.csv.gz")


def static_log(seconds=10.0, speed=0.0):
    rng = np.random.default_rng(0)
    t = np.arange(0.0, seconds, 1e-3)
    q = PANDA.named_configurations["home"] + 1e-5 * rng.normal(size=(len(t), 7)) + speed * t[:, None]
    return MotionLog(t, q, None, rng.normal(size=(len(t), 7)) + 3.0, PANDA.joint_names, "static")


@pytest.mark.parametrize("method", ["physical", "ols"])
def test_a_robot_at_rest_is_refused_naming_joints_and_rank(tmp_path, method):
    with pytest.raises(IdentificationError) as err:
        identify(PANDA, static_log(), method=method, out_dir=tmp_path / "out")
    msg = str(err.value)
    assert "too few moving samples: 7 of 7 joints" in msg and "panda_joint4 (0)" in msg
    assert "regressor rank 0 of 64" in msg and "unexcited: panda_link2.mcx" in msg
    assert not (tmp_path / "out").exists()


def test_a_log_too_slow_or_too_short_is_refused(log):
    with pytest.raises(IdentificationError, match=r"move at 0.05 rad/s or faster in fewer than 50"):
        identify(PANDA, static_log(speed=0.01), method="ols", validation_fraction=0)
    short = log.select(log.t < log.t[0] + 2.0)
    with pytest.raises(IdentificationError, match=r"do not excite all 64 base parameters \(regressor rank \d+ of 64"):
        identify(PANDA, short, method="ols", validation_fraction=0)


def test_json_is_strict():
    text = json_text({"a": float("nan"), "b": [np.inf, np.float64(2.0)], "c": np.int64(3)})
    assert strict_load(text) == {"a": None, "b": [None, 2.0], "c": 3}


@pytest.fixture(scope="module")
def part(log):
    return log.select(log.t < log.t[0] + 5.0)


def test_output_folder_is_one_unit(tmp_path, part, monkeypatch):
    out = tmp_path / "out"
    first = identify(PANDA, part, method="ols", out_dir=out, validation_fraction=0)
    assert [f.parent for f in first.files] == [out] * len(first.files) and all(f.is_file() for f in first.files)
    strict_load((out / "parameters.json").read_text())
    (out / "model.urdf").write_text("<robot/>")  # as an earlier physically consistent fit left it
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    # an interrupted rerun leaves the previous complete output
    from robodyn.identification import report

    def interrupted(run):
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "report_markdown", interrupted)
    with pytest.raises(KeyboardInterrupt):
        identify(PANDA, part, method="ols", out_dir=out, validation_fraction=0)
    monkeypatch.undo()
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging folder left behind
    # a completed rerun replaces the set: no stale model.urdf from the earlier fit
    identify(PANDA, part, method="ols", out_dir=out, validation_fraction=0)
    assert not (out / "model.urdf").exists()
    assert strict_load((out / "parameters.json").read_text())["method"] == "ordinary least squares"


def test_output_folder_problems_are_named_before_the_fit(tmp_path, part, monkeypatch):
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match=r"cannot write the output folder .*file/out"):
        identify(PANDA, part, method="ols", out_dir=tmp_path / "file" / "out")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    with pytest.raises(OutputError, match=r"holds files robodyn did not write \(notes.txt\)"):
        identify(PANDA, part, method="ols", out_dir=mine)
    assert (mine / "notes.txt").read_text() == "keep me"
    from robodyn.identification import estimators, output

    def read_only(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    def no_fit(*args, **kwargs):
        raise AssertionError("the fit ran before the output folder was checked")

    monkeypatch.setattr(output.tempfile, "mkdtemp", read_only)
    monkeypatch.setattr(estimators.Estimator, "fit", no_fit)
    with pytest.raises(OutputError, match=r"cannot write the output folder .*ro.*Permission denied"):
        identify(PANDA, part, method="ols", out_dir=tmp_path / "ro")


# Gaz et al. 2019 (RA-L 4(4), Table: friction phi1, phi2, phi3 per joint), the Panda's published sigmoid friction
GAZ = np.array([[0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489],
                [5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336],
                [0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526]])


def test_cross_validated_choices_beat_ols_held_out(log, tmp_path):
    """A copy of the shared log with the Panda's sigmoid friction (Gaz et al. 2019) added to its
    viscous + Coulomb friction: the cross-validated pipeline (friction per joint, strength toward the
    prior, cut-off from the spectrum) predicts the held-out last 30 % better than OLS with viscous +
    Coulomb at 10 Hz. Both are scored on the same held-out samples, prepared at 10 Hz."""
    p1, p2, p3 = GAZ
    sig = p1 / (1 + np.exp(-p2 * (log.dq + p3))) - p1 / (1 + np.exp(-p2 * p3))
    copy = MotionLog(log.t, log.q, log.dq, log.tau + sig, log.joint_names, "sigmoid copy", log.rows)
    cut = log.t[0] + 0.7 * (log.t[-1] - log.t[0])
    train, held_raw = copy.select(copy.t <= cut), copy.select(copy.t > cut)
    held = prepare(held_raw, cutoff=10.0, trim=0.2, decimate=5, min_speed=0.05)

    def held_error(run):
        pred = run.result.predict(held.q, held.v, held.a, held.coulomb)
        return np.sqrt(np.mean((held.tau - pred) ** 2, axis=0) / np.mean(held.tau**2, axis=0))

    ols = identify(PANDA, train, method="ols", validation_fraction=0)
    out = tmp_path / "cv"
    cv = identify(PANDA, train, method="regularized", strength="cv", friction="auto", validation_fraction=0,
                  prepare_options={"cutoff": "auto"}, out_dir=out)
    e_ols, e_cv = held_error(ols), held_error(cv)
    assert e_cv.mean() < 0.7 * e_ols.mean()
    assert np.sum(e_cv < e_ols) >= 6
    # the choices, reported
    assert any(m.startswith("sigmoid") for m in cv.choices.friction.values())
    assert 1.0 <= cv.fit_samples.info["cutoff"] < 5.0  # the excitation's band ends below 0.5 Hz
    params = strict_load((out / "parameters.json").read_text())
    ch = params["choices"]
    assert set(ch["friction"]) == set(PANDA.joint_names) and ch["strength"]["chosen"] == cv.choices.strength
    assert params["preprocessing"]["cutoff_rule"]["signal"] == "logged velocities"
    report = (out / "report.md").read_text()
    assert "## Model choices" in report and "sigmoid(k=" in report and "### Filter cut-off" in report
