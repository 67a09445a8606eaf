"""Section 3.3 of Forte et al. (2012) on our iiwa 14, as a physical task: an object on a table grasped from either
side by switching between two primitives (one MPG per side) while a person pushes the arm
(``builders.add_grasp_station`` + ``builders.add_switching_primitives``), against single-DMP and goal-only baselines
on the same pushes. Training (:mod:`.scene`, :mod:`.training`), the demonstrations' check (:mod:`.demo_check`), the
campaign (:mod:`.campaign`, :mod:`.loop`), numbers (:mod:`.metrics`), figures (:mod:`.figures`, :mod:`.render`),
the report (:mod:`.report`): ``result = run(config)`` computes; ``write_report(report, result)`` writes from the
result only."""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable

from drake_dmp.results import ExperimentResult
from drake_dmp.experiments.iiwa_switching.config import (FAMILIES, LEFT, RIGHT, VARIANTS, CampaignConfig,
                                                         IiwaSwitchingConfig, PushRanges, load_config, side_sign)
from drake_dmp.experiments.iiwa_switching.campaign import CampaignRun, campaign_specs, sample_run
from drake_dmp.experiments.iiwa_switching.loop import (SampleTimer, build_closed_loop, run_jobs, simulate,
                                                       station_config)
from drake_dmp.experiments.iiwa_switching.scene import Scene, make_push, start_configuration
from drake_dmp.experiments.iiwa_switching.training import Training, hot_query_us, train

SECTION = "3.3"

__all__ = ["SECTION", "RIGHT", "LEFT", "VARIANTS", "FAMILIES", "CampaignConfig", "PushRanges", "IiwaSwitchingConfig",
           "load_config", "side_sign", "Scene", "make_push", "start_configuration", "Training", "train",
           "SampleTimer", "build_closed_loop", "station_config", "simulate", "CampaignRun", "sample_run",
           "campaign_specs", "run_jobs", "run", "write_report"]


def write_report(report, result) -> None:
    """Adds section "3.3" from ``result`` alone (:func:`.report.write_report`)."""
    from drake_dmp.experiments.iiwa_switching.report import write_report as write

    write(report, result)
