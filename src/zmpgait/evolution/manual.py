"""A person with a stopwatch as the evaluator (``run.evaluator = "manual"``).

The paper's runs and Kohl and Stone's were timed by hand: the robot walked a
measured distance, someone timed it. :class:`ManualEvaluator` asks for that:
for each gait it writes the motion file to play (a Tekkotsu MotionSequence,
:mod:`zmpgait.gait.motion_file`), shows its path on the terminal, and asks for
the time over the distance (``robot.distance_mm``), the lateral offset at the
end, or a fall. The speed is the distance over the time, the direction
deviation the angle of the offset over the distance; the accelerometer change
and the frame loss are not measured by a stopwatch and count as 0, so the
fitness is speed and direction only (the weights of the others do not apply).
Answers are checked (a number in range, or ``f`` for a fall, ``x`` for a trial
that could not be walked) and asked again until they are; each is kept in the
trial's metrics (``individuals.jsonl``).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO

from zmpgait.evolution.evaluate import Evaluation
from zmpgait.evolution.robot_loop import RobotLoopConfig, plannable_gaits, trial_motion
from zmpgait.gait.params import GaitParams
from zmpgait.measure.metrics import MetricsConfig, fitness_of
from zmpgait.sim.trial import TrialConfig


class ManualEvaluator:
    """Ask a person for each trial's stopwatch figures (module doc)."""

    def __init__(self, trial: TrialConfig, metrics: MetricsConfig, cfg: RobotLoopConfig,
                 ask: Callable[[str], str] | None = None, out: IO[str] | None = None) -> None:
        import tempfile

        self.trial, self.metrics, self.cfg = trial, metrics, cfg
        self._tmp = None if cfg.motion_dir else tempfile.TemporaryDirectory(prefix="zmpgait-")
        self.motion_dir = Path(cfg.motion_dir or self._tmp.name)
        self.motion_dir.mkdir(parents=True, exist_ok=True)
        self._out = out or sys.stderr
        self._ask = ask or self._input
        self._count = 0

    def _input(self, prompt: str) -> str:
        self._out.write(prompt)
        self._out.flush()
        line = sys.stdin.readline()
        if not line:
            raise EOFError("no answer: the input ended")
        return line

    def plannable(self, gaits: Sequence[GaitParams]) -> list[str]:
        return plannable_gaits(gaits, self.trial)

    def _number(self, prompt: str, lo: float, hi: float, words: dict[str, str]) -> float | str:
        while True:
            text = self._ask(prompt).strip().lower()
            if text in words:
                return text
            try:
                v = float(text)
            except ValueError:
                v = math.nan
            if math.isfinite(v) and lo <= v <= hi:
                return v
            allowed = " or ".join([f"a number from {lo:g} to {hi:g}",
                                   *(f"{k} ({w})" for k, w in words.items())])
            self._out.write(f"  {text!r}: allowed: {allowed}\n")

    def evaluate(self, gaits: Sequence[GaitParams], seeds: Sequence[int]) -> list[Evaluation]:
        out = []
        d = self.cfg.distance_mm
        for g in gaits:
            self._count += 1
            tid = f"t{self._count}"
            path = trial_motion(g, self.trial, self.motion_dir / f"{tid}.mot")
            self._out.write(f"\ntrial {tid}: play {path} and time it over {d / 1000:g} m\n")
            t = self._number(f"  time over {d / 1000:g} m [s] (f: it fell, x: not walked): ",
                             0.1, 3600.0, {"f": "it fell", "x": "not walked"})
            if t == "x":
                out.append(Evaluation(-math.inf, False, "manual: not walked",
                                      metrics={"source": "manual", "answer": "x"}))
                continue
            if t == "f":
                out.append(Evaluation(-math.inf, False, "manual: fell",
                                      metrics={"source": "manual", "answer": "f",
                                               "fell": True}))
                continue
            off = self._number("  lateral offset at the end [mm] (left +): ", -d, d, {})
            v, dev = d / float(t), math.degrees(math.atan2(abs(float(off)), d))
            fit = fitness_of(v, dev, 0.0, 0.0, self.metrics)
            out.append(Evaluation(fit.total, fit.valid, fit.reason,
                                  terms={k: {"value": x.value, "unit": x.unit,
                                             "weight": x.weight,
                                             "contribution": x.contribution}
                                         for k, x in fit.terms.items()},
                                  speed_mm_s=v,
                                  metrics={"source": "manual", "time_s": float(t),
                                           "offset_mm": float(off), "distance_mm": d,
                                           "speed_mm_s": v, "direction_deviation_deg": dev,
                                           "accel_change": None, "frame_loss": None,
                                           "fell": False, "valid": fit.valid,
                                           "reason": fit.reason}))
            self._out.write(f"  {v:.1f} mm/s, δ {dev:.1f}°: fitness "
                            + (f"{fit.total:.1f}\n" if fit.valid else f"invalid ({fit.reason})\n"))
        return out

    def close(self) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
