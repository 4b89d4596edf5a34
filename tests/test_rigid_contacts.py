"""Two sticking contacts of one rigid robot body (tasks/ablation/fork_push.yaml: a planar
fork whose two tines, 4 cm apart, push a 10 x 5 cm block): their pins' rows stay full rank,
the two are made, placed and broken together, and an approach keeps clear of the block."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from stratcli.scene import load_scene
from stratcli.space import StratifiedSpace
from stratcli.stratum import licq_rank, stack_rows
from stratcli.tree import State, Waypoint

TASKS = Path(__file__).resolve().parent.parent / "tasks" / "ablation"


@pytest.fixture(scope="module")
def fork() -> StratifiedSpace:
    return StratifiedSpace(load_scene(TASKS / "fork_push.yaml"))


def pose(space: StratifiedSpace, **qpos: float) -> np.ndarray:
    q = space.start_q.copy()
    m = space.model
    for name, value in qpos.items():
        q[m.joint(name).qposadr[0]] = value
    return q


def on_face(space: StratifiedSpace, gap: float) -> np.ndarray:
    """The fork turned a quarter so that its tines (at x = -/+2 cm) sit `gap` [m] below
    the block's -y face, the block at the origin."""
    return pose(space, fork_x=0.0, fork_y=-0.025 - 0.01 - gap, fork_yaw=math.pi / 2)


def pinned(space: StratifiedSpace) -> State:
    q = on_face(space, 0.5 * space.contact_tol)
    space.proj.evaluate(q)
    active = (0, 1)
    return State(q, active, space.proj.record_anchors(set(active), ()))


def test_the_tines_are_rigid_partners_and_independent_fingers_are_not(
    fork: StratifiedSpace,
) -> None:
    assert fork.rigid_partners(0, (0, 1)) == (0, 1)
    fingers = StratifiedSpace(load_scene(TASKS / "two_finger_push.yaml"))
    assert fingers.rigid_partners(0, (0, 1)) == (0,)


def test_two_pins_on_one_rigid_body_drop_the_row_along_their_line(fork: StratifiedSpace) -> None:
    """Each pin holds 3 rows, but the tines' distance equals the block points' distance
    by rigidity: 5 independent rows, not 6 (LICQ would refuse 6)."""
    st = pinned(fork)
    geo = fork.proj.geo
    cols = np.arange(fork.model.nv)
    fork.proj.evaluate(st.q)
    rows = stack_rows(geo, st.active, st.anchors, cols, fork.offset)
    assert rows.J.shape[0] == 5 - 2  # less the two constant height rows of a planar task
    assert licq_rank(rows.J) == rows.J.shape[0]
    # the rows' Jacobian against finite differences of their residuals
    rng = np.random.default_rng(0)
    for _ in range(3):
        dq = rng.normal(size=fork.model.nv) * 1e-6
        q1 = geo.integrate(st.q, dq)
        fork.proj.evaluate(q1)
        h1 = stack_rows(geo, st.active, st.anchors, cols, fork.offset).h
        np.testing.assert_allclose(h1 - rows.h, rows.J @ dq, atol=1e-10)


def test_both_tines_are_made_together_and_let_go_together(fork: StratifiedSpace) -> None:
    q = on_face(fork, fork.cfg.standoff)
    made = fork.make(fork.state_at(q), (0, 1))
    assert made.end == "contact" and made.last is not None
    assert made.last.active == (0, 1) and len(made.last.anchors) == 2
    broken = fork.break_contact(made.last, (0, 1))
    assert broken.end == "broken" and broken.last is not None
    assert broken.last.active == ()
    gaps = fork.gaps(broken.last.q)
    assert min(gaps[0], gaps[1]) >= fork.cfg.standoff - 1e-9


def test_a_placement_puts_both_tines_on_one_face_that_pushes(fork: StratifiedSpace) -> None:
    rng = np.random.default_rng(1)
    desired = np.zeros(fork.model.nv)
    desired[fork.object_cols[1]] = 0.05  # the block along +y: its -y face pushes that way
    placed = [fork.place_contacts(rng, fork.start_q, (0, 1), desired) for _ in range(20)]
    ok = [p for p in placed if p is not None]
    assert ok, "no placement of the two tines in 20 draws"
    geo = fork.proj.geo
    for p in ok:
        assert {0, 1} <= set(p.active)
        fork.proj.evaluate(p.q)
        n0, n1 = geo.witness(0)[2], geo.witness(1)[2]
        assert float(n0 @ n1) > 0.99  # one face
        assert fork.push_alignment(p.q, (0, 1), desired) > 0.0


def test_an_approach_under_quasistatic_mechanics_keeps_half_the_standoff_from_the_block(
    fork: StratifiedSpace,
) -> None:
    """The fork passes along the block's -y face from one end to the other, 1.5 cm below
    it, toward a pose 5 mm below it: it slides along at half the standoff (1 cm), not at
    slide_gap (5 mm), leaving room for the error of execution."""
    start = pose(fork, fork_x=-0.08, fork_y=-0.025 - 0.01 - 0.015, fork_yaw=math.pi / 2)
    target = pose(fork, fork_x=0.08, fork_y=-0.025 - 0.01 - 0.005, fork_yaw=math.pi / 2)
    seg = fork.within(
        fork.state_at(start), target, max_steps=60, object_free=False, avoid=fork.support
    )
    assert seg.waypoints
    gaps = [min(fork.gaps(w.state.q)[:2]) for w in seg.waypoints]
    assert min(gaps) >= 0.5 * fork.cfg.standoff - fork.contact_tol
    # and the gap was at stake: the target itself is nearer
    assert min(fork.gaps(target)[:2]) < 0.5 * fork.cfg.standoff


@pytest.fixture(scope="module")
def fingertips() -> StratifiedSpace:
    return StratifiedSpace(load_scene(TASKS / "tblock_two_finger.yaml"))


def test_two_pins_of_the_franka_fingertips_also_hold_their_roll(
    fingertips: StratifiedSpace,
) -> None:
    """The open gripper's two fingertips pinned to the T: 5 pin rows leave the hand free
    to turn about the line through the pins; a sixth row holds that turn, full rank, and
    its Jacobian is the relative angular velocity along that line (finite differences of
    the two bodies' orientations)."""
    from scipy.spatial.transform import Rotation

    space = fingertips
    q0 = space.start_q.copy()
    space.proj.evaluate(q0)
    active = (0, 1)
    anchors = space.proj.record_anchors(set(active), ())
    geo = space.proj.geo
    cols = space.all_cols  # the arm's and the block's: the locked fingers' are not free
    rows = stack_rows(geo, active, anchors, cols, space.offset)
    assert rows.J.shape[0] == 6
    assert licq_rank(rows.J) == 6
    finger = int(geo.body1[0])
    block = int(geo.body2[0])
    d = geo.data

    def frames() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a = geo.to_world(finger, anchors[0].local1)
        b = geo.to_world(int(geo.body1[1]), anchors[1].local1)
        return d.xmat[finger].reshape(3, 3).copy(), d.xmat[block].reshape(3, 3).copy(), a - b

    space.proj.evaluate(q0)
    R0f, R0b, line = frames()
    u = line / np.linalg.norm(line)
    rng = np.random.default_rng(0)
    for _ in range(3):
        dq = np.zeros(space.model.nv)
        dq[cols] = rng.normal(size=len(cols)) * 1e-6
        q1 = geo.integrate(q0, dq)
        space.proj.evaluate(q1)
        h1 = stack_rows(geo, active, anchors, cols, space.offset).h
        np.testing.assert_allclose((h1 - rows.h)[:5], rows.J[:5] @ dq[cols], atol=1e-10)
        R1f, R1b, _ = frames()
        turn = Rotation.from_matrix(R1f @ R0f.T).as_rotvec()
        turn -= Rotation.from_matrix(R1b @ R0b.T).as_rotvec()
        assert abs(float(u @ turn) - float(rows.J[5] @ dq[cols])) < 1e-11
    space.proj.evaluate(q0)


def test_a_planar_fork_has_no_roll_to_hold(fork: StratifiedSpace) -> None:
    st = pinned(fork)
    fork.proj.evaluate(st.q)
    cols = np.arange(fork.model.nv)
    rows = stack_rows(fork.proj.geo, st.active, st.anchors, cols, fork.offset)
    assert rows.J.shape[0] == 3 and not np.any(rows.h[3:])


def test_a_break_of_two_contacts_opens_each_gap_not_their_sum() -> None:
    """Two gaps whose gradients disagree (a fingertip on a side, its partner on an edge):
    the ascent of their sum closes the first; the break's direction opens both at one rate.
    Gradients that oppose each other have no such direction: the sum's is kept."""
    from stratcli.moves import _each_rising

    P, winv = np.eye(2), np.array([1.0, 4.0])
    G = np.array([[1.0, 0.0], [-2.0, 0.1]])
    d_sum = P @ (winv * G.sum(axis=0))
    assert float(G[0] @ d_sum) < 0.0  # the sum's ascent closes the first gap
    d = _each_rising(P, winv, G, d_sum)
    np.testing.assert_allclose(G @ d, [1.0, 1.0], atol=1e-12)
    # within a stratum's tangent space (here: the second coordinate held), still one rate
    P1 = np.diag([1.0, 0.0])
    G1 = np.array([[1.0, 0.3], [2.0, -1.0]])
    d1 = _each_rising(P1, winv, G1[:1], P1 @ (winv * G1[0]))
    assert d1[1] == 0.0 and float(G1[0] @ d1) == pytest.approx(1.0)
    opposed = np.array([[1.0, 0.0], [-1.0, 0.0]])
    d_opp = P @ (winv * opposed.sum(axis=0))
    assert _each_rising(P, winv, opposed, d_opp) is d_opp


def test_the_press_moves_the_pins_of_one_rigid_body_by_one_vector(fork: StratifiedSpace) -> None:
    """The tines pinned 0.9 and 0.1 contact tolerances from the block's face (the fork
    turned a little): the press moves both anchors' block points into the block by one
    vector, so they still lie as the tines' points do, and no tine is pressed past the
    depth the less deep one allows. Each moved along its own normal by its own depth, the
    two block points would shift 0.8 tolerances against each other, a shift no press
    could hold with both tines pinned."""
    tol = fork.contact_tol
    # tine b (x = +2 cm, along the fork's y) further from the face: a small turn
    q = pose(fork, fork_x=0.0, fork_y=-0.025 - 0.01 - 0.5 * tol, fork_yaw=math.pi / 2 + 20.0 * tol)
    fork.proj.evaluate(q)
    gaps = fork.gaps(q)[:2] / tol
    assert abs(gaps[0] - gaps[1]) > 0.3  # the two tines at different gaps
    active = (0, 1)
    st = State(q, active, fork.proj.record_anchors(set(active), ()))
    path = [Waypoint(st, "within"), Waypoint(st, "within")]
    moved = fork.press._anchors(path)
    geo = fork.proj.geo
    fork.proj.evaluate(q)
    a, b = (moved[(x.pair, x.local1.tobytes(), x.local2.tobytes())] for x in st.anchors)
    block = int(geo.body2[0])
    robot = [geo.to_world(int(geo.body1[x.pair]), x.local1) for x in (a, b)]
    obj = [geo.to_world(block, x.local2) for x in (a, b)]
    np.testing.assert_allclose(obj[1] - obj[0], robot[1] - robot[0], atol=1e-9)
    shift = obj[0] - robot[0]
    assert float(np.linalg.norm(shift)) > 0.2 * tol  # moved, into the block
    assert float(np.linalg.norm(shift)) <= (fork.press.depth + min(gaps) * tol) + 1e-9
