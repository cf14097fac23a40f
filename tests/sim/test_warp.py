"""The warp evaluator (MuJoCo Warp, here on Warp's CPU device) against the C backend.

Single precision: agreement within the trial-to-trial noise, not bitwise.
"""

import dataclasses
import importlib.util
import json

import numpy as np
import pytest

from zmpgait.bench.throughput import AGREEMENT, agreement, bench_population
from zmpgait.errors import ParameterError
from zmpgait.evolution.config import EvolveConfig
from zmpgait.evolution.evaluate import Evaluation
from zmpgait.evolution.evaluators import make_evaluator
from zmpgait.gait.presets import preset
from zmpgait.sim.randomize import RandomizationConfig
from zmpgait.sim.trial import TrialConfig

pytestmark = pytest.mark.skipif(importlib.util.find_spec("mujoco_warp") is None,
                                reason="MuJoCo Warp is not installed (pip install "
                                       "'zmpgait[warp]'; make install installs it)")

TRIAL = TrialConfig(duration=4.0)


def _both(gaits, seeds, rand=None, trial=TRIAL):
    metrics = EvolveConfig().metrics
    out = []
    for name in ("warp", "serial"):
        ev = make_evaluator(name, trial, metrics, rand=rand)
        try:
            out.append(ev.evaluate(gaits, seeds))
        finally:
            ev.close()
    return out


@pytest.fixture(scope="module")
def population():
    """Walking ZMP trots, and gaits the C backend judges invalid (they veer off)."""
    gaits, seeds = bench_population(6)
    gaits += [preset("tekkotsu-default"), preset("runswift-normal-l20")]
    seeds += [6, 7]
    return gaits, seeds, *_both(gaits, seeds)


def test_warp_agrees_with_c_within_the_trial_noise(population):
    _gaits, _seeds, warp, c = population
    a = agreement(warp, c)
    assert a["same_validity"] and a["trials_compared"] == 6
    assert [e.valid for e in c] == [True] * 6 + [False] * 2
    assert a["speed_mean_rel_diff"] <= AGREEMENT["speed"][1]
    assert a["accel_change_mean_rel_diff"] <= AGREEMENT["accel_change"][1]
    assert a["agrees_with_c"] is True
    for w, x in zip(warp, c, strict=True):  # trials too, and the reasons of the invalid
        assert w.reason.split(":")[0] == x.reason.split(":")[0]
        if x.valid:
            assert w.speed_mm_s == pytest.approx(x.speed_mm_s, rel=0.03)


def test_warp_batches_randomised_robots_as_per_world_fields():
    """Randomised trials (masses, frictions, servo constants per seed) run as one
    batch and agree with the C backend's trials of the same seeds, trial for
    trial: the median trial within the agreement's speed tolerance (a robot
    per world that did not get its own fields would part on every trial; one
    trial of four may part where the engines' last bits tip a slip: seed 12 of
    zmp-trot walks 245 against 228 mm/s, the other three agree within 0.1 %)."""
    rand = dataclasses.replace(RandomizationConfig(), trials=1)
    g = preset("zmp-trot")
    warp, c = _both([g] * 4, [11, 12, 13, 14], rand=rand)
    a = agreement(warp, c)
    assert a["same_validity"] and a["trials_compared"] == 4, a
    assert a["speed_trial_rel_diff_median"] <= AGREEMENT["speed"][1], a
    assert a["accel_change_trial_rel_diff_median"] <= AGREEMENT["accel_change"][1], a
    # the robots do differ: C's speeds spread well beyond a trial's warp-C difference
    speeds = np.array([e.speed_mm_s for e in c])
    apart = np.median([abs(w.speed_mm_s - x.speed_mm_s) for w, x in zip(warp, c, strict=True)])
    assert np.ptp(speeds) > 10 * apart


def test_warp_groups_models_it_cannot_batch():
    """Models that differ in a field MuJoCo Warp keeps shared by every world run
    as separate batches, and models differing only in sleep-only fields do not."""
    import copy

    from zmpgait.sim.warp_rollout import WarpSimulator

    with WarpSimulator() as sim:
        a, b = sim.model, copy.copy(sim.model)
        b.geom_friction[0, 0] = 0.5  # per-world field: one batch
        assert [rows for rows, _ in sim._groups([a, b, a])] == [[0, 1, 2]]
        c = copy.copy(sim.model)
        c.dof_length[:] *= 2.0  # used by sleeping bodies only: this world has none
        assert [rows for rows, _ in sim._groups([a, c])] == [[0, 1]]
        d = copy.copy(sim.model)
        d.geom_condim[0] = 3  # shared by every world in MuJoCo Warp: its own batch
        assert [rows for rows, _ in sim._groups([a, d, a, b])] == [[0, 2], [1], [3]]


def test_a_diverged_world_reads_as_cs_reset():
    """A world whose state turns non-finite is marked as C's MuJoCo marks a
    diverged simulation: its time restarts, so the trace reports the instant."""
    from zmpgait.sim.warp_rollout import WarpSimulator

    with WarpSimulator() as sim:
        nq, nv, dt = sim.model.nq, sim.model.nv, sim.model.opt.timestep
        state = np.zeros((2, 40, sim.nstate))
        state[:, :, 0] = dt * np.arange(1, 41)
        sens = np.ones((2, 40, sim.model.nsensordata))
        state[1, 25, 1 + nq] = np.nan  # a velocity of world 1 at step 25
        sim._mark_diverged(state, sens, nq, nv)
        assert np.all(np.diff(state[0, :, 0]) > 0) and np.all(sens[0] == 1)
        assert np.flatnonzero(np.diff(state[1, :, 0]) <= 0).tolist() == [24]
        assert np.isfinite(state[1]).all() and np.all(sens[1, 25:] == 0)


def test_warp_evaluator_missing_says_how_to_install(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "mujoco_warp" else real(name, *a))
    with pytest.raises(ParameterError, match=r"pip install 'zmpgait\[warp\]'"):
        make_evaluator("warp", TRIAL, EvolveConfig().metrics)


def test_agreement_fails_on_a_validity_mismatch_or_a_biased_speed():
    def ev(speed, sigma, valid=True):
        return Evaluation(1.0, valid, "" if valid else "fell", speed_mm_s=speed,
                          metrics={"speed_mm_s": speed, "accel_change": sigma})

    c = [ev(300.0, 4.0), ev(310.0, 5.0)]
    assert agreement([ev(301.0, 4.1), ev(311.0, 5.0)], c)["agrees_with_c"]
    assert not agreement([ev(301.0, 4.1), ev(311.0, 5.0, valid=False)], c)["agrees_with_c"]
    assert not agreement([ev(306.0, 4.0), ev(317.0, 5.0)], c)["agrees_with_c"]  # 2 % faster
    assert not agreement([ev(300.0, 4.5), ev(310.0, 5.5)], c)["agrees_with_c"]  # σ 11 % up


@pytest.mark.e2e
def test_bench_evolve_warp_reports_its_agreement():
    from typer.testing import CliRunner

    from zmpgait.cli import app

    r = CliRunner().invoke(app, ["bench", "--evolve", "--evaluator", "warp", "--repeats", "1",
                                 "--duration", "1", "--trials", "4", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert out["evaluator"] == "warp" and out["baseline"] == "process"
    assert out["agrees_with_c"] is True and out["trials_compared"] == 4
    assert out["device"].startswith(("cpu", "cuda"))


@pytest.mark.e2e
def test_evolve_runs_on_the_warp_evaluator(tmp_path):
    from typer.testing import CliRunner

    from zmpgait.cli import app

    out = tmp_path / "run"
    r = CliRunner().invoke(app, ["evolve", "--evaluator", "warp", "--generations", "1",
                                 "--population", "4", "--out", str(out), "--json",
                                 "--no-progress"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.output)
    assert s["trials"] > 4 and s["best_fitness"] >= s["seed_fitness"]  # elitist
    assert (out / "best_gait.toml").is_file() and s["check"]["falls"] == 0
