"""The scene's topology: which coordinates are the robot's and the object's, which body
each side of a pair moves with, and the bounds that follow (lever arms, object scale).

Everything here is fixed by the model and the task; it is computed once, when the space
is built, and read by every other part of it.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import numpy as np

from stratcli.distance import GEOM_BOX, JOINT_BALL, JOINT_HINGE, JOINT_SLIDE, Geometry, kinematics
from stratcli.scene import Scene

__all__ = ["Topology"]

Draw = Callable[[np.random.Generator, np.ndarray], np.ndarray]


class Topology:
    """Coordinates, pair sides and bounds of one scene.

    Args:
        scene: the compiled scene.
        geo: the space's geometry (its pair bodies).
    """

    def __init__(self, scene: Scene, geo: Geometry):
        self.scene = scene
        m = scene.model
        self.model = m
        self.geo = geo
        self.nq, self.nv = m.nq, m.nv
        self.pairs = scene.pairs
        self.start_q = scene.start_qpos.copy()

        # tangent columns: robot (neither locked nor passive) and object (passive)
        locked = set(scene.locked_dofs.tolist())
        passive = set(scene.passive_dofs.tolist())
        self.robot_cols = np.array(
            [j for j in range(self.nv) if j not in locked and j not in passive], dtype=np.intp
        )
        self.object_cols = np.array(sorted(passive), dtype=np.intp)
        self.all_cols = np.sort(np.concatenate([self.robot_cols, self.object_cols]))
        self.n = len(self.all_cols)
        # qpos entries of the passive joints (a ball joint's four quaternion entries)
        obj_dofs = set(self.object_cols.tolist())
        object_q: list[int] = []
        for j in range(m.njnt):
            if int(m.jnt_dofadr[j]) in obj_dofs:
                width = 4 if int(m.jnt_type[j]) == JOINT_BALL else 1
                object_q.extend(range(int(m.jnt_qposadr[j]), int(m.jnt_qposadr[j]) + width))
        self.object_q = np.array(object_q, dtype=np.intp)
        self.is_object_col = np.zeros(self.nv, dtype=bool)
        self.is_object_col[self.object_cols] = True
        self.object_scale = self._object_scale()

        # joint limits on qpos entries (hinge/slide only; ball limits are not planned on)
        lower = np.full(self.nq, -np.inf)
        upper = np.full(self.nq, np.inf)
        self.q_of_dof = np.full(self.nv, -1, dtype=np.intp)
        self.ball: list[tuple[int, int]] = []  # (qposadr, dofadr) of ball joints
        for j in range(m.njnt):
            jt = int(m.jnt_type[j])
            qa, da = m.jnt_qposadr[j], m.jnt_dofadr[j]
            if jt in (JOINT_HINGE, JOINT_SLIDE):
                self.q_of_dof[da] = qa
                if m.jnt_limited[j]:
                    lower[qa], upper[qa] = m.jnt_range[j]
            elif jt == JOINT_BALL:
                self.ball.append((qa, da))
            else:
                raise ValueError("free joints are not supported as planned coordinates")
        self.lower, self.upper = lower, upper

        self.support = np.array([p.support for p in scene.pairs], dtype=bool)
        self.contact_pairs = np.flatnonzero([p.contact for p in scene.pairs])
        self.support_pairs = np.flatnonzero(self.support)
        # a support pushes within its cone; any other contact on the object must not pull
        self.cone_cos = np.array(
            [math.cos(math.radians(p.cone_deg)) if p.support else 0.0 for p in scene.pairs]
        )
        # which side of each pair carries the object (moves with passive coordinates)
        self.object_side = np.zeros(len(scene.pairs), dtype=np.intp)  # 0: none, 1, 2
        for i, p in enumerate(scene.pairs):
            if self.moves_with_object(p.body2_id):
                self.object_side[i] = 2
            elif self.moves_with_object(p.body1_id):
                self.object_side[i] = 1
        # pairs the robot's coordinates can change (a block against an obstacle it cannot)
        robot = set(self.robot_cols.tolist())
        self.robot_pair = np.array(
            [
                self.moves_with(p.body1_id, robot) or self.moves_with(p.body2_id, robot)
                for p in scene.pairs
            ],
            dtype=bool,
        )
        # box geoms the robot must keep apart from that move with neither robot nor object
        # (a table, obstacles): a contact placed close to them is hard to reach
        static: set[int] = set()
        for i, p in enumerate(scene.pairs):
            if p.contact or not self.robot_pair[i]:
                continue
            for b, geoms in ((p.body1_id, p.geom_ids1), (p.body2_id, p.geom_ids2)):
                if not self.moves_with(b, robot) and not self.moves_with_object(b):
                    static.update(g for g in geoms if int(m.geom_type[g]) == GEOM_BOX)
        self.static_boxes = sorted(static)
        # how far each pair's robot body reaches from its frame: its geoms' far points
        self.robot_reach = np.zeros(len(scene.pairs))
        for i in range(len(scene.pairs)):
            if self.object_side[i]:
                b, g = self.robot_side(i)
                if g:
                    far = np.linalg.norm(self.in_frame(b, g), axis=1) + m.geom_rbound[g]
                    self.robot_reach[i] = float(np.max(far))
        self.body_dofs = self._dofs_moving_bodies()
        # (npairs, nv) per contact pair with a robot side: the coordinates that move its
        # robot body (`free_cols`); zero rows for the other pairs
        self.moves_body = np.zeros((len(self.pairs), self.nv), dtype=bool)
        for i, p in enumerate(self.pairs):
            if p.contact and self.object_side[i] and self.robot_pair[i]:
                self.moves_body[i] = self.body_dofs[self.robot_side(i)[0]]

    # ------------------------------------------------------------ pair sides
    def robot_side(self, pair: int) -> tuple[int, list[int]]:
        """The body and geoms of a pair's side that is not the object (of a pair with an
        object side)."""
        p = self.pairs[pair]
        if self.object_side[pair] == 2:
            return int(self.geo.body1[pair]), list(p.geom_ids1)
        return int(self.geo.body2[pair]), list(p.geom_ids2)

    def tip_geom_pairs(self, pair: int) -> list[int] | None:
        """The geom pairs of a contact pair whose robot geom lies on a body at the end of
        its side's chain (a locked finger, not the hand it is attached to); None where
        every robot geom does, or the pair has no object side."""
        if not self.object_side[pair] or not self.robot_pair[pair]:
            return None
        m, geo = self.model, self.geo
        ks = geo.geom_pair_of(np.array([pair]))[0].tolist()
        geoms = (geo.g1 if self.object_side[pair] == 2 else geo.g2)[ks].tolist()
        bodies = {int(m.geom_bodyid[g]) for g in geoms}

        def above(b: int) -> set[int]:
            out = set()
            while b > 0:
                b = int(m.body_parentid[b])
                out.add(b)
            return out

        inner = set().union(*(above(b) for b in bodies)) & bodies
        if not inner:
            return None
        return [k for k, g in zip(ks, geoms, strict=True) if int(m.geom_bodyid[g]) not in inner]

    def object_geoms(self, pair: int) -> tuple[int, ...]:
        """The geoms of a pair's object side (() when neither side is the object)."""
        side = self.object_side[pair]
        if side == 0:
            return ()
        p = self.pairs[pair]
        return tuple(p.geom_ids2 if side == 2 else p.geom_ids1)

    def contact_points(self, pair: int) -> tuple[int, np.ndarray, int, np.ndarray]:
        """At the geometry's current state, a pair's object body and its witness point on
        the object, then its robot body and the robot's witness point (world) [m]."""
        geo = self.geo
        p1, p2, _n = geo.witness(pair)
        if self.object_side[pair] == 2:
            return int(geo.body2[pair]), p2, int(geo.body1[pair]), p1
        return int(geo.body1[pair]), p1, int(geo.body2[pair]), p2

    def in_frame(self, body: int, geoms: list[int]) -> np.ndarray:
        """Positions (k, 3) of `geoms` in `body`'s frame: their own offsets where they are
        on the body, else where the start puts them (bodies held rigid to it, a pair's
        `attached` bodies, keep those positions)."""
        m = self.model
        if np.all(m.geom_bodyid[geoms] == body):
            return np.asarray(m.geom_pos[geoms], dtype=float)
        d = kinematics(m, self.start_q)
        R = d.xmat[body].reshape(3, 3)
        return np.asarray((d.geom_xpos[geoms] - d.xpos[body]) @ R, dtype=float)

    # ------------------------------------------------------------- structure
    def moves_with_object(self, body: int) -> bool:
        """Whether a passive joint lies on the body's kinematic chain."""
        return self.moves_with(body, set(self.object_cols.tolist()))

    def moves_with(self, body: int, passive: set[int]) -> bool:
        """Whether a joint with a dof in `passive` lies on the body's kinematic chain."""
        m = self.model
        b = body
        while b > 0:
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                d0 = m.jnt_dofadr[j]
                if d0 in passive:
                    return True
            b = m.body_parentid[b]
        return False

    def _dofs_moving_bodies(self) -> np.ndarray:
        """(nbody, nv) bool: the coordinates that move each body (its own joints' and
        its ancestors')."""
        m = self.model
        moves = np.zeros((m.nbody, m.nv), dtype=bool)
        for b in range(1, m.nbody):
            moves[b] = moves[m.body_parentid[b]]
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                n = {0: 6, 1: 3}.get(int(m.jnt_type[j]), 1)  # free, ball, else one
                moves[b, m.jnt_dofadr[j] : m.jnt_dofadr[j] + n] = True
        return moves

    def supported(self, active: tuple[int, ...]) -> bool:
        """The minimum-contact rule: may the object move in this stratum?"""
        if len(self.object_cols) == 0:
            return False
        return (
            int(np.sum(self.support[list(active)])) >= self.scene.min_contacts
            if active
            else (self.scene.min_contacts <= 0)
        )

    def cols_for(self, active: tuple[int, ...], *, object_free: bool | None = None) -> np.ndarray:
        """Tangent columns free in a stratum: the object's only when the rule holds."""
        free = self.supported(active) if object_free is None else object_free
        return self.all_cols if free and len(self.object_cols) else self.robot_cols

    # ---------------------------------------------------------------- bounds
    def levers(self, reach: np.ndarray) -> np.ndarray:
        """(npairs, nv): a bound on how fast a point of either body of each pair moves per
        unit of each coordinate [m per unit], the largest of its geoms' `reach` on each
        side. A pair's gap changes by at most the sum over its two bodies
        (`Projector.crossings`)."""
        levers = np.zeros((len(self.pairs), self.model.nv))
        for i, p in enumerate(self.pairs):
            for geoms in (p.geom_ids1, p.geom_ids2):
                if geoms:
                    levers[i] += reach[list(geoms)].max(axis=0)
        return levers

    def reach(self, draw: Draw, samples: int = 64) -> np.ndarray:
        """(ngeom, nv): how fast a point of each geom moves per unit of each coordinate, at
        most [m per unit]: for a hinge or a ball's coordinate the farthest the geom reaches
        from the joint's anchor (its centre plus its bounding radius, the largest over
        `samples` configurations `draw` gives, plus a tenth), for a slide 1. A geom pair's
        gap changes by at most the sum of its two rows."""
        m = self.model
        d = mujoco.MjData(m)
        rng = np.random.default_rng(1)
        dof_jnt = m.dof_jntid
        hinge_like = np.isin(m.jnt_type[dof_jnt], [JOINT_HINGE, JOINT_BALL])
        reach = np.zeros((m.ngeom, m.nv))
        for _ in range(samples):
            kinematics(m, draw(rng, self.start_q), d)
            far = (
                np.linalg.norm(d.geom_xpos[:, None, :] - d.xanchor[dof_jnt][None, :, :], axis=2)
                + m.geom_rbound[:, None]
            )
            reach = np.maximum(reach, np.where(hinge_like[None, :], 1.1 * far, 1.0))
        reach *= self.body_dofs[m.geom_bodyid]
        return reach

    def _object_scale(self) -> np.ndarray:
        """(k,) length per unit of each object coordinate: 1 for a slide, the object's
        radius about the joint for a rotation (a turn of 1 rad moves its far points that
        far), so that object poses compare in metres."""
        m = self.model
        scale = np.ones(len(self.object_cols))
        for j in self._object_joints():
            if int(m.jnt_type[j]) == JOINT_SLIDE:
                continue
            da = int(m.jnt_dofadr[j])
            width = 3 if int(m.jnt_type[j]) == JOINT_BALL else 1
            for k in range(da, da + width):
                scale[int(np.searchsorted(self.object_cols, k))] = max(self._radius_about(j), 1e-3)
        return scale

    def _object_joints(self) -> list[int]:
        """The passive joints, in model order."""
        cols = set(self.object_cols.tolist())
        return [j for j in range(self.model.njnt) if int(self.model.jnt_dofadr[j]) in cols]

    def _radius_about(self, joint: int, body: bool = False) -> float:
        """How far the object's geoms reach from a joint's anchor at the start (`body`:
        from the origin of the joint's body) [m]."""
        m = self.model
        d = kinematics(m, self.start_q)
        anchor = d.xpos[int(m.jnt_bodyid[joint])] if body else d.xanchor[joint]
        r = 0.0
        for g in range(m.ngeom):
            if self.moves_with_object(int(m.geom_bodyid[g])):
                r = max(r, float(np.linalg.norm(d.geom_xpos[g] - anchor)) + float(m.geom_rbound[g]))
        return r

    def object_radius(self) -> float:
        """The object's radius about the origin of its first passive joint's body (a slide's
        anchor stays where the slide starts) [m]; 0: no object."""
        joints = self._object_joints()
        return self._radius_about(joints[0], body=True) if joints else 0.0

    def robot_self_pairs(self) -> list[int]:
        """The pairs that must stay apart between two of the robot's own bodies."""
        robot = set(self.robot_cols.tolist())
        return [
            i
            for i, p in enumerate(self.pairs)
            if not p.contact
            and not self.object_side[i]
            and self.moves_with(p.body1_id, robot)
            and self.moves_with(p.body2_id, robot)
        ]
