"""Measured ZMP: the centre of pressure of a trial against its support polygon.

The planned support polygon of a frame is the paper's polygon (eqs 1-7) of
the diagonal pair on the ground, built from the *planned* joint targets of
that frame placed at the body's *measured* pose. The *actual* polygon is the
same built from the measured joint angles; the difference between the two
margins is the servos' tracking error. The measured ZMP is the
centre of pressure of the simulated contact forces (:attr:`Trace.cop`).
Two-leg stance frames are those in which exactly one diagonal pair touches.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from zmpgait.robot.ers7 import LEGS, RobotDescription, leg_side
from zmpgait.robot.kinematics import body_fk, hip_position, knee_fk, leg_reach
from zmpgait.sim.trace import Trace, body_to_world
from zmpgait.zmp.polygon import SupportPolygon, signed_margin, support_polygon

PAIR_LEGS = ((LEGS.index("lf"), LEGS.index("rh")), (LEGS.index("rf"), LEGS.index("lh")))
"""Leg indices (front, rear) of the diagonal pairs LF+RH and RF+LH."""


def stance_polygons(trace: Trace, robot: RobotDescription, frames: NDArray, pair: NDArray,
                    actual: bool = False) -> SupportPolygon:
    """World-frame support polygon of the stance pair of each selected frame.

    Args:
        frames: frame indices.
        pair: the stance pair per frame: 0 = LF+RH, 1 = RF+LH.
        actual: build them from the measured joint angles instead of the
            planned targets.
    """
    idx = np.asarray(frames)
    pair = np.asarray(pair)
    q = trace.qpos[idx, 7:] if actual else trace.ctrl[idx]
    paws = body_fk(robot, q)
    rows = np.arange(idx.size)
    front = np.array([f for f, _ in PAIR_LEGS])[pair]
    rear = np.array([r for _, r in PAIR_LEGS])[pair]
    knees = []
    for f, _ in PAIR_LEGS:
        leg = LEGS[f]
        mirror = np.array([1.0, leg_side(leg), 1.0])
        knees.append(hip_position(robot, leg)
                     + knee_fk(robot.leg(leg), q[:, 3 * f:3 * f + 3]) * mirror)
    knee = np.where((pair == 0)[:, None], knees[0], knees[1])
    hips = np.stack([hip_position(robot, LEGS[f]) for f, _ in PAIR_LEGS])
    points = np.stack([hips[pair], knee, paws[rows, front], paws[rows, rear]], axis=1)
    w = body_to_world(trace.trunk_pos[idx], trace.trunk_quat[idx], points)
    return support_polygon(w[:, 0], w[:, 1], w[:, 2], w[:, 3],
                           reach=leg_reach(robot, "lf"), ground_z=0.0)


@dataclass(frozen=True)
class CopSupport:
    """How well the measured CoP stays in the planned support polygon.

    Attributes:
        inside_fraction: share of two-leg stance frames with the CoP inside
            the planned polygon.
        margin_mm: mean signed margin of the CoP in the planned polygon [mm],
            > 0 inside.
        actual_margin_mm: the same in the polygon of the measured joint angles.
        frames: number of two-leg stance frames measured.
    """

    inside_fraction: float
    margin_mm: float
    actual_margin_mm: float
    frames: int


def two_leg_stance(trace: Trace) -> NDArray[np.int_]:
    """Per frame: 0 if only LF+RH touch, 1 if only RF+LH, -1 otherwise."""
    c = trace.contact
    out = np.full(c.shape[0], -1)
    for pair, (front, rear) in enumerate(PAIR_LEGS):
        others = [i for i in range(4) if i not in (front, rear)]
        only = c[:, front] & c[:, rear] & ~c[:, others].any(axis=1)
        out[only] = pair
    return out


def cop_support(trace: Trace, robot: RobotDescription, start: float = 0.0) -> CopSupport:
    """CoP-in-polygon measures over the two-leg stance frames from ``start`` on."""
    pair = two_leg_stance(trace)
    idx = np.flatnonzero((pair >= 0) & (trace.t >= start) & np.isfinite(trace.cop[:, 0]))
    if idx.size == 0:
        return CopSupport(float("nan"), float("nan"), float("nan"), 0)
    margins = [signed_margin(trace.cop[idx],
                             stance_polygons(trace, robot, idx, pair[idx], actual).vertices)
               for actual in (False, True)]
    return CopSupport(float(np.mean(margins[0] >= 0)), float(1e3 * np.mean(margins[0])),
                      float(1e3 * np.mean(margins[1])), int(idx.size))
