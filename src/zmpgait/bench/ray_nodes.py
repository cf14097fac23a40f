"""How the ``ray`` evaluator scales with nodes: one population on local Ray
clusters of 1, 2, ..., N nodes.

``zmpgait bench --evolve --evaluator ray --nodes N``: for n = 1..N, a local
cluster (``ray.cluster_utils.Cluster``, the multi-node cluster Ray's own tests
use) of n nodes with c CPUs each (c = ``threads // N``, at least 1), reached by
its address as a remote cluster would be; a :class:`~zmpgait.evolution.ray_backend.RayEvaluator`
with one actor per CPU, spread over the nodes; a warm-up round, then
``repeats`` rounds of the benchmark population (:func:`zmpgait.bench.throughput.bench_population`).
Beside each round, in the same loop, the ``process`` evaluator with as many
workers on this machine (``n c``), so that each size has its local reference
measured under the same load.

On one machine the nodes are sets of processes of the same host: what this
measures is Ray's cost per node (scheduling, object transfer through each
node's store, actors spread over raylets), not a network. Reported per size:
trials/s (medians over rounds), ``vs_one_node`` (the ratio of medians to the
one-node cluster), ``efficiency`` (``vs_one_node / n``) and ``vs_process``
(the median of the per-round ratios to the process evaluator).
"""

from __future__ import annotations

import os
import statistics
import time
from dataclasses import dataclass, field
from typing import Any

from zmpgait.errors import ParameterError


@dataclass(frozen=True)
class NodeScaling:
    """The measurements of :func:`run_node_scaling`."""

    trials: int
    steps_per_trial: int
    cpus_per_node: int
    repeats: int
    rows: list[dict[str, Any]] = field(default_factory=list)
    """Per cluster size: nodes, cpus, ray_trials_per_s, process_trials_per_s,
    vs_one_node, efficiency, vs_process, actors_per_node."""

    def as_dict(self) -> dict[str, Any]:
        return {"evaluator": "ray", "trials": self.trials,
                "steps_per_trial": self.steps_per_trial, "cpus_per_node": self.cpus_per_node,
                "repeats": self.repeats, "node_scaling": self.rows}


def run_node_scaling(nodes: int = 2, threads: int | None = None, duration: float = 10.0,
                     repeats: int = 5, trials: int | None = None) -> NodeScaling:
    """The benchmark (module doc) on clusters of 1..``nodes`` nodes."""
    from zmpgait.evolution.evaluators import require_ray

    require_ray("--nodes")
    import ray
    from ray.cluster_utils import Cluster

    from zmpgait.bench.throughput import bench_population, check_walked
    from zmpgait.evolution.config import EvolveConfig
    from zmpgait.evolution.evaluators import make_evaluator
    from zmpgait.evolution.ray_backend import RayEvaluator
    from zmpgait.gait.presets import zmp_trot
    from zmpgait.gait.zmp import ZmpTrot
    from zmpgait.sim.trial import Simulator, TrialConfig

    if isinstance(nodes, bool) or not isinstance(nodes, int) or not 1 <= nodes <= 16:
        raise ParameterError(f"--nodes {nodes!r}: allowed an integer in [1, 16]")
    threads = threads or os.cpu_count() or 1
    per_node = max(1, threads // nodes)
    trials = trials or 8 * nodes * per_node
    cfg, metrics = TrialConfig(duration=duration), EvolveConfig().metrics
    gaits, seeds = bench_population(trials)
    with Simulator(nthread=0) as sim:  # physics steps per trial, as bench --evolve counts them
        steps = sim.controls(ZmpTrot(zmp_trot(), sim.robot), cfg).shape[0] * sim.n_sub

    def timed(ev: Any) -> float:
        t0 = time.perf_counter()
        out = ev.evaluate(gaits, seeds)
        wall = time.perf_counter() - t0
        check_walked(out, duration)
        return trials / wall

    if ray.is_initialized():
        ray.shutdown()
    rows: list[dict[str, Any]] = []
    for n in range(1, nodes + 1):
        cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": per_node})
        try:
            for _ in range(n - 1):
                cluster.add_node(num_cpus=per_node)
            cluster.wait_for_nodes()
            ev = make_evaluator("ray", cfg, metrics, address=cluster.address)
            local = make_evaluator("process", cfg, metrics, n * per_node)
            try:
                assert isinstance(ev, RayEvaluator)
                placed = ev.nodes()
                timed(ev), timed(local)  # warm-up
                r, p = [], []
                for k in range(repeats):  # the process evaluator before and after in turn
                    if k % 2:
                        p.append(timed(local))
                    r.append(timed(ev))
                    if not k % 2:
                        p.append(timed(local))
            finally:
                ev.close()
                local.close()
        finally:
            if ray.is_initialized():
                ray.shutdown()
            cluster.shutdown()
        rows.append({"nodes": n, "cpus": n * per_node,
                     "actors_per_node": sorted(placed.count(x) for x in set(placed)),
                     "ray_trials_per_s": statistics.median(r),
                     "process_trials_per_s": statistics.median(p),
                     "vs_process": statistics.median(a / b for a, b in zip(r, p, strict=True)),
                     "ray_rounds": r, "process_rounds": p})
    one = rows[0]["ray_trials_per_s"]
    for row in rows:
        row["vs_one_node"] = row["ray_trials_per_s"] / one
        row["efficiency"] = row["vs_one_node"] / row["nodes"]
    return NodeScaling(trials=trials, steps_per_trial=steps, cpus_per_node=per_node,
                       repeats=repeats, rows=rows)


def format_node_scaling(r: NodeScaling) -> str:
    """Readable table of a :class:`NodeScaling`."""
    lines = [f"population of {r.trials} trials x {r.steps_per_trial} steps; local Ray "
             f"clusters of {r.cpus_per_node} CPU(s) per node; medians of {r.repeats} rounds",
             f"{'nodes':>5} {'CPUs':>5} {'ray trials/s':>13} {'vs 1 node':>10} "
             f"{'efficiency':>11} {'process trials/s':>17} {'ray/process':>12}"]
    for row in r.rows:
        lines.append(f"{row['nodes']:5d} {row['cpus']:5d} {row['ray_trials_per_s']:13.1f} "
                     f"{row['vs_one_node']:10.2f} {row['efficiency']:11.2f} "
                     f"{row['process_trials_per_s']:17.1f} {row['vs_process']:12.2f}")
    return "\n".join(lines)
