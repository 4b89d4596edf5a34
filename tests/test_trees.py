"""A refactor keeps the trees: every shipped task plans seeds 0-3 exactly as stored.

The fingerprint (node, evaluation and extension counts, segments by move and end, a hash
of the path) is tools/trees.py's; regenerate tests/data/trees.json with
`python tools/trees.py --write` only where a change is meant to change the search.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("trees", ROOT / "tools" / "trees.py")
assert _spec is not None and _spec.loader is not None
trees = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(trees)

STORED = json.loads((ROOT / "tests" / "data" / "trees.json").read_text())


@pytest.mark.parametrize("key", sorted(STORED))
def test_the_same_seed_plans_the_same_tree(key: str) -> None:
    task, seed = key.split("/")
    assert trees.fingerprint(task, int(seed)) == STORED[key]


def test_the_store_covers_every_task_and_seed() -> None:
    assert sorted(STORED) == sorted(f"{t}/{s}" for t in trees.TASKS for s in trees.SEEDS)
