# planar_push with each push step simulated (planner.mechanics ablation, docs/physics.md)
name: planar_push_simulated
description: Planar disc pushes a block around an obstacle and turns it by 90 degrees.
model:
  mjcf: ../planar_push.xml
passive: [block_x, block_y, block_yaw]
pairs:
  - name: push
    body1: pusher
    body2: block
    kind: contact
    stick: false  # physics decides where the tip sticks and where it slips
    cone_deg: 45
    support: true
  - {body1: pusher, body2: obstacle, kind: apart}
  - {body1: block, body2: obstacle, kind: apart}
min_contacts: 1
start:
  qpos: {pusher_x: -0.15, pusher_y: 0.1, block_x: 0.0, block_y: 0.0, block_yaw: 0.0}
goal:
  se2:
    joints: [block_x, block_y, block_yaw]
    x: 0.36
    y: 0.0
    yaw_deg: 90
    pos_tol: 0.02
    yaw_tol_deg: 10
planner:
  mechanics: simulated  # each push moves the block where strat simulate's physics does
  step: 0.01
  time_limit: 60.0
  max_nodes: 60000
physics:
  contact_friction: 1.0  # the pusher's high-friction tip: it sticks
  speed: 0.05  # a light block still moves quasi-statically; each simulated push costs a fifth
seed: 0
