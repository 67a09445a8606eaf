"""Figure helpers shared by the experiments (matplotlib ``Figure`` objects, no pyplot state)."""

import numpy as np

__all__ = ["box_edges", "draw_box", "figure", "set_equal_3d"]


def figure(**kwargs):
    """A matplotlib Figure not registered with pyplot (safe in workers and tests)."""
    from matplotlib.figure import Figure
    return Figure(**kwargs)


def box_edges(lo, hi) -> np.ndarray:
    """The 12 edges of the axis-aligned box [lo, hi] as segments (12, 2, 3)."""
    corners = np.array([[lo[0] if i & 1 == 0 else hi[0], lo[1] if i & 2 == 0 else hi[1],
                         lo[2] if i & 4 == 0 else hi[2]] for i in range(8)])
    return np.array([(corners[i], corners[i | b]) for i in range(8) for b in (1, 2, 4) if i | b != i])


def draw_box(ax, lo, hi, **kwargs) -> None:
    """Draws the edges of the box [lo, hi] on a 3-D axis."""
    for a, b in box_edges(lo, hi):
        ax.plot(*np.stack([a, b]).T, **kwargs)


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
