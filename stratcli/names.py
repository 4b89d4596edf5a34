"""The names of one task looked up in one model, and the messages that say what is wrong
with one: each names the task file and its dotted key, and a misspelt name gets the close
matches and a listing of what the model has."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence
from fnmatch import fnmatchcase

import mujoco
import numpy as np

from stratcli.errors import TaskError

__all__ = ["SCALAR", "Resolver", "fail", "listing", "near", "object_names", "unknown"]


_JOINT_TYPES = {
    mujoco.mjtJoint.mjJNT_FREE: "free",
    mujoco.mjtJoint.mjJNT_BALL: "ball",
    mujoco.mjtJoint.mjJNT_SLIDE: "slide",
    mujoco.mjtJoint.mjJNT_HINGE: "hinge",
}
_JOINT_NDOF = {"free": 6, "ball": 3, "slide": 1, "hinge": 1}
SCALAR = ("slide", "hinge")  # the joint types with one coordinate
_MAX_LISTED = 15


def fail(where: str, text: str) -> TaskError:
    """A TaskError `where: text.`, where `where` names the file and the dotted key."""
    return TaskError(f"{where}: {text}.")


def listing(names: Sequence[str], limit: int = _MAX_LISTED) -> str:
    """`a, b, c` with at most `limit` names, then how many there are in all."""
    shown = [repr(n) for n in names[:limit]]
    more = f", ... ({len(names)} in all)" if len(names) > limit else ""
    return ", ".join(shown) + more if names else "(none)"


def near(name: str, names: Iterable[str]) -> str:
    """` (did you mean 'x'?)` when some of `names` is close to `name`, else ``."""
    close = difflib.get_close_matches(name, [n for n in names if n], n=3)
    if not close:
        return ""
    return " (did you mean " + " or ".join(repr(c) for c in close) + "?)"


def unknown(
    where: str, kind: str, name: str, names: Sequence[str], among: str = "in the model"
) -> TaskError:
    """`no joint 'x' in the model (did you mean 'y'?); joints are: ...`."""
    named = [n for n in names if n]
    plural = "bodies" if kind == "body" else f"{kind}s"
    return fail(
        where,
        f"no {kind} {name!r} {among}{near(name, named)}; {plural} are: {listing(named)}",
    )


def object_names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> list[str]:
    """The names of a model's objects of one kind, by id ("" for an unnamed one)."""
    return [mujoco.mj_id2name(model, obj, i) or "" for i in range(count)]


class Resolver:
    """Looks names of one task up in one model, with messages naming the task's keys."""

    def __init__(self, model: mujoco.MjModel, file: str) -> None:
        self.model = model
        self.file = file
        self.joint_names = object_names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
        self.body_names = object_names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody)
        self.geom_names = object_names(model, mujoco.mjtObj.mjOBJ_GEOM, model.ngeom)
        self.joint_ids = {n: i for i, n in enumerate(self.joint_names) if n}

    def where(self, key: str) -> str:
        return f"{self.file}: {key}"

    def joint(self, name: str, key: str, types: Sequence[str] | None = None) -> int:
        """The id of joint `name`; with `types`, it must be one of those joint types."""
        j = self.joint_ids.get(name)
        if j is None:
            raise unknown(self.where(key), "joint", name, self.joint_names)
        if types is not None and self.joint_type(j) not in types:
            expected = " or ".join(types)
            raise fail(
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
            raise fail(
                self.where(key),
                f"expected a value within the range [{lo:g}, {hi:g}] of joint "
                f"{self.joint_names[j]!r}, found {value:g}",
            )

    def bodies(self, pattern: str, key: str) -> list[int]:
        """Ids of the bodies whose name matches the glob `pattern`."""
        found = [b for b, n in enumerate(self.body_names) if n and fnmatchcase(n, pattern)]
        if not found:
            raise unknown(self.where(key), "body", pattern, self.body_names)
        return found

    def geoms(self, body: int) -> list[int]:
        return [int(g) for g in np.flatnonzero(self.model.geom_bodyid == body)]

    def collision(self, g: int) -> bool:
        return bool(self.model.geom_contype[g] != 0 or self.model.geom_conaffinity[g] != 0)
