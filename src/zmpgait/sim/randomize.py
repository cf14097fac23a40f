"""Domain randomisation: every trial walks a slightly different robot and carpet.

Each trial's randomisation is drawn from its seed alone (NumPy
``SeedSequence([seed, TAG, stream])``, one stream per component, so changing
one range leaves the others' draws unchanged), and applied to a copy of the
compiled model; the gait's controls stay those planned for the nominal robot
(the controller does not know the robot it runs on). What is drawn
(:class:`RandomizationConfig`; docs/robust.md gives the sources):

- carpet friction: the floor's (and fixed sticks') sliding friction, which is
  the paw pads' contact friction, times ``1 + friction * U(-1, 1)``; the
  casing's likewise with ``casing_friction``;
- link masses: each robot body's mass times ``1 + mass * U(-1, 1)``, its
  inertia scaled alike (same shape, another density);
- CoM offsets: each body's CoM moved by ``com_mm * U(-1, 1)`` per axis [mm];
- servo constants (``gain_scale``, ``stall_torque``, ``no_load_speed``)
  together, from the calibration's joint posterior
  (:func:`zmpgait.sim.calibration.recorded_draws`): one of its joint draws,
  picked uniformly, brought towards the fit by ``servo_band`` in log scale
  (``fit * (draw / fit) ** servo_band``: 1 the posterior's own spread, 0 the
  fit), so that the constants vary as the data allow them to, correlations
  included; one pick per trial for all twelve servos, or one per servo
  (``servo_per_joint``). They map onto the model as the MJCF generator maps
  them (:class:`zmpgait.robot.ers7.ServoModel`): ``kp = tau g P`` (gainprm,
  -biasprm[1]), ``kv = tau g D T_s`` (-biasprm[2]), force range ``+-tau``,
  joint damping ``tau / omega_0``;
- sensor noise: white Gaussian noise of std ``accel_noise`` [m/s²] on the
  body accelerometer and ``gyro_noise`` [rad/s] on both gyros (body and head)
  of the trace, per motion-frame sample and axis (it enters σ and μ);
- an initial push: a horizontal velocity kick of the trunk at the trial's
  start, in a uniform direction, of magnitude ``push_speed * U(0, 1)`` [m/s].

A component whose range is 0 leaves the model untouched, so an all-zero
config gives bit-identical trials to :class:`~zmpgait.sim.trial.Simulator`
(tests/sim/test_randomize.py).

:class:`RandomizedSimulator` runs the randomised trials; every evaluator
backend takes a :class:`RandomizationConfig` and runs its trials on one
(:func:`zmpgait.evolution.evaluators.make_evaluator`), and
:class:`zmpgait.evolution.randomized.RandomizedEvaluator` walks each
individual ``trials`` randomised trials and aggregates their fitness (the
robust fitness: ``[randomize]`` in an evolve config).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from zmpgait.errors import ParameterError
from zmpgait.robot.ers7 import JOINTS, RobotDescription, ServoModel
from zmpgait.sim.calibration import CALIBRATED, Band, recorded_draws
from zmpgait.sim.trace import Trace
from zmpgait.sim.trial import Planner, Simulator, TrialConfig
from zmpgait.sim.warp_rollout import WarpSimulator
from zmpgait.sim.world import World

TAG = 0x52414E44  # "RAND": keeps these streams apart from the trial's other seeded draws
STREAMS = {"friction": 0, "mass": 1, "com": 2, "servo": 3, "push": 4, "noise": 5}
AGGREGATES = ("mean", "quantile")
SERVO_CONSTANTS = ("gain_scale", "stall_torque", "no_load_speed")
FLOOR_PRIORITY = 1
"""geom_priority of the world geoms that carry the carpet friction (floor, sticks)."""
CASING_PRIORITY = 2
"""geom_priority of the robot's casing geoms (:data:`zmpgait.robot.mjcf.CASING_CLASS`)."""


def band(name: str) -> Band:
    """The calibration band of constant ``name`` (:data:`CALIBRATED`)."""
    for b in CALIBRATED:
        if b.name == name:
            return b
    raise ParameterError(f"no calibration band {name!r}")


def servo_values(name: str, fraction: float) -> NDArray[np.float64]:
    """Constant ``name`` in every recorded joint draw, brought towards the fit by
    ``fraction`` in log scale: ``fit * (draw / fit) ** fraction``."""
    fit = band(name).value
    draws = np.array([d.get(name, fit) for d in recorded_draws()], float)
    return fit * (draws / fit) ** fraction


def servo_range(name: str, fraction: float) -> tuple[float, float]:
    """The smallest and largest value :func:`draw` gives constant ``name``."""
    v = servo_values(name, fraction)
    return float(v.min()), float(v.max())


RANGES: dict[str, tuple[float, float]] = {
    "trials": (1, 100), "quantile": (0.0, 1.0), "friction": (0.0, 0.5),
    "casing_friction": (0.0, 0.5), "mass": (0.0, 0.5), "com_mm": (0.0, 20.0),
    "servo_band": (0.0, 1.0), "accel_noise": (0.0, 5.0), "gyro_noise": (0.0, 1.0),
    "push_speed": (0.0, 1.0)}
"""Allowed values of each numeric field of :class:`RandomizationConfig`."""


@dataclass(frozen=True)
class RandomizationConfig:
    """What each randomised trial varies, and how trials aggregate.

    Attributes:
        trials: randomised trials per individual (K).
        aggregate: ``mean`` or ``quantile`` of the K fitnesses.
        quantile: the quantile q of ``quantile`` (0: the worst trial; 0.5: median).
        friction: relative ± range of the carpet (paw pad) friction.
        casing_friction: relative ± range of the casing-on-carpet friction.
        mass: relative ± range of each link's mass (inertia scaled alike).
        com_mm: ± range of each link's CoM offset per axis [mm].
        servo_band: share of the joint posterior's spread the servo constants
            are drawn with, around the fit (0: fixed; 1: the posterior's own).
        servo_per_joint: one servo draw per actuator instead of one per trial.
        accel_noise: std of the accelerometer noise [m/s²].
        gyro_noise: std of the gyro noise (body and head) [rad/s].
        push_speed: largest horizontal trunk kick at the start [m/s].
    """

    trials: int = 4
    aggregate: str = "mean"
    quantile: float = 0.25
    friction: float = 0.1
    casing_friction: float = 0.1
    mass: float = 0.1
    com_mm: float = 5.0
    servo_band: float = 0.5
    servo_per_joint: bool = False
    accel_noise: float = 0.02
    gyro_noise: float = 0.01
    push_speed: float = 0.1

    def __post_init__(self) -> None:
        for name, (lo, hi) in RANGES.items():
            v = getattr(self, name)
            kind = int if name == "trials" else int | float
            if (isinstance(v, bool) or not isinstance(v, kind) or not math.isfinite(v)
                    or not lo <= v <= hi):
                what = "an integer" if name == "trials" else "a number"
                raise ParameterError(f"randomize.{name} = {v!r}; allowed: {what} in "
                                     f"[{lo:g}, {hi:g}]")
        if self.aggregate not in AGGREGATES:
            raise ParameterError(f"randomize.aggregate = {self.aggregate!r}; allowed: "
                                 + ", ".join(AGGREGATES))
        if not isinstance(self.servo_per_joint, bool):
            raise ParameterError(f"randomize.servo_per_joint = {self.servo_per_joint!r}; "
                                 "allowed: true, false")

    @classmethod
    def zero(cls, trials: int = 1) -> RandomizationConfig:
        """No randomisation at all (the plain trial, ``trials`` times)."""
        return cls(trials=trials, friction=0.0, casing_friction=0.0, mass=0.0, com_mm=0.0,
                   servo_band=0.0, accel_noise=0.0, gyro_noise=0.0, push_speed=0.0)

    @property
    def changes_model(self) -> bool:
        return any(getattr(self, k) > 0 for k in ("friction", "casing_friction", "mass",
                                                  "com_mm", "servo_band"))

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["servo_ranges"] = {n: list(servo_range(n, self.servo_band)) for n in SERVO_CONSTANTS}
        return d


@dataclass(frozen=True)
class Randomization:
    """One trial's drawn values.

    Attributes:
        seed: the trial seed it was drawn from.
        friction_scale, casing_scale: factors on the carpet and casing friction.
        mass_scale: factor per robot link, ``(n_links,)`` (order of :func:`robot_bodies`).
        com_offset: CoM offset per link [m], ``(n_links, 3)``.
        servo: per constant, its value per actuator ``(nu,)`` (all equal unless
            ``servo_per_joint``).
        push: trunk velocity kick (vx, vy) [m/s].
    """

    seed: int
    friction_scale: float
    casing_scale: float
    mass_scale: NDArray
    com_offset: NDArray
    servo: dict[str, NDArray]
    push: NDArray

    def as_dict(self) -> dict[str, Any]:
        return {"seed": self.seed, "friction_scale": self.friction_scale,
                "casing_scale": self.casing_scale, "mass_scale": self.mass_scale.tolist(),
                "com_offset_mm": (self.com_offset * 1e3).tolist(),
                "servo": {k: v.tolist() for k, v in self.servo.items()},
                "push_m_s": self.push.tolist()}


def _rng(seed: int, stream: str) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), TAG, STREAMS[stream]]))


def noise_rng(seed: int) -> np.random.Generator:
    """The generator of the sensor noise of the trial (or episode) seeded ``seed``."""
    return _rng(seed, "noise")


def robot_bodies(model: mujoco.MjModel) -> NDArray[np.intp]:
    """Ids of the robot's bodies with mass (trunk, head, the legs' links)."""
    trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    ids = np.arange(model.nbody)
    return ids[(model.body_rootid == model.body_rootid[trunk]) & (model.body_mass > 0)]


def draw(cfg: RandomizationConfig, seed: int, n_links: int, n_actuators: int) -> Randomization:
    """The randomisation of the trial seeded ``seed`` (a pure function of its arguments)."""
    u = _rng(seed, "friction").uniform(-1.0, 1.0, size=2)
    mass = 1.0 + cfg.mass * _rng(seed, "mass").uniform(-1.0, 1.0, size=n_links)
    com = cfg.com_mm * 1e-3 * _rng(seed, "com").uniform(-1.0, 1.0, size=(n_links, 3))
    rng = _rng(seed, "servo")
    table = {name: servo_values(name, cfg.servo_band) for name in SERVO_CONSTANTS}
    pick = rng.integers(len(table[SERVO_CONSTANTS[0]]),
                        size=n_actuators if cfg.servo_per_joint else 1)
    servo = {name: np.broadcast_to(v[pick], (n_actuators,)).copy()
             for name, v in table.items()}
    rng = _rng(seed, "push")
    angle, size = rng.uniform(0.0, 2 * math.pi), cfg.push_speed * rng.uniform(0.0, 1.0)
    return Randomization(seed=int(seed), friction_scale=float(1.0 + cfg.friction * u[0]),
                         casing_scale=float(1.0 + cfg.casing_friction * u[1]),
                         mass_scale=mass, com_offset=com, servo=servo,
                         push=size * np.array([math.cos(angle), math.sin(angle)]))


def apply(model: mujoco.MjModel, r: Randomization, cfg: RandomizationConfig,
          servo: ServoModel) -> mujoco.MjModel:
    """A copy of ``model`` with ``r`` applied (``model`` itself when ``cfg``
    changes nothing in the model)."""
    if not cfg.changes_model:
        return model
    m = copy.copy(model)
    if cfg.friction > 0:
        m.geom_friction[m.geom_priority == FLOOR_PRIORITY, 0] *= r.friction_scale
    if cfg.casing_friction > 0:
        m.geom_friction[m.geom_priority == CASING_PRIORITY, 0] *= r.casing_scale
    if cfg.mass > 0 or cfg.com_mm > 0:
        bodies = robot_bodies(m)
        m.body_mass[bodies] *= r.mass_scale
        m.body_inertia[bodies] *= r.mass_scale[:, None]
        m.body_ipos[bodies] += r.com_offset
        mujoco.mj_setConst(m, mujoco.MjData(m))  # subtree masses, invweights at qpos0
    if cfg.servo_band > 0:
        for a in range(m.nu):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
            j = JOINTS.index(name.split("_")[1])
            s = dataclasses.replace(servo, **{k: float(r.servo[k][a]) for k in SERVO_CONSTANTS})
            kp, kv = s.kp(j), s.kv(j)
            m.actuator_gainprm[a, 0] = kp
            m.actuator_biasprm[a, 1:3] = (-kp, -kv)
            m.actuator_forcerange[a] = (-s.torque_limit, s.torque_limit)
            m.dof_damping[m.jnt_dofadr[m.actuator_trnid[a, 0]]] = s.damping_of(j)
    return m


def add_noise(trace: Trace, cfg: RandomizationConfig, seed: int) -> Trace:
    """``trace`` with the configured accelerometer and gyro noise (itself if none)."""
    if cfg.accel_noise == 0 and cfg.gyro_noise == 0:
        return trace
    rng = noise_rng(seed)
    n = trace.accel.shape
    accel = trace.accel + cfg.accel_noise * rng.normal(size=n)
    gyro = trace.gyro + cfg.gyro_noise * rng.normal(size=trace.gyro.shape)
    head = trace.head_gyro + cfg.gyro_noise * rng.normal(size=trace.head_gyro.shape)
    return dataclasses.replace(trace, accel=accel, gyro=gyro, head_gyro=head)


@dataclass(frozen=True)
class _TrialWorld:
    """What :meth:`RandomizedSimulator._model_of` gets in place of a world."""

    world: World
    seed: int


class RandomizedSimulator(Simulator):
    """A :class:`~zmpgait.sim.trial.Simulator` whose every trial is randomised
    from its seed (model copy, start kick, sensor noise).

    It uses the base class's per-trial model hook (``worlds`` and
    ``_model_of``) and its ``initial_state``; :meth:`run` takes the same
    arguments as the base class's.
    """

    def __init__(self, rand: RandomizationConfig, robot: RobotDescription | None = None,
                 world: World | None = None, nthread: int | None = None,
                 chunk: int | None = None) -> None:
        super().__init__(robot=robot, world=world, nthread=nthread, chunk=chunk)
        self.rand = rand
        self.links = robot_bodies(self.model)

    def randomization(self, seed: int) -> Randomization:
        """The randomisation of trial seed ``seed``."""
        return draw(self.rand, seed, len(self.links), self.model.nu)

    def randomized_model(self, seed: int, world: World | None = None) -> mujoco.MjModel:
        """The model trial seed ``seed`` runs (on ``world``, default this simulator's)."""
        base = super()._model_of(world or self.world)
        return apply(base, self.randomization(seed), self.rand, self.robot.servo)

    def _model_of(self, world: Any) -> mujoco.MjModel:  # type: ignore[override]
        if isinstance(world, _TrialWorld):
            return self.randomized_model(world.seed, world.world)
        return super()._model_of(world)

    def initial_state(self, planner: Planner, q_stand: NDArray, cfg: TrialConfig | None = None,
                      seed: int = 0, model: mujoco.MjModel | None = None) -> NDArray:
        state = super().initial_state(planner, q_stand, cfg, seed, model)
        if self.rand.push_speed == 0:
            return state
        d = self._setup_data
        mujoco.mj_setState(self.model, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        d.qvel[:2] += self.randomization(seed).push  # free joint: world-frame linear velocity
        mujoco.mj_getState(self.model, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        return state

    def run(self, planners: Sequence[Planner | Callable[[], Planner]], cfg: TrialConfig,
            seeds: Sequence[int] | None = None, post: Callable[[int, Trace], Any] | None = None,
            worlds: Sequence[World] | None = None,
            last_qpos: list[Any] | None = None) -> list[Any]:
        """As :meth:`Simulator.run`, every trial randomised from its seed."""
        seeds = [cfg.seed] * len(planners) if seeds is None else [int(s) for s in seeds]
        trial_worlds = [_TrialWorld(self.world if worlds is None else worlds[i], s)
                        for i, s in enumerate(seeds)]

        def noisy(i: int, tr: Trace) -> Any:
            tr = add_noise(tr, self.rand, seeds[i])
            return tr if post is None else post(i, tr)

        return super().run(planners, cfg, seeds, post=noisy,
                           worlds=trial_worlds,  # type: ignore[arg-type]
                           last_qpos=last_qpos)


class RandomizedWarpSimulator(WarpSimulator, RandomizedSimulator):
    """A :class:`RandomizedSimulator` whose trials run as one MuJoCo Warp batch
    (:class:`~zmpgait.sim.warp_rollout.WarpSimulator`): each trial's robot
    becomes one world's fields of a single Warp model."""
