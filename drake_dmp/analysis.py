"""Logs as named signals, and the analysis of simulated runs (tracking, switching, settling).

A Drake ``VectorLogSink`` (``LogVectorOutput``) logs a vector port as a (k, n) array of numbers
without names. :func:`named_signals` turns it into a :class:`NamedSignals`: sample times
``t`` (n,) and one array (n,) per named signal, sliced by time with :meth:`NamedSignals.between`,
saved to (and loaded from) a versioned npz file::

    from drake_dmp.analysis import NamedSignals, named_signals, settling_time, switch_times, tracking_error

    q_log = LogVectorOutput(plant.get_state_output_port(), builder, publish_period=0.001)
    ...
    simulator.AdvanceTo(3.0)
    joints = [f"iiwa_joint_{i}" for i in range(1, 8)]
    q = named_signals(q_log, simulator.get_context(), joints + [f"{j}_velocity" for j in joints])
    q.t, q["iiwa_joint_1"], q.signals["iiwa_joint_1"], q.names
    reach = q.between(0.5, 2.0)            # the samples with 0.5 <= t <= 2.0
    q.save("run.npz"); NamedSignals.load("run.npz")

The analysis functions take plain arrays (samples along the first axis) or NamedSignals:

* :func:`tracking_error` (actual, desired) -> the largest |error| and its RMS per signal;
* :func:`switch_times` (t, mode) -> [(t, from, to), ...], one per change of a mode log;
* :func:`settling_time` (t, x, target, tolerance=...) -> the time from which x stays within
  ``tolerance`` of the target.

They are pure numpy (no Drake needed) and reject NaN or inf samples with an error naming the
index: a NaN would otherwise give a NaN error, or a spurious switch.

Numbers of logged runs and paths (pure numpy too; the units are the inputs'):

* :func:`summary_statistics` (values) -> n, mean, median, 90th percentile, min, max of the finite ones;
* :func:`point_force_from_torques` (J, tau) -> the least-squares force at a point that explains
  joint torques (J^T f = tau);
* :func:`limit_ratio` (values, limits) -> |value| / limit per signal (joint speed or effort);
* :func:`largest_excursion` (p, flag) -> how far a point moves from where each span of ``flag`` began;
* :func:`cylinder_signed_distance` (p, center, radius, height) -> distance of points to a vertical cylinder;
* :func:`mean_nearest_distance` (points, reference) -> mean distance to the nearest reference point;
* :func:`resample_by_arc_length`, :func:`path_distance`: paths compared at equal arc-length fractions;
* :func:`frame_indices` (t, period) -> the first logged sample after each periodic event (camera frame);
* :func:`steps_at_events` (t, x, period) -> the largest per-sample step of a signal at the periodic events
  (camera frames) and between them: a command that jumps when a new estimate arrives shows there;
* :class:`MethodTimer` times every call of one method of one object (instrumentation outside a
  system's Context), :func:`call_times_ns` a function called on many inputs in a tight loop; :func:`pack_ragged` / :func:`unpack_ragged` store arrays of different lengths
  in a log group.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from drake_dmp._io import FormatError, atomic_save_npz, checked_array, load_npz
from drake_dmp._validate import check_array, check_non_negative, check_positive, check_real

__all__ = ["NamedSignals", "TrackingError", "named_signals", "settling_time", "switch_times",
           "tracking_error", "summary_statistics", "point_force_from_torques", "limit_ratio", "largest_excursion",
           "cylinder_signed_distance", "mean_nearest_distance", "resample_by_arc_length", "path_distance",
           "frame_indices", "steps_at_events", "MethodTimer", "call_times_ns", "pack_ragged", "unpack_ragged"]

FORMAT_NAME = "drake_dmp.named_signals"
FORMAT_VERSION = 1


def _check_names(names, k: int | None, where: str) -> tuple[str, ...]:
    """``names`` as a tuple of distinct non-empty strings (k of them if ``k`` is given)."""
    if isinstance(names, str) or not isinstance(names, Sequence):
        raise TypeError(f"{where}: names must be a sequence of strings (one per signal), got "
                        f"{type(names).__name__}" + (f" {names!r}" if isinstance(names, str) else ""))
    names = tuple(names)
    for i, name in enumerate(names):
        if not isinstance(name, str) or not name:
            raise TypeError(f"{where}: names[{i}] must be a non-empty string, got {name!r}")
    if k is not None and len(names) != k:
        raise ValueError(f"{where}: {len(names)} names for {k} signals; give one name per signal")
    seen = {}
    for i, name in enumerate(names):
        if name in seen:
            raise ValueError(f"{where}: duplicate name {name!r} (names[{seen[name]}] and names[{i}])")
        seen[name] = i
    return names


class _Signals(Mapping):
    """Read-only mapping name -> (n,) array whose KeyError names the signals there are."""

    def __init__(self, data: np.ndarray, names: tuple[str, ...]):
        self._data = data
        self._index = {name: i for i, name in enumerate(names)}

    def __getitem__(self, name):
        try:
            i = self._index[name]
        except (KeyError, TypeError):
            known = ", ".join(self._index)
            raise KeyError(f"no signal named {name!r}; the signals are: {known}") from None
        return self._data[:, i]

    def __iter__(self):
        return iter(self._index)

    def __len__(self):
        return len(self._index)


class NamedSignals:
    """Sample times ``t`` (n,) and k named signals sampled at them (``data`` (n, k)).

    ``signals[name]`` or ``self[name]`` is the signal (n,); ``names`` their order in ``data``;
    :meth:`between` slices by time, :meth:`select` by name, :meth:`join` puts signals sampled
    at the same times side by side; :meth:`save` / :meth:`load` use a versioned npz file. The
    arrays are read-only copies (a NamedSignals never changes). Times must be finite and
    non-decreasing; the signals may hold NaN (e.g. a sampled plan before its first sample).
    """

    def __init__(self, t, data, names):
        t = check_array(t, "NamedSignals: t", ndim=1)
        data = check_array(data, "NamedSignals: data", ndim=2, finite=False,
                           hint=" (samples along the first axis: (n, k))")
        if data.shape[0] != t.size:
            raise ValueError(f"NamedSignals: data has {data.shape[0]} samples (rows) but t has {t.size}")
        decreasing = np.flatnonzero(np.diff(t) < 0)
        if decreasing.size:
            i = int(decreasing[0])
            raise ValueError(f"NamedSignals: times must be non-decreasing: t[{i + 1}] = {t[i + 1]:g} < "
                             f"t[{i}] = {t[i]:g}")
        self._names = _check_names(names, data.shape[1], "NamedSignals")
        t.flags.writeable = False
        data.flags.writeable = False
        self._t, self._data = t, data
        self._signals = _Signals(data, self._names)

    # ------------------------------------------------------------------ access

    @property
    def t(self) -> np.ndarray:
        """Sample times (n,), s."""
        return self._t

    @property
    def data(self) -> np.ndarray:
        """All signals (n, k), one column per name."""
        return self._data

    @property
    def names(self) -> tuple[str, ...]:
        return self._names

    @property
    def signals(self) -> Mapping:
        """Read-only mapping name -> signal (n,)."""
        return self._signals

    @property
    def num_samples(self) -> int:
        return int(self._t.size)

    def __getitem__(self, name) -> np.ndarray:
        return self._signals[name]

    def __contains__(self, name) -> bool:
        return name in self._signals

    def __repr__(self) -> str:
        span = f"t in [{self._t[0]:g}, {self._t[-1]:g}] s" if self._t.size else "no samples"
        names = ", ".join(self._names[:6]) + (", ..." if len(self._names) > 6 else "")
        return f"NamedSignals({self.num_samples} samples, {span}; {len(self._names)} signals: {names})"

    def __eq__(self, other) -> bool:
        if not isinstance(other, NamedSignals):
            return NotImplemented
        return (self._names == other._names and np.array_equal(self._t, other._t)
                and np.array_equal(self._data, other._data, equal_nan=True))

    __hash__ = None

    # ------------------------------------------------------------------ slicing and combining

    def between(self, t0: float, t1: float) -> NamedSignals:
        """The samples with ``t0 <= t <= t1``; ValueError if there are none (naming the span)."""
        t0 = check_real(t0, "NamedSignals.between: t0")
        t1 = check_real(t1, "NamedSignals.between: t1")
        if t1 < t0:
            raise ValueError(f"NamedSignals.between: t1 = {t1:g} is before t0 = {t0:g}")
        keep = (self._t >= t0) & (self._t <= t1)
        if not keep.any():
            span = f"[{self._t[0]:g}, {self._t[-1]:g}] s" if self._t.size else "empty"
            raise ValueError(f"NamedSignals.between: no sample in [{t0:g}, {t1:g}] s; the log spans {span}")
        return NamedSignals(self._t[keep], self._data[keep], self._names)

    def select(self, names) -> NamedSignals:
        """The signals ``names`` (in that order), at the same times."""
        names = _check_names(names, None, "NamedSignals.select")
        columns = [self._column(name) for name in names]
        return NamedSignals(self._t, self._data[:, columns], names)

    def _column(self, name) -> int:
        self._signals[name]  # KeyError naming the signals there are
        return self._names.index(name)

    @staticmethod
    def join(*parts: NamedSignals) -> NamedSignals:
        """The signals of ``parts`` side by side; they must be sampled at the same times and
        have distinct names (e.g. two loggers with the same ``publish_period``)."""
        if not parts or not all(isinstance(p, NamedSignals) for p in parts):
            raise TypeError("NamedSignals.join: give one or more NamedSignals")
        first = parts[0]
        for i, part in enumerate(parts[1:], start=1):
            if part._t.shape != first._t.shape or not np.array_equal(part._t, first._t):
                raise ValueError(f"NamedSignals.join: parts[{i}] is sampled at other times than parts[0] "
                                 f"({part.num_samples} vs {first.num_samples} samples); log them with the "
                                 "same publish_period")
        names = [name for part in parts for name in part._names]
        _check_names(names, None, "NamedSignals.join")
        return NamedSignals(first._t, np.hstack([p._data for p in parts]), names)

    # ------------------------------------------------------------------ files

    def save(self, path) -> Path:
        """Writes ``path`` (npz: t, data, names; format 'drake_dmp.named_signals' version 1)
        atomically; returns the path."""
        return atomic_save_npz(path, {"t": self._t, "data": self._data, "names": np.array(self._names, dtype=str)},
                               format_name=FORMAT_NAME, version=FORMAT_VERSION)

    @classmethod
    def load(cls, path) -> NamedSignals:
        """Reads a file written by :meth:`save`; FormatError naming the file if it is not one."""
        arrays, _ = load_npz(path, format_name=FORMAT_NAME, supported_versions={FORMAT_VERSION})
        t = checked_array(arrays, "t", kind="real", ndim=1, where=str(path))
        data = checked_array(arrays, "data", kind="real", ndim=2, where=str(path))
        names = checked_array(arrays, "names", kind="str", ndim=1, where=str(path))
        try:
            return cls(t, data, [str(n) for n in names])
        except (ValueError, TypeError) as err:
            raise FormatError(f"{path}: {err}") from None


def named_signals(logger, context, names) -> NamedSignals:
    """The log of ``logger`` in ``context`` with a name for each of its signals.

    Args:
        logger: a ``VectorLogSink`` (what ``LogVectorOutput`` returns), or a ``VectorLog``
            (then ``context`` must be None).
        context: the context to find the log in (``simulator.get_context()``, the root
            context, or the logger's own).
        names: one distinct string per logged signal, in the order of the logged port.

    Raises ValueError for a wrong number of names or a duplicate name, TypeError for a
    non-string name or an object that is no logger.
    """
    if hasattr(logger, "FindLog"):
        if context is None:
            raise TypeError("named_signals: a VectorLogSink needs the context to find its log in "
                            "(e.g. simulator.get_context())")
        log = logger.FindLog(context)
        who = f"logger '{logger.get_name()}'"
    elif hasattr(logger, "sample_times") and hasattr(logger, "data"):
        if context is not None:
            raise TypeError("named_signals: a VectorLog is already a log; pass context=None")
        log, who = logger, "the log"
    else:
        raise TypeError(f"named_signals: logger must be a VectorLogSink (LogVectorOutput) or a VectorLog, "
                        f"got {type(logger).__name__}")
    data = np.array(log.data(), dtype=float)  # (k, n)
    names = _check_names(names, data.shape[0], f"named_signals ({who}, {data.shape[0]} signals)")
    return NamedSignals(np.array(log.sample_times(), dtype=float), data.T, names)


# ---------------------------------------------------------------------- analysis


@dataclasses.dataclass(frozen=True)
class TrackingError:
    """Per signal: ``max`` = max |actual - desired| and ``rms`` = sqrt(mean((actual - desired)^2))
    over the samples (arrays (k,), in the signals' units); ``names`` if the input was named."""

    max: np.ndarray
    rms: np.ndarray
    names: tuple[str, ...] | None = None

    def as_dict(self) -> dict:
        """{name: {"max": float, "rms": float}} (names "0", "1", ... for unnamed signals)."""
        names = self.names or tuple(str(i) for i in range(self.max.size))
        return {name: {"max": float(m), "rms": float(r)} for name, m, r in zip(names, self.max, self.rms)}


def _samples(value, where: str) -> tuple[np.ndarray, NamedSignals | None]:
    """A (n, k) float array of finite samples from an array (n,) / (n, k) or a NamedSignals."""
    if isinstance(value, NamedSignals):
        array = value.data
        check_array(array, where)
        return array, value
    array = check_array(value, where, hint=" (samples along the first axis)")
    if array.ndim == 1:
        array = array[:, None]
    elif array.ndim != 2:
        raise ValueError(f"{where} must be (n,) or (n, k) with the samples along the first axis, "
                         f"got shape {array.shape}")
    return array, None


def tracking_error(actual, desired) -> TrackingError:
    """The largest |actual - desired| and its RMS, per signal, over the samples.

    ``actual`` and ``desired``: arrays (n,) or (n, k), samples along the first axis (a Drake
    ``VectorLog.data()`` is (k, n): pass its ``.T``), or NamedSignals (sampled at the same
    times; the names come from ``actual``). The same as the experiments' joint tracking
    numbers, e.g. ``joint_max_abs_error_rad`` / ``joint_rms_error_rad`` of the Drake run.
    """
    a, named_a = _samples(actual, "tracking_error: actual")
    d, named_d = _samples(desired, "tracking_error: desired")
    if a.shape != d.shape:
        raise ValueError(f"tracking_error: actual has shape {a.shape} and desired {d.shape}; they must "
                         "match (samples along the first axis)")
    if a.shape[0] == 0:
        raise ValueError("tracking_error: no samples")
    if named_a is not None and named_d is not None and not np.array_equal(named_a.t, named_d.t):
        raise ValueError("tracking_error: actual and desired are sampled at different times")
    e = a - d
    names = named_a.names if named_a is not None else (named_d.names if named_d is not None else None)
    return TrackingError(max=np.abs(e).max(axis=0), rms=np.sqrt(np.mean(e ** 2, axis=0)), names=names)


def _times(t, n: int | None, where: str) -> np.ndarray:
    t = check_array(t, f"{where}: t", ndim=1)
    if n is not None and t.size != n:
        raise ValueError(f"{where}: t has {t.size} samples but the signal has {n}")
    decreasing = np.flatnonzero(np.diff(t) < 0)
    if decreasing.size:
        i = int(decreasing[0])
        raise ValueError(f"{where}: times must be non-decreasing: t[{i + 1}] = {t[i + 1]:g} < t[{i}] = {t[i]:g}")
    return t


def switch_times(t, mode) -> list[tuple[float, float, float]]:
    """The changes of a mode log: [(t_i, mode[i - 1], mode[i]), ...] for every sample i whose
    value differs from the previous one (t_i is the first sample with the new value).

    ``mode`` (n,) is e.g. ``StiffnessSwitcher``'s mode log (``log.data()[0]``); its values are
    returned as floats (an IntEnum compares equal to them). A NaN or inf sample is an error
    (it would count as two switches).
    """
    mode = check_array(mode, "switch_times: mode", ndim=1,
                       hint=" (one mode sample per time; for a VectorLog pass log.data()[0])")
    t = _times(t, mode.size, "switch_times")
    changes = np.flatnonzero(np.diff(mode) != 0.0) + 1
    return [(float(t[i]), float(mode[i - 1]), float(mode[i])) for i in changes]


def settling_time(t, x, target, *, tolerance: float) -> float | None:
    """The first sample time from which |x - target| <= ``tolerance`` at every later sample.

    Args:
        t: sample times (n,), non-decreasing.
        x: the signal (n,), or (n, k) for a vector (then |.| is the Euclidean norm per sample).
        target: a number (x (n,)), a vector (k,) (x (n, k)), or a moving target sampled like
            x ((n,) or (n, k)).
        tolerance: >= 0, in x's units.

    Returns t[0] if x is within the tolerance throughout, None if the last sample is outside
    (x does not settle within the log). The experiments' ``time_within_1cm_s`` is this time of
    the hand's distance to the object's path with a 1 cm tolerance (they report t[-1], not
    None, when the last sample is outside).
    """
    x = check_array(x, "settling_time: x", hint=" (samples along the first axis)")
    if x.ndim not in (1, 2):
        raise ValueError(f"settling_time: x must be (n,) or (n, k), got shape {x.shape}")
    t = _times(t, x.shape[0], "settling_time")
    if t.size == 0:
        raise ValueError("settling_time: no samples")
    tolerance = check_non_negative(tolerance, "settling_time: tolerance")
    target = check_array(target, "settling_time: target")
    fits = (target.ndim == 0 or target.shape == x.shape
            or (x.ndim == 2 and target.shape == (x.shape[1],)))
    if not fits:
        expected = "a number or (n,)" if x.ndim == 1 else f"({x.shape[1]},) or {x.shape}"
        raise ValueError(f"settling_time: target must be {expected} for x of shape {x.shape}, "
                         f"got shape {target.shape}")
    error = x - target
    distance = np.abs(error) if x.ndim == 1 else np.linalg.norm(error, axis=1)
    outside = np.flatnonzero(distance > tolerance)
    if not outside.size:
        return float(t[0])
    last = int(outside[-1])
    if last == t.size - 1:
        return None
    return float(t[last + 1])


# ---------------------------------------------------------------------- numbers of runs and paths


def summary_statistics(values, *, scale: float = 1.0) -> dict:
    """{"n", "mean", "median", "p90", "min", "max"} of ``scale`` x the finite ``values`` (None,
    NaN and inf are left out; ``n`` counts the rest; all NaN when none is left), in the units of
    the values times ``scale`` (e.g. ``scale=1e3`` for m -> mm)."""
    scale = check_real(scale, "summary_statistics: scale")
    v = scale * np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0, **dict.fromkeys(("mean", "median", "p90", "min", "max"), float("nan"))}
    return {"n": int(v.size), "mean": float(v.mean()), "median": float(np.median(v)),
            "p90": float(np.percentile(v, 90)), "min": float(v.min()), "max": float(v.max())}


def point_force_from_torques(jacobians, tau) -> np.ndarray:
    """The force f_W (n, 3) at a point of the robot that explains joint torques: per sample the
    least-squares (minimum-norm) solution of J^T f = tau (``numpy.linalg.lstsq``).

    Args:
        jacobians: the point's translational Jacobians dp_W/dq (n, 3, nv), m/rad (or m/m).
        tau: joint torques (n, nv), N m (e.g. an observer's estimated external torques).

    Returns f_W in N. A push at that point is recovered exactly when J has full row rank; torques
    from elsewhere give the force at the point that would cause them best.
    """
    J = check_array(jacobians, "point_force_from_torques: jacobians", ndim=3)
    tau = check_array(tau, "point_force_from_torques: tau", ndim=2)
    if J.shape[1] != 3 or tau.shape != (J.shape[0], J.shape[2]):
        raise ValueError(f"point_force_from_torques: jacobians must be (n, 3, nv) and tau (n, nv), got "
                         f"{J.shape} and {tau.shape}")
    return np.array([np.linalg.lstsq(Ji.T, ti, rcond=None)[0] for Ji, ti in zip(J, tau)]).reshape(-1, 3)


def limit_ratio(values, limits) -> np.ndarray:
    """|values| / limits (n, k): each signal's magnitude as a fraction of its limit (e.g. joint
    speeds over the velocity limits, torques over the effort limits); ``values`` (n, k) with the
    samples along the first axis, ``limits`` (k,) positive, in the values' units."""
    v = check_array(values, "limit_ratio: values", ndim=2, hint=" (samples along the first axis)")
    limits = check_array(limits, "limit_ratio: limits", ndim=1)
    if limits.size != v.shape[1] or np.any(limits <= 0):
        raise ValueError(f"limit_ratio: limits must be {v.shape[1]} positive numbers (one per signal), got {limits}")
    return np.abs(v) / limits


def largest_excursion(p, flag) -> float:
    """The largest distance (in p's units) a point gets from where it was at the first sample
    of a span where ``flag`` is true, over all such spans (0 if there is none): e.g. how far a
    push moves an arm while its controller is compliant. ``p`` (n, d), ``flag`` (n,) bool."""
    p = check_array(p, "largest_excursion: p", ndim=2, hint=" (samples along the first axis)")
    flag = np.asarray(flag, dtype=bool)
    if flag.shape != (p.shape[0],):
        raise ValueError(f"largest_excursion: flag must have one entry per sample ({p.shape[0]}), got {flag.shape}")
    starts = np.flatnonzero(flag & ~np.concatenate(([False], flag[:-1])))
    out = 0.0
    for k0 in starts:
        k1 = k0 + int(np.argmin(flag[k0:])) if not flag[k0:].all() else len(flag)
        out = max(out, float(np.max(np.linalg.norm(p[k0:k1] - p[k0], axis=1))))
    return out


def cylinder_signed_distance(p, *, center, radius: float, height: float) -> np.ndarray:
    """Signed distance (m, negative inside) of points ``p`` (n, 3) to a solid cylinder with a
    vertical (world z) axis through ``center`` (3,), of ``radius`` and ``height`` (m), centred
    at ``center``: exact outside (to the side, the rims or the caps), minus the depth inside."""
    d = check_array(p, "cylinder_signed_distance: p", ndim=2) - check_array(
        center, "cylinder_signed_distance: center", shape=(3,))
    radius = check_positive(radius, "cylinder_signed_distance: radius")
    height = check_positive(height, "cylinder_signed_distance: height")
    radial = np.hypot(d[:, 0], d[:, 1]) - radius
    axial = np.abs(d[:, 2]) - 0.5 * height
    outside = np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0))
    return outside + np.minimum(np.maximum(radial, axial), 0.0)


def mean_nearest_distance(points, reference) -> float:
    """The mean over ``points`` (n, d) of the distance to the nearest of the ``reference`` points
    (m, d) (a k-d tree), in their units; NaN if there are no points (e.g. how far a run's path
    stays from the demonstrated paths)."""
    points = np.asarray(points, dtype=float)
    return float(cKDTree(reference).query(points)[0].mean()) if len(points) else float("nan")


def resample_by_arc_length(path, *, n: int = 100) -> np.ndarray:
    """``n`` points (n, d) of the polyline ``path`` (m, d), evenly spaced in arc length (linear
    interpolation; the first and last are the path's ends; a path of zero length gives its first
    point n times)."""
    path = check_array(path, "resample_by_arc_length: path", ndim=2)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate(([0.0], np.cumsum(seg)))
    if s[-1] <= 0:
        return np.repeat(path[:1], n, axis=0)
    u = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(u, s, path[:, j]) for j in range(path.shape[1])])


def path_distance(a, b, *, n: int = 100) -> float:
    """The mean distance between two paths (m, d) and (k, d) at ``n`` equal fractions of their arc
    lengths (:func:`resample_by_arc_length`), in their units: 0 for the same curve sampled
    differently, whatever the speed along it."""
    return float(np.mean(np.linalg.norm(resample_by_arc_length(a, n=n) - resample_by_arc_length(b, n=n), axis=1)))


def frame_indices(t, period: float) -> np.ndarray:
    """For each periodic event k * ``period`` (k >= 0, s) within the sample times ``t`` (n,), the
    index of the first sample after it (clipped to the last). A Drake logger publishes at the end
    of a step, before the discrete updates at the same time: the sample at t = k * period still
    shows the state before event k (e.g. the camera frame k of NoisyVision), the next one after."""
    t = _times(t, None, "frame_indices")
    period = check_positive(period, "frame_indices: period")
    k = np.arange(int(np.floor(t[-1] / period - 1e-6)) + 1)
    return np.clip(np.searchsorted(t, k * period + 1e-7), 0, len(t) - 1)



def steps_at_events(t, x, period: float, *, window: int = 1) -> dict:
    """The steps of a sampled signal at periodic events (camera frames) and between them.

    ``x`` (n,) or (n, m) sampled at ``t`` (n,); the step into sample i is ``max_j |x[i, j] -
    x[i - 1, j]|``. "At the events": the steps into the samples within ``window`` of
    :func:`frame_indices` of every event k >= 1 (the event at t = 0 is the start, not a change;
    the window absorbs the rounding of k * period to the sample times). Returns, in the units
    of ``x`` per sample: ``max_at_events``, ``mean_at_events`` (the mean over the events of
    each event's largest step), ``max_between_events`` (the largest step elsewhere: what the
    signal changes by itself per sample) and ``events`` (how many). A continuous signal steps
    at an event no more than between them; one that jumps when a new estimate arrives does."""
    t = _times(t, None, "steps_at_events")
    x = check_array(x, "steps_at_events: x")
    x = x.reshape(len(x), -1) if x.ndim == 1 else x
    if x.ndim != 2 or len(x) != len(t):
        raise ValueError(f"steps_at_events: x must be (n,) or (n, m) with n = {len(t)} samples of t, got {x.shape}")
    if len(t) < 2:
        raise ValueError("steps_at_events: needs at least 2 samples")
    window = int(window)
    if window < 0:
        raise ValueError(f"steps_at_events: window must be >= 0, got {window}")
    step = np.abs(np.diff(x, axis=0)).max(axis=1)  # step[i - 1]: into sample i
    events = frame_indices(t, period)[1:]
    events = events[events >= 1]
    at = np.zeros(len(step), dtype=bool)
    per_event = []
    for i in events:
        lo, hi = max(i - 1 - window, 0), min(i - 1 + window, len(step) - 1)
        at[lo:hi + 1] = True
        per_event.append(step[lo:hi + 1].max())
    return {"max_at_events": float(step[at].max()) if at.any() else 0.0,
            "mean_at_events": float(np.mean(per_event)) if per_event else 0.0,
            "max_between_events": float(step[~at].max()) if (~at).any() else 0.0,
            "events": int(len(per_event))}

class MethodTimer:
    """Records the wall-clock time (``wall_ns``) and, with ``cpu``, the thread CPU time (``cpu_ns``)
    of every call of ``obj.<method>`` (ns, one entry per call, also when it raises) by replacing
    that attribute of this one instance with a timed wrapper; make it before the calls to time
    (e.g. before a simulator initializes the system). Keeps measurements of a run out of the
    system and its Context."""

    def __init__(self, obj, method: str, *, cpu: bool = False):
        inner = getattr(obj, method)
        if not callable(inner):
            raise TypeError(f"MethodTimer: {type(obj).__name__}.{method} is not callable")
        self.wall_ns, self.cpu_ns = [], [] if cpu else None

        def timed(*args, **kwargs):
            start, start_cpu = time.perf_counter_ns(), time.thread_time_ns() if cpu else 0
            try:
                return inner(*args, **kwargs)
            finally:
                self.wall_ns.append(time.perf_counter_ns() - start)
                if cpu:
                    self.cpu_ns.append(time.thread_time_ns() - start_cpu)

        setattr(obj, method, timed)


def call_times_ns(call, inputs, *, warmup: int = 0) -> np.ndarray:
    """Wall-clock time (ns, ``time.perf_counter_ns``) of ``call(x)`` for each x of ``inputs`` in a
    tight loop, after ``call`` on the first ``warmup`` inputs untimed (warm caches): the floor of
    a call's cost, e.g. of an MPG query."""
    for x in inputs[:warmup]:
        call(x)
    ns = np.empty(len(inputs))
    for i, x in enumerate(inputs):
        t0 = time.perf_counter_ns()
        call(x)
        ns[i] = time.perf_counter_ns() - t0
    return ns


def pack_ragged(arrays, *, width: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """(rows, offsets): the arrays (k_i, ...) concatenated along the first axis, and offsets
    (n + 1,) int64 with array i at rows[offsets[i]:offsets[i + 1]] (no arrays: rows (0, ``width``))."""
    offsets = np.concatenate(([0], np.cumsum([len(a) for a in arrays]))).astype(np.int64)
    return (np.concatenate(arrays) if len(arrays) else np.zeros((0, width))), offsets


def unpack_ragged(rows, offsets) -> list:
    """The arrays :func:`pack_ragged` packed: [rows[offsets[i]:offsets[i + 1]], ...]."""
    offsets = np.asarray(offsets, dtype=int)
    return [rows[a:b] for a, b in zip(offsets[:-1], offsets[1:])]
