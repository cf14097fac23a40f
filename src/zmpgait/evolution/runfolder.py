"""A run folder: its files, its lock, its checkpoint (written and checked
field by field before a resume) and its readers (the generation log, the
learning curve redrawn from the files).

:class:`RunFolder` is the part of an :class:`~zmpgait.evolution.run.Evolution`
that touches the folder; the evolution's loop is in :mod:`zmpgait.evolution.run`.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import importlib
import json
import math
import os
import stat
import threading
import tomllib
from dataclasses import asdict
from pathlib import Path
from typing import Any

from zmpgait.errors import ParameterError, ZmpgaitError
from zmpgait.evolution.config import config_from_dict, flatten
from zmpgait.evolution.optimizers import OptimizerConfig
from zmpgait.io import safefs
from zmpgait.io.jsonio import atomic_write
from zmpgait.io.readers import iter_jsonl, read_json

CHECKPOINT_VERSION = 2
LOCK_NAME = ".lock"


class RunFolderError(ZmpgaitError, ValueError):
    """A run folder that cannot be used as asked (exists, differs, missing)."""


class SeedCannotWalk(ZmpgaitError, ValueError):
    """The seed gait of an evolution is invalid."""


OUTPUTS = ("checkpoint.json", "summary.json", "best_gait.toml", "learning_curve.png")
"""What a run writes besides its config and logs."""
RUN_FILES = ("config.toml", "individuals.jsonl", "generations.jsonl")
"""What makes a folder a run folder: these, as regular files."""
SET_ASIDE_NAMES = (*RUN_FILES, *OUTPUTS)
"""What ``--force`` sets aside until the new run's first checkpoint (then deletes)."""
MAX_CHECKPOINT_BYTES = 256 << 20
"""Largest checkpoint read [bytes] (a population of 10 000 is a few MB)."""


def is_run_folder(folder: Path) -> bool:
    """Whether ``folder`` holds a zmpgait run (:data:`RUN_FILES`, regular files)."""
    return all((folder / name).is_file() and not (folder / name).is_symlink()
               for name in RUN_FILES)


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


class RunLock:
    """The advisory lock of a run folder, held for the life of a run.

    Raises:
        RunFolderError: another live process holds it (its PID is named).
    """

    def __init__(self, folder: Path) -> None:
        self._fd: int | None = None
        safefs.make_folder(folder)
        self.path = folder / LOCK_NAME
        if self.path.is_symlink():
            raise RunFolderError(f"{self.path} is a symbolic link; zmpgait does not write "
                                 "through links")
        try:
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW
                               | os.O_NONBLOCK | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise RunFolderError(f"cannot lock run folder {folder}: {self.path} "
                                 f"{exc.strerror.lower() if exc.strerror else exc}") from None
        if not stat.S_ISREG(os.fstat(self._fd).st_mode):
            os.close(self._fd)
            self._fd = None
            raise RunFolderError(f"cannot lock run folder {folder}: {self.path} is not a "
                                 "regular file (move it away)")
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(self._fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(self._fd)
            self._fd = None
            raise RunFolderError(f"run folder {folder} is in use by process {holder} "
                                 "(one run per folder; wait for it or stop it)") from None
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, f"{os.getpid()}\n".encode(), 0)

    def release(self) -> None:
        if self._fd is not None:
            os.ftruncate(self._fd, 0)
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __del__(self) -> None:
        if getattr(self, "_fd", None) is not None:
            self.release()


def _config_diff(old: str, new: str) -> list[str]:
    """Dotted names of the fields that differ between two config TOML texts."""
    import tomllib

    def full(text: str) -> dict[str, object]:
        d = tomllib.loads(text)
        if isinstance(d.get("optimizer", {}), dict):  # left out of a file where default
            d["optimizer"] = {**asdict(OptimizerConfig()), **d.get("optimizer", {})}
        return flatten(d)

    try:
        a, b = full(old), full(new)
    except tomllib.TOMLDecodeError:
        return ["(unreadable)"]
    return sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))


def _short(v: Any) -> str:
    """``repr`` of a value, cut to 60 characters for a one-line message."""
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


class RunFolder:
    """The run folder of an evolution: paths, creation and its undoing, the
    checkpoint written and read back (what :class:`~zmpgait.evolution.run.Evolution`
    inherits; its attributes ``out``, ``cfg``, ``ga``, ``lock`` are the evolution's)."""

    @property
    def individuals(self) -> Path:
        return self.out / "individuals.jsonl"

    @property
    def generations_log(self) -> Path:
        return self.out / "generations.jsonl"

    @property
    def checkpoint(self) -> Path:
        return self.out / "checkpoint.json"

    def _check_is_run_folder(self) -> None:
        """Refuse a non-empty folder that is not a run folder, before touching it."""
        if self.out.exists() and not self.out.is_dir():
            raise RunFolderError(f"--out {self.out} is a file; a run folder is expected")
        if not self.out.is_dir() or is_run_folder(self.out):
            return
        others = sorted(p.name for p in self.out.iterdir() if p.name != LOCK_NAME)
        if others:
            raise RunFolderError(
                f"{self.out} is not a zmpgait run folder (no {', '.join(RUN_FILES)}) and is "
                f"not empty (it holds {', '.join(others[:3])}"
                f"{' ...' if len(others) > 3 else ''}); choose a new or empty folder "
                "(--force only replaces a run folder)")

    def _create(self, force: bool) -> None:
        cfg_path = self.out / "config.toml"
        if cfg_path.exists() and not force:
            same = cfg_path.read_text() == self.cfg.to_toml()
            hint = ("it holds a run of this same config: continue it with --resume"
                    if same else "it holds a run of a different config")
            raise RunFolderError(f"run folder {self.out} exists and {hint}; "
                                 "pass --force to start over in it")
        safefs.make_folder(self.out)
        # The old run is set aside, not deleted, until the new one has its first
        # checkpoint: a run that fails before (a seed that cannot walk) puts it back.
        # The set-aside folder is the run's own (a marker in it), so that only it goes.
        old = [p for p in (self.out / name for name in SET_ASIDE_NAMES)
               if p.is_file() and not p.is_symlink()]
        if old:
            self._set_aside = safefs.set_aside_folder(self.out)
            for p in old:
                os.replace(p, self._set_aside / p.name)
        self._created = True
        atomic_write(cfg_path, self.cfg.to_toml())
        safefs.write_text(self.individuals, "")
        safefs.write_text(self.generations_log, "")

    def _committed(self) -> None:
        """The first checkpoint is written: the run replaced for --force goes for good
        (its files in the set-aside folder, and only they, are deleted; also those
        of a run killed before this point). A folder without the marker
        :func:`~zmpgait.io.safefs.set_aside_folder` writes is never deleted."""
        for old in self.out.glob(safefs.SET_ASIDE_PREFIX + "*"):
            with contextlib.suppress(OSError):
                safefs.remove_set_aside(old, SET_ASIDE_NAMES)
        self._set_aside = None
        self._fresh = False

    def _undo_create(self) -> None:
        """A new run that failed before its first checkpoint leaves nothing behind:
        the files it made go, a run it replaced comes back, a folder it made is removed."""
        self._fresh = False
        if self._created:
            for p in (self.out / "config.toml", self.individuals, self.generations_log,
                      self.checkpoint):
                p.unlink(missing_ok=True)
        if self._set_aside is not None:
            for p in self._set_aside.iterdir():
                if p.name in SET_ASIDE_NAMES:
                    os.replace(p, self.out / p.name)
            safefs.remove_set_aside(self._set_aside, ())
            self._set_aside = None
        self.lock.release()
        if self._made_folder:
            (self.out / LOCK_NAME).unlink(missing_ok=True)
            with contextlib.suppress(OSError):
                self.out.rmdir()

    def _checked_state(self) -> dict[str, Any]:
        """The checkpoint, validated field by field (one-line errors naming it)."""
        where = str(self.checkpoint)
        again = "the run cannot resume: start it over with --force"
        try:  # the hardened reader: a regular file of at most MAX_CHECKPOINT_BYTES, JSON
            state = read_json(self.checkpoint, "checkpoint", limit=MAX_CHECKPOINT_BYTES,
                              kind=None, expected="a checkpoint file", error=RunFolderError)
        except RunFolderError as exc:
            raise RunFolderError(f"{exc}; {again}") from None
        if not isinstance(state, dict):
            raise RunFolderError(f"{where} holds {type(state).__name__}, not a checkpoint "
                                 f"object; {again}")
        version = state.get("version")
        if version not in (1, CHECKPOINT_VERSION):
            raise RunFolderError(f"{where} has version {version!r}; this zmpgait reads "
                                 f"versions 1 and {CHECKPOINT_VERSION}")

        def bad(key: str, allowed: str) -> RunFolderError:
            return RunFolderError(f"{where}: field {key!r} = {_short(state.get(key))} is "
                                  f"missing or impossible (allowed: {allowed}); {again}")

        def integer(v: Any) -> bool:
            return isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 10**15

        if not isinstance(state.get("ga"), dict):
            raise bad("ga", "the GA's state object")
        for key in ("trials", "individuals_bytes", "generations_bytes"):
            if not integer(state.get(key)):
                raise bad(key, "a non-negative integer")
        w = state.get("wall_s")
        if isinstance(w, bool) or not isinstance(w, int | float) or not 0 <= w < 1e9:
            raise bad("wall_s", "a finite non-negative number of seconds")
        if version == CHECKPOINT_VERSION:
            for key in ("individuals_sha256", "generations_sha256"):
                v = state.get(key)
                if not (isinstance(v, str) and len(v) == 64
                        and all(c in "0123456789abcdef" for c in v)):
                    raise bad(key, "a SHA-256 hex digest")
            if not isinstance(state.get("config_toml"), str):
                raise bad("config_toml", "the run's config.toml text")
        se = state.get("seed_eval")
        if se is not None and not (isinstance(se, dict) and all(
                k in se and (se[k] is None or (isinstance(se[k], int | float)
                                               and not isinstance(se[k], bool)))
                for k in ("fitness", "speed_mm_s"))):
            raise bad("seed_eval", "null or {fitness, speed_mm_s} numbers")
        br = state.get("best_record")
        if br is not None and not (isinstance(br, dict) and isinstance(br.get("genes"), dict)
                                   and isinstance(br.get("terms"), dict)
                                   and isinstance(br.get("metrics"), dict)
                                   and isinstance(br.get("valid"), bool)):
            raise bad("best_record", "null or an individual's record (genes, terms, metrics)")
        return state

    def _load_checkpoint(self) -> None:
        if not os.path.lexists(self.checkpoint):
            # killed before the first checkpoint, before any trial was logged: nothing
            # to continue, nothing to lose; logs without a checkpoint are kept as they are
            held = [(path, _lines(path)) for path in (self.individuals, self.generations_log)
                    if path.stat().st_size]
            if held:
                what = " and ".join(f"{path.name} holds {n} line{'s' * (n != 1)}"
                                    for path, n in held)
                raise RunFolderError(
                    f"{self.out} has no checkpoint.json but {what}: the run cannot resume "
                    "without its checkpoint and its logs are left as they are; restore "
                    "checkpoint.json, or start the run over with --force (which replaces "
                    "them)")
            return
        state = self._checked_state()
        stored = state.get("config_toml")
        if stored is not None:
            try:
                then = config_from_dict(tomllib.loads(stored))
            except (tomllib.TOMLDecodeError, ParameterError) as exc:
                raise RunFolderError(f"{self.checkpoint}: its copy of the run's config is "
                                     f"damaged ({exc}); the run cannot resume: start it over "
                                     "with --force") from None
            if then.result_config() != self.cfg.result_config():  # the same values written
                # otherwise, or another evaluator, are the same run
                a, b = then.to_dict(), self.cfg.to_dict()
                changed = "; ".join(
                    f"{k}: {_short(a[t].get(f))} when the run started (checkpoint.json), "
                    f"{_short(b[t].get(f))} now"
                    for k in _config_diff(then.to_toml(), self.cfg.to_toml())
                    for t, _, f in [k.partition(".")])
                raise RunFolderError(f"{self.out / 'config.toml'} differs from the config the "
                                     f"run started with ({changed}); resuming would mix two "
                                     "runs: restore it, or start over with --force")
        for path, size, digest in (
                (self.individuals, state["individuals_bytes"], state.get("individuals_sha256")),
                (self.generations_log, state["generations_bytes"],
                 state.get("generations_sha256"))):
            have = path.stat().st_size if path.exists() else -1
            if have < size:
                raise RunFolderError(
                    f"{path} holds {max(have, 0)} bytes but the checkpoint covers {size}: "
                    "the log was cut or lost; the run cannot resume (start it over with "
                    "--force)")
            if digest is not None and _prefix_sha256(path, size) != digest:
                raise RunFolderError(
                    f"{path}: the first {size} bytes differ from what the checkpoint "
                    "recorded (the log was edited); the run cannot resume (start it over "
                    "with --force)")
        try:
            self.ga.load_state(state["ga"])
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise RunFolderError(f"{self.checkpoint}: its GA state is damaged ({exc}); "
                                 "start the run over with --force") from None
        self.trials = state["trials"]
        self.wall_s = float(state["wall_s"])
        self.seed_eval = state.get("seed_eval")
        self.best_record = state.get("best_record")
        if self.ga.phase != "init":
            self._last_logged = self.ga.generation
        for path, size in ((self.individuals, state["individuals_bytes"]),
                           (self.generations_log, state["generations_bytes"])):
            if path.stat().st_size != size:  # lines written after the checkpoint
                safefs.truncate(path, size)
        self._resumed_done = self.ga.done

    def _save_checkpoint(self, ind_bytes: int, gen_bytes: int) -> None:
        state = {"version": CHECKPOINT_VERSION, "ga": self.ga.state_dict(),
                 "trials": self.trials, "wall_s": self.wall_s, "seed_eval": self.seed_eval,
                 "best_record": self.best_record, "individuals_bytes": ind_bytes,
                 "generations_bytes": gen_bytes,
                 "individuals_sha256": _prefix_sha256(self.individuals, ind_bytes),
                 "generations_sha256": _prefix_sha256(self.generations_log, gen_bytes),
                 "config_toml": self.cfg.to_toml()}
        atomic_write(self.checkpoint, json.dumps(state))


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
