"""Swing clearance: how high a swinging leg's lowest parts pass over the carpet.

From a trace's measured joint angles and body pose (``qpos``) (:class:`~zmpgait.sim.trace.Trace`),
per 8 ms frame:

- ``forearm``: the height above the carpet (z = 0) of the fore legs' forearm
  casing's lowest point (:func:`~zmpgait.robot.kinematics.casing_bottom`, the
  ellipsoid that jams against a stick);
- ``paw``: the height of the paw ball's lowest point (ball centre less its
  radius), fore and hind legs; beside it, on the hind legs, the lower of the
  paw ball and the toes sphere (``foot_hind``: what a hind leg stands on).

A *swing frame* of a leg is one in which that leg has no ground contact
(:attr:`Trace.contact`, any part of the leg), in a run of at least
:data:`MIN_SWING_FRAMES` such frames (shorter runs are a stance leg's
bounce). :func:`swing_clearance` reports the minimum and the mean over the
swing frames of the steady part (from ``walk_start + skip``), with fore legs
(LF, RF) and hind legs (LH, RH) pooled, and the mean and the least of each
swing phase's highest point (how high a swing lifts), all in mm. The minimum
over frames is that of the frames next to lift-off and touch-down, near 0.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from zmpgait.robot.ers7 import LEGS, RobotDescription
from zmpgait.robot.kinematics import casing_bottom, shank_points
from zmpgait.sim.trace import Trace, quat_to_mat

FORE_LEGS = (LEGS.index("lf"), LEGS.index("rf"))
HIND_LEGS = (LEGS.index("lh"), LEGS.index("rh"))
MIN_SWING_FRAMES = 5
"""Shortest run of 8 ms frames without ground contact counted as a swing (40 ms):
shorter ones are a stance leg bouncing off the carpet for a frame or two (a
swing of the default trots lasts 22-27 frames)."""


def _paw_centres(robot: RobotDescription) -> NDArray:
    """Paw-ball centres relative to the knee, LEGS order, ``(4, 3)``."""
    return np.array([np.subtract(robot.leg(leg).paw, robot.leg(leg).knee) for leg in LEGS])


def _toes(robot: RobotDescription, leg: str) -> tuple[NDArray, float] | None:
    """A hind leg's toes sphere (centre rel. the knee, radius), if it has one."""
    for shape in robot.leg(leg).casing:
        if shape.name == "toes" and shape.kind == "sphere":
            return np.asarray(shape.pos, float), float(shape.size[0])
    return None


def heights(trace: Trace, robot: RobotDescription) -> dict[str, NDArray[np.float64]]:
    """Per frame, heights above the carpet [m]: ``forearm`` ``(n, 2)`` (LF, RF:
    the forearm casing's lowest point), ``paw`` ``(n, 4)`` (LEGS order: the
    paw ball's lowest point) and ``foot`` ``(n, 4)`` (the paw's, on the hind
    legs the lower of the paw ball and the toes sphere, which they stand on)."""
    # The root's pose from qpos, the same instant as the joint angles (the
    # trunk_pos/trunk_quat sensors are read one physics step earlier).
    z0, rot = trace.qpos[:, 2:3], quat_to_mat(trace.qpos[:, 3:7])
    q = trace.qpos[:, 7:19]
    forearm = np.stack([casing_bottom(robot, LEGS[i], q[:, 3 * i:3 * i + 3], rot)[:, 2]
                        for i in FORE_LEGS], axis=1) + z0
    centres = np.einsum("nij,nlj->nli", rot, shank_points(robot, q, _paw_centres(robot)))
    paw = centres[..., 2] + z0 - robot.contact.paw_radius
    foot = paw.copy()
    for i in HIND_LEGS:
        toes = _toes(robot, LEGS[i])
        if toes is not None:
            pts = _paw_centres(robot)
            pts[i] = toes[0]
            c = np.einsum("nij,nj->ni", rot, shank_points(robot, q, pts)[:, i])
            foot[:, i] = np.minimum(foot[:, i], c[:, 2] + z0[:, 0] - toes[1])
    return {"forearm": forearm, "paw": paw, "foot": foot}


def swing_phases(swing: NDArray, min_frames: int = 1) -> NDArray[np.bool_]:
    """``swing`` ``(n, k)`` with the runs of swing frames shorter than
    ``min_frames`` taken out (a stance leg's brief bounce off the carpet)."""
    swing = np.asarray(swing, bool)
    n, k = swing.shape
    edges = np.diff(np.pad(swing.astype(np.int8), ((1, 1), (0, 0))), axis=0)
    col_s, row_s = np.nonzero(edges.T == 1)  # by column, then time: starts and
    _, row_e = np.nonzero(edges.T == -1)  # ends of the same phases pair up
    keep = row_e - row_s >= min_frames
    delta = np.zeros((n + 1, k), np.int32)
    np.add.at(delta, (row_s[keep], col_s[keep]), 1)
    np.add.at(delta, (row_e[keep], col_s[keep]), -1)
    return np.cumsum(delta, axis=0)[:n] > 0


def _stats(h: NDArray, swing: NDArray) -> dict[str, Any]:
    """Min and mean [mm] of ``h`` ``(n, k)`` over the ``swing`` frames ``(n, k)``,
    and the mean and least of each swing phase's highest point (phases: runs
    of swing frames per column; one cut by the steady part's ends counts too)."""
    frames = int(swing.sum())
    if frames == 0:
        nan = float("nan")
        return {"min_mm": nan, "mean_mm": nan, "peak_mean_mm": nan, "peak_min_mm": nan,
                "phases": 0, "frames": 0}
    vals = h[swing]
    # Phase starts, column by column (the columns laid end to end): between
    # one start and the next, the frames out of swing are -inf, so a
    # maximum.reduceat from each start is that phase's peak.
    starts = swing.T & ~np.pad(swing.T, ((0, 0), (1, 0)))[:, :-1]
    peaks = np.maximum.reduceat(np.where(swing, h, -np.inf).T.ravel(),
                                np.flatnonzero(starts.ravel()))
    return {"min_mm": 1e3 * float(vals.min()), "mean_mm": 1e3 * float(vals.mean()),
            "peak_mean_mm": 1e3 * float(peaks.mean()), "peak_min_mm": 1e3 * float(peaks.min()),
            "phases": int(peaks.size), "frames": frames}


def swing_clearance(trace: Trace, robot: RobotDescription, skip: float = 0.5,
                    end: float | None = None, min_frames: int = MIN_SWING_FRAMES
                    ) -> dict[str, Any]:
    """Swing clearance over the steady part of ``trace`` [mm] (module doc).

    Args:
        skip: time after ``walk_start`` left out [s] (the metrics' steady part).
        end: last time counted [s] (default: the trace's end; e.g. a fall).
        min_frames: shortest run of frames without contact that counts as a
            swing phase (:data:`MIN_SWING_FRAMES`).

    Returns:
        ``forearm`` (fore legs), ``paw_fore``, ``paw_hind``, ``foot_hind``
        (paw ball or toes, the lower; :func:`heights`): each ``min_mm``,
        ``mean_mm``, ``phase_min_mean_mm``, ``phases`` and ``frames``.
    """
    h = heights(trace, robot)
    steady = trace.t >= trace.walk_start + skip
    if end is not None:
        steady &= trace.t <= end
    swing = swing_phases(~trace.contact & steady[:, None], min_frames)
    fore, hind = list(FORE_LEGS), list(HIND_LEGS)
    return {"forearm": _stats(h["forearm"], swing[:, fore]),
            "paw_fore": _stats(h["paw"][:, fore], swing[:, fore]),
            "paw_hind": _stats(h["paw"][:, hind], swing[:, hind]),
            "foot_hind": _stats(h["foot"][:, hind], swing[:, hind])}
