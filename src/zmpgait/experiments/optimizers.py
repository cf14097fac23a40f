"""Optimiser comparison: the GA, CMA-ES and policy gradient on equal trial budgets.

Every optimiser (``[optimizer] kind``: ``ga``, ``cmaes``, ``policy-gradient``)
evolves the same genome from the same seed gait for the same seeds, one run
folder per optimiser and seed under the experiment folder
(``ga-seed0``, ...), resumed where it holds the same config. Equal budgets:
CMA-ES and policy gradient get ``budget`` trials (``[optimizer] trials``);
the GA of population M gets the fewest generations G whose nominal trials
``M + G·(M − elite)`` reach it (420 = 24 + 33·12), and every run is compared
on its first ``budget`` trials (from ``individuals.jsonl``): the best fitness
among them, the speed of that best gait, and the best stable speed (the
fastest individual that walked the whole trial without falling, becoming
unstable or being cut short), and the trials each run took to reach the
GA's median best.

Data: ``optimizers.json`` (per optimiser and seed: best fitness, speeds, the
best-so-far curves of fitness and stable speed over trials; the rank tests),
``optimizers.md`` (the table: median [min, max] over seeds; Kruskal-Wallis
across optimisers and two-sided Mann-Whitney of each against the GA,
``scipy.stats``; with three seeds a pair cannot reach p < 0.1) and
``optimizers.png`` (best fitness and best stable speed against trials: median
and range over seeds, one line per optimiser).

With ``genomes`` (``--genomes zmp,kinematic``) each genome's runs and files
are in a folder of its name (``zmp/ga-seed0``, ...), and the experiment
folder's ``optimizers.json`` / ``.md`` / ``.png`` hold them all (one column of
panels per genome).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from zmpgait.errors import ParameterError
from zmpgait.evolution.config import EvolveConfig
from zmpgait.evolution.optimizers import OPTIMIZERS, OptimizerConfig
from zmpgait.evolution.run import Evolution
from zmpgait.io.jsonio import write_json
from zmpgait.io.safefs import write_text


@dataclasses.dataclass(frozen=True)
class OptimizersConfig:
    """Scale of the optimiser comparison.

    Attributes:
        budget: trials per run.
        seeds: run seeds, the same for every optimiser.
        population: the GA's M (its generations follow from the budget).
        optimizers: which of :data:`~zmpgait.evolution.optimizers.OPTIMIZERS`.
        evolve: everything else of the runs (genome, trial, weights, and the
            ``[optimizer]`` settings of CMA-ES and policy gradient).
        genomes: several genomes, each in its own folder (empty: ``evolve``'s
            genome, its runs in the experiment folder itself).
    """

    budget: int = 420
    seeds: tuple[int, ...] = (0, 1, 2)
    population: int = 24
    optimizers: tuple[str, ...] = OPTIMIZERS
    evolve: EvolveConfig = dataclasses.field(default_factory=EvolveConfig)
    genomes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.budget, bool) or not isinstance(self.budget, int) or not (
                self.population <= self.budget <= 10**7):
            raise ParameterError(f"optimizers.budget = {self.budget!r} must be an integer of "
                                 f"at least the GA's population ({self.population})")
        if not self.seeds:
            raise ParameterError("optimizers.seeds is empty: at least one seed")
        unknown = [o for o in self.optimizers if o not in OPTIMIZERS]
        if unknown or not self.optimizers:
            raise ParameterError(f"optimizers.optimizers names {unknown[:1] or '[]'}; "
                                 f"allowed: {', '.join(OPTIMIZERS)}")
        from zmpgait.evolution.genome import GENOME_PRESETS

        bad = [g for g in self.genomes if g not in GENOME_PRESETS]
        if bad or len(set(self.genomes)) < len(self.genomes):
            raise ParameterError(f"optimizers.genomes = {list(self.genomes)!r}; allowed: "
                                 f"each of {', '.join(GENOME_PRESETS)} at most once")

    def for_genome(self, genome: str) -> OptimizersConfig:
        """The comparison of one genome."""
        return dataclasses.replace(self, genomes=(),
                                   evolve=self.evolve.replace(**{"run.genome": genome}))

    def run_config(self, kind: str, seed: int) -> EvolveConfig:
        """The config of one run."""
        base = self.evolve
        ga = dataclasses.replace(base.ga, population=self.population)
        children = ga.population - ga.elite
        generations = max(0, math.ceil((self.budget - ga.population) / children))
        ga = dataclasses.replace(ga, generations=generations)
        opt = dataclasses.replace(base.optimizer, kind=kind,
                                  trials=0 if kind == "ga" else self.budget)
        if kind == "ga":  # the other optimisers' settings are not the GA run's
            opt = OptimizerConfig()
        return dataclasses.replace(base, run=dataclasses.replace(base.run, seed=seed), ga=ga,
                                   optimizer=opt)


def run_optimizers(cfg: OptimizersConfig, out: str | Path, force: bool = False
                   ) -> dict[str, Any]:
    """Run every optimiser for every seed, then gather, test and plot.

    A run folder that already holds the same config is resumed (a finished one
    is only re-summarised); ``force`` starts every run over. With
    ``cfg.genomes``, one comparison per genome in ``out/GENOME``, then the
    experiment's files over all of them.
    """
    from zmpgait.io.progress import bar

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if cfg.genomes:
        return gather_genomes(out, cfg, {g: run_optimizers(cfg.for_genome(g), out / g, force)
                                         for g in cfg.genomes})
    runs = [(k, s) for k in cfg.optimizers for s in cfg.seeds]
    with bar(len(runs) * cfg.budget, f"optimizers ({out.name})", unit="trial") as pbar:
        for i, (kind, seed) in enumerate(runs):
            run_cfg = cfg.run_config(kind, seed)
            folder = out / f"{kind}-seed{seed}"
            evo = Evolution.continued(run_cfg, folder, force)

            def shown(p, i=i, name=folder.name) -> None:
                pbar.n = i * cfg.budget + min(p.trials, cfg.budget)
                pbar.set_postfix_str(f"{name} best {p.best:.1f}", refresh=True)

            evo.run(progress=shown)
    return gather(out, cfg)


def run_record(folder: Path, budget: int) -> dict[str, Any]:
    """One run's numbers over its first ``budget`` trials (``individuals.jsonl``)."""
    best, best_speed, stable = -math.inf, None, None
    curve: list[float | None] = []
    stable_curve: list[float | None] = []
    with open(folder / "individuals.jsonl") as f:
        for line in f:
            r = json.loads(line)
            if r["trial"] >= budget:
                break
            if r["valid"] and r["fitness"] is not None:
                if r["fitness"] > best:
                    best, best_speed = r["fitness"], r["speed_mm_s"]
                s = r["speed_mm_s"]
                if s is not None and (stable is None or s > stable):
                    stable = s
            curve.append(best if math.isfinite(best) else None)
            stable_curve.append(stable)
    summary = json.loads((folder / "summary.json").read_text())
    return {"folder": folder.name, "best_fitness": best if math.isfinite(best) else None,
            "best_speed_mm_s": best_speed, "best_stable_speed_mm_s": stable,
            "trials": len(curve), "trials_run": summary["trials"],
            "generations": summary["generations"],
            "screened_share": summary.get("screened_share", 0.0),
            "invalid_trials": summary.get("invalid_trials", {}),
            "wall_s": summary["wall_s"], "curve": curve, "stable_curve": stable_curve}


def _spread(values: list[float | None]) -> dict[str, float | None]:
    """Median, min and max of the values that are not None (None where there are none)."""
    v = np.array([x for x in values if x is not None], float)
    if not v.size:
        return {"median": None, "min": None, "max": None}
    return {"median": float(np.median(v)), "min": float(v.min()), "max": float(v.max())}


def trials_to_reach(curve: list[float | None], target: float) -> int | None:
    """Trials a run took until its best so far reached ``target`` (None: never)."""
    for i, v in enumerate(curve):
        if v is not None and v >= target:
            return i + 1
    return None


def rank_tests(best: dict[str, list[float]], reference: str = "ga") -> dict[str, Any]:
    """Kruskal-Wallis across the optimisers and two-sided Mann-Whitney of each
    against ``reference``, on the best fitness per seed (NaN where a test
    cannot be made: one seed, or every value the same)."""
    from scipy import stats

    groups = {k: [v for v in vals if v is not None and math.isfinite(v)]
              for k, vals in best.items()}

    def safe(fn: Any, *samples: list[float]) -> float:
        if any(len(s) < 2 for s in samples) or len(set().union(*map(set, samples))) < 2:
            return float("nan")
        try:
            return float(fn(*samples).pvalue)
        except ValueError:
            return float("nan")

    kruskal = (safe(stats.kruskal, *groups.values()) if len(groups) >= 2 else float("nan"))
    pairs = {}
    if reference in groups:
        for k, g in groups.items():
            if k != reference:
                pairs[k] = safe(lambda a, b: stats.mannwhitneyu(a, b, alternative="two-sided"),
                                g, groups[reference])
    return {"kruskal_p": kruskal, "mannwhitney_vs": reference, "mannwhitney_p": pairs}


def gather(out: str | Path, cfg: OptimizersConfig) -> dict[str, Any]:
    """``optimizers.json``, ``optimizers.md`` and ``optimizers.png`` from the runs."""
    from zmpgait.experiments.figures import plot_optimizers

    out = Path(out)
    data: dict[str, Any] = {"genome": cfg.evolve.run.genome,
                            "budget": cfg.budget, "seeds": list(cfg.seeds),
                            "population": cfg.population,
                            "ga_generations": cfg.run_config("ga", cfg.seeds[0]).ga.generations,
                            "optimizer_settings": dataclasses.asdict(cfg.evolve.optimizer),
                            "optimizers": {}}
    for kind in cfg.optimizers:
        runs = [dict(run_record(out / f"{kind}-seed{s}", cfg.budget), seed=s)
                for s in cfg.seeds]
        d: dict[str, Any] = {"runs": runs}
        for key in ("best_fitness", "best_speed_mm_s", "best_stable_speed_mm_s"):
            d[key] = _spread([r[key] for r in runs])
        data["optimizers"][kind] = d
    ga = data["optimizers"].get("ga", {}).get("best_fitness", {}).get("median")
    data["ga_median_best"] = ga
    for d in data["optimizers"].values():  # how soon each run is as good as the GA's median
        reach = [None if ga is None else trials_to_reach(r["curve"], ga) for r in d["runs"]]
        d["trials_to_ga_median"] = {"per_seed": reach,
                                    "reached": sum(t is not None for t in reach),
                                    **_spread(reach)}
    data["tests"] = rank_tests({k: [r["best_fitness"] for r in d["runs"]]
                                for k, d in data["optimizers"].items()})
    write_json(out / "optimizers.json", data)
    write_text(out / "optimizers.md", format_optimizers(data))
    plot_optimizers(data, out / "optimizers.png")
    return data


def format_optimizers(data: dict[str, Any]) -> str:
    """Markdown table of the comparison."""
    def rng(d: dict[str, Any], fmt: str = ".1f") -> str:
        if d["median"] is None:
            return "n/a"
        return f"{d['median']:{fmt}} [{d['min']:{fmt}}, {d['max']:{fmt}}]"

    def p(v: float) -> str:
        return "n/a" if v is None or not math.isfinite(v) else f"{v:.3f}"

    def reach(d: dict[str, Any]) -> str:
        r = d.get("trials_to_ga_median")
        if r is None or data.get("ga_median_best") is None:
            return "n/a"
        n = len(r["per_seed"])
        if not r["reached"]:
            return f"0/{n}"
        return f"{r['reached']}/{n}: {rng(r, '.0f')}"

    t = data["tests"]
    genome = data.get("genome")
    lines = ["## Optimisers on equal trial budgets"
             + (f": {genome} genome" if genome else ""), "",
             f"{data['budget']} trials per run (the GA: population {data['population']}, "
             f"{data['ga_generations']} generations), seeds {data['seeds']}; median "
             "[min, max] over the seeds of each run's best within the budget; trials to "
             "the GA's median best: the seeds that reached it, and their trials.", "",
             "| optimiser | best fitness | speed of the best [mm/s] | best stable speed "
             "[mm/s] | trials to the GA's median best | Mann-Whitney p vs GA |",
             "|---|---|---|---|---|---|"]
    for kind, d in data["optimizers"].items():
        vs = "—" if kind == t["mannwhitney_vs"] else p(t["mannwhitney_p"].get(kind))
        lines.append(f"| {kind} | {rng(d['best_fitness'])} | {rng(d['best_speed_mm_s'])} | "
                     f"{rng(d['best_stable_speed_mm_s'])} | {reach(d)} | {vs} |")
    lines += ["", f"Kruskal-Wallis across the optimisers: p = {p(t['kruskal_p'])} "
              "(rank tests on the best fitness per seed; n/a: too few seeds or all equal)."]
    return "\n".join(lines) + "\n"


def gather_genomes(out: str | Path, cfg: OptimizersConfig,
                   genomes: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The experiment's files over every genome's comparison (genome -> its
    :func:`gather` data, each also in ``out/GENOME``)."""
    from zmpgait.experiments.figures import plot_optimizers

    out = Path(out)
    data: dict[str, Any] = {"budget": cfg.budget, "seeds": list(cfg.seeds),
                            "population": cfg.population, "genomes": genomes}
    write_json(out / "optimizers.json", data)
    write_text(out / "optimizers.md",
               "\n".join(format_optimizers(d) for d in data["genomes"].values()))
    plot_optimizers(data, out / "optimizers.png")
    return data
