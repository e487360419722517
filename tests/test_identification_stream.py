"""Streamed identification (robodyn.identification.streaming, logstream): a log read a chunk at a
time gives the in-memory path's samples and fit, whatever the chunk size; bad files are named."""

import json
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import robodyn
from robodyn.identification import OLS, IdentificationWarning, MotionLog, StreamedSamples, load_log, prepare
from robodyn.identification.logstream import LogChunks

DATA = Path(__file__).parent / "data" / "panda-sim-excitation"
PANDA = robodyn.load("panda")
OPTIONS = dict(cutoff=10.0, trim=0.2, decimate=5, min_speed=0.05)  # robodyn identify's


@pytest.fixture(scope="module")
def hard_log(tmp_path_factory):
    """12,000 rows of the shared Panda log (stale rows, jitter) plus NaN rows, two torque spikes, a
    gap, and a segment too short to filter between two more gaps; as CSV, CSV.gz and Parquet."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        log = load_log(PANDA, DATA / "log.csv.gz")
    t, q, dq, tau = (x[:12_000].copy() for x in (log.t, log.q, log.dq, log.tau))
    q[[100, 5001], 2] = np.nan
    tau[3000, 2] += 60.0
    tau[7000, 5] -= 40.0
    keep = np.ones(len(t), bool)
    keep[6000:6100] = False  # a 0.1 s gap
    keep[9000:9100] = keep[9300:9400] = False  # a 0.2 s segment between two gaps
    folder = tmp_path_factory.mktemp("stream")
    raw = MotionLog(t[keep], q[keep], dq[keep], tau[keep], PANDA.joint_names)
    paths = {ext: raw.save(folder / f"log.{ext}") for ext in ("csv", "csv.gz")}
    pa, pq = pytest.importorskip("pyarrow"), pytest.importorskip("pyarrow.parquet")
    names = ["t"] + [f"{k}_{j}" for k in ("q", "dq", "tau") for j in PANDA.joint_names]
    pq.write_table(pa.table(dict(zip(names, np.column_stack([raw.t, raw.q, raw.dq, raw.tau]).T, strict=True))),
                   folder / "log.parquet", row_group_size=2500)
    paths["parquet"] = folder / "log.parquet"
    with pytest.warns(IdentificationWarning, match="dropped 2 rows with NaN"):
        samples = prepare(load_log(PANDA, paths["csv.gz"]), **OPTIONS)
    assert samples.info["segments"] == 3 and samples.info["outliers"] == 2  # the 0.2 s segment is skipped
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)  # %sigma of a 12 s log
        return paths, samples, OLS(PANDA).fit(samples).result_


# chunk sizes: the whole log, one that cuts the filter's windows (its context is 3,780 rows), a
# prime, and 19 rows (shorter than the outlier test's running median of 21)
@pytest.mark.parametrize("ext, chunk_rows, engine", [("csv.gz", 20_000, "auto"), ("parquet", 1000, "auto"),
                                                     ("csv.gz", 9973, "auto"), ("csv", 19, "numpy")])
def test_streamed_fit_equals_the_in_memory_fit(hard_log, ext, chunk_rows, engine):
    paths, ref, fit = hard_log
    stream = StreamedSamples(PANDA, paths[ext], chunk_rows=chunk_rows, engine=engine, **OPTIONS)
    with pytest.warns(IdentificationWarning) as caught:
        result = OLS(PANDA).fit(stream).result_
    said = [str(w.message) for w in caught]
    assert any("dropped 2 rows with NaN or inf: rows 101, 5002" in m for m in said)
    assert any("dropped 2 torque outliers (rows 3001, 6901)" in m for m in said)
    head = stream.head  # all samples of this log (fewer than HEAD)
    assert len(head) == len(ref) == result.samples
    np.testing.assert_array_equal(head.t, ref.t)
    np.testing.assert_array_equal(head.weights, ref.weights)
    for key in ("q", "v", "tau", "coulomb"):  # the ba-form Butterworth rounds to ~1e-11 of the signal
        np.testing.assert_allclose(getattr(head, key), getattr(ref, key), rtol=0, atol=1e-10 * np.abs(
            getattr(ref, key)).max())
    np.testing.assert_allclose(head.a, ref.a, rtol=0, atol=1e-8 * np.abs(ref.a).max())
    for key in ("stale_rows", "outliers", "segments", "samples", "raw_samples", "rate", "slow_equations_dropped"):
        assert stream.info[key] == ref.info[key], key
    np.testing.assert_allclose(result.phi_b, fit.phi_b, rtol=0, atol=1e-10 * np.abs(fit.phi_b).max())
    np.testing.assert_allclose(result.residual_rms, fit.residual_rms, rtol=1e-8)
    np.testing.assert_allclose(result.std, fit.std, rtol=1e-8)


def test_normal_equations_and_streamed_qr_agree(hard_log):
    paths, ref, fit = hard_log
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        qr = OLS(PANDA, robust=True).fit(StreamedSamples(PANDA, paths["parquet"], chunk_rows=5000, **OPTIONS)).result_
    np.testing.assert_allclose(qr.phi_b, fit.phi_b, rtol=0, atol=1e-9 * np.abs(fit.phi_b).max())


def test_log_chunks_name_bad_lines_and_files(tmp_path, monkeypatch):
    header = ["t"] + [f"{k}_{j}" for k in ("q", "tau") for j in PANDA.joint_names]
    rows = np.column_stack([np.arange(50) * 1e-3, np.zeros((50, 7)), np.ones((50, 7))])
    lines = [",".join(header)] + [",".join(f"{x:g}" for x in r) for r in rows]
    lines[31] = lines[31].replace(",1,", ",1;", 1)  # line 32 of the file: a semicolon
    path = tmp_path / "bad.csv"
    path.write_text("# a comment\n" + "\n".join(lines) + "\n")
    for engine in ("numpy", "pyarrow"):
        with pytest.raises(robodyn.DataError, match=r"bad.csv: line 33 has 14 fields, the header 15"):
            list(LogChunks(PANDA, path, chunk_rows=8, engine=engine))
    rows[20, 0] = rows[19, 0]  # time stands still across a chunk boundary (chunks of 20 rows)
    path.write_text("\n".join([",".join(header)] + [",".join(f"{x:g}" for x in r) for r in rows]) + "\n")
    with pytest.raises(robodyn.DataError, match=r"time does not increase at rows 21"):
        list(LogChunks(PANDA, path, chunk_rows=20))
    with pytest.raises(robodyn.DataError, match=r"missing torque columns"):
        LogChunks(PANDA, path, columns={"tau_panda_joint7": "torque7"})
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # as if pyarrow were not installed
    (tmp_path / "log.parquet").write_bytes(b"PAR1")
    with pytest.raises(robodyn.DataError, match=r"log.parquet: reading Parquet needs pyarrow: pip install pyarrow"):
        LogChunks(PANDA, tmp_path / "log.parquet")
    assert LogChunks(PANDA, path).engine == "numpy"  # CSV falls back to numpy's parser


def test_identify_stream_from_the_command_line(hard_log, tmp_path, capsys):
    from robodyn import cli

    paths, _, fit = hard_log
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        assert cli.main(["identify", "panda", str(paths["parquet"]), "--stream", "--chunk-rows", "4000",
                         "--method", "ols", "-o", str(tmp_path)]) == 0
    params = json.loads((tmp_path / "parameters.json").read_text())
    np.testing.assert_allclose([p["value"] for p in params["base_parameters"]], fit.phi_b, rtol=0,
                               atol=1e-10 * np.abs(fit.phi_b).max())
    assert '"chunk_rows": 4000' in (tmp_path / "report.md").read_text()
