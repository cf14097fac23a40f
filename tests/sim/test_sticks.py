"""Loose and fixed sticks: physics invariants (mass, rest, motion) and the
simulator's handling of the sticks' free joints."""

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from zmpgait.gait.planners import make_planner
from zmpgait.gait.presets import trot
from zmpgait.sim.terrain import PARK_X, WOOD_DENSITY, StickField, stick_layout
from zmpgait.sim.trial import Simulator, TrialConfig
from zmpgait.sim.world import World, build_model

LOOSE = StickField(extent=400.0, loose=True)
ROBOT_NQ = 7 + 12


def _stick_ids(model, n):
    return [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"stick{i}") for i in range(n)]


def test_a_loose_stick_weighs_its_wood():
    model = build_model(world=World(sticks=LOOSE, terrain_seed=4))
    layout = stick_layout(LOOSE, 4)
    assert model.nq == ROBOT_NQ + 7 * LOOSE.max_sticks
    for b, (_, _, _, r, half) in zip(_stick_ids(model, LOOSE.max_sticks), layout, strict=True):
        assert model.body_mass[b] == pytest.approx(WOOD_DENSITY * math.pi * r * r * 2 * half,
                                                   rel=1e-9)
    assert LOOSE.density == 500.0


@pytest.mark.parametrize("sleep", [True, False])
def test_a_loose_stick_left_alone_stays_at_rest_on_the_carpet(sleep):
    model = build_model(world=World(sticks=LOOSE, terrain_seed=4))
    if not sleep:  # the contact itself holds it, not the sleeping
        model.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    data.qpos[2] = 0.5  # the robot stands aside (drops in place at x = 0, far from the field)
    start = data.qpos[ROBOT_NQ:].reshape(-1, 7).copy()
    layout = stick_layout(LOOSE, 4)
    used = layout[:, 0] != PARK_X
    np.testing.assert_allclose(start[used, 2], layout[used, 3], rtol=0, atol=1e-12)  # z = r
    for _ in range(round(2.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    end = data.qpos[ROBOT_NQ:].reshape(-1, 7)
    shift = np.abs(end[:, :3] - start[:, :3])
    assert shift[used, :2].max() < 1e-6  # no drift: under a micrometre in 2 s
    assert shift[used, 2].max() < 1e-5  # settles into the contact by micrometres
    assert np.abs(end[used, 3:] - start[used, 3:]).max() < 1e-5  # no turn
    assert np.array_equal(end[~used], start[~used])  # parked sticks float still
    assert np.abs(data.qvel[ROBOT_NQ - 1:]).max() < 1e-4


def _walk_over(field, seed=4, duration=4.0):
    world = World(sticks=field, terrain_seed=seed)
    cfg = TrialConfig(duration=duration)
    with Simulator(world=dataclasses.replace(world, terrain_seed=0), nthread=0) as sim:
        ends = [None]
        trace = sim.run([make_planner(trot(), sim.robot)], cfg, [seed], worlds=[world],
                        last_qpos=ends)[0]
        model = sim._model_of(world)
        x0 = sim.initial_state(make_planner(trot(), sim.robot),
                               sim.controls(make_planner(trot(), sim.robot), cfg)[0], cfg,
                               seed, model)
    return trace, ends[0], model, x0


def test_loose_sticks_move_when_walked_over_and_fixed_ones_never():
    trace, end, model, x0 = _walk_over(LOOSE)
    assert trace.qpos.shape[1] == ROBOT_NQ and trace.trunk_pos[-1, 0] > LOOSE.end * 1e-3
    layout = stick_layout(LOOSE, 4)
    used = layout[:, 0] != PARK_X
    # the initial state holds the trial's own layout (not the simulator's seed 0)
    q0 = x0[1:1 + model.nq]
    np.testing.assert_array_equal(q0[ROBOT_NQ:], model.qpos0[ROBOT_NQ:])
    np.testing.assert_allclose(q0[ROBOT_NQ:].reshape(-1, 7)[used, :2], layout[used, :2],
                               atol=1e-12)
    shift = np.linalg.norm(end[ROBOT_NQ:].reshape(-1, 7)[:, :2] - layout[:, :2], axis=1)
    assert shift[used].max() > 0.005  # some stick was kicked or rolled by > 5 mm
    assert np.all(shift[~used] == 0.0)  # parked ones never

    fixed = dataclasses.replace(LOOSE, loose=False)
    trace, end, model, _ = _walk_over(fixed)
    assert model.nq == ROBOT_NQ and end.shape == (ROBOT_NQ,)  # no stick has a joint
    data = mujoco.MjData(model)
    data.qpos[:] = end
    mujoco.mj_kinematics(model, data)
    for i, (x, y, _, r, _) in enumerate(stick_layout(fixed, 4)):
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"stick{i}")
        assert model.geom_bodyid[g] == 0  # the world body
        np.testing.assert_allclose(data.geom_xpos[g], (x, y, r), rtol=0, atol=1e-12)


def test_a_loose_field_in_a_batch_equals_its_own_simulator():
    world = World(sticks=LOOSE, terrain_seed=5)
    cfg = TrialConfig(duration=2.0)
    with Simulator(world=dataclasses.replace(world, terrain_seed=1), nthread=0) as sim:
        batch = sim.run([make_planner(trot(), sim.robot)], cfg, [0], worlds=[world])[0]
    with Simulator(world=world, nthread=0) as own:
        alone = own.run_one(make_planner(trot(), own.robot), cfg)
    assert np.array_equal(batch.qpos, alone.qpos)
    # a trial does not inherit the sleep state of the trial before it
    with Simulator(world=world, nthread=0, chunk=3) as sim:
        other = dataclasses.replace(world, terrain_seed=2)
        runs = sim.run([make_planner(trot(), sim.robot) for _ in range(3)], cfg, [0, 0, 0],
                       worlds=[other, world, world])
    assert np.array_equal(runs[1].qpos, alone.qpos) and np.array_equal(runs[2].qpos, alone.qpos)
    with Simulator(world=World(sticks=dataclasses.replace(LOOSE, loose=False)),
                   nthread=0) as fixed, pytest.raises(ValueError, match="same max_sticks"):
        fixed.run([make_planner(trot(), fixed.robot)], cfg, [0], worlds=[world])
