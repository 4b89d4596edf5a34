"""Tests of the `strat` command line: exit codes, messages, and the files each command writes.

Everything that plans uses the point2d task (it solves in milliseconds). Commands run
through typer's CliRunner on `stratcli.cli.app`; one test runs the installed console
script in a subprocess to prove it starts and never prints a traceback.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner, Result

from stratcli.cli import app
from stratcli.plan import PLAN_FORMAT

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"
STRAT = Path(sys.executable).parent / "strat"

# Wide consoles so that rich does not wrap a message or a table row over several lines.
ENV = {"COLUMNS": "400", "LINES": "200", "NO_COLOR": "1", "TERM": "dumb"}
_ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")

Invoke = Callable[..., Result]


def raw(result: Result | subprocess.CompletedProcess[str]) -> str:
    """Everything the command printed (stdout and stderr), without colour codes."""
    if isinstance(result, subprocess.CompletedProcess):
        return _ANSI.sub("", result.stdout + result.stderr)
    return _ANSI.sub("", result.output)


def flat(result: Result | subprocess.CompletedProcess[str]) -> str:
    """The output with every run of whitespace made one space (rich wraps long lines)."""
    return " ".join(raw(result).split())


@pytest.fixture
def strat() -> Invoke:
    """Runs `strat ARGS...` in-process and returns the click Result."""
    runner = CliRunner(env=ENV)

    def invoke(*args: object) -> Result:
        return runner.invoke(app, [str(a) for a in args])

    return invoke


def no_traceback(result: Result) -> None:
    """The command ended by exiting, not by an exception escaping it."""
    out = raw(result)
    assert "Traceback" not in out, out
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"{type(result.exception).__name__}: {result.exception}\n{out}"
    )


def user_error(result: Result, *needles: str) -> str:
    """Asserts exit 2 with one `error:` paragraph holding every needle; returns it flat."""
    no_traceback(result)
    assert result.exit_code == 2, raw(result)
    out = raw(result).strip()
    assert out.startswith("error:"), out
    assert "\n\n" not in out, out  # one paragraph
    text = flat(result)
    for needle in needles:
        assert needle in text, f"{needle!r} not in: {text}"
    return text


def point2d() -> dict[str, Any]:
    return yaml.safe_load((TASKS / "point2d.yaml").read_text())


def write_task(folder: Path, data: dict[str, Any] | str, name: str = "task") -> Path:
    """A task YAML in `folder` beside a copy of point2d.xml (data as a mapping or raw text)."""
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(TASKS / "point2d.xml", folder / "point2d.xml")
    path = folder / f"{name}.yaml"
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return path


def point2d_with_far_box(folder: Path) -> Path:
    """point2d.xml plus a box far outside the robot's joint range: a contact never made."""
    xml = (
        (TASKS / "point2d.xml")
        .read_text()
        .replace(
            "</worldbody>",
            '  <body name="far" pos="5 5 0"><geom name="far" type="box" size="0.1 0.1 0.1"/>'
            "</body>\n  </worldbody>",
        )
    )
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "far.xml").write_text(xml)
    return folder / "far.xml"


@pytest.fixture(scope="module")
def solved_plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A plan of point2d written by `strat plan`, to copy and tamper with."""
    out = tmp_path_factory.mktemp("solved") / "plan.json"
    result = CliRunner(env=ENV).invoke(
        app, ["plan", str(TASKS / "point2d.yaml"), "--out", str(out)]
    )
    assert result.exit_code == 0, raw(result)
    return out


def copy_plan(plan: Path, folder: Path) -> Path:
    """The plan and its model copied into `folder`, its task path made to still point at
    its task."""
    folder.mkdir(parents=True, exist_ok=True)
    data = json.loads(plan.read_text())
    shutil.copy(plan.parent / data["model"], folder / data["model"])
    task = (plan.parent / data["task"]).resolve()
    data["task"] = Path(os.path.relpath(task, folder.resolve())).as_posix()
    (folder / plan.name).write_text(json.dumps(data, indent=1))
    return folder / plan.name


def edit_plan(plan: Path, edit: Callable[[dict[str, Any]], None]) -> None:
    data = json.loads(plan.read_text())
    edit(data)
    plan.write_text(json.dumps(data, indent=1))


# ---------------------------------------------------------------------------------------
# --help


def test_top_level_help_lists_every_command(strat: Invoke) -> None:
    result = strat("--help")
    assert result.exit_code == 0, raw(result)
    text = flat(result)
    for command in ("plan", "check", "simulate", "tasks", "inspect", "bench", "report", "walk",
                    "render", "view"):  # fmt: skip
        assert command in text


HELP = {
    "plan": ["task", "--seed", "--out", "--time-limit"],
    "check": ["PLAN"],
    "simulate": ["PLAN", "--json", "--support-friction-scale", "--contact-friction-scale"],
    "tasks": ["folder"],
    "inspect": ["model", "franka_emika_panda/panda"],
    "bench": [
        "TASKS", "--trials", "--workers", "--time-limit", "--seed-base", "--out", "--resume",
        "--backend", "--address", "stratcli[ray]", "--no-simulate", "--perturb",
    ],
    "render": [
        "PLAN", "--storyboard", "--video", "--frames", "--fps", "--duration", "--width",
        "--height", "--azimuth", "--elevation", "--distance", ".mp4", ".gif", "MUJOCO_GL=egl",
    ],
    "view": ["PLAN", "--duration", "--loop", "display", "strat render"],
}  # fmt: skip


@pytest.mark.parametrize("command", list(HELP))
def test_command_help_mentions_its_arguments(strat: Invoke, command: str) -> None:
    result = strat(command, "--help")
    no_traceback(result)
    assert result.exit_code == 0, raw(result)
    text = flat(result)
    assert f"Usage: root {command} [OPTIONS]" in text
    for word in HELP[command]:
        assert word in text, f"{word!r} not in `strat {command} --help`: {text}"


@pytest.mark.parametrize("command", ["plan", "bench"])
def test_time_limit_help_shows_its_unit(strat: Invoke, command: str) -> None:
    text = flat(strat(command, "--help"))
    assert "limit [s]" in text, text


def test_bench_help_states_the_perturbed_contact_model_the_bench_uses(strat: Invoke) -> None:
    from stratcli.perturb import PERTURBED

    keys = PERTURBED["mujoco_contacts"][2]
    text = flat(strat("bench", "--help"))
    assert f"physics.contact_time_constant {keys['contact_time_constant']:g}," in text, text
    assert f"physics.noslip {str(keys['noslip']).lower()})" in text, text


# ---------------------------------------------------------------------------------------
# plan and check, the happy path


def test_plan_writes_plan_and_model_and_check_accepts_it(strat: Invoke, tmp_path: Path) -> None:
    out = tmp_path / "out" / "p2d.json"
    result = strat("plan", TASKS / "point2d.yaml", "--out", out)
    no_traceback(result)
    assert result.exit_code == 0, raw(result)
    text = flat(result)
    assert text.startswith("solved point2d seed 0")
    assert "makes / breaks 2 / 0" in text
    assert str(out) in text

    data = json.loads(out.read_text())
    assert data["format"] == PLAN_FORMAT
    assert data["solved"] is True and data["status"] == "solved"
    assert (out.parent / data["model"]).is_file()
    assert data["model"] == "point2d.scene.xml"
    assert (out.parent / data["task"]).resolve() == (TASKS / "point2d.yaml").resolve()
    assert data["waypoints"][0]["move"] == "start"
    assert data["waypoints"][-1]["active"] == ["floor", "wall"]
    assert not [p.name for p in out.parent.iterdir() if p.name.endswith(".tmp")]

    checked = strat("check", out)
    no_traceback(checked)
    assert checked.exit_code == 0, raw(checked)
    assert flat(checked).startswith(f"ok, solved {out}: ")


def test_plan_default_path_and_seed(strat: Invoke, tmp_path: Path, monkeypatch: Any) -> None:
    monkeypatch.chdir(tmp_path)
    result = strat("plan", TASKS / "point2d.yaml", "--seed", 3)
    assert result.exit_code == 0, raw(result)
    plan = tmp_path / "results" / "point2d" / "plans" / "seed0003.json"
    assert plan.is_file()
    assert (plan.parent / "point2d.scene.xml").is_file()
    assert json.loads(plan.read_text())["seed"] == 3
    assert "seed 3" in flat(result)
    assert strat("check", plan.relative_to(tmp_path)).exit_code == 0


def test_plan_is_reproducible_for_a_seed(strat: Invoke, tmp_path: Path) -> None:
    a, b = tmp_path / "a" / "p.json", tmp_path / "b" / "p.json"
    assert strat("plan", TASKS / "point2d.yaml", "--seed", 5, "--out", a).exit_code == 0
    assert strat("plan", TASKS / "point2d.yaml", "--seed", 5, "--out", b).exit_code == 0
    da, db = json.loads(a.read_text()), json.loads(b.read_text())
    assert da["waypoints"] == db["waypoints"]
    assert (a.parent / "point2d.scene.xml").read_text() == (
        b.parent / "point2d.scene.xml"
    ).read_text()


# ---------------------------------------------------------------------------------------
# check on plans that are wrong or unreadable


def test_check_reports_changed_counts(strat: Invoke, solved_plan: Path, tmp_path: Path) -> None:
    plan = copy_plan(solved_plan, tmp_path)

    def edit(d: dict[str, Any]) -> None:
        d["stats"]["makes"] += 3

    edit_plan(plan, edit)
    result = strat("check", plan)
    no_traceback(result)
    assert result.exit_code == 1, raw(result)
    text = flat(result)
    assert "1 violation(s)" in text
    assert "stats.makes = 5" in text
    assert "- counts:" in text


def test_check_reports_a_waypoint_in_penetration(
    strat: Invoke, solved_plan: Path, tmp_path: Path
) -> None:
    plan = copy_plan(solved_plan, tmp_path)
    k = len(json.loads(plan.read_text())["waypoints"]) // 2

    def edit(d: dict[str, Any]) -> None:
        d["waypoints"][k]["qpos"][1] = -0.05  # the sphere's centre inside the floor

    edit_plan(plan, edit)
    result = strat("check", plan)
    no_traceback(result)
    assert result.exit_code == 1, raw(result)
    text = flat(result)
    assert f"waypoint {k}: pair 'floor' penetrates: gap -0.1 m" in text
    assert f"- waypoint {k}:" in text


def test_check_reports_a_waypoint_outside_its_limits(
    strat: Invoke, solved_plan: Path, tmp_path: Path
) -> None:
    plan = copy_plan(solved_plan, tmp_path)

    def edit(d: dict[str, Any]) -> None:
        d["waypoints"][1]["qpos"][0] = 2.0

    edit_plan(plan, edit)
    result = strat("check", plan)
    assert result.exit_code == 1, raw(result)
    assert "waypoint 1: joint 'x' = 2 is outside its range [-0.3, 1.2]" in flat(result)


def test_check_truncated_plan(strat: Invoke, solved_plan: Path, tmp_path: Path) -> None:
    plan = copy_plan(solved_plan, tmp_path)
    text = plan.read_text()
    plan.write_text(text[: len(text) // 2])
    user_error(strat("check", plan), str(plan), "not valid JSON", "truncated")


def test_check_plan_of_another_format(strat: Invoke, solved_plan: Path, tmp_path: Path) -> None:
    plan = copy_plan(solved_plan, tmp_path)

    def edit(d: dict[str, Any]) -> None:
        d["format"] = "stratcli-plan/99"

    edit_plan(plan, edit)
    user_error(strat("check", plan), str(plan), "'stratcli-plan/99'", "'stratcli-plan/1'")


def test_check_plan_whose_model_was_deleted(
    strat: Invoke, solved_plan: Path, tmp_path: Path
) -> None:
    plan = copy_plan(solved_plan, tmp_path)
    (tmp_path / "point2d.scene.xml").unlink()
    user_error(
        strat("check", plan), str(plan), str(tmp_path / "point2d.scene.xml"), "does not exist"
    )


def test_check_plan_that_is_not_an_object(strat: Invoke, tmp_path: Path) -> None:
    plan = tmp_path / "list.json"
    plan.write_text("[]\n")
    user_error(strat("check", plan), str(plan), "must be an object")


def test_check_plan_with_a_missing_key(strat: Invoke, solved_plan: Path, tmp_path: Path) -> None:
    plan = copy_plan(solved_plan, tmp_path)

    def edit(d: dict[str, Any]) -> None:
        del d["waypoints"][2]["move"]

    edit_plan(plan, edit)
    user_error(strat("check", plan), str(plan), "waypoints[2].move")


def test_check_missing_plan_file(strat: Invoke, tmp_path: Path) -> None:
    user_error(
        strat("check", tmp_path / "nope.json"), str(tmp_path / "nope.json"), "does not exist"
    )


# ---------------------------------------------------------------------------------------
# plan: bad input, each exit 2 with the key named and nothing written


def _typo(d: dict[str, Any]) -> None:
    d["pairs"][0]["bdy2"] = d["pairs"][0].pop("body2")


def _wrong_type(d: dict[str, Any]) -> None:
    d["planner"]["step"] = "fast"


def _missing(d: dict[str, Any]) -> None:
    del d["name"]


def _no_model(d: dict[str, Any]) -> None:
    d["model"]["mjcf"] = "nosuch.xml"


def _rejected(d: dict[str, Any]) -> None:
    d["model"]["mjcf"] = "rejected.xml"


def _uncompilable(d: dict[str, Any]) -> None:
    d["model"]["mjcf"] = "zero_size.xml"


def _unknown_body(d: dict[str, Any]) -> None:
    d["pairs"][1]["body2"] = "wal"


def _passive_locked(d: dict[str, Any]) -> None:
    d["passive"] = ["x"]
    d["lock"] = {"x": 0.3}


def _goal_not_passive(d: dict[str, Any]) -> None:
    d["goal"]["joints"] = {"x": {"value": 0.5, "tol": 0.01}}


def _zero_contact_tol(d: dict[str, Any]) -> None:
    d["planner"]["contact_tol"] = 0


def _zero_goal_tol(d: dict[str, Any]) -> None:
    d["goal"]["joints"] = {"x": {"value": 0.5, "tol": 0.0}}


def _start_in_floor(d: dict[str, Any]) -> None:
    d["start"]["qpos"]["y"] = -0.05


def _start_beyond_limits(d: dict[str, Any]) -> None:
    d["start"]["qpos"]["y"] = 1.5


def _goal_unknown_pair(d: dict[str, Any]) -> None:
    d["goal"]["active"] = ["floor", "wal"]


BAD_TASKS = {
    "typo_did_you_mean": (
        _typo,
        ["pairs[0].bdy2", "unknown key 'bdy2'", "did you mean 'body2'?", "pairs[0].body2"],
    ),
    "wrong_type": (_wrong_type, ["planner.step", "valid number", "'fast'"]),
    "missing_key": (_missing, ["name: required key is missing"]),
    "model_not_found": (_no_model, ["model.mjcf", "nosuch.xml"]),
    "mjcf_rejected": (_rejected, ["rejected.xml", "MuJoCo rejects", "bodyy"]),
    "mjcf_does_not_compile": (_uncompilable, ["MuJoCo cannot compile", "size 0 must be positive"]),
    "unknown_body": (
        _unknown_body,
        ["pairs[1].body2", "no body 'wal'", "did you mean 'wall'?", "'floor'", "'robot'"],
    ),
    "passive_also_locked": (_passive_locked, ["passive[0]", "lock.x", "either passive or locked"]),
    "goal_not_passive": (_goal_not_passive, ["goal.joints.x", "not passive"]),
    "zero_contact_tol": (_zero_contact_tol, ["planner.contact_tol", "greater than 0", "found 0"]),
    "zero_goal_tol": (_zero_goal_tol, ["goal.joints.x.tol", "greater than 0"]),
    "goal_unknown_pair": (_goal_unknown_pair, ["goal.active[1]", "no pair 'wal'", "'wall'"]),
    "start_in_penetration": (
        _start_in_floor,
        ["pair 'floor'", "penetrates", "signed distance -0.1 m", "start.qpos"],
    ),
    "start_beyond_limits": (
        _start_beyond_limits,
        ["start.qpos.y", "[-0.3, 1.2]", "joint 'y'", "found 1.5"],
    ),
}


@pytest.mark.parametrize("case", list(BAD_TASKS))
def test_plan_bad_task(strat: Invoke, tmp_path: Path, case: str) -> None:
    edit, needles = BAD_TASKS[case]
    data = point2d()
    edit(data)
    task = write_task(tmp_path, data)
    (tmp_path / "rejected.xml").write_text("<mujoco><worldbody><bodyy/></worldbody></mujoco>\n")
    (tmp_path / "zero_size.xml").write_text(
        '<mujoco><worldbody><body name="robot"><geom type="box"/></body></worldbody></mujoco>\n'
    )
    out = tmp_path / "out" / "plan.json"
    text = user_error(strat("plan", task, "--out", out), *needles)
    if case not in ("mjcf_rejected", "start_in_penetration"):
        assert str(task) in text  # the message names the task file
    assert not out.parent.exists(), "a bad task must not write anything"


def test_plan_yaml_that_does_not_parse(strat: Invoke, tmp_path: Path) -> None:
    task = write_task(tmp_path, "name: broken\npairs: [\n  - a\n")
    out = tmp_path / "out" / "plan.json"
    user_error(strat("plan", task, "--out", out), str(task), "YAML does not parse", "line 3")
    assert not out.parent.exists()


def test_plan_key_given_twice(strat: Invoke, tmp_path: Path) -> None:
    text = (TASKS / "point2d.yaml").read_text() + "seed: 4\n"  # seed is already there
    task = write_task(tmp_path, text)
    user_error(strat("plan", task, "--out", tmp_path / "out" / "p.json"), "'seed' given twice")


def test_plan_missing_task_file(strat: Invoke, tmp_path: Path) -> None:
    user_error(strat("plan", tmp_path / "none.yaml"), str(tmp_path / "none.yaml"), "no such task")


def test_plan_empty_task_file(strat: Invoke, tmp_path: Path) -> None:
    task = write_task(tmp_path, "")
    user_error(strat("plan", task), str(task), "empty")


def test_plan_negative_seed_is_a_user_error(strat: Invoke, tmp_path: Path) -> None:
    out = tmp_path / "out" / "p.json"
    user_error(strat("plan", TASKS / "point2d.yaml", "--seed", -1, "--out", out), "seed")
    assert not out.parent.exists()


@pytest.mark.parametrize("limit", ["0", "-1"])
def test_plan_non_positive_time_limit_is_a_user_error(
    strat: Invoke, tmp_path: Path, limit: str
) -> None:
    out = tmp_path / "out" / "p.json"
    user_error(
        strat("plan", TASKS / "point2d.yaml", "--time-limit", limit, "--out", out), "time-limit"
    )
    assert not out.parent.exists()


def test_plan_out_is_a_directory(strat: Invoke, tmp_path: Path) -> None:
    out = tmp_path / "plans"
    out.mkdir()
    user_error(strat("plan", TASKS / "point2d.yaml", "--out", out), str(out))
    assert not (tmp_path / "point2d.scene.xml").exists(), "a half-written plan: model without plan"


def test_plan_out_under_a_file(strat: Invoke, tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("")
    user_error(
        strat("plan", TASKS / "point2d.yaml", "--out", tmp_path / "afile" / "p.json"), "afile"
    )


def test_plan_out_named_as_its_own_model(strat: Invoke, tmp_path: Path) -> None:
    out = tmp_path / "out" / "point2d.scene.xml"  # the model is written beside the plan as this
    user_error(strat("plan", TASKS / "point2d.yaml", "--out", out), str(out), "own model")
    assert not out.parent.exists()


def test_plan_start_in_penetration_names_the_task_file(strat: Invoke, tmp_path: Path) -> None:
    data = point2d()
    _start_in_floor(data)
    task = write_task(tmp_path, data)
    text = user_error(strat("plan", task, "--out", tmp_path / "out" / "p.json"), "penetrates")
    assert str(task.resolve()) in text


def test_main_reports_an_os_error_without_a_traceback(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import stratcli.cli as cli

    def app_that_cannot_write() -> None:
        raise OSError(28, "No space left on device", "results/x/trials.jsonl")

    monkeypatch.setattr(cli, "app", app_that_cannot_write)
    with pytest.raises(SystemExit) as exit_info:
        cli.main()
    assert exit_info.value.code == 2
    err = " ".join(_ANSI.sub("", capsys.readouterr().err).split())
    assert err.startswith("error:") and "No space left on device" in err, err
    assert "results/x/trials.jsonl" in err


# ---------------------------------------------------------------------------------------
# plan: a goal that cannot be reached


def test_unreachable_goal_writes_an_unsolved_plan_that_checks(
    strat: Invoke, tmp_path: Path
) -> None:
    point2d_with_far_box(tmp_path)
    data = point2d()
    data["name"] = "far"
    data["model"]["mjcf"] = "far.xml"
    data["pairs"].append({"name": "far", "body1": "robot", "body2": "far"})
    data["goal"]["active"] = ["floor", "far"]  # the far box is outside the joint range
    task = write_task(tmp_path, data, "far")
    out = tmp_path / "out" / "far.json"

    result = strat("plan", task, "--out", out, "--time-limit", "0.5")
    no_traceback(result)
    assert result.exit_code == 1, raw(result)
    text = flat(result)
    status = text.split()[0]
    assert status in ("time_limit", "node_limit"), text
    assert re.search(r"goal distance \d", text), text

    data = json.loads(out.read_text())
    assert data["solved"] is False and data["status"] == status
    assert data["stats"]["goal_distance"] > 1.0
    assert data["waypoints"], "the path to the closest node is written"
    assert data["model"] == "far.scene.xml" and (out.parent / "far.scene.xml").is_file()

    checked = strat("check", out)
    no_traceback(checked)
    assert checked.exit_code == 0, raw(checked)
    assert flat(checked).startswith(f"ok, unsolved ({status}) ")


# ---------------------------------------------------------------------------------------
# tasks


def _rows(result: Result) -> dict[str, list[str]]:
    """The rows of a rich table printed by a command, by their first cell."""
    rows = {}
    for line in raw(result).splitlines():
        cells = [c.strip() for c in re.split(r"[│┃|]", line)]
        cells = cells[1:-1] if len(cells) > 2 else []
        if cells and cells[0]:
            rows[cells[0]] = cells
    return rows


@pytest.fixture
def task_folder(tmp_path: Path) -> Path:
    """A folder with copies of the point2d and planar_push tasks and their models."""
    folder = tmp_path / "tasks"
    folder.mkdir()
    for name in ("point2d", "planar_push"):
        for ext in ("yaml", "xml"):
            shutil.copy(TASKS / f"{name}.{ext}", folder / f"{name}.{ext}")
    return folder


def test_tasks_lists_each_task(strat: Invoke, task_folder: Path) -> None:
    result = strat("tasks", task_folder)
    no_traceback(result)
    assert result.exit_code == 0, raw(result)
    rows = _rows(result)
    assert rows["point2d.yaml"][1:3] == ["2", "2"]  # n, |I|
    assert rows["planar_push.yaml"][1:3] == ["5", "3"]
    assert rows["point2d.yaml"][-1] == "ok" and rows["planar_push.yaml"][-1] == "ok"
    assert "block_x, block_y, block_yaw" in rows["planar_push.yaml"][3]
    assert "SE(2) pose" in rows["planar_push.yaml"][4]


def test_tasks_default_folder(strat: Invoke, task_folder: Path, monkeypatch: Any) -> None:
    monkeypatch.chdir(task_folder.parent)
    result = strat("tasks")
    assert result.exit_code == 0, raw(result)
    assert {"point2d.yaml", "planar_push.yaml"} <= set(_rows(result))


def test_tasks_shows_a_broken_task(strat: Invoke, task_folder: Path) -> None:
    data = point2d()
    data["pairs"][0]["body2"] = "flor"
    (task_folder / "broken.yaml").write_text(yaml.safe_dump(data))
    result = strat("tasks", task_folder)
    no_traceback(result)
    assert result.exit_code == 1, raw(result)
    rows = _rows(result)
    assert rows["point2d.yaml"][-1] == "ok"
    assert "broken.yaml" in rows
    assert "no body 'flor'" in flat(result)
    assert "pairs[0].body2" in flat(result)


def test_tasks_empty_folder(strat: Invoke, tmp_path: Path) -> None:
    user_error(strat("tasks", tmp_path), "no task files", str(tmp_path))


# ---------------------------------------------------------------------------------------
# inspect


def test_inspect_mjcf(strat: Invoke) -> None:
    result = strat("inspect", TASKS / "planar_push.xml")
    no_traceback(result)
    assert result.exit_code == 0, raw(result)
    text = flat(result)
    assert "nq=5 nv=5" in text
    rows = _rows(result)
    for joint, kind in [
        ("pusher_x", "slide"),
        ("pusher_y", "slide"),
        ("block_x", "slide"),
        ("block_y", "slide"),
        ("block_yaw", "hinge"),
    ]:
        assert rows[joint][1] == kind
    assert rows["pusher_x"][2] == "[-0.4, 0.7]"
    assert rows["block_yaw"][2] == "-"
    for body in ("world", "obstacle", "pusher", "block"):
        assert body in rows
    assert rows["block"][1:] == ["world", "block"]


def test_inspect_mjcf_that_does_not_exist(strat: Invoke, tmp_path: Path) -> None:
    user_error(strat("inspect", tmp_path / "nope.xml"), "nope.xml")


_MENAGERIE = os.environ.get("MENAGERIE_ROOT")


@pytest.mark.skipif(
    not _MENAGERIE or not (Path(_MENAGERIE) / "franka_emika_panda").is_dir(),
    reason="MENAGERIE_ROOT is not set to a local mujoco_menagerie with franka_emika_panda",
)
def test_inspect_menagerie_robot(strat: Invoke) -> None:
    result = strat("inspect", "franka_emika_panda/panda")
    no_traceback(result)
    assert result.exit_code == 0, raw(result)
    rows = _rows(result)
    assert "franka_emika_panda/panda: nq=9 nv=9" in flat(result)
    for joint in [f"joint{i}" for i in range(1, 8)] + ["finger_joint1", "finger_joint2"]:
        assert joint in rows
    for body in ("link7", "hand", "left_finger", "right_finger"):
        assert body in rows
    assert "keyframes: home" in flat(result)


def test_inspect_unknown_robot_lists_the_robots(strat: Invoke) -> None:
    text = user_error(strat("inspect", "nosuchrobot"), "no Menagerie robot 'nosuchrobot'")
    assert "franka_emika_panda" in text and "robots are:" in text


def test_inspect_robot_typo_suggests_a_name(strat: Invoke) -> None:
    user_error(strat("inspect", "franka_emika_pand"), "did you mean 'franka_emika_panda'")


# ---------------------------------------------------------------------------------------
# the installed console script


@pytest.mark.skipif(not STRAT.exists(), reason=f"no console script at {STRAT}")
def test_console_script_plans_checks_and_reports_errors_without_traceback(
    tmp_path: Path,
) -> None:
    env = {**os.environ, **ENV}

    def run(*args: object) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [str(STRAT), *map(str, args)],
            capture_output=True,
            text=True,
            env=env,
            cwd=tmp_path,
            timeout=120,
            check=False,
        )

    out = tmp_path / "p.json"
    planned = run("plan", TASKS / "point2d.yaml", "--out", out)
    assert planned.returncode == 0, raw(planned)
    assert flat(planned).startswith("solved point2d")
    checked = run("check", out)
    assert checked.returncode == 0, raw(checked)
    assert flat(checked).startswith("ok, solved ")

    out.write_text(out.read_text()[:100])
    broken = run("check", out)
    assert broken.returncode == 2, raw(broken)
    assert "Traceback" not in raw(broken)
    assert broken.stderr.startswith("error:") and str(out) in flat(broken)

    bad = point2d()
    bad["pairs"][0]["body2"] = "flor"
    task = write_task(tmp_path, bad)
    rejected = run("plan", task)
    assert rejected.returncode == 2, raw(rejected)
    assert "Traceback" not in raw(rejected)
    assert "no body 'flor'" in flat(rejected)
    assert not (tmp_path / "results").exists()


def test_plan_out_inside_the_task_folder_leaves_the_task_byte_identical(
    strat: Invoke, tmp_path: Path
) -> None:
    """The data-loss defect: a plan written beside its task must not overwrite the
    task's scene, nor leave anything but its own files there."""
    task = write_task(tmp_path, point2d())
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    out = tmp_path / "try.json"
    result = strat("plan", task, "--out", out)
    assert result.exit_code == 0, raw(result)
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert {k: v for k, v in after.items() if k in before} == before
    assert sorted(set(after) - set(before)) == ["point2d.scene.xml", "try.json"]
    assert strat("tasks", tmp_path).exit_code == 0
    assert strat("check", out).exit_code == 0
    again = strat("plan", task, "--out", out)  # strat's own outputs may be rewritten
    assert again.exit_code == 0, raw(again)


def test_plan_refuses_to_overwrite_a_scene_file_strat_did_not_write(
    strat: Invoke, tmp_path: Path
) -> None:
    task = write_task(tmp_path, point2d())
    theirs = tmp_path / "out" / "point2d.scene.xml"
    theirs.parent.mkdir()
    theirs.write_text("<mujoco/>\n")
    user_error(
        strat("plan", task, "--out", tmp_path / "out" / "p.json"),
        str(theirs),
        "not written by strat",
    )
    assert theirs.read_text() == "<mujoco/>\n"
    assert sorted(p.name for p in theirs.parent.iterdir()) == ["point2d.scene.xml"]


def test_check_rejects_a_first_waypoint_off_the_tasks_start(
    strat: Invoke, solved_plan: Path, tmp_path: Path
) -> None:
    plan = copy_plan(solved_plan, tmp_path)
    assert strat("check", plan).exit_code == 0

    def edit(d: dict[str, Any]) -> None:
        d["waypoints"][0]["qpos"][0] += 1e-4  # 0.1 mm off the start

    edit_plan(plan, edit)
    result = strat("check", plan)
    assert result.exit_code == 1, raw(result)
    text = flat(result)
    assert "1 violation(s)" in text
    assert "waypoint 0: qpos[0]" in text and "is not the task's start" in text, text


def test_check_needs_the_task_file_for_the_start(
    strat: Invoke, solved_plan: Path, tmp_path: Path
) -> None:
    plan = copy_plan(solved_plan, tmp_path)
    edit_plan(plan, lambda d: d.update(task="nowhere/task.yaml"))
    result = strat("check", plan)
    assert result.exit_code == 1, raw(result)
    assert "start: the plan's task file" in flat(result) and "nowhere" in flat(result)


def test_simulate_reports_a_plan_that_does_not_execute(strat: Invoke, tmp_path: Path) -> None:
    """planar_push's plan of seed 0 does not execute in physics (the planner's conditions
    are kinematic): exit 1, with the errors against the goal; --json prints one object."""
    out = tmp_path / "p.json"
    assert strat("plan", TASKS / "planar_push.yaml", "--out", out).exit_code == 0
    result = strat("simulate", out)
    no_traceback(result)
    assert result.exit_code == 1, raw(result)
    text = flat(result)
    assert text.startswith(f"does not execute {out} in physics")
    assert "final position error" in text and "(tol 20 mm)" in text
    as_json = strat("simulate", out, "--json", "--support-friction-scale", "0.5")
    data = json.loads(as_json.stdout)
    assert data["executes"] is False and data["physics"]["support_friction"] == 0.15
    # `strat bench --perturb`'s replay under MuJoCo's own contact model sets those keys
    from stratcli.bench import PERTURBED
    from stratcli.simulate import simulate_file

    keys = PERTURBED["mujoco_contacts"][2]
    physics = simulate_file(out, physics=keys).physics
    assert physics["contact_time_constant"] == 0.02 and physics["noslip"] is False


def test_simulate_refuses_a_plan_with_no_object(strat: Invoke, solved_plan: Path) -> None:
    user_error(strat("simulate", solved_plan), "no passive joints")


def test_simulate_refuses_a_bad_scale(strat: Invoke, solved_plan: Path) -> None:
    user_error(strat("simulate", solved_plan, "--contact-friction-scale", "0"), "greater than 0")
