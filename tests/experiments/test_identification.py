"""The joint identification's maths against independent answers."""

import numpy as np
import pytest

from zmpgait.experiments.identification import (
    Axis,
    Emulator,
    ScatteredEmulator,
    credible_box,
    design,
    from_unit_cube,
    posterior,
    unit_cube,
    weighted_quantile,
)


def test_emulator_is_exact_on_the_grid_and_linear_between_in_the_axis_scale():
    a = Axis("x", (1.0, 2.0, 4.0, 8.0), log=True)
    f = np.array([[10.0], [20.0], [15.0], [40.0]])
    emu = Emulator([a], f)
    np.testing.assert_allclose(np.exp(emu.log_figures(np.array([[1.0], [2.0], [4.0], [8.0]]))),
                               f, rtol=1e-12)
    x = np.array([1.3, 2.5, 5.0, 7.9])
    want = np.interp(np.log(x), np.log(a.values), np.log(f[:, 0]))
    np.testing.assert_allclose(emu.log_figures(x[:, None])[:, 0], want, rtol=1e-12)


def test_a_fallen_walk_counts_as_the_floor():
    emu = Emulator([Axis("x", (1.0, 2.0), log=False)], np.array([[np.nan], [100.0]]))
    assert emu.log_figures(np.array([[1.0]]))[0, 0] == pytest.approx(0.0)


def test_weighted_quantile_with_equal_weights_is_numpys_hazen_quantile():
    x = np.random.default_rng(3).normal(size=41)
    q = [0.05, 0.3, 0.5, 0.95]
    np.testing.assert_allclose(weighted_quantile(x, np.ones_like(x), q),
                               np.quantile(x, q, method="hazen"), rtol=1e-12)


def test_one_walk_proportional_to_the_constant_gives_the_normal_posterior():
    # figure = theta: log(published) = log(theta) + e, e ~ N(0, s^2), flat prior in log
    # theta: the posterior of log theta is N(log y, s^2) (the prior is wide enough)
    a = Axis("theta", tuple(np.exp(np.linspace(-2, 2, 9))), log=True)
    emu = Emulator([a], np.array(a.values)[:, None])
    y, s = 1.3, 0.1
    post = posterior(emu, np.array([y]), np.array([s]), model_error=0.0, refine=801)
    u = np.log(post.points[:, 0])
    mean = post.weights @ u
    sd = np.sqrt(post.weights @ (u - mean) ** 2)
    assert mean == pytest.approx(np.log(y), abs=1e-4)
    assert sd == pytest.approx(s, rel=1e-3)
    lo, hi = post.quantiles((0.05, 0.95))[0]
    assert np.log(lo) == pytest.approx(np.log(y) - 1.6449 * s, abs=2e-3)
    assert np.log(hi) == pytest.approx(np.log(y) + 1.6449 * s, abs=2e-3)
    assert post.map[0] == pytest.approx(y, rel=0.01)
    assert post.identified()[0]


def test_two_walks_give_the_analytic_correlation():
    # f1 = theta1 * theta2, f2 = theta1, equal errors s: u1 = y2 + e2,
    # u2 = y1 - y2 + e1 - e2, so corr(u1, u2) = -s^2 / (s * sqrt(2) s) = -1/sqrt(2)
    v = tuple(np.exp(np.linspace(-1.5, 1.5, 7)))
    axes = [Axis("a", v), Axis("b", v)]
    t1, t2 = np.meshgrid(v, v, indexing="ij")
    f = np.stack([t1 * t2, t1], axis=-1)
    post = posterior(Emulator(axes, f), np.array([1.2, 0.9]), np.array([0.1, 0.1]),
                     model_error=0.0, refine=241)
    assert post.correlation()[0, 1] == pytest.approx(-1 / np.sqrt(2), abs=0.01)
    np.testing.assert_allclose(np.diag(post.correlation()), 1.0)


def test_an_unconstrained_constant_is_not_identified():
    v = tuple(np.exp(np.linspace(-1, 1, 5)))
    axes = [Axis("a", v), Axis("b", v)]
    t1, _ = np.meshgrid(v, v, indexing="ij")
    post = posterior(Emulator(axes, t1[..., None]), np.array([1.0]), np.array([0.05]),
                     model_error=0.0, refine=41)
    assert post.identified().tolist() == [True, False]


def test_the_model_error_is_the_residual_in_excess_of_the_measurement_error():
    # walks k: figure = c_k theta; published c_k theta0 exp(r_k), r = +-0.1: the best
    # theta is theta0, the residual variance 0.01, the measurement variance 0.05**2
    a = Axis("theta", tuple(np.exp(np.linspace(-1, 1, 5))), log=True)
    c = np.array([1.0, 2.0, 3.0, 4.0])
    emu = Emulator([a], np.outer(a.values, c))
    r = np.array([0.1, -0.1, 0.1, -0.1])
    post = posterior(emu, c * 1.0 * np.exp(r), np.full(4, 0.05), refine=201)
    assert post.model_error == pytest.approx(np.sqrt(0.01 - 0.0025), rel=0.02)


def test_draws_follow_the_weights_deterministically():
    v = tuple(np.exp(np.linspace(-2, 2, 9)))
    emu = Emulator([Axis("x", v)], np.array(v)[:, None])
    post = posterior(emu, np.array([1.0]), np.array([0.2]), model_error=0.0, refine=101)
    d1, d2 = post.draws(200), post.draws(200)
    np.testing.assert_array_equal(d1, d2)
    u = np.log(d1[:, 0])
    assert u.mean() == pytest.approx(0.0, abs=0.01)
    assert u.std() == pytest.approx(0.2, rel=0.05)


def _smooth(points):
    """Two walks, smooth in the axes' scales: log f = known functions of (log x, y)."""
    u, y = np.log(points[:, 0]), points[:, 1]
    return np.exp(np.column_stack([1.0 + 0.5 * u + 0.3 * y ** 2, 2.0 - 0.2 * u * y]))


def test_the_scattered_emulator_passes_its_points_and_approaches_a_smooth_function():
    axes = [Axis("x", (1.0, 8.0), log=True), Axis("y", (0.0, 1.0), log=False)]
    pts = design(axes, 64, seed=1)
    emu = ScatteredEmulator(axes, pts, _smooth(pts))
    np.testing.assert_allclose(emu.log_figures(pts), np.log(_smooth(pts)), atol=1e-8)
    test = design(axes, 32, seed=7)
    err = emu.log_figures(test) - np.log(_smooth(test))
    assert np.max(np.abs(err)) < 0.01  # the functions span about 1.5 in log
    cv = emu.cross_validation()
    assert cv.shape == (64, 2) and np.median(np.abs(cv)) < 0.01


def test_the_design_lies_in_its_box_and_is_reproducible():
    axes = [Axis("x", (1.0, 100.0), log=True), Axis("y", (0.2, 1.0), log=False)]
    a = design(axes, 16, np.array([0.5, 0.0]), np.array([0.75, 0.5]), seed=3)
    np.testing.assert_array_equal(a, design(axes, 16, np.array([0.5, 0.0]),
                                            np.array([0.75, 0.5]), seed=3))
    assert np.all((a[:, 0] >= 10 - 1e-9) & (a[:, 0] <= 10 ** 1.5 + 1e-9))
    assert np.all((a[:, 1] >= 0.2) & (a[:, 1] <= 0.6 + 1e-12))
    np.testing.assert_allclose(from_unit_cube(axes, unit_cube(axes, a)), a, rtol=1e-12)


def test_the_table_error_model_is_numpys_multivariate_normal():
    # the quadratic form and log determinant against a dense covariance built
    # independently, and the ML estimate recovering sigma, rho and tau from many tables
    from zmpgait.experiments.identification import TableErrors, _quadratic, fit_table_errors

    e = TableErrors(0.2, 0.7, 0.1)
    n = 6
    k = np.arange(n)
    dense = np.array([[0.2 ** 2 * 0.7 ** abs(i - j) + 0.01 for j in k] for i in k])
    r = np.random.default_rng(0).normal(size=(3, n))
    q, logdet = _quadratic(r, [np.arange(n)], e)
    np.testing.assert_allclose(q, [x @ np.linalg.solve(dense, x) for x in r], rtol=1e-10)
    assert logdet == pytest.approx(np.log(np.linalg.det(dense)), rel=1e-10)
    rng = np.random.default_rng(1)
    sample = rng.multivariate_normal(np.zeros(n), dense, size=400).ravel()
    groups = [np.arange(i * n, (i + 1) * n) for i in range(400)]
    fit = fit_table_errors(sample, groups)
    assert fit.sigma == pytest.approx(0.2, rel=0.1) and fit.rho == pytest.approx(0.7, abs=0.08)
    assert fit.tau == pytest.approx(0.1, rel=0.35)
    # independent rows: a table of n rows is worth n; fully correlated ones one
    assert TableErrors(0.1, 0.0, 0.0).effective_rows(5) == pytest.approx(5.0)
    assert TableErrors(1e-6, 0.0, 0.1).effective_rows(5) == pytest.approx(1.0, rel=1e-6)


def test_the_credible_box_holds_the_posterior_mass():
    v = tuple(np.exp(np.linspace(-2, 2, 9)))
    emu = Emulator([Axis("x", v)], np.array(v)[:, None])
    post = posterior(emu, np.array([1.0]), np.array([0.2]), model_error=0.0, refine=401)
    lo, hi = credible_box(post, 0.98, 0.0)
    # log x ~ N(0, 0.2): the central 98 % is +-2.326 sd, the prior spans -2..2
    assert lo[0] == pytest.approx((-2.326 * 0.2 + 2) / 4, abs=0.005)
    assert hi[0] == pytest.approx((2.326 * 0.2 + 2) / 4, abs=0.005)
