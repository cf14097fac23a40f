"""The joint identification's maths against independent answers."""

import numpy as np
import pytest

from zmpgait.experiments.identification import Axis, Emulator, posterior, weighted_quantile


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
