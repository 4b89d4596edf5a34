"""Pictures of a plan with MuJoCo's renderer: a storyboard PNG, a video, and the viewer.

A plan is read as `strat check` reads it (`stratcli.check.plan_and_model`: the plan,
then the standalone MJCF saved beside it), posed waypoint by waypoint, and drawn by
`mujoco.Renderer` from one free camera (`stratcli.camera`). Rendering is headless:
`stratcli.gl` picks the OpenGL backend (EGL where it works, else OSMesa); without either
a `StratError` says what to install. `view_plan` replays a plan in MuJoCo's interactive
viewer instead, which needs a display.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import platform
import uuid
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from stratcli.camera import Camera, fit_camera, pose
from stratcli.check import plan_and_model
from stratcli.errors import PlanError, StratError
from stratcli.fileio import atomic_write_bytes
from stratcli.gl import gl_backend, open_renderer
from stratcli.plan import Plan, plan_model_path
from stratcli.view import choose_view, scene_option

__all__ = [
    "VIDEO_SUFFIXES",
    "Camera",  # from stratcli.camera
    "Rendered",
    "gl_backend",  # from stratcli.gl
    "load_plan_model",
    "path_lengths",
    "storyboard_waypoints",
    "render_storyboard",
    "render_video",
    "view_plan",
]

VIDEO_SUFFIXES = (".mp4", ".gif")
_GAP = 4  # white pixels between storyboard frames
_HOLD_S = 0.5  # a video rests this long on the last waypoint [s]


@dataclass(frozen=True)
class Rendered:
    """What a render wrote.

    Attributes:
        path: The file written.
        waypoints: The waypoint each storyboard frame shows; for a video, every waypoint.
        frames: Frames in the file.
        width: Width of the image or video [px].
        height: Height of the image or video [px].
        backend: The OpenGL backend that drew it (egl, osmesa, ...).
    """

    path: Path
    waypoints: list[int]
    frames: int
    width: int
    height: int
    backend: str


# --- the plan and its model -----------------------------------------------------------------


def load_plan_model(path: str | os.PathLike[str]) -> tuple[Plan, mujoco.MjModel]:
    """A plan file and the model saved beside it, each waypoint checked against the model.

    Args:
        path: The plan file (JSON).

    Returns:
        The plan and its compiled model.

    Raises:
        PlanError: The plan cannot be read, its model file is missing or does not compile
            (a Franka plan needs the mesh files `strat plan` writes beside it), or a
            waypoint's qpos does not fit the model.
    """
    plan_path = Path(path)
    plan, model = plan_and_model(plan_path)
    if not plan.waypoints:
        raise PlanError(f"Plan {plan_path} has no waypoints to render.")
    for k, wp in enumerate(plan.waypoints):
        if len(wp.qpos) != model.nq:
            raise PlanError(
                f"Plan {plan_path}: 'waypoints[{k}].qpos' has {len(wp.qpos)} values, its "
                f"model {plan_model_path(plan, plan_path).name} has nq = {model.nq}."
            )
        if not all(math.isfinite(v) for v in wp.qpos):
            raise PlanError(f"Plan {plan_path}: 'waypoints[{k}].qpos' is not finite.")
    return plan, model


def path_lengths(plan: Plan, model: mujoco.MjModel) -> np.ndarray:
    """Cumulative tangent-space length of the path at each waypoint, 0 at the start.

    Steps are `mj_differentiatePos` between waypoints, so ball and free joints count by
    their rotation angle [mixed units: m and rad].

    Returns:
        (len(plan.waypoints),) lengths.
    """
    q = np.asarray([wp.qpos for wp in plan.waypoints], dtype=float)  # (K, nq)
    dq = np.zeros(model.nv)
    out = np.zeros(len(q))
    for k in range(1, len(q)):
        mujoco.mj_differentiatePos(model, dq, 1.0, q[k - 1], q[k])
        out[k] = out[k - 1] + float(np.linalg.norm(dq))
    return out


def storyboard_waypoints(lengths: Sequence[float] | np.ndarray, frames: int) -> list[int]:
    """The waypoints nearest to `frames` points evenly spaced along the path's length.

    The first and the last waypoint are always shown; a waypoint is never shown twice, so
    a short path gives fewer frames. A path that never moves is spaced by index.

    Args:
        lengths: Cumulative path length at each waypoint (see `path_lengths`).
        frames: Frames wanted, at least 1.

    Returns:
        Waypoint indices, increasing.
    """
    s = np.asarray(lengths, dtype=float)
    last = len(s) - 1
    if frames <= 1 or last <= 0:
        return [last] if frames <= 1 and last > 0 else [0]
    if s[-1] <= 0.0:
        picks = [round(j * last / (frames - 1)) for j in range(frames)]
    else:
        targets = np.linspace(0.0, s[-1], frames)
        picks = [int(np.argmin(np.abs(s - t))) for t in targets]
    picks[0], picks[-1] = 0, last
    return sorted(set(picks))


# --- frames ---------------------------------------------------------------------------------


def _draw(renderer: mujoco.Renderer, data: mujoco.MjData, cam: mujoco.MjvCamera) -> np.ndarray:
    """An RGB frame (H, W, 3) with the empty background white rather than black.

    Pixels that no geom covers are found from a second, segmentation pass (object id -1):
    a model without a skybox would otherwise be drawn on black.
    """
    opt = scene_option()
    renderer.update_scene(data, camera=cam, scene_option=opt)
    rgb = renderer.render().copy()  # (H, W, 3) uint8
    renderer.enable_segmentation_rendering()
    try:
        renderer.update_scene(data, camera=cam, scene_option=opt)
        seg = renderer.render()  # (H, W, 2): object id and type; id -1 is the background
    finally:
        renderer.disable_segmentation_rendering()
    rgb[seg[..., 0] < 0] = 255
    return rgb


def _font(height: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=max(10, height // 20))
    except TypeError:  # Pillow < 10.1 has one bitmap size
        return ImageFont.load_default()


def _band(font: Any, height: int) -> int:
    """The height of the caption band above a frame [px]: 0 (no caption) where it would
    take more than half of the frame's `height`."""
    from PIL import Image, ImageDraw

    _left, top, _right, bottom = ImageDraw.Draw(Image.new("RGB", (8, 8))).textbbox(
        (0, 0), "waypoint 0/0 |A| (make)", font=font
    )
    band = int(bottom - min(top, 0)) + 8
    return band if 2 * band <= height else 0


def _label(frame: np.ndarray, text: str, font: Any, band: int) -> np.ndarray:
    """`frame` below a dark band of `band` pixels that carries `text`: the caption never
    covers the scene."""
    from PIL import Image, ImageDraw

    h, w = frame.shape[:2]
    img = Image.new("RGB", (w, h + band), (20, 20, 20))
    img.paste(Image.fromarray(frame), (0, band))
    ImageDraw.Draw(img).text((6, 4), text, fill=(255, 255, 255), font=font)
    return np.asarray(img)


def _caption(plan: Plan, k: int) -> str:
    wp = plan.waypoints[k]
    return f"waypoint {k}/{len(plan.waypoints) - 1}  |A| = {len(wp.active)}  ({wp.move})"


def _check_size(width: int, height: int, frames: int | None = None) -> None:
    if width < 16 or height < 16:
        raise StratError(f"--width and --height must be at least 16 px, found {width}x{height}")
    if frames is not None and frames < 1:
        raise StratError(f"--frames must be at least 1, found {frames}")


def save_png(sheet: np.ndarray, out_png: str | os.PathLike[str]) -> Path:
    """Write an RGB image (H, W, 3) as a PNG, atomically (its folder is created)."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(sheet).save(buf, format="PNG")
    out = Path(out_png)
    atomic_write_bytes(out, buf.getvalue())
    return out


def video_target(
    out: str | os.PathLike[str], width: int, height: int, fps: float, duration: float
) -> tuple[Path, str]:
    """The video file and its suffix (.mp4 or .gif), with the sizes and rates checked.

    Raises:
        StratError: Another suffix, or bad sizes or rates.
    """
    target = Path(out)
    suffix = target.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise StratError(
            f"the video {target} must end in {' or '.join(VIDEO_SUFFIXES)} (the suffix picks "
            f"the format), found {suffix or 'no suffix'!r}"
        )
    _check_size(width, height)
    if not fps > 0 or not duration > 0:
        raise StratError(f"--fps and --duration must be positive, found {fps:g} and {duration:g}")
    return target, suffix


def write_video(
    target: Path, suffix: str, fps: float, frames: Iterator[np.ndarray], count: int
) -> tuple[int, tuple[int, int]]:
    """Write `count` frames to the video `target` (replaced only once it is complete),
    the last one held for `_HOLD_S`; an MP4's frames are padded by a pixel to even sizes.

    Returns:
        The frames written, and the padding (rows, columns) added to each.
    """
    hold = round(_HOLD_S * fps)
    pad = (0, 0)
    with _replacing(target) as tmp:
        writer = _video_writer(tmp, suffix, fps)
        try:
            for n, img in enumerate(frames):
                if suffix == ".mp4":
                    pad = (img.shape[0] % 2, img.shape[1] % 2)
                if any(pad):
                    img = np.pad(img, ((0, pad[0]), (0, pad[1]), (0, 0)), mode="edge")
                for _ in range(1 + (hold if n == count - 1 else 0)):
                    writer.append_data(img)
        finally:
            writer.close()
    return count + hold, pad


def render_storyboard(
    plan_path: str | os.PathLike[str],
    out_png: str | os.PathLike[str],
    *,
    frames: int = 6,
    width: int = 480,
    height: int = 360,
    camera: Camera | None = None,
    labels: bool = True,
) -> Rendered:
    """Draw a plan as the paper's Figure 1 does: frames along its path, side by side.

    The frames show the waypoints nearest to evenly spaced points of the path's length
    (see `storyboard_waypoints`), all from one camera, each labelled with its waypoint
    index, |A| and the move that reached it. The PNG is `n * width + (n - 1) * 4` by
    `height` pixels for `n` frames.

    Args:
        plan_path: A plan file written by `strat plan` or `strat bench`.
        out_png: The PNG to write (atomically; its folder is created).
        frames: Frames wanted; a path with fewer waypoints gives fewer.
        width: Width of one frame [px].
        height: Height of one frame [px].
        camera: The camera (default: `Camera()`, fitted to the plan).
        labels: Write the waypoint label in a band above each frame (none where the band
            would take more than half of a frame).

    Returns:
        What was written.

    Raises:
        PlanError: The plan or its model cannot be read (see `load_plan_model`).
        StratError: Bad sizes, or no OpenGL backend renders here.
    """
    _check_size(width, height, frames)
    plan, model = load_plan_model(plan_path)
    picks = storyboard_waypoints(path_lengths(plan, model), frames)
    font = _font(height)
    band = _band(font, height) if labels else 0
    aspect = width / (height - band)
    cam = fit_camera(choose_view(camera or Camera(), plan, model, aspect), plan, model, aspect)
    data = mujoco.MjData(model)
    n = len(picks)
    sheet = np.full((height, n * width + (n - 1) * _GAP, 3), 255, dtype=np.uint8)
    renderer = open_renderer(model, width, height - band)
    try:
        for i, k in enumerate(picks):
            pose(model, data, plan.waypoints[k].qpos)
            img = _draw(renderer, data, cam)
            if band:
                img = _label(img, _caption(plan, k), font, band)
            x = i * (width + _GAP)
            sheet[:, x : x + width] = img
    finally:
        renderer.close()
    out = save_png(sheet, out_png)
    return Rendered(out, picks, n, sheet.shape[1], height, gl_backend())


def stations(plan: Plan, model: mujoco.MjModel, count: int) -> Iterator[tuple[int, float]]:
    """`count` points at constant speed along the path: the waypoint each follows, and how
    far it is from there to the next one (0 to 1)."""
    s = path_lengths(plan, model)
    last = len(plan.waypoints) - 1
    for i in range(count):
        target = s[-1] * i / max(1, count - 1)
        k = min(int(np.searchsorted(s, target, side="right")) - 1, last)
        if k >= last or s[k + 1] <= s[k]:
            yield k, 0.0
        else:
            yield k, float((target - s[k]) / (s[k + 1] - s[k]))


def between(model: mujoco.MjModel, a: np.ndarray, b: np.ndarray, f: float) -> np.ndarray:
    """The configuration a fraction `f` of the way from `a` to `b`, along the geodesic
    `mj_integratePos` steps along."""
    if f <= 0.0:
        return np.asarray(a, dtype=float).copy()
    dq = np.zeros(model.nv)
    mujoco.mj_differentiatePos(model, dq, 1.0, a, b)
    out = np.asarray(a, dtype=float).copy()
    mujoco.mj_integratePos(model, out, dq, f)
    return out


def _samples(plan: Plan, model: mujoco.MjModel, count: int) -> Iterator[tuple[np.ndarray, int]]:
    """`count` configurations at constant speed along the path, with the waypoint each
    follows; the path between waypoints is the geodesic `mj_integratePos` steps along."""
    q = [np.asarray(wp.qpos, dtype=float) for wp in plan.waypoints]
    for k, f in stations(plan, model, count):
        yield (between(model, q[k], q[k + 1], f) if f > 0.0 else q[k]), k


@contextlib.contextmanager
def _replacing(target: Path) -> Iterator[Path]:
    """A temporary file beside `target` that replaces it when the block succeeds.

    Its name keeps the target's suffix, which the video writers read; the writer creates
    it, so it gets the usual file mode.
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.stem}.{os.getpid()}.{uuid.uuid4().hex[:8]}{target.suffix}")
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _video_writer(path: Path, suffix: str, fps: float) -> Any:
    import imageio.v2 as iio

    if suffix == ".gif":
        # GIF frame times are whole centiseconds; Pillow takes them in milliseconds
        return iio.get_writer(path, format="GIF", mode="I", duration=1000.0 / fps, loop=0)
    try:
        import imageio_ffmpeg  # noqa: F401 - imageio's FFMPEG format needs it
    except ImportError:
        raise StratError(
            "writing an MP4 needs imageio-ffmpeg, which is not installed: pip install "
            "imageio-ffmpeg (or write a GIF: --video out.gif)"
        ) from None
    # the frames are padded to even sizes, which is all H.264 in yuv420p asks for
    return iio.get_writer(
        path, format="FFMPEG", mode="I", fps=fps, codec="libx264", quality=7,
        macro_block_size=2, pixelformat="yuv420p",
    )  # fmt: skip


def render_video(
    plan_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    fps: float = 30.0,
    duration: float = 6.0,
    width: int = 480,
    height: int = 360,
    camera: Camera | None = None,
    labels: bool = True,
) -> Rendered:
    """Play a whole plan at constant speed along its path as an MP4 or a GIF.

    The format follows the suffix of `out` (.mp4 through imageio-ffmpeg, .gif through
    Pillow). The path takes `duration` seconds, then the last waypoint is held for half
    a second. Each frame is labelled with the waypoint it has passed and that waypoint's
    |A|. An MP4 of odd size is padded by one pixel to an even one.

    Args:
        plan_path: A plan file written by `strat plan` or `strat bench`.
        out: The video to write (replaced only once it is complete).
        fps: Frames per second.
        duration: Time the path takes [s].
        width: Frame width [px].
        height: Frame height [px].
        camera: The camera (default: `Camera()`, fitted to the plan).
        labels: Write the waypoint label in a band above each frame (none where the band
            would take more than half of a frame).

    Returns:
        What was written.

    Raises:
        PlanError: The plan or its model cannot be read (see `load_plan_model`).
        StratError: A suffix other than .mp4 or .gif, bad sizes or rates, no OpenGL
            backend, or no imageio-ffmpeg for an MP4.
    """
    target, suffix = video_target(out, width, height, fps, duration)
    plan, model = load_plan_model(plan_path)
    font = _font(height)
    band = _band(font, height) if labels else 0
    aspect = width / (height - band)
    cam = fit_camera(choose_view(camera or Camera(), plan, model, aspect), plan, model, aspect)
    data = mujoco.MjData(model)
    count = max(2, round(duration * fps))
    renderer = open_renderer(model, width, height - band)

    def frames() -> Iterator[np.ndarray]:
        for q, k in _samples(plan, model, count):
            pose(model, data, q)
            img = _draw(renderer, data, cam)
            yield _label(img, _caption(plan, k), font, band) if band else img

    try:
        frame_count, pad = write_video(target, suffix, fps, frames(), count)
    finally:
        renderer.close()
    return Rendered(
        target, list(range(len(plan.waypoints))), frame_count, width + pad[1],
        height + pad[0], gl_backend(),
    )  # fmt: skip


# --- the interactive viewer -----------------------------------------------------------------


def _display() -> bool:
    if platform.system() != "Linux":
        return True  # macOS and Windows always have a window system
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def view_plan(
    plan_path: str | os.PathLike[str], *, duration: float = 6.0, loop: bool = True
) -> None:
    """Replay a plan in MuJoCo's interactive viewer until its window is closed.

    The path plays at constant speed along its length in `duration` seconds, rests on
    the last waypoint for a second, and starts again when `loop`.

    Args:
        plan_path: A plan file written by `strat plan` or `strat bench`.
        duration: Time one playthrough takes [s].
        loop: Play again after the end, until the window is closed.

    Raises:
        PlanError: The plan or its model cannot be read.
        StratError: There is no display, or the viewer cannot open a window.
    """
    if not duration > 0:
        raise StratError(f"--duration must be positive, found {duration:g}")
    if not _display():
        raise StratError(
            "strat view opens a window, and there is no display here (neither DISPLAY nor "
            "WAYLAND_DISPLAY is set): run it on a desktop, or over `ssh -X`, or draw the plan "
            "headless with `strat render PLAN --storyboard out.png` or `--video out.mp4`"
        )
    plan, model = load_plan_model(plan_path)
    import time

    import mujoco.viewer

    fps = 60.0
    count = max(2, round(duration * fps))
    data = mujoco.MjData(model)
    pose(model, data, plan.waypoints[0].qpos)
    try:
        handle = mujoco.viewer.launch_passive(model, data)
    except Exception as exc:  # no GLFW, no GL, or macOS outside mjpython
        raise StratError(
            f"MuJoCo's viewer cannot open a window: {' '.join(str(exc).split())} (on macOS "
            "run it with `mjpython -m stratcli.cli view PLAN`)"
        ) from None
    with handle as viewer:
        while viewer.is_running():
            for q, _ in _samples(plan, model, count):
                if not viewer.is_running():
                    return
                with viewer.lock():
                    pose(model, data, q)
                viewer.sync()
                time.sleep(1.0 / fps)
            time.sleep(1.0)
            if not loop:
                while viewer.is_running():
                    time.sleep(0.1)
                return
