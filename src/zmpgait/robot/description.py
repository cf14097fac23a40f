"""The types a robot is described by: joint limits, collision shapes, leg
geometry, servo, sway mode, contact, trunk, and the :class:`RobotDescription`
that holds them (units SI; the ERS-7's values are in :mod:`zmpgait.robot.ers7`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from math import radians

from zmpgait.errors import ParameterError

MM = 1e-3  # [m] per mm
DEG = radians(1.0)  # [rad] per degree

LEGS: tuple[str, ...] = ("lf", "rf", "lh", "rh")
"""Leg names: left fore, right fore, left hind, right hind (actuator order)."""

JOINTS: tuple[str, ...] = ("j1", "j2", "j3")
"""Joint names per leg: rotator (J1), abductor (J2), knee (J3)."""


@dataclass(frozen=True)
class JointLimits:
    """Software joint limits [rad] of one leg type (J1, J2, J3)."""

    j1: tuple[float, float]
    j2: tuple[float, float]
    j3: tuple[float, float]

    def as_tuple(self) -> tuple[tuple[float, float], ...]:
        return (self.j1, self.j2, self.j3)


SHAPE_KINDS = ("sphere", "capsule", "ellipsoid", "box")


@dataclass(frozen=True)
class Shape:
    """One geometric primitive attached to a body, in MuJoCo's terms [m].

    Attributes:
        name: geom name suffix ("" for an unnamed visual shape).
        kind: ``sphere``, ``capsule``, ``ellipsoid`` or ``box``.
        size: MuJoCo size (radius; radius; semi-axes; half-sizes).
        pos: centre in the body frame (left-leg form for legs).
        fromto: a capsule's axis end points instead of ``pos`` (6 numbers).
        axisangle: rotation (x, y, z, angle [rad]) of the shape, or None.
        collides: True for a collision shape, False for a visual-only one.
        dark: drawn in the dark joint colour rather than the body's.
        hidden: a collision shape that renders leave out (geom group 3),
            where a visual shape draws the part instead.
    """

    name: str
    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fromto: tuple[float, ...] | None = None
    axisangle: tuple[float, float, float, float] | None = None
    collides: bool = True
    dark: bool = False
    hidden: bool = False


@dataclass(frozen=True)
class LegGeometry:
    """Zero-pose geometry of one left leg in its hip frame [m].

    The hip frame sits at the J1/J2 intersection, axes parallel to the body's.
    Right legs are the mirror image in y.

    Attributes:
        hip: J1/J2 intersection in the body frame (left leg) [m].
        knee: J3 axis point relative to the hip, legs straight down [m].
        paw: paw-ball centre relative to the hip, legs straight down [m].
        limits: software joint limits [rad].
        j1_sign: +1 if a positive J1 angle swings the foot forward (fore legs),
            -1 if backward (hind legs).
        j3_sign: +1 if a positive knee angle swings the lower leg forward.
        thigh_mass, shank_mass, rotator_mass: link masses [kg].
        casing: lower-leg casing shapes in the shank frame (origin at the
            knee, axes of the zero pose), besides the paw ball; the first one
            is the casing whose ground contact is reported (``{leg}_forearm``
            on the fore legs, ``{leg}_shin`` on the hind legs).
        contact_points: the points of the lower leg a stance leg can stand
            on, in the shank frame [m], each with its height above the ground
            when it stands [m]: ``paw`` (the tip of the paw pad, the point
            the real robot's walk engines place), on the fore legs
            ``forearm`` (the vertex of the forearm casing's underside), on
            the hind legs ``toes`` (the hind foot's toes).
    """

    hip: tuple[float, float, float]
    knee: tuple[float, float, float]
    paw: tuple[float, float, float]
    limits: JointLimits
    j1_sign: float
    j3_sign: float
    thigh_mass: float
    shank_mass: float
    rotator_mass: float
    casing: tuple[Shape, ...]
    contact_points: tuple[tuple[str, tuple[float, float, float], float], ...]

    def contact_point(self, name: str) -> tuple[tuple[float, float, float], float]:
        """(point in the shank frame [m], its height above ground [m]) of ``name``."""
        for key, point, height in self.contact_points:
            if key == name:
                return point, height
        raise ParameterError(f"this leg has no contact point {name!r}; it has: "
                         + ", ".join(k for k, _, _ in self.contact_points))

    @property
    def casing_name(self) -> str:
        """Name suffix of the lower-leg casing whose contact is reported."""
        return self.casing[0].name


SERVO_JOINTS = ("j1", "j2", "j3")


@dataclass(frozen=True)
class ServoModel:
    """Sony's ERS-7 leg servo: an on-board position PID driving a geared DC motor.

    The PID's output is the motor's PWM duty ``u`` in [-1, 1]; a DC motor
    behind a gearbox turns it into the joint torque along its torque-speed
    line::

        u   = clip(g (P e + D T_s de/dt), -1, 1)      e = target - angle [rad]
        tau = tau_stall (u - omega / omega_0) - friction

    with Sony's default gains (P, I, D) per joint [OPEN-R], the servo sample
    period ``T_s``, an unknown scale ``g`` from OPEN-R gain units to duty per
    radian [id], the stall torque ``tau_stall`` and no-load speed ``omega_0``
    at the joint [id], the gearbox's reflected rotor inertia (armature) and
    dry friction [est]. In MuJoCo: a position actuator with
    ``kp = tau_stall g P``, ``kv = tau_stall g D T_s`` and force range
    ``+-tau_stall``, joint damping ``tau_stall / omega_0`` (back-EMF),
    ``armature`` and ``frictionloss``.

    The integral term is left out: with Sony's I, the integral time
    ``P T_s / I`` is about 29 s, 70 gait cycles, so over a trial it adds
    less than 2 % of the proportional action (:attr:`integral_time`).

    Attributes:
        pid_gains: (P, I, D) of J1, J2, J3 in OPEN-R units (gain / 2**(16 - shift)).
        servo_period: PID sample period T_s [s].
        gain_scale: g [1/rad per OPEN-R P unit].
        stall_torque: [N·m] at the joint.
        no_load_speed: [rad/s] at the joint (J1's, where ``speed_ratio`` sets
            the others apart).
        armature: reflected rotor inertia [kg·m²].
        frictionloss: gearbox dry friction [N·m].
        speed_ratio: each joint type's no-load speed (J1, J2, J3) over
            ``no_load_speed`` (default: one speed for all).
    """

    pid_gains: tuple[tuple[float, float, float], ...]
    servo_period: float
    gain_scale: float
    stall_torque: float
    no_load_speed: float
    armature: float
    frictionloss: float
    speed_ratio: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        if len(self.speed_ratio) != 3 or not all(
                math.isfinite(r) and r > 0 for r in self.speed_ratio):
            raise ParameterError(f"servo.speed_ratio = {self.speed_ratio!r}; allowed: "
                                 "three finite ratios > 0 (J1, J2, J3)")

    def kp(self, joint: int) -> float:
        """Position gain of joint type ``joint`` (0 = J1 ...) [N·m/rad]."""
        return self.stall_torque * self.gain_scale * self.pid_gains[joint][0]

    def kv(self, joint: int) -> float:
        """Derivative gain of joint type ``joint`` [N·m·s/rad]."""
        return (self.stall_torque * self.gain_scale * self.pid_gains[joint][2]
                * self.servo_period)

    @property
    def damping(self) -> float:
        """Back-EMF damping tau_stall / omega_0 of J1 [N·m·s/rad]."""
        return self.damping_of(0)

    def damping_of(self, joint: int) -> float:
        """Back-EMF damping of joint type ``joint`` (0 = J1 ...) [N·m·s/rad]."""
        return self.stall_torque / (self.no_load_speed * self.speed_ratio[joint])

    @property
    def torque_limit(self) -> float:
        """Actuator force range, symmetric [N·m] (the stall torque)."""
        return self.stall_torque

    def integral_time(self, joint: int) -> float:
        """P T_s / I of joint type ``joint`` [s]: how slowly the left-out I term acts."""
        p, i, _ = self.pid_gains[joint]
        return p * self.servo_period / i


@dataclass(frozen=True)
class SwayMode:
    """The body's lateral sway on its stance legs, as a damped second-order mode.

    The body (1.6 kg) rests on the stance legs' servos, whose stiffness makes
    it a mass on springs: commanded to sway laterally by ``u``, its CoM ``y``
    answers ``H(ω) = 1 / (1 - r² + 2iζr)``, r = ω / ω_n. The ZMP planner
    commands the planned sway through the inverse of this response
    (docs/zmp.md, "Executing the plan").

    Attributes:
        natural_frequency: ω_n [rad/s].
        damping_ratio: ζ [-].
    """

    natural_frequency: float
    damping_ratio: float

    def inverse(self, omega: float) -> complex:
        """1 / H(ω): the command per unit of wanted sway at ``omega`` [rad/s]."""
        r = omega / self.natural_frequency
        return complex(1.0 - r * r, 2.0 * self.damping_ratio * r)


@dataclass(frozen=True)
class ContactModel:
    """Paw and casing contact with the carpet.

    Attributes:
        paw_radius: paw ball radius [m].
        solref: MuJoCo contact (time constant [s], damping ratio): the carpet
            and rubber pad's softness.
        solimp: MuJoCo contact impedance (d0, dwidth, width [m]).
        condim: contact dimensionality (6: sliding, torsional and rolling
            friction, for a rubber ball on carpet).
    """

    paw_radius: float
    solref: tuple[float, float]
    solimp: tuple[float, float, float]
    condim: int = 6


@dataclass(frozen=True)
class TrunkModel:
    """Trunk, head and tail as rigid bodies (head and tail joints held).

    Attributes:
        shapes: trunk shapes in the body frame (collision and visual).
        head_shapes: head shapes relative to the second neck tilt axis.
    """

    mass: float
    com: tuple[float, float, float]
    inertia_half_size: tuple[float, float, float]
    shapes: tuple[Shape, ...]
    head_mass: float
    neck_mass: float
    neck_pivot: tuple[float, float, float]
    neck_length: float
    head_shapes: tuple[Shape, ...]
    camera: tuple[float, float, float]
    tail_pivot: tuple[float, float, float]
    accelerometer: tuple[float, float, float]


@dataclass(frozen=True)
class RobotDescription:
    """Everything the MJCF generator and the kinematics need to know."""

    name: str
    fore: LegGeometry
    hind: LegGeometry
    trunk: TrunkModel
    servo: ServoModel
    contact: ContactModel
    sway_mode: SwayMode | None = None
    motion_frame: float = 0.008  # [s] ERS-7 motion frame, 125 Hz [Sony]
    joint_speed_limit: tuple[float, float, float] = field(
        default=(4.865, 5.280, 5.280)  # [rad/s] J1, J2, J3, Sony via [Tk] MaxOutputSpeed
    )

    def leg(self, name: str) -> LegGeometry:
        """Geometry of leg ``name`` (``lf``, ``rf``, ``lh``, ``rh``), left-leg form."""
        if name not in LEGS:
            raise ParameterError(f"leg must be one of {LEGS}, got {name!r}")
        return self.fore if name[1] == "f" else self.hind

    @property
    def total_mass(self) -> float:
        """Sum of all link masses [kg]."""
        legs = 2 * (
            self.fore.rotator_mass + self.fore.thigh_mass + self.fore.shank_mass
        ) + 2 * (self.hind.rotator_mass + self.hind.thigh_mass + self.hind.shank_mass)
        t = self.trunk
        return t.mass + t.head_mass + t.neck_mass + legs


def leg_side(name: str) -> float:
    """+1 for left legs, -1 for right legs."""
    return 1.0 if name[0] == "l" else -1.0
