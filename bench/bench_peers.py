"""Query latency of MPG against its peers: RTG, scikit-learn's GPR and `movement_primitives`.

    python bench/bench_peers.py [--quick] [--sizes 75x4 144x7] [--n-basis 27]
                                [--blas-threads 1 (default; 0 = as configured)]
                                [--out bench/results/peers.json]

Synthetic databases of ``_common`` (75x4: HOAP-3-like reaches, 144x7: iiwa-like movements),
N = 27 basis functions by default. Two groups of rows, each timed call by call, interleaved
in rounds (``_common.time_interleaved``) so that all rows of a group see the same machine load;
median and p99 in microseconds, and ratios to one drake_dmp reference row, all from the same
run.

A. Query -> movement parameters (what MPG does on-line):

* ``MPG.query_vector``: the bare numerical query [tau, g, y0, w] (reference of group A);
* ``MPG.query_vector_with_variance``: the same plus the predictive variance (one more gemv);
* ``MPG.query``: the same as a validated ``DmpParams``;
* ``GprQuerySystem`` in a Drake context: a fresh ``FixValue`` of the query on the input port,
  then ``Eval`` of the ``dmp_params`` output (cache invalidated every call, so one prediction
  each time; the system computes mean and variance in one pass for its three outputs, so it
  is compared with ``query_vector_with_variance``), i.e. the framework cost around one query;
* batch: ``MPG.query_vector(Q)`` for Q of 256 queries, per query;
* scikit-learn ``GaussianProcessRegressor.predict`` on MPG's trained kernel (single, single
  with ``return_std``, batch of 256 per query);
* RTG (``solver="lstsq"``, the paper's baseline; and the faster ``normal_equations`` variant);
* movement_primitives ``ProMP.condition_position``: a ProMP learned from the same
  demonstrations (one weight vector per demonstration by ``ProMP.weights``, Gaussian over
  them) conditioned on one via point -- the known joint configuration the query determines
  (the goal at t = 1 for 75x4, the start at t = 0 for 144x7); it returns a new ProMP (weight
  mean and covariance), so it is compared with ``query_vector_with_variance``. A ProMP does
  not generalize the duration. movement_primitives 0.9 has no contextual ProMP and no
  task-parameter -> DMP regression;
* a contextual ProMP by linear-Gaussian conditioning, hand-written in numpy on the same ProMP
  weights (joint Gaussian of [q, w], w | q = mu_w + S_wq S_qq^-1 (q - mu_q)): *not* a
  movement_primitives API, the usual cheap alternative (linear in q), for scale;

B. DMP machinery (what runs per control step and per movement):

* one integration step of the DMP (2 ms): drake_dmp's ``dmp_time_derivatives`` + explicit Euler
  update (the body of ``dd.rollout``, reference of group B) vs movement_primitives
  ``DMP.step`` with its Cython Euler (``int_dt = dt``: one sub-step), Cython RK4 (its default)
  and pure-Python Euler step functions;
* the open-loop rollout of one whole movement at 500 Hz: ``dd.rollout(params, dt=0.002)``
  vs ``DMP.open_loop`` (Cython Euler and Cython RK4), same duration, same N, same DOF,
  same alpha = 48, beta = 12;
* encoding one demonstration from positions only (derivatives by finite differences in
  both): ``dd.fit_dmp(t, y, n_basis=N)`` vs ``DMP.imitate(t, y)``;
* ``DMP.configure(goal_y=g)``: the classic DMP generalization (new goal, same shape; no
  learned dependence on a query), for scale.

movement_primitives is not a dependency of drake_dmp; install it for this benchmark with
``pip install "movement-primitives>=0.9,<0.10" pytransform3d`` (its ``dmp`` module imports
pytransform3d, which its metadata lists only under the heavy ``all`` extra). Without it the
movement_primitives rows are skipped. Speed is reported, never asserted.
"""

from __future__ import annotations

import argparse
import sys
import warnings

import numpy as np

from _common import (REPO_ROOT, arm7_like_database, environment_info, fmt, hoap3_like_database,
                     interior_queries, markdown_table, print_header, time_interleaved, time_once,
                     timer_overhead_ns, write_json, blas_limited, loadavg)

import drake_dmp as dd  # noqa: E402  (after _common put the repository on sys.path)
from drake_dmp.dmp import dmp_time_derivatives  # noqa: E402
from drake_dmp.systems.gpr_query import GprQuerySystem  # noqa: E402

from bench_core import agreement, sklearn_twin  # noqa: E402  (same folder)

try:
    import movement_primitives
    from movement_primitives.dmp import DMP as MpDMP
    from movement_primitives.promp import ProMP
    MP_VERSION = getattr(movement_primitives, "__version__", "?")
except ImportError as err:  # pragma: no cover - optional
    MpDMP = ProMP = None
    MP_VERSION = None
    MP_IMPORT_ERROR = str(err)

SIZES = {"75x4": hoap3_like_database, "144x7": arm7_like_database}
BATCH = 256
DT = 0.002  # 500 Hz, the paper's integrator step


def _repeats(quick: bool) -> dict:
    if quick:
        return dict(fast=3000, mid=400, slow=5, rollout=10, blocks=5, warmup=200)
    return dict(fast=20000, mid=3000, slow=40, rollout=60, blocks=5, warmup=1000)


# ----------------------------------------------------------------------------------------------
# row definitions: key -> (group, label, what it measures, reference key for the ratio)

ROWS = {
    "mpg_query_vector": ("A", "MPG.query_vector", "q -> [tau, g, y0, w] (bare numbers)", None),
    "mpg_query_vector_var": ("A", "MPG.query_vector_with_variance",
                             "the same + predictive variance", "mpg_query_vector"),
    "mpg_query": ("A", "MPG.query", "the same as a validated DmpParams", "mpg_query_vector"),
    "gpr_system": ("A", "GprQuerySystem FixValue + Eval",
                   "fresh FixValue(query) + Eval(dmp_params) in a Drake context (mean + variance)",
                   "mpg_query_vector_var"),
    "mpg_batch": ("A", f"MPG.query_vector batch of {BATCH}", "per query", "mpg_query_vector"),
    "sklearn_predict": ("A", "sklearn GPR.predict", "same kernel, one query", "mpg_query_vector"),
    "sklearn_predict_std": ("A", "sklearn GPR.predict(return_std)", "one query, mean + std",
                            "mpg_query_vector_var"),
    "sklearn_batch": ("A", f"sklearn GPR.predict batch of {BATCH}", "per query", "mpg_batch"),
    "rtg_lstsq": ("A", "RTG.query (lstsq)", "the paper's baseline: weighted lstsq over all raw samples",
                  "mpg_query"),
    "rtg_ne": ("A", "RTG.query (normal equations)", "N x N solve from precomputed normal equations",
               "mpg_query"),
    "promp_condition": ("A", "mp ProMP.condition_position",
                        ("ProMP conditioned on one via point (goal or start joint config) -> new "
                         "weight mean + cov"), "mpg_query_vector_var"),
    "promp_contextual": ("A", "contextual ProMP, linear-Gaussian (numpy)",
                         "mu_w + B (q - mu_q); hand-written, not a movement_primitives API",
                         "mpg_query_vector"),
    "dd_step": ("B", "drake_dmp Euler step", "dmp_time_derivatives + Euler update, one 2 ms step", None),
    "mp_step_euler_cython": ("B", "mp DMP.step euler-cython", "one 2 ms step (int_dt = dt)", "dd_step"),
    "mp_step_rk4_cython": ("B", "mp DMP.step rk4-cython (default)", "one 2 ms RK4 step", "dd_step"),
    "mp_step_euler": ("B", "mp DMP.step euler (Python)", "one 2 ms step", "dd_step"),
    "dd_rollout": ("B", "dd.rollout", "one whole movement, Euler at 500 Hz", None),
    "mp_open_loop_euler_cython": ("B", "mp DMP.open_loop euler-cython", "same movement, 500 Hz",
                                  "dd_rollout"),
    "mp_open_loop_rk4_cython": ("B", "mp DMP.open_loop rk4-cython (default)", "same movement, 500 Hz",
                                "dd_rollout"),
    "dd_fit_dmp": ("B", "dd.fit_dmp", "encode one demonstration (positions only)", None),
    "mp_imitate": ("B", "mp DMP.imitate", "encode one demonstration (positions only)", "dd_fit_dmp"),
    "mp_configure": ("B", "mp DMP.configure(goal_y)", "new goal for a fixed DMP (no query model)",
                     "mpg_query_vector"),
}


# ----------------------------------------------------------------------------------------------
# peers


def learn_promp(db, n_basis: int):
    """A movement_primitives ProMP over the demonstrations: one weight vector per example by its
    own ``ProMP.weights`` (ridge 1e-12), Gaussian over them (plus 1e-8 I, the sample covariance
    of E vectors in dof*N dimensions being singular). Returns (promp, W (E, dof*N))."""
    promp = ProMP(n_dims=db.dof, n_weights_per_dim=n_basis)
    W = np.stack([promp.weights(np.array(ex.t, dtype=float), ex.y) for ex in db])  # weights() scales T in place
    cov = np.cov(W.T) + 1e-8 * np.eye(W.shape[1])
    promp.from_weight_distribution(W.mean(axis=0), cov)
    return promp, W


def contextual_linear(db, W):
    """w | q for the joint Gaussian of [q, w]: returns (fn(q) -> w mean, conditional cov)."""
    Q = np.asarray(db.queries)
    Z = np.hstack([Q, W])
    mu = Z.mean(axis=0)
    S = np.cov(Z.T) + 1e-10 * np.eye(Z.shape[1])
    m = Q.shape[1]
    B = np.ascontiguousarray(np.linalg.solve(S[:m, :m], S[:m, m:]).T)  # (W, m)
    cond_cov = S[m:, m:] - B @ S[:m, m:]
    mu_q, mu_w = mu[:m].copy(), mu[m:].copy()

    def predict(q):
        return mu_w + B @ (q - mu_q)
    return predict, cond_cov


def mp_dmp_from(params: dd.DmpParams, ex, n_basis: int, int_dt: float = DT):
    """A movement_primitives DMP with drake_dmp's alpha/beta imitating example ``ex``."""
    d = MpDMP(n_dims=ex.y.shape[1], execution_time=float(ex.t[-1] - ex.t[0]),
              dt=DT, n_weights_per_dim=n_basis, int_dt=int_dt,
              alpha_y=params.config.alpha_z, beta_y=params.config.beta_z)
    d.imitate(np.asarray(ex.t - ex.t[0], dtype=float), ex.y)
    return d


def dd_step_fn(params: dd.DmpParams):
    """One explicit-Euler step of drake_dmp's DMP (the loop body of dd.rollout)."""
    c, h = params.centers_widths
    w, g, tau, cfg = params.w, params.g, params.tau, params.config
    state = {"z": np.zeros(params.dof), "y": params.y0.copy(), "x": 1.0}

    def step(_):
        zd, yd, xd = dmp_time_derivatives(state["z"], state["y"], state["x"], w=w, g=g, tau=tau,
                                          centers=c, widths=h, config=cfg)
        state["z"] = state["z"] + DT * zd
        state["y"] = state["y"] + DT * yd
        state["x"] = state["x"] + DT * xd
        if state["x"] < 1e-3:  # restart the movement: the cost of a step does not depend on x
            state.update(z=np.zeros(params.dof), y=params.y0.copy(), x=1.0)
        return state["y"]
    return step


def mp_step_fn(dmp, step_function: str):
    dmp.configure(start_y=dmp.start_y, goal_y=dmp.goal_y)
    dmp.reset()
    state = {"y": dmp.start_y.copy(), "yd": np.zeros(dmp.n_dims)}
    limit = 3.0 * dmp.execution_time_

    def step(_):
        y, yd = dmp.step(state["y"], state["yd"], step_function=step_function)
        state["y"], state["yd"] = y, yd
        if dmp.t > limit:
            dmp.reset()
            state["y"], state["yd"] = dmp.start_y.copy(), np.zeros(dmp.n_dims)
        return y
    return step


def gpr_system_fn(mpg):
    system = GprQuerySystem(mpg)
    context = system.CreateDefaultContext()
    port = system.GetInputPort("query")
    out = system.GetOutputPort("dmp_params")

    def query(q):
        port.FixValue(context, q)
        return out.Eval(context)
    # the same numbers as the bare query
    q0 = np.asarray(mpg.gpr.X).mean(axis=0)
    assert np.allclose(query(q0), mpg.query_vector(q0), rtol=0, atol=1e-12)
    return query


# ----------------------------------------------------------------------------------------------


def bench_case(size: str, db, n_basis: int, R: dict, seed: int) -> dict:
    print(f"## {size}, N = {n_basis}", flush=True)
    res = {"size": size, "n_examples": len(db), "dof": db.dof, "query_dim": db.query_dim,
           "n_basis": n_basis, "loadavg_start": loadavg()}
    mpg, t_fit = time_once(dd.MPG.fit, db, n_basis=n_basis)
    rtg = dd.RTG.fit(db, n_basis=n_basis, solver="lstsq")
    rtg_ne = dd.RTG.fit(db, n_basis=n_basis, solver="normal_equations")
    sk = sklearn_twin(mpg, db, n_basis)
    Q = interior_queries(db, 4096, seed=seed)
    agree = agreement(mpg, sk, Q[:256])
    res.update(fit_mpg_s=t_fit, param_size=mpg.param_size, sklearn_agreement=agree)
    print(f"  MPG fit {t_fit:.2f} s: {mpg.gpr}; sklearn agreement {agree['max_rel_to_std']:.1e} std "
          f"({agree['status']})", flush=True)
    Qrows = Q[:, None, :]
    batches = [np.ascontiguousarray(Q[i:i + BATCH]) for i in range(0, len(Q) - BATCH + 1, BATCH)]
    mean_vectors = mpg.query_vector(Q)
    w_ = R["warmup"]
    cases_a = {
        "mpg_query_vector": (mpg.query_vector, Q, R["fast"], w_),
        "mpg_query_vector_var": (mpg.query_vector_with_variance, Q, R["fast"], w_),
        "mpg_query": (mpg.query, Q, R["fast"], w_),
        "gpr_system": (gpr_system_fn(mpg), Q, R["fast"], w_),
        "mpg_batch": (mpg.query_vector, batches, R["mid"] // 4, 10),
        "sklearn_predict": (sk.predict, Qrows, R["mid"], 50),
        "sklearn_predict_std": (lambda q: sk.predict(q, return_std=True), Qrows, R["mid"], 50),
        "sklearn_batch": (sk.predict, batches, R["mid"] // 10, 5),
        "rtg_lstsq": (rtg.query, Q, R["slow"], 2),
        "rtg_ne": (rtg_ne.query, Q, R["mid"], 20),
    }
    extra = {}
    if ProMP is not None:
        promp, W = learn_promp(db, n_basis)
        # The via point: the joint configuration the query determines -- the goal (75x4, one
        # common start) or the start (144x7) -- taken from MPG's prediction at each query.
        if np.ptp(np.stack([ex.y[0] for ex in db]), axis=0).max() == 0.0:
            t_via, via = 1.0, mean_vectors[:, 1:1 + db.dof]
            extra["promp_via"] = "goal at t = 1"
        else:
            t_via, via = 0.0, mean_vectors[:, 1 + db.dof:1 + 2 * db.dof]
            extra["promp_via"] = "start at t = 0"
        via = np.ascontiguousarray(via)
        cond = promp.condition_position(via[0], t=t_via, t_max=1.0)
        s = np.linspace(0.0, 1.0, 11)
        got = cond.mean_trajectory(s.copy())[-1 if t_via == 1.0 else 0]
        extra["promp_via_error"] = float(np.abs(got - via[0]).max())
        ctx, _ = contextual_linear(db, W)
        cases_a["promp_condition"] = (lambda y: promp.condition_position(y, t=t_via, t_max=1.0), via,
                                      R["mid"], 20)
        cases_a["promp_contextual"] = (ctx, Q, R["fast"], w_)
    print("  timing group A (query -> parameters) ...", flush=True)
    ta = time_interleaved(cases_a, blocks=R["blocks"])

    # group B: DMP machinery, on the MPG-generalized DMP at interior queries / the demonstrations
    exs = [db[i] for i in np.linspace(0, len(db) - 1, 16).astype(int)]
    enc_params = [dd.fit_dmp(ex.t, ex.y, n_basis=n_basis) for ex in exs]
    cases_b = {
        "dd_step": (dd_step_fn(enc_params[0]), [None], R["fast"], w_),
        "dd_rollout": (lambda p: dd.rollout(p, dt=DT), enc_params, R["rollout"], 2),
        "dd_fit_dmp": (lambda ex: dd.fit_dmp(ex.t, ex.y, n_basis=n_basis), exs, R["rollout"] * 4, 4),
    }
    if MpDMP is not None:
        dmps = [mp_dmp_from(p, ex, n_basis) for p, ex in zip(enc_params, exs)]
        for name in ("euler-cython", "rk4-cython", "euler"):
            key = "mp_step_" + name.replace("-", "_")
            n = R["fast"] if "cython" in name else R["mid"]
            cases_b[key] = (mp_step_fn(mp_dmp_from(enc_params[0], exs[0], n_basis), name), [None], n, w_ // 4)
        cases_b["mp_open_loop_euler_cython"] = (lambda d: d.open_loop(step_function="euler-cython"), dmps,
                                                R["rollout"], 2)
        cases_b["mp_open_loop_rk4_cython"] = (lambda d: d.open_loop(step_function="rk4-cython"), dmps,
                                              R["rollout"], 2)
        imitators = [MpDMP(n_dims=db.dof, execution_time=float(ex.t[-1]), dt=DT, n_weights_per_dim=n_basis,
                           int_dt=DT, alpha_y=mpg.config.alpha_z, beta_y=mpg.config.beta_z) for ex in exs]
        cases_b["mp_imitate"] = (lambda i: imitators[i].imitate(exs[i].t, exs[i].y), list(range(len(exs))),
                                 R["rollout"] * 4, 4)
        conf = dmps[0]
        goals = mean_vectors[:, 1:1 + db.dof].copy()
        cases_b["mp_configure"] = (lambda g: conf.configure(goal_y=g), goals, R["fast"], w_)
        # sanity: the two rollouts reproduce the demonstration similarly
        extra["rollout_error_vs_demo_rad"] = {}
        for label, fn in (("dd.rollout", lambda: dd.rollout(enc_params[0], dt=DT)[:2]),
                          ("mp euler-cython", lambda: dmps[0].open_loop(step_function="euler-cython")),
                          ("mp rk4-cython", lambda: dmps[0].open_loop(step_function="rk4-cython"))):
            T, Y = fn()
            ex = exs[0]
            Yi = np.column_stack([np.interp(ex.t - ex.t[0], T, Y[:, j]) for j in range(db.dof)])
            extra["rollout_error_vs_demo_rad"][label] = float(np.abs(Yi - ex.y).max())
        extra["rollout_steps"] = {"dd.rollout": len(dd.rollout(enc_params[0], dt=DT)[0]),
                                  "mp open_loop": len(dmps[0].open_loop(step_function="euler-cython")[0])}
    print("  timing group B (DMP machinery) ...", flush=True)
    tb = time_interleaved(cases_b, blocks=R["blocks"])

    timings = {**ta, **tb}
    per_query = {"mpg_batch": BATCH, "sklearn_batch": BATCH}
    rows = {}
    for key, tm in timings.items():
        div = per_query.get(key, 1)
        rows[key] = {"median_us": tm.median_us / div, "p99_us": tm.p99_us / div, "n": tm.n,
                     "block_medians_us": [b / 1e3 / div for b in tm.block_medians_ns]}
    for key, r in rows.items():
        ref = ROWS[key][3]
        r["ratio_to"] = ref
        r["ratio"] = r["median_us"] / rows[ref]["median_us"] if ref in rows else None
    res.update(rows=rows, extra=extra, timings=timings, loadavg_end=loadavg())
    return res


def print_case(r: dict) -> None:
    print()
    print(f"### {r['size']}, N = {r['n_basis']} (p = {r['param_size']}), load average "
          f"{r['loadavg_start']} -> {r['loadavg_end']}")
    print()
    for group, title in (("A", "A. query -> movement parameters"), ("B", "B. DMP machinery")):
        table = []
        for key, (g, label, what, ref) in ROWS.items():
            if g != group or key not in r["rows"]:
                continue
            row = r["rows"][key]
            ratio = "reference" if ref is None else (
                f"{row['ratio']:.3g}x {ROWS[ref][1]}" if row["ratio"] is not None else "-")
            table.append([label, what, fmt(row["median_us"]), fmt(row["p99_us"]), ratio])
        print(f"{title}:")
        print()
        print(markdown_table(["row", "what it measures", "median us", "p99 us", "ratio (medians)"], table))
        print()
    e = r["extra"]
    if e:
        if "promp_via" in e:
            print(f"- ProMP via point: {e['promp_via']} (conditional mean reproduces it to "
                  f"{e['promp_via_error']:.1e} rad)")
        if "rollout_error_vs_demo_rad" in e:
            errs = ", ".join(f"{k} {v:.1e}" for k, v in e["rollout_error_vs_demo_rad"].items())
            print(f"- rollouts vs their demonstration, max |error| rad: {errs}; steps: {e['rollout_steps']}")
    a = r["sklearn_agreement"]
    print(f"- sklearn vs MPG means: {a['max_rel_to_std']:.1e} output std ({a['status']})")
    print(flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="75x4 only, fewer repeats (~1 min)")
    ap.add_argument("--full", action="store_true", help="the default (both sizes); for run_all.py")
    ap.add_argument("--sizes", nargs="+", choices=sorted(SIZES))
    ap.add_argument("--n-basis", type=int, default=27)
    ap.add_argument("--blas-threads", type=int, default=1,
                    help="limit BLAS threads for the run (threadpoolctl); default 1 (see the README: "
                         "on a shared 2-core machine a second OpenBLAS thread makes small solves "
                         "10-100x slower and erratic); 0 = leave as configured")
    ap.add_argument("--out", default=str(REPO_ROOT / "bench" / "results" / "peers.json"))
    args = ap.parse_args(argv)
    with blas_limited(args.blas_threads):
        return _run(args)


def _run(args) -> int:
    sizes = args.sizes or (["75x4"] if args.quick else list(SIZES))
    R = _repeats(args.quick)
    info = environment_info()
    if MP_VERSION:
        info["movement_primitives"] = MP_VERSION
    overhead = timer_overhead_ns()
    print_header("drake_dmp peers benchmark (bench/bench_peers.py)" + (" --quick" if args.quick else ""),
                 info, {
                     "movement_primitives": MP_VERSION or f"not installed ({MP_IMPORT_ERROR}); its rows skipped",
                     "timing": (f"per call, perf_counter_ns, GC off, argument varies every call, each group "
                                f"interleaved in {R['blocks']} rounds; timer+call overhead {overhead:.0f} ns "
                                "(included)"),
                     "repeats": ", ".join(f"{k}={v}" for k, v in R.items()),
                     "BLAS threads": ("as configured (--blas-threads 0)" if not args.blas_threads
                                      else f"limited to {args.blas_threads} (--blas-threads)"),
                     "load average (1/5/15 min)": loadavg(),
                 })
    results = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=DeprecationWarning)
        for i, size in enumerate(sizes):
            r = bench_case(size, SIZES[size](), args.n_basis, R, seed=300 + i)
            results.append(r)
            print_case(r)
    print("Ratios are medians of rows timed in the same interleaved run. 'mp' = movement_primitives.")
    print()
    path = write_json(args.out, {"benchmark": "peers", "quick": args.quick, "environment": info,
                                 "blas_threads_limit": args.blas_threads, "timer_overhead_ns": overhead,
                                 "repeats": R, "rows": {k: list(v) for k, v in ROWS.items()},
                                 "results": results})
    print(f"JSON: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
