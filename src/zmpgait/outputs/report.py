"""One report of the experiments: a self-contained HTML page and Markdown.

``zmpgait report RUN_DIR... --out DIR`` reads the experiment folders it is
given (learning, weights, start, psd, terrain, topspeed; recognised by their
data files), and writes ``DIR/report.md`` (figures and videos beside it) and
``DIR/report.html`` (everything embedded). Every section shows our numbers
beside the paper's and the configuration and seeds that produced them; the
page opens with the verdict on each of the paper's four claims
(:mod:`zmpgait.experiments.verdicts`, also ``verdicts.json``). With a
learning folder, short videos of both best gaits on flat carpet and on a stick
field are rendered (skipped, with a note, if no offscreen GL is available).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from zmpgait.errors import ParameterError
from zmpgait.outputs.page import Block, write_page


def _learning(d: Path) -> list[Block]:
    data = json.loads((d / "learning.json").read_text())
    rows = [["genome", "seeds", "best fitness, median [min, max]", "best speed of each seed",
             "draws screened as infeasible (per seed)"]]
    for genome, g in data["genomes"].items():
        speeds = ", ".join(f"{r['best_speed_mm_s']:.0f}" for r in g["runs"])
        screened = ", ".join(f"{100 * r.get('screened_share', 0.0):.0f} %" for r in g["runs"])
        rows.append([genome, str(len(g["runs"])),
                     f"{g['best_fitness_median']:.1f} [{g['best_fitness_min']:.1f}, "
                     f"{g['best_fitness_max']:.1f}]", f"{speeds} mm/s", screened])
    return [("h2", "Learning curves (paper Fig. 4)"),
            ("p", f"Both genomes evolved by the same GA, population {data['population']}, "
                  f"{data['generations']} generations, seeds {data['seeds']}. The paper shows "
                  "one run of the ZMP genome on the real robot: the best rises monotonically, "
                  "the mean does not, convergence is quick."),
            ("img", d / "learning_curves.png"), ("table", rows)]


def _psd(d: Path) -> list[Block]:
    data = json.loads((d / "psd.json").read_text())
    band = data["config"]["band"]
    rows = [["gait", "measured speed", f"band power {band[0]:g}-{band[1]:g} Hz, x / y / z / "
             "magnitude [(m/s²)²]", "total power, magnitude"]]
    for name, g in data["gaits"].items():
        bp = " / ".join(f"{m:.2f} ± {s:.2f}" for m, s in zip(g["band_mean"], g["band_std"],
                                                             strict=True))
        rows.append([name, f"{g['matched_speed_mm_s']:.0f} mm/s", bp,
                     f"{g['total_mean'][3]:.2f} ± {g['total_std'][3]:.2f}"])
    cadence = (f"at one period, {data['period_s']:.3f} s (same cadence)"
               if data.get("cadence") == "matched" else
               "each at its own period" + (f" ({data['note']})" if data.get("note") else ""))
    blocks: list[Block] = [
        ("h2", "Acceleration spectra (paper Fig. 5)"),
        ("p", f"Both gaits brought to {data['config']['speed']:.0f} mm/s measured on flat "
              f"carpet, {cadence}; {data['config']['trials']} seeded trials each; Welch PSD "
              "of the body accelerometer. The paper: the ZMP gait's vibration is clearly "
              "lower."),
        ("img", d / "psd.png")]
    if (d / "psd.md").exists():  # band powers below / above 1.5 f0 and the period sweep
        blocks.append(("md", (d / "psd.md").read_text()))
        if (d / "psd_periods.png").exists():
            blocks.append(("img", d / "psd_periods.png"))
    else:
        blocks.append(("table", rows))
    if "ratio" in data:
        r = data["ratio"]
        blocks.append(("p", f"Band-power ratio {r['of']} (x, y, z, magnitude): "
                            + ", ".join(f"{m:.2f} [{lo:.2f}, {hi:.2f}]" for m, lo, hi in
                                        zip(r["band_of_means"], r["band_min"], r["band_max"],
                                            strict=True))
                            + " (ratio of means [lowest, highest per-trial ratio])."))
    own = data.get("own_cadence")
    if own and own.get("ratio"):
        periods = ", ".join(f"{n} {g['period_s']:.3f} s" for n, g in own["gaits"].items())
        blocks.append(("p", f"At their own evolved periods ({periods}) the ratio is "
                            + ", ".join(f"{m:.2f}" for m in own["ratio"]["band_of_means"])
                            + " (x, y, z, magnitude)."))
    return blocks


def _weights(d: Path) -> list[Block]:
    blocks: list[Block] = [("h2", "Fitness-weight study"),
                           ("p", "The learning experiment under several weightings of the "
                                 "fitness terms; per weighting, which genome reaches the "
                                 "higher best fitness over the seeds."),
                           ("md", (d / "weights.md").read_text())]
    if (d / "weights.png").exists():
        blocks.append(("img", d / "weights.png"))
    return blocks


def _start(d: Path) -> list[Block]:
    return [("h2", "Start transient"), ("md", (d / "start.md").read_text()),
            ("img", d / "start.png")]


def _terrain(d: Path) -> list[Block]:
    blocks: list[Block] = [("h2", "Uneven ground (paper Table 1: loose sticks; fixed sticks "
                                  "as a sensitivity row)"),
                           ("md", (d / "terrain.md").read_text())]
    if (d / "terrain_diameter.png").exists():
        blocks.append(("img", d / "terrain_diameter.png"))
    return blocks


def _topspeed(d: Path) -> list[Block]:
    blocks: list[Block] = [("h2", "Top speed"), ("md", (d / "topspeed.md").read_text())]
    if (d / "topspeed_band.png").exists():
        blocks.append(("img", d / "topspeed_band.png"))
    return blocks


KINDS = {"learning.json": _learning, "weights.json": _weights, "start.json": _start,
         "psd.json": _psd, "terrain.json": _terrain, "topspeed.json": _topspeed}


def _videos(learning: Path, out: Path) -> list[Block]:
    from zmpgait.experiments.walk import run_walk
    from zmpgait.gait.io import load_gait
    from zmpgait.io.progress import bar
    from zmpgait.outputs.render.video import VideoError, render_video
    from zmpgait.sim.terrain import StickField
    from zmpgait.sim.trial import Simulator, TrialConfig
    from zmpgait.sim.world import World, scene_xml

    blocks: list[Block] = [("h2", "The best gaits")]
    worlds = {"flat carpet": World(), "stick field": World(sticks=StickField(), terrain_seed=1)}
    todo = [(g, label, world) for g in ("zmp", "kinematic") for label, world in worlds.items()]
    with bar(len(todo), "report videos", unit="video") as pbar:
        for genome, label, world in todo:
            gait = load_gait(learning / f"best_{genome}.toml")
            path = out / f"best_{genome}_{label.replace(' ', '_')}.mp4"
            try:
                with Simulator(world=world, nthread=0) as sim:
                    r = run_walk(gait, trial=TrialConfig(duration=6.0), sim=sim)
                render_video(scene_xml(None, world), r.trace.t, r.trace.qpos, path,
                             width=480, height=360)
                blocks.append(("video", (path, f"best {genome} gait on the {label}: "
                                               f"{r.metrics.speed_mm_s:.0f} mm/s")))
            except VideoError as exc:
                blocks.append(("p", f"(video of the {genome} gait skipped: {exc})"))
            pbar.update()
    return blocks


SMOKE_BANNER = ("Smoke run: every experiment at a tiny scale (a few trials per cell, one "
                "generation) to test the pipeline. Its numbers and verdicts are not results; "
                "`make paper` gives them.")
"""The banner at the top of a report of ``zmpgait paper --scale smoke``."""


def paper_scale(run_dirs: list[Path]) -> str | None:
    """The scale (``paper`` or ``smoke``) recorded in the ``paper.json`` beside the folders."""
    for d in run_dirs:
        f = d.parent / "paper.json"
        if f.is_file():
            try:
                scale = json.loads(f.read_text()).get("scale")
            except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError):
                continue
            if isinstance(scale, str):
                return scale
    return None


def experiment_blocks(run_dirs: list[Path], out: Path, videos: bool = True,
                      scale: str | None = None) -> list[Block]:
    """The report of experiment folders: the verdicts, then each experiment's section."""
    from zmpgait.experiments.verdicts import claims, claims_json, format_claims, gather
    from zmpgait.io.jsonio import atomic_write, write_json
    from zmpgait.io.provenance import describe, provenance

    scale = scale or paper_scale(run_dirs)
    smoke = scale == "smoke"
    out.mkdir(parents=True, exist_ok=True)
    blocks: list[Block] = [("h1", "zmpgait: the paper's experiments in simulation")]
    if smoke:
        blocks.append(("banner", SMOKE_BANNER))
    blocks.append(("p", f"Report made by {describe(provenance())}."))
    found_claims = claims(gather(run_dirs))
    if found_claims:
        table = format_claims(found_claims, smoke=smoke)
        blocks += [("h2", "What agrees with the paper and what does not"), ("md", table)]
        write_json(out / "verdicts.json", {"scale": scale or "unknown",
                                           "claims": claims_json(found_claims)})
        atomic_write(out / "verdicts.md", table)
    learning = None
    for d in run_dirs:
        for f in [f for f in KINDS if (d / f).exists()]:
            blocks += KINDS[f](d)
            data = json.loads((d / f).read_text())
            blocks.append(("code", ("configuration", json.dumps(data.get("config", {
                k: data[k] for k in ("seeds", "population", "generations") if k in data}),
                indent=1))))
            if "provenance" in data:
                blocks.append(("p", f"Data of {d.name}/{f} made by "
                                    f"{describe(data['provenance'])}."))
            if f == "learning.json":
                learning = d
    if videos and learning is not None:
        blocks += _videos(learning, out)
    return blocks


def _expand(folder: Path) -> list[Path]:
    """A paper folder (``paper.json``) stands for its experiment sub-folders."""
    if (folder / "paper.json").is_file() and not any((folder / f).exists() for f in KINDS):
        return [d for d in sorted(folder.iterdir())
                if d.is_dir() and any((d / f).exists() for f in KINDS)]
    return [folder]


def build_report(run_dirs: list[Path], out: Path | None = None, videos: bool = True,
                 scale: str | None = None,
                 log: Callable[[str], None] = lambda s: None) -> tuple[Path, Path]:
    """Write ``report.md`` and ``report.html`` (self-contained) into ``out``; return them.

    ``run_dirs`` are experiment folders (one report with the verdicts; a
    ``zmpgait paper`` folder stands for its experiments), or one evolution run
    folder, or one walk folder (:mod:`zmpgait.outputs.run_page`). ``out``
    defaults to ``report/`` inside the one folder given, else ``runs/report``.

    Raises:
        ParameterError: a folder is none of these, or evolve/walk folders are mixed
            with others.
    """
    from zmpgait.outputs.run_page import evolve_blocks, is_evolve_run, is_walk_folder, walk_blocks

    if not run_dirs:
        raise ParameterError("report: give at least one run or experiment folder")
    for d in run_dirs:
        if not d.is_dir():
            raise ParameterError(f"{d} is not a folder")
    single = [d for d in run_dirs if is_evolve_run(d) or is_walk_folder(d)]
    if single and len(run_dirs) > 1:
        raise ParameterError(f"{single[0]} is a run of its own: report it alone "
                             "(one page per evolve or walk run)")
    if out is None:
        out = run_dirs[0] / "report" if len(run_dirs) == 1 else Path("runs/report")
    if single:
        d = single[0]
        if is_evolve_run(d):
            blocks, title = evolve_blocks(d, out, videos, log), f"zmpgait run {d.name}"
        else:
            blocks, title = walk_blocks(d, out, videos, log), f"zmpgait walk {d.name}"
        return write_page(blocks, out, "report", title)
    dirs = [e for d in run_dirs for e in _expand(d)]
    for d in dirs:
        if not any((d / f).exists() for f in KINDS):
            raise ParameterError(
                f"{d} is not a run: no experiment data (one of {', '.join(KINDS)}), no "
                "evolve run (config.toml and generations.jsonl), no walk (metrics.json, "
                "gait.toml, trace.npz)")
    return write_page(experiment_blocks(dirs, out, videos, scale), out, "report",
                      "zmpgait report")


__all__ = ["SMOKE_BANNER", "build_report", "experiment_blocks", "paper_scale"]
