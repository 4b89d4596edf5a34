"""Tests of `stratcli.turn_growth`: G of a plan's one-point pushes, against hand-computed
cases on test_simulate's block (10 x 5 cm, pushed at the centre of its -x face)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_render_replay import ENV, block_plan
from typer.testing import CliRunner

from stratcli.cli import app
from stratcli.simulate import simulate_file
from stratcli.support import GRID, INSET

A, B = 0.05, 0.025  # the block's half length and width [m]


def radius() -> float:
    """The limit surface's radius by hand: the mean distance of the replay's grid of feet."""
    us = np.linspace(-1.0, 1.0, GRID) * (A - INSET)
    vs = np.linspace(-1.0, 1.0, GRID) * (B - INSET)
    return float(np.mean([math.hypot(u, v) for u in us for v in vs]))


@pytest.mark.parametrize("dist", [0.1, 0.04, -0.05])
def test_a_push_toward_the_centre_grows_a_turn_error_and_a_pull_shrinks_it(
    tmp_path: Path, dist: float
) -> None:
    # the centre moves dist along the line from the contact (-A, 0) to it: G = dist A / (c^2 + A^2)
    replay = simulate_file(block_plan(tmp_path, dist))
    want = dist * A / (radius() ** 2 + A**2)
    assert replay.turn_growth == pytest.approx(want, rel=1e-6)


def test_a_plan_that_holds_the_object_still_adds_nothing(tmp_path: Path) -> None:
    replay = simulate_file(block_plan(tmp_path, 0.0))
    assert replay.turn_growth == 0.0


def test_simulate_says_how_far_one_point_pushes_can_grow_a_turn_error(tmp_path: Path) -> None:
    path = block_plan(tmp_path, 0.1)
    out = CliRunner().invoke(app, ["simulate", str(path)], env=ENV).output
    g = 0.1 * A / (radius() ** 2 + A**2)
    assert f"can grow an error in the object's turn {math.exp(g):.3g} times (G = {g:.2f}" in out
