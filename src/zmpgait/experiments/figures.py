"""The experiments' figures, drawn from their data files or traces (files in,
PNG out; no simulation here), and the walk's and the ZMP plan's figures."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from zmpgait.io.safefs import save_figure
from zmpgait.measure.metrics import Metrics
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
    a.set_title(f"accelerometer (σ = {metrics.accel_change:.2f} m/s² per reading)")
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
        f"σ = {metrics.accel_change:.2f} m/s²/reading, μ = {metrics.frame_loss:.2f}, {status}"
    )
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_plan(planner, trace: Trace | None, path: str | Path, title: str = "") -> Path:
    """The ZMP plan of one gait cycle, with the measured CoP of a trial.

    Panels: (a) ground plane, cycle frame: both support polygons, ZMP samples,
    fitted curves, planned ZMP and CoG; the measured CoP placed relative to
    the planned CoG; (b) lateral ZMP, CoG and measured CoP over the cycle;
    (c) paw paths in the body frame, side view.

    Args:
        planner (zmpgait.gait.zmp.ZmpTrot): the ZMP trot whose plan is drawn.
        trace: a trial of that planner (or None for the plan alone).
        path: PNG to write.
    """
    from zmpgait.measure.measured import two_leg_stance

    plan = planner.plan
    g = planner.gait
    period = plan.period
    path = Path(path)
    fig = plt.figure(figsize=(13, 9), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, height_ratios=[1.2, 1])
    ax_g = fig.add_subplot(grid[0, :])
    ax_y = fig.add_subplot(grid[1, 0])
    ax_s = fig.add_subplot(grid[1, 1])
    mm = 1e3
    colours = ("C0", "C1")
    names = ("LF+RH", "RF+LH")
    t_cycle = plan.t0 + np.linspace(0.0, period, 400)
    cog = plan.cog(t_cycle)[:, 0, :]

    for w in range(2):
        origin = plan.pair_origin(w)
        poly = plan.polygons[w]
        v = (poly.vertices + origin) * mm
        ax_g.fill(v[:, 0], v[:, 1], color=colours[w], alpha=0.12)
        ax_g.plot(*np.vstack([v, v[:1]]).T, color=colours[w], lw=1.2,
                  label=f"support polygon {names[w]} (F0, forearm contact F0', F3)")
        e = (plan.polygons_eq3[w].vertices + origin) * mm
        ax_g.plot(*np.vstack([e, e[:1]]).T, color=colours[w], lw=0.8, ls="--",
                  label=f"paper's eq-3 triangle {names[w]} (F0' on the thigh line)")
        s = (plan.samples[w] + origin) * mm
        ax_g.plot(s[:, 0], s[:, 1], "o", color=colours[w], ms=6, mfc="white",
                  label=f"ZMP samples {names[w]}")
        xs = np.linspace(plan.samples[w][0, 0], plan.samples[w][-1, 0], 100)
        ax_g.plot((xs + origin[0]) * mm, (plan.curves[w](xs) + origin[1]) * mm, ":",
                  color=colours[w], lw=1.5, label=f"fitted ZMP curve (degree {g.zmp.degree})")
    z = plan.zmp * mm
    ax_g.step(z[:, 0], z[:, 1], where="mid", color="k", lw=1.2, label="planned ZMP")
    ax_g.plot(cog[:, 0] * mm, cog[:, 1] * mm, color="C3", lw=2, label="planned CoG")

    if trace is not None:
        pair = two_leg_stance(trace)
        steady = trace.t >= trace.walk_start + 1.0
        gait_t = trace.t - trace.ramp_start
        yaw = trace.yaw
        rel = trace.cop - trace.com[:, :2]
        c, s_ = np.cos(-yaw), np.sin(-yaw)
        rel = np.column_stack([c * rel[:, 0] - s_ * rel[:, 1], s_ * rel[:, 0] + c * rel[:, 1]])
        sel = steady & (pair >= 0) & np.isfinite(rel[:, 0])
        tau = plan.t0 + np.mod(gait_t[sel] - plan.t0, period)
        planned = plan.cog(tau)[:, 0, :]
        pts = (rel[sel] + planned) * mm
        ax_g.plot(pts[:, 0], pts[:, 1], ".", color="C2", ms=2.5, alpha=0.6,
                  label="measured CoP (two-leg stance, relative to the CoG)")
        order = np.argsort(tau)
        ax_y.plot((tau[order] - plan.t0) * 1e3, pts[order, 1], ".", color="C2", ms=2.5,
                  alpha=0.6, label="measured CoP")
    allv = np.concatenate([(plan.polygons[w].vertices + plan.pair_origin(w)) * mm
                           for w in range(2)])
    pad = 10.0
    ax_g.set_xlim(allv[:, 0].min() - pad, allv[:, 0].max() + pad)
    ax_g.set_ylim(allv[:, 1].min() - pad, allv[:, 1].max() + pad)
    ax_g.set_aspect("equal", adjustable="box")
    ax_g.set_xlabel("x along the walk [mm] (cycle frame: nominal CoG at v·t)")
    ax_g.set_ylabel("y [mm]")
    ax_g.set_title("(a) one gait cycle in the ground plane")
    ax_g.legend(loc="upper left", fontsize=8, bbox_to_anchor=(1.01, 1.0), frameon=False)

    tc = (plan.t0 + plan.dt * (np.arange(2 * plan.n_half) + 0.5) - plan.t0) * 1e3
    ax_y.step(tc, plan.zmp[:, 1] * mm, where="mid", color="k", lw=1.2, label="planned ZMP y")
    ax_y.plot((t_cycle - plan.t0) * 1e3, cog[:, 1] * mm, color="C3", lw=2,
              label="planned CoG y")
    ax_y.axvline(0.5 * period * 1e3, color="0.5", lw=0.8, ls="--")
    ax_y.set_xlabel("time in the cycle [ms] (dashed: support switches to RF+LH)")
    ax_y.set_ylabel("lateral position [mm]")
    ax_y.set_title(f"(b) lateral sway: CoG ±{plan.sway_amplitude * mm:.1f} mm")
    ax_y.legend(loc="best", fontsize=8)

    t_feet = np.linspace(0.0, period, 300)
    from zmpgait.gait.kinematic import KinematicTrot, horizontal_to_body
    from zmpgait.robot.ers7 import LEGS

    zmp_feet = horizontal_to_body(planner.feet_horizontal(t_feet, np.ones_like(t_feet)),
                                  planner.pose)
    kin = KinematicTrot(g, planner.robot)
    kin_feet = horizontal_to_body(kin.feet_horizontal(t_feet, np.ones_like(t_feet)), kin.pose)
    for i, leg in enumerate(LEGS[:1] + LEGS[2:3]):
        k = LEGS.index(leg)
        col = "C2" if leg[1] == "f" else "C1"
        ax_s.plot(zmp_feet[:, k, 0] * mm, zmp_feet[:, k, 2] * mm, color=col, lw=2,
                  label=f"{leg.upper()} paw, ZMP gait" if i < 2 else None)
        ax_s.plot(kin_feet[:, k, 0] * mm, kin_feet[:, k, 2] * mm, color=col, lw=1, ls="--",
                  label=f"{leg.upper()} paw, kinematic")
    ax_s.set_aspect("equal", adjustable="datalim")
    ax_s.set_xlabel("x in the body frame [mm]")
    ax_s.set_ylabel("z in the body frame [mm]")
    ax_s.set_title("(c) contact-point (paw pad) paths, side view, left legs\n"
                   "(the planned sway is lateral, so x-z matches the kinematic gait)",
                   fontsize=10)
    ax_s.legend(loc="best", fontsize=8)
    fig.suptitle(f"{title} ZMP plan: period {period:.3f} s, step {g.locus.step_length:.0f} mm, "
                 f"CoG height {plan.com_height * mm:.0f} mm")
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_psd(data: dict, info: dict, axes_names: tuple[str, ...], path: str | Path) -> Path:
    """Fig. 5: accelerometer PSD per axis.

    Each gait's mean spectrum over its trials, shaded between the lowest and
    highest trial; the band of the band-power table is marked, and its split at
    1.5 f0 where both gaits share a period.

    Args:
        data: the arrays of ``psd.npz`` (``f`` and ``psd_{gait}``).
        info: ``psd.json``.
        axes_names: the names of the spectra's axes, in order.
        path: PNG to write.
    """
    AXES = axes_names
    f = data["f"]
    band = info["config"]["band"]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True, constrained_layout=True)
    for k, (ax, axis) in enumerate(zip(axes.flat, AXES, strict=True)):
        for i, (name, g) in enumerate(info["gaits"].items()):
            p = data[f"psd_{name}"][:, k, :]
            ax.semilogy(f, p.mean(axis=0), color=f"C{i}",
                        label=f"{name} at {g['matched_speed_mm_s']:.0f} mm/s "
                              f"(band {g['band_mean'][k]:.2f} ± {g['band_std'][k]:.2f})")
            ax.fill_between(f, p.min(axis=0), p.max(axis=0), color=f"C{i}", alpha=0.2, lw=0)
        ax.axvspan(*band, color="0.92", zorder=0)
        if info.get("split_hz"):
            ax.axvline(info["split_hz"], color="0.4", lw=0.8, ls="--",
                       label=f"1.5 f0 = {info['split_hz']:.2f} Hz")
        ax.set_title(f"accelerometer {axis}")
        ax.set_ylabel("PSD [(m/s²)²/Hz]")
        ax.legend(fontsize=7.5, loc="upper right")
    for ax in axes[1]:
        ax.set_xlabel("frequency [Hz]")
    ratio = info.get("ratio")
    extra = (f"; band power {ratio['of']}: magnitude {ratio['band_of_means'][3]:.2f}"
             if ratio else "")
    fig.suptitle(f"body acceleration spectra, {len(next(iter(info['gaits'].values()))['trials'])}"
                 f" trials per gait, band {band[0]:g}-{band[1]:g} Hz shaded{extra}")
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_psd_periods(info: dict, path: str | Path) -> Path:
    """The period sweep of ``psd.json``: magnitude band-power ratio ZMP / kinematic
    against the common period, whole band, below and above 1.5 f0, with their
    bootstrap 95 % intervals; a period not reached is marked on the axis with
    the gait that failed."""
    rows = info["periods"]
    fig, ax = plt.subplots(figsize=(7.5, 4.5), constrained_layout=True)
    labels = {"band": "whole band", "below_1p5f0": "below 1.5 f0",
              "above_1p5f0": "above 1.5 f0"}
    done = [r for r in rows if r["reached"] and r.get("magnitude")]
    for i, (part, label) in enumerate(labels.items()):
        if not done:
            break
        t = np.array([r["period_s"] for r in done]) + 0.002 * (i - 1)
        m = np.array([r["magnitude"][part][0] for r in done], dtype=float)
        lo = np.array([np.nan if r["magnitude"][part][1] is None else r["magnitude"][part][1]
                       for r in done], dtype=float)
        hi = np.array([np.nan if r["magnitude"][part][2] is None else r["magnitude"][part][2]
                       for r in done], dtype=float)
        err = np.nan_to_num(np.vstack([m - lo, hi - m]), nan=0.0)
        ax.errorbar(t, m, yerr=err, fmt="o", capsize=3, color=f"C{i}",
                    ls=":" if part == "band" else "-", label=label)
    ax.axhline(1.0, color="k", lw=0.8)
    if not done:
        ax.set_ylim(0.1, 10.0)
    for r in rows:
        if not r["reached"]:
            who = r["reason"].split(":", 1)[0]
            ax.axvline(r["period_s"], color="C3", lw=0.8, ls="--")
            ax.annotate(f"not reached ({who})", (r["period_s"], 0.02), rotation=90,
                        xycoords=("data", "axes fraction"), fontsize=7, color="C3",
                        va="bottom", ha="right")
    ax.set_yscale("log")
    ax.set_xlabel("common period [s]")
    ax.set_ylabel("band power ZMP / kinematic (magnitude)")
    ax.set_title(f"vibration ratio against period at {info['config']['speed']:.0f} mm/s, "
                 f"{info['config']['trials']} trials per gait (95 % bootstrap)", fontsize=9)
    ax.set_xlim(min(r["period_s"] for r in rows) - 0.02, max(r["period_s"] for r in rows) + 0.02)
    if done:
        ax.legend(fontsize=8)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_terrain_diameter(data_path: str | Path, path: str | Path) -> Path:
    """Full-success rate against stick diameter, with Wilson 95 % intervals."""
    import json

    data = json.loads(Path(data_path).read_text())
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    for i, (name, g) in enumerate(data["gaits"].items()):
        rows = g["diameters"]
        d = np.array([r["diameter_mm"] for r in rows])
        rate = np.array([r["rate"] for r in rows]) * 100
        lo = np.array([r["wilson95"][0] for r in rows]) * 100
        hi = np.array([r["wilson95"][1] for r in rows]) * 100
        ax.errorbar(d + 0.08 * (i - 0.5), rate, yerr=[rate - lo, hi - rate], fmt="-o",
                    capsize=3, color=f"C{i}", label=name)
    cfg = data["config"]
    ax.set_xlabel("stick diameter [mm]")
    ax.set_ylabel("full crossings [%]")
    ax.set_ylim(-5, 105)
    ax.set_title(f"crossing a field of {cfg.get('sweep_sticks', 'fixed')} sticks at "
                 f"{cfg['diameter_speed']:.0f} mm/s, "
                 f"{cfg['diameter_trials']} trials per point (Wilson 95 %)")
    ax.legend()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return Path(path)


def _strip(ax, x: float, values, colour: str, spread: float, bar: float, ms: float) -> None:
    """One column of a strip plot at ``x``: every value a dot, the median a bar."""
    v = np.asarray(values, float)
    ax.plot(np.full(v.size, x) + np.linspace(-spread, spread, v.size), v, "o", color=colour,
            ms=ms, alpha=0.8)
    ax.hlines(np.median(v), x - bar, x + bar, color=colour, lw=2)


def plot_weights(data: dict, path: str | Path) -> Path:
    """The weight study: per weighting, both genomes' best fitness per seed.

    Args:
        data: ``weights.json`` of :func:`zmpgait.experiments.weights.run_weights`.
        path: PNG to write.
    """
    path = Path(path)
    rows = data["weightings"]
    fig, ax = plt.subplots(1, len(rows), figsize=(3.2 * len(rows), 4.2), squeeze=False,
                           constrained_layout=True)
    colours = {"zmp": "C0", "kinematic": "C1"}
    for a, r in zip(ax[0], rows, strict=True):
        for i, (genome, values) in enumerate(r["best_fitness"].items()):
            _strip(a, i, values, colours.get(genome, f"C{i}"), spread=0.08, bar=0.25, ms=5)
        a.set_xticks([0, 1], list(r["best_fitness"]))
        a.set_xlim(-0.6, 1.6)
        v = r["verdict"]
        a.set_title(f"{r['weighting']}\nZMP − kin. {v['median_difference']:+.3g} "
                    f"[{v['interval'][0]:+.3g}, {v['interval'][1]:+.3g}]\n{v['winner']}",
                    fontsize=8.5)
        a.set_ylabel("best fitness per seed (its own weighting)", fontsize=8)
    import textwrap

    # wrapped to the figure's width (about 12 characters of 9 pt per inch), so that
    # a study of two weightings does not clip it
    fig.suptitle(textwrap.fill("fitness-weight study: bars are medians; titles: ZMP minus "
                               "kinematic median [bootstrap 95 % interval], the verdict",
                               width=int(12 * 3.2 * len(rows))), fontsize=9)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_start(data: dict, path: str | Path) -> Path:
    """The start transient: heading change over time and at the ramp's end.

    Args:
        data: ``start.json`` of :func:`zmpgait.experiments.start.run_start`.
        path: PNG to write.
    """
    path = Path(path)
    variants = {k: v for k, v in data["variants"].items() if "failed" not in v}
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2), width_ratios=[1.6, 1],
                               constrained_layout=True)
    for i, (name, v) in enumerate(variants.items()):
        t = np.asarray(v["t"])
        a.plot(t, v["median"], color=f"C{i}", lw=1.6, label=name)
        a.fill_between(t, v["q25"], v["q75"], color=f"C{i}", alpha=0.2, lw=0)
        _strip(b, i, v["heading_at_ramp_end_deg"], f"C{i}", spread=0.15, bar=0.3, ms=4)
    if variants:
        r0, r1 = next(iter(variants.values()))["ramp"]
        a.axvspan(r0, r1, color="0.9", zorder=0, label="ramp")
    a.axhline(0.0, color="0.5", lw=0.8)
    a.set_xlabel("time [s]")
    a.set_ylabel("heading change since the start [deg]")
    a.set_title("median and 25-75 % over seeded trials", fontsize=9)
    a.legend(fontsize=8)
    b.axhline(0.0, color="0.5", lw=0.8)
    b.set_xticks(range(len(variants)), list(variants), rotation=20, fontsize=8)
    b.set_ylabel("heading change at the ramp's end [deg]")
    b.set_title("per trial; bars are medians", fontsize=9)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_topspeed_band(band: dict, path: str | Path) -> Path:
    """Top stable speed per robot of the band search, with the fit's and the paper's.

    Args:
        band: the ``band`` section of ``topspeed.json``
            (:func:`zmpgait.experiments.topspeed_band.measure_band`).
        path: PNG to write.
    """
    path = Path(path)
    rows = band["variants"]
    fig, a = plt.subplots(figsize=(max(5.0, 1.0 + 0.9 * len(rows)), 4.2),
                          constrained_layout=True)
    x = np.arange(len(rows))
    labels = [r["robot"] for r in rows]
    for i, r in enumerate(rows):
        v = r["top_speed_mm_s_mean"]
        colour = "k" if not r["constants"] else "C0"
        if v is None:  # no stable step: marked on the axis
            a.plot(i, 0, marker="x", color=colour, ms=8)
            continue
        a.errorbar(i, v, yerr=r["top_speed_mm_s_std"] or 0.0, fmt="o", color=colour,
                   capsize=4)
        if r["censored"] == "step_bound":  # the top is higher
            a.annotate("", (i, v * 1.06), (i, v), arrowprops={"arrowstyle": "->",
                                                             "color": colour})
    if band.get("fit_mm_s") is not None:
        a.axhline(band["fit_mm_s"], color="k", lw=0.8, ls="--",
                  label=f"at the fit {band['fit_mm_s']:.0f} mm/s")
    a.axhline(band["paper_mm_s"], color="C2", lw=1.2,
              label=f"paper {band['paper_mm_s']:.0f} mm/s (real ERS-7)")
    if band.get("low_mm_s") is not None:
        a.axhspan(band["low_mm_s"], band["high_mm_s"], color="0.9", zorder=0,
                  label="band over the robots")
    a.set_xticks(x, labels, fontsize=7)
    a.set_ylabel("top stable speed [mm/s] (mean ± std over the trials)")
    top = [r["top_speed_mm_s_mean"] for r in rows if r["top_speed_mm_s_mean"] is not None]
    a.set_ylim(0, 1.15 * max([band["paper_mm_s"], *top]))
    crit = band.get("criterion", "sigma-mu-310")  # a band without one: the former criterion
    limits = band.get("limits", "fit") if "criterion" not in band else band.get("limits")
    a.set_title("top stable speed at the fit and on the posterior's joint draws, criterion "
                f"{crit}" + (f", limits {limits}" if limits else "")
                + " (x: none stable; arrow: at the step bound)", fontsize=8)
    a.legend(fontsize=7, loc="lower right")
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_optimizers(data: dict, path: str | Path) -> Path:
    """The optimiser comparison: best fitness so far (top) and best stable speed so
    far (bottom) against trials, the median over seeds as a line and the range
    over seeds shaded, one colour per optimiser; one column per genome.

    Args:
        data: ``optimizers.json`` of :func:`zmpgait.experiments.optimizers.run_optimizers`
            (per optimiser, ``runs`` with a ``curve`` and a ``stable_curve``: the best
            fitness and best stable speed so far per trial), or of several genomes
            (``genomes``: genome -> such data).
        path: PNG to write.
    """
    import warnings

    path = Path(path)
    columns = data["genomes"] if "genomes" in data else {data.get("genome", ""): data}
    fig, axes = plt.subplots(2, len(columns), figsize=(4.6 * len(columns) + 1.5, 7.5),
                             constrained_layout=True, sharex="col", squeeze=False)
    for c, (genome, d_genome) in enumerate(columns.items()):
        for row, key in enumerate(("curve", "stable_curve")):
            ax = axes[row, c]
            for i, (kind, d) in enumerate(d_genome["optimizers"].items()):
                curves = [r.get(key) for r in d["runs"] if r.get(key)]
                if not curves:
                    continue
                n = min(len(x) for x in curves)
                v = np.array([[np.nan if x is None else x for x in cv[:n]] for cv in curves],
                             float)
                t = np.arange(1, n + 1)
                colour = f"C{i}"
                with warnings.catch_warnings():  # a trial where no seed has a valid one yet
                    warnings.simplefilter("ignore", RuntimeWarning)
                    ax.plot(t, np.nanmedian(v, axis=0), "-", color=colour, lw=1.8,
                            label=f"{kind} (median of {len(curves)} seeds)")
                    ax.fill_between(t, np.nanmin(v, axis=0), np.nanmax(v, axis=0),
                                    color=colour, alpha=0.18, lw=0)
            ax.grid(alpha=0.3)
            if row == 0:
                ax.set_title(f"{genome} genome" if genome else "best fitness so far")
                ax.set_ylabel("best fitness so far  v − δ − σ − μ")
                ax.legend(loc="lower right", fontsize=8)
            else:
                ax.set_xlabel("trials")
                ax.set_ylabel("best stable speed so far [mm/s]")
    fig.suptitle(f"optimisers on {data['budget']} trials each; shaded: range over seeds")
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
