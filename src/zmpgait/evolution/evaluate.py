"""Evaluation of gait populations: what every evaluator computes, and the
simulator-backed ones (``serial``, ``threaded``, ``warp``).

The evaluators are chosen by name in :mod:`zmpgait.evolution.evaluators`
(its registry); the ``process`` evaluator is :mod:`zmpgait.evolution.process`,
the ``ray`` one :mod:`zmpgait.evolution.ray_backend`. Every backend computes
the same :func:`evaluate_gaits` on the same inputs, and
a trial's physics does not depend on the thread or process that runs it, so
all backends give bit-identical fitnesses (tests/evolution/test_evolve.py).

- ``serial``: one :class:`~zmpgait.sim.trial.Simulator` on the calling thread;
- ``threaded``: one Simulator whose rollout threads span all cores;
- ``process`` (the default of ``zmpgait evolve``; :mod:`.process`): a pool of worker
  processes, one single-threaded Simulator each, every worker taking a
  contiguous share of the population; the Python part of each evaluation
  (decoding, ZMP plan, IK, trace, metrics) then runs in parallel too, which
  ``zmpgait bench --evolve`` measures as 5-10 % more throughput than
  ``threaded`` on 2 cores. Workers exit when their parent dies, even by SIGKILL;
- ``ray``: actors on a Ray cluster, one single-threaded Simulator each
  (:mod:`zmpgait.evolution.ray_backend`; needs ``pip install 'zmpgait[ray]'``);
- ``warp``: every trial of a call as one MuJoCo Warp batch of worlds, on the
  GPU when there is one, else on Warp's CPU device
  (:mod:`zmpgait.sim.warp_rollout`; needs ``pip install 'zmpgait[warp]'``).
  Single precision: its fitnesses agree with the others' within the
  trial-to-trial noise, not bit for bit (``zmpgait bench --evolve --evaluator
  warp`` says by how much: ``agrees_with_c``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

from zmpgait.errors import ZmpgaitError
from zmpgait.gait.params import GaitParams
from zmpgait.gait.planners import PlannedTrial
from zmpgait.measure.metrics import MetricsConfig, measure
from zmpgait.robot.ers7 import RobotDescription
from zmpgait.sim.randomize import RandomizationConfig, RandomizedSimulator
from zmpgait.sim.trace import Trace
from zmpgait.sim.trial import Simulator, TrialConfig, TrialFailure, trial_controls


@dataclass(frozen=True)
class Evaluation:
    """Outcome of one individual's trial.

    Attributes:
        fitness: the fitness, ``-inf`` when invalid.
        valid: False if infeasible, fallen or unstable.
        reason: why it is invalid ("" if valid).
        terms: fitness terms, name -> {value, unit, weight, contribution}.
        speed_mm_s: measured speed (NaN if the trial did not run).
        metrics: every metric of the trial (empty if it did not run).
    """

    fitness: float
    valid: bool
    reason: str
    terms: dict = field(default_factory=dict)
    speed_mm_s: float = math.nan
    metrics: dict = field(default_factory=dict)


def evaluate_gaits(sim: Simulator, gaits: Sequence[GaitParams], seeds: Sequence[int],
                   trial: TrialConfig, metrics: MetricsConfig,
                   planned: Sequence[PlannedTrial | None] | None = None) -> list[Evaluation]:
    """Walk every gait once (its own planner) and score it.

    Planning and scoring run inside the simulator's pipeline, overlapping the
    rollouts of neighbouring chunks. A gait with a ``planned`` entry for this
    trial (the feasibility screen's, :func:`plan`) walks those targets
    instead of being planned again: the same targets, computed once.
    """
    from zmpgait.gait.planners import make_planner

    def score(i: int, tr: Trace) -> Evaluation:
        m = measure(tr, gaits[i].timing.period, metrics, sim.robot)
        d = m.as_dict()
        return Evaluation(fitness=m.fitness.total, valid=m.fitness.valid,
                          reason=m.fitness.reason, terms=d["fitness_terms"],
                          speed_mm_s=m.speed_mm_s,
                          metrics={k: v for k, v in d.items() if k != "fitness_terms"})

    factories: list = [functools.partial(make_planner, g, sim.robot) for g in gaits]
    for i, p in enumerate(planned or ()):
        if p is not None and p.trial == trial:
            factories[i] = p
    out = sim.run(factories, trial, seeds, post=score)
    return [Evaluation(-math.inf, False, r.reason) if isinstance(r, TrialFailure) else r
            for r in out]


def plan(gait: GaitParams, robot: RobotDescription,
         trial: TrialConfig) -> tuple[str, PlannedTrial | None]:
    """``gait`` planned for ``trial`` (its own planner, every paw target of
    every motion frame reachable): ``("", the targets)``, or why it cannot be
    and ``None``; the check a trial makes before its rollout, without the rollout."""
    from zmpgait.gait.planners import make_planner

    try:
        planner = make_planner(gait, robot)
        targets = trial_controls(planner, trial, robot.motion_frame)
    except ValueError as exc:  # InfeasibleGait, ParameterError
        return str(exc), None
    return "", PlannedTrial(planner.pose, targets, trial)


def plannable(gait: GaitParams, robot: RobotDescription, trial: TrialConfig) -> str:
    """Why ``gait`` cannot be planned for ``trial``, or ``""`` if it can (:func:`plan`)."""
    return plan(gait, robot, trial)[0]


def _plan_key(gait: GaitParams) -> GaitParams:
    """A gait as the screen's plans are looked up: its parameters, not its name
    (the GA names a candidate only once it joins the population)."""
    return dataclasses.replace(gait, name="")


class PlanCache:
    """The feasibility screen's plans, kept until the next evaluation takes them.

    An evaluator's :meth:`plannable` stores each plan it made; its
    :meth:`evaluate` hands them to the trials of the same gaits and forgets
    them all, so a plan lives for one GA round at most.
    """

    def __init__(self) -> None:
        self._plans: dict[GaitParams, PlannedTrial] = {}

    def keep(self, gaits: Sequence[GaitParams],
             results: Sequence[tuple[str, PlannedTrial | None]]) -> list[str]:
        """Store the plans of ``results`` (from :func:`plan`); return the reasons."""
        for g, (_, p) in zip(gaits, results, strict=True):
            if p is not None:
                self._plans[_plan_key(g)] = p
        return [why for why, _ in results]

    def take(self, gaits: Sequence[GaitParams]) -> list[PlannedTrial | None]:
        """The stored plan of each gait (None: not screened), and forget all."""
        out = [self._plans.get(_plan_key(g)) for g in gaits] if self._plans else [None] * len(gaits)
        self._plans = {}
        return out


class Evaluator(Protocol):
    """Scores a population; the optimiser only ever sees this."""

    def evaluate(self, gaits: Sequence[GaitParams], seeds: Sequence[int]) -> list[Evaluation]:
        ...

    def plannable(self, gaits: Sequence[GaitParams]) -> list[str]:
        """:func:`plannable` of every gait (the GA's feasibility screen), in order."""
        ...

    def close(self) -> None: ...


def trial_simulator(nthread: int, rand: RandomizationConfig | None = None,
                    physics: str = "c") -> Simulator:
    """The simulator of a backend: plain, or randomising every trial from its seed
    (:class:`~zmpgait.sim.randomize.RandomizedSimulator`) when ``rand`` is given;
    ``physics`` "c" (MuJoCo's C rollout) or "warp" (one MuJoCo Warp batch)."""
    if physics == "warp":
        from zmpgait.sim.randomize import RandomizedWarpSimulator
        from zmpgait.sim.warp_rollout import WarpSimulator

        return WarpSimulator() if rand is None else RandomizedWarpSimulator(rand)
    if rand is None:
        return Simulator(nthread=nthread)
    return RandomizedSimulator(rand, nthread=nthread)


class SimulatorEvaluator:
    """The ``serial`` (nthread 0), ``threaded`` (nthread > 1) and ``warp``
    (``physics="warp"``) backends."""

    def __init__(self, trial: TrialConfig, metrics: MetricsConfig, nthread: int,
                 rand: RandomizationConfig | None = None, physics: str = "c") -> None:
        self.trial, self.metrics = trial, metrics
        self.sim = trial_simulator(nthread, rand, physics)
        self.plans = PlanCache()

    def evaluate(self, gaits: Sequence[GaitParams], seeds: Sequence[int]) -> list[Evaluation]:
        return evaluate_gaits(self.sim, gaits, seeds, self.trial, self.metrics,
                              self.plans.take(gaits))

    def plannable(self, gaits: Sequence[GaitParams]) -> list[str]:
        return self.plans.keep(gaits, [plan(g, self.sim.robot, self.trial) for g in gaits])

    def close(self) -> None:
        self.sim.close()


WORKER_RETRIES = 2
"""Fresh worker pools a generation may use after a worker dies, before the run stops."""


class WorkerError(ZmpgaitError, ChildProcessError):
    """Worker processes kept dying: the individuals they held could not be evaluated
    (an ``OSError``: the command line reports it on one line)."""
