"""The continuous gap check of `strat check`: every pair swept along each segment of a
plan by conservative advancement, so that no surface is crossed unseen between waypoints.

A lever-arm bound per tangent dof caps how fast any point of a geom moves when that dof
changes; summed over a segment's |dq| it caps how fast the segment can close a pair's gap,
and stepping by the margin left over that rate can step past no contact.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from stratcli.check_cone import CONE_ABS_SLACK
from stratcli.check_pairs import BALL, DISTMAX, FREE, CheckedPair, Gaps, Tally, fmt

__all__ = ["MAX_SUBSTEPS", "Sweep", "geom_levers", "pair_levers"]

MAX_SUBSTEPS = 20000  # sub-steps of one pair over one segment before it is called stuck
_HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)


def geom_levers(model: mujoco.MjModel, g: int) -> np.ndarray:
    """(nv,): per tangent dof, a bound on the speed of any point of geom g per unit of
    that dof's rate: 1 for a slide, and for a rotation the distance from its anchor to
    the geom's farthest point, bounded along the kinematic chain by the body offsets
    (a rotation about an offset anchor moves its body's origin by twice the offset)."""
    m = model
    out = np.zeros(m.nv)
    b = int(m.geom_bodyid[g])
    rbound = float(m.geom_rbound[g]) if m.geom_rbound[g] > 0 else math.inf  # a plane
    reach = float(np.linalg.norm(m.geom_pos[g])) + rbound  # body b's origin to the geom
    while b > 0:
        joints = range(int(m.body_jntadr[b]), int(m.body_jntadr[b]) + int(m.body_jntnum[b]))
        offsets = 2.0 * sum(float(np.linalg.norm(m.jnt_pos[j])) for j in joints)
        for j in joints:
            lever = reach + float(np.linalg.norm(m.jnt_pos[j])) + offsets
            adr, kind = int(m.jnt_dofadr[j]), int(m.jnt_type[j])
            if kind == FREE:
                out[adr : adr + 3] = 1.0
                out[adr + 3 : adr + 6] = lever
            elif kind == BALL:
                out[adr : adr + 3] = lever
            elif kind == _HINGE:
                out[adr] = lever
            else:
                out[adr] = 1.0
        reach += float(np.linalg.norm(m.body_pos[b])) + offsets
        b = int(m.body_parentid[b])
    return out


def pair_levers(
    model: mujoco.MjModel, pair: CheckedPair, cache: dict[int, np.ndarray]
) -> np.ndarray:
    """(nv,): a bound on how fast each tangent dof can change the pair's gap; a dof that
    moves both sides moves them rigidly together and changes nothing. `cache` holds each
    geom's `geom_levers`, filled as they are first needed."""

    def levers(g: int) -> np.ndarray:
        if g not in cache:
            cache[g] = geom_levers(model, g)
        return cache[g]

    side1 = np.max([levers(a) for a in {a for a, _ in pair.geoms}], axis=0)
    side2 = np.max([levers(b) for b in {b for _, b in pair.geoms}], axis=0)
    both = (side1 > 0) & (side2 > 0)
    return np.where(both, 0.0, side1 + side2)


class Sweep:
    """The pairs of one plan and their lever bounds, swept segment by segment."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        pairs: Sequence[CheckedPair],
        tol: float,
        tally: Tally,
    ) -> None:
        self.m = model
        self.d = data
        self.pairs = pairs
        self.tol = tol
        self.tally = tally
        cache: dict[int, np.ndarray] = {}
        # per pair, (nv,): a bound on how fast a tangent dof can close the pair's gap
        self.levers = [pair_levers(model, pair, cache) for pair in pairs]

    def _pair_gap(self, pair: CheckedPair) -> float:
        """The pair's gap at the configuration the MjData holds [m]."""
        m, d = self.m, self.d
        return min(mujoco.mj_geomDistance(m, d, a, b, DISTMAX, None) for a, b in pair.geoms)

    def segment(self, span: str, q0: np.ndarray, dq: np.ndarray, e0: Gaps, e1: Gaps) -> None:
        """Every pair along q(t) = integratePos(q0, dq, t), t in (0, 1), continuously: from a
        gap with margin g above what the pair may not cross (-contact_tol for a contact
        pair, 0 for an apart one), no point can close it before t advances by g / rate,
        with rate = sum |dq| x lever bound; so stepping by that much and evaluating there
        crosses no surface unseen (conservative advancement). A pair already past its
        bound at either waypoint is reported there, not again here."""
        m, d, tally = self.m, self.d, self.tally
        absdq = np.abs(dq)
        q = np.empty_like(q0)
        for i, pair in enumerate(self.pairs):
            rate = float(absdq @ self.levers[i])
            if rate <= 0.0:
                continue
            floor = -self.tol if pair.rec.contact else 0.0
            if min(e0.phi[i], e1.phi[i]) <= floor:
                continue
            phi, t, steps = float(e0.phi[i]), 0.0, 0
            while True:
                margin = phi - floor
                if steps and margin <= (0.0 if pair.rec.contact else CONE_ABS_SLACK):
                    what = "penetrates" if pair.rec.contact else "touches"
                    tally.bad(
                        f"{span}: pair '{pair.rec.name}' {what} between the waypoints: gap "
                        f"{fmt(phi)} m at t = {t:.4f} of the segment (must stay "
                        f"{'>= ' + fmt(floor) if pair.rec.contact else '> 0'} m)"
                    )
                    break
                t += margin / rate
                if t >= 1.0:
                    break
                steps += 1
                if steps > MAX_SUBSTEPS:
                    tally.bad(
                        f"{span}: pair '{pair.rec.name}' stays within {fmt(margin)} m of its "
                        f"bound for over {MAX_SUBSTEPS} sub-steps: it cannot be shown clear"
                    )
                    break
                q[:] = q0
                mujoco.mj_integratePos(m, q, dq, t)
                d.qpos[:] = q
                mujoco.mj_kinematics(m, d)
                phi = self._pair_gap(pair)
                tally.max_pen = max(tally.max_pen, -phi)
            tally.substeps += steps
