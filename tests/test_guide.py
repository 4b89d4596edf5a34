"""The object's guide path: planned apart from the obstacles, spaced, and absent when the
obstacles close the way."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stratcli.guide import ObjectGuide, plan_object_path
from stratcli.scene import load_scene
from stratcli.space import StratifiedSpace

TASKS = Path(__file__).resolve().parents[1] / "tasks"


def _space(path: Path) -> StratifiedSpace:
    return StratifiedSpace(load_scene(path))


def test_guide_goes_from_start_to_goal_around_the_obstacle() -> None:
    s = _space(TASKS / "planar_push.yaml")
    clearance, spacing = 0.005, 0.03
    for seed in range(3):
        poses = plan_object_path(
            s, np.random.default_rng(seed), clearance=clearance, spacing=spacing
        )
        assert poses is not None, f"seed {seed}: no guide"
        goal = s.goal.apply(s.start_q)
        assert s.object_distances(poses[:1], s.start_q)[0] < 1e-9
        assert s.object_distances(poses[-1:], goal)[0] < 1e-9
        # the robot is left where it starts; the object keeps its clearance
        assert np.all(poses[:, s.robot_cols] == s.start_q[s.robot_cols])  # hinges, slides
        assert min(s.object_clearance(q) for q in poses) >= clearance
        steps = [
            s.object_distances(a[None, :], b)[0] for a, b in zip(poses, poses[1:], strict=False)
        ]
        assert max(steps) <= spacing + 1e-9
        # the straight way is blocked (the obstacle lies between), so the guide bends
        mid = s.object_step(s.start_q, 0.5 * s.difference(s.start_q, goal))
        assert s.object_clearance(mid) < 0.0


_WALL_XML = Path(TASKS / "planar_push.xml").read_text()


def test_no_guide_when_a_wall_closes_the_way(tmp_path: Path) -> None:
    # the same scene with the obstacle stretched over the block's whole range in y
    xml = _WALL_XML.replace('size="0.02 0.12 0.03"', 'size="0.02 1.5 0.03"')
    (tmp_path / "planar_push.xml").write_text(xml)
    task = (TASKS / "planar_push.yaml").read_text()
    (tmp_path / "wall.yaml").write_text(task)
    s = _space(tmp_path / "wall.yaml")
    poses = plan_object_path(
        s, np.random.default_rng(0), clearance=0.005, spacing=0.03, max_iter=300
    )
    assert poses is None


def test_guide_progress_advances_only_near_its_next_poses() -> None:
    s = _space(TASKS / "planar_push.yaml")
    poses = plan_object_path(s, np.random.default_rng(0), clearance=0.005, spacing=0.03)
    assert poses is not None and len(poses) > 6
    g = ObjectGuide(poses, 0.03)
    assert not g.update(s, s.start_q)  # the start is pose 0, not near pose 1
    assert g.update(s, poses[3]) and g.reached == 3
    assert not g.update(s, poses[-1])  # far beyond the next poses: no jump
    assert g.reached == 3
    rng = np.random.default_rng(0)
    picks = {int(np.argmin(s.object_distances(poses, g.next_pose(rng)))) for _ in range(20)}
    assert picks == {4, 5}


def test_guide_planned_anew_starts_where_it_is_asked_to() -> None:
    s = _space(TASKS / "planar_push.yaml")
    first = plan_object_path(s, np.random.default_rng(0), clearance=0.005, spacing=0.03)
    assert first is not None
    mid = first[len(first) // 2]
    again = plan_object_path(s, np.random.default_rng(1), clearance=0.005, spacing=0.03, start=mid)
    assert again is not None
    assert s.object_distances(again[:1], mid)[0] < 1e-9
    assert s.object_distances(again[-1:], s.goal.apply(s.start_q))[0] < 1e-9
    assert np.all(again[:, s.robot_cols] == s.start_q[s.robot_cols])


def _by_definition(s: StratifiedSpace, Q: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Object distances from the tangent differences, as the metric is defined."""
    D = s.differences(Q, q)[:, s.object_cols] * s.object_scale
    return np.sqrt(np.sum(D * D, axis=1))


def test_object_distances_are_the_object_part_of_the_metric() -> None:
    # the guide's nearest-node and steering queries take the object's columns only, and
    # a single pose pair in plain floats: the same values as the full tangent difference
    s = _space(TASKS / "planar_push.yaml")
    rng = np.random.default_rng(3)
    Q = np.array([s.random_config(rng, s.start_q) for _ in range(20)])
    q = s.random_config(rng, s.start_q)
    assert np.array_equal(s.object_distances(Q, q), _by_definition(s, Q, q))
    for row in Q:
        assert s.object_distance(row, q) == s.object_distances(row[None, :], q)[0]
    assert s.object_distance(q, q) == 0.0
