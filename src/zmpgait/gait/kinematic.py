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
from zmpgait.gait import quadwalk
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


def _command_scaled(gait: GaitParams, share: float) -> GaitParams:
    """``gait`` with its forward, side and turn steps scaled by ``share``."""
    loc = gait.locus
    return gait.replace(**{"locus.step_length": loc.step_length * share,
                           "locus.side_step": loc.side_step * share,
                           "locus.turn_step": loc.turn_step * share})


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
        self.trim = 1.0
        """Share of the gait's command the walk engine keeps (``kinematics =
        "runswift-quadwalk"``: the engine's stride trim; ``gait`` is then the
        trimmed gait); 1: the whole command."""
        if gait.kinematics == "runswift-quadwalk":
            self.trim = self._engine_trim()
            if self.trim < 1.0:
                self.gait = _command_scaled(gait, self.trim)

    def _turn_arms(self) -> NDArray[np.float64]:
        """Each leg's lever of the turn [mm], ``(4, 2)``: its neutral point from
        the centroid of the four, or where the QuadWalk engine turns
        (:func:`~zmpgait.gait.quadwalk.turn_arms`)."""
        rel = (self.neutral[:, :2] - self.neutral[:, :2].mean(axis=0)) * 1e3
        return quadwalk.turn_arms(rel) if self.gait.kinematics == "runswift-quadwalk" else rel

    def _engine_trim(self) -> float:
        """The QuadWalk engine's stride trim of this gait
        (:func:`~zmpgait.gait.quadwalk.trim`): the largest share of its command
        whose every paw target over a cycle the engine's leg model reaches."""
        full = self.gait
        t = np.arange(0.0, full.timing.period, self.robot.motion_frame)
        loc = full.locus
        turn = np.radians(loc.turn_step) * float(np.mean(np.linalg.norm(self._turn_arms(),
                                                                       axis=1)))
        size = 0.25 * math.sqrt(loc.step_length ** 2 + loc.side_step ** 2 + turn ** 2)

        def reachable(share: float) -> bool:
            self.gait = _command_scaled(full, share)
            # the engine's own locus (a planner's additions, as the ZMP sway, aside)
            feet = horizontal_to_body(KinematicTrot.feet_horizontal(self, t, np.ones_like(t)),
                                      self.pose)
            return bool(quadwalk.body_ik(self.robot, feet, self.points).in_workspace.all())

        try:
            return quadwalk.trim(reachable, size)
        finally:
            self.gait = full

    def stance_vectors(self) -> NDArray[np.float64]:
        """Each leg's body displacement per gait cycle relative to its stance
        paw, ``(4, 2)`` [mm], ``LEGS`` order (rUNSWift's SkellipticalWalk):

        ``S_i = (step_length, side_step) + turn (-y_i, x_i)``

        with ``turn`` the turn step in radians and ``(x_i, y_i)`` the leg's
        neutral point relative to the turn centre, the centroid of the four
        neutral points (the QuadWalk engine's: that point's distance from the
        centre along the shoulder rectangle's diagonal,
        :func:`~zmpgait.gait.quadwalk.turn_arms`). The stance paw moves along
        ``-S_i`` relative to the body; the swing brings it back along ``+S_i``.
        """
        loc = self.gait.locus
        rel = self._turn_arms()  # [mm]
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
        if self.gait.kinematics == "runswift-quadwalk":
            res = quadwalk.body_ik(self.robot, feet_body, self.points)
            if self.gait.ik_limits == "clip":
                self.clipped_fraction = float(1.0 - np.mean(res.reachable))
                return res.saturated
            if not np.all(res.reachable):
                idx = tuple(int(i) for i in np.argwhere(~res.reachable)[0])
                raise InfeasibleGait(
                    f"gait {self.gait.name!r}: the QuadWalk engine's joint angles for leg "
                    f"{LEGS[idx[-1]]} at sample {idx[:-1]} are "
                    + ("outside the joint limits" if res.in_workspace[idx]
                       else "not found (outside its leg model's reach)"))
            return res.q
        if self.gait.ik_limits == "clip":
            res = body_ik(self.robot, feet_body, self.points)
            self.clipped_fraction = float(1.0 - np.mean(res.reachable))
            return res.saturated
        try:
            return solve_body_ik(self.robot, feet_body, self.points)
        except UnreachableError as exc:
            raise InfeasibleGait(f"gait {self.gait.name!r}: {exc}") from None
