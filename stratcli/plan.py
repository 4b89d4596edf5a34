"""The hybrid path as a file: waypoints with their strata, the pairs, the goal, and stats.

A plan is one JSON document (`format: "stratcli-plan/2"`) saved next to the standalone
MJCF of the scene it was planned in, so that `strat check` can re-verify it from the two
files alone. Serialisation is deterministic: the same `Plan` gives byte-identical files
(fixed key order, floats as Python `repr`, mapping keys sorted, no timestamps and no
wall-clock measurement: the planning time stays in memory, on `PlanResult.stats`).
The records and their rules are `stratcli.records`; this module reads and writes the files.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping
from pathlib import Path, PurePosixPath

from pydantic import ValidationError

from stratcli.errors import PlanError, StratError
from stratcli.fileio import atomic_write_bytes, atomic_write_text
from stratcli.records import (
    MOVES,
    PLAN_FORMAT,
    READABLE_FORMATS,
    STATUSES,
    BallGoalRecord,
    GoalRecord,
    JointGoalRecord,
    PairRecord,
    Plan,
    SE2GoalRecord,
    Stats,
    Waypoint,
    describe,
)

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

# --- files ----------------------------------------------------------------------------------


def dumps_plan(plan: Plan) -> str:
    """The plan file's text: JSON, indent 1, floats as `repr`, a final newline.

    Non-finite floats are written as `NaN`/`Infinity` (Python's JSON dialect) so a broken
    plan can still be saved and then rejected by `strat check`.
    """
    # The json module writes the text, not pydantic: its float repr and layout are the format.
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
        return Plan.from_json(text)
    except ValidationError as exc:
        first = exc.errors()[0]
        if first["type"] == "json_invalid":
            raise PlanError(
                f"Plan file {plan_path} is not valid JSON ({first['ctx']['error']}); it may be "
                "truncated. Plan the task again to rewrite it."
            ) from None
        problem = describe(exc)
    raise PlanError(f"Plan file {plan_path} is not a readable {_version(text)} plan: {problem}.")


def _version(text: str) -> str:
    """The format a plan file's text claims, if it is one this stratcli reads (for messages)."""
    try:
        data = json.loads(text)
    except ValueError:
        return PLAN_FORMAT
    version = data.get("format") if isinstance(data, dict) else None
    return version if version in READABLE_FORMATS else PLAN_FORMAT
