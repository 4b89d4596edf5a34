"""Tests of `strat bench --backend ray` against a local Ray instance the module starts.

The trials are point2d (milliseconds each), so the time here is Ray's start-up. Records
must be the local pool's, field for field (bar the measured time): same JSONL, same
resume, a failed trial recorded as failed with its reason.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

ray = pytest.importorskip(
    "ray", reason="Ray is not installed (pip install 'stratcli[ray]'), so its backend is untested"
)

from stratcli.bench import (  # noqa: E402 - only once Ray is known to be importable
    RAY_TASK_OPTIONS,
    THREAD_VARS,
    read_trials,
    run_bench,
    trials_path,
)
from stratcli.check import check_plan  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
POINT2D = str(ROOT / "tasks" / "point2d.yaml")
MEASURED = ("time_s", "reference_s")  # the only fields two runs of one seed may differ in


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def lines(path: Path) -> list[dict[str, Any]]:
    text = path.read_text()
    assert text.endswith("\n")
    return [json.loads(line) for line in text.splitlines()]


def same(rec: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in rec.items() if k not in MEASURED}


def test_ray_runs_the_trials_the_pool_runs(local_ray: None, tmp_path: Path) -> None:
    calls: list[tuple[str, dict[str, Any]]] = []
    done = run_bench(
        [("point2d", POINT2D)], trials=2, workers=2, out_dir=tmp_path / "ray",
        backend="ray", on_result=lambda name, rec: calls.append((name, rec)),
    )  # fmt: skip
    pool = run_bench([("point2d", POINT2D)], trials=2, workers=1, out_dir=tmp_path / "pool")
    records = lines(trials_path(tmp_path / "ray", "point2d"))
    assert sorted(r["seed"] for r in records) == [0, 1]
    by_seed = {r["seed"]: r for r in lines(trials_path(tmp_path / "pool", "point2d"))}
    for rec in records:
        assert rec["solved"] is True and isinstance(rec["time_s"], float)
        assert rec["plan"] == f"point2d/plans/seed{rec['seed']:04d}.json"  # relative, as local
        assert same(rec) == same(by_seed[rec["seed"]])
        report = check_plan(tmp_path / "ray" / rec["plan"])
        assert report.ok, report.violations
    assert {r["seed"] for r in done["point2d"]} == {0, 1} == {r["seed"] for r in pool["point2d"]}
    assert [rec for _, rec in calls] == read_trials(trials_path(tmp_path / "ray", "point2d"))


def test_ray_resume_runs_only_the_missing_seed(local_ray: None, tmp_path: Path) -> None:
    out = tmp_path / "r"
    run_bench([("point2d", POINT2D)], trials=2, workers=0, out_dir=out, backend="ray")
    path = trials_path(out, "point2d")
    kept = [ln for ln in path.read_text().splitlines() if json.loads(ln)["seed"] != 1]
    path.write_text("\n".join(kept) + "\n")
    done = run_bench(
        [("point2d", POINT2D)], trials=3, workers=0, out_dir=out, backend="ray", resume=True
    )
    assert {r["seed"] for r in done["point2d"]} == {1, 2}
    assert sorted(r["seed"] for r in lines(path)) == [0, 1, 2]


def test_ray_failed_trial_is_recorded_with_its_reason(local_ray: None, tmp_path: Path) -> None:
    out = tmp_path / "r"
    gone = str(tmp_path / "gone.yaml")
    run_bench([("gone", gone)], trials=1, workers=0, out_dir=out, backend="ray")
    (rec,) = lines(trials_path(out, "gone"))
    assert rec["solved"] is False and rec["status"] == "failed" and rec["time_s"] is None
    assert "no such task file" in rec["reason"]


def test_ray_tasks_take_one_cpu_and_one_thread(local_ray: None) -> None:
    @ray.remote(**RAY_TASK_OPTIONS)
    def environment() -> dict[str, str | None]:
        return {var: os.environ.get(var) for var in THREAD_VARS}

    assert RAY_TASK_OPTIONS["num_cpus"] == 1 and RAY_TASK_OPTIONS["max_retries"] == 0
    assert ray.get(environment.remote()) == dict.fromkeys(THREAD_VARS, "1")
