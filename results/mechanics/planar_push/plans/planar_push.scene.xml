<!-- written by strat with a plan: the compiled scene; strat may rewrite it -->
<mujoco model="planar_push">
  <compiler angle="radian"/>

  <option gravity="0 0 0"/>

  <worldbody>
    <geom name="ground" size="1 1 0.01" type="plane" contype="0" conaffinity="0" rgba="0.9 0.9 0.9 1"/>
    <light pos="0.2 0.1 2"/>
    <body name="obstacle" pos="0.2 -0.06 0.03">
      <geom name="obstacle" size="0.02 0.12 0.03" type="box" rgba="0.7 0.3 0.3 1"/>
    </body>
    <body name="pusher" pos="0 0 0.03">
      <joint name="pusher_x" type="slide" range="-0.4 0.7" axis="1 0 0"/>
      <joint name="pusher_y" type="slide" range="-0.4 0.5" axis="0 1 0"/>
      <geom name="pusher" size="0.015" rgba="0.2 0.4 0.8 1"/>
    </body>
    <body name="block" pos="0 0 0.03">
      <joint name="block_x" type="slide" range="-0.4 0.7" axis="1 0 0"/>
      <joint name="block_y" type="slide" range="-0.4 0.5" axis="0 1 0"/>
      <joint name="block_yaw"/>
      <geom name="block" size="0.05 0.025 0.025" type="box" rgba="0.9 0.7 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
