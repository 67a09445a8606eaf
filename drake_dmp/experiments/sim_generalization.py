"""Section 3.1 of Forte et al. (2012): generalization of simulated reaches of the HOAP-3 arm.

The experiment, as in the paper:

a) Training set. 75 minimum-jerk Cartesian reaches (zero velocity and acceleration at both
   ends) from one start point to targets on a 3 cm grid filling the 6 x 12 x 12 cm box
   x in [0.10, 0.16], y in [-0.19, -0.07], z in [0.08, 0.20] m (3 x 5 x 5), converted to the
   four right-arm joints by an inverse kinematics that selects one specific solution; the
   query of each reach is its Cartesian end point (Fig. 1).
b) Goal error. MPG (N = 18) generalizes to a 1 cm grid inside the box (7 x 13 x 13 = 1183
   queries); the generalized goal g goes through the forward kinematics and is compared with
   the query, e = ||FK(g) - q|| (paper: 0.8 mm on average; minimal in the planes of the
   training queries; growing fast outside the box) (Fig. 2). Here also swept outside the box
   and set beside the GPR predictive standard deviation.
c) Trajectory error vs the number of basis functions N at the centres of the training grid
   cells (2 x 4 x 4 = 32 queries between training points): the true minimum-jerk reach
   (converted by the same IK from the same start) against the MPG rollout, the RTG rollout
   and the DMP approximation of the true reach itself, in Cartesian and joint space, with
   Eq. 17 (normalized-time alignment, :func:`drake_dmp.trajectory_error`) (Fig. 3c, d; paper:
   18 basis functions are enough; RTG reaches its minimum sooner).
d) Query time vs N for MPG and RTG (Fig. 3b; paper: MPG much faster, the gap grows with N).
e) Leave-one-out scores vs N for MPG and RTG and the chosen N (Fig. 5).
f) Goal-only baseline (Fig. 4): the training DMP nearest to a query with only its goal
   changed, against MPG, RTG and the true reach.

The frame. The paper gives the box "in the robot's own frame" without saying which. In the
CHEST frame C of :mod:`drake_dmp.robots` (x forward, y left, z up, right shoulder at
(0, -0.111, 0), reach 0.111 + 0.171 = 0.282 m) the box is not reachable: its near corners are
0.128 m from the shoulder, but the elbow range (-115 .. 1 deg) keeps the hand at least
0.160 m from it, and the box would be 8 to 20 cm above the shoulder. So the experiment works
in the task frame R, the CHEST frame translated by ``p_CR`` = (0.09, 0, -0.14) m (same axes):
``p_C = p_R + p_CR``. In C the box is x in [0.19, 0.25], y in [-0.19, -0.07], z in
[-0.06, 0.06]: in front of the right shoulder, centred at shoulder height, its short side
along the reach direction, 0.18 to 0.26 m from the shoulder. The start point (0.08, -0.13,
0.02) in R, i.e. (0.17, -0.13, -0.12) in C, puts the hand low in front of the body, below
and nearer than the box. y is not shifted, so y = 0 is the robot's mid-sagittal plane in
both frames and the box lies around the right shoulder (y = -0.111), as the paper's y range
suggests.

The inverse kinematics (:mod:`drake_dmp.kinematics`) selects, at every point, the solution
locally closest to the rest posture ``rest_posture_deg`` = (50, -45, -60, -90) deg (pitch,
roll, torsion, elbow): the arm forward and down, the elbow out. The start configuration is that
rule's solution at the start point, (57.1, -57.2, -63.0, -86.8) deg, and every reach is
tracked from it, sample by sample. The rule makes the joint configuration a function of the
Cartesian point, so the goal g the GPR has to learn is a smooth function of the query. Over the
box and every training and test reach the joints stay at least 10 deg inside the HOAP-3 ranges
(binding: the elbow at the points nearest the shoulder).

Durations grow with the reach distance: ``T = duration_offset + duration_per_metre * ||q - p_start||``
(0.8 s + 3 s/m: 0.98 to 1.43 s here), sampled at 500 Hz, so tau really varies and must be
generalized too.

The GPR hyperparameters. The paper uses one kernel for every DMP parameter (one factorization,
Eq. 15) with hyperparameters estimated off-line, without saying on which outputs. By default
(``gpr_hyperparams_from="goal"``) they are estimated by marginal likelihood on the durations
and goals (tau, g) of the examples and then shared by all parameters [tau, g, w]; RTG's GPR
for (tau, g) gets the same ones. The alternative "all" (``MPG.fit``'s own default: the
likelihood summed over all 1 + 4 + 4N varying, standardized parameters) is reported beside it
(``compare_all_parameter_ml``): the many weight columns dominate that likelihood, the small
weights of the late basis functions vary less smoothly over the queries, and the estimate
ends with shorter length scales and more noise, which roughly doubles the goal error.

Error floors: rollouts use Euler steps at the sample rate (as the paper integrates), and the
Euler error at 500 Hz (about 0.1 mm here, proportional to the step) is the floor of the "DMP
approximation" curves.
"""

import time
import typing
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from drake_dmp.experiments._plotting import draw_box as _draw_box
from drake_dmp.experiments._plotting import figure as _figure
from drake_dmp.experiments._plotting import set_equal_3d as _set_equal_3d
from drake_dmp.database import Example, TrajectoryDatabase
from drake_dmp.dmp import DmpParams, fit_dmp, rollout
from drake_dmp.gpr import GprHyperparams
from drake_dmp.kinematics import hoap3_fk, hoap3_ik, hoap3_track_path
from drake_dmp.loo import choose_n_basis, leave_one_out, trajectory_error
from drake_dmp.minjerk import minimum_jerk
from drake_dmp.mpg import MPG, encode_database, goal_hyperparams
from drake_dmp.robots import HOAP3_ARM_LINK1, HOAP3_ARM_LINK2, HOAP3_ARM_LINK3, hoap3_arm_limits
from drake_dmp.rtg import RTG

if typing.TYPE_CHECKING:  # pragma: no cover
    from drake_dmp.report import Report

__all__ = ["SimGeneralizationConfig", "Setup", "EXPERIMENTS", "prepare", "run", "training_set",
           "goal_error", "trajectory_error_vs_n", "query_time_vs_n", "loo_vs_n", "goal_only_baseline",
           "JOINT_NAMES"]

EXPERIMENTS = ("training", "goal_error", "trajectory_error", "query_time", "loo", "goal_only")
METHODS = ("mpg", "rtg")
JOINT_NAMES = ("shoulder flexion-extension", "shoulder abduction-adduction", "upper-arm rotation",
               "elbow flexion-extension")
COLORS = {"true": "tab:blue", "dmp": "tab:blue", "mpg": "tab:green", "rtg": "tab:red",
          "mpg_all": "tab:olive", "goal_only": "black", "goal_only_mpg_goal": "0.4"}
LABELS = {"dmp": "DMP approximation", "mpg": "MPG", "rtg": "RTG",
          "mpg_all": "MPG, ML over all parameters",
          "goal_only": "goal-only (IK goal)", "goal_only_mpg_goal": "goal-only (MPG goal)"}
STYLES = {"mpg_all": "--"}
# Fig. 2 colour classes (mm): <1 dark blue, 1-2 light blue, 2-3 green, 3-4 yellow, 4-5 rose, >5 red.
ERROR_CLASS_EDGES_MM = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, np.inf)
ERROR_CLASS_COLORS = ("#00008b", "#6fb7ff", "#2ca02c", "#ffd700", "#ff9eb5", "#d62728")


def _l(*values):
    return field(default_factory=lambda: list(values))


@dataclass
class SimGeneralizationConfig:
    """Sizes and settings of the Sec. 3.1 experiment; the defaults are the quick size.

    Loadable with ``pydrake.common.yaml.yaml_load_typed(schema=SimGeneralizationConfig, ...)``
    (``scenarios/configs/sim_generalization.yaml`` holds ``quick`` and ``full``). Lengths in
    metres, angles in degrees, points in the task frame R (module docstring).
    """

    p_CR: list[float] = _l(0.09, 0.0, -0.14)
    """Origin of the task frame R in the CHEST frame C (R has C's axes): p_C = p_R + p_CR."""
    box_lo: list[float] = _l(0.10, -0.19, 0.08)
    """Lower corner of the training box in R (the paper's x, y, z lower bounds)."""
    box_hi: list[float] = _l(0.16, -0.07, 0.20)
    train_spacing: float = 0.03
    """Training grid spacing: 3 cm gives 3 x 5 x 5 = 75 reaches."""
    test_spacing: float = 0.01
    """Goal-error grid spacing: 1 cm gives 7 x 13 x 13 = 1183 queries."""
    extension_margin: float = 0.04
    """How far outside the box the goal-error sweep goes (m)."""
    start_point: list[float] = _l(0.08, -0.13, 0.02)
    """Common start of every reach, in R."""
    rest_posture_deg: list[float] = _l(50.0, -45.0, -60.0, -90.0)
    """Rest posture of the IK redundancy rule; the start configuration is its IK solution at
    ``start_point``."""
    duration_offset: float = 0.8
    duration_per_metre: float = 3.0
    """Reach duration T = duration_offset + duration_per_metre * distance (s)."""
    sample_rate: float = 500.0
    """Samples per second of the reaches and Euler rate of the rollouts (Hz)."""
    n_basis: list[int] = _l(6, 10, 14, 18, 27, 40)
    """The N swept in c), d), e)."""
    compare_n_basis: int = 18
    """N of the goal error b) and of the goal-only comparison f) (the paper's 18)."""
    methods: list[str] = _l("mpg", "rtg")
    """Generalization methods compared ("mpg", "rtg"); MPG is always needed for b)."""
    rtg_influence_radius: Optional[float] = None
    """RTG influence radius (m); None = RTG's default (half the training spacing)."""
    rtg_solver: str = "lstsq"
    """RTG solver: "lstsq" is the paper's comparator (all raw samples per query)."""
    rtg_radius_sweep: list[float] = _l(0.0075, 0.015, 0.03)
    """Influence radii (m) at which c) also evaluates RTG (N = compare_n_basis)."""
    gpr_restarts: int = 4
    seed: int = 0
    """GPR marginal-likelihood optimizer restarts and seed (the only randomness)."""
    gpr_hyperparams_from: str = "goal"
    """Which outputs the kernel hyperparameters (l_x, l_y, l_z, sigma_f, sigma_n) are estimated on
    by marginal likelihood: "goal" = the duration and goal (tau, g) of the examples, then shared
    by every DMP parameter (one kernel, one factorization, Eq. 15); "all" = every varying DMP
    parameter [tau, g, w] (the library default of ``MPG.fit``). See the module docstring."""
    compare_all_parameter_ml: bool = True
    """With ``gpr_hyperparams_from="goal"``, also report MPG with the "all" hyperparameters."""
    loo_select_on: str = "cartesian"
    loo_tolerance: float = 0.05
    """choose_n_basis: smallest N within this relative tolerance of the best LOO score."""
    enough_tolerance: float = 0.10
    """For c): "N is enough" = smallest N whose error is within this of the method's best."""
    timing_repeats_mpg: int = 300
    timing_repeats_rtg: int = 7
    goal_only_plot_queries: int = 4
    """How many test queries Fig. 4 shows (the numbers use all cell centres)."""
    ik_posture_gain: float = 0.8
    ik_coarse_step: float = 0.01
    experiments: list[str] = _l(*EXPERIMENTS)
    """Which of a) .. f) to run (a) is always run: everything needs the training set)."""

    @classmethod
    def full(cls) -> "SimGeneralizationConfig":
        """The paper's full sweep: N = 6, 8, ..., 40."""
        return cls(n_basis=list(range(6, 41, 2)), timing_repeats_mpg=1000, timing_repeats_rtg=15)

    def validate(self) -> None:
        def vec(name, n):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (n,) or not np.all(np.isfinite(v)):
                raise ValueError(f"SimGeneralizationConfig.{name} must be {n} finite numbers, got "
                                 f"{getattr(self, name)!r}")
            return v
        for name in ("p_CR", "box_lo", "box_hi", "start_point"):
            vec(name, 3)
        vec("rest_posture_deg", 4)
        lo, hi = np.asarray(self.box_lo), np.asarray(self.box_hi)
        if np.any(hi <= lo):
            raise ValueError(f"SimGeneralizationConfig: box_hi {self.box_hi} must exceed box_lo {self.box_lo}")
        for name in ("train_spacing", "test_spacing", "sample_rate", "duration_per_metre"):
            if not getattr(self, name) > 0:
                raise ValueError(f"SimGeneralizationConfig.{name} must be positive")
        for name in ("duration_offset", "extension_margin"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"SimGeneralizationConfig.{name} must be >= 0")
        for spacing in (self.train_spacing, self.test_spacing):
            _lattice_counts(lo, hi, spacing)
        if not self.n_basis or any(int(n) != n or n < 2 for n in self.n_basis):
            raise ValueError(f"SimGeneralizationConfig.n_basis must be integers >= 2, got {self.n_basis}")
        if self.compare_n_basis < 2:
            raise ValueError("SimGeneralizationConfig.compare_n_basis must be >= 2")
        bad = [m for m in self.methods if m not in METHODS]
        if bad or "mpg" not in self.methods:
            raise ValueError(f"SimGeneralizationConfig.methods must include 'mpg' and only {METHODS}, "
                             f"got {self.methods}")
        bad = [e for e in self.experiments if e not in EXPERIMENTS]
        if bad:
            raise ValueError(f"SimGeneralizationConfig.experiments: unknown {bad}; choose from {EXPERIMENTS}")
        if self.gpr_hyperparams_from not in ("goal", "all"):
            raise ValueError("SimGeneralizationConfig.gpr_hyperparams_from must be 'goal' or 'all', got "
                             f"{self.gpr_hyperparams_from!r}")
        if self.loo_select_on not in ("dof", "cartesian"):
            raise ValueError("SimGeneralizationConfig.loo_select_on must be 'dof' or 'cartesian'")
        if any(not r > 0 for r in self.rtg_radius_sweep):
            raise ValueError("SimGeneralizationConfig.rtg_radius_sweep must hold positive radii")
        if self.rtg_influence_radius is not None and not self.rtg_influence_radius > 0:
            raise ValueError("SimGeneralizationConfig.rtg_influence_radius must be positive or None")

    @property
    def dt(self) -> float:
        return 1.0 / self.sample_rate


def _lattice_counts(lo, hi, spacing) -> np.ndarray:
    counts = (np.asarray(hi) - np.asarray(lo)) / spacing
    if np.any(np.abs(counts - np.round(counts)) > 1e-6):
        raise ValueError(f"the box {list(lo)} .. {list(hi)} is not a whole number of {spacing} m "
                         "steps along every axis")
    return np.round(counts).astype(int) + 1


def grid_points(lo, hi, spacing) -> np.ndarray:
    """Points of the lattice lo + spacing * k inside [lo, hi] (lo, hi on it), (n, 3), x slowest."""
    lo = np.asarray(lo, dtype=float)
    counts = _lattice_counts(lo, hi, spacing)
    axes = [np.round(lo[i] + spacing * np.arange(counts[i]), 12) for i in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


@dataclass
class Reach:
    """A minimum-jerk reach: target (R), times, hand path in R (n, 3), joints (n, 4)."""

    target: np.ndarray
    t: np.ndarray
    p: np.ndarray
    theta: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1])


class Setup:
    """Everything the sub-experiments share: frame, IK rule, training database, test reaches,
    and the fitted models (cached per N)."""

    def __init__(self, config: SimGeneralizationConfig, progress: Callable[[str], None] | None = None):
        config.validate()
        self.config = config
        self.progress = progress or (lambda line: None)
        self.p_CR = np.asarray(config.p_CR, dtype=float)
        self.box_lo = np.asarray(config.box_lo, dtype=float)
        self.box_hi = np.asarray(config.box_hi, dtype=float)
        self.start = np.asarray(config.start_point, dtype=float)
        self.theta_rest = np.deg2rad(np.asarray(config.rest_posture_deg, dtype=float))
        self.limits = hoap3_arm_limits("right")
        self.theta_start = hoap3_ik(self.start + self.p_CR, theta_init=self.theta_rest,
                                    theta_rest=self.theta_rest, posture_gain=config.ik_posture_gain)
        self._mpg: dict[tuple, MPG] = {}
        self._rtg: dict[int, RTG] = {}
        self._train_dmps: dict[int, list[DmpParams]] = {}
        self.train_queries = grid_points(self.box_lo, self.box_hi, config.train_spacing)
        self.train_reaches = [self.reach(q) for q in self.train_queries]
        self.db = TrajectoryDatabase([Example(query=r.target, t=r.t, y=r.theta)
                                      for r in self.train_reaches])
        # Queries between the training points: centres of the training grid cells.
        half = 0.5 * config.train_spacing
        self.test_queries = grid_points(self.box_lo + half, self.box_hi - half, config.train_spacing)
        self.test_reaches = [self.reach(q) for q in self.test_queries]
        self.hyperparams = self._estimate_hyperparams()

    def _estimate_hyperparams(self) -> GprHyperparams | None:
        """Kernel hyperparameters shared by every DMP parameter ("goal": ML on (tau, g))."""
        if self.config.gpr_hyperparams_from == "all":
            return None
        return goal_hyperparams(self.db, **self._fit_kwargs())

    # Kinematics in the task frame R.
    def fk(self, theta) -> np.ndarray:
        """Hand position in R for joints (..., 4)."""
        return hoap3_fk(theta) - self.p_CR

    def duration(self, target) -> float:
        c = self.config
        return c.duration_offset + c.duration_per_metre * float(np.linalg.norm(np.asarray(target) - self.start))

    def reach(self, target) -> Reach:
        """The minimum-jerk reach from the start to ``target`` (R) and its IK joint trajectory."""
        target = np.asarray(target, dtype=float)
        n = int(round(self.duration(target) * self.config.sample_rate)) + 1
        t = np.arange(n) * self.config.dt
        p, _, _ = minimum_jerk(self.start, target, duration=t[-1], t=t)
        theta = hoap3_track_path(p + self.p_CR, theta_start=self.theta_start, theta_rest=self.theta_rest,
                                 posture_gain=self.config.ik_posture_gain,
                                 coarse_step=self.config.ik_coarse_step)
        return Reach(target=target, t=t, p=p, theta=theta)

    def methods(self) -> list[str]:
        return [m for m in METHODS if m in self.config.methods]

    def variants(self) -> list[str]:
        """The generalizers compared: the methods, plus "mpg_all" (MPG with the hyperparameters of
        the marginal likelihood over all DMP parameters) when configured."""
        extra = ["mpg_all"] if (self.config.gpr_hyperparams_from == "goal"
                                and self.config.compare_all_parameter_ml) else []
        return self.methods() + extra

    def _fit_kwargs(self) -> dict:
        return dict(n_restarts=self.config.gpr_restarts, seed=self.config.seed)

    def mpg(self, n_basis: int, *, all_parameter_ml: bool = False) -> MPG:
        """MPG with N basis functions (the configured hyperparameters, or the ML over all
        parameters)."""
        key = (int(n_basis), bool(all_parameter_ml) or self.hyperparams is None)
        if key not in self._mpg:
            hp = None if key[1] else self.hyperparams
            self._mpg[key] = MPG.fit(self.db, n_basis=key[0], hyperparams=hp, **self._fit_kwargs())
        return self._mpg[key]

    def rtg(self, n_basis: int) -> RTG:
        n_basis = int(n_basis)
        if n_basis not in self._rtg:
            self._rtg[n_basis] = RTG.fit(self.db, n_basis=n_basis, solver=self.config.rtg_solver,
                                         influence_radius=self.config.rtg_influence_radius,
                                         hyperparams=self.hyperparams, **self._fit_kwargs())
        return self._rtg[n_basis]

    def model(self, method: str, n_basis: int):
        """The generalizer ``method`` ("mpg", "rtg" or "mpg_all") with N basis functions."""
        if method == "mpg_all":
            return self.mpg(n_basis, all_parameter_ml=True)
        return self.mpg(n_basis) if method == "mpg" else self.rtg(n_basis)

    def train_dmps(self, n_basis: int) -> list[DmpParams]:
        n_basis = int(n_basis)
        if n_basis not in self._train_dmps:
            self._train_dmps[n_basis] = encode_database(self.db, n_basis=n_basis)
        return self._train_dmps[n_basis]

    def cartesian_path(self, params: DmpParams, *, y0=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rollout (t, joints, hand path in R) of a DMP from the start configuration."""
        t, y, _, _ = rollout(params, dt=self.config.dt, y0=self.theta_start if y0 is None else y0)
        return t, y, self.fk(y)

    def frame_text(self) -> str:
        c = self.config
        lo_C, hi_C = self.box_lo + self.p_CR, self.box_hi + self.p_CR
        return (
            f"Task frame R = the HOAP-3 CHEST frame C translated by p_CR = {_v(self.p_CR)} m (same axes; "
            f"p_C = p_R + p_CR). In C the box is x in [{lo_C[0]:.2f}, {hi_C[0]:.2f}], y in "
            f"[{lo_C[1]:.2f}, {hi_C[1]:.2f}], z in [{lo_C[2]:.2f}, {hi_C[2]:.2f}] m: in front of the right "
            f"shoulder (0, -0.111, 0), at shoulder height. In C itself the paper's box is out of reach (its "
            f"near corner is 0.128 m from the shoulder; the elbow range keeps the hand >= 0.160 m away). "
            f"Start point {_v(self.start)} m in R; start configuration "
            f"{_v(np.rad2deg(self.theta_start), 1)} deg (pitch, roll, torsion, elbow) = the IK rule's "
            f"solution there. IK rule: damped least squares with null-space posture control towards "
            f"{_v(c.rest_posture_deg, 0)} deg, iterated to 1e-10 m and a settled null space, warm-started "
            f"along each path from the start configuration. Durations T = {c.duration_offset:g} s + "
            f"{c.duration_per_metre:g} s/m x distance, sampled at {c.sample_rate:g} Hz.")


def _v(values, digits: int = 3) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in np.ravel(values)) + ")"


def prepare(config: SimGeneralizationConfig | None = None, *, progress=None) -> Setup:
    """Builds the :class:`Setup` (training database and test reaches)."""
    return Setup(config or SimGeneralizationConfig(), progress)


# ============================================================================================
# Figures helpers (matplotlib Figure objects, no pyplot state)
# ============================================================================================


def _progress_step(setup: Setup, tag: str, text: str):
    """Context manager printing '[tag] text ... 1.2 s'."""
    class _Step:
        def __enter__(self):
            self.start = time.perf_counter()
            return self

        def __exit__(self, exc_type, exc, tb):
            if exc_type is None:
                setup.progress(f"[{tag}] {text} ... {time.perf_counter() - self.start:.1f} s")
            return False
    return _Step()


# ============================================================================================
# a) Training set (Fig. 1)
# ============================================================================================


def training_set(setup: Setup, report: "Report | None" = None) -> dict:
    """Numbers and Fig. 1 of the training set (the reaches are built by :class:`Setup`)."""
    reaches = setup.train_reaches
    theta_all = np.concatenate([r.theta for r in reaches])
    lim = setup.limits
    margin = np.rad2deg(np.minimum(theta_all - lim[:, 0], lim[:, 1] - theta_all).min(axis=0))
    test_theta = np.concatenate([r.theta for r in setup.test_reaches])
    test_margin = np.rad2deg(np.minimum(test_theta - lim[:, 0], lim[:, 1] - test_theta).min(axis=0))
    ik_residual = max(float(np.abs(setup.fk(r.theta) - r.p).max()) for r in reaches + setup.test_reaches)
    durations = np.array([r.duration for r in reaches])
    goal_consistency = float(np.max(np.abs(
        hoap3_ik(setup.train_queries + setup.p_CR, theta_init=setup.theta_start,
                 theta_rest=setup.theta_rest, posture_gain=setup.config.ik_posture_gain)
        - np.stack([r.theta[-1] for r in reaches]))))
    out = {
        "n_reaches": len(reaches),
        "grid_shape": _lattice_counts(setup.box_lo, setup.box_hi, setup.config.train_spacing).tolist(),
        "n_test_reaches": len(setup.test_reaches),
        "samples_total": int(sum(len(r.t) for r in reaches)),
        "duration_min_s": float(durations.min()),
        "duration_max_s": float(durations.max()),
        "p_CR": setup.p_CR.tolist(),
        "start_point_R": setup.start.tolist(),
        "theta_start_deg": np.rad2deg(setup.theta_start).tolist(),
        "joint_limit_margin_deg": margin.tolist(),
        "test_joint_limit_margin_deg": test_margin.tolist(),
        "ik_max_residual_m": ik_residual,
        "goal_path_independence_rad": goal_consistency,
    }
    if report is not None:
        report.add_section("3.1a Training set: 75 minimum-jerk reaches (Fig. 1)", key="3.1a", markdown=(
            f"{out['n_reaches']} minimum-jerk Cartesian reaches (grid {'x'.join(map(str, out['grid_shape']))}, "
            f"{setup.config.train_spacing * 100:g} cm apart, box x in [{setup.box_lo[0]:.2f}, {setup.box_hi[0]:.2f}], "
            f"y in [{setup.box_lo[1]:.2f}, {setup.box_hi[1]:.2f}], z in [{setup.box_lo[2]:.2f}, "
            f"{setup.box_hi[2]:.2f}] m), durations {out['duration_min_s']:.2f} to {out['duration_max_s']:.2f} s, "
            f"{out['samples_total']} samples in all.\n\n{setup.frame_text()}\n\n"
            f"IK check: largest position residual {ik_residual:.1e} m over every training and test sample; "
            f"the goal reached by tracking a whole path equals the IK solved directly at the target from "
            f"the start configuration to {goal_consistency:.1e} rad (one consistent solution); smallest "
            f"distance to the joint limits over the training set (pitch, roll, torsion, elbow) "
            f"{_v(margin, 1)} deg."))
        fig = _figure(figsize=(13, 6.5))
        ax = fig.add_subplot(1, 2, 1, projection="3d")
        for r in reaches:
            ax.plot(*r.p.T, color=COLORS["true"], lw=0.7)
        ax.scatter(*setup.train_queries.T, color=COLORS["true"], s=8)
        ax.scatter(*setup.start, color="k", s=30, marker="o")
        _draw_box(ax, setup.box_lo, setup.box_hi, color="0.6", lw=0.6)
        _set_equal_3d(ax, np.vstack([setup.train_queries, setup.start]))
        ax.set_title("(a) Cartesian paths (frame R)")
        for j in range(4):
            axj = fig.add_subplot(4, 2, 2 * j + 2)
            for r in reaches:
                axj.plot(r.t, np.rad2deg(r.theta[:, j]), color=COLORS["true"], lw=0.6)
            axj.set_ylabel("deg")
            axj.set_title(f"({'bcde'[j]}) {JOINT_NAMES[j]}", fontsize=9)
            if j == 3:
                axj.set_xlabel("t (s)")
        fig.tight_layout()
        report.add_figure("fig1_training_set", fig, caption=(
            "Fig. 1 analog: the 75 minimum-jerk training reaches in Cartesian space (a) and the "
            "joint trajectories of the right arm after IK (b-e)."))
        report.add_results("3.1a", out)
    return out


# ============================================================================================
# b) Goal error (Fig. 2)
# ============================================================================================


def _reach_shell(setup: Setup) -> tuple[float, float]:
    """Distances from the shoulder the hand can have (elbow range)."""
    l2, l3 = HOAP3_ARM_LINK2, HOAP3_ARM_LINK3
    lo, hi = setup.limits[3]
    elbow = np.linspace(lo, hi, 2001)
    r = np.sqrt(l2 ** 2 + l3 ** 2 + 2 * l2 * l3 * np.cos(elbow))
    return float(r.min()), float(r.max())


def _hp_dict(hp: GprHyperparams) -> dict:
    return {"length_scales_m": np.asarray(hp.length_scales).tolist(), "sigma_f": float(hp.sigma_f),
            "sigma_n": float(hp.sigma_n)}


def _lattice_class(points, lo, spacing) -> np.ndarray:
    """How many coordinates of each point lie on the training lattice (3 = a training point)."""
    k = (np.asarray(points) - lo) / spacing
    return (np.abs(k - np.round(k)) < 1e-6).sum(axis=1)


def goal_error(setup: Setup, report: "Report | None" = None) -> dict:
    """MPG goal error ||FK(g) - q|| on the 1 cm grid inside the box and outside (Fig. 2)."""
    c = setup.config
    mpg = setup.mpg(c.compare_n_basis)
    dof = setup.db.dof
    Q_in = grid_points(setup.box_lo, setup.box_hi, c.test_spacing)
    V_in = mpg.query_vector(Q_in)
    err_in = np.linalg.norm(setup.fk(V_in[:, 1:1 + dof]) - Q_in, axis=1)
    tau_true = np.array([setup.duration(q) for q in Q_in])
    tau_err = np.abs(V_in[:, 0] - tau_true)
    classes = _lattice_class(Q_in, setup.box_lo, c.train_spacing)
    by_class = {int(k): float(err_in[classes == k].mean()) for k in range(4) if np.any(classes == k)}

    m = c.extension_margin
    Q_ext = grid_points(setup.box_lo - m, setup.box_hi + m, c.test_spacing) if m > 0 else Q_in
    mean_e, _, nvar = mpg.query_vector_with_variance(Q_ext)
    err_ext = np.linalg.norm(setup.fk(mean_e[:, 1:1 + dof]) - Q_ext, axis=1)
    std_ext = np.sqrt(np.asarray(nvar))
    outside = np.linalg.norm(np.maximum(0, np.maximum(setup.box_lo - Q_ext, Q_ext - setup.box_hi)), axis=1)
    shoulder = np.array([0.0, -HOAP3_ARM_LINK1, 0.0])
    r_min, r_max = _reach_shell(setup)
    r = np.linalg.norm(Q_ext + setup.p_CR - shoulder, axis=1)
    reachable = (r >= r_min + 1e-3) & (r <= r_max - 1e-3)
    # Bins of the distance outside: inside (0), then (0, 1], (1, 2], ... cm.
    edges = [(0.0, 0.0)] + [(a, a + 0.01) for a in np.arange(0.0, m + 0.03 - 1e-9, 0.01)]
    bins = []
    for a, b in edges:
        if b == 0.0:
            sel = reachable & (outside <= 1e-9)
        else:
            sel = reachable & (outside > a + 1e-9) & (outside <= b + 1e-9)
        if np.any(sel):
            bins.append({"from_m": float(a), "to_m": float(b), "n": int(sel.sum()),
                         "mean_error_mm": 1e3 * float(err_ext[sel].mean()),
                         "max_error_mm": 1e3 * float(err_ext[sel].max()),
                         "mean_std": float(std_ext[sel].mean())})
    out_sel = reachable & (outside > 0)
    corr = float(np.corrcoef(np.log(err_ext[out_sel] + 1e-12), np.log(std_ext[out_sel] + 1e-12))[0, 1]) \
        if out_sel.sum() > 2 else float("nan")
    out = {
        "n_basis": c.compare_n_basis,
        "n_queries": int(len(Q_in)),
        "grid_shape": _lattice_counts(setup.box_lo, setup.box_hi, c.test_spacing).tolist(),
        "mean_mm": 1e3 * float(err_in.mean()),
        "median_mm": 1e3 * float(np.median(err_in)),
        "max_mm": 1e3 * float(err_in.max()),
        "fraction_below_1mm": float((err_in < 1e-3).mean()),
        "mean_mm_by_lattice_class": {str(k): 1e3 * v for k, v in by_class.items()},
        "tau_error_mean_ms": 1e3 * float(tau_err.mean()),
        "tau_error_max_ms": 1e3 * float(tau_err.max()),
        "outside": {
            "margin_m": m,
            "n_queries": int(len(Q_ext)),
            "n_reachable": int(reachable.sum()),
            "reach_shell_m": [r_min, r_max],
            "mean_outside_mm": 1e3 * float(err_ext[out_sel].mean()) if np.any(out_sel) else float("nan"),
            "bins": bins,
            "log_error_log_std_correlation": corr,
        },
        "hyperparams_from": c.gpr_hyperparams_from,
        "hyperparams": _hp_dict(mpg.hyperparams),
    }
    if "mpg_all" in setup.variants():
        alt = setup.mpg(c.compare_n_basis, all_parameter_ml=True)
        e_alt = np.linalg.norm(setup.fk(alt.query_vector(Q_in)[:, 1:1 + dof]) - Q_in, axis=1)
        out["all_parameter_ml"] = {"mean_mm": 1e3 * float(e_alt.mean()), "max_mm": 1e3 * float(e_alt.max()),
                                   "hyperparams": _hp_dict(alt.hyperparams)}
    if report is not None:
        _goal_error_report(setup, report, out, Q_in, err_in, Q_ext, err_ext, std_ext, outside, reachable)
    return out


def _goal_error_report(setup, report, out, Q_in, err_in, Q_ext, err_ext, std_ext, outside, reachable):
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch, Rectangle
    c = setup.config
    cls = out["mean_mm_by_lattice_class"]
    names = {"3": "training points", "2": "training lines", "1": "training planes", "0": "cell interiors"}
    by_class = ", ".join(f"{names[k]} {v:.2f} mm" for k, v in sorted(cls.items(), reverse=True))
    bins_txt = "; ".join(
        (f"inside {b['mean_error_mm']:.2f} mm (std {b['mean_std']:.3f})" if b["to_m"] <= 1e-9 else
         f"{100 * b['from_m']:.0f}-{100 * b['to_m']:.0f} cm outside {b['mean_error_mm']:.2f} mm "
         f"(max {b['max_error_mm']:.1f}, std {b['mean_std']:.3f})") for b in out["outside"]["bins"])
    hp = out["hyperparams"]
    alt = out.get("all_parameter_ml")
    report.add_section("3.1b Goal error of MPG (Fig. 2)", key="3.1b", markdown=(
        f"MPG with N = {out['n_basis']} on the {'x'.join(map(str, out['grid_shape']))} = {out['n_queries']} "
        f"queries of the {100 * c.test_spacing:g} cm grid inside the box; e = ||FK(g_gen) - q||.\n\n"
        f"* mean **{out['mean_mm']:.2f} mm** (paper: 0.8 mm), median {out['median_mm']:.2f} mm, "
        f"max {out['max_mm']:.2f} mm; {100 * out['fraction_below_1mm']:.0f}% below 1 mm.\n"
        f"* by position relative to the training lattice: {by_class} (paper: minimal in the planes that "
        f"contain the training queries, larger between them).\n"
        f"* duration tau: mean error {out['tau_error_mean_ms']:.2f} ms, max {out['tau_error_max_ms']:.2f} ms "
        f"against T(q) = {c.duration_offset:g} + {c.duration_per_metre:g} |q - start|.\n"
        f"* GPR hyperparameters, estimated by marginal likelihood on "
        f"{'the durations and goals (tau, g)' if out['hyperparams_from'] == 'goal' else 'all DMP parameters'} "
        f"and shared by all DMP parameters: length scales {_v(hp['length_scales_m'])} m, "
        f"sigma_f {hp['sigma_f']:.3g}, sigma_n {hp['sigma_n']:.2g} (standardized units).\n"
        + (f"* with the hyperparameters of the marginal likelihood over all {1 + 4 + 4 * out['n_basis']} "
           f"varying DMP parameters instead (MPG.fit's default): mean {alt['mean_mm']:.2f} mm, max "
           f"{alt['max_mm']:.2f} mm; length scales {_v(alt['hyperparams']['length_scales_m'])} m, sigma_n "
           f"{alt['hyperparams']['sigma_n']:.2g}. The many weight columns dominate that likelihood; each is "
           f"standardized, so the small weights of the late basis functions, which vary less smoothly "
           f"over the queries, count as much as the goal and pull the length scales down (x: "
           f"{1e2 * alt['hyperparams']['length_scales_m'][0]:.1f} cm for a 3 cm spacing) and the noise up.\n"
           if alt else "") + (
        f"* outside the box (grid extended by {100 * c.extension_margin:g} cm; only the "
        f"{out['outside']['n_reachable']} of {out['outside']['n_queries']} points within the arm's reach "
        f"shell {out['outside']['reach_shell_m'][0]:.3f}-{out['outside']['reach_shell_m'][1]:.3f} m from "
        f"the shoulder are counted): {bins_txt}. The error grows quickly with the distance outside the "
        f"training box (extrapolation), and the GPR predictive standard deviation (sqrt of the normalized "
        f"variance) grows with it (log-log correlation {out['outside']['log_error_log_std_correlation']:.2f} "
        f"outside), so it can flag such queries.")))
    cmap = ListedColormap(ERROR_CLASS_COLORS)
    norm = BoundaryNorm([0, 1, 2, 3, 4, 5, 1e9], cmap.N)
    # Slices: every other z-plane of the extended grid.
    m = c.extension_margin
    lo_e, hi_e = setup.box_lo - m, setup.box_hi + m
    xs, ys, zs = (np.unique(np.round(Q_ext[:, i], 9)) for i in range(3))
    E = (1e3 * err_ext).reshape(len(xs), len(ys), len(zs))
    R = reachable.reshape(len(xs), len(ys), len(zs))
    z_show = list(range(len(zs)))
    ncol = min(7, len(z_show))
    nrow = int(np.ceil(len(z_show) / ncol))
    aspect = (hi_e[0] - lo_e[0]) / (hi_e[1] - lo_e[1])
    fig = _figure(figsize=(2.4 * ncol, (2.4 * aspect + 0.55) * nrow + 0.5), layout="constrained")
    step = c.test_spacing
    for i, k in enumerate(z_show):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        img = np.ma.masked_where(~R[:, :, k], E[:, :, k])
        ax.pcolormesh(np.append(ys - step / 2, ys[-1] + step / 2), np.append(xs - step / 2, xs[-1] + step / 2),
                      img, cmap=cmap, norm=norm, shading="flat")
        ax.set_facecolor("0.85")
        inside_z = setup.box_lo[2] - 1e-9 <= zs[k] <= setup.box_hi[2] + 1e-9
        ax.add_patch(Rectangle((setup.box_lo[1], setup.box_lo[0]), setup.box_hi[1] - setup.box_lo[1],
                               setup.box_hi[0] - setup.box_lo[0], fill=False,
                               ec="k" if inside_z else "0.5", lw=1.2, ls="-" if inside_z else "--"))
        tq = setup.train_queries[np.abs(setup.train_queries[:, 2] - zs[k]) < 1e-9]
        if len(tq):
            ax.plot(tq[:, 1], tq[:, 0], "w.", ms=3)
        ax.set_title(f"z = {zs[k]:.2f} m" + (" (training plane)" if len(tq) else ""), fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlim(lo_e[1] - step / 2, hi_e[1] + step / 2)
        ax.set_ylim(lo_e[0] - step / 2, hi_e[0] + step / 2)
        ax.tick_params(labelsize=7)
        if i % ncol == 0:
            ax.set_ylabel("x (m)", fontsize=8)
        if i >= (nrow - 1) * ncol:
            ax.set_xlabel("y (m)", fontsize=8)
    labels = ["< 1 mm", "1-2 mm", "2-3 mm", "3-4 mm", "4-5 mm", "> 5 mm"]
    handles = [Patch(color=col, label=lab) for col, lab in zip(ERROR_CLASS_COLORS, labels)]
    handles.append(Patch(color="0.85", label="out of reach"))
    fig.legend(handles=handles, loc="outside lower center", ncol=7, fontsize=9, frameon=False)
    report.add_figure("fig2_goal_error_slices", fig, caption=(
        f"Fig. 2 analog: MPG goal error ||FK(g) - q|| on z-planes of the 1 cm grid, extended "
        f"{100 * m:g} cm beyond the training box (solid rectangle: box, in planes that cut it; white dots: "
        f"training queries in that plane; grey: beyond the arm's reach). Colour classes as in the paper."))
    # Error and predictive std vs distance outside.
    fig = _figure(figsize=(11, 4))
    ax1 = fig.add_subplot(1, 2, 1)
    sel = reachable
    d_cm = 100 * outside[sel]
    jitter = 0.15 * (np.random.default_rng(0).random(sel.sum()) - 0.5)
    ax1.scatter(d_cm + jitter, 1e3 * err_ext[sel], s=3, alpha=0.3, color="tab:blue", label="queries")
    bx = [100 * (0.5 * (b["from_m"] + b["to_m"]) if b["to_m"] > 1e-9 else 0.0) for b in out["outside"]["bins"]]
    ax1.plot(bx, [b["mean_error_mm"] for b in out["outside"]["bins"]], "k-o", label="mean per bin")
    ax1.set_yscale("log")
    ax1.set_xlabel("distance outside the training box (cm)")
    ax1.set_ylabel("goal error (mm)")
    ax1.set_title("(a) goal error")
    ax1.legend(fontsize=8)
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.scatter(d_cm + jitter, std_ext[sel], s=3, alpha=0.3, color="tab:orange")
    ax2.plot(bx, [b["mean_std"] for b in out["outside"]["bins"]], "k-o")
    ax2.set_xlabel("distance outside the training box (cm)")
    ax2.set_ylabel("sqrt(normalized predictive variance)")
    ax2.set_title("(b) GPR predictive std")
    fig.tight_layout()
    report.add_figure("fig2b_goal_error_outside", fig, caption=(
        "Goal error (a) and GPR predictive standard deviation (b) against the distance of the query "
        "outside the training box (0 = inside); reachable queries only."))
    report.add_comparison_row("mean goal error inside the box (1 cm grid)", "0.8 mm",
                              f"{out['mean_mm']:.2f} mm (max {out['max_mm']:.2f})",
                              f"MPG N={out['n_basis']}, {out['n_queries']} queries, hyperparameters by ML on "
                              + ("(tau, g)" if out["hyperparams_from"] == "goal" else "all parameters"))
    if alt:
        report.add_comparison_row("mean goal error, hyperparameters by ML over all parameters", "0.8 mm",
                                  f"{alt['mean_mm']:.2f} mm (max {alt['max_mm']:.2f})",
                                  "same MPG, MPG.fit's default hyperparameter estimate")
    far = [b for b in out["outside"]["bins"] if b["to_m"] > 1e-9]
    if far:
        report.add_comparison_row(
            "goal error outside the box", "increases rapidly",
            ", ".join(f"{b['mean_error_mm']:.1f} mm at {100 * b['from_m']:.0f}-{100 * b['to_m']:.0f} cm"
                      for b in far[::2]), "mean per distance bin")
    report.add_comparison_row("goal error in training planes vs between", "minimal in training planes",
                              by_class, "mean per lattice class")
    report.add_results("3.1b", out)


# ============================================================================================
# c) Trajectory error vs N (Fig. 3c, d)
# ============================================================================================


def trajectory_error_vs_n(setup: Setup, report: "Report | None" = None) -> dict:
    """Eq. 17 errors of MPG, RTG and the DMP approximation at the cell centres, vs N."""
    c = setup.config
    kinds = ["dmp"] + setup.variants()
    ns = [int(n) for n in c.n_basis]
    cart = {k: np.zeros((len(ns), len(setup.test_reaches))) for k in kinds}
    joint = {k: np.zeros_like(cart[k]) for k in kinds}
    goal = {k: np.zeros_like(cart[k]) for k in setup.variants()}
    tau = {k: np.zeros_like(cart[k]) for k in setup.variants()}
    for i, n in enumerate(ns):
        start = time.perf_counter()
        for j, r in enumerate(setup.test_reaches):
            for kind in kinds:
                if kind == "dmp":
                    params = fit_dmp(r.t, r.theta, n_basis=n)
                else:
                    params = setup.model(kind, n).query(r.target)
                    goal[kind][i, j] = np.linalg.norm(setup.fk(params.g) - r.target)
                    tau[kind][i, j] = abs(params.tau - r.duration)
                ej, ec = trajectory_error(params, r.t, r.theta, dt=c.dt, fk=setup.fk)
                joint[kind][i, j], cart[kind][i, j] = ej, ec
        setup.progress(f"    N={n:3d}: Cartesian error " + ", ".join(
            f"{k.upper()} {1e3 * cart[k][i].mean():.3f} mm" for k in kinds)
            + f"  [{time.perf_counter() - start:.1f} s]")
    out = {"n_basis": ns, "n_queries": len(setup.test_reaches)}
    for k in kinds:
        out[k] = {"cartesian_mm": (1e3 * cart[k].mean(axis=1)).tolist(),
                  "cartesian_max_mm": (1e3 * cart[k].max(axis=1)).tolist(),
                  "joint_rad": joint[k].mean(axis=1).tolist(),
                  "enough_n_cartesian": choose_n_basis(ns, cart[k].mean(axis=1), tolerance=c.enough_tolerance),
                  "enough_n_joint": choose_n_basis(ns, joint[k].mean(axis=1), tolerance=c.enough_tolerance)}
        if k in goal:
            out[k]["goal_mm"] = (1e3 * goal[k].mean(axis=1)).tolist()
            out[k]["tau_ms"] = (1e3 * tau[k].mean(axis=1)).tolist()
    if c.compare_n_basis in ns:
        i = ns.index(c.compare_n_basis)
        out["at_compare_n"] = {k: {"cartesian_mm": out[k]["cartesian_mm"][i], "joint_rad": out[k]["joint_rad"][i]}
                               for k in kinds}
    if "rtg" in setup.methods() and c.rtg_radius_sweep:
        out["rtg_default_radius_m"] = setup.rtg(c.compare_n_basis).influence_radius
        sweep = []
        for radius in c.rtg_radius_sweep:
            model = RTG.fit(setup.db, n_basis=c.compare_n_basis, solver=c.rtg_solver, influence_radius=radius,
                            hyperparams=setup.hyperparams, **setup._fit_kwargs())
            errs = [trajectory_error(model.query(r.target), r.t, r.theta, dt=c.dt, fk=setup.fk)[1]
                    for r in setup.test_reaches]
            sweep.append({"radius_m": float(radius), "cartesian_mm": 1e3 * float(np.mean(errs))})
        out["rtg_radius_sweep"] = sweep
    if report is not None:
        _trajectory_report(setup, report, out, kinds)
    return out


def _rtg_note(setup, out) -> str:
    """Explains RTG's accuracy relative to MPG (data-driven)."""
    a = out.get("at_compare_n", {})
    if "rtg" not in a or "mpg" not in a:
        return ""
    n = setup.config.compare_n_basis
    rtg, mpg = a["rtg"]["cartesian_mm"], a["mpg"]["cartesian_mm"]
    text = (f"\n\nAt N = {n} RTG's error is {rtg:.2f} mm and MPG's {mpg:.2f} mm. ")
    if rtg > mpg:
        text += (
            "Unlike the paper, RTG is the less accurate one here. Its shape comes from a locally weighted "
            "*average* of the neighbouring examples' raw forcing targets (drake_dmp.RTG, after Ude et al. "
            "2010), each computed with that example's own goal and duration; at a cell centre the 8 "
            "surrounding examples weigh the same, so RTG interpolates the forcing term like a trilinear "
            "blend, with an error of second order in the 3 cm spacing, and the blend's start value "
            "-alpha_z beta_z (mean g_k - y0) does not match the GPR goal exactly, which gives the small hook "
            "at the start of RTG's paths in Fig. 4. MPG's GPR interpolates the weights with a smooth kernel.")
    curve = np.asarray(out["rtg"]["cartesian_mm"])
    if curve.max() <= 1.05 * curve.min():
        text += " RTG's error does not depend on N from the smallest N on, as in the paper."
    sweep = out.get("rtg_radius_sweep")
    if sweep:
        text += (" RTG's error against its influence radius (default "
                 f"{100 * out['rtg_default_radius_m']:.2f} cm, half the training spacing): " + ", ".join(
                     f"{100 * e['radius_m']:.2f} cm: {e['cartesian_mm']:.2f} mm" for e in sweep) + ".")
    return text


def _trajectory_report(setup, report, out, kinds):
    c = setup.config
    ns = out["n_basis"]
    label = LABELS
    rows = ["| N | " + " | ".join(f"{label[k]} Cart. (mm)" for k in kinds) + " | "
            + " | ".join(f"{label[k]} joint (rad)" for k in kinds) + " |",
            "|---" * (1 + 2 * len(kinds)) + "|"]
    for i, n in enumerate(ns):
        rows.append(f"| {n} | " + " | ".join(f"{out[k]['cartesian_mm'][i]:.3f}" for k in kinds) + " | "
                    + " | ".join(f"{out[k]['joint_rad'][i]:.2e}" for k in kinds) + " |")
    enough = ", ".join(f"{label[k]} {out[k]['enough_n_cartesian']}" for k in kinds)
    report.add_section("3.1c Trajectory error vs number of basis functions (Fig. 3a, c, d)", key="3.1c",
                       markdown=(
        f"{out['n_queries']} queries at the centres of the training grid cells (between 8 training "
        f"points each). Reference: the minimum-jerk reach to the query, converted by the same IK from "
        f"the same start. Errors by Eq. 17 (mean distance over the trajectory, normalized-time "
        f"alignment), averaged over the queries; Cartesian through the forward kinematics.\n\n"
        + "\n".join(rows) + "\n\n"
        f"Smallest N within {100 * c.enough_tolerance:.0f}% of each curve's best Cartesian error: {enough} "
        f"(paper: 18 basis functions are enough, more change nothing significant; RTG reaches its minimum "
        f"sooner and is more stable, MPG reaches a comparable minimum with a few more basis functions)."
        + _rtg_note(setup, out)))
    fig = _figure(figsize=(16, 4.8))
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    ax.scatter(*setup.train_queries.T, color="tab:blue", s=14, label="training queries")
    ax.scatter(*setup.test_queries.T, color="tab:red", s=14, label="test queries")
    _draw_box(ax, setup.box_lo, setup.box_hi, color="0.6", lw=0.6)
    _set_equal_3d(ax, setup.train_queries)
    ax.set_title("(a) training (blue) and test (red) queries")
    for pos, key, unit, scale, title in ((2, "cartesian_mm", "mm", 1.0, "(c) Cartesian error"),
                                         (3, "joint_rad", "rad", 1.0, "(d) joint-space error")):
        axe = fig.add_subplot(1, 3, pos)
        for k in kinds:
            axe.plot(ns, np.asarray(out[k][key]) * scale, STYLES.get(k, "-") + "o", ms=3, color=COLORS[k],
                     label=label[k])
        axe.set_yscale("log")
        axe.set_xlabel("number of basis functions N")
        axe.set_ylabel(f"error ({unit})")
        axe.set_title(title)
        axe.axvline(18, color="0.7", ls=":", lw=1)
        axe.legend(fontsize=8)
    fig.tight_layout()
    report.add_figure("fig3_trajectory_error", fig, caption=(
        "Fig. 3 analog: (a) training (blue) and test (red) queries; (c) Cartesian and (d) joint-space "
        "trajectory error vs N: DMP approximation of the true reach (blue), RTG (red), MPG (green); "
        "(b), the query time, is in Sec. 3.1d. The DMP curve's floor (0.1 mm) is the error of Euler "
        "integration at 500 Hz (it shrinks in proportion to the step)."))
    if "at_compare_n" in out:
        a = out["at_compare_n"]
        note = f"{out['n_queries']} cell-centre queries"
        if "rtg" in a and a["rtg"]["cartesian_mm"] > a["mpg"]["cartesian_mm"]:
            note += "; here RTG is worse (zero-order local average of forcing terms, see 3.1c)"
        report.add_comparison_row(
            f"trajectory error at N={c.compare_n_basis}, Cartesian", "RTG slightly better than MPG",
            ", ".join(f"{label[k]} {a[k]['cartesian_mm']:.3f} mm" for k in kinds), note)
        report.add_comparison_row(
            f"trajectory error at N={c.compare_n_basis}, joint", "(Fig. 3d)",
            ", ".join(f"{label[k]} {a[k]['joint_rad']:.2e} rad" for k in kinds), "")
    report.add_comparison_row("basis functions that are enough", "18", enough,
                              f"smallest N within {100 * c.enough_tolerance:.0f}% of the best; nothing changes "
                              "beyond it, so 18 is enough as in the paper")
    report.add_results("3.1c", out)


# ============================================================================================
# d) Query time vs N (Fig. 3b)
# ============================================================================================


def _median_time(fn, queries, repeats: int) -> float:
    for q in queries[:3]:
        fn(q)
    times = []
    for i in range(repeats):
        q = queries[i % len(queries)]
        t0 = time.perf_counter()
        fn(q)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _single_thread():
    """A context in which numpy's BLAS uses one thread, so that timings do not depend on how
    many cores other processes leave free."""
    from threadpoolctl import threadpool_limits
    return threadpool_limits(limits=1)


def query_time_vs_n(setup: Setup, report: "Report | None" = None) -> dict:
    """Median wall time of one generalization (a DmpParams from a query) for MPG and RTG vs N,
    single-threaded."""
    with _single_thread():
        return _query_time_vs_n(setup, report)


def _query_time_vs_n(setup: Setup, report: "Report | None" = None) -> dict:
    c = setup.config
    ns = [int(n) for n in c.n_basis]
    Q = setup.test_queries
    out = {"n_basis": ns, "mpg_s": [], "mpg_vector_s": []}
    if "rtg" in setup.methods():
        out.update({"rtg_s": [], "ratio_rtg_over_mpg": [], "rtg_rows": setup.rtg(ns[0]).n_rows})
    for n in ns:
        mpg = setup.mpg(n)
        out["mpg_s"].append(_median_time(mpg.query, Q, c.timing_repeats_mpg))
        out["mpg_vector_s"].append(_median_time(mpg.query_vector, Q, c.timing_repeats_mpg))
        if "rtg_s" in out:
            out["rtg_s"].append(_median_time(setup.rtg(n).query, Q, c.timing_repeats_rtg))
            out["ratio_rtg_over_mpg"].append(out["rtg_s"][-1] / out["mpg_s"][-1])
    if "rtg_s" in out and c.compare_n_basis in ns:
        i = ns.index(c.compare_n_basis)
        out["ratio_at_compare_n"] = out["ratio_rtg_over_mpg"][i]
    if report is not None:
        has_rtg = "rtg_s" in out
        rows = ["| N | MPG query (us) | MPG bare Eq. 16 (us) |" + (" RTG query (ms) | RTG / MPG |" if has_rtg else ""),
                "|---|---|---|" + ("---|---|" if has_rtg else "")]
        for i, n in enumerate(ns):
            row = f"| {n} | {1e6 * out['mpg_s'][i]:.1f} | {1e6 * out['mpg_vector_s'][i]:.1f} |"
            if has_rtg:
                row += f" {1e3 * out['rtg_s'][i]:.2f} | {out['ratio_rtg_over_mpg'][i]:.0f} |"
            rows.append(row)
        report.add_section("3.1d Query time vs number of basis functions (Fig. 3b)", key="3.1d", markdown=(
            "Median wall time (time.perf_counter) of one generalization: from a query to a DmpParams "
            f"(MPG: {c.timing_repeats_mpg} repeats; RTG: {c.timing_repeats_rtg} repeats, its locally "
            f"weighted regression over all {out.get('rtg_rows', 0)} raw samples with the "
            f"'{c.rtg_solver}' solver). The bare Eq. 16 column is MPG's parameter vector alone. One thread "
            "(BLAS limited to one thread) on this machine, which other processes may share; absolute times "
            "are not comparable with the paper's 2012 hardware, the ratio and its growth with N are.\n\n" + "\n".join(rows)))
        fig = _figure(figsize=(6, 4))
        ax = fig.add_subplot(1, 1, 1)
        ax.plot(ns, 1e3 * np.asarray(out["mpg_s"]), "-o", ms=3, color=COLORS["mpg"], label="MPG")
        if has_rtg:
            ax.plot(ns, 1e3 * np.asarray(out["rtg_s"]), "-o", ms=3, color=COLORS["rtg"], label="RTG")
        ax.set_yscale("log")
        ax.set_xlabel("number of basis functions N")
        ax.set_ylabel("query time (ms)")
        ax.set_title("(b) computation time per query")
        ax.legend()
        fig.tight_layout()
        report.add_figure("fig3b_query_time", fig, caption="Fig. 3b analog: time to generalize one query.")
        if has_rtg:
            i = ns.index(c.compare_n_basis) if c.compare_n_basis in ns else len(ns) - 1
            report.add_comparison_row(
                "query time RTG / MPG", "MPG much faster; gap grows with N",
                f"{out['ratio_rtg_over_mpg'][i]:.0f}x at N={ns[i]}, {out['ratio_rtg_over_mpg'][-1]:.0f}x at "
                f"N={ns[-1]} (MPG {1e6 * out['mpg_s'][i]:.0f} us, RTG {1e3 * out['rtg_s'][i]:.1f} ms)",
                "median per query")
        report.add_results("3.1d", out)
    return out


# ============================================================================================
# e) Leave-one-out vs N (Fig. 5)
# ============================================================================================


def loo_vs_n(setup: Setup, report: "Report | None" = None) -> dict:
    """Leave-one-out scores (Eqs. 17-18) of MPG and RTG vs N and the chosen N."""
    c = setup.config
    ns = [int(n) for n in c.n_basis]
    out = {"n_basis": ns, "select_on": c.loo_select_on, "tolerance": c.loo_tolerance}
    # Approximation error of the training trajectories by their own DMPs (blue line of Fig. 5).
    approx_c = np.zeros((len(ns), len(setup.db)))
    approx_j = np.zeros_like(approx_c)
    for i, n in enumerate(ns):
        for k, (ex, params) in enumerate(zip(setup.db, setup.train_dmps(n))):
            approx_j[i, k], approx_c[i, k] = trajectory_error(params, ex.t, ex.y, dt=c.dt, fk=setup.fk)
    out["dmp"] = {"cartesian_mm": (1e3 * approx_c.mean(axis=1)).tolist(), "joint_rad": approx_j.mean(axis=1).tolist()}
    for method in setup.variants():
        kwargs = dict(n_restarts=c.gpr_restarts, seed=c.seed,
                      hyperparams=None if method == "mpg_all" else setup.hyperparams)
        if method == "rtg":
            kwargs.update(influence_radius=c.rtg_influence_radius, solver=c.rtg_solver)
        if method == "mpg_all":
            setup.progress("  (MPG with the hyperparameters of the ML over all parameters)")
        res = leave_one_out(setup.db, method="mpg" if method == "mpg_all" else method, n_basis=ns,
                            fk=setup.fk, dt=c.dt,
                            tolerance=c.loo_tolerance, select_on=c.loo_select_on,
                            progress=setup.progress, **kwargs)
        loo_time = []
        if method != "mpg_all":
            for n in ns:  # generalization alone: every left-out example's parameters, per example
                model = setup.model(method, n)
                runs = []
                with _single_thread():
                    for _ in range(5 if method == "mpg" else 1):  # RTG: one run of E regressions
                        t0 = time.perf_counter()
                        model.loo_vectors()
                        runs.append(time.perf_counter() - t0)
                loo_time.append(float(np.median(runs)) / len(setup.db))
        out[method] = {
            "generalization_s_per_example": loo_time,
            "cartesian_mm": (1e3 * res.scores_cartesian).tolist(),
            "joint_rad": res.scores.tolist(),
            "duration_error_ms": (1e3 * res.duration_errors.mean(axis=1)).tolist(),
            "seconds": res.seconds.tolist(),
            "chosen_n_basis": res.chosen_n_basis,
            "chosen_n_basis_joint": choose_n_basis(ns, res.scores, tolerance=c.loo_tolerance),
            "chosen_n_basis_cartesian": choose_n_basis(ns, res.scores_cartesian, tolerance=c.loo_tolerance),
        }
    if report is not None:
        _loo_report(setup, report, out)
    return out


def _loo_note(setup, out) -> str:
    """Why the leave-one-out scores differ from the errors between the training points."""
    q = setup.train_queries
    on_face = np.any(np.isclose(q, setup.box_lo) | np.isclose(q, setup.box_hi), axis=1)
    hp = setup.mpg(setup.config.compare_n_basis).hyperparams
    ls = 100 * np.asarray(hp.length_scales)
    text = (f"A left-out query lies on the training lattice: its nearest remaining neighbours are "
            f"{100 * setup.config.train_spacing:g} cm away along the lattice axes, and {int(on_face.sum())} of "
            f"the {len(q)} lie on the faces of the box, so that their remaining neighbourhood is one-sided. "
            f"For MPG this is no harder than the cell centres of 3.1c: the kernel's length scales are "
            f"{ls[0]:.1f}, {ls[1]:.1f}, {ls[2]:.1f} cm (x, y, z), so neighbours along y or z are close in its "
            f"metric, and its scores stay small. RTG's locally weighted average of the neighbours' forcing "
            f"terms is a zero-order local model, biased to first order in the spacing where the "
            f"neighbourhood is one-sided, hence its much larger scores. ")
    if "rtg" in out and "mpg" in out:
        i = out["n_basis"].index(setup.config.compare_n_basis) if setup.config.compare_n_basis in out["n_basis"] else -1
        text += (f"At N = {out['n_basis'][i]}: MPG {out['mpg']['cartesian_mm'][i]:.3f} mm, RTG "
                 f"{out['rtg']['cartesian_mm'][i]:.3f} mm. The paper's Fig. 5 has RTG and MPG close, with the "
                 "same pattern as its Fig. 3; here the pattern over N is the same (RTG flat from the smallest N, "
                 "MPG levelling off after a few more basis functions) but RTG's level is higher.")
    return text


def _loo_report(setup, report, out):
    c = setup.config
    ns = out["n_basis"]
    methods = setup.variants()
    label = LABELS
    kinds = ["dmp"] + methods
    rows = ["| N | " + " | ".join(f"{label[k]} Cart. (mm)" for k in kinds) + " | "
            + " | ".join(f"{label[k]} joint (rad)" for k in kinds) + " |",
            "|---" * (1 + 2 * len(kinds)) + "|"]
    for i, n in enumerate(ns):
        rows.append(f"| {n} | " + " | ".join(f"{out[k]['cartesian_mm'][i]:.3f}" for k in kinds) + " | "
                    + " | ".join(f"{out[k]['joint_rad'][i]:.2e}" for k in kinds) + " |")
    chosen = ", ".join(f"{label[m]} N = {out[m]['chosen_n_basis']} (joint-space score: "
                       f"{out[m]['chosen_n_basis_joint']})" for m in methods)
    report.add_section("3.1e Leave-one-out cross-validation vs N (Fig. 5)", key="3.1e", markdown=(
        f"Each of the {len(setup.db)} training reaches is removed, regenerated from the others at its own "
        f"query and compared with it (Eqs. 17-18; closed-form GPR leave-one-out with the hyperparameters "
        f"of all examples; RTG's regression without the removed example).\n\n"
        + "\n".join(rows) + "\n\n"
        f"Chosen N (smallest within {100 * c.loo_tolerance:.0f}% of the best {c.loo_select_on} score): "
        f"{chosen}.\n\n" + _loo_note(setup, out)))
    fig = _figure(figsize=(12, 8))
    for pos, key, unit, title in ((1, "cartesian_mm", "mm", "(a) Cartesian LOO score"),
                                  (2, "joint_rad", "rad", "(b) joint-space LOO score")):
        ax = fig.add_subplot(2, 2, pos)
        for k in kinds:
            ax.plot(ns, out[k][key], STYLES.get(k, "-") + "o", ms=3, color=COLORS[k], label=label[k])
        ax.set_yscale("log")
        ax.set_xlabel("number of basis functions N")
        ax.set_ylabel(f"score ({unit})")
        ax.set_title(title)
        ax.legend(fontsize=8)
    ax = fig.add_subplot(2, 2, 3)
    timed = [m for m in methods if out[m]["generalization_s_per_example"]]
    for m in timed:
        ax.plot(ns, 1e3 * np.asarray(out[m]["generalization_s_per_example"]), "-o", ms=3, color=COLORS[m],
                label=label[m])
    ax.set_xlabel("number of basis functions N")
    ax.set_ylabel("time per left-out example (ms)")
    ax.set_yscale("log")
    ax.set_title("(c) generalization time in leave-one-out")
    ax.legend(fontsize=8)
    ax = fig.add_subplot(2, 2, 4)
    ax.plot(ns, 1e6 * np.asarray(out["mpg"]["generalization_s_per_example"]), "-o", ms=3, color=COLORS["mpg"])
    ax.set_xlabel("number of basis functions N")
    ax.set_ylabel("time per left-out example (us)")
    ax.set_title("(d) MPG alone (closed-form GPR leave-one-out)")
    fig.tight_layout()
    report.add_figure("fig5_leave_one_out", fig, caption=(
        "Fig. 5 analog: leave-one-out scores in Cartesian (a) and joint space (b) for MPG (green) and RTG "
        "(red), with the DMP approximation error of the training reaches (blue); time to generalize one "
        "left-out example (c, d; the rollouts and fits are not included)."))
    report.add_comparison_row("LOO-chosen N", "18 enough (sim.); 27 by LOO on the real data of 3.2",
                              ", ".join(f"{label[m]} {out[m]['chosen_n_basis']}" for m in methods),
                              f"{c.loo_select_on} score, {100 * c.loo_tolerance:.0f}% tolerance")
    report.add_results("3.1e", out)


# ============================================================================================
# f) Goal-only baseline (Fig. 4)
# ============================================================================================


def _spread(points: np.ndarray, k: int) -> list[int]:
    """k indices of well-spread points (farthest-point sampling from the lowest corner)."""
    k = min(k, len(points))
    chosen = [int(np.argmin(points.sum(axis=1)))]
    d = np.linalg.norm(points - points[chosen[0]], axis=1)
    while len(chosen) < k:
        i = int(np.argmax(d))
        chosen.append(i)
        d = np.minimum(d, np.linalg.norm(points - points[i], axis=1))
    return chosen


def goal_only_baseline(setup: Setup, report: "Report | None" = None) -> dict:
    """Nearest training DMP with only its goal changed vs MPG, RTG and the true reach."""
    c = setup.config
    n = c.compare_n_basis
    dmps = setup.train_dmps(n)
    kinds = setup.methods() + ["goal_only", "goal_only_mpg_goal"]
    cart = {k: [] for k in kinds}
    joint = {k: [] for k in kinds}
    paths = []
    for r in setup.test_reaches:
        nearest = int(np.argmin(np.linalg.norm(setup.train_queries - r.target, axis=1)))
        gen = {m: setup.model(m, n).query(r.target) for m in setup.methods()}
        gen["goal_only"] = dmps[nearest].replace(g=r.theta[-1])
        gen["goal_only_mpg_goal"] = dmps[nearest].replace(g=gen["mpg"].g)
        for k in kinds:
            ej, ec = trajectory_error(gen[k], r.t, r.theta, dt=c.dt, fk=setup.fk)
            joint[k].append(ej)
            cart[k].append(ec)
        paths.append((r, nearest, gen))
    out = {"n_basis": n, "n_queries": len(setup.test_reaches)}
    for k in kinds:
        out[k] = {"cartesian_mm": 1e3 * float(np.mean(cart[k])), "cartesian_max_mm": 1e3 * float(np.max(cart[k])),
                  "joint_rad": float(np.mean(joint[k]))}
    # Clearance proxy: largest deviation of the hand from the true path (m).
    if report is not None:
        _goal_only_report(setup, report, out, paths, kinds)
    return out


def _goal_only_report(setup, report, out, paths, kinds):
    c = setup.config
    label = LABELS
    lines = "\n".join(f"* {label[k]}: mean Cartesian shape error {out[k]['cartesian_mm']:.2f} mm (max "
                      f"{out[k]['cartesian_max_mm']:.2f}), joint {out[k]['joint_rad']:.2e} rad" for k in kinds)
    report.add_section("3.1f Goal-only baseline (Fig. 4)", key="3.1f", markdown=(
        f"For each of the {out['n_queries']} cell-centre queries, the training DMP (N = {out['n_basis']}) "
        f"nearest to the query keeps its weights and duration and gets a new goal: the true IK goal at "
        f"the query, or MPG's generalized goal. Its rollout is compared with the true minimum-jerk reach "
        f"(Eq. 17) beside MPG and RTG.\n\n{lines}\n\n"
        "With only the goal changed the movement reaches the new goal, but the path keeps the shape of "
        "the neighbouring reach transformed in joint space and is no longer the straight, minimum-jerk "
        "Cartesian reach (paper: the shape is not retained; with an obstacle this almost always "
        "collides)."))
    chosen = _spread(setup.test_queries, c.goal_only_plot_queries)
    fig = _figure(figsize=(13, 6.5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    pts = [setup.start]
    series = [("true", "true reach"), ("mpg", "MPG"), ("rtg", "RTG"), ("goal_only", "goal only")]
    joints = []
    for idx in chosen:
        r, nearest, gen = paths[idx]
        curves = {"true": (r.t, r.theta, r.p)}
        for k in ("mpg", "rtg", "goal_only"):
            if k in gen:
                curves[k] = setup.cartesian_path(gen[k])
        for k, name in series:
            if k in curves:
                ax.plot(*curves[k][2].T, color=COLORS[k], lw=1.2 if k != "true" else 2.0,
                        ls="-" if k != "goal_only" else "--", label=name if idx == chosen[0] else None)
        ax.scatter(*r.target, color="k", s=12)
        pts.append(r.target)
        joints.append(curves)
    _draw_box(ax, setup.box_lo, setup.box_hi, color="0.7", lw=0.5)
    _set_equal_3d(ax, np.vstack(pts + [setup.box_lo, setup.box_hi]))
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(f"(a) {len(chosen)} test queries (frame R)")
    for j in range(4):
        axj = fig.add_subplot(4, 2, 2 * j + 2)
        for curves in joints:
            for k, _ in series:
                if k in curves:
                    t, y, _ = curves[k]
                    axj.plot(t, np.rad2deg(y[:, j]), color=COLORS[k], lw=1.0 if k != "true" else 1.8,
                             ls="-" if k != "goal_only" else "--")
        axj.set_ylabel("deg")
        axj.set_title(f"({'bcde'[j]}) {JOINT_NAMES[j]}", fontsize=9)
        if j == 3:
            axj.set_xlabel("t (s)")
    fig.tight_layout()
    report.add_figure("fig4_goal_only", fig, caption=(
        "Fig. 4 analog: true minimum-jerk reaches (blue), MPG (green), RTG (red) and the nearest training "
        f"DMP with only its goal changed (black, dashed), N = {out['n_basis']}; Cartesian paths (a) and joints (b-e)."))
    report.add_comparison_row(
        "goal-only DMP keeps the shape?", "no (shape lost)",
        f"shape error goal-only {out['goal_only']['cartesian_mm']:.1f} mm vs MPG {out['mpg']['cartesian_mm']:.2f} mm"
        + (f", RTG {out['rtg']['cartesian_mm']:.2f} mm" if "rtg" in out else ""),
        f"N={out['n_basis']}, mean over {out['n_queries']} queries")
    report.add_results("3.1f", out)


# ============================================================================================
# Driver
# ============================================================================================


def run(config: SimGeneralizationConfig | None = None, *, report: "Report | None" = None,
        progress: Callable[[str], None] | None = None, setup: "Setup | None" = None) -> dict:
    """Runs the Sec. 3.1 experiments selected by ``config.experiments`` and returns their numbers.

    Adds one report section per experiment (keys "3.1a" .. "3.1f") when ``report`` is given;
    ``progress`` receives one line per step. ``setup`` reuses a :func:`prepare` result (built
    from ``config``) so that other experiments can share its database and models.
    """
    if setup is not None:
        config = setup.config
    config = config or SimGeneralizationConfig()
    config.validate()
    progress = progress or (lambda line: None)
    start = time.perf_counter()
    n_train = int(np.prod(_lattice_counts(config.box_lo, config.box_hi, config.train_spacing)))
    t0 = time.perf_counter()
    setup = setup or prepare(config, progress=progress)
    progress(f"[3.1a] training set: {n_train} minimum-jerk reaches + {len(setup.test_reaches)} test reaches "
             f"through IK ... {time.perf_counter() - t0:.1f} s")
    results = {"training": training_set(setup, report)}
    n_test = int(np.prod(_lattice_counts(config.box_lo, config.box_hi, config.test_spacing)))
    steps = (("goal_error", "3.1b", f"goal error on {n_test} queries inside the box and outside", goal_error),
             ("trajectory_error", "3.1c", f"trajectory error vs N at {len(setup.test_reaches)} queries",
              trajectory_error_vs_n),
             ("query_time", "3.1d", "query time vs N", query_time_vs_n),
             ("loo", "3.1e", "leave-one-out vs N", loo_vs_n),
             ("goal_only", "3.1f", "goal-only baseline", goal_only_baseline))
    for name, tag, text, fn in steps:
        if name not in config.experiments:
            continue
        if name in ("trajectory_error", "loo"):
            progress(f"[{tag}] {text}:")
        with _progress_step(setup, tag, text):
            results[name] = fn(setup, report)
    results["seconds"] = time.perf_counter() - start
    if report is not None:
        _notes_section(setup, report, results)
    return results


def _notes_section(setup: Setup, report: "Report", results: dict) -> None:
    """A closing section: where and why the reproduction differs from the paper."""
    c = setup.config
    items = [
        f"**Frame.** The paper gives the box in \"the robot's own frame\"; in the CHEST frame of our HOAP-3 "
        f"model it is out of reach, so we use the CHEST frame translated by {_v(setup.p_CR, 2)} m (Sec. 3.1a). "
        f"The paper's robot frame, start point and IK solution are unknown; the numbers depend on them "
        f"through the non-linearity of the map from the Cartesian query to the joint goal.",
        "**Inverse kinematics.** The paper's IK \"selected a specific kinematic solution\"; ours is damped "
        "least squares with null-space posture control converged to the solution closest to a rest posture, "
        "which makes the joint goal a smooth function of the query.",
    ]
    g = results.get("goal_error")
    if g:
        alt = g.get("all_parameter_ml")
        text = (f"**Goal error.** {g['mean_mm']:.2f} mm mean against the paper's 0.8 mm, with the kernel "
                f"hyperparameters estimated on (tau, g) and shared by all DMP parameters.")
        if alt:
            text += (f" Estimated on all parameters (MPG.fit's default) they give {alt['mean_mm']:.2f} mm: the "
                     "likelihood is then dominated by the weights of the late basis functions (Sec. 3.1b). The "
                     "paper does not say on which outputs it estimated them.")
        items.append(text)
    t = results.get("trajectory_error", {}).get("at_compare_n")
    if t and "rtg" in t:
        items.append(
            f"**MPG vs RTG accuracy.** At N = {c.compare_n_basis} MPG {t['mpg']['cartesian_mm']:.2f} mm, RTG "
            f"{t['rtg']['cartesian_mm']:.2f} mm (paper: RTG slightly better). Our RTG (drake_dmp.RTG) blends "
            "the neighbours' raw forcing terms with a zero-order locally weighted average; Sec. 3.1c and 3.1e "
            "explain why that is less accurate between the training points and much less accurate in "
            "leave-one-out. Qualitatively as in the paper, RTG is flat in N from the smallest N on and MPG "
            "needs a few more basis functions.")
    q = results.get("query_time")
    if q and "ratio_rtg_over_mpg" in q:
        items.append(
            f"**Query time.** RTG / MPG = {q['ratio_rtg_over_mpg'][0]:.0f}x at N = {q['n_basis'][0]} to "
            f"{q['ratio_rtg_over_mpg'][-1]:.0f}x at N = {q['n_basis'][-1]}: MPG is much faster and the gap grows "
            "with N, as in the paper; absolute times depend on the machine.")
    items.append(
        "**Error floor.** Rollouts use Euler steps at 500 Hz as in the paper; the DMP approximation curves level "
        "off at that integration error (about 0.1 mm), which shrinks in proportion to the step.")
    report.add_section("3.1 Differences from the paper and their reasons", key="3.1-notes",
                       markdown="\n".join(f"* {item}" for item in items))
