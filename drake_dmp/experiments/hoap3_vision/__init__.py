"""Section 3.2 of Forte et al. (2012): vision-guided reaching and grasping with the HOAP-3 arm in
Drake (ObjectMotionSource -> NoisyVision -> GprQuerySystem -> DmpSystem -> impedance controller
-> MultibodyPlant). The paper: MPG trained on 140 demonstrations ~5 cm apart in 30 x 30 x 10 cm,
queried with stereo-vision estimates of the end points (1.8 cm systematic error, partly learned);
N = 27 by leave-one-out; goal error 7.3 mm. Here (CHEST frame C of :mod:`drake_dmp.robots`) the
workspace is scaled by 0.6 (our arm's reach), the demonstrations are synthetic (:mod:`.demos`),
the vision error a :class:`~drake_dmp.systems.vision.SystematicVisionError`. :data:`BEHAVIOURS`
(:mod:`.behaviours`): static and moving objects (Fig. 10), the accuracy map, walking towards an
object outside the workspace, the left arm from the mirrored database, vision faults, and all of it
again with a rendered stereo camera in the diagram ("camera", 3.2h: :mod:`.camera`, :mod:`.camera_loop`,
queries of the demonstrations from the camera, a rendered accuracy map, the measured systematic error). :mod:`.loop`
builds the diagrams with :mod:`drake_dmp.systems.builders`, :mod:`.metrics` computes numbers from
the logs, :mod:`.report` and :mod:`.figures` read only the result::

    result = hoap3_vision.run(config, progress=print)   # ExperimentResult, section "3.2"
    hoap3_vision.write_report(report, result)          # 3.2a .. 3.2h and the notes, from result only
"""

import dataclasses
import time
from typing import Callable

from drake_dmp.results import ExperimentResult
from drake_dmp.experiments.hoap3_vision.behaviours import (accuracy_map, left_arm, moving_object, static_object,
                                                           training_and_loo, vision_faults, walk_and_reach)
from drake_dmp.experiments.hoap3_vision.camera import camera_behaviour
from drake_dmp.experiments.hoap3_vision.config import (BEHAVIOURS, DEFAULT_CONFIG, HYPERPARAMS_FROM, FaultConfig,
                                                       Hoap3VisionConfig, SmoothnessLimits, WalkingConfig,
                                                       CameraConfig, config_from_dict, load_config)
from drake_dmp.experiments.hoap3_vision.demos import Demo, Setup, fk_left, fk_right, make_demonstrations, prepare
from drake_dmp.experiments.hoap3_vision.loop import ArmRun, WalkRun, simulate_arm, simulate_walking
from drake_dmp.experiments.hoap3_vision.metrics import reach_metrics
from drake_dmp.experiments.hoap3_vision.report import write_sections
from drake_dmp.robots import HOAP3_MIRROR as MIRROR

__all__ = ["SECTION", "BEHAVIOURS", "HYPERPARAMS_FROM", "DEFAULT_CONFIG", "Hoap3VisionConfig", "WalkingConfig",
           "FaultConfig", "SmoothnessLimits", "CameraConfig", "load_config", "config_from_dict", "Setup", "Demo",
           "prepare", "run", "write_report",
           "make_demonstrations", "training_and_loo", "static_object", "accuracy_map", "moving_object",
           "walk_and_reach", "left_arm", "vision_faults", "simulate_arm", "simulate_walking", "ArmRun", "WalkRun",
           "reach_metrics", "fk_right", "fk_left", "MIRROR", "camera_behaviour"]

#: The report key of this experiment (sections "3.2a" .. "3.2g", "3.2-notes").
SECTION = "3.2"

#: behaviour -> (report section, progress text, function(setup) -> (numbers, logs))
_STEPS = (("static", "3.2b", "static object", static_object),
          ("accuracy", "3.2c", "accuracy map", accuracy_map),
          ("moving", "3.2d", "moving object", moving_object),
          ("walking", "3.2e", "walking towards an object outside the workspace", walk_and_reach),
          ("left_arm", "3.2f", "left arm from the right arm's database", left_arm),
          ("faults", "3.2g", "vision faults", vision_faults),
          ("camera", "3.2h", "rendered stereo camera", lambda setup: camera_behaviour(setup, progress=setup.progress)))


def run(config: Hoap3VisionConfig | None = None, *, progress: Callable[[str], None] | None = None) -> ExperimentResult:
    """Runs the demonstrations and leave-one-out (``numbers["training"]``), then the behaviours
    of ``config.behaviours`` (``numbers[<behaviour>]``; ``numbers["seconds"]`` the total time);
    ``logs`` holds their log groups (:mod:`.behaviours`). ``progress`` gets one line per step."""
    config = config or Hoap3VisionConfig()
    config.validate()
    progress = progress or (lambda line: None)
    start = t0 = time.perf_counter()
    setup = prepare(config, progress=progress)
    progress(f"[3.2a] {len(setup.demos)} demonstrations through IK, vision-estimated queries, hyperparameters ... "
             f"{time.perf_counter() - t0:.1f} s")
    t0 = time.perf_counter()
    numbers, logs = {}, {}
    numbers["training"], more = training_and_loo(setup)
    logs.update(more)
    progress(f"[3.2a] leave-one-out over N = {list(config.loo_n_basis)}: chosen N = {setup.chosen_n_basis()} ... "
             f"{time.perf_counter() - t0:.1f} s")
    for name, tag, text, behaviour in _STEPS:
        if name not in config.behaviours:
            continue
        t0 = time.perf_counter()
        numbers[name], more = behaviour(setup)
        logs.update(more)
        progress(f"[{tag}] {text} ... {time.perf_counter() - t0:.1f} s")
    if "moving" in logs and "faults_reference" in logs:  # the same run: saved once
        del logs["faults_reference"]
    numbers["seconds"] = time.perf_counter() - start
    return ExperimentResult(section=SECTION, numbers=numbers, logs=logs, config=dataclasses.asdict(config))


def write_report(report, result: ExperimentResult) -> None:
    """Adds sections 3.2a .. 3.2h and the notes from ``result`` only (:func:`run` or ``load_result``)."""
    if result.section != SECTION:
        raise ValueError(f"hoap3_vision.write_report: result of section {result.section!r}, expected {SECTION!r}")
    write_sections(report, result)
