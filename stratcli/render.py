"""Offscreen pictures of a plan with MuJoCo's renderer: a storyboard PNG and a video.

A plan is read as `strat check` reads it (`stratcli.check.plan_and_model`: the plan,
then the standalone MJCF saved beside it), posed waypoint by waypoint, and drawn by
`mujoco.Renderer` from one free camera. Rendering is headless: MuJoCo's OpenGL backend
is EGL where it works, else OSMesa (see `gl_backend`); without either a `StratError`
says what to install.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import io
import math
import os
import platform
import subprocess
import sys
import uuid
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from stratcli.check import plan_and_model
from stratcli.errors import PlanError, StratError
from stratcli.fileio import atomic_write_bytes
from stratcli.plan import Plan, plan_model_path

__all__ = [
    "VIDEO_SUFFIXES",
    "Camera",
    "Rendered",
    "gl_backend",
    "load_plan_model",
    "path_lengths",
    "storyboard_waypoints",
    "render_storyboard",
    "render_video",
    "view_plan",
]

VIDEO_SUFFIXES = (".mp4", ".gif")
_HEADLESS = ("egl", "osmesa")  # tried in this order when MUJOCO_GL is not set
_PROBE = (
    "import mujoco\n"
    "m = mujoco.MjModel.from_xml_string('<mujoco/>')\n"
    "r = mujoco.Renderer(m, 8, 8)\n"
    "r.render()\n"
    "r.close()\n"
)
_GAP = 4  # white pixels between storyboard frames
_HOLD_S = 0.5  # a video rests this long on the last waypoint [s]


@dataclass(frozen=True)
class Camera:
    """A free camera. Left as None, `lookat` and `distance` are fitted to the plan.

    Attributes:
        azimuth: Heading of the camera about the world z axis [deg]; 90 looks along +y.
        elevation: Angle above (positive) or below (negative) the horizon [deg].
        distance: From the camera to `lookat` [m]; None: the nearest at which every body
            the plan moves stays in view all along the path.
        lookat: The point looked at [m]; None: the middle of the box swept by the bodies
            the plan moves (the robot, the passive object) together with what their pairs
            touch near them (a floor, a wall, a table).
    """

    azimuth: float = 90.0
    elevation: float = -55.0
    distance: float | None = None
    lookat: tuple[float, float, float] | None = None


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


# --- OpenGL ---------------------------------------------------------------------------------


def _probe(backend: str) -> str | None:
    """None when a fresh Python renders with `backend`, else the last line of its error."""
    env = dict(os.environ, MUJOCO_GL=backend)
    env.pop("PYOPENGL_PLATFORM", None)  # mujoco.<backend> sets it to its own platform
    try:
        done = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
    except (OSError, subprocess.SubprocessError) as exc:
        return f"{type(exc).__name__}: {exc}"
    if done.returncode == 0:
        return None
    lines = [ln for ln in done.stderr.strip().splitlines() if ln.strip()]
    return lines[-1].strip() if lines else f"exit status {done.returncode}"


def _no_gl(tried: Sequence[tuple[str, str]]) -> StratError:
    reasons = "; ".join(f"MUJOCO_GL={b}: {why}" for b, why in tried)
    return StratError(
        f"cannot render offscreen: no OpenGL backend works here ({reasons}). Install EGL "
        "(Debian/Ubuntu: libegl1, with Mesa or a GPU driver) or OSMesa (libosmesa6), or set "
        "MUJOCO_GL to a backend that works on this machine; `strat report` leaves "
        "storyboards out without one"
    )


def gl_backend() -> str:
    """The OpenGL backend MuJoCo renders offscreen with in this process, chosen once.

    MUJOCO_GL, when set, is the user's choice and the only one tried. Otherwise EGL and
    then OSMesa are each tried in a short-lived Python (a backend cannot be tried and
    dropped in-process: PyOpenGL binds its platform on first import), and the first that
    renders is put into MUJOCO_GL and loaded here. Either way a tiny scene is rendered here
    before the backend is returned; the outcome, failure included, is kept for the life of
    the process.

    Returns:
        The backend's name, e.g. "egl".

    Raises:
        StratError: No backend renders; the message gives each backend's error.
    """
    backend, error = _choose_backend()
    if backend is None:
        raise StratError(error)
    return backend


@functools.cache
def _choose_backend() -> tuple[str | None, str]:
    """(backend, "") or (None, the message of the error `gl_backend` raises)."""
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not chosen and platform.system() != "Linux":
        chosen = "default"  # MuJoCo's own choice (CGL on macOS, WGL on Windows) is headless
    if chosen:
        try:
            if chosen in _HEADLESS:
                _load(chosen)  # in case MuJoCo was imported before MUJOCO_GL was set
            why = _render_here()
        except StratError as exc:
            why = str(exc)
        return (chosen, "") if why is None else (None, str(_no_gl([(chosen, why)])))
    tried = []
    for backend in _HEADLESS:
        why = _probe(backend)
        if why is None:
            os.environ["MUJOCO_GL"] = backend
            _load(backend)
            why = _render_here()
            if why is None:
                return backend, ""
        tried.append((backend, why))
    return None, str(_no_gl(tried))


def _render_here() -> str | None:
    """None when this process renders a tiny scene, else the error, on one line."""
    try:
        model = mujoco.MjModel.from_xml_string("<mujoco/>")
        with mujoco.Renderer(model, 8, 8) as renderer:
            renderer.render()
    except Exception as exc:  # GL failures arrive as many types (FatalError, GLError, ...)
        return f"{type(exc).__name__}: {' '.join(str(exc).split())}"
    return None


def _load(backend: str) -> None:
    """Make `mujoco.Renderer` create `backend`'s GL contexts from now on.

    MuJoCo picks its context class when it is first imported, from MUJOCO_GL; a process that
    imported it before MUJOCO_GL was set holds GLFW's, which needs a display. The
    renderer looks the class up on its `gl_context` module at each construction, so it is
    set there once.
    """
    ctx = getattr(sys.modules[mujoco.Renderer.__module__], "gl_context", None)
    current = getattr(ctx, "GLContext", None)
    if ctx is None or getattr(current, "__module__", "") == f"mujoco.{backend}":
        return
    try:
        ctx.GLContext = importlib.import_module(f"mujoco.{backend}").GLContext
    except (ImportError, AttributeError, OSError) as exc:
        raise StratError(
            f"cannot load MuJoCo's {backend} OpenGL backend in this process ({exc}); set "
            f"MUJOCO_GL={backend} before Python starts"
        ) from None


def _renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A renderer of `width` x `height` pixels, its offscreen buffer grown to fit."""
    backend = gl_backend()
    vis = model.vis.global_
    vis.offwidth = max(int(vis.offwidth), width)
    vis.offheight = max(int(vis.offheight), height)
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # GL failures arrive as many types (FatalError, GLError, ...)
        raise _no_gl([(backend, f"{type(exc).__name__}: {' '.join(str(exc).split())}")]) from None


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


# --- the camera -----------------------------------------------------------------------------


def _passive_bodies(plan: Plan, model: mujoco.MjModel) -> list[int]:
    bodies = []
    for name in plan.passive_joints:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j >= 0:
            bodies.append(int(model.jnt_bodyid[j]))
    return sorted(set(bodies))


def _pose(model: mujoco.MjModel, data: mujoco.MjData, qpos: Sequence[float] | np.ndarray) -> None:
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


def _shown_geoms(model: mujoco.MjModel, bodies: Sequence[int]) -> np.ndarray:
    """Geoms of `bodies` that the renderer draws: groups 0-2 (MuJoCo's default), not
    transparent, and not planes (which are infinite)."""
    keep = np.isin(model.geom_bodyid, bodies)
    keep &= model.geom_group < 3
    keep &= model.geom_rgba[:, 3] > 0
    keep &= model.geom_type != int(mujoco.mjtGeom.mjGEOM_PLANE)
    return np.flatnonzero(keep)


_SIGNS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])  # (8, 3)


def _corners(
    model: mujoco.MjModel, data: mujoco.MjData, poses: Sequence[Any], geoms: np.ndarray
) -> np.ndarray:
    """The world corners of each geom's bounding box at each pose: (P * G * 8, 3) [m]."""
    aabb = model.geom_aabb[geoms]  # (G, 6): centre and half sizes in the geom frame
    local = aabb[:, None, :3] + _SIGNS[None] * aabb[:, None, 3:]  # (G, 8, 3)
    out = []
    for wp in poses:
        _pose(model, data, wp.qpos)
        rot = data.geom_xmat[geoms].reshape(-1, 3, 3)  # (G, 3, 3)
        out.append(data.geom_xpos[geoms, None] + np.einsum("gij,gkj->gki", rot, local))
    return np.asarray(out).reshape(-1, 3)


def _fit(camera: Camera, plan: Plan, model: mujoco.MjModel, aspect: float) -> mujoco.MjvCamera:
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
    """
    cam = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(model, cam)
    cam.azimuth, cam.elevation = camera.azimuth, camera.elevation
    data = mujoco.MjData(model)
    step = max(1, len(plan.waypoints) // 50)  # 50 poses are plenty to bound the motion
    poses = [*plan.waypoints[::step], plan.waypoints[-1]]
    body_pos = []
    for wp in poses:
        _pose(model, data, wp.qpos)
        body_pos.append(data.xpos.copy())
    moving = np.flatnonzero(np.ptp(np.asarray(body_pos), axis=0).max(axis=1) > 1e-6)
    active = sorted({*_passive_bodies(plan, model), *(int(b) for b in moving)})
    still = sorted(set(_pair_bodies(plan, model)) - set(active))
    pts = _corners(model, data, poses, _shown_geoms(model, active))
    if still:
        near = _corners(model, data, poses[:1], _shown_geoms(model, still))
        if pts.size:  # cut to the moving box, grown by 30% of its size on each side
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            grow = 0.3 * np.maximum(hi - lo, 0.05 * float(model.stat.extent))
            near = np.clip(near, lo - grow, hi + grow)
        pts = np.concatenate([pts, near])
    if pts.size == 0:
        pts = _corners(model, data, poses[:1], _shown_geoms(model, list(range(model.nbody))))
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
    az, el = math.radians(camera.azimuth), math.radians(camera.elevation)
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


def _draw(renderer: mujoco.Renderer, data: mujoco.MjData, cam: mujoco.MjvCamera) -> np.ndarray:
    """An RGB frame (H, W, 3) with the empty background white rather than black.

    Pixels that no geom covers are found from a second, segmentation pass (object id -1):
    a model without a skybox would otherwise be drawn on black.
    """
    renderer.update_scene(data, camera=cam)
    rgb = renderer.render().copy()  # (H, W, 3) uint8
    renderer.enable_segmentation_rendering()
    try:
        renderer.update_scene(data, camera=cam)
        seg = renderer.render()  # (H, W, 2): object id and type; id -1 is the background
    finally:
        renderer.disable_segmentation_rendering()
    rgb[seg[..., 0] < 0] = 255
    return rgb


# --- frames ---------------------------------------------------------------------------------


def _font(height: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=max(10, height // 20))
    except TypeError:  # Pillow < 10.1 has one bitmap size
        return ImageFont.load_default()


def _label(frame: np.ndarray, text: str, font: Any) -> np.ndarray:
    """`frame` with `text` on a dark band in its top-left corner."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    left, top, right, bottom = draw.textbbox((6, 4), text, font=font)
    draw.rectangle((left - 4, top - 3, right + 4, bottom + 3), fill=(20, 20, 20))
    draw.text((6, 4), text, fill=(255, 255, 255), font=font)
    return np.asarray(img)


def _caption(plan: Plan, k: int) -> str:
    wp = plan.waypoints[k]
    return f"waypoint {k}/{len(plan.waypoints) - 1}  |A| = {len(wp.active)}  ({wp.move})"


def _check_size(width: int, height: int, frames: int | None = None) -> None:
    if width < 16 or height < 16:
        raise StratError(f"--width and --height must be at least 16 px, found {width}x{height}")
    if frames is not None and frames < 1:
        raise StratError(f"--frames must be at least 1, found {frames}")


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
        labels: Write the waypoint label on each frame.

    Returns:
        What was written.

    Raises:
        PlanError: The plan or its model cannot be read (see `load_plan_model`).
        StratError: Bad sizes, or no OpenGL backend renders here.
    """
    _check_size(width, height, frames)
    plan, model = load_plan_model(plan_path)
    picks = storyboard_waypoints(path_lengths(plan, model), frames)
    cam = _fit(camera or Camera(), plan, model, width / height)
    data = mujoco.MjData(model)
    font = _font(height)
    n = len(picks)
    sheet = np.full((height, n * width + (n - 1) * _GAP, 3), 255, dtype=np.uint8)
    renderer = _renderer(model, width, height)
    try:
        for i, k in enumerate(picks):
            _pose(model, data, plan.waypoints[k].qpos)
            img = _draw(renderer, data, cam)
            if labels:
                img = _label(img, _caption(plan, k), font)
            x = i * (width + _GAP)
            sheet[:, x : x + width] = img
    finally:
        renderer.close()
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(sheet).save(buf, format="PNG")
    out = Path(out_png)
    atomic_write_bytes(out, buf.getvalue())
    return Rendered(out, picks, n, sheet.shape[1], height, gl_backend())


def _samples(plan: Plan, model: mujoco.MjModel, count: int) -> Iterator[tuple[np.ndarray, int]]:
    """`count` configurations at constant speed along the path, with the waypoint each
    follows; the path between waypoints is the geodesic `mj_integratePos` steps along."""
    s = path_lengths(plan, model)
    q = [np.asarray(wp.qpos, dtype=float) for wp in plan.waypoints]
    dq = np.zeros(model.nv)
    for i in range(count):
        target = s[-1] * i / max(1, count - 1)
        k = min(int(np.searchsorted(s, target, side="right")) - 1, len(q) - 1)
        if k >= len(q) - 1 or s[k + 1] <= s[k]:
            yield q[k], k
            continue
        mujoco.mj_differentiatePos(model, dq, 1.0, q[k], q[k + 1])
        out = q[k].copy()
        mujoco.mj_integratePos(model, out, dq, (target - s[k]) / (s[k + 1] - s[k]))
        yield out, k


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
        labels: Write the waypoint label on each frame.

    Returns:
        What was written.

    Raises:
        PlanError: The plan or its model cannot be read (see `load_plan_model`).
        StratError: A suffix other than .mp4 or .gif, bad sizes or rates, no OpenGL
            backend, or no imageio-ffmpeg for an MP4.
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
    plan, model = load_plan_model(plan_path)
    cam = _fit(camera or Camera(), plan, model, width / height)
    data = mujoco.MjData(model)
    font = _font(height)
    count = max(2, round(duration * fps))
    hold = round(_HOLD_S * fps)
    pad = (height % 2, width % 2) if suffix == ".mp4" else (0, 0)
    renderer = _renderer(model, width, height)
    n = 0
    try:
        with _replacing(target) as tmp:
            writer = _video_writer(tmp, suffix, fps)
            try:
                for q, k in _samples(plan, model, count):
                    _pose(model, data, q)
                    img = _draw(renderer, data, cam)
                    if labels:
                        img = _label(img, _caption(plan, k), font)
                    if any(pad):
                        img = np.pad(img, ((0, pad[0]), (0, pad[1]), (0, 0)), mode="edge")
                    for _ in range(1 + (hold if n == count - 1 else 0)):
                        writer.append_data(img)
                    n += 1
            finally:
                writer.close()
    finally:
        renderer.close()
    frames = count + hold
    return Rendered(
        target, list(range(len(plan.waypoints))), frames, width + pad[1], height + pad[0],
        gl_backend(),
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
    _pose(model, data, plan.waypoints[0].qpos)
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
                    _pose(model, data, q)
                viewer.sync()
                time.sleep(1.0 / fps)
            time.sleep(1.0)
            if not loop:
                while viewer.is_running():
                    time.sleep(0.1)
                return
