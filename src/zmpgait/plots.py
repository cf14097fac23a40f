"""Figures drawn from trial traces (files in, PNG out; no simulation here)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from zmpgait.metrics import Metrics
from zmpgait.sim.trace import Trace


def plot_walk(trace: Trace, metrics: Metrics, path: str | Path, title: str = "") -> Path:
    """Four panels of one trial: path from above, speed, accelerometer, gait diagram.

    Args:
        trace: the trial.
        metrics: its metrics (shown in the title and as the steady window).
        path: PNG to write.
        title: figure title prefix.
    """
    path = Path(path)
    start = trace.walk_start
    fig, ax = plt.subplots(2, 2, figsize=(12, 7.5), constrained_layout=True)

    a = ax[0, 0]
    cam = trace.cam_pose
    a.plot(cam[:, 0] * 1e3, cam[:, 1] * 1e3, color="0.6", lw=1, label="overhead camera")
    a.plot(trace.trunk_pos[:, 0] * 1e3, trace.trunk_pos[:, 1] * 1e3, color="C0", lw=1.5,
           label="body origin")
    a.axhline(0, color="k", lw=0.8, ls="--", label="planned direction")
    span = max(100.0, 1.3 * float(np.abs(trace.trunk_pos[:, 1]).max()) * 1e3)
    a.set_ylim(-span, span)
    a.set_xlabel("x [mm]")
    a.set_ylabel("y [mm] (scale stretched)")
    a.set_title("path seen from above")
    a.legend(loc="best", fontsize=8)

    a = ax[0, 1]
    t_cam = trace.cam_t
    win = max(1, round(0.4 / (t_cam[1] - t_cam[0])))
    v = np.linalg.norm(cam[win:, :2] - cam[:-win, :2], axis=1) / (t_cam[win:] - t_cam[:-win])
    a.plot(t_cam[win:], v * 1e3, color="C0", lw=1.2, label="speed over 0.4 s windows")
    a.axhline(metrics.speed_mm_s, color="C3", lw=1, ls="--",
              label=f"steady mean {metrics.speed_mm_s:.0f} mm/s")
    a.axvspan(0, start, color="0.9", label="settle + ramp")
    a.set_xlabel("time [s]")
    a.set_ylabel("speed [mm/s]")
    a.set_title("forward speed")
    a.legend(loc="lower right", fontsize=8)

    a = ax[1, 0]
    for k, name in enumerate("xyz"):
        a.plot(trace.t, trace.accel[:, k], lw=0.7, label=f"a_{name}")
    a.axvspan(0, start, color="0.9")
    a.set_xlabel("time [s]")
    a.set_ylabel("body accelerometer [m/s²]")
    a.set_title(f"accelerometer (σ = {metrics.accel_change:.0f} m/s³)")
    a.legend(loc="upper right", fontsize=8, ncols=3)

    a = ax[1, 1]
    t_end = min(trace.t[-1], start + 2.0)
    sel = (trace.t >= start) & (trace.t <= t_end)
    for i, leg in enumerate(trace.legs):
        on = trace.contact[sel, i]
        a.fill_between(trace.t[sel], i - 0.4, i + 0.4, where=on, step="mid",
                       color="C2" if leg[1] == "f" else "C1")
    a.set_yticks(range(4), [leg.upper() for leg in trace.legs])
    a.set_xlabel("time [s]")
    a.set_title("ground contact (2 s of the walk)")

    status = "FELL" if metrics.fell else f"fitness {metrics.fitness.total:.1f}"
    fig.suptitle(
        f"{title}  v = {metrics.speed_mm_s:.0f} mm/s, δ = {metrics.direction_deviation_deg:.1f}°, "
        f"σ = {metrics.accel_change:.0f} m/s³, μ = {metrics.frame_loss:.1f} %, {status}"
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
