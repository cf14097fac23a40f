"""The ZMP-planned trot (docs/method.md section 2 and section 5 items 3-4).

Per gait cycle, each diagonal pair owns the half-cycle *window* of times
closer to its own mid-stance than to the other pair's. In the *cycle frame*
(ground-fixed; the nominal CoG moves along +x at the commanded speed v):

1. the pair's support polygon is built from its legs at mid-stance of the
   kinematic posture; the other pair's is its mirror image in y. F0' is where
   the forearm really rests (the lowest point of its casing, when that is on
   the ground outside the paw pad) and the polygon the paw line F0 F3 when
   the forearm is up (:func:`~zmpgait.zmp.polygon.contact_polygon`); the
   paper's eq-3 triangle (F0' on the thigh line) is kept beside it
   (``polygons_eq3``) for comparison;
2. the ZMP genes place m+1 samples inside the polygon over the x-range the
   ZMP travels in the window, and a degree-n polynomial y = f(x) is fitted
   (eqs 8-11); the other pair uses the mirrored samples;
3. the ZMP's time law: its x advances with the nominal CoG, x_zmp = v t, and
   y_zmp = f(x_zmp); it is held constant over each planning interval (~8 ms);
4. the CoG follows the LIPM (eqs 12-19) from the one start state that makes
   the motion periodic (after a cycle: advanced by the step, same y);
5. the body is taken as still and the feet as moving: every paw target is the
   kinematic one minus the CoG's deviation from its nominal path (its *sway*),
   so stance paws follow the planned CoG and swing paws keep their locus in
   the world, continuous where stance hands over to swing;
6. the plan is commanded through the body's sway response: the body on its
   stance legs' servos answers a commanded lateral sway late and amplified
   (a damped mode near the stride frequency, :class:`~zmpgait.robot.ers7.SwayMode`),
   so the lateral sway's fundamental is commanded multiplied by the mode's
   inverse at the stride frequency, ``K = 1 / H(2π / period)``, and the
   harmonics as planned (``sway_compensation = False``, or a robot without a
   sway mode, commands the plan as it is);
7. while the gait ramps in from the standing posture (amplitude ``a`` from 0
   to 1), the sway is weighted by the smoothstep ``3a² - 2a³``
   (:func:`sway_envelope`), whose slope is 0 at both ends: the planned CoG
   leaves rest with zero lateral velocity and joins the periodic plan without
   a jump in velocity. (Weighting by ``a`` itself, ``sway_ramp = "linear"``,
   starts the sway with a jump of ``sway(0) / ramp`` in lateral velocity.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zmpgait.errors import ParameterError
from zmpgait.gait.kinematic import InfeasibleGait, KinematicTrot
from zmpgait.gait.params import GaitParams
from zmpgait.robot.com import body_com
from zmpgait.robot.ers7 import FOREARM_DOWN, LEGS, PAD_REGION, RobotDescription
from zmpgait.robot.kinematics import casing_bottom, hip_position, knee_fk, leg_reach, rot_y
from zmpgait.zmp.fit import ZmpCurve, fit_zmp_curve, zmp_samples
from zmpgait.zmp.lipm import lipm_transition, periodic_start, propagate, zmp_matrix
from zmpgait.zmp.polygon import SupportPolygon, contact_polygon, support_polygon

PAIRS: tuple[tuple[str, str], ...] = (("lf", "rh"), ("rf", "lh"))
"""Diagonal stance pairs (front leg, rear leg): A = LF+RH, B = RF+LH."""

PLAN_FRAME = 0.008  # [s] target planning interval (the motion frame)
SWAY_RAMPS = ("smooth", "linear")
"""How the planned sway grows while the gait ramps in (:func:`sway_envelope`)."""


def sway_envelope(amplitude: ArrayLike, kind: str = "smooth") -> NDArray[np.float64]:
    """Weight of the planned sway at gait amplitude ``amplitude`` in [0, 1].

    ``smooth``: the smoothstep 3a² - 2a³ (0 and 1 with zero slope at the ends);
    ``linear``: a itself.
    """
    a = np.clip(np.asarray(amplitude, float), 0.0, 1.0)
    if kind == "smooth":
        return a * a * (3.0 - 2.0 * a)
    if kind == "linear":
        return a
    raise ParameterError(f"sway_ramp = {kind!r}; allowed: {', '.join(SWAY_RAMPS)}")


@dataclass(frozen=True)
class ZmpPlan:
    """One cycle of the plan, in the cycle frame (x along the walk) [m, s].

    Attributes:
        com_height: CoG height z of the LIPM.
        com_offset: CoM relative to the body origin in the horizontal frame.
        t0: start of the cycle (start of pair A's window), gait time.
        dt: planning interval; the cycle is ``2 * n_half`` of them.
        mid: mid-stance times of pairs A and B.
        polygons: support polygon of each pair at its mid-stance, relative to
            the nominal CoG at that moment (the pair frame): the contact model.
        polygons_eq3: the paper's eq-3 triangles, same frame.
        samples: ZMP samples of each pair, pair frame, ``(2, m+1, 2)``.
        curves: fitted ZMP curves of each pair, pair frame.
        zmp: ZMP of every interval, cycle frame, ``(2 n_half, 2)``.
        states: CoG states D at the interval ends, ``(2 n_half + 1, 2, 2)``.
        speed: nominal CoG speed v [m/s].
        notes: fallbacks taken (degenerate polygons), as words.
    """

    com_height: float
    com_offset: NDArray
    t0: float
    dt: float
    n_half: int
    mid: tuple[float, float]
    polygons: tuple[SupportPolygon, SupportPolygon]
    polygons_eq3: tuple[SupportPolygon, SupportPolygon]
    samples: NDArray
    curves: tuple[ZmpCurve, ZmpCurve]
    zmp: NDArray
    states: NDArray
    speed: float
    period: float
    notes: tuple[str, ...]

    @property
    def t(self) -> NDArray:
        """Interval end times of the cycle, ``(2 n_half + 1,)``."""
        return self.t0 + self.dt * np.arange(2 * self.n_half + 1)

    def _interval(self, t: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """(whole cycles since t0, time into the cycle in [0, period], planning
        interval index) of gait times ``t``; the time into the cycle never
        negative, where ``(t - t0) / period`` rounds up to a whole number."""
        t = np.asarray(t, float)
        cycles = np.floor((t - self.t0) / self.period)
        tau = np.clip(t - self.t0 - cycles * self.period, 0.0, self.period)
        k = np.minimum((tau // self.dt).astype(int), 2 * self.n_half - 1)
        return cycles, tau, k

    def cog(self, t: ArrayLike) -> NDArray[np.float64]:
        """Planned CoG state at any gait time, exact (eq 15), ``(N, 2, 2)``."""
        cycles, tau, k = self._interval(t)
        q = lipm_transition(tau - k * self.dt, self.com_height)
        z = zmp_matrix(self.zmp[k])
        d = q @ self.states[k] + (np.eye(2) - q) @ z
        d[:, 0, 0] += cycles * self.speed * self.period
        return d

    def zmp_at(self, t: ArrayLike) -> NDArray[np.float64]:
        """Planned ZMP at any gait time, cycle frame [m], ``(N, 2)`` (held over
        each planning interval)."""
        cycles, _tau, k = self._interval(t)
        z = self.zmp[k].copy()
        z[:, 0] += cycles * self.speed * self.period
        return z

    def sway(self, t: ArrayLike) -> NDArray[np.float64]:
        """CoG minus its nominal position (v t, 0) [m], ``(N, 2)``."""
        t = np.asarray(t, float)
        d = self.cog(t)
        return np.column_stack([d[:, 0, 0] - self.speed * t, d[:, 0, 1]])

    @property
    def sway_amplitude(self) -> float:
        """Peak lateral CoG sway over a cycle [m]."""
        t = self.t0 + np.linspace(0.0, self.period, 400)
        return float(np.max(np.abs(self.sway(t)[:, 1])))

    def pair_origin(self, pair: int, cycle: int = 0) -> NDArray:
        """Cycle-frame position of pair ``pair``'s frame origin."""
        return np.array([self.speed * (self.mid[pair] + cycle * self.period), 0.0])


def _pitch_matrix(pitch: float) -> NDArray:
    """Rotation from the body frame to the horizontal frame (about +y)."""
    c, s = np.cos(pitch), np.sin(pitch)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _mirror_polygon(p: SupportPolygon) -> SupportPolygon:
    m = np.array([1.0, -1.0])
    return SupportPolygon(vertices=(p.vertices * m)[..., ::-1, :], f0=p.f0 * m,
                          f0p=p.f0p * m, f3=p.f3 * m, reason=p.reason)


class ZmpTrot(KinematicTrot):
    """ZMP-planned trot (see module doc)."""

    name = "zmp"
    sway_ramp = "smooth"
    """How the sway ramps in with the gait (:data:`SWAY_RAMPS`)."""
    sway_compensation = True
    """Command the sway through the inverse of the robot's sway mode (step 6)."""

    def __init__(self, gait: GaitParams, robot: RobotDescription) -> None:
        super().__init__(gait, robot)
        self._infeasible: str | None = None
        try:
            self._plan = self._make_plan()
        except InfeasibleGait as exc:
            # refused where the plan is used (paw targets, the plan itself): a
            # trial then says "infeasible: ..." as it does for the kinematic planner
            self._infeasible = str(exc)
            return
        tc = self.plan.t0 + self.plan.period * np.arange(4 * self.plan.n_half) / (
            4 * self.plan.n_half)
        self._omega = 2.0 * np.pi / self.plan.period
        self._sway_c1 = complex(2.0 * np.mean(self.plan.sway(tc)[:, 1]
                                              * np.exp(-1j * self._omega * tc)))

    @property
    def plan(self) -> ZmpPlan:
        """The gait's ZMP plan (see module doc).

        Raises:
            InfeasibleGait: the plan cannot be made (the ZMP curve cannot be
                fitted, or the standing posture is out of reach).
        """
        if self._infeasible is not None:
            raise InfeasibleGait(self._infeasible)
        return self._plan

    @property
    def sway_command_gain(self) -> complex:
        """K: the factor on the lateral sway's fundamental as commanded (1: none)."""
        self.plan  # noqa: B018 - refuses an infeasible gait
        mode = self.robot.sway_mode
        if not self.sway_compensation or mode is None:
            return 1.0 + 0.0j
        return mode.inverse(self._omega)

    def commanded_sway(self, t: ArrayLike) -> NDArray[np.float64]:
        """The sway the paw targets are moved by [m], ``(N, 2)``: the plan's,
        its lateral fundamental multiplied by :attr:`sway_command_gain`."""
        t = np.asarray(t, float)
        sway = self.plan.sway(t)
        k = self.sway_command_gain
        if k != 1.0:
            sway[:, 1] += np.real((k - 1.0) * self._sway_c1 * np.exp(1j * self._omega * t))
        return sway

    def _pair_polygons(self, front: str, rear: str, stand_q: NDArray,
                       com_h: NDArray) -> tuple[SupportPolygon, SupportPolygon]:
        """Contact and eq-3 polygons of one pair at mid-stance, horizontal frame,
        CoM at the origin."""
        pose = self.pose
        i_f, i_r = LEGS.index(front), LEGS.index(rear)
        geom = self.robot.leg(front)
        side = 1.0 if front[0] == "l" else -1.0
        q_f = stand_q[3 * i_f:3 * i_f + 3]
        knee_b = hip_position(self.robot, front) + knee_fk(geom, q_f) * np.array([1.0, side, 1.0])
        shoulder = rot_y(np.array(pose.pitch), hip_position(self.robot, front))
        knee = rot_y(np.array(pose.pitch), knee_b)
        reach = leg_reach(self.robot, front)
        shift = np.array([com_h[0], com_h[1], 0.0])
        f0, f3 = self.neutral[i_f] - shift, self.neutral[i_r] - shift
        eq3 = support_polygon(shoulder - shift, knee - shift, f0, f3, reach=float(reach),
                              ground_z=-pose.height)
        bottom = casing_bottom(self.robot, front, q_f, _pitch_matrix(pose.pitch)) - shift
        down = bool(bottom[2] + pose.height <= FOREARM_DOWN
                    and np.linalg.norm(bottom[:2] - f0[:2]) >= PAD_REGION)
        return contact_polygon(f0, bottom, down, f3), eq3

    def _make_plan(self) -> ZmpPlan:
        g, robot = self.gait, self.robot
        period, phi = g.timing.period, g.timing.diagonal_phase
        beta = 2.0 * g.timing.mid_stance  # the mean duty factor
        v = g.locus.step_length * 1e-3 / period
        stand_q = self.standing_targets()
        com_b = body_com(robot, stand_q)
        com_h = rot_y(np.array(self.pose.pitch), com_b)
        z = self.pose.height + float(com_h[2])

        n_half = max(1, round(0.5 * period / PLAN_FRAME))
        dt = 0.5 * period / n_half
        t0 = 0.5 * (phi + beta - 1.0) * period  # start of pair A's window
        mid = (0.5 * beta * period, (phi + 0.5 * beta) * period)
        poly_a, eq3_a = self._pair_polygons(*PAIRS[0], stand_q, com_h)
        if g.posture.side_offset == 0.0:  # the gait is mirror-symmetric: B is A mirrored
            poly_b, eq3_b = _mirror_polygon(poly_a), _mirror_polygon(eq3_a)
        else:
            poly_b, eq3_b = self._pair_polygons(*PAIRS[1], stand_q, com_h)
        polygons = (poly_a, poly_b)

        zp = g.zmp
        samples, curves, zmp = [], [], []
        for w in range(2):
            start = t0 + w * 0.5 * period
            lo, hi = v * (start - mid[w]), v * (start + 0.5 * period - mid[w])
            # pair B's samples: the genes placed in B's polygon seen mirrored,
            # so that y gene 0 is the paw line for both pairs
            seen = poly_a if w == 0 else _mirror_polygon(poly_b)
            pts = zmp_samples(zp.x_genes, zp.y_genes, seen.vertices, lo, hi)
            if w == 1:
                pts = pts * np.array([1.0, -1.0])
            samples.append(pts)
            try:
                curve = fit_zmp_curve(pts[:, 0], pts[:, 1], zp.degree)
            except ValueError as exc:  # samples that collapse (no stride, genes at one x)
                raise InfeasibleGait(f"the ZMP curve of pair {'AB'[w]} cannot be fitted: "
                                     f"{exc}") from None
            curves.append(curve)
            tc = start + dt * (np.arange(n_half) + 0.5)
            x_rel = v * (tc - mid[w])
            zmp.append(np.column_stack([v * tc, curve(x_rel)]))
        zmp_all = np.concatenate(zmp)
        # Particular solution from rest, then the periodic start by linearity:
        # D_k = Q(k dt) D_0 + zero_k (eq 19), so the cycle is propagated once.
        zero = propagate(np.zeros((2, 2)), zmp_all, dt, z)
        d0 = periodic_start(lipm_transition(2 * n_half * dt, z), zero[-1], v * period)
        states = lipm_transition(dt * np.arange(2 * n_half + 1), z) @ d0 + zero
        notes = tuple(f"support polygon falls back to the paw line F0 F3: {r}"
                      for r in poly_a.describe())
        return ZmpPlan(com_height=z, com_offset=com_h, t0=t0, dt=dt, n_half=n_half, mid=mid,
                       polygons=polygons, polygons_eq3=(eq3_a, eq3_b),
                       samples=np.stack(samples),
                       curves=(curves[0], curves[1]), zmp=zmp_all, states=states, speed=v,
                       period=period, notes=notes)

    def feet_horizontal(self, t: ArrayLike, amplitude: ArrayLike) -> NDArray[np.float64]:
        """Kinematic paw targets minus the commanded CoG sway, ``(N, 4, 3)`` [m]."""
        t = np.asarray(t, float)
        amp = np.broadcast_to(np.asarray(amplitude, float), t.shape)
        feet = super().feet_horizontal(t, amp)
        sway = self.commanded_sway(t) * sway_envelope(amp, self.sway_ramp)[:, None]
        feet[..., :2] -= sway[:, None, :]
        return feet
