"""drake_dmp.minjerk: the minimum-jerk reach with smooth human-like deviations, against closed forms."""

import numpy as np
import pytest

from drake_dmp.minjerk import minimum_jerk, minimum_jerk_profile, perturbed_minimum_jerk_path, reach_frame

P0, P1 = np.array([0.15, -0.15, -0.16]), np.array([0.2, -0.1, 0.0])
SHOULDER = np.array([0.0, -0.111, 0.0])


def test_reach_frame_is_orthonormal_and_points_away():
    e, n1, n2 = reach_frame(P0, P1, away_from=SHOULDER)
    np.testing.assert_allclose(np.array([e, n1, n2]) @ np.array([e, n1, n2]).T, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(e, (P1 - P0) / np.linalg.norm(P1 - P0), atol=1e-15)
    assert n1 @ (0.5 * (P0 + P1) - SHOULDER) > 0  # away from the shoulder
    # Midpoint on the line through away_from: n1 = e x z (normalized).
    e, n1, _ = reach_frame([0.0, 0, 0], [1.0, 0, 0], away_from=[5.0, 0, 0])
    np.testing.assert_allclose(n1, [0.0, -1.0, 0.0], atol=1e-15)
    with pytest.raises(ValueError, match="same point"):
        reach_frame(P0, P0, away_from=SHOULDER)


def _path(t, T=1.2, **kw):
    return perturbed_minimum_jerk_path(P0, P1, t=t, duration=T, frame=reach_frame(P0, P1, away_from=SHOULDER), **kw)


def test_without_deviations_it_is_the_minimum_jerk_reach():
    t = np.linspace(0.0, 1.2, 61)
    np.testing.assert_array_equal(_path(t), minimum_jerk(P0, P1, duration=1.2, t=t)[0])


def test_deviations_closed_form_ends_and_rest():
    """One mode each: w = a sin(pi s) scaled to the peak, v = b sin(pi s), the arc A sin(pi s)."""
    T, t = 1.2, np.linspace(0.0, 1.2, 1201)
    e, n1, n2 = reach_frame(P0, P1, away_from=SHOULDER)
    a, peak, A, B, b = np.array([[0.6, -0.8]]), 0.004, 0.01, 0.002, np.array([0.5])
    p = _path(t, T, arc_amplitude=A, perpendicular_coefficients=a, perpendicular_peak=peak,
              along_coefficients=b, along_amplitude=B)
    s = minimum_jerk_profile(t / T)[0]
    bump = np.sin(np.pi * s)
    straight = P0 + s[:, None] * (P1 - P0)
    # |a| = 1, so max |w| = peak at s = 1/2: w = peak (0.6, -0.8) sin(pi s).
    expected = (straight + (A * bump + peak * 0.6 * bump)[:, None] * n1 + (peak * -0.8 * bump)[:, None] * n2
                + (B * 0.5 * bump)[:, None] * e)
    np.testing.assert_allclose(p, expected, rtol=0, atol=1e-15)
    assert np.max(np.linalg.norm((p - straight - (B * 0.5 * bump)[:, None] * e) @ np.array([n1, n2]).T
                                 - A * np.column_stack([bump, 0 * bump]), axis=1)) == pytest.approx(peak, rel=1e-6)
    # Exactly at the start, at the end to round-off (sin(pi) = 1.2e-16), at rest at both ends.
    np.testing.assert_array_equal(p[0], P0)
    np.testing.assert_allclose(p[-1], P1, rtol=0, atol=1e-16)
    v = np.diff(p, axis=0) / np.diff(t)[:, None]
    # ds/dt = 0 at the ends: the first and last steps' mean speed is O(dt^2) (10 dt^2 / T^3 |P1 - P0| = 1e-6 m/s),
    # against a peak of 1.875 |P1 - P0| / T = 0.26 m/s.
    speed = np.linalg.norm(v, axis=1)
    assert speed[[0, -1]].max() < 2e-6 and speed.max() > 0.25


def test_several_modes_stay_within_the_peak_and_vanish_at_the_ends():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 1.0, 501)
    a = rng.uniform(-1, 1, size=(3, 2))
    p = _path(t, 1.0, perpendicular_coefficients=a, perpendicular_peak=0.005)
    e, _, _ = reach_frame(P0, P1, away_from=SHOULDER)
    rel = p - P0
    perp = rel - np.outer(rel @ e, e)
    assert np.max(np.linalg.norm(perp, axis=1)) == pytest.approx(0.005, rel=1e-12)
    assert np.linalg.norm(perp[[0, -1]], axis=1).max() < 1e-17
    with pytest.raises(ValueError, match="perpendicular_coefficients"):
        _path(t, 1.0, perpendicular_coefficients=np.ones(3), perpendicular_peak=0.005)
