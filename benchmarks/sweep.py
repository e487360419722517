"""Sweep runner throughput: runner overhead, worlds per second, memory per worker, kill and resume,
models drawn from an identification, and the transfer gap of robust against nominal tuning.

    python benchmarks/sweep.py [--worlds 200] [--kill-worlds 10000] [--no-ray] [--quick]
                               [--identification PARAMETERS.json | --no-identification] [--no-transfer]
                               [--trials 40] [--tune-train 32] [--tune-holdout 200]
                               [--only overhead|throughput|kill|identification|transfer]

- Overhead (tracking, 2 s at 1 ms): per batch of 32 worlds, simulate directly on plants built
  before any timing against the runner on the same worlds (backends.evaluate_batch, as a worker
  runs it), alternating; the same one world per batch; the runner's own time (its wall time minus
  the time inside simulate, same calls) and its parts; one world's build back to back and after
  5 ms of other work (why Python between simulations costs more).
- Throughput: worlds/s for the tracking and push scenarios, direct and through the serial
  backend, 1 and 2 local processes and Ray on a local 2-CPU instance (steady state), same run.
- Kill test: the incline sweep in a subprocess, SIGKILLed halfway, resumed; worlds lost / run twice.
- Identification: the Panda log in shared/data identified (robodyn identify, physical fit), then
  models drawn from it (robodyn.randomisation.identified): the naive draws' physicality, and the
  posterior family's per-world chains against one long chain, by trajectories per world.
- Transfer: push gains tuned with soft contact, robustly and on the nominal world, and the
  defaults, on the nominal world, new training-family worlds, a wider held-out family and the
  same held-out worlds under rigid contact: success rates with Wilson intervals.
The last lines extrapolate a 100,000-world sweep on a 64-core Ray cluster (with the driver's
time to store the parts).
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from robodyn.randomisation import Family, run_sweep, spec_from_dict
from robodyn.randomisation.store import Store

SPECS = {
    "panda-tracking": {"mass.*": {"distribution": "uniform", "low": 0.9, "high": 1.1},
                       "payload.mass": {"distribution": "uniform", "low": 0.0, "high": 2.0}},
    "panda-push": {"mass.box": {"distribution": "uniform", "low": 0.5, "high": 2.0},
                   "geometry.box.mu": {"distribution": "uniform", "low": 0.3, "high": 0.8}},
    "incline": {"geometry.box.mu": {"distribution": "uniform", "low": 0.2, "high": 0.6},
                "scenario.incline": {"distribution": "uniform", "low": 0.2, "high": 0.45}},
}


def _simulate_direct(fam, world, plant, controller):
    """What a hand-written loop calls: simulate on a prebuilt plant with a prebuilt controller."""
    from robodyn.simulation.simulator import simulate

    ref = fam.scenario.reference(world)
    simulate(plant, controller, world.q0, world.v0, world.duration, world.dt, reference=ref,
             control_dt=world.control_dt, noise=world.noise,
             torque_limits=True if world.torque_limits is None else world.torque_limits,
             contact=world.contact_law(), friction=True, advise=False)


def overhead(batches: int, size: int = 32) -> dict:
    """The runner's overhead on the tracking scenario, measured three ways (s per world):

    - paired: per batch of `size` worlds, simulate directly on plants built beforehand (all of them
      before any timing) against the runner on the same worlds (backends.evaluate_batch, as a worker runs
      it: draw and build the batch's worlds, simulate each, the metric, the rows), the two in
      alternating order; the same with batches of one world (what the runner did before it built
      each batch's worlds together);
    - own time: the runner's wall time minus the time spent inside `simulate`, in the same calls
      (free of the simulations' own run-to-run noise), and where it goes;
    - cold against warm: building one world back to back, and after a 5 ms simulation or a 5 ms
      Python loop that touches nothing (why the same work costs more inside a sweep).
    """
    import robodyn.randomisation.backends as backends
    import robodyn.randomisation.scenarios as scenarios
    from robodyn.randomisation.backends import Job, _family, evaluate_batch

    spec = spec_from_dict(SPECS["panda-tracking"])
    job = Job(spec.source, spec.path, "panda-tracking")
    fam = _family(job)
    evaluate_batch(job, [0, 1])
    ctrl = fam.scenario.controller()
    clock = time.perf_counter
    D, R, D1, R1 = [], [], [], []
    def direct(worlds, plants):
        for w, p in zip(worlds, plants, strict=True):
            _simulate_direct(fam, w, p, ctrl)

    def timed_pair(pair, flip: bool, per: int) -> None:
        for f, args, out in pair[::-1] if flip else pair:
            t0 = clock()
            f(*args)
            out.append((clock() - t0) / per)

    # every direct-side plant built before any timing: building a batch's worlds just before the
    # runner builds the same ones would leave them warm in the caches for it
    prebuilt = [[fam.world(i) for i in range(k * size, (k + 1) * size)] for k in range(batches)]
    prebuilt = [(worlds, [w.plant for w in worlds]) for worlds in prebuilt]
    for k, (worlds, plants) in enumerate(prebuilt):
        idx = list(range(k * size, (k + 1) * size))
        timed_pair([(direct, (worlds, plants), D), (evaluate_batch, (job, idx), R)], bool(k % 2), size)
        timed_pair([(direct, (worlds[:1], plants[:1]), D1), (evaluate_batch, (job, idx[:1]), R1)], bool(k % 2), 1)

    # own time: wall minus the time inside simulate; and its parts, timed where the runner calls them
    parts = {"build": [], "simulate": [], "metric": []}

    def timed(f, key):
        def g(*a, **kw):
            t0 = clock()
            try:
                return f(*a, **kw)
            finally:
                parts[key].append(clock() - t0)
        return g

    real_simulate, real_build = scenarios.simulate, backends.build_worlds
    scenarios.simulate, backends.build_worlds = timed(real_simulate, "simulate"), timed(real_build, "build")
    fam.scenario.evaluate = timed(fam.scenario.evaluate, "metric")
    own, sims, split = [], [], []
    try:
        for k in range(batches, 2 * batches):
            for v in parts.values():
                v.clear()
            t0 = clock()
            evaluate_batch(job, list(range(k * size, (k + 1) * size)))
            wall = clock() - t0
            sim = sum(parts["simulate"])
            own.append((wall - sim) / size)
            sims.append(sim / size)
            split.append([sum(parts[key]) / size for key in ("build", "metric")])
    finally:
        scenarios.simulate, backends.build_worlds = real_simulate, real_build
        fam.scenario.__dict__.pop("evaluate", None)

    values = fam.values_batch(range(20))
    w0, p0 = worlds[0], plants[0]

    def spin():
        t = clock()
        while clock() - t < 0.005:
            pass

    cold = {}
    for label, before in (("back to back", None), ("after a 5 ms simulation", lambda: _simulate_direct(fam, w0, p0, ctrl)),
                          ("after a 5 ms Python loop touching nothing", spin)):
        ts = []
        for j in range(120):
            if before:
                before()
            t0 = clock()
            fam.world_at(values[j % 20], j).plant  # noqa: B018  (builds the plant)
            ts.append(clock() - t0)
        cold[label] = float(np.median(ts[10:]))
    return {"direct": np.array(D), "runner": np.array(R), "direct1": np.array(D1), "runner1": np.array(R1),
            "own": np.array(own), "sims": np.array(sims), "split": np.array(split), "cold": cold, "size": size}


def _print_overhead(o: dict) -> None:
    D, R, own, sims = o["direct"], o["runner"], o["own"], o["sims"]
    diff = np.median(R - D)
    print(f"runner overhead, panda-tracking (2 s at 1 ms), {len(D)} batches of {o['size']} worlds, order alternating, "
          "medians per world:")
    print(f"  simulate directly (plants built beforehand)      {1e3 * np.median(D):7.3f} ms/world")
    print(f"  the runner in this process (evaluate_batch)      {1e3 * np.median(R):7.3f} ms/world")
    print(f"  paired difference {1e6 * diff:.0f} us = {100 * diff / np.median(D):.1f} % of simulate (quartiles of the "
          f"paired ratio {np.percentile(R / D, 25):.3f} - {np.percentile(R / D, 75):.3f})")
    d1 = np.median(o["runner1"] - o["direct1"])
    print(f"  one world per batch instead: paired difference {1e6 * d1:.0f} us = "
          f"{100 * d1 / np.median(o['direct1']):.1f} %")
    ratio = own / sims
    build, metric = np.median(o["split"], axis=0)
    rest = np.median(own) - build - metric
    print(f"  the runner's own time (wall minus time inside simulate, same calls): {1e6 * np.median(own):.0f} us/world = "
          f"{100 * np.median(ratio):.1f} % of simulate (quartiles {100 * np.percentile(ratio, 25):.1f} - "
          f"{100 * np.percentile(ratio, 75):.1f} %): drawing and building the worlds {1e6 * build:.0f}, "
          f"the metric {1e6 * metric:.0f}, the rest (scenario.run, rows, warnings) {1e6 * rest:.0f} us")
    print("  one world built (world_at + plant), medians: " + "; ".join(f"{k} {1e6 * v:.0f} us" for k, v in
                                                                        o["cold"].items()))


def direct(scenario: str, n: int) -> tuple[float, float]:
    """(s per world simulating prebuilt plants directly, s per world building each world from the spec
    and running the scenario in a plain loop), medians over worlds."""
    fam = Family(spec_from_dict(SPECS[scenario]), scenario)
    ctrl = fam.scenario.controller() if fam.scenario.tunable else None
    worlds = [fam.world(i) for i in range(n)]
    plants = [w.plant for w in worlds]
    _simulate_direct(fam, worlds[0], plants[0], ctrl)  # compile / warm caches
    sim, run = [], []
    for i in range(n):
        t0 = time.perf_counter()
        _simulate_direct(fam, worlds[i], plants[i], ctrl)
        t1 = time.perf_counter()
        fam.scenario.run(fam.world(i))
        sim.append(t1 - t0)
        run.append(time.perf_counter() - t1)
    return float(np.median(sim)), float(np.median(run))


def through_runner(scenario: str, n: int, backend: str, workers: int | None) -> tuple[float, float, float]:
    """(steady wall s per world: from the first stored batch to the last, start-up excluded; median
    in-worker s per world; start-up s until the first batch is stored)."""
    spec = spec_from_dict(SPECS[scenario])
    out = Path(tempfile.mkdtemp())
    marks = []
    try:
        t0 = time.perf_counter()
        res = run_sweep(spec, scenario, n, out / "a", backend=backend, workers=workers,
                        progress=lambda done, total: marks.append((time.perf_counter(), done)))
        (t1, c1), (t2, c2) = next(m for m in marks if m[1] > 0), marks[-1]
        return (t2 - t1) / max(c2 - c1, 1), float(np.nanmedian(res.columns["wall_s"])), t1 - t0
    finally:
        shutil.rmtree(out, ignore_errors=True)


def part_write_time(size: int = 32) -> float:
    """Median seconds the driver takes to store one part of `size` tracking rows (Store.write)."""
    out = Path(tempfile.mkdtemp())
    try:
        res = run_sweep(spec_from_dict(SPECS["panda-tracking"]), "panda-tracking", size, out / "a", backend="serial")
        rows = [{k: (v.item() if hasattr(v, "item") else v) for k, v in res.row(i).items()} for i in range(size)]
        store, times = Store(out / "b", dict(res.meta)), []
        for _ in range(40):
            t0 = time.perf_counter()
            store.write(rows)
            times.append(time.perf_counter() - t0)
        return float(np.median(times))
    finally:
        shutil.rmtree(out, ignore_errors=True)


def kill_and_resume(n: int) -> dict:
    spec = SPECS["incline"]
    out = Path(tempfile.mkdtemp()) / "kill"
    script = (f"import sys\nfrom robodyn.randomisation import run_sweep, spec_from_dict\n"
              f"run_sweep(spec_from_dict({spec!r}), 'incline', {n}, sys.argv[1], backend='local', workers=2)\n")
    proc = subprocess.Popen([sys.executable, "-c", script, str(out)])
    t0 = time.perf_counter()
    while True:
        time.sleep(0.5)
        if (out / "sweep.json").exists() and len(Store.open(out).done_indices()) >= n // 2:  # read only: it runs
            break
        if proc.poll() is not None:
            raise RuntimeError(f"the sweep ended (exit code {proc.returncode}) before it was killed")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    first = time.perf_counter() - t0
    stored = set(Store.open(out).done_indices().tolist())
    t1 = time.perf_counter()
    res = run_sweep(spec_from_dict(spec), "incline", n, out, backend="local", workers=2, resume=True)
    idx = res.columns["index"]
    counts = np.bincount(idx, minlength=n)
    shutil.rmtree(out.parent, ignore_errors=True)
    return {"worlds": n, "stored_at_kill": len(stored), "lost": int(np.sum(counts == 0)),
            "run_twice": int(np.sum(counts > 1)), "before_kill_s": first, "resume_s": time.perf_counter() - t1}


def identification(path: str | None, worlds: int = 200, reference: int = 4000) -> None:
    """Models drawn from an identification of the shared Panda log: naive draws against the posterior family."""
    import warnings

    import robodyn
    from robodyn.model.inertia import physical_violations
    from robodyn.randomisation.identified import Identified

    m = robodyn.load("panda")
    if path is None:
        log = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "panda-sim-excitation" / "log.csv"
        log = log if log.is_file() else Path("/work/shared/data/panda-sim-excitation/log.csv")
        if not log.is_file():
            print("\nidentification: no shared/data/panda-sim-excitation/log.csv here; pass --identification FILE")
            return
        from robodyn.identification import identify, parameters_json

        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = identify(m, str(log), method="physical").result
        ident = Identified.from_mapping(json.loads(json.dumps(parameters_json(result))), "shared Panda log (physical fit)")
        print(f"\nidentification of the shared Panda log (physical fit, {time.perf_counter() - t0:.0f} s): "
              f"{ident.count} base parameters of {len(ident.names)}")
    else:
        ident = Identified.from_json(path)
    rng = np.random.default_rng(0)
    naive = 0
    post = ident.posterior(m)
    for _ in range(300):  # b ~ N(phi_b, Sigma) with the CAD's dependent parameters kept (BaseParameters.to_standard)
        b = ident.phi + np.linalg.cholesky(ident.covariance + 1e-300 * np.eye(ident.count)) @ rng.standard_normal(ident.count)
        x = post.x_cad.copy()
        x[ident.independent] = b - x[ident.dependent] @ ident.K.T
        naive += not any(physical_violations(phi) for phi in x[: post.pin].reshape(-1, 10))
    print(f"  naive draws (b ~ N(phi_b, Sigma), the CAD's dependent parameters kept): {naive} of 300 physical")
    print(f"  posterior family (the Gaussian restricted to physical bodies and friction >= 0; exact HMC chains, "
          f"{worlds} worlds per row):")
    t0 = time.perf_counter()
    ref = post.long_chain(reference)[reference // 10:]
    per = (time.perf_counter() - t0) / reference
    v_ref, m_ref = np.var(ref, axis=0, ddof=1), ref.mean(axis=0)
    lo, med, hi = np.percentile(v_ref, [0, 50, 100])
    print(f"  one long chain of {reference} trajectories ({1e3 * per:.2f} ms each, the first tenth dropped): variance "
          f"ratio {lo:.3f} / {med:.3f} / {hi:.3f} (min / median / max)")
    print(f"  {'steps':>6s} {'ms/world':>9s} {'reflections':>12s} {'variance ratio min / median / max':>34s} "
          f"{'over the long chain':>20s} {'mean vs long chain':>19s} {'friction < 0':>13s}")
    cols = post.positive
    for steps in (1, 2, 3, 5, 10):
        t0 = time.perf_counter()
        draws = [post.realise([0, i, steps], steps) for i in range(worlds)]
        ms = (time.perf_counter() - t0) / worlds * 1e3
        z = np.array([d.scores for d in draws])
        var = np.var(z, axis=0, ddof=1)
        r = var / v_ref
        shift = np.abs(z.mean(axis=0) - m_ref) / np.sqrt(v_ref / worlds)
        negative = np.mean([np.any(d.x[cols] < 0) for d in draws]) if len(cols) else 0.0
        print(f"  {steps:6d} {ms:9.1f} {np.mean([d.bounces for d in draws]):12.0f} {var.min():11.3f} / "
              f"{np.median(var):5.3f} / {var.max():5.3f} {r.min():8.2f} / {np.median(r):4.2f} / {r.max():4.2f} "
              f"{shift.max():12.1f} sd {100 * negative:12.0f} %")
    print(f"  (variance ratio: the base parameters' variance over Sigma's along Sigma's principal axes, 1 where physics "
          f"does not bind; 'over the long chain': the worlds' variance over the long chain's, sampling error of one "
          f"ratio ~{math.sqrt(2 / worlds):.2f}; 'mean vs long chain': the largest difference of a mean in its sampling "
          f"error; {post.abandoned} trajectories abandoned)")


TRAIN_PUSH = {"mass.box": {"distribution": "uniform", "low": 0.5, "high": 2.0},
              "geometry.box.mu": {"distribution": "uniform", "low": 0.3, "high": 0.8}}
HELD_PUSH = {"mass.box": {"distribution": "uniform", "low": 0.35, "high": 2.75},  # outside the training ranges
             "geometry.box.mu": {"distribution": "uniform", "low": 0.2, "high": 0.9}}
RESTITUTION = {"contact.restitution": {"distribution": "uniform", "low": 0.0, "high": 0.3}}


def transfer(train: int, holdout: int, trials: int, test: int) -> None:
    """The transfer gap on the push scenario: gains tuned with soft contact on the training family,
    robustly and on the nominal world, and the defaults, evaluated on the nominal world, new worlds
    of the training family, a wider held-out family, and the same held-out worlds with rigid contact."""
    from robodyn.randomisation.tuning import tune

    t0 = time.perf_counter()
    res = tune(spec_from_dict(TRAIN_PUSH, seed=3), "panda-push", trials=trials, train=train, holdout=holdout, test=test,
               holdout_spec=spec_from_dict(HELD_PUSH, seed=11),
               rigid_spec=spec_from_dict({**HELD_PUSH, **RESTITUTION}, seed=11), baseline=True)
    print(f"\ntransfer (panda-push: box mass and mu uncertain; soft contact k 2e4 N/m, b 50 N s/m; success: final box "
          f"position within 3 cm of the goal), {time.perf_counter() - t0:.0f} s")
    print("  training family: mass.box U(0.5, 2.0) kg, geometry.box.mu U(0.3, 0.8), seed 3; held-out family: mass.box "
          "U(0.35, 2.75) kg, mu U(0.2, 0.9), seed 11; rigid: the same held-out worlds with robodyn.RigidContact (ncp) "
          "and contact.restitution U(0, 0.3)")
    print(res.summary())
    for name, hist in res.history.items():
        best = max(hist, key=lambda h: h[1])
        print(f"  {name}: {len(hist)} trials, best objective {best[1]:.4f} at " +
              ", ".join(f"{k} {v:.3g}" for k, v in best[0].items()))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, default=200, help="worlds per throughput row (push: a quarter)")
    ap.add_argument("--kill-worlds", type=int, default=10000)
    ap.add_argument("--no-ray", action="store_true")
    ap.add_argument("--quick", action="store_true", help="fewer worlds everywhere (a smoke run)")
    ap.add_argument("--identification", default=None, help="parameters.json of an identification (default: identify "
                                                           "the shared Panda log)")
    ap.add_argument("--no-identification", action="store_true")
    ap.add_argument("--no-transfer", action="store_true")
    ap.add_argument("--trials", type=int, default=40, help="optuna trials per objective (transfer)")
    ap.add_argument("--tune-train", type=int, default=32, help="training worlds per trial (transfer)")
    ap.add_argument("--tune-holdout", type=int, default=200, help="worlds per evaluation (transfer)")
    ap.add_argument("--only", default=None, choices=["overhead", "throughput", "kill", "identification", "transfer"],
                    help="run one part only")
    args = ap.parse_args()
    if args.quick:
        args.worlds, args.kill_worlds = min(args.worlds, 24), min(args.kill_worlds, 400)

    part = args.only
    own = math.nan
    if part in (None, "overhead"):
        o = overhead(batches=4 if args.quick else 16)
        _print_overhead(o)
        own = float(np.median(o["own"] / o["sims"]))
    per_world, ray_wall = {}, math.nan
    if part in (None, "throughput"):
        print("\nsteady state (start-up excluded: from the first stored batch to the last); vs simulate = s/world "
              "over simulate's on prebuilt plants (for 2 workers below 1 means parallel speed-up)")
        print(f"{'scenario':15s} {'how':22s} {'worlds/s':>9s} {'s/world':>9s} {'vs simulate':>11s}")
        for scenario in ("panda-tracking", "panda-push"):
            n = args.worlds if scenario == "panda-tracking" else max(8, args.worlds // 4)
            sim, total = direct(scenario, n)
            per_world[scenario] = sim
            print(f"{scenario:15s} {'simulate only':22s} {1 / sim:9.1f} {sim:9.4f} {1.0:11.3f}")
            print(f"{scenario:15s} {'plain loop (build+run)':22s} {1 / total:9.1f} {total:9.4f} {total / sim:11.3f}")
            rows = [("serial runner", "serial", None), ("local, 1 process", "local", 1),
                    ("local, 2 processes", "local", 2)]
            if not args.no_ray:
                rows.append(("ray, 2 CPUs", "ray", 2))
            for label, backend, workers in rows:
                wall, inner, start = through_runner(scenario, n, backend, workers)
                if scenario == "panda-tracking" and backend == "ray":
                    ray_wall = wall
                print(f"{scenario:15s} {label:22s} {1 / wall:9.1f} {wall:9.4f} {wall / sim:11.3f}"
                      f"   (median in-worker {inner:.4f} s/world; start-up {start:.1f} s)")
        child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        print(f"\nlargest worker process resident set: {child:.0f} MB (local processes)")
    if part in (None, "kill"):
        k = kill_and_resume(args.kill_worlds)
        print(f"\nkill test: {k['worlds']} incline worlds, SIGKILL after {k['before_kill_s']:.1f} s with "
              f"{k['stored_at_kill']} stored; resumed in {k['resume_s']:.1f} s: {k['lost']} lost, {k['run_twice']} "
              "run twice")
    if part in (None, "identification") and not args.no_identification:
        identification(args.identification, *((40, 400) if args.quick else (200, 4000)))
    if part in (None, "transfer") and not args.no_transfer:
        transfer(*((2, 3, 3, 2) if args.quick else (args.tune_train, args.tune_holdout, args.trials, args.tune_holdout)))
    if "panda-tracking" in per_world:
        c = per_world["panda-tracking"]
        o = 0.0 if math.isnan(own) else own
        print(f"\n100,000 tracking worlds on a 64-core Ray cluster, on paper: {c:.4f} s per world per core (simulate, "
              f"measured) x (1 + {100 * o:.1f} % runner overhead) -> 1e5 x {c * (1 + o):.4f} / 64 = "
              f"{1e5 * c * (1 + o) / 64:.0f} s ({1e5 * c * (1 + o) / 64 / 60:.1f} min) with perfect scaling, plus "
              "start-up (~10 s)")
        w = part_write_time()
        parts = 1e5 / 32
        work = 1e5 * c * (1 + o) / 64
        print(f"  the driver stores each batch of 32 as a Parquet part: {1e3 * w:.2f} ms a part here -> {parts:.0f} parts x "
              f"{1e3 * w:.2f} ms = {parts * w:.1f} s of driver time (it overlaps the {work:.1f} s of work per core; "
              f"the sweep takes about the larger, {max(work, parts * w):.1f} s, plus start-up; batch=128 would divide the "
              "driver's share by 4)")
        if math.isfinite(ray_wall):
            print(f"  with the scaling measured on Ray's 2 CPUs here ({ray_wall:.4f} s per world of wall time, i.e. "
                  f"{2 * ray_wall:.4f} core-s per world): 1e5 x {2 * ray_wall:.4f} / 64 = {1e5 * 2 * ray_wall / 64:.0f} s "
                  f"({1e5 * 2 * ray_wall / 64 / 60:.1f} min)")


if __name__ == "__main__":
    main()
