# planar_push pushed by a rigid fork of two sticking tines and the quasi-static pushing
# condition (docs/physics.md): a line contact of one body, made and broken as one
name: fork_push
description: A two-tine fork pushes a block around an obstacle and turns it by 90 degrees.
model:
  mjcf: fork_push.xml
passive: [block_x, block_y, block_yaw]
pairs:
  - {name: push_a, body1: tine_a, body2: block, stick: true, cone_deg: 45, support: true}
  - {name: push_b, body1: tine_b, body2: block, stick: true, cone_deg: 45, support: true}
  - {body1: tine_a, body2: obstacle, kind: apart}
  - {body1: tine_b, body2: obstacle, kind: apart}
  - {body1: block, body2: obstacle, kind: apart}
min_contacts: 2  # one point cannot hold the block's turn against a push; two on a face can
start:
  qpos: {fork_x: -0.15, fork_y: 0.1, fork_yaw: 0.0, block_x: 0.0, block_y: 0.0, block_yaw: 0.0}
goal:
  se2:
    joints: [block_x, block_y, block_yaw]
    x: 0.36
    y: 0.0
    yaw_deg: 90
    pos_tol: 0.02
    yaw_tol_deg: 10
planner:
  mechanics: quasistatic
  time_limit: 60.0
physics:
  contact_friction: 1.0  # the tines' high-friction tips: they stick
seed: 0
