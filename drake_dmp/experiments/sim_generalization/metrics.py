"""The numbers of Sec. 3.1 a) .. f): each step takes the :class:`Setup` and returns ``(numbers,
logs)`` -- the ``summary.json`` entry and the arrays of its figure. The generic evaluation (goal
errors, trajectory errors vs N, query time, goal-only baseline) is :mod:`drake_dmp.evaluation`;
the two helpers at the top are the arm's geometry."""

import numpy as np

from drake_dmp import evaluation as ev
from drake_dmp._blas import single_threaded_blas
from drake_dmp.dmp import fit_dmp
from drake_dmp.grids import grid_points, lattice_counts
from drake_dmp.kinematics import hoap3_ik
from drake_dmp.loo import choose_n_basis, leave_one_out, trajectory_error
from drake_dmp.robots import HOAP3_ARM_LINK1, HOAP3_ARM_LINK2, HOAP3_ARM_LINK3, hoap3_arm_limits

__all__ = ["training_set", "goal_error", "trajectory_error_vs_n", "query_time_vs_n", "loo_vs_n",
           "goal_only_baseline", "shoulder_position", "reach_shell"]


def shoulder_position() -> np.ndarray:
    """The right shoulder in the CHEST frame C (m)."""
    return np.array([0.0, -HOAP3_ARM_LINK1, 0.0])


def reach_shell(limits=None) -> tuple[float, float]:
    """Distances from the shoulder the hand can have over the elbow range (m)."""
    lo, hi = (hoap3_arm_limits("right") if limits is None else np.asarray(limits))[3]
    l2, l3, elbow = HOAP3_ARM_LINK2, HOAP3_ARM_LINK3, np.linspace(lo, hi, 2001)
    r = np.sqrt(l2 ** 2 + l3 ** 2 + 2 * l2 * l3 * np.cos(elbow))
    return float(r.min()), float(r.max())


def _hp_dict(hp) -> dict:
    return {"length_scales_m": np.asarray(hp.length_scales).tolist(), "sigma_f": float(hp.sigma_f),
            "sigma_n": float(hp.sigma_n)}


def _margin_deg(reaches, lim) -> list:
    theta = np.concatenate([r.theta for r in reaches])
    return np.rad2deg(np.minimum(theta - lim[:, 0], lim[:, 1] - theta).min(axis=0)).tolist()


def training_set(setup) -> tuple[dict, dict]:
    """a) Numbers of the training set and the arrays of Figs. 1 and 3a."""
    reaches, c = setup.train_reaches, setup.config
    durations = np.array([r.duration for r in reaches])
    goal_ik = hoap3_ik(setup.train_queries + setup.p_CR, theta_init=setup.theta_start, theta_rest=setup.theta_rest,
                       posture_gain=c.ik_posture_gain)
    out = {"n_reaches": len(reaches), "grid_shape": lattice_counts(setup.box_lo, setup.box_hi, c.train_spacing).tolist(),
           "n_test_reaches": len(setup.test_reaches), "samples_total": int(sum(len(r.t) for r in reaches)),
           "duration_min_s": float(durations.min()), "duration_max_s": float(durations.max()),
           "p_CR": setup.p_CR.tolist(), "start_point_R": setup.start.tolist(),
           "theta_start_deg": np.rad2deg(setup.theta_start).tolist(),
           "joint_limit_margin_deg": _margin_deg(reaches, setup.limits),
           "test_joint_limit_margin_deg": _margin_deg(setup.test_reaches, setup.limits),
           "ik_max_residual_m": max(float(np.abs(setup.fk(r.theta) - r.p).max()) for r in reaches + setup.test_reaches),
           "goal_path_independence_rad": float(np.max(np.abs(goal_ik - np.stack([r.theta[-1] for r in reaches]))))}
    log = {"t": np.concatenate([r.t for r in reaches]), "p": np.concatenate([r.p for r in reaches]),
           "theta": np.concatenate([r.theta for r in reaches]), "offsets": np.cumsum([0] + [len(r.t) for r in reaches]),
           "train_queries": setup.train_queries, "test_queries": setup.test_queries, "start": setup.start,
           "box_lo": setup.box_lo, "box_hi": setup.box_hi}
    return out, {"training": log}


def goal_error(setup) -> tuple[dict, dict]:
    """b) MPG goal error ||FK(g) - q|| on the test grid inside the box and outside (Fig. 2)."""
    c, lo, hi = setup.config, setup.box_lo, setup.box_hi
    mpg = setup.mpg(c.compare_n_basis)
    Q_in = grid_points(lo, hi, c.test_spacing)
    inside = ev.goal_errors(model=mpg, queries=Q_in, fk=setup.fk)
    tau_err = np.abs(inside.tau - np.array([setup.duration(q) for q in Q_in]))
    m = c.extension_margin
    Q_ext = grid_points(lo - m, hi + m, c.test_spacing) if m > 0 else Q_in
    ext = ev.goal_errors(model=mpg, queries=Q_ext, fk=setup.fk, with_std=True)
    outside = ev.distance_outside_box(Q_ext, lo=lo, hi=hi)
    r_min, r_max = reach_shell(setup.limits)
    r = np.linalg.norm(Q_ext + setup.p_CR - shoulder_position(), axis=1)
    reachable = (r >= r_min + 1e-3) & (r <= r_max - 1e-3)
    bins = ev.errors_by_distance(distances=outside[reachable], errors=ext.errors[reachable], std=ext.std[reachable],
                                 width=0.01, max_distance=m + 0.03)
    out_sel = reachable & (outside > 0)
    log_e, log_s = np.log(ext.errors[out_sel] + 1e-12), np.log(ext.std[out_sel] + 1e-12)
    stats = ev.error_statistics(inside.errors, scale=1e3, suffix="_mm", below=1e-3)
    by_class = ev.mean_by_lattice_class(Q_in, inside.errors, origin=lo, spacing=c.train_spacing)
    out = {
        "n_basis": c.compare_n_basis, "n_queries": int(len(Q_in)), "grid_shape": lattice_counts(
            lo, hi, c.test_spacing).tolist(), "fraction_below_1mm": stats.pop("fraction_below"), **stats,
        "mean_mm_by_lattice_class": {str(k): 1e3 * v for k, v in by_class.items()},
        "tau_error_mean_ms": 1e3 * float(tau_err.mean()), "tau_error_max_ms": 1e3 * float(tau_err.max()),
        "outside": {
            "margin_m": m, "n_queries": int(len(Q_ext)), "n_reachable": int(reachable.sum()),
            "reach_shell_m": [r_min, r_max],
            "mean_outside_mm": 1e3 * float(ext.errors[out_sel].mean()) if np.any(out_sel) else float("nan"),
            "bins": [{"from_m": b["from"], "to_m": b["to"], "n": b["n"], "mean_error_mm": 1e3 * b["mean"],
                      "max_error_mm": 1e3 * b["max"], "mean_std": b["mean_std"]} for b in bins],
            "log_error_log_std_correlation": float(np.corrcoef(log_e, log_s)[0, 1]) if out_sel.sum() > 2
            else float("nan"),
        },
        "hyperparams_from": c.gpr_hyperparams_from, "hyperparams": _hp_dict(mpg.hyperparams),
    }
    if "mpg_all" in setup.variants():
        alt = setup.mpg(c.compare_n_basis, all_parameter_ml=True)
        e_alt = ev.goal_errors(model=alt, queries=Q_in, fk=setup.fk).errors
        out["all_parameter_ml"] = {"mean_mm": 1e3 * float(e_alt.mean()), "max_mm": 1e3 * float(e_alt.max()),
                                   "hyperparams": _hp_dict(alt.hyperparams)}
    logs = {"Q_ext": Q_ext, "err_ext": ext.errors, "std_ext": ext.std, "outside": outside, "reachable": reachable}
    return out, {"goal_error": logs}


def _references(setup) -> list:
    return [(r.target, r.t, r.theta) for r in setup.test_reaches]


def trajectory_error_vs_n(setup) -> tuple[dict, dict]:
    """c) Eq. 17 errors of MPG, RTG and the DMP approximation at the cell centres, vs N."""
    c, ns = setup.config, [int(n) for n in setup.config.n_basis]
    reach_of = {tuple(r.target): r for r in setup.test_reaches}
    generalizers = {"dmp": lambda n, q: fit_dmp(reach_of[tuple(q)].t, reach_of[tuple(q)].theta, n_basis=n)}
    generalizers.update({k: (lambda n, q, k=k: setup.model(k, n).query(q)) for k in setup.variants()})

    def progress(n, means, seconds):
        setup.progress(f"    N={n:3d}: Cartesian error " + ", ".join(
            f"{k.upper()} {1e3 * v:.3f} mm" for k, v in means.items()) + f"  [{seconds:.1f} s]")

    curves = ev.trajectory_errors_vs_n(n_basis=ns, generalizers=generalizers, references=_references(setup),
                                       dt=c.dt, fk=setup.fk, progress=progress)
    out = {"n_basis": ns, "n_queries": len(setup.test_reaches)}
    for k, e in curves.items():
        cart, joint = e.cartesian.mean(axis=1), e.joint.mean(axis=1)
        out[k] = {"cartesian_mm": (1e3 * cart).tolist(), "cartesian_max_mm": (1e3 * e.cartesian.max(axis=1)).tolist(),
                  "joint_rad": joint.tolist(),
                  "enough_n_cartesian": choose_n_basis(ns, cart, tolerance=c.enough_tolerance),
                  "enough_n_joint": choose_n_basis(ns, joint, tolerance=c.enough_tolerance)}
        if k != "dmp":
            out[k].update(goal_mm=(1e3 * e.goal.mean(axis=1)).tolist(), tau_ms=(1e3 * e.tau.mean(axis=1)).tolist())
    if c.compare_n_basis in ns:
        i = ns.index(c.compare_n_basis)
        out["at_compare_n"] = {k: {"cartesian_mm": out[k]["cartesian_mm"][i], "joint_rad": out[k]["joint_rad"][i]}
                               for k in curves}
    if "rtg" in setup.methods() and c.rtg_radius_sweep:
        out["rtg_default_radius_m"] = setup.rtg(c.compare_n_basis).influence_radius
        sweep = ev.trajectory_errors_vs_n(
            n_basis=[c.compare_n_basis], references=_references(setup), dt=c.dt, fk=setup.fk,
            generalizers={r: (lambda n, q, r=r: setup.rtg(n, influence_radius=r).query(q)) for r in c.rtg_radius_sweep})
        out["rtg_radius_sweep"] = [{"radius_m": float(r), "cartesian_mm": 1e3 * float(np.mean(e.cartesian[0]))}
                                   for r, e in sweep.items()]
    return out, {}


def query_time_vs_n(setup) -> tuple[dict, dict]:
    """d) Median wall time of one generalization (query -> DmpParams) for MPG and RTG vs N, with
    numpy's BLAS on one thread (timings independent of the cores other processes leave free)."""
    c, ns, rtg = setup.config, [int(n) for n in setup.config.n_basis], "rtg" in setup.methods()
    queriers = {"mpg": lambda n: setup.mpg(n).query, "mpg_vector": lambda n: setup.mpg(n).query_vector,
                **({"rtg": lambda n: setup.rtg(n).query} if rtg else {})}
    with single_threaded_blas():
        rows = setup.rtg(ns[0]).n_rows if rtg else None
        times = ev.query_times_vs_n(n_basis=ns, queriers=queriers, queries=setup.test_queries, repeats={
            "mpg": c.timing_repeats_mpg, "mpg_vector": c.timing_repeats_mpg, "rtg": c.timing_repeats_rtg})
    out = {"n_basis": ns, "mpg_s": times["mpg"], "mpg_vector_s": times["mpg_vector"]}
    if rtg:
        out.update(rtg_s=times["rtg"], ratio_rtg_over_mpg=[r / m for r, m in zip(times["rtg"], times["mpg"])],
                   rtg_rows=rows)
        if c.compare_n_basis in ns:
            out["ratio_at_compare_n"] = out["ratio_rtg_over_mpg"][ns.index(c.compare_n_basis)]
    return out, {}


def loo_vs_n(setup) -> tuple[dict, dict]:
    """e) Leave-one-out scores (Eqs. 17-18) of MPG and RTG vs N and the chosen N."""
    c, ns = setup.config, [int(n) for n in setup.config.n_basis]
    out = {"n_basis": ns, "select_on": c.loo_select_on, "tolerance": c.loo_tolerance}
    approx = np.array([[trajectory_error(p, ex.t, ex.y, dt=c.dt, fk=setup.fk)
                        for ex, p in zip(setup.db, setup.train_dmps(n))] for n in ns])  # (N, E, joint/Cart.)
    out["dmp"] = {"cartesian_mm": (1e3 * approx[:, :, 1].mean(axis=1)).tolist(),
                  "joint_rad": approx[:, :, 0].mean(axis=1).tolist()}
    for method in setup.variants():
        kwargs = dict(setup.fit_kwargs(), hyperparams=None if method == "mpg_all" else setup.hyperparams,
                      **(dict(influence_radius=c.rtg_influence_radius, solver=c.rtg_solver) if method == "rtg" else {}))
        setup.progress(f"  {method.upper()}:")
        res = leave_one_out(setup.db, method="mpg" if method == "mpg_all" else method, n_basis=ns, fk=setup.fk,
                            dt=c.dt, tolerance=c.loo_tolerance, select_on=c.loo_select_on, progress=setup.progress,
                            **kwargs)
        # The left-out generalization alone, per example: median of 5 runs (MPG), one run of E regressions (RTG).
        models = [] if method == "mpg_all" else [setup.model(method, n) for n in ns]
        with single_threaded_blas():
            seconds = [ev.median_call_time(call=m.loo_vectors, repeats=5 if method == "mpg" else 1) / len(setup.db)
                       for m in models]
        out[method] = {"generalization_s_per_example": seconds, "cartesian_mm": (1e3 * res.scores_cartesian).tolist(),
                       "joint_rad": res.scores.tolist(),
                       "duration_error_ms": (1e3 * res.duration_errors.mean(axis=1)).tolist(),
                       "seconds": res.seconds.tolist(), "chosen_n_basis": res.chosen_n_basis,
                       "chosen_n_basis_joint": choose_n_basis(ns, res.scores, tolerance=c.loo_tolerance),
                       "chosen_n_basis_cartesian": choose_n_basis(ns, res.scores_cartesian, tolerance=c.loo_tolerance)}
    q = setup.train_queries
    logs = {"mpg_length_scales_m": np.asarray(setup.mpg(c.compare_n_basis).hyperparams.length_scales),
            "train_query_on_box_face": np.any(np.isclose(q, setup.box_lo) | np.isclose(q, setup.box_hi), axis=1)}
    return out, {"loo": logs}


def goal_only_baseline(setup) -> tuple[dict, dict]:
    """f) The nearest training DMP with only its goal changed (the true IK goal, or MPG's) vs MPG,
    RTG and the true reach; the logs hold the paths of ``goal_only_plot_queries`` spread queries."""
    c, n = setup.config, setup.config.compare_n_basis
    goal_of = {tuple(r.target): r.theta[-1] for r in setup.test_reaches}

    def gen(kind, q):
        if kind in setup.methods():
            return setup.model(kind, n).query(q)
        goal = goal_of[tuple(q)] if kind == "goal_only" else setup.mpg(n).query(q).g
        return ev.goal_only_baseline(train_queries=setup.train_queries, train_params=setup.train_dmps(n), query=q,
                                     goal=goal)

    kinds = setup.methods() + ["goal_only", "goal_only_mpg_goal"]
    errors = ev.trajectory_errors_vs_n(n_basis=[n], references=_references(setup), dt=c.dt, fk=setup.fk,
                                       generalizers={k: (lambda _, q, k=k: gen(k, q)) for k in kinds})
    out = {"n_basis": n, "n_queries": len(setup.test_reaches)}
    for k, e in errors.items():
        out[k] = {"cartesian_mm": 1e3 * float(np.mean(e.cartesian[0])), "cartesian_max_mm": 1e3 * float(
            np.max(e.cartesian[0])), "joint_rad": float(np.mean(e.joint[0]))}
    log = {}
    for i, idx in enumerate(ev.farthest_point_subset(setup.test_queries, k=c.goal_only_plot_queries)):
        r = setup.test_reaches[idx]
        log[f"q{i}_target"] = r.target
        curves = {"true": (r.t, r.theta, r.p), **{k: setup.cartesian_path(gen(k, r.target))
                                                   for k in ("mpg", "rtg", "goal_only") if k in kinds}}
        for k, (t, y, p) in curves.items():
            log[f"q{i}_{k}_t"], log[f"q{i}_{k}_y"], log[f"q{i}_{k}_p"] = t, y, p
    return out, {"goal_only": log}
