"""Trot timing and swing locus: pure functions of time, vectorised.

Phase convention: each leg has a normalised phase ``s`` in [0, 1); stance is
``s < duty_factor`` and swing the rest. LF and RH share phase offset 0; RF and
LH are offset by ``diagonal_phase`` (0.5: a pure trot).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zmpgait.gait.params import Locus, Timing
from zmpgait.robot.ers7 import LEGS

DIAGONAL: dict[str, int] = {"lf": 0, "rh": 0, "rf": 1, "lh": 1}
"""Diagonal pair of each leg: 0 = LF+RH, 1 = RF+LH."""


def leg_phase(t: ArrayLike, timing: Timing) -> NDArray[np.float64]:
    """Normalised phase of each leg, shape ``(N, 4)``, legs in ``LEGS`` order."""
    t = np.asarray(t, float)[:, None]
    offset = np.array([DIAGONAL[leg] * timing.diagonal_phase for leg in LEGS])
    return np.mod(t / timing.period - offset, 1.0)


def swing_locus(tau: ArrayLike, stroke: ArrayLike, lift: ArrayLike,
                shape: float) -> tuple[NDArray, NDArray]:
    """Swing-phase paw path relative to the neutral point.

    Fore-aft: a cycloid from ``-stroke/2`` to ``+stroke/2`` (zero velocity at
    lift-off and touch-down); height: ``lift * sin(pi tau)**shape``.

    Args:
        tau: swing progress in [0, 1].
        stroke: fore-aft stroke [m].
        lift: swing height [m].
        shape: lift profile exponent (> 0).

    Returns:
        (dx, dz) [m].
    """
    tau = np.asarray(tau, float)
    progress = tau - np.sin(2 * np.pi * tau) / (2 * np.pi)
    dx = np.asarray(stroke) * (progress - 0.5)
    dz = np.asarray(lift) * np.sin(np.pi * np.clip(tau, 0.0, 1.0)) ** shape
    return dx, dz


def stance_swing(phase: NDArray, timing: Timing, locus: Locus,
                 amplitude: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Kinematic paw offsets from the neutral point, all legs.

    Stance: straight back at constant speed relative to the body, over the
    stroke ``duty_factor * step_length``. Swing: :func:`swing_locus`.

    Args:
        phase: ``(N, 4)`` leg phases.
        amplitude: ``(N,)`` in [0, 1], scales stroke and lift (ramp-in).

    Returns:
        dx, dz [m] of shape ``(N, 4)``, and the stance mask ``(N, 4)``.
    """
    beta = timing.duty_factor
    stroke = (beta * locus.step_length * 1e-3) * amplitude[:, None]
    lift = np.array([locus.front_lift if leg[1] == "f" else locus.rear_lift for leg in LEGS])
    lift = lift[None, :] * 1e-3 * amplitude[:, None]
    stance = phase < beta
    stance_dx = stroke * (0.5 - phase / beta)
    tau = np.clip((phase - beta) / (1.0 - beta), 0.0, 1.0)
    swing_dx, swing_dz = swing_locus(tau, stroke, lift, locus.swing_shape)
    dx = np.where(stance, stance_dx, swing_dx)
    dz = np.where(stance, 0.0, swing_dz)
    return dx, dz, stance
