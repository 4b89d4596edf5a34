"""Tests of `strat check`: hand-built plans on tiny models, one per violation kind, and
every plan kept in results/."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from stratcli.check import (
    CheckReport,
    check_plan,
    check_plan_model,
    effective_normal,
    plan_and_model,
)
from stratcli.errors import PlanError
from stratcli.plan import (
    BallGoalRecord,
    GoalRecord,
    JointGoalRecord,
    PairRecord,
    Plan,
    SE2GoalRecord,
    Stats,
    Waypoint,
    load_plan,
    plan_model_path,
    save_plan,
)

TOL = 1e-3

# A sphere (radius 0.05) on slide joints x, y beside a fixed box (half size 0.1):
# with y in [-0.1, 0.1] the gap is |x| - 0.15.
SPHERE_BOX = """
<mujoco>
  <worldbody>
    <body name="box"><geom name="box" type="box" size="0.1 0.1 0.1"/></body>
    <body name="ball">
      <joint name="x" type="slide" axis="1 0 0" range="-1 1"/>
      <joint name="y" type="slide" axis="0 1 0" range="-1 1"/>
      <geom name="ball" type="sphere" size="0.05"/>
    </body>
  </worldbody>
</mujoco>
"""

# A disc pusher (radius 0.015) on x, y and a passive block (half size 0.05 x 0.025) with
# x, y, yaw; qpos = (px, py, bx, by, byaw). Pusher touching the -x face: px = bx - 0.065.
PUSH = """
<mujoco>
  <worldbody>
    <body name="pusher" pos="0 0 0.03">
      <joint name="px" type="slide" axis="1 0 0"/>
      <joint name="py" type="slide" axis="0 1 0"/>
      <geom name="pusher" type="sphere" size="0.015"/>
    </body>
    <body name="block" pos="0 0 0.03">
      <joint name="bx" type="slide" axis="1 0 0"/>
      <joint name="by" type="slide" axis="0 1 0"/>
      <joint name="byaw" type="hinge" axis="0 0 1"/>
      <geom name="block" type="box" size="0.05 0.025 0.025"/>
    </body>
  </worldbody>
</mujoco>
"""

# A rod (capsule along +x, length 0.3) on a slide and a ball joint (nq = 5, nv = 4) and a
# fixed post at POST; qpos = (lift, qw, qx, qy, qz).
BALL = """
<mujoco>
  <worldbody>
    <body name="arm">
      <joint name="lift" type="slide" axis="0 0 1" range="-1 1"/>
      <joint name="ball" type="ball"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
    </body>
    <body name="post" pos="POST"><geom name="post" type="sphere" size="0.03"/></body>
  </worldbody>
</mujoco>
"""

Q90Z = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]  # 90 deg about z


def record(
    xml: str, name: str, b1: str, b2: str, g1: str = "", g2: str = "", **flags: Any
) -> PairRecord:
    """A pair record between one geom of each body (by default named like the body)."""
    m = mujoco.MjModel.from_xml_string(xml)
    g1, g2 = g1 or b1, g2 or b2

    def gid(g: str) -> int:
        return int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g))

    return PairRecord(
        name=name,
        body1=b1,
        body2=b2,
        geoms1=[g1],
        geoms2=[g2],
        geom_ids1=[gid(g1)],
        geom_ids2=[gid(g2)],
        contact=flags.pop("contact", True),
        **flags,
    )


def wp(qpos: list[float], active: list[str], move: str, **anchors: list[list[float]]) -> Waypoint:
    return Waypoint(qpos=[float(v) for v in qpos], active=active, move=move, anchors=anchors)


def make_plan(
    waypoints: list[Waypoint], pairs: list[PairRecord], goal: GoalRecord, **kw: Any
) -> Plan:
    """A plan whose stats count the makes and breaks of its labels (unless given)."""
    steps = list(itertools.pairwise(waypoints))
    makes = sum(len(set(b.active) - set(a.active)) for a, b in steps)
    breaks = sum(len(set(a.active) - set(b.active)) for a, b in steps)
    fields: dict[str, Any] = {
        "task": "task.yaml",
        "task_name": "t",
        "model": "model.xml",
        "seed": 0,
        "solved": True,
        "status": "solved",
        "message": "reached the goal",
        "stats": Stats(makes=makes, breaks=breaks, nodes=len(waypoints)),
        "passive_joints": [],
        "locked_joints": {},
        "min_contacts": 0,
        "contact_tol": TOL,
        "pairs": pairs,
        "goal": goal,
        "waypoints": waypoints,
    }
    fields.update(kw)
    return Plan(**fields)


def run(tmp_path: Path, plan: Plan, xml: str) -> CheckReport:
    """Save the plan with its model and re-check it from the files, with its own first
    waypoint as the task's start (these plans have no task file; the start rule has tests
    of its own on a real task)."""
    return check_saved(save(tmp_path, plan, xml))


def save(tmp_path: Path, plan: Plan, xml: str) -> Path:
    path = tmp_path / "plans" / "plan.json"
    save_plan(plan, path, xml)
    return path


def check_saved(path: Path) -> CheckReport:
    loaded, model = plan_and_model(path)
    start = np.array(loaded.waypoints[0].qpos) if loaded.waypoints else None
    return check_plan_model(loaded, model, start)


def only(report: CheckReport, *needles: str) -> str:
    """The single violation, which must contain every needle."""
    assert report.violation_count == 1, report.violations
    (message,) = report.violations
    for needle in needles:
        assert needle in message, message
    return message


# --- sphere beside a box ------------------------------------------------------------------


def sphere_plan(**kw: Any) -> Plan:
    """Approach the box, touch it, slide along its face, leave."""
    waypoints = [
        wp([-0.5, 0.0], [], "start"),
        wp([-0.3, 0.0], [], "free"),
        wp([-0.1505, 0.0], ["touch"], "make"),
        wp([-0.1505, 0.05], ["touch"], "within"),
        wp([-0.3, 0.05], [], "break"),
    ]
    goal = GoalRecord(
        joints=[
            JointGoalRecord(joint="x", qposadr=0, value=-0.3, tol=0.01, angle=False),
            JointGoalRecord(joint="y", qposadr=1, value=0.05, tol=0.01, angle=False),
        ]
    )
    fields: dict[str, Any] = {
        "waypoints": waypoints,
        "pairs": [record(SPHERE_BOX, "touch", "ball", "box")],
        "goal": goal,
    }
    return make_plan(**(fields | kw))


def replace_wp(plan: Plan, k: int, **changes: Any) -> Plan:
    waypoints = list(plan.waypoints)
    waypoints[k] = dataclasses.replace(waypoints[k], **changes)
    return dataclasses.replace(plan, waypoints=waypoints)


def test_clean_plan_passes(tmp_path: Path) -> None:
    report = run(tmp_path, sphere_plan(), SPHERE_BOX)
    assert report.ok, report.violations
    assert report.checked_waypoints == 5 and report.checked_substeps > 0
    assert (report.makes, report.breaks) == (1, 1)
    assert report.max_penetration == 0.0
    assert report.summary().startswith("ok, solved: ")


def test_missing_model_is_a_plan_error(tmp_path: Path) -> None:
    path = tmp_path / "plan.json"
    save_plan(sphere_plan(), path, SPHERE_BOX)
    (tmp_path / "model.xml").unlink()
    with pytest.raises(PlanError, match=r"model file .*model\.xml of plan .*does not exist"):
        check_plan(path)


def test_broken_model_is_a_plan_error(tmp_path: Path) -> None:
    path = tmp_path / "plan.json"
    save_plan(sphere_plan(), path, "<mujoco><worldbody><bogus/></worldbody></mujoco>")
    with pytest.raises(PlanError, match=r"does not compile"):
        check_plan(path)


def test_penetration_at_a_waypoint(tmp_path: Path) -> None:
    plan = replace_wp(sphere_plan(), 2, qpos=[-0.148, 0.0])
    report = run(tmp_path, plan, SPHERE_BOX)
    only(report, "waypoint 2: pair 'touch' penetrates: gap -0.002 m < -contact_tol = -0.001 m")
    assert report.max_penetration == pytest.approx(0.002)


def test_penetration_only_at_a_midpoint(tmp_path: Path) -> None:
    # Both waypoints clear the box; the straight segment between them passes through it.
    plan = sphere_plan(
        waypoints=[wp([-0.3, 0.0], [], "start"), wp([0.3, 0.0], [], "free")],
        goal=GoalRecord(),
    )
    report = run(tmp_path, plan, SPHERE_BOX)
    only(report, "waypoints 0-1: pair 'touch' penetrates between the waypoints")


def test_wrong_active_labels(tmp_path: Path) -> None:
    missing = replace_wp(sphere_plan(), 3, active=[])
    report = run(tmp_path, missing, SPHERE_BOX)
    assert report.violations == [
        "waypoint 3: pair 'touch' is not listed active but its gap 0.0005 m <= contact_tol = "
        "0.001 m"
    ]
    stale = sphere_plan(stats=Stats(makes=1, breaks=0))
    stale = replace_wp(stale, 4, active=["touch"])
    report = run(tmp_path, stale, SPHERE_BOX)
    only(report, "waypoint 4: pair 'touch' is listed active but its gap 0.15 m > contact_tol")
    unknown = replace_wp(sphere_plan(), 2, active=["tuch"])
    report = run(tmp_path, unknown, SPHERE_BOX)
    assert "waypoint 2: active lists unknown pair 'tuch'; pairs are: touch" in report.violations


def test_apart_pair_must_not_touch_or_be_listed(tmp_path: Path) -> None:
    pairs = [record(SPHERE_BOX, "touch", "ball", "box", contact=False)]
    plan = sphere_plan(pairs=pairs)
    report = run(tmp_path, plan, SPHERE_BOX)
    assert "waypoint 2: apart pair 'touch' is listed active" in report.violations
    plan = sphere_plan(
        pairs=pairs,
        waypoints=[wp([-0.3, 0.0], [], "start"), wp([-0.1495, 0.0], [], "free")],
        goal=GoalRecord(),
    )
    report = run(tmp_path, plan, SPHERE_BOX)
    assert any("waypoint 1: apart pair 'touch' touches: gap" in v for v in report.violations)


def test_goal_not_reached(tmp_path: Path) -> None:
    plan = replace_wp(sphere_plan(), 4, qpos=[-0.5, 0.05])
    report = run(tmp_path, plan, SPHERE_BOX)
    only(report, "goal at the last waypoint 4: joint 'x' = -0.5, target -0.3 ± 0.01 (off by 0.2)")
    unsolved = dataclasses.replace(plan, solved=False, status="time_limit")
    assert run(tmp_path, unsolved, SPHERE_BOX).ok


def test_wrong_make_count(tmp_path: Path) -> None:
    plan = sphere_plan(stats=Stats(makes=2, breaks=1))
    report = run(tmp_path, plan, SPHERE_BOX)
    only(report, "counts: the waypoint labels make 1, stats.makes = 2")
    assert (report.makes, report.breaks) == (1, 1)


def test_bad_move_names(tmp_path: Path) -> None:
    plan = replace_wp(sphere_plan(), 3, move="slide")
    report = run(tmp_path, plan, SPHERE_BOX)
    only(report, "waypoint 3: unknown move 'slide'; moves are: free, within, make, break")
    plan = replace_wp(sphere_plan(), 0, move="free")
    report = run(tmp_path, plan, SPHERE_BOX)
    only(report, "waypoint 0: move is 'free', the first waypoint's must be 'start'")


def test_configuration_rules(tmp_path: Path) -> None:
    report = run(tmp_path, replace_wp(sphere_plan(), 1, qpos=[-1.3, 0.0]), SPHERE_BOX)
    only(report, "waypoint 1: joint 'x' = -1.3 is outside its range [-1, 1]")
    report = run(tmp_path, replace_wp(sphere_plan(), 1, qpos=[-0.3]), SPHERE_BOX)
    only(report, "waypoint 1: qpos has 1 values, the model has nq = 2")
    report = run(tmp_path, replace_wp(sphere_plan(), 1, qpos=[math.nan, 0.0]), SPHERE_BOX)
    only(report, "waypoint 1: qpos[0] is nan (must be finite)")
    report = run(tmp_path, sphere_plan(locked_joints={"y": 0.0}), SPHERE_BOX)
    assert report.violation_count == 2
    assert report.violations[0] == "waypoint 3: locked joint 'y' = 0.05, locked at 0"


# --- pusher and passive block ---------------------------------------------------------------


def push_plan(**pair_flags: Any) -> Plan:
    """Touch the block's -x face, push it 0.1 along +x, back off."""
    flags = {"support": True, "cone_deg": 45.0} | pair_flags
    waypoints = [
        wp([-0.2, 0.0, 0.0, 0.0, 0.0], [], "start"),
        wp([-0.0655, 0.0, 0.0, 0.0, 0.0], ["push"], "make"),
        wp([0.0345, 0.0, 0.1, 0.0, 0.0], ["push"], "within"),
        wp([0.0, 0.0, 0.1, 0.0, 0.0], [], "break"),
    ]
    goal = GoalRecord(
        se2=SE2GoalRecord(
            joints=["bx", "by", "byaw"],
            qposadr=[2, 3, 4],
            x=0.1,
            y=0.0,
            yaw=0.0,
            pos_tol=0.01,
            yaw_tol=0.1,
        )
    )
    return make_plan(
        waypoints,
        [record(PUSH, "push", "pusher", "block", **flags)],
        goal,
        passive_joints=["bx", "by", "byaw"],
        min_contacts=1,
    )


def test_clean_push_passes(tmp_path: Path) -> None:
    report = run(tmp_path, push_plan(), PUSH)
    assert report.ok, report.violations
    assert (report.makes, report.breaks) == (1, 1)


def test_passive_motion_without_contact(tmp_path: Path) -> None:
    plan = replace_wp(push_plan(), 3, qpos=[0.0, 0.0, 0.12, 0.0, 0.0])  # block drifts on
    report = run(tmp_path, plan, PUSH)
    assert report.violation_count == 2  # the drift and the goal it now misses
    assert report.violations[0] == (
        "waypoints 2-3: passive coordinates move (max |dq| = 0.02) but waypoint 3 lists 0 "
        "active support contact(s), min_contacts = 1"
    )


def test_pulling_leaves_the_cone(tmp_path: Path) -> None:
    plan = replace_wp(push_plan(), 2, qpos=[-0.1655, 0.0, -0.1, 0.0, 0.0])
    plan = replace_wp(plan, 3, qpos=[-0.2, 0.0, -0.1, 0.0, 0.0])
    plan = dataclasses.replace(plan, goal=GoalRecord())
    report = run(tmp_path, plan, PUSH)
    only(report, "waypoints 1-2: pair 'push' leaves its contact cone", "0.1 m at 180 deg")


@pytest.mark.parametrize(("cone_deg", "ok"), [(45.0, False), (90.0, True)])
def test_dragging_sideways_needs_a_wide_cone(tmp_path: Path, cone_deg: float, ok: bool) -> None:
    plan = replace_wp(push_plan(cone_deg=cone_deg), 2, qpos=[-0.0655, 0.02, 0.0, 0.02, 0.0])
    plan = replace_wp(plan, 3, qpos=[-0.2, 0.02, 0.0, 0.02, 0.0])
    plan = dataclasses.replace(plan, goal=GoalRecord())
    report = run(tmp_path, plan, PUSH)
    assert report.ok is ok, report.violations
    if not ok:
        only(report, "at 90 deg from the 3-D inward normal (1, 0, 0) (cone 45 deg")


def test_turning_the_block_uses_its_contact_point(tmp_path: Path) -> None:
    # Yaw about the block's centre moves the -x face contact point sideways (-y at +yaw):
    # outside a 45 deg cone, although the block's origin does not move at all.
    plan = replace_wp(push_plan(), 2, qpos=[-0.0655, 0.0, 0.0, 0.0, 0.05])
    plan = replace_wp(plan, 3, qpos=[-0.2, 0.0, 0.0, 0.0, 0.05])
    plan = dataclasses.replace(plan, goal=GoalRecord())
    report = run(tmp_path, plan, PUSH)
    only(report, "waypoints 1-2: pair 'push' leaves its contact cone", "at 88.5676 deg")


def stick_plan() -> Plan:
    """The push with a sticking contact: l1 on the disc, l2 on the block face."""
    anchors = [[0.015, 0.0, 0.0], [-0.05, 0.0, 0.0]]  # 0.0005 m apart at the make
    plan = push_plan(stick=True)
    plan = replace_wp(plan, 1, anchors={"push": anchors})
    return replace_wp(plan, 2, anchors={"push": anchors})


def test_sticking_plan_passes(tmp_path: Path) -> None:
    report = run(tmp_path, stick_plan(), PUSH)
    assert report.ok, report.violations


def test_sticking_anchor_drift(tmp_path: Path) -> None:
    plan = replace_wp(stick_plan(), 2, anchors={"push": [[0.015, 0.0, 0.0], [-0.05, 0.01, 0.0]]})
    report = run(tmp_path, plan, PUSH)
    assert report.violation_count == 2
    assert report.violations[0].startswith(
        "waypoint 2: sticking pair 'push' anchors are 0.0100125 m apart in the world"
    )
    assert report.violations[1].startswith(
        "waypoints 1-2: sticking pair 'push' stays active but its anchors change"
    )


def test_sticking_needs_anchors(tmp_path: Path) -> None:
    plan = replace_wp(stick_plan(), 2, anchors={})
    report = run(tmp_path, plan, PUSH)
    only(report, "waypoint 2: sticking pair 'push' is active but has no anchors")
    plan = replace_wp(stick_plan(), 3, anchors=stick_plan().waypoints[2].anchors)
    report = run(tmp_path, plan, PUSH)
    only(report, "waypoint 3: anchors for 'push', which is not an active sticking pair")


def test_sliding_a_sticking_contact_is_caught(tmp_path: Path) -> None:
    # The pusher slides 0.01 along the face while the recorded points stay the same.
    plan = replace_wp(stick_plan(), 2, qpos=[0.0345, 0.01, 0.1, 0.0, 0.0])
    report = run(tmp_path, plan, PUSH)
    only(report, "waypoint 2: sticking pair 'push' anchors are", "apart in the world")


# --- ball joint ------------------------------------------------------------------------------


def ball_plan(xml: str, target: list[float]) -> Plan:
    waypoints = [wp([0.0, 1.0, 0.0, 0.0, 0.0], [], "start"), wp([0.0, *Q90Z], [], "free")]
    goal = GoalRecord(ball=BallGoalRecord(joint="ball", qposadr=1, quat=target, tol=0.01))
    pairs = [record(xml, "clear", "arm", "post", "rod", "post", contact=False)]
    return make_plan(waypoints, pairs, goal)


def test_ball_joint_midpoint_penetration(tmp_path: Path) -> None:
    # The post sits on the rod's sweep at 45 deg: clear at 0 and 90 deg, hit half-way.
    xml = BALL.replace("POST", "0.2 0.2 0")
    report = run(tmp_path, ball_plan(xml, Q90Z), xml)
    only(report, "waypoints 0-1: pair 'clear' touches between the waypoints")


def test_ball_goal(tmp_path: Path) -> None:
    xml = BALL.replace("POST", "-0.3 0 0")
    assert run(tmp_path, ball_plan(xml, Q90Z), xml).ok
    assert run(tmp_path, ball_plan(xml, [-v for v in Q90Z]), xml).ok  # q and -q agree
    report = run(tmp_path, ball_plan(xml, [1.0, 0.0, 0.0, 0.0]), xml)
    only(report, "goal at the last waypoint 1: ball joint 'ball' is 1.5708 rad from the target")


def test_only_the_first_50_violations_are_kept(tmp_path: Path) -> None:
    waypoints = [wp([-0.5, 0.0], [], "start")] + [wp([-0.5, 0.0], [], "hop")] * 60
    report = run(tmp_path, sphere_plan(waypoints=waypoints, goal=GoalRecord()), SPHERE_BOX)
    assert report.violation_count == 60 and len(report.violations) == 50
    assert report.violations[0].startswith("waypoint 1: unknown move 'hop'")
    assert "60 violation(s)" in report.summary()


# --- every plan in results/ ------------------------------------------------------------------

RESULTS = Path(__file__).resolve().parents[1] / "results"
# the bench's folder, its held-out seeds' (`results/heldout/`, a results folder of its own)
# and the ablations' and the mechanics' (committed plans name their task files too)
RESULT_DIRS = [RESULTS, RESULTS / "heldout", RESULTS / "mechanics", RESULTS / "ablation"]
RESULT_PLANS = sorted(p for d in RESULT_DIRS for p in d.glob("*/plans/*.json"))
# Plans in results/ known not to check, with the one violation each has: none today (the
# T-block's plans, not committed, are checked too where `strat bench` wrote them).
KNOWN_VIOLATIONS: dict[str, str] = {}


# Tasks whose plans in results/ are known not to check (an xfail each, with the reason):
# none today. The cube's (not committed) all passed at the last bench.
KNOWN_BAD_TASKS: dict[str, str] = {}


def _result_param(path: Path) -> object:
    task = path.parents[1].name
    if task in KNOWN_BAD_TASKS:
        return pytest.param(path, marks=pytest.mark.xfail(reason=KNOWN_BAD_TASKS[task]))
    return path


@pytest.mark.parametrize(
    "path",
    [_result_param(p) for p in RESULT_PLANS],
    ids=lambda p: p.relative_to(RESULTS).as_posix(),
)
def test_every_plan_in_results_checks(path: Path) -> None:
    try:
        report = check_plan(path)
    except PlanError as e:
        if "does not compile" not in str(e):
            raise
        pytest.skip(f"its model does not load here (e.g. mesh files it needs are absent): {e}")
    known = KNOWN_VIOLATIONS.get(path.relative_to(RESULTS).as_posix())
    if known is None:
        assert report.ok, report.violations[:5]
    else:
        assert len(report.violations) == 1, report.violations[:5]
        assert report.violations[0].startswith(known), report.violations[0]
    assert report.checked_waypoints == len(load_plan(path).waypoints) > 0


def test_results_keep_the_plan_of_every_trial_with_its_model() -> None:
    # what the test above checks is every plan a benchmark wrote, not a subset
    assert RESULT_PLANS, f"no plans under {RESULTS}"
    for trials in sorted(t for d in RESULT_DIRS for t in d.glob("*/trials.jsonl")):
        if not (trials.parent / "plans").is_dir():
            continue  # plans not kept here (the T-block's are not committed)
        for line in trials.read_text().splitlines():
            record = json.loads(line)
            if record.get("plan"):
                path = trials.parents[1] / str(record["plan"])
                assert path in RESULT_PLANS, f"{trials}: seed {record['seed']}: no {path}"
    for path in RESULT_PLANS:
        assert plan_model_path(load_plan(path), path).is_file(), f"{path}: its model is missing"


def test_effective_normal_drops_what_finite_differences_leave_of_a_fixed_centre() -> None:
    """A point of a body turning about a fixed centre moves only across its radius: the
    finite-difference velocities span that plane up to noise of about 1e-6, and the part
    of the normal along the radius must not count (it once did, with a 1e-9 cut-off, and
    the LEAP cube's tip cones were judged against the whole normal)."""
    import numpy as np

    rng = np.random.default_rng(0)
    r = np.array([0.3, -0.5, 0.1])
    r /= np.linalg.norm(r)
    omega = rng.normal(size=(3, 3))
    Jo = np.cross(omega.T, r).T * 0.03  # columns: omega_k x r, all across the radius
    Jo += 1e-8 * rng.normal(size=Jo.shape)  # finite-difference noise
    n = 0.6 * r + 0.8 * np.cross(r, [0.0, 0.0, 1.0]) / np.linalg.norm(np.cross(r, [0, 0, 1.0]))
    n_eff = effective_normal(Jo, n)
    assert abs(float(n_eff @ r)) < 1e-6
    assert abs(float(np.linalg.norm(n_eff)) - 0.8) < 1e-6
    # a planar block: x, y and yaw move a side point every way in the plane, not up
    Jp = np.array([[1.0, 0.0, -0.02], [0.0, 1.0, 0.05], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(
        effective_normal(Jp, np.array([0.6, 0.0, 0.8])), [0.6, 0, 0], atol=1e-12
    )
    np.testing.assert_allclose(effective_normal(np.eye(3), n), n, atol=1e-12)


# --- a contact that keeps its face -----------------------------------------------------------


def corner_plan(*, keep_face: bool, onto_next_face: bool) -> Plan:
    """Touch the block's -x face, slide to its corner (-0.05, 0.025), roll round it at
    0.0155 from the corner (30 degree steps, so no midpoint cuts it) and, with
    `onto_next_face`, slide on along the +y face; the block stays put."""
    r = 0.0155
    arc = [
        [-0.05 - r * math.cos(math.radians(a)), 0.025 + r * math.sin(math.radians(a))]
        for a in (0, 30, 60, 90)
    ]
    path = [[-0.0655, 0.0], *arc] + ([[-0.03, 0.025 + r]] if onto_next_face else [])
    x, y = path[-1]
    held = [[px, py, 0.0, 0.0, 0.0] for px, py in path]
    leave = [x, y + 0.05, 0.0, 0.0, 0.0]
    return held_plan(PUSH, [-0.2, 0.0, 0.0, 0.0, 0.0], held, leave, keep_face)


def held_plan(
    xml: str, start: list[float], held: list[list[float]], leave: list[float], keep_face: bool
) -> Plan:
    """From `start`, the pusher's contact with the still block made at the first of `held`,
    held through them, and let go at `leave`."""
    waypoints = [wp(start, [], "start")]
    waypoints += [wp(q, ["push"], "make" if k == 0 else "within") for k, q in enumerate(held)]
    waypoints.append(wp(leave, [], "break"))
    return make_plan(
        waypoints,
        [record(xml, "push", "pusher", "block", support=True, keep_face=keep_face)],
        GoalRecord(),
        passive_joints=["bx", "by", "byaw"],
        min_contacts=1,
    )


def test_a_contact_may_pivot_on_the_corner_of_the_face_it_keeps(tmp_path: Path) -> None:
    report = run(tmp_path, corner_plan(keep_face=True, onto_next_face=False), PUSH)
    assert report.ok, report.violations


@pytest.mark.parametrize("keep_face", [True, False])
def test_a_contact_that_keeps_its_face_may_not_slide_onto_the_next(
    tmp_path: Path, keep_face: bool
) -> None:
    report = run(tmp_path, corner_plan(keep_face=keep_face, onto_next_face=True), PUSH)
    if keep_face:
        only(report, "waypoints 5-6: pair 'push' keeps its face", "onto another face")
    else:
        assert report.ok, report.violations


# The disc pusher of PUSH free to rise as well: qpos = (px, py, pz, bx, by, byaw).
PUSH_UP = PUSH.replace(
    '<joint name="py" type="slide" axis="0 1 0"/>',
    '<joint name="py" type="slide" axis="0 1 0"/><joint name="pz" type="slide" axis="0 0 1"/>',
)


def over_the_top_plan(*, to_other_side: bool) -> Plan:
    """Touch the block on the edge of its -x face and its top, slide along the top and,
    with `to_other_side`, round onto the edge of its +x face; the block stays put. The top
    cannot be pushed on (the block moves in the plane), so it carries no contact from one
    side to the other: on the top the contact keeps the -x face it had."""
    r, top = 0.0155, 0.025  # heights from the block's centre, the pusher's too
    path = [
        (-0.05 - r * math.sin(math.radians(a)), top + r * math.cos(math.radians(a)))
        for a in (45, 20, 0)
    ]
    path += [(-0.04 + 0.01 * k, top + r) for k in range(9)]
    if to_other_side:
        path += [
            (0.05 + r * math.sin(math.radians(a)), top + r * math.cos(math.radians(a)))
            for a in (0, 30, 60, 90)
        ]
    x, z = path[-1]
    held = [[px, 0.0, pz, 0.0, 0.0, 0.0] for px, pz in path]
    leave = [x + 0.05, 0.0, z + 0.05, 0.0, 0.0, 0.0]
    return held_plan(PUSH_UP, [-0.2, 0.0, 0.1, 0.0, 0.0, 0.0], held, leave, True)


def test_the_top_of_a_planar_block_carries_no_contact_to_another_face(tmp_path: Path) -> None:
    report = run(tmp_path, over_the_top_plan(to_other_side=False), PUSH_UP)
    assert report.ok, report.violations
    report = run(tmp_path, over_the_top_plan(to_other_side=True), PUSH_UP)
    only(report, "pair 'push' keeps its face", "onto another face")


def test_a_plan_without_keep_face_reads_as_not_keeping_it(tmp_path: Path) -> None:
    plan = corner_plan(keep_face=True, onto_next_face=True)
    path = tmp_path / "plans" / "plan.json"
    save_plan(plan, path, PUSH)
    data = json.loads(path.read_text())
    for pair in data["pairs"]:
        assert pair.pop("keep_face") is True
    path.write_text(json.dumps(data))
    assert load_plan(path).pairs[0].keep_face is False
    assert check_saved(path).ok


# --- the paper's conditions, strictly (issue 31's five findings) --------------------------


def test_a_hand_resting_on_top_cannot_push_the_block_sideways(tmp_path: Path) -> None:
    """The cone is about the 3-D normal: a contact on the top of a planar block has the
    normal (0, 0, -1), and sliding the block along x moves its point at 90 degrees."""
    top = 0.025 + 0.015 + 0.0005  # pusher centre above the block's centre, in contact
    held = [[0.0, 0.0, top, 0.0, 0.0, 0.0], [0.03, 0.0, top, 0.03, 0.0, 0.0]]
    leave = [0.03, 0.0, 0.1, 0.03, 0.0, 0.0]
    plan = held_plan(PUSH_UP, [0.0, 0.0, 0.1, 0.0, 0.0, 0.0], held, leave, False)
    pair = record(PUSH_UP, "push", "pusher", "block", support=True, cone_deg=45.0)
    plan = dataclasses.replace(plan, goal=GoalRecord(), pairs=[pair])
    report = run(tmp_path, plan, PUSH_UP)
    only(
        report,
        "waypoints 1-2: pair 'push' leaves its contact cone",
        "at 90 deg from the 3-D inward normal (0, 0, -1) (cone 45 deg",
    )


# A second disc pusher beside the PUSH block: qpos = (px, py, bx, by, byaw, ox, oy).
TWO = PUSH.replace(
    "</worldbody>",
    """<body name="other" pos="0 0 0.03">
      <joint name="ox" type="slide" axis="1 0 0"/>
      <joint name="oy" type="slide" axis="0 1 0"/>
      <geom name="other" type="sphere" size="0.015"/>
    </body>
  </worldbody>""",
)


@pytest.mark.parametrize("support", [True, False])
def test_every_held_contact_is_checked_not_only_the_nearest(tmp_path: Path, support: bool) -> None:
    """The pusher on -x pushes the block +x well inside its cone; the second contact, on
    +x with the larger gap, is dragged along behind (a pull). Both are held: the pull is
    reported, for a support (its cone) and for any other contact (no pull)."""
    a, b = -0.0655, 0.0658  # pusher gaps 0.5 mm and 0.8 mm
    qs = [
        [-0.2, 0.0, 0.0, 0.0, 0.0, 0.3, 0.0],
        [a, 0.0, 0.0, 0.0, 0.0, b, 0.0],
        [a + 0.02, 0.0, 0.02, 0.0, 0.0, b + 0.02, 0.0],
        [-0.2, 0.0, 0.02, 0.0, 0.0, 0.3, 0.0],
    ]
    pairs = [
        record(TWO, "push", "pusher", "block", support=True, cone_deg=45.0),
        record(TWO, "drag", "other", "block", support=support, cone_deg=45.0),
    ]
    waypoints = [
        wp(qs[0], [], "start"),
        wp(qs[1], ["push", "drag"], "make"),
        wp(qs[2], ["push", "drag"], "within"),
        wp(qs[3], [], "break"),
    ]
    plan = make_plan(waypoints, pairs, GoalRecord(), passive_joints=["bx", "by", "byaw"])
    plan = dataclasses.replace(plan, min_contacts=1)
    report = run(tmp_path, plan, TWO)
    rule = "cone 45 deg" if support else "a contact never pulls"
    only(report, "waypoints 1-2: pair 'drag' leaves its contact cone", "at 180 deg", rule)


def test_an_exact_touch_still_has_a_normal(tmp_path: Path) -> None:
    """Witness points that coincide (gap exactly 0) give the normal of the distance's
    gradient, so a pull there is caught rather than skipped."""
    plan = replace_wp(push_plan(), 1, qpos=[-0.065, 0.0, 0.0, 0.0, 0.0])
    plan = replace_wp(plan, 2, qpos=[-0.165, 0.0, -0.1, 0.0, 0.0])
    plan = replace_wp(plan, 3, qpos=[-0.2, 0.0, -0.1, 0.0, 0.0])
    plan = dataclasses.replace(plan, goal=GoalRecord())
    report = run(tmp_path, plan, PUSH)
    only(report, "waypoints 1-2: pair 'push' leaves its contact cone", "at 180 deg")


# A sphere (radius 0.01) on a slide along x and a wall 4 mm thick at x = 0.2.
THIN = """
<mujoco>
  <worldbody>
    <body name="wall" pos="0.2 0 0"><geom name="wall" type="box" size="0.002 0.1 0.1"/></body>
    <body name="ball">
      <joint name="x" type="slide" axis="1 0 0" range="-1 1"/>
      <geom name="ball" type="sphere" size="0.01"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize("contact", [True, False])
def test_a_thin_body_crossed_away_from_the_midpoint_is_caught(
    tmp_path: Path, contact: bool
) -> None:
    """From x = -0.5 to 0.5 the midpoint (x = 0) is 0.188 m clear and both ends are clear;
    the wall is crossed at t = 0.7. A midpoint check passes this; the sweep does not."""
    pair = record(THIN, "wall", "ball", "wall", contact=contact)
    plan = make_plan([wp([-0.5], [], "start"), wp([0.5], [], "free")], [pair], GoalRecord())
    report = run(tmp_path, plan, THIN)
    what = "penetrates" if contact else "touches"
    only(report, f"waypoints 0-1: pair 'wall' {what} between the waypoints", "t = 0.")


def test_an_unsolved_plan_is_never_a_bare_ok(tmp_path: Path) -> None:
    plan = dataclasses.replace(
        sphere_plan(), solved=False, status="time_limit", message="time limit"
    )
    report = run(tmp_path, plan, SPHERE_BOX)
    assert report.ok and not report.solved
    assert report.verdict == "ok, unsolved (time_limit)"
    assert report.summary().startswith("ok, unsolved (time_limit): ")
