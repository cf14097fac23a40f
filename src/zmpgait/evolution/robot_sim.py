"""``zmpgait robot-sim``: the simulator behind the robot protocol, answering as a robot would.

It reads ``zmpgait-robot/1`` messages on its standard input and answers on its
standard output (docs/robot-loop.md): each trial is walked in the simulator,
with the trial and metrics settings of the ``hello``, from the gait and seed
it was sent (so that, without noise, an evolution through
:class:`~zmpgait.evolution.robot_loop.CommandEvaluator` gives what the same
evolution gives in process), and answered with the four measured terms. On
request it behaves as a real set-up can: measurement noise, a delay before
each reply, a lost reply, a crash, a pause to change a battery. A fault
asked for once (``once_file``) happens once over the program's restarts.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

PROTOCOL = "zmpgait-robot/1"


@dataclass(frozen=True)
class Faults:
    """What the simulated robot does wrong (0 / None: nothing).

    Attributes:
        noise: relative standard deviation of the measurement noise on each term.
        delay_s: seconds before each reply.
        lose: the reply to this trial (1-based, counted over restarts with
            ``once_file``) is not sent.
        crash: the program exits instead of answering this trial.
        pause: (trial, seconds): a pause asked for before this trial's reply.
        once_file: a file recording the faults done, so that each happens once
            over restarts; None: each happens in every run of the program.
        logs: answer with the raw logs (:func:`zmpgait.measure.logs.logs_of_trace`)
            instead of the terms.
    """

    noise: float = 0.0
    delay_s: float = 0.0
    lose: int = 0
    crash: int = 0
    pause: tuple[int, float] | None = None
    once_file: str | None = None
    logs: bool = False


def _done(faults: Faults) -> dict[str, Any]:
    if faults.once_file is None:
        return {}
    try:
        return json.loads(Path(faults.once_file).read_text())
    except (OSError, json.JSONDecodeError):
        return {}


def _mark(faults: Faults, state: dict[str, Any]) -> None:
    if faults.once_file is not None:
        Path(faults.once_file).write_text(json.dumps(state))


def _send(out: IO[str], msg: dict[str, Any]) -> None:
    out.write(json.dumps(msg) + "\n")
    out.flush()


def serve(faults: Faults, inp: IO[str] = sys.stdin, out: IO[str] = sys.stdout) -> int:
    """Answer the protocol until ``bye`` or the end of the input; the exit status."""
    from zmpgait.gait.params import ParameterError, gait_from_dict
    from zmpgait.gait.planners import make_planner
    from zmpgait.measure.metrics import MetricsConfig, fall_time, measure
    from zmpgait.sim.trial import Simulator, TrialConfig, TrialFailure

    sim = trial = metrics = None
    state = _done(faults)
    count = int(state.get("count", 0))
    try:
        for line in inp:
            msg = json.loads(line)
            kind = msg.get("type")
            if kind == "bye":
                return 0
            if kind == "hello":
                trial = TrialConfig(**msg["trial"])
                metrics = MetricsConfig(**msg["metrics"])
                sim = Simulator(nthread=0)
                _send(out, {"type": "hello", "protocol": PROTOCOL, "robots": 1,
                            "robot": "zmpgait robot-sim"})
                continue
            if kind != "trial" or sim is None:
                _send(out, {"type": "result", "id": msg.get("id"), "status": "failed",
                            "reason": f"unexpected {kind!r} before hello"})
                continue
            count += 1
            state["count"] = count
            _mark(faults, state)
            tid = msg["id"]
            if faults.crash and count == faults.crash and not state.get("crashed"):
                state["crashed"] = True
                _mark(faults, state)
                return 3
            try:
                gait = gait_from_dict(msg["gait"])
                tr = sim.run_one(make_planner(gait, sim.robot),  # the trial's own seed
                                 dataclasses.replace(trial, seed=int(msg.get("seed", 0))))
            except ParameterError as exc:
                _send(out, {"type": "result", "id": tid, "status": "failed",
                            "reason": str(exc)})
                continue
            if isinstance(tr, TrialFailure):
                reply = {"type": "result", "id": tid, "status": "failed", "reason": tr.reason}
            elif tr.diverged_at is not None:
                reply = {"type": "result", "id": tid, "status": "failed",
                         "reason": f"simulation unstable at t = {tr.diverged_at:.3f} s"}
            else:
                m = measure(tr, gait.timing.period, metrics, sim.robot)
                terms = {"speed_mm_s": m.speed_mm_s,
                         "direction_deviation_deg": m.direction_deviation_deg,
                         "accel_change": m.accel_change, "frame_loss": m.frame_loss,
                         "fell_at_s": fall_time(tr, metrics)}
                if faults.noise > 0:
                    rng = np.random.default_rng([int(msg.get("seed", 0)), 7])
                    for k in ("speed_mm_s", "direction_deviation_deg", "accel_change",
                              "frame_loss"):
                        terms[k] = terms[k] * (1.0 + faults.noise * float(rng.normal()))
                terms = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                         for k, v in terms.items()}
                if faults.logs:
                    from zmpgait.measure.logs import logs_of_trace

                    reply = {"type": "result", "id": tid, "status": "ok",
                             "logs": {**logs_of_trace(tr), "fell_at_s": terms["fell_at_s"]}}
                else:
                    reply = {"type": "result", "id": tid, "status": "ok", "terms": terms}
            if faults.pause and count == faults.pause[0] and not state.get("paused"):
                state["paused"] = True
                _mark(faults, state)
                _send(out, {"type": "pause", "seconds": faults.pause[1],
                            "reason": "battery low: change it"})
            if faults.lose and count == faults.lose and not state.get("lost"):
                state["lost"] = True
                _mark(faults, state)
                continue
            if faults.delay_s:
                time.sleep(faults.delay_s)
            _send(out, reply)
    finally:
        if sim is not None:
            sim.close()
    return 0

