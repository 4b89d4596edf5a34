"""Placing a contact: where on the object a robot point may touch, and putting it there.

A touch draws a surface point of the object whose inward normal admits the motion asked
of the object, pins the robot's nearest point to it by inverse kinematics, and settles
the contact at the contact offset; an approach aims first at a pre-contact pose backed
off from it (`standoff`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial import cKDTree

from stratcli.config import PlannerConfig
from stratcli.distance import GEOM_BOX, Geometry, kinematics, witness_among
from stratcli.draws import pick
from stratcli.linalg import solve3, solve_psd
from stratcli.metric import Metric
from stratcli.projection import Projection, Projector
from stratcli.topology import Topology

__all__ = ["Reach", "Placement", "reach_clouds"]

# a box's six faces: the axis of each, its sign, and its row (+x, -x, +y, -y, +z, -z)
_FACE_AXES = np.repeat(np.arange(3), 2)
_FACE_SIGNS = np.tile([1.0, -1.0], 3)
_FACE_ROWS = np.arange(6)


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


def on_surface(geo: Geometry, boxes: list[int], X: np.ndarray, offset: float) -> np.ndarray:
    """(k,) bool: which world points X (k, 3) lie on the box geoms' surface, within two
    contact offsets outside one and inside none."""
    m = geo.model
    near = np.zeros(len(X), dtype=bool)
    inside = np.zeros(len(X), dtype=bool)
    for g in boxes:
        R = geo.data.geom_xmat[g].reshape(3, 3)
        local = np.abs((X - geo.data.geom_xpos[g]) @ R)
        size = m.geom_size[g]
        inside |= np.all(local < size, axis=1)
        near |= np.all(local <= size + 2.0 * offset + 1e-9, axis=1)
    return near & ~inside


def reach_clouds(topo: Topology, metric: Metric, samples: int = 512) -> list[Reach | None]:
    """Per contact pair between robot and object, where its robot body can be
    (`Reach`, from `samples` robot configurations drawn within the joint limits, a
    fixed draw); None for other pairs.

    A point of the body can be put at a surface point only if some sampled frame puts
    it within about the sampling's spacing: a fingertip's pad cannot reach the far side
    of the cube (`Placement._face_point`), and the sampled posture that comes nearest is where
    its inverse kinematics starts again when it fails from the node's (`Placement.place_contact`).
    """
    m = topo.model
    clouds: list[Reach | None] = [None] * len(topo.pairs)
    todo = [
        i
        for i, p in enumerate(topo.pairs)
        if p.contact and topo.object_side[i] and topo.robot_pair[i]
    ]
    if not todo:
        return clouds
    body = {i: topo.robot_side(i)[0] for i in todo}
    bodies = sorted(set(body.values()))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    qs = np.zeros((samples, topo.nq))
    xpos = np.zeros((samples, len(bodies), 3))
    xmat = np.zeros((samples, len(bodies), 3, 3))
    for k in range(samples):
        qs[k] = metric.random_config(rng, topo.start_q)
        kinematics(m, qs[k], d)
        xpos[k] = d.xpos[bodies]
        xmat[k] = d.xmat[bodies].reshape(-1, 3, 3)
    for i in todo:
        j = bodies.index(body[i])
        g = topo.robot_side(i)[1]
        local = topo.in_frame(body[i], g).mean(axis=0) if g else np.zeros(3)
        pts = xpos[:, j] + xmat[:, j] @ local
        # each sample's nearest other sample by a k-d tree: the same distances as
        # the all-pairs matrix, without its (K, K, 3) temporaries
        gap = cKDTree(pts).query(pts, k=2)[0][:, 1]
        clouds[i] = Reach(xpos[:, j].copy(), xmat[:, j].copy(), float(np.median(gap)), qs)
    return clouds


class Placement:
    """Contact placement on the object's box geoms, by pin and settle.

    Args:
        topo: the scene's topology.
        metric: its metric.
        proj: the space's projector (gaps, limits, projection).
        cfg: the planner's settings.
    """

    def __init__(self, topo: Topology, metric: Metric, proj: Projector, cfg: PlannerConfig):
        self.topo, self.metric, self.proj, self.cfg = topo, metric, proj, cfg
        self.geo: Geometry = proj.geo
        self.model = topo.model
        self.nq, self.nv = topo.nq, topo.nv
        self.pairs = topo.pairs
        self.start_q = topo.start_q
        self.robot_cols, self.object_cols = topo.robot_cols, topo.object_cols
        self.object_side, self.robot_pair = topo.object_side, topo.robot_pair
        self.cone_cos = topo.cone_cos
        self.weights = metric.weights
        self.contact_tol = cfg.contact_tol
        self.offset = 0.5 * cfg.contact_tol
        self._reach = reach_clouds(topo, metric)
        self._tips = [topo.tip_geom_pairs(i) for i in range(len(self.pairs))]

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
        return [g for g in geoms if int(self.model.geom_type[g]) == GEOM_BOX]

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
        b_obj, _p_obj, b_rob, p_rob = self.topo.contact_points(pair)
        tips = self._tips[pair]
        if tips:
            # a hand's locked fingers touch, not the housing behind them: pinned to a low
            # face, a point of the housing drives the fingers into what lies below, and
            # the settle lands on the object's edge, where the cone refuses the push
            # (docs/experiments/2026-12-25-fingers-not-housing.md)
            p1, p2 = witness_among(geo, tips)
            p_rob = p1 if self.object_side[pair] == 2 else p2
        l_rob = geo.to_local(b_rob, p_rob)
        obj = np.zeros(self.nv)
        obj[self.object_cols] = desired[self.object_cols]
        target = self._face_point(
            rng,
            boxes,
            b_obj,
            obj,
            float(self.cone_cos[pair]),
            float(self.topo.robot_reach[pair]),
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
            q_far = self.metric.blend(q, reach.qpos[reach.nearest(l_rob, target)], chain)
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
            local = geo.to_local(b_rob, self.topo.contact_points(pair)[3])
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
        partner: np.ndarray | None = None,
        partner_out: list[np.ndarray] | None = None,
    ) -> np.ndarray | None:
        """A world point just outside a face of one of the object's box geoms, drawn among
        `per_face` points per face by how well the face's inward normal admits the
        velocity the object motion `motion` (nv,) gives that point: likeliest inside the
        contact cone (cos >= cone_cos), never where the motion pulls. Points inside
        another box (where two boxes join) are skipped; points nearer than `clearance`
        [m] to a static box (a table, an obstacle) are less likely, as the robot body
        that touches there would meet it, and so are points the robot body's point
        `robot_point` (in its frame) is not seen to reach (`reach_clouds`), in proportion to
        how far out. With `partner` (a world vector: where a second point of the same
        rigid robot body lies from the first), only points with a second one on the
        object's surface at that distance along the face count, and the second is
        appended to `partner_out`. None if no point pushes."""
        geo, m = self.geo, self.model
        c0 = geo.data.xpos[body]
        # the point velocity of a rigid body is affine in the point: v0 + w x (p - c0)
        v0 = geo.point_jacobian(body, c0) @ motion
        wx, wy, wz = (geo.rotation_jacobian(body) @ motion).tolist()
        A = np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])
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
        P, w, N = P[keep], w[keep], N[keep]
        second = None
        if partner is not None:
            # the partner's point: the vector laid along each face, this way or the other
            along = partner[None, :] - (N @ partner)[:, None] * N
            size = np.linalg.norm(along, axis=1)
            along *= (float(np.sqrt(partner @ partner)) / np.maximum(size, 1e-12))[:, None]
            fwd, back = P + along, P - along
            on_fwd = on_surface(geo, boxes, fwd, self.offset)
            on_back = on_surface(geo, boxes, back, self.offset)
            second = np.where(on_fwd[:, None], fwd, back)
            w = np.where((size > 1e-6) & (on_fwd | on_back), w, 0.0)
        if clearance > 0.0 and self.topo.static_boxes:
            gap = np.full(len(P), np.inf)
            for g in self.topo.static_boxes:
                R = geo.data.geom_xmat[g].reshape(3, 3)
                out = np.maximum(np.abs((P - geo.data.geom_xpos[g]) @ R) - m.geom_size[g], 0.0)
                gap = np.minimum(gap, np.linalg.norm(out, axis=1))
            w *= np.clip(gap / clearance, 0.05, 1.0) ** 2
        if reach is not None and robot_point is not None:
            # how many sample spacings beyond the nearest sampled position of the point:
            # a pin fails more often the further out its point lies
            # (docs/experiments/2026-12-15-cube-regrasp.md)
            # squared distances by |p|^2 + |r|^2 - 2 p.r: one matrix product, not a
            # (points, samples, 3) array, which cost far more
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
        k = pick(rng, w / w.sum())
        if second is not None and partner_out is not None:
            partner_out.append(second[k])
        return P[k]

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
        self, q: np.ndarray, pair: int | tuple[int, ...], cols: np.ndarray, iters: int = 16
    ) -> np.ndarray | None:
        """Newton steps over the columns `cols` holding `pair` (or each of several) at the
        contact offset,
        every apart pair closer than a margin at that margin and every other contact pair
        that has sunk in at the contact offset (least W-norm, capped). None when it is
        still far off after a few steps."""
        winv = 1.0 / self.weights[cols]
        margin = 4.0 * self.contact_tol
        # only rows the robot's coordinates can mend (not the object against an obstacle)
        apart = self.proj.apart & self.robot_pair
        contact = ~self.proj.apart & self.robot_pair
        first = 0.0  # the worst residual at the first evaluation
        held = (pair,) if isinstance(pair, int) else pair
        for it in range(iters):
            phi = self.proj.evaluate(q)
            close = np.flatnonzero(apart & (phi < margin)).tolist()
            deep = np.flatnonzero(contact & (phi < 0.0)).tolist()  # other contacts sunk in
            deep = [j for j in deep if j not in held]
            close += deep
            h = [phi[p] - self.offset for p in held] + [
                phi[j] - (self.offset if j in deep else margin) for j in close
            ]
            worst = max(abs(v) for v in h)
            if worst < 1e-6:
                break
            # not closing in: a placement is cheap to give up. From the fourth evaluation
            # on, a residual above 0.7 of the first gives up: most settles that fail are
            # so by then, few that converge (docs/experiments/2026-12-21-settle-gives-up.md)
            if it == 0:
                first = worst
            elif it >= 3 and worst > max(0.7 * first, 5.0 * self.contact_tol):
                return None
            if it >= 8 and worst > 5.0 * self.contact_tol:
                return None
            J = np.array([self.geo.gradient(i)[cols] for i in [*held, *close]])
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

    def free_cols(self, held: tuple[int, ...] | list[int]) -> np.ndarray:
        """The robot's columns that move none of the `held` contacts' robot bodies: a
        new contact placed with these keeps the held ones where they are (the other
        fingers of a hand; none for an arm holding a contact with its hand)."""
        if not len(held):
            return self.robot_cols
        busy = np.any(self.topo.moves_body[list(held)], axis=0)
        return self.robot_cols[~busy[self.robot_cols]]

    def moved_by(self, pair: int, cols: np.ndarray) -> bool:
        """Whether some of the columns `cols` move the robot body of contact `pair`."""
        return bool(np.any(self.topo.moves_body[pair][cols]))

    def can_pin(self, pair: int, cols: np.ndarray) -> bool:
        """Whether the columns `cols` can pin a point of the robot body of `pair` to a
        surface point: three equations need three of them that move the body. An arm
        holding the block with its link 6 has only joint 7 left for a new contact, and
        its pins fail every time (docs/experiments/2026-12-18-three-columns-pin.md)."""
        return len(self.chain_cols(pair, cols)) >= 3

    def chain_cols(self, pair: int, cols: np.ndarray) -> np.ndarray:
        """Those of the columns `cols` that move the robot body of contact `pair`."""
        return cols[self.topo.moves_body[pair][cols]]

    def perturb(
        self, rng: np.random.Generator, q: np.ndarray, spread: float, cols: np.ndarray | None = None
    ) -> np.ndarray:
        """q with its robot coordinates (or those of `cols`) moved by Gaussian noise of
        `spread`, within limits."""
        out = q.copy()
        for d in (self.robot_cols if cols is None else cols).tolist():
            qa = self.topo.q_of_dof[d]
            if qa >= 0:
                out[qa] += rng.normal(0.0, spread)
        return self.proj.clip(out)
