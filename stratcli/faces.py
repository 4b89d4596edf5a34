"""The faces of a body's boxes, and which of them a surface point lies on.

A pair with `keep_face` holds its contact on one face of the object: while held, the
object-side witness point must stay on a face it has been on since the contact was made
(the faces it lies on, intersected along the way, never become empty). Moving onto another
face is a break and a make. Faces are planes in the body's frame: coplanar faces of two
boxes of one body (the top of a T's bar and of its stem) are one face, so a contact may
slide across the seam between them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

if TYPE_CHECKING:
    from stratcli.projection import Projector
    from stratcli.topology import Topology

__all__ = ["BoxFaces", "box_faces", "face_mask", "KeptFaces"]

# a face plane counts for keep_face where the object's motions reach this much of its normal
_PUSH_NORMAL = 0.15


@dataclass(frozen=True)
class BoxFaces:
    """A body's box geoms in its frame, with a plane id for each of their six faces."""

    centre: np.ndarray  # (k, 3) geom positions in the body frame [m]
    rot: np.ndarray  # (k, 3, 3) geom axes in the body frame (columns)
    half: np.ndarray  # (k, 3) half sizes [m]
    plane: np.ndarray  # (k, 3, 2) plane id of the face along axis a, sign + (0) or - (1)
    planes: int  # number of distinct planes


def box_faces(model: mujoco.MjModel, geoms: list[int] | tuple[int, ...]) -> BoxFaces | None:
    """The faces of the box geoms among `geoms` (all of one body), or None where one of
    them is not a box (a face is then undefined)."""
    if not geoms or any(int(model.geom_type[g]) != mujoco.mjtGeom.mjGEOM_BOX for g in geoms):
        return None
    k = len(geoms)
    centre = np.array([model.geom_pos[g] for g in geoms], dtype=float).reshape(k, 3)
    rot = np.zeros((k, 3, 3))
    for j, g in enumerate(geoms):
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, model.geom_quat[g])
        rot[j] = mat.reshape(3, 3)
    half = np.array([model.geom_size[g][:3] for g in geoms], dtype=float).reshape(k, 3)
    found: list[tuple[np.ndarray, float]] = []
    plane = np.zeros((k, 3, 2), dtype=np.int64)
    for j in range(k):
        for a in range(3):
            for s, sign in enumerate((1.0, -1.0)):
                n = sign * rot[j][:, a]
                d = float(n @ centre[j]) + float(half[j, a])
                same = [
                    t
                    for t, (n2, d2) in enumerate(found)
                    if n @ n2 > 1 - 1e-9 and abs(d - d2) < 1e-9
                ]
                if same:
                    plane[j, a, s] = same[0]
                else:
                    plane[j, a, s] = len(found)
                    found.append((n, d))
    return BoxFaces(centre=centre, rot=rot, half=half, plane=plane, planes=len(found))


def face_mask(faces: BoxFaces, local: np.ndarray, tol: float) -> int:
    """Bit mask of the planes whose face the point `local` (body frame) lies on, within
    `tol` of the face's plane and its rectangle (an edge or corner lies on several)."""
    p = np.einsum("kji,kj->ki", faces.rot, local[None, :] - faces.centre)  # (k, 3) box frame
    h = faces.half
    inside = np.abs(p) <= h + tol  # (k, 3) within each slab, widened
    mask = 0
    for j in range(len(h)):
        for a in range(3):
            others = inside[j, (a + 1) % 3] and inside[j, (a + 2) % 3]
            if not others:
                continue
            if abs(p[j, a] - h[j, a]) <= tol:
                mask |= 1 << int(faces.plane[j, a, 0])
            if abs(p[j, a] + h[j, a]) <= tol:
                mask |= 1 << int(faces.plane[j, a, 1])
    return mask


class KeptFaces:
    """The faces each held `keep_face` contact has stayed on, along a move.

    Args:
        topo: the scene's topology.
        proj: the space's projector (its geometry and gaps).
        contact_tol: how far from a face a point may be and lie on it [m].
    """

    def __init__(self, topo: Topology, proj: Projector, contact_tol: float):
        self.proj = proj
        self.geo = proj.geo
        self.start_q = topo.start_q
        self.object_cols = topo.object_cols
        self.object_side = topo.object_side
        self.contact_tol = contact_tol
        m = topo.model
        # pairs whose held contact keeps one face of the object's boxes: each one's faces
        # and the body they are on, and the planes it can push on
        self.keep_face: dict[int, tuple[int, BoxFaces]] = {}
        self.push_planes: dict[int, int] = {}
        for i, p in enumerate(topo.pairs):
            if p.keep_face and self.object_side[i]:
                side = int(self.object_side[i])
                body, geoms = (p.body2_id, p.geom_ids2) if side == 2 else (p.body1_id, p.geom_ids1)
                faces = box_faces(m, list(geoms))
                if faces is not None:
                    self.keep_face[i] = (int(body), faces)
                    self.push_planes[i] = self._pushable_planes(int(body), faces)

    def at(self, q: np.ndarray, active: tuple[int, ...] | list[int]) -> tuple[tuple[int, int], ...]:
        """The faces each keep_face pair of `active` lies on at q (evaluated there only
        where some pair keeps its face); () where none does."""
        if not self.keep_face:
            return ()
        self.proj.evaluate(q)
        return self.kept((), active) or ()

    def kept(
        self, before: tuple[tuple[int, int], ...], active: tuple[int, ...] | list[int]
    ) -> tuple[tuple[int, int], ...] | None:
        """The faces each held keep_face pair of `active` has stayed on, at the geometry's
        current configuration: the faces its object point lies on now, intersected with
        those of `before` where it was held already. None when one has run out (the
        contact has moved onto another face: that is a break and a make)."""
        if not self.keep_face:
            return ()
        old = dict(before)
        out: list[tuple[int, int]] = []
        geo = self.geo
        for i in active:
            kept = self.keep_face.get(i)
            if kept is None:
                continue
            body, faces = kept
            p1, p2, _n = geo.witness(i)
            on = face_mask(
                faces, geo.to_local(body, p2 if self.object_side[i] == 2 else p1), self.contact_tol
            )
            # only the faces it can push on: a contact on the top of a planar block keeps
            # the faces it had (none where it was made there) and may not carry the top
            # from one side to another. With the top counted, the hand's contact (along
            # the T's top edge nearly everywhere) passed over it from side to side. A
            # point on no face at all runs out, as `strat check` (rule 10) has it
            pushed = on & self.push_planes[i]
            if on and not pushed:
                if i in old:
                    out.append((i, old[i]))
                continue
            on = pushed
            if i in old:
                on &= old[i]
            if on == 0:
                return None
            out.append((i, on))
        return tuple(out)

    def _pushable_planes(self, body: int, faces: BoxFaces) -> int:
        """Bit mask of the face planes of `body`'s boxes that a contact can push on: those
        whose normal the object's coordinates can move the face's centre along, by at
        least `_PUSH_NORMAL` of its length (at the start). The top and the bottom of a
        planar block are not: a contact there neither pushes nor pulls (`Cones.data`)."""
        geo = self.geo
        geo.set_qpos(self.start_q)
        R = geo.data.xmat[body].reshape(3, 3)
        x = geo.data.xpos[body]
        mask = 0
        for j in range(len(faces.half)):
            for a in range(3):
                for k, sign in enumerate((1.0, -1.0)):
                    n_body = sign * faces.rot[j][:, a]
                    c_body = faces.centre[j] + faces.half[j, a] * n_body
                    Jo = geo.point_jacobian(body, x + R @ c_body)[:, self.object_cols]
                    n = R @ n_body
                    n_eff = Jo @ np.linalg.lstsq(Jo, n, rcond=1e-9)[0]
                    if math.sqrt(float(n_eff @ n_eff)) >= _PUSH_NORMAL:
                        mask |= 1 << int(faces.plane[j, a, k])
        return mask
