"""Tests of stratcli.walk: the counts of a walk over strata, against the planner's own."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Collection, Hashable
from pathlib import Path
from types import SimpleNamespace

from hypothesis import given
from hypothesis import strategies as st

from stratcli import planner
from stratcli.plan import load_plan
from stratcli.walk import walk_counts


def test_an_empty_path_visits_no_stratum() -> None:
    assert walk_counts([]) == (0, 0, 0)


def test_one_waypoint_is_one_stratum() -> None:
    assert walk_counts([{"floor"}]) == (0, 0, 1)


def test_a_make_then_a_swap_then_a_break() -> None:
    path = [(), ("a",), ("a",), ("b",), ()]
    # a is made, then a broken and b made in one step, then b broken: 4 strata.
    assert walk_counts(path) == (2, 2, 4)


def test_labels_are_sets() -> None:
    assert walk_counts([[0, 1], [1, 0], [1, 1, 0]]) == (0, 0, 1)
    assert walk_counts([frozenset(), [2, 2], (2,)]) == (1, 0, 2)


def test_coming_back_to_a_stratum_counts_it_again() -> None:
    assert walk_counts([(), (0,), ()]) == (1, 1, 3)


labels = st.lists(st.lists(st.integers(0, 4), max_size=4), max_size=12)


@given(labels)
def test_equals_the_planners_count(actives: list[list[int]]) -> None:
    path = [SimpleNamespace(state=SimpleNamespace(active=tuple(a))) for a in actives]
    assert walk_counts(actives) == planner.walk_counts(path)  # type: ignore[arg-type]


@given(labels)
def test_makes_minus_breaks_is_the_change_in_contacts(actives: list[list[int]]) -> None:
    makes, breaks, strata = walk_counts(actives)
    sets: list[Collection[Hashable]] = [set(a) for a in actives]
    if sets:
        assert makes - breaks == len(sets[-1]) - len(sets[0])
    assert 0 <= strata <= len(actives)


def test_the_shipped_plans_count_their_labels_so() -> None:
    plans = sorted((Path(__file__).resolve().parents[1] / "results").glob("**/plans/*.json"))
    assert plans
    for path in plans:
        plan = load_plan(path)
        makes, breaks, _ = walk_counts([w.active for w in plan.waypoints])
        assert (makes, breaks) == (plan.stats.makes, plan.stats.breaks), path


def test_it_imports_without_numpy() -> None:
    code = "import sys; sys.modules['numpy'] = None; import stratcli.walk; print('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
