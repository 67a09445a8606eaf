"""Time-driven sources for the scenarios: pushes on a robot, and a moving object.

* :class:`PerturbationSource` -- smooth external pushes (forces at a point of a body), for
  the plant's ``applied_spatial_force`` input (the paper's Sec. 3.3: the arm is pushed while
  compliant). A push can end where the pushed point is (beyond a plane) instead of at a time,
  and a push can follow the previous one (a guided push: up, across until the hand is on the
  other side, down).
* :class:`ObjectMotionSource` -- the position and velocity of an object moving through
  waypoints (the paper's Sec. 3.2: the object moves, vision re-estimates it).

Both are functions of time only (no state, no inputs), except a PerturbationSource with a push
that ends at a plane: it reads the plant's body poses and keeps the pushes' windows in its state.
"""

import copy
import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem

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

    Ended by distance: with a nonzero (unit) ``end_normal_W`` n the push ends once the point
    Bq is beyond the plane n . p_WBq >= ``end_offset`` (m): from the first check (every
    ``check_period`` of the :class:`PerturbationSource`, after the ramp up) that finds it there,
    the force ramps down over ``ramp``; ``duration`` is then the timeout (the push ends at
    t_start + duration if Bq never gets there). ``follows_previous``: the push keeps its offset
    from the end of the previous push of the list (its window moves earlier by as much as an
    earlier end of that one at its plane; with t_start = previous end - ramp it starts as the
    previous one ramps down).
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
    # Ends once n . p_WBq >= end_offset for this unit n (world frame); [0, 0, 0]: ends at t_start + duration.
    end_normal_W: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    end_offset: float = 0.0
    # Moves with the end of the previous push of the list (see above).
    follows_previous: bool = False

    @property
    def ends_at_plane(self) -> bool:
        """True when the push ends where Bq is (a nonzero ``end_normal_W``)."""
        return any(v != 0.0 for v in self.end_normal_W)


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
    normal = _vec3(push.end_normal_W, f"{where}.end_normal_W")
    if push.ends_at_plane and abs(float(np.linalg.norm(normal)) - 1.0) > 1e-9:
        raise ValueError(f"{where}.end_normal_W must be a unit vector (or zero: the push ends at its time), got "
                         f"{push.end_normal_W!r}")
    if not np.isfinite(push.end_offset):
        raise ValueError(f"{where}.end_offset must be finite, got {push.end_offset!r}")
    if push.follows_previous and i == 0:
        raise ValueError(f"{where}.follows_previous: the first push has no previous push to follow")


def push_envelope(push: PushConfig, t: float) -> float:
    """The scale in [0, 1] of ``push.force_W`` at time t.

    0 outside [t_start, t_start + duration); 0.5 (1 - cos(pi s / ramp)) at s seconds from
    the start or from the end when s < ramp; 1 in between.
    """
    return _envelope(push.t_start, push.t_start + push.duration, push.ramp, t)


def _envelope(t0: float, t1: float, ramp: float, t: float) -> float:
    """:func:`push_envelope` of the window [t0, t1)."""
    if t < t0 or t >= t1:
        return 0.0
    s = min(t - t0, t1 - t)
    if s < ramp:
        return 0.5 * (1.0 - math.cos(math.pi * s / ramp))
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


_ZERO3 = np.zeros(3)


class PerturbationSource(PortAccessors, LeafSystem):
    """External pushes on the bodies of a MultibodyPlant, as a function of time (and, for a push
    that ends at a plane, of where the pushed point is).

    .. pydrake_system::

        name: PerturbationSource
        input_ports:
        - body_poses (only with a push that ends at a plane)
        output_ports:
        - spatial_forces
        - force_W

    ``spatial_forces`` (list of ExternallyAppliedSpatialForce, one per active push) goes to
    ``plant.get_applied_spatial_force_input_port()``; ``force_W`` (3, N) is the sum of the
    forces currently applied, for logging. Each push applies ``envelope(t) * force_W`` (no
    moment about Bq) at the point Bq of its body, the envelope of :func:`push_envelope` over the
    push's window. Bodies are looked up by name at construction.

    Without a push that ends at a plane (:attr:`PushConfig.ends_at_plane`) the windows are
    [t_start, t_start + duration) and the system has no input, no state and no event. With one:

    * ``body_poses`` (abstract, list of RigidTransform X_WB indexed by body index): the plant's
      ``get_body_poses_output_port()`` (:func:`add_perturbation_source` connects it).
    * Discrete state (one group, 3 n entries for n pushes): the windows' starts [t0_i], ends
      [t1_i] and whether push i reached its plane [r_i] (0 / 1); initially t0_i = t_start,
      t1_i = t_start + duration, r_i = 0.
    * A periodic discrete update every ``check_period`` s: for each push that ends at a plane,
      not yet ended, after its ramp up (t0 + ramp <= t < t1 - ramp): if n . p_WBq >= end_offset,
      t1 = t + ramp (the force ramps down from now), r = 1, and every following push
      (``follows_previous``, in a chain) moves by the change of the end of the one it follows.
      Nothing to check (every other step): ``DidNothing``; the body poses are read only then.
      A non-finite pose never reaches the plane (the push runs to its timeout).

    The outputs depend on time and that state only (no direct feedthrough from body_poses).
    Outside [earliest start, latest nominal end] of all pushes (a push that follows another one
    only moves earlier) they are zero without reading anything.
    """

    def __init__(self, *, plant, pushes: list, check_period: float = 0.005):
        super().__init__()
        pushes = list(pushes)
        for i, push in enumerate(pushes):
            _validate_push(push, i)
        if not (np.isfinite(check_period) and check_period > 0):
            raise ValueError(f"PerturbationSource: check_period must be > 0, got {check_period!r}")
        self._pushes = copy.deepcopy(pushes)
        self._body_indices = [_find_body(plant, push, i).index()
                              for i, push in enumerate(pushes)]
        self._forces_W = [np.asarray(p.force_W, dtype=float) for p in self._pushes]
        self._points = [np.asarray(p.p_BoBq_B, dtype=float) for p in self._pushes]
        # [t_start, t_end) of every push, as planned (a push that ends at its plane ends earlier; its followers
        # move with it, earlier only).
        self._windows = [(p.t_start, p.t_start + p.duration) for p in self._pushes]
        self._span = (min((w[0] for w in self._windows), default=0.0),
                      max((w[1] for w in self._windows), default=0.0))
        self._planes = [i for i, p in enumerate(self._pushes) if p.ends_at_plane]
        self._state_index = None
        prerequisites = {self.time_ticket()}
        if self._planes:
            self._poses = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
            n = len(self._pushes)
            initial = np.concatenate([[w[0] for w in self._windows], [w[1] for w in self._windows], np.zeros(n)])
            self._state_index = self.DeclareDiscreteState(initial)
            self.DeclarePeriodicDiscreteUpdateEvent(period_sec=float(check_period), offset_sec=0.0,
                                                    update=self._check_planes)
            prerequisites.add(self.discrete_state_ticket(self._state_index))
        self.check_period = float(check_period)
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces,
            prerequisites_of_calc=prerequisites)
        self.DeclareVectorOutputPort(
            "force_W", 3, self._calc_force_W, prerequisites_of_calc=prerequisites)

    @property
    def pushes(self) -> list:
        return copy.deepcopy(self._pushes)

    @property
    def ends_at_plane(self) -> bool:
        """True when a push ends at a plane (the system then has the ``body_poses`` input and state)."""
        return bool(self._planes)

    def windows(self, context) -> list:
        """[(t0, t1)] of every push in ``context`` (as planned without a push that ends at a plane)."""
        return [(float(t0), float(t1)) for t0, t1 in self._current_windows(context)]

    def reached_plane(self, context) -> list:
        """For every push: True once it ended at its plane (False for pushes that end at their time)."""
        if self._state_index is None:
            return [False] * len(self._pushes)
        x = context.get_discrete_state(self._state_index).get_value()
        n = len(self._pushes)
        return [bool(x[2 * n + i] > 0.5) for i in range(n)]

    def _check_planes(self, context, discrete_state):
        t = context.get_time()
        if not self._span[0] <= t < self._span[1]:
            return EventStatus.DidNothing()
        n = len(self._pushes)
        x = context.get_discrete_state(self._state_index).get_value()
        due = [i for i in self._planes if x[2 * n + i] < 0.5 and x[i] + self._pushes[i].ramp <= t
               < x[n + i] - self._pushes[i].ramp]
        if not due:
            return EventStatus.DidNothing()
        poses = self._poses.Eval(context)
        new, changed = np.array(x), False
        for i in due:
            push = self._pushes[i]
            p_WBq = poses[int(self._body_indices[i])].multiply(self._points[i])
            if not float(np.dot(push.end_normal_W, p_WBq)) >= push.end_offset:  # NaN: not reached
                continue
            shift = (t + push.ramp) - new[n + i]
            new[n + i] += shift
            new[2 * n + i] = 1.0
            j = i + 1
            while j < n and self._pushes[j].follows_previous:
                new[j] += shift
                new[n + j] += shift
                j += 1
            changed = True
        if not changed:
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(new)
        return EventStatus.Succeeded()

    def _current_windows(self, context):
        if self._state_index is None:
            return self._windows
        x = context.get_discrete_state(self._state_index).get_value().tolist()  # floats: cheaper than numpy's
        n = len(self._pushes)
        return list(zip(x[:n], x[n:2 * n]))

    def _active(self, context):
        t = context.get_time()
        if not self._span[0] <= t < self._span[1]:
            return
        for push, p_BoBq_B, body_index, f_W, (t0, t1) in zip(self._pushes, self._points, self._body_indices,
                                                             self._forces_W, self._current_windows(context)):
            if t0 <= t < t1:
                scale = _envelope(t0, t1, push.ramp, t)
                if scale != 0.0:
                    yield p_BoBq_B, body_index, scale * f_W

    def _calc_spatial_forces(self, context, output):
        forces = []
        for p_BoBq_B, body_index, f_W in self._active(context):
            force = ExternallyAppliedSpatialForce()
            force.body_index = body_index
            force.p_BoBq_B = p_BoBq_B
            force.F_Bq_W = SpatialForce(tau=_ZERO3, f=f_W)
            forces.append(force)
        output.set_value(forces)

    def _calc_force_W(self, context, output):
        total = np.zeros(3)
        for _, _, f_W in self._active(context):
            total += f_W
        output.SetFromVector(total)


def add_perturbation_source(builder: DiagramBuilder, *, plant, pushes: list,
                            name: str = "perturbation_source") -> PerturbationSource:
    """Adds a PerturbationSource and connects it to the plant's applied spatial force input (and,
    when a push ends at a plane, the plant's body poses to its ``body_poses`` input)."""
    source = builder.AddNamedSystem(name, PerturbationSource(plant=plant, pushes=pushes))
    builder.Connect(source.GetOutputPort("spatial_forces"),
                    plant.get_applied_spatial_force_input_port())
    if source.ends_at_plane:
        builder.Connect(plant.get_body_poses_output_port(), source.GetInputPort("body_poses"))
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

    @classmethod
    def resting_at(cls, p_WO) -> "ObjectMotionConfig":
        """An object that rests at ``p_WO`` (3 numbers, m) the whole time."""
        return cls(waypoints=[[float(x) for x in p_WO]], times=[0.0])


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
