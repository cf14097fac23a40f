import dataclasses
import math

import numpy as np
import pytest

from zmpgait.measure.metrics import FitnessWeights, MetricsConfig, measure
from zmpgait.sim.trace import Trace


def synthetic(v=0.3, angle_deg=0.0, accel=None, head_speed=0.0, z=0.11, total=6.0,
              walk_start=1.0, tilt_deg=0.0):
    """A straight walk at speed v [m/s] along angle_deg, sampled like a real trace."""
    t = np.arange(1, round(total / 0.008) + 1) * 0.008
    n = t.size
    a = math.radians(angle_deg)
    moving = np.clip(t - walk_start, 0, None)
    pos = np.column_stack([v * moving * math.cos(a), v * moving * math.sin(a), np.full(n, z)])
    half = math.radians(tilt_deg) / 2
    quat = np.tile([math.cos(half), math.sin(half), 0.0, 0.0], (n, 1))
    cam_t = np.arange(0, total, 1 / 30)
    cm = np.clip(cam_t - walk_start, 0, None)
    cam = np.column_stack([v * cm * math.cos(a), v * cm * math.sin(a), np.zeros_like(cam_t)])
    head = np.zeros((n, 3))
    head[:, 2] = head_speed  # yaw of the camera: across its optical axis (x)
    return Trace(
        t=t, accel=np.zeros((n, 3)) if accel is None else accel, gyro=np.zeros((n, 3)),
        head_gyro=head, trunk_pos=pos, trunk_quat=quat, com=pos, contact=np.ones((n, 4), bool),
        contact_force=np.zeros((n, 4, 3)), contact_pos=np.zeros((n, 4, 3)),
        qpos=np.zeros((n, 19)), ctrl=np.zeros((n, 12)), ramp_start=0.0,
        walk_start=walk_start, cam_t=cam_t, cam_pose=cam, diverged_at=None, frame=0.008,
    )


def test_speed_and_direction_of_a_straight_line():
    m = measure(synthetic(v=0.3, angle_deg=0.0), period=0.4)
    assert m.speed_mm_s == pytest.approx(300.0, rel=1e-9)
    assert m.direction_deviation_deg == pytest.approx(0.0, abs=1e-9)
    m = measure(synthetic(v=0.3, angle_deg=20.0), period=0.4)
    assert m.speed_mm_s == pytest.approx(300.0 * math.cos(math.radians(20)), rel=1e-9)
    assert m.direction_deviation_deg == pytest.approx(20.0, rel=1e-9)
    # the path speed does not care where the walk heads
    assert m.path_speed_mm_s == pytest.approx(300.0, rel=1e-9)


def test_joint_speeds_of_a_constant_rate_ramp():
    tr = synthetic()
    q = tr.qpos.copy()
    rates = np.array([1.0, 2.0, 6.0])  # [rad/s] J1, J2, J3 of every leg
    q[:, 7:] = np.outer(tr.t, np.tile(rates, 4))
    ctrl = np.outer(tr.t, np.tile(2 * rates, 4))
    m = measure(dataclasses.replace(tr, qpos=q, ctrl=ctrl), 0.4)
    for k, j in enumerate(("j1", "j2", "j3")):
        assert m.peak_joint_speed_rad_s[j] == pytest.approx(rates[k], rel=1e-9)
        assert m.peak_command_speed_rad_s[j] == pytest.approx(2 * rates[k], rel=1e-9)
    # Sony recommends 4.87 / 5.28 / 5.28 rad/s: only J3 is above, always
    assert m.joint_speed_over_limit_fraction == {"j1": 0.0, "j2": 0.0, "j3": 1.0}


def test_accel_change_of_a_square_wave():
    tr = synthetic()
    acc = np.zeros((tr.t.size, 3))
    acc[::2, 2] = 1.0  # alternates 1, 0 every frame: |Δa| = 1 m/s² per reading
    tr = synthetic(accel=acc)
    m = measure(tr, period=0.4)
    assert m.accel_change == pytest.approx(1.0, rel=1e-9)
    assert m.fitness.terms["accel_change"].unit == "m/s^2/reading"


def test_frame_loss_counts_blurred_frames_as_a_rate():
    assert measure(synthetic(head_speed=0.1), 0.4).frame_loss == 0.0
    assert measure(synthetic(head_speed=5.0), 0.4).frame_loss == 1.0
    cfg = MetricsConfig(blur_threshold=6.0)
    assert measure(synthetic(head_speed=5.0), 0.4, cfg).frame_loss == 0.0


def test_blur_threshold_is_the_cameras_tolerance_over_exposure_and_focal_length():
    from zmpgait.measure.metrics import image_rotation_rate
    from zmpgait.robot.sensors import HEAD_CAMERA as cam

    # 208 px over 56.9°: f = 104 / tan(28.45°) px per radian
    assert cam.focal_px == pytest.approx(104.0 / math.tan(math.radians(28.45)), rel=1e-12)
    th = MetricsConfig().blur_threshold
    assert th == pytest.approx(cam.blur_tolerance_px / (cam.exposure * cam.focal_px))
    # a frame just slower than the threshold keeps its image; just faster loses it
    assert measure(synthetic(head_speed=0.99 * th), 0.4).frame_loss == 0.0
    assert measure(synthetic(head_speed=1.01 * th), 0.4).frame_loss == 1.0
    # roll about the optical axis moves the side edges by W/2 px per radian, not f
    w = np.array([[0.0, 3.0, 4.0], [2.0, 0.0, 0.0]])
    want = [5.0, 2.0 * 104.0 / cam.focal_px]
    np.testing.assert_allclose(image_rotation_rate(w), want, rtol=1e-12)


def test_a_curving_walk_is_not_straight():
    ok = measure(synthetic(v=0.25, angle_deg=9.0), 0.4)
    assert ok.fitness.valid
    bent = measure(synthetic(v=0.25, angle_deg=12.0), 0.4)
    assert not bent.fitness.valid and "not straight" in bent.fitness.reason
    assert "12.0°" in bent.fitness.reason
    off = MetricsConfig(max_direction_deviation_deg=180.0)
    assert measure(synthetic(v=0.25, angle_deg=12.0), 0.4, off).fitness.valid


def test_fitness_is_the_weighted_sum_of_its_terms():
    acc = np.zeros((750, 3))
    acc[::2, 0] = 0.5
    w = FitnessWeights(speed=1.0, direction=2.0, accel_change=0.5, frame_loss=3.0)
    m = measure(synthetic(v=0.25, angle_deg=8, accel=acc, head_speed=3.0), 0.4,
                MetricsConfig(weights=w))
    assert m.fitness.valid
    want = (m.speed_mm_s - 2.0 * m.direction_deviation_deg - 0.5 * m.accel_change
            - 3.0 * m.frame_loss)
    assert m.fitness.total == pytest.approx(want, rel=1e-12)
    assert sum(t.contribution for t in m.fitness.terms.values()) == pytest.approx(want)
    assert m.fitness.terms["frame_loss"].value == 1.0


def test_falls_make_the_trial_invalid():
    low = measure(synthetic(z=0.03), 0.4)
    assert low.fell and not low.fitness.valid and "fell" in low.fitness.reason
    assert math.isinf(low.fitness.total)
    tipped = measure(synthetic(tilt_deg=80), 0.4)
    assert tipped.fell and tipped.fall_time == pytest.approx(0.008)
    upright = measure(synthetic(tilt_deg=30), 0.4)
    assert not upright.fell
