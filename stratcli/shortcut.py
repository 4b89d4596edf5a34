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

from stratcli.space import StratifiedSpace, Waypoint

__all__ = ["drop_detours"]

_ARRIVED = 0.01  # a move ends this many steps (weighted norm) from the waypoint at most
_TRIES = 3  # later waypoints tried per waypoint, the furthest first


def _same_leaf(a: Waypoint, b: Waypoint) -> bool:
    sa, sb = a.state, b.state
    if sa.active != sb.active or sa.faces != sb.faces or len(sa.anchors) != len(sb.anchors):
        return False
    return all(
        x.pair == y.pair and (x.local1 == y.local1).all() and (x.local2 == y.local2).all()
        for x, y in zip(sa.anchors, sb.anchors, strict=True)
    )


def drop_detours(space: StratifiedSpace, path: tuple[Waypoint, ...]) -> tuple[Waypoint, ...]:
    """`path` with its detours through other strata, the object still, replaced by moves
    within one stratum where such a move arrives; the path itself where none does.

    From each waypoint, the furthest later waypoints on the same leaf with the object at
    the same pose all the way and another stratum between are tried (`_TRIES` of them):
    a move within the leaf from the first toward the second, the object held, that ends
    on that leaf within `_ARRIVED` steps of it replaces what lies between.
    """
    n = len(path)
    if n < 3:
        return path
    step = space.cfg.step
    keys = [space.object_key(w.state.q) for w in path]
    out: list[Waypoint] = [path[0]]
    i = 0
    while i < n - 1:
        end = i
        while end + 1 < n and keys[end + 1] == keys[i]:
            end += 1
        tried = 0
        j = end
        spliced = False
        while j > i + 1 and tried < _TRIES:
            a, b = path[i], path[j]
            detour = any(path[k].state.active != a.state.active for k in range(i + 1, j))
            if detour and _same_leaf(a, b):
                tried += 1
                seg = _connect(space, a, b, step)
                if seg is not None:
                    out.extend(seg)
                    i, spliced = j, True
                    break
            j -= 1
        if not spliced:
            out.append(path[i + 1])
            i += 1
    return tuple(out)


def _connect(
    space: StratifiedSpace, a: Waypoint, b: Waypoint, step: float
) -> list[Waypoint] | None:
    """The waypoints of a move within a's leaf from a to b, the object held, ending with
    b itself; None where the move does not arrive or leaves the leaf."""
    move = "within" if a.state.active else "free"
    gap = space.norm(space.difference(a.state.q, b.state.q))
    if gap <= _ARRIVED * step:
        return [Waypoint(b.state, move)]
    steps = int(gap / step) * 2 + 8
    seg = space.within(a.state, b.state.q, max_steps=steps, object_free=False)
    if seg.end != "reached" or not seg.waypoints:
        return None
    if any(not _same_leaf(w, b) for w in seg.waypoints):
        return None
    last = seg.waypoints[-1].state.q
    if space.norm(space.difference(last, b.state.q)) > _ARRIVED * step:
        return None
    return [*seg.waypoints, Waypoint(b.state, move)]
