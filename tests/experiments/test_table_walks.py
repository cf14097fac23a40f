"""zmpgait tables (experiments/table_walks.py): each table row walked on the model
as a walk of its own, compared with the published figure."""

import json
import math

import pytest
from typer.testing import CliRunner

from zmpgait.cli import app
from zmpgait.experiments.table_walks import BUILDERS, QUANTITY, builder_of, simulate_tables
from zmpgait.experiments.walk import run_walk
from zmpgait.gait.tables import HELD_OUT_ROBOTS, tables
from zmpgait.sim.trial import TrialConfig

BY = {t.name: t for t in tables()}


def test_each_direction_is_built_the_way_its_command_points():
    right = builder_of(BY["5457/rawRight.dat"])(40.0)
    assert right.locus.side_step == pytest.approx(-160.0) and right.locus.step_length == 0
    cw = builder_of(BY["4d35/rawTurnCW.dat"])(-40.0)
    assert cw.locus.turn_step < 0 and cw.locus.side_step == 0
    back = builder_of(BY["1000/rawBackward.dat"])(-6.0)
    assert back.locus.step_length == pytest.approx(-120.0)
    assert BY["5478/rawForward.dat"].role == "fit" and BY["5457/rawLeft.dat"].role == "held-out"
    assert {t.robot for t in tables() if t.role == "held-out"} == set(HELD_OUT_ROBOTS.values())


def test_a_simulated_point_is_the_walk_of_its_gait(sim):
    """simulate_tables' figure of a row equals run_walk of the row's gait: the
    same trial, measured in the table's quantity with the table's sign."""
    table = BY["4d35/rawRight.dat"]
    (result,) = simulate_tables(selected=[table], duration=3.0, nthread=0)
    assert [p.command for p in result.points] == [p.command for p in table.points]
    point = result.points[0]
    g = builder_of(table)(point.command)
    m = run_walk(g, trial=TrialConfig(duration=3.0), sim=sim).metrics
    name, sign = QUANTITY["right"]
    assert point.simulated == pytest.approx(sign * getattr(m, name), rel=1e-9)
    assert point.simulated > 0  # walks to the right, a speed in the table's direction
    d = result.as_dict()
    assert d["peak_command_published"] == table.peak.command
    assert d["peak_simulated"] == max(p.simulated for p in result.points)


def test_tables_without_a_walk_say_why():
    grab = BY["5457/rawGrabTurnCCW.dat"]
    (result,) = simulate_tables(selected=[grab], duration=3.0)
    d = result.as_dict()
    assert "grab turn" in d["note"] and d["peak_simulated"] is None
    assert len(d["points"]) == len(grab.points)
    assert all(p["simulated"] is None for p in d["points"])
    assert ("normal-grab", "turn-ccw") not in BUILDERS


def test_the_skelliptical_raw_commands_stride_twice_the_command_per_cycle():
    """SkellipticalWalk's raw mode: the paw moves 2 L / T on the ground, the body
    2 L per cycle in any direction, 2 θ for a turn; the forearms and toes stand."""
    left = builder_of(BY["544b/rawLeft.dat"])(3.0)
    assert left.locus.side_step == pytest.approx(60.0) and left.locus.step_length == 0
    right = builder_of(BY["1000/rawRight.dat"])(-4.0)
    assert right.locus.side_step == pytest.approx(-80.0)
    cw = builder_of(BY["5473/rawTurnCW.dat"])(-20.0)
    assert cw.locus.turn_step == pytest.approx(-40.0)
    fwd = builder_of(BY["5473/rawFwd.dat"])(8.0)
    assert fwd.locus.step_length == pytest.approx(160.0)
    assert (fwd.posture.fore_contact, fwd.posture.hind_contact) == ("forearm", "toes")
    from zmpgait.gait.published import runswift_pg31

    assert runswift_pg31().posture.fore_contact == "paw"  # the game walk stands the pads


@pytest.mark.e2e
def test_the_command_walks_every_buildable_table():
    res = CliRunner().invoke(app, ["tables", "--json", "--duration", "2"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    built = [t for t in d["tables"] if t["peak_simulated"] is not None]
    assert len(d["tables"]) == len(tables()) and len(built) >= 6
    points = [p for t in built for p in t["points"]]
    assert len(points) >= 40
    assert all(p["simulated"] is None or math.isfinite(p["simulated"]) for p in points)
    # every table's walk goes the table's way (a tiny command may drift either way)
    assert all(t["peak_simulated"] > 0 for t in built)
    for key in ("robot", "walk", "direction", "role", "points", "peak_command_published",
                "peak_command_simulated", "peak_published", "peak_simulated"):
        assert key in built[0]


def test_the_command_refuses_an_unknown_walk():
    res = CliRunner().invoke(app, ["tables", "--walk", "crawl"])
    assert res.exit_code == 2 and "--walk = 'crawl'; allowed: normal" in res.output


def test_set_walks_the_tables_with_a_constant_changed():
    ff = BY["1000/rawFFForward.dat"]
    res = CliRunner().invoke(app, ["tables", "--walk", "fastforward", "--duration", "2",
                                   "--json", "--set", "no_load_speed=5"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["constants"] == {"no_load_speed": 5.0}
    (want,) = simulate_tables({"no_load_speed": 5.0}, selected=[ff], duration=2.0)
    (default,) = simulate_tables(selected=[ff], duration=2.0)
    got = [p["simulated"] for p in d["tables"][0]["points"]]
    assert got == pytest.approx([p.simulated for p in want.points], rel=1e-12)
    assert got != pytest.approx([p.simulated for p in default.points], rel=1e-3)
    # each row's skid is its trial's own (measure's stroke), as walk --json gives it
    from zmpgait.experiments.table_walks import builder_of
    from zmpgait.gait.planners import make_planner
    from zmpgait.measure.metrics import MetricsConfig, measure
    from zmpgait.sim.calibration import variant_of
    from zmpgait.sim.trial import Simulator, TrialConfig

    row = want.points[0]
    g = builder_of(ff)(row.command)
    robot, world = variant_of({"no_load_speed": 5.0})
    with Simulator(robot=robot, world=world, nthread=0) as sim:
        (tr,) = sim.run([make_planner(g, sim.robot)], TrialConfig(duration=2.0))
        m = measure(tr, g.timing.period, MetricsConfig(cop_support=False), sim.robot)
    assert row.skid_mm_s == pytest.approx(m.stroke.skid_mm_s, rel=1e-9)
    assert d["tables"][0]["points"][0]["skid_mm_s"] == pytest.approx(row.skid_mm_s, rel=1e-12)


@pytest.mark.parametrize(("arg", "words"), [
    ("bogus=1", "unknown constant 'bogus'; known: gain_scale"),
    ("no_load_speed=fast", "give NAME=VALUE with a positive number"),
    ("stall_torque", "give NAME=VALUE"), ("gain_scale=-1", "positive number")])
def test_set_refuses_what_is_not_a_constant_and_a_value(arg, words):
    res = CliRunner().invoke(app, ["tables", "--set", arg])
    assert res.exit_code == 2 and words in res.output


def test_plot_draws_a_panel_per_simulated_table(tmp_path):
    from matplotlib.image import imread

    out = tmp_path / "t.png"
    res = CliRunner().invoke(app, ["tables", "--walk", "fastforward", "--duration", "2",
                                   "--plot", str(out)])
    assert res.exit_code == 0, res.output
    assert f"wrote {out}" in res.output
    assert imread(out).shape[0] > 100
    res = CliRunner().invoke(app, ["tables", "--plot", str(tmp_path / "t.svg")])
    assert res.exit_code == 2 and "give a .png file" in res.output
