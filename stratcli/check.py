"""Independent re-check of a saved plan against its model file (`strat check`): the report
and its verdict, the entry points, and the walk over the waypoints that applies each rule.

Nothing here is shared with the planner but an angle wrap: the model is loaded from the
MJCF written next to the plan, every gap is recomputed by brute force (`mj_kinematics`,
then `mj_geomDistance` over every geom pair of every pair), and each rule of the stratified
formulation is checked on the waypoints and, continuously, on the segments between them
(sub-steps no longer than a lever-arm bound lets any pair close its gap). The rules live
beside this module: `check_pairs` (the plan read in its model), `check_waypoint` (rules at
one waypoint), `sweep` (the continuous gap check), `check_cone` (the contact cone) and
`check_faces` (kept faces). See `docs/plan-format.md`.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import mujoco
import numpy as np

from stratcli.check_cone import ConeRule
from stratcli.check_faces import FaceRule, effective_normal
from stratcli.check_pairs import (
    BALL,
    FREE,
    KEEP,
    CheckedPair,
    Gaps,
    Tally,
    evaluate,
    fmt,
    resolve_joints,
    resolve_pairs,
)
from stratcli.check_waypoint import WaypointRules
from stratcli.errors import PlanError
from stratcli.plan import Plan, load_plan, plan_model_path
from stratcli.sweep import Sweep
from stratcli.walk import walk_counts

__all__ = [
    "CheckReport",
    "check_plan",
    "check_plan_model",
    "effective_normal",
    "plan_and_model",
    "task_start",
]

_MOVE_EPS = 1e-9  # a passive tangent coordinate changing by more than this moves [m or rad]
_MOVES = ("free", "within", "make", "break")
_STATUSES = ("solved", "time_limit", "node_limit", "failed")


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
        violations=[problem, *report.violations][:KEEP],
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
        if kind in (FREE, BALL):
            adr = int(model.jnt_qposadr[j]) + (3 if kind == FREE else 0)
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


# --- the walk ---------------------------------------------------------------------------


class _Checker:
    """Owns one MjData and walks the plan once, applying each rule where it belongs; `run`
    returns the report."""

    def __init__(self, plan: Plan, model: mujoco.MjModel, start: np.ndarray | None) -> None:
        self.plan = plan
        self.m = model
        self.d = mujoco.MjData(model)
        self.start = start
        self.tally = Tally()
        self.pairs: list[CheckedPair] = []
        self.passive_dofs = np.zeros(0, dtype=int)

    def bad(self, message: str) -> None:
        self.tally.bad(message)

    def _check_segment(
        self, k: int, q0: np.ndarray, q1: np.ndarray, e0: Gaps, e1: Gaps, cone: ConeRule
    ) -> None:
        """Rules 4, 5 and 6 on the segment into waypoint k: a passive motion has its minimum
        of support contacts at both ends and every held contact within its cone, and a
        sticking pair held over it keeps its anchors."""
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
                        f"{span}: passive coordinates move (max |dq| = {fmt(moved)}) but "
                        f"waypoint {idx} lists {n} active support contact(s), "
                        f"min_contacts = {self.plan.min_contacts}"
                    )
            for i, pair in enumerate(self.pairs):
                if pair.rec.contact and pair.rec.name in a0 and pair.rec.name in a1:
                    cone.check(span, i, pair, e0, e1)
        for pair in self.pairs:
            name = pair.rec.name
            if pair.rec.stick and name in a0 and name in a1:
                l0, l1 = w0.anchors.get(name), w1.anchors.get(name)
                if l0 is not None and l1 is not None and l0 != l1:
                    self.bad(
                        f"{span}: sticking pair '{name}' stays active but its anchors change "
                        f"from {l0} to {l1}"
                    )

    def run(self) -> CheckReport:
        plan, m, d, tally = self.plan, self.m, self.d, self.tally
        joints = resolve_joints(plan, m, tally)
        self.passive_dofs = joints.passive_dofs
        faces = FaceRule(m, d, joints.passive_dofs, float(plan.contact_tol), tally)
        self.pairs = resolve_pairs(plan, m, joints.moved, tally, faces.add)
        if plan.status not in _STATUSES:
            self.bad(f"status '{plan.status}' is not one of {', '.join(_STATUSES)}")
        elif plan.solved != (plan.status == "solved"):
            self.bad(f"solved is {plan.solved} but status is '{plan.status}'")
        if plan.solved and not plan.waypoints:
            self.bad("the plan is solved but has no waypoints")
        rules = WaypointRules(plan, m, self.pairs, joints.locked, tally)
        sweep = Sweep(m, d, self.pairs, float(plan.contact_tol), tally)
        cone = ConeRule(m, d, tally)

        checked_waypoints = 0
        # 8. counts from the labels, by the one definition of them
        makes, breaks, _strata = walk_counts([wp.active for wp in plan.waypoints])
        prev: tuple[np.ndarray, Gaps] | None = None
        qpos: np.ndarray | None = None
        for k, wp in enumerate(plan.waypoints):
            # 9. moves
            if k == 0 and wp.move != "start":
                self.bad(f"waypoint 0: move is '{wp.move}', the first waypoint's must be 'start'")
            elif k > 0 and wp.move not in _MOVES:
                self.bad(f"waypoint {k}: unknown move '{wp.move}'; moves are: {', '.join(_MOVES)}")
            # 1. configuration
            qpos = rules.check_qpos(k, wp.qpos)
            if k == 0 and qpos is not None and self.start is not None:
                rules.check_start(qpos, self.start)
            ev = None
            if qpos is not None:
                ev = evaluate(m, d, self.pairs, qpos, tally)
                checked_waypoints += 1
                rules.check_gaps(f"waypoint {k}", ev)  # 2.
            rules.check_labels(k, wp.active, ev)  # 3.
            rules.check_anchors(k, wp.active, wp.anchors, ev)  # 6.
            faces.check(k, wp.active, ev, self.pairs)  # 10.
            if qpos is not None and ev is not None:
                if prev is not None:
                    q0, e0 = prev
                    dq = np.zeros(m.nv)
                    mujoco.mj_differentiatePos(m, dq, 1.0, q0, qpos)
                    sweep.segment(f"waypoints {k - 1}-{k}", q0, dq, e0, ev)  # 2. between them
                    self._check_segment(k, q0, qpos, e0, ev, cone)  # 4, 5, 6.
                prev = (qpos, ev)
            else:
                prev = None
        if plan.solved and plan.waypoints:
            last = len(plan.waypoints) - 1
            rules.check_goal(last, qpos, plan.waypoints[last].active)  # 7.
        if makes != plan.stats.makes:
            self.bad(f"counts: the waypoint labels make {makes}, stats.makes = {plan.stats.makes}")
        if breaks != plan.stats.breaks:
            self.bad(
                f"counts: the waypoint labels break {breaks}, stats.breaks = {plan.stats.breaks}"
            )
        return CheckReport(
            ok=tally.count == 0,
            solved=bool(plan.solved),
            status=str(plan.status),
            violations=list(tally.messages),
            violation_count=tally.count,
            checked_waypoints=checked_waypoints,
            checked_substeps=tally.substeps,
            makes=makes,
            breaks=breaks,
            max_penetration=tally.max_pen,
            start_checked=self.start is not None,
        )
