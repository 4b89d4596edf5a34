"""The `strat` commands on many trials: `bench` runs seeds per task, `report` makes Table I
and its figures from the trials.
"""

from __future__ import annotations

import os
import statistics
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from stratcli.cli_shared import console, fail, require
from stratcli.errors import StratError
from stratcli.perturb import PERTURBED

_MUJOCO = PERTURBED["mujoco_contacts"][2]  # MuJoCo's own contact model, as --help states it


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
            help="replay it also with the support's friction (the table's, or a pivot's) "
            "at 0.5x and 2x, the contact friction at 0.5x, and MuJoCo's own contact model "
            f"(physics.contact_time_constant {_MUJOCO['contact_time_constant']:g}, "
            f"physics.noslip {str(_MUJOCO['noslip']).lower()}): a column each in "
            "the table printed at the end; `strat report` counts them under its table"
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

    require("--trials", trials, least=1)
    require("--workers", workers, least=0)
    require("--time-limit", time_limit, least=0, strict=True, unit=" s")
    require("--seed-base", seed_base, least=0)
    files = task_files or sorted(Path("tasks").glob("*.yaml"))
    if not files:
        fail(StratError("no task files given, and none (*.yaml) in tasks/"))
    named = []
    for f in files:
        try:
            named.append((load_scene(f).name, str(f)))
        except StratError as exc:
            fail(exc)
    try:
        check_backend(backend, address)
        check_bench(named, out)
    except StratError as exc:
        fail(exc)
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
            fail(exc)
            return
    from stratcli.bench import PERTURBED, perturbed_label, read_trials, summarize, trials_path

    t = Table(
        "task", "solved", "median time", "quickest", "90th pct", "slowest", "makes / breaks",
        "executes in physics", *(perturbed_label(n) for n in PERTURBED if perturb),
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
            *(_of(sm.get(f"executes_{n}")) for n in PERTURBED if perturb),
        )
    console.print(t)
    del results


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
    from stratcli.figures import write_figures
    from stratcli.report import (
        OURS_COLUMNS,
        build_table,
        cells,
        columns,
        machines,
        write_tables,
    )

    try:
        rows = build_table(results)
        tables = write_tables(rows, results)
        figures = write_figures(rows, results)
    except (StratError, OSError) as exc:
        fail(exc)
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


def _of(counted: object) -> str:
    """A (k, n) count as "k/n", or "-" for none."""
    if not isinstance(counted, tuple):
        return "-"
    return f"{counted[0]}/{counted[1]}"


def _makes_breaks(makes: object, breaks: object) -> str:
    """Median makes / breaks of the solved trials: "2 / 0", "5.5 / 4", or "-" for none."""
    if makes is None or breaks is None:
        return "-"

    def num(v: object) -> str:
        x = float(v)  # type: ignore[arg-type]
        return str(int(x)) if x.is_integer() else f"{x:g}"

    return f"{num(makes)} / {num(breaks)}"
