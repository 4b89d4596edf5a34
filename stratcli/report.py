"""The results report: Table I of the paper from benchmark trials, and the walk-over-strata plot.

Everything shown is read from `<results>/<task>/trials.jsonl` (see `stratcli.bench`) and
from the plan files those records name; the only numbers written here are the paper's
published figures, each with its source, shown beside ours for the paper's task names.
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

from stratcli.bench import read_trials, summarize
from stratcli.errors import StratError
from stratcli.fileio import atomic_write_bytes, atomic_write_text
from stratcli.plan import Plan, load_plan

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
    "median_plan",
    "Walk",
    "walk_of",
    "plot_walk",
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
        "the task's physics (docs/physics.md: the robot driven along the path, a planar object "
        "free on a table plane under gravity with Coulomb friction, an object on a pivot with "
        "the pivot's friction and damping), ends within the goal's tolerances, of those "
        "replayed.",
    ]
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
        "`Geometry` evaluations not answered from its cache; a seed repeats them exactly "
        "wherever it runs, so they compare benches without the machine's drift): ",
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


# --- the walk over strata -------------------------------------------------------------------


@dataclass(frozen=True)
class Walk:
    """A plan drawn as a walk over strata.

    Attributes:
        length: Cumulative Euclidean length of the qpos steps between waypoints, one per
            waypoint (0 at the start) [mixed units: m and rad, quaternion components].
            Locked joints never move, so only the planned coordinates contribute.
        active: |A| at each waypoint.
        made: Contacts made on arriving at each waypoint (|A_k minus A_k-1|).
        broken: Contacts broken on arriving at each waypoint (|A_k-1 minus A_k|).
    """

    length: list[float]
    active: list[int]
    made: list[int]
    broken: list[int]

    @property
    def makes(self) -> int:
        return sum(self.made)

    @property
    def breaks(self) -> int:
        return sum(self.broken)


def walk_of(plan: Plan) -> Walk:
    """The walk over strata of a plan: |A| and the make/break events against path length."""
    length, active, made, broken = [], [], [], []
    total = 0.0
    prev_q: list[float] | None = None
    prev_a: set[str] = set()
    for k, wp in enumerate(plan.waypoints):
        a = set(wp.active)
        if prev_q is not None:
            total += sum((x - y) ** 2 for x, y in zip(wp.qpos, prev_q, strict=False)) ** 0.5
        length.append(total)
        active.append(len(a))
        made.append(len(a - prev_a) if k else 0)
        broken.append(len(prev_a - a) if k else 0)
        prev_q, prev_a = wp.qpos, a
    return Walk(length=length, active=active, made=made, broken=broken)


def _pyplot():  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg")  # files only: never open a window, work without a display
    import matplotlib.pyplot as plt

    return plt


def _save(fig: object, out_png: Path, svg: bool) -> list[Path]:
    """Save a figure as PNG (and SVG beside it) through atomic writes; closes the figure."""
    plt = _pyplot()
    written = []
    try:
        formats = [("png", out_png)] + ([("svg", out_png.with_suffix(".svg"))] if svg else [])
        for fmt, path in formats:
            buf = io.BytesIO()
            fig.savefig(buf, format=fmt, dpi=150, bbox_inches="tight")  # type: ignore[attr-defined]
            atomic_write_bytes(path, buf.getvalue())
            written.append(path)
    finally:
        plt.close(fig)
    return written


def plot_walk(
    plan_path: str | os.PathLike[str], out_png: str | os.PathLike[str], *, svg: bool = False
) -> list[Path]:
    """Draw a plan as the paper's Figure 3 does: |A| against path length, with its events.

    Filled upward triangles mark waypoints where a contact is made, open downward ones
    where one is broken.

    Args:
        plan_path: A plan file written by `strat plan` or `strat bench`.
        out_png: The PNG to write (its folder is created).
        svg: Also write an SVG beside the PNG.

    Returns:
        The files written.

    Raises:
        PlanError: The plan cannot be read (see `stratcli.plan.load_plan`).
    """
    plan = load_plan(plan_path)
    w = walk_of(plan)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 2.6))
    ax.step(w.length, w.active, where="post", color="0.25", lw=1.2)
    mk = [k for k, m in enumerate(w.made) if m]
    br = [k for k, b in enumerate(w.broken) if b]
    ax.scatter(
        [w.length[k] for k in mk], [w.active[k] for k in mk], marker="^", s=36,
        color="C0", zorder=3, label=f"make ({w.makes})",
    )  # fmt: skip
    ax.scatter(
        [w.length[k] for k in br], [w.active[k] for k in br], marker="v", s=36,
        facecolors="none", edgecolors="C3", zorder=3, label=f"break ({w.breaks})",
    )  # fmt: skip
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylim(-0.3, max(w.active, default=0) + 0.6)
    ax.set_xlabel("path length: cumulative ‖Δqpos‖ between waypoints")
    ax.set_ylabel("|A| (active pairs)")
    ax.set_title(
        f"{plan.task_name}, seed {plan.seed} ({plan.status}): {len(plan.waypoints)} "
        f"waypoints, {w.makes} makes / {w.breaks} breaks",
        fontsize=9,
    )
    ax.legend(loc="best", fontsize=8, frameon=False)
    ax.grid(True, alpha=0.3)
    return _save(fig, Path(out_png), svg)


def plot_strata(
    plan_path: str | os.PathLike[str],
    out_png: str | os.PathLike[str],
    *,
    svg: bool = False,
    grid: int = 161,
) -> list[Path]:
    """Draw the stratification of a two-coordinate task and a plan across it, as the
    paper's Figure 2: the free stratum (white), the bodies (grey), each pair's contact
    stratum phi_i = 0 (a line each), where two of them meet (a point), and the plan's path
    coloured by |A| with its makes and breaks.

    The gaps are evaluated on a grid over the two coordinates' joint ranges, with the
    task the plan names (so its file must be where the plan says).

    Raises:
        PlanError: The plan cannot be read.
        StratError: The task does not have exactly two planned coordinates (robot only),
            or they have no finite range.
    """
    import numpy as np

    from stratcli.scene import load_scene
    from stratcli.space import StratifiedSpace

    path = Path(plan_path)
    plan = load_plan(path)
    space = StratifiedSpace(load_scene((path.parent / plan.task).resolve()))
    if space.n != 2 or len(space.object_cols):
        raise StratError(
            f"The strata picture is drawn for a task with two robot coordinates; "
            f"{plan.task_name} has n = {space.n}."
        )
    qa = [int(space._q_of_dof[c]) for c in space.all_cols]
    lo, hi = space.lower[qa], space.upper[qa]
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise StratError(f"{plan.task_name}: its two coordinates need finite joint ranges.")
    xs, ys = np.linspace(lo[0], hi[0], grid), np.linspace(lo[1], hi[1], grid)
    phi = np.zeros((len(space.pairs), grid, grid))
    q = space.start_q.copy()
    for j, y in enumerate(ys):
        for i, x in enumerate(xs):
            q[qa[0]], q[qa[1]] = x, y
            phi[:, j, i] = space.gaps(q)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.0, 5.0))
    inside = np.min(np.where(space.proj.contact[:, None, None], phi, np.inf), axis=0) < 0
    ax.contourf(xs, ys, inside.astype(float), levels=[0.5, 1.5], colors=["0.8"])
    names = [p.name for p in space.pairs]
    for k, name in enumerate(names):
        ax.contour(xs, ys, phi[k], levels=[0.0], colors=[f"C{k % 10}"], linewidths=1.5)
        ax.plot([], [], color=f"C{k % 10}", label=f"S{{{name}}} (phi = 0)")
    outside = np.min(phi, axis=0) > -0.01  # meeting points on the free side only
    both = (np.abs(phi[:, None]) < 0.01) & (np.abs(phi[None, :]) < 0.01) & outside
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            jj, ii = np.nonzero(both[a, b])
            if len(ii):
                ax.scatter(xs[ii], ys[jj], s=40, color="k", zorder=4)
    ax.scatter([], [], s=40, color="k", label="two contacts at once (a point)")
    w = walk_of(plan)
    pts = np.array([[wp.qpos[qa[0]], wp.qpos[qa[1]]] for wp in plan.waypoints])
    for k in range(len(pts) - 1):
        ax.plot(pts[k : k + 2, 0], pts[k : k + 2, 1], color=f"C{min(w.active[k + 1], 9) + 3}")
    for a in sorted(set(w.active)):
        ax.plot([], [], color=f"C{min(a, 9) + 3}", label=f"path with |A| = {a}")
    mk = [k for k, m in enumerate(w.made) if m]
    br = [k for k, b in enumerate(w.broken) if b]
    ax.scatter(pts[mk, 0], pts[mk, 1], marker="^", s=40, color="C0", zorder=5, label="make")
    ax.scatter(
        pts[br, 0], pts[br, 1], marker="v", s=40, facecolors="none", edgecolors="C3",
        zorder=5, label="break",
    )  # fmt: skip
    ax.plot(*pts[0], "o", color="k", ms=5)
    m = space.model
    labels = [m.joint(int(m.dof_jntid[c])).name for c in space.all_cols]
    ax.set_xlabel(f"{labels[0]} [m or rad]")
    ax.set_ylabel(f"{labels[1]} [m or rad]")
    ax.set_aspect("equal")
    ax.set_title(f"{plan.task_name}, seed {plan.seed}: strata and the plan's path", fontsize=9)
    ax.legend(loc="upper left", fontsize=7, frameon=True)
    return _save(fig, Path(out_png), svg)


def median_plan(row: Row, results_dir: str | os.PathLike[str]) -> Path | None:
    """The plan of the solved trial whose time is the (lower) median of the solved times.

    The lower median is an actual trial, so an even count still names one plan. Returns
    None when no solved trial names a plan.
    """
    solved = [
        r for r in row.records
        if r.get("solved") and r.get("time_s") is not None and r.get("plan")
    ]  # fmt: skip
    if not solved:
        return None
    t = statistics.median_low([float(r["time_s"]) for r in solved])  # type: ignore[arg-type]
    rec = next(r for r in solved if float(r["time_s"]) == t)  # type: ignore[arg-type]
    return Path(results_dir) / str(rec["plan"])


def plot_times(row: Row, out_png: str | os.PathLike[str], *, svg: bool = False) -> list[Path]:
    """The empirical CDF of a task's planning times (log time axis); unsolved trials marked.

    Returns:
        The files written; empty when no trial has a time.
    """
    timed = sorted(
        (float(r["time_s"]), bool(r.get("solved")))  # type: ignore[arg-type]
        for r in row.records
        if r.get("time_s") is not None
    )
    if not timed:
        return []
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(4.8, 3.2))
    m = len(timed)
    xs = [t for t, _ in timed]
    ys = [(i + 1) / m for i in range(m)]
    ax.step(
        [xs[0], *xs],
        [0.0, *ys],
        where="post",
        color="C0",
        lw=1.4,
        label=f"{row.task} ({m} timed trials)",
    )
    un = [i for i, (_, ok) in enumerate(timed) if not ok]
    if un:
        ax.scatter(
            [xs[i] for i in un], [ys[i] for i in un], marker="x", color="C3", zorder=3,
            label=f"unsolved ({len(un)})",
        )  # fmt: skip
    if row.median_time_s is not None:
        ax.axvline(row.median_time_s, color="0.4", ls=":", lw=1, label="median (ours)")
    if row.paper is not None:
        ax.axvline(row.paper.median_time_s, color="C2", ls="--", lw=1, label="median (paper)")
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    ax.set_xscale("log")
    # plain numbers at 1-2-5 steps and no minor labels: matplotlib's own log labels
    # ("3x10^0 4x10^0") overlap
    ax.xaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("planning time [s]")
    ax.set_ylabel("fraction of timed trials")
    ax.set_title(f"{row.task}: {row.solved}/{row.trials} solved", fontsize=9)
    ax.legend(loc="lower right", fontsize=8, frameon=False)
    ax.grid(True, which="both", alpha=0.3)
    return _save(fig, Path(out_png), svg)


@dataclass(frozen=True)
class Figures:
    """What `write_figures` wrote, and why a figure was left out."""

    written: list[Path]
    skipped: list[str]


STORYBOARD_FRAMES = 6  # frames of `storyboard_<task>.png`
STORYBOARD_PX = (400, 300)  # width and height of each of its frames [px]


def write_figures(
    rows: Sequence[Row], results_dir: str | os.PathLike[str], *, storyboards: bool = True
) -> Figures:
    """Write `walk_<task>` (of the median plan) and `times_<task>` as PNG and SVG, and
    `storyboard_<task>.png`, the median plan rendered frame by frame (see
    `stratcli.render.render_storyboard`).

    A task with no solved trial, or whose median plan cannot be read, gets no walk figure
    and no storyboard; nor does any task where no OpenGL backend renders, or where the
    plan's model cannot be loaded (a Franka plan needs the mesh files written beside it).
    The reason is returned rather than raised, so one bad plan does not stop the report.

    Args:
        rows: The table's rows.
        results_dir: The results root; figures go to its `figures/` folder.
        storyboards: Render the storyboards (the slowest figures, and the only ones that
            need OpenGL).
    """
    root = Path(results_dir)
    fig_dir = root / "figures"
    written: list[Path] = []
    skipped: list[str] = []
    for r in rows:
        plan = median_plan(r, root)
        if plan is None:
            skipped.append(f"walk_{r.task}: no solved trial names a plan")
            if storyboards:
                skipped.append(f"storyboard_{r.task}: no solved trial names a plan")
        else:
            try:
                written += plot_walk(plan, fig_dir / f"walk_{r.task}.png", svg=True)
            except StratError as exc:
                skipped.append(f"walk_{r.task}: {exc}")
            if r.n == 2:
                try:
                    written += plot_strata(plan, fig_dir / f"strata_{r.task}.png", svg=True)
                except StratError as exc:
                    skipped.append(f"strata_{r.task}: {exc}")
            if storyboards:
                from stratcli.render import render_storyboard

                try:
                    out = fig_dir / f"storyboard_{r.task}.png"
                    width, height = STORYBOARD_PX
                    done = render_storyboard(
                        plan, out, frames=STORYBOARD_FRAMES, width=width, height=height
                    )
                    written.append(done.path)
                except StratError as exc:
                    skipped.append(f"storyboard_{r.task}: {exc}")
        times = plot_times(r, fig_dir / f"times_{r.task}.png", svg=True)
        if times:
            written += times
        else:
            skipped.append(f"times_{r.task}: no trial has a planning time")
    return Figures(written=written, skipped=skipped)
