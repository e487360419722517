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
| contact.stiffness, contact.damping | N/m, N s/m | scale | > 0, >= 0 |
| pose.<free body>.x/y/z/yaw | m, rad | add | |
| noise.q, noise.v | rad, rad/s (std) | set | >= 0 |
| latency | whole control steps | set | integer >= 0 |
| torque_limit.<joint> | N m | scale | > 0 |
| gravity.x/y/z | m/s^2 | add | |
| scenario.<key> | the scenario's (e.g. scenario.incline, rad) | set | |

Mass, centre of mass and inertia move in log-Cholesky coordinates (robodyn.randomisation.sampling),
so every sampled body is physical. Restitution and geometry sizes are not randomised yet.
"""

from __future__ import annotations

import fnmatch
import math
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from ..contact.soft import SoftContact
from ..model.joints import FREE
from ..model.model import Model
from ..simulation.simulator import SensorNoise
from .sampling import SHAPE_COORDINATES, from_log_cholesky, length_scale, log_cholesky
from .spec import Parameter, Resolved, Spec, SpecError

Array = np.ndarray
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Kind:
    default_mode: str
    unit: str
    low: float = -math.inf  # the domain's lower bound
    open_low: bool = False  # domain excludes `low` itself
    modes: tuple[str, ...] = ("scale", "add", "set")
    integer: bool = False


KINDS = {
    "mass": Kind("scale", "kg", 0.0, True), "com": Kind("add", "m"), "inertia": Kind("add", "", modes=("add",)),
    "payload.mass": Kind("set", "kg", 0.0), "payload.com": Kind("set", "m"),
    "viscous": Kind("add", "N m s/rad", 0.0), "coulomb": Kind("add", "N m", 0.0), "armature": Kind("add", "kg m^2", 0.0),
    "geometry.mu": Kind("set", "", 0.0), "geometry.stiffness": Kind("scale", "N/m", 0.0, True),
    "geometry.damping": Kind("scale", "N s/m", 0.0), "contact.stiffness": Kind("scale", "N/m", 0.0, True),
    "contact.damping": Kind("scale", "N s/m", 0.0), "pose": Kind("add", "m or rad"),
    "noise": Kind("set", "rad or rad/s", 0.0), "latency": Kind("set", "control steps", 0.0, integer=True),
    "torque_limit": Kind("scale", "N m", 0.0, True), "gravity": Kind("add", "m/s^2"),
    "scenario": Kind("set", "scenario units"),
}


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
    rigid: bool = False  # hook: run with robodyn.RigidContact instead of `contact` (contact part 2)
    seed: int = 0
    data: dict = field(default_factory=dict)

    @property
    def plant(self) -> Model:
        if self.payload is None or self.payload.mass <= 0:
            return self.model
        return self.model.with_payload(self.payload.frame, self.payload.mass, self.payload.com)

    def contact_law(self):
        """The contact law to simulate with: `contact`, or a rigid law when `rigid` is set."""
        if not self.rigid:
            return self.contact
        try:
            from ..contact import RigidContact
        except ImportError:
            raise SpecError("rigid contact (contact part 2) is not available in this robodyn") from None
        return RigidContact()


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
    if ends[0] == ends[1] == nominal:
        raise SpecError(f"{where} changes nothing" + (": scaling a nominal 0; use mode add or set" if
                                                    mode == "scale" and nominal == 0 else ""))


def apply(world: World, resolved: Resolved, values: Array, seed: int = 0) -> World:
    """The world with every resolved parameter applied at its drawn value (values (d,))."""
    m = world.model
    bodies: dict[str, list] = {}
    phi = m.inertial.copy()
    dofs = _joint_dofs(m)
    viscous, coulomb, armature = m.viscous.copy(), m.coulomb.copy(), m.armature.copy()
    limits = (m.effort_limit if world.torque_limits is None else world.torque_limits).copy()
    gravity = m.gravity.copy()
    geoms = {g.name: g for g in m.geometries}
    law = world.contact
    law_changes: dict[str, float] = {}
    q0 = np.array(world.q0, dtype=float)
    payload = world.payload
    noise = world.noise or SensorNoise()
    noise_q, noise_v, latency = noise.q, noise.v, world.latency
    yaw: dict[int, float] = {}
    data = dict(world.data)
    nominal = resolved.nominal or nominal_values(world)
    for n, mode, v in zip(resolved.names, resolved.modes, values):
        v = float(v)
        head, rest = n.split(".", 1) if "." in n else (n, "")
        if head in ("mass", "com", "inertia"):
            body = rest.split(".", 1)[0] if head == "mass" else rest.rsplit(".", 1)[0]
            bodies.setdefault(body, []).append((head, rest.rsplit(".", 1)[-1], mode, v))
            continue
        x = _combine(mode, nominal[n], v)
        if head == "payload":
            com = list(payload.com)
            if n == "payload.mass":
                payload = replace(payload, mass=x)
            else:
                com[AXES.index(rest[-1])] = x
                payload = replace(payload, com=tuple(com))
        elif head in ("viscous", "coulomb", "armature", "torque_limit"):
            {"viscous": viscous, "coulomb": coulomb, "armature": armature, "torque_limit": limits}[head][dofs[rest]] = x
        elif head == "geometry":
            gname, key = rest.rsplit(".", 1)
            geoms[gname] = replace(geoms[gname], **{"friction" if key == "mu" else key: x})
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
            gravity[AXES.index(rest)] = x
        elif head == "scenario":
            data[rest] = x
    for body, changes in bodies.items():
        b = m.body_id(body)
        phi[b] = _moved_body(phi[b], changes)
    for b, angle in yaw.items():
        qi = int(m.q_index[b]) + 3
        q0[qi:qi + 4] = _yawed(q0[qi:qi + 4], angle)
    model = m.replace(inertial=phi, viscous=viscous, coulomb=coulomb, armature=armature, gravity=gravity,
                      geometries=tuple(geoms[g.name] for g in m.geometries))
    if law is not None and law_changes:
        law = replace(law, **law_changes)
    noise_out = SensorNoise(noise_q, noise_v, seed) if (noise_q or noise_v) else None
    return replace(world, model=model, q0=q0, contact=law, payload=payload, noise=noise_out, latency=latency,
                   torque_limits=limits, seed=seed, data=data)


@lru_cache(maxsize=256)
def _theta(phi_bytes: bytes) -> Array:
    theta = log_cholesky(np.frombuffer(phi_bytes))
    theta.flags.writeable = False
    return theta


def _moved_body(phi: Array, changes: list) -> Array:
    """One body's parameters after mass / com / inertia changes in log-Cholesky coordinates."""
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
