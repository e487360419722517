"""The sweep runner: N worlds of a family x a scenario, streamed to a Parquet store.

    result = run_sweep(spec, "panda-tracking", n=1000, out_dir="out/", backend="local")
    print(result.summary()); result.worst(5); result.replay(result.worst(1)[0]["index"])

Each finished batch of worlds is written at once as its own Parquet part (atomically), so a run
stopped by SIGKILL or Ctrl-C loses no stored world; `resume=True` runs exactly the worlds not yet
stored (none twice). World i depends on (spec seed, i) only, so any world replays exactly.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from .backends import Job, make_backend
from .family import Family
from .scenarios import Outcome, Scenario
from .spec import Spec
from .store import Store, SweepError

Array = np.ndarray


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a success rate (scipy.stats.binomtest); (nan, nan) for n = 0."""
    if n == 0:
        return math.nan, math.nan
    ci = stats.binomtest(int(successes), int(n)).proportion_ci(confidence, method="wilson")
    return float(ci.low), float(ci.high)


def _scenario_key(scenario: Scenario | str) -> str:
    return scenario if isinstance(scenario, str) else f"{type(scenario).__module__}:{type(scenario).__qualname__}"


def _batches(indices: Array, size: int) -> list[list[int]]:
    return [indices[k:k + size].tolist() for k in range(0, len(indices), size)]


def run_sweep(spec: Spec, scenario: Scenario | str, n: int, out_dir, *, backend: str = "local",
              workers: int | None = None, address: str | None = None, resume: bool = False,
              gains: dict | None = None, batch: int | None = None, rigid: bool = False,
              progress: Callable[[int, int], None] | None = None) -> "SweepResult":
    """Run worlds 0..N-1 (N = n rounded up to whole Saltelli blocks) and store them in out_dir.

    backend: "local" (processes, default `workers` = CPU count), "serial" or "ray" (`address`
    of a cluster, else the running or a new local instance). rigid: the worlds run rigid contact
    (robodyn.RigidContact). progress(done, total) after each batch. Ctrl-C stops after writing what has finished (resume later); a full disk stops with a
    SweepError, keeping every part already written.
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise SweepError(f"the number of worlds must be a positive integer, got {n!r}")
    family = Family(spec, scenario, rigid=rigid)  # names, physical bounds and contact stability, before any run
    total = family.size(int(n))
    from .. import __version__

    meta = {"spec": spec.source, "spec_path": spec.path, "seed": spec.seed, "design": spec.design,
            "scenario": _scenario_key(scenario), "n": total, "parameters": family.names,
            "metric": family.scenario.metric_name, "gains": sorted((gains or {}).items()) or None,
            "robodyn_version": __version__, "created": time.strftime("%Y-%m-%dT%H:%M:%S"), "rigid": bool(rigid),
            "identified": None if spec.identified is None else spec.identified.to_dict()}
    store = Store(out_dir, meta, resume=resume)
    done = store.done_indices()
    if len(np.unique(done)) != len(done):
        raise SweepError(f"the store in {str(out_dir)!r} holds some worlds twice; it was not written by this runner")
    todo = np.setdiff1d(np.arange(total), done)
    runner = make_backend(backend, workers, address)
    size = batch or max(1, min(32, -(-len(todo) // (8 * max(getattr(runner, "workers", 1), workers or 1, 1)))))
    job = Job(spec.source, spec.path, scenario, tuple(sorted(gains.items())) if gains else None, bool(rigid),
              spec.identified)
    count = len(done)
    if progress:
        progress(count, total)
    interrupted = False
    try:
        for _, rows in runner.run(job, _batches(todo, size)):
            try:
                store.write(rows)
            except OSError as e:
                raise SweepError(f"cannot write results to {str(store.parts)!r}: {e}; the {count} worlds stored so "
                                 "far are kept: free space and run again with --resume") from None
            count += len(rows)
            if progress:
                progress(count, total)
    except KeyboardInterrupt:
        interrupted = True
        warnings.warn(f"sweep interrupted after {count} of {total} worlds; they are stored in {str(out_dir)!r}: "
                      "resume with --resume", stacklevel=2)
    if not interrupted:
        store.consolidate()
    return SweepResult.load(out_dir, scenario=family.scenario, interrupted=interrupted)


@dataclass
class SweepResult:
    """A sweep's rows as columns (numpy arrays by name) and its metadata."""

    columns: dict[str, Array]
    meta: dict
    out_dir: Path
    scenario: Scenario | None = None
    interrupted: bool = False

    @classmethod
    def load(cls, out_dir, scenario: Scenario | None = None, interrupted: bool = False) -> "SweepResult":
        """The sweep stored in `out_dir`; SweepError when there is none."""
        store = Store.open(out_dir)
        meta, table = store.meta, store.read()
        cols = {name: np.asarray(table.column(name).to_numpy(zero_copy_only=False)) for name in table.column_names}
        return cls(cols, meta, Path(out_dir), scenario, interrupted)

    @property
    def parameters(self) -> list[str]:
        return list(self.meta["parameters"])

    @property
    def n(self) -> int:
        return len(self.columns.get("index", ()))

    @property
    def metric(self) -> Array:
        return self.columns["metric"].astype(float)

    @property
    def success(self) -> Array:
        return self.columns["success"].astype(bool)

    @property
    def failed(self) -> Array:
        return self.columns["failed"].astype(bool)

    def success_rate(self, confidence: float = 0.95) -> tuple[float, float, float]:
        """(rate, low, high): the success rate with its Wilson interval (failed worlds count as failures)."""
        k, n = int(self.success.sum()), self.n
        lo, hi = wilson_interval(k, n, confidence)
        return (k / n if n else math.nan), lo, hi

    def row(self, index: int) -> dict:
        """The stored values of world `index`: {column: value}."""
        k = int(np.flatnonzero(self.columns["index"] == index)[0])
        return {name: col[k] for name, col in self.columns.items()}

    def worst(self, k: int = 5) -> list[dict]:
        """The k worst worlds: failed and unsuccessful first, then by the highest metric."""
        m = np.where(np.isnan(self.metric), np.inf, self.metric)
        order = np.lexsort((-m, self.success, ~self.failed))
        return [self.row(int(self.columns["index"][i])) for i in order[:k]]

    def family(self, scenario: Scenario | str | None = None) -> Family:
        """The Family the sweep drew from (its spec and scenario as stored), to rebuild any world."""
        from .identified import Identified
        from .spec import parse_spec

        scenario = scenario or self.scenario or self.meta["scenario"]
        ident = self.meta.get("identified")
        spec = parse_spec(self.meta["spec"], self.meta.get("spec_path", "<spec>"),
                          identified=None if ident is None else Identified.from_dict(ident))
        return Family(spec, scenario, check=False, rigid=bool(self.meta.get("rigid", False)))

    def replay(self, index: int, scenario: Scenario | str | None = None) -> tuple[Outcome, object]:
        """(outcome, trajectory) of world `index` run again in this process: the same seed, parameters
        and gains, so the same numbers as stored."""
        fam = self.family(scenario)
        world = fam.world(index)
        gains = dict(self.meta["gains"]) if self.meta.get("gains") else None
        traj, diverged = fam.scenario.simulate(world, gains)
        out = Outcome(math.inf, False, {"diverged": 1.0}) if diverged else fam.scenario.evaluate(world, traj)
        return out, traj

    def summary(self) -> str:
        """Worlds, success rate with its Wilson interval, failures, metric percentiles and the worst worlds."""
        rate, lo, hi = self.success_rate()
        lines = [f"{self.meta['scenario']}: {self.n} of {self.meta['n']} worlds, seed {self.meta['seed']}, "
                 f"design {self.meta['design']}, {len(self.parameters)} parameters",
                 f"success rate {100 * rate:.1f} % (95 % Wilson interval {100 * lo:.1f} - {100 * hi:.1f} %)",
                 f"{int(self.failed.sum())} worlds raised an error"]
        finite = self.metric[np.isfinite(self.metric)]
        if finite.size:
            q = np.percentile(finite, [50, 90, 99])
            lines.append(f"{self.meta['metric']}: median {q[0]:.4g}, 90 % {q[1]:.4g}, 99 % {q[2]:.4g}, "
                         f"max {finite.max():.4g}")
        lines.append("worst worlds (replay: robodyn.randomisation.SweepResult.load(out).replay(index)):")
        for r in self.worst(5):
            lines.append(f"  world {r['index']} (seed {r['world_seed']}): {self.meta['metric']} = {r['metric']:.4g}, "
                         f"success {bool(r['success'])}" + (f", error: {r['error'][:120]}" if r.get("error") else ""))
        return "\n".join(lines)
