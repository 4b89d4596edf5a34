"""The camera a plan is drawn from: its model posed at a configuration, and a free camera
fitted so that every body the plan moves stays in view all along its path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from stratcli.plan import Plan

__all__ = ["Camera", "pose", "fit_camera", "passive_bodies", "shown_geoms", "corners"]


@dataclass(frozen=True)
class Camera:
    """A free camera. Left as None, `lookat` and `distance` are fitted to the plan, and
    the angles chosen where the object shows best (`stratcli.view.choose_view`).

    Attributes:
        azimuth: Heading of the camera about the world z axis [deg]; 90 looks along +y.
        elevation: Angle above (positive) or below (negative) the horizon [deg].
        distance: From the camera to `lookat` [m]; None: the nearest at which every body
            the plan moves stays in view all along the path.
        lookat: The point looked at [m]; None: the middle of the box swept by the bodies
            the plan moves (the robot, the passive object) together with what their pairs
            touch near them (a floor, a wall, a table).
    """

    azimuth: float | None = None
    elevation: float | None = None
    distance: float | None = None
    lookat: tuple[float, float, float] | None = None


def passive_bodies(plan: Plan, model: mujoco.MjModel) -> list[int]:
    """The bodies the plan's passive joints move (the object)."""
    bodies = []
    for name in plan.passive_joints:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j >= 0:
            bodies.append(int(model.jnt_bodyid[j]))
    return sorted(set(bodies))


def pose(model: mujoco.MjModel, data: mujoco.MjData, qpos: Sequence[float] | np.ndarray) -> None:
    """Pose `data` at `qpos` for drawing.

    The scene depends on position only (body and geom poses, cameras, lights, tendon
    paths), which `mj_fwdPosition` computes; velocities and forces are never drawn.
    """
    data.qpos[:] = qpos
    mujoco.mj_fwdPosition(model, data)


def _pair_bodies(plan: Plan, model: mujoco.MjModel) -> list[int]:
    names = {n for p in plan.pairs for n in (p.body1, p.body2)}
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in names]
    # and the bodies of the pairs' geoms: a side's attached bodies (a gripper's fingers)
    geoms = [g for p in plan.pairs for g in (*p.geom_ids1, *p.geom_ids2) if 0 <= g < model.ngeom]
    ids += [int(b) for b in model.geom_bodyid[geoms]]
    return sorted({int(b) for b in ids if b > 0})


def shown_geoms(model: mujoco.MjModel, bodies: Sequence[int]) -> np.ndarray:
    """Geoms of `bodies` that the renderer draws: groups 0-2 (MuJoCo's default), not
    transparent, and not planes (which are infinite)."""
    keep = np.isin(model.geom_bodyid, bodies)
    keep &= model.geom_group < 3
    keep &= model.geom_rgba[:, 3] > 0
    keep &= model.geom_type != int(mujoco.mjtGeom.mjGEOM_PLANE)
    return np.flatnonzero(keep)


_SIGNS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])  # (8, 3)


def corners(
    model: mujoco.MjModel, data: mujoco.MjData, poses: Sequence[Any], geoms: np.ndarray
) -> np.ndarray:
    """The world corners of each geom's bounding box at each pose: (P * G * 8, 3) [m]."""
    aabb = model.geom_aabb[geoms]  # (G, 6): centre and half sizes in the geom frame
    local = aabb[:, None, :3] + _SIGNS[None] * aabb[:, None, 3:]  # (G, 8, 3)
    out = []
    for wp in poses:
        pose(model, data, wp.qpos)
        rot = data.geom_xmat[geoms].reshape(-1, 3, 3)  # (G, 3, 3)
        out.append(data.geom_xpos[geoms, None] + np.einsum("gij,gkj->gki", rot, local))
    return np.asarray(out).reshape(-1, 3)


def fit_camera(
    camera: Camera,
    plan: Plan,
    model: mujoco.MjModel,
    aspect: float,
    extra: np.ndarray | None = None,
) -> mujoco.MjvCamera:
    """The free camera of `camera`, with lookat and distance fitted to the plan.

    What must stay in view is every drawn geom of the bodies that move (the robot, the
    object) at every pose along the path, and the still bodies the task's pairs name (what
    they touch: a floor, a wall, a table) where they are near the motion. The camera
    looks at the middle of their bounding box, from the nearest distance at which every
    corner of their bounding boxes lies inside both fields of view.

    Args:
        camera: Angles, and the lookat and distance when given.
        plan: The plan, posed at up to 50 of its waypoints.
        model: Its model.
        aspect: Image width over height.
        extra: More world points to keep in view, (N, 3) [m] (where a replay took the
            object).
    """
    cam = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(model, cam)
    az_deg = 90.0 if camera.azimuth is None else camera.azimuth
    el_deg = -55.0 if camera.elevation is None else camera.elevation
    cam.azimuth, cam.elevation = az_deg, el_deg
    data = mujoco.MjData(model)
    step = max(1, len(plan.waypoints) // 50)  # 50 poses are plenty to bound the motion
    poses = [*plan.waypoints[::step], plan.waypoints[-1]]
    body_pos = []
    for wp in poses:
        pose(model, data, wp.qpos)
        body_pos.append(data.xpos.copy())
    moving = np.flatnonzero(np.ptp(np.asarray(body_pos), axis=0).max(axis=1) > 1e-6)
    active = sorted({*passive_bodies(plan, model), *(int(b) for b in moving)})
    still = sorted(set(_pair_bodies(plan, model)) - set(active))
    pts = corners(model, data, poses, shown_geoms(model, active))
    if extra is not None and len(extra):
        pts = np.concatenate([pts, np.asarray(extra, dtype=float).reshape(-1, 3)])
    if still:
        near = corners(model, data, poses[:1], shown_geoms(model, still))
        if pts.size:  # cut to the moving box, grown by 30% of its size on each side
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            grow = 0.3 * np.maximum(hi - lo, 0.05 * float(model.stat.extent))
            near = np.clip(near, lo - grow, hi + grow)
        pts = np.concatenate([pts, near])
    if pts.size == 0:
        pts = corners(model, data, poses[:1], shown_geoms(model, list(range(model.nbody))))
    if camera.lookat is not None:
        lookat = np.asarray(camera.lookat, dtype=float)
    elif pts.size:
        lookat = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    else:
        lookat = np.asarray(model.stat.center, dtype=float)
    cam.lookat[:] = lookat
    if camera.distance is not None:
        cam.distance = camera.distance
        return cam
    az, el = math.radians(az_deg), math.radians(el_deg)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    up = np.array([-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az), math.cos(el)])
    right = np.cross(forward, up)
    tan_y = 0.92 * math.tan(math.radians(float(model.vis.global_.fovy)) / 2)  # 8% margin
    tan_x = tan_y * aspect
    rel = pts - lookat  # (N, 3): the camera sits at lookat - distance * forward
    # a point at depth distance + rel.forward is in view when |rel.right| and |rel.up| are
    # within that depth times the tangents of the half fields of view
    need = np.maximum(np.abs(rel @ right) / tan_x, np.abs(rel @ up) / tan_y) - rel @ forward
    floor = 0.1 * float(model.stat.extent) + 1e-3
    cam.distance = max(float(need.max()) if need.size else 0.0, floor)
    return cam
