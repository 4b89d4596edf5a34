"""The Franka T-block task (Menagerie): composition, pairs, and gradients against FD."""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np
import pytest

from stratcli.scene import load_scene
from stratcli.space import StratifiedSpace

TASK = Path(__file__).resolve().parents[1] / "tasks" / "tblock.yaml"

pytestmark = pytest.mark.skipif(
    not os.environ.get("MENAGERIE_ROOT"),
    reason="MENAGERIE_ROOT is unset: point it at a local mujoco_menagerie copy",
)


@pytest.fixture(scope="module")
def space() -> StratifiedSpace:
    return StratifiedSpace(load_scene(TASK))


def test_composed_model(space: StratifiedSpace) -> None:
    scene = space.scene
    m = scene.model
    assert space.n == 10  # 7 arm joints + the block's x, y, yaw
    assert scene.passive_joints == ("tblock_x", "tblock_y", "tblock_yaw")
    assert set(scene.locked_joints) == {"finger_joint1", "finger_joint2"}
    locked_q = [m.jnt_qposadr[m.joint(j).id] for j in scene.locked_joints]
    assert np.allclose(scene.start_qpos[locked_q], 0.0)
    contact = {p.body1 for p in scene.pairs if p.contact and p.body2 == "tblock"}
    assert contact == {f"link{i}" for i in range(1, 8)} | {"hand", "left_finger", "right_finger"}
    assert all(p.support for p in scene.pairs if p.contact)
    apart = [(p.body1, p.body2) for p in scene.pairs if not p.contact]
    assert ("tblock", "obstacle_a") in apart and ("tblock", "obstacle_b") in apart
    assert ("hand", "table") in apart
    assert len(scene.pairs) == 36
    assert space.in_collision(scene.start_qpos) == []


def test_robot_block_gradients_match_finite_differences(space: StratifiedSpace) -> None:
    """Mesh collision geoms (convex hulls): a looser tolerance, 2e-2 relative, is stated."""
    rng = np.random.default_rng(0)
    geo, m = space.geo, space.model
    pairs = [i for i, p in enumerate(space.pairs) if p.contact]
    checked = 0
    for k in range(40):
        # a configuration near a robot–block contact: touch it, then move a little off
        i = pairs[k % len(pairs)]
        pr = space.project(space.perturb(rng, space.start_q, 0.3), (i,), object_free=False)
        if not pr.converged:
            continue
        q = space.perturb(rng, pr.q, 0.01)
        geo.set_qpos(q)
        if geo.evaluate()[i] >= geo.cutoff:
            continue
        g = geo.gradient(i)
        fd = np.zeros(m.nv)
        for dof in space.all_cols:
            for sgn in (1.0, -1.0):
                dq = np.zeros(m.nv)
                dq[dof] = sgn * 1e-6
                qq = q.copy()
                mujoco.mj_integratePos(m, qq, dq, 1.0)
                geo.set_qpos(qq)
                fd[dof] += sgn * geo.evaluate()[i] / 2e-6
        err = np.linalg.norm(g[space.all_cols] - fd[space.all_cols])
        assert err <= 2e-2 * max(1.0, np.linalg.norm(fd)), (space.pairs[i].name, g, fd)
        checked += 1
    assert checked >= 5
