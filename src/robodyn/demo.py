"""`robodyn demo`: the library's pipeline on the built-in Panda, step by step."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from .calibration.demo import run_calibration_demo
from .contact.demo import run_contact_demo
from .control.study import compare_controllers
from .dynamics import coriolis_matrix, forward_dynamics, gravity_torques, inverse_dynamics, mass_matrix
from .identification.demo import run_identification_demo
from .kinematics import frame_jacobian, frame_pose
from .robots import load
from .viewer import ViewerWarning, animate


def section(title: str) -> None:
    print(f"\n== {title} " + "=" * max(0, 70 - len(title)))


def run_demo(out_dir: str = "out/demo") -> int:
    model = load("panda")
    section("model")
    print(model.summary())
    q = model.named_configurations["home"]
    section("kinematics at the home configuration")
    print("q =", q)
    print("end-effector (panda_hand_tcp) pose in the world frame:")
    print(frame_pose(model, q, "panda_hand_tcp"))
    print("frame Jacobian (world-aligned, rows [linear; angular]):")
    print(frame_jacobian(model, q, "panda_hand_tcp", reference="aligned"))

    section("the manipulator equations at home, moving at 0.5 rad/s on every joint")
    v, a = np.full(model.nv, 0.5), np.zeros(model.nv)
    print("gravity torques g(q) [N m]      =", gravity_torques(model, q))
    print("Coriolis torques C(q, qd) qd    =", coriolis_matrix(model, q, v) @ v)
    tau = inverse_dynamics(model, q, v, a)
    print("inverse dynamics tau (a = 0)    =", tau)
    print("forward dynamics of that tau    =", forward_dynamics(model, q, v, tau))
    print("mass matrix M(q) [kg m^2]:")
    print(mass_matrix(model, q))

    section("control: PID against computed torque, with and without model error")
    study = compare_controllers(model)
    print(study.summary())
    files = study.write_plots(Path(out_dir) / "control")
    print(f"plots: {len(files)} PNG files in {Path(out_dir) / 'control'}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ViewerWarning)  # the built-in Panda ships no meshes: capsules
        replay = animate(model, study.row("computed-torque", "none").trajectory, Path(out_dir) / "control" / "replay.html",
                         title="computed torque on the Panda")
    print(f"3-D replay of the computed-torque run (open it in a browser; every simulating section writes one): {replay}")

    section("contact: soft contact against analytic cases, the Panda pushing a box")
    print(run_contact_demo(str(Path(out_dir) / "contact")))

    section("identification: excite, record, identify, control with the identified model")
    print(run_identification_demo(model, out_dir))

    section("kinematic calibration of a simulated, perturbed Panda")
    print(run_calibration_demo(str(Path(out_dir) / "calibration")))
    return 0
