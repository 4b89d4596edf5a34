"""The paper's Figure 2 and Section III on the library: the frontier condition and cones.

A point robot sliding along the floor toward the corner stays in S_{floor} and its limit
lies in S_{floor, wall}; no edge contains the corner. On the planar pushing task, the
contact cone admits a push along the normal and rejects a pull and a turn about the
contact point.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from stratcli.scene import load_scene
from stratcli.space import StratifiedSpace
from stratcli.stratum import State, licq_rank, stack_rows

TASKS = Path(__file__).resolve().parents[1] / "tasks"
FLOOR, WALL = 0, 1
CORNER = np.array([0.95, 0.05])  # robot (radius 0.05) touching the floor (y = 0) and wall (x = 1)


@pytest.fixture(scope="module")
def point2d() -> StratifiedSpace:
    return StratifiedSpace(load_scene(TASKS / "point2d.yaml"))


@pytest.fixture(scope="module")
def push() -> StratifiedSpace:
    """planar_push with 1 cm steps (the counts below are of such steps)."""
    scene = load_scene(TASKS / "planar_push.yaml")
    return StratifiedSpace(replace(scene, planner=scene.planner.model_copy(update={"step": 0.01})))


def dimension(space: StratifiedSpace, state: State) -> int:
    space.proj.evaluate(state.q)
    rows = stack_rows(space.geo, state.active, state.anchors, space.all_cols, space.offset)
    return space.n - licq_rank(rows.J)


def floor_state(space: StratifiedSpace, x: float = 0.3) -> State:
    pr = space.proj.project(np.array([x, 0.06]), (FLOOR,), (), space.all_cols)
    assert pr.converged and pr.active == (FLOOR,)
    return State(pr.q, pr.active, pr.anchors)


# --------------------------------------------------------------------- frontier condition
@pytest.mark.parametrize("target", [(1.3, 0.05), (1.3, -0.2), (0.95, 0.3)])
def test_sliding_along_the_floor_reaches_the_corner_in_the_limit(
    point2d: StratifiedSpace, target: tuple[float, float]
) -> None:
    """Every waypoint lies in S_{floor}; the segment ends in S_{floor, wall}, A grows."""
    space = point2d
    start = floor_state(space)
    seg = space.within(start, np.array(target), max_steps=100)
    assert seg.end == "contact"
    *edge, last = seg.waypoints
    assert len(edge) >= 10
    wall_gaps = []
    for wp in edge:
        phi = space.gaps(wp.state.q)
        assert wp.state.active == (FLOOR,)
        assert wp.move == "within"
        assert abs(phi[FLOOR] - space.offset) < 1e-6  # on the floor
        wall_gap = CORNER[0] - wp.state.q[0]  # true gap; phi is capped at the cut-off
        if wall_gap < space.cfg.cutoff:
            assert phi[WALL] == pytest.approx(wall_gap, abs=1e-9)
        else:  # beyond the cut-off: a lower bound, at least the cut-off
            assert space.cfg.cutoff <= phi[WALL] <= wall_gap + 1e-9
        assert wall_gap > space.contact_tol  # strictly off the wall
        assert dimension(space, wp.state) == 1
        wall_gaps.append(wall_gap)
    assert np.all(np.diff(wall_gaps) < 0)  # closing on the corner
    assert wall_gaps[-1] <= 2 * space.cfg.step  # arbitrarily close, up to the step
    # the limit: the corner stratum, whose set holds every contact of the edge's
    assert last.state.active == (FLOOR, WALL)
    assert set(start.active) < set(last.state.active)
    assert last.move == "make"
    np.testing.assert_allclose(space.gaps(last.state.q), space.offset, atol=1e-6)
    np.testing.assert_allclose(last.state.q, CORNER + [-space.offset, space.offset], atol=1e-6)
    assert dimension(space, last.state) == 0


def test_a_converging_sequence_on_the_floor(point2d: StratifiedSpace) -> None:
    """q_k -> corner along the floor: A(q_k) = {floor} while the wall gap exceeds the
    contact tolerance, and A(limit) = {floor, wall} (eq. frontier)."""
    space = point2d
    off = space.offset
    limit = CORNER + [-off, off]
    for k in range(12):
        gap = 0.2 * 0.5**k
        q = limit - [gap, 0.0]
        active = space.state_at(q).active
        if gap + off > space.contact_tol:
            assert active == (FLOOR,), (k, gap)
        else:
            assert active == (FLOOR, WALL), (k, gap)  # within the tolerance band: the corner
    assert space.state_at(limit).active == (FLOOR, WALL)


def test_neither_edge_contains_the_corner(point2d: StratifiedSpace) -> None:
    """A configuration touching both surfaces is labelled {floor, wall}, never one alone."""
    space = point2d
    tol = space.contact_tol
    rng = np.random.default_rng(0)
    for _ in range(30):
        gaps = rng.uniform(-0.4 * tol, tol, 2)  # touching (up to tolerance) both
        q = CORNER + [-gaps[1], gaps[0]]
        phi = space.gaps(q)
        np.testing.assert_allclose(phi, gaps, atol=1e-9)
        assert space.state_at(q).active == (FLOOR, WALL)
        # asking for one edge alone still lands on (and is labelled) the corner
        for edge in ((FLOOR,), (WALL,)):
            pr = space.proj.project(q, edge, (), space.all_cols)
            assert pr.converged, pr.reason
            assert pr.active == (FLOOR, WALL)


def test_make_and_break_cross_one_edge_of_the_stratum_graph(point2d: StratifiedSpace) -> None:
    """Making the wall contact from the floor adds it (A subset of B); breaking it goes back."""
    space = point2d
    start = floor_state(space, x=0.93)
    made = space.make(start, WALL)
    assert made.end == "contact"
    corner = made.last
    assert corner is not None and corner.active == (FLOOR, WALL)
    for wp in made.waypoints:
        assert set(start.active) <= set(wp.state.active)  # the floor is held throughout
        assert abs(space.gaps(wp.state.q)[FLOOR] - space.offset) < 1e-6
    broken = space.break_contact(corner, WALL)
    assert broken.end == "broken"
    assert broken.last is not None and broken.last.active == (FLOOR,)
    phi = space.gaps(broken.last.q)
    assert phi[WALL] >= 3 * space.contact_tol
    assert abs(phi[FLOOR] - space.offset) < 1e-6


def test_free_space_is_open_and_full_dimensional(point2d: StratifiedSpace) -> None:
    space = point2d
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = np.array([rng.uniform(0.0, 0.9), rng.uniform(0.1, 1.0)])
        st = space.state_at(q)
        assert st.active == ()
        assert dimension(space, st) == 2


# ---------------------------------------------------------------------------- the cone
D = 0.005  # [m] a small step
W = 0.05  # [rad] a small turn


@pytest.fixture(scope="module")
def pushing(push: StratifiedSpace) -> tuple[StratifiedSpace, State]:
    """The pusher touching the block's -x face, slightly off its centre line."""
    space = push
    q0 = np.array([-0.0655, 0.005, 0.0, 0.0, 0.0])
    pr = space.proj.project(q0, (0,), (), space.robot_cols)
    assert pr.converged and pr.active == (0,)
    assert space.pairs[0].name == "push" and space.pairs[0].cone_deg == 45
    return space, State(pr.q, pr.active, pr.anchors)


def cone_at(space: StratifiedSpace, state: State) -> list:
    space.proj.evaluate(state.q)
    return space.cones.data(state.active)


def test_cone_data_at_the_face(pushing: tuple[StratifiedSpace, State]) -> None:
    space, st = pushing
    assert space.supported(st.active)  # one support contact: the block may move
    assert len(space.cols_for(st.active)) == 5
    cone = cone_at(space, st)
    assert len(cone) == 1
    pair, J, n_in, cosa, Jc, body, p_obj = cone[0]
    assert pair == 0
    assert body == space.geo.body2[0] and p_obj.shape == (3,)  # the block's contact point
    np.testing.assert_allclose(n_in, [1.0, 0.0, 0.0], atol=1e-9)  # into the block
    assert cosa == pytest.approx(np.cos(np.radians(45)))
    assert J.shape == Jc.shape == (3, space.nv)
    np.testing.assert_allclose(J[:, :2], 0.0)  # only object coordinates move its point


def _turn_about_contact(space: StratifiedSpace, st: State) -> np.ndarray:
    """Object step that rotates the block by W about its contact point (to first order)."""
    space.proj.evaluate(st.q)
    _, p2, _ = space.geo.witness(0)
    r = np.array([st.q[2], st.q[3]]) - p2[:2]  # contact point -> block centre
    step = np.zeros(space.nv)
    step[2:5] = [-W * r[1], W * r[0], W]
    return step


def test_cone_accepts_a_push_along_the_normal(pushing: tuple[StratifiedSpace, State]) -> None:
    space, st = pushing
    cone = cone_at(space, st)
    assert space.cones.ok(cone, np.array([D, 0.0, D, 0.0, 0.0]))
    # and anything inside the 45 degree half-angle, rejected outside it
    # the planner keeps a margin inside the 45 degree cone (cos + 0.02, about 1.6 degrees)
    for deg, ok in ((0, True), (30, True), (43, True), (44, False), (46, False), (80, False)):
        a = np.radians(deg)
        for s in (1.0, -1.0):
            step = np.array([0.0, 0.0, D * np.cos(a), s * D * np.sin(a), 0.0])
            assert space.cones.ok(cone, step) is ok, deg
    # the robot rearranging itself with the object still is always allowed
    assert space.cones.ok(cone, np.array([0.0, D, 0.0, 0.0, 0.0]))


def test_cone_rejects_a_pull(pushing: tuple[StratifiedSpace, State]) -> None:
    space, st = pushing
    cone = cone_at(space, st)
    assert not space.cones.ok(cone, np.array([-D, 0.0, -D, 0.0, 0.0]))  # dragged toward -x
    assert not space.cones.ok(cone, np.array([0.0, 0.0, -D, 0.0, 0.0]))


def test_cone_rejects_a_turn_about_the_contact_point(
    pushing: tuple[StratifiedSpace, State],
) -> None:
    space, st = pushing
    cone = cone_at(space, st)
    step = _turn_about_contact(space, st)
    _, J, _, _, Jc, *_ = cone[0]
    assert np.linalg.norm(J @ step) < 1e-9  # the contact point stays
    assert np.linalg.norm(Jc @ step) > 1e-3  # while the block moves
    assert not space.cones.ok(cone, step)
    # a turn about the block's centre moves the contact point sideways: rejected too
    assert not space.cones.ok(cone, np.array([0.0, 0.0, 0.0, 0.0, W]))


def test_the_cone_test_of_many_motions_at_once_agrees_with_one_at_a_time(
    pushing: tuple[StratifiedSpace, State],
) -> None:
    """`_cones_admit` (the push direction's candidates, all at once) gives `_cone_ok`'s
    answer for every motion: random ones, pushes, pulls, a turn about the contact point."""
    space, st = pushing
    cone = cone_at(space, st)
    ob = space.object_cols
    rng = np.random.default_rng(0)
    steps = [rng.normal(size=space.nv) * D for _ in range(200)]
    steps += [
        np.array([D, 0.0, D, 0.0, 0.0]),
        np.array([0.0, 0.0, -D, 0.0, 0.0]),
        _turn_about_contact(space, st),
        np.zeros(space.nv),
    ]
    for margin in (0.02, 0.03):
        batch = space.cones.admit(cone, np.array([x[ob] for x in steps]), margin=margin)
        one = [space.cones.ok(cone, x, margin=margin) for x in steps]
        assert batch.tolist() == one
        assert 0 < sum(one) < len(one)  # both answers occur
    assert space.cones.admit([], np.array([steps[0][ob], np.zeros(len(ob))]), 0.02).tolist() == [
        False,
        True,
    ]


def test_within_stops_at_the_cone(pushing: tuple[StratifiedSpace, State]) -> None:
    """The moves honour the cone: a push advances the block, a pull or a turn stops at once."""
    space, st = pushing
    q = st.q
    # a push steers by the block alone; the robot follows as the contact requires
    seg = space.within(st, q + [0.0, 0.0, 0.05, 0.0, 0.0], max_steps=5, drive_object=True)
    assert len(seg.waypoints) == 5
    assert seg.last is not None and seg.last.q[2] > 0.01 and seg.last.active == (0,)
    for target in (q + [-0.03, 0.0, -0.05, 0.0, 0.0], q + [0.0, 0.0, 0.0, 0.0, 0.5]):
        seg = space.within(st, target, max_steps=5)
        assert seg.end == "cone" and seg.waypoints == ()


def test_push_alignment_sign(pushing: tuple[StratifiedSpace, State]) -> None:
    space, st = pushing
    assert space.push_alignment(st.q, st.active, np.array([0.0, 0.0, D, 0.0, 0.0])) > 0
    assert space.push_alignment(st.q, st.active, np.array([0.0, 0.0, -D, 0.0, 0.0])) < 0
    assert space.push_alignment(st.q, st.active, _turn_about_contact(space, st)) < 0
