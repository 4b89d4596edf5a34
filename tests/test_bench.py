"""Tests of the benchmark runner: trials.jsonl records, resume, failed and killed trials.

Trials plan point2d (milliseconds each). A killed worker is staged without timing
guesses: the slow task's YAML is a named pipe, so the test knows the moment a worker
opens it, finds that worker's pid from /proc, feeds it the task and kills it while it plans.
"""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import signal
import statistics
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from stratcli import __version__
from stratcli.bench import (
    TrialSpec,
    check_backend,
    read_trials,
    run_bench,
    run_trial,
    summarize,
    trials_path,
)
from stratcli.check import check_plan
from stratcli.cli import app
from stratcli.errors import StratError

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"
POINT2D = str(TASKS / "point2d.yaml")
ENV = {"COLUMNS": "400", "LINES": "200", "NO_COLOR": "1", "TERM": "dumb"}

FIELDS = {
    "seed": int,
    "solved": bool,
    "time_s": float,
    "reference_s": float,
    "makes": int,
    "breaks": int,
    "nodes": int,
    "path_length": float,
    "strata_visited": int,
    "evaluations": int,
    "plan": str,
    "machine": str,
    "version": str,
    "commit": str,
}


def lines(path: Path) -> list[dict[str, Any]]:
    """Every line of a JSONL file, each of which must be a JSON object."""
    text = path.read_text()
    assert text.endswith("\n"), "a trials file ends with a complete line"
    records = [json.loads(line) for line in text.splitlines()]
    assert all(isinstance(r, dict) for r in records)
    return records


def well_formed(rec: dict[str, Any]) -> None:
    for key, kind in FIELDS.items():
        assert key in rec, f"record lacks {key!r}: {rec}"
        assert isinstance(rec[key], kind), f"{key} = {rec[key]!r} is not {kind.__name__}"
    assert rec["time_s"] >= 0 and rec["nodes"] >= 1 and rec["path_length"] >= 0
    assert 0 < rec["reference_s"] < 10  # the fixed workload, about 0.05 s here
    assert rec["evaluations"] >= 1  # the search's distance evaluations
    assert rec["version"] == __version__
    assert rec["machine"] and rec["commit"]


@pytest.fixture(scope="module")
def bench3(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any], list[Any]]:
    """point2d x 3 trials on 2 workers: (results folder, return value, on_result calls)."""
    out = tmp_path_factory.mktemp("bench3")
    calls: list[tuple[str, dict[str, Any]]] = []
    done = run_bench(
        [("point2d", POINT2D)],
        trials=3,
        workers=2,
        out_dir=out,
        on_result=lambda name, rec: calls.append((name, rec)),
    )
    return out, done, calls


def test_bench_writes_one_well_formed_line_per_trial(
    bench3: tuple[Path, dict[str, Any], list[Any]],
) -> None:
    out, done, calls = bench3
    records = lines(trials_path(out, "point2d"))
    assert len(records) == 3
    assert sorted(r["seed"] for r in records) == [0, 1, 2]
    for rec in records:
        well_formed(rec)
        assert rec["solved"] is True and rec["status"] == "solved"
        assert rec["task"] == "point2d"
        assert rec["plan"] == f"point2d/plans/seed{rec['seed']:04d}.json"
    assert sorted(r["seed"] for r in done["point2d"]) == [0, 1, 2]
    assert sorted(rec["seed"] for name, rec in calls if name == "point2d") == [0, 1, 2]
    assert read_trials(trials_path(out, "point2d")) == records


def test_bench_plans_exist_and_recheck(bench3: tuple[Path, dict[str, Any], list[Any]]) -> None:
    out, _, _ = bench3
    for rec in lines(trials_path(out, "point2d")):
        plan = out / rec["plan"]
        assert plan.is_file()
        report = check_plan(plan)
        assert report.ok, report.violations
        assert (report.makes, report.breaks) == (rec["makes"], rec["breaks"])
        saved = json.loads(plan.read_text())
        assert saved["seed"] == rec["seed"] and saved["solved"] is True


def test_resume_runs_only_the_missing_seed(
    bench3: tuple[Path, dict[str, Any], list[Any]], tmp_path: Path
) -> None:
    src, _, _ = bench3
    out = tmp_path / "results"
    shutil.copytree(src, out)
    path = trials_path(out, "point2d")
    kept = [line for line in path.read_text().splitlines() if json.loads(line)["seed"] != 1]
    path.write_text("\n".join(kept) + "\n")

    calls: list[dict[str, Any]] = []
    done = run_bench(
        [("point2d", POINT2D)],
        trials=3,
        workers=2,
        out_dir=out,
        resume=True,
        on_result=lambda name, rec: calls.append(rec),
    )
    assert [r["seed"] for r in calls] == [1]
    assert [r["seed"] for r in done["point2d"]] == [1]
    records = lines(path)
    assert len(records) == 3
    assert {r["seed"] for r in records} == {0, 1, 2}
    assert [r["seed"] for r in records[:2]] == [json.loads(k)["seed"] for k in kept]


def test_resume_with_nothing_missing_runs_nothing(
    bench3: tuple[Path, dict[str, Any], list[Any]], tmp_path: Path
) -> None:
    src, _, _ = bench3
    out = tmp_path / "results"
    shutil.copytree(src, out)
    before = trials_path(out, "point2d").read_text()
    done = run_bench([("point2d", POINT2D)], trials=3, workers=1, out_dir=out, resume=True)
    assert done == {"point2d": []}
    assert trials_path(out, "point2d").read_text() == before


def test_a_fresh_run_replaces_the_old_trials(
    bench3: tuple[Path, dict[str, Any], list[Any]], tmp_path: Path
) -> None:
    src, _, _ = bench3
    out = tmp_path / "results"
    shutil.copytree(src, out)
    run_bench([("point2d", POINT2D)], trials=1, workers=1, out_dir=out, seed_base=7)
    assert [r["seed"] for r in lines(trials_path(out, "point2d"))] == [7]


def test_a_failing_task_is_a_failed_trial_and_the_rest_go_on(tmp_path: Path) -> None:
    broken = yaml.safe_load((TASKS / "point2d.yaml").read_text())
    broken["name"] = "broken"
    broken["pairs"][0]["body2"] = "flor"
    shutil.copy(TASKS / "point2d.xml", tmp_path / "point2d.xml")
    (tmp_path / "broken.yaml").write_text(yaml.safe_dump(broken))
    out = tmp_path / "results"

    done = run_bench(
        [("broken", str(tmp_path / "broken.yaml")), ("point2d", POINT2D)],
        trials=2,
        workers=2,
        out_dir=out,
    )
    failed = lines(trials_path(out, "broken"))
    assert sorted(r["seed"] for r in failed) == [0, 1]
    for rec in failed:
        assert rec["solved"] is False and rec["status"] == "failed"
        assert rec["time_s"] is None
        assert "pairs[0].body2" in rec["reason"] and "no body 'flor'" in rec["reason"]
        assert rec["machine"] and rec["version"] == __version__
    solved = lines(trials_path(out, "point2d"))
    assert sorted(r["seed"] for r in solved) == [0, 1]
    assert all(r["solved"] for r in solved)
    assert len(done["broken"]) == 2 and len(done["point2d"]) == 2

    sm = summarize(read_trials(trials_path(out, "broken")))
    assert (sm["solved"], sm["trials"], sm["median_time_s"]) == (0, 2, None)


def test_a_missing_task_file_is_a_failed_trial(tmp_path: Path) -> None:
    out = tmp_path / "results"
    run_bench([("gone", str(tmp_path / "gone.yaml"))], trials=1, workers=1, out_dir=out)
    (rec,) = lines(trials_path(out, "gone"))
    assert rec["status"] == "failed" and "no such task file" in rec["reason"]


# ---------------------------------------------------------------------------------------
# A worker killed mid-trial


_SLOW = """\
name: {name}
model: {{mjcf: far.xml}}
pairs:
  - {{name: floor, body1: robot, body2: floor}}
  - {{name: far, body1: robot, body2: far}}
start: {{qpos: {{x: 0.3, y: 0.6}}}}
goal: {{active: [floor, far]}}   # the far box is out of reach: it plans until its limit
planner: {{time_limit: {limit}, max_nodes: 100000000}}
"""


def _far_model(folder: Path) -> None:
    """point2d.xml plus a box far outside the robot's joint range."""
    xml = (
        (TASKS / "point2d.xml")
        .read_text()
        .replace(
            "</worldbody>",
            '  <body name="far" pos="5 5 0"><geom name="far" type="box" size="0.1 0.1 0.1"/>'
            "</body>\n  </worldbody>",
        )
    )
    (folder / "far.xml").write_text(xml)


def _holders(path: Path) -> list[int]:
    """Pids of the other processes that have `path` open (from /proc/<pid>/fd)."""
    target = os.stat(path)
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        try:
            fds = os.listdir(f"/proc/{entry}/fd")
        except OSError:
            continue
        for fd in fds:
            try:
                st = os.stat(f"/proc/{entry}/fd/{fd}")
            except OSError:
                continue
            if (st.st_ino, st.st_dev) == (target.st_ino, target.st_dev):
                pids.append(int(entry))
                break
    return pids


class FifoKiller(threading.Thread):
    """Serves a task through a named pipe and SIGKILLs each worker that reads it.

    A worker's `open()` of the pipe blocks until this thread opens the write end, and its
    read blocks until the write end is closed, so while it reads, its pid can be found by
    the pipe it holds. The task is then handed over and the worker killed once it has
    planned for `after` seconds: mid-trial, with no guess at how long loading takes.
    """

    def __init__(self, fifo: Path, text: str, *, kills: int, after: float = 0.3) -> None:
        super().__init__(daemon=True)
        self.fifo, self.data, self.kills, self.after = fifo, text.encode(), kills, after
        self.killed: list[int] = []
        self.error: BaseException | None = None
        self.stop = threading.Event()

    def run(self) -> None:
        try:
            while not self.stop.is_set():
                fd = self._open_when_read()
                if fd is None:
                    return
                kill = len(self.killed) < self.kills  # past the quota: only serve the task
                pids: list[int] = []
                try:
                    os.set_blocking(fd, True)
                    os.write(fd, self.data)
                    deadline = time.monotonic() + 30.0
                    while kill and not pids and time.monotonic() < deadline:
                        pids = _holders(self.fifo)
                        time.sleep(0.002)
                finally:
                    os.close(fd)  # the worker now reads EOF and starts planning
                if kill:
                    assert len(pids) == 1, f"expected one worker reading the task, found {pids}"
                    time.sleep(self.after)
                    os.kill(pids[0], signal.SIGKILL)
                    self.killed.append(pids[0])
        except BaseException as exc:  # reported by the test, not lost in the thread
            self.error = exc

    def _open_when_read(self) -> int | None:
        """The write end, opened once a reader is there (None when stopped)."""
        while not self.stop.is_set():
            try:
                return os.open(self.fifo, os.O_WRONLY | os.O_NONBLOCK)
            except OSError as exc:
                if exc.errno != errno.ENXIO:  # ENXIO: nobody has it open for reading yet
                    raise
            time.sleep(0.005)
        return None


_needs_fifo = pytest.mark.skipif(
    not hasattr(os, "mkfifo") or not os.path.isdir("/proc/self/fd"),
    reason="needs named pipes and /proc (Linux)",
)


@pytest.fixture
def slow_fifo(tmp_path: Path) -> Path:
    _far_model(tmp_path)
    fifo = tmp_path / "slow.yaml"
    os.mkfifo(fifo)
    return fifo


@_needs_fifo
def test_a_killed_worker_is_a_failed_trial_and_the_rest_complete(
    tmp_path: Path, slow_fifo: Path
) -> None:
    killer = FifoKiller(slow_fifo, _SLOW.format(name="slow", limit=20.0), kills=2)
    killer.start()
    out = tmp_path / "results"
    try:
        # one worker: each slow trial is alone in its pool when its worker is killed
        done = run_bench(
            [("slow", str(slow_fifo)), ("point2d", POINT2D)], trials=2, workers=1, out_dir=out
        )
    finally:
        killer.stop.set()
        killer.join(10)
    assert killer.error is None, repr(killer.error)
    assert len(killer.killed) == 2

    slow = lines(trials_path(out, "slow"))
    assert sorted(r["seed"] for r in slow) == [0, 1]
    for rec in slow:
        assert rec["solved"] is False and rec["status"] == "failed"
        assert rec["time_s"] is None
        assert "worker" in rec["reason"], rec["reason"]
        assert rec["machine"] and rec["version"] == __version__ and rec["commit"]
    finished = lines(trials_path(out, "point2d"))
    assert sorted(r["seed"] for r in finished) == [0, 1]
    for rec in finished:
        well_formed(rec)
        assert rec["solved"] is True
        assert check_plan(out / rec["plan"]).ok
    assert len(done["slow"]) == 2 and len(done["point2d"]) == 2
    sm = summarize(read_trials(trials_path(out, "slow")))
    assert (sm["solved"], sm["trials"]) == (0, 2)


@_needs_fifo
def test_a_killed_worker_does_not_fail_the_trial_beside_it(tmp_path: Path, slow_fifo: Path) -> None:
    (tmp_path / "steady.yaml").write_text(_SLOW.format(name="steady", limit=1.5))
    # the slow trial is killed at most twice (a fix may run a broken pool's trials again)
    killer = FifoKiller(slow_fifo, _SLOW.format(name="slow", limit=1.0), kills=2)
    killer.start()
    out = tmp_path / "results"
    try:
        run_bench(
            [("slow", str(slow_fifo)), ("steady", str(tmp_path / "steady.yaml"))],
            trials=1,
            workers=2,
            out_dir=out,
        )
    finally:
        killer.stop.set()
        killer.join(10)
    assert killer.error is None, repr(killer.error)
    assert killer.killed
    (steady,) = lines(trials_path(out, "steady"))
    assert steady["status"] == "time_limit", steady.get("reason")


# ---------------------------------------------------------------------------------------
# The command and the summary


def test_bench_command_prints_the_table(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    result = CliRunner(env=ENV).invoke(
        app, ["bench", POINT2D, "--trials", "2", "--workers", "1", "--out", str(tmp_path / "r")]
    )
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    assert result.exit_code == 0, result.output
    assert "Traceback" not in result.output
    rows = [
        [c.strip() for c in re.split(r"[│|]", line)][1:-1]
        for line in result.output.splitlines()
        if line.startswith(("│", "|"))
    ]
    (row,) = [r for r in rows if r and r[0] == "point2d"]
    assert row[1] == "2/2", row  # solved/trials
    assert all(re.fullmatch(r"\d+ ms", row[k]) for k in (2, 3, 4, 5)), row  # times
    makes, breaks = (float(v) for v in row[6].split("/"))
    assert (makes, breaks) == (2, 0), row  # point2d makes floor and wall, breaks nothing
    assert row[7] == "-", row  # point2d has no object for physics to move
    assert len(lines(tmp_path / "r" / "point2d" / "trials.jsonl")) == 2
    assert not (tmp_path / "results").exists(), "--out is where everything goes"


def test_bench_command_prints_the_perturbed_replays(tmp_path: Path) -> None:
    """With --perturb the printed table has a column per friction scaling, each counting
    the plans that executed under it of those replayed, as the trial records say."""
    result = CliRunner(env=ENV).invoke(
        app,
        ["bench", str(TASKS / "planar_push.yaml"), "--trials", "1", "--workers", "1",
         "--perturb", "--out", str(tmp_path / "r")],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    table = [line for line in result.output.splitlines() if line.startswith(("│", "|", "┃"))]
    head = " ".join(table[0:4])
    assert all(word in head for word in ("support", "contact", "0.5x", "2x", "MuJoCo")), head
    (row,) = [
        [c.strip() for c in re.split(r"[│|]", line)][1:-1]
        for line in table
        if "planar_push" in line
    ]
    (rec,) = lines(tmp_path / "r" / "planar_push" / "trials.jsonl")
    assert rec["solved"], rec
    want = [
        f"{int(bool(rec[f'executes_{n}']))}/1"
        for n in ("support_0.5x", "support_2x", "contact_0.5x", "mujoco_contacts")
    ]
    assert row[8:12] == want, row


def test_bench_command_rejects_a_broken_task_before_running(tmp_path: Path) -> None:
    result = CliRunner(env=ENV).invoke(
        app, ["bench", str(tmp_path / "none.yaml"), "--trials", "1", "--out", str(tmp_path / "r")]
    )
    assert result.exit_code == 2, result.output
    assert "no such task file" in " ".join(result.output.split())
    assert not (tmp_path / "r").exists()


def test_bench_command_out_is_a_file(tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("")
    result = CliRunner(env=ENV).invoke(
        app, ["bench", POINT2D, "--trials", "1", "--workers", "1", "--out", str(tmp_path / "afile")]
    )
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert result.exit_code == 2, result.output


def test_bench_command_two_tasks_with_one_name(tmp_path: Path) -> None:
    shutil.copy(TASKS / "point2d.xml", tmp_path / "point2d.xml")
    data = yaml.safe_load((TASKS / "point2d.yaml").read_text())
    (tmp_path / "a.yaml").write_text(yaml.safe_dump(data))
    data["start"]["qpos"]["y"] = 0.9  # another task, the same name
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(data))
    result = CliRunner(env=ENV).invoke(
        app,
        ["bench", str(tmp_path / "a.yaml"), str(tmp_path / "b.yaml"), "--trials", "2",
         "--workers", "1", "--out", str(tmp_path / "r")],
    )  # fmt: skip
    assert result.exception is None or isinstance(result.exception, SystemExit)
    if result.exit_code != 2:  # either refused, or kept apart
        assert result.exit_code == 0, result.output
        assert "4/4" not in result.output, result.output


@pytest.mark.parametrize(
    ("option", "value", "needle"),
    [
        ("--seed-base", "-1", "--seed-base must be at least 0"),
        ("--time-limit", "0", "--time-limit must be greater than 0"),
        ("--trials", "0", "--trials must be at least 1"),
        ("--workers", "-2", "--workers must be at least 0"),
    ],
)
def test_bench_command_rejects_an_option_out_of_range(
    tmp_path: Path, option: str, value: str, needle: str
) -> None:
    args = ["bench", POINT2D, "--trials", "1", option, value, "--out", str(tmp_path / "r")]
    result = CliRunner(env=ENV).invoke(app, args)  # the last --trials given is the one used
    assert result.exit_code == 2, result.output
    text = " ".join(result.output.split())
    assert text.startswith("error:") and needle in text, text
    assert not (tmp_path / "r").exists()


def test_bench_command_refuses_two_tasks_with_one_name(tmp_path: Path) -> None:
    shutil.copy(TASKS / "point2d.xml", tmp_path / "point2d.xml")
    shutil.copy(POINT2D, tmp_path / "a.yaml")
    shutil.copy(POINT2D, tmp_path / "b.yaml")
    a, b = str(tmp_path / "a.yaml"), str(tmp_path / "b.yaml")
    result = CliRunner(env=ENV).invoke(
        app, ["bench", a, b, "--trials", "1", "--out", str(tmp_path / "r")]
    )
    assert result.exit_code == 2, result.output
    text = " ".join(result.output.split())
    assert a in text and b in text and "name: point2d" in text, text
    assert not (tmp_path / "r").exists()


def test_bench_command_out_under_a_file(tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("")
    out = tmp_path / "afile" / "r"
    result = CliRunner(env=ENV).invoke(app, ["bench", POINT2D, "--trials", "1", "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert "is a file, not a folder" in " ".join(result.output.split())


# ---------------------------------------------------------------------------------------
# Backends (the Ray backend itself runs in tests/test_ray.py)


def test_an_unknown_backend_is_refused() -> None:
    with pytest.raises(StratError, match=r"--backend must be one of local, ray, found 'slurm'"):
        check_backend("slurm")
    with pytest.raises(StratError, match="--address auto names a Ray cluster, which only"):
        check_backend("local", "auto")


def test_ray_backend_without_ray_says_how_to_install_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    with pytest.raises(StratError, match=r"pip install 'stratcli\[ray\]'"):
        check_backend("ray")
    out = tmp_path / "r"
    with pytest.raises(StratError, match="--backend ray needs Ray"):
        run_bench([("point2d", POINT2D)], trials=1, workers=1, out_dir=out, backend="ray")
    assert not out.exists()  # refused before anything ran
    result = CliRunner(env=ENV).invoke(
        app, ["bench", POINT2D, "--trials", "1", "--backend", "ray", "--out", str(out)]
    )
    assert result.exit_code == 2, result.output
    text = " ".join(result.output.split())
    assert text.startswith("error: --backend ray needs Ray") and "stratcli[ray]" in text, text
    assert "Traceback" not in result.output and not out.exists()


def test_bench_command_refuses_an_unknown_backend(tmp_path: Path) -> None:
    out = tmp_path / "r"
    result = CliRunner(env=ENV).invoke(
        app, ["bench", POINT2D, "--trials", "1", "--backend", "slurm", "--out", str(out)]
    )
    assert result.exit_code == 2, result.output
    assert " ".join(result.output.split()).startswith("error: --backend must be one of local, ray")
    assert not out.exists()


@pytest.mark.parametrize(
    ("makes", "breaks", "text"),
    [(2.0, 0.0, "2 / 0"), (5.5, 4, "5.5 / 4"), (None, None, "-")],
)
def test_bench_table_prints_makes_and_breaks(makes: Any, breaks: Any, text: str) -> None:
    from stratcli.cli_bench import _makes_breaks

    assert _makes_breaks(makes, breaks) == text


def _rec(seed: int, solved: bool, time_s: float | None, makes: int = 0) -> dict[str, Any]:
    status = "solved" if solved else ("failed" if time_s is None else "time_limit")
    return {
        "seed": seed,
        "solved": solved,
        "status": status,
        "time_s": time_s,
        "makes": makes,
        "breaks": makes // 2,
    }


def test_summarize_counts_unsolved_times_in_the_median() -> None:
    records = [
        _rec(0, True, 1.0, makes=2),
        _rec(1, True, 2.0, makes=4),
        _rec(2, False, 10.0),  # ran to its limit: counts with that time
        _rec(3, False, 10.0),
        _rec(4, False, None),  # crashed: no time
    ]
    sm = summarize(records)
    assert sm["trials"] == 5 and sm["solved"] == 2
    assert sm["median_time_s"] == statistics.median([1.0, 2.0, 10.0, 10.0]) == 6.0
    assert sm["min_time_s"] == 1.0
    assert sm["median_makes"] == 3 and sm["median_breaks"] == 1.5  # of solved trials only


def test_summarize_of_nothing() -> None:
    sm = summarize([])
    assert sm["trials"] == 0 and sm["solved"] == 0
    assert sm["median_time_s"] is None and sm["min_time_s"] is None
    assert sm["median_makes"] is None


def test_read_trials_ignores_a_torn_last_line(tmp_path: Path) -> None:
    path = tmp_path / "trials.jsonl"
    path.write_text('{"seed": 0, "solved": true}\n{"seed": 1, "sol')
    assert read_trials(path) == [{"seed": 0, "solved": True}]
    assert read_trials(tmp_path / "none.jsonl") == []


def test_the_reference_workload_computes_what_the_geometry_does() -> None:
    """The frozen copy of the planner's distance code in the reference workload gives the
    signed distances and gradients `Geometry` gives on the workload's model and path, so
    it is still the planner's kind of work (only its cost is frozen)."""
    import mujoco

    from stratcli import reference
    from stratcli.distance import Geometry
    from stratcli.scene import PairSpec

    model = mujoco.MjModel.from_xml_string(reference._XML)
    work = reference._Workload(model)
    specs = [
        PairSpec(f"p{i}", "a", "b", b1, b2, (), (), tuple(g1), tuple(g2), True)
        for i, (b1, b2, g1, g2, _cut) in enumerate(reference._pairs(model))
    ]
    geo = Geometry(model, specs, cutoff=0.1)
    t = np.linspace(0.0, 1.0, 40)
    for q in np.stack([0.4 - 0.8 * t, 0.6 * np.sin(6.0 * t), 0.3 * np.cos(4.0 * t)], axis=1):
        work.place(q)
        geo.set_qpos(q)
        np.testing.assert_allclose(work.evaluate(), geo.evaluate(), atol=1e-12)
        for i in range(geo.npairs):
            np.testing.assert_allclose(work.gradient(i), geo.gradient(i), atol=1e-9)


def test_the_reference_workload_is_fixed_and_timed() -> None:
    """The reference workload is timed: a positive time that grows with the steps asked."""
    from stratcli import reference

    short = reference.reference_time(steps=50, repeats=1)
    long = reference.reference_time(steps=800, repeats=1)
    assert 0 < short < long


def test_summarize_shows_the_tail_and_the_replays() -> None:
    records: list[dict[str, object]] = [
        {"solved": True, "time_s": t, "makes": 2, "breaks": 1, "executes": ok}
        for t, ok in ((1.0, True), (2.0, False), (3.0, True), (4.0, None))
    ]
    records.append({"solved": False, "time_s": 10.0})  # unsolved: counted at its limit
    records.append({"solved": False, "time_s": None, "status": "failed"})  # no time
    sm = summarize(records)
    assert (sm["solved"], sm["trials"]) == (4, 6)
    assert sm["median_time_s"] == 3.0 and sm["min_time_s"] == 1.0 and sm["max_time_s"] == 10.0
    assert sm["p90_time_s"] == pytest.approx(4.0 + 0.6 * 6.0)  # numpy's linear quantile
    assert sm["mean_time_s"] == pytest.approx(4.0) and sm["mean_solved_time_s"] == 2.5
    assert (sm["executes"], sm["simulated"]) == (2, 3)  # one solved trial was not replayed


def test_a_benched_plan_is_replayed_in_physics(tmp_path: Path) -> None:
    """`strat bench` replays each solved plan (`executes` and its errors in the record)."""
    rec = run_trial(TrialSpec(str(TASKS / "planar_push.yaml"), 0, str(tmp_path), 60.0))
    assert rec["solved"] is True
    assert isinstance(rec["executes"], bool)
    assert isinstance(rec["sim_position_error"], float) and rec["sim_position_error"] >= 0.0
    off = run_trial(
        TrialSpec(str(TASKS / "planar_push.yaml"), 0, str(tmp_path), 60.0, simulate=False)
    )
    assert "executes" not in off
