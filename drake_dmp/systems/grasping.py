"""Watching a grasp in the simulation plant: :class:`GraspOutcomeMonitor`.

The monitor samples the plant's contact results, the object's state and the gripper command at a
coarse period and keeps in its discrete state the numbers :func:`drake_dmp.grasp_outcome.classify_grasp`
needs (:data:`~drake_dmp.grasp_outcome.OUTCOME_FIELDS`); the classification itself is pure numpy.
"""

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import LeafSystem

from drake_dmp.grasp_outcome import OUTCOME_FIELDS, OUTCOME_INDEX, GraspOutcomeConfig
from drake_dmp.systems._ports import PortAccessors, eval_finite

__all__ = ["GraspOutcomeMonitor"]

_I = OUTCOME_INDEX


class GraspOutcomeMonitor(PortAccessors, LeafSystem):
    """Latches what decides a grasp: knocks before closing, forbidden contacts, the hold.

    .. pydrake_system::

        name: GraspOutcomeMonitor
        input_ports:
        - contact_results
        - object_state
        - gripper_command
        output_ports:
        - outcome
        - contact_forces

    * ``contact_results`` (abstract ``ContactResults``): the simulation plant's
      ``get_contact_results_output_port()``; point pairs and (with hydroelastic contact)
      contact surfaces are both read.
    * ``object_state`` (13): the plant's state of the object's model instance, [quaternion w x y
      z, p_WO, w_WO, v_WO] (a single free body).
    * ``gripper_command`` (1): the commanded width between the pads, m (the station's
      ``gripper_command``).
    * ``outcome`` (:data:`~drake_dmp.grasp_outcome.OUTCOME_FIELDS`): the discrete state below.
    * ``contact_forces`` (4, N): at the last sample, the magnitudes of the contact forces on the
      object from the left finger, the right finger, the palm and every other robot body
      together (for plots; sums of |f| over contact points).
    * Discrete state: group 0 the outcome vector (updated every ``config.period`` from t = 0);
      group 1 the object's position at initialization, p_WO(0), the reference of the
      displacement and of the height (its z is the rest height); group 2 the contact forces.

    Each update reads the inputs once: closing starts at the first sample with
    ``gripper_command < open_width - closing_margin``; until then the displacement |p_WO -
    p_WO(0)| and the tilt (angle between the object's z axis and world z) are latched at their
    maxima. Every contact pair with the object body is classified by the other body: a finger
    (``left_finger_contact`` / ``right_finger_contact``, the current sample), the palm (allowed,
    latched), any other robot body (``forbidden_contact``, latched, with the time of the first
    one). A robot body touching the table sets ``table_contact``. ``held_time`` grows by one
    period per sample with both fingers on the object and the object at least ``lift_height``
    above its rest height and drops to 0 otherwise; ``max_held_time`` latches its maximum.

    A contact that starts and ends between two samples is not seen: at the default 10 ms a
    sweep of an arm link through the object still leaves a contact of several samples (a link
    at 0.5 m/s crosses a 6 cm object in 120 ms), and a brief tap that moves the object before
    closing is caught by the displacement.

    Args:
        plant: the finalized simulation plant (its body indices are read here).
        object_body: the object's body (a free body).
        finger_bodies: (left, right) finger bodies.
        palm_body: the palm body (its contacts are allowed).
        robot_bodies: every body of the robot (arm and gripper); those that are neither fingers
            nor palm make a forbidden contact.
        table_body: the table's body (or None).
        open_width: the open gripper's width, m.
        config: a :class:`~drake_dmp.grasp_outcome.GraspOutcomeConfig`.
    """

    def __init__(self, *, plant, object_body, finger_bodies, palm_body, robot_bodies, table_body=None,
                 open_width: float, config: GraspOutcomeConfig | None = None):
        super().__init__()
        config = GraspOutcomeConfig() if config is None else config
        config.validate()
        if not plant.is_finalized():
            raise ValueError("GraspOutcomeMonitor: the plant must be finalized")
        if not (math.isfinite(open_width) and open_width > 0):
            raise ValueError(f"GraspOutcomeMonitor: open_width must be > 0, got {open_width!r}")
        left, right = finger_bodies
        self._config = config
        self._object = int(object_body.index())
        self._left, self._right, self._palm = int(left.index()), int(right.index()), int(palm_body.index())
        self._forbidden = {int(b.index()) for b in robot_bodies} - {self._left, self._right, self._palm}
        self._robot = {int(b.index()) for b in robot_bodies}
        self._table = None if table_body is None else int(table_body.index())
        self._close_below = float(open_width) - config.closing_margin
        self._lift = float(config.lift_height)
        self._period = float(config.period)
        # Hydroelastic contact surfaces name geometries; map them to bodies once.
        self._body_of_geometry = {}
        for i in range(plant.num_bodies()):
            body = plant.get_body(type(object_body.index())(i))
            for geometry in plant.GetCollisionGeometriesForBody(body):
                self._body_of_geometry[geometry] = i
        self._contacts = self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults()))
        self._object_state = self.DeclareVectorInputPort("object_state", 13)
        self._command = self.DeclareVectorInputPort("gripper_command", 1)
        initial = np.zeros(len(OUTCOME_FIELDS))
        initial[_I["closing_time"]] = initial[_I["forbidden_contact_time"]] = -1.0
        self._xo = self.DeclareDiscreteState(initial)
        self._xr = self.DeclareDiscreteState(3)
        self._xf = self.DeclareDiscreteState(4)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=self._period, offset_sec=0.0, update=self._update)
        self.DeclareStateOutputPort("outcome", self._xo)
        self.DeclareStateOutputPort("contact_forces", self._xf)

    @property
    def config(self) -> GraspOutcomeConfig:
        return self._config

    def _initialize(self, context, discrete_state):
        x = eval_finite(self, self._object_state, context)
        discrete_state.get_mutable_vector(self._xr).SetFromVector(x[4:7])

    def _pairs(self, results):
        """(body A, body B, |f|) of every contact point or surface."""
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            f = info.contact_force()
            yield int(info.bodyA_index()), int(info.bodyB_index()), math.sqrt(float(f @ f))
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface, f = info.contact_surface(), info.F_Ac_W().translational()
            yield (self._body_of_geometry.get(surface.id_M(), -1), self._body_of_geometry.get(surface.id_N(), -1),
                   math.sqrt(float(f @ f)))

    def _update(self, context, discrete_state):
        o = context.get_discrete_state(self._xo).get_value().tolist()
        p0 = context.get_discrete_state(self._xr).get_value()
        x = eval_finite(self, self._object_state, context)
        command = float(eval_finite(self, self._command, context)[0])
        t = context.get_time()
        qx, qy = float(x[1]), float(x[2])
        norm = float(x[0] * x[0] + qx * qx + qy * qy + x[3] * x[3])
        tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy) / norm)))
        dx, dy, dz = float(x[4] - p0[0]), float(x[5] - p0[1]), float(x[6] - p0[2])
        if o[_I["closing_time"]] < 0.0:
            if command < self._close_below:
                o[_I["closing_time"]] = t
            else:
                o[_I["displacement_before_close"]] = max(o[_I["displacement_before_close"]],
                                                         math.sqrt(dx * dx + dy * dy + dz * dz))
                o[_I["tilt_before_close"]] = max(o[_I["tilt_before_close"]], tilt)
        left = right = False
        obj, robot, forbidden = self._object, self._robot, self._forbidden
        forces = [0.0, 0.0, 0.0, 0.0]  # left finger, right finger, palm, other robot bodies
        for a, b, f in self._pairs(self._contacts.Eval(context)):
            if a == obj or b == obj:
                other = b if a == obj else a
                if other == self._left:
                    left, forces[0] = True, forces[0] + f
                elif other == self._right:
                    right, forces[1] = True, forces[1] + f
                elif other == self._palm:
                    o[_I["palm_contact"]], forces[2] = 1.0, forces[2] + f
                elif other in forbidden:
                    forces[3] += f
                    if o[_I["forbidden_contact"]] == 0.0:
                        o[_I["forbidden_contact"]], o[_I["forbidden_contact_time"]] = 1.0, t
            elif self._table is not None and ((a == self._table and b in robot) or (b == self._table and a in robot)):
                o[_I["table_contact"]] = 1.0
        o[_I["left_finger_contact"]], o[_I["right_finger_contact"]] = float(left), float(right)
        o[_I["height"]] = dz
        o[_I["max_height"]] = max(o[_I["max_height"]], dz)
        held = o[_I["held_time"]] + self._period if (left and right and dz >= self._lift) else 0.0
        o[_I["held_time"]] = held
        o[_I["max_held_time"]] = max(o[_I["max_held_time"]], held)
        discrete_state.get_mutable_vector(self._xo).SetFromVector(o)
        discrete_state.get_mutable_vector(self._xf).SetFromVector(forces)
