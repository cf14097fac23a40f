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
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from zmpgait.experiments.identification import (
    FLOOR_MM_S,
    Axis,
    TableErrors,
    fit_table_errors,
    from_unit_cube,
    unit_cube,
)
from zmpgait.experiments.table_fit import Rows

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
    if len(p) < len(axes) + 2:
        raise ValueError(f"{len(p)} points; a local fit of {len(axes)} constants needs at "
                         f"least {len(axes) + 2}")
    f = np.asarray(figures, float)
    u = unit_cube(axes, p)
    centre = u[0]
    logf = np.log(np.where(np.isfinite(f) & (f > 0), f, FLOOR_MM_S))
    x = np.column_stack([np.ones(len(u)), u - centre])
    coef, *_ = np.linalg.lstsq(x, logf, rcond=None)
    rms = float(np.sqrt(np.mean((x @ coef - logf) ** 2)))
    a, jac = coef[0], coef[1:].T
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
    lo_box, hi_box = u.min(axis=0), u.max(axis=0)
    return LocalFit(axes, from_unit_cube(axes, opt[None])[0],
                    from_unit_cube(axes, (opt - Z90 * sd)[None])[0],
                    from_unit_cube(axes, (opt + Z90 * sd)[None])[0], 2 * Z90 * sd,
                    cov / np.outer(sd, sd), errors, nll,
                    bool(np.all((opt >= lo_box) & (opt <= hi_box))), rms)
