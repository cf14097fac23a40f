import dataclasses

import numpy as np
import pytest

from zmpgait.gait.io import dump_gait, gait_from_dict, load_gait
from zmpgait.gait.kinematic import InfeasibleGait, KinematicTrot, horizontal_to_body
from zmpgait.gait.locus import leg_duty, leg_phase, stance_swing, swing_locus
from zmpgait.gait.params import (
    LOCUS_SHAPES,
    GaitParams,
    Locus,
    ParameterError,
    Posture,
    Timing,
)
from zmpgait.gait.presets import preset, trot
from zmpgait.robot.kinematics import body_fk


def test_out_of_bounds_names_field_value_and_range():
    with pytest.raises(ParameterError, match=r"timing\.period = 5\.0 .*\[0\.28, 1\.2\] s"):
        Timing(period=5.0)
    with pytest.raises(ParameterError, match=r"posture\.front_height = 'high' has type str"):
        Posture(front_height="high")
    with pytest.raises(ParameterError, match=r"locus\.front_lift = nan"):
        Locus(front_lift=float("nan"))


def test_toml_roundtrip(tmp_path):
    g = dataclasses.replace(trot(), name="mine",
                            timing=dataclasses.replace(trot().timing, period=0.37))
    p = tmp_path / "g.toml"
    p.write_text(dump_gait(g))
    assert load_gait(p) == g


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("[timing]\nperiodd = 0.4\n", r"unknown key timing\.'periodd'; allowed: period"),
        ("[timing]\nperiod = 0.01\n", r"timing\.period = 0\.01 is out of bounds; allowed \[0\.28"),
        ('[locus]\nstep_length = "long"\n', r"locus\.step_length = 'long' has type str"),
        ("[wings]\nspan = 1\n", r"unknown key 'wings'"),
        ("[timing\n", r"not valid TOML"),
    ],
)
def test_bad_gait_files_are_refused(tmp_path, text, pattern):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ParameterError, match=pattern):
        load_gait(p)


def test_missing_keys_take_defaults_and_unknown_preset_lists_names():
    g = gait_from_dict({"locus": {"step_length": 100.0}})
    assert g.locus.step_length == 100.0 and g.timing == Timing()
    with pytest.raises(ParameterError, match=r"known presets: .*runswift-normal.*trot"):
        preset("gallop")


def test_speed_command_sets_step_length():
    g = trot().with_speed(250.0)
    assert g.locus.step_length == pytest.approx(250.0 * g.timing.period)
    assert g.planned_speed == pytest.approx(250.0)
    with pytest.raises(ParameterError, match="allowed speeds for this period"):
        trot().with_speed(5000.0)


def test_trot_phases_pair_the_diagonals():
    timing = Timing(diagonal_phase=0.5)
    ph = leg_phase(np.linspace(0, 2, 101), timing)
    np.testing.assert_allclose(ph[:, 0], ph[:, 3])  # lf with rh
    np.testing.assert_allclose(ph[:, 1], ph[:, 2])  # rf with lh
    np.testing.assert_allclose(np.mod(ph[:, 0] - ph[:, 1], 1.0), 0.5)


def test_stance_moves_straight_back_at_constant_speed(robot):
    g = trot()
    planner = KinematicTrot(g, robot)
    frame = 0.008
    t = np.arange(0, 2 * g.timing.period, frame / 8)
    feet = planner.feet_horizontal(t, np.ones_like(t))
    _, _, stance = stance_swing(leg_phase(t, g.timing), g.timing, g.locus, np.ones_like(t))
    v_body = g.planned_speed * 1e-3
    vel = np.diff(feet, axis=0) / np.diff(t)[:, None, None]
    inner = stance[1:] & stance[:-1]
    np.testing.assert_allclose(vel[..., 0][inner], -v_body, rtol=1e-9)
    np.testing.assert_allclose(vel[..., 1:][inner], 0.0, atol=1e-12)
    ground = planner.neutral[:, 2]
    ground = np.broadcast_to(ground, feet.shape[:2])
    np.testing.assert_allclose(feet[..., 2][stance], ground[stance])


@pytest.mark.parametrize("shape", LOCUS_SHAPES)
def test_swing_starts_and_ends_where_stance_does(shape):
    timing = Timing(fore_duty_factor=0.45, hind_duty_factor=0.6)
    locus = Locus(fore_shape=shape, hind_shape=shape, fore_exponent=3.0, hind_exponent=3.0)
    beta = leg_duty(timing)
    # phases just before and at lift-off, and just before and at touch-down
    start = timing.mid_stance - 0.5 * beta
    phase = np.mod(np.stack([start + beta - 1e-9, start + beta, start - 1e-12, start]), 1.0)
    dx, dz, stance = stance_swing(phase, timing, locus, np.ones(4))
    stroke = beta * locus.step_length * 1e-3
    np.testing.assert_array_equal(stance, [[True] * 4, [False] * 4, [False] * 4, [True] * 4])
    np.testing.assert_allclose(dx[0], dx[1], atol=1e-9)  # lift-off continuous
    np.testing.assert_allclose(dx[1], -stroke / 2, atol=1e-12)
    np.testing.assert_allclose(dx[2], dx[3], atol=1e-9)  # touch-down continuous
    np.testing.assert_allclose(dx[3], stroke / 2, atol=1e-12)
    np.testing.assert_allclose(dz, 0.0, atol=1e-6)


def test_stance_is_centred_on_the_pair_mid_stance():
    timing = Timing(fore_duty_factor=0.4, hind_duty_factor=0.7)
    s = np.linspace(0, 1, 20001, endpoint=False)
    _, _, stance = stance_swing(np.repeat(s[:, None], 4, 1), timing, Locus(), np.ones(s.size))
    for leg, beta in ((0, 0.4), (3, 0.7)):
        assert stance[:, leg].mean() == pytest.approx(beta, abs=1e-4)
        centre = np.angle(np.mean(np.exp(2j * np.pi * s[stance[:, leg]]))) / (2 * np.pi)
        assert np.mod(centre, 1.0) == pytest.approx(timing.mid_stance, abs=1e-4)


def test_locus_shapes_follow_their_curves():
    tau = np.linspace(0, 1, 2001)
    a, h = 0.05, 0.02
    x, z = swing_locus(tau, 2 * a, h, "half-ellipse")
    np.testing.assert_allclose((x / a) ** 2 + (z / h) ** 2, 1.0, atol=1e-12)
    for n in (1.5, 2.0, 5.0):
        x, z = swing_locus(tau, 2 * a, h, "super-ellipse", n)
        np.testing.assert_allclose(np.abs(x / a) ** n + np.abs(z / h) ** n, 1.0, atol=1e-9)
        assert np.all(np.diff(x) >= -1e-15) and z.max() == pytest.approx(h)
    x2, z2 = swing_locus(tau, 2 * a, h, "super-ellipse", 2.0)
    xe, ze = swing_locus(tau, 2 * a, h, "half-ellipse")
    np.testing.assert_allclose(np.c_[x2, z2], np.c_[xe, ze], atol=1e-15)
    # rectangle: up at the back, forward at full height, down at the front, the
    # vertical sides at twice the top's speed (rUNSWift's NormalWalk timing)
    x, z = swing_locus(tau, 2 * a, h, "rectangle")
    path = np.abs(np.diff(x)) + np.abs(np.diff(z)) / 2
    np.testing.assert_allclose(path, (2 * a + h) / (tau.size - 1), rtol=1e-9)
    top = np.isclose(z, h)
    assert np.mean(top) == pytest.approx(2 * a / (2 * a + h), abs=2e-3)
    on_edge = (np.isclose(x, -a) | np.isclose(x, a) | np.isclose(z, h))
    assert on_edge.all()
    # cycloid with exponent 1: today's sine lift profile
    x, z = swing_locus(tau, 2 * a, h, "cycloid", 1.0)
    np.testing.assert_allclose(z, h * np.sin(np.pi * tau), atol=1e-15)


def test_gait_files_of_zmpgait_0_1_still_load(tmp_path):
    p = tmp_path / "old.toml"
    p.write_text("[timing]\nduty_factor = 0.6\n[locus]\nswing_shape = 2.5\n")
    g = load_gait(p)
    assert g.timing.fore_duty_factor == g.timing.hind_duty_factor == 0.6
    assert g.locus.shape(True) == g.locus.shape(False) == ("cycloid", 2.5)
    p.write_text("[timing]\nduty_factor = 0.6\nfore_duty_factor = 0.5\n")
    with pytest.raises(ParameterError, match=r"timing\.duty_factor \(zmpgait 0\.1\) and "
                       r"timing\.fore_duty_factor are both given"):
        load_gait(p)
    p.write_text('[locus]\nfore_shape = "oval"\n')
    with pytest.raises(ParameterError, match=r"locus\.fore_shape = 'oval' is unknown; "
                       r"allowed: cycloid, half-ellipse"):
        load_gait(p)


def test_joint_targets_reach_the_planned_feet(robot):
    g = trot()
    planner = KinematicTrot(g, robot)
    t = np.arange(0, 1.0, 0.008)
    q = planner.joint_targets(t, np.ones_like(t))
    assert q.shape == (t.size, 12)
    want = horizontal_to_body(planner.feet_horizontal(t, np.ones_like(t)), planner.pose)
    np.testing.assert_allclose(body_fk(robot, q), want, atol=1e-9)


def test_infeasible_gait_is_refused_with_reason(robot):
    low = dataclasses.replace(trot(), posture=Posture(front_height=62.0, fore_x=0.0))
    with pytest.raises(InfeasibleGait, match=r"leg lf .*joint limits"):
        KinematicTrot(low, robot).standing_targets()


def test_gait_params_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        GaitParams().name = "x"


def test_zmp_preset_roundtrips_through_toml(tmp_path):
    from zmpgait.gait.presets import zmp_trot

    g = zmp_trot()
    p = tmp_path / "z.toml"
    p.write_text(dump_gait(g))
    back = load_gait(p)
    assert back == g and back.planner == "zmp" and back.zmp.y_genes == (0.0,) * 5
