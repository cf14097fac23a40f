import dataclasses

import mujoco
import numpy as np

from zmpgait.gait.kinematic import KinematicTrot
from zmpgait.gait.params import Posture
from zmpgait.gait.presets import trot
from zmpgait.robot.ers7 import JOINTS, LEGS, leg_side
from zmpgait.robot.mjcf import ACTUATOR_NAMES, robot_mjcf, to_xml
from zmpgait.sim.trial import TrialConfig
from zmpgait.sim.world import build_model


def test_robot_alone_and_scene_compile(robot):
    alone = mujoco.MjModel.from_xml_string(to_xml(robot_mjcf(robot)))
    assert alone.nu == 12
    scene = build_model(robot)
    assert scene.nu == 12 and scene.nq == 19
    assert [scene.actuator(i).name for i in range(12)] == list(ACTUATOR_NAMES)


def test_each_joint_type_gets_its_own_no_load_speed(robot):
    """speed_ratio sets J2 and J3 apart from J1: each joint's back-EMF damping is
    the stall torque over its own no-load speed, in the compiled model and in a
    randomised one; a ratio that is not a speed is refused."""
    import pytest

    from zmpgait.errors import ParameterError
    from zmpgait.sim.randomize import RandomizationConfig, apply, draw

    ratio = (1.0, 1.0853, 2.5)
    r = dataclasses.replace(robot, servo=dataclasses.replace(robot.servo, speed_ratio=ratio))
    s = r.servo
    cfg = RandomizationConfig(servo_band=0.1)
    m0 = build_model(r)
    from zmpgait.sim.randomize import robot_bodies

    for m in (m0, apply(m0, draw(cfg, 3, len(robot_bodies(m0)), m0.nu), cfg, s)):
        for leg in LEGS:
            d = [m.dof_damping[m.jnt_dofadr[m.joint(f"{leg}_{n}").id]] for n in JOINTS]
            np.testing.assert_allclose(d[1] / d[0], 1 / ratio[1], rtol=1e-9)
            np.testing.assert_allclose(d[2] / d[0], 1 / ratio[2], rtol=1e-9)
    m = build_model(r)
    np.testing.assert_allclose(m.dof_damping[m.jnt_dofadr[m.joint("lf_j3").id]],
                               s.stall_torque / (s.no_load_speed * 2.5), rtol=1e-11)  # 12 digits
    for bad in ((1.0, 0.0, 1.0), (1.0, float("nan"), 1.0), (1.0, 1.0)):
        with pytest.raises(ParameterError, match=r"servo\.speed_ratio"):
            dataclasses.replace(robot.servo, speed_ratio=bad)


def test_constants_match_compiled_model(robot):
    m = build_model(robot)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(m.body_subtreemass[m.body("trunk").id], robot.total_mass)
    assert abs(robot.total_mass - 1.6) < 0.05  # ERS-7 ~1.6 kg with battery
    assert round(robot.motion_frame / m.opt.timestep) * m.opt.timestep == robot.motion_frame
    for leg in LEGS:
        geom = robot.leg(leg)
        hip = np.array(geom.hip) * [1, leg_side(leg), 1]
        np.testing.assert_allclose(m.body(f"{leg}_rotator").pos, hip)
        s = robot.servo
        for j, name in enumerate(JOINTS):
            jid = m.joint(f"{leg}_{name}").id
            np.testing.assert_allclose(m.jnt_range[jid], geom.limits.as_tuple()[j])
            # back-EMF damping = stall torque / no-load speed (the DC motor's line),
            # written to the MJCF with 12 significant digits
            np.testing.assert_allclose(m.dof_damping[m.jnt_dofadr[jid]],
                                       s.stall_torque / s.no_load_speed, rtol=1e-11)
            assert m.dof_armature[m.jnt_dofadr[jid]] == s.armature
            a = m.actuator(f"{leg}_{name}")
            # kp = stall torque x gain scale x Sony's P; kv = the same with D T_s
            p_gain, _, d_gain = s.pid_gains[j]
            np.testing.assert_allclose(a.gainprm[0], s.stall_torque * s.gain_scale * p_gain,
                                       rtol=1e-12)
            np.testing.assert_allclose(-a.biasprm[2], s.stall_torque * s.gain_scale * d_gain
                                       * s.servo_period, rtol=1e-12)
            np.testing.assert_allclose(a.forcerange, [-s.stall_torque, s.stall_torque])
            np.testing.assert_allclose(a.ctrlrange, geom.limits.as_tuple()[j])
        assert m.geom(f"{leg}_paw").size[0] == robot.contact.paw_radius
        assert m.geom_condim[m.geom(f"{leg}_paw").id] == 6
    # Sony's gains as Tekkotsu decodes them: J1/J3 28/4, 8/16384, 1/2; J2 20/4
    assert robot.servo.pid_gains[0] == (7.0, 8 / 16384, 0.5)
    assert robot.servo.pid_gains[1] == (5.0, 4 / 16384, 0.5)
    # the left-out integral term acts over tens of seconds
    assert robot.servo.integral_time(0) > 20.0
    assert m.geom("lf_forearm").type == mujoco.mjtGeom.mjGEOM_ELLIPSOID
    assert m.geom("lf_forearm").contype != 0 and m.geom("lh_shin").contype != 0
    for name in ("body_accel", "body_gyro", "head_gyro", "trunk_pos", "trunk_quat",
                 "lf_contact"):
        assert m.sensor(name).id >= 0


def test_random_bounded_controls_raise_no_warning(robot):
    m = build_model(robot)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    lo, hi = m.actuator_ctrlrange.T
    d.qpos[2] = 0.2
    n_frames = int(10.0 / robot.motion_frame)
    n_sub = round(robot.motion_frame / m.opt.timestep)
    target = rng.uniform(lo, hi)
    for k in range(n_frames):
        if k % 25 == 0:  # a new random posture every 0.2 s
            target = rng.uniform(lo, hi)
        d.ctrl[:] = target
        mujoco.mj_step(m, d, n_sub)
    assert d.time > 9.99
    assert all(w.number == 0 for w in d.warning), [w.number for w in d.warning]
    assert np.isfinite(d.qpos).all()


def test_standing_pose_holds_height(sim):
    # a high stand, where the paw pads carry the legs (no forearm rest)
    gait = dataclasses.replace(trot(), posture=Posture(front_height=120.0, rear_height=125.0,
                                                       fore_x=10.0, hind_x=-10.0))

    class Stand(KinematicTrot):
        def joint_targets(self, t, amplitude):
            return super().joint_targets(t, np.zeros_like(amplitude))

    planner = Stand(gait, sim.robot)
    trace = sim.run_one(planner, TrialConfig(settle=0.5, ramp=0.0, duration=5.0))
    z = trace.trunk_pos[trace.t >= 0.5, 2]
    assert np.ptp(z) < 0.005
    assert abs(z.mean() - planner.pose.height) < 0.005
    assert trace.contact[trace.t >= 0.5].all()
    # weight carried by the four legs
    total = trace.contact_force[-1, :, 2].sum()
    np.testing.assert_allclose(total, sim.robot.total_mass * 9.81, rtol=0.01)
