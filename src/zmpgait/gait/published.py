"""Published walks of the real ERS-7, each built as its source gives it.

The source is next to every number, and what the source leaves out is said
as an assumption. They run with ``ik_limits = "clip"``, as the real walk
engines clip joint commands into the joint limits; the Normal walk's commands
are its engine's own (:mod:`zmpgait.gait.quadwalk`). :data:`PUBLISHED` holds
their published speeds, which ``zmpgait calibrate`` fits the servo to; the
raw builders (``runswift_normal_raw``, ``runswift_fastforward_raw``) make the
walks of the calibration set (:mod:`zmpgait.gait.calibration_set`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from zmpgait.gait.params import GaitParams, Locus, Posture, Timing

FRAME = 0.008  # [s] ERS-7 motion frame: rUNSWift's PG counts these


def _inverse_positive_quadratic(x: float, a: float, b: float, c: float) -> float:
    """rUNSWift's ``inversePositiveQuadratic``: the root of a q**2 + b q + c = x."""
    return (-b + math.sqrt(b * b - 4 * a * (c - x))) / (2 * a)


def runswift_normal() -> GaitParams:
    """rUNSWift 2005 "Normal" walk, hand-tuned, at its largest forward step.

    rUNSWift 2005 code, ``robot/actuatorControl/NormalWalk.{h,cc}``,
    ``QuadWalk.cc``, ``PyCode/Action.py`` (``NormalWalk = (..., 40, 90, 110,
    20, 20, 59, 10, -50, 5)``): PG = 40 frames per half step (cycle 0.64 s);
    shoulder heights hF 90, hB 110 mm; lifts hdF = hdB = 20 mm; paw homes ffo 59,
    fso 10, bfo -50, bso 5 mm; a rectangular locus, the paw on the ground for
    PG of 2 PG frames (duty 0.5), a trot; the IK stands the paw pad on the
    ground. The joint commands are the engine's own (``kinematics =
    "runswift-quadwalk"``, :mod:`zmpgait.gait.quadwalk`: its planar leg model,
    its stride trim, its turn direction). Stride: the largest forward command, 19 cm per step
    (``FORWARD_MAX = 19.0``), calibrated to fc = inversePositiveQuadratic(19,
    -0.00246348, 0.570087, -1.12313) = 43.5 mm, so the ground stroke is
    2 fc = 86.9 mm per half step and the body advance 4 fc = 173.8 mm per cycle.
    """
    fc = _inverse_positive_quadratic(19.0, -0.00246348, 0.570087, -1.12313)  # [mm]
    return runswift_normal_raw(fc, name="runswift-normal")


def runswift_normal_raw(fc: float, name: str | None = None) -> GaitParams:
    """rUNSWift 2005 Normal walk at the raw forward command ``fc`` [mm].

    The raw command is NormalWalk's ``fc``, half the ground stroke per half
    step (rUNSWift's calibration tables, ``base/walkBase/data/*/rawForward.dat``,
    give the speed the robot walked at each ``fc`` from 5 to 50 mm): the body
    advances ``4 fc`` per cycle. Everything else as :func:`runswift_normal`.
    """
    return GaitParams(
        name=name or f"runswift-normal-f{fc:g}", ik_limits="clip",
        kinematics="runswift-quadwalk",
        posture=Posture(front_height=90.0, rear_height=110.0, fore_x=59.0, fore_y=10.0,
                        hind_x=-50.0, hind_y=5.0),
        timing=Timing(period=2 * 40 * FRAME, fore_duty_factor=0.5, hind_duty_factor=0.5),
        locus=Locus(step_length=4 * fc, front_lift=20.0, rear_lift=20.0,
                    fore_shape="rectangle", hind_shape="rectangle"),
    )


def runswift_pg31() -> GaitParams:
    """rUNSWift 2005 Skelliptical walk, PG31 set (on the paw pads), largest step.

    rUNSWift 2005 ``robot/actuatorControl/SkellipticalWalk.{h,cc}``,
    ``skelWalkParms::init()`` (``bUseGroundPoints = false``: the IK stands the
    paw pads): PG 31 frames per half step (cycle 0.496 s); hF 81, hB 115 mm;
    lifts 20 / 31 mm; homes 56.88, 15 / -54, 6 mm; duty 0.45 fore, 0.55 hind;
    half-ellipse loci with lead ramps (in, down, out, up) 0.06, 0.05, 0.02,
    0.02 fore and 0.11, 0.20, 0.20, 0.40 hind; thrust 0, canter 1 mm,
    sideOffset 3 mm. Stride: the largest command, 17.3 cm per step
    (``CLIP(cmdFwd, 17.3)``), calibrated by ``cmdFwd = 2.17145 fwdLen - 0.878``
    to fwdLen L = 83.7 mm: body advance 2 L per cycle.
    """
    length = (17.3 + 0.878) / 2.17145 * 10  # [mm]
    return runswift_pg31_raw(length, name="runswift-pg31", ground_points=False)


def runswift_pg31_raw(fwd_len: float, name: str | None = None,
                      ground_points: bool = True) -> GaitParams:
    """rUNSWift 2005 Skelliptical walk, PG31 set, at the raw forward command
    ``fwd_len`` [mm]: the parameters of :func:`runswift_pg31`, the body advancing
    ``2 fwd_len`` per cycle. With ``ground_points`` (the raw command mode the
    calibration tables were walked in: ``SkellipticalWalk::setParameters`` sets
    ``bUseGroundPoints`` there) the IK stands the forearms and the hind toes on
    the ground; without, the paw pads (the game walk's ``MWT_SKE_PG31``).
    """
    contact = ({"fore_contact": "forearm", "hind_contact": "toes"} if ground_points
               else {})
    return GaitParams(
        name=name or f"runswift-pg31-f{fwd_len:g}", ik_limits="clip",
        posture=Posture(front_height=81.0, rear_height=115.0, fore_x=56.88, fore_y=15.0,
                        hind_x=-54.0, hind_y=6.0, side_offset=3.0, **contact),
        timing=Timing(period=2 * 31 * FRAME, fore_duty_factor=0.45, hind_duty_factor=0.55),
        locus=Locus(step_length=2 * fwd_len, front_lift=20.0, rear_lift=31.0,
                    fore_shape="half-ellipse", hind_shape="half-ellipse",
                    fore_lead_in=0.06, fore_lead_down=0.05, fore_lead_out=0.02,
                    fore_lead_up=0.02, hind_lead_in=0.11, hind_lead_down=0.20,
                    hind_lead_out=0.20, hind_lead_up=0.40, canter=1.0),
    )


def runswift_skelliptical() -> GaitParams:
    """rUNSWift 2005 Skelliptical "FastForward" walk, learned, largest step.

    rUNSWift 2005 ``SkellipticalWalk.cc``, ``wpFastForward.read("22 74.4 119.5
    34.3 46 27.1 9.6 -11.2 6.3 20 20 47.8 59 5.7 5.4 2.7 4.1 12 1.3 4.1 5.6 5.1
    3 0 ...")``, the default game walk: PG 22 frames per half step (cycle
    0.352 s); hF 74.4, hB 119.5 mm; lifts 34.3 / 46 mm; homes 27.1, 9.6 /
    -11.2, 6.3 mm; duty 0.478 / 0.59; lead ramps 0.057, 0.054, 0.027, 0.041
    fore and 0.12, 0.013, 0.041, 0.056 hind; thrust 5.1, canter 3 mm. The IK
    stands the forearm's underside (``fbLegBase``) and the hind toes
    (``bbLegToesGnd``) on the ground. Stride: the largest command of the 2005
    Osaka calibration, 14.28 cm per step, fwdLen = inversePositiveQuadratic(
    14.28, -0.1762, 3.51343, -2.65701) = 81.6 mm: body advance 2 L per cycle.
    """
    length = 10 * _inverse_positive_quadratic(14.28, -0.1762, 3.51343, -2.65701)  # [mm]
    return runswift_fastforward_raw(length, name="runswift-skelliptical")


def runswift_fastforward_raw(fwd_len: float, name: str | None = None) -> GaitParams:
    """rUNSWift 2005 FastForward walk at the raw forward command ``fwd_len`` [mm].

    The raw command is SkellipticalWalk's ``fwdLen`` (rUNSWift's calibration
    table ``base/walkBase/data/1000/rawFFForward.dat`` gives the speed the
    robot walked at each from 1 to 8.2 cm): the body advances ``2 fwd_len``
    per cycle. Everything else as :func:`runswift_skelliptical`.
    """
    return GaitParams(
        name=name or f"runswift-fastforward-f{fwd_len:g}", ik_limits="clip",
        posture=Posture(front_height=74.4, rear_height=119.5, fore_x=27.1, fore_y=9.6,
                        hind_x=-11.2, hind_y=6.3, fore_contact="forearm",
                        hind_contact="toes"),
        timing=Timing(period=2 * 22 * FRAME, fore_duty_factor=0.478, hind_duty_factor=0.59),
        locus=Locus(step_length=2 * fwd_len, front_lift=34.3, rear_lift=46.0,
                    fore_shape="half-ellipse", hind_shape="half-ellipse",
                    fore_lead_in=0.057, fore_lead_down=0.054, fore_lead_out=0.027,
                    fore_lead_up=0.041, hind_lead_in=0.12, hind_lead_down=0.013,
                    hind_lead_out=0.041, hind_lead_up=0.056, thrust=5.1, canter=3.0),
    )


def runswift_pg22_raw(fwd_len: float, name: str | None = None) -> GaitParams:
    """rUNSWift 2005 Skelliptical walk, PG22 set, at the raw forward command ``fwd_len`` [mm].

    rUNSWift 2005 ``SkellipticalWalk.cc``, ``wpPG22.read("22 95 110 20 20 35 10
    -20 5 20 20 50 60 5 5 2 2 11 2 2 4 3 1 0 0 0 105 100 100 0 0")`` in the
    order of ``skelWalkParms::read``: PG 22 frames per half step (cycle 0.352 s);
    hF 95, hB 110 mm; lifts 20 / 20 mm; homes 35, 10 / -20, 5 mm; duty 0.50 /
    0.60; lead ramps 0.05, 0.05, 0.02, 0.02 fore and 0.11, 0.02, 0.02, 0.04
    hind; thrust 3, canter 1 mm, no side offset. The raw command mode that
    the calibration tables were walked in (``setParameters``,
    ``MWT_RAW_COMMAND``) sets ``bUseGroundPoints``: the IK stands the
    forearm's underside and the hind toes on the ground, as in FastForward.
    The body advances ``2 fwd_len`` per cycle (rUNSWift's calibration table
    ``base/walkBase/data/1000/rawForward.dat``: 1 to 7 cm).
    """
    return GaitParams(
        name=name or f"runswift-pg22-f{fwd_len:g}", ik_limits="clip",
        posture=Posture(front_height=95.0, rear_height=110.0, fore_x=35.0, fore_y=10.0,
                        hind_x=-20.0, hind_y=5.0, fore_contact="forearm",
                        hind_contact="toes"),
        timing=Timing(period=2 * 22 * FRAME, fore_duty_factor=0.50, hind_duty_factor=0.60),
        locus=Locus(step_length=2 * fwd_len, front_lift=20.0, rear_lift=20.0,
                    fore_shape="half-ellipse", hind_shape="half-ellipse",
                    fore_lead_in=0.05, fore_lead_down=0.05, fore_lead_out=0.02,
                    fore_lead_up=0.02, hind_lead_in=0.11, hind_lead_down=0.02,
                    hind_lead_out=0.02, hind_lead_up=0.04, thrust=3.0, canter=1.0),
    )


def tekkotsu_default() -> GaitParams:
    """Tekkotsu's default ERS-7 walk (CMPack ``WalkMC``), at its speed cap.

    Given: body height 105 mm, body angle 12° head-down, period 670 ms (the
    walk's ``walk.prm``, as this project's robot data quote it); the command
    cap ``MAX_DX = 180`` mm/s (Tekkotsu ``Motion/CMPackWalkMC.cc``), so the
    body advance is 180 mm/s x 0.67 s = 120.6 mm per cycle. Assumed, because
    ``walk.prm`` is a binary file no public source decodes: the body height is
    that of the J1 plane's centre (front 105 - 65 sin 12°, rear 105 + 65 sin
    12°); a trot with duty 0.5, as every sourced ERS-7 trot (rUNSWift Normal,
    UPenn); paw homes under the J1 axes, 10 mm out; lifts 20 mm; a half-ellipse
    locus (CMPack's swing is a cubic spline whose end slopes are in the same
    file).
    """
    dz = 65.0 * math.sin(math.radians(12.0))
    return GaitParams(
        name="tekkotsu-default", ik_limits="clip",
        posture=Posture(front_height=105.0 - dz, rear_height=105.0 + dz, fore_x=0.0,
                        fore_y=10.0, hind_x=0.0, hind_y=10.0),
        timing=Timing(period=0.67, fore_duty_factor=0.5, hind_duty_factor=0.5),
        locus=Locus(step_length=180.0 * 0.67, front_lift=20.0, rear_lift=20.0,
                    fore_shape="half-ellipse", hind_shape="half-ellipse"),
    )


@dataclass(frozen=True)
class PublishedWalk:
    """A real-robot walk with a measured speed, for calibration.

    Attributes:
        name: the preset's name.
        make: makes the gait.
        speed_mm_s: the published forward speed [mm/s].
        source: where the gait and the speed come from.
        speed_note: how the speed was measured.
        assumed: the parameters the source leaves out, and what was assumed.
        fitted: whether the calibration fits the constants to this walk; a
            walk most of whose parameters are assumed is only predicted.
    """

    name: str
    make: Callable[[], GaitParams]
    speed_mm_s: float
    source: str
    speed_note: str
    assumed: tuple[str, ...] = ()
    fitted: bool = True


PUBLISHED: tuple[PublishedWalk, ...] = (
    PublishedWalk(
        "runswift-normal", runswift_normal, 190.0 / (2 * 40 * FRAME),
        "rUNSWift 2005 code: NormalWalk.cc (FORWARD_MAX = 19.0 cm per step), "
        "Action.py (NormalWalk parameters)",
        "19 cm per 0.64 s step: the team's largest calibrated forward step, timed "
        "walking to a beacon (calWalk.py)"),
    PublishedWalk(
        "runswift-pg31", runswift_pg31, 173.0 / (2 * 31 * FRAME),
        "rUNSWift 2005 code: SkellipticalWalk.cc (PG31 set, CLIP(cmdFwd, 17.3))",
        "17.3 cm per 0.496 s step: the team's largest calibrated forward step",
        ("shortStep = 1 (full step)",)),
    PublishedWalk(
        "runswift-skelliptical", runswift_skelliptical, 142.8 / (2 * 22 * FRAME),
        "rUNSWift 2005 code: SkellipticalWalk.cc (wpFastForward, Osaka calibration "
        "CLIP(cmdFwd, -10.2, 14.28))",
        "14.28 cm per 0.352 s step: the largest calibrated forward step (the other "
        "calibration in the same file gives 15.04 cm, 427 mm/s)",
        ("shortStep = 1 (full step)",)),
    PublishedWalk(
        "tekkotsu-default", tekkotsu_default, 170.0,
        "Tekkotsu CMPackWalkMC.cc (MAX_DX = 180 mm/s); body height, angle and period "
        "of its walk.prm",
        "160-180 mm/s; the middle is taken",
        ("J1-plane centre at the body height", "trot, duty 0.5",
         "paw homes under the J1 axes, 10 mm out", "lifts 20 mm", "half-ellipse locus"),
        fitted=False),
)
"""The calibration set: published walks with measured speeds. The Tekkotsu
walk's parameter file is not public, so six of its parameters are assumptions:
it is predicted at the fitted constants, not fitted to."""


