"""Evaluation of a generalizer (MPG or RTG) over a set of queries: goal errors on a grid,
trajectory errors against the number of basis functions N, query time, the goal-only baseline
of Forte et al. (2012, Sec. 3.1, Figs. 2-5), and the errors of an executed (simulated) movement
(:func:`execution_errors`). Pure numpy::

    from drake_dmp import evaluation as ev

    g = ev.goal_errors(model=mpg, queries=Q, fk=fk)            # ||fk(g(q)) - q|| per query
    ev.error_statistics(g.errors, scale=1e3, suffix="_mm")     # {"mean_mm", "median_mm", "max_mm"}
    ev.mean_by_lattice_class(Q, g.errors, origin=lo, spacing=0.03)   # training points/lines/planes
    curves = ev.trajectory_errors_vs_n(n_basis=[6, 18], references=refs, dt=0.002, fk=fk,
                                       generalizers={"mpg": lambda n, q: fit(n).query(q)})
    ev.median_query_time(query=mpg.query, queries=Q, repeats=300)    # s

``fk`` maps joint configurations (n, dof) to points (n, k) in the units of the queries (e.g.
metres); errors come out in those units, durations in seconds. A reference is a tuple
``(query, t, y)``: the query (k,), sample times (n,) in s and the joints (n, dof).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np

from drake_dmp._validate import check_array, check_callable, check_integer, check_non_negative, check_positive
from drake_dmp.analysis import tracking_error
from drake_dmp.dmp import DmpParams
from drake_dmp.loo import trajectory_error
from drake_dmp.mpg import MPG

__all__ = ["GoalErrors", "TrajectoryErrors", "distance_outside_box", "error_statistics", "errors_by_distance",
           "execution_errors", "farthest_point_subset", "goal_errors", "goal_only_baseline", "is_flat", "is_increasing",
           "lattice_class", "mean_by_lattice_class", "median_call_time", "median_query_time", "query_times_vs_n",
           "stable_from", "trajectory_errors_vs_n"]


def _points(points, where: str) -> np.ndarray:
    return check_array(points, where, ndim=2, hint=" (one point per row)")


@dataclass(frozen=True)
class GoalErrors:
    """Per query (m,): ``errors`` = ||fk(g) - q|| (units of fk), ``tau`` the generalized duration
    (s), ``std`` = sqrt of the GPR's normalized predictive variance (None unless asked)."""

    errors: np.ndarray
    tau: np.ndarray
    std: np.ndarray | None = None


def goal_errors(*, model, queries, fk: Callable, with_std: bool = False) -> GoalErrors:
    """The goal error of ``model`` at every query (m, k): the generalized goal g through ``fk``
    against the query itself.

    ``model``: an :class:`~drake_dmp.mpg.MPG` (one batched GPR prediction; ``with_std`` takes the
    mean from ``query_vector_with_variance``) or any model with ``dof`` and ``query_vector(q)``
    for one query (e.g. :class:`~drake_dmp.rtg.RTG`; ``with_std`` needs an MPG).
    """
    Q = _points(queries, "goal_errors: queries")
    check_callable(fk, "goal_errors: fk", optional=False)
    if not hasattr(model, "query_vector") or not hasattr(model, "dof"):
        raise ValueError(f"goal_errors: model must be an MPG or RTG (query_vector, dof), got {type(model).__name__}")
    std = None
    if with_std:
        if not isinstance(model, MPG):
            raise ValueError(f"goal_errors: with_std needs an MPG (its GPR variance), got {type(model).__name__}")
        V, _, nvar = model.query_vector_with_variance(Q)
        std = np.sqrt(np.asarray(nvar))
    elif isinstance(model, MPG):
        V = model.query_vector(Q)
    else:
        V = np.stack([model.query_vector(q) for q in Q])
    p = np.asarray(fk(V[:, 1:1 + model.dof]))
    if p.shape != Q.shape:
        raise ValueError(f"goal_errors: fk gave points of shape {p.shape} for queries of shape {Q.shape}")
    return GoalErrors(errors=np.linalg.norm(p - Q, axis=1), tau=V[:, 0].copy(), std=std)


def error_statistics(errors, *, scale: float = 1.0, suffix: str = "", percentiles: Sequence[float] = (),
                     below: float | None = None) -> dict:
    """``{"mean", "median", "max", "p<P>" for each percentile}`` of ``errors`` (m,) times
    ``scale``, each key ending in ``suffix`` (e.g. ``scale=1e3, suffix="_mm"`` for errors in m),
    and ``"fraction_below"``: the fraction of errors < ``below`` (in the errors' own units)."""
    e = check_array(errors, "error_statistics: errors", ndim=1)
    if e.size == 0:
        raise ValueError("error_statistics: no errors")
    check_positive(scale, "error_statistics: scale")
    out = {f"mean{suffix}": scale * float(e.mean()), f"median{suffix}": scale * float(np.median(e)),
           f"max{suffix}": scale * float(e.max())}
    for p in percentiles:
        if not 0 <= p <= 100:
            raise ValueError(f"error_statistics: percentiles must be in [0, 100], got {p!r}")
        out[f"p{p:g}{suffix}"] = scale * float(np.percentile(e, p))
    if below is not None:
        out["fraction_below"] = float((e < below).mean())
    return out


def lattice_class(points, *, origin, spacing: float, tolerance: float = 1e-6) -> np.ndarray:
    """How many coordinates of each point (m, k) lie on the lattice origin + spacing * j:
    k = a lattice (training) point, k - 1 = on a lattice line, ..., 0 = inside a cell."""
    check_positive(spacing, "lattice_class: spacing")
    j = (_points(points, "lattice_class: points") - np.asarray(origin, dtype=float)) / spacing
    return (np.abs(j - np.round(j)) < tolerance).sum(axis=1)


def mean_by_lattice_class(points, errors, *, origin, spacing: float) -> dict[int, float]:
    """The mean error per :func:`lattice_class` that occurs (e.g. in the planes of the training
    queries against between them), classes in increasing order."""
    classes = lattice_class(points, origin=origin, spacing=spacing)
    e = check_array(errors, "mean_by_lattice_class: errors", shape=(len(classes),))
    return {int(c): float(e[classes == c].mean()) for c in np.unique(classes)}


def distance_outside_box(points, *, lo, hi) -> np.ndarray:
    """Euclidean distance of each point (m, k) -- or of one point (k,) -- to the box [lo, hi]
    (0 inside)."""
    p = check_array(points, "distance_outside_box: points")
    return np.linalg.norm(np.clip(p, lo, hi) - p, axis=-1)


def errors_by_distance(*, distances, errors, width: float, max_distance: float, std=None,
                       inside_tolerance: float = 1e-9) -> list[dict]:
    """Errors binned by the distance outside the training region: first "inside" (distance <=
    ``inside_tolerance``, ``from = to = 0``), then the bins (a, a + width] for a = 0, width, ...
    below ``max_distance``; empty bins are left out. Each bin: ``from``, ``to``, ``n``, ``mean``
    and ``max`` of the errors and (with ``std``) ``mean_std``."""
    d = check_array(distances, "errors_by_distance: distances", ndim=1)
    e = check_array(errors, "errors_by_distance: errors", shape=(d.size,))
    s = None if std is None else check_array(std, "errors_by_distance: std", shape=(d.size,))
    check_positive(width, "errors_by_distance: width")
    check_non_negative(max_distance, "errors_by_distance: max_distance")
    edges = [(0.0, 0.0)] + [(a, a + width) for a in np.arange(0.0, max_distance - inside_tolerance, width)]
    bins = []
    for a, b in edges:
        sel = (d <= inside_tolerance) if b == 0.0 else (d > a + inside_tolerance) & (d <= b + inside_tolerance)
        if np.any(sel):
            bins.append({"from": float(a), "to": float(b), "n": int(sel.sum()), "mean": float(e[sel].mean()),
                         "max": float(e[sel].max()), **({} if s is None else {"mean_std": float(s[sel].mean())})})
    return bins


@dataclass(frozen=True)
class TrajectoryErrors:
    """Eq. 17 errors (len(n_basis), m) of one generalizer at m references: ``joint`` (units of
    y), ``cartesian`` (units of fk; None without fk), ``goal`` = ||fk(g) - query|| (None without
    fk) and ``tau`` = |tau - duration of the reference| (s)."""

    n_basis: tuple[int, ...]
    joint: np.ndarray
    cartesian: np.ndarray | None
    goal: np.ndarray | None
    tau: np.ndarray


def trajectory_errors_vs_n(*, n_basis: Sequence[int], generalizers: Mapping[str, Callable], references,
                           dt: float, fk: Callable | None = None,
                           progress: Callable | None = None) -> dict[str, TrajectoryErrors]:
    """The errors (:func:`drake_dmp.loo.trajectory_error`, Eq. 17) of several generalizers
    against references, for each N.

    Args:
        n_basis: the N swept.
        generalizers: name -> ``f(n, query) -> DmpParams``: the DMP with N basis functions for a
            query (e.g. ``lambda n, q: mpg_with(n).query(q)``, or a fit of the reference itself).
        references: ``(query, t, y)`` tuples, the true movements.
        dt: Euler step of the rollouts (s).
        fk: forward kinematics (n, dof) -> (n, k), for the Cartesian and goal errors.
        progress: called after each N as ``progress(n, {name: mean error}, seconds)`` (the
            Cartesian error with fk, else the joint error).
    """
    ns = tuple(check_integer(n, "trajectory_errors_vs_n: n_basis", minimum=2) for n in n_basis)
    refs = list(references)
    if not ns or not refs or not generalizers:
        raise ValueError("trajectory_errors_vs_n: n_basis, generalizers and references must not be empty")
    check_positive(dt, "trajectory_errors_vs_n: dt (s)")
    check_callable(fk, "trajectory_errors_vs_n: fk")
    shape = (len(ns), len(refs))
    arrays = {name: {k: np.zeros(shape) for k in ("joint", "cartesian", "goal", "tau")} for name in generalizers}
    for i, n in enumerate(ns):
        start = time.perf_counter()
        for j, (query, t, y) in enumerate(refs):
            for name, generalize in generalizers.items():
                params = generalize(n, query)
                if not isinstance(params, DmpParams):
                    raise ValueError(f"trajectory_errors_vs_n: generalizer {name!r} returned "
                                     f"{type(params).__name__}, not a DmpParams")
                a = arrays[name]
                a["joint"][i, j], cart = trajectory_error(params, t, y, dt=dt, fk=fk)
                if fk is not None:
                    a["cartesian"][i, j] = cart
                    a["goal"][i, j] = np.linalg.norm(np.asarray(fk(params.g[None]))[0] - np.asarray(query))
                a["tau"][i, j] = abs(params.tau - float(np.asarray(t)[-1]))
        if progress is not None:
            key = "joint" if fk is None else "cartesian"
            progress(n, {name: float(a[key][i].mean()) for name, a in arrays.items()}, time.perf_counter() - start)
    return {name: TrajectoryErrors(n_basis=ns, joint=a["joint"], cartesian=None if fk is None else a["cartesian"],
                                   goal=None if fk is None else a["goal"], tau=a["tau"])
            for name, a in arrays.items()}


def stable_from(n_basis: Sequence[int], errors: Sequence[float], *, tolerance: float) -> int | None:
    """The smallest N from which every error (that N's and all larger N's) is within
    ``tolerance`` (relative) of the best: the N beyond which more basis functions change
    nothing. None if the error at the largest N is not within it."""
    values = check_array(errors, "stable_from: errors", shape=(len(n_basis),))
    if values.size == 0:
        raise ValueError("stable_from: no errors")
    check_non_negative(tolerance, "stable_from: tolerance")
    ok = values <= (1.0 + tolerance) * values.min()
    if not ok[-1]:
        return None
    i = len(values) - 1
    while i > 0 and ok[i - 1]:
        i -= 1
    return int(n_basis[i])


def is_flat(values, *, tolerance: float = 0.05) -> bool:
    """Every value (e.g. an error curve vs N) within ``tolerance`` (relative) of the smallest."""
    v = check_array(values, "is_flat: values", ndim=1)
    if v.size == 0:
        raise ValueError("is_flat: no values")
    return bool(v.max() <= (1.0 + check_non_negative(tolerance, "is_flat: tolerance")) * v.min())


def is_increasing(values) -> bool:
    """Strictly increasing (False for fewer than two values)."""
    v = check_array(values, "is_increasing: values", ndim=1)
    return v.size >= 2 and bool(np.all(np.diff(v) > 0))


def median_call_time(*, call: Callable[[], object], repeats: int, warmup: int = 0) -> float:
    """Median wall time (s, ``time.perf_counter``) of ``call()`` over ``repeats`` calls, after
    ``warmup`` untimed calls."""
    check_callable(call, "median_call_time: call", optional=False)
    repeats = check_integer(repeats, "median_call_time: repeats", minimum=1)
    for _ in range(check_integer(warmup, "median_call_time: warmup", minimum=0)):
        call()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def median_query_time(*, query: Callable, queries, repeats: int, warmup: int = 3) -> float:
    """Median wall time (s, ``time.perf_counter``) of one call ``query(q)``, over ``repeats``
    calls cycling through ``queries``, after ``warmup`` untimed calls on the first queries."""
    check_callable(query, "median_query_time: query", optional=False)
    Q = list(queries)
    if not Q:
        raise ValueError("median_query_time: no queries")
    repeats = check_integer(repeats, "median_query_time: repeats", minimum=1)
    for q in Q[:check_integer(warmup, "median_query_time: warmup", minimum=0)]:
        query(q)
    times = []
    for i in range(repeats):
        q = Q[i % len(Q)]
        t0 = time.perf_counter()
        query(q)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def execution_errors(*, query, q, q_desired, p, p_desired, p_goal, p_true) -> dict:
    """How an executed movement (e.g. a simulated arm tracking a generalized DMP) meets its plan,
    its goal, the query and the true movement. Joints in rad, points in m, results in the units
    the keys end in (``_mm``, ``_rad``).

    Args:
        query: the query point (k,).
        q, q_desired: measured and planned joints (n, dof) at the same times.
        p, p_desired: the points (e.g. the hand) at q and at q_desired (n, k).
        p_goal: the point at the planned goal configuration (k,).
        p_true: the true movement's points at the same times (n, k).

    Returns ``joint_max_abs_error_rad`` / ``joint_rms_error_rad`` (per joint, ``analysis.tracking_error``),
    ``hand_tracking_max_mm`` / ``_rms_mm`` (|p - p_desired|), ``final_error_vs_query_mm``,
    ``final_error_vs_dmp_final_mm``, ``final_error_vs_goal_mm``, ``dmp_final_vs_goal_mm``,
    ``goal_error_mm`` (|p_goal - query|), ``final_joint_error_vs_dmp_rad`` (max over joints),
    ``path_error_vs_true_max_mm`` / ``_rms_mm`` (|p - p_true|) and ``desired_path_error_vs_true_max_mm``.
    """
    q, q_desired = (check_array(v, f"execution_errors: {n}", ndim=2) for n, v in (("q", q), ("q_desired", q_desired)))
    p, p_desired, p_true = (check_array(v, f"execution_errors: {n}", ndim=2)
                            for n, v in (("p", p), ("p_desired", p_desired), ("p_true", p_true)))
    query, p_goal = (check_array(v, f"execution_errors: {n}", shape=(p.shape[1],))
                     for n, v in (("query", query), ("p_goal", p_goal)))
    if q.shape != q_desired.shape or not p.shape == p_desired.shape == p_true.shape or len(p) != len(q):
        raise ValueError(f"execution_errors: q {q.shape} and q_desired {q_desired.shape} must match, and p {p.shape}, "
                         f"p_desired {p_desired.shape}, p_true {p_true.shape} too, with as many samples")
    joint = tracking_error(q, q_desired)
    hand, path = (np.linalg.norm(p - other, axis=1) for other in (p_desired, p_true))
    final = {"final_error_vs_query_mm": p[-1] - query, "final_error_vs_dmp_final_mm": p[-1] - p_desired[-1],
             "final_error_vs_goal_mm": p[-1] - p_goal, "dmp_final_vs_goal_mm": p_desired[-1] - p_goal,
             "goal_error_mm": p_goal - query}
    return {"joint_max_abs_error_rad": joint.max.tolist(), "joint_rms_error_rad": joint.rms.tolist(),
            "hand_tracking_max_mm": 1e3 * float(hand.max()),
            "hand_tracking_rms_mm": 1e3 * float(np.sqrt(np.mean(hand ** 2))),
            **{key: 1e3 * float(np.linalg.norm(d)) for key, d in final.items()},
            "final_joint_error_vs_dmp_rad": float(np.abs(q[-1] - q_desired[-1]).max()),
            "path_error_vs_true_max_mm": 1e3 * float(path.max()),
            "path_error_vs_true_rms_mm": 1e3 * float(np.sqrt(np.mean(path ** 2))),
            "desired_path_error_vs_true_max_mm": 1e3 * float(np.linalg.norm(p_desired - p_true, axis=1).max())}


def query_times_vs_n(*, n_basis: Sequence[int], queriers: Mapping[str, Callable], queries,
                     repeats: Mapping[str, int]) -> dict[str, list[float]]:
    """:func:`median_query_time` (s) of several query functions for each N: ``queriers`` maps a
    name to ``f(n) -> query function`` (e.g. ``lambda n: mpg_with(n).query``), ``repeats`` a name
    to its number of timed calls. Returns name -> the times per N."""
    missing = sorted(set(queriers) - set(repeats))
    if missing:
        raise ValueError(f"query_times_vs_n: no repeats for {missing}")
    out = {name: [] for name in queriers}
    for n in n_basis:
        for name, querier in queriers.items():
            out[name].append(median_query_time(query=querier(n), queries=queries, repeats=repeats[name]))
    return out


def goal_only_baseline(*, train_queries, train_params: Sequence[DmpParams], query, goal) -> DmpParams:
    """The paper's goal-only baseline (Fig. 4): the training DMP whose query is nearest to
    ``query`` with its weights and duration kept and only its goal replaced by ``goal``."""
    Q = _points(train_queries, "goal_only_baseline: train_queries")
    if len(train_params) != len(Q):
        raise ValueError(f"goal_only_baseline: {len(train_params)} train_params for {len(Q)} train_queries")
    q = check_array(query, "goal_only_baseline: query", shape=(Q.shape[1],))
    return train_params[int(np.argmin(np.linalg.norm(Q - q, axis=1)))].replace(g=goal)


def farthest_point_subset(points, *, k: int) -> list[int]:
    """Indices of ``k`` well-spread points (m, d): farthest-point sampling from the point with
    the smallest coordinate sum (all m if k >= m)."""
    p = _points(points, "farthest_point_subset: points")
    k = min(check_integer(k, "farthest_point_subset: k", minimum=1), len(p))
    chosen = [int(np.argmin(p.sum(axis=1)))]
    d = np.linalg.norm(p - p[chosen[0]], axis=1)
    while len(chosen) < k:
        i = int(np.argmax(d))
        chosen.append(i)
        d = np.minimum(d, np.linalg.norm(p - p[i], axis=1))
    return chosen
