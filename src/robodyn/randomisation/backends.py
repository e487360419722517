"""Where worlds run: "serial" (this process), "local" (worker processes, the default) or "ray".

Each backend takes a Job and batches of world indices and yields (batch, rows) as batches
finish, in any order. A worker that dies (killed, out of memory) breaks its batches: they are run
again, split into single worlds after MAX_TRIES, and a world that still kills its worker is
recorded as a failure with its seed, so the sweep goes on.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import socket
import time
import warnings
from collections import deque
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from .store import SweepError

MAX_TRIES = 2
_ONE_THREAD = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
BACKENDS = ("local", "serial", "ray")


@dataclass(frozen=True)
class Job:
    """What every worker needs: the spec's TOML text and path, the scenario (built-in name, or a
    picklable Scenario), the controller gains (None: the scenario's defaults), rigid contact or
    not, and the identification data of a spec with [identified] (recorded, so no file is read)."""

    spec_source: str
    spec_path: str
    scenario: Any
    gains: tuple[tuple[str, float], ...] | None = None
    rigid: bool = False
    identified: Any = None  # robodyn.randomisation.identified.Identified


_FAMILIES: dict = {}


def _family(job: Job):
    import pickle

    key = (job.spec_source, job.spec_path, job.scenario if isinstance(job.scenario, str) else pickle.dumps(job.scenario),
           job.rigid, None if job.identified is None else job.identified.digest)
    if key not in _FAMILIES:
        from .family import Family
        from .spec import parse_spec

        _FAMILIES.clear()
        spec = parse_spec(job.spec_source, job.spec_path, identified=job.identified)
        _FAMILIES[key] = Family(spec, job.scenario, check=False, rigid=job.rigid)
    return _FAMILIES[key]


def evaluate_world(family, index: int, gains: dict | None) -> dict:
    """One world's row: index, world_seed, parameters, metric, success, failed, error, warnings,
    wall_s, worker, and the scenario's extras as x.<name>. Exceptions become a failed row."""
    from .sampling import world_seed

    t0 = time.perf_counter()
    seed = world_seed(family.spec.seed, index)
    values = family.values(index)
    row: dict = {"index": int(index), "world_seed": seed}
    row.update({n: float(v) for n, v in zip(family.names, values)})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            out = family.scenario.run(family.world_at(values, seed, family.realisation(index)), gains)
            row.update(metric=float(out.metric), success=bool(out.success), failed=False, error=None)
            row.update({f"x.{k}": float(v) for k, v in out.extra.items()})
        except Exception as e:  # a world that raises is that world's failure; the sweep goes on
            row.update(metric=math.nan, success=False, failed=True, error=f"{type(e).__name__}: {e}"[:2000])
    messages = list(dict.fromkeys(str(w.message) for w in caught))
    row["warnings"] = "; ".join(messages)[:1000] or None
    row["wall_s"] = time.perf_counter() - t0
    row["worker"] = os.getpid()
    row["threads"] = _threads()
    return row


def _threads() -> int:
    """The threads a world may use in this process: the larger of robodyn's batch threads and
    numba's (1 in sweep workers)."""
    import numba

    from .. import num_threads

    return int(max(num_threads(), numba.get_num_threads()))


def evaluate_batch(job: Job, indices: list[int]) -> list[dict]:
    """Rows of the worlds `indices` (the function the workers run)."""
    family = _family(job)
    gains = dict(job.gains) if job.gains else None
    return [evaluate_world(family, i, gains) for i in indices]


def died_rows(job: Job, batch: list[int], reason: str) -> list[dict]:
    """Failure rows for worlds whose worker died every time they ran."""
    from .sampling import world_seed

    family = _family(job)
    rows = []
    for i in batch:
        row = {"index": int(i), "world_seed": world_seed(family.spec.seed, i)}
        row.update({n: float(v) for n, v in zip(family.names, family.values(i))})
        row.update(metric=math.nan, success=False, failed=True, error=reason, warnings=None, wall_s=math.nan,
                   worker=-1, threads=-1)
        rows.append(row)
    return rows


def _worker_init(parent: int | None = None) -> None:
    """One thread per worker (one world per core: no nested numba or BLAS threads); with `parent`
    (the sweep's process id), a watchdog that ends this worker within WATCHDOG_S of the parent's
    death, so that a killed sweep leaves no orphan workers running their batches."""
    from .. import set_num_threads

    set_num_threads(1)
    if parent is not None:
        import threading

        def watch():
            while True:
                time.sleep(WATCHDOG_S)
                if os.getppid() != parent:  # re-parented: the sweep is gone
                    os._exit(3)

        threading.Thread(target=watch, name="robodyn-parent-watchdog", daemon=True).start()


WATCHDOG_S = 0.25


class SerialBackend:
    """Every world in this process (for small sweeps, debugging and measuring overhead)."""

    name = "serial"
    workers = 1

    def run(self, job: Job, batches: list[list[int]]) -> Iterator[tuple[list[int], list[dict]]]:
        for b in batches:
            yield b, evaluate_batch(job, b)


class LocalBackend:
    """Worker processes on this machine (spawned: no state shared with the caller)."""

    name = "local"

    def __init__(self, workers: int | None = None):
        self.workers = max(1, int(workers or os.cpu_count() or 1))

    def _pool(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_worker_init, initargs=(os.getpid(),))

    def run(self, job: Job, batches: list[list[int]]) -> Iterator[tuple[list[int], list[dict]]]:
        """As _run, with the workers started on one thread each (NUMBA_, OMP_, OPENBLAS_NUM_THREADS=1 in the
        environment they are spawned with; the caller's environment is restored after)."""
        saved = {k: os.environ.get(k) for k in _ONE_THREAD}
        os.environ.update(_ONE_THREAD)
        try:
            yield from self._run(job, batches)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v

    def _run(self, job: Job, batches: list[list[int]]) -> Iterator[tuple[list[int], list[dict]]]:
        pending = deque((b, 0) for b in batches)
        pool, inflight = self._pool(), {}
        try:
            while pending or inflight:
                while pending and len(inflight) < 2 * self.workers:
                    b, tries = pending.popleft()
                    inflight[pool.submit(evaluate_batch, job, b)] = (b, tries)
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                lost = []
                for f in done:
                    b, tries = inflight.pop(f)
                    try:
                        rows = f.result()
                    except BrokenProcessPool:
                        lost.append((b, tries))
                        continue
                    yield b, rows
                if lost:  # every batch in flight is lost with the pool: run them again in a new one
                    lost += list(inflight.values())
                    inflight.clear()
                    _terminate(pool)
                    pool = self._pool()
                    for b, tries in lost:
                        dead = _requeue(b, tries, pending)
                        if dead:
                            yield b, died_rows(job, b, f"worker process died {tries + 1} times running this world")
        finally:
            _terminate(pool)


def _requeue(batch: list[int], tries: int, pending: deque) -> bool:
    """Put a lost batch back (split into single worlds after MAX_TRIES losses); True when it is a
    single world lost more than MAX_TRIES times (record it as failed)."""
    tries += 1
    if len(batch) > 1 and tries >= MAX_TRIES:
        pending.extendleft(([i], 0) for i in batch)
        return False
    if tries > MAX_TRIES:
        return True
    pending.appendleft((batch, tries))
    return False


def _terminate(pool: ProcessPoolExecutor) -> None:
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        if p.is_alive():
            p.terminate()
    for p in processes:
        p.join(timeout=5)


def check_ray_address(address: str, timeout: float = 3.0) -> None:
    """SweepError unless a TCP connection to host:port of a Ray address opens within `timeout` s."""
    if address in ("auto", "local"):
        return
    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise SweepError(f"Ray address {address!r} is not host:port (or ray://host:port, auto)")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as e:
        raise SweepError(f"cannot reach the Ray cluster at {address!r}: {e}. Start it (`ray start --head`) or fix "
                         "--address; the sweep does not fall back to the local backend") from None


class RayBackend:
    """Ray tasks: on the running Ray instance (ray.init already called), on the cluster at `address`,
    or on a new local instance of `workers` CPUs."""

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None):
        self.address, self.requested = address, workers
        self.workers = 1

    def _start(self):
        try:
            import ray
        except ImportError:
            raise SweepError("the Ray backend needs ray: pip install 'robodyn[sweep]'") from None
        started = False
        if not ray.is_initialized():
            if self.address:
                check_ray_address(self.address)
            try:
                ray.init(address=self.address, num_cpus=None if self.address else self.requested,
                         include_dashboard=False, log_to_driver=False)
            except (ConnectionError, RuntimeError) as e:
                raise SweepError(f"cannot connect to Ray at {self.address or 'a new local instance'!r}: {e}") from None
            started = True
        self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        return ray, started

    def run(self, job: Job, batches: list[list[int]]) -> Iterator[tuple[list[int], list[dict]]]:
        ray, started = self._start()
        # the workers start with one numba / BLAS / OpenMP thread each (read at import, so set in the
        # environment Ray starts them with), so that 2 workers on 2 CPUs do not oversubscribe them
        remote = ray.remote(num_cpus=1, max_retries=MAX_TRIES, runtime_env={"env_vars": dict(_ONE_THREAD)})(_ray_batch)
        job_ref = ray.put(job)
        pending, inflight = deque(batches), {}
        try:
            while pending or inflight:
                while pending and len(inflight) < 2 * self.workers:
                    b = pending.popleft()
                    inflight[remote.remote(job_ref, b)] = b
                ready, _ = ray.wait(list(inflight), num_returns=1)
                for ref in ready:
                    b = inflight.pop(ref)
                    try:
                        rows = ray.get(ref)
                    except ray.exceptions.RayError as e:  # the worker died MAX_TRIES + 1 times
                        if len(b) > 1:
                            pending.extendleft([i] for i in b)
                            continue
                        rows = died_rows(job, b, f"Ray task failed: {type(e).__name__}: {str(e)[:300]}")
                    yield b, rows
        finally:
            for ref in inflight:
                ray.cancel(ref, force=True)
            if started:
                ray.shutdown()


_RAY_WORKER = {"ready": False}


def _ray_batch(job: Job, indices: list[int]) -> list[dict]:
    if not _RAY_WORKER["ready"]:
        _worker_init()
        _RAY_WORKER["ready"] = True
    return evaluate_batch(job, indices)


def make_backend(name: str, workers: int | None = None, address: str | None = None):
    if name == "local":
        return LocalBackend(workers)
    if name == "serial":
        return SerialBackend()
    if name == "ray":
        return RayBackend(workers, address)
    from ..errors import suggest

    raise SweepError(suggest(name, BACKENDS, "backend"))
