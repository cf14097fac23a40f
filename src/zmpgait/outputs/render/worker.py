"""Child process of :mod:`zmpgait.outputs.render.video`: render one job file to MP4.

Usage: ``python -m zmpgait.outputs.render.worker JOB.npz OUT.mp4`` with ``MUJOCO_GL``
set. The job (written by :func:`zmpgait.outputs.render.video.start_video`) holds the
scene's MJCF, one ``qpos`` row per frame, the frame rate and size, the camera,
and each frame's time and speed for the overlay.

Writes ``frame N`` on stdout after each encoded frame (the parent's progress
bar) and, on failure, one line on stderr saying what failed. Exit codes:

- 0: the video is at OUT (written to a hidden temporary file beside it, then
  renamed, so OUT is never half written);
- 3 (:data:`NO_CONTEXT`): no offscreen OpenGL context (the backend's library
  is missing or unusable): try another backend;
- 4 (:data:`CANNOT_WRITE`): OUT's folder cannot be written;
- 5 (:data:`ENCODING_FAILED`): the encoder (ffmpeg) failed;
- 6 (:data:`BAD_SCENE`): the scene's MJCF does not compile;
- 128 + N: stopped by signal N (SIGTERM, SIGHUP, SIGINT), the partial file removed;
- anything else: a crash (its traceback on stderr).
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path

from zmpgait.io.safefs import replace, temp_beside

NO_CONTEXT = 3
CANNOT_WRITE = 4
ENCODING_FAILED = 5
BAD_SCENE = 6

ENCODER: dict[str, object] = {
    "codec": "libx264", "quality": None, "pixelformat": "yuv420p",
    # veryfast at CRF 23: a third of the encoding time of CRF 15 at the default preset,
    # half the file, no visible loss at 640x480.
    "output_params": ["-preset", "veryfast", "-crf", "23"],
    # even sizes go through unscaled (yuv420p needs even ones); 16 would resize 360 to 368
    "macro_block_size": 2,
}


def _fail(code: int, message: str) -> int:
    print(message.replace("\n", " ").strip(), file=sys.stderr, flush=True)
    return code


def _cannot_write(out: Path, exc: OSError) -> int:
    return _fail(CANNOT_WRITE, f"cannot write {out} (folder {out.parent}): {exc.strerror or exc}")


def main(job_path: str, out_path: str) -> int:
    import mujoco
    import numpy as np

    from zmpgait.outputs.render import look

    job = np.load(job_path)
    width, height = int(job["width"]), int(job["height"])
    out = Path(out_path)
    try:
        model = mujoco.MjModel.from_xml_string(str(job["xml"]))
    except Exception as exc:
        return _fail(BAD_SCENE, f"the scene does not compile: {exc}")
    try:  # before the context: a folder that cannot be written fails at once; the
        # temporary file is a new one of this process's (O_EXCL, never through a link)
        tmp = temp_beside(out, suffix=f".part{out.suffix}")
    except OSError as exc:
        return _cannot_write(out, exc)
    try:
        shadows = str(job["shadows"]) if "shadows" in job else "map"
        look.tune(model, width, height, shadows)
        data = mujoco.MjData(model)
        follow = look.SunFollower(model)
        soft = look.SoftShadows(model) if shadows == "soft" else None
        try:
            renderer = mujoco.Renderer(model, height=height, width=width)
        except Exception as exc:  # the backend's own error: missing library, no display
            return _fail(NO_CONTEXT, f"cannot open an offscreen context: {exc}")
        try:
            return _render(job, model, data, renderer, follow, soft, out, tmp)
        finally:
            renderer.close()
    finally:
        tmp.unlink(missing_ok=True)


def _render(job, model, data, renderer, follow, soft, out: Path, tmp: Path) -> int:
    import imageio.v2 as imageio
    import mujoco

    from zmpgait.outputs.render.overlay import caption, draw_text, font_scale

    camera = str(job["camera"])
    frame_t, frame_v = job["frame_t"], job["frame_v"]
    overlay = bool(job["overlay"])
    scale = font_scale(int(job["height"]))
    try:
        writer = imageio.get_writer(str(tmp), format="FFMPEG", fps=float(job["fps"]),
                                    **ENCODER)
    except Exception as exc:
        return _fail(ENCODING_FAILED, f"cannot start the encoder for {out}: {exc}")
    writer_error: Exception | None = None
    try:
        for k, q in enumerate(job["qpos"]):
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            follow(data)
            renderer.update_scene(data, camera=camera)
            if soft is not None:
                soft(data, renderer.scene)
            frame = renderer.render()
            if overlay:
                draw_text(frame, caption(float(frame_t[k]), float(frame_v[k])), scale=scale)
            try:
                writer.append_data(frame)
            except Exception as exc:  # ffmpeg died: a full disk, a broken pipe
                writer_error = exc
                break
            print(f"frame {k + 1}", flush=True)
    finally:  # also on SystemExit (SIGTERM): let ffmpeg finish before the file goes
        try:
            writer.close()
        except Exception as exc:
            writer_error = writer_error or exc
    if writer_error is not None:
        return _fail(ENCODING_FAILED, f"encoding {out} failed: "
                                      f"{type(writer_error).__name__}: {writer_error}")
    try:
        replace(tmp, out)  # refuses a link at OUT: the link is the user's
    except OSError as exc:
        return _cannot_write(out, exc)
    return 0


STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP, signal.SIGINT)


def _terminate(signum, frame):  # SIGTERM from VideoJob.cancel, or a stop of the whole
    for sig in STOP_SIGNALS:  # process group (Ctrl-C, a closed terminal): clean up, and
        signal.signal(sig, signal.SIG_IGN)  # let no second signal cut the clean-up short
    raise SystemExit(128 + signum)


if __name__ == "__main__":
    for _sig in STOP_SIGNALS:
        signal.signal(_sig, _terminate)
    sys.exit(main(sys.argv[1], sys.argv[2]))
