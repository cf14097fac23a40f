"""Whole-robot centre of mass in the body frame, from the description.

Mirrors the inertials of :mod:`zmpgait.robot.mjcf`: trunk and head as rigid
masses, each leg link's mass 40 mm down the link ([Wb]); the compiled model's
``subtree_com`` agrees exactly (tests/test_zmp.py).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zmpgait.robot.ers7 import LEGS, RobotDescription, leg_side
from zmpgait.robot.kinematics import hip_position, rot_x, rot_y

LINK_COM = 0.040  # [m] leg link CoMs 40 mm down the link [Wb]


def _down_link(vec: NDArray) -> NDArray:
    return vec / np.linalg.norm(vec) * min(LINK_COM, float(np.linalg.norm(vec)))


def body_com(robot: RobotDescription, q: ArrayLike) -> NDArray[np.float64]:
    """CoM of the whole robot in the body frame [m], ``(..., 3)``.

    Args:
        q: joint angles in actuator order [rad], ``(..., 12)``.
    """
    q = np.asarray(q, float)
    t = robot.trunk
    head = np.asarray(t.neck_pivot) + np.array([0.03, 0.0, t.neck_length])
    total = t.mass * np.asarray(t.com) + (t.head_mass + t.neck_mass) * head
    total = np.broadcast_to(total, q.shape[:-1] + (3,)).copy()
    mass = t.mass + t.head_mass + t.neck_mass
    for i, leg in enumerate(LEGS):
        g = robot.leg(leg)
        qi = q[..., 3 * i:3 * i + 3]
        mirror = np.array([1.0, leg_side(leg), 1.0])
        hip = hip_position(robot, leg)
        knee = np.asarray(g.knee, float)
        lower = np.asarray(g.paw, float) - knee
        rot1 = -g.j1_sign * qi[..., 0]
        thigh_c = rot_y(rot1, rot_x(qi[..., 1], np.broadcast_to(_down_link(knee), qi.shape)))
        shank_local = knee + rot_y(-g.j3_sign * qi[..., 2],
                                   np.broadcast_to(_down_link(lower), qi.shape))
        shank_c = rot_y(rot1, rot_x(qi[..., 1], shank_local))
        total += g.rotator_mass * hip
        total += g.thigh_mass * (hip + thigh_c * mirror)
        total += g.shank_mass * (hip + shank_c * mirror)
        mass += g.rotator_mass + g.thigh_mass + g.shank_mass
    return total / mass
