"""Minimum-jerk point-to-point trajectories (Flash and Hogan 1985).

Zero velocity and acceleration at both ends; the normalized profile is
s(u) = 10 u^3 - 15 u^4 + 6 u^5 with u = t / T.
"""

from __future__ import annotations

import numpy as np

__all__ = ["minimum_jerk", "minimum_jerk_profile"]


def minimum_jerk_profile(u):
    """The normalized minimum-jerk progress s(u) = 10 u^3 - 15 u^4 + 6 u^5 and its first two
    derivatives with respect to u, at ``u`` (any shape; values outside [0, 1] are clamped, and
    the derivatives are zero there). Divide ds/du by T and d2s/du2 by T^2 for time derivatives.

    Returns:
        s, ds_du, d2s_du2: arrays of the shape of ``u``.
    """
    u_raw = np.asarray(u, dtype=float)
    u = np.clip(u_raw, 0.0, 1.0)
    inside = (u_raw >= 0.0) & (u_raw <= 1.0)
    s = u ** 3 * (10 - 15 * u + 6 * u ** 2)
    ds = 30 * u ** 2 * (1 - u) ** 2 * inside
    dds = 60 * u * (1 - u) * (1 - 2 * u) * inside
    return s, ds, dds


def minimum_jerk(p_start, p_end, *, duration: float, t):
    """Positions, velocities and accelerations of the minimum-jerk reach at times ``t``.

    Args:
        p_start, p_end: start and end points, shape (d,).
        duration: movement time T > 0; times outside [0, T] are clamped (rest at the ends).
        t: sample times (n,).

    Returns:
        p, v, a: each (n, d).
    """
    p_start = np.asarray(p_start, dtype=float).reshape(-1)
    p_end = np.asarray(p_end, dtype=float).reshape(-1)
    if p_start.shape != p_end.shape:
        raise ValueError(f"p_start {p_start.shape} and p_end {p_end.shape} must have the same shape")
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"minimum_jerk: duration must be positive, got {duration!r}")
    t = np.asarray(t, dtype=float).reshape(-1)
    s, ds, dds = (a[:, None] for a in minimum_jerk_profile(t / duration))
    sd = ds / duration
    sdd = dds / duration ** 2
    delta = p_end - p_start
    return p_start + s * delta, sd * delta, sdd * delta
