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

The folders are read, never trusted: every file through
:mod:`zmpgait.io.readers` as its folder's own (a symbolic link is refused with
one line naming it, a FIFO is refused, not waited on), the fields each
section indexes checked first (:data:`SPECS`, one line naming the file and the
field), and every string written into the page as text.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from zmpgait.errors import ParameterError
from zmpgait.io.readers import JSON_MAX, Number, check_fields, own_file, read_json, read_text
from zmpgait.outputs.page import Block, text, write_page

_MD_MAX = 16 << 20
"""Largest experiment Markdown file read [bytes] (the project's are a few kB)."""

SPECS: dict[str, Any] = {
    "learning.json": {
        "genomes": {str: {"runs": [{"best_speed_mm_s": Number, "screened_share?": Number}],
                          "best_fitness_median": Number, "best_fitness_min": Number,
                          "best_fitness_max": Number}},
        "population": None, "generations": None, "seeds": None},
    "psd.json": {
        "config": {"band": [Number, 2], "speed": Number, "trials": None},
        "gaits": {str: {"matched_speed_mm_s": Number, "band_mean": [Number, 4],
                        "band_std": [Number, 4], "total_mean": [Number, 4],
                        "total_std": [Number, 4]}},
        "period_s?": Number, "note?": None,
        "ratio?": {"of": None, "band_of_means": [Number], "band_min": [Number],
                   "band_max": [Number]},
        "own_cadence?": {"gaits?": {str: {"period_s": Number}},
                         "ratio?": {"band_of_means": [Number]}}},
}
"""The fields each experiment record's section reads, checked before it reads them
(:func:`~zmpgait.io.readers.check_fields`); the other records' sections read
their Markdown and, as every record's, the optional ``config`` and ``provenance``."""


def _data(d: Path, name: str) -> dict[str, Any]:
    """An experiment record ``d/name``: its folder's own file, a JSON object, its
    fields checked against :data:`SPECS`."""
    f = d / name
    data = read_json(f, "experiment file", follow=False,
                     expected=f"the {name} record of an experiment (an object)")
    return check_fields(data, SPECS.get(name), f"experiment file {f}")


def _markdown(f: Path) -> str:
    return read_text(f, "experiment file", _MD_MAX, follow=False, expected="Markdown text")


def _has(f: Path) -> bool:
    """Whether ``f`` is there (a link too: it is refused when read, not passed over)."""
    return os.path.lexists(f)


def _learning(d: Path) -> list[Block]:
    data = _data(d, "learning.json")
    rows = [["genome", "seeds", "best fitness, median [min, max]", "best speed of each seed",
             "draws screened as infeasible (per seed)"]]
    for genome, g in data["genomes"].items():
        speeds = ", ".join(f"{r['best_speed_mm_s']:.0f}" for r in g["runs"])
        screened = ", ".join(f"{100 * r.get('screened_share', 0.0):.0f} %" for r in g["runs"])
        rows.append([genome, str(len(g["runs"])),
                     f"{g['best_fitness_median']:.1f} [{g['best_fitness_min']:.1f}, "
                     f"{g['best_fitness_max']:.1f}]", f"{speeds} mm/s", screened])
    return [("h2", "Learning curves (paper Fig. 4)"),
            ("p", f"Both genomes evolved by the same GA, population "
                  f"{text(data['population'])}, {text(data['generations'])} generations, "
                  f"seeds {text(data['seeds'])}. The paper shows "
                  "one run of the ZMP genome on the real robot: the best rises monotonically, "
                  "the mean does not, convergence is quick."),
            ("img", d / "learning_curves.png"), ("table", rows)]


def _psd(d: Path) -> list[Block]:
    data = _data(d, "psd.json")
    band = data["config"]["band"]
    rows = [["gait", "measured speed", f"band power {band[0]:g}-{band[1]:g} Hz, x / y / z / "
             "magnitude [(m/s²)²]", "total power, magnitude"]]
    for name, g in data["gaits"].items():
        bp = " / ".join(f"{m:.2f} ± {s:.2f}" for m, s in zip(g["band_mean"], g["band_std"],
                                                             strict=False))
        rows.append([name, f"{g['matched_speed_mm_s']:.0f} mm/s", bp,
                     f"{g['total_mean'][3]:.2f} ± {g['total_std'][3]:.2f}"])
    cadence = (f"at one period, {data['period_s']:.3f} s (same cadence)"
               if data.get("cadence") == "matched" and data.get("period_s") is not None else
               "each at its own period"
               + (f" ({text(data['note'])})" if data.get("note") else ""))
    blocks: list[Block] = [
        ("h2", "Acceleration spectra (paper Fig. 5)"),
        ("p", f"Both gaits brought to {data['config']['speed']:.0f} mm/s measured on flat "
              f"carpet, {cadence}; {text(data['config']['trials'])} seeded trials each; "
              "Welch PSD "
              "of the body accelerometer. The paper: the ZMP gait's vibration is clearly "
              "lower."),
        ("img", d / "psd.png")]
    if _has(d / "psd.md"):  # band powers below / above 1.5 f0 and the period sweep
        blocks.append(("md", _markdown(d / "psd.md")))
        if _has(d / "psd_periods.png"):
            blocks.append(("img", d / "psd_periods.png"))
    else:
        blocks.append(("table", rows))
    if data.get("ratio"):
        r = data["ratio"]
        blocks.append(("p", f"Band-power ratio {text(r['of'])} (x, y, z, magnitude): "
                            + ", ".join(f"{m:.2f} [{lo:.2f}, {hi:.2f}]" for m, lo, hi in
                                        zip(r["band_of_means"], r["band_min"], r["band_max"],
                                            strict=False))
                            + " (ratio of means [lowest, highest per-trial ratio])."))
    own = data.get("own_cadence")
    if own and own.get("ratio"):
        periods = ", ".join(f"{text(n)} {g['period_s']:.3f} s"
                            for n, g in (own.get("gaits") or {}).items())
        blocks.append(("p", f"At their own evolved periods ({periods}) the ratio is "
                            + ", ".join(f"{m:.2f}" for m in own["ratio"]["band_of_means"])
                            + " (x, y, z, magnitude)."))
    return blocks


def _weights(d: Path) -> list[Block]:
    blocks: list[Block] = [("h2", "Fitness-weight study"),
                           ("p", "The learning experiment under several weightings of the "
                                 "fitness terms; per weighting, which genome reaches the "
                                 "higher best fitness over the seeds."),
                           ("md", _markdown(d / "weights.md"))]
    if _has(d / "weights.png"):
        blocks.append(("img", d / "weights.png"))
    return blocks


def _start(d: Path) -> list[Block]:
    return [("h2", "Start transient"), ("md", _markdown(d / "start.md")),
            ("img", d / "start.png")]


def _terrain(d: Path) -> list[Block]:
    blocks: list[Block] = [("h2", "Uneven ground (paper Table 1: loose sticks; fixed sticks "
                                  "as a sensitivity row)"),
                           ("md", _markdown(d / "terrain.md"))]
    if _has(d / "terrain_diameter.png"):
        blocks.append(("img", d / "terrain_diameter.png"))
    return blocks


def _topspeed(d: Path) -> list[Block]:
    blocks: list[Block] = [("h2", "Top speed"), ("md", _markdown(d / "topspeed.md"))]
    if _has(d / "topspeed_band.png"):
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
            gait = load_gait(own_file(learning / f"best_{genome}.toml", "best gait"))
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
        if _has(f):
            try:
                scale = read_json(f, "paper record", limit=JSON_MAX, follow=False).get("scale")
            except ParameterError:  # a link, a FIFO, not an object: no scale said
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
        for f in [f for f in KINDS if _has(d / f)]:
            data = _data(d, f)  # first: a record that is not one is refused before its page
            blocks += KINDS[f](d)
            blocks.append(("code", ("configuration", json.dumps(data.get("config", {
                k: data[k] for k in ("seeds", "population", "generations") if k in data}),
                indent=1))))
            if isinstance(data.get("provenance"), dict):
                blocks.append(("p", f"Data of {text(f'{d.name}/{f}')} made by "
                                    f"{text(describe(data['provenance']))}."))
            if f == "learning.json":
                learning = d
    if videos and learning is not None:
        blocks += _videos(learning, out)
    return blocks


def _expand(folder: Path) -> list[Path]:
    """A paper folder (``paper.json``) stands for its experiment sub-folders."""
    if _has(folder / "paper.json") and not any(_has(folder / f) for f in KINDS):
        return [d for d in sorted(folder.iterdir())  # its own sub-folders, not links
                if d.is_dir() and not d.is_symlink() and any(_has(d / f) for f in KINDS)]
    return [folder]


REPORT_NAMES = ("report.md", "report.html", "verdicts.json", "verdicts.md", "*.png", "*.mp4")
"""What a report folder holds (an older zmpgait's, without its marker: ``--force``)."""
REPORT_FOLDER = {"kind": "report", "names": REPORT_NAMES, "required": ("report.html",)}
"""A report folder, for :func:`~zmpgait.io.safefs.claim_folder`."""


def build_report(run_dirs: list[Path], out: Path | None = None, videos: bool = True,
                 scale: str | None = None,
                 log: Callable[[str], None] = lambda s: None,
                 force: bool = False) -> tuple[Path, Path]:
    """Write ``report.md`` and ``report.html`` (self-contained) into ``out``; return them.

    ``out`` is a new or empty folder or a report folder (its ``.zmpgait-report``
    marker; ``force``: also one an older zmpgait's report left, holding only a
    report's files).

    ``run_dirs`` are experiment folders (one report with the verdicts; a
    ``zmpgait paper`` folder stands for its experiments), or one evolution run
    folder, or one walk folder (:mod:`zmpgait.outputs.run_page`). ``out``
    defaults to ``report/`` inside the one folder given, else ``runs/report``.

    Raises:
        ParameterError: a folder is none of these, or evolve/walk folders are mixed
            with others.
        UnsafeWrite: ``out`` holds files that are not a report's (named); nothing
            is written.
    """
    from zmpgait.io.safefs import check_folder, claim_folder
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
    check_folder(out, **REPORT_FOLDER, force=force)
    if single:
        claim_folder(out, **REPORT_FOLDER, force=force)
        d = single[0]
        if is_evolve_run(d):
            blocks, title = evolve_blocks(d, out, videos, log), f"zmpgait run {d.name}"
        else:
            blocks, title = walk_blocks(d, out, videos, log), f"zmpgait walk {d.name}"
        return write_page(blocks, out, "report", title)
    dirs = [e for d in run_dirs for e in _expand(d)]
    for d in dirs:
        if not any(_has(d / f) for f in KINDS):
            raise ParameterError(
                f"{d} is not a run: no experiment data (one of {', '.join(KINDS)}), no "
                "evolve run (config.toml and generations.jsonl), no walk (metrics.json, "
                "gait.toml, trace.npz)")
    claim_folder(out, **REPORT_FOLDER, force=force)
    return write_page(experiment_blocks(dirs, out, videos, scale), out, "report",
                      "zmpgait report")


__all__ = ["REPORT_NAMES", "SMOKE_BANNER", "build_report", "experiment_blocks", "paper_scale"]
