import dataclasses

import numpy as np
import pytest

from zmpgait.gait.kinematic import KinematicTrot
from zmpgait.gait.params import Posture
from zmpgait.gait.presets import trot
from zmpgait.measure.metrics import measure
from zmpgait.robot.ers7 import ers7
from zmpgait.sim.trial import Simulator, TrialConfig, TrialFailure, amplitude_envelope
from zmpgait.sim.world import World


@pytest.fixture(scope="module")
def default_walk(sim):
    g = trot()
    tr = sim.run_one(KinematicTrot(g, sim.robot), TrialConfig(duration=10.0))
    return g, tr, measure(tr, g.timing.period)


def test_default_trot_walks(default_walk):
    _, tr, m = default_walk
    assert not m.fell and not m.diverged and m.fitness.valid
    assert 200 < m.speed_mm_s < 450
    assert m.direction_deviation_deg < 10
    assert tr.up_z.min() > 0.9


def test_trace_sampling(default_walk, sim):
    _g, tr, _ = default_walk
    cfg = TrialConfig(duration=10.0)
    n = round(cfg.total / 0.008)
    assert tr.t.shape == (n,) and tr.accel.shape == (n, 3) and tr.qpos.shape == (n, 19)
    np.testing.assert_allclose(np.diff(tr.t), 0.008)
    np.testing.assert_allclose(np.diff(tr.cam_t), 1 / 30)
    assert tr.contact.dtype == bool
    # trot: a diagonal pair is on the ground together most of the walk
    walk = tr.t > tr.walk_start
    lf_rh = (tr.contact[walk, 0] == tr.contact[walk, 3]).mean()
    assert lf_rh > 0.8


def test_same_seed_same_trace_exactly(sim):
    g = trot()
    cfg = TrialConfig(duration=2.0, camera_noise_mm=2.0, seed=7)
    a = sim.run_one(KinematicTrot(g, sim.robot), cfg)
    b = sim.run_one(KinematicTrot(g, sim.robot), cfg)
    c = sim.run_one(KinematicTrot(g, sim.robot), dataclasses.replace(cfg, seed=8))
    assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.cam_pose, b.cam_pose)
    assert np.array_equal(a.qpos, c.qpos) and not np.array_equal(a.cam_pose, c.cam_pose)


def test_threaded_batch_equals_serial(sim):
    gaits = [trot().with_speed(v) for v in (150.0, 250.0, 350.0)]
    cfg = TrialConfig(duration=2.0)
    with Simulator(nthread=2, chunk=2) as threaded:
        batch = threaded.run([KinematicTrot(g, threaded.robot) for g in gaits], cfg)
    for g, b in zip(gaits, batch, strict=True):
        s = sim.run_one(KinematicTrot(g, sim.robot), cfg)
        assert np.array_equal(s.qpos, b.qpos)
        assert np.array_equal(s.accel, b.accel)


def test_infeasible_gait_becomes_a_failure_not_a_crash(sim):
    bad = dataclasses.replace(trot(), posture=Posture(front_height=62.0, fore_x=0.0))
    out = sim.run([KinematicTrot(bad, sim.robot), KinematicTrot(trot(), sim.robot)],
                  TrialConfig(duration=1.0))
    assert isinstance(out[0], TrialFailure) and "infeasible" in out[0].reason
    assert not isinstance(out[1], TrialFailure)


def test_unstable_simulation_is_detected_and_invalid(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs the warning to MUJOCO_LOG.TXT
    # A servo far too stiff for the step: the simulation blows up.
    robot = dataclasses.replace(ers7(), servo=dataclasses.replace(
        ers7().servo, gain_scale=1e6, stall_torque=1e6, no_load_speed=1e9, armature=0.0,
        frictionloss=0.0))
    with Simulator(robot=robot, world=World(timestep=0.008), nthread=0) as s:
        g = trot()
        tr = s.run_one(KinematicTrot(g, s.robot), TrialConfig(duration=2.0))
    assert tr.diverged_at is not None
    m = measure(tr, g.timing.period)
    assert not m.fitness.valid and "unstable" in m.fitness.reason


def test_envelope_ramps_linearly():
    cfg = TrialConfig(settle=0.5, ramp=1.0, duration=1.0)
    amp = amplitude_envelope(np.array([0.0, 0.5, 1.0, 1.5, 2.0]), cfg)
    np.testing.assert_allclose(amp, [0, 0, 0.5, 1, 1])


def test_flat_world_drops_islands_and_midphase_without_changing_a_trial():
    """The flat carpet's model turns off the island decomposition and the
    midphase (a step's saving, zmpgait bench); every trial stays bit-identical
    to the same model with both on, for the gaits of both planners, straight
    and turning, from perturbed starts."""
    import mujoco

    from zmpgait.gait.planners import make_planner
    from zmpgait.gait.presets import preset
    from zmpgait.sim.terrain import StickField

    off = mujoco.mjtDisableBit.mjDSBL_ISLAND | mujoco.mjtDisableBit.mjDSBL_MIDPHASE
    cfg = TrialConfig(duration=2.0, start_yaw_deg=2.0, start_joint_deg=1.0)
    gaits = [preset(n) for n in ("zmp-trot", "trot", "runswift-fastforward-f82")]
    with Simulator(nthread=0) as fast, Simulator(nthread=0) as full:
        assert fast.model.opt.disableflags & off == off
        full.model.opt.disableflags &= ~off
        for g in [*gaits, trot().with_command(turn_deg_s=20.0)]:
            a = fast.run_one(make_planner(g, fast.robot), cfg)
            b = full.run_one(make_planner(g, full.robot), cfg)
            assert type(a) is type(b)
            if isinstance(a, TrialFailure):
                continue
            for f in dataclasses.fields(a):
                x, y = getattr(a, f.name), getattr(b, f.name)
                if isinstance(x, np.ndarray):
                    assert np.array_equal(x, y), (g.name, f.name)
    # stick worlds keep both: loose sticks sleep, which needs islands
    sticks = Simulator(nthread=0, world=World(sticks=StickField(loose=True)))
    assert sticks.model.opt.disableflags & off == 0
    sticks.close()
