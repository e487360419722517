"""Identification: from an excitation design to a validated model, on a simulated Panda log.

    python examples/identification.py [out_dir]

1. Design a Fourier excitation for the Panda (3 harmonics, 10 s period) that minimises the
   condition number of the base regressor, and compare it with random ones in the same limits.
2. Identify the 64 base parameters (43 inertial, 21 friction) from tests/data/panda-sim-excitation
   (21 s at 1 kHz, with a real log's time-stamp jitter, stale rows, quantisation and noise) by
   ordinary least squares on the first 70 % of the log; the last 30 % is held out.
3. Validate: the held-out torques predicted by the identified model and by the CAD model, and,
   since this log is simulated, against the true parameters in truth.json.
Saves identification.png: held-out torques of joints 2 and 4, measured against predicted.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
from _common import output_dir, plt, save

import robodyn
from robodyn.identification import IdentificationWarning, design_excitation, identify, load_log, prepare

DATA = Path(__file__).resolve().parent.parent / "tests" / "data" / "panda-sim-excitation"


def true_torques(model: robodyn.Model, truth: dict, s) -> np.ndarray:
    """The torques of the parameters behind the log: rigid body plus viscous, Coulomb and offset friction."""
    true_model = model.with_inertial_parameters(truth["standard_parameters"])
    fr = [truth["friction"][j] for j in model.joint_names]
    tau = robodyn.inverse_dynamics(true_model, s.q, s.v, s.a, armature=False)
    return tau + np.array([[f["viscous"] for f in fr]]) * s.v + np.array([[f["coulomb"] for f in fr]]) * np.sign(s.v) \
        + np.array([[f["offset"] for f in fr]])


def main() -> None:
    out = output_dir(__doc__)
    panda = robodyn.load("panda")
    ex = design_excitation(panda, period=10.0, harmonics=3, restarts=1, max_iterations=1, samples=30)
    print(ex.summary())

    log = load_log(panda, DATA / "log.csv.gz")  # drops stale and NaN rows (warning), checks units
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)  # "poorly excited" parameters: listed in summary()
        run = identify(panda, log, method="ols", validation_fraction=0.3)
    info = run.fit_samples.info
    print(f"log: {info['raw_samples']} rows, {info['stale_rows']} stale rows dropped, resampled at "
          f"{info['rate']:g} Hz, Butterworth cut-off {info['cutoff']:g} Hz")
    print(f"base parameters: {len(run.result.phi_b)}")
    print(run.validation.summary())

    held = prepare(log).split(0.7)[1]  # the same held-out part as identify's
    truth = json.loads((DATA / "truth.json").read_text())
    tau_true = true_torques(panda, truth, held)
    pred = run.result.predict(held.q, held.v, held.a)
    rel = np.sqrt(np.mean((pred - tau_true) ** 2)) / np.sqrt(np.mean(tau_true**2))
    print(f"held-out torque error against the true model: {100 * rel:.3f} % RMS")

    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
    for ax, j in zip(axes, (1, 3), strict=True):
        ax.plot(held.t, held.tau[:, j], color="0.6", lw=2, label="measured (filtered)")
        ax.plot(held.t, pred[:, j], "--", color="tab:blue", label="identified")
        ax.set(title=f"held out: {panda.joint_names[j]}", xlabel="t (s)", ylabel="N m")
    axes[0].legend(fontsize=8)
    save(fig, out, "identification.png")


if __name__ == "__main__":
    main()
