"""The numbers of the Drake run of Sec. 3.1, from logged arrays (pure numpy: testable without
Drake)."""

import numpy as np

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


def query_numbers(*, query, params, reach_duration: float, duration: float, q, q_desired, q_rollout,
                  p, p_desired, p_goal, p_true, p_numpy, actuation, dmp_params, theta_start,
                  wall_s: float, build_s: float) -> dict:
    """The entries of one query's results (lengths in mm where the key says so).

    ``q`` / ``q_desired`` / ``q_rollout`` (n, 4) measured, DmpSystem and core-rollout joints;
    ``p`` / ``p_desired`` (n, 3) hand positions of q and q_desired by the plant's kinematics,
    ``p_numpy`` of q by the experiment's numpy kinematics, ``p_goal`` the hand at the
    generalized goal, ``p_true`` the true minimum-jerk path at the same times (all in R);
    ``dmp_params`` (n, k) the logged GPR output.
    """
    query = np.asarray(query, dtype=float)
    e = q - q_desired
    hand_tracking = np.linalg.norm(p - p_desired, axis=1)
    path_error = np.linalg.norm(p - p_true, axis=1)
    desired_path_error = np.linalg.norm(p_desired - p_true, axis=1)
    return {
        "query_R": query.tolist(),
        "tau_s": float(params.tau),
        "true_duration_s": float(reach_duration),
        "simulated_s": float(duration),
        "joint_max_abs_error_rad": np.abs(e).max(axis=0).tolist(),
        "joint_rms_error_rad": np.sqrt(np.mean(e ** 2, axis=0)).tolist(),
        "hand_tracking_max_mm": 1e3 * float(hand_tracking.max()),
        "hand_tracking_rms_mm": 1e3 * float(np.sqrt(np.mean(hand_tracking ** 2))),
        "final_error_vs_query_mm": 1e3 * float(np.linalg.norm(p[-1] - query)),
        "final_error_vs_dmp_final_mm": 1e3 * float(np.linalg.norm(p[-1] - p_desired[-1])),
        "final_error_vs_goal_mm": 1e3 * float(np.linalg.norm(p[-1] - p_goal)),
        "dmp_final_vs_goal_mm": 1e3 * float(np.linalg.norm(p_desired[-1] - p_goal)),
        "goal_error_mm": 1e3 * float(np.linalg.norm(p_goal - query)),
        "final_joint_error_vs_dmp_rad": float(np.abs(e[-1]).max()),
        "path_error_vs_true_max_mm": 1e3 * float(path_error.max()),
        "path_error_vs_true_rms_mm": 1e3 * float(np.sqrt(np.mean(path_error ** 2))),
        "desired_path_error_vs_true_max_mm": 1e3 * float(desired_path_error.max()),
        "desired_vs_rollout_max_rad": float(np.abs(q_desired - q_rollout).max()),
        "params_logged_vs_query_max": float(np.abs(dmp_params - params.to_vector()).max()),
        "y0_vs_start_max_rad": float(np.abs(params.y0 - theta_start).max()),
        "plant_vs_numpy_fk_max_m": float(np.abs(p - p_numpy).max()),
        "max_abs_actuation_Nm": float(np.abs(actuation).max()),
        "build_s": float(build_s),
        "wall_s": float(wall_s),
        "realtime_factor": float(duration / wall_s),
    }


def summary(per: list[dict]) -> dict:
    """The worst (or mean) of every query's numbers."""
    def stat(key, fn=max):
        return float(fn([p[key] for p in per]))

    return {
        "joint_max_abs_error_rad": np.max([p["joint_max_abs_error_rad"] for p in per], axis=0).tolist(),
        "joint_rms_error_rad": np.sqrt(np.mean(np.square([p["joint_rms_error_rad"] for p in per]),
                                               axis=0)).tolist(),
        "hand_tracking_max_mm": stat("hand_tracking_max_mm"),
        "hand_tracking_rms_mm_mean": stat("hand_tracking_rms_mm", np.mean),
        "final_error_vs_query_mm_mean": stat("final_error_vs_query_mm", np.mean),
        "final_error_vs_query_mm_max": stat("final_error_vs_query_mm"),
        "final_error_vs_dmp_final_mm_max": stat("final_error_vs_dmp_final_mm"),
        "goal_error_mm_mean": stat("goal_error_mm", np.mean),
        "path_error_vs_true_max_mm": stat("path_error_vs_true_max_mm"),
        "desired_vs_rollout_max_rad": stat("desired_vs_rollout_max_rad"),
        "params_logged_vs_query_max": stat("params_logged_vs_query_max"),
        "plant_vs_numpy_fk_max_m": stat("plant_vs_numpy_fk_max_m"),
        "max_abs_actuation_Nm": stat("max_abs_actuation_Nm"),
        "realtime_factor_min": stat("realtime_factor", min),
        "realtime_factor_mean": stat("realtime_factor", np.mean),
    }
