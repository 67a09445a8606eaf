"""The Sec. 3.2 training data (no Drake diagram): synthetic kinesthetic demonstrations of the
HOAP-3 right arm, their vision-estimated queries, the two databases and the MPGs (:class:`Setup`).

A demonstration (:func:`make_demonstrations`, seeded) reaches from a common start to a lattice
node jittered by up to ``end_point_jitter`` per axis, in T = (duration_offset + duration_per_metre
* distance)(1 + duration_jitter U(-1, 1)), along :func:`drake_dmp.minjerk.perturbed_minimum_jerk_path`:
a systematic arc of ``arc_fraction`` * distance away from the shoulder (learnable) and random
deviations of ``deviation_modes`` modes, across the reach at most ``deviation_fraction`` * distance,
along it ``along_fraction`` * distance; then one IK rule (:func:`drake_dmp.kinematics.hoap3_track_path`,
closest to ``rest_posture_deg``, as Sec. 3.1), encoder noise ``joint_noise_std`` and Savitzky-Golay
derivatives. A reach whose IK leaves the joint ranges is drawn again (counted).
"""

import dataclasses
import functools
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from drake_dmp.database import Example, TrajectoryDatabase
from drake_dmp.dmp import estimate_derivatives
from drake_dmp.experiments.hoap3_vision.config import Hoap3VisionConfig
from drake_dmp.gpr import GprHyperparams
from drake_dmp.grids import lattice
from drake_dmp.kinematics import IKError, hoap3_fk, hoap3_ik, hoap3_track_path
from drake_dmp.loo import leave_one_out
from drake_dmp.minjerk import perturbed_minimum_jerk_path, reach_frame
from drake_dmp.mpg import MPG, hyperparams_from_outputs
from drake_dmp.robots import HOAP3_ARM_LINK1, HOAP3_MIRROR, hoap3_arm_fk, hoap3_arm_limits, mirror_database
from drake_dmp.systems.vision import SystematicVisionError, VisionConfig

__all__ = ["Demo", "Setup", "prepare", "make_demonstrations", "fk_right", "fk_left", "vision_for_box",
           "SHOULDER_RIGHT", "HYPERPARAM_OUTPUTS"]

#: The right shoulder in the CHEST frame.
SHOULDER_RIGHT = np.array([0.0, -HOAP3_ARM_LINK1, 0.0])
#: ``Hoap3VisionConfig.hyperparams_from`` -> the outputs of :func:`drake_dmp.mpg.hyperparams_from_outputs`
#: (None: every DMP parameter, by MPG.fit itself).
HYPERPARAM_OUTPUTS = {"goal_only": ("goal",), "goal": ("tau", "goal"), "all": None}


@dataclass
class Demo:
    """One demonstration: the true end point (C), times, hand path (n, 3), IK joints (n, 4), the
    measured (noisy) joints and their filtered derivatives."""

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


def _hand_path(config: Hoap3VisionConfig, start, target, rng):
    """Times and the hand path of one human-like reach (module docstring)."""
    c = config
    dist = float(np.linalg.norm(target - start))
    duration = (c.duration_offset + c.duration_per_metre * dist) * (1 + c.duration_jitter * rng.uniform(-1, 1))
    t = np.arange(int(round(duration * c.sample_rate)) + 1) * c.dt
    a = rng.uniform(-1, 1, size=(c.deviation_modes, 2))
    peak = c.deviation_fraction * dist * rng.uniform(0.3, 1.0)
    return t, perturbed_minimum_jerk_path(
        start, target, t=t, duration=t[-1], frame=reach_frame(start, target, away_from=SHOULDER_RIGHT),
        arc_amplitude=c.arc_fraction * dist, perpendicular_coefficients=a, perpendicular_peak=peak,
        along_coefficients=rng.uniform(-1, 1, size=c.deviation_modes), along_amplitude=c.along_fraction * dist)


def _filtered_derivatives(config: Hoap3VisionConfig, t, y):
    """Savitzky-Golay velocity and acceleration (window odd, at least polyorder + 2 samples)."""
    window = int(round(config.derivative_window * config.sample_rate)) | 1  # odd
    window = max(window, (config.derivative_polyorder + 2) | 1)
    return estimate_derivatives(t, y, method="savgol", window=window, polyorder=config.derivative_polyorder)


def make_demonstrations(config: Hoap3VisionConfig, *, theta_start, theta_rest, max_redraws: int = 20):
    """(targets (n_demos, 3), [:class:`Demo`]) from ``config.demo_seed`` (module docstring)."""
    c = config
    rng = np.random.default_rng(c.demo_seed)
    nodes = lattice(np.asarray(c.box_lo), np.asarray(c.box_hi), c.lattice_shape)
    keep = np.sort(rng.permutation(len(nodes))[:c.n_demos])
    targets = nodes[keep] + rng.uniform(-c.end_point_jitter, c.end_point_jitter, size=(c.n_demos, 3))
    start = np.asarray(c.start_point, dtype=float)
    limits = hoap3_arm_limits("right")
    demos = []
    for target in targets:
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
        yd, ydd = _filtered_derivatives(c, t, measured)
        demos.append(Demo(target=target, t=t, p=p, theta=theta, theta_measured=measured, yd=yd, ydd=ydd,
                          redraws=redraw))
    return targets, demos


def vision_for_box(config: Hoap3VisionConfig) -> VisionConfig:
    """``config.vision`` with its calibration box replaced by the training box."""
    lo, hi = np.asarray(config.box_lo, dtype=float), np.asarray(config.box_hi, dtype=float)
    return dataclasses.replace(config.vision, workspace_center=(0.5 * (lo + hi)).tolist(),
                               workspace_half_extent=(0.5 * (hi - lo)).tolist())


fk_right, fk_left = hoap3_fk, functools.partial(hoap3_arm_fk, side="left")  # hand in C (..., 3) from joints (..., 4)


class Setup:
    """What the behaviours share: the vision model, the demonstrations, the databases with
    vision-estimated and true queries, leave-one-out and the MPGs (lazily), and ``runs``: the
    closed loops two behaviours use (the moving reach is the faults' reference)."""

    def __init__(self, config: Hoap3VisionConfig, *, progress: Callable[[str], None] | None = None):
        config.validate()
        self.config, self.progress, c = config, progress or (lambda line: None), config
        self.box_lo, self.box_hi = np.asarray(c.box_lo, dtype=float), np.asarray(c.box_hi, dtype=float)
        self.box_center = 0.5 * (self.box_lo + self.box_hi)
        self.vision_config = vision_for_box(c)
        self.vision_error = SystematicVisionError.from_config(self.vision_config)
        self.theta_rest = np.deg2rad(np.asarray(c.rest_posture_deg, dtype=float))
        self.start = np.asarray(c.start_point, dtype=float)
        self.theta_start = hoap3_ik(self.start, theta_init=self.theta_rest, theta_rest=self.theta_rest,
                                    posture_gain=c.ik_posture_gain)
        t0 = time.perf_counter()
        self.targets, self.demos = make_demonstrations(c, theta_start=self.theta_start, theta_rest=self.theta_rest)
        self.demo_seconds = time.perf_counter() - t0
        rng = np.random.default_rng(c.query_seed)
        self.queries_vision = (self.vision_error.estimate(self.targets)
                               + self.vision_config.noise_std * rng.standard_normal(self.targets.shape))
        self.db_vision, self.db_true = self._database(self.queries_vision), self._database(self.targets)
        self.hyperparams = self.estimate_hyperparams(self.db_vision)
        self.hyperparams_true = self.estimate_hyperparams(self.db_true)
        self.loo, self.n_basis = None, int(c.n_basis) if c.n_basis else None
        self._mpg, self.runs = {}, {}
        self.camera = None  # the rendered camera's CameraSetup (.camera.camera_setup, made on first use)

    def estimate_hyperparams(self, db: TrajectoryDatabase, which: str | None = None) -> GprHyperparams | None:
        """The shared kernel's hyperparameters by marginal likelihood on the outputs ``which``
        (default ``config.hyperparams_from``; :data:`HYPERPARAM_OUTPUTS`) of ``db``; None for
        "all" (MPG.fit fits them). "goal_only", unlike Sec. 3.1: over (tau, g) the random
        duration scatter is explained by a large noise level that over-smooths the goals."""
        which = self.config.hyperparams_from if which is None else which
        outputs = HYPERPARAM_OUTPUTS[which]
        return None if outputs is None else hyperparams_from_outputs(
            db, outputs=outputs, n_restarts=self.config.gpr_restarts, seed=self.config.gpr_seed)

    def _database(self, queries) -> TrajectoryDatabase:
        return TrajectoryDatabase([Example(query=q, t=d.t, y=d.theta_measured, yd=d.yd, ydd=d.ydd)
                                   for q, d in zip(queries, self.demos)])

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
        "vision_compare" / "true_compare": the same with ``compare_hyperparams_from``; "left":
        the vision database mirrored for the left arm (:func:`drake_dmp.robots.mirror_database`:
        all joint signs changed, the queries mirrored y -> -y)."""
        if which not in self._mpg:
            n, c = self.chosen_n_basis(), self.config
            compare = lambda db: (db, self.estimate_hyperparams(db, c.compare_hyperparams_from))  # noqa: E731
            make = {"vision": lambda: (self.db_vision, self.hyperparams),
                    "true": lambda: (self.db_true, self.hyperparams_true),
                    "vision_compare": lambda: compare(self.db_vision), "true_compare": lambda: compare(self.db_true),
                    "left": lambda: (mirror_database(self.db_vision, query_reflection=HOAP3_MIRROR, joint_signs=-1.0),
                                     self.hyperparams)}
            if which not in make:
                raise ValueError(f"Setup.mpg: unknown MPG {which!r}; choose from {', '.join(make)}")
            db, hp = make[which]()
            self._mpg[which] = MPG.fit(db, n_basis=n, hyperparams=hp, n_restarts=c.gpr_restarts, seed=c.gpr_seed)
        return self._mpg[which]


def prepare(config: Hoap3VisionConfig | None = None, *, progress=None) -> Setup:
    """Builds the :class:`Setup` (demonstrations, databases, hyperparameters)."""
    return Setup(config or Hoap3VisionConfig(), progress=progress)
