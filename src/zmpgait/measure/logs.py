"""A robot's raw logs measured with the simulation's own code.

A program that walks a gait on a real robot (:mod:`zmpgait.evolution.robot_loop`)
may answer with what its sensors recorded instead of the four fitness terms:
the body accelerometer and the head camera's angular velocity every 8 ms
motion frame, and the body's position and heading from an overhead camera or
beacons. :class:`RobotLogs` holds them with the names a simulated
:class:`~zmpgait.sim.trace.Trace` uses, so :func:`terms_of_logs` computes v, δ,
σ and μ with the very functions a simulated trial is measured by
(:mod:`zmpgait.measure.metrics`); :func:`logs_of_trace` gives a simulated
trial's logs in that form (``zmpgait robot-sim --logs``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zmpgait.errors import ParameterError
from zmpgait.measure.metrics import (
    MetricsConfig,
    accel_change,
    direction_deviation,
    forward_speed,
    frame_loss,
)


@dataclass(frozen=True)
class RobotLogs:
    """A trial's raw logs, as a :class:`~zmpgait.sim.trace.Trace` names them.

    Attributes:
        t: motion-frame times [s], ``(n,)``, increasing.
        accel: body accelerometer [m/s²], ``(n, 3)``.
        head_gyro: head camera's angular velocity [rad/s], ``(n, 3)``, its x
            axis the optical axis.
        cam_t: position sample times [s], ``(m,)``, evenly spaced.
        cam_pose: positions and headings (x [m], y [m], yaw [rad]), ``(m, 3)``.
        heading: the commanded direction [rad] in the positions' frame.
        walk_start: when the walking part starts [s] (after the ramp-in).
    """

    t: NDArray
    accel: NDArray
    head_gyro: NDArray
    cam_t: NDArray
    cam_pose: NDArray
    heading: float
    walk_start: float

    @property
    def yaw(self) -> NDArray:
        """The heading at the start, where the metrics read ``trace.yaw[0]``."""
        return np.array([self.heading])


def _array(d: dict[str, Any], key: str, cols: int | None) -> NDArray:
    v = d.get(key)
    try:
        a = np.asarray(v, float)
    except (TypeError, ValueError):
        a = np.empty(0)
    shape_ok = a.ndim == 1 if cols is None else (a.ndim == 2 and a.shape[1] == cols)
    if not shape_ok or len(a) < 2 or not np.all(np.isfinite(a)):
        want = "numbers" if cols is None else f"rows of {cols} numbers"
        raise ParameterError(f"logs.{key}: allowed: a list of at least two {want}, all finite")
    return a


def logs_from_dict(d: dict[str, Any]) -> RobotLogs:
    """The logs of a ``result`` message (docs/robot-loop.md).

    Raises:
        ParameterError: a field missing or of the wrong shape, times that do
            not increase, or arrays of different lengths: the field and what is
            allowed.
    """
    if not isinstance(d, dict):
        raise ParameterError("logs: allowed: an object of arrays (docs/robot-loop.md)")
    t, cam_t = _array(d, "t_s", None), _array(d, "cam_t_s", None)
    accel, gyro = _array(d, "accel", 3), _array(d, "head_gyro", 3)
    pose = _array(d, "cam_pose", 3)
    if not (len(accel) == len(gyro) == len(t)):
        raise ParameterError(f"logs: t_s, accel and head_gyro have {len(t)}, {len(accel)} and "
                             f"{len(gyro)} rows; allowed: one row each per motion frame")
    if len(pose) != len(cam_t):
        raise ParameterError(f"logs: cam_t_s and cam_pose have {len(cam_t)} and {len(pose)} "
                             "rows; allowed: one pose per sample time")
    if np.any(np.diff(t) <= 0) or np.any(np.diff(cam_t) <= 0):
        raise ParameterError("logs: t_s and cam_t_s must increase")
    heading, start = d.get("heading_rad"), d.get("walk_start_s")
    for name, v in (("heading_rad", heading), ("walk_start_s", start)):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ParameterError(f"logs.{name} = {v!r}; allowed: a finite number")
    return RobotLogs(t, accel, gyro, cam_t, pose, float(heading), float(start))


def terms_of_logs(logs: RobotLogs, period: float, cfg: MetricsConfig) -> dict[str, float]:
    """The four fitness terms of the logs' walking part (from ``walk_start +
    cfg.skip``), by the functions that measure a simulated trial."""
    start = logs.walk_start + cfg.skip
    return {"speed_mm_s": forward_speed(logs, start),
            "direction_deviation_deg": direction_deviation(logs, start, period),
            "accel_change": accel_change(logs, start),
            "frame_loss": frame_loss(logs, start, cfg.blur_threshold)}


def logs_of_trace(trace: Any) -> dict[str, Any]:
    """A simulated trial's logs, as a ``result`` message carries them."""
    return {"t_s": trace.t.tolist(), "accel": trace.accel.tolist(),
            "head_gyro": trace.head_gyro.tolist(), "cam_t_s": trace.cam_t.tolist(),
            "cam_pose": trace.cam_pose.tolist(), "heading_rad": float(trace.yaw[0]),
            "walk_start_s": float(trace.walk_start)}
