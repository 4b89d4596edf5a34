"""`mechanics: simulated`: a push step in the replay's own physics (stratcli.rollout)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from stratcli.rollout import Rollout
from stratcli.scene import load_scene
from stratcli.space import StratifiedSpace

# A disc pusher on x, y and a 10 x 5 x 5 cm, 0.5 kg block on x, y, yaw.
BLOCK = """
<mujoco>
  <worldbody>
    <body name="pusher" pos="0 0 0.011">
      <joint name="px" type="slide" axis="1 0 0" range="-0.5 0.5"/>
      <joint name="py" type="slide" axis="0 1 0" range="-0.5 0.5"/>
      <geom name="pusher" type="sphere" size="0.01"/>
    </body>
    <body name="block" pos="0 0 0.025">
      <joint name="bx" type="slide" axis="1 0 0" range="-0.5 0.5"/>
      <joint name="by" type="slide" axis="0 1 0" range="-0.5 0.5"/>
      <joint name="byaw" type="hinge" axis="0 0 1"/>
      <geom name="block" type="box" size="0.05 0.025 0.025" mass="0.5"/>
    </body>
  </worldbody>
</mujoco>
"""
TASK = """
name: straight_push
model:
  mjcf: block.xml
passive: [bx, by, byaw]
pairs:
  - {name: push, body1: pusher, body2: block, cone_deg: 45, support: true}
start:
  qpos: {px: -0.2, py: 0.0, bx: 0.0, by: 0.0, byaw: 0.0}
goal:
  se2: {joints: [bx, by, byaw], x: 0.08, y: 0.0, yaw_deg: 0, pos_tol: 0.02, yaw_tol_deg: 10}
planner:
  mechanics: MECHANICS
  step: 0.01
physics:
  contact_friction: 1.0
  speed: 0.05
"""
TOUCH = -0.0605  # the pusher's x touching the -x face (0.5 mm gap)


def _task(tmp_path: Path, mechanics: str = "simulated") -> Path:
    (tmp_path / "block.xml").write_text(BLOCK)
    path = tmp_path / "push.yaml"
    path.write_text(TASK.replace("MECHANICS", mechanics))
    return path


def _q(px: float, py: float, bx: float = 0.0, by: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    return np.array([px, py, bx, by, yaw])


def test_a_centred_push_moves_the_block_straight(tmp_path: Path) -> None:
    rollout = Rollout(load_scene(_task(tmp_path)))
    out = rollout.push(_q(TOUCH, 0.0), _q(TOUCH + 0.02, 0.0))
    assert out is not None
    assert out[2] == pytest.approx(0.0195, abs=0.001)  # the 0.5 mm gap closes first
    assert abs(out[3]) < 1e-6 and abs(out[4]) < 1e-5
    assert np.array_equal(out[:2], [TOUCH + 0.02, 0.0])  # the robot where it was driven


def test_an_off_centre_push_turns_the_block_away_from_the_pusher(tmp_path: Path) -> None:
    rollout = Rollout(load_scene(_task(tmp_path)))
    out = rollout.push(_q(TOUCH, 0.015), _q(TOUCH + 0.02, 0.015))
    assert out is not None
    assert out[4] < -math.radians(1.0)  # pushed above its centre line: it turns clockwise


def test_the_planar_coordinates_read_back_put_the_block_where_physics_has_it(
    tmp_path: Path,
) -> None:
    rollout = Rollout(load_scene(_task(tmp_path)))
    out = rollout.push(_q(TOUCH, 0.015), _q(TOUCH + 0.03, 0.01))
    assert out is not None
    pos, quat = rollout.dyn.object_pose()
    want_pos, want_quat = rollout.dyn.pose0(out)
    assert np.allclose(pos[:2], want_pos[:2], atol=1e-9)
    assert abs(abs(float(np.dot(quat, want_quat))) - 1.0) < 1e-6  # tilt aside, the same heading


def test_a_simulated_push_follows_physics_step_by_step(tmp_path: Path) -> None:
    """Every waypoint of a simulated push is where physics takes the block from the one
    before; the kinematic push, the same ask, moves it otherwise."""
    space = StratifiedSpace(load_scene(_task(tmp_path)))
    assert space.rollout is not None
    start = space.state_at(_q(TOUCH, 0.012))
    assert start.active == (0,)
    target = _q(0.0, 0.0, 0.06, 0.0, 0.0)
    seg = space.within(start, target, max_steps=6, drive_object=True)
    assert len(seg.waypoints) >= 3
    check = Rollout(space.scene)
    q = start.q
    for wp in seg.waypoints:
        again = check.push(q, wp.state.q)
        assert again is not None
        if np.array_equal(wp.state.q[2:], q[2:]):
            # the contact backed off, the block held still: physics leaves it within 5e-5
            assert np.allclose(again, wp.state.q, atol=5e-5)
        else:
            assert np.allclose(again, wp.state.q, atol=1e-9)
        q = wp.state.q
    assert space.gaps(seg.waypoints[-1].state.q)[0] > 0.0  # not left pressed into it
    (tmp_path / "k").mkdir()
    kinematic = StratifiedSpace(load_scene(_task(tmp_path / "k", "kinematic")))
    seg_k = kinematic.within(kinematic.state_at(start.q), target, max_steps=6, drive_object=True)
    assert seg_k.waypoints
    assert not np.allclose(seg_k.waypoints[0].state.q, seg.waypoints[0].state.q, atol=1e-4)


def test_a_task_the_replay_cannot_take_is_refused_naming_the_key(tmp_path: Path) -> None:
    """No passive object (point2d): there is nothing for physics to move."""
    import yaml

    from stratcli.errors import PlanningError

    root = Path(__file__).resolve().parents[1] / "tasks"
    task = yaml.safe_load((root / "point2d.yaml").read_text())
    task["model"]["mjcf"] = str(root / task["model"]["mjcf"])
    task["planner"]["mechanics"] = "simulated"
    path = tmp_path / "point2d_simulated.yaml"
    path.write_text(yaml.safe_dump(task))
    with pytest.raises(PlanningError, match="planner.mechanics: simulated .* no passive joints"):
        StratifiedSpace(load_scene(path))
