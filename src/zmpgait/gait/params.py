"""Gait parameters: frozen dataclasses whose fields carry unit, bounds and meaning.

Three groups, as in the paper's controller (PAPER.md section 1): body posture,
gait timing, foot locus. Every field is declared with :func:`bounded`; building
a group checks every value and raises :class:`ParameterError` naming the field,
the value and the allowed range. Nothing is clipped or overridden silently.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar


class ParameterError(ValueError):
    """A gait parameter with a wrong name, type or value."""


@dataclass(frozen=True)
class Bounds:
    """Allowed closed range and unit of one parameter."""

    low: float
    high: float
    unit: str
    doc: str

    def describe(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        return f"[{self.low:g}, {self.high:g}]{unit}"


def bounded(default: float, low: float, high: float, unit: str, doc: str) -> Any:
    """A dataclass field with bounds, unit and a one-line meaning."""
    return dataclasses.field(
        default=default, metadata={"bounds": Bounds(low, high, unit, doc)}
    )


def field_bounds(cls: type) -> dict[str, Bounds]:
    """Name -> :class:`Bounds` of every bounded field of a parameter group."""
    return {f.name: f.metadata["bounds"] for f in dataclasses.fields(cls)}


class _Group:
    """Mixin: validate every bounded field at construction (no overrides)."""

    section: ClassVar[str]

    def __post_init__(self) -> None:
        for name, b in field_bounds(type(self)).items():
            value = getattr(self, name)
            where = f"{self.section}.{name}"
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ParameterError(
                    f"{where} = {value!r} has type {type(value).__name__}; expected a number "
                    f"in {b.describe()}"
                )
            if not math.isfinite(value) or not b.low <= value <= b.high:
                raise ParameterError(
                    f"{where} = {value!r} is out of bounds; allowed {b.describe()}"
                )
            object.__setattr__(self, name, float(value))


@dataclass(frozen=True)
class Posture(_Group):
    """Body posture control: body heights (hence pitch) and neutral paw places."""

    section: ClassVar[str] = "posture"
    front_height: float = bounded(110.0, 60.0, 140.0, "mm", "fore J1 axis height above ground")
    rear_height: float = bounded(125.0, 70.0, 145.0, "mm", "hind J1 axis height above ground")
    fore_x: float = bounded(15.0, -40.0, 60.0, "mm", "fore paw neutral x from its hip")
    fore_y: float = bounded(8.0, -10.0, 40.0, "mm", "fore paw lateral offset, outward")
    hind_x: float = bounded(-10.0, -60.0, 40.0, "mm", "hind paw neutral x from its hip")
    hind_y: float = bounded(8.0, -10.0, 40.0, "mm", "hind paw lateral offset, outward")


@dataclass(frozen=True)
class Timing(_Group):
    """Gait control: the trot timing."""

    section: ClassVar[str] = "timing"
    period: float = bounded(0.4, 0.16, 1.2, "s", "gait cycle period")
    duty_factor: float = bounded(0.55, 0.35, 0.85, "", "stance fraction of the cycle")
    diagonal_phase: float = bounded(
        0.5, 0.3, 0.7, "cycle", "phase of the RF+LH pair after the LF+RH pair"
    )


@dataclass(frozen=True)
class Locus(_Group):
    """Foot trajectory control: stride and swing locus."""

    section: ClassVar[str] = "locus"
    step_length: float = bounded(120.0, 0.0, 220.0, "mm", "body advance per gait cycle")
    front_lift: float = bounded(15.0, 0.0, 60.0, "mm", "fore paw swing height")
    rear_lift: float = bounded(20.0, 0.0, 60.0, "mm", "hind paw swing height")
    swing_shape: float = bounded(
        1.0, 0.2, 4.0, "", "lift profile exponent: sin(pi*tau)**shape (small = boxy)"
    )


ZMP_SAMPLES = (3, 12)
"""Allowed number of ZMP samples m + 1."""
ZMP_DEGREE = (1, 6)
"""Allowed polynomial degree n."""


def _default_x_genes() -> tuple[float, ...]:
    return (0.5,) * 5


def _default_y_genes() -> tuple[float, ...]:
    return (0.0,) * 5


@dataclass(frozen=True)
class ZmpParams:
    """ZMP trajectory genes (PAPER.md section 2.2).

    Attributes:
        degree: polynomial degree n of the fitted ZMP curve.
        x_genes: m + 1 values in [0, 1]; sample i sits at this fraction of the
            i-th of m + 1 equal slabs of the x-range the ZMP travels.
        y_genes: m + 1 values in [0, 1]; 0 = the polygon's lower edge at that
            x, 1 = its upper edge (eq 7's bounds), 0.5 = the middle. The
            default, 0, is the F0-F3 edge: the line between the stance paws.
    """

    section: ClassVar[str] = "zmp"
    degree: int = 3
    x_genes: tuple[float, ...] = dataclasses.field(default_factory=_default_x_genes)
    y_genes: tuple[float, ...] = dataclasses.field(default_factory=_default_y_genes)

    def __post_init__(self) -> None:
        if isinstance(self.degree, bool) or not isinstance(self.degree, int):
            raise ParameterError(f"zmp.degree = {self.degree!r} must be an integer in "
                                 f"[{ZMP_DEGREE[0]}, {ZMP_DEGREE[1]}]")
        if not ZMP_DEGREE[0] <= self.degree <= ZMP_DEGREE[1]:
            raise ParameterError(f"zmp.degree = {self.degree} is out of bounds; allowed "
                                 f"[{ZMP_DEGREE[0]}, {ZMP_DEGREE[1]}]")
        for name in ("x_genes", "y_genes"):
            genes = getattr(self, name)
            if not isinstance(genes, list | tuple):
                raise ParameterError(f"zmp.{name} = {genes!r} must be a list of numbers in [0, 1]")
            if not ZMP_SAMPLES[0] <= len(genes) <= ZMP_SAMPLES[1]:
                raise ParameterError(
                    f"zmp.{name} has {len(genes)} values; allowed {ZMP_SAMPLES[0]} to "
                    f"{ZMP_SAMPLES[1]} (the number of ZMP samples m + 1)")
            for i, g in enumerate(genes):
                if isinstance(g, bool) or not isinstance(g, int | float) or not (
                        math.isfinite(g) and 0.0 <= g <= 1.0):
                    raise ParameterError(f"zmp.{name}[{i}] = {g!r} is out of bounds; "
                                         "allowed [0, 1]")
            object.__setattr__(self, name, tuple(float(g) for g in genes))
        if len(self.x_genes) != len(self.y_genes):
            raise ParameterError(f"zmp.x_genes has {len(self.x_genes)} values but zmp.y_genes "
                                 f"{len(self.y_genes)}; they must be equal (m + 1 samples)")
        if len(self.x_genes) - 1 < self.degree:
            raise ParameterError(
                f"zmp.degree = {self.degree} needs at least {self.degree + 1} samples "
                f"(m >= n), got {len(self.x_genes)}")

    @property
    def samples(self) -> int:
        """m + 1."""
        return len(self.x_genes)


PLANNER_NAMES = ("kinematic", "zmp")
"""Gait planners: the kinematic baseline and the ZMP-planned gait."""


@dataclass(frozen=True)
class GaitParams:
    """A complete trot gait: posture, timing, locus, ZMP genes, and its planner.

    The kinematic planner ignores the ZMP genes.
    """

    posture: Posture = dataclasses.field(default_factory=Posture)
    timing: Timing = dataclasses.field(default_factory=Timing)
    locus: Locus = dataclasses.field(default_factory=Locus)
    zmp: ZmpParams = dataclasses.field(default_factory=ZmpParams)
    name: str = "custom"
    planner: str = "kinematic"

    GROUPS: ClassVar[tuple[str, ...]] = ("posture", "timing", "locus", "zmp")

    def __post_init__(self) -> None:
        if self.planner not in PLANNER_NAMES:
            raise ParameterError(f"planner = {self.planner!r} is unknown; allowed: "
                                 + ", ".join(PLANNER_NAMES))

    @property
    def planned_speed(self) -> float:
        """Commanded forward speed step_length / period [mm/s]."""
        return self.locus.step_length / self.timing.period

    def with_speed(self, speed_mm_s: float) -> GaitParams:
        """The same gait with the step length set for ``speed_mm_s`` [mm/s]."""
        b = field_bounds(Locus)["step_length"]
        step = speed_mm_s * self.timing.period
        if not b.low <= step <= b.high:
            lo, hi = b.low / self.timing.period, b.high / self.timing.period
            raise ParameterError(
                f"speed {speed_mm_s:g} mm/s needs locus.step_length = {step:g} mm at period "
                f"{self.timing.period:g} s; allowed speeds for this period: [{lo:g}, {hi:g}] mm/s"
            )
        return dataclasses.replace(
            self, locus=dataclasses.replace(self.locus, step_length=step)
        )

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (TOML layout)."""
        out: dict[str, Any] = {"name": self.name, "planner": self.planner}
        for g in self.GROUPS:
            group = getattr(self, g)
            out[g] = {}
            for f in dataclasses.fields(group):
                value = getattr(group, f.name)
                out[g][f.name] = list(value) if isinstance(value, tuple) else value
        return out
