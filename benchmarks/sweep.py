"""Sweep runner throughput: runner overhead, worlds per second, memory per worker, kill and resume,
models drawn from an identification, and the soft-to-rigid transfer gap.

    python benchmarks/sweep.py [--worlds 200] [--kill-worlds 10000] [--no-ray] [--quick]
                               [--identification PARAMETERS.json | --no-identification] [--no-transfer]

- Overhead: each tracking world (2 s at 1 ms) run by `simulate` directly (its plant and the
  controller built beforehand, outside the timing) and by the runner in this process
  (backends.evaluate_batch: the world drawn from the spec and built, the cached controller, the
  metric, the row), interleaved world by world; medians of the paired times. Then the runner's
  own steps timed alone (warm), and a cProfile of the runner's share.
- Throughput: worlds/s for the tracking and push scenarios, direct and through the serial
  backend, 1 and 2 local processes and Ray on a local 2-CPU instance (steady state), same run.
- Kill test: the incline sweep in a subprocess, SIGKILLed halfway, resumed; worlds lost / run twice.
- Identification: the Panda log in shared/data identified (robodyn identify, physical fit), then
  models drawn from it (robodyn.randomisation.identified): the naive draws' physicality, and the
  posterior family's base covariance against the identification's.
- Transfer: gains tuned on soft-contact push worlds (robust and nominal), evaluated on held-out
  worlds of the same family under rigid contact with uncertain restitution: the transfer gap table.
The last line extrapolates a 100,000-world sweep on a 64-core Ray cluster.
"""

from __future__ import annotations

import argparse
import json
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


def overhead(n: int, reps: int) -> dict:
    """Paired per-world times (s) of simulate directly and of the in-process runner (tracking)."""
    from robodyn.randomisation.backends import Job, _family, evaluate_batch

    spec = spec_from_dict(SPECS["panda-tracking"])
    job = Job(spec.source, spec.path, "panda-tracking")
    fam = _family(job)
    evaluate_batch(job, [0])
    worlds = [fam.world(i) for i in range(n)]
    plants = [w.plant for w in worlds]
    ctrl = fam.scenario.controller()
    _simulate_direct(fam, worlds[0], plants[0], ctrl)
    D, R = [], []
    for _ in range(reps):
        for i in range(n):
            t0 = time.perf_counter()
            _simulate_direct(fam, worlds[i], plants[i], ctrl)
            t1 = time.perf_counter()
            evaluate_batch(job, [i])
            D.append(t1 - t0)
            R.append(time.perf_counter() - t1)
    D, R = np.array(D), np.array(R)

    def warm(f, k=300):
        f()
        t0 = time.perf_counter()
        for _ in range(k):
            f()
        return (time.perf_counter() - t0) / k

    from robodyn.randomisation.backends import evaluate_world
    from robodyn.randomisation.sampling import world_seed

    values = fam.values(3)
    w = fam.world(3)
    traj, _ = fam.scenario.simulate(w)
    steps = {"draw the values (uniforms, inverse CDFs, world seed)": warm(lambda: (fam.values(3), world_seed(0, 3))),
             "build the world and its plant (patched buffers)": warm(lambda: fam.world_at(values, 5).plant),
             "controller (cached per worker)": warm(lambda: fam.scenario.controller(None)),
             "the scenario's metric (RMS error)": warm(lambda: fam.scenario.evaluate(w, traj))}
    import cProfile
    import pstats

    prof = cProfile.Profile()
    prof.enable()
    for i in range(20):
        evaluate_world(fam, i, None)
    prof.disable()
    st = pstats.Stats(prof)
    kernel = sum(v[2] for k, v in st.stats.items() if k[2].startswith("simulate_") and "kernels" in k[0])
    return {"direct": D, "runner": R, "steps": steps, "profile_total": st.total_tt / 20, "profile_kernel": kernel / 20}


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


def kill_and_resume(n: int) -> dict:
    spec = SPECS["incline"]
    out = Path(tempfile.mkdtemp()) / "kill"
    script = (f"import sys\nfrom robodyn.randomisation import run_sweep, spec_from_dict\n"
              f"run_sweep(spec_from_dict({spec!r}), 'incline', {n}, sys.argv[1], backend='local', workers=2)\n")
    proc = subprocess.Popen([sys.executable, "-c", script, str(out)])
    t0 = time.perf_counter()
    while True:
        time.sleep(0.5)
        if (out / "sweep.json").exists():
            meta = json.loads((out / "sweep.json").read_text())
            if len(Store(out, meta, resume=True).done_indices()) >= n // 2:
                break
        if proc.poll() is not None:
            raise RuntimeError("the sweep finished before it was killed")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    first = time.perf_counter() - t0
    stored = set(Store(out, meta, resume=True).done_indices().tolist())
    t1 = time.perf_counter()
    res = run_sweep(spec_from_dict(spec), "incline", n, out, backend="local", workers=2, resume=True)
    idx = res.columns["index"]
    counts = np.bincount(idx, minlength=n)
    shutil.rmtree(out.parent, ignore_errors=True)
    return {"worlds": n, "stored_at_kill": len(stored), "lost": int(np.sum(counts == 0)),
            "run_twice": int(np.sum(counts > 1)), "before_kill_s": first, "resume_s": time.perf_counter() - t1}


def identification(path: str | None) -> None:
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
    print("  posterior family (the Gaussian restricted to physical bodies, block Gibbs elliptical slice chains):")
    print(f"  {'steps':>6s} {'ms/world':>9s} {'variance ratio min / median / max':>36s} {'mean shift':>11s} "
          f"{'x2 steps change':>16s} {'friction < 0':>13s}")
    for steps in (10, 20, 40):
        from dataclasses import replace

        p = replace(ident, steps=steps).posterior(m)
        t0 = time.perf_counter()
        d = p.diagnostics(150)
        ms = (time.perf_counter() - t0) / (150 * 3) * 1e3
        lo, med, hi = d["variance_ratio"]
        print(f"  {steps:6d} {ms:9.1f} {lo:12.3f} / {med:6.3f} / {hi:6.3f}      {d['mean_shift']:11.2f} "
              f"{d['converged']:16.1f} {100 * d['friction_clipped']:12.0f} %")
    print("  (variance ratio: the family's base-parameter variance over Sigma's along Sigma's principal axes, 150 "
          "worlds; 1 where physics does not bind; 'x2 steps change' in sampling errors: about 3 or less when converged)")


def transfer(train: int, holdout: int, trials: int) -> None:
    from robodyn.randomisation.tuning import tune

    push = {"mass.box": {"distribution": "uniform", "low": 0.5, "high": 2.0},
            "geometry.box.mu": {"distribution": "uniform", "low": 0.3, "high": 0.8}}
    held = spec_from_dict({**push, "contact.restitution": {"distribution": "uniform", "low": 0.0, "high": 0.3}}, seed=11)
    t0 = time.perf_counter()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = tune(spec_from_dict(push, seed=3), "panda-push", trials=trials, train=train, holdout=holdout,
                   holdout_spec=held, holdout_rigid=True)
    print(f"\ntransfer: tuned with soft contact on {train} push worlds ({trials} optuna trials per objective), tested on "
          f"{holdout} held-out worlds with rigid contact (robodyn.RigidContact, restitution U(0, 0.3)); "
          f"{time.perf_counter() - t0:.0f} s\n")
    print(res.table())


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
    args = ap.parse_args()
    if args.quick:
        args.worlds, args.kill_worlds = min(args.worlds, 24), min(args.kill_worlds, 400)

    o = overhead(n=20 if args.quick else 40, reps=2 if args.quick else 5)
    D, R = o["direct"], o["runner"]
    diff = np.median(R - D)
    print(f"runner overhead, panda-tracking (2 s at 1 ms), {len(D)} worlds interleaved, medians:")
    print(f"  simulate directly (prebuilt plant and controller) {1e3 * np.median(D):7.3f} ms/world")
    print(f"  the runner in this process (evaluate_batch)       {1e3 * np.median(R):7.3f} ms/world")
    print(f"  paired difference {1e6 * diff:.0f} us = {100 * diff / np.median(D):.1f} % of simulate "
          f"(ratio of medians {np.median(R) / np.median(D):.3f}; quartiles of the paired ratio "
          f"{np.percentile(R / D, 25):.3f} - {np.percentile(R / D, 75):.3f})")
    print("  the runner's own steps, timed alone (warm caches):")
    for k, v in o["steps"].items():
        print(f"    {k:56s} {1e6 * v:7.1f} us")
    print(f"  cProfile of evaluate_world: {1e3 * o['profile_total']:.2f} ms/world of which the compiled stepper "
          f"{1e3 * o['profile_kernel']:.2f} ms ({100 * (1 - o['profile_kernel'] / o['profile_total']):.0f} % Python "
          "under the profiler, which inflates it)")

    print("\nsteady state (start-up excluded: from the first stored batch to the last); vs simulate = s/world over "
          "simulate's on prebuilt plants (for 2 workers below 1 means parallel speed-up)")
    print(f"{'scenario':15s} {'how':22s} {'worlds/s':>9s} {'s/world':>9s} {'vs simulate':>11s}")
    per_world = {}
    for scenario in ("panda-tracking", "panda-push"):
        n = args.worlds if scenario == "panda-tracking" else max(8, args.worlds // 4)
        sim, total = direct(scenario, n)
        per_world[scenario] = sim
        print(f"{scenario:15s} {'simulate only':22s} {1 / sim:9.1f} {sim:9.4f} {1.0:11.3f}")
        print(f"{scenario:15s} {'plain loop (build+run)':22s} {1 / total:9.1f} {total:9.4f} {total / sim:11.3f}")
        rows = [("serial runner", "serial", None), ("local, 1 process", "local", 1), ("local, 2 processes", "local", 2)]
        if not args.no_ray:
            rows.append(("ray, 2 CPUs", "ray", 2))
        for label, backend, workers in rows:
            wall, inner, start = through_runner(scenario, n, backend, workers)
            print(f"{scenario:15s} {label:22s} {1 / wall:9.1f} {wall:9.4f} {wall / sim:11.3f}"
                  f"   (median in-worker {inner:.4f} s/world; start-up {start:.1f} s)")
    child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"\nlargest worker process resident set: {child:.0f} MB (local processes)")
    k = kill_and_resume(args.kill_worlds)
    print(f"\nkill test: {k['worlds']} incline worlds, SIGKILL after {k['before_kill_s']:.1f} s with "
          f"{k['stored_at_kill']} stored; resumed in {k['resume_s']:.1f} s: {k['lost']} lost, {k['run_twice']} run twice")
    if not args.no_identification:
        identification(args.identification)
    if not args.no_transfer:
        transfer(*((2, 3, 2) if args.quick else (8, 16, 8)))
    c = per_world["panda-tracking"]
    print(f"\n100,000 tracking worlds on a 64-core Ray cluster: {c:.4f} s per world per core (measured simulate) "
          f"-> 1e5 x {c:.4f} / 64 = {1e5 * c / 64:.0f} s ({1e5 * c / 64 / 60:.1f} min) plus start-up (~10 s) "
          "and the measured runner overhead")


if __name__ == "__main__":
    main()
