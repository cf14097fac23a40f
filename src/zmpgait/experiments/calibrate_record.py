"""What ``calibration.json`` says of the posterior itself: how it was computed
(the local stage's linear fit or the scattered emulator) and the same
identification under the other error model of tables."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from zmpgait.experiments.identification import from_unit_cube, unit_cube
from zmpgait.experiments.local_fit import LinearEmulator
from zmpgait.experiments.table_fit import TableFit


def alternative(fit: TableFit) -> dict[str, Any] | None:
    """The identification under the other error model (rows independent beside
    their table's offset): its error model, each constant's maximum and 5-95 %."""
    if fit.alternative is None:
        return None
    post, e = fit.alternative
    q = post.quantiles((0.05, 0.95))
    return {"sigma": round(e.sigma, 4), "rho": round(e.rho, 4), "tau": round(e.tau, 4),
            "constants": {a.name: {"value": round_or_none(float(post.map[j]), 4),
                                   "low": round_or_none(float(q[j, 0]), 4),
                                   "high": round_or_none(float(q[j, 1]), 4),
                                   "identified": bool(post.identified()[j])}
                          for j, a in enumerate(fit.axes)}}


def identification(fit: TableFit) -> dict[str, Any]:
    """How the posterior was computed: on the local stage's linear fit (its
    points, their RMS about it, the box of its refined grid) or on the
    scattered emulator over the whole prior."""
    emu = fit.emulator
    if not isinstance(emu, LinearEmulator) or fit.box is None:
        return {"emulator": "scattered", "what": "radial basis functions between every "
                "walked point; the posterior over the whole prior"}
    walked = from_unit_cube(fit.axes, np.vstack([emu.low, emu.high]))
    grid = from_unit_cube(fit.axes, np.vstack(fit.box))
    u = unit_cube(fit.axes, np.asarray(fit.nominal, float)[None])[0]
    inside = bool(np.all((u >= emu.low - 1e-9) & (u <= emu.high + 1e-9)))
    return {"emulator": "local", "points": len(emu.points),
            "linear_rms": round(emu.rms, 4),
            "walked_box": {a.name: [float(f"{walked[0, j]:.4g}"), float(f"{walked[1, j]:.4g}")]
                           for j, a in enumerate(fit.axes)},
            "grid_box": {a.name: [float(f"{grid[0, j]:.4g}"), float(f"{grid[1, j]:.4g}")]
                         for j, a in enumerate(fit.axes)},
            "fit_inside_walked_box": inside,
            "what": "every row's log figure linear across the points walked in the local "
                    "box (least squares); the posterior on a refined grid over that box "
                    "widened by its half-width on each side"}


def round_or_none(v: float, nd: int = 1) -> float | None:
    """``round(v, nd)``, or None where ``v`` is not finite (JSON has no NaN)."""
    return None if not math.isfinite(v) else round(v, nd)
