"""The Sec. 3.2 report sections (3.2a .. 3.2h and the notes), written from an ExperimentResult
only (numbers, log groups, config). The numbers are in tables; each sentence stating a finding
is printed only when the numbers support it (the condition is next to it)."""

import numpy as np

from drake_dmp.experiments.hoap3_vision import figures
from drake_dmp.experiments.hoap3_vision.config import config_from_dict
from drake_dmp.experiments.hoap3_vision.demos import SHOULDER_RIGHT
from drake_dmp.experiments.hoap3_vision.report_camera import write_camera_section
from drake_dmp.grids import lattice

__all__ = ["write_sections"]

#: The 1 cm the paper's grasps need: "ends on the object" is said below it.
_ON_OBJECT_MM = 10.0
#: Rows of the closed-loop tables: (key of the numbers, label, format).
_REACH_ROWS = (("final_error_mm", "final hand-object distance (mm)", ".2f"),
               ("final_vision_error_mm", "final error of the vision estimate (mm)", ".1f"),
               ("tau_final_s", "final generalized duration tau (s)", ".2f"),
               ("time_within_1cm_s", "time until within 1 cm for good (s)", ".2f"),
               ("start_deviation_from_plan_mm", "largest deviation from the original plan in the first 0.3 s (mm)",
                ".1f"),
               ("peak_joint_velocity_rad_s", "peak joint velocity (rad/s)", ".2f"),
               ("peak_hand_speed_m_s", "peak hand speed (m/s)", ".2f"),
               ("max_q_desired_step_mrad", "largest step of q_desired per ms (mrad)", ".2f"),
               ("velocity_step_over_peak", "largest step of v_desired at a camera frame / its peak", ".3f"),
               ("acceleration_step_over_peak", "largest step of a_desired at a camera frame / its peak", ".3f"),
               ("acceleration_step_over_between", "... / its largest step between frames", ".1f"),
               ("peak_commanded_jerk_rad_s3", "peak commanded joint jerk (rad/s^3)", ".0f"),
               ("rms_commanded_jerk_rad_s3", "RMS commanded joint jerk (rad/s^3)", ".0f"),
               ("max_goal_step_mm", "largest step of FK(g) between frames (mm)", ".1f"),
               ("peak_actuation_Nm", "peak torque (N m; limit 3)", ".2f"),
               ("realtime_factor", "simulated / wall time", ".1f"))


def _v(values, digits: int = 3) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in np.ravel(values)) + ")"


def _table(header, rows) -> str:
    return "\n".join(["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
                     + ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]) + "\n\n"


def _runs_table(columns: dict, rows=_REACH_ROWS) -> str:
    """One column per run (label -> its numbers), one row per (key, label, format); blank if missing."""
    return _table(("",) + tuple(columns), [(label, *(format(m[key], fmt) if key in m else "" for m in columns.values()))
                                           for key, label, fmt in rows])


_STEP_KEYS = ("final_error_mm", "velocity_step_over_peak", "acceleration_step_over_peak", "max_q_desired_step_mrad")
_DESIGNS = {"goal_filter": "goal filter (default)", "no_filter": "no filter (baseline)",
            "goal_and_query_filter": "goal filter + query low-pass",
            "no_fill_check": "goal filter + query low-pass, no fill check"}


def smoothness_text(smoothness: dict, limits) -> str:
    """The pass/fail table of the designs' commands at the camera frames (numbers
    ``smoothness``: design -> smoothness_verdict) and what makes a run fail; "" without it."""
    if not smoothness:
        return ""
    ok = lambda flag: "pass" if flag else "**FAIL**"  # noqa: E731
    rows = [(_DESIGNS.get(name, name), f"{v['velocity_step_over_peak']:.3f} ({ok(v['velocity_ok'])})",
             f"{v['acceleration_step_over_peak']:.3f} ({ok(v['acceleration_ok'])})",
             f"{v['rms_jerk_vs_baseline']:.2f} ({ok(v['jerk_ok'])})", ok(v["smooth"]))
            for name, v in smoothness.items()]
    text = ("Smoothness of the command at the camera frames, against fixed limits and the no-filter baseline of "
            f"the same run. A run **fails** if v_desired steps by more than {limits.velocity_step_over_peak:g} or "
            f"a_desired by more than {limits.acceleration_step_over_peak:g} of its peak at a frame, or if its RMS "
            f"jerk is above {limits.rms_jerk_over_baseline:g} x the baseline's:\n\n"
            + _table(("design", "v step / peak", "a step / peak", "RMS jerk / baseline", "verdict"), rows))
    passing = [_DESIGNS.get(n, n) for n, v in smoothness.items() if v["smooth"]]
    text += (f"Smooth: {', '.join(passing)}. " if passing else "No design is smooth. ")
    if not smoothness.get("goal_filter", {"smooth": True})["smooth"]:
        text += ("The goal filter alone smooths g but not the duration and the weights, so a_desired still steps "
                 "at the frames. ")
    return text + "\n\n"


def _smooth_note(smoothness: dict) -> str:
    """The comparison-row note: which designs' commands pass the smoothness limits."""
    if not smoothness:
        return ""
    return "smooth command: " + ", ".join(f"{_DESIGNS.get(n, n).split(' (')[0]} {'yes' if v['smooth'] else 'no'}"
                                          for n, v in smoothness.items())


def _loo_flat(loo: dict) -> bool:
    """The LOO curve is flat when all N lie within the selection tolerance of each other."""
    return loo["relative_spread"] <= loo["tolerance"]


def _training_section(report, c, out, logs):
    loo, v, dev, hp = (out[k] for k in ("loo", "vision_systematic_error_mm", "path_deviation_from_straight_mm",
                                        "hyperparams"))
    lo, hi = np.asarray(out["box_lo"]), np.asarray(out["box_hi"])
    r = np.linalg.norm(lattice(lo, hi, (9, 9, 9)) - SHOULDER_RIGHT, axis=1)
    facts = [
        ("training box (CHEST frame, m)", f"x [{lo[0]:.3f}, {hi[0]:.3f}], y [{lo[1]:.3f}, {hi[1]:.3f}], z [{lo[2]:.3f}, "
         f"{hi[2]:.3f}] = {_v(100 * (hi - lo), 0)} cm, {r.min():.3f} to {r.max():.3f} m from the shoulder"),
        ("lattice", f"{'x'.join(map(str, c.lattice_shape))}, {_v(100 * np.asarray(out['spacing_m']), 1)} cm apart, "
         f"{c.n_demos} of {int(np.prod(c.lattice_shape))} nodes demonstrated"),
        ("durations", f"{out['duration_s'][0]:.2f} to {out['duration_s'][1]:.2f} s for "
         f"{100 * out['reach_distance_m'][0]:.0f} to {100 * out['reach_distance_m'][1]:.0f} cm"),
        ("largest distance from the straight line", f"{dev['mean']:.1f} mm mean, {dev['max']:.1f} mm max"),
        ("IK residual, redraws, margin to the joint limits", f"{out['ik_max_residual_m']:.1e} m, {out['ik_redraws']}, "
         f"{_v(out['joint_limit_margin_deg'], 1)} deg"),
        ("vision systematic error at the end points", f"{v['mean_training']:.1f} mm mean, {v['max_training']:.1f} mm "
         f"max (queries {out['training_query_error_mm']['mean']:.1f} mm from the end points)"),
        (f"kernel from `{c.hyperparams_from}`: length scales, sigma_n",
         f"{_v(1e2 * np.asarray(hp['length_scales_m']), 1)} cm, {hp['sigma_n']:.3f} (standardized)")]
    approx = loo["dmp_approximation_cartesian_mm"]
    rows = [[f"{n}{' **(chosen)**' if n == loo['chosen_n_basis'] else ''}", f"{loo['score_cartesian_mm'][i]:.4f}",
             f"{loo['score_joint_rad'][i]:.5f}", f"{loo['duration_error_ms'][i]:.1f}"]
            + ([f"{approx[i]:.3f}"] if approx else []) for i, n in enumerate(loo["n_basis"])]
    text = (f"Chosen N = {loo['chosen_n_basis']} (smallest N within {100 * loo['tolerance']:.0f}% of the best "
            f"{loo['selected_on']} score, at N = {loo['argmin_n_basis']}). ")
    if _loo_flat(loo):
        text += (f"The curve is flat ({100 * loo['relative_spread']:.2f}% spread): the left-out demonstration's own "
                 "random deviations, which no N predicts from its neighbours, dominate the score")
        if approx and approx[-1] < min(loo["score_cartesian_mm"]):  # the floor of the score is below it
            below = "an order of magnitude below" if 5 * approx[-1] <= min(loo["score_cartesian_mm"]) else "below"
            text += f" ({below} it, the DMP approximation of the demonstrations goes on falling with N)"
        text += "."
    else:
        text += (f"The score changes by {100 * loo['relative_spread']:.2f}% over N (more than the "
                 f"{100 * loo['tolerance']:.0f}% tolerance).")
    if loo["chosen_n_basis"] < 27:
        text += " The paper's 27 came from real demonstrations, with more repeatable structure."
    report.add_section("3.2a HOAP-3 with vision: training set and the choice of N (Drake)", key="3.2a", markdown=(
        f"{out['n_demos']} synthetic demonstrations of the right arm (seeded human-like minimum-jerk reaches, one IK "
        f"rule, encoder noise) in the paper's workspace scaled by 0.6 (notes); queries: the end points as the vision "
        f"sees them (a systematic error field of mean {1e3 * c.vision.bias_mean_magnitude:g} mm over the box, plus "
        f"{out['vision_noise_std_mm']:g} mm noise).\n\n" + _table(("training set", ""), facts)
        + "Leave-one-out (Eqs. 17-18, closed-form GPR LOO):\n\n"
        + _table(("N", "LOO Cartesian (mm)", "LOO joint (rad)", "duration error (ms)")
                 + (("DMP approximation of the demonstrations (mm)",) if approx else ()), rows) + text))
    report.add_figure("fig32a_training_set", figures.training_figure(out, logs), caption=(
        "Sec. 3.2 training set: synthetic kinesthetic demonstrations of the right arm (a, b), the systematic "
        "vision error of their queries (c) and leave-one-out over N (d)."))
    report.add_comparison_row("demonstrations", "140, end points ~5 cm apart in 30 x 30 x 10 cm",
                              f"{out['n_demos']}, {100 * out['spacing_m'][1]:.0f} cm apart in "
                              f"{' x '.join(f'{100 * (h - l):.0f}' for l, h in zip(lo, hi))} cm",
                              "workspace scaled by 0.6 (arm reach)")
    report.add_comparison_row("vision error (systematic, mean)", "1.8 cm",
                              f"{v['mean_training'] / 10:.2f} cm (+ {out['vision_noise_std_mm']:g} mm noise per axis)",
                              "model calibrated to the paper's mean")
    report.add_comparison_row("N chosen by leave-one-out", "27", f"{loo['chosen_n_basis']}",
                              f"LOO {'flat' if _loo_flat(loo) else 'varies'} within {100 * loo['relative_spread']:.1f}% "
                              f"over N = {loo['n_basis'][0]}..{loo['n_basis'][-1]}")
    report.add_results("3.2a", out)


def _static_section(report, c, out, logs, n_basis, box):
    text = (f"Object static at {_v(out['object'])} m ({'inside' if out['inside_box'] else 'outside'} the training "
            f"box) -> NoisyVision (30 Hz) -> {'SampledGprQuerySystem' if c.gpr_sampled else 'GprQuerySystem'} (N = "
            f"{n_basis}) -> DmpSystem (T_g = {c.goal_filter_time_constant:g} s) -> impedance control -> arm "
            f"({1e3 * c.time_step:g} ms). Hand path to the {len(out['nearest_demos'])} nearest demonstrations: "
            f"{out['path_distance_to_nearest_mm']:.1f} mm on average (between them "
            f"{out['path_distance_between_nearest_mm']:.1f} mm, to the farthest "
            f"{out['path_distance_to_farthest_mm']:.0f} mm).")
    if out["final_error_mm"] < 0.5 * out["final_vision_error_mm"]:  # well inside the vision's error
        text += " The hand ends well inside the vision's error: the GPR has learned its systematic part."
    v = out["variants"]
    if v and out["start_deviation_from_plan_mm"] > v["no_filter"]["start_deviation_from_plan_mm"]:
        text += (" The goal filter bends the start: each frame changes the GPR's goal and weights, which in this DMP "
                 "encode -alpha_z beta_z (g - y0) at x = 1, so filtering g alone makes the spring lag (an initial "
                 "acceleration of about -alpha_z beta_z dg / tau^2); a query low-pass keeps the parameters consistent.")
    elif v:
        text += " The goal filter does not bend the start of the reach here."
    columns = {"goal filter": out, **{{"no_filter": "no filter", "goal_and_query_filter": "query low-pass"}[k]: m
                                      for k, m in v.items()}}
    report.add_section("3.2b Static object: closed-loop reach with vision", key="3.2b",
                       markdown=text + "\n\n" + _runs_table(columns)
                       + smoothness_text(out.get("smoothness", {}), c.smoothness))
    report.add_figure("fig32b_static_object", figures.static_figure(out, logs, **box), caption=(
        "Static object: the closed-loop hand path (green) with the nearest demonstrations (blue), the object "
        "(x) and the vision estimates (red, every frame)."))
    report.add_results("3.2b", out)


def _accuracy_section(report, c, out, logs, n_basis):
    cases = out["cases"]
    learned, not_learned = cases["learned"], cases["not_learned"]
    rows = [(f"vision estimate, {what}", f"{out[key]['mean']:.2f}", "", f"{out[key]['max']:.2f}")
            for what, key in (("itself", "vision_error_mm"), ("systematic part", "vision_systematic_error_mm"))]
    rows += [(f"{name}: {e['description']}", f"{e['mean_mm']:.2f}", f"{e['median_mm']:.2f}", f"{e['max_mm']:.2f}")
             for name, e in cases.items()]
    text = (f"Goal error ||FK(g(q)) - p|| at {out['n_points']} points of a {100 * c.accuracy_spacing:g} cm grid "
            f"({' x '.join(map(str, out['grid_shape']))}) of the training box, q the vision's view of p (systematic "
            f"error + one frame of seeded noise), N = {n_basis}.\n\n"
            + _table(("case", "mean (mm)", "median (mm)", "max (mm)"), rows))
    if out["learned_fraction"] > 0:
        text += (f"Training on vision-estimated queries removes {100 * out['learned_fraction']:.0f}% of the error: "
                 "the same vision makes the queries online, so the GPR maps 'what vision says' to 'where the hand "
                 "went' (the paper's 7.3 mm is with real data).")
    else:
        text += "Learning from vision-estimated queries does not lower the error here."
    if cases["no_vision"]["mean_mm"] < cases["learned_noise_free"]["mean_mm"] < learned["mean_mm"]:
        text += (" What remains is the frame-to-frame noise (noise-free rows) and the interpolation between "
                 "demonstrations ('no vision').")
    if "learned_hp_compare" in cases and cases["learned_hp_compare"]["mean_mm"] > learned["mean_mm"]:
        text += (" With the hyperparameters from (tau, g), as in 3.1, the duration scatter is taken for noise and "
                 "the shared kernel over-smooths the goals (hp_compare rows).")
    report.add_section("3.2c Accuracy map: learning the systematic vision error", key="3.2c", markdown=text)
    fig, fig_z = figures.accuracy_figures(logs)
    report.add_figure("fig32c_accuracy_map", fig, caption=(
        f"Accuracy map per plane of the box's thin axis (x, the reach direction; the paper's 'z planes'): top, "
        f"MPG trained on vision-estimated queries (learned, mean {learned['mean_mm']:.1f} mm); bottom, on true end "
        f"points (not learned, {not_learned['mean_mm']:.1f} mm); both queried with vision estimates."))
    report.add_figure("fig32c_accuracy_map_z", fig_z, caption=(
        "The same maps per z plane (x-y maps; every 3rd 1 cm plane), as the paper presents them."))
    report.add_comparison_row("GPR goal accuracy on a 1 cm grid", "7.3 mm (real data)",
                              f"{learned['mean_mm']:.1f} mm (not learned: {not_learned['mean_mm']:.1f} mm)",
                              f"vision error itself {out['vision_error_mm']['mean']:.1f} mm")
    report.add_results("3.2c", out)


def _moving_section(report, c, out, logs, box):
    m, names = out["variants"], figures.moving_names(c)
    g = m["goal_filter"]
    text = (f"The object moves {out['object_travel_mm']:.0f} mm (minimum jerk, {out['times'][0]:g} to "
            f"{out['times'][-1]:g} s) during the reach; at every 30 Hz frame the GPR recomputes the goal, duration "
            f"and weights of the running DMP. The plan made at the start would end "
            f"{out['original_plan_final_error_mm']:.0f} mm from the object; the adapted reach ends "
            f"**{g['final_error_mm']:.2f} mm** from it.\n\n" + _runs_table({names[k]: m[k] for k in m}))
    text += smoothness_text(out.get("smoothness", {}), c.smoothness)
    if "goal_and_query_filter" in m:
        lowers = g["rms_commanded_jerk_rad_s3"] < m["no_filter"]["rms_commanded_jerk_rad_s3"]
        text += (f" The goal filter {'lowers' if lowers else 'does not lower'} the RMS jerk"
                 + (" but bends the start of the reach (3.2b)" if lowers else "")
                 + f"; the query low-pass makes every DMP parameter continuous, at the price of "
                 f"{1e3 * c.compare_query_filter_time_constant:.0f} ms more lag.")
    report.add_section("3.2d Moving object: on-line adaptation (Fig. 10)", key="3.2d", markdown=text)
    report.add_figure("fig32d_moving_object", figures.moving_figure(out, logs, c, **box), caption=(
        "Fig. 10 analog: the object moves during the reach; object path, vision estimates, the original plan "
        "and the adapted motion (a, b); commanded joint and hand-object distance with and without filters (c, d)."))
    ends_on = g["final_error_mm"] < _ON_OBJECT_MM
    report.add_comparison_row("moving object: hand ends on it", "yes (Fig. 10)",
                              f"{'' if ends_on else 'no: '}{g['final_error_mm']:.1f} mm after "
                              f"{out['object_travel_mm']:.0f} mm of motion",
                              _smooth_note(out.get("smoothness", {})))
    report.add_results("3.2d", out)


def _walking_section(report, c, out, logs, box):
    w = c.walking
    rows = [("object in world / in C at the start (m)", f"{_v(out['object_W'], 2)} / {_v(out['object_C_start'])}"),
            ("outside the box by / GPR variance at the start", f"{out['start_outside_by_mm']:.0f} mm / "
             f"{out['start_variance']:.2f} (threshold {w.variance_threshold:g})"),
            ("steps; REACH at", f"{out['steps']}; t = {out['t_reach_s']:.2f} s"),
            ("object at REACH", f"{'inside' if out['inside_at_reach'] else 'OUTSIDE'} the box, "
             f"{out['inside_margin_at_reach_mm']:.0f} mm from its nearest face, variance {out['variance_at_reach']:.1e}"),
            ("base at the end (x, y, yaw)", f"{out['base_final'][0]:.3f} m, {out['base_final'][1]:.3f} m, "
             f"{np.rad2deg(out['base_final'][2]):.1f} deg"),
            ("peak base speed; arm postures held to (right, left)", f"{out['peak_base_speed_m_s']:.2f} m/s; "
             f"{out['arm_deviation_while_walking_mrad']:.1f}, {out['left_arm_deviation_mrad']:.1f} mrad"),
            ("DONE (grasp)", f"t = {out['t_done_s']:.2f} s" if np.isfinite(out["t_done_s"]) else "never (time limit)"),
            ("final hand-object distance", f"**{out['final_error_mm']:.2f} mm**"),
            ("simulated / wall time", f"{out['duration_s']:.2f} s / {out['wall_s']:.2f} s")]
    report.add_section("3.2e Object outside the workspace: walk, then reach", key="3.2e", markdown=(
        f"The full HOAP-3 (planar base x, y, yaw, stiffness {_v(w.base_stiffness, 0)}; both arms; one impedance "
        f"controller), the object seen in the CHEST frame. A ReachSupervisor (WALK -> REACH -> DONE) walks while "
        f"the estimate is outside the box shrunk by {1e3 * w.inside_margin:g} mm or the GPR variance is above the "
        f"threshold; the SteppingPattern's steps ({w.step_duration:g} s, at most {100 * w.step_length:g} cm and "
        f"{w.max_turn_deg:g} deg) aim at the box centre from the latest estimate.\n\n"
        + _table(("walk, then reach", ""), rows)))
    report.add_figure("fig32e_walking", figures.walking_figure(out, logs, **box), caption=(
        "Walking: the base steps towards the object (a, top view; the workspace box drawn in the chest frame "
        "at the start and at REACH) until the object is inside the box (b), then the arm reaches (c)."))
    report.add_comparison_row("object outside the workspace", "walk with a predefined pattern, then reach",
                              f"{out['steps']} steps, then reach: {out['final_error_mm']:.1f} mm",
                              "supervisor WALK/REACH/DONE")
    report.add_results("3.2e", out)


def _left_section(report, c, out, logs, box):
    acc = out["accuracy_left_box_mm"]
    rows = [("target (left) / its mirror (right), m", f"{_v(out['target_left'])} / {_v(out['target_right'])}"),
            ("mirrored MPG's goals vs the negated right goals", f"{out['database_mirror_identity_rad']:.1e} rad"),
            ("final error: left / right arm (same vision seed)",
             f"**{out['left_final_error_mm']:.2f} mm** / {out['right']['final_error_mm']:.2f} mm"),
            ("left hand path vs mirrored right; joints vs negated right",
             f"{out['mirror_of_right_hand_deviation_mm']:.1e} mm; {out['joint_mirror_deviation_rad']:.1e} rad"),
            ("goal error over the mirrored box: symmetric / our asymmetric vision",
             f"{acc['symmetric_vision']:.1f} / {acc['asymmetric_vision']:.1f} mm"),
            ("vision error there; its asymmetry", f"{out['vision_error_left_box_mm']:.0f} mm; "
             f"{out['vision_error_asymmetry_mm']:.1f} mm")]
    text = ("The left arm is the mirror image of the right across the CHEST x-z plane; its MPG is fitted on the "
            "right arm's database with all joint signs changed and the queries mirrored (y -> -y). The vision is "
            "modelled symmetric about the sagittal plane (the object's mirror image goes through the NoisyVision, "
            "the estimate is mirrored back).\n\n" + _table(("left arm", ""), rows))
    if acc["asymmetric_vision"] > acc["symmetric_vision"]:  # the symmetry is what makes the left arm accurate
        text += ("Without that symmetry the learned correction is the right side's (our error field is calibrated "
                 "over the right box only): the left arm would need its own vision-estimated demonstrations.")
    report.add_section("3.2f Left arm: the right arm's database with the joint signs changed", key="3.2f",
                       markdown=text)
    report.add_figure("fig32f_left_arm", figures.left_arm_figure(out, logs, **box), caption=(
        "Left arm driven by the right arm's database with all joint signs changed, reaching the mirrored target."))
    report.add_comparison_row("left arm from the right database", "signs of all joints changed",
                              f"mirrored reach ends {out['left_final_error_mm']:.1f} mm from the target",
                              "symmetric vision assumed")
    report.add_results("3.2f", out)


_FAULT_ROWS = (("frames", "camera frames", "d"), ("frames_dropped", "... dropped", "d"),
               ("frames_outlier", "... outliers", "d"), ("frames_rejected", "... rejected by the gate", "d"),
               ("max_query_jump_mm", "largest query jump between samples (mm)", ".0f"),
               ("max_hand_vs_reference_mm", "largest hand distance to the fault-free run (mm)", ".1f"),
               ("final_hand_vs_reference_mm", "final hand distance to the fault-free run (mm)", ".2f"),
               ("max_goal_vs_gated_mm", "largest filtered-goal distance to the gated run (mm)", ".0f"),
               ("max_q_desired_vs_gated_mrad", "largest q_desired distance to the gated run (mrad)", ".0f"),
               ("max_hand_vs_gated_mm", "largest hand distance to the gated run (mm)", ".1f"))


def _faults_section(report, c, out, logs):
    fa, period = out["faults"], c.vision.period
    dropped = out["dropped_frames_scheduled"]
    lim = c.smoothness  # the command jumps at a frame when a step is above the smoothness limits (3.2d)
    no_jump = (fa["velocity_step_over_peak"] <= lim.velocity_step_over_peak
               and fa["acceleration_step_over_peak"] <= lim.acceleration_step_over_peak)
    ref_jumps = out["reference"]["acceleration_step_over_peak"] > lim.acceleration_step_over_peak
    burst = (f"a burst of {len(dropped)} dropped frames ({dropped[0]}..{dropped[-1]}: {dropped[0] * period:.2f} to "
             f"{(dropped[-1] + 1) * period:.2f} s)" if dropped else "no scheduled dropped frames")
    columns = {"no faults": out["reference"], "faults, gate on": fa, **(
        {"faults, gate off": out["faults_no_gate"]} if "faults_no_gate" in out else {})}
    text = (f"The moving reach of 3.2d with {burst}, outlier frames {out['outlier_frames_scheduled']} of "
            f"{100 * out['outlier_magnitude_m']:.0f} cm, random dropouts (p = {out['dropout_probability']:g}) and "
            f"outliers (p = {out['outlier_probability']:g}), same noise seed. NoisyVision holds the last valid "
            f"estimate and rejects frames more than {100 * out['outlier_gate_m']:.0f} cm from it.\n\n"
            + _runs_table(columns, _FAULT_ROWS + tuple(r for r in _REACH_ROWS if r[0] in _STEP_KEYS))
            + ("The query jumps when the burst ends (the object moved meanwhile) but the command stays within the "
               "smoothness limits of 3.2d" if no_jump else
               "The command steps beyond the smoothness limits of 3.2d at the frames"
               + (" (as the fault-free reach with this design already does)" if ref_jumps else ""))
            + ("; the reach still ends on the object." if fa["final_error_mm"] < _ON_OBJECT_MM
               else "; the reach ends off the object."))
    if fa["max_hand_vs_reference_mm"] > fa["final_hand_vs_reference_mm"]:
        text += " The hand lags the object while the camera is blind."
    if "faults_no_gate" in out and out["faults_no_gate"]["final_error_mm"] < _ON_OBJECT_MM:
        text += (" Without the gate the outliers reach the GPR and move the goal, but, being single frames, the next "
                 "valid frame restores it and the reach still ends on the object.")
    report.add_section("3.2g Vision faults: dropped frames and outliers", key="3.2g", markdown=text)
    report.add_figure("fig32g_vision_faults", figures.faults_figure(logs, period=period), caption=(
        "Vision faults during the moving reach: the held estimate through dropped and rejected frames (a), the "
        "commanded joint (b), the hand paths (c) and the distance to the object (d), with and without the "
        "outlier gate."))
    report.add_comparison_row("vision dropouts / outliers", "(not reported)",
                              f"{'no jump' if no_jump else 'a jump'}; ends {fa['final_error_mm']:.1f} mm from the object",
                              f"{fa['frames_dropped']} dropped, {fa['frames_rejected']} rejected frames")
    report.add_results("3.2g", out)


def _notes_section(report, numbers: dict) -> None:
    tr = numbers["training"]
    loo = tr["loo"]
    items = [
        "**Workspace and demonstrations.** Our hand lies in a 0.160 to 0.282 m shell around the shoulder, which no 30 x "
        f"30 x 10 cm box fits in: the geometry is scaled by 0.6 (lattice {tr['lattice_shape']}, thin along the reach x, "
        "where the heat maps are cut); the vision error keeps the paper's 1.8 cm, larger relative to the spacing. The "
        "demonstrations are synthetic and human-like (3.2a), converted by one IK rule, not recorded on a robot.",
        f"**Choice of N.** N = {loo['chosen_n_basis']} where the paper found 27"
        + (": leave-one-out is flat in N, the unpredictable random part of each demonstration dominates it and our "
           "reaches have little repeatable fine structure." if _loo_flat(loo) else "."),
        "**Hyperparameters.** From the joint goals only, not (tau, g) as in 3.1: the duration scatter would be "
        "taken for noise and over-smooth the goals (3.2c gives both)."]
    if numbers.get("accuracy"):
        items.append(f"**Accuracy.** {numbers['accuracy']['cases']['learned']['mean_mm']:.1f} mm against 7.3 mm: our "
                     "vision error is a smooth stationary field plus white noise; real stereo vision depends on "
                     "lighting, appearance and posture, and the paper's data were measured, not exact.")
    items += [
        "**Moving object.** The paper shows Fig. 10 without numbers (ours: 3.2d). The goal filter smooths only g; "
        "the duration and weights still step at the frames (the query low-pass removes that).",
        "**Walking.** The paper's pattern is not described; ours is a scripted stepping of the planar base joints "
        "(no legs, no balance), aimed by vision at each step.",
        "**Left arm.** An exact mirror in our model, with a mirror-symmetric vision assumed; otherwise the right "
        "side's learned correction does not apply (3.2f)."]
    if numbers.get("camera", {}).get("accuracy_mm"):
        cam = numbers["camera"]
        draws = cam["accuracy"]["systematic_error_over_draws_mm"]["mean"]
        spread = (f"; over {len(draws)} draws {min(draws):.0f} to {max(draws):.0f} mm"
                  + (", the paper's 18 mm inside" if min(draws) <= 18.0 <= max(draws) else ""))
        items.append(
            f"**Rendered camera (3.2h).** The error-field rows (3.2c) are a model; 3.2h measures a rendered stereo "
            f"chain: systematic error {cam['systematic_error_mm']['mean']:.1f} mm mean for calibration draw A"
            f"{spread}. It is learned to "
            f"{cam['accuracy_mm']['learned']:.1f} mm because the rendered chain repeats itself exactly; a recalibration "
            f"undoes the learning ({cam['accuracy_mm']['recalibrated']:.1f} mm). The images are 160 x 120 so that the "
            f"30 Hz loop can run near real time here.")
    report.add_section("3.2 Differences from the paper and their reasons", key="3.2-notes",
                       markdown="\n".join(f"* {item}" for item in items))


def write_sections(report, result) -> None:
    """Adds sections 3.2a .. 3.2h (those whose behaviour ran), their figures, comparison rows and
    results, and the notes, from ``result`` (numbers, logs, config) only."""
    numbers, logs = result.numbers, result.logs
    c = config_from_dict(result.config) if isinstance(result.config, dict) else result.config
    tr = numbers["training"]
    box = {"box_lo": np.asarray(tr["box_lo"]), "box_hi": np.asarray(tr["box_hi"])}
    _training_section(report, c, tr, logs)
    sections = {"static": lambda out: _static_section(report, c, out, logs, tr["n_basis_used"], box),
                "accuracy": lambda out: _accuracy_section(report, c, out, logs, tr["n_basis_used"]),
                "moving": lambda out: _moving_section(report, c, out, logs, box),
                "walking": lambda out: _walking_section(report, c, out, logs, box),
                "left_arm": lambda out: _left_section(report, c, out, logs, box),
                "faults": lambda out: _faults_section(report, c, out, logs)}
    for name, section in sections.items():
        if name in numbers:
            section(numbers[name])
    if "camera" in numbers:
        write_camera_section(report, c, numbers["camera"], logs, box)
    _notes_section(report, numbers)
