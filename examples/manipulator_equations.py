"""The manipulator equations M(q) qdd + C(q, qd) qd + g(q) = tau, term by term, on the planar arm.

    python examples/manipulator_equations.py [out_dir]

robodyn's mass matrix (CRBA), Coriolis matrix and gravity torques (RNEA) of the two-link planar
arm against the textbook's closed forms (links of 1 m and 1 kg, centres of mass at mid-link,
thin-rod inertias), over 200 random states; then two structural properties on the Panda:
M symmetric positive definite, and Mdot - 2C skew-symmetric (Mdot by central differences
along the motion). Saves manipulator_equations.png: M(q) against q2, closed form and robodyn.
"""

from __future__ import annotations

import numpy as np
from _common import output_dir, plt, save

import robodyn

L1, LC1, LC2, M1, M2, G = 1.0, 0.5, 0.5, 1.0, 1.0, 9.81
I1 = I2 = 1.0 / 12.0  # m l^2 / 12, about the centre of mass


def closed_form(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M, C, g of the planar two-link arm (gravity along -y, joints about z)."""
    c1, c2, s2, c12 = np.cos(q[0]), np.cos(q[1]), np.sin(q[1]), np.cos(q[0] + q[1])
    m11 = M1 * LC1**2 + I1 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2) + I2
    m12 = M2 * (LC2**2 + L1 * LC2 * c2) + I2
    m22 = M2 * LC2**2 + I2
    h = -M2 * L1 * LC2 * s2
    C = np.array([[h * v[1], h * (v[0] + v[1])], [-h * v[0], 0.0]])
    g = np.array([(M1 * LC1 + M2 * L1) * G * c1 + M2 * LC2 * G * c12, M2 * LC2 * G * c12])
    return np.array([[m11, m12], [m12, m22]]), C, g


def main() -> None:
    out = output_dir(__doc__)
    arm = robodyn.load("planar2")
    rng = np.random.default_rng(0)
    q, v = rng.uniform(-np.pi, np.pi, (200, 2)), rng.normal(size=(200, 2))
    M, C, g = robodyn.mass_matrix(arm, q), robodyn.coriolis_matrix(arm, q, v), robodyn.gravity_torques(arm, q)
    ref = [closed_form(qk, vk) for qk, vk in zip(q, v, strict=True)]
    for name, ours, k in (("M", M, 0), ("C", C, 1), ("g", g, 2)):
        err = max(np.abs(o - r[k]).max() for o, r in zip(ours, ref, strict=True))
        print(f"planar2 max |{name} - closed form|: {err:.2e}")

    panda = robodyn.load("panda")
    qp, vp = panda.random_configuration(seed=1), rng.normal(size=7)
    Mp = robodyn.mass_matrix(panda, qp)
    print(f"panda M symmetric to: {np.abs(Mp - Mp.T).max():.1e}, smallest eigenvalue (kg m^2): "
          f"{np.linalg.eigvalsh(Mp).min():.4f}")
    eps = 1e-6
    Mdot = (robodyn.mass_matrix(panda, qp + eps * vp) - robodyn.mass_matrix(panda, qp - eps * vp)) / (2 * eps)
    N = Mdot - 2 * robodyn.coriolis_matrix(panda, qp, vp)
    print(f"panda max |N + N^T| with N = Mdot - 2C: {np.abs(N + N.T).max():.1e} (|Mdot| max {np.abs(Mdot).max():.2f})")
    tau = robodyn.inverse_dynamics(panda, qp, vp, np.zeros(7))
    split = robodyn.coriolis_torques(panda, qp, vp) + robodyn.gravity_torques(panda, qp)
    print(f"panda max |rnea(q, v, 0) - (C v + g)|: {np.abs(tau - split).max():.1e}")

    q2 = np.linspace(-np.pi, np.pi, 121)
    grid = np.column_stack([np.zeros_like(q2), q2])
    Mg = robodyn.mass_matrix(arm, grid)
    Mc = np.array([closed_form(x, np.zeros(2))[0] for x in grid])
    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    for (i, j), colour in zip(((0, 0), (0, 1), (1, 1)), ("tab:blue", "tab:orange", "tab:green"), strict=True):
        ax.plot(q2, Mc[:, i, j], color=colour, lw=3, alpha=0.35)
        ax.plot(q2, Mg[:, i, j], "--", color=colour, label=f"M{i + 1}{j + 1}")
    ax.set(xlabel="q2 (rad)", ylabel="kg m^2", title="planar arm M(q): closed form (wide) and CRBA (dashed)")
    ax.legend()
    save(fig, out, "manipulator_equations.png")


if __name__ == "__main__":
    main()
