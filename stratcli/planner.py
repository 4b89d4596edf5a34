"""The stratified RRT: one tree whose nodes carry (q, active set, sticking anchors).

The planner knows the `StratifiedSpace` interface (targets, a metric, and the make /
within / break moves), not MuJoCo or YAML. Toward each sampled target an extension tries,
in order: make the target's nearest contact if it is within reach, move within the
current stratum, break a contact the target does not hold. A node whose stratum cannot
move the object is first brought into contact with it where it lies ("touch where it
is"), at a place whose contact cone admits the motion the target asks of the object.
Most extensions of a scene with a passive object (`object_focus`) grow the object's poses
instead: they start at the node whose object pose is nearest the target's and push from
there, touching the object anew (after a break) where no held contact can push that way.
Most of those growths aim at the next pose of a guide: the object's path alone, planned
before the search (`stratcli.guide`) and planned anew when the tree stops advancing on it.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field

import numpy as np

from stratcli.guide import ObjectGuide, plan_object_path
from stratcli.shortcut import drop_detours
from stratcli.space import Segment, StratifiedSpace, Waypoint
from stratcli.stratum import State

__all__ = ["Status", "PlanStats", "PlanResult", "Planner", "walk_counts"]

_LEAF_FAILS = 4  # object growths from one pose that moved nothing before it is passed over
_PUSH_FAILS = 2  # pushes from one node that moved nothing before it pushes no more
# a touch never starts its approach from a node holding a sticking contact sunk below
# this many contact tolerances (the floor is half of one): on the cube 506 of 1343
# touches (seeds 0-3, 30 s) approached and made a contact whose push then failed at
# once, a held fingertip at that floor
_SUNK_GAP = -0.4
_GUIDE_STALL = 30  # growths toward the guide without progress before it is planned anew


class Status(enum.Enum):
    """How a planning run ended."""

    SOLVED = "solved"
    TIME_LIMIT = "time_limit"
    NODE_LIMIT = "node_limit"

    @property
    def message(self) -> str:
        return {
            Status.SOLVED: "a hybrid path reaches the goal",
            Status.TIME_LIMIT: "the time limit ran out before the goal was reached",
            Status.NODE_LIMIT: "the node limit was reached before the goal was reached",
        }[self]


@dataclass
class PlanStats:
    """Counts of one run; makes/breaks/strata are those of the returned path."""

    planning_time_s: float = 0.0
    makes: int = 0
    breaks: int = 0
    nodes: int = 0
    path_length: float = 0.0
    strata_visited: int = 0
    extensions: int = 0
    rejected_projections: int = 0
    faults: dict[str, int] = field(default_factory=dict)  # rejected projections by reason
    goal_distance: float = 0.0
    moves: dict[str, int] = field(default_factory=dict)  # segments tried, by move and end
    restarts: int = 0  # trees discarded for a fresh one (`restart_nodes`)
    # distance evaluations of the search (`Geometry.evaluations`): its work, which the
    # same seed repeats exactly while its time drifts with the machine's speed
    evaluations: int = 0


@dataclass(frozen=True)
class PlanResult:
    """The outcome: status, the hybrid path (to the goal, or to the closest node) and stats."""

    status: Status
    path: tuple[Waypoint, ...]
    stats: PlanStats

    @property
    def solved(self) -> bool:
        return self.status is Status.SOLVED


def walk_counts(path: tuple[Waypoint, ...] | list[Waypoint]) -> tuple[int, int, int]:
    """Contacts made, contacts broken and strata visited along a path, from its labels."""
    makes = breaks = 0
    strata = 1 if path else 0
    for a, b in zip(path, path[1:], strict=False):
        sa, sb = set(a.state.active), set(b.state.active)
        makes += len(sb - sa)
        breaks += len(sa - sb)
        if sa != sb:
            strata += 1
    return makes, breaks, strata


def _state_key(state: State) -> tuple[object, ...]:
    """What tells two states apart: configuration, active set, anchors and faces kept."""
    anchors = tuple((a.pair, a.local1.tobytes(), a.local2.tobytes()) for a in state.anchors)
    return (np.asarray(state.q).tobytes(), state.active, anchors, state.faces)


class Planner:
    """A single RRT over the strata of a space.

    Args:
        space: the stratified space.
        seed: seed of the random generator; the same seed gives the same tree.
    """

    def __init__(self, space: StratifiedSpace, *, seed: int):
        self.space = space
        self.cfg = space.cfg
        self.rng = np.random.default_rng(seed)
        self._new_tree()
        w = np.zeros(space.nv)
        w[space.all_cols] = space.weights[space.all_cols]
        self.w = w
        self.stats = PlanStats()
        npairs = len(space.pairs)
        self.pair_tries = np.zeros(npairs)  # contact candidates tried per pair
        self.pair_hits = np.zeros(npairs)  # ... and placed (projection converged)
        self.placed: list[tuple[int, np.ndarray]] = []  # (pair, q) of contacts placed

    def _new_tree(self) -> None:
        """An empty tree (what a restart discards; the pair statistics and the postures
        that placed contacts are kept: they describe the robot and the object)."""
        cap = self.cfg.max_nodes + 64
        self.Q = np.zeros((cap, self.space.nq))  # node configurations, preallocated
        self.states: list[State] = []
        self.parent: list[int] = []
        self.segment: list[tuple[Waypoint, ...]] = []  # waypoints from parent to node
        self.leaf: dict[bytes, list[int]] = {}  # object pose -> nodes holding it
        self._node_of: dict[tuple[object, ...], int] = {}  # a state's key -> its node
        self.goal_dist: list[float] = []
        self._solved_node = -1
        self.node_fails = np.zeros(cap, dtype=np.intp)  # object growths from here that failed
        self.push_fails = np.zeros(cap, dtype=np.intp)  # pushes from this node that moved nothing
        self.guide: ObjectGuide | None = None  # the object's path alone, planned in solve
        self._guide_stall = 0  # growths aimed at the guide since it last advanced

    # ------------------------------------------------------------------ tree
    def _object_key(self, q: np.ndarray) -> bytes:
        return self.space.object_key(q)

    def _add(self, parent: int, wps: tuple[Waypoint, ...]) -> int:
        """Add a node at the end of `wps`, reached from `parent`; its index. A state the
        tree already holds is not added again: its node is returned.

        A move from a node toward the same target repeats itself exactly, and its copy
        was a fresh node with none of its original's failures counted: T-block seed 5600
        pushed one node to the same pose 61 times, each copy pushed and let go of in
        vain four times before it was passed over (4.5 s of its 5.4 s).
        """
        state = wps[-1].state
        key = _state_key(state)
        if key in self._node_of:
            return self._node_of[key]
        k = len(self.states)
        self._node_of[key] = k
        self.Q[k] = state.q
        self.states.append(state)
        self.parent.append(parent)
        self.segment.append(wps)
        self.leaf.setdefault(self._object_key(state.q), []).append(k)
        gd = self.space.goal.distance(state.q, state.active)
        self.goal_dist.append(gd)
        if gd <= 1.0 and self._solved_node < 0:
            self._solved_node = k
        if self.guide is not None and self.guide.update(self.space, state.q):
            self._guide_stall = 0
        return k

    def _add_segment(self, parent: int, seg: Segment, *, every: int = 6) -> int:
        """Add a segment's waypoints as a chain of nodes (one per `every` waypoints)."""
        wps = seg.waypoints
        k = parent
        for s in range(0, len(wps), every):
            k = self._add(k, wps[s : s + every])
            if self._solved_node >= 0:
                break
        return k

    def _nearest(self, q: np.ndarray, among: list[int] | None = None) -> int:
        N = len(self.states)
        if among is None:
            D = self.space.differences(self.Q[:N], q)
            return int(np.argmin(D * D @ self.w))
        idx = np.array(among)
        D = self.space.differences(self.Q[idx], q)
        return int(idx[np.argmin(D * D @ self.w)])

    def _record(self, move: str, seg: Segment) -> None:
        key = f"{move}:{seg.end}"
        self.stats.moves[key] = self.stats.moves.get(key, 0) + 1

    # --------------------------------------------------------------- targets
    def _sample_target(self) -> tuple[np.ndarray, tuple[int, ...]]:
        s, rng = self.space, self.rng
        q = s.random_config(rng, s.start_q)
        if rng.random() < self.cfg.goal_bias:
            q = s.goal.apply(q)
            active = tuple(s.goal.spec.active)
            if active:
                pr = s.project(q, active, object_free=False)
                if pr.converged:
                    return pr.q, pr.active
            return q, active
        pool = s.support_pairs if len(s.support_pairs) else s.contact_pairs
        kmax = max(1, s.scene.min_contacts)
        k = int(rng.integers(0, min(kmax, len(pool)) + 1)) if len(pool) else 0
        # the target's configuration only steers: it is not projected onto its stratum
        active = tuple(sorted(rng.choice(pool, size=k, replace=False).tolist())) if k else ()
        return q, active

    # ------------------------------------------------------------ extension
    def _moves_object(self, state: State, target: np.ndarray) -> bool:
        s = self.space
        if len(s.object_cols) == 0:
            return False
        d = s.difference(state.q, target)[s.object_cols]
        return float(np.max(np.abs(d))) > 1e-3

    def _needs_object_motion(self, state: State, target: np.ndarray) -> bool:
        return not self.space.supported(state.active) and self._moves_object(state, target)

    def _extend(self, i: int, target: np.ndarray, target_active: tuple[int, ...]) -> None:
        s = self.space
        self.stats.extensions += 1
        node = self.states[i]
        if self._needs_object_motion(node, target):
            self._touch_and_push(i, target)
            return
        # 1. make the target's contact whose gap is smallest, if within reach
        k = self._make_nearest(i, target_active)
        if k >= 0:
            i, node = k, self.states[k]
            if self._solved_node >= 0:
                return
        # 2. move within the current stratum (a push, where the object may move)
        push = s.supported(node.active) and self._moves_object(node, target)
        if push:
            seg = self._push(node, target)
        else:
            seg = s.within(node, target, max_steps=self.cfg.extend_steps)
        self._record("within", seg)
        if seg.waypoints:
            self._add_segment(i, seg)
            return
        # 3. break a contact the target does not hold
        extra = [j for j in node.active if j not in target_active]
        if extra and self.cfg.breaks:
            seg = self._let_go(node, int(self.rng.choice(extra)), extra)
            if seg.waypoints:
                k = self._add_segment(i, seg)
                # a push that cannot go on from here is a regrasp: touch again elsewhere
                if self._solved_node < 0 and self._needs_object_motion(self.states[k], target):
                    self._touch_and_push(k, target)

    def _grow_object(self, target: np.ndarray) -> bool:
        """Extend the tree of object poses: push from the pose nearest the target's.

        The node whose object pose is nearest (in metres, rotations scaled by the object's
        radius) picks the leaf. A node of that leaf already holding contacts whose cones
        admit the motion pushes on; otherwise the object is touched anew where the cone
        admits it, after breaking the leaf's contact if no node of the leaf is free.

        False where there is no pose to start from (every one passed over, `_LEAF_FAILS`):
        with `stalled_extends` the search then extends toward the target instead.
        """
        s = self.space
        self.stats.extensions += 1
        N = len(self.states)
        dist = s.object_distances(self.Q[:N], target)
        dist[self.node_fails[:N] >= _LEAF_FAILS] = np.inf  # a pose that pushes nowhere
        i = int(np.argmin(dist))
        if not np.isfinite(dist[i]):
            return False
        key = self._object_key(self.Q[i])
        leaf = self.leaf[key]
        n0 = len(self.states)
        desired = s.difference(self.Q[i], target)
        best, best_score = -1, 0.0
        for k in leaf[-8:]:
            st = self.states[k]
            if s.supported(st.active) and self.push_fails[k] < _PUSH_FAILS:
                score = s.push_alignment(st.q, st.active, desired)
                if score > best_score:
                    best, best_score = k, score
        if best >= 0:
            seg = self._push(self.states[best], target)
            self._record("push", seg)
            if seg.waypoints:
                n = len(self.states)
                self._add_segment(best, seg)
                if len(self.states) > n:
                    return True
                # it ended on a node of the tree: the same push again, nothing new
            self.push_fails[best] += 1
        if all(self.states[k].active for k in leaf):
            if not self.cfg.breaks:
                self.node_fails[leaf] += 1  # held contacts only: nothing to touch anew with
                return True
            k = leaf[-1]
            st = self.states[k]
            seg = self._let_go(st, self._to_let_go(st, desired), list(st.active))
            if not seg.waypoints:
                self.node_fails[leaf] += 1  # a pose that cannot let go counts as one too
                return True
            if self._solved_node >= 0:
                return True
            i = self._add_segment(k, seg)
        elif self.states[i].active and not self._free_support(self.states[i])[2]:
            # the nearest node holds contacts no new one can be added to (an arm holding
            # the block): touch anew from the pose's latest node that holds none. Before,
            # that touch returned at once and counted against the pose (`_LEAF_FAILS`).
            # T-block, fresh seeds 3400-3495, 30 s, side by side: median 1.56 s against
            # 2.01 s, time ratio 0.75, but a median 11 makes / 10 breaks against 9 / 7
            i = [k for k in leaf if not self.states[k].active][-1]
        self._touch_and_push(i, target)
        if not any(self._object_key(self.Q[k]) != key for k in range(n0, len(self.states))):
            self.node_fails[leaf] += 1  # the object did not move: count it against the pose
        return True

    def _push(self, state: State, target: np.ndarray, *, max_steps: int = 0) -> Segment:
        """Push the object from `state` toward `target` (`max_steps`, 0: `extend_steps`).

        With `push_keeps_contacts` the push holds its contacts and makes no other: the
        object contacts it does not hold are surfaces the robot slides along and stops
        short of. Where that stops it before its first step, it pushes again letting
        them close. Before, 98 of 700 pushes (T-block, 8 seeds) ended when a second link
        touched the block, and the next push had to fit both cones.
        """
        s = self.space
        steps = max_steps or self.cfg.extend_steps
        if not self.cfg.push_keeps_contacts:
            return s.within(state, target, max_steps=steps, drive_object=True)
        seg = s.within(state, target, max_steps=steps, drive_object=True, avoid=s.support)
        if seg.waypoints or seg.end != "apart":
            return seg
        return s.within(state, target, max_steps=steps, drive_object=True, glide=s.support)

    def _let_go(self, state: State, first: int, pairs: list[int]) -> Segment:
        """Break `first`, or where it cannot be let go (wedged: its way off runs into a
        surface that must stay apart), the next of `pairs` that can; the last segment
        tried. T-block seed 13 (at 915f365) tried one wedged break, the hand between the
        block and an obstacle, at one pose for 8 s."""
        seg = self.space.break_contact(state, first)
        self._record("break", seg)
        for j in pairs:
            if seg.waypoints:
                break
            if j != first:
                seg = self.space.break_contact(state, j)
                self._record("break", seg)
        return seg

    def _to_let_go(self, state: State, desired: np.ndarray) -> int:
        """The contact to break for a regrasp: the one whose loss leaves the held contacts
        best able to push the object along `desired` (nv,), ties drawn at random.

        A contact kept whose cone does not admit the motion makes every new placement
        useless (a push is admitted only where every held cone admits it): on the cube,
        breaking at random left such a contact in 232 of 377 touches (seed 0, 20 s).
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
        node = self.states[i]
        missing = [p for p in wanted if p not in node.active]
        if not missing:
            return -1
        phi = s.gaps(node.q)
        p = min(missing, key=lambda k: phi[k])
        if phi[p] >= self.cfg.reach:
            return -1
        seg = s.make(node, p)
        self._record("make", seg)
        return self._add_segment(i, seg) if seg.waypoints else -1

    def _sunk(self, k: int) -> bool:
        """Whether node k holds a sticking contact sunk below `_SUNK_GAP` contact tolerances."""
        st = self.states[k]
        if not st.anchors:
            return False
        s = self.space
        phi = s.gaps(st.q)
        return any(phi[a.pair] < _SUNK_GAP * s.contact_tol for a in st.anchors)

    def _pick_pairs(self, pool: list[int], k: int) -> list[int]:
        """k distinct support pairs, each drawn by how often its contacts could be placed.

        A pair whose candidate contacts keep failing (a hand that cannot reach a low block
        without hitting the table) is tried less, never never: weights (hits+1)/(tries+2),
        a hit being a placement whose cone admits the motion asked.
        """
        k = min(k, len(pool))
        w = np.array([(self.pair_hits[p] + 1.0) / (self.pair_tries[p] + 2.0) for p in pool])
        picks = self.rng.choice(len(pool), size=k, replace=False, p=w / w.sum())
        return [int(pool[i]) for i in picks]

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
        need = max(s.scene.min_contacts - len(have), 1)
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
        node = self.states[i]
        desired = s.difference(node.q, target)
        have = [j for j in node.active if s.support[j]]
        if have and s.push_alignment(node.q, tuple(have), desired) <= 0.0:
            return  # a held cone refuses the motion: no new contact can make it admissible
        need, cols, free_support = self._free_support(node)
        if not free_support:
            return
        # the approach starts from a node of this object pose; a node pinned to the object
        # (supported, sticking) cannot slide toward the contact, and one holding a sticking
        # contact sunk near the floor of its tolerance (`_SUNK_GAP`) stops the push at its
        # first step, after the approach and the make have been paid for. Both are left
        # out before any placement is tried: where the nearest node to the placement was
        # such a node and the touch gave up only then, cube seed 1 (30 s) had placed 418
        # contacts whose one push step moved the cube, at 9 ms each, for nothing
        leaf = self.leaf.get(self._object_key(node.q), [i])
        free = [
            k for k in leaf if not (s.supported(self.states[k].active) and self.states[k].anchors)
        ] or [i]
        free = [k for k in free if not self._sunk(k)]
        if not free:
            return
        best: tuple[float, np.ndarray, tuple[int, ...]] | None = None
        for c in range(cfg.contact_candidates):
            # the inverse kinematics of a candidate starts from a robot pose that made a
            # contact before (a posture that fits: about a quarter of these place, against
            # a fifth from the node's own pose and a fifteenth from anywhere, T-block
            # scratch counts), alternating with the node's own pose; the last candidate
            # starts anywhere, for postures not seen yet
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
                # posture that placed that pair before, where there is one. From the
                # node's own pose 150 of 1163 such projections converged (cube, 4 seeds);
                # cube, 48 seeds, 30 s, back to back: median 4.16 s against 7.68 s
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
            else:
                pr = s.project(q, active, object_free=False, max_iter=20)
            ok = pr is not None and pr.converged and s.supported(pr.active)
            score = s.push_alignment(pr.q, pr.active, desired) if ok and pr is not None else -1.0
            if score > 0.0 and cfg.probe_push and pr is not None:
                # one push step from the placement itself, before the approach to it: on
                # the cube an approach and a make cost several placements, and 308 of 963
                # touches (4 seeds, 30 s; 7 of 10 that approached) approached and made a
                # contact whose push could not take its first step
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
        start = self.states[j]
        # a contact the start holds and the placement does not: let go of it first. An
        # approach holds its start's contacts, so from such a node it slid along the
        # object toward a pose that drops them and ended stuck (T-block seeds 3000-3007:
        # 146 of 226 approaches from a node holding a contact). T-block, fresh seeds
        # 3100-3295, 30 s, side by side: median 2.00 s against 2.72 s, faster on 128 of
        # the 192, geometric mean of the time ratio 0.71
        # so is a contact held on another face than the placement's, where the contact
        # keeps its face (`keep_face`): a slide to the placement would end at the edge.
        # T-block, fresh seeds 3900-3995, 30 s, side by side: see docs/planner.md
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
            start = self.states[j]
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
            state = self.states[j]
            if s.norm(s.difference(state.q, q_pre)) > 2.0 * cfg.step:
                # did not arrive (the tree keeps what it reached); where the new contacts
                # are within reach anyway, make them from here and push if the cones admit
                phi = s.gaps(state.q)
                if any(phi[p] >= cfg.reach for p in new_pairs):
                    return
                # ... and where the contacts would be made, the robot's nearest points on
                # the object now, their cones admit the motion: a make from far short of
                # the pre-contact pose lands elsewhere than the placement. On the T-block
                # (seeds 6300-6305) the push after 87 of 182 such makes was refused by its
                # cone at its first step (touches ending so took 18 % of the run). Fresh
                # seeds 6400-6495, 30 s, side by side: time ratio 0.84 (90 % bootstrap
                # 0.75-0.93), evaluations 0.85; the cube, seeds 6400-6447: evaluations
                # 1.01 (0.93-1.11). docs/planner.md
                if s.push_alignment(state.q, contact_set, desired) <= 0.0:
                    return
            for _ in range(len(new_pairs)):
                if s.supported(state.active) or all(p in state.active for p in contact_set):
                    break
                j = self._make_nearest(j, contact_set)
                if j < 0:
                    return
                state = self.states[j]
        state = self.states[j]
        if not s.supported(state.active) or self._solved_node >= 0:
            return
        seg = self._push(state, target)
        self._record("push", seg)
        if seg.waypoints:
            self._add_segment(j, seg)

    # ------------------------------------------------------------------ solve
    def solve(self, *, time_limit: float | None = None, max_nodes: int | None = None) -> PlanResult:
        """Grow the tree until a node reaches the goal or a limit is hit."""
        s = self.space
        time_limit = self.cfg.time_limit if time_limit is None else time_limit
        max_nodes = self.cfg.max_nodes if max_nodes is None else min(max_nodes, self.cfg.max_nodes)
        t0 = time.perf_counter()
        evaluations0 = s.geo.evaluations
        cfg = self.cfg
        self._start_tree()
        best: tuple[float, tuple[Waypoint, ...]] | None = None  # closest of discarded trees
        status = Status.SOLVED
        while self._solved_node < 0:
            if time.perf_counter() - t0 > time_limit:
                status = Status.TIME_LIMIT
                break
            if cfg.restart_nodes and len(self.states) >= cfg.restart_nodes:
                k = int(np.argmin(self.goal_dist))
                if best is None or self.goal_dist[k] < best[0]:
                    best = (self.goal_dist[k], self._path_to(k))
                self._new_tree()
                self._start_tree()
                self.stats.restarts += 1
                continue
            if len(self.states) >= max_nodes:
                status = Status.NODE_LIMIT
                break
            target, target_active = self._sample_target()
            if len(s.object_cols) and self.rng.random() < cfg.object_focus:
                if self.guide is not None and self.rng.random() < cfg.guide_bias:
                    self._guide_stall += 1
                    if self._guide_stall > _GUIDE_STALL:
                        self._replan_guide()
                    target = s.with_object_of(target, self.guide.next_pose(self.rng))
                if not self._grow_object(target) and cfg.stalled_extends:
                    # every object pose passed over: a uniform extension instead (the
                    # T-block runs with object_focus 1.0 so; tasks/tblock.yaml). On the
                    # cube, whose uniform extensions end a stall by themselves, the 3 of
                    # 24 seeds where it happened took twice as long
                    self._extend(self._nearest(target), target, target_active)
            else:
                self._extend(self._nearest(target), target, target_active)
        end = self._solved_node if self._solved_node >= 0 else int(np.argmin(self.goal_dist))
        path = self._path_to(end)
        if status is Status.SOLVED and cfg.drop_detours:
            path = drop_detours(s, path)
        elapsed = time.perf_counter() - t0
        goal_distance = float(self.goal_dist[end])
        if status is not Status.SOLVED and best is not None and best[0] < goal_distance:
            goal_distance, path = best  # an earlier tree came closer
        st = self.stats
        st.planning_time_s = elapsed
        st.nodes = len(self.states)
        st.makes, st.breaks, st.strata_visited = walk_counts(path)
        st.path_length = sum(
            s.length(s.difference(a.state.q, b.state.q))
            for a, b in zip(path, path[1:], strict=False)
        )
        st.rejected_projections = s.proj.rejected
        st.evaluations = s.geo.evaluations - evaluations0
        st.faults = dict(sorted(s.proj.faults.items()))
        st.goal_distance = 0.0 if status is Status.SOLVED else goal_distance
        return PlanResult(status, path, st)

    def _start_tree(self) -> None:
        """Root the (empty) tree at the start, after planning the guide from there."""
        s = self.space
        if self.cfg.guide and len(s.object_cols) and s.goal.moves_object:
            self._plan_guide(s.start_q)
        self._add(-1, (Waypoint(s.state_at(s.start_q), "start"),))

    def _plan_guide(self, start: np.ndarray) -> None:
        """Plan the object's path alone from start's object pose to the goal's; the guide
        is kept as it was when none is found."""
        cfg = self.cfg
        poses = plan_object_path(
            self.space,
            self.rng,
            clearance=cfg.guide_clearance,
            spacing=cfg.guide_spacing,
            start=start,
        )
        if poses is not None:
            self.guide = ObjectGuide(poses, cfg.guide_spacing)

    def _replan_guide(self) -> None:
        """Plan the object's path anew from the node nearest the furthest pose reached:
        the next poses of the old one may be poses the robot cannot push the object to."""
        s, g = self.space, self.guide
        assert g is not None
        self._guide_stall = 0
        N = len(self.states)
        self._plan_guide(self.Q[int(np.argmin(s.object_distances(self.Q[:N], g.poses[g.reached])))])

    def _path_to(self, k: int) -> tuple[Waypoint, ...]:
        chain = []
        while k >= 0:
            chain.append(k)
            k = self.parent[k]
        out: list[Waypoint] = []
        for k in reversed(chain):
            out.extend(self.segment[k])
        return tuple(out)
