"""Simulators of the closed loops: the default integrator settings, :func:`make_simulator`,
the one ``AdvanceTo`` loop of the experiments (:func:`advance_until`), and a picture of a
diagram (:func:`save_diagram_graph`)."""

from __future__ import annotations

import math
import pathlib
import shutil
import subprocess
import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

from drake_dmp.report import atomic_write_text

__all__ = ["AdvanceResult", "advance_until", "default_simulator_config", "make_simulator", "save_diagram_graph"]


def default_simulator_config() -> SimulatorConfig:
    """Explicit Euler with fixed 1 ms steps (no error control).

    The only continuous state is the DMP's; the paper integrates it with Euler's method at
    the control rate. With a 1 ms discrete plant every simulator step is 1 ms long (the
    periodic events), so explicit Euler costs one DMP derivative evaluation per step. The
    DMP's fastest eigenvalue is -alpha_z / (2 tau) (-24/s for tau = 1 s): h |lambda| = 0.024.
    A continuous plant needs an error-controlled integrator instead (pass ``config``)."""
    return SimulatorConfig(integration_scheme="explicit_euler", max_step_size=0.001,
                           use_error_control=False)


def make_simulator(diagram, *, config: SimulatorConfig | None = None) -> Simulator:
    """A Simulator of ``diagram`` with ``config`` applied (default
    :func:`default_simulator_config`: explicit Euler, fixed 1 ms steps, the setting of
    ``ClosedLoopConfig``)."""
    simulator = Simulator(diagram)
    ApplySimulatorConfig(config if config is not None else default_simulator_config(), simulator)
    return simulator


@dataclass
class AdvanceResult:
    """What :func:`advance_until` did: the simulated time reached, whether ``done`` stopped it
    (and when), and the wall-clock and process CPU seconds spent in ``Initialize`` and
    ``AdvanceTo``."""

    t: float
    stopped: bool
    t_done: float
    wall_seconds: float
    cpu_seconds: float


def advance_until(simulator: Simulator, *, t_final: float, done=None, check_period: float = 0.1,
                  settle_time: float = 0.0, initialize: bool = True) -> AdvanceResult:
    """Advances ``simulator`` to ``t_final`` in steps of ``check_period``, stopping early once
    ``done(context)`` returns a time (a finite float, the time the task finished; True means
    the current time): then it advances to ``min(t_done + settle_time, t_final)`` and stops.

    ``done`` is called with the root context after each step; ``None`` runs to ``t_final``.
    ``initialize`` calls ``simulator.Initialize()`` first (counted in the timings). Every
    closed loop of the experiments runs through this one loop.
    """
    if not (np.isfinite(t_final) and t_final >= 0):
        raise ValueError(f"advance_until: t_final must be a finite time >= 0, got {t_final!r}")
    if not (np.isfinite(check_period) and check_period > 0):
        raise ValueError(f"advance_until: check_period must be > 0, got {check_period!r}")
    if not (np.isfinite(settle_time) and settle_time >= 0):
        raise ValueError(f"advance_until: settle_time must be >= 0, got {settle_time!r}")
    wall0, cpu0 = time.perf_counter(), time.process_time()
    if initialize:
        simulator.Initialize()
    context = simulator.get_context()
    t = context.get_time()
    stopped, t_done = False, math.nan
    while t < t_final - 1e-12:
        t = min(t + check_period, t_final)
        simulator.AdvanceTo(t)
        if done is None:
            continue
        result = done(context)
        if isinstance(result, (bool, np.bool_)):  # a numpy False is not "finished at t = 0"
            if not result:
                continue
            result = True
        if result is None:
            continue
        t_done = t if result is True else float(result)
        if not math.isfinite(t_done):
            continue
        stopped = True
        t_end = min(max(t_done + settle_time, t), t_final)
        if t_end > t:
            simulator.AdvanceTo(t_end)
            t = t_end
        break
    return AdvanceResult(t=float(context.get_time()), stopped=stopped, t_done=t_done,
                         wall_seconds=time.perf_counter() - wall0, cpu_seconds=time.process_time() - cpu0)


def save_diagram_graph(diagram, path, *, max_depth: int = 1) -> tuple:
    """Writes a picture of ``diagram``: ``diagram.GetGraphvizString(max_depth)`` as
    ``<path>.dot`` and, when Graphviz's ``dot`` program is installed, ``<path>.svg``.

    Returns (dot_path, svg_path or None, message): the message says why there is no SVG
    (``dot`` not found: install Graphviz, e.g. ``apt-get install graphviz``; or what ``dot``
    printed on failure). Both files are written atomically.
    """
    path = pathlib.Path(path)
    dot_path = atomic_write_text(path.with_suffix(".dot"), diagram.GetGraphvizString(max_depth=max_depth))
    program = shutil.which("dot")
    if program is None:
        return dot_path, None, ("no SVG: Graphviz's `dot` is not installed (e.g. `apt-get install graphviz`); "
                                f"render {dot_path} with it later")
    result = subprocess.run([program, "-Tsvg", str(dot_path)], capture_output=True, text=True, timeout=60)
    if result.returncode != 0:
        return dot_path, None, f"no SVG: `dot -Tsvg` failed: {result.stderr.strip()[:300]}"
    svg_path = atomic_write_text(path.with_suffix(".svg"), result.stdout)
    return dot_path, svg_path, f"diagram: {svg_path}"
