"""Top speed: the fastest gait that stays stable (docs/method.md section 4.4: 455 mm/s).

Stable, by default, as the paper judged it (criterion ``paper``,
:mod:`zmpgait.evolution.check`): over ``check_trials`` (≥ 5) seeded, perturbed
trials the gait never falls, its mean direction deviation δ is at most
``max_direction_deviation_deg`` (10°) and it stays in the ±``lane_half_width_m``
(0.25 m) lane up to the stick field's end, x = ``lane_length_m`` (2.1 m), in at
least ``min_in_lane_fraction`` (80 %) of the trials. Two variants
(:data:`~zmpgait.experiments.topspeed_criterion.CRITERIA`): ``paper+fastforward``
adds that the mean σ and μ are no worse than the rUNSWift FastForward walk's
(:data:`~zmpgait.experiments.topspeed_criterion.FASTFORWARD`) in the same
simulator; ``sigma-mu-310``, the criterion this experiment used before, is a
sensitivity variant only: no fall and mean σ and μ no worse than a 310 mm/s
kinematic trot's (which fails every walk the real robot played with).

1. Limits (the variants only): ``paper+fastforward`` walks the FastForward
   preset's check; ``sigma-mu-310`` brings the kinematic gait to 310 mm/s on
   flat carpet and walks ``check_trials`` seeded, perturbed trials, its mean σ
   and μ the limits, each raised to the seed gait's own at that speed where the
   seed is already above it (``limits.from`` says which one set each).
2. Presets (``presets``): every preset of :mod:`zmpgait.gait.presets` walks
   the check and is listed as passing or failing the criterion, with why.
3. Evolution for speed (objective ``speed``) from the seed gait brought to the
   reference speed, its ZMP genes perturbed rather than redrawn (a stable
   start): an individual walks ``repeats`` seeded, perturbed trials and scores
   their mean speed, valid only if none falls and its mean δ is at most
   ``max_direction_deviation_deg`` (``sigma-mu-310``: no δ limit), and, for the
   variants, its mean σ and μ within the limits.
4. Check: the best gait walks the check (fresh seeds); its speed (mean,
   spread), falls, δ, lane, σ and μ are reported beside the paper's 455 mm/s
   and the best published real ERS-7 walks, and whether it passes.
5. Band (``band``): the servo constants are identified only within bands
   (:data:`zmpgait.sim.calibration.CALIBRATED`, docs/calibration.md). On each
   band's low and high end (one constant there, the others at the fit), and at
   the fit itself, the best gait's step length is searched for the fastest
   *stable* version of it
   (:func:`~zmpgait.experiments.topspeed_band.top_stable_step`: stable by the
   criterion, on the check's seeds); the spread of those top speeds is the top speed's band.

Data: ``topspeed.json`` and ``topspeed.md`` (and ``topspeed_band.png``); the
evolution's run folder is ``evolve/`` (with its learning curve).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from zmpgait.errors import ParameterError
from zmpgait.evolution import check as gait_check
from zmpgait.evolution.config import EvolveConfig
from zmpgait.evolution.objective import ObjectiveConfig
from zmpgait.evolution.run import Evolution
from zmpgait.experiments.psd import match_speed
from zmpgait.experiments.topspeed_band import (
    band_variants,
    bands_of,
    fastforward_limits,
    measure_band,
    preset_checks,
    robot_limits,
)
from zmpgait.experiments.topspeed_criterion import (
    PUBLISHED,
    REFERENCE_SEED0,
    TopSpeedConfig,
    criterion_words,
    judged,
)
from zmpgait.experiments.topspeed_format import format_topspeed
from zmpgait.gait.io import dump_gait, gait_from_dict, load_gait
from zmpgait.gait.params import GaitParams
from zmpgait.io.jsonio import write_json
from zmpgait.io.safefs import write_text
from zmpgait.sim.trial import Simulator, TrialConfig

__all__ = ["TopSpeedConfig", "run_topspeed", "run_topspeed_band", "run_topspeed_presets"]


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


def _write(result: dict[str, Any], out: Path) -> None:
    write_json(out / "topspeed.json", result)
    write_text(out / "topspeed.md", format_topspeed(result))
    if "band" in result:
        from zmpgait.experiments.figures import plot_topspeed_band

        plot_topspeed_band(result["band"], out / "topspeed_band.png")


def _criterion_section(cfg: TopSpeedConfig, limits: dict[str, Any] | None) -> dict[str, Any]:
    return {"name": cfg.criterion, "words": criterion_words(cfg),
            "check": dataclasses.asdict(cfg.check_config()), "limits": limits}


def _limits_of(result: dict[str, Any], cfg: TopSpeedConfig, sim: Simulator,
               reference: GaitParams | None) -> dict[str, Any] | None:
    """The criterion's limits: a stored run's where it has them for this
    criterion, else measured on ``sim`` (without the seed's adjustment)."""
    if not cfg.uses_limits:
        return None
    stored = result.get("criterion", {})
    old_variant = "criterion" not in result and "limits" in result  # a former run's
    if ((stored.get("name") == cfg.criterion and stored.get("limits"))
            or (old_variant and cfg.criterion == "sigma-mu-310")):
        return result["limits"]
    lim = robot_limits(sim, reference, cfg)
    assert lim is not None
    if "error" in lim:
        raise ParameterError(f"topspeed.criterion = {cfg.criterion!r}: {lim['error']}")
    return lim


def _load_result(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ParameterError(f"{path}: no finished top-speed result ({exc})") from None


def run_topspeed_band(out: str | Path, cfg: TopSpeedConfig | None = None,
                      calibration: str | Path | None = None,
                      progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The band alone, on a finished top-speed folder: its ``topspeed.json``'s best
    gait and trial settings, the criterion and search settings of ``cfg``; adds
    the ``band`` section to it and rewrites ``topspeed.md`` and the figure.
    Where ``cfg``'s criterion is not the stored run's, the best gait's check
    (and the presets, if listed) are judged again by it.

    Raises:
        ParameterError: the folder holds no finished top-speed result.
    """
    out = Path(out)
    search = cfg or TopSpeedConfig()
    bands, source, draws = bands_of(calibration)  # a bad calibration file stops here
    band_variants(bands, search.band_constants, draws)
    path = out / "topspeed.json"
    result = _load_result(path)
    for key in ("config", "best"):
        if key not in result:
            raise ParameterError(f"{path}: no {key!r} section; a finished run of `zmpgait "
                             "experiment topspeed` has one")
    stored = TopSpeedConfig.from_dict(result["config"])
    cfg = dataclasses.replace(stored, criterion=search.criterion,
                              **{f.name: getattr(search, f.name)
                                 for f in dataclasses.fields(TopSpeedConfig)
                                 if f.name.startswith("band")})
    best = gait_from_dict(result["best"]["gait"])
    reference = gait_from_dict(result["reference"]["gait"]) if "reference" in result else None
    with Simulator() as sim:
        limits = _limits_of(result, cfg, sim, reference)
        if result.get("criterion", {}).get("name") != cfg.criterion:
            check = judged(sim, best, cfg, limits)
            result["best"] = {"gait": best.to_dict(), **check,
                              "stable_in_check": check["stable"]}
            if "presets" in result:
                result["presets"] = preset_checks(sim, cfg, limits, progress=progress)
    result["config"] = dataclasses.asdict(cfg)
    result["criterion"] = _criterion_section(cfg, limits)
    if limits is not None:
        result["limits"] = limits
    result["band"] = measure_band(best, limits, cfg, bands, source, progress, reference, draws)
    _write(result, out)
    return result


def run_topspeed_presets(out: str | Path, cfg: TopSpeedConfig | None = None,
                         reference: GaitParams | None = None,
                         progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The presets alone: every preset judged by ``cfg``'s criterion
    (:func:`~zmpgait.experiments.topspeed_band.preset_checks`), written as the
    ``presets`` section of OUT's ``topspeed.json`` (added to a finished run's, or
    a file of its own) and ``topspeed.md``. ``reference`` is the kinematic gait
    of ``sigma-mu-310``'s limits (where OUT holds no run with them)."""
    out = Path(out)
    cfg = cfg or TopSpeedConfig()
    path = out / "topspeed.json"
    result = _load_result(path) if path.exists() else {"config": dataclasses.asdict(cfg)}
    if reference is None and "reference" in result:
        reference = gait_from_dict(result["reference"]["gait"])
    with Simulator() as sim:
        limits = _limits_of(result, cfg, sim, reference)
        result["presets"] = preset_checks(sim, cfg, limits, progress=progress)
    out.mkdir(parents=True, exist_ok=True)
    if "best" not in result:
        result["criterion"] = _criterion_section(cfg, limits)
    _write(result, out)
    return result


def run_topspeed(seed_gait: GaitParams, reference: GaitParams, cfg: TopSpeedConfig,
                 out: str | Path, calibration: str | Path | None = None,
                 progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Limits (for a criterion with them), the presets' checks (``cfg.presets``),
    the constrained evolution, the final check and (``cfg.band``) the band over
    the calibrated constants (from ``calibration``, a ``calibration.json``, or
    the recorded :data:`~zmpgait.sim.calibration.CALIBRATED`); writes the results.
    ``reference`` is the kinematic gait of ``sigma-mu-310``'s limits."""
    from zmpgait.io.progress import bar

    out = Path(out)
    if cfg.band:  # a bad calibration file stops here, before any simulation
        bands, bands_source, draws = bands_of(calibration)
        band_variants(bands, cfg.band_constants, draws)
    out.mkdir(parents=True, exist_ok=True)
    ref_section: dict[str, Any] | None = None
    limits: dict[str, Any] | None = None
    with Simulator() as sim:
        # Start from the seed gait slowed to the reference speed: a stable start.
        start_gait, start_speed, _ = match_speed(sim, seed_gait, cfg.reference_speed)
        if cfg.criterion == "sigma-mu-310":
            ref_gait, ref_speed, search = match_speed(sim, reference, cfg.reference_speed)
            ref = gait_check.check_gait(sim, ref_gait, cfg.check_config(REFERENCE_SEED0))
            ref_section = {"gait": ref_gait.to_dict(), "measured_speed_mm_s": ref_speed,
                           "search": search, **ref}
            if ref["falls"]:
                raise ParameterError(f"the reference gait falls in {ref['falls']} of "
                                     f"{ref['trials']} trials at the reference speed")
        elif cfg.criterion == "paper+fastforward":
            limits = fastforward_limits(sim, cfg)
            if "error" in limits:
                raise ParameterError(f"topspeed.criterion = 'paper+fastforward': "
                                     f"{limits['error']}")
    seed_file = out / "seed_gait.toml"
    write_text(seed_file, dump_gait(start_gait))
    objective = ObjectiveConfig(
        kind="speed", repeats=cfg.repeats,
        max_direction_deviation_deg=(float("inf") if cfg.criterion == "sigma-mu-310"
                                     else cfg.max_direction_deviation_deg),
        **({} if limits is None else {"max_accel_change": limits["accel_change"],
                                      "max_frame_loss": limits["frame_loss"]}))
    evolve = dataclasses.replace(
        EvolveConfig(),
        trial=TrialConfig(duration=cfg.duration, start_yaw_deg=cfg.start_yaw_deg,
                          start_joint_deg=cfg.start_joint_deg),
        objective=objective,
    ).with_overrides(genome=seed_gait.planner, seed_gait=str(seed_file.resolve()),
                     seed=cfg.seed, population=cfg.population, generations=cfg.generations,
                     random_zmp_init=False, init_rounds=30, evaluator=cfg.evaluator,
                     address=cfg.address or None)
    if ref_section is not None:
        # The seed's own σ and μ on the trials the evolution gives its first
        # individual: where they are above the reference's, they are the limits.
        start = _first_evaluation(load_gait(seed_file), evolve, cfg)
        limits, source = {}, {}
        for key in ("accel_change", "frame_loss"):
            own = start.get(key)
            worse = own is not None and own > ref_section[f"{key}_mean"]
            limits[key] = own if worse else ref_section[f"{key}_mean"]
            source[key] = "seed" if worse else "reference"
        limits.update({"from": source, "seed_at_reference_speed": start,
                       "units": ref_section["units"]})
        evolve = dataclasses.replace(evolve, objective=dataclasses.replace(
            evolve.objective, max_accel_change=limits["accel_change"],
            max_frame_loss=limits["frame_loss"]))
    presets = None
    if cfg.presets:
        with Simulator() as sim:
            presets = preset_checks(sim, cfg, limits, progress=progress)
    run_dir = out / "evolve"
    evo = Evolution.continued(evolve, run_dir)
    with bar(cfg.generations, "top speed: evolving", unit="gen") as pbar:
        def shown(p) -> None:
            pbar.n = p.generation
            pbar.set_postfix_str(f"best {p.best:.1f} mm/s", refresh=True)

        summary = evo.run(progress=shown)
    best = load_gait(run_dir / "best_gait.toml")
    with Simulator() as sim:
        check = judged(sim, best, cfg, limits)
    result: dict[str, Any] = {
        "config": dataclasses.asdict(cfg),
        "criterion": _criterion_section(cfg, limits),
        **({} if ref_section is None else {"reference": ref_section}),
        **({} if limits is None else {"limits": limits}),
        "evolution": {**{k: summary[k] for k in ("best_fitness", "seed_fitness", "trials",
                                                  "generations", "wall_s")},
                      "start_speed_mm_s": start_speed,
                      "objective": dataclasses.asdict(evolve.objective)},
        "best": {"gait": best.to_dict(), **check, "stable_in_check": check["stable"]},
        **({} if presets is None else {"presets": presets}),
        "published_mm_s": PUBLISHED,
    }
    if cfg.band:
        result["band"] = measure_band(best, limits, cfg, bands, bands_source, progress,
                                      gait_from_dict(ref_section["gait"])
                                      if ref_section is not None else None, draws)
    _write(result, out)
    return result
