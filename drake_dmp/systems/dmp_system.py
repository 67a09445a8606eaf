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
from drake_dmp.mpg import MPG
from drake_dmp.systems._ports import NonFiniteInputError, eval_finite, first_non_finite, non_finite_message

__all__ = ["DmpSystem"]

# Indices into the discrete state group "start_pending": which parts of the start are still to
# be taken from dmp_params, and whether the initialization event has run (the first step not).
_PENDING_Y, _PENDING_GOAL, _AWAITING_FIRST_STEP = 0, 1, 2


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

    Each port has an accessor as in Drake's own systems (``get_dmp_params_input_port()``,
    ``get_restart_input_port()``, ``get_y_start_input_port()``, ``get_yd_start_input_port()``,
    ``get_y_desired_output_port()``, ``get_yd_desired_output_port()``,
    ``get_ydd_desired_output_port()``, ``get_phase_output_port()``, ``get_state_output_port()``,
    ``get_filtered_goal_output_port()``) besides its name; the accessor of an optional port
    the system does not have raises a ``RuntimeError`` saying which argument declares it.
    :meth:`from_mpg` sizes the system from an MPG.

    Inputs:

    * ``dmp_params`` (p = 1 + 2 dof + n_basis dof): [tau, g, y0, w.ravel()] as in
      :meth:`DmpParams.to_vector`; read continuously, so the goal and duration may change online.
      If unconnected, ``initial_params`` is used (an error if there are none).
    * ``restart`` (1, optional, unconnected = 0), ``y_start`` (dof), ``yd_start`` (dof,
      optional, unconnected = 0): while ``restart > 0.5`` the state is held at
      (z, y, x) = (tau * yd_start, y_start, 1) (and g_f = g): a periodic unrestricted update
      every ``restart_period`` writes that state and the time derivatives are zero in between.
      When ``restart`` returns to 0 the movement starts from there, deterministically. These
      three ports exist only if ``restart_period`` is not None (the default is None: no
      restart ports, and no periodic event that would stop the integrator every period).

    Non-finite inputs (the package's one rule: a clear error, or a documented safe behaviour;
    never a hang, never a silent NaN on an output):

    * ``dmp_params``: a NaN or inf entry raises a ``NonFiniteInputError`` (a RuntimeError; also
      a ValueError) naming the entry, its value, the time and the system, e.g. "DmpSystem:
      input 'dmp_params' at t = 0.5 s is not a valid DMP: DMP parameter vector[3] (y0[0]) is
      not finite (nan) (system 'dmp')", wherever the parameters are read (time derivatives, ``yd_desired``,
      ``ydd_desired``, the start and restart events). It is checked once per new input value
      (a cache entry), not per integration step. The one exception is the initialization
      event: a sampled plan is NaN until its first sample (``SampledGprQuerySystem``), so that
      event leaves the state alone and the first step applies the start (an error then if the
      input is still not finite).
    * ``restart``: a NaN or inf raises ``NonFiniteInputError`` at every read (NaN would
      otherwise read as "not restarting"); the check is the comparison with 0.5 itself.
    * ``y_start``, ``yd_start``: read only while ``restart`` is held (by the restart events);
      a NaN or inf entry then raises ``NonFiniteInputError`` naming the system, port, entry,
      value and time (a held NaN velocity made the integrator loop, a NaN position came out
      silently on ``y_desired``). The initialization event skips them as it skips
      ``dmp_params``. While ``restart`` is not held they are not read, so a NaN there is harmless.

    Continuous state ``[z (dof), y (dof), x (1)]`` -- one phase shared by all DOFs -- followed by
    the filtered goal ``g_f (dof)`` if ``goal_filter_time_constant`` T_g > 0. Then the DMP
    attracts to g_f, and ``dg_f/dt = (g - g_f) / T_g``: a goal step no longer makes the
    commanded acceleration jump by ``alpha_z beta_z dg / tau^2``.

    What the goal filter does not smooth: a change of the *query* upstream. A GPR changes all
    the parameters at once, and the weights w (which encode -alpha_z beta_z (g - y0) at the
    start, among others) step with the query while only g is filtered, so the forcing term
    still jumps (and filtering g without w bends the start of the reach). To smooth a query
    change, low-pass the query before the GPR (Drake's ``FirstOrderLowPassFilter``, e.g.
    ``FirstOrderLowPassFilter(time_constant, query_size)`` between the query source and the
    ``GprQuerySystem``): every DMP parameter then stays consistent and continuous.

    Discrete state ``start_pending`` (3: [y, goal, awaiting_first_step], only if
    ``start_from_params_y0`` or T_g > 0): which parts of the start are still to be taken from
    ``dmp_params`` (see "Start" below), and whether the initialization event has run while
    the first step has not.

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
    still holds its default; at the first step it has been initialized. If an input the start
    reads is not finite at Initialize the initialization event leaves the state alone.
    :meth:`SetInitialState` sets the start explicitly and cancels those overrides; a held
    ``restart`` takes precedence over all of them.

    The publish of ``Simulator.Initialize`` (the loggers' sample at t = 0) comes after the
    discrete initialization of such a source but before the first step, i.e. before this
    system's start from the source's first sample. There ``ydd_desired`` is computed from the
    start the first step applies (z = 0, y = y0, x = 1, g_f = g of the current ``dmp_params``,
    for the parts still pending): it is the commanded acceleration at t = 0. The state outputs (``y_desired``, ``state``,
    ``phase``, ``filtered_goal``) cannot read the input without becoming direct feedthrough,
    so that one sample shows the default state; pass ``initial_params`` (e.g.
    ``mpg.query(q0)``) to make the default the start, and every output is then the start at
    t = 0.

    Reproducing :func:`drake_dmp.dmp.rollout` exactly. ``rollout`` is explicit Euler at a fixed
    step ``dt`` with a constant goal from y0; the same in a diagram (no goal filter, no restart
    ports, the start from ``dmp_params``) agrees to rounding (1e-12)::

        dmp = builder.AddSystem(DmpSystem(n_basis=params.n_basis, dof=params.dof,
                                          config=params.config))
        source = builder.AddSystem(ConstantVectorSource(params.to_vector()))
        builder.Connect(source.get_output_port(), dmp.get_dmp_params_input_port())
        logger = LogVectorOutput(dmp.get_y_desired_output_port(), builder, publish_period=dt)
        simulator = Simulator(builder.Build())
        ApplySimulatorConfig(SimulatorConfig(integration_scheme="explicit_euler",
                                             max_step_size=dt, use_error_control=False),
                             simulator)
        t, y, yd, ydd = dd.rollout(params, dt=dt)
        simulator.AdvanceTo(t[-1])
        # logger.FindLog(simulator.get_context()).data().T equals y

    Drake's default integrator (RK3, error-controlled) gives the exact solution to its
    accuracy instead, which differs from Euler's by Euler's own first-order error.

    Args:
        n_basis, dof: size of the DMP (the parameter vector has 1 + 2 dof + n_basis dof entries).
        config: DMP constants (alpha_z, beta_z, alpha_x); the basis follows from n_basis, alpha_x.
        goal_filter_time_constant: T_g in seconds; 0 (default) disables the goal filter.
        initial_params: default state and fallback for an unconnected ``dmp_params``.
        start_from_params_y0: start at y0 of ``dmp_params`` (see "Start").
        restart_period: period of the restart check (s), or None (default): no restart ports
            and no event. The integrator stops at every period, so give it only when
            something restarts the DMP (e.g. the plant's time step).
    """

    def __init__(self, *, n_basis: int, dof: int, config: DmpConfig = DmpConfig(),
                 goal_filter_time_constant: float = 0.0, initial_params: DmpParams | None = None,
                 start_from_params_y0: bool = True, restart_period: float | None = None):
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
        self._y_desired_port = self.DeclareVectorOutputPort(
            "y_desired", dof, self._calc_y, prerequisites_of_calc=state_only)
        with_params = {self.xc_ticket(), self._params_cache.ticket()}
        self._yd_desired_port = self.DeclareVectorOutputPort(
            "yd_desired", dof, self._calc_yd, prerequisites_of_calc=with_params)
        # ydd_desired also reads start_pending (the start the first step applies, see "Start").
        ydd_tickets = with_params | {self.xd_ticket()}
        if self._restart_port is not None:
            ydd_tickets.add(self._restart_port.ticket())
        self._ydd_desired_port = self.DeclareVectorOutputPort(
            "ydd_desired", dof, self._calc_ydd, prerequisites_of_calc=ydd_tickets)
        self._phase_port = self.DeclareVectorOutputPort(
            "phase", 1, self._calc_phase, prerequisites_of_calc=state_only)
        self._state_port = self.DeclareVectorOutputPort(
            "state", self._dmp_size, self._calc_state, prerequisites_of_calc=state_only)
        self._filtered_goal_port = None
        if self._filtered:
            self._filtered_goal_port = self.DeclareVectorOutputPort(
                "filtered_goal", dof, self._calc_filtered_goal, prerequisites_of_calc=state_only)

        # Events.
        self._pending_index = None
        if start_from_params_y0 or self._filtered:
            self._pending_index = self.DeclareDiscreteState(
                BasicVector([float(bool(start_from_params_y0)), float(self._filtered), 0.0]))
            self.DeclareInitializationUnrestrictedUpdateEvent(self._on_initialize)
            self.DeclarePerStepUnrestrictedUpdateEvent(self._on_step)
        elif restart_period is not None:
            self.DeclareInitializationUnrestrictedUpdateEvent(self._on_initialize)
        if restart_period is not None:
            self.DeclarePeriodicUnrestrictedUpdateEvent(
                period_sec=float(restart_period), offset_sec=0.0, update=self._on_restart_period)

    @classmethod
    def from_mpg(cls, mpg, **options) -> DmpSystem:
        """A DmpSystem sized for ``mpg`` (its n_basis, dof and DMP config); ``options`` are the
        other keyword arguments of the constructor (``goal_filter_time_constant``,
        ``initial_params``, ``start_from_params_y0``, ``restart_period``)."""
        if not isinstance(mpg, MPG):
            raise TypeError(f"DmpSystem.from_mpg: mpg must be an MPG, got {type(mpg).__name__}")
        sized = sorted({"n_basis", "dof", "config"} & options.keys())
        if sized:
            raise TypeError(f"DmpSystem.from_mpg: {', '.join(sized)} come from the MPG "
                            f"(n_basis={mpg.n_basis}, dof={mpg.dof}); do not pass them")
        return cls(n_basis=mpg.n_basis, dof=mpg.dof, config=mpg.config, **options)

    # ------------------------------------------------------------------ port accessors

    def _optional_port(self, port, name: str, needs: str):
        if port is None:
            raise RuntimeError(f"DmpSystem '{self.get_name()}' has no '{name}' port: it exists only "
                               f"with {needs}")
        return port

    def get_dmp_params_input_port(self):
        """The ``dmp_params`` input port (p = 1 + 2 dof + n_basis dof)."""
        return self._params_port

    def get_restart_input_port(self):
        """The ``restart`` input port (1); only with ``restart_period``."""
        return self._optional_port(self._restart_port, "restart", "restart_period (not None)")

    def get_y_start_input_port(self):
        """The ``y_start`` input port (dof); only with ``restart_period``."""
        return self._optional_port(self._y_start_port, "y_start", "restart_period (not None)")

    def get_yd_start_input_port(self):
        """The ``yd_start`` input port (dof); only with ``restart_period``."""
        return self._optional_port(self._yd_start_port, "yd_start", "restart_period (not None)")

    def get_y_desired_output_port(self):
        """The ``y_desired`` output port (dof)."""
        return self._y_desired_port

    def get_yd_desired_output_port(self):
        """The ``yd_desired`` output port (dof)."""
        return self._yd_desired_port

    def get_ydd_desired_output_port(self):
        """The ``ydd_desired`` output port (dof)."""
        return self._ydd_desired_port

    def get_phase_output_port(self):
        """The ``phase`` output port (1)."""
        return self._phase_port

    def get_state_output_port(self):
        """The ``state`` output port (2 dof + 1: [z, y, x])."""
        return self._state_port

    def get_filtered_goal_output_port(self):
        """The ``filtered_goal`` output port (dof); only with goal_filter_time_constant > 0."""
        return self._optional_port(self._filtered_goal_port, "filtered_goal",
                                   "goal_filter_time_constant > 0")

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
            name = self.get_name()
            message = (f"DmpSystem: input 'dmp_params' at t = {context.get_time():g} s is not a "
                       f"valid DMP: {err}" + (f" (system '{name}')" if name else ""))
            if first_non_finite(vector) is not None:
                raise NonFiniteInputError(message) from None
            raise ValueError(message) from None
        value.set_value(params)

    def _dmp_derivatives(self, xc, params):
        """(dz/dt, dy/dt, dx/dt) at the continuous state ``xc`` (dmp_time_derivatives)."""
        d = self._dof
        goal = xc[self._g_f] if self._filtered else params.g
        return dmp_time_derivatives(
            xc[:d], xc[d:2 * d], float(xc[2 * d]), w=params.w, g=goal, tau=params.tau,
            centers=self._centers, widths=self._widths, config=self._config)

    def _restarting(self, context) -> bool:
        """restart > 0.5; NonFiniteInputError for NaN or inf (no test beyond the comparison)."""
        port = self._restart_port
        if port is None or not port.HasValue(context):
            return False
        value = port.Eval(context)
        r = value[0]
        if -math.inf < r <= 0.5:
            return False
        if 0.5 < r < math.inf:
            return True
        raise NonFiniteInputError(non_finite_message(self, port, context, 0, value))

    def _start_inputs_finite(self, context) -> bool:
        """Whether every input the start (or the hold) reads is finite: the initialization
        event's test (upstream discrete-state sources may still hold a NaN default)."""
        if first_non_finite(self._params_vector(context)) is not None:
            return False
        port = self._restart_port
        if port is None or not port.HasValue(context):
            return True
        restart = port.Eval(context)
        if first_non_finite(restart) is not None:
            return False
        if restart[0] <= 0.5:
            return True
        if first_non_finite(self._y_start_port.Eval(context)) is not None:
            return False
        yd_port = self._yd_start_port
        return not yd_port.HasValue(context) or first_non_finite(yd_port.Eval(context)) is None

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
        xc = context.get_continuous_state_vector().CopyToVector()
        if self._pending_index is not None:
            flags = context.get_discrete_state(self._pending_index).get_value()
            if flags[_AWAITING_FIRST_STEP] > 0.5:
                # Between Initialize and the first step: the start that step applies.
                xc = self._start_state(xc, params, flags > 0.5)
        zd = self._dmp_derivatives(xc, params)[0]
        output.SetFromVector(zd / params.tau)

    def _calc_phase(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector()[self._x:self._x + 1])

    def _calc_state(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector()[:self._dmp_size])

    def _calc_filtered_goal(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector()[self._g_f])

    # ------------------------------------------------------------------ events

    def _write_hold(self, context, state):
        """(z, y, x) = (tau * yd_start, y_start, 1) and g_f = g; y_start, yd_start finite."""
        params = self._params_cache.Eval(context)
        y = eval_finite(self, self._y_start_port, context)
        if self._yd_start_port.HasValue(context):
            z = params.tau * eval_finite(self, self._yd_start_port, context)
        else:
            z = np.zeros(self._dof)
        xc = np.concatenate((z, y, [1.0]))
        if self._filtered:
            xc = np.concatenate((xc, params.g))
        state.get_mutable_continuous_state().SetFromVector(xc)

    def _start_state(self, xc, params, pending) -> np.ndarray:
        """``xc`` with its pending parts replaced by the start from ``params``."""
        xc = xc.copy()
        if pending[_PENDING_Y]:
            xc[:self._dmp_size] = np.concatenate((np.zeros(self._dof), params.y0, [1.0]))
        if pending[_PENDING_GOAL]:
            xc[self._g_f] = params.g
        return xc

    def _write_start(self, context, state, pending) -> bool:
        """Applies the pending parts of the start from dmp_params; False if nothing to do."""
        if not (pending[_PENDING_Y] or pending[_PENDING_GOAL]):
            return False
        params = self._params_cache.Eval(context)
        xc = self._start_state(context.get_continuous_state_vector().CopyToVector(), params, pending)
        state.get_mutable_continuous_state().SetFromVector(xc)
        return True

    def _pending(self, context) -> np.ndarray:
        if self._pending_index is None:
            return np.zeros(3, dtype=bool)
        return context.get_discrete_state(self._pending_index).CopyToVector() > 0.5

    def _clear_pending(self, state):
        if self._pending_index is not None:
            state.get_mutable_discrete_state().get_mutable_vector(
                int(self._pending_index)).SetFromVector([0.0, 0.0, 0.0])

    def _on_initialize(self, context, state):
        changed = False
        # Upstream discrete-state systems may not be initialized yet: skip non-finite inputs,
        # the per-step event at the first step applies the start.
        if self._start_inputs_finite(context):
            # The pending flags stay set: the first step applies the start (or the hold) again.
            if self._restarting(context):
                self._write_hold(context, state)
                changed = True
            else:
                changed = self._write_start(context, state, self._pending(context))
        if self._pending_index is not None:
            flags = context.get_discrete_state(self._pending_index).CopyToVector()
            if flags[_PENDING_Y] > 0.5 or flags[_PENDING_GOAL] > 0.5:
                flags[_AWAITING_FIRST_STEP] = 1.0
                state.get_mutable_discrete_state().get_mutable_vector(
                    int(self._pending_index)).SetFromVector(flags)
                changed = True
        return EventStatus.Succeeded() if changed else EventStatus.DidNothing()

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
