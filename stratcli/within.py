"""Moving within a stratum: the discrete geodesic toward a target.

Each step moves along the W-orthogonal projection of the direction to the target onto
ker J_A, is projected back onto the stratum, and is checked: the gaps that must stay open
(a contact that closes ends the segment, relabelled), the contact cone, the joint limits,
the faces kept and progress. Where the object may move (the minimum-contact rule), a push
steers by the object's coordinates and the robot follows its held contacts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stratcli.cone import ConeRow, Cones
from stratcli.config import PlannerConfig
from stratcli.faces import KeptFaces
from stratcli.goal import Goal
from stratcli.linalg import solve_psd
from stratcli.metric import Metric, wnorm
from stratcli.projection import Projection, Projector
from stratcli.rollout import Rollout
from stratcli.stratum import Anchor, stack_rows, tangent_projector
from stratcli.topology import Topology
from stratcli.tree import End, Segment, State, Waypoint

__all__ = ["Geodesic", "Refiner"]

ConePoint = tuple[int, np.ndarray, np.ndarray, np.ndarray, float]


@dataclass(frozen=True)
class _Walk:
    """What one move within a stratum holds fixed."""

    target: np.ndarray  # (nq,) what it steers toward
    active: tuple[int, ...]
    anchors: tuple[Anchor, ...]
    cols: np.ndarray  # the tangent columns it moves
    steer: np.ndarray  # per column, 1 where the direction to the target counts
    object_free: bool  # whether the object's columns are among them
    drive_object: bool  # a push: steered by the object alone
    winv: np.ndarray  # inverse weights of the columns
    steer_winv: np.ndarray  # ... as the tangent projection weighs them
    push_winv: np.ndarray | None  # (nv,) the projection's in a push, else its default
    avoid: np.ndarray | None  # contact pairs that must not close
    slide_avoid: np.ndarray | None  # contact pairs it slides along near them
    move: str  # the label of its waypoints


class Geodesic:
    """The move within a stratum, with the step refinement the other moves share.

    Args:
        topo: the scene's topology.
        metric: its metric.
        proj: the space's projector.
        cones: the contact cone test.
        faces: the faces kept by held contacts.
        goal: the goal test (a move ends where it holds).
        cfg: the planner's settings.
        rollout: physics for the pushes (`mechanics: simulated`), or None.
    """

    def __init__(
        self,
        topo: Topology,
        metric: Metric,
        proj: Projector,
        cones: Cones,
        faces: KeptFaces,
        goal: Goal,
        cfg: PlannerConfig,
        rollout: Rollout | None = None,
    ):
        self.rollout = rollout
        self.topo, self.metric, self.proj, self.cones, self.faces = topo, metric, proj, cones, faces
        self.refiner = Refiner(metric, proj, cfg)
        self.goal, self.cfg = goal, cfg
        self.geo = proj.geo
        self.nv = topo.nv
        self.robot_cols, self.object_cols = topo.robot_cols, topo.object_cols
        self.support, self.object_side = topo.support, topo.object_side
        self.weights = metric.weights
        self.contact_tol = cfg.contact_tol
        self.offset = 0.5 * cfg.contact_tol
        # a plan meant to execute (quasistatic) passes the object with room for the error
        # of execution: at half the standoff, not at slide_gap, where a replay's object a
        # few millimetres off the plan is struck by the robot on its way to the next grasp
        self.clearance = 0.5 * cfg.standoff if cfg.mechanics == "quasistatic" else 0.0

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
        w = self._walk(state, target, object_free, drive_object, avoid, glide)
        if self.rollout is None or not w.active:
            return self._geodesic(w, state, max_steps)
        # under simulated pushes a contact left pressed into the object is backed off
        # first where the move holds the object still, and at the end of a push
        first = None
        if not w.object_free:
            first = self.rollout.relax(self.proj, state, self.robot_cols, cfg=self.cfg)
            if first is not None:
                state = first.state
        seg = self._geodesic(w, state, max_steps)
        wps = seg.waypoints if first is None else (first, *seg.waypoints)
        if w.object_free and wps:
            last = self.rollout.relax(self.proj, wps[-1].state, self.robot_cols, cfg=self.cfg)
            if last is not None:
                wps = (*wps, last)
        return Segment(tuple(wps), seg.end)

    def _geodesic(self, w: _Walk, state: State, max_steps: int) -> Segment:
        """The steps of `within`, each taken, checked and labelled."""
        target = w.target
        drive_object = w.drive_object
        q = state.q.copy()
        phi = self.proj.evaluate(q)
        faces = state.faces
        wps: list[Waypoint] = []
        dist = self._steer_dist(q, target, drive_object)
        for _ in range(max_steps):
            if self.goal.reached(q, w.active) and (
                wps or not self.goal.reached(state.q, state.active)
            ):
                return Segment(tuple(wps), End.GOAL)
            asked = self._direction(w, q, phi)
            if isinstance(asked, End):
                return Segment(tuple(wps), asked)
            d, cone, points = asked
            nrm = math.sqrt(float(d @ (d / w.winv)))
            if nrm < 1e-3 * self.cfg.step:
                return Segment(tuple(wps), End.REACHED if dist < self.cfg.step else End.STUCK)
            taken = self._step(w, q, phi, d, nrm, cone, dist)
            if isinstance(taken, End):
                return Segment(tuple(wps), taken)
            pr, q1, new_dist = taken
            checked = self._pieces(w, q, phi, pr, q1, faces, points)
            if isinstance(checked, End):
                return Segment(tuple(wps), checked)
            mids, mid_faces, faces, phi = checked
            q, dist = pr.q, new_dist
            wps.extend(
                Waypoint(State(qm, w.active, w.anchors, f), w.move)
                for qm, f in zip(mids, mid_faces, strict=True)
            )
            ev = "make" if len(pr.active) > len(w.active) else w.move
            wps.append(Waypoint(State(q.copy(), pr.active, pr.anchors, faces), ev))
            if pr.active != w.active:
                return Segment(tuple(wps), End.CONTACT)
        return Segment(tuple(wps), End.STEPS)

    def _walk(
        self,
        state: State,
        target: np.ndarray,
        object_free: bool | None,
        drive_object: bool,
        avoid: np.ndarray | None,
        glide: np.ndarray | None,
    ) -> _Walk:
        """What the move holds fixed: its columns, steering and weights."""
        active = state.active
        cols = self.topo.cols_for(
            active,
            object_free=None
            if object_free is None
            else (object_free and self.topo.supported(active)),
        )
        steer = np.ones(len(cols))
        if drive_object:
            steer = self.topo.is_object_col[cols].astype(float)
        winv = 1.0 / self.weights[cols]
        # a push keeps the object's motion as asked and lets the robot take up what the
        # contacts require: the object's coordinates weigh far more in that projection
        steer_winv = (
            winv * np.where(self.topo.is_object_col[cols], 1e-3, 1.0) if drive_object else winv
        )
        push_winv = None
        if drive_object:
            push_winv = 1.0 / self.weights
            push_winv[self.object_cols] *= 1e-3
        slide_avoid = avoid
        if glide is not None:
            slide_avoid = glide if avoid is None else glide | avoid
        return _Walk(
            target=target,
            active=active,
            anchors=state.anchors,
            cols=cols,
            steer=steer,
            object_free=len(cols) > len(self.robot_cols),
            drive_object=drive_object,
            winv=winv,
            steer_winv=steer_winv,
            push_winv=push_winv,
            avoid=avoid,
            slide_avoid=slide_avoid,
            move="within" if active else "free",
        )

    def _direction(
        self, w: _Walk, q: np.ndarray, phi: np.ndarray
    ) -> tuple[np.ndarray, list[ConeRow] | None, list[ConePoint]] | End:
        """The step asked at q (over `w.cols`, before its cap) with the cone rows and
        points it is checked against: toward the target within ker J_A, slid along the
        surfaces that must stay apart; in a push, an object motion every contact cone
        admits, the robot following it."""
        delta = self.metric.difference(q, w.target)[w.cols] * w.steer
        rows = stack_rows(self.geo, w.active, w.anchors, w.cols, self.offset)
        P = tangent_projector(rows.J, w.steer_winv)
        if P is None:
            return End.LICQ
        cone = self.cones.data(w.active) if w.object_free else None
        points = self.cones.points(cone) if cone else []
        if not (w.drive_object and cone):  # a push chooses its own step below
            d = self._slide(
                rows.J, phi, P @ delta, delta, w.cols, w.steer_winv, w.active, w.slide_avoid
            )
            return d, cone, points
        # an object motion near the asked one that every contact cone admits and that
        # slides along the obstacles it touches; the robot follows it
        d_obj = self.cones.push_direction(cone, delta, w.cols, phi)
        if d_obj is None:
            return End.CONE
        d = P @ d_obj
        want = d_obj
        if self.cfg.push_follows and self.rollout is None:
            # (not in a simulated push: there physics decides where the contact slides);
            # a surface held on the way (the table under the hand) bends the followed
            # motion least: the slide projects it, not the object motion alone, which
            # would throw the following away near such a surface
            d = want = follow(self.topo, d, w.active, w.cols, w.winv)
        d = self._slide(rows.J, phi, d, want, w.cols, w.steer_winv, w.active, w.slide_avoid)
        return d, cone, points

    def _step(
        self,
        w: _Walk,
        q: np.ndarray,
        phi: np.ndarray,
        d: np.ndarray,
        nrm: float,
        cone: list[ConeRow] | None,
        dist: float,
    ) -> tuple[Projection, np.ndarray, float] | End:
        """The step d taken: capped, advanced with its gaps checked, projected back onto
        the stratum, within limits and cones, and making progress toward the target.
        The projection, the advanced (unprojected) end and the new distance."""
        cfg = self.cfg
        cap = cfg.step if w.object_free else self.refiner.free_step(phi, d / nrm, w.cols)
        if nrm > cap:
            d = d * (cap / nrm)
        dq = np.zeros(self.nv)
        dq[w.cols] = d
        # with contacts held the projection below moves the step's end and `refine`
        # checks the midpoint of the step as projected, so advance checks no midpoint
        q1, phi1, reason = self.proj.advance(
            q, phi, dq, set(w.active), avoid=w.avoid, midpoint=not w.active
        )
        if reason:
            return End(reason)
        # the correction back onto the stratum is small: its iterates are not checked
        # one by one, its end is (labelled, refused in penetration) and the whole
        # step's midpoint is refined after
        pr = self.proj.project(
            q1,
            w.active,
            w.anchors,
            w.cols,
            step_cap=cfg.step,
            max_iter=10,
            phi0=phi1,
            winv=w.push_winv,
            through=True,
            hold_apart=cfg.hold_apart,
        )
        if not pr.converged:
            return End.PROJECTION
        if self.rollout is not None and w.active:
            # a step that touches the object is simulated (`Rollout.step`); one physics
            # does not keep on the stratum ends the move
            simulated = self.rollout.step(self.proj, q, pr.q, w.active, w.anchors, w.object_free)
            if simulated is None:
                return End.PHYSICS
            pr = simulated
        if not self.proj.within_limits(pr.q):
            return End.LIMIT
        step = self.metric.difference(q, pr.q)
        if cone is not None and not self.cones.ok(cone, step):
            return End.CONE
        new_dist = self._steer_dist(pr.q, w.target, w.drive_object)
        # progress: a twentieth of the step, or in a push of the object's part of the
        # step asked (a fingertip's joints turn far more than the cube's surface moves,
        # and a push cut short by `advance` must not creep on)
        oc = self.object_cols
        gain = 0.05 * (wnorm(dq[oc], self.weights[oc]) if w.drive_object else cfg.step)
        if (new_dist > dist - gain or new_dist >= dist) and pr.active == w.active:
            return End.STUCK
        return pr, q1, new_dist

    def _pieces(
        self,
        w: _Walk,
        q: np.ndarray,
        phi: np.ndarray,
        pr: Projection,
        q1: np.ndarray,
        faces: tuple[tuple[int, int], ...],
        points: list[ConePoint],
    ) -> (
        tuple[
            list[np.ndarray],
            list[tuple[tuple[int, int], ...]],
            tuple[tuple[int, int], ...],
            np.ndarray,
        ]
        | End
    ):
        """The step from q to pr.q checked piece by piece: midpoints put in where the
        straight step is not clear (`refine`), the faces kept at each, and the finite
        cone on each piece. The midpoints, their faces, the faces at the end and the
        gaps there; the geometry is left at q where the step is refused."""
        active = w.active
        # a free step the projection left where advance put it had its midpoint checked
        mids = (
            []
            if not active and np.array_equal(pr.q, q1)
            else self.refiner.refine(q, pr.q, phi, active, w.anchors, w.cols, winv=w.push_winv)
        )
        if mids is None:
            return End.MIDPOINT
        # a contact that keeps its face: checked at the midpoints and the step's end
        keeps = any(i in self.faces.keep_face for i in (*active, *pr.active))
        kept: tuple[tuple[int, int], ...] | None = faces
        mid_faces: list[tuple[tuple[int, int], ...]] = []
        for qm in mids:
            if keeps and kept is not None:
                self.proj.evaluate(qm)
                kept = self.faces.kept(kept, active)
            if kept is not None:
                mid_faces.append(kept)
        phi_end = self.proj.evaluate(pr.q)
        if keeps and kept is not None:
            kept = self.faces.kept(kept, pr.active)
        if kept is None:
            self.proj.evaluate(q)
            return End.FACE
        if points and not self.cones.finite_ok(points):
            self.proj.evaluate(q)
            return End.CONE
        if points and mids and not self.cones.pieces_in_cones([q, *mids, pr.q], active):
            self.proj.evaluate(q)
            return End.CONE
        return mids, mid_faces, kept, phi_end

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
        gap = np.full(len(phi), self.cfg.slide_gap)
        reach = np.full(len(phi), 5.0 * self.contact_tol)
        if avoid is not None and self.clearance > self.cfg.slide_gap:
            wide = avoid & ~self.proj.apart  # the object's contact pairs kept clear
            gap[wide] = self.clearance
            reach[wide] = np.maximum(reach[wide], 2.0 * self.clearance)
        near = np.flatnonzero(must & (phi < reach))
        if len(near) == 0:
            return d
        grads = {j: self.geo.gradient(j)[cols] for j in near.tolist()}
        held: list[int] = []
        w = self.weights[cols]
        for _ in range(2):
            # held: a surface the step (at its length) would bring nearer than slide_gap
            nrm = wnorm(d, w)
            scale = min(1.0, self.cfg.step / nrm) if nrm > 0.0 else 1.0
            added = [
                j
                for j, g in grads.items()
                if j not in held and float(g @ d) < 0.0 and phi[j] + scale * float(g @ d) < gap[j]
            ]
            if not added:
                break
            held += added
            P = tangent_projector(np.vstack([J, *(grads[j] for j in held)]), winv)
            if P is None:
                return d
            d = P @ delta
        return d

    def _steer_dist(self, q: np.ndarray, target: np.ndarray, drive_object: bool) -> float:
        d = self.metric.difference(q, target)
        if drive_object:
            c = self.object_cols
            return wnorm(d[c], self.weights[c])
        return self.metric.norm(d)


def follow(
    topo: Topology,
    d: np.ndarray,
    active: tuple[int, ...],
    cols: np.ndarray,
    winv: np.ndarray,
) -> np.ndarray:
    """The push step d (over `cols`) with its robot part replaced by the least W-norm
    robot motion that moves each held contact's robot point as its object point moves
    (no slip), at the geometry's current state: the contact stays where it was made on
    the object, and does not slide off its face while the object turns."""
    geo = topo.geo
    oc = topo.is_object_col[cols]
    rc = ~oc
    if not rc.any():
        return d
    A_rows, b_rows = [], []
    for i in active:
        if not topo.support[i] or not topo.object_side[i]:
            continue
        b_obj, p_obj, b_rob, p_rob = topo.contact_points(i)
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


class Refiner:
    """Pieces of a step between two configurations of a stratum, each with a free midpoint.

    Args:
        metric: the scene's metric.
        proj: the space's projector (the sweep and the projection of a midpoint).
        cfg: the planner's settings.
    """

    def __init__(self, metric: Metric, proj: Projector, cfg: PlannerConfig):
        self.metric, self.proj, self.cfg = metric, proj, cfg
        self.geo = proj.geo
        self.contact_tol = cfg.contact_tol

    def refine(
        self,
        q0: np.ndarray,
        q1: np.ndarray,
        phi0: np.ndarray,
        active: tuple[int, ...],
        anchors: tuple[Anchor, ...],
        cols: np.ndarray,
        *,
        winv: np.ndarray | None = None,
        release: int | tuple[int, ...] = -1,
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
        qm = self.geo.integrate(q0, 0.5 * self.metric.difference(q0, q1))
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
        left = self.refine(
            q0, pr.q, phi0, active, anchors, cols, winv=winv, release=release, depth=depth - 1
        )
        if left is None:
            return None
        right = self.refine(
            pr.q, q1, phi_m, active, anchors, cols, winv=winv, release=release, depth=depth - 1
        )
        if right is None:
            return None
        return [*left, pr.q, *right]

    def free_step(self, phi: np.ndarray, u: np.ndarray, cols: np.ndarray) -> float:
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
