"""Pictures of a replay beside its plan: where the plan puts the object, and where physics
took it (`strat simulate --storyboard / --video`).

The plan is drawn as `strat render` draws it; the replay in the dynamic model it ran in
(`stratcli.dynamics`: the same scene, the object a free body on its table or on its
pivot), posed at the sim's state at each waypoint (`stratcli.simulate.Traced`) and, in a
video, between them. Both come from one camera, fitted to the plan and to where the replay
took the object, so that an object physics pushed away stays in the picture.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from types import SimpleNamespace
from typing import Any

import mujoco
import numpy as np

from stratcli.camera import Camera, corners, fit_camera, pose, shown_geoms
from stratcli.errors import StratError
from stratcli.gl import gl_backend, open_renderer
from stratcli.plan import Plan
from stratcli.render import (
    _GAP,
    Rendered,
    _band,
    _caption,
    _check_size,
    _draw,
    _font,
    _label,
    between,
    load_plan_model,
    path_lengths,
    save_png,
    stations,
    storyboard_waypoints,
    video_target,
    write_video,
)
from stratcli.simulate import Traced
from stratcli.view import choose_view

__all__ = ["render_replay_storyboard", "render_replay_video"]


class _Scenes:
    """The plan's model and the replay's, posed side by side for one camera."""

    def __init__(self, plan: Plan, model: mujoco.MjModel, traced: Traced, aspect: float,
                 camera: Camera | None) -> None:  # fmt: skip
        self.plan, self.model, self.traced = plan, model, traced
        dyn = traced.dynamics
        self.sim, self.body = dyn.m, dyn.body
        self.data = mujoco.MjData(model)
        self.sim_data = mujoco.MjData(self.sim)
        self.trace = traced.trace
        self.plan_q = [np.asarray(wp.qpos, dtype=float) for wp in plan.waypoints]
        step = max(1, len(self.trace) // 50)
        states = [SimpleNamespace(qpos=q) for q in [*self.trace[::step], self.trace[-1]]]
        extra = corners(self.sim, self.sim_data, states, shown_geoms(self.sim, [self.body]))
        view = choose_view(camera or Camera(), plan, model, aspect)
        self.cam = fit_camera(view, plan, model, aspect, extra=extra)

    def plan_pose(self, k: int, f: float) -> np.ndarray:
        q = self.plan_q
        return between(self.model, q[k], q[k + 1], f) if f > 0.0 else q[k]

    def sim_pose(self, k: int, f: float) -> tuple[np.ndarray, bool]:
        """The sim's qpos at waypoint k plus f, and whether the replay got there (an
        unstable replay stays at its last state)."""
        last = len(self.trace) - 1
        if k > last or (k == last and f > 0.0):
            return self.trace[last], False
        if f > 0.0:
            return between(self.sim, self.trace[k], self.trace[k + 1], f), True
        return self.trace[k], True

    def off(self) -> tuple[float, float]:
        """How far the posed replay's object is from the posed plan's [mm, deg]."""
        a, b = self.data, self.sim_data
        pos = 1000.0 * float(np.linalg.norm(b.xpos[self.body] - a.xpos[self.body]))
        c = min(1.0, abs(float(a.xquat[self.body] @ b.xquat[self.body])))
        return pos, math.degrees(2.0 * math.acos(c))

    def sim_caption(self, reached: bool) -> str:
        if not reached:
            return f"physics: unstable from waypoint {self.traced.replay.unstable_at}"
        mm, deg = self.off()
        return f"physics: {mm:.0f} mm, {deg:.0f} deg off the plan"


def _open(plan_path: str | os.PathLike[str], traced: Traced, width: int, height: int,
          camera: Camera | None, labels: bool) -> tuple[_Scenes, object, int]:  # fmt: skip
    plan, model = load_plan_model(plan_path)
    if not traced.trace:
        raise StratError(f"the replay of {plan_path} holds no state to draw")
    font = _font(height)
    band = _band(font, height) if labels else 0
    return _Scenes(plan, model, traced, width / (height - band), camera), font, band


def _frame_pair(
    scenes: _Scenes,
    plan_r: mujoco.Renderer,
    sim_r: mujoco.Renderer,
    k: int,
    f: float,
    font: Any,
    band: int,
) -> tuple[np.ndarray, np.ndarray]:
    """The plan's frame and the replay's at fraction f of segment k, captioned where
    `band` leaves room."""
    pose(scenes.model, scenes.data, scenes.plan_pose(k, f))
    q, reached = scenes.sim_pose(k, f)
    pose(scenes.sim, scenes.sim_data, q)
    plan_img = _draw(plan_r, scenes.data, scenes.cam)
    sim_img = _draw(sim_r, scenes.sim_data, scenes.cam)
    if band:
        plan_img = _label(plan_img, "plan: " + _caption(scenes.plan, k), font, band)
        sim_img = _label(sim_img, scenes.sim_caption(reached), font, band)
    return plan_img, sim_img


def render_replay_storyboard(
    plan_path: str | os.PathLike[str],
    traced: Traced,
    out_png: str | os.PathLike[str],
    *,
    frames: int = 6,
    width: int = 480,
    height: int = 360,
    camera: Camera | None = None,
    labels: bool = True,
) -> Rendered:
    """Two rows of frames at the same waypoints: the plan's above, the replay's below.

    The waypoints are `strat render`'s (evenly spaced along the path's length); each
    replay frame says how far its object is from the plan's. The PNG is
    `n * width + (n - 1) * 4` by `2 * height + 4` pixels for `n` frames.

    Raises:
        PlanError: The plan or its model cannot be read.
        StratError: Bad sizes, an empty trace, or no OpenGL backend renders here.
    """
    _check_size(width, height, frames)
    scenes, font, band = _open(plan_path, traced, width, height, camera, labels)
    picks = storyboard_waypoints(path_lengths(scenes.plan, scenes.model), frames)
    n = len(picks)
    sheet = np.full((2 * height + _GAP, n * width + (n - 1) * _GAP, 3), 255, dtype=np.uint8)
    plan_r = open_renderer(scenes.model, width, height - band)
    sim_r = open_renderer(scenes.sim, width, height - band)
    try:
        for i, k in enumerate(picks):
            top, bottom = _frame_pair(scenes, plan_r, sim_r, k, 0.0, font, band)
            x = i * (width + _GAP)
            sheet[:height, x : x + width] = top
            sheet[height + _GAP :, x : x + width] = bottom
    finally:
        plan_r.close()
        sim_r.close()
    out = save_png(sheet, out_png)
    return Rendered(out, picks, n, sheet.shape[1], sheet.shape[0], gl_backend())


def render_replay_video(
    plan_path: str | os.PathLike[str],
    traced: Traced,
    out: str | os.PathLike[str],
    *,
    fps: float = 30.0,
    duration: float = 6.0,
    width: int = 480,
    height: int = 360,
    camera: Camera | None = None,
    labels: bool = True,
) -> Rendered:
    """The plan (left) and its replay (right) played together at constant speed along
    the path, as an MP4 or a GIF (the suffix of `out` picks); `width` is one side's.

    Raises:
        PlanError: The plan or its model cannot be read.
        StratError: A suffix other than .mp4 or .gif, bad sizes or rates, an empty trace,
            no OpenGL backend, or no imageio-ffmpeg for an MP4.
    """
    target, suffix = video_target(out, width, height, fps, duration)
    scenes, font, band = _open(plan_path, traced, width, height, camera, labels)
    count = max(2, round(duration * fps))
    full_w = 2 * width + _GAP
    plan_r = open_renderer(scenes.model, width, height - band)
    sim_r = open_renderer(scenes.sim, width, height - band)

    def frames() -> Iterator[np.ndarray]:
        for k, f in stations(scenes.plan, scenes.model, count):
            left, right = _frame_pair(scenes, plan_r, sim_r, k, f, font, band)
            img = np.full((height, full_w, 3), 255, dtype=np.uint8)
            img[:, :width], img[:, width + _GAP :] = left, right
            yield img

    try:
        frame_count, pad = write_video(target, suffix, fps, frames(), count)
    finally:
        plan_r.close()
        sim_r.close()
    return Rendered(
        target, list(range(len(scenes.plan.waypoints))), frame_count, full_w + pad[1],
        height + pad[0], gl_backend(),
    )  # fmt: skip
