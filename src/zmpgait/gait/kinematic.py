"""The kinematic trot: stance paws straight back (or along each leg's own
direction of a sideways or turning walk), swing paws on the locus.

This is the baseline gait (docs/method.md section 5 item 4). Paw targets are built
in the *horizontal frame* (origin at the body origin, x the body's heading in
the ground plane, z up), where the ground is the plane ``z = -h0``, and turned
into the body frame through the posture's pitch, then into joint angles by IK.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zmpgait.errors import ZmpgaitError
from zmpgait.gait.locus import leg_phase, stance_swing
from zmpgait.gait.params import GaitParams
from zmpgait.robot.ers7 import LEGS, RobotDescription, leg_side
from zmpgait.robot.kinematics import (
    BodyPose,
    UnreachableError,
    body_ik,
    hip_position,
    rot_y,
    solve_body_ik,
)


class InfeasibleGait(ZmpgaitError, ValueError):
    """A gait whose paw targets the legs cannot reach."""


def body_pose(gait: GaitParams, robot: RobotDescription) -> BodyPose:
    """Body height and pitch implied by the front and rear heights."""
    p = gait.posture
    span = robot.fore.hip[0] - robot.hind.hip[0]  # J1 fore-hind distance [m]
    s = (p.rear_height - p.front_height) * 1e-3 / span
    return BodyPose(height=0.5 * (p.front_height + p.rear_height) * 1e-3, pitch=math.asin(s))


def contact_points(gait: GaitParams) -> list[str]:
    """The contact point each leg stands on, ``LEGS`` order."""
    p = gait.posture
    return [p.fore_contact if leg[1] == "f" else p.hind_contact for leg in LEGS]


def neutral_feet(gait: GaitParams, robot: RobotDescription) -> NDArray[np.float64]:
    """Neutral contact points (paw pad, forearm or toes, each on the ground) in
    the horizontal frame, ``(4, 3)`` [m]."""
    pose = body_pose(gait, robot)
    p = gait.posture
    out = np.empty((4, 3))
    for i, (leg, point) in enumerate(zip(LEGS, contact_points(gait), strict=True)):
        hip_h = rot_y(np.array(pose.pitch), hip_position(robot, leg))
        fore = leg[1] == "f"
        dx = (p.fore_x if fore else p.hind_x) * 1e-3
        dy = (p.fore_y if fore else p.hind_y) * 1e-3
        out[i] = (hip_h[0] + dx,
                  leg_side(leg) * (robot.leg(leg).hip[1] + dy) - p.side_offset * 1e-3,
                  -pose.height + robot.leg(leg).contact_point(point)[1])
    return out


def horizontal_to_body(points: ArrayLike, pose: BodyPose) -> NDArray[np.float64]:
    """Points from the horizontal frame into the body frame."""
    return rot_y(np.array(-pose.pitch), np.asarray(points, float))


class KinematicTrot:
    """Kinematic trot planner.

    Args:
        gait: gait parameters.
        robot: robot description.
    """

    name = "kinematic"

    def __init__(self, gait: GaitParams, robot: RobotDescription) -> None:
        self.gait = gait
        self.robot = robot
        self.pose = body_pose(gait, robot)
        self.points = contact_points(gait)
        self.neutral = neutral_feet(gait, robot)
        self.clipped_fraction = 0.0
        """Share of leg targets of the last plan clipped into the joint limits."""

    def stance_vectors(self) -> NDArray[np.float64]:
        """Each leg's body displacement per gait cycle relative to its stance
        paw, ``(4, 2)`` [mm], ``LEGS`` order (rUNSWift's SkellipticalWalk):

        ``S_i = (step_length, side_step) + turn (-y_i, x_i)``

        with ``turn`` the turn step in radians and ``(x_i, y_i)`` the leg's
        neutral point relative to the turn centre, the centroid of the four
        neutral points. The stance paw moves along ``-S_i`` relative to the
        body; the swing brings it back along ``+S_i``.
        """
        loc = self.gait.locus
        rel = (self.neutral[:, :2] - self.neutral[:, :2].mean(axis=0)) * 1e3  # [mm]
        turn = np.radians(loc.turn_step)
        return np.column_stack([loc.step_length - turn * rel[:, 1],
                                loc.side_step + turn * rel[:, 0]])

    def feet_horizontal(self, t: ArrayLike, amplitude: ArrayLike) -> NDArray[np.float64]:
        """The legs' contact points in the horizontal frame, ``(N, 4, 3)`` [m].

        Each leg's fore-aft locus (:func:`~zmpgait.gait.locus.stance_swing`)
        is laid along the unit vector of its :meth:`stance_vectors`, with the
        stroke of its length; a straight walk's is ``(1, 0)`` with the step
        length, exactly.

        Args:
            t: times [s], shape ``(N,)``.
            amplitude: gait amplitude in [0, 1] per time (0 = standing).
        """
        t = np.asarray(t, float)
        amp = np.broadcast_to(np.asarray(amplitude, float), t.shape)
        phase = leg_phase(t, self.gait.timing)
        s = self.stance_vectors()
        step = np.hypot(s[:, 0], s[:, 1])
        safe = np.where(step > 0, step, 1.0)
        ux = np.where(step > 0, s[:, 0] / safe, 1.0)
        uy = np.where(step > 0, s[:, 1] / safe, 0.0)
        dx, dz, _ = stance_swing(phase, self.gait.timing, self.gait.locus, amp, step)
        feet = np.broadcast_to(self.neutral, (t.size, 4, 3)).copy()
        feet[..., 0] += dx * ux
        feet[..., 1] += dx * uy
        feet[..., 2] += dz
        return feet

    def joint_targets(self, t: ArrayLike, amplitude: ArrayLike) -> NDArray[np.float64]:
        """Twelve joint targets per time, ``(N, 12)`` [rad], actuator order.

        Raises:
            InfeasibleGait: if any paw target is unreachable.
        """
        return self._ik(horizontal_to_body(self.feet_horizontal(t, amplitude), self.pose))

    def standing_targets(self) -> NDArray[np.float64]:
        """Joint targets of the standing pose (all paws at neutral), ``(12,)``."""
        return self._ik(horizontal_to_body(self.neutral[None], self.pose))[0]

    def _ik(self, feet_body: NDArray) -> NDArray[np.float64]:
        if self.gait.ik_limits == "clip":
            res = body_ik(self.robot, feet_body, self.points)
            self.clipped_fraction = float(1.0 - np.mean(res.reachable))
            return res.saturated
        try:
            return solve_body_ik(self.robot, feet_body, self.points)
        except UnreachableError as exc:
            raise InfeasibleGait(f"gait {self.gait.name!r}: {exc}") from None
