"""What CMA-ES and the policy gradient share: a search in the normalised gene
box with the GA's screen, trial budget and checkpointable state
(:mod:`zmpgait.evolution.optimizers`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zmpgait.errors import ParameterError
from zmpgait.evolution.ga import GAError, checked_tell


def _need(ok: bool, what: str) -> None:
    if not ok:
        raise ParameterError(what)


def _is_int(v: Any, lo: int, hi: int) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)




class _BoxSearch:
    """What CMA-ES and policy gradient share: the seed round, the budget, the
    screen, the best so far, the population for the statistics, the state."""

    kind = ""

    def __init__(self, low: NDArray, high: NDArray, seed: NDArray, budget: int,
                 rng: np.random.Generator | None = None,
                 accept: Callable[[NDArray], bool] | None = None,
                 accept_many: Callable[[list[NDArray]], list[bool]] | None = None,
                 screen_draws: int = 20, fitness_threshold: float = math.inf) -> None:
        self.low = np.asarray(low, float)
        self.high = np.asarray(high, float)
        span = self.high - self.low
        _need(bool(np.all(span >= 0)), "every gene's high bound must be at least its low one")
        self.span = np.where(span > 0, span, 1.0)
        self.seed = np.clip(np.asarray(seed, float), self.low, self.high)
        self.n = self.low.size
        _need(budget >= 1, f"trial budget = {budget} must be at least 1")
        self.budget = int(budget)
        self.rng = rng or np.random.default_rng(0)
        self.screen_draws = int(screen_draws)
        self.fitness_threshold = fitness_threshold
        if accept_many is not None:
            self._test: Callable[[list[NDArray]], list[bool]] | None = accept_many
        elif accept is not None:
            self._test = lambda xs: [accept(x) for x in xs]
        else:
            self._test = None
        self.screened = 0  # draws rejected by the feasibility screen
        self.drawn = 0  # every draw, screened or kept
        self.evaluations = 0  # trials told
        self.generation = 0  # completed rounds after the seed's
        self.init_round = 0  # 1 once the seed is told
        self.phase = "init"
        self.best_x = self.seed.copy()
        self.best_f = -math.inf
        self.last_x = np.empty((0, self.n))
        self.last_f = np.empty(0)
        self._asked: dict[str, Any] | None = None

    # -- the normalised box ---------------------------------------------------
    def _to_x(self, z: NDArray) -> NDArray[np.float64]:
        return np.clip(self.low + np.asarray(z, float) * self.span, self.low, self.high)

    @property
    def seed_z(self) -> NDArray[np.float64]:
        return np.clip((self.seed - self.low) / self.span, 0.0, 1.0)

    # -- ask/tell -----------------------------------------------------------
    @property
    def round_size(self) -> int:
        """Individuals of a full round (λ, t)."""
        raise NotImplementedError

    @property
    def planned_generations(self) -> int:
        """Rounds the budget allows after the seed's, at the first round size."""
        return math.ceil(max(self.budget - 1, 0) / self.round_size)

    def ask(self) -> NDArray[np.float64]:
        """Gene vectors to evaluate next, ``(k, n)``."""
        if self.phase == "done":
            raise GAError(f"the {self.kind} optimiser is done: no more individuals to "
                          "evaluate")
        if self._asked is not None:
            raise GAError("ask() called twice without tell()")
        if self.phase == "init":
            x = self.seed[None, :].copy()
            self._asked = {"x": x}
            return x.copy()
        k = min(self.round_size, self.budget - self.evaluations)
        asked = self._draw(k)
        asked["x"] = self._to_x(np.array(asked["z"]).reshape(k, self.n))
        asked["partial"] = k < self.round_size
        self._asked = asked
        return asked["x"].copy()

    def tell(self, x: NDArray, fitness: NDArray) -> None:
        """Fitnesses of the vectors of the last :meth:`ask` (same order)."""
        x, fitness = checked_tell(self._asked, x, fitness)
        asked = self._asked
        if self.phase == "init" and not np.isfinite(fitness[0]):
            raise GAError(f"the seed individual cannot walk (fitness -inf): {self.kind} "
                          "starts from it")
        self._asked = None
        self.evaluations += x.shape[0]
        i = int(np.argmax(fitness))
        if fitness[i] > self.best_f:
            self.best_x, self.best_f = x[i].copy(), float(fitness[i])
        self.last_x, self.last_f = x.copy(), fitness.copy()
        if self.phase == "init":
            self.init_round = 1
            self.phase = "evolve"
        else:
            if not asked["partial"]:
                self._update(asked, fitness)
            self.generation += 1
        if (self.evaluations >= self.budget or self.best_f >= self.fitness_threshold
                or self._stopped()):
            self.phase = "done"

    @property
    def done(self) -> bool:
        return self.phase == "done"

    def best(self) -> tuple[NDArray[np.float64], float]:
        """Best individual evaluated so far and its fitness."""
        return self.best_x.copy(), self.best_f

    @property
    def population(self) -> NDArray[np.float64]:
        """The best so far, then the last round's individuals (none before the seed's)."""
        if self.init_round == 0:
            return np.empty((0, self.n))
        return np.concatenate([self.best_x[None, :], self.last_x])

    @property
    def fitness(self) -> NDArray[np.float64]:
        """Fitnesses of :attr:`population`."""
        if self.init_round == 0:
            return np.empty(0)
        return np.concatenate([[self.best_f], self.last_f])

    @property
    def screened_share(self) -> float:
        """Share of all draws that the feasibility screen rejected."""
        return self.screened / self.drawn if self.drawn else 0.0

    # -- the screen ---------------------------------------------------------
    def _screen(self, rows: list[Any], draw: Callable[[int], list[Any]],
                z_of: Callable[[Any], NDArray]) -> list[Any]:
        """``rows`` with each one whose gait fails the screen drawn again (``draw(m)``
        gives m new rows), up to :attr:`screen_draws` times; the draws of a pass
        are tested together; a row still failing after the last redraw is kept."""
        self.drawn += len(rows)
        if self._test is None or not rows:
            return rows
        rows = list(rows)
        ok = [bool(v) for v in self._test([self._to_x(z_of(r)) for r in rows])]
        for r in range(self.screen_draws):
            bad = [i for i, good in enumerate(ok) if not good]
            if not bad:
                break
            self.screened += len(bad)
            self.drawn += len(bad)
            new = draw(len(bad))
            for i, row in zip(bad, new, strict=True):
                rows[i] = row
            if r + 1 == self.screen_draws:
                break  # the last redraws are kept untested, as the GA keeps them
            again = self._test([self._to_x(z_of(rows[i])) for i in bad])
            for i, good in zip(bad, again, strict=True):
                ok[i] = bool(good)
        return rows

    # -- what each optimiser adds --------------------------------------------
    def _draw(self, k: int) -> dict[str, Any]:
        """The next round of ``k`` (screened) draws: ``{"z": rows in [0, 1]^n, ...}``."""
        raise NotImplementedError

    def _update(self, asked: dict[str, Any], fitness: NDArray) -> None:
        """Learn from a full round."""
        raise NotImplementedError

    def _stopped(self) -> bool:
        """The search ended on its own (before the budget)."""
        return False

    # -- checkpoint ---------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly (JSON-serialisable)."""
        if self._asked is not None:
            raise GAError("cannot checkpoint between ask() and tell()")
        return {
            "optimizer": self.kind, "phase": self.phase, "generation": self.generation,
            "init_round": self.init_round, "evaluations": self.evaluations,
            "best_x": self.best_x.tolist(),
            "best_f": self.best_f if math.isfinite(self.best_f) else None,
            "last_x": self.last_x.tolist(),
            "last_f": [f if math.isfinite(f) else None for f in self.last_f.tolist()],
            "rng": self.rng.bit_generator.state, "screened": self.screened,
            "drawn": self.drawn, **self._own_state(),
        }

    def _own_state(self) -> dict[str, Any]:
        return {}

    def load_state(self, state: dict[str, Any]) -> None:
        """Restore a :meth:`state_dict` (on an optimiser built with the same arguments).

        Every field is checked first; nothing is changed unless all pass.

        Raises:
            ParameterError: a field that is missing or impossible, named.
        """
        _need(isinstance(state, dict), f"optimizer state is {type(state).__name__}, not an "
                                       "object")
        _need(state.get("optimizer") == self.kind, f"ga.optimizer = "
              f"{state.get('optimizer')!r}: the state of another optimiser than {self.kind}")
        n = self.n

        def integer(key: str, lo: int, hi: int) -> int:
            v = state.get(key)
            _need(_is_int(v, lo, hi), f"ga.{key} = {v!r}; allowed: an integer in [{lo}, {hi}]")
            return int(v)

        def vectors(key: str, rows: Any) -> NDArray:
            _need(isinstance(rows, list) and len(rows) <= 10**6 and all(
                isinstance(r, list) and len(r) == n and all(_is_num(v) for v in r)
                for r in rows), f"ga.{key}: rows of {n} finite numbers expected")
            a = np.array(rows, float).reshape(-1, n)
            tol = 1e-9 * self.span
            _need(bool(np.all((a >= self.low - tol) & (a <= self.high + tol))),
                  f"ga.{key} holds a gene outside its bounds")
            return a

        evaluations = integer("evaluations", 0, self.budget)
        generation = integer("generation", 0, self.budget)
        init_round = integer("init_round", 0, 1)
        phase = state.get("phase")
        _need(phase in ("init", "evolve", "done"),
              f"ga.phase = {phase!r}; allowed: init, evolve, done")
        _need((phase == "init") == (init_round == 0) == (evaluations == 0),
              f"ga.phase = {phase!r} does not fit {evaluations} evaluations")
        best_x = vectors("best_x", [state.get("best_x")])[0]
        best_f = state.get("best_f")
        _need(_is_num(best_f) if init_round else best_f is None,
              f"ga.best_f = {best_f!r}; allowed: a finite number once the seed is told")
        last_x = vectors("last_x", state.get("last_x"))
        last_f = state.get("last_f")
        _need(isinstance(last_f, list) and len(last_f) == last_x.shape[0] and all(
            f is None or _is_num(f) for f in last_f),
            f"ga.last_f: {last_x.shape[0]} finite numbers or null (invalid) expected")
        drawn = integer("drawn", 0, 10**12)
        screened = integer("screened", 0, drawn)
        rng = np.random.default_rng()
        try:
            rng.bit_generator.state = state.get("rng")
        except (TypeError, ValueError, KeyError, OverflowError) as exc:
            raise ParameterError(f"ga.rng is not a generator state ({exc})") from None
        own = self._check_own_state(state)
        self.evaluations, self.generation, self.init_round = evaluations, generation, init_round
        self.phase = phase
        self.best_x = best_x
        self.best_f = -math.inf if best_f is None else float(best_f)
        self.last_x = last_x
        self.last_f = np.array([-np.inf if f is None else f for f in last_f], float)
        self.rng.bit_generator.state = rng.bit_generator.state
        self.screened, self.drawn = screened, drawn
        self._asked = None
        self._set_own_state(own)

    def _check_own_state(self, state: dict[str, Any]) -> Any:
        return None

    def _set_own_state(self, own: Any) -> None:
        pass


# -- CMA-ES -----------------------------------------------------------------
