"""The figure helpers of the experiments: now in :mod:`drake_dmp.plotting` (re-exported)."""
from drake_dmp.plotting import box_edges, draw_box, figure, set_equal_3d  # noqa: F401
__all__ = ["box_edges", "draw_box", "figure", "set_equal_3d"]
