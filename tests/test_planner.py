"""The planner on the two self-contained tasks: solved, re-checked clean, deterministic."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from stratcli.check import check_plan
from stratcli.planner import Planner, walk_counts
from stratcli.projection import Projection
from stratcli.scene import load_scene
from stratcli.solve import plan_scene, plan_task
from stratcli.space import Segment, StratifiedSpace, Waypoint
from tests.markers import needs_menagerie

TASKS = Path(__file__).resolve().parents[1] / "tasks"
SEEDS = range(10)
STRAT = Path(sys.executable).parent / "strat"


@pytest.mark.parametrize("task", ["point2d", "planar_push"])
def test_ten_seeds_solved_and_checked(task: str, tmp_path: Path) -> None:
    for seed in SEEDS:
        out = tmp_path / f"{task}-{seed}.json"
        outcome = plan_task(TASKS / f"{task}.yaml", seed=seed, out=out, time_limit=60.0)
        assert outcome.result.solved, f"{task} seed {seed}: {outcome.result.status}"
        report = check_plan(out)
        assert report.ok, f"{task} seed {seed}: {report.violations[:5]}"
        st = outcome.plan.stats
        assert (report.makes, report.breaks) == (st.makes, st.breaks)


def test_point2d_ends_in_the_corner_stratum() -> None:
    scene = load_scene(TASKS / "point2d.yaml")
    result = plan_scene(scene, seed=0)
    names = {p.name for p in scene.pairs}
    last = result.path[-1].state
    assert {scene.pairs[i].name for i in last.active} == names == {"floor", "wall"}
    assert result.path[0].state.active == ()


def test_planar_push_moves_the_block_only_in_contact() -> None:
    scene = load_scene(TASKS / "planar_push.yaml")
    space = StratifiedSpace(scene)
    result = Planner(space, seed=1).solve(time_limit=60.0)
    assert result.solved
    obj = space.object_cols
    moved = 0
    for a, b in zip(result.path, result.path[1:], strict=False):
        d = space.difference(a.state.q, b.state.q)[obj]
        if np.max(np.abs(d)) > 1e-9:
            moved += 1
            assert space.supported(a.state.active) and space.supported(b.state.active)
    assert moved > 0
    makes, breaks, strata = walk_counts(result.path)
    assert makes >= 1 and strata >= 2


@pytest.mark.parametrize(("task", "seed"), [("point2d", 0), ("planar_push", 8)])
def test_same_seed_same_plan_file(task: str, seed: int, tmp_path: Path) -> None:
    """Two `strat plan` processes and one in-process run write byte-identical files.

    Only a search that ends before its time limit is reproducible, the limit being wall
    time, so each run must solve (planar_push seed 8 took under 1 s at commit 9551c6f; the
    limit of 20 s only bounds how long a failing run takes).
    """
    task_file = TASKS / f"{task}.yaml"
    outs = [tmp_path / run / "plan.json" for run in ("a", "b", "c")]
    for out in outs[:2]:
        done = subprocess.run(
            [str(STRAT), "plan", str(task_file), "--seed", str(seed), "--out", str(out)]
            + ["--time-limit", "20"],
            capture_output=True,
            text=True,
            timeout=120,
            env={**os.environ, "COLUMNS": "200", "NO_COLOR": "1"},
        )
        assert done.returncode == 0, done.stdout + done.stderr  # 0: solved, not cut short
        assert "planning time" in done.stdout  # the time is still shown, just not saved
    outcome = plan_task(task_file, seed=seed, out=outs[2], time_limit=20.0)
    assert outcome.result.solved and outcome.planning_time_s > 0
    first = outs[0].read_bytes()
    assert b"planning_time" not in first
    for out in outs:
        assert out.read_bytes() == first, f"{out} differs from {outs[0]}"
        assert (out.parent / f"{task}.scene.xml").read_bytes() == (
            outs[0].parent / f"{task}.scene.xml"
        ).read_bytes()
        assert sorted(p.name for p in out.parent.iterdir()) == sorted(
            ["plan.json", f"{task}.scene.xml"]
        )


def test_every_node_lies_on_its_stratum() -> None:
    scene = load_scene(TASKS / "planar_push.yaml")
    space = StratifiedSpace(scene)
    planner = Planner(space, seed=2)
    planner.solve(time_limit=60.0)
    tol = scene.planner.contact_tol
    for state in planner.states[:400]:
        phi = space.gaps(state.q)
        for i, p in enumerate(scene.pairs):
            if i in state.active:
                assert phi[i] <= tol + 1e-9
            else:
                assert phi[i] > tol - 1e-9 if p.contact else phi[i] > 0


@pytest.mark.parametrize(
    ("task", "spread", "slack"),
    [
        ("planar_push", 0.05, 1e-9),
        ("point2d", 0.05, 1e-9),
        # the Franka's mesh distances carry ~1e-4 m of convex-hull noise near edges
        pytest.param("tblock", 0.03, 1e-4, marks=needs_menagerie),
    ],
)
def test_lever_bound_covers_every_gap_change(task: str, spread: float, slack: float) -> None:
    """`Projector.levers` bounds how far a move brings a pair's bodies together: over
    random configurations and moves, no gap falls by more than levers @ |dq|. A step whose
    ends are apart is checked at its midpoint wherever the bound says they could meet (a
    Franka finger passing the block's corner between two free ends of a step)."""
    space = StratifiedSpace(load_scene(TASKS / f"{task}.yaml"))
    L = space.proj.levers
    assert L is not None and L.shape == (len(space.pairs), space.nv)
    rng = np.random.default_rng(0)
    for _ in range(200):
        q0 = space.random_config(rng, space.start_q)
        dq = np.zeros(space.nv)
        dq[space.all_cols] = rng.normal(0.0, spread, len(space.all_cols))
        q1 = space.geo.integrate(q0, dq)
        phi0, phi1 = space.gaps(q0), space.gaps(q1)
        cut = space.geo.pair_cutoff
        exact = (phi0 < cut) & (phi1 < cut)  # beyond their cut-off gaps are lower bounds
        assert np.all(np.abs(phi1 - phi0)[exact] <= (L @ np.abs(dq))[exact] + slack)
        # ... and geom pair by geom pair, where the sweep bounds each geom pair's gap by its
        # own geoms' reach (no looser than the pair's)
        G = space.proj.geom_levers
        assert G is not None
        geo = space.geo
        gp0 = geo.geom_gaps_at(q0, np.arange(len(geo.g1)))
        gp1 = geo.geom_gaps_at(q1, np.arange(len(geo.g1)))
        cut_gp = geo.cut_gp
        exact_gp = (gp0 < cut_gp) & (gp1 < cut_gp)
        assert np.all(np.abs(gp1 - gp0)[exact_gp] <= (G @ np.abs(dq))[exact_gp] + slack)
    gps, owner = space.geo.geom_pair_of(np.arange(len(space.pairs)))
    assert np.all(G[gps] <= L[owner] + 1e-12)


@pytest.mark.parametrize(("slide_gap", "held"), [(0.005, True), (0.002, False)])
def test_a_surface_is_slid_along_only_below_slide_gap(slide_gap: float, held: bool) -> None:
    """The pusher 4 mm from the obstacle, a step mostly along its face and 1 mm into it:
    with the default slide_gap (5 mm) the approach to the face is taken out of the step
    (the move slides along it); with 2 mm the gap may close to 3 mm, so the step is kept."""
    scene = load_scene(TASKS / "planar_push.yaml")
    scene = dataclasses.replace(
        scene, planner=scene.planner.model_copy(update={"slide_gap": slide_gap, "step": 0.02})
    )  # a 2 mm approach to the face per step (the block's own step would be 2.4 mm)
    space = StratifiedSpace(scene)
    q = space.start_q.copy()
    m = space.model
    q[m.joint("pusher_x").qposadr[0]] = 0.18 - 0.015 - 0.004  # obstacle face at x = 0.18
    q[m.joint("pusher_y").qposadr[0]] = 0.0
    phi = space.gaps(q)
    (pair,) = [i for i, p in enumerate(scene.pairs) if {p.body1, p.body2} == {"pusher", "obstacle"}]
    assert phi[pair] == pytest.approx(0.004, abs=1e-6)
    cols = space.robot_cols
    delta = np.zeros(len(cols))
    x = [k for k, c in enumerate(cols.tolist()) if m.dof_jntid[c] == m.joint("pusher_x").id][0]
    delta[x], delta[1 - x] = 0.1, 1.0  # toward the face at a tenth of the slope
    delta *= space.cfg.step / np.linalg.norm(delta)
    winv = 1.0 / space.weights[cols]
    d = space.geodesic._slide(
        np.zeros((0, len(cols))), phi, delta.copy(), delta, cols, winv, (), None
    )
    if held:
        assert abs(d[x]) < 1e-9 and abs(d[1 - x]) > 0.5 * abs(delta[1 - x])
    else:
        np.testing.assert_allclose(d, delta)


@pytest.mark.parametrize("stride", [1.0, 4.0])
def test_a_robot_step_is_longer_only_where_the_lever_bound_leaves_room(stride: float) -> None:
    """planner.free_stride: far from every body the pusher may take `stride` steps at once;
    4 mm from the obstacle, heading for it, one step; a step as long as allowed keeps every
    gap it can change above 5 contact tolerances."""
    scene = load_scene(TASKS / "planar_push.yaml")
    scene = dataclasses.replace(
        scene, planner=scene.planner.model_copy(update={"free_stride": stride})
    )
    space = StratifiedSpace(scene)
    m, cols, step = space.model, space.robot_cols, space.cfg.step
    x = [k for k, c in enumerate(cols.tolist()) if m.dof_jntid[c] == m.joint("pusher_x").id][0]
    toward = np.zeros(len(cols))
    toward[x] = 1.0 / np.sqrt(space.weights[cols][x])  # +x, unit in the W-norm
    far = space.start_q.copy()  # pusher at (-0.15, 0.1): its gaps above 9 cm
    assert np.min(space.gaps(far)[space.robot_pair]) > 0.09
    assert space.refiner.free_step(space.gaps(far), toward, cols) == pytest.approx(stride * step)
    near = far.copy()
    near[m.joint("pusher_x").qposadr[0]] = 0.18 - 0.015 - 0.004  # obstacle face at x = 0.18
    near[m.joint("pusher_y").qposadr[0]] = -0.1
    assert space.refiner.free_step(space.gaps(near), toward, cols) == pytest.approx(step)
    mid = far.copy()
    mid[m.joint("pusher_x").qposadr[0]] = 0.18 - 0.015 - 0.03  # 3 cm short of the face
    mid[m.joint("pusher_y").qposadr[0]] = -0.1
    length = space.refiner.free_step(space.gaps(mid), toward, cols)
    assert step <= length <= stride * step
    dq = np.zeros(space.nv)
    dq[cols] = length * toward
    end = space.geo.integrate(mid, dq)
    assert space.gaps(end)[space.robot_pair].min() >= 5.0 * space.contact_tol - 1e-9


@pytest.mark.parametrize("probe", [False, True])
def test_a_touch_whose_push_cannot_start_is_not_approached(probe: bool) -> None:
    """planner.probe_push: the block lies 1.5 mm from the obstacle's face and the motion
    asked of it goes straight into the obstacle. Without the probe the pusher still goes to
    a contact whose cone admits that motion, and the push then fails; with it no such
    placement is kept, so nothing is approached and the tree does not grow."""
    scene = load_scene(TASKS / "planar_push.yaml")
    scene = dataclasses.replace(
        scene, planner=scene.planner.model_copy(update={"probe_push": probe})
    )
    space = StratifiedSpace(scene)
    m = space.model
    q = space.start_q.copy()
    q[m.joint("block_x").qposadr[0]] = 0.18 - 0.05 - 0.0015  # obstacle face at x = 0.18
    q[m.joint("block_y").qposadr[0]] = -0.06
    target = q.copy()
    target[m.joint("block_x").qposadr[0]] += 0.1
    approaches = 0
    for seed in range(4):
        planner = Planner(space, seed=seed)
        planner._add(-1, (Waypoint(space.state_at(q), "start"),))
        planner._touch_and_push(0, target)
        approaches += sum(n for k, n in planner.stats.moves.items() if k.startswith("approach"))
        for st in planner.states:  # the block never moved
            np.testing.assert_array_equal(space.with_object_of(q, st.q), q)
        if probe:
            assert len(planner.states) == 1
    assert (approaches == 0) if probe else (approaches > 0)


def _restarting(restart_nodes: int) -> StratifiedSpace:
    """planar_push with 1 cm steps (its trees grow past 50 nodes so) and `restart_nodes`."""
    scene = load_scene(TASKS / "planar_push.yaml")
    cfg = scene.planner.model_copy(
        update={
            "restart_nodes": restart_nodes,
            "restart_stall": 0.0,
            "step": 0.01,
            "max_nodes": 60000,
        }
    )
    return StratifiedSpace(dataclasses.replace(scene, planner=cfg))


def test_a_tree_that_outgrows_restart_nodes_is_started_afresh() -> None:
    """planner.restart_nodes: planar_push needs 63-129 nodes (seeds 0-5); with a limit of
    50 a tree is discarded at 50 and the search starts again from the start, the random
    stream going on, so the run is still reproducible and ends in a fresh tree."""
    space = _restarting(50)
    runs = [Planner(space, seed=4).solve(time_limit=60.0) for _ in range(2)]
    r = runs[0]
    assert r.solved and r.stats.restarts >= 1
    assert r.stats.nodes < 50 + 30  # the last tree (one segment may add several nodes)
    np.testing.assert_array_equal(r.path[0].state.q, space.start_q)
    assert space.goal.reached(r.path[-1].state.q, r.path[-1].state.active)
    assert [w.state.q.tobytes() for w in r.path] == [w.state.q.tobytes() for w in runs[1].path]
    assert Planner(_restarting(0), seed=4).solve(time_limit=60.0).stats.restarts == 0


def test_an_unsolved_run_returns_the_closest_path_of_every_tree(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With restarts every 20 nodes, the run's time runs out just after the second
    restart (a clock that jumps then), when the last tree holds only its root: the path
    returned is that to the node nearest the goal over every tree, not the root alone."""
    import stratcli.planner as planner_mod

    space = _restarting(20)
    planner = Planner(space, seed=0)
    clock = {"now": 0.0, "trees": 0}
    new_tree = planner._new_tree

    def counted() -> None:
        clock["trees"] += 1
        if clock["trees"] >= 2:  # the second restart
            clock["now"] = 1e9
        new_tree()

    monkeypatch.setattr(planner, "_new_tree", counted)
    monkeypatch.setattr(planner_mod.time, "perf_counter", lambda: clock["now"])
    r = planner.solve(time_limit=10.0)
    assert not r.solved and r.stats.restarts == 2 and r.stats.nodes == 1
    end = r.path[-1].state
    assert r.stats.goal_distance == pytest.approx(space.goal.distance(end.q, end.active))
    assert len(r.path) > 1 and r.stats.goal_distance < space.goal.distance(space.start_q)


@pytest.mark.parametrize("sunk", [False, True])
def test_a_touch_whose_every_start_is_sunk_places_nothing(
    sunk: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A node holding a sticking contact sunk below `sunk_gap` is no start for an
    approach, and a touch with no start left gives up before it tries a single contact
    candidate (a placement costs several projections; on the cube many were placed for
    nothing): no pair is even drawn."""
    space = StratifiedSpace(load_scene(TASKS / "planar_push.yaml"))
    m = space.model
    q = space.start_q.copy()
    target = q.copy()
    target[m.joint("block_x").qposadr[0]] += 0.1
    drawn = 0
    for seed in range(3):
        planner = Planner(space, seed=seed)
        pick = planner._pick_pairs

        def counted(pool: list[int], k: int, pick=pick) -> list[int]:  # type: ignore[no-untyped-def]
            nonlocal drawn
            drawn += 1
            return pick(pool, k)

        monkeypatch.setattr(planner, "_pick_pairs", counted)
        monkeypatch.setattr(planner, "_sunk", lambda k: sunk)
        planner._add(-1, (Waypoint(space.state_at(q), "start"),))
        planner._touch_and_push(0, target)
    assert (drawn == 0) if sunk else (drawn > 0)


@pytest.mark.parametrize("keep_face", [True, False])
def test_a_contact_that_keeps_its_face_stops_at_the_corner(keep_face: bool) -> None:
    """The pusher on the block's -x face, sliding (block held) toward a point above its +y
    face: with keep_face the move ends "face" at the corner, every waypoint's contact on
    the -x face; without it the pusher goes round the corner onto the +y face."""
    scene = load_scene(TASKS / "planar_push.yaml")
    pairs = [dataclasses.replace(p, stick=False, keep_face=keep_face) for p in scene.pairs]
    space = StratifiedSpace(dataclasses.replace(scene, pairs=pairs))
    m = space.model
    (push,) = [i for i, p in enumerate(pairs) if p.support]
    q = space.start_q.copy()
    for name, value in [("pusher_x", -0.0655), ("pusher_y", 0.0), ("block_x", 0.0),
                        ("block_y", 0.0), ("block_yaw", 0.0)]:  # fmt: skip
        q[m.joint(name).qposadr[0]] = value
    state = space.state_at(q)
    assert state.active == (push,)
    assert state.faces == ((push, state.faces[0][1]),) if keep_face else state.faces == ()
    target = q.copy()
    target[m.joint("pusher_x").qposadr[0]] = 0.0
    target[m.joint("pusher_y").qposadr[0]] = 0.08
    seg = space.within(state, target, max_steps=200, object_free=False)
    assert seg.waypoints
    xs = []  # the x of the contact's point on the block
    for w in seg.waypoints:
        space.gaps(w.state.q)
        p1, p2, _n = space.geo.witness(push)
        xs.append(float(p2[0]))
    if keep_face:
        assert seg.end == "face"
        assert max(xs) <= -0.05 + 1e-3  # the witness never leaves the -x face plane
    else:
        assert seg.end != "face"
        assert max(xs) > -0.04  # along the +y face


@pytest.mark.parametrize("cut", [1.0, 0.01])
def test_a_push_whose_steps_are_cut_short_ends_stuck(
    cut: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A push's progress is measured against the step it asked for: where `advance` cuts
    every step to a hundredth (as a block wedged on an obstacle did, 30 steps of a
    hundredth each), the push ends "stuck" at its first step; uncut, it pushes on."""
    planner, space, target = _pushing_planner()
    m = space.model
    start = planner.states[0]
    advance = space.proj.advance

    def cut_short(
        q0: np.ndarray, phi: np.ndarray, dq: np.ndarray, active: set[int], **kw: Any
    ) -> tuple[np.ndarray, np.ndarray, str]:
        return advance(q0, phi, cut * dq, active, **kw)

    monkeypatch.setattr(space.proj, "advance", cut_short)
    seg = space.within(start, target, max_steps=30, drive_object=True)
    if cut < 1.0:
        assert seg.end == "stuck" and not seg.waypoints
    else:
        assert len(seg.waypoints) >= 3
        moved = seg.waypoints[-1].state.q[m.joint("block_x").qposadr[0]]
        assert moved > 0.01


def test_a_seed_repeats_its_evaluations_exactly() -> None:
    """`PlanStats.evaluations` (the search's distance evaluations) is the same in two runs
    of one seed: benches compare it where the machine's speed drifts between them."""
    runs = [plan_scene(load_scene(TASKS / "planar_push.yaml"), seed=3) for _ in range(2)]
    assert runs[0].solved and runs[0].stats.evaluations > 100
    assert runs[0].stats.evaluations == runs[1].stats.evaluations
    assert runs[0].stats.nodes == runs[1].stats.nodes


def _on_the_minus_x_face(space: StratifiedSpace, q: np.ndarray) -> Projection:
    """planar_push at q (block at the origin, pusher at y = 0) with the pusher moved onto
    the block's -x face and projected onto the contact stratum of the pusher's pair."""
    m = space.model
    q = q.copy()
    q[m.joint("pusher_x").qposadr[0]] = -0.05 - 0.015 - space.offset
    pair = [i for i, p in enumerate(space.pairs) if p.name == "push"][0]
    pr = space.proj.project(q, (pair,), (), space.robot_cols, max_iter=20)
    assert pr.converged and pair in pr.active
    return pr


def _pusher_on_the_block() -> tuple[StratifiedSpace, Projection]:
    """planar_push with the block at the origin and the pusher on its -x face."""
    space = StratifiedSpace(load_scene(TASKS / "planar_push.yaml"))
    m = space.model
    q = space.start_q.copy()
    for joint, value in (("block_x", 0.0), ("block_y", 0.0), ("pusher_y", 0.0)):
        q[m.joint(joint).qposadr[0]] = value
    return space, _on_the_minus_x_face(space, q)


def _pushing_planner() -> tuple[Planner, StratifiedSpace, np.ndarray]:
    """A planner on planar_push whose tree is one node, the pusher on the block's -x face,
    and a target 5 cm along +x (a push admitted by the cone)."""
    space, pr = _pusher_on_the_block()
    m = space.model
    start = dataclasses.replace(space.state_at(pr.q), anchors=pr.anchors, active=pr.active)
    planner = Planner(space, seed=0)
    planner._add(-1, (Waypoint(start, "start"),))
    target = pr.q.copy()
    target[m.joint("block_x").qposadr[0]] += 0.05
    return planner, space, target


def test_a_state_the_tree_holds_is_not_added_again() -> None:
    """The same segment added twice from one node gives the same nodes, not copies."""
    planner, space, target = _pushing_planner()
    seg = space.within(planner.states[0], target, max_steps=30, drive_object=True)
    assert len(seg.waypoints) >= 2
    k = planner._add_segment(0, seg, every=1)
    n = len(planner.states)
    assert n == 1 + len(seg.waypoints)
    assert planner._add_segment(0, seg, every=1) == k
    assert len(planner.states) == n


def test_a_push_that_repeats_itself_counts_as_a_failed_push(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A push from a node that ends where it ended before (a node of the tree) moved
    nothing new: it counts against the node as a push that moved nothing, where a copy
    of its end used to join the tree with none of its failures (T-block seed 5600
    pushed one node to the same pose 61 times)."""
    planner, space, target = _pushing_planner()
    seg = space.within(planner.states[0], target, max_steps=2, drive_object=True)
    assert seg.waypoints
    monkeypatch.setattr(planner, "_push", lambda state, target, max_steps=0: seg)
    planner._grow_object(target)
    n = len(planner.states)
    assert n > 1 and planner.push_fails[0] == 0
    planner.node_fails[1:n] = 10  # the push's end is passed over: the root is nearest again
    planner._grow_object(target)
    assert planner.push_fails[0] == 1
    end = seg.waypoints[-1].state.q
    assert sum(np.array_equal(s.q, end) for s in planner.states) == 1


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_an_approach_stopped_short_makes_its_contact_only_where_the_cone_admits(
    side: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The pusher is placed on the block's -x face to push it along +x, but its approach
    stops short, 1 cm off a face and more than two steps from the pre-contact pose. On the
    -x face (side -1) the contact is made from there and pushed; on the +x face (side +1)
    a contact would pull the block, so none is made: a make from far short of the
    pre-contact pose lands elsewhere than the placement (T-block: the push after 87 of 182
    such makes was refused at its first step)."""
    scene = load_scene(TASKS / "planar_push.yaml")  # with 1 cm steps: 1 cm is two of them
    cfg = scene.planner.model_copy(update={"step": 0.01})
    space = StratifiedSpace(dataclasses.replace(scene, planner=cfg))
    m = space.model
    ix, iy = (m.joint(j).qposadr[0] for j in ("pusher_x", "pusher_y"))
    bx, by = (m.joint(j).qposadr[0] for j in ("block_x", "block_y"))
    q = space.start_q.copy()
    q[[bx, by, ix, iy]] = 0.0, 0.0, -0.2, 0.0
    placed = _on_the_minus_x_face(space, q)
    pair = [i for i, p in enumerate(space.pairs) if p.name == "push"][0]
    stop = q.copy()
    stop[ix], stop[iy] = side * (0.05 + 0.015 + 0.01), 0.02
    q_pre = space.standoff(placed.q, (pair,), space.cfg.standoff)
    assert space.norm(space.difference(stop, q_pre)) > 2.0 * space.cfg.step
    assert 0.0 < space.gaps(stop)[pair] < space.cfg.reach
    within = space.within

    def approach(state, target, **kw):  # type: ignore[no-untyped-def]
        if kw.get("avoid") is not None and not kw.get("drive_object"):
            return Segment((Waypoint(space.state_at(stop), "free"),), "stuck")
        return within(state, target, **kw)

    monkeypatch.setattr(space, "within", approach)
    monkeypatch.setattr(space, "place_contact", lambda *a, **kw: placed)
    target = q.copy()
    target[bx] += 0.05
    planner = Planner(space, seed=0)
    planner._add(-1, (Waypoint(space.state_at(q), "start"),))
    planner._touch_and_push(0, target)
    makes = sum(n for k, n in planner.stats.moves.items() if k.startswith("make"))
    pushed = any(st.q[bx] > 1e-3 for st in planner.states)
    assert (makes, pushed) == ((1, True) if side < 0 else (0, False))


def test_a_break_opens_its_gap_to_the_approach_standoff() -> None:
    """A contact let go of opens to `standoff`, the gap an approach aims at, not to a few
    tolerances: the next approach starts with room to leave the object's side."""
    space, pr = _pusher_on_the_block()
    pair = pr.active[0]
    seg = space.break_contact(space.state_at(pr.q), pair)
    assert seg.end == "broken"
    last = seg.waypoints[-1].state
    assert pair not in last.active
    gap = space.proj.evaluate(last.q)[pair]
    assert space.cfg.standoff <= gap < space.cfg.standoff + 0.005
    # the waypoints from where it opened are labelled apart, and the object is held still
    opened = [w for w in seg.waypoints if pair not in w.state.active]
    assert opened and all(
        space.object_key(w.state.q) == space.object_key(pr.q) for w in seg.waypoints
    )


@pytest.mark.parametrize("stalled_extends", [True, False])
def test_a_growth_with_no_pose_left_to_push_from_extends_instead(
    stalled_extends: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Where every object pose of the tree has been passed over (`pose_fail_limit` growths
    that moved nothing), an object growth has nowhere to start: it says so, and with
    `stalled_extends` the search extends the tree toward the target as a uniform
    extension does; without, the growth is skipped. With `object_focus` 1.0 and no
    such extension the search stalled (T-block, 4 of 96 seeds unsolved in 30 s)."""
    planner, space, target = _pushing_planner()
    assert planner._grow_object(target)
    planner.node_fails[: len(planner.states)] = 10
    n = len(planner.states)
    assert not planner._grow_object(target)
    assert len(planner.states) == n

    scene = load_scene(TASKS / "planar_push.yaml")
    update = {"object_focus": 1.0, "stalled_extends": stalled_extends}
    cfg = scene.planner.model_copy(update=update)
    focused = Planner(StratifiedSpace(dataclasses.replace(scene, planner=cfg)), seed=0)
    extended: list[int] = []
    grow = focused._extend

    def extend(i: int, target: np.ndarray, target_active: tuple[int, ...]) -> None:
        extended.append(i)
        grow(i, target, target_active)

    monkeypatch.setattr(focused, "_grow_object", lambda target: False)
    monkeypatch.setattr(focused, "_extend", extend)
    focused.solve(max_nodes=30, time_limit=1.0)
    assert bool(extended) == stalled_extends


def test_a_position_only_goal_is_planned_and_checked(tmp_path: Path) -> None:
    """planar_push with no heading asked: solved, and the plan checks with any yaw."""
    import yaml

    from stratcli.check import check_plan
    from stratcli.solve import plan_task

    data = yaml.safe_load((TASKS / "planar_push.yaml").read_text())
    del data["goal"]["se2"]["yaw_deg"], data["goal"]["se2"]["yaw_tol_deg"]
    task = TASKS / "planar_push.yaml"
    (tmp_path / "planar_push.xml").write_text((TASKS / "planar_push.xml").read_text())
    (tmp_path / "pos.yaml").write_text(yaml.safe_dump(data))
    outcome = plan_task(tmp_path / "pos.yaml", seed=0, out=tmp_path / "p.json", time_limit=60.0)
    assert outcome.result.solved and task.is_file()
    report = check_plan(tmp_path / "p.json")
    assert report.ok and report.solved, report.violations


def test_quasistatic_mechanics_plans_planar_push_and_its_plan_checks(tmp_path: Path) -> None:
    """`planner.mechanics: quasistatic`: the object moves only along twists its held
    contacts can produce (the motion cone); the plan still meets the paper's conditions."""
    from stratcli.check import check_plan
    from stratcli.solve import plan_task

    task = TASKS / "ablation" / "planar_push_quasistatic.yaml"
    out = tmp_path / "p.json"
    outcome = plan_task(task, seed=0, out=out, time_limit=60.0)
    assert outcome.result.solved
    assert check_plan(out).ok


def test_quasistatic_mechanics_refuses_an_object_that_is_not_planar(tmp_path: Path) -> None:
    """The limit surface is planar: an object on a ball joint is refused, naming the key."""
    import yaml

    from stratcli.errors import PlanningError
    from stratcli.scene import load_scene
    from stratcli.space import StratifiedSpace

    data = Path(__file__).resolve().parent / "data" / "ball_turn.xml"
    (tmp_path / "ball.xml").write_text(data.read_text())
    task = {
        "name": "finger_ball",
        "model": {"mjcf": "ball.xml"},
        "passive": ["globe_ball"],
        "pairs": [{"name": "touch", "body1": "finger", "body2": "globe", "support": True}],
        "start": {"qpos": {"finger_z": -0.1}},
        "goal": {"active": ["touch"]},
        "planner": {"mechanics": "quasistatic"},
    }
    (tmp_path / "ball.yaml").write_text(yaml.safe_dump(task))
    with pytest.raises(PlanningError, match="planner.mechanics: quasistatic models a planar"):
        StratifiedSpace(load_scene(tmp_path / "ball.yaml"))
