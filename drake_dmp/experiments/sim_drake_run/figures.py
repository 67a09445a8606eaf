"""The figures of the Drake run of Sec. 3.1, from the result's numbers and logs only."""

import numpy as np

from drake_dmp.experiments.sim_generalization.config import JOINT_NAMES
from drake_dmp.plotting import figure, plot_paths_3d

__all__ = ["QUERY_COLORS", "joints_figure", "hand_paths_figure", "errors_figure", "vector_text"]

QUERY_COLORS = ("tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:cyan", "tab:olive", "tab:gray")


def vector_text(values, digits: int = 3) -> str:
    """``values`` as "(a, b, c)" with ``digits`` decimals."""
    return "(" + ", ".join(f"{v:.{digits}f}" for v in np.ravel(values)) + ")"


def joints_figure(runs: list[dict]):
    """Measured vs desired vs true joints (a, c, e, g) and the tracking error (b, d, f, h);
    ``runs`` are the "query_k" log groups."""
    fig = figure(figsize=(13, 9))
    for j in range(4):
        ax, axe = fig.add_subplot(4, 2, 2 * j + 1), fig.add_subplot(4, 2, 2 * j + 2)
        for k, r in enumerate(runs):
            first, color = k == 0, QUERY_COLORS[k % len(QUERY_COLORS)]
            ax.plot(r["reach_t"], np.rad2deg(r["reach_theta"][:, j]), color="tab:blue", lw=2.5, alpha=0.35,
                    label="true reach (IK)" if first else None)
            ax.plot(r["t"], np.rad2deg(r["q_desired"][:, j]), "--k", lw=1.0, label="DMP desired" if first else None)
            ax.plot(r["t"], np.rad2deg(r["q"][:, j]), color=color, lw=1.0, label=f"measured, query {k + 1}")
            axe.plot(r["t"], 1e3 * (r["q"][:, j] - r["q_desired"][:, j]), color=color, lw=1.0)
        ax.set(ylabel="deg", xlabel="t (s)" if j == 3 else None, title=f"({'aceg'[j]}) {JOINT_NAMES[j]}")
        axe.set(ylabel="mrad", xlabel="t (s)" if j == 3 else None, title=f"({'bdfh'[j]}) tracking error q - q_d")
    fig.axes[0].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def hand_paths_figure(runs: list[dict], scene: dict):
    """Hand paths in 3-D against the true paths (a), tracking error (b), distance to the true
    path at equal times (c)."""
    fig = figure(figsize=(13, 6))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    queries = np.array([r["query"] for r in runs])
    plot_paths_3d(ax, [r["reach_p"] for r in runs], boxes=[(scene["box_lo"], scene["box_hi"])], color="tab:blue",
                  lw=2.5, alpha=0.5, label="true minimum-jerk path", box_style={"color": "0.7", "lw": 0.5},
                  around=np.vstack([scene["start"], scene["box_lo"], scene["box_hi"], queries]))
    ax2, ax3 = fig.add_subplot(2, 2, 2), fig.add_subplot(2, 2, 4)
    for k, r in enumerate(runs):
        color = QUERY_COLORS[k % len(QUERY_COLORS)]
        ax.plot(*r["p"].T, color=color, lw=1.2, label=f"measured hand, query {k + 1}")
        ax2.plot(r["t"], 1e3 * np.linalg.norm(r["p"] - r["p_desired"], axis=1), color=color, lw=1.0)
        ax3.plot(r["t"], 1e3 * np.linalg.norm(r["p"] - r["p_true"], axis=1), color=color, lw=1.0)
        ax3.axvline(float(r["tau"]), color=color, lw=0.5, ls=":")
    ax.scatter(*queries.T, color="k", marker="x", s=30)
    ax.scatter(*scene["start"], color="k", s=20)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("(a) hand paths (frame R); x = queries")
    ax2.set(ylabel="mm", title="(b) hand tracking error |p(q) - p(q_d)|")
    ax3.set(ylabel="mm", xlabel="t (s)", title="(c) measured hand vs true path at equal times (dotted: tau)")
    fig.tight_layout()
    return fig


def errors_figure(per: list[dict]):
    """Per-query Cartesian errors (log scale); ``per`` are the numbers' "queries"."""
    kinds = {"hand_tracking_max_mm": "hand tracking max", "path_error_vs_true_max_mm": "vs true path, max",
             "final_error_vs_query_mm": "final vs query", "goal_error_mm": "goal error |p(g) - q|",
             "final_error_vs_dmp_final_mm": "final vs DMP final"}
    fig = figure(figsize=(10, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    width, x = 0.8 / len(kinds), np.arange(len(per))
    for i, (key, name) in enumerate(kinds.items()):
        ax.bar(x + (i - 0.5 * (len(kinds) - 1)) * width, [max(p[key], 1e-9) for p in per], width, label=name)
    ax.set(yscale="log", ylabel="mm", title="Drake run: Cartesian errors per query", xticks=x)
    ax.set_xticklabels([f"query {k + 1}\n{vector_text(p['query_R'], 2)}" for k, p in enumerate(per)], fontsize=8)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
