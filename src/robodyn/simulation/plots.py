"""Matplotlib figures of trajectories (PNG, no screen needed)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from .._files import atomic_write_bytes


def _figure_bytes(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def _grid(n: int):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 2.6 * rows), squeeze=False, sharex=True)
    return plt, fig, axes.ravel()


def plot_trajectory(traj, out_dir: Path, prefix: str = "") -> list[Path]:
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
        plt, fig, axes = _grid(n)
        for j in range(n):
            ax = axes[j]
            for values, lab in series:
                ax.plot(traj.t, values[:, j], lw=1.0, label=lab, ls="--" if lab == "desired" else "-")
            ax.set_title(traj.joint_names[j], fontsize=9)
            ax.set_ylabel(ylabel, fontsize=8)
            ax.tick_params(labelsize=7)
        for ax in axes[n:]:
            ax.axis("off")
        axes[0].legend(fontsize=7)
        fig.suptitle(f"{name}{label}", fontsize=10)
        fig.supxlabel("t (s)", fontsize=8)
        fig.tight_layout()
        path = out_dir / f"{prefix}{name}.png"
        atomic_write_bytes(path, _figure_bytes(fig))
        plt.close(fig)
        files.append(path)
    return files
