"""A guide for the object: a path of its poses alone, planned before the stratified search.

With a passive object most of a run is spent finding the way the object can go (around an
obstacle, turning as it goes), one costly touch-and-push at a time. The object's own
path, with the robot left out and only the pairs nothing but the object moves (the block
against the obstacles), is a small planning problem of a few coordinates that costs
milliseconds. The stratified search still decides every contact: the guide only says
which object pose the next growth should aim at, and the search keeps its uniform targets
beside it, so a guide the robot cannot follow slows the search down but does not stop it.

The path is found by RRT-Connect over the object's coordinates (the metric of
`Space.object_distances`), shortened by shortcuts and resampled at a fixed
spacing.
"""

from __future__ import annotations

import numpy as np

from stratcli.interface import Space

__all__ = ["ObjectGuide", "plan_object_path"]


class ObjectGuide:
    """Object poses from start to goal and the furthest one the tree has reached.

    Args:
        poses: (G, nq) configurations whose object coordinates are the guide's poses.
        spacing: the distance between consecutive poses; a node within half of it of
            a pose has reached that pose.
    """

    def __init__(self, poses: np.ndarray, spacing: float):
        self.poses = poses
        self.spacing = float(spacing)
        self.reached = 0  # index of the furthest pose a node has come near

    def __len__(self) -> int:
        return len(self.poses)

    def update(self, space: Space, q: np.ndarray, ahead: int = 4) -> bool:
        """Advance `reached` if q's object pose is near one of the next `ahead` poses."""
        k0 = self.reached + 1
        if k0 >= len(self.poses):
            return False
        d = space.object_distances(self.poses[k0 : k0 + ahead], q)
        near = np.flatnonzero(d <= 0.5 * self.spacing)
        if not len(near):
            return False
        self.reached = k0 + int(near[-1])
        return True

    def next_pose(self, rng: np.random.Generator, lead: int = 2) -> np.ndarray:
        """One of the `lead` poses past the furthest reached (the last pose at the end)."""
        k = self.reached + 1 + int(rng.integers(lead))
        return self.poses[min(k, len(self.poses) - 1)]


def _dist(space: Space, qa: np.ndarray, qb: np.ndarray) -> float:
    """Object distance from qa's pose to qb's (the metric of `object_distances`)."""
    return space.object_distance(qb, qa)


def _clear_segment(
    space: Space, qa: np.ndarray, qb: np.ndarray, clearance: float, res: float
) -> bool:
    """Whether the object's straight move qa -> qb keeps `clearance` (checked every `res`)."""
    d = space.difference(qa, qb)
    n = max(1, int(np.ceil(_dist(space, qa, qb) / res)))
    for t in range(1, n + 1):
        if space.object_clearance(space.object_step(qa, d * (t / n))) < clearance:
            return False
    return True


def _steer(space: Space, qa: np.ndarray, qb: np.ndarray, step: float) -> np.ndarray:
    """qa moved toward qb by at most `step` in the object metric."""
    length = _dist(space, qa, qb)
    if length <= step:
        return qb.copy()
    return space.object_step(qa, space.difference(qa, qb) * (step / length))


def plan_object_path(
    space: Space,
    rng: np.random.Generator,
    *,
    clearance: float,
    spacing: float,
    max_iter: int = 1500,
    shortcuts: int = 60,
    start: np.ndarray | None = None,
) -> np.ndarray | None:
    """Object poses (G, nq) from the start's (or `start`'s) to the goal's, or None if
    none was found.

    Every pose keeps `clearance` from the obstacles (less where the start or the goal
    itself is closer). The robot coordinates of every row are the start's.
    """
    start = space.start_q.copy() if start is None else space.with_object_of(space.start_q, start)
    goal = space.goal.apply(start)
    clearance = min(clearance, space.object_clearance(start), space.object_clearance(goal))
    clearance = max(clearance, 0.0)
    res = 0.5 * spacing
    trees: list[list[np.ndarray]] = [[start], [goal]]
    parents: list[list[int]] = [[-1], [-1]]
    # each tree's configurations as rows of one array too, for the nearest-node query
    rows = [np.empty((64, len(start))), np.empty((64, len(start)))]
    rows[0][0], rows[1][0] = start, goal

    def extend(t: int, qt: np.ndarray) -> int:
        """Grow tree t one step toward qt; the new node's index or -1 if blocked."""
        nodes = trees[t]
        n = len(nodes)
        i = int(np.argmin(space.object_distances(rows[t][:n], qt)))
        qn = _steer(space, nodes[i], qt, spacing)
        if not _clear_segment(space, nodes[i], qn, clearance, res):
            return -1
        if n == len(rows[t]):
            rows[t] = np.concatenate([rows[t], np.empty_like(rows[t])])
        rows[t][n] = qn
        nodes.append(qn)
        parents[t].append(i)
        return n

    joint: tuple[int, int] | None = None
    for it in range(max_iter):
        a = it % 2
        qr = space.random_object_pose(rng, start)
        k = extend(a, qr)
        if k < 0:
            continue
        # connect the other tree toward the new node as far as it goes
        qk = trees[a][k]
        b = 1 - a
        while True:
            kb = extend(b, qk)
            if kb < 0:
                break
            if _dist(space, qk, trees[b][kb]) < 1e-9:
                joint = (k, kb) if a == 0 else (kb, k)
                break
        if joint is not None:
            break
    if joint is None:
        return None
    path = _chain(trees[0], parents[0], joint[0])[::-1] + _chain(trees[1], parents[1], joint[1])
    path = _shortcut(space, rng, path, clearance, res, shortcuts)
    return _resample(space, path, spacing)


def _chain(nodes: list[np.ndarray], parents: list[int], k: int) -> list[np.ndarray]:
    out = []
    while k >= 0:
        out.append(nodes[k])
        k = parents[k]
    return out


def _shortcut(
    space: Space,
    rng: np.random.Generator,
    path: list[np.ndarray],
    clearance: float,
    res: float,
    tries: int,
) -> list[np.ndarray]:
    """Replace stretches of the path by straight moves that keep the clearance."""
    for _ in range(tries):
        if len(path) < 3:
            break
        i, j = sorted(rng.choice(len(path), size=2, replace=False).tolist())
        if j - i < 2:
            continue
        if _clear_segment(space, path[i], path[j], clearance, res):
            path = path[: i + 1] + path[j:]
    return path


def _resample(space: Space, path: list[np.ndarray], spacing: float) -> np.ndarray:
    """The path's poses every `spacing` along it (its ends kept)."""
    out = [path[0]]
    for qa, qb in zip(path, path[1:], strict=False):
        n = max(1, int(np.ceil(_dist(space, qa, qb) / spacing)))
        d = space.difference(qa, qb)
        out.extend(space.object_step(qa, d * (t / n)) for t in range(1, n + 1))
    return np.asarray(out)
