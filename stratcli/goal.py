"""The task's goal: a test on a configuration and its active set, and a distance to it."""

from __future__ import annotations

import math

import numpy as np

from stratcli.scene import GoalSpec

__all__ = ["Goal", "wrap_angle", "quat_angle"]


def wrap_angle(a: float) -> float:
    """An angle mapped into [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def quat_angle(q1: np.ndarray, q2: np.ndarray) -> float:
    """Rotation angle between two unit quaternions (w, x, y, z) [rad]."""
    dot = abs(float(np.dot(q1, q2)) / float(np.linalg.norm(q1) * np.linalg.norm(q2)))
    return 2.0 * math.acos(min(1.0, dot))


class Goal:
    """Evaluates a resolved `GoalSpec` on (qpos, active set).

    `distance` is normalised by the tolerances: every part of the goal holds when it is
    at most 1, and a missing required contact adds 1 per pair.
    """

    def __init__(self, spec: GoalSpec, margin: float = 1.0):
        self.spec = spec
        self.margin = margin  # `reached` within this fraction of the tolerances

    def distance(self, qpos: np.ndarray, active: tuple[int, ...] | frozenset[int] = ()) -> float:
        """Largest tolerance-normalised error over the goal's parts (<= 1: reached)."""
        s = self.spec
        worst = 0.0
        for _name, adr, value, tol, is_angle in s.joints:
            err = qpos[adr] - value
            if is_angle:
                err = wrap_angle(err)
            worst = max(worst, abs(err) / tol)
        if s.se2 is not None:
            _names, (ax, ay, ayaw), x, y, yaw, pos_tol, yaw_tol = s.se2
            worst = max(
                worst,
                math.hypot(qpos[ax] - x, qpos[ay] - y) / pos_tol,
                abs(wrap_angle(qpos[ayaw] - yaw)) / yaw_tol,
            )
        if s.ball is not None:
            _name, adr, quat, tol = s.ball
            worst = max(worst, quat_angle(qpos[adr : adr + 4], np.asarray(quat)) / tol)
        if s.active:
            missing = sum(1 for i in s.active if i not in active)
            if missing:
                worst = max(worst, 1.0 + missing)
        return worst

    def reached(self, qpos: np.ndarray, active: tuple[int, ...] | frozenset[int] = ()) -> bool:
        """Whether every part of the goal holds, within `margin` of its tolerances."""
        return self.distance(qpos, active) <= self.margin

    def apply(self, qpos: np.ndarray) -> np.ndarray:
        """A copy of qpos with the goal's coordinates set to their target values."""
        q = qpos.copy()
        s = self.spec
        for _name, adr, value, _tol, _is_angle in s.joints:
            q[adr] = value
        if s.se2 is not None:
            _names, (ax, ay, ayaw), x, y, yaw, _pt, _yt = s.se2
            q[ax], q[ay] = x, y
            # keep the yaw on the branch nearest the current one, so a step turns the short way
            q[ayaw] = qpos[ayaw] + wrap_angle(yaw - qpos[ayaw])
        if s.ball is not None:
            _name, adr, quat, _tol = s.ball
            q[adr : adr + 4] = quat
        return q

    @property
    def active(self) -> tuple[int, ...]:
        """The contacts the goal holds (the stratum a goal sample is projected onto)."""
        return tuple(self.spec.active)

    @property
    def moves_object(self) -> bool:
        """Whether the goal names coordinates (not only an active set)."""
        s = self.spec
        return bool(s.joints) or s.se2 is not None or s.ball is not None
