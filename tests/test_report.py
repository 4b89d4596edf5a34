"""Tests of the results report: the table from trials.jsonl, its three files, and the figures.

The results folder is made by `run_bench` on point2d x 3 trials (milliseconds each), plus a
task folder holding one hand-written record of a failed trial. Every expected number is
computed from those records, never written here.
"""

from __future__ import annotations

import csv
import io
import json
import re
import shutil
import statistics
from collections.abc import Iterator
from pathlib import Path

import pytest
from typer.testing import CliRunner, Result

from stratcli import gl as gl_module
from stratcli.bench import read_trials, run_bench, summarize
from stratcli.cli import app
from stratcli.errors import PlanError, StratError
from stratcli.plan import load_plan
from stratcli.render import gl_backend, render_storyboard
from stratcli.report import (
    COLUMNS,
    PAPER,
    STORYBOARD_FRAMES,
    STORYBOARD_PX,
    build_table,
    evaluations_of,
    format_time,
    median_plan,
    off_by_motion,
    plot_walk,
    reference_of,
    table_csv,
    table_markdown,
    table_tex,
    walk_of,
    write_figures,
    write_tables,
)

ROOT = Path(__file__).resolve().parents[1]
POINT2D = str(ROOT / "tasks" / "point2d.yaml")
ENV = {"COLUMNS": "400", "LINES": "200", "NO_COLOR": "1", "TERM": "dumb"}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")

FAILED = {
    "task": "broken", "seed": 0, "solved": False, "status": "failed", "time_s": None,
    "reason": "TaskError: no body 'flor'", "machine": "test machine", "version": "0.1.0",
    "commit": "unknown",
}  # fmt: skip


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """point2d x 3 trials by run_bench, and a `broken` task with one failed trial."""
    out = tmp_path_factory.mktemp("results")
    run_bench([("point2d", POINT2D)], trials=3, workers=1, out_dir=out)
    (out / "broken").mkdir()
    (out / "broken" / "trials.jsonl").write_text(json.dumps(FAILED) + "\n")
    return out


def copy_results(results: Path, dest: Path) -> Path:
    shutil.copytree(results, dest)
    return dest


def flat(result: Result) -> str:
    return " ".join(_ANSI.sub("", result.output).split())


def invoke(*args: object) -> Result:
    return CliRunner(env=ENV).invoke(app, [str(a) for a in args])


# ---------------------------------------------------------------------------------------
# the table


def test_table_rows_come_from_the_trials(results: Path) -> None:
    rows = {r.task: r for r in build_table(results)}
    assert set(rows) == {"point2d", "broken"}

    records = read_trials(results / "point2d" / "trials.jsonl")
    sm = summarize(records)
    p = rows["point2d"]
    assert (p.solved, p.trials) == (sm["solved"], sm["trials"]) == (3, 3)
    assert p.n == records[0]["n"] and p.pairs == records[0]["pairs"]
    assert p.median_time_s == statistics.median(float(r["time_s"]) for r in records)
    assert p.min_time_s == min(float(r["time_s"]) for r in records)
    assert p.median_makes == statistics.median(int(r["makes"]) for r in records)
    assert p.median_breaks == statistics.median(int(r["breaks"]) for r in records)
    assert p.machines == (records[0]["machine"],)
    assert p.paper is None and p.ratio is None


def test_the_reference_workload_is_in_the_notes(results: Path) -> None:
    """Each trial's reference time (the machine's speed at the time) is summarised under
    the table: the median per task, and the median of time / reference; a task whose
    records carry none (the failed one) is left out."""
    rows = {r.task: r for r in build_table(results)}
    records = read_trials(results / "point2d" / "trials.jsonl")
    refs = [float(r["reference_s"]) for r in records]
    assert reference_of(rows["point2d"]) == statistics.median(refs)
    assert reference_of(rows["broken"]) is None
    md = table_markdown(list(rows.values()), results)
    (line,) = [x for x in md.splitlines() if "Reference workload" in x]
    ratio = statistics.median(float(r["time_s"]) / float(r["reference_s"]) for r in records)
    assert f"point2d {format_time(statistics.median(refs))}" in line
    assert f"time / reference {ratio:.3g}x" in line and "broken" not in line


def test_the_work_of_each_task_is_in_the_notes(results: Path) -> None:
    """The median distance evaluations per trial (the search's work, which a seed repeats
    exactly on any machine) are summarised under the table; a task whose records carry
    none (the failed one) is left out."""
    rows = {r.task: r for r in build_table(results)}
    records = read_trials(results / "point2d" / "trials.jsonl")
    work = statistics.median(int(r["evaluations"]) for r in records)
    assert work >= 1
    assert evaluations_of(rows["point2d"]) == work
    assert evaluations_of(rows["broken"]) is None
    md = table_markdown(list(rows.values()), results)
    (line,) = [x for x in md.splitlines() if x.startswith("- Work:")]
    assert f"point2d {work:.0f}" in line and "broken" not in line


def test_a_failed_trial_is_unsolved(results: Path) -> None:
    broken = {r.task: r for r in build_table(results)}["broken"]
    assert (broken.solved, broken.trials) == (0, 1)
    assert broken.median_time_s is None and broken.min_time_s is None
    assert broken.median_makes is None and broken.n is None
    md = table_markdown(build_table(results), results)
    (row,) = [line for line in md.splitlines() if line.startswith("| broken |")]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[0] == "broken" and cells[3] == "0/1" and cells[4] == "-"


def test_paper_figures_beside_a_paper_task(results: Path, tmp_path: Path) -> None:
    folder = tmp_path / "res"
    folder.mkdir()
    shutil.copytree(results / "point2d", folder / "tblock")  # results kept by task name
    (row,) = build_table(folder)
    assert row.paper is PAPER["tblock"]
    assert row.ratio == pytest.approx(row.median_time_s / PAPER["tblock"].median_time_s)
    md = table_markdown([row], folder)
    assert "paper median" in md and format_time(PAPER["tblock"].median_time_s) in md
    assert PAPER["tblock"].source in md
    assert f"{row.ratio:.3g}x" in md
    tex = table_tex([row], folder)
    assert r"\multicolumn{4}{c}{paper}" in tex


def test_no_paper_columns_without_a_paper_task(results: Path) -> None:
    md = table_markdown(build_table(results), results)
    assert "paper" not in md.splitlines()[0]


def test_table_files_are_written_and_well_formed(results: Path, tmp_path: Path) -> None:
    folder = copy_results(results, tmp_path / "res")
    rows = build_table(folder)
    written = write_tables(rows, folder)
    assert [p.name for p in written] == ["table.md", "table.csv", "table.tex"]
    assert not list(folder.glob(".*.tmp"))
    command = f"strat report --results {folder}"
    machine = rows[-1].machines[0]

    md = (folder / "table.md").read_text()
    assert md == table_markdown(rows, folder)
    table = [line for line in md.splitlines() if line.startswith("|")]
    assert len(table) == 2 + len(rows)
    widths = {len(re.split(r"(?<!\\)\|", line)) for line in table}
    assert widths == {len(COLUMNS[:11]) + 2}
    assert command in md and machine in md

    text = (folder / "table.csv").read_text()
    assert text == table_csv(rows, folder)
    parsed = list(csv.DictReader(io.StringIO(text)))
    assert [r["task"] for r in parsed] == [r.task for r in rows]
    by_task = {r["task"]: r for r in parsed}
    assert float(by_task["point2d"]["median_time_s"]) == rows[-1].median_time_s
    assert by_task["broken"]["solved"] == "0" and by_task["broken"]["median_time_s"] == ""
    assert all(r["made_by"] == command for r in parsed)
    assert by_task["point2d"]["machine"] == machine

    tex = (folder / "table.tex").read_text()
    assert tex == table_tex(rows, folder)
    for cmd in (r"\toprule", r"\midrule", r"\bottomrule", r"\begin{tabular}", r"\end{tabular}"):
        assert tex.count(cmd) == 1, cmd
    assert tex.index(r"\toprule") < tex.index(r"\midrule") < tex.index(r"\bottomrule")
    body = tex[tex.index(r"\midrule") : tex.index(r"\bottomrule")].splitlines()[1:]
    assert len(body) == len(rows)
    for line in body:
        assert line.endswith(r"\\") and line.count(" & ") == 10, line
    assert "% Made by `" + command in tex
    unescaped = tex.replace(r"\{", "").replace(r"\}", "")
    assert unescaped.count("{") == unescaped.count("}")


# ---------------------------------------------------------------------------------------
# figures


def test_median_plan_is_a_solved_trial_with_the_median_time(results: Path) -> None:
    row = {r.task: r for r in build_table(results)}["point2d"]
    plan = median_plan(row, results)
    assert plan is not None and plan.is_file()
    times = sorted(float(r["time_s"]) for r in row.records)
    rec = next(r for r in row.records if (results / str(r["plan"])) == plan)
    assert rec["time_s"] == statistics.median_low(times)
    failed = {r.task: r for r in build_table(results)}["broken"]
    assert median_plan(failed, results) is None


def test_walk_counts_agree_with_the_plan(results: Path) -> None:
    plan_path = results / str(read_trials(results / "point2d" / "trials.jsonl")[0]["plan"])
    plan = load_plan(plan_path)
    w = walk_of(plan)
    assert len(w.length) == len(w.active) == len(plan.waypoints)
    assert w.length[0] == 0 and all(b >= a for a, b in zip(w.length, w.length[1:], strict=False))
    assert w.active == [len(wp.active) for wp in plan.waypoints]
    assert (w.makes, w.breaks) == (plan.stats.makes, plan.stats.breaks)


def test_plot_walk_writes_a_png(results: Path, tmp_path: Path) -> None:
    plan_path = results / str(read_trials(results / "point2d" / "trials.jsonl")[0]["plan"])
    out = tmp_path / "figs" / "walk.png"
    assert plot_walk(plan_path, out, svg=True) == [out, out.with_suffix(".svg")]
    data = out.read_bytes()
    assert data.startswith(PNG_MAGIC) and len(data) > len(PNG_MAGIC)
    assert out.with_suffix(".svg").read_text().lstrip().startswith("<?xml")


def test_plot_walk_of_an_unreadable_plan(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": ')
    with pytest.raises(PlanError, match="not valid JSON"):
        plot_walk(bad, tmp_path / "w.png")
    assert not (tmp_path / "w.png").exists()


def gl_or_none() -> str | None:
    """The OpenGL backend storyboards are drawn with here, or None where none renders."""
    try:
        return gl_backend()
    except StratError:
        return None


@pytest.fixture
def no_gl(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """A machine where neither EGL nor OSMesa renders."""
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(gl_module.platform, "system", lambda: "Linux")
    monkeypatch.setattr(gl_module, "_probe", lambda backend: f"no {backend} here")
    gl_module._choose_backend.cache_clear()
    yield
    gl_module._choose_backend.cache_clear()


def test_write_figures(results: Path, tmp_path: Path) -> None:
    folder = copy_results(results, tmp_path / "res")
    figs = write_figures(build_table(folder), folder)
    names = sorted(p.name for p in figs.written)
    expected = [f"{kind}_point2d.{ext}" for kind in ("walk", "times") for ext in ("png", "svg")]
    if gl_or_none() is not None:
        expected.append("storyboard_point2d.png")
    else:
        assert any(s.startswith("storyboard_point2d: cannot render") for s in figs.skipped)
    assert names == sorted(expected)
    for p in figs.written:
        assert p.parent == folder / "figures"
        if p.suffix == ".png":
            assert p.read_bytes().startswith(PNG_MAGIC)
    assert any(s.startswith("walk_broken:") for s in figs.skipped)
    assert any(s.startswith("times_broken:") for s in figs.skipped)
    assert any(s.startswith("storyboard_broken: no solved trial") for s in figs.skipped)


def test_storyboard_figure_is_the_median_plan_rendered(results: Path, tmp_path: Path) -> None:
    if gl_or_none() is None:
        pytest.skip("no OpenGL backend renders here, so no storyboard is drawn")
    from PIL import Image

    folder = copy_results(results, tmp_path / "res")
    rows = build_table(folder)
    write_figures(rows, folder)
    (row,) = [r for r in rows if r.task == "point2d"]
    plan = median_plan(row, folder)
    assert plan is not None
    width, height = STORYBOARD_PX
    want = render_storyboard(
        plan, tmp_path / "again.png", frames=STORYBOARD_FRAMES, width=width, height=height
    )
    got = Image.open(folder / "figures" / "storyboard_point2d.png")
    assert got.size == (want.width, want.height) and want.height == height
    assert got.tobytes() == Image.open(want.path).tobytes()  # the same pixels


def test_write_figures_without_gl_leaves_the_storyboards_out(
    results: Path, tmp_path: Path, no_gl: None
) -> None:
    folder = copy_results(results, tmp_path / "res")
    figs = write_figures(build_table(folder), folder)
    assert not (folder / "figures" / "storyboard_point2d.png").exists()
    assert (folder / "figures" / "walk_point2d.png").is_file()
    (note,) = [s for s in figs.skipped if s.startswith("storyboard_point2d:")]
    assert "cannot render offscreen: no OpenGL backend works here" in note


def test_write_figures_storyboard_of_a_plan_whose_model_is_gone(
    results: Path, tmp_path: Path
) -> None:
    folder = copy_results(results, tmp_path / "res")
    for model in (folder / "point2d" / "plans").glob("*.xml"):
        model.unlink()
    figs = write_figures(build_table(folder), folder)
    (note,) = [s for s in figs.skipped if s.startswith("storyboard_point2d:")]
    assert "The model file" in note and "does not exist" in note
    assert (folder / "figures" / "walk_point2d.png").is_file()  # the walk needs no model


def test_write_figures_can_leave_storyboards_out(results: Path, tmp_path: Path) -> None:
    folder = copy_results(results, tmp_path / "res")
    figs = write_figures(build_table(folder), folder, storyboards=False)
    assert not any("storyboard" in p.name for p in figs.written)
    assert not any(s.startswith("storyboard_") for s in figs.skipped)


def test_build_table_refuses_a_folder_without_trials(tmp_path: Path) -> None:
    with pytest.raises(StratError, match="no trials in"):
        build_table(tmp_path)
    with pytest.raises(StratError, match="no results folder"):
        build_table(tmp_path / "nope")


# ---------------------------------------------------------------------------------------
# the commands


def test_report_command(results: Path, tmp_path: Path) -> None:
    folder = copy_results(results, tmp_path / "res")
    result = invoke("report", "--results", folder)
    assert result.exit_code == 0, result.output
    text = flat(result)
    assert "point2d" in text and "broken" in text and "0/1" in text
    for name in ("table.md", "table.csv", "table.tex"):
        assert (folder / name).is_file()
    assert (folder / "figures" / "walk_point2d.png").read_bytes().startswith(PNG_MAGIC)
    assert (folder / "figures" / "times_point2d.svg").is_file()
    assert "no figure walk_broken" in text
    assert "no figure storyboard_broken: no solved trial names a plan" in text
    if gl_or_none() is not None:
        assert (folder / "figures" / "storyboard_point2d.png").read_bytes().startswith(PNG_MAGIC)


def test_report_on_an_empty_folder(tmp_path: Path) -> None:
    result = invoke("report", "--results", tmp_path)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    text = flat(result)
    assert text.startswith("error: no trials in") and str(tmp_path) in text
    assert "strat bench" in text


def test_walk_command_default_and_out(results: Path, tmp_path: Path) -> None:
    folder = copy_results(results, tmp_path / "res")
    plan = folder / str(read_trials(folder / "point2d" / "trials.jsonl")[0]["plan"])
    result = invoke("walk", plan)
    assert result.exit_code == 0, result.output
    default = plan.with_name(f"{plan.stem}_walk.png")
    assert default.read_bytes().startswith(PNG_MAGIC)
    out = tmp_path / "w" / "walk.png"
    result = invoke("walk", plan, "--out", out)
    assert result.exit_code == 0, result.output
    assert out.read_bytes().startswith(PNG_MAGIC)


def test_walk_command_unreadable_plan(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("[]\n")
    result = invoke("walk", bad)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    text = flat(result)
    assert text.startswith("error:") and str(bad) in text and "must be an object" in text
    missing = invoke("walk", tmp_path / "none.json")
    assert missing.exit_code == 2 and "does not exist" in flat(missing)


def test_walk_command_out_is_a_folder(results: Path, tmp_path: Path) -> None:
    plan = results / str(read_trials(results / "point2d" / "trials.jsonl")[0]["plan"])
    result = invoke("walk", plan, "--out", tmp_path)
    assert result.exit_code == 2, result.output
    assert "is a folder" in flat(result)


def test_strata_picture_of_a_point2d_plan(tmp_path: Path) -> None:
    """The paper's Figure 2 for point2d: a PNG (and SVG) from a committed plan; a task with
    more than two coordinates is refused with a message."""
    from stratcli.report import plot_strata

    results = Path(__file__).resolve().parents[1] / "results"
    plan = results / "point2d" / "plans" / "seed0000.json"
    out = tmp_path / "strata.png"
    written = plot_strata(plan, out, svg=True, grid=41)
    assert written == [out, out.with_suffix(".svg")]
    assert out.read_bytes().startswith(b"\x89PNG") and out.stat().st_size > 5000
    with pytest.raises(StratError, match="two robot coordinates"):
        plot_strata(results / "planar_push" / "plans" / "seed0000.json", tmp_path / "x.png")


def test_the_perturbed_replays_are_in_the_notes(results: Path, tmp_path: Path) -> None:
    """Where trials were replayed with the physics perturbed (`strat bench --perturb`),
    the counts that executed under each scaling are summarised under the table, from the
    records; a results folder without them has no such line."""
    out = copy_results(results, tmp_path / "r")
    trials = out / "point2d" / "trials.jsonl"
    records = read_trials(trials)
    for k, r in enumerate(records):
        r.update({"executes": k == 0, "executes_support_0.5x": k < 2})
        r.update({"executes_support_2x": False, "executes_contact_0.5x": True})
    trials.write_text("".join(json.dumps(r) + "\n" for r in records))
    n = len(records)
    rows = build_table(out)
    (p,) = [r for r in rows if r.task == "point2d"]
    assert p.perturbed == (("support_0.5x", 2, n), ("support_2x", 0, n), ("contact_0.5x", n, n))
    (line,) = [x for x in table_markdown(rows, out).splitlines() if "physics perturbed" in x]
    assert f"point2d support 0.5x 2/{n}, support 2x 0/{n}, contact 0.5x {n}/{n}" in line
    assert "broken" not in line
    assert not [
        x for x in table_markdown(build_table(results), results).splitlines() if "perturbed" in x
    ]


def test_where_the_failed_replays_leave_their_plans_is_in_the_notes(
    results: Path, tmp_path: Path
) -> None:
    """Per kind of step, the median change over the replays that do not execute (those
    that execute, or record no such field, do not count; a kind a replay lacks counts 0)."""
    out = copy_results(results, tmp_path / "r")
    trials = out / "point2d" / "trials.jsonl"
    records = [dict(read_trials(trials)[0], seed=k) for k in range(4)]
    push = "pushed, 1 contact"
    offs = [
        {push: {"steps": 3, "position": 0.01, "angle_deg": 30.0}},
        {push: {"steps": 2, "position": 0.03, "angle_deg": 50.0},
         "held still": {"steps": 1, "position": 0.0, "angle_deg": -4.0}},
        {push: {"steps": 2, "position": 0.02, "angle_deg": 40.0}},
        {push: {"steps": 9, "position": 9.0, "angle_deg": 900.0}},
    ]  # fmt: skip
    for r, off, ok in zip(records, offs, [False, False, False, True], strict=True):
        r.update({"executes": ok, "sim_off_by_motion": off})
    trials.write_text("".join(json.dumps(r) + "\n" for r in records))
    (p,) = [r for r in build_table(out) if r.task == "point2d"]
    assert off_by_motion(p) == [(push, 40.0, 0.02), ("held still", 0.0, 0.0)]
    (line,) = [x for x in table_markdown([p], out).splitlines() if "leave their plans" in x]
    assert (
        "point2d (3 replays) pushed, 1 contact +40.0 deg +20.0 mm, held still +0.0 deg +0.0 mm"
        in line
    )
    assert not [
        x for x in table_markdown(build_table(results), results).splitlines() if "leave their" in x
    ]
