"""zmpgait sway-mode (experiments/sway.py): the mode from K, and an identification
whose mode walks the ZMP trot as its best grid point did."""

import cmath
import math

import pytest
from typer.testing import CliRunner

from zmpgait.cli import app
from zmpgait.errors import ParameterError
from zmpgait.experiments.sway import identify_sway_mode, mode_of
from zmpgait.experiments.walk import run_walk


@pytest.mark.parametrize("k", [cmath.rect(1.0, math.radians(80)), complex(-0.5, 2.0),
                               complex(0.9, 0.05)])
def test_the_mode_of_k_has_k_for_its_inverse(k):
    omega = 2 * math.pi / 0.4
    assert mode_of(k, omega).inverse(omega) == pytest.approx(k, rel=1e-12)


@pytest.mark.parametrize("k", [complex(1.0, 0.5), complex(0.5, 0.0), complex(0.2, -1.0)])
def test_a_k_that_no_damped_mode_inverts_is_refused(k):
    with pytest.raises(ParameterError, match="inverse of no damped mode"):
        mode_of(k, 15.0)


@pytest.mark.e2e
def test_the_identified_mode_walks_the_plan_within_two_frames(sim):
    ident = identify_sway_mode(sim=sim)
    best = ident.best
    assert abs(best.lag_ms) <= 16.0 and 0.85 <= best.gain <= 1.15
    assert best.lead_deg < 90.0 and ident.mode.natural_frequency > 2 * math.pi / 0.4
    assert best.cost == min(p.cost for p in ident.points)
    # the robot's recorded mode is this command's result (rounded as recorded)
    from zmpgait.robot.ers7 import SWAY_MODE
    assert SWAY_MODE.natural_frequency == pytest.approx(ident.mode.natural_frequency, abs=0.01)
    assert SWAY_MODE.damping_ratio == pytest.approx(ident.mode.damping_ratio, abs=0.002)
    # the mode, given to the robot, commands the same K: the same walk
    import dataclasses

    from zmpgait.gait.presets import zmp_trot
    from zmpgait.sim.trial import Simulator

    robot = dataclasses.replace(sim.robot, sway_mode=ident.mode)
    with Simulator(robot=robot, nthread=0) as s:
        k = run_walk(zmp_trot(), sim=s).tracking
    assert k.sway_lag_ms == pytest.approx(best.lag_ms, abs=1e-6)
    assert k.sway_gain == pytest.approx(best.gain, rel=1e-9)


def test_the_command_refuses_a_trial_too_short_to_measure():
    res = CliRunner().invoke(app, ["sway-mode", "--duration", "1"])
    assert res.exit_code == 2
    assert "--duration = 1 s; allowed: 2 to 60 s" in res.output


def test_the_command_identifies_on_a_given_gait_and_robot(tmp_path):
    """--gait and --set: the mode of the slow-end servos (docs/calibration.md)
    for a ZMP trot with 10 mm lifts at 0.45 s, which follows its sway there;
    the same grid as identify_sway_mode on that robot; a kinematic gait and a
    bad constant are refused in one line."""
    import dataclasses
    import json

    from zmpgait.gait.io import dump_gait
    from zmpgait.gait.presets import trot, zmp_trot
    from zmpgait.sim.calibration import SLOW_END, variant_of
    from zmpgait.sim.trial import Simulator

    g = zmp_trot()
    g = dataclasses.replace(g, timing=dataclasses.replace(g.timing, period=0.45),
                            locus=dataclasses.replace(g.locus, front_lift=10.0,
                                                      rear_lift=10.0))
    path = tmp_path / "g.toml"
    path.write_text(dump_gait(g))
    sets = [f"{b.name}={b.value!r}" for b in SLOW_END]
    res = CliRunner().invoke(app, ["sway-mode", "--json", "--duration", "4", "--gait",
                                   str(path), *[a for s in sets for a in ("--set", s)]])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout.strip().splitlines()[-1])
    assert d["constants"] == {b.name: b.value for b in SLOW_END}
    assert d["period_s"] == pytest.approx(0.45)
    robot, world = variant_of({b.name: b.value for b in SLOW_END})
    with Simulator(robot=robot, world=world) as sim:
        want = identify_sway_mode(gait=g, duration=4.0, sim=sim).as_dict()
    assert d["best"] == want["best"] and d["mode"] == want["mode"]
    kin = tmp_path / "k.toml"
    kin.write_text(dump_gait(trot()))
    res = CliRunner().invoke(app, ["sway-mode", "--gait", str(kin)])
    assert res.exit_code == 2 and "planner = 'kinematic'" in res.output
    res = CliRunner().invoke(app, ["sway-mode", "--set", "no_load_speed=-1"])
    assert res.exit_code == 2 and "NAME=VALUE with a positive number" in res.output
    assert "Traceback" not in res.output
