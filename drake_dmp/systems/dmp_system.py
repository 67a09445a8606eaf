"""The DMP as a Drake LeafSystem whose parameters arrive on an input port.

The dynamics are those of :func:`drake_dmp.dmp.dmp_time_derivatives` (the single source of the
DMP equations); this module only wires them into Drake: state, ports, events.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem, ValueProducer

from drake_dmp._validate import is_integer as _is_integer, is_zero as _is_zero, positive_finite as _positive_finite
from drake_dmp.dmp import DmpConfig, DmpParams, basis_centers_widths, dmp_time_derivatives, param_vector_size

__all__ = ["DmpSystem"]

# Indices into the discrete state group "start_pending".
_PENDING_Y, _PENDING_GOAL = 0, 1


class DmpSystem(LeafSystem):
    """Integrates a DMP (Forte et al. 2012, Eqs. 1-4) whose parameters may change while it runs.

    .. pydrake_system::

        name: DmpSystem
        input_ports:
        - dmp_params
        - <span style="color:gray">restart</span>
        - <span style="color:gray">y_start</span>
        - <span style="color:gray">yd_start</span>
        output_ports:
        - y_desired
        - yd_desired
        - ydd_desired
        - phase
        - state
        - <span style="color:gray">filtered_goal</span>

    Inputs:

    * ``dmp_params`` (p = 1 + 2 dof + n_basis dof): [tau, g, y0, w.ravel()] as in
      :meth:`DmpParams.to_vector`; read continuously, so the goal and duration may change online.
      If unconnected, ``initial_params`` is used (an error if there are none).
    * ``restart`` (1, optional, unconnected = 0), ``y_start`` (dof), ``yd_start`` (dof,
      optional, unconnected = 0): while ``restart > 0.5`` the state is held at
      (z, y, x) = (tau * yd_start, y_start, 1) (and g_f = g): a periodic unrestricted update
      every ``restart_period`` writes that state and the time derivatives are zero in between.
      When ``restart`` returns to 0 the movement starts from there, deterministically. These
      three ports exist only if ``restart_period`` is not None.

    Continuous state ``[z (dof), y (dof), x (1)]`` -- one phase shared by all DOFs -- followed by
    the filtered goal ``g_f (dof)`` if ``goal_filter_time_constant`` T_g > 0. Then the DMP
    attracts to g_f, and ``dg_f/dt = (g - g_f) / T_g``: a goal step no longer makes the
    commanded acceleration jump by ``alpha_z beta_z dg / tau^2``.

    Discrete state ``start_pending`` (2: [y, goal], only if ``start_from_params_y0`` or
    T_g > 0): which parts of the start are still to be taken from ``dmp_params``
    (see "Start" below).

    Outputs: ``y_desired`` = y (state only: no direct feedthrough, so a controller may feed
    back); ``yd_desired`` = z / tau (needs tau from the input); ``ydd_desired`` = (dz/dt) / tau
    (needs the input; 0 while restarting); ``phase`` = x; ``state`` = [z, y, x];
    ``filtered_goal`` = g_f (only if T_g > 0). ``ydd_desired`` is exact for constant tau, as
    in :func:`drake_dmp.dmp.rollout`.

    Start. The default context state is (0, initial_params.y0 or 0, 1), g_f = initial_params.g
    or 0. With ``start_from_params_y0`` the start y = y0 (z = 0, x = 1) is taken from
    ``dmp_params``; with T_g > 0 g_f starts at the goal g of ``dmp_params``. Both are applied
    by an initialization event *and again* by a per-step event at the first step: Drake
    applies unrestricted initialization updates (this system's) before discrete ones, so at
    Initialize an upstream discrete-state source (``SampledGprQuerySystem``, ``NoisyVision``)
    still holds its default; at the first step it has been initialized. If ``dmp_params`` is
    not finite at Initialize the initialization event leaves the state alone.
    :meth:`SetInitialState` sets the start explicitly and cancels those overrides; a held
    ``restart`` takes precedence over all of them.

    Args:
        n_basis, dof: size of the DMP (the parameter vector has 1 + 2 dof + n_basis dof entries).
        config: DMP constants (alpha_z, beta_z, alpha_x); the basis follows from n_basis, alpha_x.
        goal_filter_time_constant: T_g in seconds; 0 (default) disables the goal filter.
        initial_params: default state and fallback for an unconnected ``dmp_params``.
        start_from_params_y0: start at y0 of ``dmp_params`` (see "Start").
        restart_period: period of the restart check (s). The integrator stops at every
            period, so pass None (no restart ports, no event) when nothing restarts the DMP.
    """

    def __init__(self, *, n_basis: int, dof: int, config: DmpConfig = DmpConfig(),
                 goal_filter_time_constant: float = 0.0, initial_params: DmpParams | None = None,
                 start_from_params_y0: bool = True, restart_period: float | None = 0.001):
        super().__init__()
        if not _is_integer(n_basis) or n_basis < 2:
            raise ValueError(f"DmpSystem: n_basis must be an integer >= 2, got {n_basis!r}")
        if not _is_integer(dof) or dof < 1:
            raise ValueError(f"DmpSystem: dof must be an integer >= 1, got {dof!r}")
        if not isinstance(config, DmpConfig):
            raise ValueError(f"DmpSystem: config must be a DmpConfig, got {type(config).__name__}")
        if not (_positive_finite(goal_filter_time_constant) or _is_zero(goal_filter_time_constant)):
            raise ValueError("DmpSystem: goal_filter_time_constant must be >= 0 and finite, "
                             f"got {goal_filter_time_constant!r}")
        t_g = float(goal_filter_time_constant)
        if restart_period is not None and not _positive_finite(restart_period):
            raise ValueError(f"DmpSystem: restart_period must be > 0 or None, got {restart_period!r}")
        n_basis, dof = int(n_basis), int(dof)
        if initial_params is not None:
            if not isinstance(initial_params, DmpParams):
                raise ValueError("DmpSystem: initial_params must be a DmpParams, "
                                 f"got {type(initial_params).__name__}")
            if (initial_params.n_basis, initial_params.dof) != (n_basis, dof):
                raise ValueError(f"DmpSystem: initial_params has n_basis={initial_params.n_basis}, "
                                 f"dof={initial_params.dof}; expected n_basis={n_basis}, dof={dof}")
            if initial_params.config != config:
                raise ValueError(f"DmpSystem: initial_params.config {initial_params.config} differs "
                                 f"from config {config}")

        # Constants fixed at construction (never changed during a simulation).
        self._n_basis, self._dof, self._config = n_basis, dof, config
        self._goal_filter_time_constant = t_g
        self._filtered = t_g > 0
        self._initial_params = initial_params
        self._centers, self._widths = basis_centers_widths(n_basis, alpha_x=config.alpha_x)
        self._y = slice(dof, 2 * dof)
        self._x = 2 * dof
        self._g_f = slice(2 * dof + 1, 3 * dof + 1)
        self._dmp_size = 2 * dof + 1

        # Continuous state [z, y, x (, g_f)].
        y0 = np.zeros(dof) if initial_params is None else initial_params.y0
        default = np.concatenate((np.zeros(dof), y0, [1.0]))
        if self._filtered:
            g = np.zeros(dof) if initial_params is None else initial_params.g
            default = np.concatenate((default, g))
        self.DeclareContinuousState(BasicVector(default))

        # Inputs.
        self._params_port = self.DeclareVectorInputPort("dmp_params", param_vector_size(n_basis, dof))
        self._restart_port = self._y_start_port = self._yd_start_port = None
        if restart_period is not None:
            self._restart_port = self.DeclareVectorInputPort("restart", 1)
            self._y_start_port = self.DeclareVectorInputPort("y_start", dof)
            self._yd_start_port = self.DeclareVectorInputPort("yd_start", dof)

        # Cache: the parameters as a validated DmpParams (recomputed only when the input changes,
        # i.e. when the query system samples). The time derivatives change with the state at
        # every step and are computed where they are needed, without a cache entry: a cache
        # would be invalidated by every step anyway and cost a Python call of its own.
        self._params_cache = self.DeclareCacheEntry(
            "DmpParams from the dmp_params input",
            ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=self._calc_params),
            prerequisites_of_calc={self._params_port.ticket()})

        # Outputs.
        state_only = {self.xc_ticket()}
        self.DeclareVectorOutputPort("y_desired", dof, self._calc_y, prerequisites_of_calc=state_only)
        with_params = {self.xc_ticket(), self._params_cache.ticket()}
        self.DeclareVectorOutputPort("yd_desired", dof, self._calc_yd,
                                     prerequisites_of_calc=with_params)
        ydd_tickets = set(with_params)
        if self._restart_port is not None:
            ydd_tickets.add(self._restart_port.ticket())
        self.DeclareVectorOutputPort("ydd_desired", dof, self._calc_ydd, prerequisites_of_calc=ydd_tickets)
        self.DeclareVectorOutputPort("phase", 1, self._calc_phase, prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("state", self._dmp_size, self._calc_state,
                                     prerequisites_of_calc=state_only)
        if self._filtered:
            self.DeclareVectorOutputPort("filtered_goal", dof, self._calc_filtered_goal,
                                         prerequisites_of_calc=state_only)

        # Events.
        self._pending_index = None
        if start_from_params_y0 or self._filtered:
            self._pending_index = self.DeclareDiscreteState(
                BasicVector([float(bool(start_from_params_y0)), float(self._filtered)]))
            self.DeclareInitializationUnrestrictedUpdateEvent(self._on_initialize)
            self.DeclarePerStepUnrestrictedUpdateEvent(self._on_step)
        elif restart_period is not None:
            self.DeclareInitializationUnrestrictedUpdateEvent(self._on_initialize)
        if restart_period is not None:
            self.DeclarePeriodicUnrestrictedUpdateEvent(
                period_sec=float(restart_period), offset_sec=0.0, update=self._on_restart_period)

    # ------------------------------------------------------------------ properties

    @property
    def n_basis(self) -> int:
        return self._n_basis

    @property
    def dof(self) -> int:
        return self._dof

    @property
    def config(self) -> DmpConfig:
        return self._config

    @property
    def goal_filter_time_constant(self) -> float:
        return self._goal_filter_time_constant

    # ------------------------------------------------------------------ start

    def SetInitialState(self, context, *, y0, yd0=None, x0: float = 1.0, goal=None) -> None:
        """Sets (z, y, x) = (tau * yd0, y0, x0) in this system's ``context``; g_f = ``goal``.

        ``yd0`` (default 0) needs tau, read from ``dmp_params``. ``goal`` is only for a goal
        filter; without it g_f keeps being started from the input's goal. This cancels the
        ``start_from_params_y0`` override (of the goal too, if ``goal`` is given).
        """
        self.ValidateContext(context)
        y0 = self._as_dof(y0, "y0")
        x0 = float(x0)
        if not (math.isfinite(x0) and 0 < x0 <= 1):
            raise ValueError(f"DmpSystem.SetInitialState: x0 must be in (0, 1], got {x0!r}")
        z0 = np.zeros(self._dof)
        if yd0 is not None:
            z0 = self._params_cache.Eval(context).tau * self._as_dof(yd0, "yd0")
        xc = context.get_continuous_state_vector().CopyToVector()
        xc[:self._dmp_size] = np.concatenate((z0, y0, [x0]))
        if goal is not None:
            if not self._filtered:
                raise ValueError("DmpSystem.SetInitialState: goal is only for a goal filter "
                                 "(goal_filter_time_constant > 0)")
            xc[self._g_f] = self._as_dof(goal, "goal")
        context.SetContinuousState(xc)
        if self._pending_index is not None:
            pending = context.get_discrete_state(self._pending_index).CopyToVector()
            pending[_PENDING_Y] = 0.0
            if goal is not None:
                pending[_PENDING_GOAL] = 0.0
            context.SetDiscreteState(int(self._pending_index), pending)

    def set_initial_state(self, context, **kwargs) -> None:
        """Alias of :meth:`SetInitialState`."""
        self.SetInitialState(context, **kwargs)

    def _as_dof(self, value, name):
        value = np.asarray(value, dtype=float).reshape(-1)
        if value.shape != (self._dof,) or not np.all(np.isfinite(value)):
            raise ValueError(f"DmpSystem: {name} must be {self._dof} finite numbers, got {value}")
        return value

    # ------------------------------------------------------------------ inputs and cache

    def _params_vector(self, context) -> np.ndarray:
        if self._params_port.HasValue(context):
            return self._params_port.Eval(context)
        if self._initial_params is None:
            raise ValueError("DmpSystem: input port 'dmp_params' is not connected and no "
                             "initial_params were given")
        return self._initial_params.to_vector()

    def _calc_params(self, context, value):
        vector = self._params_vector(context)
        try:
            params = DmpParams.from_vector(vector, n_basis=self._n_basis, dof=self._dof,
                                           config=self._config)
        except ValueError as err:
            raise ValueError(f"DmpSystem: input 'dmp_params' at t = {context.get_time():g} s is not a "
                             f"valid DMP: {err}") from None
        value.set_value(params)

    def _dmp_derivatives(self, xc, params):
        """(dz/dt, dy/dt, dx/dt) at the continuous state ``xc`` (dmp_time_derivatives)."""
        d = self._dof
        goal = xc[self._g_f] if self._filtered else params.g
        return dmp_time_derivatives(
            xc[:d], xc[d:2 * d], float(xc[2 * d]), w=params.w, g=goal, tau=params.tau,
            centers=self._centers, widths=self._widths, config=self._config)

    def _restarting(self, context) -> bool:
        port = self._restart_port
        return port is not None and port.HasValue(context) and port.Eval(context)[0] > 0.5

    # ------------------------------------------------------------------ dynamics and outputs

    def DoCalcTimeDerivatives(self, context, derivatives):
        out = derivatives.get_mutable_vector().get_mutable_value()
        if self._restarting(context):
            out[:] = 0.0
            return
        xc = context.get_continuous_state_vector().CopyToVector()
        params = self._params_cache.Eval(context)
        zd, yd, xd = self._dmp_derivatives(xc, params)
        d = self._dof
        out[:d] = zd
        out[d:2 * d] = yd
        out[2 * d] = xd
        if self._filtered:
            out[self._g_f] = (params.g - xc[self._g_f]) / self._goal_filter_time_constant

    def _calc_y(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector()[self._y])

    def _calc_yd(self, context, output):
        # dy/dt = z / tau (Eq. 2, as in dmp_time_derivatives), from the state and tau alone.
        z = context.get_continuous_state_vector().CopyToVector()[:self._dof]
        output.SetFromVector(z / self._params_cache.Eval(context).tau)

    def _calc_ydd(self, context, output):
        if self._restarting(context):
            output.SetFromVector(np.zeros(self._dof))
            return
        params = self._params_cache.Eval(context)
        zd = self._dmp_derivatives(context.get_continuous_state_vector().CopyToVector(), params)[0]
        output.SetFromVector(zd / params.tau)

    def _calc_phase(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector()[self._x:self._x + 1])

    def _calc_state(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector()[:self._dmp_size])

    def _calc_filtered_goal(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector()[self._g_f])

    # ------------------------------------------------------------------ events

    def _write_hold(self, context, state):
        """(z, y, x) = (tau * yd_start, y_start, 1) and g_f = g."""
        params = self._params_cache.Eval(context)
        y = self._y_start_port.Eval(context)
        if self._yd_start_port.HasValue(context):
            z = params.tau * self._yd_start_port.Eval(context)
        else:
            z = np.zeros(self._dof)
        xc = np.concatenate((z, y, [1.0]))
        if self._filtered:
            xc = np.concatenate((xc, params.g))
        state.get_mutable_continuous_state().SetFromVector(xc)

    def _write_start(self, context, state, pending) -> bool:
        """Applies the pending parts of the start from dmp_params; False if nothing to do."""
        if not pending.any():
            return False
        params = self._params_cache.Eval(context)
        xc = context.get_continuous_state_vector().CopyToVector()
        if pending[_PENDING_Y]:
            xc[:self._dmp_size] = np.concatenate((np.zeros(self._dof), params.y0, [1.0]))
        if pending[_PENDING_GOAL]:
            xc[self._g_f] = params.g
        state.get_mutable_continuous_state().SetFromVector(xc)
        return True

    def _pending(self, context) -> np.ndarray:
        if self._pending_index is None:
            return np.zeros(2, dtype=bool)
        return context.get_discrete_state(self._pending_index).CopyToVector() > 0.5

    def _clear_pending(self, state):
        if self._pending_index is not None:
            state.get_mutable_discrete_state().get_mutable_vector(
                int(self._pending_index)).SetFromVector([0.0, 0.0])

    def _on_initialize(self, context, state):
        # Upstream discrete-state systems may not be initialized yet: skip non-finite inputs,
        # the per-step event at the first step applies the start.
        if not np.all(np.isfinite(self._params_vector(context))):
            return EventStatus.DidNothing()
        # The pending flags stay set: the first step applies the start (or the hold) again.
        if self._restarting(context):
            self._write_hold(context, state)
            return EventStatus.Succeeded()
        if self._write_start(context, state, self._pending(context)):
            return EventStatus.Succeeded()
        return EventStatus.DidNothing()

    def _on_step(self, context, state):
        pending = self._pending(context)
        if not pending.any():
            return EventStatus.DidNothing()
        if self._restarting(context):
            self._write_hold(context, state)
        else:
            self._write_start(context, state, pending)
        self._clear_pending(state)
        return EventStatus.Succeeded()

    def _on_restart_period(self, context, state):
        if not self._restarting(context):
            return EventStatus.DidNothing()
        self._write_hold(context, state)
        self._clear_pending(state)
        return EventStatus.Succeeded()
