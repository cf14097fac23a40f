"""Robust fitness: does a gait evolved over randomised robots hold up better?

Two evolutions from the same seed gait, genome, GA constants and GA seed, on
equal trial budgets (:mod:`zmpgait.evolution.ga`'s ask/tell, the same
feasibility screen as ``zmpgait evolve``):

- *plain*: one nominal trial per individual, the paper's fitness;
- *robust*: ``rand.trials`` randomised trials per individual
  (:class:`zmpgait.evolution.randomized.RandomizedEvaluator`), their mean or
  quantile.

The robust run spends its budget first; the plain run then gets as many
trials (it stops before the generation that would exceed them), so with K
trials per individual it runs about K times the generations.

Both best gaits then walk the same ``test_trials`` *unseen* randomisations
(seeds from a stream the evolutions never use; paired: trial i is the same
robot for both) and ``stick_trials`` crossings of a stick field
(:func:`zmpgait.experiments.terrain.cross_field`, at each gait's own nominal
speed). Reported: medians, quartiles and ranges of the test fitness and speed,
falls, a two-sided Mann-Whitney U test (SciPy) of the fitnesses (a fall ranks
lowest) and of the stick-field progress, and the paired win count.

Data first: ``robust.json``; ``robust.md`` is drawn from it.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from zmpgait.errors import ParameterError
from zmpgait.evolution.evaluate import Evaluation, evaluate_gaits, plannable
from zmpgait.evolution.evaluators import make_evaluator
from zmpgait.evolution.ga import ElitistGA, GAConfig
from zmpgait.evolution.genome import Genome
from zmpgait.evolution.randomized import RandomizedEvaluator
from zmpgait.experiments.robust_format import format_robust, format_robust_seeds
from zmpgait.experiments.terrain import TerrainConfig, cross_field
from zmpgait.gait.params import GaitParams
from zmpgait.gait.presets import DEFAULT_PRESET, preset
from zmpgait.io.jsonio import write_json
from zmpgait.io.safefs import write_text
from zmpgait.measure.metrics import MetricsConfig
from zmpgait.robot.ers7 import ers7
from zmpgait.sim.randomize import RandomizationConfig, RandomizedSimulator
from zmpgait.sim.terrain import StickField
from zmpgait.sim.trial import Simulator, TrialConfig
from zmpgait.sim.world import World

EVOLVE_STREAM, TEST_STREAM, STICK_SEED0 = 1, 2, 1_000_000


@dataclasses.dataclass(frozen=True)
class RobustConfig:
    """Scale of the robust-fitness experiment.

    Attributes:
        genome: ``zmp`` or ``kinematic``.
        preset: seed gait preset ("" = the genome's default).
        free: free genes (empty: every gene of the genome).
        population: GA population.
        budget: trials of the robust evolution (the plain one gets as many).
        rand: the randomisation and aggregation of the robust fitness (and of
            the test trials, which use it with other seeds).
        trial: the trial of evolution and test.
        metrics: how trials are measured.
        test_trials: unseen randomisations per gait.
        stick_trials: stick-field crossings per gait (0: none).
        sensitivity_trials: test robots per component of the sensitivity
            analysis (each randomised component alone; 0: none).
        sticks: the stick field.
        seed: GA seed and seed of every trial stream.
        nthread: rollout threads of the tests (None: all cores).
        evaluator: the evolutions' backend (``run.evaluator``'s values; every one
            gives the same fitnesses).
        threads: the evolutions' cores (0: all).
    """

    genome: str = "zmp"
    preset: str = ""
    free: tuple[str, ...] = ()
    population: int = 12
    budget: int = 600
    rand: RandomizationConfig = dataclasses.field(default_factory=RandomizationConfig)
    trial: TrialConfig = dataclasses.field(
        default_factory=lambda: TrialConfig(duration=5.0))
    metrics: MetricsConfig = dataclasses.field(
        default_factory=lambda: MetricsConfig(cop_support=False))
    test_trials: int = 40
    stick_trials: int = 20
    sensitivity_trials: int = 20
    sticks: StickField = dataclasses.field(default_factory=StickField)
    seed: int = 0
    nthread: int | None = None
    evaluator: str = "process"
    threads: int = 0

    def __post_init__(self) -> None:
        from zmpgait.evolution.config import RunConfig

        RunConfig(evaluator=self.evaluator, threads=self.threads)  # checked as a run's are
        for name, lo, hi in (("population", 2, 10_000), ("budget", 1, 10**8),
                             ("test_trials", 2, 100_000), ("stick_trials", 0, 100_000),
                             ("sensitivity_trials", 0, 100_000),
                             ("seed", 0, 2**32 - 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ParameterError(f"robust.{name} = {v!r}; allowed: an integer in "
                                     f"[{lo}, {hi}]")
        if self.genome not in DEFAULT_PRESET:
            raise ParameterError(f"robust.genome = {self.genome!r}; allowed: "
                                 + ", ".join(DEFAULT_PRESET))
        if self.budget < self.population * self.rand.trials:
            raise ParameterError(f"robust.budget = {self.budget} is less than one population "
                                 f"of robust individuals ({self.population} x "
                                 f"{self.rand.trials} trials)")

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["rand"] = self.rand.as_dict()
        d["free"] = list(self.free)
        return d


def _seeds(seed: int, stream: int, start: int, n: int) -> list[int]:
    return [int(np.random.SeedSequence([seed, stream, start + i]).generate_state(1)[0])
            for i in range(n)]


def evolve(evaluator: Any, genome: Genome, cfg: RobustConfig, budget: int,
           per_individual: int, say: Callable[[str], None] = lambda _m: None,
           label: str = "") -> dict[str, Any]:
    """An elitist GA over ``genome`` until its next generation would pass
    ``budget`` trials (``per_individual`` trials each); the initial population
    always completes. Returns the best genes and gait, and the trial count."""
    ga_cfg = GAConfig(population=cfg.population, generations=100_000)
    robot = ers7()
    ga = ElitistGA(ga_cfg, genome.low, genome.high, genome.encode(genome.seed),
                   uniform_init=genome.is_zmp_gene(),
                   rng=np.random.default_rng(np.random.SeedSequence([cfg.seed, 0])),
                   accept=lambda x: not plannable(genome.decode(x), robot, cfg.trial))
    trials = individuals = 0
    best_history: list[float] = []
    while not ga.done:
        n_next = cfg.population if ga.phase == "init" else cfg.population - ga_cfg.elite
        if ga.phase != "init" and trials + n_next * per_individual > budget:
            break
        x = ga.ask()
        gaits = [genome.decode(v, name=f"{label}{individuals + i}") for i, v in enumerate(x)]
        evals = evaluator.evaluate(gaits, _seeds(cfg.seed, EVOLVE_STREAM, individuals, len(x)))
        individuals += len(x)
        trials += len(x) * per_individual
        ga.tell(x, np.array([e.fitness for e in evals]))
        if ga.phase != "init":
            best_history.append(float(np.max(ga.fitness)))
            say(f"{label}: generation {ga.generation}, {trials} trials, best "
                f"{best_history[-1]:.1f}")
    x, fitness = ga.best()
    return {"genes": dict(zip(genome.names, map(float, x), strict=True)),
            "fitness": fitness, "trials": trials, "individuals": individuals,
            "generations": ga.generation, "best_history": best_history,
            "screened_share": ga.screened_share,
            "gait": genome.decode(x, name=f"{label}best")}


def _summary(evals: list[Evaluation]) -> dict[str, Any]:
    f = np.array([e.fitness if e.valid else -math.inf for e in evals])
    ok = f[np.isfinite(f)]
    speed = np.array([e.speed_mm_s for e in evals if e.valid])

    def stats(v: np.ndarray) -> dict[str, Any]:
        if v.size == 0:
            return {"median": None, "q25": None, "q75": None, "min": None, "max": None}
        q = np.quantile(v, [0.25, 0.5, 0.75])
        return {"median": float(q[1]), "q25": float(q[0]), "q75": float(q[2]),
                "min": float(v.min()), "max": float(v.max())}

    return {"trials": len(evals), "invalid": int(np.sum(~np.isfinite(f))),
            "fitness": stats(ok), "speed_mm_s": stats(speed),
            # with falls counted as the worst: the median of every trial
            "median_all": float(np.median(f)) if np.isfinite(np.median(f)) else None,
            "per_trial": [float(v) if math.isfinite(v) else None for v in f],
            "reasons": sorted({e.reason.split(" at ")[0] for e in evals if not e.valid})}


COMPONENTS: dict[str, tuple[str, ...]] = {
    "friction": ("friction", "casing_friction"), "mass": ("mass",), "com": ("com_mm",),
    "servo": ("servo_band",), "noise": ("accel_noise", "gyro_noise"), "push": ("push_speed",)}
"""The randomised components of the sensitivity analysis and their ranges."""


def component_only(rand: RandomizationConfig, component: str) -> RandomizationConfig:
    """``rand`` with every range but ``component``'s set to 0 (one trial each)."""
    keep = COMPONENTS[component]
    zero = {f: 0.0 for names in COMPONENTS.values() for f in names if f not in keep}
    return dataclasses.replace(rand, trials=1, **zero)


def sensitivity(gaits: dict[str, GaitParams], cfg: RobustConfig,
                seeds: list[int]) -> dict[str, Any]:
    """Each gait on the robots of ``seeds`` with one randomised component at a time,
    and with none (``nominal``: the same seeds, only the start perturbation and
    camera noise differing from trial to trial): median fitness, falls, median speed,
    and the median paired drop from nominal (the same seed), per component."""
    out: dict[str, Any] = {}
    base: dict[str, np.ndarray] = {}
    for component in ("nominal", *COMPONENTS):
        rand = (RandomizationConfig.zero() if component == "nominal"
                else component_only(cfg.rand, component))
        out[component] = {}
        with RandomizedSimulator(rand, nthread=cfg.nthread) as sim:
            for name, g in gaits.items():
                evals = evaluate_gaits(sim, [g] * len(seeds), seeds, cfg.trial, cfg.metrics)
                f = np.array([e.fitness if e.valid else -math.inf for e in evals])
                if component == "nominal":
                    base[name] = f
                drop = f - base[name]
                ok = np.isfinite(drop)
                speed = [e.speed_mm_s for e in evals if e.valid]
                out[component][name] = {
                    "median_fitness": float(np.median(f)) if np.isfinite(np.median(f)) else None,
                    "falls": int(np.sum(~np.isfinite(f))),
                    "median_speed_mm_s": float(np.median(speed)) if speed else None,
                    "median_drop": float(np.median(drop[ok])) if ok.any() else None}
    return out


def _mwu(a: np.ndarray, b: np.ndarray) -> dict[str, Any]:
    from scipy.stats import mannwhitneyu

    low = min(np.min(a[np.isfinite(a)], initial=0.0), np.min(b[np.isfinite(b)], initial=0.0))
    a = np.where(np.isfinite(a), a, low - 1e6)  # a fall ranks below every walk
    b = np.where(np.isfinite(b), b, low - 1e6)
    if np.all(a == a[0]) and np.array_equal(a, b):
        return {"U": None, "p": None, "note": "identical samples"}
    r = mannwhitneyu(a, b, alternative="two-sided")
    return {"U": float(r.statistic), "p": float(r.pvalue),
            "auc": float(r.statistic) / (a.size * b.size)}


def _sticks(gait: GaitParams, speed: float, cfg: RobustConfig) -> dict[str, Any]:
    field = cfg.sticks
    tcfg = TerrainConfig(trials=cfg.stick_trials, field=field, sticks=(field.kind,),
                         diameters=(), sparse_to_dense=False, sweep_sticks=field.kind)
    with Simulator(world=World(sticks=field), nthread=cfg.nthread) as sim:
        r = cross_field(sim, gait, field, float(np.clip(speed, 100.0, 600.0)),
                        cfg.stick_trials, tcfg, seed0=STICK_SEED0)
    progress = [o["progress"] for o in r["outcomes"]]
    return {"trials": r["trials"], "full": r["full"], "partial": r["partial"],
            "rate": r["rate"], "wilson95": r["wilson95"],
            "rules": {k: {"full": v["full"], "rate": v["rate"]} for k, v in r["rules"].items()},
            "controls_full": r["controls"]["full"], "progress": progress,
            "progress_median": float(np.median(progress)),
            "stopped_by": [o["stopped_by"] for o in r["outcomes"]]}


def run_robust(cfg: RobustConfig, out: str | Path,
               progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The experiment (module doc); writes ``robust.json`` and ``robust.md`` to ``out``."""
    say = progress or (lambda _m: None)
    t_start = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    seed_gait = preset(cfg.preset or DEFAULT_PRESET[cfg.genome])
    genome = Genome.preset(cfg.genome, seed_gait, list(cfg.free) or None)
    k = cfg.rand.trials
    wall: dict[str, float] = {}

    t0 = time.perf_counter()
    robust_ev = RandomizedEvaluator(make_evaluator(cfg.evaluator, cfg.trial, cfg.metrics,
                                                   cfg.threads, rand=cfg.rand), cfg.rand)
    try:
        robust = evolve(robust_ev, genome, cfg, cfg.budget, k, say, "robust")
    finally:
        robust_ev.close()
    wall["evolve_robust"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    plain_ev = make_evaluator(cfg.evaluator, cfg.trial, cfg.metrics, cfg.threads)
    try:
        plain = evolve(plain_ev, genome, cfg, robust["trials"], 1, say, "plain")
    finally:
        plain_ev.close()
    wall["evolve_plain"] = time.perf_counter() - t0
    gaits = {"plain": plain["gait"], "robust": robust["gait"]}

    t0 = time.perf_counter()
    test_seeds = _seeds(cfg.seed, TEST_STREAM, 0, cfg.test_trials)
    nominal_seeds = _seeds(cfg.seed, TEST_STREAM, 0, 3)  # the first three test seeds
    results: dict[str, Any] = {}
    with (RandomizedSimulator(dataclasses.replace(cfg.rand, trials=1),
                              nthread=cfg.nthread) as rsim,
          Simulator(nthread=cfg.nthread) as flat):
        for name, g in gaits.items():
            results[name] = {
                "randomized": _summary(evaluate_gaits(rsim, [g] * cfg.test_trials, test_seeds,
                                                      cfg.trial, cfg.metrics)),
                "nominal": _summary(evaluate_gaits(flat, [g] * 3, nominal_seeds, cfg.trial,
                                                   cfg.metrics))}
            say(f"test {name}: median fitness "
                f"{results[name]['randomized']['fitness']['median']}")
    wall["test_randomized"] = time.perf_counter() - t0
    sens = None
    if cfg.sensitivity_trials > 0:
        t0 = time.perf_counter()
        sens = sensitivity(gaits, cfg, test_seeds[:cfg.sensitivity_trials]
                           if cfg.sensitivity_trials <= cfg.test_trials
                           else _seeds(cfg.seed, TEST_STREAM, 0, cfg.sensitivity_trials))
        wall["sensitivity"] = time.perf_counter() - t0

    def fitness_of(name: str) -> np.ndarray:
        return np.array([-math.inf if v is None else v
                         for v in results[name]["randomized"]["per_trial"]])

    fr, fp = fitness_of("robust"), fitness_of("plain")
    comparison: dict[str, Any] = {"randomized_fitness_mwu": _mwu(fr, fp),
                                  "paired_robust_wins": int(np.sum(fr > fp)),
                                  "paired_ties": int(np.sum(fr == fp))}
    if cfg.stick_trials > 0:
        t0 = time.perf_counter()
        for name, g in gaits.items():
            speed = results[name]["nominal"]["speed_mm_s"]["median"] or 100.0
            results[name]["sticks"] = _sticks(g, speed, cfg)
            say(f"sticks {name}: {results[name]['sticks']['full']} of {cfg.stick_trials} full")
        comparison["stick_progress_mwu"] = _mwu(np.array(results["robust"]["sticks"]["progress"]),
                                                np.array(results["plain"]["sticks"]["progress"]))
        wall["sticks"] = time.perf_counter() - t0
    wall["total"] = time.perf_counter() - t_start
    overlap = set(test_seeds) & {s for s in _seeds(cfg.seed, EVOLVE_STREAM, 0,
                                                   max(plain["individuals"],
                                                       robust["individuals"]))}
    result = {
        "config": cfg.as_dict(),
        "evolution": {name: {kk: v for kk, v in r.items() if kk != "gait"} | {
            "gait": r["gait"].to_dict()} for name, r in (("plain", plain), ("robust", robust))},
        "test": results, "comparison": comparison, "sensitivity": sens,
        "test_seeds_unseen": not overlap, "wall_s": wall,
    }
    write_json(out / "robust.json", result, indent=1)
    write_text(out / "robust.md", format_robust(result))
    return result


def smoke_config() -> RobustConfig:
    """Tiny settings: seconds, for tests."""
    return RobustConfig(
        genome="kinematic", population=4, budget=16,
        rand=RandomizationConfig(trials=2), trial=TrialConfig(duration=1.0, settle=0.2, ramp=0.4),
        metrics=MetricsConfig(cop_support=False, skip=0.1), test_trials=4, stick_trials=2,
        sensitivity_trials=2,
        sticks=StickField(start=200.0, extent=200.0, max_sticks=8), nthread=0,
        evaluator="serial")


def robust_smoke(out: str | Path) -> dict[str, Any]:
    """:func:`run_robust` at :func:`smoke_config`."""
    return run_robust(smoke_config(), out)


def run_robust_seeds(cfg: RobustConfig, seeds: tuple[int, ...], out: str | Path,
                     progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """:func:`run_robust` once per GA seed (``out/seedN``), then the comparison across
    seeds: ``robust_seeds.json`` and ``robust_seeds.md``.

    Per seed, the two gaits' median fitness on that seed's unseen robots and their
    falls and full stick crossings; across seeds, the Wilcoxon signed-rank test
    (SciPy, two-sided) of the paired medians (robust against plain, the pair of one
    seed), the sign count, and the Mann-Whitney test of every test trial pooled.
    A seed folder that already holds ``robust.json`` of the same config is reused.
    """
    import json

    from scipy.stats import wilcoxon

    say = progress or (lambda _m: None)
    if not seeds or len(set(seeds)) < len(seeds):
        raise ParameterError(f"robust seeds {list(seeds)!r}: at least one, each once")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    per_seed: list[dict[str, Any]] = []
    pooled: dict[str, list[float]] = {"plain": [], "robust": []}
    for s in seeds:
        c = dataclasses.replace(cfg, seed=s)
        folder = out / f"seed{s}"
        done = folder / "robust.json"
        r = None
        if done.is_file():
            try:
                old = json.loads(done.read_text())
                r = old if old.get("config") == json.loads(json.dumps(c.as_dict())) else None
            except (OSError, ValueError):
                r = None
        if r is None:
            say(f"seed {s}")
            r = run_robust(c, folder, progress=progress)
        row: dict[str, Any] = {"seed": s}
        for name in ("plain", "robust"):
            t = r["test"][name]
            per = [-math.inf if v is None else v for v in t["randomized"]["per_trial"]]
            pooled[name] += per
            row[name] = {"median_fitness": float(np.median(per)),
                         "falls": t["randomized"]["invalid"],
                         "trials": t["randomized"]["trials"],
                         "nominal_fitness": t["nominal"]["fitness"]["median"],
                         "median_speed_mm_s": t["randomized"]["speed_mm_s"]["median"],
                         "sticks_full": t.get("sticks", {}).get("full"),
                         "stick_trials": t.get("sticks", {}).get("trials")}
        row["robust_wins_paired"] = r["comparison"]["paired_robust_wins"]
        row["mannwhitney_p"] = r["comparison"]["randomized_fitness_mwu"]["p"]
        per_seed.append(row)
    diff = np.array([r["robust"]["median_fitness"] - r["plain"]["median_fitness"]
                     for r in per_seed])
    finite = diff[np.isfinite(diff)]
    wil: dict[str, Any] = {"statistic": None, "p": None}
    if finite.size >= 2 and np.any(finite != 0):
        w = wilcoxon(finite, alternative="two-sided")
        wil = {"statistic": float(w.statistic), "p": float(w.pvalue)}
    sens: dict[str, Any] = {}
    for s in seeds:
        one = json.loads((out / f"seed{s}" / "robust.json").read_text()).get("sensitivity")
        for comp, d in (one or {}).items():
            for name in ("plain", "robust"):
                sens.setdefault(comp, {}).setdefault(name, []).append(d[name]["median_drop"])
    sens_median = {comp: {name: (float(np.median([v for v in vals if v is not None]))
                                 if any(v is not None for v in vals) else None)
                          for name, vals in d.items()} for comp, d in sens.items()}
    result = {"config": cfg.as_dict() | {"seed": None}, "seeds": list(seeds),
              "per_seed": per_seed,
              "across_seeds": {"median_difference": float(np.median(diff)),
                               "robust_better_seeds": int(np.sum(diff > 0)),
                               "wilcoxon": wil,
                               "pooled_mannwhitney": _mwu(np.array(pooled["robust"]),
                                                          np.array(pooled["plain"])),
                               "sensitivity_median_drop": sens_median}}
    write_json(out / "robust_seeds.json", result, indent=1)
    write_text(out / "robust_seeds.md", format_robust_seeds(result))
    return result


__all__ = ["RobustConfig", "format_robust", "format_robust_seeds", "robust_smoke",
           "run_robust", "run_robust_seeds"]
