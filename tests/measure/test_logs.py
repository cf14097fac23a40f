"""A robot's raw logs (measure/logs.py): measured by the simulation's own functions,
and refused field by field where they cannot be."""

import numpy as np
import pytest

from zmpgait.errors import ParameterError
from zmpgait.gait.planners import make_planner
from zmpgait.gait.presets import preset
from zmpgait.measure.logs import logs_from_dict, logs_of_trace, terms_of_logs
from zmpgait.measure.metrics import MetricsConfig, measure
from zmpgait.sim.trial import Simulator, TrialConfig


@pytest.fixture(scope="module")
def trial():
    g = preset("zmp-trot")
    with Simulator(nthread=0) as sim:
        tr = sim.run_one(make_planner(g, sim.robot), TrialConfig(duration=3.0, seed=4))
        return g, tr, measure(tr, g.timing.period, MetricsConfig(), sim.robot)


def test_a_trials_logs_give_its_own_terms(trial):
    g, tr, m = trial
    import json

    d = json.loads(json.dumps(logs_of_trace(tr)))  # through JSON, as the protocol sends them
    t = terms_of_logs(logs_from_dict(d), g.timing.period, MetricsConfig())
    assert t == {"speed_mm_s": m.speed_mm_s,
                 "direction_deviation_deg": m.direction_deviation_deg,
                 "accel_change": m.accel_change, "frame_loss": m.frame_loss}


@pytest.mark.parametrize(("change", "message"), [
    ({"accel": [[1.0, 2.0]]}, "logs.accel: allowed: a list of at least two rows of 3 numbers"),
    ({"t_s": "x"}, "logs.t_s: allowed: a list of at least two numbers"),
    ({"cam_pose": [[0.0, 0.0, np.nan]] * 3}, "all finite"),
    ({"heading_rad": None}, "logs.heading_rad = None; allowed: a finite number"),
    ({"drop": "head_gyro"}, "logs.head_gyro: allowed"),
])
def test_logs_that_cannot_be_measured_are_refused(trial, change, message):
    d = logs_of_trace(trial[1])
    if "drop" in change:
        del d[change["drop"]]
    else:
        d.update(change)
    with pytest.raises(ParameterError, match=message.replace("[", r"\[").replace("(", r"\(")):
        logs_from_dict(d)


def test_frames_and_poses_must_match_their_times(trial):
    d = logs_of_trace(trial[1])
    d["accel"] = d["accel"][:-1]
    with pytest.raises(ParameterError, match="allowed: one row each per motion frame"):
        logs_from_dict(d)
    d = logs_of_trace(trial[1])
    d["cam_t_s"] = d["cam_t_s"][::-1]
    with pytest.raises(ParameterError, match="cam_t_s must increase"):
        logs_from_dict(d)
