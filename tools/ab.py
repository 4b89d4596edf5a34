"""Two versions of stratcli timed side by side in one process, seed by seed.

Each version is imported from its own checkout (`git worktree add /tmp/base <rev>`), its
modules then put aside, so both run in this one process on one core; seeds alternate
which version goes first. Prints each version's total planning time (after the scene is
built) and the ratios, second over first.

    taskset -c 0 python tools/ab.py /tmp/base . tasks/tblock.yaml 0,1,2,3
"""

from __future__ import annotations

import importlib
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path


def load(checkout: str) -> tuple[Callable, Callable]:
    """`load_scene` and `plan_scene` of the stratcli in `checkout`."""
    root = str(Path(checkout).resolve())
    sys.path.insert(0, root)
    scene = importlib.import_module("stratcli.scene")
    solve = importlib.import_module("stratcli.solve")
    for name in [k for k in sys.modules if k == "stratcli" or k.startswith("stratcli.")]:
        del sys.modules[name]
    sys.path.remove(root)
    return scene.load_scene, solve.plan_scene


if __name__ == "__main__":
    first, second, task, seeds = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
    versions = [load(first), load(second)]
    scenes = [v[0](task) for v in versions]
    times: list[list[float]] = [[], []]
    for seed in (int(s) for s in seeds.split(",")):
        for i in (0, 1) if seed % 2 == 0 else (1, 0):
            t0 = time.perf_counter()
            versions[i][1](scenes[i], seed=seed)
            times[i].append(time.perf_counter() - t0)
    a, b = times
    ratios = [y / x for x, y in zip(a, b, strict=True)]
    print(
        f"{task}: {first} {sum(a):.2f} s, {second} {sum(b):.2f} s over {len(a)} seeds; "
        f"ratio of totals {sum(b) / sum(a):.3f}, "
        f"median per-seed ratio {statistics.median(ratios):.3f}"
    )
