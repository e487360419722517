"""Benchmark: identification time and memory for 10^4, 10^5 and 10^6 samples of the Panda.

    python benchmarks/identification.py

Samples of a 5-harmonic Fourier excitation with torques from a perturbed Panda plus 1 % noise
(generated in memory, not timed); ordinary least squares on the 64 base parameters (inertial
and friction) accumulated in chunks of 10,000 samples into a QR factor. Peak memory is the
largest numpy allocation above the input data during the fit (tracemalloc), and the process's
maximum resident size.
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


def main() -> None:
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
    print(f"machine: {machine()}")
    print("Panda, OLS on 64 base parameters (43 inertial + 21 friction), chunks of 10,000 samples\n")
    print(markdown_table(["samples", "fit time s", "peak fit memory MiB", "input data MiB", "max RSS MiB",
                          "condition number"], rows))


if __name__ == "__main__":
    main()
