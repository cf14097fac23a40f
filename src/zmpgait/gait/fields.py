"""Parameter fields that carry their unit, bounds and meaning, and the
validation every parameter group runs at construction (:mod:`zmpgait.gait.params`)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

from zmpgait.errors import ParameterError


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
    """Name -> :class:`Bounds` of every bounded (numeric) field of a parameter group."""
    return {f.name: f.metadata["bounds"] for f in dataclasses.fields(cls)
            if "bounds" in f.metadata}


@dataclass(frozen=True)
class Choices:
    """Allowed values of one named-option parameter."""

    options: tuple[str, ...]
    doc: str


def choice(default: str, options: tuple[str, ...], doc: str) -> Any:
    """A dataclass field taking one of ``options`` (a string)."""
    return dataclasses.field(default=default, metadata={"choices": Choices(options, doc)})


def field_choices(cls: type) -> dict[str, Choices]:
    """Name -> :class:`Choices` of every named-option field of a parameter group."""
    return {f.name: f.metadata["choices"] for f in dataclasses.fields(cls)
            if "choices" in f.metadata}


def shown(value: Any) -> str:
    """``repr`` of a value for a one-line message, cut to 40 characters."""
    text = repr(value)
    return text if len(text) < 40 else f"{text[:20]}..."


class _Group:
    """Mixin: validate every bounded field at construction (no overrides)."""

    section: ClassVar[str]

    def __post_init__(self) -> None:
        for name, b in field_bounds(type(self)).items():
            value = getattr(self, name)
            where = f"{self.section}.{name}"
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ParameterError(
                    f"{where} = {shown(value)} has type {type(value).__name__}; expected a "
                    f"number in {b.describe()}"
                )
            if not (abs(value) < 1e300 and math.isfinite(value)) or not (
                    b.low <= value <= b.high):
                raise ParameterError(
                    f"{where} = {shown(value)} is out of bounds; allowed {b.describe()}"
                )
            object.__setattr__(self, name, float(value))
        for name, c in field_choices(type(self)).items():
            value = getattr(self, name)
            if value not in c.options:
                raise ParameterError(
                    f"{self.section}.{name} = {shown(value)} is unknown; allowed: "
                    + ", ".join(c.options))
