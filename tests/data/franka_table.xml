<!-- A table, a free block and a site where a Franka arm is attached (tests of model.robot). -->
<mujoco model="franka_table">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 0"/>
  <worldbody>
    <light pos="0.4 0 2" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="1 1 0.01" contype="0" conaffinity="0"/>
    <site name="robot_base" pos="0 0 0"/>
    <body name="table" pos="0.5 0 0.15">
      <geom name="table_top" type="box" size="0.2 0.3 0.15"/>
    </body>
    <body name="block" pos="0.5 0 0.33">
      <freejoint name="block_free"/>
      <geom name="block" type="box" size="0.03 0.03 0.03"/>
    </body>
  </worldbody>
</mujoco>
