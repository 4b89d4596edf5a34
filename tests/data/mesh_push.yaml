# Pushing a mesh wedge: checks that mesh files reach Scene.assets.
name: mesh_push
model:
  mjcf: mesh_push.xml
passive: [wedge_x, wedge_y, wedge_yaw]
pairs:
  - {name: push, body1: pusher, body2: wedge, support: true}
start:
  keyframe: apart
goal:
  joints:
    wedge_x: {value: 0.3, tol: 0.01}
    wedge_yaw: {value: 1.0, tol: 0.1}
