"""rUNSWift's QuadWalk engine: the leg model its Normal walk computes joint commands by.

The real robots walked rUNSWift's Normal walk (``NormalWalk.cc``) through the
joint angles its engine (``QuadWalk.cc``) computed, and that engine does not
use the ERS-7's exact legs. This module reproduces what it does, so that the
model is sent the same joint commands the robots were [rUNSW 2005,
``robot/actuatorControl/QuadWalk.cc``, ``legsGeometry.h``, ``share/RobotDef.h``]:

- **Its inverse kinematics** (``QuadWalk::frontJointAngles``,
  ``backJointAngles``) is a planar leg: a thigh of ``l1`` = 69.5 mm with the
  knee ``l3`` = 9 mm forward of it, a lower leg of ``l2`` = 77.36 mm (fore) or
  ``l4`` = 83.14 mm (hind) from the knee to the paw with the same 9 mm back,
  abducted about an axis through the shoulder and swung by the rotator
  (``SHOULDER_TO_KNEE``, ``KNEE_TO_PAW_FRONT``, ``KNEE_TO_PAW_REAR``,
  ``KNEE_OFFSET``). The ERS-7's knee also sits 4.7 mm *outward* of the
  abductor's plane (Tekkotsu's kinematics; rUNSWift's own later IK,
  ``legsGeometry.cc`` ``tLeg``, the one its Skelliptical walk uses, has it);
  the Normal walk's IK leaves it out. Its abduction is ``asin(s / v)`` for a
  paw ``s`` outward of the shoulder (``v`` the leg's length in its plane), so
  the real paw lands about 4.7 mm further out than planned, and the abductor
  reaches its -10 degree software limit (``JointLimit.h`` ``MIN_SHOULDER``)
  about 4.7 mm of side stroke later than the exact IK would put it there.
- **Its stride trim** (``QuadWalk::binSearch``): a command whose locus
  corners that IK cannot reach (``testParams``: an ``acos`` or ``asin`` out of
  its domain) is scaled down, forward, sideways and turn together, by
  bisection to within 0.1 mm, until every corner is reached.
- **Its turn** (``NormalWalk::get*StartEnd``): each paw's turning stroke
  ``tc`` runs along one fixed direction, perpendicular to the diagonal of the
  rectangle of the shoulders and hips, ``atan(BODY_WIDTH / BODY_LENGTH)`` =
  ``atan(134.4 / 130)`` = 45.96 degrees (``theta5``), whatever the paw's
  neutral position; the stroke is ``tc`` on every leg.

The engine clips the angles into the joint limits afterwards
(``clipBadJointLimit``), as ``ik_limits = "clip"`` does for every published
walk. It clips the knee at 125 degrees (``JointLimit.h``), above Sony's
software limit of 122 that the model's joint range keeps; the model clips at
its own limits.

Lengths are in mm in the engine's leg frame: ``x`` forward along the body,
``y`` down, ``z`` outward, from the shoulder (the J1/J2 intersection).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zmpgait.robot.ers7 import LEGS, RobotDescription, leg_side
from zmpgait.robot.kinematics import IKResult, hip_position

THIGH = 69.5  # [mm] l1, SHOULDER_TO_KNEE [rUNSW RobotDef.h]
LOWER_FORE = 77.36  # [mm] l2, KNEE_TO_PAW_FRONT [rUNSW RobotDef.h]
LOWER_HIND = 83.14  # [mm] l4, KNEE_TO_PAW_REAR [rUNSW RobotDef.h]
KNEE_OFFSET = 9.0  # [mm] l3, KNEE_OFFSET [rUNSW RobotDef.h]
BODY_LENGTH = 130.0  # [mm] shoulder to hip, BODY_LENGTH [rUNSW RobotDef.h]
BODY_WIDTH = 134.4  # [mm] BODY_WIDTH [rUNSW RobotDef.h]
TURN_DIRECTION = math.atan(BODY_WIDTH / BODY_LENGTH)
"""[rad] the angle of every leg's turning stroke from the body's side axis
(``theta5`` of ``QuadWalk.cc``): 45.96 degrees."""
_LIMIT_TOL = 1e-9  # [rad] slack on the joint limits, as the exact IK clips
TRIM_TOLERANCE = 0.1
"""[mm] the bisection of the stride trim stops when the command it still
doubts is this small (``binSearch``'s ``delta > 0.1``)."""


def leg_point(j1: ArrayLike, j2: ArrayLike, j3: ArrayLike, fore: bool) -> NDArray[np.float64]:
    """Where the engine's leg model puts the paw at joint angles (J1 rotator,
    J2 abductor, J3 knee) [rad]: ``(..., 3)`` [mm], engine leg frame.

    In the leg's plane the paw is at ``(u, v)``: the knee at ``(l3, l1)`` and
    the lower leg ``(-l3, l2)`` from it turned by the knee; the abductor tips
    that plane out by ``j2``, the rotator swings it forward (fore legs) or back
    (hind legs, ``x`` mirrored) by ``j1``.
    """
    j1, j2, j3 = (np.asarray(a, float) for a in (j1, j2, j3))
    lower = LOWER_FORE if fore else LOWER_HIND
    u = KNEE_OFFSET - KNEE_OFFSET * np.cos(j3) + lower * np.sin(j3)
    v = THIGH + KNEE_OFFSET * np.sin(j3) + lower * np.cos(j3)
    a = v * np.cos(j2)
    x = a * np.sin(j1) + u * np.cos(j1)
    return np.stack([x if fore else -x, a * np.cos(j1) - u * np.sin(j1), v * np.sin(j2)], -1)


def leg_angles(point: ArrayLike, fore: bool) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """The engine's inverse kinematics (``frontJointAngles``, ``backJointAngles``).

    Args:
        point: paw targets ``(..., 3)`` [mm], engine leg frame.
        fore: a fore leg (else a hind one).

    Returns:
        ``(q, ok)``: the angles (J1, J2, J3) [rad] ``(..., 3)``, and where the
        engine finds a solution (its ``noSolution`` is false). Where it finds
        none, each ``acos``/``asin`` argument is clamped into its domain (the
        nearest angles). Its knee formula gives knees of 0.245 rad (14 degrees)
        and more, as the walks bend them.
    """
    p = np.asarray(point, float)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    lower = LOWER_FORE if fore else LOWER_HIND
    l1, l3 = THIGH, KNEE_OFFSET
    knee_arg = ((l1 * l1 + 2 * l3 * l3 + lower * lower - x * x - y * y - z * z)
                / (2 * math.sqrt((l1 * l1 + l3 * l3) * (lower * lower + l3 * l3))))
    j3 = (2 * math.pi - math.atan(l1 / l3) - math.atan(lower / l3)
          - np.arccos(np.clip(knee_arg, -1.0, 1.0)))
    u = 2 * l3 * np.sin(j3 / 2) ** 2 + lower * np.sin(j3)
    v = l1 + 2 * l3 * np.sin(j3 / 2) * np.cos(j3 / 2) + lower * np.cos(j3)
    abd_arg = z / v
    j2 = np.arcsin(np.clip(abd_arg, -1.0, 1.0))
    a = v * np.cos(j2)
    sx = x if fore else -x
    rot_arg = (y * a + u * sx) / (u * u + a * a)
    j1 = np.arccos(np.clip(rot_arg, -1.0, 1.0))
    # the engine's "bit of fudginess": acos gives the rotator's magnitude only
    j1 = np.where(np.abs(sx - a * np.sin(j1) - u * np.cos(j1)) > 1e-3, -j1, j1)
    ok = (np.abs(knee_arg) <= 1.0) & (np.abs(abd_arg) <= 1.0) & (np.abs(rot_arg) <= 1.0)
    return np.stack([j1, j2, j3], axis=-1), ok


def body_ik(robot: RobotDescription, feet: ArrayLike,
            points: list[str] | None = None) -> IKResult:
    """The engine's joint angles for paw targets in the body frame, as
    :func:`zmpgait.robot.kinematics.body_ik` gives the exact ones.

    Args:
        feet: ``(..., 4, 3)`` [m], body frame, legs in ``LEGS`` order.
        points: each leg's contact point; the engine stands its paws, so every
            one must be ``paw``.

    Returns:
        :class:`~zmpgait.robot.kinematics.IKResult`: ``q`` ``(..., 12)``,
        ``in_workspace`` where the engine finds a solution, ``reachable`` where
        that solution is also inside the robot's joint limits, ``saturated``
        the angles clipped into them.
    """
    if points is not None and any(p != "paw" for p in points):
        raise ValueError(f"the QuadWalk engine stands its paws, not {points}")
    feet = np.asarray(feet, float)
    q = np.empty(feet.shape[:-2] + (4, 3))
    ok = np.empty(feet.shape[:-1], bool)
    lo = np.empty((4, 3))
    hi = np.empty((4, 3))
    for i, leg in enumerate(LEGS):
        side = leg_side(leg)
        rel = (feet[..., i, :] - hip_position(robot, leg)) * 1e3
        engine = np.stack([rel[..., 0], -rel[..., 2], side * rel[..., 1]], axis=-1)
        q[..., i, :], ok[..., i] = leg_angles(engine, leg[1] == "f")
        lo[i], hi[i] = np.asarray(robot.leg(leg).limits.as_tuple(), float).T
    within = ((q >= lo) & (q <= hi)).all(axis=-1)
    saturated = np.clip(q, lo + _LIMIT_TOL, hi - _LIMIT_TOL)
    shape = feet.shape[:-2] + (12,)
    return IKResult(q=q.reshape(shape), reachable=ok & within, in_workspace=ok,
                    saturated=saturated.reshape(shape))


def turn_arms(rel: NDArray[np.float64]) -> NDArray[np.float64]:
    """Each leg's lever of the turn, ``(4, 2)`` [mm], as the engine turns: at
    the mean distance of the neutral points ``rel`` (``(4, 2)``, from their
    centre) from the centre, along the diagonal of the shoulder rectangle
    (:data:`TURN_DIRECTION`) into the leg's own quadrant. A turn of ``a``
    radians per cycle then strokes every paw by ``a`` times that distance."""
    radius = float(np.mean(np.linalg.norm(rel, axis=1)))
    unit = np.array([math.cos(TURN_DIRECTION), math.sin(TURN_DIRECTION)])
    return radius * np.sign(rel) * unit


def trim(reachable: Callable[[float], bool], size: float) -> float:
    """The share of a command the engine keeps (``QuadWalk::binSearch``).

    Args:
        reachable: whether the command scaled by a factor in [0, 1] is
            reached at every corner of its locus.
        size: the command's size [mm] (the root sum of squares of its
            forward, side and turn strokes), for the bisection's tolerance.

    Returns:
        1 if the whole command is reached; 0 if not even standing is; else the
        largest factor found reachable, the bisection stopping when the doubted
        interval times ``size`` is at most :data:`TRIM_TOLERANCE`.
    """
    if reachable(1.0):
        return 1.0
    if not reachable(0.0):
        return 0.0
    low, high = 0.0, 1.0
    while (high - low) * size > TRIM_TOLERANCE:
        mid = 0.5 * (low + high)
        if reachable(mid):
            low = mid
        else:
            high = mid
    return low
