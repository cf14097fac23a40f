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
from zmpgait.robot.kinematics import body_fk, hip_position, knee_fk
from zmpgait.sim.trace import Trace
from zmpgait.zmp.polygon import SupportPolygon, signed_margin, support_polygon

PAIR_LEGS = ((LEGS.index("lf"), LEGS.index("rh")), (LEGS.index("rf"), LEGS.index("lh")))


def leg_reach(robot: RobotDescription, leg: str) -> float:
    """Longest distance from the shoulder any part of ``leg`` reaches [m]."""
    g = robot.leg(leg)
    return float(np.linalg.norm(g.knee) + np.linalg.norm(np.subtract(g.paw, g.knee))
                 + robot.contact.paw_radius)


def planned_polygons(trace: Trace, robot: RobotDescription, frames: NDArray | None = None,
                     actual: bool = False) -> tuple[SupportPolygon, SupportPolygon]:
    """World-frame support polygons of pairs LF+RH and RF+LH per frame.

    Args:
        actual: build them from the measured joint angles instead of the
            planned targets.
    """
    idx = np.arange(trace.t.size) if frames is None else np.asarray(frames)
    q = trace.qpos[idx, 7:] if actual else trace.ctrl[idx]
    paws = body_fk(robot, q)
    sub = _Sub(trace, idx)
    paws_w = sub.body_to_world(paws)
    out = []
    for front, rear in PAIR_LEGS:
        leg = LEGS[front]
        mirror = np.array([1.0, leg_side(leg), 1.0])
        knee_b = hip_position(robot, leg) + knee_fk(robot.leg(leg),
                                                    q[:, 3 * front:3 * front + 3]) * mirror
        shoulder_b = np.broadcast_to(hip_position(robot, leg), knee_b.shape)
        out.append(support_polygon(sub.body_to_world(shoulder_b), sub.body_to_world(knee_b),
                                   paws_w[:, front], paws_w[:, rear],
                                   reach=leg_reach(robot, leg), ground_z=0.0))
    return out[0], out[1]


class _Sub:
    """The pose part of a trace at selected frames (for body_to_world)."""

    def __init__(self, trace: Trace, idx: NDArray) -> None:
        self.trunk_pos = trace.trunk_pos[idx]
        self.trunk_quat = trace.trunk_quat[idx]

    body_to_world = Trace.body_to_world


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
    margins = []
    for actual in (False, True):
        polys = planned_polygons(trace, robot, idx, actual=actual)
        verts = np.where((pair[idx] == 0)[:, None, None], polys[0].vertices, polys[1].vertices)
        margins.append(signed_margin(trace.cop[idx], verts))
    return CopSupport(float(np.mean(margins[0] >= 0)), float(1e3 * np.mean(margins[0])),
                      float(1e3 * np.mean(margins[1])), int(idx.size))
