"""The scene's scale: scaled planner settings a task leaves unset are derived from it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from stratcli.config import PlannerConfig
from stratcli.scale import SCALED, SceneScale
from stratcli.scene import load_scene
from stratcli.space import StratifiedSpace
from tests.markers import needs_menagerie

TASKS = Path(__file__).resolve().parents[1] / "tasks"
DEFAULTS = {k: float(PlannerConfig.model_fields[k].default) for k in SCALED}


def test_a_scene_no_smaller_than_a_tabletop_keeps_the_defaults() -> None:
    got = SceneScale(object_radius=0.0, goal_distance=0.0, robot_clearance=math.inf).derived()
    assert got == DEFAULTS
    far = SceneScale(object_radius=0.0, goal_distance=2.0, robot_clearance=0.05).derived()
    assert far == DEFAULTS  # ten guide poses 0.2 apart, clearances of 5 cm: no smaller


def test_each_size_sets_its_settings() -> None:
    got = SceneScale(object_radius=0.1, goal_distance=0.2, robot_clearance=0.004).derived()
    assert got["step"] == pytest.approx(0.04)  # 0.4 of the radius
    assert got["guide_spacing"] == pytest.approx(0.02)  # ten poses from start to goal
    assert got["reach"] == pytest.approx(0.02)  # five clearances
    assert got["cutoff"] == pytest.approx(0.02)
    assert got["standoff"] == pytest.approx(0.008)  # two
    assert got["slide_gap"] == pytest.approx(0.002)  # half of one


def test_a_setting_the_task_gives_is_kept() -> None:
    scale = SceneScale(object_radius=0.1, goal_distance=0.2, robot_clearance=0.004)
    cfg = scale.resolve(PlannerConfig.model_validate({"step": 0.01, "standoff": 0.03}))
    assert (cfg.step, cfg.standoff) == (0.01, 0.03)
    assert cfg.reach == pytest.approx(0.02)
    assert scale.resolve(cfg) == cfg  # resolving twice changes nothing
    # queries reach as far as contacts are made from: the task's reach, where it sets one
    assert cfg.cutoff == cfg.reach
    assert scale.resolve(PlannerConfig.model_validate({"reach": 0.08})).cutoff == 0.08


def _scene_without_planner_keys(task: str, tmp_path: Path) -> StratifiedSpace:
    data = yaml.safe_load((TASKS / f"{task}.yaml").read_text())
    data["planner"] = {}
    model = data["model"]
    for key in ("mjcf", "scene"):
        if key in model:
            model[key] = str(TASKS / model[key])
    path = tmp_path / f"{task}.yaml"
    path.write_text(yaml.safe_dump(data))
    return StratifiedSpace(load_scene(path))


def test_the_planar_block_is_measured(tmp_path: Path) -> None:
    space = _scene_without_planner_keys("planar_push", tmp_path)
    m = space.model
    block = [g for g in range(m.ngeom) if m.body(int(m.geom_bodyid[g])).name == "block"]
    assert space.scale.object_radius == pytest.approx(float(m.geom_rbound[block].max()))
    assert math.isinf(space.scale.robot_clearance)  # a disc has no links of its own
    # the goal 0.36 m away, turned 90 degrees at the block's radius
    expect = math.hypot(0.36, 0.5 * math.pi * space.object_scale[-1])
    assert space.scale.goal_distance == pytest.approx(expect)
    assert space.cfg.step == pytest.approx(0.4 * space.scale.object_radius)
    assert space.cfg.guide_spacing == pytest.approx(expect / 10)
    assert space.cfg.standoff == DEFAULTS["standoff"]
    # a settings change is resolved the same way, a key it sets kept
    space.cfg = space.cfg.model_copy(update={"step": 0.01})
    assert space.cfg.step == 0.01
    assert space.cfg.guide_spacing == pytest.approx(expect / 10)


@needs_menagerie
def test_the_hand_s_own_clearance_shrinks_its_gaps(tmp_path: Path) -> None:
    space = _scene_without_planner_keys("cube", tmp_path)
    own = space.topo.robot_self_pairs()
    assert own and all(not space.pairs[i].contact for i in own)
    gaps = space.gaps(space.start_q)[own]
    assert space.scale.robot_clearance == pytest.approx(float(np.min(gaps)), abs=1e-9)
    assert 0.004 < space.scale.robot_clearance < 0.008  # a finger base beside its middle link
    cfg = space.cfg
    assert cfg.standoff < DEFAULTS["standoff"] and cfg.slide_gap < DEFAULTS["slide_gap"]
    assert space.geo.cutoff == cfg.cutoff < DEFAULTS["cutoff"]
    # the cube's 120 degree turn at its 55 mm radius: guide poses 12 degrees apart
    assert cfg.guide_spacing == pytest.approx(space.scale.goal_distance / 10)


def test_strat_plan_names_the_settings_it_derived(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from stratcli.cli import app

    data = yaml.safe_load((TASKS / "planar_push.yaml").read_text())
    data["model"]["mjcf"] = str(TASKS / data["model"]["mjcf"])
    data["planner"] = {"step": 0.02, "time_limit": 30.0}
    task = tmp_path / "push.yaml"
    task.write_text(yaml.safe_dump(data))
    res = CliRunner().invoke(app, ["plan", str(task), "--out", str(tmp_path / "p.json")])
    assert res.exit_code == 0, res.output
    line = " ".join(res.output.split())
    assert "derived settings guide_spacing 0.0373" in line  # the task's step is not derived
    assert "step 0.02" not in line.split("derived settings")[1]
