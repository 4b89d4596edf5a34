"""Tests of `strat simulate --storyboard / --video`: the replay drawn beside its plan.

The plans are test_simulate's: a disc pushing a 10 x 5 x 5 cm block straight, or pulling
it (which physics does not follow). Drawing needs an OpenGL backend (skipped without one).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from test_check import make_plan, record, wp
from test_simulate import BLOCK, TOUCH
from typer.testing import CliRunner

from stratcli.cli import app
from stratcli.errors import PlanError
from stratcli.plan import GoalRecord, SE2GoalRecord, save_plan
from stratcli.render_replay import render_replay_storyboard, render_replay_video
from stratcli.simulate import trace_file

ENV = {"COLUMNS": "400", "LINES": "200", "NO_COLOR": "1", "TERM": "dumb"}
W, H = 160, 120
TASK = """\
name: t
model: {mjcf: model.xml}
passive: [bx, by, byaw]
pairs: [{name: push, body1: pusher, body2: block, support: true}]
start: {qpos: {px: -0.2}}
goal:
  se2: {joints: [bx, by, byaw], x: 0.05, y: 0.0, yaw_deg: 0.0, pos_tol: 0.002, yaw_tol_deg: 1.0}
"""


def block_plan(folder: Path, dist: float) -> Path:
    """Touch the block's -x face at its centre and move the pusher `dist` along x, the plan
    taking the block with it (a negative `dist` is a pull)."""
    waypoints = [
        wp([-0.2, 0.0, 0.0, 0.0, 0.0], [], "start"),
        wp([TOUCH, 0.0, 0.0, 0.0, 0.0], ["push"], "make"),
        wp([TOUCH + dist, 0.0, dist, 0.0, 0.0], ["push"], "within"),
    ]
    goal = GoalRecord(
        se2=SE2GoalRecord(
            joints=["bx", "by", "byaw"], qposadr=[2, 3, 4], x=dist, y=0.0, yaw=0.0,
            pos_tol=0.002, yaw_tol=math.radians(1.0),
        )
    )  # fmt: skip
    plan = make_plan(
        waypoints,
        [record(BLOCK, "push", "pusher", "block", support=True, cone_deg=45.0)],
        goal,
        passive_joints=["bx", "by", "byaw"],
        min_contacts=1,
    )
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "plan.json"
    save_plan(plan, path, BLOCK)
    (folder / plan.task).write_text(TASK, encoding="utf-8")  # the replay reads its physics
    return path


def frames_of(sheet: np.ndarray, n: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The plan's row and the replay's row of a storyboard of `n` frames."""
    rows = (sheet[:H], sheet[H + 4 :])
    return [[row[:, i * (W + 4) : i * (W + 4) + W] for i in range(n)] for row in rows]  # type: ignore[return-value]


def changed(a: np.ndarray, b: np.ndarray) -> int:
    return int(np.count_nonzero(np.abs(a.astype(int) - b.astype(int)).sum(axis=2) > 30))


def test_the_trace_holds_a_state_per_waypoint(tmp_path: Path) -> None:
    traced = trace_file(block_plan(tmp_path, 0.05))
    assert len(traced.trace) == 3
    assert traced.replay.executes
    assert all(q.shape == (traced.dynamics.m.nq,) for q in traced.trace)


def test_a_pull_shows_the_block_left_behind_in_the_replay_row(gl: str, tmp_path: Path) -> None:
    path = block_plan(tmp_path, -0.05)
    traced = trace_file(path)
    assert not traced.replay.executes
    out = render_replay_storyboard(
        path, traced, tmp_path / "sb.png", frames=3, width=W, height=H, labels=False
    )
    sheet = np.asarray(Image.open(out.path).convert("RGB"))
    assert sheet.shape == (2 * H + 4, 3 * W + 8, 3)
    plan_row, sim_row = frames_of(sheet, 3)
    # the plan takes the block 5 cm along with the pusher; physics moves only the pusher
    assert changed(plan_row[2], plan_row[0]) > 2 * changed(sim_row[2], sim_row[0])
    assert changed(plan_row[0], sim_row[0]) < 20  # at the start both are the same scene


def test_a_straight_push_looks_the_same_in_both_rows(gl: str, tmp_path: Path) -> None:
    path = block_plan(tmp_path, 0.05)
    traced = trace_file(path)
    out = render_replay_storyboard(
        path, traced, tmp_path / "sb.png", frames=3, width=W, height=H, labels=False
    )
    plan_row, sim_row = frames_of(np.asarray(Image.open(out.path).convert("RGB")), 3)
    assert changed(plan_row[2], plan_row[0]) > 200  # the block moved
    assert changed(plan_row[2], sim_row[2]) < 0.2 * changed(plan_row[2], plan_row[0])


def test_the_replay_video_is_the_two_side_by_side(gl: str, tmp_path: Path) -> None:
    path = block_plan(tmp_path, 0.05)
    out = render_replay_video(
        path, trace_file(path), tmp_path / "v.gif", fps=5, duration=1.0, width=W, height=H
    )
    assert (out.width, out.height) == (2 * W + 4, H)
    assert out.frames == 5 + round(0.5 * 5)
    assert out.path.read_bytes()[:3] == b"GIF"


def test_simulate_command_draws_the_replay(gl: str, tmp_path: Path) -> None:
    path = block_plan(tmp_path, -0.05)
    sb, video = tmp_path / "pics" / "sb.png", tmp_path / "pics" / "v.gif"
    result = CliRunner(env=ENV).invoke(
        app, ["simulate", str(path), "--storyboard", str(sb), "--video", str(video),
              "--duration", "0.5"],
    )  # fmt: skip
    assert result.exit_code == 1, result.output  # a pull does not execute
    text = " ".join(re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", result.output).split())
    assert f"wrote {sb}" in text and f"wrote {video}" in text
    assert sb.read_bytes()[:4] == b"\x89PNG" and video.read_bytes()[:3] == b"GIF"


def test_simulate_command_refuses_a_folder_before_simulating(tmp_path: Path) -> None:
    path = block_plan(tmp_path, 0.05)
    result = CliRunner(env=ENV).invoke(app, ["simulate", str(path), "--storyboard", str(tmp_path)])
    assert result.exit_code == 2
    assert "is a folder" in result.output and "simulating" not in result.output


def test_a_plan_away_from_its_task_file_is_refused_not_replayed_under_defaults(
    tmp_path: Path,
) -> None:
    path = block_plan(tmp_path, 0.05)
    (tmp_path / "task.yaml").unlink()
    with pytest.raises(PlanError, match=r"task file .*task\.yaml .*does not exist"):
        trace_file(path)
    result = CliRunner(env=ENV).invoke(app, ["simulate", str(path)])
    assert result.exit_code == 2, result.output
    assert "does not exist" in result.output and "Traceback" not in result.output
