"""Run folders found on disk: list them, compare two (``zmpgait runs``).

A run folder is what ``zmpgait evolve`` writes (``config.toml`` plus its
logs); it is running while a live process holds its lock (``.lock``), else
finished when ``summary.json`` exists, else it stopped after the last
generation in ``generations.jsonl`` (``zmpgait evolve --resume`` goes on). A
folder whose files cannot be read is listed as unreadable, with the reason.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from zmpgait.errors import ParameterError


def _get(d: Any, key: str) -> Any:
    """``d[key]`` if ``d`` is a JSON object holding it, else None (files are not trusted)."""
    return d.get(key) if isinstance(d, dict) else None


@dataclass(frozen=True)
class RunInfo:
    """What a run folder says about itself."""

    path: Path
    config: dict[str, Any]
    generations_done: int
    """The last completed generation (0: only the initial population)."""
    summary: dict[str, Any] | None
    best_so_far: Any
    best_speed_so_far: Any
    lock_holder: str | None = None
    """The PID (as ``.lock`` records it; ``?`` if none) of the live process
    holding the folder's lock, or None: no process is running in it."""
    error: str | None = None
    """Why the folder's files cannot be read (a listing's unreadable run), or None."""

    @property
    def finished(self) -> bool:
        return self.summary is not None

    @property
    def running(self) -> bool:
        """A live process holds the folder's lock (an evolution, or its resume)."""
        return self.lock_holder is not None

    @property
    def status(self) -> str:
        """``unreadable``, ``running``, ``finished`` or ``stopped`` (resume it)."""
        if self.error is not None:
            return "unreadable"
        return "running" if self.running else "finished" if self.finished else "stopped"

    def row(self) -> dict[str, Any]:
        """Plain dict for tables and ``--json``."""
        run, ga = _get(self.config, "run"), _get(self.config, "ga")
        s = self.summary or {}
        prov = _get(s, "provenance")
        best = _get(s, "best_fitness") if "best_fitness" in s else self.best_so_far
        speed = _get(s, "best_speed_mm_s") if "best_speed_mm_s" in s else self.best_speed_so_far
        return {
            "path": str(self.path), "genome": _get(run, "genome"), "seed": _get(run, "seed"),
            "population": _get(ga, "population"), "generations": _get(ga, "generations"),
            "generations_done": self.generations_done, "status": self.status,
            "pid": self.lock_holder, "error": self.error,
            "best_fitness": best, "best_speed_mm_s": speed,
            "trials": _get(s, "trials"), "zmpgait_version": _get(prov, "zmpgait_version"),
            "utc_time": _get(prov, "utc_time"),
        }


def lock_holder(folder: str | Path) -> str | None:
    """Who holds the lock of a run folder: the PID its ``.lock`` records (``?``
    if none), or None when no live process holds it.

    The lock is an ``flock`` on ``.lock`` that a run holds for its whole life
    (:class:`~zmpgait.evolution.runfolder.RunLock`) and the kernel drops when
    the process ends, however it ends: it is probed here with a non-blocking
    shared ``flock`` on a descriptor of its own, taken and dropped at once, so
    a PID left in the file by a killed run reads as not running, and a PID
    reused by another process cannot be mistaken for the run.
    """
    import fcntl
    import stat

    from zmpgait.evolution.runfolder import LOCK_NAME

    try:
        fd = os.open(Path(folder) / LOCK_NAME, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW
                     | getattr(os, "O_CLOEXEC", 0))
    except OSError:  # no lock file (or a link, which no run locks): nobody holds it
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = os.pread(fd, 32, 0).decode(errors="replace").strip()
            return pid if pid.isdigit() else "?"
        except OSError:
            return None
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def read_run(path: str | Path) -> RunInfo:
    """The :class:`RunInfo` of one run folder.

    Every file is read by the hardened readers (:mod:`zmpgait.io.readers`) as
    the folder's own (a symbolic link is refused, never followed out of it);
    values inside them are not trusted (a field of the wrong kind shows as is).

    Raises:
        ParameterError: ``path`` is not a run folder, or its files are unreadable.
    """
    from zmpgait.io.readers import iter_jsonl, read_json
    from zmpgait.io.tomlio import read_toml

    path = Path(path)
    cfg_file = path / "config.toml"
    if not os.path.lexists(cfg_file):
        raise ParameterError(f"{path} is not a run folder (no config.toml)")
    config = read_toml(cfg_file, "run config", follow=False)
    last: dict[str, Any] = {}
    log = path / "generations.jsonl"
    if os.path.lexists(log):
        for _, row in iter_jsonl(log, "generation log", follow=False):
            last = row
    summary = None
    if os.path.lexists(path / "summary.json"):
        summary = read_json(path / "summary.json", "run summary",
                            expected="the run's summary object", follow=False)
    g = last.get("generation", 0)
    done = g if isinstance(g, int) and not isinstance(g, bool) else 0
    return RunInfo(path, config, done, summary, last.get("best"),
                   last.get("best_speed_mm_s"), lock_holder=lock_holder(path))


def _config_files(root: Path, skip: str) -> list[Path]:
    """Every ``config.toml`` at or below ``root``, sorted: walked one folder at a time
    (no recursion, however deep the tree), never into a symbolic link to a folder
    nor into a folder named ``skip...``; a folder that cannot be listed (its path
    too long, no permission) is passed over."""
    found: list[Path] = []
    todo = [root]
    while todo:
        d = todo.pop()
        try:
            with os.scandir(d) as it:
                entries = list(it)
        except OSError:
            continue
        for e in entries:
            try:
                if e.is_dir(follow_symlinks=False):
                    if not e.name.startswith(skip):
                        todo.append(Path(e.path))
                elif e.name == "config.toml":
                    found.append(Path(e.path))
            except OSError:
                continue
    return sorted(found)


def find_runs(root: str | Path) -> list[RunInfo]:
    """Every run folder at or below ``root``, sorted by path.

    Folders that are not run folders (no ``config.toml`` beside a
    ``generations.jsonl``) and the old runs ``--force`` set aside are skipped,
    links to folders are not followed (a run is listed where it is);
    a run folder whose files cannot be read is listed as ``unreadable`` with
    the reason (:attr:`RunInfo.error`), and the others are listed as ever.
    """
    from zmpgait.io.tomlio import read_toml

    root = Path(root)
    if not root.is_dir():
        raise ParameterError(f"{root} is not a folder")
    from zmpgait.io.safefs import SET_ASIDE_PREFIX

    found = []
    for cfg in _config_files(root, skip=SET_ASIDE_PREFIX):
        if os.path.lexists(cfg.parent / "generations.jsonl"):
            try:
                found.append(read_run(cfg.parent))
            except ParameterError as exc:
                try:  # its config, where that is what reads
                    config = read_toml(cfg, "run config", follow=False)
                except ParameterError:
                    config = {}
                found.append(RunInfo(cfg.parent, config, 0, None, None, None,
                                     lock_holder=lock_holder(cfg.parent), error=str(exc)))
    return found


def _num(v: Any, fmt: str, width: int = 12) -> str:
    """``v`` formatted as ``fmt``; ``-`` for None, as written for any other kind."""
    if v is None:
        return "-"
    try:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise TypeError
        return format(v, fmt)
    except (TypeError, ValueError):
        text = repr(v) if not isinstance(v, str) else v
        return text if len(text) <= width else text[: width - 3] + "..."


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
        gens = f"{d['generations_done']}/{_num(d['generations'], 'd', 5)}"
        if r.error is not None:
            made = f"unreadable: {r.error}"
        elif r.running:
            made = f"running (process {r.lock_holder})"
        elif isinstance(d["utc_time"], str):
            made = f"{d['utc_time'][:16]} v{_num(d['zmpgait_version'], 's', 20)}"
        else:
            made = "stopped: resume it" if not r.finished else "-"
        lines.append(f"{name[-40:]:40s} {_num(d['genome'], 's', 9):9s} "
                     f"{_num(d['seed'], 'd'):>4s} "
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
        ma = _get(_get(a.summary, "best_metrics"), name)
        mb = _get(_get(b.summary, "best_metrics"), name)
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
