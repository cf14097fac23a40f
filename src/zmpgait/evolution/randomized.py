"""The robust fitness: each individual walks K randomised trials, scored together.

:class:`RandomizedEvaluator` wraps any evaluator backend whose trials are
randomised (``make_evaluator(..., rand=cfg)``: serial, threaded, process or
Ray, each running :class:`~zmpgait.sim.randomize.RandomizedSimulator` trials).
Every individual of seed ``s`` walks ``rand.trials`` (K) trials seeded
:func:`~zmpgait.evolution.objective.repeat_seeds` ``([s], K)``; each trial's
robot and carpet are drawn from its seed alone, so the K fitnesses, and their
aggregate, are the same on every backend, bit for bit.

The aggregate is the mean or a lower quantile (:func:`aggregate`). A trial
that falls (or diverges, or cannot be planned) counts as the worst fitness,
``-inf``: a robust objective must rank a gait that falls on some robots below
one that never does, whatever its speed elsewhere. The mean is then ``-inf``
(the individual invalid, as :class:`~zmpgait.evolution.objective.ObjectiveEvaluator`
with repeats makes it); a quantile ``q`` tolerates falls on fewer than about
a share ``q`` of the robots and scores the rest by their bad tail.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from zmpgait.evolution.evaluate import Evaluation, Evaluator
from zmpgait.evolution.objective import repeat_seeds
from zmpgait.gait.params import GaitParams
from zmpgait.sim.randomize import RandomizationConfig


def aggregate(fitness: Sequence[float], cfg: RandomizationConfig) -> float:
    """The mean or the ``cfg.quantile`` quantile (NumPy's default, linear) of
    ``fitness``; ``-inf`` entries (falls) are the worst values: the mean is then
    ``-inf``, and a quantile whose interpolation touches one is ``-inf``."""
    x = np.sort(np.asarray(fitness, float))
    if x.size == 0:
        return -math.inf
    if cfg.aggregate == "mean":
        return float(np.mean(x)) if np.all(np.isfinite(x)) else -math.inf
    lo = math.floor((x.size - 1) * cfg.quantile)  # the lower neighbour of the interpolation
    if not np.isfinite(x[lo]):
        return -math.inf
    return float(np.quantile(x, cfg.quantile))


class RandomizedEvaluator:
    """An evaluator (:class:`~zmpgait.evolution.evaluate.Evaluator`) of the robust
    fitness (module doc) over ``inner``, a backend made with ``rand=rand``.

    Args:
        inner: the backend that runs the trials (its trials randomised).
        rand: K (``rand.trials``) and the aggregation.
    """

    def __init__(self, inner: Evaluator, rand: RandomizationConfig) -> None:
        self.inner, self.rand = inner, rand
        self.trials_run = 0

    def evaluate_trials(self, gaits: Sequence[GaitParams],
                        seeds: Sequence[int]) -> list[list[Evaluation]]:
        """Every individual's K trial evaluations, unaggregated."""
        k = self.rand.trials
        many = [g for g in gaits for _ in range(k)]
        out = self.inner.evaluate(many, repeat_seeds(seeds, k))
        self.trials_run += len(many)
        return [out[i * k:(i + 1) * k] for i in range(len(gaits))]

    def evaluate(self, gaits: Sequence[GaitParams], seeds: Sequence[int]) -> list[Evaluation]:
        return [self.combine(group) for group in self.evaluate_trials(gaits, seeds)]

    def plannable(self, gaits: Sequence[GaitParams]) -> list[str]:
        # The controls are planned for the nominal robot: randomisation does not change them.
        return self.inner.plannable(gaits)

    def combine(self, group: list[Evaluation]) -> Evaluation:
        """One individual's evaluation from its K trials."""
        n = len(group)
        fitness = aggregate([e.fitness if e.valid else -math.inf for e in group], self.rand)
        ok = [e for e in group if e.valid]
        falls = n - len(ok)
        metrics: dict[str, Any] = {"randomized_trials": n, "invalid_trials": falls,
                                   "trial_fitness": [e.fitness if e.valid else None
                                                     for e in group]}
        speed = math.nan
        terms: dict = {}
        if ok:
            speed = float(np.mean([e.speed_mm_s for e in ok]))
            for key in ("accel_change", "frame_loss", "direction_deviation", "path_speed_mm_s"):
                vals = [e.metrics.get(key) for e in ok]
                if all(isinstance(v, int | float) for v in vals):
                    metrics[key] = float(np.mean(vals))
            metrics["speed_mm_s"] = speed
            metrics["speed_std_mm_s"] = float(np.std([e.speed_mm_s for e in ok]))
            terms = {name: dict(t, value=float(np.mean([e.terms[name]["value"] for e in ok])),
                                contribution=float(np.mean([e.terms[name]["contribution"]
                                                            for e in ok])))
                     for name, t in ok[0].terms.items()}
        if math.isfinite(fitness):
            return Evaluation(fitness, True, "", terms, speed, metrics)
        first = next((e.reason for e in group if not e.valid), "")
        return Evaluation(-math.inf, False,
                          f"{falls} of {n} randomised trials invalid ({first})", terms, speed,
                          metrics)

    def close(self) -> None:
        self.inner.close()
