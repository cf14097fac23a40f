"""The stability check of a gait, as the paper judged it (docs/method.md section 4.4).

A gait is *stable* when, over ``trials`` (≥ 5) seeded, perturbed trials on flat
carpet (each starts with a random heading of std ``start_yaw_deg`` and random
joint offsets of std ``start_joint_deg``, seeds ``seed0`` ...):

1. every trial walked (its plan was feasible) and none fell or diverged;
2. the *mean* direction deviation δ over the trials is at most
   ``max_direction_deviation_deg`` (the mean, not every trial's: δ of one
   trial is noisy, and one trial that wanders off is caught by rule 3);
3. in at least ``min_in_lane_fraction`` of the trials the body stayed in the
   ±``lane_half_width_m`` lane (|y| about the start line,
   :func:`zmpgait.sim.terrain.crossing`'s ``absolute`` rule) until it reached
   x = ``lane_length_m`` (the stick field's end, 0.6 + 1.5 m); a trial that does
   not get that far within its ``duration`` is not in the lane.

Optionally (``limits``), the mean σ (``accel_change``) and μ (``frame_loss``)
must also be within given limits, e.g. those of the rUNSWift FastForward walk
in the same simulator. The scale of σ and μ is the metrics' own: the check
reads their units from the metrics and never assumes one.

:func:`check_gait` is the check; :func:`check_rows` walks and measures the
trials, :func:`judge` applies the rules to them.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from zmpgait.errors import ParameterError
from zmpgait.gait.params import GaitParams
from zmpgait.gait.planners import make_planner
from zmpgait.gait.steer import Beacon, steered_trial
from zmpgait.measure.metrics import MetricsConfig, measure
from zmpgait.sim.terrain import StickField, crossing
from zmpgait.sim.trial import Simulator, TrialConfig, TrialFailure

MIN_TRIALS = 5
"""Fewest trials of a check."""

LIMIT_KEYS = ("accel_change", "frame_loss")
"""The metrics that ``limits`` may bound (their means)."""


@dataclass(frozen=True)
class CheckConfig:
    """The stability check's trials and rules (module doc).

    Attributes:
        trials: seeded, perturbed trials (≥ 5).
        seed0: seed of the first trial; trial k has ``seed0 + k``.
        start_yaw_deg: std of the random start heading [deg].
        start_joint_deg: std of the random start joint offsets [deg].
        duration: walking time per trial [s].
        max_direction_deviation_deg: largest mean δ over the trials [deg].
        lane_half_width_m: half width of the lane about the start line [m].
        lane_length_m: x the body must reach in the lane [m] (the stick
            field's end: start 600 mm + extent 1500 mm).
        min_in_lane_fraction: least share of trials in the lane [-].
    """

    trials: int = 10
    seed0: int = 2000
    start_yaw_deg: float = 1.0
    start_joint_deg: float = 0.5
    duration: float = 10.0
    max_direction_deviation_deg: float = 10.0
    lane_half_width_m: float = 0.25
    lane_length_m: float = 2.1
    min_in_lane_fraction: float = 0.8

    def __post_init__(self) -> None:
        t = self.trials
        if isinstance(t, bool) or not isinstance(t, int) or not MIN_TRIALS <= t <= 1000:
            raise ParameterError(f"check.trials = {t!r}; allowed: an integer in "
                                 f"[{MIN_TRIALS}, 1000] (the paper's criterion needs at "
                                 f"least {MIN_TRIALS} perturbed trials)")
        s = self.seed0
        if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s <= 2**32 - 1 - t:
            raise ParameterError(f"check.seed0 = {s!r}; allowed: an integer in "
                                 f"[0, {2**32 - 1 - t}]")
        for name, lo, hi, lo_open in (
                ("start_yaw_deg", 0.0, 180.0, False), ("start_joint_deg", 0.0, 10.0, False),
                ("duration", 0.1, 600.0, False),
                ("max_direction_deviation_deg", 0.0, 180.0, True),
                ("lane_half_width_m", 0.0, 10.0, True), ("lane_length_m", 0.0, 40.0, True),
                ("min_in_lane_fraction", 0.0, 1.0, False)):
            v = getattr(self, name)
            ok = (not isinstance(v, bool) and isinstance(v, int | float)
                  and (lo < v if lo_open else lo <= v) and v <= hi)
            if not ok:
                raise ParameterError(f"check.{name} = {v!r}; allowed: a number in "
                                     f"{'(' if lo_open else '['}{lo:g}, {hi:g}]")

    @property
    def trial(self) -> TrialConfig:
        """The trials' settings (the seed is set per trial)."""
        return TrialConfig(duration=self.duration, start_yaw_deg=self.start_yaw_deg,
                           start_joint_deg=self.start_joint_deg)

    @property
    def seeds(self) -> list[int]:
        return [self.seed0 + k for k in range(self.trials)]

    @property
    def field(self) -> StickField:
        """The stretch the lane is judged over: a stick field's extent on flat
        ground, ending at ``lane_length_m`` (begins at the default field's start,
        600 mm, or half way for a shorter lane; only its end decides ``full``)."""
        end = 1e3 * self.lane_length_m
        start = min(StickField().start, 0.5 * end)
        # no sticks are laid: sparse spacing keeps the stick count check trivial
        return StickField(start=start, extent=end - start, spacing=2000.0, spacing_jitter=0.0)

    def words(self) -> str:
        """The rules in words."""
        return (f"over {self.trials} perturbed trials (start heading std "
                f"{self.start_yaw_deg:g}°, joints {self.start_joint_deg:g}°, "
                f"{self.duration:g} s each): no fall and every trial walked; mean δ ≤ "
                f"{self.max_direction_deviation_deg:g}°; in the ±{self.lane_half_width_m:g} m "
                f"lane up to x = {self.lane_length_m:g} m in ≥ "
                f"{100 * self.min_in_lane_fraction:g} % of the trials")


def _finite(v: float) -> bool:
    return isinstance(v, int | float) and math.isfinite(v)


def _row(seed: int, tr: Any, gait: GaitParams, sim: Simulator, cfg: CheckConfig
         ) -> tuple[dict[str, Any], dict[str, str]]:
    """One trial's row and the units of σ and μ (empty if it did not run)."""
    if isinstance(tr, TrialFailure):
        return ({"seed": seed, "fell": False, "valid": False, "reason": tr.reason,
                 "speed_mm_s": None, "direction_deviation_deg": None, "accel_change": None,
                 "frame_loss": None, "in_lane": False, "lane_progress": 0.0,
                 "lane_stopped_by": "did not run"}, {})
    m = measure(tr, gait.timing.period, MetricsConfig(cop_support=False), sim.robot)
    units = {k: m.fitness.terms[k].unit for k in LIMIT_KEYS if k in m.fitness.terms}
    falls = [t for t in (m.fall_time, tr.diverged_at) if t is not None]
    fall = min(falls) if falls else None
    fell = bool(m.fell or m.diverged)
    values = (m.speed_mm_s, m.direction_deviation_deg, m.accel_change, m.frame_loss)
    if fell:
        reason = m.fitness.reason or "fell"
    elif not all(_finite(v) for v in values):
        reason = "steady part too short to measure"
    else:
        reason = ""
    valid = reason == ""
    c = crossing(tr, cfg.field, cfg.lane_half_width_m, fall, rule="absolute")
    x_reached = float(np.max(tr.trunk_pos[:, 0]))  # only read when it ran out of time
    lane_why = ""
    if not c.full:
        lane_why = {"time": f"did not reach x = {cfg.lane_length_m:g} m in "
                            f"{cfg.duration:g} s (got to {x_reached:.2f} m)",
                    "left the lane": f"left the ±{cfg.lane_half_width_m:g} m lane before x = "
                                     f"{cfg.lane_length_m:g} m",
                    "fell": f"fell before x = {cfg.lane_length_m:g} m"
                    }.get(c.stopped_by, c.stopped_by)
    return ({"seed": seed, "fell": fell, "valid": valid, "reason": reason or lane_why,
             "speed_mm_s": float(m.speed_mm_s),
             "direction_deviation_deg": float(m.direction_deviation_deg),
             "accel_change": float(m.accel_change), "frame_loss": float(m.frame_loss),
             "in_lane": bool(c.full), "lane_progress": float(c.progress),
             "lane_stopped_by": c.stopped_by}, units)


def check_rows(sim: Simulator, gait: GaitParams, cfg: CheckConfig,
               beacon: Beacon | None = None) -> tuple[list[dict[str, Any]], dict[str, str]]:
    """Walk ``cfg.trials`` seeded, perturbed trials of ``gait`` on ``sim``'s robot
    (open loop, or with ``beacon`` steered at it:
    :func:`zmpgait.gait.steer.steered_trial`).

    Returns:
        (one row per trial: seed, fell, valid, reason ("" or why the trial is
        invalid or out of the lane), speed_mm_s, direction_deviation_deg,
        accel_change, frame_loss, in_lane, lane_progress, lane_stopped_by;
        units of ``accel_change`` and ``frame_loss`` as the metrics give them).
        A plan that cannot be made (infeasible) is an invalid trial, not a fall.
    """
    seeds = cfg.seeds
    # planners made inside the run: an infeasible one is a failed trial
    make = functools.partial(make_planner, gait, sim.robot)
    rows, units = [], {}
    if beacon is None:
        traces = sim.run([make for _ in seeds], cfg.trial, seeds)
    else:
        traces = [steered_trial(sim, gait, dataclasses.replace(cfg.trial, seed=seed), beacon)
                  for seed in seeds]
    for seed, tr in zip(seeds, traces, strict=True):
        row, u = _row(seed, tr, gait, sim, cfg)
        rows.append(row)
        units = units or u
    return rows, units


def _fmt(v: float) -> str:
    """A number of unknown scale, three significant digits."""
    return f"{v:.3g}"


def judge(rows: list[dict[str, Any]], cfg: CheckConfig, limits: dict[str, float] | None = None,
          units: dict[str, str] | None = None) -> dict[str, Any]:
    """The check's summary of measured ``rows`` (:func:`check_rows`): the
    :func:`check_gait` dict."""
    units = units or {}
    n = len(rows)
    walked = [r for r in rows if r["speed_mm_s"] is not None and not r["fell"]]
    falls = sum(bool(r["fell"]) for r in rows)
    invalid = [r for r in rows if not r["valid"]]

    def stat(key: str, fn: Any) -> float | None:
        v = [r[key] for r in walked if r[key] is not None and math.isfinite(r[key])]
        return float(fn(v)) if v else None

    in_lane = sum(bool(r["in_lane"]) for r in rows)
    frac = in_lane / n if n else 0.0
    dev_mean = stat("direction_deviation_deg", np.mean)
    out: dict[str, Any] = {
        "trials": n, "falls": falls,
        "speed_mm_s_mean": stat("speed_mm_s", np.mean),
        "speed_mm_s_std": stat("speed_mm_s", np.std),
        "speed_mm_s_min": stat("speed_mm_s", np.min),
        "direction_deviation_deg_mean": dev_mean,
        "direction_deviation_deg_max": stat("direction_deviation_deg", np.max),
        "accel_change_mean": stat("accel_change", np.mean),
        "frame_loss_mean": stat("frame_loss", np.mean),
        "in_lane_fraction": frac,
    }
    why = []
    if n < MIN_TRIALS:
        why.append(f"only {n} trials (at least {MIN_TRIALS})")
    if falls:
        first = next(r for r in rows if r["fell"])
        why.append(f"fell in {falls} of {n} trials ({first['reason']})")
    others = [r for r in invalid if not r["fell"]]
    if others:
        why.append(f"{len(others)} of {n} trials invalid ({others[0]['reason']})")
    if dev_mean is not None and not dev_mean <= cfg.max_direction_deviation_deg:
        why.append(f"mean direction deviation δ {dev_mean:.1f}° > "
                   f"{cfg.max_direction_deviation_deg:g}°")
    if not frac >= cfg.min_in_lane_fraction:
        first = next((r["reason"] for r in rows if not r["in_lane"] and r["valid"]), "")
        why.append(f"in the ±{cfg.lane_half_width_m:g} m lane to x = {cfg.lane_length_m:g} m "
                   f"in {in_lane} of {n} trials ({100 * frac:.0f} % < "
                   f"{100 * cfg.min_in_lane_fraction:g} %)" + (f": {first}" if first else ""))
    # too slow: nothing but the lane rule failed, and only because trials ran
    # out of time before the lane's end (no lane exit there): not an instability
    exits = sum(not r["in_lane"] and r.get("lane_stopped_by", "") != "time" for r in rows)
    timed_out = sum(not r["in_lane"] and r.get("lane_stopped_by", "") == "time" for r in rows)
    too_slow = (len(why) == 1 and not frac >= cfg.min_in_lane_fraction and timed_out > 0
                and n and (n - exits) / n >= cfg.min_in_lane_fraction)
    out["timed_out"] = timed_out
    for key, sym in (("accel_change", "σ"), ("frame_loss", "μ")):
        lim = (limits or {}).get(key)
        mean = out[f"{key}_mean"]
        if lim is not None and mean is not None and not mean <= lim:
            unit = f" {units[key]}" if units.get(key) else ""
            why.append(f"mean {sym} ({key}) {_fmt(mean)}{unit} > limit {_fmt(lim)}")
            too_slow = False
    out.update(stable=not why, too_slow=bool(too_slow), reason="; ".join(why),
               criterion=dataclasses.asdict(cfg),
               limits=({k: float(limits[k]) for k in LIMIT_KEYS if k in limits}
                       if limits else None),
               units=dict(units), rows=rows)
    return out


def check_gait(sim: Simulator, gait: GaitParams, cfg: CheckConfig | None = None, *,
               limits: dict[str, float] | None = None,
               beacon: Beacon | None = None) -> dict[str, Any]:
    """Whether ``gait`` is stable on ``sim``'s robot, by the paper's reading (module doc).

    Args:
        sim: the simulator (its robot and world).
        gait: the gait, walked with its own planner.
        cfg: the trials and rules (default :class:`CheckConfig`).
        limits: optional upper limits of the mean ``accel_change`` (σ) and
            ``frame_loss`` (μ), in the metrics' own units; None: not used.
        beacon: steer every trial at this beacon (as the real robots' walks
            were timed); None: open loop, as an evolved gait is checked.

    Returns:
        A JSON-able dict: ``trials``, ``falls``, ``speed_mm_s_mean`` / ``_std`` /
        ``_min`` and the ``direction_deviation_deg_mean`` / ``_max``,
        ``accel_change_mean``, ``frame_loss_mean`` over the trials that walked
        without falling (None if none did); ``in_lane_fraction``;
        ``timed_out`` (trials that did not reach the lane's end in time);
        ``stable``; ``too_slow`` (unstable only because trials ran out of time
        before the lane's end: too slow for the check, not unstable);
        ``reason`` ("" or every failed rule with its figure, "; "-joined);
        ``criterion`` (``cfg`` as a dict); ``limits`` (or None); ``units`` (of σ
        and μ); ``rows`` (per trial, :func:`check_rows`).
    """
    cfg = cfg or CheckConfig()
    rows, units = check_rows(sim, gait, cfg, beacon)
    return judge(rows, cfg, limits, units)
