<!-- written by strat with a plan: the compiled scene; strat may rewrite it -->
<mujoco model="point2d">
  <compiler angle="radian"/>

  <option gravity="0 0 0"/>

  <worldbody>
    <light pos="0.5 0.5 2"/>
    <body name="floor" pos="0.5 -0.1 0">
      <geom name="floor" size="0.8 0.1 0.1" type="box" rgba="0.6 0.6 0.6 1"/>
    </body>
    <body name="wall" pos="1.1 0.5 0">
      <geom name="wall" size="0.1 0.8 0.1" type="box" rgba="0.6 0.6 0.6 1"/>
    </body>
    <body name="robot">
      <joint name="x" type="slide" range="-0.3 1.2" axis="1 0 0" limited="true"/>
      <joint name="y" type="slide" range="-0.3 1.2" axis="0 1 0" limited="true"/>
      <geom name="robot" size="0.05" rgba="0.2 0.4 0.8 1"/>
    </body>
  </worldbody>
</mujoco>
