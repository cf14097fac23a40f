"""Joint identification of constants from a grid of simulated figures: a posterior, not lines.

Given the simulated figure of every fitted walk at every point of a full grid
of the constants (``zmpgait calibrate`` runs it), this module computes the
joint posterior of the constants under a measurement-error model of the
published figures:

- **emulator**: the log of each walk's figure, interpolated multilinearly
  between grid points in the constants' own scale (logarithmic for the servo
  constants, linear for a friction); a walk that fell counts as 1 mm/s;
- **error model**: ``log(published) = log(simulated(theta)) + e``, ``e``
  normal with variance ``error_k**2 + model_error**2``: the published
  figure's own error (the spread between robots) and one model error common to
  all walks, estimated from the data (the residual variance at the best fit in
  excess of the measurement variance, so that the best fit's reduced chi-square
  is 1);
- **prior**: uniform over each constant's grid range in its scale;
- **posterior**: evaluated on a refined grid (``refine`` points per axis),
  from which each constant's marginal median and 5-95 % interval, the
  correlation matrix of the constants (in their scales) and deterministic
  joint draws (systematic resampling) follow.

A constant whose 90 % interval covers more than half of its prior range is
*not identified* by the data.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import RegularGridInterpolator

FLOOR_MM_S = 1.0
"""A walk that fell (or moved backwards) counts as this figure."""
IDENTIFIED_WIDTH = 0.5
"""A constant is identified when its 90 % interval covers less than this share
of its prior range (in its scale)."""


@dataclass(frozen=True)
class Axis:
    """One constant's grid axis.

    Attributes:
        name: the constant.
        values: its grid values, increasing.
        log: whether it is gridded, interpolated and given its prior in log scale.
    """

    name: str
    values: tuple[float, ...]
    log: bool = True

    def scale(self, x: NDArray | float) -> NDArray:
        x = np.asarray(x, float)
        return np.log(x) if self.log else x

    def unscale(self, u: NDArray | float) -> NDArray:
        u = np.asarray(u, float)
        return np.exp(u) if self.log else u

    def refined(self, n: int) -> NDArray:
        """``n`` points evenly spaced in the axis's scale over its range."""
        lo, hi = self.scale(self.values[0]), self.scale(self.values[-1])
        return self.unscale(np.linspace(lo, hi, n))


class Emulator:
    """Log figures of the walks between grid points (multilinear in the axes' scales).

    Args:
        axes: the grid axes.
        figures: ``(*grid shape, n_walks)`` simulated figures (NaN or <= 0: fell).
    """

    def __init__(self, axes: Sequence[Axis], figures: NDArray) -> None:
        self.axes = tuple(axes)
        f = np.asarray(figures, float)
        shape = tuple(len(a.values) for a in self.axes)
        if f.shape[:-1] != shape:
            raise ValueError(f"figures have shape {f.shape}; the grid is {shape} x walks")
        logf = np.log(np.where(np.isfinite(f) & (f > 0), f, FLOOR_MM_S))
        self._interp = RegularGridInterpolator(
            tuple(a.scale(np.array(a.values)) for a in self.axes), logf, method="linear")

    def log_figures(self, points: NDArray) -> NDArray:
        """``(N, n_walks)`` log figures at ``(N, n_axes)`` constant values."""
        p = np.atleast_2d(np.asarray(points, float))
        u = np.column_stack([a.scale(p[:, j]) for j, a in enumerate(self.axes)])
        return self._interp(u)


@dataclass
class Posterior:
    """The joint posterior on a refined grid.

    Attributes:
        axes: the axes.
        points: ``(N, n_axes)`` refined grid points.
        weights: ``(N,)`` normalised posterior weights.
        log_figures: ``(N, n_walks)`` emulated log figures there.
        model_error: the model error used (relative, as a log standard deviation).
        refine: points per axis of the refined grid.
    """

    axes: tuple[Axis, ...]
    points: NDArray
    weights: NDArray
    log_figures: NDArray
    model_error: float
    refine: int

    @property
    def map_index(self) -> int:
        return int(np.argmax(self.weights))

    @property
    def map(self) -> NDArray:
        """The constants at the posterior's maximum."""
        return self.points[self.map_index]

    def scaled(self) -> NDArray:
        """Points in the axes' scales."""
        return np.column_stack([a.scale(self.points[:, j]) for j, a in enumerate(self.axes)])

    def quantiles(self, q: Sequence[float]) -> NDArray:
        """``(n_axes, len(q))`` marginal quantiles (weighted, on the refined grid)."""
        out = np.empty((len(self.axes), len(q)))
        for j in range(len(self.axes)):
            out[j] = weighted_quantile(self.points[:, j], self.weights, q)
        return out

    def correlation(self) -> NDArray:
        """Weighted correlation matrix of the constants, in their scales."""
        u = self.scaled()
        mean = self.weights @ u
        d = u - mean
        cov = (d * self.weights[:, None]).T @ d
        sd = np.sqrt(np.diag(cov))
        with np.errstate(invalid="ignore", divide="ignore"):
            corr = cov / np.outer(sd, sd)
        return np.where(np.outer(sd, sd) > 0, corr, 0.0)

    def identified(self) -> NDArray[np.bool_]:
        """Whether each constant's 90 % interval covers less than
        :data:`IDENTIFIED_WIDTH` of its prior range."""
        q = self.quantiles((0.05, 0.95))
        out = []
        for j, a in enumerate(self.axes):
            lo, hi = a.scale(a.values[0]), a.scale(a.values[-1])
            width = float(a.scale(q[j, 1]) - a.scale(q[j, 0]))
            out.append(width < IDENTIFIED_WIDTH * float(hi - lo))
        return np.array(out)

    def predict(self) -> NDArray:
        """Each walk's posterior mean log figure, exponentiated (a geometric mean)."""
        return np.exp(self.weights @ self.log_figures)

    def draws(self, n: int) -> NDArray:
        """``(n, n_axes)`` deterministic joint draws: systematic resampling of the
        weights at the cumulative levels ``(i + 1/2) / n``."""
        cum = np.cumsum(self.weights)
        idx = np.searchsorted(cum, (np.arange(n) + 0.5) / n)
        return self.points[np.minimum(idx, len(cum) - 1)]


def weighted_quantile(x: NDArray, w: NDArray, q: Sequence[float]) -> NDArray:
    """Quantiles ``q`` of values ``x`` with weights ``w``: linear in the cumulative
    weight at each value's midpoint (equal weights give numpy's ``hazen``
    quantile)."""
    order = np.argsort(x, kind="stable")
    xs, ws = np.asarray(x, float)[order], np.asarray(w, float)[order]
    cum = np.cumsum(ws) - 0.5 * ws
    cum /= ws.sum()
    return np.interp(q, cum, xs)


def posterior(emulator: Emulator, published: NDArray, errors: NDArray,
              model_error: float | None = None, refine: int = 17,
              walks: NDArray | None = None,
              fixed: dict[int, float] | None = None) -> Posterior:
    """The joint posterior of the constants (see the module doc).

    Args:
        emulator: the emulated log figures of the walks.
        published: ``(n_walks,)`` published figures.
        errors: ``(n_walks,)`` their relative standard errors.
        model_error: the model error; None: estimated (see the module doc).
        refine: refined grid points per axis.
        walks: boolean mask of the walks the likelihood uses (default: all).
        fixed: axis index -> value: the conditional posterior with those
            constants held there (their columns constant).
    """
    axes = emulator.axes
    fixed = fixed or {}
    mesh = np.meshgrid(*(np.array([fixed[j]]) if j in fixed else a.refined(refine)
                         for j, a in enumerate(axes)), indexing="ij")
    points = np.column_stack([m.ravel() for m in mesh])
    logf = emulator.log_figures(points)
    y = np.log(np.asarray(published, float))
    e2 = np.asarray(errors, float) ** 2
    use = np.ones(len(y), bool) if walks is None else np.asarray(walks, bool)
    r2 = (logf[:, use] - y[use]) ** 2
    if model_error is None:
        best = int(np.argmin(np.sum(r2 / e2[use], axis=1)))
        m2 = 0.0
        for _ in range(20):  # the best point and the model error, to a fixed point
            best = int(np.argmin(np.sum(r2 / (e2[use] + m2), axis=1)))
            new = max(0.0, float(np.mean(r2[best] - e2[use])))
            if abs(new - m2) < 1e-12:
                break
            m2 = new
        model_error = float(np.sqrt(m2))
    var = e2[use] + model_error ** 2
    logp = -0.5 * np.sum(r2 / var, axis=1)
    w = np.exp(logp - logp.max())
    return Posterior(axes, points, w / w.sum(), logf, model_error, refine)
