"""The one rule for non-finite values on the input ports of drake_dmp's LeafSystems (private).

Every input port of every system either

* has a documented, safe behaviour for a non-finite value (a dropped camera frame, holding the
  last valid value), or
* is read through :func:`eval_finite`, which raises a ``RuntimeError`` naming the system, the
  port, the entry, the value and the simulated time.

So a NaN never hangs a simulation (an error-controlled integrator that shrinks its step
forever on a NaN derivative) and never comes out silently on an output.

:func:`eval_finite` costs one ``math.isfinite`` of the sum on the fast path (all finite); the
entries are checked one by one only when the sum is not finite (a non-finite entry, or finite
entries whose sum overflows, which then pass).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["NonFiniteInputError", "eval_finite", "first_non_finite", "non_finite_message"]


class NonFiniteInputError(RuntimeError):
    """A non-finite value on an input port whose system has no safe behaviour for it."""


def first_non_finite(value) -> int | None:
    """The index of the first non-finite entry of the 1-D array ``value``, or None."""
    if math.isfinite(float(np.sum(value))):
        return None
    bad = np.flatnonzero(~np.isfinite(value))
    return int(bad[0]) if bad.size else None


def non_finite_message(system, port, context, index: int, value) -> str:
    """The message of :class:`NonFiniteInputError`: system, port, entry, value and time."""
    name = system.get_name() or type(system).__name__
    return (f"{type(system).__name__} '{name}': input port '{port.get_name()}' entry {index} is "
            f"{value[index]} at t = {context.get_time():.6g} s; the port needs finite values")


def eval_finite(system, port, context) -> np.ndarray:
    """``port.Eval(context)`` of a vector input port, or :class:`NonFiniteInputError` when an
    entry is NaN or infinite."""
    value = port.Eval(context)
    index = first_non_finite(value)
    if index is not None:
        raise NonFiniteInputError(non_finite_message(system, port, context, index, value))
    return value
