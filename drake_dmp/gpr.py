r"""Gaussian process regression with one shared kernel for many outputs (Forte et al. 2012, Eqs. 11-16).

The MPG learns the map G : q -> (w, g, tau) (Eq. 10) from NumEx = n examples with queries
q_i in R^m.  Every DMP parameter (tau, each g_l, each w_kl) is one output column, p columns in all.

Model (Eq. 11, 12).  Each output column j is standardized, ys_j = (y_j - mean_j) / std_j (a constant
column gets std 1 and is then predicted exactly as its constant), and modelled as
g(q) ~ GP(0, k(q, q')) observed with noise eps ~ N(0, sigma_n^2).  One ARD squared-exponential
kernel (Eq. 14) serves all outputs:

    k(q, q') = sigma_f^2 prod_{i=1..m} exp(-(q_i - q'_i)^2 / (2 l_i^2))

Prediction (Eq. 13), with K = K(Q, Q) and k* = K(Q, q*):

    mean(q*) = k*^T [K + sigma_n^2 I]^-1 ys
    s(q*)    = sigma_f^2 - k*^T [K + sigma_n^2 I]^-1 k*         (latent, noise-free variance)

Off-line (Eq. 15): the Cholesky factor L L^T = K + sigma_n^2 I (the matrix depends only on the
queries, so ONE factorization serves all p outputs) and z = [K + sigma_n^2 I]^-1 ys (n, p).
On-line (Eq. 16) one kernel row and one matrix-vector product:

    mean_j(q*) = mean_j + sum_i k(q*, q_i) z_ij std_j      (z_scaled = z * std, stored)
    var_j(q*)  = s(q*) std_j^2                              (0 for constant columns)

Hyperparameters (l_1..l_m, sigma_f, sigma_n) maximize the log marginal likelihood summed over the
standardized columns (Rasmussen & Williams 2006, Eq. 5.8, one term per column):

    log p(Ys | Q, theta) = -1/2 tr(Ys^T Ky^-1 Ys) - p/2 log|Ky| - n p/2 log(2 pi),   Ky = K + sigma_n^2 I
    d/d theta_j          =  1/2 tr((A A^T - p Ky^-1) dKy/d theta_j),                  A = Ky^-1 Ys

with theta = (log l_1..log l_m, log sigma_f, log sigma_n), optimized by L-BFGS-B with analytic
gradients from deterministic starts, within bounds that scale with the range of each query column.

Leave-one-out (R&W 2006, sec. 5.4.2, Eq. 5.12): with the same hyperparameters and the full-data
standardization, mu_i = y_i - [Ky^-1 y]_i / [Ky^-1]_ii and var_i = 1 / [Ky^-1]_ii (noisy y_i).

Numerics.  Bounds: l_i in [1e-2, 1e2] x range(X[:, i]), sigma_f in [1e-2, 1e2], sigma_n in
[noise_floor, 1]; the optimizer works on X / range, so metres and millimetres give the same model.
L-BFGS-B is followed by a few safeguarded Newton steps (Hessian from the analytic gradient) so the
optimum is reproducible to ~1e-12 rather than the ~1e-6 L-BFGS-B stops at.  A failed Cholesky gets
diagonal jitter 1e-10 sigma_f^2, growing 10x (GprWarning).  The single-query path is one (n, m)
difference, one exp of an (n,) vector and one (p, n) gemv (its time: ``bench/README.md``); the
latent variance adds one (n, n) gemv.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize
from scipy.spatial.distance import cdist

from drake_dmp._blas import single_threaded_blas
from drake_dmp._io import checked_array
from drake_dmp._validate import (TINY as _TINY, check_array, check_bool, check_data_scale, check_integer,
                                 check_restarts, is_real, query_array)

__all__ = ["GprHyperparams", "GPR", "GprWarning"]

_FORMAT_VERSION = 1
_LOG_2PI = math.log(2.0 * math.pi)
_JITTER_START = 1e-10  # relative to sigma_f^2
_JITTER_MAX = 1.0  # relative to sigma_f^2; beyond this the factorization is hopeless


class GprWarning(UserWarning):
    """Numerical trouble the GPR worked around (jitter added, duplicate queries)."""


@dataclass(frozen=True)
class GprHyperparams:
    """Kernel hyperparameters.

    length_scales: (m,) ARD length scales l_i, in query units.
    sigma_f: signal std in standardized output units.
    sigma_n: noise std in standardized output units.
    """

    length_scales: np.ndarray
    sigma_f: float
    sigma_n: float

    def __post_init__(self):
        try:
            ls = np.asarray(self.length_scales)
        except Exception:  # noqa: BLE001 - ragged sequences and odd objects
            ls = np.asarray(None)
        if ls.dtype.kind not in "fiu":
            raise ValueError(f"GprHyperparams.length_scales must be numbers, got {self.length_scales!r}")
        if ls.ndim > 1:
            raise ValueError(f"GprHyperparams.length_scales must be a vector (m,), got shape {ls.shape}")
        ls = np.array(ls, dtype=np.float64).reshape(-1)  # a scalar is one length scale
        ls.setflags(write=False)
        object.__setattr__(self, "length_scales", ls)
        for name in ("sigma_f", "sigma_n"):
            object.__setattr__(self, name, _scalar(getattr(self, name), f"GprHyperparams.{name}"))
        if ls.size == 0:
            raise ValueError("GprHyperparams.length_scales is empty")
        for i, v in enumerate(ls):
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"GprHyperparams.length_scales[{i}] = {v} must be finite and > 0")
            if v < 1e-300:  # 1 / l overflows (or loses precision) below this
                raise ValueError(f"GprHyperparams.length_scales[{i}] = {v} is too small (below 1e-300, 1 / l overflows)")
        if not (math.isfinite(self.sigma_f) and self.sigma_f > 0.0):
            raise ValueError(f"GprHyperparams.sigma_f = {self.sigma_f} must be finite and > 0")
        if not (math.isfinite(self.sigma_f * self.sigma_f) and self.sigma_f * self.sigma_f >= _TINY):
            raise ValueError(f"GprHyperparams.sigma_f = {self.sigma_f} is out of range: sigma_f^2 over- or "
                             "underflows")
        if not (math.isfinite(self.sigma_n) and self.sigma_n >= 0.0):
            raise ValueError(f"GprHyperparams.sigma_n = {self.sigma_n} must be finite and >= 0")
        if not math.isfinite(self.sigma_n * self.sigma_n):
            raise ValueError(f"GprHyperparams.sigma_n = {self.sigma_n} is out of range: sigma_n^2 overflows")

    def __eq__(self, other):
        if not isinstance(other, GprHyperparams):
            return NotImplemented
        return (
            np.array_equal(self.length_scales, other.length_scales)
            and self.sigma_f == other.sigma_f
            and self.sigma_n == other.sigma_n
        )

    def __hash__(self):
        return hash((tuple(self.length_scales.tolist()), self.sigma_f, self.sigma_n))

    def to_theta(self) -> np.ndarray:
        """theta = (log l_1..l_m, log sigma_f, log sigma_n); sigma_n = 0 is not representable."""
        if self.sigma_n <= 0.0:
            raise ValueError("sigma_n = 0 has no log-space theta")
        return np.concatenate([np.log(self.length_scales), [math.log(self.sigma_f), math.log(self.sigma_n)]])

    @classmethod
    def from_theta(cls, theta) -> "GprHyperparams":
        """From theta = (log l_1..l_m, log sigma_f, log sigma_n), a vector of m + 2 reals."""
        theta = check_array(theta, "theta", finite=False)
        if theta.ndim != 1:
            raise ValueError(f"theta must be a vector (m + 2,), got shape {theta.shape}")
        _check_finite(theta, "theta")
        if theta.size < 3:
            raise ValueError(f"theta = (log l_1..l_m, log sigma_f, log sigma_n) needs m + 2 >= 3 entries, "
                             f"got {theta.size}")
        return cls(length_scales=np.exp(theta[:-2]), sigma_f=math.exp(theta[-2]), sigma_n=math.exp(theta[-1]))


# ----------------------------------------------------------------------------------------------
# helpers


def _scalar(value, name: str) -> float:
    """A real scalar (a Python or numpy number, or a 0-d array) as float, else ValueError
    naming it (bool, str, complex and arrays of any other shape are rejected)."""
    if isinstance(value, (list, tuple, np.ndarray)) and np.shape(value) != ():
        raise ValueError(f"{name} must be a scalar, got shape {np.shape(value)}")
    if not is_real(value):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    return float(value)


def _check_finite(a: np.ndarray, name: str) -> None:
    ok = np.isfinite(a)
    if not ok.all():
        idx = tuple(int(v) for v in np.argwhere(~ok)[0])
        val = a[idx]
        what = "nan" if np.isnan(val) else ("inf" if val > 0 else "-inf")
        where = ", ".join(str(i) for i in idx)
        raise ValueError(f"{name}[{where}] is {what} (row {idx[0]} of {name})")


def _validate_xy(X, Y) -> tuple[np.ndarray, np.ndarray]:
    X = check_array(X, "X", finite=False)  # a copy: we keep it
    Y = check_array(Y, "Y", finite=False)
    if X.ndim == 1:
        X = X.reshape(-1, 1)
    if X.ndim != 2:
        raise ValueError(f"X must be 2-D (n, m) (or 1-D of length n), got shape {X.shape}")
    if Y.ndim != 2:
        raise ValueError(f"Y must be 2-D (n, p), got shape {Y.shape}; use Y.reshape(-1, 1) for one output")
    n, m = X.shape
    if n < 1:
        raise ValueError("X has no rows: need at least one example (n >= 1)")
    if m < 1:
        raise ValueError("X has no columns: need a query dimension m >= 1")
    if Y.shape[0] != n:
        hint = (f"; Y looks transposed (p x n = {Y.shape}): pass Y.T, of shape (n, p)"
                if Y.shape[1] == n else "")
        raise ValueError(f"X has {n} rows (examples) but Y has {Y.shape[0]}{hint}")
    if Y.shape[1] < 1:
        raise ValueError("Y has no columns: need at least one output (p >= 1)")
    _check_finite(X, "X")
    _check_finite(Y, "Y")
    check_data_scale(X, "X")
    check_data_scale(Y, "Y")
    return np.ascontiguousarray(X), Y


def _standardize(Y: np.ndarray):
    """Per-column mean/std (ddof 0, as scikit-learn); constant columns get std 1 and ys = 0."""
    mean = Y.mean(axis=0)
    std = Y.std(axis=0)
    scale = np.max(np.abs(Y), axis=0)
    const = (std <= 10.0 * np.finfo(np.float64).eps * scale) | (np.ptp(Y, axis=0) == 0.0)
    exact = np.ptp(Y, axis=0) == 0.0
    mean = np.where(exact, Y[0], mean)
    std = np.where(const, 1.0, std)
    Ys = (Y - mean) / std
    Ys[:, const] = 0.0
    return np.ascontiguousarray(Ys), mean, std, const


def _x_scales(X: np.ndarray) -> np.ndarray:
    """Data scale of each query column: range, else max |x|, else 1 (for the bounds)."""
    rng = np.ptp(X, axis=0)
    amax = np.max(np.abs(X), axis=0)
    return np.where(rng > 0.0, rng, np.where(amax > 0.0, amax, 1.0))


def _sq_dists_per_dim(Xn: np.ndarray) -> np.ndarray:
    """(m, n, n) squared coordinate differences."""
    d = Xn.T[:, :, None] - Xn.T[:, None, :]
    return d * d


def _cholesky_with_jitter(Ky: np.ndarray, sf2: float):
    """Lower Cholesky factor of Ky, adding jitter (10x growth from 1e-10 sf2) on failure."""
    try:
        return scipy.linalg.cholesky(Ky, lower=True, check_finite=False), 0.0
    except np.linalg.LinAlgError:
        pass
    jitter = _JITTER_START * sf2
    diag = np.diag_indices_from(Ky)
    base = Ky[diag].copy()
    while jitter <= _JITTER_MAX * sf2:
        Ky[diag] = base + jitter
        try:
            L = scipy.linalg.cholesky(Ky, lower=True, check_finite=False)
            Ky[diag] = base
            return L, jitter
        except np.linalg.LinAlgError:
            jitter *= 10.0
    Ky[diag] = base
    raise np.linalg.LinAlgError(
        f"K + sigma_n^2 I is not positive definite even with jitter {jitter / 10.0:g} (= {_JITTER_MAX:g} sigma_f^2)"
    )


def _lml_core(D2: np.ndarray, Ys: np.ndarray, theta_n: np.ndarray, eval_gradient: bool):
    """LML summed over columns, in normalized query units (D2 from the normalized X).

    theta_n = (log l_1..l_m, log sigma_f, log sigma_n) with l in normalized units.
    Returns (lml, grad or None, jitter).
    """
    m = D2.shape[0]
    n, p = Ys.shape
    inv_l2 = np.exp(-2.0 * theta_n[:m])
    sf2 = math.exp(2.0 * theta_n[m])
    sn2 = math.exp(2.0 * theta_n[m + 1])
    R = np.tensordot(inv_l2, D2, axes=1)  # (n, n) sum_i d_i^2 / l_i^2
    K = sf2 * np.exp(-0.5 * R)
    Ky = K.copy()
    Ky[np.diag_indices(n)] += sn2
    L, jitter = _cholesky_with_jitter(Ky, sf2)
    A = scipy.linalg.cho_solve((L, True), Ys, check_finite=False)
    lml = -0.5 * float(np.sum(Ys * A)) - p * float(np.sum(np.log(np.diag(L)))) - 0.5 * n * p * _LOG_2PI
    if not eval_gradient:
        return lml, None, jitter
    Kinv = scipy.linalg.cho_solve((L, True), np.eye(n), check_finite=False)
    W = A @ A.T - p * Kinv
    WK = W * K
    grad = np.empty(m + 2)
    # dK/dlog l_i = K * d_i^2 / l_i^2
    grad[:m] = 0.5 * inv_l2 * np.tensordot(D2, WK, axes=([1, 2], [0, 1]))
    grad[m] = float(np.sum(WK))  # dK/dlog sf = 2 K
    grad[m + 1] = sn2 * float(np.trace(W))  # dKy/dlog sn = 2 sn^2 I
    return lml, grad, jitter


def _newton_polish(f, theta, lo, hi, *, max_iter: int = 6, h: float = 1e-5):
    """A few Newton steps on the free (off-bound) coordinates, Hessian from analytic gradients.

    L-BFGS-B stops once the LML changes by ~1e-13 relative, which leaves the parameters only as
    accurate as sqrt(rounding / curvature) (1e-6 relative in flat directions).  Driving the gradient
    itself to zero makes the optimum reproducible (e.g. queries in metres vs millimetres).
    Steps are kept only if they stay in bounds, reduce the gradient and do not lower the LML
    beyond its rounding noise (1e-9 relative: the LML of an ill-conditioned K is only that exact).
    """
    lml, g = f(theta)
    for _ in range(max_iter):
        free = (theta > lo + 1e-9) & (theta < hi - 1e-9)
        if not free.any():
            break
        gf = g[free]
        idx = np.flatnonzero(free)
        H = np.empty((idx.size, idx.size))
        for a, j in enumerate(idx):
            e = np.zeros_like(theta)
            e[j] = h
            H[a] = (f(theta + e)[1][free] - f(theta - e)[1][free]) / (2.0 * h)
        H = 0.5 * (H + H.T)
        try:
            if np.linalg.eigvalsh(H).max() >= 0.0:  # not a maximum on the free subspace
                break
            step = -np.linalg.solve(H, gf)
        except np.linalg.LinAlgError:
            break
        cand = theta.copy()
        cand[free] += step
        if np.any(cand < lo) or np.any(cand > hi):
            break
        lml_c, g_c = f(cand)
        if not (np.all(np.isfinite(g_c)) and lml_c >= lml - 1e-9 * max(1.0, abs(lml))
                and np.linalg.norm(g_c[free]) < np.linalg.norm(gf)):
            break
        theta, lml, g = cand, lml_c, g_c
    return theta


# ----------------------------------------------------------------------------------------------


class GPR:
    """GPR with an ARD squared-exponential kernel shared by all outputs; see the module docstring.

    Build with `GPR.fit(X, Y, ...)` or `GPR.from_arrays(arrays)`.
    """

    __slots__ = (
        "_X", "_hp", "_jitter", "_L", "_z", "_y_mean", "_y_std", "_const", "_Ys", "_output_names",
        # derived, for prediction
        "_inv_l", "_x_center", "_Xs", "_cs", "_sf2", "_log_sf2", "_neg_half", "_z_scaled",
        "_zt_sf2", "_var_scale", "_L_inv", "_L_inv_sf2", "_m", "_n", "_p",
    )

    def __init__(self):  # use fit / from_arrays
        raise TypeError("construct a GPR with GPR.fit(X, Y, ...) or GPR.from_arrays(arrays)")

    # ------------------------------------------------------------------ construction

    @classmethod
    def _new(cls, *, X, hp, jitter, L, z, y_mean, y_std, const, Ys, output_names) -> "GPR":
        self = object.__new__(cls)
        self._X = np.ascontiguousarray(X, dtype=np.float64)
        self._hp = hp
        self._jitter = float(jitter)
        self._L = np.ascontiguousarray(L, dtype=np.float64)
        self._z = np.ascontiguousarray(z, dtype=np.float64)
        self._y_mean = np.ascontiguousarray(y_mean, dtype=np.float64)
        self._y_std = np.ascontiguousarray(y_std, dtype=np.float64)
        self._const = np.asarray(const, dtype=bool)
        self._Ys = None if Ys is None else np.ascontiguousarray(Ys, dtype=np.float64)
        self._output_names = None if output_names is None else tuple(str(s) for s in output_names)
        self._n, self._m = self._X.shape
        self._p = self._z.shape[1]
        # derived arrays (deterministic functions of the above, so from_arrays reproduces them exactly)
        self._inv_l = 1.0 / hp.length_scales
        self._x_center = self._X.mean(axis=0)
        self._Xs = np.ascontiguousarray((self._X - self._x_center) * self._inv_l)
        self._cs = self._x_center * self._inv_l
        self._sf2 = hp.sigma_f * hp.sigma_f
        self._log_sf2 = math.log(self._sf2)
        self._neg_half = np.full(self._m, -0.5)
        self._z_scaled = np.ascontiguousarray(self._z * self._y_std)
        # single-query path: the unit kernel row u = exp(-r/2) times these (sigma_f^2 folded in);
        # (p, n) C-contiguous makes the gemv faster than k @ z_scaled (bench/README.md)
        self._zt_sf2 = np.ascontiguousarray(self._z_scaled.T * self._sf2)
        self._var_scale = np.where(self._const, 0.0, self._y_std * self._y_std)
        self._L_inv = scipy.linalg.solve_triangular(self._L, np.eye(self._n), lower=True, check_finite=False)
        self._L_inv_sf2 = self._L_inv * self._sf2
        for a in (self._X, self._Xs, self._z, self._z_scaled, self._zt_sf2, self._L, self._L_inv,
                  self._L_inv_sf2, self._y_mean, self._y_std, self._var_scale, self._inv_l, self._neg_half):
            a.setflags(write=False)
        self._check_bounded()
        return self

    def _check_bounded(self) -> None:
        """Every prediction is finite: |mean_j| <= |y_mean_j| + sum_i |z_ij std_j sigma_f^2| (the
        unit kernel row is in [0, 1]) and var_j <= sigma_f^2 std_j^2; ValueError naming the
        output column otherwise (data or arrays whose scale overflows)."""
        with np.errstate(over="ignore", invalid="ignore"):
            mean_bound = np.abs(self._y_mean) + np.abs(self._zt_sf2).sum(axis=1)
            var_bound = self._sf2 * self._var_scale
            ok = np.isfinite(mean_bound) & np.isfinite(var_bound)
        derived = (self._Xs, self._cs, self._L_inv_sf2)
        if not ok.all():
            j = int(np.argmin(ok))
            name = f" ({self._output_names[j]})" if self._output_names is not None else ""
            raise ValueError(f"output column {j}{name}: its predictions or variances would overflow "
                             f"(y_mean = {self._y_mean[j]:.3g}, y_std = {self._y_std[j]:.3g}); rescale the data")
        if not all(np.all(np.isfinite(a)) for a in derived):
            raise ValueError("the GPR's scaled queries or inverse Cholesky factor overflow; rescale the queries "
                             "or the length scales")

    @classmethod
    def fit(
        cls,
        X,
        Y,
        *,
        hyperparams: GprHyperparams | None = None,
        n_restarts: int = 4,
        noise_floor: float = 1e-4,
        seed: int = 0,
        output_names=None,
    ) -> "GPR":
        """Fit to queries X (n, m) and outputs Y (n, p).

        hyperparams None: maximize the summed log marginal likelihood (L-BFGS-B, analytic gradient)
        from the data-scaled default start plus `n_restarts` seeded random starts within the bounds
        l_i in [1e-2, 1e2] x scale_i (scale_i = range of X[:, i]; max |X[:, i]| or 1 if zero),
        sigma_f in [1e-2, 1e2], sigma_n in [noise_floor, 1].
        The default noise floor 1e-4 (standardized units: 0.01% of each output's spread) keeps
        K + sigma_n^2 I well conditioned (condition number below ~1e13 at sigma_f = 100) when
        noise-free synthetic data push the optimum towards zero noise and long length scales.
        """
        X, Y = _validate_xy(X, Y)
        n, m = X.shape
        p = Y.shape[1]
        if output_names is not None:
            if (isinstance(output_names, str) or not hasattr(output_names, "__iter__")
                    or not all(isinstance(s, str) for s in output_names)):
                raise ValueError(f"output_names must be a sequence of {p} strings, got {output_names!r}")
            output_names = list(output_names)
            if len(output_names) != p:
                raise ValueError(f"output_names has {len(output_names)} entries but Y has {p} columns")
        n_restarts = check_restarts(n_restarts, "GPR.fit: n_restarts")
        seed = check_integer(seed, "GPR.fit: seed", minimum=0)
        if not (is_real(noise_floor) and math.isfinite(noise_floor) and 0.0 < noise_floor < 1.0):
            raise ValueError(f"noise_floor = {noise_floor!r} must be in (0, 1)")
        noise_floor = float(noise_floor)
        if hyperparams is not None:
            if not isinstance(hyperparams, GprHyperparams):
                raise ValueError("hyperparams must be a GprHyperparams")
            if hyperparams.length_scales.shape != (m,):
                raise ValueError(
                    f"hyperparams.length_scales has {hyperparams.length_scales.size} entries, "
                    f"expected m = {m} (the query dimension)"
                )

        n_unique = np.unique(X, axis=0).shape[0]
        if n_unique < n:
            warnings.warn(
                f"X has {n - n_unique} exact duplicate query row(s); the kernel matrix is singular up to "
                "the noise, jitter may be needed",
                GprWarning,
                stacklevel=2,
            )

        Ys, y_mean, y_std, const = _standardize(Y)

        if hyperparams is None:
            # Constant columns carry no information about the queries; left in, each would add
            # -1/2 log|Ky| to the summed likelihood and bias the shared kernel (towards small
            # sigma_f and sigma_n). They are predicted exactly as their constant instead.
            Ys_fit = Ys[:, ~const]
            if Ys_fit.shape[1] == 0:  # nothing varies: any kernel predicts the constants exactly
                Ys_fit = None
                hyperparams = GprHyperparams(length_scales=_x_scales(X), sigma_f=1.0, sigma_n=noise_floor)
            if Ys_fit is not None:
                with single_threaded_blas() if n <= 500 else contextlib.nullcontext():
                    hyperparams = cls._optimize(X, Ys_fit, n_restarts=n_restarts, noise_floor=noise_floor,
                                                seed=seed)

        # factorization with the final hyperparameters
        hp = hyperparams
        Xs = X / hp.length_scales
        R = cdist(Xs, Xs, "sqeuclidean")
        sf2 = hp.sigma_f**2
        Ky = sf2 * np.exp(-0.5 * R)
        Ky[np.diag_indices(n)] += hp.sigma_n**2
        try:
            L, jitter = _cholesky_with_jitter(Ky, sf2)
        except np.linalg.LinAlgError as e:
            raise ValueError(f"cannot factor K + sigma_n^2 I with {hp}: {e}") from None
        if jitter > 0.0:
            warnings.warn(
                f"K + sigma_n^2 I was not positive definite (duplicate or near-duplicate queries?); "
                f"added jitter {jitter:.3g} (= {jitter / sf2:.0e} sigma_f^2) to its diagonal",
                GprWarning,
                stacklevel=2,
            )
        z = scipy.linalg.cho_solve((L, True), Ys, check_finite=False)
        if not np.all(np.isfinite(z)):
            raise ValueError(f"cannot solve (K + sigma_n^2 I) z = Y with {hp}: z is not finite")
        return cls._new(
            X=X, hp=hp, jitter=jitter, L=L, z=z, y_mean=y_mean, y_std=y_std, const=const, Ys=Ys,
            output_names=output_names,
        )

    @staticmethod
    def _optimize(X, Ys, *, n_restarts, noise_floor, seed) -> GprHyperparams:
        n, m = X.shape
        scale = _x_scales(X)
        Xn = X / scale  # normalized: bounds and starts are the same whatever the query units
        D2 = _sq_dists_per_dim(Xn)
        lo = np.concatenate([np.full(m, math.log(1e-2)), [math.log(1e-2), math.log(noise_floor)]])
        hi = np.concatenate([np.full(m, math.log(1e2)), [math.log(1e2), 0.0]])
        std_n = np.std(Xn, axis=0)
        l0 = np.where(std_n > 0.0, std_n, 1.0)
        x0 = np.concatenate([np.log(l0), [0.0, math.log(0.1)]])
        starts = [np.clip(x0, lo, hi)]
        rng = np.random.default_rng(seed)
        for _ in range(n_restarts):
            starts.append(lo + (hi - lo) * rng.uniform(size=m + 2))

        scale_f = float(n * Ys.shape[1])  # the LML grows with n p: gradient tolerance relative to it

        def obj(theta):
            lml, grad, _ = _lml_core(D2, Ys, theta, True)
            if not (math.isfinite(lml) and np.all(np.isfinite(grad))):
                return 1e300, np.zeros_like(theta)
            return -lml, -grad

        best_theta, best_f = None, math.inf
        for x in starts:
            try:
                res = scipy.optimize.minimize(
                    obj, x, jac=True, method="L-BFGS-B", bounds=list(zip(lo, hi)),
                    options={"maxiter": 2000, "ftol": 1e-15, "gtol": 1e-9 * scale_f},
                )
            except np.linalg.LinAlgError:
                continue
            if math.isfinite(res.fun) and res.fun < best_f:
                best_f, best_theta = float(res.fun), np.clip(res.x, lo, hi)
        if best_theta is None:
            raise ValueError("hyperparameter optimization failed from every start")
        best_theta = _newton_polish(lambda th: _lml_core(D2, Ys, th, True)[:2], best_theta, lo, hi)
        ls = np.exp(best_theta[:m]) * scale
        return GprHyperparams(length_scales=ls, sigma_f=math.exp(best_theta[m]), sigma_n=math.exp(best_theta[m + 1]))

    # ------------------------------------------------------------------ properties

    @property
    def hyperparams(self) -> GprHyperparams:
        return self._hp

    @property
    def n_examples(self) -> int:
        return self._n

    @property
    def input_dim(self) -> int:
        return self._m

    @property
    def output_dim(self) -> int:
        return self._p

    @property
    def output_names(self) -> tuple[str, ...] | None:
        return self._output_names

    @property
    def jitter(self) -> float:
        """Diagonal jitter that was added to K + sigma_n^2 I (0 if none)."""
        return self._jitter

    @property
    def X(self) -> np.ndarray:
        """Training queries (n, m), read-only."""
        return self._X

    @property
    def y_mean(self) -> np.ndarray:
        return self._y_mean

    @property
    def y_std(self) -> np.ndarray:
        return self._y_std

    @property
    def constant_outputs(self) -> np.ndarray:
        """(p,) bool: output columns that were constant in the training data."""
        return self._const

    @property
    def z(self) -> np.ndarray:
        """z = (K + sigma_n^2 I)^-1 Y_std (n, p), Eq. 15."""
        return self._z

    @property
    def z_scaled(self) -> np.ndarray:
        """z * y_std (n, p): mean(q) = y_mean + k(q) @ z_scaled (Eq. 16)."""
        return self._z_scaled

    @property
    def cholesky(self) -> np.ndarray:
        """Lower Cholesky factor L of K + sigma_n^2 I (+ jitter)."""
        return self._L

    # ------------------------------------------------------------------ prediction

    def _bad_query(self, q: np.ndarray):
        m = self._m
        if q.ndim == 0 and m == 1:
            return None
        if q.ndim == 1:
            if q.shape[0] != m:
                return ValueError(f"query has {q.shape[0]} entries, expected m = {m} (the query dimension)")
        elif q.ndim == 2:
            if q.shape[1] != m:
                return ValueError(f"queries have {q.shape[1]} columns, expected m = {m} (the query dimension)")
        else:
            return ValueError(f"query must be (m,) or (k, m) with m = {m}, got shape {q.shape}")
        ok = np.isfinite(q)
        if not ok.all():
            idx = ", ".join(str(int(i)) for i in np.argwhere(~ok)[0])
            return ValueError(f"query q[{idx}] is not finite")
        return None

    def _unit_kernel_row(self, q: np.ndarray) -> np.ndarray:
        """k(q, X) / sigma_f^2 (n,) for one finite query of shape (m,)."""
        qs = q * self._inv_l
        qs -= self._cs
        d = self._Xs - qs  # exact differences (no |a|^2 - 2ab + |b|^2 cancellation)
        d *= d
        u = d @ self._neg_half
        np.exp(u, out=u)
        return u

    def _kernel_rows(self, Q: np.ndarray) -> np.ndarray:
        """k(Q, X) (k, n)."""
        Qs = Q * self._inv_l - self._cs
        R = cdist(Qs, self._Xs, "sqeuclidean")
        R *= -0.5
        R += self._log_sf2
        np.exp(R, out=R)
        return R

    def _as_query(self, q):
        q = query_array(q)
        if q.ndim == 1 and q.shape[0] == self._m:
            for v in q.tolist():
                if not math.isfinite(v):
                    raise self._bad_query(q)
            return q, True
        err = self._bad_query(q)
        if err is not None:
            raise err
        if q.ndim == 0:
            return q.reshape(1), True
        return q, False

    def _single_query_row(self, q: np.ndarray):
        """The unit kernel row for one query (m,), or None if q is not a single query."""
        if q.ndim == 1 and q.shape[0] == self._m:
            for v in q.tolist():
                if not math.isfinite(v):
                    raise self._bad_query(q)
            return self._unit_kernel_row(q)
        return None

    def predict(self, q, *, return_var: bool = False):
        """Mean (p,) for q (m,), or (k, p) for q (k, m), in original output units (Eq. 16).

        return_var: also the latent (noise-free) predictive variance in original units, same shape.
        """
        q = query_array(q)
        if return_var is not False and return_var is not True:
            check_bool(return_var, "GPR.predict: return_var")
        u = self._single_query_row(q)
        if u is not None and not return_var:  # the hot path: one kernel row, one gemv
            mean = self._zt_sf2 @ u
            mean += self._y_mean
            return mean
        mean, var, _ = self.predict_with_variance(q)
        return (mean, var) if return_var else mean

    def predict_with_variance(self, q):
        """(mean, var, normalized) in one pass: mean and latent variance as in :meth:`predict`,
        plus the shared normalized variance s / sigma_f^2 in [0, 1] (float, or (k,) for a batch)."""
        q = query_array(q)
        u = self._single_query_row(q)
        if u is not None:
            mean = self._zt_sf2 @ u
            mean += self._y_mean
            v = self._L_inv_sf2 @ u
            s = min(max(self._sf2 - float(v @ v), 0.0), self._sf2)
            return mean, s * self._var_scale, s / self._sf2
        q, single = self._as_query(q)
        if single:
            return self.predict_with_variance(q)
        Kq = self._kernel_rows(q)
        mean = Kq @ self._z_scaled
        mean += self._y_mean
        s = self._latent_var_rows(Kq)
        return mean, s[:, None] * self._var_scale[None, :], s / self._sf2

    def _latent_var_rows(self, Kq: np.ndarray) -> np.ndarray:
        V = self._L_inv @ Kq.T  # (n, k)
        s = self._sf2 - np.einsum("ij,ij->j", V, V)
        return np.clip(s, 0.0, self._sf2)

    def latent_variance(self, q):
        """s(q) = sigma_f^2 - k^T (K + sigma_n^2 I)^-1 k in standardized units, shared by all outputs.

        float for q (m,), (k,) array for q (k, m).  var_j = s * y_std_j^2.
        """
        q, single = self._as_query(q)
        if single:
            v = self._L_inv_sf2 @ self._unit_kernel_row(q)
            s = self._sf2 - float(v @ v)
            return min(max(s, 0.0), self._sf2)
        return self._latent_var_rows(self._kernel_rows(q))

    def normalized_variance(self, q):
        """s(q) / sigma_f^2 in [0, 1]: 0 at (noise-free) data, 1 far from it."""
        s = self.latent_variance(q)
        return s / self._sf2

    # ------------------------------------------------------------------ likelihood, LOO

    def _require_ys(self) -> np.ndarray:
        if self._Ys is None:
            raise ValueError("this GPR was loaded without its standardized training outputs ('y_standardized')")
        return self._Ys

    def log_marginal_likelihood(self, theta=None, *, eval_gradient: bool = False):
        """Log marginal likelihood summed over the standardized, non-constant output columns.

        theta = (log l_1..l_m, log sigma_f, log sigma_n), l in query units; None -> fitted values.
        eval_gradient -> (lml, dlml/dtheta (m + 2,)).  If K + sigma_n^2 I is numerically indefinite,
        the same jitter rule as in fit is applied (silently).
        """
        Ys = self._require_ys()
        m = self._m
        check_bool(eval_gradient, "log_marginal_likelihood: eval_gradient")
        if theta is None:
            hp = self._hp
            log_sn = math.log(hp.sigma_n) if hp.sigma_n > 0.0 else -math.inf  # sigma_n = 0 allowed here
            theta = np.concatenate([np.log(hp.length_scales), [math.log(hp.sigma_f), log_sn]])
        else:
            theta = check_array(theta, "theta", finite=False)
            if theta.shape != (m + 2,):
                raise ValueError(f"theta has {theta.size} entries, expected m + 2 = {m + 2}")
            _check_finite(theta, "theta")
        D2 = _sq_dists_per_dim(self._X - self._x_center)  # query units (centred for accuracy)
        lml, grad, _ = _lml_core(D2, Ys[:, ~self._const], theta, eval_gradient)
        if eval_gradient:
            return lml, grad
        return lml

    def loo(self) -> tuple[np.ndarray, np.ndarray]:
        """Closed-form leave-one-out predictive means and variances (n, p), original units.

        Same hyperparameters (no refit).  The variance is that of the held-out noisy observation
        (R&W 2006, Eq. 5.12): var_i = 1 / [Ky^-1]_ii, times y_std^2 (0 for constant columns).
        """
        Ys = self._require_ys()
        Kinv = scipy.linalg.cho_solve((self._L, True), np.eye(self._n), check_finite=False)
        d = np.diag(Kinv)
        mu_s = Ys - self._z / d[:, None]
        mu = mu_s * self._y_std + self._y_mean
        mu[:, self._const] = self._y_mean[self._const]
        var = (1.0 / d)[:, None] * self._var_scale[None, :]
        return mu, var

    # ------------------------------------------------------------------ persistence

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Everything needed to predict (plus the standardized outputs for loo / likelihood)."""
        out = {
            "gpr_format_version": np.array(_FORMAT_VERSION),
            "x_train": np.array(self._X),
            "length_scales": np.array(self._hp.length_scales),
            "sigma_f": np.array(self._hp.sigma_f),
            "sigma_n": np.array(self._hp.sigma_n),
            "jitter": np.array(self._jitter),
            "cholesky": np.array(self._L),
            "z": np.array(self._z),
            "y_mean": np.array(self._y_mean),
            "y_std": np.array(self._y_std),
            "constant_outputs": np.array(self._const),
        }
        if self._Ys is not None:
            out["y_standardized"] = np.array(self._Ys)
        if self._output_names is not None:
            out["output_names"] = np.array(self._output_names, dtype=str)
        return out

    @classmethod
    def from_arrays(cls, arrays) -> "GPR":
        """Inverse of to_arrays (accepts a dict or an opened npz)."""
        if not isinstance(arrays, (dict, np.lib.npyio.NpzFile)) and not hasattr(arrays, "keys"):
            raise TypeError(f"GPR.from_arrays: arrays must be a dict of arrays or an opened npz, got "
                            f"{type(arrays).__name__}")
        required = ["gpr_format_version", "x_train", "length_scales", "sigma_f", "sigma_n", "jitter",
                    "cholesky", "z", "y_mean", "y_std", "constant_outputs"]
        for key in required:
            if key not in arrays:
                raise ValueError(f"GPR arrays lack '{key}'")
        kinds = {"gpr_format_version": ("int", 0), "x_train": ("real", 2), "length_scales": ("real", 1),
                 "sigma_f": ("real", 0), "sigma_n": ("real", 0), "jitter": ("real", 0),
                 "cholesky": ("real", 2), "z": ("real", 2), "y_mean": ("real", 1), "y_std": ("real", 1),
                 "constant_outputs": ("bool", 1), "y_standardized": ("real", 2), "output_names": ("str", 1)}
        for key, (kind, ndim) in kinds.items():
            if key in arrays:
                checked_array(arrays, key, kind=kind, ndim=ndim, where="GPR arrays", error=ValueError)
        version = int(np.asarray(arrays["gpr_format_version"]))
        if version != _FORMAT_VERSION:
            raise ValueError(f"GPR arrays have format version {version}, this code reads {_FORMAT_VERSION}")
        X = np.asarray(arrays["x_train"], dtype=np.float64)
        n, m = X.shape
        hp = GprHyperparams(
            length_scales=np.asarray(arrays["length_scales"], dtype=np.float64),
            sigma_f=float(np.asarray(arrays["sigma_f"])),
            sigma_n=float(np.asarray(arrays["sigma_n"])),
        )
        z = np.asarray(arrays["z"], dtype=np.float64)
        L = np.asarray(arrays["cholesky"], dtype=np.float64)
        p = z.shape[1]
        shapes = {
            "length_scales": (hp.length_scales.shape, (m,)),
            "cholesky": (L.shape, (n, n)),
            "z": (z.shape, (n, p)),
            "y_mean": (np.shape(arrays["y_mean"]), (p,)),
            "y_std": (np.shape(arrays["y_std"]), (p,)),
            "constant_outputs": (np.shape(arrays["constant_outputs"]), (p,)),
        }
        if "y_standardized" in arrays:
            shapes["y_standardized"] = (np.shape(arrays["y_standardized"]), (n, p))
        for key, (got, want) in shapes.items():
            if got != want:
                raise ValueError(f"GPR array '{key}' has shape {got}, expected {want}")
        finite = ["x_train", "cholesky", "z", "y_mean", "y_std", "jitter"]
        if "y_standardized" in arrays:
            finite.append("y_standardized")
        for key in finite:
            _check_finite(np.atleast_1d(np.asarray(arrays[key], dtype=np.float64)), key)
        if not float(np.asarray(arrays["jitter"])) >= 0.0:
            raise ValueError(f"GPR array 'jitter' = {float(np.asarray(arrays['jitter']))} must be >= 0")
        y_std = np.asarray(arrays["y_std"], dtype=np.float64)
        if np.any(y_std <= 0.0):
            j = int(np.argmax(y_std <= 0.0))
            raise ValueError(f"GPR array 'y_std'[{j}] = {y_std[j]} must be > 0")
        diagonal = np.diag(L)
        if np.any(diagonal <= 0.0) or np.any(np.triu(L, 1) != 0.0):
            raise ValueError("GPR array 'cholesky' is not a lower-triangular factor with a positive "
                             "diagonal")
        names = arrays["output_names"] if "output_names" in arrays else None
        if names is not None:
            names = [str(s) for s in np.asarray(names).reshape(-1)]
            if len(names) != p:
                raise ValueError(f"'output_names' has {len(names)} entries, expected {p}")
        return cls._new(
            X=X, hp=hp, jitter=float(np.asarray(arrays["jitter"])), L=L, z=z,
            y_mean=np.asarray(arrays["y_mean"], dtype=np.float64),
            y_std=np.asarray(arrays["y_std"], dtype=np.float64),
            const=np.asarray(arrays["constant_outputs"], dtype=bool),
            Ys=np.asarray(arrays["y_standardized"], dtype=np.float64) if "y_standardized" in arrays else None,
            output_names=names,
        )

    def __repr__(self) -> str:
        hp = self._hp
        return (
            f"GPR(n={self._n}, m={self._m}, p={self._p}, length_scales={np.array2string(hp.length_scales, precision=4)}, "
            f"sigma_f={hp.sigma_f:.4g}, sigma_n={hp.sigma_n:.4g}, jitter={self._jitter:g})"
        )
