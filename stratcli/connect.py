"""Free-space paths of the robot alone, for an approach whose straight line is blocked.

An approach to a pre-contact pose is a move of the robot with the object held still and
every object contact treated as a surface to keep off. Its straight line in the robot's
coordinates often runs through the object or the table (the far face of a block), and the
geodesic then slides along it and stops. `free_path` plans a way round with RRT-Connect
over the robot's coordinates, each edge checked by the lever bound of the gaps (a gap
changes by at most `levers @ |dq|`), so that an edge far from every surface costs one
evaluation. The path's corners are then followed one by one by the ordinary approach move,
which checks every step as it always does: this module only chooses where to aim.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from stratcli.space import StratifiedSpace

__all__ = ["free_path"]

_MARGIN_TOLS = 5.0  # a point of a free path keeps every gap above this many tolerances


class _Budget(Exception):
    """The evaluations allowed for one path are spent."""


class _Edges:
    """Validity of points and straight edges in the robot's coordinates (object still)."""

    def __init__(
        self, space: StratifiedSpace, keep_off: np.ndarray, margin: np.ndarray, budget: int
    ):
        self.space = space
        self.keep_off = keep_off
        self.margin = margin[keep_off]
        levers = space.proj.levers
        assert levers is not None
        self.levers = levers[keep_off][:, space.robot_cols]
        self.cols = space.robot_cols
        self.budget = budget
        self.evaluations = 0
        self.min_step = space.cfg.step

    def gaps(self, q: np.ndarray) -> np.ndarray:
        if self.evaluations >= self.budget:
            raise _Budget
        self.evaluations += 1
        return self.space.proj.evaluate(q)[self.keep_off]

    def free(self, gaps: np.ndarray) -> bool:
        return bool(np.all(gaps > self.margin))

    def edge(self, qa: np.ndarray, ga: np.ndarray, qb: np.ndarray) -> bool:
        """Whether the straight edge qa-qb keeps every gap above its margin (ga: the gaps
        at qa). Each step is as long as the lever bound lets every gap stay above its
        margin, and a step at least; qb itself is not evaluated (the caller has)."""
        s = self.space
        d = s.difference(qa, qb)
        x = d[self.cols]
        length = math.sqrt(float(x @ x))
        if length < 1e-12:
            return True
        rate = self.levers @ np.abs(x)  # gap change per unit of t in [0, 1]
        floor = self.min_step / length
        t, g = 0.0, ga
        while True:
            room = g - self.margin
            if np.any(room <= 0.0):
                return False
            moving = rate > 1e-12
            dt = float(np.min(room[moving] / rate[moving])) if np.any(moving) else 1.0
            t += max(dt, floor)
            if t >= 1.0:
                return True
            g = self.gaps(s.geo.integrate(qa, t * d))


def free_path(
    space: StratifiedSpace,
    rng: np.random.Generator,
    q0: np.ndarray,
    q1: np.ndarray,
    keep_off: np.ndarray,
    *,
    budget: int = 300,
    eta: float = 0.5,
) -> list[np.ndarray] | None:
    """Corners of a free path of the robot from q0 to q1 (the object as in q0), q1 last.

    Args:
        space: the stratified space.
        rng: random generator (the planner's).
        q0, q1: (nq,) the ends; q1's object coordinates are taken as q0's.
        keep_off: (npairs,) bool, the pairs whose gaps the path keeps open (those that
            must stay apart and the object contacts).
        budget: gap evaluations at most; None when they are spent.
        eta: longest edge added toward a sample [rad or m, unweighted].

    Returns:
        [q1] where the straight line is free, the corners of a shortened path otherwise,
        None where none was found within the budget (or an end is not free).
    """
    s = space
    q1 = s.with_object_of(q1, q0)
    tol = s.contact_tol
    g0_all = s.proj.evaluate(q0)
    g1_all = s.proj.evaluate(q1)
    # a gap already small at an end (a start beside the object) keeps half of it
    margin = np.minimum(_MARGIN_TOLS * tol, 0.5 * np.minimum(g0_all, g1_all))
    if np.any(margin[keep_off] <= 0.0):
        return None
    ed = _Edges(s, keep_off, margin, budget)
    g0, g1 = g0_all[keep_off], g1_all[keep_off]
    try:
        if ed.edge(q0, g0, q1):
            return [q1]
        path = _connect(ed, rng, q0, g0, q1, g1, eta)
    except _Budget:
        return None
    return _shorten(ed, path, g0)


def _steer(s: StratifiedSpace, qa: np.ndarray, qb: np.ndarray, eta: float) -> np.ndarray:
    d = s.difference(qa, qb)
    x = d[s.robot_cols]
    n = math.sqrt(float(x @ x))
    if n <= eta:
        return qb.copy()
    return s.proj.clip(s.geo.integrate(qa, (eta / n) * d))


def _connect(
    ed: _Edges,
    rng: np.random.Generator,
    q0: np.ndarray,
    g0: np.ndarray,
    q1: np.ndarray,
    g1: np.ndarray,
    eta: float,
) -> list[np.ndarray]:
    """RRT-Connect between q0 and q1 (until the budget runs out: `_Budget`); the path,
    q0 first."""
    s = ed.space
    cols = s.robot_cols
    trees: list[tuple[list[np.ndarray], list[np.ndarray], list[int]]] = [
        ([q0.copy()], [g0], [-1]),
        ([q1.copy()], [g1], [-1]),
    ]
    forward = True  # trees[0] is rooted at q0
    while True:
        a, b = trees
        sample = s.blend(q0, s.random_config(rng, q0), cols)
        new = _extend(ed, a, sample, eta)
        if new >= 0:
            target = a[0][new]
            # the other tree runs toward the new node as far as it is free
            k = _nearest(s, b[0], target)
            while True:
                q = _steer(s, b[0][k], target, eta)
                g = ed.gaps(q)
                if not ed.free(g) or not ed.edge(b[0][k], b[1][k], q):
                    break
                b[0].append(q)
                b[1].append(g)
                b[2].append(k)
                k = len(b[0]) - 1
                if _dist(s, q, target) < 1e-9:
                    # a's root to the meeting node, then back along b to its root
                    path = _chain(a, new) + _chain(b, k)[::-1][1:]
                    return path if forward else path[::-1]
        trees.reverse()
        forward = not forward


def _extend(
    ed: _Edges,
    tree: tuple[list[np.ndarray], list[np.ndarray], list[int]],
    sample: np.ndarray,
    eta: float,
) -> int:
    s = ed.space
    k = _nearest(s, tree[0], sample)
    q = _steer(s, tree[0][k], sample, eta)
    g = ed.gaps(q)
    if not ed.free(g) or not ed.edge(tree[0][k], tree[1][k], q):
        return -1
    tree[0].append(q)
    tree[1].append(g)
    tree[2].append(k)
    return len(tree[0]) - 1


def _nearest(s: StratifiedSpace, Q: list[np.ndarray], q: np.ndarray) -> int:
    D = s.differences(np.asarray(Q), q)[:, s.robot_cols]
    return int(np.argmin(np.einsum("ij,ij->i", D, D)))


def _dist(s: StratifiedSpace, qa: np.ndarray, qb: np.ndarray) -> float:
    x = s.difference(qa, qb)[s.robot_cols]
    return math.sqrt(float(x @ x))


def _chain(tree: tuple[list[np.ndarray], list[np.ndarray], list[int]], k: int) -> list[np.ndarray]:
    out = []
    while k >= 0:
        out.append(tree[0][k])
        k = tree[2][k]
    return out[::-1]


def _shorten(ed: _Edges, path: list[np.ndarray], gaps0: np.ndarray) -> list[np.ndarray]:
    """Greedy shortcuts: from each kept corner, the furthest later corner it sees (the
    path's corners as they are from where the budget runs out). path[0] is dropped."""
    out: list[np.ndarray] = []
    i, gi = 0, gaps0
    try:
        while i < len(path) - 1:
            j = len(path) - 1
            while j > i + 1 and not ed.edge(path[i], gi, path[j]):
                j -= 1
            out.append(path[j])
            i = j
            if i < len(path) - 1:
                gi = ed.gaps(path[i])
    except _Budget:
        out.extend(path[i + 1 :])
    return out
