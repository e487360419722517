"""Shared by the guide's example scripts: the output folder argument and the figure saving."""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402

DEFAULT_OUT = Path(__file__).resolve().parent.parent / "docs" / "images"


def output_dir(doc: str) -> Path:
    """The folder named on the command line (default docs/images/), created if missing."""
    parser = argparse.ArgumentParser(description=doc.strip().splitlines()[0])
    parser.add_argument("out", nargs="?", default=str(DEFAULT_OUT), help="folder for the plot (default docs/images/)")
    out = Path(parser.parse_args().out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def save(fig, out: Path, name: str) -> Path:
    """Write `fig` as out/name (PNG, 90 dpi: small enough for the pages) and close it."""
    path = out / name
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    print(f"plot: {path}")
    return path
