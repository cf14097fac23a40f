"""``zmpgait/ERS7Walk-v0``: the ERS-7 on the carpet as a Gymnasium environment.

One ``step`` is one 8 ms motion frame: the action's twelve joint targets are
held for the frame's physics steps (``mj_step`` in a Python loop, 4 steps of
2 ms), exactly as a trial's rollout holds a frame's targets
(:mod:`zmpgait.sim.trial`). The start pose, its seeded perturbation, the
sensors, the fall rule and the reward's terms are the trials' and the
fitness's own (:mod:`zmpgait.measure.metrics`), taken per frame; docs/gym.md has the
tables. With ``randomize``, every episode walks a robot and carpet drawn from
its seed, as a randomised trial of that seed does (:mod:`zmpgait.sim.randomize`).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from zmpgait.envs.window import HumanWindow
from zmpgait.envs.window import check_human_display as _check_human_display
from zmpgait.gait.params import GaitParams
from zmpgait.gait.planners import make_planner
from zmpgait.gait.presets import preset
from zmpgait.measure.metrics import FitnessWeights, MetricsConfig, fall_time, image_rotation_rate
from zmpgait.robot.ers7 import JOINTS, LEGS, RobotDescription, ers7
from zmpgait.sim.randomize import RandomizationConfig, apply, draw, noise_rng, robot_bodies
from zmpgait.sim.trace import SensorLayout, Trace
from zmpgait.sim.trial import TrialConfig, amplitude_envelope
from zmpgait.sim.world import World, build_model, carpet

DEFAULT_WEIGHTS = FitnessWeights()
"""Reward weights: the fitness's ``v - δ - σ - μ`` with each term as the robot
computes it (σ in m/s² per reading, μ a rate), as ``zmpgait evolve`` scores."""

OBS_BOUNDS: dict[str, float] = {
    "angle": math.pi,  # [rad] joint angles (the limits span -2.27 .. 2.27)
    "velocity": 100.0,  # [rad/s] joint velocities
    "accel": 1000.0,  # [m/s²] accelerometer
    "gyro": 50.0,  # [rad/s] gyro
}
"""Observation bounds per group; readings are clipped into them (a walk, a
random policy or a fall stays far inside: docs/gym.md)."""

_QUANTITIES: tuple[tuple[str, str], ...] = (("angle", "rad"), ("velocity", "rad/s"))


def observation_names() -> tuple[str, ...]:
    """Names of the observation's 30 entries, in order, with their units."""
    joints = [f"{leg}_{j}" for leg in LEGS for j in JOINTS]
    names = [f"{j}_{q} [{u}]" for q, u in _QUANTITIES for j in joints]
    names += [f"accel_{a} [m/s²]" for a in "xyz"] + [f"gyro_{a} [rad/s]" for a in "xyz"]
    return tuple(names)


class _FrameSample:
    """One frame's trunk reading, in the shape :func:`zmpgait.measure.metrics.fall_time`
    reads a :class:`~zmpgait.sim.trace.Trace`: the env applies the trials' own
    fall rule, not a copy of it."""

    __slots__ = ("t", "trunk_pos", "trunk_quat")
    up_z = Trace.up_z  # the trace's tilt measure (z of the body's up axis)

    def __init__(self, t: float, pos: NDArray, quat: NDArray) -> None:
        self.t = np.array([t])
        self.trunk_pos = pos[None]
        self.trunk_quat = quat[None]


class ERS7WalkEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """The simulated ERS-7 walking on the carpet, one motion frame per step.

    Observation (float32, 30): the 12 leg joint angles [rad] and velocities
    [rad/s] (actuator order: ``lf, rf, lh, rh`` x ``j1, j2, j3``), the body
    accelerometer [m/s²] and gyro [rad/s] (sensors ``body_accel``,
    ``body_gyro``), read at the frame's end as a trial's trace reads them.

    Action (float32, 12): by default (``normalize_action=True``) in
    ``[-1, 1]``, mapped affinely onto the mode's physical box: the joint
    targets [rad] of the frame, within the joint limits; with
    ``residual=True`` a residual in ``[-residual_bound, residual_bound]``
    [rad] added to the gait's planned targets of the frame (settle, ramp,
    walk as in a trial), the sum clipped into the limits. With
    ``normalize_action=False`` the action space is that physical box itself.

    Reward per frame: ``frame * (w_v v - w_δ δ - w_σ σ - w_μ μ)`` with the
    fitness terms taken per frame (forward speed v [mm/s], direction
    deviation δ [deg], accelerometer change σ [m/s² per reading],
    head-camera frame loss μ [rate, 0 or 1]); minus ``fall_penalty`` on the
    frame the robot falls or the simulation diverges. Its unit is mm (of
    forward travel, or its equivalent); ``info`` holds every term.

    Termination: the trials' fall rule (:func:`zmpgait.measure.metrics.fall_time`:
    body origin below ``metrics.fall_height`` or tilted beyond
    ``metrics.fall_tilt_deg``), or a diverged simulation. Truncation: after
    ``max_seconds``, at step ``n_frames`` (``zmpgait/ERS7Walk-v0`` is
    registered with ``max_episode_steps`` the default's 1250; docs/gym.md).

    Args:
        gait: gait parameters or a preset name (default ``trot``): the start
            pose, the residual mode's planned targets and δ's window (its period).
        planner: the gait's planner (default: the gait's own).
        command: the walk command ``(forward_mm_s, left_mm_s, turn_deg_s)``
            [mm/s, mm/s to the left, deg/s counter-clockwise] applied to the
            gait by :meth:`~zmpgait.gait.params.GaitParams.with_command`; None
            (or a None entry) keeps the gait's own. The reward is unchanged:
            its v and δ are along the start heading.
        residual: actions are residuals on the gait's planned targets.
        residual_bound: bound of a residual [rad].
        normalize_action: the action box is ``[-1, 1]^12`` (the default),
            mapped affinely onto the mode's own box (the joint limits, or
            ``±residual_bound``): ``-1`` is its low end, ``+1`` its high end;
            entries outside ``[-1, 1]`` are clipped. False: the action space
            is the mode's own box, in radians. ``info["targets"]`` holds the
            joint targets applied either way.
        max_seconds: episode length [s] (truncation).
        settle, ramp: the residual mode's plan: standing time, then the time
            over which stride and lift grow to full [s] (a trial's defaults).
        start_yaw_deg, start_joint_deg: std of the seeded start heading and
            joint-angle offsets [deg] (as :class:`~zmpgait.sim.trial.TrialConfig`'s).
        weights: reward weights (default :data:`DEFAULT_WEIGHTS`).
        fall_penalty: reward lost on the frame of a fall [mm].
        min_travel_mm: δ counts only where the body moved this far over the
            trailing gait cycle [mm] (a standing robot has no direction).
        metrics: fall rule and blur threshold (default :class:`MetricsConfig`).
        robot, world: the robot (default ERS-7) and world (default carpet).
        randomize: domain randomisation per episode (None: the nominal robot):
            reset draws the carpet and casing friction, link masses and CoMs,
            servo constants and start push from the episode seed, the same draw
            as a randomised trial of that seed
            (:class:`~zmpgait.sim.randomize.RandomizedSimulator`), and adds
            accelerometer and gyro noise to every frame's readings (observation
            and reward); ``info["randomization"]`` holds the draw. Its
            ``trials`` and ``aggregate`` are not used here.
        render_mode: None, ``"rgb_array"`` (:meth:`render` returns an image)
            or ``"human"`` (a ``mujoco.viewer`` window shows every frame, in
            real time; it needs a display: without one the constructor raises
            :class:`~zmpgait.outputs.view.ViewerError`, a
            :class:`~zmpgait.errors.SetupError`).
        width, height: rendered image size [px] (``rgb_array``).
        camera: MJCF camera of ``rgb_array`` renders (``track`` follows the robot).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"],
                                          "render_fps": 125}
    """Render modes, and the frame rate: one frame per step, 1 / 8 ms (an env
    on a robot of another ``motion_frame`` has its own, in its instance's
    ``metadata``)."""

    def __init__(self, gait: GaitParams | str = "trot", planner: str | None = None,
                 residual: bool = False, residual_bound: float = 0.1,
                 normalize_action: bool = True,
                 max_seconds: float = 10.0, settle: float = 0.3, ramp: float = 1.0,
                 start_yaw_deg: float = 1.0, start_joint_deg: float = 0.5,
                 weights: FitnessWeights | None = None, fall_penalty: float = 500.0,
                 min_travel_mm: float = 5.0, metrics: MetricsConfig | None = None,
                 robot: RobotDescription | None = None, world: World | None = None,
                 randomize: RandomizationConfig | None = None,
                 render_mode: str | None = None, width: int = 640, height: int = 480,
                 camera: str = "track",
                 command: tuple[float | None, float | None, float | None] | None = None
                 ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError("render_mode must be None, 'rgb_array' or 'human', got "
                             f"{render_mode!r}")
        if render_mode == "human":
            _check_human_display()  # before the model is built: fail fast, in one line
        if not 0.0 < residual_bound <= 1.0:
            raise ValueError(f"residual_bound = {residual_bound} rad is outside (0, 1]")
        if not 0.0 < max_seconds <= 600.0:
            raise ValueError(f"max_seconds = {max_seconds} s is outside (0, 600]")
        if not (math.isfinite(fall_penalty) and fall_penalty >= 0.0):
            raise ValueError(f"fall_penalty = {fall_penalty} must be finite and >= 0")
        if not (math.isfinite(min_travel_mm) and min_travel_mm >= 0.0):
            raise ValueError(f"min_travel_mm = {min_travel_mm} must be finite and >= 0")
        if randomize is not None and not isinstance(randomize, RandomizationConfig):
            raise ValueError(f"randomize = {randomize!r} must be a RandomizationConfig or None")
        # Settle, ramp and the start perturbation are checked as a trial's are.
        self._start = TrialConfig(settle=settle, ramp=ramp, start_yaw_deg=start_yaw_deg,
                                  start_joint_deg=start_joint_deg)
        self.gait = preset(gait) if isinstance(gait, str) else gait
        if command is not None:
            if not isinstance(command, tuple | list) or len(command) != 3:
                raise ValueError(f"command = {command!r} must be (forward_mm_s, left_mm_s, "
                                 "turn_deg_s)")
            self.gait = self.gait.with_command(*command)
        self.command: tuple[float, float, float] = (
            self.gait.planned_speed, self.gait.planned_lateral_speed,
            self.gait.planned_turn_rate)
        """The gait's walk command (forward [mm/s], left [mm/s], turn [deg/s])."""
        self.robot = robot or ers7()
        self.world = world or carpet()
        self.weights = weights or DEFAULT_WEIGHTS
        self.metrics = metrics or MetricsConfig(cop_support=False)
        self.residual = bool(residual)
        self.residual_bound = float(residual_bound)
        self.fall_penalty = float(fall_penalty)
        self.min_travel = min_travel_mm * 1e-3
        self.render_mode = render_mode
        self._size = (int(height), int(width))
        self._camera = camera

        self.model = build_model(self.robot, self.world)
        self.nominal_model = self.model
        """The robot's compiled model; with ``randomize``, each episode runs a copy."""
        self.randomize = randomize
        self._links = robot_bodies(self.model)
        self._noise: np.random.Generator | None = None
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.frame = self.robot.motion_frame
        fps = 1.0 / self.frame
        if fps != type(self).metadata["render_fps"]:
            self.metadata = {**type(self).metadata,
                             "render_fps": round(fps) if abs(fps - round(fps)) < 1e-9 else fps}
        self.n_sub = round(self.frame / m.opt.timestep)
        self.n_frames = max(1, round(max_seconds / self.frame))
        self._fresh_data = bool(m.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP)
        layout = SensorLayout.of(m)
        self._s = {k: layout.slices[k] for k in (
            "body_accel", "body_gyro", "head_gyro", "trunk_pos", "trunk_quat")}
        joints = m.actuator_trnid[:, 0]
        self._qadr = m.jnt_qposadr[joints].copy()
        self._dadr = m.jnt_dofadr[joints].copy()
        self._lo = m.actuator_ctrlrange[:, 0].copy()
        self._hi = m.actuator_ctrlrange[:, 1].copy()

        # The gait's plan over the episode, a trial's controls frame by frame.
        self.planner = make_planner(self.gait, self.robot, planner)
        t = np.arange(self.n_frames) * self.frame
        amp = amplitude_envelope(t, self._start)
        self.planned_targets: NDArray = self.planner.joint_targets(
            np.maximum(t - self._start.settle, 0.0), amp)
        """The gait's joint targets per frame, ``(n_frames, 12)`` [rad]."""
        self.standing_targets: NDArray = self.planner.joint_targets(
            np.zeros(1), np.zeros(1))[0]
        """Joint targets of the standing start pose, ``(12,)`` [rad]."""

        self._lag = max(1, round(self.gait.timing.period / self.frame))
        self._n_cam = max(1, round(1.0 / (TrialConfig().camera_rate * self.frame)))

        if self.residual:
            lo, hi = np.full(m.nu, -self.residual_bound), np.full(m.nu, self.residual_bound)
        else:
            lo, hi = self._lo, self._hi
        self.normalize_action = bool(normalize_action)
        # action = mid + half * normalised action: -1 -> lo, +1 -> hi [rad]
        self._a_mid, self._a_half = (hi + lo) / 2.0, (hi - lo) / 2.0
        if self.normalize_action:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(m.nu,), dtype=np.float32)
        else:
            self.action_space = spaces.Box(lo.astype(np.float32), hi.astype(np.float32),
                                           dtype=np.float32)
        bound = np.concatenate([np.full(m.nu, OBS_BOUNDS["angle"]),
                                np.full(m.nu, OBS_BOUNDS["velocity"]),
                                np.full(3, OBS_BOUNDS["accel"]),
                                np.full(3, OBS_BOUNDS["gyro"])]).astype(np.float32)
        self._obs_bound = bound
        self.observation_space = spaces.Box(-bound, bound, dtype=np.float32)

        self._renderer: mujoco.Renderer | None = None
        self._window = HumanWindow(self.nominal_model, self.frame) if render_mode == "human" \
            else None
        self._k: int | None = None  # frames since reset; None before the first reset

    # -- readings -----------------------------------------------------------
    def _read(self, name: str) -> NDArray:
        return self.data.sensordata[self._s[name]]

    def _raw_obs(self) -> NDArray:
        d = self.data
        return np.concatenate([d.qpos[self._qadr], d.qvel[self._dadr],
                               self._read("body_accel"), self._read("body_gyro")])

    def _obs(self, raw: NDArray | None = None) -> NDArray[np.float32]:
        raw = self._raw_obs() if raw is None else raw
        if not np.isfinite(raw).all():  # only after a blow-up MuJoCo did not catch
            raw = np.nan_to_num(raw, nan=0.0)
        return np.clip(raw, -self._obs_bound, self._obs_bound).astype(np.float32)

    @property
    def observation_names(self) -> tuple[str, ...]:
        """Names (with units) of the observation's entries."""
        return observation_names()

    # -- gymnasium API ------------------------------------------------------
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[NDArray[np.float32], dict]:
        """Stand the robot in the gait's pose, paws 1 mm above the carpet.

        The start heading and joint offsets are drawn from the episode seed:
        ``seed`` if given (the same stream as a trial of that seed,
        :meth:`zmpgait.sim.trial.Simulator.initial_state`), else a number
        drawn from the env's generator. ``info["episode_seed"]`` is the seed.
        """
        super().reset(seed=seed)
        episode_seed = (int(seed) if seed is not None
                        else int(self.np_random.integers(0, 2**32)))
        info: dict[str, Any] = {"episode_seed": episode_seed}
        rand = self.randomize
        drawn = None
        if rand is not None:
            drawn = draw(rand, episode_seed, len(self._links), self.nominal_model.nu)
            self.model = apply(self.nominal_model, drawn, rand, self.robot.servo)
            self.data = mujoco.MjData(self.model)
            self._noise = (noise_rng(episode_seed)
                           if rand.accel_noise > 0 or rand.gyro_noise > 0 else None)
            info["randomization"] = drawn.as_dict()
        elif self._fresh_data:  # sleeping bodies keep their state in mjData
            self.data = mujoco.MjData(self.model)
        m, d, cfg = self.model, self.data, self._start
        mujoco.mj_resetData(m, d)
        yaw, dq = 0.0, np.zeros(m.nu)
        if cfg.start_yaw_deg > 0 or cfg.start_joint_deg > 0:
            rng = np.random.default_rng(np.random.SeedSequence([episode_seed, 1]))
            yaw = math.radians(cfg.start_yaw_deg) * rng.normal()
            dq = math.radians(cfg.start_joint_deg) * rng.normal(size=m.nu)
        pose = self.planner.pose
        d.qpos[:3] = (0.0, 0.0, pose.height + 0.001)
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]),
                           np.array([math.cos(pose.pitch / 2), 0.0,
                                     math.sin(pose.pitch / 2), 0.0]))
        d.qpos[3:7] = quat
        d.qpos[self._qadr] = self.standing_targets + dq
        d.ctrl[:] = self.standing_targets
        if drawn is not None and drawn.push.any():
            d.qvel[:2] += drawn.push  # free joint: world-frame linear velocity
        mujoco.mj_forward(m, d)

        self._k = 0
        w, x, y, z = self._read("trunk_quat")
        self._yaw0 = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        self._u = np.array([math.cos(self._yaw0), math.sin(self._yaw0)])
        p0 = self._read("trunk_pos")[:2].copy()
        self._p = p0
        self._trail: deque[NDArray] = deque([p0], maxlen=self._lag + 1)
        self._accel: NDArray | None = None  # the last frame's accelerometer reading
        self._head: deque[float] = deque(maxlen=self._n_cam)
        if self.render_mode == "rgb_array":
            self._ensure_renderer()
        elif self._window is not None:
            self._window.show(self.data, 0)
        info["time"] = float(d.time)
        return self._obs(), info

    def step(self, action: NDArray) -> tuple[NDArray[np.float32], float, bool, bool, dict]:
        if self._k is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action)
        if a.dtype.kind not in "biuf":  # complex (its imaginary part), object, text
            raise ValueError(f"action has dtype {a.dtype}; an array of real numbers (float, "
                             "int or bool) is expected")
        a = a.astype(np.float64)
        if a.shape != (self.model.nu,):
            raise ValueError(f"action must have shape ({self.model.nu},), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("action has NaN or infinite entries")
        if self.normalize_action:
            a = self._a_mid + self._a_half * np.clip(a, -1.0, 1.0)
        if self.residual:
            base = self.planned_targets[min(self._k, self.n_frames - 1)]
            a = base + np.clip(a, -self.residual_bound, self.residual_bound)
        targets = np.clip(a, self._lo, self._hi)

        m, d = self.model, self.data
        d.ctrl[:] = targets
        for _ in range(self.n_sub):
            mujoco.mj_step(m, d)
        self._k += 1
        t = self._k * self.n_sub * m.opt.timestep
        # MuJoCo resets mjData when the simulation blows up; time then jumps back.
        raw = self._raw_obs()
        head_gyro = self._read("head_gyro")
        if self._noise is not None and self.randomize is not None:
            r = self.randomize  # accelerometer, body gyro, head gyro: as a trace's noise
            raw[-6:-3] += r.accel_noise * self._noise.normal(size=3)
            raw[-3:] += r.gyro_noise * self._noise.normal(size=3)
            head_gyro = head_gyro + r.gyro_noise * self._noise.normal(size=3)
        pos, quat = self._read("trunk_pos"), self._read("trunk_quat")
        diverged = (abs(d.time - t) > 0.5 * m.opt.timestep or not np.isfinite(raw).all()
                    or not np.isfinite(pos).all() or not np.isfinite(quat).all())
        sample = _FrameSample(t, pos, quat)
        fell = not diverged and fall_time(sample, self.metrics) is not None

        if diverged:
            v = dev = sigma = mu = 0.0
            progress = 0.0
        else:
            p = pos[:2].copy()
            progress = float((p - self._p) @ self._u)  # [m] along the planned heading
            v = progress / self.frame * 1e3
            self._p = p
            self._trail.append(p)
            dx, dy = (p - self._trail[0]).tolist()  # over the trailing gait cycle
            dev = 0.0
            if math.hypot(dx, dy) >= self.min_travel:
                ang = math.atan2(dy, dx) - self._yaw0
                dev = abs(math.degrees((ang + math.pi) % (2 * math.pi) - math.pi))
            accel = raw[-6:-3]
            # Between frame-end readings, as a trace has them: none before frame 1.
            sigma = (0.0 if self._accel is None
                     else math.dist(accel.tolist(), self._accel.tolist()))
            self._accel = accel
            self._head.append(float(image_rotation_rate(head_gyro)))
            blurred = sum(self._head) / len(self._head) > self.metrics.blur_threshold
            mu = 1.0 if blurred else 0.0
        w = self.weights
        terms = {
            "speed": self.frame * w.speed * v,
            "direction_deviation": -self.frame * w.direction * dev,
            "accel_change": -self.frame * w.accel_change * sigma,
            "frame_loss": -self.frame * w.frame_loss * mu,
            "fall": -self.fall_penalty if (fell or diverged) else 0.0,
        }
        reward = float(sum(terms.values()))
        terminated = bool(fell or diverged)
        truncated = bool(not terminated and self._k >= self.n_frames)
        info = {
            "time": t,
            "progress_mm": progress * 1e3,
            "speed_mm_s": v,
            "direction_deviation_deg": dev,
            "accel_change": sigma,
            "frame_loss": mu,
            "reward_terms": terms,
            "fell": fell,
            "diverged": diverged,
            "trunk_pos": pos.copy(),
            "up_z": float(sample.up_z[0]),
            "targets": targets,
        }
        if self._window is not None:
            self._window.show(self.data, self._k)
        return self._obs(raw), reward, terminated, truncated, info

    # -- rendering ----------------------------------------------------------
    def _ensure_renderer(self) -> mujoco.Renderer:
        if self._renderer is None:
            height, width = self._size
            from zmpgait.outputs.render.look import SunFollower, tune

            tune(self.model, width, height)  # the videos' look: no shadow artefacts, cheap
            self._sun = SunFollower(self.model)
            from zmpgait.envs.offscreen import make_renderer

            # The videos' backend choice (EGL, then OSMesa), not MuJoCo's GLFW default.
            self._renderer = make_renderer(self.model, height, width)
        return self._renderer

    def render(self) -> NDArray[np.uint8] | None:
        """``rgb_array``: an RGB image ``(height, width, 3)`` of the scene.
        ``human``: None; the window shows each frame as ``reset`` and ``step``
        make it (this re-sends the current one). No render mode: None, with a
        warning."""
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; make the env with "
                            "render_mode='rgb_array' or 'human'")
            return None
        if self._window is not None:
            if self._k is not None:
                self._window.show(self.data, self._k, pace=False)
            return None
        renderer = self._ensure_renderer()
        self._sun(self.data)
        renderer.update_scene(self.data, camera=self._camera)
        return renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._window is not None:
            self._window.close()

