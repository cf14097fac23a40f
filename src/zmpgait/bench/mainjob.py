"""Where the main job's time goes: ``zmpgait bench --main-job``.

Runs the main job as ``make evolve`` does (``zmpgait evolve --out DIR --force
--video DIR/best.mp4``, the built-in config), in a fresh Python process each
round, and splits its wall time, measured from outside, into phases:

- start-up: interpreter start, imports, argument parsing and exit (the wall
  time less the command's own time);
- setup: the evaluator's start (its worker processes);
- evaluation: the evaluator's calls, the trials themselves;
- GA and logs: the GA's draws and their feasibility screen, the logs and checkpoints;
- plot: the learning curve;
- video: the best gait's trial and its video;
- other: the rest of the command (config, run folder, summary).

``total_vs_evaluation`` is the wall time over the evaluation time, the
figure the main job is held to (:data:`TARGET`); medians over rounds.
``without_video_vs_evaluation`` is the same ratio less the video's phase (what
``zmpgait evolve`` without ``--video`` comes to).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from zmpgait.errors import ZmpgaitError

TARGET = 1.2
"""The most the main job's wall time may be over its evaluation's."""

PHASES = ("startup", "setup", "evaluation", "ga_and_logs", "check", "plot", "video", "other")


@dataclass(frozen=True)
class MainJobResult:
    """Medians over rounds of each phase [s], the wall time and the ratio."""

    phases_s: dict[str, float]
    total_s: float
    total_vs_evaluation: float
    rounds: list[dict[str, float]]
    trials: int
    video: bool
    without_video_vs_evaluation: float = float("nan")

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def _round(out: Path, video: bool, extra: list[str]) -> dict[str, float]:
    cmd = [sys.executable, "-m", "zmpgait", "evolve", "--out", str(out), "--force",
           "--json", "--no-progress", *extra]
    if video:
        cmd += ["--video", str(out / "best.mp4")]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["(no message)"])[-1]
        raise ZmpgaitError(f"the main job failed (exit {proc.returncode}): {last}")
    s = json.loads(proc.stdout)
    ph = s["phase_s"]
    timed = ("setup", "evaluation", "ga_and_logs", "check", "plot", "video")
    row = {k: float(ph.get(k, 0.0)) for k in timed}
    row["startup"] = wall - float(s["command_s"])
    row["other"] = float(s["command_s"]) - sum(row[k] for k in timed)
    row["total"] = wall
    row["trials"] = s["trials"]
    return row


def run_main_job_bench(repeats: int = 3, video: bool = True,
                       extra: list[str] | None = None) -> MainJobResult:
    """Time ``repeats`` runs of the main job; ``extra`` are more ``evolve`` options."""
    rounds = []
    with tempfile.TemporaryDirectory(prefix="zmpgait-mainjob-") as tmp:
        for _ in range(repeats):
            rounds.append(_round(Path(tmp) / "run", video, extra or []))
    med = {k: statistics.median(r[k] for r in rounds) for k in PHASES}
    ratio = statistics.median(r["total"] / r["evaluation"] for r in rounds)
    bare = statistics.median((r["total"] - r["video"]) / r["evaluation"] for r in rounds)
    return MainJobResult(med, statistics.median(r["total"] for r in rounds), ratio, rounds,
                         int(rounds[0]["trials"]), video, bare)


def format_main_job(r: MainJobResult) -> str:
    names = {"startup": "start-up (imports, exit)", "setup": "setup (worker processes)",
             "evaluation": f"evaluation ({r.trials} trials)",
             "ga_and_logs": "GA, screen and logs", "check": "check of the best gait",
             "plot": "plot", "video": "video",
             "other": "other"}
    lines = [f"main job (zmpgait evolve{' --video' if r.video else ''}), "
             f"median of {len(r.rounds)} runs:"]
    for k in PHASES:
        v = r.phases_s[k]
        lines.append(f"  {names[k]:28s} {v:7.2f} s  {100 * v / r.total_s:5.1f} %")
    lines.append(f"  {'total':28s} {r.total_s:7.2f} s")
    met = "met" if r.total_vs_evaluation <= TARGET else "MISSED"
    lines.append(f"total / evaluation: {r.total_vs_evaluation:.2f} (median of the runs' ratios; "
                 f"target <= {TARGET}: {met})")
    if r.video:
        lines.append(f"without the video: {r.without_video_vs_evaluation:.2f}")
    return "\n".join(lines)
