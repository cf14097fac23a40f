"""The page of one run: an evolution's run folder or a walk's output folder.

``zmpgait report RUN`` on the folder ``zmpgait evolve --out`` writes (or
``make evolve``'s ``runs/default``) makes :func:`evolve_blocks`: the run's
state (finished, stopped, or running now), the seed's and the best gait's
fitness and its terms, the learning curve, the best gait walking (the run's
own ``best.mp4``, or one rendered from ``best_gait.toml``), the check of the
best gait, the gait's parameters, the configuration and the provenance. On
the folder ``zmpgait walk --out`` writes, :func:`walk_blocks`: the walk's
metrics, its figure, a video rendered from its recorded trace and the gait.

A folder is read, never trusted: each file is read as the folder's own (a
symbolic link in it is refused with one line naming it, never followed out
of it; a FIFO is refused, not waited on), each field is checked where it is
used (a field of another kind shows as "–" or as text), and every string from
the folder goes into the page as text (:func:`~zmpgait.outputs.page.text`,
:func:`~zmpgait.outputs.page.code`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from zmpgait.io.readers import own_file
from zmpgait.outputs.page import Block, code, text

TERM_SYMBOLS = {"speed": "v", "direction_deviation": "δ", "accel_change": "σ",
                "frame_loss": "μ"}
"""The fitness terms' symbols, as the paper writes ``v - δ - σ - μ``."""

UNIT_WORDS = {"deg": "°", "m/s^2/reading": "m/s² per reading", "m/s^3": "m/s³", "1": ""}
OPTIMIZERS = {"ga": "the paper's elitist GA", "cmaes": "CMA-ES",
              "policy-gradient": "the policy-gradient optimiser"}
"""Units of the fitness record as a page writes them."""


def is_evolve_run(folder: Path) -> bool:
    """Whether ``folder`` is an evolution's run folder (its config and generation log)."""
    return (folder / "config.toml").is_file() and (folder / "generations.jsonl").is_file()


def is_walk_folder(folder: Path) -> bool:
    """Whether ``folder`` holds a walk's outputs (``zmpgait walk --out``)."""
    return all((folder / f).is_file() for f in ("metrics.json", "gait.toml", "trace.npz"))


def _json(path: Path) -> dict[str, Any]:
    from zmpgait.io.readers import read_json

    return read_json(path, "a JSON object", follow=False)


def _text(path: Path) -> str:
    from zmpgait.io.readers import TOML_MAX, read_text

    return read_text(path, "a text file", TOML_MAX, follow=False)  # a gait or a config


def _dict(v: Any) -> dict[str, Any]:
    """``v`` if it is an object (a table), else an empty one: a file's field of
    another kind is left out, not indexed."""
    return v if isinstance(v, dict) else {}


def _num(v: Any, fmt: str = ".1f", unit: str = "") -> str:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return "–"
    text = f"{v:{fmt}}"
    if float(text) == 0.0:
        text = text.lstrip("+-")  # "-0.00" is a zero
    return text + ("" if not unit else unit if unit == "°" else f" {unit}")


def terms_table(terms: dict[str, Any]) -> list[list[str]]:
    """The fitness record's terms as table rows: symbol, value, weight, contribution."""
    rows = [["term", "value", "weight", "contribution to the fitness"]]
    for name, t in terms.items():
        if not isinstance(t, dict):
            continue
        label = f"{TERM_SYMBOLS[name]} ({name.replace('_', ' ')})" if name in TERM_SYMBOLS \
            else name.replace("_", " ")
        unit = str(t.get("unit", ""))
        rows.append([label, _num(t.get("value"), ".3g", UNIT_WORDS.get(unit, unit)),
                     _num(t.get("weight"), "g"), _num(t.get("contribution"), "+.2f")])
    return rows


def provenance_blocks(prov: Any, what: str) -> list[Block]:
    """A line saying which software made ``what``, and the whole record folded."""
    from zmpgait.io.provenance import describe

    if not isinstance(prov, dict):
        return [("p", f"{what}: no provenance recorded.")]
    return [("p", f"{what} was made by {text(describe(prov))}."),
            ("code", ("provenance", json.dumps(prov, indent=1)))]


def _state(run: Path) -> tuple[str, dict[str, Any]]:
    from zmpgait.evolution.runs import read_run

    row = read_run(run).row()
    done, total = row.get("generations_done"), row.get("generations")
    status = str(row.get("status"))
    done, total = text(done), text(total)
    if status == "finished":
        line = f"Finished: {done} generations, {text(row.get('trials'))} trials."
    elif status == "running":
        line = (f"**Running now** (a process holds its lock): generation {done} of {total} "
                "so far; this page shows the run as it stood when the page was made.")
    else:
        line = (f"**Stopped** after generation {done} of {total}; "
                f"{code(f'zmpgait evolve --resume {run}')} continues it exactly.")
    return line, row


def evolve_blocks(run: Path, out: Path, videos: bool = True,
                  log: Callable[[str], None] = lambda s: None) -> list[Block]:
    """The page of an evolution's run folder ``run``; figures made for it go to ``out``."""
    import tomllib

    from zmpgait.evolution.runfolder import plot_run

    line, row = _state(run)  # reads the config, the log and the summary, checked
    summary = _json(run / "summary.json") if os.path.lexists(run / "summary.json") else {}
    config_text = _text(run / "config.toml")
    cfg = tomllib.loads(config_text)  # read_run parsed it already
    r = _dict(cfg.get("run"))
    kind = str(_dict(cfg.get("optimizer")).get("kind", "ga"))
    seed_gait = summary.get("seed_gait") or r.get("seed_gait") or r.get("preset") or "its seed"
    blocks: list[Block] = [
        ("h1", f"zmpgait evolve run: {run.name}"),
        ("p", f"Run folder {code(run)}: the {text(r.get('genome'))} genome evolved from "
              f"{text(seed_gait)} by {text(OPTIMIZERS.get(kind, kind))}, population "
              f"{text(row.get('population'))}, seed {text(row.get('seed'))}, under the fitness "
              "v − δ − σ − μ: v the speed [mm/s], δ the direction error [°], σ the "
              "accelerometer change between readings [m/s² per reading], μ the rate of "
              "camera frames lost to blur."),
        ("p", line)]
    if summary:
        rows = [["", "fitness", "speed"],
                ["seed gait", _num(summary.get("seed_fitness")),
                 _num(summary.get("seed_speed_mm_s"), ".0f", "mm/s")],
                ["best gait", _num(summary.get("best_fitness")),
                 _num(summary.get("best_speed_mm_s"), ".0f", "mm/s")]]
        blocks += [("h2", "Result"), ("table", rows)]
        invalid = _dict(summary.get("invalid_trials"))
        blocks.append(("p", f"{text(summary.get('trials'))} trials in "
                            f"{_num(summary.get('wall_s'), '.1f', 's')} "
                            f"({_num(summary.get('trials_per_s'), '.1f')} trials/s); "
                            f"{text(summary.get('screened', 0))} of "
                            f"{text(summary.get('drawn', 0))} drawn "
                            "gaits screened out as infeasible before a trial"
                            + ("; trials that scored nothing: " + ", ".join(
                                f"{text(n)} {text(k)}" for k, n in invalid.items())
                               if invalid else "")
                            + "."))
        if isinstance(summary.get("best_terms"), dict):
            blocks += [("h2", "The best gait's fitness terms"),
                       ("table", terms_table(summary["best_terms"]))]
    else:
        blocks += [("h2", "Result so far"),
                   ("p", f"Best fitness so far {_num(row.get('best_fitness'))}, "
                         f"{_num(row.get('best_speed_mm_s'), '.0f', 'mm/s')}; the summary, "
                         "the check and the video come when the run finishes.")]
    curve = run / "learning_curve.png"  # the run's own; a link there is refused
    if not os.path.lexists(curve):
        out.mkdir(parents=True, exist_ok=True)
        curve = plot_run(run, out / "learning_curve.png")
    blocks += [("h2", "Learning curve"),
               ("p", "Best, median and mean fitness of each generation (the mean and "
                     "median over the gaits that walked), and the best gait's speed."),
               ("img", curve)]
    best = run / "best_gait.toml"
    if os.path.lexists(best):
        own_file(best, "best gait")
        blocks += [("h2", "The best gait walking")]
        blocks += _best_video(run, best, out, videos, log)
        check = summary.get("check")
        if isinstance(check, dict):
            blocks.append(("p", _check_line(check)))
        blocks.append(("code", ("best gait (best_gait.toml)", _text(best))))
    blocks += [("h2", "Configuration and provenance"),
               ("code", ("configuration (config.toml)", config_text))]
    blocks += provenance_blocks(summary.get("provenance"), "The run")
    return blocks


def _check_line(check: dict[str, Any]) -> str:
    return (f"The check: the best gait walked {text(check.get('trials'))} perturbed trials "
            f"(start heading and joints jittered): {text(check.get('falls'))} falls, "
            f"{_num(check.get('speed_mm_s_mean'), '.0f')} ± "
            f"{_num(check.get('speed_mm_s_std'), '.0f')} mm/s, δ "
            f"{_num(check.get('direction_deviation_deg_mean'), '.1f')}° on average, in the "
            f"lane in {_percent(check.get('in_lane_fraction'))} of the trials: "
            f"{_verdict(check)}.")


def _percent(v: Any) -> str:
    """A fraction as a whole percentage (``80 %``), or "–" where it is not a number."""
    number = isinstance(v, int | float) and not isinstance(v, bool)
    return _num(100 * v if number else None, ".0f", "%")


def _verdict(check: dict[str, Any]) -> str:
    """The check's verdict, as ``zmpgait evolve`` prints it."""
    stable = check.get("stable")
    if stable is True:
        return "stable"
    if stable is False:
        return f"not stable ({text(check.get('reason') or 'no reason given')})"
    return "no verdict recorded"


def _best_video(run: Path, best: Path, out: Path, videos: bool,
                log: Callable[[str], None]) -> list[Block]:
    own = sorted(run.glob("*.mp4"))  # read as the run's own files (page.py): no link, no FIFO
    if own:
        return [("video", (own[0], f"{own[0].name}: the best gait, as the run rendered it"))]
    if not videos:
        return [("p", "(no video: the run rendered none and --no-videos was given)")]
    from zmpgait.experiments.walk import run_walk
    from zmpgait.gait.io import load_gait
    from zmpgait.outputs.render.video import VideoError, render_video
    from zmpgait.sim.trial import Simulator, TrialConfig
    from zmpgait.sim.world import World, scene_xml

    log("rendering the best gait's video")
    path = out / "best.mp4"
    try:
        with Simulator(world=World(), nthread=0) as sim:
            r = run_walk(load_gait(best), trial=TrialConfig(duration=6.0), sim=sim)
        out.mkdir(parents=True, exist_ok=True)
        render_video(scene_xml(None, World()), r.trace.t, r.trace.qpos, path,
                     width=480, height=360)
    except VideoError as exc:
        return [("p", f"(video skipped: {exc})")]
    return [("video", (path, f"the best gait on the flat carpet, 6 s: "
                             f"{r.metrics.speed_mm_s:.0f} mm/s"))]


def walk_blocks(folder: Path, out: Path, videos: bool = True,
                log: Callable[[str], None] = lambda s: None) -> list[Block]:
    """The page of a walk's output folder (``zmpgait walk --out``)."""
    m = _json(folder / "metrics.json")
    blocks: list[Block] = [
        ("h1", f"zmpgait walk: {m.get('gait', folder.name)}"),
        ("p", f"Folder {code(folder)}: one trial of the gait {text(m.get('gait'))} "
              f"({text(m.get('planner'))} planner), commanded "
              f"{_num(m.get('planned_speed_mm_s'), '.0f', 'mm/s')}, on the flat carpet."),
        ("h2", "Metrics"),
        ("table", [["metric", "value"],
                   ["speed v", _num(m.get("speed_mm_s"), ".1f", "mm/s")],
                   ["direction error δ", _num(m.get("direction_deviation_deg"), ".2f", "°")],
                   ["accelerometer change σ", _num(m.get("accel_change"), ".3g",
                                                   "m/s² per reading")],
                   ["camera frame loss μ", _num(m.get("frame_loss"), ".3g")],
                   ["fell", "yes" if m.get("fell") else "no"],
                   ["fitness v − δ − σ − μ", _num(m.get("fitness"), ".2f")]])]
    if os.path.lexists(folder / "walk.png"):  # the walk's own; a link there is refused
        blocks += [("h2", "The walk"),
                   ("p", "The body's path from above, the forward speed, the "
                         "accelerometer and the paws' contacts."),
                   ("img", folder / "walk.png")]
    if videos:
        blocks += _walk_video(folder, out, log)
    blocks += [("h2", "Gait and provenance"),
               ("code", ("gait (gait.toml)", _text(folder / "gait.toml"))),
               ("code", ("metrics (metrics.json)", json.dumps(
                   {k: v for k, v in m.items() if k != "provenance"}, indent=1)))]
    blocks += provenance_blocks(m.get("provenance"), "The walk")
    return blocks


def _walk_video(folder: Path, out: Path, log: Callable[[str], None]) -> list[Block]:
    from zmpgait.outputs.render.video import VideoError, render_video
    from zmpgait.outputs.view import load_trace
    from zmpgait.sim.world import World, scene_xml

    own = sorted(folder.glob("*.mp4"))
    if own:
        return [("video", (own[0], f"{own[0].name}"))]
    log("rendering the walk's video from its trace")
    t, qpos = load_trace(own_file(folder / "trace.npz", "trace"))
    out.mkdir(parents=True, exist_ok=True)
    try:
        path = render_video(scene_xml(None, World()), t, qpos, out / "walk.mp4",
                            width=480, height=360)
    except VideoError as exc:
        return [("p", f"(video skipped: {exc})")]
    return [("video", (path, "the recorded trial, replayed"))]


__all__ = ["evolve_blocks", "is_evolve_run", "is_walk_folder", "terms_table", "walk_blocks"]
