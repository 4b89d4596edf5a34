"""Benchmark trials: one seed per worker process capped to one thread, appended as JSONL."""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import os
import platform
import statistics
import subprocess
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stratcli import __version__
from stratcli.errors import StratError
from stratcli.fileio import append_line_atomic, check_writable
from stratcli.perturb import PERTURBED, perturbed_label
from stratcli.plan import check_outputs, scene_file_name

__all__ = [
    "TrialSpec", "run_trial", "run_bench", "check_bench", "check_backend", "read_trials",
    "trials_path", "summarize", "machine", "perturbed_label", "PERTURBED", "THREAD_VARS",
    "BACKENDS", "RAY_TASK_OPTIONS",
]  # fmt: skip

THREAD_VARS = (
    "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
    "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
)  # fmt: skip
BACKENDS = ("local", "ray")  # a process pool on this machine; Ray tasks on a Ray cluster
# one CPU per trial, thread caps in the worker's environment before numpy loads, no retry
RAY_TASK_OPTIONS: dict[str, Any] = {
    "num_cpus": 1,
    "max_retries": 0,
    "runtime_env": {"env_vars": dict.fromkeys(THREAD_VARS, "1")},
}


@dataclass(frozen=True)
class TrialSpec:
    """One trial: a task file and a seed, with where its results go."""

    task: str
    seed: int
    out_dir: str  # results root: <out_dir>/<task name>/trials.jsonl and plans/
    time_limit: float | None = None
    simulate: bool = True  # replay a solved plan under MuJoCo dynamics (`strat simulate`)
    perturb: bool = False  # ... and again under each perturbed physics of `PERTURBED`


# the plan stats each trial record carries beside its time
_RECORD_STATS = ("makes", "breaks", "nodes", "path_length", "strata_visited", "goal_distance")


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


def _spawn() -> multiprocessing.context.SpawnContext:
    """Workers start fresh (spawn, not fork) with the thread caps already in their
    environment, so BLAS and OpenMP read them when they load."""
    for var in THREAD_VARS:
        os.environ[var] = "1"
    return multiprocessing.get_context("spawn")


def _cap_threads() -> None:
    for var in THREAD_VARS:
        os.environ[var] = "1"
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:
        pass


def run_trial(spec: TrialSpec) -> dict[str, object]:
    """Plan one seed in this process and return its JSONL record.

    The time is planning wall time after the model is loaded. Just before planning the
    worker times the fixed reference workload (`stratcli.reference`, `reference_s`): the
    machine's speed drifts, and time_s / reference_s compares across benches. A failure
    of the trial is returned as an unsolved record with its reason, never raised.
    """
    _cap_threads()
    from stratcli.errors import StratError
    from stratcli.plan import save_plan
    from stratcli.reference import reference_time
    from stratcli.scene import load_scene
    from stratcli.solve import default_plan_path, plan_scene, to_plan

    record: dict[str, object] = {"task": Path(spec.task).stem, "seed": spec.seed}
    try:
        scene = load_scene(spec.task)
        record["task"] = scene.name
        record["reference_s"] = reference_time()
        result = plan_scene(scene, seed=spec.seed, time_limit=spec.time_limit)
        path = default_plan_path(scene, spec.seed, Path(spec.out_dir))
        plan = to_plan(scene, result, seed=spec.seed, plan_path=path)
        save_plan(plan, path, scene.xml, scene.assets)
        stats = plan.stats.to_dict()  # the plan's own counts, so the two never disagree
        record.update(
            solved=result.solved,
            status=result.status.value,
            time_s=result.stats.planning_time_s,  # measured, so not in the plan file
            **{k: stats[k] for k in _RECORD_STATS},
            plan=path.relative_to(spec.out_dir).as_posix()
            if path.is_relative_to(spec.out_dir)
            else str(path),
            n=int(scene.model.nv - len(scene.locked_dofs)),
            pairs=len(scene.pairs),
            faults=result.stats.faults,  # rejected projections by reason (not in the plan)
            restarts=result.stats.restarts,  # trees discarded for fresh ones
            evaluations=result.stats.evaluations,  # the search's work, free of machine drift
        )
        if spec.simulate and result.solved and scene.passive_joints:
            record.update(_replays(path, perturb=spec.perturb))
    except StratError as exc:
        record.update(solved=False, status="failed", time_s=None, reason=str(exc))
    except Exception as exc:  # noqa: BLE001 - a crashing trial is a failed trial, with its reason
        record.update(
            solved=False, status="failed", time_s=None, reason=f"{type(exc).__name__}: {exc}"
        )
    record.update(machine=machine(), version=__version__, commit=_git_commit())
    return record


def _replays(plan_path: Path, *, perturb: bool) -> dict[str, object]:
    """The replay of a saved plan in physics, as trial record fields: `executes` and its
    errors under the task's physics and, with `perturb`, `executes_<name>` for each of
    `PERTURBED`. A replay that cannot run is recorded with its reason, not raised."""
    from stratcli.simulate import simulate_file

    try:
        nominal = simulate_file(plan_path)
    except StratError as exc:
        return {"executes": None, "simulate_reason": str(exc)}
    out: dict[str, object] = {
        "executes": nominal.executes,
        "sim_position_error": nominal.position_error,
        "sim_angle_error_deg": nominal.angle_error_deg,
        "sim_max_deviation": nominal.max_deviation,
        "sim_first_off_waypoint": nominal.first_off_waypoint,
        "sim_unstable_at": nominal.unstable_at,
        "sim_turn_growth": nominal.turn_growth,
        "sim_max_robot_lag": nominal.max_robot_lag,
        "sim_robot_lag_first_off": nominal.robot_lag_first_off,
        "sim_off_by_motion": nominal.to_dict()["off_by_motion"],
    }
    for name, (support, contact, keys) in PERTURBED.items() if perturb else ():
        replay = simulate_file(
            plan_path, support_scale=support, contact_scale=contact, physics=keys
        )
        out[f"executes_{name}"] = replay.executes
    return out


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


def check_bench(tasks: Iterable[tuple[str, str]], out_dir: Path) -> None:
    """Refuse, before any trial runs, tasks that share a name or results that cannot be written.

    Results are kept by task name (<out_dir>/<name>/), so two task files with one name
    would mix their trials and overwrite each other's plans.

    Args:
        tasks: (task name, task YAML path) pairs.
        out_dir: results root.

    Raises:
        StratError: naming both files of a shared name, or the path that cannot be written.
    """
    seen: dict[str, str] = {}
    for name, path in tasks:
        if name in seen:
            if Path(seen[name]).resolve() == Path(path).resolve():
                raise StratError(f"the task file {path} is given twice")
            raise StratError(
                f"the task files {seen[name]} and {path} both have `name: {name}`; results "
                f"are kept by name ({out_dir / name}), so give each task its own name"
            )
        seen[name] = path
    check_writable(out_dir, folder=True, what="results folder")
    for name in seen:
        check_writable(trials_path(out_dir, name), what="trials file")
        check_writable(out_dir / name / "plans", folder=True, what="plans folder")
        check_outputs(out_dir / name / "plans", scene_file_name(name))


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise StratError(
            f"--backend ray needs Ray, which cannot be imported here ({exc}): install it with "
            "`pip install 'stratcli[ray]'`, or leave out --backend to run on this machine's "
            "process pool"
        ) from None
    return ray


def check_backend(backend: str, address: str | None = None) -> None:
    """Refuse, before any trial runs, an unknown backend, or Ray where it is not installed.

    Args:
        backend: "local" (a process pool) or "ray" (Ray tasks).
        address: The Ray cluster to connect to; only with backend "ray".

    Raises:
        StratError: Naming the valid backends, or how to install Ray.
    """
    if backend not in BACKENDS:
        raise StratError(f"--backend must be one of {', '.join(BACKENDS)}, found {backend!r}")
    if address is not None and backend != "ray":
        raise StratError(f"--address {address} names a Ray cluster, which only --backend ray uses")
    if backend == "ray":
        _import_ray()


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
    backend: str = "local",
    address: str | None = None,
    simulate: bool = True,
    perturb: bool = False,
) -> dict[str, list[dict[str, object]]]:
    """Run `trials` seeds of each (task name, task path) and append each record at once.

    A worker that dies (killed, out of memory) breaks its whole pool; the trials that were
    running beside it are run again, one at a time, so that only the trial whose own
    worker dies is recorded as failed. With backend "ray" each trial is one Ray task
    (see `_run_ray`), and the records are appended here, by the caller, exactly as the
    pool's are.

    Args:
        tasks: (task name, task YAML path) pairs.
        trials: seeds per task: seed_base .. seed_base + trials - 1.
        workers: worker processes.
        out_dir: results root.
        seed_base: first seed.
        time_limit: per-trial planning limit [s] (default: each task's own).
        resume: run only the seeds missing from each task's trials.jsonl.
        on_result: called with (task name, record) as each trial finishes.
        backend: "local" (a process pool of `workers`) or "ray" (Ray tasks, at most
            `workers` in flight; 0 for no cap: Ray runs one per CPU of the cluster).
        address: The Ray cluster (e.g. "auto", "ray://head:10001"); None connects to the
            one RAY_ADDRESS names, else starts a local Ray instance for the run. Ignored
            when Ray is already initialised in this process.
        simulate: replay each solved plan under MuJoCo dynamics (`strat simulate`) and
            record `executes` with its errors.
        perturb: replay it also under each perturbation of `PERTURBED`.

    Raises:
        StratError: see `check_bench` and `check_backend`, or the Ray cluster cannot be
            reached; nothing has run then.
    """
    tasks = list(tasks)
    check_backend(backend, address)
    check_bench(tasks, out_dir)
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
                spec = TrialSpec(str(path), s, str(out_dir), time_limit, simulate, perturb)
                todo.append((name, spec))

    def record(item: tuple[str, TrialSpec], rec: dict[str, object]) -> None:
        name = item[0]
        append_line_atomic(trials_path(out_dir, name), json.dumps(rec))
        done[name].append(rec)
        if on_result:
            on_result(name, rec)

    if backend == "ray":
        _run_ray(todo, workers, address, record)
        return done
    pending = list(todo)
    while pending:
        lost, pending = _run_pool(pending, max(1, workers), record)
        if len(lost) == 1:  # it was alone: its own worker died
            ((item, exc),) = lost
            record(item, _died(item, exc))
        else:  # any of them may have been the one: each runs again, alone
            for item, _ in lost:
                record(item, _run_alone(item))
    return done


_Item = tuple[str, TrialSpec]
_Record = Callable[[_Item, dict[str, object]], None]


def _died(item: _Item, exc: BaseException) -> dict[str, object]:
    name, spec = item
    return {
        "task": name, "seed": spec.seed, "solved": False, "status": "failed", "time_s": None,
        "reason": f"worker died: {type(exc).__name__}: {exc}", "machine": machine(),
        "version": __version__, "commit": _git_commit(),
    }  # fmt: skip


def _run_pool(
    pending: list[_Item], workers: int, record: _Record
) -> tuple[list[tuple[_Item, BaseException]], list[_Item]]:
    """Run trials in one pool until they are done or a dead worker breaks it.

    Returns:
        The trials the broken pool held (with its error) and those it had not started;
        both empty when every trial finished.
    """
    with ProcessPoolExecutor(max_workers=workers, mp_context=_spawn()) as pool:
        futures: dict[Future[dict[str, object]], _Item] = {}
        while pending or futures:
            while pending and len(futures) < workers:
                item = pending.pop(0)
                futures[pool.submit(run_trial, item[1])] = item
            finished, _ = wait(list(futures), return_when=FIRST_COMPLETED)
            if any(isinstance(f.exception(), BrokenProcessPool) for f in finished):
                # the pool fails every future it holds at once: those that finished first
                # are kept, the rest cannot tell whose worker died
                wait(list(futures))
                lost = []
                for fut, item in futures.items():
                    exc = fut.exception()
                    if exc is None:
                        record(item, fut.result())
                    else:
                        lost.append((item, exc))
                return lost, pending
            for fut in finished:
                item = futures.pop(fut)
                exc = fut.exception()
                record(item, fut.result() if exc is None else _died(item, exc))
    return [], []


def _run_alone(item: _Item) -> dict[str, object]:
    """Run one trial in a pool of its own: if its worker dies, it was this trial's."""
    with ProcessPoolExecutor(max_workers=1, mp_context=_spawn()) as pool:
        fut = pool.submit(run_trial, item[1])
        exc = fut.exception()
        return fut.result() if exc is None else _died(item, exc)


def _absolute(spec: TrialSpec) -> TrialSpec:
    """The trial with absolute paths: a Ray worker's working directory is not ours."""
    return TrialSpec(
        str(Path(spec.task).absolute()), spec.seed, str(Path(spec.out_dir).absolute()),
        spec.time_limit, spec.simulate, spec.perturb,
    )  # fmt: skip


def _ray_failed(item: _Item, exc: BaseException) -> dict[str, object]:
    rec = _died(item, exc)
    first = next((ln.strip() for ln in str(exc).splitlines() if ln.strip()), "")
    rec["reason"] = f"Ray task failed: {type(exc).__name__}: {first}"
    return rec


def _run_ray(pending: list[_Item], workers: int, address: str | None, record: _Record) -> None:
    """Run trials as Ray tasks and record each as it finishes, in the order they finish.

    Each task asks for one CPU and runs `run_trial` in a worker whose thread caps
    (THREAD_VARS) are in its environment from the start, as the pool's spawned workers'
    are. A task is never retried: one whose worker dies, or that Ray loses, is recorded as
    failed with Ray's reason. Task files and the results folder are passed as absolute
    paths, so a cluster's nodes must see them at the same paths (a shared filesystem).
    """
    ray = _import_ray()
    started = not ray.is_initialized()
    if started:
        import logging

        try:
            ray.init(
                address=address, include_dashboard=False, log_to_driver=False,
                logging_level=logging.WARNING,
            )  # fmt: skip
        except Exception as exc:  # noqa: BLE001 - Ray raises ConnectionError, RuntimeError, ...
            where = f"the Ray cluster at {address}" if address else "a local Ray instance"
            raise StratError(
                f"cannot start or reach {where}: {' '.join(str(exc).split())}; start one with "
                "`ray start --head`, or leave out --address to start a local one"
            ) from None
    trial = ray.remote(**RAY_TASK_OPTIONS)(run_trial)
    cap = workers if workers > 0 else len(pending)
    queue = list(pending)
    running: dict[Any, _Item] = {}
    try:
        while queue or running:
            while queue and len(running) < cap:
                item = queue.pop(0)
                running[trial.remote(_absolute(item[1]))] = item
            finished, _ = ray.wait(list(running), num_returns=1)
            for ref in finished:
                item = running.pop(ref)
                try:
                    rec = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - the worker died, or Ray lost the task
                    rec = _ray_failed(item, exc)
                record(item, rec)
    finally:
        for ref in running:  # interrupted: the unfinished trials stay missing, for --resume
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


def summarize(records: list[dict[str, object]]) -> dict[str, object]:
    """solved/trials; the planning time's median, quickest, slowest, 90th percentile and
    mean (over every trial with a time, an unsolved one at the time it ran: its limit)
    and its mean over solved trials; median makes/breaks of solved trials; and how many
    solved plans were replayed in physics and executed (nominal, then each perturbation)."""
    solved = [r for r in records if r.get("solved")]
    # unsolved trials count with the time they ran (the limit); crashed ones have none
    times = [float(r["time_s"]) for r in records if r.get("time_s") is not None]  # type: ignore[arg-type]
    solved_times = [float(r["time_s"]) for r in solved if r.get("time_s") is not None]  # type: ignore[arg-type]
    replayed = [r for r in solved if r.get("executes") is not None]
    out: dict[str, object] = {
        "trials": len(records),
        "solved": len(solved),
        "median_time_s": statistics.median(times) if times else None,
        "min_time_s": min(times) if times else None,
        "max_time_s": max(times) if times else None,
        "p90_time_s": _percentile(times, 0.9) if times else None,
        "mean_time_s": statistics.fmean(times) if times else None,
        "mean_solved_time_s": statistics.fmean(solved_times) if solved_times else None,
        "median_makes": statistics.median([int(r["makes"]) for r in solved]) if solved else None,  # type: ignore[call-overload]
        "median_breaks": statistics.median([int(r["breaks"]) for r in solved]) if solved else None,  # type: ignore[call-overload]
        "simulated": len(replayed),
        "executes": sum(1 for r in replayed if r.get("executes")),
    }
    for name in PERTURBED:
        key = f"executes_{name}"
        done = [r for r in replayed if r.get(key) is not None]
        if done:
            out[key] = (sum(1 for r in done if r.get(key)), len(done))
    return out


def _percentile(values: list[float], q: float) -> float:
    """The q-quantile by linear interpolation between order statistics (numpy's default)."""
    xs = sorted(values)
    pos = q * (len(xs) - 1)
    lo = int(pos)
    hi = min(lo + 1, len(xs) - 1)
    return xs[lo] + (xs[hi] - xs[lo]) * (pos - lo)
