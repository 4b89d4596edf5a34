"""The task's model made dynamic: the object left to MuJoCo's contact dynamics.

The robot is kinematic (driven along a path, heavy so that contact impulses do not move
it); the object is a free body resting on a plane at its lowest point on a grid of small
feet (a planar object), or keeps its pivot joints with their resistance (the cube). Only
the pairs between robot and object, and the feet and the plane, collide. The physical
model is stated in docs/physics.md; `strat simulate` replays whole plans in it and the
planner's `mechanics: simulated` steps its pushes in it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from stratcli.errors import StratError
from stratcli.support import INSET, lowest_point, underside_points
from stratcli.task import Physics

__all__ = ["PairGeoms", "Dynamics"]

_SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)
_HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)
_BALL = int(mujoco.mjtJoint.mjJNT_BALL)
_FREE = int(mujoco.mjtJoint.mjJNT_FREE)
QPOS_SIZE = {_SLIDE: 1, _HINGE: 1, _BALL: 4, _FREE: 7}
DOF_SIZE = {_SLIDE: 1, _HINGE: 1, _BALL: 3, _FREE: 6}
# the table under a planar object: soft enough that a sliding block does not hop on it,
# as it does at the stiff contacts' 4 ms
_SUPPORT_SOLREF = (0.04, 1.0)
_SETTLE_STEPS = 400  # steps the object settles alone on that table to find its sink
_GRAVITY = 9.81  # [m/s^2]
_FOOT = INSET  # radius of the spheres the object rests on [m]: inside the box's edges
_NOSLIP = 20  # no-slip iterations per step
_ARMATURE = 100.0  # of every robot joint [kg m^2 or kg]: it is driven, not pushed back


@dataclass(frozen=True)
class PairGeoms:
    """A task pair as the dynamics needs it: its geoms on each side, and whether it is a
    contact pair (robot friction) or one that must stay apart (support friction)."""

    geoms1: tuple[int, ...]
    geoms2: tuple[int, ...]
    contact: bool


class Dynamics:
    """The dynamic model of a task's scene, built once, with one MjData.

    Args:
        m0: the planning model (the task's compiled scene).
        spec: a fresh MjSpec of the same scene (it is edited into the dynamic model).
        passive: joint ids of the object's joints in m0.
        pairs: the task's pairs.
        physics: the physical settings.
        q0: a configuration of m0 (where the object's lowest point is taken).

    Raises:
        StratError: no object, or its joints are neither planar nor a pivot.
    """

    def __init__(
        self,
        m0: mujoco.MjModel,
        spec: mujoco.MjSpec,
        passive: Sequence[int],
        pairs: Sequence[PairGeoms],
        physics: Physics,
        q0: np.ndarray,
    ) -> None:
        self.m0 = m0
        self.d0 = mujoco.MjData(m0)
        self.physics = physics
        if not passive:
            raise StratError("no passive joints: no object for physics to move")
        self.passive = list(passive)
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
        self.place0(np.asarray(q0, dtype=float))
        self.m = self._build(spec, pairs)
        if self.support == "table":
            self.m = self._level_support(spec, self.m)
        self.d = mujoco.MjData(self.m)
        # the robot's bodies (every named body that moves and is not on the object), in
        # both models; a body welded to the world (a table, an obstacle) never lags
        on_object = [False] * m0.nbody
        for b in range(1, m0.nbody):
            on_object[b] = b == self.body or on_object[int(m0.body_parentid[b])]
        named = [
            b
            for b in range(1, m0.nbody)
            if not on_object[b] and int(m0.body_weldid[b]) != 0 and m0.body(b).name
        ]
        self.robot_bodies0 = np.array(named, dtype=np.intp)
        self.robot_bodies = np.array(
            [self.m.body(m0.body(b).name).id for b in named], dtype=np.intp
        )
        # the servoed joints: (planning qpos address, actuator id in the sim, ctrl range)
        self.servos: list[tuple[int, int, float, float]] = []
        if physics.drive == "servo":
            for joint, a in self._servo_joints(m0).items():
                lo, hi = self.m.actuator_ctrlrange[a]
                if not self.m.actuator_ctrllimited[a]:
                    lo, hi = -np.inf, np.inf
                self.servos.append((int(m0.jnt_qposadr[m0.joint(joint).id]), a, lo, hi))
        # robot joints set each step: every joint of the planning model but the object's
        # and the servoed ones, by name
        self.robot: list[tuple[int, int, int, int, int]] = []  # qpos0, qpos, dof0, dof, size
        self.all_robot: list[tuple[int, int, int, int, int]] = []  # and the servoed ones
        servoed = {a for a, _i, _lo, _hi in self.servos}
        for j in range(m0.njnt):
            if j in self.passive:
                continue
            name = m0.joint(j).name
            js = self.m.joint(name).id
            kind = int(m0.jnt_type[j])
            row = (
                int(m0.jnt_qposadr[j]),
                int(self.m.jnt_qposadr[js]),
                int(m0.jnt_dofadr[j]),
                int(self.m.jnt_dofadr[js]),
                kind,
            )
            self.all_robot.append(row)
            if row[0] not in servoed:
                self.robot.append(row)

    # --- the dynamic model ----------------------------------------------------------------

    def place0(self, qpos: np.ndarray) -> None:
        """Place the planning model at qpos (its own data)."""
        self.d0.qpos[:] = qpos
        mujoco.mj_kinematics(self.m0, self.d0)

    def pose0(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The object body's world position and quaternion where the plan's qpos puts it."""
        self.place0(qpos)
        return self.d0.xpos[self.body].copy(), self.d0.xquat[self.body].copy()

    def _build(self, spec: mujoco.MjSpec, pairs: Sequence[PairGeoms]) -> mujoco.MjModel:
        m0, ph = self.m0, self.physics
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
                group=5,  # not drawn: the scene's own table shows where it is
                rgba=[0.0, 0.0, 0.0, 0.0],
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
        servo = self._servo_joints(m0) if ph.drive == "servo" else {}
        for joint in spec.joints:
            if joint.name not in passive_names and joint.name not in servo:
                # a heavy robot: contact impulses move the object, not the driven joints
                joint.armature = _ARMATURE
        if servo:
            for b in spec.bodies:
                if b.name and b.name != m0.body(self.body).name:
                    b.gravcomp = 1.0  # a servoed arm holds its own weight, as a real one does
        spec.option.timestep = ph.timestep
        # elliptic cones give the table's isotropic friction (a pyramid's four edges turned an
        # off-centre push too fast); on a pivot, elliptic cones with the no-slip pass blew
        # up under squeezing fingertips where pyramidal ones did not
        cone = "ELLIPTIC" if self.support == "table" else "PYRAMIDAL"
        spec.option.cone = getattr(mujoco.mjtCone, f"mjCONE_{cone}")
        # MuJoCo's soft friction creeps at low slip speeds (a quasi-static push would
        # depend on its speed); the no-slip pass makes sticking and sliding Coulomb's
        spec.option.noslip_iterations = _NOSLIP if ph.noslip else 0
        stiff = (ph.contact_time_constant, 1.0)  # critically damped

        def pair(a: str, b: str, mu: float, solref: tuple[float, float] = stiff) -> None:
            spec.add_pair(
                geomname1=a,
                geomname2=b,
                condim=3,
                friction=[mu, mu, 0.0, 0.0, 0.0],
                solref=list(solref),
            )

        for rec in pairs:
            side1 = {int(m0.geom_bodyid[g]) for g in rec.geoms1}
            side2 = {int(m0.geom_bodyid[g]) for g in rec.geoms2}
            if self.body in side2:
                robot, obj = rec.geoms1, rec.geoms2
            elif self.body in side1:
                robot, obj = rec.geoms2, rec.geoms1
            else:
                continue  # neither side is the object: the robot's own pairs
            mu = ph.contact_friction if rec.contact else ph.support_friction
            for a in robot:
                for b in obj:
                    pair(names[a], names[b], mu)
        if support_geom is not None:
            for k in range(len(feet)):
                pair(support_geom, f"strat_foot_{k}", ph.support_friction, _SUPPORT_SOLREF)
        return spec.compile()

    def _level_support(self, spec: mujoco.MjSpec, m: mujoco.MjModel) -> mujoco.MjModel:
        """The dynamic model with its table plane raised by what the object sinks into it
        at rest, so that the object resting on the soft support sits where the plan has it.
        The sink is found by letting the object settle alone, far from every other body."""
        d = mujoco.MjData(m)
        adr = int(m.jnt_qposadr[m.joint("strat_object").id])
        pos, quat = self.d0.xpos[self.body].copy(), self.d0.xquat[self.body].copy()
        d.qpos[adr : adr + 3] = pos + np.array([1e3, 1e3, 0.0])
        d.qpos[adr + 3 : adr + 7] = quat
        for _ in range(_SETTLE_STEPS):
            mujoco.mj_step(m, d)
        plane = spec.geom("strat_support")
        plane.pos = [0.0, 0.0, float(plane.pos[2]) + float(pos[2] - d.qpos[adr + 2])]
        return spec.compile()

    def _servo_joints(self, m0: mujoco.MjModel) -> dict[str, int]:
        """The robot joints a position actuator of the model drives (joint name to
        actuator index, the same in the dynamic model, which adds none): a joint
        transmission with an affine bias, as MuJoCo's `<position>` and Menagerie's arms
        and hands have. Never an object's joint: physics alone moves the object."""
        out = {}
        for a in range(m0.nu):
            if int(m0.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
                continue
            if int(m0.actuator_biastype[a]) != int(mujoco.mjtBias.mjBIAS_AFFINE):
                continue
            joint = int(m0.actuator_trnid[a, 0])
            if joint not in self.passive:
                out[m0.joint(joint).name] = a
        return out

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

    # --- state ----------------------------------------------------------------------------

    def set_object(self, qpos: np.ndarray) -> None:
        """Put the sim's object where the planning qpos puts it, at rest."""
        m, d = self.m, self.d
        if self.support == "table":
            pos, quat = self.pose0(qpos)
            adr = int(m.jnt_qposadr[m.joint("strat_object").id])
            d.qpos[adr : adr + 3] = pos
            d.qpos[adr + 3 : adr + 7] = quat
        else:
            for j in self.passive:
                name = self.m0.joint(j).name
                a0, a = int(self.m0.jnt_qposadr[j]), int(m.jnt_qposadr[m.joint(name).id])
                size = QPOS_SIZE[int(self.m0.jnt_type[j])]
                d.qpos[a : a + size] = qpos[a0 : a0 + size]
        d.qvel[:] = 0.0

    def rest_at(self, qpos: np.ndarray) -> None:
        """Start the sim afresh with robot and object where the planning qpos puts them,
        at rest."""
        mujoco.mj_resetData(self.m, self.d)
        self._set(self.all_robot, qpos, np.zeros(self.m0.nv))
        self.drive(qpos, np.zeros(self.m0.nv))
        self.set_object(qpos)
        mujoco.mj_forward(self.m, self.d)

    def drive(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Drive the robot toward qpos and qvel (planning model's layout): its joints set
        there, or the servoed ones' actuators commanded to qpos."""
        self._set(self.robot, qpos, qvel)
        ctrl = self.d.ctrl
        for a0, act, lo, hi in self.servos:
            ctrl[act] = min(max(float(qpos[a0]), lo), hi)

    def _set(
        self, joints: list[tuple[int, int, int, int, int]], qpos: np.ndarray, qvel: np.ndarray
    ) -> None:
        d = self.d
        for a0, a, v0, v, kind in joints:
            d.qpos[a : a + QPOS_SIZE[kind]] = qpos[a0 : a0 + QPOS_SIZE[kind]]
            d.qvel[v : v + DOF_SIZE[kind]] = qvel[v0 : v0 + DOF_SIZE[kind]]

    def robot_lag(self, qpos: np.ndarray) -> float:
        """How far the sim's robot is from where the planning qpos puts it: the largest
        distance of a robot body's origin [m] (0 for a robot set from the path)."""
        if not len(self.robot_bodies):
            return 0.0
        self.place0(qpos)
        diff = self.d.xpos[self.robot_bodies] - self.d0.xpos[self.robot_bodies0]
        return float(np.max(np.linalg.norm(diff, axis=1)))

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The object body's world position and quaternion in the sim."""
        return self.d.xpos[self.body].copy(), self.d.xquat[self.body].copy()

    def segment_time(self, q0: np.ndarray, q1: np.ndarray, touching: bool) -> float:
        """How long the robot takes from q0 to q1: its fastest-moving geom centre at the
        physics' speed, slow while it touches the object (a quasi-static push), fast
        where it does not (at least one step)."""
        d0, robot_geoms = self.d0, self.robot_geoms
        self.place0(q0)
        a = d0.geom_xpos[robot_geoms].copy()
        self.place0(q1)
        b = d0.geom_xpos[robot_geoms]
        far = float(np.max(np.linalg.norm(b - a, axis=1))) if robot_geoms else 0.0
        speed = self.physics.speed if touching else self.physics.free_speed
        return max(far / speed, self.physics.timestep)

    def move(self, q0: np.ndarray, q1: np.ndarray, touching: bool) -> int | None:
        """Drive the robot from q0 to q1 in a straight line of the planning coordinates
        over `segment_time`, the object left to physics: the steps taken, or None where
        MuJoCo's integration blew up (it has then reset the state)."""
        m, d, m0 = self.m, self.d, self.m0
        dq = np.zeros(m0.nv)
        q = np.zeros(m0.nq)
        mujoco.mj_differentiatePos(m0, dq, 1.0, q0, q1)
        dt = self.physics.timestep
        steps = max(1, math.ceil(self.segment_time(q0, q1, touching) / dt))
        vel = dq / (steps * dt)
        bad = mujoco.mjtWarning.mjWARN_BADQACC
        for s in range(1, steps + 1):
            q[:] = q0
            mujoco.mj_integratePos(m0, q, dq, s / steps)
            self.drive(q, vel)
            mujoco.mj_step(m, d)
            if d.warning[bad].number:
                return None
        return steps
