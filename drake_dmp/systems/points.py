"""Points of a robot as signals: the position and velocity of a frame's origin, from the plant
state.

* :class:`EndEffectorPoint` -- p_WE and v_WE of a frame of a MultibodyPlant (e.g. the iiwa's
  grasp point), from the plant's state output; the Cartesian query of Sec. 3.3.
* :func:`add_end_effector_point` -- adds one to a DiagramBuilder and connects the state.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_dmp.systems._ports import PortAccessors, eval_finite

__all__ = ["EndEffectorPoint", "add_end_effector_point"]


class EndEffectorPoint(PortAccessors, LeafSystem):
    """Position and velocity of a point of a robot (the origin of a frame) from the plant state.

    .. pydrake_system::

        name: EndEffectorPoint
        input_ports:
        - state
        output_ports:
        - p_WE
        - v_WE

    ``state`` (nq + nv): the plant's [q; v]. ``p_WE`` (3): the position of the origin of the
    frame ``frame_name`` of ``plant`` in world; ``v_WE`` (3) its translational velocity
    J(q) v. A cache entry holds a plant context set from ``state`` (once per state); each
    output is computed from it only when evaluated (the Jacobian only for ``v_WE``). No state.

    Args:
        plant: a finalized MultibodyPlant (the one whose state is connected, or a copy of it).
        frame_name: the frame whose origin is the point (unique in the plant).
    """

    def __init__(self, *, plant, frame_name: str):
        super().__init__()
        if not plant.is_finalized():
            raise ValueError("EndEffectorPoint: the plant must be finalized")
        if not plant.HasFrameNamed(frame_name):
            raise ValueError(f"EndEffectorPoint: the plant has no frame named {frame_name!r}")
        self._plant = plant
        self._frame = plant.GetFrameByName(frame_name)
        nx = plant.num_positions() + plant.num_velocities()
        self._state = self.DeclareVectorInputPort("state", nx)
        self._cache = self.DeclareCacheEntry(
            "plant context at the state input",
            ValueProducer(allocate=lambda: AbstractValue.Make(plant.CreateDefaultContext()),
                          calc=self._calc_context),
            {self._state.ticket()})
        tickets = {self._cache.ticket()}
        self.DeclareVectorOutputPort("p_WE", 3, self._calc_p, prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("v_WE", 3, self._calc_v, prerequisites_of_calc=tickets)

    def _calc_context(self, context, value):
        self._plant.SetPositionsAndVelocities(value.get_mutable_value(), eval_finite(self, self._state, context))

    def _calc_p(self, context, output):
        plant = self._plant
        output.SetFromVector(plant.CalcPointsPositions(
            self._cache.Eval(context), self._frame, np.zeros(3), plant.world_frame())[:, 0])

    def _calc_v(self, context, output):
        plant = self._plant
        plant_context = self._cache.Eval(context)
        world = plant.world_frame()
        J = plant.CalcJacobianTranslationalVelocity(
            plant_context, JacobianWrtVariable.kV, self._frame, np.zeros(3), world, world)
        output.SetFromVector(J @ plant.GetVelocities(plant_context))


def add_end_effector_point(builder, *, plant, frame_name: str, name: str = "end_effector") -> EndEffectorPoint:
    """Adds an :class:`EndEffectorPoint` of ``frame_name`` named ``name``, its ``state`` from
    ``plant``'s state output."""
    point = builder.AddNamedSystem(name, EndEffectorPoint(plant=plant, frame_name=frame_name))
    builder.Connect(plant.get_state_output_port(), point.GetInputPort("state"))
    return point
