"""The metric of the configuration space: differences, norms, distances between object
poses, and uniform sampling within the joint limits.

A rotation of the object counts by how far it moves the object's far points (its
`object_scale`), so that robot and object coordinates, and object poses, compare in
metres.
"""

from __future__ import annotations

import math

import numpy as np

from stratcli.distance import Geometry
from stratcli.topology import Topology

__all__ = ["Metric", "norm3", "wnorm", "quat_log_batch"]


def norm3(v: np.ndarray) -> float:
    """Euclidean norm of a small vector (np.linalg.norm's wrapper costs more than this)."""
    return math.sqrt(float(v @ v))


def wnorm(v: np.ndarray, w: np.ndarray) -> float:
    """Weighted Euclidean norm sqrt(sum w v^2) of a small vector, by a dot product."""
    return math.sqrt(float(v @ (w * v)))


class Metric:
    """Tangent differences, weighted norms and sampling of one scene's coordinates.

    Args:
        topo: the scene's topology.
        geo: the space's geometry (it integrates and differentiates positions).
        object_weight: the weight of the object's coordinates, per square metre of
            `object_scale`.
    """

    def __init__(self, topo: Topology, geo: Geometry, object_weight: float):
        self.topo = topo
        self.geo = geo
        self.nv = topo.nv
        self.all_cols = topo.all_cols
        self.object_cols = topo.object_cols
        self.object_scale = topo.object_scale
        w = np.ones(topo.nv)
        w[topo.object_cols] = object_weight * topo.object_scale**2
        self.weights = w
        self.lower, self.upper = topo.lower, topo.upper
        # the qpos entries `random_config` draws, which of them have limits, its balls
        q_of_dof = topo.q_of_dof
        self._q_of_dof = q_of_dof
        qd = q_of_dof[topo.all_cols]
        self._draw_q = qd[qd >= 0]
        self._draw_lo_ok = np.isfinite(self.lower[self._draw_q])
        self._draw_hi_ok = np.isfinite(self.upper[self._draw_q])
        planned = set(topo.all_cols.tolist())
        self._ball = topo.ball
        self._draw_balls = [int(qb) for qb, db in topo.ball if int(db) in planned]
        # where each object column's value comes from, for `object_distances`
        at = {int(c): k for k, c in enumerate(topo.object_cols)}
        hs = [(k, int(q_of_dof[c])) for c, k in at.items() if q_of_dof[c] >= 0]
        self._object_hs_at = np.array([k for k, _ in hs], dtype=np.intp)
        self._object_hs_q = np.array([a for _, a in hs], dtype=np.intp)
        self._object_balls = [(int(qb), at[int(db)]) for qb, db in topo.ball if int(db) in at]
        self._object_hs_pairs = sorted(hs)
        self._object_scale_list = [float(v) for v in topo.object_scale]
        self._object_q = topo.object_q

    # ------------------------------------------------------------- tangents
    def difference(self, q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
        """Tangent vector (nv,) taking q1 to q2."""
        return self.geo.difference(q1, q2)

    def differences(self, Q: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Tangent vectors (N, nv) taking each row of Q (N, nq) to q, vectorised."""
        N = Q.shape[0]
        D = np.zeros((N, self.nv))
        hs = self._q_of_dof >= 0
        D[:, hs] = q[self._q_of_dof[hs]] - Q[:, self._q_of_dof[hs]]
        for qa, da in self._ball:
            D[:, da : da + 3] = quat_log_batch(Q[:, qa : qa + 4], q[qa : qa + 4])
        return D

    def norm(self, dq: np.ndarray) -> float:
        """Weighted length of a tangent vector over the planned coordinates."""
        c = self.all_cols
        return wnorm(dq[c], self.weights[c])

    def length(self, dq: np.ndarray) -> float:
        """Ambient (unweighted) length of a tangent vector over the planned coordinates."""
        c = self.all_cols
        return float(np.sqrt(np.sum(dq[c] ** 2)))

    # ---------------------------------------------------------- object poses
    def object_distance(self, qa: np.ndarray, qb: np.ndarray) -> float:
        """The distance [m] from qa's object pose to qb's: `object_distances` of one row,
        the same value, in plain floats where the object has no ball joint."""
        if self._object_balls:
            return float(self.object_distances(qa[None, :], qb)[0])
        total = 0.0
        for k, a in self._object_hs_pairs:
            d = (float(qb[a]) - float(qa[a])) * self._object_scale_list[k]
            total += d * d
        return math.sqrt(total)

    def object_distances(self, Q: np.ndarray, q: np.ndarray) -> np.ndarray:
        """(N,) distances [m] from each row's object pose to q's, in object_scale units."""
        # the object's columns only, as `differences` computes them (the same values)
        D = np.empty((Q.shape[0], len(self.object_cols)))
        qa = self._object_hs_q
        D[:, self._object_hs_at] = q[qa] - Q[:, qa]
        for qb, at in self._object_balls:
            D[:, at : at + 3] = quat_log_batch(Q[:, qb : qb + 4], q[qb : qb + 4])
        D *= self.object_scale
        return np.sqrt(np.sum(D * D, axis=1))

    def object_step(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """q moved by the object part of the tangent vector dq (robot held)."""
        d = np.zeros(self.nv)
        d[self.object_cols] = dq[self.object_cols]
        return self.geo.integrate(q, d)

    def with_object_of(self, q: np.ndarray, source: np.ndarray) -> np.ndarray:
        """q with the passive (object) coordinates copied from source."""
        out = q.copy()
        out[self._object_q] = source[self._object_q]
        return out

    def object_key(self, q: np.ndarray) -> bytes:
        """The object's pose at q as bytes (rounded to 1e-9): equal keys, the same pose."""
        return np.round(q[self._object_q], 9).tobytes()

    def blend(self, q: np.ndarray, source: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """q with the coordinates of the columns `cols` (hinges and slides) from source."""
        out = q.copy()
        qa = self._q_of_dof[cols]
        qa = qa[qa >= 0]
        out[qa] = source[qa]
        return out

    # ------------------------------------------------------------- sampling
    def random_config(self, rng: np.random.Generator, base: np.ndarray) -> np.ndarray:
        """base with every planned coordinate drawn uniformly within its limits.

        Unlimited slide/hinge coordinates are drawn within +-pi of base; ball joints
        uniformly over rotations.
        """
        q = base.copy()
        # one draw per coordinate, in column order, as a single call (the same stream
        # as one call per coordinate)
        qa, lo_ok, hi_ok = self._draw_q, self._draw_lo_ok, self._draw_hi_ok
        lo, hi = self.lower[qa], self.upper[qa]
        b = base[qa]
        lo = np.where(lo_ok, lo, b - math.pi)
        hi = np.where(hi_ok, hi, b + math.pi)
        # `uniform` computes lo + (hi - lo) * its double; drawing the doubles directly
        # gives the same bits far cheaper (its array-bounds path is slow;
        # docs/experiments/2026-12-21-cheaper-steps.md)
        q[qa] = lo + (hi - lo) * rng.random(len(qa))
        for qa_ball in self._draw_balls:
            u = rng.normal(size=4)
            q[qa_ball : qa_ball + 4] = u / np.linalg.norm(u)
        return q

    def random_object_pose(self, rng: np.random.Generator, base: np.ndarray) -> np.ndarray:
        """base with only its object coordinates drawn uniformly within their limits."""
        return self.with_object_of(base, self.random_config(rng, base))


def quat_log_batch(Q: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotation vectors (N, 3) of conj(Q_k) * q in Q_k's local frame (MuJoCo's convention)."""
    w1, v1 = Q[:, 0], Q[:, 1:]
    w2, v2 = q[0], q[1:]
    # r = conj(Q) * q
    rw = w1 * w2 + v1 @ v2
    rv = w1[:, None] * v2 - w2 * v1 - np.cross(v1, v2)
    sign = np.where(rw < 0, -1.0, 1.0)
    rw, rv = rw * sign, rv * sign[:, None]
    s = np.linalg.norm(rv, axis=1)
    ang = 2.0 * np.arctan2(s, rw)
    scale = np.where(s > 1e-12, ang / np.maximum(s, 1e-12), 2.0)
    return rv * scale[:, None]
