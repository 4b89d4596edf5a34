"""The LEAP hand cube task (Menagerie): composition, pairs, start, goal and gradients."""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from stratcli.goal import Goal, quat_angle
from stratcli.planner import Planner, walk_counts
from stratcli.scene import load_scene
from stratcli.solve import plan_scene
from stratcli.space import Segment, StratifiedSpace, Waypoint
from stratcli.stratum import State, licq_rank, stack_rows
from tests.markers import needs_menagerie

TASK = Path(__file__).resolve().parents[1] / "tasks" / "cube.yaml"
FINGERS = ("if", "mf", "rf", "th")
TIPS = {f"{f}_ds" for f in FINGERS}  # the distal bodies: tip pad and distal-link boxes

pytestmark = needs_menagerie


@pytest.fixture(scope="module")
def space() -> StratifiedSpace:
    return StratifiedSpace(load_scene(TASK))


def hand_bodies(m: mujoco.MjModel) -> list[str]:
    return [m.body(b).name for b in range(1, m.nbody) if m.body(b).name != "cube"]


def finger_qpos(m: mujoco.MjModel, finger: str) -> list[int]:
    """qpos addresses of one finger's four joints."""
    return [
        int(m.jnt_qposadr[j]) for j in range(m.njnt) if m.joint(j).name.startswith(f"{finger}_")
    ]


def touching(
    space: StratifiedSpace, pair: int, rng: np.random.Generator, q: np.ndarray, tries: int = 3000
) -> np.ndarray | None:
    """q with one finger's joints drawn within their limits until its tip is near the
    cube, then projected onto that tip's contact (cube held): a touch with no other pair
    in contact or penetrating. None after `tries` draws."""
    m = space.model
    finger = space.pairs[pair].body1[:2]
    adr = finger_qpos(m, finger)
    lo, hi = space.lower[adr], space.upper[adr]
    for _ in range(tries):
        qq = q.copy()
        qq[adr] = rng.uniform(lo, hi)
        if not 0.0 < space.gaps(qq)[pair] < 0.02:
            continue
        pr = space.project(qq, (pair,), object_free=False)
        if pr.converged and pr.active == (pair,) and not space.in_collision(pr.q):
            return pr.q
    return None


def test_object_distances_of_a_ball_joint(space: StratifiedSpace) -> None:
    # the object's part of the metric, from its rotation vectors alone: the same values
    # as the full tangent difference, and one pair of poses the same as one row
    rng = np.random.default_rng(5)
    Q = np.array([space.random_config(rng, space.start_q) for _ in range(12)])
    q = space.random_config(rng, space.start_q)
    D = space.differences(Q, q)[:, space.object_cols] * space.object_scale
    assert np.array_equal(space.object_distances(Q, q), np.sqrt(np.sum(D * D, axis=1)))
    assert space.object_distance(Q[0], q) == space.object_distances(Q[:1], q)[0]
    assert space.object_distances(Q[:1], Q[0])[0] < 1e-12


def test_composed_model(space: StratifiedSpace) -> None:
    scene, m = space.scene, space.model
    assert space.n == 19  # 16 finger joints + the cube's 3 tangent coordinates
    assert (m.nq, m.nv) == (20, 19)
    assert scene.passive_joints == ("cube_ball",) and scene.locked_joints == {}
    assert int(m.jnt_type[m.joint("cube_ball").id]) == int(mujoco.mjtJoint.mjJNT_BALL)
    assert len(space.object_cols) == 3 and len(space.robot_cols) == 16
    robot = {m.joint(j).name for j in range(m.njnt)} - {"cube_ball"}
    assert robot == {f"{f}_{j}" for f in FINGERS[:3] for j in ("mcp", "rot", "pip", "dip")} | {
        f"th_{j}" for j in ("cmc", "axl", "mcp", "ipl")
    }
    assert scene.min_contacts == 2
    assert len(scene.pairs) == 123  # |I|: 17 hand bodies against the cube + 106 hand pairs

    contact = [p for p in scene.pairs if p.contact]
    assert {(p.body1, p.body2) for p in contact} == {(t, "cube") for t in TIPS}
    assert all(p.stick and p.support and p.cone_deg == 80.0 for p in contact)
    # every fingertip geom (the tip pad mesh too) counts for its pair's distance
    tip_pad = {m.geom(f"{f}_tip").id for f in FINGERS}
    assert all(tip_pad & set(p.geom_ids1) for p in contact)
    cube_apart = {p.body1 for p in scene.pairs if not p.contact and p.body2 == "cube"}
    assert cube_apart == set(hand_bodies(m)) - TIPS and len(cube_apart) == 13


def test_hand_pairs_are_the_models_own_collision_filter(space: StratifiedSpace) -> None:
    """Hand against hand: exactly the pairs MuJoCo would collide (not parent and child,
    not excluded by Menagerie's <contact> section)."""
    m = space.model
    excluded = {int(s) for s in m.exclude_signature}  # body1 << 16 + body2
    collide = set()
    for a, b in itertools.combinations(hand_bodies(m), 2):
        ia, ib = sorted((m.body(a).id, m.body(b).id))
        if ia == m.body_parentid[ib] or ib == m.body_parentid[ia]:
            continue
        if (ia << 16) + ib in excluded:
            continue
        collide.add(frozenset((a, b)))
    hand = {frozenset((p.body1, p.body2)) for p in space.pairs if "cube" not in (p.body1, p.body2)}
    assert hand == collide and len(hand) == 106
    assert not any(p.contact for p in space.pairs if frozenset((p.body1, p.body2)) in hand)


def test_start_is_open_and_penetration_free(space: StratifiedSpace) -> None:
    q = space.start_q
    assert space.in_collision(q) == []
    phi = space.gaps(q)
    tips = [i for i, p in enumerate(space.pairs) if p.contact]
    # near the cube but touching nothing: every fingertip 1-5 cm away
    assert all(0.01 < phi[i] < 0.05 for i in tips), phi[tips]
    apart = [i for i, p in enumerate(space.pairs) if not p.contact]
    assert float(np.min(phi[apart])) > 0.005  # [m]
    assert space.state_at(q).active == ()
    np.testing.assert_allclose(q[0:4], [1, 0, 0, 0])


def test_goal_is_120_degrees_about_the_palm_normal(space: StratifiedSpace) -> None:
    scene, q0 = space.scene, space.start_q
    assert scene.goal.ball is not None
    joint, adr, target, tol = scene.goal.ball
    assert (joint, adr) == ("cube_ball", 0) and tol <= math.radians(10.0)
    goal = np.array(target)
    assert math.degrees(quat_angle(q0[0:4], goal)) == pytest.approx(120.0)
    # the turn from start to goal is about the world z axis (the palm normal)
    start_inv = np.zeros(4)
    mujoco.mju_negQuat(start_inv, q0[0:4])
    turn = np.zeros(4)
    mujoco.mju_mulQuat(turn, goal, start_inv)
    axis = turn[1:] / np.linalg.norm(turn[1:])
    assert abs(axis[2]) == pytest.approx(1.0)
    rotvec = np.zeros(3)
    mujoco.mju_quat2Vel(rotvec, turn, 1.0)
    np.testing.assert_allclose(rotvec, [0, 0, -math.radians(120)], atol=1e-9)  # clockwise

    g = Goal(scene.goal)
    assert g.distance(q0) == pytest.approx(12.0) and not g.reached(q0)

    def turned(deg: float) -> np.ndarray:
        q = q0.copy()
        mujoco.mju_axisAngle2Quat(q[0:4], np.array([0.0, 0.0, 1.0]), math.radians(deg))
        return q

    assert g.reached(turned(-120.0)) and g.reached(turned(-112.0))
    assert not g.reached(turned(-105.0)) and not g.reached(turned(120.0))
    assert g.reached(g.apply(q0))


def test_fingertip_gradients_match_finite_differences(space: StratifiedSpace) -> None:
    """Every fingertip-cube pair, at seeded configurations near contact (any cube
    orientation), over all 19 tangent coordinates. The tip pad is a mesh (its convex
    hull), whose witness points jump at hull edges and vertices: the tolerance is 1e-4
    relative, looser than for primitives; on these samples the match is ~1e-9."""
    rng = np.random.default_rng(0)
    geo, m = space.geo, space.model
    tips = [i for i, p in enumerate(space.pairs) if p.contact]
    for i in tips:
        checked = 0
        for _ in range(40):
            q = space.start_q.copy()
            u = rng.normal(size=4)
            q[0:4] = u / np.linalg.norm(u)  # a random cube orientation
            qc = touching(space, i, rng, q, tries=200)
            if qc is None:
                continue
            # a little off the contact: robot and cube moved
            dq = np.zeros(m.nv)
            dq[space.object_cols] = rng.normal(0.0, 0.01, 3)
            q = geo.integrate(space.perturb(rng, qc, 0.01), dq)
            geo.set_qpos(q)
            if geo.evaluate()[i] >= geo.cutoff:
                continue
            g = geo.gradient(i).copy()
            fd = np.zeros(m.nv)
            for dof in space.all_cols:
                for sgn in (1.0, -1.0):
                    step = np.zeros(m.nv)
                    step[dof] = sgn * 1e-6
                    qq = q.copy()
                    mujoco.mj_integratePos(m, qq, step, 1.0)
                    geo.set_qpos(qq)
                    fd[dof] += sgn * geo.evaluate()[i] / 2e-6
            err = float(np.linalg.norm(g[space.all_cols] - fd[space.all_cols]))
            assert err <= 1e-4 * max(1.0, float(np.linalg.norm(fd))), (space.pairs[i].name, g, fd)
            assert np.any(g[space.object_cols] != 0.0)  # the cube's turn moves the gap
            checked += 1
            if checked == 5:
                break
        assert checked == 5, space.pairs[i].name


def tip_pairs(space: StratifiedSpace) -> dict[str, int]:
    return {p.body1: i for i, p in enumerate(space.pairs) if p.contact}


def thumb_index_grasp(space: StratifiedSpace, rng: np.random.Generator) -> State:
    """A state with the thumb and index tips on the cube (sticking), nothing else touching."""
    m = space.model
    pair = tip_pairs(space)
    th, idx = pair["th_ds"], pair["if_ds"]
    for _ in range(20):
        q_th = touching(space, th, rng, space.start_q)
        q_if = touching(space, idx, rng, space.start_q)
        if q_th is None or q_if is None:
            continue
        cand = q_th.copy()
        cand[finger_qpos(m, "if")] = q_if[finger_qpos(m, "if")]
        if not space.in_collision(cand) and space.state_at(cand).active == tuple(sorted((th, idx))):
            return space.state_at(cand)
    raise AssertionError("no thumb-index grasp found")


def turn(space: StratifiedSpace, q: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """q with the cube turned by `angle` [rad] about the world axis `axis`."""
    dq = np.zeros(space.nv)
    dq[space.object_cols] = angle * axis / np.linalg.norm(axis)
    return space.geo.integrate(q, dq)


def test_two_sticking_fingertips_leave_a_leaf_of_dimension_13(space: StratifiedSpace) -> None:
    """Thumb and index on the cube: six pin rows of rank six over the 19 coordinates, so
    the leaf has dimension n - |A| - 2|A_s| = 19 - 2 - 4 = 13, and the cube may turn; with
    one of them only, it may not (min_contacts: 2)."""
    pair = tip_pairs(space)
    th, idx = pair["th_ds"], pair["if_ds"]
    state = thumb_index_grasp(space, np.random.default_rng(1))
    assert {a.pair for a in state.anchors} == {th, idx}
    assert space.supported(state.active) and not space.supported((th,))
    rows = stack_rows(space.geo, state.active, state.anchors, space.all_cols, space.offset)
    assert rows.J.shape == (6, 19)
    np.testing.assert_allclose(rows.h, 0.0, atol=1e-9)  # recorded where they are
    rank = licq_rank(rows.J)
    assert rank == 6 and space.n - rank == space.n - len(state.active) - 2 * 2 == 13


def test_a_new_fingertip_is_placed_without_moving_the_held_one(space: StratifiedSpace) -> None:
    """Holding the index tip, the thumb is placed with the columns that leave it be: the
    index finger's joints are not among them, and its contact is still held after."""
    rng = np.random.default_rng(2)
    m = space.model
    pair = tip_pairs(space)
    idx, th = pair["if_ds"], pair["th_ds"]
    q = touching(space, idx, rng, space.start_q)
    assert q is not None
    cols = space.free_cols((idx,))
    index_dofs = {int(m.jnt_dofadr[m.joint(f"if_{j}").id]) for j in ("mcp", "rot", "pip", "dip")}
    assert set(cols.tolist()) == set(space.robot_cols.tolist()) - index_dofs
    np.testing.assert_array_equal(space.free_cols(()), space.robot_cols)
    assert space.moved_by(th, cols) and not space.moved_by(idx, cols)
    desired = space.difference(q, turn(space, q, np.array([0.0, 0.0, -1.0]), 0.2))
    placed = 0
    for _ in range(30):
        pr = space.place_contact(rng, q, th, desired, cols)
        if pr is None:
            continue
        placed += 1
        np.testing.assert_array_equal(pr.q[finger_qpos(m, "if")], q[finger_qpos(m, "if")])
        assert {idx, th} <= set(pr.active)
    assert placed >= 3


def test_a_fingertips_chain_is_its_fingers_joints(space: StratifiedSpace) -> None:
    """`chain_cols`: a two-tip candidate takes each tip's finger from a posture that
    placed it before, so a tip's chain must be its own finger's four joints, no more."""
    m = space.model
    pair = tip_pairs(space)
    for finger, joints in (
        ("if", ("mcp", "rot", "pip", "dip")),
        ("th", ("cmc", "axl", "mcp", "ipl")),
    ):
        dofs = {int(m.jnt_dofadr[m.joint(f"{finger}_{j}").id]) for j in joints}
        chain = space.chain_cols(pair[f"{finger}_ds"], space.robot_cols)
        assert set(chain.tolist()) == dofs
    idx = pair["if_ds"]
    assert len(space.chain_cols(idx, space.free_cols((idx,)))) == 0


def test_a_push_of_two_tips_turns_the_cube(space: StratifiedSpace) -> None:
    """From a thumb-index grasp, a push toward a turn both cones admit moves the cube. A
    push's progress is the object's: judged against the whole step (the finger joints'
    radians), every such push had ended 'stuck' at its first step."""
    rng = np.random.default_rng(3)
    state = thumb_index_grasp(space, rng)
    pushed = 0
    for _ in range(40):
        axis = rng.normal(size=3)
        target = turn(space, state.q, axis, 0.3)
        desired = space.difference(state.q, target)
        if space.push_alignment(state.q, state.active, desired) <= 0.05:
            continue
        seg = space.within(state, target, max_steps=10, drive_object=True)
        if seg.end == "stuck":
            assert seg.waypoints, "a push the cones admit made no step"
        if seg.waypoints:
            moved = space.difference(state.q, seg.waypoints[-1].state.q)[space.object_cols]
            assert np.linalg.norm(moved) > 1e-3
            pushed += 1
    assert pushed >= 2


def test_a_regrasp_lets_go_of_the_contact_whose_cone_refuses(space: StratifiedSpace) -> None:
    """Of two held tips, the one to break is the one whose cone refuses the asked turn:
    kept, it would make every new placement useless."""
    rng = np.random.default_rng(4)
    state = thumb_index_grasp(space, rng)
    planner = Planner(space, seed=0)
    found = 0
    for _ in range(200):
        desired = space.difference(state.q, turn(space, state.q, rng.normal(size=3), 0.2))
        score = {j: space.push_alignment(state.q, (j,), desired) for j in state.active}
        good = [j for j, v in score.items() if v > 0.05]
        bad = [j for j, v in score.items() if v < -0.05]
        if len(good) == 1 and len(bad) == 1:
            assert planner._to_let_go(state, desired) == bad[0]
            found += 1
    assert found >= 3


# a seed `strat bench tasks/cube.yaml --trials 48 --time-limit 60` solved in 16.8 s (at 436901e)
GAIT_SEED = 47


def test_a_regrasp_that_cannot_let_go_of_one_tip_lets_go_of_the_other(
    space: StratifiedSpace, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Where the contact a regrasp picks cannot be let go (its way off runs into something
    that must stay apart), the growth lets go of another held contact rather than count
    the pose as failed: a T-block hand wedged between the block and an obstacle tried the
    same break at the same pose again and again."""
    state = thumb_index_grasp(space, np.random.default_rng(4))
    planner = Planner(space, seed=0)
    planner._add(-1, (Waypoint(state, "start"),))
    planner.push_fails[0] = 99  # the node pushes no more: the growth goes to its regrasp
    target = turn(space, state.q, np.array([0.0, 0.0, 1.0]), 0.2)
    tried: list[int] = []
    real = space.break_contact

    def wedged_once(st: State, pair: int) -> Segment:
        tried.append(pair)
        return Segment((), "apart") if len(tried) == 1 else real(st, pair)

    monkeypatch.setattr(space, "break_contact", wedged_once)
    planner._grow_object(target)
    assert len(tried) >= 2 and tried[0] != tried[1]
    assert set(tried[:2]) == set(state.active)


def test_the_gait_is_forced_without_breaks_the_cube_does_not_turn_120_degrees() -> None:
    """The regrasp is forced: with breaks forbidden (`planner.breaks: false`, an
    ablation) the planner does not reach the goal in 40 s and its closest plan breaks
    nothing; the same seed with breaks allowed reaches it, breaking fingertip contacts on
    the way. Not a timing test: the second run ends when it solves (then its tree is the
    seed's), the limit of 150 s only bounds a failure."""
    scene = load_scene(TASK)
    held = dataclasses.replace(scene, planner=scene.planner.model_copy(update={"breaks": False}))
    stuck = plan_scene(held, seed=GAIT_SEED, time_limit=40.0)
    assert not stuck.solved
    assert walk_counts(stuck.path)[1] == 0  # no break on the way to its closest node
    assert stuck.stats.goal_distance > 1.0
    gait = plan_scene(scene, seed=GAIT_SEED, time_limit=150.0)
    assert gait.solved, gait.status
    makes, breaks, _ = walk_counts(gait.path)
    assert breaks >= 1 and makes >= breaks + 2  # regrasps, and two tips hold at the end
