"""RTG: raw-trajectory generalization, the baseline MPG replaces (Ude et al. 2010).

RTG keeps every raw sample. The duration tau and the goal g (and the start y0 when the starts
differ) come from a GPR over the queries, as in MPG. The shape weights are solved *at query
time* by locally weighted regression over the raw samples of all examples::

    min_w  sum_k a_k(q) sum_j (f_target_kj - phi(x_kj)^T w)^2

Each example's samples are mapped to the common phase x_kj = exp(-alpha_x t_kj / tau_k), and
its forcing target f_target_kj is computed with its own g_k and tau_k (Eq. 7). The example
weight is a Gaussian kernel of the query distance with influence radius r,
``a_k(q) = exp(-||q - q_k||^2 / (2 r^2))``. The default radius is half the training spacing
(the median, over the examples, of the distance from each query to its nearest other query),
so the nearest examples dominate: this weighted average of raw forcing targets is a zero-order
local model, biased where the neighbourhood is not symmetric (e.g. at the edge of the data),
and a wide radius blends examples whose forcing terms differ. ``influence_radius`` sets it.

The default solver does what the paper's comparator does: one weighted least-squares problem
with as many rows as raw samples, per query. ``solver="normal_equations"`` is a faster variant
(not the paper's RTG): it precomputes each example's normal equations X_k^T X_k and X_k^T F_k
at fit time and solves the N x N system sum_k a_k X_k^T X_k w = sum_k a_k X_k^T F_k.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from drake_dmp._validate import (check_array, check_choice, check_data_scale as _check_data_scale, check_integer,
                                 check_n_basis, check_restarts, is_integer, positive_finite)
from drake_dmp.database import DatabaseError, TrajectoryDatabase
from drake_dmp.dmp import (DERIVATIVE_METHODS, DmpConfig, DmpParams, basis_centers_widths, basis_matrix,
                           dmp_forcing_target, estimate_derivatives, param_vector_size)
from drake_dmp.gpr import GPR, GprHyperparams

__all__ = ["RTG", "default_influence_radius"]

SOLVERS = ("lstsq", "normal_equations")


def default_influence_radius(queries: np.ndarray) -> float:
    """Half the median distance from each query to its nearest other query (queries (E, m))."""
    queries = check_array(queries, "default_influence_radius: queries", ndim=2)
    if len(queries) < 2:
        raise ValueError("RTG needs at least 2 examples to set an influence radius")
    _check_data_scale(queries, "default_influence_radius: queries")
    d2 = ((queries[:, None, :] - queries[None, :, :]) ** 2).sum(-1)
    np.fill_diagonal(d2, np.inf)
    nearest = np.sqrt(d2.min(axis=1))
    radius = 0.5 * float(np.median(nearest))
    if not radius > 0:
        raise ValueError("RTG: the training queries coincide; pass influence_radius explicitly")
    return radius


class RTG:
    """The RTG baseline. Build with :meth:`fit`; :meth:`query` does the regression."""

    def __init__(self, *, head: GPR, queries, X_rows, F_rows, row_example, n_basis, dof,
                 influence_radius, config=DmpConfig(), solver="lstsq"):
        """Usually built by :meth:`fit`. ``head``: GPR from queries (E, m) to [tau, g, y0];
        ``X_rows`` (S, N) basis rows and ``F_rows`` (S, dof) forcing targets of all S raw
        samples; ``row_example`` (S,) the example index of each row."""
        _check_solver(solver)
        _check_radius(influence_radius)
        if not isinstance(head, GPR):
            raise ValueError(f"RTG: head must be a GPR, got {type(head).__name__}")
        if not isinstance(config, DmpConfig):
            raise ValueError(f"RTG: config must be a DmpConfig, got {type(config).__name__}")
        n_basis = check_n_basis(n_basis, where="RTG: n_basis")
        dof = check_integer(dof, "RTG: dof", minimum=1)
        queries = check_array(queries, "RTG: queries", ndim=2)
        X_rows = check_array(X_rows, "RTG: X_rows", shape=(None, n_basis))
        F_rows = check_array(F_rows, "RTG: F_rows", shape=(X_rows.shape[0], dof))
        row_example = np.asarray(row_example)
        if (row_example.dtype.kind not in "iu" or row_example.shape != (X_rows.shape[0],)
                or np.any(row_example < 0) or np.any(row_example >= len(queries))):
            raise ValueError(f"RTG: row_example must be {X_rows.shape[0]} example indices in [0, {len(queries)})")
        if head.input_dim != queries.shape[1] or head.output_dim != 1 + 2 * dof:
            raise ValueError(f"RTG: head must map {queries.shape[1]} query values to the {1 + 2 * dof} values "
                             f"[tau, g, y0], it maps {head.input_dim} to {head.output_dim}")
        self._head = head
        self.queries = np.ascontiguousarray(queries, dtype=float)
        self._X = np.ascontiguousarray(X_rows)
        self._F = np.ascontiguousarray(F_rows)
        self._row_example = row_example
        self.n_basis = int(n_basis)
        self.dof = int(dof)
        self.query_dim = self.queries.shape[1]
        self.influence_radius = float(influence_radius)
        self.config = config
        self.solver = solver
        if solver == "normal_equations":
            n_ex = len(self.queries)
            self._A = np.zeros((n_ex, self.n_basis, self.n_basis))
            self._B = np.zeros((n_ex, self.n_basis, self.dof))
            for k in range(n_ex):
                rows = row_example == k
                self._A[k] = X_rows[rows].T @ X_rows[rows]
                self._B[k] = X_rows[rows].T @ F_rows[rows]

    @classmethod
    def fit(cls, db: TrajectoryDatabase, *, n_basis: int, config: DmpConfig = DmpConfig(),
            influence_radius: float | None = None, solver: str = "lstsq",
            hyperparams: GprHyperparams | None = None, n_restarts: int = 4, seed: int = 0,
            derivative_method: str = "finite_difference") -> "RTG":
        """Store the raw samples (as phases and forcing targets) and fit the GPR for tau, g, y0."""
        if not isinstance(db, TrajectoryDatabase):
            raise TypeError(f"RTG.fit: db: expected a TrajectoryDatabase, got {type(db).__name__}")
        n_basis = check_n_basis(n_basis)
        if not isinstance(config, DmpConfig):
            raise ValueError(f"RTG.fit: config must be a DmpConfig, got {type(config).__name__}")
        if influence_radius is not None:
            _check_radius(influence_radius)
        _check_solver(solver)
        if hyperparams is not None and not isinstance(hyperparams, GprHyperparams):
            raise ValueError(f"RTG.fit: hyperparams must be a GprHyperparams or None, got "
                             f"{type(hyperparams).__name__}")
        n_restarts = check_restarts(n_restarts, "RTG.fit: n_restarts")
        seed = check_integer(seed, "RTG.fit: seed", minimum=0)
        check_choice(derivative_method, DERIVATIVE_METHODS, "RTG.fit: derivative_method")
        c, h = basis_centers_widths(n_basis, alpha_x=config.alpha_x)
        X_parts, F_parts, owners, heads = [], [], [], []
        for k, ex in enumerate(db):
            t = ex.t - ex.t[0]
            yd, ydd = ex.yd, ex.ydd
            try:
                if yd is None or ydd is None:
                    yd_est, ydd_est = estimate_derivatives(t, ex.y, method=derivative_method)
                    yd = yd_est if yd is None else yd
                    ydd = ydd_est if ydd is None else ydd
                tau, g = t[-1], ex.y[-1]
                F_parts.append(dmp_forcing_target(t, ex.y, yd, ydd, g=g, tau=tau, config=config))
            except ValueError as err:
                raise DatabaseError(f"example {k}: {err}") from None
            X_parts.append(basis_matrix(np.exp(-config.alpha_x * t / tau), c, h))
            owners.append(np.full(len(t), k))
            heads.append(np.concatenate(([tau], g, ex.y[0])))
        head = GPR.fit(db.queries, np.stack(heads), hyperparams=hyperparams,
                             n_restarts=n_restarts, seed=seed)
        radius = default_influence_radius(db.queries) if influence_radius is None else influence_radius
        return cls(head=head, queries=db.queries, X_rows=np.ascontiguousarray(np.vstack(X_parts)),
                   F_rows=np.ascontiguousarray(np.vstack(F_parts)), row_example=np.concatenate(owners),
                   n_basis=n_basis, dof=db.dof, influence_radius=radius, config=config, solver=solver)

    @property
    def head_gpr(self) -> GPR:
        """The GPR from queries to [tau, g, y0]."""
        return self._head

    @property
    def n_rows(self) -> int:
        """Raw samples in the regression: the size of RTG's query-time problem."""
        return self._X.shape[0]

    def example_weights(self, q, *, exclude: int | None = None) -> np.ndarray:
        """a_k(q) for every example; ``exclude`` sets one example's weight to 0 (leave-one-out)."""
        q = self._check_query(q)
        if exclude is not None:
            if not (is_integer(exclude) and isinstance(exclude, (int, np.integer))
                    and -len(self.queries) <= exclude < len(self.queries)):
                raise ValueError(f"RTG: exclude must be an example index in [0, {len(self.queries)}), "
                                 f"got {exclude!r}")
        a = np.exp(-((self.queries - q) ** 2).sum(axis=1) / (2 * self.influence_radius ** 2))
        if exclude is not None:
            a[exclude] = 0.0
        if not a.sum() > 0:
            raise ValueError("RTG: no example has a non-zero weight at this query")
        return a

    def weights(self, q, *, exclude: int | None = None) -> np.ndarray:
        """The shape weights w (N, dof) by locally weighted regression at query q."""
        a = self.example_weights(q, exclude=exclude)
        if self.solver == "normal_equations":
            A = np.tensordot(a, self._A, axes=1)
            B = np.tensordot(a, self._B, axes=1)
            return scipy.linalg.solve(A, B, assume_a="pos")
        sqrt_a = np.sqrt(a)[self._row_example][:, None]
        w, *_ = scipy.linalg.lstsq(self._X * sqrt_a, self._F * sqrt_a, lapack_driver="gelsd",
                                   check_finite=False)
        return w

    def query_vector(self, q, *, exclude: int | None = None, head=None) -> np.ndarray:
        """Parameter vector [tau, g, y0, w]; ``head`` overrides the GPR's [tau, g, y0]."""
        if head is None:
            head = self._head.predict(self._check_query(q))
        else:
            head = check_array(head, "RTG.query_vector: head [tau, g, y0]", shape=(1 + 2 * self.dof,))
        return np.concatenate((head, self.weights(q, exclude=exclude).ravel()))

    def query(self, q, *, exclude: int | None = None) -> DmpParams:
        vector = self.query_vector(q, exclude=exclude)
        if not vector[0] > 0:
            raise ValueError(f"the generalized duration tau = {vector[0]} is not positive")
        return DmpParams.from_vector(vector, n_basis=self.n_basis, dof=self.dof, config=self.config)

    def loo_vectors(self) -> np.ndarray:
        """Leave-one-out parameter vectors (E, p): closed-form GPR head, LWR without the example."""
        heads = self._head.loo()[0]
        return np.stack([self.query_vector(q, exclude=k, head=heads[k])
                         for k, q in enumerate(self.queries)])

    @property
    def param_size(self) -> int:
        return param_vector_size(self.n_basis, self.dof)

    def _check_query(self, q) -> np.ndarray:
        try:
            q = np.asarray(q)
        except Exception:  # noqa: BLE001 - ragged sequences and odd objects
            raise ValueError(f"RTG query must be {self.query_dim} real numbers, got {q!r}") from None
        if q.dtype.kind not in "fiu":
            raise ValueError(f"RTG query must hold real numbers, got dtype {q.dtype}")
        q = q.astype(float)
        if q.shape != (self.query_dim,):
            raise ValueError(f"RTG query must have shape ({self.query_dim},), got {q.shape}")
        if not np.all(np.isfinite(q)):
            i = int(np.argmax(~np.isfinite(q)))
            raise ValueError(f"RTG query q[{i}] is not finite: {q}")
        return q

    def __repr__(self) -> str:
        return (f"RTG(examples={len(self.queries)}, rows={self.n_rows}, n_basis={self.n_basis}, "
                f"dof={self.dof}, influence_radius={self.influence_radius:.4g}, solver={self.solver!r})")


def _check_solver(solver) -> str:
    if not (isinstance(solver, str) and solver in SOLVERS):
        raise ValueError(f"RTG solver must be one of {SOLVERS}, got {solver!r}")
    return solver


def _check_radius(radius) -> float:
    if not positive_finite(radius):
        raise ValueError(f"RTG influence_radius must be positive and finite, got {radius!r}")
    if not 0.0 < float(radius) * float(radius) < float("inf"):
        raise ValueError(f"RTG influence_radius = {radius!r} is out of range (its square over- or underflows)")
    return float(radius)
