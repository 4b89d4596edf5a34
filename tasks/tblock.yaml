# The paper's first task (Table I, row 1): a Franka Panda pushes a T-block; n = 7 + 3 = 10.
name: tblock
description: Franka Panda pushes a T-block around obstacles to an SE(2) goal turned by -90 degrees.
model:
  robot: franka_emika_panda
  entry: panda
  scene: tblock.xml
  attach_site: robot_base
lock: {finger_joint1: 0.0, finger_joint2: 0.0}
passive: [tblock_x, tblock_y, tblock_yaw]
pairs:
  # every moving link, and the gripper, may push the block; a contact keeps its face of the T
  - name: push
    body1: "link[1-7]"
    body2: tblock
    cone_deg: 45
    support: true
    keep_face: true
  - name: push_hand
    body1: hand
    attached1: ["*_finger"]  # the locked fingers move with the hand: one rigid contact body
    body2: tblock
    cone_deg: 45
    support: true
    keep_face: true
  # the arm never hits the table or the obstacles; the block never passes through them
  - {name: table, body1: "link[3-7]", body2: table, kind: apart}
  - {name: table_hand, body1: hand, attached1: ["*_finger"], body2: table, kind: apart}
  - {name: obstacle, body1: "link[3-7]", body2: "obstacle_*", kind: apart}
  - {name: obstacle_hand, body1: hand, attached1: ["*_finger"], body2: "obstacle_*", kind: apart}
  - {name: block_obstacle, body1: tblock, body2: "obstacle_*", kind: apart}
min_contacts: 1
start:
  # a ready pose away from the block, hand pointing down
  qpos: {joint1: 0.0, joint2: 0.3, joint3: 0.0, joint4: -2.2, joint5: 0.0, joint6: 2.5, joint7: 0.785,
         tblock_x: 0.5, tblock_y: -0.2, tblock_yaw: 0.0}
goal:
  se2:
    joints: [tblock_x, tblock_y, tblock_yaw]
    x: 0.5
    y: 0.22
    yaw_deg: -90  # clockwise, against the turn of the way round: one face cannot push it there
    pos_tol: 0.02
    yaw_tol_deg: 10
planner:
  time_limit: 60.0  # every other setting is a default; the scaled ones follow the scene
seed: 0
