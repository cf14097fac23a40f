"""The top-speed experiment's stability criterion: its settings
(:class:`TopSpeedConfig`), the criteria (:data:`CRITERIA`) and their constants,
and the judgement of one gait's check by them (:func:`judged`)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from zmpgait.errors import ParameterError
from zmpgait.evolution import check as gait_check
from zmpgait.evolution.check import MIN_TRIALS, CheckConfig
from zmpgait.gait.params import GaitParams
from zmpgait.sim.trial import Simulator

PUBLISHED = {"paper (ZMP + GA, real ERS-7)": 455.0, "rUNSWift 2005, learned": 410.0,
             "UPenn": 390.0}
"""Forward speeds to compare with [mm/s] (docs/method.md section 4.4, docs/robot.md section 9)."""


SERVO_CONSTANTS = ("gain_scale", "no_load_speed", "stall_torque")
"""The constants whose band edges the band search walks (the servo's)."""

BAND_LIMITS = ("fit", "reference")
"""Where the band search's σ and μ limits come from, for a criterion with
limits (:class:`TopSpeedConfig`)."""

CRITERIA = {
    "paper": "the paper's: no fall, mean δ and the lane (zmpgait.evolution.check)",
    "paper+fastforward": "the paper's, and mean σ and μ no worse than the rUNSWift "
                         "FastForward walk's in the same simulator",
    "sigma-mu-310": "sensitivity variant (the former criterion): no fall, mean σ and μ no "
                    "worse than the kinematic trot's at 310 mm/s; no δ or lane rule",
}
"""The stability criteria of the experiment, by name (``paper`` is the default)."""

FASTFORWARD = "runswift-skelliptical"
"""The preset of the rUNSWift 2005 FastForward walk (``paper+fastforward``'s limits)."""

REFERENCE_SEED0 = 1000
"""First seed of the reference gait's trials."""

CHECK_SEED0 = 2000
"""First seed of the check's trials; the band search and the presets walk the same seeds."""


@dataclasses.dataclass(frozen=True)
class TopSpeedConfig:
    """Scale of the top-speed experiment.

    Attributes:
        criterion: the stability criterion (:data:`CRITERIA`): ``paper``,
            ``paper+fastforward`` or ``sigma-mu-310``.
        reference_speed: speed the seed gait is brought to before the
            evolution, and of the reference kinematic gait of ``sigma-mu-310``
            [mm/s].
        repeats: seeded trials per individual of the evolution.
        population, generations: the evolution's size.
        check_trials: seeded, perturbed trials of the final check, of every
            step of the band search and of every preset (≥ 5).
        start_yaw_deg, start_joint_deg: start perturbation of those trials [deg].
        duration: walking time per trial [s].
        max_direction_deviation_deg, lane_half_width_m, lane_length_m, min_in_lane_fraction:
            the check's rules
            (:class:`~zmpgait.evolution.check.CheckConfig`); the δ limit is
            also the evolution's.
        presets: list every preset as passing or failing the criterion.
        seed: the evolution's seed.
        band: measure the top stable speed on the calibrated bands' edges.
        band_constants: the constants the band varies (names of
            :data:`zmpgait.sim.calibration.CONSTANTS`; default the three servo ones),
            together, as the calibration's joint draws give them; the others at
            the fit.
        band_draws: the joint posterior draws walked (evenly strided through the
            calibration's draws; 1-64).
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
        band_limits: for a criterion with σ and μ limits, those on every robot:
            ``"fit"``, the experiment's own (measured on the fit robot);
            ``"reference"``, re-measured on that robot as in step 1 (the
            FastForward's check, or the reference gait brought to
            ``reference_speed``: a stiffer servo shakes it too). Not used by
            ``paper``.
    """

    criterion: str = "paper"
    reference_speed: float = 310.0
    repeats: int = 3
    population: int = 24
    generations: int = 25
    # the check's rules and trials: CheckConfig's defaults, one place for both
    check_trials: int = CheckConfig.trials
    start_yaw_deg: float = CheckConfig.start_yaw_deg
    start_joint_deg: float = CheckConfig.start_joint_deg
    duration: float = CheckConfig.duration
    max_direction_deviation_deg: float = CheckConfig.max_direction_deviation_deg
    lane_half_width_m: float = CheckConfig.lane_half_width_m
    lane_length_m: float = CheckConfig.lane_length_m
    min_in_lane_fraction: float = CheckConfig.min_in_lane_fraction
    presets: bool = True
    seed: int = 0
    band: bool = True
    band_constants: tuple[str, ...] = SERVO_CONSTANTS
    band_step_factor: float = 1.2
    band_resolution: float = 0.02
    band_max_evals: int = 10
    band_limits: str = "reference"
    band_draws: int = 6
    evaluator: str = "process"
    address: str = ""

    def __post_init__(self) -> None:
        from zmpgait.evolution.config import RunConfig

        RunConfig(evaluator=self.evaluator, address=self.address)  # checked before any work
        if self.criterion not in CRITERIA:
            raise ParameterError(f"topspeed.criterion = {self.criterion!r}; allowed: "
                                 + ", ".join(CRITERIA))
        t = self.check_trials
        if isinstance(t, bool) or not isinstance(t, int) or t < MIN_TRIALS:
            raise ParameterError(f"topspeed.check_trials = {t!r}; allowed: an integer >= "
                                 f"{MIN_TRIALS} (the stability check needs at least "
                                 f"{MIN_TRIALS} perturbed trials)")
        self.check_config()  # the check's rules, checked here
        from zmpgait.sim.calibration import CONSTANTS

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
        if isinstance(self.band_draws, bool) or not (
                isinstance(self.band_draws, int) and 1 <= self.band_draws <= 64):
            raise ParameterError(f"topspeed.band_draws = {self.band_draws!r}; allowed: an "
                                 "integer in [1, 64]")
        if self.band_limits not in BAND_LIMITS:
            raise ParameterError(f"topspeed.band_limits = {self.band_limits!r}; allowed: "
                             + ", ".join(BAND_LIMITS))

    def check_config(self, seed0: int = CHECK_SEED0) -> CheckConfig:
        """The stability check of these settings, its first seed ``seed0``."""
        return CheckConfig(trials=self.check_trials, seed0=seed0,
                           start_yaw_deg=self.start_yaw_deg,
                           start_joint_deg=self.start_joint_deg, duration=self.duration,
                           max_direction_deviation_deg=self.max_direction_deviation_deg,
                           lane_half_width_m=self.lane_half_width_m,
                           lane_length_m=self.lane_length_m,
                           min_in_lane_fraction=self.min_in_lane_fraction)

    @property
    def uses_limits(self) -> bool:
        """Whether the criterion bounds σ and μ."""
        return self.criterion != "paper"

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TopSpeedConfig:
        """The config of a ``topspeed.json`` (its ``config``; unknown keys left out)."""
        names = {f.name for f in dataclasses.fields(cls)}
        kw = {k: v for k, v in d.items() if k in names}
        if "band_constants" in kw:
            kw["band_constants"] = tuple(kw["band_constants"])
        return cls(**kw)


def criterion_words(cfg: TopSpeedConfig) -> str:
    """The criterion of ``cfg`` in words."""
    check = cfg.check_config()
    if cfg.criterion == "sigma-mu-310":
        return (f"sensitivity variant sigma-mu-310 (the former criterion): over "
                f"{check.trials} perturbed trials no fall, mean σ and μ no worse than the "
                f"kinematic trot's at {cfg.reference_speed:g} mm/s; no δ or lane rule")
    words = "the paper's: " + check.words()
    if cfg.criterion == "paper+fastforward":
        words += f"; and mean σ and μ no worse than the FastForward walk's ({FASTFORWARD})"
    return words


def stability(rows: list[dict[str, Any]], limits: dict[str, float]) -> tuple[bool, str]:
    """(stable, why not) of one gait's trials by the ``sigma-mu-310`` variant:
    stable when every trial is valid (walked, no fall) and the mean σ and μ are
    within ``limits`` (``accel_change``, ``frame_loss``, the metrics' units)."""
    bad = [r for r in rows if r["fell"] or not r.get("valid", True)]
    if bad:
        return False, f"{len(bad)} of {len(rows)} trials invalid ({bad[0].get('reason')})"
    for key, sym in (("accel_change", "σ"), ("frame_loss", "μ")):
        mean = float(np.mean([r[key] for r in rows]))
        if not mean <= limits[key]:
            return False, f"mean {sym} ({key}) {mean:.3g} > limit {limits[key]:.3g}"
    return True, ""


def judged(sim: Simulator, gait: GaitParams, cfg: TopSpeedConfig,
           limits: dict[str, float] | None = None, seed0: int = CHECK_SEED0
           ) -> dict[str, Any]:
    """:func:`~zmpgait.evolution.check.check_gait` of ``gait`` on the check's
    trials (first seed ``seed0``), judged by ``cfg.criterion``: ``paper``
    ignores ``limits``; ``paper+fastforward`` adds them to the paper's rules;
    ``sigma-mu-310`` judges by :func:`stability` alone (the paper's verdict is
    kept as ``paper_stable`` / ``paper_reason``)."""
    check = cfg.check_config(seed0)
    if cfg.criterion == "paper":
        return gait_check.check_gait(sim, gait, check)
    if limits is None:
        raise ParameterError(f"topspeed.criterion = {cfg.criterion!r} needs σ and μ limits")
    if cfg.criterion == "paper+fastforward":
        return gait_check.check_gait(sim, gait, check, limits=limits)
    out = gait_check.check_gait(sim, gait, check)
    ok, why = stability(out["rows"], limits)
    return dict(out, paper_stable=out["stable"], paper_reason=out["reason"], stable=ok,
                reason=why, too_slow=False, limits={k: limits[k] for k in gait_check.LIMIT_KEYS})
