"""The contact cone: a contact pushes and never pulls.

In a stratum where the object moves, the velocity of each held contact's point on the
object must lie within `cone_deg` of the 3-D inward normal (a support pair), or at least
not point out of the object (any other contact on it). Under `mechanics: quasistatic` the
object's motion must also be one its contacts can produce against its support (the
motion cone of `stratcli.mechanics`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from stratcli.distance import JOINT_HINGE, Geometry
from stratcli.errors import PlanningError
from stratcli.linalg import solve_psd
from stratcli.mechanics import LimitSurface, admits, motion_cone, nearest_admitted
from stratcli.metric import Metric, norm3, wnorm
from stratcli.projection import Projector
from stratcli.scene import Scene
from stratcli.support import limit_surface
from stratcli.topology import Topology

__all__ = ["ConeRow", "Cones", "Quasistatic"]

_PUSH_DIRS = 8  # fixed directions a push may turn toward (see `Cones.push_direction`)
_MECH_TOL = 0.05  # a twist within this of its size of the motion cone is admitted
_MECH_INSET = 0.25  # a push steers into the cone with its edges moved this far to their mean


class ConeRow(NamedTuple):
    """One held contact on the object, at the geometry's current state."""

    pair: int
    J: np.ndarray  # (3, nv) Jacobian of its contact point on the object
    normal: np.ndarray  # (3,) the 3-D inward normal
    cos: float  # cos of the cone's half-angle (0: must not pull)
    Jc: np.ndarray  # (3, nv) Jacobian of the object body's origin
    body: int  # the object body
    point: np.ndarray  # (3,) the contact point in the world


class Cones:
    """The cone test on steps and on candidate object motions, and the push direction.

    Args:
        topo: the scene's topology.
        metric: its metric.
        proj: the space's projector.
        scene: the compiled scene (its physics, for `mechanics: quasistatic`).
    """

    def __init__(self, topo: Topology, metric: Metric, proj: Projector, scene: Scene):
        self.topo, self.metric, self.proj = topo, metric, proj
        self.geo: Geometry = proj.geo
        self.nv = topo.nv
        self.object_cols = topo.object_cols
        self.object_side, self.robot_pair = topo.object_side, topo.robot_pair
        self.cone_cos = topo.cone_cos
        self.weights = metric.weights
        self.contact_tol = scene.planner.contact_tol
        # fixed directions in the object's coordinates that a push may turn toward when
        # the asked motion leaves a contact cone (deterministic: no generator in a move)
        k = len(self.object_cols)
        dirs = np.random.default_rng(0).normal(size=(_PUSH_DIRS, k)) if k else np.zeros((0, 0))
        self.push_dirs = dirs / np.maximum(np.linalg.norm(dirs, axis=1, keepdims=True), 1e-12)
        # the quasi-static pushing condition (`mechanics: quasistatic`), or None
        self.mech = (
            Quasistatic(topo, self.geo, scene) if scene.planner.mechanics == "quasistatic" else None
        )

    def data(self, active: tuple[int, ...]) -> list[ConeRow]:
        """Per active contact on the object: (pair, J of its object contact point (3, nv),
        the 3-D inward normal (3,), cos of the cone half-angle, J of the object body's
        origin (3, nv), the object body, the contact point in the world (3,)).

        Every held contact on the object gets a row, about its 3-D normal as the paper
        states the cone: a hand resting on a block's top admits no sideways push."""
        out = []
        geo = self.geo
        for i in active:
            if self.object_side[i] == 0:
                continue
            body, p_o, n_in = self.object_contact(i)
            J = geo.point_jacobian(body, p_o)
            com = geo.data.xpos[body].copy()
            Jc = geo.point_jacobian(body, com)
            out.append(ConeRow(i, J, n_in, float(self.cone_cos[i]), Jc, body, p_o))
        return out

    def object_contact(self, i: int) -> tuple[int, np.ndarray, np.ndarray]:
        """A pair on the object at the current state: the object's body, its witness point
        there (world) and the unit normal into the object."""
        geo = self.geo
        p1, p2, n = geo.witness(i)
        if self.object_side[i] == 2:
            return int(geo.body2[i]), p2, n  # the witness normal runs from body 1 into body 2
        return int(geo.body1[i]), p1, -n

    def points(
        self, cone: list[ConeRow]
    ) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray, float]]:
        """Per cone row at the current state: (object body, the contact point in its
        frame, that point in the world, inward normal, cos of the half-angle)."""
        return [
            (body, self.geo.to_local(body, p_o), p_o, n_in, cosa)
            for _i, _J, n_in, cosa, _Jc, body, p_o in cone
        ]

    def pieces_in_cones(self, qs: list[np.ndarray], active: tuple[int, ...]) -> bool:
        """The finite cone test on each piece of a refined step, each with the contact
        points and normals at its own start (as `strat check` takes them). Leaves the
        geometry at the last configuration."""
        for a, b in zip(qs, qs[1:], strict=False):
            self.proj.evaluate(a)
            pts = self.points(self.data(active))
            self.proj.evaluate(b)
            if pts and not self.finite_ok(pts):
                return False
        return True

    def finite_ok(
        self, points: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, float]]
    ) -> bool:
        """The cone on the finite step just taken (the geometry at its end): the object's
        contact point moved within the cone of the normal at the start, as `strat check`
        sees it."""
        for body, local, p0, n_in, cosa in points:
            v = self.geo.to_world(body, local) - p0
            vn = norm3(v)
            if vn < 1e-9:
                continue
            if float(v @ n_in) < (cosa + 0.01) * vn:
                return False
        return True

    def push_alignment(self, q: np.ndarray, active: tuple[int, ...], desired: np.ndarray) -> float:
        """How well contacts at q can push the object along `desired` (nv,).

        For each active object contact: the cosine between the desired velocity of the
        contact point on the object and the inward normal, minus the cosine of the cone's
        half-angle. The minimum over contacts is returned: positive means every contact's
        cone admits the motion.
        """
        self.proj.evaluate(q)
        obj = np.zeros(self.nv)
        obj[self.object_cols] = desired[self.object_cols]
        worst = np.inf
        for _i, J, n_in, cosa, *_ in self.data(active):
            v = J @ obj
            vn = norm3(v)
            if vn < 1e-12:
                return -1.0
            worst = min(worst, float(v @ n_in) / vn - cosa)
        return float(worst) if np.isfinite(worst) else -1.0

    def push_direction(
        self, cone: list[ConeRow], delta: np.ndarray, cols: np.ndarray, phi: np.ndarray
    ) -> np.ndarray | None:
        """The object motion (over `cols`, zero on the robot's) nearest the asked one
        `delta` that every contact cone admits with the check's margin and that does not
        close the gap to an obstacle the object is near. Candidates: the asked motion, it
        slid along those obstacles, both steered into the cones, and fixed directions
        around it; the admissible one most aligned with the asked motion (W metric) wins.
        None when none is admissible or none makes progress."""
        oc = self.topo.is_object_col[cols]
        ob = self.object_cols
        w = self.weights[ob]
        want = delta[oc]
        size = wnorm(want, w)
        if size < 1e-12:
            return None
        # obstacles within a few tolerances that only the object's motion can close
        near = np.flatnonzero(self.proj.apart & ~self.robot_pair & (phi < 5.0 * self.contact_tol))
        G = np.array([self.geo.gradient(j)[ob] for j in near.tolist()]).reshape(-1, len(ob))

        def slid(dd: np.ndarray) -> np.ndarray:
            if not len(G):
                return dd
            closing = G[G @ dd < 0.0]
            if not len(closing):
                return dd
            Gw = closing / w
            try:
                return dd - Gw.T @ solve_psd(Gw @ closing.T, closing @ dd)
            except np.linalg.LinAlgError:
                return dd

        def steered(dd: np.ndarray) -> np.ndarray:
            full = np.zeros(len(cols))
            full[oc] = dd
            return self.steer_into(cone, full, cols)[oc]

        best, best_cos = None, 0.05
        wwant = w * want

        def consider(cands: list[np.ndarray]) -> None:
            # the admissible candidate most aligned with the asked motion, all at once
            nonlocal best, best_cos
            C = np.array(cands)
            n = np.sqrt(np.einsum("ij,ij->i", C * w, C))
            valid = n >= 1e-12
            cos = np.where(valid, C @ wwant, -np.inf) / np.where(valid, n * size, 1.0)
            ok = cos > best_cos
            if len(G) and ok.any():
                ok &= ~np.any(C @ G.T < -1e-9 * size, axis=1)
            if not ok.any():
                return
            idx = np.flatnonzero(ok)
            ok[idx] = self.admit(cone, C[idx], margin=0.03)
            if ok.any():
                j = int(np.argmax(np.where(ok, cos, -np.inf)))
                best, best_cos = C[j] * (size / n[j]), float(cos[j])

        chain = [want, slid(want)]
        for _ in range(3):
            chain.append(steered(chain[-1]))
            chain.append(slid(chain[-1]))
        if self.mech is not None:
            # the twist the contacts can produce nearest the asked one, and it slid
            admitted = self.mech.nearest(cone, want)
            if admitted is not None:
                chain += [admitted, slid(admitted)]
        consider(chain)
        if best is None or best_cos < 0.9:
            # turn toward fixed directions around the asked motion, steered as well
            unit = want / size
            around = [unit + a * u for u in self.push_dirs / np.sqrt(w) for a in (0.5, 1.5)]
            consider(around)
            if best is None:
                consider([steered(c) for c in around])
        if best is None:
            return None
        out = np.zeros(len(cols))
        out[oc] = best
        return out

    def steer_into(self, cone: list[ConeRow], delta: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """The object motion nearest `delta` whose contact points move inside their cones.

        A contact whose contact-point velocity leaves its cone gets that velocity replaced
        by its projection onto the cone (a few degrees inside); the object motion is then
        corrected by the least W-norm change that produces those velocities. Contacts
        already inside are left alone.
        """
        oc = self.topo.is_object_col[cols]
        d_obj = np.zeros(self.nv)
        d_obj[cols[oc]] = delta[oc]
        rows, rhs = [], []
        for _i, J, n_in, cosa, *_ in cone:
            v = J @ d_obj
            vn = norm3(v)
            if vn < 1e-12:
                continue
            a = float(v @ n_in)
            if a >= (cosa + 0.02) * vn:
                continue
            t = v - a * n_in
            tn = norm3(t)
            # aim further inside than the check's margin: the robot's follow-up moves the
            # contact point a little on the finite step
            alpha = max(math.acos(min(1.0, cosa + 0.06)), 0.0)
            if tn < 1e-12:
                continue
            axis = math.cos(alpha) * n_in + math.sin(alpha) * t / tn
            length = a * math.cos(alpha) + tn * math.sin(alpha)
            if length <= 0.0:
                return delta  # a pull: nothing inside the cone is near it
            rows.append(J[:, self.object_cols])
            rhs.append(length * axis - v)
        if not rows:
            return delta
        A = np.vstack(rows)  # (3m, k) contact-point velocities from object motion
        b = np.concatenate(rhs)
        winv = 1.0 / self.weights[self.object_cols]
        AW = A * winv
        corr = AW.T @ solve_psd(AW @ A.T, b, rtol=1e-10)
        out = delta.copy()
        out[oc] += corr
        return out

    def admit(self, cone: list[ConeRow], C: np.ndarray, margin: float) -> np.ndarray:
        """`ok` for many object motions at once: C (m, len(object_cols)); (m,) bool."""
        ob = self.object_cols
        moving = np.max(np.abs(C), axis=1) >= 1e-10
        if not cone:
            return ~moving
        ok = np.ones(len(C), dtype=bool)
        for _i, J, n_in, cosa, Jc, *_ in cone:
            V = C @ J[:, ob].T
            Vc = C @ Jc[:, ob].T
            vn = np.sqrt(np.einsum("ij,ij->i", V, V))
            vc = np.sqrt(np.einsum("ij,ij->i", Vc, Vc))
            ok &= (vn >= 0.1 * vc) & (vn >= 1e-9) & (V @ n_in >= (cosa + margin) * vn)
        if self.mech is not None and ok.any():
            idx = np.flatnonzero(ok & moving)
            ok[idx] = self.mech.admits(cone, C[idx])
        return ok | ~moving

    def ok(self, cone: list[ConeRow], step: np.ndarray, margin: float = 0.02) -> bool:
        """Push, never pull, and never turn the object about the contact point; `margin`
        is how far inside the cone (in cosine) the step must stay."""
        obj = np.zeros(self.nv)
        obj[self.object_cols] = step[self.object_cols]
        if float(np.max(np.abs(obj))) < 1e-10:
            return True  # the object stays: the robot rearranges itself
        if not cone:
            return False  # no held contact can push (a finger resting on top): it stays
        for _i, J, n_in, cosa, Jc, *_ in cone:
            v = J @ obj
            vn = norm3(v)
            vc = norm3(Jc @ obj)
            if vn < 0.1 * vc or vn < 1e-9:
                return False
            # a margin inside the cone: the step is checked to first order, the plan is
            # re-checked on the finite motion
            if float(v @ n_in) < (cosa + margin) * vn:
                return False
        if self.mech is not None:
            return bool(self.mech.admits(cone, step[self.object_cols][None, :])[0])
        return True


class Quasistatic:
    """The motion cone of a planar object's held contacts against its limit surface.

    Args:
        topo: the scene's topology.
        geo: the space's geometry.
        scene: the compiled scene (the contacts' friction is its physics').

    Raises:
        PlanningError: the object is not planar (slides along x and y, a hinge about z).
    """

    def __init__(self, topo: Topology, geo: Geometry, scene: Scene):
        self.geo = geo
        m = topo.model
        want: dict[tuple[float, ...], str] = {
            (1.0, 0.0, 0.0): "x",
            (0.0, 1.0, 0.0): "y",
            (0.0, 0.0, 1.0): "yaw",
        }
        cols: dict[str, int] = {}
        bodies = set()
        for j in range(m.njnt):
            dof = int(m.jnt_dofadr[j])
            if not topo.is_object_col[dof]:
                continue
            kind = "yaw" if int(m.jnt_type[j]) == JOINT_HINGE else "xy"
            axis = tuple(float(a) for a in np.round(m.jnt_axis[j], 9))
            name = want.get(axis)
            if name is None or (kind == "yaw") != (name == "yaw"):
                break
            cols[name] = int(np.flatnonzero(topo.object_cols == dof)[0])
            bodies.add(int(m.jnt_bodyid[j]))
        if sorted(cols) != ["x", "y", "yaw"] or len(bodies) != 1 or len(topo.object_cols) != 3:
            raise PlanningError(
                f"{scene.task_path}: planner.mechanics: quasistatic models a planar "
                "object (passive slides along x and y and a hinge about z on one body); "
                "this task's passive joints are not that, so use mechanics: kinematic"
            )
        body = bodies.pop()
        geo.set_qpos(topo.start_q)
        d = geo.data
        geoms = [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) == body]
        self.order = np.array([cols["x"], cols["y"], cols["yaw"]], dtype=np.intp)
        # equal pressure on the points the replay's own feet are at
        self.ls = limit_surface(m, d, body, geoms)
        # the replay's pressure is not the uniform one assumed (a push above the support
        # tips it toward the front feet): a push must hold under a limit surface of a
        # smaller and a larger radius too (`planner.pressure_margin`)
        k = scene.planner.pressure_margin
        self.surfaces = (
            [self.ls]
            + [LimitSurface(self.ls.centre, self.ls.radius * f) for f in (1.0 - k, 1.0 / (1.0 - k))]
            if k > 0
            else [self.ls]
        )
        self.mu = float(scene.physics.contact_friction) * scene.planner.friction_margin
        self.body = body

    def motion_cone(self, cone: list[ConeRow], ls: LimitSurface | None = None) -> np.ndarray:
        """Generators (k, 3) of the object twists (vx, vy, omega) its held contacts can
        produce quasi-statically (against `ls`, else the nominal limit surface), at the
        geometry's current state."""
        pts, nrm = [], []
        for row in cone:
            n2 = row.normal[:2]
            size = norm3(n2)
            if size < 0.5:  # mostly vertical: no push in the plane
                continue
            pts.append(row.point[:2])
            nrm.append(n2 / size)
        if not pts:
            return np.zeros((0, 3))
        body = self.body
        Rb = self.geo.data.xmat[body].reshape(3, 3)
        yaw = math.atan2(float(Rb[1, 0]), float(Rb[0, 0]))
        return motion_cone(
            np.array(pts),
            np.array(nrm),
            self.mu,
            self.ls if ls is None else ls,
            self.geo.data.xpos[body][:2],
            yaw,
        )

    def _cones(self, cone: list[ConeRow]) -> list[tuple[np.ndarray, float]]:
        """The motion cone's generators and radius under each limit surface of
        `self.surfaces`, or under the nominal one alone where the cone has no interior:
        one point contact's cone is a fan, and fans about different surfaces meet in a
        ray at most, so its pushes are taken against the nominal surface."""
        nominal = self.motion_cone(cone)
        if len(self.surfaces) == 1 or len(nominal) < 3 or np.linalg.matrix_rank(nominal) < 3:
            return [(nominal, self.ls.radius)]
        return [(nominal, self.ls.radius)] + [
            (self.motion_cone(cone, ls), ls.radius) for ls in self.surfaces[1:]
        ]

    def admits(self, cone: list[ConeRow], C: np.ndarray) -> np.ndarray:
        """(m,) bool: which object motions C (m, len(object_cols)) the motion cone admits
        under every limit surface of `self.surfaces`."""
        cones = self._cones(cone)
        return np.array(
            [all(admits(g, c[self.order], r, _MECH_TOL) for g, r in cones) for c in C],
            dtype=bool,
        )

    def nearest(self, cone: list[ConeRow], want: np.ndarray) -> np.ndarray | None:
        """The object motion (over object_cols) the motion cone admits nearest `want`:
        under every limit surface of `self.surfaces`, the nearest of the candidates each
        one's cone gives."""
        # steered inside the cone, not onto its edge: a push asked on the edge leaves it
        # at the least error of execution (and turns the object where the cone ends)
        cones = self._cones(cone)
        x = want[self.order]
        best: tuple[float, np.ndarray] | None = None
        for gens, r in cones:
            if len(gens):
                mean = gens.mean(axis=0)
                gens = (1.0 - _MECH_INSET) * gens + _MECH_INSET * mean
            twist = nearest_admitted(gens, x, r)
            if twist is None:
                continue
            if len(cones) > 1 and not all(admits(g, twist, rr, _MECH_TOL) for g, rr in cones):
                continue
            d = twist - x
            miss = float(d[0] ** 2 + d[1] ** 2 + (d[2] * self.ls.radius) ** 2)
            if best is None or miss < best[0]:
                best = (miss, twist)
        if best is None:
            return None
        out = np.zeros_like(want)
        out[self.order] = best[1]
        return out
