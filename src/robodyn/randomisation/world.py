"""A World (plant model, initial state, contact law, sensors, actuators) and the named parameters
a spec can vary in it.

Parameter names (wildcards `*` expand over bodies, joints, geometries; a name without its last
part, e.g. "com.box", expands to all of them):

| name | unit | default mode | domain |
|---|---|---|---|
| mass.<body> | kg | scale | > 0 |
| com.<body>.x/y/z | m | add | |
| inertia.<body>.d1/d2/d3 | log length | add | (log-Cholesky shape: 0.1 = +10 % length) |
| inertia.<body>.s12/s23/s13 | body length scale | add | (log-Cholesky shear) |
| payload.mass, payload.com.x/y/z | kg, m | set | mass >= 0 |
| viscous.<joint>, coulomb.<joint>, armature.<joint> | N m s/rad, N m, kg m^2 | add | >= 0 |
| geometry.<geometry>.mu / .stiffness / .damping | -, N/m, N s/m | set, scale, scale | >= 0, > 0, >= 0 |
| geometry.<geometry>.size.<radius/length/x/y/z> | m | scale | > 0 |
| contact.stiffness, contact.damping | N/m, N s/m | scale | > 0, >= 0 |
| contact.restitution | - (rigid contact only) | set | [0, 1] |
| pose.<free body>.x/y/z/yaw | m, rad | add | |
| noise.q, noise.v | rad, rad/s (std) | set | >= 0 |
| latency | whole control steps | set | integer >= 0 |
| torque_limit.<joint> | N m | scale | > 0 |
| gravity.x/y/z | m/s^2 | add | |
| scenario.<key> | the scenario's (e.g. scenario.incline, rad) | set | |

Mass, centre of mass and inertia move in log-Cholesky coordinates (robodyn.randomisation.sampling),
so every sampled body is physical. Geometry sizes change the collision shape only (a sphere's
radius; a capsule's or cylinder's radius and length; a box's full extents x, y, z), not the
body's inertia (randomise that with inertia.<body>.*); their bounds must keep every size positive.
Restitution is the rigid contact law's (robodyn.RigidContact, one value for every contact); the
soft law has none (its damping sets the energy lost), so contact.restitution exists only in
worlds that run rigid contact (Family(..., rigid=True), `robodyn randomise --rigid`).
"""

from __future__ import annotations

import fnmatch
import math
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache

import numpy as np

from ..contact.soft import SoftContact
from ..model.joints import FREE
from ..model.layout import BF, DF, F_ARMATURE, F_COULOMB, F_PHI, F_VISCOUS, HF
from ..model.model import Model
from ..simulation.simulator import SensorNoise
from .sampling import SHAPE_COORDINATES, from_log_cholesky, length_scale, log_cholesky
from .spec import Parameter, Resolved, Spec, SpecError

Array = np.ndarray
AXES = ("x", "y", "z")
SIZE_LABELS = {"sphere": ("radius",), "capsule": ("radius", "length"), "cylinder": ("radius", "length"),
               "box": ("x", "y", "z")}  # Geometry.size, by kind (meshes and planes have none to randomise)


@dataclass(frozen=True)
class Kind:
    default_mode: str
    unit: str
    low: float = -math.inf  # the domain's lower bound
    open_low: bool = False  # domain excludes `low` itself
    modes: tuple[str, ...] = ("scale", "add", "set")
    integer: bool = False
    high: float = math.inf  # the domain's upper bound


KINDS = {
    "mass": Kind("scale", "kg", 0.0, True), "com": Kind("add", "m"), "inertia": Kind("add", "", modes=("add",)),
    "payload.mass": Kind("set", "kg", 0.0), "payload.com": Kind("set", "m"),
    "viscous": Kind("add", "N m s/rad", 0.0), "coulomb": Kind("add", "N m", 0.0), "armature": Kind("add", "kg m^2", 0.0),
    "geometry.mu": Kind("set", "", 0.0), "geometry.stiffness": Kind("scale", "N/m", 0.0, True),
    "geometry.damping": Kind("scale", "N s/m", 0.0), "contact.stiffness": Kind("scale", "N/m", 0.0, True),
    "contact.damping": Kind("scale", "N s/m", 0.0), "pose": Kind("add", "m or rad"),
    "geometry.size": Kind("scale", "m", 0.0, True), "contact.restitution": Kind("set", "", 0.0, high=1.0),
    "noise": Kind("set", "rad or rad/s", 0.0), "latency": Kind("set", "control steps", 0.0, integer=True),
    "torque_limit": Kind("scale", "N m", 0.0, True), "gravity": Kind("add", "m/s^2"),
    "scenario": Kind("set", "scenario units"),
}
"""The parameter kinds a spec may randomise (the first part of a parameter name), each with how a
draw applies (scale, add or set), its unit and its physical bounds."""


@dataclass(frozen=True)
class Payload:
    """A point mass (kg) at `com` (m) in frame `frame`."""

    frame: str
    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class World:
    """Everything one simulation needs besides the controller. `model` is the plant without the
    payload (the `plant` property adds it); `data` holds scenario-specific values (goals, angles)."""

    model: Model
    q0: Array
    duration: float  # s
    dt: float  # s
    v0: Array | None = None
    control_dt: float | None = None  # s, a multiple of dt (None: every step)
    contact: SoftContact | None = None
    noise: SensorNoise | None = None
    latency: int = 0  # whole control steps between measuring and acting
    torque_limits: Array | None = None  # (nv,) N m; None: the model's effort limits
    payload: Payload | None = None
    rigid: bool = False  # run with rigid contact (`rigid_contact`, default robodyn.RigidContact()) instead of `contact`
    rigid_contact: object = None  # a robodyn.RigidContact, or None for its defaults
    seed: int = 0
    data: dict = field(default_factory=dict)

    @cached_property
    def plant(self) -> Model:
        """The simulated model: `model` with the payload (a point mass) added to its frame's body."""
        if self.payload is None or self.payload.mass <= 0:
            return self.model
        return with_point_payload(self.model, self.payload)

    def contact_law(self):
        """The contact law to simulate with: `contact`, or the rigid law when `rigid` is set."""
        if not self.rigid:
            return self.contact
        return self.rigid_law

    @property
    def rigid_law(self):
        from ..contact.rigid import RigidContact

        return self.rigid_contact if self.rigid_contact is not None else RigidContact()


def patched_model(model: Model, *, inertial: Array | None = None, viscous: Array | None = None,
                  coulomb: Array | None = None, armature: Array | None = None, gravity: Array | None = None,
                  geometries: tuple | None = None) -> Model:
    """`model` with some dynamic parameters changed, built by patching the changed entries of its
    packed kernel buffers instead of validating and packing a whole new Model (what Model.replace
    does, ~1.5 ms for the Panda; this takes ~20 us). Only for values already validated by the
    spec (physical inertias from log-Cholesky coordinates, non-negative friction and armature, the
    same shapes); tests/test_randomisation.py checks the result against Model.replace.

    The kinematic fields (and so the frame buffers and the parameter maps of
    PackedModel.parameter_maps) are shared with `model`.
    """
    new = object.__new__(Model)  # a shallow copy (copy.copy without its reduce protocol)
    new.__dict__.update(model.__dict__)
    mf = model.packed.mf.copy()
    put = object.__setattr__
    nb, nv = model.nbodies, model.nv
    if inertial is not None:
        phi = np.array(inertial, dtype=float).reshape(nb, 10)
        maps = model.packed.parameter_maps  # (nb, 10, 10), shared by the model's copies
        bodies = mf[HF:HF + BF * nb].reshape(nb, BF)  # views into mf
        bodies[:, F_PHI:F_PHI + 10] = np.matmul(maps, phi[:, :, None])[:, :, 0]
        phi.flags.writeable = False
        put(new, "inertial", phi)
        put(new, "has_inertia", bool(phi.any()))
    dofs = mf[HF + BF * nb:].reshape(nv, DF)
    for name, value, column in (("viscous", viscous, F_VISCOUS), ("coulomb", coulomb, F_COULOMB),
                                ("armature", armature, F_ARMATURE)):
        if value is not None:
            x = np.array(value, dtype=float).reshape(nv)
            dofs[:, column] = x
            x.flags.writeable = False
            put(new, name, x)
    if gravity is not None:
        g = np.array(gravity, dtype=float).reshape(3)
        mf[:3] = g
        g.flags.writeable = False
        put(new, "gravity", g)
    if geometries is not None:
        put(new, "geometries", tuple(geometries))
    put(new, "packed", model.packed.with_floats(mf, new.has_inertia))
    return new


def with_point_payload(model: Model, payload: Payload) -> Model:
    """Model.with_payload for a point mass, through patched_model (the same numbers to rounding):
    a mass m at r in the body frame adds [m, m r, m (|r|^2 E - r r^T)] to the body's parameters."""
    body, unit = _unit_payload(model, payload.frame, tuple(payload.com))
    delta = float(payload.mass) * unit
    inertial = model.inertial.copy()
    inertial[body] += delta
    inertial.flags.writeable = False
    new = object.__new__(Model)  # patched_model for one body: only its 10 packed entries move
    new.__dict__.update(model.__dict__)
    mf = model.packed.mf.copy()
    row = HF + BF * body + F_PHI
    mf[row:row + 10] += model.packed.parameter_maps[body] @ delta
    put = object.__setattr__
    put(new, "inertial", inertial)
    put(new, "has_inertia", True)
    put(new, "packed", model.packed.with_floats(mf, True))
    return new


_PAYLOADS: dict = {}


def _unit_payload(model: Model, frame: str, com: tuple) -> tuple[int, Array]:
    """(body, parameters of 1 kg at `com` in `frame`, in the body frame), cached per model structure."""
    key = (id(model.packed.user_transforms), frame, com)
    hit = _PAYLOADS.get(key)
    if hit is not None and hit[0] is model.packed.user_transforms:
        return hit[1], hit[2]
    k = model.frame_id(frame)
    body = int(model.frame_bodies[k])
    if body < 0:
        raise SpecError(f"payload frame {frame!r} is fixed to the world; a payload there does not move")
    T = model.frame_placements[k]
    x, y, z = T[:3, :3] @ np.asarray(com, dtype=float) + T[:3, 3]
    unit = np.array([1.0, x, y, z, y * y + z * z, -x * y, x * x + z * z, -x * z, -y * z, x * x + y * y])
    if len(_PAYLOADS) > 64:
        _PAYLOADS.clear()
    _PAYLOADS[key] = (model.packed.user_transforms, body, unit)  # holding the transforms keeps the id unique
    return body, unit


def _joint_dofs(model: Model) -> dict[str, int]:
    return {j: int(model.v_index[i]) for i, j in enumerate(model.joint_names) if model.joint_codes[i] != FREE}


def nominal_values(world: World) -> dict[str, float]:
    """Every parameter name this world has, with its nominal value."""
    m = world.model
    out: dict[str, float] = {}
    for b, name in enumerate(m.body_names):
        phi = m.inertial[b]
        if phi[0] <= 0:
            continue
        theta = log_cholesky(phi)
        out[f"mass.{name}"] = float(phi[0])
        out.update({f"com.{name}.{a}": float(theta[7 + k]) for k, a in enumerate(AXES)})
        out.update({f"inertia.{name}.{c}": 0.0 for c in SHAPE_COORDINATES})
    if world.payload is not None:
        out["payload.mass"] = world.payload.mass
        out.update({f"payload.com.{a}": float(world.payload.com[k]) for k, a in enumerate(AXES)})
    limits = m.effort_limit if world.torque_limits is None else world.torque_limits
    for j, d in _joint_dofs(m).items():
        out[f"viscous.{j}"], out[f"coulomb.{j}"] = float(m.viscous[d]), float(m.coulomb[d])
        out[f"armature.{j}"], out[f"torque_limit.{j}"] = float(m.armature[d]), float(limits[d])
    law = world.contact
    if law is not None:
        out["contact.stiffness"], out["contact.damping"] = law.stiffness, law.damping
        for g in m.geometries:
            out[f"geometry.{g.name}.mu"] = g.friction
            out[f"geometry.{g.name}.stiffness"] = law.stiffness if g.stiffness is None else g.stiffness
            out[f"geometry.{g.name}.damping"] = law.damping if g.damping is None else g.damping
            out.update({f"geometry.{g.name}.size.{label}": float(v) for label, v in zip(SIZE_LABELS.get(g.kind, ()),
                                                                                         g.size)})
        if world.rigid:
            out["contact.restitution"] = float(world.rigid_law.restitution)
    for i in np.flatnonzero(m.joint_codes == FREE):
        qi = int(m.q_index[i])
        out.update({f"pose.{m.body_names[i]}.{a}": float(world.q0[qi + k]) for k, a in enumerate(AXES)})
        out[f"pose.{m.body_names[i]}.yaw"] = 0.0
    noise = world.noise or SensorNoise()
    out["noise.q"], out["noise.v"], out["latency"] = noise.q, noise.v, float(world.latency)
    out.update({f"gravity.{a}": float(m.gravity[k]) for k, a in enumerate(AXES)})
    out.update({f"scenario.{k}": float(v) for k, v in world.data.items() if isinstance(v, (int, float))})
    return out


def kind_of(name: str) -> str:
    head = name.split(".", 1)[0]
    if head == "geometry" and ".size." in name:
        return "geometry.size"
    if head in ("payload", "geometry", "contact"):
        key = f"{head}.{'mass' if name == 'payload.mass' else name.rsplit('.', 1)[-1]}"
        return "payload.com" if head == "payload" and name != "payload.mass" else key
    return head


def _combine(mode: str, nominal: float, value):
    if mode == "scale":
        return nominal * value
    if mode == "add":
        return nominal + value
    return value + 0.0 * nominal


def resolve(spec: Spec, world: World) -> Resolved:
    """The spec's scalar parameters for this world, checked: known names (else the nearest are
    suggested), allowed modes, values inside each quantity's domain over the whole support (a
    normal on a mass is refused before any run), and each parameter changing something."""
    nominal = nominal_values(world)
    valid = list(nominal)
    names, dists, modes, origins = [], [], [], []
    seen: dict[str, Parameter] = {}
    for p in spec.parameters:
        matches = [n for n in valid if fnmatch.fnmatchcase(n, p.name)] or \
            [n for n in valid if n.startswith(p.name + ".")]
        if not matches:
            if p.name.endswith("restitution") and not world.rigid:
                raise SpecError(f"{spec.path}: {p.where}: {p.name!r}: restitution is the rigid contact law's "
                                "(robodyn.RigidContact); this world runs soft contact, whose damping sets the energy "
                                "lost: randomise contact.damping, or run rigid worlds (Family(..., rigid=True), "
                                "robodyn randomise --rigid)")
            raise SpecError(f"{spec.path}: {p.where}: unknown parameter {p.name!r} for scenario world "
                            f"{world.model.name!r}; {_hint(p.name, valid)}")
        for n in matches:
            if n in seen:
                raise SpecError(f"{spec.path}: {p.where}: {n!r} is already set by {seen[n].where}")
            seen[n] = p
            kind = KINDS[kind_of(n)]
            mode = p.mode or kind.default_mode
            if mode not in kind.modes:
                raise SpecError(f"{spec.path}: {p.where}: {n!r} takes mode {' or '.join(kind.modes)}, not {mode!r}")
            _check_domain(spec, p, n, kind, mode, nominal[n])
            names.append(n)
            dists.append(p.distribution)
            modes.append(mode)
            origins.append(p)
    return Resolved(names, dists, modes, origins, nominal)


def _hint(name: str, valid: list[str]) -> str:
    from ..errors import nearest_names

    heads = sorted({v.split(".", 1)[0] for v in valid})
    if name.split(".", 1)[0] not in heads:
        return f"parameter kinds here: {', '.join(heads)}; {nearest_names(name, valid)}"
    return nearest_names(name, valid)


def _check_domain(spec: Spec, p: Parameter, n: str, kind: Kind, mode: str, nominal: float) -> None:
    lo, hi = p.distribution.support()
    ends = [_combine(mode, nominal, v) for v in (lo, hi)]
    if mode == "scale" and nominal < 0:
        ends = ends[::-1]
    where = f"{spec.path}: {p.where}: {n!r} ({p.distribution.describe()}, mode {mode}, nominal {nominal:g} {kind.unit})"
    if min(ends) < kind.low or (kind.open_low and min(ends) <= kind.low) or math.isnan(min(ends)):
        bound = f"> {kind.low:g}" if kind.open_low else f">= {kind.low:g}"
        raise SpecError(f"{where} can reach {min(ends):g} {kind.unit}; it must stay {bound} for every world "
                        "(use bounds that keep it physical: truncated-normal, log-uniform or a narrower range)")
    if max(ends) > kind.high:
        raise SpecError(f"{where} can reach {max(ends):g}; it must stay <= {kind.high:g} for every world")
    if ends[0] == ends[1] == nominal:
        raise SpecError(f"{where} changes nothing" + (": scaling a nominal 0; use mode add or set" if
                                                    mode == "scale" and nominal == 0 else ""))


def _plan(resolved: Resolved, world: World) -> dict:
    """How each resolved parameter is applied, worked out once per family (names split, bodies and
    dofs looked up): the inertial changes by body index, the per-dof array entries, and the rest."""
    plan = resolved.__dict__.get("_plan")
    if plan is not None and plan["world"] is world:
        return plan
    m = world.model
    nominal = resolved.nominal or nominal_values(world)
    dofs = _joint_dofs(m)
    bodies: dict[int, list] = {}
    arrays: list[tuple] = []
    other: list[tuple] = []
    for j, (n, mode) in enumerate(zip(resolved.names, resolved.modes)):
        head, rest = n.split(".", 1) if "." in n else (n, "")
        if head in ("mass", "com", "inertia"):
            body = rest.split(".", 1)[0] if head == "mass" else rest.rsplit(".", 1)[0]
            bodies.setdefault(m.body_id(body), []).append((j, head, rest.rsplit(".", 1)[-1], mode))
        elif head in ("viscous", "coulomb", "armature", "torque_limit"):
            arrays.append((j, head, dofs[rest], mode, nominal[n]))
        else:
            other.append((j, n, head, rest, mode, nominal[n]))
    # bodies whose only change is their mass scale as a whole (phi x m'/m): one array operation for all
    masses = {b: c[0] for b, c in bodies.items() if len(c) == 1 and c[0][1] == "mass"}
    mass_plan = None if not masses else (np.array(list(masses), dtype=np.int64),
                                         np.array([c[0] for c in masses.values()], dtype=np.int64),
                                         np.array([c[3] for c in masses.values()]))
    bodies = {b: c for b, c in bodies.items() if b not in masses}
    plan = {"world": world, "bodies": bodies, "masses": mass_plan, "arrays": arrays, "other": other}
    resolved.__dict__["_plan"] = plan
    return plan


def apply(world: World, resolved: Resolved, values: Array, seed: int = 0, base=None) -> World:
    """The world with every resolved parameter applied at its drawn value (values (d,)); `base` (a
    robodyn.randomisation.identified.Realisation) replaces the nominal inertias and joint friction
    first. Only what changes is copied; the model is patched (patched_model), not rebuilt."""
    m = world.model
    plan = _plan(resolved, world)
    array = np.asarray(values, dtype=float)
    values = array.tolist()
    changed: dict = {}
    if base is not None:
        changed["inertial"] = np.array(base.inertial, dtype=float)
        if base.viscous is not None:
            changed["viscous"] = np.array(base.viscous, dtype=float)
            changed["coulomb"] = np.array(base.coulomb, dtype=float)
    if plan["masses"] is not None:
        phi = changed.setdefault("inertial", m.inertial.copy())
        b, cols, modes = plan["masses"]
        m0, v = phi[b, 0], array[cols]
        mass = np.where(modes == "scale", m0 * v, np.where(modes == "add", m0 + v, v + 0.0 * m0))
        phi[b] *= (mass / m0)[:, None]
    if plan["bodies"]:
        phi = changed.setdefault("inertial", m.inertial.copy())
        for b, changes in plan["bodies"].items():
            phi[b] = _moved_body(phi[b], [(head, key, mode, values[j]) for j, head, key, mode in changes])
    limits = world.torque_limits
    for j, head, dof, mode, nominal in plan["arrays"]:
        if head == "torque_limit":
            if limits is world.torque_limits:
                limits = np.array(m.effort_limit if limits is None else limits, dtype=float)
            limits[dof] = _combine(mode, nominal, values[j])
        else:
            if head not in changed:
                changed[head] = getattr(m, head).copy()
            changed[head][dof] = _combine(mode, nominal, values[j])
    out: dict = {"seed": seed}
    if plan["other"]:
        out.update(_apply_other(world, plan["other"], values, changed))
    noise = out.pop("_noise", None) or ((world.noise.q, world.noise.v) if world.noise is not None else (0.0, 0.0))
    noise = SensorNoise(noise[0], noise[1], seed) if noise[0] or noise[1] else None  # each world its own stream
    model = patched_model(m, **changed) if changed else m
    new = object.__new__(World)  # dataclasses.replace without re-running __init__ (World has no checks)
    new.__dict__.update({k: v for k, v in world.__dict__.items() if k != "plant"})
    new.__dict__.update(model=model, noise=noise, torque_limits=limits, **out)
    return new


def _apply_other(world: World, other: list, values: list, changed: dict) -> dict:
    """The world fields that parameters other than inertias and per-dof arrays change."""
    m = world.model
    geoms = {g.name: g for g in m.geometries} if any(head == "geometry" for _, _, head, *_ in other) else None
    sizes: dict[str, list] = {}
    law_changes: dict[str, float] = {}
    q0 = np.array(world.q0, dtype=float)
    payload, rigid_law, latency = world.payload, world.rigid_contact, world.latency
    noise_q, noise_v = (world.noise.q, world.noise.v) if world.noise is not None else (0.0, 0.0)
    yaw: dict[int, float] = {}
    data = dict(world.data)
    gravity = None
    for j, n, head, rest, mode, nominal in other:
        x = _combine(mode, nominal, values[j])
        if head == "payload":
            if n == "payload.mass":
                payload = Payload(payload.frame, x, payload.com)
            else:
                com = list(payload.com)
                com[AXES.index(rest[-1])] = x
                payload = replace(payload, com=tuple(com))
        elif head == "geometry" and ".size." in rest:
            gname, label = rest.split(".size.", 1)
            g = geoms[gname]
            sizes.setdefault(gname, list(g.size))[SIZE_LABELS[g.kind].index(label)] = x
        elif head == "geometry":
            gname, key = rest.rsplit(".", 1)
            geoms[gname] = replace(geoms[gname], **{"friction" if key == "mu" else key: x})
        elif n == "contact.restitution":
            rigid_law = replace(world.rigid_law, restitution=x)
        elif head == "contact":
            law_changes[rest] = x
        elif head == "pose":
            body, axis = rest.rsplit(".", 1)
            b = m.body_id(body)
            if axis == "yaw":
                yaw[b] = x
            else:
                q0[int(m.q_index[b]) + AXES.index(axis)] = x
        elif head == "noise":
            noise_q, noise_v = (x, noise_v) if rest == "q" else (noise_q, x)
        elif head == "latency":
            latency = int(round(x))
        elif head == "gravity":
            gravity = m.gravity.copy() if gravity is None else gravity
            gravity[AXES.index(rest)] = x
        elif head == "scenario":
            data[rest] = x
    for gname, size in sizes.items():
        geoms[gname] = replace(geoms[gname], size=tuple(size))
    for b, angle in yaw.items():
        qi = int(m.q_index[b]) + 3
        q0[qi:qi + 4] = _yawed(q0[qi:qi + 4], angle)
    if gravity is not None:
        changed["gravity"] = gravity
    if geoms is not None:
        changed["geometries"] = tuple(geoms[g.name] for g in m.geometries)
    law = replace(world.contact, **law_changes) if world.contact is not None and law_changes else world.contact
    return {"q0": q0, "contact": law, "payload": payload, "latency": latency, "data": data,
            "rigid_contact": rigid_law, "_noise": (noise_q, noise_v)}


@lru_cache(maxsize=256)
def _theta(phi_bytes: bytes) -> Array:
    theta = log_cholesky(np.frombuffer(phi_bytes))
    theta.flags.writeable = False
    return theta


def _moved_body(phi: Array, changes: list) -> Array:
    """One body's parameters after mass / com / inertia changes in log-Cholesky coordinates."""
    if all(head == "mass" for head, *_ in changes):  # alpha alone scales the pseudo-inertia: phi x m'/m
        mass = float(phi[0])
        for _, _, mode, v in changes:
            mass = _combine(mode, float(phi[0]), v)
        return phi * (mass / float(phi[0]))
    theta = _theta(np.ascontiguousarray(phi).tobytes()).copy()
    ell = length_scale(theta)
    for head, key, mode, v in changes:
        if head == "mass":
            theta[0] = 0.5 * math.log(_combine(mode, float(phi[0]), v))
        elif head == "com":
            k = 7 + AXES.index(key)
            theta[k] = _combine(mode, theta[k], v)
        else:
            k = 1 + SHAPE_COORDINATES.index(key)
            theta[k] += v * (ell if key.startswith("s") else 1.0)
    return from_log_cholesky(theta)


def _yawed(quat: Array, angle: float) -> Array:
    """Quaternion (x, y, z, w) rotated by `angle` (rad) about the world z axis."""
    from scipy.spatial.transform import Rotation

    return (Rotation.from_euler("z", angle) * Rotation.from_quat(quat)).as_quat()
