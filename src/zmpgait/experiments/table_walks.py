"""Every rUNSWift table simulated: each row's walk built as the team's engine walked it.

:mod:`zmpgait.gait.tables` holds what the real robots did; this module walks the
same commands on the model and compares, table by table, point by point and
peak by peak. A row's walk is built where this project has the walk engine's
parameters and knows what its raw command means
(:data:`BUILDERS`):

- the Normal walk forward, sideways and turning (``NormalWalk.cc``: fc, sc,
  tc, each paw's half stroke in mm; a stroke of ``4 c`` per cycle; a turn
  stroke along each paw's turning direction, as the calibration set's turn);
- the Skelliptical walks, PG22, PG31 and FastForward (``SkellipticalWalk.cc``,
  its raw command mode: the stride ``L`` in cm forward, backward or to the
  side, the turn ``θ`` in degrees; the paw moves ``2 L / T`` on the ground,
  so the body advances ``2 L`` or turns ``2 θ`` per cycle; the forearms and
  the hind toes stand on the ground, as ``bUseGroundPoints`` has it in that
  mode). At their smaller commands the real tables come within 0.6-1.3 of
  that kinematic stroke in every direction, a check of the reading, not a fit.

The grab turn (PG 25, the ball held under the chin) is listed without
simulated points, and says why. Each point is one trial on the carpet, measured as the
calibration set's walks are (:func:`zmpgait.experiments.calibrate.figure`):
the path speed forward and backward, the speed to the side, the turn rate,
each a magnitude in the table's direction; NaN where the model fell.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial

from zmpgait.errors import ParameterError
from zmpgait.gait.calibration_set import neutral_radius_mm
from zmpgait.gait.params import GaitParams
from zmpgait.gait.planners import make_planner
from zmpgait.gait.published import (
    runswift_fastforward_raw,
    runswift_normal_raw,
    runswift_pg22_raw,
    runswift_pg31_raw,
)
from zmpgait.gait.tables import Table, tables
from zmpgait.measure.metrics import MetricsConfig, measure
from zmpgait.sim.calibration import variant_of
from zmpgait.sim.trial import Simulator, TrialConfig, TrialFailure

QUANTITY = {"forward": ("path_speed_mm_s", 1.0), "backward": ("path_speed_mm_s", 1.0),
            "left": ("lateral_speed_mm_s", 1.0), "right": ("lateral_speed_mm_s", -1.0),
            "turn-ccw": ("turn_rate_deg_s", 1.0), "turn-cw": ("turn_rate_deg_s", -1.0)}
"""Per direction, the metric a table's speed is compared with and its sign."""


def _normal(direction: str) -> Callable[[float], GaitParams]:
    def make(c: float) -> GaitParams:
        if direction == "forward":
            return runswift_normal_raw(c)
        base = runswift_normal_raw(0.0, name=f"runswift-normal-{direction}-{abs(c):g}")
        if direction in ("left", "right"):  # the right tables store magnitudes
            return base.replace(**{"locus.side_step": 4 * abs(c) * QUANTITY[direction][1]})
        turn = math.degrees(4 * abs(c) / neutral_radius_mm())
        return base.replace(**{"locus.turn_step": turn * QUANTITY[direction][1]})
    return make


def _skelliptical(make: Callable[[float], GaitParams], direction: str
                  ) -> Callable[[float], GaitParams]:
    """A Skelliptical walk at a raw command: the stride ``L`` [cm] forward or
    backward, to the left or right, or the turn ``θ`` [deg], each ``2 L`` or
    ``2 θ`` per cycle, in the table's direction whatever the command's sign
    (the files write right, clockwise and backward commands negative, but
    544b's commented right rows drop the sign)."""
    sign = -1.0 if direction in ("backward", "right", "turn-cw") else 1.0

    def build(c: float) -> GaitParams:
        c = sign * abs(c)
        if direction in ("forward", "backward"):
            return make(10 * c)
        base = make(0.0)
        if direction in ("left", "right"):
            return base.replace(**{"locus.side_step": 2 * 10 * c})
        return base.replace(**{"locus.turn_step": 2 * c})
    return build


_SKELLIPTICAL = {"pg22": runswift_pg22_raw, "pg31": runswift_pg31_raw,
                 "fastforward": runswift_fastforward_raw}
BUILDERS: dict[tuple[str, str], Callable[[float], GaitParams]] = {
    **{("normal", d): _normal(d) for d in ("forward", "left", "right", "turn-ccw", "turn-cw")},
    **{(w, d): _skelliptical(make, d) for w, make in _SKELLIPTICAL.items()
       for d in ("forward", "backward", "left", "right", "turn-ccw", "turn-cw")},
}
"""(walk, direction) -> the gait at a raw command of that table."""

NOT_BUILT = {
    "normal-grab": "the grab turn's walk (PG 25, the ball held) is not built",
}


@dataclass(frozen=True)
class TablePoint:
    """One row: its command, the robot's figure, the model's (NaN: fell or not
    walked), whether the team commented it out, and the model's force-weighted
    fore-aft slip of the loaded contacts there (``skid_mm_s``,
    :mod:`zmpgait.measure.stroke`: a row the model walks by skidding)."""

    command: float
    published: float
    simulated: float
    commented: bool
    skid_mm_s: float = math.nan


@dataclass(frozen=True)
class TableResult:
    """One table, published and simulated (NaN where the model fell, and every
    point of a table whose walk is not built, ``note`` saying why)."""

    table: Table
    points: tuple[TablePoint, ...]
    note: str = ""

    def as_dict(self) -> dict[str, object]:
        t = self.table
        sim = [p for p in self.points if math.isfinite(p.simulated)]
        peak_sim = max(sim, key=lambda p: p.simulated) if sim else None
        worst = max((abs(p.simulated / p.published - 1) for p in sim if p.published > 0),
                    default=math.nan)
        return {
            "robot": t.robot, "file": t.file, "walk": t.walk, "direction": t.direction,
            "role": t.role, "unit": t.unit, "note": self.note,
            "points": [{"command": p.command, "published": p.published,
                        "simulated": None if math.isnan(p.simulated) else p.simulated,
                        "commented": p.commented,
                        "skid_mm_s": None if math.isnan(p.skid_mm_s) else p.skid_mm_s}
                       for p in self.points],
            "peak_command_published": t.peak.command, "peak_published": t.peak.speed,
            "fall_published": t.fall,
            "peak_command_simulated": None if peak_sim is None else peak_sim.command,
            "peak_simulated": None if peak_sim is None else peak_sim.simulated,
            "largest_error": None if math.isnan(worst) else worst,
        }


def builder_of(table: Table) -> Callable[[float], GaitParams] | None:
    return BUILDERS.get((table.walk, table.direction))


def simulate_tables(values: Mapping[str, float] | None = None,
                    selected: Sequence[Table] | None = None, duration: float = 6.0,
                    nthread: int | None = None) -> list[TableResult]:
    """Every table (default: all) at the constants ``values`` (default: the
    model's own), one trial per row."""
    robot, world = variant_of(values or {})
    chosen = list(selected if selected is not None else tables())
    jobs = []  # (table index, row, its gait, or None where the model cannot command it)
    for i, t in enumerate(chosen):
        make = builder_of(t)
        for p in t.points if make is not None else ():
            try:
                jobs.append((i, p, make(p.command)))
            except ParameterError:  # beyond a locus bound: not walked
                jobs.append((i, p, None))
    cfg = TrialConfig(duration=duration)
    with Simulator(robot=robot, world=world, nthread=nthread) as sim:
        walked = [j for j in jobs if j[2] is not None]
        traces = dict(zip((id(j) for j in walked),
                          sim.run([partial(make_planner, g, sim.robot)  # infeasible: a
                                   for _, _, g in walked], cfg),  # failure, not a crash
                          strict=True))
        done: dict[int, list[TablePoint]] = {}
        for job in jobs:
            i, p, g = job
            tr = traces.get(id(job))
            v = skid = math.nan
            if g is not None and not isinstance(tr, TrialFailure):
                m = measure(tr, g.timing.period, MetricsConfig(cop_support=False), sim.robot)
                if not (m.fell or m.diverged):
                    name, sign = QUANTITY[chosen[i].direction]
                    v = sign * float(getattr(m, name))
                    skid = float(m.stroke.skid_mm_s)
            done.setdefault(i, []).append(TablePoint(p.command, p.speed, v, p.commented, skid))
    return [TableResult(t, tuple(done[i]) if i in done else tuple(
                            TablePoint(p.command, p.speed, math.nan, p.commented)
                            for p in t.points),
                        "" if builder_of(t) else NOT_BUILT.get(t.walk, "not built"))
            for i, t in enumerate(chosen)]
