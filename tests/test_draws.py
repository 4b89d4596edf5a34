"""The weighted draws draw what `Generator.choice` draws, on the same stream."""

from __future__ import annotations

import numpy as np
import pytest

from stratcli.draws import pick, picks


def _cases(count: int) -> list[tuple[int, np.ndarray, int]]:
    out = []
    for t in range(count):
        r = np.random.default_rng(t)
        n = int(r.integers(1, 9))
        w = r.random(n) + 5.0 * (r.random(n) < 0.3)
        w[r.random(n) < 0.2] = 0.0
        if not np.any(w > 0):
            w[0] = 1.0
        k = int(r.integers(1, int(np.count_nonzero(w)) + 1))
        out.append((t, w / w.sum(), k))
    return out


def test_picks_draw_as_choice_without_replacement() -> None:
    for t, p, k in _cases(3000):
        a, b = np.random.default_rng(t + 17), np.random.default_rng(t + 17)
        want = [int(v) for v in a.choice(len(p), size=k, replace=False, p=p)]
        assert picks(b, p, k) == want, (t, p, k)
        assert a.random() == b.random()  # the stream is left where choice leaves it


def test_pick_draws_as_choice() -> None:
    for t, p, _k in _cases(3000):
        a, b = np.random.default_rng(t + 5), np.random.default_rng(t + 5)
        assert pick(b, p) == int(a.choice(len(p), p=p)), (t, p)
        assert a.random() == b.random()


def test_picks_never_repeat_and_skip_zero_weights() -> None:
    rng = np.random.default_rng(0)
    p = np.array([0.0, 0.5, 0.0, 0.25, 0.25])
    for _ in range(200):
        got = picks(rng, p, 3)
        assert sorted(got) == [1, 3, 4]


def test_picks_refuse_more_picks_than_positive_weights() -> None:
    with pytest.raises(ValueError, match="positive weights"):
        picks(np.random.default_rng(0), np.array([0.0, 1.0, 0.0]), 2)
