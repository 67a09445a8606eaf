"""Section 3.3 of Forte et al. (2012) on our iiwa 14: on-line switching between two primitives (one MPG per
side of an object) of an arm pushed by a person (``builders.add_switching_primitives``). Training (:mod:`.scene`,
:mod:`.training`), runs (:mod:`.loop`), numbers (:mod:`.metrics`), Figs. 14-17 (:mod:`.figures`), the report
(:mod:`.report`): ``result = run(config)`` computes; ``write_report(report, result)`` writes from the result only."""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable

from drake_dmp.results import ExperimentResult
from drake_dmp.experiments.iiwa_switching.config import (LEFT, RIGHT, SCENARIOS, IiwaSwitchingConfig, ScenarioPush,
                                                         load_config, side_sign)
from drake_dmp.experiments.iiwa_switching.loop import (SampleTimer, build_closed_loop, job_specs, random_run, run_jobs,
                                                       run_scenario, simulate)
from drake_dmp.experiments.iiwa_switching.metrics import figure_logs, summarize
from drake_dmp.experiments.iiwa_switching.report import write_report
from drake_dmp.experiments.iiwa_switching.scene import Scene, make_push, scenario_start, start_configuration
from drake_dmp.experiments.iiwa_switching.training import Training, hot_query_us, train

SECTION = "3.3"

__all__ = ["SECTION", "RIGHT", "LEFT", "SCENARIOS", "IiwaSwitchingConfig", "ScenarioPush", "load_config", "side_sign",
           "Scene", "make_push", "scenario_start", "start_configuration", "Training", "train", "SampleTimer",
           "build_closed_loop", "simulate", "run_scenario", "random_run", "job_specs", "run_jobs", "run",
           "write_report"]


def _finished_line(numbers: dict, batch) -> str:
    """The progress line after the closed loop: what ran and what it gave."""
    parts, scen, b = [], numbers["scenarios"], numbers["batch"]
    if scen:
        grasped = [name for name, m in scen.items() if m["grasped"]]
        when = ", ".join(f"{n} at {scen[n]['t_grasp']:.2f} s" for n in grasped)
        parts.append(f"scenarios grasped {len(grasped)}/{len(scen)}" + (f" ({when})" if grasped else ""))
    baseline = sum(len(v) for v in numbers["baseline"].values())
    if baseline:
        parts.append(f"{baseline} baseline runs")
    if b["runs"]:
        parts.append(f"grasped {b['grasped']}/{b['runs']} random pushes")
    return f"[3.3] closed loop ... {batch.seconds:.1f} s; " + ("; ".join(parts) if parts else "no runs")


def run(config: IiwaSwitchingConfig | None = None, *, progress: Callable[[str], None] | None = None,
        training: Training | None = None, client=None) -> ExperimentResult:
    """Trains (unless ``training``, :func:`train` of this config, is given), runs :func:`job_specs` as a batch (on
    ``client``, a dask Client, or ``config.processes`` processes) and returns the numbers (``summary.json["results"]
    ["3.3"]``), the figures' logs and the config; writes no report. ``progress`` gets one line per step."""
    from drake_dmp.robots import default_iiwa_switcher_config

    config = config or IiwaSwitchingConfig()
    config.validate()
    progress = progress or (lambda line: None)
    start, load_before = time.perf_counter(), os.getloadavg()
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
