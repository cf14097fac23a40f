"""Support polygon, ZMP fit and LIPM against independent answers."""

import numpy as np
import pytest
from matplotlib.path import Path
from scipy.integrate import solve_ivp

from zmpgait.zmp.fit import fit_zmp_curve, normal_equations, zmp_samples
from zmpgait.zmp.lipm import (
    affine_map,
    lipm_transition,
    periodic_half_cycle_start,
    periodic_start,
    propagate,
)
from zmpgait.zmp.polygon import (
    BEYOND_REACH,
    COLLINEAR,
    KNEE_NOT_BELOW_SHOULDER,
    forearm_point,
    signed_margin,
    support_polygon,
    y_range,
)


def test_forearm_point_is_equation_3():
    rng = np.random.default_rng(0)
    a, b, c = rng.uniform(-0.1, 0.1, 50), rng.uniform(-0.1, 0.1, 50), rng.uniform(0.05, 0.15, 50)
    q1, q2 = rng.uniform(-0.8, 0.8, 50), rng.uniform(-0.5, 0.5, 50)
    # direction R_y(-q1) R_x(q2) (0, 0, -1) from S = (a, b, c); the knee on that line
    u = np.column_stack([np.sin(q1) * np.cos(q2), np.sin(q2), -np.cos(q1) * np.cos(q2)])
    s = np.column_stack([a, b, c])
    knee = s + rng.uniform(0.02, 0.06, (50, 1)) * u
    f0p, ok = forearm_point(s, knee, ground_z=0.0)
    assert ok.all()
    eq3 = np.column_stack([a + c * np.tan(q1), b + c * np.sin(q2) / (np.cos(q1) * np.cos(q2))])
    np.testing.assert_allclose(f0p[:, :2], eq3, atol=1e-12)
    np.testing.assert_allclose(f0p[:, 2], 0.0, atol=1e-15)


def _poly(f0, shoulder, knee, f3, reach=0.3):
    return support_polygon(np.array(shoulder), np.array(knee), np.array(f0), np.array(f3), reach)


def test_polygon_is_counter_clockwise_whatever_the_order_and_mirrors():
    left = _poly([0.07, 0.07], [0.065, 0.06, 0.1], [0.05, 0.065, 0.04], [-0.08, -0.07])
    right = _poly([0.07, -0.07], [0.065, -0.06, 0.1], [0.05, -0.065, 0.04], [-0.08, 0.07])
    for p in (left, right):
        v = p.vertices
        area2 = np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
        assert area2 > 0 and not p.degenerate
    np.testing.assert_allclose(np.sort(left.vertices[:, 1]), np.sort(-right.vertices[:, 1]))


def test_degenerate_geometry_falls_back_to_single_point():
    up = _poly([0.07, 0.07], [0.065, 0.06, 0.1], [0.06, 0.065, 0.12], [-0.08, -0.07])
    assert up.reason == KNEE_NOT_BELOW_SHOULDER and np.isnan(up.f0p).all()
    far = _poly([0.07, 0.07], [0.065, 0.06, 0.1], [0.0, 0.065, 0.0995], [-0.08, -0.07])
    assert far.reason == BEYOND_REACH
    # F0' exactly on the line F0-F3
    line = _poly([0.1, 0.0], [0.05, 0.0, 0.1], [0.025, 0.0, 0.05], [-0.1, 0.0])
    assert line.reason == COLLINEAR
    for p in (up, far, line):
        np.testing.assert_allclose(p.vertices[1], p.f3)  # the segment F0 F3
        # nothing is strictly inside a segment; on it the margin is 0
        mid = 0.5 * (p.f0 + p.f3)
        assert signed_margin(mid, p.vertices) == pytest.approx(0.0, abs=1e-12)
        assert signed_margin(mid + [0.0, 0.01], p.vertices) < 0
    assert "knee not below the shoulder" in up.describe()


def test_signed_margin_against_matplotlib_and_brute_force():
    rng = np.random.default_rng(1)
    tri = np.array([[0.07, 0.07], [-0.02, 0.08], [-0.09, -0.07]])
    pts = rng.uniform(-0.12, 0.12, (4000, 2))
    m = signed_margin(pts, tri)
    inside = Path(tri).contains_points(pts)
    assert np.array_equal(m > 0, inside)
    # |margin| equals the distance to the densely sampled boundary
    s = np.linspace(0, 1, 4001)[:, None]
    edges = np.concatenate([tri[i] + s * (tri[(i + 1) % 3] - tri[i]) for i in range(3)])
    dist = np.min(np.linalg.norm(pts[:, None, :] - edges[None], axis=-1), axis=1)
    np.testing.assert_allclose(np.abs(m), dist, atol=5e-5)
    # vertex order does not matter
    np.testing.assert_allclose(signed_margin(pts, tri[::-1]), m)


def test_samples_are_ordered_and_inside_for_any_genes():
    tri = np.array([[0.066, 0.07], [-0.018, 0.078], [-0.088, -0.07]])
    rng = np.random.default_rng(2)
    for _ in range(200):
        gx, gy = rng.uniform(0, 1, 7), rng.uniform(0, 1, 7)
        pts = zmp_samples(gx, gy, tri, -0.03, 0.03)
        assert np.all(np.diff(pts[:, 0]) >= 0)
        assert np.all(signed_margin(pts, tri) >= -1e-12)
        assert pts[:, 0].min() >= -0.03 and pts[:, 0].max() <= 0.03
    lo, hi = y_range(np.array([0.0]), tri)
    np.testing.assert_allclose(zmp_samples([0.5] * 3, [0.0] * 3, tri, -0.03, 0.03)[1, 1], lo[0])
    np.testing.assert_allclose(zmp_samples([0.5] * 3, [1.0] * 3, tri, -0.03, 0.03)[1, 1], hi[0])


@pytest.mark.parametrize("degree", [1, 2, 3, 5])
def test_fit_equals_numpy_polynomial_fit(degree):
    rng = np.random.default_rng(degree)
    x = np.sort(rng.uniform(-0.03, 0.05, 9))
    y = rng.normal(0, 0.02, 9)
    ours = fit_zmp_curve(x, y, degree)
    ref = np.polynomial.Polynomial.fit(x, y, degree)
    xs = np.linspace(x.min(), x.max(), 50)
    np.testing.assert_allclose(ours(xs), ref(xs), atol=1e-12)
    np.testing.assert_allclose(ours.coef, ref.convert().coef, rtol=1e-8, atol=1e-10)
    # and it solves the paper's normal equations X R = Y (eqs 8-11)
    big_x, big_y = normal_equations(x, y, degree)
    np.testing.assert_allclose(big_x @ ours.coef, big_y, rtol=1e-7, atol=1e-16)


def test_fit_is_exact_on_a_polynomial_and_refuses_too_few_points():
    x = np.linspace(-0.04, 0.04, 6)
    r = np.array([0.01, -0.3, 2.0, 40.0])
    y = np.polynomial.polynomial.polyval(x, r)
    curve = fit_zmp_curve(x, y, 3)
    np.testing.assert_allclose(curve.coef, r, rtol=1e-9)
    with pytest.raises(ValueError, match="at least 4 distinct x"):
        fit_zmp_curve(x[:3], y[:3], 3)


def test_transition_matches_numerical_integration():
    z, g = 0.1, 9.81
    x_zmp = 0.013
    x0 = np.array([0.02, -0.15])
    for t in (0.008, 0.05, 0.2):
        sol = solve_ivp(lambda _, s: [s[1], g / z * (s[0] - x_zmp)], (0, t), x0,
                        rtol=1e-13, atol=1e-15, method="DOP853")
        q = lipm_transition(t, z, g)
        exact = q @ x0 + (np.eye(2) - q) @ [x_zmp, 0.0]
        np.testing.assert_allclose(exact, sol.y[:, -1], atol=1e-9)


def test_planned_cog_reproduces_its_zmp_through_eq_12():
    z, dt = 0.1, 0.008
    rng = np.random.default_rng(3)
    zmp = np.column_stack([np.linspace(0, 0.06, 25), rng.normal(0, 0.02, 25)])
    d0 = np.array([[0.0, 0.01], [0.3, 0.0]])
    states = propagate(d0, zmp, dt, z)
    # fine samples inside each frame, second derivative by central differences
    h = 1e-5
    for k in range(25):
        tau = np.array([0.5 * dt - h, 0.5 * dt, 0.5 * dt + h])
        q = lipm_transition(tau, z)
        pos = (q @ states[k] + (np.eye(2) - q) @ np.array([zmp[k], [0, 0]]))[:, 0, :]
        acc = (pos[0] - 2 * pos[1] + pos[2]) / h**2
        np.testing.assert_allclose(pos[1] - z / 9.81 * acc, zmp[k], atol=1e-6)


def test_periodic_solutions_and_divergence_without_them():
    z, dt, step = 0.1, 0.008, 0.12
    n = 25
    x = np.linspace(-0.03, 0.03, n, endpoint=False) + 0.03 / n
    half_a = np.column_stack([x, 0.02 + 0.3 * x])
    half_b = np.column_stack([x + step / 2, -(0.02 + 0.3 * x)])  # mirrored, advanced
    a_half, b_half = affine_map(half_a, dt, z)
    d0 = periodic_half_cycle_start(a_half, b_half, step / 2)
    d_half = a_half @ d0 + b_half
    np.testing.assert_allclose(d_half[:, 0], d0[:, 0] + [step / 2, 0.0], atol=1e-9)
    np.testing.assert_allclose(d_half[:, 1], -d0[:, 1], atol=1e-9)
    # the full-cycle periodic solve gives the same start state
    full = np.concatenate([half_a, half_b])
    a_full, b_full = affine_map(full, dt, z)
    np.testing.assert_allclose(periodic_start(a_full, b_full, step), d0, atol=1e-9)
    # forward integration from the nominal state (no sway) diverges
    cycle = np.concatenate([full + [k * step, 0.0] for k in range(4)])
    d_nom = np.array([[x[0], 0.0], [step / (2 * n * dt), 0.0]])
    naive = propagate(d_nom, cycle, dt, z)
    planned = propagate(d0, cycle, dt, z)
    assert np.abs(naive[-1, 0, 1]) > 1.0  # more than a metre sideways
    assert np.abs(planned[:, 0, 1]).max() < 0.1
