"""The README's numbers and figures against docs/numbers.json and the code's current output."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()
NUMBERS = json.loads((ROOT / "docs" / "numbers.json").read_text())


def _numbers_module():
    spec = importlib.util.spec_from_file_location("docs_numbers", ROOT / "docs" / "numbers.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _section(title_start: str) -> str:
    """The README's section whose heading starts with ``title_start``, without its figures."""
    parts = re.split(r"(?m)^## ", README)
    body = next(p for p in parts if p.startswith(title_start))
    return re.sub(r"!\[[^\]]*\]\([^)]*\)", "", body)


NUMBER = re.compile(r"(?<![\w.])[-+−]?\d+(?:\.\d+)?")


def test_every_quoted_text_is_its_value_formatted_and_in_the_readme():
    """Each quote's text is format(value) of the file's raw value, and the README says it."""
    mod = _numbers_module()
    section = _section("The main job")
    for q in NUMBERS["quotes"]:
        assert format(mod.value(NUMBERS, q["of"]), q["format"]) == q["text"], q
        where = section if q["of"].startswith("main_job") else README
        assert re.search(rf"(?<![\w.]){re.escape(q['text'])}(?![\d])", where), q


def test_every_number_of_the_main_job_section_comes_from_the_file():
    """No number in the main-job section that the file does not hold (a stale one fails)."""
    allowed = {q["text"] for q in NUMBERS["quotes"]}
    allowed |= {"410", "455"}  # the real robot's published speeds, cited beside the result
    section = _section("The main job")
    section = re.sub(r"`[^`]*`", "", section)  # commands and file names
    section = section.replace("ERS-7", "").replace("on 2 cores", "")  # a name, the machine
    paper_run = re.search(r"population (\d+), (\d+) generations\)", section)
    make = (ROOT / "Makefile").read_text()
    assert paper_run and (f"--population {paper_run[1]} --generations {paper_run[2]}" in make)
    section = section.replace(paper_run[0], "")  # make evolve-paper's settings, checked above
    found = set(NUMBER.findall(section))
    assert found <= allowed, sorted(found - allowed)


def test_the_verdict_table_is_the_reports_own():
    """Each verdict row: the verdict as the report gave it, and every part of the
    simulation's cell (split at '; ') a verbatim part of the report's text."""
    section = _section("The paper's claims")
    rows = [r for r in section.splitlines() if r.startswith("| Fig.") or
            r.startswith("| Table") or r.startswith("| top stable")]
    claims = NUMBERS["paper"]["claims"]
    assert len(rows) == len(claims) == 4
    for row, claim in zip(rows, claims, strict=True):
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", row)[1:-1]]
        assert cells[3] == f"**{claim['verdict']}**", (cells[3], claim["verdict"])
        for part in cells[2].split("; "):
            assert part in claim["ours"], (part, claim["ours"])
    wall = next(q["text"] for q in NUMBERS["quotes"] if q["name"] == "paper wall time [min]")
    assert f"({wall} min on 2 cores)" in section


def test_the_seed_gait_still_scores_what_the_file_says(sim):
    """The main job's seed gait, one trial as the evolution walks it: the same fitness
    and speed as the recorded run, to the last bit (the whole run: make test-slow)."""
    from zmpgait.evolution.config import EvolveConfig
    from zmpgait.evolution.evaluate import evaluate_gaits
    from zmpgait.evolution.run import make_genome, trial_seed

    cfg = EvolveConfig()
    genome = make_genome(cfg)
    seed = genome.decode(genome.encode(genome.seed), name="gen0-0")
    e = evaluate_gaits(sim, [seed], [trial_seed(cfg.run.seed, 0)], cfg.trial, cfg.metrics)[0]
    s = NUMBERS["main_job"]["summary"]
    assert (e.fitness, e.speed_mm_s) == (s["seed_fitness"], s["seed_speed_mm_s"])


@pytest.mark.parametrize("target", ["docs/walk-default.png", "docs/plan-zmp-trot.png"])
def test_cheap_figures_are_what_their_command_draws_now(target, tmp_path):
    """The walk and plan figures, drawn afresh by their commands: the same bytes."""
    from typer.testing import CliRunner

    from zmpgait.cli import app

    mod = _numbers_module()
    source, command = mod.FIGURES[target]
    assert command.startswith("zmpgait ")
    args = command.split()[1:]
    args = [str(tmp_path / Path(a).relative_to("runs")) if a.startswith("runs/") else a
            for a in args]
    (tmp_path / Path(source).relative_to("runs")).parent.mkdir(parents=True, exist_ok=True)
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    drawn = tmp_path / Path(source).relative_to("runs")
    assert drawn.read_bytes() == (ROOT / target).read_bytes(), f"{target}: make figures"


def test_every_readme_figure_has_a_source():
    """Every figure the README shows is one docs/numbers.py knows how to make."""
    mod = _numbers_module()
    shown = set(re.findall(r"!\[[^\]]*\]\((docs/[^)]+\.png)\)", README))
    assert shown, "the README shows figures"
    missing = {f for f in shown - set(mod.FIGURES) if f != "docs/ers7-forearms.png"}
    assert not missing, missing


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_the_main_job_gives_the_numbers_and_the_figure(tmp_path):
    """The whole main job (make evolve's run, without the video): the file's summary and
    check, to the last bit, and the learning curve's bytes."""
    from zmpgait.evolution.config import EvolveConfig
    from zmpgait.evolution.run import Evolution

    Evolution(EvolveConfig(), tmp_path / "run").run()
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    want = NUMBERS["main_job"]
    assert {k: s[k] for k in want["summary"] if k != "wall_s"} == {
        k: v for k, v in want["summary"].items() if k != "wall_s"}
    assert {k: s["check"][k] for k in want["check"]} == want["check"]
    assert ((tmp_path / "run" / "learning_curve.png").read_bytes()
            == (ROOT / "docs" / "learning-curve.png").read_bytes())
