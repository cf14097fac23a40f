"""Named gait presets. Each call returns a fresh object.

A change of a preset's behaviour gets a new preset name, not a silent edit.
"""

from __future__ import annotations

from collections.abc import Callable

from zmpgait.gait.params import GaitParams, Locus, ParameterError, Posture, Timing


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


PRESETS: dict[str, Callable[[], GaitParams]] = {"trot": trot}


def preset(name: str) -> GaitParams:
    """The preset ``name``; :class:`ParameterError` lists the known names."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ParameterError(
            f"unknown preset {name!r}; known presets: {', '.join(sorted(PRESETS))}"
        ) from None
