"""The numbers of Sec. 3.3: of one run (:func:`run_metrics`), of all runs
(:func:`summarize`), and the arrays the figures are drawn from (:func:`figure_logs`).

Pure functions of logged arrays and of the config (the plant enters only through the
``push_jacobians`` callable and the limits given to :func:`run_metrics`).
"""

from __future__ import annotations

import numpy as np

from drake_dmp.experiments.iiwa_switching.config import LEFT, RIGHT, IiwaSwitchingConfig

__all__ = ["run_metrics", "object_clearance", "side_of", "stats", "summarize", "figure_logs",
           "run_log_group", "pieces", "PRIVATE_METRICS"]

PRIVATE_METRICS = ("query_ns", "query_mpg_ns", "query_cpu_ns")
"""Per-run lists kept out of the summary (they are pooled in ``query_loop_us``)."""


def side_of(config: IiwaSwitchingConfig, p_W) -> np.ndarray:
    """RIGHT (0) where y < 0 in O, else LEFT (1); vectorized over (..., 3)."""
    return np.where(np.asarray(p_W)[..., 1] - config.p_WO[1] < 0.0, RIGHT, LEFT)


def _transitions(t, values):
    changes = np.flatnonzero(np.diff(values) != 0.0) + 1
    return [(float(t[i]), float(values[i])) for i in changes]


def object_clearance(config: IiwaSwitchingConfig, p) -> float:
    """Smallest signed distance (m, negative inside) of the grasp point to the object's
    cylinder, over the samples farther than ``pregrasp_distance`` from the grasp point (the
    final approach ends inside the object by design). The grasp point only: not the fingers
    or the links."""
    p = np.asarray(p, dtype=float)
    p_WO = np.asarray(config.p_WO, dtype=float)
    far = np.linalg.norm(p - p_WO, axis=1) > config.pregrasp_distance
    if not far.any():
        return float("nan")
    d = p[far] - p_WO
    radial = np.hypot(d[:, 0], d[:, 1]) - config.object_radius
    axial = np.abs(d[:, 2]) - 0.5 * config.object_height
    outside = np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0))
    inside = np.minimum(np.maximum(radial, axial), 0.0)
    return float(np.min(outside + inside))


def run_metrics(config: IiwaSwitchingConfig, logs: dict, *, grasp, demo_paths, effort_limits,
                velocity_limits, push_jacobians) -> dict:
    """The numbers of one run (see the report section for their definitions).

    ``logs``: name -> (t, data (k, n)) with ``mode``, ``state``, ``query`` (the grasp point),
    ``primitive``, ``active``, ``tau_external``, ``force_W``, ``actuation``; ``grasp``: the
    GraspMonitor's state [closed, t_closed, error]; ``demo_paths``: per side the demonstrated
    grasp-point paths (k, 3); ``push_jacobians(q (n, 7)) -> (n, 3, 7)``: of the push point.
    """
    from scipy.spatial import cKDTree

    c = config
    grasp_point = np.asarray(c.p_WO, dtype=float)
    t, mode = logs["mode"][0], logs["mode"][1][0]
    changes = _transitions(t, mode)
    sequence = [float(mode[0])] + [v for _, v in changes]
    lows = [tt for tt, v in changes if v == 1.0]
    releases = [tt for tt, v in changes if v == 0.0]
    x = logs["state"][1]
    nq = x.shape[0] // 2
    q, v = x[:nq], x[nq:]
    p = logs["query"][1].T  # grasp point (n, 3), at the log samples
    closed, t_grasp, grasp_error = (float(g) for g in grasp)
    grasped = closed > 0.5
    t_release = releases[-1] if releases else (lows[-1] if lows else float("nan"))
    final_error = float(np.linalg.norm(p[-1] - grasp_point))
    primitive = logs["primitive"][1][0]
    active = logs["active"][1][0]
    tau_norm = np.linalg.norm(logs["tau_external"][1], axis=0)
    force_norm = np.linalg.norm(logs["force_W"][1], axis=0)
    pushing = force_norm > 0.0
    estimated = np.zeros(0)
    if pushing.any():
        idx = np.flatnonzero(pushing)[::5]
        J = push_jacobians(q[:, idx].T)
        tau = logs["tau_external"][1][:, idx].T
        # Least-squares force at the push point that explains the estimated joint torques.
        estimated = np.array([np.linalg.norm(np.linalg.lstsq(Ji.T, ti, rcond=None)[0])
                              for Ji, ti in zip(J, tau)])
    u = logs["actuation"][1]
    effort = np.abs(u).max(axis=1) / np.asarray(effort_limits)
    speed_ratio = np.abs(v) / np.asarray(velocity_limits)[:, None]
    speed = speed_ratio.max(axis=1)
    speed_low = float(speed_ratio[:, mode > 0.5].max()) if (mode > 0.5).any() else 0.0
    speed_high = float(speed_ratio[:, mode < 0.5].max())
    # After the (last) release: the path the arm takes to the grasp.
    after = t >= t_release if np.isfinite(t_release) else np.ones_like(t, dtype=bool)
    if grasped:
        after &= t <= t_grasp
    final_side = int(active[-1])
    k_release = min(int(np.searchsorted(t, t_release)), len(t) - 1) if np.isfinite(t_release) else 0
    release_side = int(side_of(c, p[k_release]))
    deviation = deviation_release = float("nan")
    if after.any() and demo_paths:
        deviation = float(cKDTree(demo_paths[final_side]).query(p[after])[0].mean())
        deviation_release = float(cKDTree(demo_paths[release_side]).query(p[after])[0].mean())
    y_O = p[:, 1] - c.p_WO[1]
    low = mode > 0.5
    displacement = 0.0
    for t0 in lows:
        k0 = int(np.searchsorted(t, t0))
        k1 = k0 + int(np.argmin(low[k0:])) if not low[k0:].all() else len(t)
        displacement = max(displacement, float(np.max(np.linalg.norm(p[k0:k1] - p[k0], axis=1))))
    seg_path = p[after]
    clearance = object_clearance(c, p)
    path_length = float(np.sum(np.linalg.norm(np.diff(seg_path, axis=0), axis=1))) if len(seg_path) > 1 else 0.0
    # Crossing the object's x-z plane after the release, farther than the hysteresis from it.
    seg = y_O[after]
    crossed = bool(seg.size and ((seg > c.selector_hysteresis).any() and (seg < -c.selector_hysteresis).any()))
    return {
        "mode_sequence": sequence,
        "n_perturbations": len(lows),
        "t_low": lows, "t_release": releases,
        "grasped": grasped,
        "t_grasp": t_grasp if grasped else float("nan"),
        "grasp_error_m": grasp_error if grasped else float("nan"),
        "final_error_m": final_error,
        "release_to_grasp_s": (t_grasp - t_release) if grasped and releases else float("nan"),
        "start_side": int(primitive[0]),
        "final_primitive": int(primitive[-1]),
        "final_active": final_side,
        "primitive_at_release": int(primitive[k_release]),
        "primitive_switches": int(np.count_nonzero(np.diff(primitive))),
        "peak_tau_ext_nm": float(tau_norm.max()),
        "peak_force_applied_n": float(force_norm.max()),
        "peak_force_estimated_n": float(estimated.max()) if estimated.size else 0.0,
        "peak_effort_ratio": float(effort.max()),
        "peak_speed_ratio": float(speed.max()),
        "peak_speed_joint": int(np.argmax(speed)) + 1,
        "peak_speed_ratio_pushed": speed_low,
        "peak_speed_ratio_executing": speed_high,
        "release_side": release_side,
        "path_deviation_after_release_m": deviation,
        "deviation_from_release_side_demos_m": deviation_release,
        "crossed_object_after_release": crossed,
        "path_length_after_release_m": path_length,
        "push_displacement_m": displacement,
        "object_clearance_m": clearance,
    }


def stats(values, scale: float = 1.0) -> dict:
    """n, mean, median, 90th percentile, min and max of the finite ``values`` x ``scale``."""
    v = scale * np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0, "mean": float("nan"), "median": float("nan"), "p90": float("nan"),
                "min": float("nan"), "max": float("nan")}
    return {"n": int(v.size), "mean": float(v.mean()), "median": float(np.median(v)),
            "p90": float(np.percentile(v, 90)), "min": float(v.min()), "max": float(v.max())}


def _public_metrics(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in PRIVATE_METRICS}


def _distance_to_path(points: np.ndarray, path: np.ndarray) -> float:
    from scipy.spatial import cKDTree
    return float(cKDTree(path).query(points)[0].mean()) if len(points) else float("nan")


def _baseline_numbers(runs: dict) -> dict:
    out = {}
    ref = runs.get(("no_push", "generalized"))
    ref_path = None if ref is None else ref.logs["query"][1].T
    for (name, variant), run in runs.items():
        if name == "no_push" or (name, "single_restart") not in runs:
            continue
        m = _public_metrics(run.metrics)
        t = run.logs["state"][0]
        p = run.logs["query"][1].T
        release = m["t_release"][-1] if m["t_release"] else 0.0
        after = (t >= release) & (t <= (m["t_grasp"] if m["grasped"] else t[-1]))
        m["distance_to_original_path_m"] = (_distance_to_path(p[after], ref_path)
                                            if ref_path is not None else float("nan"))
        out.setdefault(name, {})[variant] = m
    return out


def _split(specs: list, batch) -> tuple[dict, list, list]:
    runs, randoms, errors = {}, [], []
    for spec, result in zip(specs, batch):
        if not result.ok:
            errors.append({"job": result.index, "spec": spec, "error": result.error})
            if spec["kind"] == "random":
                randoms.append(None)
            continue
        if spec["kind"] == "scenario":
            runs[(spec["name"], spec["variant"])] = result.value
        else:
            randoms.append(result.value)
    return runs, randoms, errors


def summarize(training, specs: list, batch) -> tuple[dict, dict, list]:
    """The numbers of the experiment from the training and the jobs' results (``batch``, of
    ``specs``); also the runs by (scenario, variant) and the random runs (None where a job
    failed)."""
    c = training.scene.config
    scene = training.scene
    runs, randoms, errors = _split(specs, batch)
    ok = [r for r in randoms if r is not None]
    mets = [r.metrics for r in ok]
    all_runs = list(runs.values()) + ok
    query_ns = [v for r in all_runs for v in r.metrics["query_ns"][1:]]
    query_mpg_ns = [v for r in all_runs for v in r.metrics["query_mpg_ns"][1:]]
    query_cpu_ns = [v for r in all_runs for v in r.metrics["query_cpu_ns"][1:]]
    loo = training.loo
    demos = [d for s in training.demos for d in s]
    numbers = {
        "demonstrations": {"per_side": [len(d) for d in training.demos],
                           "duration_s": stats([d.duration for d in demos]),
                           "ik_max_residual_m": max(d.ik_residual for d in demos),
                           "grasp_postures_rad": [q.tolist() for q in scene.grasp_postures],
                           "approach_axes": [a.tolist() for a in scene.approach_axes],
                           "joint_limit_margin_deg": float(np.rad2deg(min(
                               np.min(np.minimum(d.q - scene.kin.lower, scene.kin.upper - d.q))
                               for d in demos)))},
        "loo": {"n_basis": list(c.n_basis),
                "cartesian_mm": [(1e3 * r.scores_cartesian).tolist() for r in loo],
                "joint_rad": [r.scores.tolist() for r in loo],
                "mean_cartesian_mm": (1e3 * np.mean([r.scores_cartesian for r in loo], axis=0)).tolist(),
                "chosen_n_basis": training.n_basis,
                "all_parameter_ml_cartesian_mm": [float(1e3 * r.scores_cartesian[0])
                                                  for r in training.loo_all_parameter_ml],
                "hyperparams": [{"length_scales": hp.length_scales.tolist(), "sigma_f": hp.sigma_f,
                                 "sigma_n": hp.sigma_n} for hp in training.hyperparams]},
        "scenarios": {name: _public_metrics(run.metrics) for (name, v), run in runs.items()
                      if v == "generalized"},
        "baseline": _baseline_numbers(runs),
        "batch": {
            "runs": len(randoms), "job_errors": errors,
            "grasped": int(sum(m["grasped"] for m in mets)),
            "success_rate": (sum(m["grasped"] for m in mets) / len(randoms)) if randoms else float("nan"),
            "primitive_switched": int(sum(m["primitive_switches"] > 0 for m in mets)),
            "grasp_error_mm": stats([m["grasp_error_m"] for m in mets], 1e3),
            "final_error_mm": stats([m["final_error_m"] for m in mets], 1e3),
            "release_to_grasp_s": stats([m["release_to_grasp_s"] for m in mets]),
            "peak_force_estimated_n": stats([m["peak_force_estimated_n"] for m in mets]),
            "peak_force_applied_n": stats([m["peak_force_applied_n"] for m in mets]),
            "peak_tau_ext_nm": stats([m["peak_tau_ext_nm"] for m in mets]),
            "push_displacement_m": stats([m["push_displacement_m"] for m in mets]),
            "peak_speed_ratio": stats([m["peak_speed_ratio"] for m in mets]),
            "peak_speed_ratio_pushed": stats([m["peak_speed_ratio_pushed"] for m in mets]),
            "peak_speed_ratio_executing": stats([m["peak_speed_ratio_executing"] for m in mets]),
            "over_speed_limit": int(sum(m["peak_speed_ratio"] > 1.0 for m in mets)),
            "over_speed_limit_executing": int(sum(m["peak_speed_ratio_executing"] > 1.0 for m in mets)),
            "over_speed_limit_executing_switched": int(sum(
                m["peak_speed_ratio_executing"] > 1.0 for m in mets if m["primitive_switches"] > 0)),
            "peak_effort_ratio": stats([m["peak_effort_ratio"] for m in mets]),
            "object_clearance_mm": stats([m["object_clearance_m"] for m in mets], 1e3),
            "mode_sequences_ok": int(sum(m["mode_sequence"] == [0.0, 1.0, 0.0] for m in mets)),
            "triggered": int(sum(m["n_perturbations"] > 0 for m in mets)),
            "runs_detail": [None if r is None else {
                "p_start": r.p_start.tolist(),
                "pushes": [{"t_start": p.t_start, "duration": p.duration, "force_W": list(p.force_W)}
                           for p in r.pushes],
                **{k: r.metrics[k] for k in (
                    "mode_sequence", "grasped", "t_grasp", "grasp_error_m", "release_to_grasp_s",
                    "start_side", "final_active", "primitive_switches", "peak_force_estimated_n",
                    "push_displacement_m", "peak_speed_ratio_executing", "real_time_factor")}}
                for r in randoms],
            "seconds": float(batch.seconds), "processes": batch.processes,
        },
        "query_loop_us": {"per_sample": stats(query_ns, 1e-3), "mpg_call": stats(query_mpg_ns, 1e-3),
                          "per_sample_cpu": stats(query_cpu_ns, 1e-3),
                          "p99": float(np.percentile(np.asarray(query_ns) * 1e-3, 99)) if query_ns else float("nan"),
                          "p99_cpu": (float(np.percentile(np.asarray(query_cpu_ns) * 1e-3, 99))
                                      if query_cpu_ns else float("nan")),
                          "period_s": c.query_period},
        "real_time_factor": {"wall": stats([r.metrics["real_time_factor"] for r in all_runs]),
                             "cpu": stats([r.metrics["real_time_factor_cpu"] for r in all_runs])},
        "training_seconds": dict(training.seconds),
    }
    return numbers, runs, randoms


# ============================================================================================
# What the figures are drawn from
# ============================================================================================


def run_log_group(name: str, variant: str) -> str:
    """The log group of a scenario run in an ExperimentResult."""
    return f"run.{name}.{variant}"


def _ragged(arrays: list) -> dict:
    """Concatenated rows and the offsets (k + 1,) where each piece starts."""
    offsets = np.concatenate(([0], np.cumsum([len(a) for a in arrays]))).astype(np.int64)
    rows = np.concatenate(arrays) if arrays else np.zeros((0, 3))
    return {"rows": rows, "offsets": offsets}


def pieces(group: dict, prefix: str) -> list:
    """The pieces :func:`_ragged` stored under ``prefix`` in a log group."""
    rows, offsets = group[f"{prefix}_rows"], group[f"{prefix}_offsets"]
    return [rows[a:b] for a, b in zip(offsets[:-1], offsets[1:])]


def figure_logs(training, runs: dict, randoms: list, *, switcher) -> dict:
    """The arrays the figures need (log groups of an ExperimentResult): the demonstrations'
    starts and grasp-point paths (every 10th sample), every scenario run's signals (grasp
    point, plan, joints, mode, primitive, gripper, torque and force norms), the random runs'
    paths and outcomes, and the switcher's thresholds."""
    scene = training.scene
    demos = [d for side in training.demos for d in side]
    paths = _ragged([scene.kin.fk(d.q[::10]) for d in demos])
    logs = {"demos": {"start": np.array([d.start for d in demos]), "side": np.array([d.side for d in demos]),
                      "path_rows": paths["rows"], "path_offsets": paths["offsets"]},
            "switcher": {"threshold_high": np.array(switcher.threshold_high),
                         "threshold_low": np.array(switcher.threshold_low),
                         "release_dwell": np.array(switcher.release_dwell)}}
    for (name, variant), run in runs.items():
        L = run.logs
        t, x = L["state"]
        nq = x.shape[0] // 2
        logs[run_log_group(name, variant)] = {
            "t": t, "q": x[:nq], "q_desired": L["q_desired"][1], "p": L["query"][1],
            "p_plan": scene.kin.fk(L["q_desired"][1].T).T, "mode": L["mode"][1][0],
            "active": L["active"][1][0], "primitive": L["primitive"][1][0],
            "gripper_closed": L["gripper_closed"][1][0],
            "tau_external_norm": np.linalg.norm(L["tau_external"][1], axis=0),
            "force_norm": np.linalg.norm(L["force_W"][1], axis=0)}
    ok = [r for r in randoms if r is not None]
    random_paths = _ragged([r.logs["path"][1].T for r in ok])
    group = {"path_rows": random_paths["rows"], "path_offsets": random_paths["offsets"],
             "switched": np.array([r.metrics["primitive_switches"] > 0 for r in ok], dtype=bool)}
    for key in ("grasped", "release_to_grasp_s", "grasp_error_m", "peak_force_estimated_n",
                "push_displacement_m", "real_time_factor", "peak_speed_ratio"):
        group[key] = np.array([r.metrics[key] for r in ok], dtype=float)
    logs["random"] = group
    return logs
