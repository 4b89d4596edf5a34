# A sticking disc tip pushes a block round an obstacle, turning it 90 degrees: it must regrasp.
name: planar_push
description: Planar disc pushes a block around an obstacle and turns it by 90 degrees.
model:
  mjcf: planar_push.xml
passive: [block_x, block_y, block_yaw]
pairs:
  - name: push
    body1: pusher
    body2: block
    kind: contact
    stick: true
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
  time_limit: 60.0
physics:
  contact_friction: 1.0  # the pusher's high-friction tip: it sticks
seed: 0
