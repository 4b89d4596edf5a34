"""How far a plan's one-point pushes can amplify an error in a planar object's turn.

Pushed at one sticking point p, an object whose ellipsoidal limit surface has radius c
about its centre of friction o turns at omega = (z x (p - o)) . u / (c^2 + |p - o|^2), u
the contact point's velocity. Turned by d about p (the pusher holds p), it turns on at
d(omega)/d(d) = (o - p) . v_o / (c^2 + |p - o|^2), v_o the centre's velocity: a push
toward the centre grows an error in the turn, one across it keeps it. Summed over a plan's
push steps held at one point,

    G = sum (o - p) . dv_o / (c^2 + |p - o|^2),

and open loop an error in the object's turn grows by up to e^G. A step held at two points
or more adds nothing (two sticking points pin the turn). The limit surface is the
planner's (`stratcli.support`'s points, equally loaded) and the contact point the witness
point on the object of the held pair's nearest robot geom.
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numpy as np

from stratcli.dynamics import Dynamics, PairGeoms
from stratcli.plan import Plan
from stratcli.support import limit_surface

__all__ = ["turn_growth"]

_NEAR = 0.01  # a held pair's robot geom nearer the object than this touches it [m]


def turn_growth(plan: Plan, dyn: Dynamics, pairs: Mapping[str, PairGeoms]) -> float:
    """G of the plan (see the module) for a planar object resting on its table.

    Args:
        plan: The plan.
        dyn: Its dynamic model (the plan's own model, placed by `place0`).
        pairs: The plan's contact pairs by name.
    """
    m0, d0, body = dyn.m0, dyn.d0, dyn.body
    on_object = set(dyn.object_geoms)
    wps = [np.array(w.qpos, dtype=float) for w in plan.waypoints]
    dyn.place0(wps[0])
    ls = limit_surface(m0, d0, body, sorted(on_object))
    centre = np.array([ls.centre[0], ls.centre[1], 0.0])
    fromto = np.zeros(6)
    total = 0.0
    for k in range(1, len(wps)):
        held = [n for n in plan.waypoints[k - 1].active if n in pairs]
        if len(held) != 1 or held != [n for n in plan.waypoints[k].active if n in pairs]:
            continue
        pg = pairs[held[0]]
        robot = [g for g in (*pg.geoms1, *pg.geoms2) if g not in on_object]
        touched = [g for g in (*pg.geoms1, *pg.geoms2) if g in on_object]
        dyn.place0(wps[k - 1])
        o0 = d0.xpos[body] + d0.xmat[body].reshape(3, 3) @ centre
        best, point = _NEAR, None  # beyond it mj_geomDistance leaves no witness points
        for g1 in robot:
            for g2 in touched:
                dist = mujoco.mj_geomDistance(m0, d0, g1, g2, _NEAR, fromto)
                if dist < best:
                    best, point = dist, fromto[3:].copy()
        dyn.place0(wps[k])
        o1 = d0.xpos[body] + d0.xmat[body].reshape(3, 3) @ centre
        if point is None:
            continue
        r = (o0 - point)[:2]
        total += float((o1 - o0)[:2] @ r) / (ls.radius**2 + float(r @ r))
    return total
