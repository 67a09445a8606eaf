"""Section 3.3 of Forte et al. (2012) on our iiwa 14, as a physical task: an object on a table grasped from either
side by switching between two primitives (one MPG per side) while a person pushes the arm (the station of a
scenario, :mod:`drake_dmp.station`, and the controller of :mod:`drake_dmp.controller`), against single-DMP and goal-only baselines
on the same pushes. Training (:mod:`.scene`, :mod:`.training`), the demonstrations' check (:mod:`.demo_check`), the
campaign (:mod:`.campaign`, :mod:`.loop`), numbers (:mod:`.metrics`), figures (:mod:`.figures`, :mod:`.render`),
the report (:mod:`.report`): ``result = run(config)`` computes; ``write_report(report, result)`` writes from the
result only."""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable

import numpy as np

from drake_dmp.results import ExperimentResult
from drake_dmp.experiments.iiwa_switching.config import (FAMILIES, LEFT, RIGHT, VARIANTS, CampaignConfig,
                                                         IiwaSwitchingConfig, PushRanges, load_config, side_sign)
from drake_dmp.experiments.iiwa_switching.campaign import CampaignRun, campaign_specs, sample_run
from drake_dmp.experiments.iiwa_switching.demo_check import check_demonstrations, replay_numbers
from drake_dmp.experiments.iiwa_switching.loop import SampleTimer, build_closed_loop, run_jobs, simulate
from drake_dmp.experiments.iiwa_switching.metrics import figure_logs, run_log_group, summarize
from drake_dmp.experiments.iiwa_switching.render import StationRenderer, key_moments
from drake_dmp.experiments.iiwa_switching.report import write_report as _write_report
from drake_dmp.experiments.iiwa_switching.scene import Scene, make_push, start_configuration
from drake_dmp.experiments.iiwa_switching.training import Training, hot_query_us, train

SECTION = "3.3"

__all__ = ["SECTION", "RIGHT", "LEFT", "VARIANTS", "FAMILIES", "CampaignConfig", "PushRanges", "IiwaSwitchingConfig",
           "load_config", "side_sign", "Scene", "make_push", "start_configuration", "Training", "train",
           "SampleTimer", "build_closed_loop", "simulate", "CampaignRun", "sample_run",
           "campaign_specs", "run_jobs", "run", "write_report"]


def write_report(report, result) -> None:
    """Adds section "3.3" from ``result`` alone (:func:`.report.write_report`)."""
    _write_report(report, result)


def _demo_replay_specs(config: IiwaSwitchingConfig) -> list:
    """``demo_replays`` demonstrations spread evenly over both sides (all of them when it is at least their count)."""
    per_side = int(np.prod(config.grid_shape))
    n = min(config.campaign.demo_replays, 2 * per_side)
    picks = np.unique(np.linspace(0, 2 * per_side - 1, n).round().astype(int)) if n else []
    return [{"kind": "demo_replay", "side": int(k // per_side), "index": int(k % per_side)} for k in picks]


def _finished_line(numbers: dict) -> str:
    """The progress line after the campaign: the cross-side success per variant."""
    parts = []
    for variant, entry in numbers["campaign"].items():
        parts.append(f"{variant} {entry['n_success']}/{entry['n_triggered']}")
    return (f"[3.3] campaign ... {numbers['campaign_seconds']:.1f} s; cross-side successes among triggered runs: "
            + ", ".join(parts))


def run(config: IiwaSwitchingConfig | None = None, *, progress: Callable[[str], None] | None = None,
        training: Training | None = None, client=None) -> ExperimentResult:
    """Trains (unless ``training``, :func:`train` of this config, is given), checks every demonstration against the
    station's geometry (:func:`.demo_check.check_demonstrations`), runs the demonstration replays and the campaign
    (:func:`campaign_specs`) as one batch (on ``client``, a dask Client, or ``config.processes`` processes), renders
    the figure runs' key moments and returns the numbers (``summary.json["results"]["3.3"]``), the figures' logs and
    the config; writes no report. ``progress`` gets one line per step."""
    config = config or IiwaSwitchingConfig()
    config.validate()
    progress = progress or (lambda line: None)
    start, load_before = time.perf_counter(), os.getloadavg()
    if training is None:
        training = train(config, progress=progress)
    elif training.scene.config != config:
        raise ValueError("run: training was made with another config")
    scene, switcher = training.scene, config.switcher
    t0 = time.perf_counter()
    check = check_demonstrations(scene, training.demos)
    progress(f"[3.3] demonstrations against the station's geometry: {check['n']} checked, "
             f"{check['touch_object_arm'] + check['touch_object_gripper']} touch the object, {check['straddle']} "
             f"straddle it at the end ... {time.perf_counter() - t0:.1f} s")
    replays = _demo_replay_specs(config)
    specs = campaign_specs(config)
    samples = {(s["family"], s["index"]): sample_run(scene, training.model, s["family"], s["index"], switcher=switcher)
               for s in specs}
    where = "a dask cluster" if client is not None else f"{config.processes or 1} process(es)"
    progress(f"[3.3] {len(replays)} demonstration replays and {len(specs)} campaign runs ({len(samples)} starts/pushes "
             f"x {len(config.campaign.variants)} variants) on {where}")
    batch = run_jobs(config, training.model, replays + specs, client=client, scenario=scene.scenario)
    if batch.failures:
        progress("[3.3] " + batch.error_summary())
    replay_results, campaign_results = list(batch)[:len(replays)], list(batch)[len(replays):]
    campaign_batch = _Subset(batch, campaign_results)
    numbers, records = summarize(training, {"geometry": check, "replays": replay_numbers(
        [r.value if r.ok else None for r in replay_results])}, specs, campaign_batch, samples)
    numbers["scene"] = scene.summary()
    numbers["machine_load"] = {"before": list(load_before), "after": list(os.getloadavg()), "cpus": os.cpu_count()}
    numbers["query_loop_us"]["hot_loop_mpg_call"] = hot_query_us(
        training.model.mpgs[RIGHT], training.databases[RIGHT].queries)
    progress(_finished_line(numbers))
    figure_runs = {spec["variant"]: result.value for spec, result in zip(specs, campaign_results)
                   if spec["keep_logs"] and result.ok}
    logs = figure_logs(training, figure_runs, records, switcher=switcher)
    t0 = time.perf_counter()
    _render_key_moments(scene.scenario, logs, figure_runs)
    numbers["render_seconds"] = time.perf_counter() - t0
    numbers["seconds"] = time.perf_counter() - start
    return ExperimentResult(section=SECTION, numbers=numbers, logs=logs, config=dataclasses.asdict(config))


class _Subset:
    """Part of a BatchResult (iterable of job results, with its seconds and processes)."""

    def __init__(self, batch, results):
        self._results, self.seconds, self.processes = results, batch.seconds, batch.processes

    def __iter__(self):
        return iter(self._results)


def _render_key_moments(scenario, logs: dict, figure_runs: dict) -> None:
    """Adds to each figure run's log group the camera images (``frames`` (k, h, w, 3)) at its key moments
    (:func:`.render.key_moments`: ``frame_labels``, ``frame_index``) and the states a replay needs."""
    if not figure_runs:
        return
    renderer = StationRenderer(scenario)
    for variant, run in figure_runs.items():
        group = logs[run_log_group(variant)]
        moments = key_moments(group)
        frames = []
        for _, k in moments:
            renderer.set_state(q_arm=group["q"][:, k], q_gripper=group["q_gripper"][:, k],
                               object_state=group["object_state"][:, k])
            frames.append(renderer.image())
        group["frames"] = np.stack(frames)
        group["frame_index"] = np.array([k for _, k in moments])
        group["frame_labels"] = np.array([label for label, _ in moments])
