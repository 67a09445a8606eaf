"""Discrete dynamic movement primitives in Ude's formulation (Forte et al. 2012, Eqs. 1-9).

One DMP per degree of freedom, all sharing one phase variable x::

    tau * dz/dt = alpha_z * (beta_z * (g - y) - z) + f(x)        (1)
    tau * dy/dt = z                                             (2)
    tau * dx/dt = -alpha_x * x,        x(0) = 1                 (3)
    f(x) = sum_k w_k Psi_k(x) / sum_k Psi_k(x) * x,
    Psi_k(x) = exp(-h_k (x - c_k)^2)                            (4)

There is no (g - y0) factor in f. The basis centres are c_k = exp(-alpha_x (k-1)/(N-1)),
the widths h_k = 1/(c_{k+1} - c_k)^2 for k < N and h_N = h_{N-1}.

Encoding a demonstration (Eqs. 7-9): tau = duration, g = final sample, and per DOF the
weights solve the linear least-squares problem ``X w = f_target`` with
``f_target = tau^2 ydd - alpha_z (beta_z (g - y) - tau yd)`` and row j of X equal to
``Psi(x_j) x_j / sum Psi(x_j)``.

Everything that integrates a DMP -- :func:`rollout` here and the Drake ``DmpSystem`` --
calls :func:`dmp_time_derivatives`, so the dynamics are written exactly once.

Parameter vector layout (used by the GPR outputs and by Drake vector ports)::

    [tau, g (dof), y0 (dof), w (N x dof, row-major)]
"""

import dataclasses
import numbers
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg
import scipy.signal

from drake_dmp._validate import is_integer, is_real, is_zero, positive_finite

__all__ = [
    "DmpConfig",
    "DmpParams",
    "basis_centers_widths",
    "basis_matrix",
    "dmp_forcing_target",
    "dmp_time_derivatives",
    "estimate_derivatives",
    "fit_dmp",
    "param_vector_size",
    "rollout",
    "solve_weights",
]


def _vector_entry_name(i: int, dof: int) -> str:
    """The parameter at index i of [tau, g, y0, w.ravel()] (e.g. "w[2, 1]")."""
    if i == 0:
        return "tau"
    if i <= dof:
        return f"g[{i - 1}]"
    if i <= 2 * dof:
        return f"y0[{i - 1 - dof}]"
    k, j = divmod(i - 1 - 2 * dof, dof)
    return f"w[{k}, {j}]"


@dataclass
class DmpConfig:
    """Constants of the DMP (Ude 2010 defaults: alpha_z = 48, beta_z = alpha_z / 4, alpha_x = 2).

    A plain (mutable) dataclass so that it loads from YAML with
    ``pydrake.common.yaml.yaml_load_typed``; :class:`DmpParams` and :class:`~drake_dmp.mpg.MPG`
    keep validated copies, so changing a config afterwards changes no existing DMP.
    """

    alpha_z: float = 48.0
    beta_z: float = 12.0
    alpha_x: float = 2.0

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Raises ValueError naming the first field that is not a positive finite number."""
        for name in ("alpha_z", "beta_z", "alpha_x"):
            value = getattr(self, name)
            if not positive_finite(value):
                raise ValueError(f"DmpConfig.{name} must be a positive finite number, got {value!r}")


def basis_centers_widths(n_basis: int, *, alpha_x: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Ude's basis placement: centres c_k = exp(-alpha_x (k-1)/(N-1)), widths h_k.

    Returns (c, h), each of shape (n_basis,).
    """
    n_basis = _check_n_basis(n_basis)
    if not positive_finite(alpha_x):
        raise ValueError(f"basis_centers_widths: alpha_x must be a positive finite number, got {alpha_x!r}")
    k = np.arange(n_basis, dtype=float)
    c = np.exp(-alpha_x * k / (n_basis - 1))
    h = np.empty(n_basis)
    h[:-1] = 1.0 / np.diff(c) ** 2
    h[-1] = h[-2]
    return c, h


def basis_matrix(x: np.ndarray, centers: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Rows ``Psi(x_j) x_j / sum_k Psi_k(x_j)`` (Eq. 9) for phases x of shape (n,): (n, N)."""
    x = np.asarray(x, dtype=float)
    psi = np.exp(-widths * (x[..., None] - centers) ** 2)
    return psi * (x[..., None] / psi.sum(axis=-1, keepdims=True))


def param_vector_size(n_basis: int, dof: int) -> int:
    """Length of the parameter vector [tau, g, y0, w.ravel()]."""
    return 1 + 2 * dof + n_basis * dof


@dataclass(frozen=True, eq=False)
class DmpParams:
    """An immutable DMP: weights ``w`` (N x dof), goal ``g`` (dof), duration ``tau`` and start ``y0``.

    The arrays are stored read-only. ``config`` holds alpha_z, beta_z and alpha_x.
    """

    w: np.ndarray
    g: np.ndarray
    tau: float
    y0: np.ndarray
    config: DmpConfig = dataclasses.field(default_factory=DmpConfig)

    def __post_init__(self):
        if not isinstance(self.config, DmpConfig):
            raise ValueError(f"DmpParams.config must be a DmpConfig, got {type(self.config).__name__}")
        object.__setattr__(self, "config", dataclasses.replace(self.config))  # validated copy
        w = np.array(self.w, dtype=float, copy=True)
        g = np.array(self.g, dtype=float, copy=True).reshape(-1)
        y0 = np.array(self.y0, dtype=float, copy=True).reshape(-1)
        if w.ndim != 2:
            raise ValueError(f"DmpParams.w must have shape (n_basis, dof), got shape {w.shape}")
        _check_n_basis(w.shape[0], what="DmpParams.w rows (n_basis)")
        dof = w.shape[1]
        if dof < 1:
            raise ValueError(f"DmpParams.w must have at least one DOF column, got shape {w.shape}")
        if g.shape != (dof,):
            raise ValueError(f"DmpParams.g must have shape ({dof},) to match w, got {g.shape}")
        if y0.shape != (dof,):
            raise ValueError(f"DmpParams.y0 must have shape ({dof},) to match w, got {y0.shape}")
        if isinstance(self.tau, (float, int, np.floating, np.integer)):
            tau = float(self.tau)
        else:
            try:
                tau_array = np.asarray(self.tau, dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"DmpParams.tau must be a positive finite duration, got {self.tau!r}") from None
            if tau_array.size != 1:
                raise ValueError(f"DmpParams.tau must be a scalar duration, got shape {tau_array.shape}")
            tau = float(tau_array.reshape(()))
        if not (np.isfinite(tau) and tau > 0):
            raise ValueError(f"DmpParams.tau must be a positive finite duration, got {tau}")
        for name, arr in (("w", w), ("g", g), ("y0", y0)):
            if not np.all(np.isfinite(arr)):
                index = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
                raise ValueError(f"DmpParams.{name}{list(index)} is not finite ({arr[index]})")
            arr.setflags(write=False)
        object.__setattr__(self, "w", w)
        object.__setattr__(self, "g", g)
        object.__setattr__(self, "y0", y0)
        object.__setattr__(self, "tau", tau)

    @property
    def n_basis(self) -> int:
        return self.w.shape[0]

    @property
    def dof(self) -> int:
        return self.w.shape[1]

    @cached_property
    def centers_widths(self) -> tuple[np.ndarray, np.ndarray]:
        return basis_centers_widths(self.n_basis, alpha_x=self.config.alpha_x)

    def replace(self, **changes) -> "DmpParams":
        """A copy with some fields changed, e.g. ``params.replace(g=new_goal)``."""
        return dataclasses.replace(self, **changes)

    def forcing(self, x) -> np.ndarray:
        """The forcing term f(x) of Eq. 4 for every DOF: (dof,) for scalar x, (n, dof) for (n,)."""
        c, h = self.centers_widths
        return basis_matrix(x, c, h) @ self.w

    def to_vector(self) -> np.ndarray:
        """[tau, g, y0, w.ravel()] -- the layout of GPR outputs and Drake vector ports."""
        return np.concatenate(([self.tau], self.g, self.y0, self.w.ravel()))

    @classmethod
    def from_vector(cls, vector, *, n_basis: int, dof: int, config: DmpConfig = DmpConfig()) -> "DmpParams":
        vector = np.asarray(vector, dtype=float).reshape(-1)
        expected = param_vector_size(n_basis, dof)
        if vector.shape != (expected,):
            _check_n_basis(n_basis)
            if not is_integer(dof) or dof < 1:
                raise ValueError(f"dof must be an integer >= 1, got {dof!r}")
            raise ValueError(
                f"DMP parameter vector for n_basis={n_basis}, dof={dof} must have {expected} entries, "
                f"got {vector.size}")
        try:
            return cls(w=vector[1 + 2 * dof:].reshape(n_basis, dof), g=vector[1:1 + dof],
                       tau=vector[0], y0=vector[1 + dof:1 + 2 * dof], config=config)
        except ValueError:
            bad = ~np.isfinite(vector)
            if bad.any():  # name the entry of the vector (e.g. of a Drake input port)
                i = int(np.argmax(bad))
                raise ValueError(f"DMP parameter vector[{i}] ({_vector_entry_name(i, dof)}) is not "
                                 f"finite ({vector[i]})") from None
            raise

    @classmethod
    def _from_trusted_vector(cls, vector, *, n_basis: int, dof: int, config: DmpConfig) -> "DmpParams":
        """Fast unpacking for the query path (MPG): one copy, one finiteness check, read-only views.

        Gives the same object as :meth:`from_vector`; anything unusual (wrong size, non-finite
        values, tau <= 0) goes through :meth:`from_vector` so the errors are the same.
        """
        v = np.array(vector, dtype=float)
        if v.shape != (param_vector_size(n_basis, dof),) or not v[0] > 0 or not np.isfinite(v).all():
            return cls.from_vector(v, n_basis=n_basis, dof=dof, config=config)
        v.setflags(write=False)
        self = object.__new__(cls)
        fields = self.__dict__
        fields["w"] = v[1 + 2 * dof:].reshape(n_basis, dof)
        fields["g"] = v[1:1 + dof]
        fields["tau"] = float(v[0])
        fields["y0"] = v[1 + dof:1 + 2 * dof]
        fields["config"] = config
        return self

    def __eq__(self, other):
        if not isinstance(other, DmpParams):
            return NotImplemented
        return (self.config == other.config and self.tau == other.tau
                and np.array_equal(self.w, other.w) and np.array_equal(self.g, other.g)
                and np.array_equal(self.y0, other.y0))

    __hash__ = None


def dmp_time_derivatives(z, y, x, *, w, g, tau, centers, widths, config: DmpConfig = DmpConfig()):
    """Time derivatives (dz/dt, dy/dt, dx/dt) of Eqs. 1-3: the single source of the DMP dynamics.

    z, y, g: (dof,); x: scalar phase; w: (N, dof); centers, widths: (N,).
    """
    psi = np.exp(-widths * (x - centers) ** 2)
    f = (psi @ w) * (x / psi.sum())
    zd = (config.alpha_z * (config.beta_z * (g - y) - z) + f) / tau
    yd = z / tau
    xd = -config.alpha_x * x / tau
    return zd, yd, xd


def rollout(params: DmpParams, *, dt: float = 0.002, duration: float | None = None,
            y0=None, goal=None):
    """Integrate the DMP with Euler's method (the paper's integrator) from rest at y0.

    Args:
        params: the DMP.
        dt: integration step (s); the default 0.002 is 500 Hz, the paper's sampling rate.
        duration: how long to integrate (s); defaults to ``params.tau``.
        y0: start position (defaults to ``params.y0``); goal: overrides ``params.g``.

    Returns:
        t (n,), y (n, dof), yd (n, dof), ydd (n, dof) with n = round(duration / dt) + 1.
    """
    if not isinstance(params, DmpParams):
        raise ValueError(f"rollout: params must be a DmpParams, got {type(params).__name__}")
    if not positive_finite(dt):
        raise ValueError(f"rollout: dt must be positive and finite, got {dt!r}")
    if duration is None:
        duration = params.tau
    elif not (positive_finite(duration) or is_zero(duration)):
        raise ValueError(f"rollout: duration must be non-negative and finite, got {duration!r}")
    duration = float(duration)
    y = params.y0.copy() if y0 is None else _as_dof_vector(y0, params.dof, "y0")
    g = params.g if goal is None else _as_dof_vector(goal, params.dof, "goal")
    c, h = params.centers_widths
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    ys = np.empty((n, params.dof))
    yds = np.empty((n, params.dof))
    ydds = np.empty((n, params.dof))
    z = np.zeros(params.dof)
    x = 1.0
    for j in range(n):
        zd, yd, xd = dmp_time_derivatives(z, y, x, w=params.w, g=g, tau=params.tau,
                                          centers=c, widths=h, config=params.config)
        ys[j], yds[j], ydds[j] = y, yd, zd / params.tau
        z = z + dt * zd
        y = y + dt * yd
        x = x + dt * xd
    return t, ys, yds, ydds


def estimate_derivatives(t, y, *, method: str = "finite_difference", window: int = 15,
                         polyorder: int = 5):
    """Velocity and acceleration of samples y (n, dof) at times t (n,).

    ``"finite_difference"``: second-order accurate central differences (``numpy.gradient`` with
    ``edge_order=2``, valid for non-uniform times), applied twice. ``"savgol"``: Savitzky-Golay
    smoothing derivatives (``scipy.signal.savgol_filter``, ``window`` samples, polynomial order
    ``polyorder``); it needs uniformly spaced samples and suits noisy (e.g. kinesthetic) data.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    try:
        _check_samples(t, y)
    except ValueError as err:
        raise ValueError(f"estimate_derivatives: {err}") from None
    if method == "finite_difference":
        yd = np.gradient(y, t, axis=0, edge_order=2)
        ydd = np.gradient(yd, t, axis=0, edge_order=2)
        return yd, ydd
    if method == "savgol":
        steps = np.diff(t)
        dt = steps.mean()
        if np.max(np.abs(steps - dt)) > 1e-6 * dt:
            raise ValueError("estimate_derivatives: method='savgol' needs uniformly spaced times")
        window = min(window, len(t) - (1 - len(t) % 2))
        if window <= polyorder:
            raise ValueError(f"estimate_derivatives: {len(t)} samples are too few for a Savitzky-Golay "
                             f"filter of order {polyorder}")
        yd = scipy.signal.savgol_filter(y, window, polyorder, deriv=1, delta=dt, axis=0, mode="interp")
        ydd = scipy.signal.savgol_filter(y, window, polyorder, deriv=2, delta=dt, axis=0, mode="interp")
        return yd, ydd
    raise ValueError(f"estimate_derivatives: unknown method {method!r}; use 'finite_difference' or 'savgol'")


def fit_dmp(t, y, *, n_basis: int, yd=None, ydd=None, config: DmpConfig = DmpConfig(),
            derivative_method: str = "finite_difference", ridge: float = 0.0) -> DmpParams:
    """Encode one demonstration as a DMP (Eqs. 7-9).

    Args:
        t: sample times (n,), strictly increasing; shifted so that the first is 0.
        y: positions (n, dof) or (n,) for one DOF.
        n_basis: number of radial basis functions N (>= 2).
        yd, ydd: optional exact velocities and accelerations (n, dof); estimated with
            :func:`estimate_derivatives` (``derivative_method``) when missing.
        config: DMP constants.
        ridge: Tikhonov regularization; 0 solves the least-squares problem with an SVD-based
            ``lstsq`` (minimum-norm if rank deficient), never the normal equations.

    Returns:
        DmpParams with tau = t[-1] - t[0], g = y[-1], y0 = y[0].
    """
    t, y, yd, ydd = _check_samples(t, y, yd, ydd)
    n_basis = _check_n_basis(n_basis)
    if yd is None or ydd is None:
        yd_est, ydd_est = estimate_derivatives(t, y, method=derivative_method)
        yd = yd_est if yd is None else yd
        ydd = ydd_est if ydd is None else ydd
    tau = t[-1]
    g = y[-1]
    f_target = dmp_forcing_target(t, y, yd, ydd, g=g, tau=tau, config=config)
    c, h = basis_centers_widths(n_basis, alpha_x=config.alpha_x)
    X = basis_matrix(np.exp(-config.alpha_x * t / tau), c, h)
    w = solve_weights(X, f_target, ridge=ridge)
    return DmpParams(w=w, g=g, tau=tau, y0=y[0], config=config)


def dmp_forcing_target(t, y, yd, ydd, *, g, tau, config: DmpConfig = DmpConfig()) -> np.ndarray:
    """f_target of Eq. 7 for samples (n, dof): tau^2 ydd - alpha_z (beta_z (g - y) - tau yd)."""
    return tau ** 2 * ydd - config.alpha_z * (config.beta_z * (g - y) - tau * yd)


def solve_weights(X: np.ndarray, F: np.ndarray, *, ridge: float = 0.0) -> np.ndarray:
    """Least-squares weights W minimizing ||X W - F||^2 + ridge ||W||^2 (SVD-based lstsq)."""
    if not (positive_finite(ridge) or is_zero(ridge)):
        raise ValueError(f"ridge must be finite and >= 0, got {ridge!r}")
    if ridge > 0:
        n_basis = X.shape[1]
        X = np.vstack([X, np.sqrt(ridge) * np.eye(n_basis)])
        F = np.vstack([F, np.zeros((n_basis, F.shape[1]))])
    w, *_ = scipy.linalg.lstsq(X, F, lapack_driver="gelsd", check_finite=False)
    return w


def _check_n_basis(n_basis, what="n_basis") -> int:
    if not is_integer(n_basis) or n_basis < 2:
        raise ValueError(f"{what} must be an integer >= 2, got {n_basis!r}")
    return int(n_basis)


def _as_dof_vector(value, dof, name):
    value = np.asarray(value, dtype=float).reshape(-1)
    if value.shape != (dof,):
        raise ValueError(f"{name} must have shape ({dof},), got {value.shape}")
    if not np.all(np.isfinite(value)):
        i = int(np.argmax(~np.isfinite(value)))
        raise ValueError(f"{name}[{i}] is not finite ({value[i]}); {name} = {value}")
    return value.copy()


def _check_samples(t, y, yd=None, ydd=None):
    """Validate one demonstration; returns float arrays with t starting at 0 and y 2-D."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"t must be 1-D (n samples), got shape {t.shape}")
    if y.ndim == 1:
        y = y[:, None]
    if y.ndim != 2:
        raise ValueError(f"y must have shape (n, dof), got shape {y.shape}")
    if y.shape[0] != t.shape[0]:
        raise ValueError(f"y has {y.shape[0]} samples but t has {t.shape[0]}")
    if t.shape[0] < 3:
        raise ValueError(f"a demonstration needs at least 3 samples, got {t.shape[0]}")
    if y.shape[1] < 1:
        raise ValueError("y must have at least one DOF column")
    out = []
    for name, arr in (("yd", yd), ("ydd", ydd)):
        if arr is not None:
            arr = np.asarray(arr, dtype=float)
            if arr.ndim == 1:
                arr = arr[:, None]
            if arr.shape != y.shape:
                raise ValueError(f"{name} must have the shape of y {y.shape}, got {arr.shape}")
        out.append(arr)
    for name, arr in (("t", t), ("y", y), ("yd", out[0]), ("ydd", out[1])):
        if arr is not None and not np.all(np.isfinite(arr)):
            index = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
            raise ValueError(f"{name}{list(index)} is not finite ({arr[index]})")
    steps = np.diff(t)
    if np.any(steps <= 0):
        j = int(np.argmax(steps <= 0))
        raise ValueError(f"times must be strictly increasing: t[{j + 1}] = {t[j + 1]} <= t[{j}] = {t[j]}")
    return t - t[0], y, out[0], out[1]
