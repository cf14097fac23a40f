"""The calibration set: real ERS-7 walks, built as published, with the speeds measured on them.

The measurements are rUNSWift 2005's own calibration tables
(``base/walkBase/data/<robot>/raw*.dat`` of the team's released code): for a
walk at each raw command (a stride, a side step or a turn step, in the walk
engine's own unit) the team timed the robot over a measured distance, or
through a full turn, while it walked at a beacon (``calWalk.cpp``). Three
robots walked the Normal walk's forward table and two its sideways and
turning tables; one robot the FastForward table. The Skelliptical PG31
walk's speed is the calibration polynomial of ``SkellipticalWalk.cc`` at its
largest command (no table of it is in the release), and the Tekkotsu default
walk's is its speed cap, with six of its parameters assumed (see
:func:`zmpgait.gait.presets.tekkotsu_default`).

Every walk has a *role*: ``fit`` (the identification fits the constants to
it) or ``held-out`` (predicted at the identified constants and compared).
Every walk is also a preset (``zmpgait walk --preset NAME``).
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable
from dataclasses import dataclass

from zmpgait.gait.params import GaitParams
from zmpgait.gait.published import (
    FRAME,
    runswift_fastforward_raw,
    runswift_normal_raw,
    runswift_pg31,
    tekkotsu_default,
)

NORMAL_CYCLE = 2 * 40 * FRAME  # [s] the Normal walk's cycle: PG 40 frames per half step
ROLES = ("fit", "held-out")
QUANTITIES = {"path_speed_mm_s": "mm/s", "lateral_speed_mm_s": "mm/s",
              "turn_rate_deg_s": "deg/s"}
"""What a walk's published figure is, and its unit: the speed along the walked
path, the speed to the left, the turn rate counter-clockwise."""

# rUNSWift 2005 Normal walk, raw forward command fc [mm] -> per robot
# (distance [cm], mean time [ms]) from base/walkBase/data/{4d35,5457,5466}/rawForward.dat
NORMAL_FORWARD: dict[float, tuple[tuple[float, float], ...]] = {
    10.0: ((170, 26013.3), (160, 24939.5), (170, 25868.9)),
    20.0: ((170, 12083.4), (163, 11506.2), (180, 11368.0)),
    30.0: ((180, 8256.71), (175, 8054.67), (180, 7968.25)),
    40.0: ((180, 6406.25), (175, 6397.07), (180, 6307.21)),
    50.0: ((180, 5864.05), (175, 6035.69), (180, 5653.36)),
}
# raw left command sc [mm] -> per robot (distance [cm], mean time [ms]),
# base/walkBase/data/{4d35,5457}/rawLeft.dat
NORMAL_LEFT: dict[float, tuple[tuple[float, float], ...]] = {
    20.0: ((190, 14401.6), (180, 12958.0)),
}
# raw turn command tc [mm] -> per robot the turn per cycle [deg], from
# base/walkBase/data/4d35/rawTurnCCW.dat (360 deg in 4509.67 ms) and
# base/walkBase/data/5457/rawTurnCCW.dat (53.7815 deg per step)
NORMAL_TURN: dict[float, tuple[float, ...]] = {
    20.0: (360.0 / 4.50967 * NORMAL_CYCLE, 53.7815),
}
# FastForward, raw fwdLen [cm] -> speed [cm/s], base/walkBase/data/1000/rawFFForward.dat
FASTFORWARD_FORWARD: dict[float, float] = {2.0: 12.28, 4.0: 25.25, 6.0: 36.54, 8.2: 41.01}


def _spread(values: tuple[float, ...]) -> float:
    """Relative standard deviation between robots."""
    return statistics.stdev(values) / statistics.fmean(values)


ROBOT_SPREAD = statistics.median(
    _spread(tuple(d * 10 / (t / 1e3) for d, t in rows)) for rows in NORMAL_FORWARD.values())
"""The median relative spread of speed between the three robots of the Normal
walk's forward table (about 3 %): the measurement error given to a figure
measured on one robot only, or derived from a calibration polynomial."""


@dataclass(frozen=True)
class CalibrationWalk:
    """One published real-robot walk with its measured figure.

    Attributes:
        name: its preset name.
        make: builds the gait as published.
        quantity: what was measured (a key of :data:`QUANTITIES`).
        published: the measured figure, mean over robots, in the quantity's unit.
        error: its relative standard error (robot-to-robot spread, or
            :data:`ROBOT_SPREAD` where one robot was measured).
        role: ``fit`` or ``held-out``.
        source: where the gait and the figure come from.
        note: how the figure was measured.
        assumed: what the source leaves out, and what is assumed.
    """

    name: str
    make: Callable[[], GaitParams]
    quantity: str
    published: float
    error: float
    role: str
    source: str
    note: str
    assumed: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(f"role = {self.role!r}; allowed: {', '.join(ROLES)}")
        if self.quantity not in QUANTITIES:
            raise ValueError(f"quantity = {self.quantity!r}; allowed: {', '.join(QUANTITIES)}")

    @property
    def unit(self) -> str:
        return QUANTITIES[self.quantity]

    @property
    def fitted(self) -> bool:
        return self.role == "fit"


def _normal_forward(fc: float, role: str) -> CalibrationWalk:
    speeds = tuple(d * 10 / (t / 1e3) for d, t in NORMAL_FORWARD[fc])
    return CalibrationWalk(
        f"runswift-normal-f{fc:g}", lambda: runswift_normal_raw(fc), "path_speed_mm_s",
        statistics.fmean(speeds), _spread(speeds), role,
        f"rUNSWift 2005: NormalWalk.cc, raw forward command fc = {fc:g} mm; "
        "base/walkBase/data/{4d35,5457,5466}/rawForward.dat",
        "three robots, each timed over 1.6-1.8 m walking at a beacon")


def _normal_left(sc: float, role: str) -> CalibrationWalk:
    speeds = tuple(d * 10 / (t / 1e3) for d, t in NORMAL_LEFT[sc])

    def make() -> GaitParams:
        return runswift_normal_raw(0.0, name=f"runswift-normal-l{sc:g}").replace(
            **{"locus.side_step": 4 * sc})

    return CalibrationWalk(
        f"runswift-normal-l{sc:g}", make, "lateral_speed_mm_s",
        statistics.fmean(speeds), _spread(speeds), role,
        f"rUNSWift 2005: NormalWalk.cc, raw left command sc = {sc:g} mm (a side "
        "stroke of 2 sc per half step); base/walkBase/data/{4d35,5457}/rawLeft.dat",
        "two robots, each timed over 1.8-1.9 m sideways")


def _normal_turn(tc: float, role: str, radius_mm: float) -> CalibrationWalk:
    rates = tuple(deg / NORMAL_CYCLE for deg in NORMAL_TURN[tc])

    def make() -> GaitParams:
        return runswift_normal_raw(0.0, name=f"runswift-normal-t{tc:g}").replace(
            **{"locus.turn_step": math.degrees(4 * tc / radius_mm)})

    return CalibrationWalk(
        f"runswift-normal-t{tc:g}", make, "turn_rate_deg_s",
        statistics.fmean(rates), _spread(rates), role,
        f"rUNSWift 2005: NormalWalk.cc, raw turn command tc = {tc:g} mm (a stroke "
        "of 2 tc per half step along each paw's turning direction); "
        "base/walkBase/data/{4d35,5457}/rawTurnCCW.dat",
        "two robots, timed through full turns on the spot",
        (f"the turn step is 4 tc over the mean distance {radius_mm:.0f} mm of the "
         "neutral paws from their centre (NormalWalk gives every paw the same stroke)",))


def _fastforward(fwd_cm: float, role: str) -> CalibrationWalk:
    return CalibrationWalk(
        f"runswift-fastforward-f{10 * fwd_cm:g}", lambda: runswift_fastforward_raw(10 * fwd_cm),
        "path_speed_mm_s", 10 * FASTFORWARD_FORWARD[fwd_cm], ROBOT_SPREAD, role,
        f"rUNSWift 2005: SkellipticalWalk.cc wpFastForward, raw fwdLen = {fwd_cm:g} cm; "
        "base/walkBase/data/1000/rawFFForward.dat",
        "one robot, walking at a beacon")


def neutral_radius_mm() -> float:
    """Mean distance of the Normal walk's neutral paws from their centre [mm]."""
    import numpy as np

    from zmpgait.gait.kinematic import neutral_feet
    from zmpgait.robot.ers7 import ers7

    xy = neutral_feet(runswift_normal_raw(0.0), ers7())[:, :2]
    return float(np.mean(np.linalg.norm(xy - xy.mean(axis=0), axis=1)) * 1e3)


def calibration_set() -> tuple[CalibrationWalk, ...]:
    """Every walk of the set, fitted walks first.

    Fitted: the Normal walk's forward table at 10, 30 and 50 mm (slow, middle,
    the saturated top), FastForward at 2 and 8.2 cm, and PG31; held out: the
    Normal walk at 20 and 40 mm, FastForward at 4 and 6 cm, the Normal walk's
    side step and turn, and the Tekkotsu walk.
    """
    pg31 = CalibrationWalk(
        "runswift-pg31", runswift_pg31, "path_speed_mm_s", 173.0 / (2 * 31 * FRAME),
        ROBOT_SPREAD, "fit",
        "rUNSWift 2005: SkellipticalWalk.cc (PG31 set, CLIP(cmdFwd, 17.3))",
        "17.3 cm per 0.496 s step: the team's calibration polynomial at its largest "
        "command", ("shortStep = 1 (full step)",))
    tekkotsu = CalibrationWalk(
        "tekkotsu-default", tekkotsu_default, "path_speed_mm_s", 170.0, 10 / 170,
        "held-out",
        "Tekkotsu CMPackWalkMC.cc (MAX_DX = 180 mm/s); body height, angle and period "
        "of its walk.prm", "160-180 mm/s; the middle is taken",
        ("J1-plane centre at the body height", "trot, duty 0.5",
         "paw homes under the J1 axes, 10 mm out", "lifts 20 mm", "half-ellipse locus"))
    return (
        _normal_forward(10.0, "fit"), _normal_forward(30.0, "fit"),
        _normal_forward(50.0, "fit"), _fastforward(2.0, "fit"), _fastforward(8.2, "fit"),
        pg31,
        _normal_forward(20.0, "held-out"), _normal_forward(40.0, "held-out"),
        _fastforward(4.0, "held-out"), _fastforward(6.0, "held-out"),
        _normal_left(20.0, "held-out"), _normal_turn(20.0, "held-out", neutral_radius_mm()),
        tekkotsu,
    )

