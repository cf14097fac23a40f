"""ZMP samples inside the support polygon and their polynomial fit (eqs 8-11).

Genes are normalised to [0, 1] so that every gene vector is a valid point set:
sample ``i`` of ``m + 1`` lies in the ``i``-th of ``m + 1`` equal slabs of the
x-range (so the samples are ordered rear to front whatever the genes), at a
fraction of the polygon's y-extent on that x (eq 7's bounds).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zmpgait.zmp.polygon import y_range


def zmp_samples(x_genes: ArrayLike, y_genes: ArrayLike, vertices: ArrayLike,
                x_lo: float, x_hi: float) -> NDArray[np.float64]:
    """The m+1 ZMP sample points of a gene vector, ``(m+1, 2)`` [m].

    Args:
        x_genes: ``(m+1,)`` in [0, 1]: position of each sample inside its slab.
        y_genes: ``(m+1,)`` in [0, 1]: 0 = lower edge of the polygon, 1 = upper.
        vertices: ``(V, 2)`` support polygon.
        x_lo, x_hi: the x-range the samples span (clipped to the polygon's).
    """
    gx = np.asarray(x_genes, float)
    gy = np.asarray(y_genes, float)
    if gx.shape != gy.shape or gx.ndim != 1:
        raise ValueError(f"x_genes and y_genes must be equal-length vectors, got "
                         f"{gx.shape} and {gy.shape}")
    v = np.asarray(vertices, float)
    lo = max(x_lo, float(v[:, 0].min()))
    hi = min(x_hi, float(v[:, 0].max()))
    n = gx.size
    x = lo + (hi - lo) * (np.arange(n) + gx) / n
    y_lo, y_hi = y_range(x, v)
    return np.column_stack([x, y_lo + gy * (y_hi - y_lo)])


@dataclass(frozen=True)
class ZmpCurve:
    """y = f(x), a least-squares polynomial, kept in a scaled variable.

    ``f(x) = sum_j c_j s^j`` with ``s = (x - shift) / scale`` in [-1, 1] over
    the samples; :attr:`coef` gives the paper's r_0..r_n in x itself.
    """

    scaled: NDArray[np.float64]
    shift: float
    scale: float

    def __call__(self, x: ArrayLike) -> NDArray[np.float64]:
        s = (np.asarray(x, float) - self.shift) / self.scale
        return np.polynomial.polynomial.polyval(s, self.scaled)

    @property
    def degree(self) -> int:
        return self.scaled.size - 1

    @property
    def coef(self) -> NDArray[np.float64]:
        """r_0 .. r_n of eq 10 (coefficients of x^0 .. x^n)."""
        p = np.polynomial.Polynomial(self.scaled, domain=[self.shift - self.scale,
                                                          self.shift + self.scale])
        return p.convert().coef


def fit_zmp_curve(x: ArrayLike, y: ArrayLike, degree: int) -> ZmpCurve:
    """Least-squares polynomial of ``degree`` through the samples (eqs 8-11).

    Solves the least-squares problem of the normal equations X R = Y by a QR
    factorisation of the Vandermonde matrix in a variable scaled to [-1, 1]
    (the normal equations themselves square its condition number).

    Raises:
        ValueError: fewer distinct x than degree + 1 (m < n).
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if degree < 0 or np.unique(x).size < degree + 1:
        raise ValueError(f"a degree-{degree} fit needs at least {degree + 1} distinct x, "
                         f"got {np.unique(x).size}")
    lo, hi = float(x.min()), float(x.max())
    shift, scale = 0.5 * (lo + hi), max(0.5 * (hi - lo), 1e-12)
    s = (x - shift) / scale
    vander = np.polynomial.polynomial.polyvander(s, degree)
    q, r = np.linalg.qr(vander)
    scaled = np.linalg.solve(r, q.T @ y)
    return ZmpCurve(scaled=scaled, shift=shift, scale=scale)


def normal_equations(x: ArrayLike, y: ArrayLike, degree: int) -> tuple[NDArray, NDArray]:
    """The paper's X and Y of eqs 9 and 11 (for checking a fit, not solving)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    j = np.arange(degree + 1)
    big_x = np.array([[np.sum(x ** (a + b)) for b in j] for a in j])
    big_y = np.array([np.sum(x**a * y) for a in j])
    return big_x, big_y
