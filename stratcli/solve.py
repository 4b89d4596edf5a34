"""Planning one task end to end: scene, space, planner, and the plan record it yields."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from stratcli.errors import PlanningError, StratError
from stratcli.fileio import check_writable
from stratcli.plan import (
    GoalRecord,
    PairRecord,
    Plan,
    Stats,
    check_outputs,
    relative_posix,
    save_plan,
    scene_file_name,
)
from stratcli.plan import Waypoint as PlanWaypoint
from stratcli.planner import Planner, PlanResult
from stratcli.scale import SCALED
from stratcli.scene import Scene, load_scene
from stratcli.space import StratifiedSpace
from stratcli.stratum import licq_rank, stack_rows

__all__ = ["Outcome", "plan_scene", "plan_task", "default_plan_path", "check_start", "to_plan"]


@dataclass(frozen=True)
class Outcome:
    """A planning run: the result, the plan record and where it was written (if it was)."""

    result: PlanResult
    plan: Plan
    path: Path | None
    derived: dict[str, float]  # the scaled settings the task left unset, as derived

    @property
    def planning_time_s(self) -> float:
        """Wall time of the search [s]; measured, so kept here and not in the plan file."""
        return self.result.stats.planning_time_s


def default_plan_path(scene: Scene, seed: int, root: Path | None = None) -> Path:
    """results/<task>/plans/seed<NNNN>.json (under `root`, default the working directory)."""
    base = Path("results") if root is None else root
    return base / scene.name / "plans" / f"seed{seed:04d}.json"


def check_start(space: StratifiedSpace) -> None:
    """Refuse a start that penetrates, lies outside its limits, or violates LICQ.

    Raises:
        PlanningError: naming the task file and the pair and depth, the joint, or the
            active set.
    """
    file = space.scene.task_path
    q = space.start_q
    bad = space.in_collision(q)
    if bad:
        i, phi = bad[0]
        p = space.pairs[i]
        what = "penetrates" if p.contact else "touches (it must stay apart)"
        raise PlanningError(
            f"{file}: the start configuration {what}: pair '{p.name}' ({p.body1} / "
            f"{p.body2}) has signed distance {phi:.4g} m; move `start.qpos` so that every "
            f"pair is apart or within the contact tolerance {space.contact_tol:g} m."
        )
    if not space.proj.within_limits(q):
        m = space.model
        for j in range(m.njnt):
            adr = m.jnt_qposadr[j]
            if m.jnt_limited[j] and not (
                m.jnt_range[j][0] - 1e-9 <= q[adr] <= m.jnt_range[j][1] + 1e-9
            ):
                lo, hi = m.jnt_range[j]
                raise PlanningError(
                    f"{file}: the start configuration is outside the limits of joint "
                    f"'{m.joint(j).name}': {q[adr]:.4g} not in [{lo:.4g}, {hi:.4g}] "
                    "(`start.qpos`)."
                )
    state = space.state_at(q)
    if state.active:
        cols = space.cols_for(state.active)
        rows = stack_rows(space.geo, state.active, state.anchors, cols, space.offset)
        if licq_rank(rows.J) < rows.J.shape[0]:
            names = ", ".join(space.pairs[i].name for i in state.active)
            raise PlanningError(
                f"{file}: the start configuration's active set {{{names}}} violates LICQ: "
                f"the gradients of its contacts are linearly dependent (rank "
                f"{licq_rank(rows.J)} < {rows.J.shape[0]} rows), so its stratum is not a "
                "manifold there; move `start.qpos` off this degenerate contact."
            )


def plan_scene(
    scene: Scene, *, seed: int | None = None, time_limit: float | None = None
) -> PlanResult:
    """Plan on a built scene (the part a benchmark times, after model load)."""
    return plan_space(StratifiedSpace(scene), seed=seed, time_limit=time_limit)


def plan_space(
    space: StratifiedSpace, *, seed: int | None = None, time_limit: float | None = None
) -> PlanResult:
    """Plan on a built space (`plan_scene` after the space is made)."""
    scene = space.scene
    check_start(space)
    planner = Planner(space, seed=scene.seed if seed is None else seed)
    return planner.solve(time_limit=time_limit)


def to_plan(scene: Scene, result: PlanResult, *, seed: int, plan_path: Path) -> Plan:
    """The plan record of a result, with paths relative to where it will be written.

    Everything in it follows from the scene, the seed and the path, so one seed gives one
    file, as long as the search was not cut by its time limit; the planning time is left
    on `result.stats`.
    """
    pairs = scene.pairs
    st = result.stats
    model_name = scene_file_name(scene.name)
    waypoints = [
        PlanWaypoint(
            qpos=[float(x) for x in wp.state.q],
            active=[pairs[i].name for i in wp.state.active],
            move=wp.move,
            anchors={
                pairs[a.pair].name: [[float(x) for x in a.local1], [float(x) for x in a.local2]]
                for a in wp.state.anchors
            },
        )
        for wp in result.path
    ]
    return Plan(
        task=relative_posix(scene.task_path, plan_path.parent),
        task_name=scene.name,
        model=model_name,
        seed=seed,
        solved=result.solved,
        status=result.status.value,
        message=result.status.message,
        stats=Stats(  # no planning time: a plan file holds no wall-clock measurement
            makes=st.makes,
            breaks=st.breaks,
            nodes=st.nodes,
            path_length=st.path_length,
            strata_visited=st.strata_visited,
            extensions=st.extensions,
            rejected_projections=st.rejected_projections,
            goal_distance=st.goal_distance,
        ),
        passive_joints=list(scene.passive_joints),
        locked_joints=dict(scene.locked_joints),
        min_contacts=scene.min_contacts,
        contact_tol=scene.planner.contact_tol,
        pairs=[PairRecord.from_spec(p) for p in pairs],
        goal=GoalRecord.from_spec(scene.goal, pairs),
        waypoints=waypoints,
    )


def plan_task(
    task: str | os.PathLike[str],
    *,
    seed: int | None = None,
    out: Path | None = None,
    time_limit: float | None = None,
    write: bool = True,
) -> Outcome:
    """Load a task, plan it, and write the plan with its model next to it.

    Args:
        task: path of the task YAML.
        seed: random seed (default: the task's `seed`).
        out: plan file path (default: results/<task>/plans/seed<NNNN>.json).
        time_limit: planning wall-time limit [s] (default: the task's planner.time_limit).
        write: write the plan and model files.

    Raises:
        StratError: the task is bad (TaskError, ModelError), its start is (PlanningError),
            or the plan cannot be written where `out` says; all before planning.
    """
    scene = load_scene(task)
    seed = scene.seed if seed is None else seed
    path = default_plan_path(scene, seed) if out is None else Path(out)
    if write:
        _check_out(scene, path)
    space = StratifiedSpace(scene)
    given = scene.planner.model_fields_set
    derived = {k: float(getattr(space.cfg, k)) for k in SCALED if k not in given}
    result = plan_space(space, seed=seed, time_limit=time_limit)
    plan = to_plan(scene, result, seed=seed, plan_path=path)
    if write:
        try:
            save_plan(plan, path, scene.xml, scene.assets)
        except OSError as exc:
            raise StratError(f"cannot write the plan {path}: {exc}") from None
    return Outcome(result, plan, path if write else None, derived)


def _check_out(scene: Scene, path: Path) -> None:
    """Refuse a plan path that cannot be written, or whose files would overwrite one that
    strat did not write, so that planning is not wasted on it."""
    model = path.parent / scene_file_name(scene.name)  # where to_plan puts the model
    if path.name == model.name:
        raise StratError(
            f"the plan file {path} would overwrite its own model (written beside it as "
            f"{model.name}); give the plan another name, e.g. {path.with_suffix('.json')}"
        )
    check_writable(path, what="plan file")
    check_writable(model, what="model file")
    check_outputs(path.parent, model.name, plan_file=path, assets=bool(scene.assets))
