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


def joint_grid(n: int, panel_width: float = 3.6, *, per_row: int = 4, panel_height: float = 2.6,
               sharex: bool = True):
    """A figure with one panel per joint (or parameter), at most `per_row` per row: (fig, flat array
    of axes); panels beyond n are switched off."""
    cols = min(n, per_row)
    rows = int(np.ceil(n / cols))
    fig, axes = pyplot().subplots(rows, cols, figsize=(panel_width * cols, panel_height * rows), squeeze=False,
                                  sharex=sharex)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    return fig, axes.ravel()


def save_png(fig: Figure, path: str | os.PathLike) -> Path:
    """Write `fig` to `path` as PNG (110 dpi) atomically and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    pyplot().close(fig)
    return atomic_write_bytes(path, buf.getvalue())
