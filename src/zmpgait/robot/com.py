"""Whole-robot centre of mass in the body frame, from the description.

Mirrors the inertials of :mod:`zmpgait.robot.mjcf`: trunk and head as rigid
masses, each leg link's mass 40 mm down the link ([Wb]); the compiled model's
``subtree_com`` agrees exactly (tests/gait/test_zmp_gait.py).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zmpgait.robot.ers7 import LEGS, RobotDescription, leg_side
from zmpgait.robot.kinematics import hip_position, rot_x, rot_y

LINK_COM = 0.040  # [m] leg link CoMs 40 mm down the link [Wb]


def _down_link(vec: NDArray) -> NDArray:
    """Points ``LINK_COM`` along each row of ``vec`` (or at its end if shorter)."""
    length = np.linalg.norm(vec, axis=-1, keepdims=True)
    return vec / length * np.minimum(LINK_COM, length)


def body_com(robot: RobotDescription, q: ArrayLike) -> NDArray[np.float64]:
    """CoM of the whole robot in the body frame [m], ``(..., 3)``.

    Args:
        q: joint angles in actuator order [rad], ``(..., 12)``.
    """
    q = np.asarray(q, float).reshape(*np.shape(q)[:-1], 4, 3)
    t = robot.trunk
    geoms = [robot.leg(leg) for leg in LEGS]
    mirror = np.array([[1.0, leg_side(leg), 1.0] for leg in LEGS])
    hips = np.stack([hip_position(robot, leg) for leg in LEGS])
    knee = np.array([g.knee for g in geoms])
    lower = np.array([g.paw for g in geoms]) - knee
    s1 = np.array([g.j1_sign for g in geoms])
    s3 = np.array([g.j3_sign for g in geoms])
    m_rot = np.array([g.rotator_mass for g in geoms])
    m_thigh = np.array([g.thigh_mass for g in geoms])
    m_shank = np.array([g.shank_mass for g in geoms])
    rot1 = -s1 * q[..., 0]
    thigh_c = rot_y(rot1, rot_x(q[..., 1], np.broadcast_to(_down_link(knee), q.shape)))
    shank_local = knee + rot_y(-s3 * q[..., 2], np.broadcast_to(_down_link(lower), q.shape))
    shank_c = rot_y(rot1, rot_x(q[..., 1], shank_local))
    legs = (m_rot[:, None] * hips + m_thigh[:, None] * (hips + thigh_c * mirror)
            + m_shank[:, None] * (hips + shank_c * mirror)).sum(axis=-2)
    head = np.asarray(t.neck_pivot) + np.array([0.03, 0.0, t.neck_length])
    rigid = t.mass * np.asarray(t.com) + (t.head_mass + t.neck_mass) * head
    mass = t.mass + t.head_mass + t.neck_mass + float(np.sum(m_rot + m_thigh + m_shank))
    return (rigid + legs) / mass
