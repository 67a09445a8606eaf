"""The configuration of the Sec. 3.2 experiment (:class:`Hoap3VisionConfig`, loaded with
``yaml_load_typed``; ``drake_dmp/configs/hoap3_vision.yaml`` holds ``quick`` and ``full``)."""

import math
from dataclasses import dataclass, field
from operator import attrgetter

import numpy as np
from pydrake.common.yaml import yaml_dump, yaml_load_typed

from drake_dmp import resources
from drake_dmp._validate import check_fields
from drake_dmp.experiments import load_sized_config
from drake_dmp.systems.builders.stereo import StereoHeadConfig
from drake_dmp.systems.sources import ObjectMotionConfig
from drake_dmp.systems.vision import VisionConfig

__all__ = ["BEHAVIOURS", "HYPERPARAMS_FROM", "DEFAULT_CONFIG", "Hoap3VisionConfig", "WalkingConfig", "FaultConfig",
           "SmoothnessLimits", "CameraConfig", "CAMERA_BEHAVIOURS",
           "load_config", "config_from_dict"]

BEHAVIOURS = ("static", "accuracy", "moving", "walking", "left_arm", "faults", "camera")
#: The parts of the "camera" behaviour (:mod:`.camera`).
CAMERA_BEHAVIOURS = ("accuracy", "static", "moving", "walking", "left_arm", "faults")
HYPERPARAMS_FROM = ("goal_only", "goal", "all")
#: The default config file (quick and full entries) in a source checkout.
DEFAULT_CONFIG = resources.config_path("hoap3_vision")


def _l(*values):
    return field(default_factory=lambda: list(values))


@dataclass
class WalkingConfig:
    """The walking behaviour (world frame, m; :mod:`drake_dmp.systems.supervision`)."""

    object_W: list[float] = _l(0.44, -0.30, 0.44)  # the robot stands at the origin, its chest at (0.035, 0, 0.425)
    step_duration: float = 0.5
    pause_duration: float = 0.15
    step_length: float = 0.05
    max_turn_deg: float = 10.0
    inside_margin: float = 0.01  # walking stops when the estimate is this far inside the training box (m) ...
    variance_threshold: float = 0.05  # ... and the GPR's normalized variance is at most this
    done_phase: float = 0.05
    base_stiffness: list[float] = _l(4000.0, 4000.0, 300.0)  # base joints x, y (N/m), yaw (N m/rad)
    max_time: float = 12.0
    settle_time: float = 0.5  # simulated after DONE (s)


@dataclass
class FaultConfig:
    """Vision faults during the moving-object reach (frame k is at t = k / 30 s)."""

    dropped_frames: list[int] = _l(*range(12, 21))  # a burst (0.40 .. 0.67 s, while the object moves)
    outlier_frames: list[int] = _l(27)
    outlier_magnitude: float = 0.2
    dropout_probability: float = 0.1  # random dropouts on top of the burst (the same for outliers below)
    outlier_probability: float = 0.02
    compare_without_gate: bool = True  # also run with the outlier gate off


def _default_head() -> StereoHeadConfig:
    """The head of the camera behaviour: 160 x 120 images (at 320 x 240 the two renders alone
    leave too little of a 30 Hz frame for the rest of the loop: ``bench/bench_closed_loop.py``),
    the principal-point error halved with the pixel size (0.75 pixel: the same angle as the
    default 1.5 pixels at 320 x 240) and image noise of 5 (of 255) per channel. The
    triangulator's fill check (a blob with fewer than ``min_fill`` of the pixels of the object's
    expected image is "occluded": the hand covering the object at the end of a reach moves the
    centroid of what is left) with 0.6: at this size, with the image noise, unoccluded blobs
    fill less of the expected image than at 320 x 240 (coarser pixels), and 0.6 passes them
    (docs/ARCHITECTURE.md, the stereo head).
    The closed loops render in a worker process on the second core with one frame of latency
    (``render_latency`` = 1/30 s: a frame sees the world as it was when the previous frame was
    taken); the rendered maps and the demonstrations' queries render in the diagram (latency 0)."""
    head = StereoHeadConfig(width=160, height=120, render_latency=1.0 / 30.0)
    head.calibration_error.principal_point_std = 0.75
    head.detector.noise_std = 5.0
    head.triangulator.object_radius = 0.015
    head.triangulator.min_fill = 0.6
    return head


@dataclass
class CameraConfig:
    """The rendered stereo camera (:mod:`.camera`): the HOAP-3 head's two RgbdSensors, blob
    detection and triangulation with the believed calibration ``head`` (its
    ``calibration_error`` and ``calibration_seed``). World = CHEST frame for the arm loops."""

    head: StereoHeadConfig = field(default_factory=_default_head)
    recalibration_seed: int = 1  # the calibration drawn again, as after the head was bumped
    left_gaze_deg: list[float] = _l(27.0, 31.0)  # the head's gaze (pan, tilt) for the left arm's box
    object_radius: float = 0.015
    accuracy_spacing: float = 0.02  # the rendered accuracy map's grid (full: the paper's 1 cm)
    behaviours: list[str] = _l(*CAMERA_BEHAVIOURS)
    query_filter_time_constant: float = 0.05  # the camera loops' design: goal filter + query low-pass (3.2b)
    compare_without_fill_check: bool = True  # the static camera loop also without the triangulator's fill check
    compare_no_filter: list[str] = _l("static")  # these camera loops also without any filter (full: and moving)
    occluder_size: list[float] = _l(0.04, 0.04, 0.04)
    occluder_time: float = 0.7  # the occluder hides the moving object's position at this time ...
    occluder_fraction: float = 0.8  # ... placed this fraction of the way from the cameras to it (closer to the
    # cameras it hides the start of the path too: at 0.5 the object was partly hidden from t = 0)
    distractor_offset: list[float] = _l(0.0, 0.05, 0.03)  # from the moving object's end point (m)
    distractor_times: list[float] = _l(0.45, 0.95)  # visible from / until (s)
    compare_largest_blob: bool = True  # the distractor run also with a detector taking the largest blob (baseline)

    def validate(self) -> None:
        check_fields(self, vectors={"left_gaze_deg": 2, "occluder_size": 3, "distractor_offset": 3,
                                    "distractor_times": 2},
                     positive=("object_radius", "accuracy_spacing", "occluder_time", "occluder_fraction"),
                     non_negative=("query_filter_time_constant",))
        self.head.validate()
        bad = [b for b in self.compare_no_filter if b not in ("static", "moving")]
        if bad:
            raise ValueError(f"CameraConfig.compare_no_filter must be a subset of ['static', 'moving'], got {bad}")
        bad = [b for b in self.behaviours if b not in CAMERA_BEHAVIOURS]
        if bad:
            raise ValueError(f"CameraConfig.behaviours must be a subset of {CAMERA_BEHAVIOURS}, got {bad}")
        if not self.occluder_fraction < 1:
            raise ValueError(f"CameraConfig.occluder_fraction must be in (0, 1), got {self.occluder_fraction!r}")
        if not self.distractor_times[0] < self.distractor_times[1]:
            raise ValueError(f"CameraConfig.distractor_times must be increasing, got {self.distractor_times!r}")
        r = self.head.triangulator.object_radius
        if r != 0 and abs(r - self.object_radius) > 1e-12:
            raise ValueError(f"CameraConfig.head.triangulator.object_radius ({r!r}) must be 0 (no fill check) or the "
                             f"object's radius object_radius ({self.object_radius!r})")
        if self.recalibration_seed == self.head.calibration_seed:
            raise ValueError(f"CameraConfig.recalibration_seed must differ from head.calibration_seed "
                             f"({self.head.calibration_seed}): a recalibration is a new draw")


@dataclass
class SmoothnessLimits:
    """When the command of a closed loop counts as smooth at the camera frames (:func:`.metrics.
    smoothness_verdict`). A continuous command changes per 1 ms sample by its peak derivative x
    1 ms: for our ~1 s reaches (peak |v| ~0.6 rad/s, |a| ~4 rad/s^2, |jerk| ~250 rad/s^3 as
    planned) about 0.6% of its peak velocity and 7% of its peak acceleration. The limits are
    about 3x that, fixed before looking at any filter: a step beyond them is a jump."""

    velocity_step_over_peak: float = 0.02
    acceleration_step_over_peak: float = 0.25
    rms_jerk_over_baseline: float = 0.5  # the RMS commanded jerk at most half the no-filter design's


@dataclass
class Hoap3VisionConfig:
    """Sizes and settings of the Sec. 3.2 experiment. Metres, degrees, points in the CHEST
    frame C unless said otherwise (package docstring)."""

    # --- workspace and demonstrations (package docstring)
    box_lo: list[float] = _l(0.175, -0.22, -0.09)
    box_hi: list[float] = _l(0.235, -0.04, 0.09)  # the training box (30 x 30 x 10 cm x 0.6), spanned by the lattice
    lattice_shape: list[int] = _l(3, 7, 7)
    n_demos: int = 140
    end_point_jitter: float = 0.005
    start_point: list[float] = _l(0.15, -0.15, -0.16)
    rest_posture_deg: list[float] = _l(50.0, -45.0, -60.0, -90.0)
    duration_offset: float = 0.8
    duration_per_metre: float = 3.0
    duration_jitter: float = 0.1
    arc_fraction: float = 0.10
    deviation_fraction: float = 0.05
    along_fraction: float = 0.03
    deviation_modes: int = 3
    joint_noise_std: float = 0.001  # white noise on the measured joints (rad)
    sample_rate: float = 500.0
    derivative_window: float = 0.05
    derivative_polyorder: int = 3
    demo_seed: int = 0
    ik_posture_gain: float = 0.8
    ik_coarse_step: float = 0.01
    # --- vision
    vision: VisionConfig = field(default_factory=lambda: VisionConfig(bias_mean_magnitude=0.018, noise_std=0.002,
                                                                      bias_seed=0))  # box: the training box
    query_seed: int = 1  # of the vision noise on the training and accuracy-map queries
    # --- GPR and N
    n_basis: int = 0  # 0: the N chosen by leave-one-out
    loo_n_basis: list[int] = _l(6, 10, 18, 27, 40)
    loo_tolerance: float = 0.05
    loo_select_on: str = "cartesian"
    loo_approximation: bool = True  # also each demonstration's own DMP approximation error for every N
    hyperparams_from: str = "goal_only"  # kernel likelihood on g, (tau, g) ("goal") or all ("all"); Setup
    compare_hyperparams_from: str = "goal"  # the accuracy map is also reported with these ("" = not)
    gpr_restarts: int = 4
    gpr_seed: int = 0
    # --- accuracy map
    accuracy_spacing: float = 0.01
    # --- closed loops
    time_step: float = 0.001
    goal_filter_time_constant: float = 0.1
    query_filter_time_constant: float = 0.0  # > 0: a first-order low-pass on the vision estimate before the GPR (s)
    compare_query_filter_time_constant: float = 0.05
    compare_filters: bool = True  # static and moving also without the goal filter and with the query low-pass
    smoothness: SmoothnessLimits = field(default_factory=SmoothnessLimits)
    camera: CameraConfig = field(default_factory=CameraConfig)
    gpr_sampled: bool = False  # False: GprQuerySystem (recomputed at every camera frame); True: SampledGprQuerySystem
    settle_time: float = 1.0  # simulated beyond the generalized duration (s)
    vision_seed: int = 7  # of the vision noise in the closed loops
    behaviours: list[str] = _l(*BEHAVIOURS)
    static_object: list[float] = _l(0.19, -0.115, 0.015)
    nearest_demos: int = 5
    moving: ObjectMotionConfig = field(default_factory=lambda: ObjectMotionConfig(
        waypoints=[[0.19, -0.17, -0.04], [0.22, -0.08, 0.04]], times=[0.3, 1.1]))
    walking: WalkingConfig = field(default_factory=WalkingConfig)
    left_target_right: list[float] = _l(0.20, -0.10, -0.02)  # the left arm's target is its mirror image
    faults: FaultConfig = field(default_factory=FaultConfig)

    @classmethod
    def full(cls) -> "Hoap3VisionConfig":
        return cls(loo_n_basis=list(range(6, 42, 3)), camera=CameraConfig(
            accuracy_spacing=0.01, compare_no_filter=["static", "moving"]))

    def validate(self) -> None:
        check_fields(self, vectors={"box_lo": 3, "box_hi": 3, "start_point": 3, "static_object": 3,
                                    "left_target_right": 3, "rest_posture_deg": 4},
                     positive=("duration_per_metre", "sample_rate", "derivative_window", "accuracy_spacing",
                               "time_step", "ik_coarse_step", "settle_time"),
                     non_negative=("duration_offset", "end_point_jitter", "arc_fraction", "deviation_fraction",
                                   "along_fraction", "joint_noise_std", "goal_filter_time_constant",
                                   "query_filter_time_constant", "compare_query_filter_time_constant"),
                     at_least={"deviation_modes": 1})
        self.camera.validate()
        check_fields(self.smoothness, positive=("velocity_step_over_peak", "acceleration_step_over_peak",
                                                "rms_jerk_over_baseline"))
        check_fields(self.walking, vectors={"object_W": 3, "base_stiffness": 3},
                     positive=("step_duration", "pause_duration", "step_length", "max_turn_deg", "max_time",
                               "settle_time"))
        shape, w, f = np.asarray(self.lattice_shape), self.walking, self.faults
        lattice_ok = shape.shape == (3,) and np.all(shape >= 2) and np.all(shape == np.round(shape))
        nodes = int(np.prod(shape)) if lattice_ok else 0
        frames = lambda ks: any(int(k) != k or k < 1 for k in ks)  # noqa: E731
        for bad, name, rule in (
                (not lattice_ok, "lattice_shape", "3 integers >= 2"),
                (lattice_ok and not 3 <= self.n_demos <= nodes, "n_demos", f"in [3, {nodes}] (the lattice nodes)"),
                (np.any(np.asarray(self.box_hi) <= np.asarray(self.box_lo)), "box_hi", f"above box_lo {self.box_lo}"),
                (self.compare_filters and not self.compare_query_filter_time_constant > 0,
                 "compare_query_filter_time_constant", "> 0 with compare_filters"),
                (not 0 <= self.duration_jitter < 1, "duration_jitter", "in [0, 1)"),
                (self.along_fraction * math.pi * self.deviation_modes >= 1, "along_fraction",
                 "below 1 / (pi deviation_modes) (else the hand moves backwards)"),
                (self.n_basis != 0 and self.n_basis < 2, "n_basis", "0 (choose by LOO) or >= 2"),
                (not self.loo_n_basis or any(int(n) != n or n < 2 for n in self.loo_n_basis), "loo_n_basis",
                 "integers >= 2"),
                (self.hyperparams_from not in HYPERPARAMS_FROM, "hyperparams_from", f"one of {HYPERPARAMS_FROM}"),
                (self.compare_hyperparams_from not in HYPERPARAMS_FROM + ("",), "compare_hyperparams_from",
                 f"one of {HYPERPARAMS_FROM} or ''"),
                (self.loo_select_on not in ("dof", "cartesian"), "loo_select_on", "'dof' or 'cartesian'"),
                (any(b not in BEHAVIOURS for b in self.behaviours), "behaviours", f"a subset of {BEHAVIOURS}"),
                (not isinstance(self.vision, VisionConfig), "vision", "a VisionConfig"),
                (np.any(np.asarray(w.base_stiffness) <= 0), "walking.base_stiffness", "3 positive numbers"),
                (not 0 <= f.dropout_probability <= 1, "faults.dropout_probability", "in [0, 1]"),
                (not 0 <= f.outlier_probability <= 1, "faults.outlier_probability", "in [0, 1]"),
                (frames(f.dropped_frames), "faults.dropped_frames", "frame indices >= 1"),
                (frames(f.outlier_frames), "faults.outlier_frames", "frame indices >= 1")):
            if bad:
                raise ValueError(f"Hoap3VisionConfig.{name} must be {rule}, got {attrgetter(name)(self)!r}")

    @property
    def dt(self) -> float:
        return 1.0 / self.sample_rate


def load_config(path=None, *, full: bool = False) -> Hoap3VisionConfig:
    """The config from the YAML file ``path`` (its ``quick`` / ``full`` entry if it has them;
    unknown keys are errors); ``path`` None: the shipped :data:`DEFAULT_CONFIG`."""
    if path is None:
        return load_sized_config(Hoap3VisionConfig, DEFAULT_CONFIG, full=full, required=True)
    return load_sized_config(Hoap3VisionConfig, path, full=full)


def config_from_dict(data: dict) -> Hoap3VisionConfig:
    """The config from ``dataclasses.asdict(config)`` (e.g. ``ExperimentResult.config``),
    through the same typed YAML loader as the config files."""
    return yaml_load_typed(schema=Hoap3VisionConfig, data=yaml_dump(dict(data)))
