"""The feasibility screen's plans are the trials' plans: planned once, same results."""

import dataclasses

import pytest

from zmpgait.bench.throughput import bench_population
from zmpgait.evolution import evaluate as ev
from zmpgait.evolution.config import EvolveConfig
from zmpgait.evolution.evaluators import make_evaluator
from zmpgait.sim.trial import TrialConfig

TRIAL = TrialConfig(duration=1.0)


@pytest.mark.parametrize("backend", ["serial", "process"])
def test_screened_gaits_walk_their_screen_plans_with_identical_results(backend, monkeypatch):
    gaits, seeds = bench_population(4)
    metrics = EvolveConfig().metrics
    fresh = make_evaluator(backend, TRIAL, metrics, threads=2)
    try:
        expected = fresh.evaluate(gaits, seeds)
    finally:
        fresh.close()
    screened = make_evaluator(backend, TRIAL, metrics, threads=2)
    try:
        # the screen sees the candidates unnamed; the round names them
        assert screened.plannable([dataclasses.replace(g, name="x") for g in gaits]) == [""] * 4
        planned = screened.plans.take(gaits)
        assert all(p is not None and p.trial == TRIAL for p in planned)
        screened.plans.keep(gaits, [("", p) for p in planned])
        if backend == "serial":  # no planner is made again
            calls = []
            real = ev.plan.__globals__["trial_controls"]
            monkeypatch.setitem(ev.plan.__globals__, "trial_controls",
                                lambda *a: calls.append(1) or real(*a))
        got = screened.evaluate(gaits, seeds)
        if backend == "serial":
            assert calls == []
        assert screened.plans.take(gaits) == [None] * 4  # used once, then forgotten
    finally:
        screened.close()
    for a, b in zip(got, expected, strict=True):
        assert (a.fitness, a.valid, a.reason, a.speed_mm_s) == (b.fitness, b.valid, b.reason,
                                                                b.speed_mm_s)
        assert a.metrics == b.metrics and a.terms == b.terms


def test_a_plan_for_another_trial_is_not_used():
    gaits, seeds = bench_population(1)
    _, p = ev.plan(gaits[0], ev.Simulator(nthread=0).robot, TrialConfig(duration=2.0))
    cache = ev.PlanCache()
    cache.keep(gaits, [("", p)])
    sim = ev.Simulator(nthread=0)
    try:
        out = ev.evaluate_gaits(sim, gaits, seeds, TRIAL, EvolveConfig().metrics,
                                cache.take(gaits))
    finally:
        sim.close()
    assert out[0].valid  # planned afresh for its own 1-s trial
    with pytest.raises(RuntimeError, match="planned for"):
        p.joint_targets(TRIAL_T := __import__("numpy").zeros(3), TRIAL_T)
