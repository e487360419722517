"""Benchmark: robodyn's dynamics against Pinocchio, measured in the same run.

    python benchmarks/dynamics.py [--batch 10000] [--threads 2]
    perf stat -e instructions:u python benchmarks/dynamics.py --loop rnea [--peer pinocchio] [--calls 100000]

Prints one Markdown table per robot (Panda, UR5, 30-joint chain): microseconds per call for a
single sample from Python, and per sample for a batch, for robodyn and Pinocchio (a Python
loop over pin.rnea / pin.aba / pin.crba, and Pinocchio's own parallel batch over a ModelPool
with the same number of threads), with the ratios. Then the first-call compile time of the
whole dynamics set with an empty numba cache, and the load time with a warm one. Medians of
7 repeats; the machine is shared, so read ratios rather than absolute times. With --loop, it
only calls one single-sample function many times, for counting instructions, which a loaded
machine does not change: subtract a run with --calls 0 (imports, set-up, the warm-up call).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from collections.abc import Callable

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import pinocchio as pin  # noqa: E402
from _common import calls_for, machine, median_time, run_python  # noqa: E402

import robodyn  # noqa: E402
from robodyn.info import markdown_table  # noqa: E402


def pin_model(model: robodyn.Model):
    return pin.buildModelFromXML(model.to_urdf())


def samples(model: robodyn.Model, batch: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Q, V, A and the torques TAU = rnea(Q, V, A), (batch, n) each."""
    rng = np.random.default_rng(0)
    Q = model.random_configuration(batch, seed=1)
    V = rng.normal(size=(batch, model.nv))
    A = rng.normal(size=(batch, model.nv))
    return Q, V, A, robodyn.inverse_dynamics(model, Q, V, A, friction=False, armature=False)


def single_calls(model: robodyn.Model, pmodel, pdata, q, v, a, tau) -> dict[str, tuple[Callable, Callable]]:
    """Per algorithm, one sample from Python: (robodyn's call, Pinocchio's)."""
    return {
        "inverse dynamics (RNEA)": (lambda: robodyn.inverse_dynamics(model, q, v, a, friction=False, armature=False),
                                    lambda: pin.rnea(pmodel, pdata, q, v, a)),
        "forward dynamics (ABA)": (lambda: robodyn.forward_dynamics(model, q, v, tau, friction=False, armature=False),
                                   lambda: pin.aba(pmodel, pdata, q, v, tau)),
        "mass matrix (CRBA)": (lambda: robodyn.mass_matrix(model, q, armature=False), lambda: pin.crba(pmodel, pdata, q)),
        "Coriolis matrix": (lambda: robodyn.coriolis_matrix(model, q, v),
                            lambda: pin.computeCoriolisMatrix(pmodel, pdata, q, v)),
        "torque regressor": (lambda: robodyn.joint_torque_regressor(model, q, v, a, armature=False),
                             lambda: pin.computeJointTorqueRegressor(pmodel, pdata, q, v, a)),
    }


LOOP_NAMES = {"rnea": "inverse dynamics (RNEA)", "aba": "forward dynamics (ABA)", "crba": "mass matrix (CRBA)",
              "coriolis": "Coriolis matrix", "regressor": "torque regressor"}


def loop_single_call(name: str, peer: str, calls: int) -> None:
    """Call one algorithm's single-sample function `calls` times on the Panda (after one warm-up
    call), for instruction counts: ``perf stat -e instructions:u`` of N + 1 calls minus 1 call."""
    model = robodyn.load("panda")
    pmodel = pin_model(model)
    Q, V, A, TAU = samples(model, 1)
    cases = single_calls(model, pmodel, pmodel.createData(), Q[0], V[0], A[0], TAU[0])
    fn = cases[LOOP_NAMES[name]][0 if peer == "robodyn" else 1]
    fn()
    for _ in range(calls):
        fn()


def bench_robot(model: robodyn.Model, batch: int, threads: int) -> list[list]:
    pmodel = pin_model(model)
    pdata = pmodel.createData()
    Q, V, A, TAU = samples(model, batch)
    q, v, a, tau = Q[0], V[0], A[0], TAU[0]
    pool = pin.ModelPool(pmodel, threads)
    QT, VT, AT, TT = (np.asfortranarray(X.T) for X in (Q, V, A, TAU))
    out = np.zeros((model.nv, batch), order="F")

    def pin_loop(fn):
        def run():
            for k in range(batch):
                fn(k)
        return run

    batched = {
        "inverse dynamics (RNEA)": (
            lambda: robodyn.inverse_dynamics(model, Q, V, A, friction=False, armature=False),
            pin_loop(lambda k: pin.rnea(pmodel, pdata, Q[k], V[k], A[k])),
            lambda: pin.rneaInParallel(threads, pool, QT, VT, AT, out),
        ),
        "forward dynamics (ABA)": (
            lambda: robodyn.forward_dynamics(model, Q, V, TAU, friction=False, armature=False),
            pin_loop(lambda k: pin.aba(pmodel, pdata, Q[k], V[k], TAU[k])),
            lambda: pin.abaInParallel(threads, pool, QT, VT, TT, out),
        ),
        "mass matrix (CRBA)": (
            lambda: robodyn.mass_matrix(model, Q, armature=False),
            pin_loop(lambda k: pin.crba(pmodel, pdata, Q[k])),
            None,
        ),
        "Coriolis matrix": (
            lambda: robodyn.coriolis_matrix(model, Q, V),
            pin_loop(lambda k: pin.computeCoriolisMatrix(pmodel, pdata, Q[k], V[k])),
            None,
        ),
        "torque regressor": (
            lambda: robodyn.joint_torque_regressor(model, Q, V, A, armature=False),
            pin_loop(lambda k: pin.computeJointTorqueRegressor(pmodel, pdata, Q[k], V[k], A[k])),
            None,
        ),
    }
    single = single_calls(model, pmodel, pdata, q, v, a, tau)
    cases = {name: (*single[name], *fns) for name, fns in batched.items()}
    rows = []
    for name, (rd1, pin1, rdN, pinN, pinP) in cases.items():
        rd1()
        t_rd1 = median_time(rd1, calls_for(rd1)) * 1e6
        t_pin1 = median_time(pin1, calls_for(pin1)) * 1e6
        rdN()
        t_rdN = median_time(rdN, 1, repeat=7) / batch * 1e6
        t_pinN = median_time(pinN, 1, repeat=3) / batch * 1e6
        t_pinP = median_time(pinP, 1, repeat=7) / batch * 1e6 if pinP is not None else None
        rows.append([
            name, f"{t_rd1:.2f}", f"{t_pin1:.2f}", f"{t_rd1 / t_pin1:.2f}",
            f"{t_rdN:.3f}", f"{t_pinN:.3f}", f"{t_pinN / t_rdN:.1f}x",
            f"{t_pinP:.3f}" if t_pinP is not None else "-",
            f"{t_pinP / t_rdN:.2f}x" if t_pinP is not None else "-",
        ])
    return rows


COMPILE = """
import time
t0 = time.perf_counter()
import numpy as np, robodyn
t1 = time.perf_counter()
for m in (robodyn.load("panda"), robodyn.robots.tree(5, 2)):
    q, v = m.random_configuration(seed=0), np.ones(m.nv)
    Q, V = q[None].repeat(3, 0), v[None].repeat(3, 0)
    for x, y in ((q, v), (Q, V)):
        robodyn.inverse_dynamics(m, x, y, y)
        robodyn.forward_dynamics(m, x, y, y)
        robodyn.mass_matrix(m, x)
        robodyn.coriolis_matrix(m, x, y)
        robodyn.joint_torque_regressor(m, x, y, y)
        robodyn.kinetic_energy(m, x, y)
        robodyn.inverse_dynamics(m, x, y, y, f_ext=np.zeros((m.nbodies, 6)))
        robodyn.forward_dynamics(m, x, y, y, f_ext=np.zeros((m.nbodies, 6)))
print(t1 - t0, time.perf_counter() - t1)
"""


def compile_times() -> tuple[float, float, float]:
    """(import s, first calls with an empty cache s, first calls with a warm cache s)."""
    with tempfile.TemporaryDirectory() as cache:
        env = {"NUMBA_CACHE_DIR": cache}
        imp, cold = map(float, run_python(COMPILE, env).split())
        _, warm = map(float, run_python(COMPILE, env).split())
    return imp, cold, warm


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=10_000)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--loop", choices=list(LOOP_NAMES),
                        help="only call this single-sample function --calls times on the Panda (for perf stat)")
    parser.add_argument("--peer", choices=["robodyn", "pinocchio"], default="robodyn")
    parser.add_argument("--calls", type=int, default=100_000)
    args = parser.parse_args()
    if args.loop:
        loop_single_call(args.loop, args.peer, args.calls)
        return
    robodyn.set_num_threads(args.threads)
    print(f"machine: {machine()}")
    print(f"batch of {args.batch} samples, {args.threads} threads for robodyn and pin.*InParallel; "
          "times in microseconds (median of 7 runs)\n")
    headers = ["algorithm", "robodyn 1 call", "pin 1 call", "ratio rd/pin", "robodyn batch /sample",
               "pin loop /sample", "speed-up vs loop", "pin parallel /sample", "speed-up vs pin parallel"]
    for name, model in (("Panda (7 DoF)", robodyn.load("panda")), ("UR5 (6 DoF)", robodyn.load("ur5")),
                        ("chain of 30 joints", robodyn.robots.chain(30))):
        print(f"### {name}\n")
        print(markdown_table(headers, bench_robot(model, args.batch, args.threads)))
        print()
    imp, cold, warm = compile_times()
    print(f"compile: import {imp:.2f} s; first calls of the whole dynamics set (one and batch samples, "
          f"serial and branched models, with and without external forces) {cold:.1f} s with an empty numba cache, "
          f"{warm:.2f} s with the cache filled")


if __name__ == "__main__":
    main()
