"""The learning curve (the paper's Fig. 4) of a run, and of several runs, from their logs."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from zmpgait.io.safefs import save_figure


def plot_learning_curve(rows: list[dict], summary: dict, path: str | Path) -> Path:
    """Fig. 4 of the paper from a run's generation log.

    Best, median and mean fitness of the population per generation (mean and
    median over the individuals that walked), and the best individual's
    speed on a second axis.

    Args:
        rows: the run's ``generations.jsonl`` records.
        summary: its ``summary.json`` (may be empty), for the seed's fitness.
        path: PNG to write.
    """
    path = Path(path)
    fig, ax = plt.subplots(figsize=(8, 4.8), constrained_layout=True)
    if rows:
        g = np.array([r["generation"] for r in rows])
        for key, style, label in (("best", "-o", "best"), ("median", "-s", "median"),
                                  ("mean", "--", "mean (of those that walked)")):
            ax.plot(g, [r[key] for r in rows], style, ms=3.5, lw=1.5, label=label)
        seed_f = summary.get("seed_fitness")  # the file's: a number, or not drawn
        if isinstance(seed_f, int | float) and not isinstance(seed_f, bool) \
                and np.isfinite(seed_f):
            ax.axhline(seed_f, color="0.5", lw=0.8, ls=":", label=f"seed gait ({seed_f:.0f})")
        ax2 = ax.twinx()
        speed = [r.get("best_speed_mm_s") for r in rows]
        ax2.plot(g, [s if isinstance(s, int | float) and not isinstance(s, bool) else np.nan
                     for s in speed], color="C3", lw=1, alpha=0.7)
        ax2.set_ylabel("best individual's speed [mm/s]", color="C3")
        ax2.tick_params(axis="y", colors="C3")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness  v − δ − σ − μ")
    ax.legend(loc="lower right", fontsize=8)
    genome = summary.get("genome", "")
    genome = genome.replace("$", r"\$") if isinstance(genome, str) else ""  # no mathtext
    trials = rows[-1]["trials"] if rows else 0
    ax.set_title(f"learning curve: {genome} genome, {trials} trials")
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_learning_curves(data_path: str | Path, path: str | Path) -> Path:
    """Fig. 4 for several seeds and both genomes, from ``learning.json``.

    Per genome: the median over seeds of the best and of the mean fitness per
    generation, shaded between the lowest and highest seed.
    """
    import json

    data = json.loads(Path(data_path).read_text())
    fig, ax = plt.subplots(figsize=(8.5, 5), constrained_layout=True)
    colours = {"zmp": "C0", "kinematic": "C1"}
    for genome, d in data["genomes"].items():
        runs = d["runs"]
        n = min(len(r["generations"]) for r in runs)
        g = np.arange(n)
        for key, style, alpha in (("best", "-", 0.2), ("mean", "--", 0.1)):
            v = np.array([[row[key] for row in r["generations"][:n]] for r in runs])
            ax.plot(g, np.median(v, axis=0), style, color=colours.get(genome),
                    label=f"{genome}: {key} (median of {len(runs)} seeds)")
            ax.fill_between(g, v.min(axis=0), v.max(axis=0), color=colours.get(genome),
                            alpha=alpha, lw=0)
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness  v − δ − σ − μ")
    ax.set_title(f"learning curves, population {data['population']}, shaded: range over seeds")
    ax.legend(loc="lower right", fontsize=8)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return Path(path)
