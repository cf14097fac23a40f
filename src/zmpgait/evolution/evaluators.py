"""The evaluators by name: ``make_evaluator`` and the registry it reads.

Each backend registers a factory under its name (:data:`EVALUATORS`); a
backend whose library is optional (Ray, MuJoCo Warp) is imported only when
asked for, so the others never load it.
"""

from __future__ import annotations

import os
from collections.abc import Callable

from zmpgait.errors import ParameterError
from zmpgait.evolution.evaluate import Evaluator, SimulatorEvaluator
from zmpgait.measure.metrics import MetricsConfig
from zmpgait.sim.randomize import RandomizationConfig
from zmpgait.sim.trial import TrialConfig


def require_ray(what: str) -> None:
    """Refuse ``what`` on one line when the ray package is not installed."""
    import importlib.util

    if importlib.util.find_spec("ray") is None:
        raise ParameterError(f"{what} needs the ray package, which is not installed: "
                             "pip install 'zmpgait[ray]'")


Factory = Callable[[TrialConfig, MetricsConfig, int, str, "RandomizationConfig | None"],
                   Evaluator]
"""A backend's maker: (trial, metrics, threads (0: all cores), address, randomisation)."""


def _serial(trial, metrics, threads, address, rand) -> Evaluator:
    return SimulatorEvaluator(trial, metrics, nthread=0, rand=rand)


def _threaded(trial, metrics, threads, address, rand) -> Evaluator:
    return SimulatorEvaluator(trial, metrics, nthread=threads or os.cpu_count() or 1, rand=rand)


def _process(trial, metrics, threads, address, rand) -> Evaluator:
    from zmpgait.evolution.process import ProcessEvaluator

    return ProcessEvaluator(trial, metrics, workers=threads or os.cpu_count() or 1, rand=rand)


def _ray(trial, metrics, threads, address, rand) -> Evaluator:
    require_ray("run.evaluator = 'ray'")
    from zmpgait.evolution.ray_backend import RayEvaluator

    return RayEvaluator(trial, metrics, workers=threads, address=address, rand=rand)


def _warp(trial, metrics, threads, address, rand) -> Evaluator:
    from zmpgait.sim.warp_rollout import require_warp

    require_warp("run.evaluator = 'warp'")
    return SimulatorEvaluator(trial, metrics, nthread=0, rand=rand, physics="warp")


REGISTRY: dict[str, Factory] = {"serial": _serial, "threaded": _threaded,
                                "process": _process, "ray": _ray, "warp": _warp}
"""Every evaluator by name; :func:`register` adds one."""

EVALUATORS = tuple(REGISTRY)
"""The built-in evaluators' names (``run.evaluator``)."""


def register(name: str, factory: Factory) -> None:
    """Make ``factory`` the evaluator ``name`` (``run.evaluator = name``)."""
    REGISTRY[name] = factory


def make_evaluator(name: str, trial: TrialConfig, metrics: MetricsConfig,
                   threads: int = 0, address: str = "",
                   rand: RandomizationConfig | None = None) -> Evaluator:
    """Backend ``name`` using ``threads`` cores (0: all; for ``ray``, every CPU of
    the cluster at ``address``, "" = a local one); with ``rand``, every trial it
    runs is randomised from its seed (the same robot on every backend)."""
    factory = REGISTRY.get(name)
    if factory is None:
        raise ParameterError(f"run.evaluator = {name!r} is unknown; allowed: "
                             f"{', '.join(REGISTRY)}")
    return factory(trial, metrics, threads, address, rand)
