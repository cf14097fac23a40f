import dataclasses

import numpy as np
import pytest

from zmpgait.gait.io import dump_gait, gait_from_dict, load_gait
from zmpgait.gait.kinematic import InfeasibleGait, KinematicTrot, horizontal_to_body
from zmpgait.gait.locus import leg_phase, stance_swing
from zmpgait.gait.params import GaitParams, Locus, ParameterError, Posture, Timing
from zmpgait.gait.presets import preset, trot
from zmpgait.robot.kinematics import body_fk


def test_out_of_bounds_names_field_value_and_range():
    with pytest.raises(ParameterError, match=r"timing\.period = 5\.0 .*\[0\.16, 1\.2\] s"):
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
        ("[timing]\nperiod = 0.01\n", r"timing\.period = 0\.01 is out of bounds; allowed \[0\.16"),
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
    with pytest.raises(ParameterError, match="known presets: trot"):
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


def test_swing_starts_and_ends_where_stance_does(robot):
    g = trot()
    beta = g.timing.duty_factor
    amp = np.ones(4)
    phase = np.array([[beta - 1e-9] * 4, [beta] * 4, [1.0 - 1e-12] * 4, [0.0] * 4])
    dx, dz, _ = stance_swing(phase, g.timing, g.locus, amp)
    stroke = beta * g.locus.step_length * 1e-3
    np.testing.assert_allclose(dx[0], dx[1], atol=1e-9)  # lift-off continuous
    np.testing.assert_allclose(dx[1], -stroke / 2, atol=1e-12)
    np.testing.assert_allclose(dx[2], dx[3], atol=1e-9)  # touch-down continuous
    np.testing.assert_allclose(dz[[0, 1, 3]], 0.0, atol=1e-12)


def test_joint_targets_reach_the_planned_feet(robot):
    g = trot()
    planner = KinematicTrot(g, robot)
    t = np.arange(0, 1.0, 0.008)
    q = planner.joint_targets(t, np.ones_like(t))
    assert q.shape == (t.size, 12)
    want = horizontal_to_body(planner.feet_horizontal(t, np.ones_like(t)), planner.pose)
    np.testing.assert_allclose(body_fk(robot, q), want, atol=1e-9)


def test_infeasible_gait_is_refused_with_reason(robot):
    low = dataclasses.replace(trot(), posture=Posture(front_height=62.0))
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
