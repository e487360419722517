"""Readable text summaries of models (used by `robodyn info`)."""

from __future__ import annotations

import numpy as np

from .model.model import Model


def table(headers: list[str], rows: list[list], align: str | None = None) -> str:
    """A plain-text table; `align` is one of 'l'/'r' per column (default: numbers right)."""
    cells = [[str(c) for c in r] for r in rows]
    widths = [max(len(h), *(len(r[k]) for r in cells)) if cells else len(h) for k, h in enumerate(headers)]
    if align is None:
        align = "".join("r" if rows and isinstance(rows[0][k], (int, float, np.floating, np.integer)) else "l"
                        for k in range(len(headers)))
    fmt = lambda r: "  ".join(c.rjust(w) if a == "r" else c.ljust(w) for c, w, a in zip(r, widths, align))  # noqa: E731
    lines = [fmt(headers), "  ".join("-" * w for w in widths)] + [fmt(r) for r in cells]
    return "\n".join(line.rstrip() for line in lines)


def markdown_table(headers: list[str], rows: list[list]) -> str:
    """A Markdown (GitHub) table."""
    out = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def _limit(lo: float, hi: float) -> str:
    if not np.isfinite(lo) and not np.isfinite(hi):
        return "unlimited"
    return f"[{lo:.4g}, {hi:.4g}]"


def _num(x: float) -> str:
    return f"{x:.4g}" if np.isfinite(x) else "-"


def model_summary(model: Model) -> str:
    """Bodies and joints (type, axis, limits), masses, nq/nv and frames of a model."""
    out = [f"model {model.name!r}: {model.nbodies} bodies, nq = {model.nq}, nv = {model.nv}, "
           f"total mass {model.total_mass:.4g} kg, gravity {np.array2string(model.gravity, precision=3)} m/s^2"]
    if model.source:
        out.append(f"source: {model.source}")
    rows = []
    for i in range(model.nbodies):
        parent = model.body_names[model.parents[i]] if model.parents[i] >= 0 else model.root_name
        iq, iv = model.q_index[i], model.v_index[i]
        axis = "-" if model.joint_types[i] == "free" else " ".join(f"{a:.3g}" for a in model.joint_axes[i])
        m, c = model.inertial[i, 0], model.inertial[i, 1:4] / model.inertial[i, 0] if model.inertial[i, 0] else np.zeros(3)
        rows.append([i, model.body_names[i], parent, model.joint_names[i], model.joint_types[i], axis,
                     _limit(model.lower[iq], model.upper[iq]), _num(model.velocity_limit[iv]),
                     _num(model.effort_limit[iv]), f"{m:.4g}", " ".join(f"{x:.3g}" for x in c)])
    out.append(table(["#", "body", "parent", "joint", "type", "axis", "position limits", "vel", "effort",
                      "mass kg", "com m"], rows, align="rlllllrrrrl"))
    friction = [(j, model.viscous[model.v_index[i]], model.coulomb[model.v_index[i]], model.armature[model.v_index[i]])
                for i, j in enumerate(model.joint_names)]
    if any(v or c or a for _, v, c, a in friction):
        out.append(table(["joint", "viscous N m s/rad", "Coulomb N m", "armature kg m^2"],
                         [[j, f"{v:.4g}", f"{c:.4g}", f"{a:.4g}"] for j, v, c, a in friction], align="lrrr"))
    frames = []
    for k, name in enumerate(model.frame_names):
        b = model.frame_bodies[k]
        p = model.frame_placements[k][:3, 3]
        frames.append([name, model.body_names[b] if b >= 0 else model.root_name, " ".join(f"{x:.4g}" for x in p)])
    out.append(f"{model.nframes} frames:")
    out.append(table(["frame", "on body", "offset m"], frames, align="lll"))
    problems = model.validate(allow_massless=True)
    if problems:
        out.append("non-physical inertias: " + "; ".join(problems))
    return "\n".join(out)
