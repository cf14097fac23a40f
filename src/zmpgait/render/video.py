"""Offscreen video of a trial, rendered in a child process.

MuJoCo picks its OpenGL backend when it is imported, so each backend is tried
in a fresh ``python -m zmpgait.render.worker`` process: EGL first, then OSMesa
(or only the one named by ``MUJOCO_GL``). If none works, :class:`VideoError`
names the system libraries each backend needs.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

BACKENDS: dict[str, str] = {
    "egl": "Debian packages libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0",
    "osmesa": "Debian package libosmesa6",
}


WORKER: list[str] = [sys.executable, "-m", "zmpgait.render.worker"]
"""Command of the child process that renders one job."""


class VideoError(RuntimeError):
    """Offscreen rendering or encoding failed."""


def render_video(scene_xml: str, t: NDArray, qpos: NDArray, path: str | Path,
                 fps: float = 30.0, width: int = 640, height: int = 480,
                 camera: str = "track") -> Path:
    """Render ``qpos`` samples at ``fps`` into an MP4 (H.264).

    Args:
        scene_xml: MJCF text of the world with the robot.
        t: sample times [s], ``(n,)``.
        qpos: generalised positions, ``(n, nq)``.
        path: output ``.mp4``.
        fps: video frame rate [Hz]; frames are the samples nearest each instant.
        width, height: frame size [px].
        camera: MJCF camera name.

    Raises:
        VideoError: no backend could render, or encoding failed.
    """
    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise VideoError(f"video file must end in .mp4, got {path.name!r}")
    frame_t = np.arange(t[0], t[-1], 1.0 / fps)
    idx = np.clip(np.searchsorted(t, frame_t), 0, len(t) - 1)
    wanted = os.environ.get("MUJOCO_GL", "").lower()
    backends = [wanted] if wanted in BACKENDS else list(BACKENDS)
    errors = []
    with tempfile.TemporaryDirectory() as tmp:
        job = Path(tmp) / "job.npz"
        np.savez(job, xml=np.array(scene_xml), qpos=qpos[idx], fps=fps, width=width,
                 height=height, camera=np.array(camera))
        for backend in backends:
            env = dict(os.environ, MUJOCO_GL=backend)
            if backend == "osmesa":
                env.setdefault("PYOPENGL_PLATFORM", "osmesa")
            elif backend == "egl":
                env.setdefault("PYOPENGL_PLATFORM", "egl")
            proc = subprocess.run(
                [*WORKER, str(job), str(path)],
                env=env, capture_output=True, text=True, check=False,
            )
            if proc.returncode == 0:
                return path
            last = (proc.stderr.strip().splitlines() or ["(no message)"])[-1]
            errors.append(f"{backend}: {last} (needs the {BACKENDS[backend]})")
    raise VideoError("offscreen rendering failed with every backend:\n  " + "\n  ".join(errors))
