"""Fig. 4: learning curves of the ZMP and the kinematic genome, several seeds.

Both genomes are evolved with the same GA, population and generation limit
(so the same number of children per generation), one run folder per genome
and seed under the experiment folder; ``learning.json`` gathers the
per-generation statistics and each run's best, ``best_zmp.toml`` and
``best_kinematic.toml`` keep the best gait of each genome over all seeds for
the experiments that follow.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from zmpgait.evolution.config import EvolveConfig
from zmpgait.evolution.run import Evolution, read_generations
from zmpgait.io.jsonio import write_json
from zmpgait.io.safefs import copy_file

GENOMES = ("zmp", "kinematic")


@dataclasses.dataclass(frozen=True)
class LearningConfig:
    """Scale of the learning-curve experiment."""

    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    population: int = 24
    generations: int = 25
    evolve: EvolveConfig = dataclasses.field(default_factory=EvolveConfig)


def run_learning(cfg: LearningConfig, out: str | Path, force: bool = False) -> dict[str, Any]:
    """Evolve every genome for every seed, then gather and plot.

    A run folder that already holds the same config is resumed (a finished
    one is only re-summarised), so an interrupted experiment continues where
    it stopped; ``force`` starts every run over.
    """
    from zmpgait.io.progress import bar

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runs = [(g, s) for g in GENOMES for s in cfg.seeds]
    with bar(len(runs) * cfg.generations, f"learning ({out.name})", unit="gen") as pbar:
        for k, (genome, seed) in enumerate(runs):
            run_cfg = cfg.evolve.with_overrides(genome=genome, seed=seed,
                                                population=cfg.population,
                                                generations=cfg.generations)
            folder = out / f"{genome}-seed{seed}"
            evo = Evolution.continued(run_cfg, folder, force)

            def shown(p, k=k, name=folder.name) -> None:
                pbar.n = k * cfg.generations + p.generation
                pbar.set_postfix_str(f"{name} best {p.best:.1f}", refresh=True)

            evo.run(progress=shown)
    return gather(out, cfg)


def gather(out: str | Path, cfg: LearningConfig) -> dict[str, Any]:
    """``learning.json``, the best gaits and ``learning_curves.png`` from the runs."""
    from zmpgait.evolution.figure import plot_learning_curves

    out = Path(out)
    data: dict[str, Any] = {"seeds": list(cfg.seeds), "population": cfg.population,
                            "generations": cfg.generations, "genomes": {}}
    for genome in GENOMES:
        runs = []
        for seed in cfg.seeds:
            folder = out / f"{genome}-seed{seed}"
            summary = json.loads((folder / "summary.json").read_text())
            runs.append({"seed": seed, "folder": folder.name,
                         "generations": read_generations(folder),
                         "best_fitness": summary["best_fitness"],
                         "best_speed_mm_s": summary["best_speed_mm_s"],
                         "seed_fitness": summary["seed_fitness"],
                         "trials": summary["trials"],
                         "screened_share": summary.get("screened_share", 0.0),
                         "invalid_trials": summary.get("invalid_trials", {})})
        best = max(runs, key=lambda r: r["best_fitness"])
        copy_file(out / best["folder"] / "best_gait.toml", out / f"best_{genome}.toml")
        fit = np.array([r["best_fitness"] for r in runs])
        data["genomes"][genome] = {
            "runs": runs, "best_of_seeds": best["folder"],
            "screened_share_median": float(np.median([r["screened_share"] for r in runs])),
            "best_fitness_median": float(np.median(fit)),
            "best_fitness_min": float(fit.min()), "best_fitness_max": float(fit.max()),
        }
    write_json(out / "learning.json", data)
    plot_learning_curves(out / "learning.json", out / "learning_curves.png")
    return data
