"""The registry of gait planners: name -> class, and the one way to make one."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zmpgait.gait.kinematic import KinematicTrot
from zmpgait.gait.params import GaitParams, ParameterError
from zmpgait.gait.zmp import ZmpTrot
from zmpgait.robot.ers7 import RobotDescription
from zmpgait.robot.kinematics import BodyPose

PLANNERS: dict[str, type[KinematicTrot]] = {"kinematic": KinematicTrot, "zmp": ZmpTrot}
"""Gait planners by name."""


def make_planner(gait: GaitParams, robot: RobotDescription,
                 planner: str | None = None) -> KinematicTrot:
    """The planner named ``planner`` (default: the gait's own) for ``gait``.

    Raises:
        ParameterError: unknown planner.
        InfeasibleGait: the plan cannot be made (unreachable paw targets).
    """
    planner = planner or gait.planner
    if planner not in PLANNERS:
        raise ParameterError(f"unknown planner {planner!r}; known: {', '.join(PLANNERS)}")
    return PLANNERS[planner](gait, robot)


@dataclass(frozen=True, eq=False)
class PlannedTrial:
    """A gait's joint targets for one trial, planned once and replayed.

    The GA's feasibility screen plans every candidate for the trial it will
    run; the trial then takes these targets instead of planning again
    (:func:`zmpgait.evolution.evaluate.evaluate_gaits`). It is a planner for
    that trial only: asked for other instants, it refuses.

    Attributes:
        pose: the planner's body pose (the trial's start).
        targets: joint targets per motion frame, ``(n_frames, 12)`` [rad].
        trial: the trial configuration they were planned for.
    """

    pose: BodyPose
    targets: NDArray[np.float64]
    trial: Any

    def joint_targets(self, t: NDArray, amplitude: NDArray) -> NDArray:
        if t.shape[0] != self.targets.shape[0]:
            raise RuntimeError(f"targets planned for {self.targets.shape[0]} frames were "
                               f"asked for {t.shape[0]}")
        return self.targets
