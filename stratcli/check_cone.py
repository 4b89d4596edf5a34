"""The contact cone of `strat check`: at every contact held over a segment, the contact
point on the object moves within the cone about the 3-D inward normal (a support pair's
cone_deg; 90 deg, no pull, for any other contact).

The normal is the robot-to-object direction of the witness points, or where they coincide
(an exact touch, an edge, a corner) the gradient of the distance with respect to
translating the object's geom.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from stratcli.check_pairs import DISTMAX, CheckedPair, Gaps, Tally, fmt

__all__ = ["CONE_ABS_SLACK", "CONE_REL_SLACK", "ConeRule"]

CONE_REL_SLACK = 2e-3  # cone slack relative to |v|
CONE_ABS_SLACK = 1e-7  # [m]
_DEGENERATE = 1e-9  # witness points closer than this give no normal of their own [m]
_NORMAL_STEP = 1e-6  # translation of the object geom for the normal at a touch [m]


class ConeRule:
    """Checks held contacts against their cones on the segments of one plan."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, tally: Tally) -> None:
        self.m = model
        self.d = data
        self.tally = tally

    def inward_normal(self, i: int, pair: CheckedPair, ev: Gaps) -> tuple[np.ndarray, np.ndarray]:
        """The pair's witness point on the object and the unit normal from the robot into
        the object, in 3-D. Where the witness points coincide (an exact touch, an edge or a
        corner) the normal is the gradient of the argmin geom pair's distance with respect
        to translating the object's geom, by central differences: the direction in which
        moving the object opens the gap fastest, defined at every touch."""
        p1, p2 = ev.fromto[i, :3], ev.fromto[i, 3:]
        p_obj, p_rob = (p2, p1) if pair.object_side == 2 else (p1, p2)
        sep = float(np.linalg.norm(p_obj - p_rob))
        if sep >= _DEGENERATE:
            return p_obj, (1.0 if ev.phi[i] >= 0.0 else -1.0) * (p_obj - p_rob) / sep
        d = self.d
        g1, g2 = pair.geoms[int(ev.argmin[i])]
        g_obj = g2 if pair.object_side == 2 else g1
        d.geom_xpos[:] = ev.geom_xpos
        d.geom_xmat[:] = ev.geom_xmat
        grad = np.zeros(3)
        for axis in range(3):
            for sign in (1.0, -1.0):
                d.geom_xpos[g_obj] = ev.geom_xpos[g_obj]
                d.geom_xpos[g_obj, axis] += sign * _NORMAL_STEP
                grad[axis] += sign * mujoco.mj_geomDistance(self.m, d, g1, g2, DISTMAX, None)
        d.geom_xpos[g_obj] = ev.geom_xpos[g_obj]
        norm = float(np.linalg.norm(grad))
        return p_obj, grad / norm if norm > 0.0 else np.array([0.0, 0.0, 1.0])

    def check(self, span: str, i: int, pair: CheckedPair, e0: Gaps, e1: Gaps) -> None:
        """The contact point on the object moves within cone_deg of the 3-D inward normal
        (a support pair) or at least not away from the robot (any other contact: no pull)."""
        if pair.object_side == 0:
            return  # neither body moves with the passive coordinates
        p_obj, n = self.inward_normal(i, pair, e0)
        body = pair.body2 if pair.object_side == 2 else pair.body1
        local = e0.xmat[body].reshape(3, 3).T @ (p_obj - e0.xpos[body])
        v = e1.world(body, local) - p_obj
        speed = float(np.linalg.norm(v))
        cone = pair.rec.cone_deg if pair.rec.support else 90.0
        cos_a = math.cos(math.radians(cone))
        vn = float(v @ n)
        if vn < cos_a * speed - CONE_REL_SLACK * speed - CONE_ABS_SLACK:
            angle = math.degrees(math.acos(max(-1.0, min(1.0, vn / speed))))
            rule = f"cone {fmt(cone)} deg" if pair.rec.support else "a contact never pulls"
            self.tally.bad(
                f"{span}: pair '{pair.rec.name}' leaves its contact cone: the contact point "
                f"on the object moves {fmt(speed)} m at {fmt(angle)} deg from the 3-D inward "
                f"normal ({fmt(n[0])}, {fmt(n[1])}, {fmt(n[2])}) ({rule}, v.n = {fmt(vn)} m)"
            )
