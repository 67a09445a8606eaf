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

Demonstrations (:func:`make_demonstrations`, seeded). No robot to guide, so kinesthetic-like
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

Behaviours (each a function with logs, figures and numbers; :data:`BEHAVIOURS`):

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
"""

import dataclasses
import math
import time
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import scipy.signal

from drake_dmp.experiments._plotting import draw_box as _draw_box
from drake_dmp.experiments._plotting import figure as _figure
from drake_dmp.experiments._plotting import set_equal_3d as _set_equal_3d
from drake_dmp.database import Example, TrajectoryDatabase
from drake_dmp.dmp import DmpParams, rollout
from drake_dmp.gpr import GPR, GprHyperparams
from drake_dmp.kinematics import IKError, hoap3_ik, hoap3_track_path
from drake_dmp.loo import leave_one_out, trajectory_error
from drake_dmp.minjerk import minimum_jerk
from drake_dmp.mpg import MPG, encode_database, goal_hyperparams
from drake_dmp.robots import (HOAP3_ARM_LINK1, HOAP3_P_WAIST_CHEST, HOAP3_WAIST_HEIGHT, hoap3_arm_fk,
                              hoap3_arm_limits)
from drake_dmp.systems.sources import ObjectMotionConfig
from drake_dmp.systems.supervision import SteppingPatternConfig
from drake_dmp.systems.vision import SystematicVisionError, VisionConfig

if typing.TYPE_CHECKING:  # pragma: no cover
    from drake_dmp.report import Report

__all__ = ["BEHAVIOURS", "Hoap3VisionConfig", "WalkingConfig", "FaultConfig", "Setup", "prepare", "run",
           "make_demonstrations", "training_and_loo", "static_object", "accuracy_map", "moving_object",
           "walk_and_reach", "left_arm", "vision_faults", "simulate_arm", "simulate_walking", "ArmRun",
           "MIRROR"]

BEHAVIOURS = ("static", "accuracy", "moving", "walking", "left_arm", "faults")
HYPERPARAMS_FROM = ("goal_only", "goal", "all")
MIRROR = np.array([1.0, -1.0, 1.0])
"""M = diag(1, -1, 1): reflection across the x-z plane of the CHEST frame (right <-> left)."""
_SHOULDER_R = np.array([0.0, -HOAP3_ARM_LINK1, 0.0])


def _l(*values):
    return field(default_factory=lambda: list(values))


def _default_vision() -> VisionConfig:
    # The workspace box of the vision's error calibration is replaced by the training box.
    return VisionConfig(bias_mean_magnitude=0.018, noise_std=0.002, bias_seed=0)


@dataclass
class WalkingConfig:
    """The walking behaviour: an object outside the workspace (world frame, m), the stepping
    pattern and the rule that stops it (see :mod:`drake_dmp.systems.supervision`)."""

    object_W: list[float] = _l(0.44, -0.30, 0.44)
    """The object, in world (the robot stands at the origin; its chest is at (0.035, 0, 0.425))."""
    step_duration: float = 0.5
    pause_duration: float = 0.15
    step_length: float = 0.05
    max_turn_deg: float = 10.0
    inside_margin: float = 0.01
    """The estimate must be this far inside the training box to stop walking (m)."""
    variance_threshold: float = 0.05
    """... and the GPR's normalized variance at most this."""
    done_phase: float = 0.05
    base_stiffness: list[float] = _l(4000.0, 4000.0, 300.0)
    """Stiffness of the position-controlled base joints x, y (N/m), yaw (N m/rad)."""
    max_time: float = 12.0
    settle_time: float = 0.5
    """Simulated after DONE (s)."""


@dataclass
class FaultConfig:
    """Vision faults during the moving-object reach (frame k is at t = k / 30 s)."""

    dropped_frames: list[int] = _l(*range(12, 21))
    """A burst of dropped frames (0.40 .. 0.67 s, while the object moves)."""
    outlier_frames: list[int] = _l(27)
    outlier_magnitude: float = 0.2
    dropout_probability: float = 0.1
    """Random dropouts on top of the burst."""
    outlier_probability: float = 0.02
    """Random outliers on top of the scheduled ones."""
    compare_without_gate: bool = True
    """Also run with the outlier gate off, to show what the gate prevents."""


@dataclass
class Hoap3VisionConfig:
    """Sizes and settings of the Sec. 3.2 experiment (loads with ``yaml_load_typed``;
    ``scenarios/configs/hoap3_vision.yaml`` holds ``quick`` and ``full``). Lengths in metres,
    angles in degrees, points in the CHEST frame C unless said otherwise (module docstring)."""

    # --- workspace and demonstrations
    box_lo: list[float] = _l(0.175, -0.22, -0.09)
    box_hi: list[float] = _l(0.235, -0.04, 0.09)
    """The training box: the lattice spans it (the paper's 30 x 30 x 10 cm scaled by 0.6)."""
    lattice_shape: list[int] = _l(3, 7, 7)
    """Lattice nodes per axis (x, y, z): 3 cm apart."""
    n_demos: int = 140
    end_point_jitter: float = 0.005
    """Uniform jitter of each end point per axis around its node (m)."""
    start_point: list[float] = _l(0.15, -0.15, -0.16)
    rest_posture_deg: list[float] = _l(50.0, -45.0, -60.0, -90.0)
    duration_offset: float = 0.8
    duration_per_metre: float = 3.0
    duration_jitter: float = 0.1
    arc_fraction: float = 0.10
    deviation_fraction: float = 0.05
    along_fraction: float = 0.03
    deviation_modes: int = 3
    joint_noise_std: float = 0.001
    """White noise on the measured joints (rad)."""
    sample_rate: float = 500.0
    derivative_window: float = 0.05
    derivative_polyorder: int = 3
    demo_seed: int = 0
    ik_posture_gain: float = 0.8
    ik_coarse_step: float = 0.01
    # --- vision
    vision: VisionConfig = field(default_factory=_default_vision)
    """The vision model (its workspace box is replaced by the training box)."""
    query_seed: int = 1
    """Seed of the vision noise on the training queries and on the accuracy-map queries."""
    # --- GPR and N
    n_basis: int = 0
    """0: the N chosen by leave-one-out; else this N."""
    loo_n_basis: list[int] = _l(6, 10, 14, 18, 22, 27, 33, 40)
    loo_tolerance: float = 0.05
    loo_select_on: str = "cartesian"
    loo_approximation: bool = True
    """Also report each demonstration's own DMP approximation error for every N."""
    hyperparams_from: str = "goal_only"
    """Outputs the shared kernel's hyperparameters are estimated on by marginal likelihood:
    "goal_only" = the joint goals g; "goal" = (tau, g) (:func:`drake_dmp.mpg.goal_hyperparams`,
    the Sec. 3.1 choice); "all" = every DMP parameter. See :meth:`Setup.estimate_hyperparams`."""
    compare_hyperparams_from: str = "goal"
    """The accuracy map is also reported with these hyperparameters ("" = not)."""
    gpr_restarts: int = 4
    gpr_seed: int = 0
    # --- accuracy map
    accuracy_spacing: float = 0.01
    # --- closed loops
    time_step: float = 0.001
    goal_filter_time_constant: float = 0.1
    query_filter_time_constant: float = 0.0
    """> 0: a first-order low-pass filter on the vision estimate before the GPR (s). Off by
    default (the query is the vision estimate); the moving-object behaviour also reports a
    run with ``compare_query_filter_time_constant``."""
    compare_query_filter_time_constant: float = 0.05
    compare_filters: bool = True
    """The static and moving behaviours also run without the goal filter and with the query
    low-pass (``compare_query_filter_time_constant``)."""
    gpr_sampled: bool = False
    """False: GprQuerySystem, recomputed whenever the held vision estimate changes (i.e. at
    every camera frame, without delay); True: SampledGprQuerySystem at the camera period."""
    settle_time: float = 1.0
    """Simulated beyond the generalized duration (s)."""
    vision_seed: int = 7
    """Seed of the vision noise in the closed loops."""
    behaviours: list[str] = _l(*BEHAVIOURS)
    static_object: list[float] = _l(0.19, -0.115, 0.015)
    nearest_demos: int = 5
    moving: ObjectMotionConfig = field(default_factory=lambda: ObjectMotionConfig(
        waypoints=[[0.19, -0.17, -0.04], [0.22, -0.08, 0.04]], times=[0.3, 1.1]))
    walking: WalkingConfig = field(default_factory=WalkingConfig)
    left_target_right: list[float] = _l(0.20, -0.10, -0.02)
    """The left arm's target is the mirror image of this right-side point."""
    faults: FaultConfig = field(default_factory=FaultConfig)

    @classmethod
    def full(cls) -> "Hoap3VisionConfig":
        return cls(loo_n_basis=list(range(6, 42, 3)))

    def validate(self) -> None:
        def vec(name, n):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (n,) or not np.all(np.isfinite(v)):
                raise ValueError(f"Hoap3VisionConfig.{name} must be {n} finite numbers, got "
                                 f"{getattr(self, name)!r}")
            return v
        for name in ("box_lo", "box_hi", "start_point", "static_object", "left_target_right"):
            vec(name, 3)
        vec("rest_posture_deg", 4)
        lo, hi = np.asarray(self.box_lo), np.asarray(self.box_hi)
        if np.any(hi <= lo):
            raise ValueError(f"Hoap3VisionConfig: box_hi {self.box_hi} must exceed box_lo {self.box_lo}")
        shape = np.asarray(self.lattice_shape)
        if shape.shape != (3,) or np.any(shape < 2) or np.any(shape != np.round(shape)):
            raise ValueError(f"Hoap3VisionConfig.lattice_shape must be 3 integers >= 2, got {self.lattice_shape}")
        if not 3 <= self.n_demos <= int(np.prod(shape)):
            raise ValueError(f"Hoap3VisionConfig.n_demos must be in [3, {int(np.prod(shape))}] (the lattice "
                             f"nodes), got {self.n_demos}")
        for name in ("duration_per_metre", "sample_rate", "derivative_window", "accuracy_spacing",
                     "time_step", "ik_coarse_step", "settle_time"):
            if not getattr(self, name) > 0:
                raise ValueError(f"Hoap3VisionConfig.{name} must be positive, got {getattr(self, name)!r}")
        for name in ("duration_offset", "end_point_jitter", "arc_fraction", "deviation_fraction",
                     "along_fraction", "joint_noise_std", "goal_filter_time_constant",
                     "query_filter_time_constant", "compare_query_filter_time_constant"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"Hoap3VisionConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.compare_filters and not self.compare_query_filter_time_constant > 0:
            raise ValueError("Hoap3VisionConfig.compare_filters needs compare_query_filter_time_constant > 0")
        if not 0 <= self.duration_jitter < 1:
            raise ValueError("Hoap3VisionConfig.duration_jitter must be in [0, 1)")
        if self.along_fraction * math.pi * self.deviation_modes >= 1:
            raise ValueError("Hoap3VisionConfig.along_fraction is too large: the hand would move backwards")
        if self.deviation_modes < 1:
            raise ValueError("Hoap3VisionConfig.deviation_modes must be >= 1")
        if self.n_basis != 0 and self.n_basis < 2:
            raise ValueError("Hoap3VisionConfig.n_basis must be 0 (choose by LOO) or >= 2")
        if not self.loo_n_basis or any(int(n) != n or n < 2 for n in self.loo_n_basis):
            raise ValueError(f"Hoap3VisionConfig.loo_n_basis must be integers >= 2, got {self.loo_n_basis}")
        for name in ("hyperparams_from", "compare_hyperparams_from"):
            value = getattr(self, name)
            if value not in HYPERPARAMS_FROM and not (name.startswith("compare") and value == ""):
                raise ValueError(f"Hoap3VisionConfig.{name} must be one of {HYPERPARAMS_FROM}, got {value!r}")
        if self.loo_select_on not in ("dof", "cartesian"):
            raise ValueError("Hoap3VisionConfig.loo_select_on must be 'dof' or 'cartesian'")
        bad = [b for b in self.behaviours if b not in BEHAVIOURS]
        if bad:
            raise ValueError(f"Hoap3VisionConfig.behaviours: unknown {bad}; choose from {BEHAVIOURS}")
        if not isinstance(self.vision, VisionConfig):
            raise ValueError("Hoap3VisionConfig.vision must be a VisionConfig")
        w = self.walking
        if np.asarray(w.object_W, dtype=float).shape != (3,):
            raise ValueError(f"Hoap3VisionConfig.walking.object_W must be 3 numbers, got {w.object_W!r}")
        stiffness = np.asarray(w.base_stiffness, dtype=float)
        if stiffness.shape != (3,) or np.any(stiffness <= 0):
            raise ValueError(f"Hoap3VisionConfig.walking.base_stiffness must be 3 positive numbers, got "
                             f"{w.base_stiffness!r}")
        for name in ("step_duration", "pause_duration", "step_length", "max_turn_deg", "max_time", "settle_time"):
            if not getattr(w, name) > 0:
                raise ValueError(f"Hoap3VisionConfig.walking.{name} must be positive, got {getattr(w, name)!r}")
        f = self.faults
        for name in ("dropout_probability", "outlier_probability"):
            if not 0 <= getattr(f, name) <= 1:
                raise ValueError(f"Hoap3VisionConfig.faults.{name} must be in [0, 1], got {getattr(f, name)!r}")
        for name in ("dropped_frames", "outlier_frames"):
            if any(int(k) != k or k < 1 for k in getattr(f, name)):
                raise ValueError(f"Hoap3VisionConfig.faults.{name} must be frame indices >= 1, got "
                                 f"{getattr(f, name)!r}")

    @property
    def dt(self) -> float:
        return 1.0 / self.sample_rate


# ============================================================================================
# Demonstrations
# ============================================================================================


@dataclass
class Demo:
    """One synthetic kinesthetic demonstration: the true end point (C), times, the hand path
    (n, 3), the IK joints (n, 4), the measured (noisy) joints and their filtered derivatives."""

    target: np.ndarray
    t: np.ndarray
    p: np.ndarray
    theta: np.ndarray
    theta_measured: np.ndarray
    yd: np.ndarray
    ydd: np.ndarray
    redraws: int = 0

    @property
    def duration(self) -> float:
        return float(self.t[-1])


def _lattice(lo, hi, shape) -> np.ndarray:
    axes = [np.linspace(lo[i], hi[i], int(shape[i])) for i in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def grid_points(lo, hi, spacing) -> np.ndarray:
    """The lattice lo + spacing * k inside [lo, hi] (both ends on it when the size is a whole
    number of steps), (n, 3), x slowest."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    counts = np.floor((hi - lo) / spacing + 1e-6).astype(int) + 1
    axes = [np.round(lo[i] + spacing * np.arange(counts[i]), 12) for i in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _perpendicular_basis(start, target):
    """Unit vectors: e along the reach, n1 away from the right shoulder (perpendicular to e),
    n2 = e x n1."""
    d = target - start
    e = d / np.linalg.norm(d)
    mid = 0.5 * (start + target) - _SHOULDER_R
    n1 = mid - e * (mid @ e)
    norm = np.linalg.norm(n1)
    if norm < 1e-9:  # reach straight through the shoulder direction (not in our box)
        n1 = np.cross(e, [0.0, 0.0, 1.0])
        norm = np.linalg.norm(n1)
    n1 /= norm
    return e, n1, np.cross(e, n1)


def _hand_path(config: Hoap3VisionConfig, start, target, rng):
    """Times and the hand path of one human-like reach (module docstring)."""
    c = config
    dist = float(np.linalg.norm(target - start))
    duration = (c.duration_offset + c.duration_per_metre * dist) * (1 + c.duration_jitter * rng.uniform(-1, 1))
    n = int(round(duration * c.sample_rate)) + 1
    t = np.arange(n) * c.dt
    straight, _, _ = minimum_jerk(start, target, duration=t[-1], t=t)
    u = t / t[-1]
    s = u ** 3 * (10 - 15 * u + 6 * u * u)  # minimum-jerk progress
    e, n1, n2 = _perpendicular_basis(start, target)
    k = np.arange(1, c.deviation_modes + 1)
    modes = np.sin(np.pi * np.outer(s, k)) / k  # (n, K), zero at s = 0 and 1
    a = rng.uniform(-1, 1, size=(c.deviation_modes, 2))
    perp = modes @ a  # (n, 2)
    peak = np.max(np.linalg.norm(perp, axis=1))
    if peak > 0:
        perp *= c.deviation_fraction * dist * rng.uniform(0.3, 1.0) / peak
    b = rng.uniform(-1, 1, size=c.deviation_modes)
    along = c.along_fraction * dist * (modes @ b)
    arc = c.arc_fraction * dist * np.sin(np.pi * s)
    p = (straight + (arc + perp[:, 0])[:, None] * n1 + perp[:, 1][:, None] * n2
         + along[:, None] * e)
    return t, p


def _filtered_derivatives(config: Hoap3VisionConfig, y):
    window = int(round(config.derivative_window * config.sample_rate)) | 1  # odd
    window = max(window, (config.derivative_polyorder + 2) | 1)
    window = min(window, len(y) - (1 - len(y) % 2))
    kw = dict(window_length=window, polyorder=config.derivative_polyorder, delta=config.dt, axis=0,
              mode="interp")
    return scipy.signal.savgol_filter(y, deriv=1, **kw), scipy.signal.savgol_filter(y, deriv=2, **kw)


def make_demonstrations(config: Hoap3VisionConfig, *, theta_start, theta_rest, max_redraws: int = 20):
    """The end points and the demonstrations (module docstring); deterministic in
    ``config.demo_seed``. Returns (targets (n_demos, 3), list of :class:`Demo`)."""
    c = config
    rng = np.random.default_rng(c.demo_seed)
    nodes = _lattice(np.asarray(c.box_lo), np.asarray(c.box_hi), c.lattice_shape)
    keep = np.sort(rng.permutation(len(nodes))[:c.n_demos])
    targets = nodes[keep] + rng.uniform(-c.end_point_jitter, c.end_point_jitter, size=(c.n_demos, 3))
    start = np.asarray(c.start_point, dtype=float)
    limits = hoap3_arm_limits("right")
    demos = []
    for i, target in enumerate(targets):
        for redraw in range(max_redraws + 1):
            t, p = _hand_path(c, start, target, rng)
            try:
                theta = hoap3_track_path(p, theta_start=theta_start, theta_rest=theta_rest, limits=limits,
                                         posture_gain=c.ik_posture_gain, coarse_step=c.ik_coarse_step)
                break
            except IKError:
                if redraw == max_redraws:
                    raise
        measured = theta + c.joint_noise_std * rng.standard_normal(theta.shape)
        yd, ydd = _filtered_derivatives(c, measured)
        demos.append(Demo(target=target, t=t, p=p, theta=theta, theta_measured=measured, yd=yd, ydd=ydd,
                          redraws=redraw))
    return targets, demos


# ============================================================================================
# Setup: frame, vision, databases, MPGs
# ============================================================================================


def _vision_for_box(config: Hoap3VisionConfig) -> VisionConfig:
    lo, hi = np.asarray(config.box_lo, dtype=float), np.asarray(config.box_hi, dtype=float)
    return dataclasses.replace(config.vision, workspace_center=(0.5 * (lo + hi)).tolist(),
                               workspace_half_extent=(0.5 * (hi - lo)).tolist())


def fk_right(theta) -> np.ndarray:
    return hoap3_arm_fk(theta, side="right")


def fk_left(theta) -> np.ndarray:
    return hoap3_arm_fk(theta, side="left")


class Setup:
    """What the behaviours share: the vision model, the demonstrations, the two databases
    (vision-estimated and true queries), leave-one-out and the MPGs (built lazily)."""

    def __init__(self, config: Hoap3VisionConfig, progress: Callable[[str], None] | None = None,
                 log_dir: Path | None = None):
        config.validate()
        self.config = config
        self.progress = progress or (lambda line: None)
        self.log_dir = None if log_dir is None else Path(log_dir)
        c = config
        self.box_lo = np.asarray(c.box_lo, dtype=float)
        self.box_hi = np.asarray(c.box_hi, dtype=float)
        self.box_center = 0.5 * (self.box_lo + self.box_hi)
        self.vision_config = _vision_for_box(c)
        self.vision_error = SystematicVisionError.from_config(self.vision_config)
        self.theta_rest = np.deg2rad(np.asarray(c.rest_posture_deg, dtype=float))
        self.start = np.asarray(c.start_point, dtype=float)
        self.theta_start = hoap3_ik(self.start, theta_init=self.theta_rest, theta_rest=self.theta_rest,
                                    posture_gain=c.ik_posture_gain)
        t0 = time.perf_counter()
        self.targets, self.demos = make_demonstrations(c, theta_start=self.theta_start,
                                                       theta_rest=self.theta_rest)
        self.demo_seconds = time.perf_counter() - t0
        rng = np.random.default_rng(c.query_seed)
        self.queries_vision = (self.vision_error.estimate(self.targets)
                               + self.vision_config.noise_std * rng.standard_normal(self.targets.shape))
        self.db_vision = self._database(self.queries_vision)
        self.db_true = self._database(self.targets)
        self._query_rng = rng  # continues for the accuracy map
        self.hyperparams = self.estimate_hyperparams(self.db_vision)
        self.hyperparams_true = self.estimate_hyperparams(self.db_true)
        self.loo = None
        self.n_basis = int(c.n_basis) if c.n_basis else None
        self._mpg: dict = {}
        self.runs: dict = {}
        """Closed-loop runs shared by the behaviours (the moving reach is the faults' reference)."""

    def estimate_hyperparams(self, db: TrajectoryDatabase, which: str | None = None) -> GprHyperparams | None:
        """Kernel hyperparameters shared by every DMP parameter, by marginal likelihood on
        ``which`` (default ``config.hyperparams_from``) of ``db``; None for "all" (MPG.fit
        then maximizes the likelihood over all parameters itself).

        "goal_only" is the default here, unlike Sec. 3.1: the demonstrated durations scatter at
        random (``duration_jitter``) and the likelihood over (tau, g) explains that scatter
        with a large noise level, which the shared kernel then also applies to the goals and
        over-smooths them (the accuracy map reports both).
        """
        which = self.config.hyperparams_from if which is None else which
        c = self.config
        if which == "all":
            return None
        if which == "goal":
            return goal_hyperparams(db, n_restarts=c.gpr_restarts, seed=c.gpr_seed)
        Y = np.stack([ex.y[-1] for ex in db])
        return GPR.fit(db.queries, Y, n_restarts=c.gpr_restarts, seed=c.gpr_seed).hyperparams

    def _database(self, queries) -> TrajectoryDatabase:
        return TrajectoryDatabase([Example(query=q, t=d.t, y=d.theta_measured, yd=d.yd, ydd=d.ydd)
                                   for q, d in zip(queries, self.demos)])

    # ---------------------------------------------------------------- N and the models

    def run_loo(self):
        """Leave-one-out over ``loo_n_basis`` on the vision database; sets the chosen N."""
        c = self.config
        self.loo = leave_one_out(self.db_vision, method="mpg", n_basis=c.loo_n_basis, fk=fk_right,
                                 dt=c.dt, tolerance=c.loo_tolerance, select_on=c.loo_select_on,
                                 hyperparams=self.hyperparams, n_restarts=c.gpr_restarts, seed=c.gpr_seed,
                                 progress=lambda line: self.progress(f"[3.2a] {line.strip()}"))
        if not c.n_basis:
            self.n_basis = self.loo.chosen_n_basis
        return self.loo

    def chosen_n_basis(self) -> int:
        if self.n_basis is None:
            self.run_loo()
        return self.n_basis

    def mpg(self, which: str = "vision") -> MPG:
        """"vision": trained on the vision-estimated queries; "true": on the true end points;
        "left": the vision database with all joint signs changed and the queries mirrored."""
        if which not in self._mpg:
            n = self.chosen_n_basis()
            fit = dict(n_restarts=self.config.gpr_restarts, seed=self.config.gpr_seed)
            if which == "vision":
                self._mpg[which] = MPG.fit(self.db_vision, n_basis=n, hyperparams=self.hyperparams, **fit)
            elif which == "true":
                self._mpg[which] = MPG.fit(self.db_true, n_basis=n, hyperparams=self.hyperparams_true, **fit)
            elif which in ("vision_compare", "true_compare"):
                db = self.db_vision if which == "vision_compare" else self.db_true
                hp = self.estimate_hyperparams(db, self.config.compare_hyperparams_from)
                self._mpg[which] = MPG.fit(db, n_basis=n, hyperparams=hp, **fit)
            elif which == "left":
                db_left = TrajectoryDatabase([
                    Example(query=MIRROR * ex.query, t=ex.t, y=-ex.y, yd=-ex.yd, ydd=-ex.ydd)
                    for ex in self.db_vision])
                self._mpg[which] = MPG.fit(db_left, n_basis=n, hyperparams=self.hyperparams, **fit)
            else:
                raise ValueError(f"unknown MPG {which!r}")
        return self._mpg[which]

    # ---------------------------------------------------------------- helpers

    def inside(self, p, margin: float = 0.0) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        return np.all((p >= self.box_lo + margin) & (p <= self.box_hi - margin), axis=-1)

    def nearest_demos(self, p, k: int) -> np.ndarray:
        d = np.linalg.norm(self.targets - np.asarray(p), axis=1)
        return np.argsort(d)[:k]

    def frame_text(self) -> str:
        c = self.config
        shape = "x".join(str(int(n)) for n in c.lattice_shape)
        spacing = (self.box_hi - self.box_lo) / (np.asarray(c.lattice_shape) - 1)
        r = np.linalg.norm(_lattice(self.box_lo, self.box_hi, (9, 9, 9)) - _SHOULDER_R, axis=1)
        return (
            f"Frame: the HOAP-3 CHEST frame C (x forward, y left, z up; right shoulder at (0, -0.111, 0)). "
            f"Training box x in [{self.box_lo[0]:.3f}, {self.box_hi[0]:.3f}], y in [{self.box_lo[1]:.3f}, "
            f"{self.box_hi[1]:.3f}], z in [{self.box_lo[2]:.3f}, {self.box_hi[2]:.3f}] m "
            f"({_v(100 * (self.box_hi - self.box_lo), 0)} cm), {r.min():.3f} to {r.max():.3f} m from the "
            f"shoulder: the paper's 30 x 30 x 10 cm scaled by 0.6, because our arm's hand lies in a shell "
            f"0.160 to 0.282 m around the shoulder that no 30 x 30 x 10 cm box fits in. Lattice {shape} "
            f"({_v(100 * spacing, 1)} cm apart), {c.n_demos} of its {int(np.prod(c.lattice_shape))} nodes "
            f"demonstrated, each end point jittered by up to {100 * c.end_point_jitter:.1f} cm per axis. "
            f"Start point {_v(self.start)} m, start configuration {_v(np.rad2deg(self.theta_start), 1)} deg "
            f"(pitch, roll, torsion, elbow; the IK rule's solution there).")


def _v(values, digits: int = 3) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in np.ravel(values)) + ")"


def prepare(config: Hoap3VisionConfig | None = None, *, progress=None, log_dir=None) -> Setup:
    """Builds the :class:`Setup` (demonstrations, databases, hyperparameters)."""
    return Setup(config or Hoap3VisionConfig(), progress, log_dir)


# ============================================================================================
# Closed loops in Drake
# ============================================================================================


@dataclass
class ArmRun:
    """The logs of one arm closed loop (1 ms samples), in the CHEST frame."""

    side: str
    t: np.ndarray
    q: np.ndarray            # (n, 4) measured joints
    v: np.ndarray            # (n, 4)
    q_desired: np.ndarray    # (n, 4) DMP y
    v_desired: np.ndarray
    a_desired: np.ndarray
    query: np.ndarray        # (n, 3) the GPR's query (the vision estimate)
    valid: np.ndarray        # (n,) vision's latest frame accepted
    p_true: np.ndarray       # (n, 3) the object
    goal: np.ndarray         # (n, 4) generalized goal g
    tau: np.ndarray          # (n,) generalized duration
    variance: np.ndarray     # (n,) normalized GPR variance
    actuation: np.ndarray    # (n, 4)
    hand: np.ndarray         # (n, 3) FK of q
    q0: np.ndarray
    initial_params: DmpParams
    wall_seconds: float
    uniform: np.ndarray | None = None  # (n, 2) the draws that decide dropouts / outliers
    filtered_goal: np.ndarray | None = None  # (n, 4) the DMP's filtered goal (= goal without filter)

    def fk(self, theta):
        return hoap3_arm_fk(theta, side=self.side)

    def arrays(self) -> dict:
        out = {k: getattr(self, k) for k in ("t", "q", "v", "q_desired", "v_desired", "a_desired", "query",
                                              "valid", "p_true", "goal", "filtered_goal", "tau", "variance",
                                              "actuation", "hand", "q0")}
        if self.uniform is not None:
            out["uniform"] = self.uniform
        out["initial_params"] = self.initial_params.to_vector()
        return out


def _seed_sources(sources, root_context, seed: int) -> None:
    from pydrake.common import RandomGenerator
    generator = RandomGenerator(int(seed))
    for source in sources:
        source.SetRandomContext(source.GetMyMutableContextFromRoot(root_context), generator)


def _add_vision(builder, *, config: VisionConfig, p_port, faults: FaultConfig | None):
    """NoisyVision with its RandomSources: :func:`~drake_dmp.systems.vision.add_noisy_vision`
    without faults; with faults the same wiring plus a VisionFaultSchedule between the uniform
    source and the vision. Returns (vision, seed(root_context, seed), the port that feeds the
    vision's ``uniform`` or None without faults). Both seed the Gaussian and the uniform source
    from one RandomGenerator(seed) in that order (as seed_vision_noise), so a run with faults
    draws the same noise as one without."""
    from pydrake.common import RandomDistribution
    from pydrake.systems.primitives import RandomSource

    from drake_dmp.systems.supervision import VisionFaultSchedule
    from drake_dmp.systems.vision import NoisyVision

    if faults is None:
        from drake_dmp.systems.vision import add_noisy_vision, seed_vision_noise
        vision = add_noisy_vision(builder, config=config, seed=0, p_WO_true_port=p_port)
        return vision, lambda context, seed: seed_vision_noise(vision, context, seed=seed), None
    vision = builder.AddNamedSystem("noisy_vision", NoisyVision(config))
    noise = builder.AddNamedSystem("noisy_vision_noise_source", RandomSource(
        RandomDistribution.kGaussian, 3, sampling_interval_sec=config.period))
    uniform = builder.AddNamedSystem("noisy_vision_uniform_source", RandomSource(
        RandomDistribution.kUniform, 2, sampling_interval_sec=config.period))
    builder.Connect(noise.get_output_port(0), vision.GetInputPort("noise"))
    builder.Connect(p_port, vision.GetInputPort("p_WO_true"))
    schedule = builder.AddNamedSystem("vision_faults", VisionFaultSchedule(
        period=config.period, dropped_frames=faults.dropped_frames, outlier_frames=faults.outlier_frames))
    builder.Connect(uniform.get_output_port(0), schedule.GetInputPort("uniform_in"))
    uniform_port = schedule.GetOutputPort("uniform")
    builder.Connect(uniform_port, vision.GetInputPort("uniform"))
    return vision, lambda context, seed: _seed_sources((noise, uniform), context, seed), uniform_port


def _set_vision_estimate(vision, root_context, p) -> None:
    """The vision's held estimate before Initialize (what the GPR sees until the first frame)."""
    vision.GetMyMutableContextFromRoot(root_context).SetDiscreteState(0, np.asarray(p, dtype=float))


def simulate_arm(setup: Setup, *, side: str = "right", motion: ObjectMotionConfig,
                 vision_config: VisionConfig | None = None, seed: int | None = None,
                 faults: FaultConfig | None = None, goal_filter_time_constant: float | None = None,
                 query_filter_time_constant: float | None = None, symmetric_vision: bool = True,
                 t_final: float | None = None) -> ArmRun:
    """One arm closed loop: ObjectMotionSource -> NoisyVision -> GPR -> DmpSystem -> impedance
    controller -> HOAP-3 arm (chest welded: world = CHEST), with Drake loggers at 1 ms.

    ``side="left"`` uses the mirrored database (:meth:`Setup.mpg` "left") on the left arm;
    with ``symmetric_vision`` the vision's systematic error is the mirror image of the right
    side's (the object is mirrored into the NoisyVision and its estimate mirrored back: a
    stereo head symmetric about the sagittal plane). The arm starts at rest at the start
    configuration (negated for the left arm), the DMP at the same configuration.
    ``goal_filter_time_constant`` / ``query_filter_time_constant`` default to the config's;
    the query filter (> 0) is a FirstOrderLowPassFilter between the vision and the GPR.
    """
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput, MatrixGain

    from drake_dmp.systems.builders import (ClosedLoopHandles, add_arm_with_impedance_control, add_dmp_chain,
                                            add_loggers, make_simulator, set_arm_state)
    from drake_dmp.systems.sources import ObjectMotionSource

    c = setup.config
    if side not in ("right", "left"):
        raise ValueError(f"simulate_arm: side must be 'right' or 'left', got {side!r}")
    vision_config = setup.vision_config if vision_config is None else vision_config
    seed = c.vision_seed if seed is None else seed
    t_g = c.goal_filter_time_constant if goal_filter_time_constant is None else goal_filter_time_constant
    t_q = c.query_filter_time_constant if query_filter_time_constant is None else query_filter_time_constant
    if faults is not None:
        vision_config = dataclasses.replace(
            vision_config, dropout_probability=faults.dropout_probability,
            outlier_probability=faults.outlier_probability, outlier_magnitude=faults.outlier_magnitude)
    mpg = setup.mpg("vision" if side == "right" else "left")
    sign = 1.0 if side == "right" else -1.0
    q0 = sign * setup.theta_start

    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot=f"hoap3_{side}_arm", time_step=c.time_step)
    source = builder.AddNamedSystem("object", ObjectMotionSource(motion))
    p_port = source.GetOutputPort("p_WO")
    mirror = side == "left" and symmetric_vision
    if mirror:
        p_port = builder.AddNamedSystem("mirror_in", MatrixGain(np.diag(MIRROR))).get_output_port()
        builder.Connect(source.GetOutputPort("p_WO"), builder.GetSubsystemByName("mirror_in").get_input_port())
    vision, seed_noise, uniform_port = _add_vision(builder, config=vision_config, p_port=p_port, faults=faults)
    query_port = vision.GetOutputPort("p_WO_estimated")
    if mirror:
        gain = builder.AddNamedSystem("mirror_out", MatrixGain(np.diag(MIRROR)))
        builder.Connect(query_port, gain.get_input_port())
        query_port = gain.get_output_port()
    def seen(p):  # the noise-free estimate, in the frame of the query
        p = np.asarray(p, dtype=float)
        return MIRROR * setup.vision_error.estimate(MIRROR * p) if mirror else setup.vision_error.estimate(p)

    seen0 = seen(motion.waypoints[0])
    query_filter = None
    if t_q > 0:
        from pydrake.systems.primitives import FirstOrderLowPassFilter
        query_filter = builder.AddNamedSystem("query_filter", FirstOrderLowPassFilter(t_q, 3))
        builder.Connect(query_port, query_filter.get_input_port())
        query_port = query_filter.get_output_port()
    chain = add_dmp_chain(builder, arm=arm, mpg=mpg, query_port=query_port, initial_query=seen0,
                          sampled=c.gpr_sampled, period=vision_config.period, goal_filter_time_constant=t_g)
    handles = ClosedLoopHandles(arm=arm, chain=chain)
    handles.loggers.update(add_loggers(builder, handles))
    period = c.time_step
    extra = {"p_true": LogVectorOutput(source.GetOutputPort("p_WO"), builder, period),
             "valid": LogVectorOutput(vision.GetOutputPort("valid"), builder, period),
             "a_desired": LogVectorOutput(chain.dmp.GetOutputPort("ydd_desired"), builder, period)}
    if faults is not None:
        extra["uniform"] = LogVectorOutput(uniform_port, builder, period)
    if t_g > 0:
        extra["filtered_goal"] = LogVectorOutput(chain.dmp.GetOutputPort("filtered_goal"), builder, period)
    diagram = builder.Build()

    initial_params = mpg.query(seen0)
    if t_final is None:
        tau_end = mpg.query(seen(motion.waypoints[-1])).tau
        t_final = max(initial_params.tau, float(motion.times[-1]), tau_end) + c.settle_time
    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    set_arm_state(arm, context, q=q0)
    seed_noise(context, seed)
    _set_vision_estimate(vision, context, MIRROR * seen0 if mirror else seen0)
    chain.dmp.SetInitialState(chain.dmp.GetMyMutableContextFromRoot(context), y0=q0)
    if query_filter is not None:
        query_filter.set_initial_output_value(query_filter.GetMyMutableContextFromRoot(context), seen0)
    start = time.perf_counter()
    simulator.Initialize()
    simulator.AdvanceTo(t_final)
    wall = time.perf_counter() - start

    logs = handles.logs(context)
    more = {name: sink.FindLog(context) for name, sink in extra.items()}
    n = min(log.sample_times().size for log in list(logs.values()) + list(more.values()))
    nj = arm.num_joints

    def data(log):
        return log.data()[:, :n].T

    state = data(logs["state"])
    params = data(logs["dmp_params"])
    q = state[:, :nj]
    return ArmRun(side=side, t=logs["state"].sample_times()[:n], q=q, v=state[:, nj:],
                  q_desired=data(logs["q_desired"]), v_desired=data(logs["v_desired"]),
                  a_desired=data(more["a_desired"]), query=data(logs["query"]), valid=data(more["valid"])[:, 0],
                  p_true=data(more["p_true"]), goal=params[:, 1:1 + nj], tau=params[:, 0],
                  variance=data(logs["variance"])[:, 0], actuation=data(logs["actuation"]),
                  hand=hoap3_arm_fk(q, side=side), q0=q0, initial_params=initial_params, wall_seconds=wall,
                  uniform=data(more["uniform"]) if "uniform" in more else None,
                  filtered_goal=data(more["filtered_goal"]) if "filtered_goal" in more else params[:, 1:1 + nj])


def reach_metrics(run: ArmRun, dt: float) -> dict:
    """Final errors, peak velocities, commanded jerk and the largest step of q_desired."""
    final_hand = run.hand[-1]
    p_end = run.p_true[-1]
    dq = np.abs(np.diff(run.q_desired, axis=0))
    jerk = np.diff(run.a_desired, axis=0) / dt
    hand_speed = np.linalg.norm(np.diff(run.hand, axis=0), axis=1) / dt
    dist = np.linalg.norm(run.hand - run.p_true, axis=1)
    within = np.flatnonzero(dist > 0.01)
    n_start = min(int(round(0.3 / dt)) + 1, len(run.t))
    _, y_plan, _, _ = rollout(run.initial_params, dt=dt, duration=(n_start - 1) * dt, y0=run.q0)
    start_dev = np.linalg.norm(run.hand[:n_start] - run.fk(y_plan[:n_start]), axis=1)
    return {
        "final_error_mm": 1e3 * float(np.linalg.norm(final_hand - p_end)),
        "final_goal_error_mm": 1e3 * float(np.linalg.norm(run.fk(run.filtered_goal[-1]) - p_end)),
        "final_vision_error_mm": 1e3 * float(np.linalg.norm(run.query[-1] - p_end)),
        "final_tracking_error_rad": float(np.max(np.abs(run.q[-1] - run.q_desired[-1]))),
        "duration_s": float(run.t[-1]),
        "tau_initial_s": float(run.initial_params.tau),
        "tau_final_s": float(run.tau[-1]),
        "time_within_1cm_s": float(run.t[min(within[-1] + 1, len(run.t) - 1)]) if within.size else 0.0,
        "start_deviation_from_plan_mm": 1e3 * float(start_dev.max()),
        "peak_joint_velocity_rad_s": float(np.max(np.abs(run.v))),
        "peak_commanded_velocity_rad_s": float(np.max(np.abs(run.v_desired))),
        "peak_hand_speed_m_s": float(np.max(hand_speed)),
        "max_q_desired_step_mrad": 1e3 * float(dq.max()),
        "max_q_desired_step_over_peak_velocity": float(dq.max() / max(np.max(np.abs(run.v_desired)) * dt, 1e-12)),
        "peak_commanded_jerk_rad_s3": float(np.max(np.abs(jerk))),
        "rms_commanded_jerk_rad_s3": float(np.sqrt(np.mean(np.sum(jerk ** 2, axis=1)))),
        "max_goal_step_mm": 1e3 * float(np.max(np.linalg.norm(np.diff(run.fk(run.goal), axis=0), axis=1))),
        "peak_actuation_Nm": float(np.max(np.abs(run.actuation))),
        "wall_s": run.wall_seconds,
        "realtime_factor": float(run.t[-1] / run.wall_seconds) if run.wall_seconds > 0 else float("nan"),
    }


def _save_log(setup: Setup, name: str, arrays: dict) -> str | None:
    if setup.log_dir is None:
        return None
    from drake_dmp._io import atomic_save_npz
    setup.log_dir.mkdir(parents=True, exist_ok=True)
    path = setup.log_dir / f"hoap3_vision_{name}.npz"
    atomic_save_npz(path, {k: np.asarray(v) for k, v in arrays.items()}, format_name="drake_dmp.hoap3_vision_log",
                    version=1)
    return str(path)


@dataclass
class WalkRun:
    """The logs of the walking behaviour (1 ms samples)."""

    t: np.ndarray
    q: np.ndarray            # (n, 11) plant positions: base x, y, yaw, right arm, left arm
    v: np.ndarray
    q_desired: np.ndarray    # (n, 11)
    mode: np.ndarray         # (n,) supervisor mode
    p_CO_true: np.ndarray    # (n, 3) the object in the CHEST frame
    p_CO_estimated: np.ndarray
    valid: np.ndarray
    variance: np.ndarray
    phase: np.ndarray
    step_count: np.ndarray
    stepping: np.ndarray
    hand_C: np.ndarray       # (n, 3) right hand in CHEST
    hand_W: np.ndarray       # (n, 3) right hand in world
    chest_W: np.ndarray      # (n, 3)
    object_W: np.ndarray
    t_reach: float
    t_done: float
    wall_seconds: float

    def arrays(self) -> dict:
        return {k: np.asarray(getattr(self, k)) for k in (
            "t", "q", "v", "q_desired", "mode", "p_CO_true", "p_CO_estimated", "valid", "variance", "phase",
            "step_count", "stepping", "hand_C", "hand_W", "chest_W", "object_W", "t_reach", "t_done")}


def _chest_and_hand_in_world(q, hand_C):
    """Chest origin and a CHEST-frame point in world from the base joints (x, y, yaw)."""
    x, y, yaw = q[:, 0], q[:, 1], q[:, 2]
    c, s = np.cos(yaw), np.sin(yaw)
    w = np.asarray(HOAP3_P_WAIST_CHEST)
    chest = np.column_stack([x + c * w[0] - s * w[1], y + s * w[0] + c * w[1],
                             np.full_like(x, HOAP3_WAIST_HEIGHT + w[2])])
    hand = chest + np.column_stack([c * hand_C[:, 0] - s * hand_C[:, 1], s * hand_C[:, 0] + c * hand_C[:, 1],
                                    hand_C[:, 2]])
    return chest, hand


def simulate_walking(setup: Setup, *, walking: WalkingConfig | None = None, seed: int | None = None) -> WalkRun:
    """The full HOAP-3 (planar base x, y, yaw and both arms) walks towards an object outside
    the workspace, then reaches it with the right arm.

    Diagram: plant.body_poses -> PointInBodyFrame(chest) (the object in CHEST) -> NoisyVision
    -> GprQuerySystem -> DmpSystem (held at the start configuration while walking) -> right arm
    references; SteppingPattern -> base references; the left arm holds its posture; one
    VariableImpedanceController on all 11 joints (the base joints position-controlled with
    ``base_stiffness``); ReachSupervisor: WALK -> REACH -> DONE. Simulated until DONE +
    ``settle_time`` (at most ``max_time``).
    """
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, MatrixGain, Multiplexer

    from drake_dmp import robots
    from drake_dmp.systems.builders import HOAP3_NOMINAL_POSITIONS, HOAP3_STIFFNESS, make_simulator
    from drake_dmp.systems.control import VariableImpedanceController, impedance_damping
    from drake_dmp.systems.dmp_system import DmpSystem
    from drake_dmp.systems.gpr_query import GprQuerySystem, SampledGprQuerySystem
    from drake_dmp.systems.supervision import (PointInBodyFrame, ReachSupervisor, ReachSupervisorConfig,
                                               SteppingPattern)
    from drake_dmp.systems.vision import add_noisy_vision, seed_vision_noise

    c = setup.config
    w = c.walking if walking is None else walking
    seed = c.vision_seed if seed is None else seed
    mpg = setup.mpg("vision")
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, c.time_step)
    robots.add_hoap3(plant)
    plant.Finalize()
    nq = plant.num_positions()
    names = robots.HOAP3_BASE_JOINTS + robots.HOAP3_RIGHT_ARM_JOINTS + robots.HOAP3_LEFT_ARM_JOINTS
    order = np.array([plant.GetJointByName(name).position_start() for name in names])
    P = np.zeros((nq, nq))
    P[order, np.arange(nq)] = 1.0  # plant vector = P @ [base, right, left]
    stiffness = np.concatenate([w.base_stiffness, HOAP3_STIFFNESS, HOAP3_STIFFNESS])
    q_nominal = np.concatenate([np.zeros(3), HOAP3_NOMINAL_POSITIONS, -np.asarray(HOAP3_NOMINAL_POSITIONS)])
    damping = impedance_damping(plant, stiffness=P @ stiffness, q_nominal=P @ q_nominal,
                                q_stability=[np.zeros(nq)], time_step=c.time_step)
    controller = builder.AddNamedSystem("controller", VariableImpedanceController(plant))
    builder.Connect(plant.get_state_output_port(), controller.GetInputPort("state"))
    builder.Connect(controller.GetOutputPort("actuation"), plant.get_actuation_input_port())
    for name, value in (("stiffness", P @ stiffness), ("damping", damping)):
        src = builder.AddNamedSystem(f"{name}_source", ConstantVectorSource(value))
        builder.Connect(src.get_output_port(), controller.GetInputPort(name))

    # The object, seen in the chest frame.
    obj = builder.AddNamedSystem("object", ConstantVectorSource(np.asarray(w.object_W, dtype=float)))
    in_chest = builder.AddNamedSystem("object_in_chest", PointInBodyFrame(plant, robots.HOAP3_CHEST_FRAME))
    builder.Connect(plant.get_body_poses_output_port(), in_chest.GetInputPort("body_poses"))
    builder.Connect(obj.get_output_port(), in_chest.GetInputPort("p_WO"))
    vcfg = setup.vision_config
    vision = add_noisy_vision(builder, config=vcfg, seed=seed, p_WO_true_port=in_chest.GetOutputPort("p_BO"))
    estimate = vision.GetOutputPort("p_WO_estimated")

    # GPR -> DMP (held at the start configuration while walking).
    gpr = builder.AddNamedSystem("gpr_query", SampledGprQuerySystem(mpg, period=vcfg.period) if c.gpr_sampled
                                 else GprQuerySystem(mpg))
    dmp = builder.AddNamedSystem("dmp", DmpSystem(
        n_basis=mpg.n_basis, dof=mpg.dof, config=mpg.config,
        goal_filter_time_constant=c.goal_filter_time_constant, start_from_params_y0=False,
        restart_period=c.time_step))
    builder.Connect(estimate, gpr.GetInputPort("query"))
    builder.Connect(gpr.GetOutputPort("dmp_params"), dmp.GetInputPort("dmp_params"))
    start = builder.AddNamedSystem("arm_start", ConstantVectorSource(setup.theta_start))
    builder.Connect(start.get_output_port(), dmp.GetInputPort("y_start"))

    # Supervisor and stepping pattern.
    supervisor = builder.AddNamedSystem("supervisor", ReachSupervisor(ReachSupervisorConfig(
        box_lo=c.box_lo, box_hi=c.box_hi, inside_margin=w.inside_margin,
        variance_threshold=w.variance_threshold, done_phase=w.done_phase)))
    stepper = builder.AddNamedSystem("stepping_pattern", SteppingPattern(SteppingPatternConfig(
        step_duration=w.step_duration, pause_duration=w.pause_duration, step_length=w.step_length,
        max_turn=np.deg2rad(w.max_turn_deg), target_C=setup.box_center.tolist(),
        p_CW=(-np.asarray(HOAP3_P_WAIST_CHEST)).tolist())))
    builder.Connect(estimate, supervisor.GetInputPort("p_CO_estimated"))
    builder.Connect(gpr.GetOutputPort("variance"), supervisor.GetInputPort("variance"))
    builder.Connect(stepper.GetOutputPort("stepping"), supervisor.GetInputPort("stepping"))
    builder.Connect(dmp.GetOutputPort("phase"), supervisor.GetInputPort("phase"))
    builder.Connect(supervisor.GetOutputPort("walk"), stepper.GetInputPort("walk"))
    builder.Connect(estimate, stepper.GetInputPort("p_CO_estimated"))
    builder.Connect(supervisor.GetOutputPort("hold"), dmp.GetInputPort("restart"))

    # References of all 11 joints.
    left_hold = builder.AddNamedSystem("left_arm_hold", ConstantVectorSource(-setup.theta_start))
    zeros = builder.AddNamedSystem("left_arm_zero_velocity", ConstantVectorSource(np.zeros(4)))
    refs = {}
    for kind, parts in (("q", (stepper.GetOutputPort("q_base_desired"), dmp.GetOutputPort("y_desired"),
                               left_hold.get_output_port())),
                        ("v", (stepper.GetOutputPort("v_base_desired"), dmp.GetOutputPort("yd_desired"),
                               zeros.get_output_port()))):
        mux = builder.AddNamedSystem(f"{kind}_desired_mux", Multiplexer([3, 4, 4]))
        for i, port in enumerate(parts):
            builder.Connect(port, mux.get_input_port(i))
        port = mux.get_output_port(0)
        if not np.array_equal(P, np.eye(nq)):
            gain = builder.AddNamedSystem(f"{kind}_desired_order", MatrixGain(P))
            builder.Connect(port, gain.get_input_port())
            port = gain.get_output_port()
        builder.Connect(port, controller.GetInputPort(f"{kind}_desired"))
        refs[kind] = port

    period = c.time_step
    sinks = {"state": LogVectorOutput(plant.get_state_output_port(), builder, period),
             "q_desired": LogVectorOutput(refs["q"], builder, period),
             "mode": LogVectorOutput(supervisor.GetOutputPort("mode"), builder, period),
             "p_CO_true": LogVectorOutput(in_chest.GetOutputPort("p_BO"), builder, period),
             "p_CO_estimated": LogVectorOutput(estimate, builder, period),
             "valid": LogVectorOutput(vision.GetOutputPort("valid"), builder, period),
             "variance": LogVectorOutput(gpr.GetOutputPort("variance"), builder, period),
             "phase": LogVectorOutput(dmp.GetOutputPort("phase"), builder, period),
             "step_count": LogVectorOutput(stepper.GetOutputPort("step_count"), builder, period),
             "stepping": LogVectorOutput(stepper.GetOutputPort("stepping"), builder, period)}
    diagram = builder.Build()

    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    q0 = P @ np.concatenate([np.zeros(3), setup.theta_start, -setup.theta_start])
    plant.SetPositions(plant_context, q0)
    plant.SetVelocities(plant_context, np.zeros(nq))
    seed_vision_noise(vision, context)
    p_CO0 = np.asarray(w.object_W) - np.array([HOAP3_P_WAIST_CHEST[0], 0.0, HOAP3_WAIST_HEIGHT + HOAP3_P_WAIST_CHEST[2]])
    _set_vision_estimate(vision, context, setup.vision_error.estimate(p_CO0))
    dmp.SetInitialState(dmp.GetMyMutableContextFromRoot(context), y0=setup.theta_start)
    sup_context = supervisor.GetMyContextFromRoot(context)
    wall0 = time.perf_counter()
    simulator.Initialize()
    t_done = math.nan
    t = 0.0
    while t < w.max_time:
        t = min(t + 0.1, w.max_time)
        simulator.AdvanceTo(t)
        state = sup_context.get_discrete_state(0).CopyToVector()
        if state[0] >= 2:
            t_done = float(state[2])
            simulator.AdvanceTo(min(t_done + w.settle_time, w.max_time))
            break
    wall = time.perf_counter() - wall0
    state = sup_context.get_discrete_state(0).CopyToVector()
    logs = {name: sink.FindLog(context) for name, sink in sinks.items()}
    n = min(log.sample_times().size for log in logs.values())

    def data(name):
        return logs[name].data()[:, :n].T

    x = data("state")
    q_plant, v_plant = x[:, :nq], x[:, nq:]
    q = q_plant @ P  # back to [base, right, left]
    hand_C = hoap3_arm_fk(q[:, 3:7], side="right")
    chest_W, hand_W = _chest_and_hand_in_world(q, hand_C)
    return WalkRun(t=logs["state"].sample_times()[:n], q=q, v=v_plant @ P, q_desired=data("q_desired") @ P,
                   mode=data("mode")[:, 0], p_CO_true=data("p_CO_true"), p_CO_estimated=data("p_CO_estimated"),
                   valid=data("valid")[:, 0], variance=data("variance")[:, 0], phase=data("phase")[:, 0],
                   step_count=data("step_count")[:, 0], stepping=data("stepping")[:, 0], hand_C=hand_C,
                   hand_W=hand_W, chest_W=chest_W, object_W=np.asarray(w.object_W, dtype=float),
                   t_reach=float(state[1]), t_done=t_done, wall_seconds=wall)


# ============================================================================================
# Figures helpers (matplotlib Figure objects, no pyplot state)
# ============================================================================================


def _draw_rect(ax, lo, hi, axes=(1, 2), **kwargs):
    i, j = axes
    ax.plot([lo[i], hi[i], hi[i], lo[i], lo[i]], [lo[j], lo[j], hi[j], hi[j], lo[j]], **kwargs)


def _resample_by_arc_length(path, n: int = 100) -> np.ndarray:
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate(([0.0], np.cumsum(seg)))
    if s[-1] <= 0:
        return np.repeat(path[:1], n, axis=0)
    u = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(u, s, path[:, j]) for j in range(path.shape[1])])


def _path_distance(a, b) -> float:
    """Mean distance between two paths resampled at the same arc-length fractions (m)."""
    return float(np.mean(np.linalg.norm(_resample_by_arc_length(a) - _resample_by_arc_length(b), axis=1)))


def _frame_indices(run, period: float) -> np.ndarray:
    """For each camera frame k * period (k >= 0) inside the run, the index of the first logged
    sample after it. (A logger publishes at the end of a step, before the discrete updates at
    the same time: the sample at t = k * period still shows the state before frame k.)"""
    k = np.arange(int(np.floor(run.t[-1] / period - 1e-6)) + 1)
    return np.clip(np.searchsorted(run.t, k * period + 1e-7), 0, len(run.t) - 1)


def _round(d: dict, digits: int = 4) -> dict:
    return {k: (round(v, digits) if isinstance(v, float) else v) for k, v in d.items()}


# ============================================================================================
# 3.2a Training set and the choice of N
# ============================================================================================


def training_and_loo(setup: Setup, report: "Report | None" = None) -> dict:
    """The demonstrations, the vision-estimated queries and leave-one-out over N."""
    c = setup.config
    if setup.loo is None:
        setup.run_loo()
    loo = setup.loo
    demos = setup.demos
    lim = hoap3_arm_limits("right")
    theta_all = np.concatenate([d.theta_measured for d in demos])
    margin = np.rad2deg(np.minimum(theta_all - lim[:, 0], lim[:, 1] - theta_all).min(axis=0))
    deviations = []
    for d in demos:
        straight = setup.start + np.outer(np.linspace(0, 1, 200), d.target - setup.start)
        r = _resample_by_arc_length(d.p, 200)
        deviations.append(np.max(np.linalg.norm(r - straight, axis=1)))
    durations = np.array([d.duration for d in demos])
    dist = np.linalg.norm(setup.targets - setup.start, axis=1)
    e_sys = np.linalg.norm(setup.vision_error(setup.targets), axis=1)
    e_q = np.linalg.norm(setup.queries_vision - setup.targets, axis=1)
    grid_err = np.linalg.norm(setup.vision_error(setup.vision_error.calibration_grid()), axis=1)
    ik_residual = max(float(np.abs(fk_right(d.theta) - d.p).max()) for d in demos)
    sel = loo.scores_cartesian if loo.scores_cartesian is not None else loo.scores
    approximation = []
    if c.loo_approximation:  # each demonstration against its own DMP: the floor of the LOO score
        for n in loo.n_basis:
            params = encode_database(setup.db_vision, n_basis=n)
            approximation.append(1e3 * float(np.mean([
                trajectory_error(p, ex.t, ex.y, dt=c.dt, fk=fk_right)[1] for p, ex in zip(params, setup.db_vision)])))
    out = {
        "n_demos": len(demos),
        "lattice_shape": [int(n) for n in c.lattice_shape],
        "spacing_m": ((setup.box_hi - setup.box_lo) / (np.asarray(c.lattice_shape) - 1)).tolist(),
        "box_lo": setup.box_lo.tolist(), "box_hi": setup.box_hi.tolist(),
        "reach_distance_m": [float(dist.min()), float(dist.max())],
        "duration_s": [float(durations.min()), float(durations.max())],
        "samples_total": int(sum(len(d.t) for d in demos)),
        "ik_redraws": int(sum(d.redraws for d in demos)),
        "ik_max_residual_m": ik_residual,
        "path_deviation_from_straight_mm": {"mean": 1e3 * float(np.mean(deviations)),
                                            "max": 1e3 * float(np.max(deviations))},
        "joint_limit_margin_deg": margin.tolist(),
        "theta_start_deg": np.rad2deg(setup.theta_start).tolist(),
        "vision_systematic_error_mm": {"mean_training": 1e3 * float(e_sys.mean()),
                                       "max_training": 1e3 * float(e_sys.max()),
                                       "mean_workspace_grid": 1e3 * float(grid_err.mean())},
        "training_query_error_mm": {"mean": 1e3 * float(e_q.mean()), "max": 1e3 * float(e_q.max())},
        "vision_noise_std_mm": 1e3 * setup.vision_config.noise_std,
        "hyperparams_from": c.hyperparams_from,
        "hyperparams": _hp_dict(setup.hyperparams),
        "hyperparams_true_queries": _hp_dict(setup.hyperparams_true),
        "loo": {"n_basis": list(loo.n_basis), "score_cartesian_mm": (1e3 * loo.scores_cartesian).tolist(),
                "score_joint_rad": loo.scores.tolist(), "dmp_approximation_cartesian_mm": approximation,
                "duration_error_ms": (1e3 * loo.duration_errors.mean(axis=1)).tolist(),
                "chosen_n_basis": int(loo.chosen_n_basis), "argmin_n_basis": int(loo.n_basis[int(np.argmin(sel))]),
                "tolerance": loo.tolerance, "selected_on": loo.selected_on,
                "relative_spread": float(sel.max() / sel.min() - 1.0), "seconds": loo.seconds.tolist()},
        "n_basis_used": int(setup.chosen_n_basis()),
        "demo_seconds": setup.demo_seconds,
    }
    if report is not None:
        _training_report(setup, report, out)
    return out


def _hp_dict(hp) -> dict | None:
    if hp is None:
        return None
    return {"length_scales_m": np.asarray(hp.length_scales).tolist(), "sigma_f": float(hp.sigma_f),
            "sigma_n": float(hp.sigma_n)}


def _training_report(setup: Setup, report: "Report", out: dict) -> None:
    c = setup.config
    loo = out["loo"]
    approx = loo["dmp_approximation_cartesian_mm"]
    rows = ["| N | LOO Cartesian (mm) | LOO joint (rad) | duration error (ms) |"
            + (" DMP approximation of the demonstrations (mm) |" if approx else ""),
            "|---|---|---|---|" + ("---|" if approx else "")]
    for i, n in enumerate(loo["n_basis"]):
        mark = " **(chosen)**" if n == loo["chosen_n_basis"] else ""
        rows.append(f"| {n}{mark} | {loo['score_cartesian_mm'][i]:.4f} | {loo['score_joint_rad'][i]:.5f} | "
                    f"{loo['duration_error_ms'][i]:.1f} |" + (f" {approx[i]:.3f} |" if approx else ""))
    v = out["vision_systematic_error_mm"]
    dev = out["path_deviation_from_straight_mm"]
    report.add_section("3.2a HOAP-3 with vision: training set and the choice of N (Drake)", key="3.2a", markdown=(
        f"{out['n_demos']} synthetic kinesthetic demonstrations of the right arm. {setup.frame_text()}\n\n"
        f"Generator (seeded, `demo_seed` = {c.demo_seed}): minimum-jerk reach from the start to the end point, "
        f"duration ({c.duration_offset:g} s + {c.duration_per_metre:g} s/m x distance) x (1 +- "
        f"{c.duration_jitter:g} uniform) = {out['duration_s'][0]:.2f} to {out['duration_s'][1]:.2f} s for "
        f"{100 * out['reach_distance_m'][0]:.0f} to {100 * out['reach_distance_m'][1]:.0f} cm; a systematic "
        f"arc away from the shoulder ({100 * c.arc_fraction:g}% of the distance) plus smooth random deviations "
        f"(sum of {c.deviation_modes} sine modes of the minimum-jerk progress, at most "
        f"{100 * c.deviation_fraction:g}% of the distance across the reach and {100 * c.along_fraction:g}% "
        f"along it): largest distance from the straight line {dev['mean']:.1f} mm on average, {dev['max']:.1f} mm "
        f"at most. One IK rule (damped least squares, null space towards {_v(c.rest_posture_deg, 0)} deg, "
        f"tracked from the start configuration; largest residual {out['ik_max_residual_m']:.1e} m, "
        f"{out['ik_redraws']} redraws for joint limits), {c.sample_rate:g} Hz, then white encoder noise of "
        f"{1e3 * c.joint_noise_std:g} mrad on every joint; the DMP fit takes velocities and accelerations "
        f"from a Savitzky-Golay filter ({1e3 * c.derivative_window:g} ms, order {c.derivative_polyorder}). "
        f"Smallest distance to the joint limits: {_v(out['joint_limit_margin_deg'], 1)} deg.\n\n"
        f"Queries as the vision sees them: end point + systematic error e(p) + one frame of noise "
        f"({out['vision_noise_std_mm']:g} mm per axis). The error field (random Fourier features, length scale "
        f"{1e2 * setup.vision_config.bias_length_scale:g} cm) is calibrated to a mean |e| of "
        f"{1e3 * setup.vision_config.bias_mean_magnitude:g} mm over the training box: {v['mean_training']:.1f} mm "
        f"at the {out['n_demos']} end points (max {v['max_training']:.1f} mm); the training queries are "
        f"{out['training_query_error_mm']['mean']:.1f} mm from the true end points on average.\n\n"
        f"Kernel hyperparameters by marginal likelihood on the joint goals g (`hyperparams_from` = "
        f"{c.hyperparams_from}), shared by every DMP parameter: length scales "
        f"{_v(1e2 * np.asarray(out['hyperparams']['length_scales_m']), 1)} cm, sigma_n = "
        f"{out['hyperparams']['sigma_n']:.3f} (standardized).\n\n"
        f"Leave-one-out (Eqs. 17-18, closed-form GPR LOO, rollouts from each left-out demonstration's start):\n\n"
        + "\n".join(rows) + "\n\n"
        f"Chosen N = {loo['chosen_n_basis']} (smallest N within {100 * loo['tolerance']:.0f}% of the best "
        f"{loo['selected_on']} score; the best is at N = {loo['argmin_n_basis']}). The curve is flat: all N lie "
        f"within {100 * loo['relative_spread']:.2f}% of each other. The left-out demonstration's own random "
        f"deviations (up to {100 * c.deviation_fraction:g}% of the distance, independent from one demonstration "
        f"to the next) cannot be predicted from its neighbours by any N, and they dominate the score; the "
        f"smooth systematic part is captured by a few basis functions"
        + (f" (the DMP approximation error of the demonstrations themselves, the last column, falls from "
           f"{approx[0]:.2f} mm to {approx[-1]:.2f} mm, an order of magnitude below the LOO score)" if approx else "")
        + ". The paper's 27 came from real demonstrations, whose repeatable structure needed more basis "
        "functions."))
    fig = _figure(figsize=(14, 9))
    ax = fig.add_subplot(2, 2, 1, projection="3d")
    for d in setup.demos[::2]:
        ax.plot(*d.p.T, color="tab:blue", lw=0.5, alpha=0.7)
    ax.scatter(*setup.targets.T, color="tab:blue", s=5)
    ax.scatter(*setup.queries_vision.T, color="tab:red", s=5, label="vision-estimated queries")
    ax.scatter(*setup.start, color="k", s=30)
    _draw_box(ax, setup.box_lo, setup.box_hi, color="0.5", lw=0.6)
    _set_equal_3d(ax, np.vstack([setup.targets, setup.start]))
    ax.legend(fontsize=8)
    ax.set_title("(a) hand paths (every 2nd) and end points, CHEST frame")
    ax = fig.add_subplot(2, 2, 2)
    for d in setup.demos[::4]:
        ax.plot(d.t, np.rad2deg(d.theta_measured), lw=0.5)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("joint (deg)")
    ax.set_title("(b) measured joints of every 4th demonstration")
    ax = fig.add_subplot(2, 2, 3)
    sel = np.abs(setup.targets[:, 0] - np.median(setup.targets[:, 0])) < 0.01
    e = setup.queries_vision - setup.targets
    ax.quiver(setup.targets[sel, 1], setup.targets[sel, 2], e[sel, 1], e[sel, 2], angles="xy",
              scale_units="xy", scale=1.0, color="tab:red", width=0.004)
    ax.scatter(setup.targets[sel, 1], setup.targets[sel, 2], s=6, color="tab:blue")
    _draw_rect(ax, setup.box_lo, setup.box_hi, color="0.5", lw=0.6)
    ax.set_aspect("equal")
    ax.set_xlabel("y (m)")
    ax.set_ylabel("z (m)")
    ax.set_title("(c) vision error of the queries (y-z, middle x plane, true scale)")
    ax = fig.add_subplot(2, 2, 4)
    ax.plot(loo["n_basis"], loo["score_cartesian_mm"], "o-", color="tab:green")
    ax.axvline(loo["chosen_n_basis"], color="0.5", ls="--")
    ax.set_xlabel("number of basis functions N")
    ax.set_ylabel("LOO Cartesian score (mm)")
    ax.set_title("(d) leave-one-out (Eqs. 17-18)")
    fig.tight_layout()
    report.add_figure("fig32a_training_set", fig, caption=(
        "Sec. 3.2 training set: synthetic kinesthetic demonstrations of the right arm (a, b), the systematic "
        "vision error of their queries (c) and leave-one-out over N (d)."))
    report.add_comparison_row("demonstrations", "140, end points ~5 cm apart in 30 x 30 x 10 cm",
                              f"{out['n_demos']}, {100 * out['spacing_m'][1]:.0f} cm apart in "
                              f"{' x '.join(f'{100 * (h - l):.0f}' for l, h in zip(setup.box_lo, setup.box_hi))} cm",
                              "workspace scaled by 0.6 (arm reach)")
    report.add_comparison_row("vision error (systematic, mean)", "1.8 cm",
                              f"{v['mean_training'] / 10:.2f} cm (+ {out['vision_noise_std_mm']:g} mm noise per axis)",
                              "model calibrated to the paper's mean")
    report.add_comparison_row("N chosen by leave-one-out", "27", f"{loo['chosen_n_basis']}",
                              f"LOO flat within {100 * loo['relative_spread']:.1f}% over N = "
                              f"{loo['n_basis'][0]}..{loo['n_basis'][-1]}")
    report.add_results("3.2a", out)


# ============================================================================================
# 3.2b Static object
# ============================================================================================


def _static_motion(p) -> ObjectMotionConfig:
    return ObjectMotionConfig(waypoints=[list(map(float, p))], times=[0.0])


def static_object(setup: Setup, report: "Report | None" = None) -> dict:
    """A static object in the workspace: the closed-loop reach and its nearest demonstrations."""
    c = setup.config
    p = np.asarray(c.static_object, dtype=float)
    run = simulate_arm(setup, motion=_static_motion(p))
    metrics = reach_metrics(run, c.time_step)
    variants = {}
    if c.compare_filters:
        for name, kw in (("no_filter", dict(goal_filter_time_constant=0.0)),
                         ("goal_and_query_filter",
                          dict(query_filter_time_constant=c.compare_query_filter_time_constant))):
            variants[name] = _round(reach_metrics(simulate_arm(setup, motion=_static_motion(p), **kw), c.time_step))
    nearest = setup.nearest_demos(p, c.nearest_demos)
    gen_path = run.hand
    d_gen = [_path_distance(gen_path, setup.demos[i].p) for i in nearest]
    d_pairs = [_path_distance(setup.demos[i].p, setup.demos[j].p) for a, i in enumerate(nearest)
               for j in nearest[a + 1:]]
    far = np.argsort(np.linalg.norm(setup.targets - p, axis=1))[-c.nearest_demos:]
    d_far = [_path_distance(gen_path, setup.demos[i].p) for i in far]
    out = {"object": p.tolist(), "inside_box": bool(setup.inside(p)), **_round(metrics),
           "nearest_demos": nearest.tolist(),
           "nearest_end_point_distance_mm": (1e3 * np.linalg.norm(setup.targets[nearest] - p, axis=1)).tolist(),
           "path_distance_to_nearest_mm": 1e3 * float(np.mean(d_gen)),
           "path_distance_between_nearest_mm": 1e3 * float(np.mean(d_pairs)) if d_pairs else float("nan"),
           "path_distance_to_farthest_mm": 1e3 * float(np.mean(d_far)),
           "variants": variants,
           "log": _save_log(setup, "static", run.arrays())}
    if report is not None:
        _static_report(setup, report, out, run, nearest)
    return out


def _static_variants_text(out) -> str:
    v = out["variants"]
    if not v:
        return ""
    q = v["goal_and_query_filter"]
    return (
        f"The goal filter has a cost at the start. Every camera frame changes the GPR's goal and, with it, "
        f"the weights; in this DMP (Ude's form, no (g - y0) factor in f) the weights encode -alpha_z beta_z "
        f"(g - y0) at x = 1, so when only g is filtered the weights change at once and the spring lags: a goal "
        f"change dg gives an initial acceleration of about -alpha_z beta_z dg / tau^2, away from the new goal. "
        f"The largest deviation of the hand from the original plan in the first 0.3 s is "
        f"{out['start_deviation_from_plan_mm']:.1f} mm with the goal filter, {v['no_filter']['start_deviation_from_plan_mm']:.1f} "
        f"mm without any filter and {q['start_deviation_from_plan_mm']:.1f} mm with a low-pass on the query instead "
        f"(which changes every parameter consistently); final errors {out['final_error_mm']:.2f}, "
        f"{v['no_filter']['final_error_mm']:.2f} and {q['final_error_mm']:.2f} mm.\n\n")


def _static_report(setup, report, out, run, nearest):
    c = setup.config
    report.add_section("3.2b Static object: closed-loop reach with vision", key="3.2b", markdown=(
        f"Diagram: ObjectMotionSource (static) -> NoisyVision (30 Hz, systematic error + noise) -> "
        f"{'SampledGprQuerySystem' if c.gpr_sampled else 'GprQuerySystem'} (N = {setup.chosen_n_basis()}) -> "
        f"DmpSystem (goal filter T_g = {c.goal_filter_time_constant:g} s; Euler at {1e3 * c.time_step:g} ms) -> "
        f"joint impedance controller -> MultibodyPlant (HOAP-3 chest + right arm, {1e3 * c.time_step:g} ms), "
        f"Drake VectorLogSinks at 1 ms. Object at {_v(out['object'])} m, between the demonstrations.\n\n"
        f"* final hand-object distance **{out['final_error_mm']:.2f} mm** after {out['duration_s']:.2f} s "
        f"(tau = {out['tau_final_s']:.2f} s), while the vision's estimate is {out['final_vision_error_mm']:.1f} mm "
        f"off: the GPR has learned the systematic part of the vision error;\n"
        f"* peak joint velocity {out['peak_joint_velocity_rad_s']:.2f} rad/s, peak hand speed "
        f"{out['peak_hand_speed_m_s']:.2f} m/s, peak torque {out['peak_actuation_Nm']:.2f} N m (limit 3 N m);\n"
        f"* similarity to the demonstrations (mean distance between paths resampled by arc length): "
        f"{out['path_distance_to_nearest_mm']:.1f} mm to the {len(nearest)} nearest demonstrations (end points "
        f"{min(out['nearest_end_point_distance_mm']):.0f} to {max(out['nearest_end_point_distance_mm']):.0f} mm "
        f"away), which differ from each other by {out['path_distance_between_nearest_mm']:.1f} mm; "
        f"{out['path_distance_to_farthest_mm']:.0f} mm to the farthest ones.\n\n"
        + _static_variants_text(out) +
        f"Wall time {out['wall_s']:.2f} s for {out['duration_s']:.2f} s simulated "
        f"({out['realtime_factor']:.1f}x real time)."))
    fig = _figure(figsize=(14, 5.5))
    for k, (axes, names) in enumerate((((1, 2), ("y", "z")), ((0, 2), ("x", "z")))):
        ax = fig.add_subplot(1, 3, k + 1)
        for n, i in enumerate(nearest):
            d = setup.demos[i]
            ax.plot(d.p[:, axes[0]], d.p[:, axes[1]], color="tab:blue", lw=0.8,
                    label="nearest demonstrations" if n == 0 else None)
        ax.plot(run.hand[:, axes[0]], run.hand[:, axes[1]], color="tab:green", lw=2.0, label="generated (closed loop)")
        ax.scatter(*np.asarray(out["object"])[list(axes)], color="k", marker="x", s=50, label="object (true)", zorder=5)
        ax.scatter(run.query[::33, axes[0]], run.query[::33, axes[1]], color="tab:red", s=6,
                   label="vision estimates")
        _draw_rect(ax, setup.box_lo, setup.box_hi, axes=axes, color="0.6", lw=0.6)
        ax.set_aspect("equal")
        ax.set_xlabel(f"{names[0]} (m)")
        ax.set_ylabel(f"{names[1]} (m)")
        ax.set_title(f"({'ab'[k]}) hand paths, {names[0]}-{names[1]} plane")
        if k == 0:
            ax.legend(fontsize=7)
    ax = fig.add_subplot(1, 3, 3)
    for i in nearest:
        d = setup.demos[i]
        ax.plot(d.t, np.rad2deg(d.theta_measured), color="tab:blue", lw=0.6)
    ax.plot(run.t, np.rad2deg(run.q), color="tab:green", lw=1.6)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("joints (deg)")
    ax.set_title("(c) joints: generated (green), nearest demonstrations (blue)")
    fig.tight_layout()
    report.add_figure("fig32b_static_object", fig, caption=(
        "Static object: the closed-loop hand path (green) with the nearest demonstrations (blue), the object "
        "(x) and the vision estimates (red, every frame)."))
    report.add_results("3.2b", out)


# ============================================================================================
# 3.2c Accuracy map
# ============================================================================================


def accuracy_map(setup: Setup, report: "Report | None" = None) -> dict:
    """||FK(g(q)) - p|| on a grid of the workspace, the systematic vision error learned or not."""
    c = setup.config
    grid = grid_points(setup.box_lo, setup.box_hi, c.accuracy_spacing)
    rng = np.random.default_rng([c.query_seed, 2])
    seen_clean = setup.vision_error.estimate(grid)
    seen = seen_clean + setup.vision_config.noise_std * rng.standard_normal(grid.shape)

    def goal_error(which, queries):
        V = setup.mpg(which).query_vector(queries)
        return np.linalg.norm(fk_right(V[:, 1:5]) - grid, axis=1)

    cases = {
        "learned": ("vision", seen, "MPG trained on vision estimates, queried with vision estimates"),
        "not_learned": ("true", seen, "MPG trained on true end points, queried with vision estimates"),
        "learned_noise_free": ("vision", seen_clean, "as 'learned', the online query without noise"),
        "not_learned_noise_free": ("true", seen_clean, "as 'not learned', the online query without noise"),
        "no_vision": ("true", grid, "MPG trained on and queried with true positions (GPR alone)"),
    }
    if c.compare_hyperparams_from:
        cases["learned_hp_compare"] = ("vision_compare", seen, f"as 'learned', hyperparameters from "
                                       f"'{c.compare_hyperparams_from}'")
        cases["no_vision_hp_compare"] = ("true_compare", grid, f"as 'no vision', hyperparameters from "
                                         f"'{c.compare_hyperparams_from}'")
    errors = {name: goal_error(which, q) for name, (which, q, _) in cases.items()}
    vision_err = np.linalg.norm(seen - grid, axis=1)
    vision_sys = np.linalg.norm(seen_clean - grid, axis=1)
    out = {"n_points": int(len(grid)), "spacing_m": c.accuracy_spacing,
           "grid_shape": [int(np.unique(grid[:, i]).size) for i in range(3)],
           "vision_error_mm": {"mean": 1e3 * float(vision_err.mean()), "max": 1e3 * float(vision_err.max())},
           "vision_systematic_error_mm": {"mean": 1e3 * float(vision_sys.mean()), "max": 1e3 * float(vision_sys.max())},
           "cases": {name: {"mean_mm": 1e3 * float(e.mean()), "median_mm": 1e3 * float(np.median(e)),
                            "max_mm": 1e3 * float(e.max()), "description": cases[name][2]}
                     for name, e in errors.items()},
           "learned_fraction": float(1.0 - errors["learned"].mean() / errors["not_learned"].mean())}
    if report is not None:
        _accuracy_report(setup, report, out, grid, errors)
    return out


def _accuracy_report(setup, report, out, grid, errors):
    c = setup.config
    rows = ["| case | mean (mm) | median (mm) | max (mm) |", "|---|---|---|---|",
            f"| vision estimate itself (systematic + noise) | {out['vision_error_mm']['mean']:.2f} | | "
            f"{out['vision_error_mm']['max']:.2f} |",
            f"| vision estimate, systematic part only | {out['vision_systematic_error_mm']['mean']:.2f} | | "
            f"{out['vision_systematic_error_mm']['max']:.2f} |"]
    for name, case in out["cases"].items():
        rows.append(f"| {name}: {case['description']} | {case['mean_mm']:.2f} | {case['median_mm']:.2f} | "
                    f"{case['max_mm']:.2f} |")
    learned, not_learned = out["cases"]["learned"], out["cases"]["not_learned"]
    text = (f"Goal error ||FK(g(q)) - p|| of the GPR's generalized goal g at {out['n_points']} test points "
            f"(a {100 * c.accuracy_spacing:g} cm grid, {' x '.join(map(str, out['grid_shape']))}, in the training box), "
            f"the query q being what the vision sees of the true position p (systematic error + one frame of "
            f"noise, seeded), N = {setup.chosen_n_basis()}.\n\n" + "\n".join(rows) + "\n\n"
            f"With the systematic error learned the goal is {learned['mean_mm']:.1f} mm from the object on average "
            f"(paper: 7.3 mm with real data), against {not_learned['mean_mm']:.1f} mm when the MPG was trained on the "
            f"true end points: the GPR removes {100 * out['learned_fraction']:.0f}% of the error, because the same "
            f"vision produced its training queries, so it maps 'what vision says' to 'where the hand went'. What "
            f"it cannot learn is the frame-to-frame noise (the noise-free rows) and the interpolation error "
            f"between demonstrations (the 'no vision' row).")
    if "learned_hp_compare" in out["cases"]:
        cmp_ = out["cases"]["learned_hp_compare"]
        text += (f" With the kernel hyperparameters estimated on (tau, g) as in Sec. 3.1 the learned error is "
                 f"{cmp_['mean_mm']:.1f} mm and the GPR alone {out['cases']['no_vision_hp_compare']['mean_mm']:.2f} mm "
                 f"instead of {out['cases']['no_vision']['mean_mm']:.2f} mm: the random scatter of the demonstrated "
                 f"durations is then explained as noise, and the shared kernel over-smooths the goals.")
    report.add_section("3.2c Accuracy map: learning the systematic vision error", key="3.2c", markdown=text)
    xs = np.unique(grid[:, 0])
    ys, zs = np.unique(grid[:, 1]), np.unique(grid[:, 2])
    vmax = float(np.percentile(np.concatenate([errors["learned"], errors["not_learned"]]), 99)) * 1e3
    fig = _figure(figsize=(2.6 * len(xs) + 1, 6.2))
    axes_list = []
    for r, name in enumerate(("learned", "not_learned")):
        for k, x in enumerate(xs):
            ax = fig.add_subplot(2, len(xs), r * len(xs) + k + 1)
            sel = np.abs(grid[:, 0] - x) < 1e-9
            img = np.full((len(zs), len(ys)), np.nan)
            iy = np.searchsorted(ys, grid[sel, 1] - 1e-9)
            iz = np.searchsorted(zs, grid[sel, 2] - 1e-9)
            img[iz, iy] = 1e3 * errors[name][sel]
            im = ax.imshow(img, origin="lower", extent=(ys[0], ys[-1], zs[0], zs[-1]), vmin=0, vmax=vmax,
                           cmap="viridis", aspect="equal")
            ax.set_title(f"{'learned' if r == 0 else 'not learned'}, x = {x:.3f}", fontsize=8)
            ax.tick_params(labelsize=6)
            if k == 0:
                ax.set_ylabel("z (m)", fontsize=8)
            if r == 1:
                ax.set_xlabel("y (m)", fontsize=8)
            axes_list.append(ax)
    fig.colorbar(im, ax=axes_list, shrink=0.8, label="||FK(g) - p|| (mm)")
    report.add_figure("fig32c_accuracy_map", fig, caption=(
        f"Accuracy map, one panel per plane of the box's thin axis (x, the reach direction; the paper's "
        f"'z planes'): top, MPG trained on vision-estimated queries (systematic error learned, mean "
        f"{learned['mean_mm']:.1f} mm); bottom, trained on true end points (not learned, "
        f"{not_learned['mean_mm']:.1f} mm); both queried with vision estimates."))
    # The paper's presentation: one map per z plane (here every 3rd 1 cm plane, x-y maps).
    z_planes = zs[::3] if len(zs) > 7 else zs
    fig = _figure(figsize=(1.9 * len(z_planes) + 1, 5.2))
    axes_list = []
    for r, name in enumerate(("learned", "not_learned")):
        for k, z in enumerate(z_planes):
            ax = fig.add_subplot(2, len(z_planes), r * len(z_planes) + k + 1)
            sel = np.abs(grid[:, 2] - z) < 1e-9
            img = np.full((len(ys), len(xs)), np.nan)
            img[np.searchsorted(ys, grid[sel, 1] - 1e-9), np.searchsorted(xs, grid[sel, 0] - 1e-9)] = \
                1e3 * errors[name][sel]
            im = ax.imshow(img, origin="lower", extent=(xs[0], xs[-1], ys[0], ys[-1]), vmin=0, vmax=vmax,
                           cmap="viridis", aspect="equal")
            ax.set_title(f"{'learned' if r == 0 else 'not learned'}, z = {z:+.2f}", fontsize=7)
            ax.tick_params(labelsize=5)
            if k == 0:
                ax.set_ylabel("y (m)", fontsize=7)
            if r == 1:
                ax.set_xlabel("x (m)", fontsize=7)
            axes_list.append(ax)
    fig.colorbar(im, ax=axes_list, shrink=0.8, label="||FK(g) - p|| (mm)")
    report.add_figure("fig32c_accuracy_map_z", fig, caption=(
        "The same maps per z plane (x-y maps; every 3rd 1 cm plane), as the paper presents them."))
    report.add_comparison_row("GPR goal accuracy on a 1 cm grid", "7.3 mm (real data)",
                              f"{learned['mean_mm']:.1f} mm (not learned: {not_learned['mean_mm']:.1f} mm)",
                              f"vision error itself {out['vision_error_mm']['mean']:.1f} mm")
    report.add_results("3.2c", out)


# ============================================================================================
# 3.2d Moving object (Fig. 10)
# ============================================================================================


def _cached_run(setup: Setup, key: str, make):
    if key not in setup.runs:
        setup.runs[key] = make()
    return setup.runs[key]


def moving_object(setup: Setup, report: "Report | None" = None) -> dict:
    """The object moves during the reach; the GPR goal follows the vision estimate."""
    c = setup.config
    motion = c.moving
    variants = {"goal_filter": dict()}
    if c.compare_filters:
        variants["no_filter"] = dict(goal_filter_time_constant=0.0)
        variants["goal_and_query_filter"] = dict(query_filter_time_constant=c.compare_query_filter_time_constant)
    runs = {name: _cached_run(setup, f"moving_{name}", lambda kw=kw: simulate_arm(setup, motion=motion, **kw))
            for name, kw in variants.items()}
    metrics = {name: _round(reach_metrics(run, c.time_step)) for name, run in runs.items()}
    run = runs["goal_filter"]
    plan = run.initial_params
    t_plan, y_plan, _, _ = rollout(plan, dt=c.time_step, duration=run.t[-1], y0=run.q0)
    plan_hand = fk_right(y_plan)
    static_end = plan_hand[-1]
    p_end = run.p_true[-1]
    out = {"waypoints": motion.waypoints, "times": motion.times,
           "object_travel_mm": 1e3 * float(np.linalg.norm(np.subtract(motion.waypoints[-1], motion.waypoints[0]))),
           "original_plan_final_error_mm": 1e3 * float(np.linalg.norm(static_end - p_end)),
           "variants": metrics, "goal_filter_time_constant": c.goal_filter_time_constant,
           "query_filter_time_constant": c.compare_query_filter_time_constant,
           "log": _save_log(setup, "moving", run.arrays())}
    if report is not None:
        _moving_report(setup, report, out, runs, plan_hand, t_plan)
    return out


def _moving_report(setup, report, out, runs, plan_hand, t_plan):
    c = setup.config
    m = out["variants"]
    names = {"goal_filter": f"goal filter T_g = {c.goal_filter_time_constant:g} s (default)",
             "no_filter": "no filter",
             "goal_and_query_filter": f"goal filter + query low-pass {c.compare_query_filter_time_constant:g} s"}
    keys = [("final_error_mm", "final hand-object distance (mm)", 2),
            ("time_within_1cm_s", "time until within 1 cm for good (s)", 2),
            ("start_deviation_from_plan_mm", "largest deviation from the original plan in the first 0.3 s (mm)", 1),
            ("peak_joint_velocity_rad_s", "peak joint velocity (rad/s)", 2),
            ("peak_hand_speed_m_s", "peak hand speed (m/s)", 2),
            ("max_q_desired_step_mrad", "largest step of q_desired per ms (mrad)", 2),
            ("max_q_desired_step_over_peak_velocity", "... / (peak commanded velocity x 1 ms)", 3),
            ("peak_commanded_jerk_rad_s3", "peak commanded joint jerk (rad/s^3)", 0),
            ("rms_commanded_jerk_rad_s3", "RMS commanded joint jerk (rad/s^3)", 0),
            ("max_goal_step_mm", "largest step of FK(g) between frames (mm)", 1),
            ("peak_actuation_Nm", "peak torque (N m)", 2)]
    header = "| | " + " | ".join(names[k] for k in m) + " |"
    rows = [header, "|---" * (1 + len(m)) + "|"]
    for key, label, digits in keys:
        rows.append(f"| {label} | " + " | ".join(f"{m[k][key]:.{digits}f}" for k in m) + " |")
    g = m["goal_filter"]
    text = (
        f"The object moves {out['object_travel_mm']:.0f} mm (minimum jerk, {out['times'][0]:g} to "
        f"{out['times'][-1]:g} s) while the hand reaches for it. The vision re-estimates it every frame (30 Hz); "
        f"the GPR (query port = the vision estimate) recomputes the DMP's goal, duration and weights, which "
        f"the running DMP uses from then on (the phase goes on); its goal filter smooths the goal. After the "
        f"generalized duration the critically damped system finishes the reach. The original plan (the DMP "
        f"generalized at the start, rolled out without adaptation) would end {out['original_plan_final_error_mm']:.0f} mm "
        f"from the object's final position; the adapted reach ends **{g['final_error_mm']:.2f} mm** from it.\n\n"
        + "\n".join(rows) + "\n\n"
        f"No jumps in the commanded position: q_desired is the DMP's continuous state, so its largest change "
        f"per 1 ms step is the peak commanded velocity times 1 ms (ratio {g['max_q_desired_step_over_peak_velocity']:.3f}), "
        f"{g['max_q_desired_step_mrad']:.2f} mrad, although the GPR goal moves by up to "
        f"{g['max_goal_step_mm']:.0f} mm from one frame to the next (object motion + vision noise). The commanded "
        f"acceleration still steps at the frames, when the GPR changes the duration and the weights (the goal "
        f"filter acts only on g): that is the peak jerk (Delta a / 1 ms).")
    if "goal_and_query_filter" in m:
        text += (f" The goal filter lowers the RMS jerk from {m['no_filter']['rms_commanded_jerk_rad_s3']:.0f} to "
                 f"{g['rms_commanded_jerk_rad_s3']:.0f} rad/s^3 but, filtering g without the weights, it bends the "
                 f"start of the reach (3.2b); a low-pass on the query (last column, an option of the experiment) makes "
                 f"every DMP parameter continuous: RMS jerk {m['goal_and_query_filter']['rms_commanded_jerk_rad_s3']:.0f} "
                 f"rad/s^3, at the price of {1e3 * c.compare_query_filter_time_constant:.0f} ms more lag.")
    report.add_section("3.2d Moving object: on-line adaptation (Fig. 10)", key="3.2d", markdown=text)
    run = runs["goal_filter"]
    fig = _figure(figsize=(14, 9))
    ax = fig.add_subplot(2, 2, 1)
    ax.plot(run.p_true[:, 1], run.p_true[:, 2], "k-", lw=2, label="object path (true)")
    fr = _frame_indices(run, setup.vision_config.period)
    ax.scatter(run.query[fr, 1], run.query[fr, 2], s=6, color="tab:red", label="vision estimates (frames)")
    ax.plot(plan_hand[:, 1], plan_hand[:, 2], "--", color="tab:blue", lw=1.5, label="original plan")
    ax.plot(run.hand[:, 1], run.hand[:, 2], color="tab:green", lw=2, label="adapted motion (hand)")
    ax.plot(*fk_right(run.filtered_goal)[:, 1:].T, color="tab:orange", lw=1, label="FK(filtered goal)")
    _draw_rect(ax, setup.box_lo, setup.box_hi, axes=(1, 2), color="0.6", lw=0.6)
    ax.set_aspect("equal")
    ax.set_xlabel("y (m)")
    ax.set_ylabel("z (m)")
    ax.legend(fontsize=7)
    ax.set_title("(a) front view (y-z), CHEST frame")
    ax = fig.add_subplot(2, 2, 2)
    for j, name in enumerate("xyz"):
        color = ("tab:blue", "tab:orange", "tab:purple")[j]
        ax.plot(run.t, run.p_true[:, j], color=color, lw=2, label=f"object {name}")
        ax.plot(run.t, run.hand[:, j], color=color, lw=1, ls="-.", label=f"hand {name}")
        ax.plot(t_plan, plan_hand[:, j], color=color, lw=1, ls=":")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("m")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title("(b) object, hand (dash-dot), original plan (dotted)")
    ax = fig.add_subplot(2, 2, 3)
    for name, r in runs.items():
        ax.plot(r.t, np.rad2deg(r.q_desired[:, 1]), lw=1.2, label=names[name])
    ax.set_xlabel("t (s)")
    ax.set_ylabel("shoulder roll q_desired (deg)")
    ax.legend(fontsize=7)
    ax.set_title("(c) commanded shoulder abduction")
    ax = fig.add_subplot(2, 2, 4)
    for name, r in runs.items():
        ax.plot(r.t, 1e3 * np.linalg.norm(r.hand - r.p_true, axis=1), lw=1.2, label=names[name])
    ax.set_yscale("log")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("hand-object distance (mm)")
    ax.legend(fontsize=7)
    ax.set_title("(d) distance to the moving object")
    fig.tight_layout()
    report.add_figure("fig32d_moving_object", fig, caption=(
        "Fig. 10 analog: the object moves during the reach; object path, vision estimates, the original plan "
        "and the adapted motion (a, b); commanded joint and hand-object distance with and without filters (c, d)."))
    report.add_comparison_row("moving object: hand ends on it", "yes (Fig. 10)",
                              f"{g['final_error_mm']:.1f} mm after {out['object_travel_mm']:.0f} mm of motion",
                              f"largest q_desired step {g['max_q_desired_step_mrad']:.2f} mrad/ms")
    report.add_results("3.2d", out)


# ============================================================================================
# 3.2e Walking towards an object outside the workspace
# ============================================================================================


def walk_and_reach(setup: Setup, report: "Report | None" = None) -> dict:
    """The full HOAP-3 walks towards an object outside the workspace, then reaches it."""
    run = simulate_walking(setup)
    k = int(np.searchsorted(run.t, run.t_reach)) if np.isfinite(run.t_reach) else len(run.t) - 1
    k = min(k, len(run.t) - 1)
    p0 = run.p_CO_true[0]
    steps_end = np.flatnonzero(np.diff(run.stepping) < 0) + 1
    lo, hi = setup.box_lo, setup.box_hi
    inside_margin = float(np.min(np.minimum(run.p_CO_true[k] - lo, hi - run.p_CO_true[k])))
    out = {"object_W": run.object_W.tolist(),
           "object_C_start": p0.tolist(),
           "start_outside_by_mm": 1e3 * float(np.linalg.norm(np.maximum(0, np.maximum(lo - p0, p0 - hi)))),
           "start_variance": float(run.variance[0]),
           "t_reach_s": run.t_reach, "t_done_s": run.t_done,
           "steps": int(run.step_count[-1]),
           "base_final": run.q[-1, :3].tolist(),
           "object_C_at_reach": run.p_CO_true[k].tolist(),
           "inside_at_reach": bool(setup.inside(run.p_CO_true[k])),
           "inside_margin_at_reach_mm": 1e3 * inside_margin,
           "variance_at_reach": float(run.variance[k]),
           "base_moved_during_reach_mm": 1e3 * float(np.max(np.linalg.norm(run.q[k:, :2] - run.q[k, :2], axis=1))),
           "arm_deviation_while_walking_mrad": 1e3 * float(np.max(np.abs(run.q[:k, 3:7] - setup.theta_start))),
           "left_arm_deviation_mrad": 1e3 * float(np.max(np.abs(run.q[:, 7:11] + setup.theta_start))),
           "final_error_mm": 1e3 * float(np.linalg.norm(run.hand_C[-1] - run.p_CO_true[-1])),
           "final_error_world_mm": 1e3 * float(np.linalg.norm(run.hand_W[-1] - run.object_W)),
           "peak_base_speed_m_s": float(np.max(np.linalg.norm(run.v[:, :2], axis=1))),
           "duration_s": float(run.t[-1]), "wall_s": run.wall_seconds,
           "realtime_factor": float(run.t[-1] / run.wall_seconds),
           "step_end_times_s": run.t[steps_end].tolist(),
           "log": _save_log(setup, "walking", run.arrays())}
    if report is not None:
        _walking_report(setup, report, out, run, k)
    return out


def _walking_report(setup, report, out, run, k):
    c = setup.config
    w = c.walking
    report.add_section("3.2e Object outside the workspace: walk, then reach", key="3.2e", markdown=(
        f"Full HOAP-3 model (planar base joints hoap3_base_x/y/yaw, both arms; 11 joints under one joint "
        f"impedance controller, the base position-controlled with stiffness {_v(w.base_stiffness, 0)}). The "
        f"object is at {_v(out['object_W'], 2)} m in world, {_v(out['object_C_start'])} m in the CHEST frame: "
        f"{out['start_outside_by_mm']:.0f} mm outside the training box, normalized GPR variance "
        f"{out['start_variance']:.2f} (threshold {w.variance_threshold:g}). Vision reports the object in the "
        f"CHEST frame (PointInBodyFrame of the plant's body poses -> NoisyVision) as the robot moves.\n\n"
        f"ReachSupervisor (discrete mode WALK -> REACH -> DONE, every 10 ms): WALK while the estimate is outside "
        f"the box shrunk by {1e3 * w.inside_margin:g} mm or the variance is above the threshold; the DMP is held "
        f"at the start configuration (its restart input), the SteppingPattern steps: {w.step_duration:g} s steps, "
        f"{w.pause_duration:g} s pauses, at most {100 * w.step_length:g} cm and {w.max_turn_deg:g} deg each, "
        f"minimum-jerk profiles of x, y, yaw, each step aimed (from the latest estimate) at bringing the object "
        f"to the centre of the box. A step is never cut short: the supervisor switches only while the base "
        f"stands.\n\n"
        f"* {out['steps']} steps; REACH at t = {out['t_reach_s']:.2f} s with the object "
        f"{'inside' if out['inside_at_reach'] else 'OUTSIDE'} the box ({out['inside_margin_at_reach_mm']:.0f} mm "
        f"from its nearest face, variance {out['variance_at_reach']:.1e}); base at x = {out['base_final'][0]:.3f} m, "
        f"y = {out['base_final'][1]:.3f} m, yaw = {np.rad2deg(out['base_final'][2]):.1f} deg;\n"
        f"* while walking (peak base speed {out['peak_base_speed_m_s']:.2f} m/s) the arms held their postures to "
        f"{out['arm_deviation_while_walking_mrad']:.1f} mrad (right) and {out['left_arm_deviation_mrad']:.1f} mrad (left);\n"
        f"* DONE (grasp) at t = {out['t_done_s']:.2f} s; final hand-object distance **{out['final_error_mm']:.2f} mm**.\n\n"
        f"Wall time {out['wall_s']:.2f} s for {out['duration_s']:.2f} s ({out['realtime_factor']:.1f}x real time)."))
    fig = _figure(figsize=(14, 5.5))
    ax = fig.add_subplot(1, 3, 1)
    waist = run.q[:, :2]
    ax.plot(waist[:, 0], waist[:, 1], color="0.3", lw=1.5, label="waist (base x, y)")
    ends = [0] + [int(np.searchsorted(run.t, t)) for t in out["step_end_times_s"]]
    ax.scatter(waist[ends, 0], waist[ends, 1], color="0.3", s=15, zorder=4, label="after each step")
    ax.plot(run.chest_W[:, 0], run.chest_W[:, 1], color="tab:blue", lw=1, label="chest")
    ax.plot(run.hand_W[:, 0], run.hand_W[:, 1], color="tab:green", lw=1.5, label="right hand")
    ax.scatter(*run.object_W[:2], color="k", marker="x", s=60, label="object", zorder=5)
    for idx, style in ((0, ":"), (k, "-")):
        yaw = run.q[idx, 2]
        R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        corners = np.array([[setup.box_lo[0], setup.box_lo[1]], [setup.box_hi[0], setup.box_lo[1]],
                            [setup.box_hi[0], setup.box_hi[1]], [setup.box_lo[0], setup.box_hi[1]],
                            [setup.box_lo[0], setup.box_lo[1]]])
        world = run.chest_W[idx, :2] + corners @ R.T
        ax.plot(world[:, 0], world[:, 1], color="tab:red", ls=style, lw=1,
                label="workspace at start" if idx == 0 else "workspace at REACH")
    ax.set_aspect("equal")
    ax.set_xlabel("world x (m)")
    ax.set_ylabel("world y (m)")
    ax.legend(fontsize=7)
    ax.set_title("(a) top view")
    ax = fig.add_subplot(1, 3, 2)
    for j, name in enumerate("xyz"):
        color = ("tab:blue", "tab:orange", "tab:purple")[j]
        ax.plot(run.t, run.p_CO_true[:, j], color=color, lw=1.5, label=f"object {name} (C)")
        ax.axhspan(setup.box_lo[j], setup.box_hi[j], color=color, alpha=0.08)
    ax.axvline(out["t_reach_s"], color="k", ls="--", lw=0.8)
    ax.axvline(out["t_done_s"], color="k", ls=":", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("m (CHEST frame)")
    ax.legend(fontsize=7)
    ax.set_title("(b) object in the CHEST frame; box ranges shaded")
    ax = fig.add_subplot(1, 3, 3)
    ax.fill_between(run.t, 0, 0.15 * run.stepping, color="0.8", step="post", label="stepping")
    ax.plot(run.t, run.mode, color="k", lw=1.2, label="mode (0 WALK, 1 REACH, 2 DONE)")
    ax.plot(run.t, np.clip(run.variance, 0, 1), color="tab:red", lw=1, label="normalized GPR variance")
    ax.set_ylim(-0.05, 2.6)
    ax2 = ax.twinx()
    ax2.plot(run.t, 1e3 * np.linalg.norm(run.hand_C - run.p_CO_true, axis=1), color="tab:green", lw=1.2)
    ax2.set_ylabel("hand-object distance (mm)", color="tab:green")
    ax2.set_yscale("log")
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("(c) supervisor")
    fig.tight_layout()
    report.add_figure("fig32e_walking", fig, caption=(
        "Walking: the base steps towards the object (a, top view; the workspace box drawn in the chest frame "
        "at the start and at REACH) until the object is inside the box (b), then the arm reaches (c)."))
    report.add_comparison_row("object outside the workspace", "walk with a predefined pattern, then reach",
                              f"{out['steps']} steps, then reach: {out['final_error_mm']:.1f} mm",
                              "supervisor WALK/REACH/DONE")
    report.add_results("3.2e", out)


# ============================================================================================
# 3.2f Left arm
# ============================================================================================


def left_arm(setup: Setup, report: "Report | None" = None) -> dict:
    """The right arm's database with all joint signs changed drives the left arm."""
    c = setup.config
    p_right = np.asarray(c.left_target_right, dtype=float)
    p_left = MIRROR * p_right
    left = simulate_arm(setup, side="left", motion=_static_motion(p_left))
    right = simulate_arm(setup, side="right", motion=_static_motion(p_right))
    ml, mr = reach_metrics(left, c.time_step), reach_metrics(right, c.time_step)
    # The mirrored database is the exact mirror image of the right one.
    grid = grid_points(setup.box_lo, setup.box_hi, 2 * c.accuracy_spacing)
    g_right = setup.mpg("vision").query_vector(grid)[:, 1:5]
    g_left = setup.mpg("left").query_vector(MIRROR * grid)[:, 1:5]
    mirror_identity = float(np.max(np.abs(g_left + g_right)))
    # Accuracy over the mirrored box: vision error mirror-symmetric or not.
    rng = np.random.default_rng([c.query_seed, 3])
    grid_l = MIRROR * grid
    noise = setup.vision_config.noise_std * rng.standard_normal(grid.shape)
    q_sym = MIRROR * setup.vision_error.estimate(grid) + noise
    q_asym = setup.vision_error.estimate(grid_l) + noise
    err = {}
    for name, q in (("symmetric_vision", q_sym), ("asymmetric_vision", q_asym)):
        g = setup.mpg("left").query_vector(q)[:, 1:5]
        err[name] = 1e3 * float(np.mean(np.linalg.norm(fk_left(g) - grid_l, axis=1)))
    e_l = np.linalg.norm(setup.vision_error(grid_l), axis=1)
    e_mis = np.linalg.norm(setup.vision_error(grid_l) - MIRROR * setup.vision_error(grid), axis=1)
    out = {"target_left": p_left.tolist(), "target_right": p_right.tolist(),
           "left": _round(ml), "right": _round(mr),
           "left_final_error_mm": ml["final_error_mm"],
           "mirror_of_right_hand_deviation_mm": 1e3 * float(np.max(np.linalg.norm(left.hand - MIRROR * right.hand,
                                                                                   axis=1))),
           "joint_mirror_deviation_rad": float(np.max(np.abs(left.q + right.q))),
           "database_mirror_identity_rad": mirror_identity,
           "accuracy_left_box_mm": err,
           "vision_error_left_box_mm": 1e3 * float(e_l.mean()),
           "vision_error_asymmetry_mm": 1e3 * float(e_mis.mean()),
           "log": _save_log(setup, "left_arm", left.arrays())}
    if report is not None:
        _left_report(setup, report, out, left, right)
    return out


def _left_report(setup, report, out, left, right):
    report.add_section("3.2f Left arm: the right arm's database with the joint signs changed", key="3.2f", markdown=(
        f"The left arm of the HOAP-3 is the mirror image of the right arm across the CHEST x-z plane "
        f"(p_left(-theta) = M p_right(theta), M = diag(1, -1, 1)). Its MPG is fitted on the right arm's "
        f"database with all four joint signs changed and the queries mirrored (y -> -y), with the same "
        f"hyperparameters: its goals are the negated right goals to {out['database_mirror_identity_rad']:.1e} rad "
        f"at mirrored queries. Target {_v(out['target_left'])} m, the mirror of {_v(out['target_right'])} m.\n\n"
        f"The vision is modelled symmetric about the robot's sagittal plane (a stereo head on the midline: "
        f"the object's mirror image goes through the same NoisyVision and the estimate is mirrored back), so "
        f"the left arm sees the mirror image of what the right arm sees:\n\n"
        f"* left hand ends **{out['left_final_error_mm']:.2f} mm** from the target (right arm at the mirrored "
        f"target, same vision seed: {out['right']['final_error_mm']:.2f} mm);\n"
        f"* the left hand path is the mirror image of the right one to {out['mirror_of_right_hand_deviation_mm']:.1e} mm, "
        f"the joints the negated right joints to {out['joint_mirror_deviation_rad']:.1e} rad.\n\n"
        f"Without that symmetry the learned correction is the right side's: over the mirrored box the goal "
        f"error is {out['accuracy_left_box_mm']['symmetric_vision']:.1f} mm with a symmetric vision error and "
        f"{out['accuracy_left_box_mm']['asymmetric_vision']:.1f} mm with our (not symmetric) error field, whose "
        f"left values (mean |e| {out['vision_error_left_box_mm']:.0f} mm there: it is calibrated over the right box "
        f"only) differ from the mirrored right values by {out['vision_error_asymmetry_mm']:.1f} mm on average: the "
        f"left arm would need its own vision-estimated demonstrations, or a symmetric vision."))
    fig = _figure(figsize=(11, 5))
    ax = fig.add_subplot(1, 2, 1)
    ax.plot(right.hand[:, 1], right.hand[:, 2], color="tab:blue", lw=1.5, label="right arm")
    ax.plot(left.hand[:, 1], left.hand[:, 2], color="tab:green", lw=1.5, label="left arm (signs changed)")
    for p, lbl in ((out["target_right"], None), (out["target_left"], "targets")):
        ax.scatter(p[1], p[2], color="k", marker="x", s=50, label=lbl)
    _draw_rect(ax, setup.box_lo, setup.box_hi, axes=(1, 2), color="0.6", lw=0.6)
    _draw_rect(ax, MIRROR * setup.box_hi, MIRROR * setup.box_lo, axes=(1, 2), color="0.6", lw=0.6, ls="--")
    ax.axvline(0.0, color="0.8", lw=0.6)
    ax.set_aspect("equal")
    ax.set_xlabel("y (m)")
    ax.set_ylabel("z (m)")
    ax.legend(fontsize=7)
    ax.set_title("(a) front view, CHEST frame")
    ax = fig.add_subplot(1, 2, 2)
    ax.plot(right.t, np.rad2deg(right.q), color="tab:blue", lw=1)
    ax.plot(left.t, np.rad2deg(-left.q), color="tab:green", lw=1, ls="--")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("deg")
    ax.set_title("(b) right joints (blue) and negated left joints (green)")
    fig.tight_layout()
    report.add_figure("fig32f_left_arm", fig, caption="Left arm driven by the right arm's database with all "
                      "joint signs changed, reaching the mirrored target.")
    report.add_comparison_row("left arm from the right database", "signs of all joints changed",
                              f"mirrored reach ends {out['left_final_error_mm']:.1f} mm from the target",
                              "symmetric vision assumed")
    report.add_results("3.2f", out)


# ============================================================================================
# 3.2g Vision faults
# ============================================================================================


def vision_faults(setup: Setup, report: "Report | None" = None) -> dict:
    """Dropped frames and outliers during the moving reach."""
    c = setup.config
    f = c.faults
    motion = c.moving
    ref = _cached_run(setup, "moving_goal_filter", lambda: simulate_arm(setup, motion=motion))
    runs = {"faults": simulate_arm(setup, motion=motion, faults=f)}
    if f.compare_without_gate:
        no_gate = dataclasses.replace(setup.vision_config, reject_outliers=False)
        runs["faults_no_gate"] = simulate_arm(setup, motion=motion, faults=f, vision_config=no_gate)
    period = setup.vision_config.period
    out = {"dropped_frames_scheduled": list(f.dropped_frames), "outlier_frames_scheduled": list(f.outlier_frames),
           "dropout_probability": f.dropout_probability, "outlier_probability": f.outlier_probability,
           "outlier_magnitude_m": f.outlier_magnitude, "outlier_gate_m": setup.vision_config.outlier_gate,
           "reference": _round(reach_metrics(ref, c.time_step))}
    for name, run in runs.items():
        fr = _frame_indices(run, period)[1:]  # periodic frames k >= 1 (frame 0 follows the acquisition)
        u = run.uniform[fr]
        dropped = u[:, 0] < f.dropout_probability
        outlier = u[:, 1] < f.outlier_probability
        invalid = run.valid[fr] < 0.5
        m = reach_metrics(run, c.time_step)
        first_fault = int(np.argmax(run.valid < 0.5)) if np.any(run.valid < 0.5) else len(run.t)
        out[name] = {**_round(m),
                     "same_noise_as_reference_until_first_fault": bool(
                         np.array_equal(run.query[:first_fault], ref.query[:first_fault])),
                     "first_fault_s": float(run.t[min(first_fault, len(run.t) - 1)]),
                     "frames": int(len(fr)), "frames_dropped": int(dropped.sum()),
                     "frames_outlier": int(outlier.sum()),
                     "frames_outlier_not_dropped": int((outlier & ~dropped).sum()),
                     "frames_rejected": int((invalid & ~dropped).sum()),
                     "final_hand_vs_reference_mm": 1e3 * float(np.linalg.norm(run.hand[-1] - ref.hand[-1])),
                     "max_hand_vs_reference_mm": 1e3 * float(np.max(np.linalg.norm(run.hand - ref.hand, axis=1))),
                     "max_q_desired_vs_reference_mrad": 1e3 * float(np.max(np.abs(run.q_desired - ref.q_desired))),
                     "max_query_jump_mm": 1e3 * float(np.max(np.linalg.norm(np.diff(run.query, axis=0), axis=1)))}
        if name != "faults":  # the same faults, the gate off: what the gate changes
            gated = runs["faults"]
            out[name].update({
                "max_hand_vs_gated_mm": 1e3 * float(np.max(np.linalg.norm(run.hand - gated.hand, axis=1))),
                "max_q_desired_vs_gated_mrad": 1e3 * float(np.max(np.abs(run.q_desired - gated.q_desired))),
                "max_goal_vs_gated_mm": 1e3 * float(np.max(np.linalg.norm(
                    fk_right(run.filtered_goal) - fk_right(gated.filtered_goal), axis=1)))})
    out["log"] = _save_log(setup, "faults", runs["faults"].arrays())
    if report is not None:
        _faults_report(setup, report, out, runs, ref)
    return out


def _faults_report(setup, report, out, runs, ref):
    fa = out["faults"]
    text = (
        f"The moving-object reach of 3.2d with camera faults: a burst of {len(out['dropped_frames_scheduled'])} "
        f"dropped frames ({out['dropped_frames_scheduled'][0]}..{out['dropped_frames_scheduled'][-1]}, i.e. "
        f"{out['dropped_frames_scheduled'][0] / 30:.2f} to {(out['dropped_frames_scheduled'][-1] + 1) / 30:.2f} s, "
        f"while the object moves) and outlier frames {out['outlier_frames_scheduled']} of "
        f"{100 * out['outlier_magnitude_m']:.0f} cm (VisionFaultSchedule), plus random dropouts (p = "
        f"{out['dropout_probability']:g}) and outliers (p = {out['outlier_probability']:g}), same noise seed "
        f"as the fault-free run. NoisyVision holds the last valid estimate through dropouts and rejects "
        f"frames that jump more than {100 * out['outlier_gate_m']:.0f} cm from it.\n\n"
        f"* {fa['frames']} frames: {fa['frames_dropped']} dropped, {fa['frames_outlier']} outliers "
        f"({fa['frames_outlier_not_dropped']} not also dropped), {fa['frames_rejected']} rejected by the gate;\n"
        f"* the largest jump of the query between samples is {fa['max_query_jump_mm']:.0f} mm (the object's "
        f"motion accumulated over the burst), the largest q_desired step {fa['max_q_desired_step_mrad']:.2f} mrad/ms "
        f"(fault-free: {out['reference']['max_q_desired_step_mrad']:.2f}), i.e. the peak commanded velocity x 1 ms "
        f"(ratio {fa['max_q_desired_step_over_peak_velocity']:.3f}): no jump, only a faster catch-up after the burst;\n"
        f"* the reach still ends on the object: **{fa['final_error_mm']:.2f} mm** (fault-free "
        f"{out['reference']['final_error_mm']:.2f} mm); the final hand position differs from the fault-free run by "
        f"{fa['final_hand_vs_reference_mm']:.2f} mm (at most {fa['max_hand_vs_reference_mm']:.1f} mm during the reach, "
        f"the hand lagging the object while the camera is blind).")
    if "faults_no_gate" in out:
        ng = out["faults_no_gate"]
        text += (f"\n\nWith the gate off (same faults, same seeds) the outlier frames go to the GPR: the query "
                 f"jumps {ng['max_query_jump_mm']:.0f} mm, the (filtered) goal moves up to "
                 f"{ng['max_goal_vs_gated_mm']:.0f} mm away from the gated run's, the commanded joints up to "
                 f"{ng['max_q_desired_vs_gated_mrad']:.0f} mrad and the hand up to {ng['max_hand_vs_gated_mm']:.1f} mm; "
                 f"it still ends {ng['final_error_mm']:.1f} mm from the object, since the outliers are single "
                 f"frames and the next valid frame restores the goal.")
    report.add_section("3.2g Vision faults: dropped frames and outliers", key="3.2g", markdown=text)
    run = runs["faults"]
    fig = _figure(figsize=(14, 8))
    period = setup.vision_config.period
    fr = _frame_indices(run, period)
    ax = fig.add_subplot(2, 2, 1)
    for j, name in enumerate("xyz"):
        color = ("tab:blue", "tab:orange", "tab:purple")[j]
        ax.plot(run.t, run.p_true[:, j], color=color, lw=1.5, label=f"object {name}")
        ax.plot(run.t, run.query[:, j], color=color, lw=0.8, ls="--")
    bad = fr[run.valid[fr] < 0.5]
    ax.scatter(run.t[bad], run.query[bad, 1], color="k", marker="|", s=40, label="invalid frame")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("m")
    ax.legend(fontsize=7)
    ax.set_title("(a) object (solid) and held vision estimate (dashed)")
    ax = fig.add_subplot(2, 2, 2)
    ax.plot(ref.t, np.rad2deg(ref.q_desired[:, 1]), color="tab:blue", lw=1.2, label="no faults")
    ax.plot(run.t, np.rad2deg(run.q_desired[:, 1]), color="tab:green", lw=1.2, label="faults, gate on")
    if "faults_no_gate" in runs:
        r = runs["faults_no_gate"]
        ax.plot(r.t, np.rad2deg(r.q_desired[:, 1]), color="tab:red", lw=1, label="faults, gate off")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("shoulder roll q_desired (deg)")
    ax.legend(fontsize=7)
    ax.set_title("(b) commanded shoulder abduction")
    ax = fig.add_subplot(2, 2, 3)
    ax.plot(ref.hand[:, 1], ref.hand[:, 2], color="tab:blue", lw=1.2, label="no faults")
    ax.plot(run.hand[:, 1], run.hand[:, 2], color="tab:green", lw=1.2, label="faults, gate on")
    if "faults_no_gate" in runs:
        r = runs["faults_no_gate"]
        ax.plot(r.hand[:, 1], r.hand[:, 2], color="tab:red", lw=1, label="faults, gate off")
    ax.plot(run.p_true[:, 1], run.p_true[:, 2], "k-", lw=2, label="object")
    ax.set_aspect("equal")
    ax.set_xlabel("y (m)")
    ax.set_ylabel("z (m)")
    ax.legend(fontsize=7)
    ax.set_title("(c) hand paths, front view")
    ax = fig.add_subplot(2, 2, 4)
    for name, r, color in (("no faults", ref, "tab:blue"), ("faults, gate on", run, "tab:green")) + (
            (("faults, gate off", runs["faults_no_gate"], "tab:red"),) if "faults_no_gate" in runs else ()):
        ax.plot(r.t, 1e3 * np.linalg.norm(r.hand - r.p_true, axis=1), color=color, lw=1.2, label=name)
    ax.set_yscale("log")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("hand-object distance (mm)")
    ax.legend(fontsize=7)
    ax.set_title("(d) distance to the object")
    fig.tight_layout()
    report.add_figure("fig32g_vision_faults", fig, caption=(
        "Vision faults during the moving reach: the held estimate through dropped and rejected frames (a), the "
        "commanded joint (b), the hand paths (c) and the distance to the object (d), with and without the "
        "outlier gate."))
    report.add_comparison_row("vision dropouts / outliers", "(not reported)",
                              f"no jump; ends {fa['final_error_mm']:.1f} mm from the object",
                              f"{fa['frames_dropped']} dropped, {fa['frames_rejected']} rejected frames")
    report.add_results("3.2g", out)


# ============================================================================================
# Driver
# ============================================================================================

_STEPS = (("static", "3.2b", "static object", static_object),
          ("accuracy", "3.2c", "accuracy map", accuracy_map),
          ("moving", "3.2d", "moving object", moving_object),
          ("walking", "3.2e", "walking towards an object outside the workspace", walk_and_reach),
          ("left_arm", "3.2f", "left arm from the right arm's database", left_arm),
          ("faults", "3.2g", "vision faults", vision_faults))


def run(config: Hoap3VisionConfig | None = None, *, report: "Report | None" = None,
        progress: Callable[[str], None] | None = None) -> dict:
    """Runs the Sec. 3.2 behaviours selected by ``config.behaviours`` and returns their numbers.

    Always builds the demonstrations and runs leave-one-out (section "3.2a"); then one report
    section per behaviour ("3.2b" .. "3.2g") and "3.2-notes" (differences from the paper) when
    ``report`` is given. With a report, the closed-loop logs are saved as npz files under
    ``<report.out_dir>/logs/``. ``progress`` receives one line per step.
    """
    config = config or Hoap3VisionConfig()
    config.validate()
    progress = progress or (lambda line: None)
    start = time.perf_counter()
    t0 = time.perf_counter()
    setup = prepare(config, progress=progress, log_dir=None if report is None else Path(report.out_dir) / "logs")
    progress(f"[3.2a] {len(setup.demos)} demonstrations through IK, vision-estimated queries, hyperparameters ... "
             f"{time.perf_counter() - t0:.1f} s")
    t0 = time.perf_counter()
    results = {"training": training_and_loo(setup, report)}
    progress(f"[3.2a] leave-one-out over N = {list(config.loo_n_basis)}: chosen N = {setup.chosen_n_basis()} ... "
             f"{time.perf_counter() - t0:.1f} s")
    for name, tag, text, fn in _STEPS:
        if name not in config.behaviours:
            continue
        t0 = time.perf_counter()
        results[name] = fn(setup, report)
        progress(f"[{tag}] {text} ... {time.perf_counter() - t0:.1f} s")
    results["seconds"] = time.perf_counter() - start
    if report is not None:
        _notes_section(setup, report, results)
    return results


def _notes_section(setup: Setup, report: "Report", results: dict) -> None:
    tr = results["training"]
    items = [
        "**Workspace.** Our HOAP-3 arm (0.111 + 0.171 m, elbow range -115 .. 1 deg) cannot reach any 30 x 30 x 10 cm "
        "box: its hand lies in a shell 0.160 to 0.282 m around the shoulder. The paper's geometry is scaled by 0.6 "
        f"(18 x 18 x 6 cm, the 6 cm along the reach direction x; lattice {tr['lattice_shape']} at 3 cm, {tr['n_demos']} "
        "demonstrations), while the vision error keeps the paper's 1.8 cm, so the error is larger relative to "
        "the spacing of the demonstrations than in the paper. The heat maps are per plane of that thin axis.",
        "**Demonstrations.** Synthetic, human-like (minimum jerk + a systematic arc + smooth bounded random "
        "deviations of the path and the duration + encoder noise; Sec. 3.2a), converted by one IK rule, not "
        "recorded by guiding a robot.",
        f"**Choice of N.** Leave-one-out is flat in N (spread {100 * tr['loo']['relative_spread']:.2f}%), so the "
        f"tolerance rule picks N = {tr['loo']['chosen_n_basis']} where the paper found 27: the unpredictable random "
        "part of each demonstration dominates the score, and our synthetic reaches have little repeatable "
        "fine structure.",
        "**Hyperparameters.** Estimated on the joint goals only (not on (tau, g) as in 3.1): the random scatter "
        "of the demonstrated durations would otherwise be explained as noise and over-smooth the goals "
        "(3.2c gives both).",
    ]
    acc = results.get("accuracy")
    if acc:
        items.append(
            f"**Accuracy.** {acc['cases']['learned']['mean_mm']:.1f} mm against the paper's 7.3 mm: our vision model "
            "is a smooth error field plus white noise, both stationary; real stereo vision adds errors that "
            "depend on lighting, the object's appearance and the robot's posture, and the paper's demonstrations "
            "and test points were measured, not exact.")
    items.append(
        "**Moving object.** The paper shows the adaptation (Fig. 10) without numbers; ours reports the final error, "
        "the commanded velocity and jerk, and the q_desired steps. The goal filter smooths only g; the duration "
        "and the weights still step at the camera frames, which shows in the commanded jerk (the query low-pass "
        "option removes it).")
    items.append(
        "**Walking.** The paper's walking pattern is not described; ours is a scripted stepping pattern of the "
        "planar base joints (no legs, no balance), aimed at the object by vision at each step.")
    items.append(
        "**Left arm.** Exact mirror of the right arm in our model, and the vision is assumed mirror-symmetric; "
        "otherwise the right side's learned vision correction does not apply on the left (3.2f).")
    report.add_section("3.2 Differences from the paper and their reasons", key="3.2-notes",
                       markdown="\n".join(f"* {item}" for item in items))
