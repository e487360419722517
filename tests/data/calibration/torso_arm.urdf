<?xml version="1.0"?>
<!-- A mobile-manipulator-like test robot: a prismatic torso lift (limits [0, 0.35] m), a 4-joint
     arm, a head (off the arm's chain, with a non-physical inertia: ixx > iyy + izz), wheels, and a
     gripper whose right finger mimics the left (off the chain to arm_link4). For calibration tests. -->
<robot name="torso_arm">
  <link name="base_link"><inertial><mass value="20"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="wheel_l"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="wheel_r"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="torso"><inertial><mass value="5"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="head"><inertial><mass value="1"/><inertia ixx="1.0" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="arm_link1"><inertial><mass value="2"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <link name="arm_link2"><inertial><mass value="2"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <link name="arm_link3"><inertial><mass value="1.5"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="arm_link4"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="finger_l"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <link name="finger_r"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="wheel_l_joint" type="continuous"><parent link="base_link"/><child link="wheel_l"/><origin xyz="0 0.2 0.05"/><axis xyz="0 1 0"/></joint>
  <joint name="wheel_r_joint" type="continuous"><parent link="base_link"/><child link="wheel_r"/><origin xyz="0 -0.2 0.05"/><axis xyz="0 1 0"/></joint>
  <joint name="torso_lift_joint" type="prismatic"><parent link="base_link"/><child link="torso"/><origin xyz="0 0 0.4"/><axis xyz="0 0 1"/><limit lower="0" upper="0.35" effort="500" velocity="0.1"/></joint>
  <joint name="head_pan_joint" type="revolute"><parent link="torso"/><child link="head"/><origin xyz="0 0 0.6"/><axis xyz="0 0 1"/><limit lower="-1.5" upper="1.5" effort="10" velocity="1"/></joint>
  <joint name="arm_joint1" type="revolute"><parent link="torso"/><child link="arm_link1"/><origin xyz="0.1 0 0.3"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="50" velocity="1"/></joint>
  <joint name="arm_joint2" type="revolute"><parent link="arm_link1"/><child link="arm_link2"/><origin xyz="0.05 0 0.1" rpy="0.02 0 0"/><axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="50" velocity="1"/></joint>
  <joint name="arm_joint3" type="revolute"><parent link="arm_link2"/><child link="arm_link3"/><origin xyz="0.35 0 0" rpy="0 0 0.01"/><axis xyz="0 1 0"/><limit lower="-2.2" upper="2.2" effort="30" velocity="1"/></joint>
  <joint name="arm_joint4" type="revolute"><parent link="arm_link3"/><child link="arm_link4"/><origin xyz="0.3 0 0"/><axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <joint name="finger_l_joint" type="prismatic"><parent link="arm_link4"/><child link="finger_l"/><origin xyz="0.1 0.01 0"/><axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="10" velocity="0.1"/></joint>
  <joint name="finger_r_joint" type="prismatic"><parent link="arm_link4"/><child link="finger_r"/><origin xyz="0.1 -0.01 0"/><axis xyz="0 -1 0"/><limit lower="0" upper="0.04" effort="10" velocity="0.1"/><mimic joint="finger_l_joint"/></joint>
</robot>
