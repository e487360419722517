"""Sweeps: the store, resume after SIGKILL and Ctrl-C, failures, backends (local, Ray), CLI, tuning."""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from robodyn.cli import main
from robodyn.randomisation import Incline, SweepError, SweepResult, run_sweep, spec_from_dict
from robodyn.randomisation.examples import EXAMPLES
from robodyn.randomisation.store import Store
from robodyn.randomisation.tuning import tune

TRACKING = {"mass.*": {"distribution": "uniform", "low": 0.8, "high": 1.2},
            "payload.mass": {"distribution": "uniform", "low": 0.0, "high": 2.0}}
INCLINE = {"geometry.box.mu": {"distribution": "uniform", "low": 0.2, "high": 0.6},
           "scenario.incline": {"distribution": "uniform", "low": 0.2, "high": 0.45}}


class Fragile(Incline):
    """The incline scenario raising in the worlds with mu above 0.5 (a user scenario)."""

    name = "fragile"

    def run(self, world, gains=None):
        if next(g.friction for g in world.model.geometries if g.name == "box") > 0.5:
            raise RuntimeError("the test scenario refuses mu > 0.5")
        return super().run(world, gains)


def test_serial_sweep_stores_rows_interval_and_replays_the_worst(tmp_path):
    spec = spec_from_dict(TRACKING, seed=3)
    res = run_sweep(spec, "panda-tracking", 8, tmp_path, backend="serial")
    assert res.n == 8 and sorted(res.columns["index"]) == list(range(8))
    rate, lo, hi = res.success_rate()
    assert 0 < rate < 1 and lo < rate < hi  # this family has both outcomes
    worst = res.worst(1)[0]
    assert worst["metric"] == res.metric.max()
    out, traj = res.replay(int(worst["index"]))
    assert out.metric == worst["metric"]  # exactly: same seed, parameters, gains
    meta = json.loads((tmp_path / "sweep.json").read_text())
    assert meta["seed"] == 3 and "payload.mass" in meta["spec"] and meta["robodyn_version"]
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "results.parquet")
    assert table.num_rows == 8 and "mass.panda_link3" in table.column_names
    assert json.loads(table.schema.metadata[b"robodyn.sweep"])["scenario"] == "panda-tracking"


def test_local_processes_give_the_serial_numbers(tmp_path):
    spec = spec_from_dict(TRACKING, seed=3)
    local = run_sweep(spec, "panda-tracking", 8, tmp_path / "local", backend="local", workers=2, batch=2)
    serial = SweepResult.load(tmp_path / "local")
    workers = set(local.columns["worker"].tolist())
    assert os.getpid() not in workers and 1 <= len(workers) <= 2  # in worker processes
    assert set(local.columns["threads"].tolist()) == {1}  # one thread per worker: 2 workers on 2 CPUs
    ref = run_sweep(spec, "panda-tracking", 8, tmp_path / "serial", backend="serial")
    np.testing.assert_array_equal(local.metric, ref.metric)
    np.testing.assert_array_equal(serial.metric, ref.metric)


def test_a_world_that_raises_is_its_failure_and_the_sweep_goes_on(tmp_path):
    res = run_sweep(spec_from_dict(INCLINE, seed=1), Fragile(), 12, tmp_path, backend="serial", batch=3)
    mu = res.columns["geometry.box.mu"]
    assert res.n == 12 and np.array_equal(res.failed, mu > 0.5) and res.failed.any() and (~res.failed).any()
    row = res.worst(1)[0]
    assert row["failed"] and "refuses mu > 0.5" in row["error"] and row["world_seed"] > 0
    assert "1 worlds raised" in res.summary() or f"{int(res.failed.sum())} worlds raised" in res.summary()


class Unbuildable(Incline):
    """The incline scenario whose worlds with mu above 0.5 cannot be built (finalise raises)."""

    name = "unbuildable"

    def finalise(self, world):
        if next(g.friction for g in world.model.geometries if g.name == "box") > 0.5:
            raise ValueError("the test scenario cannot build mu > 0.5")
        return super().finalise(world)


def test_a_batch_is_built_first_and_gives_each_worlds_own_row():
    """Worlds drawn and built together, then run: the same rows as one world at a time, and a world
    that cannot be built is that world's failure."""
    from robodyn.randomisation import Family
    from robodyn.randomisation.backends import evaluate_world, evaluate_worlds

    fam = Family(spec_from_dict(INCLINE, seed=2), Unbuildable())
    idx = list(range(6))
    np.testing.assert_array_equal(fam.values_batch(idx), np.array([fam.values(i) for i in idx]))
    rows = evaluate_worlds(fam, idx, None)
    mu = np.array([r["geometry.box.mu"] for r in rows])
    assert [r["index"] for r in rows] == idx and (mu > 0.5).any() and (mu <= 0.5).any()
    for i, r in zip(idx, rows, strict=True):
        one = evaluate_world(fam, i, None)
        assert r["failed"] == (r["geometry.box.mu"] > 0.5) == one["failed"]
        assert (r["error"] or "") == (one["error"] or "") and r["world_seed"] == one["world_seed"]
        if r["failed"]:
            assert "cannot build mu > 0.5" in r["error"] and math.isnan(r["metric"])
        else:
            assert r["metric"] == one["metric"] and r["wall_s"] > 0


def test_full_disk_stops_cleanly_keeps_parts_and_resumes(tmp_path, monkeypatch):
    spec = spec_from_dict(INCLINE, seed=4)
    real, calls = Store.write, []

    def write(self, rows):
        calls.append(len(rows))
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(self, rows)

    monkeypatch.setattr(Store, "write", write)
    with pytest.raises(SweepError, match=r"No space left.*4 worlds stored so far are kept.*--resume"):
        run_sweep(spec, "incline", 12, tmp_path, backend="serial", batch=4)
    monkeypatch.setattr(Store, "write", real)
    assert len(list((tmp_path / "parts").glob("part-*.parquet"))) == 1
    live = tmp_path / "parts" / f".part-{os.getppid()}-000007-0a1b2c3d.parquet.tmp"  # a live writer's half-written part
    dead = tmp_path / "parts" / f".part-{2**22 + 5}-000001-0a1b2c3d.parquet.tmp"  # no such process
    live.write_bytes(b"half")
    dead.write_bytes(b"half")
    meta = (tmp_path / "sweep.json").read_bytes()
    assert len(Store.open(tmp_path).done_indices()) == 4 and SweepResult.load(tmp_path).n == 4
    assert live.exists() and dead.exists() and (tmp_path / "sweep.json").read_bytes() == meta  # reading changes nothing
    res = run_sweep(spec, "incline", 12, tmp_path, backend="serial", batch=4, resume=True)
    assert live.exists() and not dead.exists()  # resuming clears a dead writer's leftovers only
    assert sorted(res.columns["index"]) == list(range(12))
    with pytest.raises(SweepError, match="already holds a sweep"):
        run_sweep(spec, "incline", 12, tmp_path, backend="serial")
    with pytest.raises(SweepError, match="its spec differs"):
        run_sweep(spec_from_dict(INCLINE, seed=5), "incline", 12, tmp_path, backend="serial", resume=True)


_KILLER = """
import os, signal
from robodyn.randomisation.scenarios import Incline

class Killer(Incline):
    name = "killer"

    def run(self, world, gains=None):
        if next(g.friction for g in world.model.geometries if g.name == "box") > 0.5:
            os.kill(os.getpid(), signal.SIGKILL)  # this world kills the worker process that runs it
        return super().run(world, gains)
"""


def test_a_killed_worker_fails_only_its_world(tmp_path, monkeypatch):
    """A world that kills its worker is recorded as failed, with its seed; the worlds that were in
    flight with it run again, none is lost or stored twice, and none is blamed."""
    from robodyn.randomisation import backends

    monkeypatch.setattr(backends, "MAX_TRIES", 0)  # no retries: each death is the world's last (keeps the test short)
    (tmp_path / "killer.py").write_text(_KILLER)
    spec = spec_from_dict(INCLINE, seed=6)  # world 2 of 0..4 has mu > 0.5: it dies with worlds 0, 1, 3 in flight
    res = run_sweep(spec, f"{tmp_path / 'killer.py'}:Killer", 5, tmp_path / "out", backend="local", workers=2, batch=1)
    order = np.argsort(res.columns["index"])
    np.testing.assert_array_equal(res.columns["index"][order], np.arange(5))
    failed = res.failed[order]
    np.testing.assert_array_equal(failed, res.columns["geometry.box.mu"][order] > 0.5)
    assert failed.tolist() == [False, False, True, False, False]
    row = res.row(2)
    assert "worker process died 1 times" in row["error"] and row["world_seed"] > 0
    ref = run_sweep(spec, "incline", 5, tmp_path / "ref", backend="serial")
    np.testing.assert_array_equal(res.metric[order][~failed], ref.metric[np.argsort(ref.columns["index"])][~failed])


_KILLABLE = """
import sys
from robodyn.randomisation import run_sweep, spec_from_dict
spec = spec_from_dict({spec!r}, seed=6)
run_sweep(spec, "incline", {n}, sys.argv[1], backend="{backend}", workers=2, batch=5)
"""


def _wait_for_parts(parts: Path, count: int, proc, timeout: float = 60.0) -> None:
    t0 = time.time()
    while len(list(parts.glob("part-*.parquet"))) < count:
        assert proc.poll() is None, "the sweep ended before it could be killed"
        assert time.time() - t0 < timeout
        time.sleep(0.05)


def _descendants(pid: int) -> set[int]:
    """Process ids of `pid`'s children, their children, ... (Linux /proc): the workers, whether the
    sweep started them or a fork server it started did."""
    parents: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parents[int(stat.parent.name)] = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
    out, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, parent in parents.items() if parent in frontier} - out
        out |= frontier
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_sigkill_then_resume_loses_no_world_and_runs_none_twice(tmp_path):
    n = 400
    script = _KILLABLE.format(spec=INCLINE, n=n, backend="local")
    proc = subprocess.Popen([sys.executable, "-c", script, str(tmp_path)])
    _wait_for_parts(tmp_path / "parts", 4, proc)
    workers = _descendants(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    if Path("/proc").is_dir():  # the workers notice their parent's death and exit (not left running batches)
        assert len(workers) >= 2
        t0 = time.time()
        while any(_alive(p) for p in workers) and time.time() - t0 < 10:
            time.sleep(0.05)
        assert not [p for p in workers if _alive(p)], "worker processes outlived the killed sweep"
    before = {p.name: p.read_bytes() for p in (tmp_path / "parts").glob("part-*.parquet")}
    stored = Store.open(tmp_path).done_indices()
    assert 0 < len(stored) < n
    res = run_sweep(spec_from_dict(INCLINE, seed=6), "incline", n, tmp_path, backend="serial", resume=True)
    idx = np.sort(res.columns["index"])
    np.testing.assert_array_equal(idx, np.arange(n))  # none lost, none twice
    for name, data in before.items():  # what was stored before the kill is untouched
        assert (tmp_path / "parts" / name).read_bytes() == data
    rerun = set(res.columns["index"][res.columns["worker"] == os.getpid()])
    assert not rerun & set(stored.tolist())


def test_ctrl_c_stops_the_cli_and_resume_finishes(tmp_path):
    spec = tmp_path / "incline.toml"
    spec.write_text(EXAMPLES["incline"].replace('design = "saltelli"', 'design = "random"'))
    out = tmp_path / "out"
    # a shell's background job starts with SIGINT ignored, and Python then keeps ignoring it: restore the
    # default handler in the child so that the test means the same wherever it runs
    launcher = ("import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
                "from robodyn.cli import main; sys.exit(main(sys.argv[1:]))")
    cmd = [sys.executable, "-c", launcher, "randomise", str(spec), "-n", "600", "--backend", "serial",
           "-o", str(out)]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    _wait_for_parts(out / "parts", 2, proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "--resume" in err
    assert not (out / "results.parquet").exists()
    assert main(["randomise", str(spec), "-n", "600", "--backend", "serial", "--resume", "-o", str(out)]) == 0
    res = SweepResult.load(out)
    np.testing.assert_array_equal(np.sort(res.columns["index"]), np.arange(600))
    for name in ("report.md", "results.parquet", "metric_distribution.png", "sensitivity.png",
                 "success_vs_parameters.png"):
        assert (out / name).is_file(), name


def test_cli_saltelli_report_has_sobol_and_bad_inputs_are_named(tmp_path, capsys):
    spec = tmp_path / "incline.toml"
    spec.write_text(EXAMPLES["incline"])
    assert main(["randomise", str(spec), "-n", "40", "--backend", "serial", "-o", str(tmp_path / "o")]) == 0
    report = (tmp_path / "o" / "report.md").read_text()
    assert "Sobol first-order and total indices" in report and "Success rate" in report
    capsys.readouterr()
    assert main(["randomise", str(spec), "--scenario", "inclin", "-o", str(tmp_path / "p")]) == 2
    assert "did you mean 'incline'" in capsys.readouterr().err
    assert main(["randomise", "--example", "panda-push"]) == 0
    assert "mass.box" in capsys.readouterr().out


def test_unreachable_ray_address_is_a_clear_error(tmp_path):
    pytest.importorskip("ray")
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    t0 = time.time()
    with pytest.raises(SweepError, match=rf"cannot reach the Ray cluster at '127.0.0.1:{port}'.*not fall back"):
        run_sweep(spec_from_dict(INCLINE), "incline", 4, tmp_path, backend="ray", address=f"127.0.0.1:{port}")
    assert time.time() - t0 < 10
    assert not list((tmp_path / "parts").glob("part-*.parquet"))


@pytest.mark.ray
def test_ray_backend_on_a_local_instance(tmp_path):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        spec = spec_from_dict(TRACKING, seed=3)
        res = run_sweep(spec, "panda-tracking", 8, tmp_path / "ray", backend="ray", batch=2)
        assert ray.is_initialized()  # the runner leaves the caller's instance running
    finally:
        ray.shutdown()
    ref = run_sweep(spec, "panda-tracking", 8, tmp_path / "serial", backend="serial")
    np.testing.assert_array_equal(res.metric, ref.metric)
    assert os.getpid() not in set(res.columns["worker"])
    assert set(res.columns["threads"].tolist()) == {1}  # numba / robodyn threads per Ray worker


def test_robust_tuning_against_nominal_with_a_transfer_gap_table(tmp_path):
    spec = spec_from_dict({"payload.mass": {"distribution": "uniform", "low": 0.0, "high": 3.0},
                           "latency": {"distribution": "choice", "values": [0, 2, 4]},
                           "noise.v": {"distribution": "uniform", "low": 0.02, "high": 0.05}}, seed=2)
    res = tune(spec, "panda-tracking", trials=5, train=4, holdout=6)
    robust, nominal = res.rows
    assert robust.tuned_on == "randomised family" and nominal.tuned_on == "nominal world"
    for r in res.rows:
        assert 5.0 <= r.gains["omega"] <= 200.0 and 0.3 <= r.gains["zeta"] <= 2.0
        assert r.holdout_low <= r.success_holdout <= r.holdout_high
    assert robust.success_tuned == robust.success_train
    assert len(res.history["randomised family"]) == 5
    assert "transfer gap" in res.table()
    files = res.write(tmp_path)
    assert json.loads(files[0].read_text())["rows"][0]["gap"] == pytest.approx(robust.gap)


def test_tuned_with_soft_contact_tested_with_rigid_contact():
    """The transfer test of the book's claim: gains tuned on soft-contact push worlds, evaluated on
    new worlds of the training family, on held-out worlds, and on the same held-out worlds under
    rigid contact (robodyn.RigidContact) with uncertain restitution; the defaults as a baseline."""
    from robodyn import RigidContact
    from robodyn.contact.rigid import ContactSolverWarning
    from robodyn.randomisation import Family, SpecError
    from robodyn.randomisation.tuning import evaluate

    push = {"mass.box": {"distribution": "uniform", "low": 0.7, "high": 1.5},
            "geometry.box.mu": {"distribution": "uniform", "low": 0.3, "high": 0.7}}
    soft = spec_from_dict(push, seed=6)
    held = spec_from_dict({**push, "contact.restitution": {"distribution": "uniform", "low": 0.0, "high": 0.3}}, seed=6)
    with pytest.raises(SpecError, match="restitution is the rigid contact law's"):
        tune(held, "panda-push", trials=2, train=1, holdout=1)  # the soft training worlds have no restitution
    res = tune(spec_from_dict(push, seed=5), "panda-push", trials=2, train=1, holdout=1, test=1, holdout_spec=soft,
               rigid_spec=held, baseline=True)
    labels = ["training worlds", "training family, new worlds", "held-out family", "held out, rigid contact"]
    assert [r.tuned_on for r in res.rows] == ["randomised family", "nominal world", "none (the defaults)"]
    assert res.rows[2].gains == {"omega": 20.0, "zeta": 1.0} and list(res.evaluations) == labels
    for r in res.rows:
        assert list(r.results) == labels and np.isfinite(r.nominal_metric)
        for e in r.results.values():
            assert e["n"] == 1 and e["low"] <= e["rate"] <= e["high"] and e["successes"] == round(e["rate"])
        assert r.success_holdout == r.results["held-out family"]["rate"]
    table = res.table()
    assert "held out, rigid contact (95 % Wilson)" in table and "transfer gap" in table
    rigid = Family(held, "panda-push", rigid=True)  # world 0 of both held-out families: the same box
    np.testing.assert_array_equal(rigid.values(0)[:2], Family(soft, "panda-push").values(0))
    assert isinstance(rigid.world(0).contact_law(), RigidContact)
    warned: list = []
    m_rigid, _ = evaluate(rigid, [0], res.rows[0].gains, warned=warned)
    m_soft, _ = evaluate(Family(soft, "panda-push"), [0], res.rows[0].gains)
    assert np.isfinite(m_rigid[0]) and m_rigid[0] != m_soft[0]
    with warnings.catch_warnings(record=True) as caught:  # rigid runs report the solver's convergence
        warnings.simplefilter("always", ContactSolverWarning)
        out = rigid.scenario.run(rigid.world(0), res.rows[0].gains)
    unconverged = out.extra["solver_unconverged_steps"]
    assert unconverged >= 0 and out.extra["solver_worst_residual"] >= 0
    assert (unconverged > 0) == any(issubclass(w.category, ContactSolverWarning) for w in caught)
    assert (unconverged > 0) == (0 in warned)  # tuning.evaluate counted the world that warned
