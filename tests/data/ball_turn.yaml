# A finger turns a box on a ball joint by 90 degrees about the world z axis.
name: ball_turn
model:
  mjcf: ball_turn.xml
passive: [globe_ball]
pairs:
  - {name: touch, body1: finger, body2: globe, support: true, stick: true, cone_deg: 30}
start:
  qpos:
    finger_z: 0.0
    globe_ball: {axis: [1, 0, 0], angle_deg: 90}
goal:
  ball: {joint: globe_ball, axis: [0, 0, 1], angle_deg: 90, tol_deg: 5}
seed: 3
