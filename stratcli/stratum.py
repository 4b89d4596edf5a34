"""Strata: active sets, sticking anchors, the stacked h_A / J_A, LICQ and contact cones."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stratcli.distance import Geometry
from stratcli.tree import Anchor, State

__all__ = [
    "Anchor",
    "State",
    "Rows",
    "stack_rows",
    "pin_rows",
    "anchor_gap",
    "tangent_projector",
    "licq_rank",
]


@dataclass
class Rows:
    """The stacked constraint of a stratum at one configuration, over chosen columns."""

    h: np.ndarray  # (k,) residuals
    J: np.ndarray  # (k, len(cols)) Jacobian


def stack_rows(
    geo: Geometry,
    active: tuple[int, ...],
    anchors: tuple[Anchor, ...],
    cols: np.ndarray,
    offset: float,
) -> Rows:
    """h_A and J_A at the geometry's current state.

    A contact without an anchor gives one row phi_i - offset (holding the contact at a tiny
    gap keeps its witness points apart and so its normal defined). A sticking contact with
    an anchor gives three rows pinning its recorded points together instead: they imply
    phi_i, so adding the phi row too would break LICQ. Two pins between the same rigid
    bodies drop a repeated row and add one holding their turn about the line between
    them (`_rigid_pins`, `_roll_rows`).
    """
    pinned = {a.pair: a for a in anchors}
    k = sum(3 if i in pinned else 1 for i in active)
    h = np.empty(k)
    J = np.empty((k, len(cols)))
    r = 0
    parts: dict[int, _PinParts] = {}  # each pin's points and Jacobians, for _rigid_pins
    for i in active:
        a = pinned.get(i)
        if a is None:
            J[r] = geo.gradient(i)[cols]  # first: beyond the cut-off it refreshes phi_i
            h[r] = geo.phi[i] - offset
            r += 1
        else:
            parts[i] = w1, w2, J1, J2 = _pin_parts(geo, a, cols)
            h[r : r + 3], J[r : r + 3] = w1 - w2, J1 - J2
            r += 3
    if len(parts) > 1:
        h, J, partners = _rigid_pins(geo, active, parts, h, J)
        if partners:
            h, J = _roll_rows(geo, parts, partners, cols, h, J)
    if pinned:
        # a pin row that no free coordinate can change (the normal to a planar task's
        # plane) is constant: dropping it keeps J_A full rank
        keep = (np.abs(J).max(axis=1) > 1e-12) | (np.abs(h) > 1e-9)
        if not keep.all():
            h, J = h[keep], J[keep]
    return Rows(h, J)


_PinParts = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _pin_parts(geo: Geometry, anchor: Anchor, cols: np.ndarray) -> _PinParts:
    """A sticking anchor's recorded points in the world, body1's and body2's, and their
    point Jacobians over `cols` (3, len(cols)) each."""
    b1, b2 = int(geo.body1[anchor.pair]), int(geo.body2[anchor.pair])
    w1 = geo.to_world(b1, anchor.local1)
    w2 = geo.to_world(b2, anchor.local2)
    return w1, w2, geo.point_jacobian(b1, w1)[:, cols], geo.point_jacobian(b2, w2)[:, cols]


def _rigid_pins(
    geo: Geometry,
    active: tuple[int, ...],
    parts: dict[int, _PinParts],
    h: np.ndarray,
    J: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int]]]:
    """The rows with each pin's rows along the lines to earlier pins dropped where no
    column changes the length of that line on either body: two pins between the same two
    rigid bodies (an open gripper's fingertips on one face) fix that length already, so
    its row repeats the others and would break LICQ. Also returns the pairs of pins whose
    line was dropped (earlier pin first)."""
    starts: dict[int, int] = {}
    r = 0
    for i in active:
        starts[i] = r
        r += 3 if i in parts else 1
    keep_h: list[np.ndarray] = []
    keep_J: list[np.ndarray] = []
    # (pin, object body, robot point, object point, their Jacobians) of the pins so far
    seen: list[tuple[int, int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    partners: list[tuple[int, int]] = []
    for i in active:
        r = starts[i]
        if i not in parts:
            keep_h.append(h[r : r + 1])
            keep_J.append(J[r : r + 1])
            continue
        w1, w2, J1, J2 = parts[i]
        b2 = int(geo.body2[i])
        lines = []
        for k, body, v1, v2, K1, K2 in seen:
            d1, d2 = w1 - v1, w2 - v2
            l1, l2 = float(np.sqrt(d1 @ d1)), float(np.sqrt(d2 @ d2))
            if body != b2 or min(l1, l2) < 1e-6:
                continue
            # each side's line keeps its length: the robot's points and the object's
            scale = 1e-9 * max(1.0, float(np.abs(J1).max()), float(np.abs(J2).max()))
            if (
                np.abs((d1 / l1) @ (J1 - K1)).max() < scale
                and np.abs((d2 / l2) @ (J2 - K2)).max() < scale
            ):
                lines.append(d2 / l2)
                partners.append((k, i))
        seen.append((i, b2, w1, w2, J1, J2))
        E = np.eye(3)
        if lines:
            u, sv, _ = np.linalg.svd(np.array(lines).T)
            E = u[:, int(np.sum(sv > 1e-6)) :].T  # the directions no earlier pin fixes
        keep_h.append(E @ h[r : r + 3])
        keep_J.append(E @ J[r : r + 3])
    return np.concatenate(keep_h), np.vstack(keep_J), partners


def _roll_rows(
    geo: Geometry,
    parts: dict[int, _PinParts],
    partners: list[tuple[int, int]],
    cols: np.ndarray,
    h: np.ndarray,
    J: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The rows with one more for each rigid group of exactly two pins: their points fix
    every relative motion of the two bodies but the turn about the line through them,
    where a flat pad rolls on the face and one fingertip sinks as the other lifts, so
    that turn is held (its residual 0: the row keeps the relative orientation each
    projection step starts from). A row no column moves (a planar task's turn about a
    level line) is left out; a group of three pins or more is fixed already."""
    degree: dict[int, int] = {}
    for a, b in partners:
        degree[a] = degree.get(a, 0) + 1
        degree[b] = degree.get(b, 0) + 1
    rows: list[np.ndarray] = []
    for a, b in partners:
        if degree[a] != 1 or degree[b] != 1:
            continue
        line = parts[a][0] - parts[b][0]
        u = line / float(np.sqrt(line @ line))
        w = geo.rotation_jacobian(int(geo.body1[a])) - geo.rotation_jacobian(int(geo.body2[a]))
        row = u @ w[:, cols]
        if np.abs(row).max() > 1e-12:
            rows.append(row)
    if not rows:
        return h, J
    return np.concatenate([h, np.zeros(len(rows))]), np.vstack([J, *rows])


def pin_rows(geo: Geometry, anchor: Anchor, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A sticking anchor's three rows at the geometry's current state: its recorded
    points' separation in the world, body1's minus body2's (3,), and its Jacobian over
    `cols` (3, len(cols))."""
    w1, w2, J1, J2 = _pin_parts(geo, anchor, cols)
    return w1 - w2, J1 - J2


def anchor_gap(geo: Geometry, anchor: Anchor) -> float:
    """How far apart a sticking anchor's recorded points are at the geometry's current
    state [m]."""
    b1, b2 = int(geo.body1[anchor.pair]), int(geo.body2[anchor.pair])
    h = geo.to_world(b1, anchor.local1) - geo.to_world(b2, anchor.local2)
    return float(np.sqrt(h @ h))


def licq_rank(J: np.ndarray, *, rtol: float = 1e-8) -> int:
    """Numerical rank of J (SVD with a relative tolerance)."""
    if J.size == 0:
        return 0
    if J.shape[0] == 1:  # one row: full rank unless it vanishes (no SVD needed)
        return int(float(np.max(np.abs(J))) > rtol)
    s = np.linalg.svd(J, compute_uv=False)
    return int(np.sum(s > rtol * max(1.0, s[0])))


def tangent_projector(J: np.ndarray, winv: np.ndarray) -> np.ndarray | None:
    """The W-orthogonal projector onto ker J, (c, c), or None when J is rank deficient.

    P = I - W^-1 J^T (J W^-1 J^T)^-1 J. With a heavy weight on the object's coordinates
    the correction that keeps a contact falls on the robot, which is what a passive
    object wants.
    """
    c = J.shape[1]
    if J.shape[0] == 0:
        return np.eye(c)
    if J.shape[0] > c or licq_rank(J * np.sqrt(winv)) < J.shape[0]:
        return None
    JW = J * winv  # (k, c) = J W^-1
    G = JW @ J.T  # (k, k)
    try:
        X = np.linalg.solve(G, J)  # (k, c) = G^-1 J
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(X)):
        return None
    return np.eye(c) - JW.T @ X
