"""The `strat` commands on one task and its plan: `plan` it, `check` the plan, `simulate` it."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from stratcli.cli_shared import console, err, fail, require
from stratcli.errors import StratError

# a rejected projection's reason in words (the records keep the short keys; docs/planner.md)
_FAULT_WORDS = {
    "licq": "dependent constraint rows",
    "diverged": "did not converge",
    "nan": "not a number",
    "apart": "met a pair that must stay apart",
    "penetration": "sank into a body",
    "pin gap": "sticking points pulled apart",
}


def plan(
    task: Annotated[Path, typer.Argument(help="task YAML, e.g. tasks/planar_push.yaml")],
    seed: Annotated[int | None, typer.Option(help="random seed (default: the task's seed)")] = None,
    out: Annotated[
        Path | None, typer.Option(help="plan file (default results/<task>/plans/seed<N>.json)")
    ] = None,
    time_limit: Annotated[
        float | None, typer.Option(help="planning time limit [s] (default: the task's)")
    ] = None,
) -> None:
    """Plan a task and write the plan (JSON) with its compiled model (MJCF) next to it.

    Exits 0 when the goal is reached, 1 when a limit ran out (the plan to the closest
    node is still written, marked unsolved), 2 on bad input.
    """
    from stratcli.solve import plan_task

    require("--seed", seed, least=0)
    require("--time-limit", time_limit, least=0, strict=True, unit=" s")
    try:
        outcome = plan_task(task, seed=seed, out=out, time_limit=time_limit)
    except StratError as exc:
        fail(exc)
        return
    r, p = outcome.result, outcome.plan
    st = r.stats
    strata: list[str] = []
    for wp in p.waypoints:
        label = "{" + ", ".join(wp.active) + "}"
        if not strata or strata[-1] != label:
            strata.append(label)
    colour = "green" if r.solved else "yellow"
    console.print(
        f"[bold {colour}]{r.status.value}[/] {p.task_name} seed {p.seed}: {r.status.message}"
    )
    t = Table(show_header=False, box=None)
    t.add_row("planning time", f"{st.planning_time_s * 1e3:.0f} ms")
    t.add_row("makes / breaks", f"{st.makes} / {st.breaks}")
    t.add_row("nodes", str(st.nodes) + (f" (after {st.restarts} restarts)" if st.restarts else ""))
    t.add_row("path length", f"{st.path_length:.3f}")
    t.add_row("waypoints", str(len(p.waypoints)))
    kinds = ", ".join(f"{_FAULT_WORDS.get(k, k)} {v}" for k, v in st.faults.items())
    t.add_row(
        "rejected projections", f"{st.rejected_projections}" + (f" ({kinds})" if kinds else "")
    )
    walk = " -> ".join(strata)
    t.add_row(
        "strata visited", f"{st.strata_visited}: {walk if len(walk) < 400 else walk[:400] + ' ...'}"
    )
    if not r.solved:
        t.add_row("goal distance", f"{st.goal_distance:.3g} (1 = at tolerance)")
    if outcome.derived:
        scaled = ", ".join(f"{k} {v:.3g}" for k, v in outcome.derived.items())
        t.add_row("derived settings", f"{scaled} (from the scene's sizes: docs/task-format.md)")
    t.add_row("plan", str(outcome.path))
    console.print(t)
    raise typer.Exit(0 if r.solved else 1)


def check(
    plan_file: Annotated[
        Path, typer.Argument(metavar="PLAN", help="plan JSON written by `strat plan`")
    ],
) -> None:
    """Re-check a plan against its model file, independently of the planner.

    Verifies that the first waypoint is the task's start, every pair's gap at every
    waypoint and continuously between them (sub-steps bounded by the joints' lever arms),
    the active labels, that the object moves only under the minimum-contact rule and each
    held contact inside its cone about the 3-D normal (never pulling), joint limits,
    sticking points, the faces of keep_face contacts, the goal and the make/break counts.
    The verdict says "ok, solved" or "ok, unsolved (status)"; exits 1 on any violation.
    """
    from stratcli.check import check_plan

    try:
        report = check_plan(plan_file)
    except StratError as exc:
        fail(exc)
        return
    if report.ok:
        colour = "green" if report.solved else "yellow"
        console.print(
            f"[bold {colour}]{report.verdict}[/] {plan_file}: {report.checked_waypoints} "
            f"waypoints, {report.checked_substeps} sub-steps between them, {report.makes} "
            f"makes / {report.breaks} breaks, deepest penetration "
            f"{report.max_penetration:.2g} m"
        )
        return
    console.print(f"[bold red]{report.violation_count} violation(s)[/] in {plan_file}:")
    for v in report.violations:
        console.print(f"  - {escape(str(v))}", highlight=False)
    raise typer.Exit(1)


def simulate(
    plan_file: Annotated[
        Path, typer.Argument(metavar="PLAN", help="plan JSON written by `strat plan`")
    ],
    json_out: Annotated[
        bool, typer.Option("--json", help="print the result as one JSON object")
    ] = False,
    support_friction_scale: Annotated[
        float,
        typer.Option(
            help="multiply the support's friction by this: the table's under a planar "
            "object, the pivot's dry friction under one on a pivot"
        ),
    ] = 1.0,
    contact_friction_scale: Annotated[
        float, typer.Option(help="multiply the robot-object friction by this")
    ] = 1.0,
    storyboard: Annotated[
        Path | None,
        typer.Option(
            help="PNG of the plan's frames (above) and the replay's at the same waypoints "
            "(below), each saying how far physics has the object from the plan"
        ),
    ] = None,
    video: Annotated[
        Path | None,
        typer.Option(
            help="video of the plan (left) and the replay (right) played together; the "
            "suffix picks the format: .mp4 or .gif"
        ),
    ] = None,
    frames: Annotated[int, typer.Option(help="storyboard frames along the path")] = 6,
    duration: Annotated[float, typer.Option(help="time the path takes in the video [s]")] = 6.0,
) -> None:
    """Replay a plan under MuJoCo's contact dynamics and say where the object ends.

    The robot is driven along the plan's path, slowly where it touches the object; the
    object moves only as the contacts, its support's friction and its inertia make it:
    a planar object rests on a table plane under gravity, an object on a pivot keeps its
    joint with friction and damping (docs/physics.md). The physics comes from the task's
    `physics:` section. Prints the final position and angle error against the goal,
    whether they are within its tolerances, the largest deviation from the plan, and
    which of the plan's motions took the object off it (pushes by how many contacts, holds
    still while touching, moves without a touch). Exits 0 when the plan executes, 1 when
    it does not. --storyboard and --video draw the replay beside the plan (offscreen, as
    `strat render` does).
    """
    import json

    from stratcli.fileio import check_writable
    from stratcli.simulate import trace_file

    require("--support-friction-scale", support_friction_scale, least=0.0, strict=True)
    require("--contact-friction-scale", contact_friction_scale, least=0.0, strict=True)
    require("--frames", frames, least=1)
    require("--duration", duration, least=0, strict=True, unit=" s")
    drawn: list[str] = []
    try:
        for option, target in (("--storyboard", storyboard), ("--video", video)):
            if target is not None and target.is_dir():
                raise StratError(f"{option} {target} is a folder; name a file in it")
            if target is not None:
                check_writable(target, what=f"{option[2:]} file")
        with console.status("simulating...", spinner="dots"):
            traced = trace_file(
                plan_file,
                support_scale=support_friction_scale,
                contact_scale=contact_friction_scale,
            )
        replay = traced.replay
        if storyboard is not None or video is not None:
            from stratcli.render_replay import render_replay_storyboard, render_replay_video

            with console.status("drawing...", spinner="dots"):
                if storyboard is not None:
                    r = render_replay_storyboard(plan_file, traced, storyboard, frames=frames)
                    drawn.append(f"wrote {r.path} ({r.width}x{r.height} px, {r.frames} frames)")
                if video is not None:
                    r = render_replay_video(plan_file, traced, video, duration=duration)
                    drawn.append(f"wrote {r.path} ({r.width}x{r.height} px, {r.frames} frames)")
    except (StratError, OSError) as exc:
        fail(exc)
    if json_out:
        print(json.dumps(replay.to_dict()))
    else:
        verdict = "executes" if replay.executes else "does not execute"
        colour = "green" if replay.executes else "red"
        tol = "" if replay.pos_tol is None else f" (tol {replay.pos_tol * 1000:.3g} mm)"
        ang = "" if replay.angle_tol_deg is None else f" (tol {replay.angle_tol_deg:.3g} deg)"
        console.print(f"[bold {colour}]{verdict}[/] {plan_file} in physics:", highlight=False)
        table = Table(show_header=False, box=None, pad_edge=False)
        table.add_row("final position error", f"{replay.position_error * 1000:.3g} mm{tol}")
        table.add_row("final angle error", f"{replay.angle_error_deg:.3g} deg{ang}")
        table.add_row(
            "largest deviation",
            f"{replay.max_deviation * 1000:.3g} mm, {replay.max_angle_deviation_deg:.3g} deg "
            f"(waypoint {replay.worst_waypoint})",
        )
        if replay.unstable_at is not None:
            table.add_row(
                "unstable",
                f"from waypoint {replay.unstable_at}: the robot pressed into an object physics "
                "had left elsewhere; the replay stops there",
            )
        first = replay.first_off_waypoint
        table.add_row(
            "first off the plan",
            "never" if first is None else f"waypoint {first} (>1 cm or >5 deg)",
        )
        if replay.off_by_motion:
            kinds = sorted(replay.off_by_motion.items(), key=lambda kv: -abs(kv[1][2]))
            table.add_row(
                "off the plan by motion",
                "; ".join(
                    f"{kind} {da:+.3g} deg, {dp * 1000:+.3g} mm ({n} steps)"
                    for kind, (n, dp, da) in kinds
                ),
            )
        if replay.servoed:
            at = replay.robot_lag_first_off
            table.add_row(
                "robot tracking",
                f"up to {replay.max_robot_lag * 1000:.3g} mm from the path (waypoint "
                f"{replay.robot_lag_waypoint})"
                + ("" if at is None else f"; {at * 1000:.3g} mm at waypoint {first}"),
            )
        if replay.turn_growth is not None:
            table.add_row(
                "one-point pushes",
                f"can grow an error in the object's turn {math.exp(replay.turn_growth):.3g}"
                f" times (G = {replay.turn_growth:.2f}; a second contact pins the turn)",
            )
        ph = replay.physics
        table.add_row(
            "physics",
            f"{replay.support}; friction robot-object {ph['contact_friction']:.3g}, support "
            f"{ph['support_friction']:.3g}; contacts {float(ph['contact_time_constant']):.3g} s"
            + ("" if ph["noslip"] else ", no no-slip pass")
            + "; "
            + (f"{replay.servoed} robot joints servoed" if replay.servoed else "robot kinematic")
            + f"; {replay.duration:.3g} s simulated",
        )
        console.print(table)
    for line in drawn:
        (err if json_out else console).print(escape(line), highlight=False)
    if not replay.executes:
        raise typer.Exit(1)
