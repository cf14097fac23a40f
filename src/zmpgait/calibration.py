"""Calibration sweep of the unpublished servo and carpet parameters.

``python -m zmpgait.calibration`` walks the default trot for 10 s over a grid
of servo gain, damping and carpet friction and prints speed, direction
deviation, accelerometer change, standing sag and falls, so the chosen values
in :mod:`zmpgait.robot.ers7` can be checked and re-derived (docs/calibration.md).
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from zmpgait.gait.kinematic import KinematicTrot
from zmpgait.gait.presets import trot
from zmpgait.metrics import measure
from zmpgait.robot.ers7 import ers7
from zmpgait.sim.trial import Simulator, TrialConfig
from zmpgait.world import World

KP = (3.0, 6.0, 12.0)  # [N·m/rad]
DAMPING = (0.03, 0.06, 0.12)  # [N·m·s/rad]
FRICTION = (0.6, 0.8, 1.0)


def sweep() -> list[dict[str, float]]:
    """One row per (kp, damping, friction)."""
    rows = []
    gait = trot()
    cfg = TrialConfig(duration=10.0)
    for kp, damping, mu in itertools.product(KP, DAMPING, FRICTION):
        robot = ers7()
        robot = dataclasses.replace(
            robot, servo=dataclasses.replace(robot.servo, kp=kp, damping=damping))
        with Simulator(robot=robot, world=World(friction=mu), nthread=0) as sim:
            planner = KinematicTrot(gait, sim.robot)
            tr = sim.run_one(planner, cfg)
            m = measure(tr, gait.timing.period)
            sag = planner.pose.height - float(np.mean(tr.trunk_pos[tr.t < tr.ramp_start, 2]))
        rows.append({"kp": kp, "damping": damping, "friction": mu,
                     "speed_mm_s": m.speed_mm_s, "dev_deg": m.direction_deviation_deg,
                     "accel_change": m.accel_change, "sag_mm": 1e3 * sag,
                     "fell": float(m.fell)})
    return rows


def main() -> None:
    rows = sweep()
    cols = list(rows[0])
    print("  ".join(f"{c:>12s}" for c in cols))
    for r in rows:
        print("  ".join(f"{r[c]:12.3g}" for c in cols))


if __name__ == "__main__":
    main()
