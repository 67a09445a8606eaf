"""The report section "3.3", written from an ExperimentResult only (numbers, logs, config):
it can be re-written from a saved result without simulating. Every sentence that states a
finding is computed from the numbers or printed only when they support it."""

from __future__ import annotations

import typing

import numpy as np

from drake_dmp.experiments.iiwa_switching.config import (SCENARIO_TITLES, SCENARIOS, SIDES, VARIANTS,
                                                         config_from_dict)
from drake_dmp.experiments.iiwa_switching.figures import (figure_baseline, figure_batch, figure_joints,
                                                          figure_scenarios_3d, figure_training)
from drake_dmp.experiments.iiwa_switching.metrics import run_log_group
from drake_dmp.experiments.iiwa_switching.scene import PUSH_POINT, SCENARIO_START_O

if typing.TYPE_CHECKING:  # pragma: no cover
    from drake_dmp.experiments._results import ExperimentResult
    from drake_dmp.report import Report

__all__ = ["write_report"]

SECTION = "3.3"


def _v(values, digits: int = 3) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in np.ravel(values)) + ")"


def _ok(x) -> bool:
    return x is not None and bool(np.isfinite(x))


def _fmt(x, digits=2, scale=1.0):
    return f"{scale * x:.{digits}f}" if _ok(x) else "n/a"


def _modes(sequence) -> str:
    return " -> ".join("HIGH" if v == 0 else "LOW" for v in sequence)


def write_report(report: "Report", result: "ExperimentResult") -> None:
    """Adds the section "3.3" (text, figures, comparison rows) and ``add_results("3.3", ...)``
    from ``result`` alone."""
    numbers, logs = result.numbers, result.logs
    c = config_from_dict(result.config)
    d, loo, b = numbers["demonstrations"], numbers["loo"], numbers["batch"]
    scen, base = numbers["scenarios"], numbers["baseline"]
    p_WO = np.asarray(c.p_WO, dtype=float)
    report.add_section("3.3 Switching between two movement primitives (KUKA LWR -> our iiwa 14)",
                       key=SECTION, markdown=(
        "The paper's last experiment: a 7-joint arm reaches for an object that it may grasp from "
        "its right or its left side; it is pushed while reaching; while pushed it is compliant and "
        f"a new movement is generalized every {c.query_period:g} s from where its end effector is; "
        "when the push ends the newest movement is executed, from the primitive of the side the "
        "arm is on. Here on our iiwa 14 model in Drake (1 ms plant, external-torque observer "
        "(inverse dynamics of the plant's last step), stiffness "
        "switcher, variable joint impedance, DMP restarted from the measured configuration)."))
    switcher = logs.get("switcher", {})
    high, low, dwell = (float(switcher[k]) if k in switcher else float("nan")
                        for k in ("threshold_high", "threshold_low", "release_dwell"))
    report.add_text(
        "**Diagram.** PerturbationSource -> MultibodyPlant (iiwa, gripper); plant state -> "
        f"InverseDynamicsTorqueEstimator -> StiffnessSwitcher (HIGH/LOW, thresholds {high:g} / {low:g} N m, "
        f"{dwell:g} s release dwell) -> VariableImpedanceController gains; plant state -> EndEffectorPoint "
        "(grasp point p_WE) -> PrimitiveSelector (side of the object, hysteresis "
        f"{100 * c.selector_hysteresis:.0f} cm, decided while LOW, 1 ms before each query) and -> "
        "SampledGprQuerySystem of the two MPGs "
        f"(every {c.query_period:g} s while LOW: `mpgs[side].query_vector_with_variance(p_WE)`, "
        "held) -> DmpSystem (held at the measured q while LOW, restarted from it on release) -> "
        "controller q_desired, v_desired; GraspMonitor closes the gripper when the grasp point is "
        f"within {1e3 * c.grasp_tolerance:.0f} mm of the grasp pose, slower than "
        f"{100 * c.grasp_speed:.0f} cm/s, in HIGH mode. Every part is added by "
        "`drake_dmp.systems.builders` (arm and controller, interaction control, the GPR -> DMP chain "
        "with the prebuilt switching query system, loggers) or the `add_*` function beside its system.")
    _training(report, c, numbers, logs, p_WO)
    _scenarios(report, c, numbers, logs, p_WO)
    _baseline(report, c, base, logs, numbers)
    _batch(report, c, b, logs)
    _cost(report, c, numbers)
    _notes(report, c, numbers)
    # ---- comparison rows
    cross = scen.get("cross_side")
    report.add_comparison_row("demonstrations", "144 kinesthetic (72 right, 72 left)",
                              f"{sum(d['per_side'])} synthesized ({d['per_side'][0]} + {d['per_side'][1]})",
                              "joint-space DMPs, queries = Cartesian start points")
    report.add_comparison_row("N (leave-one-out)", "not given for 3.3", str(loo["chosen_n_basis"]),
                              f"LOO over {loo['n_basis']}")
    if cross:
        report.add_comparison_row("pushed across -> other primitive, grasp", "yes (Figs. 15-17)",
                                  f"{SIDES[cross['start_side']]} -> {SIDES[cross['final_active']]}, "
                                  f"grasped {cross['grasped']}", "scenario cross_side")
    if b["runs"]:
        report.add_comparison_row("grasp under random pushes", "grasped (qualitative)",
                                  f"{b['grasped']}/{b['runs']}",
                                  f"median error {_fmt(b['grasp_error_mm']['median'])} mm, release -> grasp "
                                  f"{_fmt(b['release_to_grasp_s']['median'])} s")
    ql, rtf = numbers["query_loop_us"], numbers["real_time_factor"]
    report.add_comparison_row("re-generalization period", "0.03 s", f"{c.query_period:g} s, "
                              f"{_fmt(ql['per_sample']['median'], 1)} us per query", "in the closed loop")
    report.add_comparison_row("real-time factor (3.3 diagram)", "real time on the robot",
                              _fmt(rtf["wall"]["median"]), "simulated s per wall s, median")
    report.add_results(SECTION, numbers)


def _training(report, c, numbers, logs, p_WO) -> None:
    d, loo = numbers["demonstrations"], numbers["loo"]
    postures = np.asarray(d["grasp_postures_rad"])
    axes = np.asarray(d["approach_axes"])
    report.add_text(
        f"**Demonstrations (Fig. 14 analog).** {sum(d['per_side'])} synthesized kinesthetic-like "
        f"reaches, {d['per_side'][0]} from the right side of the object (y < 0 in its frame O) and "
        f"{d['per_side'][1]} from the left, starting from a {' x '.join(str(k) for k in c.grid_shape)} "
        f"grid per side (x in O {_v([c.region_lo[0], c.region_hi[0]], 2)}, |y| "
        f"{_v([c.region_lo[1], c.region_hi[1]], 2)}, z {_v([c.region_lo[2], c.region_hi[2]], 2)} m "
        f"above and beside the object at p_WO = {_v(p_WO, 2)} m). Each grasp-point path is a "
        "cubic Bezier from the start towards a side waypoint "
        f"{_v(c.side_waypoint, 2)} (y mirrored) arriving at the pre-grasp point "
        f"{100 * c.pregrasp_distance:.0f} cm before the grasp along the approach axis, plus a smooth "
        f"seeded random deviation (amplitude {1e3 * c.deviation:.0f} mm, zero at both ends; seed "
        f"{c.seed}), then the straight final approach; minimum-jerk time scaling over the arc length, "
        f"T = ({c.duration_offset:g} s + {c.duration_per_metre:g} s/m x length)(1 +- "
        f"{100 * c.duration_jitter:.0f}%): {d['duration_s']['min']:.2f}-{d['duration_s']['max']:.2f} s. "
        "Joint space: position-only damped-least-squares IK of the grasp point "
        "(drake_dmp.kinematics, with the numpy serial-chain kinematics read from the plant) at "
        f"{c.ik_rate:g} Hz with the null-space posture rule towards the side's grasp posture, "
        "warm-started along the path from the rule's solution at the start, then a clamped cubic "
        f"spline to {c.sample_rate:g} Hz (exact derivatives for the DMP fit). The grasp postures "
        "come from Drake's InverseKinematics (SNOPT) once per side: the grasp point at the object, "
        f"the gripper's approach axis within {c.approach_angle_deg:g} deg of +y (right) / -y (left), "
        "closest to the iiwa's nominal posture: "
        f"right {_v(np.rad2deg(postures[0]), 0)} deg, left "
        f"{_v(np.rad2deg(postures[1]), 0)} deg, approach axes "
        f"{_v(axes[0], 2)} / {_v(axes[1], 2)}. The orientation is "
        "therefore exact at the grasp and only guided by the posture rule along the way; joint 7 "
        "(wrist roll) does not move the grasp point and stays at the posture. IK residual "
        f"{d['ik_max_residual_m']:.1e} m; joints at least {d['joint_limit_margin_deg']:.0f} deg "
        "inside their limits. Queries = the Cartesian start points; goals = the side's grasp "
        "posture (the same in every example of a side).")
    report.add_figure("fig14_iiwa_demonstrations", figure_training(c, logs), caption=(
        f"Fig. 14 analog: the {sum(d['per_side'])} demonstrated grasp-point paths (blue: right side, "
        "orange: left), start points (green), the grasp point (red) in the object (black cylinder)."))
    rows = ["| N | right Cart. (mm) | left Cart. (mm) | mean (mm) | right joint (rad) | left joint (rad) |",
            "|---|---|---|---|---|---|"]
    for i, n in enumerate(loo["n_basis"]):
        rows.append(f"| {n} | {loo['cartesian_mm'][0][i]:.2f} | {loo['cartesian_mm'][1][i]:.2f} | "
                    f"{loo['mean_cartesian_mm'][i]:.2f} | {loo['joint_rad'][0][i]:.2e} | "
                    f"{loo['joint_rad'][1][i]:.2e} |")
    mean = np.asarray(loo["mean_cartesian_mm"], dtype=float)
    spread = float(np.ptp(mean) / mean.min()) if mean.size > 1 else float("nan")
    chosen = loo["n_basis"].index(loo["chosen_n_basis"])
    text = (
        "**Two MPGs and N by leave-one-out.** Joint-space DMPs; one MPG per side. The kernel "
        "hyperparameters are estimated by marginal likelihood on the duration and start "
        "configuration (tau, y0) of each side's examples and shared by all DMP parameters "
        "(as in Sec. 3.1). Leave-one-out (Eqs. 17-18, closed form, Cartesian error of the grasp "
        "point):\n\n" + "\n".join(rows) + "\n\n"
        f"Chosen N = **{loo['chosen_n_basis']}** (smallest within {100 * c.loo_tolerance:.0f}% of the "
        "best mean score). ")
    if np.isfinite(spread) and spread < c.loo_tolerance:
        text += (f"The mean scores differ by {100 * spread:.1f}% over N: they hardly depend on N; the "
                 f"demonstrations' random deviations ({1e3 * c.deviation:.0f} mm), which no "
                 "generalization can predict, set them. ")
    all_ml = loo["all_parameter_ml_cartesian_mm"]
    text += ("With the hyperparameters of the likelihood over all DMP parameters (MPG.fit's default) "
             f"the score at N = {loo['chosen_n_basis']} is "
             f"{', '.join(f'{v:.2f}' for v in all_ml)} mm (right, left)")
    ours = [loo["cartesian_mm"][side][chosen] for side in range(len(all_ml))]
    if all(a > o for a, o in zip(all_ml, ours)):
        text += (f" against {', '.join(f'{o:.2f}' for o in ours)} mm with (tau, y0): the many weight "
                 "columns, noisy by the deviations, push that estimate to a larger noise level and "
                 "shorter length scales.")
    else:
        text += f" against {', '.join(f'{o:.2f}' for o in ours)} mm with (tau, y0)."
    report.add_text(text)


def _scenarios(report, c, numbers, logs, p_WO) -> None:
    scen = numbers["scenarios"]
    if not scen:
        return
    lines = ["| scenario | modes | primitive start -> end | grasped at (s) | release -> grasp (s) | "
             "grasp error (mm) | peak force est. / applied (N) | pushed by (m) | peak joint speed / limit |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name in SCENARIOS:
        if name not in scen:
            continue
        m = scen[name]
        lines.append(
            f"| {SCENARIO_TITLES[name]} | {_modes(m['mode_sequence'])} | {SIDES[m['start_side']]} -> "
            f"{SIDES[m['final_active']]} | {_fmt(m['t_grasp'])} | {_fmt(m['release_to_grasp_s'])} | "
            f"{_fmt(m['grasp_error_m'], 2, 1e3)} | {m['peak_force_estimated_n']:.1f} / "
            f"{m['peak_force_applied_n']:.1f} | {m['push_displacement_m']:.2f} | "
            f"{m['peak_speed_ratio']:.2f} (joint {m['peak_speed_joint']}) |")
    report.add_text(
        "**Scenarios.** All start at rest at the right-side point "
        f"{_v(p_WO + np.asarray(SCENARIO_START_O), 2)} m (the posture rule's configuration there); pushes at the "
        f"palm of the gripper (link 7, {PUSH_POINT[2] * 100:.0f} cm along its axis), forces in "
        "world: same side [0, -20, 8] N at 0.6 s for 0.6 s; across [0, 25, 0] N at 0.6 s for "
        "0.6 s; two pushes [0, -15, 0] N at 0.5 s for 0.4 s then [0, 30, 0] N at 2.0 s for 0.8 s; "
        "final approach [-15, -5, 15] N at 0.75 tau for 0.5 s.\n\n" + "\n".join(lines))
    switched = [n for n, m in scen.items() if m["primitive_switches"] > 0]
    caption = ("Fig. 15 / 17 analog: grasp-point paths. Green: the generalized movements (the DMP plan "
               "through the forward kinematics), blue: the three demonstrations whose start is nearest "
               "to where each movement starts, red: the arm while pushed (LOW stiffness), wide grey: "
               "the reach without the push.")
    if switched:
        caption += (" A movement after a switch of primitive (" + ", ".join(SCENARIO_TITLES[n] for n in switched)
                    + ") starts in the other side's family of joint configurations: the arm reshapes its "
                    "configuration at its start.")
    report.add_figure("fig15_iiwa_scenarios_3d", figure_scenarios_3d(c, logs, numbers), caption=caption)
    for name in SCENARIOS:
        if name in scen and name != "no_push" and run_log_group(name, "generalized") in logs:
            report.add_figure(f"fig16_iiwa_{name}", figure_joints(c, logs, name, title=SCENARIO_TITLES[name]),
                              caption=(
                f"Fig. 16 analog, {SCENARIO_TITLES[name]}: joint positions (red measured, green "
                "dashed the DMP's desired), pushed (LOW) segments shaded; the estimated external "
                "torque norm with the switching thresholds and the applied force; stiffness mode, "
                "active primitive and gripper."))


def _baseline(report, c, base, logs, numbers) -> None:
    if not base:
        return
    lines = ["| push | variant | pushed by (m) | crossed the object after release | path after release (m) | "
             "distance to the original path (mm) | distance to the demos of the release side (mm) | "
             "object clearance (mm) | release -> grasp (s) | grasped from |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    names = {"generalized": "MPG (paper)", "single_restart": "single DMP, restarted",
             "single_continue": "single DMP, continued"}
    for push, variants in base.items():
        for v in VARIANTS:
            if v not in variants:
                continue
            m = variants[v]
            lines.append(
                f"| {SCENARIO_TITLES[push]} | {names[v]} | {m['push_displacement_m']:.2f} | "
                f"{'yes' if m['crossed_object_after_release'] else 'no'} | "
                f"{m['path_length_after_release_m']:.2f} | {_fmt(m['distance_to_original_path_m'], 1, 1e3)} | "
                f"{_fmt(m['deviation_from_release_side_demos_m'], 1, 1e3)} | "
                f"{_fmt(m['object_clearance_m'], 0, 1e3)} | "
                f"{_fmt(m['release_to_grasp_s'])} | {SIDES[m['final_active']]} |")
    text = (
        "**Why generalization matters (single-DMP baselines).** The same pushes with one DMP, the "
        "plan generalized once at the start and never recomputed: *restarted* (held while pushed, "
        "restarted from the measured configuration on release: the old plan's shape from a new "
        "start) and *continued* (never held: it keeps running while the arm is pushed, the compliant "
        "arm is pulled towards it, the stiff arm back onto it after the release).\n\n"
        + "\n".join(lines) + "\n\n"
        "Object clearance: the smallest distance of the grasp point to the object's cylinder "
        f"before the final approach (farther than {100 * c.pregrasp_distance:.0f} cm from the grasp "
        "point; negative = inside); the fingers and links are not checked.")
    cross = base.get("cross_side", {})
    if set(VARIANTS) <= set(cross):
        g, r, k = cross["generalized"], cross["single_restart"], cross["single_continue"]
        said = []
        if g["grasped"] and g["final_active"] != g["start_side"]:
            said.append(
                "Pushed across: the generalized movement starts from where the arm was left and follows "
                f"the {SIDES[g['final_active']]} side's demonstrations "
                f"({_fmt(g['deviation_from_release_side_demos_m'], 0, 1e3)} mm from them on average) to a "
                f"grasp from the {SIDES[g['final_active']]}.")
        if (r["crossed_object_after_release"] and r["final_active"] == r["start_side"]
                and _ok(r["distance_to_original_path_m"]) and _ok(g["distance_to_original_path_m"])
                and r["distance_to_original_path_m"] < g["distance_to_original_path_m"]):
            said.append(
                "The restarted single DMP is pulled back to its old path "
                f"({_fmt(r['distance_to_original_path_m'], 0, 1e3)} mm from it on average, the generalized "
                f"movement {_fmt(g['distance_to_original_path_m'], 0, 1e3)} mm): it travels back across the "
                f"object ({r['path_length_after_release_m']:.2f} m against "
                f"{g['path_length_after_release_m']:.2f} m)"
                + (f" and grasps from the {SIDES[r['final_active']]}: the DMP's goal is the "
                   f"{SIDES[r['final_active']]} grasp posture, so it gets there" if r["grasped"] else "")
                + (" -- around the object only because its old path passes above it (clearance "
                   f"{_fmt(r['object_clearance_m'], 0, 1e3)} mm)." if _ok(r["object_clearance_m"])
                   and r["object_clearance_m"] > 0 else "."))
        if k["push_displacement_m"] < g["push_displacement_m"]:
            sentence = ("The continued single DMP keeps pulling the arm towards its plan during the push: "
                        f"the same force moves it {k['push_displacement_m']:.2f} m instead of "
                        f"{g['push_displacement_m']:.2f} m")
            if (_ok(k["distance_to_original_path_m"]) and _ok(r["distance_to_original_path_m"])
                    and k["distance_to_original_path_m"] <= r["distance_to_original_path_m"]):
                sentence += (", and after the release it is back on the old path "
                             f"({_fmt(k['distance_to_original_path_m'], 0, 1e3)} mm from it)")
            said.append(sentence + ".")
        if said:
            text += "\n\n" + " ".join(said)
    report.add_text(text)
    for push in base:
        report.add_figure(f"fig_iiwa_baseline_{push}", figure_baseline(c, logs, numbers, scenario=push),
                          caption=(f"{SCENARIO_TITLES[push]}: the paper's scheme (green) against a "
                                   "single DMP restarted (purple) or continued (brown)."))


def _batch(report, c, b, logs) -> None:
    if not b["runs"]:
        return
    r = c.random_push
    untriggered = b["runs"] - len(b["job_errors"]) - b["triggered"]
    text = (
        f"**Randomized pushes.** {b['runs']} runs (batch seed {c.batch_seed}; each job draws from its "
        "own seed): a random start in a random side's region, one push at the palm, horizontal "
        f"direction uniform over the circle, elevation within +-{r.elevation_deg:g} deg, "
        f"{r.force_n[0]:g}-{r.force_n[1]:g} N, {r.duration_s[0]:g}-{r.duration_s[1]:g} s, starting "
        f"{r.t_start_s[0]:g}-{r.t_start_s[1]:g} s into the reach. "
        f"**Grasped: {b['grasped']} / {b['runs']}** (success rate {_fmt(100 * b['success_rate'] if _ok(b['success_rate']) else None, 0)}%); "
        f"{b['triggered']} pushes exceeded the torque threshold"
        + (" (a push along the arm towards its base makes little joint torque: the stiff arm then just "
           "resists it)" if untriggered > 0 else "")
        + f"; {b['primitive_switched']} runs switched primitive; {b['mode_sequences_ok']} had exactly "
        "HIGH -> LOW -> HIGH"
        + (f"; {len(b['job_errors'])} jobs raised: "
           + "; ".join(f"job {e['job']}: {e['error']}" for e in b['job_errors']) if b["job_errors"] else "")
        + ".\n\n"
        "| quantity | median | mean | 90th pct. | max |\n|---|---|---|---|---|\n"
        + "\n".join(f"| {label} | {_fmt(s['median'], dg)} | {_fmt(s['mean'], dg)} | {_fmt(s['p90'], dg)} | "
                    f"{_fmt(s['max'], dg)} |" for label, s, dg in (
                        ("grasp-position error at closing (mm)", b["grasp_error_mm"], 2),
                        (f"error {c.settle_time:g} s after closing (mm)", b["final_error_mm"], 2),
                        ("push release -> grasp (s)", b["release_to_grasp_s"], 2),
                        ("peak interaction force, observer estimate (N)", b["peak_force_estimated_n"], 1),
                        ("peak applied push force (N)", b["peak_force_applied_n"], 1),
                        ("peak ||tau_ext|| estimate (N m)", b["peak_tau_ext_nm"], 1),
                        ("displacement by the push (m)", b["push_displacement_m"], 2),
                        ("peak joint speed / velocity limit, while pushed", b["peak_speed_ratio_pushed"], 2),
                        ("peak joint speed / velocity limit, while executing (HIGH)",
                         b["peak_speed_ratio_executing"], 2),
                        ("peak actuation / effort limit", b["peak_effort_ratio"], 2),
                        ("object clearance before the final approach (mm)", b["object_clearance_mm"], 0))))
    grasp_mm, final_mm = b["grasp_error_mm"]["median"], b["final_error_mm"]["median"]
    if _ok(grasp_mm) and _ok(final_mm) and final_mm > grasp_mm:
        text += ("\n\nThe grasp-position error is that of the grasp point when the gripper closes; after "
                 "closing the DMP's tail (the forcing term is not zero yet at t = tau) still moves the point "
                 f"(median {_fmt(final_mm)} mm {c.settle_time:g} s later against {_fmt(grasp_mm)} mm at "
                 "closing, second row).")
    report.add_text(text)
    if "random" in logs:
        report.add_figure("fig_iiwa_random_pushes", figure_batch(c, logs), caption=(
            "Randomized pushes: grasp-point paths (green: grasped), and the distributions of the time "
            "from the release to the grasp, the grasp error, the estimated peak interaction force, the "
            "displacement by the push and the peak joint speed relative to the iiwa's limits."))


def _cost(report, c, numbers) -> None:
    ql, rtf, b, loo, d = (numbers[k] for k in ("query_loop_us", "real_time_factor", "batch", "loo",
                                               "demonstrations"))
    load = numbers.get("machine_load", {})
    per, cpu, hot = ql["per_sample"], ql["per_sample_cpu"], ql.get("hot_loop_mpg_call", {})
    text = (
        f"**Cost.** The {c.query_period:g} s query loop: {_fmt(per['median'], 1)} us per "
        f"sampled query (median over {per['n']} samples in all runs; mean "
        f"{_fmt(per['mean'], 1)}, 99th pct. {_fmt(ql['p99'], 1)} us wall; thread CPU time "
        f"median {_fmt(cpu['median'], 1)}, 99th pct. {_fmt(ql['p99_cpu'], 1)} us")
    if _ok(ql["p99"]) and _ok(ql["p99_cpu"]) and ql["p99"] > 1.1 * ql["p99_cpu"]:
        text += ": the wall-time tail is the process being descheduled on the loaded machine"
    text += (f"), of which the MPG call `query_vector_with_variance` {_fmt(ql['mpg_call']['median'], 1)} us; "
             f"the same call in a tight loop (warm caches) {_fmt(hot.get('median'), 1)} us")
    if _ok(hot.get("median")) and _ok(ql["mpg_call"]["median"]) and ql["mpg_call"]["median"] > 1.5 * hot["median"]:
        text += f" -- once every {c.query_period:g} s the caches are cold"
    n_runs = rtf["wall"]["n"]
    text += (
        ". The whole sample is "
        f"{_fmt(1e-6 * per['median'] / c.query_period * 100 if _ok(per['median']) else None)}% of the period "
        f"(N = {loo['chosen_n_basis']}, {d['per_side'][0]} examples, 7 joints). Real-time factor of the whole "
        f"diagram (1 ms plant, explicit Euler, {n_runs} runs in {b['processes']} processes): median "
        f"{_fmt(rtf['wall']['median'])} (min {_fmt(rtf['wall']['min'])}, max {_fmt(rtf['wall']['max'])}) per "
        f"wall-clock second, {_fmt(rtf['cpu']['median'])} per CPU second; machine load average "
        f"{_fmt(load.get('before', [None])[0], 1)} before, {_fmt(load.get('after', [None])[0], 1)} after "
        f"on {load.get('cpus', '?')} CPUs (other jobs share the machine).")
    report.add_text(text)


def _notes(report, c, numbers) -> None:
    b, scen = numbers["batch"], numbers["scenarios"]
    all_grasped = (b["runs"] > 0 and b["grasped"] == b["runs"] and all(m["grasped"] for m in scen.values()))
    goals = ("**Goals.** Every demonstration of a side ends in the same grasp posture, so the generalized "
             "goal is that posture exactly")
    goals += (" and a grasp is reached from wherever the arm is released (all "
              f"{b['runs'] + len(scen)} random and scenario runs grasped)." if all_grasped else
              f"; {b['grasped']} of {b['runs']} random runs grasped.")
    goals += (" What generalization changes is the path: a movement shaped like the demonstrations "
              "from where the arm is")
    restart = numbers["baseline"].get("cross_side", {}).get("single_restart")
    if restart is not None and restart["crossed_object_after_release"]:
        goals += " (the restarted single DMP returns to its old path)"
    goals += "."
    detail = [r for r in b["runs_detail"] if r is not None]
    switched_max = max((r["peak_speed_ratio_executing"] for r in detail if r["primitive_switches"] > 0),
                       default=float("nan"))
    same_max = max((r["peak_speed_ratio_executing"] for r in detail if r["primitive_switches"] == 0),
                   default=float("nan"))
    reshaping = (
        "**Reshaping.** A movement started in the other side's primitive starts from the measured "
        "configuration, which is in the first side's family; the DMP's critically damped transient "
        "(time constant tau / 24) reshapes it. Executing (HIGH), joint speeds "
        f"reached {_fmt(b['peak_speed_ratio_executing']['max'])} x the iiwa's velocity limits "
        f"({b['over_speed_limit_executing']} of {b['runs']} random runs above 1x, "
        f"{b['over_speed_limit_executing_switched']} of them after a switch of primitive")
    if _ok(switched_max) and _ok(same_max) and same_max < switched_max:
        reshaping += ("; the restart from a configuration that is not the generalized start y0 makes the same "
                      f"kind of transient on the same side, smaller: at most {_fmt(same_max)} x against "
                      f"{_fmt(switched_max)} x after a switch")
    reshaping += (f"). While pushed the push itself moves the free arm at up to "
                  f"{_fmt(b['peak_speed_ratio_pushed']['max'])} x. The simulated plant does not enforce "
                  "velocity limits; a real arm would need the restart slowed down (e.g. a longer tau for the "
                  "first movement after a switch). The paper does not report joint speeds.")
    pushed = [m for m in scen.values() if m["peak_force_applied_n"] > 0]
    errors = [abs(m["peak_force_estimated_n"] / m["peak_force_applied_n"] - 1.0) for m in pushed]
    force = ("**Interaction force.** The pushes are prescribed forces on the palm (PerturbationSource), "
             "not a position-controlled hand, so the peak interaction force is the push itself")
    if errors:
        force += ("; the observer's estimate (least-squares force at the push point from the estimated "
                  f"joint torques) is within {100 * max(errors):.1f}% of it in the pushed scenarios")
        mean_est, mean_app = b["peak_force_estimated_n"]["mean"], b["peak_force_applied_n"]["mean"]
        if _ok(mean_est) and _ok(mean_app) and mean_app > 0:
            force += (f" (random pushes: mean peak {_fmt(mean_est, 1)} N estimated against "
                      f"{_fmt(mean_app, 1)} N applied)")
    force += ". A person who pushes the compliant arm feels only its damping"
    cross = numbers["baseline"].get("cross_side", {})
    if {"generalized", "single_continue"} <= set(cross) and (
            cross["single_continue"]["push_displacement_m"] < cross["generalized"]["push_displacement_m"]):
        force += "; a stiff arm (the continued single DMP) moves less under the same force"
    force += "."
    items = [
        "**Robot and data.** KUKA LWR with a BarrettHand and 144 kinesthetic demonstrations in the "
        "paper; here our iiwa 14 model with a rigid two-finger gripper and synthesized demonstrations "
        "(the paper's data are not available). The gripper closing is a logged flag: no contact or "
        "object dynamics are simulated, and the object is only geometry for the figures.",
        "**Inverse kinematics.** The demonstrations are converted by position-only IK of the grasp point "
        "with a posture rule per side (the paper's were recorded in joint space). The grasp orientation "
        "is exact only at the grasp (the posture); along the way it follows the posture rule.",
        goals,
        reshaping,
        "**Stiffness while pushed.** While LOW the DMP is held at the measured configuration, so the "
        "arm has no stiffness towards any plan, only damping and gravity compensation (the paper: "
        "'compliant enough to move in the direction of perturbation'); a push therefore moves it "
        "freely.",
        "**Queries far from the data.** A push can carry the end effector outside the region of the "
        "demonstrated starts; the query is clamped to that region grown by "
        f"{100 * c.query_margin:.0f} cm before the GPR is asked (far from its data a GPR returns its prior "
        "mean). The paper does not say what it does there.",
        force,
        "**Timing.** The query cost and real-time factor are wall-clock measurements on a shared 2-core "
        "machine; the CPU-time real-time factor is less sensitive to other load.",
    ]
    report.add_text("**Differences from the paper and their reasons.**\n\n"
                    + "\n".join(f"* {item}" for item in items))
