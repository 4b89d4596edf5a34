"""Tests of offscreen rendering: the storyboard and the videos, their errors, the commands.

The plan is point2d planned once with seed 0 (milliseconds). Every test that draws asks
for the `gl` fixture, which skips it, with the reason, where no OpenGL backend renders
(see `stratcli.gl.gl_backend`); the others run everywhere.
"""

from __future__ import annotations

import io
import json
import platform
import re
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner, Result

from stratcli import gl as gl_module
from stratcli.cli import app
from stratcli.errors import PlanError, StratError
from stratcli.plan import load_plan
from stratcli.render import (
    Camera,
    gl_backend,
    render_storyboard,
    render_video,
    storyboard_waypoints,
)
from stratcli.solve import plan_task

ROOT = Path(__file__).resolve().parents[1]
POINT2D = ROOT / "tasks" / "point2d.yaml"
ENV = {"COLUMNS": "400", "LINES": "200", "NO_COLOR": "1", "TERM": "dumb"}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


def flat(result: Result) -> str:
    return " ".join(_ANSI.sub("", result.output).split())


def invoke(*args: object) -> Result:
    return CliRunner(env=ENV).invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A solved point2d plan (seed 0) with its model beside it."""
    out = tmp_path_factory.mktemp("plan") / "plan.json"
    outcome = plan_task(POINT2D, seed=0, out=out, time_limit=10.0)
    assert outcome.result.solved
    return out


@pytest.fixture
def no_gl(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """A machine where neither EGL nor OSMesa renders."""
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(gl_module.platform, "system", lambda: "Linux")
    monkeypatch.setattr(gl_module, "_probe", lambda backend: f"no {backend} here")
    gl_module._choose_backend.cache_clear()
    yield
    gl_module._choose_backend.cache_clear()


def copy_plan(plan: Path, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    model = json.loads(plan.read_text())["model"]
    shutil.copy(plan.parent / model, folder / model)
    shutil.copy(plan, folder / plan.name)
    return folder / plan.name


# ---------------------------------------------------------------------------------------
# choosing the frames


def test_storyboard_waypoints_are_evenly_spaced_along_the_length() -> None:
    # targets 0, 5, 10: waypoint 3 (length 3) is the nearest to 5
    assert storyboard_waypoints([0, 1, 2, 3, 10], 3) == [0, 3, 4]
    assert storyboard_waypoints(np.linspace(0, 1, 11), 6) == [0, 2, 4, 6, 8, 10]


def test_storyboard_waypoints_never_repeat_and_keep_both_ends() -> None:
    assert storyboard_waypoints([0.0, 1.0], 6) == [0, 1]
    assert storyboard_waypoints([0.0], 6) == [0]
    assert storyboard_waypoints([0.0, 0.0, 0.0, 0.0, 0.0], 3) == [0, 2, 4]  # by index
    assert storyboard_waypoints([0.0, 1.0, 2.0], 1) == [2]  # one frame: where it ends


# ---------------------------------------------------------------------------------------
# the storyboard


def test_storyboard_writes_a_png_of_the_expected_size(plan: Path, gl: str, tmp_path: Path) -> None:
    from PIL import Image

    out = tmp_path / "figs" / "story.png"
    r = render_storyboard(plan, out, frames=4, width=160, height=120)
    data = out.read_bytes()
    assert data.startswith(PNG_MAGIC)
    img = np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))
    assert img.shape == (120, 4 * 160 + 3 * 4, 3)
    assert (r.path, r.frames, r.width, r.height, r.backend) == (out, 4, 4 * 160 + 12, 120, gl)
    waypoints = load_plan(plan).waypoints
    assert r.waypoints[0] == 0 and r.waypoints[-1] == len(waypoints) - 1
    assert r.waypoints == sorted(set(r.waypoints))
    frames = [img[:, i * 164 : i * 164 + 160] for i in range(4)]
    for frame in frames:
        assert frame.std() > 10  # a scene, not a blank frame
    assert any(np.abs(f.astype(int) - frames[0]).sum() > 0 for f in frames[1:])  # it moves


def test_storyboard_honours_an_explicit_camera(plan: Path, gl: str, tmp_path: Path) -> None:
    fitted = render_storyboard(plan, tmp_path / "a.png", frames=1, width=64, height=48)
    far = render_storyboard(
        plan, tmp_path / "b.png", frames=1, width=64, height=48,
        camera=Camera(azimuth=0.0, elevation=-90.0, distance=50.0),
    )  # fmt: skip
    assert (fitted.width, far.width) == (64, 64)
    assert (tmp_path / "a.png").read_bytes() != (tmp_path / "b.png").read_bytes()


def test_storyboard_larger_than_the_default_offscreen_buffer(
    plan: Path, gl: str, tmp_path: Path
) -> None:
    r = render_storyboard(plan, tmp_path / "big.png", frames=1, width=800, height=600)
    assert (r.width, r.height) == (800, 600)


def test_storyboard_of_a_plan_whose_model_is_gone(plan: Path, tmp_path: Path) -> None:
    moved = copy_plan(plan, tmp_path / "p")
    (moved.parent / json.loads(moved.read_text())["model"]).unlink()
    with pytest.raises(PlanError, match="does not exist"):
        render_storyboard(moved, tmp_path / "s.png")
    assert not (tmp_path / "s.png").exists()


def test_storyboard_of_a_plan_that_does_not_fit_its_model(plan: Path, tmp_path: Path) -> None:
    bad = copy_plan(plan, tmp_path / "p")
    data = json.loads(bad.read_text())
    data["waypoints"][3]["qpos"].append(0.0)
    bad.write_text(json.dumps(data))
    with pytest.raises(PlanError, match=r"'waypoints\[3\]\.qpos' has 3 values.*nq = 2"):
        render_storyboard(bad, tmp_path / "s.png")


def test_without_gl_the_error_says_what_to_install(no_gl: None) -> None:
    with pytest.raises(StratError) as info:
        gl_backend()
    text = str(info.value)
    assert text.startswith("cannot render offscreen: no OpenGL backend works here")
    assert "MUJOCO_GL=egl: no egl here" in text and "MUJOCO_GL=osmesa: no osmesa here" in text
    assert "libegl1" in text and "libosmesa6" in text


# ---------------------------------------------------------------------------------------
# videos


def test_gif_video(plan: Path, gl: str, tmp_path: Path) -> None:
    import imageio.v3 as iio

    out = tmp_path / "v" / "plan.gif"
    r = render_video(plan, out, fps=10, duration=0.5, width=64, height=48)
    data = out.read_bytes()
    assert data.startswith(b"GIF8")
    frames = iio.imread(out, index=None)
    assert frames.shape[1:3] == (48, 64) and len(frames) >= 2
    assert r.frames == 5 + 5  # 0.5 s at 10 fps, then the last waypoint held 0.5 s
    assert not [p for p in out.parent.iterdir() if p != out]  # no temporary file left


def test_mp4_video_of_odd_size_is_padded(plan: Path, gl: str, tmp_path: Path) -> None:
    pytest.importorskip("imageio_ffmpeg", reason="imageio-ffmpeg writes the MP4")
    import imageio.v3 as iio

    out = tmp_path / "plan.mp4"
    r = render_video(plan, out, fps=10, duration=0.5, width=65, height=49)
    assert out.stat().st_size > 0
    assert (r.width, r.height) == (66, 50)
    frames = iio.imread(out, index=None, plugin="FFMPEG")
    assert frames.shape[1:3] == (50, 66) and len(frames) == r.frames


def test_video_suffix_picks_the_format(plan: Path, tmp_path: Path) -> None:
    with pytest.raises(StratError, match=r"must end in \.mp4 or \.gif .* found '\.avi'"):
        render_video(plan, tmp_path / "plan.avi")
    with pytest.raises(StratError, match="found 'no suffix'"):
        render_video(plan, tmp_path / "plan")


# ---------------------------------------------------------------------------------------
# the commands


def test_render_help() -> None:
    result = invoke("render", "--help")
    assert result.exit_code == 0, result.output
    text = flat(result)
    for word in ("PLAN", "--storyboard", "--video", "--frames", "--fps", "--width", "--height",
                 "--azimuth", "--elevation", "--distance", ".mp4", ".gif"):  # fmt: skip
        assert word in text, word


def test_render_command_default_storyboard_and_video(plan: Path, gl: str, tmp_path: Path) -> None:
    moved = copy_plan(plan, tmp_path / "p")
    result = invoke("render", moved, "--frames", "3", "--width", "80", "--height", "60")
    assert result.exit_code == 0, result.output
    default = moved.with_name(f"{moved.stem}_storyboard.png")
    assert default.read_bytes().startswith(PNG_MAGIC)
    text = flat(result)
    assert f"wrote {default} (248x60 px, 3 frames at waypoints 0," in text and gl in text
    gif = tmp_path / "v.gif"
    result = invoke("render", moved, "--video", gif, "--fps", "5", "--duration", "0.4",
                    "--width", "40", "--height", "30")  # fmt: skip
    assert result.exit_code == 0, result.output
    assert gif.read_bytes().startswith(b"GIF8")
    assert f"wrote {gif} (40x30 px" in flat(result)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--frames", "0"], "--frames must be at least 1, found 0"),
        (["--width", "8"], "--width must be at least 16, found 8"),
        (["--fps", "0"], "--fps must be greater than 0, found 0"),
        (["--distance", "-1"], "--distance must be greater than 0 m, found -1 m"),
        (["--video", "out.webm"], "must end in .mp4 or .gif"),
    ],
)
def test_render_command_refuses_bad_options(
    plan: Path, tmp_path: Path, args: list[str], needle: str
) -> None:
    result = invoke("render", plan, *args)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    text = flat(result)
    assert text.startswith("error:") and needle in text


def test_render_command_output_is_a_folder(plan: Path, tmp_path: Path) -> None:
    result = invoke("render", plan, "--storyboard", tmp_path)
    assert result.exit_code == 2, result.output
    assert flat(result) == (
        f"error: --storyboard {tmp_path} is a folder; name a file: "
        f"{tmp_path / 'plan_storyboard.png'}"
    )
    result = invoke("render", plan, "--video", tmp_path)
    assert result.exit_code == 2 and "--video" in flat(result) and "plan.mp4" in flat(result)


def test_render_command_of_a_missing_plan(tmp_path: Path) -> None:
    result = invoke("render", tmp_path / "none.json")
    assert result.exit_code == 2, result.output
    assert flat(result).startswith("error: Plan file") and "does not exist" in flat(result)


def test_render_command_without_gl(plan: Path, tmp_path: Path, no_gl: None) -> None:
    result = invoke("render", plan, "--storyboard", tmp_path / "s.png")
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert flat(result).startswith("error: cannot render offscreen")
    assert not (tmp_path / "s.png").exists()


@pytest.mark.skipif(platform.system() != "Linux", reason="only Linux runs without a display")
def test_view_without_a_display_exits_2_with_a_message(
    plan: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    result = invoke("view", plan)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    out = _ANSI.sub("", result.output).strip()
    assert "\n\n" not in out  # one paragraph
    text = flat(result)
    assert text.startswith("error: strat view opens a window, and there is no display here")
    assert "strat render PLAN --storyboard" in text


def test_view_help() -> None:
    result = invoke("view", "--help")
    assert result.exit_code == 0, result.output
    text = flat(result)
    assert "PLAN" in text and "--duration" in text and "--loop" in text and "display" in text


# ---------------------------------------------------------------------------------------
# what a frame shows: the object in view, no sites, the caption above the scene

# A red block (the object) behind a tall grey slab (a "robot" arm) seen from -y, the view
# the default camera starts from; a green site above the block; a floor.
OCCLUDED = """
<mujoco>
  <visual><global fovy="45"/></visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="1 1 0.01" rgba="0.9 0.9 0.9 1"/>
    <body name="arm" pos="0 -0.12 0.3">
      <joint name="ax" type="slide" axis="1 0 0" range="-1 1"/>
      <geom name="arm" type="box" size="0.2 0.02 0.3" rgba="0.5 0.5 0.5 1"/>
    </body>
    <body name="block" pos="0 0 0.05">
      <joint name="bx" type="slide" axis="1 0 0" range="-1 1"/>
      <geom name="block" type="box" size="0.05 0.05 0.05" rgba="1 0 0 1"/>
      <site name="mount" pos="0 0 0.12" size="0.04" rgba="0 1 0 1"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def occluded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from test_check import make_plan, record, wp

    from stratcli.plan import GoalRecord, JointGoalRecord, save_plan

    folder = tmp_path_factory.mktemp("occluded")
    plan = make_plan(
        [wp([0.0, 0.0], [], "start"), wp([0.02, 0.02], [], "free")],
        [record(OCCLUDED, "push", "arm", "block", support=True)],
        GoalRecord(
            joints=[JointGoalRecord(joint="bx", qposadr=1, value=0.02, tol=0.01, angle=False)]
        ),
        passive_joints=["bx"],
    )
    path = folder / "plan.json"
    save_plan(plan, path, OCCLUDED)
    return path


def _frame(path: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def _red(img: np.ndarray) -> int:
    """Pixels of the red block (lit or shaded: red well above green and blue)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(np.count_nonzero((r > 80) & (r > 2 * g + 20) & (r > 2 * b + 20)))


def test_the_default_view_shows_an_object_the_robot_would_hide(
    occluded: Path, gl: str, tmp_path: Path
) -> None:
    hidden = render_storyboard(
        occluded, tmp_path / "side.png", frames=1, width=160, height=120, labels=False,
        camera=Camera(azimuth=90.0, elevation=-20.0),
    )  # fmt: skip
    chosen = render_storyboard(
        occluded, tmp_path / "auto.png", frames=1, width=160, height=120, labels=False
    )
    assert _red(_frame(hidden.path)) < 20  # behind the slab from the side
    assert _red(_frame(chosen.path)) > 100  # the chosen view sees it


def test_sites_are_not_drawn(occluded: Path, gl: str, tmp_path: Path) -> None:
    out = render_storyboard(
        occluded, tmp_path / "top.png", frames=1, width=160, height=120, labels=False,
        camera=Camera(azimuth=90.0, elevation=-89.0),
    )  # fmt: skip
    img = _frame(out.path)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    assert np.count_nonzero((g > 120) & (g > r + 60) & (g > b + 60)) == 0  # no green site
    assert _red(img) > 100  # the block under it is drawn


def test_the_caption_sits_above_the_scene(occluded: Path, gl: str, tmp_path: Path) -> None:
    out = render_storyboard(
        occluded, tmp_path / "label.png", frames=1, width=160, height=120,
        camera=Camera(azimuth=90.0, elevation=-89.0, distance=0.2),
    )  # fmt: skip
    img = _frame(out.path)
    assert img.shape[:2] == (120, 160)
    dark = np.all(img == 20, axis=2).mean(axis=1)  # per row, the share of caption-band pixels
    band = int(np.argmax(dark < 0.5))  # the first row of the scene
    assert band > 8 and dark[:band].min() >= 0.5
    assert _red(img[:band]) == 0  # the block, filling the view, is never under the caption
    assert _red(img[band:]) > 500
