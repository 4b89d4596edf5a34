"""Tests of `stratcli.press`: a solved path's held contacts pressed in (`planner.press`).

planar_push's disc sticks to the block; its plans are short to make (a fraction of a
second each)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from stratcli.check import check_plan
from stratcli.plan import load_plan
from stratcli.scene import load_scene
from stratcli.solve import plan_task
from stratcli.space import StratifiedSpace

TASKS = Path(__file__).resolve().parents[1] / "tasks"


def with_press(tmp_path: Path, press: float) -> Path:
    """tasks/planar_push.yaml with `planner.press` set, written beside its model's path."""
    task = yaml.safe_load((TASKS / "planar_push.yaml").read_text())
    task["model"]["mjcf"] = str(TASKS / "planar_push.xml")
    task["planner"]["press"] = press
    path = tmp_path / f"planar_push_press{press:g}.yaml"
    path.write_text(yaml.safe_dump(task))
    return path


def held_gaps(task: Path, plan_file: Path) -> np.ndarray:
    """The gap of every held contact at every waypoint of a plan [contact tolerances]."""
    space = StratifiedSpace(load_scene(task))
    names = [p.name for p in space.pairs]
    gaps = []
    for w in load_plan(plan_file).waypoints:
        phi = space.proj.evaluate(np.array(w.qpos))
        gaps += [phi[names.index(a)] / space.contact_tol for a in w.active]
    return np.array(gaps)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_solved_path_holds_its_contacts_pressed_in_and_still_checks(
    tmp_path: Path, seed: int
) -> None:
    pressed, kept = with_press(tmp_path, 0.4), with_press(tmp_path, 0.0)
    gaps = {}
    for task in (pressed, kept):
        out = tmp_path / task.stem / "plan.json"
        outcome = plan_task(task, seed=seed, out=out, time_limit=60.0)
        assert outcome.result.solved
        report = check_plan(out)
        assert report.ok, report.violations[:3]
        gaps[task] = held_gaps(task, out)
    # the search holds a contact at half a tolerance; pressed, at -0.4 (its sticking
    # anchor moved as far), never below the pins' floor of -0.5
    assert np.median(gaps[kept]) == pytest.approx(0.5, abs=0.05)
    assert np.median(gaps[pressed]) == pytest.approx(-0.4, abs=0.05)
    assert gaps[pressed].min() >= -0.5 - 1e-6


def test_pressing_keeps_the_object_and_the_labels(tmp_path: Path) -> None:
    pressed, kept = with_press(tmp_path, 0.4), with_press(tmp_path, 0.0)
    plans = []
    for task in (pressed, kept):
        out = tmp_path / task.stem / "plan.json"
        plan_task(task, seed=0, out=out, time_limit=60.0)
        plans.append(load_plan(out))
    a, b = plans
    assert [w.active for w in a.waypoints] == [w.active for w in b.waypoints]
    obj = slice(2, 5)  # block_x, block_y, block_yaw after pusher_x, pusher_y
    assert np.allclose(
        [w.qpos[obj] for w in a.waypoints], [w.qpos[obj] for w in b.waypoints], atol=1e-12
    )
