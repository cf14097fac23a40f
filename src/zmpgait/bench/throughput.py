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
  generation, IK, rollout, trace and the fitness metrics (as the evaluators
  take them: without the CoP-in-polygon measure, see ``zmpgait bench --evolve``);
- batch: ``batch_trials`` trials through one threaded Simulator on all cores,
  metrics taken in its pipeline as the evaluators do;
- the casings' cost: the states of one trial replayed through ``mj_forward``
  (collision detection, constraints, sensors) on the model and on a copy with
  the lower-leg casings' collisions (forearms, shins, toes) switched off, and
  on a copy with ``condim = 3`` contacts instead of 6, and on a copy with
  MuJoCo's island decomposition and midphase on (the flat world turns both
  off); the same states in all four, so ``casing_cost`` and ``condim6_cost``
  (time with / time without) are what those geoms and the rolling and
  torsional friction cost per step, ``islands_cost`` what the two switches
  would cost.
"""

from __future__ import annotations

import copy
import os
import statistics
import time
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout

from zmpgait.errors import ParameterError
from zmpgait.gait.kinematic import KinematicTrot
from zmpgait.gait.presets import trot
from zmpgait.measure.metrics import MetricsConfig, measure
from zmpgait.sim.trial import Simulator, TrialConfig

SINGLE_VS_BARE = 0.95
"""Target: one trial through the runner (planning, IK, rollout, trace, metrics)
at least this share of a bare ``mj_step`` loop's throughput."""

BATCH_VS_ROLLOUT = 0.9
"""Target: the threaded batch's speed-up over one trial at least this share of
the C rollouts' own speed-up on the same threads."""


@dataclass(frozen=True)
class BenchResult:
    """Medians of the three throughputs [physics steps per second] and ratios."""

    steps_per_trial: int
    single_vs_bare: float
    batch_vs_single: float
    rollout_scaling: float
    bare_steps_per_s: float
    trial_steps_per_s: float
    batch_steps_per_s: float
    batch_trials: int
    threads: int
    repeats: int
    casing_cost: float = float("nan")
    condim6_cost: float = float("nan")
    python_ms_per_trial: float = float("nan")
    """Time of one trial outside its C rollout [ms]: planning, IK, initial
    state, trace and metrics (single trials, no overlap)."""
    islands_cost: float = float("nan")
    """Time per step with MuJoCo's island decomposition and midphase on over
    the flat world's model (both off: bit-identical trials, zmpgait.sim.world)."""

    @property
    def batch_vs_rollout(self) -> float:
        """The batch's scaling over one trial as a share of the C rollouts' own
        scaling on the same threads (1: the runner scales as the bare C does)."""
        return self.batch_vs_single / self.rollout_scaling

    def as_dict(self) -> dict[str, float | int]:
        return {
            "casing_cost": self.casing_cost,
            "condim6_cost": self.condim6_cost,
            "islands_cost": self.islands_cost,
            "python_ms_per_trial": self.python_ms_per_trial,
            "steps_per_trial": self.steps_per_trial,
            "bare_steps_per_s": self.bare_steps_per_s,
            "trial_steps_per_s": self.trial_steps_per_s,
            "batch_steps_per_s": self.batch_steps_per_s,
            "single_vs_bare": self.single_vs_bare,
            "batch_vs_single": self.batch_vs_single,
            "rollout_scaling": self.rollout_scaling,
            "batch_vs_rollout": self.batch_vs_rollout,
            "batch_trials": self.batch_trials,
            "threads": self.threads,
            "repeats": self.repeats,
        }


def run_bench(duration: float = 10.0, repeats: int = 9, threads: int | None = None,
              batch_trials: int | None = None) -> BenchResult:
    """Measure the three throughputs (see module doc)."""
    threads = threads or os.cpu_count() or 1
    batch_trials = batch_trials or 8 * threads
    per_round = batch_trials // threads  # equal wall time per run, ideally
    cfg = TrialConfig(duration=duration)
    gait = trot()
    mcfg = MetricsConfig(cop_support=False)
    with Simulator(nthread=0) as single, Simulator(nthread=threads) as batch:
        planner = KinematicTrot(gait, single.robot)
        ctrl = single.controls(planner, cfg)
        x0 = single.initial_state(planner, ctrl[0])
        m, d, n_sub = single.model, mujoco.MjData(single.model), single.n_sub
        steps = ctrl.shape[0] * n_sub

        def loop(model: mujoco.MjModel, data: mujoco.MjData) -> float:
            t0 = time.perf_counter()
            for _ in range(per_round):
                mujoco.mj_setState(model, data, x0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
                for u in ctrl:
                    data.ctrl[:] = u
                    mujoco.mj_step(model, data, n_sub)
            return per_round * steps / (time.perf_counter() - t0)

        def bare() -> float:
            return loop(m, d)

        # the casings' and condim's cost: one trial's states replayed
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i) or ""
                 for i in range(m.ngeom)]
        casings = [i for i, n in enumerate(names) if n.endswith(("_forearm", "_shin", "_toes"))]
        no_casing, condim3, islands = copy.copy(m), copy.copy(m), copy.copy(m)
        islands.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_ISLAND
                                         | mujoco.mjtDisableBit.mjDSBL_MIDPHASE)
        no_casing.geom_contype[casings] = 0
        no_casing.geom_conaffinity[casings] = 0
        condim3.geom_condim[:] = np.minimum(condim3.geom_condim, 3)
        replay = np.empty((ctrl.shape[0], single.nstate))
        mujoco.mj_setState(m, d, x0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        for k, u in enumerate(ctrl):
            d.ctrl[:] = u
            mujoco.mj_step(m, d, n_sub)
            mujoco.mj_getState(m, d, replay[k], mujoco.mjtState.mjSTATE_FULLPHYSICS)

        def forward(model: mujoco.MjModel) -> float:
            data = mujoco.MjData(model)
            t0 = time.perf_counter()
            for x in replay:
                mujoco.mj_setState(model, data, x, mujoco.mjtState.mjSTATE_FULLPHYSICS)
                mujoco.mj_forward(model, data)
            return time.perf_counter() - t0

        def trial() -> float:
            rolled = single.rollout_s
            t0 = time.perf_counter()
            for _ in range(per_round):
                tr = single.run_one(KinematicTrot(gait, single.robot), cfg)
                measure(tr, gait.timing.period, mcfg)
            wall = time.perf_counter() - t0
            runs["python_ms"].append(1e3 * (wall - (single.rollout_s - rolled)) / per_round)
            return per_round * steps / wall

        def batched() -> float:
            t0 = time.perf_counter()
            planners = [KinematicTrot(gait, batch.robot) for _ in range(batch_trials)]
            batch.run(planners, cfg, post=lambda _, tr: measure(tr, gait.timing.period, mcfg))
            return batch_trials * steps / (time.perf_counter() - t0)

        # The machine's own ceiling: the same C rollouts on one thread and on
        # all, preallocated, no Python work at all.
        x0s = np.tile(x0, (batch_trials, 1))
        u = np.repeat(ctrl, n_sub, axis=0)[None].repeat(batch_trials, axis=0)
        outs = (np.empty((batch_trials, steps, single.nstate)),
                np.empty((batch_trials, steps, m.nsensordata)))
        datas = [mujoco.MjData(m) for _ in range(threads)]

        def raw(nthread: int) -> float:
            with rollout.Rollout(nthread=nthread) as pool:
                t0 = time.perf_counter()
                pool.rollout(m, datas[: max(nthread, 1)], x0s, u, state=outs[0],
                             sensordata=outs[1])
                return batch_trials * steps / (time.perf_counter() - t0)

        runs: dict[str, list[float]] = {"python_ms": []}
        bare(), trial(), batched(), raw(0), raw(threads), forward(m)  # warm-up
        runs.update({"bare": [], "trial": [], "batch": [], "raw1": [],
                                        "rawn": [], "fwd": [], "fwd_no_casing": [],
                                        "fwd_condim3": [], "fwd_islands": [], "python_ms": []})
        for _ in range(repeats):
            runs["batch"].append(batched())
            runs["bare"].append(bare())
            runs["fwd"].append(forward(m))
            runs["fwd_no_casing"].append(forward(no_casing))
            runs["fwd_condim3"].append(forward(condim3))
            runs["fwd_islands"].append(forward(islands))
            runs["trial"].append(trial())
            runs["raw1"].append(raw(0))
            runs["rawn"].append(raw(threads))
    med = {k: statistics.median(v) for k, v in runs.items()}
    pairs = list(zip(runs["bare"], runs["trial"], runs["batch"], strict=True))
    return BenchResult(
        steps_per_trial=steps,
        single_vs_bare=statistics.median(t / b for b, t, _ in pairs),
        batch_vs_single=statistics.median(m / t for _, t, m in pairs),
        rollout_scaling=statistics.median(
            n / one for one, n in zip(runs["raw1"], runs["rawn"], strict=True)),
        bare_steps_per_s=med["bare"],
        trial_steps_per_s=med["trial"],
        batch_steps_per_s=med["batch"],
        batch_trials=batch_trials,
        threads=threads,
        repeats=repeats,
        casing_cost=statistics.median(
            a / b for a, b in zip(runs["fwd"], runs["fwd_no_casing"], strict=True)),
        condim6_cost=statistics.median(
            a / b for a, b in zip(runs["fwd"], runs["fwd_condim3"], strict=True)),
        python_ms_per_trial=med["python_ms"],
        islands_cost=statistics.median(
            a / b for a, b in zip(runs["fwd_islands"], runs["fwd"], strict=True)),
    )


def format_bench(r: BenchResult) -> str:
    """Readable table of a :class:`BenchResult`."""
    rows = [
        ("bare mj_step loop", r.bare_steps_per_s, ""),
        ("one trial (runner)", r.trial_steps_per_s, f"{r.single_vs_bare:.2f} x bare"),
        (f"  of which outside the C rollout: {r.python_ms_per_trial:.1f} ms a trial", None, ""),
        (f"batch of {r.batch_trials} on {r.threads} threads", r.batch_steps_per_s,
         f"{r.batch_vs_single:.2f} x single"),
    ]
    lines = [f"{r.steps_per_trial} physics steps per trial, medians of {r.repeats} rounds"
             " (ratios: medians of per-round ratios)",
             f"{'':34s}{'steps/s':>12s}  ratio"]
    lines += [f"{name:34s}{sps:12,.0f}  {ratio}" if sps is not None else name
              for name, sps, ratio in rows]
    lines.append(f"{'ceiling: C rollouts alone, all vs one thread':44s}  "
                 f"{r.rollout_scaling:.2f} x")
    lines.append(f"cost per step, same states: lower-leg casings {r.casing_cost:.2f} x, "
                 f"condim 6 instead of 3 {r.condim6_cost:.2f} x, islands and midphase on "
                 f"{r.islands_cost:.2f} x")
    single = "met" if r.single_vs_bare >= SINGLE_VS_BARE else "MISSED"
    batch = "met" if r.batch_vs_rollout >= BATCH_VS_ROLLOUT else "MISSED"
    lines.append(f"targets: single/bare >= {SINGLE_VS_BARE:.2f} ({single}), batch scaling / "
                 f"C rollout scaling = {r.batch_vs_rollout:.2f} >= {BATCH_VS_ROLLOUT:.2f} "
                 f"({batch})")
    return "\n".join(lines)


@dataclass(frozen=True)
class EvolveBenchResult:
    """Population-evaluation throughput against bare mj_step loops on all cores."""

    trials: int
    steps_per_trial: int
    threads: int
    repeats: int
    trials_per_s: float
    eval_steps_per_s: float
    bare_steps_per_s: float
    eval_vs_bare: float
    evaluator: str
    baseline: str = ""
    """An evaluator timed in the same rounds for comparison (``process`` beside
    ``ray`` and ``warp``)."""
    baseline_trials_per_s: float = float("nan")
    vs_baseline: float = float("nan")
    """Median of the per-round ratios evaluator / baseline (trials/s)."""
    agreement: dict[str, object] | None = None
    """With ``warp``: :func:`agreement` of its last round with the C baseline's."""
    device: str = ""
    """Where ``warp`` ran (a GPU, or Warp's CPU device)."""

    @property
    def seconds_per_1000_trials(self) -> float:
        return 1000.0 / self.trials_per_s

    def as_dict(self) -> dict[str, float | int]:
        return {"trials": self.trials, "steps_per_trial": self.steps_per_trial,
                "threads": self.threads, "repeats": self.repeats,
                "trials_per_s": self.trials_per_s,
                "seconds_per_1000_trials": self.seconds_per_1000_trials,
                "eval_steps_per_s": self.eval_steps_per_s,
                "bare_steps_per_s": self.bare_steps_per_s, "eval_vs_bare": self.eval_vs_bare,
                "evaluator": self.evaluator,
                **({"baseline": self.baseline,
                    "baseline_trials_per_s": self.baseline_trials_per_s,
                    "vs_baseline": self.vs_baseline,
                    f"vs_{self.baseline}": self.vs_baseline} if self.baseline else {}),
                **({"device": self.device, **self.agreement} if self.agreement else {})}


def bench_population(trials: int) -> tuple[list, list[int]]:
    """The benchmark's population: ``trials`` ZMP trots with perturbed postures
    (all of which walk), and their trial seeds."""
    from zmpgait.evolution.genome import Genome
    from zmpgait.gait.presets import zmp_trot

    genome = Genome.preset("zmp", zmp_trot(), free=["posture.fore_y", "posture.hind_y"])
    rng = np.random.default_rng(0)
    x0 = genome.encode(genome.seed)
    gaits = [genome.decode(x0 + rng.uniform(-1.0, 1.0, x0.size)) for _ in range(trials)]
    return gaits, list(range(trials))


def check_walked(evaluations: list, duration: float) -> None:
    """The benchmark times walks: refuse (on one line) trials too short for its gaits."""
    bad = next((e for e in evaluations if not e.valid), None)
    if bad is not None:
        raise ParameterError(f"--duration {duration:g}: the benchmark's gaits do not all "
                             f"walk in trials this short ({bad.reason}); give at least 1 s")


AGREEMENT = {"speed": ("speed_mm_s", 0.01), "accel_change": ("accel_change", 0.05)}
"""How close the warp evaluator's population means must be to the C backend's
(relative): the trial-to-trial noise of a 10-s trial, not its precision."""


def agreement(warp: list, c: list) -> dict[str, object]:
    """Whether a warp evaluation agrees with the C backend's on the same trials.

    They agree when the same trials are valid (none falls in one and walks in
    the other) and, over the trials valid in both, the mean speed is within 1 %
    and the mean σ (``accel_change``) within 5 % (:data:`AGREEMENT`). The
    per-trial relative differences are reported beside: single precision
    drifts a walk apart over seconds, as any perturbation does.
    """
    same = [a.valid == b.valid for a, b in zip(warp, c, strict=True)]
    both = [(a, b) for a, b in zip(warp, c, strict=True) if a.valid and b.valid]
    out: dict[str, object] = {"same_validity": all(same),
                              "validity_mismatches": same.count(False),
                              "trials_compared": len(both)}
    ok = all(same) and bool(both)
    for key, (metric, tol) in AGREEMENT.items():
        x = np.array([a.metrics[metric] for a, _ in both])
        y = np.array([b.metrics[metric] for _, b in both])
        rel = float(abs(x.mean() / y.mean() - 1.0)) if both else float("nan")
        per = np.abs(x / y - 1.0) if both else np.array([np.nan])
        out[f"{key}_mean_rel_diff"] = rel
        out[f"{key}_trial_rel_diff_median"] = float(np.median(per))
        out[f"{key}_trial_rel_diff_max"] = float(per.max())
        ok = ok and rel <= tol
    out["agrees_with_c"] = ok
    return out


def run_evolve_bench(duration: float = 10.0, repeats: int = 5, threads: int | None = None,
                     trials: int | None = None, evaluator: str | None = None) -> EvolveBenchResult:
    """Time one GA population's evaluation against the bare loop, side by side.

    - evaluation: ``trials`` ten-second trials of slightly perturbed ZMP gaits
      (all of which walk) through ``evaluator`` (default: the one ``zmpgait
      evolve`` uses), as evolution runs them: decoding, ZMP planning, IK,
      rollout, metrics;
    - bare: the same number of trials' steps as ``threads`` Python threads of
      ``mj_step`` loops (the binding releases the GIL), nothing recorded;
    - for ``ray`` (a local Ray instance on ``threads`` cores, or ``RAY_ADDRESS``'s
      cluster), the ``process`` evaluator too, in the same rounds.

    The ratios are medians of per-round ratios.
    """
    import threading

    from zmpgait.evolution.config import EvolveConfig
    from zmpgait.evolution.evaluators import make_evaluator
    from zmpgait.gait.presets import zmp_trot
    from zmpgait.gait.zmp import ZmpTrot

    threads = threads or os.cpu_count() or 1
    trials = trials or 16 * threads
    cfg = TrialConfig(duration=duration)
    gaits, seeds = bench_population(trials)
    name = evaluator or EvolveConfig().run.evaluator
    baseline = "process" if name in ("ray", "warp") else ""
    evaluators = {name: make_evaluator(name, cfg, EvolveConfig().metrics, threads)}
    with Simulator(nthread=0) as single:
        planner = ZmpTrot(zmp_trot(), single.robot)
        ctrl = single.controls(planner, cfg)
        x_start = single.initial_state(planner, ctrl[0])
        m, n_sub = single.model, single.n_sub
    steps = ctrl.shape[0] * n_sub
    per_thread = [trials // threads + (1 if k < trials % threads else 0) for k in range(threads)]

    def bare_worker(n: int) -> None:
        d = mujoco.MjData(m)
        for _ in range(n):
            mujoco.mj_setState(m, d, x_start, mujoco.mjtState.mjSTATE_FULLPHYSICS)
            for u in ctrl:
                d.ctrl[:] = u
                mujoco.mj_step(m, d, n_sub)

    def bare() -> float:
        workers = [threading.Thread(target=bare_worker, args=(n,)) for n in per_thread]
        t0 = time.perf_counter()
        for w in workers:
            w.start()
        for w in workers:
            w.join()
        return trials * steps / (time.perf_counter() - t0)

    last: dict[str, list] = {}

    def evaluate(which: str = name) -> tuple[float, float]:
        t0 = time.perf_counter()
        out = evaluators[which].evaluate(gaits, seeds)
        wall = time.perf_counter() - t0
        check_walked(out, duration)
        last[which] = out
        return trials / wall, trials * steps / wall

    try:
        if baseline:
            evaluators[baseline] = make_evaluator(baseline, cfg, EvolveConfig().metrics,
                                                  threads)
        for which in evaluators:  # warm-up
            evaluate(which)
        bare()
        rows, base = [], []
        for k in range(repeats):  # the baseline before and after in turn
            if baseline and k % 2:
                base.append(evaluate(baseline)[0])
            tps, esps = evaluate()
            rows.append((tps, esps, bare()))
            if baseline and not k % 2:
                base.append(evaluate(baseline)[0])
    finally:
        for ev in evaluators.values():
            ev.close()
    device = ""
    if name == "warp":
        from zmpgait.sim.warp_rollout import warp_device_name

        device = warp_device_name()
    return EvolveBenchResult(
        trials=trials, steps_per_trial=steps, threads=threads, repeats=repeats,
        trials_per_s=statistics.median(r[0] for r in rows),
        eval_steps_per_s=statistics.median(r[1] for r in rows),
        bare_steps_per_s=statistics.median(r[2] for r in rows),
        eval_vs_bare=statistics.median(r[1] / r[2] for r in rows),
        evaluator=name,
        baseline=baseline,
        baseline_trials_per_s=statistics.median(base) if base else float("nan"),
        vs_baseline=(statistics.median(r[0] / b for r, b in zip(rows, base, strict=True))
                     if base else float("nan")),
        agreement=agreement(last["warp"], last["process"]) if name == "warp" else None,
        device=device,
    )


def format_evolve_bench(r: EvolveBenchResult) -> str:
    """Readable table of an :class:`EvolveBenchResult`."""
    met = "met" if r.seconds_per_1000_trials < 90 else "MISSED"
    met2 = "met" if r.eval_vs_bare >= 0.9 else "MISSED"
    base_sps = r.baseline_trials_per_s * r.steps_per_trial
    beside = ([f"{f'evaluation ({r.baseline} evaluator)':34s}{base_sps:12,.0f} steps/s"
               f"  {r.baseline_trials_per_s:6.1f} trials/s  ({r.evaluator} / {r.baseline} "
               f"{r.vs_baseline:.2f}, same rounds)"] if r.baseline else [])
    a = r.agreement
    agree = ([f"{'warp on':34s}{r.device}",
              f"{'agrees with C':34s}{'yes' if a['agrees_with_c'] else 'NO'}: same trials "
              f"valid {'yes' if a['same_validity'] else 'no'}, mean speed "
              f"{100 * a['speed_mean_rel_diff']:.2f} % apart (<= 1 %), mean sigma "
              f"{100 * a['accel_change_mean_rel_diff']:.2f} % (<= 5 %); per trial, median "
              f"{100 * a['speed_trial_rel_diff_median']:.2f} % and "
              f"{100 * a['accel_change_trial_rel_diff_median']:.2f} %"] if a else [])
    return "\n".join([
        f"population of {r.trials} trials x {r.steps_per_trial} steps on {r.threads} threads, "
        f"medians of {r.repeats} rounds",
        f"{f'evaluation ({r.evaluator} evaluator)':34s}{r.eval_steps_per_s:12,.0f} steps/s"
        f"  {r.trials_per_s:6.1f} trials/s",
        *beside,
        f"{'bare mj_step loops, all cores':34s}{r.bare_steps_per_s:12,.0f} steps/s",
        f"{'1000 trials take':34s}{r.seconds_per_1000_trials:12.1f} s  (target < 90 s: {met})",
        f"{'evaluation / bare':34s}{r.eval_vs_bare:12.2f}    (target >= 0.90: {met2})",
        *agree,
    ])
