"""Independent re-check of a saved plan against its model file.

Nothing here is shared with the planner: the model is loaded from the MJCF written next to
the plan, every gap is recomputed by brute force (`mj_kinematics`, then `mj_geomDistance`
over every geom pair of every pair), and each rule of the stratified formulation is
checked on the waypoints and, continuously, on the segments between them (sub-steps no
longer than a lever-arm bound lets any pair close its gap). See `docs/plan-format.md`.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import mujoco
import numpy as np

from stratcli.errors import PlanError
from stratcli.plan import PairRecord, Plan, load_plan, plan_model_path

__all__ = ["CheckReport", "check_plan", "check_plan_model", "task_start"]

_SLACK = 1e-6  # numerical slack on equalities and bounds [m or rad]
_GOAL_SLACK = 1e-9
_DISTMAX = 1e3  # large enough that every gap is computed, not cut off [m]
_MOVE_EPS = 1e-9  # a passive tangent coordinate changing by more than this moves [m or rad]
_CONE_REL_SLACK = 2e-3  # cone slack relative to |v|
_CONE_ABS_SLACK = 1e-7  # [m]
_DEGENERATE = 1e-9  # witness points closer than this give no normal of their own [m]
_NORMAL_STEP = 1e-6  # translation of the object geom for the normal at a touch [m]
_MAX_SUBSTEPS = 20000  # sub-steps of one pair over one segment before it is called stuck
_START_SLACK = 1e-9  # the first waypoint against the task's start [m or rad]
_KEEP = 50  # violation messages kept in the report
_PUSH_NORMAL = 0.15  # a face counts for keep_face where passive motions reach this of its normal
_HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)
_MOVES = ("free", "within", "make", "break")
_STATUSES = ("solved", "time_limit", "node_limit", "failed")

_FREE = int(mujoco.mjtJoint.mjJNT_FREE)
_BALL = int(mujoco.mjtJoint.mjJNT_BALL)


@dataclass(frozen=True)
class CheckReport:
    """The result of re-checking a plan.

    Attributes:
        ok: True when no rule is violated (the plan is valid, solved or not).
        solved: True when the plan says it reaches the goal (and `ok` then means it does).
        status: The plan's status ("solved", "time_limit", ...).
        violations: The first 50 violation messages, in the order found.
        violation_count: How many violations there are in all.
        checked_waypoints: Waypoints whose configuration could be evaluated.
        checked_substeps: Pair evaluations between waypoints (the continuous gap check).
        makes: Contacts made along the path, recomputed from the waypoint labels.
        breaks: Contacts broken along the path, recomputed from the waypoint labels.
        max_penetration: Deepest penetration over waypoints and sub-steps, max(0, -gap) [m].
        start_checked: The first waypoint was compared with the task's start.
    """

    ok: bool
    solved: bool
    status: str
    violations: list[str]
    violation_count: int
    checked_waypoints: int
    checked_substeps: int
    makes: int
    breaks: int
    max_penetration: float
    start_checked: bool = False

    @property
    def verdict(self) -> str:
        """ "ok, solved", "ok, unsolved (<status>)" or "<n> violation(s)": never a bare ok."""
        if not self.ok:
            return f"{self.violation_count} violation(s)"
        return "ok, solved" if self.solved else f"ok, unsolved ({self.status})"

    def summary(self) -> str:
        """One line: verdict, counts, and the deepest penetration."""
        return (
            f"{self.verdict}: {self.checked_waypoints} waypoints, {self.checked_substeps} "
            f"sub-steps, {self.makes} makes, {self.breaks} breaks, max penetration "
            f"{self.max_penetration:.3g} m"
        )


def check_plan(path: str | os.PathLike[str]) -> CheckReport:
    """Re-check the plan file at `path` against the model file it names, and its first
    waypoint against the start of the task file it names.

    Args:
        path: The plan file (JSON).

    Returns:
        The report; `ok` is False when any rule is violated.

    Raises:
        PlanError: The plan cannot be read, or its model file is missing or does not compile.
    """
    plan, model = plan_and_model(path)
    start, problem = task_start(plan, Path(path), model)
    report = _Checker(plan, model, start).run()
    if problem is None:
        return report
    return dataclasses.replace(
        report,
        ok=False,
        violations=[problem, *report.violations][:_KEEP],
        violation_count=report.violation_count + 1,
    )


def task_start(
    plan: Plan, plan_path: Path, model: mujoco.MjModel
) -> tuple[np.ndarray | None, str | None]:
    """The start qpos of the task file the plan names, in the plan's model, or why not.

    Resolved from the task YAML alone, as the task format defines it: the model's qpos0,
    then `start.keyframe`, then `start.qpos`, then the plan's locked joints.
    """
    from stratcli.errors import StratError
    from stratcli.task import load_task

    task_path = plan_path.parent / PurePosixPath(plan.task)
    try:
        task = load_task(task_path)
    except StratError as exc:
        return None, f"start: the plan's task file {task_path} cannot be read: {exc}"
    qpos = model.qpos0.copy()
    if task.start.keyframe is not None:
        k = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, task.start.keyframe)
        if k < 0:
            return None, f"start: keyframe '{task.start.keyframe}' is not in the plan's model"
        qpos[:] = model.key_qpos[k]
    for name, value in (task.start.qpos or {}).items():
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            return None, f"start: joint '{name}' of start.qpos is not in the plan's model"
        values = np.atleast_1d(np.asarray(value, dtype=float))
        adr = int(model.jnt_qposadr[j])
        qpos[adr : adr + len(values)] = values
    for name, value in plan.locked_joints.items():
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j >= 0:
            qpos[int(model.jnt_qposadr[j])] = value
    for j in range(model.njnt):
        kind = int(model.jnt_type[j])
        if kind in (_FREE, _BALL):
            adr = int(model.jnt_qposadr[j]) + (3 if kind == _FREE else 0)
            norm = float(np.linalg.norm(qpos[adr : adr + 4]))
            qpos[adr : adr + 4] = qpos[adr : adr + 4] / norm if norm > 1e-12 else (1, 0, 0, 0)
    return qpos, None


def plan_and_model(path: str | os.PathLike[str]) -> tuple[Plan, mujoco.MjModel]:
    """A plan file and the model compiled from the file saved beside it.

    Raises:
        PlanError: The plan cannot be read, or its model file is missing or does not compile.
    """
    plan_path = Path(path)
    plan = load_plan(plan_path)
    model_path = plan_model_path(plan, plan_path)
    if not model_path.is_file():
        raise PlanError(
            f"The model file {model_path} of plan {plan_path} does not exist; a plan is saved "
            f"with its model ('model': {plan.model!r}), so it was moved or deleted."
        )
    try:
        model = mujoco.MjModel.from_xml_path(str(model_path))
    except ValueError as exc:
        raise PlanError(
            f"The model file {model_path} of plan {plan_path} does not compile: "
            f"{' '.join(str(exc).split())}"
        ) from None
    return plan, model


def check_plan_model(
    plan: Plan, model: mujoco.MjModel, start: np.ndarray | None = None
) -> CheckReport:
    """Re-check an in-memory plan against a compiled model (what `check_plan` does after loading).

    Args:
        plan: The plan.
        model: The model it was planned in.
        start: The task's start qpos, which the first waypoint must equal; None skips that
            rule (`check_plan` resolves it from the task file).

    Returns:
        The report.
    """
    return _Checker(plan, model, start).run()


# --- internals ------------------------------------------------------------------------------


def _g(x: float) -> str:
    return f"{x:.6g}"


def _wrap(angle: float) -> float:
    """Wrap an angle to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _quat_angle(q: np.ndarray, target: np.ndarray) -> float:
    """Rotation angle between two (not necessarily unit) quaternions [rad]."""
    nq, nt = float(np.linalg.norm(q)), float(np.linalg.norm(target))
    if nq == 0.0 or nt == 0.0:
        return math.pi
    c = min(1.0, abs(float(q @ target)) / (nq * nt))
    return 2.0 * math.acos(c)


@dataclass(frozen=True)
class _Pair:
    """A plan pair resolved against the model."""

    rec: PairRecord
    index: int
    body1: int
    body2: int
    geoms: tuple[tuple[int, int], ...]  # every (geom of body1, geom of body2)
    object_side: int  # 2: body2 carries a passive joint, 1: body1 does, 0: neither


def effective_normal(Jo: np.ndarray, n: np.ndarray, rel_tol: float = 1e-4) -> np.ndarray:
    """The part of the normal n (3,) in the range of Jo (3, k), the velocities the
    object's coordinates give a contact point: the only part along which they can push.

    Jo comes from finite differences (steps of 1e-6), so a direction the object cannot
    move the point along (the radius of a ball joint's fixed centre) shows up as a
    singular value about 1e-6 of the largest, not zero: directions below `rel_tol` of
    the largest singular value are not in the range.
    """
    U, sv, _vt = np.linalg.svd(Jo, full_matrices=False)
    if not len(sv) or sv[0] <= 0.0:
        return np.zeros(3)
    B = U[:, sv > rel_tol * sv[0]]
    return B @ (B.T @ n)


@dataclass
class _Eval:
    """Gaps of every pair at one configuration, with the argmin witness points and poses."""

    phi: np.ndarray  # (npairs,) [m]
    fromto: np.ndarray  # (npairs, 6) witness points of the argmin geom pair (world) [m]
    argmin: np.ndarray  # (npairs,) index into the pair's `geoms` of that geom pair
    xpos: np.ndarray  # (nbody, 3)
    xmat: np.ndarray  # (nbody, 9)
    geom_xpos: np.ndarray  # (ngeom, 3)
    geom_xmat: np.ndarray  # (ngeom, 9)


class _Checker:
    """Owns one MjData and walks the plan once; `run` returns the report."""

    def __init__(self, plan: Plan, model: mujoco.MjModel, start: np.ndarray | None) -> None:
        self.plan = plan
        self.m = model
        self.d = mujoco.MjData(model)
        self.start = start
        self.substeps = 0
        # per pair, (nv,): a bound on how fast a tangent dof can close the pair's gap
        self.levers: list[np.ndarray] = []
        self.tol = float(plan.contact_tol)
        self.messages: list[str] = []
        self.count = 0
        self.max_pen = 0.0
        self.pairs: list[_Pair] = []
        self.by_name: dict[str, _Pair] = {}
        self.passive_dofs = np.zeros(0, dtype=int)
        self.locked: list[tuple[str, int, float]] = []  # (joint name, qpos address, value)
        # keep_face pairs: pair name -> its position in `pairs`, its object side's box
        # faces (geom, axis, sign, plane), and the planes a contact can push on (a mask)
        self.faces: dict[str, tuple[int, list[tuple[int, int, float, int]], int]] = {}
        self.on_faces: dict[str, int] = {}  # planes a held keep_face contact has kept so far

    def bad(self, message: str) -> None:
        self.count += 1
        if len(self.messages) < _KEEP:
            self.messages.append(message)

    # --- resolution of names -----------------------------------------------------------

    def _id(self, kind: mujoco.mjtObj, name: str) -> int:
        return int(mujoco.mj_name2id(self.m, kind, name))

    def _resolve_geoms(self, rec: PairRecord, side: int) -> list[int] | None:
        names = rec.geoms1 if side == 1 else rec.geoms2
        ids = rec.geom_ids1 if side == 1 else rec.geom_ids2
        out: list[int] = []
        for i, (name, gid) in enumerate(zip(names, ids, strict=True)):
            if name:
                found = self._id(mujoco.mjtObj.mjOBJ_GEOM, name)
                if found < 0:
                    self.bad(f"pair '{rec.name}': geoms{side}[{i}] '{name}' is not in the model")
                    return None
                if found != gid:
                    self.bad(
                        f"pair '{rec.name}': geoms{side}[{i}] '{name}' has id {found} in the "
                        f"model, the plan says {gid}"
                    )
                out.append(found)
            elif 0 <= gid < self.m.ngeom:
                out.append(gid)
            else:
                self.bad(f"pair '{rec.name}': geom_ids{side}[{i}] = {gid} is not a geom id")
                return None
        if not out:
            self.bad(f"pair '{rec.name}': body{side} has no geoms")
            return None
        return out

    def _passive_bodies(self, joint_ids: Sequence[int]) -> set[int]:
        """Bodies moved by a passive joint: those carrying one, and their descendants."""
        carriers = {int(self.m.jnt_bodyid[j]) for j in joint_ids}
        moved: set[int] = set()
        for b in range(self.m.nbody):
            a = b
            while a > 0:
                if a in carriers:
                    moved.add(b)
                    break
                a = int(self.m.body_parentid[a])
        return moved

    def _resolve(self) -> None:
        m = self.m
        passive_ids: list[int] = []
        dofs: list[int] = []
        for name in self.plan.passive_joints:
            j = self._id(mujoco.mjtObj.mjOBJ_JOINT, name)
            if j < 0:
                self.bad(f"passive joint '{name}' is not in the model")
                continue
            passive_ids.append(j)
            ndof = {_FREE: 6, _BALL: 3}.get(int(m.jnt_type[j]), 1)
            adr = int(m.jnt_dofadr[j])
            dofs.extend(range(adr, adr + ndof))
        self.passive_dofs = np.array(sorted(set(dofs)), dtype=int)
        moved = self._passive_bodies(passive_ids)
        for name, value in sorted(self.plan.locked_joints.items()):
            j = self._id(mujoco.mjtObj.mjOBJ_JOINT, name)
            if j < 0:
                self.bad(f"locked joint '{name}' is not in the model")
            else:
                self.locked.append((name, int(m.jnt_qposadr[j]), float(value)))

        seen: set[str] = set()
        for index, rec in enumerate(self.plan.pairs):
            if rec.name in seen:
                self.bad(f"pair '{rec.name}' appears twice in pairs")
                continue
            seen.add(rec.name)
            b1 = self._id(mujoco.mjtObj.mjOBJ_BODY, rec.body1)
            b2 = self._id(mujoco.mjtObj.mjOBJ_BODY, rec.body2)
            if b1 < 0 or b2 < 0:
                missing = rec.body1 if b1 < 0 else rec.body2
                self.bad(f"pair '{rec.name}': body '{missing}' is not in the model")
                continue
            g1 = self._resolve_geoms(rec, 1)
            g2 = self._resolve_geoms(rec, 2)
            if g1 is None or g2 is None:
                continue
            # body1 is the robot side by convention; the object side is the body a passive
            # joint moves (body2 preferred when both are).
            object_side = 2 if b2 in moved else 1 if b1 in moved else 0
            pair = _Pair(
                rec=rec,
                index=index,
                body1=b1,
                body2=b2,
                geoms=tuple((a, b) for a in g1 for b in g2),
                object_side=object_side,
            )
            self.pairs.append(pair)
            self.by_name[rec.name] = pair
            if rec.keep_face:
                self._resolve_faces(pair)

    def _resolve_faces(self, pair: _Pair) -> None:
        """The faces of a keep_face pair's object-side boxes; coplanar faces (in the body's
        frame, at the model's reference pose) are one plane, one id."""
        m, d = self.m, self.d
        name = pair.rec.name
        if pair.object_side == 0:
            self.bad(f"pair '{name}' keeps its face, but neither of its bodies is passive")
            return
        body = pair.body2 if pair.object_side == 2 else pair.body1
        geoms = sorted({b if pair.object_side == 2 else a for a, b in pair.geoms})
        d.qpos[:] = m.qpos0
        mujoco.mj_kinematics(m, d)
        rb = d.xmat[body].reshape(3, 3)
        planes: list[tuple[np.ndarray, float]] = []
        faces: list[tuple[int, int, float, int]] = []
        for g in geoms:
            if int(m.geom_type[g]) != int(mujoco.mjtGeom.mjGEOM_BOX):
                self.bad(f"pair '{name}' keeps its face, but its object geom {g} is not a box")
                return
            rg = d.geom_xmat[g].reshape(3, 3)
            for axis in range(3):
                for sign in (1.0, -1.0):
                    n_body = rb.T @ (sign * rg[:, axis])
                    centre = rb.T @ (d.geom_xpos[g] - d.xpos[body])
                    off = float(n_body @ centre) + float(m.geom_size[g, axis])
                    ids = [
                        t
                        for t, (n2, o2) in enumerate(planes)
                        if float(n_body @ n2) > 1.0 - 1e-9 and abs(off - o2) < 1e-9
                    ]
                    if not ids:
                        ids = [len(planes)]
                        planes.append((n_body, off))
                    faces.append((g, axis, sign, ids[0]))
        # the planes a contact can push on: where the passive coordinates move the face's
        # centre along its normal (not the top of a planar block: a contact there neither
        # pushes nor pulls, and it may not carry the contact from one side to another)
        push = 0
        for g, axis, sign, plane in faces:
            rg = d.geom_xmat[g].reshape(3, 3)
            n = sign * rg[:, axis]
            centre = d.geom_xpos[g] + float(m.geom_size[g, axis]) * n
            local = rb.T @ (centre - d.xpos[body])
            Jo = self._motion_range(m.qpos0.copy(), body, local)
            if float(np.linalg.norm(effective_normal(Jo, n))) >= _PUSH_NORMAL:
                push |= 1 << plane
        self.faces[name] = (self.pairs.index(pair), faces, push)

    # --- how fast a segment can close a gap ---------------------------------------------

    def _geom_levers(self, g: int) -> np.ndarray:
        """(nv,): per tangent dof, a bound on the speed of any point of geom g per unit of
        that dof's rate: 1 for a slide, and for a rotation the distance from its anchor to
        the geom's farthest point, bounded along the kinematic chain by the body offsets
        (a rotation about an offset anchor moves its body's origin by twice the offset)."""
        m = self.m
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
                if kind == _FREE:
                    out[adr : adr + 3] = 1.0
                    out[adr + 3 : adr + 6] = lever
                elif kind == _BALL:
                    out[adr : adr + 3] = lever
                elif kind == _HINGE:
                    out[adr] = lever
                else:
                    out[adr] = 1.0
            reach += float(np.linalg.norm(m.body_pos[b])) + offsets
            b = int(m.body_parentid[b])
        return out

    def _pair_levers(self, pair: _Pair, geom_levers: dict[int, np.ndarray]) -> np.ndarray:
        """(nv,): a bound on how fast each tangent dof can change the pair's gap; a dof that
        moves both sides moves them rigidly together and changes nothing. `geom_levers`
        holds each geom's `_geom_levers`, filled as they are first needed."""

        def levers(g: int) -> np.ndarray:
            if g not in geom_levers:
                geom_levers[g] = self._geom_levers(g)
            return geom_levers[g]

        side1 = np.max([levers(a) for a in {a for a, _ in pair.geoms}], axis=0)
        side2 = np.max([levers(b) for b in {b for _, b in pair.geoms}], axis=0)
        both = (side1 > 0) & (side2 > 0)
        return np.where(both, 0.0, side1 + side2)

    def _pair_gap(self, pair: _Pair) -> float:
        """The pair's gap at the configuration the MjData holds [m]."""
        m, d = self.m, self.d
        return min(mujoco.mj_geomDistance(m, d, a, b, _DISTMAX, None) for a, b in pair.geoms)

    def _sweep(self, span: str, q0: np.ndarray, dq: np.ndarray, e0: _Eval, e1: _Eval) -> None:
        """Every pair along q(t) = integratePos(q0, dq, t), t in (0, 1), continuously: from a
        gap with margin g above what the pair may not cross (-contact_tol for a contact
        pair, 0 for an apart one), no point can close it before t advances by g / rate,
        with rate = sum |dq| x lever bound; so stepping by that much and evaluating there
        crosses no surface unseen (conservative advancement). A pair already past its
        bound at either waypoint is reported there, not again here."""
        m, d = self.m, self.d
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
                if steps and margin <= (0.0 if pair.rec.contact else _CONE_ABS_SLACK):
                    what = "penetrates" if pair.rec.contact else "touches"
                    self.bad(
                        f"{span}: pair '{pair.rec.name}' {what} between the waypoints: gap "
                        f"{_g(phi)} m at t = {t:.4f} of the segment (must stay "
                        f"{'>= ' + _g(floor) if pair.rec.contact else '> 0'} m)"
                    )
                    break
                t += margin / rate
                if t >= 1.0:
                    break
                steps += 1
                if steps > _MAX_SUBSTEPS:
                    self.bad(
                        f"{span}: pair '{pair.rec.name}' stays within {_g(margin)} m of its "
                        f"bound for over {_MAX_SUBSTEPS} sub-steps: it cannot be shown clear"
                    )
                    break
                q[:] = q0
                mujoco.mj_integratePos(m, q, dq, t)
                d.qpos[:] = q
                mujoco.mj_kinematics(m, d)
                phi = self._pair_gap(pair)
                self.max_pen = max(self.max_pen, -phi)
            self.substeps += steps

    # --- evaluation ----------------------------------------------------------------------

    def _evaluate(self, qpos: np.ndarray) -> _Eval:
        m, d = self.m, self.d
        d.qpos[:] = qpos
        # Geom poses are all mj_geomDistance needs; nothing else of mj_forward is used.
        mujoco.mj_kinematics(m, d)
        phi = np.full(len(self.pairs), np.inf)
        fromto = np.zeros((len(self.pairs), 6))
        argmin = np.zeros(len(self.pairs), dtype=int)
        scratch = np.zeros(6)
        for i, pair in enumerate(self.pairs):
            for k, (g1, g2) in enumerate(pair.geoms):
                dist = mujoco.mj_geomDistance(m, d, g1, g2, _DISTMAX, scratch)
                if dist < phi[i]:
                    phi[i] = dist
                    fromto[i] = scratch
                    argmin[i] = k
        if len(self.pairs):
            self.max_pen = max(self.max_pen, float(-phi.min()))
        return _Eval(
            phi=phi,
            fromto=fromto,
            argmin=argmin,
            xpos=d.xpos.copy(),
            xmat=d.xmat.copy(),
            geom_xpos=d.geom_xpos.copy(),
            geom_xmat=d.geom_xmat.copy(),
        )

    # --- 1. configurations ---------------------------------------------------------------

    def _check_qpos(self, k: int, q: list[float]) -> np.ndarray | None:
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
            if jtype in (_FREE, _BALL):
                quat = qpos[adr + 3 : adr + 7] if jtype == _FREE else qpos[adr : adr + 4]
                norm = float(np.linalg.norm(quat))
                if abs(norm - 1.0) > _SLACK:
                    self.bad(
                        f"waypoint {k}: joint '{name}' quaternion has norm {_g(norm)} "
                        f"(must be 1 within {_SLACK:g})"
                    )
            if not m.jnt_limited[j]:
                continue
            lo, hi = (float(v) for v in m.jnt_range[j])
            if jtype == _BALL:
                angle = _quat_angle(qpos[adr : adr + 4], np.array([1.0, 0.0, 0.0, 0.0]))
                if angle > hi + _SLACK:
                    self.bad(
                        f"waypoint {k}: ball joint '{name}' turned {_g(angle)} rad, beyond "
                        f"its limit {_g(hi)} rad"
                    )
            elif jtype != _FREE and not lo - _SLACK <= qpos[adr] <= hi + _SLACK:
                self.bad(
                    f"waypoint {k}: joint '{name}' = {_g(qpos[adr])} is outside its range "
                    f"[{_g(lo)}, {_g(hi)}]"
                )
        for name, adr, value in self.locked:
            got = qpos[adr]
            if abs(got - value) > _SLACK:
                self.bad(f"waypoint {k}: locked joint '{name}' = {_g(got)}, locked at {_g(value)}")
        return qpos

    # --- 2, 3, 6 at one waypoint ---------------------------------------------------------

    def _check_gaps(self, where: str, ev: _Eval) -> None:
        for pair, phi in zip(self.pairs, ev.phi, strict=True):
            name = pair.rec.name
            if phi < -self.tol:
                self.bad(
                    f"{where}: pair '{name}' penetrates: gap {_g(phi)} m < -contact_tol = "
                    f"{_g(-self.tol)} m"
                )
            elif not pair.rec.contact and phi <= 0.0:
                self.bad(f"{where}: apart pair '{name}' touches: gap {_g(phi)} m (must be > 0)")

    def _check_labels(self, k: int, active: list[str], ev: _Eval | None) -> None:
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
                    f"waypoint {k}: pair '{name}' is listed active but its gap {_g(phi)} m > "
                    f"contact_tol = {_g(self.tol)} m"
                )
            # The planner labels A(q) = {gap <= tol}; a relative margin absorbs rounding.
            elif name not in listed and phi <= self.tol - 1e-4 * self.tol - _SLACK:
                self.bad(
                    f"waypoint {k}: pair '{name}' is not listed active but its gap {_g(phi)} m "
                    f"<= contact_tol = {_g(self.tol)} m"
                )

    def _check_faces(self, k: int, active: list[str], ev: _Eval | None) -> None:
        """A held keep_face contact's object point stays on a face it was on when made: the
        planes its witness point lies on (within contact_tol), intersected over the
        waypoints it is held, never run out."""
        listed = set(active)
        kept: dict[str, int] = {}
        for name, (i, faces, push) in self.faces.items():
            if name not in listed or ev is None:
                continue
            pair = self.pairs[i]
            p = ev.fromto[i, 3:] if pair.object_side == 2 else ev.fromto[i, :3]
            on = 0
            for g, axis, sign, plane in faces:
                local = ev.geom_xmat[g].reshape(3, 3).T @ (p - ev.geom_xpos[g])
                half = self.m.geom_size[g]
                rest = [a for a in range(3) if a != axis]
                if abs(sign * local[axis] - half[axis]) <= self.tol and all(
                    abs(local[a]) <= half[a] + self.tol for a in rest
                ):
                    on |= 1 << plane
            before = self.on_faces.get(name)
            # only the faces it can push on count; on none of them (the top of a planar
            # block) it keeps those it had
            pushed = on & push
            if on and not pushed:
                if before is not None:
                    kept[name] = before
                continue
            now = pushed if before is None else before & pushed
            if now == 0:
                if before is None:
                    self.bad(
                        f"waypoint {k}: pair '{name}' is held but its point on the object lies "
                        f"on none of its faces"
                    )
                else:
                    self.bad(
                        f"waypoints {k - 1}-{k}: pair '{name}' keeps its face, but its contact "
                        f"moves onto another face of the object while held (a face change "
                        f"must break the contact and make it again)"
                    )
                now = pushed
            kept[name] = now
        self.on_faces = kept

    def _world(self, ev: _Eval, body: int, local: Sequence[float]) -> np.ndarray:
        return ev.xpos[body] + ev.xmat[body].reshape(3, 3) @ np.asarray(local, dtype=float)

    def _check_anchors(
        self, k: int, active: list[str], anchors: dict[str, list[list[float]]], ev: _Eval | None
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
            p1 = self._world(ev, pair.body1, l1)
            p2 = self._world(ev, pair.body2, l2)
            sep = float(np.linalg.norm(p1 - p2))
            if sep > self.tol + _GOAL_SLACK:
                self.bad(
                    f"waypoint {k}: sticking pair '{name}' anchors are {_g(sep)} m apart in the "
                    f"world (> contact_tol = {_g(self.tol)} m)"
                )

    # --- 4, 5, 6 on a segment ------------------------------------------------------------

    def _check_segment(self, k: int, q0: np.ndarray, q1: np.ndarray, e0: _Eval, e1: _Eval) -> None:
        m = self.m
        w0, w1 = self.plan.waypoints[k - 1], self.plan.waypoints[k]
        a0, a1 = set(w0.active), set(w1.active)
        dq = np.zeros(m.nv)
        mujoco.mj_differentiatePos(m, dq, 1.0, q0, q1)
        moved = float(np.abs(dq[self.passive_dofs]).max()) if self.passive_dofs.size else 0.0
        span = f"waypoints {k - 1}-{k}"
        if moved > _MOVE_EPS:
            for idx, labels in ((k - 1, a0), (k, a1)):
                n = sum(1 for p in self.pairs if p.rec.support and p.rec.name in labels)
                if n < self.plan.min_contacts:
                    self.bad(
                        f"{span}: passive coordinates move (max |dq| = {_g(moved)}) but "
                        f"waypoint {idx} lists {n} active support contact(s), "
                        f"min_contacts = {self.plan.min_contacts}"
                    )
            for i, pair in enumerate(self.pairs):
                if pair.rec.contact and pair.rec.name in a0 and pair.rec.name in a1:
                    self._check_cone(span, i, pair, e0, e1)
        for pair in self.pairs:
            name = pair.rec.name
            if pair.rec.stick and name in a0 and name in a1:
                l0, l1 = w0.anchors.get(name), w1.anchors.get(name)
                if l0 is not None and l1 is not None and l0 != l1:
                    self.bad(
                        f"{span}: sticking pair '{name}' stays active but its anchors change "
                        f"from {l0} to {l1}"
                    )

    def _motion_range(self, q0: np.ndarray, body: int, local: np.ndarray) -> np.ndarray:
        """(3, k) finite-difference velocities of a body point per passive dof at q0."""
        m, d = self.m, self.d
        cols = []
        for dof in self.passive_dofs.tolist():
            dq = np.zeros(m.nv)
            dq[dof] = 1e-6
            q = q0.copy()
            mujoco.mj_integratePos(m, q, dq, 1.0)
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            w = d.xpos[body] + d.xmat[body].reshape(3, 3) @ local
            cols.append(w)
        d.qpos[:] = q0
        mujoco.mj_kinematics(m, d)
        base = d.xpos[body] + d.xmat[body].reshape(3, 3) @ local
        return (np.array(cols) - base).T / 1e-6

    def _inward_normal(self, i: int, pair: _Pair, ev: _Eval) -> tuple[np.ndarray, np.ndarray]:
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
                grad[axis] += sign * mujoco.mj_geomDistance(self.m, d, g1, g2, _DISTMAX, None)
        d.geom_xpos[g_obj] = ev.geom_xpos[g_obj]
        norm = float(np.linalg.norm(grad))
        return p_obj, grad / norm if norm > 0.0 else np.array([0.0, 0.0, 1.0])

    def _check_cone(self, span: str, i: int, pair: _Pair, e0: _Eval, e1: _Eval) -> None:
        """The contact point on the object moves within cone_deg of the 3-D inward normal
        (a support pair) or at least not away from the robot (any other contact: no pull)."""
        if pair.object_side == 0:
            return  # neither body moves with the passive coordinates
        p_obj, n = self._inward_normal(i, pair, e0)
        body = pair.body2 if pair.object_side == 2 else pair.body1
        local = e0.xmat[body].reshape(3, 3).T @ (p_obj - e0.xpos[body])
        v = self._world(e1, body, local) - p_obj
        speed = float(np.linalg.norm(v))
        cone = pair.rec.cone_deg if pair.rec.support else 90.0
        cos_a = math.cos(math.radians(cone))
        vn = float(v @ n)
        if vn < cos_a * speed - _CONE_REL_SLACK * speed - _CONE_ABS_SLACK:
            angle = math.degrees(math.acos(max(-1.0, min(1.0, vn / speed))))
            rule = f"cone {_g(cone)} deg" if pair.rec.support else "a contact never pulls"
            self.bad(
                f"{span}: pair '{pair.rec.name}' leaves its contact cone: the contact point "
                f"on the object moves {_g(speed)} m at {_g(angle)} deg from the 3-D inward "
                f"normal ({_g(n[0])}, {_g(n[1])}, {_g(n[2])}) ({rule}, v.n = {_g(vn)} m)"
            )

    def _check_start(self, qpos: np.ndarray) -> None:
        start = self.start
        assert start is not None
        if start.shape != qpos.shape:
            self.bad(f"waypoint 0: the task's start has {start.size} values, qpos {qpos.size}")
            return
        off = np.abs(qpos - start)
        if float(off.max(initial=0.0)) > _START_SLACK:
            j = int(np.argmax(off))
            self.bad(
                f"waypoint 0: qpos[{j}] = {_g(qpos[j])} is not the task's start {_g(start[j])} "
                f"(off by {_g(off[j])}; the first waypoint must be the start)"
            )

    # --- 7. goal ---------------------------------------------------------------------------

    def _check_goal(self, k: int, qpos: np.ndarray | None, active: list[str]) -> None:
        goal, m = self.plan.goal, self.m
        last = f"goal at the last waypoint {k}"

        def adr_of(name: str, recorded: int) -> int | None:
            j = self._id(mujoco.mjtObj.mjOBJ_JOINT, name)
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
            err = abs(_wrap(err) if jg.angle else err)
            if err > jg.tol + _GOAL_SLACK:
                self.bad(
                    f"{last}: joint '{jg.joint}' = {_g(qpos[adr])}, target {_g(jg.value)} "
                    f"± {_g(jg.tol)} (off by {_g(err)})"
                )
        if goal.se2 is not None:
            s = goal.se2
            adrs = [adr_of(n, a) for n, a in zip(s.joints, s.qposadr, strict=True)]
            if None not in adrs:
                ax, ay, ayaw = (int(a) for a in adrs if a is not None)
                dist = math.hypot(qpos[ax] - s.x, qpos[ay] - s.y)
                dyaw = abs(_wrap(qpos[ayaw] - s.yaw))
                if dist > s.pos_tol + _GOAL_SLACK:
                    self.bad(
                        f"{last}: se2 position ({_g(qpos[ax])}, {_g(qpos[ay])}) is {_g(dist)} m "
                        f"from ({_g(s.x)}, {_g(s.y)}), pos_tol = {_g(s.pos_tol)} m"
                    )
                if dyaw > s.yaw_tol + _GOAL_SLACK:
                    self.bad(
                        f"{last}: se2 yaw {_g(qpos[ayaw])} rad is {_g(dyaw)} rad from "
                        f"{_g(s.yaw)} rad, yaw_tol = {_g(s.yaw_tol)} rad"
                    )
        if goal.ball is not None:
            b = goal.ball
            adr = adr_of(b.joint, b.qposadr)
            if adr is not None:
                angle = _quat_angle(qpos[adr : adr + 4], np.asarray(b.quat, dtype=float))
                if angle > b.tol + _GOAL_SLACK:
                    self.bad(
                        f"{last}: ball joint '{b.joint}' is {_g(angle)} rad from the target "
                        f"quaternion {b.quat}, tol = {_g(b.tol)} rad"
                    )

    # --- the walk ----------------------------------------------------------------------------

    def run(self) -> CheckReport:
        plan = self.plan
        self._resolve()
        if plan.status not in _STATUSES:
            self.bad(f"status '{plan.status}' is not one of {', '.join(_STATUSES)}")
        elif plan.solved != (plan.status == "solved"):
            self.bad(f"solved is {plan.solved} but status is '{plan.status}'")
        if plan.solved and not plan.waypoints:
            self.bad("the plan is solved but has no waypoints")
        geom_levers: dict[int, np.ndarray] = {}
        self.levers = [self._pair_levers(pair, geom_levers) for pair in self.pairs]

        checked_waypoints = 0
        makes = breaks = 0
        prev: tuple[np.ndarray, _Eval] | None = None
        qpos: np.ndarray | None = None
        for k, wp in enumerate(plan.waypoints):
            # 9. moves
            if k == 0 and wp.move != "start":
                self.bad(f"waypoint 0: move is '{wp.move}', the first waypoint's must be 'start'")
            elif k > 0 and wp.move not in _MOVES:
                self.bad(f"waypoint {k}: unknown move '{wp.move}'; moves are: {', '.join(_MOVES)}")
            # 8. counts from the labels
            if k > 0:
                before = set(plan.waypoints[k - 1].active)
                makes += len(set(wp.active) - before)
                breaks += len(before - set(wp.active))
            # 1. configuration
            qpos = self._check_qpos(k, wp.qpos)
            if k == 0 and qpos is not None and self.start is not None:
                self._check_start(qpos)
            ev = None
            if qpos is not None:
                ev = self._evaluate(qpos)
                checked_waypoints += 1
                self._check_gaps(f"waypoint {k}", ev)  # 2.
            self._check_labels(k, wp.active, ev)  # 3.
            self._check_anchors(k, wp.active, wp.anchors, ev)  # 6.
            self._check_faces(k, wp.active, ev)  # 10.
            if qpos is not None and ev is not None:
                if prev is not None:
                    q0, e0 = prev
                    dq = np.zeros(self.m.nv)
                    mujoco.mj_differentiatePos(self.m, dq, 1.0, q0, qpos)
                    self._sweep(f"waypoints {k - 1}-{k}", q0, dq, e0, ev)  # 2. between them
                    self._check_segment(k, q0, qpos, e0, ev)  # 4, 5, 6.
                prev = (qpos, ev)
            else:
                prev = None
        if plan.solved and plan.waypoints:
            last = len(plan.waypoints) - 1
            self._check_goal(last, qpos, plan.waypoints[last].active)  # 7.
        if makes != plan.stats.makes:
            self.bad(f"counts: the waypoint labels make {makes}, stats.makes = {plan.stats.makes}")
        if breaks != plan.stats.breaks:
            self.bad(
                f"counts: the waypoint labels break {breaks}, stats.breaks = {plan.stats.breaks}"
            )
        return CheckReport(
            ok=self.count == 0,
            solved=bool(plan.solved),
            status=str(plan.status),
            violations=list(self.messages),
            violation_count=self.count,
            checked_waypoints=checked_waypoints,
            checked_substeps=self.substeps,
            makes=makes,
            breaks=breaks,
            max_penetration=self.max_pen,
            start_checked=self.start is not None,
        )
