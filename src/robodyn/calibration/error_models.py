"""Kinematic error models: a named error vector p -> the corrected robot, base and tool.

    predicted target pose = base(p) @ frame_pose(model(p), q, frame) @ tool(p)

base (always):  device frame -> robot base, ``base_reference @ Trans(tx, ty, tz) Rx(rx) Ry(ry) Rz(rz)``
                (translations and rotations in robot-base axes, about the robot-base origin).
tool (always):  measured link frame -> target, ``Trans(t_ref + (x, y, z)) @ R_ref Rx(rx) Ry(ry) Rz(rz)``;
                position data has only x, y, z (a point has no orientation).
"joint" model:  every joint on the path to the measured link gets a 6-parameter error of its
                placement (the URDF <origin>) and an offset added to its reading:
                ``origin <- origin @ Trans(tx, ty, tz) Rx(rx) Ry(ry) Rz(rz) @ Motion(axis, offset)``.
"dh" model:     every row of the model's Denavit-Hartenberg table gets errors of theta, d, a, alpha.
                Where consecutive joint axes are (nearly) parallel, d is singular (the common normal
                jumps for a tiny tilt), so Hayati's beta, a rotation about y, replaces d:
                standard  ``Rz(theta) Tz(d) Rz(q) Tx(a) Rx(alpha) Ry(beta)``
                modified  ``Rx(alpha) Tx(a) Ry(beta) Rz(theta) Tz(d) Rz(q)``.

Every error factor is a rotation about or a translation along a fixed axis, so the corrected
model is exact (offsets and errors are folded into joint placements and body offsets) and the
identification Jacobian (:meth:`ErrorModel.jacobian`) is analytic.

The parameter order is the keep-priority used by identifiability analysis: base, tool, then the
joints from the base outwards (offset or theta first). When two parameters duplicate each other
the later one is removed, so the base frame's rotation is kept and the first joint's offset goes.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import DataError, ModelError, suggest
from ..model.joints import FREE
from ..model.model import Model
from ..model.spatial import transform
from . import chain as _c

Array = np.ndarray

MEASURES = ("position", "pose")
KINDS = ("joint", "dh")
_X, _Y, _Z = np.eye(3)


@dataclass(frozen=True)
class Parameter:
    """One error parameter: name like "panda_joint2.tx", unit "m" or "rad", owner (base, tool or a joint)."""

    name: str
    unit: str
    owner: str
    description: str
    free: bool = True  # free by default
    note: str = ""  # why it is fixed by default


@dataclass(frozen=True)
class Kinematics:
    """A robot with its measurement set-up: target pose = base @ frame_pose(model, q, frame) @ tool."""

    model: Model
    base: Array  # (4, 4) device frame -> robot base (the model's world frame)
    tool: Array  # (4, 4) measured link frame -> target
    frame: str

    def poses(self, Q: ArrayLike) -> Array:
        """Target poses (N, 4, 4) in the device frame at configurations Q (N, nq)."""
        from ..kinematics import frame_pose

        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        return self.base @ frame_pose(self.model, Q, self.frame) @ self.tool

    def positions(self, Q: ArrayLike) -> Array:
        """Target positions (N, 3) in metres in the device frame."""
        return self.poses(Q)[:, :3, 3]


@dataclass
class _Body:
    body: int
    pre: list  # factors before the joint motion -> joint placement
    joint: _c.Factor
    post: list  # factors after it -> body offset


@dataclass(frozen=True)
class DHRow:
    """One row of a detected DH table (m, rad); `parallel` when Hayati's beta replaces d."""

    joint: str
    theta: float
    d: float
    a: float
    alpha: float
    parallel: bool
    exact: bool = True  # False when the row's placement also holds a base transform


# ---------------------------------------------------------------------- helpers
def _rot(axis, angle):
    return _c.elementary(axis, False, angle)


def _trans(v):
    return transform(p=v)


def _is(A, B, tol=1e-9):
    return bool(np.allclose(A, B, rtol=0, atol=tol))


def chain_path(model: Model, frame: str) -> list[int]:
    """Body indices from the root to the body that carries `frame`."""
    k = model.frame_id(frame)
    b = int(model.frame_bodies[k])
    if b < 0:
        raise ModelError(f"frame {frame!r} of model {model.name!r} is fixed to the world; calibration needs a "
                         "frame on a moving link (pass the link that carries the measured target)")
    path = []
    while b >= 0:
        path.append(b)
        b = int(model.parents[b])
    path.reverse()
    for i in path:
        if model.joint_codes[i] == FREE:
            raise ModelError(f"joint {model.joint_names[i]!r} of model {model.name!r} is a free joint; kinematic "
                             "calibration needs a fixed-base arm")
    return path


def default_frame(model: Model) -> str:
    """The chain's last link: the frame named after the last body (depth-first order)."""
    if model.nbodies == 0:
        raise ModelError(f"model {model.name!r} has no moving joint to calibrate")
    name = model.body_names[-1]
    return name if name in model.frame_names else model.frame_names[-1]


def _dh_offset(O):
    """(a, alpha) when O = Tx(a) Rx(alpha), else None."""
    a, alpha = O[0, 3], np.arctan2(O[2, 1], O[1, 1])
    return (a, alpha) if _is(O, _trans((a, 0, 0)) @ _rot(_X, alpha)) else None


def _rz_tz(P):
    """(theta, d) when P = Rz(theta) Tz(d), else None."""
    theta, d = np.arctan2(P[1, 0], P[0, 0]), P[2, 3]
    return (theta, d) if _is(P, _rot(_Z, theta) @ _trans((0, 0, d))) else None


def _rx_tx_rz_tz(P):
    """(alpha, a, theta, d) when P = Rx(alpha) Tx(a) Rz(theta) Tz(d), else None."""
    R, p = P[:3, :3], P[:3, 3]
    alpha, theta = np.arctan2(-R[1, 2], R[2, 2]), np.arctan2(-R[0, 1], R[0, 0])
    a, d = p[0], -p[1] * np.sin(alpha) + p[2] * np.cos(alpha)
    M = _rot(_X, alpha) @ _trans((a, 0, 0)) @ _rot(_Z, theta) @ _trans((0, 0, d))
    return (alpha, a, theta, d) if _is(P, M) else None


def dh_structure(model: Model, path: list[int], parallel_tolerance: float = np.radians(5.0)) -> tuple[str, list[DHRow]]:
    """("standard" | "modified", [DHRow]) of the joints on `path`, or raise ModelError naming the joint."""
    for i in path:
        if model.joint_types[i] not in ("revolute", "continuous", "prismatic") or not _is(model.joint_axes[i], _Z):
            raise ModelError(f"joint {model.joint_names[i]!r} of model {model.name!r} does not move about or along "
                             "its z axis, so the model has no DH structure; use the 'joint' error model")
    offsets = [_dh_offset(model.body_offsets[i]) for i in path]
    standard = any(not _is(model.body_offsets[i], np.eye(4)) for i in path)
    rows = []
    for k, i in enumerate(path):
        name, P = model.joint_names[i], model.joint_placements[i]
        if standard:
            if offsets[k] is None:
                raise ModelError(f"body offset of joint {name!r} is not Tx(a) Rx(alpha): not a standard DH model; "
                                 "use the 'joint' error model")
            td = _rz_tz(P)
            if td is None and k > 0:
                raise ModelError(f"placement of joint {name!r} is not Rz(theta) Tz(d): not a standard DH model; "
                                 "use the 'joint' error model")
            a, alpha = offsets[k]
            theta, d = td if td is not None else (0.0, 0.0)
            parallel = k < len(path) - 1 and abs(np.sin(alpha)) < np.sin(parallel_tolerance)
            rows.append(DHRow(name, theta, d, a, alpha, parallel, td is not None))
        else:
            f = _rx_tx_rz_tz(P)
            if f is None and k > 0:
                raise ModelError(f"placement of joint {name!r} is not Rx(alpha) Tx(a) Rz(theta) Tz(d): not a "
                                 "(modified) DH model; use the 'joint' error model")
            alpha, a, theta, d = f if f is not None else (0.0, 0.0, 0.0, 0.0)
            parallel = k > 0 and abs(np.sin(alpha)) < np.sin(parallel_tolerance)
            rows.append(DHRow(name, theta, d, a, alpha, parallel, f is not None))
    return ("standard" if standard else "modified"), rows


def has_standard_dh_structure(model: Model, frame: str | None = None) -> bool:
    try:
        path = chain_path(model, frame or default_frame(model))
        return dh_structure(model, path)[0] == "standard"
    except ModelError:
        return False


# ---------------------------------------------------------------------- the error model
class ErrorModel:
    """Named error parameters of a robot and its measurement set-up (see the module docstring).

    Build one with :func:`error_model`. ``p`` is always the full vector (len(names)), in m and rad;
    p = 0 is the nominal robot with the reference base and tool.
    """

    def __init__(self, model: Model, frame: str, measure: str, kind: str, parameters: list[Parameter],
                 bodies: list[_Body], base_reference: Array, tool_reference: Array, length_scale: float,
                 dh: tuple[str, list[DHRow]] | None = None):
        self.model, self.frame, self.measure, self.kind = model, frame, measure, kind
        self.parameters = tuple(parameters)
        self.names = tuple(p.name for p in parameters)
        self._index = {n: k for k, n in enumerate(self.names)}
        self._bodies = bodies
        self.base_reference = np.array(base_reference, dtype=float)
        self.tool_reference = np.array(tool_reference, dtype=float)
        self.length_scale = float(length_scale)
        self.dh = dh
        self.frame_placement = model.frame_placements[model.frame_id(frame)].copy()
        self._base, self._tool = self._reference_segments()
        factors = list(self._base)
        for b in bodies:
            factors += b.pre + [b.joint] + b.post
        factors += [_c.fixed(self.frame_placement)] + self._tool
        self.chain = _c.Chain(factors, len(self.names))

    # ------------------------------------------------------------------ parameters
    @property
    def n(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Position of parameter `name` in the error vector; ModelError naming the nearest names if unknown."""
        try:
            return self._index[name]
        except KeyError:
            raise ModelError(suggest(name, self.names, f"calibration parameter ({self.kind} error model):")) from None

    def select(self, patterns: str | Sequence[str]) -> list[int]:
        """Indices of the parameters matching names or glob patterns ("tool.*", "*.offset")."""
        if isinstance(patterns, str):
            patterns = [patterns]
        out: list[int] = []
        for pat in patterns:
            hits = [k for k, n in enumerate(self.names) if fnmatch.fnmatchcase(n, pat)]
            if not hits:
                raise ModelError(suggest(pat, self.names, f"calibration parameter ({self.kind} error model):"))
            out += [k for k in hits if k not in out]
        return out

    def default_free(self) -> Array:
        """Boolean mask (n,) of the parameters free by default (the others start fixed)."""
        return np.array([p.free for p in self.parameters], dtype=bool)

    def free_mask(self, fixed: str | Sequence[str] = (), free: str | Sequence[str] = ()) -> Array:
        """Default free set, then `free` patterns freed and `fixed` patterns fixed."""
        mask = self.default_free()
        mask[self.select(free) if free else []] = True
        mask[self.select(fixed) if fixed else []] = False
        return mask

    @property
    def units(self) -> tuple[str, ...]:
        return tuple(p.unit for p in self.parameters)

    def column_scale(self) -> Array:
        """Per-parameter factor making Jacobian columns comparable: 1 for m, 1/L for rad (L = length_scale)."""
        return np.array([1.0 if p.unit == "m" else 1.0 / self.length_scale for p in self.parameters])

    def vector(self, values: dict | None = None) -> Array:
        """Full parameter vector from {name: value} (others 0)."""
        p = np.zeros(self.n)
        for name, v in (values or {}).items():
            p[self.index(name)] = float(v)
        return p

    # ------------------------------------------------------------------ references
    def _reference_segments(self):
        base = [_c.fixed(self.base_reference)]
        base += [_c.parameter(ax, True, self._index[f"base.t{c}"]) for ax, c in zip((_X, _Y, _Z), "xyz")]
        base += [_c.parameter(ax, False, self._index[f"base.r{c}"]) for ax, c in zip((_X, _Y, _Z), "xyz")]
        R0, t0 = self.tool_reference[:3, :3], self.tool_reference[:3, 3]
        tool = [_c.fixed(_trans(t0))]
        tool += [_c.parameter(ax, True, self._index[f"tool.{c}"]) for ax, c in zip((_X, _Y, _Z), "xyz")]
        tool.append(_c.fixed(np.eye(4) if self.measure == "position" else transform(R0)))
        if self.measure == "pose":
            tool += [_c.parameter(ax, False, self._index[f"tool.r{c}"]) for ax, c in zip((_X, _Y, _Z), "xyz")]
        return base, tool

    def with_reference(self, base: Array | None = None, tool: Array | None = None) -> "ErrorModel":
        """The same error model about another reference base (4x4) and tool (4x4, or a 3-vector point)."""
        base = self.base_reference if base is None else _as_transform(base, "base")
        tool = self.tool_reference if tool is None else _as_transform(tool, "tool")
        if self.measure == "position":
            tool = _trans(tool[:3, 3])
        return ErrorModel(self.model, self.frame, self.measure, self.kind, list(self.parameters), self._bodies,
                          base, tool, self.length_scale, self.dh)

    # ------------------------------------------------------------------ evaluation
    def predict(self, p: Array, Q: Array) -> Array:
        """Predicted target poses (N, 4, 4) in the device frame (through the factor chain)."""
        return self.chain.evaluate(np.atleast_2d(Q), np.asarray(p, dtype=float), derivatives=False)

    def jacobian(self, p: Array, Q: Array) -> tuple[Array, Array, Array]:
        """(poses (N, 4, 4), dx/dp (N, 3, n) in m per unit, dphi/dp (N, 3, n) in rad per unit, device axes)."""
        return self.chain.evaluate(np.atleast_2d(Q), np.asarray(p, dtype=float), derivatives=True)

    def apply(self, p: Array) -> Kinematics:
        """The corrected robot (a Model with the errors folded into joint placements and body offsets),
        base and tool at parameters p."""
        p = np.asarray(p, dtype=float)
        if p.shape != (self.n,) or not np.all(np.isfinite(p)):
            raise DataError(f"parameter vector needs {self.n} finite values, got shape {p.shape}")
        jp = self.model.joint_placements.copy()
        bo = self.model.body_offsets.copy()
        for b in self._bodies:
            jp[b.body] = _c.product(b.pre, p)
            bo[b.body] = _c.product(b.post, p)
        model = self.model.replace(joint_placements=jp, body_offsets=bo)
        return Kinematics(model, _c.product(self._base, p), _c.product(self._tool, p), self.frame)

    def nominal(self) -> Kinematics:
        """The Kinematics of the nominal robot (every error parameter zero)."""
        return self.apply(np.zeros(self.n))

    def dh_table(self, p: Array) -> list[dict] | None:
        """Corrected DH rows (a, alpha, d, theta, beta; m and rad) for a DH error model, else None."""
        if self.dh is None:
            return None
        convention, rows = self.dh
        out = []
        for r in rows:
            g = lambda s: float(p[self._index[f"{r.joint}.{s}"]]) if f"{r.joint}.{s}" in self._index else 0.0  # noqa: E731
            out.append({"joint": r.joint, "a": r.a + g("a"), "alpha": r.alpha + g("alpha"), "d": r.d + g("d"),
                        "theta": r.theta + g("theta"), "beta": g("beta"), "hayati": r.parallel,
                        "includes_base": not r.exact})
        return out

    def summary(self) -> str:
        """A table of the parameters: name, unit, free or fixed by default, meaning."""
        from ..info import table

        rows = [[p.name, p.unit, "free" if p.free else "fixed", p.description + (f" ({p.note})" if p.note else "")]
                for p in self.parameters]
        head = (f"{self.kind} error model of {self.model.name!r}, {self.measure} of frame {self.frame!r}: "
                f"{self.n} parameters, length scale {self.length_scale:.3g} m")
        return head + "\n" + table(["parameter", "unit", "default", "meaning"], rows, align="llll")

    def __repr__(self) -> str:
        return f"ErrorModel({self.kind!r}, {self.model.name!r}, frame={self.frame!r}, measure={self.measure!r}, n={self.n})"


def _as_transform(T, what: str) -> Array:
    T = np.asarray(T, dtype=float)
    if T.shape == (3,):
        T = _trans(T)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise DataError(f"{what} must be a finite 4x4 transform (or a 3-vector for a tool point), got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) <= 0:
        raise DataError(f"{what} transform has a rotation part that is not a rotation matrix")
    return T


def _frame_parameters(measure: str) -> list[Parameter]:
    params = [Parameter(f"base.t{c}", "m", "base", f"base translation along the robot-base {c} axis") for c in "xyz"]
    params += [Parameter(f"base.r{c}", "rad", "base", f"base rotation about the robot-base {c} axis") for c in "xyz"]
    params += [Parameter(f"tool.{c}", "m", "tool", f"target position along the link frame's {c} axis") for c in "xyz"]
    if measure == "pose":
        params += [Parameter(f"tool.r{c}", "rad", "tool", f"target frame rotation about its own {c} axis") for c in "xyz"]
    return params


def _length_scale(model: Model, path: list[int], frame: str) -> float:
    total = sum(np.linalg.norm(model.joint_placements[i][:3, 3]) + np.linalg.norm(model.body_offsets[i][:3, 3])
                for i in path)
    total += np.linalg.norm(model.frame_placements[model.frame_id(frame)][:3, 3])
    return float(max(total, 0.1))


def error_model(model: Model, frame: str | None = None, measure: str = "position", kind: str = "auto", *,
                base_reference: Array | None = None, tool_reference: Array | None = None,
                length_scale: float | None = None, parallel_tolerance: float = np.radians(5.0)) -> ErrorModel:
    """The error model of `model` measured at `frame` (default: the chain's last link).

    measure: "position" (a point on the tool) or "pose" (position and orientation).
    kind: "joint" (6 placement errors and an offset per joint), "dh" (DH/Hayati parameters; needs
    a model with DH structure) or "auto" ("dh" for standard-DH models such as the PUMA 560, else
    "joint"). base_reference (4x4, device -> robot base) and tool_reference (4x4 or a point, link ->
    target) are the transforms at p = 0 (default identity). length_scale (m, default the summed
    link lengths) makes rotations comparable to translations: a rotation of 1 rad counts as L m.
    Axes closer to parallel than `parallel_tolerance` (rad) use Hayati's beta.
    """
    if measure not in MEASURES:
        raise DataError(f"measure must be 'position' or 'pose', got {measure!r}")
    frame = default_frame(model) if frame is None else frame
    path = chain_path(model, frame)
    kind = _resolve_kind(model, frame, kind)
    params = _frame_parameters(measure)
    dh = None
    if kind == "joint":
        bodies = [_joint_body(model, i, params) for i in path]
    else:
        dh = dh_structure(model, path, parallel_tolerance)
        bodies = _dh_bodies(model, path, *dh, params)
    L = _checked_length_scale(model, path, frame, length_scale)
    base, tool = _reference_transforms(measure, base_reference, tool_reference)
    return ErrorModel(model, frame, measure, kind, params, bodies, base, tool, L, dh)


def _resolve_kind(model: Model, frame: str, kind: str) -> str:
    """"joint" or "dh" for `kind` ("auto": "dh" for standard-DH models, else "joint")."""
    if kind == "auto":
        kind = "dh" if has_standard_dh_structure(model, frame) else "joint"
    if kind not in KINDS:
        raise DataError(f"error model kind must be 'joint', 'dh' or 'auto', got {kind!r}")
    return kind


def _add(params: list[Parameter], p: Parameter) -> int:
    """Append p to params; its index."""
    params.append(p)
    return len(params) - 1


def _joint_body(model: Model, i: int, params: list[Parameter]) -> _Body:
    """The "joint" error model of body i: a placement error (tx, ty, tz, rx, ry, rz) and a zero offset,
    their parameters appended to params."""
    name, axis = model.joint_names[i], model.joint_axes[i]
    prismatic = model.joint_types[i] == "prismatic"
    k_off = _add(params, Parameter(f"{name}.offset", "m" if prismatic else "rad", name,
                                   f"zero offset of {name} (added to its reading)"))
    ks = [_add(params, Parameter(f"{name}.t{c}", "m", name, f"translation of {name}'s origin along its {c} axis"))
          for c in "xyz"]
    kr = [_add(params, Parameter(f"{name}.r{c}", "rad", name, f"rotation of {name}'s origin about its {c} axis"))
          for c in "xyz"]
    pre = [_c.fixed(model.joint_placements[i])]
    pre += [_c.parameter(ax, True, k) for ax, k in zip((_X, _Y, _Z), ks)]
    pre += [_c.parameter(ax, False, k) for ax, k in zip((_X, _Y, _Z), kr)]
    pre.append(_c.parameter(axis, prismatic, k_off))
    return _Body(i, pre, _c.joint(axis, prismatic, model.q_index[i]), [_c.fixed(model.body_offsets[i])])


def _dh_bodies(model: Model, path: list[int], convention: str, rows: list[DHRow],
               params: list[Parameter]) -> list[_Body]:
    """The "dh" error model of the bodies on `path` (one DH row each), their parameters appended to params."""
    bodies = []
    for k, (i, r) in enumerate(zip(path, rows)):
        prismatic = model.joint_types[i] == "prismatic"
        nxt = model.joint_names[path[k + 1]] if convention == "standard" and k + 1 < len(path) else None
        prv = model.joint_names[path[k - 1]] if convention == "modified" and k > 0 else None
        pair = f"{r.joint} and {nxt}" if nxt else f"{prv} and {r.joint}"
        index = _dh_parameters(r, prismatic, pair, params)
        pre, post = _dh_factors(model, i, r, convention, *index)
        bodies.append(_Body(i, pre, _c.joint(_Z, prismatic, model.q_index[i]), post))
    return bodies


def _dh_parameters(r: DHRow, prismatic: bool, pair: str,
                   params: list[Parameter]) -> tuple[int, int, int, int, int | None]:
    """Append the parameters of DH row r (theta, d, a, alpha, and beta where the axes of `pair` are
    parallel) to params; their indices (beta's None without it)."""
    name, hayati = r.joint, r.parallel
    kt = _add(params, Parameter(f"{name}.theta", "rad", name,
                                f"DH theta of {name}" + ("" if prismatic else " (its zero offset)")))
    kd = _add(params, Parameter(f"{name}.d", "m", name, f"DH d of {name}" + (" (its zero offset)" if prismatic else ""),
                                free=not (hayati and not prismatic),
                                note=f"replaced by {name}.beta: axes of {pair} are parallel (Hayati)"
                                if hayati and not prismatic else ""))
    ka = _add(params, Parameter(f"{name}.a", "m", name, f"DH a of {name}"))
    kal = _add(params, Parameter(f"{name}.alpha", "rad", name, f"DH alpha of {name}"))
    kb = _add(params, Parameter(f"{name}.beta", "rad", name, f"Hayati's beta of {name}: tilt about y "
                                f"(axes of {pair} parallel)")) if hayati else None
    return kt, kd, ka, kal, kb


def _dh_factors(model: Model, i: int, r: DHRow, convention: str, kt: int, kd: int, ka: int, kal: int,
                kb: int | None) -> tuple[list, list]:
    """The factors before and after body i's joint motion for DH row r (see the module docstring)."""
    if convention == "standard":
        pre = [_c.fixed(model.joint_placements[i]), _c.parameter(_Z, False, kt), _c.parameter(_Z, True, kd)]
        post = [_c.parameter(_X, True, ka), _c.fixed(model.body_offsets[i]), _c.parameter(_X, False, kal)]
        if kb is not None:
            post.append(_c.parameter(_Y, False, kb))
        return pre, post
    P = model.joint_placements[i]
    M = _rot(_X, r.alpha) @ _trans((r.a, 0, 0)) @ _rot(_Z, r.theta) @ _trans((0, 0, r.d))
    C = P @ np.linalg.inv(M)
    pre = [_c.fixed(C @ _rot(_X, r.alpha)), _c.parameter(_X, False, kal), _c.fixed(_trans((r.a, 0, 0))),
           _c.parameter(_X, True, ka)]
    if kb is not None:
        pre.append(_c.parameter(_Y, False, kb))
    pre += [_c.fixed(_rot(_Z, r.theta)), _c.parameter(_Z, False, kt), _c.fixed(_trans((0, 0, r.d))),
            _c.parameter(_Z, True, kd)]
    return pre, [_c.fixed(model.body_offsets[i])]


def _checked_length_scale(model: Model, path: list[int], frame: str, length_scale: float | None) -> float:
    """length_scale, or by default the summed link lengths; DataError unless a positive length."""
    L = _length_scale(model, path, frame) if length_scale is None else float(length_scale)
    if not (np.isfinite(L) and L > 0):
        raise DataError(f"length_scale must be a positive length in metres, got {length_scale!r}")
    return L


def _reference_transforms(measure: str, base_reference: Array | None,
                          tool_reference: Array | None) -> tuple[Array, Array]:
    """(base, tool) at p = 0; for position data the tool is its point only."""
    base = np.eye(4) if base_reference is None else _as_transform(base_reference, "base_reference")
    tool = np.eye(4) if tool_reference is None else _as_transform(tool_reference, "tool_reference")
    if measure == "position":
        tool = _trans(tool[:3, 3])
    return base, tool
