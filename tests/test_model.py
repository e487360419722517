"""The Model: immutability, inertial parameters and their conversions, frames, configurations."""

import dataclasses

import numpy as np
import pytest

import robodyn
from robodyn.model.inertia import (
    from_khalil,
    parameters_from_inertia,
    physical_violations,
    pseudo_inertia,
    to_khalil,
    transform_parameters,
)
from robodyn.model.spatial import so3_exp


def point_cloud_parameters(masses, points):
    """Standard parameters of point masses, straight from the definitions."""
    m = masses.sum()
    h = (masses[:, None] * points).sum(0)
    I = sum(mi * (p @ p * np.eye(3) - np.outer(p, p)) for mi, p in zip(masses, points, strict=True))
    return np.array([m, *h, I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]])


def test_transform_parameters_matches_a_point_cloud(rng):
    masses, points_b = rng.uniform(0.1, 1.0, 6), rng.normal(size=(6, 3))
    R, p = so3_exp(rng.normal(size=3)), rng.normal(size=3)
    points_a = points_b @ R.T + p
    np.testing.assert_allclose(transform_parameters(point_cloud_parameters(masses, points_b), R, p),
                               point_cloud_parameters(masses, points_a), atol=1e-12)


def test_parameters_from_inertia_is_the_parallel_axis_theorem():
    phi = parameters_from_inertia(2.0, [0.1, 0.0, 0.0], np.diag([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(phi, [2.0, 0.2, 0, 0, 1.0, 0, 2.0 + 0.02, 0, 0, 3.0 + 0.02])


def test_khalil_order():
    phi = np.arange(20.0)  # two bodies
    # standard [m mx my mz Ixx Ixy Iyy Ixz Iyz Izz] -> Khalil [XX XY XZ YY YZ ZZ MX MY MZ M]
    np.testing.assert_array_equal(to_khalil(phi)[:10], [4, 5, 7, 6, 8, 9, 1, 2, 3, 0])
    np.testing.assert_array_equal(to_khalil(phi)[10:], np.array([4, 5, 7, 6, 8, 9, 1, 2, 3, 0]) + 10)
    np.testing.assert_array_equal(from_khalil(to_khalil(phi)), phi)
    assert robodyn.to_khalil is to_khalil


def test_pseudo_inertia_is_psd_exactly_for_physical_bodies(rng):
    from robodyn.robots import random_inertial_parameters

    for _ in range(20):
        phi = random_inertial_parameters(rng)
        assert physical_violations(phi) == []
        assert np.linalg.eigvalsh(pseudo_inertia(phi)).min() > 0
    bad = parameters_from_inertia(1.0, np.zeros(3), np.diag([0.01, 0.01, 0.5]))  # violates the triangle inequality
    assert physical_violations(bad) and np.linalg.eigvalsh(pseudo_inertia(bad)).min() < 0


def test_model_is_immutable_and_with_parameters_returns_a_new_model():
    model = robodyn.load("ur5")
    with pytest.raises(dataclasses.FrozenInstanceError):
        model.gravity = np.zeros(3)
    with pytest.raises(ValueError):
        model.inertial[0, 0] = 3.0
    phi = model.inertial_parameters()
    phi_bad = phi.copy()
    phi_bad[0] = -5.0  # non-physical on purpose: identification needs this to work
    other = model.with_inertial_parameters(phi_bad)
    assert other is not model and other.inertial[0, 0] == -5.0 and model.inertial[0, 0] == phi[0]
    assert any("shoulder_link" in p for p in other.validate())
    np.testing.assert_array_equal(model.with_inertial_parameters(phi).inertial_parameters(), phi)
    with pytest.raises(robodyn.ModelError, match=r"need shape \(60,\)"):
        model.with_inertial_parameters(phi[:-1])
    with pytest.raises(robodyn.ModelError, match=r"inertial parameter 13 \(body 'upper_arm_link', mcz\)"):
        model.with_inertial_parameters(np.where(np.arange(60) == 13, np.nan, phi))


def test_with_frame_gravity_friction_armature():
    model = robodyn.load("panda")
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.05]
    tool = model.with_frame("marker", "panda_hand_tcp", T)
    q = model.named_configurations["home"]
    np.testing.assert_allclose(robodyn.frame_pose(tool, q, "marker"), robodyn.frame_pose(model, q, "panda_hand_tcp") @ T,
                               atol=1e-15)
    assert "marker" not in model.frame_names
    assert np.array_equal(model.with_gravity([0, 0, -1.62]).gravity, [0, 0, -1.62])
    f = model.with_joint_friction(viscous=0.1, coulomb=np.arange(7.0))
    assert np.all(f.viscous == 0.1) and np.array_equal(f.coulomb, np.arange(7.0))
    assert np.all(model.with_armature(0.2).armature == 0.2)
    with pytest.raises(robodyn.ModelError, match="already has a frame 'panda_hand'"):
        model.with_frame("panda_hand", "panda_link7")


def test_random_configurations_respect_limits():
    model = robodyn.load("panda")
    Q = model.random_configuration(1000, seed=0)
    assert Q.shape == (1000, 7)
    assert np.all(Q >= model.lower) and np.all(Q <= model.upper)
    floating = robodyn.Model.from_urdf(robodyn.robots.panda().source, floating_base=True)
    Qf = floating.random_configuration(100, seed=1)
    np.testing.assert_allclose(np.linalg.norm(Qf[:, 3:7], axis=1), 1.0)
    np.testing.assert_array_equal(floating.neutral_configuration()[:7], [0, 0, 0, 0, 0, 0, 1])


def test_summary_lists_bodies_joints_and_frames():
    text = robodyn.load("ur5").summary()
    for word in ("shoulder_pan_joint", "wrist_3_link", "tool0", "revolute", "total mass", "nq = 6"):
        assert word in text


def test_chain_and_tree_generators():
    c = robodyn.robots.chain(30)
    assert c.nbodies == 30 and list(c.parents) == list(range(-1, 29))
    t = robodyn.robots.tree(15, branching=2)
    for i, name in enumerate(t.body_names):
        k = int(name[4:])
        expected = "base" if k == 1 else f"link{(k - 2) // 2 + 1}"
        parent = t.body_names[t.parents[i]] if t.parents[i] >= 0 else t.root_name
        assert parent == expected
    assert robodyn.robots.tree(10, 3, seed=1).validate() == []
    assert robodyn.load("chain12").nq == 12


def test_point_mass_is_physical_and_a_first_moment_needs_mass():
    point = parameters_from_inertia(1e-4, [0.05, 0.0, 0.0], np.zeros((3, 3)))
    assert physical_violations(point) == []
    assert np.linalg.eigvalsh(pseudo_inertia(point)).min() > -1e-18  # positive semi-definite, rank 1
    ghost = np.array([0.0, 0.1, 0, 0, 0, 0, 0, 0, 0, 0])
    assert physical_violations(ghost, allow_massless=True) == ["mass 0 kg with a nonzero first moment (no centre of mass)"]
    assert physical_violations(-point)[0] == "mass -0.0001 kg is negative"


def test_singular_bodies_are_those_whose_joint_moves_no_inertia():
    rows = [[0.0, 0.0, 0.0, 0.0, "prismatic"], [0.3, 0.0, 0.0, 0.0], [0.2, 0.0, 0.0, 0.0]]
    spinner = [0.0, 0, 0, 0, 0.01, 0, 0.01, 0, 0, 0.01]  # rotational inertia, no mass
    point = [1.0, 0.1, 0, 0, 0.01, 0, 0, 0, 0, 0.01]  # a point mass 0.1 m along x of its link frame
    model = robodyn.Model.from_dh(rows, inertial_parameters=np.concatenate([spinner, spinner, point]),
                                  check_inertia=False)
    assert model.singular_bodies() == {}  # the prismatic joint carries the point mass
    leaf_spinner = robodyn.Model.from_dh(rows[:1], inertial_parameters=spinner, check_inertia=False)
    assert list(leaf_spinner.singular_bodies()) == ["link1"]  # a prismatic joint moves mass, not inertia
    assert "prismatic joint's motion" in leaf_spinner.singular_bodies()["link1"]
    assert leaf_spinner.with_armature([0.1]).singular_bodies() == {}
    empty = robodyn.Model.from_dh(rows)
    assert list(empty.singular_bodies()) == ["link1", "link2", "link3"]
    assert "it and the bodies it carries have no inertia" in empty.singular_bodies()["link1"]


# ------------------------------------------------------------------ the packed model
def test_offsets_number_the_declared_fields_in_order():
    from robodyn.model.layout import offsets

    assert offsets(a=3, b=1) == (0, 3, 4)
    assert offsets(a=3, b=1, align=8) == (0, 3, 8)
    assert offsets(R=9, p=3, v=6, align=4) == (0, 9, 12, 20)


@pytest.mark.parametrize("name", ["panda", "puma560", "floating"])
def test_the_packed_model_holds_each_field_at_its_named_offset(name):
    """PackedModel's contract: the buffers hold the model's values where the layout's names say,
    the kernels' accessors read them there, and inertial parameters are mapped into kernel frames."""
    from robodyn.kernels import spatial as k
    from robodyn.model import layout as L

    model = robodyn.load("panda", floating_base=True) if name == "floating" else robodyn.load(name)
    packed = model.packed
    assert (packed.nb, packed.nq, packed.nv) == (model.nbodies, model.nq, model.nv)
    np.testing.assert_array_equal(packed.mf[L.MF_GRAVITY:L.MF_GRAVITY + 3], model.gravity)
    ints = packed.body_ints()
    for field, values in ((L.I_PARENT, model.parents), (L.I_CODE, model.joint_codes), (L.I_IQ, model.q_index),
                          (L.I_NQ, model.joint_nq), (L.I_IV, model.v_index), (L.I_NV, model.joint_nv)):
        np.testing.assert_array_equal(ints[:, field], values)
        assert [k.body_int(packed.mi, i, field) for i in range(model.nbodies)] == list(values)
    for i in range(model.nbodies):
        assert k.dofs_of(packed.mi, i) == (model.v_index[i], model.v_index[i] + model.joint_nv[i])
        assert packed.mf[k.body_slot(i, L.F_PRISMATIC)] == (model.joint_types[i] == "prismatic")
        U = packed.user_transforms[i]
        np.testing.assert_allclose(packed.mf[k.body_slot(i, L.F_PHI):k.body_slot(i, L.F_PHI) + 10],
                                   transform_parameters(model.inertial[i], U[:3, :3], U[:3, 3]), atol=1e-15)
    for field, values in ((L.F_ARMATURE, model.armature), (L.F_VISCOUS, model.viscous), (L.F_COULOMB, model.coulomb)):
        np.testing.assert_array_equal(packed.dof_floats()[:, field], values)
        assert [packed.mf[k.dof_slot(packed.mi, d, field)] for d in range(model.nv)] == list(values)
    assert packed.identity_frames == (name != "puma560")  # a DH model's body frames are not its joint frames
    assert (packed.fast_path is None) == (name == "floating")
    assert not packed.user_transforms.flags.writeable
    # what kernels read is C-contiguous, so that each kernel compiles once for every model
    assert all(a.flags.c_contiguous for a in (packed.mf, packed.mi, packed.parameter_maps, packed.frame_placements))


def test_a_packed_model_with_other_floats_shares_the_kinematics():
    from robodyn.model.layout import F_PHI

    model = robodyn.load("panda")
    mf = model.packed.mf.copy()
    model.packed.body_floats(mf)[:, F_PHI:F_PHI + 10] = 0.0  # no inertia: no single-sample fast path
    other = model.packed.with_floats(mf)
    assert other.mi is model.packed.mi and other.frame_placements is model.packed.frame_placements
    assert other.mf is mf and other.fast_path is None and model.packed.fast_path is not None
    with pytest.raises(ValueError, match="float buffer of shape"):
        model.packed.with_floats(mf[:-1].copy())
