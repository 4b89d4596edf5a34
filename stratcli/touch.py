"""Touching the object where it lies, and letting go: the regrasp moves of the search.

A node whose stratum cannot move the object is first brought into contact with it: a
placement whose contact cone admits the motion the target asks of the object, an
approach to a pre-contact pose backed off from it, the make along the normal, then the
push. Letting go picks the contact whose loss leaves the held ones best able to push.
"""

from __future__ import annotations

import numpy as np

from stratcli.config import PlannerConfig
from stratcli.draws import picks
from stratcli.interface import Space
from stratcli.tree import Segment, State, Tree

__all__ = ["Touch"]


class Touch:
    """The touch-and-push and let-go moves over a tree; the search (`Planner`) is one.

    It reads the search's space, settings, generator and tree, and grows the tree by the
    search's own `_add_segment`, `_push`, `_nearest` and `_record`.
    """

    space: Space
    cfg: PlannerConfig
    rng: np.random.Generator
    tree: Tree
    _solved_node: int
    pair_tries: np.ndarray  # contact candidates tried per pair
    pair_hits: np.ndarray  # ... and placed where the cone admits the motion
    placed: list[tuple[int, np.ndarray]]  # (pair, q) of contacts placed

    def _add_segment(self, parent: int, seg: Segment, *, every: int = 6) -> int:
        raise NotImplementedError

    def _push(self, state: State, target: np.ndarray, *, max_steps: int = 0) -> Segment:
        raise NotImplementedError

    def _nearest(self, q: np.ndarray, among: list[int] | None = None) -> int:
        raise NotImplementedError

    def _record(self, move: str, seg: Segment) -> None:
        raise NotImplementedError

    def _object_key(self, q: np.ndarray) -> bytes:
        raise NotImplementedError

    def _let_go(self, state: State, first: int, pairs: list[int]) -> Segment:
        """Break `first`, or where it cannot be let go (wedged: its way off runs into a
        surface that must stay apart), the next of `pairs` that can; the last segment
        tried. A wedged break tried again and again holds the search at one pose
        (docs/experiments/2026-12-18-regrasp-lets-go-another.md)."""
        seg = self.space.break_contact(state, self._with_partners(first, state.active))
        self._record("break", seg)
        for j in pairs:
            if seg.waypoints:
                break
            if j != first:
                seg = self.space.break_contact(state, self._with_partners(j, state.active))
                self._record("break", seg)
        return seg

    def _with_partners(self, p: int, among: tuple[int, ...]) -> int | tuple[int, ...]:
        """p, or p with the sticking contacts of `among` on its rigid robot body
        (`Space.rigid_partners`): those are made and broken together."""
        together = self.space.rigid_partners(p, among)
        return together if len(together) > 1 else p

    def _to_let_go(self, state: State, desired: np.ndarray) -> int:
        """The contact to break for a regrasp: the one whose loss leaves the held contacts
        best able to push the object along `desired` (nv,), ties drawn at random.

        A contact kept whose cone does not admit the motion makes every new placement
        useless (a push is admitted only where every held cone admits it); a contact
        broken at random often kept one (docs/experiments/2026-12-15-cube-regrasp.md).
        """
        s = self.space
        active = state.active
        if len(active) == 1:
            return active[0]
        score = np.array(
            [s.push_alignment(state.q, tuple(p for p in active if p != j), desired) for j in active]
        )
        best = np.flatnonzero(score >= score.max() - 1e-9)
        return int(active[int(self.rng.choice(best))])

    def _make_nearest(self, i: int, wanted: tuple[int, ...]) -> int:
        """Make the contact of `wanted` not yet held at node i whose gap is smallest.

        Returns the new node, or -1 when every wanted contact is held, the nearest is
        beyond reach, or the make fails.
        """
        s = self.space
        node = self.tree.states[i]
        missing = [p for p in wanted if p not in node.active]
        if not missing:
            return -1
        phi = s.gaps(node.q)
        p = min(missing, key=lambda k: phi[k])
        if phi[p] >= self.cfg.reach:
            return -1
        seg = s.make(node, self._with_partners(p, tuple(missing)))
        self._record("make", seg)
        return self._add_segment(i, seg) if seg.waypoints else -1

    def _sunk(self, k: int) -> bool:
        """Whether node k holds a sticking contact sunk below `sunk_gap` contact tolerances."""
        st = self.tree.states[k]
        if not st.anchors:
            return False
        s = self.space
        phi = s.gaps(st.q)
        return any(phi[a.pair] < self.cfg.sunk_gap * s.contact_tol for a in st.anchors)

    def _pick_pairs(self, pool: list[int], k: int) -> list[int]:
        """k distinct support pairs, each drawn by how often its contacts could be placed.

        A pair whose candidate contacts keep failing (a hand that cannot reach a low block
        without hitting the table) is tried less, never never: weights (hits+1)/(tries+2),
        a hit being a placement whose cone admits the motion asked.
        """
        k = min(k, len(pool))
        w = np.array([(self.pair_hits[p] + 1.0) / (self.pair_tries[p] + 2.0) for p in pool])
        return [int(pool[i]) for i in picks(self.rng, w / w.sum(), k)]

    def _free_support(self, node: State) -> tuple[int, np.ndarray, list[int]]:
        """What a touch from `node` may place: how many contacts it needs, the robot's
        columns that leave the held contacts be, and the support pairs it may place.

        A new contact is placed with the robot's columns that leave the held ones be (the
        other fingers): pairs whose robot body only those columns move and, where one
        contact is placed by a point pin, three of those columns move its body (fewer
        cannot pin a point).
        """
        s = self.space
        have = [j for j in node.active if s.support[j]]
        need = max(s.min_contacts - len(have), 1)
        cols = s.free_cols(have)
        free_support = [
            j
            for j in s.support_pairs.tolist()
            if j not in node.active
            and s.moved_by(j, cols)
            and (need > 1 or not s.can_place(j) or s.can_pin(j, cols))
        ]
        return need, cols, free_support

    def _touch_and_push(self, i: int, target: np.ndarray) -> None:
        """Touch the object where it lies, where the cone admits the motion asked, then push."""
        s, rng, cfg = self.space, self.rng, self.cfg
        node = self.tree.states[i]
        desired = s.difference(node.q, target)
        have = [j for j in node.active if s.support[j]]
        if have and s.push_alignment(node.q, tuple(have), desired) <= 0.0:
            return  # a held cone refuses the motion: no new contact can make it admissible
        need, cols, free_support = self._free_support(node)
        if not free_support:
            return
        # the approach starts from a node of this object pose; a node pinned to the object
        # (supported, sticking) cannot slide toward the contact, and one holding a sticking
        # contact sunk near the floor of its tolerance (`sunk_gap`) stops the push at its
        # first step, after the approach and the make have been paid for. Both are left
        # out before any placement is tried, so that no placement is made for a start
        # that cannot push (docs/experiments/2026-12-15-cube-sunk-fingertips.md)
        pose_nodes = self.tree.at_pose.get(self._object_key(node.q), [i])
        free = [
            k
            for k in pose_nodes
            if not (s.supported(self.tree.states[k].active) and self.tree.states[k].anchors)
        ] or [i]
        free = [k for k in free if not self._sunk(k)]
        if not free:
            return
        best: tuple[float, np.ndarray, tuple[int, ...]] | None = None
        for c in range(cfg.contact_candidates):
            # the inverse kinematics of a candidate starts from a robot pose that made a
            # contact before (a posture that fits places more often than the node's own
            # pose or one drawn anywhere: docs/experiments/2026-12-14-placed-postures.md),
            # alternating with the node's own pose; the last candidate starts anywhere,
            # for postures not seen yet
            pick = self._pick_pairs(free_support, need)
            last = c == cfg.contact_candidates - 1
            if c % 2 == 0 and not last and self.placed and need == 1:
                p_seed, q_seed = self.placed[int(rng.integers(len(self.placed)))]
                if p_seed in free_support:
                    pick = [p_seed]
                spread = 0.1 * cfg.candidate_spread
                q = s.blend(node.q, s.perturb(rng, q_seed, spread, cols), cols)
            elif c % 2 == 0 and not last and self.placed and need > 1:
                # several contacts at once (a free hand): each picked pair's chain from a
                # posture that placed that pair before, where there is one: from the node's
                # own pose few such projections converge
                # (docs/experiments/2026-12-15-cube-several-contacts.md)
                q = s.perturb(rng, node.q, 0.1 * cfg.candidate_spread, cols)
                for p in pick:
                    seen = [qq for pp, qq in self.placed if pp == p]
                    if seen:
                        q = s.blend(q, seen[int(rng.integers(len(seen)))], s.chain_cols(p, cols))
            elif not last:
                q = s.perturb(rng, node.q, cfg.candidate_spread, cols)
            else:
                q = s.blend(node.q, s.random_config(rng, node.q), cols)
            active = tuple(sorted(set(node.active) | set(pick)))
            if len(pick) == 1 and s.can_place(pick[0]):
                # a surface point whose normal admits the motion, the robot's point on it
                pr = s.place_contact(rng, q, pick[0], desired, cols)
                if pr is not None and not set(active) <= set(pr.active):
                    pr = None
            elif (
                len(pick) > 1
                and s.can_place(pick[0])
                and len(s.rigid_partners(pick[0], tuple(pick))) == len(pick)
            ):
                # contacts of one rigid body, both on a face whose normal admits the
                # motion: projected there from a pose near the node, the pair landed on
                # whichever faces were nearest (an edge, a squeeze across the bar)
                pr = s.place_contacts(rng, q, tuple(pick), desired, cols)
                if pr is not None and not set(active) <= set(pr.active):
                    pr = None
            else:
                pr = s.project(q, active, object_free=False, max_iter=20)
            ok = pr is not None and pr.converged and s.supported(pr.active)
            score = s.push_alignment(pr.q, pr.active, desired) if ok and pr is not None else -1.0
            if score > 0.0 and cfg.probe_push and pr is not None:
                # one push step from the placement itself, before the approach to it: an
                # approach and a make cost several placements, and on the cube many made a
                # contact whose push could not take its first step
                # (docs/experiments/2026-12-15-cube-sunk-fingertips.md)
                probe = self._push(State(pr.q, pr.active, pr.anchors), target, max_steps=1)
                if not probe.waypoints:
                    score = 0.0
            for p in pick:
                self.pair_tries[p] += 1
                self.pair_hits[p] += score > 0.0  # placed where its cone admits the motion
            if not ok or pr is None:
                continue
            if best is None or score > best[0]:
                best = (score, pr.q, pr.active)
            if score > 0.0:
                if len(self.placed) < 256:
                    self.placed.append((pick[0], pr.q.copy()))
                break  # the first placement whose cones admit the motion: placements cost
        if best is None or best[0] <= 0.0:
            return
        _score, q_contact, contact_set = best
        # approach from the node of this object pose nearest the contact configuration,
        # object held still; touching it elsewhere first, slide on toward the contact
        j = self._nearest(q_contact, free)
        start = self.tree.states[j]
        # a contact the start holds and the placement does not: let go of it first. An
        # approach holds its start's contacts, so from such a node it slid along the
        # object toward a pose that drops them and ended stuck
        # (docs/experiments/2026-12-18-let-go-before-approach.md). So is a contact held
        # on another face than the placement's, where the contact keeps its face
        # (`keep_face`): a slide to the placement would end at the edge
        # (docs/experiments/2026-12-18-other-face-let-go.md)
        placed_faces = dict(s.faces_at(q_contact, contact_set))
        # (with breaks forbidden, an ablation, nothing is let go: the approach starts
        # from the node as it is)
        for _ in range(len(start.active) if cfg.breaks else 0):
            held_faces = dict(start.faces)
            extra = [
                p
                for p in start.active
                if p not in contact_set
                or (p in placed_faces and not held_faces.get(p, -1) & placed_faces[p])
            ]
            if not extra:
                break
            seg = self._let_go(start, extra[0], extra)
            if not seg.waypoints:
                break
            j = self._add_segment(j, seg)
            if self._solved_node >= 0:
                return
            start = self.tree.states[j]
        new_pairs = tuple(p for p in contact_set if p not in start.active)
        if not new_pairs:
            # the node already holds the contact, sliding: slide to the place (object still)
            seg = s.within(start, q_contact, max_steps=4 * cfg.extend_steps, object_free=False)
            self._record("slide", seg)
            if seg.waypoints:
                j = self._add_segment(j, seg)
        else:
            # reach a pre-contact pose without touching the object anywhere, then make the
            # contact along its normal: an accidental touch elsewhere would be a contact in
            # the wrong place (for a sticking contact, a pin in the wrong place)
            q_pre = s.standoff(q_contact, new_pairs, cfg.standoff)
            seg = s.within(
                start, q_pre, max_steps=4 * cfg.extend_steps, object_free=False, avoid=s.support
            )
            self._record("approach", seg)
            if seg.waypoints:
                j = self._add_segment(j, seg)
            if self._solved_node >= 0:
                return
            state = self.tree.states[j]
            if s.norm(s.difference(state.q, q_pre)) > 2.0 * cfg.step:
                # did not arrive (the tree keeps what it reached); where the new contacts
                # are within reach anyway, make them from here and push if the cones admit
                phi = s.gaps(state.q)
                if any(phi[p] >= cfg.reach for p in new_pairs):
                    return
                # ... and where the contacts would be made, the robot's nearest points on
                # the object now, their cones admit the motion: a make from far short of
                # the pre-contact pose lands elsewhere than the placement, where the cone
                # often refuses the push at its first step
                # (docs/experiments/2026-12-21-stop-short-make.md)
                if s.push_alignment(state.q, contact_set, desired) <= 0.0:
                    return
            for _ in range(len(new_pairs)):
                if s.supported(state.active) or all(p in state.active for p in contact_set):
                    break
                j = self._make_nearest(j, contact_set)
                if j < 0:
                    return
                state = self.tree.states[j]
        state = self.tree.states[j]
        if not s.supported(state.active) or self._solved_node >= 0:
            return
        seg = self._push(state, target)
        self._record("push", seg)
        if seg.waypoints:
            self._add_segment(j, seg)
