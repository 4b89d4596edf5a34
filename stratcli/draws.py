"""Weighted draws from a generator, cheaper than `Generator.choice` at the search's sizes.

`Generator.choice` with probabilities validates them and sets up on every call, which
costs about five times the draw for a handful of candidates. These helpers run the same
algorithm on the same stream (a cumulative sum searched with uniform doubles, drawn again
for repeats when drawing without replacement), so a seed draws what it drew before;
tests/test_draws.py holds them to `Generator.choice` draw for draw.
"""

from __future__ import annotations

import numpy as np

__all__ = ["pick", "picks"]


def pick(rng: np.random.Generator, p: np.ndarray) -> int:
    """One index drawn with probabilities `p` (sum 1): `rng.choice(len(p), p=p)`."""
    cdf = np.cumsum(p)
    cdf /= cdf[-1]
    return int(cdf.searchsorted(rng.random(), side="right"))


def picks(rng: np.random.Generator, p: np.ndarray, k: int) -> list[int]:
    """k distinct indices drawn with probabilities `p` (sum 1, at least k of them
    positive): `rng.choice(len(p), size=k, replace=False, p=p)`."""
    if k == 1:
        return [pick(rng, p)]
    if np.count_nonzero(p > 0.0) < k:
        raise ValueError(f"{k} distinct picks need {k} positive weights: {p}")
    p = p.copy()
    found: list[int] = []
    while len(found) < k:
        x = rng.random(k - len(found))
        if found:
            p[found] = 0.0
        cdf = np.cumsum(p)
        cdf /= cdf[-1]
        new = cdf.searchsorted(x, side="right")
        _, first = np.unique(new, return_index=True)
        first.sort()
        found.extend(int(v) for v in new.take(first))
    return found
