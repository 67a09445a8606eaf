"""The joint impedance law of :class:`~drake_dmp.systems.control.VariableImpedanceController` from
Drake's C++ systems only, so no Python runs for it in the simulation loop: :class:`CppImpedanceController`
(the grasp station's; its cost against the Python controller is in ``bench/README.md``).
"""

import numpy as np
from pydrake.symbolic import Variable
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, Gain, Multiplexer, Saturation, SymbolicVectorSystem

from drake_dmp.systems._ports import PortAccessors
from drake_dmp.systems._plant_checks import actuation_permutation, effort_limits

__all__ = ["CppImpedanceController"]


class CppImpedanceController(PortAccessors, Diagram):
    r"""Joint impedance with gravity compensation, gains from input ports, in C++ systems.

    .. pydrake_system::

        name: CppImpedanceController
        input_ports:
        - state
        - q_desired
        - v_desired
        - stiffness
        - damping
        output_ports:
        - actuation
        - actuation_unclamped

    The law of :class:`~drake_dmp.systems.control.VariableImpedanceController` without its
    options (no feedforward acceleration, no bias compensation), with the same ports:

        τ = -τ_g(q) + Kp (q_d - q) + Kd (v_d - v),   Kp = diag(stiffness), Kd = diag(damping),

    ``actuation`` is τ clamped to each actuator's effort limit, ``actuation_unclamped`` τ. Inside:
    a ``Multiplexer`` of [state, q_desired, v_desired, stiffness, damping] into a
    ``SymbolicVectorSystem`` (the element-wise products: no C++ primitive multiplies two signals),
    Drake's ``InverseDynamics`` in gravity-compensation mode (-τ_g(q)) on the state, an ``Adder``
    and a ``Saturation``. State: one dummy continuous variable with zero derivative (a
    ``SymbolicVectorSystem`` without state cannot be in a diagram with continuous state); every
    output depends directly on every input.

    Non-finite inputs are not checked here (the C++ systems pass a NaN on); the MultibodyPlant
    that receives the actuation rejects it with its own error naming its actuation port.

    The plant is only pointed to by the inner ``InverseDynamics``: keep it alive as long as this
    system (a plant in no diagram: ``SharedPointerSystem.AddToBuilder(builder, plant)``).

    With ``gravity_by_driver`` the robot's driver adds the gravity compensation (as the iiwa's
    cabinet does in torque mode, with the same model): ``actuation`` is then the commanded torque
    without it, ``clamp(τ) + τ_g(q)``, so that the total the arm receives is still ``clamp(τ)``.

    Args:
        plant: a finalized MultibodyPlant (double), fully actuated, q̇ = v, with the identity
            actuation matrix (actuators declared in joint order, as the iiwa's).
        gravity_by_driver: output the torque to command to a driver that compensates gravity.
    """

    def __init__(self, plant, *, gravity_by_driver: bool = False):
        super().__init__()
        B = actuation_permutation(plant, "CppImpedanceController")
        nv = plant.num_velocities()
        if not np.array_equal(B, np.eye(nv)):
            raise ValueError("CppImpedanceController: the actuation matrix must be the identity (actuators in joint "
                             "order); use VariableImpedanceController")
        u = [Variable(f"u{i}") for i in range(6 * nv)]
        q, v, qd, vd, kp, kd = (u[k * nv:(k + 1) * nv] for k in range(6))
        law = [kp[i] * (qd[i] - q[i]) + kd[i] * (vd[i] - v[i]) for i in range(nv)]
        self._limits = effort_limits(plant)
        builder = DiagramBuilder()
        inputs = builder.AddNamedSystem("inputs", Multiplexer([2 * nv, nv, nv, nv, nv]))
        # One dummy continuous state with zero derivative: a SymbolicVectorSystem without state
        # asserts in DoCalcTimeDerivatives, which a diagram with continuous state calls on every
        # subsystem. The output does not depend on it.
        dummy = Variable("unused")
        pd = builder.AddNamedSystem("pd", SymbolicVectorSystem(state=[dummy], input=u, dynamics=[0.0 * dummy],
                                                               output=law))
        gravity = builder.AddNamedSystem("gravity_compensation", InverseDynamics(
            plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
        total = builder.AddNamedSystem("total", Adder(2, nv))
        clamp = builder.AddNamedSystem("clamp", Saturation(-self._limits, self._limits))
        builder.Connect(inputs.get_output_port(0), pd.get_input_port(0))
        builder.Connect(pd.get_output_port(0), total.get_input_port(0))
        builder.Connect(gravity.get_output_port(), total.get_input_port(1))
        builder.Connect(total.get_output_port(), clamp.get_input_port())
        state = builder.ExportInput(inputs.get_input_port(0), "state")
        builder.ConnectInput(state, gravity.get_input_port_estimated_state())
        for i, name in enumerate(("q_desired", "v_desired", "stiffness", "damping"), start=1):
            builder.ExportInput(inputs.get_input_port(i), name)
        actuation = clamp.get_output_port()
        if gravity_by_driver:
            commanded = builder.AddNamedSystem("without_gravity_compensation", Adder(2, nv))
            negate = builder.AddNamedSystem("negated_gravity_compensation", Gain(-1.0, nv))
            builder.Connect(gravity.get_output_port(), negate.get_input_port())
            builder.Connect(clamp.get_output_port(), commanded.get_input_port(0))
            builder.Connect(negate.get_output_port(), commanded.get_input_port(1))
            actuation = commanded.get_output_port()
        builder.ExportOutput(actuation, "actuation")
        builder.ExportOutput(total.get_output_port(), "actuation_unclamped")
        builder.BuildInto(self)

    @property
    def effort_limits(self):
        """Effort limit of each actuation input, N m."""
        return self._limits.copy()
