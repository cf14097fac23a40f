"""Forward and inverse kinematics of the ERS-7 leg, vectorised.

A leg is J1 (rotator, lateral axis), J2 (abductor, fore-aft axis, intersecting
J1), J3 (knee, lateral axis in the thigh frame). In the left-leg form used here
(right legs are mirrored in y), with ``R_y(a)`` the right-handed rotation about
+y and ``R_x(a)`` about +x::

    paw = hip + R_y(-s1 q1) R_x(q2) (k + R_y(-s3 q3) d)

where ``k`` is the knee point and ``d`` a *contact point* of the lower leg
relative to the knee at zero pose (:class:`~zmpgait.robot.ers7.LegGeometry`),
``s1``/``s3`` the J1/J3 signs (+1 fore, -1 hind). The knee offset (9 mm) and
the 4.7 mm outward offset are exact parts of ``k``.
:attr:`~zmpgait.robot.ers7.LegGeometry.contact_points` names the points:
``paw`` (the pad's tip, what walk engines stand on), ``forearm`` on the fore
legs (the underside of the forearm casing that low AIBO walks stand on),
``toes`` on the hind legs. Every function takes the point per leg, default
``paw``.

IK is closed-form: the knee from the hip-paw distance (normal bend), the
abductor from the lateral coordinate (leg below the hip), the rotator from the
remaining sagittal angle. A target that no joint angle reaches, or only outside
the software limits, is reported in ``reachable`` and never silently clipped;
``saturated`` holds what a walk engine that clips would send instead.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zmpgait.errors import ParameterError, ZmpgaitError
from zmpgait.robot.ers7 import LEGS, LegGeometry, RobotDescription, leg_side


@dataclass(frozen=True)
class BodyPose:
    """Nominal body pose of a posture.

    Attributes:
        height: body-origin height above ground [m].
        pitch: head-down pitch [rad] (rotation about +y).
    """

    height: float
    pitch: float


_LIMIT_TOL = 1e-9  # [rad] floating-point slack on the joint limits


class UnreachableError(ZmpgaitError, ValueError):
    """A foot target outside the leg's workspace or joint limits."""


@dataclass(frozen=True)
class IKResult:
    """Joint angles and reachability of a batch of foot targets.

    Attributes:
        q: joint angles (J1, J2, J3) [rad], shape ``(..., 3)``; NaN where no
            solution exists.
        reachable: True where a solution exists inside the joint limits.
        in_workspace: True where a solution exists ignoring joint limits.
        saturated: what a walk engine that clips sends instead (rUNSWift's
            ``clipBadJointLimit``): the angles of the nearest reachable
            distance, each clipped into its joint limits; never NaN.
    """

    q: NDArray[np.float64]
    reachable: NDArray[np.bool_]
    in_workspace: NDArray[np.bool_]
    saturated: NDArray[np.float64]


def rot_y(a: NDArray, v: NDArray) -> NDArray:
    c, s = np.cos(a), np.sin(a)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([c * x + s * z, y, -s * x + c * z], axis=-1)


def rot_x(a: NDArray, v: NDArray) -> NDArray:
    c, s = np.cos(a), np.sin(a)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([x, c * y - s * z, s * y + c * z], axis=-1)


def _wrap(a: NDArray) -> NDArray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _mirror(v: NDArray, side: float) -> NDArray:
    return v * np.array([1.0, side, 1.0])


def hip_position(robot: RobotDescription, leg: str) -> NDArray[np.float64]:
    """J1/J2 intersection of ``leg`` in the body frame [m]."""
    return _mirror(np.asarray(robot.leg(leg).hip, float), leg_side(leg))


def leg_reach(robot: RobotDescription, leg: str) -> float:
    """Longest distance from the shoulder any part of ``leg``'s paw ball reaches [m]."""
    g = robot.leg(leg)
    return float(np.linalg.norm(g.knee) + np.linalg.norm(np.subtract(g.paw, g.knee))
                 + robot.contact.paw_radius)


def _shank_vector(geom: LegGeometry, point: str) -> NDArray[np.float64]:
    """Contact point ``point`` relative to the knee, zero pose, left-leg form [m]."""
    return np.asarray(geom.contact_point(point)[0], float)


def leg_fk(geom: LegGeometry, q: ArrayLike, point: str = "paw") -> NDArray[np.float64]:
    """Contact point (default: the paw pad) relative to the hip, left-leg form [m].

    Args:
        geom: leg geometry.
        q: joint angles (J1, J2, J3) [rad], shape ``(..., 3)``.
        point: the contact point's name.

    Returns:
        Positions, shape ``(..., 3)``.
    """
    q = np.asarray(q, float)
    k = np.asarray(geom.knee, float)
    d = _shank_vector(geom, point)
    d = np.broadcast_to(d, q.shape)
    lower = rot_y(-geom.j3_sign * q[..., 2], d)
    return rot_y(-geom.j1_sign * q[..., 0], rot_x(q[..., 1], k + lower))


def knee_fk(geom: LegGeometry, q: ArrayLike) -> NDArray[np.float64]:
    """Knee (J3) position relative to the hip, left-leg form [m]."""
    q = np.asarray(q, float)
    k = np.broadcast_to(np.asarray(geom.knee, float), q.shape)
    return rot_y(-geom.j1_sign * q[..., 0], rot_x(q[..., 1], k))


def _leg_arrays(geoms: list[LegGeometry], points: list[str] | None = None
                ) -> tuple[NDArray, ...]:
    """Knee, knee->contact point, J1/J3 signs and limits of legs, stacked on axis 0."""
    points = points or ["paw"] * len(geoms)
    k = np.array([g.knee for g in geoms], float)
    d = np.stack([_shank_vector(g, pt) for g, pt in zip(geoms, points, strict=True)])
    s1 = np.array([g.j1_sign for g in geoms])
    s3 = np.array([g.j3_sign for g in geoms])
    lim = np.array([g.limits.as_tuple() for g in geoms], float)
    return k, d, s1, s3, lim[..., 0] - _LIMIT_TOL, lim[..., 1] + _LIMIT_TOL


@dataclass(frozen=True)
class _BodyLegs:
    """The four legs' constant arrays (``LEGS`` order) for one robot and one
    choice of contact points, computed once (:func:`_body_legs`)."""

    arrays: tuple[NDArray, ...]  # _leg_arrays: k, d, s1, s3, lo, hi
    mirror: NDArray  # (4, 3): (1, side, 1) per leg
    hips: NDArray  # (4, 3): J1/J2 points in the body frame [m]


_BODY_LEGS: dict[tuple[int, tuple[str, ...]], tuple[weakref.ref, _BodyLegs]] = {}


def _body_legs(robot: RobotDescription, points: list[str] | None) -> _BodyLegs:
    """:class:`_BodyLegs` of ``robot`` (frozen, so cached by identity) and ``points``."""
    key = (id(robot), tuple(points) if points else ("paw",) * len(LEGS))
    hit = _BODY_LEGS.get(key)
    if hit is not None and hit[0]() is robot:
        return hit[1]
    arrays = _leg_arrays([robot.leg(leg) for leg in LEGS], list(key[1]))
    legs = _BodyLegs(arrays=arrays,
                     mirror=np.array([[1.0, leg_side(leg), 1.0] for leg in LEGS]),
                     hips=np.stack([hip_position(robot, leg) for leg in LEGS]))
    for a in (*legs.arrays, legs.mirror, legs.hips):
        a.setflags(write=False)
    _BODY_LEGS[key] = (weakref.ref(robot, lambda _ref, key=key: _BODY_LEGS.pop(key, None)),
                       legs)
    return legs


def _ik(t: NDArray, k: NDArray, d: NDArray, s1: NDArray, s3: NDArray, lo: NDArray,
        hi: NDArray) -> IKResult:
    """Closed-form IK, broadcasting the leg arrays against ``t`` (``(..., 3)``)."""
    kx, ky, kz = k[..., 0], k[..., 1], k[..., 2]
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    tx, ty, tz = t[..., 0], t[..., 1], t[..., 2]

    # Knee: |t|^2 = |k|^2 + |d|^2 + 2 k . R_y(phi3) d = ... + A cos + B sin.
    a_k = kx * dx + kz * dz
    b_k = kx * dz - kz * dx
    kk = np.einsum("...i,...i->...", k, k)
    dd = np.einsum("...i,...i->...", d, d)
    c_k = 0.5 * (np.einsum("...i,...i->...", t, t) - kk - dd) - ky * dy
    ratio_k = c_k / np.hypot(a_k, b_k)
    ok = np.abs(ratio_k) <= 1.0
    bend = np.arccos(np.clip(ratio_k, -1.0, 1.0))
    phi3 = np.arctan2(b_k, a_k) - s3 * bend  # normal-bend branch
    q3 = _wrap(-s3 * phi3)

    # v = k + R_y(phi3) d, by components (as rot_y computes them); v_y = k_y + d_y.
    c3, sn3 = np.cos(phi3), np.sin(phi3)
    vx = kx + (c3 * dx + sn3 * dz)
    vy = np.broadcast_to(ky + dy, phi3.shape)
    vz = kz + (-sn3 * dx + c3 * dz)
    # Abductor: (R_x(q2) v)_y = vy cos q2 - vz sin q2 = t_y, leg below the hip.
    ratio_a = ty / np.hypot(vy, vz)
    ok &= np.abs(ratio_a) <= 1.0
    # vy cos - vz sin = r cos(q2 + psi), psi = atan2(vz, vy); of the two
    # branches pick the one whose rotated shank points down (smaller w_z).
    psi = np.arctan2(vz, vy)
    spread = np.arccos(np.clip(ratio_a, -1.0, 1.0))
    q2a, q2b = spread - psi, -spread - psi
    wza = vy * np.sin(q2a) + vz * np.cos(q2a)
    wzb = vy * np.sin(q2b) + vz * np.cos(q2b)
    q2 = _wrap(np.where(wza <= wzb, q2a, q2b))

    # Rotator: R_y(phi1) turns (w_x, w_z) onto (t_x, t_z), w = R_x(q2) v
    # (w_x = v_x; w_z as rot_x computes it).
    wz = np.sin(q2) * vy + np.cos(q2) * vz
    phi1 = np.arctan2(wz, vx) - np.arctan2(tz, tx)
    q1 = _wrap(-s1 * phi1)

    q = np.stack([q1, q2, q3], axis=-1)
    lo1, lo2, lo3 = lo[..., 0], lo[..., 1], lo[..., 2]
    hi1, hi2, hi3 = hi[..., 0], hi[..., 1], hi[..., 2]
    within = ((q1 >= lo1) & (q1 <= hi1) & (q2 >= lo2) & (q2 <= hi2)
              & (q3 >= lo3) & (q3 <= hi3))
    saturated = np.clip(q, lo + _LIMIT_TOL, hi - _LIMIT_TOL)
    if not ok.all():
        q = np.where(ok[..., None], q, np.nan)
    return IKResult(q=q, reachable=ok & within, in_workspace=ok, saturated=saturated)


def leg_ik(geom: LegGeometry, target: ArrayLike, point: str = "paw") -> IKResult:
    """Closed-form IK of one leg, left-leg form.

    Args:
        geom: leg geometry.
        target: the contact point relative to the hip [m], shape ``(..., 3)``.
        point: which contact point (default the paw pad).

    Returns:
        :class:`IKResult`; ``q`` is NaN where ``in_workspace`` is False.
    """
    k, d, s1, s3, lo, hi = _leg_arrays([geom], [point])
    return _ik(np.asarray(target, float), k[0], d[0], s1[0], s3[0], lo[0], hi[0])


def body_fk(robot: RobotDescription, q: ArrayLike,
            points: list[str] | None = None) -> NDArray[np.float64]:
    """Contact points (default the paw pads) of all four legs, body frame [m].

    Args:
        q: joint angles in actuator order (``LEGS`` x ``JOINTS``) [rad],
            shape ``(..., 12)``.
        points: the contact point of each leg, ``LEGS`` order (default: paws).

    Returns:
        Shape ``(..., 4, 3)``, legs in :data:`~zmpgait.robot.ers7.LEGS` order.
    """
    return shank_points(robot, q, _body_legs(robot, points).arrays[1])


def shank_points(robot: RobotDescription, q: ArrayLike, points: ArrayLike
                 ) -> NDArray[np.float64]:
    """Points fixed in each leg's lower leg, body frame [m], ``(..., 4, 3)``.

    Args:
        q: joint angles in actuator order [rad], ``(..., 12)``.
        points: per leg (``LEGS`` order) a point relative to the knee in the
            zero-pose lower-leg frame, left-leg form [m], ``(4, 3)``.
    """
    q = np.asarray(q, float).reshape(*np.shape(q)[:-1], 4, 3)
    legs = _body_legs(robot, None)
    k, _, s1, s3, _, _ = legs.arrays
    mirror, hips = legs.mirror, legs.hips
    lower = rot_y(-s3 * q[..., 2], np.broadcast_to(np.asarray(points, float), q.shape))
    paw = rot_y(-s1 * q[..., 0], rot_x(q[..., 1], k + lower))
    return hips + paw * mirror


def legs_fk(robot: RobotDescription, q: NDArray, legs: NDArray,
                      points: list[str] | None = None) -> NDArray[np.float64]:
    """:func:`body_fk` of some legs only, ``(..., len(legs), 3)`` [m].

    Args:
        q: those legs' joint angles [rad], ``(..., len(legs), 3)``.
        legs: their indices in ``LEGS``.
        points: the contact point of every leg, ``LEGS`` order (default: paws).
    """
    legs = np.asarray(legs)
    body = _body_legs(robot, points)
    k, d, s1, s3, _, _ = (a[legs] for a in body.arrays)
    lower = rot_y(-s3 * q[..., 2], np.broadcast_to(d, q.shape))
    paw = rot_y(-s1 * q[..., 0], rot_x(q[..., 1], k + lower))
    return body.hips[legs] + paw * body.mirror[legs]


def body_ik(robot: RobotDescription, feet: ArrayLike,
            points: list[str] | None = None) -> IKResult:
    """IK of all four legs from their contact points in the body frame.

    Args:
        feet: shape ``(..., 4, 3)`` [m], legs in ``LEGS`` order.
        points: the contact point of each leg (default: the paw pads).

    Returns:
        :class:`IKResult` with ``q`` of shape ``(..., 12)`` and masks of shape
        ``(..., 4)``.
    """
    feet = np.asarray(feet, float)
    legs = _body_legs(robot, points)
    res = _ik((feet - legs.hips) * legs.mirror, *legs.arrays)
    return IKResult(q=res.q.reshape(*feet.shape[:-2], 12), reachable=res.reachable,
                    in_workspace=res.in_workspace,
                    saturated=res.saturated.reshape(*feet.shape[:-2], 12))


def solve_body_ik(robot: RobotDescription, feet: ArrayLike,
                  points: list[str] | None = None) -> NDArray[np.float64]:
    """Like :func:`body_ik` but raises :class:`UnreachableError` on any miss.

    The message names the first unreachable leg, the sample index and the
    target, and says whether it is outside the workspace or the joint limits.
    """
    res = body_ik(robot, feet, points)
    if not np.all(res.reachable):
        idx = np.argwhere(~res.reachable)[0]
        *sample, leg_i = (int(i) for i in idx)
        target = np.asarray(feet)[(*tuple(sample), leg_i)]
        where = "outside the leg's workspace" if not res.in_workspace[tuple(idx)] else (
            "reachable only outside the joint limits"
        )
        raise UnreachableError(
            f"foot target of leg {LEGS[leg_i]} at sample {tuple(sample)} "
            f"= {np.round(target * 1000, 1).tolist()} mm (body frame) is {where}"
        )
    return res.q


def _rot_y_mat(a: NDArray) -> NDArray:
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1),
                     np.stack([-s, z, c], -1)], -2)


def _rot_x_mat(a: NDArray) -> NDArray:
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1),
                     np.stack([z, s, c], -1)], -2)


def casing_bottom(robot: RobotDescription, leg: str, q: ArrayLike,
                  body_rot: ArrayLike | None = None) -> NDArray[np.float64]:
    """Lowest point of ``leg``'s first casing shape (the forearm, an ellipsoid).

    For an ellipsoid of semi-axes ``A`` whose frame has the rotation ``R``
    (world from shape), the point of its surface lowest along ``-z`` is
    ``c - R A² Rᵀ ẑ / sqrt(ẑᵀ R A² Rᵀ ẑ)``.

    Args:
        leg: leg name (its first casing shape must be an ellipsoid).
        q: that leg's joint angles (J1, J2, J3) [rad], ``(..., 3)``.
        body_rot: rotation from the body frame to the frame whose ``-z`` is
            "down" (e.g. the trunk orientation), ``(3, 3)`` or ``(..., 3, 3)``;
            default: the body frame itself.

    Returns:
        The point relative to the body origin, in the rotated frame, ``(..., 3)`` [m].
    """
    g = robot.leg(leg)
    shape = g.casing[0]
    if shape.kind != "ellipsoid":
        raise ParameterError(f"leg {leg}: the casing {shape.name!r} is a {shape.kind}, "
                         "not an ellipsoid")
    q = np.asarray(q, float)
    mirror = np.array([1.0, leg_side(leg), 1.0])
    m = np.diag(mirror)
    upper = _rot_y_mat(-g.j1_sign * q[..., 0]) @ _rot_x_mat(q[..., 1])  # R1 R2
    knee_rot = _rot_y_mat(-g.j3_sign * q[..., 2])  # R3
    r = m @ (upper @ knee_rot) @ m  # the shape's rotation; right legs mirrored
    # centre of the ellipsoid: hip + R1 R2 (knee + R3 pos), mirrored
    inner = np.asarray(g.knee) + np.einsum("...ij,j->...i", knee_rot, np.asarray(shape.pos))
    centre = hip_position(robot, leg) + mirror * np.einsum("...ij,...j->...i", upper, inner)
    if body_rot is not None:
        br = np.asarray(body_rot, float)
        r = br @ r
        centre = np.einsum("...ij,...j->...i", br, centre)
    a2 = np.diag(np.asarray(shape.size, float) ** 2)
    col = (r @ a2 @ np.swapaxes(r, -1, -2))[..., :, 2]  # R A² Rᵀ ẑ
    return centre - col / np.sqrt(col[..., 2:3])
