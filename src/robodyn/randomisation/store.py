"""The sweep's columnar store: one Parquet file per finished batch of worlds, each written to a
temporary name and renamed (atomic on POSIX), so a sweep killed at any instant leaves only whole
files. `sweep.json` records the spec (its TOML text), seed, design, scenario, gains and the
robodyn version; a resumed sweep must match it.

    out/sweep.json
    out/parts/part-000000-<pid>-<n>.parquet   (one row per world)
    out/results.parquet                       (all parts, sorted by world index; written at the end)
"""

from __future__ import annotations

import json
import os
import uuid
from pathlib import Path

import numpy as np

from ..errors import RobodynError

META = "sweep.json"


class SweepError(RobodynError, RuntimeError):
    """A sweep cannot start, go on or resume (names the store, backend or world)."""


def _pa():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise SweepError("sweeps store results as Parquet and need pyarrow: pip install 'robodyn[sweep]'") from None
    return pa, pq


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


class Store:
    """Parquet parts under `out_dir` (created); `meta` is what sweep.json holds. This opens the store
    to write (one writer: the sweep); Store.open reads one, even while its sweep runs."""

    def __init__(self, out_dir, meta: dict, resume: bool = False):
        self.dir = Path(out_dir)
        self.parts = self.dir / "parts"
        meta_path = self.dir / META
        if meta_path.exists() and not resume:
            raise SweepError(f"{str(self.dir)!r} already holds a sweep ({META}); resume it with --resume "
                             "(resume=True) or choose another output directory")
        if resume and meta_path.exists():
            old = json.loads(meta_path.read_text(encoding="utf-8"))
            for key in ("spec", "seed", "scenario", "design", "gains", "rigid", "identified"):
                if (old.get(key) or None) != (meta.get(key) or None):  # a missing key is the default
                    raise SweepError(f"cannot resume the sweep in {str(self.dir)!r}: its {key} differs from this "
                                     f"run's (stored {str(old.get(key))[:80]!r})")
            meta = {**old, "n": max(int(old.get("n", 0)), int(meta["n"]))}
        self.parts.mkdir(parents=True, exist_ok=True)
        for stale in self.parts.glob(".*.tmp"):  # half-written files of a killed run (not of a live writer)
            if not _writer_alive(stale.name):
                stale.unlink(missing_ok=True)
        _atomic_write_text(meta_path, json.dumps(meta, indent=1))
        self.meta = meta
        self._written = 0

    @classmethod
    def open(cls, out_dir) -> "Store":
        """The store of the sweep in `out_dir`, to read: nothing on disk changes, so it is safe while
        that sweep runs (constructing a Store would clear its half-written parts)."""
        store = cls.__new__(cls)
        store.dir = Path(out_dir)
        store.parts = store.dir / "parts"
        store.meta = read_meta(out_dir)
        store._written = 0
        return store

    def part_files(self) -> list[Path]:
        return sorted(self.parts.glob("part-*.parquet"))

    def done_indices(self) -> np.ndarray:
        """World indices already stored (sorted)."""
        _, pq = _pa()
        idx = [pq.read_table(f, columns=["index"]).column("index").to_numpy() for f in self.part_files()]
        return np.sort(np.concatenate(idx)) if idx else np.zeros(0, dtype=np.int64)

    def write(self, rows: list[dict]) -> Path:
        """Store finished worlds as one new part (atomic); OSError (a full disk) propagates."""
        pa, pq = _pa()
        path = self.parts / f"part-{os.getpid()}-{self._written:06d}-{uuid.uuid4().hex[:8]}.parquet"
        tmp = self.parts / f".{path.name}.tmp"
        try:
            pq.write_table(pa.Table.from_pylist(rows), tmp)
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        self._written += 1
        return path

    def read(self):
        """All stored worlds as one pyarrow Table sorted by index (missing extras are null)."""
        pa, pq = _pa()
        files = self.part_files()
        if not files:
            return pa.table({"index": pa.array([], pa.int64())})
        table = pa.concat_tables([pq.read_table(f) for f in files], promote_options="default")
        return table.sort_by("index")

    def consolidate(self) -> Path:
        """Write out/results.parquet (all parts, with the sweep's metadata in the schema) atomically."""
        pa, pq = _pa()
        table = self.read()
        table = table.replace_schema_metadata({b"robodyn.sweep": json.dumps(self.meta).encode()})
        path = self.dir / "results.parquet"
        tmp = self.dir / ".results.parquet.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, path)
        return path


def _writer_alive(name: str) -> bool:
    """A temporary part `.part-<pid>-...` belongs to a process that still runs (its writer, or one
    that took its id: then it is kept, harmlessly, until that one ends)."""
    try:
        pid = int(name.split("-")[1])
    except (IndexError, ValueError):
        return False
    if pid == os.getpid():
        return False  # this process is not writing yet
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def read_meta(out_dir) -> dict:
    path = Path(out_dir) / META
    if not path.is_file():
        raise SweepError(f"no sweep in {str(out_dir)!r} (no {META})")
    return json.loads(path.read_text(encoding="utf-8"))
