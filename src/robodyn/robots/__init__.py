"""Built-in robots: panda, ur5, puma560, planar2, and generated chains and trees.

    model = robodyn.load("panda")        # or a URDF path
    arm = robodyn.robots.chain(30)       # 30-joint serial chain for scaling studies

Sources and licences of the robot data: robots/data/SOURCES.md.
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import DataError, suggest
from ..model.builder import ModelBuilder
from ..model.inertia import parameters_from_inertia, transform_parameters
from ..model.model import Model

_DATA = resources.files(__package__) / "data"

#: named configurations of the URDF robots (rad)
_CONFIGURATIONS = {
    "panda": {"home": [0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4]},
    "ur5": {"home": [0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0]},
}


URDF_ROBOTS = {"panda": "panda.urdf", "ur5": "ur5.urdf"}


def _urdf_robot(name: str, **options) -> Model:
    """A built-in URDF robot (options as load_urdf) with its named configurations that fit its nq."""
    from ..io.urdf import load_urdf

    model = load_urdf(str(_DATA / URDF_ROBOTS[name]), **options)
    named = {k: np.array(v) for k, v in _CONFIGURATIONS.get(name, {}).items() if len(v) == model.nq}
    return model.replace(named_configurations=named)


@lru_cache(maxsize=None)
def panda() -> Model:
    """Franka Emika Panda (7 DoF), hand and closed fingers lumped into panda_link7; tool frame panda_hand_tcp."""
    return _urdf_robot("panda")


@lru_cache(maxsize=None)
def ur5() -> Model:
    """Universal Robots UR5 (6 DoF); tool frame tool0."""
    return _urdf_robot("ur5")


def puma560_data() -> dict:
    """The PUMA 560 parameter table (see data/SOURCES.md)."""
    return json.loads((_DATA / "puma560.json").read_text())


@lru_cache(maxsize=None)
def puma560(convention: str = "standard") -> Model:
    """PUMA 560 from its standard DH table (or the equivalent modified table), AKB 1986 inertias.

    Link 1 has no mass and a degenerate inertia in the published table; the model keeps it
    (the dynamics evaluate any parameter vector), so :meth:`Model.validate` reports it.
    """
    from ..io.dh import model_from_dh

    data = puma560_data()
    std = data["standard_dh"]
    phi = []
    for m, c, (ixx, iyy, izz, ixy, iyz, ixz) in zip(data["mass"], data["com"], data["inertia_com_xx_yy_zz_xy_yz_xz"]):
        phi.append(parameters_from_inertia(m, c, np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])))
    G = np.array(data["gear_ratio_G"])
    limits = np.radians(data["qlim_deg"])
    extra = [
        {"lower": lo, "upper": hi, "armature": jm * g * g, "viscous": b * g * g,
         "coulomb": abs(g) * (abs(tp) + abs(tn)) / 2}
        for (lo, hi), jm, g, b, (tp, tn) in zip(limits, data["motor_inertia_Jm"], G, data["motor_viscous_B"],
                                                 data["motor_coulomb_Tc_pos_neg"])
    ]
    if convention == "standard":
        rows = [dict(r, **e) for r, e in zip(std, extra)]
    elif convention == "modified":
        rows, prev = [], {"a": 0.0, "alpha": 0.0}
        for k, (r, e) in enumerate(zip(std, extra)):
            rows.append(dict(a=prev["a"], alpha=prev["alpha"], d=r["d"], theta=r["theta"], **e))
            prev = r
            # standard frame k = modified frame k * Tx(a_k) Rx(alpha_k)
            ca, sa = np.cos(r["alpha"]), np.sin(r["alpha"])
            R = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
            phi[k] = transform_parameters(phi[k], R, np.array([r["a"], 0.0, 0.0]))
        last = std[-1]
        tool = np.eye(4)
        ca, sa = np.cos(last["alpha"]), np.sin(last["alpha"])
        tool[:3, :3] = [[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]]
        tool[0, 3] = last["a"]
    else:
        raise DataError(f"PUMA 560 convention must be 'standard' or 'modified', got {convention!r}")
    model = model_from_dh(rows, convention, inertial_parameters=np.array(phi), name="puma560",
                          tool=None if convention == "standard" else tool, check_inertia=False)
    named = {k: np.array(v) for k, v in data["named_configurations"].items()}
    return model.replace(named_configurations=named)


def planar2(l1: float = 1.0, l2: float = 1.0, m1: float = 1.0, m2: float = 1.0, lc1: float | None = None,
            lc2: float | None = None, I1: float | None = None, I2: float | None = None,
            gravity: float = 9.81) -> Model:
    """Two-link planar arm in the vertical x-y plane (gravity along -y), joints about z.

    Link i has length li, mass mi, centre of mass at lci along its x axis (default li / 2) and
    inertia Ii about its centre of mass and the z axis (default mi li^2 / 12, a thin rod).
    Frames: "link1", "link2", "tool" (the tip of link 2).
    """
    lc1 = l1 / 2 if lc1 is None else lc1
    lc2 = l2 / 2 if lc2 is None else lc2
    I1 = m1 * l1**2 / 12 if I1 is None else I1
    I2 = m2 * l2**2 / 12 if I2 is None else I2
    b = ModelBuilder("planar2", gravity=(0.0, -gravity, 0.0))
    b.add_link("base")
    for k, (l_prev, m, lc, I) in enumerate(((0.0, m1, lc1, I1), (l1, m2, lc2, I2)), start=1):
        # a rod along x: tiny inertia about its own axis keeps the tensor positive definite
        b.add_link(f"link{k}", mass=m, com=(lc, 0.0, 0.0), inertia=np.diag([1e-6 * max(I, 1e-9), I, I]))
        origin = np.eye(4)
        origin[0, 3] = l_prev
        b.add_joint(f"joint{k}", "revolute", "base" if k == 1 else "link1", f"link{k}", origin=origin, axis=(0, 0, 1))
    tip = np.eye(4)
    tip[0, 3] = l2
    b.add_frame("tool", "link2", tip)
    return b.build()


def chain(n: int, link_length: float | None = None, mass: float = 1.0, axes: str = "zyx") -> Model:
    """Serial chain of n revolute joints (axes cycling through `axes`), links along z.

    Each link is a uniform rod of length link_length (default max(1/n, 0.05) m) and mass
    `mass`; frames "link1".."linkn" and "tool" at the tip.
    """
    if int(n) < 1:
        raise DataError(f"a chain needs at least one joint, got n={n}")
    n = int(n)
    L = max(1.0 / n, 0.05) if link_length is None else float(link_length)
    unit = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}
    b = ModelBuilder(f"chain{n}")
    b.add_link("base")
    r = 0.02
    rod = np.diag([mass * (3 * r * r + L * L) / 12, mass * (3 * r * r + L * L) / 12, mass * r * r / 2])
    for k in range(1, n + 1):
        b.add_link(f"link{k}", mass=mass, com=(0.0, 0.0, L / 2), inertia=rod)
        origin = np.eye(4)
        origin[2, 3] = 0.0 if k == 1 else L
        b.add_joint(f"joint{k}", "revolute", "base" if k == 1 else f"link{k - 1}", f"link{k}", origin=origin,
                    axis=unit[axes[(k - 1) % len(axes)]], lower=-np.pi, upper=np.pi)
    tip = np.eye(4)
    tip[2, 3] = L
    b.add_frame("tool", f"link{n}", tip)
    return b.build()


def tree(n: int, branching: int = 2, seed: int | np.random.Generator | None = None) -> Model:
    """Branched tree of n revolute bodies; body k's parent is body (k - 1) // branching.

    Without a seed, geometry and inertias are regular; with a seed, joint placements, axes and
    inertias are random (physically valid), for tests.
    """
    if int(n) < 1 or int(branching) < 1:
        raise DataError(f"a tree needs n >= 1 and branching >= 1, got n={n}, branching={branching}")
    rng = np.random.default_rng(seed)
    b = ModelBuilder(f"tree{n}x{branching}")
    b.add_link("base")
    for k in range(1, n + 1):
        parent = "base" if k == 1 else f"link{(k - 2) // branching + 1}"
        origin = np.eye(4)
        if seed is None:
            axis = (0.0, 0.0, 1.0) if k % 2 else (0.0, 1.0, 0.0)
            origin[:3, 3] = (0.1 * ((k - 1) % branching), 0.0, 0.0 if k == 1 else 0.2)
            phi = parameters_from_inertia(1.0, (0.0, 0.0, 0.1), np.diag([0.004, 0.004, 0.001]))
        else:
            from ..model.spatial import so3_exp

            axis = rng.normal(size=3)
            origin[:3, :3] = so3_exp(rng.normal(size=3))
            origin[:3, 3] = rng.uniform(-0.3, 0.3, 3)
            phi = random_inertial_parameters(rng)
        b.add_link(f"link{k}", phi)
        b.add_joint(f"joint{k}", "revolute", parent, f"link{k}", origin=origin, axis=axis, lower=-np.pi, upper=np.pi)
    return b.build()


def random_inertial_parameters(seed: int | np.random.Generator | None = None) -> np.ndarray:
    """A physically valid random body: mass in [0.5, 3] kg, com within 0.2 m, a random inertia.

    seed: an int or a numpy Generator (drawn from, so successive calls differ).
    """
    from .._inputs import generator
    from ..model.spatial import so3_exp

    rng = generator(seed, "random_inertial_parameters")
    m = rng.uniform(0.5, 3.0)
    principal = rng.uniform(0.2, 1.0, 3) * 0.05 * m
    principal = np.minimum(principal, (principal.sum() - principal) * 0.999)  # triangle inequality
    R = so3_exp(rng.normal(size=3))
    return parameters_from_inertia(m, rng.uniform(-0.2, 0.2, 3), R @ np.diag(principal) @ R.T)


BUILTIN = {"panda": panda, "ur5": ur5, "puma560": puma560, "planar2": planar2}


def load(name_or_path: str | Path, **options) -> Model:
    """A built-in robot by name (panda, ur5, puma560, planar2, chainN, e.g. chain30), a scene
    (box_on_plane, box_stack, box_pile, panda_push), or a URDF or MJCF path.

    Options go to the loader: URDF options (floating_base, lock, ...) for the URDF robots and
    paths, the generator's arguments for the others.
    """
    key = str(name_or_path)
    if key in URDF_ROBOTS and options:
        return _urdf_robot(key, **options)
    if key in BUILTIN:
        try:
            return BUILTIN[key](**options)
        except TypeError as e:
            raise DataError(f"robot {key!r} does not take options {sorted(options)}: {e}") from None
    if key.startswith("chain") and key[5:].isdigit():
        return chain(int(key[5:]), **options)
    if key in SCENES:
        return scene(key, **options)
    path = Path(key)
    if path.suffix.lower() in (".urdf", ".xml") or path.exists():
        if _is_mjcf(path):
            from ..io.mjcf import load_mjcf

            return load_mjcf(path, **options)
        from ..io.urdf import load_urdf

        return load_urdf(path, **options)
    raise DataError(suggest(key, list(BUILTIN) + list(SCENES) + ["chain<n>"], "robot or scene")
                     + " (or give a URDF or MJCF path)")


#: scenes for contact: the package's MJCF files and the scenes built in code (robots.scenes)
SCENES = ("box_on_plane", "box_stack", "box_pile", "panda_push")


def scene(name: str, **options) -> Model:
    """A built-in contact scene by name (see SCENES)."""
    if name == "panda_push":
        from .scenes import panda_push

        return panda_push(**options)
    from ..io.mjcf import load_mjcf

    return load_mjcf(str(_DATA / "scenes" / f"{name}.xml"), **options)


def _is_mjcf(path: Path) -> bool:
    """True for an existing file whose root element is <mujoco> (read from its first 4 kB)."""
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except OSError:
        return False
    return b"<mujoco" in head
