"""The evaluators by name: ``make_evaluator`` and the registry it reads.

Each backend registers a factory under its name (:data:`EVALUATORS`); a
backend whose library is optional (Ray, MuJoCo Warp) is imported only when
asked for, so the others never load it.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TYPE_CHECKING

from zmpgait.errors import ParameterError
from zmpgait.evolution.evaluate import Evaluator, SimulatorEvaluator
from zmpgait.measure.metrics import MetricsConfig
from zmpgait.sim.randomize import RandomizationConfig
from zmpgait.sim.trial import TrialConfig

if TYPE_CHECKING:
    from zmpgait.evolution.robot_loop import RobotLoopConfig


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


def _command(trial, metrics, threads, address, rand) -> Evaluator:
    raise ParameterError("run.evaluator = 'command' needs the program to run: a [robot] "
                         "table with command = [\"PROGRAM\", \"ARG\", ...] in the config "
                         "file (docs/robot-loop.md)")


def _manual(trial, metrics, threads, address, rand) -> Evaluator:
    from zmpgait.evolution.manual import ManualEvaluator
    from zmpgait.evolution.robot_loop import RobotLoopConfig

    return ManualEvaluator(trial, metrics, RobotLoopConfig())


REGISTRY: dict[str, Factory] = {"serial": _serial, "threaded": _threaded,
                                "process": _process, "ray": _ray, "warp": _warp,
                                "command": _command, "manual": _manual}
"""Every evaluator by name; :func:`register` adds one."""

EVALUATORS = tuple(REGISTRY)
"""The built-in evaluators' names (``run.evaluator``)."""


def register(name: str, factory: Factory) -> None:
    """Make ``factory`` the evaluator ``name`` (``run.evaluator = name``)."""
    REGISTRY[name] = factory


def make_evaluator(name: str, trial: TrialConfig, metrics: MetricsConfig,
                   threads: int = 0, address: str = "",
                   rand: RandomizationConfig | None = None,
                   robot: RobotLoopConfig | None = None) -> Evaluator:
    """Backend ``name`` using ``threads`` cores (0: all; for ``ray``, every CPU of
    the cluster at ``address``, "" = a local one); with ``rand``, every trial it
    runs is randomised from its seed (the same robot on every backend); ``command``
    hands each gait to the program of ``robot`` (the config's ``[robot]`` table,
    :mod:`zmpgait.evolution.robot_loop`), ``manual`` asks a person with a
    stopwatch (:mod:`zmpgait.evolution.manual`)."""
    factory = REGISTRY.get(name)
    if factory is None:
        raise ParameterError(f"run.evaluator = {name!r} is unknown; allowed: "
                             f"{', '.join(REGISTRY)}")
    if name in ("command", "manual") and rand is not None:
        raise ParameterError(f"run.evaluator = {name!r} walks a real robot (or its "
                             "stand-in): [randomize] randomises the simulated one; "
                             "leave it out")
    if name == "command" and robot is not None:
        from zmpgait.evolution.robot_loop import CommandEvaluator

        return CommandEvaluator(trial, metrics, robot)
    if name == "manual" and robot is not None:
        from zmpgait.evolution.manual import ManualEvaluator

        return ManualEvaluator(trial, metrics, robot)
    return factory(trial, metrics, threads, address, rand)
