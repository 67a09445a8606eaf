"""Private argument checks shared by the modules of drake_dmp (not public API).

Every module that validates user input uses these, so that one kind of mistake gets one kind
of message: the predicates (``is_integer``, ``is_real``, ``positive_finite``, ``is_zero``)
answer True/False for any object (never raise), and the ``check_*`` functions return the
cleaned value or raise ``ValueError``/``TypeError`` naming the argument (``where``).

Rules: bool and str are never numbers; complex values are rejected, never truncated to their
real part; a vector has exactly the expected shape (a (3, 3) array is not flattened into 9
numbers); every entry is finite.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = [
    "check_array",
    "check_bool",
    "check_callable",
    "check_choice",
    "check_data_scale",
    "check_fields",
    "check_finite",
    "check_integer",
    "check_n_basis",
    "check_non_negative",
    "check_positive",
    "check_real",
    "check_restarts",
    "check_ridge",
    "check_samples",
    "check_vector",
    "is_integer",
    "is_real",
    "is_zero",
    "positive_finite",
    "query_array",
]


def is_integer(value) -> bool:
    """True for an int, a numpy integer or an integral finite float (not for bool, str, None)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        return False
    if isinstance(value, int):  # also beyond int64, where np.isfinite raises
        return True
    return bool(np.isfinite(value)) and int(value) == value


def is_real(value) -> bool:
    """True for a real number (Python or numpy scalar, or a 0-d numeric array); not bool or str."""
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, np.ndarray):
        return value.shape == () and value.dtype.kind in "fiu"
    return isinstance(value, numbers.Real)


def positive_finite(value) -> bool:
    """True for a finite real number > 0 (False for anything else, including non-numbers)."""
    return is_real(value) and bool(np.isfinite(value)) and value > 0


def is_zero(value) -> bool:
    """True for a real number equal to 0."""
    return is_real(value) and value == 0


def check_positive(value, where: str) -> float:
    """``value`` as a float if it is a finite real number > 0, else ValueError naming ``where``."""
    if not positive_finite(value):
        raise ValueError(f"{where} must be a finite number > 0, got {value!r}")
    return float(value)


def check_non_negative(value, where: str) -> float:
    """``value`` as a float if it is a finite real number >= 0, else ValueError naming ``where``."""
    if not (is_real(value) and math.isfinite(value) and value >= 0):
        raise ValueError(f"{where} must be a finite number >= 0, got {value!r}")
    return float(value)


def check_vector(value, n: int | None, where: str) -> np.ndarray:
    """``value`` as a float array of shape (n,) (any length when ``n`` is None) with finite,
    real entries; else ValueError naming ``where``. Bools, strings and complex numbers are
    rejected, and so is any other shape (nothing is flattened)."""
    try:
        array = np.asarray(value)
    except Exception:  # noqa: BLE001 - ragged sequences and odd objects
        raise ValueError(f"{where} must be {_numbers(n)}, got {value!r}") from None
    if array.dtype.kind not in "fiu":
        raise ValueError(f"{where} must be {_numbers(n)} (real numbers, not {array.dtype.kind!r}-kind "
                         f"{array.dtype}), got {value!r}")
    if array.ndim != 1 or (n is not None and array.shape[0] != n):
        raise ValueError(f"{where} must be {_numbers(n)}, got shape {array.shape}")
    array = array.astype(float)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{where} must be {_numbers(n)}, got a non-finite entry in {value!r}")
    return array


def check_fields(config, *, vectors: dict | None = None, positive=(), non_negative=(),
                 at_least: dict | None = None) -> None:
    """The field checks of a config's ``validate()``, written once; each error names
    ``<type>.<field>``. ``vectors`` maps fields to their length (:func:`check_vector`);
    ``positive`` / ``non_negative`` name scalar fields (:func:`check_positive` /
    :func:`check_non_negative`); ``at_least`` maps integer fields to their minimum."""
    kind = type(config).__name__
    for name, n in (vectors or {}).items():
        check_vector(getattr(config, name), n, f"{kind}.{name}")
    for name in positive:
        check_positive(getattr(config, name), f"{kind}.{name}")
    for name in non_negative:
        check_non_negative(getattr(config, name), f"{kind}.{name}")
    for name, minimum in (at_least or {}).items():
        value = getattr(config, name)
        if not (is_integer(value) and value >= minimum):
            raise ValueError(f"{kind}.{name} must be an integer >= {minimum}, got {value!r}")


def check_real(value, where: str) -> float:
    """``value`` as a float if it is a finite real number (a Python or numpy scalar or a 0-d
    array; not bool, str, complex or a longer array), else ValueError naming ``where``."""
    if not (is_real(value) and math.isfinite(value)):
        raise ValueError(f"{where} must be a finite real number, got {_show(value)}")
    return float(value)


def check_integer(value, where: str, *, minimum: int | None = None) -> int:
    """``value`` as an int if it is an integer (an integral float too, not bool or str) and
    >= ``minimum``, else ValueError naming ``where``."""
    if not is_integer(value) or (minimum is not None and value < minimum):
        bound = "" if minimum is None else f" >= {minimum}"
        raise ValueError(f"{where} must be an integer{bound}, got {_show(value)}")
    return int(value)


def check_bool(value, where: str) -> bool:
    """``value`` if it is True or False (a numpy bool too), else TypeError naming ``where``."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{where} must be True or False, got {_show(value)}")
    return bool(value)


def check_choice(value, choices, where: str) -> str:
    """``value`` if it is one of the strings ``choices``, else ValueError naming ``where``."""
    if not (isinstance(value, str) and value in choices):
        raise ValueError(f"{where} must be one of {tuple(choices)}, got {_show(value)}")
    return value


def check_callable(value, where: str, *, optional: bool = True):
    """``value`` if it is callable (or None when ``optional``), else TypeError naming ``where``."""
    if not (callable(value) or (optional and value is None)):
        raise TypeError(f"{where} must be a function{' or None' if optional else ''}, got {_show(value)}")
    return value


def check_array(value, where: str, *, ndim: int | None = None, shape: tuple | None = None,
                finite: bool = True, hint: str = "") -> np.ndarray:
    """``value`` as a new float array, checked for a real dtype (not bool, str, complex or
    object), the number of dimensions ``ndim`` and the ``shape`` (None entries match any
    length), and (``finite``) finite entries; else ValueError naming ``where`` (and the first
    bad index). Nothing is flattened or reshaped. ``hint`` is appended to a shape error."""
    try:
        array = np.asarray(value)
    except Exception:  # noqa: BLE001 - ragged sequences and odd objects
        raise ValueError(f"{where} must be an array of real numbers, got {_show(value)}") from None
    if array.dtype.kind not in "fiu":
        raise ValueError(f"{where} must hold real numbers, got dtype {array.dtype} ({_show(value)})")
    if ndim is not None and array.ndim != ndim:
        raise ValueError(f"{where} must be {_dims(ndim)}, got shape {array.shape}{hint}")
    if shape is not None and (array.ndim != len(shape) or any(
            want is not None and got != want for got, want in zip(array.shape, shape))):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ValueError(f"{where} must have shape {want}, got {array.shape}{hint}")
    array = np.array(array, dtype=float)
    if finite:
        check_finite(array, where)
    return array


def check_finite(array: np.ndarray, where: str) -> None:
    """ValueError naming ``where``, the first non-finite index and its value, if any entry of the
    float array ``array`` is NaN or infinite (e.g. "y[4, 2] is not finite (nan)")."""
    ok = np.isfinite(array)
    if not ok.all():
        index = tuple(int(i) for i in np.argwhere(~ok)[0])
        raise ValueError(f"{where}{list(index) if index else ''} is not finite ({array[index]})")


TINY = np.finfo(np.float64).tiny
"""The smallest normal float64."""


MAX_RESTARTS = 1000
"""The most optimizer restarts a fit accepts (each is a full L-BFGS-B run)."""


def check_restarts(n_restarts, where: str) -> int:
    """The number of optimizer restarts: an integer in [0, MAX_RESTARTS], else ValueError."""
    n_restarts = check_integer(n_restarts, where, minimum=0)
    if n_restarts > MAX_RESTARTS:
        raise ValueError(f"{where} = {n_restarts} is too many (at most {MAX_RESTARTS} restarts)")
    return n_restarts


def check_data_scale(A: np.ndarray, name: str, column_names=None) -> None:
    """ValueError naming the column if a column of the finite data ``A`` (n, k) has a scale the
    GPR cannot represent: its mean, or the square of its range (which bounds the variance and
    the squared distances), overflows, or the square of a non-zero range underflows (below the
    smallest normal number, where the variances and distances lose their precision). So a
    column's range must be 0 or within about 1.5e-154 .. 1.3e154."""
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        mean = A.mean(axis=0)
        spread = np.max(A, axis=0) - np.min(A, axis=0)
        squared = spread * spread
        too_large = ~(np.isfinite(mean) & np.isfinite(squared))
        too_small = (spread > 0.0) & (squared < TINY)
    for bad, what in ((too_large, "too large to standardize: its mean or squared range overflows"),
                      (too_small, "too small to standardize: its squared range underflows")):
        if bad.any():
            j = int(np.argmax(bad))
            label = f"{name}[:, {j}]" + (f" ({column_names[j]})" if column_names is not None else "")
            raise ValueError(
                f"{label} is {what.split(':')[0]}: it spans {np.min(A[:, j]):.3g} .. {np.max(A[:, j]):.3g} "
                f"and {what.split(': ')[1]} (a range must be 0 or within about 1.5e-154 .. 1.3e154); rescale "
                "the data (e.g. change its units)")


def query_array(q) -> np.ndarray:
    """A query as a float64 array; ValueError for entries that are not real numbers (complex
    values are rejected, never truncated to their real part; bool and str are not numbers)."""
    if type(q) is not np.ndarray:
        try:
            q = np.asarray(q)
        except Exception:  # noqa: BLE001 - ragged sequences and odd objects
            raise ValueError(f"query must be an array of real numbers, got {q!r}") from None
    if q.dtype != np.float64:
        if q.dtype.kind not in "iuf":
            raise ValueError(f"query must hold real numbers, got dtype {q.dtype}")
        q = q.astype(np.float64)
    return q


MAX_BASIS = 100_000
"""The largest number of basis functions :func:`check_n_basis` accepts (a guard against an
n_basis like 1e300, which is an integral float but no usable size)."""


def check_n_basis(n_basis, where: str = "n_basis") -> int:
    """The number of DMP basis functions N as an int (an integer in [2, MAX_BASIS]), else
    ValueError "<where> must be an integer >= 2, got ..." (used by dmp, mpg, rtg, loo)."""
    if not is_integer(n_basis) or n_basis < 2:
        raise ValueError(f"{where} must be an integer >= 2, got {_show(n_basis)}")
    if n_basis > MAX_BASIS:
        raise ValueError(f"{where} = {_show(n_basis)} is too large (at most {MAX_BASIS} basis functions)")
    return int(n_basis)


def check_ridge(ridge) -> float:
    """A ridge (Tikhonov) factor: finite and >= 0, else ValueError."""
    if not (positive_finite(ridge) or is_zero(ridge)):
        raise ValueError(f"ridge must be finite and >= 0, got {ridge!r}")
    return float(ridge)


def check_samples(t, y, yd=None, ydd=None):
    """Validate one demonstration: times ``t`` (n,), positions ``y`` (n, dof) or (n,) for one
    DOF, optional ``yd``, ``ydd`` of the shape of y. Returns float arrays (t shifted to start
    at 0, y, yd, ydd 2-D). ValueError names the field, the index of a non-finite entry and,
    for a y of shape (dof, n), says to transpose it. Used by dmp, database, rtg and loo."""
    t = check_array(t, "t", finite=False)
    y = check_array(y, "y", finite=False)
    if t.ndim != 1:
        raise ValueError(f"t must be 1-D (n samples), got shape {t.shape}")
    if y.ndim == 1:
        y = y[:, None]
    if y.ndim != 2:
        raise ValueError(f"y must have shape (n, dof), got shape {y.shape}")
    if y.shape[0] != t.shape[0]:
        hint = ""
        if y.shape[1] == t.shape[0]:
            hint = (f"; y looks transposed (dof x n = {y.shape}): pass y.T, of shape "
                    f"(n, dof) = {y.shape[::-1]}")
        raise ValueError(f"y has {y.shape[0]} samples but t has {t.shape[0]}{hint}")
    if t.shape[0] < 3:
        raise ValueError(f"a demonstration needs at least 3 samples, got {t.shape[0]}")
    if y.shape[1] < 1:
        raise ValueError("y must have at least one DOF column")
    out = []
    for name, arr in (("yd", yd), ("ydd", ydd)):
        if arr is not None:
            arr = check_array(arr, name, finite=False)
            if arr.ndim == 1:
                arr = arr[:, None]
            if arr.shape != y.shape:
                hint = "; it looks transposed: pass its .T" if arr.shape == y.shape[::-1] else ""
                raise ValueError(f"{name} must have the shape of y {y.shape}, got {arr.shape}{hint}")
        out.append(arr)
    for name, arr in (("t", t), ("y", y), ("yd", out[0]), ("ydd", out[1])):
        if arr is not None:
            check_finite(arr, name)
    steps = np.diff(t)
    if np.any(steps <= 0):
        j = int(np.argmax(steps <= 0))
        raise ValueError(f"times must be strictly increasing: t[{j + 1}] = {t[j + 1]} <= t[{j}] = {t[j]}")
    return t - t[0], y, out[0], out[1]


def _show(value) -> str:
    """A short repr for messages (a huge list or array is not printed whole)."""
    if isinstance(value, np.ndarray) and value.size > 6:
        return f"an array of shape {value.shape}, dtype {value.dtype}"
    if isinstance(value, (list, tuple)) and len(value) > 6:
        return f"a {type(value).__name__} of {len(value)} items"
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _dims(ndim: int) -> str:
    return {0: "a scalar", 1: "1-D", 2: "2-D"}.get(ndim, f"{ndim}-D")


def _numbers(n: int | None) -> str:
    return "a vector of finite numbers" if n is None else f"{n} finite numbers"
