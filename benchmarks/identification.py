"""Benchmark: identification time and memory for 10^4, 10^5 and 10^6 samples of the Panda in
memory, and for a log of 10^7 rows streamed from disk (CSV.gz and Parquet).

    python benchmarks/identification.py [--dir DIR] [--stream-rows 1e7] [--skip-memory]

In memory: samples of a 5-harmonic Fourier excitation with torques from a perturbed Panda plus
1 % noise (generated in memory, not timed); ordinary least squares on the 64 base parameters
(inertial and friction) accumulated in chunks of 10,000 samples. Peak memory is the largest numpy
allocation above the input data during the fit (tracemalloc), and the process's maximum resident
size.

Streamed: a synthetic 1 kHz log (`write_log`: jitter, stale rows, noise, rounded as real logs
print) written once into DIR as CSV.gz and Parquet (needs pyarrow), then, each in a fresh
process, a pass that only parses it, one that also prepares it, and whole OLS fits through
robodyn.identification.StreamedSamples at decimation 5 (robodyn identify's) and 1: wall and CPU
time, and peak RSS (getrusage) of the child.
"""

from __future__ import annotations

import os
import resource
import sys
import time
import tracemalloc
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _common import machine  # noqa: E402

import robodyn  # noqa: E402
from robodyn.control import fourier_series  # noqa: E402
from robodyn.identification import OLS, IdentificationWarning, find_base_parameters  # noqa: E402
from robodyn.identification.demo import perturbed_plant  # noqa: E402
from robodyn.identification.preprocess import Samples  # noqa: E402
from robodyn.info import markdown_table  # noqa: E402


def samples(model, plant, n: int, rng) -> Samples:
    q0 = model.named_configurations["home"]
    ref = fourier_series(q0, rng.normal(0, 0.1, (7, 5)), rng.normal(0, 0.1, (7, 5)), 10.0)
    t = np.linspace(0.0, 10.0 * max(1, n // 10_000), n, endpoint=False)
    q, v, a = ref.evaluate(t)
    tau = robodyn.inverse_dynamics(plant, q, v, a, friction=True, armature=False)
    tau += rng.normal(size=tau.shape) * 0.01 * np.sqrt(np.mean(tau**2, axis=0))
    return Samples(t, q, v, a, tau, model.joint_names)


JOINT_COLUMNS = ("q", "dq", "tau")
ROUNDING = {"t": 6, "q": 7, "dq": 6, "tau": 4}  # decimals written: µs, a 23-bit encoder, as real logs print


def log_rows(model, plant, ref, start: int, count: int, rng) -> dict:
    """Rows start..start+count of a 1 kHz log of `plant` following `ref` (period 10 s): time stamps
    with 0.2 ms jitter, 5 % stale rows (the previous row repeated under a new stamp), velocity noise
    0.01 rad/s and torque noise 1 % of each joint's RMS, rounded as ROUNDING."""
    k = np.arange(start, start + count)
    t = k * 1e-3 + rng.uniform(-2e-4, 2e-4, count)
    q, v, a = ref.evaluate(t)
    tau = robodyn.inverse_dynamics(plant, q, v, a, friction=True, armature=False)
    tau += rng.normal(size=tau.shape) * np.array([0.3, 0.3, 0.1, 0.2, 0.03, 0.03, 0.01])
    v = v + rng.normal(0, 0.01, v.shape)
    stale = np.flatnonzero(rng.random(count) < 0.05)
    stale = stale[stale > 0]
    for X in (q, v, tau):
        X[stale] = X[stale - 1]  # a repeated value: the row before (itself not stale, as is most likely)
    cols = {"t": np.round(t, ROUNDING["t"])}
    for name, X in zip(JOINT_COLUMNS, (q, v, tau), strict=True):
        for j, joint in enumerate(model.joint_names):
            cols[f"{name}_{joint}"] = np.round(X[:, j], ROUNDING[name])
    return cols


def write_log(path: str, rows: int, chunk: int = 500_000, seed: int = 3) -> None:
    """A synthetic Panda log of `rows` rows as CSV.gz or Parquet (by the name), written chunk by
    chunk with pyarrow (row groups of 100,000 rows)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    model = robodyn.load("panda")
    plant = perturbed_plant(model)
    rng = np.random.default_rng(seed)
    ref = fourier_series(model.named_configurations["home"], rng.normal(0, 0.12, (7, 5)), rng.normal(0, 0.12, (7, 5)),
                         10.0)
    tmp = path + ".partial"
    writer = None
    sink = pa.CompressedOutputStream(tmp, "gzip") if path.endswith(".gz") else None
    try:
        for start in range(0, rows, chunk):
            table = pa.table(log_rows(model, plant, ref, start, min(chunk, rows - start), rng))
            if sink is not None:
                pacsv.write_csv(table, sink, pacsv.WriteOptions(include_header=start == 0, quoting_style="none"))
            else:
                writer = writer or pq.ParquetWriter(tmp, table.schema)
                writer.write_table(table, row_group_size=100_000)
    finally:
        for f in (sink, writer):
            if f is not None:
                f.close()
    os.replace(tmp, path)


STREAM_OPTIONS = dict(cutoff=10.0, trim=0.2, min_speed=0.05)  # robodyn identify's, decimation per row


def child(path: str, what: str, decimate: int, chunk_rows: int) -> None:
    """In a fresh process: one streamed pass over `path` and its figures as JSON on stdout.
    what: "read" (parse the file only), "prepare" (and preprocess it) or "fit" (the whole OLS)."""
    import json

    from threadpoolctl import threadpool_limits

    from robodyn.identification import StreamedSamples
    from robodyn.identification.logstream import LogChunks
    from robodyn.progress import ProgressBar

    warnings.simplefilter("ignore", IdentificationWarning)
    threadpool_limits(limits=1, user_api="blas")  # as robodyn identify runs (numba's kernels use both cores)
    model = robodyn.load("panda")
    base = find_base_parameters(model, friction=True, offset=True)
    OLS(model, base=base).fit(samples(model, perturbed_plant(model), 2000, np.random.default_rng(0)))  # compile
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t0, cpu0 = time.perf_counter(), time.process_time()
    out = {}
    if what == "read":
        out["rows"] = sum(len(c) for c in LogChunks(model, path, chunk_rows=chunk_rows))
    else:
        stream = StreamedSamples(model, path, chunk_rows=chunk_rows, decimate=decimate, **STREAM_OPTIONS)
        if what == "prepare":
            out["samples"] = sum(len(c) for c in stream)
        else:
            est = OLS(model, base=base, progress=ProgressBar("identify (streamed)")).fit(stream)
            out.update(samples=est.result_.samples, cond=est.result_.cond, phi_b=est.result_.phi_b.tolist())
        out["rows"] = stream.info["raw_samples"]
    out.update(wall=time.perf_counter() - t0, cpu=time.process_time() - cpu0, rss_before=rss0,
               rss=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    print(json.dumps(out))


def run_child(path: str, what: str, decimate: int, chunk_rows: int) -> dict:
    import json
    import subprocess

    cmd = [sys.executable, __file__, "--child", path, what, str(decimate), str(chunk_rows)]
    res = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def streamed(rows: int, folder: str, chunk_rows: int, formats: tuple[str, ...] = ("csv.gz", "parquet")) -> None:
    """The streamed table: a log of `rows` rows as CSV.gz and Parquet in `folder` (written once)."""
    paths = [os.path.join(folder, f"panda_{rows}.{ext}") for ext in formats]
    for path in paths:
        if not os.path.exists(path):
            t0 = time.perf_counter()
            write_log(path, rows)
            print(f"wrote {path} in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    table = []
    for path in paths:
        size = os.path.getsize(path) / 2**20
        passes = (("read", 5), ("prepare", 5), ("fit", 5), ("fit", 1)) if path.endswith(".gz") else \
            (("read", 5), ("fit", 5))
        for what, decimate in passes:
            r = run_child(path, what, decimate, chunk_rows)
            print(f"{os.path.basename(path)} {what} decimate {decimate}: "
                  + ", ".join(f"{k} {v}" for k, v in r.items() if k != "phi_b"), file=sys.stderr, flush=True)
            table.append([os.path.basename(path), f"{size:.0f}", what, decimate if what != "read" else "-",
                          f"{r['rows']:,}", f"{r['samples']:,}" if "samples" in r else "-", f"{r['wall']:.1f}",
                          f"{r['cpu']:.1f}", f"{r['rss']:.0f}", f"{r['cond']:.3g}" if "cond" in r else "-"])
    print(f"\nStreamed from disk, {chunk_rows:,} rows per chunk, each line a fresh process (peak RSS includes "
          "robodyn, numba and pyarrow: 240-290 MiB before the log is opened)\n")
    print(markdown_table(["file", "MiB", "pass", "decimate", "rows", "regression samples", "wall s", "CPU s",
                          "peak RSS MiB", "condition number"], table))


def main() -> None:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stream-rows", type=float, default=1e7, help="rows of the streamed log (0: skip)")
    parser.add_argument("--dir", default=None, help="where the streamed logs are written once (default: a temp dir)")
    parser.add_argument("--chunk-rows", type=int, default=100_000)
    parser.add_argument("--skip-memory", action="store_true", help="only the streamed table")
    parser.add_argument("--formats", default="csv.gz,parquet", help="the streamed files (default csv.gz,parquet)")
    parser.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        path, what, decimate, chunk_rows = args.child
        return child(path, what, int(decimate), int(chunk_rows))
    print(f"machine: {machine()}")
    if not args.skip_memory:
        in_memory()
    if args.stream_rows:
        import tempfile

        folder = args.dir or tempfile.mkdtemp(prefix="robodyn-bench-")
        streamed(int(args.stream_rows), folder, args.chunk_rows, tuple(args.formats.split(",")))


def in_memory() -> None:
    # random samples excite some parameters poorly; the %sigma warnings are expected and not the subject here
    warnings.simplefilter("ignore", IdentificationWarning)
    model = robodyn.load("panda")
    plant = perturbed_plant(model)
    base = find_base_parameters(model, friction=True, offset=True)
    OLS(model, base=base).fit(samples(model, plant, 2000, np.random.default_rng(0)))  # compile
    rows = []
    for n in (10_000, 100_000, 1_000_000):
        data = samples(model, plant, n, np.random.default_rng(1))
        tracemalloc.start()
        t0 = time.perf_counter()
        est = OLS(model, base=base).fit(data)
        elapsed = time.perf_counter() - t0
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        input_mb = sum(x.nbytes for x in (data.t, data.q, data.v, data.a, data.tau)) / 2**20
        rows.append([f"{n:,}", f"{elapsed:.2f}", f"{peak / 2**20:.0f}", f"{input_mb:.0f}", f"{rss:.0f}",
                     f"{est.result_.cond:.3g}"])
    print("Panda, OLS on 64 base parameters (43 inertial + 21 friction), chunks of 10,000 samples\n")
    print(markdown_table(["samples", "fit time s", "peak fit memory MiB", "input data MiB", "max RSS MiB",
                          "condition number"], rows))


if __name__ == "__main__":
    main()
