"""Calibration sweep of the unpublished servo and carpet parameters.

``python -m zmpgait.calibration`` walks the default trot and the default ZMP
trot for 10 s over a grid of servo gain, damping and carpet friction and
prints speed, direction deviation, accelerometer change, standing sag and
falls, so the chosen values
in :mod:`zmpgait.robot.ers7` can be checked and re-derived (docs/calibration.md).
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from zmpgait.gait.presets import trot, zmp_trot
from zmpgait.metrics import measure
from zmpgait.robot.ers7 import ers7
from zmpgait.sim.trial import Simulator, TrialConfig
from zmpgait.walk import make_planner
from zmpgait.world import World

KP = (4.0, 8.0, 12.0)  # [N·m/rad]
DAMPING = (0.075, 0.15, 0.3)  # [N·m·s/rad]: no-load speed 20, 10, 5 rad/s
FRICTION = (0.6, 0.8, 1.0)


def sweep() -> list[dict[str, float]]:
    """One row per (kp, damping, friction)."""
    rows = []
    cfg = TrialConfig(duration=10.0)
    for kp, damping, mu in itertools.product(KP, DAMPING, FRICTION):
        robot = ers7()
        robot = dataclasses.replace(
            robot, servo=dataclasses.replace(robot.servo, kp=kp, damping=damping))
        row = {"kp": kp, "damping": damping, "friction": mu}
        with Simulator(robot=robot, world=World(friction=mu), nthread=0) as sim:
            for gait in (trot(), zmp_trot()):
                planner = make_planner(gait, sim.robot)
                tr = sim.run_one(planner, cfg)
                m = measure(tr, gait.timing.period, robot=sim.robot)
                key = "kin" if gait.planner == "kinematic" else "zmp"
                row[f"{key}_v"] = m.speed_mm_s
                row[f"{key}_dev"] = m.direction_deviation_deg
                row[f"{key}_sigma"] = m.accel_change
                row[f"{key}_fell"] = float(m.fell)
                if key == "kin":
                    stand = tr.t < tr.ramp_start
                    row["sag_mm"] = 1e3 * (planner.pose.height
                                           - float(np.mean(tr.trunk_pos[stand, 2])))
        rows.append(row)
    return rows


def main() -> None:
    rows = sweep()
    cols = list(rows[0])
    print(" ".join(f"{c:>9s}" for c in cols))
    for r in rows:
        print(" ".join(f"{r[c]:9.3g}" for c in cols))


if __name__ == "__main__":
    main()
