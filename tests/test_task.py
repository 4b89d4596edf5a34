"""Tests of the YAML task schema and loader (no MuJoCo model is built here)."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import pytest
import yaml

from stratcli.config import PlannerConfig
from stratcli.errors import TaskError
from stratcli.task import Task, dotted_key, load_task, task_from_dict

TASKS = Path(__file__).resolve().parents[1] / "tasks"
DATA = Path(__file__).resolve().parent / "data"


def example(name: str = "planar_push") -> dict[str, Any]:
    """A fresh copy of an example task as parsed YAML."""
    return yaml.safe_load((TASKS / f"{name}.yaml").read_text())


def rejected(data: object, path: str = "t.yaml") -> str:
    """The message of the TaskError that validating `data` raises."""
    with pytest.raises(TaskError) as info:
        task_from_dict(data, path)
    message = str(info.value)
    assert message.startswith(path)
    assert "\n" not in message
    return message


# ---------------------------------------------------------------------------------------
# The examples


@pytest.mark.parametrize("name", ["planar_push", "point2d"])
def test_example_tasks_load(name: str) -> None:
    task = load_task(TASKS / f"{name}.yaml")
    assert isinstance(task, Task)
    assert task.name == name
    assert task.model.mjcf == f"{name}.xml"


def test_planar_push_values() -> None:
    task = load_task(TASKS / "planar_push.yaml")
    assert task.passive == ["block_x", "block_y", "block_yaw"]
    assert [p.kind for p in task.pairs] == ["contact", "apart", "apart"]
    push, raw = task.pairs[0], example()["pairs"][0]
    assert (push.name, push.body1, push.body2) == ("push", "pusher", "block")
    assert push.cone_deg == raw.get("cone_deg", 90) and push.support == raw.get("support", False)
    assert push.stick == raw.get("stick", False)
    assert task.goal.se2 is not None
    assert task.goal.se2.joints == ("block_x", "block_y", "block_yaw")
    assert task.goal.se2.pos_tol > 0 and task.goal.se2.yaw_tol_deg > 0
    assert isinstance(task.planner, PlannerConfig)
    assert task.start.qpos is not None
    assert set(task.start.qpos) == {"pusher_x", "pusher_y", "block_x", "block_y", "block_yaw"}


def test_defaults() -> None:
    data = example("point2d")
    del data["planner"], data["seed"], data["description"]
    task = task_from_dict(data, "t.yaml")
    assert task.description == ""
    assert task.lock == {} and task.passive == []
    assert task.min_contacts == 1 and task.seed == 0
    assert task.planner == PlannerConfig.model_validate({})
    pair = task.pairs[0]
    assert (pair.kind, pair.stick, pair.cone_deg, pair.support) == ("contact", False, 90.0, False)
    assert pair.geoms1 is None and pair.geoms2 is None
    assert task.model.prefix == ""


def test_robot_model_section() -> None:
    task = load_task(DATA / "franka_block.yaml")
    model = task.model
    assert (model.robot, model.entry, model.scene) == (
        "franka_emika_panda",
        "panda",
        "franka_table.xml",
    )
    assert model.attach_site == "robot_base" and model.attach_body is None and model.mjcf is None


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        (0.25, 0.25),
        (2, 2.0),
        ([1, 0, 0, 0], (1.0, 0.0, 0.0, 0.0)),
        ([0.1, 0.2, 0.3, 1, 0, 0, 0], (0.1, 0.2, 0.3, 1.0, 0.0, 0.0, 0.0)),
        (
            {"axis": [0, 0, 2], "angle_deg": 90},
            (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)),
        ),
    ],
)
def test_start_qpos_forms(value: object, expected: object) -> None:
    data = example()
    data["start"]["qpos"]["block_yaw"] = value
    task = task_from_dict(data, "t.yaml")
    assert task.start.qpos is not None
    assert task.start.qpos["block_yaw"] == pytest.approx(expected)


# ---------------------------------------------------------------------------------------
# Files and YAML


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.yaml"
    with pytest.raises(TaskError, match="no such task file") as info:
        load_task(path)
    assert str(path) in str(info.value)


def test_yaml_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("name: broken\nmodel:\n  mjcf: [a.xml\npairs: []\n")
    with pytest.raises(TaskError) as info:
        load_task(path)
    message = str(info.value)
    assert str(path) in message and "YAML does not parse" in message
    assert "line 4" in message


def test_yaml_duplicate_key_names_both_lines(tmp_path: Path) -> None:
    path = tmp_path / "twice.yaml"
    path.write_text("name: a\nseed: 1\nname: b\n")
    with pytest.raises(TaskError) as info:
        load_task(path)
    message = str(info.value)
    assert "'name' given twice (first on line 1)" in message and "line 3" in message


def test_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "empty.yaml"
    path.write_text("# nothing\n")
    with pytest.raises(TaskError, match="empty"):
        load_task(path)


def test_top_level_not_a_mapping() -> None:
    message = rejected([1, 2])
    assert "(top level)" in message and "valid dictionary" in message


def test_directory_is_not_a_task(tmp_path: Path) -> None:
    with pytest.raises(TaskError, match="cannot read"):
        load_task(tmp_path)


# ---------------------------------------------------------------------------------------
# Schema errors: key, expectation and finding in one paragraph


def test_unknown_key_suggests_close_key() -> None:
    data = example()
    data["pairs"][2]["bodyy2"] = data["pairs"][2].pop("body2")
    message = rejected(data)
    assert "pairs[2].bodyy2: unknown key 'bodyy2' (did you mean 'body2'?" in message
    assert "valid keys here: name, body1, body2" in message
    assert "pairs[2].body2: required key is missing" in message


def test_unknown_top_level_key_suggests() -> None:
    data = example()
    data["pasive"] = data.pop("passive")
    message = rejected(data)
    assert "pasive: unknown key 'pasive' (did you mean 'passive'?" in message


def test_unknown_planner_key_suggests() -> None:
    data = example()
    data["planner"]["stepp"] = 0.1
    message = rejected(data)
    assert "planner.stepp: unknown key 'stepp' (did you mean 'step'?" in message


def test_unknown_nested_goal_key_suggests() -> None:
    data = example()
    data["goal"]["se2"]["pos_tols"] = 0.1
    assert "goal.se2.pos_tols: unknown key 'pos_tols' (did you mean 'pos_tol'?" in rejected(data)


def test_unknown_key_without_close_match() -> None:
    data = example()
    data["zzzz"] = 1
    message = rejected(data)
    assert "zzzz: unknown key 'zzzz' (valid keys here: name, description, model" in message
    assert "did you mean" not in message


def test_missing_required_key() -> None:
    data = example()
    del data["pairs"][1]["body2"]
    assert "pairs[1].body2: required key is missing" in rejected(data)


def test_wrong_type_names_expected_and_found() -> None:
    data = example()
    data["pairs"][0]["cone_deg"] = "wide"
    message = rejected(data)
    assert "pairs[0].cone_deg: input should be a valid number" in message
    assert "found 'wide'" in message


def test_wrong_kind_literal() -> None:
    data = example()
    data["pairs"][1]["kind"] = "touch"
    message = rejected(data)
    assert "pairs[1].kind: input should be 'contact' or 'apart'" in message
    assert "found 'touch'" in message


@pytest.mark.parametrize("value", [0, -0.01])
@pytest.mark.parametrize("key", ["pos_tol", "yaw_tol_deg"])
def test_se2_tolerance_must_be_positive(key: str, value: float) -> None:
    data = example()
    data["goal"]["se2"][key] = value
    message = rejected(data)
    assert f"goal.se2.{key}: input should be greater than 0" in message
    assert f"found {value}" in message


@pytest.mark.parametrize("value", [0, -1])
def test_joint_goal_tolerance_must_be_positive(value: float) -> None:
    data = example()
    data["goal"] = {"joints": {"block_x": {"value": 0.3, "tol": value}}}
    assert "goal.joints.block_x.tol: input should be greater than 0" in rejected(data)


def test_ball_goal_tolerance_and_axis() -> None:
    data = example()
    data["goal"] = {"ball": {"joint": "j", "axis": [0, 0, 1], "angle_deg": 9, "tol_deg": 0}}
    assert "goal.ball.tol_deg: input should be greater than 0" in rejected(data)
    data["goal"]["ball"].update(tol_deg=1, axis=[0, 0, 0])
    assert "goal.ball.axis: expected a non-zero axis, found [0.0, 0.0, 0.0]" in rejected(data)


@pytest.mark.parametrize(("value", "words"), [(0, "greater than 0"), (91, "less than or equal")])
def test_cone_angle_range(value: float, words: str) -> None:
    data = example()
    data["pairs"][0]["cone_deg"] = value
    assert f"pairs[0].cone_deg: input should be {words}" in rejected(data)


def test_not_a_number_rejected() -> None:
    data = example()
    data["goal"]["se2"]["x"] = float("nan")
    assert "goal.se2.x: input should be a finite number" in rejected(data)


def test_min_contacts_not_negative() -> None:
    data = example()
    data["min_contacts"] = -1
    assert "min_contacts: input should be greater than or equal to 0" in rejected(data)


def test_pairs_not_empty() -> None:
    data = example()
    data["pairs"] = []
    assert "pairs: list should have at least 1 item" in rejected(data)


def test_se2_needs_three_joints() -> None:
    data = example()
    data["goal"]["se2"]["joints"] = ["block_x", "block_y"]
    assert "goal.se2.joints: tuple should have at least 3 items" in rejected(data)


def test_model_needs_exactly_one_source() -> None:
    data = example()
    data["model"] = {}
    assert "model: expected exactly one of 'mjcf' or 'robot'" in rejected(data)
    data["model"] = {"mjcf": "a.xml", "robot": "leap_hand", "scene": "s.xml"}
    assert "model: expected exactly one of 'mjcf' or 'robot'" in rejected(data)


def test_robot_needs_scene() -> None:
    data = example()
    data["model"] = {"robot": "franka_emika_panda"}
    assert "model.scene: required with 'robot'" in rejected(data)


def test_mjcf_rejects_robot_keys() -> None:
    data = example()
    data["model"]["entry"] = "panda"
    assert "model.entry: only allowed with 'robot', not with 'mjcf'" in rejected(data)


def test_attach_site_or_body() -> None:
    data = example()
    data["model"] = {"robot": "r", "scene": "s.xml", "attach_site": "a", "attach_body": "b"}
    assert "model.attach_body: expected at most one of 'attach_site' or 'attach_body'" in (
        rejected(data)
    )


@pytest.mark.parametrize("key", ["stick", "cone_deg", "support", "keep_face"])
def test_contact_options_not_on_apart_pairs(key: str) -> None:
    data = example()
    data["pairs"][1][key] = 30 if key == "cone_deg" else True
    assert f"pairs[1].{key}: only allowed with kind: contact, found kind: apart" in rejected(data)


def test_start_needs_keyframe_or_qpos() -> None:
    data = example()
    data["start"] = {}
    assert "start: expected 'keyframe', a non-empty 'qpos', or both" in rejected(data)


def test_goal_needs_a_part() -> None:
    data = example()
    data["goal"] = {}
    assert "goal: expected at least one of 'joints', 'se2', 'ball' or 'active'" in rejected(data)


@pytest.mark.parametrize(
    ("value", "words"),
    [
        ("left", "expected a number (hinge/slide joint), a quaternion [w, x, y, z]"),
        (True, "expected a number"),
        ([0, 0, 0, 0], "expected a non-zero quaternion, found [0, 0, 0, 0]"),
        ([1, 2], "expected a number"),
        (10**400, "expected a number"),
        ({"axis": [0, 0, 1]}, "expected a number 'angle_deg', found None"),
        ({"axis": [0, 0], "angle_deg": 3}, "expected a non-zero 'axis' [x, y, z]"),
        ({"axis": [0, 0, 1], "angle": 3}, "expected only the keys 'axis' and 'angle_deg'"),
    ],
)
def test_bad_start_qpos_value(value: object, words: str) -> None:
    data = example()
    data["start"]["qpos"]["block_yaw"] = value
    assert f"start.qpos.block_yaw: {words}" in rejected(data)


def test_many_problems_in_one_paragraph() -> None:
    data = example()
    data["seed"] = -1
    data["goal"]["se2"]["pos_tol"] = 0
    del data["name"]
    message = rejected(data)
    assert message.startswith("t.yaml has 3 problems: ")
    assert "name: required key is missing" in message
    assert "goal.se2.pos_tol" in message and "seed: input should be" in message


def test_errors_from_a_file_name_the_file(tmp_path: Path) -> None:
    data = copy.deepcopy(example())
    data["pairs"][0]["body3"] = "x"
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(TaskError) as info:
        load_task(path)
    assert str(info.value).startswith(f"{path} is not a valid task: pairs[0].body3")


def test_dotted_key() -> None:
    assert dotted_key(("pairs", 3, "body2")) == "pairs[3].body2"
    assert dotted_key(("goal", "se2", "pos_tol")) == "goal.se2.pos_tol"
    assert dotted_key(()) == "(top level)"
    assert dotted_key(("lock", "x", "[key]")) == "lock.x (key)"


def test_docs_list_every_planner_setting_with_its_default() -> None:
    """docs/task-format.md's planner table stays in step with PlannerConfig."""
    from stratcli.config import PlannerConfig

    doc = (Path(__file__).resolve().parents[1] / "docs" / "task-format.md").read_text()
    for name, field in PlannerConfig.model_fields.items():
        assert f"| `{name}` | {field.default} |" in doc, name


def test_the_search_guards_are_planner_settings_with_their_old_values() -> None:
    """The guards that were module constants of the planner keep their values as defaults
    (every shipped task plans the same tree), and their bounds refuse nonsense."""
    from pydantic import ValidationError

    cfg = PlannerConfig()
    assert (cfg.pose_fail_limit, cfg.push_fail_limit, cfg.push_nodes) == (4, 2, 8)
    assert (cfg.guide_stall_limit, cfg.sunk_gap) == (30, -0.4)
    for bad in ({"pose_fail_limit": 0}, {"push_nodes": 0}, {"sunk_gap": 0.1}):
        with pytest.raises(ValidationError):
            PlannerConfig(**bad)
