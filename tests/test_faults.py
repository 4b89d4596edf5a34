"""`strat plan` and `strat bench` killed (SIGKILL) at random moments leave only whole files.

Each command runs as a subprocess in a session of its own, so that one `killpg` ends it
and every worker it spawned at the same instant, as a crash of the machine or an
out-of-memory kill would. Some kills fall at random moments of a whole run, the others
the moment a write begins: an atomic write with its fsyncs takes milliseconds, and the
test polls the folder every 0.5 ms and kills as soon as a file there changes. After each
kill every file in the output folder must be whole: a plan loads with `load_plan`, a
model has the bytes an uncut run writes and compiles, every line of `trials.jsonl` parses
and names a plan that loads. The only other files allowed are the temporary files of an
atomic write that the kill cut before its rename (`.<name>.<random>.tmp`,
`stratcli.fileio.is_temp_file`), which nothing reads.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import mujoco

from stratcli.fileio import is_temp_file
from stratcli.plan import load_plan

TASKS = Path(__file__).resolve().parents[1] / "tasks"
STRAT = Path(sys.executable).parent / "strat"
ENV = {**os.environ, "COLUMNS": "200", "NO_COLOR": "1"}
PLAN_SEEDS = (8, 7)
PLAN_LIMIT = 1.0  # [s] a `strat plan` run plans this long at most, so a run takes ~2 s
BENCH_TRIALS = 8


def start(*args: object) -> subprocess.Popen[bytes]:
    """Start `strat ARGS` as the leader of a new session (its workers join its group)."""
    return subprocess.Popen(
        [str(STRAT), *map(str, args)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=ENV,
        start_new_session=True,
    )


def run(*args: object) -> float:
    """Run `strat ARGS` to the end (exit 0, or 1 for a plan cut by its limit); its wall time."""
    t0 = time.monotonic()
    proc = start(*args)
    assert proc.wait(timeout=120) in (0, 1), f"strat {' '.join(map(str, args))} failed"
    return time.monotonic() - t0


def kill(proc: subprocess.Popen[bytes]) -> None:
    """SIGKILL the command and its workers together, whether or not it has finished.

    The group is signalled before the leader is reaped, so its id cannot have been reused.
    """
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=30)


def kill_after(proc: subprocess.Popen[bytes], delay: float) -> None:
    time.sleep(delay)
    kill(proc)


def kill_when(proc: subprocess.Popen[bytes], ready: Callable[[], bool], delay: float = 0.0) -> None:
    """Kill `delay` [s] after `ready()` first holds (polled every 0.5 ms), or at the exit."""
    while not _exited(proc) and not ready():
        time.sleep(0.0005)
    kill_after(proc, delay)


def _exited(proc: subprocess.Popen[bytes]) -> bool:
    """Whether the leader has exited, without reaping it (`kill` must signal it first)."""
    return os.waitid(os.P_PID, proc.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is not None


def writes(folder: Path, names: Callable[[str], bool], count: int = 1) -> Callable[[], bool]:
    """True once the files in `folder` whose names pass `names` have changed `count` times.

    A change is a file appearing, going, or changing inode, size or mtime; so the first
    change is the start of a write, whether it goes to a temporary file or to the target.
    """
    last = _state(folder, names)
    seen = 0

    def ready() -> bool:
        nonlocal last, seen
        now = _state(folder, names)
        if now != last:
            last, seen = now, seen + 1
        return seen >= count

    return ready


def containing(part: str) -> Callable[[str], bool]:
    """A file-name filter: names with `part` in them (the file's and its temp files')."""
    return lambda name: part in name


def appended(path: Path) -> Callable[[], bool]:
    """True once a line is appended to `path` (a run without --resume first deletes it)."""
    before = _state(path.parent, lambda n: n == path.name).get(path.name)

    def ready() -> bool:
        now = _state(path.parent, lambda n: n == path.name).get(path.name)
        return now is not None and now[1] > 0 and now != before

    return ready


def _state(folder: Path, names: Callable[[str], bool]) -> dict[str, tuple[int, int, int]]:
    state = {}
    try:
        with os.scandir(folder) as entries:
            for e in entries:
                if names(e.name):
                    try:
                        st = e.stat()
                    except FileNotFoundError:  # renamed away since the listing
                        continue
                    state[e.name] = (st.st_ino, st.st_size, st.st_mtime_ns)
    except FileNotFoundError:
        pass
    return state


def assert_whole(folder: Path, model: bytes, plan_ok: Callable[[Path], bool]) -> int:
    """Every file under `folder` is whole; returns how many temporary files were left.

    Args:
        folder: The output folder.
        model: The model file an uncut run writes.
        plan_ok: Whether a plan file (that loads) is one an uncut run may leave there.
    """
    left = 0
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        if is_temp_file(path):
            left += 1
        elif path.suffix == ".json":
            load_plan(path)  # whole, of the current format, every key there
            assert plan_ok(path), f"{path} is not a plan an uncut run writes"
        elif path.suffix == ".xml":
            assert path.read_bytes() == model, f"{path} is not the model an uncut run writes"
            mujoco.MjModel.from_xml_path(str(path))
        elif path.name == "trials.jsonl":
            text = path.read_text()
            assert text == "" or text.endswith("\n"), f"{path} ends inside a line"
            for line in text.splitlines():
                record = json.loads(line)  # every line, the last one too
                if "plan" in record:  # written after its plan: the plan is there, whole
                    load_plan(path.parent.parent / str(record["plan"]))
        else:
            raise AssertionError(f"unexpected file {path}")
    return left


def test_killing_strat_plan_leaves_the_old_plan_or_the_new_one(tmp_path: Path) -> None:
    plan = ("plan", TASKS / "planar_push.yaml", "--time-limit", PLAN_LIMIT)
    uncut = tmp_path / "uncut" / "plan.json"
    took = run(*plan, "--seed", PLAN_SEEDS[0], "--out", uncut)  # how long a whole run takes
    model = (uncut.parent / "planar_push.scene.xml").read_bytes()

    # One plan path, written over and over by runs of alternating seeds: after each kill
    # it holds the plan of one whole run (the one before or the one cut) or nothing yet.
    folder = tmp_path / "killed"
    out = folder / "plan.json"

    def plan_ok(path: Path) -> bool:
        p = load_plan(path)
        return p.task_name == "planar_push" and p.seed in PLAN_SEEDS and len(p.waypoints) > 0

    rng = random.Random(6)
    left = 0
    for i in range(5):
        seed = PLAN_SEEDS[i % 2]
        before = out.read_bytes() if out.exists() else None
        proc = start(*plan, "--seed", seed, "--out", out)
        if i < 2:  # at a random moment of a whole run
            kill_after(proc, rng.uniform(0.0, took))
        elif i == 2:  # as the model's write begins
            kill_when(proc, writes(folder, containing("planar_push.scene.xml")))
        else:  # a few milliseconds into the plan's write; then as it begins, over that plan
            delay = rng.uniform(0.0, 0.01) if i == 3 else 0.0
            kill_when(proc, writes(folder, containing("plan.json")), delay)
        left = assert_whole(folder, model, plan_ok)
        after = out.read_bytes() if out.exists() else None
        assert after == before or load_plan(out).seed == seed  # the old plan or the new one

    # what the kills left does not stand in the way of the next run, nor is it touched
    run(*plan, "--seed", PLAN_SEEDS[1], "--out", out)
    assert load_plan(out).seed == PLAN_SEEDS[1]
    assert assert_whole(folder, model, plan_ok) == left


def test_killing_strat_bench_leaves_whole_lines_and_plans(tmp_path: Path) -> None:
    bench = ("bench", TASKS / "point2d.yaml", "--trials", BENCH_TRIALS, "--workers", 1)
    ref = tmp_path / "uncut"  # as deep as the killed runs' folder, so plans match bytes
    took = run(*bench, "--out", ref)
    plans = ref / "point2d" / "plans"
    model = (plans / "point2d.scene.xml").read_bytes()
    uncut = {p.name: p.read_bytes() for p in plans.glob("seed*.json")}
    assert len(uncut) == BENCH_TRIALS  # point2d solves in milliseconds: no seed is cut

    def plan_ok(path: Path) -> bool:  # one seed, one file
        return path.read_bytes() == uncut[path.name]

    # Killed runs into one folder, each starting the set again and writing over the plans
    # the last one left (the same bytes: one seed, one plan); then --resume completes it.
    folder = tmp_path / "killed"
    trials = folder / "point2d" / "trials.jsonl"
    rng = random.Random(6)
    for i in range(5):
        proc = start(*bench, "--out", folder)
        if i < 2:  # at a random moment of a whole run
            kill_after(proc, rng.uniform(0.0, took))
        elif i < 4:  # as the write of a plan, or of the model, begins, a few trials in
            part = "seed" if i == 2 else "point2d.scene.xml"
            ready = writes(folder / "point2d" / "plans", containing(part), rng.randint(1, 6))
            kill_when(proc, ready)
        else:  # just as this run's first record is appended
            kill_when(proc, appended(trials))
        assert_whole(folder, model, plan_ok)

    run(*bench, "--resume", "--out", folder)
    assert_whole(folder, model, plan_ok)
    seeds = sorted(json.loads(line)["seed"] for line in trials.read_text().splitlines())
    assert seeds == list(range(BENCH_TRIALS))
    assert sorted(p.name for p in (folder / "point2d" / "plans").glob("seed*.json")) == sorted(
        uncut
    )
