"""The calibration view: measured target positions against the nominal and calibrated predictions."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import DataError
from .html import write_page
from .replay import nice, scene_data
from .scene import scene_geometry

MEASURED, NOMINAL, CALIBRATED = (0.1, 0.1, 0.12), (0.84, 0.15, 0.16), (0.13, 0.62, 0.25)


def calibration_view(result, path: str | os.PathLike, measurements=None, *, exaggeration: float | str = "auto",
                     title: str | None = None) -> Path:
    """Write an .html view of a kinematic calibration (robodyn.calibration.CalibrationResult).

    The calibrated robot steps through the measurement poses (one per second at 1x) in the
    measuring device's frame; every measured target position is a dark dot, the nominal and the
    calibrated robot's predictions of it are joined to it by red and green lines. The errors
    (a fraction of a millimetre against a metre of robot) are drawn `exaggeration` times longer:
    "auto" makes the nominal RMS error about 6 % of the scene (1, 2 or 5 times a power of ten).
    `measurements` (default: the fitted ones) may be a held-out set of the same robot."""
    m = result.measurements if measurements is None else measurements
    nominal_k, calibrated_k = result.nominal_kinematics(), result.kinematics()
    model = calibrated_k.model
    Q = np.asarray(m.q, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != model.nq:
        raise DataError(f"calibration_view: the measurements have {Q.shape[-1]} joint values per pose, model "
                        f"{model.name!r} has nq = {model.nq}")
    measured = np.asarray(m.position, dtype=float)
    nominal, calibrated = nominal_k.positions(Q), calibrated_k.positions(Q)
    e_nom = np.linalg.norm(nominal - measured, axis=1)
    e_cal = np.linalg.norm(calibrated - measured, axis=1)
    span = float(np.linalg.norm(np.ptp(measured, axis=0))) if len(measured) > 1 else 1.0
    rms_nom = float(np.sqrt(np.mean(e_nom**2)))
    if exaggeration == "auto":
        k = float(max(nice(0.06 * max(span, 0.1) / rms_nom), 1.0)) if rms_nom > 0 else 1.0
    elif isinstance(exaggeration, (int, float)) and np.isfinite(exaggeration) and exaggeration > 0:
        k = float(exaggeration)
    else:
        raise DataError(f"calibration_view: exaggeration must be 'auto' or a positive number, got {exaggeration!r}")
    shown_nom = measured + k * (nominal - measured)
    shown_cal = measured + k * (calibrated - measured)
    geometry = scene_geometry(model)
    extra = [measured, shown_nom, shown_cal]
    dot = 0.08 * nice(max(span, 0.1) / 5)  # m: a dot of 8 % of a grid step
    markers = [
        {"name": "measured target", "colour": MEASURED, "points": measured, "radius": dot, "highlight": True},
        {"name": "nominal prediction", "colour": NOMINAL, "points": shown_nom, "radius": 0.7 * dot},
        {"name": "calibrated prediction", "colour": CALIBRATED, "points": shown_cal, "radius": 0.7 * dot},
    ]
    lines = [{"name": f"nominal error x{k:g}", "colour": NOMINAL, "a": measured, "b": shown_nom},
             {"name": f"calibrated error x{k:g}", "colour": CALIBRATED, "a": measured, "b": shown_cal}]
    rms_cal = float(np.sqrt(np.mean(e_cal**2)))
    subtitle = (f"{len(Q)} poses of frame {result.frame!r} ({m.source or 'measurements'})\n"
                f"RMS position error: nominal {1e3 * rms_nom:.3f} mm, calibrated {1e3 * rms_cal:.3f} mm\n"
                f"errors drawn {k:g} times longer")
    data = scene_data(model, Q, np.arange(len(Q), dtype=float), geometry, title=title or f"calibration of {model.name}",
                      subtitle=subtitle, markers=markers, lines=lines, extra_points=extra, time_label="pose",
                      base=calibrated_k.base, notes=[f"error lines: {k:g} x true length"])
    data["ee"] = None
    return write_page(path, data, title or f"calibration of {model.name}")
