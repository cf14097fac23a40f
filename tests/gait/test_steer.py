"""The heading controller that walks at a beacon."""

import math

import pytest
from typer.testing import CliRunner

from zmpgait.cli import app
from zmpgait.errors import ParameterError
from zmpgait.experiments.walk import run_walk
from zmpgait.gait.presets import preset
from zmpgait.gait.steer import Beacon
from zmpgait.measure.metrics import MetricsConfig
from zmpgait.sim.trial import TrialConfig

runner = CliRunner()


def test_the_command_turns_towards_the_beacon_within_its_limits():
    b = Beacon(distance_m=5.0, gain=1.0, max_turn_deg_s=30.0, max_change_deg_s=10.0)
    # left of the line, facing ahead: the beacon is to the right (clockwise, negative)
    want = math.degrees(math.atan2(-0.1, 5.0))
    assert b.command(0.0, 0.1, 0.0, 0.0) == pytest.approx(want)
    # facing 20 degrees left of it: turn right, by at most 10 deg/s more per cycle
    assert b.command(0.0, 0.0, math.radians(20.0), 0.0) == pytest.approx(-10.0)
    assert b.command(0.0, 0.0, math.radians(20.0), -15.0) == pytest.approx(-20.0)
    # never more than the largest rate, and the error wraps around
    assert b.command(0.0, 0.0, math.radians(170.0), -30.0) == pytest.approx(-30.0)
    assert b.command(0.0, 0.0, math.radians(-179.0), 0.0) == pytest.approx(10.0)
    with pytest.raises(ParameterError, match=r"beacon\.gain = -1; allowed"):
        Beacon(gain=-1)


def test_a_veering_walk_steered_at_the_beacon_goes_straight():
    # the Normal walk commanded to veer 4 degrees per cycle: open loop it curves
    g = preset("runswift-normal-f50").replace(**{"locus.turn_step": 4.0})
    trial = TrialConfig(duration=6.0)
    cfg = MetricsConfig(cop_support=False)
    open_loop = run_walk(g, trial=trial, metrics=cfg).metrics
    steered = run_walk(g, trial=trial, metrics=cfg, beacon=Beacon()).metrics
    assert open_loop.direction_deviation_deg > 15.0 and open_loop.turn_rate_deg_s > 5.0
    assert steered.direction_deviation_deg < 0.25 * open_loop.direction_deviation_deg
    assert abs(steered.turn_rate_deg_s) < 0.5 * open_loop.turn_rate_deg_s
    # steered, the speed towards the beacon is nearly the path speed
    assert steered.speed_mm_s == pytest.approx(steered.path_speed_mm_s, rel=0.03)
    assert open_loop.speed_mm_s < 0.9 * open_loop.path_speed_mm_s


def test_walk_beacon_flag(tmp_path):
    r = runner.invoke(app, ["walk", "--preset", "runswift-pg31", "--duration", "3",
                            "--beacon", "5", "--json"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["walk", "--preset", "runswift-pg31", "--beacon", "0.1"])
    assert r.exit_code == 2 and "beacon.distance_m = 0.1; allowed" in r.output
