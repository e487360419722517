"""Shared helpers of the benchmark scripts: timing, machine description, Markdown tables."""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import time


def median_time(fn, number: int, repeat: int = 7) -> float:
    """Median over `repeat` runs of the time per call (s) of `number` calls to fn()."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return statistics.median(times)


def calls_for(fn, budget: float = 0.05) -> int:
    """A number of calls that takes about `budget` seconds."""
    t0 = time.perf_counter()
    fn()
    dt = max(time.perf_counter() - t0, 1e-7)
    return max(1, int(budget / dt))


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    versions = {}
    for mod in ("numpy", "numba", "pinocchio", "mujoco"):
        try:
            versions[mod] = __import__(mod).__version__
        except Exception:  # noqa: BLE001 - optional peers
            pass
    return (f"{cpu}, {cores} cores, Python {platform.python_version()}, "
            + ", ".join(f"{k} {v}" for k, v in versions.items()))


def run_python(code: str, env: dict | None = None) -> str:
    """Run Python code in a fresh interpreter and return its stdout."""
    full_env = dict(os.environ, **(env or {}))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=full_env, check=True)
    return res.stdout
