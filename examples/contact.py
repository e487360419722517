"""Contact: a box slides to rest on the ground, with soft contact and with rigid (exact Coulomb) contact.

    python examples/contact.py [out_dir]

The built-in box_on_plane scene (a 1 kg box, 0.1 m on a side, mu = 0.5 on a ground plane) starts
resting on the ground with 1 m/s along x. Coulomb friction decelerates it at mu g, so it stops
after v0 / (mu g) = 0.204 s, v0^2 / (2 mu g) = 0.102 m down the ground. Simulated for 0.5 s
with a spring-damper soft contact (after the advisor's check of the step) and with the rigid
NCP solver; prints the stopping distance and time of each against the closed form, the rigid
solver's worst residual, and saves contact.png (x(t) of both against the closed form).
"""

from __future__ import annotations

import numpy as np
from _common import output_dir, plt, save

import robodyn
from robodyn.contact import advise

MU, G, V0 = 0.5, 9.81, 1.0


def stop(traj: robodyn.Trajectory) -> tuple[float, float]:
    """(distance m, time s) at which the box's x velocity first falls below 1 mm/s."""
    x, vx = traj.q[:, 0], np.gradient(traj.q[:, 0], traj.t)
    k = int(np.argmax(vx < 1e-3))
    return float(x[-1] - x[0]), float(traj.t[k])


def main() -> None:
    out = output_dir(__doc__)
    scene = robodyn.load("box_on_plane")  # q: box position, quaternion (x, y, z, w); v: body twist [linear; angular]
    q0 = scene.initial_configuration()
    v0 = np.zeros(scene.nv)
    v0[0] = V0
    d_exact, t_exact = V0**2 / (2 * MU * G), V0 / (MU * G)
    print(f"closed form: stops after {d_exact:.4f} m at t = {t_exact:.4f} s")

    soft = robodyn.SoftContact(stiffness=1e5, damping=500.0)
    advice = advise(scene, soft)
    print(f"advisor: stable step {1e3 * advice.stable_dt:.3f} ms for semi-implicit Euler (using 0.2 ms), resting "
          f"penetration {1e3 * max(advice.resting_penetration.values()):.3f} mm")
    runs = {
        "soft": robodyn.simulate(scene, None, q0, v0, duration=0.5, dt=2e-4, contact=soft),
        "rigid (ncp)": robodyn.simulate(scene, None, q0, v0, duration=0.5, dt=1e-3,
                                        contact=robodyn.RigidContact(solver="ncp")),
    }
    for name, traj in runs.items():
        d, t = stop(traj)
        print(f"{name}: stops after {d:.4f} m at t = {t:.4f} s (distance error {100 * (d / d_exact - 1):+.2f} %)")
    r = runs["rigid (ncp)"].solver
    print(f"rigid solver: worst de Saxce residual {np.max(r.residual):.1e}, max penetration {1e3 * np.max(r.penetration):.3f} mm")

    fig, ax = plt.subplots(figsize=(5.5, 3.2))
    t = np.linspace(0.0, 0.5, 200)
    ax.plot(t, np.where(t < t_exact, V0 * t - 0.5 * MU * G * t**2, d_exact), color="0.6", lw=4, label="closed form")
    for name, traj in runs.items():
        ax.plot(traj.t, traj.q[:, 0] - q0[0], "--", label=name)
    ax.set(xlabel="t (s)", ylabel="x (m)", title="a box sliding to rest, mu = 0.5")
    ax.legend()
    save(fig, out, "contact.png")


if __name__ == "__main__":
    main()
