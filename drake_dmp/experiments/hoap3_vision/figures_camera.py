"""The figures of the rendered-camera part of Sec. 3.2 (section 3.2h), drawn from the numbers and
log groups of an ExperimentResult only. Each success figure names, in its title, what makes a
run fail."""

from types import SimpleNamespace

import numpy as np

from drake_dmp.analysis import frame_indices
from drake_dmp.plotting import error_maps, figure, plot_xyz, shade_intervals

__all__ = ["images_figure", "camera_accuracy_figure", "camera_loops_figure", "camera_faults_figure"]

#: A reach "ends on the object" below this (the 1 cm the paper's grasps need).
ON_OBJECT_MM = 10.0


def images_figure(logs: dict):
    """A rendered stereo pair with the detected blob centroids and the projections of the
    object's centre by the true cameras."""
    im = logs["camera_images"]
    fig = figure(figsize=(10, 4.2))
    for k, side in enumerate(("left", "right")):
        ax = fig.add_subplot(1, 2, k + 1)
        ax.imshow(im[f"image_{side}"], interpolation="nearest")
        det, uv = im[f"detection_{side}"], im[f"projection_{side}"]
        ax.plot(det[0], det[1], "+", color="cyan", ms=14, mew=1.5, label=f"blob centroid ({int(det[3])} pixels)")
        ax.plot(uv[0], uv[1], "x", color="yellow", ms=9, mew=1.2, label="projection of the centre (true camera)")
        ax.set_title(f"{side} camera: object at {np.array2string(im['p_CO'], precision=3)} m (CHEST)", fontsize=9)
        ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return fig


def camera_accuracy_figure(logs: dict):
    """The rendered accuracy maps per plane of the box's thin axis x: learned, not learned,
    recalibrated (goal error ||FK(g(q)) - p|| with q the camera's estimate)."""
    acc = logs["camera_accuracy"]
    errors = {"learned": acc["error_learned"], "not learned": acc["error_not_learned"],
              "recalibrated": acc["error_recalibrated"]}
    vmax = float(np.nanpercentile(np.concatenate(list(errors.values())), 99)) * 1e3
    xs = np.unique(acc["grid"][:, 0])
    return error_maps(errors, acc["grid"], plane_axis=0, row_axis=2, col_axis=1, vmax=vmax,
                      colorbar_label="||FK(g) - p|| (mm), rendered camera", figsize=(2.6 * len(xs) + 1, 8.5))


def frame_steps(run, period):
    """(sample index of each camera frame k >= 1, the largest step of a_desired over the joints into
    the samples within one of it, over the run's peak |a_desired|)."""
    k = frame_indices(run.t, period)[1:]
    k = k[(k >= 2) & (k < len(run.t) - 1)]
    step = np.abs(np.diff(run.a_desired, axis=0)).max(axis=1)
    return k, np.max(np.stack([step[k - 2], step[k - 1], step[k]]), axis=0) / np.abs(run.a_desired).max()


def _frames(run, period):
    fr = frame_indices(run.t, period)
    return fr, run.valid[fr] < 0.5


def _distance_panel(ax, cases, title):
    for label, run, color in cases:
        ax.plot(run.t, 1e3 * np.linalg.norm(run.hand - run.p_true, axis=1), color=color, lw=1.2, label=label)
    ax.axhline(ON_OBJECT_MM, color="k", ls=":", lw=0.8, label=f"fails above {ON_OBJECT_MM:g} mm at the end")
    ax.set_yscale("log")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("hand-object distance (mm)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)


def camera_loops_figure(numbers: dict, logs: dict, *, period: float, acceleration_limit: float):
    """Static and moving object with the camera in the loop: the estimate against the truth with
    the invalid frames shaded, the hand-object distance, and the steps of the commanded
    acceleration at the camera frames of the design and of the no-filter baseline."""
    fig = figure(figsize=(14, 8.5))
    for row, part in enumerate(("static", "moving")):
        if f"camera_{part}" not in logs:
            continue
        run = SimpleNamespace(**logs[f"camera_{part}"])
        fr, bad = _frames(run, period)
        ax = fig.add_subplot(2, 3, 3 * row + 1)
        shade_intervals(ax, run.t[fr], bad, label="invalid frames (estimate held)")
        plot_xyz(ax, run.t, run.p_true, label="object", lw=1.5)
        plot_xyz(ax, run.t, run.query, lw=0.9, ls="--")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("m (CHEST)")
        ax.set_title(f"({'ad'[row]}) {part}: object (solid) and camera estimate (dashed)", fontsize=9)
        ax.legend(fontsize=7)
        m = numbers[part]
        _distance_panel(fig.add_subplot(2, 3, 3 * row + 2), [("camera design", run, "tab:green")],
                        f"({'be'[row]}) {part}: ends {m['final_error_mm']:.1f} mm from the object")
        ax = fig.add_subplot(2, 3, 3 * row + 3)
        cases = [("goal filter + query low-pass", run, "tab:green")]
        if f"camera_{part}_no_filter" in logs:
            cases.append(("no filter (baseline)", SimpleNamespace(**logs[f"camera_{part}_no_filter"]), "tab:red"))
        for label, r, color in cases:
            k, steps = frame_steps(r, period)
            ax.semilogy(r.t[k], np.maximum(steps, 1e-6), ".", color=color, ms=4, label=label)
        ax.axhline(acceleration_limit, color="k", ls=":", lw=0.8, label=f"limit {acceleration_limit:g}")
        smooth = m.get("smoothness", {})
        verdict = (f": design {'passes' if smooth['goal_and_query_filter']['smooth'] else 'FAILS'}, no filter "
                   f"{'passes' if smooth['no_filter']['smooth'] else 'fails'}") if "no_filter" in smooth else ""
        ax.set_title(f"({'cf'[row]}) {part}: a_desired step at each frame / peak; fails above the limit{verdict}",
                     fontsize=8)
        ax.set_xlabel("t (s)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def camera_faults_figure(numbers: dict, logs: dict, *, period: float):
    """Occlusion behind a box and a second object of the same colour during the moving reach:
    the held estimates and the hand-object distances against the fault-free camera reach."""
    ref = SimpleNamespace(**logs["camera_moving"])
    names = [("occlusion", "occluded by a box", "tab:orange"), ("distractor", "second red object, 'reject'",
                                                                  "tab:purple"),
             ("distractor_largest_blob", "second red object, 'largest blob'", "tab:red")]
    cases = [(label, SimpleNamespace(**logs[f"camera_{name}"]), color) for name, label, color in names
             if f"camera_{name}" in logs]
    fig = figure(figsize=(14, 4.8))
    for k, (label, run, color) in enumerate(cases[:2]):
        ax = fig.add_subplot(1, 3, k + 1)
        fr, bad = _frames(run, period)
        shade_intervals(ax, run.t[fr], bad, label="invalid frames")
        plot_xyz(ax, run.t, run.p_true, label="object", lw=1.5)
        plot_xyz(ax, run.t, run.query, lw=0.9, ls="--")
        ax.set_xlabel("t (s)")
        ax.set_title(f"({'ab'[k]}) {label}: object (solid), held estimate (dashed)", fontsize=9)
        ax.legend(fontsize=7)
    _distance_panel(fig.add_subplot(1, 3, 3), [("no fault", ref, "tab:blue")] + cases,
                    "(c) hand-object distance; a run fails if it ends above the line")
    fig.tight_layout()
    return fig
