"""The hybrid path as a file: waypoints with their strata, the pairs, the goal, and stats.

A plan is one JSON document (`format: "stratcli-plan/2"`) saved next to the standalone
MJCF of the scene it was planned in, so that `strat check` can re-verify it from the two
files alone. Serialisation is deterministic: the same `Plan` gives byte-identical files
(fixed key order, floats as Python `repr`, mapping keys sorted, no timestamps and no
wall-clock measurement: the planning time stays in memory, on `PlanResult.stats`).
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING, Any, Self

from stratcli.errors import PlanError, StratError
from stratcli.fileio import atomic_write_bytes, atomic_write_text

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
    "dumps_plan",
    "save_plan",
    "load_plan",
    "plan_model_path",
    "relative_posix",
    "scene_file_name",
    "check_outputs",
]

PLAN_FORMAT = "stratcli-plan/2"
# Version 1 is version 2 plus `stats.planning_time_s`, a wall-clock time that made two runs
# of one seed differ; its files still read (the time is dropped) so that older results check.
_FORMAT_1 = "stratcli-plan/1"
READABLE_FORMATS = (PLAN_FORMAT, _FORMAT_1)
MOVES = ("start", "free", "within", "make", "break")  # "start" only for waypoint 0
STATUSES = ("solved", "time_limit", "node_limit", "failed")


# --- reading JSON values with the dotted key in every message ------------------------------


def _object(
    value: Any, where: str, keys: Sequence[str], optional: Sequence[str] = ()
) -> Mapping[str, Any]:
    """Check `value` is a JSON object holding exactly `keys`, and maybe some of `optional`."""
    if not isinstance(value, Mapping):
        raise PlanError(f"'{where}' must be an object, got {type(value).__name__}")
    missing = [k for k in keys if k not in value]
    if missing:
        raise PlanError(f"missing key '{_join(where, missing[0])}'")
    unknown = sorted(str(k) for k in value if k not in keys and k not in optional)
    if unknown:
        raise PlanError(
            f"unknown key '{_join(where, unknown[0])}'; keys there are: "
            f"{', '.join((*keys, *optional))}"
        )
    return value


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _float(value: Any, where: str) -> float:
    # bool is an int subclass, but `true` is never a number in a plan.
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise PlanError(f"'{where}' must be a number, got {value!r}")
    return float(value)


def _int(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise PlanError(f"'{where}' must be an integer, got {value!r}")
    return int(value)


def _bool(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise PlanError(f"'{where}' must be true or false, got {value!r}")
    return value


def _str(value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise PlanError(f"'{where}' must be a string, got {value!r}")
    return value


def _list(value: Any, where: str, length: int | None = None) -> list[Any]:
    if not isinstance(value, list):
        raise PlanError(f"'{where}' must be a list, got {type(value).__name__}")
    if length is not None and len(value) != length:
        raise PlanError(f"'{where}' must have {length} entries, got {len(value)}")
    return value


def _floats(value: Any, where: str, length: int | None = None) -> list[float]:
    return [_float(v, f"{where}[{i}]") for i, v in enumerate(_list(value, where, length))]


def _ints(value: Any, where: str, length: int | None = None) -> list[int]:
    return [_int(v, f"{where}[{i}]") for i, v in enumerate(_list(value, where, length))]


def _strs(value: Any, where: str, length: int | None = None) -> list[str]:
    return [_str(v, f"{where}[{i}]") for i, v in enumerate(_list(value, where, length))]


# --- records --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Waypoint:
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
    anchors: dict[str, list[list[float]]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of this waypoint (anchor keys sorted)."""
        return {
            "qpos": [float(v) for v in self.qpos],
            "active": [str(a) for a in self.active],
            "move": str(self.move),
            "anchors": {
                str(k): [[float(v) for v in p] for p in self.anchors[k]]
                for k in sorted(self.anchors)
            },
        }

    @classmethod
    def from_dict(cls, d: Any, where: str = "waypoint") -> Self:
        """Read a waypoint; raises PlanError naming the offending key."""
        d = _object(d, where, ("qpos", "active", "move", "anchors"))
        anchors_where = _join(where, "anchors")
        raw = d["anchors"]
        if not isinstance(raw, Mapping):
            raise PlanError(f"'{anchors_where}' must be an object, got {type(raw).__name__}")
        anchors: dict[str, list[list[float]]] = {}
        for name, pts in raw.items():
            w = f"{anchors_where}.{name}"
            anchors[str(name)] = [
                _floats(p, f"{w}[{j}]", 3) for j, p in enumerate(_list(pts, w, 2))
            ]
        return cls(
            qpos=_floats(d["qpos"], _join(where, "qpos")),
            active=_strs(d["active"], _join(where, "active")),
            move=_str(d["move"], _join(where, "move")),
            anchors=anchors,
        )


@dataclass(frozen=True)
class PairRecord:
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

    _KEYS = (
        "name", "body1", "body2", "geoms1", "geoms2", "geom_ids1", "geom_ids2",
        "contact", "stick", "cone_deg", "support", "filtered",
    )  # fmt: skip
    _OPTIONAL = ("keep_face",)

    @classmethod
    def from_spec(cls, spec: PairSpec) -> Self:
        """The record of a resolved scene pair."""
        return cls(
            name=spec.name,
            body1=spec.body1,
            body2=spec.body2,
            geoms1=list(spec.geoms1),
            geoms2=list(spec.geoms2),
            geom_ids1=[int(g) for g in spec.geom_ids1],
            geom_ids2=[int(g) for g in spec.geom_ids2],
            contact=bool(spec.contact),
            stick=bool(spec.stick),
            cone_deg=float(spec.cone_deg),
            support=bool(spec.support),
            filtered=bool(spec.filtered),
            keep_face=bool(spec.keep_face),
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of this pair."""
        return {
            "name": str(self.name),
            "body1": str(self.body1),
            "body2": str(self.body2),
            "geoms1": [str(g) for g in self.geoms1],
            "geoms2": [str(g) for g in self.geoms2],
            "geom_ids1": [int(g) for g in self.geom_ids1],
            "geom_ids2": [int(g) for g in self.geom_ids2],
            "contact": bool(self.contact),
            "stick": bool(self.stick),
            "cone_deg": float(self.cone_deg),
            "support": bool(self.support),
            "filtered": bool(self.filtered),
            "keep_face": bool(self.keep_face),
        }

    @classmethod
    def from_dict(cls, d: Any, where: str = "pair") -> Self:
        """Read a pair; raises PlanError naming the offending key."""
        d = _object(d, where, cls._KEYS, cls._OPTIONAL)
        return cls(
            name=_str(d["name"], _join(where, "name")),
            body1=_str(d["body1"], _join(where, "body1")),
            body2=_str(d["body2"], _join(where, "body2")),
            geoms1=_strs(d["geoms1"], _join(where, "geoms1")),
            geoms2=_strs(d["geoms2"], _join(where, "geoms2")),
            geom_ids1=_ints(d["geom_ids1"], _join(where, "geom_ids1"), len(d["geoms1"])),
            geom_ids2=_ints(d["geom_ids2"], _join(where, "geom_ids2"), len(d["geoms2"])),
            contact=_bool(d["contact"], _join(where, "contact")),
            stick=_bool(d["stick"], _join(where, "stick")),
            cone_deg=_float(d["cone_deg"], _join(where, "cone_deg")),
            support=_bool(d["support"], _join(where, "support")),
            filtered=_bool(d["filtered"], _join(where, "filtered")),
            keep_face=_bool(d.get("keep_face", False), _join(where, "keep_face")),
        )


@dataclass(frozen=True)
class JointGoalRecord:
    """A scalar joint that must end at `value` within `tol` [m or rad]."""

    joint: str
    qposadr: int
    value: float
    tol: float
    angle: bool  # a hinge angle: the error is wrapped to [-pi, pi]

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of this goal part."""
        return {
            "joint": str(self.joint),
            "qposadr": int(self.qposadr),
            "value": float(self.value),
            "tol": float(self.tol),
            "angle": bool(self.angle),
        }

    @classmethod
    def from_dict(cls, d: Any, where: str = "goal.joints[0]") -> Self:
        """Read a joint goal; raises PlanError naming the offending key."""
        d = _object(d, where, ("joint", "qposadr", "value", "tol", "angle"))
        return cls(
            joint=_str(d["joint"], _join(where, "joint")),
            qposadr=_int(d["qposadr"], _join(where, "qposadr")),
            value=_float(d["value"], _join(where, "value")),
            tol=_float(d["tol"], _join(where, "tol")),
            angle=_bool(d["angle"], _join(where, "angle")),
        )


@dataclass(frozen=True)
class SE2GoalRecord:
    """A planar pose (x [m], y [m], yaw [rad]) given by three scalar joints."""

    joints: list[str]  # names of the x, y and yaw joints
    qposadr: list[int]  # their qpos addresses
    x: float
    y: float
    yaw: float
    pos_tol: float  # [m], on hypot(dx, dy)
    yaw_tol: float  # [rad], on the wrapped yaw error

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of this goal part."""
        return {
            "joints": [str(j) for j in self.joints],
            "qposadr": [int(a) for a in self.qposadr],
            "x": float(self.x),
            "y": float(self.y),
            "yaw": float(self.yaw),
            "pos_tol": float(self.pos_tol),
            "yaw_tol": float(self.yaw_tol),
        }

    @classmethod
    def from_dict(cls, d: Any, where: str = "goal.se2") -> Self:
        """Read an SE(2) goal; raises PlanError naming the offending key."""
        d = _object(d, where, ("joints", "qposadr", "x", "y", "yaw", "pos_tol", "yaw_tol"))
        return cls(
            joints=_strs(d["joints"], _join(where, "joints"), 3),
            qposadr=_ints(d["qposadr"], _join(where, "qposadr"), 3),
            x=_float(d["x"], _join(where, "x")),
            y=_float(d["y"], _join(where, "y")),
            yaw=_float(d["yaw"], _join(where, "yaw")),
            pos_tol=_float(d["pos_tol"], _join(where, "pos_tol")),
            yaw_tol=_float(d["yaw_tol"], _join(where, "yaw_tol")),
        )


@dataclass(frozen=True)
class BallGoalRecord:
    """An orientation of a ball joint: target quaternion (w, x, y, z), tolerance [rad]."""

    joint: str
    qposadr: int
    quat: list[float]
    tol: float  # on the rotation angle between the joint's quaternion and `quat`

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of this goal part."""
        return {
            "joint": str(self.joint),
            "qposadr": int(self.qposadr),
            "quat": [float(v) for v in self.quat],
            "tol": float(self.tol),
        }

    @classmethod
    def from_dict(cls, d: Any, where: str = "goal.ball") -> Self:
        """Read a ball goal; raises PlanError naming the offending key."""
        d = _object(d, where, ("joint", "qposadr", "quat", "tol"))
        return cls(
            joint=_str(d["joint"], _join(where, "joint")),
            qposadr=_int(d["qposadr"], _join(where, "qposadr")),
            quat=_floats(d["quat"], _join(where, "quat"), 4),
            tol=_float(d["tol"], _join(where, "tol")),
        )


@dataclass(frozen=True)
class GoalRecord:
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
                qposadr=[int(a) for a in adrs],
                x=float(x),
                y=float(y),
                yaw=float(yaw),
                pos_tol=float(pos_tol),
                yaw_tol=float(yaw_tol),
            )
        ball = None
        if goal.ball is not None:
            name, adr, quat, tol = goal.ball
            ball = BallGoalRecord(
                joint=name, qposadr=int(adr), quat=[float(v) for v in quat], tol=float(tol)
            )
        return cls(
            joints=[
                JointGoalRecord(
                    joint=j, qposadr=int(a), value=float(v), tol=float(t), angle=bool(ang)
                )
                for j, a, v, t, ang in goal.joints
            ],
            se2=se2,
            ball=ball,
            active=[pairs[i].name for i in goal.active],
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of the goal (absent parts as null)."""
        return {
            "joints": [j.to_dict() for j in self.joints],
            "se2": None if self.se2 is None else self.se2.to_dict(),
            "ball": None if self.ball is None else self.ball.to_dict(),
            "active": [str(a) for a in self.active],
        }

    @classmethod
    def from_dict(cls, d: Any, where: str = "goal") -> Self:
        """Read a goal; raises PlanError naming the offending key."""
        d = _object(d, where, ("joints", "se2", "ball", "active"))
        jw = _join(where, "joints")
        return cls(
            joints=[
                JointGoalRecord.from_dict(j, f"{jw}[{i}]")
                for i, j in enumerate(_list(d["joints"], jw))
            ],
            se2=None if d["se2"] is None else SE2GoalRecord.from_dict(d["se2"], f"{where}.se2"),
            ball=(
                None if d["ball"] is None else BallGoalRecord.from_dict(d["ball"], f"{where}.ball")
            ),
            active=_strs(d["active"], _join(where, "active")),
        )


@dataclass(frozen=True)
class Stats:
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

    _KEYS = (
        "makes", "breaks", "nodes", "path_length", "strata_visited", "extensions",
        "rejected_projections", "goal_distance",
    )  # fmt: skip
    _KEYS_1 = ("planning_time_s", *_KEYS)  # the stats of a stratcli-plan/1 file
    _INTS = frozenset(
        ("makes", "breaks", "nodes", "strata_visited", "extensions", "rejected_projections")
    )

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of the stats."""
        return {
            k: int(getattr(self, k)) if k in self._INTS else float(getattr(self, k))
            for k in self._KEYS
        }

    @classmethod
    def from_dict(cls, d: Any, where: str = "stats", *, version: str = PLAN_FORMAT) -> Self:
        """Read the stats of a plan of format `version`; raises PlanError naming the offending key.

        A stratcli-plan/1 object must hold `planning_time_s` too; its value is checked
        and dropped.
        """
        if version == _FORMAT_1:
            d = _object(d, where, cls._KEYS_1)
            _float(d["planning_time_s"], _join(where, "planning_time_s"))
        else:
            d = _object(d, where, cls._KEYS)
        values: dict[str, Any] = {
            k: (_int if k in cls._INTS else _float)(d[k], _join(where, k)) for k in cls._KEYS
        }
        return cls(**values)


@dataclass(frozen=True, kw_only=True)
class Plan:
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

    _KEYS = (
        "format", "task", "task_name", "model", "seed", "solved", "status", "message",
        "stats", "passive_joints", "locked_joints", "min_contacts", "contact_tol", "pairs",
        "goal", "waypoints",
    )  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of the plan, keys in a fixed order."""
        return {
            "format": str(self.format),
            "task": str(self.task),
            "task_name": str(self.task_name),
            "model": str(self.model),
            "seed": int(self.seed),
            "solved": bool(self.solved),
            "status": str(self.status),
            "message": str(self.message),
            "stats": self.stats.to_dict(),
            "passive_joints": [str(j) for j in self.passive_joints],
            "locked_joints": {
                str(k): float(self.locked_joints[k]) for k in sorted(self.locked_joints)
            },
            "min_contacts": int(self.min_contacts),
            "contact_tol": float(self.contact_tol),
            "pairs": [p.to_dict() for p in self.pairs],
            "goal": self.goal.to_dict(),
            "waypoints": [w.to_dict() for w in self.waypoints],
        }

    @classmethod
    def from_dict(cls, d: Any) -> Self:
        """Read a plan; raises PlanError naming the offending key.

        The format version is checked before anything else, so a plan of another version
        is reported as such rather than as a list of missing keys. A stratcli-plan/1 plan
        reads as a plan of `PLAN_FORMAT`; saving it again writes the current version.
        """
        if isinstance(d, Mapping) and "format" in d and d["format"] not in READABLE_FORMATS:
            raise PlanError(
                f"its format is {d['format']!r}, this stratcli reads {PLAN_FORMAT!r} "
                f"(and the older {_FORMAT_1!r})"
            )
        d = _object(d, "", cls._KEYS)
        version = _str(d["format"], "format")
        locked = d["locked_joints"]
        if not isinstance(locked, Mapping):
            raise PlanError(f"'locked_joints' must be an object, got {type(locked).__name__}")
        return cls(
            format=PLAN_FORMAT,
            task=_str(d["task"], "task"),
            task_name=_str(d["task_name"], "task_name"),
            model=_str(d["model"], "model"),
            seed=_int(d["seed"], "seed"),
            solved=_bool(d["solved"], "solved"),
            status=_str(d["status"], "status"),
            message=_str(d["message"], "message"),
            stats=Stats.from_dict(d["stats"], version=version),
            passive_joints=_strs(d["passive_joints"], "passive_joints"),
            locked_joints={str(k): _float(v, f"locked_joints.{k}") for k, v in locked.items()},
            min_contacts=_int(d["min_contacts"], "min_contacts"),
            contact_tol=_float(d["contact_tol"], "contact_tol"),
            pairs=[
                PairRecord.from_dict(p, f"pairs[{i}]")
                for i, p in enumerate(_list(d["pairs"], "pairs"))
            ],
            goal=GoalRecord.from_dict(d["goal"]),
            waypoints=[
                Waypoint.from_dict(w, f"waypoints[{i}]")
                for i, w in enumerate(_list(d["waypoints"], "waypoints"))
            ],
        )


# --- files ----------------------------------------------------------------------------------


def dumps_plan(plan: Plan) -> str:
    """The plan file's text: JSON, indent 1, floats as `repr`, a final newline.

    Non-finite floats are written as `NaN`/`Infinity` (Python's JSON dialect) so a broken
    plan can still be saved and then rejected by `strat check`.
    """
    return json.dumps(plan.to_dict(), indent=1, ensure_ascii=False) + "\n"


def plan_model_path(plan: Plan, plan_path: str | os.PathLike[str]) -> Path:
    """Where the plan's model MJCF lives: `plan.model` resolved against the plan's directory."""
    return Path(plan_path).parent / PurePosixPath(plan.model)


def relative_posix(target: str | os.PathLike[str], start_dir: str | os.PathLike[str]) -> str:
    """`target` relative to the directory `start_dir`, with forward slashes (for `Plan.task`)."""
    return PurePosixPath(Path(os.path.relpath(Path(target), Path(start_dir)))).as_posix()


def scene_file_name(task_name: str) -> str:
    """The model file a plan of task `task_name` is saved with: `<task>.scene.xml`.

    The suffix keeps it from ever being the task's own MJCF (`<task>.xml` by habit).
    """
    return f"{task_name}.scene.xml"


# The first line of every scene file strat writes: only a file that starts with it is rewritten.
_SCENE_MARK = "<!-- written by strat with a plan: the compiled scene; strat may rewrite it -->"
# The file that marks an assets folder as strat's, so that strat may rewrite what is in it.
_ASSETS_MARK = ".written-by-strat"


def _assets_folder(model_path: Path) -> Path:
    """`<task>.assets/` beside `<task>.scene.xml`: where the scene's mesh files go."""
    stem = model_path.name.removesuffix(".xml").removesuffix(".scene")
    return model_path.with_name(f"{stem}.assets")


def _is_strat_plan(path: Path) -> bool:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(data, dict) and str(data.get("format", "")).startswith("stratcli-plan/")


def _is_strat_scene(path: Path) -> bool:
    try:
        with path.open("r", encoding="utf-8") as f:
            return f.readline().rstrip("\n") == _SCENE_MARK
    except (OSError, UnicodeDecodeError):
        return False


def check_outputs(
    folder: str | os.PathLike[str],
    model_name: str,
    *,
    plan_file: str | os.PathLike[str] | None = None,
    assets: bool = True,
) -> None:
    """Refuse to write a plan where it would overwrite a file strat did not write.

    The plan file, its scene file `folder/model_name` and, for a scene with assets, its
    assets folder may each be missing or be strat's own output from an earlier run;
    anything else there (a task's MJCF, a user's JSON, a folder of their meshes) is the
    user's, and nothing of theirs is touched.

    Raises:
        StratError: naming the file in the way and what to do instead.
    """
    model_path = Path(folder) / PurePosixPath(model_name)
    advice = "strat never overwrites a file it did not write; give --out another name or folder"
    if plan_file is not None:
        plan_path = Path(plan_file)
        if plan_path.is_file() and not _is_strat_plan(plan_path):
            raise StratError(f"the plan file {plan_path} exists and is not a strat plan; {advice}.")
    if model_path.exists() and not (model_path.is_file() and _is_strat_scene(model_path)):
        raise StratError(
            f"the plan's scene file {model_path} exists and was not written by strat; {advice}."
        )
    assets_dir = _assets_folder(model_path)
    if assets and assets_dir.exists() and not (assets_dir / _ASSETS_MARK).is_file():
        raise StratError(
            f"the plan's assets folder {assets_dir} exists and was not made by strat; {advice}."
        )


def _with_assets_in(xml: str, assets: Mapping[str, bytes], folder: str) -> str:
    """The scene's MJCF with each asset's file attribute pointing into `folder`."""

    def repl(match: re.Match[str]) -> str:
        value = match.group(2)
        return f'{match.group(1)}"{folder}/{value}"' if value in assets else match.group(0)

    return re.sub(r'(\bfile[a-z]*=)"([^"]*)"', repl, xml)


def save_plan(
    plan: Plan,
    path: str | os.PathLike[str],
    xml: str,
    assets: Mapping[str, bytes] | None = None,
) -> None:
    """Write the plan and its model: the MJCF at `plan.model`, its assets in
    `<task>.assets/` beside it, then the JSON.

    The model goes first so that a plan file on disk always has its model. Every file is
    written atomically; an asset whose file already holds the same bytes is left alone.
    Nothing that strat did not write is overwritten (`check_outputs`).

    Args:
        plan: The plan to save.
        path: The plan file (JSON).
        xml: The standalone MJCF of the scene, its assets named by their keys in `assets`.
        assets: Files the MJCF refers to (mesh files), by bare name.

    Raises:
        StratError: a file in the way that strat did not write.
    """
    plan_path = Path(path)
    check_outputs(plan_path.parent, plan.model, plan_file=plan_path, assets=bool(assets))
    model_path = plan_model_path(plan, plan_path)
    if assets:
        folder = _assets_folder(model_path)
        folder.mkdir(parents=True, exist_ok=True)
        mark = folder / _ASSETS_MARK
        if not mark.is_file():
            atomic_write_text(mark, "strat writes this folder with its plans' scene files\n")
        for name, data in sorted(assets.items()):
            asset_path = folder / PurePosixPath(name)
            if asset_path.is_file() and asset_path.read_bytes() == data:
                continue
            atomic_write_bytes(asset_path, data)
        xml = _with_assets_in(xml, assets, folder.name)
    atomic_write_text(model_path, f"{_SCENE_MARK}\n{xml}")
    atomic_write_text(plan_path, dumps_plan(plan))


def load_plan(path: str | os.PathLike[str]) -> Plan:
    """Read a plan file.

    Args:
        path: The plan file (JSON).

    Returns:
        The plan.

    Raises:
        PlanError: The file is missing or unreadable, is not JSON (e.g. truncated), lacks a
            key or has a wrong type, or has another format version.
    """
    plan_path = Path(path)
    try:
        text = plan_path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PlanError(f"Plan file {plan_path} does not exist.") from None
    except (OSError, UnicodeDecodeError) as e:
        raise PlanError(f"Cannot read plan file {plan_path}: {e}.") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise PlanError(
            f"Plan file {plan_path} is not valid JSON ({e.msg} at line {e.lineno}, column "
            f"{e.colno}); it may be truncated. Plan the task again to rewrite it."
        ) from None
    try:
        return Plan.from_dict(data)
    except PlanError as e:
        version = data.get("format") if isinstance(data, dict) else None
        version = version if version in READABLE_FORMATS else PLAN_FORMAT
        raise PlanError(f"Plan file {plan_path} is not a readable {version} plan: {e}.") from None
