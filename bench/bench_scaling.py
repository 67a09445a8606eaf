"""Scaling of MPG's costs in the number of examples, basis functions, DOF and query dimension.

    python bench/bench_scaling.py [--full] [--blas-threads 1 (default; 0 = as configured)]
                                  [--sweeps n,N,dof,m] [--no-e2e] [--no-plot]
                                  [--out bench/results/scaling.json]

Default run about 1 minute on 2 shared cores, ``--full`` about 5.

Four sweeps around a base case (n = 144 examples, N = 27 basis functions, 7 DOF, query
dimension m = 3, the paper's iiwa size), one parameter at a time:

* examples n: 25, 50, 100, 200, 400, 800, 1200 (``--full``: also 1600, 2000);
* basis functions N: 10, 20, 30, 40, 50, 60 (p = 1 + 2 dof + N dof outputs);
* DOF: 4, 7, 14;
* query dimension m: 2, 3, 4, 5, 6.

Synthetic databases (``scaling_database``): queries uniform in [0, 1]^m (seeded), 7-DOF
minimum-jerk movements from a start that depends linearly on q to a goal that depends on it
smoothly (tanh, sin), plus a q-dependent bump sin^2(pi s) so that the shape weights are a
nonlinear function of the query, durations in [1.2, 1.8] s, sampled at 100 Hz (exact
derivatives). For each point:

* encode s: ``dd.encode_database`` (one DMP fit per example: O(n), not part of the scaling claims);
* fit s: ``GPR.fit`` of the encoded parameter matrix (what ``MPG.fit`` does after encoding)
  with ``n_restarts=0`` -- one L-BFGS-B run plus Newton polish -- and the number of
  log-marginal-likelihood evaluations it made (counted by wrapping ``drake_dmp.gpr._lml_core``);
  ``MPG.fit``'s default of 4 restarts costs about 5x;
* LML s: one LML + gradient evaluation (``GPR.log_marginal_likelihood(eval_gradient=True)``),
  median of several: the unit of the fit, O(n^3 + n^2 p + m n^2);
* LOO closed s: ``GPR.loo()`` (closed form, R&W 5.12), O(n^3 + n p);
* refit s: one explicit refit with the same hyperparameters (``GPR.fit(X without k, Y without
  k, hyperparams=...)``, O(n^3)), median over a few k, timed interleaved with the closed form;
  "LOO refit s (extrap.)" = n x that, the cost of an explicit leave-one-out, O(n^4);
* query us: ``MPG.query_vector(q)`` median over 2000 interior queries, O(n p) plus a constant
  per-call overhead of a few microseconds that dominates small models;
* model MB: sum of ``nbytes`` of ``MPG.gpr.to_arrays()`` (what a saved model holds:
  Cholesky factor n^2, z and the standardized outputs 2 n p, ...), and "in memory MB", all
  numpy arrays the GPR object holds (adds the precomputed inverse factor n^2 and z copies).

End to end, at small n (25, 50, 100; ``--full``: also 200): ``dd.leave_one_out(db,
n_basis=[27])`` with ``refit=False`` (closed form) and ``refit=True`` (explicit MPG refits,
encoding included), both including MPG.fit (4 restarts) and one rollout per example.

Slopes: least-squares slope of log(cost) vs log(parameter), over all points and over the
upper half of the sweep (where the leading term should dominate), printed next to the
expected order, and plotted on log-log axes next to the JSON (``bench/results/scaling.png``). Speed is
reported, never asserted.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from _common import (REPO_ROOT, environment_info, fmt, markdown_table, print_header,
                     time_interleaved, time_once, time_per_call, write_json, blas_limited, loadavg)

import drake_dmp as dd  # noqa: E402  (after _common put the repository on sys.path)
import drake_dmp.gpr as gpr_module  # noqa: E402

BASE = {"n": 144, "N": 27, "dof": 7, "m": 3}
SWEEPS = {
    "n": [25, 50, 100, 200, 400, 800, 1200],
    "N": [10, 20, 30, 40, 50, 60],
    "dof": [4, 7, 14],
    "m": [2, 3, 4, 5, 6],
}
FULL_EXTRA_N = [1600, 2000]
E2E_N = [25, 50, 100]
FULL_E2E_N = [200]
RATE_HZ = 100.0

# Expected exponent of each cost in each swept parameter (leading term), and why.
EXPECTED = {
    "n": {"fit_s": "3 (n^3 per LML evaluation x iterations)", "lml_s": "3 (n^3; n^2 p while n < p)",
          "loo_closed_s": "3 (n^3 + n p)", "refit_s": "3 (n^3 per refit)",
          "loo_refit_s": "4 (n refits of n^3)", "query_us": "1 (n p; overhead at small n)",
          "model_mb": "2 (n^2 Cholesky; 2 n p while n < p)"},
    "N": {"fit_s": "0-1 (n^2 p of n^3 + n^2 p, p ~ 7N)", "lml_s": "0-1 (n^3 + n^2 p)",
          "loo_closed_s": "0-1 (n^3 + n p)", "refit_s": "0-1", "loo_refit_s": "0-1",
          "query_us": "1 (n p; overhead)", "model_mb": "~1 (n^2 + 2 n p)"},
    "dof": {"fit_s": "0-1 (n^2 p, p ~ 29 dof)", "lml_s": "0-1", "loo_closed_s": "0-1",
            "refit_s": "0-1", "loo_refit_s": "0-1", "query_us": "1 (n p; overhead)",
            "model_mb": "~1 (n^2 + 2 n p)"},
    "m": {"fit_s": "more iterations: m + 2 hyperparameters", "lml_s": "~0 (m n^2 gradient terms)",
          "loo_closed_s": "0", "refit_s": "0", "loo_refit_s": "0", "query_us": "~0 (n m + n p)",
          "model_mb": "~0 (n m)"},
}
COSTS = ("fit_s", "lml_s", "loo_closed_s", "refit_s", "loo_refit_s", "query_us", "model_mb")


# ----------------------------------------------------------------------------------------------
# data


def scaling_database(*, n: int, dof: int, m: int, seed: int = 0, rate_hz: float = RATE_HZ):
    """n examples of dof joints whose start, goal, shape and duration depend smoothly on a query
    q uniform in [0, 1]^m (see the module docstring)."""
    rng = np.random.default_rng(seed)
    coef = np.random.default_rng(1000 + 31 * dof + m)  # the maps: fixed for (dof, m), not for n
    Q = rng.uniform(size=(n, m))
    base = 0.5 * np.sin(np.arange(dof) + 1.0)
    A = 0.3 * coef.standard_normal((dof, m))
    B = coef.standard_normal((m, m))
    C = 0.6 * coef.standard_normal((dof, m))
    D = 0.15 * coef.standard_normal((dof, m))
    bump = 0.2 * coef.standard_normal((dof, m))
    cdur = coef.standard_normal(m)
    examples = []
    for q in Q:
        u = 2.0 * q - 1.0
        y0 = base + D @ u
        goal = y0 + A @ np.tanh(B @ u) + 0.1 * np.sin(C @ u)
        duration = 1.5 + 0.3 * np.tanh(cdur @ u / np.sqrt(m))
        t = np.linspace(0.0, duration, round(duration * rate_hz) + 1)
        y, yd, ydd = dd.minimum_jerk(y0, goal, duration=duration, t=t)
        amp = bump @ np.sin(np.pi * u)  # (dof,)
        s = t / duration
        y = y + np.outer(np.sin(np.pi * s) ** 2, amp)
        yd = yd + np.outer(np.pi / duration * np.sin(2 * np.pi * s), amp)
        ydd = ydd + np.outer(2 * np.pi ** 2 / duration ** 2 * np.cos(2 * np.pi * s), amp)
        examples.append(dd.Example(query=q, t=t, y=y, yd=yd, ydd=ydd))
    return dd.TrajectoryDatabase(examples)


# ----------------------------------------------------------------------------------------------
# measurements


class _CountLml:
    """Counts calls of drake_dmp.gpr._lml_core (the fit's objective) while active."""

    def __enter__(self):
        self.calls = 0
        self._orig = gpr_module._lml_core

        def counted(*args, **kwargs):
            self.calls += 1
            return self._orig(*args, **kwargs)
        gpr_module._lml_core = counted
        return self

    def __exit__(self, *exc):
        gpr_module._lml_core = self._orig


def _array_bytes(obj) -> int:
    """nbytes of every numpy array an object holds in its slots (what the GPR keeps in memory)."""
    total = 0
    for name in getattr(type(obj), "__slots__", ()):
        value = getattr(obj, name, None)
        if isinstance(value, np.ndarray):
            total += value.nbytes
    return total


def measure_point(*, n: int, N: int, dof: int, m: int, quick_timing: bool, refits: int) -> dict:
    db = scaling_database(n=n, dof=dof, m=m)
    params, t_enc = time_once(dd.encode_database, db, n_basis=N)
    X = np.asarray(db.queries)
    Y = np.stack([p.to_vector() for p in params])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # GprWarning (jitter) at large n is expected
        fit_times = []
        for _ in range(3 if n <= 400 else 1):  # small fits: median of 3 (load bursts)
            with _CountLml() as counter:
                gpr, t = time_once(dd.GPR.fit, X, Y, n_restarts=0)
            fit_times.append(t)
        t_fit = float(np.median(fit_times))
        mpg = dd.MPG(gpr=gpr, n_basis=N, dof=dof)
        hp = gpr.hyperparams
        # the LML + gradient: the unit of the fit
        lml_reps = 3 if n >= 800 else (5 if quick_timing else 15)
        t_lml = time_per_call(lambda _: gpr.log_marginal_likelihood(eval_gradient=True), [None],
                              repeats=lml_reps, warmup=1, disable_gc=False)
        # closed-form LOO vs explicit refits on a subset, interleaved
        ks = np.linspace(0, n - 1, refits).astype(int)
        keep = [np.delete(np.arange(n), k) for k in ks]
        subsets = [(np.ascontiguousarray(X[idx]), np.ascontiguousarray(Y[idx])) for idx in keep]
        loo_reps = max(refits, 3)
        t = time_interleaved({
            "loo_closed": (lambda _: gpr.loo(), [None], loo_reps, 1),
            "refit": (lambda xy: dd.GPR.fit(xy[0], xy[1], hyperparams=hp), subsets, refits, 1),
        }, blocks=min(refits, 3), disable_gc=False)
    import scipy.linalg
    L = gpr.cholesky
    Ky = L @ L.T
    t_chol = time_per_call(lambda _: scipy.linalg.cholesky(Ky, lower=True, check_finite=False), [None],
                           repeats=lml_reps, warmup=1, disable_gc=False)
    rng = np.random.default_rng(5)
    Qi = np.ascontiguousarray(0.05 + 0.9 * rng.uniform(size=(2048, m)))
    t_query = time_per_call(mpg.query_vector, Qi, repeats=1000 if quick_timing else 3000, warmup=200)
    arrays = gpr.to_arrays()
    return {
        "n": n, "N": N, "dof": dof, "m": m, "p": mpg.param_size,
        "encode_s": t_enc, "fit_s": t_fit, "lml_evals": counter.calls,
        "fit_per_eval_s": t_fit / max(counter.calls, 1),
        "lml_s": t_lml.median_ns / 1e9, "chol_s": t_chol.median_ns / 1e9, "loo_closed_s": t["loo_closed"].median_ns / 1e9,
        "refit_s": t["refit"].median_ns / 1e9, "loo_refit_s": n * t["refit"].median_ns / 1e9,
        "query_us": t_query.median_us, "query_p99_us": t_query.p99_us,
        "model_mb": sum(a.nbytes for a in arrays.values()) / 1e6,
        "memory_mb": _array_bytes(gpr) / 1e6,
        "model_arrays_mb": {k: v.nbytes / 1e6 for k, v in arrays.items()},
        "gpr": repr(gpr), "jitter": gpr.jitter, "loadavg": loadavg(),
    }


def end_to_end(n: int, N: int = 27) -> dict:
    db = scaling_database(n=n, dof=BASE["dof"], m=BASE["m"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = {"n": n}
        # interleave the two (closed form first, then refit, then closed again) and take the min
        closed = []
        r, t_refit = time_once(dd.leave_one_out, db, n_basis=[N], refit=True)
        for _ in range(2):
            res, t_closed = time_once(dd.leave_one_out, db, n_basis=[N], refit=False)
            closed.append(t_closed)
        out.update(closed_s=min(closed), refit_s=t_refit, score_closed=float(res.scores[0]),
                   score_refit=float(r.scores[0]), loadavg=loadavg())
    return out


def slopes(xs, ys) -> tuple[float, float, float]:
    """(slope over all points, over the upper half, between the last two) of log y vs log x."""
    x, y = np.log(np.asarray(xs, float)), np.log(np.asarray(ys, float))
    ok = np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size < 2:
        return float("nan"), float("nan"), float("nan")
    all_ = float(np.polyfit(x, y, 1)[0])
    h = max(2, (x.size + 1) // 2)
    upper = float(np.polyfit(x[-h:], y[-h:], 1)[0])
    last = float((y[-1] - y[-2]) / (x[-1] - x[-2]))
    return all_, upper, last


def cost_model(xs, ys, powers) -> dict:
    """Non-negative least squares fit of y = sum_k c_k x^k (relative residuals), and at the
    largest x: each term's share and the local exponent d log y / d log x of the model."""
    import scipy.optimize
    x, y = np.asarray(xs, float), np.asarray(ys, float)
    A = np.stack([x ** k for k in powers], axis=1) / y[:, None]
    c, _ = scipy.optimize.nnls(A, np.ones_like(y))
    terms = c * x[-1] ** np.asarray(powers, float)
    total = terms.sum()
    return {"powers": list(powers), "coef": c.tolist(),
            "share_at_max": (terms / total).tolist() if total > 0 else None,
            "local_exponent_at_max": float((terms * np.asarray(powers)).sum() / total) if total > 0 else None,
            "max_rel_residual": float(np.abs(A @ c - 1.0).max())}


MODELS = {  # (sweep, cost, powers of the swept variable, the leading term's name)
    ("n", "lml_s"): ((3, 2, 0), "n^3"),
    ("n", "chol_s"): ((3, 2, 0), "n^3"),
    ("n", "loo_closed_s"): ((3, 2, 0), "n^3"),
    ("n", "refit_s"): ((3, 2, 0), "n^3"),
    ("n", "query_us"): ((1, 0), "n"),
    ("n", "model_mb"): ((2, 1), "n^2"),
    ("N", "lml_s"): ((1, 0), "p"),
    ("N", "query_us"): ((1, 0), "p"),
    ("N", "model_mb"): ((1, 0), "p"),
}


def model_table(sweeps: dict) -> tuple[list, dict]:
    rows, out = [], {}
    for (param, cost), (powers, lead) in MODELS.items():
        points = sweeps.get(param)
        if not points:
            continue
        var = "p" if param == "N" else param
        xs = [pt[var] for pt in points]
        fit = cost_model(xs, [pt[cost] for pt in points], powers)
        out[f"{param}:{cost}"] = fit
        names = [f"{var}^{k}" if k > 1 else (var if k == 1 else "1") for k in powers]
        formula = " + ".join(f"{c:.3g} {nm}" for c, nm in zip(fit["coef"], names))
        shares = ", ".join(f"{nm} {100 * sh:.0f}%" for nm, sh in zip(names, fit["share_at_max"]))
        rows.append([param, cost, formula, f"{var} = {xs[-1]}: {shares}",
                     f"{fit['local_exponent_at_max']:.2f}", f"{100 * fit['max_rel_residual']:.0f}%"])
    return rows, out


# ----------------------------------------------------------------------------------------------
# output


HEADERS = ["n", "N", "dof", "m", "p", "encode s", "fit s", "LML evals", "fit/eval ms", "LML ms", "chol ms",
           "LOO closed ms", "refit ms", "LOO refit s (extrap.)", "query us", "model MB", "in memory MB",
           "load"]


def point_row(r):
    return [str(r["n"]), str(r["N"]), str(r["dof"]), str(r["m"]), str(r["p"]), fmt(r["encode_s"]),
            fmt(r["fit_s"]), str(r["lml_evals"]), fmt(1e3 * r["fit_per_eval_s"]), fmt(1e3 * r["lml_s"]), fmt(1e3 * r["chol_s"]),
            fmt(1e3 * r["loo_closed_s"]), fmt(1e3 * r["refit_s"]), fmt(r["loo_refit_s"]),
            fmt(r["query_us"]), fmt(r["model_mb"]), fmt(r["memory_mb"]),
            f"{r['loadavg'][0]:.2f}" if r["loadavg"] else "-"]


def slope_table(sweeps: dict) -> tuple[list, dict]:
    rows, out = [], {}
    for param, points in sweeps.items():
        xs = [p[param] for p in points]
        out[param] = {}
        for cost in COSTS + ("fit_per_eval_s", "chol_s"):
            s_all, s_up, s_last = slopes(xs, [p[cost] for p in points])
            expected = EXPECTED[param].get(cost, {"fit_per_eval_s": EXPECTED[param]["lml_s"],
                                                  "chol_s": "3 in n, 0 otherwise"}.get(cost))
            out[param][cost] = {"all": s_all, "upper_half": s_up, "last_two": s_last, "expected": expected}
            rows.append([param, cost, f"{s_all:.2f}", f"{s_up:.2f}", f"{s_last:.2f}", expected])
    return rows, out


def plot(sweeps: dict, e2e: list, slope_info: dict, path) -> str | None:
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    labels = {"fit_s": "fit (GPR.fit, 1 start) s", "lml_s": "one LML+grad s", "chol_s": "one Cholesky s",
              "loo_closed_s": "LOO closed form s", "refit_s": "one refit s",
              "loo_refit_s": "LOO by refits s (extrap.)", "query_us": "query_vector us"}
    fig, axes = plt.subplots(len(sweeps), 2, figsize=(13, 4.2 * len(sweeps)), squeeze=False)
    for row, (param, points) in enumerate(sweeps.items()):
        xs = [p[param] for p in points]
        ax, axm = axes[row]
        for cost, label in labels.items():
            ys = [p[cost] for p in points]
            s = slope_info[param][cost]["upper_half"]
            ax.loglog(xs, ys, "o-", label=f"{label} (slope {s:.2f})")
        if param == "n" and e2e:
            xe = [e["n"] for e in e2e]
            for key, lab in (("closed_s", "dd.leave_one_out closed s"), ("refit_s", "dd.leave_one_out refit s")):
                s = slopes(xe, [e[key] for e in e2e])[0]  # all points
                ax.loglog(xe, [e[key] for e in e2e], "s--", label=f"{lab} (slope {s:.2f})")
        if param == "n":  # guides: n^1 .. n^4 through the LML time at the smallest n
            x0, y0 = xs[0], points[0]["lml_s"]
            xg = np.array([xs[0], xs[-1]], float)
            for k in (1, 2, 3, 4):
                ax.loglog(xg, y0 * (xg / x0) ** k, color="0.6", lw=0.8, ls=":")
                ax.annotate(f"n^{k}", (xg[-1], y0 * (xg[-1] / x0) ** k), fontsize=7, color="0.4")
        ax.set_xlabel(param)
        ax.set_title(f"time vs {param} (others at base {BASE}); legend: slope of the upper half",
                     fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        for key, lab in (("model_mb", "to_arrays() MB"), ("memory_mb", "in-memory arrays MB")):
            s = slopes(xs, [p[key] for p in points])[1]
            axm.loglog(xs, [p[key] for p in points], "o-", label=f"{lab} (slope {s:.2f})")
        axm.set_xlabel(param)
        axm.set_title(f"model memory vs {param}", fontsize=9)
        axm.grid(True, which="both", alpha=0.3)
        axm.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


# ----------------------------------------------------------------------------------------------


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--full", action="store_true", help="n up to 2000, end-to-end LOO up to 200")
    ap.add_argument("--quick", action="store_true", help="the default (for run_all.py)")
    ap.add_argument("--blas-threads", type=int, default=1,
                    help="limit BLAS threads (threadpoolctl); default 1; 0 = leave as configured")
    ap.add_argument("--refits", type=int, default=5, help="explicit refits timed per point")
    ap.add_argument("--sweeps", default=",".join(SWEEPS), help=f"comma-separated subset of {','.join(SWEEPS)}")
    ap.add_argument("--no-e2e", action="store_true", help="skip the end-to-end dd.leave_one_out runs")
    ap.add_argument("--no-plot", action="store_true")
    ap.add_argument("--out", default=str(REPO_ROOT / "bench" / "results" / "scaling.json"))
    args = ap.parse_args(argv)
    with blas_limited(args.blas_threads):
        return _run(args)


def _run(args) -> int:
    info = environment_info()
    print_header("drake_dmp scaling benchmark (bench/bench_scaling.py)" + (" --full" if args.full else ""),
                 info, {"base case": BASE, "BLAS threads": ("as configured (--blas-threads 0)"
                                                             if not args.blas_threads else
                                                             f"limited to {args.blas_threads}"),
                        "load average (1/5/15 min)": loadavg(),
                        "databases": f"synthetic, {RATE_HZ:g} Hz, see scaling_database"})
    t_start = time.perf_counter()
    measure_point(**dict(BASE, n=25), quick_timing=True, refits=2)  # warm-up (imports, first calls)
    chosen = [k.strip() for k in args.sweeps.split(",") if k.strip()]
    bad = [k for k in chosen if k not in SWEEPS]
    if bad:
        raise SystemExit(f"unknown sweep(s) {bad}; choose from {list(SWEEPS)}")
    sweeps_def = {k: list(v) for k, v in SWEEPS.items() if k in chosen}
    if args.full:
        sweeps_def["n"] += FULL_EXTRA_N
    results, cache = {}, {}
    for param, values in sweeps_def.items():
        print(f"## sweep over {param}: {values}", flush=True)
        points = []
        for v in values:
            cfg = dict(BASE, **{param: v})
            key = tuple(sorted(cfg.items()))
            if key not in cache:
                t0 = time.perf_counter()
                cache[key] = measure_point(**cfg, quick_timing=not args.full, refits=args.refits)
                r = cache[key]
                print(f"  {param}={v}: fit {r['fit_s']:.2f} s ({r['lml_evals']} LML evals), "
                      f"LML {1e3 * r['lml_s']:.2f} ms, LOO closed {1e3 * r['loo_closed_s']:.2f} ms, "
                      f"refit {1e3 * r['refit_s']:.2f} ms, query {r['query_us']:.2f} us, "
                      f"model {r['model_mb']:.3g} MB  [{time.perf_counter() - t0:.1f} s, load "
                      f"{r['loadavg'][0] if r['loadavg'] else '-'}]", flush=True)
            points.append(cache[key])
        results[param] = points
    e2e_n = [] if args.no_e2e else E2E_N + (FULL_E2E_N if args.full else [])
    print(f"## dd.leave_one_out end to end, n = {e2e_n}, N = [27], 7 DOF, m = 3", flush=True)
    e2e = []
    for n in e2e_n:
        e = end_to_end(n)
        e2e.append(e)
        print(f"  n={n}: closed form {e['closed_s']:.2f} s, refit {e['refit_s']:.2f} s", flush=True)

    print()
    for param, points in results.items():
        print(f"### sweep over {param} (others at {BASE})")
        print()
        print(markdown_table(HEADERS, [point_row(r) for r in points]))
        print()
    print("### dd.leave_one_out end to end (N = [27]; MPG.fit with 4 restarts + one rollout per example)")
    print()
    rows = [[str(e["n"]), fmt(e["closed_s"]), fmt(e["refit_s"]), fmt(e["refit_s"] / e["closed_s"]),
             f"{e['score_closed']:.4g}", f"{e['score_refit']:.4g}",
             f"{e['loadavg'][0]:.2f}" if e["loadavg"] else "-"] for e in e2e]
    print(markdown_table(["n", "refit=False s", "refit=True s", "ratio", "score closed", "score refit", "load"],
                         rows))
    if e2e:
        s_closed = slopes([e["n"] for e in e2e], [e["closed_s"] for e in e2e])[0]
        s_refit = slopes([e["n"] for e in e2e], [e["refit_s"] for e in e2e])[0]
        print()
        print(f"slopes: refit=False {s_closed:.2f}, refit=True {s_refit:.2f} "
              "(at these sizes both are dominated by terms linear in n: encoding and one rollout per "
              "example; refit=True adds n MPG refits, each re-encoding n-1 examples: ~n^2)")
    print()
    rows, slope_info = slope_table(results)
    print("### log-log slopes (all points / upper half of each sweep) vs the expected order")
    print()
    print(markdown_table(["swept", "cost", "slope all", "slope upper half", "slope last two", "expected exponent"],
                         rows))
    print()
    mrows, models = model_table(results)
    print("### cost models: non-negative least squares on the sweep (N sweep in p = 1 + 2 dof + N dof)")
    print()
    print(markdown_table(["swept", "cost", "model (s, us or MB)", "share of each term at the largest size",
                          "local exponent there", "max residual"], mrows))
    print()
    png = None
    if not args.no_plot:
        png = plot(results, e2e, slope_info, Path(args.out).with_suffix(".png"))
        print(f"plot: {png}" if png else "plot: matplotlib not available")
    elapsed = time.perf_counter() - t_start
    print(f"load average at end: {loadavg()}; total {elapsed:.0f} s")
    path = write_json(args.out, {"benchmark": "scaling", "full": args.full, "environment": info,
                                 "blas_threads_limit": args.blas_threads, "base": BASE,
                                 "sweeps": results, "end_to_end": e2e, "slopes": slope_info, "models": models,
                                 "expected": EXPECTED, "plot": png, "elapsed_s": elapsed})
    print(f"JSON: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
