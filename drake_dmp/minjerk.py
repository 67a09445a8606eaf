"""Minimum-jerk point-to-point trajectories (Flash and Hogan 1985).

Zero velocity and acceleration at both ends; the normalized profile is
s(u) = 10 u^3 - 15 u^4 + 6 u^5 with u = t / T. :func:`perturbed_minimum_jerk_path` adds smooth,
human-like deviations to the straight reach (synthetic demonstrations).
"""

from __future__ import annotations

import numpy as np

from drake_dmp._validate import check_array, check_non_negative, check_positive, check_real

__all__ = ["minimum_jerk", "minimum_jerk_profile", "perturbed_minimum_jerk_path", "reach_frame"]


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


def reach_frame(p_start, p_end, *, away_from) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vectors (e, n1, n2) of a reach in 3-D: e along p_end - p_start, n1 perpendicular to
    e and pointing away from the point ``away_from`` (seen from the reach's midpoint; e x z if
    the midpoint is on the line through ``away_from`` along e), n2 = e x n1."""
    p_start = check_array(p_start, "reach_frame: p_start", shape=(3,))
    p_end = check_array(p_end, "reach_frame: p_end", shape=(3,))
    d = p_end - p_start
    length = np.linalg.norm(d)
    if not length > 0:
        raise ValueError("reach_frame: p_start and p_end are the same point")
    e = d / length
    mid = 0.5 * (p_start + p_end) - check_array(away_from, "reach_frame: away_from", shape=(3,))
    n1 = mid - e * (mid @ e)
    norm = np.linalg.norm(n1)
    if norm < 1e-9:
        n1 = np.cross(e, [0.0, 0.0, 1.0])
        norm = np.linalg.norm(n1)
    n1 /= norm
    return e, n1, np.cross(e, n1)


def perturbed_minimum_jerk_path(p_start, p_end, *, t, duration: float, frame, arc_amplitude: float = 0.0,
                                perpendicular_coefficients=None, perpendicular_peak: float = 0.0,
                                along_coefficients=None, along_amplitude: float = 0.0) -> np.ndarray:
    """A human-like reach: the minimum-jerk line from ``p_start`` to ``p_end`` plus smooth deviations
    that vanish at both ends, as functions of the minimum-jerk progress s = s(t / T) (d = 3):

        p(t) = p_start + s (p_end - p_start) + (A sin(pi s) + w_1(s)) n1 + w_2(s) n2 + B v(s) e,

    with modes m_k(s) = sin(k pi s) / k (k = 1..K), w(s) = sum_k a_k m_k(s) (a (K, 2):
    ``perpendicular_coefficients``) scaled so that max_t |w| = ``perpendicular_peak``, v(s) =
    sum_k b_k m_k(s) (b (K,): ``along_coefficients``), A = ``arc_amplitude`` (a systematic bow
    along n1), B = ``along_amplitude``; (e, n1, n2) = ``frame`` (e.g. :func:`reach_frame`; e along
    the reach). Every deviation is zero at s = 0 and 1 (to round-off) and, since ds/dt is zero
    there, so is the path's velocity and acceleration: the path starts and ends at rest, exactly
    at p_start and (to 1e-16 relative) p_end.

    Args:
        p_start, p_end: end points (3,), m.
        t: sample times (n,) in [0, duration], s; duration: T > 0, s.
        frame: three unit vectors (e, n1, n2), each (3,).
        arc_amplitude, perpendicular_peak, along_amplitude: m (perpendicular_peak >= 0).
        perpendicular_coefficients: (K, 2), along_coefficients: (K,); None = no such deviation.

    Returns:
        p (n, 3), m.
    """
    who = "perturbed_minimum_jerk_path"
    t = np.atleast_1d(check_array(t, f"{who}: t"))
    straight, _, _ = minimum_jerk(p_start, p_end, duration=duration, t=t)
    if straight.shape[1] != 3:
        raise ValueError(f"{who}: the end points must be 3-D, got {straight.shape[1]}")
    e, n1, n2 = check_array(frame, f"{who}: frame (three unit vectors e, n1, n2)", shape=(3, 3))
    if not np.allclose(np.linalg.norm([e, n1, n2], axis=1), 1.0, atol=1e-9):
        raise ValueError(f"{who}: frame must hold three unit vectors (e, n1, n2), got norms "
                         f"{np.linalg.norm([e, n1, n2], axis=1)}")
    arc_amplitude = check_real(arc_amplitude, f"{who}: arc_amplitude")
    along_amplitude = check_real(along_amplitude, f"{who}: along_amplitude")
    perpendicular_peak = check_non_negative(perpendicular_peak, f"{who}: perpendicular_peak")
    s, _, _ = minimum_jerk_profile(t / duration)
    a = np.zeros((0, 2)) if perpendicular_coefficients is None else check_array(
        perpendicular_coefficients, "perturbed_minimum_jerk_path: perpendicular_coefficients", shape=(None, 2))
    b = np.zeros(0) if along_coefficients is None else check_array(
        along_coefficients, "perturbed_minimum_jerk_path: along_coefficients", ndim=1)
    k = np.arange(1, max(len(a), len(b)) + 1)
    modes = np.sin(np.pi * np.outer(s, k)) / k  # (n, K), zero at s = 0 and 1
    perp = modes[:, :len(a)] @ a  # (n, 2)
    peak = np.max(np.linalg.norm(perp, axis=1))
    if peak > 0:
        perp *= perpendicular_peak / peak
    along = along_amplitude * (modes[:, :len(b)] @ b)
    arc = arc_amplitude * np.sin(np.pi * s)
    return straight + (arc + perp[:, 0])[:, None] * n1 + perp[:, 1][:, None] * n2 + along[:, None] * e
