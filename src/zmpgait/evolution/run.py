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

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from zmpgait.errors import ParameterError
from zmpgait.evolution.config import EvolveConfig, config_from_dict
from zmpgait.evolution.evaluate import Evaluation, plannable
from zmpgait.evolution.evaluators import make_evaluator
from zmpgait.evolution.ga import ElitistGA
from zmpgait.evolution.genome import Genome
from zmpgait.evolution.objective import ObjectiveEvaluator
from zmpgait.evolution.optimizers import Optimizer, make_optimizer
from zmpgait.evolution.randomized import RandomizedEvaluator
from zmpgait.evolution.runfolder import (
    OUTPUTS,
    RUN_FILES,
    RUN_KIND,
    RunFolder,
    RunFolderError,
    RunLock,
    SeedCannotWalk,
    _append,
    _count_invalid,
    _finite,
    is_run_folder,
    plot_run,
    preload,
    read_generations,
)
from zmpgait.gait.io import dump_gait, load_gait
from zmpgait.gait.params import GaitParams
from zmpgait.gait.presets import DEFAULT_PRESET, preset
from zmpgait.io import safefs
from zmpgait.io.jsonio import atomic_write, write_json
from zmpgait.io.readers import is_own_file
from zmpgait.io.tomlio import read_toml
from zmpgait.robot.ers7 import ers7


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


MAX_SUMMARY_BYTES = 16 << 20
"""Largest summary.json a resume keeps [bytes] (a run's is a few kB)."""

PHASES = ("setup", "evaluation", "ga_and_logs", "check", "plot")
"""Phases of a run's wall time: evaluator start (worker processes), the
evaluator's calls (the trials), everything else in the loop (the GA's draws and
their feasibility screen, logs, checkpoints), the best gait's stability check,
and the learning-curve figure."""


class Evolution(RunFolder):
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
        self._resumed_done = False  # resumed when already finished (_load_checkpoint)
        self._from_start = False  # resumed with no checkpoint: from the start (_load_checkpoint)
        self._marker_written = False  # _create wrote the folder's marker
        for name in (*RUN_FILES, *OUTPUTS):  # what the run will write: a file or nothing
            p = self.out / name
            if p.is_symlink():
                raise RunFolderError(f"{p} is a symbolic link; zmpgait does not write "
                                     "through links")
            if name in OUTPUTS and os.path.lexists(p) and not p.is_file():
                raise RunFolderError(f"{p} is not a regular file; the run writes it: move it "
                                     "away first")
        if not _resume:
            self._check_is_run_folder()
        self._made_folder = not self.out.exists()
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

    @classmethod
    def continued(cls, cfg: EvolveConfig, out: str | Path, force: bool = False) -> Evolution:
        """The run of ``cfg`` in ``out``: resumed where the folder holds this same
        config, the evaluator aside (a finished run keeps its files as they are; the
        rest of it runs on ``cfg``'s evaluator), else started over in it (what an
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
        if (not is_run_folder(out) and safefs.has_marker(out, RUN_KIND)
                and is_own_file(cfg_path) and not os.path.lexists(out / "checkpoint.json")):
            for n in RUN_FILES[1:]:  # killed between its config and its (empty) logs
                if not os.path.lexists(out / n):
                    safefs.write_text(out / n, "")
        if not is_run_folder(out):
            for n in RUN_FILES:
                if (out / n).is_symlink():
                    raise RunFolderError(f"{out / n} is a symbolic link; zmpgait does not "
                                         "write through links (a run folder holds its own "
                                         "files)")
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

    # -- loop -----------------------------------------------------------------
    def run(self, progress: Callable[[Progress], None] | None = None,
            on_best: Callable[[GaitParams], Any] | None = None) -> dict[str, Any]:
        """Evolve until done; write the final files; return the summary.

        ``on_best`` is called with the best gait as soon as it is known, before
        the summary and the figure are made (a video can start rendering then).
        """
        cfg = self.cfg
        if self._resumed_done:  # finished before this resume: nothing to evaluate
            try:
                return self.finish(on_best)
            finally:
                self.lock.release()
        t_setup = time.perf_counter()
        try:
            evaluator = make_evaluator(cfg.run.evaluator, cfg.trial, cfg.metrics,
                                       cfg.run.threads, address=cfg.run.address,
                                       rand=cfg.randomize, robot=cfg.robot)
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
        preload("zmpgait.evolution.figure", "zmpgait.evolution.check")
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
                    if self._fresh or self._from_start:
                        self._committed()
                        self._from_start = False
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
        """Write best_gait.toml, summary.json and the learning curve; a run that was
        finished when resumed keeps them as they are (:meth:`_kept_summary`)."""
        kept = self._kept_summary()
        if kept is not None:
            if on_best is not None:
                on_best(load_gait(self.out / "best_gait.toml"))
            return kept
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


    def _kept_summary(self) -> dict[str, Any] | None:
        """The summary of a run that was finished when resumed, as its ``summary.json``
        has it, where that and the files beside it are there and agree with the
        checkpoint: the resume then rewrites none of them (the first process's
        ``phase_s`` and ``worker_restarts`` stay). None otherwise (they are written)."""
        if not self._resumed_done:
            return None
        path = self.out / "summary.json"
        for name in ("summary.json", "best_gait.toml", "learning_curve.png"):
            p = self.out / name
            if p.is_symlink() or not p.is_file():
                return None
        try:
            if path.stat().st_size > MAX_SUMMARY_BYTES:
                return None
            summary = json.loads(path.read_bytes())
        except (OSError, UnicodeDecodeError, ValueError, RecursionError):
            return None
        if not (isinstance(summary, dict) and summary.get("trials") == self.trials
                and summary.get("generations") == self.ga.generation):
            return None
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


__all__ = ["Evolution", "Progress", "RunFolderError", "RunLock", "SeedCannotWalk", "plot_run",
           "read_generations"]
