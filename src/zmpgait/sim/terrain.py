"""Uneven ground: a field of sticks lying across the path (docs/method.md section 5 item 7).

The sticks are cylinders on the carpet, their axis across the walking
direction (+x) turned by a random yaw, with diameter, length, spacing and
yaw drawn from a seed per trial. In ``sparse-to-dense`` mode the spacing
shrinks linearly from twice to half its mean along the field. They are
*fixed* (part of the floor) or *loose* (free bodies of wood that roll and
slide when stepped on, :attr:`StickField.loose`).

Every layout has exactly ``max_sticks`` sticks (unused ones are parked far off
the path), so that the models of all trials have the same sizes and run in one
``mujoco.rollout`` batch; a layout with every stick parked is flat carpet in a
model of those sizes, the trials' flat-ground control.

Success (docs/method.md section 4.3, Table 1): *full* when the body crosses the whole section
without falling or leaving the lane, *partial* when it gets at least half way.
The lane is judged by one of :data:`RULES` (:func:`crossing`):

- ``absolute``: |y| <= half width, the paper's lane around the start line;
- ``relative``: within ± half width of the same gait's own path on flat
  carpet (same seed, same start), at the same x: the sticks' effect alone,
  not the gait's own drift;
- ``heading``: the heading change over the field, less the flat path's over
  the same stretch, stays within a bound.

A fall ends a trial under every rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from zmpgait.errors import ParameterError
from zmpgait.sim.trace import Trace

MODES = ("uniform", "sparse-to-dense")
STICK_KINDS = ("fixed", "loose")
"""Fixed sticks are part of the floor; loose ones are free bodies."""
RULES = ("absolute", "relative", "heading")
"""Lane rules of :func:`crossing`."""
PARK_X = -50.0  # [m] where unused sticks lie, far behind the start
PARK_Z = 1.0  # [m] height at which unused loose sticks float (gravity compensated)
WOOD_DENSITY = 500.0
"""[kg/m³] a softwood dowel (pine, spruce). The USDA Forest Products
Laboratory's *Wood Handbook* (FPL-GTR-190, 2010, ch. 5) gives specific
gravities of about 0.35-0.51 for the common pines and spruces (ovendry
weight, volume at 12 % moisture), i.e. about 400-570 kg/m³ air-dry; 500 is
assumed, not measured: the paper does not say what its sticks were."""
WOOD_ON_CARPET = 0.5
"""Sliding friction of a wooden stick on the carpet. Not measured, assumed:
wood on textiles is usually quoted at 0.3-0.6; 0.5 is the middle, lower than
the rubber paw pad on carpet (0.9, :class:`zmpgait.sim.world.World`)."""
WOOD_ROLLING = 0.0005
"""[m] rolling friction of a stick on the carpet (MuJoCo's lever arm: torque =
this x normal force), as if the stick settles half a millimetre into the
pile. Assumed, not measured: with it a 6 mm stick set rolling at 0.3 m/s
stops within about 4 cm (deceleration (2/3) g x 0.5 mm / 3 mm); without it a stick
would roll on over the carpet indefinitely (MuJoCo has no other rolling loss)."""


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
        max_sticks: sticks per layout (must exceed the sticks that fit; a
            loose stick costs a free body whether used or parked).
        loose: free bodies (roll and slide when stepped on, mass from
            ``density``) instead of sticks fixed to the floor.
        density: wood density of loose sticks [kg/m³] (:data:`WOOD_DENSITY`).
        carpet_friction: sliding friction of a loose stick on the carpet
            (:data:`WOOD_ON_CARPET`); the paws and casing meet a stick with
            the same friction as fixed sticks (the world's).
        carpet_rolling: rolling friction of a loose stick on the carpet [m]
            (:data:`WOOD_ROLLING`).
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
    max_sticks: int = 40  # the default field holds up to 37
    loose: bool = False
    density: float = WOOD_DENSITY
    carpet_friction: float = WOOD_ON_CARPET
    carpet_rolling: float = WOOD_ROLLING

    def __post_init__(self) -> None:
        checks = (("diameter", 1.0, 60.0), ("diameter_jitter", 0.0, 0.9),
                  ("length", 20.0, 2000.0), ("spacing", 20.0, 2000.0),
                  ("spacing_jitter", 0.0, 0.9), ("yaw", 0.0, 90.0), ("lateral", 0.0, 1000.0),
                  ("start", 0.0, 20_000.0), ("extent", 10.0, 50_000.0),
                  ("density", 100.0, 2000.0), ("carpet_friction", 0.05, 3.0),
                  ("carpet_rolling", 0.0, 0.01))
        for name, lo, hi in checks:
            v = getattr(self, name)
            if not isinstance(v, int | float) or not lo <= v <= hi:
                raise ParameterError(f"sticks.{name} = {v!r} is outside [{lo:g}, {hi:g}]")
        if self.mode not in MODES:
            raise ParameterError(f"sticks.mode = {self.mode!r}; allowed: {', '.join(MODES)}")
        if not isinstance(self.loose, bool):
            raise ParameterError(f"sticks.loose = {self.loose!r}; allowed: True, False")
        need = self.extent / (0.5 * self.spacing * (1 - self.spacing_jitter)) + 1
        if self.max_sticks < need:
            raise ParameterError(f"sticks.max_sticks = {self.max_sticks} is too few: the field "
                             f"can hold up to {math.ceil(need)}")

    @property
    def end(self) -> float:
        """x where the field ends [mm]."""
        return self.start + self.extent

    @property
    def kind(self) -> str:
        """``loose`` or ``fixed`` (:data:`STICK_KINDS`)."""
        return "loose" if self.loose else "fixed"


def stick_layout(field: StickField, seed: int, parked: bool = False) -> NDArray[np.float64]:
    """Sticks of one trial: ``(max_sticks, 5)`` rows of x, y, yaw [m, m, rad],
    radius, half-length [m]; unused rows are parked at ``PARK_X`` (with
    ``parked``, every row: flat carpet, the same for every seed)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x571C]))
    out = np.zeros((field.max_sticks, 5))
    out[:, 0] = PARK_X
    out[:, 3] = 0.5 * field.diameter * 1e-3
    out[:, 4] = 0.5 * field.length * 1e-3
    if parked:
        return out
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
class TrunkPath:
    """What the crossing rules read of a trial: its body path on the ground.

    Attributes:
        t: frame times [s], ``(n,)``.
        trunk_pos: body origin, world frame [m], ``(n, 3)``.
        yaw: body heading [rad], ``(n,)``.
    """

    t: NDArray
    trunk_pos: NDArray
    yaw: NDArray

    @classmethod
    def of(cls, trace: Trace | TrunkPath) -> TrunkPath:
        """The path of a trace (copies: a small record to keep instead of the trace)."""
        if isinstance(trace, TrunkPath):
            return trace
        return cls(t=np.array(trace.t), trunk_pos=np.array(trace.trunk_pos),
                   yaw=np.array(trace.yaw))


@dataclass(frozen=True)
class Crossing:
    """How far a trial got over the stick field.

    Attributes:
        progress: share of the section crossed before any fall or lane exit, [0, 1].
        full: crossed it all; partial: at least half (and not full).
        stopped_by: ``fell``, ``left the lane``, ``turned`` (heading rule),
            ``time`` or ``""`` (crossed).
    """

    progress: float
    full: bool
    partial: bool
    stopped_by: str


def _smoothed_yaw(path: TrunkPath, window: float | None) -> NDArray:
    """Unwrapped heading, averaged over ``window`` [s] centred on each frame
    (one gait period removes the stride's own yaw swing); None: as recorded."""
    yaw = np.unwrap(path.yaw)
    if not window or len(yaw) < 2:
        return yaw
    dt = float(np.median(np.diff(path.t)))
    h = max(round(0.5 * window / dt), 0)
    c = np.concatenate([[0.0], np.cumsum(yaw)])
    i = np.arange(len(yaw))
    lo, hi = np.clip(i - h, 0, len(yaw)), np.clip(i + h + 1, 0, len(yaw))
    return (c[hi] - c[lo]) / (hi - lo)


def _along_x(path: TrunkPath, values: NDArray, x: NDArray) -> NDArray:
    """``values`` of ``path`` at the positions ``x`` [m], looked up by how far
    along it is: the path's running maximum of x (monotone), linearly
    interpolated, held at its ends."""
    xr = np.maximum.accumulate(path.trunk_pos[:, 0])
    keep = np.concatenate([[True], np.diff(xr) > 0])
    return np.interp(x, xr[keep], values[keep])


@dataclass(frozen=True)
class Offsets:
    """A trial's path against its flat-ground control's, frame by frame.

    Attributes:
        lateral: y less the control's y at the same x [m], ``(n,)``.
        heading: heading change since entering the field less the control's
            over the same stretch of x [rad], ``(n,)`` (0 before the field).
        entered: first frame at or past the field's start (n if never).
        left: first frame at or past the field's end (n if never).
    """

    lateral: NDArray
    heading: NDArray
    entered: int
    left: int


def offsets(trace: Trace | TrunkPath, reference: Trace | TrunkPath, field: StickField,
            window: float | None = None) -> Offsets:
    """Lateral and heading offsets of ``trace`` from ``reference`` (its flat
    control), compared at the same x; headings averaged over ``window`` [s]."""
    p, r = TrunkPath.of(trace), TrunkPath.of(reference)
    x, y = p.trunk_pos[:, 0], p.trunk_pos[:, 1]
    lateral = y - _along_x(r, r.trunk_pos[:, 1], x)
    n = len(x)
    past_start = np.flatnonzero(x >= field.start * 1e-3)
    past_end = np.flatnonzero(x >= field.end * 1e-3)
    entered = int(past_start[0]) if past_start.size else n
    left = int(past_end[0]) if past_end.size else n
    heading = np.zeros(n)
    if entered < n:
        yaw, yaw_ref = _smoothed_yaw(p, window), _smoothed_yaw(r, window)
        ref_at = _along_x(r, yaw_ref, x)
        own = yaw - yaw[entered]
        ref = ref_at - _along_x(r, yaw_ref, np.array([x[entered]]))[0]
        heading[entered:] = (own - ref)[entered:]
    return Offsets(lateral=lateral, heading=heading, entered=entered, left=left)


def crossing(trace: Trace | TrunkPath, field: StickField, lane_half_width: float = 0.25,
             fall_time: float | None = None, *, rule: str = "absolute",
             reference: Trace | TrunkPath | None = None, heading_bound_deg: float = 20.0,
             window: float | None = None) -> Crossing:
    """Classify a trial over ``field`` by one of :data:`RULES`.

    Args:
        trace: the trial (or its :class:`TrunkPath`).
        field: the stick field it walked over.
        lane_half_width: half width of the lane [m].
        fall_time: when it fell [s], or None.
        rule: ``absolute`` (|y| <= ``lane_half_width``), ``relative``
            (|y - y_control(x)| <= ``lane_half_width``) or ``heading``
            (heading change over the field less the control's within
            ``heading_bound_deg``).
        reference: the flat-ground control (needed by ``relative`` and ``heading``).
        heading_bound_deg: the heading rule's bound [deg].
        window: heading averaging window [s] (:func:`offsets`).
    """
    if rule not in RULES:
        raise ParameterError(f"crossing rule = {rule!r}; allowed: {', '.join(RULES)}")
    if rule != "absolute" and reference is None:
        raise ParameterError(f"crossing rule {rule!r} needs the flat-ground control path")
    path = TrunkPath.of(trace)
    x, y = path.trunk_pos[:, 0], path.trunk_pos[:, 1]
    stops = {"time": len(x)}
    if rule == "absolute":
        out = np.flatnonzero(np.abs(y) > lane_half_width)
        reason = "left the lane"
    else:
        assert reference is not None
        off = offsets(path, reference, field, window)
        if rule == "relative":
            out, reason = np.flatnonzero(np.abs(off.lateral) > lane_half_width), "left the lane"
        else:
            out = np.flatnonzero(np.abs(off.heading) > math.radians(heading_bound_deg))
            reason = "turned"
    if out.size:
        stops[reason] = int(out[0])
    if fall_time is not None:
        stops["fell"] = int(np.searchsorted(path.t, fall_time))
    reason, stop = min(stops.items(), key=lambda kv: kv[1])
    start, end = field.start * 1e-3, field.end * 1e-3
    x_max = float(np.max(x[:max(stop, 1)]))
    progress = float(np.clip((x_max - start) / (end - start), 0.0, 1.0))
    full = progress >= 1.0
    return Crossing(progress=progress, full=full, partial=(not full) and progress >= 0.5,
                    stopped_by="" if full else reason)


def deviation(trace: Trace | TrunkPath, reference: Trace | TrunkPath, field: StickField,
              fall_time: float | None = None, window: float | None = None
              ) -> tuple[float, float]:
    """How far a trial strayed from its flat control over the field.

    Returns:
        (largest |lateral offset| [m] from entering the field until leaving
        it or falling, heading change over the field less the control's
        [deg] at that last frame); (0, 0) for a trial that never reached the field.
    """
    path = TrunkPath.of(trace)
    off = offsets(path, reference, field, window)
    last = min(off.left, len(path.t) - 1)
    if fall_time is not None:
        last = min(last, int(np.searchsorted(path.t, fall_time)))
    if off.entered > last:
        return 0.0, 0.0
    lateral = float(np.max(np.abs(off.lateral[off.entered:last + 1])))
    return lateral, math.degrees(float(off.heading[last]))


def wilson_interval(successes: int, trials: int, confidence: float = 0.95
                    ) -> tuple[float, float]:
    """Wilson score interval of a success rate (scipy's binomial test)."""
    from scipy.stats import binomtest  # imported here: a second to import, rarely needed

    if trials == 0:
        return (0.0, 1.0)
    ci = binomtest(successes, trials).proportion_ci(confidence_level=confidence,
                                                    method="wilson")
    return float(ci.low), float(ci.high)
