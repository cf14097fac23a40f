"""Fig. 5: acceleration spectra of the ZMP and the kinematic gait at one speed.

Both gaits are first brought to the same *measured* speed by their step
length (a secant search on the speed command, each step a deterministic
trial, reporting the speed it reached) and, where both can walk it, at the
same period (cadence): a gait's vibration depends on its step frequency as
much as on its planner (:func:`match_pair`; when no common period works,
each keeps its own and the result says why). Then each walks ``trials`` seeded
trials (small random start heading and joint offsets, so the trials differ)
and the body accelerometer's power spectral density is estimated with
Welch's method (scipy) for each axis and for the magnitude. Band power is
the PSD integrated over the band; the table gives its mean and standard
deviation over trials and the ratio ZMP / kinematic. With matched cadence,
``own_cadence`` repeats the comparison with each gait at its evolved period.

The band is also split at 1.5 f0, f0 = 1 / period the stride frequency [Hz]
(at the common period; each gait's own where there is none): below it lies
the stride-frequency sway, above it the harmonics and the impacts. Every
band power (whole band, below and above the split) has its mean ± std over
trials and the ratio ZMP / kinematic with a bootstrap 95 % interval
(``psd.md`` is that table). With ``periods``, the comparison is repeated
with both gaits at each of those common periods (``periods`` in the JSON,
``psd_periods.png``); a period a gait cannot walk at the speed is reported
with the reason.

Data first: ``psd.npz`` (frequencies, every trial's spectra) and ``psd.json``
(search history, speeds, band powers); ``psd.png``, ``psd_periods.png``
and ``psd.md`` are drawn from them.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
from scipy.signal import welch

from zmpgait.experiments.stats import ratio_interval
from zmpgait.gait.params import GaitParams, Locus, ParameterError, Timing, field_bounds
from zmpgait.gait.planners import make_planner
from zmpgait.io.jsonio import atomic_write, write_json
from zmpgait.io.safefs import write_with
from zmpgait.measure.metrics import MetricsConfig, measure
from zmpgait.sim.trace import Trace
from zmpgait.sim.trial import Simulator, TrialConfig, TrialFailure

AXES = ("x", "y", "z", "magnitude")
SPLIT = 1.5
"""The band is split at ``SPLIT`` times the stride frequency f0 = 1 / period."""
PARTS = ("band", "below_1p5f0", "above_1p5f0")
"""The band powers of a trial: the whole band, below and above 1.5 f0."""
SWEEP_PERIODS = (0.28, 0.32, 0.36, 0.40, 0.45)
"""The common periods [s] of the paper-scale period sweep."""


@dataclasses.dataclass(frozen=True)
class PsdConfig:
    """Settings of the spectra experiment.

    Attributes:
        speed: target measured speed [mm/s].
        tolerance: accepted relative speed error (the search aims at a fifth of it).
        max_search: most trials the speed search may use per gait.
        trials: repeated trials per gait.
        duration: walking time per trial [s].
        start_yaw_deg, start_joint_deg: start perturbation of the repeated trials.
        band: frequency band of the band power [Hz].
        nperseg: Welch segment length [samples of 8 ms].
        periods: common periods [s] of the period sweep (none: no sweep).
    """

    speed: float = 310.0
    tolerance: float = 0.05
    max_search: int = 8
    trials: int = 5
    duration: float = 10.0
    start_yaw_deg: float = 2.0
    start_joint_deg: float = 1.0
    band: tuple[float, float] = (1.0, 15.0)
    nperseg: int = 256
    periods: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not 50.0 <= self.speed <= 1000.0:
            raise ParameterError(f"psd.speed = {self.speed} mm/s is outside [50, 1000]")
        if not 0.0 < self.tolerance <= 0.5:
            raise ParameterError(f"psd.tolerance = {self.tolerance} is outside (0, 0.5]")
        if self.trials < 1 or self.max_search < 2:
            raise ParameterError("psd.trials must be >= 1 and psd.max_search >= 2")
        object.__setattr__(self, "periods", tuple(float(p) for p in self.periods))
        b = field_bounds(Timing)["period"]
        for p in self.periods:
            if not b.low <= p <= b.high:
                raise ParameterError(f"psd.periods: {p:g} s is outside [{b.low:g}, {b.high:g}] s")
        if len(set(self.periods)) != len(self.periods):
            raise ParameterError(f"psd.periods {list(self.periods)} names a period twice")


def _walk(sim: Simulator, gait: GaitParams, cfg: TrialConfig, seed: int) -> Trace:
    out = sim.run([make_planner(gait, sim.robot)], cfg, [seed])[0]
    if isinstance(out, TrialFailure):
        raise ParameterError(f"gait {gait.name!r} cannot walk at this speed: {out.reason}")
    return out


def _command(gait: GaitParams, speed: float) -> GaitParams:
    """``gait`` commanded to ``speed`` [mm/s], the step length kept in bounds."""
    b = field_bounds(Locus)["step_length"]
    step = float(np.clip(speed * gait.timing.period, b.low, b.high))
    return dataclasses.replace(gait, locus=dataclasses.replace(gait.locus, step_length=step))


def match_speed(sim: Simulator, gait: GaitParams, speed: float, tolerance: float = 0.05,
                max_search: int = 8, duration: float = 10.0
                ) -> tuple[GaitParams, float, list[dict[str, float]]]:
    """Secant search on the speed command until the measured speed is on target.

    Each step walks one deterministic ``duration``-second trial on ``sim``'s
    world; a command whose paw targets are out of reach is stepped back
    halfway towards the last good one; the search stops within a fifth of
    ``tolerance`` or after ``max_search`` trials, and keeps the closest.

    Returns:
        (gait at the found command, measured speed [mm/s], search history).

    Raises:
        ParameterError: the target is not reached within the tolerance.
    """
    cfg = _Search(speed, tolerance, max_search)
    trial = TrialConfig(duration=duration)
    history: list[dict[str, float]] = []

    tries = 0

    def measured(c_from: float, command: float) -> tuple[float, float]:
        """The measured speed at ``command``, stepping back halfway towards
        ``c_from`` while the command is infeasible (paw targets out of reach)."""
        nonlocal tries
        while True:
            tries += 1
            g = _command(gait, command)
            try:
                tr = _walk(sim, g, trial, 0)
            except ParameterError:
                if tries >= cfg.max_search or abs(command - c_from) < 1.0:
                    raise
                command = 0.5 * (command + c_from)
                continue
            m = measure(tr, g.timing.period, MetricsConfig(cop_support=False))
            if m.fell:
                raise ParameterError(
                    f"gait {gait.name!r} falls when commanded {command:.0f} mm/s")
            history.append({"command_mm_s": command, "measured_mm_s": m.speed_mm_s})
            return command, m.speed_mm_s

    c0, v0 = measured(0.5 * cfg.speed, cfg.speed)
    c1, v1 = measured(c0, c0 * cfg.speed / v0)
    while abs(v1 - cfg.speed) > 0.2 * cfg.tolerance * cfg.speed and tries < cfg.max_search:
        slope = (v1 - v0) / (c1 - c0) if c1 != c0 else v1 / c1
        c0, v0 = c1, v1
        step = (cfg.speed - v1) / (slope if slope > 1e-3 else 1.0)
        # a gait whose speed is not monotonic in its step can send the secant
        # far off: at most halve or double the command per step
        c1, v1 = measured(c0, float(np.clip(c1 + step, 0.5 * c1, 2.0 * c1)))
    best = min(history, key=lambda h: abs(h["measured_mm_s"] - cfg.speed))
    if abs(best["measured_mm_s"] - cfg.speed) > cfg.tolerance * cfg.speed:
        raise ParameterError(
            f"gait {gait.name!r} reached {best['measured_mm_s']:.0f} mm/s at best, not "
            f"{cfg.speed:.0f} mm/s within {100 * cfg.tolerance:.0f} %")
    return _command(gait, best["command_mm_s"]), best["measured_mm_s"], history


@dataclasses.dataclass(frozen=True)
class _Search:
    speed: float
    tolerance: float
    max_search: int


def accel_psd(trace: Trace, start: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD of the accelerometer from ``start`` on: (f [Hz], (4, nf) [(m/s²)²/Hz])."""
    a = trace.accel[trace.t >= start]
    signals = np.column_stack([a, np.linalg.norm(a, axis=1)]).T
    f, p = welch(signals, fs=1.0 / trace.frame, nperseg=min(nperseg, a.shape[0]),
                 detrend="constant", axis=-1)
    return f, p


def band_power(f: np.ndarray, p: np.ndarray, band: tuple[float, float]) -> np.ndarray:
    """PSD integrated over ``band`` [(m/s²)²], per row of ``p``.

    The PSD is taken as linear between its bins and integrated exactly from
    ``band[0]`` to ``band[1]`` (clipped to ``f``'s range), so band powers of
    bands that tile a band add up to its band power.
    """
    lo, hi = max(float(band[0]), float(f[0])), min(float(band[1]), float(f[-1]))
    if hi <= lo:
        return np.zeros(p.shape[:-1])
    inner = (f > lo) & (f < hi)
    x = np.concatenate([[lo], f[inner], [hi]])

    def at(v: float) -> np.ndarray:
        i = int(np.clip(np.searchsorted(f, v), 1, f.size - 1))
        w = (v - f[i - 1]) / (f[i] - f[i - 1])
        return (1.0 - w) * p[..., i - 1:i] + w * p[..., i:i + 1]

    y = np.concatenate([at(lo), p[..., inner], at(hi)], axis=-1)
    return np.trapezoid(y, x, axis=-1)


def split_bands(band: tuple[float, float], period: float
                ) -> tuple[float, float, dict[str, tuple[float, float]]]:
    """f0 = 1 / ``period`` [Hz], the split 1.5 f0 (kept inside ``band``) and
    :data:`PARTS` -> its band [Hz]: the whole band, below and above the split."""
    f0 = 1.0 / period
    split = float(np.clip(SPLIT * f0, band[0], band[1]))
    return f0, split, {"band": (band[0], band[1]), "below_1p5f0": (band[0], split),
                       "above_1p5f0": (split, band[1])}


def _match_at(sim: Simulator, gaits: dict[str, GaitParams], period: float, speed: float,
              tolerance: float, max_search: int, duration: float
              ) -> dict[str, tuple[GaitParams, float, list[dict[str, float]]]]:
    """Every gait at ``period`` brought to ``speed`` (:func:`match_speed`).

    Raises:
        ParameterError: a gait cannot walk it; the message names the gait.
    """
    found: dict[str, tuple[GaitParams, float, list[dict[str, float]]]] = {}
    for name, gait in gaits.items():
        try:
            at = dataclasses.replace(gait, timing=dataclasses.replace(gait.timing,
                                                                       period=period))
            found[name] = match_speed(sim, at, speed, tolerance, max_search, duration)
        except ParameterError as exc:
            raise ParameterError(f"{name}: {exc}") from None
    return found


def match_pair(sim: Simulator, gaits: dict[str, GaitParams], speed: float,
               tolerance: float = 0.05, max_search: int = 8, duration: float = 10.0
               ) -> dict[str, Any]:
    """Every gait at the same measured ``speed`` and, where possible, one cadence.

    The common period tried first is the first gait's (the ZMP gait's, the one
    the comparison is about), then each other gait's, then shorter ones (the
    shortest of those times 0.9, 0.8, 0.7, down to the period's lower bound:
    a shorter period reaches the speed with a shorter, reachable step); at a
    period every gait is brought to ``speed`` by its step length
    (:func:`match_speed`). If no period works for all, each gait keeps its
    own period and ``note`` says why.

    Returns:
        ``cadence`` (``matched`` or ``own``), ``period_s`` (the common period,
        or None), ``note``, ``tried`` (period -> what failed) and ``gaits``:
        name -> (gait, measured speed [mm/s], search history).
    """
    tried: dict[str, str] = {}
    own_periods = [g.timing.period for g in gaits.values()]
    low = field_bounds(Timing)["period"].low
    shorter = [p for p in (f * min(own_periods) for f in (0.9, 0.8, 0.7)) if p >= low]
    for period in dict.fromkeys([*own_periods, *shorter]):
        try:
            found = _match_at(sim, gaits, period, speed, tolerance, max_search, duration)
        except ParameterError as exc:
            tried[f"{period:.3f}"] = str(exc)
            continue
        return {"cadence": "matched", "period_s": period, "note": "", "tried": tried,
                "gaits": found}
    own = {name: match_speed(sim, g, speed, tolerance, max_search, duration)
           for name, g in gaits.items()}
    note = "no common period: " + "; ".join(f"at {p} s {why}" for p, why in tried.items())
    return {"cadence": "own", "period_s": None, "note": note, "tried": tried, "gaits": own}


def _own_cadence(sim: Simulator, gaits: dict[str, GaitParams], cfg: PsdConfig
                 ) -> dict[str, Any]:
    return {"cadence": "own", "period_s": None, "note": "", "tried": {},
            "gaits": {name: match_speed(sim, g, cfg.speed, cfg.tolerance, cfg.max_search,
                                        cfg.duration) for name, g in gaits.items()}}


def _spectra(sim: Simulator, matched: dict[str, Any], cfg: PsdConfig
             ) -> tuple[dict[str, Any], dict[str, np.ndarray], np.ndarray]:
    """The repeated trials of every matched gait: per-gait results, spectra, f.

    Per trial and gait the band powers of :data:`PARTS` (x, y, z, magnitude),
    split at 1.5 / the gait's period; per gait their mean and std over trials.
    """
    out: dict[str, Any] = {}
    spectra: dict[str, np.ndarray] = {}
    freqs = np.empty(0)
    trial = TrialConfig(duration=cfg.duration, start_yaw_deg=cfg.start_yaw_deg,
                        start_joint_deg=cfg.start_joint_deg)
    seeds = list(range(1, cfg.trials + 1))
    for name, (gait, speed, history) in matched.items():
        f0, split, bands = split_bands(cfg.band, gait.timing.period)
        traces = sim.run([make_planner(gait, sim.robot) for _ in seeds], trial, seeds)
        per_trial, speeds, psds = [], [], []
        for tr in traces:
            if isinstance(tr, TrialFailure):
                raise ParameterError(f"gait {name!r}: {tr.reason}")
            m = measure(tr, gait.timing.period, MetricsConfig(cop_support=False))
            f, p = accel_psd(tr, tr.walk_start + 0.5, cfg.nperseg)
            freqs = f
            psds.append(p)
            speeds.append(m.speed_mm_s)
            per_trial.append({**{k: band_power(f, p, b).tolist() for k, b in bands.items()},
                              "total": band_power(f, p, (0.0, f[-1])).tolist(),
                              "fell": m.fell})
        spectra[name] = np.stack(psds)
        band = np.array([t["band"] for t in per_trial])
        total = np.array([t["total"] for t in per_trial])
        out[name] = {
            "gait": gait.to_dict(), "period_s": gait.timing.period,
            "step_length_mm": gait.locus.step_length, "search": history,
            "matched_speed_mm_s": speed, "trial_speeds_mm_s": speeds, "trials": per_trial,
            "band_mean": band.mean(axis=0).tolist(), "band_std": band.std(axis=0).tolist(),
            "total_mean": total.mean(axis=0).tolist(),
            "total_std": total.std(axis=0).tolist(),
            "f0_hz": f0, "split_hz": split,
        }
        for k in PARTS[1:]:
            v = np.array([t[k] for t in per_trial])
            out[name][f"band_power_{k}"] = {"band_hz": list(bands[k]),
                                            "mean": v.mean(axis=0).tolist(),
                                            "std": v.std(axis=0).tolist()}
    return out, spectra, freqs


def _ratio(gaits: dict[str, Any]) -> dict[str, Any] | None:
    """First gait / second: ratio of the mean band powers per axis, the whole
    band's lowest and highest per-trial ratio, and for every part of
    :data:`PARTS` the bootstrap 95 % interval of the ratio of means."""
    names = list(gaits)
    if len(names) != 2:
        return None

    def trials(name: str, key: str) -> np.ndarray:
        return np.array([t[key] for t in gaits[name]["trials"]])

    a, b = trials(names[0], "band"), trials(names[1], "band")
    r = a / b
    out: dict[str, Any] = {
        "of": f"{names[0]} / {names[1]}", "band_of_means": (a.mean(0) / b.mean(0)).tolist(),
        "band_min": r.min(0).tolist(), "band_max": r.max(0).tolist(),
        "total_of_means": (trials(names[0], "total").mean(0)
                           / trials(names[1], "total").mean(0)).tolist()}
    for k in PARTS:
        if not all(k in t for n in names for t in gaits[n]["trials"]):
            continue
        a, b = trials(names[0], k), trials(names[1], k)
        ivs = [ratio_interval(a[:, i], b[:, i]) for i in range(a.shape[1])]
        key = "band_power" if k == "band" else f"band_power_{k}"
        out[key] = {"of_means": [v[0] for v in ivs], "interval95": [[v[1], v[2]] for v in ivs]}
    return out


def period_sweep(sim: Simulator, gaits: dict[str, GaitParams], cfg: PsdConfig
                 ) -> list[dict[str, Any]]:
    """The comparison with both gaits at each common period of ``cfg.periods``.

    At each period every gait is brought to ``cfg.speed`` by its step length
    (the search of :func:`match_pair`) and walks the repeated trials. A row
    per period: ``period_s``, ``f0_hz``, ``split_hz``, ``reached``, ``reason``
    (why not, naming the gait), and where reached each gait's speed, step and
    band powers and ``ratio`` (as :func:`_ratio`); ``magnitude`` holds the
    magnitude's ratio ZMP / kinematic with its interval per part of
    :data:`PARTS`, as ``[ratio, low, high]``.
    """
    rows: list[dict[str, Any]] = []
    for period in cfg.periods:
        f0, split, _ = split_bands(cfg.band, period)
        row: dict[str, Any] = {"period_s": period, "f0_hz": f0, "split_hz": split,
                               "reached": False, "reason": ""}
        try:
            found = _match_at(sim, gaits, period, cfg.speed, cfg.tolerance, cfg.max_search,
                              cfg.duration)
            per_gait, _, _ = _spectra(sim, found, cfg)
        except ParameterError as exc:
            rows.append({**row, "reason": str(exc)})
            continue
        for g in per_gait.values():
            g.pop("gait")
        row.update(reached=True, gaits=per_gait)
        if (ratio := _ratio(per_gait)) is not None:
            row["ratio"] = ratio
            row["magnitude"] = {
                k: [ratio[key]["of_means"][3], *ratio[key]["interval95"][3]]
                for k, key in (("band", "band_power"), ("below_1p5f0", "band_power_below_1p5f0"),
                               ("above_1p5f0", "band_power_above_1p5f0"))}
        rows.append(row)
    return rows


def _cell(m: float, lo: float | None, hi: float | None) -> str:
    if lo is None or hi is None or not (np.isfinite(lo) and np.isfinite(hi)):
        return f"{m:.2f} [n/a]"
    return f"{m:.2f} [{lo:.2f}, {hi:.2f}]"


def format_psd(result: dict[str, Any]) -> str:
    """Markdown of ``psd.json``: band powers per part and axis, and the period sweep."""
    gaits = result["gaits"]
    names = list(gaits)
    ratio = result.get("ratio") or {}
    cfg = result["config"]
    cad = (f"at one period, {result['period_s']:.3f} s, f0 = {result['f0_hz']:.2f} Hz, "
           f"split at 1.5 f0 = {result['split_hz']:.2f} Hz"
           if result.get("cadence") == "matched" else
           "each at its own period: " + ", ".join(
               f"{n} {g['period_s']:.3f} s (split {g['split_hz']:.2f} Hz)"
               for n, g in gaits.items()))
    lines = [f"Band power [(m/s²)²] at {cfg['speed']:.0f} mm/s, {cad}; mean ± std over "
             f"{cfg['trials']} trials; ratio {ratio.get('of', '')} of the means "
             "[bootstrap 95 % interval].", "",
             f"| band [Hz] | axis | {' | '.join(names)} | ratio [95 %] |",
             "|---|---|" + "---|" * len(names) + "---|"]
    labels = {"band": "whole", "below_1p5f0": "below 1.5 f0", "above_1p5f0": "above 1.5 f0"}
    for part in PARTS:
        key = "band_power" if part == "band" else f"band_power_{part}"
        first = gaits[names[0]]
        if part == "band":
            span = cfg["band"]
        elif key in first:
            span = first[key]["band_hz"]
        else:
            continue
        for i, axis in enumerate(AXES):
            cells = []
            for n in names:
                g = gaits[n]
                m, sd = ((g["band_mean"][i], g["band_std"][i]) if part == "band"
                         else (g[key]["mean"][i], g[key]["std"][i]))
                cells.append(f"{m:.3f} ± {sd:.3f}")
            r = ratio.get(key)
            rc = _cell(r["of_means"][i], *r["interval95"][i]) if r else "–"
            band_txt = (f"{labels[part]} {span[0]:.2f}-{span[1]:.2f}"
                        if result.get("cadence") == "matched" or part == "band"
                        else labels[part])
            lines.append(f"| {band_txt} | {axis} | {' | '.join(cells)} | {rc} |")
    sweep = result.get("periods")
    if sweep:
        lines += ["", f"Period sweep at {cfg['speed']:.0f} mm/s, both gaits at each period: "
                  "magnitude band-power ratio ZMP / kinematic [bootstrap 95 % interval].", "",
                  f"| period [s] | f0 [Hz] | speed {' / '.join(names)} [mm/s] | whole | "
                  "below 1.5 f0 | above 1.5 f0 |", "|---|---|---|---|---|---|"]
        for row in sweep:
            head = f"| {row['period_s']:.2f} | {row['f0_hz']:.2f} | "
            if not row["reached"]:
                lines.append(head + f"not reached: {row['reason']} | – | – | – |")
                continue
            speeds = " / ".join(f"{g['matched_speed_mm_s']:.0f}" for g in row["gaits"].values())
            mag = row.get("magnitude")
            cells = ([_cell(*mag[k]) for k in PARTS] if mag else ["–"] * 3)
            lines.append(head + speeds + " | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def run_psd(gaits: dict[str, GaitParams], cfg: PsdConfig, out: str | Path) -> dict[str, Any]:
    """Match speed and cadence, walk the repeated trials, write data and figure.

    The main comparison (``gaits``, ``ratio``, the figure) is at one speed and,
    where possible, one period (:func:`match_pair`; ``cadence`` says which);
    ``f0_hz`` and ``split_hz`` are that period's stride frequency and 1.5 f0
    (None without a common period: then each gait's own are in ``gaits``);
    ``own_cadence`` repeats it with every gait at its own evolved period, and
    ``periods`` (with ``cfg.periods``) at each of those common periods
    (:func:`period_sweep`).
    """
    from zmpgait.experiments.figures import plot_psd, plot_psd_periods

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {"config": dataclasses.asdict(cfg)}
    with Simulator() as sim:
        pair = match_pair(sim, gaits, cfg.speed, cfg.tolerance, cfg.max_search, cfg.duration)
        result.update({k: pair[k] for k in ("cadence", "period_s", "note", "tried")})
        common = pair["period_s"] if pair["cadence"] == "matched" else None
        f0, split, _ = split_bands(cfg.band, common) if common else (None, None, None)
        result.update(f0_hz=f0, split_hz=split)
        result["gaits"], spectra, freqs = _spectra(sim, pair["gaits"], cfg)
        if (r := _ratio(result["gaits"])) is not None:
            result["ratio"] = r
        if pair["cadence"] == "matched" and len({g.timing.period for g in gaits.values()}) > 1:
            own, _, _ = _spectra(sim, _own_cadence(sim, gaits, cfg)["gaits"], cfg)
            result["own_cadence"] = {"gaits": own, "ratio": _ratio(own)}
        if cfg.periods:
            result["periods"] = period_sweep(sim, gaits, cfg)
    write_with(out / "psd.npz", np.savez, f=freqs, **{f"psd_{n}": s for n, s in spectra.items()})
    write_json(out / "psd.json", result)
    info = json.loads((out / "psd.json").read_text())
    plot_psd(dict(np.load(out / "psd.npz")), info, AXES, out / "psd.png")
    if info.get("periods"):
        plot_psd_periods(info, out / "psd_periods.png")
    atomic_write(out / "psd.md", format_psd(info))
    return result
