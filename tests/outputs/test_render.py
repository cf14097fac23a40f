"""Videos: the overlay, the file's frames and size, the job API, the error cases."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from zmpgait.outputs.render import video as v
from zmpgait.outputs.render.overlay import GLYPH_H, caption, draw_text, font_scale, text_mask
from zmpgait.outputs.render.worker import CANNOT_WRITE


def _gl_available() -> bool:
    out = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True).stdout
    return "libEGL.so" in out or "libOSMesa" in out


needs_gl = pytest.mark.skipif(not _gl_available(), reason="no offscreen GL library installed")


@pytest.fixture(scope="module")
def sticks_scene():
    """MJCF of the stick field (its extent, 52 m, is what made the bottom band) and a
    1 s trace: the robot's initial pose carried along x at 300 mm/s."""
    import mujoco

    from zmpgait.sim.terrain import StickField
    from zmpgait.sim.world import World, scene_xml

    xml = scene_xml(None, World(sticks=StickField(), terrain_seed=1))
    q0 = mujoco.MjModel.from_xml_string(xml).qpos0
    t = np.arange(126) * 0.008  # 0 .. 1.0 s
    qpos = np.tile(q0, (len(t), 1))
    qpos[:, 0] = 0.3 * t
    return xml, t, qpos


# -- the overlay (no GL) -------------------------------------------------------

def test_overlay_draws_in_its_box_only():
    frame = np.full((180, 320, 3), 120, np.uint8)
    draw_text(frame, caption(3.2, 295.0), scale=1)
    changed = np.argwhere((frame != 120).any(axis=2))
    width = text_mask(caption(3.2, 295.0), 1).shape[1]
    assert changed.size and changed[:, 0].max() < 8 + GLYPH_H + 2
    assert changed[:, 1].max() < 8 + width + 2
    assert (frame[8:8 + GLYPH_H, 8:8 + width] == 255).all(axis=2).sum() > 40  # white text
    assert frame[8 + GLYPH_H:8 + GLYPH_H + 2, 8:8 + width].max() < 120  # on a darkened box


def test_overlay_digits_follow_the_time_and_speed():
    assert caption(3.2, 295.4) == "t  3.20 s  v  295 mm/s"
    a, b = text_mask(caption(3.20, 295.0)), text_mask(caption(3.21, 295.0))
    assert a.shape == b.shape and (a != b).any()
    assert (a == text_mask(caption(3.20, 295.0))).all()
    assert font_scale(180) == 1 and font_scale(480) == 2
    tiny = np.zeros((10, 12, 3), np.uint8)
    draw_text(tiny, caption(1, 2))  # larger than the frame: cut off, no error


def test_speed_is_the_trunk_displacement_over_the_window():
    t = np.arange(0, 2.0, 0.008)
    at = np.array([0.0, 0.25, 1.0, 1.9])
    np.testing.assert_allclose(v.trunk_speed(t, 0.3 * t, at), [0, 300, 300, 300], atol=1e-6)
    frame_t, idx = v.frame_samples(t, 30.0)
    assert len(frame_t) == 60 and (t[idx] >= frame_t - 1e-12).all()


# -- errors before any rendering (no GL) -------------------------------------

def test_missing_folder_fails_before_rendering(tmp_path, monkeypatch):
    def no_child(*args, **kwargs):
        raise AssertionError("a render was started")

    monkeypatch.setattr(v.subprocess, "Popen", no_child)
    missing = tmp_path / "missing"
    with pytest.raises(v.VideoError) as err:
        v.render_video("<mujoco/>", np.array([0.0, 0.1]), np.zeros((2, 0)), missing / "x.mp4")
    msg = str(err.value)
    assert f"folder {missing} does not exist" in msg and "\n" not in msg
    assert "libegl" not in msg and "backend" not in msg
    (tmp_path / "file").write_text("")
    with pytest.raises(v.VideoError, match="is not a folder"):
        v.start_video("<mujoco/>", np.array([0.0]), np.zeros((1, 0)), tmp_path / "file" / "x.mp4")
    with pytest.raises(v.VideoError, match=r"\.mp4"):
        v.check_video_path(tmp_path / "x.avi")
    with pytest.raises(ValueError, match="even"):
        v.start_video("<mujoco/>", np.array([0.0]), np.zeros((1, 0)), tmp_path / "x.mp4",
                      width=321)


def test_worker_tells_an_unwritable_file_from_missing_gl(tmp_path):
    # The folder vanished after the parent's check: the worker says so (exit 4)
    # before it opens a GL context, and the parent does not blame the GL libraries.
    job = tmp_path / "job.npz"
    np.savez(job, xml=np.array("<mujoco/>"), qpos=np.zeros((1, 0)), fps=30.0, width=64,
             height=48, camera=np.array("track"), frame_t=np.zeros(1), frame_v=np.zeros(1),
             overlay=True)
    out = tmp_path / "gone" / "x.mp4"
    proc = subprocess.run([*v.WORKER, str(job), str(out)], capture_output=True, text=True,
                          env=dict(os.environ, MUJOCO_GL="egl"), timeout=60)
    assert proc.returncode == CANNOT_WRITE
    assert f"cannot write {out} (folder {out.parent})" in proc.stderr


def test_write_errors_are_not_retried_with_another_backend(tmp_path, monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(v, "WORKER", [sys.executable, "-c", (
        "import sys; sys.stderr.write('cannot write x.mp4 (folder d): disk full'); "
        f"sys.exit({CANNOT_WRITE})")])
    with pytest.raises(v.VideoError) as err:
        v.render_video("<mujoco/>", np.array([0.0, 0.1]), np.zeros((2, 0)), tmp_path / "a.mp4")
    assert str(err.value) == "cannot write x.mp4 (folder d): disk full"


# -- rendering (GL) -------------------------------------------------------------

def _raw_frame(xml: str, qpos: np.ndarray, width: int, height: int, tmp_path) -> np.ndarray:
    """The renderer's own frame of ``qpos`` (the worker's settings, no overlay, no codec)."""
    job, out = tmp_path / "raw.npz", tmp_path / "raw.npy"
    np.savez(job, xml=np.array(xml), q=qpos)
    code = (
        "import sys, numpy as np, mujoco\n"
        "from zmpgait.outputs.render import look\n"
        "d = np.load(sys.argv[1]); m = mujoco.MjModel.from_xml_string(str(d['xml']))\n"
        f"look.tune(m, {width}, {height}, 'soft'); data = mujoco.MjData(m)\n"
        "data.qpos[:] = d['q']; mujoco.mj_forward(m, data); look.SunFollower(m)(data)\n"
        f"r = mujoco.Renderer(m, height={height}, width={width})\n"
        "r.update_scene(data, camera='track'); look.SoftShadows(m)(data, r.scene)\n"
        "np.save(sys.argv[2], r.render()); r.close()\n")
    for backend in v.BACKENDS:
        env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
        if subprocess.run([sys.executable, "-c", code, str(job), str(out)], env=env,
                          capture_output=True, timeout=120).returncode == 0:
            return np.load(out)
    pytest.skip("no GL backend renders here")


@needs_gl
def test_video_frames_size_overlay_and_no_band(tmp_path, sticks_scene, monkeypatch, capsys):
    import imageio.v2 as imageio

    xml, t, qpos = sticks_scene
    monkeypatch.setenv("ZMPGAIT_PROGRESS", "1")
    path = tmp_path / "sticks.mp4"
    t0 = time.perf_counter()
    job = v.start_video(xml, t, qpos, path, width=320, height=180, progress=True)
    assert time.perf_counter() - t0 < 1.0 and not job.done()  # returns while it renders
    assert job.wait(timeout=120) == path and job.done() and job.frames_done == job.frames == 30
    bar = capsys.readouterr().err  # the progress bar, over the frames
    assert "video sticks.mp4" in bar and "/30 [" in bar
    assert [p.name for p in tmp_path.iterdir()] == ["sticks.mp4"]  # no temporary file left

    reader = imageio.get_reader(str(path))
    frames = [reader.get_data(i) for i in range(reader.count_frames())]
    reader.close()
    assert len(frames) == 30 and frames[0].shape == (180, 320, 3)  # 180 not padded to 192
    # the overlay: white text on a dark box, other digits at another time
    first, last = frames[0][8:15, 8:139].astype(int), frames[-1][8:15, 8:139].astype(int)
    assert (first.min(axis=2) > 200).sum() > 40
    assert np.abs(first - last).mean() > 5
    # the last rows are carpet, not the sky behind a near plane cutting the floor,
    # and the video's frame is the renderer's (bar the overlay and the codec)
    (tmp_path / "raw").mkdir()
    raw = _raw_frame(xml, qpos[0], 320, 180, tmp_path / "raw")
    bottom = frames[0][-6:].reshape(-1, 3).mean(axis=0)
    assert bottom[1] > bottom[0] + 20 and bottom[1] > bottom[2] + 20  # green
    np.testing.assert_array_less(np.abs(frames[0][60:].astype(int) - raw[60:]).mean(), 8)


@needs_gl
def test_video_job_can_be_cancelled(tmp_path, sticks_scene):
    xml, _, qpos = sticks_scene
    long_t = np.arange(1250) * 0.008  # 10 s: 300 frames
    long_q = np.resize(qpos, (len(long_t), qpos.shape[1]))
    job = v.start_video(xml, long_t, long_q, tmp_path / "long.mp4", width=160, height=120)
    deadline = time.monotonic() + 60
    while job.frames_done < 2 and not job.done() and time.monotonic() < deadline:
        time.sleep(0.05)
    job.cancel()
    with pytest.raises(v.VideoError, match="cancelled"):
        job.wait(timeout=60)
    assert list(tmp_path.iterdir()) == []  # neither the video nor its partial file


# -- the soft shadows (no GL) ---------------------------------------------------

def test_soft_shadows_follow_each_shapes_footprint():
    """A level box 200 x 40 mm turned 30 deg about z, its centre 50 mm up: a shadow
    centred under it, semi-axes its half sizes times the fade (1 - 0.05 / 0.25), the
    long one along the box; hidden (group 3) shapes cast none."""
    import mujoco

    from zmpgait.outputs.render.look import SOFT_FADE, SoftShadows

    m = mujoco.MjModel.from_xml_string("""<mujoco><worldbody>
      <body pos="0.3 -0.1 0.05" euler="0 0 30"><freejoint name="root"/>
        <geom type="box" size="0.1 0.02 0.03"/>
        <geom type="sphere" size="0.05" group="3"/></body></worldbody></mujoco>""")
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    soft = SoftShadows(m)
    assert list(soft.geoms) == [0]
    centre, semi, axes = soft.ellipses(d)
    np.testing.assert_allclose(centre[0], [0.3, -0.1], atol=1e-12)
    np.testing.assert_allclose(semi[0], np.array([0.02, 0.1]) * (1 - 0.05 / SOFT_FADE))
    long_axis = axes[0][:, 1]
    assert abs(abs(long_axis @ [np.cos(np.pi / 6), np.sin(np.pi / 6)]) - 1) < 1e-9
    assert np.linalg.det(axes[0]) > 0  # a rotation: the ellipse is not drawn mirrored
    scene = mujoco.MjvScene(m, maxgeom=10)
    soft(d, scene)
    assert scene.ngeom == 1
    np.testing.assert_allclose(scene.geoms[0].size, [*semi[0], 1e-4], rtol=1e-6)


@needs_gl
def test_sun_shadow_map_leaves_the_carpet_without_acne(tmp_path):
    """A top view of the robot on a 512-texel shadow map (the videos' and the
    Gymnasium frames' settings): no isolated dark pixel on the carpet; the
    same frame with a 50 m far plane (the shadow map's depth range) speckles."""
    code = (
        "import sys, numpy as np, mujoco\n"
        "from zmpgait.outputs.render import look\n"
        "from zmpgait.sim.world import scene_xml\n"
        "def frame(zfar):\n"
        "    look.ZFAR = zfar; m = mujoco.MjModel.from_xml_string(scene_xml())\n"
        "    look.tune(m, 400, 400, 'map'); d = mujoco.MjData(m); d.qpos[2] = 0.16\n"
        "    mujoco.mj_forward(m, d); look.SunFollower(m)(d)\n"
        "    c = mujoco.MjvCamera(); c.lookat[:] = [0, 0, 0]; c.distance = 1.6\n"
        "    c.elevation, c.azimuth = -90, 90\n"
        "    with mujoco.Renderer(m, 400, 400) as r:\n"
        "        r.update_scene(d, camera=c); return r.render()\n"
        "np.save(sys.argv[1], np.stack([frame(look.ZFAR), frame(50.0)]))\n")
    out = tmp_path / "frames.npy"
    for backend in v.BACKENDS:
        env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
        if subprocess.run([sys.executable, "-c", code, str(out)], env=env,
                          capture_output=True, timeout=120).returncode == 0:
            break
    else:
        pytest.skip("no GL backend renders here")
    tuned, near = np.load(out)

    def speckles(img):  # darker by > 10 than all 8 neighbours, which agree within 10
        g = img.astype(float).mean(axis=2)
        nbs = np.stack([g[1 + dy:g.shape[0] - 1 + dy, 1 + dx:g.shape[1] - 1 + dx]
                        for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx])
        lo, hi = nbs.min(axis=0), nbs.max(axis=0)
        return int(((lo - g[1:-1, 1:-1] > 10) & (hi - lo < 10)).sum())

    assert speckles(tuned) == 0
    assert speckles(near) > 50
