"""The Sec. 3.2 figures, drawn from the numbers and log groups of an ExperimentResult only, with
the helpers of :mod:`drake_dmp.plotting` (Figure objects, no pyplot state)."""

from types import SimpleNamespace

import numpy as np

from drake_dmp.analysis import frame_indices
from drake_dmp.experiments.hoap3_vision.metrics import reach_index
from drake_dmp.plotting import (draw_rect, error_maps, figure, plot_joints, plot_paths_2d, plot_paths_3d, plot_xyz,
                                shade_intervals)
from drake_dmp.robots import HOAP3_MIRROR, hoap3_arm_fk

__all__ = ["demos_from_log", "training_figure", "static_figure", "accuracy_figures", "moving_figure",
           "walking_figure", "left_arm_figure", "faults_figure", "moving_names"]


def demos_from_log(training: dict) -> list:
    """The demonstrations of the ``training`` log group: one namespace (t, p, theta_measured) each."""
    off = np.asarray(training["demo_offsets"], dtype=int)
    return [SimpleNamespace(t=training["demo_t"][a:b], p=training["demo_p"][a:b],
                            theta_measured=training["demo_theta_measured"][a:b]) for a, b in zip(off[:-1], off[1:])]


def _labels(ax, x, y, title, legend=7):
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(title)
    if legend:
        ax.legend(fontsize=legend)


def _command_and_distance(ax_c, ax_d, cases, titles):
    """The commanded shoulder roll and the hand-object distance (log scale) of several runs:
    cases = [(label, run, color or None)]."""
    for label, r, color in cases:
        ax_c.plot(r.t, np.rad2deg(r.q_desired[:, 1]), color=color, lw=1.2, label=label)
        ax_d.plot(r.t, 1e3 * np.linalg.norm(r.hand - r.p_true, axis=1), color=color, lw=1.2, label=label)
    ax_d.set_yscale("log")
    _labels(ax_c, "t (s)", "shoulder roll q_desired (deg)", titles[0])
    _labels(ax_d, "t (s)", "hand-object distance (mm)", titles[1])


def training_figure(numbers: dict, logs: dict):
    """Fig. 3.2a: hand paths and end points, joints, the vision error of the queries, LOO over N."""
    tr = logs["training"]
    demos = demos_from_log(tr)
    targets, queries, start = tr["targets"], tr["queries_vision"], tr["start"]
    lo, hi = np.asarray(numbers["box_lo"]), np.asarray(numbers["box_hi"])
    loo = numbers["loo"]
    fig = figure(figsize=(14, 9))
    ax = fig.add_subplot(2, 2, 1, projection="3d")
    plot_paths_3d(ax, [d.p for d in demos[::2]], boxes=[(lo, hi)], around=np.vstack([targets, start]),
                  color="tab:blue", lw=0.5, alpha=0.7)
    ax.scatter(*targets.T, color="tab:blue", s=5)
    ax.scatter(*queries.T, color="tab:red", s=5, label="vision-estimated queries")
    ax.scatter(*start, color="k", s=30)
    ax.legend(fontsize=8)
    ax.set_title("(a) hand paths (every 2nd) and end points, CHEST frame")
    ax = fig.add_subplot(2, 2, 2)
    for d in demos[::4]:
        plot_joints(ax, d.t, d.theta_measured, lw=0.5)
    ax.set_title("(b) measured joints of every 4th demonstration")
    ax = fig.add_subplot(2, 2, 3)
    sel = np.abs(targets[:, 0] - np.median(targets[:, 0])) < 0.01
    e = queries - targets
    ax.quiver(targets[sel, 1], targets[sel, 2], e[sel, 1], e[sel, 2], angles="xy",
              scale_units="xy", scale=1.0, color="tab:red", width=0.004)
    ax.scatter(targets[sel, 1], targets[sel, 2], s=6, color="tab:blue")
    draw_rect(ax, lo, hi, color="0.5", lw=0.6)
    ax.set_aspect("equal")
    _labels(ax, "y (m)", "z (m)", "(c) vision error of the queries (y-z, middle x plane, true scale)", 0)
    ax = fig.add_subplot(2, 2, 4)
    ax.plot(loo["n_basis"], loo["score_cartesian_mm"], "o-", color="tab:green")
    ax.axvline(loo["chosen_n_basis"], color="0.5", ls="--")
    _labels(ax, "number of basis functions N", "LOO Cartesian score (mm)", "(d) leave-one-out (Eqs. 17-18)", 0)
    fig.tight_layout()
    return fig


def static_figure(numbers: dict, logs: dict, *, box_lo, box_hi):
    """Fig. 3.2b: the closed-loop hand path with the nearest demonstrations."""
    run = SimpleNamespace(**logs["static"])
    demos = demos_from_log(logs["training"])
    nearest = [demos[i] for i in numbers["nearest_demos"]]
    fig = figure(figsize=(14, 5.5))
    for k, axes in enumerate(((1, 2), (0, 2))):
        ax = fig.add_subplot(1, 3, k + 1)
        plot_paths_2d(ax, [d.p for d in nearest], axes=axes, boxes=[(box_lo, box_hi)], color="tab:blue", lw=0.8,
                      label="nearest demonstrations")
        plot_paths_2d(ax, [run.hand], axes=axes, color="tab:green", lw=2.0, label="generated (closed loop)")
        ax.scatter(*np.asarray(numbers["object"])[list(axes)], color="k", marker="x", s=50, label="object (true)",
                   zorder=5)
        ax.scatter(run.query[::33, axes[0]], run.query[::33, axes[1]], color="tab:red", s=6,
                   label="vision estimates")
        ax.set_title(f"({'ab'[k]}) hand paths, {'xyz'[axes[0]]}-{'xyz'[axes[1]]} plane")
        if k == 0:
            ax.legend(fontsize=7)
    ax = fig.add_subplot(1, 3, 3)
    for d in nearest:
        plot_joints(ax, d.t, d.theta_measured, color="tab:blue", lw=0.6)
    plot_joints(ax, run.t, run.q, color="tab:green", lw=1.6)
    ax.set_title("(c) joints: generated (green), nearest demonstrations (blue)")
    fig.tight_layout()
    return fig


def accuracy_figures(logs: dict):
    """Figs. 3.2c: accuracy maps per plane of the thin axis x, and per z plane (the paper's: every 3rd, x-y)."""
    acc = logs["accuracy"]
    grid = acc["grid"]
    errors = {"learned": acc["error_learned"], "not learned": acc["error_not_learned"]}
    xs, zs = np.unique(grid[:, 0]), np.unique(grid[:, 2])
    label = "||FK(g) - p|| (mm)"
    fig = error_maps(errors, grid, plane_axis=0, row_axis=2, col_axis=1, colorbar_label=label,
                     figsize=(2.6 * len(xs) + 1, 6.2))
    z_planes = zs[::3] if len(zs) > 7 else zs
    fig_z = error_maps(errors, grid, plane_axis=2, planes=z_planes, row_axis=1, col_axis=0, colorbar_label=label,
                       plane_format="+.2f", fontsize=7, figsize=(1.9 * len(z_planes) + 1, 5.2))
    return fig, fig_z


def moving_names(config) -> dict:
    """Labels of the moving-object variants."""
    return {"goal_filter": f"goal filter T_g = {config.goal_filter_time_constant:g} s (default)",
            "no_filter": "no filter",
            "goal_and_query_filter": f"goal filter + query low-pass {config.compare_query_filter_time_constant:g} s"}


def moving_figure(numbers: dict, logs: dict, config, *, box_lo, box_hi):
    """Fig. 3.2d (the paper's Fig. 10): object, vision, original plan and adapted motion."""
    runs = {name: SimpleNamespace(**logs["moving" if name == "goal_filter" else f"moving_{name}"])
            for name in numbers["variants"]}
    names = moving_names(config)
    run = runs["goal_filter"]
    fig = figure(figsize=(14, 9))
    ax = fig.add_subplot(2, 2, 1)
    plot_paths_2d(ax, [run.p_true], boxes=[(box_lo, box_hi)], color="k", lw=2, label="object path (true)")
    fr = frame_indices(run.t, config.vision.period)
    ax.scatter(run.query[fr, 1], run.query[fr, 2], s=6, color="tab:red", label="vision estimates (frames)")
    plot_paths_2d(ax, [run.plan_hand], ls="--", color="tab:blue", lw=1.5, label="original plan")
    plot_paths_2d(ax, [run.hand], color="tab:green", lw=2, label="adapted motion (hand)")
    plot_paths_2d(ax, [hoap3_arm_fk(run.filtered_goal, side="right")], color="tab:orange", lw=1,
                  label="FK(filtered goal)")
    _labels(ax, "y (m)", "z (m)", "(a) front view (y-z), CHEST frame")
    ax = fig.add_subplot(2, 2, 2)
    plot_xyz(ax, run.t, run.p_true, label="object", lw=2)
    plot_xyz(ax, run.t, run.hand, label="hand", lw=1, ls="-.")
    plot_xyz(ax, run.plan_t, run.plan_hand, lw=1, ls=":")
    _labels(ax, "t (s)", "m", "(b) object, hand (dash-dot), original plan (dotted)", 0)
    ax.legend(fontsize=7, ncol=2)
    _command_and_distance(fig.add_subplot(2, 2, 3), fig.add_subplot(2, 2, 4),
                          [(names[n], r, None) for n, r in runs.items()],
                          ("(c) commanded shoulder abduction", "(d) distance to the moving object"))
    fig.tight_layout()
    return fig


def walking_figure(numbers: dict, logs: dict, *, box_lo, box_hi):
    """Fig. 3.2e: top view of the walk, the object in the CHEST frame, the supervisor."""
    run = SimpleNamespace(**logs["walking"])
    out = numbers
    k = reach_index(run.t, out["t_reach_s"])
    fig = figure(figsize=(14, 5.5))
    ax = fig.add_subplot(1, 3, 1)
    waist = run.q[:, :2]
    ax.plot(waist[:, 0], waist[:, 1], color="0.3", lw=1.5, label="waist (base x, y)")
    ends = [0] + [int(np.searchsorted(run.t, t)) for t in out["step_end_times_s"]]
    ax.scatter(waist[ends, 0], waist[ends, 1], color="0.3", s=15, zorder=4, label="after each step")
    ax.plot(run.chest_W[:, 0], run.chest_W[:, 1], color="tab:blue", lw=1, label="chest")
    ax.plot(run.hand_W[:, 0], run.hand_W[:, 1], color="tab:green", lw=1.5, label="right hand")
    ax.scatter(*run.object_W[:2], color="k", marker="x", s=60, label="object", zorder=5)
    corners = np.array([[box_lo[0], box_lo[1]], [box_hi[0], box_lo[1]], [box_hi[0], box_hi[1]],
                        [box_lo[0], box_hi[1]], [box_lo[0], box_lo[1]]])
    for idx, style, label in ((0, ":", "workspace at start"), (k, "-", "workspace at REACH")):
        c, s = np.cos(run.q[idx, 2]), np.sin(run.q[idx, 2])
        world = run.chest_W[idx, :2] + corners @ np.array([[c, -s], [s, c]]).T
        ax.plot(world[:, 0], world[:, 1], color="tab:red", ls=style, lw=1, label=label)
    ax.set_aspect("equal")
    _labels(ax, "world x (m)", "world y (m)", "(a) top view")
    ax = fig.add_subplot(1, 3, 2)
    for line, lo, hi in zip(plot_xyz(ax, run.t, run.p_CO_true, label="object", lw=1.5), box_lo, box_hi):
        line.set_label(line.get_label() + " (C)")
        ax.axhspan(lo, hi, color=line.get_color(), alpha=0.08)
    ax.axvline(out["t_reach_s"], color="k", ls="--", lw=0.8)
    ax.axvline(out["t_done_s"], color="k", ls=":", lw=0.8)
    _labels(ax, "t (s)", "m (CHEST frame)", "(b) object in the CHEST frame; box ranges shaded")
    ax = fig.add_subplot(1, 3, 3)
    shade_intervals(ax, run.t, run.stepping > 0.5, label="stepping")
    ax.plot(run.t, run.mode, color="k", lw=1.2, label="mode (0 WALK, 1 REACH, 2 DONE)")
    ax.plot(run.t, np.clip(run.variance, 0, 1), color="tab:red", lw=1, label="normalized GPR variance")
    ax.set_ylim(-0.05, 2.6)
    ax2 = ax.twinx()
    ax2.plot(run.t, 1e3 * np.linalg.norm(run.hand_C - run.p_CO_true, axis=1), color="tab:green", lw=1.2)
    ax2.set_ylabel("hand-object distance (mm)", color="tab:green")
    ax2.set_yscale("log")
    _labels(ax, "t (s)", "", "(c) supervisor", 0)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def left_arm_figure(numbers: dict, logs: dict, *, box_lo, box_hi):
    """Fig. 3.2f: the left arm driven by the mirrored database, beside the right arm."""
    left, right = SimpleNamespace(**logs["left_arm"]), SimpleNamespace(**logs["left_arm_right"])
    fig = figure(figsize=(11, 5))
    ax = fig.add_subplot(1, 2, 1)
    plot_paths_2d(ax, [right.hand], boxes=[(box_lo, box_hi)], color="tab:blue", lw=1.5, label="right arm")
    plot_paths_2d(ax, [left.hand], boxes=[(HOAP3_MIRROR * box_hi, HOAP3_MIRROR * box_lo)],
                  box_style=dict(color="0.6", lw=0.6, ls="--"), color="tab:green", lw=1.5,
                  label="left arm (signs changed)")
    for p, lbl in ((numbers["target_right"], None), (numbers["target_left"], "targets")):
        ax.scatter(p[1], p[2], color="k", marker="x", s=50, label=lbl)
    ax.axvline(0.0, color="0.8", lw=0.6)
    _labels(ax, "y (m)", "z (m)", "(a) front view, CHEST frame")
    ax = fig.add_subplot(1, 2, 2)
    plot_joints(ax, right.t, right.q, color="tab:blue", lw=1)
    plot_joints(ax, left.t, -left.q, color="tab:green", lw=1, ls="--")
    ax.set_title("(b) right joints (blue) and negated left joints (green)")
    fig.tight_layout()
    return fig


def faults_figure(logs: dict, *, period: float):
    """Fig. 3.2g: the held estimate through faults, the command, the hand paths, the distance."""
    run = SimpleNamespace(**logs["faults"])
    ref = SimpleNamespace(**logs.get("faults_reference", logs.get("moving")))
    cases = [("no faults", ref, "tab:blue"), ("faults, gate on", run, "tab:green")]
    if "faults_no_gate" in logs:
        cases.append(("faults, gate off", SimpleNamespace(**logs["faults_no_gate"]), "tab:red"))
    fig = figure(figsize=(14, 8))
    fr = frame_indices(run.t, period)
    ax = fig.add_subplot(2, 2, 1)
    plot_xyz(ax, run.t, run.p_true, label="object", lw=1.5)
    plot_xyz(ax, run.t, run.query, lw=0.8, ls="--")
    bad = fr[run.valid[fr] < 0.5]
    ax.scatter(run.t[bad], run.query[bad, 1], color="k", marker="|", s=40, label="invalid frame")
    _labels(ax, "t (s)", "m", "(a) object (solid) and held vision estimate (dashed)")
    _command_and_distance(fig.add_subplot(2, 2, 2), fig.add_subplot(2, 2, 4), cases,
                          ("(b) commanded shoulder abduction", "(d) distance to the object"))
    ax = fig.add_subplot(2, 2, 3)
    for name, r, color in cases + [("object", SimpleNamespace(hand=run.p_true), "k")]:
        plot_paths_2d(ax, [r.hand], color=color, lw=2 if color == "k" else 1.2, label=name)
    _labels(ax, "y (m)", "z (m)", "(c) hand paths, front view")
    fig.tight_layout()
    return fig
