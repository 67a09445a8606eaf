"""Section 3.2 of Forte et al. (2012): vision-guided reaching and grasping with the HOAP-3 arm,
as Drake diagrams: NoisyVision -> GprQuerySystem -> DmpSystem -> impedance controller ->
MultibodyPlant (HOAP-3), logged with Drake's loggers.

The paper trains MPG on 140 kinesthetic demonstrations whose end points lie about 5 cm apart
in a 30 x 30 x 10 cm workspace; the queries are the end points as estimated by active stereo
vision (systematic error 1.8 cm on average), so that the GPR learns part of the systematic
error, because the same vision estimates the query online. N = 27 was chosen by
leave-one-out; the goal error on a 1 cm grid was 7.3 mm on average. The robot reaches static
and moving objects, walks towards objects outside the workspace, and uses the right arm's
database for the left arm by changing the signs of all joints.

Frame. Everything is in the CHEST frame C of :mod:`drake_dmp.robots` (x forward, y left, z up,
right shoulder at (0, -0.111, 0)); the arm-only plants weld the chest to the world, so there
world = C; on the walking robot vision reports the object in C.

Workspace (why it is smaller than the paper's). The hand of our HOAP-3 (upper arm 0.111 m,
forearm 0.171 m, elbow -115 .. 1 deg) lies in a spherical shell 0.160 .. 0.282 m around the
shoulder. A 30 x 30 x 10 cm box does not fit in any shell of thickness 0.122 m: a plate
a x a x b at distance h from the shoulder needs h >= 0.160 and
sqrt((h + b)^2 + a^2 / 2) <= 0.282, i.e. h <= 0.086 for a = 0.30, b = 0.10. So the paper's
geometry is scaled by 0.6: an 18 x 18 x 6 cm box (the 6 cm along the reach direction x: the
thin side must face the shoulder), x in [0.175, 0.235], y in [-0.22, -0.04], z in [-0.09, 0.09] m,
in front of the right shoulder, 0.175 .. 0.274 m from it, with the joints at least 5 deg
inside their ranges; and the paper's lattice 7 x 7 x 3 at 5 cm (147 nodes) becomes 3 x 7 x 7
at 3 cm, of which 140 are demonstrated (7 nodes, chosen by the seed, are left out, as if those
demonstrations had failed). The vision error (1.8 cm, the paper's number) is not scaled.

Demonstrations (:func:`~.demos.make_demonstrations`, seeded). No robot to guide, so kinesthetic-like
reaches are synthesized: from a common start (the hand low in front of the body, at the same
start posture every time) to the object at a lattice node jittered by up to
``end_point_jitter`` per axis. The hand path is the minimum-jerk straight line of duration
T = (duration_offset + duration_per_metre * distance) (1 + duration_jitter * U(-1, 1)), plus

* a systematic arc of height ``arc_fraction`` * distance, away from the shoulder (the
  "swing" a joint-space movement gives the hand, the same rule for every reach, so
  learnable);
* smooth random deviations: sum_k a_k sin(k pi s) / k for k = 1..``deviation_modes`` in the
  two directions perpendicular to the reach and ``along_fraction`` * distance * the same kind
  of sum along it (an asymmetric speed profile), with s the minimum-jerk progress, so the
  deviations vanish with their first two derivatives at both ends; the perpendicular part is
  scaled so that its largest excursion is at most ``deviation_fraction`` * distance;

then converted to the four joints by one consistent IK (:func:`drake_dmp.kinematics.
hoap3_track_path`: damped least squares, the solution locally closest to the rest posture
``rest_posture_deg``, tracked from the start configuration; the same rule as Sec. 3.1),
sampled at ``sample_rate``, with white "encoder" noise of ``joint_noise_std`` rad on every
measured joint. The velocities and accelerations for the DMP fit are estimated from the noisy
joints by a Savitzky-Golay filter (``derivative_window``, ``derivative_polyorder``), as one
would for recorded data. A reach whose IK leaves the joint ranges is drawn again (counted).

Queries "as vision would see them": q_i = p_i + e(p_i) + noise, with e the
:class:`~drake_dmp.systems.vision.SystematicVisionError` of :attr:`Hoap3VisionConfig.vision`
calibrated over the training box (mean |e| = 1.8 cm there) and one frame of its white noise
(seeded). A second database holds the same demonstrations with the true end points as
queries (the "systematic error not learned" baseline).

Behaviours (:data:`BEHAVIOURS`; each a function of :mod:`.behaviours` returning its numbers and
log groups; :mod:`.report` and :mod:`.figures` write the sections from those only):

* ``static``: a static object anywhere in the workspace; closed loop with vision; the hand
  path beside the nearest demonstrations.
* ``accuracy``: the accuracy map ||FK(g(q)) - p|| on a 1 cm grid, with the systematic error
  learned (MPG trained and queried with vision estimates) and not learned (trained on the
  true end points, queried with vision estimates), beside the vision error itself.
* ``moving``: the object moves during the reach; vision re-estimates it at 30 Hz; the GPR's
  goal changes under the running DMP, smoothed by the DMP's goal filter (paper's Fig. 10).
* ``walking``: the object is outside the workspace; the full HOAP-3 (base joints x, y, yaw)
  walks with a scripted stepping pattern until the object is inside, then reaches
  (:mod:`drake_dmp.systems.supervision`).
* ``left_arm``: the right arm's database with all joint signs changed (and the queries
  mirrored, y -> -y) drives the left arm to a mirrored target.
* ``faults``: dropped frames (a burst and random ones) and outlier frames during the moving
  reach; NoisyVision holds the last valid estimate and gates outliers.

Two choices that differ from Sec. 3.1, both measured in the report: the shared kernel's
hyperparameters are estimated on the joint goals only (the random scatter of the demonstrated
durations would otherwise be taken for noise and over-smooth the goals), and besides the goal
filter the closed loops can low-pass the query (``query_filter_time_constant``): in this DMP the
weights encode -alpha_z beta_z (g - y0) at the start, so filtering g alone, while the GPR
changes the weights with every frame, bends the start of the reach; filtering the query keeps
all parameters consistent. The defaults keep the query equal to the vision estimate (with a
0.1 s goal filter); the static and moving behaviours report all three.
Layout: :mod:`.config` (the dataclasses and YAML), :mod:`.demos` (demonstrations, databases,
MPGs: :class:`Setup`), :mod:`.loop` (the Drake diagrams, by :mod:`drake_dmp.systems.builders`
calls), :mod:`.metrics` (numbers from logs, pure numpy), :mod:`.behaviours`, :mod:`.figures`,
:mod:`.report`. The contract (:mod:`drake_dmp.experiments._results`)::

    result = hoap3_vision.run(config, progress=print)   # ExperimentResult, section "3.2"
    hoap3_vision.write_report(report, result)          # 3.2a .. 3.2g and the notes, from result only
"""

import dataclasses
import time
from typing import Callable

from drake_dmp.experiments._results import ExperimentResult
from drake_dmp.experiments.hoap3_vision.behaviours import (accuracy_map, left_arm, moving_object, static_object,
                                                           training_and_loo, vision_faults, walk_and_reach)
from drake_dmp.experiments.hoap3_vision.config import (BEHAVIOURS, DEFAULT_CONFIG, HYPERPARAMS_FROM, FaultConfig,
                                                       Hoap3VisionConfig, WalkingConfig, config_from_dict,
                                                       load_config)
from drake_dmp.experiments.hoap3_vision.demos import Demo, Setup, fk_left, fk_right, make_demonstrations, prepare
from drake_dmp.experiments.hoap3_vision.loop import ArmRun, WalkRun, simulate_arm, simulate_walking
from drake_dmp.experiments.hoap3_vision.metrics import reach_metrics
from drake_dmp.robots import HOAP3_MIRROR as MIRROR

__all__ = ["SECTION", "BEHAVIOURS", "HYPERPARAMS_FROM", "DEFAULT_CONFIG", "Hoap3VisionConfig", "WalkingConfig",
           "FaultConfig", "load_config", "config_from_dict", "Setup", "Demo", "prepare", "run", "write_report",
           "make_demonstrations", "training_and_loo", "static_object", "accuracy_map", "moving_object",
           "walk_and_reach", "left_arm", "vision_faults", "simulate_arm", "simulate_walking", "ArmRun", "WalkRun",
           "reach_metrics", "fk_right", "fk_left", "MIRROR"]

#: The report key of this experiment (sections "3.2a" .. "3.2g", "3.2-notes").
SECTION = "3.2"

#: behaviour -> (report section, progress text, function(setup) -> (numbers, logs))
_STEPS = (("static", "3.2b", "static object", static_object),
          ("accuracy", "3.2c", "accuracy map", accuracy_map),
          ("moving", "3.2d", "moving object", moving_object),
          ("walking", "3.2e", "walking towards an object outside the workspace", walk_and_reach),
          ("left_arm", "3.2f", "left arm from the right arm's database", left_arm),
          ("faults", "3.2g", "vision faults", vision_faults))


def run(config: Hoap3VisionConfig | None = None, *, progress: Callable[[str], None] | None = None) -> ExperimentResult:
    """Runs the Sec. 3.2 behaviours selected by ``config.behaviours``; never touches a report.

    Always builds the demonstrations and runs leave-one-out (``numbers["training"]``, section
    3.2a), then each behaviour (``numbers["static"]``, ... as :data:`BEHAVIOURS`); ``numbers
    ["seconds"]`` is the total run time. ``logs`` holds the closed-loop logs (groups
    ``static``, ``moving`` (+ ``moving_no_filter``, ``moving_goal_and_query_filter``),
    ``walking``, ``left_arm`` (+ ``left_arm_right``), ``faults`` (+ ``faults_no_gate``,
    ``faults_reference`` when the moving behaviour did not run)), the demonstrations
    (``training``) and the accuracy map (``accuracy``). ``progress`` receives one line per step.
    """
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
    """Adds sections 3.2a .. 3.2g (the behaviours that ran), their figures, comparison rows and
    ``report.add_results``, and the notes "3.2-notes", from ``result`` only (a fresh
    :func:`run` or :func:`~drake_dmp.experiments._results.load_result`)."""
    from drake_dmp.experiments.hoap3_vision.report import write_sections

    if result.section != SECTION:
        raise ValueError(f"hoap3_vision.write_report: result of section {result.section!r}, expected {SECTION!r}")
    write_sections(report, result)
