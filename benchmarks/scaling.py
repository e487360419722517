"""Benchmark: how RNEA, ABA and CRBA grow with the number of joints and with the batch size,
robodyn and Pinocchio measured in the same run.

    python benchmarks/scaling.py [--threads 2] [--plot docs/images/scaling.png]

1. Chains of n = 7, 15, 30, 60, 120, 240 revolute joints (robodyn.robots.chain) and binary trees
   of about the same sizes (robodyn.robots.tree(n, 2), depth log2 n), on one thread: CPU time
   per sample of robodyn's batch call and of a Python loop over pin.rnea / pin.aba / pin.crba,
   with the least-squares slope of log(time) against log(n) over n >= 30 (1 for O(n), 2 for
   O(n^2)). CRBA costs O(sum of body depths): about n^2 / 2 for a chain, n log2 n for a binary tree.
2. The Panda at batch sizes 1, 10, 100, 10^3, 10^4, 10^5, to show where batching starts to pay:
   CPU time per sample of robodyn's batch call and the pin loop on one thread, and wall time of
   robodyn's batch and pin's parallel batch (rneaInParallel / abaInParallel; none exists for
   CRBA) on `--threads` threads.

Medians over `--rounds` interleaved rounds (each round times every case once, so a burst of load
from other jobs hits all cases alike). CPU time (one thread) does not count the time the process
waits for a core on a shared host; wall time (threads) does, so read ratios measured in the same
run rather than absolute times.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import pinocchio as pin  # noqa: E402
from _common import machine  # noqa: E402

import robodyn  # noqa: E402
from robodyn.info import markdown_table  # noqa: E402

ALGORITHMS = ("RNEA", "ABA", "CRBA")
SIZES = (7, 15, 30, 60, 120, 240)
TREE_SIZES = (7, 15, 31, 63, 127, 255)
BATCHES = (1, 10, 100, 1_000, 10_000, 100_000)


def depth_sum(model: robodyn.Model) -> int:
    """Sum over bodies of the number of joints from the root to the body (CRBA's work)."""
    depth = np.zeros(model.nbodies, int)
    for i, p in enumerate(model.parents):
        depth[i] = 1 + (depth[p] if p >= 0 else 0)
    return int(depth.sum())


class Case:
    """One model's inputs and the three calls of each algorithm over a batch of `batch` samples."""

    def __init__(self, model: robodyn.Model, batch: int, threads: int):
        self.model, self.batch, self.threads = model, batch, threads
        self.pmodel = pin.buildModelFromXML(model.to_urdf())
        self.pdata = self.pmodel.createData()
        rng = np.random.default_rng(0)
        self.Q = model.random_configuration(batch, seed=1)
        self.V = rng.normal(size=(batch, model.nv))
        self.A = rng.normal(size=(batch, model.nv))
        self.TAU = robodyn.inverse_dynamics(model, self.Q, self.V, self.A, friction=False, armature=False)
        self.pool = pin.ModelPool(self.pmodel, threads)
        self.T = {k: np.asfortranarray(X.T) for k, X in (("q", self.Q), ("v", self.V), ("a", self.A),
                                                          ("tau", self.TAU))}
        self.out = np.zeros((model.nv, batch), order="F")

    def robodyn(self, algorithm: str):
        m, Q, V, A, TAU = self.model, self.Q, self.V, self.A, self.TAU
        return {"RNEA": lambda: robodyn.inverse_dynamics(m, Q, V, A, friction=False, armature=False),
                "ABA": lambda: robodyn.forward_dynamics(m, Q, V, TAU, friction=False, armature=False),
                "CRBA": lambda: robodyn.mass_matrix(m, Q, armature=False)}[algorithm]

    def pin_loop(self, algorithm: str):
        pm, pd, Q, V, A, TAU = self.pmodel, self.pdata, self.Q, self.V, self.A, self.TAU
        call = {"RNEA": lambda k: pin.rnea(pm, pd, Q[k], V[k], A[k]),
                "ABA": lambda k: pin.aba(pm, pd, Q[k], V[k], TAU[k]),
                "CRBA": lambda k: pin.crba(pm, pd, Q[k])}[algorithm]

        def run():
            for k in range(self.batch):
                call(k)
        return run

    def pin_parallel(self, algorithm: str):
        T, pool, out, n = self.T, self.pool, self.out, self.threads
        if algorithm == "RNEA":
            return lambda: pin.rneaInParallel(n, pool, T["q"], T["v"], T["a"], out)
        if algorithm == "ABA":
            return lambda: pin.abaInParallel(n, pool, T["q"], T["v"], T["tau"], out)
        return None

    def calls(self, algorithm: str) -> tuple:
        """(robodyn batch, pin loop, pin parallel or None) for `algorithm`."""
        return self.robodyn(algorithm), self.pin_loop(algorithm), self.pin_parallel(algorithm)


def timed(fn, number: int, clock) -> float:
    """Seconds per call of `number` calls to fn() on `clock` (time.perf_counter or time.process_time)."""
    t0 = clock()
    for _ in range(number):
        fn()
    return (clock() - t0) / number


def measure(cases: dict, rounds: int, clock, which: tuple[int, ...]) -> dict:
    """{(key, algorithm): [µs per sample of each call in `which`, or None]}: medians over `rounds`
    rounds, each timing every case once (interleaved, so a burst of load hits all alike)."""
    jobs = []
    for key, case in cases.items():
        for a in ALGORITHMS:
            fns = case.calls(a)
            for w in which:
                if fns[w] is not None:
                    fns[w]()  # compile, warm the caches
                    number = max(1, int(0.02 / max(timed(fns[w], 1, time.perf_counter), 1e-7)))
                    jobs.append((key, a, w, fns[w], number, case.batch))
    samples = {job[:3]: [] for job in jobs}
    for _ in range(rounds):
        for key, a, w, fn, number, batch in jobs:
            samples[(key, a, w)].append(timed(fn, number, clock) / batch * 1e6)
    return {(key, a): [statistics.median(samples[(key, a, w)]) if (key, a, w) in samples else None for w in which]
            for key in cases for a in ALGORITHMS}


def slope(n, t) -> float:
    """Least-squares slope of log t against log n."""
    return float(np.polyfit(np.log(n), np.log(t), 1)[0])


def fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.3g}"


FAMILIES = (("chain", SIZES, robodyn.robots.chain), ("binary tree", TREE_SIZES, lambda n: robodyn.robots.tree(n, 2)))


def scaling(rounds: int) -> tuple[dict, dict]:
    """One thread: CPU time per sample of robodyn's batch and the pin loop for every model;
    ({(family, n): result}, {(family, n): sum of depths})."""
    robodyn.set_num_threads(1)
    cases, depth = {}, {}
    for family, sizes, build in FAMILIES:
        for n in sizes:
            model = build(n)
            # batches of at most 20,000 / n samples, and of CRBA output (n x n per sample) at most 8 MB: a
            # larger result is a fresh mmap per call whose page faults, not the algorithm, set the time
            cases[(family, model.nv)] = Case(model, max(10, min(20_000 // n, 1_000_000 // (n * n))), 1)
            depth[(family, model.nv)] = depth_sum(model)
    return measure(cases, rounds, time.process_time, (0, 1)), depth


def scaling_table(results: dict, depth: dict) -> str:
    headers = ["model", "n", "sum of depths"] + [f"{a} {who}" for a in ALGORITHMS for who in ("robodyn", "pin loop")] \
        + [f"{a} pin / robodyn" for a in ALGORITHMS]
    rows, fits = [], []
    for family, _, _ in FAMILIES:
        keys = [k for k in depth if k[0] == family]
        for k in keys:
            rows.append([family, k[1], depth[k]] + [fmt(x) for a in ALGORITHMS for x in results[(k, a)]]
                        + [f"{results[(k, a)][1] / results[(k, a)][0]:.2f}" for a in ALGORITHMS])
        big = [k for k in keys if k[1] >= 30]
        ns = [k[1] for k in big]
        fits.append([f"{family}: slope of log t on log n, n >= 30", "", ""]
                    + [f"{slope(ns, [results[(k, a)][w] for k in big]):.2f}" for a in ALGORITHMS for w in (0, 1)]
                    + ["", "", ""])
    return markdown_table(headers, rows + fits)


def batches(threads: int, rounds: int) -> tuple[dict, dict]:
    """Panda at each batch size, µs per sample: ({(batch, algorithm): (robodyn, pin loop)} CPU time
    on one thread, {(batch, algorithm): (robodyn, pin parallel or None)} wall time on `threads`)."""
    model = robodyn.load("panda")
    robodyn.set_num_threads(1)
    cpu = measure({b: Case(model, b, threads) for b in BATCHES}, rounds, time.process_time, (0, 1))
    robodyn.set_num_threads(threads)
    wall = measure({b: Case(model, b, threads) for b in BATCHES}, rounds, time.perf_counter, (0, 2))
    return cpu, wall


def batch_table(cpu: dict, wall: dict, threads: int) -> str:
    headers = ["batch", "algorithm", "robodyn 1 thread (CPU)", "pin loop (CPU)", "pin loop / robodyn",
               f"robodyn {threads} threads (wall)", f"pin parallel {threads} threads (wall)", "pin parallel / robodyn"]
    rows = []
    for b in BATCHES:
        for a in ALGORITHMS:
            (rd1, loop), (rdp, par) = cpu[(b, a)], wall[(b, a)]
            rows.append([f"{b:,}", a, fmt(rd1), fmt(loop), f"{loop / rd1:.2f}", fmt(rdp), fmt(par),
                         "-" if par is None else f"{par / rdp:.2f}"])
    return markdown_table(headers, rows)


def plot(scale: dict, depth: dict, cpu: dict, wall: dict, path: str) -> None:
    from robodyn._plots import pyplot, save_png

    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    colours = dict(zip(ALGORITHMS, ("C0", "C1", "C2"), strict=True))
    for ax, (family, _, _) in zip(axes[:2], FAMILIES, strict=True):
        keys = [k for k in depth if k[0] == family]
        ns = [k[1] for k in keys]
        for a in ALGORITHMS:
            for w, (who, style) in enumerate((("robodyn", "-o"), ("pin loop", "--s"))):
                ax.loglog(ns, [scale[(k, a)][w] for k in keys], style, color=colours[a], label=f"{a} {who}", ms=4)
        ax.set(title=f"{family}: CPU time per sample (1 thread)", xlabel="joints n", ylabel="µs per sample")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    ax = axes[2]
    for a in ALGORITHMS:
        ax.loglog(BATCHES, [cpu[(b, a)][0] for b in BATCHES], "-o", color=colours[a], label=f"{a} robodyn", ms=4)
        ax.loglog(BATCHES, [cpu[(b, a)][1] for b in BATCHES], "--s", color=colours[a], label=f"{a} pin loop", ms=4)
    ax.set(title="Panda: CPU time per sample, 1 thread", xlabel="batch size",
           ylabel="µs per sample")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_png(fig, path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--plot", default=None, help="write the figure here (PNG)")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    scale, depth = scaling(args.rounds)
    cpu, wall = batches(args.threads, args.rounds)
    print(f"machine: {machine()}")
    print(f"load average {load:.1f} at the start, {os.getloadavg()[0]:.1f} at the end; medians over {args.rounds} "
          "interleaved rounds\n")
    print("### CPU time per sample against the number of joints (one thread, robodyn's batch call against a "
          "Python loop over pin)\n")
    print(scaling_table(scale, depth))
    print("\n### Time per sample against the batch size (Panda)\n")
    print(batch_table(cpu, wall, args.threads))
    if args.plot:
        plot(scale, depth, cpu, wall, args.plot)
        print(f"\nwrote {args.plot}")


if __name__ == "__main__":
    main()
