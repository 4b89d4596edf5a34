<!-- The paper's Figure 2: a point robot (a small sphere on two slide joints) between a floor and a wall. -->
<mujoco model="point2d">
  <option gravity="0 0 0"/>
  <worldbody>
    <light pos="0.5 0.5 2" dir="0 0 -1"/>
    <body name="floor" pos="0.5 -0.1 0">
      <geom name="floor" type="box" size="0.8 0.1 0.1" rgba="0.6 0.6 0.6 1"/>
    </body>
    <body name="wall" pos="1.1 0.5 0">
      <geom name="wall" type="box" size="0.1 0.8 0.1" rgba="0.6 0.6 0.6 1"/>
    </body>
    <body name="robot" pos="0 0 0">
      <joint name="x" type="slide" axis="1 0 0" range="-0.3 1.2" limited="true"/>
      <joint name="y" type="slide" axis="0 1 0" range="-0.3 1.2" limited="true"/>
      <geom name="robot" type="sphere" size="0.05" rgba="0.2 0.4 0.8 1"/>
    </body>
  </worldbody>
</mujoco>
