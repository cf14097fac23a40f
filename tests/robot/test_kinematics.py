import mujoco
import numpy as np
import pytest

from zmpgait.robot.ers7 import LEGS, leg_side
from zmpgait.robot.kinematics import (
    UnreachableError,
    body_fk,
    body_ik,
    knee_fk,
    leg_fk,
    leg_ik,
    solve_body_ik,
)
from zmpgait.sim.world import build_model


def _random_normal_bend(geom, rng, n):
    """Random joint angles inside the limits, on the normal-bend IK branch."""
    lim = np.array(geom.limits.as_tuple())
    q = rng.uniform(lim[:, 0], lim[:, 1], size=(n, 3))
    # Keep J2 small enough that the shank stays below the hip (IK branch) and
    # the knee beyond straight (normal bend, > ~20 deg covers both legs).
    q[:, 1] = rng.uniform(-10, 60, n) * np.pi / 180
    q[:, 2] = rng.uniform(25, 120, n) * np.pi / 180
    q[:, 0] = rng.uniform(-60, 60, n) * np.pi / 180
    return q


@pytest.mark.parametrize("which", ["fore", "hind"])
def test_ik_then_fk_returns_target(robot, which):
    geom = getattr(robot, which)
    rng = np.random.default_rng(1)
    q = _random_normal_bend(geom, rng, 2000)
    target = leg_fk(geom, q)
    res = leg_ik(geom, target)
    assert res.reachable.all()
    np.testing.assert_allclose(leg_fk(geom, res.q), target, atol=1e-6, rtol=0)
    np.testing.assert_allclose(res.q, q, atol=1e-8)


def test_body_ik_roundtrip_all_legs(robot):
    rng = np.random.default_rng(2)
    q = np.concatenate([_random_normal_bend(robot.leg(leg), rng, 300) for leg in LEGS], axis=1)
    feet = body_fk(robot, q)
    assert feet.shape == (300, 4, 3)
    # left and right legs are mirror images: equal angles give mirrored feet
    qm = q.copy()
    qm[:, 3:6], qm[:, 9:12] = q[:, 0:3], q[:, 6:9]
    fm = body_fk(robot, qm)
    np.testing.assert_allclose(fm[:, 1], feet[:, 0] * [1, -1, 1], atol=1e-12)
    q_back = solve_body_ik(robot, feet)
    np.testing.assert_allclose(body_fk(robot, q_back), feet, atol=1e-6, rtol=0)


def test_fk_agrees_with_compiled_model(robot):
    model = build_model(robot)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    lo, hi = model.jnt_range[1:, 0], model.jnt_range[1:, 1]
    for _ in range(50):
        q = rng.uniform(lo, hi)
        data.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
        data.qpos[7:] = q
        mujoco.mj_kinematics(model, data)
        feet = body_fk(robot, q)
        for i, leg in enumerate(LEGS):
            paw = data.site(f"{leg}_paw").xpos
            knee = data.site(f"{leg}_knee").xpos
            np.testing.assert_allclose(paw, feet[i], atol=1e-9)
            hip = np.array(robot.leg(leg).hip) * [1, leg_side(leg), 1]
            k = knee_fk(robot.leg(leg), q[3 * i:3 * i + 3]) * [1, leg_side(leg), 1]
            np.testing.assert_allclose(knee, hip + k, atol=1e-9)


def test_out_of_workspace_is_reported_not_clipped(robot):
    far = np.array([[0.0, 0.0, -0.30], [0.0, 0.0, -0.003]])  # too long, too short
    res = leg_ik(robot.fore, far)
    assert not res.in_workspace.any()
    assert not res.reachable.any()
    assert np.isnan(res.q).all()


def test_joint_limit_violation_is_reported(robot):
    # Leg pointing straight back at the hip's height needs J1 beyond its limit
    # for a hind leg (positive J1 swings it backward, limit 115 deg).
    geom = robot.hind
    q = np.array([130, 0, 60]) * np.pi / 180  # J1 outside [-130, 115]
    target = leg_fk(geom, q)
    res = leg_ik(geom, target)
    assert res.in_workspace
    assert not res.reachable


def test_solve_body_ik_names_leg_and_reason(robot):
    feet = body_fk(robot, np.tile(np.radians([0, 5, 60]), 4))[None].repeat(3, axis=0)
    feet[2, 3] = [0.0, -0.06, -0.4]  # rh far below the body at sample 2
    with pytest.raises(UnreachableError, match=r"leg rh at sample \(2,\).*workspace"):
        solve_body_ik(robot, feet)
    assert body_ik(robot, feet).reachable.sum() == 11
