"""Pages of runs and reports: Markdown rendered, tables whole, every kind of run folder."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.outputs.html_check import defects
from zmpgait.errors import ParameterError
from zmpgait.outputs.page import cell, md_table, to_html, to_markdown


def test_the_checker_finds_each_defect_it_names():
    """The HTML checker itself: each defect it looks for, put in a page, is found."""
    bad = ("<html><body><p>### a heading left as text</p><p>**bold** left</p>"
           "<table><tr><th>a</th><th>b</th></tr><tr><td>1</td></tr></table>"
           "<h2>Twice</h2><h3>Twice</h3><pre>### in a listing is fine</pre></body></html>")
    found = defects(bad)
    assert len(found) == 4, found
    assert defects("<html><body><h2>One</h2><p>plain</p></body></html>") == []


def test_table_cells_with_pipes_render_as_one_table_of_the_headers_width(tmp_path):
    """A cell holding ``|Δψ|`` (which split the report's start table) stays one cell,
    in the page's HTML and in its Markdown as GitHub reads it (escaped pipes)."""
    rows = [["variant", "|Δψ| at the end", "note"], ["zmp", "0.8°", "a | b"],
            ["kinematic", "1.2°", "back\\slash"]]
    assert cell("a | b") == "a \\| b"
    blocks = [("h1", "T"), ("h2", "Start transient"),
              ("md", "## Start transient\n\nSome *text*.\n\n### Sub\n\n" + md_table(rows)),
              ("table", rows), ("banner", "Smoke run: not a result"), ("code", ("config", "### x"))]
    page = to_html(blocks, "t")
    assert defects(page) == []
    assert page.count("<h2>Start transient</h2>") == 1 and "<h3>Sub</h3>" in page
    assert "<td>|Δψ| at the end</td>" not in page and "<th>|Δψ| at the end</th>" in page
    assert "<td>a | b</td>" in page and "<td>back\\slash</td>" in page
    md = to_markdown(blocks, tmp_path)
    assert "\\|Δψ\\|" in md and md.count("Start transient") == 1
    # a table's cells are text: Markdown in them is shown, not rendered
    page = to_html([("table", [["a"], ["**x** [l](https://e) `c`"]])], "t")
    assert "<td>**x** [l](https://e) `c`</td>" in page
    with pytest.raises(ValueError, match="page block kind 'h4'"):
        to_html([("h4", "x")], "t")


@pytest.fixture(scope="module")
def evolve_run(tmp_path_factory):
    """A finished two-generation evolution run folder, made by the command."""
    base = tmp_path_factory.mktemp("evolve")
    run, cfg = base / "run", base / "small.toml"
    cfg.write_text('[run]\ngenome = "zmp"\n[ga]\npopulation = 4\ngenerations = 1\n'
                   "[trial]\nduration = 2.0\n")
    res = subprocess.run([sys.executable, "-m", "zmpgait.cli", "evolve", "--out", str(run),
                          "--config", str(cfg), "--no-progress"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    return run


@pytest.mark.e2e
def test_report_of_an_evolve_run_is_one_self_contained_page(evolve_run, tmp_path):
    """`zmpgait report RUN` on an evolve run: its state, result, fitness terms, learning
    curve, the best gait's video, the check, the gait, the config and the provenance, in one
    HTML file with the figures and the video embedded; written inside the run by default."""
    from typer.testing import CliRunner

    from zmpgait.cli import app

    res = CliRunner().invoke(app, ["report", str(evolve_run)])
    assert res.exit_code == 0, res.output
    page = (evolve_run / "report" / "report.html").read_text()
    assert defects(page) == []
    summary = json.loads((evolve_run / "summary.json").read_text())
    for text in ("Finished: 1 generations", f"{summary['best_fitness']:.1f}",
                 "Learning curve", "The best gait walking", "configuration (config.toml)",
                 "best gait (best_gait.toml)", "provenance", "σ (accel change)",
                 "m/s² per reading"):
        assert text in page, text
    assert page.count("data:image/png;base64,") == 1
    c = summary["check"]  # the check said whole, as evolve prints it: lane share and verdict
    verdict = "stable" if c["stable"] else f"not stable ({c['reason']})"
    import html  # the page shows the run's text escaped ("70 % < 80 %" as &lt;)

    assert html.escape(f"in the lane in {100 * c['in_lane_fraction']:.0f} % of the trials: "
                       f"{verdict}.", quote=False) in page, page
    if "video skipped" not in page:
        assert page.count("data:video/mp4;base64,") == 1
    md = (evolve_run / "report" / "report.md").read_text()
    assert "](learning_curve.png)" in md or "_learning_curve.png)" in md


@pytest.mark.e2e
def test_report_of_a_walk_folder(tmp_path):
    """`zmpgait report` on `zmpgait walk --out D`: the metrics beside the gait and the figure."""
    from typer.testing import CliRunner

    from zmpgait.cli import app
    from zmpgait.outputs.report import build_report

    walk = tmp_path / "walk"
    res = CliRunner().invoke(app, ["walk", "--duration", "1", "--out", str(walk)])
    assert res.exit_code == 0, res.output
    _, page_path = build_report([walk], tmp_path / "page", videos=False)
    page = page_path.read_text()
    m = json.loads((walk / "metrics.json").read_text())
    assert defects(page) == []
    assert f"{m['speed_mm_s']:.1f} mm/s" in page and "gait (gait.toml)" in page
    assert page.count("data:image/png;base64,") == 1  # walk.png


def test_report_refuses_what_is_not_a_run(tmp_path):
    """A folder with none of a run's files, a file, or a run mixed with others: one line each."""
    from zmpgait.outputs.report import build_report

    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ParameterError, match="is not a run: no experiment data"):
        build_report([empty], tmp_path / "out")
    (tmp_path / "f.txt").write_text("x")
    with pytest.raises(ParameterError, match="is not a folder"):
        build_report([tmp_path / "f.txt"])
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text("")
    (run / "generations.jsonl").write_text("")
    with pytest.raises(ParameterError, match="report it alone"):
        build_report([run, empty])
