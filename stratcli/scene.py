"""The compiled scene of a task: the MjModel, resolved names, pairs, start and goal.

`build_scene` puts it together from the task: the model (`stratcli.model`), the locked and
passive joints and the start (here), the pairs (`stratcli.pairs`) and the goal
(`stratcli.goal_spec`). The records of those modules are importable from here too.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from stratcli.config import PlannerConfig
from stratcli.errors import TaskError
from stratcli.goal_spec import GoalSpec, check_goal_clear, resolve_goal
from stratcli.model import (
    BodyInfo,
    GeomInfo,
    JointInfo,
    ModelInfo,
    attach_notes_silenced,
    compile_spec,
    inspect_model,
    model_from_xml,
    task_spec,
)
from stratcli.names import SCALAR, Resolver, fail, listing, object_names, unknown
from stratcli.pairs import PairSpec, check_faces, check_resting_planes, resolve_pairs
from stratcli.task import Physics, Task, load_task

__all__ = [
    "BodyInfo",
    "GeomInfo",
    "GoalSpec",
    "JointInfo",
    "ModelInfo",
    "PairSpec",
    "Scene",
    "build_scene",
    "inspect_model",
    "load_scene",
    "model_from_xml",
]


@dataclass
class Scene:
    """Everything the planner needs, with no YAML left in it.

    `xml` is the compiled scene exported as standalone MJCF. Files it refers to (meshes,
    textures, height fields, skins) are not paths on disk: each is a bare file name whose
    bytes are in `assets`, so `mujoco.MjModel.from_xml_string(xml, assets)` (or
    `model_from_xml(xml, assets)`) rebuilds `model` exactly, from any directory; writing
    `xml` and every `assets` entry into one folder makes `from_xml_path` work too. With no
    mesh or texture files `assets` is empty and `from_xml_string(xml)` alone is enough.
    `model` is the model compiled from `xml` and `assets`, so ids in it match a reload.
    """

    name: str
    task_path: Path
    model: mujoco.MjModel
    xml: str  # standalone MJCF: MjModel.from_xml_string(xml, assets) loads it
    pairs: list[PairSpec]
    passive_joints: tuple[str, ...]
    passive_dofs: np.ndarray  # (k,) int: dof indices of the passive joints
    locked_joints: dict[str, float]  # joint name -> value (hinge/slide only)
    locked_dofs: np.ndarray  # (l,) int: dof indices held fixed throughout
    min_contacts: int  # support pairs that must be active before the object may move
    start_qpos: np.ndarray  # (nq,)
    goal: GoalSpec
    planner: PlannerConfig
    seed: int = 0
    physics: Physics = field(default_factory=lambda: Physics.model_validate({}))
    assets: dict[str, bytes] = field(default_factory=dict)  # files the xml refers to, by name


def _resolve_locks(r: Resolver, lock: Mapping[str, float]) -> tuple[dict[str, float], np.ndarray]:
    locked: dict[str, float] = {}
    dofs: list[int] = []
    for name, value in lock.items():
        key = f"lock.{name}"
        j = r.joint(name, key, SCALAR)
        r.check_range(j, value, key)
        locked[name] = float(value)
        dofs += r.dofs(j)
    return locked, np.array(sorted(dofs), dtype=int)


def _resolve_passive(
    r: Resolver, passive: Sequence[str], lock: Mapping[str, float]
) -> tuple[tuple[str, ...], np.ndarray]:
    """Passive joints in model order, and their dofs."""
    seen: dict[str, int] = {}
    ids: list[int] = []
    for i, name in enumerate(passive):
        key = f"passive[{i}]"
        j = r.joint(name, key)
        if name in seen:
            raise fail(
                r.where(key),
                f"expected each joint once, found {name!r} also at passive[{seen[name]}]",
            )
        if name in lock:
            raise fail(
                r.where(key),
                f"expected a joint that is not locked, found {name!r} also in lock "
                f"(lock.{name}); a joint is either passive or locked",
            )
        seen[name] = i
        ids.append(j)
    ids.sort()
    dofs = [d for j in ids for d in r.dofs(j)]
    return tuple(r.joint_names[j] for j in ids), np.array(dofs, dtype=int)


def _normalise_quaternions(model: mujoco.MjModel, qpos: np.ndarray) -> None:
    """Makes the quaternion of every ball and free joint unit length, in place."""
    free, ball = int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)
    for j in range(model.njnt):
        kind = int(model.jnt_type[j])
        if kind not in (ball, free):
            continue
        adr = int(model.jnt_qposadr[j]) + (3 if kind == free else 0)
        norm = float(np.linalg.norm(qpos[adr : adr + 4]))
        if norm > 1e-12:
            qpos[adr : adr + 4] /= norm
        else:
            qpos[adr : adr + 4] = (1.0, 0.0, 0.0, 0.0)


def _resolve_start(r: Resolver, task: Task, locked: Mapping[str, float]) -> np.ndarray:
    """qpos0, then the keyframe, then `start.qpos`, then the locked values."""
    model = r.model
    qpos = model.qpos0.copy()  # (nq,)
    start = task.start
    if start.keyframe is not None:
        k = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, start.keyframe)
        if k < 0:
            keys = object_names(model, mujoco.mjtObj.mjOBJ_KEY, model.nkey)
            raise unknown(r.where("start.keyframe"), "keyframe", start.keyframe, keys)
        qpos[:] = model.key_qpos[k]
    sizes = {"hinge": 1, "slide": 1, "ball": 4, "free": 7}
    expected = {
        "hinge": "a number [rad]",
        "slide": "a number [m]",
        "ball": "a quaternion [w, x, y, z] or {axis: [x, y, z], angle_deg: a}",
        "free": "[x, y, z, qw, qx, qy, qz]",
    }
    for name, value in (start.qpos or {}).items():
        key = f"start.qpos.{name}"
        j = r.joint(name, key)
        kind = r.joint_type(j)
        values = (value,) if isinstance(value, float) else tuple(value)
        if len(values) != sizes[kind]:
            raise fail(
                r.where(key),
                f"expected {expected[kind]} for the {kind} joint {name!r}, found {value!r}",
            )
        if kind in SCALAR:
            r.check_range(j, values[0], key)
        adr = int(model.jnt_qposadr[j])
        qpos[adr : adr + len(values)] = values
    for name, value in locked.items():
        qpos[model.jnt_qposadr[r.joint_ids[name]]] = value
    _normalise_quaternions(model, qpos)
    return qpos


def build_scene(task: Task, task_path: str | os.PathLike[str]) -> Scene:
    """Builds the MuJoCo model of a task and resolves every name in the task to ids.

    Args:
        task: the validated task.
        task_path: the task's YAML file; relative MJCF paths in the task start from its
            folder, and error messages name it.

    Returns:
        The scene, ready for planning.

    Raises:
        TaskError: when a name, value or path in the task does not fit the model.
        ModelError: when MuJoCo rejects the model, or a Menagerie robot cannot be fetched.
    """
    file = str(task_path)
    try:
        path = Path(task_path).absolute().resolve()
    except (OSError, ValueError) as exc:
        raise TaskError(f"{file}: not a usable task path ({exc}).") from None
    with attach_notes_silenced():
        spec, hint = task_spec(task.model, path.parent, file)
        model, xml, assets = compile_spec(spec, file, hint)
    r = Resolver(model, file)
    locked, locked_dofs = _resolve_locks(r, task.lock)
    passive, passive_dofs = _resolve_passive(r, task.passive, task.lock)
    pairs, entry_pairs, origin = resolve_pairs(r, task.pairs, locked)
    check_faces(r, pairs, origin, passive)
    support = [p.name for p in pairs if p.support]
    if passive and task.min_contacts > len(support):
        raise fail(
            r.where("min_contacts"),
            f"expected at most {len(support)} (the pairs with support: true: "
            f"{listing(support)}), found {task.min_contacts}; the object could never move",
        )
    start_qpos = _resolve_start(r, task, locked)
    check_resting_planes(r, pairs, origin, start_qpos, passive_dofs)
    goal = resolve_goal(r, task, passive, start_qpos, pairs, entry_pairs)
    check_goal_clear(r, goal, start_qpos, pairs, passive_dofs)
    return Scene(
        name=task.name,
        task_path=path,
        model=model,
        xml=xml,
        pairs=pairs,
        passive_joints=passive,
        passive_dofs=passive_dofs,
        locked_joints=locked,
        locked_dofs=locked_dofs,
        min_contacts=task.min_contacts,
        start_qpos=start_qpos,
        goal=goal,
        planner=task.planner,
        seed=task.seed,
        physics=task.physics,
        assets=assets,
    )


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Reads a YAML task file and builds its scene (`load_task` then `build_scene`).

    Args:
        path: the task file.

    Returns:
        The scene.

    Raises:
        TaskError: when the file or a name in it is wrong.
        ModelError: when the model cannot be built.
    """
    return build_scene(load_task(path), path)
