"""Motion logs read a chunk of rows at a time: CSV, gzip-compressed CSV (.csv.gz) and Parquet,
for logs too large to hold in memory.

    for chunk in LogChunks(model, "log.parquet", chunk_rows=100_000):
        ...  # a checked MotionLog of at most 100,000 rows, rows numbered as in the file

The columns are those of robodyn.identification.load_log (`columns` maps other names, currents
with torque constants). CSV is parsed by pyarrow when it is installed (fast) and by numpy
otherwise; Parquet needs pyarrow (``pip install pyarrow``, in robodyn's ``sweep`` and ``test``
extras). Each chunk passes the checks of load_log that need no look at the rest of the file:
time increases (across chunk boundaries too), positions and torques in plausible units, rows
with NaN or inf dropped (the warning, or the error above 10 % of the rows, comes once at the
end of the file). A malformed row is a DataError naming the file and its line.
"""

from __future__ import annotations

import gzip
import io
import itertools
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from .._files import _header, csv_row_error
from ..errors import DataError
from ..model.model import Model
from .data import ColumnPlan, MotionLog, check_log_units, check_time, drop_nonfinite, nonfinite_rows

Array = np.ndarray
CHUNK_ROWS = 100_000  # rows per chunk by default


def _pyarrow(what: str):
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise DataError(f"{what} needs pyarrow: pip install pyarrow (or robodyn[sweep])") from None
    return pyarrow


def _has_pyarrow() -> bool:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


class LogChunks:
    """The checked chunks (MotionLog, at most `chunk_rows` rows) of a log file, read lazily;
    iterating again reads the file again. After an iteration: `rows` (data rows read),
    `dropped` (numbers of the rows with NaN or inf); during one, `fraction` of the file read."""

    def __init__(self, model: Model, path: str | os.PathLike, *, chunk_rows: int = CHUNK_ROWS,
                 columns: dict[str, str] | None = None, torque_constants: ArrayLike | None = None,
                 check_units: bool = True, engine: str = "auto"):
        self.model, self.path = model, Path(path)
        if not self.path.is_file():
            raise DataError(f"log file not found: {str(self.path)!r}")
        if int(chunk_rows) < 1:
            raise DataError(f"chunk_rows must be at least 1, got {chunk_rows}")
        if engine not in ("auto", "pyarrow", "numpy"):
            raise DataError(f"engine must be 'auto', 'pyarrow' or 'numpy', got {engine!r}")
        self.parquet = self.path.suffix == ".parquet"
        if self.parquet:
            _pyarrow(f"{self.path}: reading Parquet")
        elif engine == "pyarrow":
            _pyarrow(f"{self.path}: engine='pyarrow'")
        self.engine = "pyarrow" if self.parquet or (engine != "numpy" and _has_pyarrow()) else "numpy"
        self.chunk_rows, self.columns, self.torque_constants = int(chunk_rows), columns, torque_constants
        self.check_units = check_units
        self.fraction, self.rows, self.dropped = 0.0, 0, np.zeros(0, int)
        self.plan = ColumnPlan(model, self.path, self.header(), columns, torque_constants)  # missing columns: now

    def header(self) -> list[str]:
        """The file's column names."""
        if self.parquet:
            import pyarrow.parquet as pq

            return list(pq.ParquetFile(self.path).schema_arrow.names)
        return _csv_start(self.path)[1]

    def __iter__(self) -> Iterator[MotionLog]:
        src = f"{self.path}: "
        before, dropped, self.rows, self.fraction = None, [], 0, 0.0
        for data, first_row in _rechunk(self._blocks(), self.chunk_rows):
            t, q, dq, tau = self.plan.arrays(data)
            rows = np.arange(first_row, first_row + len(t))
            log, bad = drop_nonfinite(MotionLog(t, q, dq, tau, self.model.joint_names, str(self.path), rows))
            dropped.append(bad)
            self.rows = int(rows[-1])
            if len(log) == 0:
                continue
            check_time(log, src, before)
            if self.check_units:
                check_log_units(self.model, log, src)
            before = float(log.t[-1])
            yield log
        self.dropped = np.concatenate(dropped) if dropped else np.zeros(0, int)
        if len(self.dropped):
            nonfinite_rows(self.dropped, self.rows, src)
        self.fraction = 1.0

    def _blocks(self) -> Iterator[Array]:
        """Blocks (k, header columns) of the file's data rows, in order (any sizes)."""
        if self.parquet:
            yield from self._parquet_blocks()
        elif self.engine == "pyarrow":
            yield from self._arrow_csv_blocks()
        else:
            yield from self._numpy_csv_blocks()

    def _parquet_blocks(self) -> Iterator[Array]:
        import pyarrow as pa
        import pyarrow.parquet as pq

        # a row group at a time (iter_batches reads ahead: 2.2 GB resident for a 1.7 GB file)
        f = pq.ParquetFile(self.path, pre_buffer=False)
        names, total = f.schema_arrow.names, max(f.metadata.num_rows, 1)
        used = [names[k] for k in self.plan.used]
        done = 0
        for group in range(f.num_row_groups):
            table = f.read_row_group(group, columns=used, use_threads=False)
            for batch in table.to_batches(max_chunksize=self.chunk_rows):
                data = np.empty((batch.num_rows, len(names)))
                for name in used:
                    data[:, names.index(name)] = batch.column(name).cast(pa.float64()).to_numpy(zero_copy_only=False)
                done += batch.num_rows
                self.fraction = done / total
                yield data
            del table

    def _arrow_csv_blocks(self) -> Iterator[Array]:
        import pyarrow as pa
        import pyarrow.csv as pacsv

        skip, header = _csv_start(self.path)
        raw = pa.OSFile(str(self.path))
        size = max(os.path.getsize(self.path), 1)
        stream = pa.CompressedInputStream(raw, "gzip") if self.path.suffix == ".gz" else raw
        names = [f"c{k}" for k in range(len(header))]  # positional: the header was parsed by _csv_start
        used = [names[k] for k in self.plan.used]
        options = (pacsv.ReadOptions(column_names=names, skip_rows=skip, block_size=1 << 22),
                   pacsv.ParseOptions(),
                   pacsv.ConvertOptions(column_types={n: pa.float64() for n in names}, include_columns=used,
                                        null_values=[], strings_can_be_null=False))
        done = 0
        try:
            reader = pacsv.open_csv(stream, *options)
            for batch in reader:
                data = np.empty((batch.num_rows, len(header)))
                for name in used:
                    data[:, int(name[1:])] = batch.column(name).to_numpy(zero_copy_only=False)
                done += batch.num_rows
                self.fraction = raw.tell() / size
                yield data
        except pa.ArrowInvalid:
            _find_bad_row(self.path, skip, header, done)
            raise
        finally:
            raw.close()

    def _numpy_csv_blocks(self) -> Iterator[Array]:
        skip, header = _csv_start(self.path)
        size = max(os.path.getsize(self.path), 1)
        with open(self.path, "rb") as raw:
            text = io.TextIOWrapper(gzip.GzipFile(fileobj=raw) if self.path.suffix == ".gz" else raw,
                                    encoding="utf-8-sig")
            line_no = skip
            for _ in range(skip):
                text.readline()
            while True:
                lines = list(itertools.islice(text, self.chunk_rows))
                if not lines:
                    return
                numbered = [(line_no + k + 1, ln) for k, ln in enumerate(lines) if ln.strip()
                            and not ln.lstrip().startswith("#")]
                line_no += len(lines)
                body = [ln for _, ln in numbered]
                try:
                    data = np.loadtxt(body, delimiter=",", ndmin=2) if body else np.zeros((0, len(header)))
                except ValueError:
                    csv_row_error(self.path, header, numbered)
                    raise
                if data.shape[1] != len(header):
                    csv_row_error(self.path, header, numbered)
                self.fraction = raw.tell() / size
                yield data


def _csv_start(path: Path) -> tuple[int, list[str]]:
    """(lines before the first data row: comments, blank lines and the header; the header's names)."""
    opener = gzip.open if path.suffix == ".gz" else open
    try:
        with opener(path, "rt", encoding="utf-8-sig") as f:
            for k, line in enumerate(f):
                if line.strip() and not line.lstrip().startswith("#"):
                    return k + 1, _header(path, line.rstrip("\r\n"))
    except (OSError, EOFError, UnicodeDecodeError) as e:
        raise DataError(f"{path}: not a readable CSV file ({e})") from None
    raise DataError(f"{path}: the file is empty")


def _find_bad_row(path: Path, skip: int, header: list[str], done: int) -> None:
    """DataError naming the first malformed line at or after data row `done` (pyarrow names none)."""
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt", encoding="utf-8-sig") as f:
        numbered, data_rows = [], 0
        for k, line in enumerate(f, start=1):
            if k <= skip or not line.strip() or line.lstrip().startswith("#"):
                if k > skip and line.lstrip().startswith("#"):
                    raise DataError(f"{path}: line {k} is a comment among the data rows; comments go before the "
                                    "header")
                continue
            data_rows += 1
            if data_rows <= done:
                continue
            numbered.append((k, line))
            if len(numbered) >= 10_000:
                csv_row_error(path, header, numbered)
                numbered = []
        csv_row_error(path, header, numbered)


def _rechunk(blocks: Iterator[Array], size: int) -> Iterator[tuple[Array, int]]:
    """(block of exactly `size` rows, the first's data-row number from 1), the last one shorter."""
    pending, count, first = [], 0, 1
    for block in blocks:
        pending.append(block)
        count += len(block)
        while count >= size:
            data = np.concatenate(pending) if len(pending) > 1 else pending[0]
            yield data[:size], first
            first += size
            rest = data[size:]
            pending, count = ([rest] if len(rest) else []), len(rest)
    if count:
        yield (np.concatenate(pending) if len(pending) > 1 else pending[0]), first


def read_whole(model: Model, path: str | os.PathLike, *, columns: dict[str, str] | None = None,
               torque_constants: ArrayLike | None = None) -> MotionLog:
    """The whole log in memory (unchecked beyond what each chunk is checked for): what load_log
    reads Parquet files with."""
    chunks = list(LogChunks(model, path, chunk_rows=1 << 20, columns=columns, torque_constants=torque_constants,
                            check_units=False))
    if not chunks:
        raise DataError(f"{path}: the log has no data rows")
    return concat_logs(chunks)


def concat_logs(logs: list[MotionLog]) -> MotionLog:
    """One MotionLog of consecutive chunks of a log (with their row numbers)."""
    if len(logs) == 1:
        return logs[0]
    cat = lambda name: np.concatenate([getattr(c, name) for c in logs])  # noqa: E731
    return MotionLog(cat("t"), cat("q"), None if logs[0].dq is None else cat("dq"), cat("tau"), logs[0].joint_names,
                     logs[0].source, cat("rows"))
