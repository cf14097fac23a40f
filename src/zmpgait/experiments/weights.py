"""Fitness-weight study: which genome the paper's Fig. 4 claim favours, per weighting.

The paper writes its fitness as ``v - δ - σ - μ`` without units or weights.
For each weighting of ``v w_v - δ w_δ - σ w_σ - μ w_μ`` both genomes are
evolved over the same seeds (the learning experiment, one folder per
weighting), and the verdict compares the ZMP genome's best fitness per seed
with the kinematic genome's: the difference of their medians with a
bootstrap 95 % interval (``scipy.stats.bootstrap``) and the two-sided
Mann-Whitney U test (``scipy.stats.mannwhitneyu``). A genome wins where the
interval excludes 0 on its side and the test's p value is below 0.05 (with
five seeds each the exact test can reach 0.008; with three, not below 0.1);
otherwise the seeds do not decide.

Weightings (:data:`WEIGHTINGS`): ``robot``, the paper's sum with each term as
the robot computes it (mm/s, deg, m/s² per reading, a rate: all weights 1,
the default); ``per-second``, the same sum with σ per second [m/s³] and μ in
per cent (σ weighted 125, μ 100: this project's earlier reading, under which
slowing down always pays), and that σ weighted 0.3 and 0.1
(``per-second-0.3``, ``per-second-0.1``); ``normalised``: every term divided by
its value for the kinematic seed gait (``trot``) on the evolution's first
trial, so that each counts as much as the seed's speed does.

The weighting equal to the evolutions' default (``robot``: all weights 1)
is the learning experiment itself: given its folder (``learning``), those
runs are re-summarised there instead of evolved again.

Data: ``weights.json`` (per weighting: the weights, every run's best
fitness, the verdict), ``weights.md`` and ``weights.png``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from zmpgait.errors import ParameterError
from zmpgait.evolution.config import EvolveConfig
from zmpgait.experiments.learning import LearningConfig, run_learning
from zmpgait.io.jsonio import write_json
from zmpgait.io.safefs import write_text
from zmpgait.measure.metrics import FitnessWeights

WEIGHTINGS: dict[str, FitnessWeights | None] = {
    "robot": FitnessWeights(),
    "per-second": FitnessWeights(accel_change=125.0, frame_loss=100.0),
    "per-second-0.3": FitnessWeights(accel_change=37.5, frame_loss=100.0),
    "per-second-0.1": FitnessWeights(accel_change=12.5, frame_loss=100.0),
    "normalised": None,
}
"""The weightings studied; None: normalised by the kinematic seed gait's terms."""
ALPHA = 0.05
"""Significance level of the verdict's rank test."""
POWER = 0.8
"""The share of repeated comparisons a resolvable difference wins (its power)."""


@dataclasses.dataclass(frozen=True)
class WeightStudyConfig:
    """Scale of the weight study.

    Attributes:
        weightings: names from :data:`WEIGHTINGS`.
        seeds: GA seeds, the same for every weighting and genome.
        population, generations: the GA's.
        evolve: everything else of the evolutions (trial, GA constants).
    """

    weightings: tuple[str, ...] = ("robot", "per-second", "per-second-0.1", "normalised")
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    population: int = 24
    generations: int = 25
    evolve: EvolveConfig = dataclasses.field(default_factory=EvolveConfig)

    def __post_init__(self) -> None:
        unknown = [w for w in self.weightings if w not in WEIGHTINGS]
        if unknown:
            raise ParameterError(f"weights.weightings names {unknown[0]!r}; allowed: "
                             + ", ".join(WEIGHTINGS))
        if len(self.seeds) < 2:
            raise ParameterError("weights.seeds needs at least 2 seeds per genome for a verdict")


def verdict(zmp: Sequence[float], kinematic: Sequence[float], seed: int = 0
            ) -> dict[str, Any]:
    """Which genome wins on best fitness per seed, with its uncertainty.

    Args:
        zmp, kinematic: the best fitness of each seed's run.
        seed: seed of the bootstrap's resampling.

    Returns:
        ``median_difference`` (ZMP minus kinematic), its bootstrap 95 %
        percentile interval ``interval``, the Mann-Whitney ``p_value`` and
        ``winner``: ``zmp`` or ``kinematic`` where the interval excludes 0 on
        that side and p < :data:`ALPHA`, else ``undecided``;
        ``resolvable_difference``: :func:`resolvable_difference` of the seeds.
    """
    from scipy import stats

    z, k = np.asarray(zmp, float), np.asarray(kinematic, float)
    diff = float(np.median(z) - np.median(k))
    if z.size < 2 or k.size < 2:  # one seed: no interval, no test
        return {"median_difference": diff, "interval": [float("nan"), float("nan")],
                "p_value": float("nan"), "winner": "undecided",
                "resolvable_difference": float("nan")}
    res = stats.bootstrap((z, k), lambda a, b, axis=-1: np.median(a, axis=axis)
                          - np.median(b, axis=axis), n_resamples=9999,
                          confidence_level=0.95, method="percentile",
                          rng=np.random.default_rng(seed))
    low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
    p = float(stats.mannwhitneyu(z, k, alternative="two-sided").pvalue)
    decided = p < ALPHA
    winner = ("zmp" if decided and low > 0 else "kinematic" if decided and high < 0
              else "undecided")
    return {"median_difference": diff, "interval": [low, high], "p_value": p,
            "winner": winner, "resolvable_difference": resolvable_difference(z, k, seed=seed)}


def resolvable_difference(zmp: Sequence[float], kinematic: Sequence[float],
                          power: float = POWER, seed: int = 0) -> float:
    """The smallest difference of the genomes' medians that this many seeds
    resolve: the shift of one genome's best fitness at which the two-sided
    Mann-Whitney test at :data:`ALPHA` rejects in ``power`` of repeated
    comparisons (``scipy.stats.power``, 2000 simulated comparisons per shift).

    Each simulated comparison draws as many seeds per genome as given, from
    that genome's own values around their median (their spread, not their
    location), so the figure says how far apart the genomes would have to be
    for a new set of seeds of the same spread to tell them apart; NaN with
    fewer than 2 seeds of either or no spread at all.
    """
    from scipy import stats

    z, k = np.asarray(zmp, float), np.asarray(kinematic, float)
    if z.size < 2 or k.size < 2:
        return float("nan")
    zc, kc = z - np.median(z), k - np.median(k)
    spread = float(max(np.ptp(z), np.ptp(k)))
    if spread == 0.0:
        return float("nan")

    def test(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
        return stats.mannwhitneyu(x, y, axis=axis, alternative="two-sided").pvalue

    def power_at(shift: float) -> float:
        rng = np.random.default_rng(seed)  # the same draws at every shift

        def rz(size: tuple[int, ...]) -> np.ndarray:
            return rng.choice(zc, size=size) + shift

        def rk(size: tuple[int, ...]) -> np.ndarray:
            return rng.choice(kc, size=size)

        res = stats.power(test, (rz, rk), (z.size, k.size), significance=ALPHA,
                          vectorized=True, n_resamples=2000)
        return float(res.power)

    lo, hi = 0.0, spread
    while power_at(hi) < power:
        hi *= 2.0
        if hi > 1e3 * spread:  # the test cannot reach ALPHA with these counts
            return float("inf")
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if power_at(mid) >= power else (mid, hi)
        if hi - lo <= 1e-3 * spread:
            break
    return hi


def normalised_weights(evolve: EvolveConfig) -> FitnessWeights:
    """Weights that divide every term by its value for the ``trot`` seed gait,
    walked on the evolutions' first trial (a term that is 0 there keeps 1)."""
    from zmpgait.evolution.evaluate import evaluate_gaits
    from zmpgait.evolution.run import trial_seed
    from zmpgait.gait.presets import trot
    from zmpgait.sim.trial import Simulator

    with Simulator() as sim:
        e = evaluate_gaits(sim, [trot()], [trial_seed(evolve.run.seed, 0)], evolve.trial,
                           evolve.metrics)[0]
    if not e.valid:
        raise ParameterError(f"the seed gait trot cannot walk for the normalisation: {e.reason}")

    def inv(name: str) -> float:
        v = abs(e.terms[name]["value"])
        return 1.0 / v if v > 0 else 1.0

    return FitnessWeights(speed=inv("speed"), direction=inv("direction_deviation"),
                          accel_change=inv("accel_change"), frame_loss=inv("frame_loss"))


def run_weights(cfg: WeightStudyConfig, out: str | Path, force: bool = False,
                learning: str | Path | None = None,
                learning_seeds: Sequence[int] | None = None) -> dict[str, Any]:
    """Evolve both genomes under every weighting, then the verdicts and the figure.

    Args:
        learning: a learning experiment's folder with the same population and
            generations; the weighting equal to its weights takes its runs
            (resumed or re-summarised there, never started over).
        learning_seeds: that experiment's seeds (default: ``cfg.seeds``); the
            other weightings are evolved over ``cfg.seeds``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in cfg.weightings:
        w = WEIGHTINGS[name] or normalised_weights(cfg.evolve)
        evolve = dataclasses.replace(cfg.evolve, metrics=dataclasses.replace(
            cfg.evolve.metrics, weights=w))
        folder, again, seeds = out / name, force, tuple(cfg.seeds)
        if learning is not None and w == cfg.evolve.metrics.weights:
            folder, again = Path(learning), False
            seeds = tuple(learning_seeds if learning_seeds is not None else cfg.seeds)
        learn = run_learning(LearningConfig(seeds=seeds, population=cfg.population,
                                            generations=cfg.generations, evolve=evolve),
                             folder, force=again)
        best = {g: [r["best_fitness"] for r in d["runs"]] for g, d in learn["genomes"].items()}
        speed = {g: [r["best_speed_mm_s"] for r in d["runs"]]
                 for g, d in learn["genomes"].items()}
        rows.append({"weighting": name, "weights": dataclasses.asdict(w),
                     "folder": str(folder), "seeds": list(seeds),
                     "screened_share": {g: [r["screened_share"] for r in d["runs"]]
                                        for g, d in learn["genomes"].items()},
                     "best_fitness": best, "best_speed_mm_s": speed,
                     "verdict": verdict(best["zmp"], best["kinematic"])})
    data = {"config": {"weightings": list(cfg.weightings), "seeds": list(cfg.seeds),
                       "population": cfg.population, "generations": cfg.generations},
            "weightings": rows}
    write_json(out / "weights.json", data)
    write_text(out / "weights.md", format_weights(data))
    from zmpgait.experiments.figures import plot_weights

    plot_weights(data, out / "weights.png")
    return data


def format_weights(data: dict[str, Any]) -> str:
    """Markdown table of the verdict per weighting."""
    lines = ["## Fitness-weight study", "",
             f"Both genomes, seeds {data['config']['seeds']} (a weighting's own where its "
             f"row says), population {data['config']['population']}, "
             f"{data['config']['generations']} generations. Resolvable: the smallest "
             f"difference of medians these seeds resolve ({POWER:.0%} power, Mann-Whitney "
             f"at {ALPHA}).", "",
             "| weighting | seeds | ZMP best (median) | kinematic best (median) | difference "
             "[bootstrap 95 %] | Mann-Whitney p | resolvable | winner |",
             "|---|---|---|---|---|---|---|---|"]
    for r in data["weightings"]:
        v = r["verdict"]
        z, k = r["best_fitness"]["zmp"], r["best_fitness"]["kinematic"]
        res = v.get("resolvable_difference", float("nan"))
        lines.append(f"| {r['weighting']} | {len(r.get('seeds', z))} | {np.median(z):.3g} | "
                     f"{np.median(k):.3g} | "
                     f"{v['median_difference']:+.3g} [{v['interval'][0]:+.3g}, "
                     f"{v['interval'][1]:+.3g}] | {v['p_value']:.2f} | {res:.3g} | "
                     f"{v['winner']} |")
    return "\n".join(lines) + "\n"
