"""The configuration of the Sec. 3.1 experiment and its fixed names."""

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from drake_dmp._validate import check_choice, check_fields, check_positive
from drake_dmp.grids import lattice_counts

__all__ = ["SimGeneralizationConfig", "EXPERIMENTS", "METHODS", "JOINT_NAMES"]

#: The sub-experiments a) .. f), in order.
EXPERIMENTS = ("training", "goal_error", "trajectory_error", "query_time", "loo", "goal_only")
#: The generalization methods compared.
METHODS = ("mpg", "rtg")
#: The four right-arm joints of the HOAP-3 (pitch, roll, torsion, elbow).
JOINT_NAMES = ("shoulder flexion-extension", "shoulder abduction-adduction", "upper-arm rotation",
               "elbow flexion-extension")


def _l(*values):
    return field(default_factory=lambda: list(values))


@dataclass
class SimGeneralizationConfig:
    """Sizes and settings of the Sec. 3.1 experiment (defaults: the quick size; loads with
    ``yaml_load_typed``). Metres, degrees, seconds; points in the task frame R."""

    p_CR: list[float] = _l(0.09, 0.0, -0.14)
    """Origin of R in the CHEST frame C (same axes): p_C = p_R + p_CR."""
    box_lo: list[float] = _l(0.10, -0.19, 0.08)
    box_hi: list[float] = _l(0.16, -0.07, 0.20)
    """Corners of the paper's training box in R."""
    train_spacing: float = 0.03
    test_spacing: float = 0.01
    """Spacing of the training grid (3 x 5 x 5 = 75 reaches) and the goal-error grid (1183 queries)."""
    extension_margin: float = 0.04
    """How far outside the box the goal-error sweep goes."""
    start_point: list[float] = _l(0.08, -0.13, 0.02)
    """Common start of every reach, in R."""
    rest_posture_deg: list[float] = _l(50.0, -45.0, -60.0, -90.0)
    """Rest posture of the IK rule (its solution at start_point is the start configuration)."""
    duration_offset: float = 0.8
    duration_per_metre: float = 3.0
    """Reach duration T = duration_offset + duration_per_metre * distance."""
    sample_rate: float = 500.0
    """Samples per second of the reaches and Euler rate of the rollouts (Hz)."""
    n_basis: list[int] = _l(6, 10, 14, 18, 27, 40)
    """The N swept in c), d), e)."""
    compare_n_basis: int = 18
    """N of b) and f) (the paper's 18)."""
    methods: list[str] = _l("mpg", "rtg")
    """Methods compared ("mpg" always: b) needs it)."""
    rtg_influence_radius: Optional[float] = None
    rtg_solver: str = "lstsq"
    rtg_radius_sweep: list[float] = _l(0.0075, 0.015, 0.03)
    """RTG's influence radius (None: half the training spacing), solver ("lstsq": all raw samples
    per query, the paper's comparator), and the radii at which c) also evaluates it."""
    gpr_restarts: int = 4
    seed: int = 0
    """GPR marginal-likelihood optimizer restarts and seed (the only randomness)."""
    gpr_hyperparams_from: str = "goal"
    """ML of the kernel on "goal" = (tau, g), shared by all parameters, or "all" (MPG.fit's default)."""
    compare_all_parameter_ml: bool = True
    """With "goal", also report MPG with the "all" hyperparameters ("mpg_all")."""
    loo_select_on: str = "cartesian"
    loo_tolerance: float = 0.05
    """e): the smallest N within loo_tolerance of the best "cartesian" (or "dof") score."""
    enough_tolerance: float = 0.10
    """c): "N is enough" = smallest N within this of the curve's best."""
    timing_repeats_mpg: int = 300
    timing_repeats_rtg: int = 7
    """Timed queries per N in d)."""
    goal_only_plot_queries: int = 4
    """Test queries shown in Fig. 4 (the numbers use all)."""
    ik_posture_gain: float = 0.8
    ik_coarse_step: float = 0.01
    """Null-space posture gain of the IK rule; path step of its warm start along a reach."""
    experiments: list[str] = _l(*EXPERIMENTS)
    """Which of a) .. f) run (a) always)."""

    @classmethod
    def full(cls) -> "SimGeneralizationConfig":
        """The paper's full sweep: N = 6, 8, ..., 40."""
        return cls(n_basis=list(range(6, 41, 2)), timing_repeats_mpg=1000, timing_repeats_rtg=15)

    def validate(self) -> None:
        """ValueError naming the first field that is wrong."""
        where = "SimGeneralizationConfig"
        check_fields(self, vectors={"p_CR": 3, "box_lo": 3, "box_hi": 3, "start_point": 3, "rest_posture_deg": 4},
                     positive=("train_spacing", "test_spacing", "sample_rate", "duration_per_metre",
                               "ik_coarse_step"),
                     non_negative=("duration_offset", "extension_margin", "loo_tolerance", "enough_tolerance",
                                   "ik_posture_gain"),
                     at_least={"compare_n_basis": 2, "timing_repeats_mpg": 1, "timing_repeats_rtg": 1,
                               "goal_only_plot_queries": 1, "gpr_restarts": 0, "seed": 0})
        lo, hi = np.asarray(self.box_lo), np.asarray(self.box_hi)
        if np.any(hi <= lo):
            raise ValueError(f"{where}: box_hi {self.box_hi} must exceed box_lo {self.box_lo}")
        for spacing in (self.train_spacing, self.test_spacing):
            lattice_counts(lo, hi, spacing)
        if not self.n_basis or any(isinstance(n, bool) or int(n) != n or n < 2 for n in self.n_basis):
            raise ValueError(f"{where}.n_basis must be integers >= 2, got {self.n_basis}")
        if any(m not in METHODS for m in self.methods) or "mpg" not in self.methods:
            raise ValueError(f"{where}.methods must include 'mpg' and only {METHODS}, got {self.methods}")
        for e in self.experiments:
            check_choice(e, EXPERIMENTS, f"{where}.experiments")
        check_choice(self.gpr_hyperparams_from, ("goal", "all"), f"{where}.gpr_hyperparams_from")
        check_choice(self.loo_select_on, ("dof", "cartesian"), f"{where}.loo_select_on")
        for r in self.rtg_radius_sweep:
            check_positive(r, f"{where}.rtg_radius_sweep (m)")
        if self.rtg_influence_radius is not None:
            check_positive(self.rtg_influence_radius, f"{where}.rtg_influence_radius (m, or None)")

    @property
    def dt(self) -> float:
        """The sample / Euler step (s)."""
        return 1.0 / self.sample_rate
