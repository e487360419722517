"""Sweep runner throughput: worlds per second, runner overhead, memory per worker, kill and resume.

    python benchmarks/sweep.py [--worlds 200] [--kill-worlds 10000] [--no-ray]

Rows: the Panda tracking scenario (2 s at 1 ms) and the push scenario (3 s at 0.5 ms) run
directly (a loop of family.world(i) and scenario.run, no runner), through the serial backend,
1 and 2 local processes and Ray on a local 2-CPU instance. Overhead = runner time per world over
the direct loop's. The kill test runs the incline sweep in a subprocess, SIGKILLs it halfway,
resumes it, and counts worlds lost and run twice. The last line extrapolates a 100,000-world
sweep on a 64-core Ray cluster from the measured per-world cost.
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


def direct(scenario: str, n: int) -> tuple[float, float]:
    """(s per world building the world and simulating it, s per world simulating only)."""
    fam = Family(spec_from_dict(SPECS[scenario]), scenario)
    fam.scenario.run(fam.world(0))  # compile / warm caches
    worlds = [fam.world(i) for i in range(n)]
    t0 = time.perf_counter()
    for w in worlds:
        fam.scenario.run(w)
    sim = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for i in range(n):
        fam.scenario.run(fam.world(i))
    return (time.perf_counter() - t0) / n, sim


def through_runner(scenario: str, n: int, backend: str, workers: int | None) -> tuple[float, float, float]:
    """(steady wall s per world: from the first stored batch to the last, start-up excluded; median
    in-worker s per world; start-up s until the first batch is stored)."""
    spec = spec_from_dict(SPECS[scenario])
    out = Path(tempfile.mkdtemp())
    marks = []
    try:
        t0 = time.perf_counter()
        res = run_sweep(spec, scenario, n, out / "a", backend=backend, workers=workers, batch=4,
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, default=200, help="worlds per throughput row (push: a quarter)")
    ap.add_argument("--kill-worlds", type=int, default=10000)
    ap.add_argument("--no-ray", action="store_true")
    args = ap.parse_args()
    print("steady state (start-up excluded: from the first stored batch to the last); vs direct = s/world over "
          "the direct loop's (for 2 workers below 1 means parallel speed-up)")
    print(f"{'scenario':15s} {'how':22s} {'worlds/s':>9s} {'s/world':>9s} {'vs direct':>9s}")
    per_world = {}
    for scenario in ("panda-tracking", "panda-push"):
        n = args.worlds if scenario == "panda-tracking" else max(8, args.worlds // 4)
        total, sim = direct(scenario, n)
        per_world[scenario] = total
        print(f"{scenario:15s} {'simulate only':22s} {1 / sim:9.1f} {sim:9.4f} {sim / total:9.3f}")
        print(f"{scenario:15s} {'direct (build + run)':22s} {1 / total:9.1f} {total:9.4f} {1.0:9.3f}")
        rows = [("serial runner", "serial", None), ("local, 1 process", "local", 1), ("local, 2 processes", "local", 2)]
        if not args.no_ray:
            rows.append(("ray, 2 CPUs", "ray", 2))
        for label, backend, workers in rows:
            wall, inner, start = through_runner(scenario, n, backend, workers)
            print(f"{scenario:15s} {label:22s} {1 / wall:9.1f} {wall:9.4f} {wall / total:9.3f}"
                  f"   (median in-worker {inner:.4f} s/world; start-up {start:.1f} s)")
    child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"\nlargest worker process resident set: {child:.0f} MB (local processes)")
    k = kill_and_resume(args.kill_worlds)
    print(f"\nkill test: {k['worlds']} incline worlds, SIGKILL after {k['before_kill_s']:.1f} s with "
          f"{k['stored_at_kill']} stored; resumed in {k['resume_s']:.1f} s: {k['lost']} lost, {k['run_twice']} run twice")
    c = per_world["panda-tracking"]
    print(f"\n100,000 tracking worlds on a 64-core Ray cluster: {c:.4f} s per world per core (measured direct) "
          f"-> 1e5 x {c:.4f} / 64 = {1e5 * c / 64:.0f} s ({1e5 * c / 64 / 60:.1f} min) plus start-up (~10 s) "
          "and the measured runner overhead")


if __name__ == "__main__":
    main()
