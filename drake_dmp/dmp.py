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
import sys
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg
import scipy.signal

from drake_dmp._validate import (check_array, check_finite, check_integer, check_n_basis,
                                 check_ridge, check_samples, is_real, is_zero, positive_finite)

__all__ = [
    "DmpConfig",
    "DmpParams",
    "basis_centers_widths",
    "basis_matrix",
    "dmp_forcing_target",
    "dmp_time_derivatives",
    "estimate_derivatives",
    "fit_dmp",
    "param_vector_entry_name",
    "param_vector_size",
    "rollout",
    "solve_weights",
]

DERIVATIVE_METHODS = ("finite_difference", "savgol")
MAX_ROLLOUT_STEPS = 100_000_000
"""The most Euler steps :func:`rollout` takes (duration / dt); more is an error, not an
out-of-memory crash."""



def param_vector_entry_name(i: int, *, dof: int) -> str:
    """The name of entry i of the parameter vector [tau, g, y0, w.ravel()] (e.g. "w[2, 1]")."""
    i = check_integer(i, "param_vector_entry_name: i", minimum=0)
    dof = check_integer(dof, "param_vector_entry_name: dof", minimum=1)
    if i == 0:
        return "tau"
    if i <= dof:
        return f"g[{i - 1}]"
    if i <= 2 * dof:
        return f"y0[{i - 1 - dof}]"
    k, j = divmod(i - 1 - 2 * dof, dof)
    return f"w[{k}, {j}]"


_CONFIG_FIELDS = ("alpha_z", "beta_z", "alpha_x")


def _check_config_field(name: str, value) -> None:
    if not positive_finite(value):
        raise ValueError(f"DmpConfig.{name} must be a positive finite number, got {value!r}")


@dataclass(frozen=True)
class DmpConfig:
    """Constants of the DMP (Ude 2010 defaults: alpha_z = 48, beta_z = alpha_z / 4, alpha_x = 2).

    Immutable (a frozen dataclass): one instance can be shared by every DMP, MPG and
    ``DmpSystem`` (it is the default argument of each), and changing it means building a new
    one, ``dataclasses.replace(config, alpha_z=40.0)``. It still loads from YAML with
    ``pydrake.common.yaml.yaml_load_typed(schema=DmpConfig, ...)``, also as a field of
    another config: the loader fills the fresh instance it creates (each value is checked as
    it is set, the error names the field), and no one else can assign a field.
    """

    alpha_z: float = 48.0
    beta_z: float = 12.0
    alpha_x: float = 2.0

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Raises ValueError naming the first field that is not a positive finite number."""
        for name in _CONFIG_FIELDS:
            _check_config_field(name, getattr(self, name))


def _dmp_config_setattr(self, name, value):
    """Frozen, except for pydrake's YAML loader filling an instance it has just created
    (``schema()`` or a deep copy of a default); every value it sets is validated."""
    if sys._getframe(1).f_globals.get("__name__") == "pydrake.common.yaml" and name in _CONFIG_FIELDS:
        _check_config_field(name, value)
        object.__setattr__(self, name, value)
        return
    raise dataclasses.FrozenInstanceError(
        f"cannot assign to field {name!r}: DmpConfig is immutable; build a new one with "
        f"dataclasses.replace(config, {name}=...)")


DmpConfig.__setattr__ = _dmp_config_setattr
DmpConfig._yaml_loadable_when_frozen = True  # read by tests/test_robustness.py (C2)

_DEFAULT_CONFIG = DmpConfig()


def _check_config(config, where: str) -> "DmpConfig":
    if not isinstance(config, DmpConfig):
        raise ValueError(f"{where} must be a DmpConfig, got {type(config).__name__}")
    return config


def basis_centers_widths(n_basis: int, *, alpha_x: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Ude's basis placement: centres c_k = exp(-alpha_x (k-1)/(N-1)), widths h_k.

    Returns (c, h), each of shape (n_basis,).
    """
    n_basis = check_n_basis(n_basis)
    if not positive_finite(alpha_x):
        raise ValueError(f"basis_centers_widths: alpha_x must be a positive finite number, got {alpha_x!r}")
    k = np.arange(n_basis, dtype=float)
    c = np.exp(-alpha_x * k / (n_basis - 1))
    h = np.empty(n_basis)
    with np.errstate(divide="ignore", over="ignore"):
        h[:-1] = 1.0 / np.diff(c) ** 2
    h[-1] = h[-2]
    if not np.all(np.isfinite(h)):
        raise ValueError(f"basis_centers_widths: alpha_x = {alpha_x!r} is too small for {n_basis} basis "
                         "functions (the centres coincide in floating point)")
    return c, h


def basis_matrix(x: np.ndarray, centers: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Rows ``Psi(x_j) x_j / sum_k Psi_k(x_j)`` (Eq. 9) for phases x in [0, 1] of shape (n,)
    (or a scalar): (n, N) (or (N,)). ``centers`` and ``widths`` (N,) as from
    :func:`basis_centers_widths`."""
    x = check_array(x, "basis_matrix: x")
    if x.ndim > 1:
        raise ValueError(f"basis_matrix: x must be a scalar phase or a vector of phases (n,), got shape {x.shape}")
    if np.any((x < 0.0) | (x > 1.0)):
        raise ValueError(f"basis_matrix: x must be phases in [0, 1], got {x.min()} .. {x.max()}")
    centers = check_array(centers, "basis_matrix: centers", ndim=1)
    widths = check_array(widths, "basis_matrix: widths", ndim=1)
    if widths.shape != centers.shape:
        raise ValueError(f"basis_matrix: widths must have the shape of centers {centers.shape}, got {widths.shape}")
    if centers.size == 0 or np.any(widths <= 0.0):
        raise ValueError("basis_matrix: needs at least one basis function with a width > 0")
    return _basis_matrix(x, centers, widths)


def _basis_matrix(x, centers, widths):
    psi = np.exp(-widths * (x[..., None] - centers) ** 2)
    return psi * (x[..., None] / psi.sum(axis=-1, keepdims=True))


def param_vector_size(n_basis: int, dof: int) -> int:
    """Length of the parameter vector [tau, g, y0, w.ravel()]."""
    n_basis = check_n_basis(n_basis)
    dof = check_integer(dof, "dof", minimum=1)
    return 1 + 2 * dof + n_basis * dof


def _tau(value, where: str) -> float:
    """A positive finite duration (a real scalar or a 0-d array), else ValueError."""
    if isinstance(value, np.ndarray) and value.shape != ():
        raise ValueError(f"{where} must be a scalar duration, got shape {value.shape}")
    if not positive_finite(value):
        shown = value.item() if isinstance(value, (np.generic, np.ndarray)) and is_real(value) else value
        raise ValueError(f"{where} must be a positive finite duration, got {shown!r}")
    return float(value)


@dataclass(frozen=True, eq=False)
class DmpParams:
    """An immutable DMP: weights ``w`` (N x dof), goal ``g`` (dof), duration ``tau`` (s) and start ``y0``.

    The arrays are stored read-only. ``config`` holds alpha_z, beta_z and alpha_x. Every
    array must hold finite real numbers (not complex, bool or str) of exactly the stated
    shape (nothing is flattened; a scalar g or y0 is accepted for one DOF).
    """

    w: np.ndarray
    g: np.ndarray
    tau: float
    y0: np.ndarray
    config: DmpConfig = _DEFAULT_CONFIG

    def __post_init__(self):
        _check_config(self.config, "DmpParams.config")
        w = check_array(self.w, "DmpParams.w", finite=False)
        g = np.atleast_1d(check_array(self.g, "DmpParams.g", finite=False))
        y0 = np.atleast_1d(check_array(self.y0, "DmpParams.y0", finite=False))
        if w.ndim != 2:
            raise ValueError(f"DmpParams.w must have shape (n_basis, dof), got shape {w.shape}")
        check_n_basis(w.shape[0], where="DmpParams.w rows (n_basis)")
        dof = w.shape[1]
        if dof < 1:
            raise ValueError(f"DmpParams.w must have at least one DOF column, got shape {w.shape}")
        if g.shape != (dof,):
            raise ValueError(f"DmpParams.g must have shape ({dof},) to match w, got {g.shape}")
        if y0.shape != (dof,):
            raise ValueError(f"DmpParams.y0 must have shape ({dof},) to match w, got {y0.shape}")
        tau = _tau(self.tau, "DmpParams.tau")
        for name, arr in (("w", w), ("g", g), ("y0", y0)):
            check_finite(arr, f"DmpParams.{name}")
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
        """A copy with some fields changed, e.g. ``params.replace(g=new_goal)`` (validated again)."""
        unknown = sorted(set(changes) - {"w", "g", "tau", "y0", "config"})
        if unknown:
            raise TypeError(f"DmpParams.replace: unknown field(s) {unknown}; the fields are w, g, tau, y0, config")
        return dataclasses.replace(self, **changes)

    def forcing(self, x) -> np.ndarray:
        """The forcing term f(x) of Eq. 4 for every DOF at phase x in [0, 1]: (dof,) for a
        scalar x, (n, dof) for x of shape (n,)."""
        c, h = self.centers_widths
        return basis_matrix(x, c, h) @ self.w

    def to_vector(self) -> np.ndarray:
        """[tau, g, y0, w.ravel()] -- the layout of GPR outputs and Drake vector ports."""
        return np.concatenate(([self.tau], self.g, self.y0, self.w.ravel()))

    @classmethod
    def from_vector(cls, vector, *, n_basis: int, dof: int, config: DmpConfig = _DEFAULT_CONFIG) -> "DmpParams":
        """Unpack [tau, g, y0, w.ravel()] (a 1-D vector of param_vector_size(n_basis, dof) reals)."""
        expected = param_vector_size(n_basis, dof)
        _check_config(config, "DmpParams.from_vector: config")
        vector = check_array(vector, "DMP parameter vector", finite=False)
        if vector.shape != (expected,):
            got = f"{vector.size}" if vector.ndim == 1 else f"an array of shape {vector.shape}"
            raise ValueError(
                f"DMP parameter vector for n_basis={n_basis}, dof={dof} must have {expected} entries, "
                f"got {got}")
        try:
            return cls(w=vector[1 + 2 * dof:].reshape(n_basis, dof), g=vector[1:1 + dof],
                       tau=vector[0], y0=vector[1 + dof:1 + 2 * dof], config=config)
        except ValueError:
            bad = ~np.isfinite(vector)
            if bad.any():  # name the entry of the vector (e.g. of a Drake input port)
                i = int(np.argmax(bad))
                raise ValueError(f"DMP parameter vector[{i}] ({param_vector_entry_name(i, dof=dof)}) is not "
                                 f"finite ({vector[i]})") from None
            raise

    @classmethod
    def _from_trusted_vector(cls, vector, *, n_basis: int, dof: int, config: DmpConfig) -> "DmpParams":
        """Fast unpacking for the query path (MPG): one copy, one finiteness check, read-only views.

        Gives the same object as :meth:`from_vector`; anything unusual (wrong size or kind,
        non-finite values, tau <= 0) goes through :meth:`from_vector` so the errors are the same.
        """
        if type(vector) is not np.ndarray or vector.dtype != np.float64:
            return cls.from_vector(vector, n_basis=n_basis, dof=dof, config=config)
        v = vector.copy()
        if v.shape != (1 + 2 * dof + n_basis * dof,) or not v[0] > 0 or not np.isfinite(v).all():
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


def dmp_time_derivatives(z, y, x, *, w, g, tau, centers, widths, config: DmpConfig = _DEFAULT_CONFIG):
    """Time derivatives (dz/dt, dy/dt, dx/dt) of Eqs. 1-3: the single source of the DMP dynamics.

    z, y, g: (dof,); x: scalar phase; w: (N, dof); centers, widths: (N,).

    The inner-loop kernel of :func:`rollout` and of ``DmpSystem`` (called at every integration
    step): its arguments are *not* validated; pass the arrays of a validated
    :class:`DmpParams` (``params.w``, ``params.g``, ``params.tau``, ``params.centers_widths``).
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
        y0: start position (dof,) (defaults to ``params.y0``); goal: (dof,), overrides ``params.g``.

    Returns:
        t (n,) in s, y (n, dof), yd (n, dof) per s, ydd (n, dof) per s^2 (in the units of y),
        with n = round(duration / dt) + 1.

    Raises ValueError for a bad argument, for more than ``MAX_ROLLOUT_STEPS`` steps, and when
    the integration overflows (a dt too large for Euler's method, or astronomical parameters):
    it never returns a non-finite trajectory.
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
    dt = float(dt)
    y = params.y0.copy() if y0 is None else _as_dof_vector(y0, params.dof, "y0")
    g = params.g if goal is None else _as_dof_vector(goal, params.dof, "goal")
    steps = duration / dt
    if not steps <= MAX_ROLLOUT_STEPS:
        raise ValueError(f"rollout: duration / dt = {duration:g} s / {dt:g} s is {steps:.3g} steps, more than "
                         f"{MAX_ROLLOUT_STEPS:.0e}; use a larger dt")
    c, h = params.centers_widths
    n = int(round(steps)) + 1
    t = np.arange(n) * dt
    ys = np.empty((n, params.dof))
    yds = np.empty((n, params.dof))
    ydds = np.empty((n, params.dof))
    z = np.zeros(params.dof)
    x = 1.0
    with np.errstate(over="ignore", invalid="ignore"):
        for j in range(n):
            zd, yd, xd = dmp_time_derivatives(z, y, x, w=params.w, g=g, tau=params.tau,
                                              centers=c, widths=h, config=params.config)
            ys[j], yds[j], ydds[j] = y, yd, zd / params.tau
            z = z + dt * zd
            y = y + dt * yd
            x = x + dt * xd
    ok = np.isfinite(ys).all(axis=1) & np.isfinite(yds).all(axis=1) & np.isfinite(ydds).all(axis=1)
    if not ok.all():
        with np.errstate(over="ignore", invalid="ignore"):
            gap = np.max(np.abs(np.subtract(g, ys[0], dtype=float)))
        j = int(np.argmin(ok))
        raise ValueError(
            f"rollout: the trajectory is not finite from t = {t[j]:g} s on (the integration overflowed): "
            f"dt = {dt:g} s may be too large for Euler's method at tau = {params.tau:g} s "
            f"(alpha_z = {params.config.alpha_z:g}; dt < tau / alpha_z is safe), or the DMP's "
            f"values are too large (max |w| = {np.max(np.abs(params.w)):.3g}, max |g - y0| = "
            f"{gap:.3g})")
    return t, ys, yds, ydds


def estimate_derivatives(t, y, *, method: str = "finite_difference", window: int = 15,
                         polyorder: int = 5):
    """Velocity and acceleration of samples y (n, dof) at times t (n,).

    ``"finite_difference"``: second-order accurate central differences (``numpy.gradient`` with
    ``edge_order=2``, valid for non-uniform times), applied twice. ``"savgol"``: Savitzky-Golay
    smoothing derivatives (``scipy.signal.savgol_filter``, ``window`` samples (an integer >= 1,
    reduced to the number of samples), polynomial order ``polyorder`` (an integer >= 0)); it
    needs uniformly spaced samples and suits noisy (e.g. kinesthetic) data.
    """
    try:
        check_samples(t, y)
    except ValueError as err:
        raise ValueError(f"estimate_derivatives: {err}") from None
    t = np.asarray(t, dtype=float)  # real, finite, of the right shapes: checked above
    y = np.asarray(y, dtype=float)
    method = _check_method(method, "estimate_derivatives: unknown method {!r}; use 'finite_difference' or 'savgol'")
    window = check_integer(window, "estimate_derivatives: window", minimum=1)
    polyorder = check_integer(polyorder, "estimate_derivatives: polyorder", minimum=0)
    with np.errstate(over="ignore", invalid="ignore"):
        if method == "finite_difference":
            yd = np.gradient(y, t, axis=0, edge_order=2)
            ydd = np.gradient(yd, t, axis=0, edge_order=2)
        else:
            steps = np.diff(t)
            dt = steps.mean()
            if np.max(np.abs(steps - dt)) > 1e-6 * dt:
                raise ValueError("estimate_derivatives: method='savgol' needs uniformly spaced times")
            window = min(window, len(t) - (1 - len(t) % 2))
            if window <= polyorder:
                raise ValueError(f"estimate_derivatives: {len(t)} samples are too few for a Savitzky-Golay "
                                 f"filter of order {polyorder} (polyorder)")
            yd = scipy.signal.savgol_filter(y, window, polyorder, deriv=1, delta=dt, axis=0, mode="interp")
            ydd = scipy.signal.savgol_filter(y, window, polyorder, deriv=2, delta=dt, axis=0, mode="interp")
    for name, arr in (("velocity", yd), ("acceleration", ydd)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"estimate_derivatives: the estimated {name} overflows (max |y| = "
                             f"{np.max(np.abs(y)):.3g}, shortest time step {np.min(np.diff(t)):.3g} s): "
                             "rescale y or t")
    return yd, ydd


def _check_method(method, message: str) -> str:
    if not (isinstance(method, str) and method in DERIVATIVE_METHODS):
        raise ValueError(message.format(method))
    return method


def fit_dmp(t, y, *, n_basis: int, yd=None, ydd=None, config: DmpConfig = _DEFAULT_CONFIG,
            derivative_method: str = "finite_difference", ridge: float = 0.0) -> DmpParams:
    """Encode one demonstration as a DMP (Eqs. 7-9).

    Args:
        t: sample times (n,) in s, strictly increasing; shifted so that the first is 0.
        y: positions (n, dof) or (n,) for one DOF (a (dof, n) array is an error that says to
            transpose it).
        n_basis: number of radial basis functions N (>= 2).
        yd, ydd: optional exact velocities and accelerations (n, dof); estimated with
            :func:`estimate_derivatives` (``derivative_method``) when missing.
        config: DMP constants.
        ridge: Tikhonov regularization; 0 solves the least-squares problem with an SVD-based
            ``lstsq`` (minimum-norm if rank deficient), never the normal equations.

    Returns:
        DmpParams with tau = t[-1] - t[0], g = y[-1], y0 = y[0].
    """
    t, y, yd, ydd = check_samples(t, y, yd, ydd)
    n_basis = check_n_basis(n_basis)
    _check_config(config, "fit_dmp: config")
    check_ridge(ridge)
    _check_method(derivative_method, "fit_dmp: unknown method {!r} for derivative_method; use "
                                     "'finite_difference' or 'savgol'")
    if yd is None or ydd is None:
        yd_est, ydd_est = estimate_derivatives(t, y, method=derivative_method)
        yd = yd_est if yd is None else yd
        ydd = ydd_est if ydd is None else ydd
    tau = t[-1]
    g = y[-1]
    f_target = _forcing_target(t, y, yd, ydd, g=g, tau=tau, config=config, where="fit_dmp")
    c, h = basis_centers_widths(n_basis, alpha_x=config.alpha_x)
    X = _basis_matrix(np.exp(-config.alpha_x * t / tau), c, h)
    w = solve_weights(X, f_target, ridge=ridge)
    return DmpParams(w=w, g=g, tau=tau, y0=y[0], config=config)


def dmp_forcing_target(t, y, yd, ydd, *, g, tau, config: DmpConfig = _DEFAULT_CONFIG) -> np.ndarray:
    """f_target of Eq. 7 for samples (n, dof): tau^2 ydd - alpha_z (beta_z (g - y) - tau yd).

    t (n,) s; y, yd, ydd (n, dof) (or (n,) for one DOF); g (dof,); tau > 0 (s).
    """
    t = check_array(t, "dmp_forcing_target: t", ndim=1)
    y = check_array(y, "dmp_forcing_target: y")
    if y.ndim == 1:
        y = y[:, None]
    if y.ndim != 2 or y.shape[0] != t.shape[0]:
        raise ValueError(f"dmp_forcing_target: y must have shape (n, dof) with n = {t.shape[0]} (the samples "
                         f"of t), got {y.shape}")
    arrays = []
    for name, arr in (("yd", yd), ("ydd", ydd)):
        arr = check_array(arr, f"dmp_forcing_target: {name}")
        arr = arr[:, None] if arr.ndim == 1 else arr
        if arr.shape != y.shape:
            raise ValueError(f"dmp_forcing_target: {name} must have the shape of y {y.shape}, got {arr.shape}")
        arrays.append(arr)
    g = np.atleast_1d(check_array(g, "dmp_forcing_target: g"))
    if g.shape != (y.shape[1],):
        raise ValueError(f"dmp_forcing_target: g must have shape ({y.shape[1]},), got {g.shape}")
    tau = _tau(tau, "dmp_forcing_target: tau")
    _check_config(config, "dmp_forcing_target: config")
    return _forcing_target(t, y, arrays[0], arrays[1], g=g, tau=tau, config=config, where="dmp_forcing_target")


def _forcing_target(t, y, yd, ydd, *, g, tau, config, where):
    tau = np.float64(tau)  # overflows to inf (then reported) instead of raising OverflowError
    with np.errstate(over="ignore", invalid="ignore"):
        f = tau ** 2 * ydd - config.alpha_z * (config.beta_z * (g - y) - tau * yd)
    if not np.all(np.isfinite(f)):
        raise ValueError(f"{where}: the forcing target overflows (max |y| = {np.max(np.abs(y)):.3g}, "
                         f"max |ydd| = {np.max(np.abs(ydd)):.3g}, tau = {tau:.3g} s): rescale the data")
    return f


def solve_weights(X: np.ndarray, F: np.ndarray, *, ridge: float = 0.0) -> np.ndarray:
    """Least-squares weights W minimizing ||X W - F||^2 + ridge ||W||^2 (SVD-based lstsq).

    X (n, N), F (n, dof), finite reals; returns W (N, dof).
    """
    check_ridge(ridge)
    X = check_array(X, "solve_weights: X", ndim=2)
    F = check_array(F, "solve_weights: F", ndim=2)
    if F.shape[0] != X.shape[0] or min(X.shape) == 0 or F.shape[1] == 0:
        raise ValueError(f"solve_weights: X (n, N) and F (n, dof) must be non-empty with equal rows, "
                         f"got {X.shape} and {F.shape}")
    if ridge > 0:
        n_basis = X.shape[1]
        X = np.vstack([X, np.sqrt(ridge) * np.eye(n_basis)])
        F = np.vstack([F, np.zeros((n_basis, F.shape[1]))])
    with np.errstate(over="ignore", invalid="ignore"):  # reported below
        w, *_ = scipy.linalg.lstsq(X, F, lapack_driver="gelsd", check_finite=False)
    if not np.all(np.isfinite(w)):
        raise ValueError(f"solve_weights: the least-squares weights are not finite (the data overflow: max |F| = "
                         f"{np.max(np.abs(F)):.3g}); rescale the data")
    return w


def _as_dof_vector(value, dof, name):
    value = np.atleast_1d(check_array(value, name, finite=False))
    if value.shape != (dof,):
        raise ValueError(f"{name} must have shape ({dof},), got {value.shape}")
    if not np.all(np.isfinite(value)):
        i = int(np.argmax(~np.isfinite(value)))
        raise ValueError(f"{name}[{i}] is not finite ({value[i]}); {name} = {value}")
    return value
