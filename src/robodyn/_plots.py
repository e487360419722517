"""Matplotlib off-screen (no display needed): figures saved as PNG, atomically."""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ._files import atomic_write_bytes

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def pyplot():
    """matplotlib.pyplot on the Agg (file-only) backend; imported on first use, not with robodyn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def joint_grid(n: int, panel_width: float = 3.6):
    """A figure with one panel per joint, at most 4 per row: (fig, flat array of axes)."""
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    fig, axes = pyplot().subplots(rows, cols, figsize=(panel_width * cols, 2.6 * rows), squeeze=False, sharex=True)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    return fig, axes.ravel()


def save_png(fig: Figure, path: str | os.PathLike) -> Path:
    """Write `fig` to `path` as PNG (110 dpi) atomically and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    pyplot().close(fig)
    return atomic_write_bytes(path, buf.getvalue())
