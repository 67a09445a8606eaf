"""Regular 3-D point grids (the paper's training boxes and accuracy maps), x slowest."""

from __future__ import annotations

import numpy as np

__all__ = ["grid_points", "lattice", "lattice_counts"]


def lattice(lo, hi, shape) -> np.ndarray:
    """``shape[i]`` points evenly spaced from ``lo[i]`` to ``hi[i]`` along each axis, (n, 3),
    x slowest; an axis with one point takes the middle of [lo[i], hi[i]]."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    axes = [np.linspace(lo[i], hi[i], int(shape[i])) if int(shape[i]) > 1 else np.array([0.5 * (lo[i] + hi[i])])
            for i in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def lattice_counts(lo, hi, spacing, *, whole: bool = True) -> np.ndarray:
    """Points per axis of the lattice lo + spacing * k inside [lo, hi].

    ``whole``: the box must be a whole number of steps along every axis (ValueError otherwise),
    so both ends lie on the lattice; with ``whole=False`` the lattice stops at the last point
    not beyond ``hi``.
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if not (np.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be a finite number > 0, got {spacing!r}")
    counts = (hi - lo) / spacing
    if whole:
        if np.any(np.abs(counts - np.round(counts)) > 1e-6):
            raise ValueError(f"the box {list(lo)} .. {list(hi)} is not a whole number of {spacing} m "
                             "steps along every axis")
        return np.round(counts).astype(int) + 1
    return np.floor(counts + 1e-6).astype(int) + 1


def grid_points(lo, hi, spacing, *, whole: bool = True) -> np.ndarray:
    """Points of the lattice lo + spacing * k inside [lo, hi], (n, 3), x slowest (see
    :func:`lattice_counts` for ``whole``)."""
    lo = np.asarray(lo, dtype=float)
    counts = lattice_counts(lo, hi, spacing, whole=whole)
    axes = [np.round(lo[i] + spacing * np.arange(counts[i]), 12) for i in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
