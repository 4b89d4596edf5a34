<!-- planar_push's block and obstacle, pushed by a fork: one planar body (x, y and a turn
     about z) carrying two disc tines 4 cm apart, each its own body so that each touches
     the block as its own contact. -->
<mujoco model="fork_push">
  <option gravity="0 0 0"/>
  <worldbody>
    <light pos="0.2 0.1 2" dir="0 0 -1"/>
    <geom name="ground" type="plane" size="1 1 0.01" pos="0 0 0" contype="0" conaffinity="0"
          rgba="0.9 0.9 0.9 1"/>
    <body name="obstacle" pos="0.2 -0.06 0.03">
      <geom name="obstacle" type="box" size="0.02 0.12 0.03" rgba="0.7 0.3 0.3 1"/>
    </body>
    <body name="fork" pos="0 0 0.03">
      <joint name="fork_x" type="slide" axis="1 0 0" range="-0.4 0.7"/>
      <joint name="fork_y" type="slide" axis="0 1 0" range="-0.4 0.5"/>
      <joint name="fork_yaw" type="hinge" axis="0 0 1"/>
      <body name="tine_a" pos="0 0.02 0">
        <geom name="tine_a" type="sphere" size="0.01" rgba="0.2 0.4 0.8 1"/>
      </body>
      <body name="tine_b" pos="0 -0.02 0">
        <geom name="tine_b" type="sphere" size="0.01" rgba="0.2 0.8 0.4 1"/>
      </body>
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
