"""Run folders found on disk: list them, compare two (``zmpgait runs``).

A run folder is what ``zmpgait evolve`` writes (``config.toml`` plus its
logs); it is finished when ``summary.json`` exists, else it stopped after the
last generation in ``generations.jsonl`` (``zmpgait evolve --resume`` goes on).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from zmpgait.errors import ParameterError


@dataclass(frozen=True)
class RunInfo:
    """What a run folder says about itself."""

    path: Path
    config: dict[str, Any]
    generations_done: int
    """The last completed generation (0: only the initial population)."""
    summary: dict[str, Any] | None
    best_so_far: float | None
    best_speed_so_far: float | None

    @property
    def finished(self) -> bool:
        return self.summary is not None

    def row(self) -> dict[str, Any]:
        """Plain dict for tables and ``--json``."""
        run, ga = self.config.get("run", {}), self.config.get("ga", {})
        s = self.summary or {}
        prov = s.get("provenance", {})
        return {
            "path": str(self.path), "genome": run.get("genome"), "seed": run.get("seed"),
            "population": ga.get("population"), "generations": ga.get("generations"),
            "generations_done": self.generations_done,
            "status": "finished" if self.finished else "stopped",
            "best_fitness": s.get("best_fitness", self.best_so_far),
            "best_speed_mm_s": s.get("best_speed_mm_s", self.best_speed_so_far),
            "trials": s.get("trials"), "zmpgait_version": prov.get("zmpgait_version"),
            "utc_time": prov.get("utc_time"),
        }


def read_run(path: str | Path) -> RunInfo:
    """The :class:`RunInfo` of one run folder.

    Raises:
        ParameterError: ``path`` is not a run folder, or its files are unreadable.
    """
    import tomllib

    path = Path(path)
    cfg_file = path / "config.toml"
    if not cfg_file.is_file():
        raise ParameterError(f"{path} is not a run folder (no config.toml)")
    try:
        config = tomllib.loads(cfg_file.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(f"{cfg_file} cannot be read as a run config ({exc})") from None
    gens: list[dict[str, Any]] = []
    log = path / "generations.jsonl"
    if log.is_file():
        for line in log.read_text(errors="replace").splitlines():
            try:
                gens.append(json.loads(line))
            except json.JSONDecodeError:
                break  # a line cut by a kill: the run stopped before it
    summary = None
    if (path / "summary.json").is_file():
        try:
            summary = json.loads((path / "summary.json").read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ParameterError(f"{path / 'summary.json'} is not readable JSON ({exc})"
                                 ) from None
        if not isinstance(summary, dict):
            raise ParameterError(f"{path / 'summary.json'} is not a JSON object")
    last = gens[-1] if gens else {}
    done = last.get("generation", 0) if isinstance(last.get("generation"), int) else 0
    return RunInfo(path, config, done, summary, last.get("best"),
                   last.get("best_speed_mm_s"))


def find_runs(root: str | Path) -> list[RunInfo]:
    """Every run folder at or below ``root``, sorted by path.

    Folders that are not run folders are skipped; a run folder whose files
    cannot be read is skipped too (``read_run`` on it says why).
    """
    root = Path(root)
    if not root.is_dir():
        raise ParameterError(f"{root} is not a folder")
    found = []
    for cfg in sorted(root.rglob("config.toml")):
        if (cfg.parent / "generations.jsonl").exists():
            try:
                found.append(read_run(cfg.parent))
            except ParameterError:
                continue
    return found


def _num(v: Any, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def format_runs(runs: list[RunInfo], root: Path) -> str:
    """Table of run folders: config, status, best fitness and speed."""
    if not runs:
        return f"no run folders under {root}"
    head = (f"{'run':40s} {'genome':9s} {'seed':>4s} {'pop':>4s} {'gens':>9s} "
            f"{'best fitness':>12s} {'speed mm/s':>10s} {'trials':>6s}  made")
    lines = [head]
    for r in runs:
        d = r.row()
        name = str(r.path.relative_to(root)) if r.path.is_relative_to(root) else str(r.path)
        gens = f"{d['generations_done']}/{d['generations']}"
        made = (f"{d['utc_time'][:16]} v{d['zmpgait_version']}" if d["utc_time"]
                else ("stopped: resume it" if not r.finished else "-"))
        lines.append(f"{name[-40:]:40s} {d['genome']!s:9s} {_num(d['seed'], 'd'):>4s} "
                     f"{_num(d['population'], 'd'):>4s} {gens:>9s} "
                     f"{_num(d['best_fitness'], '.1f'):>12s} "
                     f"{_num(d['best_speed_mm_s'], '.0f'):>10s} "
                     f"{_num(d['trials'], 'd'):>6s}  {made}")
    return "\n".join(lines)


def compare(a: RunInfo, b: RunInfo) -> dict[str, Any]:
    """The config fields that differ and the results of both runs."""
    from zmpgait.evolution.config import flatten

    fa, fb = flatten(a.config), flatten(b.config)
    changed = {k: [fa.get(k), fb.get(k)] for k in sorted(set(fa) | set(fb))
               if fa.get(k) != fb.get(k)}
    keys = ("status", "generations_done", "trials", "best_fitness", "best_speed_mm_s")
    ra, rb = a.row(), b.row()
    results = {k: [ra[k], rb[k]] for k in keys}
    for name in ("direction_deviation_deg", "accel_change", "frame_loss"):
        ma = ((a.summary or {}).get("best_metrics") or {}).get(name)
        mb = ((b.summary or {}).get("best_metrics") or {}).get(name)
        results[f"best {name}"] = [ma, mb]
    return {"runs": [str(a.path), str(b.path)], "config_differences": changed,
            "results": results}


def format_compare(c: dict[str, Any]) -> str:
    a, b = c["runs"]
    lines = [f"A = {a}", f"B = {b}", "", "config fields that differ:"]
    if not c["config_differences"]:
        lines.append("  (none: the same config)")
    for k, (va, vb) in c["config_differences"].items():
        lines.append(f"  {k:32s} A {va!r:>14}   B {vb!r:>14}")
    lines += ["", "results:"]
    for k, (va, vb) in c["results"].items():
        def show(v: Any) -> str:
            return "-" if v is None else (f"{v:.2f}" if isinstance(v, float) else str(v))
        lines.append(f"  {k:32s} A {show(va):>14}   B {show(vb):>14}")
    return "\n".join(lines)
