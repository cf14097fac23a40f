"""The terrain experiment's swing clearance on flat carpet: one gait's
(:func:`flat_clearance`) and the search that raises the lower-swinging gait's
front lift until the pair's forearm clearances match (:func:`match_clearance`)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from zmpgait.gait.params import GaitParams, Locus, ParameterError, field_bounds
from zmpgait.gait.planners import make_planner
from zmpgait.measure.metrics import MetricsConfig
from zmpgait.sim.trial import Simulator, TrialConfig, TrialFailure

MAX_LIFT_STEP = 8.0  # [mm] largest raise of the front lift per step of match_clearance


def _front_lift(gait: GaitParams, lift: float) -> GaitParams:
    return dataclasses.replace(gait, locus=dataclasses.replace(gait.locus, front_lift=lift))


def flat_clearance(sim: Simulator, gait: GaitParams, duration: float = 6.0
                   ) -> dict[str, Any]:
    """One deterministic trial of ``gait`` on ``sim``'s flat carpet: its swing
    clearance (:func:`zmpgait.measure.clearance.swing_clearance`, up to a fall) and the
    measured speed [mm/s].

    Raises:
        ParameterError: the gait cannot walk (unreachable targets) or falls.
    """
    from zmpgait.measure.clearance import swing_clearance
    from zmpgait.measure.metrics import measure

    tr = sim.run([make_planner(gait, sim.robot)], TrialConfig(duration=duration), [0])[0]
    if isinstance(tr, TrialFailure):
        raise ParameterError(f"gait {gait.name!r}: {tr.reason}")
    mcfg = MetricsConfig(cop_support=False)
    m = measure(tr, gait.timing.period, mcfg)
    if m.fell:
        raise ParameterError(f"gait {gait.name!r} falls on flat carpet at front lift "
                             f"{gait.locus.front_lift:.1f} mm")
    return {**swing_clearance(tr, sim.robot, skip=mcfg.skip), "measured_mm_s": m.speed_mm_s,
            "front_lift_mm": gait.locus.front_lift}


def match_clearance(sim: Simulator, gaits: dict[str, GaitParams], tolerance: float = 0.5,
                    max_search: int = 10, duration: float = 6.0,
                    measured: dict[str, dict[str, Any]] | None = None) -> dict[str, Any]:
    """Raise the front lift of the gait whose swinging forearm passes lower
    until its mean swing forearm clearance matches the other's.

    A secant search on ``locus.front_lift`` between the gait's own lift and
    the bound (:class:`~zmpgait.gait.params.Locus`), at most
    :data:`MAX_LIFT_STEP` a step, kept inside the bracket found so far (a
    lift that cannot be walked or falls caps it); each step
    one :func:`flat_clearance` trial; stops within ``tolerance`` [mm] or after
    ``max_search`` trials and keeps the closest.

    Args:
        gaits: exactly two gaits (at their matched commands).
        measured: their :func:`flat_clearance` already measured, by name.

    Returns:
        ``raised`` (the gait whose lift was raised), ``target_mm``,
        ``matched`` (within tolerance), ``front_lift_mm`` and
        ``forearm_mean_mm`` by gait, ``clearance`` (the raised gait's at the
        found lift), ``search`` (lift, clearance per trial), ``note`` and
        ``gaits`` (the pair, the raised one at the found lift).
    """
    if len(gaits) != 2:
        raise ParameterError(f"matched clearance compares two gaits, not {len(gaits)}")
    have = dict(measured or {})
    for name, g in gaits.items():
        if name not in have:
            have[name] = flat_clearance(sim, g, duration)
    low, high = sorted(gaits, key=lambda n: have[n]["forearm"]["mean_mm"])
    target = have[high]["forearm"]["mean_mm"]
    gait = gaits[low]
    bound = field_bounds(Locus)["front_lift"].high
    history: list[dict[str, Any]] = [{"front_lift_mm": gait.locus.front_lift,
                                       "forearm_mean_mm": have[low]["forearm"]["mean_mm"]}]
    results = {gait.locus.front_lift: have[low]}
    lo = (gait.locus.front_lift, have[low]["forearm"]["mean_mm"] - target)  # below target
    hi: tuple[float, float | None] | None = None  # above it, or (cap, None): cannot walk
    slope, tries, note, failed = 1.0, 0, "", ""  # slope [mm per mm]: a first guess
    while abs(lo[1] if hi is None or hi[1] is None else min(-lo[1], hi[1])) > tolerance \
            and tries < max_search:
        if hi is not None and hi[1] is not None:  # regula falsi, inside the bracket
            width = hi[0] - lo[0]
            new = lo[0] - lo[1] * width / (hi[1] - lo[1])
            new = float(np.clip(new, lo[0] + 0.1 * width, hi[0] - 0.1 * width))
        else:
            new = lo[0] + min(-lo[1] / slope, MAX_LIFT_STEP)
            if hi is not None:  # a lift that could not be walked caps the step
                new = min(new, 0.5 * (lo[0] + hi[0]))
            new = min(new, bound)
        if new - lo[0] < 0.05:
            note = (f"front lift at its bound {bound:g} mm" if hi is None else
                    f"no walkable front lift above {lo[0]:.1f} mm: {failed}")
            break
        tries += 1
        try:
            c = flat_clearance(sim, _front_lift(gait, new), duration)
        except ParameterError as exc:
            hi, failed = (new, None), str(exc)
            history.append({"front_lift_mm": new, "forearm_mean_mm": float("nan"),
                            "failed": str(exc)})
            continue
        results[new] = c
        f = c["forearm"]["mean_mm"] - target
        history.append({"front_lift_mm": new, "forearm_mean_mm": c["forearm"]["mean_mm"]})
        if f < 0:
            slope = max((f - lo[1]) / (new - lo[0]), 0.05)
            lo = (new, f)
        else:
            hi = (new, f)
    ok = [h for h in history if np.isfinite(h["forearm_mean_mm"])]
    best = min(ok, key=lambda h: abs(h["forearm_mean_mm"] - target))
    found = results[best["front_lift_mm"]]
    matched = abs(best["forearm_mean_mm"] - target) <= tolerance
    if not matched and not note:
        note = f"not within {tolerance:g} mm after {tries} trials"
    pair = dict(gaits)
    pair[low] = _front_lift(gait, best["front_lift_mm"])
    return {"raised": low, "target_mm": target, "matched": matched, "note": note,
            "front_lift_mm": {n: pair[n].locus.front_lift for n in gaits},
            "forearm_mean_mm": {low: best["forearm_mean_mm"], high: target},
            "clearance": found, "search": history, "gaits": pair}
