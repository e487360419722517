"""Where worlds run: "serial" (this process), "local" (worker processes, the default) or "ray".

Each backend takes a Job and batches of world indices and yields (batch, rows) as batches
finish, in any order. A local worker that dies (killed, out of memory) breaks its pool and every
batch in flight: those run again one at a time, which finds the one that killed it (the others
count no try and lose nothing); that batch runs again, split into single worlds after MAX_TRIES
deaths, and a world that still kills its worker is recorded as a failure with its seed, so the
sweep goes on. Ray retries the task whose worker died (max_retries=MAX_TRIES), then the same.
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
from pathlib import Path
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
    """One world's row (evaluate_worlds of one index)."""
    return evaluate_worlds(family, [index], gains)[0]


def evaluate_worlds(family, indices: list[int], gains: dict | None) -> list[dict]:
    """The rows of worlds `indices`: index, world_seed, parameters, metric, success, failed, error,
    warnings, wall_s, worker, threads, and the scenario's extras as x.<name>. An exception while
    building or running a world becomes that world's failed row.

    The batch's worlds are drawn and built first, all together; then they are simulated one after
    another, and the rows are written after the last. Python work done between two simulations
    ran 3-5x slower than the same work back to back (building a Panda world: 57 us, and 217-353 us
    after a 5 ms simulation; benchmarks/sweep.py measures it): the time away leaves it cold in the
    caches. Doing the per-world Python work together is what keeps the runner's overhead small. A batch holds at most 32 worlds (run_sweep's
    batches), and a world takes a few kB beyond the nominal model that it shares."""
    clock = time.perf_counter
    pid, threads = os.getpid(), _threads()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        built = build_worlds(family, indices, caught)
        runs = []
        for _, world, _, wall in built:  # per world only the run
            t1, mark, out = clock(), len(caught), world
            if not isinstance(world, str):  # (a str: the error that building it raised)
                try:
                    out = family.scenario.run(world, gains)
                except Exception as e:  # a world that raises is that world's failure; the sweep goes on
                    out = f"{type(e).__name__}: {e}"[:2000]
            runs.append((out, mark, len(caught), wall + clock() - t1))
    rows: list[dict] = []
    for (row, _, early, _), (out, start, end, wall) in zip(built, runs):
        if isinstance(out, str):
            row.update(metric=math.nan, success=False, failed=True, error=out)
        else:
            row.update(metric=float(out.metric), success=bool(out.success), failed=False, error=None)
            row.update({f"x.{k}": float(v) for k, v in out.extra.items()})
        messages = list(dict.fromkeys(str(w.message) for w in early + caught[start:end]))
        row.update(warnings="; ".join(messages)[:1000] or None, wall_s=wall, worker=pid, threads=threads)
        rows.append(row)
    return rows


def build_worlds(family, indices: list[int], caught: list) -> list[tuple]:
    """(row, world or the error message that building it raised, its warnings, seconds) per index:
    the rows start with index, world_seed and the parameter values; `caught` is the list that
    warnings are being recorded in."""
    from .sampling import world_seed

    clock = time.perf_counter
    t0 = clock()
    values = family.values_batch(indices)
    share = (clock() - t0) / max(len(indices), 1)  # the batch's draw, split evenly between its worlds
    seed0, names, built = family.spec.seed, family.names, []
    for index, v in zip(indices, values):
        t1, seed = clock(), world_seed(seed0, index)
        row: dict = {"index": int(index), "world_seed": seed}
        row.update(zip(names, v.tolist()))
        mark = len(caught)
        try:
            world = family.world_at(v, seed, family.realisation(index))
            world.plant  # noqa: B018  (the plant is built here, with the other worlds)
        except Exception as e:  # a world that cannot be built is that world's failure
            world = f"{type(e).__name__}: {e}"[:2000]
        built.append((row, world, caught[mark:], share + clock() - t1))
    return built


def _threads() -> int:
    """The threads a world may use in this process: the larger of robodyn's batch threads and
    numba's (1 in sweep workers)."""
    import numba

    from .. import num_threads

    return int(max(num_threads(), numba.get_num_threads()))


def evaluate_batch(job: Job, indices: list[int]) -> list[dict]:
    """Rows of the worlds `indices` (the function the workers run)."""
    return evaluate_worlds(_family(job), list(indices), dict(job.gains) if job.gains else None)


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


def _worker_init(sweep: int | None = None, started: str | None = None) -> None:
    """One thread per worker (one world per core: no nested numba or BLAS threads); with `sweep` (the
    sweep's process id, and `started` its start time as _started gives it), a watchdog that ends
    this worker within WATCHDOG_S of the sweep's death, so that a killed sweep leaves no orphan
    workers running their batches. (Not the parent's death: a fork server's workers are its
    children, and it lives as long as they do.)"""
    from .. import set_num_threads

    set_num_threads(1)
    if sweep is not None:
        import threading

        def watchdog():
            while True:
                time.sleep(WATCHDOG_S)
                if not _running(sweep, started):
                    os._exit(3)

        threading.Thread(target=watchdog, name="robodyn-sweep-watchdog", daemon=True).start()


def _started(pid: int) -> str | None:
    """A process's start time (Linux /proc: its stat field 22), None where unknown."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def _running(pid: int, started: str | None) -> bool:
    """Process `pid` exists, is not a zombie, and (where known) is the one that started at `started`."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # the id belongs to another user's process now
        return False
    if started is None:
        return True
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return False
    return fields[0] != "Z" and fields[19] == started


WATCHDOG_S = 0.25


def _context():
    """Where the platform has it, the fork server: it imports robodyn once, and every worker of every
    pool forks from it (a new pool of workers starts in about a second instead of one import per
    worker, and they share its memory); else spawn. Both give workers that share no state with the
    caller. The fork server starts with the first pool and keeps that pool's environment (one
    thread per worker)."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["robodyn.randomisation.backends", "robodyn.randomisation.family"])
        return ctx
    return multiprocessing.get_context("spawn")


class SerialBackend:
    """Every world in this process (for small sweeps, debugging and measuring overhead)."""

    name = "serial"
    workers = 1

    def run(self, job: Job, batches: list[list[int]]) -> Iterator[tuple[list[int], list[dict]]]:
        for b in batches:
            yield b, evaluate_batch(job, b)


class LocalBackend:
    """Worker processes on this machine (forked from a fork server, or spawned: no state shared with
    the caller)."""

    name = "local"

    def __init__(self, workers: int | None = None):
        self.workers = max(1, int(workers or os.cpu_count() or 1))

    def _pool(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(self.workers, mp_context=_context(), initializer=_worker_init,
                                   initargs=(os.getpid(), _started(os.getpid())))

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
        """A dead worker breaks the whole pool and every batch in flight with it, so which one killed it
        is not known: those batches become suspects, run again one at a time (no try counted) before
        the others go on. A suspect that breaks the pool alone killed it: that counts as its try."""
        pending = deque((b, 0) for b in batches)
        suspects: deque = deque()
        pool, inflight, finished = self._pool(), {}, False
        try:
            while pending or suspects or inflight:
                if suspects:
                    if not inflight:
                        b, tries = suspects.popleft()
                        inflight[pool.submit(evaluate_batch, job, b)] = (b, tries, True)
                else:
                    while pending and len(inflight) < 2 * self.workers:
                        b, tries = pending.popleft()
                        inflight[pool.submit(evaluate_batch, job, b)] = (b, tries, False)
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                lost = []
                for f in done:
                    b, tries, alone = inflight.pop(f)
                    try:
                        rows = f.result()
                    except BrokenProcessPool:
                        lost.append((b, tries, alone))
                        continue
                    yield b, rows
                if lost:  # every batch in flight is lost with the pool: run them again in a new one
                    lost += list(inflight.values())
                    inflight.clear()
                    _terminate(pool)
                    pool = self._pool()
                    for b, tries, alone in lost:
                        if not alone:
                            suspects.append((b, tries))
                        elif _requeue(b, tries, suspects):
                            yield b, died_rows(job, b, f"worker process died {tries + 1} times running this world")
            pool.shutdown(wait=True)  # idle workers: a clean exit (terminating them leaks the queues' semaphores)
            finished = True
        finally:
            if not finished:  # stopped early (Ctrl-C, an error, the caller stopped reading): end the workers now
                _terminate(pool)


def _requeue(batch: list[int], tries: int, pending: deque) -> bool:
    """Put a batch that killed its worker back (split into single worlds after MAX_TRIES deaths); True
    when it is a single world that did so more than MAX_TRIES times (record it as failed)."""
    tries += 1
    if len(batch) > 1 and tries >= MAX_TRIES:
        pending.extendleft(([i], 0) for i in reversed(batch))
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
