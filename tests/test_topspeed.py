"""The top speed's band over the calibrated servo constants: the recorded bands,
the step-length search, the band on a finished folder, bad calibration files."""

import dataclasses
import json
import re

import pytest
from typer.testing import CliRunner

from zmpgait.calibration import CALIBRATED, CONSTANTS, current_value, load_bands, variant
from zmpgait.cli import app
from zmpgait.experiments import topspeed
from zmpgait.experiments.topspeed import TopSpeedConfig, run_topspeed_band, top_stable_step
from zmpgait.gait.presets import trot, zmp_trot
from zmpgait.robot.ers7 import SERVO
from zmpgait.world import World

runner = CliRunner()


def test_recorded_bands_are_the_robots_defaults():
    assert [b.name for b in CALIBRATED] == [c.name for c in CONSTANTS]
    by_name = {b.name: b for b in CALIBRATED}
    # the fit is what the robot and the carpet are built with
    assert by_name["gain_scale"].value == SERVO.gain_scale
    assert by_name["no_load_speed"].value == SERVO.no_load_speed
    assert by_name["stall_torque"].value == SERVO.stall_torque
    assert by_name["pad_friction"].value == World().friction
    assert by_name["casing_friction"].value == World().casing_friction
    for b in CALIBRATED:
        assert current_value(b.name) == b.value
        assert b.low < b.value <= b.high or b.low <= b.value < b.high
        robot, world = variant(b.name, b.low)  # the variant changes that one constant
        assert current_value(b.name, robot, world) == b.low
        others = [c.name for c in CONSTANTS if c.name != b.name]
        assert all(current_value(o, robot, world) == current_value(o) for o in others)
        line = next(c.line for c in CONSTANTS if c.name == b.name)
        assert b.high_open == (b.high >= max(line)) and b.low_open == (b.low <= min(line))


def _calibration_json(path, **change):
    d = {"constants": {b.name: {"value": b.value, "low": b.low, "high": b.high,
                                "unit": b.unit} for b in CALIBRATED},
         "lines": {c.name: {"values": list(c.line)} for c in CONSTANTS}}
    for key, value in change.items():
        name, field = key.split("__")
        d["constants"][name][field] = value
    path.write_text(json.dumps(d))
    return path


def test_load_bands_reads_what_calibrate_writes(tmp_path):
    assert load_bands(_calibration_json(tmp_path / "c.json")) == CALIBRATED
    two = load_bands(_calibration_json(tmp_path / "c.json"), ["stall_torque", "gain_scale"])
    assert [b.name for b in two] == ["stall_torque", "gain_scale"]
    with pytest.raises(ValueError, match=r"topspeed.band_max_evals = 0; allowed"):
        TopSpeedConfig(band_max_evals=0)
    with pytest.raises(ValueError, match=r"band_constants holds 'mass'; allowed: gain_scale"):
        TopSpeedConfig(band_constants=("mass",))


@pytest.mark.parametrize(("change", "message"), [
    ({"gain_scale__low": "abc"}, r"constants\.gain_scale\.low = 'abc'; allowed: a positive"),
    ({"stall_torque__high": None}, r"constants\.stall_torque\.high = None \(the band is empty"),
    ({"no_load_speed__low": 30.0}, r"constants\.no_load_speed: low 30\.0 <= value 25\.0"),
    ({"gain_scale__value": 0.5, "gain_scale__low": 0.4},
     r"constants\.gain_scale\.value = 0\.5 of the calibration is not the robot's 0\.76"),
])
def test_bad_calibration_file_is_a_clear_error(tmp_path, change, message):
    bad = _calibration_json(tmp_path / "bad.json", **change)
    for args in (["--band-only"], ["--population", "2", "--generations", "1"]):
        r = runner.invoke(app, ["experiment", "topspeed", "--out", str(tmp_path / "t"),
                                "--calibration", str(bad), *args])
        assert r.exit_code == 2, r.output
        assert "zmpgait: error: calibration file" in r.output or "calibration is not" in r.output
        assert re.search(message, r.output), r.output
        assert "Traceback" not in r.output
    assert not (tmp_path / "t").exists()  # stopped before anything ran


def test_unreadable_calibration_files(tmp_path):
    (tmp_path / "x.json").write_text("{not json")
    (tmp_path / "y.json").write_text('{"walks": []}')
    for name, message in (("x.json", "is not JSON"), ("y.json", "no 'constants' object"),
                          ("z.json", "cannot read it")):
        r = runner.invoke(app, ["experiment", "topspeed", "--band-only", "--out",
                                str(tmp_path / "t"), "--calibration", str(tmp_path / name)])
        assert r.exit_code == 2 and message in r.output and "Traceback" not in r.output


def _fake_trials(stable_up_to, infeasible_above=1e9):
    """A stand-in for the trials: stable up to a step [mm], σ over the limit above
    it, infeasible (a failed plan) above another."""
    calls = []

    def trials(sim, gait, cfg, seed0):
        step = gait.locus.step_length
        calls.append(step)
        if step > infeasible_above:
            return [{"seed": seed0 + k, "fell": True, "valid": False,
                     "reason": "infeasible: paw out of reach"} for k in range(cfg.check_trials)]
        return [{"seed": seed0 + k, "fell": False, "valid": True, "reason": "",
                 "speed_mm_s": step / 0.28 + k, "accel_change": 500.0 if step <= stable_up_to
                 else 900.0, "frame_loss": 50.0} for k in range(cfg.check_trials)]
    return trials, calls


LIMITS = {"accel_change": 745.0, "frame_loss": 77.4}


@pytest.mark.parametrize("edge", [150.0, 100.0, 60.0])
def test_search_brackets_the_stability_edge_and_is_monotone(monkeypatch, edge):
    trials, calls = _fake_trials(edge)
    monkeypatch.setattr(topspeed, "_trials", trials)
    cfg = TopSpeedConfig(check_trials=3)
    r = top_stable_step(None, zmp_trot(), LIMITS, cfg)
    assert r["evaluations"] == len(calls) <= cfg.band_max_evals
    lo, hi = r["bracket_mm"]
    assert lo == r["step_length_mm"] <= edge < hi
    assert r["resolved"] and hi <= lo * (1 + cfg.band_resolution) and r["censored"] is None
    stable = [h["step_length_mm"] for h in r["history"] if h["stable"]]
    unstable = [h["step_length_mm"] for h in r["history"] if not h["stable"]]
    # monotone: no stable step above the reported one, no unstable one below it
    assert max(stable) == lo and min(unstable) == hi
    assert r["top_speed_mm_s_mean"] == pytest.approx(lo / 0.28 + 1.0)  # mean of +0, +1, +2
    assert "accel_change" in next(h["reason"] for h in r["history"] if not h["stable"])


def test_search_respects_the_step_bound_and_infeasible_plans(monkeypatch):
    trials, _ = _fake_trials(1e9)  # stable at every step: censored at the bound
    monkeypatch.setattr(topspeed, "_trials", trials)
    r = top_stable_step(None, zmp_trot(), LIMITS, TopSpeedConfig(check_trials=2))
    assert r["step_length_mm"] == 240.0 and r["censored"] == "step_bound"
    assert all(h["step_length_mm"] <= 240.0 for h in r["history"])
    trials, _ = _fake_trials(1e9, infeasible_above=170.0)  # a plan fails above 170 mm
    monkeypatch.setattr(topspeed, "_trials", trials)
    r = top_stable_step(None, zmp_trot(), LIMITS, TopSpeedConfig(check_trials=2))
    assert r["step_length_mm"] <= 170.0 < r["bracket_mm"][1] and r["censored"] is None
    assert "infeasible" in r["history"][-1]["reason"] or "infeasible" in " ".join(
        h["reason"] for h in r["history"])
    trials, _ = _fake_trials(-1.0)  # never stable
    monkeypatch.setattr(topspeed, "_trials", trials)
    r = top_stable_step(None, zmp_trot(), LIMITS, TopSpeedConfig(check_trials=2,
                                                                  band_max_evals=4))
    assert r["top_speed_mm_s_mean"] is None and r["censored"] == "no_stable_step"
    assert r["evaluations"] == 4


def _finished_folder(path, cfg):
    """A top-speed folder as a finished run leaves it, with the preset gaits."""
    path.mkdir()
    best = zmp_trot()
    result = {
        "config": dataclasses.asdict(cfg),
        "reference": {"gait": trot().to_dict(), "measured_speed_mm_s": 310.0, "trials": 2},
        "limits": {"accel_change": 5000.0, "frame_loss": 100.0},
        "best": {"gait": best.to_dict(), "trials": 2, "falls": 0, "speed_mm_s_mean": 300.0,
                 "speed_mm_s_std": 1.0, "accel_change_mean": 600.0, "frame_loss_mean": 50.0,
                 "stable_in_check": True},
        "published_mm_s": topspeed.PUBLISHED,
    }
    (path / "topspeed.json").write_text(json.dumps(result))
    return path


def test_band_on_a_finished_folder_gives_a_speed_per_robot(tmp_path):
    cfg = TopSpeedConfig(check_trials=1, duration=3.0, band=False)
    out = _finished_folder(tmp_path / "top", cfg)
    search = TopSpeedConfig(band_max_evals=2, band_step_factor=1.1, band_limits="fit")
    r = run_topspeed_band(out, search)
    band = r["band"]
    assert r["config"]["check_trials"] == 1 and r["config"]["band_max_evals"] == 2
    assert [(v["constant"], v["edge"]) for v in band["variants"]] == [
        ("fit", "fit"), *[(n, e) for n in topspeed.SERVO_CONSTANTS for e in ("low", "high")]]
    speeds = [v["top_speed_mm_s_mean"] for v in band["variants"]]
    assert all(s is not None and s > 100.0 for s in speeds)
    assert band["low_mm_s"] == min(speeds) and band["high_mm_s"] == max(speeds)
    assert band["fit_mm_s"] == speeds[0] and band["paper_mm_s"] == 455.0
    for v in band["variants"]:
        stable = [h["step_length_mm"] for h in v["history"] if h["stable"]]
        assert v["step_length_mm"] == max(stable) and v["evaluations"] <= 2
    on_disk = json.loads((out / "topspeed.json").read_text())
    assert on_disk["band"]["variants"][3]["value"] == CALIBRATED[1].low
    md = (out / "topspeed.md").read_text()
    assert "| no_load_speed | high | 50 rad/s |" in md and "line's end" in md
    assert "Top stable speed over the bands:" in md and "paper 455 mm/s" in md
    assert (out / "topspeed_band.png").stat().st_size > 10_000


def test_band_needs_a_finished_folder(tmp_path):
    r = runner.invoke(app, ["experiment", "topspeed", "--band-only", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "no finished top-speed result" in r.output


def test_band_with_the_reference_limits_of_each_robot(tmp_path):
    cfg = TopSpeedConfig(check_trials=1, duration=3.0, band=False)
    out = _finished_folder(tmp_path / "top", cfg)
    search = TopSpeedConfig(band_max_evals=1, band_constants=("stall_torque",),
                            band_limits="reference")
    band = run_topspeed_band(out, search)["band"]
    assert band["limits"] == "reference" and len(band["variants"]) == 3
    fit, *edges = band["variants"]
    # the fit robot keeps the experiment's own limits, those of its check
    assert fit["limits"]["from"] == "fit" and fit["limits"]["accel_change"] == 5000.0
    for v in edges:  # the reference re-measured at 310 mm/s on each edge's robot
        assert v["limits"]["from"] == "reference on this robot"
        assert abs(v["limits"]["reference_speed_mm_s"] - 310.0) <= 0.05 * 310.0
    # a stiffer servo shakes the reference differently: the limits differ by robot
    assert len({v["limits"]["accel_change"] for v in band["variants"]}) == 3
    assert "limits of the reference gait" in (out / "topspeed.md").read_text()
