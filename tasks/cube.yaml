# The paper's second task (Table I, row 2): a LEAP hand turns a cube; n = 16 finger joints + 3 = 19.
name: cube
description: LEAP hand turns a 64 mm cube by 120 degrees about the palm normal with sticking fingertips.
model:
  robot: leap_hand
  entry: right_hand
  scene: cube.xml  # the palm up, the cube's centre fixed by its ball joint
  attach_site: hand_mount
passive: [cube_ball]
pairs:
  # --- the hand against the cube (17 pairs) -------------------------------------------
  # fingertips stick (holding one pins its point); 80 deg: a fixed-centre turn moves points sideways
  - {name: tip, body1: "*_ds", body2: cube, stick: true, support: true, cone_deg: 80}
  # every other hand body stays clear of the cube: with its centre fixed they carry no load
  - {name: link_cube, body1: "*_[bpm][sxdp]", body2: cube, kind: apart}  # *_bs, *_px, *_md, th_mp
  - {name: palm_cube, body1: palm, body2: cube, kind: apart}
  # --- the hand against itself (106 pairs) --------------------------------------------
  # exactly the body pairs MuJoCo collides in this model (tests/test_cube.py checks they agree)
  # the palm against the distal links
  - {name: palm_tip, body1: palm, body2: "*_ds", kind: apart}
  # within one finger: links two or more joints apart
  - {name: if_self_bs, body1: if_bs, body2: "if_[md][ds]", kind: apart}
  - {name: if_self_px, body1: if_px, body2: if_ds, kind: apart}
  - {name: mf_self_bs, body1: mf_bs, body2: "mf_[md][ds]", kind: apart}
  - {name: mf_self_px, body1: mf_px, body2: mf_ds, kind: apart}
  - {name: rf_self_bs, body1: rf_bs, body2: "rf_[md][ds]", kind: apart}
  - {name: rf_self_px, body1: rf_px, body2: rf_ds, kind: apart}
  - {name: th_self_mp, body1: th_mp, body2: "th_[pd][xs]", kind: apart}
  - {name: th_self_bs, body1: th_bs, body2: th_ds, kind: apart}
  # across fingers; "*_[pmd][xds]" is a finger's px, md and ds links (not its base)
  - {name: if_mf_rf, body1: "if_*", body2: "[mr]f_[pmd][xds]", kind: apart}
  - {name: if_mf_rf_bs, body1: "if_[pmd][xds]", body2: "[mr]f_bs", kind: apart}
  - {name: mf_rf, body1: "mf_*", body2: "rf_[pmd][xds]", kind: apart}
  - {name: mf_rf_bs, body1: "mf_[pmd][xds]", body2: rf_bs, kind: apart}
  - {name: th_fingers, body1: "th_*", body2: "[imr]f_[pmd][xds]", kind: apart}
  - {name: th_fingers_bs, body1: "th_[bpd][sx]", body2: "[imr]f_bs", kind: apart}  # not th_mp
# two pinned fingertips and the fixed centre determine the cube's turn; one would let it spin
min_contacts: 2
start:
  # an open hand round the cube: no contact, every apart pair at least 5 mm apart
  qpos:
    if_mcp: 0.8
    if_rot: 0.0
    if_pip: 0.4
    if_dip: 0.4
    mf_mcp: 0.8
    mf_rot: 0.0
    mf_pip: 0.4
    mf_dip: 0.4
    rf_mcp: 0.8
    rf_rot: 0.0
    rf_pip: 0.4
    rf_dip: 0.4
    th_cmc: 0.7
    th_axl: 0.6
    th_mcp: 0.3
    th_ipl: 0.4
    cube_ball: [1, 0, 0, 0]  # faces aligned with the world axes
goal:
  # 120 degrees clockwise about the palm normal (world +z), the way thumb and index finger push
  ball: {joint: cube_ball, axis: [0, 0, 1], angle_deg: -120, tol_deg: 10}
planner:
  time_limit: 60.0  # every other setting is a default; the scaled ones follow the hand's size
physics:
  contact_friction: 1.0  # the fingertips' rubber: they stick
seed: 0
