"""The held contacts of a solved path pressed in, so that a position-controlled robot
following it pushes on what it holds.

The search holds a contact at a small positive gap (its witness points apart, its normal
defined). A robot that follows such a path exactly exerts no force through a contact
until the object lags behind it: two fingertips that the plan has turning a cube by
sticking friction then touch it one at a time, and the cube turns as that one contact's
force turns it (docs/experiments/2026-12-23-press.md). Here every run of waypoints that
holds robot-object contacts is projected, over the robot's coordinates alone, to gaps of
`-planner.press` contact tolerances: each sticking contact's anchor is moved into the
object once for its whole leaf (by what brings the leaf's median gap there), and the other
held contacts' gap rows aim there. The object's coordinates and every label are kept; a
run that cannot be pressed, or whose pressed steps would pass through a surface, leave a
cone or carry a kept-face contact onto another face, keeps the search's configurations.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from stratcli.cone import Cones
from stratcli.faces import KeptFaces
from stratcli.projection import Projector
from stratcli.stratum import anchor_gap
from stratcli.topology import Topology
from stratcli.tree import Anchor, State, Waypoint

__all__ = ["Press", "press_label"]

# `RigidContacts.partners`: a pair and the sticking contacts among others of its rigid body
Partners = Callable[[int, tuple[int, ...]], tuple[int, ...]]

# how far apart a moved anchor's points may be where its run is left unpressed [contact
# tolerances]: `strat check` allows one
_ANCHOR_SLACK = 0.9


class Press:
    """Presses the held contacts of a path in by `depth` [m].

    Args:
        topo: the scene's topology (which pairs are robot-object contacts).
        proj: the space's projector (its geometry, limits and weights are shared).
        cones: the space's cone test (a pressed step must stay in its contacts' cones).
        faces: the faces held contacts keep (a pressed one stays on them).
        depth: how far a held contact's gap goes below zero [m]; 0 leaves paths alone.
        partners: `RigidContacts.partners` (the sticking contacts of one rigid robot body
            as a given one's), for a make's waypoints short of some of them; None: none.
    """

    def __init__(
        self,
        topo: Topology,
        proj: Projector,
        cones: Cones,
        faces: KeptFaces,
        depth: float,
        partners: Partners | None = None,
    ):
        self.depth = depth
        self.partners = partners
        self.proj = proj
        self.cones = cones
        self.faces = faces
        self.geo = proj.geo
        self.robot_cols = topo.robot_cols
        self.object_side = topo.object_side
        self.robot_pair = topo.robot_pair
        # pressed in, a held contact may end a step a tenth of a tolerance deeper than its
        # press and dip a little further between waypoints, still above `strat check`'s -1
        tol = proj.contact_tol
        self.sink = max(proj.sink, depth / tol + 0.1)
        held_floor = min(proj.held_floor, -(self.sink + 0.05))
        self.pressed = proj.with_offset(-depth, sink=self.sink, held_floor=held_floor)

    def __call__(self, path: list[Waypoint]) -> list[Waypoint]:
        """`path` with its held robot-object contacts pressed in.

        A run of waypoints with one label is pressed whole or not at all: where one of
        its waypoints cannot be, or a step into, out of or along it would pass through a
        surface or leave a cone, it keeps the search's configurations. A leaf's anchor
        is the same all along it (a sticking contact's recorded point never changes while
        it is held), so a run left unpressed keeps its leaves' moved anchors where they
        lie within `_ANCHOR_SLACK` contact tolerances of its points; a leaf where that
        fails is not moved at all, and its runs are pressed again without it."""
        if self.depth <= 0.0:
            return path
        moved = self._anchors(path)
        runs = _runs(path)
        # a make's waypoints short of all its contacts go with the run the make ends in
        labels = [press_label(path, runs, r, self.partners) for r in range(len(runs))]
        keys = [{_key(a) for a in st.anchors} for st in labels]
        pressed = [
            self._press_run(path[lo:hi], moved, labels[r]) for r, (lo, hi) in enumerate(runs)
        ]
        start = 0  # the steps before this one are clear
        while True:
            out: list[Waypoint] = []
            stuck: set[tuple[int, bytes, bytes]] = set()
            for (lo, hi), run in zip(runs, pressed, strict=True):
                kept = run if run is not None else self._kept(path[lo:hi], moved, stuck)
                out += kept
            if stuck:  # leaves whose anchors cannot stay moved: none of their runs is
                for k in stuck:
                    del moved[k]
                for r, (lo, hi) in enumerate(runs):
                    if keys[r] & stuck:
                        pressed[r] = self._press_run(path[lo:hi], moved, labels[r])
                start = 0
                continue
            bad = self._crossed(out, start, path)
            if bad is None:
                return out
            hit = [r for r, (lo, hi) in enumerate(runs) if lo <= bad + 1 and bad < hi]
            if not any(pressed[r] is not None for r in hit):
                return path  # the search's own path is the one that crosses: leave it
            for r in hit:
                pressed[r] = None
            start = max(0, runs[hit[0]][0] - 1)

    def _kept(
        self,
        run: list[Waypoint],
        moved: dict[tuple[int, bytes, bytes], Anchor],
        stuck: set[tuple[int, bytes, bytes]],
    ) -> list[Waypoint]:
        """A run as the search made it, with its leaves' moved anchors; those that lie
        further than `_ANCHOR_SLACK` contact tolerances from its points go into `stuck`."""
        st = run[0].state
        if not any(_key(a) in moved for a in st.anchors):
            return run
        anchors = tuple(moved.get(_key(a), a) for a in st.anchors)
        slack = _ANCHOR_SLACK * self.proj.contact_tol
        for wp in run:
            self.proj.evaluate(wp.state.q)
            stuck.update(_key(a0) for a0, a in zip(st.anchors, anchors, strict=True)
                         if a is not a0 and anchor_gap(self.geo, a) > slack)  # fmt: skip
        return [Waypoint(State(w.state.q, st.active, anchors, w.state.faces), w.move) for w in run]

    def _press_run(
        self, run: list[Waypoint], moved: dict[tuple[int, bytes, bytes], Anchor], label: State
    ) -> list[Waypoint] | None:
        """`_run` under `label`, or where that will not go and `label` is not the run's
        own, under its own."""
        out = self._run(run, moved, label)
        if out is None and label is not run[0].state:
            out = self._run(run, moved)
        return out

    def _run(
        self,
        run: list[Waypoint],
        moved: dict[tuple[int, bytes, bytes], Anchor],
        label: State | None = None,
    ) -> list[Waypoint] | None:
        """A run pressed in under `label`'s active set and anchors (by default its own),
        or None (nothing held to press, or a waypoint that will not go)."""
        st = run[0].state if label is None else label
        if not any(self.robot_pair[i] and self.object_side[i] for i in st.active):
            return None
        anchors = tuple(moved.get(_key(a), a) for a in st.anchors)
        out: list[Waypoint] = []
        geo = self.geo
        shift = None  # the last waypoint's press: the next one starts from it pressed alike
        for wp in run:
            # the last press carried onto the next waypoint may take a joint past its limit
            q0 = wp.state.q if shift is None else self.proj.clip(geo.integrate(wp.state.q, shift))
            pr = self.pressed.project(
                q0, st.active, anchors, self.robot_cols, max_iter=20, through=True
            )
            if not pr.converged or pr.active != st.active or not self.proj.within_limits(pr.q):
                return None
            self.proj.evaluate(pr.q)
            # a rigid body's second pin drops its row along the line between the pins, so
            # a projection can converge with that pin's points apart, a label `strat
            # check` refuses
            if any(anchor_gap(geo, a) > 0.99 * self.proj.contact_tol for a in anchors):
                return None
            faces = self.faces.kept(out[-1].state.faces if out else wp.state.faces, st.active)
            if faces is None:  # pressed, the contact's point has left the faces it kept
                return None
            shift = geo.difference(wp.state.q, pr.q)
            out.append(Waypoint(State(pr.q, st.active, anchors, faces), wp.move))
        return out

    def _crossed(self, path: list[Waypoint], start: int, search: list[Waypoint]) -> int | None:
        """The first step k >= start (waypoint k to k + 1) that is not `clear`, or None.
        A step whose two waypoints are the search's own (`search`, index for index) is
        not checked again: the search swept each step it took and checked its held
        contacts' cones (a detour's splice checks the one hop it adds with `clear`)."""
        for k in range(start, len(path) - 1):
            a, b = path[k], path[k + 1]
            if a is search[k] and b is search[k + 1]:
                continue
            if not self.clear(a, b):
                return k
        return None

    def clear(self, a: Waypoint, b: Waypoint) -> bool:
        """Whether the straight step from a to b passes through no surface and moves the
        object's point of each contact held at both ends inside its cone (as `strat
        check` takes the cone: the normal at the step's start)."""
        proj = self.pressed
        held = tuple(sorted(set(a.state.active) & set(b.state.active)))
        phi = proj.evaluate(a.state.q)
        points = self.cones.points(self.cones.data(held)) if held else []
        if not proj.segment_clear(a.state.q, b.state.q, phi, held):
            return False
        return not points or self.cones.finite_ok(points)

    def _anchors(self, path: list[Waypoint]) -> dict[tuple[int, bytes, bytes], Anchor]:
        """Each robot-object sticking anchor of the path with its object point moved into
        the object along the contact's normal, so that the leaf's median gap becomes
        `-depth`: a pinned point rolls on a curved fingertip and its gap drifts along the
        leaf, so the move is cut to keep its least gap above the pins' floor (`sink`
        contact tolerances deep), and is never outward. The pins of one rigid body held
        together (`_rigid_groups`) move by one vector, along their mean normal."""
        gaps: dict[tuple[int, bytes, bytes], list[tuple[float, Anchor, np.ndarray]]] = {}
        for wp in path:
            st = wp.state
            pinned = self._pinned(st.anchors)
            if not pinned:
                continue
            phi = self.proj.evaluate(st.q)
            for a in pinned:
                gaps.setdefault(_key(a), []).append((float(phi[a.pair]), a, st.q))
        floor = (self.sink - 0.05) * self.proj.contact_tol
        # per anchor: how far into the object it goes, and the waypoint it is moved at
        wanted: dict[tuple[int, bytes, bytes], tuple[float, Anchor, np.ndarray]] = {}
        for k, seen in gaps.items():
            values = np.array([g for g, _a, _q in seen])
            by = min(float(np.median(values)) + self.depth, float(values.min()) + floor)
            _gap, a, q = seen[int(np.argmin(np.abs(values - np.median(values))))]
            wanted[k] = (by, a, q)
        moved = {}
        done: set[tuple[int, bytes, bytes]] = set()
        for group in self._rigid_groups(path):
            # pins of one rigid body move by one world vector, along their mean normal
            # and no further than the least of them may go: moved each along its own
            # normal, their object points would no longer lie as the body's points do
            done |= set(group)
            self.proj.evaluate(wanted[group[0]][2])
            M = np.array([self._inward(wanted[k][1].pair) for k in group])
            mean = M.sum(axis=0)
            mean /= max(float(np.linalg.norm(mean)), 1e-12)
            along = M @ mean
            if float(along.min()) < 0.5:  # normals too far apart to press by one move
                continue
            t = min(wanted[k][0] / c for k, c in zip(group, along, strict=True))
            if t <= 0.0:
                continue
            for k in group:
                moved[k] = self._moved(wanted[k][1], t * mean)
        for k, (by, a, q) in wanted.items():
            if k in done or by <= 0.0:
                continue
            self.proj.evaluate(q)
            moved[k] = self._moved(a, by * self._inward(a.pair))
        return moved

    def _pinned(self, anchors: tuple[Anchor, ...]) -> list[Anchor]:
        """The anchors of robot-object pairs (those the press moves)."""
        return [a for a in anchors if self.robot_pair[a.pair] and self.object_side[a.pair]]

    def _inward(self, pair: int) -> np.ndarray:
        """The unit normal into the object at a pair's witness points (current state)."""
        return self.cones.object_contact(pair)[2]

    def _moved(self, a: Anchor, v: np.ndarray) -> Anchor:
        """The anchor with its object point moved by the world vector v (current state)."""
        geo = self.geo
        if int(self.object_side[a.pair]) == 2:
            b2 = int(geo.body2[a.pair])
            return Anchor(a.pair, a.local1, geo.to_local(b2, geo.to_world(b2, a.local2) + v))
        b1 = int(geo.body1[a.pair])
        return Anchor(a.pair, geo.to_local(b1, geo.to_world(b1, a.local1) + v), a.local2)

    def _rigid_groups(self, path: list[Waypoint]) -> list[tuple[tuple[int, bytes, bytes], ...]]:
        """The robot-object anchors held together in some waypoint whose pairs are
        `partners` (one rigid robot body's), each group once, in path order."""
        if self.partners is None:
            return []
        groups: list[tuple[tuple[int, bytes, bytes], ...]] = []
        seen: set[tuple[int, bytes, bytes]] = set()
        for wp in path:
            pinned = self._pinned(wp.state.anchors)
            for a in pinned:
                if _key(a) in seen:
                    continue
                others = tuple(b.pair for b in pinned if b is not a)
                mates = set(self.partners(a.pair, others)) - {a.pair}
                group = tuple(_key(b) for b in pinned if b is a or b.pair in mates)
                if len(group) > 1 and not seen & set(group):
                    groups.append(group)
                    seen |= set(group)
        return groups


def press_label(
    path: list[Waypoint], runs: list[tuple[int, int]], r: int, partners: Partners | None
) -> State:
    """The label run r is pressed under: its own, or, for a make's waypoints short of
    some of its contacts (one fingertip of a rigid pair closed a waypoint before the
    other), the label of the run the make goes on into, where every contact that run
    adds is a `partners` of one this run holds. Pressed alone, the one closed contact's
    moved anchor lies past `_ANCHOR_SLACK` from it and is dropped for its whole leaf,
    and the push that follows runs with that contact unpressed: in physics the other
    pushes alone and turns the object (docs/experiments/2026-12-24-fingertips-on-the-sides.md).
    Contacts of other bodies made one after the other (a hand's fingers) keep their own."""
    lo, hi = runs[r]
    st = path[lo].state
    if partners is None or r + 1 == len(runs) or any(wp.move != "make" for wp in path[lo:hi]):
        return st
    nxt = path[runs[r + 1][0]]
    added = tuple(sorted(set(nxt.state.active) - set(st.active)))
    if nxt.move != "make" or not added or not set(st.active) < set(nxt.state.active):
        return st
    if not all(any(a in partners(p, added) for p in st.active) for a in added):
        return st
    if not {_key(a) for a in st.anchors} <= {_key(a) for a in nxt.state.anchors}:
        return st
    return nxt.state


def _runs(path: list[Waypoint]) -> list[tuple[int, int]]:
    """[lo, hi) index ranges of the path's runs of one label (active set and anchors)."""
    runs, lo = [], 0
    for k in range(1, len(path) + 1):
        if k == len(path) or _label(path[k]) != _label(path[lo]):
            runs.append((lo, k))
            lo = k
    return runs


def _label(wp: Waypoint) -> tuple[tuple[int, ...], tuple[tuple[int, bytes, bytes], ...]]:
    return wp.state.active, tuple(_key(a) for a in wp.state.anchors)


def _key(a: Anchor) -> tuple[int, bytes, bytes]:
    return (a.pair, a.local1.tobytes(), a.local2.tobytes())
