"""Offscreen video of a trial, rendered in a child process.

MuJoCo picks its OpenGL backend when it is imported, so each backend is tried
in a fresh ``python -m zmpgait.outputs.render.worker`` process: EGL first, then OSMesa
(or only the one named by ``MUJOCO_GL``). If none works, :class:`VideoError`
names the system libraries each backend needs.

:func:`start_video` checks the output file's folder, starts the child and
returns at once with a :class:`VideoJob`, so the caller can go on working
while the video renders and encodes; :meth:`VideoJob.wait` returns the path
or raises :class:`VideoError`. :func:`render_video` is the two in one. Each
frame carries the trial time and the trunk's speed over the last
:data:`SPEED_WINDOW` (:mod:`zmpgait.outputs.render.overlay`); the render settings are
:mod:`zmpgait.outputs.render.look`'s.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from zmpgait.errors import ParameterError, ZmpgaitError
from zmpgait.outputs.render.worker import BAD_SCENE, CANNOT_WRITE, ENCODING_FAILED

if TYPE_CHECKING:
    from zmpgait.experiments.walk import WalkResult
    from zmpgait.sim.world import World

BACKENDS: dict[str, str] = {
    "egl": "Debian packages libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0",
    "osmesa": "Debian package libosmesa6",
}


def backend_order() -> list[str]:
    """The offscreen OpenGL backends to try, in order: the one ``MUJOCO_GL``
    names if it is one of :data:`BACKENDS`, else all of them (EGL first)."""
    wanted = os.environ.get("MUJOCO_GL", "").lower()
    return [wanted] if wanted in BACKENDS else list(BACKENDS)


WORKER: list[str] = [sys.executable, "-m", "zmpgait.outputs.render.worker"]
"""Command of the child process that renders one job."""

STOP_SIGNUMS = (int(signal.SIGHUP), int(signal.SIGINT), int(signal.SIGTERM))
"""SIGHUP, SIGINT, SIGTERM: a render child that exits 128 + one of them was stopped."""

SPEED_WINDOW = 0.5
"""The overlay's speed is the trunk's x displacement over this many seconds [s]."""


class VideoError(ZmpgaitError, RuntimeError):
    """Offscreen rendering or encoding failed, or the video file cannot be written."""


def check_video_path(path: str | Path) -> Path:
    """``path`` as a Path if an MP4 can be written there, before any work is done.

    Raises:
        VideoError: not ``.mp4``, its folder is missing, not a folder or not
            writable, or ``path`` is a folder; the message names the folder.
    """
    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise VideoError(f"video file must end in .mp4, got {path.name!r}")
    folder = path.parent
    if not folder.exists():
        raise VideoError(f"cannot write {path}: folder {folder} does not exist")
    if not folder.is_dir():
        raise VideoError(f"cannot write {path}: {folder} is not a folder")
    if path.is_symlink():
        raise VideoError(f"{path} is a symbolic link; zmpgait does not write through links")
    if path.is_dir():
        raise VideoError(f"cannot write {path}: it is a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise VideoError(f"cannot write {path}: folder {folder} is not writable")
    return path


def frame_samples(t: NDArray, fps: float) -> tuple[NDArray, NDArray]:
    """``(frame times [s], sample index of each frame)``: the sample at or after each instant."""
    t = np.asarray(t, float)
    frame_t = np.arange(t[0], t[-1], 1.0 / fps)
    if frame_t.size == 0:
        frame_t = t[:1]
    idx = np.clip(np.searchsorted(t, frame_t), 0, len(t) - 1)
    return frame_t, idx


def trunk_speed(t: NDArray, x: NDArray, at: NDArray, window: float = SPEED_WINDOW) -> NDArray:
    """Mean speed [mm/s] of ``x`` [m] over the ``window`` [s] before each time in ``at``.

    Near the start the window is what there is of it (0 at the first sample).
    """
    t, x, at = (np.asarray(a, float) for a in (t, x, at))
    start = np.maximum(at - window, t[0])
    span = at - start
    dx = np.interp(at, t, x) - np.interp(start, t, x)
    return np.where(span > 0, 1000.0 * dx / np.where(span > 0, span, 1.0), 0.0)


class VideoJob:
    """A video rendering in a child process (:func:`start_video`); :meth:`wait` for it.

    Attributes:
        path: the MP4 being written.
        frames: number of frames it will have.
    """

    def __init__(self, path: Path, job: Path, tmp: tempfile.TemporaryDirectory,
                 backends: list[str], frames: int, progress: bool) -> None:
        self.path = path
        self.frames = frames
        self._job, self._tmp, self._backends = job, tmp, backends
        self._progress = progress
        self._done_frames = 0
        self._proc: subprocess.Popen | None = None
        self._lock = threading.Lock()
        self._cancelled = False
        self._error: VideoError | None = None
        # not a daemon: an unawaited video still finishes before the interpreter exits
        self._thread = threading.Thread(target=self._run, name=f"video {path.name}")
        self._thread.start()

    @property
    def frames_done(self) -> int:
        """Frames rendered and encoded so far."""
        return self._done_frames

    def done(self) -> bool:
        """Whether the job has ended (written, failed or cancelled)."""
        return not self._thread.is_alive()

    def wait(self, timeout: float | None = None) -> Path:
        """Block until the video is written; return its path.

        Raises:
            VideoError: rendering or encoding failed, or the job was cancelled.
            TimeoutError: still running after ``timeout`` seconds.
        """
        try:
            self._thread.join(timeout)
        except BaseException:  # Ctrl-C or a stop signal: the video stops with the caller
            self.cancel()
            raise
        if self._thread.is_alive():
            raise TimeoutError(f"video {self.path} still rendering after {timeout} s")
        if self._error is not None:
            raise self._error
        return self.path

    def cancel(self) -> None:
        """Stop rendering (the partial file is removed); :meth:`wait` then raises VideoError."""
        with self._lock:
            self._cancelled = True
            if self._proc is not None and self._proc.poll() is None:
                self._proc.terminate()

    def __repr__(self) -> str:
        state = "done" if self.done() else f"{self._done_frames}/{self.frames} frames"
        return f"VideoJob({str(self.path)!r}, {state})"

    # -- the thread ---------------------------------------------------------
    def _run(self) -> None:
        bar = None
        try:
            if self._progress:
                from zmpgait.io.progress import bar as make_bar

                bar = make_bar(self.frames, f"video {self.path.name}", unit="frame")
            self._try_backends(bar)
        except VideoError as exc:
            self._error = exc
        except Exception as exc:  # spawning the child failed: say so, do not hang the caller
            self._error = VideoError(f"rendering {self.path} failed: "
                                     f"{type(exc).__name__}: {exc}")
        finally:
            if bar is not None:
                bar.close()
            self._tmp.cleanup()

    def _try_backends(self, bar) -> None:
        errors = []
        for backend in self._backends:
            env = dict(os.environ, MUJOCO_GL=backend)
            env.setdefault("PYOPENGL_PLATFORM", backend)
            rc, last = self._run_worker(env, Path(self._tmp.name) / f"{backend}.err", bar)
            if rc == 0:
                return
            if self._cancelled:
                raise VideoError(f"rendering {self.path} was cancelled")
            if rc < 0 or rc - 128 in STOP_SIGNUMS:  # a stop of the process group
                raise VideoError(f"rendering {self.path} was stopped by a signal")
            if rc in (CANNOT_WRITE, ENCODING_FAILED, BAD_SCENE):  # no backend does better
                raise VideoError(last)
            errors.append(f"{backend}: {last} (needs the {BACKENDS[backend]})")
            self._done_frames = 0
            if bar is not None:
                bar.reset(total=self.frames)
        raise VideoError("offscreen rendering failed with every backend:\n  "
                         + "\n  ".join(errors))

    def _run_worker(self, env: dict[str, str], err_path: Path, bar) -> tuple[int, str]:
        """Run one child to its end: ``(exit code, last stderr line)``."""
        with self._lock:
            if self._cancelled:
                raise VideoError(f"rendering {self.path} was cancelled")
            with err_path.open("w") as err:
                proc = subprocess.Popen(
                    [*WORKER, str(self._job), str(self.path)], env=env, text=True,
                    stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=err)
            self._proc = proc
        assert proc.stdout is not None
        for line in proc.stdout:  # "frame N" after each frame; anything else is not ours
            word, _, n = line.partition(" ")
            if word == "frame" and n.strip().isdigit():
                k = int(n)
                if bar is not None:
                    bar.update(k - self._done_frames)
                self._done_frames = k
        rc = proc.wait()
        lines = [s.strip() for s in err_path.read_text(errors="replace").splitlines()]
        lines = [s for s in lines if s]
        return rc, (lines[-1] if lines else f"(no message, exit code {rc})")


def start_video(scene_xml: str, t: NDArray, qpos: NDArray, path: str | Path,
                fps: float = 30.0, width: int = 640, height: int = 480,
                camera: str = "track", *, overlay: bool = True,
                progress: bool = False, shadows: str = "soft") -> VideoJob:
    """Start rendering ``qpos`` samples at ``fps`` into an MP4 (H.264); return at once.

    Args:
        scene_xml: MJCF text of the world with the robot.
        t: sample times [s], ``(n,)``.
        qpos: generalised positions, ``(n, nq)``; the first column is the
            trunk's x [m] (the robot's root free joint), the overlay's speed.
        path: output ``.mp4``; its folder must exist.
        fps: video frame rate [Hz]; frames are the samples at or after each instant.
        width, height: frame size [px], even.
        camera: MJCF camera name.
        overlay: draw "t 3.20 s  v 295 mm/s" (time, speed over the last
            :data:`SPEED_WINDOW`) in the top-left corner of every frame.
        progress: a progress bar over the frames (:func:`zmpgait.io.progress.bar`:
            on a terminal, or as ``ZMPGAIT_PROGRESS`` says).
        shadows: ``soft`` (a soft shadow on the carpet under each part of the
            robot, drawn with the scene: the default, about 10 ms a 640x480
            frame in software) or ``map`` (the sun's shadow map: sharper, about
            3.5 times the cost); see :mod:`zmpgait.outputs.render.look`.

    Raises:
        VideoError: the file cannot be written there (before anything is rendered).
        ParameterError: a bad size, frame rate or trace.
    """
    path = check_video_path(path)
    t, qpos = np.asarray(t, float), np.asarray(qpos, float)
    if t.ndim != 1 or t.size == 0 or qpos.ndim != 2 or len(qpos) != len(t):
        raise ParameterError(f"video needs t (n,) and qpos (n, nq) with n > 0, got "
                             f"{t.shape} and {qpos.shape}")
    if not fps > 0:
        raise ParameterError(f"video fps must be positive, got {fps}")
    from zmpgait.outputs.render.look import SHADOWS

    if shadows not in SHADOWS:
        raise ParameterError(f"video shadows = {shadows!r}; allowed: {', '.join(SHADOWS)}")
    if width < 16 or height < 16 or width % 2 or height % 2:
        raise ParameterError(f"video size must be even and at least 16x16, got {width}x{height}")
    frame_t, idx = frame_samples(t, fps)
    if qpos.shape[1]:
        frame_v = trunk_speed(t, qpos[:, 0], frame_t)
    else:
        frame_v = np.zeros_like(frame_t)
    backends = backend_order()
    tmp = tempfile.TemporaryDirectory(prefix="zmpgait-video-")
    try:
        job = Path(tmp.name) / "job.npz"
        np.savez(job, xml=np.array(scene_xml), qpos=qpos[idx], fps=fps, width=width,
                 height=height, camera=np.array(camera), frame_t=frame_t, frame_v=frame_v,
                 overlay=overlay, shadows=np.array(shadows))
    except BaseException:
        tmp.cleanup()
        raise
    return VideoJob(path, job, tmp, backends, len(idx), progress)


def render_video(scene_xml: str, t: NDArray, qpos: NDArray, path: str | Path,
                 fps: float = 30.0, width: int = 640, height: int = 480,
                 camera: str = "track", *, overlay: bool = True,
                 progress: bool = False, shadows: str = "soft") -> Path:
    """Render ``qpos`` samples at ``fps`` into an MP4 (H.264) and return its path.

    :func:`start_video` then :meth:`VideoJob.wait`; the arguments are its.

    Raises:
        VideoError: the file cannot be written, no backend could render, or
            encoding failed.
    """
    return start_video(scene_xml, t, qpos, path, fps, width, height, camera,
                       overlay=overlay, progress=progress, shadows=shadows).wait()


def write_walk_video(result: WalkResult, path: str | Path, world: World | None = None, *,
                     progress: bool = False) -> Path:
    """Render a walk's trial to an MP4 and return its path.

    Args:
        result: the trial.
        path: output ``.mp4``; its folder must exist.
        world: the :class:`zmpgait.sim.world.World` the trial walked in (default: the carpet).
        progress: a progress bar over the frames (on a terminal).

    For a video that renders while the caller goes on, use :func:`start_video`
    with ``scene_xml(None, world)``.

    Raises:
        VideoError: the file cannot be written, or rendering or encoding failed.
    """
    from zmpgait.sim.world import scene_xml

    return render_video(scene_xml(None, world), result.trace.t, result.trace.qpos, path,
                        progress=progress)
