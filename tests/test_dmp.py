"""DMP encoding and rollout (paper Eqs. 1-9)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import drake_dmp as dd
from drake_dmp.dmp import basis_matrix, param_vector_size

from conftest import reach


def test_basis_placement_follows_ude():
    c, h = dd.basis_centers_widths(5, alpha_x=2.0)
    expected_c = np.exp(-2.0 * np.arange(5) / 4)
    np.testing.assert_allclose(c, expected_c, rtol=0, atol=1e-15)
    np.testing.assert_allclose(h[:-1], 1.0 / np.diff(expected_c) ** 2, rtol=1e-14)
    assert h[-1] == h[-2]
    # Rows of the design matrix are normalized basis activations scaled by x.
    rows = basis_matrix(np.array([1.0, 0.5, 0.2]), c, h)
    np.testing.assert_allclose(rows.sum(axis=1), [1.0, 0.5, 0.2], rtol=1e-14)


def test_zero_weights_give_the_critically_damped_closed_form():
    # With w = 0: tau^2 y'' = 576 (g - y) - 48 tau y', a double pole at -24 / tau.
    tau, y0, g = 1.3, np.array([0.2, -1.0]), np.array([1.0, 0.5])
    params = dd.DmpParams(w=np.zeros((10, 2)), g=g, tau=tau, y0=y0)
    t, y, yd, _ = dd.rollout(params, dt=1e-5, duration=1.0)
    s = 24 * t[:, None] / tau
    exact = g + (y0 - g) * (1 + s) * np.exp(-s)
    # Euler's global error is O(dt): with dt = 1e-5 it is below 1e-4 of the amplitude.
    assert np.max(np.abs(y - exact)) < 1e-4 * np.max(np.abs(g - y0))


def test_minimum_jerk_reach_is_reproduced():
    t, y, yd, ydd = reach([0.4, 0.1, 0.2])
    amplitude = np.max(np.abs(y[-1] - y[0]))
    for n_basis in (18, 24, 30):
        params = dd.fit_dmp(t, y, yd=yd, ydd=ydd, n_basis=n_basis)
        assert params.tau == pytest.approx(t[-1])
        np.testing.assert_array_equal(params.g, y[-1])
        np.testing.assert_array_equal(params.y0, y[0])
        # At 500 Hz the error is dominated by Euler's O(dt) error (measured 0.16% of the
        # amplitude); with dt = 1e-4 the basis approximation error remains (measured < 0.05%).
        _, y_euler, _, _ = dd.rollout(params, dt=0.002)
        assert np.max(np.abs(y_euler - y)) < 0.003 * amplitude
        t_fine, y_fine, _, _ = dd.rollout(params, dt=1e-4)
        on_samples = np.column_stack([np.interp(t, t_fine, y_fine[:, j]) for j in range(3)])
        assert np.max(np.abs(on_samples - y)) < 0.001 * amplitude


def test_rollout_converges_to_the_goal():
    t, y, yd, ydd = reach([0.35, -0.05, 0.25])
    params = dd.fit_dmp(t, y, n_basis=20)
    # After 8 tau the phase is e^-16, so the forcing term has vanished.
    _, y_long, yd_long, _ = dd.rollout(params, dt=0.002, duration=8 * params.tau)
    np.testing.assert_allclose(y_long[-1], params.g, atol=1e-6)
    np.testing.assert_allclose(yd_long[-1], 0.0, atol=1e-5)
    # A changed goal is reached too.
    new_goal = params.g + np.array([0.05, -0.02, 0.01])
    _, y_goal, _, _ = dd.rollout(params, dt=0.002, duration=8 * params.tau, goal=new_goal)
    np.testing.assert_allclose(y_goal[-1], new_goal, atol=1e-6)


def test_goal_equal_to_start_works():
    # A movement that returns to where it started: g == y0, nothing divides by g - y0.
    T = 1.2
    t = np.linspace(0, T, 601)
    y = (0.3 * np.sin(np.pi * t / T) ** 2)[:, None] * np.array([1.0, -2.0]) + np.array([0.5, 0.1])
    params = dd.fit_dmp(t, y, n_basis=25)
    np.testing.assert_array_equal(params.g, params.y0)
    _, y_gen, _, _ = dd.rollout(params, dt=0.0005)
    # Rollout at dt = 0.5 ms: every 4th step is a sample. Measured 0.1% of the peak excursion.
    assert np.max(np.abs(y_gen[::4][:len(y)] - y)) < 0.005 * 0.6


def test_derivative_free_fit_matches_exact_derivatives():
    t, y, yd, ydd = reach([0.33, 0.0, 0.18])
    exact = dd.fit_dmp(t, y, yd=yd, ydd=ydd, n_basis=27)
    estimated = dd.fit_dmp(t, y, n_basis=27)
    _, y_exact, _, _ = dd.rollout(exact)
    _, y_est, _, _ = dd.rollout(estimated)
    # Second-order finite differences at 500 Hz: trajectories agree to 1e-5 m (measured 2e-6).
    assert np.max(np.abs(y_exact - y_est)) < 1e-5
    # Savitzky-Golay smoothing also recovers the movement from noisy samples.
    rng = np.random.default_rng(0)
    noisy = y + rng.normal(scale=1e-4, size=y.shape)
    smoothed = dd.fit_dmp(t, noisy, n_basis=27, derivative_method="savgol")
    _, y_sg, _, _ = dd.rollout(smoothed)
    # 0.1 mm sensor noise: the smoothed fit stays within 4 mm (measured 2.5 mm, near the end
    # where the filter window is one-sided) on a 0.3 m reach.
    assert np.max(np.abs(y_sg - y_exact)) < 4e-3


def test_estimate_derivatives_on_a_polynomial():
    t = np.sort(np.random.default_rng(1).uniform(0, 1, 200))
    t[0], t[-1] = 0.0, 1.0
    y = (t ** 2)[:, None]
    yd, ydd = dd.estimate_derivatives(t, y)
    np.testing.assert_allclose(yd[:, 0], 2 * t, atol=1e-9)  # exact for quadratics
    np.testing.assert_allclose(ydd[:, 0], 2.0, atol=1e-6)
    with pytest.raises(ValueError, match="uniformly spaced"):
        dd.estimate_derivatives(t, y, method="savgol")
    with pytest.raises(ValueError, match="unknown method"):
        dd.estimate_derivatives(t, y, method="spline")


@settings(max_examples=25, deadline=None)
@given(start=st.lists(st.floats(-2, 2), min_size=2, max_size=2),
       goal=st.lists(st.floats(-2, 2), min_size=2, max_size=2),
       duration=st.floats(0.3, 5.0))
def test_property_random_reaches(start, goal, duration):
    start, goal = np.array(start), np.array(goal)
    t = np.linspace(0, duration, 301)
    y, yd, ydd = dd.minimum_jerk(start, goal, duration=duration, t=t)
    params = dd.fit_dmp(t, y, yd=yd, ydd=ydd, n_basis=20)
    dt = duration / 3000
    _, y_gen, _, _ = dd.rollout(params, dt=dt)
    scale = max(np.max(np.abs(goal - start)), 1e-3)
    # Measured below 0.5% of the amplitude over the whole range; 1% bound.
    assert np.max(np.abs(y_gen[::10][:301] - y)) <= 0.01 * scale + 1e-9
    _, y_end, _, _ = dd.rollout(params, dt=dt, duration=5 * duration)
    np.testing.assert_allclose(y_end[-1], goal, atol=1e-6 * scale + 1e-9)


def test_params_are_immutable_and_round_trip_as_vectors():
    params = dd.DmpParams(w=np.arange(6.0).reshape(3, 2), g=[1.0, 2.0], tau=0.7, y0=[0.0, 0.5])
    with pytest.raises(ValueError):
        params.w[0, 0] = 5.0
    with pytest.raises(Exception):
        params.tau = 2.0
    vector = params.to_vector()
    assert vector.shape == (param_vector_size(3, 2),)
    assert vector[0] == 0.7
    assert dd.DmpParams.from_vector(vector, n_basis=3, dof=2) == params
    assert params.replace(g=[0.0, 0.0]).g.tolist() == [0.0, 0.0]
    np.testing.assert_allclose(params.forcing(1.0), basis_matrix(np.array(1.0), *params.centers_widths) @ params.w)


@pytest.mark.parametrize("kwargs, message", [
    (dict(w=np.zeros(3), g=[0.0], tau=1.0, y0=[0.0]), "shape"),
    (dict(w=np.zeros((3, 2)), g=[0.0], tau=1.0, y0=[0.0, 0.0]), "DmpParams.g"),
    (dict(w=np.zeros((3, 1)), g=[0.0], tau=0.0, y0=[0.0]), "tau"),
    (dict(w=np.zeros((3, 1)), g=[0.0], tau=-1.0, y0=[0.0]), "tau"),
    (dict(w=np.full((3, 1), np.nan), g=[0.0], tau=1.0, y0=[0.0]), "not finite"),
    (dict(w=np.zeros((1, 1)), g=[0.0], tau=1.0, y0=[0.0]), "n_basis"),
])
def test_invalid_params_raise_clear_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        dd.DmpParams(**kwargs)


@pytest.mark.parametrize("t, y, message", [
    ([0.0, 1.0], [[0.0], [1.0]], "at least 3 samples"),
    ([0.0, 1.0, 1.0], [[0.0], [1.0], [2.0]], "strictly increasing"),
    ([0.0, 1.0, 2.0], [[0.0], [np.nan], [2.0]], r"y\[1, 0\] is not finite"),
    ([0.0, 1.0, 2.0], [[0.0], [1.0]], "samples"),
    ([0.0, np.inf, 2.0], [[0.0], [1.0], [2.0]], r"t\[1\] is not finite"),
])
def test_invalid_demonstrations_raise_clear_errors(t, y, message):
    with pytest.raises(ValueError, match=message):
        dd.fit_dmp(t, y, n_basis=5)


def test_rollout_rejects_bad_arguments():
    params = dd.DmpParams(w=np.zeros((3, 1)), g=[1.0], tau=1.0, y0=[0.0])
    with pytest.raises(ValueError, match="dt"):
        dd.rollout(params, dt=0.0)
    with pytest.raises(ValueError, match="y0"):
        dd.rollout(params, y0=[0.0, 1.0])


def test_fast_unpacking_equals_the_validated_constructor():
    rng = np.random.default_rng(3)
    vector = rng.normal(size=1 + 2 * 3 + 5 * 3)
    vector[0] = 1.7
    fast = dd.DmpParams._from_trusted_vector(vector, n_basis=5, dof=3, config=dd.DmpConfig())
    slow = dd.DmpParams.from_vector(vector, n_basis=5, dof=3)
    assert fast == slow and isinstance(fast.tau, float)
    vector[:] = 0.0  # the fast path copied its input
    assert fast == slow
    for arr in (fast.w, fast.g, fast.y0):
        assert not arr.flags.writeable
    np.testing.assert_array_equal(fast.forcing(0.5), slow.forcing(0.5))
    bad = slow.to_vector()
    bad[0] = -1.0
    with pytest.raises(ValueError, match="tau"):
        dd.DmpParams._from_trusted_vector(bad, n_basis=5, dof=3, config=dd.DmpConfig())
    bad[0], bad[4] = 1.0, np.nan
    with pytest.raises(ValueError, match="not finite"):
        dd.DmpParams._from_trusted_vector(bad, n_basis=5, dof=3, config=dd.DmpConfig())
