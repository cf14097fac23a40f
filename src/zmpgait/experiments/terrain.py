"""Table 1: crossing a field of sticks, ZMP against kinematic gait.

For each speed, both gaits are brought to it on flat carpet at one common
period where both can walk it (the spectra experiment's
:func:`~zmpgait.experiments.psd.match_pair`; otherwise each at its own, and
a gait that cannot reach the speed at all gets a row that says so), then each
walks ``trials`` trials
over stick fields drawn from per-trial seeds (and a small seeded start
perturbation), for each stick kind of ``TerrainConfig.sticks``: *loose*
sticks (free wooden bodies that roll and slide,
:class:`zmpgait.sim.terrain.StickField`), the main rows of Table 1, as the paper
laid its sticks loose on the carpet and rearranged them between runs; and
*fixed* sticks (part of the floor), a sensitivity row: a welded stick stops a
low-swinging forearm casing dead where a loose one rolls away.

Beside them, each gait's *swing clearance* at each speed, from one flat
trial at its matched command
(:func:`~zmpgait.experiments.terrain_clearance.flat_clearance`,
:func:`zmpgait.measure.clearance.swing_clearance`): how high the fore forearm
casing's and the paws' lowest points pass over the carpet in swing. With
``matched_clearance`` the gait whose forearm passes lower gets its front
lift raised until the two mean forearm clearances match
(:func:`~zmpgait.experiments.terrain_clearance.match_clearance`), and the
pair crosses the loose sticks again: its own rows, "at matched forearm
clearance, front lift X vs Y mm".

Every trial has a flat-ground control: the same gait, seed and start
perturbation on flat carpet (a world with every stick parked, a model of the
same sizes, in the same rollout batch). The controls depend on neither the
stick kind nor the field's layout, so one set serves both kinds, the
sparse-to-dense field and the diameter sweep at that speed.

Each trial is a full success, a partial one (at least half of the field) or a
failure (:func:`zmpgait.sim.terrain.crossing`) under each lane rule of
:data:`zmpgait.sim.terrain.RULES`: the paper's *absolute* lane (|y| <= 0.25 m
about the start line), the *relative* lane (within 0.25 m of the gait's own
flat path at the same x: the sticks' effect without the gait's own drift) and
the *heading* rule (heading change over the field within ``heading_bound_deg``
of the flat path's); a fall fails every rule. Success rates count full
successes, with their Wilson 95 % intervals. How often the flat controls
themselves leave the absolute lane (the gait's drift alone) is reported beside.
The same for the sparse-to-dense field, and the success rate against stick
diameter at one speed, a figure the paper could not make; these two run on
``sweep_sticks`` only (default fixed: they compare gaits, and the loose kind
doubles their cost).

Data first: ``terrain.json``; ``terrain.md`` (the tables beside the paper's)
and ``terrain_diameter.png`` are drawn from it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from zmpgait.experiments.psd import match_pair, match_speed
from zmpgait.experiments.terrain_clearance import flat_clearance, match_clearance
from zmpgait.experiments.terrain_format import MOVED_MM, PAPER_TABLE1, ROLE, format_tables
from zmpgait.gait.params import GaitParams, ParameterError
from zmpgait.gait.planners import make_planner
from zmpgait.io.jsonio import write_json
from zmpgait.io.safefs import write_text
from zmpgait.measure.metrics import MetricsConfig, fall_time
from zmpgait.sim.terrain import (
    PARK_X,
    RULES,
    STICK_KINDS,
    StickField,
    TrunkPath,
    crossing,
    deviation,
    stick_layout,
    wilson_interval,
)
from zmpgait.sim.trace import Trace
from zmpgait.sim.trial import Simulator, TrialConfig, TrialFailure
from zmpgait.sim.world import World

MAIN_STICKS = ("loose", "fixed")
"""The default stick kinds, main first: the paper's sticks lay loose on the
carpet, rearranged between runs; welded (fixed) ones are the sensitivity row."""

__all__ = ["PAPER_TABLE1", "TerrainConfig", "cross_field", "run_terrain"]


@dataclasses.dataclass(frozen=True)
class TerrainConfig:
    """Scale and definitions of the uneven-ground experiment.

    Attributes:
        speeds: speeds of Table 1 [mm/s], reached on flat carpet.
        trials: trials per gait, speed and stick kind (the paper: 30).
        field: the stick field (its ``loose`` is set per kind).
        sticks: stick kinds of Table 1 (:data:`zmpgait.sim.terrain.STICK_KINDS`).
        lane_half_width: half width of the absolute and the relative lane [m].
        heading_bound_deg: bound of the heading rule [deg].
        start_yaw_deg, start_joint_deg: seeded start perturbation.
        diameters: stick diameters of the diameter sweep [mm] (empty: none).
        diameter_speed: speed of the sweep [mm/s].
        diameter_trials: trials per gait and diameter.
        sparse_to_dense: also run the sparse-to-dense field at every speed.
        sweep_sticks: the stick kind of the sparse-to-dense table and the
            diameter sweep.
        clearance_duration: walking time of the flat trial that measures each
            gait's swing clearance at each speed [s].
        matched_clearance: also compare the gaits at matched forearm
            clearance (:func:`~zmpgait.experiments.terrain_clearance.match_clearance`)
            on loose sticks.
        clearance_tolerance: accepted difference of the mean swing forearm
            clearances in that search [mm].
        clearance_search: most flat trials that search may walk per speed.
    """

    speeds: tuple[float, ...] = (200.0, 300.0, 400.0)
    trials: int = 30
    field: StickField = dataclasses.field(default_factory=StickField)
    sticks: tuple[str, ...] = MAIN_STICKS
    lane_half_width: float = 0.25
    heading_bound_deg: float = 20.0
    start_yaw_deg: float = 1.0
    start_joint_deg: float = 0.5
    diameters: tuple[float, ...] = (2.0, 4.0, 6.0, 8.0, 10.0)
    diameter_speed: float = 300.0
    diameter_trials: int = 10
    sparse_to_dense: bool = True
    sweep_sticks: str = "fixed"
    clearance_duration: float = 6.0
    matched_clearance: bool = False
    clearance_tolerance: float = 0.5
    clearance_search: int = 10

    def __post_init__(self) -> None:
        allowed = ", ".join(STICK_KINDS)
        if not self.sticks:
            raise ParameterError(f"terrain.sticks is empty; allowed: {allowed}")
        for kind in self.sticks:
            if kind not in STICK_KINDS:
                raise ParameterError(f"terrain.sticks: {kind!r} is not a stick kind; "
                                 f"allowed: {allowed}")
        if len(set(self.sticks)) != len(self.sticks):
            raise ParameterError(f"terrain.sticks = {self.sticks!r} names a kind twice")
        if self.sweep_sticks not in STICK_KINDS:
            raise ParameterError(f"terrain.sweep_sticks = {self.sweep_sticks!r}; "
                             f"allowed: {allowed}")
        for name, lo, hi in (("lane_half_width", 0.01, 10.0),
                             ("heading_bound_deg", 0.1, 180.0),
                             ("clearance_duration", 1.0, 60.0),
                             ("clearance_tolerance", 0.01, 10.0)):
            v = getattr(self, name)
            if not lo <= v <= hi:
                raise ParameterError(f"terrain.{name} = {v!r} is outside [{lo:g}, {hi:g}]")
        for name, least in (("trials", 1), ("diameter_trials", 0), ("clearance_search", 2)):
            if getattr(self, name) < least:
                raise ParameterError(f"terrain.{name} = {getattr(self, name)!r} must be at "
                                 f"least {least}")


def _duration(field: StickField, speed: float) -> float:
    """Walking time to reach 0.3 m past the field at ``speed``, with 40 % spare [s]."""
    return 1.4 * (field.end * 1e-3 + 0.3) / (speed * 1e-3)


def _of_kind(field: StickField, kind: str) -> StickField:
    return dataclasses.replace(field, loose=kind == "loose")


@dataclasses.dataclass(frozen=True)
class _Walked:
    """What is kept of one finished trial: its path and when it fell [s] (or None)."""

    path: TrunkPath
    fall: float | None

    @classmethod
    def of(cls, trace: Trace, mcfg: MetricsConfig) -> _Walked:
        falls = [t for t in (fall_time(trace, mcfg), trace.diverged_at) if t is not None]
        return cls(TrunkPath.of(trace), min(falls) if falls else None)

    def until_fall(self) -> TrunkPath:
        """The path up to the fall (a control's path after it fell is no reference)."""
        if self.fall is None:
            return self.path
        n = max(int(np.searchsorted(self.path.t, self.fall)), 1)
        p = self.path
        return TrunkPath(t=p.t[:n], trunk_pos=p.trunk_pos[:n], yaw=p.yaw[:n])


Controls = dict[tuple[str, TrialConfig, int], "_Walked | TrialFailure"]
"""Flat-ground controls by (gait, trial, seed): shared between calls."""


def _rule_counts(outcomes: list[dict[str, Any]], rule: str) -> dict[str, Any]:
    n = len(outcomes)
    full = sum(o["rules"][rule]["full"] for o in outcomes)
    partial = sum(o["rules"][rule]["partial"] for o in outcomes)
    low, high = wilson_interval(full, n)
    return {"full": full, "partial": partial, "rate": full / n if n else 0.0,
            "wilson95": [low, high]}


def _rate(outcomes: list[dict[str, Any]], controls: list[dict[str, Any]]) -> dict[str, Any]:
    """A row: counts under every rule (the absolute rule's also at the top), the
    flat controls' lane exits, the outcomes."""
    rules = {rule: _rule_counts(outcomes, rule) for rule in RULES}
    n = len(controls)
    full = sum(c["full"] for c in controls)
    low, high = wilson_interval(full, n)
    ctrl = {"trials": n, "full": full, "rate": full / n if n else 0.0, "wilson95": [low, high],
            "left_lane": sum(c["stopped_by"] == "left the lane" for c in controls),
            "fell": sum(c["stopped_by"] == "fell" for c in controls),
            "outcomes": controls}
    row = {"trials": len(outcomes), **rules["absolute"], "rules": rules, "controls": ctrl,
           "outcomes": outcomes}
    moved = [o["sticks_moved"] for o in outcomes if "sticks_moved" in o]
    if moved:
        row["sticks_moved_mean"] = float(np.mean(moved))
    return row


def _stick_shifts(field: StickField, seed: int, qpos: Any, robot_nq: int) -> tuple[int, float]:
    """Loose sticks that moved more than
    :data:`~zmpgait.experiments.terrain_format.MOVED_MM` by a trial's end, and
    the largest shift [mm] (horizontal, of the centre)."""
    layout = stick_layout(field, seed)
    used = layout[:, 0] != PARK_X
    end = np.asarray(qpos)[robot_nq:].reshape(-1, 7)[:, :2]
    shift = np.linalg.norm(end[used] - layout[used, :2], axis=1) * 1e3
    return int(np.sum(shift > MOVED_MM)), float(shift.max()) if shift.size else 0.0


def _outcome(seed: int, walked: _Walked | TrialFailure, control: _Walked | TrialFailure,
             field: StickField, cfg: TerrainConfig, window: float) -> dict[str, Any]:
    out: dict[str, Any] = {"seed": seed}
    if isinstance(walked, TrialFailure) or isinstance(control, TrialFailure):
        if isinstance(walked, TrialFailure):
            reason = walked.reason
        else:
            assert isinstance(control, TrialFailure)
            reason = f"no flat control: {control.reason}"
        fail = {"full": False, "partial": False, "progress": 0.0, "stopped_by": reason}
        out.update(fail)
        out["rules"] = {rule: dict(fail) for rule in RULES}
        out["lateral_from_control_m"] = out["heading_from_control_deg"] = None
        return out
    ref = control.until_fall()
    rules = {}
    for rule in RULES:
        c = crossing(walked.path, field, cfg.lane_half_width, walked.fall, rule=rule,
                     reference=ref, heading_bound_deg=cfg.heading_bound_deg, window=window)
        rules[rule] = {"full": c.full, "partial": c.partial, "progress": c.progress,
                       "stopped_by": c.stopped_by}
    lateral, heading = deviation(walked.path, ref, field, walked.fall, window)
    out.update(rules["absolute"])
    out.update(rules=rules, lateral_from_control_m=lateral, heading_from_control_deg=heading)
    return out


def _control_outcome(seed: int, control: _Walked | TrialFailure,
                     field: StickField, cfg: TerrainConfig) -> dict[str, Any]:
    """A flat control judged by the absolute lane over where the field would be."""
    if isinstance(control, TrialFailure):
        return {"seed": seed, "full": False, "progress": 0.0, "stopped_by": control.reason,
                "max_abs_y_m": None}
    c = crossing(control.path, field, cfg.lane_half_width, control.fall)
    return {"seed": seed, "full": c.full, "progress": c.progress, "stopped_by": c.stopped_by,
            "max_abs_y_m": float(np.max(np.abs(control.path.trunk_pos[:, 1])))}


def cross_field(sim: Simulator, gait: GaitParams, field: StickField, speed: float,
                trials: int, cfg: TerrainConfig, seed0: int = 1, *,
                controls: Controls | None = None) -> dict[str, Any]:
    """``trials`` crossings of fields drawn from seeds ``seed0 ...``, each with
    its flat-ground control; counts and rates under every rule.

    Args:
        sim: a simulator whose model has ``field``'s sizes (stick count and kind).
        gait: the gait, at its matched command.
        field: the stick field (fixed or loose).
        speed: the target speed [mm/s] (sets the trial's duration).
        trials: number of trials.
        cfg: rules and start perturbation.
        seed0: first seed (layout, start perturbation, camera noise).
        controls: flat-ground controls from earlier calls, by (gait, trial,
            seed); those missing run in this call's batch and are added.
    """
    controls = {} if controls is None else controls
    trial = TrialConfig(duration=_duration(field, speed), start_yaw_deg=cfg.start_yaw_deg,
                        start_joint_deg=cfg.start_joint_deg)
    seeds = [seed0 + k for k in range(trials)]
    gait_key = json.dumps(gait.to_dict(), sort_keys=True)
    todo = [s for s in seeds if (gait_key, trial, s) not in controls]
    base = World(sticks=field)
    flat = dataclasses.replace(base, sticks_parked=True)
    worlds = ([dataclasses.replace(base, terrain_seed=s) for s in seeds]
              + [flat] * len(todo))
    mcfg = MetricsConfig(cop_support=False)
    planners = [make_planner(gait, sim.robot) for _ in worlds]
    ends: list[Any] = [None] * len(worlds)
    walked = sim.run(planners, trial, seeds + todo, post=lambda _i, tr: _Walked.of(tr, mcfg),
                     worlds=worlds, last_qpos=ends if field.loose else None)
    for k, s in enumerate(todo):
        controls[(gait_key, trial, s)] = walked[trials + k]
    window = gait.timing.period
    outcomes, judged = [], []
    for k, s in enumerate(seeds):
        control = controls[(gait_key, trial, s)]
        o = _outcome(s, walked[k], control, field, cfg, window)
        if field.loose and ends[k] is not None:
            o["sticks_moved"], o["stick_max_shift_mm"] = _stick_shifts(field, s, ends[k],
                                                                       sim.robot_nq)
        outcomes.append(o)
        judged.append(_control_outcome(s, control, field, cfg))
    return _rate(outcomes, judged)


def _match(flat: Simulator, gaits: dict[str, GaitParams], speed: float) -> dict[str, Any]:
    """Every gait at ``speed`` on flat carpet, at one period where possible
    (:func:`~zmpgait.experiments.psd.match_pair`); a gait that cannot reach
    the speed at all is left out, ``why`` says why."""
    try:
        return {**match_pair(flat, gaits, speed), "why": {}}
    except ParameterError:
        pass
    found, why = {}, {}
    for name, g in gaits.items():
        try:
            found[name] = match_speed(flat, g, speed)
        except ParameterError as exc:
            why[name] = str(exc)
    note = "at its own period; " + "; ".join(f"{n} cannot reach {speed:.0f} mm/s"
                                             for n in why)
    return {"cadence": "own", "period_s": None, "note": note, "gaits": found, "why": why}


def _kind_order(kind: str) -> int:
    return MAIN_STICKS.index(kind) if kind in MAIN_STICKS else len(MAIN_STICKS)


def run_terrain(gaits: dict[str, GaitParams], cfg: TerrainConfig,
                out: str | Path) -> dict[str, Any]:
    """Every table and the diameter sweep; writes terrain.json, terrain.md, the figure.

    Table 1's rows come main kind first (loose, then fixed:
    :data:`~zmpgait.experiments.terrain_format.ROLE`); each gait's swing
    clearance on flat carpet per speed beside them (``clearance``), and with
    ``cfg.matched_clearance`` the loose-stick rows of the pair at matched forearm
    clearance (``matched_clearance``).
    """
    from zmpgait.experiments.figures import plot_terrain_diameter
    from zmpgait.io.progress import bar

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    field = cfg.field
    sweeps = cfg.sparse_to_dense or bool(cfg.diameters)
    sticks = sorted(cfg.sticks, key=_kind_order)
    matching = cfg.matched_clearance and len(gaits) == 2
    kinds = [k for k in STICK_KINDS if k in sticks or (sweeps and k == cfg.sweep_sticks)
             or (matching and k == "loose")]
    result: dict[str, Any] = {"config": dataclasses.asdict(cfg), "paper_table1": PAPER_TABLE1,
                              "gaits": {}}
    per_gait = (len(cfg.speeds) * (len(sticks) + cfg.sparse_to_dense)
                + len(cfg.diameters))
    with contextlib.ExitStack() as stack:
        pbar = stack.enter_context(bar(len(gaits) * per_gait + matching * len(cfg.speeds),
                                       f"terrain ({out.name})", unit="field"))

        def cross(*args: Any, **kw: Any) -> dict[str, Any]:
            row = cross_field(*args, **kw)
            pbar.update()
            return row

        flat = stack.enter_context(Simulator(nthread=None))
        rough = {k: stack.enter_context(Simulator(world=World(sticks=_of_kind(field, k))))
                 for k in kinds}
        all_speeds = sorted({*cfg.speeds, *([cfg.diameter_speed] if cfg.diameters else [])})
        matched = {speed: _match(flat, gaits, speed) for speed in all_speeds}
        clear: dict[float, dict[str, dict[str, Any]]] = {}
        for speed in cfg.speeds:
            clear[speed] = {}
            for name, (g, _, _) in matched[speed]["gaits"].items():
                try:
                    clear[speed][name] = flat_clearance(flat, g, cfg.clearance_duration)
                except ParameterError as exc:
                    clear[speed][name] = {"failed": str(exc)}
        controls: dict[str, Controls] = {name: {} for name in gaits}
        for name, gait in gaits.items():
            rows, sparse_rows, diam_rows = [], [], []
            for kind in sticks:
                for speed in cfg.speeds:
                    pair = matched[speed]
                    how = {"cadence": pair["cadence"], "period_s": pair["period_s"],
                           "note": pair["note"]}
                    if name not in pair["gaits"]:
                        rows.append({"speed_mm_s": speed, "sticks": kind, "role": ROLE[kind],
                                     "unreachable": pair["why"][name], **how})
                        continue
                    g, measured, history = pair["gaits"][name]
                    rows.append({"speed_mm_s": speed, "sticks": kind, "role": ROLE[kind],
                                 "measured_on_flat_mm_s": measured, "search": history,
                                 "period_s_walked": g.timing.period, **how,
                                 **cross(rough[kind], g, _of_kind(field, kind), speed,
                                         cfg.trials, cfg, controls=controls[name])})
            for speed in cfg.speeds:
                if cfg.sparse_to_dense and name in matched[speed]["gaits"]:
                    g = matched[speed]["gaits"][name][0]
                    sparse = dataclasses.replace(_of_kind(field, cfg.sweep_sticks),
                                                 mode="sparse-to-dense")
                    sparse_rows.append({"speed_mm_s": speed, "sticks": cfg.sweep_sticks,
                                        **cross(rough[cfg.sweep_sticks], g, sparse,
                                                speed, cfg.trials, cfg,
                                                controls=controls[name])})
            sweep_at = matched.get(cfg.diameter_speed, {"gaits": {}})["gaits"].get(name)
            for d in cfg.diameters if sweep_at is not None else ():
                f_d = dataclasses.replace(_of_kind(field, cfg.sweep_sticks), diameter=d)
                diam_rows.append({"diameter_mm": d, "sticks": cfg.sweep_sticks, **cross(
                    rough[cfg.sweep_sticks], sweep_at[0], f_d,
                    cfg.diameter_speed, cfg.diameter_trials, cfg, controls=controls[name])})
            result["gaits"][name] = {
                "gait": gait.to_dict(), "table1": rows, "sparse_to_dense": sparse_rows,
                "diameters": diam_rows,
                "clearance": [{"speed_mm_s": sp, **clear[sp][name]} for sp in cfg.speeds
                              if name in clear[sp]],
                "matched_clearance": []}
        if matching:
            result["matched_clearance"] = _matched_rows(
                result, matched, clear, cfg, flat, rough["loose"], cross, controls)
    write_json(out / "terrain.json", result)
    write_text(out / "terrain.md", format_tables(result))
    if cfg.diameters:
        plot_terrain_diameter(out / "terrain.json", out / "terrain_diameter.png")
    return result


def _matched_rows(result: dict[str, Any], matched: dict[float, dict[str, Any]],
                  clear: dict[float, dict[str, dict[str, Any]]], cfg: TerrainConfig,
                  flat: Simulator, loose: Simulator, cross: Any,
                  controls: dict[str, Controls]) -> list[dict[str, Any]]:
    """Per speed, :func:`~zmpgait.experiments.terrain_clearance.match_clearance`
    on the pair and the loose-stick rows of both at the found lifts (a gait left
    as it was reuses its loose row)."""
    field = _of_kind(cfg.field, "loose")
    summary = []
    for speed in cfg.speeds:
        pair = matched[speed]
        if len(pair["gaits"]) != 2 or any("failed" in c for c in clear[speed].values()):
            summary.append({"speed_mm_s": speed, "skipped": "a gait cannot walk this speed "
                            "on flat carpet"})
            continue
        m = match_clearance(flat, {n: v[0] for n, v in pair["gaits"].items()},
                            cfg.clearance_tolerance, cfg.clearance_search,
                            cfg.clearance_duration, measured=clear[speed])
        lifts = m["front_lift_mm"]
        summary.append({"speed_mm_s": speed, **{k: v for k, v in m.items() if k != "gaits"}})
        for name, g in m["gaits"].items():
            own = next((r for r in result["gaits"][name]["table1"]
                        if r["speed_mm_s"] == speed and r["sticks"] == "loose"
                        and "unreachable" not in r), None)
            base = {"speed_mm_s": speed, "sticks": "loose", "role": "matched clearance",
                    "front_lift_mm": lifts, "raised": name == m["raised"],
                    "forearm_mean_mm": (m["clearance"] if name == m["raised"]
                                        else clear[speed][name])["forearm"]["mean_mm"],
                    "cadence": pair["cadence"], "period_s": pair["period_s"],
                    "period_s_walked": g.timing.period}
            if name != m["raised"] and own is not None:
                row = {**{k: own[k] for k in own if k not in base}, **base}
            else:
                walked = (m["clearance"]["measured_mm_s"] if name == m["raised"]
                          else pair["gaits"][name][1])
                row = {**base, "measured_on_flat_mm_s": walked,
                       **cross(loose, g, field, speed, cfg.trials, cfg,
                               controls=controls[name])}
            result["gaits"][name]["matched_clearance"].append(row)
    return summary
