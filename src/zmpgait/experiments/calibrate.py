"""``zmpgait calibrate``: the robot identified from published walks, checked on others.

1. **grid**: every fitted walk of the calibration set
   (:func:`zmpgait.gait.calibration_set.calibration_set`) walked at every
   point of the full grid of the identified constants
   (:data:`zmpgait.sim.calibration.CONSTANTS`; ``grid.csv``, data first);
2. **posterior**: the joint posterior of the constants
   (:mod:`zmpgait.experiments.identification`): each constant's value (the posterior's
   maximum), 5-95 % interval and whether the data identify it, their
   correlation matrix, and joint draws;
3. **walks**: every walk of the set simulated at the fit; each held-out walk
   also at every draw (its prediction: the median over the draws, and their
   5-95 % range); **leave-one-out**: each fitted walk predicted by the
   posterior of the other fitted walks;
4. **plausibility**: the fastest stable gait the identified robot allows
   among the published walks' own families, each walked at growing strides
   with the stability check (:func:`zmpgait.evolution.check.check_gait`),
   beside the fastest published walk.

Each walk is compared in its own quantity: the speed along the walked path
for the forward walks (they were timed walking at a beacon, steered), the
speed to the left for a side-stepping walk, the turn rate for a turning one.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zmpgait.errors import ParameterError
from zmpgait.evolution.check import CheckConfig, check_gait
from zmpgait.experiments.identification import Axis, Emulator, Posterior, posterior
from zmpgait.gait.calibration_set import CalibrationWalk, calibration_set
from zmpgait.gait.params import GaitParams
from zmpgait.gait.planners import make_planner
from zmpgait.gait.presets import runswift_fastforward_raw, runswift_normal_raw
from zmpgait.gait.steer import Beacon, steered_trial
from zmpgait.measure.metrics import MetricsConfig, measure
from zmpgait.sim.calibration import (
    CONSTANTS,
    LOO_TOLERANCE,
    TOLERANCE,
    Constant,
    prior_ends,
    variant_of,
)
from zmpgait.sim.trial import Simulator, TrialConfig, TrialFailure

FAMILIES: dict[str, tuple[Callable[[float], GaitParams], tuple[float, ...], str]] = {
    "runswift-fastforward": (runswift_fastforward_raw, (82.0, 90.0, 100.0, 110.0, 120.0),
                             "fwdLen [mm]"),
    "runswift-normal": (runswift_normal_raw, (50.0, 55.0, 60.0), "fc [mm]"),
}
"""The published walks' families the plausibility check strides out: the
builder, the raw commands walked (from the largest published one up to the
step-length bound), and the command's name."""
PUBLISHED_FASTEST = ("runswift-fastforward-f82", 410.1)
"""The fastest measured walk of the set and its speed [mm/s]."""


@dataclass(frozen=True)
class CalibrationConfig:
    """What a calibration runs.

    Attributes:
        walks: the calibration set.
        constants: the constants (grids; a one-value grid is held).
        duration: walking time per trial [s].
        nthread: rollout threads (None: all cores).
        refine: points per axis of the posterior's refined grid.
        draws: joint posterior draws (the held-out walks' predictions, the
            randomisation and the top-speed band).
        check: the stability check of the plausibility step (None: skipped).
    """

    walks: tuple[CalibrationWalk, ...] = field(default_factory=calibration_set)
    constants: tuple[Constant, ...] = CONSTANTS
    duration: float = 10.0
    nthread: int | None = None
    refine: int = 33
    draws: int = 16
    check: CheckConfig | None = field(default_factory=CheckConfig)

    @property
    def axes(self) -> tuple[Axis, ...]:
        return tuple(Axis(c.name, c.grid, c.log) for c in self.constants if not c.held)

    @property
    def held(self) -> dict[str, float]:
        return {c.name: c.grid[0] for c in self.constants if c.held}


def figure(walk: CalibrationWalk, sim: Simulator, gait: GaitParams,
           trace: Any) -> float:
    """The walk's measured figure in its own quantity (NaN: fell or not measured)."""
    if isinstance(trace, TrialFailure):
        return math.nan
    m = measure(trace, gait.timing.period, MetricsConfig(cop_support=False), sim.robot)
    if m.fell or m.diverged:
        return math.nan
    return float(getattr(m, walk.quantity))


def steered(values: dict[str, float], walks: Sequence[CalibrationWalk],
            duration: float = 10.0) -> NDArray[np.float64]:
    """Each forward walk's speed towards a beacon, steered at it
    (:func:`zmpgait.gait.steer.steered_trial`), as the real robots were timed;
    NaN for the other walks and where it fell."""
    robot, world = variant_of(values)
    out = np.full(len(walks), np.nan)
    cfg = TrialConfig(duration=duration)
    with Simulator(robot=robot, world=world, nthread=0) as sim:
        for k, w in enumerate(walks):
            if w.quantity != "path_speed_mm_s":
                continue
            g = w.make()
            tr = steered_trial(sim, g, cfg)
            if isinstance(tr, TrialFailure):
                continue
            m = measure(tr, g.timing.period, MetricsConfig(cop_support=False), sim.robot)
            out[k] = math.nan if (m.fell or m.diverged) else m.speed_mm_s
    return out


def simulate(values: dict[str, float], walks: Sequence[CalibrationWalk],
             duration: float = 10.0, nthread: int | None = None) -> NDArray[np.float64]:
    """Every walk's figure at one set of constants (NaN: fell)."""
    robot, world = variant_of(values)
    gaits = [w.make() for w in walks]
    with Simulator(robot=robot, world=world, nthread=nthread) as sim:
        outs = sim.run([make_planner(g, sim.robot) for g in gaits],
                       TrialConfig(duration=duration))
        return np.array([figure(w, sim, g, tr)
                         for w, g, tr in zip(walks, gaits, outs, strict=True)])


@dataclass
class Calibration:
    """The outcome of :func:`calibrate`."""

    cfg: CalibrationConfig
    grid: NDArray  # (n_points, n_axes)
    figures: NDArray  # (n_points, n_fit)
    ident: Identification
    draws: NDArray  # (n_draws, n_axes)
    at_fit: NDArray  # (n_walks,) every walk at the fit
    at_draws: NDArray  # (n_draws, n_walks): held-out walks (NaN for fitted ones)
    loo: NDArray  # (n_walks,)
    steered: NDArray  # (n_walks,) forward walks at the fit, steered at a beacon
    plausibility: dict[str, Any] = field(default_factory=dict)
    held_sensitivity: dict[str, Any] = field(default_factory=dict)

    @property
    def fit_mask(self) -> NDArray[np.bool_]:
        return np.array([w.fitted for w in self.cfg.walks])

    def values(self, point: NDArray) -> dict[str, float]:
        """A point of the axes as constant values, the held ones added."""
        return {**{a.name: float(v) for a, v in zip(self.cfg.axes, point, strict=True)},
                **self.cfg.held}

    def as_dict(self) -> dict[str, Any]:
        walks = []
        for k, w in enumerate(self.cfg.walks):
            sim, loo = float(self.at_fit[k]), float(self.loo[k])
            row: dict[str, Any] = {
                "name": w.name, "role": w.role, "quantity": w.quantity, "unit": w.unit,
                "published": round(w.published, 1), "published_error": round(w.error, 4),
                "simulated": _round(sim), "loo": _round(loo),
                "error": _round(sim / w.published - 1, 3),
                "loo_error": _round(loo / w.published - 1, 3),
                "steered_mm_s": _round(float(self.steered[k])),
                "within_15pct": bool(abs(sim / w.published - 1) <= TOLERANCE),
                "loo_within_20pct": bool(abs(loo / w.published - 1) <= LOO_TOLERANCE),
                "source": w.source, "note": w.note, "assumed": list(w.assumed)}
            if not w.fitted:
                d = self.at_draws[:, k]
                d = d[np.isfinite(d)]
                row["draws_range"] = ([_round(float(np.quantile(d, 0.05))),
                                       _round(float(np.quantile(d, 0.95)))] if d.size
                                      else None)
                row["draws_fell"] = int(np.sum(~np.isfinite(self.at_draws[:, k])))
            tag = "mm_s" if w.unit == "mm/s" else "deg_s"
            for key in ("published", "simulated", "loo"):
                row[f"{key}_{tag}"] = row[key]
            walks.append(row)
        joint, cond = self.ident.joint, self.ident.conditional
        q = joint.quantiles((0.05, 0.5, 0.95))
        qc = cond.quantiles((0.05, 0.95))
        ident = joint.identified()
        constants: dict[str, Any] = {}
        for j, a in enumerate(self.cfg.axes):
            c = next(c for c in self.cfg.constants if c.name == a.name)
            lo_open, hi_open = prior_ends(a.name, float(q[j, 0]), float(q[j, 2]))
            held = j in self.ident.held
            constants[a.name] = {
                "value": _round(float(self.ident.nominal[j]), 4),
                "median": _round(float(q[j, 1]), 4),
                "low": _round(float(q[j, 0]), 4), "high": _round(float(q[j, 2]), 4),
                "unit": c.unit, "identified": bool(ident[j]), "held": held,
                "how": ("held at its argued value: the data do not identify it" if held
                        else "identified: the posterior's maximum" if ident[j] else
                        "fitted given the held constants: the conditional posterior's "
                        "maximum"),
                "conditional_low": None if held else _round(float(qc[j, 0]), 4),
                "conditional_high": None if held else _round(float(qc[j, 1]), 4),
                "low_open": lo_open, "high_open": hi_open,
                "prior": [a.values[0], a.values[-1]], "scale": "log" if a.log else "linear",
                "basis": c.basis, "hold_basis": c.hold_basis if held else ""}
        for c in self.cfg.constants:
            if c.held:
                constants[c.name] = {
                    "value": c.grid[0], "median": c.grid[0], "low": c.grid[0],
                    "high": c.grid[0], "unit": c.unit, "identified": False, "held": True,
                    "how": "held outside the grid: the walks do not depend on it",
                    "conditional_low": None, "conditional_high": None,
                    "low_open": False, "high_open": False, "prior": None,
                    "scale": "log" if c.log else "linear", "basis": c.basis,
                    "hold_basis": c.basis}
        names = [a.name for a in self.cfg.axes]
        fitted = self.fit_mask
        return {
            "walks": walks, "constants": constants,
            "correlation": {"names": names,
                            "matrix": np.round(joint.correlation(), 3).tolist()},
            "model_error": round(joint.model_error, 4),
            "model_error_nominal": round(cond.model_error, 4),
            "draws": [{k: float(f"{v:.6g}") for k, v in self.values(p).items()}
                      for p in self.draws],
            "fastest_stable_mm_s": self.plausibility.get("fastest_stable_mm_s"),
            "published_fastest_mm_s": PUBLISHED_FASTEST[1],
            "plausibility": self.plausibility, "held_sensitivity": self.held_sensitivity,
            "fitted_walks": int(fitted.sum()), "held_out_walks": int((~fitted).sum()),
            "grid_points": int(self.grid.shape[0]), "duration_s": self.cfg.duration,
            "tolerance": TOLERANCE, "loo_tolerance": LOO_TOLERANCE}


def _round(v: float, nd: int = 1) -> float | None:
    return None if not math.isfinite(v) else round(v, nd)


def run_grid(cfg: CalibrationConfig, say: Callable[[str], None]) -> tuple[NDArray, NDArray]:
    """(grid points, figures of the fitted walks there)."""
    axes = cfg.axes
    fitted = [w for w in cfg.walks if w.fitted]
    grid = np.array(list(itertools.product(*(a.values for a in axes))), float)
    figures = np.empty((len(grid), len(fitted)))
    for i, point in enumerate(grid):
        values = {**{a.name: float(v) for a, v in zip(axes, point, strict=True)}, **cfg.held}
        figures[i] = simulate(values, fitted, cfg.duration, cfg.nthread)
        say(f"grid {i + 1}/{len(grid)}: " + " ".join(f"{k}={v:g}" for k, v in values.items()))
    return grid, figures


def grid_header(cfg: CalibrationConfig) -> list[str]:
    """The columns of ``grid.csv``: the constants, then each fitted walk's figure."""
    return [a.name for a in cfg.axes] + [f"{w.name}_{w.quantity}" for w in cfg.walks
                                         if w.fitted]


def read_grid(path: str | Path, cfg: CalibrationConfig) -> tuple[NDArray, NDArray]:
    """(grid points, figures) of a ``grid.csv`` an earlier calibration wrote, for
    the same constants' grids and fitted walks.

    Raises:
        ParameterError: unreadable, other columns, or not the full grid of
            ``cfg`` in its order; the message says what differs.
    """
    import io

    from zmpgait.io.readers import JSON_MAX, read_text

    path = Path(path)
    text = read_text(path, "grid file", JSON_MAX, expected="a grid.csv of zmpgait calibrate")
    try:
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        raise ParameterError(f"grid file {path} is not a CSV text file ({exc})") from None
    want = grid_header(cfg)
    if not rows or rows[0] != want:
        have = repr(rows[0] if rows else [])
        have = have if len(have) <= 200 else have[:197] + "..."
        raise ParameterError(f"grid file {path}: columns {have} are not "
                             f"this calibration's {want}")
    grid = np.array(list(itertools.product(*(a.values for a in cfg.axes))), float)
    n_axes = len(cfg.axes)
    try:
        data = np.array([[float(x) for x in r] for r in rows[1:]], float)
    except ValueError as exc:
        raise ParameterError(f"grid file {path}: {exc}; allowed: numbers (nan: fell)") from None
    if data.shape != (len(grid), len(want)) or not np.allclose(data[:, :n_axes], grid,
                                                                rtol=1e-6):
        raise ParameterError(f"grid file {path}: {len(rows) - 1} rows that are not the "
                             f"{len(grid)} points of this calibration's grid in order")
    return grid, data[:, n_axes:]


@dataclass
class Identification:
    """The joint posterior and what follows from it.

    Attributes:
        joint: the joint posterior of the gridded constants.
        conditional: the posterior of the constants the data leave free, the
            unidentified ones with a physically argued value held there
            (:attr:`zmpgait.sim.calibration.Constant.hold`); ``joint`` if none is held.
        held: axis index -> held value.
        nominal: the identified robot's constants (axes order): the held values
            and the conditional posterior's maximum.
        loo: each fitted walk's leave-one-out prediction (the conditional
            posterior of the other fitted walks).
    """

    joint: Posterior
    conditional: Posterior
    held: dict[int, float]
    nominal: NDArray
    loo: NDArray


def identify(cfg: CalibrationConfig, grid: NDArray, figures: NDArray) -> Identification:
    """The joint posterior of the fitted walks; the unidentified constants held
    at their argued values and the others' conditional posterior; each fitted
    walk's leave-one-out prediction (module doc)."""
    fitted = [w for w in cfg.walks if w.fitted]
    axes = cfg.axes
    shape = tuple(len(a.values) for a in axes) + (len(fitted),)
    emu = Emulator(axes, figures.reshape(shape))
    pub = np.array([w.published for w in fitted])
    err = np.array([w.error for w in fitted])
    joint = posterior(emu, pub, err, refine=cfg.refine)
    by_name = {c.name: c for c in cfg.constants}
    ident = joint.identified()
    held = {j: float(by_name[a.name].hold) for j, a in enumerate(axes)
            if not ident[j] and by_name[a.name].hold is not None}
    if len(held) == len(axes):
        held.pop(max(held))  # nothing would be left to fit
    cond = posterior(emu, pub, err, refine=cfg.refine, fixed=held) if held else joint
    loo = np.empty(len(fitted))
    for k in range(len(fitted)):
        keep = np.ones(len(fitted), bool)
        keep[k] = False
        loo[k] = posterior(emu, pub, err, refine=cfg.refine, walks=keep,
                           fixed=held).predict()[k]
    return Identification(joint, cond, held, cond.map.copy(), loo)


def plausibility(cfg: CalibrationConfig, values: dict[str, float],
                 say: Callable[[str], None]) -> dict[str, Any]:
    """Each family of :data:`FAMILIES` at growing strides, checked for stability
    on the robot at ``values``, each trial steered at a beacon as the real walks
    were; the fastest stable one."""
    if cfg.check is None:
        return {"fastest_stable_mm_s": None, "skipped": True}
    robot, world = variant_of(values)
    rows = []
    with Simulator(robot=robot, world=world, nthread=cfg.nthread) as sim:
        for family, (build, commands, unit) in FAMILIES.items():
            for cmd in commands:
                c = check_gait(sim, build(cmd), cfg.check, beacon=Beacon())
                rows.append({"family": family, "command": cmd, "command_unit": unit,
                             "speed_mm_s": c["speed_mm_s_mean"], "stable": c["stable"],
                             "falls": c["falls"], "reason": c["reason"]})
                say(f"plausibility: {family} {unit} {cmd:g} -> "
                    + ("fell" if c["speed_mm_s_mean"] is None
                       else f"{c['speed_mm_s_mean']:.0f} mm/s")
                    + ("" if c["stable"] else " (unstable)"))
    ok = [r for r in rows if r["stable"] and r["speed_mm_s"] is not None]
    best = max(ok, key=lambda r: r["speed_mm_s"]) if ok else None
    return {"fastest_stable_mm_s": None if best is None else round(best["speed_mm_s"], 1),
            "fastest_stable": best, "rows": rows,
            "check": dataclasses.asdict(cfg.check)}


def calibrate(cfg: CalibrationConfig | None = None,
              progress: Callable[[str], None] | None = None,
              grid_file: str | Path | None = None) -> Calibration:
    """Grid, posterior, walks at the fit and the draws, leave-one-out and the
    plausibility check (module doc); the grid read from ``grid_file`` (an earlier
    run's ``grid.csv``) instead of walked, where given."""
    cfg = cfg or CalibrationConfig()
    say = progress or (lambda _msg: None)
    grid, figures = (run_grid(cfg, say) if grid_file is None else read_grid(grid_file, cfg))
    ident = identify(cfg, grid, figures)
    draws = ident.joint.draws(cfg.draws)
    values_of = [{**{a.name: float(v) for a, v in zip(cfg.axes, p, strict=True)},
                  **cfg.held} for p in (ident.nominal, *draws)]
    at_fit = simulate(values_of[0], cfg.walks, cfg.duration, cfg.nthread)
    say("walks at the fit")
    steer = steered(values_of[0], cfg.walks, cfg.duration)
    say("forward walks at the fit, steered at a beacon")
    held = [k for k, w in enumerate(cfg.walks) if not w.fitted]
    at_draws = np.full((len(draws), len(cfg.walks)), np.nan)
    for i, values in enumerate(values_of[1:]):
        at_draws[i, held] = simulate(values, [cfg.walks[k] for k in held], cfg.duration,
                                     cfg.nthread)
        say(f"held-out walks at draw {i + 1}/{len(draws)}")
    loo = np.empty(len(cfg.walks))
    loo[[k for k, w in enumerate(cfg.walks) if w.fitted]] = ident.loo
    for k in held:
        d = at_draws[:, k]
        loo[k] = float(np.median(d[np.isfinite(d)])) if np.isfinite(d).any() else math.nan
    cal = Calibration(cfg, grid, figures, ident, draws, at_fit, at_draws, loo, steer)
    cal.held_sensitivity = held_sensitivity(cfg, values_of[0], at_fit, say)
    cal.plausibility = plausibility(cfg, values_of[0], say)
    return cal


HELD_TRIES = {"pad_friction": (0.6, 1.0)}
"""The values each held constant is tried at, the others at the fit."""


def held_sensitivity(cfg: CalibrationConfig, values: dict[str, float], at_fit: NDArray,
                     say: Callable[[str], None]) -> dict[str, Any]:
    """The fitted walks at the fit with each held constant at its
    :data:`HELD_TRIES`: the largest relative change of a walk's figure."""
    fit_k = [k for k, w in enumerate(cfg.walks) if w.fitted]
    walks = [cfg.walks[k] for k in fit_k]
    out: dict[str, Any] = {}
    for name in cfg.held:
        rows = {}
        for v in HELD_TRIES.get(name, ()):
            figs = simulate({**values, name: v}, walks, cfg.duration, cfg.nthread)
            change = figs / at_fit[fit_k] - 1.0
            rows[f"{v:g}"] = _round(float(np.nanmax(np.abs(change))), 4)
            say(f"held {name} = {v:g}: largest change {100 * np.nanmax(np.abs(change)):.1f} %")
        out[name] = {"largest_change": rows}
    return out


def write_calibration(cal: Calibration, out_dir: str | Path) -> list[Path]:
    """calibration.json, grid.csv (every simulated grid point) and calibration.png."""
    from zmpgait.experiments.calibrate_format import plot_calibration
    from zmpgait.io.jsonio import write_json
    from zmpgait.io.safefs import atomic_file

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    d = cal.as_dict()
    p_json = out / "calibration.json"
    write_json(p_json, d, indent=2)
    p_csv = out / "grid.csv"
    with atomic_file(p_csv, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(grid_header(cal.cfg))
        for values, figs in zip(cal.grid, cal.figures, strict=True):
            w.writerow([f"{v:g}" for v in values] + [repr(float(s)) for s in figs])
    p_png = plot_calibration(d, cal.ident.joint, out / "calibration.png")
    return [p_json, p_csv, p_png]
