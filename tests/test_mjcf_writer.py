"""MJCF writer: the written file, compiled by MuJoCo, has robodyn's masses, inertias, world poses of
bodies, geoms and sites, joint ranges and friction, and mass matrix at random configurations
(tolerance 1e-9); loading it back with robodyn's MJCF loader gives the same kinematics and mass
matrix; refused inputs raise MJCFError."""

import warnings
from pathlib import Path

import numpy as np
import pytest
from oracle import random_tree_urdf

import robodyn
from robodyn import DataError, MJCFError, ModelBuilder
from robodyn.io.mjcf import load_mjcf
from robodyn.io.mjcf_writer import mujoco_dofs, mujoco_qpos, write_mjcf
from robodyn.model.inertia import mass_com_inertia
from robodyn.robots import scenes

mujoco = pytest.importorskip("mujoco")

SCENES = Path(robodyn.__file__).parent / "robots" / "data" / "scenes"
DATA = Path(__file__).parent / "data" / "mjcf"
TOL = 1e-9


def _quiet(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*args, **kw)


def _rotated_free_box():
    """A free box whose joint placement is rotated and shifted (qpos = J T(q)) over a tilted ground."""
    b = ModelBuilder("rotated_free")
    b.add_link("world")
    b.add_link("box", mass=2.0, com=(0.01, 0.0, -0.02), inertia=np.diag([0.02, 0.03, 0.04]))
    J = np.eye(4)
    J[:3, :3] = robodyn.model.spatial.rpy_to_matrix([0.3, -0.2, 0.5])
    J[:3, 3] = (0.1, 0.2, 0.3)
    b.add_joint("box_free", "free", "world", "box", origin=J)
    b.add_geometry("box", "box", np.eye(4), (0.1, 0.2, 0.3), name="box_geom", friction=0.7)
    return b.build().combined(scenes.ground(incline=0.2))


def _puma560():
    """The PUMA 560's DH kinematics (body offsets) with physical inertias: the table's are not
    (massless link1, A + B < C on link3), which MuJoCo refuses."""
    model = robodyn.robots.puma560()
    rng = np.random.default_rng(2)
    phi = [robodyn.model.inertia.parameters_from_inertia(1.0 + k, rng.uniform(-0.05, 0.05, 3),
                                                         np.diag(rng.uniform(0.02, 0.04, 3)))
           for k in range(model.nbodies)]
    return model.with_inertial_parameters(np.array(phi))


CASES = {
    "panda_push": scenes.panda_push,
    "panda_with_capsules": scenes.panda_with_capsules,
    "chain7": lambda: robodyn.robots.chain(7),
    "tree9": lambda: robodyn.robots.tree(9, 2, seed=3),  # breadth-first body order: MuJoCo's dofs are permuted
    "puma560_dh": lambda: _puma560(),  # body offsets (standard DH)
    "random_tree_floating": lambda: robodyn.Model.from_urdf(random_tree_urdf(8, seed=5), floating_base=True),
    "rotated_free_box": _rotated_free_box,
    "box_on_plane": lambda: load_mjcf(SCENES / "box_on_plane.xml"),
    "box_stack": lambda: load_mjcf(SCENES / "box_stack.xml"),
    "box_pile": lambda: load_mjcf(SCENES / "box_pile.xml"),
    "arm_mjcf": lambda: _quiet(load_mjcf, DATA / "arm.xml", unsupported="warn"),  # multi-joint bodies merged back
}


@pytest.fixture(scope="module", params=list(CASES))
def written(request):
    model = CASES[request.param]()
    text = write_mjcf(model)
    return model, text, mujoco.MjModel.from_xml_string(text)


def _configurations(model, n=3):
    return [model.initial_configuration()] + list(model.random_configuration(n, np.random.default_rng(11)))


def _forward(m, qpos):
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    return d


def _id(m, kind, name):
    i = mujoco.mj_name2id(m, kind, name)
    assert i >= 0, name
    return i


def test_sizes_gravity_and_initial_keyframe(written):
    model, _, m = written
    assert (m.nq, m.nv, m.njnt) == (model.nq, model.nv, model.njoints)
    np.testing.assert_allclose(m.opt.gravity, model.gravity, atol=TOL)
    k = _id(m, mujoco.mjtObj.mjOBJ_KEY, "initial")
    np.testing.assert_allclose(m.key_qpos[k], mujoco_qpos(model, model.initial_configuration()), atol=TOL)
    free = [m.jnt_qposadr[j] + r for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE for r in range(7)]
    np.testing.assert_allclose(m.qpos0[free], m.key_qpos[k][free], atol=TOL)  # free bodies start at "initial"
    for name, q in model.named_configurations.items():
        np.testing.assert_allclose(m.key_qpos[_id(m, mujoco.mjtObj.mjOBJ_KEY, name)], mujoco_qpos(model, q), atol=TOL)


def test_body_poses_masses_and_inertias_match(written):
    model, _, m = written
    for q in _configurations(model):
        d = _forward(m, mujoco_qpos(model, q))
        poses = robodyn.forward_kinematics(model, q).bodies
        nmj = 0
        for i, name in enumerate(model.body_names):
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
            mass, c, Ic = mass_com_inertia(model.inertial[i])
            if b < 0:  # merged into its child: massless, nothing of its own
                assert mass == 0
                continue
            nmj += 1
            T = poses[i]
            np.testing.assert_allclose(d.xpos[b], T[:3, 3], atol=TOL, err_msg=name)
            np.testing.assert_allclose(d.xmat[b].reshape(3, 3), T[:3, :3], atol=TOL, err_msg=name)
            assert m.body_mass[b] == pytest.approx(mass, abs=TOL)
            np.testing.assert_allclose(d.xipos[b], T[:3, :3] @ c + T[:3, 3], atol=TOL, err_msg=name)
            R = d.ximat[b].reshape(3, 3)
            np.testing.assert_allclose(R @ np.diag(m.body_inertia[b]) @ R.T, T[:3, :3] @ Ic @ T[:3, :3].T, atol=TOL)
        assert nmj == m.nbody - 1


def test_geoms_and_sites_match(written):
    model, _, m = written
    assert m.ngeom == len(model.geometries)
    types = {"plane": 0, "sphere": 2, "capsule": 3, "cylinder": 5, "box": 6}
    for q in _configurations(model, 2):
        d = _forward(m, mujoco_qpos(model, q))
        poses = robodyn.forward_kinematics(model, q)
        for g in model.geometries:
            k = _id(m, mujoco.mjtObj.mjOBJ_GEOM, g.name)
            W = (np.eye(4) if g.body < 0 else poses.bodies[g.body]) @ g.placement
            np.testing.assert_allclose(d.geom_xpos[k], W[:3, 3], atol=TOL, err_msg=g.name)
            np.testing.assert_allclose(d.geom_xmat[k].reshape(3, 3), W[:3, :3], atol=TOL, err_msg=g.name)
            assert m.geom_type[k] == types[g.kind]
            size = m.geom_size[k]
            full = {"plane": (), "sphere": (size[0],), "capsule": (size[0], 2 * size[1]),
                    "cylinder": (size[0], 2 * size[1]), "box": tuple(2 * size)}[g.kind]
            np.testing.assert_allclose(g.size, full, atol=TOL)
            assert m.geom_friction[k][0] == pytest.approx(g.friction)
        for s in range(m.nsite):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, s)
            T = poses.frames[model.frame_id(name)]
            np.testing.assert_allclose(d.site_xpos[s], T[:3, 3], atol=TOL, err_msg=name)
            np.testing.assert_allclose(d.site_xmat[s].reshape(3, 3), T[:3, :3], atol=TOL, err_msg=name)


def test_joints_and_mass_matrix_match(written):
    """M(q) equals MuJoCo's after the dof permutation of the written tree and the free-joint map
    (MuJoCo's free linear velocity is in the world frame, robodyn's in the body frame)."""
    model, _, m = written
    for j in range(m.njnt):
        i = model.joint_id(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j))
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            assert model.joint_types[i] == "free"
            continue
        k, v, dof = model.q_index[i], model.v_index[i], m.jnt_dofadr[j]
        assert m.jnt_type[j] == (mujoco.mjtJoint.mjJNT_SLIDE if model.joint_types[i] == "prismatic"
                                 else mujoco.mjtJoint.mjJNT_HINGE)
        if np.isfinite(model.lower[k]):
            assert m.jnt_limited[j]
            np.testing.assert_allclose(m.jnt_range[j], [model.lower[k], model.upper[k]], atol=TOL)
        else:
            assert not m.jnt_limited[j]
        assert m.dof_damping[dof] == pytest.approx(model.viscous[v])
        assert m.dof_frictionloss[dof] == pytest.approx(model.coulomb[v])
        assert m.dof_armature[dof] == pytest.approx(model.armature[v])
    perm = mujoco_dofs(model)
    for q in _configurations(model, 2):
        d = _forward(m, mujoco_qpos(model, q))
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        Tv = np.eye(m.nv)
        for j in range(m.njnt):
            if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                a = m.jnt_dofadr[j]
                Tv[a:a + 3, a:a + 3] = d.xmat[m.jnt_bodyid[j]].reshape(3, 3)
        Mr = robodyn.mass_matrix(model, q, armature=True)
        np.testing.assert_allclose(Mr[np.ix_(perm, perm)], Tv.T @ M @ Tv, atol=TOL)


def test_contact_exclusions_are_written(written):
    model, text, m = written
    names = {-1: "world", **dict(enumerate(model.body_names))}
    bodies = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(m.nbody)}
    expected = {frozenset((names[a], names[b])) for a, b in model.contact_exclusions if {names[a], names[b]} <= bodies}
    got = set()
    for sig in m.exclude_signature:
        a, b = int(sig) >> 16, int(sig) & 0xFFFF
        got.add(frozenset(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, x) for x in (a, b)))
    assert got == expected


def _back_configuration(m, back, qpos):
    """robodyn configuration of the reloaded model from the written file's qpos (joint by name)."""
    qb = np.empty(back.nq)
    for j in range(m.njnt):
        i = back.joint_id(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j))
        k, a = back.q_index[i], m.jnt_qposadr[j]
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            qb[k:k + 3], qb[k + 3:k + 6], qb[k + 6] = qpos[a:a + 3], qpos[a + 4:a + 7], qpos[a + 3]
        else:
            qb[k] = qpos[a]
    return qb


def test_load_mjcf_of_written_file_is_the_same_model(written):
    model, text, m = written
    back = load_mjcf(text, filter_parent=False, check_inertia=False)
    assert (back.nq, back.nv) == (model.nq, model.nv)
    assert back.total_mass == pytest.approx(model.total_mass, abs=TOL)
    np.testing.assert_allclose(back.gravity, model.gravity)
    # hinge and slide coordinates are the same numbers (ref 0), free ones the world pose;
    # velocities map joint by joint (body twists)
    vmap = np.array([back.velocity_names.index(n) for n in model.velocity_names])
    for q in _configurations(model):
        qb = _back_configuration(m, back, mujoco_qpos(model, q))
        pm, pb = robodyn.forward_kinematics(model, q), robodyn.forward_kinematics(back, qb)
        for i, name in enumerate(model.body_names):
            if name in back.frame_names:
                np.testing.assert_allclose(pb.frames[back.frame_id(name)], pm.bodies[i], atol=TOL, err_msg=name)
        for k, name in enumerate(model.frame_names):
            if name in back.frame_names:
                np.testing.assert_allclose(pb.frames[back.frame_id(name)], pm.frames[k], atol=TOL, err_msg=name)
        Mb = robodyn.mass_matrix(back, qb, armature=True)
        np.testing.assert_allclose(Mb[np.ix_(vmap, vmap)], robodyn.mass_matrix(model, q, armature=True), atol=TOL)
        for g in model.geometries:
            h = back.geometries[back.geometry_id(g.name)]
            assert (h.kind, h.friction) == (g.kind, g.friction)
            np.testing.assert_allclose(h.size, g.size, atol=TOL)
            W = (np.eye(4) if g.body < 0 else pm.bodies[g.body]) @ g.placement
            V = (np.eye(4) if h.body < 0 else pb.bodies[h.body]) @ h.placement
            np.testing.assert_allclose(V, W, atol=TOL)
    for name, q in model.named_configurations.items():
        np.testing.assert_allclose(back.named_configurations[name], _back_configuration(m, back, mujoco_qpos(model, q)),
                                   atol=TOL)
    for i, name in enumerate(model.joint_names):
        if model.joint_types[i] != "free":
            k, kb = model.q_index[i], back.q_index[back.joint_id(name)]
            assert (back.lower[kb], back.upper[kb]) == (model.lower[k], model.upper[k])
    bnames = {-1: "world", **dict(enumerate(back.body_names))}
    mnames = {-1: "world", **dict(enumerate(model.body_names))}
    kept = set(back.body_names) | {"world"}
    assert {frozenset((bnames[a], bnames[b])) for a, b in back.contact_exclusions} == {
        frozenset((mnames[a], mnames[b])) for a, b in model.contact_exclusions if {mnames[a], mnames[b]} <= kept}


# ---------------------------------------------------------------------------- options and refusals
def _leaf_massless():
    b = ModelBuilder("massless_leaf")
    b.add_link("base")
    b.add_link("arm", mass=1.0, com=(0.1, 0, 0), inertia=np.diag([1e-3, 2e-3, 2e-3]))
    b.add_link("tip")
    b.add_joint("j1", "revolute", "base", "arm", axis=(0, 0, 1))
    b.add_joint("j2", "revolute", "arm", "tip", origin=np.eye(4), axis=(0, 1, 0))
    return b.build()


def test_massless_moving_body_is_refused_unless_asked():
    model = _leaf_massless()
    with pytest.raises(MJCFError, match=r"(?s)body 'tip': mass 0 kg.*min_mass"):
        write_mjcf(model)
    text = write_mjcf(model, min_mass=1e-6, min_inertia=1e-9)
    m = mujoco.MjModel.from_xml_string(text)
    tip = _id(m, mujoco.mjtObj.mjOBJ_BODY, "tip")
    assert m.body_mass[tip] == pytest.approx(1e-6)
    np.testing.assert_allclose(m.body_inertia[tip], 1e-9)
    # a point mass (inertia about its centre zero) is refused too, naming the inertias
    point = ModelBuilder("point")
    point.add_link("base")
    point.add_link("bob", mass=1.0, com=(0, 0, -1), inertia=np.zeros((3, 3)))
    point.add_joint("swing", "revolute", "base", "bob", axis=(0, 1, 0))
    with pytest.raises(MJCFError, match="principal inertias"):
        write_mjcf(point.build())
    assert "bob" in write_mjcf(point.build(), min_inertia=1e-9)


def test_massless_chains_merge_into_multi_joint_bodies():
    model = _quiet(load_mjcf, DATA / "arm.xml", unsupported="warn")
    assert "fore__elbow_pitch" in model.body_names
    m = mujoco.MjModel.from_xml_string(write_mjcf(model))
    fore = _id(m, mujoco.mjtObj.mjOBJ_BODY, "fore")
    assert m.body_jntnum[fore] == 2 and mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "fore__elbow_pitch") < 0


def test_meshes_policy():
    panda = robodyn.load("panda")
    assert any(g.kind == "mesh" for g in panda.geometries)
    with pytest.raises(MJCFError, match="is a mesh; pass meshes='skip'"):
        write_mjcf(panda)
    with pytest.warns(UserWarning, match="mesh geometries not written"):
        text = write_mjcf(panda, meshes="skip")
    m = mujoco.MjModel.from_xml_string(text)
    assert m.ngeom == sum(g.kind != "mesh" for g in panda.geometries) and m.nv == 7
    assert '<mesh name="mesh0" file=' in write_mjcf(panda, meshes="file")
    with pytest.raises(DataError, match="meshes must be one of"):
        write_mjcf(panda, meshes="drop")


def test_free_joint_below_the_top_is_refused():
    b = ModelBuilder("nested_free")
    b.add_link("base")
    b.add_link("a", mass=1.0, inertia=np.eye(3) * 1e-2)
    b.add_link("b", mass=1.0, inertia=np.eye(3) * 1e-2)
    b.add_joint("ja", "revolute", "base", "a")
    b.add_joint("jb", "free", "a", "b")
    try:
        model = b.build()
    except robodyn.ModelError:
        pytest.skip("the builder refuses nested free joints itself")
    with pytest.raises(MJCFError, match="free joint 'jb'.*top-level"):
        write_mjcf(model)


def test_parent_filtering_is_disabled_when_robodyn_tests_the_pair():
    chain = robodyn.robots.chain(3)
    for k in (1, 2):
        chain = chain.with_geometry(f"link{k}", "capsule", (0.02, 0.2))
    text = write_mjcf(chain)
    assert 'filterparent="disable"' in text
    m = mujoco.MjModel.from_xml_string(text)
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT
    excluded = chain.with_contact_exclusion("link1", "link2")
    m = mujoco.MjModel.from_xml_string(write_mjcf(excluded))
    assert not m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT and m.nexclude == 1


def test_atomic_write_timestep_and_model_method(tmp_path):
    model = scenes.free_box().combined(scenes.ground())
    path = tmp_path / "sub" / "box.xml"
    text = model.to_mjcf(path, timestep=0.004)
    assert path.read_text() == text == write_mjcf(model, timestep=0.004)
    assert not [p for p in path.parent.iterdir() if p.name.endswith(".tmp")]
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.opt.timestep == 0.004
    with pytest.raises(DataError, match="timestep must be positive"):
        write_mjcf(model, timestep=0.0)
