"""Measured ZMP: the centre of pressure of a trial against its support polygon.

The planned support polygon of a frame is built from the *planned* joint
targets of that frame placed at the body's *measured* pose, in two models:

- ``contact`` (the support the robot has): F0' where the forearm casing
  touches, its lowest point when that lies within :data:`FOREARM_DOWN` of
  the ground and outside the paw pad's region (:data:`PAD_REGION`); the paw
  line F0 F3 when the forearm is up (:func:`~zmpgait.zmp.polygon.contact_polygon`);
- ``eq3`` (the paper's): F0' on the thigh line extended (eqs 1-7).

The *actual* polygon is the contact model built from the measured joint
angles and the measured forearm contact (its centre of pressure); the
difference between planned and actual margins is the servos' tracking error.
The measured ZMP is the centre of pressure of the simulated contact forces
(:attr:`Trace.cop`). Two-leg stance frames are those in which exactly one
diagonal pair touches.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from zmpgait.errors import ParameterError
from zmpgait.robot.ers7 import FOREARM_DOWN, LEGS, PAD_REGION, RobotDescription, leg_side
from zmpgait.robot.kinematics import (
    body_fk,
    casing_bottom,
    hip_position,
    knee_fk,
    leg_reach,
    legs_fk,
)
from zmpgait.sim.trace import Trace, body_to_world, quat_to_mat
from zmpgait.zmp.polygon import SupportPolygon, contact_polygon, signed_margin, support_polygon

FORE = (LEGS.index("lf"), LEGS.index("rf"))
"""Leg indices of the fore legs."""


def pad_positions(trace: Trace, robot: RobotDescription, frames: NDArray | None = None
                  ) -> NDArray:
    """World positions of the four paw pads' tips at the measured angles, ``(n, 4, 3)``."""
    idx = slice(None) if frames is None else np.asarray(frames)
    return body_to_world(trace.trunk_pos[idx], trace.trunk_quat[idx],
                         body_fk(robot, trace.qpos[idx, 7:]))


def _fore_pad_positions(trace: Trace, robot: RobotDescription) -> NDArray:
    """``pad_positions(trace, robot)[:, FORE]``, computing the fore legs only."""
    fore = np.array(FORE)
    q = trace.qpos[:, 7:].reshape(-1, 4, 3)[:, fore]
    pads = legs_fk(robot, q, fore)
    return body_to_world(trace.trunk_pos, trace.trunk_quat, pads)


def forearm_rest(trace: Trace, robot: RobotDescription) -> tuple[NDArray, NDArray]:
    """Per frame and fore leg (LF, RF): does the forearm proper touch the ground,
    and what share of that leg's normal load does it carry.

    A casing contact counts as the forearm's when its centre of pressure lies
    at least :data:`PAD_REGION` from the paw pad's tip.

    Returns:
        (resting ``(n, 2)`` bool, load share ``(n, 2)`` in [0, 1]).
    """
    if trace.shank_contact is None:
        n = trace.t.size
        return np.zeros((n, 2), bool), np.zeros((n, 2))
    pads = _fore_pad_positions(trace, robot)
    touch = trace.shank_contact[:, FORE]
    dist = np.linalg.norm(trace.shank_pos[:, FORE] - pads, axis=-1)
    rest = touch & (dist >= PAD_REGION)
    leg_fz = np.clip(trace.contact_force[:, FORE, 2], 0.0, None)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(rest & (leg_fz > 1e-6),
                         np.clip(trace.shank_force[:, FORE], 0.0, None) / leg_fz, 0.0)
    return rest, np.clip(share, 0.0, 1.0)

PAIR_LEGS = ((LEGS.index("lf"), LEGS.index("rh")), (LEGS.index("rf"), LEGS.index("lh")))
"""Leg indices (front, rear) of the diagonal pairs LF+RH and RF+LH."""


def stance_polygons(trace: Trace, robot: RobotDescription, frames: NDArray, pair: NDArray,
                    actual: bool = False, model: str = "contact") -> SupportPolygon:
    """World-frame support polygon of the stance pair of each selected frame.

    Args:
        frames: frame indices.
        pair: the stance pair per frame: 0 = LF+RH, 1 = RF+LH.
        actual: build them from the measured joint angles (and, in the
            ``contact`` model, the measured forearm contact) instead of the
            planned targets.
        model: ``contact`` or ``eq3`` (see module doc).
    """
    idx = np.asarray(frames)
    pair = np.asarray(pair)
    q = trace.qpos[idx, 7:] if actual else trace.ctrl[idx]
    paws = body_fk(robot, q)
    rows = np.arange(idx.size)
    front = np.array([f for f, _ in PAIR_LEGS])[pair]
    rear = np.array([r for _, r in PAIR_LEGS])[pair]
    world_paws = body_to_world(trace.trunk_pos[idx], trace.trunk_quat[idx], paws)
    f0, f3 = world_paws[rows, front], world_paws[rows, rear]
    if model == "contact":
        if actual:
            rest, _ = forearm_rest(trace, robot)
            down = rest[idx, pair]
            point = (trace.shank_pos[idx, np.array(FORE)[pair]] if trace.shank_pos is not None
                     else np.zeros((idx.size, 3)))
        else:
            rot = quat_to_mat(trace.trunk_quat[idx])
            bottoms = np.stack([casing_bottom(robot, LEGS[f], q[:, 3 * f:3 * f + 3], rot)
                                for f, _ in PAIR_LEGS], axis=1) + trace.trunk_pos[idx, None]
            point = bottoms[rows, pair]
            down = (point[:, 2] <= FOREARM_DOWN) & (
                np.linalg.norm(point - f0, axis=-1) >= PAD_REGION)
        return contact_polygon(f0, point, down, f3)
    if model != "eq3":
        raise ParameterError(f"unknown support model {model!r}; known: contact, eq3")
    knees = []
    for f, _ in PAIR_LEGS:
        leg = LEGS[f]
        mirror = np.array([1.0, leg_side(leg), 1.0])
        knees.append(hip_position(robot, leg)
                     + knee_fk(robot.leg(leg), q[:, 3 * f:3 * f + 3]) * mirror)
    knee = np.where((pair == 0)[:, None], knees[0], knees[1])
    hips = np.stack([hip_position(robot, LEGS[f]) for f, _ in PAIR_LEGS])
    points = np.stack([hips[pair], knee], axis=1)
    w = body_to_world(trace.trunk_pos[idx], trace.trunk_quat[idx], points)
    return support_polygon(w[:, 0], w[:, 1], f0, f3, reach=leg_reach(robot, "lf"),
                           ground_z=0.0)


@dataclass(frozen=True)
class CopSupport:
    """How well the measured CoP stays in the planned support polygon.

    Attributes:
        inside_fraction: share of two-leg stance frames with the CoP inside
            the planned contact polygon.
        margin_mm: mean signed margin of the CoP in it [mm], > 0 inside.
        actual_margin_mm: the same in the actual contact polygon.
        inside_fraction_eq3: share inside the paper's eq-3 triangle.
        margin_eq3_mm: mean signed margin in the eq-3 triangle [mm].
        forearm_down_fraction: share of those frames whose planned polygon
            has a forearm vertex (a triangle, not the paw line).
        frames: number of two-leg stance frames measured.
    """

    inside_fraction: float
    margin_mm: float
    actual_margin_mm: float
    inside_fraction_eq3: float
    margin_eq3_mm: float
    forearm_down_fraction: float
    frames: int

    @classmethod
    def empty(cls) -> CopSupport:
        nan = float("nan")
        return cls(nan, nan, nan, nan, nan, nan, 0)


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
        return CopSupport.empty()
    cop = trace.cop[idx]
    planned = stance_polygons(trace, robot, idx, pair[idx])
    actual = stance_polygons(trace, robot, idx, pair[idx], actual=True)
    eq3 = stance_polygons(trace, robot, idx, pair[idx], model="eq3")
    m_plan, m_act, m_eq3 = (signed_margin(cop, p.vertices) for p in (planned, actual, eq3))
    return CopSupport(float(np.mean(m_plan >= 0)), float(1e3 * np.mean(m_plan)),
                      float(1e3 * np.mean(m_act)), float(np.mean(m_eq3 >= 0)),
                      float(1e3 * np.mean(m_eq3)), float(np.mean(~planned.degenerate)),
                      int(idx.size))
