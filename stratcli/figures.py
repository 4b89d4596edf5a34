"""The report's figures: a plan as a walk over strata, a two-coordinate task's strata, and a
task's planning times, each drawn with matplotlib as PNG and SVG; `write_figures` draws
them (and the storyboards of `stratcli.render`) for every row of the results table.

The rows come from `stratcli.report.build_table`; the plans are the files their trial
records name.
"""

from __future__ import annotations

import io
import os
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from stratcli.errors import StratError
from stratcli.fileio import atomic_write_bytes
from stratcli.plan import Plan, load_plan
from stratcli.walk import walk_steps

if TYPE_CHECKING:  # report re-exports this module's names, so it is imported for types only
    from stratcli.report import Row

__all__ = [
    "Walk",
    "walk_of",
    "plot_walk",
    "plot_strata",
    "median_plan",
    "plot_times",
    "Figures",
    "STORYBOARD_FRAMES",
    "STORYBOARD_PX",
    "write_figures",
]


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
    """The walk over strata of a plan: |A| and the make/break events (`walk_steps`)
    against path length."""
    length, active = [], []
    total = 0.0
    prev_q: list[float] | None = None
    for wp in plan.waypoints:
        if prev_q is not None:
            total += sum((x - y) ** 2 for x, y in zip(wp.qpos, prev_q, strict=False)) ** 0.5
        length.append(total)
        active.append(len(set(wp.active)))
        prev_q = wp.qpos
    events = walk_steps([wp.active for wp in plan.waypoints])
    return Walk(
        length=length,
        active=active,
        made=[m for m, _ in events],
        broken=[b for _, b in events],
    )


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
    qa = [int(space.q_of_dof[c]) for c in space.all_cols]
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
