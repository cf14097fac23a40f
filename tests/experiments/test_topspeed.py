"""The top speed: the paper's stability check (zmpgait.evolution.check), the
presets under it, the band over the calibrated servo constants (the recorded
bands, the step-length search, the band on a finished folder, bad calibration
files)."""

import dataclasses
import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from zmpgait.cli import app
from zmpgait.errors import ParameterError
from zmpgait.evolution import check as gait_check
from zmpgait.evolution.check import CheckConfig, check_gait, judge
from zmpgait.evolution.objective import ObjectiveConfig, ObjectiveEvaluator
from zmpgait.experiments.topspeed import (
    TopSpeedConfig,
    run_topspeed_band,
    run_topspeed_presets,
)
from zmpgait.experiments.topspeed_band import preset_checks, robot_limits, top_stable_step
from zmpgait.experiments.topspeed_criterion import FASTFORWARD, PUBLISHED, SERVO_CONSTANTS
from zmpgait.experiments.verdicts import topspeed_claim
from zmpgait.gait.presets import PRESETS, trot, zmp_trot
from zmpgait.io.jsonio import dumps
from zmpgait.robot.ers7 import SERVO
from zmpgait.sim.calibration import (
    CALIBRATED,
    CONSTANTS,
    SIX_WALK_PRIORS,
    constant,
    current_value,
    load_bands,
    recorded_draws,
    variant,
)
from zmpgait.sim.trial import Simulator
from zmpgait.sim.world import World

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
        assert b.low <= b.high and (b.low < b.high or constant(b.name).held)
        robot, world = variant(b.name, b.low)  # the variant changes that one constant
        assert current_value(b.name, robot, world) == b.low
        others = [c.name for c in CONSTANTS if c.name != b.name]
        assert all(current_value(o, robot, world) == current_value(o) for o in others)
    # the recorded joint draws hold every identified constant, inside the prior
    # they were drawn under (the six-walk identification's)
    for d in recorded_draws():
        assert set(d) == {c.name for c in CONSTANTS if not c.held}
        for name, v in d.items():
            lo, hi = SIX_WALK_PRIORS[name]
            assert lo <= v <= hi


def _calibration_json(path, **change):
    d = {"constants": {b.name: {"value": b.value, "low": b.low, "high": b.high,
                                "unit": b.unit,
                                "prior": list(SIX_WALK_PRIORS.get(b.name, ())) or None}
                       for b in CALIBRATED},
         "draws": list(recorded_draws())}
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
    ({"stall_torque__high": None}, r"constants\.stall_torque\.high = None; allowed"),
    ({"no_load_speed__low": 1e3}, r"constants\.no_load_speed: low 1000\.0 <= high"),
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
                          ("z.json", "does not exist")):
        r = runner.invoke(app, ["experiment", "topspeed", "--band-only", "--out",
                                str(tmp_path / "t"), "--calibration", str(tmp_path / name)])
        assert r.exit_code == 2 and message in r.output and "Traceback" not in r.output


SHORT = CheckConfig(trials=5, duration=4.0, lane_length_m=1.0)
"""A check short enough for a test: 5 trials of 4 s, the lane to x = 1 m."""


def test_check_gait_on_a_preset_walk_counts_consistently():
    with Simulator() as sim:
        r = check_gait(sim, zmp_trot(), SHORT)
    rows = r["rows"]
    assert r["trials"] == len(rows) == 5 and [x["seed"] for x in rows] == list(range(2000, 2005))
    assert r["falls"] + sum(not x["fell"] for x in rows) == r["trials"]
    assert 0.0 <= r["in_lane_fraction"] <= 1.0
    assert r["in_lane_fraction"] == sum(x["in_lane"] for x in rows) / 5
    # the default ZMP trot walks about 270 mm/s here, straight: it passes
    assert r["falls"] == 0 and 200.0 < r["speed_mm_s_mean"] < 350.0
    assert r["speed_mm_s_min"] <= r["speed_mm_s_mean"] and r["speed_mm_s_std"] < 20.0
    assert r["direction_deviation_deg_mean"] <= r["direction_deviation_deg_max"] < 10.0
    assert r["in_lane_fraction"] == 1.0 and r["stable"] and r["reason"] == ""
    assert r["criterion"] == dataclasses.asdict(SHORT) and r["limits"] is None
    assert set(r["units"]) == {"accel_change", "frame_loss"}
    json.loads(dumps(r))  # JSON-able
    for x in rows:
        assert set(x) >= {"seed", "fell", "valid", "reason", "speed_mm_s",
                          "direction_deviation_deg", "accel_change", "frame_loss", "in_lane"}


def test_the_lane_rule_alone_makes_a_gait_unstable():
    """A lane of ±1 cm: the kinematic trot keeps δ and falls in the rule but
    drifts out of such a lane in most trials; the reason names the lane rule."""
    narrow = dataclasses.replace(SHORT, lane_half_width_m=0.01)
    with Simulator() as sim:
        r = check_gait(sim, trot(), narrow)
        slow = check_gait(sim, trot(), dataclasses.replace(SHORT, lane_length_m=5.0))
    assert r["falls"] == 0 and r["direction_deviation_deg_mean"] < 10.0
    assert r["in_lane_fraction"] < 0.8 and not r["stable"]
    assert r["reason"].startswith("in the ±0.01 m lane to x = 1 m in ")
    assert "left the ±0.01 m lane" in r["reason"] and "δ" not in r["reason"]
    # a lane longer than the trial walks: out of the lane, and it says so
    assert slow["in_lane_fraction"] == 0.0 and not slow["stable"]
    assert "did not reach x = 5 m in 4 s" in slow["reason"]
    assert all("did not reach" in x["reason"] for x in slow["rows"])


def test_judge_names_every_failed_rule_and_the_limits():
    rows = [{"seed": k, "fell": k == 0, "valid": k != 0, "reason": "fell at t = 2 s" if k == 0
             else "", "speed_mm_s": 400.0, "direction_deviation_deg": 12.0,
             "accel_change": 8.0, "frame_loss": 0.3, "in_lane": k > 1} for k in range(5)]
    r = judge(rows, CheckConfig(trials=5), limits={"accel_change": 7.0, "frame_loss": 0.5},
              units={"accel_change": "m/s^2/reading", "frame_loss": "1"})
    assert not r["stable"] and r["falls"] == 1 and r["in_lane_fraction"] == 0.6
    assert "fell in 1 of 5 trials (fell at t = 2 s)" in r["reason"]
    assert "mean direction deviation δ 12.0° > 10°" in r["reason"]
    assert "in 3 of 5 trials (60 % < 80 %)" in r["reason"]
    assert "mean σ (accel_change) 8 m/s^2/reading > limit 7" in r["reason"]
    assert "μ" not in r["reason"]  # within its limit


@pytest.mark.parametrize(("change", "message"), [
    ({"trials": 4}, r"check\.trials = 4; allowed: an integer in \[5, 1000\] \(the paper's "
                    r"criterion needs at least 5"),
    ({"trials": 2.0}, r"check\.trials = 2\.0; allowed: an integer"),
    ({"min_in_lane_fraction": 1.5}, r"check\.min_in_lane_fraction = 1\.5; allowed: a number "
                                    r"in \[0, 1\]"),
    ({"lane_half_width_m": 0.0}, r"check\.lane_half_width_m = 0\.0; allowed: a number in "
                                 r"\(0, 10\]"),
])
def test_check_config_refuses_bad_values(change, message):
    with pytest.raises(ParameterError, match=message):
        CheckConfig(**change)
    with pytest.raises(ParameterError, match=r"topspeed\.check_trials = 3; allowed: an "
                                             r"integer >= 5"):
        TopSpeedConfig(check_trials=3)
    with pytest.raises(ParameterError, match=r"topspeed\.criterion = 'sigma'; allowed: paper, "):
        TopSpeedConfig(criterion="sigma")


def test_presets_table_has_a_row_per_preset(tmp_path):
    cfg = TopSpeedConfig(check_trials=5, duration=4.0, lane_length_m=1.0)
    r = run_topspeed_presets(tmp_path / "p", cfg)
    p = r["presets"]
    assert [row["preset"] for row in p["rows"]] == list(PRESETS)
    by = {row["preset"]: row for row in p["rows"]}
    for row in p["rows"]:
        assert row["trials"] == 5 and len(row["rows"]) == 5
        assert row["stable"] == (row["reason"] == "")
    # the default trots pass; the Tekkotsu walk barely moves on this robot
    assert by["trot"]["stable"] and by["zmp-trot"]["stable"]
    assert not by["tekkotsu-default"]["stable"]
    assert "did not reach x = 1 m" in by["tekkotsu-default"]["reason"]
    assert by["runswift-normal"]["published_mm_s"] == pytest.approx(296.875)
    fastest = max((row for row in p["rows"] if row["stable"]),
                  key=lambda row: row["speed_mm_s_mean"])
    assert p["fastest_stable"]["preset"] == fastest["preset"]
    md = (tmp_path / "p" / "topspeed.md").read_text()
    table = [line for line in md.splitlines() if line.startswith("| ")]
    assert table[0].startswith("| preset | speed [mm/s] | falls | δ mean [°] | in lane | σ")
    assert [line.split(" | ")[0][2:] for line in table[1:]] == list(PRESETS)
    assert "| tekkotsu-default |" in md and "fail: " in md and "| pass |" in md
    assert "Fastest preset passing: " in md
    # the claim without an evolved gait is undecided, and quotes the presets
    c = topspeed_claim(json.loads((tmp_path / "p" / "topspeed.json").read_text()))
    assert c.verdict == "undecided" and "fastest preset passing" in c.why
    res = runner.invoke(app, ["experiment", "topspeed", "--help"])
    assert "in at least 80 % of the" in " ".join(res.output.split())


def test_presets_with_fastforward_limits_hold_it_to_itself():
    cfg = TopSpeedConfig(check_trials=5, duration=4.0, lane_length_m=1.0,
                         criterion="paper+fastforward")
    with Simulator() as sim:
        lim = robot_limits(sim, None, cfg)
        p = preset_checks(sim, cfg, lim, names=["zmp-trot", FASTFORWARD])
    assert lim["from"].startswith("runswift-skelliptical")
    ff = p["rows"][1]
    assert ff["accel_change_mean"] == pytest.approx(lim["accel_change"])
    assert "σ" not in ff["reason"] and "μ" not in ff["reason"]  # no worse than itself
    assert p["limits"] == {"accel_change": lim["accel_change"], "frame_loss": lim["frame_loss"]}


def test_speed_objective_limits_the_mean_direction_deviation():
    from zmpgait.evolution.evaluate import Evaluation

    class Fixed:
        def __init__(self, devs):
            self.devs = devs

        def evaluate(self, gaits, seeds):
            return [Evaluation(300.0, True, "", {}, 300.0 + k,
                               {"accel_change": 1.0, "frame_loss": 0.0,
                                "direction_deviation_deg": d})
                    for k, d in enumerate(self.devs)]

    o = ObjectiveConfig(kind="speed", repeats=3, max_direction_deviation_deg=10.0)
    ok = ObjectiveEvaluator(Fixed([5.0, 9.0, 12.0]), o).evaluate([zmp_trot()], [1])[0]
    assert ok.valid and ok.fitness == pytest.approx(301.0)
    bad = ObjectiveEvaluator(Fixed([5.0, 12.0, 16.0]), o).evaluate([zmp_trot()], [1])[0]
    assert not bad.valid and "mean δ 11.0° over the limit 10°" in bad.reason
    assert ObjectiveConfig(kind="speed").max_direction_deviation_deg == float("inf")


def _fake_rows(stable_up_to, infeasible_above=1e9, why="lane", slow_below=0.0):
    """A stand-in for the check's trials: stable up to a step [mm], out of the
    lane (``why="lane"``) or with σ over 745 (``"sigma"``) above it,
    infeasible (a failed plan) above another, too slow to reach the lane's end
    below a third."""
    calls = []

    def rows(sim, gait, cfg, beacon=None):
        step = gait.locus.step_length
        calls.append(step)
        if step > infeasible_above:
            return [{"seed": s, "fell": False, "valid": False,
                     "reason": "infeasible: paw out of reach", "speed_mm_s": None,
                     "direction_deviation_deg": None, "accel_change": None,
                     "frame_loss": None, "in_lane": False} for s in cfg.seeds], {}
        good = step <= stable_up_to
        slow = step < slow_below
        return [{"seed": s, "fell": False, "valid": True, "reason": "",
                 "speed_mm_s": step / 0.28 + k, "direction_deviation_deg": 2.0,
                 "accel_change": 500.0 if good or why == "lane" else 900.0,
                 "frame_loss": 50.0, "in_lane": (good or why != "lane") and not slow,
                 "lane_stopped_by": "time" if slow else "" if good else "left the lane"}
                for k, s in enumerate(cfg.seeds)], {}
    return rows, calls


LIMITS = {"accel_change": 745.0, "frame_loss": 77.4}


@pytest.mark.parametrize(("edge", "criterion"), [(150.0, "paper"), (100.0, "paper"),
                                                 (60.0, "paper"), (100.0, "sigma-mu-310")])
def test_search_brackets_the_stability_edge_and_is_monotone(monkeypatch, edge, criterion):
    rows, calls = _fake_rows(edge, why="lane" if criterion == "paper" else "sigma")
    monkeypatch.setattr(gait_check, "check_rows", rows)
    cfg = TopSpeedConfig(check_trials=5, criterion=criterion)
    r = top_stable_step(None, zmp_trot(), cfg, LIMITS if criterion != "paper" else None)
    assert r["evaluations"] == len(calls) <= cfg.band_max_evals
    lo, hi = r["bracket_mm"]
    assert lo == r["step_length_mm"] <= edge < hi
    assert r["resolved"] and hi <= lo * (1 + cfg.band_resolution) and r["censored"] is None
    stable = [h["step_length_mm"] for h in r["history"] if h["stable"]]
    unstable = [h["step_length_mm"] for h in r["history"] if not h["stable"]]
    # monotone: no stable step above the reported one, no unstable one below it
    assert max(stable) == lo and min(unstable) == hi
    assert r["top_speed_mm_s_mean"] == pytest.approx(lo / 0.28 + 2.0)  # mean of +0 ... +4
    assert r["in_lane_fraction"] == 1.0 and r["falls"] == 0
    why = next(h["reason"] for h in r["history"] if not h["stable"])
    assert ("lane" in why and "0 of 5 trials" in why) if criterion == "paper" else (
        "accel_change" in why and "lane" not in why)


def test_search_respects_the_step_bound_and_infeasible_plans(monkeypatch):
    rows, _ = _fake_rows(1e9)  # stable at every step: censored at the bound
    monkeypatch.setattr(gait_check, "check_rows", rows)
    r = top_stable_step(None, zmp_trot(), TopSpeedConfig(check_trials=5))
    assert r["step_length_mm"] == 240.0 and r["censored"] == "step_bound"
    assert all(h["step_length_mm"] <= 240.0 for h in r["history"])
    rows, _ = _fake_rows(1e9, infeasible_above=170.0)  # a plan fails above 170 mm
    monkeypatch.setattr(gait_check, "check_rows", rows)
    r = top_stable_step(None, zmp_trot(), TopSpeedConfig(check_trials=5))
    assert r["step_length_mm"] <= 170.0 < r["bracket_mm"][1] and r["censored"] is None
    assert "infeasible" in " ".join(h["reason"] for h in r["history"])
    rows, _ = _fake_rows(150.0, slow_below=125.0)  # the start step is too slow
    monkeypatch.setattr(gait_check, "check_rows", rows)
    r = top_stable_step(None, zmp_trot(), TopSpeedConfig(check_trials=5))
    assert r["history"][0]["too_slow"] and "lane" in r["history"][0]["reason"]
    assert 125.0 <= r["step_length_mm"] <= 150.0 < r["bracket_mm"][1] and r["resolved"]
    rows, _ = _fake_rows(-1.0)  # never stable
    monkeypatch.setattr(gait_check, "check_rows", rows)
    r = top_stable_step(None, zmp_trot(), TopSpeedConfig(check_trials=5, band_max_evals=4))
    assert r["top_speed_mm_s_mean"] is None and r["censored"] == "no_stable_step"
    assert r["evaluations"] == 4


def _finished_folder(path, cfg):
    """A top-speed folder as a former run (criterion sigma-mu-310, no ``criterion``
    section) leaves it, with the preset gaits."""
    path.mkdir()
    best = zmp_trot()
    result = {
        "config": dataclasses.asdict(cfg),
        "reference": {"gait": trot().to_dict(), "measured_speed_mm_s": 310.0, "trials": 2},
        "limits": {"accel_change": 5000.0, "frame_loss": 100.0},
        "best": {"gait": best.to_dict(), "trials": 2, "falls": 0, "speed_mm_s_mean": 300.0,
                 "speed_mm_s_std": 1.0, "accel_change_mean": 600.0, "frame_loss_mean": 50.0,
                 "stable_in_check": True},
        "published_mm_s": PUBLISHED,
    }
    (path / "topspeed.json").write_text(json.dumps(result))
    return path


@pytest.mark.e2e
def test_band_on_a_finished_folder_gives_a_speed_per_robot(tmp_path):
    cfg = TopSpeedConfig(check_trials=5, duration=4.0, lane_length_m=1.0, band=False)
    out = _finished_folder(tmp_path / "top", cfg)
    search = TopSpeedConfig(band_max_evals=3, band_step_factor=1.1)  # criterion paper
    r = run_topspeed_band(out, search)
    band = r["band"]
    assert r["config"]["check_trials"] == 5 and r["config"]["band_max_evals"] == 3
    assert band["criterion"] == "paper" and band["limits"] is None
    # a former run's best gait judged again by the paper's criterion
    assert r["criterion"]["name"] == "paper" and r["best"]["stable"]
    assert r["best"]["in_lane_fraction"] == 1.0 and len(r["best"]["rows"]) == 5
    draws = recorded_draws()
    picks = np.unique(np.round(np.linspace(0, len(draws) - 1, min(6, len(draws)))).astype(int))
    assert [v["robot"] for v in band["variants"]] == ["fit", *[f"draw {k}" for k in picks]]
    speeds = [v["top_speed_mm_s_mean"] for v in band["variants"]]
    assert all(s is not None and s > 100.0 for s in speeds)
    assert band["low_mm_s"] == min(speeds) and band["high_mm_s"] == max(speeds)
    assert band["fit_mm_s"] == speeds[0] and band["paper_mm_s"] == 455.0
    for v in band["variants"]:
        stable = [h["step_length_mm"] for h in v["history"] if h["stable"]]
        assert v["step_length_mm"] == max(stable) and v["evaluations"] <= 3
        assert v["limits"] is None and v["falls"] == 0 and v["in_lane_fraction"] >= 0.8
        assert v["direction_deviation_deg_mean"] <= 10.0
        # a step too slow to reach the lane's end in time is no instability: the
        # search goes up from it (the stiff servo's edges walk the start step slowly)
        for h in v["history"]:
            assert h["too_slow"] == ("did not reach x = 1 m in 4 s" in h["reason"]
                                     and "δ" not in h["reason"])
            if h["too_slow"]:
                assert h["step_length_mm"] < v["step_length_mm"]
    assert any(h["too_slow"] for v in band["variants"] for h in v["history"])
    on_disk = json.loads((out / "topspeed.json").read_text())
    assert on_disk["band"]["variants"][1]["constants"] == {
        n: draws[picks[0]][n] for n in SERVO_CONSTANTS}  # a joint draw: all three together
    md = (out / "topspeed.md").read_text()
    assert f"| draw {picks[0]} | gain_scale " in md
    assert "Top stable speed over the robots:" in md and "paper 455 mm/s" in md
    assert "stable by criterion paper." in md
    assert (out / "topspeed_band.png").stat().st_size > 10_000
    c = topspeed_claim(json.loads((out / "topspeed.json").read_text()))
    assert f"criterion paper, 5 check trials, {1 + len(picks)} robots of the posterior" in c.why


def test_band_needs_a_finished_folder(tmp_path):
    r = runner.invoke(app, ["experiment", "topspeed", "--band-only", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "no finished top-speed result" in r.output


@pytest.mark.e2e
def test_band_with_the_reference_limits_of_each_robot(tmp_path):
    """The sensitivity variant sigma-mu-310 on a former run: its limits kept."""
    cfg = TopSpeedConfig(check_trials=5, duration=3.0, band=False)
    out = _finished_folder(tmp_path / "top", cfg)
    search = TopSpeedConfig(band_max_evals=1, band_constants=("stall_torque",),
                            band_limits="reference", criterion="sigma-mu-310", band_draws=2)
    r = run_topspeed_band(out, search)
    band = r["band"]
    assert band["limits"] == "reference" and len(band["variants"]) == 3
    assert band["criterion"] == "sigma-mu-310" and r["limits"]["accel_change"] == 5000.0
    # judged by σ and μ alone: stable although the 3 s trials cannot reach the lane's end
    assert r["best"]["stable"] and not r["best"]["paper_stable"]
    assert "did not reach x = 2.1 m" in r["best"]["paper_reason"]
    fit, *edges = band["variants"]
    # the fit robot keeps the experiment's own limits, those of its check
    assert fit["limits"]["from"] == "fit" and fit["limits"]["accel_change"] == 5000.0
    for v in edges:  # the reference re-measured at 310 mm/s on each edge's robot
        assert v["limits"]["from"] == "reference on this robot"
        assert abs(v["limits"]["reference_speed_mm_s"] - 310.0) <= 0.05 * 310.0
    # a stiffer servo shakes the reference differently: the limits differ by robot
    assert len({v["limits"]["accel_change"] for v in band["variants"]}) == 3
    md = (out / "topspeed.md").read_text()
    assert "re-measured on each robot" in md and "criterion sigma-mu-310" in md
