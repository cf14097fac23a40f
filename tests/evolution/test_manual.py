"""A person with a stopwatch as the evaluator (evolution/manual.py): the answers turned
into the fitness, bad answers asked again, a fall and a trial not walked."""

import io
import json
import math

import pytest
from typer.testing import CliRunner

from zmpgait.cli import app
from zmpgait.evolution.manual import ManualEvaluator
from zmpgait.evolution.robot_loop import RobotLoopConfig
from zmpgait.gait.presets import preset
from zmpgait.measure.metrics import MetricsConfig
from zmpgait.sim.trial import TrialConfig

runner = CliRunner()


def _evaluator(tmp_path, answers):
    it = iter(answers)
    out = io.StringIO()
    ev = ManualEvaluator(TrialConfig(duration=2.0), MetricsConfig(),
                         RobotLoopConfig(distance_mm=1500.0, motion_dir=str(tmp_path)),
                         ask=lambda prompt: (out.write(prompt), next(it))[1], out=out)
    return ev, out


def test_the_stopwatch_figures_make_the_speed_and_the_direction(tmp_path):
    ev, out = _evaluator(tmp_path, ["abc", "-3", "6", "9999", "150", "f", "x"])
    a, b, c = ev.evaluate([preset("zmp-trot")] * 3, [0, 1, 2])
    w = MetricsConfig().weights
    v, dev = 1500 / 6, math.degrees(math.atan2(150, 1500))
    assert a.valid and a.speed_mm_s == pytest.approx(250.0)
    assert a.fitness == pytest.approx(w.speed * v - w.direction * dev)
    assert a.metrics["time_s"] == 6 and a.metrics["offset_mm"] == 150
    assert not b.valid and b.reason == "manual: fell"
    assert not c.valid and c.reason == "manual: not walked"
    text = out.getvalue()
    assert "'abc': allowed: a number from 0.1 to 3600" in text and "'-3': allowed" in text
    assert "'9999': allowed: a number from -1500 to 1500" in text
    played = sorted(p.name for p in tmp_path.iterdir())
    assert played == ["t1.mot", "t2.mot", "t3.mot"]
    assert (tmp_path / "t1.mot").read_text().startswith("#MSq")


def test_a_walk_off_its_direction_is_invalid_as_in_simulation(tmp_path):
    ev, _ = _evaluator(tmp_path, ["6", "1400"])
    (e,) = ev.evaluate([preset("zmp-trot")], [0])
    assert not e.valid and e.reason.startswith("not straight: δ 43.0°")


@pytest.mark.e2e
def test_an_evolution_timed_by_hand_runs_and_keeps_the_answers(tmp_path):
    cfg = tmp_path / "manual.toml"
    cfg.write_text(f'[run]\nevaluator = "manual"\ncheck = false\n\n[robot]\n'
                   f'distance_mm = 2000\nmotion_dir = "{tmp_path / "motions"}"\n')
    answers = "".join(f"{7 + k / 10}\n{10 * k}\n" for k in range(20))
    r = runner.invoke(app, ["evolve", "--config", str(cfg), "--population", "4",
                            "--generations", "1", "--out", str(tmp_path / "run")],
                      input=answers)
    assert r.exit_code == 0, r.output
    rows = [json.loads(line) for line in
            (tmp_path / "run" / "individuals.jsonl").read_text().splitlines()]
    timed = [row for row in rows if row.get("metrics", {}).get("source") == "manual"]
    assert timed and timed[0]["metrics"]["time_s"] == 7.0
    assert "time over 2 m [s]" in r.output

