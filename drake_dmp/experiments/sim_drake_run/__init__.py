"""Section 3.1 in Drake: the generalized 3.1 reaches run by the HOAP-3 arm model.

Cell-centre test queries of :mod:`drake_dmp.experiments.sim_generalization` go through
``builders.build_closed_loop(SimDrakeRunConfig.loop)`` (query -> SampledGprQuerySystem -> DmpSystem
-> impedance controller <-> MultibodyPlant) from the training start for tau + ``settle_time``; with
``meshcat`` they run again into one Meshcat recording written as a page. :mod:`.loop` runs,
:mod:`.metrics` measures, :mod:`.report` and :mod:`.figures` write; the section says what.
"""

import dataclasses
import time
from pathlib import Path
from typing import Callable

import numpy as np

from drake_dmp import resources
from drake_dmp.evaluation import farthest_point_subset
from drake_dmp.experiments import load_sized_config
from drake_dmp.experiments import sim_generalization as sg
from drake_dmp.results import ExperimentResult
from drake_dmp.experiments.sim_drake_run import metrics
from drake_dmp.experiments.sim_drake_run.config import ROBOT, SimDrakeRunConfig
from drake_dmp.experiments.sim_drake_run.figures import vector_text
from drake_dmp.experiments.sim_drake_run.loop import QueryRun, record_replay, simulate_query
from drake_dmp.experiments.sim_drake_run.report import RESULTS_KEY, SECTION_KEY, write_report

__all__ = ["SECTION", "SECTION_KEY", "RESULTS_KEY", "ROBOT", "SimDrakeRunConfig", "QueryRun", "load_config",
           "config_dict", "choose_queries", "simulate_query", "record_replay", "run", "write_report"]

#: The key of this experiment's result (``reproduce_paper.py --sections 3.1-drake``).
SECTION = "3.1-drake"
#: The default config file (a missing file gives the defaults).
CONFIG_FILE = resources.config_path("sim_drake_run")


def load_config(path=None, *, full: bool = False) -> SimDrakeRunConfig:
    """The ``full`` or ``quick`` config of ``path`` (default :data:`CONFIG_FILE`, the shipped one)."""
    return load_sized_config(SimDrakeRunConfig, path or CONFIG_FILE, full=full, required=True)


def choose_queries(setup: sg.Setup, config: SimDrakeRunConfig) -> np.ndarray:
    """The queries (k, 3) in R: ``config.queries``, or ``n_queries`` spread cell centres."""
    return (np.asarray(config.queries, dtype=float).reshape(-1, 3) if config.queries else
            setup.test_queries[farthest_point_subset(setup.test_queries, k=int(config.n_queries))])


def config_dict(config: SimDrakeRunConfig) -> dict:
    """``config`` as plain data (the loop's pydrake ``SimulatorConfig`` by its fields)."""
    out, simulator = dataclasses.asdict(config), config.loop.simulator
    out["loop"]["simulator"] = {f.name: getattr(simulator, f.name) for f in type(simulator).__fields__}
    return out


def run(config: SimDrakeRunConfig | None = None, *, setup: sg.Setup,
        progress: Callable[[str], None] | None = None, meshcat_dir=None) -> ExperimentResult:
    """Runs the reaches of ``setup`` (``sim_generalization.prepare``: its database and MPG cache)
    through the diagram; ``progress`` gets a line per query; ``meshcat_dir``: where the Meshcat page
    goes (the report's directory; None: no replay). The :class:`ExperimentResult` of :data:`SECTION`
    has one log group ``query_k`` per query and ``scene``."""
    if not isinstance(setup, sg.Setup):
        raise ValueError(f"sim_drake_run.run: setup must be a sim_generalization.Setup, got {type(setup).__name__}")
    config = config or SimDrakeRunConfig()
    config.validate()
    progress = progress or (lambda line: None)
    start, queries, runs = time.perf_counter(), choose_queries(setup, config), []
    for k, query in enumerate(queries):
        runs.append(simulate_query(setup, query, config=config))
        nb = runs[-1].numbers
        progress(f"[sim_drake_run] query {k + 1}/{len(queries)} {vector_text(query)}: tracking max "
                 f"{nb['hand_tracking_max_mm']:.2f} mm, final vs query {nb['final_error_vs_query_mm']:.2f} mm, "
                 f"vs DMP {nb['final_error_vs_dmp_final_mm']:.1e} mm, RTF {nb['realtime_factor']:.1f}")
    per = [r.numbers for r in runs]
    out = {"n_basis": int(config.n_basis), "n_queries": len(runs), "time_step_s": config.loop.time_step,
           "settle_time_s": config.settle_time, "sampled_query": config.loop.sampled_query,
           "feedforward_acceleration": config.loop.feedforward_acceleration, "gains": runs[0].gains,
           "queries": per, "summary": metrics.summary(per),
           "meshcat": record_replay(setup, runs, config, Path(meshcat_dir) / config.meshcat_file, progress=progress)
           if config.meshcat and meshcat_dir is not None else {"available": None, "file": None, "note": (
               "no meshcat_dir given: no replay written." if config.meshcat else "Meshcat replay off (config.meshcat).")}}
    out["seconds"] = time.perf_counter() - start
    logs = {"scene": {"start": setup.start, "box_lo": setup.box_lo, "box_hi": setup.box_hi, "p_CR": setup.p_CR}}
    for k, r in enumerate(runs):
        arrays = {n: v for n, v in r._asdict().items() if n in ("query", "t", "q", "q_desired", "p", "p_desired",
                                                                 "p_true", "actuation")}
        logs[f"query_{k}"] = {**arrays, "tau": np.array(r.params.tau), "reach_t": r.reach.t,
                              "reach_theta": r.reach.theta, "reach_p": r.reach.p}
    return ExperimentResult(section=SECTION, numbers=out, logs=logs, config=config_dict(config))
