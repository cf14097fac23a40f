"""The ``ray`` evaluator on real local Ray clusters (2 CPUs): the fitnesses of the
``serial`` backend bit for bit, on one node and on two, through an actor killed
mid-generation, and in a whole evolution run."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

ray = pytest.importorskip("ray")
pytestmark = pytest.mark.e2e  # a Ray cluster per test: end to end

from zmpgait.errors import ParameterError  # noqa: E402
from zmpgait.evolution.config import EvolveConfig, config_from_dict  # noqa: E402
from zmpgait.evolution.evaluators import make_evaluator  # noqa: E402
from zmpgait.evolution.genome import Genome  # noqa: E402
from zmpgait.evolution.ray_backend import RayEvaluator, init_ray  # noqa: E402
from zmpgait.evolution.run import Evolution  # noqa: E402
from zmpgait.gait.presets import zmp_trot  # noqa: E402
from zmpgait.sim.trial import TrialConfig  # noqa: E402

TRIAL = TrialConfig(duration=1.0)
METRICS = EvolveConfig().metrics


def _mixed(n: int = 10) -> list:
    """Gaits perturbed in every gene: some walk, some cannot be planned or fall."""
    g = Genome.preset("zmp", zmp_trot())
    rng = np.random.default_rng(3)
    x0 = g.encode(g.seed)
    return [g.decode(np.clip(x0 + rng.normal(size=g.size) * 0.05 * (g.high - g.low),
                             g.low, g.high)) for _ in range(n)]


def _walking(n: int = 24) -> list:
    """Distinct gaits that all walk (postures perturbed, as zmpgait bench --evolve)."""
    g = Genome.preset("zmp", zmp_trot(), free=["posture.fore_y", "posture.hind_y"])
    rng = np.random.default_rng(0)
    x0 = g.encode(g.seed)
    return [g.decode(x0 + rng.uniform(-1.0, 1.0, x0.size)) for _ in range(n)]


def _scores(evals) -> list:
    """Every field of every evaluation, floats exact (``repr`` round-trips; NaN equals NaN)."""
    return [json.dumps(dataclasses.asdict(e), sort_keys=True) for e in evals]


def _valid(scores) -> list[bool]:
    return [json.loads(s)["valid"] for s in scores]


@pytest.fixture(scope="module")
def serial():
    """Serial-backend results of the two populations: the reference."""
    ev = make_evaluator("serial", TRIAL, METRICS)
    try:
        mixed, walking = _mixed(), _walking()
        yield {"mixed": (mixed, _scores(ev.evaluate(mixed, list(range(len(mixed)))))),
               "walking": (walking, _scores(ev.evaluate(walking, list(range(len(walking))))))}
    finally:
        ev.close()


@pytest.fixture(scope="module")
def _ray_module():
    yield
    if ray.is_initialized():
        ray.shutdown()


@pytest.fixture
def local_ray(_ray_module):
    """One local Ray instance with 2 CPUs for the module (started on first use)."""
    if not ray.is_initialized():
        init_ray("", num_cpus=2)
    yield


def test_ray_gives_the_serial_fitnesses_bit_for_bit(local_ray, serial):
    gaits, ref = serial["mixed"]
    assert any(_valid(ref)) and not all(_valid(ref))
    ev = make_evaluator("ray", TRIAL, METRICS)
    try:
        assert ev.workers == 2 and not ev.started  # the module's Ray, left running
        assert _scores(ev.evaluate(gaits, list(range(len(gaits))))) == ref
        from zmpgait.evolution.evaluate import plannable
        from zmpgait.robot.ers7 import ers7

        robot = ers7()
        assert ev.plannable(gaits) == [plannable(g, robot, TRIAL) for g in gaits]
        assert ev.evaluate([], []) == [] and ev.restarts == 0
    finally:
        ev.close()
    assert ray.is_initialized()


def test_ray_walks_the_serial_backends_randomised_robots(local_ray, serial):
    """Domain randomisation on the actors: each trial's robot drawn from its seed, the
    same K fitnesses as the serial backend's."""
    from zmpgait.evolution.randomized import RandomizedEvaluator
    from zmpgait.sim.randomize import RandomizationConfig

    rand = RandomizationConfig(trials=2)
    gaits = serial["walking"][0][:3]
    out = {}
    for backend in ("serial", "ray"):
        ev = RandomizedEvaluator(make_evaluator(backend, TRIAL, METRICS, rand=rand), rand)
        try:
            out[backend] = [_scores(group) for group in ev.evaluate_trials(gaits, [7, 8, 9])]
        finally:
            ev.close()
    assert out["ray"] == out["serial"]
    assert out["serial"][0][0] != out["serial"][0][1]  # two robots, two trials


def test_an_actor_killed_mid_generation_loses_no_individual(local_ray, serial):
    gaits, ref = serial["walking"]
    assert all(_valid(ref)) and len(set(ref)) == len(ref)  # every individual tells apart
    ev = RayEvaluator(TRIAL, METRICS, workers=2)
    out: dict = {}
    try:
        pids = ev.pids()  # both started: the generation starts at once
        run = threading.Thread(target=lambda: out.update(
            r=ev.evaluate(gaits, list(range(len(gaits))))))
        run.start()
        time.sleep(0.4)  # the first chunks (~6 trials each, ~0.6 s) are rolling out
        alive = run.is_alive()
        os.kill(pids[0], signal.SIGKILL)
        assert alive  # the generation was under way
        run.join(timeout=120)
        assert not run.is_alive()
        assert _scores(out["r"]) == ref  # nothing lost, nothing twice, nothing changed
        assert ev.restarts == 1
        new = ev.pids()
        assert pids[0] not in new and pids[1] in new
        assert _scores(ev.evaluate(gaits[:4], [0, 1, 2, 3])) == ref[:4]  # the new actor works
    finally:
        ev.close()


def test_a_chunk_lost_too_often_stops_the_run_with_one_line(local_ray, serial, monkeypatch):
    from zmpgait.evolution import ray_backend
    from zmpgait.evolution.evaluate import WorkerError

    monkeypatch.setattr(ray_backend, "WORKER_RETRIES", 0)
    gaits, _ = serial["walking"]
    ev = RayEvaluator(TRIAL, METRICS, workers=2)
    try:
        pid = ev.pids()[1]
        os.kill(pid, signal.SIGKILL)  # before the round: its chunk is lost, whatever the timing
        for _ in range(100):
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        with pytest.raises(WorkerError) as err:
            ev.evaluate(gaits, list(range(len(gaits))))
        msg = str(err.value)
        assert "\n" not in msg and "died 1 times evaluating individuals" in msg
        assert "--resume" in msg
    finally:
        ev.close()


def test_the_address_is_checked(tmp_path):
    for bad, words in (({"address": "h:1"}, "is for evaluator = 'ray'"),
                       ({"evaluator": "ray", "address": "no spaces"}, "not a Ray address"),
                       ({"evaluator": "ray", "address": 6379}, "must be a string")):
        with pytest.raises(ParameterError, match=words):
            config_from_dict({"run": bad})
    cfg = config_from_dict({"run": {"evaluator": "ray", "address": "10.0.0.1:6379"}})
    assert 'address = "10.0.0.1:6379"' in cfg.to_toml()
    assert "address" not in EvolveConfig().to_toml()  # other runs' config files as before
    # nothing listens there: one line at once, no run folder left behind
    res = subprocess.run([sys.executable, "-m", "zmpgait.cli", "evolve", "--evaluator", "ray",
                          "--address", "127.0.0.1:1", "--out", str(tmp_path / "run"),
                          "--no-progress"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "cannot reach a Ray cluster" in res.stderr
    assert not (tmp_path / "run").exists()


SMALL = {"run": {"genome": "zmp", "seed": 3, "threads": 2},
         "ga": {"population": 4, "generations": 2}, "trial": {"duration": 1.0}}


def test_an_evolution_on_ray_writes_the_process_evaluators_run(local_ray, tmp_path):
    files = {}
    for name in ("process", "ray"):
        cfg = config_from_dict(dict(SMALL, run=dict(SMALL["run"], evaluator=name)))
        summary = Evolution(cfg, tmp_path / name).run()
        assert summary["worker_restarts"] == 0
        files[name] = (tmp_path / name / "individuals.jsonl").read_text()
    assert files["ray"] == files["process"]
    rows = [json.loads(line) for line in files["ray"].splitlines()]
    assert rows and {r["kind"] for r in rows} >= {"seed", "child"}
    assert (tmp_path / "ray" / "config.toml").read_text().count('evaluator = "ray"') == 1


def test_two_nodes_give_the_same_fitnesses(_ray_module, serial):
    """A Ray cluster of two nodes (1 CPU each), reached by its address; last in
    this file: it replaces the module's local Ray instance."""
    from ray.cluster_utils import Cluster

    if ray.is_initialized():
        ray.shutdown()
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        gaits, ref = serial["mixed"]
        ev = make_evaluator("ray", TRIAL, METRICS, address=cluster.address)
        try:
            assert ev.started and ev.workers == 2
            assert len(set(ev.nodes())) == 2  # one actor per node
            assert _scores(ev.evaluate(gaits, list(range(len(gaits))))) == ref
        finally:
            ev.close()
        assert not ray.is_initialized()
    finally:
        cluster.shutdown()


def test_node_scaling_bench_spreads_the_actors_over_the_nodes(_ray_module):
    """zmpgait bench --evolve --evaluator ray --nodes 2, at a tiny size (a fresh local
    cluster per size; after the two-node test, which also replaces the module's Ray)."""
    from zmpgait.bench.ray_nodes import format_node_scaling, run_node_scaling

    r = run_node_scaling(nodes=2, threads=2, duration=1.0, repeats=1, trials=4)
    assert [row["nodes"] for row in r.rows] == [1, 2] and r.cpus_per_node == 1
    assert [row["actors_per_node"] for row in r.rows] == [[1], [1, 1]]
    assert r.rows[0]["vs_one_node"] == 1.0
    for row in r.rows:
        assert row["ray_trials_per_s"] > 0 and row["process_trials_per_s"] > 0
        assert row["efficiency"] == pytest.approx(row["vs_one_node"] / row["nodes"])
    assert "vs 1 node" in format_node_scaling(r)
    assert not ray.is_initialized()
    with pytest.raises(ParameterError, match=r"--nodes 0"):
        run_node_scaling(nodes=0)
