"""Whether two benches of a task grew the same trees, seed by seed.

A tree is compared by what a seed repeats exactly whatever the machine's speed: its node
count, makes, breaks, restarts and path length (the planning time is not, and neither are
the distance evaluations where a change only checks fewer steps after the search). Seeds
that hit a time limit in either bench are reported apart, since the clock cut their trees.

    strat bench tasks/tblock.yaml --trials 48 --time-limit 1000 --no-simulate --out /tmp/now
    python tools/same_trees.py results/tblock /tmp/now/tblock
"""

from __future__ import annotations

import sys
from pathlib import Path

from stratcli.bench import read_trials

KEYS = ("nodes", "makes", "breaks", "restarts")


def trials(folder: str) -> dict[int, dict[str, object]]:
    """A bench folder's trials by seed."""
    rows = read_trials(Path(folder) / "trials.jsonl")
    return {int(r["seed"]): r for r in rows}  # type: ignore[call-overload]


def tree(r: dict[str, object]) -> tuple[object, ...]:
    return (*(r[k] for k in KEYS), round(float(r["path_length"]), 6))  # type: ignore[arg-type]


def compare(
    a: dict[int, dict[str, object]], b: dict[int, dict[str, object]]
) -> tuple[list[int], list[int], list[int]]:
    """Seeds in both benches: the same trees, different trees, cut by a time limit."""
    same, differ, cut = [], [], []
    for s in sorted(set(a) & set(b)):
        if "time_limit" in (a[s]["status"], b[s]["status"]):
            cut.append(s)
        elif tree(a[s]) == tree(b[s]):
            same.append(s)
        else:
            differ.append(s)
    return same, differ, cut


if __name__ == "__main__":
    first, second = sys.argv[1], sys.argv[2]
    benches = trials(first), trials(second)
    same, differ, cut = compare(*benches)
    commits = [str(t[min(t)].get("commit")) for t in benches]  # in the order named
    print(f"{first} against {second} (commits {', '.join(commits)}):")
    print(f"  {len(same)} seeds the same trees, {len(differ)} different: {differ}")
    print(f"  {len(cut)} cut by a time limit in either: {cut}")
