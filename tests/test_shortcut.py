"""Dropping a solved path's detours that leave the object where it was."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stratcli.planner import walk_counts
from stratcli.scene import load_scene
from stratcli.shortcut import drop_detours
from stratcli.space import StratifiedSpace, Waypoint

TASKS = Path(__file__).resolve().parents[1] / "tasks"


def _detour(space: StratifiedSpace) -> tuple[Waypoint, ...]:
    """Start, make the floor contact, let it go, and move on: a make and a break that a
    free move from the start to the end does without."""
    path = [Waypoint(space.state_at(space.start_q), "start")]
    floor = [p.name for p in space.pairs].index("floor")
    for move in (
        lambda st: space.make(st, floor),
        lambda st: space.break_contact(st, floor),
    ):
        seg = move(path[-1].state)
        assert seg.waypoints
        path.extend(seg.waypoints)
    target = path[-1].state.q.copy()
    target[0] += 0.1
    seg = space.within(path[-1].state, target, max_steps=10)
    assert seg.waypoints and not seg.waypoints[-1].state.active
    path.extend(seg.waypoints)
    return tuple(path)


def test_a_detour_through_a_contact_is_dropped() -> None:
    space = StratifiedSpace(load_scene(TASKS / "point2d.yaml"))
    path = _detour(space)
    assert walk_counts(path)[:2] == (1, 1)
    out = drop_detours(space, path)
    assert walk_counts(out)[:2] == (0, 0)
    assert out[0] is path[0] and out[-1].state is path[-1].state
    assert all(not w.state.active for w in out)
    # a path of steps no longer than the planner's, each free
    for a, b in zip(out, out[1:], strict=False):
        assert space.norm(space.difference(a.state.q, b.state.q)) <= space.cfg.step * 1.001
        assert np.all(space.gaps(b.state.q) > space.contact_tol)


def test_a_path_that_visits_each_stratum_once_is_kept() -> None:
    space = StratifiedSpace(load_scene(TASKS / "point2d.yaml"))
    path = _detour(space)
    # up to the make's end: free, then the floor, never back
    made = next(k for k, w in enumerate(path) if w.state.active)
    head = path[: made + 1]
    assert drop_detours(space, head) == head


def test_a_detour_whose_last_hop_is_not_clear_is_kept() -> None:
    """The hop onto the waypoint a splice rejoins is the one step the move did not take
    itself: where it is not clear, the detour stays."""
    space = StratifiedSpace(load_scene(TASKS / "point2d.yaml"))
    path = _detour(space)
    hops: list[tuple[Waypoint, Waypoint]] = []

    def refuse(a: Waypoint, b: Waypoint) -> bool:
        hops.append((a, b))
        return False

    space.step_clear = refuse  # type: ignore[method-assign]
    out = drop_detours(space, path)
    assert hops, "a splice was tried"
    assert out == path
