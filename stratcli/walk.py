"""Counting a walk over strata: the contacts made and broken along a path, and its strata.

The one definition of these counts. It needs only the active sets, so it imports nothing
but the standard library (no numpy): a report or a checker can count from a plan's labels.
"""

from __future__ import annotations

from collections.abc import Collection, Hashable, Sequence

__all__ = ["walk_counts", "walk_steps"]


def walk_counts(actives: Sequence[Collection[Hashable]]) -> tuple[int, int, int]:
    """Contacts made, contacts broken and strata visited along a path, from its labels.

    Each label is read as a set, so its order and any repeats do not count.

    Args:
        actives: The active set A_k of each waypoint, start first (pair indices or names).

    Returns:
        (makes, breaks, strata): makes = sum over k of |A_k minus A_k-1|, breaks = sum of
        |A_k-1 minus A_k|, and strata = 1 + the number of steps whose label changes
        (0 for an empty path). A path that comes back to a stratum counts it again.
    """
    makes = breaks = 0
    strata = 1 if actives else 0
    previous: set[Hashable] | None = None
    for active in actives:
        current = set(active)
        if previous is not None:
            makes += len(current - previous)
            breaks += len(previous - current)
            if current != previous:
                strata += 1
        previous = current
    return makes, breaks, strata


def walk_steps(actives: Sequence[Collection[Hashable]]) -> list[tuple[int, int]]:
    """Per waypoint, the contacts made and broken on arriving there ((0, 0) at the start):
    the terms `walk_counts` sums."""
    out: list[tuple[int, int]] = []
    previous: set[Hashable] | None = None
    for active in actives:
        current = set(active)
        if previous is None:
            out.append((0, 0))
        else:
            out.append((len(current - previous), len(previous - current)))
        previous = current
    return out
