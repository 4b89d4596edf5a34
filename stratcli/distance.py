"""Signed distances phi_i(q) of body pairs and their gradients, from MuJoCo.

With `kinematics` (a model's frames at one configuration, for what the space precomputes
from the model) it is the planner's way into MuJoCo. One `Geometry` owns one `MjData`;
`set_qpos` does the two calls distances and Jacobians need (`mj_kinematics` places the
geoms for `mj_geomDistance`, `mj_comPos` fills `cdof` for `mj_jac`), and nothing else of
`mj_forward`.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from stratcli.scene import PairSpec

__all__ = [
    "Geometry",
    "kinematics",
    "witness_among",
    "JOINT_HINGE",
    "JOINT_SLIDE",
    "JOINT_BALL",
    "GEOM_BOX",
]

_PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)
_HFIELD = int(mujoco.mjtGeom.mjGEOM_HFIELD)
_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
GEOM_BOX = _BOX
JOINT_HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)
JOINT_SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)
JOINT_BALL = int(mujoco.mjtJoint.mjJNT_BALL)
_LINEAR_JOINTS = (JOINT_HINGE, JOINT_SLIDE)


def kinematics(
    model: mujoco.MjModel, qpos: np.ndarray, data: mujoco.MjData | None = None
) -> mujoco.MjData:
    """The model's frames at `qpos` (`mj_kinematics` on `data`, or on a data of its own)."""
    d = mujoco.MjData(model) if data is None else data
    d.qpos[:] = qpos
    mujoco.mj_kinematics(model, d)
    return d


def touch_normal(
    model: mujoco.MjModel, data: mujoco.MjData, g1: int, g2: int, h: float = 1e-6
) -> np.ndarray:
    """Normal at an exact touch of geoms g1 and g2: minus the gradient of their distance
    with respect to translating g1, by central differences (`data`'s geom poses restored)."""
    m, d = model, data
    saved = d.geom_xpos[g1].copy()
    grad = np.zeros(3)
    for ax in range(3):
        for sgn in (1.0, -1.0):
            d.geom_xpos[g1] = saved
            d.geom_xpos[g1, ax] += sgn * h
            grad[ax] += sgn * mujoco.mj_geomDistance(m, d, g1, g2, np.inf, None)
    d.geom_xpos[g1] = saved
    nrm = float(np.linalg.norm(grad))
    return -grad / nrm if nrm > 0 else np.array([0.0, 0.0, 1.0])


_MEMO_BYTES = 64 * 2**20  # the memory a `Geometry`'s memo of past evaluations may take [bytes]


class _Memo:
    """`Geometry`'s results of configurations it evaluated before, by qpos bytes, the
    latest used last and the least recently used dropped beyond `_MEMO_BYTES`: phi_gp,
    phi, the queried geom pairs and their witness points, all that an evaluation leaves
    that anything reads (the witness points of pairs not queried are never read), so a
    hit restores exactly what a fresh evaluation would."""

    def __init__(self, entry_bytes: int):
        self.size = max(16, _MEMO_BYTES // entry_bytes)
        self.entries: OrderedDict[bytes, tuple[np.ndarray, ...]] = OrderedDict()

    def keep(
        self, key: bytes, phi_gp: np.ndarray, phi: np.ndarray, near: np.ndarray, fromto: np.ndarray
    ) -> None:
        """Copies of an evaluation's results at `key` (`near`: the geom pairs queried)."""
        self.entries[key] = (phi_gp.copy(), phi.copy(), near, fromto.take(near, axis=0))
        if len(self.entries) > self.size:
            self.entries.popitem(last=False)

    def restore(
        self,
        key: bytes,
        phi_gp: np.ndarray,
        phi: np.ndarray,
        queried: np.ndarray,
        fromto: np.ndarray,
    ) -> bool:
        """Write the results kept at `key` into the arrays given; False if none are kept."""
        hit = self.entries.get(key)
        if hit is None:
            return False
        self.entries.move_to_end(key)
        phi_gp[:], phi[:] = hit[0], hit[1]
        queried[:] = False
        queried[hit[2]] = True
        fromto[hit[2]] = hit[3]
        return True


def _side_spheres(
    m: mujoco.MjModel, pairs: Sequence[PairSpec]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One sphere per side of each pair, around its geoms in their body's frame: each
    sphere's body, centre and radius, and each pair's two spheres.

    A body pair whose spheres are farther apart than its cut-off is not looked at geom
    pair by geom pair (the cube's hand: 1692 geom pairs in 123 body pairs, most of
    them centimetres apart). A side whose geoms lie on several bodies, or include a
    plane or a height field, has no sphere (an infinite radius: never culled).
    """
    index: dict[tuple[int, ...], int] = {}
    body: list[int] = []
    center: list[np.ndarray] = []
    radius: list[float] = []
    side = np.zeros((len(pairs), 2), dtype=np.intp)
    for i, pair in enumerate(pairs):
        for j, ids in enumerate((pair.geom_ids1, pair.geom_ids2)):
            key = tuple(ids)
            if key not in index:
                index[key] = len(body)
                g = list(ids)
                owners = {int(b) for b in m.geom_bodyid[g]}
                types = m.geom_type[g]
                rb = m.geom_rbound[g]
                bounded = (
                    len(owners) == 1
                    and bool(np.all(rb > 0))
                    and not np.any((types == _PLANE) | (types == _HFIELD))
                )
                pos = m.geom_pos[g] if g else np.zeros((1, 3))
                c = pos.mean(axis=0)
                body.append(owners.pop() if bounded else 0)
                center.append(c)
                radius.append(
                    float(np.max(np.linalg.norm(pos - c, axis=1) + rb)) if bounded else np.inf
                )
            side[i, j] = index[key]
    return (
        np.array(body, dtype=np.intp),
        np.array(center).reshape(-1, 3),
        np.array(radius),
        side[:, 0].copy(),
        side[:, 1].copy(),
    )


class Geometry:
    """Signed distances, witness points and gradients for a fixed list of body pairs.

    A pair's phi is the minimum over its geom pairs of `mj_geomDistance`. Geom pairs whose
    bounding spheres are farther apart than their pair's cut-off (or, for a box, whose
    other geom's bounding sphere is that far from the box) are never queried: their phi is
    that lower bound, which is all a gap check needs.

    Args:
        model: the compiled model.
        pairs: the task's body pairs; their geom ids are flattened once here.
        cutoff: distance beyond which pairs are not queried [m].
        apart_cutoff: a smaller cut-off for the pairs that must stay apart (never
            contacts), whose gap matters only near zero; None: `cutoff` for every pair.
        jacobians: whether `set_qpos` also fills what Jacobians need (`mj_comPos`); a
            geometry asked for distances only (the object's path alone) skips it.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        pairs: Sequence[PairSpec],
        *,
        cutoff: float,
        apart_cutoff: float | None = None,
        jacobians: bool = True,
    ):
        self.model = model
        self._jacobians = bool(jacobians)
        self.data = mujoco.MjData(model)
        self.cutoff = float(cutoff)
        self.npairs = len(pairs)
        far = self.cutoff if apart_cutoff is None else min(self.cutoff, float(apart_cutoff))
        self.pair_cutoff = np.array([self.cutoff if p.contact else far for p in pairs])
        g1: list[int] = []
        g2: list[int] = []
        starts: list[int] = []
        for pair in pairs:
            starts.append(len(g1))
            for a in pair.geom_ids1:
                for b in pair.geom_ids2:
                    g1.append(a)
                    g2.append(b)
        self.g1 = np.array(g1, dtype=np.intp)
        self.g2 = np.array(g2, dtype=np.intp)
        self.starts = np.array(starts, dtype=np.intp)
        self.ends = np.append(self.starts[1:], len(g1)).astype(np.intp)
        self._sizes = self.ends - self.starts  # geom pairs per body pair
        self._gp_pair = np.repeat(np.arange(self.npairs), self._sizes)  # body pair of each
        self._starts_list = self.starts.tolist()
        self._ends_list = self.ends.tolist()
        self.cut_gp = np.repeat(self.pair_cutoff, self._sizes)  # (ngp,)
        self._cut_list = self.cut_gp.tolist()
        self._g1_list = g1
        self._g2_list = g2
        self.body1 = np.array([p.body1_id for p in pairs], dtype=np.intp)
        self.body2 = np.array([p.body2_id for p in pairs], dtype=np.intp)
        rb = model.geom_rbound
        self.rsum = rb[self.g1] + rb[self.g2]
        gt = model.geom_type
        # planes and height fields have no bounding sphere: always query them
        self.unbounded = (
            (gt[self.g1] == _PLANE)
            | (gt[self.g2] == _PLANE)
            | (gt[self.g1] == _HFIELD)
            | (gt[self.g2] == _HFIELD)
            | (rb[self.g1] <= 0)
            | (rb[self.g2] <= 0)
        )
        # a box's lower bound is the distance from the other geom's bounding sphere to the
        # box itself, far tighter than two spheres for a table or a long obstacle
        isbox = gt == _BOX
        self._isbox = isbox[self.g1] | isbox[self.g2]  # geom pairs with a box
        self._box_of = np.where(isbox[self.g2], self.g2, self.g1)  # geom 2 if both are
        self._other_of = np.where(isbox[self.g2], self.g1, self.g2)
        # bounding body pairs first pays where a body pair has many geom pairs (a hand
        # of boxes: 14 on average); with a few, it costs more numpy calls than it saves
        self._cull = len(g1) >= 4 * max(self.npairs, 1)
        (self._s_body, self._s_center, self._s_radius, self._side1, self._side2) = _side_spheres(
            model, pairs
        )
        self._s_rsum = self._s_radius[self._side1] + self._s_radius[self._side2]
        # per geom pair with a box: that box's half sizes, the other geom's radius
        self._gp_box_size = model.geom_size[self._box_of]
        self._gp_other_rb = rb[self._other_of]
        self._any_box = bool(np.any(self._isbox))
        # phi_gp (ngp,) per geom pair, fromto (ngp, 6) its witness points (valid where
        # queried) with a view per row made once, phi (npairs,) per body pair, queried
        (self.phi_gp, self.fromto, self._fromto_rows, self.phi, self.queried) = self._results()
        # the same arrays for the configuration placed before the last one: a step's
        # midpoint is evaluated between two evaluations of its end, and going back to it
        # swaps them back in (docs/experiments/2026-12-15-distance-queries.md)
        self._prev = self._results()
        self._prev_key: bytes | None = None
        self._prev_valid = False
        nv = model.nv
        self._jac1 = np.zeros((3, nv))
        self._jac2 = np.zeros((3, nv))
        self._sweep_data: mujoco.MjData | None = None  # `geom_gaps_at`'s own, made at first use
        # every joint a hinge or a slide: a configuration moved by t dq is q + t dq
        self._linear = bool(np.all(np.isin(model.jnt_type, _LINEAR_JOINTS)))
        self.sweep_queries = 0  # configurations `geom_gaps_at` placed, for profiling
        self.queries = 0  # mj_geomDistance calls, for profiling
        # evaluations not answered from the cache: a search's work, which, unlike its
        # time, does not drift with the machine's speed
        self.evaluations = 0
        # the configuration placed last, and whether phi is that of it: moves evaluate
        # the same configuration several times (a step's end, its check, the next step)
        self._qpos: bytes | None = None  # its bytes: comparing them is cheaper than arrays
        self._phi_valid = False
        # results of configurations evaluated before: a search comes back to its nodes'
        # configurations again and again
        self._memo = _Memo(8 * (len(self._g1_list) + self.npairs) + 4096)

    def _results(
        self,
    ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray], np.ndarray, np.ndarray]:
        """Fresh arrays for one configuration's results: phi_gp, fromto, fromto's rows,
        phi and queried."""
        ngp = len(self._g1_list)
        fromto = np.zeros((ngp, 6))
        return (
            np.full(ngp, np.inf),
            fromto,
            list(fromto),
            np.full(self.npairs, np.inf),
            np.zeros(ngp, dtype=bool),
        )

    # ------------------------------------------------------------------ state
    def set_qpos(self, qpos: np.ndarray) -> None:
        """Place every body at `qpos` (nq,): kinematics and cdof, nothing more. Placing
        the configuration already placed costs nothing, so positions must be written
        through this method only (`evaluate` trusts it to know the current state)."""
        key = np.asarray(qpos, dtype=np.float64).tobytes()
        if key == self._qpos:
            return
        # the current results become the previous ones, and the previous ones current:
        # kept where qpos is the configuration placed before, else overwritten later
        here = (self.phi_gp, self.fromto, self._fromto_rows, self.phi, self.queried)
        (self.phi_gp, self.fromto, self._fromto_rows, self.phi, self.queried) = self._prev
        self._prev = here
        back = key == self._prev_key
        self._prev_key, self._qpos = self._qpos, key
        self._phi_valid, self._prev_valid = back and self._prev_valid, self._phi_valid
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        if self._jacobians:
            mujoco.mj_comPos(self.model, self.data)

    def evaluate(self) -> np.ndarray:
        """Signed distance of every pair at the current state [m], (npairs,).

        Returns a view that the next call overwrites. A second call at the same
        configuration returns the same values without querying again, and a
        configuration evaluated before is answered from the memo (`_Memo`).
        """
        if self._phi_valid:
            return self.phi
        key = self._qpos  # None before anything was placed: nothing to look up or keep
        if key is not None and self._memo.restore(
            key, self.phi_gp, self.phi, self.queried, self.fromto
        ):
            self._phi_valid = True
            return self.phi
        self.evaluations += 1
        m, d = self.model, self.data
        phi_gp = self.phi_gp
        xpos = d.geom_xpos
        if not self._cull:
            near = self._bound_all(phi_gp, xpos, d.geom_xmat)
        else:
            near = self._bound_culled(phi_gp, xpos)
        self.queried[:] = False
        self.queried[near] = True
        cut, g1, g2, rows = self._cut_list, self._g1_list, self._g2_list, self._fromto_rows
        idx = near.tolist()
        self.queries += len(idx)
        dist = mujoco.mj_geomDistance
        phi_gp[idx] = [dist(m, d, g1[k], g2[k], cut[k], rows[k]) for k in idx]
        if len(phi_gp):
            self.phi[:] = np.minimum.reduceat(phi_gp, self.starts)
        self._phi_valid = True
        if key is not None:
            self._memo.keep(key, phi_gp, self.phi, near, self.fromto)
        return self.phi

    def _bound_all(self, phi_gp: np.ndarray, xpos: np.ndarray, xmat: np.ndarray) -> np.ndarray:
        """Lower bounds of every geom pair into `phi_gp` (few geom pairs: no culling by
        body); the geom pairs to query. Whole-array operations only: with about a hundred
        geom pairs the count of numpy calls, not their size, is the cost."""
        # `take`, not fancy indexing: several times faster at this size
        diff = xpos.take(self.g1, axis=0)
        diff -= xpos.take(self.g2, axis=0)
        lb = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        lb -= self.rsum
        if self._any_box:
            # where the spheres come within the cut-off and one geom is a box, the
            # distance from the other's sphere to the box is the tighter bound
            Rb = xmat.take(self._box_of, axis=0).reshape(-1, 3, 3)
            rel = xpos.take(self._other_of, axis=0)
            rel -= xpos.take(self._box_of, axis=0)
            out = np.einsum("kji,kj->ki", Rb, rel)
            np.abs(out, out=out)
            out -= self._gp_box_size
            np.maximum(out, 0.0, out=out)
            box = np.sqrt(np.einsum("ij,ij->i", out, out))
            box -= self._gp_other_rb
            np.maximum(lb, box, out=lb, where=self._isbox & (lb < self.cut_gp))
        phi_gp[:] = lb
        return ((lb < self.cut_gp) | self.unbounded).nonzero()[0]

    def _bound_culled(self, phi_gp: np.ndarray, xpos: np.ndarray) -> np.ndarray:
        """Lower bounds into `phi_gp` with body pairs culled first by a sphere per side
        (many geom pairs per body pair); the geom pairs to query."""
        d = self.data
        # `take`, not fancy indexing, throughout: several times faster at these sizes
        # body pairs first: those whose spheres are beyond their cut-off are done
        R = d.xmat.take(self._s_body, axis=0).reshape(-1, 3, 3)
        centers = d.xpos.take(self._s_body, axis=0)
        centers += np.einsum("kij,kj->ki", R, self._s_center)
        dc = centers.take(self._side1, axis=0)
        dc -= centers.take(self._side2, axis=0)
        lb_pair = np.sqrt(np.einsum("ij,ij->i", dc, dc))
        lb_pair -= self._s_rsum
        phi_gp[:] = lb_pair.take(self._gp_pair)
        sub = (lb_pair < self.pair_cutoff).take(self._gp_pair).nonzero()[0]
        diff = xpos.take(self.g1.take(sub), axis=0)
        diff -= xpos.take(self.g2.take(sub), axis=0)
        lb = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        lb -= self.rsum.take(sub)
        np.maximum(lb, phi_gp.take(sub), out=lb)  # the sphere around a body may be the tighter
        phi_gp[sub] = lb
        # geom pairs whose spheres come within the cut-off; where one is a box, the
        # distance from the other's sphere to the box is the tighter bound
        cand = sub[(lb < self.cut_gp.take(sub)) | self.unbounded.take(sub)]
        ks = cand[self._isbox.take(cand)]
        if len(ks):
            b, o = self._box_of.take(ks), self._other_of.take(ks)
            Rb = d.geom_xmat.take(b, axis=0).reshape(-1, 3, 3)
            rel = xpos.take(o, axis=0)
            rel -= xpos.take(b, axis=0)
            out = np.einsum("kji,kj->ki", Rb, rel)
            np.abs(out, out=out)
            out -= self._gp_box_size.take(ks, axis=0)
            np.maximum(out, 0.0, out=out)
            bound = np.sqrt(np.einsum("ij,ij->i", out, out))
            bound -= self._gp_other_rb.take(ks)
            phi_gp[ks] = np.maximum(phi_gp.take(ks), bound)
        return cand[(phi_gp.take(cand) < self.cut_gp.take(cand)) | self.unbounded.take(cand)]

    def min_gap(self, qpos: np.ndarray) -> float:
        """Smallest signed distance over every geom pair at `qpos` [m], capped at the
        cut-off: one query per geom pair and no bounds, for a geometry of a few geom pairs
        (the object against the obstacles), where the bounds of `evaluate` cost more than
        they skip. Places `qpos` (`set_qpos`) but leaves `evaluate`'s results alone."""
        self.set_qpos(qpos)
        m, d, cut = self.model, self.data, self.cutoff
        dist = mujoco.mj_geomDistance
        pairs = zip(self._g1_list, self._g2_list, strict=True)
        return min((dist(m, d, a, b, cut, None) for a, b in pairs), default=cut)

    # ------------------------------------------------------------------ sweeps
    def geom_pair_of(self, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The geom pairs of `pairs` and, for each, its index into `pairs`."""
        sizes = self._sizes[pairs]
        owner = np.repeat(np.arange(len(pairs)), sizes)
        first = np.repeat(self.starts[pairs] - np.cumsum(sizes) + sizes, sizes)
        return first + np.arange(int(sizes.sum())), owner

    def geom_gaps_at(self, qpos: np.ndarray, gps: np.ndarray) -> np.ndarray:
        """The gaps of the geom pairs `gps` alone at `qpos` (capped at their cut-offs, so
        lower bounds beyond them) [m], on a data of their own: the main state, its results
        and its caches are left as they are, and `evaluations` does not count these."""
        return np.array(self.geom_gaps_list(qpos, gps.tolist()))

    def sweeper(self, q0: np.ndarray, dq: np.ndarray) -> Callable[[float, list[int]], list[float]]:
        """`geom_gaps_list` at q0 moved by t dq, as a function of t and the geom pairs:
        a sweep's many small queries along one step, each placing its configuration
        straight into the sweep's data (hinges and slides: q0 + t dq, the bits
        `integrate` gives; other joints through it)."""
        qpos, measure = _sweep_gaps(self)
        m, integrate = self.model, mujoco.mj_integratePos
        linear = self._linear

        def gaps(t: float, gps: list[int]) -> list[float]:
            if linear:
                np.add(q0, t * dq, out=qpos)
            else:
                qpos[:] = q0
                integrate(m, qpos, t * dq, 1.0)
            return measure(gps)

        return gaps

    def geom_gaps_list(self, qpos: np.ndarray, gps: list[int]) -> list[float]:
        """`geom_gaps_at` on a list of geom pairs, as a list (a sweep's few geom pairs
        cost less in plain floats than in arrays)."""
        placed, measure = _sweep_gaps(self)
        placed[:] = qpos
        return measure(gps)

    # --------------------------------------------------------------- geometry
    def argmin(self, i: int) -> int:
        """Index of the geom pair that realises pair i's distance."""
        s, e = self._starts_list[i], self._ends_list[i]
        if e - s == 1:
            return s
        seg = self.phi_gp[s:e].tolist()  # a few values: plain Python beats np.argmin
        return s + seg.index(min(seg))

    def witness(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Witness points p1 on body1, p2 on body2 and the normal n from body1 to body2.

        The normal is sign(phi) (p2 - p1) / |p2 - p1|: the difference flips in
        penetration and the sign puts it back. When the points coincide (an exact touch)
        it is the distance's gradient under translating geom 1 (`touch_normal`), a
        function of the configuration alone, as `strat check` defines it.
        """
        k = self.argmin(i)
        if not self.queried[k] or self.phi_gp[k] >= self.cut_gp[k]:
            # every geom pair of this body pair lies beyond the cut-off (their phi are
            # lower bounds) and none has witness points: query them all now
            m, d = self.model, self.data
            for j in range(int(self.starts[i]), int(self.ends[i])):
                self.phi_gp[j] = mujoco.mj_geomDistance(
                    m, d, self._g1_list[j], self._g2_list[j], np.inf, self._fromto_rows[j]
                )
                self.queried[j] = True
            k = self.argmin(i)
            self.phi[i] = self.phi_gp[k]
        p1 = self.fromto[k, :3]
        p2 = self.fromto[k, 3:]
        diff = p2 - p1
        nrm = math.sqrt(float(diff @ diff))
        if nrm > 1e-9:
            n = diff / nrm if self.phi_gp[k] >= 0 else -diff / nrm
        else:
            n = touch_normal(self.model, self.data, self._g1_list[k], self._g2_list[k])
        return p1.copy(), p2.copy(), n

    def point_jacobian(
        self, body: int, point: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray:
        """Translational Jacobian (3, nv) of the world point `point` fixed to `body`."""
        if out is None:
            out = np.zeros((3, self.model.nv))
        mujoco.mj_jac(self.model, self.data, out, None, point, body)
        return out

    def rotation_jacobian(self, body: int, out: np.ndarray | None = None) -> np.ndarray:
        """Rotational Jacobian (3, nv) of `body`: its angular velocity in the world."""
        if out is None:
            out = np.zeros((3, self.model.nv))
        mujoco.mj_jacBody(self.model, self.data, None, out, body)
        return out

    def gradient(self, i: int) -> np.ndarray:
        """Gradient of phi_i in tangent coordinates, (nv,): n^T (J(b2, p2) - J(b1, p1))."""
        p1, p2, n = self.witness(i)
        mujoco.mj_jac(self.model, self.data, self._jac1, None, p1, int(self.body1[i]))
        mujoco.mj_jac(self.model, self.data, self._jac2, None, p2, int(self.body2[i]))
        return n @ (self._jac2 - self._jac1)

    def body_frame(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation matrix (3, 3) of a body, copies."""
        return self.data.xpos[body].copy(), self.data.xmat[body].reshape(3, 3).copy()

    def to_world(self, body: int, local: np.ndarray) -> np.ndarray:
        """World position of a point given in a body's frame."""
        return self.data.xpos[body] + self.data.xmat[body].reshape(3, 3) @ local

    def to_local(self, body: int, world: np.ndarray) -> np.ndarray:
        """A world point expressed in a body's frame."""
        return self.data.xmat[body].reshape(3, 3).T @ (world - self.data.xpos[body])

    # ------------------------------------------------------------ coordinates
    def integrate(self, qpos: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """qpos moved by the tangent vector dq (nv,), as a new array."""
        out = qpos.copy()
        mujoco.mj_integratePos(self.model, out, dq, 1.0)
        return out

    def difference(self, q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
        """Tangent vector (nv,) that takes q1 to q2."""
        out = np.zeros(self.model.nv)
        mujoco.mj_differentiatePos(self.model, out, 1.0, q1, q2)
        return out


def witness_among(geo: Geometry, gps: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Witness points (p1, p2) of the nearest of the geom pairs `gps` at the state `geo`
    evaluated last: those it left beyond their cut-off queried anew, into a buffer of
    this call's own, so that nothing `evaluate` holds changes."""
    m, d = geo.model, geo.data
    best, row = math.inf, geo.fromto[gps[0]]
    for k in gps:
        if geo.queried[k] and geo.phi_gp[k] < geo.cut_gp[k]:
            dk, rk = float(geo.phi_gp[k]), geo.fromto[k]
        else:
            rk = np.zeros(6)
            dk = mujoco.mj_geomDistance(m, d, geo._g1_list[k], geo._g2_list[k], np.inf, rk)
        if dk < best:
            best, row = dk, rk
    return row[:3].copy(), row[3:].copy()


def _sweep_gaps(geo: Geometry) -> tuple[np.ndarray, Callable[[list[int]], list[float]]]:
    """A geometry's sweep data's qpos, and the gaps of geom pairs at whatever is placed in
    it (its geom poses are all mj_geomDistance needs; `Geometry.sweeper`)."""
    if geo._sweep_data is None:
        geo._sweep_data = mujoco.MjData(geo.model)
    m, d = geo.model, geo._sweep_data
    g1, g2, cut = geo._g1_list, geo._g2_list, geo._cut_list
    dist, kin = mujoco.mj_geomDistance, mujoco.mj_kinematics

    def measure(gps: list[int]) -> list[float]:
        kin(m, d)
        geo.sweep_queries += 1
        return [dist(m, d, g1[k], g2[k], cut[k], None) for k in gps]

    return d.qpos, measure
