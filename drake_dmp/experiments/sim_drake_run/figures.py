"""The figures of the Drake run of Sec. 3.1, from the result's numbers and logs only."""

import numpy as np

from drake_dmp.experiments._plotting import draw_box, figure, set_equal_3d
from drake_dmp.experiments.sim_generalization.config import JOINT_NAMES

__all__ = ["QUERY_COLORS", "joints_figure", "hand_paths_figure", "errors_figure"]

QUERY_COLORS = ("tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:cyan",
                "tab:olive", "tab:gray")


def _v(values, digits: int) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in np.ravel(values)) + ")"


def _colors(n: int) -> list[str]:
    return [QUERY_COLORS[k % len(QUERY_COLORS)] for k in range(n)]


def joints_figure(runs: list[dict]):
    """Measured vs desired vs true joints (a, c, e, g) and the tracking error (b, d, f, h);
    ``runs`` are the "query_k" log groups."""
    colors = _colors(len(runs))
    fig = figure(figsize=(13, 9))
    for j in range(4):
        ax = fig.add_subplot(4, 2, 2 * j + 1)
        axe = fig.add_subplot(4, 2, 2 * j + 2)
        for k, r in enumerate(runs):
            ax.plot(r["reach_t"], np.rad2deg(r["reach_theta"][:, j]), color="tab:blue", lw=2.5, alpha=0.35,
                    label="true reach (IK)" if k == 0 else None)
            ax.plot(r["t"], np.rad2deg(r["q_desired"][:, j]), "--", color="k", lw=1.0,
                    label="DMP desired" if k == 0 else None)
            ax.plot(r["t"], np.rad2deg(r["q"][:, j]), color=colors[k], lw=1.0, label=f"measured, query {k + 1}")
            axe.plot(r["t"], 1e3 * (r["q"][:, j] - r["q_desired"][:, j]), color=colors[k], lw=1.0)
        ax.set_ylabel("deg")
        ax.set_title(f"({'aceg'[j]}) {JOINT_NAMES[j]}", fontsize=9)
        axe.set_ylabel("mrad")
        axe.set_title(f"({'bdfh'[j]}) tracking error q - q_d", fontsize=9)
        if j == 0:
            ax.legend(fontsize=7, ncol=2)
        if j == 3:
            ax.set_xlabel("t (s)")
            axe.set_xlabel("t (s)")
    fig.tight_layout()
    return fig


def hand_paths_figure(runs: list[dict], scene: dict):
    """Hand paths in 3-D against the true paths (a), tracking error (b), distance to the true
    path at equal times (c)."""
    colors = _colors(len(runs))
    fig = figure(figsize=(13, 6))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    pts = [scene["start"], scene["box_lo"], scene["box_hi"]]
    for k, r in enumerate(runs):
        ax.plot(*r["reach_p"].T, color="tab:blue", lw=2.5, alpha=0.5,
                label="true minimum-jerk path" if k == 0 else None)
        ax.plot(*r["p"].T, color=colors[k], lw=1.2, label=f"measured hand, query {k + 1}")
        ax.scatter(*r["query"], color="k", marker="x", s=30)
        pts.append(r["query"])
    ax.scatter(*scene["start"], color="k", s=20)
    draw_box(ax, scene["box_lo"], scene["box_hi"], color="0.7", lw=0.5)
    set_equal_3d(ax, np.vstack(pts))
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("(a) hand paths (frame R); x = queries")
    ax2 = fig.add_subplot(2, 2, 2)
    ax3 = fig.add_subplot(2, 2, 4)
    for k, r in enumerate(runs):
        ax2.plot(r["t"], 1e3 * np.linalg.norm(r["p"] - r["p_desired"], axis=1), color=colors[k], lw=1.0)
        ax3.plot(r["t"], 1e3 * np.linalg.norm(r["p"] - r["p_true"], axis=1), color=colors[k], lw=1.0)
        ax3.axvline(float(r["tau"]), color=colors[k], lw=0.5, ls=":")
    ax2.set_ylabel("mm")
    ax2.set_title("(b) hand tracking error |p(q) - p(q_d)|", fontsize=9)
    ax3.set_ylabel("mm")
    ax3.set_xlabel("t (s)")
    ax3.set_title("(c) measured hand vs true minimum-jerk path at equal times (dotted: tau)", fontsize=9)
    fig.tight_layout()
    return fig


def errors_figure(per: list[dict]):
    """Per-query Cartesian errors (log scale); ``per`` are the numbers' "queries"."""
    kinds = (("hand_tracking_max_mm", "hand tracking max"), ("path_error_vs_true_max_mm", "vs true path, max"),
             ("final_error_vs_query_mm", "final vs query"), ("goal_error_mm", "goal error |p(g) - q|"),
             ("final_error_vs_dmp_final_mm", "final vs DMP final"))
    fig = figure(figsize=(10, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    width = 0.8 / len(kinds)
    x = np.arange(len(per))
    for i, (key, name) in enumerate(kinds):
        values = [max(p[key], 1e-9) for p in per]
        ax.bar(x + (i - 0.5 * (len(kinds) - 1)) * width, values, width, label=name)
    ax.set_yscale("log")
    ax.set_xticks(x)
    ax.set_xticklabels([f"query {k + 1}\n{_v(p['query_R'], 2)}" for k, p in enumerate(per)], fontsize=8)
    ax.set_ylabel("mm")
    ax.legend(fontsize=8)
    ax.set_title("Drake run: Cartesian errors per query")
    fig.tight_layout()
    return fig
