"""A push step in physics: where `strat simulate`'s dynamics take the object (for
`mechanics: simulated`).

The robot is driven from one configuration to the next as the replay drives it, the
object starting at rest where the first puts it; the object's coordinates at the end are
read back from the simulation. A plan whose pushes are such steps predicts what the
replay will do, step by step.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from stratcli.config import PlannerConfig
from stratcli.dynamics import QPOS_SIZE, Dynamics, PairGeoms
from stratcli.projection import Projection, Projector
from stratcli.scene import Scene
from stratcli.stratum import anchor_gap
from stratcli.tree import Anchor, State, Waypoint

__all__ = ["Rollout"]

# how far physics may move an object the plan holds still, per coordinate [m or rad]
_STILL = 5e-5


class Rollout:
    """The task's dynamic model, stepping one robot move at a time.

    Args:
        scene: the compiled scene (its model, MJCF, pairs, passive joints and physics).
    """

    def __init__(self, scene: Scene):
        m0 = scene.model
        spec = mujoco.MjSpec.from_string(scene.xml, assets=dict(scene.assets) or None)
        pairs = [PairGeoms(tuple(p.geom_ids1), tuple(p.geom_ids2), p.contact) for p in scene.pairs]
        passive = [m0.joint(n).id for n in scene.passive_joints]
        # the planner's robot is where its path puts it: driven kinematically, not servoed
        physics = scene.physics.model_copy(update={"drive": "kinematic"})
        self.dyn = Dynamics(m0, spec, passive, pairs, physics, scene.start_qpos)
        self.m0 = m0
        self._adr = [(int(m0.jnt_qposadr[j]), QPOS_SIZE[int(m0.jnt_type[j])]) for j in passive]
        self.steps = 0  # physics steps taken so far (the rollouts' work)
        self._object_q = np.array([a + k for a, size in self._adr for k in range(size)])

    def step(
        self,
        proj: Projector,
        q0: np.ndarray,
        q1: np.ndarray,
        active: tuple[int, ...],
        anchors: tuple[Anchor, ...],
        object_free: bool,
    ) -> Projection | None:
        """The move from q0 to q1 (on the stratum of `active`) as physics makes it: in a
        push (`object_free`) the object where physics takes it, else where q1 holds it,
        physics having left it within `_STILL` of there; the robot where it was driven.
        None where the simulation blew up, or where the result leaves its label: a held
        gap or sticking point off by more than nine tenths of the contact tolerance, or
        another pair touching (projecting the robot back would make the plan's path
        another than the one simulated)."""
        q = self.push(q0, q1)
        if q is None:
            return None
        if not object_free:
            moved = q[self._object_q] - q1[self._object_q]
            if float(np.max(np.abs(moved), initial=0.0)) > _STILL:
                return None
            q[self._object_q] = q1[self._object_q]
        phi = proj.evaluate(q)
        tol = 0.9 * proj.contact_tol
        held = np.zeros(len(phi), dtype=bool)
        held[list(active)] = True
        if np.any(np.abs(phi[held]) > tol):
            return None
        contact = proj.contact
        if np.any(phi[contact & ~held] <= proj.contact_tol) or np.any(phi[~contact] <= 0.0):
            return None
        if any(anchor_gap(proj.geo, a) > tol for a in anchors):
            return None
        return Projection(q, True, 0, 0.0, active, anchors)

    def push(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray | None:
        """q1 with the object's coordinates where physics takes the object while the
        robot moves from q0 to q1 (the object at rest at q0's pose to begin with); None
        where the simulation blew up."""
        dyn = self.dyn
        m, d = dyn.m, dyn.d
        dyn.rest_at(q0)
        steps = dyn.move(q0, q1, touching=True)
        if steps is None:
            return None
        self.steps += steps
        out = q1.copy()
        if dyn.support == "pivot":
            for j in dyn.passive:
                a0, size = int(self.m0.jnt_qposadr[j]), QPOS_SIZE[int(self.m0.jnt_type[j])]
                a = int(m.jnt_qposadr[m.joint(self.m0.joint(j).name).id])
                out[a0 : a0 + size] = d.qpos[a : a + size]
            return out
        pos, quat = dyn.object_pose()
        return self._planar(out, pos, quat)

    def relax(
        self, proj: Projector, state: State, cols: np.ndarray, *, cfg: PlannerConfig
    ) -> Waypoint | None:
        """A step that backs the robot off to the contact offset where a simulated push
        left it pressed into the object, the object held still (physics must leave it
        there); None where nothing is pressed or the step cannot be taken. A slide along
        the object from a pressed contact would drag it."""
        phi = proj.evaluate(state.q)
        held = list(state.active)
        if not held or float(np.min(phi[held])) >= proj.offset - 1e-9:
            return None
        pr = proj.project(
            state.q, state.active, state.anchors, cols, step_cap=cfg.step, max_iter=10
        )
        if not pr.converged or pr.active != state.active:
            return None
        stepped = self.step(proj, state.q, pr.q, state.active, state.anchors, object_free=False)
        if stepped is None:
            return None
        return Waypoint(State(stepped.q, state.active, state.anchors, state.faces), "within")

    def _planar(self, q: np.ndarray, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
        """q with the planar object's coordinates (x and y slides, the yaw hinge) that put
        its body at the world position `pos` in the plane and the heading of `quat`: a
        few Newton steps on the planning model's kinematics, by finite differences."""
        want = np.array([pos[0], pos[1], _yaw(quat)])
        adr = [a for a, _size in self._adr]
        out = q.copy()
        for _ in range(4):
            f = self._planar_pose(out) - want
            f[2] = math.remainder(f[2], 2.0 * math.pi)
            if float(np.max(np.abs(f))) < 1e-12:
                break
            J = np.zeros((3, 3))
            for k, a in enumerate(adr):
                probe = out.copy()
                probe[a] += 1e-7
                g = self._planar_pose(probe) - want
                g[2] = math.remainder(g[2], 2.0 * math.pi)
                J[:, k] = (g - f) / 1e-7
            out[adr] -= np.linalg.solve(J, f)
        return out

    def _planar_pose(self, q: np.ndarray) -> np.ndarray:
        pos, quat = self.dyn.pose0(q)
        return np.array([pos[0], pos[1], _yaw(quat)])


def _yaw(quat: np.ndarray) -> float:
    """The heading of a rotation (w, x, y, z) about the world's z axis."""
    w, x, y, z = (float(v) for v in quat)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
