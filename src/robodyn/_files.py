"""Files: atomic writing (a result is either fully written or not at all), and the CSV and .npz
tables that logs, trajectories and references are stored in."""

from __future__ import annotations

import gzip
import io
import os
import tempfile
import zipfile
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from .errors import DataError


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write `text` to `path` through a temporary file in the same folder and a rename."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write `data` to `path` through a temporary file in the same folder and a rename."""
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


def write_csv(path: str | os.PathLike, names: Sequence[str], data: ArrayLike, fmt: str = "%.17g",
              comments: Iterable[str] = ()) -> Path:
    """A header row `names`, then the rows of `data` (N, len(names)), as CSV written atomically;
    each of `comments` first as a '# ' line; gzip-compressed when the name ends in .gz."""
    buf = io.StringIO()
    for line in comments:
        buf.write(f"# {line}\n")
    np.savetxt(buf, data, delimiter=",", fmt=fmt, header=",".join(names), comments="")
    if Path(path).suffix == ".gz":
        return atomic_write_bytes(path, gzip.compress(buf.getvalue().encode(), mtime=0))
    return atomic_write_text(path, buf.getvalue())


def write_npz(path: str | os.PathLike, **arrays: ArrayLike) -> Path:
    """The arrays as an uncompressed .npz archive, written atomically."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return atomic_write_bytes(path, buf.getvalue())


_BINARY_SIGNATURES = {b"\x89PNG": "a PNG image", b"PK\x03\x04": "a zip archive (an .npz?)", b"%PDF": "a PDF document",
                      b"\x93NUMPY": "a .npy array", b"\x1f\x8b": "gzip-compressed data (name it .csv.gz)",
                      b"\xff\xd8\xff": "a JPEG image", b"\x80": "a Python pickle"}
_EXPECTED_CSV = "expected comma-separated UTF-8 text: a header row of names, then rows of numbers"


def _csv_text(path: Path, data: bytes) -> str:
    """The text of a CSV file's bytes, or a DataError saying what the bytes are instead."""
    for signature, what in _BINARY_SIGNATURES.items():
        if data.startswith(signature):
            raise DataError(f"{path}: the file is {what}, not a CSV table; {_EXPECTED_CSV}")
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise DataError(f"{path}: the file is UTF-16 text; {_EXPECTED_CSV} (save it as UTF-8)")
    if b"\x00" in data[:4096]:
        raise DataError(f"{path}: the file holds binary data (NUL bytes), not a CSV table; {_EXPECTED_CSV}")
    try:
        return data.decode("utf-8-sig")  # a UTF-8 byte-order mark (spreadsheet exports) is dropped
    except UnicodeDecodeError as e:
        raise DataError(f"{path}: byte {e.start} is not UTF-8 text; {_EXPECTED_CSV}") from None


def _header(path: Path, line: str) -> list[str]:
    """The names of a CSV header line; DataError for another separator or quoted numbers."""
    if "," not in line and (";" in line or "\t" in line):
        sep = "';'" if ";" in line else "a tab"
        raise DataError(f"{path}: the header is separated by {sep}; {_EXPECTED_CSV}")
    return [h.strip().strip('"').strip("'").strip() for h in line.split(",")]


def csv_row_error(path: Path, header: Sequence[str], rows: Iterable[tuple[object, str]]) -> None:
    """DataError for the first of `rows` ((where, e.g. "line 12" or 12, the line's text)) that has
    the wrong number of fields or a field that is not a number; nothing when all are well formed."""
    for where, line in rows:
        label = f"line {where}" if isinstance(where, int) else str(where)
        fields = line.rstrip("\r\n").split(",")
        if len(fields) != len(header):
            raise DataError(f"{path}: {label} has {len(fields)} fields, the header {len(header)}") from None
        for name, field in zip(header, fields, strict=True):
            try:
                float(field)
            except ValueError:
                quoted = " (quoted)" if field.strip().startswith(('"', "'")) else ""
                raise DataError(f"{path}: {label}, column {name!r}: {field.strip()!r} is not a number"
                                f"{quoted}; {_EXPECTED_CSV}") from None


def read_csv(path: str | os.PathLike) -> tuple[list[str], list[str], np.ndarray]:
    """(comment lines without their '#', header names, data (N, len(header))) of a CSV file written
    by `write_csv` or by hand (.gz read compressed; a UTF-8 byte-order mark and quoted header names
    are accepted); errors name the file, row and column, and say what was expected."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise DataError(f"{path}: cannot read the file ({e.strerror or e})") from None
    if path.suffix == ".gz":
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError) as e:
            raise DataError(f"{path}: not a readable gzip-compressed CSV file ({e})") from None
    text = _csv_text(path, raw)
    lines = [ln for ln in text.splitlines() if ln.strip()]
    comments = [ln.lstrip()[1:].strip() for ln in lines if ln.lstrip().startswith("#")]
    lines = [ln for ln in lines if not ln.lstrip().startswith("#")]
    if not lines:
        raise DataError(f"{path}: the file is empty")
    header = _header(path, lines[0])
    try:
        data = np.loadtxt(lines[1:], delimiter=",", ndmin=2) if len(lines) > 1 else np.zeros((0, len(header)))
    except ValueError:
        csv_row_error(path, header, [(f"data row {k}", line) for k, line in enumerate(lines[1:], start=1)])
        raise
    if data.shape[1] != len(header):
        raise DataError(f"{path}: rows have {data.shape[1]} fields, the header {len(header)}")
    return comments, header, data


def read_npz(path: str | os.PathLike, required: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """The arrays of an .npz archive (never unpickled); DataError naming the file when it is not an
    .npz archive, holds pickled objects, or lacks one of the `required` arrays."""
    path = Path(path)
    expected = "expected an .npz archive of numeric arrays (numpy.savez)"
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError as e:
        raise DataError(f"{path}: cannot read the file ({e.strerror or e})") from None
    if not head.startswith(b"PK"):
        what = ("a single .npy array" if head.startswith(b"\x93NUMPY") else
                "a Python pickle, which is never loaded" if head.startswith(b"\x80") else
                f"not a zip archive (it starts with {head!r})")
        raise DataError(f"{path}: the file is {what}; {expected}")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except ValueError as e:
        if "pickle" in str(e):
            raise DataError(f"{path}: the archive holds Python objects, which are never unpickled; {expected}") from None
        raise DataError(f"{path}: not a readable .npz archive ({e}); {expected}") from None
    except (OSError, EOFError, zipfile.BadZipFile) as e:
        raise DataError(f"{path}: not a readable .npz archive ({e}); {expected}") from None
    missing = [k for k in required if k not in arrays]
    if missing:
        raise DataError(f"{path}: missing arrays {missing}; the archive has {sorted(arrays)}")
    return arrays
