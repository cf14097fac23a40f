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

from zmpgait.envs import ENV_ID, MAX_EPISODE_STEPS, ERS7WalkEnv  # noqa: E402  (registers it)
from zmpgait.envs.ers7_walk import observation_names  # noqa: E402
from zmpgait.errors import SetupError  # noqa: E402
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


def test_check_env_default_passes_without_warnings():
    # The default: joint targets, normalised to [-1, 1].
    assert _check_env_messages() == []
    env = gymnasium.make(ENV_ID)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)  # the 10 s default episode
    assert [str(w.message) for w in caught] == []


def test_check_env_physical_joint_target_box_warns_once():
    # The one warning of normalize_action=False: joint targets in radians are not
    # a [-1, 1] box (the action space is then the joint limits by design).
    messages = _check_env_messages(max_seconds=1.0, normalize_action=False)
    assert len(messages) == 1 and ACTION_NOT_NORMALISED in messages[0], messages


def test_default_action_space_is_normalised():
    box = gymnasium.spaces.Box(-1.0, 1.0, shape=(12,), dtype=np.float32)
    for kwargs in ({}, {"residual": True}, {"residual": True, "residual_bound": 0.3}):
        env = gymnasium.make(ENV_ID, **kwargs)
        assert env.action_space == box, kwargs
        assert env.unwrapped.normalize_action
        env.close()
    # The physical boxes stay reachable.
    raw = ERS7WalkEnv(normalize_action=False)
    np.testing.assert_array_equal(raw.action_space.low,
                                  raw.model.actuator_ctrlrange[:, 0].astype(np.float32))
    np.testing.assert_array_equal(raw.action_space.high,
                                  raw.model.actuator_ctrlrange[:, 1].astype(np.float32))
    res = ERS7WalkEnv(residual=True, residual_bound=0.2, normalize_action=False)
    np.testing.assert_allclose(res.action_space.high, 0.2)


def test_spaces_and_names():
    env = ERS7WalkEnv(normalize_action=False)
    assert env.observation_space.shape == (30,) and env.observation_space.dtype == np.float32
    assert env.action_space.shape == (12,) and env.action_space.dtype == np.float32
    np.testing.assert_allclose(env.action_space.low, env.model.actuator_ctrlrange[:, 0],
                               rtol=1e-6)
    names = observation_names()
    assert len(names) == 30 and names[0] == "lf_j1_angle [rad]"
    assert names[12] == "lf_j1_velocity [rad/s]" and names[24] == "accel_x [m/s²]"
    res = ERS7WalkEnv(residual=True, residual_bound=0.2, normalize_action=False)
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
    env = ERS7WalkEnv(normalize_action=False)  # actions in radians
    env.reset(seed=0)
    stand = env.standing_targets.astype(np.float32)
    for _ in range(round(1.0 / env.frame)):
        _, _, terminated, truncated, info = env.step(stand)
        assert not terminated and not truncated
        assert info["up_z"] > 0.95 and info["trunk_pos"][2] > 0.09
    assert abs(info["progress_mm"]) < 1.0


def test_upside_down_terminates_at_once():
    env = ERS7WalkEnv(normalize_action=False)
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
    env = ERS7WalkEnv(normalize_action=False)
    # a 12 N s shove of a 1.6 kg robot (shorter ones slide it on its casing)
    fell_at, push_end = _push(env, 40.0, 0.3)
    assert fell_at is not None and fell_at > push_end  # it falls by itself, after the shove
    assert _push(env, 10.0, 0.1, frames=150)[0] is None  # a light one it stands


def test_truncation_after_max_seconds():
    env = ERS7WalkEnv(max_seconds=0.08, normalize_action=False)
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
    # a complex action (its imaginary part would be dropped), an object or text one:
    # the dtype is named, not "NaN or infinite"
    for bad, dtype in ((np.full(12, 0.1 + 0.5j), "complex128"),
                       (np.array([0.1] * 11 + [None], dtype=object), "object"),
                       (np.array(["0.1"] * 12), "<U3")):
        with pytest.raises(ValueError, match=f"action has dtype {dtype}; an array of real"):
            env.step(bad)
    with pytest.raises(ValueError, match="render_mode"):
        ERS7WalkEnv(render_mode="ansi")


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
    # No display either: check_env's render check makes the env in each declared
    # mode, rgb_array first, which passes; then human, which needs a display and
    # fails there with the env's one-line SetupError (with a display it passes).
    code = ("import gymnasium, warnings, zmpgait.envs\n"
            "from gymnasium.utils.env_checker import check_env\n"
            "from zmpgait.errors import SetupError\n"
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
            "assert env.unwrapped.metadata['render_modes'] == ['rgb_array', 'human']\n"
            "with warnings.catch_warnings(record=True) as caught:\n"
            "    warnings.simplefilter('always')\n"
            "    try:\n"
            "        check_env(gymnasium.make('zmpgait/ERS7Walk-v0', residual=True, "
            "max_seconds=0.1).unwrapped)\n"
            "    except SetupError as exc:\n"
            "        assert str(exc).startswith(\"render_mode='human'\"), exc\n"
            "    else:\n"
            "        raise AssertionError('human mode made without a display')\n"
            "assert not caught, [str(w.message) for w in caught]\n"
            "print('OK')\n")
    env = {k: v for k, v in os.environ.items()
           if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")}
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
    norm = ERS7WalkEnv(max_seconds=0.2)  # normalised: the default
    raw = ERS7WalkEnv(normalize_action=False, max_seconds=0.2)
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
    res_n = ERS7WalkEnv(residual=True, residual_bound=0.2)
    res_r = ERS7WalkEnv(residual=True, residual_bound=0.2, normalize_action=False)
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


def _printed(exe, code: str, cwd) -> list[str]:
    """What ``code`` prints (split into words), run by the venv's own Python."""
    out = subprocess.run([str(exe), "-c", code], capture_output=True, text=True, timeout=60,
                         cwd=cwd)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout.split()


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
            "print(e.spec.id, e.spec.entry_point, e.spec.max_episode_steps, "
            "e.reset(seed=0)[0].shape)\n")
    assert _printed(exe, code, tmp_path) == [ENV_ID, "zmpgait.envs.ers7_walk:ERS7WalkEnv",
                                             str(MAX_EPISODE_STEPS), "(30,)"]


def test_a_look_up_before_the_import_leaves_the_hook_in_place(tmp_path):
    """``importlib.util.find_spec("gymnasium")`` first (as a library checking for an
    optional dependency does), then the import: the id is registered."""
    exe = _venv_python()
    code = ("import importlib.util, sys\n"
            "assert importlib.util.find_spec('gymnasium') is not None\n"
            "assert importlib.util.find_spec('gymnasium') is not None  # twice\n"
            "import gymnasium as g\n"
            "assert 'zmpgait' not in sys.modules\n"
            "assert type(g.__spec__.loader).__name__ == 'SourceFileLoader'\n"
            "assert not any(type(f).__name__ == '_GymnasiumFinder' for f in sys.meta_path)\n"
            "print(g.spec('zmpgait/ERS7Walk-v0').entry_point)\n")
    assert _printed(exe, code, tmp_path) == ["zmpgait.envs.ers7_walk:ERS7WalkEnv"]


def test_the_hook_registers_what_zmpgait_envs_registers():
    from zmpgait.envs import _gymnasium_hook as hook

    assert hook.ENV_ID == ENV_ID
    assert gymnasium.spec(ENV_ID).entry_point == hook.ENTRY_POINT
    assert gymnasium.spec(ENV_ID).max_episode_steps == hook.MAX_EPISODE_STEPS == MAX_EPISODE_STEPS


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
    # One row per evaluation, none twice; then the final comparison's own line.
    rows = [line.split()[0] for line in run.stdout.splitlines() if " steps  policy " in line]
    assert rows == ["0", "128", "256"], run.stdout
    assert run.stdout.splitlines()[-1].startswith("final policy "), run.stdout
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


# -- Gymnasium habits: episode length, render modes ---------------------------


def test_registered_max_episode_steps_is_the_default_episode():
    env = ERS7WalkEnv()
    assert env.n_frames == round(10.0 / env.frame) == 1250  # default max_seconds 10 s, 8 ms
    assert gymnasium.spec(ENV_ID).max_episode_steps == MAX_EPISODE_STEPS == env.n_frames
    made = gymnasium.make(ENV_ID)
    assert made.spec.max_episode_steps == env.n_frames
    made.close()


def _truncation_step(env, action, limit):
    """The step (1-based) of the first ``truncated``, and whether anything ended before."""
    env.reset(seed=0)
    for k in range(1, limit + 1):
        _, _, terminated, truncated, _ = env.step(action)
        assert not terminated, k
        if truncated:
            return k
    return None


def test_truncation_arrives_at_max_episode_steps_exactly():
    stand = ERS7WalkEnv().standing_targets.astype(np.float32)
    # The registered TimeLimit and the env's own truncation end the default
    # episode on the same step: 1250, not 1249 or 1251.
    made = gymnasium.make(ENV_ID, normalize_action=False)
    assert _truncation_step(made, stand, 1300) == made.spec.max_episode_steps == 1250
    own = gymnasium.make(ENV_ID, normalize_action=False, max_episode_steps=-1)  # no TimeLimit
    assert own.spec.max_episode_steps is None
    assert _truncation_step(own, stand, 1300) == 1250
    # A shorter max_seconds: the env truncates itself, before the TimeLimit.
    short = gymnasium.make(ENV_ID, normalize_action=False, max_seconds=0.8)
    assert _truncation_step(short, stand, 1300) == 100
    # A longer one needs its count given to make (docs/gym.md); without it the
    # registered TimeLimit ends the episode at the default's 1250 steps.
    long = gymnasium.make(ENV_ID, normalize_action=False, max_seconds=10.4,
                          max_episode_steps=1300)
    assert _truncation_step(long, stand, 1400) == 1300
    capped = gymnasium.make(ENV_ID, normalize_action=False, max_seconds=10.4)
    assert _truncation_step(capped, stand, 1400) == 1250
    for env in (made, own, short, long, capped):
        env.close()


def test_render_metadata_matches_the_step_rate():
    env = ERS7WalkEnv()
    assert env.metadata["render_modes"] == ["rgb_array", "human"]
    assert env.metadata["render_fps"] == 1.0 / env.frame == 125


@pytest.mark.skipif(sys.platform.startswith(("win", "darwin")),
                    reason="the display check is for X11 and Wayland")
def test_human_render_mode_without_a_display_is_one_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(SetupError) as info:
        gymnasium.make(ENV_ID, render_mode="human")
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("render_mode='human': ")
    assert "DISPLAY" in msg and "render_mode='rgb_array'" in msg
    # As a script sees it: the traceback ends in that one line, nothing chained.
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    code = ("import gymnasium, zmpgait.envs\n"
            "gymnasium.make('zmpgait/ERS7Walk-v0', render_mode='human')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, env=env)
    assert out.returncode == 1
    lines = out.stderr.strip().splitlines()
    assert lines[-1] == f"zmpgait.outputs.view.ViewerError: {msg}", out.stderr[-2000:]
    assert "During handling" not in out.stderr and "GLFW" not in out.stderr


class _FakeViewer:
    """``mujoco.viewer.launch_passive``'s handle, headless: it records what it is sent."""

    def __init__(self, model, data, **kwargs):
        self.model, self.data, self.kwargs = model, data, kwargs
        self.cam = mujoco.MjvCamera()
        self.synced: list[np.ndarray] = []
        self.sync_times: list[float] = []
        self.running, self.closed, self.locked = True, 0, False

    def lock(self):
        import contextlib

        @contextlib.contextmanager
        def held():
            self.locked = True
            yield
            self.locked = False
        return held()

    def sync(self):
        import time

        assert not self.locked
        self.synced.append(self.data.qpos.copy())
        self.sync_times.append(time.perf_counter())

    def is_running(self):
        return self.running

    def close(self):
        self.closed += 1


def test_human_render_mode_shows_every_frame_in_real_time(monkeypatch):
    import mujoco.viewer

    import zmpgait.envs.ers7_walk as walk
    from zmpgait.sim.randomize import RandomizationConfig

    handles: list[_FakeViewer] = []

    def launch(model, data, **kwargs):
        handles.append(_FakeViewer(model, data, **kwargs))
        return handles[-1]

    monkeypatch.setattr(walk, "_check_human_display", lambda: None)  # as with a display
    monkeypatch.setattr(mujoco.viewer, "launch_passive", launch)
    env = gymnasium.make(ENV_ID, render_mode="human", residual=True, max_seconds=0.2,
                         randomize=RandomizationConfig(mass=0.2))
    env.reset(seed=1)
    assert len(handles) == 1 and not env.unwrapped._window.closed_by_user
    h = handles[0]
    assert h.kwargs == {"show_left_ui": False, "show_right_ui": False}
    assert h.model is not env.unwrapped.model  # a mirror: the viewer never touches the physics
    assert h.cam.type == mujoco.mjtCamera.mjCAMERA_TRACKING
    n, truncated = 0, False
    while not truncated:
        _, _, terminated, truncated, _ = env.step(np.zeros(12, np.float32))
        assert not terminated
        n += 1
        np.testing.assert_array_equal(h.synced[-1], env.unwrapped.data.qpos)
    assert n == 25 and len(h.synced) == 1 + n  # the reset's frame, then every step's
    # Paced at the step rate: 25 frames of 8 ms take 0.2 s of wall time.
    assert h.sync_times[-1] - h.sync_times[0] >= 0.95 * n * env.unwrapped.frame
    assert env.render() is None and len(h.synced) == 2 + n
    env.reset(seed=2)  # a new randomised model each episode: the same window
    assert len(handles) == 1 and len(h.synced) == 3 + n
    h.running = False  # its user closed the window: the env goes on without it
    env.step(np.zeros(12, np.float32))
    assert h.closed == 1 and len(h.synced) == 3 + n and len(handles) == 1
    env.step(np.zeros(12, np.float32))
    env.close()
    assert h.closed == 1 and len(handles) == 1


def test_human_render_mode_window_closes_with_the_env(monkeypatch):
    import mujoco.viewer
    from gymnasium.utils.passive_env_checker import env_render_passive_checker

    import zmpgait.envs.ers7_walk as walk

    handles: list[_FakeViewer] = []
    monkeypatch.setattr(walk, "_check_human_display", lambda: None)
    monkeypatch.setattr(mujoco.viewer, "launch_passive",
                        lambda m, d, **kw: handles.append(_FakeViewer(m, d, **kw)) or handles[-1])
    env = gymnasium.make(ENV_ID, render_mode="human", max_seconds=0.1)
    env.reset(seed=0)
    assert env_render_passive_checker(env.unwrapped) is None  # human: render() returns None
    env.close()
    assert [h.closed for h in handles] == [1]


def test_train_ppo_help_shows_the_defaults():
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "train_ppo.py"), "--help"],
                         capture_output=True, text=True, timeout=60, check=True).stdout
    flat = " ".join(out.split())
    for shown in ("(default: runs/gym-ppo)", "(default: 393216)", "(default: 0)",
                  "(default: 0.1)", "(default: 10.0)", "(default: 2048)", "(default: 65536)",
                  "(default: 20)"):
        assert shown in flat, shown
    assert flat.count("(default:") == 13  # every option but --help


def test_human_render_mode_and_full_check_env_on_a_virtual_display():
    """Under Xvfb: a real ``mujoco.viewer`` window, paced at the step rate, and
    ``check_env``'s whole render check (both modes) passing with no warning."""
    import shutil

    if sys.platform.startswith(("win", "darwin")) or shutil.which("xvfb-run") is None:
        pytest.skip("no xvfb-run (Debian: apt-get install xvfb)")
    code = ("import time, warnings, numpy as np, gymnasium, zmpgait.envs\n"
            "from gymnasium.utils.env_checker import check_env\n"
            "env = gymnasium.make('zmpgait/ERS7Walk-v0', render_mode='human', residual=True, "
            "max_seconds=0.4)\n"
            "env.reset(seed=0)\n"
            "assert env.unwrapped._window.handle.is_running()\n"
            "t0, n, done = time.perf_counter(), 0, False\n"
            "while not done:\n"
            "    *_, term, trunc, _ = env.step(np.zeros(12, np.float32)); n += 1\n"
            "    done = term or trunc\n"
            "wall = time.perf_counter() - t0\n"
            "assert n == 50 and wall >= 0.38, (n, wall)\n"
            "assert env.render() is None\n"
            "env.close(); assert env.unwrapped._window.handle is None\n"
            "with warnings.catch_warnings(record=True) as caught:\n"
            "    warnings.simplefilter('always')\n"
            "    check_env(gymnasium.make('zmpgait/ERS7Walk-v0', max_seconds=0.2).unwrapped)\n"
            "assert not caught, [str(w.message) for w in caught]\n"
            "print('OK', n, round(wall, 3))\n")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 1024x768x24", sys.executable,
                          "-c", code], capture_output=True, text=True, timeout=180, env=env)
    if out.returncode != 0 and ("GLX" in out.stderr or "GLFW" in out.stderr):
        pytest.skip(f"no OpenGL window on Xvfb: {out.stderr.strip().splitlines()[-1]}")
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("OK 50"), out.stdout
