"""Numbers from the Sec. 3.2 logs: pure numpy functions of the arrays of an ``ArmRun`` / ``WalkRun``
(:mod:`.loop`) or their saved log groups, testable without Drake."""

import numpy as np

from drake_dmp.analysis import frame_indices, settling_time, steps_at_events, switch_times, tracking_error
from drake_dmp.dmp import rollout

__all__ = ["reach_metrics", "command_smoothness", "smoothness_verdict", "reach_index", "walking_metrics",
           "fault_metrics", "round_floats"]


def round_floats(d: dict, digits: int = 4) -> dict:
    """``d`` with its float values rounded to ``digits`` (the reported precision)."""
    return {k: (round(v, digits) if isinstance(v, float) else v) for k, v in d.items()}


def command_smoothness(t, v_desired, a_desired, period: float) -> dict:
    """How the DMP's command changes at the camera frames (``period``), where the GPR's new goal,
    duration and weights arrive (:func:`drake_dmp.analysis.steps_at_events`, largest over the
    joints): the largest step of the commanded velocity and acceleration into a sample at a
    frame, each over the movement's peak |v_desired|, |a_desired| (``*_over_peak``), the mean
    over the frames, and over the largest step between frames (``*_over_between``: about 1 for
    a continuous command, large for one that jumps). q_desired itself is the DMP's continuous
    state and cannot step; v_desired = z / tau steps only with tau; a_desired steps with g, w
    and tau unless they change continuously."""
    out = {}
    for name, x, unit in (("velocity", v_desired, "rad_s"), ("acceleration", a_desired, "rad_s2")):
        steps, peak = steps_at_events(t, x, period), max(float(np.max(np.abs(x))), 1e-12)
        out.update({f"{name}_step_at_frames_{unit}": steps["max_at_events"],
                    f"{name}_step_over_peak": steps["max_at_events"] / peak,
                    f"{name}_step_mean_over_peak": steps["mean_at_events"] / peak,
                    f"{name}_step_over_between": steps["max_at_events"] / max(steps["max_between_events"], 1e-12)})
    return out


def smoothness_verdict(design: dict, baseline: dict, limits) -> dict:
    """Pass/fail of a design's command against fixed limits and against the no-filter baseline
    of the same run (both dicts of :func:`reach_metrics` with ``period``): ``velocity_ok``:
    velocity step over peak <= ``limits.velocity_step_over_peak``; ``acceleration_ok``: the same
    for the acceleration; ``jerk_ok``: RMS commanded jerk <= ``limits.rms_jerk_over_baseline`` x
    the baseline's; ``smooth`` all three. Also the design over the baseline for each number
    (``*_vs_baseline``). The baseline itself fails ``jerk_ok`` by definition (ratio 1): a design
    must be better than no filter."""
    ratio = lambda key: float(design[key] / max(baseline[key], 1e-12))  # noqa: E731
    out = {"velocity_step_over_peak": design["velocity_step_over_peak"],
           "acceleration_step_over_peak": design["acceleration_step_over_peak"],
           "velocity_step_vs_baseline": ratio("velocity_step_at_frames_rad_s"),
           "acceleration_step_vs_baseline": ratio("acceleration_step_at_frames_rad_s2"),
           "rms_jerk_vs_baseline": ratio("rms_commanded_jerk_rad_s3"),
           "peak_jerk_vs_baseline": ratio("peak_commanded_jerk_rad_s3"),
           "velocity_ok": bool(design["velocity_step_over_peak"] <= limits.velocity_step_over_peak),
           "acceleration_ok": bool(design["acceleration_step_over_peak"] <= limits.acceleration_step_over_peak)}
    out["jerk_ok"] = bool(out["rms_jerk_vs_baseline"] <= limits.rms_jerk_over_baseline)
    out["smooth"] = bool(out["velocity_ok"] and out["acceleration_ok"] and out["jerk_ok"])
    return out


def reach_metrics(run, dt: float, *, period: float | None = None) -> dict:
    """Final errors, peak velocities, commanded jerk of an arm run (``run.fk``,
    ``initial_params``, ``q0`` and the logged arrays; ``dt`` the log period) and, with the
    camera ``period``, :func:`command_smoothness`."""
    final_hand = run.hand[-1]
    p_end = run.p_true[-1]
    dq = np.abs(np.diff(run.q_desired, axis=0))
    jerk = np.diff(run.a_desired, axis=0) / dt
    hand_speed = np.linalg.norm(np.diff(run.hand, axis=0), axis=1) / dt
    settled = settling_time(run.t, run.hand, run.p_true, tolerance=0.01)
    n_start = min(int(round(0.3 / dt)) + 1, len(run.t))
    _, y_plan, _, _ = rollout(run.initial_params, dt=dt, duration=(n_start - 1) * dt, y0=run.q0)
    start_dev = np.linalg.norm(run.hand[:n_start] - run.fk(y_plan[:n_start]), axis=1)
    return {
        "final_error_mm": 1e3 * float(np.linalg.norm(final_hand - p_end)),
        "final_goal_error_mm": 1e3 * float(np.linalg.norm(run.fk(run.filtered_goal[-1]) - p_end)),
        "final_vision_error_mm": 1e3 * float(np.linalg.norm(run.query[-1] - p_end)),
        "final_tracking_error_rad": float(np.max(np.abs(run.q[-1] - run.q_desired[-1]))),
        "duration_s": float(run.t[-1]),
        "tau_initial_s": float(run.initial_params.tau),
        "tau_final_s": float(run.tau[-1]),
        "time_within_1cm_s": float(run.t[-1]) if settled is None else settled,
        "start_deviation_from_plan_mm": 1e3 * float(start_dev.max()),
        "peak_joint_velocity_rad_s": float(np.max(np.abs(run.v))),
        "peak_commanded_velocity_rad_s": float(np.max(np.abs(run.v_desired))),
        "peak_hand_speed_m_s": float(np.max(hand_speed)),
        "max_q_desired_step_mrad": 1e3 * float(dq.max()),
        "peak_commanded_jerk_rad_s3": float(np.max(np.abs(jerk))),
        "rms_commanded_jerk_rad_s3": float(np.sqrt(np.mean(np.sum(jerk ** 2, axis=1)))),
        "max_goal_step_mm": 1e3 * float(np.max(np.linalg.norm(np.diff(run.fk(run.goal), axis=0), axis=1))),
        "peak_actuation_Nm": float(np.max(np.abs(run.actuation))),
        "wall_s": run.wall_seconds,
        "realtime_factor": float(run.t[-1] / run.wall_seconds) if run.wall_seconds > 0 else float("nan"),
        **(command_smoothness(run.t, run.v_desired, run.a_desired, period) if period else {}),
    }


def reach_index(t, t_reach: float) -> int:
    """The first sample at or after ``t_reach`` (the last one if it never happened)."""
    k = int(np.searchsorted(t, t_reach)) if np.isfinite(t_reach) else len(t) - 1
    return min(k, len(t) - 1)


def walking_metrics(run, *, box_lo, box_hi, theta_start) -> dict:
    """The walking run's numbers (times, supervisor modes, the object in C, base and arm motions, final errors)."""
    box_lo, box_hi = np.asarray(box_lo, dtype=float), np.asarray(box_hi, dtype=float)
    k = reach_index(run.t, run.t_reach)
    p0 = run.p_CO_true[0]
    p_reach = run.p_CO_true[k]
    inside_margin = float(np.min(np.minimum(p_reach - box_lo, box_hi - p_reach)))
    return {"object_W": run.object_W.tolist(),
            "object_C_start": p0.tolist(),
            "start_outside_by_mm": 1e3 * float(np.linalg.norm(np.maximum(0, np.maximum(box_lo - p0, p0 - box_hi)))),
            "start_variance": float(run.variance[0]),
            "t_reach_s": run.t_reach, "t_done_s": run.t_done,
            "steps": int(run.step_count[-1]),
            "base_final": run.q[-1, :3].tolist(),
            "object_C_at_reach": p_reach.tolist(),
            "inside_at_reach": bool(np.all((p_reach >= box_lo) & (p_reach <= box_hi))),
            "inside_margin_at_reach_mm": 1e3 * inside_margin,
            "variance_at_reach": float(run.variance[k]),
            "base_moved_during_reach_mm": 1e3 * float(np.max(np.linalg.norm(run.q[k:, :2] - run.q[k, :2], axis=1))),
            "arm_deviation_while_walking_mrad": 1e3 * float(np.max(np.abs(run.q[:k, 3:7] - theta_start))),
            "left_arm_deviation_mrad": 1e3 * float(np.max(np.abs(run.q[:, 7:11] + theta_start))),
            "final_error_mm": 1e3 * float(np.linalg.norm(run.hand_C[-1] - run.p_CO_true[-1])),
            "final_error_world_mm": 1e3 * float(np.linalg.norm(run.hand_W[-1] - run.object_W)),
            "peak_base_speed_m_s": float(np.max(np.linalg.norm(run.v[:, :2], axis=1))),
            "duration_s": float(run.t[-1]), "wall_s": run.wall_seconds,
            "realtime_factor": float(run.t[-1] / run.wall_seconds),
            "step_end_times_s": [t for t, before, after in switch_times(run.t, run.stepping) if after < before]}


def fault_metrics(run, ref, *, period: float, dropout_probability: float, outlier_probability: float,
                  dt: float) -> dict:
    """A run with vision faults against the fault-free reference ``ref``: frames dropped,
    outliers, rejections (from the logged uniform draws and ``valid``), and how far the hand,
    the command and the query moved from the reference."""
    fr = frame_indices(run.t, period)[1:]  # periodic frames k >= 1 (frame 0 follows the acquisition)
    u = run.uniform[fr]
    dropped = u[:, 0] < dropout_probability
    outlier = u[:, 1] < outlier_probability
    invalid = run.valid[fr] < 0.5
    first_fault = int(np.argmax(run.valid < 0.5)) if np.any(run.valid < 0.5) else len(run.t)
    return {**round_floats(reach_metrics(run, dt, period=period)),
            "same_noise_as_reference_until_first_fault": bool(
                np.array_equal(run.query[:first_fault], ref.query[:first_fault])),
            "first_fault_s": float(run.t[min(first_fault, len(run.t) - 1)]),
            "frames": int(len(fr)), "frames_dropped": int(dropped.sum()),
            "frames_outlier": int(outlier.sum()),
            "frames_outlier_not_dropped": int((outlier & ~dropped).sum()),
            "frames_rejected": int((invalid & ~dropped).sum()),
            "final_hand_vs_reference_mm": 1e3 * float(np.linalg.norm(run.hand[-1] - ref.hand[-1])),
            "max_hand_vs_reference_mm": 1e3 * float(np.max(np.linalg.norm(run.hand - ref.hand, axis=1))),
            "max_q_desired_vs_reference_mrad": 1e3 * float(tracking_error(run.q_desired, ref.q_desired).max.max()),
            "max_query_jump_mm": 1e3 * float(np.max(np.linalg.norm(np.diff(run.query, axis=0), axis=1)))}
