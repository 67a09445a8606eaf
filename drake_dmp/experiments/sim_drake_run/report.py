"""The report section of the Drake run of Sec. 3.1 (key "sim_drake_run"), its figures, its
paper-vs-ours row and its ``summary.json`` entry, from an ``ExperimentResult`` only.

Every sentence that states a finding is filled in from the numbers or printed only when they
support it (conditions next to the sentences)."""

import typing

import numpy as np

from drake_dmp.experiments.sim_drake_run import figures as F
from drake_dmp.robots import HOAP3_ARM_EFFORT_LIMIT, HOAP3_RIGHT_HAND_FRAME

if typing.TYPE_CHECKING:  # pragma: no cover
    from drake_dmp.experiments._results import ExperimentResult
    from drake_dmp.report import Report

__all__ = ["write_report", "SECTION_KEY", "RESULTS_KEY", "ROUND_OFF"]

SECTION_KEY = "sim_drake_run"
RESULTS_KEY = "sim_drake_run"
#: A difference below this (rad, m or a DMP parameter) is round-off.
ROUND_OFF = 1e-12


def _v(values, digits: int = 3) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in np.ravel(values)) + ")"


def _query_runs(result) -> list[dict]:
    """The "query_k" log groups, in order."""
    return [result.logs[f"query_{k}"] for k in range(result.numbers["n_queries"])]


def _meshcat_text(out: dict) -> str:
    m = out["meshcat"]
    if not m.get("available"):
        return f"**Meshcat replay:** not written. {m['note']}"
    diff = m["replay_vs_run_max_joint_diff_rad"]
    return (f"**Meshcat replay:** [{m['file']}]({m['file']}) -- a self-contained page (open it in a browser; no "
            f"server needed) that plays the {out['n_queries']} reaches one after the other (Drake's "
            f"MeshcatVisualizer in the diagram, `builders.add_meshcat_replay`, one recording, the reaches offset in "
            f"time): targets red, true minimum-jerk paths blue, measured hand paths green, the training box grey. "
            f"{m['note']} The replay's diagrams "
            + ("reproduce the runs above" if diff < 1e-9 else "differ from the runs above by")
            + f" to {diff:.1e} rad.")


def _final_text(out: dict, config: dict) -> str:
    s = out["summary"]
    per = out["queries"]
    text = (f"* **Final position.** After tau + {config['settle_time']:g} s the hand is "
            f"{s['final_error_vs_query_mm_mean']:.2f} mm from the query on average "
            f"(max {s['final_error_vs_query_mm_max']:.2f} mm)")
    # "That is the MPG's goal error" where the final error is the goal error up to the DMP's
    # own convergence and the arm's error.
    gap = max(abs(p["final_error_vs_query_mm"] - p["goal_error_mm"]) for p in per)
    if gap < 0.25 * s["goal_error_mm_mean"]:
        text += (f"; that is the MPG's goal error (mean {s['goal_error_mm_mean']:.2f} mm, |p(g) - q|; they differ "
                 f"by at most {gap:.2f} mm)")
    else:
        text += f"; the MPG's goal error is {s['goal_error_mm_mean']:.2f} mm on average (|p(g) - q|)"
    text += f", the arm adding at most {s['final_error_vs_dmp_final_mm_max']:.1e} mm to the DMP's own final point."
    if not config["queries"]:
        text += " (The cell centres are the points farthest from the training queries; Sec. 3.1b.)"
    text += (f" Largest deviation from the true minimum-jerk path at equal times: {s['path_error_vs_true_max_mm']:.2f} "
             "mm (generalization and tracking together; the generalized tau differs from the true duration).\n")
    return text


def write_report(report: "Report", result: "ExperimentResult") -> None:
    """Adds the section :data:`SECTION_KEY`, its figures and row, and ``results["sim_drake_run"]``."""
    out, config = result.numbers, result.config
    loop = config["loop"]
    s = out["summary"]
    g = out["gains"]
    header = ("| query (R, m) | tau (s) | joint max \\|q - q_d\\| (mrad) | joint RMS (mrad) "
              "| hand tracking max / RMS (mm) | final vs query (mm) | final vs DMP final (mm) "
              "| goal error \\|p(g) - q\\| (mm) | path vs true max (mm) | desired vs rollout (rad) | RTF |")
    rows = [header, "|---" * 11 + "|"]
    for p in out["queries"]:
        rows.append(
            f"| {_v(p['query_R'], 3)} | {p['tau_s']:.3f} | "
            f"{', '.join(f'{1e3 * v:.2f}' for v in p['joint_max_abs_error_rad'])} | "
            f"{', '.join(f'{1e3 * v:.2f}' for v in p['joint_rms_error_rad'])} | "
            f"{p['hand_tracking_max_mm']:.2f} / {p['hand_tracking_rms_mm']:.2f} | "
            f"{p['final_error_vs_query_mm']:.2f} | {p['final_error_vs_dmp_final_mm']:.2e} | "
            f"{p['goal_error_mm']:.2f} | {p['path_error_vs_true_max_mm']:.2f} | "
            f"{p['desired_vs_rollout_max_rad']:.1e} | {p['realtime_factor']:.1f} |")
    qs = "feedforward M(q) ydd_d, " if out["feedforward_acceleration"] else ""
    gpr = (f"SampledGprQuerySystem (every {loop['query_period']:g} s)" if out["sampled_query"]
           else "GprQuerySystem")
    which = ("test queries at centres of the training grid cells (between the training points)"
             if not config["queries"] else "queries given in the config")
    sim = loop["simulator"]
    euler = (sim["integration_scheme"] == "explicit_euler" and not sim["use_error_control"]
             and sim["max_step_size"] == out["time_step_s"])
    rollout_note = " (round-off)" if s["desired_vs_rollout_max_rad"] < ROUND_OFF else ""
    text = (
        f"The generalized movements of Sec. 3.1 (MPG, N = {out['n_basis']}) executed by the HOAP-3 right-arm "
        f"model in Drake, for {out['n_queries']} {which}: constant query -> {gpr} -> DmpSystem -> joint "
        f"impedance controller with gravity compensation ({qs}stiffness {_v(g['stiffness'], 1)} N m/rad, damping "
        f"{_v(g['damping'], 3)} N m s/rad) -> MultibodyPlant with a {1e3 * out['time_step_s']:g} ms step (chest "
        f"welded: its world is the CHEST frame C; hand positions from the plant's kinematics of "
        f"`{HOAP3_RIGHT_HAND_FRAME}`, converted to the task frame R), built by `builders.build_closed_loop`. Arm "
        f"and DMP start at rest at the training start configuration; each run lasts tau + "
        f"{out['settle_time_s']:g} s, advanced by `builders.advance_until`"
        + ("; fixed explicit-Euler steps of the plant step (`builders.make_simulator`)" if euler else
           f"; simulator: {sim['integration_scheme']}, max step {sim['max_step_size']:g} s") + ".\n\n"
        + "\n".join(rows) + "\n\n"
        f"* **Tracking.** Largest joint error {1e3 * max(s['joint_max_abs_error_rad']):.2f} mrad (per joint "
        f"{', '.join(f'{1e3 * v:.2f}' for v in s['joint_max_abs_error_rad'])} mrad: pitch, roll, torsion, elbow); "
        f"largest Cartesian hand tracking error {s['hand_tracking_max_mm']:.2f} mm "
        f"(RMS {s['hand_tracking_rms_mm_mean']:.2f} mm on average). Largest torque "
        f"{s['max_abs_actuation_Nm']:.2f} N m (servo limit {HOAP3_ARM_EFFORT_LIMIT:g} N m).\n"
        + _final_text(out, config)
        + f"* **Drake vs the core.** The DmpSystem's desired joints equal `dd.rollout` of the same parameters from "
        f"the same start at the plant step to {s['desired_vs_rollout_max_rad']:.1e} rad{rollout_note}; the logged "
        f"GPR output equals `mpg.query` to {s['params_logged_vs_query_max']:.1e}; the plant's hand kinematics "
        f"equal the experiment's numpy kinematics to {s['plant_vs_numpy_fk_max_m']:.1e} m.\n"
        f"* **Speed.** Real-time factor {s['realtime_factor_min']:.1f} to "
        f"{max(p['realtime_factor'] for p in out['queries']):.1f} (simulated / wall time of AdvanceTo, "
        f"single-threaded, the diagram build excluded).\n\n" + _meshcat_text(out))
    report.add_section("3.1 in Drake: the generalized reaches on the HOAP-3 arm", key=SECTION_KEY, markdown=text)
    runs = _query_runs(result)
    report.add_figure("sim_drake_joints", F.joints_figure(runs), caption=(
        "Drake run of the generalized reaches: measured joints (colour, one per query) against the DmpSystem's "
        "desired joints (black, dashed) and the true minimum-jerk reach through IK (thick blue) (a, c, e, g); "
        "joint tracking error q - q_d (b, d, f, h)."))
    report.add_figure("sim_drake_hand_paths", F.hand_paths_figure(runs, result.logs["scene"]), caption=(
        "Hand paths of the Drake runs against the true minimum-jerk reaches (a); Cartesian tracking error (b) "
        "and distance to the true path at equal times (c)."))
    report.add_figure("sim_drake_errors", F.errors_figure(out["queries"]), caption=(
        "Per-query Cartesian errors of the Drake runs (log scale): largest tracking error, largest distance to "
        "the true path, final hand error against the query and against the DMP's final point, and the MPG's "
        "goal error."))
    report.add_comparison_row(
        "3.1 reaches executed by the arm (Drake)", "not reported (kinematic simulation; goal error 0.8 mm)",
        f"final hand error {s['final_error_vs_query_mm_mean']:.2f} mm vs query, tracking <= "
        f"{s['hand_tracking_max_mm']:.2f} mm, RTF >= {s['realtime_factor_min']:.1f}",
        f"N={out['n_basis']}, {out['n_queries']} " + ("cell-centre " if not config["queries"] else "")
        + f"queries, HOAP-3 arm model, {1e-3 / out['time_step_s']:g} kHz impedance control")
    report.add_results(RESULTS_KEY, out)
