"""Leave-one-out cross-validation of MPG and RTG, and the choice of N (Eqs. 17-18).

Each example k is removed, re-estimated by generalization from the others at its own query
q_k, rolled out, and compared with the removed trajectory::

    error_k = (1 / T_k) sum_j || y_gen(s_j) - y_k(t_kj) ||        (17)
    score   = mean_k error_k                                       (18)

Alignment of different durations: the generalized DMP (duration tau_gen) is rolled out from the
removed example's own start y_k(0) -- a robot starts from where it is -- with Euler steps of
``dt``, and is compared with sample j of the removed example at the same *normalized* time
s_j = t_kj / tau_k, i.e. at t = s_j tau_gen (linear interpolation of the rollout). T_k is the
number of samples of example k, so error_k is the mean distance over the trajectory. The
duration error |tau_gen - tau_k| is reported separately.

The left-out prediction uses the hyperparameters fitted on all examples. For MPG it is the
closed-form GPR leave-one-out (Rasmussen and Williams 2006, 5.4.2), which equals refitting the
GPR on the other examples with the same hyperparameters and the same output standardization.
``refit=True`` refits explicitly (slowly); it re-standardizes the outputs over the remaining
examples, so its results differ from the closed form by a relative 1e-6 or so.
For RTG the GPR part (tau, g, y0) is the same closed form and the weights are the locally
weighted regression with the left-out example's weight set to zero.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from drake_dmp.database import TrajectoryDatabase
from drake_dmp.dmp import DmpConfig, DmpParams, _check_n_basis, _check_samples, rollout
from drake_dmp.mpg import MPG
from drake_dmp.rtg import RTG

__all__ = ["LooResult", "choose_n_basis", "leave_one_out", "trajectory_error"]

METHODS = ("mpg", "rtg")


@dataclass(frozen=True)
class LooResult:
    """Leave-one-out scores for each N (rows follow ``n_basis``)."""

    method: str
    n_basis: tuple[int, ...]
    errors: np.ndarray                  # (len(n_basis), E) Eq. 17, DOF space
    scores: np.ndarray                  # (len(n_basis),) Eq. 18, DOF space
    errors_cartesian: np.ndarray | None  # same through forward kinematics, when given
    scores_cartesian: np.ndarray | None
    duration_errors: np.ndarray         # (len(n_basis), E) |tau_gen - tau_k| (s)
    chosen_n_basis: int
    tolerance: float
    selected_on: str
    seconds: np.ndarray = field(default_factory=lambda: np.zeros(0))  # wall time per N (fit + LOO)

    def summary(self) -> str:
        lines = [f"leave-one-out ({self.method}), chosen N = {self.chosen_n_basis} "
                 f"(smallest within {100 * self.tolerance:.0f}% of the best {self.selected_on} score)",
                 "   N   score (DOF)" + ("   score (Cartesian)" if self.scores_cartesian is not None else "")]
        for i, n in enumerate(self.n_basis):
            row = f"{n:4d}   {self.scores[i]:.6g}"
            if self.scores_cartesian is not None:
                row += f"   {self.scores_cartesian[i]:.6g}"
            lines.append(row)
        return "\n".join(lines)


def choose_n_basis(n_basis: Sequence[int], scores: Sequence[float], *, tolerance: float = 0.05) -> int:
    """The smallest N whose score is within ``tolerance`` (relative) of the best score."""
    n_basis = np.asarray(n_basis)
    scores = np.asarray(scores, dtype=float)
    if n_basis.shape != scores.shape or n_basis.size == 0:
        raise ValueError("choose_n_basis: n_basis and scores must be non-empty and of equal length")
    if not np.all(np.isfinite(scores)):
        raise ValueError(f"choose_n_basis: scores must be finite, got {scores}")
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"choose_n_basis: tolerance must be finite and >= 0, got {tolerance!r}")
    best = scores.min()
    ok = scores <= best * (1 + tolerance) + 1e-300
    return int(n_basis[ok].min())


def trajectory_error(params: DmpParams, t_ref, y_ref, *, dt: float = 0.002,
                     fk: Callable | None = None) -> tuple[float, float | None]:
    """Eq. 17 between a DMP and a reference trajectory (t_ref (n,), y_ref (n, dof)).

    Returns (error in DOF space, error in Cartesian space or None without ``fk``).
    """
    try:
        t_ref, y_ref, _, _ = _check_samples(t_ref, y_ref)  # t_ref now starts at 0
    except ValueError as err:
        raise ValueError(f"trajectory_error: the reference trajectory: {err}") from None
    t_gen, y_gen, _, _ = rollout(params, dt=dt, y0=y_ref[0])
    s = t_ref / t_ref[-1]
    at = np.minimum(s * params.tau, t_gen[-1])
    y_cmp = np.column_stack([np.interp(at, t_gen, y_gen[:, j]) for j in range(y_gen.shape[1])])
    err = float(np.linalg.norm(y_cmp - y_ref, axis=1).mean())
    err_c = None
    if fk is not None:
        err_c = float(np.linalg.norm(np.asarray(fk(y_cmp)) - np.asarray(fk(y_ref)), axis=1).mean())
    return err, err_c


def leave_one_out(db: TrajectoryDatabase, *, method: str = "mpg", n_basis: Sequence[int] = (10, 18, 27),
                  config: DmpConfig = DmpConfig(), fk: Callable | None = None, dt: float = 0.002,
                  tolerance: float = 0.05, select_on: str = "dof", refit: bool = False,
                  progress: Callable[[str], None] | None = None, **fit_kwargs) -> LooResult:
    """Leave-one-out cross-validation of ``method`` ("mpg" or "rtg") for each N in ``n_basis``.

    Args:
        db: at least 3 examples.
        fk: optional forward kinematics, (n, dof) -> (n, 3), for the Cartesian score.
        dt: Euler step of the rollouts.
        tolerance: relative tolerance of :func:`choose_n_basis`.
        select_on: "dof" or "cartesian" (needs ``fk``): which score picks N.
        refit: MPG only -- refit the GPR on the other examples explicitly (same hyperparameters)
            instead of the closed form; for verification.
        progress: optional callback receiving a line per N.
        fit_kwargs: passed to :meth:`MPG.fit` / :meth:`RTG.fit` (e.g. ``influence_radius``).
    """
    if method not in METHODS:
        raise ValueError(f"leave_one_out: method must be one of {METHODS}, got {method!r}")
    if select_on not in ("dof", "cartesian"):
        raise ValueError(f"leave_one_out: select_on must be 'dof' or 'cartesian', got {select_on!r}")
    if select_on == "cartesian" and fk is None:
        raise ValueError("leave_one_out: select_on='cartesian' needs a forward kinematics function fk")
    if len(db) < 3:
        raise ValueError(f"leave_one_out needs at least 3 examples, got {len(db)}")
    n_basis = tuple(_check_n_basis(n, what="leave_one_out: every n_basis") for n in n_basis)
    if not n_basis:
        raise ValueError("leave_one_out: n_basis is empty")
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"leave_one_out: tolerance must be finite and >= 0, got {tolerance!r}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"leave_one_out: dt must be positive and finite, got {dt!r}")
    E = len(db)
    errors = np.zeros((len(n_basis), E))
    errors_c = np.zeros((len(n_basis), E)) if fk is not None else None
    dur = np.zeros((len(n_basis), E))
    seconds = np.zeros(len(n_basis))
    for i, n in enumerate(n_basis):
        start = time.perf_counter()
        model_cls = MPG if method == "mpg" else RTG
        model = model_cls.fit(db, n_basis=n, config=config, **fit_kwargs)
        if refit and method == "mpg":
            vectors = np.stack([
                MPG.fit(db.without(k), n_basis=n, config=config, hyperparams=model.hyperparams,
                        **{k2: v for k2, v in fit_kwargs.items() if k2 != "hyperparams"}
                        ).query_vector(db[k].query)
                for k in range(E)])
        else:
            vectors = model.loo_vectors()
        for k, ex in enumerate(db):
            params = model.params_from_vector(vectors[k]) if method == "mpg" else DmpParams.from_vector(
                vectors[k], n_basis=n, dof=db.dof, config=config)
            e, ec = trajectory_error(params, ex.t, ex.y, dt=dt, fk=fk)
            errors[i, k] = e
            if errors_c is not None:
                errors_c[i, k] = ec
            dur[i, k] = abs(params.tau - ex.duration)
        seconds[i] = time.perf_counter() - start
        if progress is not None:
            line = f"  {method.upper()} N={n:3d}: score {errors[i].mean():.4g}"
            if errors_c is not None:
                line += f" (Cartesian {errors_c[i].mean():.4g})"
            progress(line + f"  [{seconds[i]:.1f} s]")
    scores = errors.mean(axis=1)
    scores_c = None if errors_c is None else errors_c.mean(axis=1)
    chosen = choose_n_basis(n_basis, scores if select_on == "dof" else scores_c, tolerance=tolerance)
    return LooResult(method=method, n_basis=n_basis, errors=errors, scores=scores,
                     errors_cartesian=errors_c, scores_cartesian=scores_c, duration_errors=dur,
                     chosen_n_basis=chosen, tolerance=tolerance, selected_on=select_on, seconds=seconds)
