"""Where a plan is drawn from: the view in which its object shows best, and what is drawn.

The default camera looks at the scene from the side and above; on a table an arm can
stand between it and the object. Among a few views (that one first) the one chosen is
the first whose frames show, at sampled waypoints, nine tenths of the object's pixels
that the robot would otherwise hide, or else the one whose mean and worst share shown
are best together: the object's pixels are counted in segmentation renders with and
without the other geoms.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np

from stratcli.camera import Camera, fit_camera, passive_bodies, pose
from stratcli.gl import open_renderer
from stratcli.plan import Plan

__all__ = ["VIEWS", "scene_option", "choose_view"]

# (azimuth, elevation) [deg] tried in turn: the side view from -y first, then from the
# other sides, then steeper, then straight down
VIEWS = (
    (90.0, -55.0),
    (0.0, -55.0),
    (180.0, -55.0),
    (270.0, -55.0),
    (45.0, -70.0),
    (135.0, -70.0),
    (225.0, -70.0),
    (315.0, -70.0),
    (90.0, -89.0),
)
_SHOWN = 0.9  # the share of the object's pixels a view must show at every sample
_SAMPLES = 6  # waypoints a view is judged at
_PX = (160, 120)  # the size of the judging renders [px]


def scene_option() -> mujoco.MjvOption:
    """What a frame draws: MuJoCo's defaults with every site hidden (a mount site is a
    stray dot in every frame)."""
    opt = mujoco.MjvOption()
    opt.sitegroup[:] = 0
    return opt


def choose_view(camera: Camera, plan: Plan, model: mujoco.MjModel, aspect: float) -> Camera:
    """`camera` with its azimuth and elevation chosen where they are left None (both
    kept where either is given)."""
    if camera.azimuth is not None or camera.elevation is not None:
        az = VIEWS[0][0] if camera.azimuth is None else camera.azimuth
        el = VIEWS[0][1] if camera.elevation is None else camera.elevation
        return replace(camera, azimuth=az, elevation=el)
    geoms = np.flatnonzero(np.isin(model.geom_bodyid, passive_bodies(plan, model)))
    if not len(geoms) or not plan.waypoints:
        return replace(camera, azimuth=VIEWS[0][0], elevation=VIEWS[0][1])
    step = max(1, len(plan.waypoints) // _SAMPLES)
    picks = [*plan.waypoints[::step][:_SAMPLES], plan.waypoints[-1]]
    width, height = _PX[0], max(16, round(_PX[0] / aspect))
    data = mujoco.MjData(model)
    best, best_score = VIEWS[0], -1.0
    renderer = open_renderer(model, width, height)
    try:
        renderer.enable_segmentation_rendering()
        for az, el in VIEWS:
            view = replace(camera, azimuth=az, elevation=el)
            cam = fit_camera(view, plan, model, width / height)
            shown = [_share(renderer, model, data, cam, wp.qpos, geoms) for wp in picks]
            if min(shown) >= _SHOWN:
                return view
            score = 0.5 * (float(np.mean(shown)) + min(shown))
            if score > best_score:
                best, best_score = (az, el), score
    finally:
        renderer.close()
    return replace(camera, azimuth=best[0], elevation=best[1])


def _share(
    renderer: mujoco.Renderer,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    cam: mujoco.MjvCamera,
    qpos: list[float],
    geoms: np.ndarray,
) -> float:
    """The share of the object's pixels at qpos that the other geoms leave in view (1
    where the object is out of the frame altogether: the fit keeps it in)."""
    pose(model, data, qpos)
    opt = scene_option()
    renderer.update_scene(data, camera=cam, scene_option=opt)
    seen = _object_pixels(renderer.render(), geoms)
    alpha = model.geom_rgba[:, 3].copy()
    others = np.setdiff1d(np.arange(model.ngeom), geoms)
    model.geom_rgba[others, 3] = 0.0  # a geom with no opacity is not drawn
    try:
        renderer.update_scene(data, camera=cam, scene_option=opt)
        alone = _object_pixels(renderer.render(), geoms)
    finally:
        model.geom_rgba[:, 3] = alpha
    return 1.0 if alone == 0 else seen / alone


def _object_pixels(seg: np.ndarray, geoms: np.ndarray) -> int:
    """How many pixels of a segmentation render show one of `geoms`."""
    is_geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
    return int(np.count_nonzero(is_geom & np.isin(seg[..., 0], geoms)))
