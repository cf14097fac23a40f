"""The ZMP-planned trot: CoM model, plan invariants, paw paths, walking, CoP."""

import dataclasses

import mujoco
import numpy as np
import pytest

from zmpgait.gait.kinematic import KinematicTrot
from zmpgait.gait.locus import leg_phase, stance_swing
from zmpgait.gait.params import Timing
from zmpgait.gait.presets import trot, zmp_trot
from zmpgait.gait.zmp import ZmpTrot
from zmpgait.measure.measured import cop_support
from zmpgait.measure.metrics import measure
from zmpgait.robot.com import body_com
from zmpgait.robot.ers7 import LEGS
from zmpgait.sim.trial import TrialConfig
from zmpgait.sim.world import build_model
from zmpgait.zmp.polygon import signed_margin


def test_body_com_equals_mujoco_subtree_com(robot):
    m = build_model(robot)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(4)
    lo, hi = m.jnt_range[1:, 0], m.jnt_range[1:, 1]
    for _ in range(20):
        q = rng.uniform(lo, hi)
        d.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
        d.qpos[7:] = q
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(body_com(robot, q), d.subtree_com[m.body("trunk").id],
                                   atol=1e-12)


@pytest.fixture(scope="module")
def planner(robot):
    return ZmpTrot(zmp_trot(), robot)


def test_plan_is_periodic_and_mirrored(planner):
    plan = planner.plan
    g = planner.gait
    t = np.linspace(0.0, 1.2, 301)
    step = g.locus.step_length * 1e-3
    a, b = plan.cog(t), plan.cog(t + g.timing.period)
    np.testing.assert_allclose(b[:, 0, 0], a[:, 0, 0] + step, atol=1e-9)
    np.testing.assert_allclose(b[:, :, 1], a[:, :, 1], atol=1e-9)
    np.testing.assert_allclose(b[:, 1, 0], a[:, 1, 0], atol=1e-9)
    # diagonal phase 0.5: after a half cycle the sway is mirrored in y
    half = plan.sway(t + 0.5 * g.timing.period)
    np.testing.assert_allclose(half[:, 1], -plan.sway(t)[:, 1], atol=1e-9)
    # the CoG path is continuous in position and velocity (exact at any time)
    tt = plan.t0 + plan.dt * np.arange(1, 2 * plan.n_half)
    left, right = plan.cog(tt - 1e-9), plan.cog(tt + 1e-9)
    np.testing.assert_allclose(left, right, atol=1e-6)


def test_plan_zmp_lies_inside_its_support_polygon(planner):
    plan = planner.plan
    for w in range(2):
        poly = plan.polygons[w]
        assert not poly.degenerate
        assert np.all(signed_margin(plan.samples[w], poly.vertices) >= -1e-12)
        zmp = plan.zmp[w * plan.n_half:(w + 1) * plan.n_half] - plan.pair_origin(w)
        # the fitted curve of points on an edge stays on it (a straight edge)
        assert np.all(signed_margin(zmp, poly.vertices) >= -1e-6)


def test_stance_paws_stay_put_in_the_world_and_paths_are_continuous(planner):
    g = planner.gait
    t = np.arange(0.0, 2 * g.timing.period, 0.0005)
    amp = np.ones_like(t)
    feet = planner.feet_horizontal(t, amp)
    # world position of each paw = nominal CoG + commanded sway + paw relative to the body
    v = g.planned_speed * 1e-3
    sway = planner.commanded_sway(t)
    world = feet[..., :2] + np.column_stack([v * t, np.zeros_like(t)])[:, None] + sway[:, None]
    _, _, stance = stance_swing(leg_phase(t, g.timing), g.timing, g.locus, amp)
    for leg in range(4):
        on = stance[:, leg]
        runs = np.split(np.flatnonzero(on), np.flatnonzero(np.diff(np.flatnonzero(on)) > 1) + 1)
        for r in runs:
            if r.size > 2:
                assert np.ptp(world[r, leg], axis=0).max() < 1e-9
    # no jumps: consecutive 0.5 ms samples move less than 0.5 mm
    assert np.abs(np.diff(feet, axis=0)).max() < 5e-4
    kin = KinematicTrot(g, planner.robot).feet_horizontal(t, amp)
    assert np.abs(np.diff(kin, axis=0)).max() < 5e-4


def test_zmp_gait_walks_like_the_kinematic_one(sim):
    cfg = TrialConfig(duration=10.0)
    k, z = trot(), zmp_trot()
    assert z.locus == k.locus  # the same step command
    mk = measure(sim.run_one(KinematicTrot(k, sim.robot), cfg), k.timing.period)
    mz = measure(sim.run_one(ZmpTrot(z, sim.robot), cfg), z.timing.period)
    assert not mz.fell and mz.fitness.valid
    # commanding the sway through the body's sway mode costs speed (about a
    # tenth at this step); the plan commanded as it is walks as fast
    assert abs(mz.speed_mm_s - mk.speed_mm_s) < 0.15 * mk.speed_mm_s
    plain = ZmpTrot(z, sim.robot)
    plain.sway_compensation = False
    mp = measure(sim.run_one(plain, cfg), z.timing.period)
    assert abs(mp.speed_mm_s - mk.speed_mm_s) < 0.1 * mk.speed_mm_s
    for m in (mk, mz):
        assert 0.0 <= m.cop_inside_fraction <= 1.0
        assert np.isfinite(m.cop_margin_mm) and m.two_leg_stance_s > 1.0


def test_standing_cop_is_under_the_com(sim):
    class Stand(KinematicTrot):
        def joint_targets(self, t, amplitude):
            return super().joint_targets(t, np.zeros_like(amplitude))

    tr = sim.run_one(Stand(trot(), sim.robot), TrialConfig(settle=2.0, ramp=0.0, duration=1.0))
    late = tr.t > 1.0
    np.testing.assert_allclose(tr.cop[late], tr.com[late, :2], atol=0.002)
    # and the standing CoP is inside the four-paw support, not on a pair's polygon
    assert cop_support(tr, sim.robot).frames == 0


def test_other_diagonal_phase_still_periodic(robot):
    g = dataclasses.replace(zmp_trot(), timing=Timing(diagonal_phase=0.45))
    plan = ZmpTrot(g, robot).plan
    t = np.linspace(0.0, 0.8, 101)
    np.testing.assert_allclose(plan.sway(t + g.timing.period), plan.sway(t), atol=1e-9)


def test_a_side_offset_gives_each_pair_its_own_polygon(robot):
    from zmpgait.gait.params import Posture

    g = dataclasses.replace(zmp_trot(), posture=dataclasses.replace(Posture(), side_offset=4.0))
    p = ZmpTrot(g, robot)
    plan = p.plan
    com = plan.com_offset[:2]
    for pair, (front, rear) in enumerate((("lf", "rh"), ("rf", "lh"))):
        poly = plan.polygons[pair]
        np.testing.assert_allclose(poly.f0, p.neutral[LEGS.index(front), :2] - com, atol=1e-12)
        np.testing.assert_allclose(poly.f3, p.neutral[LEGS.index(rear), :2] - com, atol=1e-12)
    # the offset breaks the mirror symmetry: B is not A mirrored
    assert not np.allclose(plan.polygons[1].f0, plan.polygons[0].f0 * [1, -1], atol=1e-4)


@pytest.mark.parametrize("kind", ["smooth", "linear"])
def test_sway_ramps_in_without_a_jump_in_lateral_velocity(robot, kind):
    """The ZMP paws' offset from the kinematic ones is the weighted sway; its
    lateral velocity at the ramp's start and end is continuous only when
    smooth, and the linear ramp's jump is sway(0) / ramp (central differences
    against the closed form)."""
    g = zmp_trot()
    p = ZmpTrot(g, robot)
    p.sway_ramp = kind
    kin = KinematicTrot(g, robot)
    ramp, h = 1.0, 1e-6

    def offset(t):  # lateral offset of the paws from the kinematic targets [m]
        t = np.asarray(t, float)
        amp = np.clip(t / ramp, 0.0, 1.0)
        return (kin.feet_horizontal(t, amp) - p.feet_horizontal(t, amp))[:, 0, 1]

    for edge in (0.0, ramp):
        v_before = (offset([edge - h])[0] - offset([edge - 2 * h])[0]) / h
        v_after = (offset([edge + 2 * h])[0] - offset([edge + h])[0]) / h
        jump = v_after - v_before
        y = p.commanded_sway(np.array([edge]))[0, 1]
        if kind == "smooth":
            assert abs(jump) < 0.01 * abs(y / ramp)
        else:
            expected = y / ramp if edge == 0.0 else -y / ramp
            assert abs(y) > 1e-3  # the plan sways at these instants
            np.testing.assert_allclose(jump, expected, rtol=0.02)


def test_the_compensated_zmp_gait_walks_its_plan(sim):
    """The CoM follows the planned sway within two motion frames and
    0.85-1.15 of its size with the sway mode's inverse; commanded as planned,
    it is late by more than 50 ms, over twice as late."""
    from zmpgait.experiments.walk import run_walk

    r = run_walk(zmp_trot(), sim=sim)
    k = r.tracking
    assert k is not None and k.cycles >= 20
    assert abs(k.sway_lag_ms) <= 16.0 and 0.85 <= k.sway_gain <= 1.15
    robot = dataclasses.replace(sim.robot, sway_mode=None)
    plain = ZmpTrot(zmp_trot(), robot)
    assert plain.sway_command_gain == 1.0
    from zmpgait.experiments.walk import tracking

    tr = sim.run_one(plain, TrialConfig())
    k0 = tracking(tr, zmp_trot(), robot)
    assert k0.sway_lag_ms > 50.0 and k0.sway_lag_ms > 2.0 * abs(k.sway_lag_ms)


def test_sway_command_is_the_mode_inverse_on_the_fundamental(robot):
    """The commanded lateral sway's fundamental is K times the plan's, the rest
    of the plan unchanged (numpy's FFT over one cycle)."""
    p = ZmpTrot(zmp_trot(), robot)
    plan = p.plan
    n = 400
    t = plan.t0 + plan.period * np.arange(n) / n
    planned = np.fft.rfft(plan.sway(t)[:, 1])
    commanded = np.fft.rfft(p.commanded_sway(t)[:, 1])
    k = robot.sway_mode.inverse(2 * np.pi / plan.period)
    assert abs(k - 1.0) > 0.5  # a real correction at this period
    np.testing.assert_allclose(commanded[1], k * planned[1], rtol=1e-6)
    np.testing.assert_allclose(commanded[2:], planned[2:], atol=1e-6 * abs(planned[1]))
    np.testing.assert_allclose(p.commanded_sway(t)[:, 0], plan.sway(t)[:, 0], atol=0)
