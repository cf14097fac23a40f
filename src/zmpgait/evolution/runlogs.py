"""A run folder's logs as files: appended, counted and hashed, read back (the
generation log, the invalid trials) and drawn (the learning curve), and the
error a run folder that cannot be used raises.

What :mod:`zmpgait.evolution.runfolder` (the folder, its lock and checkpoint)
and :mod:`zmpgait.evolution.run` (the loop) read and write the logs with.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import os
import threading
from pathlib import Path
from typing import Any

from zmpgait.errors import ParameterError, ZmpgaitError
from zmpgait.io import safefs
from zmpgait.io.readers import iter_jsonl, read_json


class RunFolderError(ZmpgaitError, ValueError):
    """A run folder that cannot be used as asked (exists, differs, missing)."""


def _append(path: Path, lines: list[str]) -> int:
    """Append ``lines`` to a log (a regular file, never through a link); its new size."""
    return safefs.append(path, "".join(line + "\n" for line in lines).encode())


def _lines(path: Path) -> int:
    """Number of lines (newlines) in the log ``path``."""
    with open(path, "rb") as f:
        return sum(chunk.count(b"\n") for chunk in iter(lambda: f.read(1 << 20), b""))


def _prefix_sha256(path: Path, size: int) -> str:
    """SHA-256 of the first ``size`` bytes of ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        left = size
        while left > 0:
            chunk = f.read(min(left, 1 << 20))
            if not chunk:
                break
            h.update(chunk)
            left -= len(chunk)
    return h.hexdigest()


def _count_invalid(path: Path) -> dict[str, int]:
    """Invalid individuals of a log by reason; a record whose ``valid`` is not
    false is not counted, one whose ``reason`` is not a string counts as ``other``
    (a version-1 checkpoint does not vouch for the log's lines)."""
    counts: dict[str, int] = {}
    for _, r in iter_jsonl(path, "individual log", error=RunFolderError):
        if r.get("valid") is False:
            reason = r.get("reason")
            why = next((k for k in ("infeasible", "fell", "unstable", "too short",
                                    "not straight")
                        if isinstance(reason, str) and k in reason), "other")
            counts[why] = counts.get(why, 0) + 1
    return counts


FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
"""Formats of the learning-curve figure."""


def preload(*modules: str) -> None:
    """Import ``modules`` on a background thread: the end of a run needs them
    (the learning curve's matplotlib takes 0.5-1 s to import) and the parent
    mostly waits on its evaluator meanwhile. A module that fails to import is
    left to the import that needs it, which says why."""
    def load() -> None:
        for name in modules:
            with contextlib.suppress(Exception):
                importlib.import_module(name)

    threading.Thread(target=load, name="preload", daemon=True).start()


def plot_run(run_dir: str | Path, path: str | Path | None = None) -> Path:
    """(Re)draw a run folder's learning curve from its files.

    Raises:
        RunFolderError: not a run folder, or its logs or summary are damaged (named).
        ParameterError: ``path`` is not a .png, .pdf or .svg file.
    """
    from zmpgait.evolution.figure import plot_learning_curve

    run_dir = Path(run_dir)
    target = Path(path) if path is not None else run_dir / "learning_curve.png"
    if target.suffix.lower() not in FIGURE_SUFFIXES:
        raise ParameterError(f"--out {target}: the figure must be one of "
                             f"{', '.join(FIGURE_SUFFIXES)}")
    rows = read_generations(run_dir)
    summary_path = run_dir / "summary.json"
    summary: Any = {}
    if os.path.lexists(summary_path):
        summary = read_json(summary_path, "run summary", expected="the run's summary object",
                            error=RunFolderError, follow=False)
    return plot_learning_curve(rows, summary, target)


def read_generations(run_dir: str | Path) -> list[dict[str, Any]]:
    """The per-generation log of a run folder, each line checked.

    Raises:
        RunFolderError: no log, or a line that is not a generation record (named).
    """
    path = Path(run_dir) / "generations.jsonl"
    if not os.path.lexists(path):
        raise RunFolderError(f"{run_dir} is not a run folder (no generations.jsonl)")
    out = []
    need = ("generation", "best", "median", "mean", "trials")
    # the hardened reader: a last line cut by a kill ends the log; others must be objects
    for k, row in iter_jsonl(path, "generation log", error=RunFolderError, follow=False):
        if not all(
                isinstance(row.get(key), int | float) and not isinstance(row.get(key), bool)
                for key in need):
            raise RunFolderError(f"{path} line {k} is not a generation record (numbers "
                                 f"{', '.join(need)} expected)")
        out.append(row)
    return out
