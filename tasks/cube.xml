<!-- The paper's second task: a 64 mm cube turned in a LEAP hand (Menagerie `leap_hand`,
     entry `right_hand`, attached at the site `hand_mount` by tasks/cube.yaml). Units: m, rad.

     Palm up. The site is the world frame itself, so the hand sits exactly as in Menagerie's
     own right_hand.xml: its palm body 0.1 m above the site, fingers along +x, thumb on the
     -y side, and every finger (thumb too) flexing toward +z. The palm normal (out of the
     palm's front face, the side the fingers close over) is therefore world +z, the axis the
     goal turns the cube about. Palm up rather than the paper's pose because the planner is
     kinematic (no gravity, the cube's centre is held by its joint), so the hand's pose in the
     world changes nothing but the names of the axes, and palm up keeps them simple.

     The cube's centre is fixed (a ball joint, no slides) over the palm, between the thumb
     and the fingers: its bottom face 18 mm above the palm's front, its +x face where the
     flexed index and middle fingertips land, its +y face in reach of the ring finger and
     its -y face in reach of the thumb. Its orientation is passive: the ball joint's three
     tangent coordinates, moved only through the fingertips. -->
<mujoco model="cube_scene">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 0"/>
  <worldbody>
    <light pos="0 0 1" dir="0 0 -1"/>
    <site name="hand_mount" pos="0 0 0"/>
    <body name="cube" pos="-0.045 0.025 0.185">
      <!-- anchored at the cube's centre: the joint turns the cube about it, never moves it -->
      <joint name="cube_ball" type="ball"/>
      <geom name="cube" type="box" size="0.032 0.032 0.032" rgba="0.9 0.6 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
