"""Write docs/numbers.json: every number the README quotes, with the output it comes from.

Run after ``make evolve`` (``runs/default``) and ``make paper`` (``runs/paper``)::

    .venv/bin/python docs/numbers.py          # or: make numbers
    .venv/bin/python docs/numbers.py --figures  # copies the figures (make figures)

The file keeps the raw values (the main job's summary, the paper report's
verdicts) and, for each number the README quotes, its text and how it is
formatted from them. ``tests/apps/test_readme.py`` checks that the README
quotes exactly these texts, that every number in the README's main-job and
verdict sections is one of them, and that the cheap ones (the seed gait's
trial) still come out of the code; ``make test-slow`` reruns the main job and
compares the whole summary.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

# Run as a script, this file's folder comes first on sys.path, where the file's
# name would shadow the standard library's ``numbers`` (which NumPy imports).
if sys.path and Path(sys.path[0] or ".").resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "numbers.json"

MAIN_JOB_KEYS = ("seed_fitness", "seed_speed_mm_s", "best_fitness", "best_speed_mm_s",
                 "trials", "drawn", "screened", "wall_s", "invalid_trials")
METRIC_KEYS = ("direction_deviation_deg", "accel_change", "frame_loss")
CHECK_KEYS = ("trials", "falls", "speed_mm_s_mean", "speed_mm_s_std",
              "direction_deviation_deg_mean", "in_lane_fraction")

QUOTES = (
    # (name, path into the file's values, format): the README prints format(value)
    ("population", "main_job.config.population", "d"),
    ("generations", "main_job.config.generations", "d"),
    ("trial duration [s]", "main_job.config.duration", "g"),
    ("seed fitness", "main_job.summary.seed_fitness", ".1f"),
    ("seed speed [mm/s]", "main_job.summary.seed_speed_mm_s", ".0f"),
    ("best fitness", "main_job.summary.best_fitness", ".1f"),
    ("best speed [mm/s]", "main_job.summary.best_speed_mm_s", ".0f"),
    ("best δ [°]", "main_job.metrics.direction_deviation_deg", ".1f"),
    ("best σ [m/s² per reading]", "main_job.metrics.accel_change", ".1f"),
    ("best μ", "main_job.metrics.frame_loss", ".2f"),
    ("trials", "main_job.summary.trials", "d"),
    ("not straight", "main_job.summary.invalid_trials.not straight", "d"),
    ("run wall time [s]", "main_job.summary.wall_s", ".0f"),
    ("check trials", "main_job.check.trials", "d"),
    ("check falls", "main_job.check.falls", "d"),
    ("check speed [mm/s]", "main_job.check.speed_mm_s_mean", ".0f"),
    ("check speed std [mm/s]", "main_job.check.speed_mm_s_std", ".0f"),
    ("check δ [°]", "main_job.check.direction_deviation_deg_mean", ".1f"),
    ("paper wall time [min]", "paper.wall_min", ".0f"),
    ("best speed over the draws, median [mm/s]", "best_gait.over_draws.speed_mm_s.median",
     ".0f"),
    ("best speed over the draws, 5 % [mm/s]", "best_gait.over_draws.speed_mm_s.p5", ".0f"),
    ("best speed over the draws, 95 % [mm/s]", "best_gait.over_draws.speed_mm_s.p95", ".0f"),
    ("best speed over planned", "best_gait.speed_over_planned", ".2f"),
    ("best speed over planned, 5 % of the draws",
     "best_gait.over_draws.speed_over_planned.p5", ".2f"),
    ("best speed over planned, 95 % of the draws",
     "best_gait.over_draws.speed_over_planned.p95", ".2f"),
    ("published walks' speed over planned, lowest", "published_walks.min", ".2f"),
    ("published walks' speed over planned, highest", "published_walks.max", ".2f"),
)


FIGURES = {
    # figure of the docs: (where it comes from, the command that makes that)
    "docs/learning-curve.png": ("runs/default/learning_curve.png", "make evolve"),
    "docs/results-psd-identified.png": ("runs/paper/psd/psd.png", "make paper"),
    "docs/calibration.png": ("runs/calibrate/calibration.png",
                             "zmpgait calibrate --out runs/calibrate"),
    "docs/walk-default.png": ("runs/walk/walk.png", "zmpgait walk --out runs/walk"),
    "docs/plan-zmp-trot.png": ("runs/plan/plan-zmp-trot.png",
                               "zmpgait plan --plot runs/plan/plan-zmp-trot.png"),
}
"""The figures :func:`figures` copies into docs/ (``make figures``); the tests redraw the
cheap ones and compare their pictures (pixels, within a tolerance)."""


def figures(root: Path = ROOT) -> list[str]:
    """Copy every figure of :data:`FIGURES` whose source exists into docs/; the copied."""
    import shutil

    done = []
    for target, (source, _) in FIGURES.items():
        if (root / source).is_file():
            shutil.copyfile(root / source, root / target)
            done.append(target)
    return done


def value(data: dict, path: str) -> object:
    """The value at ``path`` (dot-separated keys; a key may contain spaces) in ``data``."""
    node: object = data
    for key in path.split("."):
        assert isinstance(node, dict), path
        node = node[key]
    return node


def best_gait(path: Path) -> dict:
    """The main job's best gait walked again (10 s, seed 0) and on each recorded
    posterior draw of the model's constants: its speed's interval under the
    model's own uncertainty, and its speed over its planned stride per period
    (``zmpgait walk --gait runs/default/best_gait.toml --draws --json``)."""
    from zmpgait.experiments.walk import resolve_gait, run_walk, walk_over_draws

    gait = resolve_gait(None, path)
    summary = run_walk(gait).summary()
    return {"command": "zmpgait walk --gait runs/default/best_gait.toml --draws --json",
            "speed_mm_s": summary["speed_mm_s"],
            "speed_over_planned": summary["speed_over_planned"],
            "over_draws": walk_over_draws(gait)}


def published_ratios() -> dict:
    """The real robots' speed over the planned stride per period of each forward
    walk of the calibration set (its published speed over the gait's planned
    speed, as built from its source): the range the model was checked on."""
    from zmpgait.gait.calibration_set import calibration_set

    ratios = {w.name: w.published / w.make().planned_speed for w in calibration_set()
              if w.quantity == "path_speed_mm_s"}
    lo, hi = min(ratios, key=ratios.get), max(ratios, key=ratios.get)
    return {"source": "zmpgait.gait.calibration_set: published speed / planned speed",
            "speed_over_planned": ratios, "min": ratios[lo], "min_walk": lo,
            "max": ratios[hi], "max_walk": hi}


def build(default: Path, paper: Path) -> dict:
    """The file's content from a main-job run folder and a ``zmpgait paper`` folder."""
    import tomllib

    s = json.loads((default / "summary.json").read_text())
    cfg = tomllib.loads((default / "config.toml").read_text())
    verdicts = json.loads((paper / "report" / "verdicts.json").read_text())
    wall = json.loads((paper / "paper.json").read_text())["wall_s"]
    data = {
        "main_job": {
            "command": "make evolve", "source": "runs/default/summary.json",
            "config": {"population": cfg["ga"]["population"],
                       "generations": cfg["ga"]["generations"],
                       "duration": cfg["trial"]["duration"]},
            "summary": {k: s[k] for k in MAIN_JOB_KEYS},
            "metrics": {k: s["best_metrics"][k] for k in METRIC_KEYS},
            "check": {k: s["check"][k] for k in CHECK_KEYS},
            "provenance": s["provenance"]},
        "paper": {"command": "make paper", "source": "runs/paper/report/verdicts.json",
                  "claims": verdicts["claims"], "wall_min": wall / 60.0},
        "best_gait": best_gait(default / "best_gait.toml"),
        "published_walks": published_ratios(),
    }
    data["quotes"] = [{"name": n, "of": p, "format": f, "text": format(value(data, p), f)}
                      for n, p, f in QUOTES]
    return data


def main(argv: list[str]) -> int:
    if argv[:1] == ["--figures"]:
        for f in figures():
            print(f"copied {f}")
        return 0
    default = Path(argv[0]) if argv else ROOT / "runs" / "default"
    paper = Path(argv[1]) if len(argv) > 1 else ROOT / "runs" / "paper"
    OUT.write_text(json.dumps(build(default, paper), indent=1, ensure_ascii=False) + "\n")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
