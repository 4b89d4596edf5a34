"""Tests of the plan file (save/load, determinism, error paths) and of the atomic writes."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
from pydantic import ValidationError

from stratcli.errors import PlanError, StratError
from stratcli.fileio import (
    append_line_atomic,
    atomic_write_bytes,
    atomic_write_text,
    is_temp_file,
)
from stratcli.plan import (
    PLAN_FORMAT,
    BallGoalRecord,
    GoalRecord,
    JointGoalRecord,
    PairRecord,
    Plan,
    SE2GoalRecord,
    Stats,
    Waypoint,
    dumps_plan,
    load_plan,
    plan_model_path,
    relative_posix,
    save_plan,
)
from stratcli.scene import GoalSpec, PairSpec

XML = '<mujoco><worldbody><geom name="floor" type="plane" size="1 1 0.1"/></worldbody></mujoco>\n'


def full_plan() -> Plan:
    """A plan that uses every field, with floats that do not print short."""
    return Plan(
        task="../tasks/t.yaml",
        task_name="t",
        model="t.model.xml",
        seed=3,
        solved=True,
        status="solved",
        message="reached the goal",
        stats=Stats(
            makes=1,
            breaks=0,
            nodes=12,
            path_length=0.1 + 0.2,
            strata_visited=2,
            extensions=40,
            rejected_projections=5,
            goal_distance=0.0,
        ),
        passive_joints=["bx", "by"],
        locked_joints={"z": -0.0, "finger": 0.04},
        min_contacts=1,
        contact_tol=1e-3,
        pairs=[
            PairRecord(
                name="push",
                body1="pusher",
                body2="block",
                geoms1=["pusher"],
                geoms2=["block", ""],
                geom_ids1=[1],
                geom_ids2=[2, 3],
                contact=True,
                stick=True,
                cone_deg=45.0,
                support=True,
                filtered=False,
            )
        ],
        goal=GoalRecord(
            joints=[JointGoalRecord(joint="px", qposadr=0, value=0.5, tol=0.01, angle=False)],
            se2=SE2GoalRecord(
                joints=["bx", "by", "byaw"],
                qposadr=[2, 3, 4],
                x=0.36,
                y=0.0,
                yaw=np.pi / 2,
                pos_tol=0.02,
                yaw_tol=0.17453292519943295,
            ),
            ball=BallGoalRecord(joint="b", qposadr=5, quat=[1.0, 0.0, 0.0, 0.0], tol=0.1),
            active=["push"],
        ),
        waypoints=[
            Waypoint(qpos=[0.1, 0.2, 0.30000000000000004, 1e-17, -2.5], active=[], move="start"),
            Waypoint(
                qpos=[float(v) for v in np.linspace(0, 1, 5)],
                active=["push"],
                move="make",
                anchors={"push": [[0.015, 0.0, 0.0], [-0.05, 1e-300, 0.0]]},
            ),
        ],
    )


def test_round_trip_is_exact_and_byte_identical(tmp_path: Path) -> None:
    plan = full_plan()
    save_plan(plan, tmp_path / "a" / "plan.json", XML)
    loaded = load_plan(tmp_path / "a" / "plan.json")
    assert loaded == plan
    save_plan(loaded, tmp_path / "b" / "plan.json", XML)
    first = (tmp_path / "a" / "plan.json").read_bytes()
    assert first == (tmp_path / "b" / "plan.json").read_bytes()
    assert first.decode() == dumps_plan(plan)
    assert (tmp_path / "a" / "t.model.xml").read_text().splitlines()[1:] == XML.splitlines()
    assert plan_model_path(loaded, tmp_path / "a" / "plan.json") == tmp_path / "a" / "t.model.xml"


def test_serialisation_is_deterministic_and_ordered() -> None:
    plan = full_plan()
    # numpy scalars and another dict order give the same bytes.
    other = dataclasses.replace(
        plan,
        locked_joints={"finger": np.float64(0.04), "z": -0.0},
        seed=np.int64(3),  # type: ignore[arg-type]
    )
    text = dumps_plan(plan)
    assert dumps_plan(other) == text
    data = json.loads(text)
    assert list(data) == [f.name for f in dataclasses.fields(Plan)]
    assert data["format"] == PLAN_FORMAT
    assert list(data["locked_joints"]) == ["finger", "z"]
    assert data["stats"]["path_length"] == 0.1 + 0.2
    assert '"path_length": 0.30000000000000004' in text
    assert "planning_time" not in text  # a wall-clock time would make two runs differ


def test_format_1_plan_with_its_planning_time_still_reads(tmp_path: Path) -> None:
    plan = full_plan()
    data = plan.to_dict()
    assert data["format"] == PLAN_FORMAT == "stratcli-plan/2"
    data["format"] = "stratcli-plan/1"
    data["stats"] = {"planning_time_s": 0.25, **data["stats"]}  # where version 1 kept it
    path = tmp_path / "old.json"
    path.write_text(json.dumps(data, indent=1))
    loaded = load_plan(path)
    assert loaded == plan  # read as the current version; only the time is dropped
    save_plan(loaded, tmp_path / "new.json", XML)
    assert (tmp_path / "new.json").read_text() == dumps_plan(plan)

    del data["stats"]["planning_time_s"]  # version 1 without it is not a version 1 plan
    path.write_text(json.dumps(data))
    with pytest.raises(
        PlanError,
        match=r"old\.json is not a readable stratcli-plan/1 plan: missing key "
        r"'stats\.planning_time_s'",
    ):
        load_plan(path)


def test_format_2_plan_with_a_planning_time_is_refused(tmp_path: Path) -> None:
    data = full_plan().to_dict()
    data["stats"]["planning_time_s"] = 0.25
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(data))
    with pytest.raises(
        PlanError,
        match=r"not a readable stratcli-plan/2 plan: unknown key 'stats\.planning_time_s'",
    ):
        load_plan(path)


def test_save_writes_assets_and_skips_identical_ones(tmp_path: Path) -> None:
    plan = dataclasses.replace(full_plan(), model="models/scene.xml")
    assets = {"mesh.stl": b"solid x\n", "sub/part.obj": b"v 0 0 0\n"}
    save_plan(plan, tmp_path / "plan.json", XML, assets)
    mesh = tmp_path / "models" / "scene.assets" / "mesh.stl"
    assert mesh.read_bytes() == b"solid x\n"
    assert (tmp_path / "models" / "scene.assets" / "sub" / "part.obj").read_bytes() == b"v 0 0 0\n"
    inode = mesh.stat().st_ino
    save_plan(plan, tmp_path / "plan.json", XML, assets)
    assert mesh.stat().st_ino == inode  # identical file left alone
    save_plan(plan, tmp_path / "plan.json", XML, {"mesh.stl": b"solid y\n"})
    assert mesh.read_bytes() == b"solid y\n"


MESH_XML = """<mujoco>
  <asset><mesh name="m" file="a.obj"/></asset>
  <worldbody><geom type="mesh" mesh="m"/></worldbody>
</mujoco>
"""
TETRA = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"


def test_a_saved_scene_points_into_its_assets_folder_and_loads(tmp_path: Path) -> None:
    plan = dataclasses.replace(full_plan(), model="t.scene.xml")
    save_plan(plan, tmp_path / "plan.json", MESH_XML, {"a.obj": TETRA})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json", "t.assets", "t.scene.xml"]
    assert 'file="t.assets/a.obj"' in (tmp_path / "t.scene.xml").read_text()
    assert mujoco.MjModel.from_xml_path(str(tmp_path / "t.scene.xml")).nmesh == 1


@pytest.mark.parametrize(
    ("name", "content", "what"),
    [
        ("t.scene.xml", MESH_XML, "scene file"),  # a user's MJCF of that name
        ("plan.json", '{"mine": 1}\n', "plan file"),  # a user's JSON
    ],
)
def test_save_never_overwrites_a_file_strat_did_not_write(
    tmp_path: Path, name: str, content: str, what: str
) -> None:
    (tmp_path / name).write_text(content)
    plan = dataclasses.replace(full_plan(), model="t.scene.xml")
    with pytest.raises(StratError, match=f"{what} .*{name}.* strat never overwrites"):
        save_plan(plan, tmp_path / "plan.json", MESH_XML, {"a.obj": TETRA})
    assert (tmp_path / name).read_text() == content
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


def test_save_never_writes_into_an_assets_folder_strat_did_not_make(tmp_path: Path) -> None:
    (tmp_path / "t.assets").mkdir()
    (tmp_path / "t.assets" / "a.obj").write_bytes(b"mine")
    plan = dataclasses.replace(full_plan(), model="t.scene.xml")
    with pytest.raises(StratError, match="assets folder .*t.assets.* not made by strat"):
        save_plan(plan, tmp_path / "plan.json", MESH_XML, {"a.obj": TETRA})
    assert (tmp_path / "t.assets" / "a.obj").read_bytes() == b"mine"


def test_records_from_scene_specs() -> None:
    spec = PairSpec(
        name="push",
        body1="pusher",
        body2="block",
        body1_id=1,
        body2_id=2,
        geoms1=("pusher",),
        geoms2=("block",),
        geom_ids1=(1,),
        geom_ids2=(np.int64(2),),  # type: ignore[arg-type]  # ids straight from numpy
        contact=True,
        cone_deg=45,
        support=True,
    )
    rec = PairRecord.from_spec(spec)
    assert rec.geom_ids2 == [2] and type(rec.geom_ids2[0]) is int and rec.cone_deg == 45.0
    goal = GoalSpec(
        joints=(("px", 0, 0.5, 0.01, False),),
        se2=(("bx", "by", "byaw"), (2, 3, 4), 0.36, 0.0, 1.5, 0.02, 0.1),
        ball=("b", 5, (1.0, 0.0, 0.0, 0.0), 0.1),
        active=(0,),
    )
    g = GoalRecord.from_spec(goal, [spec])
    assert g.active == ["push"] and g.se2 is not None and g.se2.qposadr == [2, 3, 4]
    assert g.ball is not None and g.ball.quat == [1.0, 0.0, 0.0, 0.0]
    assert g.joints == [JointGoalRecord(joint="px", qposadr=0, value=0.5, tol=0.01, angle=False)]


def test_relative_posix() -> None:
    assert relative_posix("/a/tasks/t.yaml", "/a/results/run") == "../../tasks/t.yaml"
    assert relative_posix("/a/x.xml", "/a") == "x.xml"


def test_missing_file_is_a_plan_error(tmp_path: Path) -> None:
    with pytest.raises(PlanError, match=r"nope\.json does not exist"):
        load_plan(tmp_path / "nope.json")


def test_truncated_file_is_a_plan_error(tmp_path: Path) -> None:
    path = tmp_path / "plan.json"
    save_plan(full_plan(), path, XML)
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    with pytest.raises(PlanError, match=r"plan\.json is not valid JSON .* may be truncated"):
        load_plan(path)


def test_wrong_format_is_a_plan_error(tmp_path: Path) -> None:
    path = tmp_path / "plan.json"
    data = full_plan().to_dict()
    data["format"] = "stratcli-plan/0"
    del data["waypoints"]  # the version is reported, not the missing key
    path.write_text(json.dumps(data))
    with pytest.raises(
        PlanError,
        match=r"format is 'stratcli-plan/0', this stratcli reads 'stratcli-plan/2' \(and the "
        r"older 'stratcli-plan/1'\)",
    ):
        load_plan(path)


def test_missing_key_is_named(tmp_path: Path) -> None:
    path = tmp_path / "plan.json"
    data = full_plan().to_dict()
    del data["waypoints"][1]["move"]
    path.write_text(json.dumps(data))
    with pytest.raises(PlanError, match=r"plan\.json .*missing key 'waypoints\[1\]\.move'"):
        load_plan(path)


def test_wrong_type_and_unknown_key_are_named(tmp_path: Path) -> None:
    path = tmp_path / "plan.json"
    data = full_plan().to_dict()
    data["pairs"][0]["contact"] = "yes"
    path.write_text(json.dumps(data))
    with pytest.raises(PlanError, match=r"'pairs\[0\]\.contact' must be true or false"):
        load_plan(path)
    data = full_plan().to_dict()
    data["goal"]["extra"] = 1
    path.write_text(json.dumps(data))
    with pytest.raises(PlanError, match=r"unknown key 'goal\.extra'"):
        load_plan(path)
    data = full_plan().to_dict()
    data["waypoints"][1]["anchors"]["push"] = [[0.0, 0.0, 0.0]]
    path.write_text(json.dumps(data))
    with pytest.raises(PlanError, match=r"'waypoints\[1\]\.anchors\.push' must have 2 entries"):
        load_plan(path)
    path.write_text("[1, 2]")
    with pytest.raises(PlanError, match=r"must be an object, got list"):
        load_plan(path)


DELETE = object()  # a value for `_edit`: remove the key


def _edit(data: dict[str, Any], path: list[str | int], value: object) -> None:
    """Set the key at `path` in a plan's JSON object to `value` (remove it for DELETE)."""
    *parents, last = path
    node: Any = data
    for key in parents:
        node = node[key]
    if value is DELETE:
        del node[last]
    else:
        node[last] = value


@pytest.mark.parametrize(
    ("path", "value", "problem"),
    [
        (["stats", "nodes"], DELETE, "missing key 'stats.nodes'"),  # a default is no excuse
        (["pairs", 0, "stick"], DELETE, "missing key 'pairs[0].stick'"),
        (["format"], DELETE, "missing key 'format'"),
        (["seed"], 3.0, "'seed' must be an integer, got 3.0"),
        (["seed"], True, "'seed' must be an integer, got True"),
        (["contact_tol"], "1e-3", "'contact_tol' must be a number, got '1e-3'"),
        (["task"], 7, "'task' must be a string, got 7"),
        (["locked_joints", "z"], None, "'locked_joints.z' must be a number, got None"),
        (["waypoints"], {}, "'waypoints' must be a list, got dict"),
        (["goal", "se2"], [], "'goal.se2' must be an object, got list"),
        (["goal", "se2", "qposadr"], [2, 3], "'goal.se2.qposadr' must have 3 entries, got 2"),
        (["goal", "ball", "quat"], [1.0], "'goal.ball.quat' must have 4 entries, got 1"),
        (["pairs", 0, "geom_ids2"], [2], "'pairs[0].geom_ids2' must have 2 entries, got 1"),
        (
            ["waypoints", 1, "anchors", "push", 1],
            [0.0],
            "'waypoints[1].anchors.push[1]' must have 3 entries, got 1",
        ),
    ],
)
def test_each_problem_names_its_key(
    tmp_path: Path, path: list[str | int], value: object, problem: str
) -> None:
    data = full_plan().to_dict()
    _edit(data, path, value)
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(json.dumps(data))
    with pytest.raises(PlanError) as info:
        load_plan(plan_file)
    assert str(info.value) == (
        f"Plan file {plan_file} is not a readable stratcli-plan/2 plan: {problem}."
    )


def test_a_format_1_planning_time_must_be_a_number(tmp_path: Path) -> None:
    data = full_plan().to_dict()
    data["format"] = "stratcli-plan/1"
    data["stats"]["planning_time_s"] = "fast"
    path = tmp_path / "old.json"
    path.write_text(json.dumps(data))
    with pytest.raises(
        PlanError, match=r"stratcli-plan/1 plan: 'stats\.planning_time_s' must be a"
    ):
        load_plan(path)


def test_many_problems_are_counted_not_listed(tmp_path: Path) -> None:
    data = full_plan().to_dict()
    data["waypoints"] = [{**w, "qpos": "x"} for w in data["waypoints"] * 3]
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(data))
    with pytest.raises(PlanError) as info:
        load_plan(path)
    message = str(info.value)
    assert message.endswith("'waypoints[2].qpos' must be a list, got str; and 3 more."), message


def test_records_coerce_numpy_values_when_built() -> None:
    wp = Waypoint(qpos=np.array([0.5, 1.0]), active=(), move="start")  # type: ignore[arg-type]
    assert wp.qpos == [0.5, 1.0] and type(wp.qpos[0]) is float and wp.active == []
    assert Stats(nodes=np.int64(4)).to_dict()["nodes"] == 4  # type: ignore[arg-type]
    spec = PairSpec(
        name="p",
        body1="a",
        body2="b",
        body1_id=1,
        body2_id=2,
        geoms1=("g",),
        geoms2=(),
        geom_ids1=(np.int64(3),),  # type: ignore[arg-type]
        geom_ids2=(),
        contact=True,
        cone_deg=45,
    )
    assert type(PairRecord.from_spec(spec).cone_deg) is float  # written 45.0, not 45
    with pytest.raises(ValidationError):
        Waypoint(qpos=[0.0], active=[], move="start", nodes=1)  # type: ignore[call-arg]


# Every plan the repository ships: loading one and writing it again gives the same bytes.
REPO = Path(__file__).resolve().parents[1]
SHIPPED_PLANS = sorted(REPO.glob("results/**/plans/*.json"))


def test_every_shipped_plan_file_round_trips_byte_for_byte() -> None:
    assert len(SHIPPED_PLANS) >= 100, "results/ should hold the benched plans"
    changed = [
        p.relative_to(REPO).as_posix()
        for p in SHIPPED_PLANS
        if dumps_plan(load_plan(p)).encode() != p.read_bytes()
    ]
    assert changed == []


# --- fileio -------------------------------------------------------------------------------


def test_atomic_write_creates_parents_and_replaces(tmp_path: Path) -> None:
    path = tmp_path / "x" / "y" / "f.txt"
    atomic_write_text(path, "one\n")
    atomic_write_text(path, "two\n")
    assert path.read_text() == "two\n"
    assert os.listdir(path.parent) == ["f.txt"]
    ref = tmp_path / "ref.txt"
    ref.write_text("")  # the mode an ordinary write gives, not mkstemp's 0600
    assert path.stat().st_mode & 0o777 == ref.stat().st_mode & 0o777


def test_atomic_write_failure_keeps_the_target_and_removes_the_temp(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "f.bin"
    atomic_write_bytes(path, b"old")

    def boom(*args: object) -> None:
        raise OSError("disk on fire")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk on fire"):
        atomic_write_bytes(path, b"new")
    assert path.read_bytes() == b"old"
    assert os.listdir(tmp_path) == ["f.bin"]


def test_a_killed_atomic_write_leaves_only_a_named_temp_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "plan.json"
    atomic_write_bytes(path, b"old")

    class Killed(BaseException):  # stands in for SIGKILL: the cleanup must not run
        pass

    def killed(*args: object) -> None:
        raise Killed

    monkeypatch.setattr(os, "replace", killed)
    monkeypatch.setattr(os, "unlink", killed)
    with pytest.raises(Killed):
        atomic_write_bytes(path, b"new")
    monkeypatch.undo()
    assert path.read_bytes() == b"old"
    (left,) = (p for p in tmp_path.iterdir() if p != path)
    assert left.name.startswith(".plan.json.") and left.name.endswith(".tmp")
    assert is_temp_file(left) and not is_temp_file(path)
    assert not is_temp_file(tmp_path / ".hidden") and not is_temp_file(tmp_path / "a.tmp")
    assert list(tmp_path.glob("*.json")) == [path]


def test_append_line_atomic(tmp_path: Path) -> None:
    path = tmp_path / "runs" / "log.jsonl"
    append_line_atomic(path, '{"a": 1}')
    append_line_atomic(path, '{"a": 2}\n')
    assert path.read_text() == '{"a": 1}\n{"a": 2}\n'
    with pytest.raises(ValueError, match="newline"):
        append_line_atomic(path, "a\nb")
    assert path.read_text() == '{"a": 1}\n{"a": 2}\n'
