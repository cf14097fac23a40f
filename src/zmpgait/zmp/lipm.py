"""Linear inverted pendulum CoG planning (docs/method.md section 2.3, eqs 12-19).

All mass at the CoG at constant height z; for a ZMP held constant over an
interval, the exact solution is ``D(t) = Q(t) D(0) + (I - Q(t)) Z`` (eq 19)
with ``D = [[x, y], [x', y']]`` and ``Z = [[x_zmp, y_zmp], [0, 0]]``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

GRAVITY = 9.81  # [m/s²]


def lipm_transition(t: ArrayLike, z: float, g: float = GRAVITY) -> NDArray[np.float64]:
    """Q(t) of eq 16, ``(..., 2, 2)``, q = sqrt(g / z).

    Args:
        t: time since the start of the constant-ZMP interval [s].
        z: CoG height [m].
    """
    q = np.sqrt(g / z)
    qt = q * np.asarray(t, float)
    c, s = np.cosh(qt), np.sinh(qt)
    return np.stack([np.stack([c, s / q], -1), np.stack([q * s, c], -1)], -2)


def zmp_matrix(zmp: ArrayLike) -> NDArray[np.float64]:
    """Z of eq 18 for ZMP points ``(..., 2)``: ``(..., 2, 2)``."""
    zmp = np.asarray(zmp, float)
    return np.stack([zmp, np.zeros_like(zmp)], axis=-2)


def propagate(d0: ArrayLike, zmp: ArrayLike, dt: float, z: float) -> NDArray[np.float64]:
    """States at the interval ends for a piecewise-constant ZMP (eq 19).

    Args:
        d0: start state D(0), ``(2, 2)`` = [[x, y], [x', y']].
        zmp: ``(N, 2)`` ZMP of each interval.
        dt: interval length [s].
        z: CoG height [m].

    Returns:
        ``(N + 1, 2, 2)``: D(0), D(dt), ..., D(N dt).
    """
    q = lipm_transition(dt, z)
    rest = np.eye(2) - q  # I - Q(dt), the same every interval
    zs = zmp_matrix(zmp)
    out = np.empty((len(zs) + 1, 2, 2))
    out[0] = d0
    for k, zk in enumerate(zs):
        out[k + 1] = q @ out[k] + rest @ zk
    return out


def affine_map(zmp: ArrayLike, dt: float, z: float) -> tuple[NDArray, NDArray]:
    """(A, B) with D(N dt) = A D(0) + B for the given ZMP sequence.

    A = Q(dt)^N and B = sum_k Q(dt)^(N-1-k) (I - Q(dt)) Z_k.
    """
    zeros = np.zeros((2, 2))
    end = propagate(zeros, zmp, dt, z)[-1]
    return np.linalg.matrix_power(lipm_transition(dt, z), len(np.asarray(zmp))), end


def periodic_start(a: NDArray, b: NDArray, step: float) -> NDArray[np.float64]:
    """D(0) of the gait that repeats every cycle, advanced by ``step`` in x.

    Solves ``A D0 + B = D0 + [[step, 0], [0, 0]]`` exactly: (A - I) D0 = S - B.
    """
    shift = np.array([[step, 0.0], [0.0, 0.0]])
    return np.linalg.solve(a - np.eye(2), shift - b)


def periodic_half_cycle_start(a: NDArray, b: NDArray, step: float) -> NDArray[np.float64]:
    """D(0) whose state after a half-cycle is D(0) advanced by ``step`` in x and
    mirrored in y (docs/method.md section 5 item 3): x from (A - I) s = [step, 0] - B_x,
    y from (A + I) s = -B_y.
    """
    eye = np.eye(2)
    sx = np.linalg.solve(a - eye, np.array([step, 0.0]) - b[:, 0])
    sy = np.linalg.solve(a + eye, -b[:, 1])
    return np.column_stack([sx, sy])
