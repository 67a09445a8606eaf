"""Figures of runs and their logs: matplotlib ``Figure`` objects without pyplot state (safe in
worker processes and tests; matplotlib is imported only when a function is called).

Paths and boxes are (n, 3) arrays and (lo, hi) corner pairs in one frame; time series are a
time vector t (n,) and samples along the first axis (n,) / (n, k), as the Drake loggers give
them transposed (``log.data().T``)::

    from drake_dmp.plotting import error_maps, figure, plot_joints, plot_paths_2d, plot_paths_3d, plot_xyz

    fig = figure(figsize=(10, 4))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    plot_paths_3d(ax, [hand_a, hand_b], boxes=[(box_lo, box_hi)], color="tab:blue")
    ax = fig.add_subplot(1, 2, 2)
    plot_joints(ax, t, q, shade=mode > 0.5)          # degrees; the LOW-stiffness spans shaded
    maps = error_maps({"learned": e1, "not learned": e2}, grid, plane_axis=0, row_axis=2, col_axis=1)
    fig.savefig("run.png")
"""

import numpy as np

__all__ = ["XYZ_COLORS", "figure", "box_edges", "draw_box", "draw_rect", "set_equal_3d", "plot_paths_3d",
           "plot_paths_2d", "intervals", "shade_intervals", "plot_joints", "plot_xyz", "error_maps"]

#: The colours of the x, y and z components in :func:`plot_xyz`.
XYZ_COLORS = ("tab:blue", "tab:orange", "tab:purple")


def figure(**kwargs):
    """A matplotlib Figure not registered with pyplot (``kwargs`` go to ``Figure``)."""
    from matplotlib.figure import Figure  # optional: the plots extra
    return Figure(**kwargs)


def box_edges(lo, hi) -> np.ndarray:
    """The 12 edges of the axis-aligned box [lo, hi] as segments (12, 2, 3)."""
    corners = np.array([[lo[0] if i & 1 == 0 else hi[0], lo[1] if i & 2 == 0 else hi[1],
                         lo[2] if i & 4 == 0 else hi[2]] for i in range(8)])
    return np.array([(corners[i], corners[i | b]) for i in range(8) for b in (1, 2, 4) if i | b != i])


def draw_box(ax, lo, hi, **kwargs) -> None:
    """Draws the edges of the box [lo, hi] on a 3-D axis (``kwargs`` to ``ax.plot``)."""
    for a, b in box_edges(lo, hi):
        ax.plot(*np.stack([a, b]).T, **kwargs)


def draw_rect(ax, lo, hi, *, axes=(1, 2), **kwargs):
    """Draws the outline of the box [lo, hi] projected on the coordinates ``axes`` (e.g. (1, 2):
    y-z) of a 2-D axis; returns the line."""
    i, j = axes
    return ax.plot([lo[i], hi[i], hi[i], lo[i], lo[i]], [lo[j], lo[j], hi[j], hi[j], lo[j]], **kwargs)[0]


def set_equal_3d(ax, points) -> None:
    """Equal scales on the three axes of a 3-D plot around ``points`` (..., 3), labelled in m."""
    points = np.asarray(points).reshape(-1, 3)
    mid = 0.5 * (points.min(0) + points.max(0))
    half = 0.5 * np.max(points.max(0) - points.min(0))
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


def plot_paths_3d(ax, paths, *, boxes=(), around=None, label=None, box_style=None, **kwargs) -> list:
    """Draws the 3-D ``paths`` (each (n, 3)) and the ``boxes`` ((lo, hi) pairs) on a 3-D axis,
    with equal scales around ``around`` ((..., 3); default the paths and the boxes' corners).
    ``label`` names the first path only; ``kwargs`` style the paths, ``box_style`` the boxes
    (default thin grey). Returns the paths' lines."""
    paths = [np.asarray(p, dtype=float).reshape(-1, 3) for p in paths]
    if not paths:
        raise ValueError("plot_paths_3d: no paths to draw")
    lines = [ax.plot(*p.T, label=label if k == 0 else None, **kwargs)[0] for k, p in enumerate(paths)]
    for lo, hi in boxes:
        draw_box(ax, lo, hi, **(box_style or {"color": "0.5", "lw": 0.6}))
    if around is None:
        around = np.vstack(paths + [np.asarray(b, dtype=float).reshape(-1, 3) for b in boxes])
    set_equal_3d(ax, around)
    return lines


def plot_paths_2d(ax, paths, *, axes=(1, 2), boxes=(), label=None, box_style=None, **kwargs) -> list:
    """Draws the coordinates ``axes`` (e.g. (1, 2): y-z) of the ``paths`` (each (n, 3)) and the
    outlines of the ``boxes`` ((lo, hi) pairs) on a 2-D axis, equal scales, axes labelled in m.
    ``label`` names the first path only; ``kwargs`` style the paths, ``box_style`` the boxes
    (default thin grey). Returns the paths' lines."""
    i, j = axes
    lines = [ax.plot(p[:, i], p[:, j], label=label if k == 0 else None, **kwargs)[0]
             for k, p in enumerate(np.asarray(p, dtype=float).reshape(-1, 3) for p in paths)]
    for lo, hi in boxes:
        draw_rect(ax, lo, hi, axes=axes, **(box_style or {"color": "0.6", "lw": 0.6}))
    ax.set_aspect("equal")
    ax.set_xlabel(f"{'xyz'[i]} (m)")
    ax.set_ylabel(f"{'xyz'[j]} (m)")
    return lines


def intervals(t, flag) -> list[tuple[float, float]]:
    """The time spans [(start, end), ...] where ``flag`` (n,) is true, each from its first true
    sample to the first false sample after it (or the last sample)."""
    t, flag = np.asarray(t, dtype=float), np.asarray(flag, dtype=bool)
    if t.shape != flag.shape or t.ndim != 1:
        raise ValueError(f"intervals: t and flag must be (n,) arrays of one length, got {t.shape} and {flag.shape}")
    edges = np.diff(np.concatenate(([0], flag.astype(int), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(float(t[a]), float(t[min(b, t.size - 1)])) for a, b in zip(starts, ends)]


def shade_intervals(ax, t, flag, *, label=None, color="0.85", alpha=1.0) -> list:
    """Shades the spans where ``flag`` is true (:func:`intervals`) with ``axvspan``; ``label``
    on the first; returns the patches."""
    return [ax.axvspan(a, b, color=color, alpha=alpha, lw=0, label=label if k == 0 else None)
            for k, (a, b) in enumerate(intervals(t, flag))]


def plot_joints(ax, t, q, *, degrees: bool = True, shade=None, shade_label=None, names=None, **kwargs) -> list:
    """Joint trajectories q (n, k) (rad) against time t (n,), in degrees unless ``degrees`` is
    False, one line per joint (``names`` labels them); ``shade`` (n,) shades the spans where it
    is true (a mode log, e.g. ``mode > 0.5``). Returns the lines."""
    t, q = np.asarray(t, dtype=float), np.asarray(q, dtype=float)
    q = q[:, None] if q.ndim == 1 else q
    if q.ndim != 2 or q.shape[0] != t.size:
        raise ValueError(f"plot_joints: q must be (n, k) with n = {t.size} samples of t, got shape {q.shape}")
    if shade is not None:
        shade_intervals(ax, t, shade, label=shade_label)
    lines = ax.plot(t, np.rad2deg(q) if degrees else q, **kwargs)
    for line, name in zip(lines, names or ()):
        line.set_label(name)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("joints (deg)" if degrees else "joints (rad)")
    return lines


def plot_xyz(ax, t, p, *, label: str | None = None, **kwargs) -> list:
    """The components of points p (n, 3) against time t (n,) in :data:`XYZ_COLORS`, labelled
    "<label> x" ... when ``label`` is given; returns the three lines."""
    p = np.asarray(p, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] != np.size(t):
        raise ValueError(f"plot_xyz: p must be (n, 3) with n = {np.size(t)} samples of t, got shape {p.shape}")
    return [ax.plot(t, p[:, j], color=XYZ_COLORS[j], label=None if label is None else f"{label} {name}",
                    **kwargs)[0] for j, name in enumerate("xyz")]


def error_maps(errors: dict, grid, *, plane_axis: int, row_axis: int, col_axis: int, planes=None,
               scale: float = 1e3, vmax: float | None = None, colorbar_label: str = "error (mm)",
               plane_format: str = ".3f", fontsize: int = 8, figsize=None):
    """Heat maps of errors on the planes of a grid: one row per entry of ``errors`` (title ->
    values (n,) at the ``grid`` points (n, 3)), one column per plane ``grid[:, plane_axis] =
    value`` (``planes``; default every value), image rows along ``row_axis`` and columns along
    ``col_axis``. Values are multiplied by ``scale`` (m -> mm); grid points missing from a
    plane are NaN; the colour scale runs from 0 to ``vmax`` (default the 99th percentile of
    all values). Returns the Figure (its images' arrays hold the scaled values)."""
    grid = np.asarray(grid, dtype=float)
    if grid.ndim != 2 or grid.shape[1] != 3:
        raise ValueError(f"error_maps: grid must be (n, 3), got shape {grid.shape}")
    values = {name: np.asarray(e, dtype=float).reshape(-1) for name, e in errors.items()}
    bad = [name for name, e in values.items() if e.size != len(grid)]
    if not values or bad:
        raise ValueError(f"error_maps: each error array must have one value per grid point ({len(grid)}); "
                         f"{'no errors given' if not values else f'wrong size: {bad}'}")
    planes = np.unique(grid[:, plane_axis]) if planes is None else np.asarray(planes, dtype=float)
    rows, cols = np.unique(grid[:, row_axis]), np.unique(grid[:, col_axis])
    if vmax is None:
        vmax = float(np.percentile(np.concatenate(list(values.values())), 99)) * scale
    names = "xyz"
    fig = figure(figsize=figsize or (2.6 * len(planes) + 1, 3.1 * len(values)))
    axes, image = [], None
    for r, (title, e) in enumerate(values.items()):
        for k, value in enumerate(planes):
            ax = fig.add_subplot(len(values), len(planes), r * len(planes) + k + 1)
            sel = np.abs(grid[:, plane_axis] - value) < 1e-9
            img = np.full((len(rows), len(cols)), np.nan)
            img[np.searchsorted(rows, grid[sel, row_axis] - 1e-9),
                np.searchsorted(cols, grid[sel, col_axis] - 1e-9)] = scale * e[sel]
            image = ax.imshow(img, origin="lower", extent=(cols[0], cols[-1], rows[0], rows[-1]), vmin=0,
                              vmax=vmax, cmap="viridis", aspect="equal")
            ax.set_title(f"{title}, {names[plane_axis]} = {value:{plane_format}}", fontsize=fontsize)
            ax.tick_params(labelsize=fontsize - 2)
            if k == 0:
                ax.set_ylabel(f"{names[row_axis]} (m)", fontsize=fontsize)
            if r == len(values) - 1:
                ax.set_xlabel(f"{names[col_axis]} (m)", fontsize=fontsize)
            axes.append(ax)
    fig.colorbar(image, ax=axes, shrink=0.8, label=colorbar_label)
    return fig
