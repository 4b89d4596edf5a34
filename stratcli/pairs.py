"""A task's `pairs:` entries resolved in its model: body globs expanded into one PairSpec
per body pair, each side's geoms (collision geoms, a name filter, bodies attached rigidly),
and the boxes a keep_face pair needs on its object side."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fnmatch import fnmatchcase

import mujoco
import numpy as np

from stratcli.names import Resolver, fail, listing, near
from stratcli.task import Pair

__all__ = ["PairSpec", "check_faces", "check_resting_planes", "resolve_pairs", "side_kind"]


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


def _side_geoms(
    r: Resolver, bodies: list[int], globs: list[str] | None, key: str, gkey: str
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
                on = listing([r.body_names[b] for b in bodies])
                raise fail(
                    r.where(f"{gkey}[{k}]"),
                    f"no geom matching {pattern!r} on body {on}{near(pattern, candidates)}; "
                    f"their named geoms are: {listing(candidates)}",
                )
    kept = {b: gs for b, gs in chosen.items() if gs}
    if not kept:
        on = listing([r.body_names[b] for b in bodies])
        what = (
            "geoms matching the filter"
            if globs is not None
            else ("collision geoms (contype or conaffinity non-zero)")
        )
        raise fail(
            r.where(gkey if globs is not None else key),
            f"expected a body with {what}, found none on body {on}",
        )
    return kept


def _attached_geoms(
    r: Resolver,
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
        raise fail(
            r.where(f"{key}.body{side}"),
            f"expected one body where attached{side} is given, found "
            f"{listing([r.body_names[b] for b in bodies])}",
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
                raise fail(
                    r.where(f"{akey}[{k}]"),
                    f"expected a body below {r.body_names[frame]!r} in the model's tree, "
                    f"found {r.body_names[b]!r} is not",
                )
            if free:
                raise fail(
                    r.where(f"{akey}[{k}]"),
                    f"expected {r.body_names[b]!r} held rigid to {r.body_names[frame]!r}, "
                    f"found joint {listing(free)} between them unlocked (lock it under "
                    "'lock:')",
                )
            if b != frame and b not in extra:
                extra.append(b)
    both = _side_geoms(r, [frame, *extra], globs, f"{key}.body{side}", f"{key}.geoms{side}")
    return {frame: [g for b in (frame, *extra) for g in both.get(b, [])]}


def resolve_pairs(
    r: Resolver, entries: Sequence[Pair], locked: Mapping[str, float]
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
            raise fail(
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
            raise fail(
                r.where(key),
                "expected two different bodies, found only a body paired with itself "
                f"({listing([r.body_names[b] for b in geoms1])})",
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
                raise fail(
                    r.where(key),
                    f"expected each body pair once, found bodies {n1!r} and {n2!r} in both "
                    f"pairs[{other}] and pairs[{i}]",
                )
            by_bodies[frozenset((b1, b2))] = i
            other = by_name.get(name)
            if other is not None:
                raise fail(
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


def check_faces(
    r: Resolver, pairs: Sequence[PairSpec], origin: Sequence[int], passive: Sequence[str]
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
            raise fail(
                r.where(key),
                f"expected a pair with a passive object, found neither {p.body1!r} nor "
                f"{p.body2!r} moved by the passive joints",
            )
        body, geoms = (p.body2, p.geom_ids2) if side == 2 else (p.body1, p.geom_ids1)
        others = [g for g in geoms if int(m.geom_type[g]) != mujoco.mjtGeom.mjGEOM_BOX]
        if others:
            raise fail(
                r.where(key),
                f"expected box geoms on the object side (their faces are what a contact "
                f"keeps), found {r.geom_names[others[0]]!r} on body {body!r}, which is not a box",
            )


def side_kind(model: mujoco.MjModel, geoms: Sequence[int], passive_dofs: np.ndarray) -> str:
    """What moves a pair's side: "fixed" (nothing), "object" (the passive joints alone) or
    "robot" (some other joint)."""
    passive = {int(d) for d in passive_dofs}
    dofs: set[int] = set()
    for g in geoms:
        b = int(model.geom_bodyid[g])
        while b > 0:
            dofs |= {int(d) for d in np.flatnonzero(model.dof_bodyid == b)}
            b = int(model.body_parentid[b])
    return "fixed" if not dofs else "object" if dofs <= passive else "robot"


def check_resting_planes(
    r: Resolver,
    pairs: Sequence[PairSpec],
    origin: Sequence[int],
    start_qpos: np.ndarray,
    passive_dofs: np.ndarray,
) -> None:
    """Refuse an apart pair between the object and a fixed side that takes in a plane the
    object rests on at the start (the floor of `body2: world`): the object could never be
    apart from it, and the start would be refused; the error says how to name the
    obstacles alone."""
    model = r.model
    data = mujoco.MjData(model)
    data.qpos[:] = start_qpos
    mujoco.mj_kinematics(model, data)
    plane = int(mujoco.mjtGeom.mjGEOM_PLANE)
    for p, entry in zip(pairs, origin, strict=True):
        if p.contact:
            continue
        for n, fixed, obj in ((2, p.geom_ids2, p.geom_ids1), (1, p.geom_ids1, p.geom_ids2)):
            if side_kind(model, fixed, passive_dofs) != "fixed":
                continue
            if side_kind(model, obj, passive_dofs) != "object":
                continue
            for g in (g for g in fixed if int(model.geom_type[g]) == plane):
                gap = min(mujoco.mj_geomDistance(model, data, g, o, 1.0, None) for o in obj)
                if gap > 1e-6:
                    continue
                rest = [model.geom(h).name or f"geom {h}" for h in fixed if h != g]
                hint = (
                    f"name the obstacles alone with `geoms{n}` (the side's other geoms: "
                    f"{listing(rest)})"
                    if rest
                    else "leave the plane out of the pair"
                )
                raise fail(
                    r.where(f"pairs[{entry}].body{n}"),
                    f"expected the object clear of an apart pair's geoms at the start, found "
                    f"pair {p.name!r} ({p.body1} / {p.body2}, kind: apart) takes in the plane "
                    f"{model.geom(g).name or f'geom {g}'!r}, which the object rests on (gap "
                    f"{gap:.3g} m); {hint}",
                )
