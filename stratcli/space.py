"""The stratified configuration space of a scene: its coordinates, metric and moves.

The planner sees only this interface: states, targets, and three moves that each return
a `Segment` (make a contact, move within the stratum along a discrete geodesic, break a
contact). Everything geometric, and so every MuJoCo call through `Geometry`, is below it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from stratcli.distance import Geometry
from stratcli.errors import PlanningError
from stratcli.faces import BoxFaces, box_faces, face_mask
from stratcli.goal import Goal
from stratcli.linalg import solve3, solve_psd
from stratcli.mechanics import LimitSurface, admits, motion_cone, nearest_admitted
from stratcli.projection import Projection, Projector
from stratcli.scene import Scene
from stratcli.stratum import Anchor, State, pin_rows, stack_rows, tangent_projector
from stratcli.support import lowest_point, underside_points

_APART_TOLS = 10.0  # an apart pair is queried within this many contact tolerances
_LIFT_STEPS = 4.0  # a sticking contact's first step off its point, in steps
_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
_PUSH_DIRS = 8  # fixed directions a push may turn toward (see _push_direction)
# a face plane counts for keep_face where the object's motions reach this much of its normal
_PUSH_NORMAL = 0.15
_MECH_TOL = 0.05  # a twist within this of its size of the motion cone is admitted

__all__ = ["Segment", "Waypoint", "StratifiedSpace"]


def _norm(v: np.ndarray) -> float:
    """Euclidean norm of a small vector (np.linalg.norm's wrapper costs more than this)."""
    return math.sqrt(float(v @ v))


# a box's six faces: the axis of each, its sign, and its row (+x, -x, +y, -y, +z, -z)
_FACE_AXES = np.repeat(np.arange(3), 2)
_FACE_SIGNS = np.tile([1.0, -1.0], 3)
_FACE_ROWS = np.arange(6)


def _wnorm(v: np.ndarray, w: np.ndarray) -> float:
    """Weighted Euclidean norm sqrt(sum w v^2) of a small vector, by a dot product."""
    return math.sqrt(float(v @ (w * v)))


@dataclass(frozen=True)
class Reach:
    """Where a robot body can be: its frame at sampled robot configurations."""

    xpos: np.ndarray  # (K, 3) world positions of the body's frame
    xmat: np.ndarray  # (K, 3, 3) its rotations
    spacing: float  # median distance between neighbouring samples of a point of it [m]
    qpos: np.ndarray  # (K, nq) the sampled configurations

    def points(self, local: np.ndarray) -> np.ndarray:
        """(K, 3): the body point `local` (its frame) in every sampled posture."""
        return self.xpos + self.xmat @ local

    def nearest(self, local: np.ndarray, target: np.ndarray) -> int:
        """The sample whose posture puts `local` nearest the world point `target`."""
        d = self.points(local) - target
        return int(np.argmin(np.einsum("kj,kj->k", d, d)))


# (pair, J of the object contact point, inward normal, cos of the half-angle, J of the
# object body's origin, object body, the contact point in the world)
ConeRow = tuple[int, np.ndarray, np.ndarray, float, np.ndarray, int, np.ndarray]


@dataclass(frozen=True)
class Waypoint:
    """One configuration along a move, labelled with its active set and anchors."""

    state: State
    move: str  # "free" | "within" | "make" | "break" (the move that produced it)


@dataclass(frozen=True)
class Segment:
    """The outcome of one move: the waypoints it produced (possibly none) and why it ended."""

    waypoints: tuple[Waypoint, ...]
    end: str  # "reached" | "contact" | "goal" | "cone" | "stuck" | "projection" | "limit" | ...

    @property
    def last(self) -> State | None:
        return self.waypoints[-1].state if self.waypoints else None


class StratifiedSpace:
    """Coordinates, metric, sampling and moves of one scene's stratified space.

    Args:
        scene: the compiled scene.
    """

    def __init__(self, scene: Scene):
        self.scene = scene
        cfg = scene.planner
        self.cfg = cfg
        m = scene.model
        self.model = m
        self.nq, self.nv = m.nq, m.nv
        self.pairs = scene.pairs
        # a pair that must stay apart matters only within a few tolerances (every check
        # and repair of one looks at gaps under 5 contact_tol): querying it only within
        # 10 of them, not the whole cut-off, cut the cube's geom queries per evaluation
        # from 194 to 45 over one plan's waypoints (its hand's boxes are all within
        # centimetres of each other)
        self.geo = Geometry(
            m, scene.pairs, cutoff=cfg.cutoff, apart_cutoff=_APART_TOLS * cfg.contact_tol
        )
        self.contact_tol = cfg.contact_tol
        self.offset = 0.5 * cfg.contact_tol
        self.goal = Goal(scene.goal)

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
                width = 4 if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_BALL) else 1
                object_q.extend(range(int(m.jnt_qposadr[j]), int(m.jnt_qposadr[j]) + width))
        self._object_q = np.array(object_q, dtype=np.intp)
        self._is_object_col = np.zeros(self.nv, dtype=bool)
        self._is_object_col[self.object_cols] = True
        self.start_q = scene.start_qpos.copy()
        self.object_scale = self._object_scale()
        # a rotation of the object counts by how far it moves the object's far points
        w = np.ones(self.nv)
        w[self.object_cols] = cfg.object_weight * self.object_scale**2
        self.weights = w
        winv = 1.0 / w

        # joint limits on qpos entries (hinge/slide only; ball limits are not planned on)
        lower = np.full(self.nq, -np.inf)
        upper = np.full(self.nq, np.inf)
        self._hinge_slide_q: list[int] = []  # qpos addresses of hinge/slide dofs we plan on
        self._q_of_dof = np.full(self.nv, -1, dtype=np.intp)
        self._ball: list[tuple[int, int]] = []  # (qposadr, dofadr) of ball joints
        for j in range(m.njnt):
            jt = int(m.jnt_type[j])
            qa, da = m.jnt_qposadr[j], m.jnt_dofadr[j]
            if jt in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                self._q_of_dof[da] = qa
                if m.jnt_limited[j]:
                    lower[qa], upper[qa] = m.jnt_range[j]
            elif jt == int(mujoco.mjtJoint.mjJNT_BALL):
                self._ball.append((qa, da))
            else:
                raise ValueError("free joints are not supported as planned coordinates")
        self.lower, self.upper = lower, upper
        # the qpos entries `random_config` draws, which of them have limits, its balls
        qd = self._q_of_dof[self.all_cols]
        self._draw_q = qd[qd >= 0]
        self._draw_lo_ok = np.isfinite(lower[self._draw_q])
        self._draw_hi_ok = np.isfinite(upper[self._draw_q])
        planned = set(self.all_cols.tolist())
        self._draw_balls = [int(qb) for qb, db in self._ball if int(db) in planned]
        # where each object column's value comes from, for `object_distances`
        at = {int(c): k for k, c in enumerate(self.object_cols)}
        hs = [(k, int(self._q_of_dof[c])) for c, k in at.items() if self._q_of_dof[c] >= 0]
        self._object_hs_at = np.array([k for k, _ in hs], dtype=np.intp)
        self._object_hs_q = np.array([a for _, a in hs], dtype=np.intp)
        self._object_balls = [(int(qb), at[int(db)]) for qb, db in self._ball if int(db) in at]
        self._object_hs_pairs = sorted(hs)
        self._object_scale_list = [float(v) for v in self.object_scale]
        self.proj = Projector(
            self.geo,
            scene.pairs,
            contact_tol=cfg.contact_tol,
            offset=self.offset,
            lower=lower,
            upper=upper,
            winv=winv,
        )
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
            if self._moves_with_object(p.body2_id):
                self.object_side[i] = 2
            elif self._moves_with_object(p.body1_id):
                self.object_side[i] = 1
        # pairs the robot's coordinates can change (a block against an obstacle it cannot)
        robot = set(self.robot_cols.tolist())
        self.robot_pair = np.array(
            [
                self._moves_with(p.body1_id, robot) or self._moves_with(p.body2_id, robot)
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
                if not self._moves_with(b, robot) and not self._moves_with_object(b):
                    static.update(g for g in geoms if int(m.geom_type[g]) == _BOX)
        self._static_boxes = sorted(static)
        # how far each pair's robot body reaches from its frame: its geoms' far points
        self._robot_reach = np.zeros(len(scene.pairs))
        for i in range(len(scene.pairs)):
            if self.object_side[i]:
                b, g = self._robot_side(i)
                if g:
                    far = np.linalg.norm(self._in_frame(b, g), axis=1) + m.geom_rbound[g]
                    self._robot_reach[i] = float(np.max(far))
        # the object against what neither robot nor object moves (a block and the
        # obstacles): its own small geometry, for the object's path alone (`guide`)
        fixed = [
            p for i, p in enumerate(scene.pairs) if self.object_side[i] and not self.robot_pair[i]
        ]
        self._fixed_geo = (
            Geometry(m, fixed, cutoff=2.0 * cfg.guide_clearance + 0.01, jacobians=False)
            if fixed
            else None
        )
        # pairs whose held contact keeps one face of the object's boxes: each one's faces
        # and the body they are on
        self._keep_face: dict[int, tuple[int, BoxFaces]] = {}
        self._push_planes: dict[int, int] = {}  # keep_face pair -> planes it can push on
        for i, p in enumerate(scene.pairs):
            if p.keep_face and self.object_side[i]:
                side = int(self.object_side[i])
                body, geoms = (p.body2_id, p.geom_ids2) if side == 2 else (p.body1_id, p.geom_ids1)
                faces = box_faces(m, list(geoms))
                if faces is not None:
                    self._keep_face[i] = (int(body), faces)
                    self._push_planes[i] = self._pushable_planes(int(body), faces)
        self._jac = np.zeros((3, self.nv))
        # fixed directions in the object's coordinates that a push may turn toward when
        # the asked motion leaves a contact cone (deterministic: no generator in a move)
        k = len(self.object_cols)
        dirs = np.random.default_rng(0).normal(size=(_PUSH_DIRS, k)) if k else np.zeros((0, 0))
        self._push_dirs = dirs / np.maximum(np.linalg.norm(dirs, axis=1, keepdims=True), 1e-12)
        self._body_dofs = self._dofs_moving_bodies()
        # (npairs, nv) per contact pair with a robot side: the coordinates that move its
        # robot body (`free_cols`); zero rows for the other pairs
        self._moves_body = np.zeros((len(self.pairs), self.nv), dtype=bool)
        for i, p in enumerate(self.pairs):
            if p.contact and self.object_side[i] and self.robot_pair[i]:
                self._moves_body[i] = self._body_dofs[self._robot_side(i)[0]]
        self._reach = self._reach_clouds()
        self.proj.levers = self._levers()
        # the quasi-static pushing condition (`mechanics: quasistatic`), or None
        self._mech = self._quasistatic() if cfg.mechanics == "quasistatic" else None

    def _robot_side(self, pair: int) -> tuple[int, list[int]]:
        """The body and geoms of a pair's side that is not the object (of a pair with an
        object side)."""
        p = self.pairs[pair]
        if self.object_side[pair] == 2:
            return int(self.geo.body1[pair]), list(p.geom_ids1)
        return int(self.geo.body2[pair]), list(p.geom_ids2)

    def _contact_points(self, pair: int) -> tuple[int, np.ndarray, int, np.ndarray]:
        """At the geometry's current state, a pair's object body and its witness point on
        the object, then its robot body and the robot's witness point (world) [m]."""
        geo = self.geo
        p1, p2, _n = geo.witness(pair)
        if self.object_side[pair] == 2:
            return int(geo.body2[pair]), p2, int(geo.body1[pair]), p1
        return int(geo.body1[pair]), p1, int(geo.body2[pair]), p2

    def _pushable_planes(self, body: int, faces: BoxFaces) -> int:
        """Bit mask of the face planes of `body`'s boxes that a contact can push on: those
        whose normal the object's coordinates can move the face's centre along, by at
        least `_PUSH_NORMAL` of its length (at the start). The top and the bottom of a
        planar block are not: a contact there neither pushes nor pulls (`_cone_data`)."""
        geo = self.geo
        geo.set_qpos(self.start_q)
        R = geo.data.xmat[body].reshape(3, 3)
        x = geo.data.xpos[body]
        mask = 0
        for j in range(len(faces.half)):
            for a in range(3):
                for k, sign in enumerate((1.0, -1.0)):
                    n_body = sign * faces.rot[j][:, a]
                    c_body = faces.centre[j] + faces.half[j, a] * n_body
                    Jo = geo.point_jacobian(body, x + R @ c_body)[:, self.object_cols]
                    n = R @ n_body
                    n_eff = Jo @ np.linalg.lstsq(Jo, n, rcond=1e-9)[0]
                    if _norm(n_eff) >= _PUSH_NORMAL:
                        mask |= 1 << int(faces.plane[j, a, k])
        return mask

    def _in_frame(self, body: int, geoms: list[int]) -> np.ndarray:
        """Positions (k, 3) of `geoms` in `body`'s frame: their own offsets where they are
        on the body, else where the start puts them (bodies held rigid to it, a pair's
        `attached` bodies, keep those positions)."""
        m = self.model
        if np.all(m.geom_bodyid[geoms] == body):
            return np.asarray(m.geom_pos[geoms], dtype=float)
        d = mujoco.MjData(m)
        d.qpos[:] = self.start_q
        mujoco.mj_kinematics(m, d)
        R = d.xmat[body].reshape(3, 3)
        return np.asarray((d.geom_xpos[geoms] - d.xpos[body]) @ R, dtype=float)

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

    def _reach_clouds(self, samples: int = 512) -> list[Reach | None]:
        """Per contact pair between robot and object, where its robot body can be
        (`Reach`, from `samples` robot configurations drawn within the joint limits, a
        fixed draw); None for other pairs.

        A point of the body can be put at a surface point only if some sampled frame puts
        it within about the sampling's spacing: a fingertip's pad cannot reach the far side
        of the cube (`_face_point`), and the sampled posture that comes nearest is where
        its inverse kinematics starts again when it fails from the node's (`place_contact`).
        """
        m = self.model
        clouds: list[Reach | None] = [None] * len(self.pairs)
        todo = [
            i
            for i, p in enumerate(self.pairs)
            if p.contact and self.object_side[i] and self.robot_pair[i]
        ]
        if not todo:
            return clouds
        body = {i: self._robot_side(i)[0] for i in todo}
        bodies = sorted(set(body.values()))
        d = mujoco.MjData(m)
        rng = np.random.default_rng(0)
        qs = np.zeros((samples, self.nq))
        xpos = np.zeros((samples, len(bodies), 3))
        xmat = np.zeros((samples, len(bodies), 3, 3))
        for k in range(samples):
            qs[k] = self.random_config(rng, self.start_q)
            d.qpos[:] = qs[k]
            mujoco.mj_kinematics(m, d)
            xpos[k] = d.xpos[bodies]
            xmat[k] = d.xmat[bodies].reshape(-1, 3, 3)
        for i in todo:
            j = bodies.index(body[i])
            g = self._robot_side(i)[1]
            local = self._in_frame(body[i], g).mean(axis=0) if g else np.zeros(3)
            pts = xpos[:, j] + xmat[:, j] @ local
            gap = np.linalg.norm(pts[:, None] - pts[None], axis=2)
            np.fill_diagonal(gap, np.inf)
            clouds[i] = Reach(
                xpos[:, j].copy(), xmat[:, j].copy(), float(np.median(gap.min(axis=1))), qs
            )
        return clouds

    def _levers(self, samples: int = 64) -> np.ndarray:
        """(npairs, nv): a bound on how fast a point of either body of each pair moves per
        unit of each coordinate [m per unit]: for a hinge or a ball's coordinate the
        farthest any of the body's geoms reaches from the joint's anchor (geom centre plus
        bounding radius, the largest over `samples` configurations drawn within the
        limits, plus a tenth), for a slide 1. A pair's gap changes by at most the sum over
        its two bodies (`Projector.crossings`)."""
        m = self.model
        d = mujoco.MjData(m)
        rng = np.random.default_rng(1)
        dof_jnt = m.dof_jntid
        hinge_like = np.isin(
            m.jnt_type[dof_jnt],
            [int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_BALL)],
        )
        reach = np.zeros((m.ngeom, m.nv))
        for _ in range(samples):
            d.qpos[:] = self.random_config(rng, self.start_q)
            mujoco.mj_kinematics(m, d)
            far = (
                np.linalg.norm(d.geom_xpos[:, None, :] - d.xanchor[dof_jnt][None, :, :], axis=2)
                + m.geom_rbound[:, None]
            )
            reach = np.maximum(reach, np.where(hinge_like[None, :], 1.1 * far, 1.0))
        reach *= self._body_dofs[m.geom_bodyid]
        levers = np.zeros((len(self.pairs), m.nv))
        for i, p in enumerate(self.pairs):
            for geoms in (p.geom_ids1, p.geom_ids2):
                if geoms:
                    levers[i] += reach[list(geoms)].max(axis=0)
        return levers

    def _object_scale(self) -> np.ndarray:
        """(k,) length per unit of each object coordinate: 1 for a slide, the object's
        radius about the joint for a rotation (a turn of 1 rad moves its far points that
        far), so that object poses compare in metres."""
        m, d = self.model, mujoco.MjData(self.model)
        d.qpos[:] = self.start_q
        mujoco.mj_kinematics(m, d)
        scale = np.ones(len(self.object_cols))
        for j in range(m.njnt):
            da = int(m.jnt_dofadr[j])
            if da not in set(self.object_cols.tolist()):
                continue
            if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_SLIDE):
                continue
            anchor = d.xanchor[j]
            r = 0.0
            for g in range(m.ngeom):
                if self._moves_with_object(int(m.geom_bodyid[g])):
                    r = max(
                        r, float(np.linalg.norm(d.geom_xpos[g] - anchor)) + float(m.geom_rbound[g])
                    )
            width = 3 if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_BALL) else 1
            for k in range(da, da + width):
                scale[int(np.searchsorted(self.object_cols, k))] = max(r, 1e-3)
        return scale

    def object_distance(self, qa: np.ndarray, qb: np.ndarray) -> float:
        """The distance [m] from qa's object pose to qb's: `object_distances` of one row,
        the same value, in plain floats where the object has no ball joint."""
        if self._object_balls:
            return float(self.object_distances(qa[None, :], qb)[0])
        total = 0.0
        for k, a in self._object_hs_pairs:
            d = (float(qb[a]) - float(qa[a])) * self._object_scale_list[k]
            total += d * d
        return math.sqrt(total)

    def object_distances(self, Q: np.ndarray, q: np.ndarray) -> np.ndarray:
        """(N,) distances [m] from each row's object pose to q's, in object_scale units."""
        # the object's columns only, as `differences` computes them (the same values)
        D = np.empty((Q.shape[0], len(self.object_cols)))
        qa = self._object_hs_q
        D[:, self._object_hs_at] = q[qa] - Q[:, qa]
        for qb, at in self._object_balls:
            D[:, at : at + 3] = _quat_log_batch(Q[:, qb : qb + 4], q[qb : qb + 4])
        D *= self.object_scale
        return np.sqrt(np.sum(D * D, axis=1))

    # ------------------------------------------------------------ structure
    def _moves_with_object(self, body: int) -> bool:
        """Whether a passive joint lies on the body's kinematic chain."""
        return self._moves_with(body, set(self.object_cols.tolist()))

    def _moves_with(self, body: int, passive: set[int]) -> bool:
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

    # --------------------------------------------------------------- metric
    def difference(self, q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
        """Tangent vector (nv,) taking q1 to q2."""
        return self.geo.difference(q1, q2)

    def differences(self, Q: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Tangent vectors (N, nv) taking each row of Q (N, nq) to q, vectorised."""
        N = Q.shape[0]
        D = np.zeros((N, self.nv))
        hs = self._q_of_dof >= 0
        D[:, hs] = q[self._q_of_dof[hs]] - Q[:, self._q_of_dof[hs]]
        for qa, da in self._ball:
            D[:, da : da + 3] = _quat_log_batch(Q[:, qa : qa + 4], q[qa : qa + 4])
        return D

    def norm(self, dq: np.ndarray) -> float:
        """Weighted length of a tangent vector over the planned coordinates."""
        c = self.all_cols
        return _wnorm(dq[c], self.weights[c])

    def length(self, dq: np.ndarray) -> float:
        """Ambient (unweighted) length of a tangent vector over the planned coordinates."""
        c = self.all_cols
        return float(np.sqrt(np.sum(dq[c] ** 2)))

    # ------------------------------------------------------------- sampling
    def random_config(self, rng: np.random.Generator, base: np.ndarray) -> np.ndarray:
        """base with every planned coordinate drawn uniformly within its limits.

        Unlimited slide/hinge coordinates are drawn within +-pi of base; ball joints
        uniformly over rotations.
        """
        q = base.copy()
        # one draw per coordinate, in column order, as a single call (the same stream
        # as one call per coordinate)
        qa, lo_ok, hi_ok = self._draw_q, self._draw_lo_ok, self._draw_hi_ok
        lo, hi = self.lower[qa], self.upper[qa]
        b = base[qa]
        lo = np.where(lo_ok, lo, b - math.pi)
        hi = np.where(hi_ok, hi, b + math.pi)
        # `uniform` computes lo + (hi - lo) * its double; drawing the doubles directly
        # gives the same bits at a fifth of the cost (its array-bounds path is slow)
        q[qa] = lo + (hi - lo) * rng.random(len(qa))
        for qa_ball in self._draw_balls:
            u = rng.normal(size=4)
            q[qa_ball : qa_ball + 4] = u / np.linalg.norm(u)
        return q

    def standoff(self, q: np.ndarray, pairs: tuple[int, ...], gap: float) -> np.ndarray:
        """q with the robot backed off so that each of `pairs` has about `gap` [m].

        One linearised least W-norm step over the robot's columns: the pre-contact pose
        an approach aims at before it makes the contact along the normal.
        """
        phi = self.proj.evaluate(q)
        cols = self.robot_cols
        winv = 1.0 / self.weights[cols]
        J = np.array([self.geo.gradient(i)[cols] for i in pairs])  # (k, c)
        h = gap - phi[list(pairs)]
        JW = J * winv
        try:
            y = np.linalg.solve(JW @ J.T, h)
        except np.linalg.LinAlgError:
            return q.copy()
        dq = np.zeros(self.nv)
        dq[cols] = JW.T @ y
        return self.proj.clip(self.geo.integrate(q, dq))

    def can_place(self, pair: int) -> bool:
        """Whether `place_contact` applies to a pair: its object side has box geoms, and
        the robot has the three coordinates a point pin needs."""
        return len(self.robot_cols) >= 3 and bool(self._object_boxes(pair))

    def _object_boxes(self, pair: int) -> list[int]:
        """The box geoms of a pair's object side ([] when neither side is the object)."""
        side = self.object_side[pair]
        if side == 0:
            return []
        pspec = self.pairs[pair]
        geoms = pspec.geom_ids2 if side == 2 else pspec.geom_ids1
        return [g for g in geoms if int(self.model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_BOX)]

    def place_contact(
        self,
        rng: np.random.Generator,
        q: np.ndarray,
        pair: int,
        desired: np.ndarray,
        cols: np.ndarray | None = None,
    ) -> Projection | None:
        """Put the robot's nearest point of `pair` on a sampled surface point of the object.

        The surface point is drawn on the faces of the object's box geoms by how well the
        face's inward normal admits the velocity the object motion `desired` (nv,) gives
        that point (`_face_point`); it is held just outside the face (at the contact
        offset). The robot's point is pinned to it by inverse kinematics over the robot's
        columns, or only `cols` (`free_cols`: those that leave held contacts be), its
        deepest point instead where the body sinks into the object, then settled. None
        when the pair's object side has no box geom or the placement fails.
        """
        cols = self.robot_cols if cols is None else cols
        boxes = self._object_boxes(pair)
        if not boxes:
            return None
        geo = self.geo
        self.proj.evaluate(q)
        b_obj, _p_obj, b_rob, p_rob = self._contact_points(pair)
        l_rob = geo.to_local(b_rob, p_rob)
        obj = np.zeros(self.nv)
        obj[self.object_cols] = desired[self.object_cols]
        target = self._face_point(
            rng,
            boxes,
            b_obj,
            obj,
            float(self.cone_cos[pair]),
            float(self._robot_reach[pair]),
            reach=self._reach[pair],
            robot_point=l_rob,
        )
        if target is None:
            return None
        pinned = self._pin_point(q, b_rob, l_rob, target, cols)
        reach = self._reach[pair]
        chain = self.chain_cols(pair, cols)
        if pinned is None and reach is not None and len(chain):
            # from the node's posture the body's chain ran into its limits: start again
            # from the sampled posture of the chain that comes nearest the point
            q_far = self.blend(q, reach.qpos[reach.nearest(l_rob, target)], chain)
            pinned = self._pin_point(q_far, b_rob, l_rob, target, cols)
        if pinned is None:
            return None
        q = pinned
        # the pinned point is the robot's nearest one from where it started, which after
        # the turn to reach the face may be inside the object: pin the deepest point instead
        for _ in range(2):
            phi = self.proj.evaluate(q)
            if phi[pair] > -2.0 * self.contact_tol:
                break
            local = geo.to_local(b_rob, self._contact_points(pair)[3])
            pinned = self._pin_point(q, b_rob, local, target, cols)
            if pinned is None:
                return None
            q = pinned
        # the pinned point reached the surface point; now settle the contact itself (some
        # other point of the robot body may be the nearest one there), lifting the robot
        # off any apart body it reached on the way (a finger low on a face meets the table)
        settled = self._settle(q, pair, cols)
        if settled is None:
            return None
        q = settled
        # over every robot column: a held contact that closes at the end joins the set,
        # and its row is constant over `cols` alone
        pr = self.proj.project(
            q, (pair,), (), self.robot_cols, step_cap=0.05, max_iter=15, through=True
        )
        return pr if pr.converged else None

    def _face_point(
        self,
        rng: np.random.Generator,
        boxes: list[int],
        body: int,
        motion: np.ndarray,
        cone_cos: float,
        clearance: float = 0.0,
        per_face: int = 4,
        reach: Reach | None = None,
        robot_point: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """A world point just outside a face of one of the object's box geoms, drawn among
        `per_face` points per face by how well the face's inward normal admits the
        velocity the object motion `motion` (nv,) gives that point: likeliest inside the
        contact cone (cos >= cone_cos), never where the motion pulls. Points inside
        another box (where two boxes join) are skipped; points nearer than `clearance`
        [m] to a static box (a table, an obstacle) are less likely, as the robot body
        that touches there would meet it, and so are points the robot body's point
        `robot_point` (in its frame) is not seen to reach (`_reach_clouds`), in proportion to
        how far out. None if no point pushes."""
        geo, m = self.geo, self.model
        c0 = geo.data.xpos[body]
        # the point velocity of a rigid body is affine in the point: four Jacobians give it
        v0 = geo.point_jacobian(body, c0) @ motion
        A = np.stack([geo.point_jacobian(body, c0 + e) @ motion - v0 for e in np.eye(3)], axis=1)
        frames = [
            (geo.data.geom_xpos[g], geo.data.geom_xmat[g].reshape(3, 3), m.geom_size[g])
            for g in boxes
        ]
        # per box, its six faces in the order +x, -x, +y, -y, +z, -z, `per_face` points each
        # (one draw for all of them: the same numbers as one draw per face)
        u = rng.uniform(-0.8, 0.8, size=(len(frames), 6, per_face, 3))
        pts, normals = [], []
        for (c, R, size), ub in zip(frames, u, strict=True):
            local = ub * size
            local[_FACE_ROWS, :, _FACE_AXES] = (_FACE_SIGNS * (size[_FACE_AXES] + self.offset))[
                :, None
            ]
            pts.append(c + local.reshape(-1, 3) @ R.T)
            normals.append(np.repeat((R[:, _FACE_AXES] * _FACE_SIGNS).T, per_face, axis=0))
        P, N = np.concatenate(pts), np.concatenate(normals)
        V = v0 + (P - c0) @ A.T
        vn = np.linalg.norm(V, axis=1)
        score = np.where(vn > 1e-12, -np.sum(N * V, axis=1) / np.maximum(vn, 1e-12), 0.0)
        for c, R, size in frames:
            inside = np.all(np.abs((P - c) @ R) < size, axis=1)
            score[inside] = 0.0
        w = np.maximum(score, 0.0) ** 2 * np.where(score >= cone_cos, 1.0, 0.1)
        # the points that push at all: the rest weigh nothing whatever follows
        keep = np.flatnonzero(w > 0.0)
        if not len(keep):
            return None
        P, w = P[keep], w[keep]
        if clearance > 0.0 and self._static_boxes:
            gap = np.full(len(P), np.inf)
            for g in self._static_boxes:
                R = geo.data.geom_xmat[g].reshape(3, 3)
                out = np.maximum(np.abs((P - geo.data.geom_xpos[g]) @ R) - m.geom_size[g], 0.0)
                gap = np.minimum(gap, np.linalg.norm(out, axis=1))
            w *= np.clip(gap / clearance, 0.05, 1.0) ** 2
        if reach is not None and robot_point is not None:
            # how many sample spacings beyond the nearest sampled position of the point:
            # the pins that failed on the cube were a median of 2 out, those that
            # converged 1.2
            # squared distances by |p|^2 + |r|^2 - 2 p.r: one matrix product, not a
            # (points, samples, 3) array (that took half of this function's time)
            R = reach.points(robot_point)
            d2 = np.min(np.einsum("kj,kj->k", R, R)[None, :] - 2.0 * (P @ R.T), axis=1)
            d2 += np.einsum("pj,pj->p", P, P)
            out = np.sqrt(np.maximum(d2, 0.0)) / reach.spacing
            within = np.exp(-2.0 * np.maximum(out - 1.0, 0.0) ** 2)
            if not np.any((within > 0.01) & (w > 0)):
                return None  # no point that pushes is within the body's reach
            w *= within
        if w.sum() <= 0:
            return None
        return P[int(rng.choice(len(P), p=w / w.sum()))]

    def _pin_point(
        self,
        q: np.ndarray,
        body: int,
        local: np.ndarray,
        target: np.ndarray,
        cols: np.ndarray,
        iters: int = 30,
    ) -> np.ndarray | None:
        """Inverse kinematics of one robot point: the columns `cols` moved (least W-norm
        Newton steps, capped, within limits) until the point `local` of `body` is at the
        world point `target`. Kinematics only, no distance query; None if it fails."""
        geo = self.geo
        winv = 1.0 / self.weights[cols]
        w = self.weights[cols]
        jac = np.zeros((3, self.nv))
        dq = np.zeros(self.nv)
        q = q.copy()
        for _ in range(iters):
            geo.set_qpos(q)
            x = geo.to_world(body, local)
            h = x - target
            hx, hy, hz = h.tolist()
            if max(abs(hx), abs(hy), abs(hz)) < 1e-5:
                return q
            J = geo.point_jacobian(body, x, jac)[:, cols]
            JW = J * winv
            y = solve3(JW @ J.T, hx, hy, hz)
            if y is None:
                return None
            step = -(JW.T @ y)
            nrm = math.sqrt(float(step @ (step * w)))
            if nrm > 0.5:
                step *= 0.5 / nrm
            dq[cols] = step
            q = self.proj.clip(geo.integrate(q, dq))
        return None

    def _settle(
        self, q: np.ndarray, pair: int, cols: np.ndarray, iters: int = 16
    ) -> np.ndarray | None:
        """Newton steps over the columns `cols` holding `pair` at the contact offset,
        every apart pair closer than a margin at that margin and every other contact pair
        that has sunk in at the contact offset (least W-norm, capped). None when it is
        still far off after a few steps."""
        winv = 1.0 / self.weights[cols]
        margin = 4.0 * self.contact_tol
        # only rows the robot's coordinates can mend (not the object against an obstacle)
        apart = self.proj.apart & self.robot_pair
        contact = ~self.proj.apart & self.robot_pair
        first = 0.0  # the worst residual at the first evaluation
        for it in range(iters):
            phi = self.proj.evaluate(q)
            close = np.flatnonzero(apart & (phi < margin)).tolist()
            deep = np.flatnonzero(contact & (phi < 0.0)).tolist()  # other contacts sunk in
            deep = [j for j in deep if j != pair]
            close += deep
            h = [phi[pair] - self.offset] + [
                phi[j] - (self.offset if j in deep else margin) for j in close
            ]
            worst = max(abs(v) for v in h)
            if worst < 1e-6:
                break
            # not closing in: a placement is cheap to give up. From the fourth evaluation
            # on, a residual above 0.7 of the first gives up: of 466 settles that failed
            # (T-block, 12 seeds) 397 were so by then, of 710 that settled 41. T-block,
            # fresh seeds 6600-6695, 30 s, side by side: time ratio 0.90 (90 % bootstrap
            # 0.81-0.99), evaluations 0.89; the cube, seeds 6600-6623: 0.995, 0.97
            if it == 0:
                first = worst
            elif it >= 3 and worst > max(0.7 * first, 5.0 * self.contact_tol):
                return None
            if it >= 8 and worst > 5.0 * self.contact_tol:
                return None
            J = np.array([self.geo.gradient(i)[cols] for i in [pair, *close]])
            JW = J * winv
            try:
                y = solve_psd(JW @ J.T, h)
            except np.linalg.LinAlgError:
                break
            step = -(JW.T @ y)
            nrm = math.sqrt(float(step @ (step / winv)))
            if nrm > 0.15:
                step *= 0.15 / nrm
            dq = np.zeros(self.nv)
            dq[cols] = step
            q = self.proj.clip(self.geo.integrate(q, dq))
        return q

    def object_clearance(self, q: np.ndarray) -> float:
        """Smallest gap [m] between the object at q's pose and what never moves (the
        obstacles it must stay apart from); inf where there is nothing of the kind. Gaps
        beyond twice `guide_clearance` (and 1 cm) read as that cut-off."""
        if self._fixed_geo is None:
            return math.inf
        return float(self._fixed_geo.min_gap(q))

    def random_object_pose(self, rng: np.random.Generator, base: np.ndarray) -> np.ndarray:
        """base with only its object coordinates drawn uniformly within their limits."""
        return self.with_object_of(base, self.random_config(rng, base))

    def object_step(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """q moved by the object part of the tangent vector dq (robot held)."""
        d = np.zeros(self.nv)
        d[self.object_cols] = dq[self.object_cols]
        return self.geo.integrate(q, d)

    def free_cols(self, held: tuple[int, ...] | list[int]) -> np.ndarray:
        """The robot's columns that move none of the `held` contacts' robot bodies: a
        new contact placed with these keeps the held ones where they are (the other
        fingers of a hand; none for an arm holding a contact with its hand)."""
        if not len(held):
            return self.robot_cols
        busy = np.any(self._moves_body[list(held)], axis=0)
        return self.robot_cols[~busy[self.robot_cols]]

    def moved_by(self, pair: int, cols: np.ndarray) -> bool:
        """Whether some of the columns `cols` move the robot body of contact `pair`."""
        return bool(np.any(self._moves_body[pair][cols]))

    def can_pin(self, pair: int, cols: np.ndarray) -> bool:
        """Whether the columns `cols` can pin a point of the robot body of `pair` to a
        surface point: three equations need three of them that move the body. An arm
        holding the block with its link 6 has only joint 7 left for a new contact, and
        its pins failed every time (T-block seed 3005: 960 of 1509 pins, with one column)."""
        return len(self.chain_cols(pair, cols)) >= 3

    def chain_cols(self, pair: int, cols: np.ndarray) -> np.ndarray:
        """Those of the columns `cols` that move the robot body of contact `pair`."""
        return cols[self._moves_body[pair][cols]]

    def blend(self, q: np.ndarray, source: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """q with the coordinates of the columns `cols` (hinges and slides) from source."""
        out = q.copy()
        qa = self._q_of_dof[cols]
        qa = qa[qa >= 0]
        out[qa] = source[qa]
        return out

    def perturb(
        self, rng: np.random.Generator, q: np.ndarray, spread: float, cols: np.ndarray | None = None
    ) -> np.ndarray:
        """q with its robot coordinates (or those of `cols`) moved by Gaussian noise of
        `spread`, within limits."""
        out = q.copy()
        for d in (self.robot_cols if cols is None else cols).tolist():
            qa = self._q_of_dof[d]
            if qa >= 0:
                out[qa] += rng.normal(0.0, spread)
        return self.proj.clip(out)

    def with_object_of(self, q: np.ndarray, source: np.ndarray) -> np.ndarray:
        """q with the passive (object) coordinates copied from source."""
        out = q.copy()
        out[self._object_q] = source[self._object_q]
        return out

    def object_key(self, q: np.ndarray) -> bytes:
        """The object's pose at q as bytes (rounded to 1e-9): equal keys, the same pose."""
        return np.round(q[self._object_q], 9).tobytes()

    def project(
        self,
        q: np.ndarray,
        active: tuple[int, ...],
        *,
        object_free: bool,
        max_iter: int = 40,
    ) -> Projection:
        """Project an ambient configuration onto a sampled stratum (targets, not paths)."""
        cols = self.all_cols if object_free else self.robot_cols
        return self.proj.project(q, active, (), cols, step_cap=0.5, max_iter=max_iter, through=True)

    def state_at(self, q: np.ndarray) -> State:
        """The state of a configuration with its active set evaluated (no anchors)."""
        phi = self.proj.evaluate(q)
        active: set[int] = set()
        self.proj.join(phi, active)
        anchors = self.proj.record_anchors(active, ())
        key = tuple(sorted(active))
        return State(q.copy(), key, anchors, self.faces_kept((), key) or ())

    def faces_at(
        self, q: np.ndarray, active: tuple[int, ...] | list[int]
    ) -> tuple[tuple[int, int], ...]:
        """The faces each keep_face pair of `active` lies on at q (evaluated there only
        where some pair keeps its face); () where none does."""
        if not self._keep_face:
            return ()
        self.proj.evaluate(q)
        return self.faces_kept((), active) or ()

    def faces_kept(
        self, before: tuple[tuple[int, int], ...], active: tuple[int, ...] | list[int]
    ) -> tuple[tuple[int, int], ...] | None:
        """The faces each held keep_face pair of `active` has stayed on, at the geometry's
        current configuration: the faces its object point lies on now, intersected with
        those of `before` where it was held already. None when one has run out (the
        contact has moved onto another face: that is a break and a make)."""
        if not self._keep_face:
            return ()
        old = dict(before)
        out: list[tuple[int, int]] = []
        geo = self.geo
        for i in active:
            kept = self._keep_face.get(i)
            if kept is None:
                continue
            body, faces = kept
            p1, p2, _n = geo.witness(i)
            on = face_mask(
                faces, geo.to_local(body, p2 if self.object_side[i] == 2 else p1), self.contact_tol
            )
            # only the faces it can push on: a contact on the top of a planar block keeps
            # the faces it had (none where it was made there) and may not carry the top
            # from one side to another. With the top counted, the hand's contact (along
            # the T's top edge nearly everywhere) passed over it from side to side. A
            # point on no face at all runs out, as `strat check` (rule 10) has it
            pushed = on & self._push_planes[i]
            if on and not pushed:
                if i in old:
                    out.append((i, old[i]))
                continue
            on = pushed
            if i in old:
                on &= old[i]
            if on == 0:
                return None
            out.append((i, on))
        return tuple(out)

    def gaps(self, q: np.ndarray) -> np.ndarray:
        """Every pair's phi at q, a copy."""
        return self.proj.evaluate(q)

    def in_collision(self, q: np.ndarray) -> list[tuple[int, float]]:
        """Pairs that penetrate (contact pairs) or touch (apart pairs) at q, with their phi."""
        phi = self.proj.evaluate(q)
        bad = []
        for i, p in enumerate(self.pairs):
            if (p.contact and phi[i] < -self.contact_tol) or (not p.contact and phi[i] <= 0):
                bad.append((i, float(phi[i])))
        return bad

    # ---------------------------------------------------------------- moves
    def make(self, state: State, pair: int) -> Segment:
        """Close the gap of `pair` while holding the current contacts, object held still.

        A capped, recorded projection onto A + {pair}; the result is labelled by the
        set reached, so several contacts may be made at once.
        """
        cols = self.robot_cols
        active = tuple(sorted(set(state.active) | {pair}))
        pr = self.proj.project(
            state.q, active, state.anchors, cols, step_cap=self.cfg.step, max_iter=40, record=True
        )
        if not pr.converged:
            return Segment((), "projection")
        relabelled = self._relabel_path(pr.path[:-1], pr.anchors, "make", state.faces)
        if relabelled is None:
            return Segment((), "face")
        wps, held_faces = relabelled
        self.proj.evaluate(pr.q)
        faces = self.faces_kept(held_faces, pr.active)
        if faces is None:
            return Segment((), "face")
        final = Waypoint(State(pr.q, pr.active, pr.anchors, faces), "make")
        return Segment(wps + (final,), "contact")

    def _relabel_path(
        self,
        path: tuple[np.ndarray, ...],
        held: tuple[Anchor, ...],
        move: str,
        faces: tuple[tuple[int, int], ...],
    ) -> tuple[tuple[Waypoint, ...], tuple[tuple[int, int], ...]] | None:
        """Waypoints for intermediate iterates, each labelled by its own active set; a
        sticking contact carries the anchor it was pinned by (recorded where it closed),
        a contact that keeps its face the faces it has kept from `faces` on (None where
        one moves onto another face); also the faces kept at the last iterate."""
        out = []
        for q in path:
            s = self.state_at(q)
            anchors = tuple(a for a in held if a.pair in s.active)
            kept = self.faces_kept(faces, s.active)
            if kept is None:
                return None
            faces = kept
            out.append(Waypoint(State(q, s.active, anchors, faces), move))
        return tuple(out), faces

    def break_contact(self, state: State, pair: int) -> Segment:
        """Open the gap of `pair` while holding the other contacts, object held still."""
        cfg = self.cfg
        rest = tuple(i for i in state.active if i != pair)
        anchors = tuple(a for a in state.anchors if a.pair != pair)
        pin = state.anchor_of(pair)
        cols = self.robot_cols
        winv = 1.0 / self.weights[cols]
        q = state.q.copy()
        phi = self.proj.evaluate(q)
        # the gap opens to the approach's standoff, not to a few tolerances: from 3 mm the
        # next approach often could not leave the object's side (the hand wedged between
        # block, table and obstacle). T-block, fresh seeds 6700-6895, 30 s, side by side:
        # evaluations 0.960 (90 % bootstrap 0.90-1.02); the cube, seeds 6700-6723: 0.916
        goal_gap = max(3.0 * self.contact_tol, cfg.standoff)
        wps: list[Waypoint] = []
        opened = False  # the pair's gap has been above contact_tol on the way
        faces = state.faces
        for _ in range(20):
            g = self.geo.gradient(pair)[cols]
            rows = stack_rows(self.geo, rest, anchors, cols, self.offset)
            J = rows.J
            lifting = pin is not None and phi[pair] <= self.contact_tol
            if lifting and pin is not None:
                # a sticking contact lets go by lifting off its point: while it is still
                # in contact its recorded points must not slide apart
                J = np.vstack([J, self._slip_rows(pair, pin, cols)])
            P = tangent_projector(J, winv)
            if P is None:
                return Segment(tuple(wps), "licq")
            d = P @ (winv * g)  # steepest ascent of phi_pair within the remaining stratum
            rate = float(g @ d)
            if rate <= 1e-12:
                return Segment(tuple(wps), "stuck")
            need = max(goal_gap - phi[pair], 0.0) + 0.5 * self.contact_tol
            d *= need / rate
            nrm = math.sqrt(float(d @ (d / winv)))
            # a sticking contact leaves its point in one longer step: in steps of `step` a
            # fingertip rose a fraction of a millimetre each, still labelled held, and its
            # recorded points drifted apart past contact_tol (3 of 24 cube plans failed
            # strat check there); the step's midpoint is still checked
            cap = _LIFT_STEPS * cfg.step if lifting else cfg.step
            if nrm > cap:
                d *= cap / nrm
            dq = np.zeros(self.nv)
            dq[cols] = d
            q1, phi1, reason = self.proj.advance(q, phi, dq, set(rest))
            if reason:
                return Segment(tuple(wps), reason)
            pr = self.proj.project(
                q1, rest, anchors, cols, step_cap=cfg.step, max_iter=10, release=pair, phi0=phi1
            )
            if not pr.converged:
                return Segment(tuple(wps), "projection")
            mids = self._refine(q, pr.q, phi, rest, anchors, cols, release=pair)
            if mids is None:
                return Segment(tuple(wps), "midpoint")
            # each midpoint labelled by its own gap; a contact that touches again once it
            # has opened is no break (a plan labelled it apart at 0.75 mm): end before it
            step_wps = []
            step_faces = faces
            for qm in mids:
                gap = self.proj.evaluate(qm)[pair]
                if opened and gap <= self.contact_tol:
                    self.proj.evaluate(q)
                    return Segment(tuple(wps), "midpoint")
                held = gap <= self.contact_tol
                if held and pin is not None and self._pin_apart(pin):
                    # still touching but its points already apart: no label fits (a
                    # fingertip sunk below the surface, lifting along the normal)
                    self.proj.evaluate(q)
                    return Segment(tuple(wps), "midpoint")
                opened = opened or not held
                lab = tuple(sorted(set(rest) | ({pair} if held else set())))
                anc = anchors + tuple(a for a in state.anchors if a.pair == pair and held)
                kept = self.faces_kept(step_faces, lab)
                if kept is None:
                    self.proj.evaluate(q)
                    return Segment(tuple(wps), "face")
                step_faces = kept
                step_wps.append(Waypoint(State(qm, lab, anc, step_faces), "break"))
            phi_end = self.proj.evaluate(pr.q)
            if phi_end[pair] <= self.contact_tol and (
                opened or (pin is not None and self._pin_apart(pin))
            ):
                self.proj.evaluate(q)
                return Segment(tuple(wps), "midpoint")
            act = set(pr.active)
            if phi_end[pair] > self.contact_tol:
                act.discard(pair)
            else:
                act.add(pair)
            kept = self.faces_kept(step_faces, tuple(sorted(act)))
            if kept is None:
                self.proj.evaluate(q)
                return Segment(tuple(wps), "face")
            faces = kept
            opened = opened or pair not in act
            wps.extend(step_wps)
            q = pr.q
            phi = phi_end
            anchors_now = tuple(a for a in pr.anchors if a.pair in act) + tuple(
                a for a in state.anchors if a.pair == pair and pair in act
            )
            wps.append(Waypoint(State(q.copy(), tuple(sorted(act)), anchors_now, faces), "break"))
            if pair not in act and phi[pair] >= goal_gap:
                return Segment(tuple(wps), "broken")
        return Segment(tuple(wps), "stuck")

    def _pin_apart(self, anchor: Anchor) -> bool:
        """Whether a sticking anchor's recorded points are more than contact_tol apart at
        the geometry's current state (`strat check` refuses such a contact labelled held)."""
        geo = self.geo
        b1, b2 = int(geo.body1[anchor.pair]), int(geo.body2[anchor.pair])
        h = geo.to_world(b1, anchor.local1) - geo.to_world(b2, anchor.local2)
        return float(np.sqrt(h @ h)) > 0.99 * self.contact_tol

    def _slip_rows(self, pair: int, anchor: Anchor, cols: np.ndarray) -> np.ndarray:
        """(<= 2, len(cols)): the velocity of a sticking pair's recorded points apart from
        each other across its normal (the slip a lift-off must not have); a row the
        coordinates cannot change (across a planar task's plane) is left out."""
        _h, J = pin_rows(self.geo, anchor, cols)
        _p1, _p2, n = self.geo.witness(pair)
        rows = np.linalg.svd(n[None, :])[2][1:] @ J  # two unit vectors across the normal
        return rows[np.abs(rows).max(axis=1) > 1e-9 * max(1.0, float(np.abs(J).max()))]

    def within(
        self,
        state: State,
        target: np.ndarray,
        *,
        max_steps: int,
        object_free: bool | None = None,
        drive_object: bool = False,
        avoid: np.ndarray | None = None,
        glide: np.ndarray | None = None,
    ) -> Segment:
        """Trace a discrete geodesic in the current stratum toward `target`.

        Each step moves along the W-orthogonal projection of the direction to the target
        onto ker J_A, is projected back onto the stratum, and is checked: inactive gaps
        (a contact that closes ends the segment, relabelled), the contact cone, the joint
        limits and progress. The object's coordinates are free only when the
        minimum-contact rule holds.

        Args:
            state: where the segment starts.
            target: (nq,) configuration to move toward.
            max_steps: step cap.
            object_free: hold the object still even where the rule would let it move
                (False), or follow the rule (None).
            drive_object: steer by the object's coordinates alone; the robot moves only
                as the held contacts require (a push).
            avoid: (npairs,) bool, contact pairs that must not close on this segment
                (it stops short of them, ending "apart").
            glide: (npairs,) bool, contact pairs the segment slides along where it comes
                near them, as it does along `avoid`'s, but that may close (relabelled).
        """
        cfg = self.cfg
        active, anchors = state.active, state.anchors
        cols = self.cols_for(
            active,
            object_free=None if object_free is None else (object_free and self.supported(active)),
        )
        steer = np.ones(len(cols))
        if drive_object:
            steer = self._is_object_col[cols].astype(float)
        object_free = len(cols) > len(self.robot_cols)
        winv = 1.0 / self.weights[cols]
        move = "within" if active else "free"
        # a push keeps the object's motion as asked and lets the robot take up what the
        # contacts require: the object's coordinates weigh far more in that projection
        steer_winv = winv * np.where(self._is_object_col[cols], 1e-3, 1.0) if drive_object else winv
        push_winv = None
        if drive_object:
            push_winv = 1.0 / self.weights
            push_winv[self.object_cols] *= 1e-3
        slide_avoid = avoid
        if glide is not None:
            slide_avoid = glide if avoid is None else glide | avoid
        q = state.q.copy()
        phi = self.proj.evaluate(q)
        faces = state.faces
        wps: list[Waypoint] = []
        dist = self._steer_dist(q, target, drive_object)
        for _ in range(max_steps):
            if self.goal.reached(q, active) and (
                wps or not self.goal.reached(state.q, state.active)
            ):
                return Segment(tuple(wps), "goal")
            delta = self.difference(q, target)[cols] * steer
            rows = stack_rows(self.geo, active, anchors, cols, self.offset)
            P = tangent_projector(rows.J, steer_winv)
            if P is None:
                return Segment(tuple(wps), "licq")
            cone = self._cone_data(active) if object_free else None
            points = self._cone_points(cone) if cone else []
            if not (drive_object and cone):  # a push chooses its own step below
                d = self._slide(
                    rows.J, phi, P @ delta, delta, cols, steer_winv, active, slide_avoid
                )
            else:
                # an object motion near the asked one that every contact cone admits and
                # that slides along the obstacles it touches; the robot follows it
                d_obj = self._push_direction(cone, delta, cols, phi)
                if d_obj is None:
                    return Segment(tuple(wps), "cone")
                d = P @ d_obj
                want = d_obj
                if cfg.push_follows:
                    # a surface held on the way (the table under the hand) bends the
                    # followed motion least: the slide projects it, not the object motion
                    # alone, which would throw the following away near such a surface
                    d = want = self._follow(d, active, cols, winv)
                d = self._slide(rows.J, phi, d, want, cols, steer_winv, active, slide_avoid)
            nrm = math.sqrt(float(d @ (d / winv)))
            if nrm < 1e-3 * cfg.step:
                return Segment(tuple(wps), "reached" if dist < cfg.step else "stuck")
            cap = cfg.step if object_free else self._free_step(phi, d / nrm, cols)
            if nrm > cap:
                d *= cap / nrm
            dq = np.zeros(self.nv)
            dq[cols] = d
            # with contacts held the projection below moves the step's end and `_refine`
            # checks the midpoint of the step as projected: advance's own check of the
            # unprojected midpoint cost an evaluation for nothing (T-block, fresh seeds
            # 7930-8025, 30 s, side by side: evaluations 0.939, 90 % bootstrap 0.88-1.00)
            q1, phi1, reason = self.proj.advance(
                q, phi, dq, set(active), avoid=avoid, midpoint=not active
            )
            if reason:
                return Segment(tuple(wps), reason)
            # the correction back onto the stratum is small: its iterates are not checked
            # one by one, its end is (labelled, refused in penetration) and the whole
            # step's midpoint is refined below
            pr = self.proj.project(
                q1,
                active,
                anchors,
                cols,
                step_cap=cfg.step,
                max_iter=10,
                phi0=phi1,
                winv=push_winv,
                through=True,
                hold_apart=cfg.hold_apart,
            )
            if not pr.converged:
                return Segment(tuple(wps), "projection")
            if not self.proj.within_limits(pr.q):
                return Segment(tuple(wps), "limit")
            step = self.difference(q, pr.q)
            if cone is not None and not self._cone_ok(cone, step):
                return Segment(tuple(wps), "cone")
            new_dist = self._steer_dist(pr.q, target, drive_object)
            # progress: a twentieth of the step, or of the object's part of it in a push
            # (a fingertip's joints turn 0.02 rad while the cube's surface moves a
            # millimetre: against the whole step every cube push had ended "stuck"); in a
            # push, of the object's part of the step asked, not of the one `advance` cut
            # short: against the latter, a push wedging the block on an obstacle went on
            # for 30 steps of a hundredth of the step each
            oc = self.object_cols
            gain = 0.05 * (_wnorm(dq[oc], self.weights[oc]) if drive_object else cfg.step)
            if (new_dist > dist - gain or new_dist >= dist) and pr.active == active:
                return Segment(tuple(wps), "stuck")
            # a free step the projection left where advance put it had its midpoint checked
            mids = (
                []
                if not active and np.array_equal(pr.q, q1)
                else self._refine(q, pr.q, phi, active, anchors, cols, winv=push_winv)
            )
            if mids is None:
                return Segment(tuple(wps), "midpoint")
            # a contact that keeps its face: checked at the midpoints and the step's end
            keeps = any(i in self._keep_face for i in (*active, *pr.active))
            kept: tuple[tuple[int, int], ...] | None = faces
            mid_faces: list[tuple[tuple[int, int], ...]] = []
            for qm in mids:
                if keeps and kept is not None:
                    self.proj.evaluate(qm)
                    kept = self.faces_kept(kept, active)
                if kept is not None:
                    mid_faces.append(kept)
            phi = self.proj.evaluate(pr.q)
            if keeps and kept is not None:
                kept = self.faces_kept(kept, pr.active)
            if kept is None:
                self.proj.evaluate(q)
                return Segment(tuple(wps), "face")
            if points and not self._cone_finite_ok(points):
                self.proj.evaluate(q)
                return Segment(tuple(wps), "cone")
            if points and mids and not self._pieces_in_cones([q, *mids, pr.q], active):
                self.proj.evaluate(q)
                return Segment(tuple(wps), "cone")
            q, dist = pr.q, new_dist
            ev = "make" if len(pr.active) > len(active) else move
            wps.extend(
                Waypoint(State(qm, active, anchors, f), move)
                for qm, f in zip(mids, mid_faces, strict=True)
            )
            faces = kept
            wps.append(Waypoint(State(q.copy(), pr.active, pr.anchors, faces), ev))
            if pr.active != active:
                return Segment(tuple(wps), "contact")
        return Segment(tuple(wps), "steps")

    def _follow(
        self, d: np.ndarray, active: tuple[int, ...], cols: np.ndarray, winv: np.ndarray
    ) -> np.ndarray:
        """The push step d (over `cols`) with its robot part replaced by the least
        W-norm robot motion that moves each held contact's robot point as its object
        point moves (no slip): the contact stays where it was made on the object, and
        does not slide off its face while the object turns."""
        geo = self.geo
        oc = self._is_object_col[cols]
        rc = ~oc
        if not rc.any():
            return d
        A_rows, b_rows = [], []
        for i in active:
            if not self.support[i] or not self.object_side[i]:
                continue
            b_obj, p_obj, b_rob, p_rob = self._contact_points(i)
            rel = geo.point_jacobian(b_rob, p_rob)[:, cols]
            rel -= geo.point_jacobian(b_obj, p_obj)[:, cols]
            A_rows.append(rel[:, rc])
            b_rows.append(-(rel[:, oc] @ d[oc]))
        if not A_rows:
            return d
        A, b = np.vstack(A_rows), np.concatenate(b_rows)
        AW = A * winv[rc]
        try:
            y = solve_psd(AW @ A.T, b)
        except np.linalg.LinAlgError:
            return d
        out = d.copy()
        out[rc] = AW.T @ y
        return out

    def _free_step(self, phi: np.ndarray, u: np.ndarray, cols: np.ndarray) -> float:
        """Length of a step of the robot alone along the unit direction u (over `cols`,
        W-norm): up to `free_stride` steps where no gap it can change could come within 5
        contact tolerances on the way (a gap changes by at most levers @ |dq|), else
        `step`. Such a step needs no midpoint check."""
        cfg = self.cfg
        levers = self.proj.levers
        if cfg.free_stride <= 1.0 or levers is None:
            return cfg.step
        rate = levers[:, cols] @ np.abs(u)
        moving = rate > 1e-12
        longest = cfg.free_stride * cfg.step
        if np.any(moving):
            room = phi[moving] - 5.0 * self.contact_tol
            longest = min(longest, float(np.min(room / rate[moving])))
        return max(cfg.step, longest)

    def _refine(
        self,
        q0: np.ndarray,
        q1: np.ndarray,
        phi0: np.ndarray,
        active: tuple[int, ...],
        anchors: tuple[Anchor, ...],
        cols: np.ndarray,
        *,
        winv: np.ndarray | None = None,
        release: int = -1,
        depth: int = 2,
    ) -> list[np.ndarray] | None:
        """Configurations to put between q0 and q1 (both on the stratum of `active`) so
        that every piece has a free midpoint: the midpoint is projected onto the stratum
        and each half refined again, `depth` times at most. [] when the segment is fine
        as it is; None when it cannot be made so (the move ends there)."""
        if self.proj.segment_clear(q0, q1, phi0, active):
            return []
        if depth == 0:
            return None
        qm = self.geo.integrate(q0, 0.5 * self.difference(q0, q1))
        pr = self.proj.project(
            qm,
            active,
            anchors,
            cols,
            step_cap=self.cfg.step,
            max_iter=10,
            winv=winv,
            release=release,
            through=True,
        )
        if not pr.converged or set(pr.active) != set(active):
            return None
        phi_m = self.proj.evaluate(pr.q)
        left = self._refine(
            q0, pr.q, phi0, active, anchors, cols, winv=winv, release=release, depth=depth - 1
        )
        if left is None:
            return None
        right = self._refine(
            pr.q, q1, phi_m, active, anchors, cols, winv=winv, release=release, depth=depth - 1
        )
        if right is None:
            return None
        return [*left, pr.q, *right]

    def _slide(
        self,
        J: np.ndarray,
        phi: np.ndarray,
        d: np.ndarray,
        delta: np.ndarray,
        cols: np.ndarray,
        winv: np.ndarray,
        active: tuple[int, ...],
        avoid: np.ndarray | None,
    ) -> np.ndarray:
        """The step d with its approach to nearby surfaces that must stay apart removed.

        An apart pair (or an avoided contact pair) within a few tolerances whose gap the
        step would bring below `slide_gap` gets its gap held to first order: the move
        slides along that surface instead of stopping at it (a block along an obstacle, a
        hand along the table). Returns d unchanged when nothing is near or the rows are
        degenerate.
        """
        must = self.proj.apart if avoid is None else self.proj.apart | avoid
        if active:
            must = must.copy()
            must[list(active)] = False
        near = np.flatnonzero(must & (phi < 5.0 * self.contact_tol))
        if len(near) == 0:
            return d
        grads = {j: self.geo.gradient(j)[cols] for j in near.tolist()}
        held: list[int] = []
        w = self.weights[cols]
        for _ in range(2):
            # held: a surface the step (at its length) would bring nearer than slide_gap
            nrm = _wnorm(d, w)
            scale = min(1.0, self.cfg.step / nrm) if nrm > 0.0 else 1.0
            added = [
                j
                for j, g in grads.items()
                if j not in held
                and float(g @ d) < 0.0
                and phi[j] + scale * float(g @ d) < self.cfg.slide_gap
            ]
            if not added:
                break
            held += added
            P = tangent_projector(np.vstack([J, *(grads[j] for j in held)]), winv)
            if P is None:
                return d
            d = P @ delta
        return d

    def push_alignment(self, q: np.ndarray, active: tuple[int, ...], desired: np.ndarray) -> float:
        """How well contacts at q can push the object along `desired` (nv,).

        For each active object contact: the cosine between the desired velocity of the
        contact point on the object and the inward normal, minus the cosine of the cone's
        half-angle. The minimum over contacts is returned: positive means every contact's
        cone admits the motion.
        """
        self.proj.evaluate(q)
        obj = np.zeros(self.nv)
        obj[self.object_cols] = desired[self.object_cols]
        worst = np.inf
        for _i, J, n_in, cosa, *_ in self._cone_data(active):
            v = J @ obj
            vn = _norm(v)
            if vn < 1e-12:
                return -1.0
            worst = min(worst, float(v @ n_in) / vn - cosa)
        return float(worst) if np.isfinite(worst) else -1.0

    def _steer_dist(self, q: np.ndarray, target: np.ndarray, drive_object: bool) -> float:
        d = self.difference(q, target)
        if drive_object:
            c = self.object_cols
            return _wnorm(d[c], self.weights[c])
        return self.norm(d)

    # ------------------------------------------------------------------ cone
    def _cone_data(self, active: tuple[int, ...]) -> list[ConeRow]:
        """Per active contact on the object: (pair, J of its object contact point (3, nv),
        the 3-D inward normal (3,), cos of the cone half-angle, J of the object body's
        origin (3, nv), the object body, the contact point in the world (3,)).

        Every held contact on the object gets a row, about its 3-D normal as the paper
        states the cone: a hand resting on a block's top admits no sideways push."""
        out = []
        geo = self.geo
        for i in active:
            side = self.object_side[i]
            if side == 0:
                continue
            p1, p2, n = geo.witness(i)
            if side == 2:
                body, p_o, n_in = int(geo.body2[i]), p2, n  # normal from robot (1) into object (2)
            else:
                body, p_o, n_in = int(geo.body1[i]), p1, -n
            J = geo.point_jacobian(body, p_o)
            com = geo.data.xpos[body].copy()
            Jc = geo.point_jacobian(body, com)
            out.append((i, J, n_in, self.cone_cos[i], Jc, body, p_o))
        return out

    def _cone_points(
        self, cone: list[ConeRow]
    ) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray, float]]:
        """Per cone row at the current state: (object body, the contact point in its
        frame, that point in the world, inward normal, cos of the half-angle)."""
        return [
            (body, self.geo.to_local(body, p_o), p_o, n_in, cosa)
            for _i, _J, n_in, cosa, _Jc, body, p_o in cone
        ]

    def _pieces_in_cones(self, qs: list[np.ndarray], active: tuple[int, ...]) -> bool:
        """The finite cone test on each piece of a refined step, each with the contact
        points and normals at its own start (as `strat check` takes them). Leaves the
        geometry at the last configuration."""
        for a, b in zip(qs, qs[1:], strict=False):
            self.proj.evaluate(a)
            pts = self._cone_points(self._cone_data(active))
            self.proj.evaluate(b)
            if pts and not self._cone_finite_ok(pts):
                return False
        return True

    def _cone_finite_ok(
        self, points: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, float]]
    ) -> bool:
        """The cone on the finite step just taken (the geometry at its end): the object's
        contact point moved within the cone of the normal at the start, as `strat check`
        sees it."""
        for body, local, p0, n_in, cosa in points:
            v = self.geo.to_world(body, local) - p0
            vn = _norm(v)
            if vn < 1e-9:
                continue
            if float(v @ n_in) < (cosa + 0.01) * vn:
                return False
        return True

    def _push_direction(
        self, cone: list[ConeRow], delta: np.ndarray, cols: np.ndarray, phi: np.ndarray
    ) -> np.ndarray | None:
        """The object motion (over `cols`, zero on the robot's) nearest the asked one
        `delta` that every contact cone admits with the check's margin and that does not
        close the gap to an obstacle the object is near. Candidates: the asked motion, it
        slid along those obstacles, both steered into the cones, and fixed directions
        around it; the admissible one most aligned with the asked motion (W metric) wins.
        None when none is admissible or none makes progress."""
        oc = self._is_object_col[cols]
        ob = self.object_cols
        w = self.weights[ob]
        want = delta[oc]
        size = _wnorm(want, w)
        if size < 1e-12:
            return None
        # obstacles within a few tolerances that only the object's motion can close
        near = np.flatnonzero(self.proj.apart & ~self.robot_pair & (phi < 5.0 * self.contact_tol))
        G = np.array([self.geo.gradient(j)[ob] for j in near.tolist()]).reshape(-1, len(ob))

        def slid(dd: np.ndarray) -> np.ndarray:
            if not len(G):
                return dd
            closing = G[G @ dd < 0.0]
            if not len(closing):
                return dd
            Gw = closing / w
            try:
                return dd - Gw.T @ solve_psd(Gw @ closing.T, closing @ dd)
            except np.linalg.LinAlgError:
                return dd

        def steered(dd: np.ndarray) -> np.ndarray:
            full = np.zeros(len(cols))
            full[oc] = dd
            return self._steer_into_cones(cone, full, cols)[oc]

        best, best_cos = None, 0.05
        wwant = w * want

        def consider(cands: list[np.ndarray]) -> None:
            # the admissible candidate most aligned with the asked motion, all at once
            nonlocal best, best_cos
            C = np.array(cands)
            n = np.sqrt(np.einsum("ij,ij->i", C * w, C))
            valid = n >= 1e-12
            cos = np.where(valid, C @ wwant, -np.inf) / np.where(valid, n * size, 1.0)
            ok = cos > best_cos
            if len(G) and ok.any():
                ok &= ~np.any(C @ G.T < -1e-9 * size, axis=1)
            if not ok.any():
                return
            idx = np.flatnonzero(ok)
            ok[idx] = self._cones_admit(cone, C[idx], margin=0.03)
            if ok.any():
                j = int(np.argmax(np.where(ok, cos, -np.inf)))
                best, best_cos = C[j] * (size / n[j]), float(cos[j])

        chain = [want, slid(want)]
        for _ in range(3):
            chain.append(steered(chain[-1]))
            chain.append(slid(chain[-1]))
        if self._mech is not None:
            # the twist the contacts can produce nearest the asked one, and it slid
            admitted = self._mech_nearest(cone, want)
            if admitted is not None:
                chain += [admitted, slid(admitted)]
        consider(chain)
        if best is None or best_cos < 0.9:
            # turn toward fixed directions around the asked motion, steered as well
            unit = want / size
            around = [unit + a * u for u in self._push_dirs / np.sqrt(w) for a in (0.5, 1.5)]
            consider(around)
            if best is None:
                consider([steered(c) for c in around])
        if best is None:
            return None
        out = np.zeros(len(cols))
        out[oc] = best
        return out

    def _steer_into_cones(
        self, cone: list[ConeRow], delta: np.ndarray, cols: np.ndarray
    ) -> np.ndarray:
        """The object motion nearest `delta` whose contact points move inside their cones.

        A contact whose contact-point velocity leaves its cone gets that velocity replaced
        by its projection onto the cone (a few degrees inside); the object motion is then
        corrected by the least W-norm change that produces those velocities. Contacts
        already inside are left alone.
        """
        oc = self._is_object_col[cols]
        d_obj = np.zeros(self.nv)
        d_obj[cols[oc]] = delta[oc]
        rows, rhs = [], []
        for _i, J, n_in, cosa, *_ in cone:
            v = J @ d_obj
            vn = _norm(v)
            if vn < 1e-12:
                continue
            a = float(v @ n_in)
            if a >= (cosa + 0.02) * vn:
                continue
            t = v - a * n_in
            tn = _norm(t)
            # aim further inside than the check's margin: the robot's follow-up moves the
            # contact point a little on the finite step
            alpha = max(math.acos(min(1.0, cosa + 0.06)), 0.0)
            if tn < 1e-12:
                continue
            axis = math.cos(alpha) * n_in + math.sin(alpha) * t / tn
            length = a * math.cos(alpha) + tn * math.sin(alpha)
            if length <= 0.0:
                return delta  # a pull: nothing inside the cone is near it
            rows.append(J[:, self.object_cols])
            rhs.append(length * axis - v)
        if not rows:
            return delta
        A = np.vstack(rows)  # (3m, k) contact-point velocities from object motion
        b = np.concatenate(rhs)
        winv = 1.0 / self.weights[self.object_cols]
        AW = A * winv
        corr = AW.T @ solve_psd(AW @ A.T, b, rtol=1e-10)
        out = delta.copy()
        out[oc] += corr
        return out

    def _cones_admit(self, cone: list[ConeRow], C: np.ndarray, margin: float) -> np.ndarray:
        """`_cone_ok` for many object motions at once: C (m, len(object_cols)); (m,) bool."""
        ob = self.object_cols
        moving = np.max(np.abs(C), axis=1) >= 1e-10
        if not cone:
            return ~moving
        ok = np.ones(len(C), dtype=bool)
        for _i, J, n_in, cosa, Jc, *_ in cone:
            V = C @ J[:, ob].T
            Vc = C @ Jc[:, ob].T
            vn = np.sqrt(np.einsum("ij,ij->i", V, V))
            vc = np.sqrt(np.einsum("ij,ij->i", Vc, Vc))
            ok &= (vn >= 0.1 * vc) & (vn >= 1e-9) & (V @ n_in >= (cosa + margin) * vn)
        if self._mech is not None and ok.any():
            idx = np.flatnonzero(ok & moving)
            ok[idx] = self._mech_admits(cone, C[idx])
        return ok | ~moving

    # ------------------------------------------------------------------ mechanics
    def _quasistatic(self) -> tuple[LimitSurface, float, np.ndarray, int]:
        """The limit surface of a planar object's underside (equal pressure on the points
        `support.underside_points` gives, the replay's own), the contacts' friction, the
        object columns of its x, y and yaw, and its body.

        Raises:
            PlanningError: the object is not planar (slides along x and y, a hinge about z).
        """
        m, geo = self.model, self.geo
        want: dict[tuple[float, ...], str] = {
            (1.0, 0.0, 0.0): "x",
            (0.0, 1.0, 0.0): "y",
            (0.0, 0.0, 1.0): "yaw",
        }
        cols: dict[str, int] = {}
        bodies = set()
        for j in range(m.njnt):
            dof = int(m.jnt_dofadr[j])
            if not self._is_object_col[dof]:
                continue
            kind = "yaw" if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE) else "xy"
            axis = tuple(float(a) for a in np.round(m.jnt_axis[j], 9))
            name = want.get(axis)
            if name is None or (kind == "yaw") != (name == "yaw"):
                break
            cols[name] = int(np.flatnonzero(self.object_cols == dof)[0])
            bodies.add(int(m.jnt_bodyid[j]))
        if sorted(cols) != ["x", "y", "yaw"] or len(bodies) != 1 or len(self.object_cols) != 3:
            raise PlanningError(
                f"{self.scene.task_path}: planner.mechanics: quasistatic models a planar "
                "object (passive slides along x and y and a hinge about z on one body); "
                "this task's passive joints are not that, so use mechanics: kinematic"
            )
        body = bodies.pop()
        geo.set_qpos(self.start_q)
        d = geo.data
        R, x = d.xmat[body].reshape(3, 3), d.xpos[body]
        geoms = [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) == body]
        under = underside_points(m, d, geoms, lowest_point(m, d, geoms))
        points = [(R.T @ (p - x))[:2] for p in under]
        order = np.array([cols["x"], cols["y"], cols["yaw"]], dtype=np.intp)
        ls = LimitSurface.of_support(np.array(points))
        return ls, float(self.scene.physics.contact_friction), order, body

    def _motion_cone(self, cone: list[ConeRow]) -> np.ndarray:
        """Generators (k, 3) of the object twists (vx, vy, omega) its held contacts can
        produce quasi-statically, at the geometry's current state."""
        assert self._mech is not None
        ls, mu, _order, body = self._mech
        pts, nrm = [], []
        for _i, _J, n_in, _cosa, _Jc, _body, p_o in cone:
            n2 = n_in[:2]
            size = _norm(n2)
            if size < 0.5:  # mostly vertical: no push in the plane
                continue
            pts.append(p_o[:2])
            nrm.append(n2 / size)
        if not pts:
            return np.zeros((0, 3))
        Rb = self.geo.data.xmat[body].reshape(3, 3)
        yaw = math.atan2(float(Rb[1, 0]), float(Rb[0, 0]))
        return motion_cone(np.array(pts), np.array(nrm), mu, ls, self.geo.data.xpos[body][:2], yaw)

    def _mech_admits(self, cone: list[ConeRow], C: np.ndarray) -> np.ndarray:
        """(m,) bool: which object motions C (m, len(object_cols)) the motion cone admits."""
        assert self._mech is not None
        ls, _mu, order, _body = self._mech
        gens = self._motion_cone(cone)
        return np.array([admits(gens, c[order], ls.radius, _MECH_TOL) for c in C], dtype=bool)

    def _mech_nearest(self, cone: list[ConeRow], want: np.ndarray) -> np.ndarray | None:
        """The object motion (over object_cols) the motion cone admits nearest `want`."""
        assert self._mech is not None
        ls, _mu, order, _body = self._mech
        twist = nearest_admitted(self._motion_cone(cone), want[order], ls.radius)
        if twist is None:
            return None
        out = np.zeros_like(want)
        out[order] = twist
        return out

    def _cone_ok(self, cone: list[ConeRow], step: np.ndarray, margin: float = 0.02) -> bool:
        """Push, never pull, and never turn the object about the contact point; `margin`
        is how far inside the cone (in cosine) the step must stay."""
        obj = np.zeros(self.nv)
        obj[self.object_cols] = step[self.object_cols]
        if float(np.max(np.abs(obj))) < 1e-10:
            return True  # the object stays: the robot rearranges itself
        if not cone:
            return False  # no held contact can push (a finger resting on top): it stays
        for _i, J, n_in, cosa, Jc, *_ in cone:
            v = J @ obj
            vn = _norm(v)
            vc = _norm(Jc @ obj)
            if vn < 0.1 * vc or vn < 1e-9:
                return False
            # a margin inside the cone: the step is checked to first order, the plan is
            # re-checked on the finite motion
            if float(v @ n_in) < (cosa + margin) * vn:
                return False
        if self._mech is not None:
            return bool(self._mech_admits(cone, step[self.object_cols][None, :])[0])
        return True


def _quat_log_batch(Q: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotation vectors (N, 3) of conj(Q_k) * q in Q_k's local frame (MuJoCo's convention)."""
    w1, v1 = Q[:, 0], Q[:, 1:]
    w2, v2 = q[0], q[1:]
    # r = conj(Q) * q
    rw = w1 * w2 + v1 @ v2
    rv = w1[:, None] * v2 - w2 * v1 - np.cross(v1, v2)
    sign = np.where(rw < 0, -1.0, 1.0)
    rw, rv = rw * sign, rv * sign[:, None]
    s = np.linalg.norm(rv, axis=1)
    ang = 2.0 * np.arctan2(s, rw)
    scale = np.where(s > 1e-12, ang / np.maximum(s, 1e-12), 2.0)
    return rv * scale[:, None]
