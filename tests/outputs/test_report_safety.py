"""A report is made from what its folder wrote and nothing else: no file outside the
folder embedded or copied (links refused), no FIFO waited on, no damaged record
a traceback, no Markdown or HTML from the folder's strings interpreted, nothing
loaded from the network (folders built by hand: a few ms each)."""

from __future__ import annotations

import base64
import json
import os
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest
from markdown_it import MarkdownIt
from typer.testing import CliRunner

from zmpgait.cli import app
from zmpgait.gait.io import dump_gait
from zmpgait.gait.presets import trot

SECRET = b"TOP-SECRET-0123456789-the-user's-private-file-" * 4
PNG = b"\x89PNG\r\n\x1a\n fake figure bytes"
HOSTILE = "![t](https://x.example/p.png) [r](https://x.example) <script>alert(1)</script> `"


def _evolve_run(d: Path, hostile: str = "zmp-trot") -> Path:
    d.mkdir(parents=True)
    (d / "config.toml").write_text(
        f'[run]\ngenome = "zmp"\nseed = 0\npreset = {json.dumps(hostile)}\n'
        f'[ga]\npopulation = 4\ngenerations = 1\n[optimizer]\nkind = {json.dumps(hostile)}\n')
    (d / "individuals.jsonl").write_text("")
    rows = [{"generation": g, "best": 10.0 + g, "median": 5.0, "mean": 4.0, "trials": 4 * g + 4,
             "best_speed_mm_s": 200.0} for g in range(2)]
    (d / "generations.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    unit = {"value": 1.0, "weight": 1.0, "contribution": -1.0, "unit": hostile}
    summary = {"genome": "zmp", "seed_gait": hostile, "best_fitness": 11.0, "trials": 8,
               "seed_fitness": 3.0, "best_speed_mm_s": 200.0, "wall_s": 1.0,
               "trials_per_s": 8.0, "screened": 0, "drawn": 8, "invalid_trials": {hostile: 1},
               "best_terms": {"speed": unit, hostile: unit},
               "check": {"trials": hostile, "falls": 0, "stable": False, "reason": hostile},
               "provenance": {"zmpgait_version": hostile, "git_commit": hostile,
                              "utc_time": hostile, "command": hostile}}
    (d / "summary.json").write_text(json.dumps(summary))
    (d / "best_gait.toml").write_text(dump_gait(trot()))
    (d / "learning_curve.png").write_bytes(PNG)
    return d


def _walk(d: Path, hostile: str = "trot") -> Path:
    d.mkdir(parents=True)
    m = {"gait": hostile, "planner": hostile, "planned_speed_mm_s": 200.0, "speed_mm_s": 190.0,
         "fell": False, "fitness": 150.0, "provenance": {"command": hostile}}
    (d / "metrics.json").write_text(json.dumps(m))
    (d / "gait.toml").write_text(dump_gait(trot()))
    np.savez(d / "trace.npz", t=np.zeros(2), qpos=np.zeros((2, 19)))
    (d / "walk.png").write_bytes(PNG)
    return d


def _experiment(d: Path, hostile: str = "the start transient") -> Path:
    """A start experiment folder (no verdict of its own to compute)."""
    d.mkdir(parents=True)
    (d / "start.json").write_text(json.dumps({"config": {"trials": 2, "note": hostile},
                                              "provenance": {"command": hostile}}))
    (d / "start.md").write_text(f"# Start transient\n\n| a | b |\n|---|---|\n| {hostile} | "
                                "`[code](https://x.example)` |\n\n" + hostile + "\n")
    (d / "start.png").write_bytes(PNG)
    return d


def _report(*args: str) -> tuple[int, str]:
    res = CliRunner().invoke(app, ["report", *args, "--no-videos"])
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        raise res.exception  # a traceback: the test fails on it
    return res.exit_code, res.output


def _written(out: Path) -> bytes:
    return b"".join(p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()) \
        if out.exists() else b""


def _leaks(data: bytes) -> bool:
    """Whether ``data`` holds the secret, plainly or base64-encoded at any alignment."""
    if SECRET[:40] in data:
        return True
    return any(base64.b64encode(SECRET[k:k + 60])[4:60] in data for k in range(3))


BUILDERS = {"run": _evolve_run, "walk": _walk, "experiment": _experiment}
LINKED = [("run", n) for n in ("summary.json", "config.toml", "best_gait.toml",
                               "learning_curve.png", "best.mp4", "generations.jsonl")]
LINKED += [("walk", n) for n in ("gait.toml", "walk.png", "metrics.json", "walk.mp4")]
LINKED += [("experiment", n) for n in ("start.json", "start.md", "start.png")]


@pytest.mark.parametrize(("kind", "name"), LINKED, ids=[f"{k}-{n}" for k, n in LINKED])
def test_a_link_out_of_the_folder_is_refused_and_nothing_of_its_target_is_written(
        tmp_path, kind, name):
    secret = tmp_path / "private" / "secret"
    secret.parent.mkdir()
    secret.write_bytes(SECRET)
    folder = BUILDERS[kind](tmp_path / "folder")
    (folder / name).unlink(missing_ok=True)
    (folder / name).symlink_to(secret)
    out = tmp_path / "out"
    code, output = _report(str(folder), "--out", str(out))
    if name == "walk.mp4":  # not looked for with --no-videos: the page is made without it
        assert code == 0, output
    else:
        assert code == 2, output
        line = output.strip()
        assert len(line.splitlines()) == 1 and "is a symbolic link" in line, output
        assert name in line
    assert not _leaks(_written(out))
    assert secret.read_bytes() == SECRET


def _weights(d: Path) -> Path:
    d.mkdir(parents=True)
    (d / "weights.json").write_text("{}")
    (d / "weights.md").write_text("| weighting | winner |\n|---|---|\n| robot | zmp |\n")
    return d


def _learning(d: Path) -> Path:
    d.mkdir(parents=True)
    (d / "learning.json").write_text(json.dumps(_learning_record()))
    (d / "learning_curves.png").write_bytes(PNG)
    return d


FIFOS = [(_evolve_run, "best.mp4"), (_evolve_run, "summary.json"), (_walk, "walk.png"),
         (_experiment, "start.md"), (_weights, "weights.md"), (_learning, "learning.json")]


@pytest.mark.timeout(60)
@pytest.mark.parametrize(("build", "name"), FIFOS, ids=[n for _, n in FIFOS])
def test_a_fifo_is_refused_not_waited_on(tmp_path, build, name):
    folder = build(tmp_path / "folder")
    (folder / name).unlink(missing_ok=True)
    os.mkfifo(folder / name)
    code, output = _report(str(folder), "--out", str(tmp_path / "out"))
    assert code == 2 and len(output.strip().splitlines()) == 1, output
    assert "FIFO" in output and name in output


def _learning_record() -> dict:
    run = {"best_fitness": 100.0, "best_speed_mm_s": 300.0}
    g = {"runs": [run, run], "best_fitness_median": 100.0, "best_fitness_min": 99.0,
         "best_fitness_max": 101.0}
    return {"genomes": {"zmp": g, "kinematic": g}, "population": 4, "generations": 1,
            "seeds": [0, 1]}


DAMAGED = {"nested": "[" * 100_000 + "]" * 100_000, "empty-object": "{}", "array": "[]",
           "not-json": "not JSON at all", "genomes-a-string": '{"genomes": "x"}',
           "runs-of-strings": json.dumps({**_learning_record(), "genomes": {
               "zmp": {**_learning_record()["genomes"]["zmp"], "runs": ["x"]}}})}


@pytest.mark.parametrize("text", list(DAMAGED.values()), ids=list(DAMAGED))
def test_a_damaged_experiment_record_is_one_line(tmp_path, text):
    d = tmp_path / "learning"
    d.mkdir()
    (d / "learning.json").write_text(text)
    (d / "learning_curves.png").write_bytes(PNG)
    code, output = _report(str(d), "--out", str(tmp_path / "out"))
    assert code == 2 and len(output.strip().splitlines()) == 1, output
    assert "learning.json" in output


def test_a_whole_learning_record_renders_and_one_without_a_verdict_field_is_one_line(tmp_path):
    d = tmp_path / "learning"
    d.mkdir()
    rec = _learning_record()
    (d / "learning.json").write_text(json.dumps(rec))
    (d / "learning_curves.png").write_bytes(PNG)
    code, output = _report(str(d), "--out", str(tmp_path / "out"))
    assert code == 0, output
    del rec["genomes"]["kinematic"]["runs"][0]["best_fitness"]  # what the verdict reads
    (d / "learning.json").write_text(json.dumps(rec))
    code, output = _report(str(d), "--out", str(tmp_path / "out2"))
    assert code == 2 and len(output.strip().splitlines()) == 1, output
    assert "learning.json" in output and "best_fitness" in output


def test_summary_fields_of_the_wrong_kind_render(tmp_path):
    run = _evolve_run(tmp_path / "run")
    s = json.loads((run / "summary.json").read_text())
    s.update(provenance={"git_commit": 5, "zmpgait_version": [1]}, invalid_trials=[1, 2],
             seed_fitness="x", best_terms={"speed": "x", "delta": {"value": "y"}},
             check=[1], trials={"a": 1})
    (run / "summary.json").write_text(json.dumps(s))
    (run / "generations.jsonl").write_text('{"generation": 0, "best": 1, "median": 1, '
                                           '"mean": 1, "trials": 4, "best_speed_mm_s": "x"}\n')
    (run / "learning_curve.png").unlink()  # redrawn from the files
    code, output = _report(str(run), "--out", str(tmp_path / "out"))
    assert code == 0, output
    page = (tmp_path / "out" / "report.html").read_text()
    assert "made by zmpgait [1] (5)," in page  # a field of another kind shown as it is


ALLOWED_TAGS = {"html", "head", "meta", "title", "style", "body", "h1", "h2", "h3", "h4",
                "p", "div", "table", "thead", "tbody", "tr", "th", "td", "figure", "img",
                "video", "figcaption", "details", "summary", "pre", "code", "strong", "em",
                "br", "ul", "ol", "li", "blockquote", "hr"}


class _Refs(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.refs: list[str] = []
        self.tags: set[str] = set()

    def handle_starttag(self, tag, attrs):
        self.tags.add(tag)
        self.refs += [v or "" for k, v in attrs
                      if k in ("src", "href", "srcset", "poster", "action", "data")]


def _refs(page: str) -> _Refs:
    p = _Refs()
    p.feed(page)
    return p


def _pages(tmp_path: Path) -> list[Path]:
    """Every kind of page ``report`` writes, of folders whose strings are hostile
    (and a folder name with a backtick and markup)."""
    name = f"a`b{HOSTILE.replace('/', '_')}"
    outs = []
    for kind, build in BUILDERS.items():
        folder = build(tmp_path / kind / name, HOSTILE)
        out = tmp_path / f"{kind}-out"
        code, output = _report(str(folder), "--out", str(out))
        assert code == 0, output
        outs.append(out)
    return outs


def test_no_page_loads_anything_and_no_string_of_the_folder_is_markup(tmp_path):
    for out in _pages(tmp_path):
        page = (out / "report.html").read_text()
        p = _refs(page)
        assert all(r.startswith("data:") or r.startswith("#") for r in p.refs), p.refs
        assert p.tags <= ALLOWED_TAGS, p.tags - ALLOWED_TAGS
        assert "<script" not in page and "https://x.example" in page  # shown as text
        # the Markdown twin, rendered as a viewer renders it (raw HTML and links on):
        # no HTML, links only to the files written beside it
        md = (out / "report.md").read_text()
        tokens = [t for b in MarkdownIt("commonmark", {"html": True}).enable("table")
                  .parse(md) for t in [b, *(b.children or [])]]
        assert not [t for t in tokens if t.type in ("html_inline", "html_block")], md
        links = [t.attrGet("src") or t.attrGet("href") for t in tokens
                 if t.type in ("image", "link_open")]
        assert all(u and ":" not in u and (out / unquote(u)).is_file() for u in links), links


def _remove_deep(top: Path) -> None:
    """Remove the chain of folders ``top/d/d/...`` one level at a time (shutil.rmtree
    recurses, and its paths grow past PATH_MAX)."""
    while (top / "d").exists():
        if (top / "d" / "d").exists():
            os.rename(top / "d" / "d", top / "x")
            os.rmdir(top / "d")
            os.rename(top / "x", top / "d")
        else:
            os.rmdir(top / "d")


def test_runs_walks_a_tree_2000_folders_deep(tmp_path):
    fd = os.open(tmp_path, os.O_RDONLY)
    try:
        for _ in range(2000):  # by descriptor: the path grows past PATH_MAX
            os.mkdir("d", dir_fd=fd)
            new = os.open("d", os.O_RDONLY, dir_fd=fd)
            os.close(fd)
            fd = new
    finally:
        os.close(fd)
    _evolve_run(tmp_path / "run")
    (tmp_path / "loop").symlink_to(tmp_path)  # a link back up is not followed
    try:
        res = CliRunner().invoke(app, ["runs", str(tmp_path)])
    finally:
        _remove_deep(tmp_path)
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    assert res.exit_code == 0, res.output
    names = [line.split()[0] for line in res.output.splitlines()[1:]]
    assert names == ["run"], res.output  # the run, once: not again through the link


def test_report_out_is_a_new_empty_or_report_folder(tmp_path):
    """A report.html not one of report's own is never replaced; the report's own folder
    (its marker) is written again; an older zmpgait's report folder with --force."""
    run = _walk(tmp_path / "walk")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "report.html").write_text("my page")
    code, output = _report(str(run), "--out", str(mine))
    assert code == 2 and "holds files that are not a zmpgait report's" in output, output
    assert "--force replaces them" in output  # it holds a report's names only
    (mine / "notes.txt").write_text("mine")
    code, output = _report(str(run), "--out", str(mine), "--force")
    assert code == 2 and "notes.txt" in output, output
    assert (mine / "report.html").read_text() == "my page"
    (mine / "notes.txt").unlink()
    assert _report(str(run), "--out", str(mine), "--force")[0] == 0
    assert (mine / ".zmpgait-report").is_file()
    for _ in range(2):  # the default, inside the walk folder: made, then its own
        assert _report(str(run))[0] == 0
    assert (run / "report" / ".zmpgait-report").is_file()


def test_runs_reads_no_file_through_a_link(tmp_path):
    secret = tmp_path / "secret.json"
    secret.write_text(json.dumps({"trials": SECRET.decode(), "provenance": {
        "utc_time": SECRET.decode()}}))
    run = _evolve_run(tmp_path / "root" / "run")
    (run / "summary.json").unlink()
    (run / "summary.json").symlink_to(secret)
    res = CliRunner().invoke(app, ["runs", str(tmp_path / "root")])
    assert res.exit_code == 0, res.output
    assert "unreadable: run summary" in res.output and "is a symbolic link" in res.output
    assert SECRET.decode()[:20] not in res.output
