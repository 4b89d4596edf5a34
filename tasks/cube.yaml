# The paper's second task (Table I, row 2): a LEAP hand turns a 64 mm cube by 120 degrees
# with sticking fingertips. n = 16 finger joints + 3 tangent coordinates of the cube's ball
# joint = 19. The scene (tasks/cube.xml) holds the palm up and fixes the cube's centre.
name: cube
description: LEAP hand turns a 64 mm cube by 120 degrees about the palm normal with sticking fingertips.
model:
  robot: leap_hand
  entry: right_hand
  scene: cube.xml
  attach_site: hand_mount
passive: [cube_ball]
pairs:
  # --- the hand against the cube (17 pairs) -------------------------------------------
  # Fingertips: the distal bodies, tip pad and distal-link boxes together (so no part of a
  # distal link passes into the cube). They stick: a make records the contact point in
  # both frames and holding it pins those points (three rows each).
  # Cone: the cube's centre is fixed, so its points move tangentially to the face more than
  # into it (on a side face, turning about the palm normal, v.n/|v| is at most cos 45 deg
  # at an edge and 0 at the face's centre line). A 45-degree cone would forbid every turn;
  # 80 degrees keeps "push, never pull" and rejects drags along the face.
  - {name: tip, body1: "*_ds", body2: cube, stick: true, support: true, cone_deg: 80}
  # Every other hand body stays clear of the cube (apart, not contact). The cube's centre
  # is held by its joint, so a palm or phalanx contact would carry no load the kinematic
  # planner could use, and a sliding contact there could only turn the cube against the
  # fingertips. As contacts they would multiply the strata the search can enter (13 more
  # pairs that can be made and broken) without opening a way to the goal.
  - {name: link_cube, body1: "*_[bpm][sxdp]", body2: cube, kind: apart}  # *_bs, *_px, *_md, th_mp
  - {name: palm_cube, body1: palm, body2: cube, kind: apart}
  # --- the hand against itself (106 pairs) --------------------------------------------
  # Exactly the body pairs MuJoCo itself collides in this model: every pair of hand bodies
  # but parent/child pairs (joined at a joint) and the pairs Menagerie's <contact> section
  # excludes (the palm against each finger's base, proximal and middle links; the finger
  # bases against each other and against the thumb's first link). tests/test_cube.py checks
  # that this list and the model's own filter agree.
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
# Two sticking fingertips before the cube may turn. Its centre is fixed, so one pinned
# point leaves the cube free to spin about the line through the centre and that point: the
# fingertip would not determine the cube's motion (and could not push it about that line).
# Two pinned points not in line with the centre, with the centre, fix a rigid body: the
# fingers then determine the turn, and the leaf where the cube moves has dimension
# 19 - 2 - 2*2 = 13. Below two the cube's orientation is held while the hand regrasps.
min_contacts: 2
start:
  # an open hand around the cube: fingers half flexed, thumb raised toward its -y face;
  # every fingertip 2-4 cm from the cube, no contact, every apart pair at least 5 mm apart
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
  # 120 degrees about the palm normal (world +z), clockwise seen from above the palm: the
  # direction in which the thumb (on the -y face) and the index finger (on the +x face)
  # push from where they naturally land. The cube's 90-degree symmetry does not count:
  # the goal is this orientation of the cube's own frame.
  ball: {joint: cube_ball, axis: [0, 0, 1], angle_deg: -120, tol_deg: 10}
planner:
  # the hand's links are all within centimetres of each other: a small cut-off keeps the
  # distance queries to the pairs that can matter (1692 geom pairs in all)
  cutoff: 0.03
  reach: 0.03
  standoff: 0.01
  # the finger bases sit 5-7 mm from their own middle links over most of the joint range
  # (if_bs / if_md): with the default 5 mm every approach slid along that gap and most
  # stopped short. Measured (24 seeds, 40 s, scratch bench): 0.0025 solved 23/24, median
  # 13.3 s; 0.0015 21/24, 14.5 s; the default 20/24 within 40 s, median 19.8 s
  # (the same seeds of the 48-seed bench at ce833d8)
  slide_gap: 0.0025
  time_limit: 60.0
  # the guide (the cube's turn alone, start to goal) in poses about 10 degrees apart (the
  # cube's radius is 55 mm): the default 5 cm would be three poses 50 degrees apart.
  # 8 seeds, 30 s: 2 solved by the planner (their plans still fail strat check's cone),
  # median goal distance 5.8, against 0 solved and 5.6 with the default
  guide_spacing: 0.01
  # a placement is kept only where one push step from it turns the cube, tried before the
  # approach: 308 of 963 touches (4 seeds, 30 s) had approached and made a contact whose
  # push could not start. Measured (48 seeds, 30 s, each seed planned with and without back to back):
  # 47/48, median 8.8 s, against 43/48, 10.2 s (the T-block is worse with it: not default)
  probe_push: true
  # a tree that has grown 1200 nodes unsolved starts afresh: the cube's time to solve has
  # a long tail (a seed caught where no grasp turns the cube on: seed 1 sat at one pose
  # from 5 s to 112 s). In a 48-seed run (30 s each) 37 seeds solved within 1200 nodes;
  # the six unsolved at 30 s all solved within 60 s with restarts (14-39 s, one or two
  # each); without restarts five of the six did
  restart_nodes: 1200
physics:
  contact_friction: 1.0  # the fingertips' rubber: they stick
seed: 0
