"""What `strat check` reads a plan as: its joints and pairs resolved in its model, every
pair's gap at a configuration, and the tally of violations found.

Nothing here comes from the planner: names are looked up in the model loaded from the
plan's MJCF, and gaps are `mj_geomDistance` over every geom pair of every pair.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from stratcli.plan import PairRecord, Plan

__all__ = [
    "DISTMAX",
    "FREE",
    "BALL",
    "KEEP",
    "CheckedPair",
    "Gaps",
    "Joints",
    "Tally",
    "evaluate",
    "fmt",
    "resolve_joints",
    "resolve_pairs",
]

KEEP = 50  # violation messages kept in the report
DISTMAX = 1e3  # large enough that every gap is computed, not cut off [m]
FREE = int(mujoco.mjtJoint.mjJNT_FREE)
BALL = int(mujoco.mjtJoint.mjJNT_BALL)


def fmt(x: float) -> str:
    """A number as the check's messages print it (6 significant digits)."""
    return f"{x:.6g}"


class Tally:
    """The violations found so far (every one counted, the first `KEEP` kept), the deepest
    penetration seen, and the sub-steps the continuous sweep evaluated."""

    def __init__(self) -> None:
        self.messages: list[str] = []
        self.count = 0
        self.max_pen = 0.0
        self.substeps = 0

    def bad(self, message: str) -> None:
        self.count += 1
        if len(self.messages) < KEEP:
            self.messages.append(message)


@dataclass(frozen=True)
class CheckedPair:
    """A plan pair resolved against the model."""

    rec: PairRecord
    index: int
    body1: int
    body2: int
    geoms: tuple[tuple[int, int], ...]  # every (geom of body1, geom of body2)
    object_side: int  # 2: body2 carries a passive joint, 1: body1 does, 0: neither


@dataclass
class Gaps:
    """Gaps of every pair at one configuration, with the argmin witness points and poses."""

    phi: np.ndarray  # (npairs,) [m]
    fromto: np.ndarray  # (npairs, 6) witness points of the argmin geom pair (world) [m]
    argmin: np.ndarray  # (npairs,) index into the pair's `geoms` of that geom pair
    xpos: np.ndarray  # (nbody, 3)
    xmat: np.ndarray  # (nbody, 9)
    geom_xpos: np.ndarray  # (ngeom, 3)
    geom_xmat: np.ndarray  # (ngeom, 9)

    def world(self, body: int, local: Sequence[float]) -> np.ndarray:
        """A point given in a body's frame, in the world at this configuration [m]."""
        return self.xpos[body] + self.xmat[body].reshape(3, 3) @ np.asarray(local, dtype=float)


def evaluate(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    pairs: Sequence[CheckedPair],
    qpos: np.ndarray,
    tally: Tally,
) -> Gaps:
    """Every pair's gap at qpos, by brute force over its geom pairs (`data` is left there)."""
    m, d = model, data
    d.qpos[:] = qpos
    # Geom poses are all mj_geomDistance needs; nothing else of mj_forward is used.
    mujoco.mj_kinematics(m, d)
    phi = np.full(len(pairs), np.inf)
    fromto = np.zeros((len(pairs), 6))
    argmin = np.zeros(len(pairs), dtype=int)
    scratch = np.zeros(6)
    for i, pair in enumerate(pairs):
        for k, (g1, g2) in enumerate(pair.geoms):
            dist = mujoco.mj_geomDistance(m, d, g1, g2, DISTMAX, scratch)
            if dist < phi[i]:
                phi[i] = dist
                fromto[i] = scratch
                argmin[i] = k
    if len(pairs):
        tally.max_pen = max(tally.max_pen, float(-phi.min()))
    return Gaps(
        phi=phi,
        fromto=fromto,
        argmin=argmin,
        xpos=d.xpos.copy(),
        xmat=d.xmat.copy(),
        geom_xpos=d.geom_xpos.copy(),
        geom_xmat=d.geom_xmat.copy(),
    )


# --- resolution of names ------------------------------------------------------------------


@dataclass(frozen=True)
class Joints:
    """The plan's passive and locked joints in the model."""

    passive_dofs: np.ndarray  # (k,) int, sorted
    moved: set[int]  # bodies a passive joint moves: those carrying one, and their descendants
    locked: list[tuple[str, int, float]]  # (joint name, qpos address, value)


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    return int(mujoco.mj_name2id(model, kind, name))


def _passive_bodies(model: mujoco.MjModel, joint_ids: Sequence[int]) -> set[int]:
    """Bodies moved by a passive joint: those carrying one, and their descendants."""
    carriers = {int(model.jnt_bodyid[j]) for j in joint_ids}
    moved: set[int] = set()
    for b in range(model.nbody):
        a = b
        while a > 0:
            if a in carriers:
                moved.add(b)
                break
            a = int(model.body_parentid[a])
    return moved


def resolve_joints(plan: Plan, model: mujoco.MjModel, tally: Tally) -> Joints:
    """The plan's passive joints (their dofs, the bodies they move) and locked joints."""
    m = model
    passive_ids: list[int] = []
    dofs: list[int] = []
    for name in plan.passive_joints:
        j = _id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            tally.bad(f"passive joint '{name}' is not in the model")
            continue
        passive_ids.append(j)
        ndof = {FREE: 6, BALL: 3}.get(int(m.jnt_type[j]), 1)
        adr = int(m.jnt_dofadr[j])
        dofs.extend(range(adr, adr + ndof))
    locked: list[tuple[str, int, float]] = []
    for name, value in sorted(plan.locked_joints.items()):
        j = _id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            tally.bad(f"locked joint '{name}' is not in the model")
        else:
            locked.append((name, int(m.jnt_qposadr[j]), float(value)))
    return Joints(
        passive_dofs=np.array(sorted(set(dofs)), dtype=int),
        moved=_passive_bodies(m, passive_ids),
        locked=locked,
    )


def _resolve_geoms(
    model: mujoco.MjModel, rec: PairRecord, side: int, tally: Tally
) -> list[int] | None:
    names = rec.geoms1 if side == 1 else rec.geoms2
    ids = rec.geom_ids1 if side == 1 else rec.geom_ids2
    out: list[int] = []
    for i, (name, gid) in enumerate(zip(names, ids, strict=True)):
        if name:
            found = _id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
            if found < 0:
                tally.bad(f"pair '{rec.name}': geoms{side}[{i}] '{name}' is not in the model")
                return None
            if found != gid:
                tally.bad(
                    f"pair '{rec.name}': geoms{side}[{i}] '{name}' has id {found} in the "
                    f"model, the plan says {gid}"
                )
            out.append(found)
        elif 0 <= gid < model.ngeom:
            out.append(gid)
        else:
            tally.bad(f"pair '{rec.name}': geom_ids{side}[{i}] = {gid} is not a geom id")
            return None
    if not out:
        tally.bad(f"pair '{rec.name}': body{side} has no geoms")
        return None
    return out


def resolve_pairs(
    plan: Plan,
    model: mujoco.MjModel,
    moved: set[int],
    tally: Tally,
    keep_face: Callable[[CheckedPair, int], None],
) -> list[CheckedPair]:
    """The plan's pairs that resolve in the model, in plan order; `keep_face(pair, i)` is
    called for each keep_face pair as it resolves (i: its position in the list), so that
    what it reports comes in pair order with the rest."""
    pairs: list[CheckedPair] = []
    seen: set[str] = set()
    for index, rec in enumerate(plan.pairs):
        if rec.name in seen:
            tally.bad(f"pair '{rec.name}' appears twice in pairs")
            continue
        seen.add(rec.name)
        b1 = _id(model, mujoco.mjtObj.mjOBJ_BODY, rec.body1)
        b2 = _id(model, mujoco.mjtObj.mjOBJ_BODY, rec.body2)
        if b1 < 0 or b2 < 0:
            missing = rec.body1 if b1 < 0 else rec.body2
            tally.bad(f"pair '{rec.name}': body '{missing}' is not in the model")
            continue
        g1 = _resolve_geoms(model, rec, 1, tally)
        g2 = _resolve_geoms(model, rec, 2, tally)
        if g1 is None or g2 is None:
            continue
        # body1 is the robot side by convention; the object side is the body a passive
        # joint moves (body2 preferred when both are).
        object_side = 2 if b2 in moved else 1 if b1 in moved else 0
        pair = CheckedPair(
            rec=rec,
            index=index,
            body1=b1,
            body2=b2,
            geoms=tuple((a, b) for a in g1 for b in g2),
            object_side=object_side,
        )
        pairs.append(pair)
        if rec.keep_face:
            keep_face(pair, len(pairs) - 1)
    return pairs
