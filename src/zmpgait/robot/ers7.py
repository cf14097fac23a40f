"""Typed description of the Sony AIBO ERS-7, every number with its source.

Frame: x forward, y left, z up, origin at the midpoint of the four J1 axes, at
their height (``../shared/ERS7.md``). Internally everything is SI (m, kg, rad,
N·m); the sources quote mm and degrees, so numbers are written as the source
gives them times a unit constant.

Sources (most trusted first), abbreviated in the comments:
- [Sony]  OPEN-R "Model Information for ERS-7" (2004).
- [Tk]    Tekkotsu ``ERS-7.kin`` / ``ERS7Info.h``.
- [rUNSW] rUNSWift 2005 ``RobotDef.h``, ``legsGeometry.cc``, ``JointLimit.h``.
- [Wb]    Webots ``AiboErs7.proto`` (masses, "guesstimated").
- [cal]   this project's calibration (see the notes at :data:`SERVO` and
          :data:`CONTACT`): no published value exists.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import radians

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
    forearm_contact: bool


@dataclass(frozen=True)
class ServoModel:
    """Position-servo model of one leg joint (same for all twelve) [cal].

    Attributes:
        kp: proportional gain [N·m/rad].
        damping: joint viscous damping [N·m·s/rad].
        armature: reflected rotor inertia [kg·m²].
        torque_limit: actuator force range, symmetric [N·m].
        frictionloss: dry joint friction [N·m].
    """

    kp: float
    damping: float
    armature: float
    torque_limit: float
    frictionloss: float


@dataclass(frozen=True)
class ContactModel:
    """Paw and forearm collision parameters.

    Attributes:
        paw_radius: paw ball radius [m].
        forearm_radius: fore lower-leg capsule radius [m]; smaller than the paw
            so that the forearm touches only in low, pitched postures.
        solref: MuJoCo contact (time constant [s], damping ratio).
        solimp: MuJoCo contact impedance (d0, dwidth, width [m]).
    """

    paw_radius: float
    forearm_radius: float
    solref: tuple[float, float]
    solimp: tuple[float, float, float]


@dataclass(frozen=True)
class TrunkModel:
    """Trunk, head and tail as rigid bodies (head and tail joints held)."""

    mass: float
    com: tuple[float, float, float]
    half_size: tuple[float, float, float]
    head_mass: float
    neck_mass: float
    neck_pivot: tuple[float, float, float]
    neck_length: float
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
    motion_frame: float = 0.008  # [s] ERS-7 motion frame, 125 Hz [Sony]
    joint_speed_limit: tuple[float, float, float] = field(
        default=(4.87, 5.28, 5.28)  # [rad/s] J1, J2, J3, Sony via [Tk]
    )

    def leg(self, name: str) -> LegGeometry:
        """Geometry of leg ``name`` (``lf``, ``rf``, ``lh``, ``rh``), left-leg form."""
        if name not in LEGS:
            raise ValueError(f"leg must be one of {LEGS}, got {name!r}")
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


FORE_LIMITS = JointLimits(
    j1=(-115 * DEG, 130 * DEG),  # software limit [Sony]
    j2=(-10 * DEG, 88 * DEG),  # [Sony]
    j3=(-25 * DEG, 122 * DEG),  # [Sony]
)
HIND_LIMITS = JointLimits(
    j1=(-130 * DEG, 115 * DEG),  # [Sony]
    j2=(-10 * DEG, 88 * DEG),  # [Sony]
    j3=(-25 * DEG, 122 * DEG),  # [Sony]
)

FORE = LegGeometry(
    hip=(65 * MM, 62.5 * MM, 0.0),  # J1 at x=+65, J2 at y=±62.5 [Sony, Tk, rUNSW]
    # Thigh 69.5 mm along the leg, knee 9 mm forward, 4.7 mm outward [Tk].
    knee=(9 * MM, 4.7 * MM, -69.5 * MM),
    # Zero-pose ball centre (69, 67.2, -134.7) [Tk] minus the hip (65, 62.5, 0);
    # knee->ball 65.43 mm [Tk].
    paw=(4 * MM, 4.7 * MM, -134.7 * MM),
    limits=FORE_LIMITS,
    j1_sign=+1.0,  # positive J1 swings fore legs forward [Sony]
    j3_sign=+1.0,  # positive knee swings the forearm forward [Sony]
    thigh_mass=0.073,  # [Wb]
    shank_mass=0.073,  # [Wb]
    rotator_mass=0.050,  # J1 link [Wb]
    forearm_contact=True,  # forearm underside touches in low gaits [rUNSW]
)
HIND = LegGeometry(
    hip=(-65 * MM, 62.5 * MM, 0.0),  # [Sony, Tk, rUNSW]
    knee=(-9 * MM, 4.7 * MM, -69.5 * MM),  # hind knee 9 mm back [Tk]
    # Zero-pose ball centre (-60.5, 67.2, -135.8) [Tk]; knee->ball 67.65 mm [Tk].
    paw=(4.5 * MM, 4.7 * MM, -135.8 * MM),
    limits=HIND_LIMITS,
    j1_sign=-1.0,  # positive J1 swings hind legs backward [Sony]
    j3_sign=-1.0,  # positive knee swings the shank backward [Sony]
    thigh_mass=0.073,  # [Wb]
    shank_mass=0.073,  # [Wb]
    rotator_mass=0.050,  # [Wb]
    forearm_contact=False,
)

TRUNK = TrunkModel(
    mass=0.613,  # [Wb], body with battery
    com=(0.0, 0.0, -20 * MM),  # CoM 20 mm below the J1 plane [Wb]
    # Collision box: 180 wide overall with legs [Sony]; the trunk between the
    # legs is ~100 wide, ~200 long, ~80 tall (shape estimate, not a source).
    half_size=(100 * MM, 50 * MM, 40 * MM),
    head_mass=0.19,  # [Wb]
    neck_mass=0.025,  # neck links [Wb]
    neck_pivot=(67.5 * MM, 0.0, 19.5 * MM),  # neck tilt pivot [Tk]
    neck_length=80 * MM,  # second tilt 80 above the first [Tk]
    # Camera 81.06 forward and 14.6 below the second tilt axis [Tk].
    camera=(81.06 * MM, 0.0, -14.6 * MM),
    tail_pivot=(-102 * MM, 0.0, 33 * MM),  # [Tk]
    # Accelerometer: inside the trunk near its centre [Sony shows it in the
    # body; exact place unpublished]. Placed at the trunk CoM.
    accelerometer=(0.0, 0.0, -20 * MM),
)

# Servo calibration [cal]. ERS-7 servos have no published torque, gains or
# speed; Sony recommends at most 4.87 rad/s (J1) and 5.28 rad/s (J2, J3).
# The servo is a geared DC motor under a position loop: the actuator's torque
# is kp * error clipped to +-torque_limit (the stall torque), and the joint
# damping is the motor's back-EMF, torque_limit / no-load speed, so that the
# available torque falls linearly to zero at the no-load speed: 1.5 N·m over
# 10 rad/s (about twice Sony's recommended speed) gives 0.15 N·m·s/rad. A gait
# that asks for faster joints than that simply lags. Chosen with
# `python -m zmpgait.calibration` (docs/calibration.md) so that (a) the
# standing pose holds its height within 5 mm (tests/test_model.py), (b) the
# default trot walks 200-450 mm/s straight on the default carpet, (c) the
# simulation is stable at the 2 ms step with implicitfast integration.
SERVO = ServoModel(
    kp=8.0,  # [N·m/rad]
    damping=0.15,  # [N·m·s/rad] = torque_limit / 10 rad/s no-load speed
    armature=3e-4,  # [kg·m²] geared micro-servo rotor, order of magnitude
    torque_limit=1.5,  # [N·m] stall torque, ~3x the static need (0.3-0.6 N·m)
    frictionloss=0.005,  # [N·m]
)

CONTACT = ContactModel(
    paw_radius=11.7 * MM,  # [Tk] 11.72
    forearm_radius=9 * MM,  # [cal] below the paw radius, see docstring
    solref=(0.005, 1.0),  # [cal] soft rubber paw on carpet
    solimp=(0.9, 0.95, 1 * MM),  # [cal]
)


def ers7() -> RobotDescription:
    """A fresh ERS-7 description with this project's calibrated defaults."""
    return RobotDescription(
        name="ers7",
        fore=FORE,
        hind=HIND,
        trunk=TRUNK,
        servo=SERVO,
        contact=CONTACT,
    )
