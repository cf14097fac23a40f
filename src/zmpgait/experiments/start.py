"""The start transient: heading error picked up while the gait ramps in.

A trial starts standing, then stride, lift and (for the ZMP planner) the
planned sway grow from 0 to full over the ramp (``TrialConfig.ramp``). A
sway that starts with a jump in lateral velocity kicks the body's heading;
the ZMP planner's sway therefore ramps in with a smoothstep
(:func:`zmpgait.gait.zmp.sway_envelope`). This experiment measures the body's
true heading change (from the trunk's orientation, not the noisy camera)
from the start to the end of the ramp, and one second later, each heading the
mean over one gait cycle (the body yaws back and forth with every step; the
cycle's mean is its heading), for:

- ``zmp``: the ZMP genome's best gait, ZMP planner, smooth sway ramp (the
  default);
- ``zmp-linear-ramp``: the same, the sway weighted by the amplitude itself
  (the ramp of zmpgait 0.2, a jump in lateral velocity at the start);
- ``zmp-genes-kinematic``: the same genes walked by the kinematic planner
  (no sway);
- ``kinematic``: the kinematic genome's best gait.

Each variant walks ``trials`` seeded trials with a small start perturbation
(the same seeds for every variant). Data: ``start.json`` (per variant the
per-trial heading changes and the median and quartiles of the heading change
over time), ``start.md``, ``start.png``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from zmpgait.errors import ParameterError
from zmpgait.gait.params import GaitParams
from zmpgait.gait.planners import make_planner
from zmpgait.io.jsonio import write_json
from zmpgait.io.safefs import write_text
from zmpgait.sim.trace import Trace
from zmpgait.sim.trial import Simulator, TrialConfig, TrialFailure

VARIANTS = ("zmp", "zmp-linear-ramp", "zmp-genes-kinematic", "kinematic")


@dataclasses.dataclass(frozen=True)
class StartConfig:
    """Scale of the start-transient experiment.

    Attributes:
        trials: seeded trials per variant.
        ramp: the ramp's length [s] (the evolutions' own).
        after: walking time after the ramp [s] (at least 1 s and a gait cycle).
        start_yaw_deg, start_joint_deg: start perturbation (std) [deg].
    """

    trials: int = 20
    ramp: float = 1.0
    after: float = 2.0
    start_yaw_deg: float = 1.0
    start_joint_deg: float = 0.5

    def __post_init__(self) -> None:
        if isinstance(self.trials, bool) or not isinstance(self.trials, int) or not (
                1 <= self.trials <= 10_000):
            raise ParameterError(f"start.trials = {self.trials!r} must be an integer in "
                             "[1, 10000]")
        if not 2.0 <= self.after <= 60.0:
            raise ParameterError(f"start.after = {self.after} s is outside [2, 60]")


def heading_deg(trace: Trace) -> np.ndarray:
    """The trunk's yaw per motion frame, unwrapped [deg]."""
    w, x, y, z = trace.trunk_quat.T
    return np.degrees(np.unwrap(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))))


def _planners(gaits: dict[str, GaitParams], sim: Simulator) -> dict[str, Any]:
    zmp, kin = gaits["zmp"], gaits["kinematic"]

    def linear() -> Any:
        p = make_planner(zmp, sim.robot)
        p.sway_ramp = "linear"
        return p

    return {"zmp": lambda: make_planner(zmp, sim.robot), "zmp-linear-ramp": linear,
            "zmp-genes-kinematic": lambda: make_planner(zmp, sim.robot, "kinematic"),
            "kinematic": lambda: make_planner(kin, sim.robot)}


def run_start(gaits: dict[str, GaitParams], cfg: StartConfig, out: str | Path
              ) -> dict[str, Any]:
    """Every variant's trials; writes start.json, start.md and start.png."""
    from zmpgait.experiments.figures import plot_start

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    trial = TrialConfig(duration=cfg.after, ramp=cfg.ramp, start_yaw_deg=cfg.start_yaw_deg,
                        start_joint_deg=cfg.start_joint_deg)
    seeds = list(range(1, cfg.trials + 1))
    data: dict[str, Any] = {"config": dataclasses.asdict(cfg), "variants": {}}
    with Simulator() as sim:
        makers = _planners(gaits, sim)
        for name in VARIANTS:
            traces = sim.run([makers[name]] * cfg.trials, trial, seeds)
            fails = [t.reason for t in traces if isinstance(t, TrialFailure)]
            if fails:
                data["variants"][name] = {"failed": fails[0]}
                continue
            t = traces[0].t
            ramp0, ramp1 = traces[0].ramp_start, traces[0].walk_start
            psi = np.stack([heading_deg(tr) - heading_deg(tr)[0] for tr in traces])
            period = (gaits["kinematic"] if name == "kinematic" else gaits["zmp"]).timing.period

            def cycle_mean(t0: float, psi: np.ndarray = psi, t: np.ndarray = t,
                           period: float = period) -> np.ndarray:
                """Mean heading change over the gait cycle from ``t0`` [deg]."""
                sel = (t >= t0) & (t < t0 + period)
                return psi[:, sel].mean(axis=1)

            end_ramp, one_after = cycle_mean(ramp1), cycle_mean(ramp1 + 1.0)
            keep = slice(None, None, 4)
            q = np.percentile(psi, [25, 50, 75], axis=0)
            data["variants"][name] = {
                "gait": (gaits["kinematic"] if name == "kinematic" else gaits["zmp"]).name,
                "heading_at_ramp_end_deg": end_ramp.tolist(),
                "heading_1s_after_deg": one_after.tolist(),
                "abs_at_ramp_end_median_deg": float(np.median(np.abs(end_ramp))),
                "abs_1s_after_median_deg": float(np.median(np.abs(one_after))),
                "t": t[keep].tolist(), "q25": q[0, keep].tolist(), "median": q[1, keep].tolist(),
                "q75": q[2, keep].tolist(), "ramp": [ramp0, ramp1]}
    write_json(out / "start.json", data)
    write_text(out / "start.md", format_start(data))
    plot_start(data, out / "start.png")
    return data


def format_start(data: dict[str, Any]) -> str:
    """Markdown table: |heading change| at the ramp's end and 1 s later."""
    n = data["config"]["trials"]
    lines = ["## Start transient", "",
             f"Heading change of the body from the start, {n} seeded trials per variant, "
             "each the mean over the gait cycle that starts at the ramp's end (and 1 s "
             "later): the median of |change| and the 25-75 % range of the change.", "",
             "| variant | \\|Δψ\\| at the ramp's end | Δψ 25-75 % | \\|Δψ\\| 1 s later | "
             "Δψ 25-75 % |", "|---|---|---|---|---|"]
    for name, v in data["variants"].items():
        if "failed" in v:
            lines.append(f"| {name} | cannot walk: {v['failed']} | | | |")
            continue
        e, a = np.array(v["heading_at_ramp_end_deg"]), np.array(v["heading_1s_after_deg"])
        lines.append(f"| {name} | {v['abs_at_ramp_end_median_deg']:.2f}° | "
                     f"{np.percentile(e, 25):+.2f} … {np.percentile(e, 75):+.2f}° | "
                     f"{v['abs_1s_after_median_deg']:.2f}° | {np.percentile(a, 25):+.2f} … "
                     f"{np.percentile(a, 75):+.2f}° |")
    return "\n".join(lines) + "\n"
