"""The fast paths of the trial pipeline give bit-identical results to the
straightforward computations they replace."""

import numpy as np

from zmpgait.robot.ers7 import LEGS, ers7
from zmpgait.robot.kinematics import body_fk, legs_fk
from zmpgait.sim.trace import SensorLayout


def test_legs_fk_is_body_fk_of_those_legs_exactly():
    robot = ers7()
    rng = np.random.default_rng(3)
    q = rng.uniform(-1.5, 1.5, (500, 12))
    full = body_fk(robot, q)
    for legs in ([0, 1], [2], [3, 0], [0, 1, 2, 3]):
        sub = legs_fk(robot, q.reshape(-1, 4, 3)[:, legs], np.array(legs))
        assert np.array_equal(sub, full[:, legs])


def test_take_legs_matches_stacking_the_sensors():
    rng = np.random.default_rng(4)
    adjacent = {f"{leg}_contact": slice(2 + 7 * i, 9 + 7 * i) for i, leg in enumerate(LEGS)}
    shuffled = {f"{leg}_contact": slice(2 + 7 * i, 9 + 7 * i)
                for i, leg in enumerate(reversed(LEGS))}
    data = rng.normal(size=(50, 40))
    for slices in (adjacent, shuffled):
        layout = SensorLayout(slices)
        want = np.stack([layout.take(data, f"{leg}_contact") for leg in LEGS], axis=1)
        got = layout.take_legs(data, "contact")
        assert got.shape == want.shape and np.array_equal(got, want)
