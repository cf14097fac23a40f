"""CMA-ES (pycma) in the normalised gene box, with IPOP restarts, and the
restricted unpickler that restores its checkpointed state
(:mod:`zmpgait.evolution.optimizers`)."""

from __future__ import annotations

import base64
import contextlib
import io
import math
import pickle
import warnings
from collections.abc import Iterator
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from zmpgait.errors import ParameterError
from zmpgait.evolution.box_search import _BoxSearch, _is_int, _is_num, _need


class _Randn:
    """pycma's ``randn`` option: standard normal numbers from the optimiser's own
    generator (pycma otherwise draws from numpy's global one). It travels with
    the pickled strategy, so a resumed search draws what the uninterrupted one
    does."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.Generator(np.random.PCG64(seed))

    def __call__(self, *size: int) -> NDArray[np.float64]:
        return self.rng.standard_normal(size)


PICKLED_AS = "zmpgait.evolution.optimizers"
"""The module :class:`_Randn` is pickled under (and found in, re-exported):
where it was defined when checkpoints were first written, so every checkpoint,
old or new, holds the same bytes and resumes."""
_Randn.__module__ = PICKLED_AS


_NUMPY_CALLS = {
    ("numpy", "dtype"), ("numpy._core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "scalar"), ("numpy.random._pickle", "__generator_ctor"),
    ("numpy.random._pickle", "__bit_generator_ctor"),
    ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
    ("builtins", "range"), ("builtins", "slice"), ("builtins", "complex"),
    ("builtins", "set"), ("builtins", "frozenset"),
}
"""What a strategy's pickle may call: numpy's array, scalar and generator makers, and
Python's plain value types."""
_NUMPY_NAMES = {("numpy", "ndarray"), ("numpy.random._pcg64", "PCG64"),
                ("numpy.random.bit_generator", "SeedSequence"), ("numpy.linalg", "eigh"),
                (PICKLED_AS, "_Randn")}
"""What else it may name (never call): numpy's types, the eigensolver pycma keeps."""


def _allowed_calls() -> list[Any]:
    """The objects of :data:`_NUMPY_CALLS` this numpy has."""
    import importlib

    out = []
    for module, name in sorted(_NUMPY_CALLS):
        with contextlib.suppress(ImportError, AttributeError):
            out.append(getattr(importlib.import_module(module), name))
    return out


class _StrategyUnpickler(pickle._Unpickler):  # the Python unpickler: its REDUCE is ours
    """Reads a pickled ``CMAEvolutionStrategy`` and nothing else: names only
    pycma's own classes and functions and numpy's array and generator types,
    calls only numpy's constructors (REDUCE), and builds pycma's objects
    without running their ``__init__`` (NEWOBJ: ``cls.__new__``), so that a
    damaged or hostile checkpoint cannot run code."""

    dispatch: ClassVar[dict[int, Any]] = dict(pickle._Unpickler.dispatch)

    def find_class(self, module: str, name: str) -> Any:
        key = (module, name)
        if key in _NUMPY_CALLS or key in _NUMPY_NAMES:
            return super().find_class(module, name)
        if module == "cma" or module.startswith("cma."):
            obj = super().find_class(module, name)
            if (isinstance(obj, type) or callable(obj)) and getattr(
                    obj, "__module__", None) == module:
                return obj
        raise pickle.UnpicklingError(f"{module}.{name} is not part of a CMA-ES state")

    def _reduce(self) -> None:
        args = self.stack.pop()
        func = self.stack[-1]
        if not any(func is f for f in _allowed_calls()):
            raise pickle.UnpicklingError(f"a CMA-ES state may not call {func!r}")
        self.stack[-1] = func(*args)

    def _refuse(self) -> None:
        raise pickle.UnpicklingError("a CMA-ES state has no old-style instances")

    dispatch[pickle.REDUCE[0]] = _reduce
    dispatch[pickle.INST[0]] = _refuse
    dispatch[pickle.OBJ[0]] = _refuse


class CMAES(_BoxSearch):
    """CMA-ES (pycma's ``CMAEvolutionStrategy``) over the normalised gene box.

    The search starts at the seed gait (``x0``, normalised) with step size
    ``sigma0`` (a fraction of every gene's range) and pycma's box constraint
    ``bounds = [0, 1]`` (its ``BoundTransform``: every sample lies in the box).
    pycma minimises: it is told ``-fitness``; an individual that could not walk
    (``-inf``) is told a finite bad value, the worst cost of the run so far
    plus ``1 + |worst|``: ranked below every individual that walked (CMA-ES uses
    the ranks), finite for pycma's stop tests. The feasibility screen redraws a
    sample with ``ask(k)``, pycma's way of resampling infeasible solutions.

    Restarts (IPOP): when pycma's stop conditions (``tolfun``, ``tolx``,
    ``tolstagnation``, flat fitness, ...) end a search before the budget, a new
    one starts from the seed with λ times ``incpopsize``, up to ``restarts``
    times; after that the run ends early.

    Randomness: every normal number comes from a generator of the strategy's
    own (pycma's ``randn`` option), seeded from ``rng`` (the run's), never from
    numpy's global generator; the strategy is checkpointed as its pickle
    (base64, read back by a restricted unpickler that only builds pycma's and
    numpy's objects) with its options checked against a fresh strategy's.
    """

    kind = "cmaes"

    def __init__(self, low: NDArray, high: NDArray, seed: NDArray, budget: int,
                 sigma0: float = 0.1, popsize: int = 0, restarts: int = 9,
                 incpopsize: float = 2.0, **kw: Any) -> None:
        super().__init__(low, high, seed, budget, **kw)
        self.sigma0 = float(sigma0)
        self.popsize0 = int(popsize) if popsize else int(4 + 3 * math.log(self.n))
        self.restarts = int(restarts)
        self.incpopsize = float(incpopsize)
        self.restarts_done = 0
        self.popsize = self.popsize0
        self.worst_cost = -math.inf  # largest cost told to pycma so far
        self.stops: list[dict[str, Any]] = []  # pycma's stop conditions that ended a search
        self._ended = False  # stopped with no restart left
        self.es = self._new_strategy(self.popsize, int(self.rng.integers(2**63)))

    @property
    def round_size(self) -> int:
        return self.popsize

    @staticmethod
    @contextlib.contextmanager
    def _quiet() -> Iterator[None]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield

    def _options(self, popsize: int, randn_seed: int) -> dict[str, Any]:
        return {"bounds": [0.0, 1.0], "popsize": popsize, "randn": _Randn(randn_seed),
                "seed": np.nan, "verbose": -9, "verb_log": 0, "verb_disp": 0,
                "verb_time": False}

    def _new_strategy(self, popsize: int, randn_seed: int) -> Any:
        import cma

        with self._quiet():
            return cma.CMAEvolutionStrategy(self.seed_z, self.sigma0,
                                            self._options(popsize, randn_seed))

    def _draw(self, k: int) -> dict[str, Any]:
        es = self.es
        with self._quiet():
            first = es.ask()[:k]

            def again(m: int) -> list[NDArray]:
                return list(es.ask(m))

            zs = self._screen(list(first), again, lambda z: z)
        return {"z": zs}

    def _update(self, asked: dict[str, Any], fitness: NDArray) -> None:
        cost = -np.asarray(fitness, float)
        ok = np.isfinite(cost)
        if ok.any():
            self.worst_cost = max(self.worst_cost, float(cost[ok].max()))
        worst = self.worst_cost if math.isfinite(self.worst_cost) else 0.0
        cost[~ok] = worst + 1.0 + abs(worst)
        with self._quiet():
            self.es.tell(asked["z"], cost.tolist())
            stop = dict(self.es.stop())
        if stop and self.evaluations < self.budget:
            self.stops.append({"generation": self.generation + 1, "popsize": self.popsize,
                               "conditions": sorted(map(str, stop))})
            if self.restarts_done < self.restarts:
                self.restarts_done += 1
                self.popsize = max(2, round(self.popsize * self.incpopsize))
                self.es = self._new_strategy(self.popsize, int(self.rng.integers(2**63)))
            else:
                self._ended = True

    def _stopped(self) -> bool:
        return self._ended

    def _own_state(self) -> dict[str, Any]:
        return {"es": base64.b64encode(pickle.dumps(self.es, protocol=4)).decode("ascii"),
                "popsize": self.popsize, "restarts_done": self.restarts_done,
                "worst_cost": self.worst_cost if math.isfinite(self.worst_cost) else None,
                "stops": self.stops, "ended": self._stopped()}

    def _check_own_state(self, state: dict[str, Any]) -> Any:
        restarts_done = state.get("restarts_done")
        _need(_is_int(restarts_done, 0, self.restarts),
              f"ga.restarts_done = {restarts_done!r}; allowed: an integer in "
              f"[0, {self.restarts}]")
        expect = self.popsize0
        for _ in range(restarts_done):
            expect = max(2, round(expect * self.incpopsize))
        popsize = state.get("popsize")
        _need(popsize == expect, f"ga.popsize = {popsize!r}; {expect} expected after "
                                 f"{restarts_done} restarts")
        worst = state.get("worst_cost")
        _need(worst is None or _is_num(worst), f"ga.worst_cost = {worst!r}; allowed: a "
                                               "finite number or null")
        stops = state.get("stops")
        _need(isinstance(stops, list) and len(stops) <= self.restarts + 1 and all(
            isinstance(s, dict) for s in stops), "ga.stops: a list of stop records expected")
        ended = state.get("ended")
        _need(isinstance(ended, bool), f"ga.ended = {ended!r}; allowed: true or false")
        es_text = state.get("es")
        _need(isinstance(es_text, str), "ga.es: the pickled strategy (base64) expected")
        try:
            es = _StrategyUnpickler(io.BytesIO(base64.b64decode(es_text, validate=True))).load()
        except Exception as exc:  # any failure of a damaged pickle
            raise ParameterError(f"ga.es is not a CMA-ES state ({type(exc).__name__}: "
                                 f"{exc})") from None
        import cma

        _need(type(es) is cma.CMAEvolutionStrategy and getattr(es, "N", None) == self.n
              and getattr(getattr(es, "sp", None), "popsize", None) == popsize,
              f"ga.es is not a CMA-ES of {self.n} genes and population {popsize}")
        fresh = self._new_strategy(popsize, 0)
        opts = getattr(es, "opts", None)
        _need(isinstance(opts, dict) and set(opts) == set(fresh.opts)
              and isinstance(opts.get("randn"), _Randn) and all(
                  repr(opts[k]) == repr(fresh.opts[k]) for k in fresh.opts if k != "randn"),
              "ga.es has other options than this run's config gives")
        return {"es": es, "popsize": popsize, "restarts_done": restarts_done,
                "worst_cost": -math.inf if worst is None else float(worst),
                "stops": stops, "ended": ended}

    def _set_own_state(self, own: Any) -> None:
        self.es = own["es"]
        self.popsize, self.restarts_done = own["popsize"], own["restarts_done"]
        self.worst_cost, self.stops, self._ended = own["worst_cost"], own["stops"], own["ended"]


# -- policy gradient ----------------------------------------------------------
