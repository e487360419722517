<!-- Twenty 1 kg boxes, 0.1 m on a side, released in a loose 2 x 2 x 5 grid above a ground plane so that
     they fall into a pile. Positions and tilts are fixed numbers (no randomness); no two boxes touch at the start. -->
<mujoco model="box_pile">
  <compiler angle="radian"/>
  <option timestep="0.001" gravity="0 0 -9.81"/>
  <default>
    <geom type="box" size="0.05 0.05 0.05" mass="1" friction="0.5 0.005 0.0001"/>
  </default>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 0.1"/>
    <body name="box0" pos="-0.0742 -0.0732 0.2000" axisangle="0.0000 1.0000 0.5000 0.1500"><freejoint name="box0_free"/><geom name="box0_geom"/></body>
    <body name="box1" pos="-0.0651 0.0766 0.2000" axisangle="0.7833 -0.1288 0.5000 0.2246"><freejoint name="box1_free"/><geom name="box1_geom"/></body>
    <body name="box2" pos="0.0821 -0.0920 0.2000" axisangle="0.9738 -0.9668 0.5000 0.0506"><freejoint name="box2_free"/><geom name="box2_geom"/></body>
    <body name="box3" pos="0.0663 0.0650 0.2000" axisangle="0.4274 0.3780 0.5000 0.2078"><freejoint name="box3_free"/><geom name="box3_geom"/></body>
    <body name="box4" pos="-0.0895 -0.0909 0.3700" axisangle="-0.4425 0.8694 0.5000 0.1723"><freejoint name="box4_free"/><geom name="box4_geom"/></body>
    <body name="box5" pos="-0.0713 0.0783 0.3700" axisangle="-0.9775 -0.6020 0.5000 0.0625"><freejoint name="box5_free"/><geom name="box5_geom"/></body>
    <body name="box6" pos="0.0941 -0.0717 0.3700" axisangle="-0.7728 -0.7143 0.5000 0.2444"><freejoint name="box6_free"/><geom name="box6_geom"/></body>
    <body name="box7" pos="0.0789 0.0944 0.3700" axisangle="0.0168 0.7861 0.5000 0.1118"><freejoint name="box7_free"/><geom name="box7_geom"/></body>
    <body name="box8" pos="-0.0947 -0.0663 0.5400" axisangle="0.7937 0.5117 0.5000 0.1065"><freejoint name="box8_free"/><geom name="box8_geom"/></body>
    <body name="box9" pos="-0.0867 0.0866 0.5400" axisangle="0.9699 -0.9179 0.5000 0.2461"><freejoint name="box9_free"/><geom name="box9_geom"/></body>
    <body name="box10" pos="0.0911 -0.0837 0.5400" axisangle="0.4121 -0.2752 0.5000 0.0654"><freejoint name="box10_free"/><geom name="box10_geom"/></body>
    <body name="box11" pos="0.0927 0.0678 0.5400" axisangle="-0.4575 0.9888 0.5000 0.1666"><freejoint name="box11_free"/><geom name="box11_geom"/></body>
    <body name="box12" pos="-0.0843 -0.0950 0.7100" axisangle="-0.9809 0.0204 0.5000 0.2124"><freejoint name="box12_free"/><geom name="box12_geom"/></body>
    <body name="box13" pos="-0.0950 0.0693 0.7100" axisangle="-0.7620 -0.9941 0.5000 0.0502"><freejoint name="box13_free"/><geom name="box13_geom"/></body>
    <body name="box14" pos="0.0763 -0.0814 0.7100" axisangle="0.0336 0.2358 0.5000 0.2206"><freejoint name="box14_free"/><geom name="box14_geom"/></body>
    <body name="box15" pos="0.0930 0.0885 0.7100" axisangle="0.8038 0.9333 0.5000 0.1557"><freejoint name="box15_free"/><geom name="box15_geom"/></body>
    <body name="box16" pos="-0.0693 -0.0655 0.8800" axisangle="0.9657 -0.4763 0.5000 0.0717"><freejoint name="box16_free"/><geom name="box16_geom"/></body>
    <body name="box17" pos="-0.0873 0.0936 0.8800" axisangle="0.3967 -0.8106 0.5000 0.2486"><freejoint name="box17_free"/><geom name="box17_geom"/></body>
    <body name="box18" pos="0.0654 -0.0736 0.8800" axisangle="-0.4724 0.6852 0.5000 0.0969"><freejoint name="box18_free"/><geom name="box18_geom"/></body>
    <body name="box19" pos="0.0795 0.0761 0.8800" axisangle="-0.9841 0.6340 0.5000 0.1221"><freejoint name="box19_free"/><geom name="box19_geom"/></body>
  </worldbody>
</mujoco>
