"""The paper's elitist real-coded genetic algorithm, as an ask/tell optimiser.

It never runs a simulation: ``ask()`` returns gene vectors to evaluate,
``tell(x, fitness)`` takes their fitnesses (higher is better; ``-inf`` for an
individual that could not walk). docs/method.md section 3:

- initial population: the seed, then the seed perturbed (normal, ``init_sigma``
  of each gene's range) with the ZMP genes drawn uniformly; individuals that
  cannot walk are discarded and redrawn (M draws a round, the first valid ones
  kept) until M are valid, for at most ``init_rounds`` rounds;
- selection: sort by fitness, keep the better half unchanged, replace the
  worse half by children of randomly chosen members of the better half;
- a child is made by crossover (probability ``crossover_probability``) or
  mutation, applied to randomly chosen genes (each with ``gene_probability``,
  at least one), by the operators below, and clipped into the gene bounds;
- stop at the generation limit or when the best reaches ``fitness_threshold``;
- feasibility screen: with an ``accept`` test (the run's: can the gait be
  planned, every paw target reachable), an initial draw or a child that fails
  it is drawn again, up to ``screen_draws`` times, before it costs a trial,
  so that every genome spends its trials on gaits that can walk;
  ``screened`` counts the draws rejected, ``drawn`` all draws;
- ``random_zmp_init = false`` perturbs the seed's ZMP genes like the others
  instead of drawing them uniformly (the paper draws them at random);
- optional re-evaluation of the survivors each generation (noisy fitness):
  ``reevaluate = "replace"`` takes the new value, ``"mean"`` the running mean.

The operators, gene by gene (F the father's gene, M the mother's, V the child's)::

    crossover (eq 20): V = F·ρ + M·(1 - ρ) + γ·|M - F|,  ρ ~ U(rho_low, rho_high),
                       γ ~ U(-gamma_crossover, gamma_crossover)
    mutation  (eq 21): V = F + γ·S_amount·E_range,      γ ~ U(-gamma_mutation, gamma_mutation)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zmpgait.errors import ParameterError, ZmpgaitError


class GAError(ZmpgaitError, RuntimeError):
    """The GA cannot go on (e.g. no valid initial population)."""


REEVALUATE = ("none", "replace", "mean")


@dataclass(frozen=True)
class GAConfig:
    """Constants of the GA (defaults documented in docs/evolution.md)."""

    population: int = 24
    generations: int = 25
    fitness_threshold: float = math.inf
    crossover_probability: float = 0.5
    gene_probability: float = 0.3
    rho_low: float = 0.0
    rho_high: float = 1.0
    gamma_crossover: float = 0.1
    gamma_mutation: float = 1.0
    s_amount: float = 0.1
    init_sigma: float = 0.05
    init_rounds: int = 10
    reevaluate: str = "none"
    random_zmp_init: bool = True
    screen_draws: int = 20

    def __post_init__(self) -> None:
        checks = [
            ("population", 2, 10_000), ("generations", 0, 100_000), ("init_rounds", 1, 1000),
            ("screen_draws", 0, 1000),
        ]
        for name, lo, hi in checks:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ParameterError(f"ga.{name} = {v!r} must be an integer in [{lo}, {hi}]")
        unit = ["crossover_probability", "gene_probability", "rho_low", "rho_high"]
        for name in unit:
            v = getattr(self, name)
            if not isinstance(v, int | float) or not 0.0 <= v <= 1.0:
                raise ParameterError(f"ga.{name} = {v!r} must be in [0, 1]")
        for name in ("gamma_crossover", "gamma_mutation", "s_amount", "init_sigma"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not 0.0 <= v <= 10.0:
                raise ParameterError(f"ga.{name} = {v!r} must be in [0, 10]")
        if self.rho_low > self.rho_high:
            raise ParameterError(f"ga.rho_low = {self.rho_low} exceeds ga.rho_high = "
                                 f"{self.rho_high}")
        if self.reevaluate not in REEVALUATE:
            raise ParameterError(f"ga.reevaluate = {self.reevaluate!r}; allowed: "
                                 + ", ".join(REEVALUATE))
        ft = self.fitness_threshold
        if isinstance(ft, bool) or not isinstance(ft, int | float) or math.isnan(ft) or (
                isinstance(ft, int) and abs(ft) > 1e300):
            raise ParameterError(f"ga.fitness_threshold = {ft!r} must be a number (inf: none)")
        if ft == -math.inf:
            raise ParameterError("ga.fitness_threshold = -inf; allowed: a number, or inf for "
                                 "none (-inf would stop the run before its first generation)")
        if not isinstance(self.random_zmp_init, bool):
            raise ParameterError(f"ga.random_zmp_init = {self.random_zmp_init!r} must be true "
                                 "or false")

    @property
    def elite(self) -> int:
        """Survivors per generation: the better half (rounded up)."""
        return (self.population + 1) // 2


def checked_tell(asked: dict[str, Any] | None, x: NDArray,
                 fitness: NDArray) -> tuple[NDArray, NDArray]:
    """``x`` and ``fitness`` as arrays, if they answer the last ``ask()``: the same
    vectors in the same order, one finite fitness or ``-inf`` (invalid) each.

    Raises:
        GAError: no ask() before, other vectors, or a missing, NaN or +inf fitness.
    """
    if asked is None:
        raise GAError("tell() without ask()")
    x = np.asarray(x, float)
    fitness = np.asarray(fitness, float)
    if x.shape != asked["x"].shape or not np.array_equal(x, asked["x"]):
        raise GAError("tell() must return the vectors of the last ask(), in order")
    if fitness.shape != (x.shape[0],) or np.isnan(fitness).any() or (fitness == np.inf).any():
        raise GAError("tell() needs one fitness (a finite number or -inf) per vector")
    return x, fitness


class ElitistGA:
    """Ask/tell elitist GA over box-bounded real genes (maximises fitness).

    Args:
        cfg: GA constants.
        low, high: gene bounds, ``(n,)``.
        seed: the seed individual, ``(n,)``.
        uniform_init: genes drawn uniformly (not around the seed) at start,
            ``(n,)`` bool (the ZMP genes).
        rng: the random generator; all randomness comes from it.
        accept: feasibility test of a gene vector (None: every draw is kept);
            it must be deterministic, for exact resumes.
        accept_many: the same test of several vectors at once (a parallel
            screen); given, the draws are screened in batches with exactly the
            result of testing them one by one (:meth:`_screen_slots`).
    """

    def __init__(self, cfg: GAConfig, low: NDArray, high: NDArray, seed: NDArray,
                 uniform_init: NDArray | None = None,
                 rng: np.random.Generator | None = None,
                 accept: Callable[[NDArray], bool] | None = None,
                 accept_many: Callable[[list[NDArray]], list[bool]] | None = None) -> None:
        self.cfg = cfg
        self.low = np.asarray(low, float)
        self.high = np.asarray(high, float)
        self.seed = np.clip(np.asarray(seed, float), self.low, self.high)
        n = self.low.size
        self.uniform_init = (np.zeros(n, bool) if uniform_init is None
                             else np.asarray(uniform_init, bool))
        self.rng = rng or np.random.default_rng(0)
        self.accept = accept
        self.accept_many = accept_many
        self.screened = 0  # draws rejected by the feasibility screen
        self.drawn = 0  # every draw, screened or kept
        self.population = np.empty((0, n))
        self.fitness = np.empty(0)
        self.evals = np.empty(0, int)
        self.generation = 0  # completed generations; 0 while initialising
        self.init_round = 0
        self.phase = "init"
        self._asked: dict[str, Any] | None = None

    # -- ask/tell -----------------------------------------------------------
    def ask(self) -> NDArray[np.float64]:
        """Gene vectors to evaluate next, ``(k, n)``."""
        if self.phase == "done":
            raise GAError("the GA is done: no more individuals to evaluate")
        if self._asked is not None:
            raise GAError("ask() called twice without tell()")
        cfg = self.cfg
        if self.phase == "init":
            draws = self._perturbed(cfg.population)
            if self.init_round == 0:
                draws[0] = self.seed
            first = 1 if self.init_round == 0 else 0
            if self.accept_many is not None:
                draws[first:] = self._screen_slots(list(draws[first:]),
                                                   lambda: self._perturbed(1)[0])
            else:
                for i in range(first, draws.shape[0]):
                    draws[i] = self._screen(draws[i], lambda: self._perturbed(1)[0])
            self._asked = {"kind": "init", "x": draws}
            return draws.copy()
        order = np.argsort(-self.fitness, kind="stable")
        elite = order[: cfg.elite]
        n_children = cfg.population - cfg.elite
        if self.accept_many is not None:
            children = np.stack(self._screen_slots([None] * n_children,
                                                   lambda: self._child(elite)))
        else:
            children = np.stack([self._screen(self._child(elite), lambda: self._child(elite))
                                 for _ in range(n_children)])
        x = children
        if cfg.reevaluate != "none":
            x = np.concatenate([children, self.population[elite]])
        self._asked = {"kind": "generation", "x": x, "elite": elite,
                       "n_children": children.shape[0]}
        return x.copy()

    def tell(self, x: NDArray, fitness: NDArray) -> None:
        """Fitnesses of the vectors of the last :meth:`ask` (same order)."""
        x, fitness = checked_tell(self._asked, x, fitness)
        asked = self._asked
        self._asked = None
        cfg = self.cfg
        if asked["kind"] == "init":
            need = cfg.population - self.population.shape[0]
            ok = np.isfinite(fitness)
            ok &= np.cumsum(ok) <= need  # the first valid draws, in order
            self.population = np.concatenate([self.population, x[ok]])
            self.fitness = np.concatenate([self.fitness, fitness[ok]])
            self.evals = np.concatenate([self.evals, np.ones(int(ok.sum()), int)])
            self.init_round += 1
            if self.population.shape[0] >= cfg.population:
                self.phase = "evolve"
                self._check_done()
            elif self.init_round >= cfg.init_rounds:
                raise GAError(
                    f"only {self.population.shape[0]} of {cfg.population} initial individuals "
                    f"could walk after {cfg.init_rounds} rounds of draws; widen the seed's "
                    "margins, lower ga.init_sigma or raise ga.init_rounds")
            return
        elite, nc = asked["elite"], asked["n_children"]
        fit_elite = self.fitness[elite].copy()
        evals = self.evals[elite].copy()
        if cfg.reevaluate != "none":
            again = fitness[nc:]
            if cfg.reevaluate == "replace":
                fit_elite = again
            else:
                fit_elite = np.where(np.isfinite(again),
                                     (fit_elite * evals + again) / (evals + 1), -np.inf)
            evals = evals + 1
        self.population = np.concatenate([self.population[elite], x[:nc]])
        self.fitness = np.concatenate([fit_elite, fitness[:nc]])
        self.evals = np.concatenate([evals, np.ones(nc, int)])
        self.generation += 1
        self._check_done()

    @property
    def done(self) -> bool:
        return self.phase == "done"

    def best(self) -> tuple[NDArray[np.float64], float]:
        """Best individual and its fitness."""
        i = int(np.argmax(self.fitness))
        return self.population[i].copy(), float(self.fitness[i])

    # -- operators ----------------------------------------------------------
    def _perturbed(self, k: int) -> NDArray:
        span = self.high - self.low
        x = self.seed + self.rng.normal(size=(k, self.seed.size)) * self.cfg.init_sigma * span
        uni = self.rng.uniform(self.low, self.high, size=(k, self.seed.size))
        x = np.where(self.uniform_init, uni, x)
        return np.clip(x, self.low, self.high)

    def _screen(self, x: NDArray, redraw: Callable[[], NDArray]) -> NDArray:
        """``x``, or the first of up to ``screen_draws`` redraws that passes
        :attr:`accept` (the last one if none does)."""
        self.drawn += 1
        if self.accept is None:
            return x
        for _ in range(self.cfg.screen_draws):
            if self.accept(x):
                return x
            self.screened += 1
            x = redraw()
            self.drawn += 1
        return x

    def _screen_slots(self, firsts: list[NDArray | None],
                      redraw: Callable[[], NDArray]) -> list[NDArray]:
        """:meth:`_screen` of every slot in turn, with the draws tested in batches
        by :attr:`accept_many`.

        Slot ``i`` starts from ``firsts[i]`` (None: the next draw of
        ``redraw``); every redraw comes from the one stream of ``redraw()``
        calls, whatever their outcome, so the stream is fixed in advance. It is
        drawn ahead in batches (the generator's state saved before each draw),
        the batch tested at once, and the draws handed to the slots as
        :meth:`_screen` would: the vectors, the counters and, after rewinding the
        generator to the first draw no slot took, its state are those of
        screening one by one.
        """
        assert self.accept_many is not None
        limit = self.cfg.screen_draws
        ahead: list[tuple[NDArray, bool, dict]] = []  # (draw, accepted, state before it)

        def refill(slots_left: int) -> None:
            kept = 1.0 - self.screened_share if self.drawn else 0.7
            k = max(2, math.ceil(slots_left / max(kept, 0.2)))
            states, xs = [], []
            for _ in range(k):
                states.append(self.rng.bit_generator.state)
                xs.append(redraw())
            ok = self.accept_many(xs)
            ahead.extend(zip(xs, ok, states, strict=True))

        first_ok = self.accept_many([x for x in firsts if x is not None]) if any(
            x is not None for x in firsts) else []
        out: list[NDArray] = []
        k_first = 0
        for i, x0 in enumerate(firsts):
            if x0 is not None:
                x, ok = x0, bool(first_ok[k_first])
                k_first += 1
            else:
                if not ahead:
                    refill(len(firsts) - i)
                x, ok, _ = ahead.pop(0)
            self.drawn += 1
            for _ in range(limit):
                if ok:
                    break
                self.screened += 1
                if not ahead:
                    refill(len(firsts) - i)
                x, ok, _ = ahead.pop(0)
                self.drawn += 1
            out.append(x)
        if ahead:  # drawn but not taken: as if never drawn
            self.rng.bit_generator.state = ahead[0][2]
        return out

    @property
    def screened_share(self) -> float:
        """Share of all draws that the feasibility screen rejected."""
        return self.screened / self.drawn if self.drawn else 0.0

    def _genes_to_change(self) -> NDArray[np.bool_]:
        n = self.seed.size
        mask = self.rng.random(n) < self.cfg.gene_probability
        if not mask.any():
            mask[self.rng.integers(n)] = True
        return mask

    def _child(self, elite: NDArray) -> NDArray:
        cfg = self.cfg
        n = self.seed.size
        mask = self._genes_to_change()
        if elite.size >= 2 and self.rng.random() < cfg.crossover_probability:
            fa, mo = self.rng.choice(elite, size=2, replace=False)
            f, m = self.population[fa], self.population[mo]
            rho = self.rng.uniform(cfg.rho_low, cfg.rho_high, n)
            gamma = self.rng.uniform(-cfg.gamma_crossover, cfg.gamma_crossover, n)
            new = f * rho + m * (1 - rho) + gamma * np.abs(m - f)  # eq 20
        else:
            f = self.population[self.rng.choice(elite)]
            gamma = self.rng.uniform(-cfg.gamma_mutation, cfg.gamma_mutation, n)
            new = f + gamma * cfg.s_amount * (self.high - self.low)  # eq 21
        return np.clip(np.where(mask, new, f), self.low, self.high)

    def _check_done(self) -> None:
        if self.generation >= self.cfg.generations or (
                self.fitness.size and self.fitness.max() >= self.cfg.fitness_threshold):
            self.phase = "done"

    # -- checkpoint ---------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly (JSON-serialisable)."""
        if self._asked is not None:
            raise GAError("cannot checkpoint between ask() and tell()")
        return {
            "config": asdict(self.cfg),
            "population": self.population.tolist(),
            "fitness": [f if math.isfinite(f) else None for f in self.fitness.tolist()],
            "evals": self.evals.tolist(),
            "generation": self.generation,
            "init_round": self.init_round,
            "phase": self.phase,
            "rng": self.rng.bit_generator.state,
            "screened": self.screened,
            "drawn": self.drawn,
        }

    def load_state(self, state: dict[str, Any]) -> None:
        """Restore a :meth:`state_dict` (on a GA built with the same arguments).

        Every field is checked against what this GA could have written (shape,
        type, bounds, phase); nothing is changed unless all pass.

        Raises:
            ParameterError: a field that is missing or impossible, named.
        """
        def need(ok: bool, what: str) -> None:
            if not ok:
                raise ParameterError(what)

        def integer(key: str, lo: int, hi: int) -> int:
            v = state.get(key)
            need(isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi,
                 f"ga.{key} = {v!r}; allowed: an integer in [{lo}, {hi}]")
            return int(v)

        need(isinstance(state, dict), f"ga state is {type(state).__name__}, not an object")
        cfg, n = self.cfg, self.seed.size
        pop = state.get("population")
        need(isinstance(pop, list) and len(pop) <= cfg.population and all(
            isinstance(row, list) and len(row) == n and all(
                isinstance(v, int | float) and not isinstance(v, bool) for v in row)
            for row in pop), f"ga.population: {cfg.population} or fewer rows of {n} numbers "
                             "expected")
        population = np.array(pop, float).reshape(-1, n)
        tol = 1e-9 * (self.high - self.low)
        need(bool(np.all(np.isfinite(population))) and bool(np.all(
            (population >= self.low - tol) & (population <= self.high + tol))),
             "ga.population holds a gene outside its bounds (or not finite)")
        k = population.shape[0]
        fit = state.get("fitness")
        need(isinstance(fit, list) and len(fit) == k and all(
            f is None or (isinstance(f, int | float) and not isinstance(f, bool)
                          and math.isfinite(f)) for f in fit),
             f"ga.fitness: {k} finite numbers or null (invalid) expected")
        evals = state.get("evals")
        need(isinstance(evals, list) and len(evals) == k and all(
            isinstance(e, int) and not isinstance(e, bool) and 1 <= e <= 10**9 for e in evals),
             f"ga.evals: {k} positive integers expected")
        generation = integer("generation", 0, cfg.generations)
        init_round = integer("init_round", 0, cfg.init_rounds)
        phase = state.get("phase")
        need(phase in ("init", "evolve", "done"),
             f"ga.phase = {phase!r}; allowed: init, evolve, done")
        need((phase == "init") == (k < cfg.population) and (phase != "init" or generation == 0),
             f"ga.phase = {phase!r} does not fit {k} individuals at generation {generation}")
        need(phase == "init" or any(f is not None for f in fit),
             "ga.fitness: no valid individual in an evolving population (the best is "
             "always kept)")
        need(phase != "done" or generation == cfg.generations or (
            any(f is not None and f >= cfg.fitness_threshold for f in fit)),
             f"ga.phase = 'done' at generation {generation} of {cfg.generations}")
        drawn = integer("drawn", 0, 10**12) if "drawn" in state else 0
        screened = integer("screened", 0, drawn) if "screened" in state else 0
        rng = np.random.default_rng()
        try:
            rng.bit_generator.state = state.get("rng")
        except (TypeError, ValueError, KeyError, OverflowError) as exc:
            raise ParameterError(f"ga.rng is not a generator state ({exc})") from None
        self.population = population
        self.fitness = np.array([-np.inf if f is None else f for f in fit], float)
        self.evals = np.asarray(evals, int)
        self.generation, self.init_round, self.phase = generation, init_round, phase
        self.rng.bit_generator.state = rng.bit_generator.state
        self.screened, self.drawn = screened, drawn
        self._asked = None
