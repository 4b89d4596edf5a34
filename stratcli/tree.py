"""The search tree and what its nodes hold: states, waypoints, segments (numpy only).

A state is a point of the stratified space with its label (the active set, the sticking
anchors that name its leaf, the faces its contacts keep); a move returns a segment of
labelled waypoints and the reason it ended; the tree keeps one node per distinct state.
Nothing here knows MuJoCo: the planner core and its tests run on any `Space`.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from stratcli.walk import walk_counts as count_walk

__all__ = ["Anchor", "State", "Waypoint", "End", "Segment", "Tree", "walk_counts"]


@dataclass(frozen=True)
class Anchor:
    """A sticking contact's recorded point: the same world point in both body frames [m]."""

    pair: int
    local1: np.ndarray  # (3,) in body1's frame
    local2: np.ndarray  # (3,) in body2's frame


@dataclass(frozen=True)
class State:
    """A point of the stratified space: configuration, active set and sticking anchors.

    Two states with the same active set but different anchors lie on different leaves.
    `faces` holds, for each held pair that keeps its face, the bit mask of the object's
    face planes its contact has stayed on since it was made (`stratcli.faces`).
    """

    q: np.ndarray  # (nq,) a copy, never a view of MjData
    active: tuple[int, ...]  # sorted pair indices
    anchors: tuple[Anchor, ...] = field(default=())
    faces: tuple[tuple[int, int], ...] = field(default=())  # (pair, plane mask)

    def anchor_of(self, pair: int) -> Anchor | None:
        """The anchor of a sticking pair held in this state, if any."""
        for a in self.anchors:
            if a.pair == pair:
                return a
        return None


@dataclass(frozen=True)
class Waypoint:
    """One configuration along a move, labelled with its active set and anchors."""

    state: State
    move: str  # "start" | "free" | "within" | "make" | "break" (the move that produced it)


class End(enum.StrEnum):
    """Why a move ended (its segment holds the waypoints up to there)."""

    REACHED = "reached"  # at the target
    CONTACT = "contact"  # a contact closed: the segment ends relabelled
    GOAL = "goal"  # the goal test holds
    BROKEN = "broken"  # the contact let go is open to the standoff
    STEPS = "steps"  # the step cap
    STUCK = "stuck"  # no progress toward the target
    CONE = "cone"  # the object's motion leaves a contact cone (or no push is admitted)
    FACE = "face"  # a contact that keeps its face would move onto another one
    PROJECTION = "projection"  # the projection back onto the stratum failed
    LIMIT = "limit"  # a joint limit
    LICQ = "licq"  # the constraint rows are dependent
    MIDPOINT = "midpoint"  # a piece of the step cannot be made free or labelled
    PENETRATION = "penetration"  # a step would sink into a contact pair
    APART = "apart"  # a step would touch a pair that must stay apart
    PHYSICS = "physics"  # physics takes the push off its stratum (`mechanics: simulated`)


@dataclass(frozen=True)
class Segment:
    """The outcome of one move: the waypoints it produced (possibly none) and why it ended."""

    waypoints: tuple[Waypoint, ...]
    end: str  # an `End`

    @property
    def last(self) -> State | None:
        return self.waypoints[-1].state if self.waypoints else None


def walk_counts(path: tuple[Waypoint, ...] | list[Waypoint]) -> tuple[int, int, int]:
    """Contacts made, contacts broken and strata visited along a path (`stratcli.walk`)."""
    return count_walk([wp.state.active for wp in path])


def state_key(state: State) -> tuple[object, ...]:
    """What tells two states apart: configuration, active set, anchors and faces kept."""
    anchors = tuple((a.pair, a.local1.tobytes(), a.local2.tobytes()) for a in state.anchors)
    return (np.asarray(state.q).tobytes(), state.active, anchors, state.faces)


class Tree:
    """Nodes, each reached from its parent by a segment of waypoints; one per state.

    Args:
        capacity: the most nodes it will hold.
        nq: the configuration's size.
    """

    def __init__(self, capacity: int, nq: int):
        self.Q = np.zeros((capacity, nq))  # node configurations, preallocated
        self.states: list[State] = []
        self.parent: list[int] = []
        self.segment: list[tuple[Waypoint, ...]] = []  # waypoints from parent to node
        self.at_pose: dict[bytes, list[int]] = {}  # the object's pose -> nodes holding it
        self._node_of: dict[tuple[object, ...], int] = {}  # a state's key -> its node
        self.node_fails = np.zeros(capacity, dtype=np.intp)  # object growths that failed
        self.push_fails = np.zeros(capacity, dtype=np.intp)  # pushes that moved nothing

    def __len__(self) -> int:
        return len(self.states)

    def add(self, parent: int, wps: tuple[Waypoint, ...], pose: bytes) -> tuple[int, bool]:
        """The node at the end of `wps`, reached from `parent`, and whether it is new: a
        state the tree already holds is not added again (a move repeated from a node
        toward the same target would otherwise start its failure counts afresh)."""
        state = wps[-1].state
        key = state_key(state)
        if key in self._node_of:
            return self._node_of[key], False
        k = len(self.states)
        self._node_of[key] = k
        self.Q[k] = state.q
        self.states.append(state)
        self.parent.append(parent)
        self.segment.append(wps)
        self.at_pose.setdefault(pose, []).append(k)
        return k, True

    def nearest(
        self,
        q: np.ndarray,
        differences: Callable[[np.ndarray, np.ndarray], np.ndarray],
        w: np.ndarray,
        among: list[int] | None = None,
    ) -> int:
        """The node (of all, or of `among`) nearest q: the least w-weighted square norm
        of the tangent differences (N, nv) that `differences(Q, q)` gives."""
        if among is None:
            D = differences(self.Q[: len(self.states)], q)
            return int(np.argmin(D * D @ w))
        idx = np.array(among)
        D = differences(self.Q[idx], q)
        return int(idx[np.argmin(D * D @ w)])

    def path_to(self, k: int) -> tuple[Waypoint, ...]:
        """The waypoints from the root to node k."""
        chain = []
        while k >= 0:
            chain.append(k)
            k = self.parent[k]
        out: list[Waypoint] = []
        for k in reversed(chain):
            out.extend(self.segment[k])
        return tuple(out)
