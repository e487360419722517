"""The guide's example scripts run (so they never rot) and the first page's figures are right.

Every examples/*.py not executed by another test runs here as `python examples/<name> <out>` would
run it, as __main__ with that argv and a temporary output folder, in this process (a subprocess
per script would add a Python start, an import of robodyn and a load of the compiled kernels to
each, about 40 s in all on the 2-core host); it must finish without an exception and write its
plot. The planning examples (plan_*.py) run in tests/test_planning.py and ilqr_panda.py in
tests/test_derivatives.py. The scripts run once per session, and each test checks its own result.

For examples/getting_started.py (the guide's first page) the printed figures are checked against
independent sources, Pinocchio on the same URDF and the two-link arm's closed form, and against
the output the page shows (docs/guide/getting-started.md), so that a new user gets what it says.
"""

from __future__ import annotations

import contextlib
import io
import re
import runpy
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
RUN_ELSEWHERE = {"plan_panda.py", "plan_push_box.py", "plan_arm_push.py", "ilqr_panda.py"}
SCRIPTS = sorted(p.name for p in EXAMPLES.glob("*.py") if not p.name.startswith("_") and p.name not in RUN_ELSEWHERE)
PLOTS = {name: name.removesuffix(".py") + ".png" for name in SCRIPTS}


@dataclass
class Run:
    """What a script did: 0 or 1, its printed output, and the traceback when it raised."""
    returncode: int
    stdout: str
    stderr: str


def run(name: str, out: Path) -> Run:
    """Run examples/<name> as __main__ with argv [name, out], matplotlib on Agg, its output captured."""
    import matplotlib

    matplotlib.use("Agg")
    stdout, argv, path = io.StringIO(), sys.argv, list(sys.path)
    sys.argv = [str(EXAMPLES / name), str(out)]
    sys.path.insert(0, str(EXAMPLES))  # as `python examples/<name>` puts the script's folder first
    try:
        with contextlib.redirect_stdout(stdout):
            runpy.run_path(str(EXAMPLES / name), run_name="__main__")
        return Run(0, stdout.getvalue(), "")
    except SystemExit as e:
        return Run(0 if e.code in (None, 0) else 1, stdout.getvalue(), f"SystemExit({e.code!r})")
    except Exception:
        return Run(1, stdout.getvalue(), traceback.format_exc())
    finally:
        sys.argv, sys.path[:] = argv, path
        import matplotlib.pyplot as plt

        plt.close("all")


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """{script: (its Run, output folder)}."""
    outs = {name: tmp_path_factory.mktemp(name.removesuffix(".py")) for name in SCRIPTS}
    return {name: (run(name, outs[name]), outs[name]) for name in SCRIPTS}


def test_every_example_is_run_by_some_test():
    tests = "".join(p.read_text() for p in Path(__file__).parent.glob("test_*.py") if p.name != "test_examples.py")
    for name in RUN_ELSEWHERE:
        assert name.removesuffix(".py") in tests, f"{name} is said to run elsewhere but no test names it"
    assert len(SCRIPTS) >= 8


@pytest.mark.parametrize("name", SCRIPTS)
def test_example_runs_and_writes_its_plot(name, results):
    proc, out = results[name]
    assert proc.returncode == 0, f"{name} exited {proc.returncode}:\n{proc.stderr[-3000:]}"
    plot = out / PLOTS[name]
    assert plot.exists() and plot.read_bytes()[:4] == b"\x89PNG", f"{name} wrote no {PLOTS[name]}"
    assert f"plot: {plot}" in proc.stdout


def figures(stdout: str) -> dict[str, np.ndarray]:
    """The lines `label: numbers` of a script's output, as {label: array}."""
    found = {}
    for line in stdout.splitlines():
        label, sep, rest = line.partition(": ")
        if sep and re.fullmatch(r"[-+0-9.e ]+", rest.strip()):
            found[label] = np.array(rest.split(), dtype=float)
    return found


def test_getting_started_prints_what_pinocchio_and_the_closed_form_give(results):
    pin = pytest.importorskip("pinocchio")
    proc, _ = results["getting_started.py"]
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = figures(proc.stdout)
    urdf = ROOT / "src" / "robodyn" / "robots" / "data" / "panda.urdf"
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    home = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])  # the page's "home"
    pin.framesForwardKinematics(model, data, home)
    tcp = model.getFrameId("panda_hand_tcp")
    J = pin.computeFrameJacobian(model, data, home, tcp, pin.LOCAL_WORLD_ALIGNED)

    np.testing.assert_array_equal(got["panda nq, nv"], [7, 7])
    # panda_link0 is bolted to the world: the moving mass is that of the bodies after the universe
    np.testing.assert_allclose(got["panda total mass (kg)"], sum(i.mass for i in model.inertias[1:]), atol=1e-4)
    np.testing.assert_allclose(got["tcp position (m)"], data.oMf[tcp].translation, atol=1e-5)
    np.testing.assert_allclose(got["manipulability sqrt(det(J J^T))"], np.sqrt(np.linalg.det(J @ J.T)), rtol=1e-5)
    np.testing.assert_allclose(got["gravity torques (N m)"], pin.computeGeneralizedGravity(model, data, home),
                               atol=1e-4)
    M = pin.crba(model, data, home)  # the URDF has no armature: robodyn's default M is the rigid body's
    np.testing.assert_allclose(got["mass matrix diagonal (kg m^2)"], np.diag(M), atol=1e-5)
    q1, q2 = 0.3, 0.5  # planar arm, l1 = l2 = 1 m
    tip = [np.cos(q1) + np.cos(q1 + q2), np.sin(q1) + np.sin(q1 + q2)]
    np.testing.assert_allclose(got["planar2 tip at (0.3, 0.5) rad (m)"], tip, atol=1e-6)


def test_getting_started_prints_what_its_page_shows(results):
    proc, _ = results["getting_started.py"]
    assert proc.returncode == 0, proc.stderr[-3000:]
    page = (ROOT / "docs" / "guide" / "getting-started.md").read_text()
    shown = re.search(r"```console\n\$ python examples/getting_started.py\n(.*?)```", page, re.S)
    assert shown, "docs/guide/getting-started.md shows no output of examples/getting_started.py"
    expected, got = figures(shown.group(1)), figures(proc.stdout)
    assert len(expected) >= 6 and set(expected) == set(got)
    for label, values in expected.items():  # the page prints 4 to 6 decimals
        np.testing.assert_allclose(got[label], values, rtol=1e-4, atol=2e-5, err_msg=label)
