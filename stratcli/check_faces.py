"""The kept faces of `strat check` (rule 10): a held keep_face contact stays on a face of
the object's boxes that it was on when made; moving onto another face is a break and a
make.

Faces are planes in the object body's frame (coplanar faces of two boxes are one), and only
the planes a contact can push on count: those along whose normal the passive coordinates
move the face, found from finite-difference velocities of its centre per passive dof.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from stratcli.check_pairs import CheckedPair, Gaps, Tally

__all__ = ["FaceRule", "effective_normal", "motion_range"]

_PUSH_NORMAL = 0.15  # a face counts for keep_face where passive motions reach this of its normal


def effective_normal(Jo: np.ndarray, n: np.ndarray, rel_tol: float = 1e-4) -> np.ndarray:
    """The part of the normal n (3,) in the range of Jo (3, k), the velocities the
    object's coordinates give a contact point: the only part along which they can push.

    Jo comes from finite differences (steps of 1e-6), so a direction the object cannot
    move the point along (the radius of a ball joint's fixed centre) shows up as a
    singular value about 1e-6 of the largest, not zero: directions below `rel_tol` of
    the largest singular value are not in the range.
    """
    U, sv, _vt = np.linalg.svd(Jo, full_matrices=False)
    if not len(sv) or sv[0] <= 0.0:
        return np.zeros(3)
    B = U[:, sv > rel_tol * sv[0]]
    return B @ (B.T @ n)


def motion_range(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    passive_dofs: np.ndarray,
    q0: np.ndarray,
    body: int,
    local: np.ndarray,
) -> np.ndarray:
    """(3, k) finite-difference velocities of a body point per passive dof at q0 (`data`
    is left at q0)."""
    m, d = model, data
    cols = []
    for dof in passive_dofs.tolist():
        dq = np.zeros(m.nv)
        dq[dof] = 1e-6
        q = q0.copy()
        mujoco.mj_integratePos(m, q, dq, 1.0)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        w = d.xpos[body] + d.xmat[body].reshape(3, 3) @ local
        cols.append(w)
    d.qpos[:] = q0
    mujoco.mj_kinematics(m, d)
    base = d.xpos[body] + d.xmat[body].reshape(3, 3) @ local
    return (np.array(cols) - base).T / 1e-6


class FaceRule:
    """The faces of one plan's keep_face pairs, and the planes each held contact has kept
    so far along the waypoints."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        passive_dofs: np.ndarray,
        tol: float,
        tally: Tally,
    ) -> None:
        self.m = model
        self.d = data
        self.passive_dofs = passive_dofs
        self.tol = tol
        self.tally = tally
        # keep_face pairs: pair name -> its position in the checked pairs, its object side's
        # box faces (geom, axis, sign, plane), and the planes a contact can push on (a mask)
        self.faces: dict[str, tuple[int, list[tuple[int, int, float, int]], int]] = {}
        self.on_faces: dict[str, int] = {}  # planes a held keep_face contact has kept so far

    def add(self, pair: CheckedPair, position: int) -> None:
        """The faces of a keep_face pair's object-side boxes; coplanar faces (in the body's
        frame, at the model's reference pose) are one plane, one id. `position` is the
        pair's index among the checked pairs."""
        m, d = self.m, self.d
        name = pair.rec.name
        if pair.object_side == 0:
            self.tally.bad(f"pair '{name}' keeps its face, but neither of its bodies is passive")
            return
        body = pair.body2 if pair.object_side == 2 else pair.body1
        geoms = sorted({b if pair.object_side == 2 else a for a, b in pair.geoms})
        d.qpos[:] = m.qpos0
        mujoco.mj_kinematics(m, d)
        rb = d.xmat[body].reshape(3, 3)
        planes: list[tuple[np.ndarray, float]] = []
        faces: list[tuple[int, int, float, int]] = []
        for g in geoms:
            if int(m.geom_type[g]) != int(mujoco.mjtGeom.mjGEOM_BOX):
                self.tally.bad(
                    f"pair '{name}' keeps its face, but its object geom {g} is not a box"
                )
                return
            rg = d.geom_xmat[g].reshape(3, 3)
            for axis in range(3):
                for sign in (1.0, -1.0):
                    n_body = rb.T @ (sign * rg[:, axis])
                    centre = rb.T @ (d.geom_xpos[g] - d.xpos[body])
                    off = float(n_body @ centre) + float(m.geom_size[g, axis])
                    ids = [
                        t
                        for t, (n2, o2) in enumerate(planes)
                        if float(n_body @ n2) > 1.0 - 1e-9 and abs(off - o2) < 1e-9
                    ]
                    if not ids:
                        ids = [len(planes)]
                        planes.append((n_body, off))
                    faces.append((g, axis, sign, ids[0]))
        # the planes a contact can push on: where the passive coordinates move the face's
        # centre along its normal (not the top of a planar block: a contact there neither
        # pushes nor pulls, and it may not carry the contact from one side to another)
        push = 0
        for g, axis, sign, plane in faces:
            rg = d.geom_xmat[g].reshape(3, 3)
            n = sign * rg[:, axis]
            centre = d.geom_xpos[g] + float(m.geom_size[g, axis]) * n
            local = rb.T @ (centre - d.xpos[body])
            Jo = motion_range(m, d, self.passive_dofs, m.qpos0.copy(), body, local)
            if float(np.linalg.norm(effective_normal(Jo, n))) >= _PUSH_NORMAL:
                push |= 1 << plane
        self.faces[name] = (position, faces, push)

    def check(
        self, k: int, active: list[str], ev: Gaps | None, pairs: Sequence[CheckedPair]
    ) -> None:
        """A held keep_face contact's object point stays on a face it was on when made: the
        planes its witness point lies on (within contact_tol), intersected over the
        waypoints it is held, never run out."""
        listed = set(active)
        kept: dict[str, int] = {}
        for name, (i, faces, push) in self.faces.items():
            if name not in listed or ev is None:
                continue
            pair = pairs[i]
            p = ev.fromto[i, 3:] if pair.object_side == 2 else ev.fromto[i, :3]
            on = 0
            for g, axis, sign, plane in faces:
                local = ev.geom_xmat[g].reshape(3, 3).T @ (p - ev.geom_xpos[g])
                half = self.m.geom_size[g]
                rest = [a for a in range(3) if a != axis]
                if abs(sign * local[axis] - half[axis]) <= self.tol and all(
                    abs(local[a]) <= half[a] + self.tol for a in rest
                ):
                    on |= 1 << plane
            before = self.on_faces.get(name)
            # only the faces it can push on count; on none of them (the top of a planar
            # block) it keeps those it had
            pushed = on & push
            if on and not pushed:
                if before is not None:
                    kept[name] = before
                continue
            now = pushed if before is None else before & pushed
            if now == 0:
                if before is None:
                    self.tally.bad(
                        f"waypoint {k}: pair '{name}' is held but its point on the object lies "
                        f"on none of its faces"
                    )
                else:
                    self.tally.bad(
                        f"waypoints {k - 1}-{k}: pair '{name}' keeps its face, but its contact "
                        f"moves onto another face of the object while held (a face change "
                        f"must break the contact and make it again)"
                    )
                now = pushed
            kept[name] = now
        self.on_faces = kept
