"""The numbers of Sec. 3.3: of one run (:func:`run_metrics`), of all runs (:func:`summarize`), the figures'
arrays (:func:`figure_logs`): pure functions of logged arrays and the config (plant: ``push_jacobians``, limits)."""

from __future__ import annotations

import numpy as np

from drake_dmp.analysis import (cylinder_signed_distance, largest_excursion, limit_ratio, mean_nearest_distance,
                                pack_ragged, point_force_from_torques, switch_times, unpack_ragged)
from drake_dmp.analysis import summary_statistics as stats
from drake_dmp.experiments.iiwa_switching.config import IiwaSwitchingConfig

__all__ = ["run_metrics", "object_clearance", "summarize", "figure_logs", "run_log_group", "pieces"]

_PRIVATE = ("query_ns", "query_mpg_ns", "query_cpu_ns")  # per run; pooled in query_loop_us


def object_clearance(config: IiwaSwitchingConfig, p) -> float:
    """Smallest signed distance (m, < 0 inside) of the grasp point ``p`` (n, 3) to the object's cylinder over the
    samples farther than ``pregrasp_distance`` from it (the final approach ends inside by design); not the links."""
    p = np.asarray(p, dtype=float)
    p = p[np.linalg.norm(p - np.asarray(config.p_WO, dtype=float), axis=1) > config.pregrasp_distance]
    return float(np.min(cylinder_signed_distance(p, center=config.p_WO, radius=config.object_radius,
                                                 height=config.object_height))) if len(p) else float("nan")


def run_metrics(config: IiwaSwitchingConfig, logs: dict, *, grasp, demo_paths, effort_limits,
                velocity_limits, push_jacobians) -> dict:
    """The numbers of one run (the report defines them). ``logs``: name -> (t, data (k, n)) with ``mode``, ``state``,
    ``query`` (the grasp point), ``primitive``, ``active``, ``tau_external``, ``force_W``, ``actuation``; ``grasp``:
    the GraspMonitor's state [closed, t_closed, error]; ``demo_paths``: per side the demonstrated grasp-point paths
    (k, 3); ``push_jacobians(q (n, 7)) -> (n, 3, 7)``: of the push point."""
    c = config
    t, mode = logs["mode"][0], logs["mode"][1][0]
    changes = switch_times(t, mode)
    lows = [tt for tt, _, v in changes if v == 1.0]
    releases = [tt for tt, _, v in changes if v == 0.0]
    x, p = logs["state"][1], logs["query"][1].T  # p: the grasp point (n, 3)
    q, v = x[:x.shape[0] // 2], x[x.shape[0] // 2:]
    closed, t_grasp, grasp_error = (float(g) for g in grasp)
    grasped = closed > 0.5
    t_release = releases[-1] if releases else (lows[-1] if lows else float("nan"))
    primitive, active = logs["primitive"][1][0], logs["active"][1][0]
    tau = logs["tau_external"][1]
    force_norm = np.linalg.norm(logs["force_W"][1], axis=0)
    idx = np.flatnonzero(force_norm > 0.0)[::5]  # the force at the push point from the estimated torques
    estimated = [np.linalg.norm(f) for f in point_force_from_torques(push_jacobians(q[:, idx].T), tau[:, idx].T)]
    speed_ratio, low = limit_ratio(v.T, velocity_limits), mode > 0.5  # (n, 7)
    speed = speed_ratio.max(axis=0)
    # After the (last) release: the path the arm takes to the grasp.
    after = t >= t_release if np.isfinite(t_release) else np.ones_like(t, dtype=bool)
    if grasped:
        after &= t <= t_grasp
    final_side = int(active[-1])
    k_release = min(int(np.searchsorted(t, t_release)), len(t) - 1) if np.isfinite(t_release) else 0
    release_side = int(p[k_release, 1] - c.p_WO[1] >= 0.0)  # 0 right (y < 0 in O), 1 left
    deviation = deviation_release = float("nan")
    if after.any() and demo_paths:
        deviation = mean_nearest_distance(p[after], demo_paths[final_side])
        deviation_release = mean_nearest_distance(p[after], demo_paths[release_side])
    seg_path, seg = p[after], p[after, 1] - c.p_WO[1]
    h = c.selector_hysteresis  # crossing the object's x-z plane after the release, beyond h
    return {
        "mode_sequence": [float(mode[0])] + [v for _, _, v in changes],
        "n_perturbations": len(lows), "t_low": lows, "t_release": releases,
        "grasped": grasped, "t_grasp": t_grasp if grasped else float("nan"),
        "grasp_error_m": grasp_error if grasped else float("nan"),
        "final_error_m": float(np.linalg.norm(p[-1] - np.asarray(c.p_WO, dtype=float))),
        "release_to_grasp_s": (t_grasp - t_release) if grasped and releases else float("nan"),
        "start_side": int(primitive[0]), "final_primitive": int(primitive[-1]), "final_active": final_side,
        "primitive_at_release": int(primitive[k_release]),
        "primitive_switches": int(np.count_nonzero(np.diff(primitive))),
        "peak_tau_ext_nm": float(np.linalg.norm(tau, axis=0).max()),
        "peak_force_applied_n": float(force_norm.max()),
        "peak_force_estimated_n": float(max(estimated, default=0.0)),
        "peak_effort_ratio": float(limit_ratio(logs["actuation"][1].T, effort_limits).max()),
        "peak_speed_ratio": float(speed.max()), "peak_speed_joint": int(np.argmax(speed)) + 1,
        "peak_speed_ratio_pushed": float(speed_ratio[low].max()) if low.any() else 0.0,
        "peak_speed_ratio_executing": float(speed_ratio[~low].max()),
        "release_side": release_side,
        "path_deviation_after_release_m": deviation,
        "deviation_from_release_side_demos_m": deviation_release,
        "crossed_object_after_release": bool(seg.size and (seg > h).any() and (seg < -h).any()),
        "path_length_after_release_m": (float(np.sum(np.linalg.norm(np.diff(seg_path, axis=0), axis=1)))
                                        if len(seg_path) > 1 else 0.0),
        "push_displacement_m": largest_excursion(p, low),
        "object_clearance_m": object_clearance(c, p),
    }


def _public(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in _PRIVATE}


def _baseline_numbers(runs: dict) -> dict:
    out = {}
    ref = runs.get(("no_push", "generalized"))
    for (name, variant), run in runs.items():
        if name == "no_push" or (name, "single_restart") not in runs:
            continue
        m = _public(run.metrics)
        t, p = run.logs["state"][0], run.logs["query"][1].T
        release = m["t_release"][-1] if m["t_release"] else 0.0
        after = (t >= release) & (t <= (m["t_grasp"] if m["grasped"] else t[-1]))
        m["distance_to_original_path_m"] = (float("nan") if ref is None else
                                            mean_nearest_distance(p[after], ref.logs["query"][1].T))
        out.setdefault(name, {})[variant] = m
    return out


def _p99(values) -> float:
    return float(np.percentile(np.asarray(values) * 1e-3, 99)) if values else float("nan")


def summarize(training, specs: list, batch) -> tuple[dict, dict, list]:
    """The numbers of the experiment from the training and the jobs' results (``batch``, of
    ``specs``); also the runs by (scenario, variant) and the random runs (None: job failed)."""
    c, scene, runs, randoms, errors = training.scene.config, training.scene, {}, [], []
    for spec, result in zip(specs, batch):
        if not result.ok:
            errors.append({"job": result.index, "spec": spec, "error": result.error})
        if spec["kind"] == "scenario" and result.ok:
            runs[(spec["name"], spec["variant"])] = result.value
        elif spec["kind"] == "random":
            randoms.append(result.value if result.ok else None)
    ok = [r for r in randoms if r is not None]
    mets, all_runs = [r.metrics for r in ok], list(runs.values()) + ok
    pooled = {k: [v for r in all_runs for v in r.metrics[k][1:]] for k in _PRIVATE}
    loo, demos = training.loo, [d for s in training.demos for d in s]

    def col(key):
        return [m[key] for m in mets]

    def count(test):
        return int(sum(bool(test(m)) for m in mets))

    numbers = {
        "demonstrations": {"per_side": [len(d) for d in training.demos],
                           "duration_s": stats([d.duration for d in demos]),
                           "ik_max_residual_m": max(d.ik_residual for d in demos),
                           "grasp_postures_rad": [q.tolist() for q in scene.grasp_postures],
                           "approach_axes": [a.tolist() for a in scene.approach_axes],
                           "joint_limit_margin_deg": float(np.rad2deg(min(
                               np.min(np.minimum(d.q - scene.kin.lower, scene.kin.upper - d.q)) for d in demos)))},
        "loo": {"n_basis": list(c.n_basis),
                "cartesian_mm": [(1e3 * r.scores_cartesian).tolist() for r in loo],
                "joint_rad": [r.scores.tolist() for r in loo],
                "mean_cartesian_mm": (1e3 * np.mean([r.scores_cartesian for r in loo], axis=0)).tolist(),
                "chosen_n_basis": training.n_basis,
                "all_parameter_ml_cartesian_mm": [float(1e3 * r.scores_cartesian[0])
                                                  for r in training.loo_all_parameter_ml],
                "hyperparams": [{"length_scales": hp.length_scales.tolist(), "sigma_f": hp.sigma_f,
                                 "sigma_n": hp.sigma_n} for hp in training.hyperparams]},
        "scenarios": {name: _public(run.metrics) for (name, v), run in runs.items() if v == "generalized"},
        "baseline": _baseline_numbers(runs),
        "batch": {
            "runs": len(randoms), "job_errors": errors, "grasped": count(lambda m: m["grasped"]),
            "success_rate": count(lambda m: m["grasped"]) / len(randoms) if randoms else float("nan"),
            "primitive_switched": count(lambda m: m["primitive_switches"] > 0),
            **{f"{k}_mm": stats(col(f"{k}_m"), scale=1e3) for k in ("grasp_error", "final_error")},
            **{k: stats(col(k)) for k in ("release_to_grasp_s", "peak_force_estimated_n", "peak_force_applied_n",
                                          "peak_tau_ext_nm", "push_displacement_m", "peak_speed_ratio",
                                          "peak_speed_ratio_pushed", "peak_speed_ratio_executing", "peak_effort_ratio")},
            "over_speed_limit": count(lambda m: m["peak_speed_ratio"] > 1.0),
            "over_speed_limit_executing": count(lambda m: m["peak_speed_ratio_executing"] > 1.0),
            "over_speed_limit_executing_switched": count(
                lambda m: m["peak_speed_ratio_executing"] > 1.0 and m["primitive_switches"] > 0),
            "object_clearance_mm": stats(col("object_clearance_m"), scale=1e3),
            "mode_sequences_ok": count(lambda m: m["mode_sequence"] == [0.0, 1.0, 0.0]),
            "triggered": count(lambda m: m["n_perturbations"] > 0),
            "runs_detail": [None if r is None else {
                "p_start": r.p_start.tolist(),
                "pushes": [{"t_start": p.t_start, "duration": p.duration, "force_W": list(p.force_W)}
                           for p in r.pushes],
                **{k: r.metrics[k] for k in (
                    "mode_sequence", "grasped", "t_grasp", "grasp_error_m", "release_to_grasp_s",
                    "start_side", "final_active", "primitive_switches", "peak_force_estimated_n",
                    "push_displacement_m", "peak_speed_ratio_executing", "real_time_factor")}}
                for r in randoms],
            "seconds": float(batch.seconds), "processes": batch.processes},
        "query_loop_us": {**{k: stats(pooled[f"query_{n}ns"], scale=1e-3) for k, n in (
                              ("per_sample", ""), ("mpg_call", "mpg_"), ("per_sample_cpu", "cpu_"))},
                          "p99": _p99(pooled["query_ns"]),
                          "p99_cpu": _p99(pooled["query_cpu_ns"]), "period_s": c.query_period},
        "real_time_factor": {"wall": stats([r.metrics["real_time_factor"] for r in all_runs]),
                             "cpu": stats([r.metrics["real_time_factor_cpu"] for r in all_runs])},
        "training_seconds": dict(training.seconds),
    }
    return numbers, runs, randoms


def run_log_group(name: str, variant: str) -> str:
    """The log group of a scenario run in an ExperimentResult."""
    return f"run.{name}.{variant}"


def _ragged(prefix: str, arrays: list) -> dict:
    return dict(zip((f"{prefix}_rows", f"{prefix}_offsets"), pack_ragged(arrays)))


def pieces(group: dict, prefix: str) -> list:
    """The arrays :func:`_ragged` stored under ``prefix`` in a log group."""
    return unpack_ragged(group[f"{prefix}_rows"], group[f"{prefix}_offsets"])


def figure_logs(training, runs: dict, randoms: list, *, switcher) -> dict:
    """The figures' log groups: the demonstrations' starts and paths (every 10th sample), the scenario runs'
    signals, the random runs' paths and outcomes, the switcher's thresholds."""
    scene = training.scene
    demos = [d for side in training.demos for d in side]
    logs = {"demos": {"start": np.array([d.start for d in demos]), "side": np.array([d.side for d in demos]),
                      **_ragged("path", [scene.kin.fk(d.q[::10]) for d in demos])},
            "switcher": {k: np.array(getattr(switcher, k)) for k in ("threshold_high", "threshold_low",
                                                                     "release_dwell")}}
    for (name, variant), run in runs.items():
        L = run.logs
        t, x = L["state"]
        logs[run_log_group(name, variant)] = {
            "t": t, "q": x[:x.shape[0] // 2], "q_desired": L["q_desired"][1], "p": L["query"][1],
            "p_plan": scene.kin.fk(L["q_desired"][1].T).T,
            **{k: L[k][1][0] for k in ("mode", "active", "primitive", "gripper_closed")},
            "tau_external_norm": np.linalg.norm(L["tau_external"][1], axis=0),
            "force_norm": np.linalg.norm(L["force_W"][1], axis=0)}
    ok = [r for r in randoms if r is not None]
    logs["random"] = {**_ragged("path", [r.logs["path"][1].T for r in ok]),
                      "switched": np.array([r.metrics["primitive_switches"] > 0 for r in ok], dtype=bool),
                      **{k: np.array([r.metrics[k] for r in ok], dtype=float) for k in (
                          "grasped", "release_to_grasp_s", "grasp_error_m", "peak_force_estimated_n",
                          "push_displacement_m", "real_time_factor", "peak_speed_ratio")}}
    return logs
