# tblock with the quasi-static pushing condition (the ablation of planner.mechanics)
# The paper's first task (Table I, row 1): a Franka Panda pushes a T-shaped block around
# an obstacle to a pose turned by 90 degrees. n = 7 arm joints + 3 block coordinates = 10.
# The way round is to the right of obstacle_a (it reaches the block's x range on the left),
# so the block's heading turns counter-clockwise while the block must turn clockwise
# (-90 degrees): one face pushing it cannot take it there (its push direction turns with
# the block), so the robot lets go and touches again. In the scene before (obstacle_a
# from x = 0.34, the goal at +90 degrees, the turn the way round takes) 6 of 48 plans
# broke no contact, a finger pushing the block all the way (seeds 2000-2047, 30 s); in
# this one 56 of 56 plans broke a contact (seeds 2000-2055, 30 s, scratch runs).
name: tblock_quasistatic
description: Franka Panda pushes a T-block around obstacles to an SE(2) goal turned by -90 degrees.
model:
  robot: franka_emika_panda
  entry: panda
  scene: ../tblock.xml
  attach_site: robot_base
lock: {finger_joint1: 0.0, finger_joint2: 0.0}
passive: [tblock_x, tblock_y, tblock_yaw]
pairs:
  # every moving link and the hand with its fingers may push the block. The fingers are
  # locked, so hand and fingers are one rigid body: one pair (`attached1`), and a contact
  # that moves from a finger onto the palm is no break and make. As three pairs (hand,
  # left finger, right finger), those moves were most of a plan's makes: fresh seeds
  # 3700-3795 (30 s, side by side, scratch runs, every plan passing strat check) planned
  # a median 9 makes / 8 breaks as three pairs, 4 / 3 as one, in 1.73 s against 1.53 s;
  # but 8 of the 96 plans as one broke no contact, the gripper sliding round the T's
  # corners. Each contact keeps its face (`keep_face`): a move onto another face of the T
  # is a break and a make, and the scene's turn needs more than one face
  - name: push
    body1: "link[1-7]"
    body2: tblock
    cone_deg: 45
    support: true
    keep_face: true
  - name: push_hand
    body1: hand
    attached1: ["*_finger"]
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
    yaw_deg: -90
    pos_tol: 0.02
    yaw_tol_deg: 10
planner:
  mechanics: quasistatic  # the object moves only as its held contacts can push it
  # measured on fresh seeds 2100-2295 (30 s, scratch runs, every plan passing strat
  # check, at 83c64ee): 0.06 solved 191/192, median 1.25 s (the four sets of 48: 1.21
  # to 1.35 s), against 0.045 192/192, 1.57 s (1.30 to 2.03 s); 0.075 solved 91/96.
  # Earlier, 24 seeds: 0.045 24/24, median 1.59 s; 0.03 2.13 s; 0.06 23/24, 1.40 s
  step: 0.06
  # a tree of 600 nodes unsolved starts again (the median run grows about 130): with
  # step 0.06 the 18 of those 192 seeds whose trees grew that far all solved with it,
  # in 5.4-14.7 s (seed 2206, unsolved at 30 s without, in 6.4 s); the others plan the
  # same trees
  restart_nodes: 600
  # the arm alone may take up to 4 steps at once where the lever bound keeps every gap
  # it can change above 5 contact tolerances: the arm's approaches cross free space.
  # Measured (48 seeds, 20 s, each seed run with and without back to back): 47/48,
  # median 1.63 s, against 46/48, 1.87 s (the cube: no different, so not set there)
  free_stride: 4
  # a push moves the gripper's contact point with the block's, so the contact stays
  # where it was made and does not slide off its face as the block turns (a face kept
  # ends a push at its edge). Fresh seeds 4800-4895, 60 s, side by side with cores
  # swapped per half (scratch runs, 12 of the plans re-checked with strat check): 96/96
  # both, median makes / breaks 8 / 7 against 11 / 10, time ratio 0.77 (90 % bootstrap
  # 0.67-0.89); docs/planner.md
  push_follows: true
  time_limit: 30.0
  cutoff: 0.05
  # every growth pushes the block along its guide or toward a drawn pose of it, and one
  # that has no pose left to start from extends the tree uniformly instead. Fresh seeds
  # 7730-7825, 30 s, side by side (scratch): against object_focus 0.97 without
  # stalled_extends, time ratio 0.89 (90 % bootstrap 0.81-0.99), evaluations 0.88; 0.97
  # against 0.9 (seeds 7430-7525) 0.90 (0.82-0.98). Without stalled_extends, 1.0 solved
  # 92/96: a tree whose poses were all passed over stalled
  object_focus: 1.0
  stalled_extends: true
  # nine in ten object growths aim at the guide's next poses, the rest at a drawn pose.
  # Fresh seeds 8130-8225, 30 s, side by side (scratch): against 0.8 (the default), time
  # ratio 0.84 (90 % bootstrap 0.76-0.93), evaluations 0.81, makes / breaks 7 / 6 against
  # 7.5 / 6; 1.0 against 0.9 (seeds 8230-8325) 0.94 (0.83-1.06), 7 / 6 against 6 / 5
  guide_bias: 0.9
seed: 0
