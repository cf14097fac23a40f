"""Uneven ground: a field of sticks lying across the path (PAPER.md section 5 item 7).

The sticks are cylinders on the carpet, their axis across the walking
direction (+x) turned by a random yaw, with diameter, length, spacing and
yaw drawn from a seed per trial. In ``sparse-to-dense`` mode the spacing
shrinks linearly from twice to half its mean along the field.

Every layout has exactly ``max_sticks`` geoms (unused ones are parked far off
the path), so that the models of all trials have the same sizes and run in one
``mujoco.rollout`` batch.

Success (PAPER.md Table 1): *full* when the body crosses the whole section
without falling or leaving the lane, *partial* when it gets at least half way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.stats import binomtest

from zmpgait.sim.trace import Trace

MODES = ("uniform", "sparse-to-dense")
PARK_X = -50.0  # [m] where unused sticks lie, far behind the start


@dataclass(frozen=True)
class StickField:
    """Parameters of a stick field (lengths in mm, angles in degrees).

    Attributes:
        diameter: mean stick diameter [mm].
        diameter_jitter: relative spread of the diameter (uniform ±).
        length: stick length [mm].
        spacing: mean centre-to-centre distance along x [mm].
        spacing_jitter: relative spread of each gap (uniform ±).
        yaw: largest turn of a stick away from square to the path [deg].
        lateral: largest sideways offset of a stick's centre [mm].
        start: x where the field begins [mm].
        extent: length of the field along x [mm].
        mode: ``uniform`` or ``sparse-to-dense``.
        max_sticks: geoms per layout (must exceed the sticks that fit).
    """

    diameter: float = 6.0
    diameter_jitter: float = 0.2
    length: float = 300.0
    spacing: float = 120.0
    spacing_jitter: float = 0.3
    yaw: float = 15.0
    lateral: float = 40.0
    start: float = 600.0
    extent: float = 1500.0
    mode: str = "uniform"
    max_sticks: int = 64

    def __post_init__(self) -> None:
        checks = (("diameter", 1.0, 60.0), ("diameter_jitter", 0.0, 0.9),
                  ("length", 20.0, 2000.0), ("spacing", 20.0, 2000.0),
                  ("spacing_jitter", 0.0, 0.9), ("yaw", 0.0, 90.0), ("lateral", 0.0, 1000.0),
                  ("start", 0.0, 20_000.0), ("extent", 10.0, 50_000.0))
        for name, lo, hi in checks:
            v = getattr(self, name)
            if not isinstance(v, int | float) or not lo <= v <= hi:
                raise ValueError(f"sticks.{name} = {v!r} is outside [{lo:g}, {hi:g}]")
        if self.mode not in MODES:
            raise ValueError(f"sticks.mode = {self.mode!r}; allowed: {', '.join(MODES)}")
        need = self.extent / (0.5 * self.spacing * (1 - self.spacing_jitter)) + 1
        if self.max_sticks < need:
            raise ValueError(f"sticks.max_sticks = {self.max_sticks} is too few: the field "
                             f"can hold up to {math.ceil(need)}")

    @property
    def end(self) -> float:
        """x where the field ends [mm]."""
        return self.start + self.extent


def stick_layout(field: StickField, seed: int) -> NDArray[np.float64]:
    """Sticks of one trial: ``(max_sticks, 5)`` rows of x, y, yaw [m, m, rad],
    radius, half-length [m]; unused rows are parked at ``PARK_X``."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x571C]))
    out = np.zeros((field.max_sticks, 5))
    out[:, 0] = PARK_X
    out[:, 3] = 0.5 * field.diameter * 1e-3
    out[:, 4] = 0.5 * field.length * 1e-3
    x = field.start + 0.5 * field.spacing * rng.uniform(0.0, 1.0)
    k = 0
    while x < field.end and k < field.max_sticks:
        out[k, 0] = x * 1e-3
        out[k, 1] = rng.uniform(-field.lateral, field.lateral) * 1e-3
        out[k, 2] = math.radians(rng.uniform(-field.yaw, field.yaw))
        out[k, 3] = 0.5e-3 * field.diameter * (1 + rng.uniform(-1, 1) * field.diameter_jitter)
        gap = field.spacing * (1 + rng.uniform(-1, 1) * field.spacing_jitter)
        if field.mode == "sparse-to-dense":
            gap *= 2.0 - 1.5 * (x - field.start) / field.extent  # 2x down to 0.5x
        x += gap
        k += 1
    return out


@dataclass(frozen=True)
class Crossing:
    """How far a trial got over the stick field.

    Attributes:
        progress: share of the section crossed before any fall or lane exit, [0, 1].
        full: crossed it all; partial: at least half (and not full).
        stopped_by: ``fell``, ``left the lane``, ``time`` or ``""`` (crossed).
    """

    progress: float
    full: bool
    partial: bool
    stopped_by: str


def crossing(trace: Trace, field: StickField, lane_half_width: float = 0.25,
             fall_time: float | None = None) -> Crossing:
    """Classify a trial over ``field`` (lane: |y| <= ``lane_half_width`` [m])."""
    x, y = trace.trunk_pos[:, 0], trace.trunk_pos[:, 1]
    out_of_lane = np.flatnonzero(np.abs(y) > lane_half_width)
    stops = {"time": len(x)}
    if out_of_lane.size:
        stops["left the lane"] = int(out_of_lane[0])
    if fall_time is not None:
        stops["fell"] = int(np.searchsorted(trace.t, fall_time))
    reason, stop = min(stops.items(), key=lambda kv: kv[1])
    start, end = field.start * 1e-3, field.end * 1e-3
    x_max = float(np.max(x[:max(stop, 1)]))
    progress = float(np.clip((x_max - start) / (end - start), 0.0, 1.0))
    full = progress >= 1.0
    return Crossing(progress=progress, full=full, partial=(not full) and progress >= 0.5,
                    stopped_by="" if full else reason)


def wilson_interval(successes: int, trials: int, confidence: float = 0.95
                    ) -> tuple[float, float]:
    """Wilson score interval of a success rate (scipy's binomial test)."""
    if trials == 0:
        return (0.0, 1.0)
    ci = binomtest(successes, trials).proportion_ci(confidence_level=confidence,
                                                    method="wilson")
    return float(ci.low), float(ci.high)
