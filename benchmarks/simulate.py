"""Benchmark: steps per second of robodyn's simulator against MuJoCo, measured in the same run.

    python benchmarks/simulate.py [--steps 10000]

The Panda at dt = 1 ms: robodyn under computed-torque control (semi-implicit Euler and RK4)
and passive, against MuJoCo stepping the same arm (the same URDF with visual and collision
geometry stripped, so no contacts) passively with its loop in C (mj_step with nstep), with
its Euler (semi-implicit) and RK4 integrators. Medians of 5 runs.
"""

from __future__ import annotations

import argparse
import os
import re
import sys

sys.path.insert(0, os.path.dirname(__file__))
import mujoco  # noqa: E402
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000)
    args = parser.parse_args()
    n, dt = args.steps, 1e-3
    model = robodyn.load("panda")
    q0 = model.named_configurations["home"]
    reference = study_reference(model, q0)
    ct = ComputedTorque.from_bandwidth(model, 20.0, 1.0)

    def rd(controller, integrator):
        def run():
            robodyn.simulate(model, controller, q0, None, n * dt, dt, integrator=integrator, reference=reference,
                             torque_limits=False, position_limits="ignore")
        run()
        return n / median_time(run, 1, repeat=5)

    mm = mujoco_model(model)
    mm.opt.timestep = dt
    md = mujoco.MjData(mm)

    def mj(integrator):
        mm.opt.integrator = integrator

        def run():
            mujoco.mj_resetData(mm, md)
            md.qpos[:] = q0
            mujoco.mj_step(mm, md, nstep=n)
        run()
        return n / median_time(run, 1, repeat=5)

    rows = []
    mj_euler, mj_rk4 = mj(mujoco.mjtIntegrator.mjINT_EULER), mj(mujoco.mjtIntegrator.mjINT_RK4)
    for label, controller, integrator, peer, peer_label in (
        ("robodyn, computed torque, semi-implicit Euler", ct, "semi-implicit-euler", mj_euler, "MuJoCo Euler, passive"),
        ("robodyn, computed torque, RK4", ct, "rk4", mj_rk4, "MuJoCo RK4, passive"),
        ("robodyn, passive, semi-implicit Euler", None, "semi-implicit-euler", mj_euler, "MuJoCo Euler, passive"),
        ("robodyn, passive, RK4", None, "rk4", mj_rk4, "MuJoCo RK4, passive"),
    ):
        rate = rd(controller, integrator)
        rows.append([label, f"{rate:,.0f}", peer_label, f"{peer:,.0f}", f"{rate / peer:.2f}"])
    print(f"machine: {machine()}")
    print(f"Panda, dt = 1 ms, {n} steps per run, median of 5 runs, one thread\n")
    print(markdown_table(["simulation", "steps/s", "peer", "peer steps/s", "ratio"], rows))


if __name__ == "__main__":
    main()
