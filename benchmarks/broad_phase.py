"""Benchmark: the sweep-and-prune broad phase against the brute-force all-pairs AABB test.

    python benchmarks/broad_phase.py

Scenes of 10, 100 and 1000 boxes packed like a pile: a cubic grid of spacing 1 m, half
extents 0.5-0.55 m and centre offsets of +-5 cm, so that each box touches its neighbours; and
the same boxes in a row along x (spread out along the sweep axis). A sweep along x scans each
box's x-neighbours, about n^(2/3) of them in a cubic pile, a few in a row.
Prints microseconds per call of `robodyn.contact.collision.broad_phase` when the scene moved a
little since the last call (the stored order is nearly sorted: insertion sort), from a random
order (a full sort), and of a brute-force all-pairs test compiled with numba the same way, with
the number of pairs (checked equal) and the brute/sweep ratio. Medians of 7 repeats.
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
    side = int(np.ceil(n ** (1 / dims)))
    grid = np.stack(np.meshgrid(*[np.arange(side)] * dims, indexing="ij"), -1).reshape(-1, dims)[:n].astype(float)
    grid = np.c_[grid, np.zeros((n, 3 - dims))]
    centres = grid + rng.uniform(-0.05, 0.05, (n, 3))
    half = rng.uniform(0.5, 0.55, (n, 3))
    return np.c_[centres - half, centres + half]


def bench(n: int, dims: int) -> list:
    rng = np.random.default_rng(n)
    boxes = pile(n, rng, dims)
    # two nearly equal scenes, as in consecutive time steps
    step = rng.normal(scale=0.01, size=(n, 3))
    moved = boxes + np.c_[step, step]
    static = np.zeros(n, bool)
    order = np.arange(n, dtype=np.int64)
    pairs = np.zeros((30 * n, 2), np.int64)
    found = col.broad_phase(boxes, n, static, order, pairs)
    assert found == brute_force(boxes, n, static, pairs) >= 0
    scenes = [boxes, moved]
    flip = [0]

    def coherent():
        flip[0] ^= 1
        col.broad_phase(scenes[flip[0]], n, static, order, pairs)

    shuffled = rng.permutation(n).astype(np.int64)

    def scratch():
        order[:] = shuffled
        col.broad_phase(boxes, n, static, order, pairs)

    def brute():
        brute_force(boxes, n, static, pairs)

    t_coh = median_time(coherent, calls_for(coherent))
    t_scr = median_time(scratch, calls_for(scratch))
    t_bru = median_time(brute, calls_for(brute))
    return [{3: "cubic pile", 1: "row along x"}[dims], n, found, f"{t_coh * 1e6:.2f}", f"{t_scr * 1e6:.2f}", f"{t_bru * 1e6:.2f}", f"{t_bru / t_coh:.1f}"]


def main() -> None:
    print(machine())
    rows = [bench(n, dims) for dims in (3, 1) for n in (10, 100, 1000)]
    print(markdown_table(["scene", "bodies", "pairs", "sweep, after a small motion (µs)", "sweep, from a random order (µs)",
                          "brute force all pairs (µs)", "brute / sweep"], rows))


if __name__ == "__main__":
    main()
