"""Contacts of one rigid robot body: a fork's two tines, an open gripper's locked fingertips.

Sticking contacts whose robot bodies the same robot columns move are made, broken and
placed together (`Touch`): made one at a time, the first pin leaves the others only its
turn about that point. `RigidContacts.place` puts two of them on one face of the object.
"""

from __future__ import annotations

import math

import numpy as np

from stratcli.linalg import solve_psd
from stratcli.placement import Placement
from stratcli.projection import Projection

__all__ = ["RigidContacts"]


class RigidContacts:
    """Which contacts are one rigid body's, and their placement together.

    Args:
        pl: the space's placement, whose face points, settle and inverse kinematics a
            placement of two contacts uses.
    """

    def __init__(self, pl: Placement):
        self.pl = pl

    def partners(self, pair: int, among: tuple[int, ...]) -> tuple[int, ...]:
        """`pair` and the sticking contacts of `among` whose robot bodies the same robot
        columns move as `pair`'s (one rigid body: an open gripper's locked fingertips).
        Pinned one at a time, the first would leave the others only its turn about that
        point, so they are made and broken together."""
        if not self.pl.proj.stick[pair]:
            return (pair,)
        mine = self.pl.topo.moves_body[pair][self.pl.robot_cols]
        return tuple(
            k
            for k in among
            if k == pair
            or (
                self.pl.proj.stick[k]
                and np.array_equal(self.pl.topo.moves_body[k][self.pl.robot_cols], mine)
            )
        )

    def place(
        self,
        rng: np.random.Generator,
        q: np.ndarray,
        pairs: tuple[int, ...],
        desired: np.ndarray,
        cols: np.ndarray | None = None,
    ) -> Projection | None:
        """Put two contacts of one rigid robot body (`partners`) on one face.

        The first pair's robot point goes on a surface point drawn as `place_contact`
        draws it, the second's on the same face at the distance the body holds between
        them, along the face in the direction they lie now; both pinned by one inverse
        kinematics, settled together, then projected onto both contacts. None where any
        step fails.
        """
        cols = self.pl.robot_cols if cols is None else cols
        if len(pairs) != 2:
            return None
        a, b = pairs
        boxes = self.pl._object_boxes(a)
        if not boxes:
            return None
        geo = self.pl.geo
        self.pl.proj.evaluate(q)
        b_obj, _p, rob_a, x_a = self.pl.topo.contact_points(a)
        _b, _p, rob_b, x_b = self.pl.topo.contact_points(b)
        l_a, l_b = geo.to_local(rob_a, x_a), geo.to_local(rob_b, x_b)
        obj = np.zeros(self.pl.nv)
        obj[self.pl.object_cols] = desired[self.pl.object_cols]
        second: list[np.ndarray] = []
        target = self.pl._face_point(
            rng,
            boxes,
            b_obj,
            obj,
            float(self.pl.cone_cos[a]),
            float(self.pl.topo.robot_reach[a]),
            reach=self.pl._reach[a],
            robot_point=l_a,
            partner=x_b - x_a,
            partner_out=second,
        )
        if target is None or not second:
            return None
        pinned = self._pin_points(q, [(rob_a, l_a, target), (rob_b, l_b, second[0])], cols)
        if pinned is None:
            return None
        # both contacts settled at the offset, the robot lifted off what it reached
        settled = self.pl._settle(pinned, (a, b), cols)
        if settled is None:
            return None
        pr = self.pl.proj.project(
            settled, pairs, (), self.pl.robot_cols, step_cap=0.05, max_iter=15, through=True
        )
        return pr if pr.converged else None

    def _pin_points(
        self,
        q: np.ndarray,
        points: list[tuple[int, np.ndarray, np.ndarray]],
        cols: np.ndarray,
        iters: int = 30,
    ) -> np.ndarray | None:
        """`_pin_point` for several robot points (body, local point, world target) at once,
        by damped least squares (the points of one rigid body repeat their distance)."""
        geo = self.pl.geo
        winv = 1.0 / self.pl.weights[cols]
        w = self.pl.weights[cols]
        dq = np.zeros(self.pl.nv)
        q = q.copy()
        for _ in range(iters):
            geo.set_qpos(q)
            hs, Js = [], []
            for body, local, target in points:
                x = geo.to_world(body, local)
                hs.append(x - target)
                Js.append(geo.point_jacobian(body, x)[:, cols])
            h, J = np.concatenate(hs), np.vstack(Js)
            # a direction no column moves (the height of a planar robot) is not asked for
            keep = np.abs(J).max(axis=1) > 1e-12
            h, J = h[keep], J[keep]
            if not len(h) or float(np.abs(h).max()) < 1e-4:
                return q
            JW = J * winv
            y = solve_psd(JW @ J.T + 1e-8 * np.eye(len(h)), h)
            step = -(JW.T @ y)
            nrm = math.sqrt(float(step @ (step * w)))
            if nrm > 0.5:
                step *= 0.5 / nrm
            dq[cols] = step
            q = self.pl.proj.clip(geo.integrate(q, dq))
        return None
