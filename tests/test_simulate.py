"""Tests of `strat simulate`: the replay validated on pushes whose outcome is known, then
run end to end on a planned T-block seed."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar
from test_check import make_plan, record, wp

from stratcli.dynamics import Dynamics, PairGeoms
from stratcli.errors import StratError
from stratcli.plan import GoalRecord, SE2GoalRecord, save_plan
from stratcli.records import BallGoalRecord
from stratcli.simulate import Replay, motion_of, scaled, simulate_file, simulate_plan
from stratcli.support import GRID, INSET
from stratcli.task import Physics
from tests.markers import needs_menagerie

TASKS = Path(__file__).resolve().parents[1] / "tasks"
HALF = (0.05, 0.025)  # the block's half length and width [m]

# A disc pusher (radius 0.01) on x, y and a 10 x 5 x 5 cm, 0.5 kg block on x, y, yaw; the
# pusher's centre 1 cm above the table, low on the block's face. qpos = (px, py, bx, by, byaw).
BLOCK = """
<mujoco>
  <worldbody>
    <body name="pusher" pos="0 0 0.011">
      <joint name="px" type="slide" axis="1 0 0"/>
      <joint name="py" type="slide" axis="0 1 0"/>
      <geom name="pusher" type="sphere" size="0.01"/>
    </body>
    <body name="block" pos="0 0 0.025">
      <joint name="bx" type="slide" axis="1 0 0"/>
      <joint name="by" type="slide" axis="0 1 0"/>
      <joint name="byaw" type="hinge" axis="0 0 1"/>
      <geom name="block" type="box" size="0.05 0.025 0.025" mass="0.5"/>
    </body>
  </worldbody>
</mujoco>
"""
TOUCH = -0.0605  # the pusher's x touching the -x face (0.5 mm gap)


def servoed(kp: float, force: float | None = None) -> str:
    """BLOCK with the pusher on position actuators of stiffness `kp` [N/m], their force
    limited to `force` [N] where given."""
    limit = "" if force is None else f' forcelimited="true" forcerange="-{force} {force}"'
    acts = "".join(f'<position joint="{j}" kp="{kp}"{limit}/>' for j in ("px", "py"))
    # a 1 kg pusher: a servo this stiff on the bare 4 g sphere outruns the 1 ms step
    heavy = BLOCK.replace('size="0.01"/>', 'size="0.01" mass="1"/>', 1)
    return heavy.replace("</mujoco>", f"<actuator>{acts}</actuator></mujoco>")


def push(
    tmp_path: Path, offset: float, dist: float, xml: str = BLOCK, **physics: float | str | bool
) -> Replay:
    """Touch the -x face `offset` from its centre line and push `dist` along x (a negative
    `dist` pulls); the goal is the block where a perfect push would leave it."""
    moved = max(dist - 0.0005, 0.0)
    waypoints = [
        wp([-0.2, offset, 0.0, 0.0, 0.0], [], "start"),
        wp([TOUCH, offset, 0.0, 0.0, 0.0], ["push"], "make"),
        wp([TOUCH + dist, offset, moved, 0.0, 0.0], ["push"], "within"),
    ]
    goal = GoalRecord(
        se2=SE2GoalRecord(
            joints=["bx", "by", "byaw"],
            qposadr=[2, 3, 4],
            x=moved,
            y=0.0,
            yaw=0.0,
            pos_tol=0.001,
            yaw_tol=math.radians(1.0),
        )
    )
    plan = make_plan(
        waypoints,
        [record(xml, "push", "pusher", "block", support=True, cone_deg=45.0)],
        goal,
        passive_joints=["bx", "by", "byaw"],
        min_contacts=1,
    )
    path = tmp_path / "plan.json"
    save_plan(plan, path, xml)
    return simulate_plan(
        plan, path.with_name("model.xml"), Physics.model_validate({"settle": 0.2, **physics})
    )


def yaw_of(replay: Replay) -> float:
    w, x, y, z = replay.final_quat
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quasi_static_turn(offset: float) -> float:
    """The limit-surface prediction [rad per m of the block's x]: with the contact sticking
    at (-a, offset) and the pusher moving along +x, the block's twist is the one of least
    frictional power over its support (Peshkin and Sanderson's minimum-power principle),
    the support being the replay's grid of equally loaded points under the block."""
    a, b = HALF
    us = np.linspace(-1.0, 1.0, GRID) * (a - INSET)
    vs = np.linspace(-1.0, 1.0, GRID) * (b - INSET)
    points = [(u, v) for u in us for v in vs]

    def power(w: float) -> float:
        vx, vy = 1.0 + w * offset, w * a  # the contact point moves with the pusher
        return sum(math.hypot(vx - w * ry, vy + w * rx) for rx, ry in points)

    w = float(minimize_scalar(power, bounds=(-100.0, 100.0), method="bounded").x)
    return w / (1.0 + w * offset)


def test_a_centred_push_moves_the_block_straight(tmp_path: Path) -> None:
    replay = push(tmp_path, 0.0, 0.1)
    assert replay.executes, replay
    assert replay.position_error < 0.001 and replay.angle_error_deg < 1.0
    assert abs(replay.final_position[1]) < 0.001


@pytest.mark.parametrize("offset", [0.01, 0.02])
def test_an_off_centre_push_turns_the_block_as_quasi_static_pushing_predicts(
    tmp_path: Path, offset: float
) -> None:
    replay = push(tmp_path, offset, 0.011)
    turn = yaw_of(replay) / replay.final_position[0]  # [rad per m]
    predicted = quasi_static_turn(offset)
    assert turn < 0.0 and predicted < 0.0  # above the centre line: clockwise
    assert abs(turn / predicted - 1.0) < 0.2, (turn, predicted)


def test_a_plan_that_pulls_leaves_the_block_behind(tmp_path: Path) -> None:
    replay = push(tmp_path, 0.0, -0.05)
    assert np.linalg.norm(replay.final_position[:2]) < 1e-4
    assert replay.max_deviation < 1e-4


def test_the_replay_says_which_motion_took_the_object_off_the_plan(tmp_path: Path) -> None:
    # the plan pushes straight, physics turns the block: the turn lies in the push step,
    # none in the make before it
    replay = push(tmp_path, 0.02, 0.011)
    kinds = replay.off_by_motion
    assert set(kinds) == {"held still", "pushed, 1 contact"}
    steps, _moved, turned = kinds["pushed, 1 contact"]
    assert steps == 1 and turned > 1.0
    assert abs(kinds["held still"][1]) < 1e-5 and abs(kinds["held still"][2]) < 1e-6
    # over every kind, the deviation at the last waypoint (here the worst one)
    assert replay.worst_waypoint == 2
    assert sum(v[1] for v in kinds.values()) == pytest.approx(replay.max_deviation, abs=1e-12)
    assert sum(v[2] for v in kinds.values()) == pytest.approx(
        replay.max_angle_deviation_deg, abs=1e-9
    )


def test_motions_are_told_apart_by_what_the_plan_does_with_the_object() -> None:
    plan = SimpleNamespace(
        waypoints=[SimpleNamespace(active=a) for a in ([], [], ["a"], ["a", "b"], ["a", "b"])]
    )
    kinds = [
        motion_of(plan, k, moves) for k, moves in ((1, False), (2, False), (3, True), (4, True))
    ]
    assert kinds == ["untouched", "held still", "pushed, 1 contact", "pushed, 2 contacts"]


def support_loads(height: float, dist: float = 0.1) -> tuple[float, list[float]]:
    """The block's height at rest on the replay's table, then the table's vertical load on
    it after each of 100 equal steps of a centred push of `dist` [m] at 1 cm/s, the
    pusher's centre `height` above the table [m]."""
    xml = BLOCK.replace('pos="0 0 0.011"', f'pos="0 0 {height}"', 1)
    m0 = mujoco.MjModel.from_xml_string(xml)
    passive = [m0.joint(j).id for j in ("bx", "by", "byaw")]
    pairs = [PairGeoms((m0.geom("pusher").id,), (m0.geom("block").id,), True)]
    start = np.array([TOUCH, 0.0, 0.0, 0.0, 0.0])
    dyn = Dynamics(m0, mujoco.MjSpec.from_string(xml), passive, pairs, Physics(), start)
    dyn.rest_at(start)
    for _ in range(300):  # left at rest, it stays where it was placed
        dyn.drive(start, np.zeros(m0.nv))
        mujoco.mj_step(dyn.m, dyn.d)
    rest_height = float(dyn.object_pose()[0][2])
    feet = {g for g in range(dyn.m.ngeom) if dyn.m.geom(g).name.startswith("strat_foot")}
    force, loads = np.zeros(6), []
    q = start.copy()
    for _ in range(100):
        nxt = q + np.array([dist / 100, 0.0, 0.0, 0.0, 0.0])
        dyn.move(q, nxt, True)
        q = nxt
        load = 0.0
        for i in range(dyn.d.ncon):
            c = dyn.d.contact[i]
            if c.geom1 in feet or c.geom2 in feet:
                mujoco.mj_contactForce(dyn.m, dyn.d, i, force)
                load += float(force[0] * c.frame[2])  # the normal force's vertical part
        loads.append(abs(load))
    return rest_height, loads


@pytest.mark.parametrize("height", [0.011, 0.04])
def test_the_table_holds_the_block_steadily_as_it_slides(height: float) -> None:
    # at rest the block sits where the plan has it (0.025 m), and while it slides the
    # table bears its weight (0.5 kg x 9.81 m/s^2) without chattering: stiff support
    # contacts let the load swing to zero and back, which the pusher's friction then feels
    rest_height, loads = support_loads(height)
    assert rest_height == pytest.approx(0.025, abs=5e-6)
    weight = 0.5 * 9.81
    assert max(abs(w / weight - 1.0) for w in loads) < 0.1, (min(loads), max(loads))


def test_less_friction_under_the_block_is_still_a_straight_push(tmp_path: Path) -> None:
    replay = push(tmp_path, 0.0, 0.1, support_friction=0.15)
    assert replay.executes, replay


def test_a_centred_push_is_straight_under_other_contact_models(tmp_path: Path) -> None:
    # MuJoCo's soft friction without the no-slip pass: the same straight push
    creep = push(tmp_path, 0.0, 0.1, noslip=False)
    assert creep.executes, creep
    assert creep.physics["noslip"] is False
    # MuJoCo's default contact time constant (0.02 s): still straight, but the pusher sinks
    # into the block as far as the soft contact needs to bear the table's 1.5 N, so the
    # block ends millimetres short of the 1 mm tolerance
    soft = push(tmp_path, 0.0, 0.1, contact_time_constant=0.02)
    assert soft.physics["contact_time_constant"] == 0.02
    assert soft.angle_error_deg < 1.0 and abs(soft.final_position[1]) < 0.001
    assert 0.001 < soft.position_error < 0.01


def test_a_contact_stiffer_than_two_time_steps_is_refused() -> None:
    with pytest.raises(ValueError, match="contact_time_constant") as info:
        Physics.model_validate({"contact_time_constant": 0.001, "timestep": 0.001})
    assert "at least two time steps (0.002 s)" in str(info.value)


def test_a_stiff_servo_pushes_as_the_path_does(tmp_path: Path) -> None:
    replay = push(tmp_path, 0.0, 0.1, servoed(20000.0))
    assert replay.physics["drive"] == "servo"
    assert replay.executes, replay
    assert abs(replay.final_position[1]) < 0.001
    # it tracks the path within a millimetre, and the object never leaves the plan
    assert 0.0 < replay.max_robot_lag < 0.001, replay.max_robot_lag
    assert replay.first_off_waypoint is None and replay.robot_lag_first_off is None


def test_a_servo_too_weak_for_the_table_friction_leaves_the_block(tmp_path: Path) -> None:
    # sliding the 0.5 kg block takes 0.3 * 0.5 kg * 9.81 m/s^2 = 1.5 N; the servo has 0.5 N
    replay = push(tmp_path, 0.0, 0.1, servoed(20000.0, force=0.5))
    assert not replay.executes
    assert abs(replay.final_position[0]) < 0.002
    # the replay says why: the pusher stayed behind its path, by about the push (10 cm)
    assert replay.first_off_waypoint == 2
    assert replay.robot_lag_first_off == pytest.approx(0.1, abs=0.01)
    assert replay.max_robot_lag == replay.robot_lag_first_off and replay.robot_lag_waypoint == 2
    kinematic = push(tmp_path, 0.0, 0.1, servoed(20000.0, force=0.5), drive="kinematic")
    assert kinematic.executes  # set from the path, the pusher has no force limit
    assert kinematic.max_robot_lag < 1e-9  # and is where the path has it


# A box on a ball joint at its centre (a pivot, as the cube's), pushed on its -y face 4 cm
# from the pivot by a disc on x and y servos of 0.5 N: 0.02 N m at most about the pivot.
PIVOT = """
<mujoco>
  <worldbody>
    <body name="pusher" pos="0 0 0.1">
      <joint name="px" type="slide" axis="1 0 0"/>
      <joint name="py" type="slide" axis="0 1 0"/>
      <geom name="pusher" type="sphere" size="0.01" mass="1"/>
    </body>
    <body name="box" pos="0 0 0.1">
      <joint name="ball" type="ball"/>
      <geom name="box" type="box" size="0.05 0.025 0.025" mass="0.2"/>
    </body>
  </worldbody>
  <actuator>
    <position joint="px" kp="2000" forcelimited="true" forcerange="-0.5 0.5"/>
    <position joint="py" kp="2000" forcelimited="true" forcerange="-0.5 0.5"/>
  </actuator>
</mujoco>
"""
LEVER = 0.04  # the pusher's x: its lever arm about the pivot [m]


def pivot_turn(d: float) -> float:
    """The box's turn about z [rad] with the pusher, moved `d` along +y from touching the
    unturned -y face (0.5 mm gap), touching the turned face: the plan's kinematics."""
    y = -0.0355 + d
    return float(brentq(lambda t: LEVER * math.sin(t) - y * math.cos(t) - 0.0355, -0.5, 1.0))


def pivot_push(tmp_path: Path, physics: Physics) -> Replay:
    """Push the pivoted box 1 cm along +y (a 16 degree turn), the goal the plan's end."""

    def quat(t: float) -> list[float]:
        return [math.cos(t / 2), 0.0, 0.0, math.sin(t / 2)]

    waypoints = [wp([LEVER, -0.07, *quat(0.0)], [], "start")]
    waypoints += [
        wp([LEVER, -0.0355 + d, *quat(pivot_turn(d))], ["push"], "within" if d else "make")
        for d in np.linspace(0.0, 0.01, 6)
    ]
    goal = GoalRecord(
        ball=BallGoalRecord(
            joint="ball", qposadr=2, quat=quat(pivot_turn(0.01)), tol=math.radians(3.0)
        )
    )
    plan = make_plan(
        waypoints,
        [record(PIVOT, "push", "pusher", "box", support=True, cone_deg=80.0)],
        goal,
        passive_joints=["ball"],
        min_contacts=1,
    )
    path = tmp_path / "plan.json"
    save_plan(plan, path, PIVOT)
    return simulate_plan(plan, path.with_name("model.xml"), physics)


def test_the_support_friction_scale_scales_a_pivots_friction(tmp_path: Path) -> None:
    # the pivot's dry friction at 0.012 N m: the servos' 0.02 N m turn the box as planned;
    # at 2x (`--support-friction-scale 2`, `strat bench --perturb`) they cannot
    physics = Physics.model_validate({"settle": 0.2, "pivot_friction": 0.012})
    assert pivot_push(tmp_path, physics).executes
    assert pivot_push(tmp_path, scaled(physics, 0.5, 1.0)).executes
    stiff = pivot_push(tmp_path, scaled(physics, 2.0, 1.0))
    assert stiff.physics["pivot_friction"] == pytest.approx(0.024)
    assert stiff.support == "pivot" and not stiff.executes
    assert stiff.angle_error_deg > 12.0  # it barely turned from its start
    # the contact friction alone is what the other scale moves
    assert scaled(physics, 1.0, 0.5).pivot_friction == physics.pivot_friction
    assert scaled(physics, 1.0, 0.5).contact_friction == 0.5 * physics.contact_friction


def test_a_plan_without_an_object_is_refused(tmp_path: Path) -> None:
    plan = make_plan([wp([0.0, 0.0, 0.0, 0.0, 0.0], [], "start")], [], GoalRecord())
    path = tmp_path / "plan.json"
    save_plan(plan, path, BLOCK)
    with pytest.raises(StratError, match="no passive joints"):
        simulate_plan(plan, path.with_name("model.xml"), Physics())


@needs_menagerie
def test_a_tblock_seed_planned_and_simulated_end_to_end(tmp_path: Path) -> None:
    from stratcli.solve import plan_task

    out = tmp_path / "p.json"
    outcome = plan_task(TASKS / "tblock.yaml", seed=0, out=out)
    assert outcome.result.solved
    replay = simulate_file(out)
    assert replay.support == "table"
    assert math.isfinite(replay.position_error) and math.isfinite(replay.angle_error_deg)
    assert replay.pos_tol == pytest.approx(0.02) and replay.angle_tol_deg == pytest.approx(10)
    assert 0 <= replay.worst_waypoint < len(outcome.plan.waypoints)
