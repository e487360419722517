"""Benchmark: steps per second of robodyn's simulator against MuJoCo, measured in the same run.

    python benchmarks/simulate.py [--steps 10000]

The Panda at dt = 1 ms: robodyn under computed-torque control (semi-implicit Euler and RK4)
and passive, against MuJoCo stepping the same arm (the same URDF with visual and collision
geometry stripped, so no contacts) passively with its loop in C (mj_step with nstep), with
its Euler (semi-implicit) and RK4 integrators. Medians of 5 runs.

Joint limits, like for like, in two settings:
  off: robodyn position_limits="ignore" (joints pass their limits); MuJoCo with the limit
       constraint disabled (opt.disableflags |= mjDSBL_LIMIT), so neither side checks a limit.
  on:  robodyn position_limits="clamp" (after each step a joint past a limit is put back on it
       and its velocity into the limit zeroed: an inelastic hard stop, a comparison per joint);
       MuJoCo's default: every step it finds the joints at or past their range and, when any is,
       adds a soft limit constraint (solref/solimp defaults) that its Newton solver solves with
       the dynamics (no constraint rows and no solver work while no joint is at a limit).
"steps at a limit": the share of steps that end with a joint at or beyond a limit on each side
(from one more run with the same settings, MuJoCo stepped from Python to see every step).
"""

from __future__ import annotations

import argparse
import os
import re
import sys

sys.path.insert(0, os.path.dirname(__file__))
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from _common import machine, median_time  # noqa: E402

import robodyn  # noqa: E402
from robodyn.control import ComputedTorque  # noqa: E402
from robodyn.control.study import study_reference  # noqa: E402
from robodyn.info import markdown_table  # noqa: E402


def mujoco_model(model: robodyn.Model):
    text = open(model.source).read()
    text = re.sub(r"<collision>.*?</collision>", "", text, flags=re.S)
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    return mujoco.MjModel.from_xml_string(text)


def at_limit(q, lower, upper) -> float:
    """Share of samples (rows of q) with a joint at or beyond one of its limits."""
    q = np.atleast_2d(q)
    return float(np.mean(np.any((q <= lower) | (q >= upper), axis=1)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000)
    args = parser.parse_args()
    n, dt = args.steps, 1e-3
    model = robodyn.load("panda")
    q0 = model.named_configurations["home"]
    reference = study_reference(model, q0)
    ct = ComputedTorque.from_bandwidth(model, 20.0, 1.0, friction=True)

    def rd(controller, integrator, limits):
        def run():
            return robodyn.simulate(model, controller, q0, None, n * dt, dt, integrator=integrator,
                                    reference=reference, torque_limits=False, position_limits=limits,
                                    friction=True)  # the URDF's joint damping, as MuJoCo applies it
        traj = run()
        return n / median_time(run, 1, repeat=5), at_limit(traj.q[1:], model.lower, model.upper)

    mm = mujoco_model(model)
    mm.opt.timestep = dt
    md = mujoco.MjData(mm)
    flags = mm.opt.disableflags

    def mj(integrator, limits: bool):
        mm.opt.integrator = integrator
        mm.opt.disableflags = flags if limits else flags | mujoco.mjtDisableBit.mjDSBL_LIMIT

        def run():
            mujoco.mj_resetData(mm, md)
            md.qpos[:] = q0
            mujoco.mj_step(mm, md, nstep=n)
        run()
        rate = n / median_time(run, 1, repeat=5)
        mujoco.mj_resetData(mm, md)
        md.qpos[:] = q0
        qs = np.empty((n, mm.nq))
        for k in range(n):
            mujoco.mj_step(mm, md)
            qs[k] = md.qpos
        return rate, at_limit(qs, model.lower, model.upper)

    rows = []
    for limits, rd_limits in (("off", "ignore"), ("on", "clamp")):
        on = limits == "on"
        mj_euler, mj_rk4 = mj(mujoco.mjtIntegrator.mjINT_EULER, on), mj(mujoco.mjtIntegrator.mjINT_RK4, on)
        for label, controller, integrator, peer, peer_label in (
            ("robodyn, computed torque, semi-implicit Euler", ct, "semi-implicit-euler", mj_euler, "MuJoCo Euler, passive"),
            ("robodyn, computed torque, RK4", ct, "rk4", mj_rk4, "MuJoCo RK4, passive"),
            ("robodyn, passive, semi-implicit Euler", None, "semi-implicit-euler", mj_euler, "MuJoCo Euler, passive"),
            ("robodyn, passive, RK4", None, "rk4", mj_rk4, "MuJoCo RK4, passive"),
        ):
            rate, share = rd(controller, integrator, rd_limits)
            rows.append([label, f"{limits} ({rd_limits} / {'solver' if on else 'disabled'})", f"{rate:,.0f}",
                         peer_label, f"{peer[0]:,.0f}", f"{rate / peer[0]:.2f}", f"{share:.0%} / {peer[1]:.0%}"])
    print(f"machine: {machine()}")
    print(f"Panda, dt = 1 ms, {n} steps per run, median of 5 runs, one thread\n")
    print(markdown_table(["simulation", "joint limits (robodyn / MuJoCo)", "steps/s", "peer", "peer steps/s", "ratio",
                          "steps at a limit robodyn / MuJoCo"], rows))


if __name__ == "__main__":
    main()
