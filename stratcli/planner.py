"""The stratified RRT: one tree whose nodes carry (q, active set, sticking anchors).

The planner knows the `Space` interface (`stratcli.interface`: targets, a metric, and
the make / within / break moves), not MuJoCo or YAML. Toward each sampled target an extension tries,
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
import math
import time
from dataclasses import dataclass, field

import numpy as np

from stratcli.guide import ObjectGuide, plan_object_path
from stratcli.interface import Space
from stratcli.shortcut import drop_detours
from stratcli.touch import Touch
from stratcli.tree import Segment, State, Tree, Waypoint, walk_counts

__all__ = ["Status", "PlanStats", "PlanResult", "Planner", "walk_counts"]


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
    restarts: int = 0  # trees discarded for a fresh one (`restart_stall`, `restart_nodes`)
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


class Planner(Touch):
    """A single RRT over the strata of a space.

    Args:
        space: the stratified space.
        seed: seed of the random generator; the same seed gives the same tree.
    """

    def __init__(self, space: Space, *, seed: int):
        self.space = space
        self.cfg = space.cfg
        self.rng = np.random.default_rng(seed)
        self._new_tree()
        w = np.zeros(space.nv)
        w[space.all_cols] = space.weights[space.all_cols]
        self.w = w
        self.stats = PlanStats()
        npairs = len(space.support)
        self.pair_tries = np.zeros(npairs)  # contact candidates tried per pair
        self.pair_hits = np.zeros(npairs)  # ... and placed (projection converged)
        self.placed: list[tuple[int, np.ndarray]] = []  # (pair, q) of contacts placed

    def _new_tree(self) -> None:
        """An empty tree (what a restart discards; the pair statistics and the postures
        that placed contacts are kept: they describe the robot and the object)."""
        self.tree = Tree(self.cfg.max_nodes + 64, self.space.nq)
        self.goal_dist: list[float] = []
        self._closest = math.inf  # the least goal distance of the tree's nodes so far
        self._closer_at = 0  # the tree's size when that last fell by a step (`restart_stall`)
        # a step of 1 % of the start's distance, not of the closest's: near the goal the
        # latter lets a tree that no longer gets anywhere creep on until the time limit
        self._closer_step = 0.01 * self.space.goal.distance(self.space.start_q, ())
        self._solved_node = -1
        self.guide: ObjectGuide | None = None  # the object's path alone, planned in solve
        self._guide_stall = 0  # growths aimed at the guide since it last advanced

    @property
    def states(self) -> list[State]:
        """The tree's node states, in the order they were added."""
        return self.tree.states

    @property
    def node_fails(self) -> np.ndarray:
        """Per node: object growths from its pose that moved nothing."""
        return self.tree.node_fails

    @property
    def push_fails(self) -> np.ndarray:
        """Per node: pushes from it that moved nothing."""
        return self.tree.push_fails

    # ------------------------------------------------------------------ tree
    def _object_key(self, q: np.ndarray) -> bytes:
        return self.space.object_key(q)

    def _add(self, parent: int, wps: tuple[Waypoint, ...]) -> int:
        """Add a node at the end of `wps`, reached from `parent`; its index (the node
        that holds it already, where the tree has its state)."""
        state = wps[-1].state
        k, new = self.tree.add(parent, wps, self._object_key(state.q))
        if not new:
            return k
        gd = self.space.goal.distance(state.q, state.active)
        self.goal_dist.append(gd)
        if gd < self._closest - self._closer_step:
            self._closest, self._closer_at = gd, len(self.goal_dist)
        if gd <= self.space.goal.margin and self._solved_node < 0:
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
        return self.tree.nearest(q, self.space.differences, self.w, among)

    def _record(self, move: str, seg: Segment) -> None:
        key = f"{move}:{seg.end}"
        self.stats.moves[key] = self.stats.moves.get(key, 0) + 1

    # --------------------------------------------------------------- targets
    def _sample_target(self) -> tuple[np.ndarray, tuple[int, ...]]:
        s, rng = self.space, self.rng
        q = s.random_config(rng, s.start_q)
        if rng.random() < self.cfg.goal_bias:
            q = s.goal.apply(q)
            active = tuple(s.goal.active)
            if active:
                pr = s.project(q, active, object_free=False)
                if pr.converged:
                    return pr.q, pr.active
            return q, active
        pool = s.support_pairs if len(s.support_pairs) else s.contact_pairs
        kmax = max(1, s.min_contacts)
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
        node = self.tree.states[i]
        if self._needs_object_motion(node, target):
            self._touch_and_push(i, target)
            return
        # 1. make the target's contact whose gap is smallest, if within reach
        k = self._make_nearest(i, target_active)
        if k >= 0:
            i, node = k, self.tree.states[k]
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
                if self._solved_node < 0 and self._needs_object_motion(self.tree.states[k], target):
                    self._touch_and_push(k, target)

    def _grow_object(self, target: np.ndarray) -> bool:
        """Extend the tree of object poses: push from the pose nearest the target's.

        The node whose object pose is nearest (in metres, rotations scaled by the object's
        radius) picks the pose_nodes. A node of that pose_nodes already holding contacts whose cones
        admit the motion pushes on; otherwise the object is touched anew where the cone
        admits it, after breaking the pose_nodes's contact if no node of the pose_nodes is free.

        False where there is no pose to start from (every one passed over, `pose_fail_limit`):
        with `stalled_extends` the search then extends toward the target instead.
        """
        s = self.space
        self.stats.extensions += 1
        N = len(self.tree.states)
        dist = s.object_distances(self.tree.Q[:N], target)
        dist[self.tree.node_fails[:N] >= self.cfg.pose_fail_limit] = np.inf  # poses passed over
        i = int(np.argmin(dist))
        if not np.isfinite(dist[i]):
            return False
        key = self._object_key(self.tree.Q[i])
        pose_nodes = self.tree.at_pose[key]
        n0 = len(self.tree.states)
        desired = s.difference(self.tree.Q[i], target)
        best, best_score = -1, 0.0
        for k in pose_nodes[-self.cfg.push_nodes :]:
            st = self.tree.states[k]
            if s.supported(st.active) and self.tree.push_fails[k] < self.cfg.push_fail_limit:
                score = s.push_alignment(st.q, st.active, desired)
                if score > best_score:
                    best, best_score = k, score
        if best >= 0:
            seg = self._push(self.tree.states[best], target)
            self._record("push", seg)
            if seg.waypoints:
                n = len(self.tree.states)
                self._add_segment(best, seg)
                if len(self.tree.states) > n:
                    return True
                # it ended on a node of the tree: the same push again, nothing new
            self.tree.push_fails[best] += 1
        if all(self.tree.states[k].active for k in pose_nodes):
            if not self.cfg.breaks:
                self.tree.node_fails[pose_nodes] += (
                    1  # held contacts only: nothing to touch anew with
                )
                return True
            k = pose_nodes[-1]
            st = self.tree.states[k]
            seg = self._let_go(st, self._to_let_go(st, desired), list(st.active))
            if not seg.waypoints:
                self.tree.node_fails[pose_nodes] += 1  # a pose that cannot let go counts as one too
                return True
            if self._solved_node >= 0:
                return True
            i = self._add_segment(k, seg)
        elif self.tree.states[i].active and not self._free_support(self.tree.states[i])[2]:
            # the nearest node holds contacts no new one can be added to (an arm holding
            # the block): touch anew from the pose's latest node that holds none, where a
            # touch from the nearest would return at once and count against the pose
            # (docs/experiments/2026-12-18-touch-anew-free-node.md)
            i = [k for k in pose_nodes if not self.tree.states[k].active][-1]
        self._touch_and_push(i, target)
        if not any(
            self._object_key(self.tree.Q[k]) != key for k in range(n0, len(self.tree.states))
        ):
            self.tree.node_fails[pose_nodes] += (
                1  # the object did not move: count it against the pose
            )
        return True

    def _push(self, state: State, target: np.ndarray, *, max_steps: int = 0) -> Segment:
        """Push the object from `state` toward `target` (`max_steps`, 0: `extend_steps`).

        With `push_keeps_contacts` the push holds its contacts and makes no other: the
        object contacts it does not hold are surfaces the robot slides along and stops
        short of. Where that stops it before its first step, it pushes again letting
        them close. A second contact closing mid-push leaves the next push to fit both
        cones (docs/experiments/2026-12-18-push-keeps-contacts.md).
        """
        s = self.space
        steps = max_steps or self.cfg.extend_steps
        if not self.cfg.push_keeps_contacts:
            return s.within(state, target, max_steps=steps, drive_object=True)
        seg = s.within(state, target, max_steps=steps, drive_object=True, avoid=s.support)
        if seg.waypoints or seg.end != "apart":
            return seg
        return s.within(state, target, max_steps=steps, drive_object=True, glide=s.support)

    # ------------------------------------------------------------------ solve
    def solve(self, *, time_limit: float | None = None, max_nodes: int | None = None) -> PlanResult:
        """Grow the tree until a node reaches the goal or a limit is hit."""
        s = self.space
        time_limit = self.cfg.time_limit if time_limit is None else time_limit
        max_nodes = self.cfg.max_nodes if max_nodes is None else min(max_nodes, self.cfg.max_nodes)
        t0 = time.perf_counter()
        evaluations0 = s.evaluations
        cfg = self.cfg
        self._start_tree()
        best: tuple[float, tuple[Waypoint, ...]] | None = None  # closest of discarded trees
        status = Status.SOLVED
        while self._solved_node < 0:
            if time.perf_counter() - t0 > time_limit:
                status = Status.TIME_LIMIT
                break
            if self._stalled():
                k = int(np.argmin(self.goal_dist))
                if best is None or self.goal_dist[k] < best[0]:
                    best = (self.goal_dist[k], self._path_to(k))
                self._new_tree()
                self._start_tree()
                self.stats.restarts += 1
                continue
            if len(self.tree.states) >= max_nodes:
                status = Status.NODE_LIMIT
                break
            target, target_active = self._sample_target()
            if len(s.object_cols) and self.rng.random() < cfg.object_focus:
                if self.guide is not None and self.rng.random() < cfg.guide_bias:
                    self._guide_stall += 1
                    if self._guide_stall > cfg.guide_stall_limit:
                        self._replan_guide()
                    target = s.with_object_of(target, self.guide.next_pose(self.rng))
                if not self._grow_object(target) and cfg.stalled_extends:
                    # every object pose passed over: a uniform extension instead (the
                    # T-block runs with object_focus 1.0 so; tasks/tblock.yaml); off where
                    # uniform extensions end a stall by themselves, as on the cube
                    # (docs/experiments/2026-12-21-every-growth-object-growth.md)
                    self._extend(self._nearest(target), target, target_active)
            else:
                self._extend(self._nearest(target), target, target_active)
        end = self._solved_node if self._solved_node >= 0 else int(np.argmin(self.goal_dist))
        path = self._path_to(end)
        if status is Status.SOLVED and cfg.drop_detours:
            path = drop_detours(s, path)
        if status is Status.SOLVED:
            path = tuple(s.press(list(path)))
        elapsed = time.perf_counter() - t0
        goal_distance = float(self.goal_dist[end])
        if status is not Status.SOLVED and best is not None and best[0] < goal_distance:
            goal_distance, path = best  # an earlier tree came closer
        st = self.stats
        st.planning_time_s = elapsed
        st.nodes = len(self.tree.states)
        st.makes, st.breaks, st.strata_visited = walk_counts(path)
        st.path_length = sum(
            s.length(s.difference(a.state.q, b.state.q))
            for a, b in zip(path, path[1:], strict=False)
        )
        st.rejected_projections = s.rejected
        st.evaluations = s.evaluations - evaluations0
        st.faults = dict(sorted(s.faults.items()))
        st.goal_distance = 0.0 if status is Status.SOLVED else goal_distance
        return PlanResult(status, path, st)

    def _stalled(self) -> bool:
        """Whether the tree is to be discarded for a fresh one: it has `restart_nodes`
        nodes, or it has grown `restart_stall` times since it last came closer to the
        goal by 1 % of the start's distance and holds `restart_floor` nodes, doubled for
        each restart so far."""
        cfg, n = self.cfg, len(self.tree.states)
        if cfg.restart_nodes and n >= cfg.restart_nodes:
            return True
        floor = cfg.restart_floor * 2**self.stats.restarts
        return bool(cfg.restart_stall) and n >= floor and n >= cfg.restart_stall * self._closer_at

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
        N = len(self.tree.states)
        self._plan_guide(
            self.tree.Q[int(np.argmin(s.object_distances(self.tree.Q[:N], g.poses[g.reached])))]
        )

    def _path_to(self, k: int) -> tuple[Waypoint, ...]:
        return self.tree.path_to(k)
