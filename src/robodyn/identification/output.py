"""An output folder written as a unit (identify, calibrate).

    check_output(out, OUTPUTS)                  # before the fit: writable, not holding foreign files
    with staged_output(out, OUTPUTS) as stage:  # write every file into `stage`
        ...
    # on success `stage` replaces `out`; on any exception (Ctrl-C included) `out` is untouched

The files go into a temporary sibling folder (``.<name>.tmp-*``) that is renamed into place at
the end, after the previous folder is moved aside; a reader sees the old complete set or the
new one, never a mix, and files of an earlier run (a stale model.urdf) do not survive. An
existing folder is replaced only when it holds nothing but files these commands write, so a
mistaken ``-o .`` never deletes a user's files. Strict JSON: `json_text` refuses NaN and inf
(they become null).
"""

from __future__ import annotations

import fnmatch
import json
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from ..errors import RobodynError

#: the names identify and calibrate write (patterns; *.html: the demo's 3-D views); an existing folder with
#: others is not replaced
OUTPUTS = ("parameters.json", "report.md", "model.urdf", "calibration.json", "*.png", "*.html")


class OutputError(RobodynError, OSError):
    """The output folder cannot be written (read-only, full disk, foreign files, not a folder)."""


def _foreign(path: Path, known: Iterable[str]) -> list[str]:
    known = tuple(known)
    return sorted(p.name for p in path.iterdir()
                  if not (p.is_file() and any(fnmatch.fnmatch(p.name, k) for k in known)))


def check_output(path, known: Iterable[str] = OUTPUTS) -> Path:
    """Raise OutputError unless `path` can become the output folder: its parent can be created
    and written, and an existing `path` is a folder holding only files named like `known`."""
    out = Path(path)
    if out.exists():
        if not out.is_dir():
            raise OutputError(f"output folder {str(out)!r} exists and is not a folder")
        foreign = _foreign(out, known)
        if foreign:
            shown = ", ".join(foreign[:5]) + (" ..." if len(foreign) > 5 else "")
            raise OutputError(f"output folder {str(out)!r} holds files robodyn did not write ({shown}); it would be "
                              "replaced as a whole: choose a new or empty folder")
    parent = out.absolute().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        probe = tempfile.mkdtemp(prefix=f".{out.name}.probe-", dir=parent)
        os.rmdir(probe)
    except OSError as e:
        raise OutputError(f"cannot write the output folder {str(out)!r}: {e.strerror or e} "
                          f"(in {str(parent)!r}); choose a writable place with -o / out_dir") from None
    return out


@contextmanager
def staged_output(path, known: Iterable[str] = OUTPUTS) -> Iterator[Path]:
    """Yield a temporary sibling folder; on success it replaces `path` (see the module docstring)."""
    out = check_output(path, known)
    parent = out.absolute().parent
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=parent))
    try:
        yield stage
        _swap(stage, out)
    except OSError as e:
        if isinstance(e, OutputError):
            raise
        raise OutputError(f"cannot write the output folder {str(out)!r}: {e.strerror or e}; "
                          "the previous contents are unchanged") from e
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)


def _swap(stage: Path, out: Path) -> None:
    """Move `out` aside, `stage` into its place, and delete the old folder (restored on failure)."""
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.absolute().parent))
        os.replace(out, old / "previous")
    try:
        os.replace(stage, out)
    except OSError:
        if old is not None:
            os.replace(old / "previous", out)
        raise
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def strict(x):
    """x with every non-finite float replaced by None (numpy scalars and arrays made plain)."""
    import numpy as np

    if isinstance(x, dict):
        return {k: strict(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [strict(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    return x


def json_text(data, indent: int = 1) -> str:
    """Strict JSON (no NaN or Infinity; they are written as null)."""
    return json.dumps(strict(data), indent=indent, allow_nan=False) + "\n"
