"""Shared fixtures: the example tasks folder and an offline Menagerie where one is set."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"


@pytest.fixture(scope="session")
def tasks_dir() -> Path:
    return TASKS


@pytest.fixture(scope="session")
def gl() -> str:
    """The OpenGL backend that draws here; a test that asks for it is skipped, with the
    reason, where none does."""
    from stratcli.errors import StratError
    from stratcli.gl import gl_backend

    try:
        return gl_backend()
    except StratError as exc:
        pytest.skip(f"no OpenGL backend renders here, so nothing can be drawn: {exc}")
