"""The rules `strat check` applies at one waypoint: its configuration (rule 1), its pairs'
gaps (2) and active labels (3), sticking anchors (6), the task's start at the first
waypoint, and the goal at the last (7).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from stratcli.check_pairs import BALL, FREE, CheckedPair, Gaps, Tally, fmt
from stratcli.goal import wrap_angle
from stratcli.plan import Plan

__all__ = ["WaypointRules"]

_SLACK = 1e-6  # numerical slack on equalities and bounds [m or rad]
_GOAL_SLACK = 1e-9
_START_SLACK = 1e-9  # the first waypoint against the task's start [m or rad]


def _quat_angle(q: np.ndarray, target: np.ndarray) -> float:
    """Rotation angle between two (not necessarily unit, possibly zero) quaternions [rad];
    a zero quaternion is taken as pi from anything (`stratcli.goal.quat_angle` divides by
    its norm, so a plan's quaternion that is not one cannot be measured with it)."""
    nq, nt = float(np.linalg.norm(q)), float(np.linalg.norm(target))
    if nq == 0.0 or nt == 0.0:
        return math.pi
    c = min(1.0, abs(float(q @ target)) / (nq * nt))
    return 2.0 * math.acos(c)


class WaypointRules:
    """The per-waypoint rules of one plan against its model."""

    def __init__(
        self,
        plan: Plan,
        model: mujoco.MjModel,
        pairs: Sequence[CheckedPair],
        locked: Sequence[tuple[str, int, float]],
        tally: Tally,
    ) -> None:
        self.plan = plan
        self.m = model
        self.pairs = pairs
        self.by_name = {pair.rec.name: pair for pair in pairs}
        self.locked = locked
        self.tol = float(plan.contact_tol)
        self.tally = tally

    def bad(self, message: str) -> None:
        self.tally.bad(message)

    # --- 1. configurations ---------------------------------------------------------------

    def check_qpos(self, k: int, q: list[float]) -> np.ndarray | None:
        m = self.m
        if len(q) != m.nq:
            self.bad(f"waypoint {k}: qpos has {len(q)} values, the model has nq = {m.nq}")
            return None
        qpos = np.array(q, dtype=float)
        bad = np.flatnonzero(~np.isfinite(qpos))
        if bad.size:
            self.bad(f"waypoint {k}: qpos[{int(bad[0])}] is {qpos[bad[0]]} (must be finite)")
            return None
        for j in range(m.njnt):
            adr, jtype = int(m.jnt_qposadr[j]), int(m.jnt_type[j])
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}"
            if jtype in (FREE, BALL):
                quat = qpos[adr + 3 : adr + 7] if jtype == FREE else qpos[adr : adr + 4]
                norm = float(np.linalg.norm(quat))
                if abs(norm - 1.0) > _SLACK:
                    self.bad(
                        f"waypoint {k}: joint '{name}' quaternion has norm {fmt(norm)} "
                        f"(must be 1 within {_SLACK:g})"
                    )
            if not m.jnt_limited[j]:
                continue
            lo, hi = (float(v) for v in m.jnt_range[j])
            if jtype == BALL:
                angle = _quat_angle(qpos[adr : adr + 4], np.array([1.0, 0.0, 0.0, 0.0]))
                if angle > hi + _SLACK:
                    self.bad(
                        f"waypoint {k}: ball joint '{name}' turned {fmt(angle)} rad, beyond "
                        f"its limit {fmt(hi)} rad"
                    )
            elif jtype != FREE and not lo - _SLACK <= qpos[adr] <= hi + _SLACK:
                self.bad(
                    f"waypoint {k}: joint '{name}' = {fmt(qpos[adr])} is outside its range "
                    f"[{fmt(lo)}, {fmt(hi)}]"
                )
        for name, adr, value in self.locked:
            got = qpos[adr]
            if abs(got - value) > _SLACK:
                self.bad(
                    f"waypoint {k}: locked joint '{name}' = {fmt(got)}, locked at {fmt(value)}"
                )
        return qpos

    # --- 2, 3, 6 at one waypoint ---------------------------------------------------------

    def check_gaps(self, where: str, ev: Gaps) -> None:
        for pair, phi in zip(self.pairs, ev.phi, strict=True):
            name = pair.rec.name
            if phi < -self.tol:
                self.bad(
                    f"{where}: pair '{name}' penetrates: gap {fmt(phi)} m < -contact_tol = "
                    f"{fmt(-self.tol)} m"
                )
            elif not pair.rec.contact and phi <= 0.0:
                self.bad(f"{where}: apart pair '{name}' touches: gap {fmt(phi)} m (must be > 0)")

    def check_labels(self, k: int, active: list[str], ev: Gaps | None) -> None:
        order: list[int] = []
        for name in active:
            pair = self.by_name.get(name)
            if pair is None:
                if name not in (p.name for p in self.plan.pairs):
                    known = ", ".join(p.name for p in self.plan.pairs)
                    self.bad(
                        f"waypoint {k}: active lists unknown pair '{name}'; pairs are: {known}"
                    )
                continue
            order.append(pair.index)
            if not pair.rec.contact:
                self.bad(f"waypoint {k}: apart pair '{name}' is listed active")
        if len(set(active)) != len(active):
            self.bad(f"waypoint {k}: active lists a pair twice: {active}")
        elif order != sorted(order):
            self.bad(f"waypoint {k}: active {active} is not in pair order")
        if ev is None:
            return
        listed = set(active)
        for pair, phi in zip(self.pairs, ev.phi, strict=True):
            if not pair.rec.contact:
                continue
            name = pair.rec.name
            if name in listed and phi > self.tol + _SLACK:
                self.bad(
                    f"waypoint {k}: pair '{name}' is listed active but its gap {fmt(phi)} m > "
                    f"contact_tol = {fmt(self.tol)} m"
                )
            # The planner labels A(q) = {gap <= tol}; a relative margin absorbs rounding.
            elif name not in listed and phi <= self.tol - 1e-4 * self.tol - _SLACK:
                self.bad(
                    f"waypoint {k}: pair '{name}' is not listed active but its gap {fmt(phi)} m "
                    f"<= contact_tol = {fmt(self.tol)} m"
                )

    def check_anchors(
        self, k: int, active: list[str], anchors: dict[str, list[list[float]]], ev: Gaps | None
    ) -> None:
        listed = set(active)
        for name in sorted(anchors):
            pair = self.by_name.get(name)
            if pair is None or not pair.rec.stick or name not in listed:
                self.bad(
                    f"waypoint {k}: anchors for '{name}', which is not an active sticking pair"
                )
        for pair in self.pairs:
            name = pair.rec.name
            if not pair.rec.stick or name not in listed:
                continue
            if name not in anchors:
                self.bad(f"waypoint {k}: sticking pair '{name}' is active but has no anchors")
                continue
            if ev is None:
                continue
            l1, l2 = anchors[name]
            p1 = ev.world(pair.body1, l1)
            p2 = ev.world(pair.body2, l2)
            sep = float(np.linalg.norm(p1 - p2))
            if sep > self.tol + _GOAL_SLACK:
                self.bad(
                    f"waypoint {k}: sticking pair '{name}' anchors are {fmt(sep)} m apart in the "
                    f"world (> contact_tol = {fmt(self.tol)} m)"
                )

    def check_start(self, qpos: np.ndarray, start: np.ndarray) -> None:
        """The first waypoint is the task's start."""
        if start.shape != qpos.shape:
            self.bad(f"waypoint 0: the task's start has {start.size} values, qpos {qpos.size}")
            return
        off = np.abs(qpos - start)
        if float(off.max(initial=0.0)) > _START_SLACK:
            j = int(np.argmax(off))
            self.bad(
                f"waypoint 0: qpos[{j}] = {fmt(qpos[j])} is not the task's start {fmt(start[j])} "
                f"(off by {fmt(off[j])}; the first waypoint must be the start)"
            )

    # --- 7. goal ---------------------------------------------------------------------------

    def check_goal(self, k: int, qpos: np.ndarray | None, active: list[str]) -> None:
        goal, m = self.plan.goal, self.m
        last = f"goal at the last waypoint {k}"

        def adr_of(name: str, recorded: int) -> int | None:
            j = int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name))
            if j < 0:
                self.bad(f"{last}: goal joint '{name}' is not in the model")
                return None
            adr = int(m.jnt_qposadr[j])
            if adr != recorded:
                self.bad(f"{last}: joint '{name}' has qposadr {adr}, the plan says {recorded}")
            return adr

        for name in goal.active:
            if name not in active:
                self.bad(f"{last}: pair '{name}' must be active but is not listed active")
        if qpos is None:
            return
        for jg in goal.joints:
            adr = adr_of(jg.joint, jg.qposadr)
            if adr is None:
                continue
            err = qpos[adr] - jg.value
            err = abs(wrap_angle(err) if jg.angle else err)
            if err > jg.tol + _GOAL_SLACK:
                self.bad(
                    f"{last}: joint '{jg.joint}' = {fmt(qpos[adr])}, target {fmt(jg.value)} "
                    f"± {fmt(jg.tol)} (off by {fmt(err)})"
                )
        if goal.se2 is not None:
            s = goal.se2
            adrs = [adr_of(n, a) for n, a in zip(s.joints, s.qposadr, strict=True)]
            if None not in adrs:
                ax, ay, ayaw = (int(a) for a in adrs if a is not None)
                dist = math.hypot(qpos[ax] - s.x, qpos[ay] - s.y)
                dyaw = abs(wrap_angle(qpos[ayaw] - s.yaw))
                if dist > s.pos_tol + _GOAL_SLACK:
                    self.bad(
                        f"{last}: se2 position ({fmt(qpos[ax])}, {fmt(qpos[ay])}) is {fmt(dist)} m "
                        f"from ({fmt(s.x)}, {fmt(s.y)}), pos_tol = {fmt(s.pos_tol)} m"
                    )
                if dyaw > s.yaw_tol + _GOAL_SLACK:
                    self.bad(
                        f"{last}: se2 yaw {fmt(qpos[ayaw])} rad is {fmt(dyaw)} rad from "
                        f"{fmt(s.yaw)} rad, yaw_tol = {fmt(s.yaw_tol)} rad"
                    )
        if goal.ball is not None:
            b = goal.ball
            adr = adr_of(b.joint, b.qposadr)
            if adr is not None:
                angle = _quat_angle(qpos[adr : adr + 4], np.asarray(b.quat, dtype=float))
                if angle > b.tol + _GOAL_SLACK:
                    self.bad(
                        f"{last}: ball joint '{b.joint}' is {fmt(angle)} rad from the target "
                        f"quaternion {b.quat}, tol = {fmt(b.tol)} rad"
                    )
