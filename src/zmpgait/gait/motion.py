"""A gait as a real ERS-7 plays it: joint targets every 8 ms motion frame, in a file.

An ERS-7 walks by playing joint targets: OPEN-R takes one target per joint per
8 ms motion frame (in command vectors of four frames). This module turns a
gait into that stream and back:

- :func:`motion_of_gait`: the gait's planner sampled at every motion frame,
  from the standing pose (amplitude 0) through a ramp-in, whole cycles and a
  ramp-out back to the standing pose, so a robot can play it from rest;
- :func:`check_motion`: what the real robot needs of it: every target inside
  the joint's software limit (Sony's, :mod:`zmpgait.robot.ers7`), and no
  frame-to-frame step faster than the fastest a published walk commanded the
  real robot (:func:`published_joint_speeds`); Sony's recommended maximum
  joint speeds (:data:`SONY_MAX_SPEED`, "not enforced") reported beside;
- :mod:`zmpgait.gait.motion_file` writes and reads it: a Tekkotsu MotionSequence
  (``#MSq``, ``radians``, a keyframe of the 12 leg outputs every frame,
  ``advanceTime 8``, ``#END``; comment lines carry the gait and the software
  that made it) or a plain table (``time_s`` and the 12 outputs);
  and either format back, the MotionSequence read as Tekkotsu
  reads it (``MotionSequenceEngine::loadBuffer``): comments, ``delay`` and
  ``advanceTime``, ``setTime``, ``radians`` and ``degrees``, a weight after the
  value, names with a trailing ``~``, prefixes of a name (``LFr:kn``) and
  left-right pairs (``Fr:rotor`` sets both fore legs); the ERS-7's other
  outputs (head, tail, mouth, LEDs, ears) are accepted and left out, as the
  model has none of them; anything else is refused with its line and column;
- :class:`MotionPlayer`: a planner that plays a motion in the simulator,
  linear between keyframes as Tekkotsu interpolates them.

Output names and order are Tekkotsu's (``ERS7Info.h`` ``outputNames``):
``LFr``, ``RFr``, ``LBk``, ``RBk`` legs, each ``rotor`` (J1), ``elvtr`` (J2),
``knee`` (J3), the model's ``lf``, ``rf``, ``lh``, ``rh`` and ``j1``-``j3``,
with the same signs (the joint limits are Sony's for both).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache

import numpy as np
from numpy.typing import NDArray

from zmpgait.gait.params import GaitParams
from zmpgait.gait.planners import make_planner
from zmpgait.robot.description import LEGS, RobotDescription
from zmpgait.robot.kinematics import BodyPose, body_fk

FRAME_MS = 8
"""The ERS-7's motion frame [ms] (OPEN-R)."""
FRAME = FRAME_MS / 1000.0
LEG_NAMES = ("LFr", "RFr", "LBk", "RBk")
JOINT_NAMES = ("rotor", "elvtr", "knee")
OUTPUTS = tuple(f"{leg}:{j}" for leg in LEG_NAMES for j in JOINT_NAMES)
"""The 12 leg outputs in the model's order (``lf_j1`` ... ``rh_j3``)."""
OTHER_OUTPUTS = (
    "NECK:tilt", "NECK:pan", "NECK:nod", "TAIL:tilt", "TAIL:pan", "MOUTH",
    "LED:headC", "LED:headW", "LED:modeR", "LED:modeG", "LED:modeB", "LED:wless",
    *(f"LED:face{c}" for c in "ABCDEFGHIJKLMN"),
    "LED:bkFrC", "LED:bkFrW", "LED:bkMdC", "LED:bkMdW", "LED:bkRrC", "LED:bkRrW",
    "LED:ABmod", "EAR:left", "EAR:right")
"""The ERS-7's other outputs after the legs', in Tekkotsu's order (``ERS7Info.h``):
accepted in a file, not simulated."""
ALL_OUTPUTS = OUTPUTS + OTHER_OUTPUTS
SONY_MAX_SPEED = (4.86510529, 5.27962099, 5.27962099)
"""Sony's recommended maximum joint speeds J1, J2, J3 [rad/s] (Tekkotsu
``ERS7Info.h`` ``MaxOutputSpeed``, "obtained from the administrators of the Sony
OPEN-R BBS", "not enforced by the framework")."""
SPEED_SOURCES = ("runswift-normal-f50", "runswift-fastforward-f82", "runswift-pg31",
                 "runswift-normal-l20", "runswift-normal-t20")
"""The published walks whose commanded joint speeds bound an exported gait's:
each timed on a real ERS-7 (the calibration set)."""
RAMP_S = 1.0
"""Default ramp-in and ramp-out [s]."""


@dataclass(frozen=True)
class Motion:
    """Leg joint targets at every motion frame.

    Attributes:
        frames: ``(n, 12)`` targets [rad], :data:`FRAME` apart, in :data:`OUTPUTS` order.
        meta: ``key -> value`` of the file's ``# zmpgait:`` header lines (the
            exporter's: ``ramp_in_s``, ``ramp_out_s``, ``cycles``, ``period_s``,
            ``body_height_m``, ``body_pitch_rad``, ...).
        ignored: outputs the file sets that the model does not have.
    """

    frames: NDArray[np.float64]
    meta: Mapping[str, str] = field(default_factory=dict)
    ignored: tuple[str, ...] = ()

    @property
    def duration(self) -> float:
        """From the first to the last keyframe [s]."""
        return (len(self.frames) - 1) * FRAME

    def number(self, key: str, default: float | None = None) -> float | None:
        """A numeric header value (``default`` where absent or not a number)."""
        try:
            v = float(self.meta[key])
        except (KeyError, ValueError):
            return default
        return v if math.isfinite(v) else default


def motion_of_gait(gait: GaitParams, robot: RobotDescription, cycles: int,
                   ramp: float = RAMP_S, planner: str | None = None) -> Motion:
    """The gait's targets at every motion frame: ``ramp`` seconds from the standing
    pose to full amplitude, ``cycles`` whole cycles, ``ramp`` seconds back, the
    gait clock running throughout (a trial's own envelope, mirrored at the end).

    Raises:
        InfeasibleGait: a paw target is unreachable.
    """
    plan = make_planner(gait, robot, planner)
    total = 2 * ramp + cycles * gait.timing.period
    t = np.arange(round(total / FRAME) + 1) * FRAME
    if ramp > 0:
        amp = np.clip(t / ramp, 0, 1) * np.clip((total - t) / ramp, 0, 1)
    else:
        amp = np.ones_like(t)
    frames = plan.joint_targets(t, amp)
    meta = {"ramp_in_s": f"{ramp:g}", "ramp_out_s": f"{ramp:g}", "cycles": str(cycles),
            "period_s": f"{gait.timing.period:.12g}", "gait": gait.name,
            "planner": planner or gait.planner,
            "body_height_m": f"{plan.pose.height:.12g}",
            "body_pitch_rad": f"{plan.pose.pitch:.12g}"}
    return Motion(np.asarray(frames, float), meta)


@cache
def published_joint_speeds() -> tuple[float, float, float]:
    """The fastest frame-to-frame joint speed [rad/s] of J1, J2, J3 over a steady
    cycle of each walk of :data:`SPEED_SOURCES` on the ERS-7: what a real
    robot was commanded while it walked at its timed speed."""
    from zmpgait.gait.presets import preset
    from zmpgait.robot.ers7 import ers7

    robot = ers7()
    best = np.zeros(3)
    for name in SPEED_SOURCES:
        g = preset(name)
        t = np.arange(0.0, 2 * g.timing.period + FRAME / 2, FRAME)
        q = make_planner(g, robot).joint_targets(t, np.ones_like(t))
        v = np.abs(np.diff(q, axis=0)).max(axis=0).reshape(4, 3).max(axis=0) / FRAME
        best = np.maximum(best, v)
    return tuple(float(x) for x in best)


@dataclass(frozen=True)
class Finding:
    """One target or step the real robot would not take: where and by how much."""

    output: str
    frame: int
    value: float
    limit: float
    kind: str  # "limit" (a joint limit) or "speed" (a frame-to-frame step)

    def __str__(self) -> str:
        t = self.frame * FRAME
        if self.kind == "limit":
            return (f"{self.output} at frame {self.frame} (t = {t:.3f} s): {self.value:.4f} rad "
                    f"({math.degrees(self.value):.1f}°) is past its limit {self.limit:.4f} rad "
                    f"({math.degrees(self.limit):.1f}°)")
        return (f"{self.output} from frame {self.frame - 1} to {self.frame} (t = {t:.3f} s): "
                f"{self.value:.1f} rad/s, {self.value / self.limit:.2f} times the "
                f"{self.limit:.1f} rad/s allowed")


@dataclass(frozen=True)
class MotionCheck:
    """What :func:`check_motion` found.

    Attributes:
        limits: targets past a joint limit (the worst per output).
        fast: steps faster than the speed limit (the worst per output).
        speed_limit: the speed limit per joint, J1-J3 [rad/s].
        over_sony: per output, the share of steps faster than Sony's
            recommended maximum, and the largest speed's multiple of it.
    """

    limits: tuple[Finding, ...]
    fast: tuple[Finding, ...]
    speed_limit: tuple[float, float, float]
    over_sony: dict[str, tuple[float, float]]

    def ok(self, allow_fast: bool = False) -> bool:
        return not self.limits and (allow_fast or not self.fast)


def check_motion(motion: Motion, robot: RobotDescription,
                 speed_limit: Sequence[float] | None = None) -> MotionCheck:
    """Every target against the joint limits of ``robot``, every frame-to-frame
    step against ``speed_limit`` (default :func:`published_joint_speeds`) and
    against Sony's recommended maximum."""
    limit = tuple(speed_limit or published_joint_speeds())
    q = motion.frames
    lims = np.array([(robot.fore if leg in ("lf", "rf") else robot.hind).limits.as_tuple()
                     for leg in LEGS]).reshape(12, 2)
    tol = 1e-9
    limits, fast, over = [], [], {}
    for k, name in enumerate(OUTPUTS):
        lo, hi = lims[k]
        past = np.maximum(lo - q[:, k], q[:, k] - hi)
        i = int(np.argmax(past))
        if past[i] > tol:
            limits.append(Finding(name, i, float(q[i, k]), float(lo if q[i, k] < lo else hi),
                                  "limit"))
        if len(q) > 1:
            v = np.abs(np.diff(q[:, k])) / FRAME
            j = int(np.argmax(v))
            cap = limit[k % 3]
            if v[j] > cap * (1 + 1e-9):
                fast.append(Finding(name, j + 1, float(v[j]), cap, "speed"))
            sony = SONY_MAX_SPEED[k % 3]
            over[name] = (float(np.mean(v > sony)), float(v.max() / sony))
    return MotionCheck(tuple(limits), tuple(fast), limit, over)


# -- playing ---------------------------------------------------------------


def standing_pose(robot: RobotDescription, q: NDArray) -> BodyPose:
    """The body pose that stands the four paws of joint angles ``q`` on level
    ground: fore and hind paws level (pitch), the lowest on the ground."""
    paws = np.asarray(body_fk(robot, np.asarray(q, float)))  # (4, 3) in the body frame
    fore, hind = paws[:2].mean(axis=0), paws[2:].mean(axis=0)
    pitch = math.atan2(fore[2] - hind[2], fore[0] - hind[0])  # about +y, head down positive
    c, s = math.cos(pitch), math.sin(pitch)
    z = -s * paws[:, 0] + c * paws[:, 2]  # heights of the paws once pitched
    return BodyPose(height=float(-z.min()), pitch=float(pitch))


@dataclass(frozen=True, eq=False)
class MotionPlayer:
    """A planner that plays a :class:`Motion`: its targets at any instant linear
    between the motion frames, held after the last (the amplitude is the
    motion's own; the trial's envelope is not applied).

    Attributes:
        motion: what it plays.
        pose: the body pose a trial starts in: the file's ``body_height_m`` and
            ``body_pitch_rad`` where it gives them, else
            :func:`standing_pose` of its first frame.
    """

    motion: Motion
    pose: BodyPose
    clipped_fraction: float = 0.0

    @classmethod
    def of(cls, motion: Motion, robot: RobotDescription) -> MotionPlayer:
        h, p = motion.number("body_height_m"), motion.number("body_pitch_rad")
        pose = (BodyPose(h, p) if h is not None and p is not None
                else standing_pose(robot, motion.frames[0]))
        return cls(motion, pose)

    def joint_targets(self, t: NDArray, amplitude: NDArray) -> NDArray:
        f = self.motion.frames
        x = np.clip(np.asarray(t, float) / FRAME, 0.0, len(f) - 1)
        i = np.minimum(np.floor(x).astype(int), len(f) - 2) if len(f) > 1 else np.zeros(
            len(x), int)
        w = (x - i)[:, None] if len(f) > 1 else np.zeros((len(x), 1))
        j = np.minimum(i + 1, len(f) - 1)
        return f[i] * (1 - w) + f[j] * w
