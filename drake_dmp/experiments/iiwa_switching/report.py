"""The report section "3.3" from an ExperimentResult only; a finding is printed only when the numbers support it."""

from __future__ import annotations

import numpy as np

from drake_dmp.experiments.iiwa_switching.config import SCENARIO_TITLES, SCENARIOS, SIDES, VARIANTS, config_from_dict
from drake_dmp.experiments.iiwa_switching.figures import (VARIANT_STYLE, figure_baseline, figure_batch, figure_joints,
                                                          figure_scenarios_3d, figure_training)
from drake_dmp.experiments.iiwa_switching.metrics import run_log_group
from drake_dmp.experiments.iiwa_switching.scene import PUSH_POINT, SCENARIO_START_O

__all__ = ["write_report"]

SECTION = "3.3"


def _v(values, digits: int = 3) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in np.ravel(values)) + ")"


def _ok(x) -> bool:
    return x is not None and bool(np.isfinite(x))


def _fmt(x, digits=2, scale=1.0):
    return f"{scale * x:.{digits}f}" if _ok(x) else "n/a"


def _mm(x, digits=0):
    return _fmt(x, digits, 1e3)


def _push(p) -> str:
    start = " + ".join([f"{p.t_start:g} s"] * bool(p.t_start or not p.t_start_tau) + [f"{p.t_start_tau:g} tau"] * bool(
        p.t_start_tau))
    return f"[{', '.join(f'{f:g}' for f in p.force_W)}] at {start} for {p.duration:g} s"


def _table(header, rows) -> str:
    return "\n".join(["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
                     + ["| " + " | ".join(str(x) for x in row) + " |" for row in rows])


def write_report(report, result) -> None:
    """Adds section "3.3" (text, figures, comparison rows, ``add_results``) from ``result`` alone."""
    numbers, logs, c = result.numbers, result.logs, config_from_dict(result.config)
    d, loo, b, scen = numbers["demonstrations"], numbers["loo"], numbers["batch"], numbers["scenarios"]
    sw = {k: float(logs.get("switcher", {}).get(k, np.nan)) for k in ("threshold_high", "threshold_low",
                                                                        "release_dwell")}
    report.add_section("3.3 Switching between two movement primitives (KUKA LWR -> our iiwa 14)", key=SECTION,
                       markdown=(
        "The arm reaches for an object it may grasp from either side and is pushed meanwhile; pushed, it is compliant "
        f"and a new movement is generalized every {c.query_period:g} s from where it is, by the MPG of its side, and "
        "executed from the measured configuration on release (`builders.add_switching_primitives`: 1 ms plant, "
        f"torque observer, stiffness switcher {sw['threshold_high']:g} / {sw['threshold_low']:g} N m with "
        f"{sw['release_dwell']:g} s dwell, side hysteresis {100 * c.selector_hysteresis:.0f} cm, gripper closing "
        f"within {1e3 * c.grasp_tolerance:.0f} mm, slower than {100 * c.grasp_speed:.0f} cm/s, in HIGH mode)."))
    _training(report, c, d, loo, logs)
    _scenarios(report, c, scen, logs, numbers)
    _baseline(report, c, numbers["baseline"], logs, numbers)
    _batch(report, c, b, logs)
    _cost(report, c, numbers)
    _notes(report, c, numbers)
    cross, ql, rtf = scen.get("cross_side"), numbers["query_loop_us"], numbers["real_time_factor"]
    rows = [("demonstrations", "144 kinesthetic (72 right, 72 left)", f"{sum(d['per_side'])} synthesized "
             f"({d['per_side'][0]} + {d['per_side'][1]})", "joint-space DMPs, queries = Cartesian start points"),
            ("N (leave-one-out)", "not given for 3.3", str(loo["chosen_n_basis"]), f"LOO over {loo['n_basis']}")]
    if cross:
        rows.append(("pushed across -> other primitive, grasp", "yes (Figs. 15-17)", f"{SIDES[cross['start_side']]} "
                     f"-> {SIDES[cross['final_active']]}, grasped {cross['grasped']}", "scenario cross_side"))
    if b["runs"]:
        rows.append(("grasp under random pushes", "grasped (qualitative)", f"{b['grasped']}/{b['runs']}",
                     f"median error {_fmt(b['grasp_error_mm']['median'])} mm, release -> grasp "
                     f"{_fmt(b['release_to_grasp_s']['median'])} s"))
    rows += [("re-generalization period", "0.03 s", f"{c.query_period:g} s, {_fmt(ql['per_sample']['median'], 1)} us "
              "per query", "in the closed loop"),
             ("real-time factor (3.3 diagram)", "real time on the robot", _fmt(rtf["wall"]["median"]),
              "simulated s per wall s, median")]
    for row in rows:
        report.add_comparison_row(*row)
    report.add_results(SECTION, numbers)


def _training(report, c, d, loo, logs) -> None:
    postures = np.rad2deg(np.asarray(d["grasp_postures_rad"]))
    report.add_text(
        f"**Demonstrations (Fig. 14 analog).** {d['per_side'][0]} per side (right: y < 0) from a "
        f"{' x '.join(str(k) for k in c.grid_shape)} grid of starts (the queries): a Bezier path around the object to "
        f"{100 * c.pregrasp_distance:.0f} cm before the grasp, {1e3 * c.deviation:.0f} mm deviation, minimum-jerk "
        f"timing (T = {d['duration_s']['min']:.2f}-{d['duration_s']['max']:.2f} s); IK with a posture rule towards the "
        f"side's grasp posture (approach within {c.approach_angle_deg:g} deg of +-y: right {_v(postures[0], 0)}, left "
        f"{_v(postures[1], 0)} deg; residual {d['ik_max_residual_m']:.1e} m, >= {d['joint_limit_margin_deg']:.0f} deg "
        "inside the limits).")
    report.add_figure("fig14_iiwa_demonstrations", figure_training(c, logs), caption=(
        f"Fig. 14 analog: the {sum(d['per_side'])} demonstrated grasp-point paths (blue: right side, orange: "
        "left), start points (green), the grasp point (red) in the object (black cylinder)."))
    mean = np.asarray(loo["mean_cartesian_mm"], dtype=float)
    rows = [[n, *(f"{loo['cartesian_mm'][s][i]:.2f}" for s in (0, 1)), f"{mean[i]:.2f}",
             *(f"{loo['joint_rad'][s][i]:.2e}" for s in (0, 1))] for i, n in enumerate(loo["n_basis"])]
    text = ("**Two MPGs, N by leave-one-out** (Eqs. 17-18, Cartesian error of the grasp point; kernel "
            "hyperparameters from the likelihood of each side's (tau, y0)):\n\n"
            + _table(["N", "right Cart. (mm)", "left Cart. (mm)", "mean (mm)", "right joint (rad)",
                      "left joint (rad)"], rows)
            + f"\n\nChosen N = **{loo['chosen_n_basis']}** (smallest within {100 * c.loo_tolerance:.0f}% of the best). ")
    spread = float(np.ptp(mean) / mean.min()) if mean.size > 1 else float("nan")
    if np.isfinite(spread) and spread < c.loo_tolerance:
        text += (f"The scores differ by {100 * spread:.1f}% over N: the demonstrations' random deviations, "
                 "which no generalization can predict, set them. ")
    all_ml = loo["all_parameter_ml_cartesian_mm"]
    ours = [loo["cartesian_mm"][side][loo["n_basis"].index(loo["chosen_n_basis"])] for side in range(len(all_ml))]
    text += (f"The likelihood over all parameters (MPG.fit's default) gives {', '.join(f'{v:.2f}' for v in all_ml)} "
             f"mm (right, left), (tau, y0) {', '.join(f'{o:.2f}' for o in ours)} mm")
    report.add_text(text + (": the many noisy weight columns push it to more noise and shorter length scales."
                            if all(a > o for a, o in zip(all_ml, ours)) else "."))


def _scenarios(report, c, scen, logs, numbers) -> None:
    if not scen:
        return
    rows = [[SCENARIO_TITLES[n], "; ".join(_push(p) for p in c.scenario_pushes[n]) or "none",
             " -> ".join("HIGH" if v == 0 else "LOW" for v in m["mode_sequence"]),
             f"{SIDES[m['start_side']]} -> {SIDES[m['final_active']]}", _fmt(m["t_grasp"]),
             _fmt(m["release_to_grasp_s"]), _mm(m["grasp_error_m"], 2),
             f"{m['peak_force_estimated_n']:.1f} / {m['peak_force_applied_n']:.1f}", f"{m['push_displacement_m']:.2f}",
             f"{m['peak_speed_ratio']:.2f} (joint {m['peak_speed_joint']})"]
            for n, m in ((n, scen[n]) for n in SCENARIOS if n in scen)]
    report.add_text(
        f"**Scenarios.** From rest at {_v(np.asarray(c.p_WO) + SCENARIO_START_O, 2)} m (right side); pushes at "
        f"the palm (link 7, {100 * PUSH_POINT[2]:.0f} cm along its axis; tau: the initial plan's duration).\n\n"
        + _table(["scenario", "pushes (N, in world)", "modes", "primitive start -> end", "grasped at (s)",
                  "release -> grasp (s)", "grasp error (mm)", "peak force est. / applied (N)", "pushed by (m)",
                  "peak joint speed / limit"], rows))
    switched = [SCENARIO_TITLES[n] for n, m in scen.items() if m["primitive_switches"] > 0]
    report.add_figure("fig15_iiwa_scenarios_3d", figure_scenarios_3d(c, logs, numbers), caption=(
        "Fig. 15 / 17 analog: grasp-point paths. Green: the generalized movements (FK of the DMP plan), blue: the "
        "3 demonstrations nearest to where each starts, red: pushed (LOW), wide grey: the reach without the push." + (
            f" After a switch of primitive ({', '.join(switched)}) the movement starts in the other side's family "
            "of configurations: the arm reshapes at its start." if switched else "")))
    for name in SCENARIOS:
        if name in scen and name != "no_push" and run_log_group(name, "generalized") in logs:
            report.add_figure(f"fig16_iiwa_{name}", figure_joints(c, logs, name, title=SCENARIO_TITLES[name]), caption=(
                f"Fig. 16 analog, {SCENARIO_TITLES[name]}: joints (red measured, green dashed the DMP; LOW shaded), "
                "external torque estimate with the thresholds, applied force; mode, primitive, gripper."))


def _baseline(report, c, base, logs, numbers) -> None:
    if not base:
        return
    rows = [[SCENARIO_TITLES[push], VARIANT_STYLE[v][1], f"{m['push_displacement_m']:.2f}",
             "yes" if m["crossed_object_after_release"] else "no", f"{m['path_length_after_release_m']:.2f}",
             _mm(m["distance_to_original_path_m"], 1), _mm(m["deviation_from_release_side_demos_m"], 1),
             _mm(m["object_clearance_m"]), _fmt(m["release_to_grasp_s"]), SIDES[m["final_active"]]]
            for push, variants in base.items() for v, m in ((v, variants[v]) for v in VARIANTS if v in variants)]
    text = ("**Why generalization matters (single-DMP baselines).** The same pushes, one DMP generalized at the start "
            "only: *restarted* on release (the old plan's shape from a new start) or *continued* (never held). "
            f"Clearance: of the grasp point to the cylinder, before the last {100 * c.pregrasp_distance:.0f} cm.\n\n"
            + _table(["push", "variant", "pushed by (m)", "crossed the object after release", "path after release (m)",
                      "distance to the original path (mm)", "distance to the demos of the release side (mm)",
                      "object clearance (mm)", "release -> grasp (s)", "grasped from"], rows))
    cross, said = base.get("cross_side", {}), []
    if set(VARIANTS) <= set(cross):
        g, r, k = (cross[v] for v in VARIANTS)
        dist = {v: cross[v]["distance_to_original_path_m"] for v in VARIANTS}
        if g["grasped"] and g["final_active"] != g["start_side"]:
            said.append(f"Pushed across, the generalized movement follows the {SIDES[g['final_active']]} side's "
                        f"demonstrations ({_mm(g['deviation_from_release_side_demos_m'])} mm from them) to a grasp.")
        if (r["crossed_object_after_release"] and r["final_active"] == r["start_side"] and _ok(dist["single_restart"])
                and _ok(dist["generalized"]) and dist["single_restart"] < dist["generalized"]):
            said.append(
                f"The restarted single DMP returns to its old path ({_mm(dist['single_restart'])} mm from it, the "
                f"generalized movement {_mm(dist['generalized'])} mm), back across the object "
                f"({r['path_length_after_release_m']:.2f} m against {g['path_length_after_release_m']:.2f} m)"
                + (f" to a grasp from the {SIDES[r['final_active']]} (its goal)" if r["grasped"] else "")
                + (f", around the object only because its old path passes above it ({_mm(r['object_clearance_m'])} "
                   "mm)" if _ok(r["object_clearance_m"]) and r["object_clearance_m"] > 0 else "") + ".")
        if k["push_displacement_m"] < g["push_displacement_m"]:
            back = _ok(dist["single_continue"]) and _ok(dist["single_restart"]) and (
                dist["single_continue"] <= dist["single_restart"])
            said.append(f"The continued single DMP pulls the arm towards its plan during the push "
                        f"({k['push_displacement_m']:.2f} m instead of {g['push_displacement_m']:.2f} m)"
                        + (f" and is back on it after ({_mm(dist['single_continue'])} mm)" if back else "") + ".")
    report.add_text(text + ("\n\n" + " ".join(said) if said else ""))
    for push in base:
        report.add_figure(f"fig_iiwa_baseline_{push}", figure_baseline(c, logs, numbers, scenario=push), caption=(
            f"{SCENARIO_TITLES[push]}: the paper's scheme (green), a single DMP restarted (purple) or continued "
            "(brown)."))


_BATCH_ROWS = (("grasp-position error at closing (mm)", "grasp_error_mm", 2),
               ("error {settle:g} s after closing (mm)", "final_error_mm", 2),
               ("push release -> grasp (s)", "release_to_grasp_s", 2),
               ("peak interaction force, observer estimate (N)", "peak_force_estimated_n", 1),
               ("peak applied push force (N)", "peak_force_applied_n", 1),
               ("peak ||tau_ext|| estimate (N m)", "peak_tau_ext_nm", 1),
               ("displacement by the push (m)", "push_displacement_m", 2),
               ("peak joint speed / velocity limit, while pushed", "peak_speed_ratio_pushed", 2),
               ("peak joint speed / velocity limit, while executing (HIGH)", "peak_speed_ratio_executing", 2),
               ("peak actuation / effort limit", "peak_effort_ratio", 2),
               ("object clearance before the final approach (mm)", "object_clearance_mm", 0))


def _batch(report, c, b, logs) -> None:
    if not b["runs"]:
        return
    r, errors = c.random_push, "; ".join(f"job {e['job']}: {e['error']}" for e in b["job_errors"])
    rows = [[label.format(settle=c.settle_time), *(_fmt(b[key][s], digits) for s in ("median", "mean", "p90", "max"))]
            for label, key, digits in _BATCH_ROWS]
    text = (f"**Randomized pushes.** {b['runs']} runs (batch seed {c.batch_seed}): a random start and side, one push "
            f"at the palm (uniform direction, elevation within +-{r.elevation_deg:g} deg, {r.force_n[0]:g}-"
            f"{r.force_n[1]:g} N for {r.duration_s[0]:g}-{r.duration_s[1]:g} s from {r.t_start_s[0]:g}-"
            f"{r.t_start_s[1]:g} s). **Grasped: {b['grasped']} / {b['runs']}** (success rate "
            f"{_fmt(100 * b['success_rate'] if _ok(b['success_rate']) else None, 0)}%); {b['triggered']} pushes "
            "exceeded the torque threshold" + (
                " (a push along the arm makes little joint torque: the stiff arm resists it)"
                if b["runs"] - len(b["job_errors"]) > b["triggered"] else "")
            + f"; {b['primitive_switched']} runs switched primitive; {b['mode_sequences_ok']} had exactly HIGH -> LOW "
            "-> HIGH" + (f"; {len(b['job_errors'])} jobs raised: {errors}" if errors else "") + ".\n\n"
            + _table(["quantity", "median", "mean", "90th pct.", "max"], rows))
    grasp_mm, final_mm = b["grasp_error_mm"]["median"], b["final_error_mm"]["median"]
    if _ok(grasp_mm) and _ok(final_mm) and final_mm > grasp_mm:
        text += (f"\n\nAfter closing, the DMP's tail (forcing term not yet zero at t = tau) moves the grasp point: "
                 f"median {_fmt(final_mm)} mm {c.settle_time:g} s later, {_fmt(grasp_mm)} mm at closing.")
    report.add_text(text)
    if "random" in logs:
        report.add_figure("fig_iiwa_random_pushes", figure_batch(c, logs), caption=(
            "Randomized pushes: grasp-point paths (green: grasped) and histograms of the table's outcomes."))


def _cost(report, c, numbers) -> None:
    ql, rtf, load = numbers["query_loop_us"], numbers["real_time_factor"], numbers.get("machine_load", {})
    per, cpu, hot, mpg = ql["per_sample"], ql["per_sample_cpu"], ql.get("hot_loop_mpg_call", {}), ql["mpg_call"]["median"]
    report.add_text(
        f"**Cost.** One query of the {c.query_period:g} s loop: median {_fmt(per['median'], 1)} us over {per['n']} "
        f"samples (mean {_fmt(per['mean'], 1)}, 99th pct. {_fmt(ql['p99'], 1)} us wall; thread CPU median "
        f"{_fmt(cpu['median'], 1)}, 99th pct. {_fmt(ql['p99_cpu'], 1)} us"
        + (": the wall-time tail is the process descheduled on the loaded machine" if _ok(ql["p99"])
           and _ok(ql["p99_cpu"]) and ql["p99"] > 1.1 * ql["p99_cpu"] else "")
        + f"), the MPG call {_fmt(mpg, 1)} us of it, {_fmt(hot.get('median'), 1)} us in a tight loop"
        + (" (the caches are cold once per period)" if _ok(hot.get("median")) and _ok(mpg) and mpg > 1.5 * hot["median"]
           else "")
        + f"; {_fmt(1e-6 * per['median'] / c.query_period * 100 if _ok(per['median']) else None)}% of the period "
        f"(N = {numbers['loo']['chosen_n_basis']}, {numbers['demonstrations']['per_side'][0]} examples, 7 joints). "
        f"Real-time factor ({rtf['wall']['n']} runs, {numbers['batch']['processes']} processes): median "
        f"{_fmt(rtf['wall']['median'])} ({_fmt(rtf['wall']['min'])}-{_fmt(rtf['wall']['max'])}) per wall second, "
        f"{_fmt(rtf['cpu']['median'])} per CPU second; load {_fmt(load.get('before', [None])[0], 1)} -> "
        f"{_fmt(load.get('after', [None])[0], 1)} on {load.get('cpus', '?')} CPUs.")


def _notes(report, c, numbers) -> None:
    b, scen, cross = numbers["batch"], numbers["scenarios"], numbers["baseline"].get("cross_side", {})
    all_grasped = b["runs"] > 0 and b["grasped"] == b["runs"] and all(m["grasped"] for m in scen.values())
    restart = cross.get("single_restart")
    detail = [r for r in b["runs_detail"] if r is not None]
    peak = {s: max((r["peak_speed_ratio_executing"] for r in detail if (r["primitive_switches"] > 0) == s),
                   default=float("nan")) for s in (True, False)}
    errors = [abs(m["peak_force_estimated_n"] / m["peak_force_applied_n"] - 1.0) for m in scen.values()
              if m["peak_force_applied_n"] > 0]
    est, app = b["peak_force_estimated_n"]["mean"], b["peak_force_applied_n"]["mean"]
    stiffer = {"generalized", "single_continue"} <= set(cross) and (
        cross["single_continue"]["push_displacement_m"] < cross["generalized"]["push_displacement_m"])
    items = [
        "**Robot and data.** The paper: a KUKA LWR, a BarrettHand, 144 kinesthetic demonstrations; here our iiwa 14 "
        "with a rigid gripper and synthesized demonstrations (the paper's are not available), IK with a posture rule "
        "per side (orientation exact at the grasp only). Grasping is a logged flag: no contact or object dynamics.",
        "**Goals.** Every demonstration of a side ends in its grasp posture, so the generalized goal is that posture"
        + (f" and a grasp is reached from wherever the arm is released (all {b['runs'] + len(scen)} random and "
           "scenario runs grasped)" if all_grasped else f"; {b['grasped']} of {b['runs']} random runs grasped")
        + "; generalization changes the path" + (" (the restarted single DMP returns to its old one)" if restart
                                                 is not None and restart["crossed_object_after_release"] else "") + ".",
        "**Reshaping.** The other side's movement starts in the first side's family of configurations; the DMP's "
        "critically damped transient (time constant tau / 24) reshapes it. Executing, joint speeds reached "
        f"{_fmt(b['peak_speed_ratio_executing']['max'])} x the limits ({b['over_speed_limit_executing']} of "
        f"{b['runs']} random runs above 1x, {b['over_speed_limit_executing_switched']} of them after a switch"
        + (f"; without a switch at most {_fmt(peak[False])} x against {_fmt(peak[True])} x"
           if _ok(peak[True]) and _ok(peak[False]) and peak[False] < peak[True] else "")
        + f"); pushed, up to {_fmt(b['peak_speed_ratio_pushed']['max'])} x. The plant does not enforce velocity "
        "limits: a real arm needs a slower restart (a longer tau after a switch); the paper reports no speeds.",
        "**Pushed,** the DMP is held at the measured configuration: only damping and gravity compensation (the paper: "
        "'compliant enough to move in the direction of perturbation').",
        "**Queries far from the data** (where a GPR returns its prior mean) are clamped to the demonstrated region "
        f"grown by {100 * c.query_margin:.0f} cm; the paper does not say what it does.",
        "**Interaction force.** The pushes are prescribed forces on the palm, so the peak interaction force is the "
        "push" + (f"; the observer's least-squares estimate is within {100 * max(errors):.1f}% of it in the pushed "
                  "scenarios" + (f" (random pushes: mean peak {_fmt(est, 1)} N estimated, {_fmt(app, 1)} N applied)"
                                 if _ok(est) and _ok(app) and app > 0 else "") if errors else "")
        + ". A person pushing the compliant arm feels only its damping"
        + ("; a stiff arm (the continued single DMP) moves less under the same force" if stiffer else "") + ".",
        "**Timing.** Wall-clock times on a shared 2-core machine; the CPU-time figures depend less on other load.",
    ]
    report.add_text("**Differences from the paper and their reasons.**\n\n" + "\n".join(f"* {i}" for i in items))
