"""Simulation and control: joint PID against computed torque on a fast move, with model error.

    python examples/control.py [out_dir]

The Panda follows a move out and back (0.8 rad on every joint and back in 1.2 s, a quintic spline),
simulated with RK4 at 1 kHz with the URDF's joint damping acting on the plant. Both
controllers get the same feedback bandwidth (omega = 20 rad/s, zeta = 1): computed torque
through its error dynamics, PID joint by joint through the diagonal of M at the start pose.
Then the controller's model is wrong: inertias scaled by +-20 %, or a 2 kg payload at the
flange that only the plant carries. Prints the RMS tracking error of each run and saves
control.png (the error norm over time).
"""

from __future__ import annotations

import numpy as np
from _common import output_dir, plt, save

import robodyn
from robodyn.control import PID, ComputedTorque, via_points

OMEGA, ZETA = 20.0, 1.0


def main() -> None:
    out = output_dir(__doc__)
    panda = robodyn.load("panda")
    q0 = panda.named_configurations["home"]
    ref = via_points([q0, q0 + 0.8, q0], times=[0.0, 0.6, 1.2])  # a quintic spline, at rest at both ends
    loaded = panda.with_payload("panda_hand_tcp", 2.0)

    def ct(model):
        return ComputedTorque.from_bandwidth(model, OMEGA, ZETA, friction=True)  # also cancels the joint damping

    pid = PID.from_bandwidth(panda, OMEGA, ZETA, q_ref=q0)
    runs = {  # name: (plant, controller)
        "PID": (panda, pid),
        "PID, 2 kg payload": (loaded, pid),
        "computed torque": (panda, ct(panda)),
        "computed torque, inertia +20 %": (panda, ct(panda.with_scaled_inertia(1.2))),
        "computed torque, inertia -20 %": (panda, ct(panda.with_scaled_inertia(0.8))),
        "computed torque, 2 kg payload": (loaded, ct(panda)),
    }
    fig, ax = plt.subplots(figsize=(6.5, 3.4))
    rms = {}
    for name, (plant, controller) in runs.items():
        traj = robodyn.simulate(plant, controller, q0, None, duration=1.5, dt=1e-3, reference=ref,
                                integrator="rk4", friction=True, torque_limits=False)
        rms[name] = float(np.sqrt(np.mean(traj.rms_error() ** 2)))
        print(f"RMS tracking error, {name} (mrad): {1e3 * rms[name]:.3f}")
        ax.semilogy(traj.t, np.linalg.norm(traj.q_des - traj.q, axis=1) + 1e-9, label=name)
    print(f"PID / computed torque RMS error ratio: {rms['PID'] / rms['computed torque']:.1f}")
    ax.set(xlabel="t (s)", ylabel="|q_d - q| (rad)", title="tracking error, omega = 20 rad/s")
    ax.legend(fontsize=7, ncol=2)
    save(fig, out, "control.png")


if __name__ == "__main__":
    main()
