"""Other optimisers behind the GA's ask/tell interface: CMA-ES and policy gradient.

``[optimizer] kind`` picks the optimiser of a run: ``ga`` (the paper's
elitist GA, :class:`~zmpgait.evolution.ga.ElitistGA`, the default), ``cmaes``
(:class:`CMAES`) or ``policy-gradient`` (:class:`PolicyGradient`). The two
others share what the evolution loop needs from the GA (:class:`Optimizer`):
``ask()`` gene vectors, ``tell(x, fitness)`` their fitnesses (higher is
better, ``-inf`` for an individual that could not walk), ``done``, ``best()``,
``generation``, ``phase``, ``population`` and ``fitness`` (for the
per-generation statistics), the feasibility screen's ``screened``, ``drawn``
and ``screened_share``, and ``state_dict()``/``load_state()`` (JSON) for an
exact resume.

Both search the box of the genes normalised to ``[0, 1]`` per gene (``z = (x -
low) / (high - low)``), so that their step sizes are fractions of each gene's
range, and both:

- evaluate the seed gait alone first (phase ``init``, kind ``seed`` in the
  log; it must walk), then search from it;
- spend a trial budget (:func:`trial_budget`): ``[optimizer] trials``, or
  (0, the default) the trials the GA of the same ``[ga]`` table spends when
  its first draws all walk, ``population + generations * (population -
  elite)`` (324 for the default 24 and 25), so that changing ``kind`` alone
  compares optimisers at equal cost. The last round is cut to what is left of
  the budget (and not told to the search: it only counts for the best);
- stop early when the best reaches ``ga.fitness_threshold``;
- use the GA's feasibility screen: a draw whose gait cannot be planned is
  drawn again (up to ``ga.screen_draws`` times) before it costs a trial. The
  draws of a round are tested together, then the rejected ones drawn again
  and tested together, round after round (``screened``/``drawn`` count as the
  GA's do);
- keep as ``population`` the best individual so far followed by the last
  round's individuals (so the log's ``best`` is the best so far, as the GA's
  elitism makes it; ``median`` and ``mean`` are those of that set).

All randomness comes from the generator given (the run's, seeded from
``run.seed``), checkpointed with the state.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from zmpgait.errors import ParameterError
from zmpgait.evolution.cmaes import CMAES, _Randn
from zmpgait.evolution.ga import GAConfig
from zmpgait.evolution.policy_gradient import PolicyGradient

OPTIMIZERS = ("ga", "cmaes", "policy-gradient")
"""Values of ``[optimizer] kind``."""


@dataclass(frozen=True)
class OptimizerConfig:
    """``[optimizer]``: which optimiser a run uses, and the settings of the others.

    Attributes:
        kind: ``ga`` (default: the ``[ga]`` table's elitist GA), ``cmaes`` or
            ``policy-gradient``.
        trials: trial budget of ``cmaes`` and ``policy-gradient`` (0: the
            GA's, :func:`trial_budget`); the GA's budget is ``ga.generations``.
        cmaes_sigma0: CMA-ES initial step size, a fraction of each gene's range.
        cmaes_popsize: CMA-ES population λ (0: pycma's default ``4 + ⌊3 ln n⌋``).
        cmaes_restarts: IPOP restarts when pycma's stop conditions end a search
            before the budget: each restarts from the seed with λ multiplied by
            ``cmaes_incpopsize``.
        cmaes_incpopsize: λ's factor per restart (pycma's default 2).
        pg_policies: policy gradient's t, perturbed policies per iteration.
        pg_epsilon: its ε, the perturbation of every gene, a fraction of its range.
        pg_step: its η, the length of each step in the normalised box.
    """

    kind: str = "ga"
    trials: int = 0
    cmaes_sigma0: float = 0.1
    cmaes_popsize: int = 0
    cmaes_restarts: int = 9
    cmaes_incpopsize: float = 2.0
    pg_policies: int = 15
    pg_epsilon: float = 0.05
    pg_step: float = 0.1

    def __post_init__(self) -> None:
        if self.kind not in OPTIMIZERS:
            raise ParameterError(f"optimizer.kind = {self.kind!r}; allowed: "
                                 + ", ".join(OPTIMIZERS))
        ints = [("trials", 0, 10**9), ("cmaes_restarts", 0, 100), ("pg_policies", 2, 10_000)]
        for name, lo, hi in ints:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ParameterError(f"optimizer.{name} = {v!r} must be an integer in "
                                     f"[{lo}, {hi}]")
        p = self.cmaes_popsize
        if isinstance(p, bool) or not isinstance(p, int) or not (p == 0 or 2 <= p <= 10_000):
            raise ParameterError(f"optimizer.cmaes_popsize = {p!r} must be 0 (pycma's "
                                 "default) or an integer in [2, 10000]")
        reals = [("cmaes_sigma0", 0.0, 1.0), ("cmaes_incpopsize", 1.0, 10.0),
                 ("pg_epsilon", 0.0, 0.5), ("pg_step", 0.0, 1.0)]
        for name, lo, hi in reals:
            v = getattr(self, name)
            low_ok = v >= lo if name == "cmaes_incpopsize" else v > lo
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and low_ok and v <= hi):
                side = "[" if name == "cmaes_incpopsize" else "("
                raise ParameterError(f"optimizer.{name} = {v!r} must be a number in "
                                     f"{side}{lo:g}, {hi:g}]")
        if self.kind == "ga" and self.trials:
            raise ParameterError(f"optimizer.trials = {self.trials} applies to cmaes and "
                                 "policy-gradient; the GA's budget is ga.generations "
                                 "(set optimizer.trials = 0)")


def ga_trials(ga: GAConfig) -> int:
    """Trials of a GA run whose first ``population`` draws all walk: the initial
    population, then ``population - elite`` children per generation (plus the
    survivors again with re-evaluation)."""
    per_generation = ga.population - ga.elite + (ga.elite if ga.reevaluate != "none" else 0)
    return ga.population + ga.generations * per_generation


def trial_budget(ga: GAConfig, opt: OptimizerConfig) -> int:
    """Trial budget of a ``cmaes`` or ``policy-gradient`` run: ``opt.trials``, or
    the GA's (:func:`ga_trials`)."""
    return opt.trials or ga_trials(ga)


class Optimizer(Protocol):
    """What the evolution loop uses of an optimiser (the GA has it all)."""

    phase: str
    generation: int
    init_round: int
    population: NDArray[np.float64]
    fitness: NDArray[np.float64]
    screened: int
    drawn: int

    def ask(self) -> NDArray[np.float64]: ...

    def tell(self, x: NDArray, fitness: NDArray) -> None: ...

    @property
    def done(self) -> bool: ...

    def best(self) -> tuple[NDArray[np.float64], float]: ...

    @property
    def screened_share(self) -> float: ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state(self, state: dict[str, Any]) -> None: ...


def make_optimizer(opt: OptimizerConfig, ga: GAConfig, low: NDArray, high: NDArray,
                   seed: NDArray, rng: np.random.Generator,
                   accept: Callable[[NDArray], bool] | None = None,
                   accept_many: Callable[[list[NDArray]], list[bool]] | None = None
                   ) -> CMAES | PolicyGradient:
    """The ``cmaes`` or ``policy-gradient`` optimiser of a run (the GA is built
    by :class:`~zmpgait.evolution.run.Evolution` itself)."""
    common = dict(budget=trial_budget(ga, opt), rng=rng, accept=accept,
                  accept_many=accept_many, screen_draws=ga.screen_draws,
                  fitness_threshold=ga.fitness_threshold)
    if opt.kind == "cmaes":
        return CMAES(low, high, seed, sigma0=opt.cmaes_sigma0, popsize=opt.cmaes_popsize,
                     restarts=opt.cmaes_restarts, incpopsize=opt.cmaes_incpopsize, **common)
    if opt.kind == "policy-gradient":
        return PolicyGradient(low, high, seed, policies=opt.pg_policies,
                              epsilon=opt.pg_epsilon, step=opt.pg_step, **common)
    raise ParameterError(f"optimizer.kind = {opt.kind!r} has no ask/tell class here")


__all__ = [
    "CMAES",
    "OPTIMIZERS",
    "Optimizer",
    "OptimizerConfig",
    "PolicyGradient",
    "_Randn",
    "ga_trials",
    "make_optimizer",
    "trial_budget",
]
