"""The robot in the loop (evolution/robot_loop.py) against its simulated robot
(``zmpgait robot-sim``): the same evolution as in process with noise off, the
same again through a lost reply, a crash and a pause, and the protocol's errors."""

import json
import math
import sys
import textwrap

import pytest
from typer.testing import CliRunner

from zmpgait.cli import app
from zmpgait.errors import ParameterError
from zmpgait.evolution.config import load_config
from zmpgait.evolution.evaluate import WorkerError
from zmpgait.evolution.robot_loop import CommandEvaluator, RobotLoopConfig
from zmpgait.gait.presets import preset
from zmpgait.measure.metrics import MetricsConfig
from zmpgait.sim.trial import TrialConfig

runner = CliRunner()
SIM = [sys.executable, "-m", "zmpgait", "robot-sim"]


def _config(path, command, **robot):
    extra = "".join(f"{k} = {json.dumps(v)}\n" for k, v in robot.items())
    path.write_text(f'[run]\nevaluator = "command"\ncheck = false\n\n[robot]\n'
                    f"command = {json.dumps(command)}\n{extra}")
    return path


def _evolve(tmp_path, name, *config):
    out = tmp_path / name
    r = runner.invoke(app, ["evolve", *config, "--population", "4", "--generations", "1",
                            "--out", str(out)])
    return r, out


def _fitnesses(folder):
    return [json.loads(line).get("fitness")
            for line in (folder / "individuals.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("plain")
    plain = tmp / "plain.toml"
    plain.write_text("[run]\ncheck = false\n")
    r, out = _evolve(tmp, "plain", "--config", str(plain))
    assert r.exit_code == 0, r.output
    return out


@pytest.mark.e2e
def test_an_evolution_through_the_simulated_robot_equals_the_one_in_process(tmp_path,
                                                                            in_process):
    r, out = _evolve(tmp_path, "robot", "--config", str(_config(tmp_path / "c.toml", SIM)))
    assert r.exit_code == 0, r.output
    assert _fitnesses(out) == _fitnesses(in_process)
    a, b = (json.loads((f / "summary.json").read_text()) for f in (out, in_process))
    assert a["best_fitness"] == b["best_fitness"] and a["best_gait"] == b["best_gait"]
    assert "[robot]" in (out / "config.toml").read_text()


@pytest.mark.e2e
def test_it_survives_a_lost_reply_a_crash_and_a_pause(tmp_path, in_process):
    once = tmp_path / "faults.json"
    cmd = [*SIM, "--lose", "2", "--crash", "5", "--pause", "3:0.2", "--once-file", str(once)]
    r, out = _evolve(tmp_path, "faulty", "--config",
                     str(_config(tmp_path / "c.toml", cmd, timeout_s=3, retries=2)))
    assert r.exit_code == 0, r.output
    assert "no reply within 3 s" in r.output and "the program exited (status 3)" in r.output
    assert "robot asks for a pause of 0.2 s" in r.output
    assert json.loads(once.read_text()) | {"lost": True, "crashed": True, "paused": True} == \
        json.loads(once.read_text())
    assert _fitnesses(out) == _fitnesses(in_process)


@pytest.mark.e2e
def test_with_noise_it_completes_and_measures_otherwise(tmp_path, in_process):
    r, out = _evolve(tmp_path, "noisy", "--config",
                     str(_config(tmp_path / "c.toml", [*SIM, "--noise", "0.05"])))
    assert r.exit_code == 0, r.output
    a, b = _fitnesses(out), _fitnesses(in_process)
    assert len(a) == len(b) and a != b

    def infeasible_of_the_first_generation(folder):  # the same gaits in both runs
        recs = [json.loads(line) for line in
                (folder / "individuals.jsonl").read_text().splitlines()]
        return [r["reason"].startswith("infeasible") for r in recs if r["generation"] == 0]
    # the same gaits infeasible (noise changes the measured terms, and so which gaits
    # the later generations breed, not what can be planned)
    assert infeasible_of_the_first_generation(out) == \
        infeasible_of_the_first_generation(in_process)


def test_a_program_that_always_crashes_stops_the_run_on_one_line(tmp_path):
    r, _ = _evolve(tmp_path, "gone", "--config",
                     str(_config(tmp_path / "c.toml", [*SIM, "--crash", "1"], retries=1)))
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert "gave no result for t1 after 2 tries (the program exited (status 3))" in r.output


@pytest.mark.parametrize(("text", "message"), [
    ('[run]\nevaluator = "command"\n', "needs the program to run: a [robot] table"),
    ('[robot]\ncommand = ["x"]\n', "[robot] is for run.evaluator = 'command' or 'manual'"),
    ('[run]\nevaluator = "command"\n[robot]\ncommand = []\n',
     "run.evaluator = 'command' needs robot.command"),
    ('[run]\nevaluator = "command"\n[robot]\ncommand = [1]\n',
     "robot.command = [1]; allowed: the program"),
    ('[run]\nevaluator = "command"\n[robot]\ncommand = ["x"]\ntimeout_s = 0\n',
     "robot.timeout_s = 0 is out of bounds; allowed [0.1, 86400] s"),
    ('[run]\nevaluator = "command"\n[robot]\ncommand = ["x"]\nport = 1\n',
     "unknown key robot.'port'"),
    ('[run]\nevaluator = "command"\n[robot]\ncommand = ["/no/such/robot"]\n',
     "cannot start: No such file or directory"),
])
def test_a_bad_robot_table_is_refused_on_one_line(tmp_path, text, message):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    r, out = _evolve(tmp_path, "bad", "--config", str(cfg))
    assert r.exit_code == 2 and message in r.output, r.output
    assert "Traceback" not in r.output and not out.exists()


def _fake(tmp_path, body):
    """A program speaking the protocol as ``body`` says (Python, reading msg lines)."""
    script = tmp_path / "robot.py"
    script.write_text("import json, sys\n"
                      "def send(m):\n    print(json.dumps(m), flush=True)\n"
                      "for line in sys.stdin:\n    msg = json.loads(line)\n"
                      + textwrap.indent(textwrap.dedent(body).strip("\n"), "    ") + "\n")
    return [sys.executable, str(script)]


def test_a_failed_trial_is_invalid_and_a_pause_is_capped(tmp_path):
    cmd = _fake(tmp_path, """
            if msg["type"] == "hello":
                send({"type": "hello", "protocol": "zmpgait-robot/1", "robots": 2})
            elif msg["type"] == "trial" and msg["id"] == "t1":
                send({"type": "pause", "seconds": 1e6, "reason": "battery"})
                send({"type": "result", "id": "t1", "status": "failed", "reason": "fell off"})
            elif msg["type"] == "trial":
                assert open(msg["motion"]).read().startswith("# zmpgait: ramp_in_s")
                send({"type": "result", "id": msg["id"], "status": "ok", "terms": {
                    "speed_mm_s": 250.0, "direction_deviation_deg": 2.0,
                    "accel_change": 5.0, "frame_loss": 0.1, "fell_at_s": None}})
            else:
                break
    """)
    ev = CommandEvaluator(TrialConfig(duration=2.0), MetricsConfig(),
                          RobotLoopConfig(command=tuple(cmd), max_pause_s=0.05))
    try:
        assert ev.robots == 2
        a, b = ev.evaluate([preset("zmp-trot")] * 2, [1, 2])
    finally:
        ev.close()
    assert not a.valid and a.reason == "robot: fell off" and a.fitness == -math.inf
    w = MetricsConfig().weights
    assert b.valid and b.fitness == pytest.approx(
        w.speed * 250 - w.direction * 2 - w.accel_change * 5 - w.frame_loss * 0.1)
    assert b.metrics["direction_deviation_deg"] == 2.0 and b.metrics["source"] == "robot"


def test_another_protocol_is_refused(tmp_path):
    cmd = _fake(tmp_path, """
            send({"type": "hello", "protocol": "zmpgait-robot/9"})
    """)
    with pytest.raises(WorkerError, match="speaks 'zmpgait-robot/9'; this zmpgait speaks"):
        CommandEvaluator(TrialConfig(duration=2.0), MetricsConfig(),
                         RobotLoopConfig(command=tuple(cmd), timeout_s=5))


def test_the_robot_table_round_trips_through_the_config_file(tmp_path):
    cfg = load_config(_config(tmp_path / "c.toml", SIM, timeout_s=30, retries=4))
    assert cfg.robot == RobotLoopConfig(command=tuple(SIM), timeout_s=30, retries=4)
    (tmp_path / "again.toml").write_text(cfg.to_toml())
    assert load_config(tmp_path / "again.toml") == cfg
    with pytest.raises(ParameterError,
                       match=r"robot\.retries = -1 is out of bounds; allowed \[0, 100\]"):
        RobotLoopConfig(command=("x",), retries=-1)


@pytest.mark.e2e
def test_a_run_stopped_by_its_robot_resumes_to_the_uninterrupted_result(tmp_path):
    # the program serves 11 trials, then exits; with no retries the run stops in its
    # second generation; resumed (a fresh program), it ends where one in process ends
    cfg = _config(tmp_path / "c.toml", [*SIM, "--crash", "12"], retries=0)
    out = tmp_path / "robot"
    args = ["--population", "4", "--generations", "3"]
    r = runner.invoke(app, ["evolve", "--config", str(cfg), *args, "--out", str(out)])
    assert r.exit_code == 2 and "gave no result" in r.output, r.output
    done = len((out / "generations.jsonl").read_text().splitlines())
    assert 1 <= done < 3
    r = runner.invoke(app, ["evolve", "--resume", str(out)])
    assert r.exit_code == 0, r.output
    plain = tmp_path / "plain.toml"
    plain.write_text("[run]\ncheck = false\n")
    ref = tmp_path / "ref"
    r = runner.invoke(app, ["evolve", "--config", str(plain), *args, "--out", str(ref)])
    assert r.exit_code == 0, r.output
    a, b = (json.loads((f / "summary.json").read_text()) for f in (out, ref))
    assert a["best_fitness"] == b["best_fitness"] and a["best_gait"] == b["best_gait"]
    assert _fitnesses(out) == _fitnesses(ref)


@pytest.mark.e2e
def test_raw_logs_are_measured_as_a_simulated_trial_is(tmp_path, in_process):
    # the simulated robot answers with its accelerometer, head gyro and positions;
    # zmpgait measures v, δ, σ, μ from them with the simulation's own functions
    r, out = _evolve(tmp_path, "logs", "--config",
                     str(_config(tmp_path / "c.toml", [*SIM, "--logs"])))
    assert r.exit_code == 0, r.output
    assert _fitnesses(out) == _fitnesses(in_process)
