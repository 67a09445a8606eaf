"""The figures of Sec. 3.3 (analogs of the paper's Figs. 14-17), drawn from an
ExperimentResult's logs and numbers only (matplotlib Figure objects, no pyplot state)."""

from __future__ import annotations

import math

import numpy as np

from drake_dmp.experiments._plotting import figure as _figure, set_equal_3d
from drake_dmp.experiments.iiwa_switching.config import (LEFT, RIGHT, SCENARIO_TITLES, SCENARIOS, SIDES,
                                                         VARIANTS, IiwaSwitchingConfig)
from drake_dmp.experiments.iiwa_switching.metrics import pieces, run_log_group

__all__ = ["figure_training", "figure_scenarios_3d", "figure_joints", "figure_baseline", "figure_batch"]

SIDE_COLORS = ("tab:blue", "tab:orange")
JOINT_NAMES = tuple(f"joint {i}" for i in range(1, 8))


def _equal_3d(ax, points):
    """Equal axes around ``points`` with a 2 cm margin."""
    points = np.asarray(points).reshape(-1, 3)
    set_equal_3d(ax, np.vstack([points.min(0) - 0.02, points.max(0) + 0.02]))


def _draw_object(ax, config: IiwaSwitchingConfig, **kwargs):
    p_WO = np.asarray(config.p_WO)
    u = np.linspace(0, 2 * np.pi, 25)
    x = p_WO[0] + config.object_radius * np.cos(u)
    y = p_WO[1] + config.object_radius * np.sin(u)
    for dz in (-0.5 * config.object_height, 0.5 * config.object_height):
        ax.plot(x, y, np.full_like(u, p_WO[2] + dz), color="k", lw=0.8, **kwargs)
    for k in range(0, 25, 6):
        ax.plot([x[k], x[k]], [y[k], y[k]], p_WO[2] + 0.5 * config.object_height * np.array([-1, 1]),
                color="k", lw=0.8, **kwargs)


def _segments(t, mode):
    """[(k0, k1, mode)] contiguous index ranges of equal mode (k1 exclusive)."""
    edges = np.flatnonzero(np.diff(mode) != 0) + 1
    bounds = np.concatenate(([0], edges, [len(t)]))
    return [(int(a), int(b), float(mode[a])) for a, b in zip(bounds[:-1], bounds[1:])]


def _demo_paths(logs) -> tuple[list, np.ndarray, np.ndarray]:
    demos = logs["demos"]
    return pieces(demos, "path"), np.asarray(demos["start"]), np.asarray(demos["side"])


def figure_training(config: IiwaSwitchingConfig, logs: dict):
    """Fig. 14 analog: the demonstrations' grasp-point paths, starts and ends."""
    paths, starts, sides = _demo_paths(logs)
    fig = _figure(figsize=(11, 5.5))
    for k, (elev, azim) in enumerate(((25, -60), (89, -90))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        for side in (RIGHT, LEFT):
            index = np.flatnonzero(sides == side)
            for n, i in enumerate(index):
                ax.plot(*paths[i].T, color=SIDE_COLORS[side], lw=0.5, alpha=0.6,
                        label=f"{SIDES[side]} side ({len(index)})" if n == 0 else None)
            ax.scatter(*starts[index].T, s=5, color="tab:green")
        ax.scatter(*config.p_WO, s=25, color="tab:red", label="grasp point")
        _draw_object(ax, config)
        _equal_3d(ax, np.vstack(paths))
        ax.view_init(elev=elev, azim=azim)
        if k == 0:
            ax.legend(fontsize=8, loc="upper left")
        else:
            ax.set_zticks([])
            ax.set_zlabel("")
        ax.set_title("(a) perspective" if k == 0 else "(b) from above")
    fig.tight_layout()
    return fig


def _nearest_demos(logs, side: int, point, k: int = 3) -> list:
    paths, starts, sides = _demo_paths(logs)
    index = np.flatnonzero(sides == side)
    d = np.linalg.norm(starts[index] - point, axis=1)
    return [paths[index[i]] for i in np.argsort(d)[:k]]


def _plot_run_3d(ax, config, logs, run: dict, *, reference: dict | None = None, legend: bool = True):
    t, p, p_plan = run["t"], run["p"].T, run["p_plan"].T
    mode, active = run["mode"], run["active"]
    pts = [p]
    labels = set()

    def lab(name):
        if not legend or name in labels:
            return None
        labels.add(name)
        return name

    if reference is not None:
        ax.plot(*reference["p"], color="0.75", lw=5.0, alpha=0.7, label=lab("without the push"))
    for k0, k1, m in _segments(t, mode):
        if m > 0.5:
            ax.plot(*p[max(0, k0 - 1):k1].T, color="tab:red", lw=2.0, label=lab("pushed (LOW stiffness)"))
            continue
        for path in _nearest_demos(logs, int(active[k0]), p[k0]):
            ax.plot(*path.T, color="tab:blue", lw=0.7, alpha=0.7, label=lab("nearby demonstrations"))
            pts.append(path)
        ax.plot(*p_plan[k0:k1].T, color="tab:green", lw=2.0, label=lab("generalized movement"))
    ax.scatter(*p[0], color="k", s=15)
    _draw_object(ax, config)
    _equal_3d(ax, np.vstack(pts))
    if legend:
        ax.legend(fontsize=7, loc="upper left")


def figure_scenarios_3d(config: IiwaSwitchingConfig, logs: dict, numbers: dict):
    """Fig. 15 / 17 analog: every scenario (the paper's scheme) in 3-D."""
    names = [n for n in SCENARIOS if run_log_group(n, "generalized") in logs]
    cols = min(3, len(names))
    rows = int(math.ceil(len(names) / cols))
    fig = _figure(figsize=(5.2 * cols, 5.0 * rows))
    reference = logs.get(run_log_group("no_push", "generalized"))
    for i, name in enumerate(names):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        _plot_run_3d(ax, config, logs, logs[run_log_group(name, "generalized")],
                     reference=reference if name != "no_push" else None,
                     legend=i == 0 or (i == 1 and names[0] == "no_push"))
        m = numbers["scenarios"][name]
        t_grasp = m["t_grasp"] if m["t_grasp"] is not None else float("nan")
        ax.set_title(f"({'abcdef'[i]}) {SCENARIO_TITLES[name]}\nprimitive "
                     f"{SIDES[m['start_side']]} -> {SIDES[m['final_active']]}, grasp at "
                     f"{t_grasp:.2f} s", fontsize=9)
        ax.view_init(elev=30, azim=-120)
    fig.tight_layout()
    return fig


def figure_joints(config: IiwaSwitchingConfig, logs: dict, name: str, *, title: str = ""):
    """Fig. 16 analog: joint positions (measured, desired) with the pushed (LOW) segments
    shaded, the estimated external torque with the thresholds, and the mode, the active
    primitive and the gripper."""
    run = logs[run_log_group(name, "generalized")]
    switcher = logs["switcher"]
    t, q, qd, mode = run["t"], run["q"], run["q_desired"], run["mode"]
    fig = _figure(figsize=(12, 11))
    grid = fig.add_gridspec(6, 2, height_ratios=[1, 1, 1, 1, 1.1, 0.9])
    lows = [(t[k0], t[min(k1, len(t) - 1)]) for k0, k1, m in _segments(t, mode) if m > 0.5]

    def shade(ax):
        for a, b in lows:
            ax.axvspan(a, b, color="tab:red", alpha=0.12, lw=0)

    for j in range(7):
        ax = fig.add_subplot(grid[j // 2, j % 2])
        shade(ax)
        ax.plot(t, np.rad2deg(q[j]), color="tab:red", lw=1.2, label="measured")
        ax.plot(t, np.rad2deg(qd[j]), color="tab:green", lw=1.0, ls="--", label="desired (DMP)")
        ax.set_ylabel(f"{JOINT_NAMES[j]} (deg)", fontsize=8)
        if j == 0:
            ax.legend(fontsize=7)
    ax = fig.add_subplot(grid[3, 1])
    shade(ax)
    ax.plot(t, 100 * (run["p"][1] - config.p_WO[1]), color="k", lw=1.2)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_ylabel("y in O (cm)", fontsize=8)
    ax = fig.add_subplot(grid[4, :])
    shade(ax)
    ax.plot(t, run["tau_external_norm"], color="tab:purple", lw=1.2, label="||tau_ext|| estimated (N m)")
    ax.plot(t, run["force_norm"], color="0.4", lw=1.0, ls=":", label="applied push |F| (N)")
    ax.axhline(float(switcher["threshold_high"]), color="tab:red", lw=0.8, ls="--", label="thresholds")
    ax.axhline(float(switcher["threshold_low"]), color="tab:red", lw=0.8, ls="--")
    ax.legend(fontsize=7, ncol=3)
    ax = fig.add_subplot(grid[5, :])
    shade(ax)
    ax.step(t, mode, where="post", color="tab:red", label="stiffness mode (1 = LOW)")
    ax.step(t, run["primitive"] + 0.03, where="post", color="tab:blue",
            label="active primitive (0 right, 1 left)")
    ax.step(t, run["gripper_closed"] - 0.03, where="post", color="k", label="gripper closed")
    ax.set_ylim(-0.2, 1.3)
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=7, ncol=3, loc="center right")
    for a in fig.axes:
        a.tick_params(labelsize=7)
        a.set_xlim(t[0], t[-1])
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def figure_baseline(config: IiwaSwitchingConfig, logs: dict, numbers: dict, *, scenario: str):
    """Generalization vs a single DMP: 3-D paths and y(t) / two joints over time."""
    variants = [v for v in VARIANTS if run_log_group(scenario, v) in logs]
    colors = {"generalized": "tab:green", "single_restart": "tab:purple", "single_continue": "tab:brown"}
    labels = {"generalized": "MPG, new movement from where it is pushed (paper)",
              "single_restart": "single DMP, the original plan restarted",
              "single_continue": "single DMP, the original plan continued"}
    fig = _figure(figsize=(13, 6))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    pts = []
    ref = logs.get(run_log_group("no_push", "generalized"))
    if ref is not None:
        ax.plot(*ref["p"], color="0.75", lw=5.0, alpha=0.7, label="without the push")
        pts.append(ref["p"].T)
    for v in variants:
        run = logs[run_log_group(scenario, v)]
        p, mode = run["p"].T, run["mode"]
        ax.plot(*p.T, color=colors[v], lw=1.6, label=labels[v])
        ax.plot(*p[mode > 0.5].T, ".", color="tab:red", ms=1.5)
        pts.append(p)
    _, starts, sides = _demo_paths(logs)
    for side in (RIGHT, LEFT):
        ax.scatter(*starts[sides == side].T, s=2, color=SIDE_COLORS[side], alpha=0.4)
    _draw_object(ax, config)
    _equal_3d(ax, np.vstack(pts))
    ax.view_init(elev=30, azim=-120)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"(a) {SCENARIO_TITLES[scenario]}: grasp-point paths (red dots: pushed)", fontsize=9)
    for k, (key, ylabel) in enumerate((("y", "y in O (cm)"), (0, "joint 1 (deg)"), (4, "joint 5 (deg)"))):
        axk = fig.add_subplot(3, 2, 2 * k + 2)
        for v in variants:
            run = logs[run_log_group(scenario, v)]
            t = run["t"]
            val = 100 * (run["p"][1] - config.p_WO[1]) if key == "y" else np.rad2deg(run["q"][key])
            axk.plot(t, val, color=colors[v], lw=1.2)
            tg = numbers["baseline"][scenario][v]["t_grasp"]
            if tg is not None and np.isfinite(tg):
                axk.axvline(tg, color=colors[v], lw=0.7, ls=":")
        axk.set_ylabel(ylabel, fontsize=8)
        axk.tick_params(labelsize=7)
        if k == 0:
            axk.axhline(0.0, color="0.6", lw=0.8)
            axk.set_title("(b) over time (dotted: grasp)", fontsize=9)
        if k == 2:
            axk.set_xlabel("t (s)")
    fig.tight_layout()
    return fig


def figure_batch(config: IiwaSwitchingConfig, logs: dict):
    """The randomized pushes: outcomes."""
    group = logs["random"]
    paths = pieces(group, "path")
    grasped = np.asarray(group["grasped"]) > 0.5
    switched = np.asarray(group["switched"], dtype=bool)
    fig = _figure(figsize=(13, 8))
    ax = fig.add_subplot(2, 3, 1, projection="3d")
    for path, ok in zip(paths, grasped):
        ax.plot(*path.T, lw=0.6, color="tab:green" if ok else "tab:red", alpha=0.7)
    _draw_object(ax, config)
    _equal_3d(ax, np.vstack(paths) if paths else np.zeros((1, 3)))
    ax.set_title(f"(a) {len(paths)} runs: {int(grasped.sum())} grasped", fontsize=9)
    panels = (("release_to_grasp_s", "(b) release -> grasp (s)", 1.0),
              ("grasp_error_m", "(c) grasp-position error at closing (mm)", 1e3),
              ("peak_force_estimated_n", "(d) peak interaction force, estimated (N)", 1.0),
              ("push_displacement_m", "(e) displacement by the push (m)", 1.0),
              ("peak_speed_ratio", "(f) peak joint speed / limit", 1.0))
    for k, (key, title, scale) in enumerate(panels):
        ax = fig.add_subplot(2, 3, k + 2)
        values = np.asarray(group[key], dtype=float)
        finite = np.isfinite(values)
        if finite.any():
            bins = min(20, max(5, int(finite.sum()) // 3))
            ax.hist([scale * values[switched & finite], scale * values[~switched & finite]], bins=bins,
                    stacked=True, color=["tab:orange", "tab:blue"], label=["primitive switched", "same primitive"])
        ax.set_title(title, fontsize=9)
        ax.tick_params(labelsize=7)
        if k == 0:
            ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
