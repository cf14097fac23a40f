"""Named gait presets. Each call returns a fresh object.

A change of a preset's behaviour gets a new preset name, not a silent edit.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from zmpgait.gait.params import GaitParams, Locus, ParameterError, Posture, Timing, ZmpParams


def trot() -> GaitParams:
    """Default kinematic trot, hand-tuned in simulation (docs/calibration.md).

    Posture after the rUNSWift hand-tuned "Normal" walk (front 90 / rear 110,
    lift 20; ERS7.md), timing near the rUNSWift learned walk (cycle 0.352 s,
    duty ~0.5), commanded speed 300 mm/s.
    """
    return GaitParams(
        name="trot",
        posture=Posture(),
        timing=Timing(),
        locus=Locus(),
    )


def zmp_trot() -> GaitParams:
    """Default ZMP-planned trot: the ``trot`` parameters, ZMP on the paw line.

    The ZMP samples sit on the polygon's F0-F3 edge (y genes 0), the diagonal
    line between the two stance paws: with paw-only contact (no forearm on the
    ground) that line is where the centre of pressure can be (docs/zmp.md).
    """
    return dataclasses.replace(trot(), name="zmp-trot", planner="zmp",
                               zmp=ZmpParams(degree=3, x_genes=(0.5,) * 5, y_genes=(0.0,) * 5))


PRESETS: dict[str, Callable[[], GaitParams]] = {"trot": trot, "zmp-trot": zmp_trot}


DEFAULT_PRESET = {"kinematic": "trot", "zmp": "zmp-trot"}
"""The default preset of each planner."""


def preset(name: str) -> GaitParams:
    """The preset ``name``; :class:`ParameterError` lists the known names."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ParameterError(
            f"unknown preset {name!r}; known presets: {', '.join(sorted(PRESETS))}"
        ) from None
