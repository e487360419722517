"""Getting started: load a robot, look at its frames, and evaluate the dynamics at one pose.

    python examples/getting_started.py [out_dir]

The Panda at its named "home" configuration: the tool frame's pose, the world Jacobian at
the tool and its manipulability, the gravity torques and the mass matrix. Then the planar
two-link arm, whose tip position has a closed form to compare with. Prints each figure on a
line `name: values` and saves getting_started.png (the Panda's joint origins at home, seen from
the side).
"""

from __future__ import annotations

import numpy as np
from _common import output_dir, plt, save

import robodyn


def main() -> None:
    out = output_dir(__doc__)
    panda = robodyn.load("panda")
    q = panda.named_configurations["home"]
    print(f"panda nq, nv: {panda.nq} {panda.nv}")
    print(f"panda total mass (kg): {panda.total_mass:.4f}")

    T = robodyn.frame_pose(panda, q, "panda_hand_tcp")  # 4 x 4, world <- tool
    print("tcp position (m):", " ".join(f"{round(x, 5) + 0.0:.5f}" for x in T[:3, 3]))
    J = robodyn.frame_jacobian(panda, q, "panda_hand_tcp", reference="aligned")  # 6 x 7, [linear; angular]
    print(f"manipulability sqrt(det(J J^T)): {np.sqrt(np.linalg.det(J @ J.T)):.6f}")

    g = robodyn.gravity_torques(panda, q)  # N m
    print("gravity torques (N m):", " ".join(f"{x:.4f}" for x in g))
    M = robodyn.mass_matrix(panda, q)  # kg m^2, with the armature
    print("mass matrix diagonal (kg m^2):", " ".join(f"{x:.5f}" for x in np.diag(M)))

    arm = robodyn.load("planar2")  # l1 = l2 = 1 m, joints about z
    q2 = np.array([0.3, 0.5])
    tip = robodyn.frame_pose(arm, q2, "tool")[:3, 3]
    print("planar2 tip at (0.3, 0.5) rad (m):", " ".join(f"{x:.6f}" for x in tip[:2]))

    poses = robodyn.forward_kinematics(panda, q)  # all body and frame poses at once
    origins = np.array([poses.body(name)[:3, 3] for name in panda.body_names])
    fig, ax = plt.subplots(figsize=(4.2, 4.2))
    ax.plot(origins[:, 0], origins[:, 2], "o-", color="tab:blue", label="joint origins")
    ax.plot(T[0, 3], T[2, 3], "s", color="tab:red", label="panda_hand_tcp")
    ax.set(xlabel="x (m)", ylabel="z (m)", title="Panda at home (side view)", aspect="equal")
    ax.legend(loc="lower right")
    save(fig, out, "getting_started.png")


if __name__ == "__main__":
    main()
