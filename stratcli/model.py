"""A task's MuJoCo model: its MJCF, or a Menagerie robot attached to a scene, compiled and
exported as standalone MJCF with every asset file bundled by name (`model_from_xml`
rebuilds it from anywhere), and the names in a model for writing a task against it
(`inspect_model`)."""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import mujoco
import mujoco_menagerie
import numpy as np

from stratcli.errors import ModelError, TaskError
from stratcli.names import Resolver, fail, listing, near, object_names, unknown
from stratcli.task import ModelSource

__all__ = [
    "BodyInfo",
    "GeomInfo",
    "JointInfo",
    "ModelInfo",
    "attach_notes_silenced",
    "compile_spec",
    "inspect_model",
    "model_from_xml",
    "task_spec",
]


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


def _mujoco_message(exc: BaseException) -> str:
    """MuJoCo's own error text on one line."""
    return " ".join(str(exc).split()) or type(exc).__name__


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except (OSError, ValueError):  # e.g. a name too long or with a NUL byte in it
        return False


def _spec_from_file(path: Path, where: str) -> mujoco.MjSpec:
    """Parses an MJCF file, with every asset file turned into an absolute path."""
    if not _is_file(path):
        raise fail(where, f"expected an MJCF file, found no file at {path}")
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
        raise fail(
            where,
            f"no Menagerie robot {name!r}{near(name, known)}; robots are: " + ", ".join(known),
        ) from None
    except mujoco_menagerie.MenagerieError as exc:
        raise ModelError(f"{where}: the Menagerie registry cannot be read: {exc}") from None


def _menagerie_spec(
    robot: mujoco_menagerie.Robot, entry: str, where: str, entry_where: str
) -> mujoco.MjSpec:
    """Parses one Menagerie entry point, fetching the robot first if it is not local."""
    if entry not in robot.entry_names:
        raise fail(
            entry_where,
            f"robot {robot.name!r} has no entry point {entry!r}{near(entry, robot.entry_names)};"
            f" its entry points are: {listing(robot.entry_names)}",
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
            raise unknown(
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
            raise unknown(
                f"{file}: model.attach_body",
                "body",
                source.attach_body,
                [b.name for b in parent.bodies],
                "in the scene",
            )
    else:
        body = parent.worldbody
    parent.attach(child, prefix=source.prefix, frame=body.add_frame())


def task_spec(source: ModelSource, task_dir: Path, file: str) -> tuple[mujoco.MjSpec, str]:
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


def _check_round_trip(reference: mujoco.MjModel, model: mujoco.MjModel, where: str) -> None:
    """Raises ModelError unless the reloaded `model` has the layout of `reference`."""
    sizes = ("nq", "nv", "nu", "nbody", "njnt", "ngeom", "nsite", "nmesh", "nkey")
    differ = [s for s in sizes if getattr(reference, s) != getattr(model, s)]
    for obj, count in (
        (mujoco.mjtObj.mjOBJ_BODY, "nbody"),
        (mujoco.mjtObj.mjOBJ_JOINT, "njnt"),
        (mujoco.mjtObj.mjOBJ_GEOM, "ngeom"),
    ):
        if not differ and object_names(reference, obj, getattr(reference, count)) != object_names(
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


def compile_spec(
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
def attach_notes_silenced() -> Iterator[None]:
    """Drops MuJoCo's notes about attaching; its other warnings become Python warnings.

    Attaching a robot makes MuJoCo note option conflicts (the scene's <option> wins) and
    an empty prefix (harmless here: `compile_spec` checks that the export reloads the same).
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
    with attach_notes_silenced():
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
    bodies = object_names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody)
    joints = object_names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
    geoms = object_names(model, mujoco.mjtObj.mjOBJ_GEOM, model.ngeom)
    r = Resolver(model, where)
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
        keyframes=object_names(model, mujoco.mjtObj.mjOBJ_KEY, model.nkey),
    )
