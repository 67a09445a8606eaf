"""The figures of Sec. 3.1 (analogs of the paper's Figs. 1-5), drawn from the numbers and logs
of an :class:`~drake_dmp.experiments._results.ExperimentResult` only (matplotlib ``Figure``
objects, no pyplot state). Each function returns the figure; the captions are in
:mod:`.report`."""

import numpy as np

from drake_dmp.experiments._plotting import draw_box, figure, set_equal_3d
from drake_dmp.experiments.sim_generalization.config import JOINT_NAMES

__all__ = ["COLORS", "LABELS", "training_figure", "goal_error_slices_figure", "goal_error_outside_figure",
           "trajectory_error_figure", "query_time_figure", "loo_figure", "goal_only_figure", "reach"]

COLORS = {"true": "tab:blue", "dmp": "tab:blue", "mpg": "tab:green", "rtg": "tab:red",
          "mpg_all": "tab:olive", "goal_only": "black", "goal_only_mpg_goal": "0.4"}
LABELS = {"dmp": "DMP approximation", "mpg": "MPG", "rtg": "RTG",
          "mpg_all": "MPG, ML over all parameters",
          "goal_only": "goal-only (IK goal)", "goal_only_mpg_goal": "goal-only (MPG goal)"}
STYLES = {"mpg_all": "--"}
# Fig. 2 colour classes (mm): <1 dark blue, 1-2 light blue, 2-3 green, 3-4 yellow, 4-5 rose, >5 red.
ERROR_CLASS_EDGES_MM = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, np.inf)
ERROR_CLASS_COLORS = ("#00008b", "#6fb7ff", "#2ca02c", "#ffd700", "#ff9eb5", "#d62728")


def reach(training_log: dict, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, p, theta) of training reach ``k`` from the concatenated "training" log."""
    a, b = int(training_log["offsets"][k]), int(training_log["offsets"][k + 1])
    return training_log["t"][a:b], training_log["p"][a:b], training_log["theta"][a:b]


def _joint_axes(fig) -> list:
    """The four joint panels (b-e) in the right column of a 4 x 2 layout."""
    axes = []
    for j in range(4):
        ax = fig.add_subplot(4, 2, 2 * j + 2)
        ax.set_ylabel("deg")
        ax.set_title(f"({'bcde'[j]}) {JOINT_NAMES[j]}", fontsize=9)
        if j == 3:
            ax.set_xlabel("t (s)")
        axes.append(ax)
    return axes


def _label(ax, *, xlabel: str, ylabel: str, title: str, log: bool = False, legend: bool = False) -> None:
    """Axis labels and title; a log y axis and a small legend when asked."""
    if log:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    if legend:
        ax.legend(fontsize=8)


def _plot_vs_n(ax, ns, out: dict, kinds, key: str, ylabel: str, title: str) -> None:
    """One curve per kind of ``out[kind][key]`` against N, log scale."""
    for k in kinds:
        ax.plot(ns, out[k][key], STYLES.get(k, "-") + "o", ms=3, color=COLORS[k], label=LABELS[k])
    _label(ax, xlabel="number of basis functions N", ylabel=ylabel, title=title, log=True, legend=True)


def training_figure(log: dict):
    """Fig. 1: the training reaches in Cartesian space (a) and joint space (b-e)."""
    fig = figure(figsize=(13, 6.5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    n = len(log["offsets"]) - 1
    for k in range(n):
        ax.plot(*reach(log, k)[1].T, color=COLORS["true"], lw=0.7)
    ax.scatter(*log["train_queries"].T, color=COLORS["true"], s=8)
    ax.scatter(*log["start"], color="k", s=30, marker="o")
    draw_box(ax, log["box_lo"], log["box_hi"], color="0.6", lw=0.6)
    set_equal_3d(ax, np.vstack([log["train_queries"], log["start"]]))
    ax.set_title("(a) Cartesian paths (frame R)")
    for j, axj in enumerate(_joint_axes(fig)):
        for k in range(n):
            t, _, theta = reach(log, k)
            axj.plot(t, np.rad2deg(theta[:, j]), color=COLORS["true"], lw=0.6)
    fig.tight_layout()
    return fig


def goal_error_slices_figure(out: dict, log: dict, training_log: dict, config: dict):
    """Fig. 2: the goal error on z-planes of the extended test grid."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch, Rectangle
    box_lo, box_hi = np.asarray(config["box_lo"]), np.asarray(config["box_hi"])
    Q_ext, err_ext, reachable = log["Q_ext"], log["err_ext"], np.asarray(log["reachable"], dtype=bool)
    train_queries = training_log["train_queries"]
    cmap = ListedColormap(ERROR_CLASS_COLORS)
    norm = BoundaryNorm([0, 1, 2, 3, 4, 5, 1e9], cmap.N)
    m = config["extension_margin"]
    lo_e, hi_e = box_lo - m, box_hi + m
    xs, ys, zs = (np.unique(np.round(Q_ext[:, i], 9)) for i in range(3))
    E = (1e3 * err_ext).reshape(len(xs), len(ys), len(zs))
    R = reachable.reshape(len(xs), len(ys), len(zs))
    z_show = list(range(len(zs)))
    ncol = min(7, len(z_show))
    nrow = int(np.ceil(len(z_show) / ncol))
    aspect = (hi_e[0] - lo_e[0]) / (hi_e[1] - lo_e[1])
    fig = figure(figsize=(2.4 * ncol, (2.4 * aspect + 0.55) * nrow + 0.5), layout="constrained")
    step = config["test_spacing"]
    for i, k in enumerate(z_show):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        img = np.ma.masked_where(~R[:, :, k], E[:, :, k])
        ax.pcolormesh(np.append(ys - step / 2, ys[-1] + step / 2), np.append(xs - step / 2, xs[-1] + step / 2),
                      img, cmap=cmap, norm=norm, shading="flat")
        ax.set_facecolor("0.85")
        inside_z = box_lo[2] - 1e-9 <= zs[k] <= box_hi[2] + 1e-9
        ax.add_patch(Rectangle((box_lo[1], box_lo[0]), box_hi[1] - box_lo[1], box_hi[0] - box_lo[0], fill=False,
                               ec="k" if inside_z else "0.5", lw=1.2, ls="-" if inside_z else "--"))
        tq = train_queries[np.abs(train_queries[:, 2] - zs[k]) < 1e-9]
        if len(tq):
            ax.plot(tq[:, 1], tq[:, 0], "w.", ms=3)
        ax.set_title(f"z = {zs[k]:.2f} m" + (" (training plane)" if len(tq) else ""), fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlim(lo_e[1] - step / 2, hi_e[1] + step / 2)
        ax.set_ylim(lo_e[0] - step / 2, hi_e[0] + step / 2)
        ax.tick_params(labelsize=7)
        if i % ncol == 0:
            ax.set_ylabel("x (m)", fontsize=8)
        if i >= (nrow - 1) * ncol:
            ax.set_xlabel("y (m)", fontsize=8)
    labels = ["< 1 mm", "1-2 mm", "2-3 mm", "3-4 mm", "4-5 mm", "> 5 mm"]
    handles = [Patch(color=col, label=lab) for col, lab in zip(ERROR_CLASS_COLORS, labels)]
    handles.append(Patch(color="0.85", label="out of reach"))
    fig.legend(handles=handles, loc="outside lower center", ncol=7, fontsize=9, frameon=False)
    return fig


def goal_error_outside_figure(out: dict, log: dict):
    """Goal error (a) and GPR predictive std (b) against the distance outside the box."""
    err_ext, std_ext, outside = log["err_ext"], log["std_ext"], log["outside"]
    sel = np.asarray(log["reachable"], dtype=bool)
    bins = out["outside"]["bins"]
    fig = figure(figsize=(11, 4))
    ax1 = fig.add_subplot(1, 2, 1)
    d_cm = 100 * outside[sel]
    jitter = 0.15 * (np.random.default_rng(0).random(sel.sum()) - 0.5)  # drawing only
    ax1.scatter(d_cm + jitter, 1e3 * err_ext[sel], s=3, alpha=0.3, color="tab:blue", label="queries")
    bx = [100 * (0.5 * (b["from_m"] + b["to_m"]) if b["to_m"] > 1e-9 else 0.0) for b in bins]
    ax1.plot(bx, [b["mean_error_mm"] for b in bins], "k-o", label="mean per bin")
    _label(ax1, xlabel="distance outside the training box (cm)", ylabel="goal error (mm)", title="(a) goal error",
           log=True, legend=True)
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.scatter(d_cm + jitter, std_ext[sel], s=3, alpha=0.3, color="tab:orange")
    ax2.plot(bx, [b["mean_std"] for b in bins], "k-o")
    _label(ax2, xlabel="distance outside the training box (cm)", ylabel="sqrt(normalized predictive variance)",
           title="(b) GPR predictive std")
    fig.tight_layout()
    return fig


def trajectory_error_figure(out: dict, kinds, training_log: dict, compare_n: int):
    """Fig. 3a, c, d: the queries and the trajectory errors vs N."""
    fig = figure(figsize=(16, 4.8))
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    ax.scatter(*training_log["train_queries"].T, color="tab:blue", s=14, label="training queries")
    ax.scatter(*training_log["test_queries"].T, color="tab:red", s=14, label="test queries")
    draw_box(ax, training_log["box_lo"], training_log["box_hi"], color="0.6", lw=0.6)
    set_equal_3d(ax, training_log["train_queries"])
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
    ns = out["n_basis"]
    fig = figure(figsize=(6, 4))
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(ns, 1e3 * np.asarray(out["mpg_s"]), "-o", ms=3, color=COLORS["mpg"], label="MPG")
    if "rtg_s" in out:
        ax.plot(ns, 1e3 * np.asarray(out["rtg_s"]), "-o", ms=3, color=COLORS["rtg"], label="RTG")
    _label(ax, xlabel="number of basis functions N", ylabel="query time (ms)", title="(b) computation time per query",
           log=True, legend=True)
    fig.tight_layout()
    return fig


def loo_figure(out: dict, kinds, methods):
    """Fig. 5: leave-one-out scores vs N and the time per left-out example."""
    ns = out["n_basis"]
    fig = figure(figsize=(12, 8))
    for pos, key, unit, title in ((1, "cartesian_mm", "mm", "(a) Cartesian LOO score"),
                                  (2, "joint_rad", "rad", "(b) joint-space LOO score")):
        _plot_vs_n(fig.add_subplot(2, 2, pos), ns, out, kinds, key, f"score ({unit})", title)
    ax = fig.add_subplot(2, 2, 3)
    for m in [m for m in methods if out[m]["generalization_s_per_example"]]:
        ax.plot(ns, 1e3 * np.asarray(out[m]["generalization_s_per_example"]), "-o", ms=3, color=COLORS[m],
                label=LABELS[m])
    _label(ax, xlabel="number of basis functions N", ylabel="time per left-out example (ms)",
           title="(c) generalization time in leave-one-out", log=True, legend=True)
    ax = fig.add_subplot(2, 2, 4)
    ax.plot(ns, 1e6 * np.asarray(out["mpg"]["generalization_s_per_example"]), "-o", ms=3, color=COLORS["mpg"])
    _label(ax, xlabel="number of basis functions N", ylabel="time per left-out example (us)",
           title="(d) MPG alone (closed-form GPR leave-one-out)")
    fig.tight_layout()
    return fig


def goal_only_figure(log: dict, training_log: dict) -> tuple[object, int]:
    """Fig. 4: true, MPG, RTG and goal-only paths of the logged queries; returns (figure, number
    of queries shown)."""
    series = [("true", "true reach"), ("mpg", "MPG"), ("rtg", "RTG"), ("goal_only", "goal only")]
    n_shown = sum(1 for name in log if name.endswith("_target"))
    fig = figure(figsize=(13, 6.5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    box_lo, box_hi = training_log["box_lo"], training_log["box_hi"]
    pts = [training_log["start"]]
    for i in range(n_shown):
        for k, name in series:
            if f"q{i}_{k}_p" in log:
                ax.plot(*log[f"q{i}_{k}_p"].T, color=COLORS[k], lw=1.2 if k != "true" else 2.0,
                        ls="-" if k != "goal_only" else "--", label=name if i == 0 else None)
        target = log[f"q{i}_target"]
        ax.scatter(*target, color="k", s=12)
        pts.append(target)
    draw_box(ax, box_lo, box_hi, color="0.7", lw=0.5)
    set_equal_3d(ax, np.vstack(pts + [box_lo, box_hi]))
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(f"(a) {n_shown} test queries (frame R)")
    for j, axj in enumerate(_joint_axes(fig)):
        for i in range(n_shown):
            for k, _ in series:
                if f"q{i}_{k}_t" in log:
                    axj.plot(log[f"q{i}_{k}_t"], np.rad2deg(log[f"q{i}_{k}_y"][:, j]), color=COLORS[k],
                             lw=1.0 if k != "true" else 1.8, ls="-" if k != "goal_only" else "--")
    fig.tight_layout()
    return fig, n_shown
