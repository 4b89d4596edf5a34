"""Making and breaking a contact: the moves between strata, the object held still.

A make is a capped, recorded projection onto A + {i}, labelled by the set it reaches; a
break opens one gap by steepest ascent within the remaining stratum until it reaches the
approach's standoff, a sticking contact lifting off its point without slipping.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from stratcli.config import PlannerConfig
from stratcli.faces import KeptFaces
from stratcli.metric import Metric
from stratcli.projection import Projector
from stratcli.stratum import Anchor, anchor_gap, pin_rows, stack_rows, tangent_projector
from stratcli.topology import Topology
from stratcli.tree import Segment, State, Waypoint
from stratcli.within import Refiner

__all__ = ["Moves"]

_LIFT_STEPS = 4.0  # a sticking contact's first step off its point, in steps


class Moves:
    """Make and break, each returning a `Segment`.

    Args:
        topo: the scene's topology.
        metric: its metric.
        proj: the space's projector.
        faces: the faces kept by held contacts.
        refiner: the step refinement the move within a stratum uses too.
        label: the state of a configuration with its active set evaluated.
        cfg: the planner's settings.
    """

    def __init__(
        self,
        topo: Topology,
        metric: Metric,
        proj: Projector,
        faces: KeptFaces,
        refiner: Refiner,
        label: Callable[[np.ndarray], State],
        cfg: PlannerConfig,
    ):
        self.topo, self.metric, self.proj, self.faces = topo, metric, proj, faces
        self.refiner, self.label, self.cfg = refiner, label, cfg
        self.geo = proj.geo
        self.nv = topo.nv
        self.robot_cols = topo.robot_cols
        self.weights = metric.weights
        self.contact_tol = cfg.contact_tol
        self.offset = 0.5 * cfg.contact_tol

    def make(self, state: State, pair: int | tuple[int, ...]) -> Segment:
        """Close the gap of `pair` (or of each of several) while holding the current
        contacts, object held still.

        A capped, recorded projection onto A + {pair}; the result is labelled by the
        set reached, so several contacts may be made at once.
        """
        cols = self.robot_cols
        pairs = (pair,) if isinstance(pair, int) else pair
        active = tuple(sorted(set(state.active) | set(pairs)))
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
        faces = self.faces.kept(held_faces, pr.active)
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
            s = self.label(q)
            anchors = tuple(a for a in held if a.pair in s.active)
            kept = self.faces.kept(faces, s.active)
            if kept is None:
                return None
            faces = kept
            out.append(Waypoint(State(q, s.active, anchors, faces), move))
        return tuple(out), faces

    def break_contact(self, state: State, pair: int | tuple[int, ...]) -> Segment:
        """Open the gap of `pair` (or of each of several at once) while holding the other
        contacts, object held still."""
        cfg = self.cfg
        pairs = (pair,) if isinstance(pair, int) else tuple(pair)
        rest = tuple(i for i in state.active if i not in pairs)
        anchors = tuple(a for a in state.anchors if a.pair not in pairs)
        pins = [(p, a) for p in pairs if (a := state.anchor_of(p)) is not None]
        cols = self.robot_cols
        winv = 1.0 / self.weights[cols]
        q = state.q.copy()
        phi = self.proj.evaluate(q)
        # the gap opens to the approach's standoff, not to a few tolerances: from 3 mm the
        # next approach often could not leave the object's side (the hand wedged between
        # block, table and obstacle; docs/experiments/2026-12-21-break-to-standoff.md)
        goal_gap = max(3.0 * self.contact_tol, cfg.standoff)
        wps: list[Waypoint] = []
        opened = dict.fromkeys(pairs, False)  # the gap has been above contact_tol on the way
        faces = state.faces
        release = pair if isinstance(pair, int) else pairs
        for _ in range(20):
            rising = [p for p in pairs if phi[p] < goal_gap] or list(pairs)
            grads = [self.geo.gradient(p)[cols] for p in rising]
            g = grads[0] if len(grads) == 1 else np.sum(grads, axis=0)
            rows = stack_rows(self.geo, rest, anchors, cols, self.offset)
            J = rows.J
            lifting = [(p, a) for p, a in pins if phi[p] <= self.contact_tol]
            if lifting:
                # a sticking contact lets go by lifting off its point: while it is still
                # in contact its recorded points must not slide apart
                slip = np.vstack([self._slip_rows(p, a, cols) for p, a in lifting])
                if len(lifting) > 1:
                    # two points of one rigid body on one face slip together: their rows
                    # repeat each other, so only their span is kept
                    _u, sv, vt = np.linalg.svd(slip, full_matrices=False)
                    r = int(np.sum(sv > 1e-9 * max(1.0, float(sv[0]))))
                    slip = sv[:r, None] * vt[:r]
                J = np.vstack([J, slip])
            P = tangent_projector(J, winv)
            if P is None:
                return Segment(tuple(wps), "licq")
            d = P @ (winv * g)  # steepest ascent of the gaps within the remaining stratum
            if len(grads) > 1:
                d = _each_rising(P, winv, np.array(grads), d)
            rate = min(float(gp @ d) for gp in grads)
            if rate <= 1e-12:
                return Segment(tuple(wps), "stuck")
            need = max(max(goal_gap - phi[p], 0.0) for p in rising) + 0.5 * self.contact_tol
            d *= need / rate
            nrm = math.sqrt(float(d @ (d / winv)))
            # a sticking contact leaves its point in one longer step: in steps of `step` a
            # fingertip rose a fraction of a millimetre each, still labelled held, and its
            # recorded points drifted apart past contact_tol, which strat check refuses
            # (docs/experiments/2026-12-15-cube-regrasp.md); the step's midpoint is still
            # checked
            cap = _LIFT_STEPS * cfg.step if lifting else cfg.step
            if nrm > cap:
                d *= cap / nrm
            dq = np.zeros(self.nv)
            dq[cols] = d
            q1, phi1, reason = self.proj.advance(q, phi, dq, set(rest))
            if reason:
                return Segment(tuple(wps), reason)
            pr = self.proj.project(
                q1, rest, anchors, cols, step_cap=cfg.step, max_iter=10, release=release, phi0=phi1
            )
            if not pr.converged:
                return Segment(tuple(wps), "projection")
            mids = self.refiner.refine(q, pr.q, phi, rest, anchors, cols, release=release)
            if mids is None:
                return Segment(tuple(wps), "midpoint")
            # each midpoint labelled by its own gaps; a contact that touches again once it
            # has opened is no break (labelled apart, it fails strat check): end before it
            step_wps = []
            step_faces = faces
            for qm in mids:
                gaps = self.proj.evaluate(qm)
                held = {p for p in pairs if gaps[p] <= self.contact_tol}
                if any(opened[p] for p in held) or any(
                    p in held and self._pin_apart(a) for p, a in pins
                ):
                    # touching again, or still touching with its points already apart: no
                    # label fits (a fingertip sunk below the surface, lifting along the
                    # normal)
                    self.proj.evaluate(q)
                    return Segment(tuple(wps), "midpoint")
                for p in pairs:
                    opened[p] = opened[p] or p not in held
                lab = tuple(sorted(set(rest) | held))
                anc = anchors + tuple(a for a in state.anchors if a.pair in held)
                kept = self.faces.kept(step_faces, lab)
                if kept is None:
                    self.proj.evaluate(q)
                    return Segment(tuple(wps), "face")
                step_faces = kept
                step_wps.append(Waypoint(State(qm, lab, anc, step_faces), "break"))
            phi_end = self.proj.evaluate(pr.q)
            pin_of = dict(pins)
            if any(
                phi_end[p] <= self.contact_tol
                and (opened[p] or (p in pin_of and self._pin_apart(pin_of[p])))
                for p in pairs
            ):
                self.proj.evaluate(q)
                return Segment(tuple(wps), "midpoint")
            act = set(pr.active)
            for p in pairs:
                if phi_end[p] > self.contact_tol:
                    act.discard(p)
                else:
                    act.add(p)
            kept = self.faces.kept(step_faces, tuple(sorted(act)))
            if kept is None:
                self.proj.evaluate(q)
                return Segment(tuple(wps), "face")
            faces = kept
            for p in pairs:
                opened[p] = opened[p] or p not in act
            wps.extend(step_wps)
            q = pr.q
            phi = phi_end
            anchors_now = tuple(a for a in pr.anchors if a.pair in act) + tuple(
                a for a in state.anchors if a.pair in pairs and a.pair in act
            )
            wps.append(Waypoint(State(q.copy(), tuple(sorted(act)), anchors_now, faces), "break"))
            if all(p not in act and phi[p] >= goal_gap for p in pairs):
                return Segment(tuple(wps), "broken")
        return Segment(tuple(wps), "stuck")

    def _pin_apart(self, anchor: Anchor) -> bool:
        """Whether a sticking anchor's recorded points are more than contact_tol apart at
        the geometry's current state (`strat check` refuses such a contact labelled held)."""
        return anchor_gap(self.geo, anchor) > 0.99 * self.contact_tol

    def _slip_rows(self, pair: int, anchor: Anchor, cols: np.ndarray) -> np.ndarray:
        """(<= 2, len(cols)): the velocity of a sticking pair's recorded points apart from
        each other across its normal (the slip a lift-off must not have); a row the
        coordinates cannot change (across a planar task's plane) is left out."""
        _h, J = pin_rows(self.geo, anchor, cols)
        _p1, _p2, n = self.geo.witness(pair)
        rows = np.linalg.svd(n[None, :])[2][1:] @ J  # two unit vectors across the normal
        return rows[np.abs(rows).max(axis=1) > 1e-9 * max(1.0, float(np.abs(J).max()))]


def _each_rising(P: np.ndarray, winv: np.ndarray, G: np.ndarray, d_sum: np.ndarray) -> np.ndarray:
    """The least W-norm direction within the stratum's tangent space (projector `P`) that
    opens every gap of `G` (k, c) at one rate, or `d_sum` where no direction does so
    well conditioned. The ascent of the gaps' sum opens one while it closes another
    where the two contacts' normals differ (a fingertip on a side, its partner on an
    edge), and such a break never started
    (docs/experiments/2026-12-24-fingertips-on-the-sides.md)."""
    M = P @ (winv[:, None] * G.T)  # (c, k): each gap's own ascent in the tangent space
    H = G @ M
    if np.linalg.cond(H) > 1e8:
        return d_sum
    return M @ np.linalg.solve(H, np.ones(len(G)))
