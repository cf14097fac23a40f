"""The local identification (experiments/local_fit.py): rows linear in the
constants give back the constants, the intervals cover the truth as often as
they say, and the recorded local design gives back its recorded result."""

from pathlib import Path

import numpy as np
import pytest

from zmpgait.experiments.identification import Axis, design, from_unit_cube, unit_cube
from zmpgait.experiments.local_fit import local_fit
from zmpgait.experiments.table_fit import Rows, fitted_tables
from zmpgait.sim.calibration import identified_constants

AXES = tuple(Axis(c.name, c.grid, c.log) for c in identified_constants())
ROWS = Rows.of(fitted_tables())
TRUTH_U = np.array([0.45, 0.30, 0.25, 0.15])


def _linear_walk(seed=0):
    """Each row's log figure linear in the unit cube, equal to the published
    figure at the truth."""
    slopes = np.random.default_rng(seed).normal(0, 1.0, (len(ROWS.published), 4))

    def walk(points):
        du = unit_cube(AXES, np.atleast_2d(points)) - TRUTH_U
        return ROWS.published * np.exp(du @ slopes.T)
    return walk


def _design(centre_u, half=0.08, seed=7):
    lo, hi = centre_u - half, centre_u + half
    centre = from_unit_cube(AXES, centre_u[None])
    return np.vstack([centre, design(AXES, 24, lo, hi, seed=seed)])


def test_exact_linear_rows_give_back_the_constants():
    walk = _linear_walk()
    pts = _design(TRUTH_U + 0.03)  # the centre a little off the truth
    fit = local_fit(AXES, ROWS, pts, walk(pts), ar=False)
    np.testing.assert_allclose(unit_cube(AXES, fit.value[None])[0], TRUTH_U, atol=1e-6)
    assert fit.inside and fit.linear_rms < 1e-9
    np.testing.assert_allclose(np.diag(fit.correlation), 1.0)
    np.testing.assert_allclose(fit.correlation, fit.correlation.T)
    assert np.all(fit.low < fit.value) and np.all(fit.value < fit.high)


def test_the_intervals_cover_the_truth_as_often_as_they_say():
    """Published rows = the truth's figures times independent 5 % errors: over
    20 draws of the errors each constant's 90 % interval holds the truth in
    about 90 % of them (at least 14 of 20: below that has a chance under 1 %)."""
    walk = _linear_walk(seed=1)
    pts = _design(TRUTH_U)
    figs = walk(pts)
    rng = np.random.default_rng(5)
    held = np.zeros(4, int)
    for _ in range(20):
        rows = Rows(ROWS.tables, ROWS.table_of,
                    ROWS.published * np.exp(rng.normal(0, 0.05, len(ROWS.published))),
                    ROWS.commands)
        fit = local_fit(AXES, rows, pts, figs, ar=False)  # the walks exact, the rows noisy
        u = unit_cube(AXES, np.vstack([fit.low, fit.high]))
        held += (u[0] <= TRUTH_U) & (TRUTH_U <= u[1])
    assert np.all(held >= 14), held


def test_too_few_points_are_refused():
    pts = _design(TRUTH_U)[:5]
    with pytest.raises(ValueError, match="at least 6"):
        local_fit(AXES, ROWS, pts, _linear_walk()(pts))


@pytest.mark.parametrize("name, results", [
    ("calibration-grid-local.csv", ((True, [0.801, 7.67, 0.852, 0.244], True),
                                    (False, [0.931, 7.37, 0.630, 0.160], False))),
    ("calibration-grid-local3.csv", ((True, [0.766, 7.14, 0.764, 0.227], True),
                                     (False, [0.836, 7.11, 0.706, 0.160], True))),
])
def test_the_recorded_local_designs_give_back_their_results(name, results):
    """docs/calibration-grid-local.csv (25 points walked around the widened
    design's best point, 2026-12-25) and docs/calibration-grid-local3.csv (the
    third box, between the second box's two optima) identify what
    docs/calibration.md records, under both error models."""
    import csv

    path = Path(__file__).resolve().parents[2] / "docs" / name
    with path.open() as f:
        data = np.array([[float(x) for x in row] for row in list(csv.reader(f))[1:]])
    pts, figs = data[:, :4], data[:, 5:]
    assert pts.shape == (25, 4) and figs.shape == (25, 259)
    for ar, want, inside in results:
        fit = local_fit(AXES, ROWS, pts, figs, ar=ar)
        np.testing.assert_allclose(fit.value, want, rtol=0.01)
        assert fit.inside is inside
        assert np.all(fit.width < 0.5)  # each identified by the 90 % criterion
