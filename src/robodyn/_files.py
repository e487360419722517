"""Files: atomic writing (a result is either fully written or not at all), and the CSV and .npz
tables that logs, trajectories and references are stored in."""

from __future__ import annotations

import gzip
import io
import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import DataError


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write `text` to `path` through a temporary file in the same folder and a rename."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_csv(path: str | os.PathLike, names, data, fmt: str = "%.17g", comments=()) -> Path:
    """A header row `names`, then the rows of `data` (N, len(names)), as CSV written atomically;
    each of `comments` first as a '# ' line; gzip-compressed when the name ends in .gz."""
    buf = io.StringIO()
    for line in comments:
        buf.write(f"# {line}\n")
    np.savetxt(buf, data, delimiter=",", fmt=fmt, header=",".join(names), comments="")
    if Path(path).suffix == ".gz":
        return atomic_write_bytes(path, gzip.compress(buf.getvalue().encode(), mtime=0))
    return atomic_write_text(path, buf.getvalue())


def write_npz(path: str | os.PathLike, **arrays) -> Path:
    """The arrays as an uncompressed .npz archive, written atomically."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return atomic_write_bytes(path, buf.getvalue())


def read_csv(path: Path) -> tuple[list[str], list[str], np.ndarray]:
    """(comment lines without their '#', header names, data (N, len(header))) of a CSV file written
    by `write_csv` or by hand (.gz read compressed); errors name the file, row and column."""
    if path.suffix == ".gz":
        try:
            text = gzip.decompress(path.read_bytes()).decode()
        except (OSError, EOFError, UnicodeDecodeError) as e:
            raise DataError(f"{path}: not a readable gzip-compressed CSV file ({e})") from None
    else:
        text = path.read_text()
    lines = [ln for ln in text.splitlines() if ln.strip()]
    comments = [ln.lstrip()[1:].strip() for ln in lines if ln.lstrip().startswith("#")]
    lines = [ln for ln in lines if not ln.lstrip().startswith("#")]
    if not lines:
        raise DataError(f"{path}: the file is empty")
    header = [h.strip() for h in lines[0].split(",")]
    try:
        data = np.loadtxt(lines[1:], delimiter=",", ndmin=2) if len(lines) > 1 else np.zeros((0, len(header)))
    except ValueError:
        for k, line in enumerate(lines[1:], start=1):
            fields = line.split(",")
            if len(fields) != len(header):
                raise DataError(f"{path}: data row {k} has {len(fields)} fields, the header {len(header)}") from None
            for name, field in zip(header, fields):
                try:
                    float(field)
                except ValueError:
                    raise DataError(f"{path}: data row {k}, column {name!r}: {field.strip()!r} is not a number") from None
        raise
    if data.shape[1] != len(header):
        raise DataError(f"{path}: rows have {data.shape[1]} fields, the header {len(header)}")
    return comments, header, data
