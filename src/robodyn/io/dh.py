"""Serial arms from Denavit-Hartenberg tables, standard (Spong, Siciliano, Corke) or modified (Craig).

Each row gives a, alpha, d, theta (m and rad) and which of theta (revolute) or d (prismatic) is
the joint variable; the table value of that variable is its offset at q = 0.

standard:  (i-1)_T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
modified:  (i-1)_T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)   (row i holds a_{i-1}, alpha_{i-1})

Body i's frame is link frame i of the convention, and the inertial parameters (10 per body,
robodyn's order) are about its origin in its coordinates. Frames: "link0" (the DH base frame,
placed at `base` in the world), "link1" .. "linkn" and "tool" (at `tool` on the last link).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..errors import DataError, ModelError
from ..model.builder import ModelBuilder
from ..model.model import Model
from ..model.spatial import rot_x, rot_z, transform

_ROW_KEYS = ("a", "alpha", "d", "theta")
_OPTIONAL = ("joint", "name", "link", "lower", "upper", "velocity", "effort", "viscous", "coulomb", "armature")
_JOINTS = {"revolute": "revolute", "r": "revolute", "R": "revolute", "prismatic": "prismatic", "p": "prismatic", "P": "prismatic"}


def _tz(d: float) -> np.ndarray:
    return transform(p=(0.0, 0.0, d))


def _tx(a: float) -> np.ndarray:
    return transform(p=(a, 0.0, 0.0))


def _rz(t: float) -> np.ndarray:
    return transform(rot_z(t))


def _rx(t: float) -> np.ndarray:
    return transform(rot_x(t))


def _parse_row(k: int, row: Mapping[str, object] | Sequence[object]) -> dict:
    if isinstance(row, Mapping):
        unknown = set(row) - set(_ROW_KEYS) - set(_OPTIONAL)
        if unknown:
            raise ModelError(f"DH row {k}: unknown keys {sorted(unknown)} (valid: {list(_ROW_KEYS + _OPTIONAL)})")
        missing = [key for key in _ROW_KEYS if key not in row]
        if missing:
            raise ModelError(f"DH row {k}: missing {missing}")
        out = dict(row)
    elif isinstance(row, Sequence) and not isinstance(row, str):
        if len(row) not in (4, 5):
            raise ModelError(f"DH row {k} has {len(row)} entries; expected 4 (a, alpha, d, theta) or 5 (plus 'revolute'/'prismatic')")
        out = dict(zip(_ROW_KEYS, row[:4], strict=True))
        if len(row) == 5:
            out["joint"] = row[4]
    else:
        raise ModelError(f"DH row {k} must be a mapping or a sequence, got {type(row).__name__}")
    for key in _ROW_KEYS:
        try:
            out[key] = float(out[key])
        except (TypeError, ValueError):
            raise ModelError(f"DH row {k}: {key} = {out[key]!r} is not a number") from None
        if not np.isfinite(out[key]):
            raise ModelError(f"DH row {k}: {key} = {out[key]} is not finite")
    joint = out.get("joint", "revolute")
    if joint not in _JOINTS:
        raise ModelError(f"DH row {k}: joint {joint!r} must be 'revolute' or 'prismatic'")
    out["joint"] = _JOINTS[joint]
    return out


def model_from_dh(rows: Sequence[Mapping[str, object] | Sequence[object]], convention: str = "standard", *,
                  inertial_parameters: ArrayLike | None = None, gravity: ArrayLike = (0.0, 0.0, -9.81),
                  base: ArrayLike | None = None, tool: ArrayLike | None = None, name: str = "dh_robot",
                  check_inertia: bool = True) -> Model:
    """A serial Model from a DH table (see the module docstring).

    Without `inertial_parameters` the model has kinematics only: its bodies have no mass, and the
    dynamics functions raise ModelError on it (the regressor, which needs no parameters, works).
    """
    if convention not in ("standard", "modified"):
        raise DataError(f"DH convention must be 'standard' or 'modified', got {convention!r}")
    rows = [_parse_row(k, r) for k, r in enumerate(rows)]
    if not rows:
        raise ModelError("DH table has no rows")
    n = len(rows)
    phi = np.zeros((n, 10))
    if inertial_parameters is not None:
        phi = np.asarray(inertial_parameters, dtype=float)
        if phi.size != 10 * n:
            raise ModelError(f"DH table with {n} rows needs {10 * n} inertial parameters, got {phi.size}")
        phi = phi.reshape(n, 10)
    b = ModelBuilder(name, gravity=gravity)
    b.add_link("world")
    b.add_link("link0")
    b.add_joint("base", "fixed", "world", "link0", origin=None if base is None else np.asarray(base, float))
    parent = "link0"
    for k, row in enumerate(rows):
        link = row.get("link", f"link{k + 1}")
        b.add_link(link, phi[k])
        # the joint's rotation about (or translation along) z commutes with Rz(theta) Tz(d)
        if convention == "standard":
            origin, offset = _rz(row["theta"]) @ _tz(row["d"]), _tx(row["a"]) @ _rx(row["alpha"])
        else:
            origin, offset = _rx(row["alpha"]) @ _tx(row["a"]) @ _rz(row["theta"]) @ _tz(row["d"]), None
        limits = {key: float(row[key]) for key in ("lower", "upper", "velocity", "effort", "viscous", "coulomb", "armature") if key in row}
        b.add_joint(row.get("name", f"joint{k + 1}"), row["joint"], parent, link, origin=origin,
                    axis=(0.0, 0.0, 1.0), offset=offset, where=f"DH row {k}", **limits)
        parent = link
    b.add_frame("tool", parent, None if tool is None else np.asarray(tool, float))
    model = b.build()
    if check_inertia and inertial_parameters is not None:
        model.check_physical(where="DH table")
    return model
