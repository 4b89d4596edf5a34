<!-- A pusher and a passive wedge whose mesh sits in a meshdir next to this file. -->
<mujoco model="mesh_push">
  <compiler angle="radian" autolimits="true" meshdir="meshes"/>
  <asset>
    <mesh name="wedge" file="wedge.obj"/>
  </asset>
  <worldbody>
    <body name="pusher" pos="0 0 0.02">
      <joint name="pusher_x" type="slide" axis="1 0 0" range="-0.5 0.5"/>
      <joint name="pusher_y" type="slide" axis="0 1 0" range="-0.5 0.5"/>
      <geom name="pusher" type="sphere" size="0.01"/>
    </body>
    <body name="wedge" pos="0.1 0 0">
      <joint name="wedge_x" type="slide" axis="1 0 0" range="-0.5 0.5"/>
      <joint name="wedge_y" type="slide" axis="0 1 0" range="-0.5 0.5"/>
      <joint name="wedge_yaw" type="hinge" axis="0 0 1"/>
      <geom name="wedge" type="mesh" mesh="wedge"/>
      <geom name="wedge_mark" type="sphere" size="0.005" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <keyframe>
    <key name="apart" qpos="-0.1 0 0.1 0 0"/>
  </keyframe>
</mujoco>
