# A Franka arm (from Menagerie) turns a free block on a table by 90 degrees about z.
name: franka_block
model:
  robot: franka_emika_panda
  entry: panda
  scene: franka_table.xml
  attach_site: robot_base
lock: {finger_joint1: 0.04, finger_joint2: 0.04}
passive: [block_free]
pairs:
  - {name: fingers, body1: "*_finger", body2: block, support: true, cone_deg: 30}
  - {name: hand, body1: hand, body2: block}
  - {name: rest, body1: block, body2: table}
  - {name: links, body1: "link[4-7]", body2: table, kind: apart}
min_contacts: 1
start:
  keyframe: home
  qpos: {block_free: [0.5, 0.0, 0.33, 1, 0, 0, 0]}
goal:
  ball: {joint: block_free, axis: [0, 0, 1], angle_deg: 90, tol_deg: 5}
  active: [rest]
