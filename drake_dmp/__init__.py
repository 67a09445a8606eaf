"""drake_dmp: real-time generalization of dynamic movement primitives (DMPs) from a trajectory
database by Gaussian process regression (Forte, Gams, Morimoto, Ude 2012), with Drake systems.

The numerical core (this package's top level) is pure numpy/scipy::

    import drake_dmp as dd
    dmp = dd.fit_dmp(t, y, n_basis=27)
    t, y, yd, ydd = dd.rollout(dmp, dt=0.002)
    db = dd.TrajectoryDatabase([dd.Example(query=q, t=t, y=y), ...])
    mpg = dd.MPG.fit(db, n_basis=27)
    params, var = mpg.query(q, return_var=True)

The Drake systems live in :mod:`drake_dmp.systems`, the robot models in :mod:`drake_dmp.robots`.
The stereo camera geometry (projection, triangulation, calibration errors) is pure numpy too:
:mod:`drake_dmp.stereo`.
"""

from drake_dmp._io import FormatError
from drake_dmp.database import DatabaseError, Example, TrajectoryDatabase
from drake_dmp.dmp import (DmpConfig, DmpParams, basis_centers_widths, dmp_time_derivatives,
                           estimate_derivatives, fit_dmp, rollout)
from drake_dmp.evaluation import (error_statistics, goal_errors, goal_only_baseline, median_query_time,
                                  trajectory_errors_vs_n)
from drake_dmp.gpr import GPR, GprHyperparams
from drake_dmp.loo import LooResult, choose_n_basis, leave_one_out, trajectory_error
from drake_dmp.minjerk import minimum_jerk
from drake_dmp.mpg import MPG, ParamsVariance, encode_database, goal_hyperparams, hyperparams_from_outputs
from drake_dmp.rtg import RTG

__version__ = "0.1.0"

__all__ = [
    "DatabaseError", "DmpConfig", "DmpParams", "Example", "FormatError", "GPR", "GprHyperparams",
    "LooResult", "MPG", "ParamsVariance", "RTG", "TrajectoryDatabase", "basis_centers_widths",
    "choose_n_basis", "dmp_time_derivatives", "encode_database", "estimate_derivatives", "fit_dmp",
    "goal_hyperparams", "hyperparams_from_outputs", "leave_one_out", "minimum_jerk", "rollout",
    "trajectory_error", "error_statistics", "goal_errors", "goal_only_baseline", "median_query_time",
    "trajectory_errors_vs_n",
]
