"""Section 3.3 of Forte et al. (2012): on-line switching between two movement primitives of a
7-joint arm pushed by a person, on our iiwa 14 model.

The experiment, as in the paper:

* Training (:mod:`.training`, :mod:`.scene`). 144 demonstrations of reaching for and grasping
  one object, 72 from its right side and 72 from its left, encoded as joint-space DMPs; one MPG
  per side whose queries are the Cartesian start points of the demonstrations. N by
  leave-one-out.
* Behaviour (:mod:`.loop`). The arm reaches with high joint stiffness. An observer estimates
  the external joint torques; above a threshold the stiffness switcher goes to low stiffness
  and the arm is pushed around. While it is (mode LOW) a new movement is generalized every
  0.03 s from the current end-effector position (the query) and the DMP is held at the
  measured configuration; when the push ends the newest movement starts from the current
  state. The side of the end effector relative to the object selects the primitive: pushed
  across, the other side's MPG is used and the arm reshapes its joint configuration. The
  gripper closes at the end of the reach.
* Scenarios, single-DMP baselines and randomized pushes, run as a batch of jobs
  (:func:`run_jobs`, :mod:`drake_dmp.batch`); their numbers (:mod:`.metrics`), figures
  (:mod:`.figures`, analogs of the paper's Figs. 14-17) and the report section "3.3"
  (:mod:`.report`).

Compute apart from report::

    result = run(config)              # ExperimentResult: numbers, logs, config; no report
    write_report(report, result)      # from the result only (also after load_result)
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable

from drake_dmp.experiments._results import ExperimentResult
from drake_dmp.experiments.iiwa_switching.config import (LEFT, RIGHT, SCENARIO_TITLES, SCENARIOS, SIDES,
                                                         VARIANTS, IiwaSwitchingConfig, RandomPushRanges,
                                                         config_from_dict, default_config_path, load_config,
                                                         side_sign)
from drake_dmp.experiments.iiwa_switching.loop import (SCENARIO_FUNCTIONS, ClosedLoop, RunResult, SampleTimer,
                                                       build_closed_loop, initial_tau, job_specs, random_run,
                                                       run_jobs, run_scenario, scenario_pushes, simulate)
from drake_dmp.experiments.iiwa_switching.metrics import (figure_logs, object_clearance, run_metrics, stats,
                                                          summarize)
from drake_dmp.experiments.iiwa_switching.report import write_report
from drake_dmp.experiments.iiwa_switching.scene import (PUSH_BODY, PUSH_POINT, SCENARIO_START_O, Demonstration,
                                                        Scene, database, make_push, scenario_start,
                                                        start_configuration)
from drake_dmp.experiments.iiwa_switching.training import Model, Training, hot_query_us, train

SECTION = "3.3"

__all__ = [
    "SECTION", "SIDES", "RIGHT", "LEFT", "SCENARIOS", "SCENARIO_TITLES", "VARIANTS", "RandomPushRanges",
    "IiwaSwitchingConfig", "config_from_dict", "default_config_path", "load_config", "side_sign",
    "PUSH_BODY", "PUSH_POINT", "SCENARIO_START_O", "Demonstration", "Scene", "database", "make_push",
    "scenario_start", "start_configuration", "Model", "Training", "train", "hot_query_us", "ClosedLoop", "RunResult",
    "SampleTimer", "build_closed_loop", "simulate", "scenario_pushes", "initial_tau", "run_scenario",
    "SCENARIO_FUNCTIONS", "random_run", "job_specs", "run_jobs", "run_metrics", "object_clearance", "stats",
    "summarize", "figure_logs", "run", "write_report",
]


def _finished_line(numbers: dict, batch) -> str:
    """The progress line after the closed loop: what ran and what it gave."""
    parts = []
    scen = numbers["scenarios"]
    if scen:
        grasped = [name for name, m in scen.items() if m["grasped"]]
        when = ", ".join(f"{n} at {scen[n]['t_grasp']:.2f} s" for n in grasped)
        parts.append(f"scenarios grasped {len(grasped)}/{len(scen)}" + (f" ({when})" if grasped else ""))
    baseline = sum(len(v) for v in numbers["baseline"].values())
    if baseline:
        parts.append(f"{baseline} baseline runs")
    b = numbers["batch"]
    if b["runs"]:
        parts.append(f"grasped {b['grasped']}/{b['runs']} random pushes")
    return f"[3.3] closed loop ... {batch.seconds:.1f} s; " + ("; ".join(parts) if parts else "no runs")


def run(config: IiwaSwitchingConfig | None = None, *, progress: Callable[[str], None] | None = None,
        training: Training | None = None, client=None) -> ExperimentResult:
    """Runs the Sec. 3.3 experiment: trains (unless ``training``, the result of :func:`train`
    for this config, is given), runs the scenarios, the single-DMP baselines and the random
    pushes (:func:`job_specs`) as a batch, and returns the numbers (the keys of
    ``summary.json["results"]["3.3"]``), the logs the figures are drawn from and the config.
    Never writes a report (:func:`write_report` does, from the result).

    ``progress`` gets one line per step (the batch draws its own progress bar on stderr);
    ``client``: a ``dask.distributed.Client`` to run the jobs on (None: ``config.processes``
    local processes)."""
    from drake_dmp.robots import default_iiwa_switcher_config

    config = config or IiwaSwitchingConfig()
    config.validate()
    progress = progress or (lambda line: None)
    start = time.perf_counter()
    load_before = os.getloadavg()
    if training is None:
        training = train(config, progress=progress)
    elif training.scene.config != config:
        raise ValueError("run: training was made with another config")
    specs = job_specs(config)
    where = "a dask cluster" if client is not None else f"{config.processes or 1} process(es)"
    progress(f"[3.3] {len(specs)} closed-loop runs ({len(specs) - config.batch_runs} scenario and "
             f"baseline runs, {config.batch_runs} random pushes) on {where}")
    batch = run_jobs(config, training.model, specs, client=client)
    if batch.failures:
        progress("[3.3] " + batch.error_summary())
    numbers, runs, randoms = summarize(training, specs, batch)
    numbers["machine_load"] = {"before": list(load_before), "after": list(os.getloadavg()),
                               "cpus": os.cpu_count()}
    numbers["query_loop_us"]["hot_loop_mpg_call"] = hot_query_us(
        training.model.mpgs[RIGHT], training.databases[RIGHT].queries)
    progress(_finished_line(numbers, batch))
    logs = figure_logs(training, runs, randoms, switcher=default_iiwa_switcher_config())
    numbers["seconds"] = time.perf_counter() - start
    return ExperimentResult(section=SECTION, numbers=numbers, logs=logs, config=dataclasses.asdict(config))
