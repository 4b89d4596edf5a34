"""The records of a plan file, as pydantic dataclasses: one class per concept, for code and file.

A record is built in code with its keyword arguments (numbers are coerced, so numpy scalars
are welcome) and read from a plan file's JSON text with `from_json`, which is strict: every
key present, no other key, no `"1"` for a number and no `1.0` for an integer. `to_dict`
gives the JSON object a plan file holds, with mapping keys sorted.
"""

from __future__ import annotations

import reprlib
from collections.abc import Mapping, Sequence
from dataclasses import field, fields
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Self

from pydantic import (
    ConfigDict,
    Field,
    TypeAdapter,
    ValidationError,
    ValidationInfo,
    field_serializer,
    model_validator,
)
from pydantic.dataclasses import dataclass
from pydantic_core import PydanticCustomError

from stratcli.task import dotted_key

if TYPE_CHECKING:
    from stratcli.scene import GoalSpec, PairSpec

__all__ = [
    "PLAN_FORMAT",
    "READABLE_FORMATS",
    "MOVES",
    "STATUSES",
    "Waypoint",
    "PairRecord",
    "JointGoalRecord",
    "SE2GoalRecord",
    "BallGoalRecord",
    "GoalRecord",
    "Stats",
    "Plan",
    "describe",
]

PLAN_FORMAT = "stratcli-plan/2"
# Version 1 is version 2 plus `stats.planning_time_s`, a wall-clock time that made two runs
# of one seed differ; its files still read (the time is dropped) so that older results check.
_FORMAT_1 = "stratcli-plan/1"
READABLE_FORMATS = (PLAN_FORMAT, _FORMAT_1)
MOVES = ("start", "free", "within", "make", "break")  # "start" only for waypoint 0
STATUSES = ("solved", "time_limit", "node_limit", "failed")

# extra="forbid": a constructor given an unknown keyword refuses it, as a dataclass does.
_CONFIG = ConfigDict(extra="forbid")

_Point = Annotated[list[float], Field(min_length=3, max_length=3)]
_Anchor = Annotated[list[_Point], Field(min_length=2, max_length=2)]  # [l1, l2]
_Triple = Annotated[list[str], Field(min_length=3, max_length=3)]
_Addresses = Annotated[list[int], Field(min_length=3, max_length=3)]
_Quaternion = Annotated[list[float], Field(min_length=4, max_length=4)]


def _fault(kind: str, *key: str, **ctx: Any) -> PydanticCustomError:
    """A plan-file error of `kind`; `key` extends the location of the record it is raised in."""
    return PydanticCustomError(kind, "{kind}", {"kind": kind, "key": key, **ctx})


_ADAPTERS: dict[type, TypeAdapter[Any]] = {}


def _adapter(cls: type) -> TypeAdapter[Any]:
    """The pydantic adapter of a record class, made once (making one costs a schema build)."""
    if cls not in _ADAPTERS:
        _ADAPTERS[cls] = TypeAdapter(cls)
    return _ADAPTERS[cls]


class _Record:
    """What every record does: the strict file reading and the JSON object."""

    _OPTIONAL: ClassVar[tuple[str, ...]] = ()  # keys a file may leave out (then the default)

    @model_validator(mode="before")
    @classmethod
    def _exact_keys(cls, data: Any, info: ValidationInfo) -> Any:
        # Only in a file (JSON) is every key required: a constructor's defaults stay defaults.
        if info.mode != "json" or not isinstance(data, dict):
            return data
        data = cls._upgrade(data)
        keys = [f.name for f in fields(cls)]  # type: ignore[arg-type]  # each record is one
        for key in keys:
            if key not in data and key not in cls._OPTIONAL:
                raise _fault("missing", key)
        for key in data:
            if key not in keys:
                raise _fault("unknown_key", key, keys=", ".join(keys))
        return data

    @classmethod
    def _upgrade(cls, data: dict[str, Any]) -> dict[str, Any]:
        """The JSON object of an older format as the current one holds it."""
        return data

    @classmethod
    def from_json(cls, text: str | bytes) -> Self:
        """Read the record from JSON text.

        Raises:
            ValidationError: the text is not JSON, or not this record (see `describe`).
        """
        # From the text, not from parsed JSON: in strict mode pydantic takes a dataclass from a
        # JSON object but from Python only as an instance.
        record: Self = _adapter(cls).validate_json(text, strict=True)
        return record

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of this record, keys in field order."""
        data: dict[str, Any] = _adapter(type(self)).dump_python(self)
        return data


def _sorted(mapping: Mapping[str, Any]) -> dict[str, Any]:
    return {k: mapping[k] for k in sorted(mapping)}


@dataclass(frozen=True, config=_CONFIG)
class Waypoint(_Record):
    """One configuration of the hybrid path and the stratum it lies on.

    Attributes:
        qpos: The full configuration, length nq [m, rad, quaternion components].
        active: Names of the active pairs A(q), in pair order.
        move: "start" for the first waypoint, then the move that reached this one:
            "free", "within", "make" or "break".
        anchors: For each sticking pair held here, [l1, l2]: the contact point in the
            body1 frame and the same world point in the body2 frame [m]. Empty when no
            sticking contact is held.
    """

    qpos: list[float]
    active: list[str]
    move: str
    anchors: dict[str, _Anchor] = field(default_factory=dict)

    @field_serializer("anchors")
    def _anchors_sorted(self, anchors: dict[str, _Anchor]) -> dict[str, _Anchor]:
        return _sorted(anchors)


@dataclass(frozen=True, config=_CONFIG)
class PairRecord(_Record):
    """One body pair of the task as the plan saw it (names and model ids of its geoms).

    Attributes:
        name: The pair's name; `Waypoint.active` refers to it.
        body1: The first body (the robot side of a support pair).
        body2: The second body (the object side of a support pair).
        geoms1: Names of body1's geoms that count for the pair's gap ("" if unnamed).
        geoms2: Names of body2's geoms that count for the pair's gap.
        geom_ids1: Model ids of `geoms1`, same order.
        geom_ids2: Model ids of `geoms2`, same order.
        contact: True if the pair may touch; False if it must stay apart.
        stick: True if a held contact sticks (no sliding on either body).
        cone_deg: Half-angle of the contact cone [deg]; 90 means "push, never pull".
        support: True if the pair counts toward the minimum-contact rule.
        filtered: True if the task chose the geoms rather than taking all collision geoms.
        keep_face: True if a held contact stays on one face of the object's boxes (a plan
            without the key reads as False).
    """

    name: str
    body1: str
    body2: str
    geoms1: list[str]
    geoms2: list[str]
    geom_ids1: list[int]
    geom_ids2: list[int]
    contact: bool
    stick: bool = False
    cone_deg: float = 90.0
    support: bool = False
    filtered: bool = False
    keep_face: bool = False

    _OPTIONAL = ("keep_face",)

    @model_validator(mode="after")
    def _an_id_per_geom(self) -> Self:
        for ids, names in (("geom_ids1", self.geoms1), ("geom_ids2", self.geoms2)):
            if len(getattr(self, ids)) != len(names):
                raise _fault("length", ids, length=len(names), actual=len(getattr(self, ids)))
        return self

    @classmethod
    def from_spec(cls, spec: PairSpec) -> Self:
        """The record of a resolved scene pair (its numpy ids become ints)."""
        return cls(
            name=spec.name,
            body1=spec.body1,
            body2=spec.body2,
            geoms1=list(spec.geoms1),
            geoms2=list(spec.geoms2),
            geom_ids1=list(spec.geom_ids1),
            geom_ids2=list(spec.geom_ids2),
            contact=spec.contact,
            stick=spec.stick,
            cone_deg=spec.cone_deg,
            support=spec.support,
            filtered=spec.filtered,
            keep_face=spec.keep_face,
        )


@dataclass(frozen=True, config=_CONFIG)
class JointGoalRecord(_Record):
    """A scalar joint that must end at `value` within `tol` [m or rad]."""

    joint: str
    qposadr: int
    value: float
    tol: float
    angle: bool  # a hinge angle: the error is wrapped to [-pi, pi]


@dataclass(frozen=True, config=_CONFIG)
class SE2GoalRecord(_Record):
    """A planar pose (x [m], y [m], yaw [rad]) given by three scalar joints."""

    joints: _Triple  # names of the x, y and yaw joints
    qposadr: _Addresses  # their qpos addresses
    x: float
    y: float
    yaw: float
    pos_tol: float  # [m], on hypot(dx, dy)
    yaw_tol: float  # [rad], on the wrapped yaw error


@dataclass(frozen=True, config=_CONFIG)
class BallGoalRecord(_Record):
    """An orientation of a ball joint: target quaternion (w, x, y, z), tolerance [rad]."""

    joint: str
    qposadr: int
    quat: _Quaternion
    tol: float  # on the rotation angle between the joint's quaternion and `quat`


@dataclass(frozen=True, config=_CONFIG)
class GoalRecord(_Record):
    """The goal; every part present must hold at the last waypoint of a solved plan."""

    joints: list[JointGoalRecord] = field(default_factory=list)
    se2: SE2GoalRecord | None = None
    ball: BallGoalRecord | None = None
    active: list[str] = field(default_factory=list)  # pair names that must be active

    @classmethod
    def from_spec(cls, goal: GoalSpec, pairs: Sequence[PairSpec]) -> Self:
        """The record of a resolved scene goal (`goal.active` indexes `pairs`)."""
        se2 = None
        if goal.se2 is not None:
            names, adrs, x, y, yaw, pos_tol, yaw_tol = goal.se2
            se2 = SE2GoalRecord(
                joints=list(names),
                qposadr=list(adrs),
                x=x,
                y=y,
                yaw=yaw,
                pos_tol=pos_tol,
                yaw_tol=yaw_tol,
            )
        ball = None
        if goal.ball is not None:
            name, adr, quat, tol = goal.ball
            ball = BallGoalRecord(joint=name, qposadr=adr, quat=list(quat), tol=tol)
        return cls(
            joints=[
                JointGoalRecord(joint=j, qposadr=a, value=v, tol=t, angle=ang)
                for j, a, v, t, ang in goal.joints
            ],
            se2=se2,
            ball=ball,
            active=[pairs[i].name for i in goal.active],
        )


@dataclass(frozen=True, config=_CONFIG)
class Stats(_Record):
    """What the search did. Counts are over the returned path unless said otherwise.

    Only what the seed determines is here; the planning time, a wall-clock measurement,
    is not (it is `PlanResult.stats.planning_time_s`), so a plan file is reproducible.
    """

    makes: int = 0  # contacts made along the path (sum of |A_k minus A_k-1|)
    breaks: int = 0  # contacts broken along the path (sum of |A_k-1 minus A_k|)
    nodes: int = 0  # nodes of the tree
    path_length: float = 0.0  # sum of geodesic steps in the ambient metric
    strata_visited: int = 0  # distinct active sets among the tree's nodes
    extensions: int = 0  # extension attempts of the search
    rejected_projections: int = 0  # projections that did not converge or passed through
    goal_distance: float = 0.0  # goal error of the last waypoint; 0 when solved


@dataclass(frozen=True, kw_only=True, config=_CONFIG)
class Plan(_Record):
    """A planning result as saved: enough to re-check it against its model file alone.

    Attributes:
        format: Format version, always `PLAN_FORMAT` (a stratcli-plan/1 file reads as a
            plan of this version: all it loses is the planning time).
        task: Path of the task YAML, relative to the plan file's directory (posix).
        task_name: The task's name.
        model: Path of the standalone MJCF, relative to the plan file's directory (posix).
        seed: Random seed of the search.
        solved: True when the last waypoint satisfies the goal.
        status: "solved", "time_limit", "node_limit" or "failed".
        message: One sentence saying why the search stopped.
        stats: What the search did.
        passive_joints: Names of the joints no actuator reaches (the object's).
        locked_joints: Joints held at a fixed value throughout [m or rad].
        min_contacts: Support pairs that must be active while passive coordinates move.
        contact_tol: A pair whose gap is at most this is active [m].
        pairs: Every body pair of the task, in pair order.
        goal: The goal.
        waypoints: The hybrid path, start first.
    """

    format: str = PLAN_FORMAT
    task: str
    task_name: str
    model: str
    seed: int
    solved: bool
    status: str
    message: str
    stats: Stats
    passive_joints: list[str]
    locked_joints: dict[str, float]
    min_contacts: int
    contact_tol: float
    pairs: list[PairRecord]
    goal: GoalRecord
    waypoints: list[Waypoint]

    @field_serializer("locked_joints")
    def _locked_sorted(self, locked: dict[str, float]) -> dict[str, float]:
        return _sorted(locked)

    @classmethod
    def _upgrade(cls, data: dict[str, Any]) -> dict[str, Any]:
        """Check the version first, so that a plan of another version is reported as such
        rather than as a list of missing keys; a stratcli-plan/1 plan reads as one of
        `PLAN_FORMAT` (saving it again writes the current version)."""
        if "format" not in data:
            return data
        version = data["format"]
        if version not in READABLE_FORMATS:
            raise _fault("format", found=version)
        stats = data.get("stats")
        if version == _FORMAT_1 and isinstance(stats, dict):
            if "planning_time_s" not in stats:
                raise _fault("missing", "stats", "planning_time_s")
            time = stats["planning_time_s"]
            if isinstance(time, bool) or not isinstance(time, int | float):
                raise _fault("float_type", "stats", "planning_time_s", value=time)
            stats = {k: v for k, v in stats.items() if k != "planning_time_s"}
        return {**data, "format": PLAN_FORMAT, "stats": stats}


# --- describing a bad plan file ---------------------------------------------------------------

_SCALARS = {
    "float_type": "a number",
    "int_type": "an integer",
    "bool_type": "true or false",
    "string_type": "a string",
}
_CONTAINERS = {"list_type": "a list", "dict_type": "an object", "dataclass_type": "an object"}
_SHOWN = 3  # problems named in one message


def _problem(error: Mapping[str, Any]) -> str:
    """One pydantic error of a plan file as `key: what was wrong`."""
    ctx = error.get("ctx") or {}
    kind = error["type"]
    loc = (*error["loc"], *ctx.get("key", ()))
    at = f"'{dotted_key(loc)}'" if loc else "the plan"
    value = ctx.get("value", error.get("input"))
    if kind == "missing":
        return f"missing key {at}"
    if kind == "unknown_key":
        return f"unknown key {at}; keys there are: {ctx['keys']}"
    if kind == "format":
        return (
            f"its format is {ctx['found']!r}, this stratcli reads {PLAN_FORMAT!r} "
            f"(and the older {_FORMAT_1!r})"
        )
    if kind in _SCALARS:
        return f"{at} must be {_SCALARS[kind]}, got {reprlib.repr(value)}"
    if kind in _CONTAINERS:
        return f"{at} must be {_CONTAINERS[kind]}, got {type(value).__name__}"
    if kind in ("too_short", "too_long", "length"):
        length = ctx.get("length", ctx.get("min_length" if kind == "too_short" else "max_length"))
        actual = ctx.get("actual", ctx.get("actual_length"))
        return f"{at} must have {length} entries, got {actual}"
    return f"{at}: {error['msg']}"


def describe(exc: ValidationError) -> str:
    """What is wrong with a plan file, in one clause per problem (the first few)."""
    problems = [_problem(e) for e in exc.errors()]
    more = len(problems) - _SHOWN
    return "; ".join(problems[:_SHOWN]) + (f"; and {more} more" if more > 0 else "")
