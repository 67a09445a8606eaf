"""Minimum-jerk point-to-point trajectories (Flash and Hogan 1985).

Zero velocity and acceleration at both ends; the normalized profile is
s(u) = 10 u^3 - 15 u^4 + 6 u^5 with u = t / T.
"""

from __future__ import annotations

import numpy as np

__all__ = ["minimum_jerk"]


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
    u = np.clip(t / duration, 0.0, 1.0)[:, None]
    inside = ((t >= 0) & (t <= duration))[:, None]
    s = u ** 3 * (10 - 15 * u + 6 * u ** 2)
    sd = 30 * u ** 2 * (1 - u) ** 2 / duration * inside
    sdd = 60 * u * (1 - u) * (1 - 2 * u) / duration ** 2 * inside
    delta = p_end - p_start
    return p_start + s * delta, sd * delta, sdd * delta
