"""robodyn.viewer: self-contained HTML replays.

The first half checks the Python side (input errors, meshes, decimation, the command line); the
second opens pages in headless Chromium (Debian's package, which `make test` installs through
tools/chromium.sh) and checks them as a person would: screenshots at two times differ where the
robot is, no console errors and no network requests, the slider seeks, contacts show, and the
frame time of a 10 s run at 1 kHz is measured and printed (no wall-clock assert). One browser
serves the module; screenshots are kept in out/viewer-tests/ for a look.
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import struct
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import robodyn
from robodyn import DataError
from robodyn.simulation import Trajectory
from robodyn.viewer import ViewerWarning, animate, read_mesh, scene_geometry
from robodyn.viewer.frames import sample_indices

ROOT = Path(__file__).resolve().parents[1]
# the built-in robots ship no meshes: every replay of them says so (test_urdf_visual_meshes... checks the warning)
pytestmark = pytest.mark.filterwarnings(r"ignore:robodyn\.viewer. 9 mesh file:robodyn.viewer.scene.ViewerWarning")
SHOTS = ROOT / "out" / "viewer-tests"


def run_of(model, t, q, q_des=None, controller="synthetic") -> Trajectory:
    nan = np.full((len(t), model.nv), np.nan)
    return Trajectory(t, q, nan, nan, nan, nan if q_des is None else q_des, nan, nan, model.velocity_names, controller,
                      {"model": model.name}, model.configuration_names)


def panda_run(duration: float, rate: float = 1000.0) -> Trajectory:
    """A smooth synthetic Panda motion sampled at `rate` Hz, its reference 0.05 rad away."""
    m = robodyn.load("panda")
    t = np.arange(int(round(duration * rate)) + 1) / rate
    shape = np.array([1.0, 0.5, 0.4, 0.7, 1.0, 0.8, 1.0])
    q = m.named_configurations["home"] + 0.7 * np.sin(2 * np.pi * t / duration)[:, None] * shape
    return run_of(m, t, q, q + 0.05)


def page_data(path: Path) -> dict:
    text = path.read_text()
    blob = re.search(r'<script type="application/json" id="robodyn-data">(.*?)</script>', text, re.S).group(1)
    return json.loads(blob)


def decoded(a: dict) -> np.ndarray:
    import base64

    return np.frombuffer(base64.b64decode(a["b64"]), dtype={"f32": "<f4", "i32": "<i4", "u32": "<u4"}[a["dtype"]])


# ---------------------------------------------------------------------- input errors
def test_a_run_of_another_model_is_a_named_error(tmp_path):
    run = panda_run(0.2)
    with pytest.raises(DataError, match=r"7 configuration coordinates, model 'ur5' has nq = 6"):
        animate(robodyn.load("ur5"), run, tmp_path / "a.html")
    ur5, puma = robodyn.load("ur5"), robodyn.load("puma560")
    t = np.linspace(0, 0.1, 5)
    with pytest.raises(DataError, match="another model"):  # same nq, other joints
        animate(puma, run_of(ur5, t, np.zeros((5, 6))), tmp_path / "b.html")
    with pytest.raises(DataError, match=r"\.html"):
        animate(robodyn.load("panda"), run, tmp_path / "c.png")
    assert not any(tmp_path.iterdir())


def test_trajectory_animate_finds_a_builtin_model_or_asks_for_one(tmp_path):
    run = panda_run(0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ViewerWarning)
        out = run.animate(tmp_path / "run.html")
    assert out.stat().st_size > 500_000  # three.js is inlined
    run.meta = {"model": "not_a_robot"}
    with pytest.raises(DataError, match="pass it"):
        run.animate(tmp_path / "x.html")


# ---------------------------------------------------------------------- meshes
def _binary_stl(path: Path, triangles: np.ndarray) -> None:
    with open(path, "wb") as f:
        f.write(b"\0" * 80 + struct.pack("<I", len(triangles)))
        for tri in triangles:
            f.write(struct.pack("<3f", 0, 0, 1) + tri.astype("<f4").tobytes() + b"\0\0")


DAE = """<?xml version="1.0"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
 <asset><unit meter="0.001"/><up_axis>Y_UP</up_axis></asset>
 <library_geometries><geometry id="g"><mesh>
  <source id="p"><float_array id="pa" count="12">0 0 0 100 0 0 100 100 0 0 100 0</float_array>
   <technique_common><accessor source="#pa" count="4" stride="3"/></technique_common></source>
  <vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
  <polylist count="1"><input semantic="VERTEX" source="#v" offset="0"/><input semantic="NORMAL" source="#p" offset="1"/>
   <vcount>4</vcount><p>0 0 1 1 2 2 3 3</p></polylist>
 </mesh></geometry></library_geometries>
 <library_visual_scenes><visual_scene id="s"><node><translate>0 0 50</translate><instance_geometry url="#g"/></node>
 </visual_scene></library_visual_scenes>
</COLLADA>"""


def test_mesh_readers(tmp_path):
    tri = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 1], [1, 0, 1], [0, 1, 1]]], dtype=float)
    _binary_stl(tmp_path / "a.stl", tri)
    m = read_mesh(tmp_path / "a.stl")
    assert m.triangles.shape == (2, 3) and np.allclose(m.vertices[m.triangles[1]], tri[1])
    (tmp_path / "b.stl").write_text("solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 2 0 0\n"
                                    "   vertex 0 3 0\n  endloop\n endfacet\nendsolid x\n")
    assert np.allclose(read_mesh(tmp_path / "b.stl").vertices.max(axis=0), [2, 3, 0])
    (tmp_path / "c.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1 4//1\nf -4 -3 -2\n")
    m = read_mesh(tmp_path / "c.obj")
    assert m.triangles.tolist() == [[0, 1, 2], [0, 2, 3], [0, 1, 2]]
    (tmp_path / "d.dae").write_text(DAE)
    m = read_mesh(tmp_path / "d.dae")
    # millimetres to metres, the node's translation, then y up turned to z up: (x, y, z) -> (x, -z, y)
    assert m.triangles.shape == (2, 3)
    assert np.allclose(m.vertices, [[0, -0.05, 0], [0.1, -0.05, 0], [0.1, -0.05, 0.1], [0, -0.05, 0.1]], atol=1e-7)
    (tmp_path / "e.obj").write_text("v 0 0 0\nf 1 x 2\n")
    with pytest.raises(DataError, match=r"e\.obj':2: malformed 'f' line"):
        read_mesh(tmp_path / "e.obj")


URDF = """<robot name="two">
 <material name="blue"><color rgba="0.2 0.3 0.9 1"/></material>
 <link name="base"><visual><geometry><mesh filename="package://two/meshes/base.stl"/></geometry></visual></link>
 <link name="upper"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  <visual><origin xyz="0 0 0.25"/><geometry><mesh filename="meshes/upper.obj" scale="1 1 2"/></geometry><material name="blue"/></visual>
 </link>
 <link name="lower"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  <visual><geometry><mesh filename="package://two/meshes/lower.dae"/></geometry></visual>
  <visual><geometry><mesh filename="package://two/meshes/gone.stl"/></geometry></visual>
 </link>
 <link name="tip"><inertial><mass value="0.5"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
 <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
  <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
 <joint name="j2" type="revolute"><parent link="upper"/><child link="lower"/><origin xyz="0 0 0.5"/><axis xyz="0 1 0"/>
  <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
 <joint name="j3" type="revolute"><parent link="lower"/><child link="tip"/><origin xyz="0 0 0.4"/><axis xyz="0 1 0"/>
  <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
</robot>"""


def two_link_package(root: Path) -> Path:
    """A package two/ with urdf/two.urdf and three of its four meshes (gone.stl is missing)."""
    meshes = root / "two" / "meshes"
    meshes.mkdir(parents=True)
    (root / "two" / "urdf").mkdir()
    box = np.array([[[-0.1, -0.1, 0], [0.1, -0.1, 0], [0, 0.1, 0.1]], [[-0.1, -0.1, 0], [0, 0.1, 0.1], [0.1, -0.1, 0]]])
    _binary_stl(meshes / "base.stl", box)
    (meshes / "upper.obj").write_text("v -0.03 -0.03 -0.12\nv 0.03 -0.03 -0.12\nv 0 0.03 0.12\nv 0 0 0.12\nf 1 2 3\nf 1 3 4\n")
    (meshes / "lower.dae").write_text(DAE)
    urdf = root / "two" / "urdf" / "two.urdf"
    urdf.write_text(URDF)
    return urdf


def test_urdf_visual_meshes_load_and_missing_ones_are_named(tmp_path):
    model = robodyn.Model.from_urdf(two_link_package(tmp_path))
    with pytest.warns(ViewerWarning, match=r"1 mesh file.*gone\.stl \(visual of link 'lower'") as record:
        geo = scene_geometry(model)
    assert len(record) == 1 and "base.stl" not in str(record[0].message)
    assert record[0].filename == __file__  # attributed to the caller, not to robodyn
    meshes = {s.name: s for s in geo.shapes if s.kind == "mesh"}
    assert sorted(meshes) == ["base visual", "lower visual", "upper visual"]
    up = meshes["upper visual"]
    assert up.colour == pytest.approx((0.2, 0.3, 0.9)) and np.isclose(up.mesh.vertices[:, 2].max(), 0.24)  # scale 2
    assert np.allclose(up.placement[:3, 3], [0, 0, 0.25])
    # 'lower' lost a mesh: it keeps its capsule from its origin to its child's; 'upper' is drawn, no capsule
    sk = geo.skeleton
    seg_bodies = {(sk.points[a][0], sk.points[b][0]) for a, b in sk.segments}
    lower, tip = model.body_id("lower"), model.body_id("tip")
    assert (lower, tip) in seg_bodies and all(model.body_id("upper") not in s for s in seg_bodies)


# ---------------------------------------------------------------------- decimation and budget
def test_sample_indices_keep_the_frame_rate_and_the_last_sample():
    t = np.arange(10001) * 1e-3
    i = sample_indices(t, 30.0)
    assert len(i) == 301 and i[-1] == 10000  # 0, 1/30, ..., 10 s: the last one is the last sample
    assert np.allclose(np.diff(t[i]), 1 / 30, atol=1e-3)  # within a sample step


def test_a_minute_at_1khz_fits_the_budget_and_a_small_budget_lowers_the_frame_rate(tmp_path):
    run = panda_run(60.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ViewerWarning)
        out = animate(robodyn.load("panda"), run, tmp_path / "minute.html")
    size = out.stat().st_size
    data = page_data(out)
    assert size <= 20e6 and len(decoded(data["times"])) == 1801
    assert "shown at 30 fps, 1801 frames" in data["subtitle"]
    # the end-effector path and its reference (the reference is 0.05 rad away on every joint)
    assert data["ee"]["name"] == "panda_hand_tcp"
    path, ref = decoded(data["ee"]["path"]).reshape(-1, 3), decoded(data["ee"]["reference"]).reshape(-1, 3)
    tcp = robodyn.frame_pose(robodyn.load("panda"), run.q[0], "panda_hand_tcp")[:3, 3]
    assert np.allclose(path[0], tcp, atol=1e-6)
    gap = np.linalg.norm(path - ref, axis=1)
    assert 0.01 < gap.min() and gap.max() < 0.3
    with pytest.warns(ViewerWarning, match=r"decimated to (\d+(\.\d+)?) fps") as record:
        small = animate(robodyn.load("panda"), run, tmp_path / "small.html", max_bytes=size - 300_000)
    rate = float(re.search(r"decimated to ([\d.]+) fps", str(record[-1].message)).group(1))
    assert 1 <= rate < 30 and small.stat().st_size <= size - 300_000
    assert abs(len(decoded(page_data(small)["times"])) - 60 * rate) <= 2
    with pytest.raises(DataError, match="cannot fit"):
        animate(robodyn.load("panda"), run, tmp_path / "tiny.html", max_bytes=100_000)


def test_command_line_writes_the_replay(tmp_path, capsys):
    from robodyn.cli import main

    run = panda_run(0.5)
    run.save(tmp_path / "run.npz")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ViewerWarning)
        assert main(["animate", str(tmp_path / "run.npz"), "--model", "panda", "-o", str(tmp_path / "r.html"),
                     "--fps", "10"]) == 0
    assert "wrote" in capsys.readouterr().out and len(decoded(page_data(tmp_path / "r.html")["times"])) == 6
    assert main(["animate", str(tmp_path / "run.npz"), "--model", "ur5", "-o", str(tmp_path / "u.html")]) == 2
    assert "nq = 6" in capsys.readouterr().err


# ---------------------------------------------------------------------- in the browser
BROWSER_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def chromium() -> str:
    """Debian's chromium, waiting for tools/chromium.sh's background install when one is running;
    a skip where it is not installed and cannot be, a failure in CI when its install failed."""
    state = Path(os.environ.get("ROBODYN_CHROMIUM_STATE", ROOT / ".cache" / "chromium"))
    deadline = time.monotonic() + 300

    def installing() -> bool:
        if not (state / "pid").exists() or (state / "status").exists():
            return False
        try:
            os.kill(int((state / "pid").read_text()), 0)  # the installer still runs
        except (OSError, ValueError):
            return False
        return True

    while installing() and time.monotonic() < deadline:
        time.sleep(1)
    path = shutil.which("chromium") or ("/usr/bin/chromium" if os.access("/usr/bin/chromium", os.X_OK) else None)
    if path:
        return path
    log = (state / "log").read_text()[-2000:] if (state / "log").exists() else ""
    if (state / "pid").exists() and os.environ.get("CI"):
        status = (state / "status").read_text().strip() if (state / "status").exists() else "still running"
        pytest.fail(f"tools/chromium.sh did not install chromium (exit status, seconds: {status})\n{log}")
    pytest.skip("Debian's chromium is not installed (make test installs it where it runs as root with apt-get)")


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api")
    exe = chromium()
    with sync_api.sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
        ctx = p.chromium.launch_persistent_context(profile, executable_path=exe, args=BROWSER_ARGS, headless=True,
                                                   viewport={"width": 1280, "height": 720}, offline=True)
        yield ctx
        ctx.close()


class Page:
    """A page of the module's browser with its console messages and requests recorded."""

    def __init__(self, ctx, path: Path):
        self.page = ctx.new_page()
        self.console, self.requests = [], []
        self.page.on("console", lambda m: self.console.append((m.type, m.text)))
        self.page.on("pageerror", lambda e: self.console.append(("error", str(e))))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.url = path.resolve().as_uri()
        self.page.goto(self.url)
        self.page.wait_for_function("window.robodyn !== undefined", timeout=60_000)

    def js(self, expr: str):
        return self.page.evaluate(expr)

    def shot(self, name: str) -> np.ndarray:
        """A screenshot (kept in SHOTS) as an (H, W, 3) int array, the panels blacked out."""
        from PIL import Image

        SHOTS.mkdir(parents=True, exist_ok=True)
        png = self.page.screenshot(path=str(SHOTS / f"{name}.png"))
        img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
        for sel in ("#info", "#legend", "#controls"):
            b = self.page.locator(sel).bounding_box()
            img[int(b["y"]):int(np.ceil(b["y"] + b["height"])), int(b["x"]):int(np.ceil(b["x"] + b["width"]))] = 0
        return img

    def check_silent(self) -> None:
        errors = [text for kind, text in self.console if kind == "error"]
        assert not errors, errors
        assert set(self.requests) == {self.url}, sorted(set(self.requests))  # the file itself, nothing else

    def close(self) -> None:
        self.page.close()


@pytest.mark.browser
def test_replay_of_a_10_s_run_at_1_khz(browser, tmp_path):
    run = panda_run(10.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ViewerWarning)
        path = animate(robodyn.load("panda"), run, tmp_path / "panda.html")
    page = Page(browser, path)
    assert page.js("window.robodyn.ready"), page.js("window.robodyn.error")
    assert page.js("window.robodyn.frames") == 301
    # two times with the arm far apart: the pixels differ, and where they differ is the arm
    page.js("window.robodyn.seek(0)")
    box0 = page.js("window.robodyn.screenBox()")
    a = page.shot("panda_t0")
    page.js("window.robodyn.seek(2.5)")
    box1 = page.js("window.robodyn.screenBox()")
    b = page.shot("panda_t2.5")
    changed = np.abs(a - b).sum(axis=2) > 40
    assert changed.sum() > 2000, changed.sum()
    ys, xs = np.nonzero(changed)
    x0, x1 = min(box0["x0"], box1["x0"]) - 8, max(box0["x1"], box1["x1"]) + 8
    y0, y1 = min(box0["y0"], box1["y0"]) - 8, max(box0["y1"], box1["y1"]) + 80  # + the arm's shadow below it
    inside = (xs >= x0) & (xs <= x1) & (ys >= y0) & (ys <= y1)
    assert inside.mean() > 0.97, inside.mean()
    assert (x1 - x0) < 0.9 * 1280 and (y1 - y0) < 0.95 * 720  # the arm does not fill the screen: framed whole
    assert x0 > 0 and y0 > 0 and x1 < 1280 and y1 < 720
    # the slider seeks: a click at three quarters of its track
    s = page.page.locator("#slider").bounding_box()
    page.page.mouse.click(s["x"] + 0.75 * s["width"], s["y"] + s["height"] / 2)
    t = page.js("window.robodyn.time()")
    assert abs(t - 7.5) < 0.3, t
    assert page.page.locator("#time").inner_text() == f"t = {t:.3f} / 10.000 s"
    # play runs the clock, pause stops it
    page.page.locator("#play").click()
    page.page.wait_for_timeout(700)
    page.page.locator("#play").click()
    t2 = page.js("window.robodyn.time()")
    assert t2 != t and not page.js("window.robodyn.playing()")
    # frame time: scene update + render + a 1-pixel read that waits for the rasteriser, over the run
    frame = page.js("window.robodyn.benchmark(15)")
    played = page.js("window.robodyn.playbackIntervals()")
    print(f"\nframe time of the 10 s, 1 kHz Panda replay (301 frames) at 1280x720 in headless Chromium, "
          f"{page.js('window.robodyn.glRenderer') or 'unknown renderer'}, quality level {page.js('window.robodyn.quality()')}: "
          f"median {frame['median_ms']:.1f} ms, p95 {frame['p95_ms']:.1f} ms over {frame['frames']} frames; "
          f"playback {len(played)} frames, median interval {np.median(played) if played else float('nan'):.1f} ms")
    page.check_silent()
    page.close()


@pytest.mark.browser
def test_contacts_show_with_forces_and_cones(browser, tmp_path):
    scene = robodyn.load("box_on_plane")
    q0 = scene.initial_configuration()
    q0[2] += 0.05  # dropped from 5 cm
    run = robodyn.simulate(scene, None, q0, None, duration=0.4, dt=5e-4,
                           contact=robodyn.SoftContact(stiffness=2e4, damping=50))
    path = run.animate(tmp_path / "box.html")
    data = page_data(path)
    assert data["contacts"] is not None and "force arrows" in data["notes"][0]
    page = Page(browser, path)
    assert page.js("window.robodyn.seek(0)") == 0 and page.js("window.robodyn.contactsShown()") == 0  # in the air
    page.js("window.robodyn.seek(0.4)")
    assert page.js("window.robodyn.contactsShown()") == 4  # resting on its four corners
    page.shot("box_resting")
    page.page.locator('input[data-layer="contacts"]').uncheck()
    assert page.js("window.robodyn.contactsShown()") == 0
    page.page.locator('input[data-layer="frames"]').check()
    page.shot("box_frames")
    page.check_silent()
    page.close()


@pytest.mark.browser
def test_meshes_and_calibration_views_render(browser, tmp_path):
    from robodyn.calibration import calibrate
    from robodyn.calibration.poses import candidate_poses
    from robodyn.calibration.simulation import perturbed_robot
    from robodyn.viewer import calibration_view

    model = robodyn.Model.from_urdf(two_link_package(tmp_path))
    t = np.linspace(0, 2, 201)
    q = np.stack([np.sin(t), 0.8 * np.sin(2 * t), 0.5 * np.cos(t)], axis=1)
    with pytest.warns(ViewerWarning, match="gone.stl"):
        path = animate(model, run_of(model, t, q), tmp_path / "two.html")
    page = Page(browser, path)
    assert page.js("window.robodyn.ready")
    names = page.js("(() => { const n = []; window.robodyn.scene.traverse(o => { if (o.isMesh && o.name.endsWith('visual')) n.push(o.name); }); return n.sort(); })()")
    assert names == ["base visual", "lower visual", "upper visual"]
    page.shot("two_link_meshes")
    page.check_silent()
    page.close()

    panda = robodyn.load("panda")
    sim = perturbed_robot(panda, 7, tool=np.array([0.05, 0.03, 0.1]))
    result = calibrate(panda, sim.measure(candidate_poses(panda, 24, 7), "position", position_noise=5e-5, seed=8))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ViewerWarning)
        path = calibration_view(result, tmp_path / "calibration.html")
    page = Page(browser, path)
    assert page.js("window.robodyn.frames") == 24
    page.js("window.robodyn.seek(5)")
    assert page.page.locator("#time").inner_text() == "pose 6 / 24"
    page.shot("calibration")
    page.check_silent()
    page.close()
