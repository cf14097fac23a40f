"""Evolution configuration: one frozen dataclass per TOML table, strictly read.

    [run]      genome, preset, free, seed, evaluator, threads, address (ray; written if
               set), check (the best gait's stability check at the end)
    [ga]       population, generations, ... (see :class:`~zmpgait.evolution.ga.GAConfig`)
    [trial]    duration, settle, ramp, camera noise (see :class:`TrialConfig`)
    [metrics]  skip, blur_threshold, max_direction_deviation_deg, fall_height, fall_tilt_deg
    [weights]  speed, direction, accel_change, frame_loss
    [objective] kind, repeats, max_accel_change, max_frame_loss, max_direction_deviation_deg
    [optimizer] kind (ga, cmaes, policy-gradient), trials, cmaes_*, pg_* (see
               :class:`~zmpgait.evolution.optimizers.OptimizerConfig`); written to
               ``config.toml`` only where it is not the default (the GA's)
    [robot]    with run.evaluator = "command": the program that walks each gait
               (command, timeout_s, retries, max_pause_s, motion_dir;
               :mod:`zmpgait.evolution.robot_loop`); with "manual", the distance a
               person times (distance_mm, motion_dir; :mod:`zmpgait.evolution.manual`);
    [randomize] the robust fitness: trials (K), aggregate, quantile and the
               randomisation ranges (see :class:`~zmpgait.sim.randomize.RandomizationConfig`);
               only in a robust run's config (no table: plain trials)

A missing key takes its default; an unknown table or key, or a bad value, is
refused with a message naming ``table.key``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from zmpgait.evolution.evaluators import EVALUATORS
from zmpgait.evolution.ga import GAConfig
from zmpgait.evolution.genome import GENOME_PRESETS
from zmpgait.evolution.objective import ObjectiveConfig
from zmpgait.evolution.optimizers import OptimizerConfig
from zmpgait.evolution.robot_loop import RobotLoopConfig
from zmpgait.gait.params import ParameterError
from zmpgait.io.tomlio import dumps, read_toml
from zmpgait.measure.metrics import FitnessWeights, MetricsConfig
from zmpgait.sim.randomize import RandomizationConfig
from zmpgait.sim.trial import TrialConfig


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables as one dict of dotted names (``{"ga": {"population": 8}}`` ->
    ``{"ga.population": 8}``)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


MAX_THREADS = 256
"""Most cores (worker processes or rollout threads) a run may ask for."""


@dataclass(frozen=True)
class RunConfig:
    """What is evolved and how it is evaluated.

    Attributes:
        genome: ``zmp`` (all genes, ZMP planner) or ``kinematic``.
        preset: the seed gait's preset ("" = ``zmp-trot`` or ``trot``).
        seed_gait: a gait TOML file to start from instead of a preset ("" = none).
        free: names of the free genes (empty = every gene of the genome).
        seed: seed of the GA and of every trial's camera noise.
        evaluator: ``process`` (default), ``threaded``, ``serial`` or ``ray``
            (a Ray cluster's actors); all give bit-identical fitnesses.
        threads: cores to use (0 = all; for ``ray``, every CPU of the cluster).
        address: with ``ray``, the cluster to connect to (``HEAD:6379``, ``auto``,
            ``ray://HEAD:10001``); "" = start a local Ray instance.
        check: at the end, walk the best gait on the stability check's
            perturbed trials (:mod:`zmpgait.evolution.check`; ``summary.json``
            key ``check``).
    """

    genome: str = "zmp"
    preset: str = ""
    seed_gait: str = ""
    free: tuple[str, ...] = ()
    seed: int = 0
    evaluator: str = "process"
    threads: int = 0
    address: str = ""
    check: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.check, bool):
            raise ParameterError(f"run.check = {self.check!r} must be true or false")
        if self.genome not in GENOME_PRESETS:
            raise ParameterError(f"run.genome = {self.genome!r}; allowed: "
                             + ", ".join(GENOME_PRESETS))
        if self.evaluator not in EVALUATORS:
            raise ParameterError(f"run.evaluator = {self.evaluator!r}; allowed: "
                             + ", ".join(EVALUATORS))
        for name, hi in (("seed", 2**32 - 1), ("threads", MAX_THREADS)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= hi:
                raise ParameterError(f"run.{name} = {v!r} must be an integer in [0, {hi}]")
        for name in ("preset", "seed_gait"):
            v = getattr(self, name)
            if not isinstance(v, str):
                raise ParameterError(f"run.{name} = {v!r} must be a string")
            if "\0" in v or len(v) > 4096:
                raise ParameterError(f"run.{name} = {v[:40]!r}...: not a usable name or path")
        if self.preset:
            from zmpgait.gait.presets import PRESETS, preset_names

            if self.preset not in PRESETS and self.preset not in preset_names():
                raise ParameterError(f"run.preset = {self.preset!r} is unknown; allowed: "
                                     + ", ".join(preset_names()))
        self._check_address()
        free = tuple(self.free)
        if not all(isinstance(g, str) for g in free):
            raise ParameterError(f"run.free = {list(free)!r} must be a list of gene names")
        twice = sorted({g for g in free if free.count(g) > 1})
        if twice:
            raise ParameterError(f"run.free names {twice[0]!r} twice; each gene once")
        object.__setattr__(self, "free", free)

    def _check_address(self) -> None:
        import re

        v = self.address
        if not isinstance(v, str):
            raise ParameterError(f"run.address = {v!r} must be a string")
        if len(v) > 255 or not re.fullmatch(r"[A-Za-z0-9._:/@\[\]-]*", v):
            raise ParameterError(f"run.address = {v[:40]!r}: not a Ray address (HEAD:6379, "
                                 "auto or ray://HEAD:10001)")
        if v and self.evaluator != "ray":
            raise ParameterError(f"run.address = {v!r} is for evaluator = 'ray' (the "
                                 f"evaluator is {self.evaluator!r})")


@dataclass(frozen=True)
class EvolveConfig:
    """Everything that determines an evolution run."""

    run: RunConfig = field(default_factory=RunConfig)
    ga: GAConfig = field(default_factory=GAConfig)
    trial: TrialConfig = field(default_factory=TrialConfig)
    metrics: MetricsConfig = field(default_factory=lambda: MetricsConfig(cop_support=False))
    """Evolution skips the CoP-in-polygon measure by default: it is not in the
    fitness and costs ~4 % of the evaluation throughput."""
    objective: ObjectiveConfig = field(default_factory=ObjectiveConfig)
    optimizer: OptimizerConfig = field(default_factory=OptimizerConfig)
    """The GA by default; the table is left out of :meth:`to_toml` then, so that a
    GA run's ``config.toml`` is what it was before there were other optimisers."""
    randomize: RandomizationConfig | None = None
    """The robust fitness (``[randomize]``): each individual walks ``trials``
    randomised trials, their fitnesses aggregated
    (:class:`~zmpgait.evolution.randomized.RandomizedEvaluator`); None: one plain
    trial per individual (no ``[randomize]`` table)."""

    robot: RobotLoopConfig | None = None
    """The program that walks each gait (``[robot]``, with ``run.evaluator =
    "command"``: :mod:`zmpgait.evolution.robot_loop`), or the distance a person
    times (``"manual"``: :mod:`zmpgait.evolution.manual`); None: no such table."""

    def __post_init__(self) -> None:
        if self.robot is not None and self.run.evaluator not in ("command", "manual"):
            raise ParameterError(f"[robot] is for run.evaluator = 'command' or 'manual' (the "
                                 f"evaluator is {self.run.evaluator!r}): set it, or leave the "
                                 "table out")
        if self.run.evaluator == "command" and self.robot is not None and not self.robot.command:
            raise ParameterError("run.evaluator = 'command' needs robot.command: the program "
                                 "and its arguments, a list of strings (docs/robot-loop.md)")
        r = self.randomize
        if r is not None and not isinstance(r, RandomizationConfig):
            raise ParameterError(f"randomize = {r!r} must be a RandomizationConfig or None")
        if r is not None and not self.objective.plain:
            raise ParameterError(
                f"[randomize] makes each individual {r.trials} randomised trials scored by "
                f"the fitness; objective.kind = {self.objective.kind!r} and "
                f"objective.repeats = {self.objective.repeats} must be 'fitness' and 1 "
                "with it (set randomize.trials for more trials)")

    def result_config(self) -> EvolveConfig:
        """This config with the execution settings (``run.evaluator``, ``threads``,
        ``address``) at their defaults: what decides the run's results, since every
        simulating backend gives the same fitnesses. A robot's (``command``,
        ``manual``) are its own: the evaluator and its ``[robot]`` table are kept,
        so that a robot's run does not go on in the simulator unnoticed."""
        own = self.run.evaluator in ("command", "manual")
        return dataclasses.replace(self, run=dataclasses.replace(
            self.run, evaluator=self.run.evaluator if own else RunConfig.evaluator,
            threads=RunConfig.threads, address=RunConfig.address))

    @property
    def rollouts_per_individual(self) -> int:
        """Simulated trials behind one individual's score (K, repeats or 1)."""
        return self.randomize.trials if self.randomize is not None else self.objective.repeats

    def to_dict(self) -> dict[str, Any]:
        m = dataclasses.asdict(self.metrics)
        weights = m.pop("weights")
        d = {"run": dataclasses.asdict(self.run), "ga": dataclasses.asdict(self.ga),
             "trial": dataclasses.asdict(self.trial), "metrics": m, "weights": weights,
             "objective": dataclasses.asdict(self.objective),
             "optimizer": dataclasses.asdict(self.optimizer)}
        if not self.run.address:  # written only for a Ray cluster: other runs' files as before
            del d["run"]["address"]
        if self.randomize is not None:
            d["randomize"] = dataclasses.asdict(self.randomize)
        if self.robot is not None:
            d["robot"] = {**dataclasses.asdict(self.robot), "command": list(self.robot.command)}
        return d

    def to_toml(self) -> str:
        d = self.to_dict()
        d["run"]["free"] = list(d["run"]["free"])
        if self.optimizer == OptimizerConfig():  # the GA's: its files as before [optimizer]
            del d["optimizer"]
        return dumps(d)

    def replace(self, **changes: Any) -> EvolveConfig:
        """A copy with fields changed by dotted name (``**{"trial.duration": 5.0,
        "ga.population": 12}``), each checked as a config file's would be.

        Raises:
            ParameterError: an unknown table or field, or a value out of its bounds.
        """
        data = self.to_dict()
        for key, value in changes.items():
            table, dot, name = key.partition(".")
            if not dot:
                raise ParameterError(f"{key!r}: name a field as table.field, e.g. "
                                     "'ga.population'")
            if table in _OPTIONAL_TABLES:
                data.setdefault(table, {})
            if table not in data:
                raise ParameterError(f"unknown table [{table}]; allowed: "
                                     f"{', '.join([*data, *_OPTIONAL_TABLES])}")
            data[table][name] = value
        return config_from_dict(data)

    def with_overrides(self, **run_or_ga: Any) -> EvolveConfig:
        """Copy with run/ga fields replaced (None values ignored)."""
        run = {k: v for k, v in run_or_ga.items()
               if v is not None and k in RunConfig.__dataclass_fields__}
        ga = {k: v for k, v in run_or_ga.items()
              if v is not None and k in GAConfig.__dataclass_fields__}
        return dataclasses.replace(self, run=dataclasses.replace(self.run, **run),
                                   ga=dataclasses.replace(self.ga, **ga))


_TABLES = {"run": RunConfig, "ga": GAConfig, "trial": TrialConfig, "metrics": MetricsConfig,
           "weights": FitnessWeights, "objective": ObjectiveConfig,
           "optimizer": OptimizerConfig}
_OPTIONAL_TABLES = {"randomize": RandomizationConfig, "robot": RobotLoopConfig}
"""Tables whose absence means the feature is off (the field is None)."""


_PROBES: dict[type, tuple[Any, ...]] = {
    int: (-(2**62), 2**62), float: (-1e299, 1e299, -math.inf), str: ("\x01?",),
    tuple: ([1],)}
"""Values of each kind far outside any field's range or choices: a field's own
check refuses them in the words that say what it allows (:func:`allowed`)."""
_LEADS = ("is unknown; allowed:", "is out of bounds; allowed", "is outside", "must be",
          "allowed:", "allowed")


def allowed(table: str, cls: type, key: str) -> str | None:
    """What field ``table.key`` of config class ``cls`` allows, in the words of
    its own check (``an integer in [2, 10000]``, ``[0.1, 600.0]``, ``none,
    best, all``), found by building ``cls`` with values of the field's kind
    far outside any range (:data:`_PROBES`); None where it refuses none of them.
    """
    f = next(f for f in dataclasses.fields(cls) if f.name == key)
    default = (f.default if f.default is not dataclasses.MISSING
               else f.default_factory() if f.default_factory is not dataclasses.MISSING
               else None)
    kind = bool if isinstance(default, bool) else type(default)
    for probe in _PROBES.get(kind, ()):
        try:
            cls(**{key: probe})
        except (ParameterError, ValueError, TypeError) as exc:
            msg = " ".join(str(exc).split())
        else:
            continue
        for shown in (repr(probe), str(probe)):
            mark = f"{table}.{key} = {shown}"
            if mark in msg:
                tail = msg.split(mark, 1)[1].lstrip(" :;,")
                break
        else:
            continue
        for lead in _LEADS:
            if tail.startswith(lead):
                tail = tail[len(lead):].lstrip(" :")
                break
        if tail.startswith("not a "):  # "not a Ray address (...)": the form it needs
            tail = tail[len("not "):]
        return f"in {tail}" if tail.startswith(("[", "(")) else tail
    return None


def _check_type(table: str, key: str, default: Any, v: Any, cls: type | None = None) -> None:
    """``v`` must be of the kind of the field's default: a number (not a boolean,
    not NaN) for a number, an integer for an integer, a string, a boolean, or a
    list of strings for a tuple. The refusal names the field, the value and what
    the field allows (:func:`allowed`: its range or its choices)."""
    shown = repr(v) if len(repr(v)) < 60 else f"{repr(v)[:30]}..."
    where = f"{table}.{key} = {shown}"
    if isinstance(default, bool):
        ok, kind = isinstance(v, bool), "true or false"
    elif isinstance(default, int):
        ok = isinstance(v, int) and not isinstance(v, bool) and abs(v) < 2**63
        kind = "an integer"
    elif isinstance(default, float):
        ok = isinstance(v, int | float) and not isinstance(v, bool) and not (
            isinstance(v, float) and math.isnan(v)) and not (isinstance(v, int)
                                                              and abs(v) > 1e300)
        kind = "a number"
    elif isinstance(default, str):
        ok, kind = isinstance(v, str), "a string"
    elif isinstance(default, tuple):
        ok = isinstance(v, list | tuple) and all(isinstance(x, str | int | float)
                                                 and not isinstance(x, bool) for x in v)
        kind = "a list"
    else:
        return
    if ok:
        return
    what = allowed(table, cls, key) if cls is not None else None
    if what is None:
        raise ParameterError(f"{where}: must be {kind}")
    if what.startswith(("in [", "in (")):
        raise ParameterError(f"{where}: must be {kind} {what}")
    if what.startswith(kind):
        raise ParameterError(f"{where}: must be {what}")
    if what.startswith(("a ", "an ")):  # a form, not a list of choices
        raise ParameterError(f"{where}: must be {kind}, {what}")
    raise ParameterError(f"{where}: must be {kind}; allowed: {what}")


def _build(table: str, cls: type, values: Any) -> Any:
    if not isinstance(values, dict):
        raise ParameterError(f"[{table}] must be a table, got {values!r}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.name != "weights"}
    for key, v in values.items():
        if key not in fields:
            raise ParameterError(f"unknown key {table}.{key!r}; allowed: {', '.join(fields)}")
        f = fields[key]
        default = (f.default if f.default is not dataclasses.MISSING
                   else f.default_factory() if f.default_factory is not dataclasses.MISSING
                   else None)
        _check_type(table, key, default, v, cls)
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"[{table}]: {exc}") from None


def _own_defaults(table: str) -> dict[str, Any]:
    """The fields where :class:`EvolveConfig`'s default for ``table`` differs from
    the table class's own (``metrics.cop_support``: off in an evolution), so that
    a file that leaves a key out gets what the built-in config and the command
    line have, not the class's default."""
    f = EvolveConfig.__dataclass_fields__.get(table)
    if f is None or f.default_factory is dataclasses.MISSING:
        return {}
    own, plain = f.default_factory(), _TABLES[table]()
    return {g.name: getattr(own, g.name) for g in dataclasses.fields(own)
            if g.name != "weights" and getattr(own, g.name) != getattr(plain, g.name)}


def config_from_dict(data: dict[str, Any]) -> EvolveConfig:
    """Strictly build an :class:`EvolveConfig` from nested tables."""
    for table in data:
        if table not in _TABLES and table not in _OPTIONAL_TABLES:
            raise ParameterError(f"unknown table [{table}]; allowed: "
                                 f"{', '.join([*_TABLES, *_OPTIONAL_TABLES])}")
    for table, values in data.items():
        if not isinstance(values, dict):
            raise ParameterError(f"[{table}] must be a table, got {values!r}")
    parts = {t: _build(t, cls, {**_own_defaults(t), **data.get(t, {})})
             for t, cls in _TABLES.items()}
    parts |= {t: _build(t, cls, data[t]) for t, cls in _OPTIONAL_TABLES.items() if t in data}
    metrics = dataclasses.replace(parts["metrics"], weights=parts["weights"])
    return EvolveConfig(run=parts["run"], ga=parts["ga"], trial=parts["trial"], metrics=metrics,
                        objective=parts["objective"], optimizer=parts["optimizer"],
                        randomize=parts.get("randomize"), robot=parts.get("robot"))


def load_config(path: str | Path) -> EvolveConfig:
    """Read an evolution config TOML file."""
    data = read_toml(path, "config file")
    try:
        return config_from_dict(data)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None
