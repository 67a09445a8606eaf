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
import re

import numpy as np

__all__ = ["NonFiniteInputError", "PortAccessors", "check_inputs_finite", "eval_finite", "first_non_finite", "non_finite_message"]


class NonFiniteInputError(RuntimeError, ValueError):
    """A non-finite value on an input port whose system has no safe behaviour for it (a
    RuntimeError, as Drake's own errors in a simulation; also a ValueError, since it is bad
    input)."""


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


def check_inputs_finite(system, context, ports, *, what: str = "output") -> None:
    """Called after a Calc produced a non-finite ``what`` (one cheap check of the result on the
    hot path instead of one per port): raises :class:`NonFiniteInputError` for the first of
    ``ports`` (connected vector input ports) holding a non-finite value; if every input is
    finite, a RuntimeError saying that finite inputs gave a non-finite ``what`` (an overflow)."""
    for port in ports:
        if port.HasValue(context):
            eval_finite(system, port, context)
    name = system.get_name() or type(system).__name__
    raise RuntimeError(f"{type(system).__name__} '{name}': finite inputs gave a non-finite {what} at "
                       f"t = {context.get_time():.6g} s (an overflow: are the inputs' magnitudes sane?)")



_ACCESSOR = re.compile(r"^get_([A-Za-z0-9_]+)_(input|output)_port$")


class PortAccessors:
    """Port accessors as Drake's own systems have them, for every port a system declares:
    ``get_<name>_input_port()`` / ``get_<name>_output_port()`` return the port named
    ``<name>`` (e.g. ``switcher.get_tau_external_input_port()``,
    ``vision.get_p_WO_estimated_output_port()``). Mixed into each drake_dmp system before
    ``LeafSystem``; an accessor of a port the system does not have is an AttributeError naming
    the ports it has."""

    def __getattr__(self, name):
        match = _ACCESSOR.match(name) if name.startswith("get_") else None
        if match is None:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        port_name, kind = match.groups()
        ports = _port_names(self, kind)
        exact = {**{p.lower(): p for p in ports}, **{p: p for p in ports}}  # p_WO or p_wo
        if port_name not in exact:
            raise AttributeError(f"{type(self).__name__} has no {kind} port {port_name!r}; its {kind} ports are "
                                 f"{sorted(ports)}")
        getter = self.GetInputPort if kind == "input" else self.GetOutputPort
        real = exact[port_name]
        return lambda: getter(real)

    def __dir__(self):
        names = set(super().__dir__())
        for kind in ("input", "output"):
            names.update(f"get_{p}_{kind}_port" for p in _port_names(self, kind))
        return sorted(names)


def _port_names(system, kind: str) -> list[str]:
    if kind == "input":
        return [system.get_input_port(i).get_name() for i in range(system.num_input_ports())]
    return [system.get_output_port(i).get_name() for i in range(system.num_output_ports())]
