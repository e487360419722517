"""Forward and inverse dynamics: RNEA and ABA as inverses, external forces, analytic derivatives.

    python examples/dynamics.py [out_dir]

On the Panda: a batch of 1000 random states through inverse dynamics (RNEA) and back through
forward dynamics (ABA); ABA against M^-1 (tau - C v - g); a 20 N push at the flange as an
external force, against J^T f; the analytic derivatives of RNEA against central differences.
Saves dynamics.png: the torque of joints 2 and 4 along a quintic move, split into M(q) qdd,
C(q, qd) qd and g(q).
"""

from __future__ import annotations

import numpy as np
from _common import output_dir, plt, save

import robodyn
from robodyn.control import quintic


def main() -> None:
    out = output_dir(__doc__)
    panda = robodyn.load("panda")
    rng = np.random.default_rng(0)
    n = 1000
    q = panda.random_configuration(n, seed=1)
    v, a = rng.normal(size=(2, n, panda.nv))
    tau = robodyn.inverse_dynamics(panda, q, v, a)  # (1000, 7) N m, one call, compiled batch
    a_back = robodyn.forward_dynamics(panda, q, v, tau)
    print(f"max |ABA(RNEA(q, v, a)) - a| over {n} states: {np.abs(a_back - a).max():.1e} rad/s^2")
    M, b = robodyn.mass_matrix(panda, q[0]), robodyn.bias_torques(panda, q[0], v[0])
    print(f"max |ABA - M^-1 (tau - b)|: {np.abs(a_back[0] - np.linalg.solve(M, tau[0] - b)).max():.1e} rad/s^2")

    # a 20 N force along the flange's z axis, applied at the origin of panda_link7 (body coordinates)
    k = panda.body_id("panda_link7")
    f_ext = np.zeros((panda.nbodies, 6))
    f_ext[k, :3] = [0.0, 0.0, 20.0]
    home = panda.named_configurations["home"]
    zero = np.zeros(panda.nv)
    pushed = robodyn.inverse_dynamics(panda, home, zero, zero, f_ext=f_ext)
    J = robodyn.frame_jacobian(panda, home, "panda_link7")  # local: rows [linear; angular] in the frame
    print(f"max |tau(f_ext) - (g - J^T f)|: {np.abs(pushed - (robodyn.gravity_torques(panda, home) - J.T @ f_ext[k])).max():.1e} N m")

    dq, dv, _ = robodyn.inverse_dynamics_derivatives(panda, q[0], v[0], a[0])
    eps = 1e-6
    fd_q = np.column_stack([(robodyn.inverse_dynamics(panda, q[0] + eps * e, v[0], a[0])
                             - robodyn.inverse_dynamics(panda, q[0] - eps * e, v[0], a[0])) / (2 * eps)
                            for e in np.eye(7)])
    fd_v = np.column_stack([(robodyn.inverse_dynamics(panda, q[0], v[0] + eps * e, a[0])
                             - robodyn.inverse_dynamics(panda, q[0], v[0] - eps * e, a[0])) / (2 * eps)
                            for e in np.eye(7)])
    print(f"max |dtau/dq - central difference|: {np.abs(dq - fd_q).max():.1e}, "
          f"|dtau/dv - central difference|: {np.abs(dv - fd_v).max():.1e}")

    move = quintic(home, home + np.array([0.6, 0.5, -0.4, 0.8, 0.3, -0.5, 0.6]), duration=1.0)
    t = np.linspace(0.0, 1.0, 201)
    qs, vs, as_ = move.evaluate(t)  # (201, 7) each
    inertial = np.einsum("nij,nj->ni", robodyn.mass_matrix(panda, qs), as_)
    coriolis, gravity = robodyn.coriolis_torques(panda, qs, vs), robodyn.gravity_torques(panda, qs)
    total = robodyn.inverse_dynamics(panda, qs, vs, as_)
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2), sharex=True)
    for ax, j in zip(axes, (1, 3), strict=True):
        ax.plot(t, total[:, j], "k", lw=2.5, alpha=0.4, label="RNEA")
        for part, label in ((inertial, "M qdd"), (coriolis, "C qd"), (gravity, "g")):
            ax.plot(t, part[:, j], label=label)
        ax.set(title=f"joint {j + 1}", xlabel="t (s)", ylabel="N m")
    axes[0].legend(fontsize=8)
    save(fig, out, "dynamics.png")


if __name__ == "__main__":
    main()
