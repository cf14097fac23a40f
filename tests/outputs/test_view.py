"""The model folder (``zmpgait model``) and the viewer replay (``zmpgait view``), headless."""

import contextlib
from pathlib import Path

import mujoco
import numpy as np
import pytest
from typer.testing import CliRunner

from zmpgait.cli import app
from zmpgait.gait.params import ParameterError
from zmpgait.outputs import export
from zmpgait.outputs.view import ViewerError, check_display, check_replay, load_trace, replay
from zmpgait.sim.world import build_model

runner = CliRunner()


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("model")
    res = runner.invoke(app, ["model", "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


@pytest.fixture(scope="module")
def scene():
    return build_model()


def test_folder_is_menagerie_style(folder):
    assert sorted(p.name for p in folder.iterdir()) == ["LICENSE", "README.md", "robot.xml",
                                                      "scene.xml"]
    text = (folder / "scene.xml").read_text()
    assert '<include file="robot.xml"' in text
    assert "<body" not in text and "<actuator" not in text  # the world only
    robot = (folder / "robot.xml").read_text()
    assert "floor" not in robot and "<light" not in robot and "<visual" not in robot
    readme = (folder / "README.md").read_text()
    assert (folder / "LICENSE").read_text().startswith(
        (Path(__file__).resolve().parents[2] / "LICENSE").read_text())
    for needle in ("python -m mujoco.viewer --mjcf=scene.xml", "Apache License 2.0",
                   "| `rh_j3` |", "N·m/rad", "home"):
        assert needle in readme
    alone = mujoco.MjModel.from_xml_path(str(folder / "robot.xml"))
    assert alone.nu == 12 and alone.nq == 19 and alone.key("home").id == 0


def test_scene_compiles_to_the_simulation_model(folder, scene):
    m = mujoco.MjModel.from_xml_path(str(folder / "scene.xml"))
    for k in ("nq", "nv", "nu", "nbody", "ngeom", "nsensordata", "ncam", "nlight"):
        assert getattr(m, k) == getattr(scene, k), k
    np.testing.assert_array_equal(m.body_mass, scene.body_mass)
    np.testing.assert_array_equal(m.actuator_gainprm, scene.actuator_gainprm)
    # every numeric array but the keyframe's and the name tables'
    for k in dir(scene):
        v = getattr(scene, k)
        if k.startswith(("_", "key_", "name")) or not isinstance(v, np.ndarray):
            continue
        np.testing.assert_array_equal(getattr(m, k), v, err_msg=k)
    for obj, n in ((mujoco.mjtObj.mjOBJ_GEOM, m.ngeom), (mujoco.mjtObj.mjOBJ_BODY, m.nbody),
                   (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu)):
        assert [mujoco.mj_id2name(m, obj, i) for i in range(n)] == \
               [mujoco.mj_id2name(scene, obj, i) for i in range(n)]


def test_home_keyframe_stands_and_statistic_frames_the_robot(folder):
    m = mujoco.MjModel.from_xml_path(str(folder / "scene.xml"))
    qpos, ctrl = export.standing_pose()
    key = m.key("home")
    np.testing.assert_allclose(key.qpos, qpos, atol=1e-7)
    np.testing.assert_allclose(key.ctrl, ctrl, atol=1e-7)
    np.testing.assert_allclose(key.ctrl, qpos[7:], atol=1e-7)  # the servos hold the pose
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, key.id)
    z0 = d.qpos[2]
    mujoco.mj_step(m, d, round(1.0 / m.opt.timestep))
    assert d.time == pytest.approx(1.0)
    assert d.qpos[2] > 0.8 * z0  # still standing
    assert np.linalg.norm(d.qpos[:2]) < 0.01  # not sliding away
    assert 0.2 < m.stat.extent < 1.0
    assert np.linalg.norm(m.stat.center - [0, 0, z0]) < 0.1


def test_model_out_errors(tmp_path, monkeypatch):
    f = tmp_path / "f.xml"
    f.write_text("x")
    res = runner.invoke(app, ["model", "--out", str(f)])
    assert res.exit_code == 2
    assert res.output.startswith("zmpgait: error:") and len(res.output.splitlines()) == 1
    res = runner.invoke(app, ["model", "--out", str(f / "sub")])  # a folder inside a file
    assert res.exit_code == 2
    assert "cannot write the model folder" in res.output
    assert len(res.output.splitlines()) == 1

    def denied(self, *a, **k):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(export.Path, "write_text", denied)
    res = runner.invoke(app, ["model", "--out", str(tmp_path / "ro")])
    assert res.exit_code == 2 and len(res.output.splitlines()) == 1
    assert "Permission denied" in res.output


class FakeViewer:
    """A clock that sleep advances, and a viewer that records what sync shows."""

    def __init__(self, model, data, cost=0.0, close_after=None):
        self.model, self.data, self.now, self.cost = model, data, 100.0, cost
        self.frames: list[tuple[float, float, np.ndarray]] = []
        self.close_after, self.locked = close_after, False

    def clock(self):
        return self.now

    def sleep(self, s):
        assert s > 0
        self.now += s

    def sync(self):
        assert not self.locked
        # mj_forward was run: the trunk's frame follows qpos
        np.testing.assert_allclose(self.data.xpos[self.model.body("trunk").id],
                                   self.data.qpos[:3])
        self.frames.append((self.now, self.data.time, self.data.qpos.copy()))
        self.now += self.cost  # what drawing takes

    def is_running(self):
        return self.close_after is None or len(self.frames) < self.close_after

    @contextlib.contextmanager
    def lock(self):
        self.locked = True
        yield
        self.locked = False


def _trace(model, n=50, dt=0.008):
    t = 0.008 + dt * np.arange(n)
    qpos = np.tile(model.qpos0, (n, 1))
    qpos[:, 0] = np.arange(n) * 1e-3  # a distinct x per sample
    qpos[:, 2] = 0.1
    return t, qpos


def _run(v, t, qpos, **kw):
    return replay(v.model, v.data, t, qpos, sync=v.sync, sleep=v.sleep, clock=v.clock,
                  is_running=v.is_running, lock=v.lock, **kw)


def test_replay_shows_every_sample_in_order_at_its_time(scene):
    t, qpos = _trace(scene)
    v = FakeViewer(scene, mujoco.MjData(scene))
    assert _run(v, t, qpos) == len(t)
    wall = np.array([f[0] for f in v.frames])
    np.testing.assert_allclose(wall - 100.0, t - t[0], atol=1e-9)
    np.testing.assert_allclose([f[1] for f in v.frames], t)
    np.testing.assert_array_equal(np.stack([f[2] for f in v.frames]), qpos)
    v2 = FakeViewer(scene, mujoco.MjData(scene))
    _run(v2, t, qpos, speed=2.0)
    np.testing.assert_allclose([f[0] - 100.0 for f in v2.frames], (t - t[0]) / 2, atol=1e-9)


def test_replay_drops_late_frames_and_keeps_real_time(scene):
    t, qpos = _trace(scene)
    v = FakeViewer(scene, mujoco.MjData(scene), cost=0.02)  # drawing takes 2.5 samples
    shown = _run(v, t, qpos)
    assert 10 < shown < len(t)
    xs = [f[2][0] for f in v.frames]
    assert xs == sorted(xs) and xs[-1] == qpos[-1, 0]  # in order, ending on the last one
    for wall, time_, _ in v.frames:  # never behind by more than a frame's drawing
        assert (wall - 100.0) - (time_ - t[0]) < 0.02 + 1e-9


def test_replay_loop_and_close(scene):
    t, qpos = _trace(scene, n=10)
    v = FakeViewer(scene, mujoco.MjData(scene), close_after=25)
    assert _run(v, t, qpos, loop=True) == 25
    xs = [f[2][0] for f in v.frames]
    assert xs[:10] == xs[10:20] == list(qpos[:, 0])
    v = FakeViewer(scene, mujoco.MjData(scene), close_after=0)
    assert _run(v, t, qpos) == 0


def test_replay_checks_shapes(scene):
    t, qpos = _trace(scene)
    v = FakeViewer(scene, mujoco.MjData(scene))
    with pytest.raises(ParameterError, match=r"has 12 coordinates.*nq = 19"):
        _run(v, t, qpos[:, :12])
    with pytest.raises(ParameterError, match="one time per qpos sample"):
        _run(v, t[:-1], qpos)
    with pytest.raises(ParameterError, match="increase"):
        _run(v, t[::-1], qpos)
    with pytest.raises(ParameterError, match="speed"):
        _run(v, t, qpos, speed=0.0)
    with pytest.raises(ParameterError):
        check_replay(scene, t, qpos[0])
    assert v.frames == []


def test_load_trace_and_view_errors(tmp_path, scene, monkeypatch):
    t, qpos = _trace(scene)
    good, bad = tmp_path / "good.npz", tmp_path / "bad.npz"
    np.savez(good, t=t, qpos=qpos, frame=0.008)
    np.savez(bad, t=t, qpos=qpos[:, :7])
    lt, lq = load_trace(good)
    np.testing.assert_array_equal(lt, t)
    np.testing.assert_array_equal(lq, qpos)
    with pytest.raises(ParameterError, match="no qpos"):
        np.savez(tmp_path / "noq.npz", t=t)
        load_trace(tmp_path / "noq.npz")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ViewerError, match="needs a display"):
        check_display(platform="linux")
    for args, words in (([], "needs a display"), (["--trace", str(good)], "needs a display"),
                        (["--trace", str(bad)], "7 coordinates per sample, the model has nq "
                         "= 19"),
                        (["--trace", str(tmp_path / "none.npz")], "does not exist"),
                        (["--trace", str(good), "--preset", "trot"], "not both"),
                        (["--speed", "0"], "--speed")):
        res = runner.invoke(app, ["view", *args])
        assert res.exit_code == 2, (args, res.output)
        assert res.output.startswith("zmpgait: error:") and words in res.output, res.output
        assert len(res.output.splitlines()) == 1


def test_check_display_probes_glfw(monkeypatch):
    import glfw

    def fails():
        import warnings
        warnings.warn(glfw.GLFWError("(65550) b'X11: Failed to open display :7'"),
                      stacklevel=2)
        return False

    monkeypatch.setattr(glfw, "init", fails)
    with pytest.raises(ViewerError, match=r"display ':7' \(X11: Failed to open display :7\)"):
        check_display({"DISPLAY": ":7"}, platform="linux")
