"""Sim-to-real: will the controller work on a robot that differs from its model? A randomised sweep.

    python examples/sim_to_real.py [out_dir]

The built-in panda-tracking scenario (computed torque tracks a fast Fourier reference for 2 s with
a 1 kg payload) over worlds drawn from the example spec (`robodyn randomise --example
panda-tracking`): link masses +-10 %, link 4's inertia, a payload of 0 to 3 kg, 0 to 4 steps of
latency and sensor noise. The same 8 worlds run with the default gains (omega 20 rad/s, zeta 1)
and with a stiffer set (omega 40 rad/s); each sweep reports its success rate (RMS error below
5 mrad) with a 95 % Wilson interval. `robodyn tune` searches such gains with Optuna on a training
family and compares them with nominal tuning on held-out worlds. Saves sim_to_real.png.
"""

from __future__ import annotations

import tempfile

import numpy as np
from _common import output_dir, plt, save

from robodyn.randomisation import parse_spec, run_sweep
from robodyn.randomisation.examples import EXAMPLES

WORLDS = 8
GAINS = {"default (omega 20, zeta 1)": None, "stiffer (omega 40, zeta 1)": {"omega": 40.0, "zeta": 1.0}}


def main() -> None:
    out = output_dir(__doc__)
    spec = parse_spec(EXAMPLES["panda-tracking"])
    metrics = {}
    for name, gains in GAINS.items():
        with tempfile.TemporaryDirectory() as store:  # the sweep's Parquet parts (resumable)
            result = run_sweep(spec, "panda-tracking", WORLDS, store, backend="serial", gains=gains)
            rate, lo, hi = result.success_rate()
            metrics[name] = result.metric
            print(f"{name}: success {int(result.success.sum())} / {result.n} = {100 * rate:.0f} % "
                  f"(95 % Wilson {100 * lo:.0f} - {100 * hi:.0f} %), median RMS error "
                  f"{1e3 * np.median(result.metric):.2f} mrad")
    fig, ax = plt.subplots(figsize=(5.5, 3.2))
    for k, (name, m) in enumerate(metrics.items()):
        ax.bar(np.arange(WORLDS) + 0.4 * k - 0.2, 1e3 * m, width=0.4, label=name)
    ax.axhline(5.0, color="k", lw=1, ls=":", label="success threshold")
    ax.set(xlabel="world", ylabel="RMS tracking error (mrad)", title="panda-tracking over randomised worlds")
    ax.legend(fontsize=7)
    save(fig, out, "sim_to_real.png")


if __name__ == "__main__":
    main()
