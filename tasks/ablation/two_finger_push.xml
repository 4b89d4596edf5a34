<!-- Two planar disc fingers (each on its own two slide joints) and a passive block (x, y,
     yaw) with one obstacle between the block's start and its goal: planar_push with a second
     pusher, so that a push can hold the block at two points of a face. -->
<mujoco model="two_finger_push">
  <option gravity="0 0 0"/>
  <worldbody>
    <light pos="0.2 0.1 2" dir="0 0 -1"/>
    <geom name="ground" type="plane" size="1 1 0.01" pos="0 0 0" contype="0" conaffinity="0"
          rgba="0.9 0.9 0.9 1"/>
    <body name="obstacle" pos="0.2 -0.06 0.03">
      <geom name="obstacle" type="box" size="0.02 0.12 0.03" rgba="0.7 0.3 0.3 1"/>
    </body>
    <body name="finger_a" pos="0 0 0.03">
      <joint name="a_x" type="slide" axis="1 0 0" range="-0.4 0.7"/>
      <joint name="a_y" type="slide" axis="0 1 0" range="-0.4 0.5"/>
      <geom name="finger_a" type="sphere" size="0.01" rgba="0.2 0.4 0.8 1"/>
    </body>
    <body name="finger_b" pos="0 0 0.03">
      <joint name="b_x" type="slide" axis="1 0 0" range="-0.4 0.7"/>
      <joint name="b_y" type="slide" axis="0 1 0" range="-0.4 0.5"/>
      <geom name="finger_b" type="sphere" size="0.01" rgba="0.2 0.8 0.4 1"/>
    </body>
    <body name="block" pos="0 0 0.03">
      <joint name="block_x" type="slide" axis="1 0 0" range="-0.4 0.7"/>
      <joint name="block_y" type="slide" axis="0 1 0" range="-0.4 0.5"/>
      <joint name="block_yaw" type="hinge" axis="0 0 1"/>
      <geom name="block" type="box" size="0.05 0.025 0.025" rgba="0.9 0.7 0.2 1"/>
    </body>
  </worldbody>
  <compiler angle="radian" autolimits="true"/>
</mujoco>
