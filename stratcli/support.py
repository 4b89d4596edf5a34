"""How a planar object rests on its table: the points of its underside that bear it.

The planner's limit surface (`mechanics: quasistatic`) and the replay's support (`strat
simulate`) are built from the same points, so the two model one pressure distribution.
"""

from __future__ import annotations

import mujoco
import numpy as np

from stratcli.mechanics import LimitSurface

__all__ = ["GRID", "INSET", "limit_surface", "lowest_point", "underside_points"]

GRID = 4  # points along each side of a box's underside
INSET = 0.001  # how far inside a box's edges the outer points lie [m] (the replay's foot radius)

_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)


def lowest_point(model: mujoco.MjModel, data: mujoco.MjData, geoms: list[int]) -> float:
    """The lowest world z of `geoms` at the placed state (boxes exactly, else by sphere) [m]."""
    low = np.inf
    for g in geoms:
        R = data.geom_xmat[g].reshape(3, 3)
        if int(model.geom_type[g]) == _BOX:
            extent = float(np.abs(R[2]) @ model.geom_size[g])
        else:
            extent = float(model.geom_rbound[g])
        low = min(low, float(data.geom_xpos[g, 2]) - extent)
    return float(low)


def underside_points(
    model: mujoco.MjModel, data: mujoco.MjData, geoms: list[int], low: float
) -> np.ndarray:
    """(k, 3) world points at height `low` that bear the object: a GRID x GRID grid, INSET
    inside the edges, under each upright box whose bottom reaches `low`; for a geom of
    another kind reaching it, the point below its centre. Boxes above `low` bear nothing.
    """
    points: list[np.ndarray] = []
    for g in geoms:
        Rg = data.geom_xmat[g].reshape(3, 3)
        c = data.geom_xpos[g]
        if int(model.geom_type[g]) == _BOX and abs(Rg[2, 2]) > 0.999:
            hx, hy, hz = model.geom_size[g]
            if c[2] - hz > low + 1e-6:
                continue
            us = np.linspace(-1.0, 1.0, GRID) * (hx - INSET)
            vs = np.linspace(-1.0, 1.0, GRID) * (hy - INSET)
            for u in us:
                for v in vs:
                    p = c + Rg @ np.array([u, v, 0.0])
                    points.append(np.array([p[0], p[1], low]))
        elif float(c[2]) - float(model.geom_rbound[g]) <= low + 1e-6:
            points.append(np.array([c[0], c[1], low]))
    return np.array(points).reshape(-1, 3)


def limit_surface(
    model: mujoco.MjModel, data: mujoco.MjData, body: int, geoms: list[int]
) -> LimitSurface:
    """The limit surface of the object `body` (its `geoms`) at the placed state: equal
    pressure on `underside_points` at its lowest point, in the body's frame."""
    R, x = data.xmat[body].reshape(3, 3), data.xpos[body]
    under = underside_points(model, data, geoms, lowest_point(model, data, geoms))
    return LimitSurface.of_support(np.array([(R.T @ (p - x))[:2] for p in under]))
