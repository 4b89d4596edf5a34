"""The results table: Table I of the paper from benchmark trials, as markdown, CSV and TeX.

Everything shown is read from `<results>/<task>/trials.jsonl` (see `stratcli.bench`); the
only numbers written here are the paper's published figures, each with its source, shown
beside ours for the paper's task names. The report's figures are drawn by
`stratcli.figures`, whose names are importable from here too.
"""

from __future__ import annotations

import csv
import io
import os
import statistics
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from stratcli.bench import PERTURBED, perturbed_label, read_trials, summarize
from stratcli.errors import StratError
from stratcli.figures import (
    STORYBOARD_FRAMES,
    STORYBOARD_PX,
    Figures,
    Walk,
    median_plan,
    plot_strata,
    plot_times,
    plot_walk,
    walk_of,
    write_figures,
)
from stratcli.fileio import atomic_write_text

__all__ = [
    "Published",
    "PAPER",
    "PAPER_SOURCE",
    "Row",
    "COLUMNS",
    "build_table",
    "made_by",
    "machines",
    "format_time",
    "format_count",
    "table_markdown",
    "table_csv",
    "table_tex",
    "write_tables",
    # stratcli.figures, where they are defined
    "median_plan",
    "Walk",
    "walk_of",
    "plot_walk",
    "plot_strata",
    "plot_times",
    "write_figures",
    "Figures",
    "STORYBOARD_FRAMES",
    "STORYBOARD_PX",
]

PAPER_SOURCE = (
    "Table I (tab:results) and the text of Sec. 'Preliminary Results' of the paper "
    "(shared/seed/000_86f2ef655d8c223f.txt): 48 trials per task on a single CPU core"
)


@dataclass(frozen=True)
class Published:
    """One task's figures as the paper publishes them.

    Attributes:
        label: The task's name in the paper.
        n: Dimension of the configuration space.
        pairs: |I|, the number of body pairs.
        solved: Trials that reached the goal.
        trials: Trials run.
        median_time_s: Median planning time [s].
        min_time_s: Quickest planning time [s]; None where the paper gives none.
        makes: Median contacts made.
        breaks: Median contacts broken.
        source: Where in the paper each figure is printed.
    """

    label: str
    n: int
    pairs: int
    solved: int
    trials: int
    median_time_s: float
    min_time_s: float | None
    makes: float
    breaks: float
    source: str


# The paper's published figures, keyed by our task names. Table I gives n, solved, time and
# make/break; the quickest block trial (77 ms) and |I| are in the text beside it.
PAPER: dict[str, Published] = {
    "tblock": Published(
        label="T-shaped block", n=10, pairs=22, solved=48, trials=48, median_time_s=0.760,
        min_time_s=0.077, makes=5, breaks=4,
        source="Table I row 'T-shaped block'; quickest 77 ms and |I| = 22 from the text",
    ),
    "cube": Published(
        label="Cube in hand", n=19, pairs=272, solved=48, trials=48, median_time_s=9.9,
        min_time_s=None, makes=52, breaks=52,
        source="Table I row 'Cube in hand'; |I| = 272 from the text (no quickest time given)",
    ),
}  # fmt: skip


@dataclass(frozen=True)
class Row:
    """One task of the results table, summarised from its trials.

    Attributes:
        task: The task's name (its results folder).
        n: Planned coordinates (nv minus locked dofs), from the trial records; None if no
            record carries it (e.g. every trial failed before loading its model).
        pairs: |I|, the number of body pairs, from the trial records.
        solved: Trials that reached the goal.
        trials: Trials recorded (failed ones included).
        median_time_s: Median planning time over every trial with a time [s]; unsolved
            trials count with the time they ran.
        min_time_s: Quickest planning time [s].
        max_time_s: Slowest planning time [s] (an unsolved trial at its limit).
        p90_time_s: 90th percentile of the planning time [s].
        mean_time_s: Mean planning time over every trial with a time [s].
        mean_solved_time_s: Mean planning time over solved trials [s].
        simulated: Solved plans replayed in physics (`strat simulate`).
        executes: Of those, the ones that executed (the object ended within the goal).
        perturbed: Per friction scaling of `strat bench --perturb` (its name, e.g.
            "support_0.5x"): the plans that executed under it, and those replayed so.
        median_makes: Median contacts made, over solved trials.
        median_breaks: Median contacts broken, over solved trials.
        machines: The distinct machines the trials ran on.
        trials_file: The trials file read.
        paper: The paper's figures for this task name, or None.
    """

    task: str
    n: int | None
    pairs: int | None
    solved: int
    trials: int
    median_time_s: float | None
    min_time_s: float | None
    median_makes: float | None
    median_breaks: float | None
    machines: tuple[str, ...]
    trials_file: Path
    paper: Published | None = None
    records: tuple[dict[str, object], ...] = field(default=(), repr=False, compare=False)
    max_time_s: float | None = None
    p90_time_s: float | None = None
    mean_time_s: float | None = None
    mean_solved_time_s: float | None = None
    simulated: int = 0
    executes: int = 0
    perturbed: tuple[tuple[str, int, int], ...] = ()

    @property
    def ratio(self) -> float | None:
        """Our median planning time over the paper's; None without both."""
        if self.paper is None or self.median_time_s is None:
            return None
        return self.median_time_s / self.paper.median_time_s


def _common_int(records: Iterable[dict[str, object]], key: str) -> int | None:
    values = [int(v) for r in records if isinstance(v := r.get(key), int)]
    return Counter(values).most_common(1)[0][0] if values else None


def _opt_float(v: object) -> float | None:
    return None if v is None else float(v)  # type: ignore[arg-type]


def build_table(results_dir: str | os.PathLike[str]) -> list[Row]:
    """One row per task folder of `results_dir` that holds trial records, sorted by name.

    Args:
        results_dir: The results root written by `strat bench --out`.

    Returns:
        The rows; a folder whose trials file holds no complete record is left out.

    Raises:
        StratError: `results_dir` is not a folder, or no task folder in it holds a trial.
    """
    root = Path(results_dir)
    if not root.is_dir():
        raise StratError(f"no results folder {root}; run `strat bench --out {root}` to make one")
    rows = []
    for tp in sorted(root.glob("*/trials.jsonl")):
        records = [r for r in read_trials(tp) if isinstance(r, dict)]
        if not records:
            continue
        sm = summarize(records)
        task = tp.parent.name
        rows.append(
            Row(
                task=task,
                n=_common_int(records, "n"),
                pairs=_common_int(records, "pairs"),
                solved=int(sm["solved"]),  # type: ignore[call-overload]
                trials=int(sm["trials"]),  # type: ignore[call-overload]
                median_time_s=_opt_float(sm["median_time_s"]),
                min_time_s=_opt_float(sm["min_time_s"]),
                median_makes=_opt_float(sm["median_makes"]),
                median_breaks=_opt_float(sm["median_breaks"]),
                machines=tuple(sorted({str(r["machine"]) for r in records if r.get("machine")})),
                trials_file=tp,
                paper=PAPER.get(task),
                records=tuple(records),
                max_time_s=_opt_float(sm["max_time_s"]),
                p90_time_s=_opt_float(sm["p90_time_s"]),
                mean_time_s=_opt_float(sm["mean_time_s"]),
                mean_solved_time_s=_opt_float(sm["mean_solved_time_s"]),
                simulated=int(sm["simulated"]),  # type: ignore[call-overload]
                executes=int(sm["executes"]),  # type: ignore[call-overload]
                perturbed=tuple(
                    (name, *sm[f"executes_{name}"])  # type: ignore[misc]
                    for name in PERTURBED
                    if f"executes_{name}" in sm
                ),
            )
        )
    if not rows:
        raise StratError(
            f"no trials in {root}: expected {root}/<task>/trials.jsonl; run "
            f"`strat bench --out {root}` first"
        )
    return rows


def made_by(results_dir: str | os.PathLike[str]) -> str:
    """The command that makes the report of `results_dir`."""
    return f"strat report --results {Path(results_dir)}"


def machines(rows: Sequence[Row]) -> list[str]:
    """The distinct machines of every row's trials, in order of first appearance."""
    seen: dict[str, None] = {}
    for r in rows:
        for m in r.machines:
            seen.setdefault(m, None)
    return list(seen)


# --- cells ----------------------------------------------------------------------------------


def format_time(t: float | None) -> str:
    """A planning time as the paper prints it: "760 ms", "9.9 s"; "-" for none."""
    if t is None:
        return "-"
    if t < 1.0:
        return f"{t * 1e3:.3g} ms"
    return f"{t:.3g} s"


def format_count(v: float | None) -> str:
    """A median count: "5", "5.5"; "-" for none."""
    if v is None:
        return "-"
    return str(int(v)) if float(v).is_integer() else f"{v:g}"


def _mb(makes: float | None, breaks: float | None) -> str:
    if makes is None or breaks is None:
        return "-"
    return f"{format_count(makes)} / {format_count(breaks)}"


def _int_cell(v: int | None) -> str:
    return "-" if v is None else str(v)


COLUMNS = (
    "task", "n", "|I|", "solved", "median time", "quickest", "90th pct", "slowest",
    "mean (solved)", "makes / breaks", "executes in physics",
    "paper solved", "paper median", "paper quickest", "paper makes / breaks",
    "median / paper",
)  # fmt: skip


def _cells(r: Row) -> list[str]:
    p = r.paper
    return [
        r.task,
        _int_cell(r.n),
        _int_cell(r.pairs),
        f"{r.solved}/{r.trials}",
        format_time(r.median_time_s),
        format_time(r.min_time_s),
        format_time(r.p90_time_s),
        format_time(r.max_time_s),
        format_time(r.mean_solved_time_s),
        _mb(r.median_makes, r.median_breaks),
        f"{r.executes}/{r.simulated}" if r.simulated else "-",
        "-" if p is None else f"{p.solved}/{p.trials}",
        "-" if p is None else format_time(p.median_time_s),
        "-" if p is None else format_time(p.min_time_s),
        "-" if p is None else _mb(p.makes, p.breaks),
        "-" if r.ratio is None else f"{r.ratio:.3g}x",
    ]


OURS_COLUMNS = 11  # COLUMNS[:11] are ours, the rest the paper's


def columns(rows: Sequence[Row]) -> tuple[str, ...]:
    """The columns to show: the paper's only when some row's task is one of the paper's."""
    return COLUMNS if any(r.paper is not None for r in rows) else COLUMNS[:OURS_COLUMNS]


def cells(rows: Sequence[Row]) -> list[list[str]]:
    """The formatted cells of each row, in `columns(rows)` order (shared by every writer)."""
    k = len(columns(rows))
    return [_cells(r)[:k] for r in rows]


def _rel(path: Path, root: Path) -> str:
    return path.relative_to(root).as_posix() if path.is_relative_to(root) else str(path)


def reference_of(row: Row) -> float | None:
    """Median reference workload time of a task's trials [s] (`reference_s`), or None
    where no record carries one (benches before it was recorded)."""
    refs = [float(v) for r in row.records if isinstance(v := r.get("reference_s"), float)]
    return statistics.median(refs) if refs else None


def evaluations_of(row: Row) -> float | None:
    """Median distance evaluations of a task's trials (`evaluations`), or None where no
    record carries them (benches before they were recorded)."""
    ev = [
        float(v)
        for r in row.records
        if isinstance(v := r.get("evaluations"), int) and not isinstance(v, bool)
    ]
    return statistics.median(ev) if ev else None


def _ratio(row: Row) -> str:
    """Median over trials of time_s / reference_s, as 'N x'."""
    q = [
        float(r["time_s"]) / float(r["reference_s"])  # type: ignore[arg-type]
        for r in row.records
        if isinstance(r.get("time_s"), float) and isinstance(r.get("reference_s"), float)
    ]
    return f"{statistics.median(q):.3g}x" if q else "-"


def off_by_motion(row: Row) -> list[tuple[str, float, float]]:
    """Where the replays that did not execute left their plans (`sim_off_by_motion`): per
    kind of step the plans took, the median over those replays of the change it made to
    the object's angle [deg] and distance [m] from the plan's pose (0 for a replay
    without that kind), the largest angle first; [] where no such replay records it."""
    failed = _failed_offs(row)
    out = []
    for kind in sorted({k for off in failed for k in off}):
        got = [off.get(kind, {}) for off in failed]
        out.append(
            (
                kind,
                statistics.median(float(g.get("angle_deg", 0.0)) for g in got),
                statistics.median(float(g.get("position", 0.0)) for g in got),
            )
        )
    return sorted(out, key=lambda k: -abs(k[1]))


def _failed_offs(row: Row) -> list[dict[str, dict[str, float]]]:
    """The `sim_off_by_motion` of each replay of the row that did not execute."""
    return [
        off
        for r in row.records
        if r.get("executes") is False and isinstance(off := r.get("sim_off_by_motion"), dict)
    ]


def _off_part(row: Row) -> str | None:
    kinds = off_by_motion(row)
    if not kinds:
        return None
    n = len(_failed_offs(row))
    return f"{row.task} ({n} replay{'' if n == 1 else 's'}) " + ", ".join(
        f"{kind} {angle:+.1f} deg {position * 1000:+.1f} mm" for kind, angle, position in kinds
    )


def _summary(head: str, parts: list[str]) -> list[str]:
    """One footnote, `head` and then the tasks' parts, where any task has one."""
    return [head + "; ".join(parts) + "."] if parts else []


def _footnotes(rows: Sequence[Row], results_dir: Path) -> list[str]:
    notes = [
        f"Made by `{made_by(results_dir)}` from "
        + ", ".join(_rel(r.trials_file, results_dir) for r in rows)
        + ".",
        "Time: planning wall time after model load; the median is over every trial with a "
        "time (an unsolved trial counts with the time it ran, a failed one without a time is "
        "left out); 90th pct, slowest: over the same trials; mean (solved): over solved "
        "trials alone; makes / breaks: medians over solved trials.",
        "Executes in physics: solved plans whose object, replayed by `strat simulate` under "
        "the task's physics (docs/physics.md: the robot tracking the path through its "
        "model's position servos, a planar object free on a table plane under gravity with "
        "Coulomb friction, an object on a pivot with the pivot's friction and damping), ends "
        "within the goal's tolerances, of those replayed.",
    ]
    notes += _summary(
        "Executes with the physics perturbed (`strat bench --perturb`: each solved plan "
        "replayed again with the support's friction (the table's under a planar object, "
        "the pivot's for an object on a pivot) at 0.5x and at 2x, with the contact "
        "friction at 0.5x, and with MuJoCo's own contact model, a "
        f"{PERTURBED['mujoco_contacts'][2]['contact_time_constant']:g} s time constant and "
        "no no-slip pass): ",
        [
            f"{r.task} " + ", ".join(f"{perturbed_label(n)} {k}/{m}" for n, k, m in r.perturbed)
            for r in rows
            if r.perturbed
        ],
    )
    notes += _summary(
        "Where the replays that do not execute leave their plans (`sim_off_by_motion`, "
        "docs/bench-format.md: per kind of step the plan took, the median over those "
        "replays of the change it made to the object's angle and distance from the plan's "
        "pose): ",
        [part for r in rows if (part := _off_part(r)) is not None],
    )
    notes += _summary(
        "Reference workload (`stratcli.reference`, timed in each trial's worker before it "
        "plans; the machine's speed drifts, so compare median time / reference across "
        "benches): ",
        [
            f"{r.task} {format_time(ref)}, time / reference {_ratio(r)}"
            for r in rows
            if (ref := reference_of(r)) is not None
        ],
    )
    notes += _summary(
        "Work: median distance evaluations per trial (`evaluations`, the search's "
        "`Geometry` evaluations not answered from its cache or its memo; a seed repeats "
        "them exactly wherever it runs, so they compare benches of one version without "
        "the machine's drift; records before b962fd8 count the memo's hits too): ",
        [f"{r.task} {w:.0f}" for r in rows if (w := evaluations_of(r)) is not None],
    )
    ms = machines(rows)
    if len(ms) == 1:
        notes.append(f"Machine: {ms[0]}.")
    else:
        for r in rows:
            notes.append(f"Machine of {r.task}: {'; '.join(r.machines) or 'not recorded'}.")
    papers = [r for r in rows if r.paper is not None]
    if papers:
        notes.append(f"Paper columns: {PAPER_SOURCE}.")
        for r in papers:
            assert r.paper is not None
            notes.append(f"{r.task} = paper's '{r.paper.label}': {r.paper.source}.")
    return notes


# --- writers --------------------------------------------------------------------------------


def _md_cell(s: str) -> str:
    return s.replace("|", "\\|")


def table_markdown(rows: Sequence[Row], results_dir: str | os.PathLike[str]) -> str:
    """The table as GitHub markdown, with the command, machine and sources below it."""
    cols = columns(rows)
    lines = [
        "| " + " | ".join(_md_cell(c) for c in cols) + " |",
        "|" + "|".join(":---" if i == 0 else "---:" for i in range(len(cols))) + "|",
    ]
    lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in cells(rows)]
    lines.append("")
    lines += [f"- {note}" for note in _footnotes(rows, Path(results_dir))]
    return "\n".join(lines) + "\n"


CSV_FIELDS = (
    "task", "n", "pairs", "solved", "trials", "median_time_s", "min_time_s", "p90_time_s",
    "max_time_s", "mean_time_s", "mean_solved_time_s", "median_makes", "median_breaks",
    "simulated", "executes", "paper_n", "paper_pairs", "paper_solved", "paper_trials",
    "paper_median_time_s", "paper_min_time_s", "paper_makes", "paper_breaks",
    "median_time_ratio", "machine", "made_by",
)  # fmt: skip


def table_csv(rows: Sequence[Row], results_dir: str | os.PathLike[str]) -> str:
    """The table as CSV in SI units (seconds), one header line; empty fields for none.

    The command and machine are columns so the file stays plain CSV.
    """

    def v(x: object) -> object:
        return "" if x is None else x

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_FIELDS)
    cmd = made_by(results_dir)
    for r in rows:
        p = r.paper
        ours = [r.n, r.pairs, r.solved, r.trials, r.median_time_s, r.min_time_s]
        ours += [r.p90_time_s, r.max_time_s, r.mean_time_s, r.mean_solved_time_s]
        ours += [r.median_makes, r.median_breaks, r.simulated, r.executes]
        paper: list[object] = [None] * 8
        if p is not None:
            paper = [p.n, p.pairs, p.solved, p.trials, p.median_time_s, p.min_time_s]
            paper += [p.makes, p.breaks]
        tail = [r.ratio, "; ".join(r.machines), cmd]
        w.writerow([r.task, *map(v, ours), *map(v, paper), *map(v, tail)])
    return buf.getvalue()


_TEX = {
    "\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
    "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
}  # fmt: skip


def _tex(s: str) -> str:
    return "".join(_TEX.get(ch, ch) for ch in s)


_TIME_COLUMNS = frozenset(i for i, c in enumerate(COLUMNS) if "median" in c or "quickest" in c)


def _tex_cell(i: int, s: str) -> str:
    """A cell in LaTeX; a time gets the paper's thin space ("760\\,ms")."""
    if i in _TIME_COLUMNS and " " in s and not s.endswith("x"):
        value, unit = s.rsplit(" ", 1)
        return rf"{_tex(value)}\,{unit}"
    return _tex(s)


def table_tex(rows: Sequence[Row], results_dir: str | os.PathLike[str]) -> str:
    """The table as a LaTeX `table` with a booktabs `tabular` (needs \\usepackage{booktabs})."""
    notes = _footnotes(rows, Path(results_dir))
    head = [
        "task", "$n$", r"$|\mathcal{I}|$", "solved", "median", "quickest", "90th pct",
        "slowest", "mean (solved)", "make/break", "executes",
        "solved", "median", "quickest", "make/break", "ratio",
    ][: len(columns(rows))]  # fmt: skip
    paper = len(head) > OURS_COLUMNS
    lines = [f"% {note}" for note in notes]
    lines += [
        r"\begin{table}[t]",
        r"\centering",
        r"\caption{Results per task"
        + (": ours, then the paper's where it reports the task. " if paper else ". ")
        + _tex(f"Machine: {'; '.join(machines(rows)) or 'not recorded'}.")
        + "}",
        r"\label{tab:stratcli-results}",
        r"\small",
        r"\begin{tabular}{@{}l" + "c" * (len(head) - 1) + "@{}}",
        r"\toprule",
    ]
    if paper:
        lines += [
            r" & \multicolumn{10}{c}{ours} & \multicolumn{4}{c}{paper} & \\",
            r"\cmidrule(lr){2-11} \cmidrule(lr){12-15}",
        ]
    lines += [
        " & ".join(head) + r" \\",
        r"\midrule",
    ]
    lines += [
        " & ".join(_tex_cell(i, c) for i, c in enumerate(row)) + r" \\" for row in cells(rows)
    ]
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(lines) + "\n"


def write_tables(rows: Sequence[Row], results_dir: str | os.PathLike[str]) -> list[Path]:
    """Write `table.md`, `table.csv` and `table.tex` into `results_dir`, each atomically.

    Returns:
        The files written.
    """
    root = Path(results_dir)
    out = []
    for name, text in (
        ("table.md", table_markdown(rows, root)),
        ("table.csv", table_csv(rows, root)),
        ("table.tex", table_tex(rows, root)),
    ):
        atomic_write_text(root / name, text)
        out.append(root / name)
    return out
