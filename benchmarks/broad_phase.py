"""Benchmark: the broad phase (sweep and prune up to SWEEP_MAX boxes, a uniform grid beyond)
against the x-sweep alone and the brute-force all-pairs AABB test.

    python benchmarks/broad_phase.py [--quick]

Scenes of 10, 100, 1000 and 10,000 boxes (--quick: up to 1000) packed like a pile: a cubic grid
of spacing 1 m, half extents 0.5-0.55 m and centre offsets of +-5 cm, so that each box touches its
neighbours; and the same boxes in a row along x (spread out along the sweep axis). A sweep along
x scans each box's x-neighbours, about n^(2/3) of them in a cubic pile (n^(5/3) in all), a few
in a row; the grid tests the boxes sharing a cell, a bounded number per box in both.
Prints microseconds per call of `robodyn.contact.collision.broad_phase` when the scene moved a
little since the last call (work array passed in, as the simulator does), of the x-sweep alone
(`_sweep` along x, the previous broad phase, same situation: the stored order nearly sorted), of a brute-force all-pairs test
compiled with numba the same way, with the number of pairs (checked equal) and the ratios; then
the scaling exponents fitted (least squares in log-log) over 100..max bodies. Medians of 7 repeats.
"""

from __future__ import annotations

import os
import sys

import numpy as np
from numba import njit

sys.path.insert(0, os.path.dirname(__file__))
from _common import calls_for, machine, median_time  # noqa: E402

from robodyn.contact import collision as col  # noqa: E402
from robodyn.info import markdown_table  # noqa: E402


@njit(cache=True)
def brute_force(boxes, nbox, is_static, pairs):
    """All n (n - 1) / 2 pairs through the same closed-interval overlap test."""
    count = 0
    for i in range(nbox):
        for j in range(i + 1, nbox):
            if is_static[i] and is_static[j]:
                continue
            if (boxes[i, 0] > boxes[j, 3] or boxes[j, 0] > boxes[i, 3] or boxes[i, 1] > boxes[j, 4]
                    or boxes[j, 1] > boxes[i, 4] or boxes[i, 2] > boxes[j, 5] or boxes[j, 2] > boxes[i, 5]):
                continue
            if count < pairs.shape[0]:
                pairs[count, 0], pairs[count, 1] = i, j
            count += 1
    return count


def pile(n: int, rng, dims: int = 3) -> np.ndarray:
    """n boxes on a grid of `dims` dimensions (3: a cubic pile, 1: a row along x)."""
    side = int(np.ceil(n ** (1 / dims) - 1e-9))
    grid = np.stack(np.meshgrid(*[np.arange(side)] * dims, indexing="ij"), -1).reshape(-1, dims)[:n].astype(float)
    grid = np.c_[grid, np.zeros((n, 3 - dims))]
    centres = grid + rng.uniform(-0.05, 0.05, (n, 3))
    half = rng.uniform(0.5, 0.55, (n, 3))
    return np.c_[centres - half, centres + half]


def pair_set(pairs, count):
    return set(map(tuple, np.sort(pairs[:count], axis=1).tolist()))


def bench(n: int, dims: int) -> dict:
    rng = np.random.default_rng(n)
    boxes = pile(n, rng, dims)
    # two nearly equal scenes, as in consecutive time steps
    step = rng.normal(scale=0.01, size=(n, 3))
    moved = boxes + np.c_[step, step]
    static = np.zeros(n, bool)
    order = np.arange(n, dtype=np.int64)
    sweep_order = np.arange(n, dtype=np.int64)
    work = np.zeros(col.broad_work_size(n), np.int64)
    pairs = np.zeros((30 * n, 2), np.int64)
    found = col.broad_phase(boxes, n, static, order, pairs, work)
    got = pair_set(pairs, found)
    expect = brute_force(boxes, n, static, pairs)
    assert found == expect >= 0 and got == pair_set(pairs, expect)
    assert col._sweep(boxes, n, static, sweep_order, pairs, 0) == found
    scenes = [boxes, moved]
    flip = [0]

    def broad():
        flip[0] ^= 1
        col.broad_phase(scenes[flip[0]], n, static, order, pairs, work)

    def broad_alloc():  # no work array: allocated per call
        flip[0] ^= 1
        col.broad_phase(scenes[flip[0]], n, static, order, pairs)

    def sweep():
        flip[0] ^= 1
        col._sweep(scenes[flip[0]], n, static, sweep_order, pairs, 0)

    def brute():
        brute_force(boxes, n, static, pairs)

    axis, k = col._sweep_axis(boxes, n)
    path = "sweep x" if n <= col.SWEEP_MAX else ("sweep " + "xyz"[axis] if k <= col.SWEEP_NEIGHBOURS else "grid")
    return dict(scene={3: "cubic pile", 1: "row along x"}[dims], n=n, pairs=found, path=path,
                broad=median_time(broad, calls_for(broad)), alloc=median_time(broad_alloc, calls_for(broad_alloc)),
                sweep=median_time(sweep, calls_for(sweep)), brute=median_time(brute, calls_for(brute)))


def exponent(rows, key) -> float:
    """Least-squares slope of log(time) against log(n) over the rows with n >= 100."""
    pts = [(np.log(r["n"]), np.log(r[key])) for r in rows if r["n"] >= 100]
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])


def main() -> None:
    sizes = (10, 100, 1000) if "--quick" in sys.argv else (10, 100, 1000, 10000)
    print(machine())
    print(f"broad_phase: sweep up to {col.SWEEP_MAX} boxes, grid beyond (cell = {col.CELL_SCALE} x median extent)\n")
    results = {dims: [bench(n, dims) for n in sizes] for dims in (3, 1)}
    us = lambda t: f"{t * 1e6:.2f}"  # noqa: E731
    rows = [[r["scene"], r["n"], r["pairs"], r["path"], us(r["broad"]), us(r["alloc"]), us(r["sweep"]), us(r["brute"]),
             f"{r['sweep'] / r['broad']:.1f}", f"{r['brute'] / r['broad']:.1f}"] for dims in (3, 1) for r in results[dims]]
    print(markdown_table(["scene", "bodies", "pairs", "path", "broad_phase (µs)", "broad_phase, work allocated per call (µs)",
                          "x-sweep alone (µs)", "brute force all pairs (µs)", "sweep / broad", "brute / broad"], rows))
    print()
    fits = [[results[d][0]["scene"], f"{exponent(results[d], 'broad'):.2f}", f"{exponent(results[d], 'sweep'):.2f}",
             f"{exponent(results[d], 'brute'):.2f}"] for d in (3, 1)]
    print(markdown_table(["scene", "broad_phase: time ~ n^a, a =", "x-sweep alone", "brute force"], fits))


if __name__ == "__main__":
    main()
