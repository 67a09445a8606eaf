"""Section 3.1 of Forte et al. (2012): generalization of simulated reaches of the HOAP-3 arm.

a) 75 minimum-jerk Cartesian reaches from one start point to a 3 cm grid filling the box
   x in [0.10, 0.16], y in [-0.19, -0.07], z in [0.08, 0.20] m, through an IK rule to the four
   right-arm joints; the query is the end point (Fig. 1).
b) Goal error ||FK(g) - q|| of MPG (N = 18) on the 1 cm grid inside the box (1183 queries) and
   outside it, beside the GPR predictive std (Fig. 2; paper: 0.8 mm on average).
c) Trajectory error (Eq. 17) vs N at the 32 training-cell centres: MPG, RTG and the DMP fit of
   the true reach, in Cartesian and joint space (Fig. 3c, d). d) Query time vs N (Fig. 3b).
e) Leave-one-out scores vs N and the chosen N (Fig. 5). f) Goal-only baseline (Fig. 4).

Frame: in the CHEST frame C of :mod:`drake_dmp.robots` the paper's box is out of reach (its
near corner 0.128 m from the right shoulder, the elbow range keeps the hand >= 0.160 m away),
so the task frame R is C translated by ``p_CR`` = (0.09, 0, -0.14) m (p_C = p_R + p_CR): the box
lies in front of the shoulder at its height, the start (0.08, -0.13, 0.02) low in front of the
body. The IK takes, at every point, the solution locally closest to the rest posture
(50, -45, -60, -90) deg, so the joint goal is a smooth function of the query; every reach is
tracked from that rule's solution at the start. Durations T = 0.8 s + 3 s/m * distance at
500 Hz, so tau varies too. The kernel hyperparameters are estimated by marginal likelihood on
(tau, g) and shared by all DMP parameters (``gpr_hyperparams_from="goal"``); MPG.fit's default
"all" is reported beside it. Rollouts use Euler steps at the sample rate (the floor of the
DMP-fit curves, about 0.1 mm).

Layout: :mod:`.config`, :mod:`.demos` (reaches, database, models: :class:`Setup`),
:mod:`.metrics` (the numbers, with :mod:`drake_dmp.evaluation`), :mod:`.figures`, :mod:`.report`::

    result = sim_generalization.run(config, progress=print)      # ExperimentResult "3.1"
    sim_generalization.write_report(report, result)              # sections 3.1a .. 3.1f
"""

import dataclasses
import time
from pathlib import Path
from typing import Callable

import numpy as np

from drake_dmp.experiments import load_sized_config
from drake_dmp.experiments._results import ExperimentResult
from drake_dmp.experiments.sim_generalization.config import (
    EXPERIMENTS, JOINT_NAMES, METHODS, SimGeneralizationConfig)
from drake_dmp.experiments.sim_generalization.demos import Reach, Setup, prepare
from drake_dmp.experiments.sim_generalization import metrics as M
from drake_dmp.experiments.sim_generalization.report import RESULTS_KEYS, write_report
from drake_dmp.grids import lattice_counts

__all__ = ["SECTION", "SimGeneralizationConfig", "Setup", "Reach", "EXPERIMENTS", "METHODS", "JOINT_NAMES",
           "RESULTS_KEYS", "load_config", "prepare", "run", "write_report"]

#: The key of this experiment's result (``reproduce_paper.py --sections 3.1``).
SECTION = "3.1"
#: The default config file (``quick`` and ``full`` entries).
CONFIG_FILE = Path(__file__).resolve().parents[3] / "scenarios" / "configs" / "sim_generalization.yaml"


def load_config(path=None, *, full: bool = False) -> SimGeneralizationConfig:
    """The config from ``path`` (default :data:`CONFIG_FILE`; a missing default file gives the
    built-in defaults), its ``full`` or ``quick`` entry."""
    if path is None:
        return load_sized_config(SimGeneralizationConfig, CONFIG_FILE, full=full, required=False)
    return load_sized_config(SimGeneralizationConfig, path, full=full)


_STEPS = (("goal_error", "3.1b", M.goal_error), ("trajectory_error", "3.1c", M.trajectory_error_vs_n),
          ("query_time", "3.1d", M.query_time_vs_n), ("loo", "3.1e", M.loo_vs_n),
          ("goal_only", "3.1f", M.goal_only_baseline))


def run(config: SimGeneralizationConfig | None = None, *, progress: Callable[[str], None] | None = None,
        setup: Setup | None = None) -> ExperimentResult:
    """Runs a) and the steps of ``config.experiments``: the :class:`ExperimentResult` of
    :data:`SECTION`, ``numbers`` one entry per step (:data:`RESULTS_KEYS`) and ``seconds``,
    ``logs`` the figures' arrays. ``progress`` gets a line per step; ``setup`` reuses a
    :func:`prepare` result (then its config is the config), as the 3.1-drake run does."""
    config = setup.config if setup is not None else (config or SimGeneralizationConfig())
    config.validate()
    progress = progress or (lambda line: None)
    start = time.perf_counter()
    setup = setup or prepare(config, progress=progress)
    setup.progress = progress
    n_train = int(np.prod(lattice_counts(config.box_lo, config.box_hi, config.train_spacing)))
    n_test = int(np.prod(lattice_counts(config.box_lo, config.box_hi, config.test_spacing)))
    t0 = time.perf_counter()
    numbers, logs = {}, {}
    numbers["training"], part = M.training_set(setup)
    logs.update(part)
    progress(f"[3.1a] training set: {n_train} minimum-jerk reaches + {len(setup.test_reaches)} test reaches "
             f"through IK ... {time.perf_counter() - t0:.1f} s")
    texts = {"goal_error": f"goal error on {n_test} queries inside the box and outside",
             "trajectory_error": f"trajectory error vs N at {len(setup.test_reaches)} queries",
             "query_time": "query time vs N", "loo": "leave-one-out vs N", "goal_only": "goal-only baseline"}
    for name, tag, fn in _STEPS:
        if name not in config.experiments:
            continue
        if name in ("trajectory_error", "loo"):
            progress(f"[{tag}] {texts[name]}:")
        t0 = time.perf_counter()
        numbers[name], part = fn(setup)
        logs.update(part)
        progress(f"[{tag}] {texts[name]} ... {time.perf_counter() - t0:.1f} s")
    numbers["seconds"] = time.perf_counter() - start
    return ExperimentResult(section=SECTION, numbers=numbers, logs=logs, config=dataclasses.asdict(config))
