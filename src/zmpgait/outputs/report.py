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

import base64
import html
import json
import re
import shutil
from pathlib import Path
from typing import Any

from zmpgait.errors import ParameterError

Block = tuple[str, Any]  # ("h2"|"p"|"table"|"img"|"video"|"code", content)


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


def build_report(run_dirs: list[Path], out: Path, videos: bool = True) -> tuple[Path, Path]:
    """Write report.md and report.html into ``out``; return their paths."""
    from zmpgait.experiments.verdicts import claims, claims_json, format_claims, gather
    from zmpgait.io.jsonio import write_json
    from zmpgait.io.provenance import describe, provenance

    for d in run_dirs:
        if not any((d / f).exists() for f in KINDS):
            raise ParameterError(f"{d} holds no experiment data (one of {', '.join(KINDS)})")
    out.mkdir(parents=True, exist_ok=True)
    blocks: list[Block] = [("h1", "zmpgait: the paper's experiments in simulation"),
                           ("p", f"Report made by {describe(provenance())}.")]
    found_claims = claims(gather(run_dirs))
    if found_claims:
        blocks += [("h2", "What agrees with the paper and what does not"),
                   ("md", format_claims(found_claims))]
        write_json(out / "verdicts.json", {"claims": claims_json(found_claims)})
        (out / "verdicts.md").write_text(format_claims(found_claims))
    learning = None
    for d in run_dirs:
        for f in [f for f in KINDS if (d / f).exists()]:
            blocks += KINDS[f](d)
            data = json.loads((d / f).read_text())
            blocks.append(("code", json.dumps(data.get("config", {
                k: data[k] for k in ("seeds", "population", "generations") if k in data}),
                indent=1)))
            if "provenance" in data:
                blocks.append(("p", f"Data of {d.name}/{f} made by "
                                    f"{describe(data['provenance'])}."))
            if f == "learning.json":
                learning = d
    if videos and learning is not None:
        blocks += _videos(learning, out)
    md, page = out / "report.md", out / "report.html"
    md.write_text(_markdown(blocks, out))
    page.write_text(_html(blocks))
    return md, page


def _markdown(blocks: list[Block], out: Path) -> str:
    lines: list[str] = []
    for kind, c in blocks:
        if kind in ("h1", "h2"):
            lines += [("# " if kind == "h1" else "## ") + c, ""]
        elif kind == "p":
            lines += [c, ""]
        elif kind == "md":
            lines += [c.replace("## ", "### "), ""]
        elif kind == "table":
            lines += ["| " + " | ".join(c[0]) + " |", "|" + "---|" * len(c[0])]
            lines += ["| " + " | ".join(r) + " |" for r in c[1:]] + [""]
        elif kind == "img":
            target = out / c.name if c.parent != out else c
            if c.resolve() != target.resolve():
                target = out / f"{c.parent.name}_{c.name}"
                shutil.copyfile(c, target)
            lines += [f"![{c.stem}]({target.name})", ""]
        elif kind == "video":
            path, caption = c
            lines += [f"[{caption}]({path.name})", ""]
        elif kind == "code":
            lines += ["Configuration:", "", "```json", c, "```", ""]
    return "\n".join(lines)


def _md_table_to_html(text: str) -> str:
    out, rows = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            cells = [re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", html.escape(x.strip()))
                     for x in line.strip("|").split("|")]
            if not all(set(x) <= {"-"} for x in cells):
                rows.append(cells)
            continue
        if rows:
            head, *body = rows
            out.append("<table><tr>" + "".join(f"<th>{h}</th>" for h in head) + "</tr>"
                       + "".join("<tr>" + "".join(f"<td>{x}</td>" for x in r) + "</tr>"
                                 for r in body) + "</table>")
            rows = []
        if line.startswith("## "):
            out.append(f"<h3>{html.escape(line[3:])}</h3>")
        elif line.strip():
            out.append(f"<p>{html.escape(line)}</p>")
    return "\n".join(out)


def _html(blocks: list[Block]) -> str:
    body = []
    for kind, c in blocks:
        if kind in ("h1", "h2"):
            body.append(f"<{kind}>{html.escape(c)}</{kind}>")
        elif kind == "p":
            body.append(f"<p>{html.escape(c)}</p>")
        elif kind == "md":
            body.append(_md_table_to_html(c))
        elif kind == "table":
            body.append(_md_table_to_html("\n".join("| " + " | ".join(r) + " |" for r in c)))
        elif kind == "img":
            data = base64.b64encode(c.read_bytes()).decode()
            body.append(f'<img alt="{html.escape(c.stem)}" src="data:image/png;base64,{data}">')
        elif kind == "video":
            path, caption = c
            data = base64.b64encode(path.read_bytes()).decode()
            body.append(f"<figure><video controls loop muted src=\"data:video/mp4;base64,"
                        f"{data}\"></video><figcaption>{html.escape(caption)}</figcaption>"
                        "</figure>")
        elif kind == "code":
            body.append(f"<details><summary>configuration</summary><pre>{html.escape(c)}"
                        "</pre></details>")
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
             "img,video{max-width:100%}table{border-collapse:collapse;margin:1em 0}"
             "td,th{border:1px solid #bbb;padding:4px 8px}th{background:#eee}")
    return (f"<!doctype html><html><head><meta charset=\"utf-8\"><title>zmpgait report"
            f"</title><style>{style}</style></head><body>\n" + "\n".join(body)
            + "\n</body></html>\n")


__all__ = ["build_report"]
