"""The figures of Sec. 3.3, from an ExperimentResult's logs and numbers only: the demonstrations (Fig. 14 analog),
the campaign's outcomes per variant and cause, the figure runs' paths, rendered key moments, and their contact
force, external torque and object height."""

from __future__ import annotations

import numpy as np

from drake_dmp.experiments.iiwa_switching.config import FAMILIES, FAMILY_TITLES, LEFT, RIGHT, SIDES
from drake_dmp.experiments.iiwa_switching.metrics import CAMPAIGN_CAUSES, pieces, run_log_group
from drake_dmp.plotting import figure, set_equal_3d, shade_intervals

__all__ = ["VARIANT_STYLE", "CAUSE_COLORS", "figure_training", "figure_campaign", "figure_paths", "figure_frames",
           "figure_signals"]

SIDE_COLORS = ("tab:blue", "tab:orange")
VARIANT_STYLE = {"generalized": ("tab:green", "the paper's scheme: MPG of the hand's side, new movement while pushed"),
                 "single_restart": ("tab:purple", "single DMP, restarted from where it is on release"),
                 "single_continue": ("tab:brown", "single DMP, running on while pushed"),
                 "goal_only": ("tab:gray", "goal-only DMP (zero weights), restarted on release")}
CAUSE_COLORS = {"success": "tab:green", "knocked": "tab:red", "collided": "tab:purple", "missed": "tab:orange",
                "timeout": "tab:gray", "pushed_into": "tab:pink"}


def _cylinder(ax, obj: dict, *, top_view=False):
    u, p_WO, r, h = np.linspace(0, 2 * np.pi, 40), obj["p_WO"], obj["object_radius"], obj["object_height"]
    x, y = p_WO[0] + r * np.cos(u), p_WO[1] + r * np.sin(u)
    if top_view:
        ax.fill(x, y, color="tab:red", alpha=0.5, lw=0)
        return
    for dz in (-0.5 * h, 0.5 * h):
        ax.plot(x, y, np.full_like(u, p_WO[2] + dz), color="tab:red", lw=0.8)
    for k in range(0, 40, 8):
        ax.plot([x[k]] * 2, [y[k]] * 2, p_WO[2] + 0.5 * h * np.array([-1, 1]), color="tab:red", lw=0.8)


def figure_training(obj: dict, logs: dict):
    """Fig. 14 analog: the demonstrations' grasp-point paths, starts and the object."""
    paths = pieces(logs["demos"], "path")
    starts, sides = np.asarray(logs["demos"]["start"]), np.asarray(logs["demos"]["side"])
    fig = figure(figsize=(11, 5.5))
    for k, (elev, azim) in enumerate(((20, -60), (89, -90))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        for side in (RIGHT, LEFT):
            index = np.flatnonzero(sides == side)
            for n, i in enumerate(index):
                ax.plot(*paths[i].T, color=SIDE_COLORS[side], lw=0.5, alpha=0.6,
                        label=f"{SIDES[side]} side ({len(index)})" if n == 0 else None)
            ax.scatter(*starts[index].T, s=5, color="tab:green")
        _cylinder(ax, obj)
        pts = np.vstack(paths)
        set_equal_3d(ax, np.vstack([pts.min(0) - 0.02, pts.max(0) + 0.02]))
        ax.view_init(elev=elev, azim=azim)
        ax.set_title("(a) perspective" if k == 0 else "(b) from above")
        if k == 0:
            ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return fig


def figure_campaign(numbers: dict, variants):
    """Per family (cross-side, same-side, no push) and variant: the runs by cause, stacked (the population of the
    success rate: triggered runs for pushes, all runs without), with the success rate on top."""
    fig = figure(figsize=(12, 4.6))
    for j, family in enumerate(FAMILIES):
        ax = fig.add_subplot(1, 3, j + 1)
        top = 0
        for i, variant in enumerate(variants):
            entry = numbers["campaign"][variant]
            e = entry if family == "cross_side" else entry[family]
            counts = {"success": e["n_success"], **e["failure_causes"]}
            bottom = 0
            for cause in CAMPAIGN_CAUSES:
                n = counts.get(cause, 0)
                if n:
                    ax.bar(i, n, bottom=bottom, color=CAUSE_COLORS[cause],
                           label=cause if (i, j) == (0, 0) or cause not in ax.get_legend_handles_labels()[1] else None)
                    bottom += n
            rate = e["success_rate"]
            finite = rate is not None and np.isfinite(rate)  # NaN (no runs) is null in a loaded result
            ax.text(i, bottom, f"{100 * rate:.0f}%" if finite else "n/a", ha="center", va="bottom", fontsize=8)
            top = max(top, bottom)
        ax.set_ylim(0, 1.12 * max(top, 1))  # room for the rates above the bars
        ax.set_xticks(range(len(variants)))
        ax.set_xticklabels([v.replace("_", "\n") for v in variants], fontsize=8)
        ax.set_title(FAMILY_TITLES[family], fontsize=9)
        ax.set_ylabel("runs (triggered)" if family != "no_push" else "runs")
        handles, labels = ax.get_legend_handles_labels()
        if handles:  # below the axes: never over the bars and their rates
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=min(len(handles), 3))
    fig.tight_layout()
    return fig


def figure_paths(obj: dict, logs: dict, variants):
    """The figure run of every variant from above and from the side: the grasp-point path (LOW shaded red), the
    object, where the run ended."""
    fig = figure(figsize=(12, 5.5))
    axes = [fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)]
    for variant in variants:
        group = logs.get(run_log_group(variant))
        if group is None:
            continue
        color, label = VARIANT_STYLE[variant]
        p, low = group["p"], group["mode"] > 0.5
        for ax, (a, b) in zip(axes, ((0, 1), (1, 2))):
            ax.plot(p[a], p[b], color=color, lw=1.4, label=label if ax is axes[0] else None)
            ax.plot(np.where(low, p[a], np.nan), np.where(low, p[b], np.nan), color="tab:red", lw=3.0, alpha=0.35)
            ax.plot(p[a, -1], p[b, -1], "o", color=color)
    _cylinder(axes[0], obj, top_view=True)
    p_WO, r, h = obj["p_WO"], obj["object_radius"], obj["object_height"]
    z0 = p_WO[2] - 0.5 * h
    from matplotlib.patches import Rectangle  # matplotlib is optional: imported when a figure is made

    axes[1].add_patch(Rectangle((p_WO[1] - r, z0), 2 * r, h, color="tab:red", alpha=0.5))
    axes[1].axhline(z0, color="k", lw=0.8)
    for ax, (xl, yl) in zip(axes, (("x (m)", "y (m)"), ("y (m)", "z (m)"))):
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].set_title("from above (red band: pushed, LOW)")
    axes[1].set_title("from the front (table top: black line)")
    axes[0].legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def figure_frames(logs: dict, variant: str, *, cause: str):
    """The rendered key moments of one variant's figure run (a Drake VTK camera on the station)."""
    group = logs[run_log_group(variant)]
    frames, labels, index = group["frames"], group["frame_labels"], group["frame_index"]
    n = len(frames)
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    fig = figure(figsize=(3.2 * cols, 2.6 * rows + 0.4))
    for k in range(n):
        ax = fig.add_subplot(rows, cols, k + 1)
        ax.imshow(frames[k])
        ax.set_title(f"{labels[k]} (t = {group['t'][int(index[k])]:.2f} s)", fontsize=8)
        ax.axis("off")
    fig.suptitle(f"{variant}: {VARIANT_STYLE[variant][1]} -> {cause}", fontsize=10)
    fig.tight_layout()
    return fig


def figure_signals(c, logs: dict, variants, *, switcher: dict):
    """Per variant's figure run: ||tau_ext|| (observer) with the thresholds, the applied push, the grip force
    (the gripper controller's squeeze), the contact forces on the object per kind of robot body (fingers, palm,
    other links: the outcome monitor's, when logged) and the object's height; LOW shaded."""
    fig = figure(figsize=(12, 2.4 * len(variants) + 0.5))
    for i, variant in enumerate(variants):
        group = logs.get(run_log_group(variant))
        if group is None:
            continue
        t = group["t"]
        ax = fig.add_subplot(len(variants), 2, 2 * i + 1)
        ax.plot(t, group["tau_external_norm"], color="k", lw=1.0, label="||tau_ext|| estimate (N m)")
        ax.plot(t, group["force_norm"], color="tab:red", lw=1.0, label="push |F| (N)")
        for name, style in (("threshold_high", "--"), ("threshold_low", ":")):
            ax.axhline(switcher[name], color="0.4", ls=style, lw=0.8)
        shade_intervals(ax, t, group["mode"] > 0.5, color="tab:red", alpha=0.1)
        ax.set_ylabel(variant, fontsize=8)
        ax.legend(fontsize=7, loc="upper right")
        ax2 = fig.add_subplot(len(variants), 2, 2 * i + 2)
        ax2.plot(t, group["grip_force"], color="tab:blue", lw=1.0, label="grip force (N)")
        if "contact_forces" in group:  # the monitor's contact forces on the object, per kind of robot body
            tc, f = group["contact_forces_t"], group["contact_forces"]
            ax2.plot(tc, f[0] + f[1], color="tab:cyan", lw=0.8, label="contact: fingers (N)")
            ax2.plot(tc, f[2], color="tab:orange", lw=0.8, label="contact: palm (N)")
            ax2.plot(tc, f[3], color="tab:red", lw=1.2, label="contact: other arm links (N, a failure)")
        height = group["object_state"][6] - group["object_state"][6, 0]
        ax2.plot(t, 100 * height, color="tab:green", lw=1.0, label="object lifted (cm)")
        shade_intervals(ax2, t, group["stage"] >= 1, color="tab:blue", alpha=0.08)
        ax2.legend(fontsize=7, loc="upper left")
        if i == len(variants) - 1:
            ax.set_xlabel("t (s)")
            ax2.set_xlabel("t (s)")
    fig.tight_layout()
    return fig
