"""The compiled scene of a task: the MjModel, resolved names, pairs, start and goal."""

from __future__ import annotations

import contextlib
import difflib
import math
import os
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from pathlib import Path

import mujoco
import mujoco_menagerie
import numpy as np

from stratcli.config import PlannerConfig
from stratcli.errors import ModelError, TaskError
from stratcli.task import ModelSource, Pair, Physics, Task, load_task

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


@dataclass(frozen=True)
class PairSpec:
    """One body pair of the task, names resolved to ids.

    `geom_ids1`/`geom_ids2` are the geoms that count for the pair's signed distance
    (by default the body's collision geoms: contype or conaffinity non-zero).
    """

    name: str
    body1: str
    body2: str
    body1_id: int
    body2_id: int
    geoms1: tuple[str, ...]
    geoms2: tuple[str, ...]
    geom_ids1: tuple[int, ...]
    geom_ids2: tuple[int, ...]
    contact: bool  # True: may touch (a stratum row when active); False: must stay apart
    stick: bool = False
    cone_deg: float = 90.0  # half-angle of the contact cone; 90 means "push, never pull"
    support: bool = False  # counts toward the minimum-contact rule
    filtered: bool = False  # geoms were filtered by the task
    keep_face: bool = False  # a held contact stays on one face of the object's boxes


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


@dataclass(frozen=True)
class BodyInfo:
    """A body of a model and the body it hangs from ("" for the world)."""

    name: str
    parent: str


@dataclass(frozen=True)
class JointInfo:
    """A joint of a model: type is free, ball, slide or hinge; range None when unlimited."""

    name: str
    type: str
    range: tuple[float, float] | None  # [m] or [rad]


@dataclass(frozen=True)
class GeomInfo:
    """A geom of a model; `collision` when contype or conaffinity is non-zero."""

    name: str
    body: str
    type: str
    collision: bool


@dataclass(frozen=True)
class ModelInfo:
    """The names in a model, for writing a task against it (`strat inspect`)."""

    source: str
    nq: int
    nv: int
    bodies: list[BodyInfo]
    joints: list[JointInfo]
    geoms: list[GeomInfo]
    keyframes: list[str]


_JOINT_TYPES = {
    mujoco.mjtJoint.mjJNT_FREE: "free",
    mujoco.mjtJoint.mjJNT_BALL: "ball",
    mujoco.mjtJoint.mjJNT_SLIDE: "slide",
    mujoco.mjtJoint.mjJNT_HINGE: "hinge",
}
_JOINT_NDOF = {"free": 6, "ball": 3, "slide": 1, "hinge": 1}
_SCALAR = ("slide", "hinge")
_MAX_LISTED = 15


# ---------------------------------------------------------------------------------------
# Messages


def _fail(where: str, text: str) -> TaskError:
    """A TaskError `where: text.`, where `where` names the file and the dotted key."""
    return TaskError(f"{where}: {text}.")


def _listing(names: Sequence[str], limit: int = _MAX_LISTED) -> str:
    """`a, b, c` with at most `limit` names, then how many there are in all."""
    shown = [repr(n) for n in names[:limit]]
    more = f", ... ({len(names)} in all)" if len(names) > limit else ""
    return ", ".join(shown) + more if names else "(none)"


def _near(name: str, names: Iterable[str]) -> str:
    """` (did you mean 'x'?)` when some of `names` is close to `name`, else ``."""
    close = difflib.get_close_matches(name, [n for n in names if n], n=3)
    if not close:
        return ""
    return " (did you mean " + " or ".join(repr(c) for c in close) + "?)"


def _unknown(
    where: str, kind: str, name: str, names: Sequence[str], among: str = "in the model"
) -> TaskError:
    """`no joint 'x' in the model (did you mean 'y'?); joints are: ...`."""
    named = [n for n in names if n]
    plural = "bodies" if kind == "body" else f"{kind}s"
    return _fail(
        where,
        f"no {kind} {name!r} {among}{_near(name, named)}; {plural} are: {_listing(named)}",
    )


def _mujoco_message(exc: BaseException) -> str:
    """MuJoCo's own error text on one line."""
    return " ".join(str(exc).split()) or type(exc).__name__


# ---------------------------------------------------------------------------------------
# Building the MjSpec


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except (OSError, ValueError):  # e.g. a name too long or with a NUL byte in it
        return False


def _spec_from_file(path: Path, where: str) -> mujoco.MjSpec:
    """Parses an MJCF file, with every asset file turned into an absolute path."""
    if not _is_file(path):
        raise _fail(where, f"expected an MJCF file, found no file at {path}")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError; pass any of its messages on
        raise ModelError(f"{path}: MuJoCo rejects the MJCF: {_mujoco_message(exc)}") from None
    _absolute_asset_paths(spec)
    return spec


def _absolute_asset_paths(spec: mujoco.MjSpec) -> None:
    """Points each asset file of `spec` at its absolute path.

    Done per spec before attaching, because the mesh and texture directories belong to
    the file each asset was declared in; afterwards `_bundle_assets` can read every file
    without knowing where it came from.
    """
    base = Path(spec.modelfiledir or ".")

    def absolute(file: str, folder: str) -> str:
        if not file:
            return file
        path = base / folder / (Path(file).name if spec.strippath else file)
        return str(path.absolute()) if _is_file(path) else file  # else MuJoCo reports it

    for element in (*spec.meshes, *spec.hfields, *spec.skins):
        element.file = absolute(element.file, spec.meshdir)
    for texture in spec.textures:
        texture.file = absolute(texture.file, spec.texturedir)
        texture.cubefiles = [absolute(f, spec.texturedir) for f in texture.cubefiles]


def _bundle_assets(spec: mujoco.MjSpec, where: str) -> dict[str, bytes]:
    """Reads every asset file of `spec` into a dict and renames the file to its key.

    Keys are bare file names (made unique with a counter when two different files share
    a name), so the exported MJCF loads from any directory given the dict.
    """
    assets: dict[str, bytes] = {}
    names: dict[str, str] = {}  # absolute path -> asset name

    def bundle(file: str) -> str:
        if not file:
            return file
        if file in names:
            return names[file]
        path = Path(file)
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise ModelError(f"{where}: cannot read the asset file {path}: {exc}") from None
        name, count = path.name, 0
        while name in assets and assets[name] != data:
            count += 1
            name = f"{path.stem}_{count}{path.suffix}"
        assets[name] = data
        names[file] = name
        return name

    for element in (*spec.meshes, *spec.hfields, *spec.skins):
        element.file = bundle(element.file)
    for texture in spec.textures:
        texture.file = bundle(texture.file)
        texture.cubefiles = [bundle(f) for f in texture.cubefiles]
    spec.meshdir = ""
    spec.texturedir = ""
    spec.assets = assets  # to_xml compiles again, now from these bytes
    return assets


def _menagerie_robot(name: str, where: str) -> mujoco_menagerie.Robot:
    try:
        return mujoco_menagerie.get(name)
    except mujoco_menagerie.UnknownRobotError:
        known = mujoco_menagerie.names()
        raise _fail(
            where,
            f"no Menagerie robot {name!r}{_near(name, known)}; robots are: " + ", ".join(known),
        ) from None
    except mujoco_menagerie.MenagerieError as exc:
        raise ModelError(f"{where}: the Menagerie registry cannot be read: {exc}") from None


def _menagerie_spec(
    robot: mujoco_menagerie.Robot, entry: str, where: str, entry_where: str
) -> mujoco.MjSpec:
    """Parses one Menagerie entry point, fetching the robot first if it is not local."""
    if entry not in robot.entry_names:
        raise _fail(
            entry_where,
            f"robot {robot.name!r} has no entry point {entry!r}{_near(entry, robot.entry_names)};"
            f" its entry points are: {_listing(robot.entry_names)}",
        )
    offline = (
        f"set MENAGERIE_ROOT to a local copy of mujoco_menagerie (a folder that holds "
        f"{robot.name}/) to work without downloading"
    )
    try:
        xml_path = robot.xml(entry)
    except (mujoco_menagerie.DownloadError, OSError) as exc:
        raise ModelError(
            f"{where}: cannot download Menagerie robot {robot.name!r} ({exc}); {offline}."
        ) from None
    except mujoco_menagerie.MenagerieError as exc:
        raise ModelError(
            f"{where}: cannot get Menagerie robot {robot.name!r}: {exc}; {offline}."
        ) from None
    return _spec_from_file(xml_path, where)


def _attach(parent: mujoco.MjSpec, child: mujoco.MjSpec, source: ModelSource, file: str) -> None:
    """Attaches the robot at the site, body or world origin the task names."""
    if source.attach_site is not None:
        site = parent.site(source.attach_site)
        if site is None:
            raise _unknown(
                f"{file}: model.attach_site",
                "site",
                source.attach_site,
                [s.name for s in parent.sites],
                "in the scene",
            )
        parent.attach(child, prefix=source.prefix, site=site)
        return
    if source.attach_body is not None:
        body = parent.body(source.attach_body)
        if body is None:
            raise _unknown(
                f"{file}: model.attach_body",
                "body",
                source.attach_body,
                [b.name for b in parent.bodies],
                "in the scene",
            )
    else:
        body = parent.worldbody
    parent.attach(child, prefix=source.prefix, frame=body.add_frame())


def _task_spec(source: ModelSource, task_dir: Path, file: str) -> tuple[mujoco.MjSpec, str]:
    """The task's MjSpec, and a hint to add to compile errors."""
    if source.mjcf is not None:
        return _spec_from_file(task_dir / source.mjcf, f"{file}: model.mjcf"), ""
    assert source.robot is not None and source.scene is not None  # the schema ensures it
    robot = _menagerie_robot(source.robot, f"{file}: model.robot")
    child = _menagerie_spec(
        robot, source.entry or robot.default_model, f"{file}: model.robot", f"{file}: model.entry"
    )
    parent = _spec_from_file(task_dir / source.scene, f"{file}: model.scene")
    try:
        _attach(parent, child, source, file)
    except TaskError:
        raise
    except Exception as exc:
        raise ModelError(
            f"{file}: model: MuJoCo cannot attach {source.robot!r}: {_mujoco_message(exc)}"
        ) from None
    return parent, " (names of the robot may clash with the scene's: set model.prefix)"


def _names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, obj, i) or "" for i in range(count)]


def _check_round_trip(reference: mujoco.MjModel, model: mujoco.MjModel, where: str) -> None:
    """Raises ModelError unless the reloaded `model` has the layout of `reference`."""
    sizes = ("nq", "nv", "nu", "nbody", "njnt", "ngeom", "nsite", "nmesh", "nkey")
    differ = [s for s in sizes if getattr(reference, s) != getattr(model, s)]
    for obj, count in (
        (mujoco.mjtObj.mjOBJ_BODY, "nbody"),
        (mujoco.mjtObj.mjOBJ_JOINT, "njnt"),
        (mujoco.mjtObj.mjOBJ_GEOM, "ngeom"),
    ):
        if not differ and _names(reference, obj, getattr(reference, count)) != _names(
            model, obj, getattr(model, count)
        ):
            differ.append(f"{obj.name} names")
    if not differ and not np.array_equal(reference.geom_bodyid, model.geom_bodyid):
        differ.append("geom_bodyid")
    if differ:
        raise ModelError(
            f"{where}: the compiled model does not survive export as MJCF ({', '.join(differ)}"
            " differ after reloading); this is a bug of stratcli or MuJoCo"
        )


def model_from_xml(xml: str, assets: Mapping[str, bytes] | None = None) -> mujoco.MjModel:
    """Compiles a scene's exported MJCF, as stored in `Scene.xml` and `Scene.assets`.

    Args:
        xml: standalone MJCF text.
        assets: the files it refers to, by name.

    Returns:
        The compiled model.

    Raises:
        ModelError: when MuJoCo rejects the MJCF.
    """
    try:
        return mujoco.MjModel.from_xml_string(xml, dict(assets or {}))
    except Exception as exc:  # MuJoCo raises ValueError; pass any of its messages on
        raise ModelError(f"MuJoCo rejects the scene MJCF: {_mujoco_message(exc)}") from None


def _compile(
    spec: mujoco.MjSpec, where: str, hint: str = ""
) -> tuple[mujoco.MjModel, str, dict[str, bytes]]:
    """Compiles `spec`, exports it as MJCF with bundled assets, and reloads that export."""
    try:
        reference = spec.compile()
    except Exception as exc:  # MuJoCo raises ValueError; pass any of its messages on
        raise ModelError(
            f"{where}: MuJoCo cannot compile the model: {_mujoco_message(exc)}{hint}"
        ) from None
    assets = _bundle_assets(spec, where)
    try:
        xml = spec.to_xml()
    except Exception as exc:
        raise ModelError(
            f"{where}: MuJoCo cannot export the model: {_mujoco_message(exc)}"
        ) from None
    try:
        model = model_from_xml(xml, assets)
    except ModelError as exc:
        raise ModelError(f"{where}: the exported model does not reload: {exc}") from None
    _check_round_trip(reference, model, where)
    return model, xml, assets


@contextlib.contextmanager
def _attach_notes_silenced() -> Iterator[None]:
    """Drops MuJoCo's notes about attaching; its other warnings become Python warnings.

    Attaching a robot makes MuJoCo note option conflicts (the scene's <option> wins) and
    an empty prefix (harmless here: `_compile` checks that the export reloads the same).
    MuJoCo would print them and append them to MUJOCO_LOG.TXT in the working directory.
    """
    notes: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(notes.append)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="(?s).*[Aa]ttach", category=UserWarning)
            yield
    finally:
        mujoco.set_mju_user_warning(previous)
    for note in notes:
        if "ttach" not in note:
            warnings.warn(f"MuJoCo: {note}", UserWarning, stacklevel=3)


# ---------------------------------------------------------------------------------------
# Resolving names


class _Resolver:
    """Looks names of one task up in one model, with messages naming the task's keys."""

    def __init__(self, model: mujoco.MjModel, file: str) -> None:
        self.model = model
        self.file = file
        self.joint_names = _names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
        self.body_names = _names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody)
        self.geom_names = _names(model, mujoco.mjtObj.mjOBJ_GEOM, model.ngeom)
        self.joint_ids = {n: i for i, n in enumerate(self.joint_names) if n}

    def where(self, key: str) -> str:
        return f"{self.file}: {key}"

    def joint(self, name: str, key: str, types: Sequence[str] | None = None) -> int:
        """The id of joint `name`; with `types`, it must be one of those joint types."""
        j = self.joint_ids.get(name)
        if j is None:
            raise _unknown(self.where(key), "joint", name, self.joint_names)
        if types is not None and self.joint_type(j) not in types:
            expected = " or ".join(types)
            raise _fail(
                self.where(key),
                f"expected a {expected} joint, found {name!r} is a {self.joint_type(j)} joint",
            )
        return j

    def joint_type(self, j: int) -> str:
        return _JOINT_TYPES[mujoco.mjtJoint(int(self.model.jnt_type[j]))]

    def dofs(self, j: int) -> list[int]:
        start = int(self.model.jnt_dofadr[j])
        return list(range(start, start + _JOINT_NDOF[self.joint_type(j)]))

    def check_range(self, j: int, value: float, key: str) -> None:
        """Rejects `value` outside the range of a limited hinge or slide joint."""
        if not self.model.jnt_limited[j]:
            return
        lo, hi = (float(v) for v in self.model.jnt_range[j])
        if not lo <= value <= hi:
            raise _fail(
                self.where(key),
                f"expected a value within the range [{lo:g}, {hi:g}] of joint "
                f"{self.joint_names[j]!r}, found {value:g}",
            )

    def bodies(self, pattern: str, key: str) -> list[int]:
        """Ids of the bodies whose name matches the glob `pattern`."""
        found = [b for b, n in enumerate(self.body_names) if n and fnmatchcase(n, pattern)]
        if not found:
            raise _unknown(self.where(key), "body", pattern, self.body_names)
        return found

    def geoms(self, body: int) -> list[int]:
        return [int(g) for g in np.flatnonzero(self.model.geom_bodyid == body)]

    def collision(self, g: int) -> bool:
        return bool(self.model.geom_contype[g] != 0 or self.model.geom_conaffinity[g] != 0)


def _side_geoms(
    r: _Resolver, bodies: list[int], globs: list[str] | None, key: str, gkey: str
) -> dict[int, list[int]]:
    """The geoms of each body of one side of a pair entry; bodies without any are left out."""
    chosen: dict[int, list[int]] = {}
    if globs is None:
        for b in bodies:
            chosen[b] = [g for g in r.geoms(b) if r.collision(g)]
    else:
        for b in bodies:
            chosen[b] = [
                g
                for g in r.geoms(b)
                if r.geom_names[g] and any(fnmatchcase(r.geom_names[g], p) for p in globs)
            ]
        candidates = [r.geom_names[g] for b in bodies for g in r.geoms(b) if r.geom_names[g]]
        for k, pattern in enumerate(globs):
            if not any(fnmatchcase(n, pattern) for n in candidates):
                on = _listing([r.body_names[b] for b in bodies])
                raise _fail(
                    r.where(f"{gkey}[{k}]"),
                    f"no geom matching {pattern!r} on body {on}{_near(pattern, candidates)}; "
                    f"their named geoms are: {_listing(candidates)}",
                )
    kept = {b: gs for b, gs in chosen.items() if gs}
    if not kept:
        on = _listing([r.body_names[b] for b in bodies])
        what = (
            "geoms matching the filter"
            if globs is not None
            else ("collision geoms (contype or conaffinity non-zero)")
        )
        raise _fail(
            r.where(gkey if globs is not None else key),
            f"expected a body with {what}, found none on body {on}",
        )
    return kept


def _attached_geoms(
    r: _Resolver,
    bodies: list[int],
    attached: list[str],
    globs: list[str] | None,
    locked: Mapping[str, float],
    key: str,
    side: int,
) -> dict[int, list[int]]:
    """`{body: its geoms and those of the bodies attached to it}` for a side with
    `attached{side}`: one body, and bodies below it in the tree that no unlocked joint
    moves relative to it (so a point of theirs moves as a point of the body does)."""
    akey = f"{key}.attached{side}"
    if len(bodies) != 1:
        raise _fail(
            r.where(f"{key}.body{side}"),
            f"expected one body where attached{side} is given, found "
            f"{_listing([r.body_names[b] for b in bodies])}",
        )
    (frame,) = bodies
    m = r.model
    extra: list[int] = []
    for k, pattern in enumerate(attached):
        for b in r.bodies(pattern, f"{akey}[{k}]"):
            a, free = b, []
            while a not in (frame, 0):
                for j in range(int(m.body_jntadr[a]), int(m.body_jntadr[a] + m.body_jntnum[a])):
                    if r.joint_names[j] not in locked:
                        free.append(r.joint_names[j] or f"#{j}")
                a = int(m.body_parentid[a])
            if a != frame:
                raise _fail(
                    r.where(f"{akey}[{k}]"),
                    f"expected a body below {r.body_names[frame]!r} in the model's tree, "
                    f"found {r.body_names[b]!r} is not",
                )
            if free:
                raise _fail(
                    r.where(f"{akey}[{k}]"),
                    f"expected {r.body_names[b]!r} held rigid to {r.body_names[frame]!r}, "
                    f"found joint {_listing(free)} between them unlocked (lock it under "
                    "'lock:')",
                )
            if b != frame and b not in extra:
                extra.append(b)
    both = _side_geoms(r, [frame, *extra], globs, f"{key}.body{side}", f"{key}.geoms{side}")
    return {frame: [g for b in (frame, *extra) for g in both.get(b, [])]}


def _resolve_pairs(
    r: _Resolver, entries: Sequence[Pair], locked: Mapping[str, float]
) -> tuple[list[PairSpec], dict[str, list[int]], list[int]]:
    """Expands the `pairs:` entries into PairSpecs; also maps entry names to pair indices
    and gives each pair the index of its entry."""
    pairs: list[PairSpec] = []
    origin: list[int] = []
    by_bodies: dict[frozenset[int], int] = {}  # unordered body pair -> entry index
    by_name: dict[str, int] = {}  # pair name -> entry index
    entry_pairs: dict[str, list[int]] = {}
    for i, entry in enumerate(entries):
        key = f"pairs[{i}]"
        bodies1 = r.bodies(entry.body1, f"{key}.body1")
        bodies2 = r.bodies(entry.body2, f"{key}.body2")
        if bodies1 == bodies2 and len(bodies1) == 1:
            raise _fail(
                r.where(key),
                f"expected two different bodies, found body1 and body2 are both "
                f"{r.body_names[bodies1[0]]!r}",
            )
        geoms1 = (
            _side_geoms(r, bodies1, entry.geoms1, f"{key}.body1", f"{key}.geoms1")
            if entry.attached1 is None
            else _attached_geoms(r, bodies1, entry.attached1, entry.geoms1, locked, key, 1)
        )
        geoms2 = (
            _side_geoms(r, bodies2, entry.geoms2, f"{key}.body2", f"{key}.geoms2")
            if entry.attached2 is None
            else _attached_geoms(r, bodies2, entry.attached2, entry.geoms2, locked, key, 2)
        )
        found: list[tuple[int, int]] = []
        for b1 in geoms1:
            for b2 in geoms2:
                if b1 != b2 and frozenset((b1, b2)) not in {frozenset(p) for p in found}:
                    found.append((b1, b2))
        if not found:
            raise _fail(
                r.where(key),
                "expected two different bodies, found only a body paired with itself "
                f"({_listing([r.body_names[b] for b in geoms1])})",
            )
        indices: list[int] = []
        for b1, b2 in found:
            n1, n2 = r.body_names[b1], r.body_names[b2]
            if len(found) == 1:
                name = entry.name or f"{n1}/{n2}"
            else:
                name = f"{entry.name}:{n1}/{n2}" if entry.name else f"{n1}/{n2}"
            other = by_bodies.get(frozenset((b1, b2)))
            if other is not None:
                raise _fail(
                    r.where(key),
                    f"expected each body pair once, found bodies {n1!r} and {n2!r} in both "
                    f"pairs[{other}] and pairs[{i}]",
                )
            by_bodies[frozenset((b1, b2))] = i
            other = by_name.get(name)
            if other is not None:
                raise _fail(
                    r.where(f"{key}.name"),
                    f"expected a unique pair name, found {name!r} already used by pairs[{other}]",
                )
            by_name[name] = i
            contact = entry.kind == "contact"
            indices.append(len(pairs))
            origin.append(i)
            pairs.append(
                PairSpec(
                    name=name,
                    body1=n1,
                    body2=n2,
                    body1_id=b1,
                    body2_id=b2,
                    geoms1=tuple(r.geom_names[g] for g in geoms1[b1]),
                    geoms2=tuple(r.geom_names[g] for g in geoms2[b2]),
                    geom_ids1=tuple(geoms1[b1]),
                    geom_ids2=tuple(geoms2[b2]),
                    contact=contact,
                    stick=entry.stick and contact,
                    cone_deg=entry.cone_deg if contact else 90.0,
                    support=entry.support and contact,
                    keep_face=entry.keep_face and contact,
                    filtered=entry.geoms1 is not None or entry.geoms2 is not None,
                )
            )
        if entry.name is not None:
            entry_pairs[entry.name] = indices
    return pairs, entry_pairs, origin


def _check_faces(
    r: _Resolver, pairs: Sequence[PairSpec], origin: Sequence[int], passive: Sequence[str]
) -> None:
    """A `keep_face` pair needs an object side (a body its passive joints move) whose geoms
    of the pair are all boxes: the faces a contact keeps are those boxes' faces."""
    m = r.model
    moved: set[int] = set()
    for name in passive:
        moved.add(int(m.jnt_bodyid[r.joint(name, "passive")]))
    for b in range(1, m.nbody):  # parents come before their children
        if int(m.body_parentid[b]) in moved:
            moved.add(b)
    for p, i in zip(pairs, origin, strict=True):
        if not p.keep_face:
            continue
        key = f"pairs[{i}].keep_face"
        side = 2 if p.body2_id in moved else 1 if p.body1_id in moved else 0
        if side == 0:
            raise _fail(
                r.where(key),
                f"expected a pair with a passive object, found neither {p.body1!r} nor "
                f"{p.body2!r} moved by the passive joints",
            )
        body, geoms = (p.body2, p.geom_ids2) if side == 2 else (p.body1, p.geom_ids1)
        others = [g for g in geoms if int(m.geom_type[g]) != mujoco.mjtGeom.mjGEOM_BOX]
        if others:
            raise _fail(
                r.where(key),
                f"expected box geoms on the object side (their faces are what a contact "
                f"keeps), found {r.geom_names[others[0]]!r} on body {body!r}, which is not a box",
            )


def _resolve_locks(r: _Resolver, lock: Mapping[str, float]) -> tuple[dict[str, float], np.ndarray]:
    locked: dict[str, float] = {}
    dofs: list[int] = []
    for name, value in lock.items():
        key = f"lock.{name}"
        j = r.joint(name, key, _SCALAR)
        r.check_range(j, value, key)
        locked[name] = float(value)
        dofs += r.dofs(j)
    return locked, np.array(sorted(dofs), dtype=int)


def _resolve_passive(
    r: _Resolver, passive: Sequence[str], lock: Mapping[str, float]
) -> tuple[tuple[str, ...], np.ndarray]:
    """Passive joints in model order, and their dofs."""
    seen: dict[str, int] = {}
    ids: list[int] = []
    for i, name in enumerate(passive):
        key = f"passive[{i}]"
        j = r.joint(name, key)
        if name in seen:
            raise _fail(
                r.where(key),
                f"expected each joint once, found {name!r} also at passive[{seen[name]}]",
            )
        if name in lock:
            raise _fail(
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


def _resolve_start(r: _Resolver, task: Task, locked: Mapping[str, float]) -> np.ndarray:
    """qpos0, then the keyframe, then `start.qpos`, then the locked values."""
    model = r.model
    qpos = model.qpos0.copy()  # (nq,)
    start = task.start
    if start.keyframe is not None:
        k = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, start.keyframe)
        if k < 0:
            keys = _names(model, mujoco.mjtObj.mjOBJ_KEY, model.nkey)
            raise _unknown(r.where("start.keyframe"), "keyframe", start.keyframe, keys)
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
            raise _fail(
                r.where(key),
                f"expected {expected[kind]} for the {kind} joint {name!r}, found {value!r}",
            )
        if kind in _SCALAR:
            r.check_range(j, values[0], key)
        adr = int(model.jnt_qposadr[j])
        qpos[adr : adr + len(values)] = values
    for name, value in locked.items():
        qpos[model.jnt_qposadr[r.joint_ids[name]]] = value
    _normalise_quaternions(model, qpos)
    return qpos


def _goal_joint(
    r: _Resolver, name: str, key: str, passive: Sequence[str], types: Sequence[str]
) -> int:
    j = r.joint(name, key, types)
    if name not in passive:
        raise _fail(
            r.where(key),
            f"expected a passive joint (goals are on the object), found {name!r} is not "
            f"passive; passive joints are: {_listing(passive)}",
        )
    return j


def _resolve_goal(
    r: _Resolver,
    task: Task,
    passive: Sequence[str],
    start_qpos: np.ndarray,
    pairs: Sequence[PairSpec],
    entry_pairs: Mapping[str, list[int]],
) -> GoalSpec:
    model, goal = r.model, task.goal
    joints: list[tuple[str, int, float, float, bool]] = []
    for name, target in (goal.joints or {}).items():
        key = f"goal.joints.{name}"
        j = _goal_joint(r, name, key, passive, _SCALAR)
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
            raise _unknown(r.where(key), "pair", name, known, "in the task's pairs")
        for i in indices:
            if not pairs[i].contact:
                raise _fail(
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


def _check_goal_clear(
    r: _Resolver,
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
    dof_body = model.dof_bodyid
    passive = set(int(d) for d in passive_dofs)

    def movers(body: int) -> set[int]:
        out: set[int] = set()
        b = body
        while b > 0:
            out |= {int(d) for d in np.flatnonzero(dof_body == b)}
            b = int(model.body_parentid[b])
        return out

    def kind(geoms: Sequence[int]) -> str:
        dofs: set[int] = set().union(*(movers(int(model.geom_bodyid[g])) for g in geoms))
        return "fixed" if not dofs else "object" if dofs <= passive else "robot"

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
            raise _fail(
                r.where("goal"),
                f"the object at its goal pose overlaps a fixed body: pair {p.name!r} "
                f"({p.body1} / {p.body2}, kind: apart) has signed distance {gap:.4g} m, "
                f"deeper than the goal's tolerances can move it ({slack:.4g} m); no plan "
                "can reach this goal, so move the goal clear of it",
            )


# ---------------------------------------------------------------------------------------
# Public functions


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
    with _attach_notes_silenced():
        spec, hint = _task_spec(task.model, path.parent, file)
        model, xml, assets = _compile(spec, file, hint)
    r = _Resolver(model, file)
    locked, locked_dofs = _resolve_locks(r, task.lock)
    passive, passive_dofs = _resolve_passive(r, task.passive, task.lock)
    pairs, entry_pairs, origin = _resolve_pairs(r, task.pairs, locked)
    _check_faces(r, pairs, origin, passive)
    support = [p.name for p in pairs if p.support]
    if passive and task.min_contacts > len(support):
        raise _fail(
            r.where("min_contacts"),
            f"expected at most {len(support)} (the pairs with support: true: "
            f"{_listing(support)}), found {task.min_contacts}; the object could never move",
        )
    start_qpos = _resolve_start(r, task, locked)
    goal = _resolve_goal(r, task, passive, start_qpos, pairs, entry_pairs)
    _check_goal_clear(r, goal, start_qpos, pairs, passive_dofs)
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


def inspect_model(source: str) -> ModelInfo:
    """Lists the bodies, joints and geoms of a model, to write a task against it.

    Args:
        source: an MJCF path (anything ending in `.xml`, or an existing file), or a
            Menagerie robot as `robot` or `robot/entry` (e.g. `franka_emika_panda/panda`);
            without an entry, the robot's default model.

    Returns:
        The names in the compiled model.

    Raises:
        TaskError: when the file, robot or entry point does not exist.
        ModelError: when MuJoCo rejects the model, or the robot cannot be fetched.
    """
    where = f"model source {source!r}"
    path = Path(source)
    with _attach_notes_silenced():
        if path.suffix.lower() == ".xml" or _is_file(path):
            spec = _spec_from_file(path.absolute(), where)
        else:
            name, _, entry = source.partition("/")
            robot = _menagerie_robot(name, where)
            spec = _menagerie_spec(robot, entry or robot.default_model, where, where)
        try:
            model = spec.compile()
        except Exception as exc:  # MuJoCo raises ValueError; pass any of its messages on
            raise ModelError(
                f"{where}: MuJoCo cannot compile the model: {_mujoco_message(exc)}"
            ) from None
    bodies = _names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody)
    joints = _names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
    geoms = _names(model, mujoco.mjtObj.mjOBJ_GEOM, model.ngeom)
    r = _Resolver(model, where)
    return ModelInfo(
        source=source,
        nq=int(model.nq),
        nv=int(model.nv),
        bodies=[
            BodyInfo(name, bodies[int(model.body_parentid[b])] if b else "")
            for b, name in enumerate(bodies)
        ],
        joints=[
            JointInfo(
                name,
                r.joint_type(j),
                (float(model.jnt_range[j, 0]), float(model.jnt_range[j, 1]))
                if model.jnt_limited[j]
                else None,
            )
            for j, name in enumerate(joints)
        ],
        geoms=[
            GeomInfo(
                name,
                bodies[int(model.geom_bodyid[g])],
                mujoco.mjtGeom(int(model.geom_type[g])).name.removeprefix("mjGEOM_").lower(),
                r.collision(g),
            )
            for g, name in enumerate(geoms)
        ],
        keyframes=_names(model, mujoco.mjtObj.mjOBJ_KEY, model.nkey),
    )
