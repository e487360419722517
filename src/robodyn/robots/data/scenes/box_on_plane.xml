<!-- A 1 kg box, 0.1 m on a side, resting on a ground plane (its bottom face at z = 0). -->
<mujoco model="box_on_plane">
  <compiler angle="radian"/>
  <option timestep="0.001" gravity="0 0 -9.81"/>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 0.1" friction="0.5 0.005 0.0001"/>
    <body name="box" pos="0 0 0.05">
      <freejoint name="box_free"/>
      <geom name="box_geom" type="box" size="0.05 0.05 0.05" mass="1" friction="0.5 0.005 0.0001"/>
    </body>
  </worldbody>
</mujoco>
