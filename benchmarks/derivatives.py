"""Benchmark: robodyn's analytical derivatives against Pinocchio, measured in the same run.

    python benchmarks/derivatives.py [--batch 10000] [--threads 2]

For the Panda, a floating-base branched tree (6 + 12 DoF) and a 30-joint chain: microseconds per
call of inverse_dynamics_derivatives / forward_dynamics_derivatives for one sample from Python,
against pin.computeRNEADerivatives / pin.computeABADerivatives, and per sample for a batch
(robodyn's batched call on the given threads against a Python loop over the Pinocchio call),
with the ratios; then robodyn.step_derivatives (no peer). Medians of 7 repeats; the machine is
shared, so read ratios rather than absolute times. Last, the first-call compile time of the
derivative kernels with an empty numba cache for them (the rest of robodyn's cache warm).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import pinocchio as pin  # noqa: E402
from _common import calls_for, machine, median_time, run_python  # noqa: E402

import robodyn  # noqa: E402
from robodyn.info import markdown_table  # noqa: E402


def models():
    tree = robodyn.robots.tree(12, 3, seed=1).to_urdf()
    panda = robodyn.load("panda")
    chain = robodyn.robots.chain(30)
    return {
        "Panda (7 DoF)": (panda, pin.buildModelFromXML(panda.to_urdf())),
        "floating tree (6 + 12 DoF)": (robodyn.Model.from_urdf(tree, floating_base=True),
                                       pin.buildModelFromXML(tree, pin.JointModelFreeFlyer())),
        "chain of 30 joints": (chain, pin.buildModelFromXML(chain.to_urdf())),
    }


def bench_robot(model: robodyn.Model, pmodel, batch: int) -> list[list]:
    pdata = pmodel.createData()
    rng = np.random.default_rng(0)
    Q = model.random_configuration(batch, seed=1)
    V = rng.normal(size=(batch, model.nv))
    A = rng.normal(size=(batch, model.nv))
    TAU = robodyn.inverse_dynamics(model, Q, V, A, armature=False)
    q, v, a, tau = Q[0], V[0], A[0], TAU[0]

    def pin_loop(fn, X):
        def run():
            for k in range(batch):
                fn(pmodel, pdata, Q[k], V[k], X[k])
        return run

    cases = {
        "RNEA derivatives (dtau/dq, dtau/dv, M)": (
            lambda: robodyn.inverse_dynamics_derivatives(model, q, v, a, armature=False),
            lambda: pin.computeRNEADerivatives(pmodel, pdata, q, v, a),
            lambda: robodyn.inverse_dynamics_derivatives(model, Q, V, A, armature=False),
            pin_loop(pin.computeRNEADerivatives, A),
        ),
        "ABA derivatives (dqdd/dq, dqdd/dv, M^-1)": (
            lambda: robodyn.forward_dynamics_derivatives(model, q, v, tau, armature=False),
            lambda: pin.computeABADerivatives(pmodel, pdata, q, v, tau),
            lambda: robodyn.forward_dynamics_derivatives(model, Q, V, TAU, armature=False),
            pin_loop(pin.computeABADerivatives, TAU),
        ),
    }
    rows = []
    for name, (rd1, pin1, rdN, pinN) in cases.items():
        rd1()
        rdN()
        t_rd1 = median_time(rd1, calls_for(rd1)) * 1e6
        t_pin1 = median_time(pin1, calls_for(pin1)) * 1e6
        t_rdN = median_time(rdN, 1) / batch * 1e6
        t_pinN = median_time(pinN, 1, repeat=3) / batch * 1e6
        rows.append([name, f"{t_rd1:.2f}", f"{t_pin1:.2f}", f"{t_rd1 / t_pin1:.2f}", f"{t_rdN:.3f}",
                     f"{t_pinN:.3f}", f"{t_pinN / t_rdN:.1f}x"])
    for integrator in ("semi-implicit-euler", "rk4"):
        one = lambda i=integrator: robodyn.step_derivatives(model, q, v, tau, 1e-3, integrator=i)  # noqa: E731
        many = lambda i=integrator: robodyn.step_derivatives(model, Q, V, TAU, 1e-3, integrator=i)  # noqa: E731
        one()
        many()
        t1 = median_time(one, calls_for(one)) * 1e6
        tN = median_time(many, 1) / batch * 1e6
        rows.append([f"step derivatives ({integrator})", f"{t1:.2f}", "-", "-", f"{tN:.3f}", "-", "-"])
    return rows


COMPILE = """
import glob, os, time
import robodyn.kernels as K
for f in glob.glob(os.path.join(os.path.dirname(K.__file__), "__pycache__", "derivatives.*")):
    os.remove(f)
import numpy as np, robodyn
t0 = time.perf_counter()
m = robodyn.load("panda")
q, v = m.random_configuration(seed=0), np.ones(m.nv)
robodyn.inverse_dynamics_derivatives(m, q, v, v)
t1 = time.perf_counter()
robodyn.frame_jacobian_time_derivative(m, q, v, "panda_hand_tcp")
t2 = time.perf_counter()
robodyn.inverse_dynamics_derivatives(m, q, v, v)
robodyn.forward_dynamics_derivatives(m, q[None], v[None], v[None])
robodyn.step_derivatives(m, q, v, v, 1e-3, integrator="rk4")
robodyn.step(m, q, v, v, 1e-3)
print(t1 - t0, t2 - t1, time.perf_counter() - t2)
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=10_000)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--no-compile", action="store_true", help="skip the compile-time measurement")
    args = parser.parse_args()
    robodyn.set_num_threads(args.threads)
    print(f"machine: {machine()}")
    print(f"batch of {args.batch} samples, {args.threads} threads for robodyn's batch; times in microseconds "
          "(median of 7 runs); armature and friction off on both sides\n")
    headers = ["algorithm", "robodyn 1 call", "pin 1 call", "ratio rd/pin", "robodyn batch /sample",
               "pin loop /sample", "speed-up vs loop"]
    for name, (model, pmodel) in models().items():
        print(f"### {name}\n")
        print(markdown_table(headers, bench_robot(model, pmodel, args.batch)))
        print()
    if not args.no_compile:
        kernel, frame, rest = map(float, run_python(COMPILE).split())
        print(f"compile (the derivative kernels' cache emptied, the rest warm): the one derivative kernel "
              f"{kernel:.1f} s, the frame Jacobian derivative {frame:.1f} s, every other first call {rest:.2f} s")


if __name__ == "__main__":
    main()
