"""The numbers of the Drake run of Sec. 3.1, from logged arrays (pure numpy: no Drake)."""

import numpy as np

from drake_dmp.evaluation import execution_errors

__all__ = ["on_steps", "query_numbers", "summary"]


def on_steps(times: np.ndarray, data: np.ndarray, t_start: float, h: float, n: int) -> np.ndarray:
    """Samples (n, size) of a log (``times`` (m,), ``data`` (size, m), a VectorLog's
    ``sample_times()`` / ``data()``) at t_start + k h, k = 0 .. n-1; NaN rows where a step was
    not logged (a later sample at the same step wins)."""
    k = np.round((np.asarray(times) - t_start) / h).astype(int)
    out = np.full((n, data.shape[0]), np.nan)
    keep = (k >= 0) & (k < n)
    out[k[keep]] = data[:, keep].T
    return out


def query_numbers(*, query, params, reach_duration: float, duration: float, q, q_desired, q_rollout, p, p_desired,
                  p_goal, p_true, p_numpy, actuation, dmp_params, theta_start, wall_s: float, build_s: float) -> dict:
    """One query's results: :func:`drake_dmp.evaluation.execution_errors` and the checks of Drake
    against the core (``q_rollout``: ``drake_dmp.rollout``; ``p_numpy``: the numpy kinematics at q;
    ``dmp_params`` (n, k): the logged GPR output)."""
    errors = execution_errors(query=query, q=q, q_desired=q_desired, p=p, p_desired=p_desired, p_goal=p_goal,
                              p_true=p_true)
    return {"query_R": np.asarray(query, dtype=float).tolist(), "tau_s": float(params.tau),
            "true_duration_s": float(reach_duration), "simulated_s": float(duration), **errors,
            "desired_vs_rollout_max_rad": float(np.abs(q_desired - q_rollout).max()),
            "params_logged_vs_query_max": float(np.abs(dmp_params - params.to_vector()).max()),
            "y0_vs_start_max_rad": float(np.abs(params.y0 - theta_start).max()),
            "plant_vs_numpy_fk_max_m": float(np.abs(p - p_numpy).max()),
            "max_abs_actuation_Nm": float(np.abs(actuation).max()), "build_s": float(build_s), "wall_s": float(wall_s),
            "realtime_factor": float(duration / wall_s)}


def summary(per: list[dict]) -> dict:
    """The worst (or mean) of every query's numbers."""
    out = {"joint_max_abs_error_rad": np.max([p["joint_max_abs_error_rad"] for p in per], axis=0).tolist(),
           "joint_rms_error_rad": np.sqrt(np.mean(np.square([p["joint_rms_error_rad"] for p in per]), axis=0)).tolist()}
    for key, fn, suffix in (("hand_tracking_max_mm", max, ""), ("hand_tracking_rms_mm", np.mean, "_mean"),
                            ("final_error_vs_query_mm", np.mean, "_mean"), ("final_error_vs_query_mm", max, "_max"),
                            ("final_error_vs_dmp_final_mm", max, "_max"), ("goal_error_mm", np.mean, "_mean"),
                            ("path_error_vs_true_max_mm", max, ""), ("desired_vs_rollout_max_rad", max, ""),
                            ("params_logged_vs_query_max", max, ""), ("plant_vs_numpy_fk_max_m", max, ""),
                            ("max_abs_actuation_Nm", max, ""), ("realtime_factor", min, "_min"),
                            ("realtime_factor", np.mean, "_mean")):
        out[key + suffix] = float(fn([p[key] for p in per]))
    return out
