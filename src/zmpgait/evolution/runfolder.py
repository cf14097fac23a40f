"""A run folder: its files, its lock, its checkpoint (written and checked
field by field before a resume) and its readers (the generation log, the
learning curve redrawn from the files).

:class:`RunFolder` is the part of an :class:`~zmpgait.evolution.run.Evolution`
that touches the folder; the evolution's loop is in :mod:`zmpgait.evolution.run`.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import re
import stat
import tomllib
from dataclasses import asdict
from pathlib import Path
from typing import Any

from zmpgait.errors import ParameterError, ZmpgaitError
from zmpgait.evolution.config import config_from_dict, flatten
from zmpgait.evolution.optimizers import OptimizerConfig
from zmpgait.evolution.runlogs import (
    FIGURE_SUFFIXES,
    RunFolderError,
    _append,
    _count_invalid,
    _lines,
    _prefix_sha256,
    plot_run,
    preload,
    read_generations,
)
from zmpgait.io import safefs
from zmpgait.io.jsonio import atomic_write
from zmpgait.io.readers import is_own_file, iter_jsonl, read_json

CHECKPOINT_VERSION = 2
LOCK_NAME = ".lock"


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


RUN_KIND = "run"
"""The kind of a run folder's marker (``.zmpgait-run``, :func:`~zmpgait.io.safefs.write_marker`)."""
TEMP_NAME = re.compile(r"\.(checkpoint\.json|summary\.json|best_gait\.toml|config\.toml|"
                       r"learning_curve\.png)\.[0-9a-f]{12}\.tmp")
"""A temporary file a run's writer leaves when it is killed before its rename."""


def is_run_folder(folder: Path) -> bool:
    """Whether ``folder`` holds a zmpgait run (:data:`RUN_FILES`, regular files): what
    ``runs`` lists and ``--resume`` reads; what ``--force`` replaces is
    :func:`is_own_run`."""
    return all((folder / name).is_file() and not (folder / name).is_symlink()
               for name in RUN_FILES)


def vouched_run(folder: Path) -> bool:
    """Whether ``folder`` is a run folder an older zmpgait wrote (before the marker):
    its ``checkpoint.json`` is a version-2 checkpoint whose SHA-256 digests of the
    logs' first bytes are those of its logs (no folder merely holding those names
    passes)."""
    ck = folder / "checkpoint.json"
    if not is_own_file(ck):
        return False
    try:
        state = read_json(ck, "checkpoint", limit=MAX_CHECKPOINT_BYTES, follow=False,
                          error=RunFolderError)
    except RunFolderError:
        return False
    for log, size_key, digest_key in (
            ("individuals.jsonl", "individuals_bytes", "individuals_sha256"),
            ("generations.jsonl", "generations_bytes", "generations_sha256")):
        size, digest = state.get(size_key), state.get(digest_key)
        path = folder / log
        if not (isinstance(size, int) and not isinstance(size, bool) and size >= 0
                and isinstance(digest, str) and is_own_file(path)):
            return False
        if path.stat().st_size < size or _prefix_sha256(path, size) != digest:
            return False
    return True


def is_own_run(folder: Path) -> bool:
    """Whether ``folder`` is a run folder zmpgait made: its ``.zmpgait-run`` marker,
    or (an older zmpgait's) a checkpoint that vouches for its logs
    (:func:`vouched_run`). Only such a folder is replaced by ``--force``, resumed
    from its start when it has no checkpoint, or has stray temporary files removed."""
    return safefs.has_marker(folder, RUN_KIND) or vouched_run(folder)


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
        """Refuse a non-empty folder that is not a run folder zmpgait made
        (:func:`is_own_run`), ``/`` and the home folder, before touching it."""
        safefs.refuse_root_or_home(self.out, "--out", RUN_KIND)
        if self.out.exists() and not self.out.is_dir():
            raise RunFolderError(f"--out {self.out} is a file; a run folder is expected")
        if not self.out.is_dir() or is_own_run(self.out):
            return
        others = sorted(p.name for p in self.out.iterdir() if p.name != LOCK_NAME)
        if others:
            looks = ("; it has a run's file names but neither the marker nor a checkpoint "
                     "that matches its logs" if is_run_folder(self.out) else "")
            raise RunFolderError(
                f"{self.out} is not a zmpgait run folder (no {safefs.MARKER_PREFIX}{RUN_KIND} "
                f"marker{looks}) and is not empty (it holds {', '.join(others[:3])}"
                f"{' ...' if len(others) > 3 else ''}); choose a new or empty folder "
                "(--force only replaces a run folder zmpgait made)")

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
        if not safefs.has_marker(self.out, RUN_KIND):  # first: the folder is the run's own
            safefs.write_marker(self.out, RUN_KIND)
            self._marker_written = True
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
        if getattr(self, "_marker_written", False):
            safefs.marker_path(self.out, RUN_KIND).unlink(missing_ok=True)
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

    def _remove_temporaries(self) -> None:
        """Remove what a writer killed before its rename left: the run's own temporary
        files (:data:`TEMP_NAME`, regular files, never through a link)."""
        for p in self.out.iterdir():
            if TEMP_NAME.fullmatch(p.name) and is_own_file(p):
                with contextlib.suppress(OSError):
                    p.unlink()

    def _first_round_only(self) -> bool:
        """Whether the logs hold no more than a run's first round (generation 0, at
        most one generation line, no summary): what a run killed before its first
        checkpoint leaves. More means a checkpoint was written and is gone."""
        if any(os.path.lexists(self.out / n) for n in ("summary.json", "best_gait.toml")):
            return False
        try:
            gens = [r for _, r in iter_jsonl(self.generations_log, "generation log",
                                             error=RunFolderError, follow=False)]
            if len(gens) > 1 or any(r.get("generation") != 0 for r in gens):
                return False
            return all(r.get("generation") == 0 for _, r in iter_jsonl(
                self.individuals, "individual log", error=RunFolderError, follow=False))
        except RunFolderError:
            return False

    def _load_checkpoint(self) -> None:
        if not os.path.lexists(self.checkpoint):
            # killed before the first checkpoint: a run zmpgait made starts again from
            # its beginning (its logs cut to what is checkpointed: nothing; what a
            # writer left removed) and ends as an uninterrupted run does
            held = [(path, _lines(path)) for path in (self.individuals, self.generations_log)
                    if path.stat().st_size]
            own = is_own_run(self.out)
            if not held or (own and self._first_round_only()):
                for path, _ in held:
                    safefs.truncate(path, 0)
                if own:
                    self._remove_temporaries()
                self._from_start = True
                return
            what = " and ".join(f"{path.name} holds {n} line{'s' * (n != 1)}"
                                for path, n in held)
            fix = ("start the run over with --force (which replaces them)" if own else
                   f"move the folder away and start the run again (it has no "
                   f"{safefs.MARKER_PREFIX}{RUN_KIND} marker: --force does not replace it)")
            raise RunFolderError(
                f"{self.out} has no checkpoint.json but {what}, more than a run's first "
                "round: the run cannot resume without its checkpoint and its logs are left "
                f"as they are; restore checkpoint.json, or {fix}")
        state = self._checked_state()
        self._remove_temporaries()  # the checkpoint vouches for the folder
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
        if not safefs.has_marker(self.out, RUN_KIND):  # an older zmpgait's: marked now
            safefs.write_marker(self.out, RUN_KIND)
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


__all__ = ["FIGURE_SUFFIXES", "LOCK_NAME", "RUN_FILES", "RUN_KIND", "RunFolder", "RunFolderError",
           "RunLock", "SeedCannotWalk", "_append", "_count_invalid", "is_own_run", "is_run_folder",
           "plot_run", "preload", "read_generations", "vouched_run"]
