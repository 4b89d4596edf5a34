# tblock pushed by the two fingertips of the open gripper, both sticking, and the quasi-static
# pushing condition (docs/physics.md): two points 8 cm apart on a face hold the T's turn
name: tblock_two_finger
description: Franka Panda pushes a T-block with its open fingertips around obstacles, turned by -90 degrees.
model:
  robot: franka_emika_panda
  entry: panda
  scene: ../tblock.xml
  attach_site: robot_base
lock: {finger_joint1: 0.04, finger_joint2: 0.04}  # open: the fingertips 8 cm apart
passive: [tblock_x, tblock_y, tblock_yaw]
pairs:
  - {name: push_left, body1: left_finger, body2: tblock, stick: true, cone_deg: 45, support: true}
  - {name: push_right, body1: right_finger, body2: tblock, stick: true, cone_deg: 45, support: true}
  # only the fingertips touch the block; nothing of the arm touches the table or the obstacles
  - {name: arm_block, body1: "link[1-7]", body2: tblock, kind: apart}
  - {name: hand_block, body1: hand, body2: tblock, kind: apart}
  - {name: table, body1: "link[3-7]", body2: table, kind: apart}
  - {name: table_hand, body1: hand, attached1: ["*_finger"], body2: table, kind: apart}
  - {name: obstacle, body1: "link[3-7]", body2: "obstacle_*", kind: apart}
  - {name: obstacle_hand, body1: hand, attached1: ["*_finger"], body2: "obstacle_*", kind: apart}
  - {name: block_obstacle, body1: tblock, body2: "obstacle_*", kind: apart}
min_contacts: 2  # one point cannot hold the block's turn against a push; two on a face can
start:
  qpos: {joint1: 0.0, joint2: 0.3, joint3: 0.0, joint4: -2.2, joint5: 0.0, joint6: 2.5, joint7: 0.785,
         tblock_x: 0.5, tblock_y: -0.2, tblock_yaw: 0.0}
goal:
  se2:
    joints: [tblock_x, tblock_y, tblock_yaw]
    x: 0.5
    y: 0.22
    yaw_deg: -90
    pos_tol: 0.02
    yaw_tol_deg: 10
planner:
  mechanics: quasistatic
  time_limit: 60.0
physics:
  contact_friction: 1.0  # the fingertip pads' rubber: they stick
seed: 0
