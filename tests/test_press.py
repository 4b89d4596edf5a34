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
from stratcli.planner import Planner
from stratcli.press import press_label
from stratcli.scene import load_scene
from stratcli.solve import plan_task
from stratcli.space import StratifiedSpace
from stratcli.tree import Anchor, State, Waypoint
from tests.markers import needs_menagerie

TASKS = Path(__file__).resolve().parents[1] / "tasks"


def with_press(tmp_path: Path, press: float) -> Path:
    """tasks/planar_push.yaml with `planner.press` set, written beside its model's path."""
    task = yaml.safe_load((TASKS / "planar_push.yaml").read_text())
    task["model"]["mjcf"] = str(TASKS / "planar_push.xml")
    task["planner"]["press"] = press
    path = tmp_path / f"planar_push_press{press:g}.yaml"
    path.write_text(yaml.safe_dump(task))
    return path


def held_gaps(task: Path, plan_file: Path) -> list[np.ndarray]:
    """The gaps of the held contacts at each waypoint of a plan [contact tolerances]."""
    space = StratifiedSpace(load_scene(task))
    names = [p.name for p in space.pairs]
    gaps = []
    for w in load_plan(plan_file).waypoints:
        phi = space.proj.evaluate(np.array(w.qpos))
        gaps.append(np.array([phi[names.index(a)] / space.contact_tol for a in w.active]))
    return gaps


@pytest.mark.parametrize("seed", [0, 1])
def test_a_solved_path_holds_its_contacts_pressed_in_and_still_checks(
    tmp_path: Path, seed: int
) -> None:
    pressed, kept = with_press(tmp_path, 0.4), with_press(tmp_path, 0.0)
    gaps, qs = {}, {}
    for task in (pressed, kept):
        out = tmp_path / task.stem / "plan.json"
        outcome = plan_task(task, seed=seed, out=out, time_limit=60.0)
        assert outcome.result.solved
        report = check_plan(out)
        assert report.ok, report.violations[:3]
        gaps[task] = held_gaps(task, out)
        qs[task] = [w.qpos for w in load_plan(out).waypoints]
    # the press comes after the search: the same path, each run pressed whole or kept
    assert len(qs[pressed]) == len(qs[kept])
    moved = [k for k, (a, b) in enumerate(zip(qs[pressed], qs[kept], strict=True)) if a != b]
    held = [k for k in moved if len(gaps[pressed][k])]
    assert held, "no run was pressed"
    # where the press moved the robot, the held contacts are pressed in: a sticking leaf's
    # anchor is moved so that its median gap is -0.4 tolerances, less deep where its gap
    # drifts along the leaf and the least one would pass -0.45; the search held them near
    # +0.5; never below the pins' floor of -0.5
    at = np.concatenate([gaps[pressed][k] for k in held])
    assert -0.45 <= np.median(at) < -0.25
    assert np.median(np.concatenate([gaps[kept][k] for k in held])) > 0.3
    assert min(g.min() for g in gaps[pressed] if len(g)) >= -0.5 - 1e-6


def test_a_deeper_press_sinks_its_contacts_deeper_and_still_checks(tmp_path: Path) -> None:
    # pressed 0.8 tolerances in, a held contact may end a step 0.9 deep (`Press.sink`), a
    # tenth past its press, and the plan still passes `strat check`, which allows -1
    task = with_press(tmp_path, 0.8)
    out = tmp_path / "deep" / "plan.json"
    assert plan_task(task, seed=0, out=out, time_limit=60.0).result.solved
    report = check_plan(out)
    assert report.ok, report.violations[:3]
    at = np.concatenate([g for g in held_gaps(task, out) if len(g)])
    pressed = at[at < 0.0]
    assert -0.85 <= np.median(pressed) < -0.6
    assert at.min() >= -0.9 - 1e-6
    assert StratifiedSpace(load_scene(task)).press.sink == pytest.approx(0.9)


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


@needs_menagerie
def test_a_press_carried_onto_the_next_waypoint_keeps_the_joints_in_range(
    tmp_path: Path,
) -> None:
    """Cube seed 1022 (held out): a press carried from one waypoint onto the next took the
    ring finger's distal joint 1.2 mrad past its limit, which `strat check` refused; the
    press now keeps every joint within its range, and the plan checks."""
    out = tmp_path / "plan.json"
    outcome = plan_task(TASKS / "cube.yaml", seed=1022, out=out, time_limit=120.0)
    assert outcome.result.solved
    space = StratifiedSpace(load_scene(TASKS / "cube.yaml"))
    assert all(space.proj.within_limits(np.array(w.qpos)) for w in load_plan(out).waypoints)
    report = check_plan(out)
    assert report.ok, report.violations[:3]


def test_the_press_checks_its_own_steps_and_not_the_searchs(tmp_path: Path) -> None:
    """Every step the press changed is checked as `clear`; a step of two waypoints the
    search made itself is not checked again."""
    task = with_press(tmp_path, 0.5)
    space = StratifiedSpace(load_scene(task))
    press = space.press
    captured: dict[str, list] = {}
    original = press.__call__

    def keep(path: list) -> list:
        captured["in"] = list(path)
        out = original(path)
        captured["out"] = list(out)
        return out

    space.press = keep  # type: ignore[method-assign]
    result = Planner(space, seed=0).solve(time_limit=30.0)
    assert result.solved
    checked: list[tuple[object, object]] = []
    clear = press.clear

    def spy(a: object, b: object) -> bool:
        checked.append((a, b))
        return clear(a, b)  # type: ignore[arg-type]

    press.clear = spy  # type: ignore[method-assign]
    path, out = captured["in"], press(captured["in"])
    assert [w.state.q.tobytes() for w in out] == [w.state.q.tobytes() for w in captured["out"]]
    changed = [
        k for k in range(len(path) - 1) if out[k] is not path[k] or out[k + 1] is not path[k + 1]
    ]
    assert changed, "the plan holds contacts to press"
    assert len(changed) < len(path) - 1, "and steps the search made"
    assert {(id(a), id(b)) for a, b in checked} == {(id(out[k]), id(out[k + 1])) for k in changed}


def _wp(active: tuple[int, ...], pins: tuple[int, ...], move: str) -> Waypoint:
    anchors = tuple(Anchor(p, np.full(3, p, float), np.full(3, -p, float)) for p in pins)
    return Waypoint(State(np.zeros(3), active, anchors, ()), move)


def _fingertips(pair: int, among: tuple[int, ...]) -> tuple[int, ...]:
    """Pairs 0 and 1 are one rigid body's (an open gripper's fingertips), 2 another's."""
    return (pair,) + tuple(k for k in among if k != pair and {pair, k} <= {0, 1})


def test_a_make_short_of_its_rigid_partner_is_pressed_with_the_run_it_goes_on_into() -> None:
    """A make that closes one fingertip a waypoint before the other: that waypoint is
    pressed under the label of the run it goes on into (both held), so that the first
    fingertip's moved anchor does not lie off it there and get dropped for the push. A
    run that is no make's, whose next run adds a contact of another body, or holds
    another pin, keeps its own."""
    free, one, both = _wp((), (), "free"), _wp((1,), (1,), "make"), _wp((0, 1), (0, 1), "make")
    push = _wp((0, 1), (0, 1), "within")
    path = [free, one, both, push]
    runs = [(0, 1), (1, 2), (2, 4)]
    assert press_label(path, runs, 1, _fingertips) is both.state
    assert press_label(path, runs, 1, None) is one.state  # no rigid bodies known
    assert press_label(path, runs, 0, _fingertips) is free.state  # a free move is no make
    assert press_label(path, runs, 2, _fingertips) is both.state  # the last run: its own
    # a one-contact run the search reached by a slide, not a make: its own
    slid = [free, _wp((1,), (1,), "within"), both, push]
    assert press_label(slid, runs, 1, _fingertips) is slid[1].state
    # the next make closes another body's contact (a second finger made after the first)
    other_body = [free, one, _wp((1, 2), (1, 2), "make"), push]
    assert press_label(other_body, runs, 1, _fingertips) is one.state
    # the next run holds another pin of the same pair (a new leaf): its own
    other_pin = [free, one, _wp((0, 1), (0, 2), "make"), push]
    assert press_label(other_pin, runs, 1, _fingertips) is one.state
