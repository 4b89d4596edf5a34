"""Free paths of the robot alone round the object (`stratcli.connect`), on the planar push."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stratcli.scene import load_scene
from stratcli.space import StratifiedSpace

TASKS = Path(__file__).resolve().parents[1] / "tasks"


@pytest.fixture(scope="module")
def push() -> StratifiedSpace:
    return StratifiedSpace(load_scene(TASKS / "planar_push.yaml"))


def _at(space: StratifiedSpace, **coords: float) -> np.ndarray:
    q = space.start_q.copy()
    for name, value in coords.items():
        q[space.model.jnt_qposadr[space.model.joint(name).id]] = value
    return q


def _densely_free(space: StratifiedSpace, path: list[np.ndarray], keep_off: np.ndarray) -> float:
    """The smallest gap of `keep_off` along the polyline, sampled every millimetre."""
    worst = np.inf
    for a, b in zip(path, path[1:], strict=False):
        d = space.difference(a, b)
        n = max(2, int(np.linalg.norm(d) / 1e-3))
        for t in np.linspace(0.0, 1.0, n):
            phi = space.gaps(space.geo.integrate(a, t * d))
            worst = min(worst, float(np.min(phi[keep_off])))
    return worst


def test_a_path_round_the_block_keeps_off_it(push: StratifiedSpace) -> None:
    # the pusher from the block's left to its right: the straight line runs through it
    q0 = _at(push, pusher_x=-0.15, pusher_y=0.0)
    q1 = _at(push, pusher_x=0.12, pusher_y=0.0)
    keep_off = push.proj.apart | push.support
    straight = _densely_free(push, [q0, q1], keep_off)
    assert straight < 0.0  # blocked: the test means something
    corners = push.free_path(np.random.default_rng(0), q0, q1)
    assert corners is not None and len(corners) >= 2
    assert np.array_equal(corners[-1], q1)
    worst = _densely_free(push, [q0, *corners], keep_off)
    # the lever bound keeps every gap above the margin between evaluations; the dense
    # sampling may fall below it by rounding only
    assert worst > 0.0, worst
    # the object stays where it is
    for c in corners:
        assert np.allclose(push.with_object_of(c, q0), c)


def test_a_free_straight_line_is_its_own_path(push: StratifiedSpace) -> None:
    q0 = _at(push, pusher_x=-0.15, pusher_y=0.1)
    q1 = _at(push, pusher_x=-0.15, pusher_y=0.2)
    corners = push.free_path(np.random.default_rng(0), q0, q1)
    assert corners is not None and len(corners) == 1
    assert np.array_equal(corners[0], q1)


def test_an_end_inside_the_object_has_no_path(push: StratifiedSpace) -> None:
    q0 = _at(push, pusher_x=-0.15, pusher_y=0.0)
    q1 = _at(push, pusher_x=0.0, pusher_y=0.0)  # the pusher's centre in the block's
    assert push.free_path(np.random.default_rng(0), q0, q1) is None
