"""The robot in the loop: an evaluator that hands each gait to an outside program.

The paper evolved its gait on the robot: a PC ran the GA, the ERS-7 walked each
gait and measured it. :class:`CommandEvaluator` (``run.evaluator = "command"``,
the program in the config's ``[robot]`` table) does the GA's side of that: it
starts the program, and for each gait writes its motion file (the 8 ms joint
targets, :func:`zmpgait.gait.motion.motion_of_gait`, a CSV of
:mod:`zmpgait.gait.motion_file`) and sends the program one JSON line; the
program walks it (on a robot, or in ``zmpgait robot-sim``) and answers with
what was measured; the fitness is computed here, with the same code as in
simulation (:func:`zmpgait.measure.metrics.fitness_of`). The protocol,
``zmpgait-robot/1``, is in docs/robot-loop.md:

- zmpgait → program: ``hello`` (the protocol, the trial and metrics settings),
  ``trial`` (an id, the gait, its seed, the motion file), ``bye``;
- program → zmpgait: ``hello`` (the protocol, how many robots it drives),
  ``pause`` (seconds to wait: a battery to change), ``result`` (the id, status
  ``ok`` with the four terms or the raw logs they are measured from,
  :mod:`zmpgait.measure.logs`, or ``failed`` with a reason).

A reply that does not come within ``timeout_s``, a line that is not the
protocol, or a program that exits: the program is started again and the
trial sent again, ``retries`` times; then the run stops with one line, its
checkpoint kept, and ``zmpgait evolve --resume`` continues it.
"""

from __future__ import annotations

import json
import math
import queue
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from zmpgait.errors import ParameterError
from zmpgait.evolution.evaluate import Evaluation, WorkerError, plannable
from zmpgait.gait.params import GaitParams
from zmpgait.measure.metrics import MetricsConfig, fitness_of
from zmpgait.sim.trial import TrialConfig

PROTOCOL = "zmpgait-robot/1"
TERMS = ("speed_mm_s", "direction_deviation_deg", "accel_change", "frame_loss")
"""The measured terms a result holds (docs/robot-loop.md)."""


@dataclass(frozen=True)
class RobotLoopConfig:
    """The config's ``[robot]`` table.

    Attributes:
        command: the program and its arguments (``["zmpgait", "robot-sim"]``;
            needed by ``run.evaluator = "command"``).
        timeout_s: how long to wait for each reply [s] (a pause restarts it).
        retries: how many times a trial is sent again, the program restarted,
            after a missing or unreadable reply or the program's exit.
        max_pause_s: the longest pause a program may ask for [s].
        motion_dir: where the motion files go ("" = a temporary folder, each
            file removed once its trial is answered; a folder given keeps them,
            about 230 kB a trial for a 10 s walk).
        distance_mm: with ``run.evaluator = "manual"``, the distance timed [mm].
    """

    command: tuple[str, ...] = ()
    timeout_s: float = 120.0
    retries: int = 2
    max_pause_s: float = 3600.0
    motion_dir: str = ""
    distance_mm: float = 2000.0

    def __post_init__(self) -> None:
        cmd = tuple(self.command) if isinstance(self.command, list | tuple) else self.command
        if (not isinstance(cmd, tuple)
                or not all(isinstance(c, str) and c and "\0" not in c for c in cmd)):
            raise ParameterError(f"robot.command = {self.command!r}; allowed: the program and "
                                 "its arguments, a list of strings (e.g. [\"zmpgait\", "
                                 "\"robot-sim\"])")
        object.__setattr__(self, "command", cmd)
        for name, lo, hi, unit in (("timeout_s", 0.1, 86400.0, "s"),
                                   ("max_pause_s", 0.0, 86400.0, "s"),
                                   ("distance_mm", 100.0, 100000.0, "mm")):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
                raise ParameterError(f"robot.{name} = {v!r} is out of bounds; allowed "
                                     f"[{lo:g}, {hi:g}] {unit}")
        if isinstance(self.retries, bool) or not isinstance(self.retries, int) or not (
                0 <= self.retries <= 100):
            raise ParameterError(f"robot.retries = {self.retries!r} is out of bounds; allowed "
                                 "[0, 100]")
        if not isinstance(self.motion_dir, str) or "\0" in self.motion_dir:
            raise ParameterError(f"robot.motion_dir = {self.motion_dir!r} must be a string (a "
                                 "folder)")


def plannable_gaits(gaits: Sequence[GaitParams], trial: TrialConfig) -> list[str]:
    """Each gait's reason it cannot be planned for ``trial`` on the ERS-7 ("" if it
    can): the screen a robot's evaluator runs here, before a robot walks it."""
    from zmpgait.robot.ers7 import ers7

    robot = ers7()
    return [plannable(g, robot, trial) for g in gaits]


def trial_motion(gait: GaitParams, trial: TrialConfig, path: Path) -> Path:
    """The motion a robot plays for one trial, written to ``path``: ``trial.ramp``
    seconds of ramp-in and of ramp-out around whole cycles covering
    ``trial.duration``; a MotionSequence where ``path`` ends in ``.mot``, else
    the CSV table."""
    from zmpgait.gait.motion import motion_of_gait
    from zmpgait.gait.motion_file import write_csv, write_tekkotsu
    from zmpgait.io.safefs import write_text
    from zmpgait.robot.ers7 import ers7

    cycles = max(1, math.ceil(trial.duration / gait.timing.period - 1e-9))
    m = motion_of_gait(gait, ers7(), cycles, trial.ramp)
    write = write_tekkotsu if path.suffix == ".mot" else write_csv
    return write_text(path, write(m, (), gait))


class _Program:
    """The running program: its lines read by a thread, so that a read can time out."""

    def __init__(self, command: Sequence[str]) -> None:
        try:
            self.proc = subprocess.Popen(list(command), stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, text=True, bufsize=1)
        except OSError as exc:
            raise ParameterError(f"robot.command {list(command)!r} cannot start: "
                                 f"{exc.strerror or exc}") from None
        self.lines: queue.Queue[str | None] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line)
        try:  # the output closed: the program is exiting; its status
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
        self.lines.put(None)

    def send(self, msg: dict[str, Any]) -> bool:
        try:
            assert self.proc.stdin is not None
            self.proc.stdin.write(json.dumps(msg) + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError, ValueError):
            return False
        return True

    def receive(self, timeout: float) -> dict[str, Any] | str:
        """The next message, or why there is none (a timeout, the program's
        exit, a line that is not a JSON object)."""
        try:
            line = self.lines.get(timeout=timeout)
        except queue.Empty:
            return f"no reply within {timeout:g} s"
        if line is None:
            return f"the program exited (status {self.proc.poll()})"
        try:
            msg = json.loads(line)
        except json.JSONDecodeError:
            return f"a line that is not JSON: {line.strip()[:80]!r}"
        return msg if isinstance(msg, dict) else f"a line that is not an object: {line[:80]!r}"

    def stop(self) -> None:
        self.send({"type": "bye"})
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


class CommandEvaluator:
    """Evaluate gaits with an outside program over ``zmpgait-robot/1`` (module doc)."""

    def __init__(self, trial: TrialConfig, metrics: MetricsConfig,
                 cfg: RobotLoopConfig) -> None:
        import dataclasses

        self.trial, self.metrics, self.cfg = trial, metrics, cfg
        self._hello = {"type": "hello", "protocol": PROTOCOL,
                       "trial": dataclasses.asdict(trial),
                       "metrics": {k: v for k, v in dataclasses.asdict(metrics).items()
                                   if k != "weights"}}
        self._tmp = None if cfg.motion_dir else tempfile.TemporaryDirectory(prefix="zmpgait-")
        self.motion_dir = Path(cfg.motion_dir or self._tmp.name)
        self.motion_dir.mkdir(parents=True, exist_ok=True)
        self._program: _Program | None = None
        self._count = 0
        self.robots = 1
        if not cfg.command:
            raise ParameterError("run.evaluator = 'command' needs robot.command: the program "
                                 "and its arguments, a list of strings (docs/robot-loop.md)")
        self._start()

    def _start(self) -> None:
        if self._program is not None:
            self._program.proc.kill()
            self._program.proc.wait()
        self._program = _Program(self.cfg.command)
        self._program.send(self._hello)
        reply = self._program.receive(self.cfg.timeout_s)
        if not isinstance(reply, dict) or reply.get("type") != "hello":
            raise WorkerError(f"robot.command {list(self.cfg.command)!r}: no hello "
                              f"({reply if isinstance(reply, str) else json.dumps(reply)[:80]})")
        if reply.get("protocol") != PROTOCOL:
            raise WorkerError(f"robot.command speaks {reply.get('protocol')!r}; this zmpgait "
                              f"speaks {PROTOCOL!r}")
        robots = reply.get("robots", 1)
        self.robots = robots if isinstance(robots, int) and robots >= 1 else 1

    def plannable(self, gaits: Sequence[GaitParams]) -> list[str]:
        return plannable_gaits(gaits, self.trial)

    def evaluate(self, gaits: Sequence[GaitParams], seeds: Sequence[int]) -> list[Evaluation]:
        out: list[Evaluation | None] = [None] * len(gaits)
        pending = []
        for i, (g, s) in enumerate(zip(gaits, seeds, strict=True)):
            self._count += 1
            pending.append((i, f"t{self._count}", g, int(s)))
        while pending:
            batch, pending = pending[:self.robots], pending[self.robots:]
            for i, ev in self._exchange(batch).items():
                out[i] = ev
        return [e if e is not None else Evaluation(-math.inf, False, "no result") for e in out]

    def _exchange(self, batch: list[tuple[int, str, GaitParams, int]]) -> dict[int, Evaluation]:
        """One batch of trials sent and answered, the program restarted and the
        unanswered ones sent again after a failure."""
        results: dict[int, Evaluation] = {}
        left = list(batch)
        for attempt in range(self.cfg.retries + 1):
            why = self._send_and_collect(left, results)
            left = [b for b in left if b[0] not in results]
            if not left:
                return results
            sys.stderr.write(f"zmpgait: robot: {why}; "
                             + (f"restarting {self.cfg.command[0]} and sending "
                                f"{', '.join(b[1] for b in left)} again\n"
                                if attempt < self.cfg.retries else "giving up\n"))
            if attempt < self.cfg.retries:
                self._start()
        raise WorkerError(f"the robot program {list(self.cfg.command)!r} gave no result for "
                          f"{', '.join(b[1] for b in left)} after {self.cfg.retries + 1} "
                          f"tries ({why}); the run stops here, its finished generations "
                          "kept in its folder (zmpgait evolve --resume continues from them)")

    def _send_and_collect(self, left, results: dict[int, Evaluation]) -> str:
        prog = self._program
        assert prog is not None
        by_id = {b[1]: b for b in left}
        for _i, tid, g, seed in left:
            path = trial_motion(g, self.trial, self.motion_dir / f"{tid}.csv")
            if not prog.send({"type": "trial", "id": tid, "seed": seed, "gait": g.to_dict(),
                              "motion": str(path), "motion_format": "csv"}):
                return "the program's input is closed"
        while by_id:
            msg = prog.receive(self.cfg.timeout_s)
            if isinstance(msg, str):
                return msg
            kind = msg.get("type")
            if kind == "pause":
                secs = msg.get("seconds", 0)
                if isinstance(secs, bool) or not isinstance(secs, int | float) or secs < 0:
                    return f"a pause of {secs!r} s"
                secs = min(float(secs), self.cfg.max_pause_s)
                sys.stderr.write(f"zmpgait: robot asks for a pause of {secs:g} s: "
                                 f"{msg.get('reason', '')}\n")
                time.sleep(secs)
                continue
            if kind != "result" or msg.get("id") not in by_id:
                return f"an unexpected message {json.dumps(msg)[:80]}"
            i, tid, gait, _ = by_id.pop(msg["id"])
            results[i] = self._evaluation(msg, gait)
            if self._tmp is not None:  # a temporary motion is done with (about 230 kB)
                (self.motion_dir / f"{tid}.csv").unlink(missing_ok=True)
        return ""

    def _evaluation(self, msg: dict[str, Any], gait: GaitParams) -> Evaluation:
        if msg.get("status") == "failed":
            return Evaluation(-math.inf, False, f"robot: {msg.get('reason', 'failed')}")
        terms = msg.get("terms")
        if msg.get("status") == "ok" and terms is None and "logs" in msg:
            from zmpgait.measure.logs import logs_from_dict, terms_of_logs

            try:
                logs = logs_from_dict(msg["logs"])
            except ParameterError as exc:
                return Evaluation(-math.inf, False, f"robot: {exc}")
            terms = {**terms_of_logs(logs, gait.timing.period, self.metrics),
                     "fell_at_s": msg["logs"].get("fell_at_s")}
        if msg.get("status") != "ok" or not isinstance(terms, dict):
            return Evaluation(-math.inf, False, f"robot: a result without terms or logs "
                                                f"({msg.get('id')})")
        vals = []
        for k in TERMS:
            v = terms.get(k)
            vals.append(float(v) if isinstance(v, int | float) and not isinstance(v, bool)
                        else math.nan)
        fell = terms.get("fell_at_s")
        fell = float(fell) if isinstance(fell, int | float) and not isinstance(fell, bool) else None
        fit = fitness_of(*vals, self.metrics, fell_at=fell)

        def finite(v: float) -> float | None:
            return v if math.isfinite(v) else None

        measured = dict(zip(TERMS, (finite(v) for v in vals), strict=True))
        return Evaluation(fit.total, fit.valid, fit.reason,
                          terms={k: {"value": finite(t.value), "unit": t.unit,
                                     "weight": t.weight,
                                     "contribution": finite(t.contribution)}
                                 for k, t in fit.terms.items()},
                          speed_mm_s=vals[0],
                          metrics={**measured, "fell": fell is not None, "valid": fit.valid,
                                   "reason": fit.reason,
                                   "fitness": fit.total if fit.valid else None,
                                   "source": "robot"})

    def close(self) -> None:
        if self._program is not None:
            self._program.stop()
            self._program = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
