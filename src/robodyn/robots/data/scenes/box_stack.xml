<!-- A stack of five 1 kg boxes, 0.1 m on a side, on a ground plane, each face just touching the next. -->
<mujoco model="box_stack">
  <compiler angle="radian"/>
  <option timestep="0.001" gravity="0 0 -9.81"/>
  <default>
    <geom type="box" size="0.05 0.05 0.05" mass="1" friction="0.5 0.005 0.0001"/>
  </default>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 0.1"/>
    <body name="box0" pos="0 0 0.05"><freejoint name="box0_free"/><geom name="box0_geom"/></body>
    <body name="box1" pos="0 0 0.15"><freejoint name="box1_free"/><geom name="box1_geom"/></body>
    <body name="box2" pos="0 0 0.25"><freejoint name="box2_free"/><geom name="box2_geom"/></body>
    <body name="box3" pos="0 0 0.35"><freejoint name="box3_free"/><geom name="box3_geom"/></body>
    <body name="box4" pos="0 0 0.45"><freejoint name="box4_free"/><geom name="box4_geom"/></body>
  </worldbody>
</mujoco>
