"""The Franka T-block task (Menagerie): composition, pairs, and gradients against FD."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from stratcli.distance import witness_among
from stratcli.planner import Planner
from stratcli.projection import Projection
from stratcli.scene import load_scene
from stratcli.space import StratifiedSpace
from tests.markers import needs_menagerie

TASK = Path(__file__).resolve().parents[1] / "tasks" / "tblock.yaml"

pytestmark = needs_menagerie


@pytest.fixture(scope="module")
def space() -> StratifiedSpace:
    return StratifiedSpace(load_scene(TASK))


def test_composed_model(space: StratifiedSpace) -> None:
    scene = space.scene
    m = scene.model
    assert space.n == 10  # 7 arm joints + the block's x, y, yaw
    assert scene.passive_joints == ("tblock_x", "tblock_y", "tblock_yaw")
    assert set(scene.locked_joints) == {"finger_joint1", "finger_joint2"}
    locked_q = [m.jnt_qposadr[m.joint(j).id] for j in scene.locked_joints]
    assert np.allclose(scene.start_qpos[locked_q], 0.0)
    contact = {p.body1 for p in scene.pairs if p.contact and p.body2 == "tblock"}
    assert contact == {f"link{i}" for i in range(1, 8)} | {"hand"}  # the fingers: attached
    assert all(p.support for p in scene.pairs if p.contact)
    apart = [(p.body1, p.body2) for p in scene.pairs if not p.contact]
    assert ("tblock", "obstacle_a") in apart and ("tblock", "obstacle_b") in apart
    assert ("hand", "table") in apart
    assert len(scene.pairs) == 28
    assert space.in_collision(scene.start_qpos) == []


def test_robot_block_gradients_match_finite_differences(space: StratifiedSpace) -> None:
    """Mesh collision geoms (convex hulls): a looser tolerance, 2e-2 relative, is stated."""
    rng = np.random.default_rng(0)
    geo, m = space.geo, space.model
    pairs = [i for i, p in enumerate(space.pairs) if p.contact]
    checked = 0
    for k in range(40):
        # a configuration near a robot–block contact: touch it, then move a little off
        i = pairs[k % len(pairs)]
        pr = space.project(space.perturb(rng, space.start_q, 0.3), (i,), object_free=False)
        if not pr.converged:
            continue
        q = space.perturb(rng, pr.q, 0.01)
        geo.set_qpos(q)
        if geo.evaluate()[i] >= geo.cutoff:
            continue
        g = geo.gradient(i)
        fd = np.zeros(m.nv)
        for dof in space.all_cols:
            for sgn in (1.0, -1.0):
                dq = np.zeros(m.nv)
                dq[dof] = sgn * 1e-6
                qq = q.copy()
                mujoco.mj_integratePos(m, qq, dq, 1.0)
                geo.set_qpos(qq)
                fd[dof] += sgn * geo.evaluate()[i] / 2e-6
        err = np.linalg.norm(g[space.all_cols] - fd[space.all_cols])
        assert err <= 2e-2 * max(1.0, np.linalg.norm(fd)), (space.pairs[i].name, g, fd)
        checked += 1
    assert checked >= 5


def test_robot_pairs_exclude_the_block_against_the_obstacles(space: StratifiedSpace) -> None:
    """Placement settles only rows the robot can mend: not the block against an obstacle."""
    for i, p in enumerate(space.pairs):
        fixed = p.body1 == "tblock" and p.body2.startswith("obstacle")
        assert space.robot_pair[i] != fixed, p.name
    names = {space.model.geom(g).name for g in space.topo.static_boxes}
    assert names == {"table", "obstacle_a", "obstacle_b"}


def test_face_points_push_never_pull(space: StratifiedSpace) -> None:
    """A sampled contact point's velocity under the asked block motion enters the face:
    a turn about the block's own centre too, which a face-centre score calls zero."""
    rng = np.random.default_rng(3)
    geo = space.geo
    pair = next(i for i, p in enumerate(space.pairs) if p.name == "push_hand")
    boxes = space.placement._object_boxes(pair)
    body = int(geo.body2[pair])
    space.proj.evaluate(space.start_q)
    cos45 = float(np.cos(np.radians(45.0)))
    inside = 0
    for k in range(40):
        motion = np.zeros(space.nv)
        motion[space.object_cols] = rng.normal(size=3) if k % 2 else [0.0, 0.0, 1.0]
        p = space.placement._face_point(rng, boxes, body, motion, cos45, clearance=0.05)
        assert p is not None
        v = geo.point_jacobian(body, p) @ motion
        # the face the point lies on: the box whose surface it is just outside of
        g, n_out = _face_of(space, boxes, p)
        assert float(-n_out @ v) > 0.0, (k, g)
        inside += float(-n_out @ v) >= cos45 * float(np.linalg.norm(v))
    assert inside >= 30  # likeliest inside the cone


def _face_of(space: StratifiedSpace, boxes: list[int], p: np.ndarray) -> tuple[int, np.ndarray]:
    d = space.geo.data
    for g in boxes:
        R = d.geom_xmat[g].reshape(3, 3)
        local = R.T @ (p - d.geom_xpos[g])
        out = np.abs(local) - space.model.geom_size[g]
        ax = int(np.argmax(out))
        if 0.0 < out[ax] < 1e-3 and np.all(np.delete(out, ax) < 0.0):
            return g, np.sign(local[ax]) * R[:, ax]
    raise AssertionError("point on no face")


def test_push_direction_keeps_an_admissible_motion_and_steers_one_that_is_not(
    space: StratifiedSpace,
) -> None:
    """The push direction is the asked object motion where every cone admits it, and a
    motion the cone admits (first order) where the asked one leaves it."""
    rng = np.random.default_rng(5)
    steered = kept = 0
    for _ in range(60):
        q = space.random_config(rng, space.start_q)
        pair = int(rng.choice(space.support_pairs))
        motion = np.zeros(space.nv)
        motion[space.object_cols] = rng.normal(size=3) * [0.05, 0.05, 0.5]
        pr = space.place_contact(rng, space.with_object_of(q, space.start_q), pair, motion)
        if pr is None:
            continue
        phi = space.proj.evaluate(pr.q)
        cone = space.cones.data(pr.active)
        if not cone:
            continue
        cols = space.all_cols
        d = space.cones.push_direction(cone, motion[cols], cols, phi)
        if d is None:
            continue
        full = np.zeros(space.nv)
        full[cols] = d
        assert space.cones.ok(cone, full)
        asked = np.zeros(space.nv)
        asked[cols] = motion[cols]
        if space.cones.ok(cone, asked) and np.allclose(d, motion[cols]):
            kept += 1
        else:
            steered += 1
    assert kept + steered >= 5


def _robot_point_on_object(
    space: StratifiedSpace, q0: np.ndarray, q: np.ndarray, pair: int
) -> np.ndarray:
    """Where the robot's material point that touches at q0 (its witness point of `pair`)
    lies at q, in the object body's frame."""
    geo = space.geo
    space.proj.evaluate(q0)
    b_obj, _p_obj, b_rob, p_rob = space.topo.contact_points(pair)
    local = geo.to_local(b_rob, p_rob)
    space.proj.evaluate(q)
    return geo.to_local(b_obj, geo.to_world(b_rob, local))


def test_a_push_that_follows_keeps_its_contact_where_it_was_made(
    space: StratifiedSpace,
) -> None:
    """`planner.push_follows`: from the tree's one-contact nodes, a push moves the
    robot's contact point with the object's, so the contact stays where it was made on
    the block; the least robot motion that keeps the contact closed lets it slide across
    the face as the block moves and turns."""
    planner = Planner(space, seed=0)
    planner.solve(time_limit=30)
    nodes = [st for st in planner.states if len(st.active) == 1 and space.support[st.active[0]]]
    assert len(nodes) >= 10
    slip: dict[bool, list[float]] = {False: [], True: []}
    cfg = space.cfg
    try:
        for st in nodes[:40]:
            (pair,) = st.active
            segs = {}
            for follow in (False, True):
                space.cfg = cfg.model_copy(update={"push_follows": follow})
                segs[follow] = space.within(
                    st, space.goal.apply(st.q), max_steps=4, drive_object=True
                )
            if not all(
                s.waypoints and s.waypoints[-1].state.active == st.active for s in segs.values()
            ):
                continue
            start = _robot_point_on_object(space, st.q, st.q, pair)
            for follow, seg in segs.items():
                end = seg.waypoints[-1].state.q
                moved = space.object_distance(st.q, end)
                drift = float(
                    np.linalg.norm(_robot_point_on_object(space, st.q, end, pair) - start)
                )
                slip[follow].append(drift / max(moved, 1e-9))
    finally:
        space.cfg = cfg
    assert len(slip[True]) >= 8
    assert np.median(slip[True]) < 0.3 * np.median(slip[False])


def _three_pair_space() -> StratifiedSpace:
    """The T-block with the hand and each finger as a pair of its own (as the task had them
    until 309fb8e) and no face kept: a finger's contact often closes the other finger's."""
    from stratcli.scene import build_scene
    from stratcli.task import task_from_dict

    data = yaml_task()
    pairs = []
    for p in data["pairs"]:
        p.pop("keep_face", None)
        if "attached1" in p:
            del p["attached1"]
            pairs += [p, {**p, "name": p["name"].replace("hand", "finger"), "body1": "*_finger"}]
        else:
            pairs.append(p)
    data["pairs"] = pairs
    path = TASK.parent / "three_pairs.yaml"
    return StratifiedSpace(build_scene(task_from_dict(data, path), path))


def test_a_push_that_keeps_its_contact_set_seldom_closes_another() -> None:
    """`planner.push_keeps_contacts`: from the tree's one-contact nodes, pushing toward the
    goal closes a second robot–block contact in far fewer pushes than a plain push does,
    and moves the block about as often. With the fingers as pairs of their own (the
    gripper as one pair closes few second contacts: a finger and the palm are one)."""
    space = _three_pair_space()
    assert len(space.pairs) == 36
    # the nodes pushed from: a tree with uniform extensions among its growths, wider than
    # the task's own (object_focus 1.0 solves seed 0 with 23 one-contact nodes, 4 of
    # whose plain pushes close a second contact, against 53 and 8 here), grown with the
    # settings the task carried when this was measured (its defaults now grow another)
    old = {"step": 0.06, "free_stride": 4, "guide_bias": 0.9, "guide_spacing": 0.05}
    update = {**old, "restart_nodes": 600, "restart_stall": 0.0}
    update |= {"object_focus": 0.9, "stalled_extends": False}
    space.cfg = space.cfg.model_copy(update=update)
    planner = Planner(space, seed=0)
    planner.solve(time_limit=30)
    nodes = [st for st in planner.states if len(st.active) == 1]
    assert len(nodes) >= 10
    counts: dict[bool, tuple[int, int]] = {}
    for keep in (False, True):
        planner.cfg = space.cfg.model_copy(update={"push_keeps_contacts": keep})
        segs = [planner._push(st, space.goal.apply(st.q)) for st in nodes]
        moved = [seg for seg in segs if seg.waypoints]
        more = sum(any(len(w.state.active) > 1 for w in seg.waypoints) for seg in moved)
        counts[keep] = (more, len(moved))
    (more_off, moved_off), (more_on, moved_on) = counts[False], counts[True]
    assert more_off >= 4
    assert 2 * more_on < more_off
    assert moved_on >= moved_off - 3


def test_three_seeds_solved_checked_and_each_breaks_a_contact(tmp_path: Path) -> None:
    """Seeds 0-2 with a generous limit (no timing asserted): each solved, each plan passes
    `strat check` against the model it was made on, and each lets go of the block at
    least once (the way round turns against the block: one face cannot push it there)."""
    from stratcli.check import check_plan
    from stratcli.solve import plan_task

    for seed in range(3):
        out = tmp_path / f"tblock-{seed}.json"
        outcome = plan_task(TASK, seed=seed, out=out, time_limit=120.0)
        assert outcome.result.solved, f"seed {seed}: {outcome.result.status}"
        report = check_plan(out)
        assert report.ok, f"seed {seed}: {report.violations[:5]}"
        assert report.breaks >= 1 and report.makes >= 1, f"seed {seed}: no contact let go"


def test_a_pressed_contact_stays_on_the_face_it_keeps(tmp_path: Path) -> None:
    """Seed 31: pressing link 7's held contact in (`planner.press`) moved its point onto
    another face of the T between two waypoints, which `strat check` refuses for a
    keep_face pair; a run so pressed keeps the search's configurations."""
    from stratcli.check import check_plan
    from stratcli.solve import plan_task

    out = tmp_path / "tblock-31.json"
    assert plan_task(TASK, seed=31, out=out, time_limit=120.0).result.solved
    report = check_plan(out)
    assert report.ok, report.violations[:3]


def test_a_held_contact_never_dips_past_the_check_between_waypoints(tmp_path: Path) -> None:
    """Seed 17: a step whose held `push_hand` contact is +0.5 mm at both ends dipped to
    -1.008 mm a third of the way along (the hand's and the fingers' geoms taking turns as
    the nearest), between the points where the planner sampled it; held pairs are now
    swept with the lever bound, so `strat check`'s continuous sweep passes the plan."""
    from stratcli.check import check_plan
    from stratcli.solve import plan_task

    out = tmp_path / "tblock-17.json"
    assert plan_task(TASK, seed=17, out=out, time_limit=120.0).result.solved
    report = check_plan(out)
    assert report.ok, report.violations[:3]


def _placement(
    space: StratifiedSpace, q: np.ndarray, pair: int, desired: np.ndarray, *, admits: bool
) -> Projection:
    """A placement of `pair` alone at q (some of 200 draws places one), whose cone admits
    the motion `desired` where `admits`."""
    for seed in range(200):
        pr = space.place_contact(np.random.default_rng(seed), q, pair, desired)
        if pr is not None and pr.active == (pair,):
            if not admits or space.push_alignment(pr.q, pr.active, desired) > 0.0:
                return pr
    raise AssertionError(f"no placement of {space.pairs[pair].name} in 200 draws")


def test_a_touch_lets_go_of_a_held_contact_its_placement_does_not_hold(
    space: StratifiedSpace, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The node a touch's approach starts from (the node of the pose nearest the
    placement) holds a link on the block, and the placement is the hand's alone: the link
    is let go of first, so the approach does not hold it. An approach holds its start's
    contacts, and from such a node it slid the link along the block toward a pose that
    drops it and ended stuck (T-block seeds 3000-3007: 146 of 226 approaches from a node
    holding a contact)."""
    from stratcli.space import Waypoint

    names = [p.name for p in space.pairs]
    links = [names.index(f"push:link{k}/tblock") for k in (7, 6, 5, 4)]
    hand = names.index("push_hand")
    q0 = space.start_q.copy()
    desired = np.zeros(space.nv)
    desired[space.object_cols] = space.difference(q0, space.goal.apply(q0))[space.object_cols]

    rng = np.random.default_rng(0)
    held, held_link = None, -1
    for k in range(400):  # a link alone on the block, by projection (it need not push)
        link = links[k % len(links)]
        pr = space.project(space.perturb(rng, q0, 0.5), (link,), object_free=False)
        if pr.converged and pr.active == (link,):
            held, held_link = pr, link
            break
    assert held is not None
    touch = _placement(space, q0, hand, desired, admits=True)
    planner = Planner(space, seed=0)
    planner._add(-1, (Waypoint(space.state_at(q0), "start"),))
    j = planner._add(0, (Waypoint(space.state_at(held.q), "make"),))
    assert planner.states[j].active == (held_link,)
    broken, moves = _touch_from(space, monkeypatch, planner, j, hand, touch)
    starts = [a for kind, a in moves if kind == "approach"]
    assert broken[:1] == [held_link]
    assert starts and all(held_link not in a for a in starts)


def _touch_from(
    space: StratifiedSpace,
    monkeypatch: pytest.MonkeyPatch,
    planner: Planner,
    j: int,
    pair: int,
    touch: Projection,
) -> tuple[list[int], list[tuple[str, tuple[int, ...]]]]:
    """Run a touch from node 0 toward the goal whose one placement is `touch` (of `pair`)
    and whose approach starts at node j: the pairs it broke, and each move it made toward
    the placement ("approach" or "slide") with the active set that move started from."""
    monkeypatch.setattr(planner, "_pick_pairs", lambda pool, k: [pair])
    monkeypatch.setattr(space, "place_contact", lambda *a, **kw: touch)
    monkeypatch.setattr(planner, "_nearest", lambda q, among=None: j)
    broken: list[int] = []
    moves: list[tuple[str, tuple[int, ...]]] = []
    break_contact, within = space.break_contact, space.within

    def breaking(state, p):  # type: ignore[no-untyped-def]
        broken.append(p)
        return break_contact(state, p)

    def moving(state, target, **kw):  # type: ignore[no-untyped-def]
        if kw.get("object_free") is False:
            moves.append(("approach" if kw.get("avoid") is not None else "slide", state.active))
        return within(state, target, **kw)

    monkeypatch.setattr(space, "break_contact", breaking)
    monkeypatch.setattr(space, "within", moving)
    q0 = space.start_q
    planner._touch_and_push(0, space.with_object_of(q0, space.goal.apply(q0)))
    return broken, moves


def test_a_touch_lets_go_of_a_contact_held_on_another_face(
    space: StratifiedSpace, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The approach's start holds the hand on one face of the T and the placement puts
    the hand on another: the contact keeps its face, so a slide there would end at the
    edge. The hand is let go of first and approaches the placement instead of sliding."""
    from stratcli.space import State, Waypoint

    hand = [p.name for p in space.pairs].index("push_hand")
    q0 = space.start_q.copy()
    desired = np.zeros(space.nv)
    desired[space.object_cols] = space.difference(q0, space.goal.apply(q0))[space.object_cols]
    touch = _placement(space, q0, hand, desired, admits=True)
    placed = dict(space.faces_at(touch.q, touch.active))[hand]
    # the hand held on a face the placement is not on: a placement elsewhere, its face
    # set to one plane outside the placement's (a mask the held contact may have come
    # down to while it slid along that face)
    held = _placement(space, q0, hand, -desired, admits=False)
    other = next(b for b in range(32) if not (1 << b) & placed)
    planner = Planner(space, seed=0)
    planner._add(-1, (Waypoint(space.state_at(q0), "start"),))
    at = space.state_at(held.q)
    assert at.active == (hand,)
    j = planner._add(0, (Waypoint(State(at.q, at.active, (), ((hand, 1 << other),)), "make"),))
    broken, moves = _touch_from(space, monkeypatch, planner, j, hand, touch)
    assert broken[:1] == [hand]
    assert moves and all(kind == "approach" for kind, _a in moves)


def test_a_touch_needs_three_columns_to_pin_a_new_contact(
    space: StratifiedSpace, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An arm holding the block with link 6 keeps only joint 7 free for a new contact,
    and a point pin is three equations: the link-7 and hand contacts it moves
    cannot be placed with it, so the touch returns before it draws a single pair (on
    T-block seed 3005 such touches failed 960 pins). With link 5 held, joints 6 and 7
    are too few as well; a free arm has all seven."""
    from stratcli.space import State, Waypoint

    names = [p.name for p in space.pairs]
    link5, link6 = names.index("push:link5/tblock"), names.index("push:link6/tblock")
    gripper = names.index("push_hand")
    joint7 = space.model.joint("joint7").dofadr[0]
    assert space.free_cols([link6]).tolist() == [joint7]
    assert len(space.free_cols([link5])) == 2
    assert not space.can_pin(gripper, space.free_cols([link6]))
    assert not space.can_pin(gripper, space.free_cols([link5]))
    assert space.can_pin(gripper, space.robot_cols)
    q0 = space.start_q.copy()
    target = space.with_object_of(q0, space.goal.apply(q0))
    drawn = {}
    for held in [(), (link6,), (link5,)]:
        planner = Planner(space, seed=0)
        calls = []
        monkeypatch.setattr(planner, "_pick_pairs", lambda pool, k, c=calls: c.append(1) or [])
        monkeypatch.setattr(space, "push_alignment", lambda *a: 1.0)  # the held cone admits it
        planner._add(-1, (Waypoint(State(q0, held), "start"),))
        planner._touch_and_push(0, target)
        drawn[held] = len(calls)
    assert drawn[()] > 0 and drawn[(link6,)] == 0 and drawn[(link5,)] == 0


def test_a_growth_touches_anew_from_a_free_node_where_the_nearest_cannot_add_one(
    space: StratifiedSpace, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The pose's nearest node holds the hand on the block, its push fails, and no new
    contact can be added to it (every arm joint moves the hand); the pose has a node
    that holds nothing. The growth touches anew from that one: from the held node the
    touch returned at once and counted against the pose."""
    from stratcli.space import Segment, Waypoint

    names = [p.name for p in space.pairs]
    gripper = names.index("push_hand")
    q0 = space.start_q.copy()
    target = space.with_object_of(q0, space.goal.apply(q0))
    desired = space.difference(q0, target)
    pr = _placement(space, q0, gripper, desired, admits=False)
    planner = Planner(space, seed=0)
    planner._add(-1, (Waypoint(space.state_at(pr.q), "start"),))  # node 0: the hand held
    planner._add(0, (Waypoint(space.state_at(q0), "break"),))  # node 1: nothing held
    assert planner.states[0].active == (gripper,) and planner.states[1].active == ()
    assert not planner._free_support(planner.states[0])[2]
    assert planner._free_support(planner.states[1])[2]
    touched: list[int] = []
    monkeypatch.setattr(planner, "_push", lambda *a, **kw: Segment((), "cone"))
    monkeypatch.setattr(planner, "_touch_and_push", lambda i, t: touched.append(i))
    planner._grow_object(target)
    assert touched == [1]


def _tblock_error(edit: object) -> str:
    """The message of the TaskError that building the T-block task edited by `edit` raises."""
    import yaml

    from stratcli.errors import TaskError
    from stratcli.scene import build_scene
    from stratcli.task import task_from_dict

    data = yaml.safe_load(TASK.read_text())
    edit(data)  # type: ignore[operator]
    path = TASK.parent / "edited.yaml"
    with pytest.raises(TaskError) as info:
        build_scene(task_from_dict(data, path), path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and "\n" not in message
    return message


def _hand_entry(data: dict) -> tuple[int, dict]:  # type: ignore[type-arg]
    k = next(k for k, p in enumerate(data["pairs"]) if p["name"] == "push_hand")
    return k, data["pairs"][k]


def test_attached_bodies_join_the_hand_side(space: StratifiedSpace) -> None:
    """The hand's contact pair holds the fingers' geoms too: with the fingers locked the
    gripper is one rigid body, and a contact moving from a finger onto the palm is no
    break and make."""
    m = space.model
    pair = next(i for i, p in enumerate(space.pairs) if p.name == "push_hand")
    spec = space.pairs[pair]
    owners = {m.body(int(b)).name for b in m.geom_bodyid[list(spec.geom_ids1)]}
    assert owners == {"hand", "left_finger", "right_finger"} and spec.body1 == "hand"
    # the fingers' geoms, placed in the hand's frame once, stay there at any arm pose
    fingers = [g for g in spec.geom_ids1 if m.body(int(m.geom_bodyid[g])).name != "hand"]
    hand = m.body("hand").id
    local = space.topo.in_frame(hand, fingers)
    rng = np.random.default_rng(0)
    geo = space.geo
    for _ in range(5):
        geo.set_qpos(space.random_config(rng, space.start_q))
        d = geo.data
        world = d.xpos[hand] + local @ d.xmat[hand].reshape(3, 3).T
        assert np.allclose(world, d.geom_xpos[fingers], atol=1e-9)


def test_a_hand_pair_is_placed_by_its_fingers_not_the_housing(space: StratifiedSpace) -> None:
    """The hand pair's placements pin a point of a locked finger (the bodies at the end of
    the side's chain), the nearest such point at the configuration, never the housing's;
    a pair of one body pins its nearest point as before."""
    m, geo = space.model, space.geo
    hand_pair = next(i for i, p in enumerate(space.pairs) if p.name == "push_hand")
    link_pair = next(i for i, p in enumerate(space.pairs) if p.body1 == "link7" and p.contact)
    assert space.topo.tip_geom_pairs(link_pair) is None
    tips = space.topo.tip_geom_pairs(hand_pair)
    assert tips
    owners = {m.body(int(m.geom_bodyid[int(geo.g1[k])])).name for k in tips}
    assert owners == {"left_finger", "right_finger"}
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = space.random_config(rng, space.start_q)
        geo.set_qpos(q)
        phi = geo.evaluate().copy()
        p1, p2 = witness_among(geo, tips)
        # the nearest of the fingers' geom pairs, queried one by one without a cut-off
        best = min(
            tips,
            key=lambda k: mujoco.mj_geomDistance(
                m, geo.data, int(geo.g1[k]), int(geo.g2[k]), np.inf, None
            ),
        )
        ft = np.zeros(6)
        mujoco.mj_geomDistance(m, geo.data, int(geo.g1[best]), int(geo.g2[best]), np.inf, ft)
        assert np.allclose(p1, ft[:3], atol=1e-9) and np.allclose(p2, ft[3:], atol=1e-9)
        assert np.array_equal(geo.evaluate(), phi)  # the evaluation left as it was


def test_the_objects_point_velocity_is_its_twist_at_the_point(space: StratifiedSpace) -> None:
    """`_face_point` scores face points by the object's point velocity, taken as
    v0 + w x (p - c0) from the body's rotation Jacobian: the same as each point's own
    translational Jacobian, and as a finite difference of the point's position."""
    geo, rng = space.geo, np.random.default_rng(5)
    body = space.model.body("tblock").id
    for _ in range(5):
        q = space.random_config(rng, space.start_q)
        motion = np.zeros(space.nv)
        motion[space.object_cols] = rng.normal(size=len(space.object_cols))
        geo.set_qpos(q)
        c0 = geo.data.xpos[body].copy()
        p = c0 + rng.normal(scale=0.05, size=3)
        w = geo.rotation_jacobian(body) @ motion
        v = geo.point_jacobian(body, c0) @ motion + np.cross(w, p - c0)
        assert np.allclose(v, geo.point_jacobian(body, p) @ motion, atol=1e-12)
        local = geo.to_local(body, p)
        eps = 1e-6
        geo.set_qpos(geo.integrate(q, eps * motion))
        fd = (geo.to_world(body, local) - p) / eps
        assert np.allclose(v, fd, atol=1e-5)


def test_attached_needs_locked_joints_and_one_body() -> None:
    def unlocked(data: dict) -> None:  # type: ignore[type-arg]
        del data["lock"]["finger_joint1"]

    message = _tblock_error(unlocked)
    assert ".attached1[0]:" in message and "finger_joint1" in message and "lock" in message

    def several(data: dict) -> None:  # type: ignore[type-arg]
        data["pairs"][0]["attached1"] = ["hand"]  # body1 is link[1-7]

    message = _tblock_error(several)
    assert "pairs[0].body1:" in message and "expected one body" in message

    def elsewhere(data: dict) -> None:  # type: ignore[type-arg]
        _hand_entry(data)[1]["attached1"] = ["link3"]

    k = _hand_entry(yaml_task())[0]
    message = _tblock_error(elsewhere)
    assert f"pairs[{k}].attached1[0]:" in message and "below 'hand'" in message


def yaml_task() -> dict:  # type: ignore[type-arg]
    import yaml

    return yaml.safe_load(TASK.read_text())  # type: ignore[no-any-return]


def test_faces_kept_leave_out_the_top_but_not_a_point_on_no_face(
    space: StratifiedSpace, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A held contact on the T's top alone keeps the side face it had; one whose point
    lies on no face at all runs out (None), as `strat check` rule 10 has it."""
    import stratcli.faces as space_module

    hand = [p.name for p in space.pairs].index("push_hand")
    push = space.faces.push_planes[hand]
    top = next(b for b in range(32) if (1 << b) & ~push & ((1 << 10) - 1))
    side = next(b for b in range(32) if (1 << b) & push)
    space.proj.evaluate(space.start_q)
    before = ((hand, 1 << side),)
    monkeypatch.setattr(space_module, "face_mask", lambda *a: 1 << top)
    assert space.faces_kept(before, (hand,)) == before
    assert space.faces_kept((), (hand,)) == ()
    monkeypatch.setattr(space_module, "face_mask", lambda *a: 0)
    assert space.faces_kept(before, (hand,)) is None


def _hand_pair(space: StratifiedSpace) -> int:
    return next(i for i, p in enumerate(space.pairs) if p.body1 == "hand" and p.body2 == "tblock")


def test_a_settle_that_does_not_close_in_gives_up_at_its_fourth_evaluation(
    space: StratifiedSpace, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A settle whose residual stays where it started gives up at its fourth evaluation,
    not its ninth; one from a little off the surface still settles."""
    pair = _hand_pair(space)
    desired = np.zeros(space.nv)
    desired[space.object_cols] = [0.05, 0.0, 0.0]
    pr = _placement(space, space.start_q, pair, desired, admits=False)
    off = np.zeros(space.nv)
    off[space.robot_cols] = 0.01
    q_off = space.geo.integrate(pr.q, off)
    assert abs(space.proj.evaluate(q_off)[pair] - space.offset) > 1e-4
    settled = space.placement._settle(q_off, pair, space.robot_cols)
    assert settled is not None
    assert abs(space.proj.evaluate(settled)[pair] - space.offset) < 1e-5
    real = space.proj.evaluate
    calls = []

    def stalled(q: np.ndarray) -> np.ndarray:
        phi = real(q).copy()  # the geometry placed at q, for the gradients
        calls.append(q)
        phi[pair] = space.offset + 0.05  # 5 cm off however the robot moves
        return phi

    monkeypatch.setattr(space.proj, "evaluate", stalled)
    assert space.placement._settle(pr.q, pair, space.robot_cols) is None
    assert len(calls) == 4
