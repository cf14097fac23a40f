"""rUNSWift's QuadWalk engine: its leg model, its stride trim, its turn direction."""

import math

import numpy as np
import pytest

from zmpgait.gait import quadwalk
from zmpgait.gait.io import dump_gait, load_gait
from zmpgait.gait.kinematic import KinematicTrot, horizontal_to_body
from zmpgait.gait.params import GaitParams, ParameterError
from zmpgait.gait.published import runswift_normal_raw
from zmpgait.robot.ers7 import LEGS, ers7
from zmpgait.robot.kinematics import body_fk


@pytest.mark.parametrize("fore", [True, False])
def test_the_engine_ik_inverts_its_own_leg_model(fore):
    rng = np.random.default_rng(3)
    # knees from 0.3 rad: the engine's knee formula covers 0.245 rad and up
    q = np.column_stack([rng.uniform(-1.0, 1.0, 400), rng.uniform(-0.15, 1.2, 400),
                         rng.uniform(0.3, 2.0, 400)])
    p = quadwalk.leg_point(q[:, 0], q[:, 1], q[:, 2], fore)
    back, ok = quadwalk.leg_angles(p, fore)
    assert ok.all()
    np.testing.assert_allclose(back, q, atol=1e-9)
    np.testing.assert_allclose(quadwalk.leg_point(*back.T, fore), p, atol=1e-9)


def test_the_engine_ik_has_no_solution_out_of_reach():
    far = np.array([[0.0, 200.0, 0.0]])  # past thigh + lower leg
    _, ok = quadwalk.leg_angles(far, True)
    assert not ok[0]


def test_the_engine_plans_the_paw_inward_of_where_the_robot_puts_it():
    """Its legs lack the knee's 4.7 mm outward offset: the real paw lands about
    that much further out (plus up to 1.6 mm from the two models' lower legs).
    In the leg's plane the fore legs agree within 2 mm; the engine's hind lower
    leg (83.14 mm, 9 mm offset) is longer than the robot's knee to pad
    (79.4 mm, Tekkotsu), so its hind paws land up to 12 mm off plan."""
    robot = ers7()
    g = runswift_normal_raw(20.0)
    p = KinematicTrot(g, robot)
    t = np.arange(0.0, g.timing.period, 0.008)
    feet = horizontal_to_body(p.feet_horizontal(t, np.ones_like(t)), p.pose)
    q = quadwalk.body_ik(robot, feet).q
    off = body_fk(robot, q) - feet
    out = off[..., 1] * np.array([1.0, -1.0, 1.0, -1.0])  # outward, per leg
    assert np.all((out > 4.5e-3) & (out < 6.5e-3))
    in_plane = np.abs(off[..., [0, 2]]).max(axis=(0, 2))
    assert np.all(in_plane[:2] < 2.0e-3) and np.all(in_plane[2:] < 12.0e-3)


def test_the_trim_bisects_to_the_engine_tolerance():
    limit = 0.637
    size = 50.0
    share = quadwalk.trim(lambda s: s <= limit, size)
    assert share <= limit and (limit - share) * size <= quadwalk.TRIM_TOLERANCE
    assert quadwalk.trim(lambda s: True, size) == 1.0
    assert quadwalk.trim(lambda s: False, size) == 0.0


def test_the_normal_walk_is_trimmed_where_its_engine_cannot_reach():
    robot = ers7()
    assert KinematicTrot(runswift_normal_raw(50.0), robot).trim == 1.0
    p = KinematicTrot(runswift_normal_raw(60.0), robot)
    assert 0.9 < p.trim < 1.0
    assert p.gait.locus.step_length == pytest.approx(240.0 * p.trim)
    t = np.arange(0.0, p.gait.timing.period, 0.008)

    def reached(step_length):
        q = KinematicTrot(runswift_normal_raw(step_length / 4), robot)
        q.gait = p.gait.replace(**{"locus.step_length": step_length})
        feet = horizontal_to_body(q.feet_horizontal(t, np.ones_like(t)), q.pose)
        return quadwalk.body_ik(robot, feet).in_workspace.all()

    assert reached(p.gait.locus.step_length)
    assert not reached(p.gait.locus.step_length + 4 * 2 * quadwalk.TRIM_TOLERANCE)


def test_every_paw_turns_along_the_shoulder_diagonal_as_normalwalk_has_it():
    """NormalWalk's get*StartEnd: per half step the paw goes from start to end;
    the body moves the other way, twice per cycle."""
    fc, sc, tc = 6.0, 4.0, 8.0
    g = runswift_normal_raw(fc).replace(**{"locus.side_step": 4 * sc})
    p = KinematicTrot(g, ers7())
    radius = np.mean(np.linalg.norm(p._turn_arms(), axis=1))
    p = KinematicTrot(g.replace(**{"locus.turn_step": math.degrees(4 * tc / radius)}), ers7())
    s5, c5 = math.sin(quadwalk.TURN_DIRECTION), math.cos(quadwalk.TURN_DIRECTION)
    # (f, s) of start and end, s outward; the model's y is s on the left legs, -s on the right
    ends = {"lf": ((fc - tc * s5, sc + tc * c5), (-fc + tc * s5, -sc - tc * c5)),
            "rf": ((fc + tc * s5, -sc - tc * c5), (-fc - tc * s5, sc + tc * c5)),
            "lh": ((fc - tc * s5, sc - tc * c5), (-fc + tc * s5, -sc + tc * c5)),
            "rh": ((fc + tc * s5, -sc + tc * c5), (-fc - tc * s5, sc - tc * c5))}
    for i, leg in enumerate(LEGS):
        (f0, s0), (f1, s1) = ends[leg]
        side = 1.0 if leg[0] == "l" else -1.0
        body_per_cycle = -2 * np.array([f1 - f0, side * (s1 - s0)])
        np.testing.assert_allclose(p.stance_vectors()[i], body_per_cycle, atol=1e-9)
    assert math.degrees(quadwalk.TURN_DIRECTION) == pytest.approx(45.96, abs=0.01)


def test_kinematics_is_checked_and_kept_in_the_gait_file(tmp_path):
    with pytest.raises(ParameterError, match=r"kinematics = 'ideal' is unknown; allowed: "
                                             r"exact, runswift-quadwalk"):
        GaitParams(kinematics="ideal")
    with pytest.raises(ParameterError, match=r"posture\.fore_contact = 'forearm' .*paw"):
        runswift_normal_raw(20.0).replace(**{"posture.fore_contact": "forearm"})
    g = runswift_normal_raw(20.0)
    (tmp_path / "g.toml").write_text(dump_gait(g))
    assert load_gait(tmp_path / "g.toml").kinematics == "runswift-quadwalk"
    assert GaitParams().kinematics == "exact"


def test_a_walk_says_how_much_of_its_command_the_engine_kept():
    from zmpgait.experiments.walk import run_walk
    from zmpgait.sim.trial import TrialConfig

    res = run_walk(runswift_normal_raw(60.0), trial=TrialConfig(duration=1.0))
    s = res.summary()
    assert s["kinematics"] == "runswift-quadwalk"
    assert s["engine_trim"] == KinematicTrot(runswift_normal_raw(60.0), ers7()).trim < 1.0
    assert run_walk(GaitParams(), trial=TrialConfig(duration=1.0)).summary()["engine_trim"] == 1.0
