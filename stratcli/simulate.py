"""A plan replayed under MuJoCo's contact dynamics: where physics, not the planner, takes
the object.

The planner's conditions are kinematic. Here the robot is driven along the plan's path and
the object is left to MuJoCo: it moves only as the contact forces, its support's friction
and its inertia make it. The physical model is stated in docs/physics.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

import mujoco
import numpy as np

from stratcli.dynamics import Dynamics, PairGeoms
from stratcli.errors import PlanError, StratError
from stratcli.plan import PairRecord, Plan, load_plan, plan_model_path
from stratcli.task import Physics, load_task
from stratcli.turn_growth import turn_growth

__all__ = [
    "Replay",
    "Traced",
    "motion_of",
    "physics_of",
    "scaled",
    "simulate_plan",
    "simulate_file",
    "trace_file",
]


@dataclass(frozen=True)
class Replay:
    """What physics made of a plan.

    Attributes:
        executes: The object ends within the goal's tolerances.
        position_error: Distance of the object's frame from its goal pose at the end [m].
        angle_error_deg: Rotation between the object's frame and its goal pose at the end.
        pos_tol: The goal's position tolerance [m]; None when the goal sets no position.
        angle_tol_deg: The goal's angle tolerance; None when it sets no orientation.
        max_deviation: The largest distance of the object's frame from where the plan puts
            it, over the waypoints [m].
        max_angle_deviation_deg: The largest rotation away from the plan's, likewise.
        worst_waypoint: The waypoint of the largest deviation (position, then angle).
        first_off_waypoint: The first waypoint where the object is over 1 cm or 5 degrees
            from the plan; None when it never is.
        duration: Simulated time [s].
        support: How the object is held: "table" (a free body on a plane) or "pivot".
        physics: The settings used (after any scaling).
        final_position: The object frame's world position at the end [m].
        final_quat: Its world orientation at the end (w, x, y, z).
        unstable_at: The waypoint where MuJoCo's integration blew up (the robot, driven
            regardless, pressed into an object physics had left elsewhere), after which
            the replay stops and does not execute; None when it ran to the end.
        servoed: How many robot joints tracked the path through the model's position
            servos (`physics.drive: servo`); the others were set from the path.
        turn_growth: For an object on a table, G of `stratcli.turn_growth`: open loop,
            the plan's one-point pushes can grow an error in the object's turn e^G
            times; None for an object on a pivot.
        max_robot_lag: The largest distance of a robot body from where the plan puts
            it, over the waypoints [m]: the servos' tracking error (0 where the robot is
            set from the path).
        robot_lag_waypoint: The waypoint of `max_robot_lag`.
        robot_lag_first_off: The robot's distance from its path at `first_off_waypoint`
            [m]: small there, the object left a robot that followed the plan; None when
            the object never left it.
        off_by_motion: Where the object left the plan, by the kind of step the plan took
            (`motion_of`: "pushed, k contacts", "held still" or "untouched"): per kind, the
            steps and how much they changed the object's distance [m] and angle [deg]
            from the plan's pose, summed; over every kind the sums are the deviation at
            the last waypoint.
    """

    executes: bool
    position_error: float
    angle_error_deg: float
    pos_tol: float | None
    angle_tol_deg: float | None
    max_deviation: float
    max_angle_deviation_deg: float
    worst_waypoint: int
    first_off_waypoint: int | None
    duration: float
    support: str
    physics: dict[str, float | str | bool] = field(default_factory=dict)
    final_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    final_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    unstable_at: int | None = None
    servoed: int = 0
    turn_growth: float | None = None
    max_robot_lag: float = 0.0
    robot_lag_waypoint: int = 0
    robot_lag_first_off: float | None = None
    off_by_motion: dict[str, tuple[int, float, float]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready mapping of every field."""
        return {
            "executes": self.executes,
            "position_error": self.position_error,
            "angle_error_deg": self.angle_error_deg,
            "pos_tol": self.pos_tol,
            "angle_tol_deg": self.angle_tol_deg,
            "max_deviation": self.max_deviation,
            "max_angle_deviation_deg": self.max_angle_deviation_deg,
            "worst_waypoint": self.worst_waypoint,
            "first_off_waypoint": self.first_off_waypoint,
            "duration": self.duration,
            "support": self.support,
            "physics": dict(self.physics),
            "final_position": list(self.final_position),
            "final_quat": list(self.final_quat),
            "unstable_at": self.unstable_at,
            "servoed": self.servoed,
            "turn_growth": self.turn_growth,
            "max_robot_lag": self.max_robot_lag,
            "robot_lag_waypoint": self.robot_lag_waypoint,
            "robot_lag_first_off": self.robot_lag_first_off,
            "off_by_motion": {
                kind: {"steps": n, "position": dp, "angle_deg": da}
                for kind, (n, dp, da) in self.off_by_motion.items()
            },
        }


@dataclass(frozen=True)
class Traced:
    """A replay with the states it passed through, for drawing it beside its plan.

    Attributes:
        replay: What physics made of the plan.
        dynamics: The dynamic model it ran in (`trace` is in its layout).
        trace: The sim's qpos at each waypoint the replay reached (the last one settled);
            shorter than the plan where the replay became unstable.
    """

    replay: Replay
    dynamics: Dynamics
    trace: list[np.ndarray]


def physics_of(plan: Plan, plan_path: Path) -> Physics:
    """The `physics:` section of the plan's task file; the defaults where it has none.

    Raises:
        PlanError: The plan's task file is not where the plan says.
        StratError: The task file does not read.
    """
    task_path = plan_path.parent / PurePosixPath(plan.task)
    if not task_path.is_file():
        # a replay under physics the task did not state would judge the wrong robot
        raise PlanError(
            f"{plan_path}: the plan's task file {task_path} (key `task`, relative to the "
            "plan's folder) does not exist, so its physics: section cannot be read. Replay "
            "the plan where it was written, or beside its task file."
        )
    return load_task(task_path).physics


def simulate_file(
    path: str | Path,
    *,
    support_scale: float = 1.0,
    contact_scale: float = 1.0,
    physics: Mapping[str, float | bool] | None = None,
) -> Replay:
    """Replay the plan file at `path` with its task's physics, frictions scaled as given
    and the `physics` keys (of the task's `physics:` section) set as given.

    Raises:
        PlanError: The plan or its model cannot be read.
        StratError: The task's physics does not read, or the plan moves no object.
    """
    plan, model_path, ph = _read(Path(path), support_scale, contact_scale, physics)
    return simulate_plan(plan, model_path, ph)


def trace_file(
    path: str | Path, *, support_scale: float = 1.0, contact_scale: float = 1.0
) -> Traced:
    """`simulate_file`, keeping the sim's state at every waypoint.

    Raises:
        PlanError: The plan or its model cannot be read.
        StratError: The task's physics does not read, or the plan moves no object.
    """
    plan, model_path, physics = _read(Path(path), support_scale, contact_scale)
    runner = _Replay(plan, model_path, physics)
    trace: list[np.ndarray] = []
    replay = runner.run(trace)
    return Traced(replay, runner.dyn, trace)


def _read(
    plan_path: Path,
    support_scale: float,
    contact_scale: float,
    keys: Mapping[str, float | bool] | None = None,
) -> tuple[Plan, Path, Physics]:
    plan = load_plan(plan_path)
    model_path = plan_model_path(plan, plan_path)
    if not model_path.is_file():
        raise PlanError(f"The model file {model_path} of plan {plan_path} does not exist.")
    physics = physics_of(plan, plan_path)
    if keys:
        # validated as the task's own section would be
        physics = Physics.model_validate({**physics.model_dump(), **keys})
    return plan, model_path, scaled(physics, support_scale, contact_scale)


def scaled(physics: Physics, support_scale: float, contact_scale: float) -> Physics:
    """`physics` with the support's friction times `support_scale` (the table's under a
    planar object and the pivot's dry friction under one on a pivot, so that a perturbed
    replay of the cube perturbs what holds it) and the robot-object friction times
    `contact_scale`."""
    return physics.model_copy(
        update={
            "support_friction": physics.support_friction * support_scale,
            "pivot_friction": physics.pivot_friction * support_scale,
            "contact_friction": physics.contact_friction * contact_scale,
        }
    )


def simulate_plan(plan: Plan, model_path: Path, physics: Physics) -> Replay:
    """Drive the robot along the plan and let MuJoCo move the object.

    Args:
        plan: The plan.
        model_path: Its scene file (MJCF).
        physics: The physical model.

    Returns:
        Where the object ended against the goal, and how far it strayed from the plan.

    Raises:
        StratError: The plan moves no object, or its object's joints are of a kind the
            replay does not model.
    """
    return _Replay(plan, model_path, physics).run()


# --- internals ------------------------------------------------------------------------------


def motion_of(plan: Plan, k: int, moves: bool) -> str:
    """The kind of the plan's step into waypoint k: "pushed, n contacts" where it moves
    the object (n: the contacts held at both its ends), "held still" where it keeps the
    object still while touching it (makes, breaks, slides), else "untouched"."""
    a, b = plan.waypoints[k - 1].active, plan.waypoints[k].active
    if moves:
        n = len(set(a) & set(b))
        return f"pushed, {n} contact{'' if n == 1 else 's'}"
    return "held still" if a or b else "untouched"


def _moved(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> bool:
    """Whether two of the plan's object poses (position, quaternion) differ."""
    return float(np.linalg.norm(b[0] - a[0])) > 1e-9 or _quat_angle_deg(a[1], b[1]) > 1e-6


def _quat_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = min(1.0, abs(float(a @ b)) / (float(np.linalg.norm(a)) * float(np.linalg.norm(b))))
    return math.degrees(2.0 * math.acos(c))


class _Replay:
    """Runs a plan through its task's dynamic model (`Dynamics`)."""

    def __init__(self, plan: Plan, model_path: Path, physics: Physics) -> None:
        self.plan = plan
        self.physics = physics
        m0 = mujoco.MjModel.from_xml_path(str(model_path))
        if not plan.passive_joints:
            raise StratError(
                f"plan of task '{plan.task_name}' has no passive joints: no object for "
                "physics to move, so there is nothing to simulate"
            )
        pairs = [self._pair_geoms(m0, rec) for rec in plan.pairs]
        self.dyn = Dynamics(
            m0,
            mujoco.MjSpec.from_file(str(model_path)),
            [m0.joint(n).id for n in plan.passive_joints],
            pairs,
            physics,
            np.array(plan.waypoints[0].qpos),
        )
        self.support = self.dyn.support

    @staticmethod
    def _pair_geoms(m0: mujoco.MjModel, rec: PairRecord) -> PairGeoms:
        def ids(names: list[str], gids: list[int]) -> tuple[int, ...]:
            return tuple(m0.geom(n).id if n else g for n, g in zip(names, gids, strict=True))

        return PairGeoms(
            ids(rec.geoms1, rec.geom_ids1), ids(rec.geoms2, rec.geom_ids2), rec.contact
        )

    def run(self, trace: list[np.ndarray] | None = None) -> Replay:
        """The replay; the sim's qpos at each waypoint reached is appended to `trace`."""
        dyn = self.dyn
        m, d, m0 = dyn.m, dyn.d, dyn.m0
        wps = [np.array(w.qpos, dtype=float) for w in self.plan.waypoints]
        dyn.rest_at(wps[0])
        if trace is not None:
            trace.append(d.qpos.copy())
        dt = self.physics.timestep
        t = 0.0
        worst = (0.0, 0.0, 0)
        first_off: int | None = None
        lag, lag_at, lag_first_off = 0.0, 0, None
        unstable: int | None = None
        by_motion: dict[str, tuple[int, float, float]] = {}
        planned = dyn.pose0(wps[0])  # where the plan has the object at the last waypoint
        before = self._off(planned)
        for k in range(1, len(wps)):
            q0, q1 = wps[k - 1], wps[k]
            touching = bool(self.plan.waypoints[k - 1].active or self.plan.waypoints[k].active)
            steps = dyn.move(q0, q1, touching)
            if steps is None:  # MuJoCo has reset the state: nothing after counts
                unstable = k
                break
            t += steps * dt
            if trace is not None:
                trace.append(d.qpos.copy())
            want = dyn.pose0(q1)
            off, turn = self._off(want)
            kind = motion_of(self.plan, k, _moved(planned, want))
            planned = want
            n, dp, da = by_motion.get(kind, (0, 0.0, 0.0))
            by_motion[kind] = (n + 1, dp + off - before[0], da + turn - before[1])
            before = (off, turn)
            if (off, turn) > worst[:2]:
                worst = (off, turn, k)
            here = dyn.robot_lag(q1)
            if here > lag:
                lag, lag_at = here, k
            if first_off is None and (off > 0.01 or turn > 5.0):
                first_off, lag_first_off = k, here
        for _ in range(math.ceil(self.physics.settle / dt) if unstable is None else 0):
            dyn.drive(wps[-1], np.zeros(m0.nv))
            mujoco.mj_step(m, d)
        t += self.physics.settle
        if trace is not None and unstable is None:
            trace[-1] = d.qpos.copy()  # where the object came to rest
        pos, quat = dyn.object_pose()
        goal_pos, goal_quat, pos_tol, ang_tol = self._goal(wps[-1])
        position_error = float(np.linalg.norm((pos - goal_pos)[: 2 if pos_tol else 3]))
        angle_error = _quat_angle_deg(quat, goal_quat)
        ok = (
            unstable is None
            and (pos_tol is None or position_error <= pos_tol)
            and (ang_tol is None or angle_error <= ang_tol)
        )
        ph = self.physics
        return Replay(
            executes=bool(ok),
            position_error=position_error,
            angle_error_deg=angle_error,
            pos_tol=pos_tol,
            angle_tol_deg=ang_tol,
            max_deviation=worst[0],
            max_angle_deviation_deg=worst[1],
            worst_waypoint=worst[2],
            first_off_waypoint=first_off,
            duration=t,
            support=self.support,
            physics={
                k: v if isinstance(v, str | bool) else float(v) for k, v in ph.model_dump().items()
            },
            final_position=(float(pos[0]), float(pos[1]), float(pos[2])),
            final_quat=(float(quat[0]), float(quat[1]), float(quat[2]), float(quat[3])),
            unstable_at=unstable,
            servoed=len(dyn.servos),
            turn_growth=self._turn_growth(),
            max_robot_lag=lag,
            robot_lag_waypoint=lag_at,
            robot_lag_first_off=lag_first_off,
            off_by_motion=by_motion,
        )

    def _off(self, want: tuple[np.ndarray, np.ndarray]) -> tuple[float, float]:
        """The sim's object now against the plan's pose `want` (`Dynamics.pose0`):
        distance [m], angle [deg]."""
        pos, quat = self.dyn.object_pose()
        return float(np.linalg.norm(pos - want[0])), _quat_angle_deg(quat, want[1])

    def _turn_growth(self) -> float | None:
        """G of the plan's one-point pushes (`stratcli.turn_growth`), for a table's object."""
        if self.support != "table":
            return None
        m0 = self.dyn.m0
        pairs = {r.name: self._pair_geoms(m0, r) for r in self.plan.pairs if r.contact}
        return turn_growth(self.plan, self.dyn, pairs)

    def _goal(self, last: np.ndarray) -> tuple[np.ndarray, np.ndarray, float | None, float | None]:
        """The object's goal pose (the last waypoint with the goal's targets set) and the
        goal's position and angle tolerances [m, deg] (None where it sets none)."""
        goal = self.plan.goal
        q = last.copy()
        pos_tol: float | None = None
        ang_tol: float | None = None
        if goal.se2 is not None:
            s = goal.se2
            q[s.qposadr[0]], q[s.qposadr[1]], q[s.qposadr[2]] = s.x, s.y, s.yaw
            pos_tol, ang_tol = s.pos_tol, min(180.0, math.degrees(s.yaw_tol))
        if goal.ball is not None:
            b = goal.ball
            q[b.qposadr : b.qposadr + 4] = b.quat
            ang_tol = math.degrees(b.tol)
        for jg in goal.joints:
            q[jg.qposadr] = jg.value
        if pos_tol is None and ang_tol is None:
            raise StratError("the plan's goal sets no pose of its object to simulate against")
        pos, quat = self.dyn.pose0(q)
        return pos, quat, pos_tol, ang_tol
