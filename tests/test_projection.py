"""Tests of projection onto a stratum, with relabelling (stratcli.projection.Projector).

A projection lands on h_A = 0 within tolerance; a surface met on the way stops it and
joins the active set, so the result is labelled by the set reached, not the one asked;
an apart pair stops it with reason "apart" instead of being passed through.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from stratcli.distance import Geometry
from stratcli.projection import Projector
from stratcli.scene import PairSpec, load_scene
from stratcli.space import StratifiedSpace
from stratcli.stratum import Anchor, State

TASKS = Path(__file__).resolve().parents[1] / "tasks"
LAND = 1e-6  # |phi - offset| after a converged projection [m]

# A point robot (sphere of radius 0.05 on x, y slides) over a floor (top face y = 0) with a
# ramp: a square box turned 45 degrees standing on the floor, its upper-left face facing
# (-1, 1) / sqrt(2). Straight down from above the ramp's left face, the floor lies beyond it.
RAMP_XML = """
<mujoco model="ramp">
  <compiler angle="degree"/>
  <worldbody>
    <body name="floor" pos="0.5 -0.1 0"><geom name="floor" type="box" size="0.8 0.1 0.1"/></body>
    <body name="ramp" pos="0.4 0 0">
      <geom name="ramp" type="box" size="0.1 0.1 0.1" euler="0 0 45"/>
    </body>
    <body name="robot">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <geom name="robot" type="sphere" size="0.05"/>
    </body>
  </worldbody>
</mujoco>
"""

# A two-link hinge arm with a sphere tip above a table (top face z = 0).
ARM_XML = """
<mujoco model="arm">
  <worldbody>
    <body name="table" pos="0 0 -0.05"><geom name="table" type="box" size="0.5 0.5 0.05"/></body>
    <body name="link1" pos="-0.3 0 0.3">
      <joint name="h1" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.01" contype="0" conaffinity="0"/>
      <body name="link2" pos="0.2 0 0">
        <joint name="h2" type="hinge" axis="0 1 0"/>
        <geom name="tip" type="sphere" pos="0.15 0 0" size="0.02"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

# A finger on three slides and a passive cube on a ball joint (tests/data/ball_turn.xml).
BALL_YAML = """
name: finger_ball
model: {mjcf: ball.xml}
passive: [globe_ball]
pairs:
  - {name: touch, body1: finger, body2: globe, support: true}
min_contacts: 1
start: {qpos: {finger_z: -0.1}}
goal: {active: [touch]}
"""


def pair_spec(model: mujoco.MjModel, body1: str, body2: str, *, contact: bool = True) -> PairSpec:
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in (body1, body2)]
    geoms = [tuple(int(g) for g in np.flatnonzero(model.geom_bodyid == b)) for b in ids]
    return PairSpec(
        name=f"{body1}/{body2}",
        body1=body1,
        body2=body2,
        body1_id=ids[0],
        body2_id=ids[1],
        geoms1=(),
        geoms2=(),
        geom_ids1=geoms[0],
        geom_ids2=geoms[1],
        contact=contact,
    )


def projector(
    xml: str,
    pairs: list[tuple[str, str]],
    *,
    cutoff: float = 1.0,
    apart: list[tuple[str, str]] | None = None,
) -> Projector:
    """A projector over `pairs` (contacts) and then `apart` (pairs that must stay apart)."""
    m = mujoco.MjModel.from_xml_string(xml)
    specs = [pair_spec(m, a, b) for a, b in pairs]
    specs += [pair_spec(m, a, b, contact=False) for a, b in apart or []]
    geo = Geometry(m, specs, cutoff=cutoff)
    return Projector(
        geo,
        specs,
        contact_tol=1e-3,
        offset=5e-4,
        lower=np.full(m.nq, -np.inf),
        upper=np.full(m.nq, np.inf),
        winv=np.ones(m.nv),
    )


@pytest.fixture(scope="module")
def point2d() -> StratifiedSpace:
    return StratifiedSpace(load_scene(TASKS / "point2d.yaml"))


@pytest.fixture(scope="module")
def push() -> StratifiedSpace:
    return StratifiedSpace(load_scene(TASKS / "planar_push.yaml"))


@pytest.fixture(scope="module")
def ball(tmp_path_factory: pytest.TempPathFactory) -> StratifiedSpace:
    folder = tmp_path_factory.mktemp("ball")
    data = Path(__file__).resolve().parent / "data" / "ball_turn.xml"
    (folder / "ball.xml").write_text(data.read_text())
    (folder / "ball.yaml").write_text(BALL_YAML)
    return StratifiedSpace(load_scene(folder / "ball.yaml"))


def no_penetration(proj: Projector, path: tuple[np.ndarray, ...] | list[np.ndarray]) -> None:
    for q in path:
        phi = proj.evaluate(q)
        assert np.all(phi[proj.contact] >= -proj.contact_tol), (q, phi)
        assert np.all(phi[proj.apart] > 0.0), (q, phi)


# --------------------------------------------------------------------- landing on h_A = 0
@pytest.mark.parametrize("step_cap", [np.inf, 0.02])
def test_point2d_lands_on_the_floor(point2d: StratifiedSpace, step_cap: float) -> None:
    proj = point2d.proj
    rng = np.random.default_rng(0)
    for _ in range(20):
        q0 = np.array([rng.uniform(-0.2, 0.85), rng.uniform(0.03, 0.14)])  # gap -0.02 .. 0.09
        pr = proj.project(q0, (0,), (), point2d.all_cols, step_cap=step_cap, record=True)
        assert pr.converged, pr.reason
        assert pr.active == (0,)
        phi = proj.evaluate(pr.q)
        assert abs(phi[0] - proj.offset) < LAND
        assert pr.residual < 1e-7
        assert pr.q[0] == pytest.approx(q0[0], abs=1e-12)  # least-norm: straight up or down
        no_penetration(proj, pr.path)


def test_hinge_arm_lands_on_the_table() -> None:
    proj = projector(ARM_XML, [("link2", "table")])
    m = proj.geo.model
    rng = np.random.default_rng(1)
    cols = np.arange(m.nv)
    landed = 0
    for _ in range(30):
        q0 = rng.uniform(-1.2, 1.2, 2)
        phi0 = proj.evaluate(q0)[0]
        if not -0.01 < phi0 < 0.2:
            continue
        pr = proj.project(q0, (0,), (), cols, step_cap=0.05, record=True)
        assert pr.converged, (q0, pr.reason)
        assert abs(proj.evaluate(pr.q)[0] - proj.offset) < LAND
        no_penetration(proj, pr.path)
        landed += 1
    assert landed >= 5


def test_ball_joint_object_lands_on_the_finger(ball: StratifiedSpace) -> None:
    """Object columns free: the ball joint turns (on its manifold) to meet the finger."""
    proj = ball.proj
    rng = np.random.default_rng(2)
    for _ in range(10):
        q0 = ball.start_q.copy()
        q0[:3] = [rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), rng.uniform(-0.14, -0.1)]
        mujoco.mj_integratePos(ball.model, q0, np.r_[np.zeros(3), rng.uniform(-0.4, 0.4, 3)], 1.0)
        for cols in (ball.robot_cols, ball.all_cols):
            pr = proj.project(q0, (0,), (), cols, step_cap=0.02)
            assert pr.converged, pr.reason
            assert abs(proj.evaluate(pr.q)[0] - proj.offset) < LAND
            assert np.linalg.norm(pr.q[3:7]) == pytest.approx(1.0, abs=1e-12)
            if len(cols) == len(ball.robot_cols):
                np.testing.assert_array_equal(pr.q[3:], q0[3:])  # object locked


def test_pusher_lands_on_the_block(push: StratifiedSpace) -> None:
    proj = push.proj
    rng = np.random.default_rng(3)
    for _ in range(20):
        q0 = push.start_q.copy()
        side = rng.integers(4)
        gap = rng.uniform(0.002, 0.05)
        r = 0.015
        if side == 0:
            q0[:2] = [-0.05 - r - gap, rng.uniform(-0.02, 0.02)]
        elif side == 1:
            q0[:2] = [0.05 + r + gap, rng.uniform(-0.02, 0.02)]
        elif side == 2:
            q0[:2] = [rng.uniform(-0.04, 0.04), 0.025 + r + gap]
        else:
            q0[:2] = [rng.uniform(-0.04, 0.04), -0.025 - r - gap]
        pr = proj.project(q0, (0,), (), push.robot_cols, step_cap=push.cfg.step, record=True)
        assert pr.converged, pr.reason
        assert pr.active == (0,)
        assert abs(proj.evaluate(pr.q)[0] - proj.offset) < LAND
        np.testing.assert_array_equal(pr.q[2:], q0[2:])
        no_penetration(proj, pr.path)


# --------------------------------------------------------------------------- relabelling
def test_surface_met_on_the_way_joins_the_set() -> None:
    """Asked for the floor, stopped on the ramp first: the result holds both."""
    proj = projector(RAMP_XML, [("robot", "floor"), ("robot", "ramp")])
    cols = np.arange(2)
    rng = np.random.default_rng(4)
    for _ in range(10):
        q0 = np.array([rng.uniform(0.27, 0.31), rng.uniform(0.15, 0.18)])
        phi0 = proj.evaluate(q0)
        assert phi0[1] > proj.contact_tol  # the ramp is not touched at the start
        # straight down onto the floor would cut into the ramp
        down = proj.evaluate(np.array([q0[0], 0.05 + proj.offset]))
        assert down[1] < -0.01
        pr = proj.project(q0, (0,), (), cols, step_cap=0.01, record=True)
        assert pr.converged, pr.reason
        assert pr.active == (0, 1)  # the set reached, not the one asked
        phi = proj.evaluate(pr.q)
        np.testing.assert_allclose(phi, proj.offset, atol=LAND)
        assert len(pr.path) >= 3
        no_penetration(proj, pr.path)
        # the ramp joined before the floor was reached
        joined = [proj.evaluate(q)[1] <= proj.contact_tol for q in pr.path]
        floor = [proj.evaluate(q)[0] <= proj.contact_tol for q in pr.path]
        assert joined.index(True) < floor.index(True)


def test_uncapped_projection_stops_on_the_ramp() -> None:
    """Even one full Newton step is shortened where it would cross the ramp."""
    proj = projector(RAMP_XML, [("robot", "floor"), ("robot", "ramp")])
    pr = proj.project(np.array([0.3, 0.15]), (0,), (), np.arange(2), record=True)
    assert pr.converged and pr.active == (0, 1)
    no_penetration(proj, pr.path)


def test_near_the_corner_the_floor_alone_is_never_the_label(point2d: StratifiedSpace) -> None:
    proj = point2d.proj
    rng = np.random.default_rng(5)
    for _ in range(10):
        q0 = np.array([0.95 - rng.uniform(0.0, 0.8e-3), rng.uniform(0.052, 0.07)])
        pr = proj.project(q0, (0,), (), point2d.all_cols)
        assert pr.converged, pr.reason
        assert pr.active == (0, 1)
        np.testing.assert_allclose(proj.evaluate(pr.q), proj.offset, atol=LAND)


def test_advance_stops_a_contact_pair_before_it_crosses(point2d: StratifiedSpace) -> None:
    proj = point2d.proj
    tol = proj.contact_tol
    # a long step is shortened short of the floor (not necessarily within the tolerance)
    q = np.array([0.3, 0.1])
    phi = proj.evaluate(q)
    q1, phi1, reason = proj.advance(q, phi, np.array([0.0, -0.1]), set())
    assert reason == ""
    assert -0.5 * tol <= phi1[0] < phi[0]
    np.testing.assert_allclose(phi1, proj.evaluate(q1))
    # a planner-sized step lands within the tolerance: the floor then joins the set
    q = np.array([0.3, 0.05 + 0.01])
    phi = proj.evaluate(q)
    q1, phi1, reason = proj.advance(q, phi, np.array([0.0, -0.02]), set())
    assert reason == ""
    assert -0.5 * tol <= phi1[0] <= tol
    A: set[int] = set()
    proj.join(phi1, A)
    assert A == {0}


def test_join_and_release(point2d: StratifiedSpace) -> None:
    proj = point2d.proj
    tol = proj.contact_tol
    A: set[int] = set()
    proj.join(np.array([tol, 2 * tol]), A)
    assert A == {0}
    A = set()
    proj.join(np.array([0.5 * tol, 0.5 * tol]), A, release=1)
    assert A == {0}


# --------------------------------------------------------------------------- apart pairs
def test_apart_pair_stops_the_projection(push: StratifiedSpace) -> None:
    """The obstacle lies between pusher and block: the make fails, nothing passes through."""
    proj = push.proj
    q0 = np.array([0.1, 0.0, 0.4, 0.0, 0.0])  # pusher left of the obstacle, block right of it
    phi0 = proj.evaluate(q0)
    assert np.all(phi0[1:] > proj.contact_tol)
    pr = proj.project(
        q0, (0,), (), push.robot_cols, step_cap=push.cfg.step, max_iter=60, record=True
    )
    assert not pr.converged
    assert pr.reason == "apart"
    phi = proj.evaluate(pr.q)
    assert phi[1] > 0.0  # still short of the obstacle
    assert pr.q[0] < 0.18  # on the near side (obstacle faces at x = 0.18, 0.22)


# A sphere robot (radius 0.05, x and y slides) above a floor (top face y = 0) and a post
# standing on it just left of the foot of the perpendicular (faces x = -0.12 and -0.04).
POST_XML = """
<mujoco model="post">
  <worldbody>
    <body name="floor" pos="0 -0.1 0"><geom type="box" size="0.8 0.1 0.1"/></body>
    <body name="post" pos="-0.08 0.05 0"><geom type="box" size="0.04 0.05 0.1"/></body>
    <body name="robot">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <geom name="robot" type="sphere" size="0.05"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize("hold", [False, True])
def test_hold_apart_slides_the_landing_off_an_apart_pair(hold: bool) -> None:
    """Straight down onto the floor the robot would land inside the post (a projection
    through surfaces checks only its end). Refused without hold_apart; with it the post is
    held at two tolerances and the robot lands on the floor beside it."""
    proj = projector(POST_XML, [("robot", "floor")], apart=[("robot", "post")])
    q0 = np.array([0.0, 0.3])
    assert np.all(proj.evaluate(q0) > 0.1)
    pr = proj.project(q0, (0,), (), np.arange(2), through=True, hold_apart=hold)
    if not hold:
        assert not pr.converged and pr.reason == "apart"
        return
    assert pr.converged and pr.active == (0,)
    phi = proj.evaluate(pr.q)
    assert phi[0] == pytest.approx(proj.offset, abs=LAND)
    assert phi[1] == pytest.approx(2.0 * proj.contact_tol, abs=LAND)
    np.testing.assert_allclose(pr.q, [-0.04 + 0.05 + 0.002, 0.05 + 5e-4], atol=1e-6)


def test_apart_pair_touching_at_the_start_fails_at_once(push: StratifiedSpace) -> None:
    proj = push.proj
    q0 = np.array([0.18 - 0.015 - 1e-4, 0.0, 0.4, 0.0, 0.0])  # pusher at the obstacle
    pr = proj.project(q0, (0,), (), push.robot_cols)
    assert not pr.converged and pr.reason == "apart" and pr.iterations == 0


def test_advance_refuses_to_touch_an_apart_pair(push: StratifiedSpace) -> None:
    proj = push.proj
    tol = proj.contact_tol
    q = np.array([0.1, 0.0, 0.4, 0.0, 0.0])
    phi = proj.evaluate(q)
    dq = np.array([0.1, 0.0, 0.0, 0.0, 0.0])  # would end inside the obstacle
    q1, phi1, reason = proj.advance(q, phi, dq, {0})
    assert reason == ""  # shortened, short of the obstacle
    assert tol < phi1[1] < phi[1]
    # pressing on (by steps shorter than the obstacle is thick), the gap shrinks toward
    # 2 tol, never below tol, and then the move fails
    dq = np.array([0.03, 0.0, 0.0, 0.0, 0.0])
    for _ in range(10):
        q2, phi2, reason = proj.advance(q1, phi1, dq, {0})
        if reason:
            break
        assert tol < phi2[1] <= phi1[1]
        q1, phi1 = q2, phi2
    assert reason == "apart"
    np.testing.assert_array_equal(q2, q1)  # the failed move leaves q where it was


def test_uncapped_projection_does_not_tunnel_through_an_apart_pair(push: StratifiedSpace) -> None:
    """With the default step_cap=inf one Newton step would jump the pusher across the 4 cm
    obstacle; the step is swept (`Projector.crossings`), so the projection stops before it."""
    proj = push.proj
    q0 = np.array([0.1, 0.0, 0.4, 0.0, 0.0])
    pr = proj.project(q0, (0,), (), push.robot_cols)
    assert not pr.converged and pr.reason == "apart"


def test_advance_does_not_jump_over_an_apart_pair(push: StratifiedSpace) -> None:
    """A 10 cm step from 3 mm before a 4 cm obstacle: its end is free, its midpoint is not
    (advance checks the midpoint of a step that starts near a surface)."""
    proj = push.proj
    q = np.array([0.18 - 0.015 - 0.003, 0.0, 0.4, 0.0, 0.0])
    phi = proj.evaluate(q)
    q1, _, reason = proj.advance(q, phi, np.array([0.1, 0.0, 0.0, 0.0, 0.0]), {0})
    assert reason == "apart" or q1[0] < 0.18


def test_advance_without_its_midpoint_leaves_the_check_to_the_caller(
    push: StratifiedSpace,
) -> None:
    """`midpoint=False` (a step that is projected and refined after, as a move within a
    stratum with contacts held is): only the step's end is evaluated, so the step over
    the obstacle of the test above is not caught here, and `_refine` refuses it. (The step
    is a little longer than that test's, so that its end is a configuration the geometry
    has not evaluated before and does not answer from its memo.)"""
    proj = push.proj
    q = np.array([0.18 - 0.015 - 0.003, 0.0, 0.4, 0.0, 0.0])
    phi = proj.evaluate(q)
    dq = np.array([0.11, 0.0, 0.0, 0.0, 0.0])
    n = push.geo.evaluations
    q1, _, reason = proj.advance(q, phi, dq, {0}, midpoint=False)
    assert push.geo.evaluations == n + 1
    assert reason == "" and q1[0] > 0.18  # jumped: its end is free
    assert not proj.segment_clear(q, q1, phi, (0,))
    assert push.refiner.refine(q, q1, phi, (), (), push.robot_cols, depth=0) is None


# ---------------------------------------------------------------- anchors and the label
def sticking_floor(point2d: StratifiedSpace) -> tuple[Geometry, Projector]:
    """point2d's geometry and a projector over it with the floor contact sticking."""
    from dataclasses import replace

    scene = point2d.scene
    floor, wall = scene.pairs
    pairs = [replace(floor, stick=True), wall]
    geo = Geometry(scene.model, pairs, cutoff=scene.planner.cutoff)
    proj = Projector(
        geo,
        pairs,
        contact_tol=1e-3,
        offset=5e-4,
        lower=point2d.lower,
        upper=point2d.upper,
        winv=np.ones(2),
    )
    return geo, proj


def pin_at(geo: Geometry, point: np.ndarray) -> Anchor:
    """An anchor of pair 0 whose recorded points are both at the world point `point`."""
    return Anchor(0, geo.to_local(int(geo.body1[0]), point), geo.to_local(int(geo.body2[0]), point))


def test_record_anchors_only_for_sticking_active_pairs(point2d: StratifiedSpace) -> None:
    geo, proj = sticking_floor(point2d)
    q = np.array([0.9495, 0.0505])
    pr = proj.project(q, (0, 1), (), np.arange(2))
    assert pr.converged and pr.active == (0, 1)
    assert [a.pair for a in pr.anchors] == [0]
    a = pr.anchors[0]
    proj.evaluate(pr.q)
    np.testing.assert_allclose(
        geo.to_world(int(geo.body1[0]), a.local1),
        geo.to_world(int(geo.body2[0]), a.local2),
        atol=1e-12,
    )
    # the midpoint of the witness points, half the held gap below the robot
    np.testing.assert_allclose(a.local1, [0.0, -0.05 - 0.5 * proj.offset, 0.0], atol=1e-9)
    # anchors of pairs no longer active are dropped, existing ones kept as they are
    stale = Anchor(1, np.zeros(3), np.zeros(3))
    kept = proj.record_anchors({0}, (a, stale))
    assert len(kept) == 1 and kept[0] is a
    assert proj.record_anchors(set(), (a,)) == ()


@pytest.mark.parametrize(("depth", "held"), [(-5e-4, True), (1e-4, True), (8e-4, False)])
def test_a_pinned_contact_may_sink_as_far_as_any_held_contact(
    point2d: StratifiedSpace, depth: float, held: bool
) -> None:
    """A pin holds its points together, not its gap; the gap must stay in
    [-contact_tol / 2, contact_tol], the band every held contact keeps (a fingertip that
    settled 0.1 mm into the cube could push no more when the floor was 0)."""
    geo, proj = sticking_floor(point2d)
    q = np.array([0.5, 0.05 - depth])  # the sphere's lowest point `depth` below the floor
    proj.evaluate(q)
    assert geo.phi[0] == pytest.approx(-depth, abs=1e-9)
    point = np.array([0.5, -depth, 0.0])  # pinned where the sphere's lowest point is
    pin = pin_at(geo, point)
    pr = proj.project(q, (0,), (pin,), np.arange(2))
    assert pr.converged is held
    if not held:
        assert pr.reason == "pin gap"


@pytest.mark.parametrize("depth", [5e-4, -5e-4])
def test_a_break_never_labels_a_sticking_contact_held_with_its_points_apart(
    point2d: StratifiedSpace, monkeypatch: pytest.MonkeyPatch, depth: float
) -> None:
    """A fingertip pinned `depth` below the surface lifts along the normal: its points part
    as fast as its gap opens, so at a gap still within tolerance they may be more than
    contact_tol apart, which no label fits (`strat check` refuses it held, and refuses it
    apart while it touches). The break ends before such a midpoint. Here the midpoint is
    forced 1.3 mm up (gap 0.8 mm from 0.5 mm below, 1.8 mm from 0.5 mm above)."""
    from dataclasses import replace

    scene = point2d.scene
    floor, wall = scene.pairs
    space = StratifiedSpace(replace(scene, pairs=(replace(floor, stick=True), wall)))
    q = np.array([0.5, 0.05 - depth])
    space.proj.evaluate(q)
    geo = space.geo
    point = np.array([0.5, -depth, 0.0])
    pin = pin_at(geo, point)
    lift = np.array([0.0, 0.0013])
    monkeypatch.setattr(space.refiner, "refine", lambda q0, *a, **k: [q0 + lift])
    seg = space.break_contact(State(q, (0,), (pin,)), 0)
    tol = space.contact_tol
    for wp in seg.waypoints:
        space.proj.evaluate(wp.state.q)
        a = wp.state.anchor_of(0)
        if a is not None:
            apart = geo.to_world(int(geo.body1[0]), a.local1) - geo.to_world(
                int(geo.body2[0]), a.local2
            )
            assert np.linalg.norm(apart) <= tol
    if depth > 0:
        assert seg.end == "midpoint" and not seg.waypoints
    else:
        assert seg.end == "broken"  # from above the midpoint is apart: labelled so


# ---------------------------------------------------------- consequences of geometry bugs
def test_projection_from_beyond_the_cutoff(point2d: StratifiedSpace) -> None:
    fresh = StratifiedSpace(point2d.scene)
    pr = fresh.proj.project(np.array([0.3, 0.2]), (0,), (), fresh.all_cols, step_cap=0.02)
    assert pr.converged, pr.reason


def test_projection_from_an_exact_touch(point2d: StratifiedSpace) -> None:
    fresh = StratifiedSpace(point2d.scene)
    q = np.array([0.95, 0.0505])  # touching the wall exactly, floor at the held gap
    pr = fresh.proj.project(q, (0,), (), fresh.all_cols, step_cap=0.02)
    assert pr.converged, pr.reason
    assert pr.active == (0, 1)


def test_with_object_of_copies_a_ball_joints_whole_quaternion(tmp_path: Path) -> None:
    """The object's coordinates of a ball joint are its four quaternion entries."""
    xml = """
    <mujoco>
      <worldbody>
        <body name="finger"><joint name="fx" type="slide" axis="1 0 0" range="-1 1"/>
          <geom type="sphere" size="0.01"/></body>
        <body name="cube" pos="0.2 0 0"><joint name="ball" type="ball"/>
          <geom type="box" size="0.03 0.03 0.03"/></body>
      </worldbody>
    </mujoco>"""
    (tmp_path / "m.xml").write_text(xml)
    (tmp_path / "t.yaml").write_text(
        "name: ballcopy\nmodel: {mjcf: m.xml}\npassive: [ball]\n"
        "pairs: [{body1: finger, body2: cube, support: true}]\n"
        "start: {qpos: {fx: 0.0}}\n"
        "goal: {ball: {joint: ball, axis: [0, 0, 1], angle_deg: 90, tol_deg: 10}}\n"
    )
    space = StratifiedSpace(load_scene(tmp_path / "t.yaml"))
    src = space.start_q.copy()
    src[1:5] = [0.5, 0.5, 0.5, 0.5]
    out = space.with_object_of(space.start_q, src)
    assert np.allclose(out[1:5], [0.5, 0.5, 0.5, 0.5]) and out[0] == space.start_q[0]


# ------------------------------------------------------------------ numerical faults
def test_faults_are_counted_by_kind_and_never_raise(point2d: StratifiedSpace) -> None:
    """A NaN distance, a singular J_A and a projection that runs out of iterations are
    each rejected (never raised) and counted under their own reason."""
    proj = point2d.proj
    before = dict(proj.faults)
    q = np.array([0.5, 0.2])
    # no convergence: no iterations allowed from 15 cm off the floor
    pr = proj.project(q, (0,), (), point2d.all_cols, max_iter=0)
    assert not pr.converged and pr.reason == "diverged"
    # a singular J_A: the floor's gap over the x coordinate alone (a zero row)
    pr = proj.project(q, (0,), (), np.array([0]))
    assert not pr.converged and pr.reason == "licq"
    # a NaN from a degenerate distance
    real = proj.geo.evaluate

    def nan_evaluate() -> np.ndarray:
        out = real()
        out[0] = np.nan
        return out

    proj.geo.evaluate = nan_evaluate  # type: ignore[method-assign]
    try:
        pr = proj.project(q, (0,), (), point2d.all_cols)
    finally:
        proj.geo.evaluate = real  # type: ignore[method-assign]
    assert not pr.converged and pr.reason == "nan"
    for kind in ("diverged", "licq", "nan"):
        assert proj.faults.get(kind, 0) == before.get(kind, 0) + 1, kind


def test_plan_stats_carry_the_faults_of_the_search(point2d: StratifiedSpace) -> None:
    from stratcli.planner import Planner

    result = Planner(point2d, seed=0).solve()
    st = result.stats
    assert sum(st.faults.values()) == st.rejected_projections
    assert all(isinstance(k, str) and v > 0 for k, v in st.faults.items())


def test_a_sweep_finds_a_thin_body_the_midpoint_misses(push: StratifiedSpace) -> None:
    """A step whose midpoint and ends are all clear of the obstacle but which crosses it
    between the midpoint and an end: the bisection keeps splitting until it sees it."""
    proj = push.proj
    q0 = np.array([0.18 - 0.015 - 0.003, 0.0, 0.6, 0.0, 0.0])  # 3 mm before the obstacle
    q1 = q0 + np.array([0.2, 0.0, 0.0, 0.0, 0.0])  # beyond it, and so is the midpoint
    phi0 = proj.evaluate(q0)
    phi_mid = proj.evaluate(push.geo.integrate(q0, 0.5 * push.difference(q0, q1)))
    phi1 = proj.evaluate(q1)
    assert min(phi0.min(), phi_mid.min(), phi1.min()) > 0.0
    bad = proj.crossings(q0, phi0, q1, phi1, np.zeros(len(phi0), dtype=bool))
    assert bad.any() and np.all(proj.apart[bad])  # the obstacle
