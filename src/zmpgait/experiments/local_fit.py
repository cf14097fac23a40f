"""The constants identified around one walked point, with no emulator between.

The coarse-to-fine design (:mod:`zmpgait.experiments.table_fit`) interpolates
the walked figures between 40 scattered points in four dimensions; its error
there (a few per cent) is as large as the likelihood's differences, and its
posterior can land away from the best point walked. Near one point the rows
are nearly linear in the constants, so a small design around it is identified
directly (the Gauss-Newton step and the Laplace approximation of nonlinear
least squares):

1. each row's log figure is fitted linear in the unit cube of the constants'
   scales over the points walked around the centre (least squares: its value
   ``a`` and its local Jacobian ``J``);
2. under an error model of tables
   (:class:`~zmpgait.experiments.identification.TableErrors`, estimated at the
   optimum, to a fixed point) the optimum is ``du = -(J' C^-1 J)^-1 J' C^-1
   (a - log published)`` and the posterior covariance ``(J' C^-1 J)^-1``
   (a flat prior: the box is far inside it);
3. each constant's 90 % interval is ``u +- 1.645 sd`` mapped back to its
   unit; the fit says whether its optimum lies inside the walked box (outside:
   an extrapolation; walk a box around it) and how linear the rows were.

:class:`LinearEmulator` is step 1 as an emulator: ``zmpgait calibrate``'s last
stage walks such a box around the best point of its earlier stages and takes
its posterior on the refined grid of a box around it
(:func:`zmpgait.experiments.table_fit.identify_tables`), which is the same
likelihood as :func:`local_fit` without its Gaussian approximation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from zmpgait.experiments.identification import (
    Axis,
    TableErrors,
    fit_table_errors,
    from_unit_cube,
    unit_cube,
    walked_log_figures,
)


class Rows(Protocol):
    """The fitted rows (:class:`zmpgait.experiments.table_fit.Rows`): their
    published figures and one index array per table."""

    published: NDArray

    def groups(self) -> list[NDArray]: ...

Z90 = 1.6448536269514722
"""The standard normal's 95 % quantile: a central 90 % interval is +- Z90 sd."""


@dataclass(frozen=True)
class LocalFit:
    """The local identification.

    Attributes:
        axes: the constants' axes.
        value: ``(n_axes,)`` the optimum, in the constants' units.
        low, high: ``(n_axes,)`` the 90 % interval's ends.
        width: ``(n_axes,)`` each interval's width as a share of its prior range
            (in the constant's scale: under 0.5 is identified).
        correlation: ``(n_axes, n_axes)`` of the posterior.
        errors: the error model at the optimum.
        nll: the negative log-likelihood there (up to a constant).
        inside: the optimum lies inside the walked box.
        linear_rms: RMS of the rows' log figures about their linear fit.
    """

    axes: tuple[Axis, ...]
    value: NDArray
    low: NDArray
    high: NDArray
    width: NDArray
    correlation: NDArray
    errors: TableErrors
    nll: float
    inside: bool
    linear_rms: float

    def as_dict(self) -> dict[str, object]:
        """Plain dict, one entry per constant."""
        return {"constants": {a.name: {"value": float(v), "low": float(lo), "high": float(hi),
                                       "width_of_prior": float(w)}
                              for a, v, lo, hi, w in zip(self.axes, self.value, self.low,
                                                         self.high, self.width, strict=True)},
                "correlation": self.correlation.tolist(),
                "errors": {"sigma": self.errors.sigma, "rho": self.errors.rho,
                           "tau": self.errors.tau},
                "nll": self.nll, "inside_box": self.inside, "linear_rms": self.linear_rms}


class LinearEmulator:
    """Each row's log figure linear in the unit cube of the constants' scales,
    fitted by least squares to the points walked in a small box (a fall counts
    as :data:`~zmpgait.experiments.identification.FLOOR_MM_S`).

    Args:
        axes: the axes (their ``values`` give each prior's range).
        points: ``(n_points, n_axes)`` the walked constants.
        figures: ``(n_points, n_rows)`` their simulated figures.
        centre: the unit-cube point the fit is expanded about (default: the
            middle of the walked points' box).

    Raises:
        ValueError: fewer points than the fit's coefficients (``n_axes + 2``),
            or figures of another shape.
    """

    def __init__(self, axes: Sequence[Axis], points: NDArray, figures: NDArray,
                 centre: NDArray | None = None) -> None:
        self.axes = tuple(axes)
        self.points, self.log_walked = walked_log_figures(points, figures)
        if len(self.points) < len(self.axes) + 2:
            raise ValueError(f"{len(self.points)} points; a local fit of {len(self.axes)} "
                             f"constants needs at least {len(self.axes) + 2}")
        u = unit_cube(self.axes, self.points)
        self.low, self.high = u.min(axis=0), u.max(axis=0)
        self.centre = (0.5 * (self.low + self.high) if centre is None
                       else np.asarray(centre, float))
        x = np.column_stack([np.ones(len(u)), u - self.centre])
        coef, *_ = np.linalg.lstsq(x, self.log_walked, rcond=None)
        self.value, self.jacobian = coef[0], coef[1:].T
        self.rms = float(np.sqrt(np.mean((x @ coef - self.log_walked) ** 2)))

    def log_figures(self, points: NDArray) -> NDArray:
        """``(N, n_rows)`` log figures at ``(N, n_axes)`` constant values."""
        u = unit_cube(self.axes, np.atleast_2d(np.asarray(points, float)))
        return self.value + (u - self.centre) @ self.jacobian.T

    def cross_validation(self) -> NDArray:
        """``(n_points, n_rows)`` each walked point's log figures predicted by the
        fit to the other points, minus the walked ones."""
        u = unit_cube(self.axes, self.points)
        x = np.column_stack([np.ones(len(u)), u - self.centre])
        out = np.empty_like(self.log_walked)
        for i in range(len(u)):
            keep = np.arange(len(u)) != i
            coef, *_ = np.linalg.lstsq(x[keep], self.log_walked[keep], rcond=None)
            out[i] = x[i] @ coef - self.log_walked[i]
        return out

    def box(self, widen: float = 1.0) -> tuple[NDArray, NDArray]:
        """The walked box widened by ``widen`` times its own half-width on each
        side, clipped to the prior: where the posterior is evaluated."""
        half = 0.5 * (self.high - self.low)
        return (np.clip(self.low - widen * half, 0.0, 1.0),
                np.clip(self.high + widen * half, 0.0, 1.0))


def _covariance(groups: Sequence[NDArray], n: int, errors: TableErrors) -> NDArray:
    c = np.zeros((n, n))
    for ix in groups:
        c[np.ix_(ix, ix)] = errors.covariance(len(ix))
    return c


def local_fit(axes: Sequence[Axis], rows: Rows, points: NDArray, figures: NDArray,
              ar: bool = True, iterations: int = 50) -> LocalFit:
    """The local identification (module doc) from the points walked around
    ``points[0]`` (the centre) and their figures ``(n_points, n_rows)`` (NaN or
    <= 0: fell); ``ar`` False: independent rows beside their table's offset.

    Raises:
        ValueError: fewer points than the linear fit's coefficients.
    """
    axes = tuple(axes)
    p = np.atleast_2d(np.asarray(points, float))
    emu = LinearEmulator(axes, p, figures, centre=unit_cube(axes, p[:1])[0])
    centre, a, jac, rms = emu.centre, emu.value, emu.jacobian, emu.rms
    y = np.log(rows.published)
    groups = rows.groups()
    du = np.zeros(len(axes))
    errors = TableErrors(0.1, 0.5 if ar else 0.0, 0.1)
    for _ in range(iterations):
        errors = fit_table_errors(a + jac @ du - y, groups, errors, ar=ar)
        ci = np.linalg.inv(_covariance(groups, len(y), errors))
        h = jac.T @ ci @ jac
        new = -np.linalg.solve(h, jac.T @ ci @ (a - y))
        done = np.allclose(new, du, atol=1e-7)
        du = new
        if done:
            break
    cov = np.linalg.inv(h)
    sd = np.sqrt(np.diag(cov))
    opt = centre + du
    r = a + jac @ du - y
    c = _covariance(groups, len(y), errors)
    nll = 0.5 * float(r @ np.linalg.solve(c, r) + np.linalg.slogdet(c)[1])
    lo_box, hi_box = emu.low, emu.high
    return LocalFit(axes, from_unit_cube(axes, opt[None])[0],
                    from_unit_cube(axes, (opt - Z90 * sd)[None])[0],
                    from_unit_cube(axes, (opt + Z90 * sd)[None])[0], 2 * Z90 * sd,
                    cov / np.outer(sd, sd), errors, nll,
                    bool(np.all((opt >= lo_box) & (opt <= hi_box))), rms)
