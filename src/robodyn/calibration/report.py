"""Accuracy of a calibration: position (and orientation) errors before and after, tables and plots.

"Before" is the nominal robot with only the base and tool registered (the best rigid fit of the
nominal kinematics to the data); "after" is the calibrated robot. Errors are per pose: the
distance between target positions (m) and the angle between target orientations (rad).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._plots import pyplot, save_png
from ..model.spatial import so3_log
from .error_models import Kinematics
from .measurements import Measurements

if TYPE_CHECKING:
    from robodyn.calibration.solver import CalibrationResult

Array = np.ndarray


@dataclass(frozen=True)
class PoseErrors:
    """Per-pose position errors (N,) in m and orientation errors (N,) in rad (None for position data)."""

    position: Array
    orientation: Array | None = None

    def stats(self) -> dict:
        """mean, RMS and max of the position error (m) and, when present, the orientation error (rad)."""
        p = self.position
        out = {"n": int(p.size), "mean_position_m": float(np.mean(p)), "rms_position_m": float(np.sqrt(np.mean(p**2))),
               "max_position_m": float(np.max(p))}
        if self.orientation is not None:
            o = self.orientation
            out.update({"mean_orientation_rad": float(np.mean(o)), "rms_orientation_rad": float(np.sqrt(np.mean(o**2))),
                        "max_orientation_rad": float(np.max(o))})
        return out

    @property
    def rms_position(self) -> float:
        return float(np.sqrt(np.mean(self.position**2)))

    @property
    def max_position(self) -> float:
        return float(np.max(self.position))

    @property
    def rms_orientation(self) -> float:
        return float("nan") if self.orientation is None else float(np.sqrt(np.mean(self.orientation**2)))


def pose_errors(predicted: Array, reference: ArrayLike | Measurements, orientation: bool | None = None) -> PoseErrors:
    """Errors of predicted target poses (N, 4, 4) against reference poses (N, 4, 4) or Measurements.

    Orientation errors are computed when the reference has orientations (and `orientation` is not False).
    """
    if isinstance(reference, Measurements):
        P, R = reference.position, reference.orientation
    else:
        P, R = reference[:, :3, 3], reference[:, :3, :3]
    pos = np.linalg.norm(predicted[:, :3, 3] - P, axis=1)
    if R is None or orientation is False:
        return PoseErrors(pos)
    ang = np.linalg.norm(so3_log(predicted[:, :3, :3] @ np.swapaxes(R, 1, 2)), axis=1)
    return PoseErrors(pos, ang)


@dataclass(frozen=True)
class CalibrationReport:
    """Errors before and after calibration on a set of poses described by `label`."""

    label: str
    before: PoseErrors
    after: PoseErrors

    def summary(self) -> str:
        """Mean, RMS and maximum errors (mm; mrad for orientations) before and after calibration."""
        from ..info import table

        rows = []
        for name, e in (("before", self.before), ("after", self.after)):
            s = e.stats()
            row = [name, f"{1e3 * s['mean_position_m']:.4f}", f"{1e3 * s['rms_position_m']:.4f}",
                   f"{1e3 * s['max_position_m']:.4f}"]
            if e.orientation is not None:
                row += [f"{1e3 * s['mean_orientation_rad']:.4f}", f"{1e3 * s['rms_orientation_rad']:.4f}",
                        f"{1e3 * s['max_orientation_rad']:.4f}"]
            rows.append(row)
        head = ["", "mean mm", "RMS mm", "max mm"]
        if self.before.orientation is not None and self.after.orientation is not None:
            head += ["mean mrad", "RMS mrad", "max mrad"]
        else:
            rows = [r[:4] for r in rows]
        gain = self.before.rms_position / max(self.after.rms_position, 1e-300)
        return (f"errors on {self.label} ({self.before.position.size} poses); RMS position error reduced "
                f"{gain:.1f}x\n" + table(head, rows, align="l" + "r" * (len(head) - 1)))

    def to_dict(self) -> dict:
        """The label and the before and after error statistics (m, rad) as JSON-ready values."""
        return {"label": self.label, "before": self.before.stats(), "after": self.after.stats()}

    def plot(self, path: str | os.PathLike) -> Path:
        """Histograms of the position (and orientation) errors before and after, as a PNG (atomic)."""
        return write_error_plot(path, self.before, self.after, self.label)


def compare_to_truth(result: CalibrationResult, truth: Kinematics, Q: Array,
                     label: str | None = None) -> CalibrationReport:
    """Errors of the nominal-registered and of the calibrated robot against the true robot at poses Q."""
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    true_poses = truth.poses(Q)
    pose = result.measure == "pose"
    before = pose_errors(result.nominal_kinematics().poses(Q), true_poses, pose)
    after = pose_errors(result.kinematics().poses(Q), true_poses, pose)
    return CalibrationReport(label or f"{len(Q)} held-out poses against the true robot", before, after)


def validate(result: CalibrationResult, holdout: Measurements, label: str | None = None) -> CalibrationReport:
    """Errors of the nominal-registered and of the calibrated robot against held-out measurements."""
    before = pose_errors(result.nominal_kinematics().poses(holdout.q), holdout)
    after = pose_errors(result.kinematics().poses(holdout.q), holdout)
    return CalibrationReport(label or f"{len(holdout)} held-out measurements", before, after)


def write_error_plot(path: str | os.PathLike, before: PoseErrors, after: PoseErrors, title: str = "") -> Path:
    """Histograms of error distributions before/after (position in mm; orientation in mrad)."""
    panels = [("position error (mm)", 1e3 * before.position, 1e3 * after.position)]
    if before.orientation is not None and after.orientation is not None:
        panels.append(("orientation error (mrad)", 1e3 * before.orientation, 1e3 * after.orientation))
    fig, axes = pyplot().subplots(len(panels), 2, figsize=(8.0, 2.8 * len(panels)), squeeze=False)
    for row, (label, b, a) in zip(axes, panels):
        for ax, values, name in ((row[0], b, "before"), (row[1], a, "after")):
            ax.hist(values, bins=30, color="tab:red" if name == "before" else "tab:green", alpha=0.8)
            rms = float(np.sqrt(np.mean(values**2)))
            ax.axvline(rms, color="k", ls="--", lw=1.0, label=f"RMS {rms:.3g}")
            ax.set_title(f"{name} calibration", fontsize=9)
            ax.set_xlabel(label, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_png(fig, path)


def write_residual_plot(path: str | os.PathLike, result: CalibrationResult) -> Path:
    """Histogram of the calibration residuals (per measurement) before and after the fit."""
    return write_error_plot(path, result.errors_before, result.errors_after,
                            f"residuals on the {len(result.measurements)} calibration measurements")


def report_markdown(result: CalibrationResult, validation: CalibrationReport | None = None) -> str:
    """report.md of a CalibrationResult: errors, model selection (each candidate), parameters, notes."""
    from ..info import markdown_table

    st = result.residual_stats()
    b, a = st["before"], st["after"]
    lines = [f"# Kinematic calibration of {result.error_model.model.name}", "",
             f"{len(result.measurements)} {result.measure} measurements of frame `{result.frame}` "
             f"({result.error_model.kind} error model); {int(result.estimated.sum())} parameters estimated.", "",
             f"Training RMS position error: {1e3 * b['rms_position_m']:.4f} mm before, "
             f"{1e3 * a['rms_position_m']:.4f} mm after."]
    if validation is not None:
        lines += ["", f"Held out ({validation.label}): RMS position error {1e3 * validation.before.rms_position:.4f} mm "
                      f"before, {1e3 * validation.after.rms_position:.4f} mm after."]
    sel = result.selection
    if sel is not None:
        lines += ["", "## Model selection", "", sel.explanation() + ".", "",
                  "Candidates are nested: base and tool, then joint parameters added in excitation order "
                  "(pivoted QR of the identification Jacobian). Errors are RMS residual norms over the "
                  "calibration measurements (training) and over their cross-validation folds (CV).", "",
                  markdown_table(list(sel.HEADERS), sel.rows()), "", "Plot: `selection.png`."]
        if sel.dropped:
            lines += ["", "Left at nominal: " + ", ".join(f"`{n}`" for n in sel.dropped) + "."]
    rows = [[d["name"], f"{1e3 * d['value']:+.4f}", f"{1e3 * d['std']:.4f}", "mm" if d["unit"] == "m" else "mrad"]
            for d in result.parameter_table()]
    lines += ["", "## Parameters", "", markdown_table(["parameter", "estimate", "std", "unit"], rows)]
    if result.identifiability.removed:
        lines += ["", "## Unidentifiable", "",
                  markdown_table(["parameter", "why"], [[r.name, r.reason] for r in result.identifiability.removed])]
    notes = result._data_notes()
    if notes:
        lines += ["", "## Data", ""] + [f"- {n}" for n in notes]
    return "\n".join(lines) + "\n"
