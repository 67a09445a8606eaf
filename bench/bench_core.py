"""Benchmark of the numerical core: MPG vs RTG vs scikit-learn, fit and query times.

    python bench/bench_core.py [--quick] [--out bench/results/core.json]

Synthetic databases at the paper's sizes (Forte et al. 2012), see bench/_common.py:

* ``75x4``:  75 examples x 4 DOF, query dim 3 (HOAP-3-like reaches to targets on a 3x5x5 grid,
  one start, 1-2 s, 500 Hz);
* ``144x7``: 144 examples x 7 DOF, query dim 3 (start points on a 4x6x6 grid, goals a smooth
  function of the start, 2-3 s, 500 Hz);

for N in {10, 18, 27, 40} basis functions. For each (size, N) it measures

* fit time: MPG (DMP encoding + GPR hyperparameter optimization), RTG (both solvers);
* query latency, per call, median and p99 over many calls, each with a different query:
  ``MPG.query_vector`` (bare numbers), ``MPG.query`` (-> DmpParams), ``RTG.query`` with
  solver="lstsq" (the paper's RTG) and "normal_equations" (a faster named variant), and
  scikit-learn's ``GaussianProcessRegressor.predict`` on the same trained kernel (checked to
  agree with MPG);
* the floor: numpy's kernel row (exp of an n-vector) and matrix-vector product k @ z_scaled of
  the same shapes.

``--quick`` runs one size and two N (a smoke check). Prints a markdown table and writes JSON.
Speed is reported, never asserted.
"""

from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
import warnings

import numpy as np
from threadpoolctl import threadpool_limits

from _common import (REPO_ROOT, arm7_like_database, environment_info, fmt, hoap3_like_database,
                     interior_queries, markdown_table, print_header, time_interleaved, time_once,
                     timer_overhead_ns, write_json, blas_limited, loadavg)

import drake_dmp as dd  # noqa: E402  (after _common put the repository on sys.path)

SIZES = {"75x4": hoap3_like_database, "144x7": arm7_like_database}
N_BASIS = (10, 18, 27, 40)
TARGET = {"size": "144x7", "n_basis": 27, "mpg_query_us": 20.0, "rtg_over_mpg": 1000.0,
          "sklearn_over_mpg": 10.0}


def _repeats(quick: bool) -> dict:
    if quick:
        return dict(mpg=3000, mpg_warmup=300, rtg_lstsq=5, rtg_ne=300, sklearn=500, floor=3000,
                    breakdown=2000, blocks=5)
    return dict(mpg=20000, mpg_warmup=2000, rtg_lstsq=40, rtg_ne=2000, sklearn=5000, floor=20000,
                breakdown=10000, blocks=5)


def _core_fingerprint() -> dict:
    """git commit plus hashes of the core files (gpr.py may be uncommitted work in progress)."""
    out = {}
    try:
        out["git_commit"] = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-parse", "HEAD"],
                                           capture_output=True, text=True, check=True).stdout.strip()
        status = subprocess.run(["git", "-C", str(REPO_ROOT), "status", "--porcelain", "drake_dmp"],
                                capture_output=True, text=True, check=True).stdout
        out["drake_dmp_dirty"] = [line[3:] for line in status.splitlines()]
    except (OSError, subprocess.CalledProcessError):
        pass
    out["sha256"] = {p.name: hashlib.sha256(p.read_bytes()).hexdigest()[:12]
                     for p in sorted((REPO_ROOT / "drake_dmp").glob("*.py"))}
    return out


def sklearn_twin(mpg: dd.MPG, db, n_basis: int):
    """A scikit-learn GaussianProcessRegressor with MPG's trained kernel, on the same data.

    Same queries (mpg.gpr.X), same outputs (the DMP parameter matrix), normalize_y=True
    (per-column mean/std as MPG's GPR standardizes; a constant column gets std 1 in both), no
    optimizer.
    """
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    gpr = mpg.gpr
    hp = gpr.hyperparams
    params = dd.encode_database(db, n_basis=n_basis, config=mpg.config)
    Y = np.stack([p.to_vector() for p in params])  # (E, p), constant columns included
    kernel = (ConstantKernel(hp.sigma_f ** 2, constant_value_bounds="fixed")
              * RBF(length_scale=np.array(hp.length_scales), length_scale_bounds="fixed")
              + WhiteKernel(hp.sigma_n ** 2, noise_level_bounds="fixed"))
    sk = GaussianProcessRegressor(kernel=kernel, alpha=gpr.jitter, optimizer=None, normalize_y=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sk.fit(np.array(gpr.X), Y)
    return sk


def agreement(mpg: dd.MPG, sk, Q: np.ndarray) -> dict:
    """Max difference of sklearn's and MPG's means over queries Q, in units of each output's std."""
    ours = mpg.gpr.predict(Q)
    theirs = sk.predict(Q)
    diff = np.abs(ours - theirs)
    rel = diff / mpg.gpr.y_std
    # and the single-query fast path against the batch path
    single = np.stack([mpg.query_vector(q) for q in Q])
    L = mpg.gpr.cholesky
    cond = float(np.linalg.cond(L @ L.T))
    own = float((np.abs(single - ours) / mpg.gpr.y_std).max())
    worst = float(rel.max())
    if worst <= 1e-8:
        status = "OK"
    elif worst <= max(1e-8, 10.0 * own):
        # MPG's own single-query and batch paths (same math, different rounding) differ by `own`:
        # the kernel matrix is so ill-conditioned that rounding alone explains the difference.
        status = "OK at the conditioning limit"
    else:
        status = "MISMATCH"
    return {"n_queries": len(Q), "max_abs": float(diff.max()), "max_rel_to_std": worst,
            "single_vs_batch_max_abs": float(np.abs(single - ours).max()),
            "single_vs_batch_max_rel_to_std": own, "cond_Ky": cond, "status": status,
            "ok": status != "MISMATCH", "strict_1e-8": worst <= 1e-8}


def latency_cases(mpg: dd.MPG, rtg: dd.RTG, rtg_ne: dd.RTG, sk, Q: np.ndarray, R: dict) -> dict:
    """Everything timed per call, as ``time_interleaved`` cases: name -> (fn, args, repeats, warmup).

    Besides the headline calls, two groups:

    * the floor -- what numpy needs at minimum for the same shapes: ``np.exp`` of an n-vector
      (also into a preallocated output) and the (n, p) matrix-vector product, in both layouts
      (``k @ z_scaled`` and ``z_scaled.T @ k``), on kernel-like rows;
    * the query-path breakdown, from public entry points only: ``gpr.predict`` (validation,
      kernel row, matvec), ``params_from_vector`` (the DmpParams construction) and
      ``DmpParams.from_vector`` (its validating constructor alone);
      ``query = query_vector + params_from_vector`` up to call overhead.
    """
    gpr = mpg.gpr
    n, p = gpr.z_scaled.shape
    rng = np.random.default_rng(1)
    K = np.ascontiguousarray(np.exp(-rng.uniform(0, 3, size=(len(Q), n))))  # kernel-like rows
    Rn = np.ascontiguousarray(-rng.uniform(0, 3, size=(len(Q), n)))
    Z = np.ascontiguousarray(gpr.z_scaled)
    Zt = np.ascontiguousarray(Z.T)
    out_n = np.empty(n)
    V = np.stack([mpg.query_vector(q) for q in Q])
    nb, dof, cfg = mpg.n_basis, mpg.dof, mpg.config
    Q_rows = Q[:, None, :]  # (k, 1, m): sklearn's single-query input
    w = R["mpg_warmup"]
    return {
        "mpg_query_vector": (mpg.query_vector, Q, R["mpg"], w),
        "mpg_query": (mpg.query, Q, R["mpg"], w),
        "sklearn_predict": (sk.predict, Q_rows, R["sklearn"], 50),
        "rtg_lstsq": (rtg.query, Q, R["rtg_lstsq"], 2),
        "rtg_normal_equations": (rtg_ne.query, Q, R["rtg_ne"], 20),
        "floor_exp": (np.exp, Rn, R["floor"], w),
        "floor_exp_out": (lambda r: np.exp(r, out=out_n), Rn, R["floor"], w),
        "floor_k_at_z": (lambda k: k @ Z, K, R["floor"], w),
        "floor_zt_at_k": (lambda k: Zt @ k, K, R["floor"], w),
        "gpr_predict": (gpr.predict, Q, R["breakdown"], w),
        "params_from_vector": (mpg.params_from_vector, V, R["breakdown"], w),
        "DmpParams_from_vector": (lambda v: dd.DmpParams.from_vector(v, n_basis=nb, dof=dof, config=cfg),
                                  V, R["breakdown"], w),
    }


HEADLINE = ("mpg_query_vector", "mpg_query", "sklearn_predict", "rtg_lstsq", "rtg_normal_equations")


def print_breakdown(t: dict) -> None:
    med = {k: v.median_us for k, v in t.items()}
    print(f"  query path: gpr.predict {med['gpr_predict']:.2f} us"
          f" + MPG wrapper {med['mpg_query_vector'] - med['gpr_predict']:+.2f}"
          f" = query_vector {med['mpg_query_vector']:.2f};"
          f" + params_from_vector {med['params_from_vector']:.2f} (DmpParams.from_vector"
          f" {med['DmpParams_from_vector']:.2f}) = query {med['mpg_query']:.2f} us", flush=True)


def bench_case(size: str, db, n_basis: int, R: dict, seed: int) -> dict:
    res = {"size": size, "n_examples": len(db), "dof": db.dof, "query_dim": db.query_dim,
           "n_basis": n_basis, "n_samples": int(sum(ex.n_samples for ex in db))}
    print(f"## {size}, N = {n_basis}", flush=True)

    _, t_enc = time_once(dd.encode_database, db, n_basis=n_basis)
    with threadpool_limits(1):  # small LAPACK problems: BLAS threads can cost more than they give
        _, t_enc1 = time_once(dd.encode_database, db, n_basis=n_basis)
    mpg, t_fit = time_once(dd.MPG.fit, db, n_basis=n_basis)
    res.update(fit_mpg_s=t_fit, fit_mpg_encode_s=t_enc, fit_mpg_encode_1thread_s=t_enc1,
               param_size=mpg.param_size,
               gpr_outputs=int(mpg.gpr.output_dim), gpr=repr(mpg.gpr))
    print(f"  MPG fit {t_fit:.2f} s (encoding alone {t_enc:.3f} s, {t_enc1:.3f} s with 1 BLAS thread): "
          f"{mpg.gpr}", flush=True)
    rtg, t_rtg = time_once(dd.RTG.fit, db, n_basis=n_basis, solver="lstsq")
    rtg_ne, t_rtg_ne = time_once(dd.RTG.fit, db, n_basis=n_basis, solver="normal_equations")
    res.update(fit_rtg_s=t_rtg, fit_rtg_normal_equations_s=t_rtg_ne, rtg_rows=rtg.n_rows)
    print(f"  RTG fit {t_rtg:.2f} s (lstsq), {t_rtg_ne:.2f} s (normal equations); "
          f"{rtg.n_rows} rows x {n_basis} basis per query", flush=True)

    Q = interior_queries(db, 4096, seed=seed)

    sk = sklearn_twin(mpg, db, n_basis)
    agree = agreement(mpg, sk, Q[:256])
    res["sklearn_agreement"] = agree
    print(f"  sklearn vs MPG mean, 256 queries: max |diff| = {agree['max_abs']:.2e} "
          f"= {agree['max_rel_to_std']:.2e} output std -> {agree['status']} "
          f"(MPG single vs batch path {agree['single_vs_batch_max_rel_to_std']:.1e} std; "
          f"cond(K + sn^2 I) = {agree['cond_Ky']:.1e})", flush=True)

    t = time_interleaved(latency_cases(mpg, rtg, rtg_ne, sk, Q, R), blocks=R["blocks"])
    res["timings"] = {k: t[k] for k in HEADLINE}
    n, p = mpg.gpr.z_scaled.shape
    best_mv = min(t["floor_k_at_z"].median_ns, t["floor_zt_at_k"].median_ns)
    best_exp = min(t["floor_exp"].median_ns, t["floor_exp_out"].median_ns)
    fl = {"shape": [n, p], "exp": t["floor_exp"], "exp_out": t["floor_exp_out"],
          "k_at_z": t["floor_k_at_z"], "zt_at_k": t["floor_zt_at_k"],
          "floor_us": (best_mv + best_exp) / 1e3}
    res["floor"] = fl
    res["query_breakdown"] = {k: t[k] for k in ("gpr_predict", "mpg_query_vector", "params_from_vector",
                                                "DmpParams_from_vector", "mpg_query")}

    mpg_q, mpg_v = t["mpg_query"].median_ns, t["mpg_query_vector"].median_ns
    res["ratios"] = {
        "rtg_lstsq_over_mpg_query": t["rtg_lstsq"].median_ns / mpg_q,
        "rtg_normal_equations_over_mpg_query": t["rtg_normal_equations"].median_ns / mpg_q,
        "sklearn_over_mpg_query_vector": t["sklearn_predict"].median_ns / mpg_v,
        "sklearn_over_mpg_query": t["sklearn_predict"].median_ns / mpg_q,
        "mpg_query_vector_over_floor": mpg_v / 1e3 / fl["floor_us"],
    }
    for name in HEADLINE:
        tm = t[name]
        unit, scale = ("ms", 1e6) if name.startswith("rtg") else ("us", 1e3)
        blocks = " ".join(f"{x / scale:.3g}" for x in tm.block_medians_ns)
        print(f"  {name:22s} median {tm.median_ns / scale:9.3f} {unit}  p99 {tm.p99_ns / scale:9.3f} {unit}"
              f"  (n={tm.n}; block medians {blocks})", flush=True)
    print(f"  floor: exp(n={n}) {min(fl['exp'].median_us, fl['exp_out'].median_us):.2f} us + "
          f"matvec {n}x{p} {best_mv / 1e3:.2f} us = {fl['floor_us']:.2f} us; "
          f"query_vector is {res['ratios']['mpg_query_vector_over_floor']:.1f}x the floor", flush=True)
    print_breakdown(t)
    print(flush=True)
    return res


HEADERS = ["size", "N", "p", "fit MPG s", "fit RTG s", "MPG query_vector us med/p99",
           "MPG query us med/p99", "RTG lstsq ms med/p99", "RTG normal-eq ms med/p99",
           "sklearn us med/p99", "RTG/MPG", "sklearn/MPG", "floor us"]


def table_rows(results: list[dict]) -> list[list[str]]:
    rows = []
    for r in results:
        t = r["timings"]

        def us(name):
            return f"{fmt(t[name].median_us)} / {fmt(t[name].p99_us)}"

        def ms(name):
            return f"{fmt(t[name].median_ms)} / {fmt(t[name].p99_ms)}"

        rows.append([r["size"], str(r["n_basis"]), str(r["param_size"]), fmt(r["fit_mpg_s"]),
                     fmt(r["fit_rtg_s"]), us("mpg_query_vector"), us("mpg_query"), ms("rtg_lstsq"),
                     ms("rtg_normal_equations"), us("sklearn_predict"),
                     f"{r['ratios']['rtg_lstsq_over_mpg_query']:.0f}x",
                     f"{r['ratios']['sklearn_over_mpg_query_vector']:.1f}x",
                     fmt(r["floor"]["floor_us"])])
    return rows


def check_targets(results: list[dict]) -> list[dict]:
    checks = []
    for r in results:
        if r["size"] != TARGET["size"] or r["n_basis"] != TARGET["n_basis"]:
            continue
        t = r["timings"]
        where = f"{r['size']} x N={r['n_basis']}"
        for name in ("mpg_query_vector", "mpg_query"):
            v = t[name].median_us
            checks.append({"target": f"{name} median <= {TARGET['mpg_query_us']:g} us ({where})",
                           "value": f"{v:.2f} us", "ok": v <= TARGET["mpg_query_us"]})
    for r in results:
        where = f"{r['size']} x N={r['n_basis']}"
        v = r["ratios"]["rtg_lstsq_over_mpg_query"]
        checks.append({"target": f"RTG(lstsq).query / MPG.query >= {TARGET['rtg_over_mpg']:g} ({where})",
                       "value": f"{v:.0f}x", "ok": v >= TARGET["rtg_over_mpg"]})
        v = r["ratios"]["sklearn_over_mpg_query_vector"]
        checks.append({"target": f"sklearn.predict / MPG.query_vector >= {TARGET['sklearn_over_mpg']:g} ({where})",
                       "value": f"{v:.1f}x", "ok": v >= TARGET["sklearn_over_mpg"]})
    return checks


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="one size, two N: a smoke check")
    ap.add_argument("--out", default=str(REPO_ROOT / "bench" / "results" / "core.json"),
                    help="JSON output path (folder created)")
    ap.add_argument("--sizes", nargs="+", choices=sorted(SIZES), help="override the sizes")
    ap.add_argument("--n-basis", nargs="+", type=int, help="override the N values")
    ap.add_argument("--blas-threads", type=int, default=None,
                    help="limit BLAS threads for the whole run (threadpoolctl); default (or 0): leave as is")
    args = ap.parse_args(argv)
    with blas_limited(args.blas_threads):
        return _run(args)


def _run(args) -> int:
    sizes = args.sizes or (["75x4"] if args.quick else list(SIZES))
    n_values = args.n_basis or ([10, 27] if args.quick else list(N_BASIS))
    R = _repeats(args.quick)
    info = environment_info()
    overhead = timer_overhead_ns()
    print_header("drake_dmp core benchmark (bench/bench_core.py)" + (" --quick" if args.quick else ""), info, {
        "timing": (f"per call with perf_counter_ns, GC off, query varies every call, all latencies of "
                   f"a case interleaved in {R['blocks']} rounds; timer+call overhead {overhead:.0f} ns "
                   f"(included)"),
        "repeats": ", ".join(f"{k}={v}" for k, v in R.items()),
        "BLAS threads for this run": ("as configured" if args.blas_threads is None
                                      else f"limited to {args.blas_threads} (--blas-threads)"),
    })

    load_start = loadavg()
    print(f"- load average at start (1/5/15 min): {load_start}\n", flush=True)
    results = []
    for size in sizes:
        db = SIZES[size]()
        for i, n_basis in enumerate(n_values):
            results.append(bench_case(size, db, n_basis, R, seed=100 + i))
            results[-1]["loadavg_after"] = loadavg()

    print(markdown_table(HEADERS, table_rows(results)))
    print()
    print("RTG/MPG = RTG(lstsq).query / MPG.query (both return DmpParams); "
          "sklearn/MPG = GaussianProcessRegressor.predict / MPG.query_vector (both bare numbers); "
          "floor = numpy exp(n) + best of (k @ z_scaled, z_scaled.T @ k); medians.")
    print()
    checks = check_targets(results)
    for c in checks:
        print(f"- [{'x' if c['ok'] else ' '}] {c['target']}: {c['value']}")
    bad = [r for r in results if not r["sklearn_agreement"]["ok"]]
    print(f"- [{'x' if not bad else ' '}] sklearn agrees with MPG in every case (<= 1e-8 output std, or "
          f"within MPG's own rounding spread where K is ill-conditioned): "
          + ", ".join(f"{r['size']} N={r['n_basis']}: {r['sklearn_agreement']['max_rel_to_std']:.1e}"
                      for r in results))
    load_end = loadavg()
    print(f"- load average at end (1/5/15 min): {load_end}")
    path = write_json(args.out, {"benchmark": "core", "quick": args.quick, "environment": info,
                                 "blas_threads_limit": args.blas_threads,
                                 "loadavg_start": load_start, "loadavg_end": load_end,
                                 "timer_overhead_ns": overhead, "repeats": R, "code": _core_fingerprint(),
                                 "targets": TARGET, "checks": checks, "results": results})
    print(f"\nJSON: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
