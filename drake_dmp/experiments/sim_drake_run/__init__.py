"""Section 3.1 in Drake: the generalized reaches executed by the HOAP-3 arm model.

The numerical experiment of :mod:`drake_dmp.experiments.sim_generalization` evaluates the MPG
on rollouts of the generalized DMPs. Here a few of its test queries (cell centres of the
training grid, between the training points) run through the Drake diagram that
``builders.build_closed_loop`` builds from ``SimDrakeRunConfig.loop``::

    query (constant) -> SampledGprQuerySystem (30 Hz) -> DmpSystem -> VariableImpedanceController
                                                                          <-> MultibodyPlant (1 ms)

on the right arm of our HOAP-3 model (chest welded: the plant's world frame is the CHEST
frame C; the task frame R is C shifted by ``p_CR``, :class:`SimGeneralizationConfig`). The
arm and the DMP start at the training start configuration (the IK rule's solution at the
start point), ``builders.advance_until`` runs the diagram for tau + ``settle_time``, and the
loggers give the measured joints q, the DMP's desired joints q_d and the actuation. Reported
per query:

a) tracking: |q - q_d| (max and RMS per joint) and the hand's Cartesian tracking error
   |p(q) - p(q_d)|, the hand position p computed by the plant's forward kinematics of
   :data:`drake_dmp.robots.HOAP3_RIGHT_HAND_FRAME` in C and converted to R (checked against
   the numpy kinematics of the experiment);
b) the final hand position against the query, against the DMP's own final point p(q_d(T))
   and against the generalized goal p(g) (with the goal error |p(g) - query| of the MPG), and
   the hand path against the true minimum-jerk path at equal times;
c) the largest difference between the DmpSystem's desired trajectory and the core's
   :func:`drake_dmp.rollout` of the same parameters from the same start at the plant step:
   with the default ``loop.simulator`` the simulator (``builders.make_simulator``) takes fixed
   explicit-Euler steps of the plant's time step, the integrator of the rollout, so the
   difference is round-off;
d) the real-time factor (simulated time / wall time of ``AdvanceTo``; the build is excluded).

Meshcat. With ``meshcat`` on and a ``meshcat_dir`` given to :func:`run`, the same reaches are
simulated again in diagrams with ``builders.add_meshcat_replay`` (a ``MeshcatVisualizer``)
into one recording (reach k starts at a time offset, so they play one after the other), with
the targets (red spheres), the true minimum-jerk paths (blue) and the
measured hand paths (green) drawn in the scene and the training box outlined; the recording is
published and ``Meshcat.StaticHtml()`` is written to ``<meshcat_dir>/meshcat_sim_reaches.html``
(a self-contained page, linked from the report: give the report's directory). If Meshcat
cannot start (no local port), the replay is skipped with a note.

Layout: :mod:`.config` (``SimDrakeRunConfig``), :mod:`.loop` (one query through the diagram,
the replay), :mod:`.metrics` (the numbers, pure numpy), :mod:`.figures`, :mod:`.report`.
"""

import dataclasses
import time
from pathlib import Path
from typing import Callable

import numpy as np

from drake_dmp.experiments import load_sized_config
from drake_dmp.experiments import sim_generalization as sg
from drake_dmp.experiments._results import ExperimentResult
from drake_dmp.experiments.sim_generalization.metrics import spread
from drake_dmp.experiments.sim_generalization.report import _v
from drake_dmp.experiments.sim_drake_run import metrics
from drake_dmp.experiments.sim_drake_run.config import ROBOT, SimDrakeRunConfig
from drake_dmp.experiments.sim_drake_run.loop import QueryRun, record_replay, simulate_query
from drake_dmp.experiments.sim_drake_run.report import RESULTS_KEY, SECTION_KEY, write_report

__all__ = ["SECTION", "SECTION_KEY", "RESULTS_KEY", "ROBOT", "SimDrakeRunConfig", "QueryRun", "load_config",
           "config_dict", "choose_queries", "simulate_query", "record_replay", "run", "write_report"]

#: The key of this experiment's result (``reproduce_paper.py --sections 3.1-drake``); its report
#: section and ``summary.json`` entry are :data:`SECTION_KEY` / :data:`RESULTS_KEY`.
SECTION = "3.1-drake"
#: The default config file (a missing file gives the defaults).
CONFIG_FILE = Path(__file__).resolve().parents[3] / "scenarios" / "configs" / "sim_drake_run.yaml"


def load_config(path=None, *, full: bool = False) -> SimDrakeRunConfig:
    """The config from ``path`` (default :data:`CONFIG_FILE`; missing: the defaults), its
    ``full`` or ``quick`` entry when it has them."""
    if path is None:
        return load_sized_config(SimDrakeRunConfig, CONFIG_FILE, full=full, required=False)
    return load_sized_config(SimDrakeRunConfig, path, full=full)


def choose_queries(setup: sg.Setup, config: SimDrakeRunConfig) -> np.ndarray:
    """The queries (k, 3) in R: ``config.queries``, or ``n_queries`` spread cell centres."""
    if config.queries:
        return np.asarray(config.queries, dtype=float).reshape(-1, 3)
    return setup.test_queries[spread(setup.test_queries, int(config.n_queries))]


def config_dict(config: SimDrakeRunConfig) -> dict:
    """``config`` as plain data (the loop's pydrake ``SimulatorConfig`` by its fields)."""
    out = dataclasses.asdict(config)
    simulator = config.loop.simulator
    out["loop"]["simulator"] = {f.name: getattr(simulator, f.name) for f in type(simulator).__fields__}
    return out


def _logs(setup: sg.Setup, runs: list[QueryRun]) -> dict:
    logs = {"scene": {"start": setup.start, "box_lo": setup.box_lo, "box_hi": setup.box_hi, "p_CR": setup.p_CR}}
    for k, r in enumerate(runs):
        logs[f"query_{k}"] = {"query": r.query, "tau": np.array(r.params.tau), "t": r.t, "q": r.q,
                              "q_desired": r.q_desired, "p": r.p, "p_desired": r.p_desired, "p_true": r.p_true,
                              "actuation": r.actuation, "reach_t": r.reach.t, "reach_theta": r.reach.theta,
                              "reach_p": r.reach.p}
    return logs


def run(config: SimDrakeRunConfig | None = None, *, setup: sg.Setup,
        progress: Callable[[str], None] | None = None, meshcat_dir=None) -> ExperimentResult:
    """Runs the generalized reaches through the Drake diagram.

    Args:
        config: :class:`SimDrakeRunConfig` (None: the defaults).
        setup: the Sec. 3.1 :class:`sim_generalization.Setup` (``sim_generalization.prepare``),
            reused: its database and MPG cache.
        progress: receives one line per step.
        meshcat_dir: where the Meshcat page (``config.meshcat_file``) is written (the report's
            directory, which links it); None: no replay.

    Returns the :class:`ExperimentResult` of section :data:`SECTION`: the numbers of
    ``summary.json["results"]["sim_drake_run"]``, the logs of the figures (one group
    ``query_k`` per query and ``scene``) and the config.
    """
    if not isinstance(setup, sg.Setup):
        raise ValueError(f"sim_drake_run.run: setup must be a sim_generalization.Setup, got {type(setup).__name__}")
    config = config or SimDrakeRunConfig()
    config.validate()
    progress = progress or (lambda line: None)
    start = time.perf_counter()
    queries = choose_queries(setup, config)
    runs = []
    for k, query in enumerate(queries):
        r = simulate_query(setup, query, config=config)
        runs.append(r)
        nb = r.numbers
        progress(f"[sim_drake_run] query {k + 1}/{len(queries)} {_v(query, 3)}: tracking max "
                 f"{nb['hand_tracking_max_mm']:.2f} mm, final vs query {nb['final_error_vs_query_mm']:.2f} mm, "
                 f"vs DMP {nb['final_error_vs_dmp_final_mm']:.1e} mm, RTF {nb['realtime_factor']:.1f}")
    per = [r.numbers for r in runs]
    out = {
        "n_basis": int(config.n_basis),
        "n_queries": len(runs),
        "time_step_s": config.loop.time_step,
        "settle_time_s": config.settle_time,
        "sampled_query": config.loop.sampled_query,
        "feedforward_acceleration": config.loop.feedforward_acceleration,
        "gains": runs[0].gains,
        "queries": per,
        "summary": metrics.summary(per),
    }
    if not config.meshcat:
        out["meshcat"] = {"available": None, "file": None, "note": "Meshcat replay off (config.meshcat)."}
    elif meshcat_dir is None:
        out["meshcat"] = {"available": None, "file": None, "note": "no meshcat_dir given: no replay written."}
    else:
        out["meshcat"] = record_replay(setup, runs, config, Path(meshcat_dir) / config.meshcat_file,
                                       progress=progress)
    out["seconds"] = time.perf_counter() - start
    return ExperimentResult(section=SECTION, numbers=out, logs=_logs(setup, runs), config=config_dict(config))
