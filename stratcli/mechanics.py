"""Quasi-static planar pushing: the object motions a set of point contacts can produce.

The paper's contact cone is kinematic: one point contact may move a planar object along
any twist whose contact-point velocity lies in the cone. Under quasi-static sliding on a
support with Coulomb friction, the twist is fixed by the contact wrench instead (Mason
1986; Lynch and Mason 1996): with an ellipsoidal limit surface w^T H w = 1 (Howe and
Cutkosky 1996) a wrench w gives the twist xi ∝ H w, so a point contact with friction mu
can produce exactly the twists of the cone spanned by H w+ and H w-, its friction cone's
two edges (its *motion cone*); several contacts, the cone of all their edges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import nnls

__all__ = ["LimitSurface", "motion_cone", "admits", "nearest_admitted"]


@dataclass(frozen=True)
class LimitSurface:
    """An ellipsoidal limit surface about the object's centre of friction.

    Attributes:
        centre: The centre of friction in the object's frame (x, y) [m].
        radius: The characteristic radius c = m_max / f_max [m]: for a uniform pressure,
            the mean distance of the support from the centre.
    """

    centre: tuple[float, float]
    radius: float

    @classmethod
    def of_support(cls, points: np.ndarray) -> LimitSurface:
        """The limit surface of equally loaded support points (k, 2) in the object's frame."""
        pts = np.asarray(points, dtype=float)
        centre = pts.mean(axis=0)
        radius = float(np.mean(np.linalg.norm(pts - centre, axis=1)))
        return cls((float(centre[0]), float(centre[1])), max(radius, 1e-6))


def motion_cone(
    points: np.ndarray,
    normals: np.ndarray,
    mu: float,
    ls: LimitSurface,
    origin: np.ndarray,
    yaw: float,
) -> np.ndarray:
    """Generators (2k, 3) of the twists k point contacts can produce, as (vx, vy, omega)
    of the object frame's origin in the world.

    Args:
        points: (k, 2) contact points in the world plane [m].
        normals: (k, 2) unit inward normals (robot into object) in the world plane.
        mu: Coulomb friction at the contacts.
        ls: The object's limit surface.
        origin: (2,) the object frame's origin in the world [m].
        yaw: The object's heading [rad].
    """
    c, s = math.cos(yaw), math.sin(yaw)
    centre = np.asarray(origin, dtype=float) + np.array(
        [c * ls.centre[0] - s * ls.centre[1], s * ls.centre[0] + c * ls.centre[1]]
    )
    gens = []
    for p, n in zip(np.asarray(points, float), np.asarray(normals, float), strict=True):
        t = np.array([-n[1], n[0]])
        r = p - centre
        for sign in (1.0, -1.0):
            f = n + sign * mu * t
            m = r[0] * f[1] - r[1] * f[0]
            # twist about the centre, xi = H w with H = diag(1, 1, 1 / c^2) up to scale
            v, w = f, m / ls.radius**2
            # ... moved to the object frame's origin: v_o = v_c + w z x (o - c)
            d = np.asarray(origin, dtype=float) - centre
            v_o = v + w * np.array([-d[1], d[0]])
            g = np.array([v_o[0], v_o[1], w])
            gens.append(g / np.linalg.norm(g))
    return np.array(gens).reshape(-1, 3)


def _scaled(twist: np.ndarray, radius: float) -> np.ndarray:
    """A twist with its turn rate in metres at the limit surface's radius, so that a turn
    and a translation weigh alike in a residual."""
    return np.array([twist[0], twist[1], twist[2] * radius])


def admits(gens: np.ndarray, twist: np.ndarray, radius: float, tol: float = 0.05) -> bool:
    """Whether the twist (vx, vy, omega) is a non-negative combination of the generators,
    to within `tol` of its size (with omega weighed at `radius`)."""
    x = _scaled(np.asarray(twist, float), radius)
    size = float(np.linalg.norm(x))
    if size < 1e-12:
        return True
    if not len(gens):
        return False
    G = np.array([_scaled(g, radius) for g in gens]).T  # (3, m)
    _coef, residual = nnls(G, x)
    return bool(residual <= tol * size)


def nearest_admitted(gens: np.ndarray, twist: np.ndarray, radius: float) -> np.ndarray | None:
    """The admitted twist nearest `twist` (least squares over non-negative combinations of
    the generators, omega weighed at `radius`); None when the cone has none near it."""
    if not len(gens):
        return None
    x = _scaled(np.asarray(twist, float), radius)
    G = np.array([_scaled(g, radius) for g in gens]).T
    coef, _res = nnls(G, x)
    out = G @ coef
    if float(np.linalg.norm(out)) < 1e-12 or float(out @ x) <= 0.0:
        return None
    return np.array([out[0], out[1], out[2] / radius])
