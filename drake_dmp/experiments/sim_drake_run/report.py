"""The report section of the Drake run of Sec. 3.1 (key "sim_drake_run"), its figures, its
paper-vs-ours row and its ``summary.json`` entry, from an ``ExperimentResult`` only. Every
sentence stating a finding is filled in from the numbers or printed only when they support it."""

from drake_dmp.experiments.sim_drake_run import figures as F
from drake_dmp.experiments.sim_drake_run.figures import vector_text as _v
from drake_dmp.report import Report
from drake_dmp.results import ExperimentResult
from drake_dmp.robots import HOAP3_ARM_EFFORT_LIMIT, HOAP3_RIGHT_HAND_FRAME

__all__ = ["write_report", "SECTION_KEY", "RESULTS_KEY", "ROUND_OFF"]

SECTION_KEY = RESULTS_KEY = "sim_drake_run"
#: A difference below this (rad, m or a DMP parameter) is round-off.
ROUND_OFF = 1e-12
#: The per-query table: header, key in the numbers, format (mm unless said).
_COLUMNS = (("tau (s)", "tau_s", ".3f"), ("hand tracking max", "hand_tracking_max_mm", ".2f"),
            ("hand tracking RMS", "hand_tracking_rms_mm", ".2f"), ("final vs query", "final_error_vs_query_mm", ".2f"),
            ("final vs DMP final", "final_error_vs_dmp_final_mm", ".2e"),
            ("goal error \\|p(g) - q\\|", "goal_error_mm", ".2f"), ("path vs true max", "path_error_vs_true_max_mm", ".2f"),
            ("desired vs rollout (rad)", "desired_vs_rollout_max_rad", ".1e"), ("RTF", "realtime_factor", ".1f"))


def _mrad(values) -> str:
    return ", ".join(f"{1e3 * v:.2f}" for v in values)


def write_report(report: Report, result: ExperimentResult) -> None:
    """Adds the section :data:`SECTION_KEY`, its figures and row, and ``results["sim_drake_run"]``."""
    out, config = result.numbers, result.config
    loop, s, g, per, m = config["loop"], out["summary"], out["gains"], out["queries"], out["meshcat"]
    sim = loop["simulator"]
    euler = (sim["integration_scheme"] == "explicit_euler" and not sim["use_error_control"]
             and sim["max_step_size"] == out["time_step_s"])
    header = ["query (R, m)", "joint max \\|q - q_d\\| (mrad)", "joint RMS (mrad)"] + [c[0] for c in _COLUMNS]
    rows = [f"| {_v(p['query_R'])} | {_mrad(p['joint_max_abs_error_rad'])} | {_mrad(p['joint_rms_error_rad'])} | "
            + " | ".join(f"{p[key]:{fmt}}" for _, key, fmt in _COLUMNS) + " |" for p in per]
    # The final error "is the MPG's goal error" where they differ by less than a quarter of it.
    gap = max(abs(p["final_error_vs_query_mm"] - p["goal_error_mm"]) for p in per)
    goal = (f"that is the MPG's goal error |p(g) - q| ({s['goal_error_mm_mean']:.2f} mm; at most {gap:.2f} mm apart)"
            if gap < 0.25 * s["goal_error_mm_mean"] else f"the MPG's goal error is {s['goal_error_mm_mean']:.2f} mm")
    replay = (f"**Meshcat replay:** not written. {m['note']}" if not m.get("available") else
              f"**Meshcat replay:** [{m['file']}]({m['file']}), a self-contained page playing the {out['n_queries']} "
              "reaches one after the other (targets red, true paths blue, measured hand green, training box grey). "
              f"{m['note']} The replay's diagrams " + ("reproduce the runs above" if m["replay_vs_run_max_joint_diff_rad"]
                                                       < 1e-9 else "differ from the runs above by")
              + f" to {m['replay_vs_run_max_joint_diff_rad']:.1e} rad.")
    text = (
        f"The generalized 3.1 reaches (MPG, N = {out['n_basis']}) run by the HOAP-3 right-arm model in Drake for "
        f"{out['n_queries']} " + ("queries given in the config" if config["queries"] else
                                  "test queries at centres of the training grid cells (between the training points)")
        + ": constant query -> " + (f"SampledGprQuerySystem (every {loop['query_period']:g} s)" if out["sampled_query"]
                                    else "GprQuerySystem")
        + " -> DmpSystem -> joint impedance control with gravity compensation ("
        + ("feedforward M(q) ydd_d, " if out["feedforward_acceleration"] else "")
        + f"stiffness {_v(g['stiffness'], 1)} N m/rad, damping {_v(g['damping'], 3)} N m s/rad) -> MultibodyPlant "
        f"({1e3 * out['time_step_s']:g} ms; hand by the plant's kinematics of `{HOAP3_RIGHT_HAND_FRAME}`, in R), built by "
        f"`builders.build_closed_loop`, from rest at the training start for tau + {out['settle_time_s']:g} s"
        + (" in fixed explicit-Euler steps of the plant step" if euler else
           f" ({sim['integration_scheme']}, max step {sim['max_step_size']:g} s)")
        + ". Lengths in mm.\n\n" + "\n".join(["| " + " | ".join(header) + " |", "|---" * len(header) + "|"] + rows)
        + f"\n\nJoints within {_mrad(s['joint_max_abs_error_rad'])} mrad (pitch, roll, torsion, elbow), largest torque "
        f"{s['max_abs_actuation_Nm']:.2f} N m (servo limit {HOAP3_ARM_EFFORT_LIMIT:g} N m). The hand ends "
        f"{s['final_error_vs_query_mm_mean']:.2f} mm from the query on average: {goal}, the arm adding at most "
        f"{s['final_error_vs_dmp_final_mm_max']:.1e} mm to the DMP's final point. The DmpSystem equals `dd.rollout` to "
        f"{s['desired_vs_rollout_max_rad']:.1e} rad" + (" (round-off)" if s["desired_vs_rollout_max_rad"] < ROUND_OFF
                                                         else "")
        + f", the logged GPR output `mpg.query` to {s['params_logged_vs_query_max']:.1e}, the plant's hand kinematics the "
        f"numpy ones to {s['plant_vs_numpy_fk_max_m']:.1e} m. Real-time factor (AdvanceTo, one thread, build excluded) "
        f"{s['realtime_factor_min']:.1f} to {max(p['realtime_factor'] for p in per):.1f}.\n\n" + replay)
    report.add_section("3.1 in Drake: the generalized reaches on the HOAP-3 arm", key=SECTION_KEY, markdown=text)
    runs = [result.logs[f"query_{k}"] for k in range(out["n_queries"])]
    report.add_figure("sim_drake_joints", F.joints_figure(runs), caption=(
        "Drake run: measured joints (colour, one per query), the DmpSystem's desired joints (black, dashed), the true "
        "reach through IK (thick blue) (a, c, e, g); joint tracking error q - q_d (b, d, f, h)."))
    report.add_figure("sim_drake_hand_paths", F.hand_paths_figure(runs, result.logs["scene"]), caption=(
        "Hand paths of the Drake runs and the true reaches (a); hand tracking error (b); distance to the true path "
        "at equal times (c)."))
    report.add_figure("sim_drake_errors", F.errors_figure(per), caption="Per-query Cartesian errors (log scale).")
    report.add_comparison_row(
        "3.1 reaches executed by the arm (Drake)", "not reported (kinematic simulation; goal error 0.8 mm)",
        f"final hand error {s['final_error_vs_query_mm_mean']:.2f} mm vs query, tracking <= "
        f"{s['hand_tracking_max_mm']:.2f} mm, RTF >= {s['realtime_factor_min']:.1f}",
        f"N={out['n_basis']}, {out['n_queries']} " + ("" if config["queries"] else "cell-centre ")
        + f"queries, HOAP-3 arm model, {1e-3 / out['time_step_s']:g} kHz impedance control")
    report.add_results(RESULTS_KEY, out)
