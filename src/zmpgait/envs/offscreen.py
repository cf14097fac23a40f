"""The env's offscreen renderer, on the OpenGL backend the videos would use.

MuJoCo binds its OpenGL backend when ``mujoco`` is imported, from ``MUJOCO_GL``
(unset: GLFW, which needs a display), and ``mujoco.Renderer`` opens a context of
that backend when it is made. The videos (:mod:`zmpgait.outputs.render.video`)
never rely on that default: they try the backends of
:func:`~zmpgait.outputs.render.video.backend_order` (the one ``MUJOCO_GL`` names
if it is ``egl`` or ``osmesa``, else EGL, then OSMesa), each in a fresh process.

:func:`make_renderer` follows the same order in the env's own process, where
``mujoco`` is already imported: a backend MuJoCo bound at import is used as
is; another is first checked in a short child process (once per process and
backend: a failed context in this process could leave OpenGL half set up),
then its context class is the one ``mujoco.Renderer`` opens, for that one
renderer. A ``MUJOCO_GL`` naming another backend (``glfw``, ``glx``) is the
user's choice and MuJoCo's own renderer is used.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
import threading

import mujoco

__all__ = ["make_renderer"]

_PROBE = ("import mujoco\n"
          "mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 16, 16).close()\n")
_LOCK = threading.Lock()


@functools.cache
def probe(backend: str) -> str | None:
    """None if a fresh process opens a 16x16 ``backend`` context, else why not (one line).

    The child's environment is the video worker's: ``MUJOCO_GL=backend`` and,
    unless already set, ``PYOPENGL_PLATFORM=backend``. Cached per process.
    """
    env = dict(os.environ, MUJOCO_GL=backend)
    env.setdefault("PYOPENGL_PLATFORM", backend)
    try:
        out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                             text=True, timeout=60, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"{type(exc).__name__}: {exc}"
    if out.returncode == 0:
        return None
    lines = [s.strip() for s in out.stderr.splitlines() if s.strip()]
    return lines[-1] if lines else f"exit code {out.returncode}"


def _context_class(backend: str) -> type:
    # Importing the backend sets PYOPENGL_PLATFORM when unset; PyOpenGL has read it
    # by then, so it is put back, leaving child processes (the videos') unaffected.
    saved = os.environ.get("PYOPENGL_PLATFORM")
    try:
        if backend == "egl":
            from mujoco.egl import GLContext
        else:
            from mujoco.osmesa import GLContext
    finally:
        if saved is None:
            os.environ.pop("PYOPENGL_PLATFORM", None)
    return GLContext


def _bound_backend() -> str:
    """The backend MuJoCo bound at import (``glfw``, ``egl``, ``osmesa``, ...)."""
    from mujoco.rendering.classic import gl_context

    cls = getattr(gl_context, "GLContext", None)
    return getattr(cls, "__module__", "").rpartition(".")[2]


def make_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` of ``model`` on the backend the videos would use.

    Raises:
        RuntimeError: no backend opens a context; the message names each
            backend's error and the system packages it needs.
    """
    from mujoco.rendering.classic import gl_context

    from zmpgait.outputs.render.video import BACKENDS, backend_order

    wanted = os.environ.get("MUJOCO_GL", "").lower()
    errors: list[str] = []
    if wanted and wanted not in BACKENDS:  # the user's own choice: MuJoCo's renderer
        try:
            return mujoco.Renderer(model, height=height, width=width)
        except Exception as exc:
            errors.append(f"MUJOCO_GL={wanted}: {type(exc).__name__}: {exc}")
    else:
        bound = _bound_backend()
        for backend in backend_order():
            needs = f"(needs the {BACKENDS[backend]})"
            if backend == bound:  # MUJOCO_GL named it when mujoco was imported
                try:
                    return mujoco.Renderer(model, height=height, width=width)
                except Exception as exc:
                    errors.append(f"{backend}: {type(exc).__name__}: {exc} {needs}")
                continue
            why = probe(backend)
            if why is not None:
                errors.append(f"{backend}: {why} {needs}")
                continue
            with _LOCK:
                saved = gl_context.GLContext
                try:
                    gl_context.GLContext = _context_class(backend)
                    return mujoco.Renderer(model, height=height, width=width)
                except Exception as exc:
                    errors.append(f"{backend}: {type(exc).__name__}: {exc} {needs}")
                finally:
                    gl_context.GLContext = saved
    raise RuntimeError(
        "offscreen rendering is not available: " + "; ".join(errors)
        + ". Install a backend's packages, set MUJOCO_GL=egl or osmesa, or use "
        "render_mode=None.")
