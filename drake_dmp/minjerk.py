"""Minimum-jerk point-to-point trajectories (Flash and Hogan 1985).

Zero velocity and acceleration at both ends; the normalized profile is
s(u) = 10 u^3 - 15 u^4 + 6 u^5 with u = t / T.
"""

from __future__ import annotations

import numpy as np

from drake_dmp._validate import check_array, check_positive

__all__ = ["minimum_jerk", "minimum_jerk_profile"]


def minimum_jerk_profile(u):
    """The normalized minimum-jerk progress s(u) = 10 u^3 - 15 u^4 + 6 u^5 and its first two
    derivatives with respect to u, at ``u`` (any shape; values outside [0, 1] are clamped, and
    the derivatives are zero there). Divide ds/du by T and d2s/du2 by T^2 for time derivatives.

    Returns:
        s, ds_du, d2s_du2: arrays of the shape of ``u``.
    """
    u_raw = check_array(u, "minimum_jerk_profile: u")
    u = np.clip(u_raw, 0.0, 1.0)
    inside = (u_raw >= 0.0) & (u_raw <= 1.0)
    s = u ** 3 * (10 - 15 * u + 6 * u ** 2)
    ds = 30 * u ** 2 * (1 - u) ** 2 * inside
    dds = 60 * u * (1 - u) * (1 - 2 * u) * inside
    return s, ds, dds


def minimum_jerk(p_start, p_end, *, duration: float, t):
    """Positions, velocities and accelerations of the minimum-jerk reach at times ``t``.

    Args:
        p_start, p_end: start and end points, shape (d,) (a scalar is d = 1).
        duration: movement time T > 0 (s); times outside [0, T] are clamped (rest at the ends).
        t: sample times (n,) in s (a scalar is n = 1).

    Returns:
        p, v, a: each (n, d), in the units of p, per s and per s^2.
    """
    p_start = np.atleast_1d(check_array(p_start, "minimum_jerk: p_start"))
    p_end = np.atleast_1d(check_array(p_end, "minimum_jerk: p_end"))
    if p_start.ndim != 1 or p_start.shape != p_end.shape:
        raise ValueError(f"minimum_jerk: p_start {p_start.shape} and p_end {p_end.shape} must be vectors of "
                         "the same shape (d,)")
    try:
        check_positive(duration, "duration")
    except ValueError:
        raise ValueError(f"minimum_jerk: duration must be positive, got {duration!r}") from None
    t = np.atleast_1d(check_array(t, "minimum_jerk: t"))
    if t.ndim != 1:
        raise ValueError(f"minimum_jerk: t must be sample times (n,), got shape {t.shape}")
    s, ds, dds = (a[:, None] for a in minimum_jerk_profile(t / duration))
    sd = ds / duration
    try:
        squared = duration ** 2
    except OverflowError:  # a finite duration above 1e154
        squared = float("inf")
    sdd = dds / squared
    delta = p_end - p_start
    return p_start + s * delta, sd * delta, sdd * delta
