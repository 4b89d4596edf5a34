"""How much a planar plan's one-point pushes amplify an error in the object's turn.

Pushed at one sticking point p, an object whose limit surface has radius c about its
centre of friction o turns, when turned by d about p, on at
d(omega)/d(d) = (o - p) . v_o / (c^2 + |p - o|^2), v_o the centre's velocity: a push
toward the centre is unstable, one across it neutral. Summed over a plan's push steps
held at one point, G = sum (o - p) . dv_o / (c^2 + |p - o|^2): open loop, an error in the
object's turn grows by up to e^G. A step held at two points or more is left out (it pins
the turn). The limit surface is the planner's (`stratcli.support`'s points, equally
loaded); the contact point is the witness point on the object of the held pair's robot
geom nearest to it.

    python tools/turn_growth.py PLAN [PLAN ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import numpy as np

from stratcli.mechanics import LimitSurface
from stratcli.plan import load_plan, plan_model_path
from stratcli.simulate import _Replay, physics_of
from stratcli.support import lowest_point, underside_points


def growth(path: Path) -> tuple[float, int]:
    """(G, push steps held at one point) of the plan at `path`."""
    plan = load_plan(path)
    replay = _Replay(plan, plan_model_path(plan, path), physics_of(plan, path))
    dyn, m0, d0 = replay.dyn, replay.dyn.m0, replay.dyn.d0
    body = dyn.body
    pairs = {rec.name: replay._pair_geoms(m0, rec) for rec in plan.pairs if rec.contact}
    wps = [np.array(w.qpos, dtype=float) for w in plan.waypoints]
    dyn.place0(wps[0])
    geoms = list(dyn.object_geoms)
    R, x = d0.xmat[body].reshape(3, 3), d0.xpos[body].copy()
    under = underside_points(m0, d0, geoms, lowest_point(m0, d0, geoms))
    ls = LimitSurface.of_support(np.array([(R.T @ (p - x))[:2] for p in under]))
    centre_local = np.array([ls.centre[0], ls.centre[1], 0.0])
    fromto = np.zeros(6)
    total, steps = 0.0, 0
    for k in range(1, len(wps)):
        held = [n for n in plan.waypoints[k - 1].active if n in pairs]
        if not held or held != [n for n in plan.waypoints[k].active if n in pairs]:
            continue
        dyn.place0(wps[k - 1])
        o0 = d0.xpos[body] + d0.xmat[body].reshape(3, 3) @ centre_local
        points = []
        for name in held:
            pg = pairs[name]
            robot = pg.geoms1 if all(g in geoms for g in pg.geoms2) else pg.geoms2
            best = (np.inf, None)
            for g1 in robot:
                for g2 in geoms:
                    dist = mujoco.mj_geomDistance(m0, d0, g1, g2, 0.01, fromto)
                    if dist < best[0]:
                        best = (dist, fromto[3:].copy())
            if best[1] is not None:
                points.append(best[1])
        dyn.place0(wps[k])
        o1 = d0.xpos[body] + d0.xmat[body].reshape(3, 3) @ centre_local
        if len(points) != 1 or float(np.linalg.norm(o1 - o0)) < 1e-9:
            continue
        r = (o0 - points[0])[:2]
        total += float((o1 - o0)[:2] @ r) / (ls.radius**2 + float(r @ r))
        steps += 1
    return total, steps


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        g, n = growth(Path(arg))
        print(f"{arg}: G = {g:.2f} over {n} push steps held at one point, e^G = {np.exp(g):.3g}")
