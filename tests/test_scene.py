"""Tests of building scenes from tasks: models, name resolution, start, goal and errors."""

from __future__ import annotations

import math
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stratcli.errors import ModelError, TaskError
from stratcli.scene import (
    Scene,
    build_scene,
    inspect_model,
    load_scene,
    model_from_xml,
)
from stratcli.task import load_task, task_from_dict

TASKS = Path(__file__).resolve().parents[1] / "tasks"
DATA = Path(__file__).resolve().parent / "data"


def example(name: str = "planar_push", folder: Path = TASKS) -> dict[str, Any]:
    """A fresh copy of an example task as parsed YAML."""
    return yaml.safe_load((folder / f"{name}.yaml").read_text())


def build(data: dict[str, Any], folder: Path = TASKS) -> Scene:
    """Builds a task given as a dict, as if it were a file in `folder`."""
    path = folder / "edited.yaml"
    return build_scene(task_from_dict(data, path), path)


def task_error(data: dict[str, Any], folder: Path = TASKS) -> str:
    """The message of the TaskError that building `data` raises."""
    with pytest.raises(TaskError) as info:
        build(data, folder)
    message = str(info.value)
    assert message.startswith(str(folder / "edited.yaml") + ": ")
    assert "\n" not in message
    return message


def names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, obj, i) or "" for i in range(count)]


def assert_same_layout(a: mujoco.MjModel, b: mujoco.MjModel) -> None:
    """Two models with the same sizes and the same body, joint and geom ids."""
    for size in ("nq", "nv", "nu", "nbody", "njnt", "ngeom", "nmesh", "nkey"):
        assert getattr(a, size) == getattr(b, size), size
    for obj, count in (
        (mujoco.mjtObj.mjOBJ_BODY, a.nbody),
        (mujoco.mjtObj.mjOBJ_JOINT, a.njnt),
        (mujoco.mjtObj.mjOBJ_GEOM, a.ngeom),
    ):
        assert names(a, obj, count) == names(b, obj, count)
    np.testing.assert_array_equal(a.geom_bodyid, b.geom_bodyid)
    np.testing.assert_array_equal(a.geom_type, b.geom_type)
    np.testing.assert_allclose(a.geom_size, b.geom_size)
    np.testing.assert_allclose(a.body_pos, b.body_pos)
    np.testing.assert_allclose(a.qpos0, b.qpos0)
    np.testing.assert_allclose(a.mesh_vert, b.mesh_vert)


def reload_elsewhere(scene: Scene, folder: Path) -> mujoco.MjModel:
    """Writes the scene's xml and assets into `folder` and loads the file from there."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in scene.assets.items():
        (folder / name).write_bytes(data)
    (folder / "scene.xml").write_text(scene.xml)
    return mujoco.MjModel.from_xml_path(str(folder / "scene.xml"))


@pytest.fixture
def elsewhere(tmp_path: Path) -> Iterator[Path]:
    """An empty working directory far from the task files."""
    cwd = Path.cwd()
    os.chdir(tmp_path)
    try:
        yield tmp_path
    finally:
        os.chdir(cwd)


# ---------------------------------------------------------------------------------------
# The examples


def test_planar_push_scene() -> None:
    task = load_task(TASKS / "planar_push.yaml")
    scene = build_scene(task, TASKS / "planar_push.yaml")
    model = scene.model
    assert (model.nq, model.nv) == (5, 5)
    assert scene.name == "planar_push" and scene.task_path == TASKS / "planar_push.yaml"
    assert scene.passive_joints == ("block_x", "block_y", "block_yaw")
    np.testing.assert_array_equal(scene.passive_dofs, [2, 3, 4])
    assert scene.locked_dofs.size == 0 and scene.locked_joints == {}
    assert [p.name for p in scene.pairs] == ["push", "pusher/obstacle", "block/obstacle"]
    assert [p.contact for p in scene.pairs] == [True, False, False]
    push = scene.pairs[0]
    assert (push.body1, push.body2, push.geoms1, push.geoms2) == (
        "pusher",
        "block",
        ("pusher",),
        ("block",),
    )
    body = mujoco.mjtObj.mjOBJ_BODY
    assert push.body1_id == mujoco.mj_name2id(model, body, "pusher")
    assert push.geom_ids2 == (mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "block"),)
    entry = task.pairs[0]
    assert (push.support, push.cone_deg, push.stick) == (entry.support, entry.cone_deg, entry.stick)
    assert not push.filtered and scene.pairs[1].geom_ids2 == scene.pairs[2].geom_ids2
    assert scene.min_contacts == task.min_contacts
    assert task.start.qpos is not None
    np.testing.assert_allclose(
        scene.start_qpos,
        [task.start.qpos[n] for n in names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)],
    )
    se2 = task.goal.se2
    assert se2 is not None and scene.goal.se2 is not None
    joints, adr, x, y, yaw, pos_tol, yaw_tol = scene.goal.se2
    assert joints == ("block_x", "block_y", "block_yaw") and adr == (2, 3, 4)
    assert (x, y, pos_tol) == (se2.x, se2.y, se2.pos_tol)
    assert yaw == pytest.approx(math.radians(se2.yaw_deg))
    assert yaw_tol == pytest.approx(math.radians(se2.yaw_tol_deg))
    assert scene.planner == task.planner and scene.seed == task.seed
    assert scene.assets == {}
    assert_same_layout(mujoco.MjModel.from_xml_string(scene.xml), model)


def test_point2d_scene() -> None:
    scene = load_scene(TASKS / "point2d.yaml")
    assert scene.model.nv == 2 and scene.passive_joints == ()
    assert scene.passive_dofs.size == 0
    assert [p.name for p in scene.pairs] == ["floor", "wall"]
    assert scene.goal.active == (0, 1)
    assert scene.goal.se2 is None and scene.goal.ball is None and scene.goal.joints == ()


def test_load_scene_is_load_task_then_build() -> None:
    a = load_scene(TASKS / "planar_push.yaml")
    b = build_scene(load_task(TASKS / "planar_push.yaml"), TASKS / "planar_push.yaml")
    assert a.xml == b.xml and a.pairs == b.pairs and a.goal == b.goal
    np.testing.assert_array_equal(a.start_qpos, b.start_qpos)


def test_relative_task_path_resolves(elsewhere: Path) -> None:
    shutil.copy(TASKS / "point2d.yaml", elsewhere / "p.yaml")
    shutil.copy(TASKS / "point2d.xml", elsewhere / "point2d.xml")
    scene = load_scene("p.yaml")
    assert scene.task_path == (elsewhere / "p.yaml").resolve()


def test_ball_goal_is_world_turn_of_start() -> None:
    scene = load_scene(DATA / "ball_turn.yaml")
    assert scene.goal.ball is not None
    joint, adr, target, tol = scene.goal.ball
    assert (joint, adr) == ("globe_ball", 3)
    # start: 90 deg about x; goal: then 90 deg about the world z -> qz * qx
    c = math.cos(math.pi / 4)
    np.testing.assert_allclose(scene.start_qpos[3:7], [c, c, 0, 0])
    np.testing.assert_allclose(target, [0.5, 0.5, 0.5, 0.5], atol=1e-12)
    assert tol == pytest.approx(math.radians(5))
    np.testing.assert_array_equal(scene.passive_dofs, [3, 4, 5])
    assert scene.pairs[0].stick and scene.pairs[0].cone_deg == 30.0 and scene.seed == 3


def test_start_quaternion_normalised() -> None:
    data = example("ball_turn", DATA)
    data["start"]["qpos"]["globe_ball"] = [2, 0, 0, 0]
    scene = build(data, DATA)
    np.testing.assert_allclose(scene.start_qpos[3:7], [1, 0, 0, 0])


def test_mesh_assets_travel_with_the_xml(elsewhere: Path) -> None:
    scene = load_scene(DATA / "mesh_push.yaml")
    assert set(scene.assets) == {"wedge.obj"}
    assert scene.assets["wedge.obj"] == (DATA / "meshes" / "wedge.obj").read_bytes()
    assert 'file="wedge.obj"' in scene.xml and "meshdir" not in scene.xml
    assert_same_layout(model_from_xml(scene.xml, scene.assets), scene.model)
    assert_same_layout(reload_elsewhere(scene, elsewhere / "copy"), scene.model)
    reference = mujoco.MjModel.from_xml_path(str(DATA / "mesh_push.xml"))
    assert_same_layout(reference, scene.model)


def test_keyframe_then_qpos_then_locks() -> None:
    data = example("mesh_push", DATA)
    data["start"]["qpos"] = {"wedge_y": 0.2, "pusher_x": 0.3}
    data["lock"] = {"pusher_x": -0.2}
    scene = build(data, DATA)
    # keyframe 'apart' is (-0.1, 0, 0.1, 0, 0); qpos sets wedge_y; the lock wins on pusher_x
    np.testing.assert_allclose(scene.start_qpos, [-0.2, 0, 0.1, 0.2, 0])
    assert scene.locked_joints == {"pusher_x": -0.2}
    np.testing.assert_array_equal(scene.locked_dofs, [0])
    assert scene.goal.joints == (("wedge_x", 2, 0.3, 0.01, False), ("wedge_yaw", 4, 1.0, 0.1, True))


def test_glob_pairs_expand_with_names() -> None:
    data = example()
    data["pairs"] = [
        {"name": "hits", "body1": "pushe?", "body2": "[bo]*", "support": True},
        {"body1": "block", "body2": "ob*", "kind": "apart"},
    ]
    data["goal"] = {"active": ["hits"]}
    scene = build(data)
    assert [p.name for p in scene.pairs] == [
        "hits:pusher/obstacle",
        "hits:pusher/block",
        "block/obstacle",
    ]
    assert scene.goal.active == (0, 1)
    data["goal"] = {"active": ["hits:pusher/block"]}
    assert build(data).goal.active == (1,)


def test_geom_filter() -> None:
    data = example("mesh_push", DATA)
    data["pairs"] = [{"body1": "pusher", "body2": "wedge", "geoms2": ["wedge_m*"]}]
    data["min_contacts"] = 0
    pair = build(data, DATA).pairs[0]
    assert pair.geoms2 == ("wedge_mark",) and pair.filtered
    data["pairs"][0].pop("geoms2")
    pair = build(data, DATA).pairs[0]
    assert pair.geoms2 == ("wedge",) and not pair.filtered  # the mark does not collide


# ---------------------------------------------------------------------------------------
# Model errors


def test_missing_mjcf_names_key_and_resolved_path() -> None:
    data = example()
    data["model"]["mjcf"] = "nowhere.xml"
    message = task_error(data)
    assert "model.mjcf: expected an MJCF file" in message and str(TASKS / "nowhere.xml") in message


def test_invalid_mjcf_passes_mujoco_message_on(tmp_path: Path) -> None:
    (tmp_path / "bad.xml").write_text(
        '<mujoco><worldbody><geom type="box" size="0 1 1"/></worldbody></mujoco>'
    )
    data = example()
    data["model"]["mjcf"] = "bad.xml"
    with pytest.raises(ModelError) as info:
        build(data, tmp_path)
    message = str(info.value)
    assert "MuJoCo cannot compile the model" in message and "size 0 must be positive" in message


def test_unparsable_mjcf_is_a_model_error(tmp_path: Path) -> None:
    (tmp_path / "bad.xml").write_text("<mujoco><worldbody></mujoco>")
    data = example()
    data["model"]["mjcf"] = "bad.xml"
    with pytest.raises(ModelError, match="MuJoCo rejects the MJCF: XML parse error"):
        build(data, tmp_path)


def test_unknown_robot_lists_robots() -> None:
    data = example()
    data["model"] = {"robot": "franka_emika_pand", "scene": "planar_push.xml"}
    message = task_error(data)
    assert "model.robot: no Menagerie robot 'franka_emika_pand'" in message
    assert "did you mean 'franka_emika_panda'" in message and "leap_hand" in message


def test_unknown_entry_lists_entries() -> None:
    data = example()
    data["model"] = {"robot": "franka_emika_panda", "entry": "pnda", "scene": "planar_push.xml"}
    message = task_error(data)
    assert "model.entry: robot 'franka_emika_panda' has no entry point 'pnda'" in message
    assert "did you mean 'panda'" in message and "'panda_nohand'" in message


def test_menagerie_download_failure_says_set_menagerie_root(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.delenv("MENAGERIE_ROOT", raising=False)
    monkeypatch.setenv("MENAGERIE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("MENAGERIE_BASE_URL", (tmp_path / "offline").as_uri())
    data = example()
    data["model"] = {"robot": "leap_hand", "scene": "planar_push.xml"}
    with pytest.raises(ModelError) as info:
        build(data)
    message = str(info.value)
    assert "cannot download Menagerie robot 'leap_hand'" in message
    assert "set MENAGERIE_ROOT to a local copy" in message


def test_menagerie_root_without_the_robot(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("MENAGERIE_ROOT", str(tmp_path))
    with pytest.raises(ModelError) as info:
        inspect_model("leap_hand")
    assert "not found under MENAGERIE_ROOT" in str(info.value)
    assert "set MENAGERIE_ROOT to a local copy" in str(info.value)


# ---------------------------------------------------------------------------------------
# Name errors: the dotted key, near names and the valid names


def test_unknown_locked_joint() -> None:
    data = example()
    data["lock"] = {"pusher_z": 0.0}
    message = task_error(data)
    assert "lock.pusher_z: no joint 'pusher_z' in the model (did you mean 'pusher_" in message
    assert "joints are: 'pusher_x', 'pusher_y', 'block_x', 'block_y', 'block_yaw'" in message


def test_unknown_passive_joint() -> None:
    data = example()
    data["passive"][1] = "blocky"
    assert "passive[1]: no joint 'blocky' in the model (did you mean 'block_y'" in task_error(data)


def test_unknown_start_joint() -> None:
    data = example()
    data["start"]["qpos"]["pusher_X"] = 0.0
    assert "start.qpos.pusher_X: no joint 'pusher_X'" in task_error(data)


def test_unknown_goal_joints() -> None:
    data = example()
    data["goal"]["se2"]["joints"][2] = "block_yw"
    message = task_error(data)
    assert "goal.se2.joints[2]: no joint 'block_yw' in the model (did you mean 'block_yaw'" in (
        message
    )
    data = example()
    data["goal"] = {"joints": {"blok_x": {"value": 0.1, "tol": 0.01}}}
    assert "goal.joints.blok_x: no joint 'blok_x'" in task_error(data)
    data = example("ball_turn", DATA)
    data["goal"]["ball"]["joint"] = "globe"
    assert "goal.ball.joint: no joint 'globe' in the model" in task_error(data, DATA)


def test_unknown_body_lists_bodies() -> None:
    data = example()
    data["pairs"][2]["body2"] = "obstacel"
    message = task_error(data)
    assert "pairs[2].body2: no body 'obstacel' in the model (did you mean 'obstacle'" in message
    assert "bodies are: 'world', 'obstacle', 'pusher', 'block'" in message


def test_glob_matching_no_body() -> None:
    data = example()
    data["pairs"][0]["body1"] = "finger*"
    message = task_error(data)
    assert "pairs[0].body1: no body 'finger*' in the model" in message and "'pusher'" in message


def test_geom_glob_matching_nothing() -> None:
    data = example()
    data["pairs"][0]["geoms2"] = ["block", "blok_top"]
    message = task_error(data)
    assert "pairs[0].geoms2[1]: no geom matching 'blok_top' on body 'block'" in message
    assert "their named geoms are: 'block'" in message


def test_body_with_no_collision_geoms() -> None:
    data = example()
    data["pairs"][1]["body2"] = "world"  # only the ground, which has contype 0
    message = task_error(data)
    assert "pairs[1].body2: expected a body with collision geoms" in message
    assert "found none on body 'world'" in message


def test_body_paired_with_itself() -> None:
    data = example()
    data["pairs"][2]["body2"] = "block"
    message = task_error(data)
    assert "pairs[2]: expected two different bodies, found body1 and body2 are both 'block'" in (
        message
    )


def test_same_body_pair_twice_names_both_entries() -> None:
    data = example()
    data["pairs"].append({"body1": "obstacle", "body2": "pusher", "kind": "apart"})
    message = task_error(data)
    assert "pairs[3]: expected each body pair once" in message
    assert "in both pairs[1] and pairs[3]" in message


def test_keep_face_needs_a_passive_box(tmp_path: Path) -> None:
    data = example()
    data["pairs"][0]["keep_face"] = True
    assert build(data).pairs[0].keep_face  # the pusher against the block: a passive box
    xml = (TASKS / "planar_push.xml").read_text()
    box = 'name="block" type="box" size="0.05 0.025 0.025"'
    assert box in xml
    (tmp_path / "planar_push.xml").write_text(
        xml.replace(box, 'name="block" type="sphere" size="0.03"')
    )
    message = task_error(data, tmp_path)
    assert "pairs[0].keep_face: expected box geoms on the object side" in message
    assert "found 'block' on body 'block', which is not a box" in message
    data = example("point2d")
    (i,) = [k for k, p in enumerate(data["pairs"]) if p.get("kind", "contact") == "contact"][:1]
    data["pairs"][i]["keep_face"] = True
    assert f"pairs[{i}].keep_face: expected a pair with a passive object" in task_error(data)


def test_pair_name_twice() -> None:
    data = example()
    data["pairs"][1]["name"] = "push"
    assert "pairs[1].name: expected a unique pair name, found 'push' already used by pairs[0]" in (
        task_error(data)
    )


def test_passive_and_locked() -> None:
    data = example()
    data["lock"] = {"block_yaw": 0.0}
    message = task_error(data)
    assert "passive[2]: expected a joint that is not locked" in message
    assert "'block_yaw' also in lock (lock.block_yaw)" in message


def test_passive_listed_twice() -> None:
    data = example()
    data["passive"].append("block_x")
    assert "passive[3]: expected each joint once, found 'block_x' also at passive[0]" in (
        task_error(data)
    )


def test_lock_must_be_hinge_or_slide() -> None:
    data = example("ball_turn", DATA)
    data["lock"] = {"globe_ball": 0.0}
    data["passive"] = []
    message = task_error(data, DATA)
    assert "lock.globe_ball: expected a slide or hinge joint" in message
    assert "'globe_ball' is a ball joint" in message


def test_lock_outside_range() -> None:
    data = example()
    data["lock"] = {"pusher_x": 2.0}
    assert "lock.pusher_x: expected a value within the range [-0.4, 0.7]" in task_error(data)


def test_goal_on_joint_that_is_not_passive() -> None:
    data = example()
    data["goal"] = {"joints": {"pusher_x": {"value": 0.1, "tol": 0.01}}}
    message = task_error(data)
    assert "goal.joints.pusher_x: expected a passive joint" in message
    assert "passive joints are: 'block_x', 'block_y', 'block_yaw'" in message


def test_goal_outside_joint_range() -> None:
    data = example()
    data["goal"]["se2"]["x"] = 0.9
    message = task_error(data)
    assert "goal.se2.x: expected a value within the range [-0.4, 0.7] of joint 'block_x'" in (
        message
    )
    assert "found 0.9" in message
    data = example()
    data["goal"] = {"joints": {"block_y": {"value": -1.0, "tol": 0.01}}}
    assert "goal.joints.block_y.value: expected a value within the range" in task_error(data)


def test_goal_joint_types() -> None:
    data = example()
    data["goal"]["se2"]["joints"] = ["block_x", "block_yaw", "block_y"]
    assert "goal.se2.joints[1]: expected a slide joint, found 'block_yaw' is a hinge joint" in (
        task_error(data)
    )
    data = example("ball_turn", DATA)
    data["goal"] = {"joints": {"globe_ball": {"value": 0.0, "tol": 0.1}}}
    assert "goal.joints.globe_ball: expected a slide or hinge joint" in task_error(data, DATA)
    data = example()
    data["goal"] = {"ball": {"joint": "block_yaw", "axis": [0, 0, 1], "angle_deg": 9, "tol_deg": 1}}
    assert "goal.ball.joint: expected a ball or free joint" in task_error(data)


def test_goal_active_unknown_or_apart() -> None:
    data = example()
    data["goal"]["active"] = ["psh"]
    message = task_error(data)
    assert "goal.active[0]: no pair 'psh' in the task's pairs (did you mean 'push'" in message
    assert "pairs are: 'push', 'pusher/obstacle', 'block/obstacle'" in message
    data["goal"]["active"] = ["block/obstacle"]
    assert (
        "goal.active[0]: expected a contact pair, found pair 'block/obstacle' is kind: apart"
        in (task_error(data))
    )


def test_unknown_keyframe_lists_keyframes() -> None:
    data = example("mesh_push", DATA)
    data["start"]["keyframe"] = "apartt"
    message = task_error(data, DATA)
    assert "start.keyframe: no keyframe 'apartt' in the model (did you mean 'apart'" in message
    data = example()
    data["start"]["keyframe"] = "home"
    assert "start.keyframe: no keyframe 'home' in the model; keyframes are: (none)" in (
        task_error(data)
    )


@pytest.mark.parametrize(
    ("joint", "value", "words"),
    [
        ("block_yaw", [1, 0, 0, 0], "expected a number [rad] for the hinge joint 'block_yaw'"),
        ("block_x", 5.0, "expected a value within the range [-0.4, 0.7] of joint 'block_x'"),
    ],
)
def test_bad_start_values(joint: str, value: object, words: str) -> None:
    data = example()
    data["start"]["qpos"][joint] = value
    assert f"start.qpos.{joint}: {words}" in task_error(data)


def test_ball_start_needs_quaternion() -> None:
    data = example("ball_turn", DATA)
    data["start"]["qpos"]["globe_ball"] = 0.5
    assert "start.qpos.globe_ball: expected a quaternion [w, x, y, z]" in task_error(data, DATA)


def test_min_contacts_above_support_pairs() -> None:
    data = example()
    data["min_contacts"] = 2
    message = task_error(data)
    assert "min_contacts: expected at most 1 (the pairs with support: true: 'push'), found 2" in (
        message
    )


# ---------------------------------------------------------------------------------------
# inspect_model


def test_inspect_mjcf() -> None:
    info = inspect_model(str(TASKS / "planar_push.xml"))
    assert (info.nq, info.nv) == (5, 5)
    assert [(b.name, b.parent) for b in info.bodies] == [
        ("world", ""),
        ("obstacle", "world"),
        ("pusher", "world"),
        ("block", "world"),
    ]
    yaw = info.joints[4]
    assert (yaw.name, yaw.type, yaw.range) == ("block_yaw", "hinge", None)  # unlimited
    ground = info.geoms[0]
    assert (ground.name, ground.body, ground.type, ground.collision) == (
        "ground",
        "world",
        "plane",
        False,
    )
    assert info.geoms[1].collision and info.keyframes == []


def test_inspect_errors() -> None:
    with pytest.raises(TaskError, match="expected an MJCF file, found no file at"):
        inspect_model("no/such/model.xml")
    with pytest.raises(TaskError, match="no Menagerie robot 'leap_hnd' .did you mean 'leap_hand'"):
        inspect_model("leap_hnd")
    with pytest.raises(TaskError, match="has no entry point 'lft_hand'"):
        inspect_model("leap_hand/lft_hand")


# ---------------------------------------------------------------------------------------
# Menagerie composition (integration)


@pytest.fixture(scope="module")
def menagerie_root() -> Path:
    """The local Menagerie copy named by MENAGERIE_ROOT; skips the test without one."""
    root = os.environ.get("MENAGERIE_ROOT")
    if not root:
        pytest.skip("MENAGERIE_ROOT is unset: point it at a local mujoco_menagerie copy")
    if not (Path(root) / "franka_emika_panda").is_dir():
        pytest.skip(f"MENAGERIE_ROOT={root} holds no franka_emika_panda/")
    return Path(root)


@pytest.fixture(scope="module")
def franka_scene(menagerie_root: Path) -> Scene:
    return load_scene(DATA / "franka_block.yaml")


def test_franka_composition_reloads_identically(
    franka_scene: Scene, menagerie_root: Path, tmp_path: Path
) -> None:
    import mujoco_menagerie

    scene = franka_scene
    model = scene.model
    assert (model.nq, model.nv) == (16, 15)  # free block (7/6) + 7 arm joints + 2 fingers
    assert len(scene.assets) > 10 and all(isinstance(v, bytes) for v in scene.assets.values())
    assert "/" not in "".join(scene.assets)  # bare names: loadable from any folder
    assert_same_layout(mujoco.MjModel.from_xml_string(scene.xml, scene.assets), model)
    assert_same_layout(reload_elsewhere(scene, tmp_path / "copy"), model)
    # the same composition done by hand, straight from Menagerie's files
    parent = mujoco.MjSpec.from_file(str(DATA / "franka_table.xml"))
    child = mujoco.MjSpec.from_file(str(mujoco_menagerie.get("franka_emika_panda").xml("panda")))
    notes: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(notes.append)  # else MuJoCo writes MUJOCO_LOG.TXT here
    try:
        with pytest.warns(UserWarning, match="Attach"):  # build_scene silences these
            parent.attach(child, prefix="", site=parent.site("robot_base"))
            reference = parent.compile()
    finally:
        mujoco.set_mju_user_warning(previous)
    assert any("Attach" in note for note in notes)
    assert_same_layout(reference, model)


def test_franka_task_resolution(franka_scene: Scene) -> None:
    scene = franka_scene
    model = scene.model
    assert scene.passive_joints == ("block_free",)
    np.testing.assert_array_equal(scene.passive_dofs, [0, 1, 2, 3, 4, 5])
    np.testing.assert_array_equal(scene.locked_dofs, [13, 14])
    assert [p.name for p in scene.pairs] == [
        "fingers:left_finger/block",
        "fingers:right_finger/block",
        "hand",
        "rest",
        "links:link4/table",
        "links:link5/table",
        "links:link6/table",
        "links:link7/table",
    ]
    for pair in scene.pairs:
        assert pair.geom_ids1 and all(model.geom_bodyid[g] == pair.body1_id for g in pair.geom_ids1)
        assert all(model.geom_contype[g] or model.geom_conaffinity[g] for g in pair.geom_ids1)
        assert len(pair.geoms1) == len(pair.geom_ids1)  # Menagerie geoms are unnamed: ""
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    expected = model.key_qpos[key].copy()
    expected[:7] = [0.5, 0.0, 0.33, 1, 0, 0, 0]
    expected[-2:] = 0.04
    np.testing.assert_allclose(scene.start_qpos, expected)
    assert scene.goal.ball is not None
    c = math.cos(math.pi / 4)
    np.testing.assert_allclose(scene.goal.ball[2], [c, 0, 0, c])
    assert scene.goal.ball[1] == 3 and scene.goal.active == (3,)


def test_franka_prefix_and_attach_body(menagerie_root: Path) -> None:
    data = example("franka_block", DATA)
    data["model"] = {
        "robot": "franka_emika_panda",
        "scene": "franka_table.xml",
        "attach_body": "table",
        "prefix": "arm/",
    }
    data["lock"] = {"arm/finger_joint1": 0.02}
    data["pairs"] = [
        {"name": "fingers", "body1": "arm/*_finger", "body2": "block", "support": True}
    ]
    data["start"] = {"keyframe": "arm/home"}
    data["goal"] = {"active": ["fingers"]}
    scene = build(data, DATA)
    assert scene.locked_joints == {"arm/finger_joint1": 0.02}
    assert scene.goal.active == (0, 1)
    assert [p.body1 for p in scene.pairs] == ["arm/left_finger", "arm/right_finger"]
    arm = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_BODY, "arm/link0")
    table = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_BODY, "table")
    assert scene.model.body_parentid[arm] == table


def test_attach_site_unknown(menagerie_root: Path) -> None:
    data = example("franka_block", DATA)
    data["model"]["attach_site"] = "robot_bas"
    message = task_error(data, DATA)
    assert "model.attach_site: no site 'robot_bas' in the scene (did you mean 'robot_base'" in (
        message
    )


def test_name_clash_suggests_prefix(menagerie_root: Path, tmp_path: Path) -> None:
    xml = (DATA / "franka_table.xml").read_text().replace('name="table"', 'name="link0"')
    (tmp_path / "franka_table.xml").write_text(xml)
    data = example("franka_block", DATA)
    data["pairs"] = [{"body1": "hand", "body2": "block", "support": True}]
    data["goal"].pop("active")
    with pytest.raises(ModelError) as info:
        build(data, tmp_path)
    assert "repeated name" in str(info.value) and "set model.prefix" in str(info.value)


def test_inspect_menagerie(menagerie_root: Path) -> None:
    info = inspect_model("franka_emika_panda/panda")
    assert info.nq == 9 and info.keyframes == ["home"]
    assert [j.name for j in info.joints][:2] == ["joint1", "joint2"]
    assert any(g.collision for g in info.geoms) and any(not g.collision for g in info.geoms)
    assert inspect_model("leap_hand").nq == 16


# ---------------------------------------------------------------------------------------
# Fuzzing the loader: every outcome is a Scene or one of our errors


EXAMPLES = {
    "planar_push": (TASKS, example("planar_push")),
    "point2d": (TASKS, example("point2d")),
    "mesh_push": (DATA, example("mesh_push", DATA)),
    "ball_turn": (DATA, example("ball_turn", DATA)),
}
KNOWN_NAMES = [
    "pusher", "block", "obstacle", "world", "robot", "floor", "wall", "wedge", "globe",
    "finger", "pusher_x", "block_x", "block_y", "block_yaw", "x", "y", "wedge_x",
    "wedge_yaw", "globe_ball", "push", "touch", "apart", "*", "b*", "contact", "mjcf",
    "planar_push.xml", "mesh_push.xml", "ball_turn.xml", "franka_emika_panda/panda",
]  # fmt: skip
VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 5),
    st.sampled_from([10**400, -(10**400), 1e308, -0.0]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=6),
    st.sampled_from(KNOWN_NAMES),
    st.lists(st.one_of(st.floats(-2, 2), st.sampled_from(KNOWN_NAMES)), max_size=5),
    st.dictionaries(st.sampled_from(KNOWN_NAMES + ["axis", "value", "tol"]), st.integers(-1, 2)),
)


def containers(node: object, at: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    """Every path to a mapping or list inside `node`, the root included."""
    if isinstance(node, dict | list):
        yield at
        items = node.items() if isinstance(node, dict) else enumerate(node)
        for key, child in items:
            yield from containers(child, (*at, key))


def get(node: Any, at: tuple[Any, ...]) -> Any:
    for key in at:
        node = node[key]
    return node


def outcome_is_ours(data: object, folder: Path) -> None:
    try:
        build(data, folder)  # type: ignore[arg-type]
    except (TaskError, ModelError) as exc:
        assert str(exc).strip()


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_fuzz_task_dicts(data: st.DataObject) -> None:
    name = data.draw(st.sampled_from(sorted(EXAMPLES)))
    folder, original = EXAMPLES[name]
    task = yaml.safe_load(yaml.safe_dump(original))  # a deep copy
    for _ in range(data.draw(st.integers(1, 4))):
        paths = list(containers(task))
        at = data.draw(st.sampled_from(paths))
        node = get(task, at)
        op = data.draw(st.sampled_from(["drop", "set", "add", "rename", "replace"]))
        if op == "replace":
            if not at:
                task = data.draw(VALUES)
                break
            get(task, at[:-1])[at[-1]] = data.draw(VALUES)
            continue
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        if not keys or op == "add":
            if isinstance(node, dict):
                node[data.draw(st.sampled_from(KNOWN_NAMES + ["x1"]))] = data.draw(VALUES)
            else:
                node.append(data.draw(VALUES))
            continue
        key = data.draw(st.sampled_from(keys))
        if op == "drop":
            del node[key]
        elif op == "set":
            node[key] = data.draw(VALUES)
        elif isinstance(node, dict):  # rename
            node[data.draw(st.text(max_size=6))] = node.pop(key)
    outcome_is_ours(task, folder)


@pytest.fixture(scope="module")
def yaml_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with copies of the example tasks' MJCF files (and the mesh)."""
    folder = tmp_path_factory.mktemp("fuzz")
    for xml in (*TASKS.glob("*.xml"), *DATA.glob("*.xml")):
        shutil.copy(xml, folder / xml.name)
    shutil.copytree(DATA / "meshes", folder / "meshes")
    return folder


@settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(st.data())
def test_fuzz_yaml_text(yaml_folder: Path, data: st.DataObject) -> None:
    name = data.draw(st.sampled_from(sorted(EXAMPLES)))
    folder, _ = EXAMPLES[name]
    text = (folder / f"{name}.yaml").read_text()
    for _ in range(data.draw(st.integers(1, 3))):
        i = data.draw(st.integers(0, len(text)))
        j = data.draw(st.integers(i, min(len(text), i + 8)))
        text = (
            text[:i]
            + data.draw(st.sampled_from(["", ":", "-", "[", "{", " ", "\n", "0", "x"]))
            + (text[j:])
        )
    path = yaml_folder / f"{name}_fuzz.yaml"
    path.write_text(text)
    try:
        load_scene(path)
    except (TaskError, ModelError) as exc:
        assert str(exc).strip()


def test_a_goal_inside_an_obstacle_is_refused_before_planning() -> None:
    """planar_push's obstacle spans x 0.18-0.22, y -0.18-0.06: a goal pose of the block
    on it overlaps it by more than the goal's tolerances could undo."""
    data = example()
    data["goal"]["se2"].update(x=0.2, y=-0.06)
    text = task_error(data)
    assert "goal:" in text and "overlaps a fixed body" in text, text
    assert "'block_obstacle'" in text or "block / obstacle" in text, text
    assert "signed distance -0.0" in text, text


def test_a_goal_its_tolerance_can_clear_is_accepted() -> None:
    """Just touching the obstacle (a few mm deep) is within pos_tol: kept, the planner
    may end anywhere in the tolerance."""
    data = example()
    data["goal"]["se2"].update(x=0.2, y=0.06 + 0.025 - 0.005, yaw_deg=0)
    build(data)


def test_a_position_only_goal_takes_any_heading() -> None:
    data = example()
    del data["goal"]["se2"]["yaw_deg"], data["goal"]["se2"]["yaw_tol_deg"]
    se2 = build(data).goal.se2
    assert se2 is not None
    assert se2[4] == 0.0 and se2[6] == pytest.approx(math.pi)  # any yaw is within pi of 0


def test_a_yaw_without_its_tolerance_is_an_error_naming_the_key() -> None:
    data = example()
    del data["goal"]["se2"]["yaw_tol_deg"]
    with pytest.raises(TaskError) as info:
        build(data)
    text = str(info.value)
    assert "goal.se2.yaw_tol_deg: expected both yaw_deg and yaw_tol_deg" in text, text
    assert "position-only" in text, text


WORLD_WALL = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.01"/>
    <geom name="wall" type="box" size="0.02 0.2 0.03" pos="0.3 0 0.03"/>
    <body name="pusher" pos="0 0 0.011">
      <joint name="px" type="slide" axis="1 0 0" range="-0.5 0.5"/>
      <joint name="py" type="slide" axis="0 1 0" range="-0.5 0.5"/>
      <geom name="pusher" type="sphere" size="0.01"/>
    </body>
    <body name="block" pos="0 0 0.025">
      <joint name="bx" type="slide" axis="1 0 0" range="-0.5 0.5"/>
      <joint name="by" type="slide" axis="0 1 0" range="-0.5 0.5"/>
      <joint name="byaw" type="hinge" axis="0 0 1"/>
      <geom name="block" type="box" size="0.05 0.025 0.025"/>
    </body>
  </worldbody>
</mujoco>
"""


def _world_wall_task(tmp_path: Path) -> dict[str, Any]:
    (tmp_path / "scene.xml").write_text(WORLD_WALL)
    return {
        "name": "world_wall",
        "model": {"mjcf": "scene.xml"},
        "passive": ["bx", "by", "byaw"],
        "pairs": [
            {"name": "push", "body1": "pusher", "body2": "block", "support": True},
            {"body1": "block", "body2": "world", "kind": "apart"},
        ],
        "start": {"qpos": {"px": -0.2, "py": 0.0, "bx": 0.0, "by": 0.0, "byaw": 0.0}},
        "goal": {"se2": {"joints": ["bx", "by", "byaw"], "x": 0.1, "y": 0.0, "pos_tol": 0.02}},
    }


def test_an_apart_pair_with_the_floor_the_object_rests_on_is_refused(tmp_path: Path) -> None:
    """`body2: world` takes in the world's plane: the block resting on it can never be
    apart from it. Refused when the task loads, naming the key, the plane and the way out."""
    message = task_error(_world_wall_task(tmp_path), tmp_path)
    assert "pairs[1].body2:" in message
    assert "takes in the plane 'floor', which the object rests on" in message
    assert "name the obstacles alone with `geoms2` (the side's other geoms: 'wall')" in message


def test_an_apart_pair_naming_the_obstacles_alone_loads(tmp_path: Path) -> None:
    data = _world_wall_task(tmp_path)
    data["pairs"][1]["geoms2"] = ["wall"]
    scene = build(data, tmp_path)
    assert [scene.model.geom(g).name for g in scene.pairs[1].geom_ids2] == ["wall"]
