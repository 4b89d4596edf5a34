"""Dropping the detours of a solved path that leave the object where it was.

The tree's path to the goal keeps every move the search made on its way there, regrasps
that came to nothing among them: a contact made and broken again a few millimetres on, a
contact let go and made once more on the same face, while the object stayed where it was.
Each counts as a make and a break. Where the path is in one stratum (the same active set
and anchors) at two waypoints with the object still in between and another stratum
visited between them, one move within that stratum from the first to the second, the
object held, replaces the detour, if it arrives. The move is the search's own (`within`),
so what it adds passes the same checks as the rest of the path.
"""

from __future__ import annotations

from stratcli.interface import Space
from stratcli.tree import Waypoint

__all__ = ["drop_detours"]

_ARRIVED = 0.01  # a move ends this many steps (weighted norm) from the waypoint at most
_TRIES = 2  # later waypoints tried per waypoint, the furthest first


def _same_leaf(a: Waypoint, b: Waypoint) -> bool:
    sa, sb = a.state, b.state
    if sa.active != sb.active or sa.faces != sb.faces or len(sa.anchors) != len(sb.anchors):
        return False
    return all(
        x.pair == y.pair and (x.local1 == y.local1).all() and (x.local2 == y.local2).all()
        for x, y in zip(sa.anchors, sb.anchors, strict=True)
    )


def drop_detours(space: Space, path: tuple[Waypoint, ...]) -> tuple[Waypoint, ...]:
    """`path` with its detours through other strata, the object still, replaced by moves
    within one stratum where such a move arrives; the path itself where none does.

    Where the path is about to leave a stratum, moves are tried from the waypoint where
    it entered that stratum (the furthest later waypoint only) and from the waypoint
    itself (`_TRIES` later waypoints, the furthest first), each toward a later waypoint
    on the same leaf with the object at the same pose all the way: a move within the leaf,
    the object held, that ends within `_ARRIVED` steps of it replaces what lies between.
    """
    n = len(path)
    if n < 3:
        return path
    step = space.cfg.step
    keys = [space.object_key(w.state.q) for w in path]
    out: list[Waypoint] = [path[0]]
    at = {0: 0}  # path index -> index in `out`, for the waypoints kept as they were
    entered = 0  # the path index where the current stratum (and object pose) began
    i = 0
    while i < n - 1:
        spliced = False
        if path[i + 1].state.active != path[i].state.active:
            end = i
            while end + 1 < n and keys[end + 1] == keys[i]:
                end += 1
            starts = [(entered, 1), (i, _TRIES)] if entered < i else [(i, _TRIES)]
            for a, tries in starts:
                j = _splice(space, path, a, i, end, tries, step)
                if j is not None:
                    del out[at[a] + 1 :]
                    out.extend(j[1])
                    i = j[0]
                    at[i] = len(out) - 1
                    spliced = True
                    break
        if spliced:
            continue
        out.append(path[i + 1])
        at[i + 1] = len(out) - 1
        if path[i + 1].state.active != path[i].state.active or keys[i + 1] != keys[i]:
            entered = i + 1
        i += 1
    return tuple(out)


def _splice(
    space: Space,
    path: tuple[Waypoint, ...],
    a: int,
    i: int,
    end: int,
    tries: int,
    step: float,
) -> tuple[int, list[Waypoint]] | None:
    """The first of up to `tries` later waypoints j (in (i + 1, end], the furthest
    first, on a's leaf, another stratum between) that a move from a reaches, and the
    move's waypoints; None where none does."""
    for j in range(end, i + 1, -1):
        if tries == 0:
            break
        b = path[j]
        if not _same_leaf(path[a], b):
            continue
        if all(path[k].state.active == b.state.active for k in range(i + 1, j)):
            continue  # no detour between
        tries -= 1
        seg = _connect(space, path[a], b, step)
        if seg is not None:
            return j, seg
    return None


def _connect(space: Space, a: Waypoint, b: Waypoint, step: float) -> list[Waypoint] | None:
    """The waypoints of a move within a's leaf from a to b, the object held, ending with
    b itself; None where the move does not arrive or leaves the leaf."""
    move = "within" if a.state.active else "free"
    gap = space.norm(space.difference(a.state.q, b.state.q))
    if gap <= _ARRIVED * step:
        end = Waypoint(b.state, move)
        return [end] if space.step_clear(a, end) else None
    steps = int(gap / step) + 4
    seg = space.within(a.state, b.state.q, max_steps=steps, object_free=False)
    if seg.end != "reached" or not seg.waypoints:
        return None
    if any(not _same_leaf(w, b) for w in seg.waypoints):
        return None
    last = seg.waypoints[-1]
    if space.norm(space.difference(last.state.q, b.state.q)) > _ARRIVED * step:
        return None
    # the hop onto b is the one step here the move did not take itself
    end = Waypoint(b.state, move)
    if not space.step_clear(last, end):
        return None
    return [*seg.waypoints, end]
