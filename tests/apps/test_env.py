"""The Gymnasium environment ``zmpgait/ERS7Walk-v0`` (docs/gym.md)."""

import math
import os
import subprocess
import sys
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from zmpgait.envs import ENV_ID, ERS7WalkEnv  # noqa: E402  (registers ENV_ID)
from zmpgait.envs.ers7_walk import observation_names  # noqa: E402
from zmpgait.gait.planners import make_planner  # noqa: E402
from zmpgait.gait.presets import trot  # noqa: E402
from zmpgait.sim.trial import TrialConfig  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ACTION_NOT_NORMALISED = "For Box action spaces, we recommend using a symmetric and normalized"


def _check_env_messages(**kwargs):
    env = gymnasium.make(ENV_ID, **kwargs)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    env.close()
    return [str(w.message) for w in caught]


def test_check_env_residual_mode_passes_without_warnings():
    assert _check_env_messages(residual=True, max_seconds=1.0) == []


def test_check_env_joint_target_mode_passes():
    # The one warning left: joint targets in radians are not a [-1, 1] box
    # (the action space is the joint limits by design).
    messages = _check_env_messages(max_seconds=1.0)
    assert len(messages) == 1 and ACTION_NOT_NORMALISED in messages[0], messages


def test_spaces_and_names():
    env = ERS7WalkEnv()
    assert env.observation_space.shape == (30,) and env.observation_space.dtype == np.float32
    assert env.action_space.shape == (12,) and env.action_space.dtype == np.float32
    np.testing.assert_allclose(env.action_space.low, env.model.actuator_ctrlrange[:, 0],
                               rtol=1e-6)
    names = observation_names()
    assert len(names) == 30 and names[0] == "lf_j1_angle [rad]"
    assert names[12] == "lf_j1_velocity [rad/s]" and names[24] == "accel_x [m/s²]"
    res = ERS7WalkEnv(residual=True, residual_bound=0.2)
    np.testing.assert_allclose(res.action_space.high, 0.2)


def test_random_policy_rollout_finite():
    env = gymnasium.make(ENV_ID)
    env.action_space.seed(1)
    obs, info = env.reset(seed=1)
    assert info["episode_seed"] == 1
    for _ in range(200):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert math.isfinite(reward)
        assert obs in env.observation_space
        assert set(info["reward_terms"]) == {"speed", "direction_deviation", "accel_change",
                                             "frame_loss", "fall"}
        assert reward == pytest.approx(sum(info["reward_terms"].values()))
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()


def test_same_seed_same_observations_exactly():
    rng = np.random.default_rng(5)
    a, b = ERS7WalkEnv(residual=True), ERS7WalkEnv(residual=True)
    oa, _ = a.reset(seed=42)
    ob, _ = b.reset(seed=42)
    assert np.array_equal(oa, ob)
    for action in rng.uniform(-0.1, 0.1, size=(150, 12)).astype(np.float32):
        ra, rb = a.step(action), b.step(action)
        assert np.array_equal(ra[0], rb[0]) and ra[1] == rb[1] and ra[2:4] == rb[2:4]
    oc, _ = b.reset(seed=43)  # another seed: another start perturbation
    assert not np.array_equal(oa, oc)
    od, _ = a.reset(seed=42)  # and the same seed again: the same start
    assert np.array_equal(oa, od)


def test_zero_residual_is_the_trial_exactly(sim):
    """Zero residuals replay the gait's trial: same start, same physics, same sensors."""
    env = ERS7WalkEnv(residual=True, max_seconds=1.0)
    env.reset(seed=3)
    qpos, obs = [], []
    for _ in range(env.n_frames):
        o, *_ = env.step(np.zeros(12, np.float32))
        qpos.append(env.data.qpos[:19].copy())
        obs.append(o)
    # The env's defaults: settle 0.3 s, ramp 1 s, start perturbation 1° / 0.5°.
    cfg = TrialConfig(duration=0.1, settle=0.3, ramp=1.0, start_yaw_deg=1.0,
                      start_joint_deg=0.5, seed=3)
    trace = sim.run_one(make_planner(trot(), sim.robot), cfg)
    n = len(qpos)
    np.testing.assert_array_equal(np.array(qpos), trace.qpos[:n])
    obs = np.array(obs)
    np.testing.assert_array_equal(obs[:, 24:27], trace.accel[:n].astype(np.float32))
    np.testing.assert_array_equal(obs[:, 27:30], trace.gyro[:n].astype(np.float32))
    np.testing.assert_array_equal(obs[:, :12], trace.qpos[:n, 7:19].astype(np.float32))


def test_zero_residual_walks_forward():
    env = ERS7WalkEnv(residual=True, max_seconds=2.0)
    env.reset(seed=0)
    progress, rewards, truncated = 0.0, 0.0, False
    while not truncated:
        _, reward, terminated, truncated, info = env.step(np.zeros(12, np.float32))
        assert not terminated
        progress += info["progress_mm"]
        rewards += reward
    assert info["time"] == pytest.approx(2.0)
    # 0.3 s standing, 1 s ramp, 0.7 s at the trot's ~300 mm/s: about 0.3 m.
    assert progress > 150.0
    assert rewards > 0.0


def test_standing_pose_holds():
    env = ERS7WalkEnv()
    env.reset(seed=0)
    stand = env.standing_targets.astype(np.float32)
    for _ in range(round(1.0 / env.frame)):
        _, _, terminated, truncated, info = env.step(stand)
        assert not terminated and not truncated
        assert info["up_z"] > 0.95 and info["trunk_pos"][2] > 0.09
    assert abs(info["progress_mm"]) < 1.0


def test_upside_down_terminates_at_once():
    env = ERS7WalkEnv()
    env.reset(seed=0)
    d = env.data
    d.qpos[2] = 0.3
    d.qpos[3:7] = (0.0, 1.0, 0.0, 0.0)  # rolled 180° about x: back down
    mujoco.mj_forward(env.model, d)
    _, reward, terminated, truncated, info = env.step(env.standing_targets.astype(np.float32))
    assert terminated and not truncated and info["fell"] and not info["diverged"]
    assert info["up_z"] < -0.9
    assert reward <= -env.fall_penalty + 5.0


def _push(env, force, seconds, frames=250):
    """Stand; push the trunk sideways with ``force`` [N] for ``seconds``; return
    the time the episode terminated [s] (None: it did not), and the push's end."""
    trunk = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    env.reset(seed=0)
    stand = env.standing_targets.astype(np.float32)
    n_push = round(seconds / env.frame)
    for k in range(frames):
        env.data.xfrc_applied[trunk, :3] = (0.0, force, 0.0) if k < n_push else 0.0
        _, reward, terminated, _, info = env.step(stand)
        if terminated:
            assert info["fell"] and reward < -env.fall_penalty + 5.0
            return info["time"], n_push * env.frame
    return None, n_push * env.frame


def test_a_hard_push_topples_the_robot():
    env = ERS7WalkEnv()
    # a 12 N s shove of a 1.6 kg robot (shorter ones slide it on its casing)
    fell_at, push_end = _push(env, 40.0, 0.3)
    assert fell_at is not None and fell_at > push_end  # it falls by itself, after the shove
    assert _push(env, 10.0, 0.1, frames=150)[0] is None  # a light one it stands


def test_truncation_after_max_seconds():
    env = ERS7WalkEnv(max_seconds=0.08)
    env.reset(seed=0)
    stand = env.standing_targets.astype(np.float32)
    flags = [env.step(stand)[3] for _ in range(10)]
    assert flags == [False] * 9 + [True]


def test_bad_calls_raise():
    env = ERS7WalkEnv()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(12, np.float32))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(11, np.float32))
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.full(12, np.nan, np.float32))
    with pytest.raises(ValueError, match="render_mode"):
        ERS7WalkEnv(render_mode="human")


def test_import_is_cheap_and_module_prefix_make_works():
    code = ("import sys, gymnasium\n"
            "import zmpgait.envs\n"
            "assert 'mujoco' not in sys.modules\n"
            "env = gymnasium.make('zmpgait.envs:zmpgait/ERS7Walk-v0', max_seconds=1.0)\n"
            "print(env.spec.id, env.reset(seed=0)[0].shape)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True)
    assert "zmpgait/ERS7Walk-v0 (30,)" in out.stdout


def test_rgb_array_render_and_check_env_choose_their_backend():
    # MUJOCO_GL unset, as on a headless machine: the env picks the videos' backend
    # (EGL, then OSMesa) itself, for render() and for check_env's render check.
    code = ("import gymnasium, warnings, zmpgait.envs\n"
            "from gymnasium.utils.env_checker import check_env\n"
            "env = gymnasium.make('zmpgait/ERS7Walk-v0', render_mode='rgb_array', "
            "width=160, height=120)\n"
            "try:\n"
            "    env.reset(seed=0)\n"
            "except RuntimeError as exc:\n"
            "    assert 'offscreen rendering is not available' in str(exc), exc\n"
            "    print('NO-GL', exc)\n"
            "    raise SystemExit(0)\n"
            "img = env.render()\n"
            "assert img.shape == (120, 160, 3) and img.dtype.name == 'uint8' and img.std() > 0\n"
            "env.close(); env.close()\n"
            "with warnings.catch_warnings(record=True) as caught:\n"
            "    warnings.simplefilter('always')\n"
            "    check_env(gymnasium.make('zmpgait/ERS7Walk-v0', residual=True, "
            "max_seconds=0.1).unwrapped)\n"
            "assert not caught, [str(w.message) for w in caught]\n"
            "print('OK')\n")
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    if "NO-GL" in out.stdout:
        pytest.skip(f"no offscreen OpenGL: {out.stdout[-300:]}")
    assert "OK" in out.stdout


def _episode(env, seed, n=40):
    obs, info = env.reset(seed=seed)
    rows, rewards = [obs], []
    for _ in range(n):
        obs, reward, terminated, truncated, _ = env.step(np.zeros(12, dtype=np.float32))
        rows.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(rows), np.array(rewards), info


def test_randomised_episodes_walk_the_trials_robots():
    from zmpgait.sim.randomize import RandomizationConfig, RandomizedSimulator

    rand = RandomizationConfig(servo_per_joint=True)
    env = ERS7WalkEnv(residual=True, max_seconds=1.0, randomize=rand)
    plain = ERS7WalkEnv(residual=True, max_seconds=1.0)
    zero = ERS7WalkEnv(residual=True, max_seconds=1.0, randomize=RandomizationConfig.zero())
    try:
        a_obs, a_rew, info = _episode(env, 3)
        b_obs, b_rew, _ = _episode(env, 3)
        assert np.array_equal(a_obs, b_obs) and np.array_equal(a_rew, b_rew)  # same seed
        assert info["randomization"]["seed"] == 3
        with RandomizedSimulator(rand, nthread=0) as rsim:  # the trial of seed 3's robot
            want = rsim.randomized_model(3)
        env.reset(seed=3)
        for name in ("geom_friction", "body_mass", "body_ipos", "actuator_gainprm",
                     "actuator_biasprm", "dof_damping"):
            assert np.array_equal(getattr(env.model, name), getattr(want, name)), name
        assert not np.array_equal(env.model.body_mass, env.nominal_model.body_mass)
        env.reset(seed=4)
        assert not np.array_equal(env.model.body_mass, want.body_mass)
        c_obs, _, _ = _episode(env, 4)
        assert not np.array_equal(c_obs[:5], a_obs[:5])
        p_obs, p_rew, _ = _episode(plain, 3)  # all-zero ranges: the nominal episode exactly
        z_obs, z_rew, _ = _episode(zero, 3)
        assert np.array_equal(p_obs, z_obs) and np.array_equal(p_rew, z_rew)
        assert not np.array_equal(p_obs, a_obs)
    finally:
        env.close()
        plain.close()
        zero.close()
    with pytest.raises(ValueError, match="randomize = 3"):
        ERS7WalkEnv(randomize=3)


def test_check_env_with_domain_randomisation():
    from zmpgait.sim.randomize import RandomizationConfig

    assert _check_env_messages(residual=True, max_seconds=1.0,
                               randomize=RandomizationConfig()) == []


def test_normalised_action_maps_onto_the_modes_box():
    lo, hi = ERS7WalkEnv().model.actuator_ctrlrange.T  # the joint limits [rad]
    norm = ERS7WalkEnv(normalize_action=True, max_seconds=0.2)
    raw = ERS7WalkEnv(max_seconds=0.2)
    assert norm.action_space.shape == (12,)
    assert np.all(norm.action_space.low == -1.0) and np.all(norm.action_space.high == 1.0)
    norm.reset(seed=2)
    for a, want in ((-1.0, lo), (1.0, hi), (0.0, (lo + hi) / 2), (5.0, hi)):  # 5: clipped
        info = norm.step(np.full(12, a, np.float32))[4]
        np.testing.assert_allclose(info["targets"], want, rtol=0, atol=1e-12)
    # The same episode with mapped actions given to the unnormalised env.
    rng = np.random.default_rng(7)
    norm.reset(seed=3)
    raw.reset(seed=3)
    for a in rng.uniform(-1.0, 1.0, size=(20, 12)).astype(np.float32):
        ra = raw.step(lo + (a.astype(np.float64) + 1.0) / 2.0 * (hi - lo))
        na = norm.step(a)
        np.testing.assert_allclose(na[4]["targets"], ra[4]["targets"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(na[0], ra[0], rtol=1e-5, atol=1e-4)
    res_n = ERS7WalkEnv(residual=True, residual_bound=0.2, normalize_action=True)
    res_r = ERS7WalkEnv(residual=True, residual_bound=0.2)
    res_n.reset(seed=4)
    res_r.reset(seed=4)
    for a in rng.uniform(-1.0, 1.0, size=(10, 12)).astype(np.float32):
        tn = res_n.step(a)[4]["targets"]
        tr = res_r.step(0.2 * a.astype(np.float64))[4]["targets"]
        np.testing.assert_array_equal(tn, tr)


def test_check_env_normalised_joint_targets_warns_about_nothing():
    assert _check_env_messages(max_seconds=0.2, normalize_action=True) == []


def _venv_python():
    exe = ROOT / ".venv" / "bin" / "python"
    if not exe.exists():
        pytest.skip(f"no {exe} (make install makes it)")
    return exe


def test_gym_make_without_importing_zmpgait_in_the_editable_install(tmp_path):
    """The start-up hook of ``make install``'s editable install registers the id."""
    exe = _venv_python()
    if not list((ROOT / ".venv" / "lib").glob("python3*/site-packages/zmpgait-gymnasium.pth")):
        pytest.fail(".venv lacks zmpgait-gymnasium.pth: reinstall (pip install -e .)")
    code = ("import sys; assert 'gymnasium' not in sys.modules and 'zmpgait' not in sys.modules\n"
            "import gymnasium as g\n"
            "assert 'zmpgait' not in sys.modules  # registered, nothing imported\n"
            "assert type(g.__spec__.loader).__name__ == 'SourceFileLoader'  # unhooked\n"
            "e = g.make('zmpgait/ERS7Walk-v0', max_seconds=0.1)\n"
            "print(e.spec.id, e.spec.entry_point, e.reset(seed=0)[0].shape)\n")
    out = subprocess.run([str(exe), "-c", code], capture_output=True, text=True, timeout=60,
                         cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == [ENV_ID, "zmpgait.envs.ers7_walk:ERS7WalkEnv", "(30,)"]


def test_the_hook_registers_what_zmpgait_envs_registers():
    from zmpgait.envs import _gymnasium_hook as hook

    assert hook.ENV_ID == ENV_ID
    assert gymnasium.spec(ENV_ID).entry_point == hook.ENTRY_POINT
    assert gymnasium.spec(ENV_ID).max_episode_steps is None


def test_train_ppo_example_runs_briefly(tmp_path):
    pytest.importorskip("stable_baselines3", reason="the zmpgait[rl] extra (stable-baselines3, "
                        "torch) is not installed; it is not in make install's test extra")
    import json

    out = tmp_path / "ppo"
    cmd = [sys.executable, str(ROOT / "examples" / "train_ppo.py"), "--out", str(out),
           "--gait", "zmp-trot", "--steps", "256", "--eval-every", "128", "--n-steps", "64",
           "--eval-episodes", "1", "--final-episodes", "2", "--max-seconds", "0.4"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=180, cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-3000:]
    assert (out / "curve.png").stat().st_size > 10_000 and (out / "policy.zip").exists()
    res = json.loads((out / "curve.json").read_text())
    assert res["env_steps"] == 256 and [e["env_steps"] for e in res["evals"]] == [0, 128, 256]
    assert len(res["final"]["returns_mm"]) == 2 and len(res["train_episodes"]) >= 2
    # The gait-alone returns are the env's own zero-residual episodes on those seeds.
    env = ERS7WalkEnv(gait="zmp-trot", residual=True, normalize_action=True, max_seconds=0.4)
    for seed, got in zip(res["final_seeds"], res["gait_alone"]["returns_mm"], strict=True):
        env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            _, r, term, trunc, _ = env.step(np.zeros(12, np.float32))
            total, done = total + r, term or trunc
        assert total == pytest.approx(got, rel=1e-12, abs=1e-9)
