"""The YAML task schema (pydantic, every model `extra="forbid"`) and its loader."""

from __future__ import annotations

import difflib
import math
import os
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PlainValidator,
    ValidationError,
    model_validator,
)
from pydantic_core import PydanticCustomError

from stratcli.config import PlannerConfig
from stratcli.errors import TaskError

__all__ = [
    "BallGoal",
    "Goal",
    "JointGoal",
    "ModelSource",
    "Pair",
    "Physics",
    "QposValue",
    "SE2Goal",
    "Start",
    "Task",
    "dotted_key",
    "load_task",
    "task_from_dict",
]

# A joint's start value once parsed: a number (hinge/slide), a quaternion (w, x, y, z)
# (ball), or a free joint's (x, y, z, qw, qx, qy, qz); quaternions are normalised later.
QposValue = float | tuple[float, ...]


def _rule(message: str, key: str | None = None) -> PydanticCustomError:
    """A schema error whose message is `message`; `key` extends the error's location."""
    ctx: dict[str, Any] = {"detail": message}
    if key is not None:
        ctx["key"] = key
    return PydanticCustomError("task_rule", "{detail}", ctx)


def _number(value: object) -> float | None:
    """`value` as a finite float, or None when it is not a real number (bools are not)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        number = float(value)
    except OverflowError:  # an int too large for a float
        return None
    return number if math.isfinite(number) else None


def _numbers(value: object, n: int) -> tuple[float, ...] | None:
    """`value` as `n` finite floats, or None when it is not a list of `n` real numbers."""
    if not isinstance(value, list | tuple) or len(value) != n:
        return None
    numbers = tuple(_number(v) for v in value)
    return None if any(v is None for v in numbers) else numbers  # type: ignore[return-value]


def _axis_angle_quat(axis: Sequence[float], angle: float) -> tuple[float, float, float, float]:
    """The unit quaternion (w, x, y, z) of a rotation by `angle` [rad] about `axis`."""
    norm = math.sqrt(sum(a * a for a in axis))
    s = math.sin(angle / 2) / norm
    return (math.cos(angle / 2), axis[0] * s, axis[1] * s, axis[2] * s)


_QPOS_EXPECTED = (
    "a number (hinge/slide joint), a quaternion [w, x, y, z] or {axis: [x, y, z], "
    "angle_deg: a} (ball joint), or [x, y, z, qw, qx, qy, qz] (free joint)"
)


def _parse_qpos_value(value: object) -> QposValue:
    """Parses one `start.qpos` entry (see `_QPOS_EXPECTED`)."""
    if (number := _number(value)) is not None:
        return number
    if isinstance(value, list | tuple) and len(value) in (4, 7):
        numbers = _numbers(value, len(value))
        if numbers is not None:
            if math.fsum(q * q for q in numbers[-4:]) < 1e-12:
                raise _rule(f"expected a non-zero quaternion, found {value!r}")
            return numbers
    if isinstance(value, Mapping):
        unknown = sorted(str(k) for k in value if k not in ("axis", "angle_deg"))
        if unknown:
            raise _rule(f"expected only the keys 'axis' and 'angle_deg', found {unknown}")
        axis = _numbers(value.get("axis"), 3)
        angle = _number(value.get("angle_deg"))
        if axis is None or math.fsum(a * a for a in axis) < 1e-12:
            raise _rule(f"expected a non-zero 'axis' [x, y, z], found {value.get('axis')!r}")
        if angle is None:
            raise _rule(f"expected a number 'angle_deg', found {value.get('angle_deg')!r}")
        return _axis_angle_quat(axis, math.radians(angle))
    raise _rule(f"expected {_QPOS_EXPECTED}, found {value!r}")


class _Section(BaseModel):
    """Base of every task section: unknown keys are errors, no NaN or infinity."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class ModelSource(_Section):
    """Where the MuJoCo model comes from: one MJCF file, or a Menagerie robot in a scene."""

    mjcf: str | None = Field(None, min_length=1, description="MJCF path, relative to the YAML")
    robot: str | None = Field(None, min_length=1, description="a mujoco_menagerie robot name")
    entry: str | None = Field(
        None, min_length=1, description="the robot's entry point (default: its default model)"
    )
    scene: str | None = Field(
        None, min_length=1, description="the task's own scene MJCF (relative to the YAML)"
    )
    attach_site: str | None = Field(
        None, min_length=1, description="a scene site the robot is attached at"
    )
    attach_body: str | None = Field(
        None, min_length=1, description="a scene body the robot is attached to (at its frame)"
    )
    prefix: str = Field("", description="name prefix of the attached robot's elements")

    @model_validator(mode="after")
    def _one_source(self) -> ModelSource:
        if (self.mjcf is None) == (self.robot is None):
            raise _rule("expected exactly one of 'mjcf' or 'robot'")
        if self.mjcf is not None:
            for key in ("entry", "scene", "attach_site", "attach_body", "prefix"):
                if key in self.model_fields_set:
                    raise _rule("only allowed with 'robot', not with 'mjcf'", key)
            return self
        if self.scene is None:
            raise _rule("required with 'robot' (the scene MJCF the robot is put into)", "scene")
        if self.attach_site is not None and self.attach_body is not None:
            raise _rule("expected at most one of 'attach_site' or 'attach_body'", "attach_body")
        return self


class Pair(_Section):
    """One `pairs:` entry: two bodies (or globs) whose signed distance the planner tracks."""

    name: str | None = Field(None, min_length=1, description="default '<body1>/<body2>'")
    body1: str = Field(min_length=1, description="body name or fnmatch glob")
    body2: str = Field(min_length=1, description="body name or fnmatch glob")
    attached1: list[Annotated[str, Field(min_length=1)]] | None = Field(
        None,
        min_length=1,
        description="globs of bodies held rigid to body1 (every joint between them locked):"
        " their geoms count as body1's, one rigid body (a gripper's locked fingers with its"
        " hand); body1 must then name one body",
    )
    attached2: list[Annotated[str, Field(min_length=1)]] | None = Field(
        None, min_length=1, description="the same for body2"
    )
    geoms1: list[Annotated[str, Field(min_length=1)]] | None = Field(
        None, min_length=1, description="geom-name globs on body1 (default: collision geoms)"
    )
    geoms2: list[Annotated[str, Field(min_length=1)]] | None = Field(
        None, min_length=1, description="geom-name globs on body2 (default: collision geoms)"
    )
    kind: Literal["contact", "apart"] = Field(
        "contact", description="contact: may touch; apart: must stay apart"
    )
    stick: bool = Field(False, description="sticking contact (contact only)")
    cone_deg: float = Field(90.0, gt=0, le=90, description="contact cone half-angle [deg]")
    support: bool = Field(False, description="counts toward min_contacts (contact only)")
    keep_face: bool = Field(
        False,
        description="a held contact stays on one face of the object's boxes; another face "
        "is a break and a make (contact only)",
    )

    @model_validator(mode="after")
    def _contact_only(self) -> Pair:
        if self.kind == "apart":
            for key in ("stick", "cone_deg", "support", "keep_face"):
                if key in self.model_fields_set:
                    raise _rule("only allowed with kind: contact, found kind: apart", key)
        return self


class Start(_Section):
    """The start configuration: a keyframe, per-joint values over it, or both."""

    keyframe: str | None = Field(None, min_length=1, description="a keyframe of the model")
    qpos: dict[str, Annotated[QposValue, PlainValidator(_parse_qpos_value)]] | None = Field(
        None, description="joint name -> value, over the keyframe"
    )

    @model_validator(mode="after")
    def _something(self) -> Start:
        if self.keyframe is None and not self.qpos:
            raise _rule("expected 'keyframe', a non-empty 'qpos', or both")
        return self


class JointGoal(_Section):
    """A target for one hinge or slide joint, in the joint's units ([m] or [rad])."""

    value: float
    tol: float = Field(gt=0)


class SE2Goal(_Section):
    """A planar pose target over three joints (x slide, y slide, yaw hinge); without
    `yaw_deg` and `yaw_tol_deg` a position-only target (any heading)."""

    joints: tuple[Annotated[str, Field(min_length=1)], ...] = Field(min_length=3, max_length=3)
    x: float  # [m]
    y: float  # [m]
    yaw_deg: float | None = None  # [deg]
    pos_tol: float = Field(gt=0)  # [m]
    yaw_tol_deg: float | None = Field(None, gt=0)  # [deg]

    @model_validator(mode="after")
    def _both_or_neither(self) -> SE2Goal:
        if (self.yaw_deg is None) != (self.yaw_tol_deg is None):
            given, missing = (
                ("yaw_deg", "yaw_tol_deg")
                if self.yaw_tol_deg is None
                else ("yaw_tol_deg", "yaw_deg")
            )
            raise _rule(
                f"expected both yaw_deg and yaw_tol_deg, or neither for a position-only goal "
                f"(any heading); found {given} without {missing}",
                missing,
            )
        return self


class BallGoal(_Section):
    """An orientation target: the start orientation turned about a fixed world axis."""

    joint: str = Field(min_length=1)
    axis: tuple[float, float, float]
    angle_deg: float
    tol_deg: float = Field(gt=0)

    @model_validator(mode="after")
    def _axis_nonzero(self) -> BallGoal:
        if math.fsum(a * a for a in self.axis) < 1e-12:
            raise _rule(f"expected a non-zero axis, found {list(self.axis)}", "axis")
        return self


class Goal(_Section):
    """The goal: every part given must hold at once."""

    joints: dict[str, JointGoal] | None = Field(None, min_length=1)
    se2: SE2Goal | None = None
    ball: BallGoal | None = None
    active: list[Annotated[str, Field(min_length=1)]] | None = Field(None, min_length=1)

    @model_validator(mode="after")
    def _something(self) -> Goal:
        if not (self.joints or self.se2 or self.ball or self.active):
            raise _rule("expected at least one of 'joints', 'se2', 'ball' or 'active'")
        return self


class Physics(_Section):
    """How `strat simulate` replays a plan under MuJoCo's contact dynamics (docs/physics.md)."""

    contact_friction: float = Field(
        0.5, gt=0, description="Coulomb friction between the robot and the object"
    )
    support_friction: float = Field(
        0.3, gt=0, description="Coulomb friction of the table under a planar object (and obstacles)"
    )
    pivot_friction: float = Field(
        0.002, ge=0, description="dry friction torque of an object's pivot joint [N m]"
    )
    pivot_damping: float = Field(
        0.01, ge=0, description="viscous damping of an object's pivot joint [N m s/rad]"
    )
    speed: float = Field(
        0.01, gt=0, description="top speed of any robot point while it touches the object [m/s]"
    )
    free_speed: float = Field(
        0.2, gt=0, description="top speed of any robot point while it touches nothing [m/s]"
    )
    settle: float = Field(0.5, ge=0, description="time held still at the end [s]")
    drive: Literal["kinematic", "servo"] = Field(
        "servo",
        description="how the robot follows the path: kinematic (its joints set each step, "
        "exact) or servo (the robot model's own position actuators track it, with their "
        "gains and force limits, gravity compensated)",
    )
    timestep: float = Field(0.001, gt=0, le=0.01, description="simulation time step [s]")
    contact_time_constant: float = Field(
        0.004,
        gt=0,
        description="time constant of the robot-object and object-obstacle contacts "
        "(MuJoCo's solref, critically damped) [s]: the stiffer, the smaller; at least two "
        "time steps",
    )
    noslip: bool = Field(
        True,
        description="MuJoCo's no-slip pass after each step, so that a contact sticks and "
        "slides by Coulomb's law; false: MuJoCo's soft friction alone, which creeps",
    )

    @model_validator(mode="after")
    def _time_constant_resolved(self) -> Physics:
        if self.contact_time_constant < 2.0 * self.timestep:
            raise _rule(
                f"expected at least two time steps ({2.0 * self.timestep:g} s), found "
                f"{self.contact_time_constant:g}: MuJoCo cannot resolve a stiffer contact "
                "at this time step",
                "contact_time_constant",
            )
        return self


class Task(_Section):
    """A whole task file."""

    name: str = Field(min_length=1)
    description: str = ""
    model: ModelSource
    lock: dict[str, float] = Field(default_factory=dict, description="joints held fixed")
    passive: list[Annotated[str, Field(min_length=1)]] = Field(
        default_factory=list, description="the object's joints"
    )
    pairs: list[Pair] = Field(min_length=1)
    min_contacts: int = Field(1, ge=0, description="support pairs needed to move the object")
    start: Start
    goal: Goal
    planner: PlannerConfig = PlannerConfig.model_validate({})  # frozen: one shared default
    physics: Physics = Physics.model_validate({})  # frozen: one shared default
    seed: int = Field(0, ge=0)


def dotted_key(loc: Sequence[int | str]) -> str:
    """Joins an error location as YAML writes it: `("pairs", 3, "body2")` -> `pairs[3].body2`.

    Args:
        loc: a pydantic error's `loc`.

    Returns:
        The dotted key, or `(top level)` for an empty location.
    """
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part == "[key]":  # pydantic's marker for an error in a mapping's key
            out += " (key)"
        else:
            out += f".{part}" if out else str(part)
    return out or "(top level)"


def _unwrap(annotation: Any) -> list[Any]:
    """The types an annotation may hold, with Optional, Annotated and unions taken apart."""
    origin = typing.get_origin(annotation)
    if origin is Annotated:
        return _unwrap(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType):
        return [t for arg in typing.get_args(annotation) for t in _unwrap(arg)]
    return [annotation]


def _section_at(loc: Sequence[int | str]) -> type[BaseModel] | None:
    """The schema model that location `loc` (from the top of a task) points into."""
    candidates: list[Any] = [Task]
    for part in loc:
        nxt: list[Any] = []
        for cand in candidates:
            origin = typing.get_origin(cand)
            if isinstance(cand, type) and issubclass(cand, BaseModel):
                field = cand.model_fields.get(str(part))
                if field is not None:
                    nxt += _unwrap(field.annotation)
            elif origin in (list, tuple) and isinstance(part, int):
                nxt += [t for arg in typing.get_args(cand) if arg is not ... for t in _unwrap(arg)]
            elif origin is dict:
                nxt += _unwrap(typing.get_args(cand)[1])
        candidates = nxt
    for cand in candidates:
        if isinstance(cand, type) and issubclass(cand, BaseModel):
            return cand
    return None


def _show(value: object, limit: int = 60) -> str:
    """A short rendering of a user's value for an error message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _describe(error: Mapping[str, Any]) -> str:
    """One pydantic error as `key: what was expected, what was found`."""
    loc = tuple(error["loc"])
    ctx = error.get("ctx") or {}
    kind = error["type"]
    if kind == "extra_forbidden":
        unknown = str(loc[-1])
        section = _section_at(loc[:-1])
        valid = list(section.model_fields) if section is not None else []
        close = difflib.get_close_matches(unknown, valid, n=1)
        notes = [f"did you mean {close[0]!r}?"] if close else []
        if valid:
            notes.append(f"valid keys here: {', '.join(valid)}")
        hint = f" ({' '.join(notes)})" if notes else ""
        return f"{dotted_key(loc)}: unknown key {unknown!r}{hint}"
    if kind == "missing":
        return f"{dotted_key(loc)}: required key is missing"
    if kind == "task_rule":
        key = ctx.get("key")
        if key is not None:
            loc = (*loc, key)
        return f"{dotted_key(loc)}: {ctx['detail']}"
    message = str(error["msg"])
    message = message[:1].lower() + message[1:]
    return f"{dotted_key(loc)}: {message}, found {_show(error.get('input'))}"


def _validation_message(path: str, exc: ValidationError) -> str:
    """One paragraph for every problem pydantic found in a task."""
    problems = [_describe(e) for e in exc.errors()]
    shown = problems[:8]
    more = f"; and {len(problems) - len(shown)} more" if len(problems) > len(shown) else ""
    head = "is not a valid task" if len(problems) == 1 else f"has {len(problems)} problems"
    return f"{path} {head}: " + "; ".join(shown) + more + "."


def task_from_dict(data: object, path: str | os.PathLike[str]) -> Task:
    """Validates parsed YAML as a task.

    Args:
        data: the parsed task (normally a mapping).
        path: the task file, named in error messages.

    Returns:
        The validated task.

    Raises:
        TaskError: when `data` does not follow the schema.
    """
    try:
        return Task.model_validate(data)
    except ValidationError as exc:
        raise TaskError(_validation_message(str(path), exc)) from None


class _UniqueKeyLoader(yaml.SafeLoader):
    """A safe YAML loader that rejects a key given twice in one mapping."""


def _construct_unique_mapping(
    loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False
) -> dict[Any, Any]:
    loader.flatten_mapping(node)
    first_line: dict[Any, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)  # type: ignore[no-untyped-call]
        try:
            seen = first_line.get(key)
        except TypeError:  # an unhashable key: construct_mapping reports it
            continue
        if seen is not None:
            raise yaml.constructor.ConstructorError(
                None, None, f"key {key!r} given twice (first on line {seen})", key_node.start_mark
            )
        first_line[key] = key_node.start_mark.line + 1
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
    _construct_unique_mapping,  # type: ignore[arg-type]
)


def load_task(path: str | os.PathLike[str]) -> Task:
    """Reads and validates a YAML task file.

    Args:
        path: the task file.

    Returns:
        The validated task (paths in it stay relative to the file; see `build_scene`).

    Raises:
        TaskError: when the file is missing, unreadable, not YAML, or not a valid task.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise TaskError(f"{path}: no such task file.") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise TaskError(f"{path}: cannot read the task file ({exc}).") from None
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        context = getattr(exc, "context", None)
        detail = f"{problem} ({context})" if context else problem
        raise TaskError(f"{path}: YAML does not parse{where}: {detail}.") from None
    if data is None:
        raise TaskError(f"{path}: the task file is empty; expected a mapping with a task.")
    return task_from_dict(data, path)
