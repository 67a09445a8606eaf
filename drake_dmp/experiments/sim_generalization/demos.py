"""The demonstrations of Sec. 3.1: minimum-jerk reaches through the IK rule, the training
database, the test reaches and the fitted generalizers (cached per N)."""

from collections import namedtuple
from typing import Callable

import numpy as np

from drake_dmp.database import Example, TrajectoryDatabase
from drake_dmp.dmp import DmpParams, rollout
from drake_dmp.experiments.sim_generalization.config import METHODS, SimGeneralizationConfig
from drake_dmp.gpr import GprHyperparams
from drake_dmp.grids import grid_points
from drake_dmp.kinematics import hoap3_fk, hoap3_ik, hoap3_track_path
from drake_dmp.minjerk import minimum_jerk
from drake_dmp.mpg import MPG, encode_database, goal_hyperparams
from drake_dmp.robots import hoap3_arm_limits
from drake_dmp.rtg import RTG

__all__ = ["Reach", "Setup", "prepare"]


class Reach(namedtuple("Reach", "target t p theta")):
    """A minimum-jerk reach: target (R), times (n,), hand path in R (n, 3), joints (n, 4)."""

    @property
    def duration(self) -> float:
        """T (s)."""
        return float(self.t[-1])


class Setup:
    """Everything the sub-experiments share: frame, IK rule, training database, test reaches,
    and the fitted models (cached, built on first use)."""

    def __init__(self, config: SimGeneralizationConfig, *, progress: Callable[[str], None] | None = None):
        config.validate()
        self.config, self.progress, self._cache = config, progress or (lambda line: None), {}
        self.p_CR, self.box_lo, self.box_hi, self.start = (np.asarray(v, dtype=float) for v in (
            config.p_CR, config.box_lo, config.box_hi, config.start_point))
        self.theta_rest = np.deg2rad(np.asarray(config.rest_posture_deg, dtype=float))
        self.limits = hoap3_arm_limits("right")
        self.theta_start = hoap3_ik(self.start + self.p_CR, theta_init=self.theta_rest,
                                    theta_rest=self.theta_rest, posture_gain=config.ik_posture_gain)
        self.train_queries = grid_points(self.box_lo, self.box_hi, config.train_spacing)
        self.train_reaches = [self.reach(q) for q in self.train_queries]
        self.db = TrajectoryDatabase([Example(query=r.target, t=r.t, y=r.theta) for r in self.train_reaches])
        # Queries between the training points: centres of the training grid cells.
        half = 0.5 * config.train_spacing
        self.test_queries = grid_points(self.box_lo + half, self.box_hi - half, config.train_spacing)
        self.test_reaches = [self.reach(q) for q in self.test_queries]
        # The kernel shared by every DMP parameter: ML on (tau, g) ("goal"), or each fit's own ("all").
        self.hyperparams: GprHyperparams | None = (None if config.gpr_hyperparams_from == "all"
                                                   else goal_hyperparams(self.db, **self.fit_kwargs()))

    def _cached(self, key, build):
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    def fk(self, theta) -> np.ndarray:
        """Hand position in R for joints (..., 4)."""
        return hoap3_fk(theta) - self.p_CR

    def duration(self, target) -> float:
        """The reach duration T(target) (s)."""
        c = self.config
        return c.duration_offset + c.duration_per_metre * float(np.linalg.norm(np.asarray(target) - self.start))

    def reach(self, target) -> Reach:
        """The minimum-jerk reach from the start to ``target`` (R) and its IK joint trajectory."""
        target, c = np.asarray(target, dtype=float), self.config
        t = np.arange(int(round(self.duration(target) * c.sample_rate)) + 1) * c.dt
        p, _, _ = minimum_jerk(self.start, target, duration=t[-1], t=t)
        theta = hoap3_track_path(p + self.p_CR, theta_start=self.theta_start, theta_rest=self.theta_rest,
                                 posture_gain=c.ik_posture_gain, coarse_step=c.ik_coarse_step)
        return Reach(target=target, t=t, p=p, theta=theta)

    def methods(self) -> list[str]:
        """The configured methods in :data:`METHODS` order."""
        return [m for m in METHODS if m in self.config.methods]

    def variants(self) -> list[str]:
        """The methods, plus "mpg_all" (MPG with the ML over all DMP parameters) when configured."""
        c = self.config
        return self.methods() + (["mpg_all"] if c.gpr_hyperparams_from == "goal" and c.compare_all_parameter_ml else [])

    def fit_kwargs(self) -> dict:
        """The GPR optimizer settings every fit uses (restarts, seed)."""
        return dict(n_restarts=self.config.gpr_restarts, seed=self.config.seed)

    def mpg(self, n_basis: int, *, all_parameter_ml: bool = False) -> MPG:
        """MPG with N basis functions (the configured hyperparameters, or the ML over all parameters)."""
        own = bool(all_parameter_ml) or self.hyperparams is None
        return self._cached(("mpg", int(n_basis), own), lambda: MPG.fit(
            self.db, n_basis=int(n_basis), hyperparams=None if own else self.hyperparams, **self.fit_kwargs()))

    def rtg(self, n_basis: int, *, influence_radius: float | None = None) -> RTG:
        """RTG with N basis functions (the configured influence radius unless one is given)."""
        radius = self.config.rtg_influence_radius if influence_radius is None else influence_radius
        return self._cached(("rtg", int(n_basis), radius), lambda: RTG.fit(
            self.db, n_basis=int(n_basis), solver=self.config.rtg_solver, influence_radius=radius,
            hyperparams=self.hyperparams, **self.fit_kwargs()))

    def model(self, method: str, n_basis: int):
        """The generalizer ``method`` ("mpg", "rtg" or "mpg_all") with N basis functions."""
        if method == "mpg_all":
            return self.mpg(n_basis, all_parameter_ml=True)
        return self.mpg(n_basis) if method == "mpg" else self.rtg(n_basis)

    def train_dmps(self, n_basis: int) -> list[DmpParams]:
        """The training examples encoded with N basis functions (cached)."""
        return self._cached(("dmps", int(n_basis)), lambda: encode_database(self.db, n_basis=int(n_basis)))

    def cartesian_path(self, params: DmpParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rollout (t, joints, hand path in R) of a DMP from the start configuration."""
        t, y, _, _ = rollout(params, dt=self.config.dt, y0=self.theta_start)
        return t, y, self.fk(y)


def prepare(config: SimGeneralizationConfig | None = None, *,
            progress: Callable[[str], None] | None = None) -> Setup:
    """The :class:`Setup` (database, test reaches) that the 3.1 and 3.1-drake runs share."""
    return Setup(config or SimGeneralizationConfig(), progress=progress)
