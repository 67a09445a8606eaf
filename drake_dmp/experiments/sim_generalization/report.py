"""The Sec. 3.1 report: sections "3.1a" .. "3.1f" and "3.1-notes", figures, paper-vs-ours rows
and ``summary.json`` entries, from an :class:`ExperimentResult` only (numbers, logs, config).
Every sentence stating a finding is filled in from the numbers or printed only when they
support it (the condition is next to it)."""

import numpy as np

from drake_dmp.evaluation import distance_outside_box, is_flat, is_increasing, stable_from
from drake_dmp.experiments.sim_generalization import figures as F
from drake_dmp.experiments.sim_generalization.figures import LABELS
from drake_dmp.experiments.sim_generalization.metrics import reach_shell, shoulder_position
from drake_dmp.report import Report
from drake_dmp.results import ExperimentResult

__all__ = ["write_report", "RESULTS_KEYS"]

#: numbers key -> summary.json "results" key and report section key.
RESULTS_KEYS = {"training": "3.1a", "goal_error": "3.1b", "trajectory_error": "3.1c", "query_time": "3.1d",
                "loo": "3.1e", "goal_only": "3.1f"}
#: A curve vs N "is flat" when every value is within this of its smallest.
FLAT_TOLERANCE = 0.05
#: A "much larger" error: at least this many times the other.
MUCH_LARGER = 3.0
_CLASS_NAMES = {"3": "training points", "2": "training lines", "1": "training planes", "0": "cell interiors"}
_PAPER_TIME = "MPG is much faster and the gap grows with N"


def _v(values, digits: int = 3) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in np.ravel(values)) + ")"


def _table(header, rows) -> str:
    return "\n".join(["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
                     + ["| " + " | ".join(map(str, row)) + " |" for row in rows])


def _variants(config: dict) -> list[str]:
    extra = config["gpr_hyperparams_from"] == "goal" and config["compare_all_parameter_ml"]
    return [m for m in ("mpg", "rtg") if m in config["methods"]] + (["mpg_all"] if extra else [])


def _table_vs_n(out: dict, kinds) -> str:
    header = ["N"] + [f"{LABELS[k]} Cart. (mm)" for k in kinds] + [f"{LABELS[k]} joint (rad)" for k in kinds]
    return _table(header, [[n] + [f"{out[k]['cartesian_mm'][i]:.3f}" for k in kinds]
                           + [f"{out[k]['joint_rad'][i]:.2e}" for k in kinds] for i, n in enumerate(out["n_basis"])])


def _at_compare_n(out: dict, config: dict) -> int:
    """The index of compare_n_basis in ``out["n_basis"]`` (else the last N)."""
    return out["n_basis"].index(config["compare_n_basis"]) if config["compare_n_basis"] in out["n_basis"] else -1


def _unreachable_in_C(config: dict) -> tuple[bool, float, float]:
    """Whether the paper's box, taken in the CHEST frame C, is nearer the shoulder than the hand
    can come; that distance and the nearest the hand can come (m)."""
    near, r_min = float(distance_outside_box(shoulder_position(), lo=config["box_lo"], hi=config["box_hi"])), \
        reach_shell()[0]
    return near < r_min, near, r_min


def _training_report(report, out, logs, config) -> None:
    unreachable, near, r_min = _unreachable_in_C(config)
    lo_C, hi_C = (np.asarray(config[k]) + np.asarray(config["p_CR"]) for k in ("box_lo", "box_hi"))
    text = (f"{out['n_reaches']} minimum-jerk reaches to a {config['train_spacing'] * 100:g} cm grid filling the "
            f"paper's box, in the task frame R = the CHEST frame C shifted by p_CR = {_v(out['p_CR'])} m (box in C: "
            + ", ".join(f"{a} in [{u:.2f}, {w:.2f}]" for a, u, w in zip("xyz", lo_C, hi_C)) + " m)"
            + (f"; in C itself it is out of reach ({near:.3f} m from the shoulder, the elbow keeps the hand >= "
               f"{r_min:.3f} m away)" if unreachable else "")
            + f". IK: damped least squares, null-space posture control towards {_v(config['rest_posture_deg'], 0)} "
            f"deg, warm-started along each path; T = {config['duration_offset']:g} s + {config['duration_per_metre']:g} "
            f"s/m x distance at {config['sample_rate']:g} Hz. The goal reached along a path equals the IK at the target"
            + (" (one consistent solution)." if out["goal_path_independence_rad"] < 1e-6 else " only to the error below."))
    table = _table(["grid", "durations (s)", "samples", "start (R, m)", "start configuration (deg)", "IK residual (m)",
                    "path vs IK goal (rad)", "joint-limit margin (deg)"], [[
        "x".join(map(str, out["grid_shape"])), f"{out['duration_min_s']:.2f}-{out['duration_max_s']:.2f}",
        out["samples_total"], _v(out["start_point_R"]), _v(out["theta_start_deg"], 1), f"{out['ik_max_residual_m']:.1e}",
        f"{out['goal_path_independence_rad']:.1e}", _v(out["joint_limit_margin_deg"], 1)]])
    report.add_section(f"3.1a Training set: {out['n_reaches']} minimum-jerk reaches (Fig. 1)", key="3.1a",
                       markdown=text + "\n\n" + table)
    report.add_figure("fig1_training_set", F.training_figure(logs["training"]), caption=(
        f"Fig. 1 analog: the {out['n_reaches']} training reaches in Cartesian space (a), joints after IK (b-e)."))


def _outside_finding(o: dict) -> str:
    """What the bins outside the box show (error and predictive std against the distance)."""
    far = [b for b in o["bins"] if b["to_m"] > 1e-9]
    if not far:
        return ""
    bins = [b for b in o["bins"] if b["to_m"] <= 1e-9] + far
    errors, stds, corr = [b["mean_error_mm"] for b in bins], [b["mean_std"] for b in bins], \
        o["log_error_log_std_correlation"]
    text = (f" From inside to {100 * far[-1]['to_m']:.0f} cm outside the mean error goes from {errors[0]:.2f} to "
            f"{errors[-1]:.2f} mm" + (" and grows with every centimetre" if is_increasing(errors) else "")
            + (": it grows quickly outside the box (extrapolation)" if errors[-1] > MUCH_LARGER * errors[0] else "") + ".")
    if is_increasing(stds) and np.isfinite(corr) and corr > 0.8:
        return text + f" The GPR predictive std grows with it (log-log correlation {corr:.2f}): it can flag such queries."
    return text + f" The GPR predictive std goes from {stds[0]:.3f} to {stds[-1]:.3f} (log-log correlation {corr:.2f})."


def _goal_error_report(report, out, logs, config) -> None:
    by_class = ", ".join(f"{_CLASS_NAMES[k]} {v:.2f} mm"
                         for k, v in sorted(out["mean_mm_by_lattice_class"].items(), reverse=True))
    hp, alt, o = out["hyperparams"], out.get("all_parameter_ml"), out["outside"]
    ml_on = "(tau, g)" if out["hyperparams_from"] == "goal" else "all parameters"
    rows = [[ml_on, f"**{out['mean_mm']:.2f}**", f"{out['median_mm']:.2f}", f"{out['max_mm']:.2f}",
             f"{100 * out['fraction_below_1mm']:.0f}%", _v(hp["length_scales_m"]), f"{hp['sigma_n']:.2g}"]]
    note = ""
    if alt:
        ls, ls_alt, sn_alt = (np.asarray(hp["length_scales_m"]), np.asarray(alt["hyperparams"]["length_scales_m"]),
                              alt["hyperparams"]["sigma_n"])
        rows.append([f"all {1 + 4 + 4 * out['n_basis']} parameters", f"{alt['mean_mm']:.2f}", "",
                     f"{alt['max_mm']:.2f}", "", _v(ls_alt), f"{sn_alt:.2g}"])
        if alt["mean_mm"] > out["mean_mm"] and np.all(ls_alt < ls) and sn_alt > hp["sigma_n"]:  # what it explains
            note = (" Over all parameters the many standardized weight columns dominate the likelihood; the late "
                    f"weights vary less smoothly and pull the length scales down (x: {1e2 * ls_alt[0]:.1f} cm for a "
                    f"{1e2 * config['train_spacing']:g} cm spacing) and the noise up.")
    bins = [["inside" if b["to_m"] <= 1e-9 else f"{100 * b['from_m']:.0f}-{100 * b['to_m']:.0f} cm", b["n"],
             f"{b['mean_error_mm']:.2f}", f"{b['max_error_mm']:.1f}", f"{b['mean_std']:.3f}"] for b in o["bins"]]
    report.add_section("3.1b Goal error of MPG (Fig. 2)", key="3.1b", markdown=(
        f"MPG (N = {out['n_basis']}) on the {'x'.join(map(str, out['grid_shape']))} = {out['n_queries']} queries of the "
        f"{100 * config['test_spacing']:g} cm grid inside the box, e = ||FK(g) - q|| (paper: 0.8 mm mean), kernel "
        "hyperparameters by marginal likelihood on the outputs of the first column, shared by all DMP parameters."
        f"{note} By position on the training lattice: {by_class} (paper: minimal in the training planes). Duration "
        f"error {out['tau_error_mean_ms']:.2f} ms mean, {out['tau_error_max_ms']:.2f} ms max.\n\n"
        + _table(["ML on", "mean (mm)", "median", "max", "< 1 mm", "length scales (m)", "sigma_n"], rows)
        + f"\n\nOutside the box (grid extended by {100 * config['extension_margin']:g} cm; the {o['n_reachable']} of "
        f"{o['n_queries']} points {o['reach_shell_m'][0]:.3f}-{o['reach_shell_m'][1]:.3f} m from the shoulder)."
        + _outside_finding(o) + "\n\n" + _table(["distance outside", "n", "mean (mm)", "max (mm)", "GPR std"], bins)))
    report.add_figure("fig2_goal_error_slices", F.goal_error_slices_figure(logs["goal_error"], logs["training"], config),
                      caption="Fig. 2 analog: MPG goal error on z-planes of the test grid and beyond the box "
                      "(rectangle: box; white dots: training queries; grey: out of reach); the paper's colour classes.")
    report.add_figure("fig2b_goal_error_outside", F.goal_error_outside_figure(out, logs["goal_error"]), caption=(
        "Goal error (a) and GPR predictive std (b) against the distance outside the box (reachable queries)."))
    report.add_comparison_row("mean goal error inside the box (1 cm grid)", "0.8 mm", f"{out['mean_mm']:.2f} mm (max "
                              f"{out['max_mm']:.2f})", f"MPG N={out['n_basis']}, {out['n_queries']} queries, "
                              f"hyperparameters by ML on {ml_on}")
    if alt:
        report.add_comparison_row("mean goal error, hyperparameters by ML over all parameters", "0.8 mm",
                                  f"{alt['mean_mm']:.2f} mm (max {alt['max_mm']:.2f})",
                                  "same MPG, MPG.fit's default hyperparameter estimate")
    far = [b for b in o["bins"] if b["to_m"] > 1e-9]
    if far:
        report.add_comparison_row("goal error outside the box", "increases rapidly", ", ".join(
            f"{b['mean_error_mm']:.1f} mm at {100 * b['from_m']:.0f}-{100 * b['to_m']:.0f} cm" for b in far[::2]),
            "mean per distance bin")
    report.add_comparison_row("goal error in training planes vs between", "minimal in training planes", by_class,
                              "mean per lattice class")


def _enough_finding(out: dict, config: dict) -> str:
    """From which N MPG's error stays within the tolerance of its best; is the paper's 18 enough?"""
    tol, n_cmp = config["enough_tolerance"], config["compare_n_basis"]
    n_from = stable_from(out["n_basis"], out["mpg"]["cartesian_mm"], tolerance=tol)
    if n_from is None:
        return f"MPG's error is not within {100 * tol:.0f}% of its best at the largest N"
    return f"MPG's error stays within {100 * tol:.0f}% of its best for every N >= {n_from}" + (
        "" if n_cmp not in out["n_basis"] else f", so {n_cmp} is enough as in the paper" if n_from <= n_cmp
        else f", so {n_cmp} is not enough here")


def _rtg_note(out: dict, config: dict) -> str:
    """RTG's accuracy relative to MPG, with the explanation where it applies."""
    a = out.get("at_compare_n", {})
    if "rtg" not in a or "mpg" not in a:
        return ""
    rtg, mpg = a["rtg"]["cartesian_mm"], a["mpg"]["cartesian_mm"]
    text = f"\n\nAt N = {config['compare_n_basis']}: RTG {rtg:.2f} mm, MPG {mpg:.2f} mm."
    if rtg > mpg:
        text += (" Unlike the paper RTG is the less accurate: its forcing term is a locally weighted *average* of the "
                 "neighbours' raw forcing targets (drake_dmp.RTG, after Ude et al. 2010), at a cell centre a trilinear "
                 f"blend with an error of second order in the {100 * config['train_spacing']:g} cm spacing, while MPG's "
                 "GPR interpolates the weights with a smooth kernel.")
    if is_flat(out["rtg"]["cartesian_mm"], tolerance=FLAT_TOLERANCE):
        text += " RTG's error does not depend on N, as in the paper."
    if out.get("rtg_radius_sweep"):
        text += (f" RTG against its influence radius (default {100 * out['rtg_default_radius_m']:.2f} cm): " + ", ".join(
            f"{100 * e['radius_m']:.2f} cm: {e['cartesian_mm']:.2f} mm" for e in out["rtg_radius_sweep"]) + ".")
    return text


def _trajectory_report(report, out, logs, config) -> None:
    kinds, tol, n = ["dmp"] + _variants(config), config["enough_tolerance"], config["compare_n_basis"]
    enough = ", ".join(f"{LABELS[k]} {out[k]['enough_n_cartesian']}" for k in kinds)
    curve = out["dmp"]["cartesian_mm"]
    floor = (f" The DMP curve levels off at {min(curve):.2f} mm: the error of Euler integration at "
             f"{config['sample_rate']:g} Hz (it shrinks in proportion to the step)."
             if len(curve) >= 2 and is_flat(curve[-2:], tolerance=FLAT_TOLERANCE) else "")
    report.add_section("3.1c Trajectory error vs number of basis functions (Fig. 3a, c, d)", key="3.1c", markdown=(
        f"At the {out['n_queries']} centres of the training grid cells, the minimum-jerk reach through the same IK "
        "against the generalized DMPs and the DMP fit of the reach itself (Eq. 17, normalized-time alignment; "
        "Cartesian through the FK), mean over the queries.\n\n" + _table_vs_n(out, kinds)
        + f"\n\nSmallest N within {100 * tol:.0f}% of each curve's best Cartesian error: {enough}; "
        f"{_enough_finding(out, config)} (paper: 18 are enough; RTG reaches its minimum sooner)." + _rtg_note(out, config)))
    report.add_figure("fig3_trajectory_error", F.trajectory_error_figure(out, kinds, logs["training"], n), caption=(
        "Fig. 3 analog: (a) training (blue) and test (red) queries; (c) Cartesian and (d) joint trajectory error vs N: "
        "DMP fit of the true reach (blue), RTG (red), MPG (green); (b) is Sec. 3.1d." + floor))
    if "at_compare_n" in out:
        a = out["at_compare_n"]
        worse = "rtg" in a and a["rtg"]["cartesian_mm"] > a["mpg"]["cartesian_mm"]
        report.add_comparison_row(f"trajectory error at N={n}, Cartesian", "RTG slightly better than MPG",
                                  ", ".join(f"{LABELS[k]} {a[k]['cartesian_mm']:.3f} mm" for k in kinds),
                                  f"{out['n_queries']} cell-centre queries" + (
                                      "; here RTG is worse (zero-order local average of forcing terms, see 3.1c)"
                                      if worse else ""))
        report.add_comparison_row(f"trajectory error at N={n}, joint", "(Fig. 3d)",
                                  ", ".join(f"{LABELS[k]} {a[k]['joint_rad']:.2e} rad" for k in kinds), "")
    report.add_comparison_row("basis functions that are enough", "18", enough,
                              f"smallest N within {100 * tol:.0f}% of the best; {_enough_finding(out, config)}")


def _query_time_finding(out: dict) -> str | None:
    """'MPG much faster, the gap grows with N' where the ratios say so (None without RTG)."""
    r = out.get("ratio_rtg_over_mpg")
    if not r:
        return None
    faster = "MPG is much faster" if min(r) > 10 else "MPG is faster" if min(r) > 1 else "MPG is not faster everywhere"
    return faster + " and " + ("the gap grows with N" if is_increasing(r) else
                               "the gap grows from the smallest to the largest N" if r[-1] > r[0] else
                               "the gap does not grow with N")


def _query_time_report(report, out, logs, config) -> None:
    ns, rtg, finding = out["n_basis"], "rtg_s" in out, _query_time_finding(out)
    rows = [[n, f"{1e6 * out['mpg_s'][i]:.1f}", f"{1e6 * out['mpg_vector_s'][i]:.1f}"]
            + ([f"{1e3 * out['rtg_s'][i]:.2f}", f"{out['ratio_rtg_over_mpg'][i]:.0f}"] if rtg else [])
            for i, n in enumerate(ns)]
    report.add_section("3.1d Query time vs number of basis functions (Fig. 3b)", key="3.1d", markdown=(
        f"Median wall time of one query -> DmpParams (MPG: {config['timing_repeats_mpg']} repeats; bare Eq. 16: the "
        "parameter vector alone" + (f"; RTG: {config['timing_repeats_rtg']} repeats, its regression over all "
                                    f"{out['rtg_rows']} raw samples, '{config['rtg_solver']}' solver" if rtg else "")
        + "), BLAS on one thread; absolute times depend on the machine, the ratio and its growth with N do not"
        + (f". Here {finding} (paper: MPG much faster, the gap grows with N)" if finding else "") + ".\n\n"
        + _table(["N", "MPG query (us)", "MPG bare Eq. 16 (us)"] + (["RTG query (ms)", "RTG / MPG"] if rtg else []),
                 rows)))
    report.add_figure("fig3b_query_time", F.query_time_figure(out), caption="Fig. 3b analog: time to generalize one query.")
    if rtg:
        i, r = _at_compare_n(out, config), out["ratio_rtg_over_mpg"]
        report.add_comparison_row("query time RTG / MPG", "MPG much faster; gap grows with N",
                                  f"{r[i]:.0f}x at N={ns[i]}, {r[-1]:.0f}x at N={ns[-1]} (MPG "
                                  f"{1e6 * out['mpg_s'][i]:.0f} us, RTG {1e3 * out['rtg_s'][i]:.1f} ms)",
                                  "median per query")


def _loo_note(out: dict, logs: dict, config: dict, trajectory: dict | None) -> str:
    """Why the leave-one-out scores differ from the errors between the training points, as far
    as the numbers show it."""
    on_face, ls = logs["loo"]["train_query_on_box_face"], 100 * np.asarray(logs["loo"]["mpg_length_scales_m"])
    i = _at_compare_n(out, config)
    n, mpg = out["n_basis"][i], out["mpg"]["cartesian_mm"][i]
    text = (f"A left-out query lies on the lattice, its nearest neighbours {100 * config['train_spacing']:g} cm away; "
            f"{int(np.sum(on_face))} of the {len(on_face)} lie on the faces of the box (a one-sided neighbourhood); "
            f"kernel length scales {ls[0]:.1f}, {ls[1]:.1f}, {ls[2]:.1f} cm (x, y, z).")
    between = (trajectory or {}).get("at_compare_n", {}).get("mpg")
    if between is not None and n == config["compare_n_basis"] and mpg <= between["cartesian_mm"]:
        text += f" For MPG this is no harder than the cell centres of 3.1c ({between['cartesian_mm']:.3f} mm at N = {n})."
    if "rtg" in out:
        rtg = out["rtg"]["cartesian_mm"][i]
        if rtg > MUCH_LARGER * mpg:
            text += (" RTG's zero-order local average is biased to first order in the spacing where the neighbourhood "
                     f"is one-sided, hence its much larger scores ({rtg:.3f} against {mpg:.3f} mm at N = {n}).")
        same = is_flat(out["rtg"]["cartesian_mm"], tolerance=FLAT_TOLERANCE) and \
            out["mpg"]["chosen_n_basis"] > out["rtg"]["chosen_n_basis"]
        text += (" The paper's Fig. 5 has RTG and MPG close, with its Fig. 3's pattern; here the pattern over N "
                 + ("is the same (RTG flat, MPG levelling off a few N later)" if same else "differs")
                 + (" but RTG's level is higher." if rtg > mpg else "."))
    return text


def _loo_report(report, out, logs, config, trajectory) -> None:
    methods = _variants(config)
    chosen = ", ".join(f"{LABELS[m]} N = {out[m]['chosen_n_basis']} (joint-space score: "
                       f"{out[m]['chosen_n_basis_joint']})" for m in methods)
    tol = f"{100 * config['loo_tolerance']:.0f}%"
    report.add_section("3.1e Leave-one-out cross-validation vs N (Fig. 5)", key="3.1e", markdown=(
        f"Each of the {len(logs['loo']['train_query_on_box_face'])} training reaches is regenerated from the others at "
        "its own query (Eqs. 17-18; closed-form GPR leave-one-out, RTG's regression without it).\n\n"
        + _table_vs_n(out, ["dmp"] + methods) + f"\n\nLeave-one-out picks (smallest N within {tol} of the best "
        f"{config['loo_select_on']} score): {chosen}. " + _loo_note(out, logs, config, trajectory)))
    report.add_figure("fig5_leave_one_out", F.loo_figure(out, ["dmp"] + methods, methods), caption=(
        "Fig. 5 analog: leave-one-out scores, Cartesian (a) and joint (b), MPG (green), RTG (red), DMP fit of the "
        "training reaches (blue); generalization time per left-out example (c, d; rollouts and fits excluded)."))
    report.add_comparison_row("LOO-chosen N", "18 enough (sim.); 27 by LOO on the real data of 3.2",
                              ", ".join(f"{LABELS[m]} {out[m]['chosen_n_basis']}" for m in methods),
                              f"{config['loo_select_on']} score, {tol} tolerance")


def _goal_only_report(report, out, logs, config) -> None:
    kinds = [m for m in ("mpg", "rtg") if m in out] + ["goal_only", "goal_only_mpg_goal"]
    ratio = out["goal_only"]["cartesian_mm"] / out["mpg"]["cartesian_mm"]
    finding = (f"{ratio:.0f} times MPG's: the path keeps the shape of the neighbouring reach transformed in joint "
               "space, no longer the straight minimum-jerk reach" if ratio > MUCH_LARGER else
               f"{ratio:.1f} times MPG's: at this spacing the neighbouring reach is close to the true one")
    report.add_section("3.1f Goal-only baseline (Fig. 4)", key="3.1f", markdown=(
        f"At each of the {out['n_queries']} cell-centre queries the nearest training DMP (N = {out['n_basis']}) keeps "
        "its weights and duration and gets the true IK goal, or MPG's goal, against the true reach (Eq. 17). With only "
        f"the goal changed the shape error is {finding} (paper: the shape is not retained; with an obstacle this "
        "almost always collides).\n\n" + _table(["", "mean Cartesian (mm)", "max (mm)", "joint (rad)"], [
            [LABELS[k], f"{out[k]['cartesian_mm']:.2f}", f"{out[k]['cartesian_max_mm']:.2f}",
             f"{out[k]['joint_rad']:.2e}"] for k in kinds])))
    report.add_figure("fig4_goal_only", F.goal_only_figure(logs["goal_only"], logs["training"]), caption=(
        "Fig. 4 analog: true reaches (blue), MPG (green), RTG (red), nearest training DMP with only its goal changed "
        f"(black, dashed), N = {out['n_basis']}; Cartesian paths (a), joints (b-e)."))
    report.add_comparison_row(
        "goal-only DMP keeps the shape?", "no (shape lost)",
        f"shape error goal-only {out['goal_only']['cartesian_mm']:.1f} mm vs MPG {out['mpg']['cartesian_mm']:.2f} mm"
        + (f", RTG {out['rtg']['cartesian_mm']:.2f} mm" if "rtg" in out else ""),
        f"N={out['n_basis']}, mean over {out['n_queries']} queries")


def _notes_section(report, numbers: dict, config: dict) -> None:
    """A closing section: where and why the reproduction differs from the paper."""
    items = ["**Frame, IK.** The paper's box is in \"the robot's own frame\"; "
             + ("in our HOAP-3 CHEST frame it is out of reach, so " if _unreachable_in_C(config)[0] else "")
             + f"we use that frame shifted by {_v(config['p_CR'], 2)} m and an IK converged to the solution closest "
             "to a rest posture; the paper's frame, start and IK solution are unknown, and the numbers depend on them "
             "through the non-linear map from the query to the joint goal (3.1a)."]
    g, a = numbers.get("goal_error"), numbers.get("trajectory_error", {}).get("at_compare_n", {})
    if g and g.get("all_parameter_ml"):
        items.append(f"**Goal error** {g['mean_mm']:.2f} mm (paper 0.8 mm) with the hyperparameters by ML on "
                     + ("(tau, g)" if g["hyperparams_from"] == "goal" else "all parameters")
                     + f", {g['all_parameter_ml']['mean_mm']:.2f} mm by ML on all parameters (MPG.fit's default; "
                     "3.1b): the paper does not say which outputs it used.")
    if "rtg" in a and a["rtg"]["cartesian_mm"] > a["mpg"]["cartesian_mm"]:
        items.append(f"**RTG less accurate than MPG** ({a['rtg']['cartesian_mm']:.2f} against "
                     f"{a['mpg']['cartesian_mm']:.2f} mm at N = {config['compare_n_basis']}; paper: RTG slightly "
                     "better): our RTG's zero-order local average of forcing terms (3.1c, 3.1e).")
    finding = _query_time_finding(numbers.get("query_time", {}))
    if finding and finding != _PAPER_TIME:
        items.append(f"**Query time.** {finding} (paper: MPG much faster, the gap grows with N; 3.1d).")
    report.add_section("3.1 Differences from the paper and their reasons", key="3.1-notes",
                       markdown="\n".join(f"* {item}" for item in items))


def write_report(report: Report, result: ExperimentResult) -> None:
    """Adds the 3.1 sections (those whose numbers ``result`` holds), figures, comparison rows
    and ``summary.json`` entries "3.1a" .. "3.1f" to ``report``, from ``result`` only."""
    numbers, logs, config = result.numbers, result.logs, result.config
    writers = {"training": _training_report, "goal_error": _goal_error_report, "trajectory_error": _trajectory_report,
               "query_time": _query_time_report, "goal_only": _goal_only_report,
               "loo": lambda r, o, lg, c: _loo_report(r, o, lg, c, numbers.get("trajectory_error"))}
    for name, key in RESULTS_KEYS.items():
        if name in numbers:
            writers[name](report, numbers[name], logs, config)
            report.add_results(key, numbers[name])
    _notes_section(report, numbers, config)
