"""Every experiment of the paper in one command, its report and its verdicts.

``zmpgait paper --out DIR`` (what ``make paper`` runs) does, in order, each in
its own sub-folder of ``DIR``:

1. ``learning``: Fig. 4, both genomes, ``seeds`` seeds, the default fitness;
2. ``weights``: the fitness-weight study (its default weighting is step 1's
   runs, re-summarised, not evolved again);
3. ``start``: the heading change while the gait ramps in, both planners;
4. ``psd``: Fig. 5 at 310 mm/s, same speed and cadence (and at periods
   0.28-0.45 s);
5. ``terrain``: Table 1 with flat-ground controls, both lane rules, loose
   sticks (main rows) and fixed ones (sensitivity), each gait's swing
   clearance, and the pair again at matched forearm clearance;
6. ``topspeed``: the top stable speed and its band over the servo constants;
7. ``report``: the HTML and Markdown report with the verdicts of the four
   claims (:mod:`zmpgait.experiments.verdicts`).

``paper.json`` records each step's wall time and the whole run's (a call with
only some steps updates theirs and notes itself as ``last_call``). Evolutions
that were interrupted continue where they stopped (their run folders resume);
the other steps are re-run. ``scale = "smoke"`` runs the same steps at a tiny
scale (about two minutes), for the tests.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from zmpgait.errors import ParameterError
from zmpgait.io.jsonio import write_json

SCALES = ("paper", "smoke")
STEPS = ("learning", "weights", "start", "psd", "terrain", "topspeed", "report")


@dataclasses.dataclass(frozen=True)
class PaperConfig:
    """Scale of the whole pipeline.

    Attributes:
        scale: ``paper`` (``make paper``) or ``smoke`` (seconds per step).
        steps: the steps to run (default all, in order).
        videos: render the best gaits' videos into the report.
        evaluator, address: the evolutions' backend and, for ``ray``, its cluster
            (every backend gives the same fitnesses).
    """

    scale: str = "paper"
    steps: tuple[str, ...] = STEPS
    videos: bool = True
    evaluator: str = "process"
    address: str = ""

    def __post_init__(self) -> None:
        from zmpgait.evolution.config import RunConfig

        RunConfig(evaluator=self.evaluator, address=self.address)  # checked before any work
        if self.scale not in SCALES:
            raise ParameterError(f"paper.scale = {self.scale!r}; allowed: {', '.join(SCALES)}")
        bad = [s for s in self.steps if s not in STEPS]
        if bad:
            raise ParameterError(f"paper.steps names {bad[0]!r}; allowed: {', '.join(STEPS)}")


def _configs(scale: str, evaluator: str = "process", address: str = "") -> dict[str, Any]:
    """Every step's configuration at ``scale``, its evolutions on ``evaluator``."""
    from zmpgait.evolution.config import EvolveConfig
    from zmpgait.experiments.learning import LearningConfig
    from zmpgait.experiments.psd import SWEEP_PERIODS, PsdConfig
    from zmpgait.experiments.start import StartConfig
    from zmpgait.experiments.terrain import TerrainConfig
    from zmpgait.experiments.topspeed import TopSpeedConfig
    from zmpgait.experiments.weights import WeightStudyConfig
    from zmpgait.sim.terrain import StickField
    from zmpgait.sim.trial import TrialConfig

    run = {"evaluator": evaluator, "address": address or None}
    if scale == "paper":
        # Fig. 4 over ten seeds (what make paper's half hour allows); the two other
        # weightings over the first five
        seeds, pop, gens = (0, 1, 2, 3, 4), 20, 20
        evolve = EvolveConfig().with_overrides(**run)
        return {
            "learning": LearningConfig(seeds=tuple(range(10)), population=pop,
                                       generations=gens, evolve=evolve),
            # the default weighting (from learning), the earlier per-second
            # reading and its σ × 0.1; `experiment weights` runs the others
            "weights": WeightStudyConfig(weightings=("robot", "per-second", "per-second-0.1"),
                                         seeds=seeds, population=pop, generations=gens,
                                         evolve=evolve),
            "start": StartConfig(),
            "psd": PsdConfig(speed=310.0, trials=10, periods=SWEEP_PERIODS),
            "terrain": TerrainConfig(matched_clearance=True),
            "topspeed": TopSpeedConfig(evaluator=evaluator, address=address),
        }
    # smoke: 2 s trials, and no stability check of each run's best gait at its end
    # (run.check; the learning and weight steps do not read it)
    evolve = EvolveConfig(trial=TrialConfig(duration=2.0)).with_overrides(check=False, **run)
    seeds = (0, 1)
    return {
        "learning": LearningConfig(seeds=seeds, population=4, generations=1, evolve=evolve),
        "weights": WeightStudyConfig(weightings=("per-second", "robot"), seeds=seeds,
                                     population=4, generations=1, evolve=evolve),
        "start": StartConfig(trials=2, after=2.0),
        "psd": PsdConfig(speed=300.0, trials=2, duration=3.0, periods=(0.32, 0.40)),
        "terrain": TerrainConfig(speeds=(300.0,), trials=2, diameters=(),
                                 sparse_to_dense=False, field=StickField(extent=600.0),
                                 matched_clearance=True, clearance_duration=3.0,
                                 clearance_search=3),
        "topspeed": TopSpeedConfig(population=4, generations=1, repeats=1, check_trials=5,
                                   duration=3.0, lane_length_m=0.8, band_max_evals=2,
                                   evaluator=evaluator, address=address),
    }


def run_paper(cfg: PaperConfig, out: str | Path,
              log: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """Run the steps of ``cfg`` into ``out``; returns ``paper.json``'s content."""
    from zmpgait.gait.io import load_gait

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    confs = _configs(cfg.scale, cfg.evaluator, cfg.address)
    record: dict[str, Any] = {"scale": cfg.scale, "steps": {}}
    previous = out / "paper.json"
    if set(cfg.steps) != set(STEPS) and previous.exists():  # keep the other steps' times
        old = json.loads(previous.read_text())
        if old.get("scale") == cfg.scale:
            record = old
    t_all = time.perf_counter()

    def gaits() -> dict[str, Any]:
        return {g: load_gait(out / "learning" / f"best_{g}.toml") for g in ("zmp", "kinematic")}

    for step in STEPS:
        if step not in cfg.steps:
            continue
        log(f"[{step}] ...")
        t0 = time.perf_counter()
        folder = out / step
        if step == "learning":
            from zmpgait.experiments.learning import run_learning

            run_learning(confs["learning"], folder)
        elif step == "weights":
            from zmpgait.experiments.weights import run_weights

            run_weights(confs["weights"], folder, learning=out / "learning",
                        learning_seeds=confs["learning"].seeds)
        elif step == "start":
            from zmpgait.experiments.start import run_start

            run_start(gaits(), confs["start"], folder)
        elif step == "psd":
            from zmpgait.experiments.psd import run_psd

            run_psd(gaits(), confs["psd"], folder)
        elif step == "terrain":
            from zmpgait.experiments.terrain import run_terrain

            run_terrain(gaits(), confs["terrain"], folder)
        elif step == "topspeed":
            from zmpgait.experiments.topspeed import run_topspeed

            g = gaits()
            run_topspeed(g["zmp"], g["kinematic"], confs["topspeed"], folder)
        elif step == "report":
            from zmpgait.outputs.report import build_report

            parts = [out / s for s in STEPS[:-1] if (out / s).exists()]
            # the paper folder's own report folder: an older zmpgait's is replaced
            build_report(parts, folder, videos=cfg.videos, scale=cfg.scale, force=True)
        wall = time.perf_counter() - t0
        record["steps"][step] = {"wall_s": wall}
        log(f"[{step}] {wall:.0f} s")
    if set(cfg.steps) == set(STEPS):
        record["wall_s"] = time.perf_counter() - t_all
    else:
        record["last_call"] = {"steps": list(cfg.steps), "wall_s": time.perf_counter() - t_all}
    write_json(out / "paper.json", record)
    return record
