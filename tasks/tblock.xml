<!-- The paper's first task: a table in front of a Franka Panda (attached at robot_base by
     tasks/tblock.yaml), a T-shaped block resting on it with passive planar coordinates
     (x, y, yaw), and two fixed obstacles the block must go around. Units: m, rad. -->
<mujoco model="tblock_scene">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 0"/>
  <worldbody>
    <light pos="0.5 0 2" dir="0 0 -1"/>
    <site name="robot_base" pos="0 0 0"/>
    <body name="table" pos="0.55 0 -0.02">
      <geom name="table" type="box" size="0.45 0.6 0.02" rgba="0.8 0.75 0.65 1"/>
    </body>
    <!-- obstacles: 6 cm tall boxes fixed on the table; obstacle_a runs from x = 0.10, short
         of the block's joint range (x >= 0.2) on the left, to 0.58, so the way round is on
         its right, between it and obstacle_b or beyond obstacle_b -->
    <body name="obstacle_a" pos="0.34 0.04 0.03">
      <geom name="obstacle_a" type="box" size="0.24 0.025 0.03" rgba="0.7 0.3 0.3 1"/>
    </body>
    <body name="obstacle_b" pos="0.78 0.22 0.03">
      <geom name="obstacle_b" type="box" size="0.04 0.04 0.03" rgba="0.7 0.3 0.3 1"/>
    </body>
    <!-- the T: a 20 x 5 cm bar and a 5 x 15 cm stem, 4 cm tall, floating 1 mm above the table -->
    <body name="tblock" pos="0 0 0.021">
      <joint name="tblock_x" type="slide" axis="1 0 0" range="0.2 0.9"/>
      <joint name="tblock_y" type="slide" axis="0 1 0" range="-0.5 0.5"/>
      <joint name="tblock_yaw" type="hinge" axis="0 0 1"/>
      <geom name="bar" type="box" size="0.1 0.025 0.02" pos="0 0.05 0" rgba="0.2 0.5 0.8 1"/>
      <geom name="stem" type="box" size="0.025 0.075 0.02" pos="0 -0.05 0" rgba="0.2 0.5 0.8 1"/>
    </body>
  </worldbody>
</mujoco>
