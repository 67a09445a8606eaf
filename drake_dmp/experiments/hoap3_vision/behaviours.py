"""The Sec. 3.2 behaviours: each runs its closed loops (or GPR queries) and returns ``(numbers,
logs)``: the JSON-able numbers of its report section and its log groups (name -> arrays):
``training``, ``static``, ``accuracy``, ``moving`` (+ ``moving_no_filter``,
``moving_goal_and_query_filter``), ``walking``, ``left_arm`` (+ ``left_arm_right``), ``faults``
(+ ``faults_no_gate``, ``faults_reference``: the ``moving`` run, saved once)."""

import dataclasses

import numpy as np

from drake_dmp.analysis import path_distance, resample_by_arc_length
from drake_dmp.dmp import rollout
from drake_dmp.experiments.hoap3_vision.demos import Setup, fk_left, fk_right
from drake_dmp.experiments.hoap3_vision.loop import simulate_arm, simulate_walking
from drake_dmp.experiments.hoap3_vision.metrics import (fault_metrics, reach_metrics, round_floats,
                                                        smoothness_verdict, walking_metrics)
from drake_dmp.grids import grid_points
from drake_dmp.loo import trajectory_error
from drake_dmp.mpg import encode_database
from drake_dmp.robots import HOAP3_MIRROR, hoap3_arm_limits
from drake_dmp.systems.sources import ObjectMotionConfig

__all__ = ["smoothness_by_design", "training_and_loo", "static_object", "accuracy_map", "moving_object",
           "walk_and_reach", "left_arm",
           "vision_faults", "log_path"]


def log_path(group: str) -> str:
    """Where ``save_result`` writes log ``group`` of Sec. 3.2 in the results directory (numbers' ``log``)."""
    return f"logs/3.2/{group}.npz"


def _hp_dict(hp) -> dict | None:
    return None if hp is None else {"length_scales_m": np.asarray(hp.length_scales).tolist(),
                                    "sigma_f": float(hp.sigma_f), "sigma_n": float(hp.sigma_n)}


def _cached_run(setup: Setup, key: str, make):
    return setup.runs[key] if key in setup.runs else setup.runs.setdefault(key, make())


def smoothness_by_design(metrics: dict, limits) -> dict:
    """design -> :func:`~.metrics.smoothness_verdict` against the "no_filter" design of the same
    run (metrics: design -> reach_metrics with the period); {} without that baseline."""
    if "no_filter" not in metrics:
        return {}
    return {name: round_floats(smoothness_verdict(m, metrics["no_filter"], limits)) for name, m in metrics.items()}


def training_and_loo(setup: Setup):
    """The demonstrations, the vision-estimated queries and leave-one-out over N."""
    c, demos = setup.config, setup.demos
    loo = setup.loo if setup.loo is not None else setup.run_loo()
    lim = hoap3_arm_limits("right")
    theta_all = np.concatenate([d.theta_measured for d in demos])
    margin = np.rad2deg(np.minimum(theta_all - lim[:, 0], lim[:, 1] - theta_all).min(axis=0))
    deviations = [np.max(np.linalg.norm(resample_by_arc_length(d.p, n=200) - (
        setup.start + np.outer(np.linspace(0, 1, 200), d.target - setup.start)), axis=1)) for d in demos]
    durations = np.array([d.duration for d in demos])
    dist = np.linalg.norm(setup.targets - setup.start, axis=1)
    e_sys = np.linalg.norm(setup.vision_error(setup.targets), axis=1)
    e_q = np.linalg.norm(setup.queries_vision - setup.targets, axis=1)
    grid_err = np.linalg.norm(setup.vision_error(setup.vision_error.calibration_grid()), axis=1)
    ik_residual = max(float(np.abs(fk_right(d.theta) - d.p).max()) for d in demos)
    sel = loo.scores_cartesian if loo.scores_cartesian is not None else loo.scores
    approximation = []
    if c.loo_approximation:  # each demonstration against its own DMP: the floor of the LOO score
        for n in loo.n_basis:
            params = encode_database(setup.db_vision, n_basis=n)
            approximation.append(1e3 * float(np.mean([
                trajectory_error(p, ex.t, ex.y, dt=c.dt, fk=fk_right)[1] for p, ex in zip(params, setup.db_vision)])))
    out = {
        "n_demos": len(demos), "lattice_shape": [int(n) for n in c.lattice_shape],
        "spacing_m": ((setup.box_hi - setup.box_lo) / (np.asarray(c.lattice_shape) - 1)).tolist(),
        "box_lo": setup.box_lo.tolist(), "box_hi": setup.box_hi.tolist(),
        "reach_distance_m": [float(dist.min()), float(dist.max())],
        "duration_s": [float(durations.min()), float(durations.max())],
        "samples_total": int(sum(len(d.t) for d in demos)), "ik_redraws": int(sum(d.redraws for d in demos)),
        "ik_max_residual_m": ik_residual,
        "path_deviation_from_straight_mm": {"mean": 1e3 * float(np.mean(deviations)),
                                            "max": 1e3 * float(np.max(deviations))},
        "joint_limit_margin_deg": margin.tolist(), "theta_start_deg": np.rad2deg(setup.theta_start).tolist(),
        "vision_systematic_error_mm": {"mean_training": 1e3 * float(e_sys.mean()), "max_training": 1e3 * float(
            e_sys.max()), "mean_workspace_grid": 1e3 * float(grid_err.mean())},
        "training_query_error_mm": {"mean": 1e3 * float(e_q.mean()), "max": 1e3 * float(e_q.max())},
        "vision_noise_std_mm": 1e3 * setup.vision_config.noise_std, "hyperparams_from": c.hyperparams_from,
        "hyperparams": _hp_dict(setup.hyperparams), "hyperparams_true_queries": _hp_dict(setup.hyperparams_true),
        "loo": {"n_basis": list(loo.n_basis), "score_cartesian_mm": (1e3 * loo.scores_cartesian).tolist(),
                "score_joint_rad": loo.scores.tolist(), "dmp_approximation_cartesian_mm": approximation,
                "duration_error_ms": (1e3 * loo.duration_errors.mean(axis=1)).tolist(),
                "chosen_n_basis": int(loo.chosen_n_basis), "argmin_n_basis": int(loo.n_basis[int(np.argmin(sel))]),
                "tolerance": loo.tolerance, "selected_on": loo.selected_on,
                "relative_spread": float(sel.max() / sel.min() - 1.0), "seconds": loo.seconds.tolist()},
        "n_basis_used": int(setup.chosen_n_basis()), "demo_seconds": setup.demo_seconds}
    return out, {"training": {
        "targets": setup.targets, "queries_vision": setup.queries_vision, "start": setup.start,
        "theta_start": setup.theta_start, "demo_offsets": np.cumsum([0] + [len(d.t) for d in demos]),
        "demo_t": np.concatenate([d.t for d in demos]), "demo_p": np.concatenate([d.p for d in demos]),
        "demo_theta_measured": theta_all}}


def static_object(setup: Setup):
    """A static object in the workspace: the closed-loop reach and its nearest demonstrations."""
    c = setup.config
    p = np.asarray(c.static_object, dtype=float)
    resting = ObjectMotionConfig.resting_at(p)
    run = simulate_arm(setup, motion=resting)
    period = setup.vision_config.period
    metrics = reach_metrics(run, c.time_step, period=period)
    variants = {name: round_floats(reach_metrics(simulate_arm(setup, motion=resting, **kw), c.time_step,
                                                 period=period))
                for name, kw in (("no_filter", dict(goal_filter_time_constant=0.0)), ("goal_and_query_filter", dict(
                    query_filter_time_constant=c.compare_query_filter_time_constant))) if c.compare_filters}
    order = np.argsort(np.linalg.norm(setup.targets - p, axis=1))
    nearest, far = order[:c.nearest_demos], order[-c.nearest_demos:]
    d_gen = [path_distance(run.hand, setup.demos[i].p) for i in nearest]
    d_pairs = [path_distance(setup.demos[i].p, setup.demos[j].p) for a, i in enumerate(nearest)
               for j in nearest[a + 1:]]
    d_far = [path_distance(run.hand, setup.demos[i].p) for i in far]
    out = {"object": p.tolist(), "inside_box": bool(np.all((p >= setup.box_lo) & (p <= setup.box_hi))),
           **round_floats(metrics), "nearest_demos": nearest.tolist(),
           "nearest_end_point_distance_mm": (1e3 * np.linalg.norm(setup.targets[nearest] - p, axis=1)).tolist(),
           "path_distance_to_nearest_mm": 1e3 * float(np.mean(d_gen)),
           "path_distance_between_nearest_mm": 1e3 * float(np.mean(d_pairs)) if d_pairs else float("nan"),
           "path_distance_to_farthest_mm": 1e3 * float(np.mean(d_far)), "variants": variants,
           "smoothness": smoothness_by_design({"goal_filter": metrics, **variants}, c.smoothness),
           "log": log_path("static")}
    return out, {"static": run.arrays()}


def accuracy_map(setup: Setup):
    """||FK(g(q)) - p|| on a grid of the workspace, the systematic vision error learned or not."""
    c = setup.config
    grid = grid_points(setup.box_lo, setup.box_hi, c.accuracy_spacing, whole=False)
    rng = np.random.default_rng([c.query_seed, 2])
    seen_clean = setup.vision_error.estimate(grid)
    seen = seen_clean + setup.vision_config.noise_std * rng.standard_normal(grid.shape)

    def goal_error(which, queries):
        V = setup.mpg(which).query_vector(queries)
        return np.linalg.norm(fk_right(V[:, 1:5]) - grid, axis=1)

    cases = {
        "learned": ("vision", seen, "MPG trained on vision estimates, queried with vision estimates"),
        "not_learned": ("true", seen, "MPG trained on true end points, queried with vision estimates"),
        "learned_noise_free": ("vision", seen_clean, "as 'learned', the online query without noise"),
        "not_learned_noise_free": ("true", seen_clean, "as 'not learned', the online query without noise"),
        "no_vision": ("true", grid, "MPG trained on and queried with true positions (GPR alone)"),
    }
    if c.compare_hyperparams_from:
        cases["learned_hp_compare"] = ("vision_compare", seen, f"as 'learned', hyperparameters from "
                                       f"'{c.compare_hyperparams_from}'")
        cases["no_vision_hp_compare"] = ("true_compare", grid, f"as 'no vision', hyperparameters from "
                                         f"'{c.compare_hyperparams_from}'")
    errors = {name: goal_error(which, q) for name, (which, q, _) in cases.items()}
    vision_err = np.linalg.norm(seen - grid, axis=1)
    vision_sys = np.linalg.norm(seen_clean - grid, axis=1)
    out = {"n_points": int(len(grid)), "spacing_m": c.accuracy_spacing,
           "grid_shape": [int(np.unique(grid[:, i]).size) for i in range(3)],
           "vision_error_mm": {"mean": 1e3 * float(vision_err.mean()), "max": 1e3 * float(vision_err.max())},
           "vision_systematic_error_mm": {"mean": 1e3 * float(vision_sys.mean()), "max": 1e3 * float(vision_sys.max())},
           "cases": {name: {"mean_mm": 1e3 * float(e.mean()), "median_mm": 1e3 * float(np.median(e)),
                            "max_mm": 1e3 * float(e.max()), "description": cases[name][2]}
                     for name, e in errors.items()},
           "learned_fraction": float(1.0 - errors["learned"].mean() / errors["not_learned"].mean())}
    return out, {"accuracy": {"grid": grid, **{f"error_{name}": e for name, e in errors.items()}}}


def moving_object(setup: Setup):
    """The object moves during the reach; the GPR goal follows the vision estimate."""
    c, motion = setup.config, setup.config.moving
    variants = {"goal_filter": dict()}
    if c.compare_filters:
        variants["no_filter"] = dict(goal_filter_time_constant=0.0)
        variants["goal_and_query_filter"] = dict(query_filter_time_constant=c.compare_query_filter_time_constant)
    runs = {name: _cached_run(setup, f"moving_{name}", lambda kw=kw: simulate_arm(setup, motion=motion, **kw))
            for name, kw in variants.items()}
    metrics = {name: round_floats(reach_metrics(run, c.time_step, period=setup.vision_config.period))
               for name, run in runs.items()}
    run = runs["goal_filter"]
    t_plan, y_plan, _, _ = rollout(run.initial_params, dt=c.time_step, duration=run.t[-1], y0=run.q0)
    plan_hand = fk_right(y_plan)
    out = {"waypoints": motion.waypoints, "times": motion.times,
           "object_travel_mm": 1e3 * float(np.linalg.norm(np.subtract(motion.waypoints[-1], motion.waypoints[0]))),
           "original_plan_final_error_mm": 1e3 * float(np.linalg.norm(plan_hand[-1] - run.p_true[-1])),
           "variants": metrics, "smoothness": smoothness_by_design(metrics, c.smoothness),
           "goal_filter_time_constant": c.goal_filter_time_constant,
           "query_filter_time_constant": c.compare_query_filter_time_constant, "log": log_path("moving")}
    return out, {"moving": {**run.arrays(), "plan_t": t_plan, "plan_hand": plan_hand},
                 **{f"moving_{name}": r.arrays() for name, r in runs.items() if name != "goal_filter"}}


def walk_and_reach(setup: Setup):
    """The full HOAP-3 walks towards an object outside the workspace, then reaches it."""
    run = simulate_walking(setup)
    out = walking_metrics(run, box_lo=setup.box_lo, box_hi=setup.box_hi, theta_start=setup.theta_start)
    return {**out, "log": log_path("walking")}, {"walking": run.arrays()}


def left_arm(setup: Setup):
    """The right arm's database with all joint signs changed drives the left arm."""
    c = setup.config
    p_right = np.asarray(c.left_target_right, dtype=float)
    p_left = HOAP3_MIRROR * p_right
    left = simulate_arm(setup, side="left", motion=ObjectMotionConfig.resting_at(p_left))
    right = simulate_arm(setup, side="right", motion=ObjectMotionConfig.resting_at(p_right))
    period = setup.vision_config.period
    ml, mr = reach_metrics(left, c.time_step, period=period), reach_metrics(right, c.time_step, period=period)
    # The mirrored database is the exact mirror image of the right one.
    grid = grid_points(setup.box_lo, setup.box_hi, 2 * c.accuracy_spacing, whole=False)
    g_right = setup.mpg("vision").query_vector(grid)[:, 1:5]
    g_left = setup.mpg("left").query_vector(HOAP3_MIRROR * grid)[:, 1:5]
    mirror_identity = float(np.max(np.abs(g_left + g_right)))
    # Accuracy over the mirrored box: vision error mirror-symmetric or not.
    rng = np.random.default_rng([c.query_seed, 3])
    grid_l = HOAP3_MIRROR * grid
    noise = setup.vision_config.noise_std * rng.standard_normal(grid.shape)
    q_sym = HOAP3_MIRROR * setup.vision_error.estimate(grid) + noise
    q_asym = setup.vision_error.estimate(grid_l) + noise
    err = {name: 1e3 * float(np.mean(np.linalg.norm(fk_left(setup.mpg("left").query_vector(q)[:, 1:5]) - grid_l,
                                                    axis=1)))
           for name, q in (("symmetric_vision", q_sym), ("asymmetric_vision", q_asym))}
    e_l = np.linalg.norm(setup.vision_error(grid_l), axis=1)
    e_mis = np.linalg.norm(setup.vision_error(grid_l) - HOAP3_MIRROR * setup.vision_error(grid), axis=1)
    out = {"target_left": p_left.tolist(), "target_right": p_right.tolist(),
           "left": round_floats(ml), "right": round_floats(mr),
           "left_final_error_mm": ml["final_error_mm"],
           "mirror_of_right_hand_deviation_mm": 1e3 * float(np.max(np.linalg.norm(
               left.hand - HOAP3_MIRROR * right.hand, axis=1))),
           "joint_mirror_deviation_rad": float(np.max(np.abs(left.q + right.q))),
           "database_mirror_identity_rad": mirror_identity,
           "accuracy_left_box_mm": err,
           "vision_error_left_box_mm": 1e3 * float(e_l.mean()),
           "vision_error_asymmetry_mm": 1e3 * float(e_mis.mean()),
           "log": log_path("left_arm")}
    return out, {"left_arm": left.arrays(), "left_arm_right": right.arrays()}


def vision_faults(setup: Setup):
    """Dropped frames and outliers during the moving reach (the moving reach without faults is
    the reference: log group ``faults_reference``, the same run as ``moving``)."""
    c, f, motion = setup.config, setup.config.faults, setup.config.moving
    ref = _cached_run(setup, "moving_goal_filter", lambda: simulate_arm(setup, motion=motion))
    runs = {"faults": simulate_arm(setup, motion=motion, faults=f)}
    if f.compare_without_gate:
        no_gate = dataclasses.replace(setup.vision_config, reject_outliers=False)
        runs["faults_no_gate"] = simulate_arm(setup, motion=motion, faults=f, vision_config=no_gate)
    period = setup.vision_config.period
    out = {"dropped_frames_scheduled": list(f.dropped_frames), "outlier_frames_scheduled": list(f.outlier_frames),
           "dropout_probability": f.dropout_probability, "outlier_probability": f.outlier_probability,
           "outlier_magnitude_m": f.outlier_magnitude, "outlier_gate_m": setup.vision_config.outlier_gate,
           "reference": round_floats(reach_metrics(ref, c.time_step, period=period))}
    for name, run in runs.items():
        out[name] = fault_metrics(run, ref, period=period, dropout_probability=f.dropout_probability,
                                  outlier_probability=f.outlier_probability, dt=c.time_step)
        if name != "faults":  # the same faults, the gate off: what the gate changes
            gated = runs["faults"]
            out[name].update({
                "max_hand_vs_gated_mm": 1e3 * float(np.max(np.linalg.norm(run.hand - gated.hand, axis=1))),
                "max_q_desired_vs_gated_mrad": 1e3 * float(np.max(np.abs(run.q_desired - gated.q_desired))),
                "max_goal_vs_gated_mm": 1e3 * float(np.max(np.linalg.norm(
                    fk_right(run.filtered_goal) - fk_right(gated.filtered_goal), axis=1)))})
    out["log"] = log_path("faults")
    return out, {**{name: run.arrays() for name, run in runs.items()}, "faults_reference": ref.arrays()}
