"""Moving within a stratum: the discrete geodesic toward a target.

Each step moves along the W-orthogonal projection of the direction to the target onto
ker J_A, is projected back onto the stratum, and is checked: the gaps that must stay open
(a contact that closes ends the segment, relabelled), the contact cone, the joint limits,
the faces kept and progress. Where the object may move (the minimum-contact rule), a push
steers by the object's coordinates and the robot follows its held contacts.
"""

from __future__ import annotations

import math

import numpy as np

from stratcli.cone import Cones
from stratcli.config import PlannerConfig
from stratcli.faces import KeptFaces
from stratcli.goal import Goal
from stratcli.linalg import solve_psd
from stratcli.metric import Metric, wnorm
from stratcli.projection import Projector
from stratcli.stratum import Anchor, stack_rows, tangent_projector
from stratcli.topology import Topology
from stratcli.tree import Segment, State, Waypoint

__all__ = ["Geodesic"]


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
    ):
        self.topo, self.metric, self.proj, self.cones, self.faces = topo, metric, proj, cones, faces
        self.goal, self.cfg = goal, cfg
        self.geo = proj.geo
        self.nv = topo.nv
        self.robot_cols, self.object_cols = topo.robot_cols, topo.object_cols
        self.support, self.object_side = topo.support, topo.object_side
        self.weights = metric.weights
        self.contact_tol = cfg.contact_tol
        self.offset = 0.5 * cfg.contact_tol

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
        cols = self.topo.cols_for(
            active,
            object_free=None
            if object_free is None
            else (object_free and self.topo.supported(active)),
        )
        steer = np.ones(len(cols))
        if drive_object:
            steer = self.topo.is_object_col[cols].astype(float)
        object_free = len(cols) > len(self.robot_cols)
        winv = 1.0 / self.weights[cols]
        move = "within" if active else "free"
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
            delta = self.metric.difference(q, target)[cols] * steer
            rows = stack_rows(self.geo, active, anchors, cols, self.offset)
            P = tangent_projector(rows.J, steer_winv)
            if P is None:
                return Segment(tuple(wps), "licq")
            cone = self.cones.data(active) if object_free else None
            points = self.cones.points(cone) if cone else []
            if not (drive_object and cone):  # a push chooses its own step below
                d = self._slide(
                    rows.J, phi, P @ delta, delta, cols, steer_winv, active, slide_avoid
                )
            else:
                # an object motion near the asked one that every contact cone admits and
                # that slides along the obstacles it touches; the robot follows it
                d_obj = self.cones.push_direction(cone, delta, cols, phi)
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
            step = self.metric.difference(q, pr.q)
            if cone is not None and not self.cones.ok(cone, step):
                return Segment(tuple(wps), "cone")
            new_dist = self._steer_dist(pr.q, target, drive_object)
            # progress: a twentieth of the step, or of the object's part of it in a push
            # (a fingertip's joints turn 0.02 rad while the cube's surface moves a
            # millimetre: against the whole step every cube push had ended "stuck"); in a
            # push, of the object's part of the step asked, not of the one `advance` cut
            # short: against the latter, a push wedging the block on an obstacle went on
            # for 30 steps of a hundredth of the step each
            oc = self.object_cols
            gain = 0.05 * (wnorm(dq[oc], self.weights[oc]) if drive_object else cfg.step)
            if (new_dist > dist - gain or new_dist >= dist) and pr.active == active:
                return Segment(tuple(wps), "stuck")
            # a free step the projection left where advance put it had its midpoint checked
            mids = (
                []
                if not active and np.array_equal(pr.q, q1)
                else self.refine(q, pr.q, phi, active, anchors, cols, winv=push_winv)
            )
            if mids is None:
                return Segment(tuple(wps), "midpoint")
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
            phi = self.proj.evaluate(pr.q)
            if keeps and kept is not None:
                kept = self.faces.kept(kept, pr.active)
            if kept is None:
                self.proj.evaluate(q)
                return Segment(tuple(wps), "face")
            if points and not self.cones.finite_ok(points):
                self.proj.evaluate(q)
                return Segment(tuple(wps), "cone")
            if points and mids and not self.cones.pieces_in_cones([q, *mids, pr.q], active):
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
        oc = self.topo.is_object_col[cols]
        rc = ~oc
        if not rc.any():
            return d
        A_rows, b_rows = [], []
        for i in active:
            if not self.support[i] or not self.object_side[i]:
                continue
            b_obj, p_obj, b_rob, p_rob = self.topo.contact_points(i)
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
            nrm = wnorm(d, w)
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

    def _steer_dist(self, q: np.ndarray, target: np.ndarray, drive_object: bool) -> float:
        d = self.metric.difference(q, target)
        if drive_object:
            c = self.object_cols
            return wnorm(d[c], self.weights[c])
        return self.metric.norm(d)
