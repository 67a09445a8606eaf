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
    "check_non_negative",
    "check_positive",
    "check_vector",
    "is_integer",
    "is_real",
    "is_zero",
    "positive_finite",
]


def is_integer(value) -> bool:
    """True for an int, a numpy integer or an integral finite float (not for bool, str, None)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        return False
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


def _numbers(n: int | None) -> str:
    return "a vector of finite numbers" if n is None else f"{n} finite numbers"
