"""The Python API: what ``import zmpgait`` offers a script.

    import zmpgait

    gait = zmpgait.preset("zmp-trot").replace(**{"locus.step_length": 100.0})
    result = zmpgait.walk(gait, duration=5.0)
    print(result.metrics.speed_mm_s, result.metrics.fitness)
    summary = zmpgait.evolve(out="runs/mine", population=12, generations=5)

Each function is a thin layer over the modules the command line uses, so a
script gets the same numbers as ``zmpgait walk`` and ``zmpgait evolve``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from zmpgait.evolution.config import EvolveConfig
    from zmpgait.experiments.walk import WalkResult
    from zmpgait.gait.params import GaitParams
    from zmpgait.sim.world import World


def load_gait(path: str | Path) -> GaitParams:
    """A gait from its TOML file (what ``zmpgait walk --out`` and ``evolve`` write)."""
    from zmpgait.gait.io import load_gait as _load

    return _load(path)


def save_gait(gait: GaitParams, path: str | Path) -> Path:
    """Write ``gait`` as TOML (readable by :func:`load_gait` and ``--gait``)."""
    from zmpgait.gait.io import dump_gait
    from zmpgait.io.safefs import write_text

    path = Path(path)
    write_text(path, dump_gait(gait))
    return path


def preset(name: str) -> GaitParams:
    """A built-in gait by name (:func:`presets` lists them)."""
    from zmpgait.gait.presets import preset as _preset

    return _preset(name)


def presets() -> list[str]:
    """The names of the built-in gaits."""
    from zmpgait.gait.presets import PRESETS

    return list(PRESETS)


def walk(gait: GaitParams | str | Path = "trot", *, speed: float | None = None,
         duration: float = 10.0, seed: int = 0, planner: str | None = None,
         world: World | None = None) -> WalkResult:
    """Simulate and measure one trial, as ``zmpgait walk`` does.

    Args:
        gait: a :class:`~zmpgait.gait.params.GaitParams`, a preset name, or a
            gait TOML file (a :class:`~pathlib.Path` or a name ending in ``.toml``).
        speed: speed command [mm/s]; sets the step length.
        duration: walking time after the ramp [s].
        seed: seed of the camera noise and start perturbation.
        planner: ``kinematic`` or ``zmp`` (default: the gait's own).
        world: the world (default: the flat carpet); e.g. ``World(sticks=StickField())``.

    Returns:
        a :class:`~zmpgait.experiments.walk.WalkResult`: ``.metrics`` (speed, δ, σ, μ,
        fitness and its terms), ``.trace`` (every recorded signal), ``.summary()``.
    """
    from zmpgait.experiments.walk import resolve_gait, run_walk
    from zmpgait.gait.params import GaitParams
    from zmpgait.sim.trial import Simulator, TrialConfig

    if isinstance(gait, GaitParams):
        g = gait.with_speed(speed) if speed is not None else gait
    elif isinstance(gait, Path) or str(gait).endswith(".toml"):
        g = resolve_gait(gait_file=gait, speed=speed)
    else:
        g = resolve_gait(preset_name=str(gait), speed=speed)
    with Simulator(world=world, nthread=0) as sim:
        return run_walk(g, planner, TrialConfig(duration=duration, seed=seed), sim=sim)


def load_config(path: str | Path) -> EvolveConfig:
    """An evolution config from its TOML file (docs/evolution.md lists the fields)."""
    from zmpgait.evolution.config import load_config as _load

    return _load(path)


def evolve(config: EvolveConfig | str | Path | None = None, *, out: str | Path = "runs/evolve",
           genome: str | None = None, population: int | None = None,
           generations: int | None = None, seed: int | None = None, force: bool = False,
           resume: bool = False, progress: Any = None) -> dict[str, Any]:
    """Run a gait evolution into the run folder ``out``, as ``zmpgait evolve`` does.

    Args:
        config: an :class:`~zmpgait.evolution.config.EvolveConfig`, a config TOML
            file, or None for the built-in one; ``genome``, ``population``,
            ``generations`` and ``seed`` override its fields.
        out: run folder (``config.toml``, logs, ``best_gait.toml``, ``summary.json``).
        force: start over in an existing run folder.
        resume: continue the run in ``out`` from its checkpoint (no other arguments).
        progress: called with a ``Progress`` record after every generation.

    Returns:
        the run's summary (as in ``summary.json``).
    """
    from zmpgait.errors import ParameterError
    from zmpgait.evolution.config import EvolveConfig
    from zmpgait.evolution.run import Evolution

    if resume:
        if config is not None or any(v is not None for v in (genome, population,
                                                              generations, seed)):
            raise ParameterError("resume continues a run with its own config; give no "
                                 "config, genome, population, generations or seed with it")
        evo = Evolution.resume(out)
    else:
        cfg = (config if isinstance(config, EvolveConfig)
               else load_config(config) if config is not None else EvolveConfig())
        cfg = cfg.with_overrides(genome=genome, population=population,
                                 generations=generations, seed=seed)
        evo = Evolution(cfg, out, force=force)
    return evo.run(progress=progress)
