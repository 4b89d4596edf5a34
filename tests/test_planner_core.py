"""The planner core on an analytic space (tests/fake_space.py), without MuJoCo."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stratcli.planner import Planner, Status
from stratcli.tree import State, Waypoint
from tests.fake_space import FakeSpace

ROOT = Path(__file__).resolve().parent.parent


def test_the_planner_core_imports_and_plans_with_mujoco_blocked() -> None:
    code = (
        "import sys; sys.modules['mujoco'] = None\n"
        "from stratcli.planner import Planner\n"
        "from tests.fake_space import FakeSpace\n"
        "r = Planner(FakeSpace(), seed=0).solve()\n"
        "assert 'stratcli.space' not in sys.modules\n"
        "print(r.status.value)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=False
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "solved"


def _moves_object(a: Waypoint, b: Waypoint) -> bool:
    return not np.allclose(a.state.q[2:4], b.state.q[2:4])


def test_a_push_plan_moves_the_square_only_while_a_contact_is_held() -> None:
    space = FakeSpace()
    result = Planner(space, seed=3).solve()
    assert result.solved
    path = result.path
    assert np.array_equal(path[0].state.q, space.start_q)
    assert space.goal.reached(path[-1].state.q)
    assert result.stats.makes >= 1  # the disc starts apart: it must touch first
    moved = [(a, b) for a, b in zip(path, path[1:], strict=False) if _moves_object(a, b)]
    assert moved
    for a, b in moved:  # the minimum-contact rule, at both ends of every step
        assert space.supported(a.state.active) and space.supported(b.state.active)


def test_with_a_goal_margin_the_plan_ends_inside_it() -> None:
    ends = []
    for margin in (1.0, 0.3):
        space = FakeSpace()
        space.goal.margin = margin
        result = Planner(space, seed=3).solve()
        assert result.solved
        ends.append(space.goal.distance(result.path[-1].state.q))
    assert ends[1] <= 0.3 < ends[0] <= 1.0  # the search stopped on the edge without it


def test_the_same_seed_grows_the_same_tree_on_the_fake() -> None:
    a = Planner(FakeSpace(), seed=5).solve()
    b = Planner(FakeSpace(), seed=5).solve()
    assert (a.stats.nodes, a.stats.evaluations, a.stats.moves) == (
        b.stats.nodes,
        b.stats.evaluations,
        b.stats.moves,
    )


def _planner_at(space: FakeSpace, q: tuple[float, ...]) -> Planner:
    planner = Planner(space, seed=0)
    planner._add(-1, (Waypoint(space.state_at(np.array(q)), "start"),))
    return planner


def test_an_extension_makes_first_then_moves_within() -> None:
    """A target holding the contact, its gap within reach: make, then move within the
    stratum made (the square stays where it is: no touch, no push)."""
    space = FakeSpace()
    planner = _planner_at(space, (-0.16, 0.0, 0.0, 0.0))  # 1 cm from the square's face
    target = np.array([-0.16, 0.3, 0.0, 0.0])
    planner._extend(0, target, (0,))
    assert space.calls == ["make", "within"]
    assert planner.states[-1].active == (0,)


def test_an_extension_breaks_when_it_cannot_move_within() -> None:
    """Holding the contact, a target the push cannot go toward (a pull) and whose set
    holds nothing: within fails, so the contact is let go."""
    space = FakeSpace()
    planner = _planner_at(space, (-0.1505, 0.0, 0.0, 0.0))
    assert planner.states[0].active == (0,)
    target = np.array([-0.8, 0.0, -0.5, 0.0])  # the square drawn back toward the disc
    planner._extend(0, target, ())
    assert "break" in space.calls
    assert space.calls.index("push") < space.calls.index("break")
    assert any(s.active == () for s in planner.states[1:])


def test_a_move_that_closes_a_contact_adds_a_node_labelled_with_it() -> None:
    """Relabelling: the free move's last waypoint touched the square, so the node at the
    segment's end holds the contact."""
    space = FakeSpace()
    planner = _planner_at(space, (-0.4, 0.0, 0.0, 0.0))
    target = np.array([0.0, 0.0, 0.0, 0.0])  # the disc's centre inside the square
    planner._extend(0, target, ())
    assert planner.states[-1].active == (0,)
    assert space.calls[0] == "within"


def test_a_node_that_cannot_move_the_object_touches_it_first() -> None:
    """The minimum-contact rule: with no contact held, a target that moves the square
    is not pushed toward from the free node; the planner touches first."""
    space = FakeSpace()
    planner = _planner_at(space, (-0.3, 0.0, 0.0, 0.0))
    target = np.array([-0.3, 0.0, 0.2, 0.0])
    planner._extend(0, target, ())
    assert space.calls == ["within", "make", "push"]  # approach, touch, then push
    pushed = [
        (planner.states[planner.tree.parent[k]], planner.states[k])
        for k in range(1, len(planner.states))
        if not np.allclose(planner.states[k].q[2:4], 0.0)
    ]
    for a, b in pushed:
        assert space.supported(a.active) and space.supported(b.active)


def test_restarts_discard_a_tree_that_grew_too_far() -> None:
    cfg = FakeSpace().cfg.model_copy(update={"restart_nodes": 8, "time_limit": 1.0})
    space = FakeSpace(cfg=cfg, pushable=False)
    result = Planner(space, seed=1).solve()
    assert result.status is Status.TIME_LIMIT
    assert result.stats.restarts >= 1
    assert result.stats.nodes < 8
    assert np.array_equal(result.path[0].state.q, space.start_q)


def test_a_tree_that_stops_coming_closer_is_restarted_at_a_doubling_floor() -> None:
    """planner.restart_stall: the square cannot be pushed, so no tree comes closer to the
    goal than its root; each is discarded once it holds the floor of nodes, which doubles
    at each restart (3, 6, 12, ...), so a task that needs a large tree still grows one."""
    cfg = FakeSpace().cfg.model_copy(
        update={"restart_stall": 2.0, "restart_floor": 3, "time_limit": 2.0}
    )
    space = FakeSpace(cfg=cfg, pushable=False)
    planner = Planner(space, seed=1)
    sizes: list[int] = []
    new_tree = planner._new_tree

    def discard() -> None:
        sizes.append(len(planner.tree.states))
        new_tree()

    planner._new_tree = discard  # type: ignore[method-assign]
    result = planner.solve()
    assert result.status is Status.TIME_LIMIT
    discarded = sizes
    assert len(discarded) >= 2 and result.stats.restarts == len(discarded)
    for k, n in enumerate(discarded):
        assert 3 * 2**k <= n < 3 * 2**k + 8, discarded  # an extension may add several


def test_a_tree_counts_as_coming_closer_only_by_a_step_of_the_start_distance() -> None:
    """planner.restart_stall measures progress in steps of 1 % of the start's goal
    distance: near the goal a node a few per cent closer than the closest, but by less
    than that step, does not reset the stall (a creeping tree is still restarted)."""
    space = FakeSpace()
    planner = _planner_at(space, (-0.4, 0.0, 0.0, 0.0))
    start = space.goal.distance(space.start_q)
    assert planner._closer_step == pytest.approx(0.01 * start)

    def node_at(gd: float) -> None:
        # a node whose square lies gd tolerances from the goal, along x
        q = space.start_q.copy()
        q[2:4] = space.goal.at + np.array([gd * space.goal.tol, 0.0])
        planner._add(0, (Waypoint(State(q, ()), "free"),))

    node_at(0.2 * start)
    at = planner._closer_at
    node_at(0.2 * start - 0.5 * planner._closer_step)  # 2.5 % closer, half a step
    assert planner._closer_at == at
    node_at(0.2 * start - 1.5 * planner._closer_step)
    assert planner._closer_at == len(planner.goal_dist) > at


def test_a_state_already_in_the_tree_is_not_added_again() -> None:
    space = FakeSpace()
    planner = _planner_at(space, (-0.4, 0.0, 0.0, 0.0))
    wp = (Waypoint(State(np.array([-0.3, 0.0, 0.0, 0.0]), ()), "free"),)
    k = planner._add(0, wp)
    assert planner._add(0, wp) == k
    assert len(planner.states) == 2
