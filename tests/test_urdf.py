"""URDF loading: tree order, merging of fixed joints, limits, friction, geometry, mimic, floating base."""

import numpy as np
import pytest

import robodyn
from robodyn.model.inertia import mass_com_inertia
from robodyn.robots import panda

ARM = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <link name="l1">
    <inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="2"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 0.1"/><geometry><box size="0.1 0.2 0.3"/></geometry></collision>
    <collision><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="l2">
    <inertial><origin xyz="0.1 0 0" rpy="0 0.3 0"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0.001" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <collision><geometry><cylinder radius="0.03" length="0.4"/></geometry></collision>
    <collision><geometry><capsule radius="0.02" length="0.2"/></geometry></collision>
    <collision><geometry><mesh filename="package://arm/meshes/does_not_exist.stl" scale="0.001 0.001 0.001"/></geometry></collision>
  </link>
  <link name="tool_link">
    <inertial><origin xyz="0 0 0.05"/><mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <link name="slider"/>
  <link name="slider_mass">
    <inertial><mass value="0.3"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="tool_fixed" type="fixed"><parent link="l2"/><child link="tool_link"/>
    <origin xyz="0.3 0 0" rpy="0 0 1.5707963267948966"/></joint>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.2" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit effort="20" velocity="3"/><dynamics damping="0.5" friction="0.2"/></joint>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-2" upper="2.5" effort="50" velocity="2"/></joint>
  <joint name="j3" type="prismatic"><parent link="l1"/><child link="slider"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.3" effort="100" velocity="0.5"/></joint>
  <joint name="slider_fixed" type="fixed"><parent link="slider"/><child link="slider_mass"/></joint>
</robot>
"""


def test_joints_out_of_order_build_a_depth_first_tree():
    model = robodyn.Model.from_urdf(ARM)
    assert model.joint_names == ("j1", "j2", "j3")
    assert model.body_names == ("l1", "l2", "slider")
    assert list(model.parents) == [-1, 0, 0]
    assert model.joint_types == ("revolute", "continuous", "prismatic")
    assert set(model.frame_names) == {"base", "l1", "l2", "tool_link", "slider", "slider_mass"}
    assert model.root_name == "base"


def test_limits_and_friction():
    model = robodyn.Model.from_urdf(ARM)
    np.testing.assert_array_equal(model.lower, [-2, -np.inf, 0])
    np.testing.assert_array_equal(model.upper, [2.5, np.inf, 0.3])
    np.testing.assert_array_equal(model.velocity_limit, [2, 3, 0.5])
    np.testing.assert_array_equal(model.effort_limit, [50, 20, 100])
    np.testing.assert_array_equal(model.viscous, [0, 0.5, 0])
    np.testing.assert_array_equal(model.coulomb, [0, 0.2, 0])


def test_fixed_child_inertia_is_lumped_exactly():
    model = robodyn.Model.from_urdf(ARM)
    m, c, I_c = mass_com_inertia(model.inertial[1])
    # by hand: link l2 (rotated inertial frame) plus tool_link placed at x = 0.3, yaw 90 deg
    R = np.array([[np.cos(0.3), 0, np.sin(0.3)], [0, 1, 0], [-np.sin(0.3), 0, np.cos(0.3)]])
    I2 = R @ np.array([[0.01, 0.001, 0], [0.001, 0.02, 0], [0, 0, 0.02]]) @ R.T
    c2, c3 = np.array([0.1, 0, 0]), np.array([0.3, 0, 0]) + np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]]) @ [0, 0, 0.05]
    c_tot = (1.0 * c2 + 0.5 * c3) / 1.5
    steiner = lambda mass, d: mass * (d @ d * np.eye(3) - np.outer(d, d))  # noqa: E731
    I_expected = I2 + steiner(1.0, c2 - c_tot) + 0.001 * np.eye(3) + steiner(0.5, c3 - c_tot)
    assert m == pytest.approx(1.5)
    np.testing.assert_allclose(c, c_tot, atol=1e-15)
    np.testing.assert_allclose(I_c, I_expected, atol=1e-15)
    # the merged link stays a frame at its place
    T = robodyn.frame_pose(model, [0.3, -0.4, 0.1], "tool_link")
    T_l2 = robodyn.frame_pose(model, [0.3, -0.4, 0.1], "l2")
    np.testing.assert_allclose(np.linalg.inv(T_l2) @ T, model.frame_placements[model.frame_id("tool_link")], atol=1e-15)


def test_collision_primitives_and_meshes_are_recorded():
    model = robodyn.Model.from_urdf(ARM)
    kinds = {(g.kind, g.size) for g in model.geometries}
    assert ("box", (0.1, 0.2, 0.3)) in kinds and ("sphere", (0.05,)) in kinds
    assert ("cylinder", (0.03, 0.4)) in kinds and ("capsule", (0.02, 0.2)) in kinds
    mesh = [g for g in model.geometries if g.kind == "mesh"][0]
    assert mesh.filename == "package://arm/meshes/does_not_exist.stl" and mesh.size == (0.001,) * 3
    assert model.body_names[mesh.body] == "l2"


def test_path_and_string_give_the_same_model(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(ARM)
    a, b = robodyn.Model.from_urdf(ARM), robodyn.load(str(path))
    np.testing.assert_array_equal(a.inertial, b.inertial)
    np.testing.assert_array_equal(a.joint_placements, b.joint_placements)
    assert b.source == str(path)


def test_floating_base_adds_a_free_joint():
    model = robodyn.Model.from_urdf(ARM.replace('<link name="base"/>', '<link name="base"><inertial><mass value="5"/>'
                                                 '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>'
                                                 '</inertial></link>'), floating_base=True)
    assert model.joint_types[0] == "free" and model.nq == 10 and model.nv == 9
    assert model.joint_names[0] == "root_joint" and model.body_names[0] == "base"
    q = model.neutral_configuration()
    np.testing.assert_array_equal(q[:7], [0, 0, 0, 0, 0, 0, 1])
    q[:3] = [1.0, 2.0, 3.0]
    np.testing.assert_allclose(robodyn.frame_pose(model, q, "base")[:3, 3], [1, 2, 3])


MIMIC = ARM.replace('<joint name="slider_fixed"', '<link name="s2"><inertial><mass value="0.1"/><inertia ixx="1e-4" '
                    'ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link><joint name="j4" type="prismatic"><parent link="l1"/>'
                    '<child link="s2"/><axis xyz="0 1 0"/><limit lower="0" upper="0.3" effort="1" velocity="1"/>'
                    '<mimic joint="j3"/></joint><joint name="slider_fixed"')


def test_mimic_joints_error_by_default_and_can_be_handled():
    with pytest.raises(robodyn.URDFError, match=r"j4.*mimic.*'j3'"):
        robodyn.Model.from_urdf(MIMIC)
    assert robodyn.Model.from_urdf(MIMIC, mimic="independent").nq == 4
    assert robodyn.Model.from_urdf(MIMIC, mimic="fixed").nq == 3


def test_lock_turns_a_joint_fixed_at_a_value():
    full, locked = robodyn.Model.from_urdf(ARM), robodyn.Model.from_urdf(ARM, lock={"j2": 0.6})
    assert locked.joint_names == ("j1", "j3") and locked.nq == 2
    for name in ("tool_link", "slider_mass"):
        np.testing.assert_allclose(robodyn.frame_pose(locked, [0.2, 0.1], name),
                                   robodyn.frame_pose(full, [0.2, 0.6, 0.1], name), atol=1e-15)


def test_builtin_panda_has_the_hand_lumped_on_link7():
    model = panda()
    assert model.nq == 7 and model.joint_names[-1] == "panda_joint7"
    # link7 0.735522 kg + hand 0.73 kg + two fingers 0.015 kg
    assert model.masses[-1] == pytest.approx(0.735522 + 0.73 + 0.03)
    assert "panda_hand_tcp" in model.frame_names
    assert model.validate() == []


def test_urdf_round_trip_keeps_joint_types_and_limits():
    b = robodyn.ModelBuilder("limits")
    b.add_link("a")
    for k, (jtype, lo, hi) in enumerate((("prismatic", -np.inf, np.inf), ("revolute", -1.0, np.inf),
                                         ("revolute", -np.inf, 2.0), ("continuous", -np.inf, np.inf),
                                         ("prismatic", 0.0, 0.3), ("revolute", -2.0, 2.0))):
        b.add_link(f"l{k}", mass=1.0, inertia=np.eye(3) * 0.01)
        b.add_joint(f"j{k}", jtype, "a" if k == 0 else f"l{k - 1}", f"l{k}", lower=lo, upper=hi, effort=5.0,
                    velocity=np.inf if k % 2 else 2.0)
    model = b.build()
    back = robodyn.Model.from_urdf(model.to_urdf())
    assert back.joint_types == ("prismatic", "revolute", "revolute", "continuous", "prismatic", "revolute")
    np.testing.assert_array_equal(back.lower, model.lower)
    np.testing.assert_array_equal(back.upper, model.upper)
    np.testing.assert_array_equal(back.velocity_limit, model.velocity_limit)
    np.testing.assert_array_equal(back.effort_limit, model.effort_limit)
