"""The forearm and the published walks: casing geometry, contact points, support."""

import dataclasses

import mujoco
import numpy as np
import pytest

from zmpgait.gait.kinematic import KinematicTrot, horizontal_to_body
from zmpgait.gait.params import GaitParams, Posture
from zmpgait.gait.presets import PUBLISHED, preset, trot
from zmpgait.gait.published import _inverse_positive_quadratic
from zmpgait.measure.metrics import measure
from zmpgait.robot.ers7 import LEGS
from zmpgait.robot.kinematics import body_fk, body_ik, casing_bottom, leg_fk, leg_ik
from zmpgait.sim.trial import TrialConfig
from zmpgait.sim.world import build_model
from zmpgait.zmp.polygon import FOREARM_UP, contact_polygon, signed_margin


def test_casing_bottom_is_the_compiled_ellipsoids_lowest_point(robot):
    m = build_model(robot)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = rng.uniform(m.jnt_range[1:, 0], m.jnt_range[1:, 1])
        d.qpos[:7] = [0, 0, 0.3, 1, 0, 0, 0]
        d.qpos[7:] = q
        mujoco.mj_kinematics(m, d)
        for i, leg in enumerate(("lf", "rf")):
            gid = m.geom(f"{leg}_forearm").id
            rot = d.geom_xmat[gid].reshape(3, 3)
            # independent answer: the support point of the surface in -z, by
            # dense sampling of the ellipsoid's surface
            u, v = np.meshgrid(np.linspace(0, np.pi, 400), np.linspace(0, 2 * np.pi, 800))
            local = np.stack([np.sin(u) * np.cos(v), np.sin(u) * np.sin(v), np.cos(u)], -1)
            pts = (local * m.geom_size[gid]).reshape(-1, 3) @ rot.T + d.geom_xpos[gid]
            lowest = pts[np.argmin(pts[:, 2])]
            got = casing_bottom(robot, leg, q[3 * i:3 * i + 3]) + [0, 0, 0.3]
            np.testing.assert_allclose(got, lowest, atol=2e-4)


@pytest.mark.parametrize(("leg", "point"), [("lf", "forearm"), ("lh", "toes"), ("rf", "paw")])
def test_contact_point_ik_then_fk_returns_the_target(robot, leg, point):
    geom = robot.leg(leg)
    rng = np.random.default_rng(5)
    q = np.column_stack([rng.uniform(-0.6, 0.6, 500), rng.uniform(-0.1, 0.8, 500),
                         rng.uniform(0.6, 1.9, 500)])
    target = leg_fk(geom, q, point)
    res = leg_ik(geom, target, point)
    ok = res.in_workspace
    assert ok.mean() > 0.95
    np.testing.assert_allclose(leg_fk(geom, res.q[ok], point), target[ok], atol=1e-6)


def test_sites_are_the_contact_points(robot):
    m = build_model(robot)
    d = mujoco.MjData(m)
    q = np.tile(np.radians([10, 5, 70]), 4)
    d.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
    d.qpos[7:] = q
    mujoco.mj_kinematics(m, d)
    fk = body_fk(robot, q, ["forearm", "forearm", "toes", "toes"])
    for i, (leg, name) in enumerate(zip(LEGS, ("forearm", "forearm", "toes", "toes"),
                                        strict=True)):
        np.testing.assert_allclose(d.site(f"{leg}_{name}").xpos, fk[i], atol=1e-12)


def test_clip_mode_saturates_into_the_limits_and_keeps_reachable_targets(robot):
    feet = body_fk(robot, np.tile(np.radians([0, 5, 60]), 4))[None].repeat(4, axis=0)
    feet[1, 0, 0] += 0.08  # lf far ahead: beyond its reach
    res = body_ik(robot, feet)
    lim = np.array([robot.leg(leg).limits.as_tuple() for leg in LEGS]).reshape(12, 2)
    assert np.all(res.saturated >= lim[:, 0]) and np.all(res.saturated <= lim[:, 1])
    ok = np.repeat(res.reachable, 3, axis=-1)
    np.testing.assert_allclose(res.saturated[ok], res.q[ok], atol=1e-8)
    assert not res.reachable[1, 0] and np.isfinite(res.saturated[1]).all()


def test_published_walks_are_built_from_their_sources():
    # rUNSWift's stride calibration inverted: the quadratic's own root
    fc = _inverse_positive_quadratic(19.0, -0.00246348, 0.570087, -1.12313)
    roots = np.roots([-0.00246348, 0.570087, -1.12313 - 19.0])
    assert fc == pytest.approx(min(r.real for r in roots if r.real > 0), rel=1e-12)
    normal = preset("runswift-normal")
    assert normal.timing.period == pytest.approx(0.64) and normal.locus.step_length == \
        pytest.approx(4 * fc)
    assert (normal.posture.front_height, normal.posture.rear_height) == (90.0, 110.0)
    ske = preset("runswift-skelliptical")
    assert ske.posture.fore_contact == "forearm" and ske.posture.hind_contact == "toes"
    assert ske.timing.fore_duty_factor == 0.478 and ske.timing.hind_duty_factor == 0.59
    for walk in PUBLISHED:
        g = walk.make()
        assert g.ik_limits == "clip" and walk.source and walk.speed_mm_s > 0
        planner = KinematicTrot(g, _robot())
        t = np.arange(0, g.timing.period, 0.008)
        q = planner.joint_targets(t, np.ones_like(t))
        assert np.isfinite(q).all()
        assert 0.0 <= planner.clipped_fraction < 1.0


def _robot():
    from zmpgait.robot.ers7 import ers7

    return ers7()


def test_contact_polygon_is_a_triangle_with_the_forearm_down_a_segment_without():
    f0, f0p, f3 = np.array([0.1, 0.07]), np.array([0.07, 0.07]), np.array([-0.1, -0.07])
    tri = contact_polygon(f0, f0p, True, f3)
    seg = contact_polygon(f0, f0p, False, f3)
    assert not tri.degenerate and seg.degenerate and seg.reason == FOREARM_UP
    inside = np.array([0.05, 0.045])  # between the paw line and the forearm point
    assert signed_margin(inside, tri.vertices) > 0
    assert signed_margin(inside, seg.vertices) < 0


def test_the_forearm_rests_in_low_walks_and_hardly_in_a_high_one(sim):
    cfg = TrialConfig(duration=3.0)
    low = preset("runswift-normal")
    tr = sim.run_one(KinematicTrot(low, sim.robot), cfg)
    m = measure(tr, low.timing.period, robot=sim.robot)
    assert m.forearm_contact_fraction > 0.5 and m.forearm_load_fraction > 0.3
    # in the low walk the casing's lowest point is at or below the pad's: it must touch
    high = dataclasses.replace(trot(), posture=Posture(front_height=125.0, rear_height=130.0,
                                                       fore_x=10.0, hind_x=-10.0))
    tr = sim.run_one(KinematicTrot(high, sim.robot), cfg)
    m = measure(tr, high.timing.period, robot=sim.robot)
    # at most a brush at touch-down, carrying nothing
    assert m.forearm_contact_fraction < 0.1 and m.forearm_load_fraction < 0.01


def test_planned_casing_bottom_explains_the_rest(robot):
    g: GaitParams = preset("runswift-normal")
    p = KinematicTrot(g, robot)
    q = p.standing_targets()
    from zmpgait.measure.measured import FORE

    rot = np.array([[np.cos(p.pose.pitch), 0, np.sin(p.pose.pitch)], [0, 1, 0],
                    [-np.sin(p.pose.pitch), 0, np.cos(p.pose.pitch)]])
    for i in FORE:  # horizontal frame: the pad target is on the ground
        bottom = casing_bottom(robot, LEGS[i], q[3 * i:3 * i + 3], rot)
        np.testing.assert_allclose(rot @ horizontal_to_body(p.neutral, p.pose)[i],
                                   p.neutral[i], atol=1e-12)
        assert bottom[2] < p.neutral[i, 2]  # the casing hangs below the pad: it carries the leg
