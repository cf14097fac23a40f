"""The ``ray`` backend: a population's trials on the actors of a Ray cluster.

Each actor is a Ray worker process holding one single-threaded
:class:`~zmpgait.sim.trial.Simulator`, built once (as a ``process`` worker
builds its own); a population is cut into chunks of consecutive individuals,
about :data:`CHUNKS_PER_ACTOR` per actor, and every actor takes the next
chunk as soon as it is free, so a faster node takes more of them. A chunk is
the same :func:`~zmpgait.evolution.evaluate.evaluate_gaits` call as anywhere
else, and a trial's physics does not depend on the process or node running
it: the fitnesses are those of the ``serial`` backend, bit for bit.

An actor that dies (its process killed, its node lost) takes only its chunk
with it: the actor is created again, and the chunk runs again on the first
actor free; a chunk lost :data:`~zmpgait.evolution.evaluate.WORKER_RETRIES`
+ 1 times stops the run with a :class:`~zmpgait.evolution.evaluate.WorkerError`
(the last checkpoint is intact). A new actor takes work once it has started,
so an actor that cannot be placed (a node gone) leaves the others to do the work.

``address`` ``""`` starts a local Ray instance on ``threads`` cores (all by
default), unless this process is already connected to one (then that one is
used) or ``RAY_ADDRESS`` names a cluster; otherwise it is what ``ray.init``
takes (``HEAD:6379``, ``auto``, ``ray://HEAD:10001``). Every node needs the
same zmpgait and ray installed. Only this module imports :mod:`ray`, and
only :func:`~zmpgait.evolution.evaluators.make_evaluator` imports this module,
for ``evaluator = "ray"``.
"""

from __future__ import annotations

import collections
import math
import os
import socket
from collections.abc import Sequence

import ray
from ray import exceptions as rex

from zmpgait.errors import ZmpgaitError
from zmpgait.evolution.evaluate import (
    WORKER_RETRIES,
    Evaluation,
    WorkerError,
    evaluate_gaits,
    plannable,
    trial_simulator,
)
from zmpgait.gait.params import GaitParams
from zmpgait.measure.metrics import MetricsConfig
from zmpgait.sim.randomize import RandomizationConfig
from zmpgait.sim.trial import TrialConfig

CHUNKS_PER_ACTOR = 2
"""Chunks a population is cut into per actor: load balance against per-call cost."""

_LOST = (rex.RayActorError, rex.ActorUnavailableError, rex.ObjectLostError,
         rex.WorkerCrashedError, rex.NodeDiedError)
"""What ``ray.get`` raises when a chunk's actor or node died (not a bug in the chunk)."""


class RayClusterError(ZmpgaitError, ConnectionError):
    """Ray could not start or reach the cluster (reported on one line)."""


def init_ray(address: str = "", num_cpus: int | None = None) -> None:
    """Connect this process to the cluster at ``address``, or start a local Ray
    instance on ``num_cpus`` cores (``address`` ``""``, no ``RAY_ADDRESS``);
    dashboard off, worker output and Ray's own logging below errors not shown."""
    address = address or os.environ.get("RAY_ADDRESS", "")
    if address:
        _check_reachable(address)
    try:
        ray.init(address=address or None, num_cpus=None if address else num_cpus,
                 include_dashboard=False, log_to_driver=False, configure_logging=True,
                 logging_level="ERROR")
    except (ConnectionError, RuntimeError, ValueError, TimeoutError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        where = f"at {address}" if address else "locally"
        raise RayClusterError(f"cannot start or reach a Ray cluster {where}: {first[:200]}"
                              ) from None


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """Refuse at once a ``HOST:PORT`` address nothing listens on (``ray.init`` would
    retry for minutes)."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        return  # "auto", or a form ray.init itself judges
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise RayClusterError(f"cannot reach a Ray cluster at {address} "
                              f"({exc.strerror or exc}); start its head node with "
                              "ray start --head, or check the address") from None


@ray.remote(num_cpus=1, max_restarts=0)
class SimActor:
    """One Ray worker: a single-threaded Simulator (randomising its trials when
    ``rand`` is given), built once."""

    def __init__(self, trial: TrialConfig, metrics: MetricsConfig,
                 rand: RandomizationConfig | None = None) -> None:
        self.sim = trial_simulator(0, rand)
        self.trial, self.metrics = trial, metrics

    def pid(self) -> int:
        """This actor's process ID (also its readiness ping)."""
        return os.getpid()

    def node(self) -> str:
        """The ID of the Ray node this actor runs on."""
        return ray.get_runtime_context().get_node_id()

    def evaluate(self, gaits: list[GaitParams], seeds: list[int]) -> list[Evaluation]:
        return evaluate_gaits(self.sim, gaits, seeds, self.trial, self.metrics)

    def plannable(self, gaits: list[GaitParams]) -> list[str]:
        return [plannable(g, self.sim.robot, self.trial) for g in gaits]


class RayEvaluator:
    """The ``ray`` backend (module doc): ``workers`` actors (0: one per CPU of the
    cluster) on the cluster at ``address``."""

    def __init__(self, trial: TrialConfig, metrics: MetricsConfig, workers: int = 0,
                 address: str = "", rand: RandomizationConfig | None = None) -> None:
        self.trial, self.metrics, self.rand = trial, metrics, rand
        self.restarts = 0  # actors created again after one died
        self.started = not ray.is_initialized()
        """Whether this evaluator connected this process to Ray (close() disconnects)."""
        if self.started:
            init_ray(address, workers or os.cpu_count() or 1)
        cpus = int(ray.cluster_resources().get("CPU", 0))
        self.workers = max(1, min(workers, cpus) if workers and cpus else workers or cpus)
        self.actors: list = [None] * self.workers
        self._idle: list[int] = []  # slots whose actor has started and has no chunk
        self._starting: dict = {}  # readiness ping -> slot
        self._fails = [0] * self.workers  # starts in a row that died, per slot
        for k in range(self.workers):
            self._start(k)

    def _start(self, k: int) -> None:
        """(Re)create the actor of slot ``k``; it takes work once its ping is back."""
        self.actors[k] = SimActor.options(scheduling_strategy="SPREAD").remote(
            self.trial, self.metrics, self.rand)
        self._starting[self.actors[k].pid.remote()] = k

    def _lost(self, k: int) -> None:
        """The actor of slot ``k`` died: kill what is left of it, start another."""
        self.restarts += 1
        try:
            ray.kill(self.actors[k], no_restart=True)
        except (ValueError, *_LOST):
            pass
        self._start(k)

    def pids(self) -> list[int]:
        """Process IDs of the actors, in slot order (waits for them to start)."""
        return ray.get([a.pid.remote() for a in self.actors])

    def nodes(self) -> list[str]:
        """Ray node IDs of the actors, in slot order."""
        return ray.get([a.node.remote() for a in self.actors])

    def evaluate(self, gaits: Sequence[GaitParams], seeds: Sequence[int]) -> list[Evaluation]:
        return self._map("evaluate", gaits, seeds)

    def plannable(self, gaits: Sequence[GaitParams]) -> list[str]:
        return self._map("plannable", gaits)

    def _map(self, method: str, *columns: Sequence) -> list:
        """Actor ``method`` over chunks of ``columns``, the results in order; a chunk
        lost with its actor runs again, up to :data:`WORKER_RETRIES` times."""
        n = len(columns[0])
        if n == 0:
            return []
        size = math.ceil(n / (CHUNKS_PER_ACTOR * self.workers))
        chunks = [(a, min(a + size, n)) for a in range(0, n, size)]
        todo = collections.deque(chunks)
        lost = dict.fromkeys(chunks, 0)
        done: dict[tuple[int, int], list] = {}
        running: dict = {}  # result -> (chunk, slot)
        while len(done) < len(chunks):
            while todo and self._idle:
                k, (a, b) = self._idle.pop(0), todo.popleft()
                ref = getattr(self.actors[k], method).remote(*(list(c[a:b]) for c in columns))
                running[ref] = ((a, b), k)
            [ref], _ = ray.wait([*running, *self._starting], num_returns=1)
            if ref in self._starting:
                k = self._starting.pop(ref)
                try:
                    ray.get(ref)
                except _LOST as exc:
                    self._fails[k] += 1
                    if self._fails[k] > WORKER_RETRIES:
                        raise WorkerError(f"Ray could not start an evaluation actor "
                                          f"{WORKER_RETRIES + 1} times ({_first_line(exc)})"
                                          ) from None
                    self._lost(k)
                else:
                    self._fails[k] = 0
                    self._idle.append(k)
                continue
            chunk, k = running.pop(ref)
            try:
                done[chunk] = ray.get(ref)
            except _LOST as exc:
                lost[chunk] += 1
                if lost[chunk] > WORKER_RETRIES:
                    raise WorkerError(
                        f"Ray actors died {WORKER_RETRIES + 1} times evaluating individuals "
                        f"{chunk[0]}-{chunk[1] - 1} of this round ({_first_line(exc)}); the "
                        "last checkpoint is intact: continue with zmpgait evolve --resume "
                        "RUN_DIR") from None
                self._lost(k)
                todo.appendleft(chunk)
            else:
                self._idle.append(k)
        return [e for chunk in chunks for e in done[chunk]]

    def close(self) -> None:
        """Kill the actors; disconnect from Ray (and stop a local instance) if this
        evaluator connected."""
        if not ray.is_initialized():
            return
        for actor in self.actors:
            if actor is not None:
                try:
                    ray.kill(actor, no_restart=True)
                except (ValueError, *_LOST):
                    pass
        self.actors = [None] * self.workers
        self._idle, self._starting = [], {}
        if self.started:
            ray.shutdown()


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:160]
