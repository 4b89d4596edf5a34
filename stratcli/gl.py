"""Headless OpenGL for MuJoCo's renderer: the backend that works in this process, chosen
once, and renderers made with it.

MuJoCo's OpenGL backend is EGL where it works, else OSMesa (see `gl_backend`); without
either a `StratError` says what to install.
"""

from __future__ import annotations

import functools
import importlib
import os
import platform
import subprocess
import sys
from collections.abc import Sequence

import mujoco

from stratcli.errors import StratError

__all__ = ["gl_backend", "open_renderer"]

_HEADLESS = ("egl", "osmesa")  # tried in this order when MUJOCO_GL is not set
_PROBE = (
    "import mujoco\n"
    "m = mujoco.MjModel.from_xml_string('<mujoco/>')\n"
    "r = mujoco.Renderer(m, 8, 8)\n"
    "r.render()\n"
    "r.close()\n"
)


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


def open_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A renderer of `width` x `height` pixels, its offscreen buffer grown to fit."""
    backend = gl_backend()
    vis = model.vis.global_
    vis.offwidth = max(int(vis.offwidth), width)
    vis.offheight = max(int(vis.offheight), height)
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # GL failures arrive as many types (FatalError, GLError, ...)
        raise _no_gl([(backend, f"{type(exc).__name__}: {' '.join(str(exc).split())}")]) from None
