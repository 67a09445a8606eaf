"""Time-driven sources for the scenarios: pushes on a robot, and a moving object.

* :class:`PerturbationSource` -- smooth external pushes (forces at a point of a body), for
  the plant's ``applied_spatial_force`` input (the paper's Sec. 3.3: the arm is pushed while
  compliant).
* :class:`ObjectMotionSource` -- the position and velocity of an object moving through
  waypoints (the paper's Sec. 3.2: the object moves, vision re-estimates it).

Both are functions of time only (no state, no inputs).
"""

import copy
import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_dmp.systems._ports import PortAccessors

from drake_dmp.minjerk import minimum_jerk

__all__ = [
    "PushConfig",
    "PerturbationSource",
    "push_envelope",
    "add_perturbation_source",
    "ObjectMotionConfig",
    "ObjectMotionSource",
]


def _vec3(value, where: str) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{where} must be 3 finite numbers, got {value!r}")
    return v


# ------------------------------------------------------------------ pushes


@dataclasses.dataclass
class PushConfig:
    """One push: force ``force_W`` (N, world frame) at point Bq of body B.

    The force is on during [t_start, t_start + duration), ramped up and down over ``ramp``
    seconds by half cosines, so it is C1 in time when ramp > 0 (2 ramp <= duration).
    """

    # Name of the body B that is pushed.
    body_name: str = ""
    # Model instance of the body, if the name alone is ambiguous ("" = search all).
    model_instance: str = ""
    t_start: float = 0.0
    duration: float = 0.0
    force_W: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Point of application Bq, measured from the body origin Bo, expressed in B.
    p_BoBq_B: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    ramp: float = 0.0


def _validate_push(push: PushConfig, i: int) -> None:
    where = f"pushes[{i}]"
    if not isinstance(push, PushConfig):
        raise ValueError(f"{where} must be a PushConfig, got {type(push).__name__}")
    if not np.isfinite(push.t_start):
        raise ValueError(f"{where}.t_start must be finite, got {push.t_start!r}")
    if not (np.isfinite(push.duration) and push.duration >= 0):
        raise ValueError(f"{where}.duration must be >= 0, got {push.duration!r}")
    if not (np.isfinite(push.ramp) and push.ramp >= 0):
        raise ValueError(f"{where}.ramp must be >= 0, got {push.ramp!r}")
    if 2 * push.ramp > push.duration:
        raise ValueError(f"{where}.ramp = {push.ramp} is more than half the duration "
                         f"{push.duration}")
    _vec3(push.force_W, f"{where}.force_W")
    _vec3(push.p_BoBq_B, f"{where}.p_BoBq_B")


def push_envelope(push: PushConfig, t: float) -> float:
    """The scale in [0, 1] of ``push.force_W`` at time t.

    0 outside [t_start, t_start + duration); 0.5 (1 - cos(pi s / ramp)) at s seconds from
    the start or from the end when s < ramp; 1 in between.
    """
    t0 = push.t_start
    t1 = push.t_start + push.duration
    if t < t0 or t >= t1:
        return 0.0
    s = min(t - t0, t1 - t)
    if s < push.ramp:
        return 0.5 * (1.0 - math.cos(math.pi * s / push.ramp))
    return 1.0


def _find_body(plant, push: PushConfig, i: int):
    bodies = [plant.get_body(BodyIndex(k)) for k in range(plant.num_bodies())]

    def scoped(body):
        return f"{plant.GetModelInstanceName(body.model_instance())}::{body.name()}"

    matches = [b for b in bodies if b.name() == push.body_name
               and (not push.model_instance
                    or plant.GetModelInstanceName(b.model_instance()) == push.model_instance)]
    if len(matches) == 1:
        return matches[0]
    available = ", ".join(scoped(b) for b in bodies)
    if not matches:
        raise ValueError(f"pushes[{i}].body_name: no body named {push.body_name!r}"
                         + (f" in model instance {push.model_instance!r}"
                            if push.model_instance else "")
                         + f"; available bodies (instance::body): {available}")
    raise ValueError(f"pushes[{i}].body_name {push.body_name!r} is ambiguous: "
                     f"{', '.join(scoped(b) for b in matches)}; set model_instance")


class PerturbationSource(PortAccessors, LeafSystem):
    """External pushes on the bodies of a MultibodyPlant, as a function of time.

    .. pydrake_system::

        name: PerturbationSource
        output_ports:
        - spatial_forces
        - force_W

    ``spatial_forces`` (list of ExternallyAppliedSpatialForce, one per active push) goes to
    ``plant.get_applied_spatial_force_input_port()``; ``force_W`` (3, N) is the sum of the
    forces currently applied, for logging. Each push applies ``push_envelope(push, t) *
    force_W`` (no moment about Bq) at the point Bq of its body. Bodies are looked up by name
    at construction.
    """

    def __init__(self, *, plant, pushes: list):
        super().__init__()
        pushes = list(pushes)
        for i, push in enumerate(pushes):
            _validate_push(push, i)
        self._pushes = copy.deepcopy(pushes)
        self._body_indices = [_find_body(plant, push, i).index()
                              for i, push in enumerate(pushes)]
        # [t_start, t_end) of every push: outside all of them (most steps) nothing is computed.
        self._windows = [(p.t_start, p.t_start + p.duration) for p in self._pushes]
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces,
            prerequisites_of_calc={self.time_ticket()})
        self.DeclareVectorOutputPort(
            "force_W", 3, self._calc_force_W, prerequisites_of_calc={self.time_ticket()})

    @property
    def pushes(self) -> list:
        return copy.deepcopy(self._pushes)

    def _any_active(self, t) -> bool:
        return any(t0 <= t < t1 for t0, t1 in self._windows)

    def _active(self, t):
        for push, body_index in zip(self._pushes, self._body_indices):
            scale = push_envelope(push, t)
            if scale != 0.0:
                yield push, body_index, scale * np.asarray(push.force_W, dtype=float)

    def _calc_spatial_forces(self, context, output):
        forces = []
        if not self._any_active(context.get_time()):
            output.set_value(forces)
            return
        for push, body_index, f_W in self._active(context.get_time()):
            force = ExternallyAppliedSpatialForce()
            force.body_index = body_index
            force.p_BoBq_B = np.asarray(push.p_BoBq_B, dtype=float)
            force.F_Bq_W = SpatialForce(tau=np.zeros(3), f=f_W)
            forces.append(force)
        output.set_value(forces)

    def _calc_force_W(self, context, output):
        total = np.zeros(3)
        if not self._any_active(context.get_time()):
            output.SetFromVector(total)
            return
        for _, _, f_W in self._active(context.get_time()):
            total += f_W
        output.SetFromVector(total)


def add_perturbation_source(builder: DiagramBuilder, *, plant, pushes: list,
                            name: str = "perturbation_source") -> PerturbationSource:
    """Adds a PerturbationSource and connects it to the plant's applied spatial force input."""
    source = builder.AddNamedSystem(name, PerturbationSource(plant=plant, pushes=pushes))
    builder.Connect(source.GetOutputPort("spatial_forces"),
                    plant.get_applied_spatial_force_input_port())
    return source


# ------------------------------------------------------------------ object motion


_PROFILES = ("minimum_jerk", "linear")


@dataclasses.dataclass
class ObjectMotionConfig:
    """An object moving through ``waypoints`` (m, world frame), reached at ``times`` (s).

    ``profile`` "minimum_jerk": each segment is a minimum-jerk move (zero velocity and
    acceleration at every waypoint); "linear": constant velocity on each segment. Before the
    first time the object rests at the first waypoint, after the last time at the last one.
    """

    waypoints: list[list[float]] = dataclasses.field(
        default_factory=lambda: [[0.13, -0.13, 0.14]])
    times: list[float] = dataclasses.field(default_factory=lambda: [0.0])
    profile: str = "minimum_jerk"


def _validate_motion(config: ObjectMotionConfig):
    if not isinstance(config, ObjectMotionConfig):
        raise ValueError(f"expected an ObjectMotionConfig, got {type(config).__name__}")
    if config.profile not in _PROFILES:
        raise ValueError(f"ObjectMotionConfig.profile must be one of {_PROFILES}, "
                         f"got {config.profile!r}")
    if len(config.waypoints) == 0:
        raise ValueError("ObjectMotionConfig.waypoints must not be empty")
    if len(config.times) != len(config.waypoints):
        raise ValueError(f"ObjectMotionConfig.times has {len(config.times)} entries but "
                         f"waypoints has {len(config.waypoints)}")
    waypoints = np.array([_vec3(w, f"ObjectMotionConfig.waypoints[{i}]")
                          for i, w in enumerate(config.waypoints)])
    times = np.asarray(config.times, dtype=float)
    if not np.all(np.isfinite(times)):
        raise ValueError(f"ObjectMotionConfig.times must be finite, got {config.times!r}")
    bad = np.flatnonzero(np.diff(times) <= 0)
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"ObjectMotionConfig.times must be strictly increasing: times[{i}] = "
                         f"{times[i]} >= times[{i + 1}] = {times[i + 1]}")
    return waypoints, times


class ObjectMotionSource(PortAccessors, LeafSystem):
    """The position and velocity of an object moving through waypoints, a function of time.

    .. pydrake_system::

        name: ObjectMotionSource
        output_ports:
        - p_WO
        - v_WO

    ``p_WO`` (3, m) and ``v_WO`` (3, m/s) of the object O in world W; see
    :class:`ObjectMotionConfig`. At ``times[i]`` the position is exactly ``waypoints[i]``.
    """

    def __init__(self, config: ObjectMotionConfig = None):
        super().__init__()
        config = ObjectMotionConfig() if config is None else config
        self._waypoints, self._times = _validate_motion(config)
        self._linear = config.profile == "linear"
        self.DeclareVectorOutputPort(
            "p_WO", 3, self._calc_p_WO, prerequisites_of_calc={self.time_ticket()})
        self.DeclareVectorOutputPort(
            "v_WO", 3, self._calc_v_WO, prerequisites_of_calc={self.time_ticket()})

    def evaluate(self, t: float) -> tuple:
        """(p_WO, v_WO) at time t, each (3,)."""
        times, waypoints = self._times, self._waypoints
        if t <= times[0]:
            return waypoints[0].copy(), np.zeros(3)
        if t >= times[-1]:
            return waypoints[-1].copy(), np.zeros(3)
        i = int(np.searchsorted(times, t, side="right")) - 1  # times[i] <= t < times[i+1]
        p0, p1 = waypoints[i], waypoints[i + 1]
        duration = times[i + 1] - times[i]
        s = t - times[i]
        if self._linear:
            v = (p1 - p0) / duration
            return p0 + v * s, v
        p, v, _ = minimum_jerk(p0, p1, duration=duration, t=[s])
        return p[0], v[0]

    def _calc_p_WO(self, context, output):
        output.SetFromVector(self.evaluate(context.get_time())[0])

    def _calc_v_WO(self, context, output):
        output.SetFromVector(self.evaluate(context.get_time())[1])
