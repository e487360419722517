"""The documentation site builds with warnings as errors, and documents every public name.

`mkdocs build --strict` (mkdocs.yml at the project root) fails on any warning: a broken link
between pages or to a heading, a missing page in the navigation, an API reference entry that
does not resolve. Then every name in the `__all__` of robodyn and of each public subpackage must
have an entry in the API reference (an HTML id `package.name`, or the defining module's path
for names documented where they are defined) and a docstring, read statically by griffe as the
site reads it; so must the public methods of the public classes.
"""

from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import robodyn

ROOT = Path(__file__).resolve().parent.parent
#: public namespace -> its API reference page (docs/reference/<page>.md)
PAGES = {"robodyn": "robodyn", "robodyn.control": "control", "robodyn.simulation": "simulation",
         "robodyn.contact": "contact", "robodyn.identification": "identification",
         "robodyn.calibration": "calibration", "robodyn.randomisation": "randomisation",
         "robodyn.planning": "planning", "robodyn.viewer": "viewer", "robodyn.errors": "errors",
         "robodyn.robots": "robots"}
#: robodyn.robots has no __all__: its public names are these builders
ROBOTS = ["load", "panda", "ur5", "puma560", "planar2", "chain", "tree", "scene"]


def public_names(namespace: str) -> list[str]:
    """The namespace's __all__; for robodyn.errors (no __all__) every exception class it defines."""
    module = importlib.import_module(namespace)
    if namespace == "robodyn.robots":
        return ROBOTS
    if namespace == "robodyn.errors":
        return [n for n, o in vars(module).items()
                if isinstance(o, type) and issubclass(o, Exception) and o.__module__ == namespace]
    return list(module.__all__)


def defined_at(namespace: str, name: str) -> str:
    """The dotted path where `name` of `namespace` is defined (classes and functions), else namespace.name."""
    obj = getattr(importlib.import_module(namespace), name)
    module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    return f"{module}.{qualname}" if module and qualname and module.startswith("robodyn") else f"{namespace}.{name}"


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The site built by `mkdocs build --strict` into a temporary folder."""
    pytest.importorskip("mkdocs")
    out = tmp_path_factory.mktemp("site")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(out)], cwd=ROOT,
                          capture_output=True, text=True, timeout=600, env=dict(os.environ, NO_MKDOCS_2_WARNING="1"))
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{proc.stderr[-5000:]}"
    assert "WARNING" not in proc.stderr, proc.stderr[-5000:]
    return out


@pytest.fixture(scope="module")
def package():
    """robodyn as griffe reads it statically, as the API reference does."""
    griffe = pytest.importorskip("griffe")
    return griffe.load("robodyn", search_paths=[str(ROOT / "src")], resolve_aliases=True)


def test_the_site_builds_strictly_with_every_page(site):
    for page in ["index.html", "benchmarks.html", "conventions.html", "troubleshooting.html",
                 "guide/getting-started.html", "guide/planning.html", "howto/excitation-log.html"]:
        assert (site / page).exists(), page
    for png in (ROOT / "docs" / "images").glob("*.png"):
        assert png.stat().st_size < 150_000, f"{png.name} is {png.stat().st_size} bytes: keep page images small"


@pytest.mark.parametrize("namespace", sorted(PAGES))
def test_every_public_name_is_in_the_reference_with_a_docstring(namespace, site, package):
    html = (site / "reference" / f"{PAGES[namespace]}.html").read_text()
    ids = set(re.findall(r'id="([\w.]+)"', html))
    missing, undocumented = [], []
    for name in public_names(namespace):
        paths = {f"{namespace}.{name}", defined_at(namespace, name)}
        if not paths & ids:
            missing.append(name)
        obj = package[defined_at(namespace, name).removeprefix("robodyn.")]
        if not (obj.docstring and obj.docstring.value.strip()):
            undocumented.append(name)
    assert not missing, f"not in docs/reference/{PAGES[namespace]}.md: {missing}"
    assert not undocumented, f"{namespace}: no docstring: {undocumented}"


def test_public_methods_of_public_classes_have_docstrings(package):
    undocumented = []
    for namespace in PAGES:
        for name in public_names(namespace):
            obj = getattr(importlib.import_module(namespace), name)
            if not isinstance(obj, type):
                continue
            cls = package[defined_at(namespace, name).removeprefix("robodyn.")]
            for member_name, member in cls.all_members.items():
                if member_name.startswith("_") or member.is_alias or member.kind.value != "function":
                    continue
                if not (member.docstring and member.docstring.value.strip()) and not inherited_doc(obj, member_name):
                    undocumented.append(f"{cls.path}.{member_name}")
    assert not undocumented, f"public methods without a docstring: {sorted(set(undocumented))}"


def inherited_doc(cls: type, name: str) -> bool:
    """True when a robodyn base class documents the method `name` that `cls` overrides."""
    return any(name in vars(base) and getattr(vars(base)[name], "__doc__", None)
               for base in cls.__mro__[1:] if base.__module__.startswith("robodyn"))


# ------------------------------------------------------------------ the conventions page's equivalence tables
PANDA_URDF = ROOT / "src" / "robodyn" / "robots" / "data" / "panda.urdf"


def test_conventions_mujoco_rows():
    """docs/conventions.md, MuJoCo: mj_inverse and qacc with the passive damping (friction=True),
    mj_fullM, qfrc_bias, mj_jacBody as the aligned Jacobian, and the free joint's (w, x, y, z)
    quaternion and [world linear; body angular] velocity."""
    mujoco = pytest.importorskip("mujoco")
    model = robodyn.load("panda").with_armature(np.linspace(0.1, 0.4, 7))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the Panda's collision meshes are not written
        m = mujoco.MjModel.from_xml_string(model.to_mjcf(meshes="skip"))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    q, v, a, tau = model.random_configuration(seed=3), *rng.normal(size=(3, 7))
    d.qpos[:], d.qvel[:], d.qacc[:] = q, v, a
    mujoco.mj_inverse(m, d)
    np.testing.assert_allclose(d.qfrc_inverse, robodyn.inverse_dynamics(model, q, v, a, friction=True), atol=1e-9)
    d.qfrc_applied[:] = tau
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.qacc, robodyn.forward_dynamics(model, q, v, tau, friction=True), atol=1e-8)
    M = np.zeros((7, 7))
    mujoco.mj_fullM(m, d, M)
    np.testing.assert_allclose(M, robodyn.mass_matrix(model, q), atol=1e-10)
    np.testing.assert_allclose(d.qfrc_bias, robodyn.bias_torques(model, q, v), atol=1e-9)
    jacp, jacr = np.zeros((3, 7)), np.zeros((3, 7))
    mujoco.mj_jacBody(m, d, jacp, jacr, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "panda_link7"))
    np.testing.assert_allclose(np.vstack([jacp, jacr]), robodyn.frame_jacobian(model, q, "panda_link7", "aligned"),
                               atol=1e-12)

    box = robodyn.load("box_on_plane")
    mb = mujoco.MjModel.from_xml_path(str(ROOT / "src" / "robodyn" / "robots" / "data" / "scenes" / "box_on_plane.xml"))
    db = mujoco.MjData(mb)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    xyzw = np.r_[np.sin(0.35) * axis, np.cos(0.35)]
    q_rd = np.r_[0.1, 0.2, 0.3, xyzw]
    v_rd = rng.normal(size=6)  # body twist [linear; angular], body axes
    R = robodyn.frame_pose(box, q_rd, "box")[:3, :3]
    db.qpos[:] = np.r_[q_rd[:3], xyzw[3], xyzw[:3]]  # MuJoCo: scalar first
    db.qvel[:] = np.r_[R @ v_rd[:3], v_rd[3:]]  # MuJoCo: linear velocity in world axes, angular in body axes
    mujoco.mj_forward(mb, db)
    body = mujoco.mj_name2id(mb, mujoco.mjtObj.mjOBJ_BODY, "box")
    np.testing.assert_allclose(db.xmat[body].reshape(3, 3), R, atol=1e-12)
    mujoco.mj_energyVel(mb, db)
    assert db.energy[1] == pytest.approx(robodyn.kinetic_energy(box, q_rd, v_rd), rel=1e-12)


def test_conventions_pinocchio_rows():
    """docs/conventions.md, Pinocchio: the regressor's columns (armature=False), the parameter
    order, and the free flyer's configuration and velocity layout."""
    pin = pytest.importorskip("pinocchio")
    model, pm = robodyn.Model.from_urdf(PANDA_URDF), pin.buildModelFromUrdf(str(PANDA_URDF))
    pd = pm.createData()
    rng = np.random.default_rng(4)
    q, v, a = model.random_configuration(seed=4), *rng.normal(size=(2, 7))
    np.testing.assert_allclose(robodyn.joint_torque_regressor(model, q, v, a, armature=False),
                               pin.computeJointTorqueRegressor(pm, pd, q, v, a), atol=1e-10)
    np.testing.assert_allclose(model.inertial.ravel(),
                               np.concatenate([pm.inertias[i].toDynamicParameters() for i in range(1, pm.njoints)]),
                               atol=1e-12)
    floating = robodyn.Model.from_urdf(PANDA_URDF, floating_base=True)
    fm = pin.buildModelFromUrdf(str(PANDA_URDF), pin.JointModelFreeFlyer())
    qf = pin.randomConfiguration(fm, -np.ones(fm.nq), np.ones(fm.nq))  # quaternion (x, y, z, w) in both
    vf, af = rng.normal(size=(2, fm.nv))  # free-flyer velocity: body twist [linear; angular] in both
    np.testing.assert_allclose(robodyn.inverse_dynamics(floating, qf, vf, af), pin.rnea(fm, fm.createData(), qf, vf, af),
                               atol=1e-9)
