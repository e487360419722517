"""Matplotlib figures of trajectories (PNG, no screen needed)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from .._plots import joint_grid, save_png

if TYPE_CHECKING:
    from robodyn.simulation.result import Trajectory


def plot_trajectory(traj: Trajectory, out_dir: Path, prefix: str = "") -> list[Path]:
    """positions.png (q and q_des), error.png (q_des - q), torques.png, one panel per joint."""
    files = []
    n = traj.q_des.shape[1]
    if traj.q.shape[1] != n:  # a free-floating model: plot velocities instead of positions
        from dataclasses import replace

        traj = replace(traj, q=traj.v, q_des=traj.v_des)
    label = f" ({traj.controller})" if traj.controller else ""
    for name, series, ylabel in (
        ("positions", [(traj.q, "q"), (traj.q_des, "desired")], "rad"),
        ("error", [(traj.error, "q_des - q")], "rad"),
        ("torques", [(traj.tau, "tau")], "N m"),
    ):
        fig, axes = joint_grid(n)
        for j in range(n):
            ax = axes[j]
            for values, lab in series:
                ax.plot(traj.t, values[:, j], lw=1.0, label=lab, ls="--" if lab == "desired" else "-")
            ax.set_title(traj.joint_names[j], fontsize=9)
            ax.set_ylabel(ylabel, fontsize=8)
            ax.tick_params(labelsize=7)
        axes[0].legend(fontsize=7)
        fig.suptitle(f"{name}{label}", fontsize=10)
        fig.supxlabel("t (s)", fontsize=8)
        fig.tight_layout()
        files.append(save_png(fig, out_dir / f"{prefix}{name}.png"))
    return files


def plot_contacts(traj: Trajectory, out_dir: Path, prefix: str = "") -> list[Path]:
    """contact_forces.png (total normal force per geometry pair over time) and penetration.png
    (histogram of the loaded contacts' penetration depth)."""
    import numpy as np

    from .._plots import pyplot

    c = traj.contacts
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 3.2))
    nsteps = len(traj.t) - 1  # the last sample is the final state: no step, no contacts
    pairs = {tuple(p) for p in c.geometry.tolist()}
    for a, b in sorted(pairs)[:12]:
        rows = (c.geometry[:, 0] == a) & (c.geometry[:, 1] == b)
        total = np.zeros(nsteps)
        np.add.at(total, c.step[rows], c.normal_force[rows])
        ax.plot(traj.t[:nsteps], total, lw=1.0, label=f"{c.geometry_names[a]} - {c.geometry_names[b]}")
    ax.set_xlabel("t (s)", fontsize=8)
    ax.set_ylabel("normal force (N)", fontsize=8)
    if pairs:
        ax.legend(fontsize=6)
    fig.suptitle("contact forces", fontsize=10)
    fig.tight_layout()
    files = [save_png(fig, out_dir / f"{prefix}contact_forces.png")]
    fig, ax = plt.subplots(figsize=(5.0, 3.2))
    depth = c.penetration() * 1e3
    ax.hist(depth if len(depth) else [0.0], bins=40)
    ax.set_xlabel("penetration (mm)", fontsize=8)
    ax.set_ylabel("contacts", fontsize=8)
    fig.suptitle("penetration of loaded contacts", fontsize=10)
    fig.tight_layout()
    files.append(save_png(fig, out_dir / f"{prefix}penetration.png"))
    return files
