"""MJCF loading: masses, inertias, kinematics, geom poses, gravity, ranges and mass matrices agree with
MuJoCo's compiled model (tolerance 1e-9); bad input raises MJCFError naming the line and element."""

import warnings
from pathlib import Path

import numpy as np
import pytest

import robodyn
from robodyn import DataError, MJCFError
from robodyn.io.mjcf import load_mjcf, mjcf_timestep
from robodyn.model.inertia import mass_com_inertia

mujoco = pytest.importorskip("mujoco")

DATA = Path(__file__).parent / "data" / "mjcf"
SCENES = Path(robodyn.__file__).parent / "robots" / "data" / "scenes"
TOL = 1e-9


def _load(path: Path) -> robodyn.Model:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_mjcf(path, unsupported="warn")


CASES = {
    "box_on_plane": SCENES / "box_on_plane.xml",
    "box_stack": SCENES / "box_stack.xml",
    "box_pile": SCENES / "box_pile.xml",
    "arm": DATA / "arm.xml",
    "options": DATA / "options.xml",
    "humanoid": DATA / "humanoid.xml",
}


@pytest.fixture(scope="module", params=list(CASES))
def pair(request):
    path = CASES[request.param]
    return mujoco.MjModel.from_xml_path(str(path)), _load(path)


def _name(m, kind, i) -> str:
    return mujoco.mj_id2name(m, kind, i)


def qpos_of(m, model: robodyn.Model, q: np.ndarray) -> np.ndarray:
    """MuJoCo qpos of robodyn configuration q: hinge/slide qpos = q + ref, free (w, x, y, z) quaternion."""
    qpos = np.empty(m.nq)
    for j in range(m.njnt):
        i = model.joint_id(_name(m, mujoco.mjtObj.mjOBJ_JOINT, j))
        k, a = model.q_index[i], m.jnt_qposadr[j]
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            qpos[a:a + 3] = q[k:k + 3]
            qpos[a + 3] = q[k + 6]
            qpos[a + 4:a + 7] = q[k + 3:k + 6]
        else:
            qpos[a] = q[k] + m.qpos0[a]
    return qpos


def _configurations(m, model, n=3):
    rng = np.random.default_rng(7)
    return [model.initial_configuration()] + list(model.random_configuration(n, rng))


def _mj_data(m, qpos):
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    return d


def test_scenes_load_in_mujoco_and_robodyn(pair):
    m, model = pair
    assert model.nq == m.nq and model.nv == m.nv
    np.testing.assert_allclose(model.gravity, m.opt.gravity, atol=TOL)
    # the initial configuration is MuJoCo's qpos0
    np.testing.assert_allclose(qpos_of(m, model, model.initial_configuration()), m.qpos0, atol=TOL)


def test_body_poses_match(pair):
    m, model = pair
    for q in _configurations(m, model):
        d = _mj_data(m, qpos_of(m, model, q))
        for b in range(1, m.nbody):
            T = robodyn.frame_pose(model, q, _name(m, mujoco.mjtObj.mjOBJ_BODY, b))
            np.testing.assert_allclose(T[:3, 3], d.xpos[b], atol=TOL)
            np.testing.assert_allclose(T[:3, :3], d.xmat[b].reshape(3, 3), atol=TOL)


def _mj_geom_id(m, name: str) -> int:
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
    if gid >= 0:
        return gid
    body, k = name.rsplit("_geom", 1)
    b = 0 if body == "world" else mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
    return int(m.body_geomadr[b]) + int(k)


def test_geom_poses_match(pair):
    m, model = pair
    assert model.geometries
    for q in _configurations(m, model, 2):
        d = _mj_data(m, qpos_of(m, model, q))
        for g in model.geometries:
            gid = _mj_geom_id(m, g.name)
            T = np.eye(4) if g.body < 0 else robodyn.frame_pose(model, q, model.body_names[g.body])
            W = T @ g.placement
            np.testing.assert_allclose(W[:3, 3], d.geom_xpos[gid], atol=TOL, err_msg=g.name)
            np.testing.assert_allclose(W[:3, :3], d.geom_xmat[gid].reshape(3, 3), atol=TOL, err_msg=g.name)
            size = m.geom_size[gid]
            expected = {"plane": (), "sphere": (size[0],), "capsule": (size[0], 2 * size[1]),
                        "cylinder": (size[0], 2 * size[1]), "box": tuple(2 * size)}[g.kind]
            np.testing.assert_allclose(g.size, expected, atol=TOL)
            assert g.friction == pytest.approx(m.geom_friction[gid][0])


def test_masses_and_inertias_match(pair):
    """Each robodyn body's mass, world centre of mass and inertia about it equal those of the MuJoCo
    bodies it holds (one, or several welded ones; none for intermediate multi-joint bodies)."""
    m, model = pair
    q = model.random_configuration(seed=3)
    d = _mj_data(m, qpos_of(m, model, q))
    owner = [int(model.frame_bodies[model.frame_id(_name(m, mujoco.mjtObj.mjOBJ_BODY, b))]) for b in range(1, m.nbody)]
    for rb in range(model.nbodies):
        held = [b for b in range(1, m.nbody) if owner[b - 1] == rb]
        mass = sum(m.body_mass[b] for b in held)
        mr, c, Ic = mass_com_inertia(model.inertial[rb])
        assert mr == pytest.approx(mass, abs=TOL)
        if mass == 0:
            np.testing.assert_allclose(model.inertial[rb], 0, atol=TOL)
            continue
        com = sum(m.body_mass[b] * d.xipos[b] for b in held) / mass
        I = np.zeros((3, 3))
        for b in held:
            R, r = d.ximat[b].reshape(3, 3), d.xipos[b] - com
            I += R @ np.diag(m.body_inertia[b]) @ R.T + m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
        T = robodyn.frame_pose(model, q, model.body_names[rb])
        np.testing.assert_allclose(T[:3, :3] @ c + T[:3, 3], com, atol=TOL)
        np.testing.assert_allclose(T[:3, :3] @ Ic @ T[:3, :3].T, I, atol=TOL)
    assert model.total_mass == pytest.approx(float(m.body_mass[1:].sum()) - sum(
        m.body_mass[b] for b in range(1, m.nbody) if owner[b - 1] < 0), abs=TOL)


def test_joint_ranges_and_friction_match(pair):
    m, model = pair
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            continue
        i = model.joint_id(_name(m, mujoco.mjtObj.mjOBJ_JOINT, j))
        k, a, dof = model.q_index[i], m.jnt_qposadr[j], m.jnt_dofadr[j]
        if m.jnt_limited[j]:
            np.testing.assert_allclose([model.lower[k], model.upper[k]], m.jnt_range[j] - m.qpos0[a], atol=TOL)
        else:
            assert model.lower[k] == -np.inf and model.upper[k] == np.inf
        v = model.v_index[i]
        assert model.viscous[v] == pytest.approx(m.dof_damping[dof])
        assert model.armature[v] == pytest.approx(m.dof_armature[dof])
        assert model.coulomb[v] == pytest.approx(m.dof_frictionloss[dof])


def test_mass_matrix_matches(pair):
    """M(q) equals MuJoCo's, after mapping MuJoCo's free-joint velocity (world linear, body angular)
    to robodyn's body twist: qvel = T v with T = diag(R, I) on free-joint dofs."""
    m, model = pair
    for q in _configurations(m, model, 2):
        d = _mj_data(m, qpos_of(m, model, q))
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        Tv = np.eye(m.nv)
        for j in range(m.njnt):
            if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                dof = m.jnt_dofadr[j]
                Tv[dof:dof + 3, dof:dof + 3] = d.xmat[m.jnt_bodyid[j]].reshape(3, 3)
        # robodyn and MuJoCo order velocities the same way (tree order)
        for j in range(m.njnt):
            i = model.joint_id(_name(m, mujoco.mjtObj.mjOBJ_JOINT, j))
            assert model.v_index[i] == m.jnt_dofadr[j]
        np.testing.assert_allclose(robodyn.mass_matrix(model, q, armature=True), Tv.T @ M @ Tv, atol=TOL)


# ---------------------------------------------------------------------------- scene specifics
def test_package_scenes_start_resting():
    one = load_mjcf(SCENES / "box_on_plane.xml")
    assert one.total_mass == pytest.approx(1.0)
    np.testing.assert_allclose(one.initial_configuration(), [0, 0, 0.05, 0, 0, 0, 1])
    box = one.geometries[one.geometry_id("box_geom")]
    assert box.kind == "box" and box.size == (0.1, 0.1, 0.1) and one.geometries[0].kind == "plane"
    stack = load_mjcf(SCENES / "box_stack.xml")
    assert stack.nbodies == 5 and stack.total_mass == pytest.approx(5.0)
    z = stack.initial_configuration().reshape(5, 7)[:, 2]
    np.testing.assert_allclose(z, 0.05 + 0.1 * np.arange(5))
    pile = load_mjcf(SCENES / "box_pile.xml")
    assert pile.nbodies == 20 and pile.total_mass == pytest.approx(20.0)
    q = pile.initial_configuration().reshape(20, 7)
    assert np.all(q[:, 2] > 0.1) and len({tuple(np.round(p, 6)) for p in q[:, :3]}) == 20
    m = mujoco.MjModel.from_xml_path(str(SCENES / "box_pile.xml"))
    assert _mj_data(m, m.qpos0).ncon == 0  # released without touching
    assert mjcf_timestep(SCENES / "box_pile.xml") == 0.001


def test_arm_details():
    model = load_mjcf(DATA / "arm.xml")
    # two-joint bodies become chains with a massless intermediate body named <body>__<joint>
    assert "fore__elbow_pitch" in model.body_names and "wrist__wrist_roll" in model.body_names
    assert model.masses[model.body_names.index("fore__elbow_pitch")] == 0
    # the welded tool plate is merged into the wrist; sites are frames
    assert "tool_plate" not in model.body_names and model.frame_bodies[model.frame_id("tool_plate")] == model.body_id("wrist")
    assert "tool" in model.frame_names and "world_marker" in model.frame_names
    # the visual-only geoms are not collision geometry (but count for the mass: checked against MuJoCo)
    names = [g.name for g in model.geometries]
    assert "upper_geom1" not in names and "wrist_ellipsoid" not in names and "upper_pad" in names
    assert model.geometries[model.geometry_id("upper_geom")].friction == pytest.approx(0.9)
    ex = model.contact_exclusions
    assert (model.body_id("base"), model.body_id("fore")) in ex
    assert (model.body_id("base"), model.body_id("upper")) in ex  # parent filtering
    # keyframe: qpos minus ref
    m = mujoco.MjModel.from_xml_path(str(DATA / "arm.xml"))
    np.testing.assert_allclose(qpos_of(m, model, model.named_configurations["bent"]), m.key_qpos[0], atol=TOL)
    assert mjcf_timestep(DATA / "arm.xml") == 0.005
    # hinge ref in degrees: q = qpos - ref, so the range shifts by ref
    k = model.q_index[model.joint_id("shoulder")]
    np.testing.assert_allclose([model.lower[k], model.upper[k]], np.radians([-100, 110]))


def test_humanoid_keyframes_and_dropped_physics():
    with pytest.warns(UserWarning, match="tendon"):
        model = load_mjcf(DATA / "humanoid.xml", unsupported="warn")
    m = mujoco.MjModel.from_xml_path(str(DATA / "humanoid.xml"))
    for k in range(m.nkey):
        q = model.named_configurations[_name(m, mujoco.mjtObj.mjOBJ_KEY, k)]
        qpos = m.key_qpos[k].copy()
        a = 3
        qpos[a:a + 4] /= np.linalg.norm(qpos[a:a + 4])
        np.testing.assert_allclose(qpos_of(m, model, q), qpos, atol=TOL)
    with pytest.raises(MJCFError, match=r"humanoid.xml:\d+: <fixed name=.hamstring_right.>: robodyn cannot represent tendon"):
        load_mjcf(DATA / "humanoid.xml")


def test_string_source_and_model_entry_point():
    xml = '<mujoco><worldbody><body name="b"><joint name="j"/><geom size="0.1"/></body></worldbody></mujoco>'
    model = robodyn.Model.from_mjcf(xml)
    assert model.joint_types == ("revolute",) and model.source == "<mjcf string>"
    assert model.total_mass == pytest.approx(1000 * 4 / 3 * np.pi * 0.1**3)


# ---------------------------------------------------------------------------- bad input
def _scene(body: str, head: str = "<!-- head -->") -> str:
    """Line 1 <mujoco>, line 2 `head`, line 3 <worldbody>, `body` from line 4."""
    return f"<mujoco>\n{head}\n<worldbody>\n{body}\n</worldbody>\n</mujoco>"


BAD = [
    ('<body name="b">\n<joint name="ball" type="ball"/><geom size="0.1"/></body>', r":5: <joint name='ball'>: robodyn cannot represent ball joints"),
    ('<body name="b">\n<geom name="g" type="torus" size="0.1"/></body>', r":5: <geom name='g'>: unknown geom type 'torus'"),
    ('<body name="b">\n<joint/><geom name="g" type="box" size="0.1 0.2"/></body>', r":5: <geom name='g'>: a box needs 3 positive size"),
    ('<body name="b">\n<joint/><geom name="g" type="capsule" size="0.1"/></body>', r":5: <geom name='g'>: a capsule needs 2 positive size"),
    ('<body name="a"><joint/><geom size="0.1"/>\n<body name="b">\n<freejoint name="f"/><geom size="0.1"/></body></body>',
     r":6: <freejoint name='f'>: free joint of body 'b' is not at the top level"),
    ('<body name="b">\n<joint name="j" class="nope"/><geom size="0.1"/></body>', r":5: <joint name='j'>: unknown class 'nope'"),
    ('<body name="b">\n<joint/><geom name="e" type="ellipsoid" size="0.1 0.2 0.3"/></body>', r":5: <geom name='e'>: ellipsoid"),
    ('<body name="b">\n<joint/><geom name="p" type="plane" size="1 1 1"/></body>', r":5: <geom name='p'>: a plane"),
    ('<body name="b">\n<joint/><geom name="m" type="mesh" mesh="part"/></body>', r":5: <geom name='m'>: the inertia of body 'b'"),
    ('<body name="b">\n<joint/><composite type="grid" count="2 2 1"/></body>', r":5: <composite>: <composite> is not supported"),
    ('<body name="b">\n<joint name="j" range="1 -1"/><geom size="0.1"/></body>', r":5: <joint name='j'>: range"),
    ('<body name="b">\n<joint name="j" stiffness="5"/><geom size="0.1"/></body>', r":5: <joint name='j'>: joint stiffness"),
    ('<body name="b" quat="1 0 0 0"\neuler="0 0 1"><joint/><geom size="0.1"/></body>', r":4: <body name='b'>: orientation given twice"),
]


@pytest.mark.parametrize("body, message", BAD)
def test_bad_input_names_line_and_element(body, message):
    with pytest.raises(MJCFError, match=r"<mjcf string>" + message):
        load_mjcf(_scene(body, '<asset><mesh name="part" file="part.stl"/></asset>'))


def test_bad_top_level_and_files(tmp_path):
    with pytest.raises(MJCFError, match=r":2: <include>: <include> is not supported"):
        load_mjcf('<mujoco>\n<include file="other.xml"/></mujoco>')
    with pytest.raises(MJCFError, match=r":2: <weld name='w'>: robodyn cannot represent equality"):
        load_mjcf('<mujoco>\n<equality><weld name="w" body1="a"/></equality><worldbody/></mujoco>')
    with pytest.warns(UserWarning, match="equality"):
        load_mjcf('<mujoco>\n<equality><weld name="w" body1="a"/></equality><worldbody/></mujoco>', unsupported="warn")
    with pytest.raises(MJCFError, match="root element must be <mujoco>"):
        load_mjcf("<robot name='r'/>")
    with pytest.raises(MJCFError, match=r"<mjcf string>:2: malformed XML"):
        load_mjcf("<mujoco>\n<worldbody></mujoco>")
    with pytest.raises(MJCFError, match="not found"):
        load_mjcf(tmp_path / "missing.xml")
    with pytest.raises(MJCFError, match="entity"):
        load_mjcf('<?xml version="1.0"?><!DOCTYPE m [<!ENTITY a "x">]><mujoco>&a;</mujoco>')
    with pytest.raises(MJCFError, match=r":2: <exclude>: unknown body 'nope'"):
        load_mjcf('<mujoco><worldbody><body name="b"><joint/><geom size="0.1"/></body></worldbody><contact>\n'
                  '<exclude body1="b" body2="nope"/></contact></mujoco>')
    massless = _scene('<body name="b">\n<joint/></body>')
    with pytest.raises(MJCFError, match="non-physical"):
        load_mjcf(massless)
    assert load_mjcf(massless, allow_massless=True).total_mass == 0


def test_mesh_geoms_are_recorded():
    xml = """<mujoco><compiler meshdir="meshes"/>
      <asset><mesh name="part" file="part.stl" scale="0.001 0.001 0.001"/></asset>
      <worldbody><body name="b"><joint/><inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
        <geom name="g" type="mesh" mesh="part" pos="0 0 0.1"/></body></worldbody></mujoco>"""
    g = load_mjcf(xml).geometries[0]
    assert g.kind == "mesh" and g.filename.endswith("part.stl") and "meshes" in g.filename
    np.testing.assert_allclose(g.size, [0.001] * 3)
    np.testing.assert_allclose(g.placement[:3, 3], [0, 0, 0.1])


def test_options_gravity_limits_and_policies():
    base = '<body name="b"><joint name="j" range="-1 1"/><geom name="g" size="0.1"/></body>'
    off = load_mjcf(_scene(base, '<option gravity="0 0 -5"><flag gravity="disable"/></option>'))
    np.testing.assert_allclose(off.gravity, 0)
    np.testing.assert_allclose(load_mjcf(_scene(base), gravity=(0, 0, -1.6)).gravity, [0, 0, -1.6])
    # autolimits: degrees converted; without autolimits a range needs limited="true"
    lim = load_mjcf(_scene(base))
    np.testing.assert_allclose([lim.lower[0], lim.upper[0]], np.radians([-1, 1]))
    with pytest.raises(MJCFError, match=r":5: <joint name='j'>: range without limited='true'"):
        load_mjcf(_scene(base.replace("<joint", "\n<joint"), '<compiler autolimits="false"/>'))
    free = load_mjcf(_scene(base.replace('range="-1 1"', 'range="-1 1" limited="false"')))
    assert np.isinf(free.upper[0])
    # an ellipsoid collision geom is dropped with a warning under unsupported="warn"; its mass stays
    ell = _scene('<body name="b"><joint/><geom name="e" type="ellipsoid" size="0.1 0.2 0.3"/></body>')
    with pytest.warns(UserWarning, match="<geom name='e'>: ellipsoid"):
        model = load_mjcf(ell, unsupported="warn")
    assert model.geometries == () and model.total_mass == pytest.approx(1000 * 4 / 3 * np.pi * 0.006)
    with pytest.raises(DataError, match="unsupported must be"):
        load_mjcf(ell, unsupported="ignore")


def test_names_sites_keys_and_filtering():
    xml = _scene('<body name="a"><joint name="ja"/><geom size="0.1"/><site name="a"/>\n'
                 '<body name="b" pos="0 0 1"><joint name="jb"/><geom size="0.1"/><geom size="0.05" pos="0 0 0.1"/></body></body>')
    model = load_mjcf(xml)
    assert "a_site" in model.frame_names and [g.name for g in model.geometries] == ["a_geom0", "b_geom0", "b_geom1"]
    assert model.contact_exclusions == ((0, 1),)
    assert load_mjcf(xml, filter_parent=False).contact_exclusions == ()
    with pytest.raises(MJCFError, match=r":8: <key name='k'>: attribute qpos='1' must be 2"):
        load_mjcf(xml.replace("</mujoco>", '<keyframe>\n<key name="k" qpos="1"/></keyframe></mujoco>'))
    with pytest.raises(MJCFError, match=r":5: <body name='a'>: body name 'a' is used twice"):
        load_mjcf(_scene('<body name="a"><joint/><geom size="0.1"/></body>\n<body name="a"/>'))
    with pytest.raises(MJCFError, match=r":4: <camara>: unknown element <camara> in <worldbody>"):
        load_mjcf(_scene("<camara/>"))
    with pytest.raises(MJCFError, match=r":4: <body name='b'>: gravity compensation"):
        load_mjcf(_scene('<body name="b" gravcomp="1"><joint/><geom size="0.1"/></body>'))
