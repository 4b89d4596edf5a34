<!-- A point finger on three slides and a passive box on a ball joint (tests of ball goals). -->
<mujoco model="ball_turn">
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <body name="finger" pos="0 0 0.2">
      <joint name="finger_x" type="slide" axis="1 0 0" range="-0.3 0.3"/>
      <joint name="finger_y" type="slide" axis="0 1 0" range="-0.3 0.3"/>
      <joint name="finger_z" type="slide" axis="0 0 1" range="-0.3 0.3"/>
      <geom name="finger" type="sphere" size="0.01"/>
    </body>
    <body name="globe">
      <joint name="globe_ball" type="ball"/>
      <geom name="globe" type="box" size="0.05 0.05 0.05"/>
    </body>
  </worldbody>
</mujoco>
