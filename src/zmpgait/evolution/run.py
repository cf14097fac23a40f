"""An evolution run: the GA loop, its run folder, checkpoints and resume.

Run folder:

- ``config.toml``: the resolved configuration (a run is its config);
- ``individuals.jsonl``: every evaluated individual, one JSON line each
  (generation, kind, genes, fitness, terms, reason), append-only;
- ``generations.jsonl``: per completed generation: best, median, mean, best
  speed, trials, wall time;
- ``checkpoint.json``: the optimiser's full state (key ``ga``: the GA's, or
  CMA-ES's or policy gradient's, ``[optimizer] kind``) after every ask/tell round, with
  the byte lengths of the two logs at that moment; written atomically
  (temporary file, fsync, rename);
- at the end: ``best_gait.toml`` (loadable by ``zmpgait walk --gait``),
  ``summary.json``, ``learning_curve.png``.

- ``.lock``: held (``fcntl.flock``) by the one process that runs in the
  folder, with its PID; a second run, ``--force`` or ``--resume`` on a live
  folder is refused naming that PID; the lock of a killed run is free (the
  kernel drops it with the process) and is taken over.

A kill at any moment leaves the last checkpoint intact. The checkpoint
records the hash of ``config.toml`` and the length and SHA-256 of the part
of each log it covers; ``resume`` refuses a changed config (naming the
fields), refuses a log shorter than that or whose covered part differs, and
only then truncates the logs back to the checkpoint's lengths (never pads
them) and continues. Because every random draw comes from the checkpointed
generator and every trial's seed from the count of evaluations, the resumed
run ends exactly where an uninterrupted one does.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import importlib
import json
import math
import os
import threading
import time
import tomllib
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from zmpgait.errors import ParameterError, ZmpgaitError
from zmpgait.evolution.config import EvolveConfig, config_from_dict, flatten
from zmpgait.evolution.evaluate import Evaluation, make_evaluator, plannable
from zmpgait.evolution.ga import ElitistGA
from zmpgait.evolution.genome import Genome
from zmpgait.evolution.objective import ObjectiveEvaluator
from zmpgait.evolution.optimizers import Optimizer, OptimizerConfig, make_optimizer
from zmpgait.evolution.randomized import RandomizedEvaluator
from zmpgait.gait.io import dump_gait, load_gait
from zmpgait.gait.params import GaitParams
from zmpgait.gait.presets import DEFAULT_PRESET, preset
from zmpgait.jsonio import atomic_write, write_json
from zmpgait.robot.ers7 import ers7
from zmpgait.tomlio import read_toml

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
MAX_CHECKPOINT_BYTES = 256 << 20
"""Largest checkpoint read [bytes] (a population of 10 000 is a few MB)."""


def is_run_folder(folder: Path) -> bool:
    """Whether ``folder`` holds a zmpgait run (:data:`RUN_FILES`, regular files)."""
    return all((folder / name).is_file() and not (folder / name).is_symlink()
               for name in RUN_FILES)


def _append(path: Path, lines: list[str]) -> int:
    with open(path, "a") as f:
        f.write("".join(line + "\n" for line in lines))
        f.flush()
        os.fsync(f.fileno())
    return path.stat().st_size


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
        folder.mkdir(parents=True, exist_ok=True)
        self.path = folder / LOCK_NAME
        try:
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            raise RunFolderError(f"cannot lock run folder {folder}: {self.path} "
                                 f"{exc.strerror.lower() if exc.strerror else exc}") from None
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


def trial_seed(run_seed: int, evaluation: int) -> int:
    """Camera-noise seed of the ``evaluation``-th trial of a run."""
    return int(np.random.SeedSequence([run_seed, evaluation]).generate_state(1)[0])


def make_genome(cfg: EvolveConfig) -> Genome:
    if cfg.run.seed_gait:
        try:
            seed_gait = load_gait(cfg.run.seed_gait)
        except (ParameterError, OSError, ValueError) as exc:
            raise ParameterError(f"run.seed_gait = {cfg.run.seed_gait!r}: {exc}") from None
    else:
        seed_gait = preset(cfg.run.preset or DEFAULT_PRESET[cfg.run.genome])
    return Genome.preset(cfg.run.genome, seed_gait, list(cfg.run.free) or None)


@dataclass
class Progress:
    """What a progress display is told after each generation."""

    generation: int
    generations: int
    best: float
    median: float
    mean: float
    trials: int
    trials_per_s: float


PHASES = ("setup", "evaluation", "ga_and_logs", "check", "plot")
"""Phases of a run's wall time: evaluator start (worker processes), the
evaluator's calls (the trials), everything else in the loop (the GA's draws and
their feasibility screen, logs, checkpoints), the best gait's stability check,
and the learning-curve figure."""


class Evolution:
    """One run: ``Evolution(cfg, out).run()`` or ``Evolution.resume(out).run()``."""

    def __init__(self, cfg: EvolveConfig, out: str | Path, force: bool = False,
                 _resume: bool = False) -> None:
        self.cfg = cfg
        self.out = Path(out)
        self.genome = make_genome(cfg)
        ga_rng = np.random.default_rng(np.random.SeedSequence([cfg.run.seed, 0x6A]))
        self.ga: Optimizer
        if cfg.optimizer.kind == "ga":
            self.ga = ElitistGA(cfg.ga, self.genome.low, self.genome.high,
                                self.genome.encode(self.genome.seed),
                                uniform_init=self.genome.is_zmp_gene() & cfg.ga.random_zmp_init,
                                rng=ga_rng,
                                accept=self._plannable if cfg.ga.screen_draws else None,
                                accept_many=self._plannable_many if cfg.ga.screen_draws else None)
        else:  # CMA-ES or policy gradient, behind the same ask/tell (optimizers.py)
            self.ga = make_optimizer(cfg.optimizer, cfg.ga, self.genome.low, self.genome.high,
                                     self.genome.encode(self.genome.seed), rng=ga_rng,
                                     accept=self._plannable if cfg.ga.screen_draws else None,
                                     accept_many=(self._plannable_many if cfg.ga.screen_draws
                                                  else None))
        self._evaluator: Any = None  # while run() runs: screens the GA's draws in parallel
        self.trials = 0
        self.wall_s = 0.0
        self.worker_restarts = 0  # worker pools replaced after a worker died
        self.phase_s = dict.fromkeys(PHASES, 0.0)
        """Wall time of this process's run by phase [s] (``summary.json`` key ``phase_s``)."""
        self.seed_eval: dict[str, Any] | None = None
        self.best_record: dict[str, Any] | None = None
        self._last_logged = -1  # generation last written to generations.jsonl
        self._set_aside: Path | None = None  # the run --force replaces, until committed
        self._fresh = not _resume  # a new run without its first checkpoint yet
        self._created = False  # _create has written the new run's files
        if not _resume:
            self._check_is_run_folder()
        self._made_folder = not self.out.exists()
        for name in OUTPUTS:  # what the run will write must be writable as a file
            p = self.out / name
            if os.path.lexists(p) and (p.is_symlink() or not p.is_file()):
                raise RunFolderError(f"{p} is not a regular file; the run writes it: move it "
                                     "away first")
        self.lock = RunLock(self.out)
        try:
            if _resume:
                self._load_checkpoint()
            else:
                self._create(force)
        except BaseException:
            if self._fresh:
                self._undo_create()
            self.lock.release()
            raise

    def _plannable(self, x: np.ndarray) -> bool:
        """The GA's feasibility screen: can the decoded gait be planned?"""
        if not hasattr(self, "_robot"):
            self._robot = ers7()
        return not plannable(self.genome.decode(x), self._robot, self.cfg.trial)

    def _plannable_many(self, xs: list[np.ndarray]) -> list[bool]:
        """The screen of several draws, on the evaluator's workers when it runs."""
        if self._evaluator is None:
            return [self._plannable(x) for x in xs]
        return [not why for why in self._evaluator.plannable([self.genome.decode(x)
                                                              for x in xs])]

    @property
    def planned_generations(self) -> int:
        """Generations the run is planned to take: the GA's limit, or the rounds the
        trial budget of CMA-ES or policy gradient allows at its first round size."""
        return int(getattr(self.ga, "planned_generations", self.cfg.ga.generations))

    # -- folder ---------------------------------------------------------------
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
        self.out.mkdir(parents=True, exist_ok=True)
        # The old run is set aside, not deleted, until the new one has its first
        # checkpoint: a run that fails before (a seed that cannot walk) puts it back.
        old = [p for p in (cfg_path, self.individuals, self.generations_log, self.checkpoint,
                           self.out / "summary.json", self.out / "best_gait.toml",
                           self.out / "learning_curve.png") if p.is_file()]
        if old:
            self._set_aside = self.out / f".replaced.{os.getpid()}"
            self._set_aside.mkdir()
            for p in old:
                os.replace(p, self._set_aside / p.name)
        self._created = True
        atomic_write(cfg_path, self.cfg.to_toml())
        self.individuals.touch()
        self.generations_log.touch()

    def _committed(self) -> None:
        """The first checkpoint is written: the run replaced for --force goes for good."""
        import shutil

        for old in self.out.glob(".replaced.*"):  # also one left by a run killed before this
            shutil.rmtree(old, ignore_errors=True)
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
                os.replace(p, self.out / p.name)
            self._set_aside.rmdir()
            self._set_aside = None
        self.lock.release()
        if self._made_folder:
            (self.out / LOCK_NAME).unlink(missing_ok=True)
            with contextlib.suppress(OSError):
                self.out.rmdir()

    @classmethod
    def continued(cls, cfg: EvolveConfig, out: str | Path, force: bool = False) -> Evolution:
        """The run of ``cfg`` in ``out``: resumed where the folder holds this same
        config, the evaluator aside (a finished run is only re-summarised; the rest
        of it runs on ``cfg``'s evaluator), else started over in it (what an
        experiment does with each of its run folders); ``force`` always starts over."""
        out = Path(out)
        same = False
        if not force and is_run_folder(out):
            try:
                stored = config_from_dict(read_toml(out / "config.toml", "run config"))
                same = stored.result_config() == cfg.result_config()
            except ParameterError:  # unreadable: started over
                pass
        if not same:
            return cls(cfg, out, force=True)
        run = cfg.run
        return cls.resume(out, evaluator=run.evaluator, threads=run.threads,
                          address=run.address)

    @classmethod
    def resume(cls, out: str | Path, evaluator: str | None = None, threads: int | None = None,
               address: str | None = None) -> Evolution:
        """Continue the run in ``out`` from its last checkpoint; ``evaluator``,
        ``threads`` and ``address``, where given, replace the run's own (the
        results do not depend on them: a run started on this machine can go on on
        a Ray cluster), and ``config.toml`` then records them."""
        out = Path(out)
        cfg_path = out / "config.toml"
        if not is_run_folder(out):
            missing = [n for n in RUN_FILES if not (out / n).is_file()]
            raise RunFolderError(f"{out} is not a run folder (no {', '.join(missing)})")
        try:
            cfg = config_from_dict(read_toml(cfg_path, "run config"))
        except ParameterError as exc:
            msg = str(exc)
            raise RunFolderError(msg if str(cfg_path) in msg else f"{cfg_path}: {msg}") from None
        own = cfg
        if evaluator is not None or threads is not None or address is not None:
            run = cfg.run
            if evaluator is not None and evaluator != run.evaluator and address is None:
                address = ""  # the old evaluator's cluster is not the new one's
            cfg = cfg.replace(**{"run.evaluator": run.evaluator if evaluator is None
                                 else evaluator,
                                 "run.threads": run.threads if threads is None else threads,
                                 "run.address": run.address if address is None else address})
        evo = cls(cfg, out, _resume=True)
        if cfg != own:  # checked against the checkpoint, the folder locked: record it
            atomic_write(cfg_path, cfg.to_toml())
        return evo

    def _checked_state(self) -> dict[str, Any]:
        """The checkpoint, validated field by field (one-line errors naming it)."""
        import stat

        where = str(self.checkpoint)
        again = "the run cannot resume: start it over with --force"
        try:
            st = os.stat(self.checkpoint)
        except OSError as exc:
            raise RunFolderError(f"{where} cannot be read ({exc.strerror}); {again}") from None
        if not stat.S_ISREG(st.st_mode) or st.st_size > MAX_CHECKPOINT_BYTES:
            raise RunFolderError(f"{where} is not a checkpoint file (a regular file of at most "
                                 f"{MAX_CHECKPOINT_BYTES >> 20} MiB); {again}")
        try:
            state = json.loads(self.checkpoint.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
            why = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)
            raise RunFolderError(f"{where} cannot be read as JSON ({why}); {again}") from None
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
        if not os.path.lexists(self.checkpoint):  # killed before the first checkpoint
            self.individuals.write_text("")
            self.generations_log.write_text("")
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
                with open(path, "r+b") as f:
                    f.truncate(size)

    def _save_checkpoint(self, ind_bytes: int, gen_bytes: int) -> None:
        state = {"version": CHECKPOINT_VERSION, "ga": self.ga.state_dict(),
                 "trials": self.trials, "wall_s": self.wall_s, "seed_eval": self.seed_eval,
                 "best_record": self.best_record, "individuals_bytes": ind_bytes,
                 "generations_bytes": gen_bytes,
                 "individuals_sha256": _prefix_sha256(self.individuals, ind_bytes),
                 "generations_sha256": _prefix_sha256(self.generations_log, gen_bytes),
                 "config_toml": self.cfg.to_toml()}
        atomic_write(self.checkpoint, json.dumps(state))

    # -- loop -----------------------------------------------------------------
    def run(self, progress: Callable[[Progress], None] | None = None,
            on_best: Callable[[GaitParams], Any] | None = None) -> dict[str, Any]:
        """Evolve until done; write the final files; return the summary.

        ``on_best`` is called with the best gait as soon as it is known, before
        the summary and the figure are made (a video can start rendering then).
        """
        cfg = self.cfg
        t_setup = time.perf_counter()
        try:
            evaluator = make_evaluator(cfg.run.evaluator, cfg.trial, cfg.metrics,
                                       cfg.run.threads, address=cfg.run.address,
                                       rand=cfg.randomize)
        except BaseException:  # no evaluator (a Ray cluster out of reach): nothing ran
            if self._fresh:
                self._undo_create()
            self.lock.release()
            raise
        if cfg.randomize is not None:
            evaluator = RandomizedEvaluator(evaluator, cfg.randomize)
        elif not cfg.objective.plain:
            evaluator = ObjectiveEvaluator(evaluator, cfg.objective)
        self.phase_s["setup"] += time.perf_counter() - t_setup
        self._evaluator = evaluator
        preload("zmpgait.plots", "zmpgait.evolution.check")
        try:
            try:
                while not self.ga.done:
                    t0 = time.perf_counter()
                    self._round(evaluator)
                    self.wall_s += time.perf_counter() - t0
                    ind_bytes = self.individuals.stat().st_size
                    gen_bytes = self.generations_log.stat().st_size
                    if self.ga.phase != "init" and self._last_logged != self.ga.generation:
                        gen_bytes = self._log_generation()
                    self._save_checkpoint(ind_bytes, gen_bytes)
                    if self._fresh:
                        self._committed()
                    self.phase_s["ga_and_logs"] += time.perf_counter() - t0
                    if progress is not None and self.ga.phase != "init":
                        progress(self._progress())
            finally:
                self._evaluator = None
                inner = getattr(evaluator, "inner", evaluator)
                self.worker_restarts += getattr(inner, "restarts", 0)
                evaluator.close()
            return self.finish(on_best)
        except BaseException:
            if self._fresh:  # failed before its first checkpoint: as if never started
                self._undo_create()
            raise
        finally:
            self.lock.release()

    def _round(self, evaluator: Any) -> None:
        ga, genome = self.ga, self.genome
        kind = "init" if ga.phase == "init" else "child"
        x = ga.ask()
        gen = ga.generation + (0 if kind == "init" else 1)
        gaits = [genome.decode(v, name=f"gen{gen}-{self.trials + i}") for i, v in enumerate(x)]
        seeds = [trial_seed(self.cfg.run.seed, self.trials + i) for i in range(len(x))]
        t_eval = time.perf_counter()
        evals = evaluator.evaluate(gaits, seeds)
        dt = time.perf_counter() - t_eval
        self.phase_s["evaluation"] += dt
        self.phase_s["ga_and_logs"] -= dt  # the loop adds the whole round back
        if kind == "init" and ga.init_round == 0:
            seed_e = evals[0]
            if not seed_e.valid:
                raise SeedCannotWalk(f"the seed gait {genome.seed.name!r} cannot walk: "
                                     f"{seed_e.reason}")
            self.seed_eval = {"fitness": seed_e.fitness, "speed_mm_s": seed_e.speed_mm_s}
        n_children = (len(x) if kind == "init" or not isinstance(ga, ElitistGA)
                      else self.cfg.ga.population - self.cfg.ga.elite)  # then re-evaluations
        records = []
        for i, (v, e) in enumerate(zip(x, evals, strict=True)):
            k = kind if i < n_children else "reeval"
            if kind == "init" and ga.init_round == 0 and i == 0:
                k = "seed"
            records.append(self._record(gen, self.trials + i, k, v, e))
        _append(self.individuals, [json.dumps(r) for r in records])
        self.trials += len(x)
        ga.tell(x, np.array([e.fitness for e in evals]))
        self._update_best(records)

    def _record(self, gen: int, trial: int, kind: str, x: np.ndarray,
                e: Evaluation) -> dict[str, Any]:
        return {"generation": gen, "trial": trial, "kind": kind,
                "genes": dict(zip(self.genome.names, map(float, x), strict=True)),
                "valid": e.valid, "fitness": _finite(e.fitness), "reason": e.reason,
                "speed_mm_s": _finite(e.speed_mm_s), "terms": e.terms, "metrics": e.metrics}

    def _update_best(self, records: list[dict[str, Any]]) -> None:
        best_x, best_f = self.ga.best()
        for r in records:
            if r["valid"] and np.array_equal(np.array(list(r["genes"].values())), best_x):
                self.best_record = dict(r, fitness=best_f)
                return
        if self.best_record is not None:
            self.best_record["fitness"] = best_f

    def _stats(self) -> dict[str, Any]:
        f = self.ga.fitness[np.isfinite(self.ga.fitness)]
        return {"generation": self.ga.generation, "best": float(f.max()),
                "median": float(np.median(f)), "mean": float(f.mean()),
                "invalid": int(np.sum(~np.isfinite(self.ga.fitness))),
                "screened": self.ga.screened, "drawn": self.ga.drawn,
                "best_speed_mm_s": (self.best_record or {}).get("speed_mm_s"),
                "trials": self.trials, "wall_s": self.wall_s}

    def _log_generation(self) -> int:
        self._last_logged = self.ga.generation
        return _append(self.generations_log, [json.dumps(self._stats())])

    def _progress(self) -> Progress:
        s = self._stats()
        return Progress(self.ga.generation, self.planned_generations, s["best"], s["median"],
                        s["mean"], self.trials, self.trials / max(self.wall_s, 1e-9))

    # -- results --------------------------------------------------------------
    def _invalid_trials(self) -> dict[str, int]:
        """Invalid trials of the run by the first word(s) of their reason."""
        return _count_invalid(self.individuals)

    def finish(self, on_best: Callable[[GaitParams], Any] | None = None) -> dict[str, Any]:
        """Write best_gait.toml, summary.json and the learning curve."""
        best_x, best_f = self.ga.best()
        best = self.genome.decode(best_x, name=f"evolved-{self.cfg.run.genome}")
        atomic_write(self.out / "best_gait.toml", dump_gait(best))
        if on_best is not None:
            on_best(load_gait(self.out / "best_gait.toml"))  # the gait as its file gives it
        rec = self.best_record or {}
        summary = {
            "genome": self.cfg.run.genome, "seed_gait": self.genome.seed.name,
            "best_fitness": best_f, "best_speed_mm_s": rec.get("speed_mm_s"),
            "best_terms": rec.get("terms"), "best_metrics": rec.get("metrics"),
            "seed_fitness": (self.seed_eval or {}).get("fitness"),
            "seed_speed_mm_s": (self.seed_eval or {}).get("speed_mm_s"),
            "trials": self.trials, "generations": self.ga.generation,
            "rollouts": self.trials * self.cfg.rollouts_per_individual,
            "screened": self.ga.screened, "drawn": self.ga.drawn,
            "screened_share": self.ga.screened_share,
            "invalid_trials": self._invalid_trials(),
            "worker_restarts": self.worker_restarts,
            "wall_s": self.wall_s, "trials_per_s": self.trials / max(self.wall_s, 1e-9),
            "best_gait": "best_gait.toml",
        }
        if self.cfg.run.check:
            summary["check"] = self._check(best)
        summary["phase_s"] = dict(self.phase_s)
        write_json(self.out / "summary.json", summary, indent=2)
        t_plot = time.perf_counter()
        plot_run(self.out)  # reads summary.json (the seed's fitness)
        self.phase_s["plot"] += time.perf_counter() - t_plot
        summary["phase_s"] = dict(self.phase_s)
        write_json(self.out / "summary.json", summary, indent=2)
        return summary


    def _check(self, best: GaitParams) -> dict[str, Any]:
        """The best gait on the stability check's perturbed trials, without its
        per-trial rows (the summary's ``check``)."""
        from zmpgait.evolution.check import check_gait
        from zmpgait.sim.trial import Simulator

        t0 = time.perf_counter()
        threads = self.cfg.run.threads or None
        with Simulator(nthread=threads) as sim:
            result = check_gait(sim, best)
        self.phase_s["check"] += time.perf_counter() - t0
        return {k: v for k, v in result.items() if k != "rows"}


def _count_invalid(path: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    with open(path) as f:
        for line in f:
            r = json.loads(line)
            if not r["valid"]:
                why = next((k for k in ("infeasible", "fell", "unstable", "too short",
                                        "not straight")
                            if k in r["reason"]), "other")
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
    from zmpgait.plots import plot_learning_curve

    run_dir = Path(run_dir)
    target = Path(path) if path is not None else run_dir / "learning_curve.png"
    if target.suffix.lower() not in FIGURE_SUFFIXES:
        raise ParameterError(f"--out {target}: the figure must be one of "
                             f"{', '.join(FIGURE_SUFFIXES)}")
    rows = read_generations(run_dir)
    summary_path = run_dir / "summary.json"
    summary: Any = {}
    if summary_path.exists():
        try:
            summary = json.loads(summary_path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
            raise RunFolderError(f"{summary_path} cannot be read as JSON "
                                 f"({type(exc).__name__}: {exc})") from None
        if not isinstance(summary, dict):
            raise RunFolderError(f"{summary_path} holds {type(summary).__name__}, not the "
                                 "run's summary object")
    return plot_learning_curve(rows, summary, target)


def read_generations(run_dir: str | Path) -> list[dict[str, Any]]:
    """The per-generation log of a run folder, each line checked.

    Raises:
        RunFolderError: no log, or a line that is not a generation record (named).
    """
    path = Path(run_dir) / "generations.jsonl"
    if not path.is_file():
        raise RunFolderError(f"{run_dir} is not a run folder (no generations.jsonl)")
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise RunFolderError(f"{path} cannot be read as text ({exc})") from None
    out = []
    need = ("generation", "best", "median", "mean", "trials")
    for k, line in enumerate(lines, 1):
        try:
            row = json.loads(line)
        except (json.JSONDecodeError, RecursionError):
            if k == len(lines):
                break  # a line cut by a kill, past the last checkpoint
            raise RunFolderError(f"{path} line {k} is not JSON") from None
        if not isinstance(row, dict) or not all(
                isinstance(row.get(key), int | float) and not isinstance(row.get(key), bool)
                for key in need):
            raise RunFolderError(f"{path} line {k} is not a generation record (numbers "
                                 f"{', '.join(need)} expected)")
        out.append(row)
    return out


__all__ = ["Evolution", "Progress", "RunFolderError", "SeedCannotWalk", "plot_run",
           "read_generations"]
