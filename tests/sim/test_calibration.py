"""Calibration against published walks: the data, the leave-one-out on known
numbers, then the command."""

import json
import math
import statistics

import numpy as np
import pytest
from typer.testing import CliRunner

from zmpgait.cli import app
from zmpgait.gait.calibration_set import (
    NORMAL_CYCLE,
    NORMAL_FORWARD,
    ROBOT_SPREAD,
    calibration_set,
)
from zmpgait.gait.presets import preset, preset_names
from zmpgait.sim.calibration import CONSTANTS, LOO_TOLERANCE, TOLERANCE, identified_constants

runner = CliRunner()


def test_the_set_holds_fitted_and_held_out_walks_each_a_preset():
    walks = calibration_set()
    assert len(walks) >= 5
    assert {w.role for w in walks} == {"fit", "held-out"}
    assert {w.quantity for w in walks} == {"path_speed_mm_s", "lateral_speed_mm_s",
                                           "turn_rate_deg_s"}
    for w in walks:
        assert w.name in preset_names() and preset(w.name).name == w.name
        assert w.make().name == w.name and w.published > 0 and 0 < w.error < 0.2


def test_published_figures_are_the_tables_own_numbers():
    by = {w.name: w for w in calibration_set()}
    # Normal walk, fc 50: 180 cm in 5864.05 ms, 175 in 6035.69, 180 in 5653.36 (three robots)
    speeds = [1800 / 5.86405, 1750 / 6.03569, 1800 / 5.65336]
    assert by["runswift-normal-f50"].published == pytest.approx(statistics.fmean(speeds))
    assert by["runswift-normal-f50"].error == pytest.approx(
        statistics.stdev(speeds) / statistics.fmean(speeds))
    # each table row's speed is its "cm per step" column over the 0.64 s cycle
    assert 1800 / 5.86405 * NORMAL_CYCLE / 10 == pytest.approx(19.6451, abs=1e-3)
    assert by["runswift-fastforward-f82"].published == pytest.approx(410.1)
    assert by["runswift-normal-t20"].published == pytest.approx(
        (360 / 4.50967 + 53.7815 / NORMAL_CYCLE) / 2)
    assert 0.01 < ROBOT_SPREAD < 0.1 and len(NORMAL_FORWARD) == 5
    # the raw commands as strides: Normal 4 fc per cycle, FastForward 2 fwdLen
    assert preset("runswift-normal-f30").locus.step_length == 120.0
    assert preset("runswift-fastforward-f82").locus.step_length == 164.0
    assert preset("runswift-normal-l20").locus.side_step == 80.0
    assert preset("runswift-normal-t20").locus.turn_step > 0


def test_pad_friction_is_held_and_the_others_gridded():
    held = [c.name for c in CONSTANTS if c.held]
    assert held == ["pad_friction", "gear_friction"]
    assert [c.name for c in identified_constants()] == [
        "gain_scale", "no_load_speed", "stall_torque", "casing_friction"]


@pytest.mark.e2e
def test_calibrate_command_reports_walks_constants_and_correlations(tmp_path):
    res = runner.invoke(app, ["calibrate", "--quick", "--json", "--duration", "2",
                              "--out", str(tmp_path / "cal")])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout.strip().splitlines()[-1])
    assert d["wall_s"] > 0
    # the tables: every PG22 table, fitted and held out, each point with its
    # leave-one-out prediction, each peak beside the robot's
    assert {t["role"] for t in d["tables"]} == {"fit", "held-out"} and len(d["tables"]) == 10
    for t in d["tables"]:
        assert {"robot", "walk", "direction", "role", "points", "peak_command_published",
                "peak_command_simulated", "peak_published", "peak_simulated",
                "peak_command_agrees", "peak_agrees", "falls_agree"} <= set(t)
        assert t["walk"] == "pg22"
        for p in t["points"]:
            assert {"command", "published", "simulated", "loo"} <= set(p)
        assert t["peak_published"] == max(p["published"] for p in t["points"])
        assert set(t["small_command_line"]) == {"published", "simulated"}
    # robot 1000's forward and backward PG22 tables give its creep, robot and model
    assert [(c["robot"], c["walk"]) for c in d["creep"]] == [("1000", "pg22")]
    assert abs(d["creep"][0]["published"]["creep_mm_s"]) < 10
    s = d["tables_summary"]["all"]
    assert s["points"] == sum(len(t["points"]) for t in d["tables"]) and s["tables"] == 10
    assert d["fitted_rows"] == d["tables_summary"]["fit"]["points"] and d["design_points"] == 14
    # the posterior is the local stage's: 6 points walked around the best of the first 8
    ident = d["identification"]
    assert d["local_points"] == 6 and ident["emulator"] == "local" and ident["points"] >= 7
    for name, (lo, hi) in ident["walked_box"].items():
        glo, ghi = ident["grid_box"][name]
        assert glo <= lo < hi <= ghi
    from zmpgait.experiments.calibrate_format import format_calibration

    text = format_calibration(d)
    assert f"posterior on the local stage's linear fit ({ident['points']} points" in text
    assert ("the fit lies inside the walked box" in text) is ident["fit_inside_walked_box"]
    assert "and a local stage of 6" in text
    assert "creep of pg22 on robot 1000" in text
    # the calibration set's walks: checks at the fit and the draws
    assert len(d["walks"]) >= 5 and {w["role"] for w in d["walks"]} == {"check"}
    for w in d["walks"]:
        tag = "mm_s" if w["unit"] == "mm/s" else "deg_s"
        assert {"name", "source", "role", f"published_{tag}", f"simulated_{tag}",
                f"loo_{tag}"} <= set(w)
        assert w["published"] > 0
        assert w["simulated"] is None or math.isfinite(w["simulated"])
    assert {"published_mm_s", "simulated_mm_s", "loo_mm_s"} <= set(d["walks"][0])
    for c in d["constants"].values():
        assert {"value", "low", "high", "unit", "identified"} <= set(c)
        assert c["low"] <= c["high"] and isinstance(c["identified"], bool)
    corr = np.array(d["correlation"]["matrix"])
    assert corr.shape == (4, 4) and np.allclose(corr, corr.T) and np.allclose(np.diag(corr), 1)
    assert len(d["draws"]) == 2 and set(d["draws"][0]) == {c.name for c in CONSTANTS}
    assert "fastest_stable_mm_s" in d and d["plausibility"]["skipped"]
    assert d["tolerance"] == TOLERANCE and d["loo_tolerance"] == LOO_TOLERANCE
    files = {p.name for p in (tmp_path / "cal").iterdir()}
    assert files == {"calibration.json", "grid.csv", "calibration.png", "tables.png",
                     ".zmpgait-calibration"}  # the folder is the command's own
    rows = (tmp_path / "cal" / "grid.csv").read_text().splitlines()
    assert len(rows) == 1 + 14 and rows[0].startswith("gain_scale,")
    assert [r.split(",")[4] for r in rows[1:]] == ["1"] * 8 + ["2"] * 6
    written = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert {k: written[k] for k in d if k != "wall_s"} == {
        k: v for k, v in d.items() if k != "wall_s"}  # the file adds its provenance
    # identifying again from the written grid reproduces the run, to the last digit
    again = runner.invoke(app, ["calibrate", "--quick", "--json", "--duration", "2",
                                "--grid", str(tmp_path / "cal" / "grid.csv"),
                                "--out", str(tmp_path / "again")])
    assert again.exit_code == 0, again.output
    redo = json.loads(again.stdout.strip().splitlines()[-1])
    assert {k: v for k, v in redo.items() if k != "wall_s"} == {
        k: v for k, v in d.items() if k != "wall_s"}
    # a grid of other constants or walks is refused, naming what differs
    bad = tmp_path / "bad.csv"
    bad.write_text("gain_scale,x\n1,2\n")
    r = runner.invoke(app, ["calibrate", "--quick", "--grid", str(bad), "--out",
                            str(tmp_path / "b")])
    assert r.exit_code == 2 and "are not this calibration's" in r.output
    assert "Traceback" not in r.output
    # a grid walked in other stages is refused, saying how this calibration walks
    lines = rows[:1] + [",".join(c[:4] + ["1"] + c[5:]) for c in
                        (r.split(",") for r in rows[1:])]
    other = tmp_path / "stages.csv"
    other.write_text("\n".join(lines) + "\n")
    r = runner.invoke(app, ["calibrate", "--quick", "--grid", str(other), "--out",
                            str(tmp_path / "s")])
    assert r.exit_code == 2 and "stages of 14 points" in r.output
    assert "8 and a local stage of 6" in r.output and "Traceback" not in r.output


def test_calibrate_rejects_a_bad_duration(tmp_path):
    res = runner.invoke(app, ["calibrate", "--duration", "0.1", "--out", str(tmp_path / "c")])
    assert res.exit_code == 2 and "--duration = 0.1 s; allowed" in res.output
    assert not (tmp_path / "c").exists()


def test_walk_over_the_draws_is_the_walk_on_each_draws_robot():
    """walk --draws: one trial per posterior draw; a draw of the model's own
    constants walks exactly as the plain walk; the range spans the draws."""
    from zmpgait.experiments.walk import run_walk, walk_over_draws
    from zmpgait.gait.presets import zmp_trot
    from zmpgait.sim.calibration import current_value
    from zmpgait.sim.trial import TrialConfig

    trial = TrialConfig(duration=2.0)
    own = {n: current_value(n) for n in ("gain_scale", "no_load_speed", "stall_torque",
                                         "casing_friction")}
    slow = {**own, "no_load_speed": 8.0}
    over = walk_over_draws(zmp_trot(), trial=trial, draws=(own, slow))
    plain = run_walk(zmp_trot(), trial=trial)
    sp = over["speed_mm_s"]
    assert over["draws"] == 2 and over["falls"] == 0
    assert sp["all"][0] == plain.metrics.speed_mm_s
    assert sp["all"][1] != sp["all"][0]
    assert min(sp["all"]) <= sp["p5"] <= sp["median"] <= sp["p95"] <= max(sp["all"])
    assert over["speed_over_planned"]["all"][0] == plain.summary()["speed_over_planned"]


def test_walk_draws_is_refused_with_a_motion_or_a_beacon(tmp_path):
    res = CliRunner().invoke(app, ["walk", "--draws", "--beacon", "2"])
    assert res.exit_code != 0 and "--draws walks the gait open loop" in res.output
    res = CliRunner().invoke(app, ["walk", "--draws", "--motion", str(tmp_path / "m.csv")])
    assert res.exit_code != 0 and "--draws walks a planned gait" in res.output


def test_the_gear_friction_is_the_servos_frictionloss_and_can_be_identified(tmp_path):
    from pathlib import Path

    from zmpgait.robot.mjcf import robot_mjcf
    from zmpgait.sim.calibration import (
        GEAR_FRICTION_HOLD,
        GEAR_FRICTION_PRIOR,
        variant_of,
        with_gear_friction,
    )

    robot, _ = variant_of({"gear_friction": 0.05})
    assert robot.servo.frictionloss == 0.05
    joints = [j for j in robot_mjcf(robot).iter("joint") if j.get("frictionloss")]
    assert joints and {float(j.get("frictionloss")) for j in joints} == {0.05}
    freed = {c.name: c for c in with_gear_friction()}
    assert freed["gear_friction"].grid == GEAR_FRICTION_PRIOR and not freed["gear_friction"].held
    assert freed["gear_friction"].hold == GEAR_FRICTION_HOLD
    assert [c for c in with_gear_friction() if c.name != "gear_friction"] == [
        c for c in CONSTANTS if c.name != "gear_friction"]
    # a grid walked with the gear friction held has no column for it: refused, named
    grid = Path(__file__).resolve().parents[2] / "docs" / "calibration-grid-staged.csv"
    res = runner.invoke(app, ["calibrate", "--gear-friction", "--grid", str(grid),
                              "--out", str(tmp_path / "cal")])
    assert res.exit_code == 2 and "are not this calibration's" in res.output
    assert "gear_friction" in res.output and "Traceback" not in res.output


def test_gear_friction_starts_the_pg22_table_late_on_a_soft_servo():
    """Dry friction in the servo's gears, on the `--creep` fit's servo (a P gain
    0.40, docs/calibration.md): the PG22 walk's forward table, at its small
    commands, meets zero speed at a larger command (the real robots' tables'
    dead zone), -0.13 cm at 0.005 N·m and 0.40 cm at 0.05 N·m as recorded."""
    from zmpgait.experiments.small_strides import table_lines
    from zmpgait.experiments.table_walks import simulate_tables
    from zmpgait.gait.tables import tables

    (fwd,) = [t for t in tables() if t.name == "1000/rawForward.dat"]
    servo = {"gain_scale": 0.3956, "no_load_speed": 20.0, "stall_torque": 1.0071,
             "casing_friction": 0.42}
    zero = [table_lines(simulate_tables({**servo, "gear_friction": f}, selected=[fwd],
                                        duration=4.0)[0].as_dict())
            ["simulated"]["zero_command"] for f in (0.005, 0.05)]
    assert zero == pytest.approx([-0.13, 0.40], abs=0.05)


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_the_five_constant_run_comes_back_from_its_grid():
    """docs/calibration-grid-gear.csv (`zmpgait calibrate --creep --gear-friction`
    from scratch, 2026-12-25) identifies what docs/calibration.md records for it,
    within one step of the refined grid, all five constants identified (a
    refined grid of 17**5 points: minutes and gigabytes, so slow)."""
    import dataclasses as dc
    from pathlib import Path

    from zmpgait.experiments.calibrate import CalibrationConfig, read_grid
    from zmpgait.experiments.identification import unit_cube
    from zmpgait.experiments.small_strides import CreepTerm
    from zmpgait.experiments.table_fit import identify_tables
    from zmpgait.sim.calibration import with_gear_friction

    cfg = dc.replace(CalibrationConfig(creep=True), constants=with_gear_friction())
    grid = Path(__file__).resolve().parents[2] / "docs" / "calibration-grid-gear.csv"
    points, stage, figures = read_grid(grid, cfg)
    fit = identify_tables(cfg.axes, cfg.rows, points, stage, figures,
                          {c.name: c.hold for c in cfg.constants if not c.held}, cfg.refine,
                          cfg.local_stage, extra=CreepTerm.of(cfg.rows))
    step = (fit.box[1] - fit.box[0]) / (cfg.refine - 1)
    u = unit_cube(cfg.axes, np.array([fit.nominal, [1.0072, 12.488, 1.1661, 0.4483, 0.1198]]))
    np.testing.assert_array_less(np.abs(u[0] - u[1]), step + 0.01)
    assert fit.joint.identified().all()
