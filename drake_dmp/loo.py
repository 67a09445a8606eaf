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

from drake_dmp._validate import (check_array, check_bool, check_callable, check_choice, check_n_basis,
                                 check_non_negative, check_positive, check_samples, is_integer, positive_finite)
from drake_dmp.database import TrajectoryDatabase
from drake_dmp.dmp import DmpConfig, DmpParams, rollout
from drake_dmp.mpg import MPG
from drake_dmp.rtg import RTG

__all__ = ["LooResult", "choose_n_basis", "leave_one_out", "trajectory_error"]

METHODS = ("mpg", "rtg")


@dataclass(frozen=True)
class LooResult:
    """Leave-one-out scores for each N (rows follow ``n_basis``).

    ``errors`` and ``scores`` are in the units of the demonstrations' y (``unit``, e.g. "rad"),
    the Cartesian ones in the units of ``fk``'s output (``unit_cartesian``, e.g. "m"), the
    duration errors and ``seconds`` in s.
    """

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
    unit: str = "units of y"             # of errors and scores
    unit_cartesian: str = "units of fk"  # of errors_cartesian and scores_cartesian

    def summary(self) -> str:
        """A table: per N the mean Eq. 17 error (Eq. 18 score) with its unit, the mean duration
        error (s) and the time the fit and the leave-one-out took (s)."""
        cartesian = self.scores_cartesian is not None
        lines = [f"leave-one-out ({self.method}), chosen N = {self.chosen_n_basis} "
                 f"(smallest within {100 * self.tolerance:.0f}% of the best {self.selected_on} score)",
                 f"   N   score (DOF, {self.unit})" + (f"   score (Cartesian, {self.unit_cartesian})" if cartesian else "")
                 + "   mean |tau error| (s)" + ("   time (s)" if len(self.seconds) else "")]
        for i, n in enumerate(self.n_basis):
            row = f"{n:4d}   {self.scores[i]:.6g} {self.unit}"
            if cartesian:
                row += f"   {self.scores_cartesian[i]:.6g} {self.unit_cartesian}"
            row += f"   {float(np.mean(self.duration_errors[i])):.4g} s"
            if len(self.seconds):
                row += f"   {self.seconds[i]:.2f} s"
            lines.append(row)
        return "\n".join(lines)


def choose_n_basis(n_basis: Sequence[int], scores: Sequence[float], *, tolerance: float = 0.05) -> int:
    """The smallest N whose score is within ``tolerance`` (relative) of the best score.

    n_basis: the N tried (integers >= 2); scores: their finite scores >= 0 (any unit, the same
    for all); tolerance: a finite number >= 0 (0.05 = 5 %).
    """
    n_basis = _n_basis_tuple(n_basis, "choose_n_basis")
    scores = check_array(scores, "choose_n_basis: scores", finite=False)
    if scores.shape != (len(n_basis),) or not n_basis:
        raise ValueError("choose_n_basis: n_basis and scores must be non-empty and of equal length")
    n_basis = np.asarray(n_basis)
    if not np.all(np.isfinite(scores)):
        raise ValueError(f"choose_n_basis: scores must be finite, got {scores}")
    if np.any(scores < 0):
        raise ValueError(f"choose_n_basis: scores must be >= 0 (errors), got {scores}")
    _check_tolerance(tolerance, "choose_n_basis")
    best = scores.min()
    ok = scores <= best * (1 + tolerance) + 1e-300
    return int(n_basis[ok].min())


def trajectory_error(params: DmpParams, t_ref, y_ref, *, dt: float = 0.002,
                     fk: Callable | None = None) -> tuple[float, float | None]:
    """Eq. 17 between a DMP and a reference trajectory.

    Args:
        params: the DMP (tau in s).
        t_ref: reference sample times (n,), in s, strictly increasing.
        y_ref: reference positions (n, dof), in the units of the DMP's y (e.g. rad).
        dt: Euler step of the rollout (s).
        fk: optional forward kinematics, (n, dof) array -> (n, k) array (e.g. positions in m).

    Returns:
        (error in DOF space, in the units of y; error in Cartesian space, in the units of fk's
        output, or None without ``fk``): the mean distance over the n samples (Eq. 17), with the
        rollout started at y_ref[0] and compared at the same normalized time t / tau.
    """
    if not isinstance(params, DmpParams):
        raise ValueError(f"trajectory_error: params must be a DmpParams, got {type(params).__name__}")
    try:
        t_ref, y_ref, _, _ = check_samples(t_ref, y_ref)  # t_ref now starts at 0
    except ValueError as err:
        raise ValueError(f"trajectory_error: the reference trajectory: {err}") from None
    if y_ref.shape[1] != params.dof:
        raise ValueError(f"trajectory_error: y_ref has {y_ref.shape[1]} DOF columns, the DMP has {params.dof}")
    check_positive(dt, "trajectory_error: dt (s)")
    check_callable(fk, "trajectory_error: fk")
    t_gen, y_gen, _, _ = rollout(params, dt=dt, y0=y_ref[0])
    s = t_ref / t_ref[-1]
    at = np.minimum(s * params.tau, t_gen[-1])
    y_cmp = np.column_stack([np.interp(at, t_gen, y_gen[:, j]) for j in range(y_gen.shape[1])])
    err = float(np.linalg.norm(y_cmp - y_ref, axis=1).mean())
    err_c = None
    if fk is not None:
        p_cmp, p_ref = (_fk_points(fk, y, len(y_ref)) for y in (y_cmp, y_ref))
        if p_cmp.shape != p_ref.shape:
            raise ValueError(f"trajectory_error: fk gave arrays of shapes {p_cmp.shape} and {p_ref.shape}")
        err_c = float(np.linalg.norm(p_cmp - p_ref, axis=1).mean())
    return err, err_c


def _fk_points(fk, y, n) -> np.ndarray:
    points = check_array(fk(y), "trajectory_error: the output of fk")
    if points.ndim != 2 or points.shape[0] != n:
        raise ValueError(f"trajectory_error: fk must map (n, dof) to (n, k) with n = {n}, got shape {points.shape}")
    return points


def _n_basis_tuple(n_basis, where: str) -> tuple[int, ...]:
    if is_integer(n_basis) or isinstance(n_basis, (str, bytes)) or not hasattr(n_basis, "__iter__"):
        raise TypeError(f"{where}: n_basis must be a sequence of integers >= 2 (e.g. (10, 18, 27); for one N "
                        f"write ({n_basis!r},)), got {n_basis!r}")
    return tuple(check_n_basis(n, where=f"{where}: every n_basis") for n in n_basis)


def _check_tolerance(tolerance, where: str) -> float:
    try:
        return check_non_negative(tolerance, "tolerance")
    except ValueError:
        raise ValueError(f"{where}: tolerance must be finite and >= 0, got {tolerance!r}") from None


def leave_one_out(db: TrajectoryDatabase, *, method: str = "mpg", n_basis: Sequence[int] = (10, 18, 27),
                  config: DmpConfig = DmpConfig(), fk: Callable | None = None, dt: float = 0.002,
                  tolerance: float = 0.05, select_on: str = "dof", refit: bool = False,
                  progress: Callable[[str], None] | None = None, unit: str = "units of y",
                  unit_cartesian: str = "units of fk", **fit_kwargs) -> LooResult:
    """Leave-one-out cross-validation of ``method`` ("mpg" or "rtg") for each N in ``n_basis``.

    Args:
        db: at least 3 examples.
        fk: optional forward kinematics, (n, dof) -> (n, 3), for the Cartesian score.
        dt: Euler step of the rollouts.
        tolerance: relative tolerance of :func:`choose_n_basis`.
        select_on: "dof" or "cartesian" (needs ``fk``): which score picks N.
        refit: MPG only -- refit the GPR on the other examples explicitly (same hyperparameters)
            instead of the closed form; for verification.
        progress: optional callback receiving a line per N (scores with their units, time in s).
        unit, unit_cartesian: the units of y and of fk's output (e.g. "rad", "m"), printed with
            the scores (:meth:`LooResult.summary`, ``progress``).
        fit_kwargs: passed to :meth:`MPG.fit` / :meth:`RTG.fit` (e.g. ``influence_radius``).
    """
    if not isinstance(db, TrajectoryDatabase):
        raise TypeError(f"leave_one_out: db must be a TrajectoryDatabase, got {type(db).__name__}")
    check_choice(method, METHODS, "leave_one_out: method")
    check_choice(select_on, ("dof", "cartesian"), "leave_one_out: select_on")
    check_callable(fk, "leave_one_out: fk")
    check_callable(progress, "leave_one_out: progress")
    check_bool(refit, "leave_one_out: refit")
    if not isinstance(config, DmpConfig):
        raise ValueError(f"leave_one_out: config must be a DmpConfig, got {type(config).__name__}")
    for name, value in (("unit", unit), ("unit_cartesian", unit_cartesian)):
        if not isinstance(value, str):
            raise TypeError(f"leave_one_out: {name} must be a string, got {value!r}")
    if select_on == "cartesian" and fk is None:
        raise ValueError("leave_one_out: select_on='cartesian' needs a forward kinematics function fk")
    if refit and method != "mpg":
        raise ValueError("leave_one_out: refit=True is for method='mpg' only (RTG's leave-one-out is exact)")
    if len(db) < 3:
        raise ValueError(f"leave_one_out needs at least 3 examples, got {len(db)}")
    n_basis = _n_basis_tuple(n_basis, "leave_one_out")
    if not n_basis:
        raise ValueError("leave_one_out: n_basis is empty")
    _check_tolerance(tolerance, "leave_one_out")
    if not positive_finite(dt):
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
            line = f"  {method.upper()} N={n:3d}: score {errors[i].mean():.4g} {unit}"
            if errors_c is not None:
                line += f" (Cartesian {errors_c[i].mean():.4g} {unit_cartesian})"
            progress(line + f"  [{seconds[i]:.1f} s]")
    scores = errors.mean(axis=1)
    scores_c = None if errors_c is None else errors_c.mean(axis=1)
    chosen = choose_n_basis(n_basis, scores if select_on == "dof" else scores_c, tolerance=tolerance)
    return LooResult(method=method, n_basis=n_basis, errors=errors, scores=scores,
                     errors_cartesian=errors_c, scores_cartesian=scores_c, duration_errors=dur,
                     chosen_n_basis=chosen, tolerance=tolerance, selected_on=select_on, seconds=seconds,
                     unit=unit, unit_cartesian=unit_cartesian)
