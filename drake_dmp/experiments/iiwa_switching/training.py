"""Training of Sec. 3.3: the demonstrations, N by leave-one-out, one MPG per side; GPR hyperparameters from the
likelihood of each side's (tau, y0) (``mpg.hyperparams_from_outputs``), LOO also with all parameters'."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drake_dmp.analysis import call_times_ns
from drake_dmp.experiments.iiwa_switching.config import LEFT, RIGHT, IiwaSwitchingConfig
from drake_dmp.experiments.iiwa_switching.scene import Scene, database
from drake_dmp.loo import choose_n_basis, leave_one_out
from drake_dmp.mpg import MPG, hyperparams_from_outputs

__all__ = ["Model", "Training", "train", "hot_query_us"]


@dataclass
class Model:
    """One MPG per side (same N), the boxes the queries are clamped to, the demonstrated paths."""

    mpgs: list
    query_bounds: list
    demo_paths: list


@dataclass
class Training:
    """Everything learned from the demonstrations."""

    scene: Scene
    demos: list
    databases: list
    hyperparams: list
    loo: list
    n_basis: int
    model: Model
    loo_all_parameter_ml: list
    seconds: dict


def train(config: IiwaSwitchingConfig, *, progress: Callable[[str], None] | None = None, scenario=None) -> Training:
    """Synthesizes the demonstrations, chooses N by leave-one-out and fits one MPG per side; ``scenario``: the
    station (default ``config.scenario``)."""
    config.validate()
    progress = progress or (lambda line: None)
    seconds, t0 = {}, time.perf_counter()
    scene = Scene(config, scenario=scenario)
    demos = [scene.demonstrations(side) for side in (RIGHT, LEFT)]
    databases = [database(d) for d in demos]
    seconds["demonstrations"] = time.perf_counter() - t0
    progress(f"[3.3] demonstrations: {sum(len(d) for d in demos)} ({len(demos[0])} per side) ... "
             f"{seconds['demonstrations']:.1f} s")
    t0 = time.perf_counter()
    # (tau, y0): the parts of the DMP that are smooth functions of the query; the goal (the
    # grasp posture) is the same in every example of a side.
    hyperparams = [hyperparams_from_outputs(db, outputs=("tau", "start"), n_restarts=config.gpr_restarts,
                                            seed=config.seed) for db in databases]
    loo = [leave_one_out(db, method="mpg", n_basis=config.n_basis, fk=scene.kin.fk, select_on="cartesian",
                         tolerance=config.loo_tolerance, hyperparams=hp) for db, hp in zip(databases, hyperparams)]
    mean_scores = np.mean([r.scores_cartesian for r in loo], axis=0)
    n_basis = choose_n_basis(config.n_basis, mean_scores, tolerance=config.loo_tolerance)
    # The same N with the hyperparameters of the likelihood over all DMP parameters.
    loo_all = [leave_one_out(db, method="mpg", n_basis=[n_basis], fk=scene.kin.fk, select_on="cartesian",
                             n_restarts=config.gpr_restarts, seed=config.seed) for db in databases]
    seconds["leave_one_out"] = time.perf_counter() - t0
    progress(f"[3.3] leave-one-out over N = {list(config.n_basis)}: chosen N = {n_basis} "
             f"(Cartesian scores {', '.join(f'{1e3 * s:.2f}' for s in mean_scores)} mm) ... "
             f"{seconds['leave_one_out']:.1f} s")
    t0 = time.perf_counter()
    model = Model(mpgs=[MPG.fit(db, n_basis=n_basis, hyperparams=hp) for db, hp in zip(databases, hyperparams)],
                  query_bounds=[(lo - config.query_margin, hi + config.query_margin) for lo, hi in scene.regions],
                  demo_paths=[np.vstack([scene.kin.fk(d.q[::10]) for d in side]) for side in demos])
    seconds["fit"] = time.perf_counter() - t0
    return Training(scene=scene, demos=demos, databases=databases, hyperparams=hyperparams, loo=loo,
                    n_basis=n_basis, model=model, loo_all_parameter_ml=loo_all, seconds=seconds)


def hot_query_us(mpg, queries, *, repeats: int = 2000) -> dict:
    """``mpg.query_vector_with_variance`` (the loop's call) timed in a tight loop near the queries, us."""
    queries, rng = np.asarray(queries, dtype=float), np.random.default_rng(0)
    Q = queries[rng.integers(0, len(queries), repeats)] + rng.normal(0.0, 0.02, (repeats, 3))
    ns = call_times_ns(mpg.query_vector_with_variance, Q, warmup=50)
    return {"median": float(np.median(ns) / 1e3), "p99": float(np.percentile(ns, 99) / 1e3)}
