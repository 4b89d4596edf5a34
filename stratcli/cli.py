"""The `strat` command: thin typer commands that each call one library function."""

from __future__ import annotations

import os
import statistics
import sys
from pathlib import Path
from typing import Annotated, NoReturn

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from stratcli.errors import StratError

app = typer.Typer(
    help=(
        "Plan contact-rich manipulation as a walk over strata. A task YAML names a MuJoCo "
        "model, the passive (object) joints, the body pairs that may touch and a goal; "
        "`strat plan` returns a hybrid path that makes and breaks contacts by itself."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # help texts are plain text: "robot[/entry]" and "[s]" are not rich markup
    rich_markup_mode=None,
)
console = Console()
err = Console(stderr=True)


def _fail(exc: Exception) -> NoReturn:
    err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False)
    raise typer.Exit(2)


def _require(
    option: str, value: float | None, *, least: float, strict: bool = False, unit: str = ""
) -> None:
    """Refuse an option value below `least` (or equal to it, when `strict`) before any work.

    Click's own range check prints a usage block; this prints one `error:` line (exit 2).
    """
    if value is None or value > least or (value == least and not strict):
        return
    bound = f"greater than {least:g}{unit}" if strict else f"at least {least:g}{unit}"
    _fail(StratError(f"{option} must be {bound}, found {value:g}{unit}"))


@app.command()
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

    _require("--seed", seed, least=0)
    _require("--time-limit", time_limit, least=0, strict=True, unit=" s")
    try:
        outcome = plan_task(task, seed=seed, out=out, time_limit=time_limit)
    except StratError as exc:
        _fail(exc)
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
    t.add_row("plan", str(outcome.path))
    console.print(t)
    raise typer.Exit(0 if r.solved else 1)


@app.command()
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
        _fail(exc)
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


@app.command()
def simulate(
    plan_file: Annotated[
        Path, typer.Argument(metavar="PLAN", help="plan JSON written by `strat plan`")
    ],
    json_out: Annotated[
        bool, typer.Option("--json", help="print the result as one JSON object")
    ] = False,
    support_friction_scale: Annotated[
        float, typer.Option(help="multiply the table's friction under the object by this")
    ] = 1.0,
    contact_friction_scale: Annotated[
        float, typer.Option(help="multiply the robot-object friction by this")
    ] = 1.0,
) -> None:
    """Replay a plan under MuJoCo's contact dynamics and say where the object ends.

    The robot is driven along the plan's path, slowly where it touches the object; the
    object moves only as the contacts, its support's friction and its inertia make it:
    a planar object rests on a table plane under gravity, an object on a pivot keeps its
    joint with friction and damping (docs/physics.md). The physics comes from the task's
    `physics:` section. Prints the final position and angle error against the goal,
    whether they are within its tolerances, and the largest deviation from the plan.
    Exits 0 when the plan executes, 1 when it does not.
    """
    import json

    from stratcli.simulate import simulate_file

    _require("--support-friction-scale", support_friction_scale, least=0.0, strict=True)
    _require("--contact-friction-scale", contact_friction_scale, least=0.0, strict=True)
    try:
        with console.status("simulating...", spinner="dots"):
            replay = simulate_file(
                plan_file,
                support_scale=support_friction_scale,
                contact_scale=contact_friction_scale,
            )
    except StratError as exc:
        _fail(exc)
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
        ph = replay.physics
        table.add_row(
            "physics",
            f"{replay.support}; friction robot-object {ph['contact_friction']:.3g}, support "
            f"{ph['support_friction']:.3g}; {replay.duration:.3g} s simulated",
        )
        console.print(table)
    if not replay.executes:
        raise typer.Exit(1)


@app.command()
def tasks(
    folder: Annotated[Path, typer.Argument(help="folder of task YAML files")] = Path("tasks"),
) -> None:
    """List and validate every task in a folder (loads each model)."""
    from stratcli.scene import load_scene

    files = sorted(folder.glob("*.yaml")) + sorted(folder.glob("*.yml"))
    if not files:
        _fail(StratError(f"no task files (*.yaml) in {folder}"))
    t = Table("task", "n", "|I|", "passive", "goal", "status")
    bad = 0
    for f in files:
        try:
            sc = load_scene(f)
        except StratError as exc:
            bad += 1
            t.add_row(f.name, "", "", "", "", f"[red]{escape(str(exc))}[/]")
            continue
        n = sc.model.nv - len(sc.locked_dofs)
        goal = []
        if sc.goal.se2:
            goal.append("SE(2) pose")
        if sc.goal.ball:
            goal.append("orientation")
        if sc.goal.joints:
            goal.append("joints")
        if sc.goal.active:
            goal.append("contacts " + ", ".join(sc.pairs[i].name for i in sc.goal.active))
        t.add_row(
            f.name,
            str(n),
            str(len(sc.pairs)),
            ", ".join(sc.passive_joints) or "-",
            "; ".join(goal),
            "[green]ok[/]",
        )
    console.print(t)
    raise typer.Exit(1 if bad else 0)


@app.command()
def inspect(
    model: Annotated[
        str,
        typer.Argument(
            help="an MJCF path, or a Menagerie robot[/entry] e.g. franka_emika_panda/panda"
        ),
    ],
) -> None:
    """List the bodies, joints and geoms of a model, to help write a task's pairs."""
    from stratcli.scene import inspect_model

    try:
        info = inspect_model(model)
    except StratError as exc:
        _fail(exc)
        return
    console.print(f"[bold]{escape(str(info.source))}[/]: nq={info.nq} nv={info.nv}")
    jt = Table("joint", "type", "range", title="joints")
    for j in info.joints:
        jt.add_row(
            j.name, j.type, "-" if j.range is None else f"[{j.range[0]:.4g}, {j.range[1]:.4g}]"
        )
    console.print(jt)
    bt = Table("body", "parent", "collision geoms", title="bodies")
    for b in info.bodies:
        geoms = [g.name or f"({g.type})" for g in info.geoms if g.body == b.name and g.collision]
        bt.add_row(b.name, b.parent, ", ".join(geoms))
    console.print(bt)
    if info.keyframes:
        console.print("keyframes: " + ", ".join(info.keyframes))


@app.command()
def bench(
    task_files: Annotated[
        list[Path] | None,
        typer.Argument(metavar="[TASKS]...", help="task YAMLs (default: tasks/*.yaml)"),
    ] = None,
    trials: Annotated[int, typer.Option(help="seeds per task")] = 48,
    workers: Annotated[
        int, typer.Option(help="worker processes (default: cores; see --backend)")
    ] = 0,
    time_limit: Annotated[float | None, typer.Option(help="per-trial limit [s]")] = None,
    seed_base: Annotated[int, typer.Option(help="first seed")] = 0,
    out: Annotated[Path, typer.Option(help="results folder")] = Path("results"),
    resume: Annotated[
        bool, typer.Option(help="run only the seeds missing from trials.jsonl")
    ] = False,
    backend: Annotated[
        str,
        typer.Option(
            help="where trials run: local (a process pool on this machine) or ray (Ray "
            "tasks, one CPU each; needs pip install 'stratcli[ray]')"
        ),
    ] = "local",
    address: Annotated[
        str | None,
        typer.Option(
            help="the Ray cluster for --backend ray, e.g. auto or ray://head:10001 (default: "
            "RAY_ADDRESS, else a local Ray instance started for the run)"
        ),
    ] = None,
    simulate: Annotated[
        bool,
        typer.Option(
            help="replay every solved plan under MuJoCo dynamics (strat simulate) and "
            "record whether it executes"
        ),
    ] = True,
    perturb: Annotated[
        bool,
        typer.Option(
            help="replay it also with the table's friction at 0.5x and 2x and the contact "
            "friction at 0.5x"
        ),
    ] = False,
) -> None:
    """Run many seeds per task, one worker process per trial capped to one thread.

    Each trial is timed as planning wall time after model load and appended at once to
    <out>/<task>/trials.jsonl; plans go to <out>/<task>/plans/. Each solved plan is then
    replayed in physics (after the timing; --no-simulate skips it). With --backend ray the
    same trials run as Ray tasks (--workers then caps how many run at once; by default
    Ray runs one per CPU of the cluster); task files and --out must be at the same paths
    on every node.
    """
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    from stratcli.bench import check_backend, check_bench, run_bench
    from stratcli.scene import load_scene

    _require("--trials", trials, least=1)
    _require("--workers", workers, least=0)
    _require("--time-limit", time_limit, least=0, strict=True, unit=" s")
    _require("--seed-base", seed_base, least=0)
    files = task_files or sorted(Path("tasks").glob("*.yaml"))
    if not files:
        _fail(StratError("no task files given, and none (*.yaml) in tasks/"))
    named = []
    for f in files:
        try:
            named.append((load_scene(f).name, str(f)))
        except StratError as exc:
            _fail(exc)
    try:
        check_backend(backend, address)
        check_bench(named, out)
    except StratError as exc:
        _fail(exc)
    # Ray schedules by its cluster's CPUs; the local pool needs a size
    n_workers = workers if backend == "ray" else workers or os.cpu_count() or 1
    times: dict[str, list[float]] = {n: [] for n, _ in named}
    solved: dict[str, int] = dict.fromkeys(times, 0)
    finished: dict[str, int] = dict.fromkeys(times, 0)
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeRemainingColumn(),
        console=console,
    ) as progress:
        bars = {n: progress.add_task(n, total=trials, info="") for n, _ in named}

        def on_result(name: str, rec: dict[str, object]) -> None:
            finished[name] += 1
            if rec.get("solved"):
                solved[name] += 1
            t = rec.get("time_s")
            if isinstance(t, int | float):
                times[name].append(float(t))
            med = statistics.median(times[name]) if times[name] else float("nan")
            progress.update(
                bars[name],
                advance=1,
                info=f"solved {solved[name]}/{finished[name]}  median {med * 1e3:.0f} ms",
            )

        try:
            results = run_bench(
                named,
                trials=trials,
                workers=n_workers,
                out_dir=out,
                seed_base=seed_base,
                time_limit=time_limit,
                resume=resume,
                on_result=on_result,
                backend=backend,
                address=address,
                simulate=simulate,
                perturb=perturb,
            )
        except (StratError, OSError) as exc:
            progress.stop()
            _fail(exc)
            return
    from stratcli.bench import read_trials, summarize, trials_path

    t = Table(
        "task", "solved", "median time", "quickest", "90th pct", "slowest", "makes / breaks",
        "executes in physics",
    )  # fmt: skip

    def ms(v: object) -> str:
        return "-" if v is None else f"{float(v) * 1e3:.0f} ms"  # type: ignore[arg-type]

    for name, _ in named:
        sm = summarize(read_trials(trials_path(out, name)))
        t.add_row(
            name,
            f"{sm['solved']}/{sm['trials']}",
            ms(sm["median_time_s"]),
            ms(sm["min_time_s"]),
            ms(sm["p90_time_s"]),
            ms(sm["max_time_s"]),
            _makes_breaks(sm["median_makes"], sm["median_breaks"]),
            f"{sm['executes']}/{sm['simulated']}" if sm["simulated"] else "-",
        )
    console.print(t)
    del results


@app.command()
def report(
    results: Annotated[
        Path, typer.Option(help="results folder of `strat bench` (<DIR>/<task>/trials.jsonl)")
    ] = Path("results"),
) -> None:
    """Summarise benchmark trials as the paper's Table I, with its walk and time figures.

    Writes <DIR>/table.md, table.csv and table.tex, and <DIR>/figures/walk_<task> (the
    median plan drawn as a walk over strata) and times_<task> (planning-time ECDF) as PNG
    and SVG, and storyboard_<task>.png (the median plan rendered offscreen, frame by
    frame; left out, with the reason, where no OpenGL backend works or the plan's model
    cannot be loaded). The paper's published figures are shown beside tasks named tblock
    and cube.
    """
    from stratcli.report import (
        OURS_COLUMNS,
        build_table,
        cells,
        columns,
        machines,
        write_figures,
        write_tables,
    )

    try:
        rows = build_table(results)
        tables = write_tables(rows, results)
        figures = write_figures(rows, results)
    except (StratError, OSError) as exc:
        _fail(exc)
        return
    # ours, then the paper's beside the task name: one table of 16 columns is unreadable
    # in a terminal of 80
    cols, body = columns(rows), cells(rows)
    ours = Table(*cols[:OURS_COLUMNS])
    for row in body:
        ours.add_row(*(escape(c) for c in row[:OURS_COLUMNS]))
    console.print(ours)
    if len(cols) > OURS_COLUMNS:
        paper = Table(cols[0], *cols[OURS_COLUMNS:], title="the paper's Table I beside ours")
        for row in body:
            paper.add_row(escape(row[0]), *(escape(c) for c in row[OURS_COLUMNS:]))
        console.print(paper)
    ms = machines(rows)
    if len(ms) == 1:
        console.print(f"machine: {escape(ms[0])}", highlight=False)
    else:
        for r in rows:
            console.print(
                f"machine of {escape(r.task)}: {escape('; '.join(r.machines) or '-')}",
                highlight=False,
            )
    for note in figures.skipped:
        console.print(f"[yellow]no figure[/] {escape(note)}", highlight=False)
    console.print("wrote " + ", ".join(str(p) for p in tables + figures.written))


@app.command()
def walk(
    plan_file: Annotated[
        Path, typer.Argument(metavar="PLAN", help="plan JSON written by `strat plan`")
    ],
    out: Annotated[
        Path | None, typer.Option(help="PNG to write (default <plan stem>_walk.png beside it)")
    ] = None,
) -> None:
    """Draw a plan as a walk over strata: |A| against path length, makes and breaks marked."""
    from stratcli.fileio import check_writable
    from stratcli.report import plot_walk

    name = f"{plan_file.stem}_walk.png"
    target = out if out is not None else plan_file.with_name(name)
    if target.is_dir():
        _fail(StratError(f"--out {target} is a folder; name a PNG file, e.g. {target / name}"))
    try:
        check_writable(target, what="figure file")
        written = plot_walk(plan_file, target)
    except (StratError, OSError) as exc:
        _fail(exc)
        return
    console.print("wrote " + ", ".join(str(p) for p in written))


@app.command()
def render(
    plan_file: Annotated[
        Path, typer.Argument(metavar="PLAN", help="plan JSON written by `strat plan`")
    ],
    storyboard: Annotated[
        Path | None,
        typer.Option(
            help="PNG of --frames frames along the path, side by side (default "
            "<plan stem>_storyboard.png beside the plan, unless --video is given)"
        ),
    ] = None,
    video: Annotated[
        Path | None,
        typer.Option(help="video of the whole path; the suffix picks the format: .mp4 or .gif"),
    ] = None,
    frames: Annotated[
        int, typer.Option(help="storyboard frames, at waypoints evenly spaced along the path")
    ] = 6,
    fps: Annotated[float, typer.Option(help="video frames per second")] = 30.0,
    duration: Annotated[float, typer.Option(help="time the path takes in the video [s]")] = 6.0,
    width: Annotated[int, typer.Option(help="width of one frame [px]")] = 480,
    height: Annotated[int, typer.Option(help="height of one frame [px]")] = 360,
    azimuth: Annotated[
        float, typer.Option(help="camera heading about the world z axis [deg]; 90 looks along +y")
    ] = 90.0,
    elevation: Annotated[
        float, typer.Option(help="camera angle above the horizon [deg]; -90 looks straight down")
    ] = -55.0,
    distance: Annotated[
        float | None,
        typer.Option(
            help="camera distance from the scene centre [m] (default: the nearest that keeps "
            "every moving body in view)"
        ),
    ] = None,
) -> None:
    """Draw a plan offscreen with MuJoCo's renderer: a storyboard PNG and/or a video.

    The storyboard is the paper's Figure 1: frames along the path, each labelled with its
    waypoint, |A| and the move that reached it. The video plays the whole path at constant
    speed. Works headless (MUJOCO_GL=egl, else osmesa); exits 2 with what to install when
    no OpenGL backend works, or when the plan's model cannot be loaded.
    """
    from stratcli.fileio import check_writable
    from stratcli.render import Camera, render_storyboard, render_video

    _require("--frames", frames, least=1)
    _require("--fps", fps, least=0, strict=True)
    _require("--duration", duration, least=0, strict=True, unit=" s")
    _require("--width", width, least=16)
    _require("--height", height, least=16)
    _require("--distance", distance, least=0, strict=True, unit=" m")
    if storyboard is None and video is None:
        storyboard = plan_file.with_name(f"{plan_file.stem}_storyboard.png")
    camera = Camera(azimuth=azimuth, elevation=elevation, distance=distance)
    for option, target, example in (
        ("--storyboard", storyboard, f"{plan_file.stem}_storyboard.png"),
        ("--video", video, f"{plan_file.stem}.mp4"),
    ):
        if target is not None and target.is_dir():
            _fail(StratError(f"{option} {target} is a folder; name a file: {target / example}"))
    try:
        done = []
        for target, what in ((storyboard, "storyboard"), (video, "video")):
            if target is not None:
                check_writable(target, what=f"{what} file")
        if storyboard is not None:
            done.append(
                render_storyboard(
                    plan_file,
                    storyboard,
                    frames=frames,
                    width=width,
                    height=height,
                    camera=camera,
                )
            )
        if video is not None:
            done.append(
                render_video(
                    plan_file,
                    video,
                    fps=fps,
                    duration=duration,
                    width=width,
                    height=height,
                    camera=camera,
                )
            )
    except (StratError, OSError) as exc:
        _fail(exc)
        return
    for r in done:
        what = (
            f"{r.frames} frames at waypoints {', '.join(map(str, r.waypoints))}"
            if r.path.suffix.lower() == ".png"
            else f"{r.frames} frames at {fps:g} fps"
        )
        console.print(
            f"wrote {escape(str(r.path))} ({r.width}x{r.height} px, {what}; {r.backend})",
            highlight=False,
        )


@app.command()
def view(
    plan_file: Annotated[
        Path, typer.Argument(metavar="PLAN", help="plan JSON written by `strat plan`")
    ],
    duration: Annotated[float, typer.Option(help="time one playthrough takes [s]")] = 6.0,
    loop: Annotated[
        bool, typer.Option(help="play again after the end, until the window is closed")
    ] = True,
) -> None:
    """Replay a plan in MuJoCo's interactive viewer (needs a display).

    The path plays at constant speed; drag to turn the camera, close the window to stop.
    Without a display this exits 2: use `strat render` to draw the plan headless.
    """
    from stratcli.render import view_plan

    _require("--duration", duration, least=0, strict=True, unit=" s")
    try:
        view_plan(plan_file, duration=duration, loop=loop)
    except StratError as exc:
        _fail(exc)


# a rejected projection's reason in words (the records keep the short keys; docs/planner.md)
_FAULT_WORDS = {
    "licq": "dependent constraint rows",
    "diverged": "did not converge",
    "nan": "not a number",
    "apart": "met a pair that must stay apart",
    "penetration": "sank into a body",
    "pin gap": "sticking points pulled apart",
}


def _makes_breaks(makes: object, breaks: object) -> str:
    """Median makes / breaks of the solved trials: "2 / 0", "5.5 / 4", or "-" for none."""
    if makes is None or breaks is None:
        return "-"

    def num(v: object) -> str:
        x = float(v)  # type: ignore[arg-type]
        return str(int(x)) if x.is_integer() else f"{x:g}"

    return f"{num(makes)} / {num(breaks)}"


def main() -> None:
    """Entry point that never shows a traceback for a user error."""
    try:
        app()
    except StratError as exc:  # pragma: no cover - commands catch their own
        err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False)
        sys.exit(2)
    except OSError as exc:  # pragma: no cover - a last resort: a file that cannot be written
        err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False)
        sys.exit(2)


if __name__ == "__main__":
    main()
