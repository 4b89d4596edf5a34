"""Shared fixtures: the example tasks folder and an offline Menagerie where one is set."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"


@pytest.fixture(scope="session")
def tasks_dir() -> Path:
    return TASKS
