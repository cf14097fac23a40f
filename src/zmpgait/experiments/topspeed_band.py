"""The top-speed experiment's searches on robots: the fastest stable step of a
gait (:func:`top_stable_step`), the criterion's σ and μ limits on a robot
(:func:`robot_limits`), the presets judged (:func:`preset_checks`) and the
top speed's band over the calibrated constants (:func:`measure_band`)."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from zmpgait.errors import ParameterError
from zmpgait.evolution import check as gait_check
from zmpgait.experiments.psd import match_speed
from zmpgait.experiments.topspeed_criterion import (
    CHECK_SEED0,
    FASTFORWARD,
    PUBLISHED,
    REFERENCE_SEED0,
    TopSpeedConfig,
    criterion_words,
    judged,
)
from zmpgait.gait.params import GaitParams, Locus, field_bounds
from zmpgait.sim.calibration import (
    CALIBRATED,
    Band,
    current_value,
    load_bands,
    load_draws,
    recorded_draws,
    variant_of,
)
from zmpgait.sim.trial import Simulator


def _with_step(gait: GaitParams, step: float) -> GaitParams:
    return dataclasses.replace(gait, locus=dataclasses.replace(gait.locus, step_length=step))


_STEP_KEYS = ("speed_mm_s_mean", "speed_mm_s_std", "falls", "direction_deviation_deg_mean",
              "in_lane_fraction", "accel_change_mean", "frame_loss_mean")


def top_stable_step(sim: Simulator, gait: GaitParams, cfg: TopSpeedConfig,
                    limits: dict[str, float] | None = None, seed0: int = CHECK_SEED0
                    ) -> dict[str, Any]:
    """The fastest stable version of ``gait`` on ``sim``'s robot, by its step length.

    From the gait's own step length, the step is multiplied (stable) or
    divided (unstable) by ``cfg.band_step_factor`` until stability changes,
    then the bracket [largest stable, smallest unstable] is bisected until its
    ends are within ``cfg.band_resolution`` of each other, in at most
    ``cfg.band_max_evals`` evaluations. Each evaluation walks the check's
    ``cfg.check_trials`` seeded, perturbed trials (seeds ``seed0`` ...) and is
    judged by ``cfg.criterion``
    (:func:`~zmpgait.experiments.topspeed_criterion.judged`, ``limits`` for the
    variants);
    a step whose plan is infeasible is unstable. Steps stay in the bounds of
    ``locus.step_length``. The largest stable step found is the result (no
    stable step above it was seen: the search is monotone); stability between
    evaluated steps is assumed to change once (under the paper's criterion a
    step too slow to reach the lane's end within the trial is unstable too: the
    search then finds no stable step below). A step unstable only because its
    trials ran out of time before the lane's end (``too_slow``) is a lower end of
    the search, not an unstable step: the search goes up from it.

    Returns:
        ``top_speed_mm_s_mean`` / ``_std`` (over the trials; None if no step
        was stable), ``step_length_mm``, ``falls``, ``direction_deviation_deg_mean``,
        ``in_lane_fraction``, ``accel_change_mean``, ``frame_loss_mean`` (of
        that step), ``bracket_mm`` [stable, unstable or None], ``censored``
        (None; ``"step_bound"``: stable at the step bound, the top may be
        higher; ``"no_stable_step"``: none of the steps tried was stable, the
        top is below the slowest tried, or no step tried was both fast enough
        to reach the lane's end and stable), ``resolved`` (the bracket reached the
        resolution), ``evaluations`` and ``history`` (every evaluation's step
        [mm], stability, reason and figures).
    """
    b = field_bounds(Locus)["step_length"]
    history: list[dict[str, Any]] = []

    def evaluate(step: float) -> dict[str, Any]:
        step = float(np.clip(step, b.low, b.high))
        c = judged(sim, _with_step(gait, step), cfg, limits, seed0)
        e = {"step_length_mm": step, "stable": c["stable"],
             "too_slow": bool(c.get("too_slow")), "reason": c["reason"],
             **{k: c[k] for k in _STEP_KEYS}}
        history.append(e)
        return e

    factor = cfg.band_step_factor
    first = evaluate(gait.locus.step_length)
    # slow: the largest step too slow to reach the lane's end in time (a lower
    # end of the search, not an unstable step)
    good: dict[str, Any] | None = None
    bad: dict[str, Any] | None = None
    slow: dict[str, Any] | None = None

    def sort(e: dict[str, Any]) -> None:
        nonlocal good, bad, slow
        if e["stable"]:
            good = e
        elif e["too_slow"] and (good is None or e["step_length_mm"] < good["step_length_mm"]):
            slow = e
        else:
            bad = e

    sort(first)
    while len(history) < cfg.band_max_evals:
        if good is not None and bad is None:  # bracketing upwards
            if good["step_length_mm"] >= b.high:
                break
            e = evaluate(min(good["step_length_mm"] * factor, b.high))
        elif good is None and bad is None:  # only too slow so far: upwards
            assert slow is not None
            if slow["step_length_mm"] >= b.high:
                break
            e = evaluate(min(slow["step_length_mm"] * factor, b.high))
        elif good is None and slow is None:  # bracketing downwards
            assert bad is not None
            step = bad["step_length_mm"] / factor
            if step <= b.low or step < 1.0:
                break
            e = evaluate(step)
        else:  # bisecting [good or too slow, bad]
            assert bad is not None
            lo = (good or slow)["step_length_mm"]
            hi = bad["step_length_mm"]
            if hi <= lo * (1.0 + cfg.band_resolution):
                break
            e = evaluate(0.5 * (lo + hi))
        sort(e)
    resolved = (good is not None and bad is not None
                and bad["step_length_mm"] <= good["step_length_mm"] * (1.0 + cfg.band_resolution))
    censored = ("no_stable_step" if good is None
                else "step_bound" if good["step_length_mm"] >= b.high else None)
    pick = {k: None if good is None else good[k] for k in _STEP_KEYS if k != "speed_mm_s_mean"
            and k != "speed_mm_s_std"}
    return {
        "top_speed_mm_s_mean": None if good is None else good["speed_mm_s_mean"],
        "top_speed_mm_s_std": None if good is None else good["speed_mm_s_std"],
        "step_length_mm": None if good is None else good["step_length_mm"],
        **pick,
        "bracket_mm": [None if good is None else good["step_length_mm"],
                       None if bad is None else bad["step_length_mm"]],
        "censored": censored, "resolved": resolved, "evaluations": len(history),
        "history": history,
    }


def band_variants(bands: Sequence[Band], names: Sequence[str],
                  draws: Sequence[dict[str, float]] | None = None, n: int | None = None
                  ) -> list[tuple[str, dict[str, float] | None]]:
    """(robot, constants) of every robot the band search walks: the fit
    (``"fit"``, None) first, then ``n`` joint draws of the calibration's
    posterior (``"draw K"``, the constants of ``names`` in draw K), evenly
    strided through ``draws`` (default :func:`~zmpgait.sim.calibration.recorded_draws`).

    Raises:
        ParameterError: a constant of ``names`` has no band, or its band's fit is
            not the robot's default (the gait was evolved on the defaults).
    """
    by_name = {b.name: b for b in bands}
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
    draws = list(recorded_draws() if draws is None else draws)
    n = len(draws) if n is None else min(n, len(draws))
    picks = np.unique(np.round(np.linspace(0, len(draws) - 1, n)).astype(int))
    out: list[tuple[str, dict[str, float] | None]] = [("fit", None)]
    for k in picks:
        out.append((f"draw {k}", {name: float(draws[k].get(name, by_name[name].value))
                                  for name in names}))
    return out


def fastforward_limits(sim: Simulator, cfg: TopSpeedConfig) -> dict[str, Any]:
    """The FastForward walk's mean σ and μ over the check's trials on ``sim``'s
    robot (``error`` instead where it falls or cannot be measured)."""
    from zmpgait.gait.presets import preset

    c = gait_check.check_gait(sim, preset(FASTFORWARD), cfg.check_config())
    if c["falls"] or c["accel_change_mean"] is None:
        return {"error": f"the FastForward walk ({FASTFORWARD}) falls in {c['falls']} of "
                         f"{c['trials']} trials"}
    return {"accel_change": c["accel_change_mean"], "frame_loss": c["frame_loss_mean"],
            "units": c["units"], "from": f"{FASTFORWARD} (FastForward) on this robot",
            "speed_mm_s": c["speed_mm_s_mean"]}


def robot_limits(sim: Simulator, reference: GaitParams | None, cfg: TopSpeedConfig
                 ) -> dict[str, Any] | None:
    """The criterion's σ and μ limits on ``sim``'s robot: None for ``paper``;
    the FastForward walk's mean σ and μ over the check's trials for
    ``paper+fastforward``; for ``sigma-mu-310`` the reference gait's, brought to
    ``cfg.reference_speed`` (:func:`~zmpgait.experiments.psd.match_speed`),
    then its mean σ and μ over the reference's seeded trials, as step 1 of the
    experiment. ``error`` instead where the gait cannot reach the speed or falls."""
    if cfg.criterion == "paper":
        return None
    if cfg.criterion == "paper+fastforward":
        return fastforward_limits(sim, cfg)
    if reference is None:
        raise ParameterError("topspeed.criterion = 'sigma-mu-310' needs the reference gait")
    try:
        ref_gait, speed, _ = match_speed(sim, reference, cfg.reference_speed)
    except ValueError as exc:
        return {"error": f"the reference cannot reach {cfg.reference_speed:g} mm/s: {exc}"}
    ref = gait_check.check_gait(sim, ref_gait, cfg.check_config(REFERENCE_SEED0))
    if ref["falls"]:
        return {"error": f"the reference falls in {ref['falls']} of {ref['trials']} trials",
                "reference_speed_mm_s": speed}
    return {"accel_change": ref["accel_change_mean"], "frame_loss": ref["frame_loss_mean"],
            "units": ref["units"], "from": "reference on this robot",
            "reference_speed_mm_s": speed}


PRESET_KEYS = ("trials", "falls", "speed_mm_s_mean", "speed_mm_s_std",
               "direction_deviation_deg_mean", "direction_deviation_deg_max",
               "in_lane_fraction", "accel_change_mean", "frame_loss_mean", "stable", "reason")


def preset_checks(sim: Simulator, cfg: TopSpeedConfig, limits: dict[str, float] | None = None,
                  names: Sequence[str] | None = None,
                  progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Every preset (:data:`zmpgait.gait.presets.PRESETS`, or ``names``) walked
    on the check's trials and judged by ``cfg.criterion``
    (:func:`~zmpgait.experiments.topspeed_criterion.judged`): the
    ``presets`` section of ``topspeed.json``, a row per preset (``preset``,
    ``planner``, ``published_mm_s`` of a real-robot walk, the check's figures,
    ``stable`` and ``reason``, per-trial ``rows``) and ``fastest_stable`` (the
    fastest passing preset's name and speed, or None)."""
    from zmpgait.gait.presets import PRESETS, preset
    from zmpgait.gait.presets import PUBLISHED as WALKS

    published = {w.name: w.speed_mm_s for w in WALKS}
    rows, units = [], {}
    for name in names if names is not None else list(PRESETS):
        gait = preset(name)
        c = judged(sim, gait, cfg, limits)
        units = units or c["units"]
        rows.append({"preset": name, "planner": gait.planner,
                     "published_mm_s": published.get(name),
                     **{k: c[k] for k in PRESET_KEYS}, "rows": c["rows"]})
        if progress is not None:
            progress(f"presets: {name} {'passes' if c['stable'] else 'fails'}"
                     + ("" if c["stable"] else f" ({c['reason']})"))
    passing = [r for r in rows if r["stable"] and r["speed_mm_s_mean"] is not None]
    fastest = max(passing, key=lambda r: r["speed_mm_s_mean"]) if passing else None
    return {"criterion": cfg.criterion, "words": criterion_words(cfg),
            "check": dataclasses.asdict(cfg.check_config()),
            "limits": None if limits is None else {k: limits[k]
                                                   for k in gait_check.LIMIT_KEYS},
            "units": units, "rows": rows,
            "fastest_stable": None if fastest is None else {
                "preset": fastest["preset"], "speed_mm_s": fastest["speed_mm_s_mean"]}}


def measure_band(gait: GaitParams, limits: dict[str, float] | None, cfg: TopSpeedConfig,
                 bands: Sequence[Band] = CALIBRATED, source: str = "recorded",
                 progress: Callable[[str], None] | None = None,
                 reference: GaitParams | None = None,
                 draws: Sequence[dict[str, float]] | None = None) -> dict[str, Any]:
    """Top stable speed of ``gait`` at the fit and on ``cfg.band_draws`` joint
    draws of the calibration's posterior of ``cfg.band_constants``
    (:func:`top_stable_step` on each robot), and its band [min, max] over them;
    the ``band`` section of ``topspeed.json``.

    Args:
        gait: the evolved best gait.
        limits: the experiment's σ and μ limits (None for ``paper``).
        cfg: the criterion, the trial settings (``check_trials``, ``duration``,
            start perturbation) and the search's.
        bands: the constants' fits and intervals.
        draws: the joint draws (default: the recorded ones).
        source: where ``bands`` come from (said in the output).
        progress: called with a line per robot, or None.
        reference: the reference gait (needed for ``sigma-mu-310`` with
            ``cfg.band_limits == "reference"``).
    """
    if (cfg.criterion == "sigma-mu-310" and cfg.band_limits == "reference"
            and reference is None):
        raise ParameterError("topspeed.band_limits = 'reference' needs the reference gait")
    if cfg.uses_limits and limits is None:
        raise ParameterError(f"topspeed.criterion = {cfg.criterion!r} needs σ and μ limits")
    t0 = time.perf_counter()
    variants = []
    units = {b.name: b.unit for b in bands}
    for label, values in band_variants(bands, cfg.band_constants, draws, cfg.band_draws):
        robot, world = (None, None) if values is None else variant_of(values)
        with Simulator(robot=robot, world=world) as sim:
            lim: dict[str, Any] | None = None
            if limits is not None:
                own = {"accel_change": limits["accel_change"],
                       "frame_loss": limits["frame_loss"], "from": "fit"}
                # the fit robot keeps the experiment's own limits (its check's); a
                # draw whose limit gait cannot walk falls back to them, and says so
                lim = own if cfg.band_limits == "fit" or values is None else robot_limits(
                    sim, reference, cfg)
                assert lim is not None
                if "error" in lim:
                    lim = dict(own, **{"from": "fit: the limits' gait cannot walk on this "
                                               "robot", "error": lim["error"]})
            r = top_stable_step(sim, gait, cfg, lim)
        variants.append({"robot": label, "constants": values or {},
                         "units": {k: units.get(k, "") for k in (values or {})},
                         "limits": lim, **r})
        if progress is not None:
            v = r["top_speed_mm_s_mean"]
            progress(f"band: {label} -> " + ("no stable step" if v is None else f"{v:.0f} mm/s")
                     + f" ({r['evaluations']} evaluations)")
    found = [v["top_speed_mm_s_mean"] for v in variants if v["top_speed_mm_s_mean"] is not None]
    censored = [f"{v['robot']}: {v['censored']}" for v in variants if v["censored"]]
    return {
        "calibration": source,
        "criterion": cfg.criterion,
        "limits": cfg.band_limits if cfg.uses_limits else None,
        "constants": {b.name: dataclasses.asdict(b) for b in bands
                      if b.name in cfg.band_constants},
        "draws": cfg.band_draws,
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


CENSORED = {"no_stable_step": "no step length passed the criterion",
            "step_bound": "stable up to the step-length bound, so its top speed is a lower bound"}
"""What each ``censored`` code of a band's robot means."""


def censored_text(band: dict[str, Any]) -> str:
    """The band's censored robots in words (empty when none), e.g. ``"the fit: no step
    length passed the criterion"``."""
    parts = []
    for entry in band.get("censored") or []:
        robot, _, code = str(entry).partition(": ")
        name = "the fit" if robot == "fit" else f"robot {robot}"
        parts.append(f"{name}: {CENSORED.get(code, code.replace('_', ' '))}")
    return "; ".join(parts)


def range_text(band: dict[str, Any]) -> str:
    """The band's range of top stable speeds in words, e.g. ``"292 to 375 mm/s"``, or
    ``"277 mm/s (one robot of 3 stable)"`` when only one value was found."""
    lo, hi = band.get("low_mm_s"), band.get("high_mm_s")
    variants = band.get("variants") or []
    found = sum(v.get("top_speed_mm_s_mean") is not None for v in variants)
    if lo is None or hi is None:
        return f"no stable speed on any of {len(variants)} robots"
    if round(lo) == round(hi):
        note = (f" (one robot of {len(variants)} stable)" if found == 1 else
                f" ({found} of {len(variants)} robots stable, all at this speed)")
        return f"{lo:.0f} mm/s" + note
    return f"{lo:.0f} to {hi:.0f} mm/s"


def bands_of(calibration: str | Path | None
             ) -> tuple[tuple[Band, ...], str, tuple[dict[str, float], ...]]:
    """(bands, source, joint draws): the recorded ones, or those of a ``calibration.json``."""
    if calibration is None:
        return (CALIBRATED, "recorded: zmpgait.sim.calibration.CALIBRATED (docs/calibration.md)",
                recorded_draws())
    return load_bands(calibration), str(calibration), load_draws(calibration)
