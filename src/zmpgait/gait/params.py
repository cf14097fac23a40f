"""Gait parameters: frozen dataclasses whose fields carry unit, bounds and meaning.

Three groups, as in the paper's controller (docs/method.md section 1): body posture,
gait timing, foot locus. Every field is declared with :func:`bounded`; building
a group checks every value and raises :class:`ParameterError` naming the field,
the value and the allowed range. Nothing is clipped or overridden silently.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

from zmpgait.errors import ParameterError
from zmpgait.gait.fields import (
    Bounds,
    Choices,
    _Group,
    bounded,
    choice,
    field_bounds,
    field_choices,
    shown,
)

# re-exported: the gait modules' error type, and the field helpers
__all__ = ["Bounds", "Choices", "ParameterError", "bounded", "choice", "field_bounds",
           "field_choices"]


FORE_CONTACTS = ("paw", "forearm")
"""Contact points a fore stance leg can stand on (:mod:`zmpgait.robot.ers7`)."""
HIND_CONTACTS = ("paw", "toes")
"""Contact points a hind stance leg can stand on."""


@dataclass(frozen=True)
class Posture(_Group):
    """Body posture control: body heights (hence pitch) and neutral foot places.

    Heights are of the J1 axes above the ground; ``fore_x`` ... are the
    neutral ground-contact places relative to the hips in the horizontal frame
    (rUNSWift's ``hF hB ffo fso bfo bso``; ``side_offset`` its ``sideOffset``).
    ``fore_contact`` names the part of
    the fore leg that stands on the ground: ``paw`` (the paw pad, as most
    walks) or ``forearm`` (the underside of the forearm casing, as rUNSWift's
    2005 Skelliptical walks).
    """

    section: ClassVar[str] = "posture"
    front_height: float = bounded(95.0, 60.0, 140.0, "mm", "fore J1 axis height above ground")
    rear_height: float = bounded(110.0, 70.0, 145.0, "mm", "hind J1 axis height above ground")
    fore_x: float = bounded(65.0, -40.0, 110.0, "mm", "fore foot neutral x from its hip")
    fore_y: float = bounded(10.0, -10.0, 40.0, "mm", "fore foot lateral offset, outward")
    hind_x: float = bounded(-55.0, -90.0, 40.0, "mm", "hind foot neutral x from its hip")
    hind_y: float = bounded(5.0, -10.0, 40.0, "mm", "hind foot lateral offset, outward")
    side_offset: float = bounded(0.0, -10.0, 10.0, "mm", "all feet shifted to the right")
    fore_contact: str = choice(
        "paw", FORE_CONTACTS,
        "what the fore stance leg stands on: the paw pad, or the forearm's underside")
    hind_contact: str = choice(
        "paw", HIND_CONTACTS, "what the hind stance leg stands on: the paw pad, or the toes")


@dataclass(frozen=True)
class Timing(_Group):
    """Gait control: the trot timing.

    Fore and hind legs have their own duty factor, as real AIBO walks do
    (rUNSWift's learned walk: about 0.48 fore, 0.59 hind). Every leg's stance
    is centred on its diagonal pair's common mid-stance phase.
    """

    section: ClassVar[str] = "timing"
    # The fastest published ERS-7 cycle is 0.288 s (rUNSWift 2005 GrabDribble,
    # PG 18), the calibrated walks' 0.35-0.64 s: below 0.28 s the model is
    # not checked against a real walk, and evolution goes to any lower bound.
    period: float = bounded(0.4, 0.28, 1.2, "s", "gait cycle period")
    fore_duty_factor: float = bounded(0.5, 0.35, 0.85, "", "fore legs' stance fraction")
    hind_duty_factor: float = bounded(0.5, 0.35, 0.85, "", "hind legs' stance fraction")
    diagonal_phase: float = bounded(
        0.5, 0.3, 0.7, "cycle", "phase of the RF+LH pair after the LF+RH pair"
    )

    def duty(self, fore: bool) -> float:
        """Duty factor of a fore (True) or hind (False) leg."""
        return self.fore_duty_factor if fore else self.hind_duty_factor

    @property
    def mid_stance(self) -> float:
        """Mid-stance phase of the LF+RH pair [cycle] (the RF+LH pair's is this
        plus ``diagonal_phase``): half the mean duty factor, so that equal duty
        factors give stance on phases [0, duty)."""
        return 0.25 * (self.fore_duty_factor + self.hind_duty_factor)


LOCUS_SHAPES = ("cycloid", "half-ellipse", "super-ellipse", "rectangle")
"""Swing-locus shapes (:func:`zmpgait.gait.locus.swing_locus`)."""
EXPONENT_SHAPES = ("cycloid", "super-ellipse")
"""The shapes that use the locus exponent."""
LEAD_SHAPES = ("half-ellipse",)
"""The shapes that use the lead-in/lead-out ramps."""


@dataclass(frozen=True)
class Locus(_Group):
    """Foot trajectory control: stride and the fore and hind loci.

    Swing shapes (side view of the paw relative to its neutral point, from
    ``-stroke/2`` to ``+stroke/2``, lift ``h``):

    - ``cycloid``: fore-aft on a cycloid (zero speed at lift-off and
      touch-down), height ``h sin(pi tau)**exponent`` (small exponent = boxy);
    - ``half-ellipse``: the upper half of the ellipse of semi-axes stroke/2, h,
      at uniform angle; with lead ramps it is rUNSWift's 2005 "Skelliptical"
      locus: the paw leaves the ground during the last ``lead_out`` of the
      half ground stroke, rising to ``lead_up * h``, and lands during the first
      ``lead_in`` of it from ``lead_down * h``, the ellipse lifted by those
      heights at its ends;
    - ``super-ellipse``: the upper half of ``|x/a|**n + |z/h|**n = 1`` with
      ``n = exponent`` (2: the ellipse; large: towards the rectangle);
    - ``rectangle``: straight up, forward, straight down; the vertical sides
      twice as fast as the top, as rUNSWift's Normal walk times them.

    ``thrust`` (a push of the stance paw below the ground line, growing from
    mid-stance to the lift-off ramp and back to the line over it; without a
    ramp the paw leaves the pushed depth at lift-off, as rUNSWift's code
    does) and ``canter`` (a vertical paw
    oscillation ``-canter cos(4 pi s)`` at twice the stride frequency, ``s``
    from mid-stance) are rUNSWift's too; both default to 0.

    ``side_step`` and ``turn_step`` walk the body sideways and turn it, as
    rUNSWift's and Tekkotsu's walk engines do: each leg's stance stroke is
    laid along its own direction of body motion relative to the ground
    (:meth:`zmpgait.gait.kinematic.KinematicTrot.stance_vectors`); both
    default to 0 (straight ahead).
    """

    section: ClassVar[str] = "locus"
    step_length: float = bounded(120.0, -240.0, 240.0, "mm",
                                 "body advance per gait cycle (negative: backward)")
    side_step: float = bounded(0.0, -240.0, 240.0, "mm",
                               "body advance to the left per gait cycle")
    turn_step: float = bounded(0.0, -180.0, 180.0, "deg",
                               "body turn counter-clockwise per gait cycle")
    front_lift: float = bounded(20.0, 0.0, 60.0, "mm", "fore paw swing height")
    rear_lift: float = bounded(20.0, 0.0, 60.0, "mm", "hind paw swing height")
    fore_shape: str = choice("half-ellipse", LOCUS_SHAPES, "fore swing-locus shape")
    fore_exponent: float = bounded(
        1.0, 0.2, 10.0, "", "fore locus exponent (cycloid lift profile, super-ellipse n)")
    hind_shape: str = choice("half-ellipse", LOCUS_SHAPES, "hind swing-locus shape")
    hind_exponent: float = bounded(
        1.0, 0.2, 10.0, "", "hind locus exponent (cycloid lift profile, super-ellipse n)")
    fore_lead_in: float = bounded(0.0, 0.0, 0.5, "", "fore landing ramp, share of half stroke")
    fore_lead_down: float = bounded(0.0, 0.0, 0.5, "", "fore landing ramp height, share of lift")
    fore_lead_out: float = bounded(0.0, 0.0, 0.5, "", "fore lift-off ramp, share of half stroke")
    fore_lead_up: float = bounded(0.0, 0.0, 0.5, "", "fore lift-off ramp height, share of lift")
    hind_lead_in: float = bounded(0.0, 0.0, 0.5, "", "hind landing ramp, share of half stroke")
    hind_lead_down: float = bounded(0.0, 0.0, 0.5, "", "hind landing ramp height, share of lift")
    hind_lead_out: float = bounded(0.0, 0.0, 0.5, "", "hind lift-off ramp, share of half stroke")
    hind_lead_up: float = bounded(0.0, 0.0, 0.5, "", "hind lift-off ramp height, share of lift")
    thrust: float = bounded(0.0, 0.0, 10.0, "mm", "late-stance push below the ground line")
    canter: float = bounded(0.0, 0.0, 10.0, "mm", "paw height oscillation at 2x stride frequency")

    def shape(self, fore: bool) -> tuple[str, float]:
        """(shape, exponent) of a fore (True) or hind (False) leg."""
        return ((self.fore_shape, self.fore_exponent) if fore
                else (self.hind_shape, self.hind_exponent))

    def leads(self, fore: bool) -> tuple[float, float, float, float]:
        """(lead_in, lead_down, lead_out, lead_up) of a fore or hind leg, used by
        the shapes in :data:`LEAD_SHAPES`; zeros for the others."""
        end = "fore" if fore else "hind"
        if self.shape(fore)[0] not in LEAD_SHAPES:
            return (0.0, 0.0, 0.0, 0.0)
        return tuple(getattr(self, f"{end}_lead_{k}") for k in ("in", "down", "out", "up"))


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
    """ZMP trajectory genes (docs/method.md section 2.2).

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
            raise ParameterError(f"zmp.degree = {shown(self.degree)} must be an integer in "
                                 f"[{ZMP_DEGREE[0]}, {ZMP_DEGREE[1]}]")
        if not ZMP_DEGREE[0] <= self.degree <= ZMP_DEGREE[1]:
            raise ParameterError(f"zmp.degree = {self.degree} is out of bounds; allowed "
                                 f"[{ZMP_DEGREE[0]}, {ZMP_DEGREE[1]}]")
        for name in ("x_genes", "y_genes"):
            genes = getattr(self, name)
            if not isinstance(genes, list | tuple):
                raise ParameterError(f"zmp.{name} = {shown(genes)} must be a list of numbers in "
                                     "[0, 1]")
            if not ZMP_SAMPLES[0] <= len(genes) <= ZMP_SAMPLES[1]:
                raise ParameterError(
                    f"zmp.{name} = {shown(genes)} has {len(genes)} values; allowed: a list "
                    f"of {ZMP_SAMPLES[0]} to {ZMP_SAMPLES[1]} numbers in [0, 1] (the ZMP "
                    "samples m + 1)")
            for i, g in enumerate(genes):
                if isinstance(g, bool) or not isinstance(g, int | float) or not (
                        0.0 <= g <= 1.0 and math.isfinite(g)):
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

IK_LIMITS = ("refuse", "clip")
"""What a paw target outside the joint limits does: the gait is refused as
infeasible (``refuse``, for gaits this project plans and evolves), or each
joint is clipped into its limits as the real robot's walk engines do
(``clip``: rUNSWift's ``clipBadJointLimit``), for published walks run as
published."""

KINEMATICS = ("exact", "runswift-quadwalk")
"""How the paw targets become joint commands: by the robot's exact legs
(``exact``), or as rUNSWift's QuadWalk engine computed its Normal walk's
(``runswift-quadwalk``, :mod:`zmpgait.gait.quadwalk`: a planar leg model
without the knee's outward offset, the stride trimmed into that model's
reach, every paw's turning stroke along the shoulder rectangle's diagonal),
for the Normal walk run as the robots walked it."""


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
    ik_limits: str = "refuse"
    kinematics: str = "exact"

    GROUPS: ClassVar[tuple[str, ...]] = ("posture", "timing", "locus", "zmp")

    def __post_init__(self) -> None:
        if self.planner not in PLANNER_NAMES:
            raise ParameterError(f"planner = {shown(self.planner)} is unknown; allowed: "
                                 + ", ".join(PLANNER_NAMES))
        if self.ik_limits not in IK_LIMITS:
            raise ParameterError(f"ik_limits = {shown(self.ik_limits)} is unknown; allowed: "
                                 + ", ".join(IK_LIMITS))
        if self.kinematics not in KINEMATICS:
            raise ParameterError(f"kinematics = {shown(self.kinematics)} is unknown; allowed: "
                                 + ", ".join(KINEMATICS))
        if self.kinematics != "exact":
            for key in ("fore_contact", "hind_contact"):
                if getattr(self.posture, key) != "paw":
                    raise ParameterError(
                        f"posture.{key} = {shown(getattr(self.posture, key))} with kinematics "
                        f"= {shown(self.kinematics)}: that engine stands its paws; allowed: "
                        f"paw, or kinematics = \"exact\"")

    @property
    def planned_speed(self) -> float:
        """Commanded forward speed step_length / period [mm/s]."""
        return self.locus.step_length / self.timing.period

    @property
    def planned_lateral_speed(self) -> float:
        """Commanded leftward speed side_step / period [mm/s]."""
        return self.locus.side_step / self.timing.period

    @property
    def planned_turn_rate(self) -> float:
        """Commanded counter-clockwise turn rate turn_step / period [deg/s]."""
        return self.locus.turn_step / self.timing.period

    def with_speed(self, speed_mm_s: float) -> GaitParams:
        """The same gait with the step length set for ``speed_mm_s`` [mm/s]."""
        return self.with_command(forward_mm_s=speed_mm_s)

    def with_command(self, forward_mm_s: float | None = None, left_mm_s: float | None = None,
                     turn_deg_s: float | None = None) -> GaitParams:
        """The same gait walking at a (forward, left, turn) command.

        Each given quantity sets its locus field to the value times the period:
        ``forward_mm_s`` [mm/s] the step length, ``left_mm_s`` [mm/s, to the
        left] the side step, ``turn_deg_s`` [deg/s, counter-clockwise] the turn
        step; None keeps the gait's own.

        Raises:
            ParameterError: a command whose field would leave its bounds, with
                the allowed range of that quantity at this period.
        """
        period = self.timing.period
        changes = {}
        for value, field, what, unit, plural in (
                (forward_mm_s, "step_length", "speed", "mm/s", "speeds"),
                (left_mm_s, "side_step", "left speed", "mm/s", "left speeds"),
                (turn_deg_s, "turn_step", "turn rate", "deg/s", "turn rates")):
            if value is None:
                continue
            b = field_bounds(Locus)[field]
            step = value * period
            if not (math.isfinite(step) and b.low <= step <= b.high):
                lo, hi = b.low / period, b.high / period
                raise ParameterError(
                    f"{what} {value:g} {unit} needs locus.{field} = {step:g} {b.unit} at "
                    f"period {period:g} s; allowed {plural} for this period: "
                    f"[{lo:g}, {hi:g}] {unit}")
            changes[field] = step
        if not changes:
            return self
        return dataclasses.replace(self, locus=dataclasses.replace(self.locus, **changes))

    def replace(self, **changes: Any) -> GaitParams:
        """A copy with fields changed, each checked as a gait file's would be.

        A key is a top-level field (``name``, ``planner``, ``ik_limits``,
        ``kinematics``), a
        group's field by its dotted name (``**{"locus.step_length": 80.0}``),
        or a group given as a dict of its fields (``timing={"period": 0.45}``)
        or as a whole (``posture=Posture(...)``).

        Raises:
            ParameterError: an unknown field, or a value out of its bounds.
        """
        nested: dict[str, Any] = {}
        for key, value in changes.items():
            group, dot, name = key.partition(".")
            if dot:
                nested.setdefault(group, {})[name] = value
            elif key in self.GROUPS and dataclasses.is_dataclass(value):
                nested.setdefault(key, {}).update(
                    {f.name: getattr(value, f.name) for f in dataclasses.fields(value)})
            elif key in self.GROUPS and isinstance(value, dict):
                nested.setdefault(key, {}).update(value)
            elif key in self.GROUPS:
                raise ParameterError(f"{key} = {value!r}: give a {key} group or a dict of "
                                     f"its fields")
            else:
                nested[key] = value
        return gait_from_dict(nested, base=self)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (TOML layout)."""
        out: dict[str, Any] = {"name": self.name, "planner": self.planner,
                               "ik_limits": self.ik_limits, "kinematics": self.kinematics}
        for g in self.GROUPS:
            group = getattr(self, g)
            out[g] = {}
            for f in dataclasses.fields(group):
                value = getattr(group, f.name)
                out[g][f.name] = list(value) if isinstance(value, tuple) else value
        return out


_GROUP_TYPES = {"posture": Posture, "timing": Timing, "locus": Locus, "zmp": ZmpParams}
_TOP_KEYS = ("name", "planner", "ik_limits", "kinematics")
_TOP_CHOICES = {"planner": PLANNER_NAMES, "ik_limits": IK_LIMITS, "kinematics": KINEMATICS}

_LEGACY: dict[str, dict[str, dict[str, object]]] = {
    # 0.1 key -> the keys it sets (None: the old value), and fixed companions
    "timing": {"duty_factor": {"fore_duty_factor": None, "hind_duty_factor": None}},
    "locus": {"swing_shape": {"fore_exponent": None, "hind_exponent": None,
                              "fore_shape": "cycloid", "hind_shape": "cycloid"}},
}


def _upgrade(section: str, values: dict[str, Any]) -> tuple[dict[str, Any], dict[str, str]]:
    """Translate the 0.1 keys of one table (see module doc): the table in the
    current keys, and each key set from a 0.1 key -> that key (so that a refusal
    names the key the file holds)."""
    out = dict(values)
    wrote: dict[str, str] = {}
    for old, new in _LEGACY.get(section, {}).items():
        if old not in out:
            continue
        value = out.pop(old)
        clash = [k for k in new if k in values]
        if clash:
            raise ParameterError(
                f"{section}.{old} (zmpgait 0.1) and {section}.{clash[0]} are both given; "
                f"{section}.{old} now means " + ", ".join(
                    f"{section}.{k}" for k, v in new.items() if v is None) + ": keep one")
        out.update({k: value if v is None else v for k, v in new.items()})
        wrote.update({k: old for k, v in new.items() if v is None})
    return out, wrote


def _as_written(exc: ParameterError, section: str, wrote: dict[str, str]) -> ParameterError:
    """``exc`` about a key set from a 0.1 key, reworded under the key the file holds."""
    msg = str(exc)
    for new, old in wrote.items():
        if msg.startswith(f"{section}.{new} "):
            return ParameterError(f"{section}.{old}{msg[len(section) + 1 + len(new):]} "
                                  f"(zmpgait 0.1's key, read as {section}.{new})")
    return exc


def gait_from_dict(data: dict[str, Any], base: GaitParams | None = None) -> GaitParams:
    """Build a gait from a nested dict, filling gaps from ``base``."""
    base = base or GaitParams()
    unknown = sorted(set(data) - {*_TOP_KEYS, *_GROUP_TYPES})
    if unknown:
        raise ParameterError(
            f"unknown key {unknown[0]!r}; allowed top-level keys: " + ", ".join(_TOP_KEYS)
            + ", " + ", ".join(_GROUP_TYPES)
        )
    groups = {}
    for section, cls in _GROUP_TYPES.items():
        values = data.get(section, {})
        if not isinstance(values, dict):
            raise ParameterError(f"{section} must be a table, got {values!r}")
        values, wrote = _upgrade(section, values)
        names = [f.name for f in dataclasses.fields(cls)]
        for key in values:
            if key not in names:
                raise ParameterError(
                    f"unknown key {section}.{key!r}; allowed: {', '.join(names)}"
                )
        try:
            groups[section] = dataclasses.replace(getattr(base, section), **values)
        except ParameterError as exc:
            raise _as_written(exc, section, wrote) from None
    top = {}
    for key in _TOP_KEYS:
        value = data.get(key, getattr(base, key))
        if not isinstance(value, str):
            choices = _TOP_CHOICES.get(key)
            raise ParameterError(f"{key} = {shown(value)} must be a string" + (
                f"; allowed: {', '.join(choices)}" if choices else ""))
        top[key] = value
    return GaitParams(**top, **groups)
