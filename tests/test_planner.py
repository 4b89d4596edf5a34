"""The planner on the two self-contained tasks: solved, re-checked clean, deterministic."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stratcli.check import check_plan
from stratcli.plan import dumps_plan
from stratcli.planner import Planner, walk_counts
from stratcli.scene import load_scene
from stratcli.solve import plan_scene, plan_task, to_plan
from stratcli.space import StratifiedSpace

TASKS = Path(__file__).resolve().parents[1] / "tasks"
SEEDS = range(10)


@pytest.mark.parametrize("task", ["point2d", "planar_push"])
def test_ten_seeds_solved_and_checked(task: str, tmp_path: Path) -> None:
    for seed in SEEDS:
        out = tmp_path / f"{task}-{seed}.json"
        outcome = plan_task(TASKS / f"{task}.yaml", seed=seed, out=out, time_limit=60.0)
        assert outcome.result.solved, f"{task} seed {seed}: {outcome.result.status}"
        report = check_plan(out)
        assert report.ok, f"{task} seed {seed}: {report.violations[:5]}"
        st = outcome.plan.stats
        assert (report.makes, report.breaks) == (st.makes, st.breaks)


def test_point2d_ends_in_the_corner_stratum() -> None:
    scene = load_scene(TASKS / "point2d.yaml")
    result = plan_scene(scene, seed=0)
    names = {p.name for p in scene.pairs}
    last = result.path[-1].state
    assert {scene.pairs[i].name for i in last.active} == names == {"floor", "wall"}
    assert result.path[0].state.active == ()


def test_planar_push_moves_the_block_only_in_contact() -> None:
    scene = load_scene(TASKS / "planar_push.yaml")
    space = StratifiedSpace(scene)
    result = Planner(space, seed=1).solve(time_limit=60.0)
    assert result.solved
    obj = space.object_cols
    moved = 0
    for a, b in zip(result.path, result.path[1:], strict=False):
        d = space.difference(a.state.q, b.state.q)[obj]
        if np.max(np.abs(d)) > 1e-9:
            moved += 1
            assert space.supported(a.state.active) and space.supported(b.state.active)
    assert moved > 0
    makes, breaks, strata = walk_counts(result.path)
    assert makes >= 1 and strata >= 2


def test_same_seed_same_plan(tmp_path: Path) -> None:
    scene = load_scene(TASKS / "planar_push.yaml")
    texts = []
    for _ in range(2):
        r = plan_scene(scene, seed=3, time_limit=60.0)
        plan = to_plan(scene, r, seed=3, plan_path=tmp_path / "p.json")
        d = plan.to_dict()
        d["stats"]["planning_time_s"] = 0.0  # the one field that is a measurement
        texts.append(dumps_plan(type(plan).from_dict(d)))
    assert texts[0] == texts[1]


def test_every_node_lies_on_its_stratum() -> None:
    scene = load_scene(TASKS / "planar_push.yaml")
    space = StratifiedSpace(scene)
    planner = Planner(space, seed=2)
    planner.solve(time_limit=60.0)
    tol = scene.planner.contact_tol
    for state in planner.states[:400]:
        phi = space.gaps(state.q)
        for i, p in enumerate(scene.pairs):
            if i in state.active:
                assert phi[i] <= tol + 1e-9
            else:
                assert phi[i] > tol - 1e-9 if p.contact else phi[i] > 0
