"""Calibration against published walks: the data, the leave-one-out on known
numbers, then the command."""

import json
import math
import statistics

import numpy as np
import pytest
from typer.testing import CliRunner

from zmpgait.cli import app
from zmpgait.experiments.calibrate import CalibrationConfig, identify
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
    assert held == ["pad_friction"]
    assert [c.name for c in identified_constants()] == [
        "gain_scale", "no_load_speed", "stall_torque", "casing_friction"]


def test_leave_one_out_predicts_a_walk_from_the_others_posterior():
    # two constants, walk figures known in closed form: walk k = c_k a b**p_k
    cfg = CalibrationConfig()
    cfg = type(cfg)(walks=tuple(w for w in cfg.walks if w.fitted)[:3], constants=tuple(
        c for c in CONSTANTS if c.name in ("gain_scale", "no_load_speed")) + tuple(
        c for c in CONSTANTS if c.held))
    a, b = (np.array(c.grid) for c in cfg.constants[:2])
    ga, gb = np.meshgrid(a, b, indexing="ij")
    grid = np.column_stack([ga.ravel(), gb.ravel()])
    truth = (math.sqrt(0.3 * 3.0), math.sqrt(8.0 * 64.0))  # the refined grid's centre
    c = np.array([w.published for w in cfg.walks]) / (truth[0] * truth[1] ** np.array(
        [0.5, 1.0, 0.0]))
    figures = np.column_stack([c[k] * grid[:, 0] * grid[:, 1] ** p
                               for k, p in enumerate((0.5, 1.0, 0.0))])
    ident = identify(cfg, grid, figures)
    post, loo = ident.joint, ident.loo
    assert not ident.held and np.array_equal(ident.nominal, post.map)  # both identified
    assert post.model_error == pytest.approx(0.0, abs=1e-9)  # an exact model
    assert post.map[0] == pytest.approx(truth[0], rel=0.1)
    assert post.map[1] == pytest.approx(truth[1], rel=0.1)
    # without walk 0 the other two still pin both constants: walk 0 is predicted
    pub = np.array([w.published for w in cfg.walks])
    assert loo[0] == pytest.approx(pub[0], rel=0.05)


@pytest.mark.e2e
def test_calibrate_command_reports_walks_constants_and_correlations(tmp_path):
    res = runner.invoke(app, ["calibrate", "--quick", "--json", "--duration", "2",
                              "--out", str(tmp_path / "cal")])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout.strip().splitlines()[-1])
    assert len(d["walks"]) >= 5 and {w["role"] for w in d["walks"]} == {"fit", "held-out"}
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
    assert len(d["draws"]) == 4 and set(d["draws"][0]) == {c.name for c in CONSTANTS}
    assert "fastest_stable_mm_s" in d and d["plausibility"]["skipped"]
    assert d["tolerance"] == TOLERANCE and d["loo_tolerance"] == LOO_TOLERANCE
    files = {p.name for p in (tmp_path / "cal").iterdir()}
    assert files == {"calibration.json", "grid.csv", "calibration.png"}
    rows = (tmp_path / "cal" / "grid.csv").read_text().splitlines()
    assert len(rows) == 1 + 16 and rows[0].startswith("gain_scale,")
    # identifying again from the written grid reproduces the run, to the last digit
    again = runner.invoke(app, ["calibrate", "--quick", "--json", "--duration", "2",
                                "--grid", str(tmp_path / "cal" / "grid.csv"),
                                "--out", str(tmp_path / "again")])
    assert again.exit_code == 0, again.output
    assert json.loads(again.stdout.strip().splitlines()[-1]) == d
    # a grid of other constants or walks is refused, naming what differs
    bad = tmp_path / "bad.csv"
    bad.write_text("gain_scale,x\n1,2\n")
    r = runner.invoke(app, ["calibrate", "--quick", "--grid", str(bad), "--out",
                            str(tmp_path / "b")])
    assert r.exit_code == 2 and "are not this calibration's" in r.output
    assert "Traceback" not in r.output


def test_calibrate_rejects_a_bad_duration(tmp_path):
    res = runner.invoke(app, ["calibrate", "--duration", "0.1", "--out", str(tmp_path / "c")])
    assert res.exit_code == 2 and "--duration = 0.1 s; allowed" in res.output
    assert not (tmp_path / "c").exists()
