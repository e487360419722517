<!-- A test arm for robodyn's MJCF loader (written for robodyn, BSD-3-Clause): nested defaults classes,
     childclass, joint pos and ref, orientations in degrees (euler with eulerseq, axisangle, xyaxes, zaxis),
     bodies with two joints, fromto capsules and cylinders, a visual-only geom, <frame>s, a welded body,
     an explicit <inertial> with fullinertia and with diaginertia, sites, a contact exclusion, a keyframe. -->
<mujoco model="arm">
  <compiler angle="degree" eulerseq="zyx" autolimits="true"/>
  <option gravity="0.1 -0.2 -9.7" timestep="0.005"/>
  <default>
    <joint damping="0.3" armature="0.01"/>
    <geom density="800" friction="0.9"/>
    <default class="link">
      <geom type="capsule" size="0.04"/>
      <joint axis="0 1 0" range="-90 120" frictionloss="0.05"/>
      <default class="wrist">
        <joint axis="1 0 0" range="-45 45" damping="0.1"/>
        <geom type="box" size="0.03 0.02 0.05" density="1200"/>
      </default>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="2" type="sphere" size="0.02"/>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1" pos="0 0 -0.5"/>
    <geom name="pedestal" type="cylinder" size="0.1 0.2" pos="0 0 -0.3"/>
    <site name="world_marker" pos="0.5 0 0"/>
    <frame pos="0 1 0" euler="90 0 0">
      <body name="shelf" pos="0.1 0 0">
        <geom name="shelf_geom" type="box" size="0.1 0.1 0.01"/>
      </body>
    </frame>
    <body name="base" pos="0 0 0.1" euler="30 0 0" childclass="link">
      <joint name="yaw" axis="0 0 1" pos="0 0 -0.05"/>
      <geom name="base_geom" type="cylinder" fromto="0 0 -0.05 0 0 0.05" size="0.06"/>
      <body name="upper" pos="0 0 0.1" axisangle="1 0 0 20">
        <joint name="shoulder" pos="0 0 0.02" ref="10"/>
        <geom name="upper_geom" fromto="0 0 0 0.3 0 0.1"/>
        <geom class="visual" pos="0.3 0 0.1"/>
        <frame pos="0.15 0 0.05" euler="0 90 0">
          <geom name="upper_pad" type="box" size="0.02 0.03 0.02"/>
        </frame>
        <body name="fore" pos="0.3 0 0.1" xyaxes="0 1 0 -1 0 0">
          <joint name="elbow_pitch" pos="0.01 0 0" axis="0 1 0.2"/>
          <joint name="elbow_roll" pos="0.02 0.01 0" axis="1 0 0" range="-30 60"/>
          <geom name="fore_geom" fromto="0 0 0 0.25 0.05 -0.02" size="0.03"/>
          <body name="wrist" pos="0.25 0.05 -0.02" zaxis="0 1 1" childclass="wrist">
            <joint name="wrist_roll" pos="0 0 0.03"/>
            <joint name="wrist_slide" type="slide" axis="0 0 1" range="-0.02 0.05" ref="0.01"/>
            <geom name="wrist_box" pos="0 0 0.05" quat="0.9 0.1 0.2 0.3"/>
            <geom name="wrist_ellipsoid" type="ellipsoid" size="0.02 0.03 0.01" contype="0" conaffinity="0"/>
            <site name="tool" pos="0 0 0.1" euler="10 20 30"/>
            <body name="tool_plate" pos="0 0 0.11" euler="0 0 15">
              <geom name="plate" type="box" size="0.04 0.04 0.005" mass="0.05"/>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="slider" pos="0.6 0 0">
      <joint name="rail" type="slide" axis="1 0 0" limited="false"/>
      <inertial pos="0.01 0.02 0.03" mass="2" fullinertia="0.02 0.03 0.04 0.001 -0.002 0.003"/>
      <geom name="slider_geom" type="box" size="0.05 0.05 0.05"/>
      <body name="pendulum" pos="0 0 -0.1">
        <joint name="swing" axis="0 1 0"/>
        <inertial pos="0 0 -0.2" quat="1 0.1 0 0" mass="0.5" diaginertia="0.002 0.003 0.004"/>
        <geom name="pendulum_rod" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.01"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="base" body2="fore"/>
  </contact>
  <keyframe>
    <key name="bent" qpos="0.3 0.5 -0.4 0.2 0.1 0.03 0.2 -0.7"/>
  </keyframe>
</mujoco>
