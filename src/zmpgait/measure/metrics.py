"""Trial metrics and the paper's fitness ``v - δ - σ - μ`` (docs/method.md section 3.3).

All measures are taken over the *steady part* of a trial: from
``walk_start + skip`` to the end. Each term is read as the learning robot
computed it from its own sensors (:mod:`zmpgait.robot.sensors`):

- v, mean forward speed [mm/s]: overhead-camera displacement along the
  planned direction over the steady time. The planned direction is the
  robot's true heading when the trial starts (it is placed facing it).
- beside it, the path speed [mm/s]: the speed along the walked path over
  gait-cycle windows, whatever the heading (:func:`path_speed`); and, for
  walks commanded sideways or turning, the lateral speed [mm/s, to the left
  in the body's heading frame] and the turn rate [deg/s, counter-clockwise]
  (:func:`lateral_speed`, :func:`turn_rate`).
- δ, mean direction deviation [deg]: mean absolute angle between the planned
  direction and the travel direction over one gait cycle (camera positions one
  period apart), over every camera sample of the steady part.
- σ, the accelerometer's mean rate of change [m/s² per reading]: the mean of
  ``|a_k - a_(k-1)|`` over consecutive 8 ms readings of the ±2 g sensor, the
  change the robot sees from one reading to the next.
- μ, camera frame-loss rate [-, in 0..1]: the share of 30 Hz camera frames
  whose image moves by more than the blur tolerance during the exposure
  (:class:`~zmpgait.robot.sensors.HeadCamera`).

A gait must also walk where it is sent: a trial whose δ exceeds
``max_direction_deviation_deg`` (10°, the straightness the paper's top-speed
gait kept) is invalid, "not straight", as a fall is; speed cannot pay for a
curving walk.

Not in the fitness, reported beside it: how well the measured centre of
pressure stays inside the planned support polygon during two-leg stance, in
the contact model and the paper's eq-3 model (:mod:`zmpgait.measure.measured`);
how often the forearm rests on the ground and how much load it carries; the
peak joint speeds against Sony's recommended ones.

A trial that falls or whose simulation diverges is invalid with its reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from zmpgait.errors import ParameterError
from zmpgait.measure.measured import FORE, CopSupport, cop_support, forearm_rest
from zmpgait.measure.stroke import Stroke, stroke
from zmpgait.robot.ers7 import JOINTS, RobotDescription, ers7
from zmpgait.robot.sensors import HEAD_CAMERA
from zmpgait.sim.trace import Trace


@dataclass(frozen=True)
class FitnessWeights:
    """Weights of the fitness terms: F = v·w_v - δ·w_δ - σ·w_σ - μ·w_μ.

    Units: w_v [1], w_δ [mm/s per deg], w_σ [mm/s per m/s² per reading],
    w_μ [mm/s per unit of rate]. The defaults, all 1, are the paper's
    ``v - δ - σ - μ`` (it gives no weights nor units) with each term as the
    robot computes it (speed mm/s, direction deg, accelerometer change m/s²
    between consecutive readings, frame loss a rate in 0..1);
    ``zmpgait experiment weights`` measures how much the verdicts depend on it
    (among its rows the sum in per-second and per-cent units: σ weighted 125,
    μ 100).
    """

    speed: float = 1.0
    direction: float = 1.0
    accel_change: float = 1.0
    frame_loss: float = 1.0

    def __post_init__(self) -> None:
        for name in ("speed", "direction", "accel_change", "frame_loss"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    0.0 <= v <= 1e6):
                raise ParameterError(f"weights.{name} = {v!r} must be a number in [0, 1e6]")


@dataclass(frozen=True)
class MetricsConfig:
    """How a trace is measured.

    Attributes:
        skip: time after the ramp excluded from the steady part [s].
        blur_threshold: image rotation rate of the head camera above which a
            frame is lost [rad/s] (default: the camera's blur tolerance over its
            exposure and focal length, :class:`~zmpgait.robot.sensors.HeadCamera`).
        max_direction_deviation_deg: δ above which a trial is invalid, not
            straight [deg] (180: no such rule).
        fall_height: body-origin height below which the robot has fallen [m].
        fall_tilt_deg: body tilt from upright beyond which it has fallen [deg].
        cop_support: measure the CoP against the support polygon (not part of
            the fitness; off saves ~4 ms per trial).
        weights: fitness weights.
    """

    skip: float = 0.5
    blur_threshold: float = HEAD_CAMERA.blur_threshold
    max_direction_deviation_deg: float = 10.0
    fall_height: float = 0.06
    fall_tilt_deg: float = 60.0
    cop_support: bool = True
    weights: FitnessWeights = field(default_factory=FitnessWeights)

    def __post_init__(self) -> None:
        for name, lo, hi in (("skip", 0.0, 60.0), ("blur_threshold", 1e-3, 100.0),
                             ("max_direction_deviation_deg", 0.0, 180.0),
                             ("fall_height", 0.0, 1.0), ("fall_tilt_deg", 1.0, 180.0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
                raise ParameterError(f"metrics.{name} = {v!r} must be a number in [{lo:g}, {hi:g}]")
        if not isinstance(self.cop_support, bool):
            raise ParameterError(f"metrics.cop_support = {self.cop_support!r} must be true or "
                             "false")


@dataclass(frozen=True)
class Term:
    """One named fitness term: its measured value, unit, weight and sign."""

    value: float
    unit: str
    weight: float
    sign: float

    @property
    def contribution(self) -> float:
        return self.sign * self.weight * self.value


@dataclass(frozen=True)
class Fitness:
    """Fitness record: named terms whose weighted sum is ``total``.

    ``valid`` is False for a fallen, diverged or infeasible trial; ``reason``
    then says why and ``total`` is ``-inf``.
    """

    terms: dict[str, Term]
    valid: bool
    reason: str = ""

    @property
    def total(self) -> float:
        if not self.valid:
            return -math.inf
        return float(sum(t.contribution for t in self.terms.values()))

    @classmethod
    def invalid(cls, reason: str) -> Fitness:
        return cls(terms={}, valid=False, reason=reason)


@dataclass(frozen=True)
class Metrics:
    """Measures of one trial."""

    speed_mm_s: float
    path_speed_mm_s: float
    lateral_speed_mm_s: float
    turn_rate_deg_s: float
    direction_deviation_deg: float
    accel_change: float
    frame_loss: float
    fell: bool
    fall_time: float | None
    diverged: bool
    steady_time: float
    cop_inside_fraction: float
    cop_margin_mm: float
    cop_margin_actual_mm: float
    cop_inside_fraction_eq3: float
    cop_margin_eq3_mm: float
    forearm_polygon_fraction: float
    two_leg_stance_s: float
    forearm_contact_fraction: float
    forearm_load_fraction: float
    peak_joint_speed_rad_s: dict[str, float]
    joint_speed_over_limit_fraction: dict[str, float]
    peak_command_speed_rad_s: dict[str, float]
    fitness: Fitness
    stroke: Stroke = field(default_factory=Stroke)

    def as_dict(self) -> dict[str, object]:
        """Plain dict; values that were not measured (NaN) are None."""
        out: dict[str, object] = {
            "speed_mm_s": self.speed_mm_s,
            "path_speed_mm_s": self.path_speed_mm_s,
            "lateral_speed_mm_s": self.lateral_speed_mm_s,
            "turn_rate_deg_s": self.turn_rate_deg_s,
            "direction_deviation_deg": self.direction_deviation_deg,
            "accel_change": self.accel_change,
            "frame_loss": self.frame_loss,
            "fell": self.fell,
            "fall_time_s": self.fall_time,
            "diverged": self.diverged,
            "steady_time_s": self.steady_time,
            "cop_inside_fraction": self.cop_inside_fraction,
            "cop_margin_mm": self.cop_margin_mm,
            "cop_margin_actual_mm": self.cop_margin_actual_mm,
            "cop_inside_fraction_eq3": self.cop_inside_fraction_eq3,
            "cop_margin_eq3_mm": self.cop_margin_eq3_mm,
            "forearm_polygon_fraction": self.forearm_polygon_fraction,
            "two_leg_stance_s": self.two_leg_stance_s,
            "forearm_contact_fraction": self.forearm_contact_fraction,
            "forearm_load_fraction": self.forearm_load_fraction,
            "peak_joint_speed_rad_s": self.peak_joint_speed_rad_s,
            "joint_speed_over_limit_fraction": self.joint_speed_over_limit_fraction,
            "peak_command_speed_rad_s": self.peak_command_speed_rad_s,
            "skid_mm_s": self.stroke.skid_mm_s,
            "airborne_fraction": self.stroke.airborne_fraction,
            "peak_paw_force_bw": self.stroke.peak_paw_force_bw,
            "torque_limited_fraction": self.stroke.torque_limited_fraction,
            "valid": self.fitness.valid,
            "reason": self.fitness.reason,
            "fitness": self.fitness.total if self.fitness.valid else None,
            "fitness_terms": {
                k: {"value": t.value, "unit": t.unit, "weight": t.weight,
                    "contribution": t.contribution}
                for k, t in self.fitness.terms.items()
            },
        }
        def clean(v: object) -> object:
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            return None if isinstance(v, float) and math.isnan(v) else v

        return {k: clean(v) for k, v in out.items()}


def fall_time(trace: Trace, cfg: MetricsConfig) -> float | None:
    """First time [s] the body is too low or too tilted, or None."""
    tilted = trace.up_z < math.cos(math.radians(cfg.fall_tilt_deg))
    low = trace.trunk_pos[:, 2] < cfg.fall_height
    hit = np.flatnonzero(tilted | low)
    return float(trace.t[hit[0]]) if hit.size else None


def forward_speed(trace: Trace, start: float) -> float:
    """Mean speed along the planned direction from ``start`` on [mm/s]."""
    cam_t, pose = trace.cam_t, trace.cam_pose
    i0 = int(np.searchsorted(cam_t, start))
    if i0 >= len(cam_t) - 1:
        return float("nan")  # the steady part is shorter than a camera frame
    heading = trace.yaw[0]
    u = np.array([math.cos(heading), math.sin(heading)])
    disp = pose[-1, :2] - pose[i0, :2]
    return float(disp @ u / (cam_t[-1] - cam_t[i0]) * 1e3)


def path_speed(trace: Trace, start: float, period: float) -> float:
    """Mean speed along the walked path, whatever its heading [mm/s].

    The mean of ``|p(t + T) - p(t)| / T`` over the camera samples of the steady
    part, ``T`` the gait period (so the stride's own sway cancels). It is the
    speed of a walk timed over a distance while it is steered straight at a
    goal, as the published real-robot walks were measured.
    """
    d, window = _cycle_displacements(trace, start, period)
    if d is None:
        return float("nan")
    return float(np.mean(np.linalg.norm(d, axis=1)) / window * 1e3)


def lateral_speed(trace: Trace, start: float) -> float:
    """Mean body velocity to the left in the body's heading frame from ``start``
    on [mm/s].

    Each displacement between consecutive camera samples is turned into the
    heading frame of its middle (the camera's heading, unwrapped); their
    leftward parts are summed and divided by the steady time.
    """
    cam_t, pose = trace.cam_t, trace.cam_pose
    i0 = int(np.searchsorted(cam_t, start))
    if i0 >= len(cam_t) - 1:
        return float("nan")
    d = np.diff(pose[i0:, :2], axis=0)
    yaw = np.unwrap(pose[i0:, 2])
    mid = 0.5 * (yaw[1:] + yaw[:-1])
    left = np.cos(mid) * d[:, 1] - np.sin(mid) * d[:, 0]
    return float(np.sum(left) / (cam_t[-1] - cam_t[i0]) * 1e3)


def turn_rate(trace: Trace, start: float) -> float:
    """Mean yaw rate from ``start`` on [deg/s], counter-clockwise positive: the
    change of the camera's unwrapped heading over the steady time."""
    cam_t, pose = trace.cam_t, trace.cam_pose
    i0 = int(np.searchsorted(cam_t, start))
    if i0 >= len(cam_t) - 1:
        return float("nan")
    yaw = np.unwrap(pose[i0:, 2])
    return float(math.degrees(yaw[-1] - yaw[0]) / (cam_t[-1] - cam_t[i0]))


def _cycle_displacements(trace: Trace, start: float, period: float
                         ) -> tuple[NDArray | None, float]:
    """Camera displacements over one gait period from each steady sample on,
    and that window [s]; None where the steady part is shorter than a period."""
    cam_t, pose = trace.cam_t, trace.cam_pose
    i0 = int(np.searchsorted(cam_t, start))
    rate = 1.0 / (cam_t[1] - cam_t[0])
    lag = max(1, round(period * rate))
    p = pose[i0:, :2]
    if len(p) <= lag:
        return None, lag / rate
    return p[lag:] - p[:-lag], lag / rate


def direction_deviation(trace: Trace, start: float, period: float,
                        backward: bool = False) -> float:
    """Mean |travel direction - planned direction| over cycle windows [deg]; the
    planned direction is the starting heading, or its reverse for a walk
    commanded ``backward``."""
    d, _ = _cycle_displacements(trace, start, period)
    if d is None:
        return float("nan")
    ang = np.arctan2(d[:, 1], d[:, 0]) - trace.yaw[0] - (np.pi if backward else 0.0)
    ang = (ang + np.pi) % (2 * np.pi) - np.pi
    return float(np.degrees(np.mean(np.abs(ang))))


def accel_change(trace: Trace, start: float) -> float:
    """Mean |a_k - a_(k-1)| over consecutive readings of the steady part
    [m/s² per reading]."""
    a = trace.accel[trace.t >= start]
    if len(a) < 2:
        return float("nan")
    return float(np.mean(np.linalg.norm(np.diff(a, axis=0), axis=1)))


def image_rotation_rate(head_gyro: NDArray) -> NDArray:
    """The rate [rad/s] at which the head camera's image moves, ``(n,)``:
    |ω⊥| + w |ω∥| of the camera frame's angular velocity ``(n, 3)``, x its
    optical axis, w the camera's roll weight
    (:attr:`~zmpgait.robot.sensors.HeadCamera.roll_weight`)."""
    g = np.asarray(head_gyro, float)
    return np.hypot(g[..., 1], g[..., 2]) + HEAD_CAMERA.roll_weight * np.abs(g[..., 0])


def frame_loss(trace: Trace, start: float, threshold: float) -> float:
    """Share of camera frames blurred by the head camera's rotation [-, 0..1]."""
    speed = image_rotation_rate(trace.head_gyro)
    cam_t = trace.cam_t[trace.cam_t >= start]
    edges = np.searchsorted(trace.t, cam_t)
    if len(edges) < 2:
        return float("nan")
    csum = np.concatenate([[0.0], np.cumsum(speed)])
    counts = np.diff(edges)
    mean = np.diff(csum[edges]) / np.maximum(counts, 1)
    return float(np.mean(mean[counts > 0] > threshold))


def forearm_contact(trace: Trace, robot: RobotDescription, start: float
                    ) -> tuple[float, float]:
    """Share of the fore legs' stance frames with the forearm on the ground, and
    the mean share of the fore legs' load it carries then, from ``start`` on.

    A fore-stance frame is one in which that fore leg touches the ground; the
    forearm is on the ground when its casing touches outside the paw pad's
    region (:func:`zmpgait.measure.measured.forearm_rest`).
    """
    rest, share = forearm_rest(trace, robot)
    sel = trace.t >= start
    stance = trace.contact[sel][:, list(FORE)]
    if not stance.any():
        return math.nan, math.nan
    r = rest[sel][stance]
    return float(np.mean(r)), float(np.mean(share[sel][stance]))


def joint_speeds(trace: Trace, robot: RobotDescription, start: float
                 ) -> tuple[dict[str, float], dict[str, float], dict[str, float]]:
    """Joint speeds per joint type J1, J2, J3 from ``start`` on: the measured
    peak [rad/s], the share of (frame, leg) samples above Sony's recommended
    speed, and the commanded peak [rad/s].

    Speeds are the mean over each 8 ms motion frame (the change of the angle
    over the frame), the rate at which a joint's command is sent.
    """
    sel = np.flatnonzero(trace.t >= start)
    if len(sel) < 2:
        nan = {j: math.nan for j in JOINTS}
        return nan, dict(nan), dict(nan)

    def frame_speed(q: NDArray) -> NDArray:
        return np.abs(np.diff(q, axis=0)).reshape(-1, 4, 3) / trace.frame

    w = frame_speed(trace.qpos[sel, 7:19])
    cmd = frame_speed(trace.ctrl[sel])
    peak = {j: float(w[..., k].max()) for k, j in enumerate(JOINTS)}
    over = {j: float(np.mean(w[..., k] > robot.joint_speed_limit[k]))
            for k, j in enumerate(JOINTS)}
    commanded = {j: float(cmd[..., k].max()) for k, j in enumerate(JOINTS)}
    return peak, over, commanded


def fitness_of(v: float, dev: float, sig: float, mu: float, cfg: MetricsConfig,
               fell_at: float | None = None, diverged_at: float | None = None) -> Fitness:
    """The fitness of a trial's four measured terms (the paper's eq. 1): speed
    ``v`` [mm/s], direction deviation ``dev`` [deg], accelerometer change ``sig``
    [m/s² per reading] and frame loss ``mu``, weighted by ``cfg.weights``;
    invalid where the trial diverged, fell (at ``fell_at`` [s]), left a term
    unmeasured or walked off its direction. A simulated trial's terms come
    from :func:`measure`, a real robot's from what it measured
    (:mod:`zmpgait.evolution.robot_loop`)."""
    w = cfg.weights
    terms = {
        "speed": Term(v, "mm/s", w.speed, +1.0),
        "direction_deviation": Term(dev, "deg", w.direction, -1.0),
        "accel_change": Term(sig, "m/s^2/reading", w.accel_change, -1.0),
        "frame_loss": Term(mu, "1", w.frame_loss, -1.0),
    }
    if diverged_at is not None:
        return Fitness(terms, valid=False,
                       reason=f"simulation unstable at t = {diverged_at:.3f} s")
    if fell_at is not None:
        return Fitness(terms, valid=False, reason=f"fell at t = {fell_at:.3f} s")
    if not all(math.isfinite(t.value) for t in terms.values()):
        return Fitness(terms, valid=False, reason="steady part too short to measure")
    if dev > cfg.max_direction_deviation_deg:
        return Fitness(terms, valid=False,
                       reason=f"not straight: δ {dev:.1f}° > {cfg.max_direction_deviation_deg:g}°")
    return Fitness(terms, valid=True)


def measure(trace: Trace, period: float, cfg: MetricsConfig | None = None,
            robot: RobotDescription | None = None, backward: bool = False) -> Metrics:
    """All metrics and the fitness of one trace.

    Args:
        trace: the trial recording.
        period: the gait's cycle period [s] (direction-deviation window).
        cfg: measurement settings.
        robot: the robot that walked (default ERS-7), for the support polygon.
        backward: the walk was commanded backward (a negative step length): the
            direction deviation is measured from the reversed heading; the
            speed stays signed along the heading (negative backward).
    """
    cfg = cfg or MetricsConfig()
    start = trace.walk_start + cfg.skip
    ft = fall_time(trace, cfg)
    diverged = trace.diverged_at is not None
    v = forward_speed(trace, start)
    v_path = path_speed(trace, start, period)
    v_left = lateral_speed(trace, start)
    omega = turn_rate(trace, start)
    dev = direction_deviation(trace, start, period, backward)
    sig = accel_change(trace, start)
    mu = frame_loss(trace, start, cfg.blur_threshold)
    cop = (cop_support(trace, robot or ers7(), start) if cfg.cop_support
           else CopSupport.empty())
    robot = robot or ers7()
    rest_frac, load_frac = forearm_contact(trace, robot, start)
    peak, over, commanded = joint_speeds(trace, robot, start)
    fit = fitness_of(v, dev, sig, mu, cfg, fell_at=ft, diverged_at=trace.diverged_at)
    return Metrics(
        speed_mm_s=v,
        path_speed_mm_s=v_path,
        lateral_speed_mm_s=v_left,
        turn_rate_deg_s=omega,
        direction_deviation_deg=dev,
        accel_change=sig,
        frame_loss=mu,
        fell=ft is not None,
        fall_time=ft,
        diverged=diverged,
        steady_time=float(trace.t[-1] - start),
        cop_inside_fraction=cop.inside_fraction,
        cop_margin_mm=cop.margin_mm,
        cop_margin_actual_mm=cop.actual_margin_mm,
        cop_inside_fraction_eq3=cop.inside_fraction_eq3,
        cop_margin_eq3_mm=cop.margin_eq3_mm,
        forearm_polygon_fraction=cop.forearm_down_fraction,
        two_leg_stance_s=cop.frames * trace.frame,
        forearm_contact_fraction=rest_frac,
        forearm_load_fraction=load_frac,
        peak_joint_speed_rad_s=peak,
        joint_speed_over_limit_fraction=over,
        peak_command_speed_rad_s=commanded,
        fitness=fit,
        stroke=stroke(trace, robot, start),
    )
