"""MPG: movement-primitive generalization by Gaussian process regression (Forte et al. 2012).

Every example of a :class:`~drake_dmp.database.TrajectoryDatabase` is encoded as a DMP with the
same number of basis functions; one GPR with one shared kernel then maps the query to the
parameter vector ``[tau, g, y0, w]`` (Eq. 10). Training computes the Cholesky factor and
``z = (K + sigma_n^2 I)^-1 Y`` once (Eq. 15); a query is one kernel row times z (Eq. 16).
After training, the raw trajectories are no longer needed: a saved model holds only the
queries, z and the hyperparameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drake_dmp._blas import single_threaded_blas
from drake_dmp._io import FormatError, atomic_save_npz, checked_array, load_npz
from drake_dmp.database import DatabaseError, TrajectoryDatabase
from drake_dmp._validate import (check_bool, check_choice, check_data_scale as _check_data_scale, check_integer,
                                 check_n_basis, check_restarts, check_ridge, is_integer as _is_integer,
                                 query_array as _query_array)
from drake_dmp.dmp import (DERIVATIVE_METHODS, DmpConfig, DmpParams, fit_dmp, param_vector_entry_name,
                           param_vector_size)
from drake_dmp.gpr import GPR, GprHyperparams

__all__ = ["HYPERPARAM_OUTPUTS", "MPG", "GoalOnlyMPG", "ParamsVariance", "encode_database", "goal_hyperparams", "hyperparams_from_outputs"]

FORMAT_NAME = "drake_dmp.MPG"
FORMAT_VERSION = 1


def encode_database(db: TrajectoryDatabase, *, n_basis: int, config: DmpConfig = DmpConfig(),
                    derivative_method: str = "finite_difference", ridge: float = 0.0) -> list[DmpParams]:
    """Encode every example as a DMP with ``n_basis`` basis functions (Eqs. 7-9)."""
    if not isinstance(db, TrajectoryDatabase):
        raise TypeError(f"db: expected a TrajectoryDatabase, got {type(db).__name__}")
    # Arguments first, so that a bad n_basis is not reported as a problem of example 0.
    n_basis = check_n_basis(n_basis)
    if not isinstance(config, DmpConfig):
        raise ValueError(f"config must be a DmpConfig, got {type(config).__name__}")
    check_choice(derivative_method, DERIVATIVE_METHODS, "derivative_method")
    check_ridge(ridge)
    params = []
    with single_threaded_blas():
        for i, ex in enumerate(db):
            try:
                params.append(fit_dmp(ex.t, ex.y, yd=ex.yd, ydd=ex.ydd, n_basis=n_basis, config=config,
                                      derivative_method=derivative_method, ridge=ridge))
            except ValueError as err:
                raise DatabaseError(f"example {i}: cannot encode as a DMP: {err}") from None
    return params


HYPERPARAM_OUTPUTS = ("tau", "goal", "start")
"""The DMP parameters :func:`hyperparams_from_outputs` can estimate the shared kernel on: the
duration tau, the goal g (last sample) and the start y0 (first sample) of each example."""


def hyperparams_from_outputs(db: TrajectoryDatabase, *, outputs=("tau", "goal"), n_restarts: int = 4,
                             seed: int = 0) -> GprHyperparams:
    """Kernel hyperparameters by marginal likelihood on a subset of the DMP parameters only.

    ``outputs`` is a non-empty sequence of names from :data:`HYPERPARAM_OUTPUTS` (``"tau"``:
    the durations; ``"goal"``: the final samples g; ``"start"``: the first samples y0), in any
    order; the GPR is fitted on those columns of every example of ``db`` and its hyperparameters
    are returned, to be shared by every DMP parameter (one kernel, Eq. 15; pass them to
    ``MPG.fit(hyperparams=...)``).

    Why a subset: the paper shares one kernel by all DMP parameters without saying on which
    outputs its hyperparameters were estimated. Summing the likelihood over every standardized
    parameter lets the many weight columns dominate it; the small weights of the late basis
    functions vary less smoothly over the queries and pull the length scales down. Estimating on
    the parameters the task constrains most directly and sharing the result is the other
    reading; on the HOAP-3 simulation (tau, g) halves the goal error (see the 3.1 report).
    """
    if not isinstance(db, TrajectoryDatabase):
        raise TypeError(f"hyperparams_from_outputs: db must be a TrajectoryDatabase, got {type(db).__name__}")
    if isinstance(outputs, str):
        outputs = (outputs,)
    try:
        outputs = tuple(outputs)
    except TypeError:
        outputs = (outputs,)
    n_restarts, seed = _check_restarts(n_restarts, seed, "hyperparams_from_outputs")
    unknown = [o for o in outputs if not isinstance(o, str) or o not in HYPERPARAM_OUTPUTS]
    if not outputs or unknown or len(set(outputs)) != len(outputs):
        raise ValueError(f"hyperparams_from_outputs: outputs must be distinct names from {HYPERPARAM_OUTPUTS}, "
                         f"got {outputs!r}")
    columns = {"tau": lambda ex: [ex.duration], "goal": lambda ex: ex.y[-1], "start": lambda ex: ex.y[0]}
    Y = np.stack([np.concatenate([np.ravel(columns[o](ex)) for o in outputs]) for ex in db])
    return GPR.fit(db.queries, Y, n_restarts=n_restarts, seed=seed).hyperparams


def _check_restarts(n_restarts, seed, where: str) -> tuple[int, int]:
    return (check_restarts(n_restarts, f"{where}: n_restarts"),
            check_integer(seed, f"{where}: seed", minimum=0))


def goal_hyperparams(db: TrajectoryDatabase, *, n_restarts: int = 4, seed: int = 0) -> GprHyperparams:
    """:func:`hyperparams_from_outputs` on the durations and goals (tau, g)."""
    return hyperparams_from_outputs(db, outputs=("tau", "goal"), n_restarts=n_restarts, seed=seed)


@dataclass(frozen=True)
class ParamsVariance:
    """GPR predictive variance of a generalized DMP, in the units of each parameter.

    ``vector`` follows the parameter layout [tau, g, y0, w]; parameters that are the same in
    every example (typically y0) are predicted exactly, with variance 0. ``normalized`` is the shared-kernel variance divided by
    sigma_f^2: 0 at a training query with no noise, approaching 1 far from all data.
    """

    vector: np.ndarray
    normalized: float
    n_basis: int
    dof: int

    @property
    def tau(self) -> float:
        return float(self.vector[0])

    @property
    def g(self) -> np.ndarray:
        return self.vector[1:1 + self.dof]

    @property
    def y0(self) -> np.ndarray:
        return self.vector[1 + self.dof:1 + 2 * self.dof]

    @property
    def w(self) -> np.ndarray:
        return self.vector[1 + 2 * self.dof:].reshape(self.n_basis, self.dof)


class MPG:
    """Generalizes DMPs to new queries. Build with :meth:`fit` or :meth:`load`."""

    def __init__(self, *, gpr: GPR, n_basis: int, dof: int, config: DmpConfig = DmpConfig()):
        if not isinstance(gpr, GPR):
            raise ValueError(f"MPG: gpr must be a GPR, got {type(gpr).__name__}")
        n_basis = check_n_basis(n_basis, where="MPG: n_basis")
        if not _is_integer(dof) or dof < 1:
            raise ValueError(f"MPG: dof must be an integer >= 1, got {dof!r}")
        if not isinstance(config, DmpConfig):
            raise ValueError(f"MPG: config must be a DmpConfig, got {type(config).__name__}")
        if gpr.output_dim != param_vector_size(n_basis, dof):
            raise ValueError(f"the GPR predicts {gpr.output_dim} values, but n_basis={n_basis}, "
                             f"dof={dof} needs {param_vector_size(n_basis, dof)}")
        self._gpr = gpr
        self._param_shape = (param_vector_size(n_basis, int(dof)),)
        self.n_basis = int(n_basis)
        self.dof = int(dof)
        self.query_dim = gpr.input_dim
        self.config = config  # immutable, shared by every query's DmpParams

    @classmethod
    def fit(cls, db: TrajectoryDatabase, *, n_basis: int, config: DmpConfig = DmpConfig(),
            hyperparams: GprHyperparams | None = None, hyperparams_from: str = "all",
            n_restarts: int = 4, seed: int = 0,
            derivative_method: str = "finite_difference", ridge: float = 0.0) -> "MPG":
        """Encode the database as DMPs and learn the GPR from queries to DMP parameters.

        Args:
            db: the demonstrations.
            n_basis: basis functions per DMP (the same for every example, as GPR requires).
            config: DMP constants.
            hyperparams: fixed kernel hyperparameters; ``None`` maximizes the marginal likelihood.
            hyperparams_from: with ``hyperparams=None``, which outputs the likelihood is summed
                over: ``"all"`` parameters (standardized), or ``"goal"``, the durations and goals
                only (:func:`goal_hyperparams`); either way one kernel serves all parameters.
            n_restarts, seed: deterministic optimizer restarts.
            derivative_method, ridge: passed to :func:`~drake_dmp.dmp.fit_dmp`.
        """
        if not (isinstance(hyperparams_from, str) and hyperparams_from in ("all", "goal")):
            raise ValueError(f"MPG.fit: hyperparams_from must be 'all' or 'goal', got {hyperparams_from!r}")
        if hyperparams is not None and not isinstance(hyperparams, GprHyperparams):
            raise ValueError(f"MPG.fit: hyperparams must be a GprHyperparams or None, got "
                             f"{type(hyperparams).__name__}")
        n_restarts, seed = _check_restarts(n_restarts, seed, "MPG.fit")
        params = encode_database(db, n_basis=n_basis, config=config,
                                 derivative_method=derivative_method, ridge=ridge)
        _check_data_scale(db.queries, "MPG.fit: the queries")
        Y = np.stack([p.to_vector() for p in params])
        _check_data_scale(Y, "MPG.fit: the DMP parameters [tau, g, y0, w]",
                          [param_vector_entry_name(j, dof=db.dof) for j in range(Y.shape[1])])
        if hyperparams is None and hyperparams_from == "goal":
            hyperparams = goal_hyperparams(db, n_restarts=n_restarts, seed=seed)
        gpr = GPR.fit(db.queries, Y, hyperparams=hyperparams, n_restarts=n_restarts, seed=seed)
        return cls(gpr=gpr, n_basis=n_basis, dof=db.dof, config=config)

    @property
    def gpr(self) -> GPR:
        """The underlying :class:`~drake_dmp.gpr.GPR` from queries to parameter vectors."""
        return self._gpr

    @property
    def hyperparams(self) -> GprHyperparams:
        return self._gpr.hyperparams

    @property
    def param_size(self) -> int:
        return param_vector_size(self.n_basis, self.dof)

    def query_vector(self, q) -> np.ndarray:
        """The bare numerical query: parameter vector [tau, g, y0, w] (p,) for q (m,), or (k, p)."""
        return self._gpr.predict(q)

    def query_vector_with_variance(self, q):
        """(vector, variance vector, normalized variance) in one pass; see :class:`ParamsVariance`."""
        return self._gpr.predict_with_variance(q)

    def query(self, q, *, return_var: bool = False):
        """Generalize to query ``q`` (m,): a :class:`DmpParams`, plus a :class:`ParamsVariance`."""
        if return_var is not False and return_var is not True:
            check_bool(return_var, "MPG.query: return_var")
        if return_var:
            mean, var, normalized = self._gpr.predict_with_variance(q)
            self._check_single(mean)
            return self.params_from_vector(mean), ParamsVariance(
                vector=var, normalized=float(normalized), n_basis=self.n_basis, dof=self.dof)
        mean = self._gpr.predict(q)
        self._check_single(mean)
        return self.params_from_vector(mean)

    def query_batch(self, Q) -> list[DmpParams]:
        """Generalize to queries Q (k, m)."""
        Q = _query_array(Q)
        if Q.ndim != 2:
            raise ValueError(f"query_batch expects queries of shape (k, {self.query_dim}), got {Q.shape}")
        return [self.params_from_vector(v) for v in self._gpr.predict(Q)]

    def params_from_vector(self, vector) -> DmpParams:
        """Unpack a parameter vector; a non-positive generalized duration is an error."""
        if type(vector) is not np.ndarray or vector.dtype != np.float64:
            vector = np.asarray(vector)
            if vector.dtype.kind not in "fiu":
                raise ValueError(f"MPG.params_from_vector: the parameter vector must hold real numbers, got "
                                 f"dtype {vector.dtype}")
            vector = vector.astype(np.float64)
        if vector.shape != self._param_shape:
            raise ValueError(f"MPG.params_from_vector: the parameter vector must have shape "
                             f"({self.param_size},) for n_basis={self.n_basis}, dof={self.dof}, "
                             f"got {vector.shape}")
        if not vector[0] > 0:
            if not np.isfinite(vector[0]):
                raise ValueError(f"the generalized duration tau = {vector[0]} is not finite")
            raise ValueError(f"the generalized duration tau = {vector[0]} is not positive; the query is "
                             "probably far outside the training data")
        return DmpParams._from_trusted_vector(vector, n_basis=self.n_basis, dof=self.dof, config=self.config)

    def loo_vectors(self) -> np.ndarray:
        """Closed-form leave-one-out parameter vectors (E, p), same hyperparameters, no refit."""
        return self._gpr.loo()[0]

    def normalized_variance(self, q):
        """Shared predictive variance over sigma_f^2, in [0, 1]: a measure of 'outside the data'."""
        return self._gpr.normalized_variance(q)

    def _check_single(self, mean):
        if mean.ndim != 1:
            raise ValueError(f"query expects one query of shape ({self.query_dim},); use query_batch "
                             f"for several")

    def save(self, path) -> Path:
        """Save atomically; loading needs no training data."""
        arrays = {f"gpr.{k}": v for k, v in self._gpr.to_arrays().items()}
        arrays.update({
            "n_basis": np.array(self.n_basis), "dof": np.array(self.dof),
            "dmp_config": np.array([self.config.alpha_z, self.config.beta_z, self.config.alpha_x]),
        })
        return atomic_save_npz(path, arrays, format_name=FORMAT_NAME, version=FORMAT_VERSION)

    @classmethod
    def load(cls, path) -> "MPG":
        """A model saved by :meth:`save` (no training data needed).

        Units are those of the training data, unchanged: the queries q in the units of the
        database's queries (e.g. m for a reach target), tau in s, g, y0 and the weights w in the
        units of the demonstrated positions y (e.g. rad for joint angles; w in units of y, as the
        forcing term is tau^2 ydd - ...). The hyperparameters' length scales are in query units;
        sigma_f and sigma_n in standardized output units.

        Raises FileNotFoundError for a missing file and :class:`~drake_dmp.FormatError` for a
        file that is not a complete, consistent MPG model of a known version.
        """
        arrays, _ = load_npz(path, format_name=FORMAT_NAME, supported_versions={FORMAT_VERSION})
        try:
            n_basis = checked_array(arrays, "n_basis", kind="int", ndim=0)
            dof = checked_array(arrays, "dof", kind="int", ndim=0)
            dmp_config = checked_array(arrays, "dmp_config", kind="real", ndim=1)
            if dmp_config.shape != (3,):
                raise ValueError(f"'dmp_config' has shape {dmp_config.shape}, expected (3,) "
                                 "[alpha_z, beta_z, alpha_x]")
            alpha_z, beta_z, alpha_x = (float(v) for v in dmp_config)
            gpr = GPR.from_arrays({k[4:]: v for k, v in arrays.items() if k.startswith("gpr.")})
            return cls(gpr=gpr, n_basis=int(n_basis), dof=int(dof),
                       config=DmpConfig(alpha_z=alpha_z, beta_z=beta_z, alpha_x=alpha_x))
        except (KeyError, TypeError, ValueError) as err:
            raise FormatError(f"{path}: incomplete or inconsistent MPG model: {err}") from None

    def __repr__(self) -> str:
        return f"MPG(examples={self.gpr.n_examples}, n_basis={self.n_basis}, dof={self.dof}, query_dim={self.query_dim})"


class GoalOnlyMPG(MPG):
    """The goal-only baseline of an MPG: the same GPR's duration, goal and start, every forcing
    weight zero, i.e. the DMP's bare goal attractor (``DmpParams.replace(w=0)`` of each prediction).

    Every query method of :class:`MPG` gives the zero-weight parameters (and the weights'
    predictive variance stays as the GPR's: the variance says where the data are, not what the
    baseline uses). Built from a fitted MPG: ``GoalOnlyMPG(mpg)``; it shares that MPG's GPR.
    """

    def __init__(self, mpg: MPG):
        if not isinstance(mpg, MPG):
            raise ValueError(f"GoalOnlyMPG: mpg must be an MPG, got {type(mpg).__name__}")
        super().__init__(gpr=mpg.gpr, n_basis=mpg.n_basis, dof=mpg.dof, config=mpg.config)
        self._w_start = 1 + 2 * mpg.dof  # [tau, g (dof), y0 (dof), w]

    def _zero_weights(self, vector) -> np.ndarray:
        vector = np.array(vector, dtype=float)
        vector[..., self._w_start:] = 0.0
        return vector

    def query_vector(self, q) -> np.ndarray:
        return self._zero_weights(super().query_vector(q))

    def query_vector_with_variance(self, q):
        mean, var, normalized = super().query_vector_with_variance(q)
        return self._zero_weights(mean), var, normalized

    def query(self, q, *, return_var: bool = False):
        out = super().query(q, return_var=return_var)
        params = out[0] if return_var else out
        zero = params.replace(w=np.zeros_like(params.w))
        return (zero, out[1]) if return_var else zero

    def query_batch(self, Q) -> list[DmpParams]:
        return [p.replace(w=np.zeros_like(p.w)) for p in super().query_batch(Q)]

    def loo_vectors(self) -> np.ndarray:
        return self._zero_weights(super().loo_vectors())

    def save(self, path) -> Path:
        raise TypeError("GoalOnlyMPG: save the MPG it was built from (the baseline is GoalOnlyMPG(MPG.load(path)))")
