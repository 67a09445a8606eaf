"""The figures of Sec. 3.1 (analogs of the paper's Figs. 1-5) from a result's numbers and logs
only (matplotlib ``Figure`` objects, no pyplot state); the captions are in :mod:`.report`."""

import numpy as np

from drake_dmp.experiments.sim_generalization.config import JOINT_NAMES
from drake_dmp.plotting import draw_box, draw_rect, figure, plot_paths_3d, set_equal_3d

__all__ = ["COLORS", "LABELS", "training_figure", "goal_error_slices_figure", "goal_error_outside_figure",
           "trajectory_error_figure", "query_time_figure", "loo_figure", "goal_only_figure", "reach"]

COLORS = {"true": "tab:blue", "dmp": "tab:blue", "mpg": "tab:green", "rtg": "tab:red", "mpg_all": "tab:olive",
          "goal_only": "black", "goal_only_mpg_goal": "0.4"}
LABELS = {"dmp": "DMP approximation", "mpg": "MPG", "rtg": "RTG", "mpg_all": "MPG, ML over all parameters",
          "goal_only": "goal-only (IK goal)", "goal_only_mpg_goal": "goal-only (MPG goal)"}
#: Fig. 2 colour classes: < 1, 1-2, 2-3, 3-4, 4-5, > 5 mm.
ERROR_CLASS_COLORS = ("#00008b", "#6fb7ff", "#2ca02c", "#ffd700", "#ff9eb5", "#d62728")
_N = "number of basis functions N"


def reach(training_log: dict, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, p, theta) of training reach ``k`` from the concatenated "training" log."""
    a, b = int(training_log["offsets"][k]), int(training_log["offsets"][k + 1])
    return training_log["t"][a:b], training_log["p"][a:b], training_log["theta"][a:b]


def _joint_axes(fig) -> list:
    """The four joint panels (b-e) in the right column of a 4 x 2 layout."""
    axes = [fig.add_subplot(4, 2, 2 * j + 2) for j in range(4)]
    for j, ax in enumerate(axes):
        ax.set(ylabel="deg", xlabel="t (s)" if j == 3 else None)
        ax.set_title(f"({'bcde'[j]}) {JOINT_NAMES[j]}", fontsize=9)
    return axes


def _axis(ax, *, xlabel: str, ylabel: str, title: str, log: bool = False, legend: bool = False) -> None:
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title, yscale="log" if log else "linear")
    if legend:
        ax.legend(fontsize=8)


def _plot_vs_n(ax, ns, out: dict, kinds, key: str, ylabel: str, title: str) -> None:
    for k in kinds:
        ax.plot(ns, out[k][key], ("--" if k == "mpg_all" else "-") + "o", ms=3, color=COLORS[k], label=LABELS[k])
    _axis(ax, xlabel=_N, ylabel=ylabel, title=title, log=True, legend=True)


def training_figure(log: dict):
    """Fig. 1: the training reaches in Cartesian space (a) and joint space (b-e)."""
    fig = figure(figsize=(13, 6.5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    n = len(log["offsets"]) - 1
    plot_paths_3d(ax, [reach(log, k)[1] for k in range(n)], boxes=[(log["box_lo"], log["box_hi"])],
                  around=np.vstack([log["train_queries"], log["start"]]), color=COLORS["true"], lw=0.7)
    ax.scatter(*log["train_queries"].T, color=COLORS["true"], s=8)
    ax.scatter(*log["start"], color="k", s=30)
    ax.set_title("(a) Cartesian paths (frame R)")
    for j, axj in enumerate(_joint_axes(fig)):
        for k in range(n):
            t, _, theta = reach(log, k)
            axj.plot(t, np.rad2deg(theta[:, j]), color=COLORS["true"], lw=0.6)
    fig.tight_layout()
    return fig


def goal_error_slices_figure(log: dict, training_log: dict, config: dict):
    """Fig. 2: the goal error on the z-planes of the extended test grid (grey: out of reach)."""
    from matplotlib.colors import BoundaryNorm, ListedColormap  # optional: the plots extra
    from matplotlib.patches import Patch  # optional: the plots extra
    lo, hi, m, step = np.asarray(config["box_lo"]), np.asarray(config["box_hi"]), config["extension_margin"], \
        config["test_spacing"]
    Q, tq = log["Q_ext"], training_log["train_queries"]
    xs, ys, zs = (np.unique(np.round(Q[:, i], 9)) for i in range(3))
    E = (1e3 * log["err_ext"]).reshape(len(xs), len(ys), len(zs))
    E = np.ma.masked_where(~np.asarray(log["reachable"], dtype=bool).reshape(E.shape), E)
    cmap = ListedColormap(ERROR_CLASS_COLORS)
    ncol = min(7, len(zs))
    nrow = int(np.ceil(len(zs) / ncol))
    aspect = (hi[0] - lo[0] + 2 * m) / (hi[1] - lo[1] + 2 * m)
    fig = figure(figsize=(2.4 * ncol, (2.4 * aspect + 0.55) * nrow + 0.5), layout="constrained")
    for k, z in enumerate(zs):
        ax = fig.add_subplot(nrow, ncol, k + 1, facecolor="0.85")
        ax.pcolormesh(np.append(ys, ys[-1] + step) - step / 2, np.append(xs, xs[-1] + step) - step / 2, E[:, :, k],
                      cmap=cmap, norm=BoundaryNorm([0, 1, 2, 3, 4, 5, 1e9], cmap.N), shading="flat")
        cuts = lo[2] - 1e-9 <= z <= hi[2] + 1e-9
        draw_rect(ax, lo, hi, axes=(1, 0), color="k" if cuts else "0.5", lw=1.2, ls="-" if cuts else "--")
        in_plane = tq[np.abs(tq[:, 2] - z) < 1e-9]
        ax.plot(in_plane[:, 1], in_plane[:, 0], "w.", ms=3)
        ax.set_title(f"z = {z:.2f} m" + (" (training plane)" if len(in_plane) else ""), fontsize=8)
        ax.set(aspect="equal", xlim=(lo[1] - m - step / 2, hi[1] + m + step / 2),
               ylim=(lo[0] - m - step / 2, hi[0] + m + step / 2))
        ax.tick_params(labelsize=7)
        ax.set_ylabel("x (m)" if k % ncol == 0 else "", fontsize=8)
        ax.set_xlabel("y (m)" if k >= (nrow - 1) * ncol else "", fontsize=8)
    labels = ["< 1 mm", "1-2 mm", "2-3 mm", "3-4 mm", "4-5 mm", "> 5 mm", "out of reach"]
    fig.legend(handles=[Patch(color=c, label=s) for c, s in zip(ERROR_CLASS_COLORS + ("0.85",), labels)],
               loc="outside lower center", ncol=7, fontsize=9, frameon=False)
    return fig


def goal_error_outside_figure(out: dict, log: dict):
    """Goal error (a) and GPR predictive std (b) against the distance outside the box."""
    sel = np.asarray(log["reachable"], dtype=bool)
    bins = out["outside"]["bins"]
    d_cm = 100 * log["outside"][sel] + 0.15 * (np.random.default_rng(0).random(sel.sum()) - 0.5)  # jitter: drawing only
    bx = [100 * (0.5 * (b["from_m"] + b["to_m"]) if b["to_m"] > 1e-9 else 0.0) for b in bins]
    fig = figure(figsize=(11, 4))
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    ax1.scatter(d_cm, 1e3 * log["err_ext"][sel], s=3, alpha=0.3, color="tab:blue", label="queries")
    ax1.plot(bx, [b["mean_error_mm"] for b in bins], "k-o", label="mean per bin")
    ax2.scatter(d_cm, log["std_ext"][sel], s=3, alpha=0.3, color="tab:orange")
    ax2.plot(bx, [b["mean_std"] for b in bins], "k-o")
    xlabel = "distance outside the training box (cm)"
    _axis(ax1, xlabel=xlabel, ylabel="goal error (mm)", title="(a) goal error", log=True, legend=True)
    _axis(ax2, xlabel=xlabel, ylabel="sqrt(normalized predictive variance)", title="(b) GPR predictive std")
    fig.tight_layout()
    return fig


def trajectory_error_figure(out: dict, kinds, training_log: dict, compare_n: int):
    """Fig. 3a, c, d: the queries and the trajectory errors vs N."""
    fig = figure(figsize=(16, 4.8))
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    draw_box(ax, training_log["box_lo"], training_log["box_hi"], color="0.6", lw=0.6)
    set_equal_3d(ax, training_log["train_queries"])
    ax.scatter(*training_log["train_queries"].T, color="tab:blue", s=14, label="training queries")
    ax.scatter(*training_log["test_queries"].T, color="tab:red", s=14, label="test queries")
    ax.set_title("(a) training (blue) and test (red) queries")
    for pos, key, unit, title in ((2, "cartesian_mm", "mm", "(c) Cartesian error"),
                                  (3, "joint_rad", "rad", "(d) joint-space error")):
        axe = fig.add_subplot(1, 3, pos)
        _plot_vs_n(axe, out["n_basis"], out, kinds, key, f"error ({unit})", title)
        axe.axvline(compare_n, color="0.7", ls=":", lw=1)
    fig.tight_layout()
    return fig


def query_time_figure(out: dict):
    """Fig. 3b: time to generalize one query vs N."""
    fig = figure(figsize=(6, 4))
    ax = fig.add_subplot(1, 1, 1)
    for k in ("mpg", "rtg"):
        if f"{k}_s" in out:
            ax.plot(out["n_basis"], 1e3 * np.asarray(out[f"{k}_s"]), "-o", ms=3, color=COLORS[k], label=LABELS[k])
    _axis(ax, xlabel=_N, ylabel="query time (ms)", title="(b) computation time per query", log=True, legend=True)
    fig.tight_layout()
    return fig


def loo_figure(out: dict, kinds, methods):
    """Fig. 5: leave-one-out scores vs N and the time per left-out example."""
    ns = out["n_basis"]
    fig = figure(figsize=(12, 8))
    for pos, key, unit, title in ((1, "cartesian_mm", "mm", "(a) Cartesian LOO score"),
                                  (2, "joint_rad", "rad", "(b) joint-space LOO score")):
        _plot_vs_n(fig.add_subplot(2, 2, pos), ns, out, kinds, key, f"score ({unit})", title)
    for pos, scale, unit, shown, title in (
            (3, 1e3, "ms", [m for m in methods if out[m]["generalization_s_per_example"]],
             "(c) generalization time in leave-one-out"), (4, 1e6, "us", ["mpg"], "(d) MPG alone (closed-form GPR LOO)")):
        ax = fig.add_subplot(2, 2, pos)
        for m in shown:
            ax.plot(ns, scale * np.asarray(out[m]["generalization_s_per_example"]), "-o", ms=3, color=COLORS[m],
                    label=LABELS[m])
        _axis(ax, xlabel=_N, ylabel=f"time per left-out example ({unit})", title=title, log=True, legend=pos == 3)
    fig.tight_layout()
    return fig


def goal_only_figure(log: dict, training_log: dict):
    """Fig. 4: true, MPG, RTG and goal-only paths (a) and joints (b-e) of the logged queries."""
    series = {"true": "true reach", "mpg": "MPG", "rtg": "RTG", "goal_only": "goal only"}
    n_shown = sum(1 for name in log if name.endswith("_target"))
    style = {k: dict(color=COLORS[k], ls="--" if k == "goal_only" else "-") for k in series}
    fig = figure(figsize=(13, 6.5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    box = (training_log["box_lo"], training_log["box_hi"])
    targets = np.array([log[f"q{i}_target"] for i in range(n_shown)])
    for k, name in series.items():
        paths = [log[f"q{i}_{k}_p"] for i in range(n_shown) if f"q{i}_{k}_p" in log]
        if paths:
            plot_paths_3d(ax, paths, label=name, lw=2.0 if k == "true" else 1.2, **style[k])
    draw_box(ax, *box, color="0.7", lw=0.5)
    set_equal_3d(ax, np.vstack([training_log["start"], targets, *box]))
    ax.scatter(*targets.T, color="k", s=12)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(f"(a) {n_shown} test queries (frame R)")
    for j, axj in enumerate(_joint_axes(fig)):
        for i in range(n_shown):
            for k in [k for k in series if f"q{i}_{k}_t" in log]:
                axj.plot(log[f"q{i}_{k}_t"], np.rad2deg(log[f"q{i}_{k}_y"][:, j]), lw=1.8 if k == "true" else 1.0,
                         **style[k])
    fig.tight_layout()
    return fig
