<!-- A test scene for robodyn's MJCF loader (written for robodyn, BSD-3-Clause): angles in radians,
     extrinsic Euler angles, inertiafromgeom="true" overriding an <inertial>, an inertia group range that
     leaves out some geoms, geom mass, a floating body with children, a moving body under a static one. -->
<mujoco model="options">
  <compiler angle="radian" eulerseq="XYZ" inertiafromgeom="true" inertiagrouprange="0 2"/>
  <option gravity="0 0 -3.7"/>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1"/>
    <body name="post" pos="1 0 0.5" euler="0.1 0.2 0.3">
      <geom name="post_geom" type="box" size="0.05 0.05 0.5"/>
      <body name="flap" pos="0 0 0.5" axisangle="0 1 1 0.7">
        <joint name="flap_hinge" axis="1 0 0" pos="0 0.02 0" ref="0.4" range="-1 1"/>
        <inertial pos="0 0 0" mass="100" diaginertia="1 1 1"/>
        <geom name="flap_geom" type="box" size="0.1 0.01 0.2" pos="0 0 0.2" mass="0.3"/>
        <geom name="flap_ghost" type="sphere" size="0.3" group="3"/>
      </body>
    </body>
    <body name="drone" pos="0 0 1" euler="0.3 -0.2 1.0">
      <freejoint name="drone_free"/>
      <geom name="hull" type="ellipsoid" size="0.2 0.1 0.05" contype="0" conaffinity="0"/>
      <geom name="hull_box" type="box" size="0.15 0.08 0.03" group="1"/>
      <body name="arm" pos="0.2 0 0" euler="0 1.5707963267948966 0">
        <joint name="arm_slide" type="slide" axis="0 0 1" ref="-0.05" range="-0.1 0.2"/>
        <joint name="arm_hinge" axis="0 1 0" pos="0 0 0.05"/>
        <geom name="arm_rod" type="cylinder" fromto="0 0 0 0 0 0.3" size="0.01" density="2700"/>
        <geom name="arm_tip" type="sphere" size="0.03" pos="0 0 0.3" density="500"/>
      </body>
    </body>
  </worldbody>
</mujoco>
