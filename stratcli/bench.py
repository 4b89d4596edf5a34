"""Benchmark trials: one seed per worker process capped to one thread, appended as JSONL."""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from stratcli import __version__
from stratcli.fileio import append_line_atomic

__all__ = ["TrialSpec", "run_trial", "run_bench", "read_trials", "machine", "THREAD_VARS"]

THREAD_VARS = (
    "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
    "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
)  # fmt: skip


@dataclass(frozen=True)
class TrialSpec:
    """One trial: a task file and a seed, with where its results go."""

    task: str
    seed: int
    out_dir: str  # results root: <out_dir>/<task name>/trials.jsonl and plans/
    time_limit: float | None = None


def machine() -> str:
    """A one-line description of this machine."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    system = f"{platform.system()} {platform.release()}"
    return f"{cpu}, {os.cpu_count()} cores, {system}, Python {platform.python_version()}"


def _git_commit() -> str:
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _cap_threads() -> None:
    for var in THREAD_VARS:
        os.environ[var] = "1"
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:
        pass
    if hasattr(os, "sched_setaffinity"):
        try:
            cpus = sorted(os.sched_getaffinity(0))
            os.sched_setaffinity(0, {cpus[os.getpid() % len(cpus)]})
        except OSError:
            pass


def run_trial(spec: TrialSpec) -> dict[str, object]:
    """Plan one seed in this process and return its JSONL record.

    The time is planning wall time after the model is loaded. A failure of the trial is
    returned as an unsolved record with its reason, never raised.
    """
    _cap_threads()
    from stratcli.errors import StratError
    from stratcli.plan import save_plan
    from stratcli.scene import load_scene
    from stratcli.solve import default_plan_path, plan_scene, to_plan

    record: dict[str, object] = {"task": Path(spec.task).stem, "seed": spec.seed}
    try:
        scene = load_scene(spec.task)
        record["task"] = scene.name
        result = plan_scene(scene, seed=spec.seed, time_limit=spec.time_limit)
        path = default_plan_path(scene, spec.seed, Path(spec.out_dir))
        plan = to_plan(scene, result, seed=spec.seed, plan_path=path)
        save_plan(plan, path, scene.xml, scene.assets)
        st = result.stats
        record.update(
            solved=result.solved,
            status=result.status.value,
            time_s=st.planning_time_s,
            makes=st.makes,
            breaks=st.breaks,
            nodes=st.nodes,
            path_length=st.path_length,
            strata_visited=st.strata_visited,
            goal_distance=st.goal_distance,
            plan=path.relative_to(spec.out_dir).as_posix()
            if path.is_relative_to(spec.out_dir)
            else str(path),
            n=int(scene.model.nv - len(scene.locked_dofs)),
            pairs=len(scene.pairs),
        )
    except StratError as exc:
        record.update(solved=False, status="failed", time_s=None, reason=str(exc))
    except Exception as exc:  # noqa: BLE001 - a crashing trial is a failed trial, with its reason
        record.update(
            solved=False, status="failed", time_s=None, reason=f"{type(exc).__name__}: {exc}"
        )
    record.update(machine=machine(), version=__version__, commit=_git_commit())
    return record


def trials_path(out_dir: Path, task_name: str) -> Path:
    return out_dir / task_name / "trials.jsonl"


def read_trials(path: Path) -> list[dict[str, object]]:
    """Every complete JSON line of a trials file (a torn last line is ignored)."""
    if not path.is_file():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


def run_bench(
    tasks: Iterable[tuple[str, str]],
    *,
    trials: int,
    workers: int,
    out_dir: Path,
    seed_base: int = 0,
    time_limit: float | None = None,
    resume: bool = False,
    on_result: Callable[[str, dict[str, object]], None] | None = None,
) -> dict[str, list[dict[str, object]]]:
    """Run `trials` seeds of each (task name, task path) and append each record at once.

    Args:
        tasks: (task name, task YAML path) pairs.
        trials: seeds per task: seed_base .. seed_base + trials - 1.
        workers: worker processes.
        out_dir: results root.
        seed_base: first seed.
        time_limit: per-trial planning limit [s] (default: each task's own).
        resume: run only the seeds missing from each task's trials.jsonl.
        on_result: called with (task name, record) as each trial finishes.
    """
    todo: list[tuple[str, TrialSpec]] = []
    done: dict[str, list[dict[str, object]]] = {}
    for name, path in tasks:
        tp = trials_path(out_dir, name)
        have = {int(r["seed"]) for r in read_trials(tp) if "seed" in r} if resume else set()  # type: ignore[call-overload]
        if not resume and tp.exists():
            tp.unlink()
        done[name] = []
        for s in range(seed_base, seed_base + trials):
            if s not in have:
                todo.append((name, TrialSpec(str(path), s, str(out_dir), time_limit)))
    pending = list(todo)
    while pending:
        pending = _run_pool(pending, workers, out_dir, done, on_result)
    return done


def _failed(name: str, spec: TrialSpec, reason: str) -> dict[str, object]:
    return {
        "task": name, "seed": spec.seed, "solved": False, "status": "failed", "time_s": None,
        "reason": reason, "machine": machine(), "version": __version__, "commit": _git_commit(),
    }  # fmt: skip


def _run_pool(
    pending: list[tuple[str, TrialSpec]],
    workers: int,
    out_dir: Path,
    done: dict[str, list[dict[str, object]]],
    on_result: Callable[[str, dict[str, object]], None] | None,
) -> list[tuple[str, TrialSpec]]:
    """Run trials in one pool; return those left when a killed worker broke the pool."""
    workers = max(1, workers)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures: dict[Future[dict[str, object]], tuple[str, TrialSpec]] = {}
        while pending or futures:
            while pending and len(futures) < workers:
                item = pending.pop(0)
                futures[pool.submit(run_trial, item[1])] = item
            finished, _ = wait(list(futures), return_when=FIRST_COMPLETED)
            broken = False
            for fut in finished:
                name, spec = futures.pop(fut)
                try:
                    rec = fut.result()
                except Exception as exc:  # noqa: BLE001 - a killed worker is a failed trial
                    rec = _failed(name, spec, f"worker died: {type(exc).__name__}: {exc}")
                    broken = True
                append_line_atomic(trials_path(out_dir, name), json.dumps(rec))
                done[name].append(rec)
                if on_result:
                    on_result(name, rec)
            if broken:
                # the pool cannot be used again: the trials it still held are run anew
                return list(futures.values()) + pending
    return []


def summarize(records: list[dict[str, object]]) -> dict[str, object]:
    """solved/trials, median and quickest planning time, median makes/breaks of solved trials."""
    solved = [r for r in records if r.get("solved")]
    # unsolved trials count with the time they ran (the limit); crashed ones have none
    times = [float(r["time_s"]) for r in records if r.get("time_s") is not None]  # type: ignore[arg-type]
    return {
        "trials": len(records),
        "solved": len(solved),
        "median_time_s": statistics.median(times) if times else None,
        "min_time_s": min(times) if times else None,
        "median_makes": statistics.median([int(r["makes"]) for r in solved]) if solved else None,  # type: ignore[call-overload]
        "median_breaks": statistics.median([int(r["breaks"]) for r in solved]) if solved else None,  # type: ignore[call-overload]
    }
