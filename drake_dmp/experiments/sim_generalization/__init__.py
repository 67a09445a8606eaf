"""Section 3.1 of Forte et al. (2012): generalization of simulated reaches of the HOAP-3 arm.

a) 75 minimum-jerk reaches from one start to a 3 cm grid filling the paper's box, through an IK
rule (the solution locally closest to a rest posture) to the four right-arm joints; the query is
the end point, T = 0.8 s + 3 s/m * distance at 500 Hz (Fig. 1). b) MPG goal error ||FK(g) - q||
on the 1 cm grid in and around the box (Fig. 2). c) Trajectory error (Eq. 17) vs N at the
training-cell centres: MPG, RTG, the DMP fit of the true reach (Fig. 3). d) Query time vs N.
e) Leave-one-out vs N (Fig. 5). f) The goal-only baseline (Fig. 4). The paper's box is out of
reach in our CHEST frame C, so the task frame R is C shifted by ``p_CR``; the kernel
hyperparameters are by default estimated on (tau, g) and shared by all DMP parameters. The
report (:mod:`.report`) says why, and where the numbers differ from the paper's.

:mod:`.config`, :mod:`.demos` (reaches, database, models: :class:`Setup`), :mod:`.metrics` (with
:mod:`drake_dmp.evaluation`), :mod:`.figures`, :mod:`.report`::

    result = sim_generalization.run(config, progress=print)      # ExperimentResult "3.1"
    sim_generalization.write_report(report, result)              # sections 3.1a .. 3.1f
"""

import dataclasses
import time
from typing import Callable

from drake_dmp import resources
from drake_dmp.experiments import load_sized_config
from drake_dmp.results import ExperimentResult
from drake_dmp.experiments.sim_generalization import metrics as M
from drake_dmp.experiments.sim_generalization.config import (
    EXPERIMENTS,
    JOINT_NAMES,
    METHODS,
    SimGeneralizationConfig,
)
from drake_dmp.experiments.sim_generalization.demos import Reach, Setup, prepare
from drake_dmp.experiments.sim_generalization.report import RESULTS_KEYS, write_report
from drake_dmp.grids import grid_points

__all__ = ["SECTION", "SimGeneralizationConfig", "Setup", "Reach", "EXPERIMENTS", "METHODS", "JOINT_NAMES",
           "RESULTS_KEYS", "load_config", "prepare", "run", "write_report"]

#: The key of this experiment's result (``reproduce_paper.py --sections 3.1``).
SECTION = "3.1"
#: The default config file (``quick`` and ``full`` entries).
CONFIG_FILE = resources.config_path("sim_generalization")


def load_config(path=None, *, full: bool = False) -> SimGeneralizationConfig:
    """The ``full`` or ``quick`` config of ``path`` (default :data:`CONFIG_FILE`, the shipped one)."""
    return load_sized_config(SimGeneralizationConfig, path or CONFIG_FILE, full=full, required=True)


_STEPS = (("3.1b", "goal_error", M.goal_error), ("3.1c", "trajectory_error", M.trajectory_error_vs_n),
          ("3.1d", "query_time", M.query_time_vs_n), ("3.1e", "loo", M.loo_vs_n),
          ("3.1f", "goal_only", M.goal_only_baseline))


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
    n_test = len(grid_points(config.box_lo, config.box_hi, config.test_spacing))
    texts = {"training": f"training set: {len(setup.train_reaches)} minimum-jerk reaches + {len(setup.test_reaches)} "
             "test reaches through IK", "goal_error": f"goal error on {n_test} queries inside the box and outside",
             "trajectory_error": f"trajectory error vs N at {len(setup.test_reaches)} queries",
             "query_time": "query time vs N", "loo": "leave-one-out vs N", "goal_only": "goal-only baseline"}
    numbers, logs = {}, {}
    for tag, name, step in (("3.1a", "training", M.training_set),) + _STEPS:
        if name in config.experiments or name == "training":
            if name in ("trajectory_error", "loo"):
                progress(f"[{tag}] {texts[name]}:")
            t0 = time.perf_counter()
            numbers[name], part = step(setup)
            logs.update(part)
            progress(f"[{tag}] {texts[name]} ... {time.perf_counter() - t0:.1f} s")
    numbers["seconds"] = time.perf_counter() - start
    return ExperimentResult(section=SECTION, numbers=numbers, logs=logs, config=dataclasses.asdict(config))
