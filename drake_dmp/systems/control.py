"""Interaction control for the stiffness-switching experiment (paper section 3.3).

The KUKA arm of the paper reaches with high joint stiffness; the external joint torques are
monitored and, above an empirical threshold, the arm switches to low stiffness so that a person
can push it; when the push stops it returns to high stiffness. Small systems do this:

* :class:`InverseDynamicsTorqueEstimator` (the builders' observer) estimates the external
  generalized force from the plant's last step: Drake's C++ ``InverseDynamics`` of the
  measured acceleration minus the applied actuation, through a first-order lag; no Python in
  the loop.
* :class:`StiffnessSwitcher` turns that estimate into a HIGH/LOW stiffness mode with hysteresis
  and a release dwell, and outputs the joint stiffness and damping of the mode.
* :class:`VariableImpedanceController` is a gravity-compensated joint impedance controller
  whose stiffness and damping are input ports (Drake's ``JointStiffnessController`` fixes its
  gains at construction).

Wiring (``plant`` a MultibodyPlant holding a fully actuated arm)::

    plant.state ----------> observer.state, controller.state
    plant.generalized_acceleration, plant.net_actuation -> observer
    controller.actuation -> plant.actuation
    observer.tau_external -> switcher.tau_external
    switcher.stiffness ---> controller.stiffness
    switcher.damping -----> controller.damping

There is no algebraic loop: ``tau_external`` depends only on the observer's state, and every
switcher output depends only on the switcher's discrete state.

Dynamics convention (Drake's): M(q) v̇ + C(q, v) v = τ_g(q) + B u + τ_damping + τ_ext, with
τ_g from ``CalcGravityGeneralizedForces``, C(q, v) v from ``CalcBiasTerm`` and
τ_damping = -D v from the joints' default damping.
"""

import dataclasses
import enum
import math

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus, LeafSystem, ValueProducer
from pydrake.systems.primitives import LinearSystem, Multiplexer

from drake_dmp.systems._plant_checks import actuation_permutation, effort_limits
from drake_dmp.systems._ports import PortAccessors, check_inputs_finite

__all__ = [
    "InverseDynamicsTorqueEstimator",
    "add_inverse_dynamics_torque_estimator",
    "StiffnessMode",
    "StiffnessSwitcherConfig",
    "StiffnessSwitcher",
    "VariableImpedanceController",
    "impedance_damping",
]


# ---------------------------------------------------------------------------------------------
# External torque from the plant's last step, in C++ systems only.


class InverseDynamicsTorqueEstimator(PortAccessors, Diagram):
    r"""External generalized force on a MultibodyPlant from the dynamics of its last step.

    .. pydrake_system::

        name: InverseDynamicsTorqueEstimator
        input_ports:
        - state
        - generalized_acceleration
        - net_actuation
        output_ports:
        - tau_external

    Connect (or use :func:`add_inverse_dynamics_torque_estimator`): ``state`` from the plant's
    state port, ``generalized_acceleration`` and ``net_actuation`` from the plant's ports of
    those names. ``tau_external`` (nv) is the estimate r of τ_ext: a first-order lag (gain K,
    time constant 1/K) of everything the model does not know about (pushes through
    ``ExternallyAppliedSpatialForce``, contact, joint-limit forces, model error).

    A discrete plant (time step h, sampled output ports: Drake's default) reports, after its
    step from x_n = (q_n, v_n) to x_{n+1}, the acceleration a_n = (v_{n+1} - v_n) / h and the
    actuation u_n of that step; its discrete dynamics are
    M(q_n) a_n + C(q_n, v_n) v_n = τ_g(q_n) - D v_{n+1} + B u_n + τ_ext. The residual

        τ̂ = M(q) a_n + C(q, v) v - τ_g(q) + D v - B u_n,    (q, v) = x_{n+1},

    (Drake's ``InverseDynamics`` at the measured state with the desired acceleration a_n) is
    τ_ext up to the change of the model terms over one step, O(h) (tests/test_control.py bounds
    it on the iiwa tracking a sinusoid). (The terms at x_n would need the state of the previous step, e.g. a one-step
    ``DiscreteTimeDelay`` of the state, whose value before the first step is not the plant's
    initial state.) A continuous first-order filter ``LinearSystem`` ṙ = K (τ̂ - r) smooths
    it: each component of r follows τ_ext with time constant 1/K_i. The simulator integrates r after the discrete updates of each step,
    when the acceleration and the actuation describe the step just taken, so r(0) = 0 and
    nothing from before the first step enters the filter.

    On a continuous plant (h = 0) the acceleration port is v̇(x, u) itself. Every part is a C++
    Drake system: no Python runs in the simulation loop. It needs the plant's acceleration,
    exact in simulation (on a real robot a differentiated velocity is noisy).

    ``tau_external`` depends on the filter state only, so it closes no algebraic loop.

    Args:
        plant: a finalized ``MultibodyPlant`` (double), fully actuated, with q̇ = v; a
            discrete plant must have sampled output ports (``has_sampled_output_ports()``).
        gain: K in 1/s, a scalar or one value per velocity, all > 0.
    """

    def __init__(self, plant, *, gain):
        super().__init__()
        who = "InverseDynamicsTorqueEstimator"
        B = actuation_permutation(plant, who)
        nv, nu = plant.num_velocities(), plant.num_actuated_dofs()
        gain = np.asarray(gain, dtype=float)
        if gain.ndim > 1 or (gain.ndim == 1 and gain.shape != (nv,)):
            raise ValueError(f"{who}: gain must be a scalar or have {nv} entries, got shape "
                             f"{gain.shape}")
        if not np.all(np.isfinite(gain)) or np.any(gain <= 0.0):
            raise ValueError(f"{who}: gain must be finite and > 0, got {gain}")
        time_step = float(plant.time_step())
        if time_step > 0.0 and not plant.has_sampled_output_ports():
            raise ValueError(
                f"{who}: the discrete plant must have sampled output ports (the default; "
                "MultibodyPlantConfig.use_sampled_output_ports): without them its acceleration "
                "port reports the next step, not the last one")
        self._K = np.broadcast_to(gain, (nv,)).copy()
        self._time_step = time_step
        self._plant = plant  # InverseDynamics only points to it: a control plant in no diagram lives on here

        builder = DiagramBuilder()
        inverse_dynamics = builder.AddNamedSystem("inverse_dynamics", InverseDynamics(plant))
        mux = builder.AddNamedSystem("residual_inputs", Multiplexer([nv, nu]))
        # r' = K (tau_id - B u - r): A = -K, B = K [I, -B], C = I, D = 0.
        K = np.diag(self._K)
        lag = builder.AddNamedSystem("lag", LinearSystem(
            A=-K, B=K @ np.hstack([np.eye(nv), -B]), C=np.eye(nv), D=np.zeros((nv, nv + nu))))
        builder.ExportInput(inverse_dynamics.get_input_port_estimated_state(), "state")
        builder.ExportInput(inverse_dynamics.get_input_port_desired_acceleration(),
                            "generalized_acceleration")
        builder.Connect(inverse_dynamics.get_output_port(), mux.get_input_port(0))
        builder.ExportInput(mux.get_input_port(1), "net_actuation")
        builder.Connect(mux.get_output_port(0), lag.get_input_port())
        builder.ExportOutput(lag.get_output_port(), "tau_external")
        builder.BuildInto(self)

    @property
    def gain(self):
        """The filter gain K (nv), 1/s."""
        return self._K.copy()

    @property
    def time_step(self):
        """The plant's time step h (0 for a continuous plant), s."""
        return self._time_step


def add_inverse_dynamics_torque_estimator(builder, *, plant, gain, name="observer", state_port=None,
                                          acceleration_port=None, net_actuation_port=None):
    """Adds an :class:`InverseDynamicsTorqueEstimator` of ``plant`` named ``name`` and
    connects its three inputs to the plant's ports; returns it. With a separate control plant
    (a station: ``plant`` is the model, not in the diagram) give the simulated arm's
    ``state_port``, ``acceleration_port`` and ``net_actuation_port`` (the measured joint torque)."""
    estimator = builder.AddNamedSystem(name, InverseDynamicsTorqueEstimator(plant, gain=gain))
    builder.Connect(state_port or plant.get_state_output_port(), estimator.GetInputPort("state"))
    builder.Connect(acceleration_port or plant.get_generalized_acceleration_output_port(),
                    estimator.GetInputPort("generalized_acceleration"))
    builder.Connect(net_actuation_port or plant.get_net_actuation_output_port(),
                    estimator.GetInputPort("net_actuation"))
    return estimator


# ---------------------------------------------------------------------------------------------
# Stiffness switcher.


class StiffnessMode(enum.IntEnum):
    """The mode of :class:`StiffnessSwitcher` (its ``mode`` output, logged as 0.0 / 1.0; as an
    ``IntEnum`` each member compares equal to the logged value): ``HIGH`` while reaching,
    ``LOW`` while pushed."""

    HIGH = 0
    LOW = 1


@dataclasses.dataclass
class StiffnessSwitcherConfig:
    """Gains and switching rule of :class:`StiffnessSwitcher`.

    The gains have no default (a robot's own: the iiwa's are
:func:`drake_dmp.systems.gains.default_iiwa_switcher_config`); the switching rule's defaults (8 / 4
N m, 0.2 s dwell, 1 ms period, 0.05 s blend) are a starting point for the iiwa.

    Attributes:
        stiffness_high: joint stiffness while reaching (HIGH mode), N m/rad, one per joint.
        stiffness_low: joint stiffness while pushed (LOW mode), N m/rad.
        damping_high: joint damping in HIGH mode, N m s/rad (explicit values; compute them from
            a damping ratio with :func:`impedance_damping`).
        damping_low: joint damping in LOW mode, N m s/rad.
        threshold_high: switch HIGH -> LOW in the update that reads a weighted Euclidean norm
            ||w ∘ τ_ext|| greater than this, N m. The norm (rather than the largest component)
            sums the evidence of all joints: a push at the hand loads several joints at once.
        threshold_low: below this the torque counts as released, N m; must be smaller than
            threshold_high (hysteresis). Between the two thresholds the mode does not change.
        release_dwell: LOW -> HIGH happens in the update that reads the k-th consecutive sample
            below threshold_low, k = max(1, ceil(release_dwell / period)); the k samples cover
            release_dwell seconds of (sample-and-hold) input. Any sample at or above
            threshold_low restarts the count. Seconds, >= 0.
        period: update period of the switcher, s.
        blend_time: time to move the output gains linearly from one mode's gains to the
            other's after a switch, s; 0 switches in one step. The blend avoids a torque jump
            when the stiffness rises while the arm is away from its desired position
            (docs/LIBRARY.md). The mode output switches at once either way.
        torque_weights: per-joint weights w of the norm; empty means all ones.
    """

    stiffness_high: list[float] = dataclasses.field(default_factory=list)
    stiffness_low: list[float] = dataclasses.field(default_factory=list)
    damping_high: list[float] = dataclasses.field(default_factory=list)
    damping_low: list[float] = dataclasses.field(default_factory=list)
    threshold_high: float = 8.0
    threshold_low: float = 4.0
    release_dwell: float = 0.2
    period: float = 0.001
    blend_time: float = 0.05
    torque_weights: list[float] = dataclasses.field(default_factory=list)


class StiffnessSwitcher(PortAccessors, LeafSystem):
    """Switches the joint impedance between HIGH and LOW from the external torque estimate.

    .. pydrake_system::

        name: StiffnessSwitcher
        input_ports:
        - tau_external
        output_ports:
        - stiffness
        - damping
        - mode
        - perturbation_ended
        - perturbation_count

    * ``tau_external`` (n): estimated external joint torques (e.g. from
      :class:`InverseDynamicsTorqueEstimator`).
    * ``stiffness``, ``damping`` (n): the gains of the current mode (blended over
      ``blend_time`` after a switch).
    * ``mode`` (1): 0 = HIGH, 1 = LOW.
    * ``perturbation_ended`` (1): 1.0 during the single update period that follows a LOW -> HIGH
      release, else 0.0.
    * ``perturbation_count`` (1): number of HIGH -> LOW switches so far.
    * Discrete state (one group of 5, updated every ``period`` from t = 0):
      [mode, time_below_threshold, perturbation_count, perturbation_ended, blend], where
      time_below_threshold = period x (consecutive samples below threshold_low while LOW) and
      blend in [0, 1] is the weight of the LOW gains in the outputs.

    Every output depends on the discrete state only (no direct feedthrough), so the switcher
    breaks any loop through the controller. The rule, for the sample e = ||w ∘ τ_ext|| read by
    an update: in HIGH, e > threshold_high -> LOW (count + 1); in LOW, e < threshold_low adds
    one period to time_below_threshold and releases to HIGH once it reaches release_dwell
    (rounded up to whole periods), any other e resets it to 0.

    In a diagram with :class:`InverseDynamicsTorqueEstimator`, the update at t reads the
    estimate r(t) that a logger records at t; the mode it sets is logged one period later.

    Args:
        config: a :class:`StiffnessSwitcherConfig`.
        num_joints: n, the size of the input and of the gain outputs.
    """

    MODE_HIGH = float(0)  # StiffnessMode.HIGH, as the float the state holds
    MODE_LOW = float(1)   # StiffnessMode.LOW
    # Indices into the discrete state.
    MODE, TIME_BELOW, COUNT, ENDED, BLEND = range(5)

    def __init__(self, *, config, num_joints):
        super().__init__()
        n = int(num_joints)
        if n < 1:
            raise ValueError(f"StiffnessSwitcher: num_joints must be >= 1, got {num_joints}")
        self._config = dataclasses.replace(config)

        def vector(name, minimum=0.0):
            value = np.asarray(getattr(config, name), dtype=float)
            if value.shape != (n,):
                hint = (" (the gains have no default: give the robot's, e.g. "
                        "drake_dmp.systems.gains.default_iiwa_switcher_config())") if value.size == 0 else ""
                raise ValueError(
                    f"StiffnessSwitcherConfig.{name} must have {n} entries, got {value.size}{hint}")
            if not np.all(np.isfinite(value)) or np.any(value < minimum):
                raise ValueError(
                    f"StiffnessSwitcherConfig.{name} must be finite and >= {minimum}, "
                    f"got {value.tolist()}")
            return value

        self._k_high = vector("stiffness_high")
        self._k_low = vector("stiffness_low")
        self._d_high = vector("damping_high")
        self._d_low = vector("damping_low")
        if len(config.torque_weights) == 0:
            self._weights = np.ones(n)
        else:
            self._weights = vector("torque_weights")
        self._unit_weights = bool(np.all(self._weights == 1.0))
        if not (math.isfinite(config.period) and config.period > 0.0):
            raise ValueError(f"StiffnessSwitcherConfig.period must be finite and > 0, got {config.period}")
        if not (0.0 <= config.threshold_low < config.threshold_high and math.isfinite(config.threshold_high)):
            raise ValueError(
                "StiffnessSwitcherConfig needs 0 <= threshold_low < threshold_high, got "
                f"threshold_low={config.threshold_low}, threshold_high={config.threshold_high}")
        if not (math.isfinite(config.release_dwell) and config.release_dwell >= 0.0):
            raise ValueError(
                f"StiffnessSwitcherConfig.release_dwell must be >= 0, got {config.release_dwell}")
        if not (math.isfinite(config.blend_time) and config.blend_time >= 0.0):
            raise ValueError(
                f"StiffnessSwitcherConfig.blend_time must be >= 0, got {config.blend_time}")
        self._period = float(config.period)
        # e > threshold <=> e² > threshold² (e >= 0), without a square root per update.
        self._high_squared = float(config.threshold_high) ** 2
        self._low_squared = float(config.threshold_low) ** 2
        self._release_samples = max(1, math.ceil(config.release_dwell / self._period - 1e-9))
        self._blend_step = (
            1.0 if config.blend_time <= 0.0 else min(1.0, self._period / config.blend_time))

        self._tau_port = self.DeclareVectorInputPort("tau_external", n)
        self._xd = self.DeclareDiscreteState(5)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._period, offset_sec=0.0, update=self._update)
        xd = {self.xd_ticket()}
        self.DeclareVectorOutputPort("stiffness", n, self._calc_stiffness, prerequisites_of_calc=xd)
        self.DeclareVectorOutputPort("damping", n, self._calc_damping, prerequisites_of_calc=xd)
        self.DeclareVectorOutputPort(
            "mode", 1, lambda c, o: o.SetAtIndex(0, self._x(c)[self.MODE]),
            prerequisites_of_calc=xd)
        self.DeclareVectorOutputPort(
            "perturbation_ended", 1, lambda c, o: o.SetAtIndex(0, self._x(c)[self.ENDED]),
            prerequisites_of_calc=xd)
        self.DeclareVectorOutputPort(
            "perturbation_count", 1, lambda c, o: o.SetAtIndex(0, self._x(c)[self.COUNT]),
            prerequisites_of_calc=xd)

    @property
    def config(self):
        """A copy of the configuration."""
        return dataclasses.replace(self._config)

    @property
    def release_samples(self):
        """k, the number of consecutive samples below threshold_low that release LOW."""
        return self._release_samples

    def torque_measure(self, tau_external):
        """e = ||w ∘ τ_ext||, the quantity compared with the thresholds."""
        weighted = self._weights * np.asarray(tau_external, dtype=float)
        return math.sqrt(weighted @ weighted)

    def _x(self, context):
        return context.get_discrete_state(self._xd).get_value()

    def _update(self, context, discrete_state):
        # Python floats: this runs every period, and numpy's per-call overhead on 5-vectors
        # would be most of its cost.
        old = self._x(context).tolist()
        mode, time_below, count, _, blend = old
        tau = self._tau_port.Eval(context)
        weighted = tau if self._unit_weights else self._weights * tau
        e_squared = float(weighted @ weighted)
        if not math.isfinite(e_squared):  # a NaN is neither a push nor its absence
            check_inputs_finite(self, context, [self._tau_port], what="torque norm")
        ended = 0.0
        if mode == self.MODE_HIGH:
            time_below = 0.0
            if e_squared > self._high_squared:
                mode = self.MODE_LOW
                count += 1.0
        elif e_squared < self._low_squared:
            time_below += self._period
            if time_below > (self._release_samples - 0.5) * self._period:
                mode = self.MODE_HIGH
                time_below = 0.0
                ended = 1.0
        else:
            time_below = 0.0
        step = self._blend_step
        blend = min(mode, blend + step) if mode > blend else max(mode, blend - step)
        new = [mode, time_below, count, ended, blend]
        if new == old:
            # Nothing changed (e.g. steady HIGH): the Simulator then leaves the state, and so
            # the cached outputs, alone -- a write would recompute every output each period.
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self._xd).SetFromVector(new)
        return EventStatus.Succeeded()

    def _calc_stiffness(self, context, output):
        b = self._x(context)[self.BLEND]
        output.SetFromVector(self._k_high + b * (self._k_low - self._k_high))

    def _calc_damping(self, context, output):
        b = self._x(context)[self.BLEND]
        output.SetFromVector(self._d_high + b * (self._d_low - self._d_high))


# ---------------------------------------------------------------------------------------------
# Variable impedance controller.


class VariableImpedanceController(PortAccessors, LeafSystem):
    r"""Joint impedance with gravity compensation; the gains are input ports.

    .. pydrake_system::

        name: VariableImpedanceController
        input_ports:
        - state
        - q_desired
        - v_desired
        - stiffness
        - damping
        - a_desired (only with feedforward_acceleration=True)
        output_ports:
        - actuation
        - actuation_unclamped

    The generalized force is

        τ = -τ_g(q) + Kp (q_d - q) + Kd (v_d - v) [+ M(q) a_d]

    with Kp = diag(``stiffness``), Kd = diag(``damping``) read from the inputs at every
    evaluation (Drake's convention M v̇ + C v = τ_g + B u, so -τ_g cancels gravity). The
    bracketed term is on when ``feedforward_acceleration`` is set.
    ``actuation_unclamped`` is u = Bᵀ τ (B the plant's actuation matrix, validated to be a
    permutation; B = I for the iiwa); ``actuation`` is u clamped elementwise to
    [-effort_limit, effort_limit] of each actuator (``JointActuator.effort_limit()``; infinite
    limits do not clamp). Log both ports to see when the clamp is active. No state.

    Damping must be chosen with the 1 ms discrete plant in mind: the plant applies u computed
    from the state at the start of each step (explicit), so the damping of joint i must satisfy
    Kd_i h / m_i well below 1 (m_i the joint's smallest effective inertia 1/(M⁻¹)_ii); see
    :func:`impedance_damping`.

    Args:
        plant: a finalized ``MultibodyPlant`` (double), fully actuated, with q̇ = v.
        feedforward_acceleration: add M(q) a_d and declare the ``a_desired`` input.
    """

    def __init__(self, plant, *, feedforward_acceleration=False):
        super().__init__()
        self._B = actuation_permutation(plant, "VariableImpedanceController")
        self._B_is_identity = np.array_equal(self._B, np.eye(self._B.shape[0]))
        nq, nv = plant.num_positions(), plant.num_velocities()
        nu = plant.num_actuated_dofs()
        self._plant = plant
        self._nq = nq
        self._feedforward = bool(feedforward_acceleration)
        self._limits = effort_limits(plant)
        self._neg_limits = -self._limits

        self._state_port = self.DeclareVectorInputPort("state", nq + nv)
        self._q_desired_port = self.DeclareVectorInputPort("q_desired", nv)
        self._v_desired_port = self.DeclareVectorInputPort("v_desired", nv)
        self._stiffness_port = self.DeclareVectorInputPort("stiffness", nv)
        self._damping_port = self.DeclareVectorInputPort("damping", nv)
        ports = [self._state_port, self._q_desired_port, self._v_desired_port,
                 self._stiffness_port, self._damping_port]
        self._a_desired_port = None
        if self._feedforward:
            self._a_desired_port = self.DeclareVectorInputPort("a_desired", nv)
            ports.append(self._a_desired_port)
        self._vector_inputs = list(ports)
        # Scratch space, not state: a plant context that every Calc first sets from the
        # ``state`` input. One per context (no prerequisites: allocated once, never
        # recomputed), so the control law costs one Python call per evaluation.
        self._scratch = self.DeclareCacheEntry(
            "scratch plant context",
            ValueProducer(allocate=lambda: AbstractValue.Make(plant.CreateDefaultContext()),
                          calc=lambda context, value: None),
            {self.nothing_ticket()})
        tickets = {port.ticket() for port in ports}
        self.DeclareVectorOutputPort(
            "actuation", nu, self._calc_actuation, prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort(
            "actuation_unclamped", nu, self._calc_actuation_unclamped,
            prerequisites_of_calc=tickets)

    @property
    def effort_limits(self):
        """Effort limit of each actuation input (inf = none), N m."""
        return self._limits.copy()

    def _unclamped(self, context):
        x = self._state_port.Eval(context)
        nq = self._nq
        q, v = x[:nq], x[nq:]
        plant = self._plant
        plant_context = self._scratch.Eval(context)
        plant.SetPositions(plant_context, q)  # gravity and M depend on q only
        tau = (self._stiffness_port.Eval(context) * (self._q_desired_port.Eval(context) - q)
               + self._damping_port.Eval(context) * (self._v_desired_port.Eval(context) - v)
               - plant.CalcGravityGeneralizedForces(plant_context))
        if self._feedforward:
            tau += plant.CalcMassMatrix(plant_context) @ self._a_desired_port.Eval(context)
        if not math.isfinite(float(tau.sum())):  # one check on the result, not one per port
            check_inputs_finite(self, context, self._vector_inputs, what="actuation")
        return tau if self._B_is_identity else self._B.T @ tau

    def _calc_actuation_unclamped(self, context, output):
        output.SetFromVector(self._unclamped(context))

    def _calc_actuation(self, context, output):
        # np.minimum / np.maximum: the same clamp as np.clip at a third of its call overhead.
        output.SetFromVector(np.minimum(np.maximum(self._unclamped(context), self._neg_limits),
                                        self._limits))


# ---------------------------------------------------------------------------------------------
# Gains.


def impedance_damping(plant, *, stiffness, damping_ratio=1.0, q_nominal=None,
                      q_stability=(), time_step=None, max_step_ratio=0.5):
    """Joint damping for a diagonal joint impedance on ``plant``.

    Kd_i = 2 ζ_i sqrt(Kp_i M_ii(q_nominal)), the critical damping (ζ = 1) of joint i with the
    other joints held, using the mass-matrix diagonal at ``q_nominal`` (default: zeros). With a
    discrete plant (``time_step`` h) the damping is explicit in the control loop; a single joint
    is stable only for Kd h / m + Kp h² / (2 m) < 2 and rings for Kd h / m near 1, and m varies
    with the configuration (the iiwa's joint 1 has 1/(M⁻¹)_11 = 0.06 kg m² with the arm
    straight up and M_11 = 2.7 kg m² stretched out). So each Kd_i is capped at
    max_step_ratio m_i / h, where m_i = min over q in [q_nominal, *q_stability] of the
    effective inertia 1/(M(q)⁻¹)_ii.

    A light wrist (the iiwa's joint 7: about 0.001 kg m²) gets a small damping; Kd = 2 sqrt(Kp)
    (which ignores the inertia) gives Kd h / m = 14 there and is unstable.

    Returns:
        Kd (nv), N m s/rad.
    """
    nv = plant.num_velocities()
    kp = np.broadcast_to(np.asarray(stiffness, dtype=float), (nv,))
    zeta = np.broadcast_to(np.asarray(damping_ratio, dtype=float), (nv,))
    if np.any(kp < 0.0) or np.any(zeta < 0.0):
        raise ValueError("impedance_damping: stiffness and damping_ratio must be >= 0")
    context = plant.CreateDefaultContext()
    q_nominal = np.zeros(plant.num_positions()) if q_nominal is None else np.asarray(q_nominal)
    plant.SetPositions(context, q_nominal)
    M = plant.CalcMassMatrix(context)
    kd = 2.0 * zeta * np.sqrt(kp * np.diag(M))
    if time_step is not None and time_step > 0.0:
        m_min = 1.0 / np.diag(np.linalg.inv(M))
        for q in q_stability:
            plant.SetPositions(context, np.asarray(q, dtype=float))
            m_min = np.minimum(m_min, 1.0 / np.diag(np.linalg.inv(plant.CalcMassMatrix(context))))
        kd = np.minimum(kd, max_step_ratio * m_min / time_step)
    return kd
