"""Top speed: the fastest gait that stays stable (docs/method.md section 4.4: 455 mm/s).

1. Reference: the kinematic gait brought to 310 mm/s on flat carpet walks
   ``check_trials`` seeded, perturbed trials; its mean σ and μ are the limits,
   each raised to the seed gait's own at that speed where the seed is already
   above it, measured on exactly the trials the evolution gives its first
   individual (the evolution then may not make the gait less stable than the
   worse of the two; ``limits.from`` says which one set each).
2. Evolution for speed (objective ``speed``) from the seed gait brought to the
   reference speed, its ZMP genes perturbed rather than redrawn (a stable
   start): an individual walks
   ``repeats`` seeded, perturbed trials and scores their mean speed, valid
   only if none falls and its mean σ and μ are within the limits.
3. Check: the best gait walks ``check_trials`` fresh seeded trials; its speed
   (mean, spread), falls, σ and μ are reported beside the paper's 455 mm/s and
   the best published real ERS-7 walks.
4. Band (``band``): the servo constants are identified only within bands
   (:data:`zmpgait.calibration.CALIBRATED`, docs/calibration.md). On each
   band's low and high end (one constant there, the others at the fit), and at
   the fit itself, the best gait's step length is searched for the fastest
   *stable* version of it (:func:`top_stable_step`: stable as in the check,
   on the check's seeds); the spread of those top speeds is the top speed's
   band.

Data: ``topspeed.json`` and ``topspeed.md`` (and ``topspeed_band.png``); the
evolution's run folder is ``evolution/`` (with its learning curve).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from zmpgait.calibration import CALIBRATED, Band, current_value, load_bands, variant
from zmpgait.errors import ParameterError
from zmpgait.evolution.config import EvolveConfig
from zmpgait.evolution.objective import ObjectiveConfig
from zmpgait.evolution.run import Evolution
from zmpgait.experiments.psd import match_speed
from zmpgait.gait.io import dump_gait, gait_from_dict, load_gait
from zmpgait.gait.params import GaitParams, Locus, field_bounds
from zmpgait.gait.planners import make_planner
from zmpgait.jsonio import write_json
from zmpgait.metrics import MetricsConfig, measure
from zmpgait.sim.trial import Simulator, TrialConfig, TrialFailure

PUBLISHED = {"paper (ZMP + GA, real ERS-7)": 455.0, "rUNSWift 2005, learned": 410.0,
             "UPenn": 390.0}
"""Forward speeds to compare with [mm/s] (docs/method.md section 4.4, docs/robot.md section 9)."""


SERVO_CONSTANTS = ("gain_scale", "no_load_speed", "stall_torque")
"""The constants whose band edges the band search walks (the servo's)."""

BAND_LIMITS = ("fit", "reference")
"""Where the band search's σ and μ limits come from (:class:`TopSpeedConfig`)."""

REFERENCE_SEED0 = 1000
"""First seed of the reference gait's trials."""


@dataclasses.dataclass(frozen=True)
class TopSpeedConfig:
    """Scale of the top-speed experiment.

    Attributes:
        reference_speed: speed of the reference kinematic gait [mm/s].
        repeats: seeded trials per individual of the evolution.
        population, generations: the evolution's size.
        check_trials: seeded trials of the final check and of every step of the
            band search.
        start_yaw_deg, start_joint_deg: start perturbation of those trials [deg].
        duration: walking time per trial [s].
        seed: the evolution's seed.
        band: measure the top stable speed on the calibrated bands' edges.
        band_constants: the constants whose two band edges are walked (names of
            :data:`zmpgait.calibration.CONSTANTS`; default the three servo ones).
        band_step_factor: ratio of one step of the search's bracketing, up from
            a stable step or down from an unstable one [-] (an assumption; on
            the paper run 1.2 bracketed the fit's top in one step, an edge's at
            a third of the fit's step in six).
        band_resolution: the bisection stops when the bracket's larger step is
            within this share of its smaller one [-] (0.02: about 11 mm/s at
            560 mm/s, several times the check's spread of about 2 mm/s).
        band_max_evals: most evaluations (``check_trials`` trials each) per
            robot of the search (10: the fit's top is bracketed and resolved in
            about 6, an edge whose top is a third of the fit's in about 10).
        evaluator, address: the evolution's backend and, for ``ray``, its cluster
            (the backends give the same fitnesses; :class:`~zmpgait.evolution.config.RunConfig`).
        band_limits: the σ and μ limits on every robot: ``"fit"``, the
            experiment's own (measured on the fit robot); ``"reference"``, the
            reference gait's, brought to ``reference_speed`` and walked on
            that robot as in step 1 (a stiffer servo shakes the reference
            too).
    """

    reference_speed: float = 310.0
    repeats: int = 3
    population: int = 24
    generations: int = 25
    check_trials: int = 10
    start_yaw_deg: float = 1.0
    start_joint_deg: float = 0.5
    duration: float = 10.0
    seed: int = 0
    band: bool = True
    band_constants: tuple[str, ...] = SERVO_CONSTANTS
    band_step_factor: float = 1.2
    band_resolution: float = 0.02
    band_max_evals: int = 10
    band_limits: str = "reference"
    evaluator: str = "process"
    address: str = ""

    def __post_init__(self) -> None:
        from zmpgait.evolution.config import RunConfig

        RunConfig(evaluator=self.evaluator, address=self.address)  # checked before any work
        if isinstance(self.check_trials, bool) or self.check_trials < 1:
            raise ParameterError(f"topspeed.check_trials = {self.check_trials!r}; allowed: an "
                             "integer >= 1")
        from zmpgait.calibration import CONSTANTS

        known = [c.name for c in CONSTANTS]
        for name in self.band_constants:
            if name not in known:
                raise ParameterError(f"topspeed.band_constants holds {name!r}; allowed: "
                                 + ", ".join(known))
        if not 1.01 <= self.band_step_factor <= 3.0:
            raise ParameterError(f"topspeed.band_step_factor = {self.band_step_factor} is outside "
                             "[1.01, 3.0]")
        if not 0.001 <= self.band_resolution <= 0.5:
            raise ParameterError(f"topspeed.band_resolution = {self.band_resolution} is outside "
                             "[0.001, 0.5]")
        if isinstance(self.band_max_evals, bool) or not 1 <= self.band_max_evals <= 50:
            raise ParameterError(f"topspeed.band_max_evals = {self.band_max_evals!r}; allowed: an "
                             "integer in [1, 50]")
        if self.band_limits not in BAND_LIMITS:
            raise ParameterError(f"topspeed.band_limits = {self.band_limits!r}; allowed: "
                             + ", ".join(BAND_LIMITS))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TopSpeedConfig:
        """The config of a ``topspeed.json`` (its ``config``; unknown keys left out)."""
        names = {f.name for f in dataclasses.fields(cls)}
        kw = {k: v for k, v in d.items() if k in names}
        if "band_constants" in kw:
            kw["band_constants"] = tuple(kw["band_constants"])
        return cls(**kw)


def _trials(sim: Simulator, gait: GaitParams, cfg: TopSpeedConfig, seed0: int
            ) -> list[dict[str, Any]]:
    trial = TrialConfig(duration=cfg.duration, start_yaw_deg=cfg.start_yaw_deg,
                        start_joint_deg=cfg.start_joint_deg)
    seeds = [seed0 + k for k in range(cfg.check_trials)]
    # planners made inside the run: an infeasible one is a failed trial
    make = functools.partial(make_planner, gait, sim.robot)
    out = []
    for seed, tr in zip(seeds, sim.run([make for _ in seeds], trial, seeds), strict=True):
        if isinstance(tr, TrialFailure):
            out.append({"seed": seed, "fell": True, "valid": False, "reason": tr.reason})
            continue
        m = measure(tr, gait.timing.period, MetricsConfig(cop_support=False), sim.robot)
        out.append({"seed": seed, "fell": m.fell or m.diverged, "valid": m.fitness.valid,
                    "reason": m.fitness.reason, "speed_mm_s": m.speed_mm_s,
                    "accel_change": m.accel_change, "frame_loss": m.frame_loss,
                    "direction_deviation_deg": m.direction_deviation_deg})
    return out


def _first_evaluation(gait: GaitParams, evolve: EvolveConfig, cfg: TopSpeedConfig
                      ) -> dict[str, float]:
    """Mean σ and μ of ``gait`` over the repeated trials that the evolution of
    ``evolve`` walks its first individual on (the same seeds, model and trial)."""
    from zmpgait.evolution.evaluate import evaluate_gaits
    from zmpgait.evolution.objective import repeat_seeds
    from zmpgait.evolution.run import trial_seed

    seeds = repeat_seeds([trial_seed(evolve.run.seed, 0)], cfg.repeats)
    with Simulator() as sim:
        evals = evaluate_gaits(sim, [gait] * len(seeds), seeds, evolve.trial, evolve.metrics)
    if not all(e.valid for e in evals):
        return {}
    return {key: float(np.mean([e.metrics[key] for e in evals]))
            for key in ("accel_change", "frame_loss")}


def _summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in rows if not r["fell"]]
    pick = {k: [r[k] for r in ok] for k in ("speed_mm_s", "accel_change", "frame_loss")}
    return {"trials": len(rows), "falls": len(rows) - len(ok),
            **{f"{k}_mean": float(np.mean(v)) if v else None for k, v in pick.items()},
            "speed_mm_s_std": float(np.std(pick["speed_mm_s"])) if ok else None,
            "speed_mm_s_min": float(np.min(pick["speed_mm_s"])) if ok else None}


CHECK_SEED0 = 2000
"""First seed of the check's trials; the band search walks the same seeds."""


def _with_step(gait: GaitParams, step: float) -> GaitParams:
    return dataclasses.replace(gait, locus=dataclasses.replace(gait.locus, step_length=step))


def stability(rows: list[dict[str, Any]], limits: dict[str, float]) -> tuple[bool, str]:
    """(stable, why not) of one gait's trials: stable when every trial is valid
    (walked, no fall) and the mean σ and μ are within ``limits`` (the
    experiment's ``accel_change`` [m/s³] and ``frame_loss`` [%])."""
    bad = [r for r in rows if r["fell"] or not r.get("valid", True)]
    if bad:
        return False, f"{len(bad)} of {len(rows)} trials invalid ({bad[0].get('reason')})"
    for key, unit in (("accel_change", "m/s³"), ("frame_loss", "%")):
        mean = float(np.mean([r[key] for r in rows]))
        if not mean <= limits[key]:
            return False, f"mean {key} {mean:.1f} {unit} > limit {limits[key]:.1f}"
    return True, ""


def top_stable_step(sim: Simulator, gait: GaitParams, limits: dict[str, float],
                    cfg: TopSpeedConfig, seed0: int = CHECK_SEED0) -> dict[str, Any]:
    """The fastest stable version of ``gait`` on ``sim``'s robot, by its step length.

    From the gait's own step length, the step is multiplied (stable) or
    divided (unstable) by ``cfg.band_step_factor`` until stability changes,
    then the bracket [largest stable, smallest unstable] is bisected until its
    ends are within ``cfg.band_resolution`` of each other, in at most
    ``cfg.band_max_evals`` evaluations. Each evaluation walks ``cfg.check_trials``
    seeded, perturbed trials (seeds ``seed0`` ...) and is judged by
    :func:`stability`; a step whose plan is infeasible is unstable. Steps stay in
    the bounds of ``locus.step_length``. The largest stable step found is the
    result (no stable step above it was seen: the search is monotone);
    stability between evaluated steps is assumed to change once.

    Returns:
        ``top_speed_mm_s_mean`` / ``_std`` (over the trials; None if no step
        was stable), ``step_length_mm``, ``bracket_mm`` [stable, unstable or
        None], ``censored`` (None; ``"step_bound"``: stable at the step
        bound, the top may be higher; ``"no_stable_step"``: none of the steps
        tried was stable, the top is below the slowest tried), ``resolved``
        (the bracket reached the resolution), ``evaluations`` and
        ``history`` (every evaluation's step [mm], stability, speed, σ, μ).
    """
    b = field_bounds(Locus)["step_length"]
    history: list[dict[str, Any]] = []

    def evaluate(step: float) -> dict[str, Any]:
        step = float(np.clip(step, b.low, b.high))
        rows = _trials(sim, _with_step(gait, step), cfg, seed0)
        ok, why = stability(rows, limits)
        s = _summary(rows)
        e = {"step_length_mm": step, "stable": ok, "reason": why,
             "speed_mm_s_mean": s["speed_mm_s_mean"], "speed_mm_s_std": s["speed_mm_s_std"],
             "falls": s["falls"], "accel_change_mean": s["accel_change_mean"],
             "frame_loss_mean": s["frame_loss_mean"]}
        history.append(e)
        return e

    factor = cfg.band_step_factor
    first = evaluate(gait.locus.step_length)
    good, bad = (first, None) if first["stable"] else (None, first)
    while len(history) < cfg.band_max_evals:
        if good is not None and bad is None:  # bracketing upwards
            if good["step_length_mm"] >= b.high:
                break
            e = evaluate(min(good["step_length_mm"] * factor, b.high))
        elif bad is not None and good is None:  # bracketing downwards
            step = bad["step_length_mm"] / factor
            if step <= b.low or step < 1.0:
                break
            e = evaluate(step)
        else:  # bisecting [good, bad]
            lo, hi = good["step_length_mm"], bad["step_length_mm"]
            if hi <= lo * (1.0 + cfg.band_resolution):
                break
            e = evaluate(0.5 * (lo + hi))
        if e["stable"]:
            good = e
        else:
            bad = e
    resolved = (good is not None and bad is not None
                and bad["step_length_mm"] <= good["step_length_mm"] * (1.0 + cfg.band_resolution))
    censored = ("no_stable_step" if good is None
                else "step_bound" if good["step_length_mm"] >= b.high else None)
    return {
        "top_speed_mm_s_mean": None if good is None else good["speed_mm_s_mean"],
        "top_speed_mm_s_std": None if good is None else good["speed_mm_s_std"],
        "step_length_mm": None if good is None else good["step_length_mm"],
        "accel_change_mean": None if good is None else good["accel_change_mean"],
        "frame_loss_mean": None if good is None else good["frame_loss_mean"],
        "bracket_mm": [None if good is None else good["step_length_mm"],
                       None if bad is None else bad["step_length_mm"]],
        "censored": censored, "resolved": resolved, "evaluations": len(history),
        "history": history,
    }


def band_variants(bands: Sequence[Band], names: Sequence[str]
                  ) -> list[tuple[str, str, float | None, str]]:
    """(constant, edge, value, unit) of every robot the band search walks: the
    fit (``"fit"``, ``"fit"``, None, "") first, then each constant of ``names``
    at its band's low and high end.

    Raises:
        ValueError: a constant of ``names`` has no band, or its band's fit is not
            the robot's default (the gait was evolved on the defaults).
    """
    by_name = {b.name: b for b in bands}
    out: list[tuple[str, str, float | None, str]] = [("fit", "fit", None, "")]
    for name in names:
        band = by_name.get(name)
        if band is None:
            raise ParameterError(f"the calibration has no band of {name!r}; it has: "
                             + ", ".join(by_name))
        default = current_value(name)
        if not np.isclose(band.value, default, rtol=1e-6, atol=0.0):
            raise ParameterError(
                f"constants.{name}.value = {band.value:g} of the calibration is not the "
                f"robot's {default:g} (robot/ers7.py, world.py); allowed: the calibration "
                "that set the robot's constants (the gait was evolved on them)")
        out += [(name, edge, value, band.unit) for edge, value in band.edges()]
    return out


def robot_limits(sim: Simulator, reference: GaitParams, cfg: TopSpeedConfig
                 ) -> dict[str, Any]:
    """The reference gait's limits on ``sim``'s robot: brought to
    ``cfg.reference_speed`` (:func:`~zmpgait.experiments.psd.match_speed`),
    then its mean σ [m/s³] and μ [%] over the reference's seeded trials, as
    step 1 of the experiment; ``error`` instead where it cannot reach the
    speed or falls."""
    try:
        ref_gait, speed, _ = match_speed(sim, reference, cfg.reference_speed)
    except ValueError as exc:
        return {"error": f"the reference cannot reach {cfg.reference_speed:g} mm/s: {exc}"}
    ref = _summary(_trials(sim, ref_gait, cfg, seed0=REFERENCE_SEED0))
    if ref["falls"]:
        return {"error": f"the reference falls in {ref['falls']} of {ref['trials']} trials",
                "reference_speed_mm_s": speed}
    return {"accel_change": ref["accel_change_mean"], "frame_loss": ref["frame_loss_mean"],
            "from": "reference on this robot", "reference_speed_mm_s": speed}


def measure_band(gait: GaitParams, limits: dict[str, float], cfg: TopSpeedConfig,
                 bands: Sequence[Band] = CALIBRATED, source: str = "recorded",
                 progress: Callable[[str], None] | None = None,
                 reference: GaitParams | None = None) -> dict[str, Any]:
    """Top stable speed of ``gait`` at the fit and on every band edge of
    ``cfg.band_constants`` (:func:`top_stable_step` on each robot), and its
    band [min, max] over them; the ``band`` section of ``topspeed.json``.

    Args:
        gait: the evolved best gait.
        limits: the experiment's σ [m/s³] and μ [%] limits.
        cfg: the trial settings (``check_trials``, ``duration``, start
            perturbation) and the search's.
        bands: the constants' fits and bands.
        source: where ``bands`` come from (said in the output).
        progress: called with a line per robot, or None.
        reference: the reference gait (needed for ``cfg.band_limits ==
            "reference"``).
    """
    if cfg.band_limits == "reference" and reference is None:
        raise ParameterError("topspeed.band_limits = 'reference' needs the reference gait")
    t0 = time.perf_counter()
    variants = []
    by_name = {b.name: b for b in bands}
    for name, edge, value, unit in band_variants(bands, cfg.band_constants):
        robot, world = (None, None) if value is None else variant(name, value)
        with Simulator(robot=robot, world=world) as sim:
            own = {"accel_change": limits["accel_change"], "frame_loss": limits["frame_loss"],
                   "from": "fit"}
            # the fit robot keeps the experiment's own limits (its check's); an
            # edge whose reference gait cannot reach the reference speed falls
            # back to them, and says so
            lim = own if cfg.band_limits == "fit" or value is None else robot_limits(
                sim, reference, cfg)
            if "error" in lim:
                lim = dict(own, **{"from": "fit: the reference gait cannot reach the "
                                           "reference speed on this robot",
                                   "error": lim["error"]})
            r = top_stable_step(sim, gait, lim, cfg)
        band = by_name.get(name)
        open_end = band is not None and (band.low_open if edge == "low" else band.high_open)
        variants.append({"constant": name, "edge": edge, "value": value, "unit": unit,
                         "band_open": open_end, "limits": lim, **r})
        if progress is not None:
            v = r["top_speed_mm_s_mean"]
            progress(f"band: {name} {edge} {'' if value is None else f'{value:g} '}-> "
                     + ("no stable step" if v is None else f"{v:.0f} mm/s") +
                     f" ({r['evaluations']} evaluations)")
    found = [v["top_speed_mm_s_mean"] for v in variants if v["top_speed_mm_s_mean"] is not None]
    censored = [f"{v['constant']} {v['edge']}: {v['censored']}" for v in variants
                if v["censored"]]
    return {
        "calibration": source,
        "limits": cfg.band_limits,
        "constants": {b.name: dataclasses.asdict(b) for b in bands
                      if b.name in cfg.band_constants},
        "search": {"step_factor": cfg.band_step_factor, "resolution": cfg.band_resolution,
                   "max_evals": cfg.band_max_evals, "trials": cfg.check_trials,
                   "seeds": [CHECK_SEED0, CHECK_SEED0 + cfg.check_trials - 1],
                   "start_step_mm": gait.locus.step_length,
                   "step_bounds_mm": [field_bounds(Locus)["step_length"].low,
                                      field_bounds(Locus)["step_length"].high]},
        "variants": variants,
        "fit_mm_s": variants[0]["top_speed_mm_s_mean"],
        "low_mm_s": min(found) if found else None,
        "high_mm_s": max(found) if found else None,
        "censored": censored,
        "paper_mm_s": PUBLISHED["paper (ZMP + GA, real ERS-7)"],
        "wall_s": time.perf_counter() - t0,
    }


def bands_of(calibration: str | Path | None) -> tuple[tuple[Band, ...], str]:
    """(bands, source): the recorded ones, or those of a ``calibration.json``."""
    if calibration is None:
        return CALIBRATED, "recorded: zmpgait.calibration.CALIBRATED (docs/calibration.md)"
    return load_bands(calibration), str(calibration)


def _write(result: dict[str, Any], out: Path) -> None:
    write_json(out / "topspeed.json", result)
    (out / "topspeed.md").write_text(format_topspeed(result))
    if "band" in result:
        from zmpgait.plots import plot_topspeed_band

        plot_topspeed_band(result["band"], out / "topspeed_band.png")


def run_topspeed_band(out: str | Path, cfg: TopSpeedConfig | None = None,
                      calibration: str | Path | None = None,
                      progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The band alone, on a finished top-speed folder: its ``topspeed.json``'s best
    gait, limits and trial settings, the search settings of ``cfg``; adds the
    ``band`` section to it and rewrites ``topspeed.md`` and the figure.

    Raises:
        ValueError: the folder holds no finished top-speed result.
    """
    out = Path(out)
    search = cfg or TopSpeedConfig()
    bands, source = bands_of(calibration)  # a bad calibration file stops here
    band_variants(bands, search.band_constants)
    path = out / "topspeed.json"
    try:
        result = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ParameterError(f"{path}: no finished top-speed result ({exc})") from None
    for key in ("config", "best", "limits"):
        if key not in result:
            raise ParameterError(f"{path}: no {key!r} section; a finished run of `zmpgait "
                             "experiment topspeed` has one")
    stored = TopSpeedConfig.from_dict(result["config"])
    cfg = dataclasses.replace(stored, **{f.name: getattr(search, f.name)
                                         for f in dataclasses.fields(TopSpeedConfig)
                                         if f.name.startswith("band")})
    best = gait_from_dict(result["best"]["gait"])
    reference = gait_from_dict(result["reference"]["gait"]) if "reference" in result else None
    result["config"] = dataclasses.asdict(cfg)
    result["band"] = measure_band(best, result["limits"], cfg, bands, source, progress,
                                  reference)
    _write(result, out)
    return result


def run_topspeed(seed_gait: GaitParams, reference: GaitParams, cfg: TopSpeedConfig,
                 out: str | Path, calibration: str | Path | None = None,
                 progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Reference limits, constrained evolution, final check and (``cfg.band``) the
    band over the calibrated constants (from ``calibration``, a
    ``calibration.json``, or the recorded :data:`~zmpgait.calibration.CALIBRATED`);
    writes the results."""
    from zmpgait.progress import bar

    out = Path(out)
    if cfg.band:  # a bad calibration file stops here, before any simulation
        bands, bands_source = bands_of(calibration)
        band_variants(bands, cfg.band_constants)
    out.mkdir(parents=True, exist_ok=True)
    with Simulator() as sim:
        ref_gait, ref_speed, search = match_speed(sim, reference, cfg.reference_speed)
        ref_rows = _trials(sim, ref_gait, cfg, seed0=REFERENCE_SEED0)
        # Start from the seed gait slowed to the reference speed: a stable start.
        start_gait, start_speed, _ = match_speed(sim, seed_gait, cfg.reference_speed)
    ref = _summary(ref_rows)
    if ref["falls"]:
        raise ParameterError(f"the reference gait falls in {ref['falls']} of {ref['trials']} "
                         "trials at the reference speed")
    seed_file = out / "seed_gait.toml"
    seed_file.write_text(dump_gait(start_gait))
    evolve = dataclasses.replace(
        EvolveConfig(),
        trial=TrialConfig(duration=cfg.duration, start_yaw_deg=cfg.start_yaw_deg,
                          start_joint_deg=cfg.start_joint_deg),
        objective=ObjectiveConfig(kind="speed", repeats=cfg.repeats,
                                  max_accel_change=ref["accel_change_mean"],
                                  max_frame_loss=ref["frame_loss_mean"]),
    ).with_overrides(genome=seed_gait.planner, seed_gait=str(seed_file.resolve()),
                     seed=cfg.seed, population=cfg.population, generations=cfg.generations,
                     random_zmp_init=False, init_rounds=30, evaluator=cfg.evaluator,
                     address=cfg.address or None)
    # The seed's own σ and μ on the trials the evolution gives its first
    # individual: where they are above the reference's, they are the limits.
    start = _first_evaluation(load_gait(seed_file), evolve, cfg)
    limits, source = {}, {}
    for key in ("accel_change", "frame_loss"):
        own = start.get(key)
        worse = own is not None and own > ref[f"{key}_mean"]
        limits[key] = own if worse else ref[f"{key}_mean"]
        source[key] = "seed" if worse else "reference"
    evolve = dataclasses.replace(evolve, objective=dataclasses.replace(
        evolve.objective, max_accel_change=limits["accel_change"],
        max_frame_loss=limits["frame_loss"]))
    run_dir = out / "evolve"
    evo = Evolution.continued(evolve, run_dir)
    with bar(cfg.generations, "top speed: evolving", unit="gen") as pbar:
        def shown(p) -> None:
            pbar.n = p.generation
            pbar.set_postfix_str(f"best {p.best:.1f} mm/s", refresh=True)

        summary = evo.run(progress=shown)
    best = load_gait(run_dir / "best_gait.toml")
    with Simulator() as sim:
        check_rows = _trials(sim, best, cfg, seed0=CHECK_SEED0)
    check = _summary(check_rows)
    stable = (check["falls"] == 0 and check["accel_change_mean"] <= limits["accel_change"]
              and check["frame_loss_mean"] <= limits["frame_loss"])
    result = {
        "config": dataclasses.asdict(cfg),
        "reference": {"gait": ref_gait.to_dict(), "measured_speed_mm_s": ref_speed,
                      "search": search, **ref, "rows": ref_rows},
        "limits": {**limits, "from": source, "seed_at_reference_speed": start},
        "evolution": {**{k: summary[k] for k in ("best_fitness", "seed_fitness", "trials",
                                                  "generations", "wall_s")},
                      "start_speed_mm_s": start_speed},
        "best": {"gait": best.to_dict(), **check, "stable_in_check": stable,
                 "rows": check_rows},
        "published_mm_s": PUBLISHED,
    }
    if cfg.band:
        result["band"] = measure_band(best, limits, cfg, bands, bands_source, progress,
                                      ref_gait)
    _write(result, out)
    return result


def format_topspeed(r: dict[str, Any]) -> str:
    """Markdown table of the top speed beside the published ones."""
    b, ref, lim = r["best"], r["reference"], r["limits"]

    def num(v: float | None, fmt: str = ".0f") -> str:
        return "–" if v is None else format(v, fmt)

    lines = [
        "## Top speed", "",
        f"Limits from the kinematic gait at {ref['measured_speed_mm_s']:.0f} mm/s "
        f"({ref['trials']} trials): σ ≤ {lim['accel_change']:.0f} m/s³, "
        f"μ ≤ {lim['frame_loss']:.1f} %, no fall.", "",
        "| gait | speed [mm/s] | falls | σ [m/s³] | μ [%] |", "|---|---|---|---|---|",
        f"| evolved for speed (this simulation, {b['trials']} check trials) | "
        f"{num(b['speed_mm_s_mean'])} ± {num(b['speed_mm_s_std'])} | {b['falls']} | "
        f"{num(b['accel_change_mean'])} | {num(b['frame_loss_mean'], '.1f')} |",
    ]
    lines += [f"| {name} | {v:.0f} | | | |" for name, v in r["published_mm_s"].items()]
    lines += ["", f"Stable in the check (no fall, σ and μ within the limits): "
              f"{'yes' if b['stable_in_check'] else 'no'}."]
    if "band" in r:
        lines += ["", *format_band(r["band"], num)]
    return "\n".join(lines) + "\n"


CENSORED = {"step_bound": "stable at the step bound: the top is higher",
            "no_stable_step": "no step tried was stable: the top is lower"}


def format_band(band: dict[str, Any], num: Any) -> list[str]:
    """Markdown lines of the ``band`` section: a row per robot, the band line."""
    s = band["search"]
    limits = ("the experiment's σ and μ limits (measured on the fit robot)"
              if band.get("limits", "fit") == "fit" else
              "σ and μ limits of the reference gait at the reference speed on each robot")
    lines = [
        "### Top speed over the calibrated servo bands", "",
        f"The best gait's step length searched (from {s['start_step_mm']:.1f} mm, "
        f"factor {s['step_factor']:g}, to {100 * s['resolution']:g} %, at most "
        f"{s['max_evals']} evaluations of {s['trials']} trials, the check's seeds) on "
        "each band's ends, the other constants at the fit; stable as in the check, "
        f"with {limits}. Bands: {band['calibration']}.", "",
        "| constant | edge | value | top stable speed [mm/s] | step [mm] | σ [m/s³] | μ [%] "
        "| limits σ / μ | search |", "|---|---|---|---|---|---|---|---|---|"]
    for v in band["variants"]:
        value = "fit" if v["value"] is None else f"{v['value']:g} {v['unit']}".strip()
        hi = v["bracket_mm"][1]
        lim = v.get("limits", {})
        note = CENSORED.get(v["censored"] or "", "")
        if not note:
            note = (f"unstable at {hi:.1f} mm" if hi is not None else "")
            if not v["resolved"]:
                note += " (not resolved)"
        if v["band_open"]:
            note += "; the calibration band ends at its line's end here"
        lim_cell = ("–" if not lim else
                    f"{lim['accel_change']:.0f} / {lim['frame_loss']:.1f}"
                    + (" (the fit's: the reference cannot reach its speed here)"
                       if "error" in lim else ""))
        lines.append(
            f"| {v['constant']} | {v['edge']} | {value} | {num(v['top_speed_mm_s_mean'])} ± "
            f"{num(v['top_speed_mm_s_std'])} | {num(v['step_length_mm'], '.1f')} | "
            f"{num(v['accel_change_mean'])} | {num(v['frame_loss_mean'], '.1f')} | "
            f"{lim_cell} | {v['evaluations']} evaluations, {note.strip('; ')} |")
    cens = ("; censored: " + ", ".join(band["censored"])) if band["censored"] else ""
    lines += ["", f"Top stable speed over the bands: {num(band['low_mm_s'])} – "
              f"{num(band['high_mm_s'])} mm/s (at the fit {num(band['fit_mm_s'])} mm/s; "
              f"paper {band['paper_mm_s']:.0f} mm/s){cens}."]
    return lines
