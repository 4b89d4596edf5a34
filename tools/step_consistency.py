"""How well a plan predicts physics one step at a time, against the whole replay.

For every step of a plan between two waypoints that both hold a contact and move the
object (a push), the object is put at rest where the plan has it at the step's start,
the robot is driven along the step in `strat simulate`'s physics, and the object's end is
compared with the plan's: the step's own prediction error. `strat simulate` runs the
whole plan in one go, so there errors carry over from step to step.

    python tools/step_consistency.py PLAN [PLAN ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from stratcli.plan import load_plan, plan_model_path
from stratcli.simulate import _quat_angle_deg, _Replay, physics_of


def step_errors(path: Path) -> np.ndarray:
    """(k, 2): each push step's position [mm] and angle [deg] error, replayed alone."""
    plan = load_plan(path)
    dyn = _Replay(plan, plan_model_path(plan, path), physics_of(plan, path)).dyn
    wps = [np.array(w.qpos) for w in plan.waypoints]
    out = []
    for k in range(1, len(wps)):
        a, b = plan.waypoints[k - 1], plan.waypoints[k]
        moved = float(np.linalg.norm(dyn.pose0(wps[k])[0] - dyn.pose0(wps[k - 1])[0]))
        if not (a.active and b.active) or moved < 1e-6:
            continue
        dyn.rest_at(wps[k - 1])
        dyn.move(wps[k - 1], wps[k], True)
        pos, quat = dyn.object_pose()
        want_pos, want_quat = dyn.pose0(wps[k])
        out.append(
            (1000.0 * float(np.linalg.norm(pos - want_pos)), _quat_angle_deg(quat, want_quat))
        )
    return np.array(out).reshape(-1, 2)


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        e = step_errors(Path(arg))
        if not len(e):
            print(f"{arg}: no push steps")
            continue
        print(
            f"{arg}: {len(e)} push steps, error median {np.median(e[:, 0]):.4f} mm "
            f"{np.median(e[:, 1]):.4f} deg, largest {e[:, 0].max():.4f} mm {e[:, 1].max():.4f} deg"
        )
