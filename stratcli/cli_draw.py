"""The `strat` commands that draw a plan: `walk` (the walk over strata), `render` (a
storyboard and a video, offscreen) and `view` (MuJoCo's interactive viewer).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from stratcli.cli_shared import console, fail, require
from stratcli.errors import StratError


def walk(
    plan_file: Annotated[
        Path, typer.Argument(metavar="PLAN", help="plan JSON written by `strat plan`")
    ],
    out: Annotated[
        Path | None, typer.Option(help="PNG to write (default <plan stem>_walk.png beside it)")
    ] = None,
) -> None:
    """Draw a plan as a walk over strata: |A| against path length, makes and breaks marked."""
    from stratcli.figures import plot_walk
    from stratcli.fileio import check_writable

    name = f"{plan_file.stem}_walk.png"
    target = out if out is not None else plan_file.with_name(name)
    if target.is_dir():
        fail(StratError(f"--out {target} is a folder; name a PNG file, e.g. {target / name}"))
    try:
        check_writable(target, what="figure file")
        written = plot_walk(plan_file, target)
    except (StratError, OSError) as exc:
        fail(exc)
        return
    console.print("wrote " + ", ".join(str(p) for p in written))


def render(
    plan_file: Annotated[
        Path, typer.Argument(metavar="PLAN", help="plan JSON written by `strat plan`")
    ],
    storyboard: Annotated[
        Path | None,
        typer.Option(
            help="PNG of --frames frames along the path, side by side (default "
            "<plan stem>_storyboard.png beside the plan, unless --video is given)"
        ),
    ] = None,
    video: Annotated[
        Path | None,
        typer.Option(help="video of the whole path; the suffix picks the format: .mp4 or .gif"),
    ] = None,
    frames: Annotated[
        int, typer.Option(help="storyboard frames, at waypoints evenly spaced along the path")
    ] = 6,
    fps: Annotated[float, typer.Option(help="video frames per second")] = 30.0,
    duration: Annotated[float, typer.Option(help="time the path takes in the video [s]")] = 6.0,
    width: Annotated[int, typer.Option(help="width of one frame [px]")] = 480,
    height: Annotated[int, typer.Option(help="height of one frame [px]")] = 360,
    azimuth: Annotated[
        float | None,
        typer.Option(
            help="camera heading about the world z axis [deg]; 90 looks along +y (default: "
            "the first of a few views that shows the object unhidden by the robot)"
        ),
    ] = None,
    elevation: Annotated[
        float | None,
        typer.Option(
            help="camera angle above the horizon [deg]; -90 looks straight down (default: "
            "chosen with the azimuth; -55 where only the azimuth is given)"
        ),
    ] = None,
    distance: Annotated[
        float | None,
        typer.Option(
            help="camera distance from the scene centre [m] (default: the nearest that keeps "
            "every moving body in view)"
        ),
    ] = None,
) -> None:
    """Draw a plan offscreen with MuJoCo's renderer: a storyboard PNG and/or a video.

    The storyboard is the paper's Figure 1: frames along the path, each labelled with its
    waypoint, |A| and the move that reached it. The video plays the whole path at constant
    speed. Works headless (MUJOCO_GL=egl, else osmesa); exits 2 with what to install when
    no OpenGL backend works, or when the plan's model cannot be loaded.
    """
    from stratcli.camera import Camera
    from stratcli.fileio import check_writable
    from stratcli.render import render_storyboard, render_video

    require("--frames", frames, least=1)
    require("--fps", fps, least=0, strict=True)
    require("--duration", duration, least=0, strict=True, unit=" s")
    require("--width", width, least=16)
    require("--height", height, least=16)
    require("--distance", distance, least=0, strict=True, unit=" m")
    if storyboard is None and video is None:
        storyboard = plan_file.with_name(f"{plan_file.stem}_storyboard.png")
    camera = Camera(azimuth=azimuth, elevation=elevation, distance=distance)
    for option, target, example in (
        ("--storyboard", storyboard, f"{plan_file.stem}_storyboard.png"),
        ("--video", video, f"{plan_file.stem}.mp4"),
    ):
        if target is not None and target.is_dir():
            fail(StratError(f"{option} {target} is a folder; name a file: {target / example}"))
    try:
        done = []
        for target, what in ((storyboard, "storyboard"), (video, "video")):
            if target is not None:
                check_writable(target, what=f"{what} file")
        if storyboard is not None:
            done.append(
                render_storyboard(
                    plan_file,
                    storyboard,
                    frames=frames,
                    width=width,
                    height=height,
                    camera=camera,
                )
            )
        if video is not None:
            done.append(
                render_video(
                    plan_file,
                    video,
                    fps=fps,
                    duration=duration,
                    width=width,
                    height=height,
                    camera=camera,
                )
            )
    except (StratError, OSError) as exc:
        fail(exc)
        return
    for r in done:
        what = (
            f"{r.frames} frames at waypoints {', '.join(map(str, r.waypoints))}"
            if r.path.suffix.lower() == ".png"
            else f"{r.frames} frames at {fps:g} fps"
        )
        console.print(
            f"wrote {escape(str(r.path))} ({r.width}x{r.height} px, {what}; {r.backend})",
            highlight=False,
        )


def view(
    plan_file: Annotated[
        Path, typer.Argument(metavar="PLAN", help="plan JSON written by `strat plan`")
    ],
    duration: Annotated[float, typer.Option(help="time one playthrough takes [s]")] = 6.0,
    loop: Annotated[
        bool, typer.Option(help="play again after the end, until the window is closed")
    ] = True,
) -> None:
    """Replay a plan in MuJoCo's interactive viewer (needs a display).

    The path plays at constant speed; drag to turn the camera, close the window to stop.
    Without a display this exits 2: use `strat render` to draw the plan headless.
    """
    from stratcli.render import view_plan

    require("--duration", duration, least=0, strict=True, unit=" s")
    try:
        view_plan(plan_file, duration=duration, loop=loop)
    except StratError as exc:
        fail(exc)
