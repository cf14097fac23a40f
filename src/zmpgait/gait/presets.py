"""Named gait presets. Each call returns a fresh object.

Two kinds:

- this project's default gaits, ``trot`` (kinematic planner) and ``zmp-trot``
  (ZMP planner): hand-tuned in simulation to a posture like the real walks';
- *published walks* of the real ERS-7 (:data:`PUBLISHED`), each built as its
  source gives it, with the source next to every number and what the source
  leaves out said as an assumption. They run with ``ik_limits = "clip"``, as
  the real walk engines clip joint commands into the joint limits. Their
  published speeds are what ``zmpgait calibrate`` fits the servo to.

A change of a preset's behaviour gets a new preset name, not a silent edit.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from zmpgait.gait.params import GaitParams, Locus, ParameterError, Posture, Timing, ZmpParams
from zmpgait.gait.published import (
    FRAME,
    PUBLISHED,
    PublishedWalk,
    runswift_fastforward_raw,
    runswift_normal,
    runswift_normal_raw,
    runswift_pg31,
    runswift_skelliptical,
    tekkotsu_default,
)

__all__ = ["DEFAULT_PRESET", "FRAME", "PRESETS", "PUBLISHED", "PublishedWalk",
           "calibration_presets", "preset", "preset_names", "runswift_fastforward_raw",
           "runswift_normal", "runswift_normal_raw", "runswift_pg31",
           "runswift_skelliptical", "tekkotsu_default", "trot", "zmp_trot"]


def trot() -> GaitParams:
    """Default kinematic trot, hand-tuned in simulation to a real walk's posture.

    The posture of the rUNSWift Normal walk (front 95 / rear 110 mm, hind paws
    55 mm behind the hips, 10 / 5 mm out), the fore paws 65 mm ahead of the
    shoulders (nearer, their swing needs the knee past its limit), resting on
    the forearms; rUNSWift's half-ellipse locus, 20 mm lifts; duty 0.5;
    period 0.4 s (the range of the real walks, 0.35-0.67 s); 300 mm/s
    commanded. Chosen among 108 postures as the one where both planners walk
    straight at the commanded speed (docs/calibration.md).
    """
    # The parameter groups' defaults are this gait, so that a gait file's
    # missing keys take its values.
    return GaitParams(name="trot", posture=Posture(), timing=Timing(), locus=Locus())


def zmp_trot() -> GaitParams:
    """Default ZMP-planned trot: the ``trot`` parameters, ZMP on the paw line.

    The ZMP samples sit on the polygon's F0-F3 edge (y genes 0), the diagonal
    line between the two stance paws (docs/zmp.md).
    """
    return dataclasses.replace(trot(), name="zmp-trot", planner="zmp",
                               zmp=ZmpParams(degree=3, x_genes=(0.5,) * 5, y_genes=(0.0,) * 5))


PRESETS: dict[str, Callable[[], GaitParams]] = {
    "trot": trot, "zmp-trot": zmp_trot, **{w.name: w.make for w in PUBLISHED}}


DEFAULT_PRESET = {"kinematic": "trot", "zmp": "zmp-trot"}
"""The default preset of each planner."""


def calibration_presets() -> dict[str, Callable[[], GaitParams]]:
    """The walks of the calibration set (:mod:`zmpgait.gait.calibration_set`) by
    name: every published walk at each raw command the robot was timed at."""
    from zmpgait.gait.calibration_set import calibration_set

    return {w.name: w.make for w in calibration_set() if w.name not in PRESETS}


def preset_names() -> list[str]:
    """Every preset's name: the gaits of :data:`PRESETS`, then the calibration set's."""
    return [*PRESETS, *calibration_presets()]


def preset(name: str) -> GaitParams:
    """The preset ``name`` (:data:`PRESETS` or a walk of the calibration set);
    :class:`ParameterError` lists the known names."""
    if name in PRESETS:
        return PRESETS[name]()
    extra = calibration_presets()
    if name in extra:
        return extra[name]()
    raise ParameterError(
        f"unknown preset {name!r}; known presets: {', '.join(sorted([*PRESETS, *extra]))}")
