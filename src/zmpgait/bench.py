"""Throughput benchmark: bare ``mj_step`` loop vs the trial runner, side by side.

All three measure the same model, the same default-gait control sequence and
the same number of physics steps per trial, in one process, interleaved over
``repeats`` rounds. Throughputs are medians over rounds; the ratios are the
medians of the per-round ratios (each round's three runs are back to back, so
a slow spell of a shared machine cancels out of its ratios).

- bare: a Python loop over motion frames, ``d.ctrl = u_k; mj_step(m, d, n_sub)``
  (the simulation work alone, nothing recorded), ``batch_trials / threads``
  times per round;
- trial: the same number of single trials, one at a time, through
  :class:`~zmpgait.sim.trial.Simulator` without threads, including control
  generation, IK, rollout, trace and metrics;
- batch: ``batch_trials`` trials through one threaded Simulator on all cores.
"""

from __future__ import annotations

import os
import statistics
import time
from dataclasses import dataclass

import mujoco

from zmpgait.gait.kinematic import KinematicTrot
from zmpgait.gait.presets import trot
from zmpgait.metrics import measure
from zmpgait.sim.trial import Simulator, TrialConfig


@dataclass(frozen=True)
class BenchResult:
    """Medians of the three throughputs [physics steps per second] and ratios."""

    steps_per_trial: int
    single_vs_bare: float
    batch_vs_single: float
    bare_steps_per_s: float
    trial_steps_per_s: float
    batch_steps_per_s: float
    batch_trials: int
    threads: int
    repeats: int

    def as_dict(self) -> dict[str, float | int]:
        return {
            "steps_per_trial": self.steps_per_trial,
            "bare_steps_per_s": self.bare_steps_per_s,
            "trial_steps_per_s": self.trial_steps_per_s,
            "batch_steps_per_s": self.batch_steps_per_s,
            "single_vs_bare": self.single_vs_bare,
            "batch_vs_single": self.batch_vs_single,
            "batch_trials": self.batch_trials,
            "threads": self.threads,
            "repeats": self.repeats,
        }


def run_bench(duration: float = 10.0, repeats: int = 9, threads: int | None = None,
              batch_trials: int | None = None) -> BenchResult:
    """Measure the three throughputs (see module doc)."""
    threads = threads or os.cpu_count() or 1
    batch_trials = batch_trials or 4 * threads
    per_round = batch_trials // threads  # equal wall time per run, ideally
    cfg = TrialConfig(duration=duration)
    gait = trot()
    with Simulator(nthread=0) as single, Simulator(nthread=threads) as batch:
        planner = KinematicTrot(gait, single.robot)
        ctrl = single.controls(planner, cfg)
        x0 = single.initial_state(planner, ctrl[0])
        m, d, n_sub = single.model, mujoco.MjData(single.model), single.n_sub
        steps = ctrl.shape[0] * n_sub

        def bare() -> float:
            t0 = time.perf_counter()
            for _ in range(per_round):
                mujoco.mj_setState(m, d, x0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
                for u in ctrl:
                    d.ctrl[:] = u
                    mujoco.mj_step(m, d, n_sub)
            return per_round * steps / (time.perf_counter() - t0)

        def trial() -> float:
            t0 = time.perf_counter()
            for _ in range(per_round):
                tr = single.run_one(KinematicTrot(gait, single.robot), cfg)
                measure(tr, gait.timing.period)
            return per_round * steps / (time.perf_counter() - t0)

        def batched() -> float:
            t0 = time.perf_counter()
            planners = [KinematicTrot(gait, batch.robot) for _ in range(batch_trials)]
            for tr in batch.run(planners, cfg):
                measure(tr, gait.timing.period)
            return batch_trials * steps / (time.perf_counter() - t0)

        bare(), trial(), batched()  # warm-up: allocation, thread start
        runs: dict[str, list[float]] = {"bare": [], "trial": [], "batch": []}
        for _ in range(repeats):
            runs["batch"].append(batched())
            runs["bare"].append(bare())
            runs["trial"].append(trial())
    med = {k: statistics.median(v) for k, v in runs.items()}
    pairs = list(zip(runs["bare"], runs["trial"], runs["batch"], strict=True))
    return BenchResult(
        steps_per_trial=steps,
        single_vs_bare=statistics.median(t / b for b, t, _ in pairs),
        batch_vs_single=statistics.median(m / t for _, t, m in pairs),
        bare_steps_per_s=med["bare"],
        trial_steps_per_s=med["trial"],
        batch_steps_per_s=med["batch"],
        batch_trials=batch_trials,
        threads=threads,
        repeats=repeats,
    )


def format_bench(r: BenchResult) -> str:
    """Readable table of a :class:`BenchResult`."""
    rows = [
        ("bare mj_step loop", r.bare_steps_per_s, ""),
        ("one trial (runner)", r.trial_steps_per_s, f"{r.single_vs_bare:.2f} x bare"),
        (f"batch of {r.batch_trials} on {r.threads} threads", r.batch_steps_per_s,
         f"{r.batch_vs_single:.2f} x single"),
    ]
    lines = [f"{r.steps_per_trial} physics steps per trial, medians of {r.repeats} rounds"
             " (ratios: medians of per-round ratios)",
             f"{'':34s}{'steps/s':>12s}  ratio"]
    lines += [f"{name:34s}{sps:12,.0f}  {ratio}" for name, sps, ratio in rows]
    lines.append(f"targets: single/bare >= 0.90 ({'met' if r.single_vs_bare >= 0.9 else 'MISSED'})"
                 f", batch/single >= 1.80 ({'met' if r.batch_vs_single >= 1.8 else 'MISSED'})")
    return "\n".join(lines)
