"""A task's goal resolved in its model (`GoalSpec`: qpos addresses, targets, tolerances,
the pairs that must be active), and the refusal of a goal that overlaps a fixed body
further than its tolerances could undo. The goal test at planning time is `stratcli.goal`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from stratcli.names import SCALAR, Resolver, fail, listing, unknown
from stratcli.pairs import PairSpec, side_kind
from stratcli.task import Task

__all__ = ["GoalSpec", "check_goal_clear", "resolve_goal"]


@dataclass(frozen=True)
class GoalSpec:
    """The goal, resolved to qpos addresses. Every part present must hold."""

    # (joint name, qpos address, target value, tolerance, is an angle (wrap at 2 pi))
    joints: tuple[tuple[str, int, float, float, bool], ...] = ()
    # SE(2): qpos addresses of x, y, yaw; target x, y, yaw [rad]; pos tol [m]; yaw tol [rad]
    se2: (
        tuple[tuple[str, str, str], tuple[int, int, int], float, float, float, float, float] | None
    ) = None
    # ball: joint name, qpos address of its quaternion, target quaternion (w, x, y, z), tol [rad]
    ball: tuple[str, int, tuple[float, float, float, float], float] | None = None
    active: tuple[int, ...] = ()  # indices into Scene.pairs that must be active at the goal


def _goal_joint(
    r: Resolver, name: str, key: str, passive: Sequence[str], types: Sequence[str]
) -> int:
    j = r.joint(name, key, types)
    if name not in passive:
        raise fail(
            r.where(key),
            f"expected a passive joint (goals are on the object), found {name!r} is not "
            f"passive; passive joints are: {listing(passive)}",
        )
    return j


def resolve_goal(
    r: Resolver,
    task: Task,
    passive: Sequence[str],
    start_qpos: np.ndarray,
    pairs: Sequence[PairSpec],
    entry_pairs: Mapping[str, list[int]],
) -> GoalSpec:
    """The task's goal in qpos addresses: joint targets, an SE(2) pose, a ball joint's
    turn from the start (about a world axis), and the pairs (or named entries) that must
    be active."""
    model, goal = r.model, task.goal
    joints: list[tuple[str, int, float, float, bool]] = []
    for name, target in (goal.joints or {}).items():
        key = f"goal.joints.{name}"
        j = _goal_joint(r, name, key, passive, SCALAR)
        r.check_range(j, target.value, f"{key}.value")
        is_angle = r.joint_type(j) == "hinge"
        joints.append((name, int(model.jnt_qposadr[j]), target.value, target.tol, is_angle))

    se2 = None
    if goal.se2 is not None:
        g = goal.se2
        ids = [
            _goal_joint(r, n, f"goal.se2.joints[{k}]", passive, types)
            for k, (n, types) in enumerate(
                zip(g.joints, (("slide",), ("slide",), ("hinge",)), strict=True)
            )
        ]
        # a position-only goal: any heading, the yaw tolerance the whole circle
        yaw = 0.0 if g.yaw_deg is None else math.radians(g.yaw_deg)
        yaw_tol = math.pi if g.yaw_tol_deg is None else math.radians(g.yaw_tol_deg)
        targets = ((g.x, "x"), (g.y, "y")) + (() if g.yaw_deg is None else ((yaw, "yaw_deg"),))
        for j, (value, key) in zip(ids, targets, strict=False):
            r.check_range(j, value, f"goal.se2.{key}")
        x_name, y_name, yaw_name = g.joints
        adr = tuple(int(model.jnt_qposadr[j]) for j in ids)
        se2 = (
            (x_name, y_name, yaw_name),
            (adr[0], adr[1], adr[2]),
            g.x,
            g.y,
            yaw,
            g.pos_tol,
            yaw_tol,
        )

    ball = None
    if goal.ball is not None:
        b = goal.ball
        j = _goal_joint(r, b.joint, "goal.ball.joint", passive, ("ball", "free"))
        quat_adr = int(model.jnt_qposadr[j]) + (3 if r.joint_type(j) == "free" else 0)
        axis = np.asarray(b.axis, dtype=float)
        turn = np.zeros(4)
        mujoco.mju_axisAngle2Quat(turn, axis / np.linalg.norm(axis), math.radians(b.angle_deg))
        goal_quat = np.zeros(4)
        mujoco.mju_mulQuat(
            goal_quat, turn, start_qpos[quat_adr : quat_adr + 4]
        )  # world-axis turn of start
        goal_quat /= np.linalg.norm(goal_quat)
        w, x, y, z = (float(v) for v in goal_quat)
        ball = (b.joint, quat_adr, (w, x, y, z), math.radians(b.tol_deg))

    active: list[int] = []
    pair_index = {p.name: i for i, p in enumerate(pairs)}
    for k, name in enumerate(goal.active or []):
        key = f"goal.active[{k}]"
        if name in pair_index:
            indices = [pair_index[name]]
        elif name in entry_pairs:
            indices = entry_pairs[name]
        else:
            known = list(pair_index) + [n for n in entry_pairs if n not in pair_index]
            raise unknown(r.where(key), "pair", name, known, "in the task's pairs")
        for i in indices:
            if not pairs[i].contact:
                raise fail(
                    r.where(key),
                    f"expected a contact pair, found pair {pairs[i].name!r} is kind: apart",
                )
            if i not in active:
                active.append(i)
    return GoalSpec(joints=tuple(joints), se2=se2, ball=ball, active=tuple(active))


def _goal_qpos(model: mujoco.MjModel, goal: GoalSpec, start_qpos: np.ndarray) -> np.ndarray:
    """The start with every goal part set to its target: the object at its goal pose."""
    qpos = start_qpos.copy()
    for _name, adr, value, _tol, _angle in goal.joints:
        qpos[adr] = value
    if goal.se2 is not None:
        _names3, adrs, x, y, yaw, _pos_tol, _yaw_tol = goal.se2
        qpos[list(adrs)] = (x, y, yaw)
    if goal.ball is not None:
        _name, adr, quat, _tol = goal.ball
        qpos[adr : adr + 4] = quat
    return qpos


def _goal_slack(model: mujoco.MjModel, goal: GoalSpec, geoms: Sequence[int]) -> float:
    """How far the goal's tolerances can move any point of `geoms` (the object's) [m]:
    a position tolerance moves them by itself, an angle one by itself times their reach."""
    reach = max(
        (float(np.linalg.norm(model.geom_pos[g])) + float(model.geom_rbound[g]) for g in geoms),
        default=0.0,
    )
    slack = 0.0
    for _name, _adr, _value, tol, angle in goal.joints:
        slack += tol * (reach if angle else 1.0)
    if goal.se2 is not None:
        slack += goal.se2[5] + min(goal.se2[6], math.pi) * reach
    if goal.ball is not None:
        slack += min(goal.ball[3], math.pi) * reach
    return slack


def check_goal_clear(
    r: Resolver,
    goal: GoalSpec,
    start_qpos: np.ndarray,
    pairs: Sequence[PairSpec],
    passive_dofs: np.ndarray,
) -> None:
    """Refuse a goal that cannot hold: the object at its goal pose overlapping a body that
    nothing moves (an obstacle, the table), further than the goal's tolerances could
    undo. Only apart pairs between the object and fixed bodies are asked: the robot can
    always move out of the way."""
    model = r.model

    def kind(geoms: Sequence[int]) -> str:
        return side_kind(model, geoms, passive_dofs)

    data = mujoco.MjData(model)
    data.qpos[:] = _goal_qpos(model, goal, start_qpos)
    mujoco.mj_kinematics(model, data)
    for p in pairs:
        if p.contact:
            continue
        kind1, kind2 = kind(p.geom_ids1), kind(p.geom_ids2)
        if {kind1, kind2} != {"object", "fixed"}:
            continue
        gap = min(
            mujoco.mj_geomDistance(model, data, a, b, 1.0, None)
            for a in p.geom_ids1
            for b in p.geom_ids2
        )
        obj = p.geom_ids1 if kind1 == "object" else p.geom_ids2
        slack = _goal_slack(model, goal, obj)
        if gap < -slack:
            raise fail(
                r.where("goal"),
                f"the object at its goal pose overlaps a fixed body: pair {p.name!r} "
                f"({p.body1} / {p.body2}, kind: apart) has signed distance {gap:.4g} m, "
                f"deeper than the goal's tolerances can move it ({slack:.4g} m); no plan "
                "can reach this goal, so move the goal clear of it",
            )
