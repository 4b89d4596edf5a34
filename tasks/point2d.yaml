# The paper's Figure 2: a point robot (n = 2) from free space to the corner stratum S_{floor, wall}.
name: point2d
description: Point robot between a floor and a wall; reach the corner stratum.
model:
  mjcf: point2d.xml
pairs:
  - name: floor
    body1: robot
    body2: floor
    kind: contact
  - name: wall
    body1: robot
    body2: wall
    kind: contact
start:
  qpos: {x: 0.3, y: 0.6}
goal:
  active: [floor, wall]
planner:
  time_limit: 10.0
seed: 0
