"""A plan replayed under MuJoCo's contact dynamics: where physics, not the planner, takes
the object.

The planner's conditions are kinematic. Here the robot is driven along the plan's path and
the object is left to MuJoCo: it moves only as the contact forces, its support's friction
and its inertia make it. The physical model is stated in docs/physics.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

import mujoco
import numpy as np

from stratcli.errors import PlanError, StratError
from stratcli.plan import PairRecord, Plan, load_plan, plan_model_path
from stratcli.support import INSET, lowest_point, underside_points
from stratcli.task import Physics, load_task

__all__ = ["Replay", "physics_of", "simulate_plan", "simulate_file"]

_SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)
_HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)
_BALL = int(mujoco.mjtJoint.mjJNT_BALL)
_FREE = int(mujoco.mjtJoint.mjJNT_FREE)
_QPOS_SIZE = {_SLIDE: 1, _HINGE: 1, _BALL: 4, _FREE: 7}
_DOF_SIZE = {_SLIDE: 1, _HINGE: 1, _BALL: 3, _FREE: 6}
_SOLREF = (0.004, 1.0)  # stiff contacts: a time constant of four steps, critically damped
_GRAVITY = 9.81  # [m/s^2]
_FOOT = INSET  # radius of the spheres the object rests on [m]: inside the box's edges
_NOSLIP = 20  # no-slip iterations per step
_ARMATURE = 100.0  # of every robot joint [kg m^2 or kg]: it is driven, not pushed back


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
    physics: dict[str, float] = field(default_factory=dict)
    final_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    final_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    unstable_at: int | None = None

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
        }


def physics_of(plan: Plan, plan_path: Path) -> Physics:
    """The `physics:` section of the plan's task file; the defaults where it has none.

    Raises:
        StratError: The task file does not read.
    """
    task_path = plan_path.parent / PurePosixPath(plan.task)
    if not task_path.is_file():
        return Physics.model_validate({})
    return load_task(task_path).physics


def simulate_file(
    path: str | Path, *, support_scale: float = 1.0, contact_scale: float = 1.0
) -> Replay:
    """Replay the plan file at `path` with its task's physics, frictions scaled as given.

    Raises:
        PlanError: The plan or its model cannot be read.
        StratError: The task's physics does not read, or the plan moves no object.
    """
    plan_path = Path(path)
    plan = load_plan(plan_path)
    model_path = plan_model_path(plan, plan_path)
    if not model_path.is_file():
        raise PlanError(f"The model file {model_path} of plan {plan_path} does not exist.")
    physics = physics_of(plan, plan_path)
    physics = physics.model_copy(
        update={
            "support_friction": physics.support_friction * support_scale,
            "contact_friction": physics.contact_friction * contact_scale,
        }
    )
    return simulate_plan(plan, model_path, physics)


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


def _quat_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = min(1.0, abs(float(a @ b)) / (float(np.linalg.norm(a)) * float(np.linalg.norm(b))))
    return math.degrees(2.0 * math.acos(c))


class _Replay:
    """Builds the dynamic model once and runs the plan through it."""

    def __init__(self, plan: Plan, model_path: Path, physics: Physics) -> None:
        self.plan = plan
        self.physics = physics
        self.m0 = mujoco.MjModel.from_xml_path(str(model_path))
        self.d0 = mujoco.MjData(self.m0)
        m0 = self.m0
        if not plan.passive_joints:
            raise StratError(
                f"plan of task '{plan.task_name}' has no passive joints: no object for "
                "physics to move, so there is nothing to simulate"
            )
        self.passive = [m0.joint(n).id for n in plan.passive_joints]
        bodies = {int(m0.jnt_bodyid[j]) for j in self.passive}
        if len(bodies) != 1:
            raise StratError("the replay models one object: its passive joints on one body")
        self.body = bodies.pop()
        kinds = sorted(int(m0.jnt_type[j]) for j in self.passive)
        axes = [tuple(np.round(m0.jnt_axis[j], 9)) for j in self.passive]
        planar = kinds == sorted([_SLIDE, _SLIDE, _HINGE]) and {
            (1.0, 0.0, 0.0),
            (0.0, 1.0, 0.0),
            (0.0, 0.0, 1.0),
        } == set(axes)
        self.support = "table" if planar else "pivot"
        if not planar and any(k in (_SLIDE, _FREE) for k in kinds):
            raise StratError(
                "the replay models a planar object (slides along x and y, a hinge about z) "
                "or one on a pivot (hinges or a ball joint); this object's joints are neither"
            )
        self.object_geoms = [g for g in range(m0.ngeom) if int(m0.geom_bodyid[g]) == self.body]
        self.robot_geoms = [g for g in range(m0.ngeom) if int(m0.geom_bodyid[g]) != self.body]
        self._place0(np.array(plan.waypoints[0].qpos))
        self.m = self._build(model_path)
        self.d = mujoco.MjData(self.m)
        # robot joints: every joint of the plan's model but the object's, by name
        self.robot: list[tuple[int, int, int, int, int]] = []  # qpos0, qpos, dof0, dof, size
        for j in range(m0.njnt):
            if j in self.passive:
                continue
            name = m0.joint(j).name
            js = self.m.joint(name).id
            kind = int(m0.jnt_type[j])
            self.robot.append(
                (
                    int(m0.jnt_qposadr[j]),
                    int(self.m.jnt_qposadr[js]),
                    int(m0.jnt_dofadr[j]),
                    int(self.m.jnt_dofadr[js]),
                    kind,
                )
            )

    # --- the dynamic model ----------------------------------------------------------------

    def _place0(self, qpos: np.ndarray) -> None:
        self.d0.qpos[:] = qpos
        mujoco.mj_kinematics(self.m0, self.d0)

    def _pose0(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The object body's world position and quaternion where the plan's qpos puts it."""
        self._place0(qpos)
        return self.d0.xpos[self.body].copy(), self.d0.xquat[self.body].copy()

    def _build(self, model_path: Path) -> mujoco.MjModel:
        m0, ph = self.m0, self.physics
        spec = mujoco.MjSpec.from_file(str(model_path))
        names = []
        for i, g in enumerate(spec.geoms):
            if not g.name:
                g.name = f"strat_geom_{i}"
            names.append(g.name)
            g.contype = 0  # only the pairs below collide
            g.conaffinity = 0
        body = spec.body(m0.body(self.body).name)
        support_geom = None
        feet: list[np.ndarray] = []
        if self.support == "table":
            for j in self.passive:
                spec.delete(spec.joint(m0.joint(j).name))
            body.add_freejoint(name="strat_object")
            spec.option.gravity = [0.0, 0.0, -_GRAVITY]
            low = lowest_point(m0, self.d0, self.object_geoms)
            support_geom = "strat_support"
            spec.worldbody.add_geom(
                name=support_geom,
                type=mujoco.mjtGeom.mjGEOM_PLANE,
                size=[0.0, 0.0, 1.0],
                pos=[0.0, 0.0, low],
                contype=0,
                conaffinity=0,
            )
            feet = self._feet(low)
            for k, local in enumerate(feet):
                body.add_geom(
                    name=f"strat_foot_{k}",
                    type=mujoco.mjtGeom.mjGEOM_SPHERE,
                    size=[_FOOT, 0.0, 0.0],
                    pos=list(local),
                    mass=0.0,
                    contype=0,
                    conaffinity=0,
                    group=5,
                )
        else:
            spec.option.gravity = [0.0, 0.0, 0.0]  # the pivot carries the weight
            for j in self.passive:
                joint = spec.joint(m0.joint(j).name)
                joint.frictionloss = ph.pivot_friction
                joint.damping = np.full(3, ph.pivot_damping)  # a ball's three dofs alike
        passive_names = {m0.joint(j).name for j in self.passive} | {"strat_object"}
        for joint in spec.joints:
            if joint.name not in passive_names:
                # a heavy robot: contact impulses move the object, not the driven joints
                joint.armature = _ARMATURE
        spec.option.timestep = ph.timestep
        # elliptic cones give the table's isotropic friction (a pyramid's four edges turned an
        # off-centre push 2-5 times too fast); on a pivot, elliptic cones with the no-slip
        # pass blew up under squeezing fingertips where pyramidal ones did not
        cone = "ELLIPTIC" if self.support == "table" else "PYRAMIDAL"
        spec.option.cone = getattr(mujoco.mjtCone, f"mjCONE_{cone}")
        # MuJoCo's soft friction creeps at low slip speeds (a quasi-static push would
        # depend on its speed); the no-slip pass makes sticking and sliding Coulomb's
        spec.option.noslip_iterations = _NOSLIP

        def pair(a: str, b: str, mu: float) -> None:
            spec.add_pair(
                geomname1=a,
                geomname2=b,
                condim=3,
                friction=[mu, mu, 0.0, 0.0, 0.0],
                solref=list(_SOLREF),
            )

        for rec in self.plan.pairs:
            ids1, ids2 = self._pair_geoms(rec)
            side1 = {int(m0.geom_bodyid[g]) for g in ids1}
            side2 = {int(m0.geom_bodyid[g]) for g in ids2}
            if self.body in side2:
                robot, obj = ids1, ids2
            elif self.body in side1:
                robot, obj = ids2, ids1
            else:
                continue  # neither side is the object: the robot's own pairs
            mu = ph.contact_friction if rec.contact else ph.support_friction
            for a in robot:
                for b in obj:
                    pair(names[a], names[b], mu)
        if support_geom is not None:
            for k in range(len(feet)):
                pair(support_geom, f"strat_foot_{k}", ph.support_friction)
        return spec.compile()

    def _feet(self, low: float) -> list[np.ndarray]:
        """Where the object rests on the table, in its body frame: the points of its
        underside (`support.underside_points`), each a small sphere whose bottom is at the
        table. A box resting on a plane in MuJoCo touches it at whichever corners sink
        deepest and rocks between them; a grid bears the weight evenly, the uniform
        pressure the planner's limit surface assumes."""
        d0 = self.d0
        R, x = d0.xmat[self.body].reshape(3, 3), d0.xpos[self.body]
        points = underside_points(self.m0, d0, self.object_geoms, low)
        return [R.T @ (p + np.array([0.0, 0.0, _FOOT]) - x) for p in points]

    def _pair_geoms(self, rec: PairRecord) -> tuple[list[int], list[int]]:
        def ids(names: list[str], gids: list[int]) -> list[int]:
            return [self.m0.geom(n).id if n else g for n, g in zip(names, gids, strict=True)]

        return ids(rec.geoms1, rec.geom_ids1), ids(rec.geoms2, rec.geom_ids2)

    # --- the run ------------------------------------------------------------------------

    def _set_object(self, qpos: np.ndarray) -> None:
        """Put the sim's object where the plan's qpos puts it, at rest."""
        m, d = self.m, self.d
        if self.support == "table":
            pos, quat = self._pose0(qpos)
            adr = int(m.jnt_qposadr[m.joint("strat_object").id])
            d.qpos[adr : adr + 3] = pos
            d.qpos[adr + 3 : adr + 7] = quat
        else:
            for j in self.passive:
                name = self.m0.joint(j).name
                a0, a = int(self.m0.jnt_qposadr[j]), int(m.jnt_qposadr[m.joint(name).id])
                size = _QPOS_SIZE[int(self.m0.jnt_type[j])]
                d.qpos[a : a + size] = qpos[a0 : a0 + size]
        d.qvel[:] = 0.0

    def _drive(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        d = self.d
        for a0, a, v0, v, kind in self.robot:
            d.qpos[a : a + _QPOS_SIZE[kind]] = qpos[a0 : a0 + _QPOS_SIZE[kind]]
            d.qvel[v : v + _DOF_SIZE[kind]] = qvel[v0 : v0 + _DOF_SIZE[kind]]

    def _object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self.d.xpos[self.body].copy(), self.d.xquat[self.body].copy()

    def _segment_time(self, q0: np.ndarray, q1: np.ndarray, touching: bool) -> float:
        """How long the robot takes from q0 to q1: its fastest-moving geom centre at the
        physics' speed, slow while it touches the object (a quasi-static push), fast
        where it does not (at least one step)."""
        d0, robot_geoms = self.d0, self.robot_geoms
        self._place0(q0)
        a = d0.geom_xpos[robot_geoms].copy()
        self._place0(q1)
        b = d0.geom_xpos[robot_geoms]
        far = float(np.max(np.linalg.norm(b - a, axis=1))) if robot_geoms else 0.0
        speed = self.physics.speed if touching else self.physics.free_speed
        return max(far / speed, self.physics.timestep)

    def run(self) -> Replay:
        m, d, m0 = self.m, self.d, self.m0
        wps = [np.array(w.qpos, dtype=float) for w in self.plan.waypoints]
        mujoco.mj_resetData(m, d)
        self._drive(wps[0], np.zeros(m0.nv))
        self._set_object(wps[0])
        mujoco.mj_forward(m, d)
        dt = self.physics.timestep
        t = 0.0
        worst = (0.0, 0.0, 0)
        first_off: int | None = None
        dq = np.zeros(m0.nv)
        q = np.zeros(m0.nq)
        bad = mujoco.mjtWarning.mjWARN_BADQACC
        unstable: int | None = None
        for k in range(1, len(wps)):
            q0, q1 = wps[k - 1], wps[k]
            mujoco.mj_differentiatePos(m0, dq, 1.0, q0, q1)
            touching = bool(self.plan.waypoints[k - 1].active or self.plan.waypoints[k].active)
            span = self._segment_time(q0, q1, touching)
            steps = max(1, math.ceil(span / dt))
            vel = dq / (steps * dt)
            for s in range(1, steps + 1):
                q[:] = q0
                mujoco.mj_integratePos(m0, q, dq, s / steps)
                self._drive(q, vel)
                mujoco.mj_step(m, d)
                if d.warning[bad].number:  # MuJoCo has reset the state: nothing after counts
                    unstable = k
                    break
            if unstable is not None:
                break
            t += steps * dt
            pos, quat = self._object_pose()
            want_pos, want_quat = self._pose0(q1)
            off = float(np.linalg.norm(pos - want_pos))
            turn = _quat_angle_deg(quat, want_quat)
            if (off, turn) > worst[:2]:
                worst = (off, turn, k)
            if first_off is None and (off > 0.01 or turn > 5.0):
                first_off = k
        for _ in range(math.ceil(self.physics.settle / dt) if unstable is None else 0):
            self._drive(wps[-1], np.zeros(m0.nv))
            mujoco.mj_step(m, d)
        t += self.physics.settle
        pos, quat = self._object_pose()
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
            physics={k: float(v) for k, v in ph.model_dump().items()},
            final_position=(float(pos[0]), float(pos[1]), float(pos[2])),
            final_quat=(float(quat[0]), float(quat[1]), float(quat[2]), float(quat[3])),
            unstable_at=unstable,
        )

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
        pos, quat = self._pose0(q)
        return pos, quat, pos_tol, ang_tol
