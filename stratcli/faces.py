"""The faces of a body's boxes, and which of them a surface point lies on.

A pair with `keep_face` holds its contact on one face of the object: while held, the
object-side witness point must stay on a face it has been on since the contact was made
(the faces it lies on, intersected along the way, never become empty). Moving onto another
face is a break and a make. Faces are planes in the body's frame: coplanar faces of two
boxes of one body (the top of a T's bar and of its stem) are one face, so a contact may
slide across the seam between them.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = ["BoxFaces", "box_faces", "face_mask"]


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
