"""The figures of Sec. 3.3 (Figs. 14-17 analogs), from an ExperimentResult's logs and numbers only."""

from __future__ import annotations

import math

import numpy as np

from drake_dmp.experiments.iiwa_switching.config import LEFT, RIGHT, SCENARIO_TITLES, SCENARIOS, SIDES, VARIANTS
from drake_dmp.experiments.iiwa_switching.metrics import pieces, run_log_group
from drake_dmp.plotting import figure, set_equal_3d, shade_intervals

__all__ = ["figure_training", "figure_scenarios_3d", "figure_joints", "figure_baseline", "figure_batch"]

SIDE_COLORS = ("tab:blue", "tab:orange")
VARIANT_STYLE = {"generalized": ("tab:green", "MPG, new movement from where it is pushed (paper)"),
                 "single_restart": ("tab:purple", "single DMP, the original plan restarted"),
                 "single_continue": ("tab:brown", "single DMP, the original plan continued")}


def _finish_3d(ax, c, points, view=(30, -120)):
    """Draws the object's cylinder, sets equal axes around ``points`` (2 cm margin) and the view."""
    points = np.asarray(points).reshape(-1, 3)
    set_equal_3d(ax, np.vstack([points.min(0) - 0.02, points.max(0) + 0.02]))
    ax.view_init(elev=view[0], azim=view[1])
    u = np.linspace(0, 2 * np.pi, 25)
    x, y = c.p_WO[0] + c.object_radius * np.cos(u), c.p_WO[1] + c.object_radius * np.sin(u)
    for dz in (-0.5 * c.object_height, 0.5 * c.object_height):
        ax.plot(x, y, np.full_like(u, c.p_WO[2] + dz), color="k", lw=0.8)
    for k in range(0, 25, 6):
        ax.plot([x[k], x[k]], [y[k], y[k]], c.p_WO[2] + 0.5 * c.object_height * np.array([-1, 1]), color="k", lw=0.8)


def _demos(logs):
    return pieces(logs["demos"], "path"), np.asarray(logs["demos"]["start"]), np.asarray(logs["demos"]["side"])


def figure_training(c, logs: dict):
    """Fig. 14 analog: the demonstrations' grasp-point paths, starts and the grasp point."""
    paths, starts, sides = _demos(logs)
    fig = figure(figsize=(11, 5.5))
    for k, (elev, azim) in enumerate(((25, -60), (89, -90))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        for side in (RIGHT, LEFT):
            index = np.flatnonzero(sides == side)
            for n, i in enumerate(index):
                ax.plot(*paths[i].T, color=SIDE_COLORS[side], lw=0.5, alpha=0.6,
                        label=f"{SIDES[side]} side ({len(index)})" if n == 0 else None)
            ax.scatter(*starts[index].T, s=5, color="tab:green")
        ax.scatter(*c.p_WO, s=25, color="tab:red", label="grasp point")
        _finish_3d(ax, c, np.vstack(paths), (elev, azim))
        if k == 0:
            ax.legend(fontsize=8, loc="upper left")
        else:
            ax.set_zticks([])
            ax.set_zlabel("")
        ax.set_title("(a) perspective" if k == 0 else "(b) from above")
    fig.tight_layout()
    return fig


def _plot_run_3d(ax, c, logs, run: dict, *, reference: dict | None, legend: bool):
    """Pushed (red), each generalized movement (green) with its 3 nearest demonstrations (blue), unpushed (grey)."""
    t, p, p_plan, mode = run["t"], run["p"].T, run["p_plan"].T, run["mode"]
    paths, starts, sides = _demos(logs)
    pts, labels = [p], set()

    def lab(name):
        if legend and name not in labels:
            labels.add(name)
            return name
        return None

    if reference is not None:
        ax.plot(*reference["p"], color="0.75", lw=5.0, alpha=0.7, label=lab("without the push"))
    bounds = np.concatenate(([0], np.flatnonzero(np.diff(mode) != 0) + 1, [len(t)]))
    for k0, k1 in zip(bounds[:-1], bounds[1:]):
        if mode[k0] > 0.5:
            ax.plot(*p[max(0, k0 - 1):k1].T, color="tab:red", lw=2.0, label=lab("pushed (LOW stiffness)"))
            continue
        index = np.flatnonzero(sides == int(run["active"][k0]))
        for i in index[np.argsort(np.linalg.norm(starts[index] - p[k0], axis=1))[:3]]:
            ax.plot(*paths[i].T, color="tab:blue", lw=0.7, alpha=0.7, label=lab("nearby demonstrations"))
            pts.append(paths[i])
        ax.plot(*p_plan[k0:k1].T, color="tab:green", lw=2.0, label=lab("generalized movement"))
    ax.scatter(*p[0], color="k", s=15)
    _finish_3d(ax, c, np.vstack(pts))
    if legend:
        ax.legend(fontsize=7, loc="upper left")


def figure_scenarios_3d(c, logs: dict, numbers: dict):
    """Fig. 15 / 17 analog: every scenario (the paper's scheme) in 3-D."""
    names = [n for n in SCENARIOS if run_log_group(n, "generalized") in logs]
    cols = min(3, len(names))
    rows = int(math.ceil(len(names) / cols))
    fig = figure(figsize=(5.2 * cols, 5.0 * rows))
    reference = logs.get(run_log_group("no_push", "generalized"))
    for i, name in enumerate(names):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        _plot_run_3d(ax, c, logs, logs[run_log_group(name, "generalized")],
                     reference=reference if name != "no_push" else None,
                     legend=i == 0 or (i == 1 and names[0] == "no_push"))
        m = numbers["scenarios"][name]
        t_grasp = m["t_grasp"] if m["t_grasp"] is not None else float("nan")
        ax.set_title(f"({'abcdef'[i]}) {SCENARIO_TITLES[name]}\nprimitive {SIDES[m['start_side']]} -> "
                     f"{SIDES[m['final_active']]}, grasp at {t_grasp:.2f} s", fontsize=9)
    fig.tight_layout()
    return fig


def figure_joints(c, logs: dict, name: str, *, title: str = ""):
    """Fig. 16 analog: joints (measured, desired), the grasp point's y, the external torque estimate with the
    thresholds and the applied force, mode, primitive and gripper; the pushed (LOW) spans shaded."""
    run, switcher = logs[run_log_group(name, "generalized")], logs["switcher"]
    t, low = run["t"], run["mode"] > 0.5
    fig = figure(figsize=(12, 11))
    grid = fig.add_gridspec(6, 2, height_ratios=[1, 1, 1, 1, 1.1, 0.9])
    axes = [fig.add_subplot(grid[j // 2, j % 2]) for j in range(8)] + [fig.add_subplot(grid[k, :]) for k in (4, 5)]
    for j, ax in enumerate(axes[:7]):
        ax.plot(t, np.rad2deg(run["q"][j]), color="tab:red", lw=1.2, label="measured")
        ax.plot(t, np.rad2deg(run["q_desired"][j]), color="tab:green", lw=1.0, ls="--", label="desired (DMP)")
        ax.set_ylabel(f"joint {j + 1} (deg)", fontsize=8)
    axes[0].legend(fontsize=7)
    axes[7].plot(t, 100 * (run["p"][1] - c.p_WO[1]), color="k", lw=1.2)
    axes[7].axhline(0.0, color="0.6", lw=0.8)
    axes[7].set_ylabel("y in O (cm)", fontsize=8)
    ax = axes[8]
    ax.plot(t, run["tau_external_norm"], color="tab:purple", lw=1.2, label="||tau_ext|| estimated (N m)")
    ax.plot(t, run["force_norm"], color="0.4", lw=1.0, ls=":", label="applied push |F| (N)")
    for k, key in enumerate(("threshold_high", "threshold_low")):
        ax.axhline(float(switcher[key]), color="tab:red", lw=0.8, ls="--", label=None if k else "thresholds")
    ax.legend(fontsize=7, ncol=3)
    ax = axes[9]
    ax.step(t, run["mode"], where="post", color="tab:red", label="stiffness mode (1 = LOW)")
    ax.step(t, run["primitive"] + 0.03, where="post", color="tab:blue", label="active primitive (0 right, 1 left)")
    ax.step(t, run["gripper_closed"] - 0.03, where="post", color="k", label="gripper closed")
    ax.set_ylim(-0.2, 1.3)
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=7, ncol=3, loc="center right")
    for ax in axes:
        shade_intervals(ax, t, low, color="tab:red", alpha=0.12)
        ax.tick_params(labelsize=7)
        ax.set_xlim(t[0], t[-1])
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def figure_baseline(c, logs: dict, numbers: dict, *, scenario: str):
    """Generalization against a single DMP: 3-D paths, and y(t) and two joints over time."""
    variants = [v for v in VARIANTS if run_log_group(scenario, v) in logs]
    fig = figure(figsize=(13, 6))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    pts = []
    ref = logs.get(run_log_group("no_push", "generalized"))
    if ref is not None:
        ax.plot(*ref["p"], color="0.75", lw=5.0, alpha=0.7, label="without the push")
        pts.append(ref["p"].T)
    for v in variants:
        run = logs[run_log_group(scenario, v)]
        p = run["p"].T
        ax.plot(*p.T, color=VARIANT_STYLE[v][0], lw=1.6, label=VARIANT_STYLE[v][1])
        ax.plot(*p[run["mode"] > 0.5].T, ".", color="tab:red", ms=1.5)
        pts.append(p)
    _, starts, sides = _demos(logs)
    for side in (RIGHT, LEFT):
        ax.scatter(*starts[sides == side].T, s=2, color=SIDE_COLORS[side], alpha=0.4)
    _finish_3d(ax, c, np.vstack(pts))
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"(a) {SCENARIO_TITLES[scenario]}: grasp-point paths (red dots: pushed)", fontsize=9)
    for k, (key, ylabel) in enumerate((("y", "y in O (cm)"), (0, "joint 1 (deg)"), (4, "joint 5 (deg)"))):
        axk = fig.add_subplot(3, 2, 2 * k + 2)
        for v in variants:
            run = logs[run_log_group(scenario, v)]
            axk.plot(run["t"], 100 * (run["p"][1] - c.p_WO[1]) if key == "y" else np.rad2deg(run["q"][key]),
                     color=VARIANT_STYLE[v][0], lw=1.2)
            tg = numbers["baseline"][scenario][v]["t_grasp"]
            if tg is not None and np.isfinite(tg):
                axk.axvline(tg, color=VARIANT_STYLE[v][0], lw=0.7, ls=":")
        axk.set_ylabel(ylabel, fontsize=8)
        axk.tick_params(labelsize=7)
        if k == 0:
            axk.axhline(0.0, color="0.6", lw=0.8)
            axk.set_title("(b) over time (dotted: grasp)", fontsize=9)
    axk.set_xlabel("t (s)")
    fig.tight_layout()
    return fig


def figure_batch(c, logs: dict):
    """The randomized pushes: the paths (green: grasped) and histograms of the outcomes."""
    group = logs["random"]
    paths = pieces(group, "path")
    grasped, switched = np.asarray(group["grasped"]) > 0.5, np.asarray(group["switched"], dtype=bool)
    fig = figure(figsize=(13, 8))
    ax = fig.add_subplot(2, 3, 1, projection="3d")
    for path, ok in zip(paths, grasped):
        ax.plot(*path.T, lw=0.6, color="tab:green" if ok else "tab:red", alpha=0.7)
    _finish_3d(ax, c, np.vstack(paths) if paths else np.zeros((1, 3)), (30, -60))
    ax.set_title(f"(a) {len(paths)} runs: {int(grasped.sum())} grasped", fontsize=9)
    for k, (key, title, scale) in enumerate((
            ("release_to_grasp_s", "(b) release -> grasp (s)", 1.0),
            ("grasp_error_m", "(c) grasp-position error at closing (mm)", 1e3),
            ("peak_force_estimated_n", "(d) peak interaction force, estimated (N)", 1.0),
            ("push_displacement_m", "(e) displacement by the push (m)", 1.0),
            ("peak_speed_ratio", "(f) peak joint speed / limit", 1.0))):
        ax = fig.add_subplot(2, 3, k + 2)
        values = np.asarray(group[key], dtype=float)
        finite = np.isfinite(values)
        if finite.any():
            ax.hist([scale * values[switched & finite], scale * values[~switched & finite]],
                    bins=min(20, max(5, int(finite.sum()) // 3)), stacked=True, color=["tab:orange", "tab:blue"],
                    label=["primitive switched", "same primitive"])
        ax.set_title(title, fontsize=9)
        ax.tick_params(labelsize=7)
        if k == 0:
            ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
