"""Validation of an identification and its files: parameters.json, report.md, plots, model.urdf.

The identify pipeline is in :mod:`.workflow` (as calibration's); `identify` and `Identification` are
still importable from here."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._files import atomic_write_text
from .._plots import joint_grid, save_png
from ..dynamics import inverse_dynamics
from ..info import markdown_table, table
from ..model.model import Model
from .estimators import Estimator
from .output import json_text, staged_output
from .physical import is_physical
from .preprocess import Samples
from .result import IdentificationResult
from .statistics import rms, torque_scale

if TYPE_CHECKING:
    from .workflow import Identification

Array = np.ndarray


@dataclass
class Validation:
    """Torque prediction on held-out samples, per joint, for the identified and the CAD model."""

    joint_names: tuple[str, ...]
    rms: Array
    relative: Array
    cad_rms: Array
    cad_relative: Array
    samples: int

    HEADERS = ("joint", "identified RMS N m", "identified %", "CAD RMS N m", "CAD %")

    def rows(self) -> list[list]:
        """One formatted row per joint (see HEADERS)."""
        return [[j, f"{r:.4g}", f"{100 * rr:.2f}", f"{c:.4g}", f"{100 * cr:.2f}"]
                for j, r, rr, c, cr in zip(self.joint_names, self.rms, self.relative, self.cad_rms, self.cad_relative)]

    def summary(self) -> str:
        """A table per joint: RMS (N m) and relative error of the identified and of the CAD model."""
        return f"validation on {self.samples} held-out samples:\n" + table(self.HEADERS, self.rows(), align="lrrrr")


def predictions(estimator: Estimator, samples: Samples, cad: Model | None = None) -> tuple[Array, Array]:
    """Torques (N, n) at the samples' states predicted by the identified model and by the CAD
    model (the estimator's model unless given; its friction included)."""
    cad = cad or estimator.model
    return estimator.predict(samples), inverse_dynamics(cad, samples.q, samples.v, samples.a, friction=True,
                                                                 armature=False)


def validate(estimator: Estimator, samples: Samples, cad: Model | None = None,
             predicted: tuple[Array, Array] | None = None) -> Validation:
    """Predict the held-out torques with the identified model and with the CAD model (its friction
    included); `predicted`: the two predictions if already made (see `predictions`)."""
    pred, cad_pred = predicted if predicted is not None else predictions(estimator, samples, cad)
    scale = torque_scale(samples.tau)
    err, cad_err = rms(samples.tau - pred), rms(samples.tau - cad_pred)
    return Validation(estimator.model.joint_names, err, err / scale, cad_err, cad_err / scale, len(samples))


def parameters_json(result: IdentificationResult, validation: Validation | None = None, choices=None,
                    preprocessing: dict | None = None) -> dict:
    """The identified parameters as JSON-ready data (see robodyn identify)."""
    base = result.base
    out = {
        "robot": result.model.name,
        "method": result.method,
        "parameter_order": "per body [m, m*cx, m*cy, m*cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz], inertia about the body frame origin",
        "samples": result.samples,
        "condition_number": result.cond,
        "rank_tolerance": base.tolerance,
        "base_parameters": [
            {"index": k, "value": float(result.phi_b[k]), "std": float(result.std[k]),
             "relative_std_percent": float(result.relative_std[k]), "description": d}
            for k, d in enumerate(base.descriptions())
        ],
        "friction": result.friction,
        # the full (r, r) covariance of the base-parameter estimates, rows and columns in the order of
        # "base_parameters" (its diagonal is their std squared): what robodyn.randomisation draws from
        "base_parameter_covariance": None if result.covariance is None else [[float(x) for x in row] for row in
                                                                              result.covariance],
        "residual_rms": dict(zip(result.model.joint_names, map(float, result.residual_rms))),
        "warnings": list(result.warnings),
    }
    # the base-parameter relation (base = standard[independent] + K standard[dependent]) and the prior
    # whose dependent part a draw keeps: enough to turn drawn base parameters into a model
    out["base_parameter_map"] = {
        "names": list(base.names), "independent": [int(i) for i in base.independent],
        "dependent": [int(i) for i in base.dependent], "K": [[float(x) for x in row] for row in base.K],
        "prior": None if result.standard is None else [float(x) for x in result.standard],
        "relation": "base = standard[independent] + K @ standard[dependent]"}
    if preprocessing is not None:
        out["preprocessing"] = {k: preprocessing[k] for k in ("cutoff", "cutoff_rule", "rate", "trim", "decimate",
                                                              "min_speed") if k in preprocessing}
    if choices is not None:
        out["choices"] = choices.to_dict()
    if result.standard is not None:
        nb = result.model.nbodies
        out["standard_parameters"] = [float(x) for x in result.standard[: 10 * nb]]
        out["physically_consistent"] = bool(is_physical(result.standard[: 10 * nb]))
    if validation is not None:
        out["validation"] = {j: {"rms": float(r), "relative": float(rr), "cad_rms": float(c), "cad_relative": float(cr)}
                             for j, r, rr, c, cr in zip(validation.joint_names, validation.rms, validation.relative,
                                                        validation.cad_rms, validation.cad_relative)}
    return out


def torque_plot(estimator: Estimator, samples: Samples, path: Path, cad: Model | None = None,
                predicted: tuple[Array, Array] | None = None) -> Path:
    """Measured against predicted torque per joint (PNG); `predicted` as for `validate`."""
    pred, cad_pred = predicted if predicted is not None else predictions(estimator, samples, cad)
    n = samples.tau.shape[1]
    fig, axes = joint_grid(n, panel_width=3.8)
    for j in range(n):
        ax = axes[j]
        ax.plot(samples.t, samples.tau[:, j], lw=0.8, label="measured")
        ax.plot(samples.t, pred[:, j], lw=0.8, ls="--", label="identified")
        ax.plot(samples.t, cad_pred[:, j], lw=0.6, ls=":", label="CAD")
        ax.set_title(samples.joint_names[j], fontsize=9)
        ax.tick_params(labelsize=7)
    axes[0].legend(fontsize=7)
    fig.supxlabel("t (s)", fontsize=8)
    fig.supylabel("torque (N m)", fontsize=8)
    fig.tight_layout()
    return save_png(fig, path)


def report_markdown(run: Identification) -> str:
    r = run.result
    lines = [f"# Identification of {r.model.name}", "", f"Method: {r.method}. Samples: {r.samples}. "
             f"Condition number of the base regressor: {r.cond:.4g}.", "",
             "## Preprocessing", "", "```", json.dumps(run.fit_samples.info, indent=1, default=str), "```", "",
             "## Base parameters", "", markdown_table(["#", "estimate", "std", "%σ", "combination"], r.parameter_rows())]
    friction = [[j, f"{f['viscous']:.5g}", f"{f['coulomb']:.5g}", f"{f['offset']:.5g}"] for j, f in r.friction.items()]
    lines += ["", "## Friction", "", markdown_table(["joint", "viscous N m s/rad", "Coulomb N m", "offset N m"], friction)]
    lines += ["", "## Residuals on the fitted data", "", markdown_table(["joint", "RMS N m", "relative %"],
                                                                        r.residual_rows())]
    extra = sorted({k for f in r.friction.values() for k in f} - {"viscous", "coulomb", "offset"})
    if extra:
        rows = [[j] + [f"{f[k]:.5g}" if k in f else "" for k in extra] for j, f in r.friction.items()]
        lines += ["", "Friction beyond viscous + Coulomb (N m per unit feature, see robodyn.identification.friction; "
                      "not representable in model.urdf):", "", markdown_table(["joint"] + extra, rows)]
    if run.choices is not None:
        lines += ["", "## Model choices", ""] + run.choices.markdown()
    elif "cutoff_rule" in run.fit_samples.info:
        lines += ["", "## Filter cut-off", "", f"{run.fit_samples.info['cutoff']:.3g} Hz: "
                  f"{run.fit_samples.info['cutoff_rule']}"]
    if run.validation is not None:
        v = run.validation
        lines += ["", f"## Validation on {v.samples} held-out samples", "", markdown_table(v.HEADERS, v.rows())]
    if r.warnings:
        lines += ["", "## Warnings", ""] + [f"- {w}" for w in r.warnings]
    lines += ["", "Plots: `torques_fit.png` (fitted data), `torques_validation.png` (held-out data)."]
    return "\n".join(lines) + "\n"


def write_outputs(run: Identification, out_dir, held: Samples | None = None,
                  held_predicted: tuple[Array, Array] | None = None) -> list[Path]:
    """parameters.json, report.md, torques_fit.png, [torques_validation.png], [model.urdf] written
    as one unit into out_dir (see robodyn.identification.output); returns the final paths."""
    out = Path(out_dir)
    with staged_output(out) as stage:
        names = [atomic_write_text(stage / "parameters.json",
                                   json_text(parameters_json(run.result, run.validation, run.choices,
                                                             run.fit_samples.info))).name]
        names.append(torque_plot(run.estimator, run.fit_samples, stage / "torques_fit.png").name)
        if held is not None and len(held):
            names.append(torque_plot(run.estimator, held, stage / "torques_validation.png", predicted=held_predicted).name)
        names.append(atomic_write_text(stage / "report.md", report_markdown(run)).name)
        if run.result.standard is not None:
            run.result.identified_model().to_urdf(stage / "model.urdf")
            names.append("model.urdf")
    return [out / n for n in names]


def __getattr__(name: str):
    """identify and Identification, which moved to :mod:`.workflow` (imported lazily: it imports this module)."""
    if name in ("identify", "Identification"):
        from . import workflow

        return getattr(workflow, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
