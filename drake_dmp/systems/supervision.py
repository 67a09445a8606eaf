"""Supervision of a vision-guided reach (Forte et al. 2012, Sec. 3.2): walk until the object is
inside the learned workspace, then reach; and the small helpers that scenario needs; and the
primitive selection and grasp of Sec. 3.3.

* :class:`ReachSupervisor` -- the discrete mode WALK -> REACH -> DONE. While walking it holds
  the DMP (its ``hold`` output goes to ``DmpSystem.restart``) and lets the stepping pattern
  step; it switches to REACH when the vision estimate is inside the training box (shrunk by a
  margin) and the GPR's normalized variance is below a threshold, and the base stands; DONE
  when the DMP's phase has decayed (the reach has ended: grasp).
* :class:`SteppingPattern` -- a scripted, smooth walking pattern of the planar base joints
  (x, y, yaw): steps of fixed duration separated by pauses, each step a minimum-jerk move of
  at most ``step_length`` and ``max_turn``, aimed (from the latest vision estimate) at putting
  the object at a target point of the chest frame.
* :class:`PointInBodyFrame` -- p_BO = X_WB^-1 p_WO: an object's position in a body frame
  (the vision of a walking robot reports the object in its CHEST frame).
* :class:`PrimitiveSelector` and :class:`GraspMonitor` (Sec. 3.3) -- which of two movement
  primitives is active (the side of a plane through the object the end effector is on, with
  hysteresis), and the gripper closing at the end of the reach.
* :class:`VisionFaultSchedule` -- scripted camera faults for :class:`~drake_dmp.systems.vision.
  NoisyVision`: forces a dropout or an outlier on chosen frames by overriding the uniform
  draws that decide them, and passes the random draws through otherwise.

No randomness inside a Calc; every decision is a discrete update of declared state.
"""


import copy
import dataclasses
import enum
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drake_dmp.systems._ports import PortAccessors, eval_finite

__all__ = [
    "WALK",
    "REACH",
    "DONE",
    "ReachMode",
    "ReachSupervisorConfig",
    "ReachSupervisor",
    "SteppingPatternConfig",
    "SteppingPattern",
    "plan_step",
    "PointInBodyFrame",
    "VisionFaultSchedule",
    "PrimitiveSelector",
    "GraspMonitor",
    "add_primitive_selector",
    "add_grasp_monitor",
]

class ReachMode(enum.IntEnum):
    """Modes of :class:`ReachSupervisor` (the value of its ``mode`` output and of its state's
    first entry): walk towards the object, reach for it, done (grasped). As an ``IntEnum`` each
    compares equal to the logged value (``ReachMode(int(x)).name`` names a logged sample)."""

    WALK = 0
    REACH = 1
    DONE = 2


WALK, REACH, DONE = ReachMode.WALK, ReachMode.REACH, ReachMode.DONE


def _vec(value, n: int, where: str) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{where} must be {n} finite numbers, got {value!r}")
    return v


def _positive(value, where: str) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{where} must be > 0, got {value!r}")
    return float(value)


# ---------------------------------------------------------------------------------------------
# Supervisor.


@dataclasses.dataclass
class ReachSupervisorConfig:
    """When the supervisor reaches and when it is done. Lengths in metres, in the frame of the
    vision estimate (the CHEST frame of the robot).

    Attributes:
        box_lo, box_hi: the training box (the end points of the demonstrations).
        inside_margin: the estimate must lie this far inside the box (m) to reach.
        variance_threshold: and the GPR's normalized variance must be at most this.
        done_phase: REACH -> DONE when the DMP phase x drops below this.
        period: how often the rule is evaluated (s).
        offset: time of the first evaluation (s).
    """

    box_lo: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    box_hi: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    inside_margin: float = 0.0
    variance_threshold: float = 0.2
    done_phase: float = 0.05
    period: float = 0.01
    offset: float = 0.005


def _validate_supervisor(config: ReachSupervisorConfig):
    if not isinstance(config, ReachSupervisorConfig):
        raise ValueError(f"expected a ReachSupervisorConfig, got {type(config).__name__}")
    lo = _vec(config.box_lo, 3, "ReachSupervisorConfig.box_lo")
    hi = _vec(config.box_hi, 3, "ReachSupervisorConfig.box_hi")
    m = float(config.inside_margin)
    if not (math.isfinite(m) and m >= 0):
        raise ValueError(f"ReachSupervisorConfig.inside_margin must be >= 0, got {m!r}")
    if np.any(hi - lo <= 2 * m):
        raise ValueError(f"ReachSupervisorConfig: the box {lo} .. {hi} shrunk by inside_margin {m} "
                         "is empty")
    if not (0 < config.variance_threshold <= 1):
        raise ValueError("ReachSupervisorConfig.variance_threshold must be in (0, 1], got "
                         f"{config.variance_threshold!r}")
    if not (0 < config.done_phase < 1):
        raise ValueError(f"ReachSupervisorConfig.done_phase must be in (0, 1), got {config.done_phase!r}")
    _positive(config.period, "ReachSupervisorConfig.period")
    if not (math.isfinite(config.offset) and config.offset >= 0):
        raise ValueError(f"ReachSupervisorConfig.offset must be >= 0, got {config.offset!r}")
    return lo + m, hi - m


class ReachSupervisor(PortAccessors, LeafSystem):
    """WALK until the object is inside what was learned, then REACH, then DONE.

    .. pydrake_system::

        name: ReachSupervisor
        input_ports:
        - p_CO_estimated
        - variance
        - stepping
        - phase
        output_ports:
        - mode
        - walk
        - hold

    Inputs: ``p_CO_estimated`` (3): the vision estimate of the object in the robot's frame;
    ``variance`` (1): the GPR's normalized variance at that query; ``stepping`` (1): 1 while
    the base is in the middle of a step (:class:`SteppingPattern`); ``phase`` (1): the DMP's
    phase x.

    Discrete state ``[mode, t_reach, t_done]`` (times NaN until they happen), updated every
    ``period``:

    * WALK -> REACH when the estimate is inside ``[box_lo + inside_margin, box_hi -
      inside_margin]``, ``variance <= variance_threshold`` and ``stepping <= 0.5`` (the robot
      stands: a step is never cut short);
    * REACH -> DONE when ``phase < done_phase``;
    * DONE stays.

    Outputs (from the state, no feedthrough): ``mode``; ``walk`` = 1 in WALK (the stepping
    pattern may start steps); ``hold`` = 1 in WALK (hold the DMP at its start: connect to
    ``DmpSystem.restart``).
    """

    def __init__(self, config: ReachSupervisorConfig):
        super().__init__()
        self._lo, self._hi = _validate_supervisor(config)
        self._config = copy.deepcopy(config)
        self._p_port = self.DeclareVectorInputPort("p_CO_estimated", 3)
        self._variance_port = self.DeclareVectorInputPort("variance", 1)
        self._stepping_port = self.DeclareVectorInputPort("stepping", 1)
        self._phase_port = self.DeclareVectorInputPort("phase", 1)
        self._state_index = self.DeclareDiscreteState(BasicVector([float(WALK), np.nan, np.nan]))
        state = {self.discrete_state_ticket(self._state_index)}
        self.DeclareVectorOutputPort("mode", 1, self._calc_mode, prerequisites_of_calc=state)
        self.DeclareVectorOutputPort("walk", 1, self._calc_walk, prerequisites_of_calc=state)
        self.DeclareVectorOutputPort("hold", 1, self._calc_walk, prerequisites_of_calc=state)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=config.period, offset_sec=config.offset,
                                                update=self._update)

    @property
    def config(self) -> ReachSupervisorConfig:
        return copy.deepcopy(self._config)

    def inside(self, p) -> bool:
        """Whether ``p`` lies in the shrunk training box (the box half of the rule)."""
        p = np.asarray(p, dtype=float)
        return bool(np.all(p >= self._lo) and np.all(p <= self._hi))

    def _mode(self, context) -> int:
        return int(context.get_discrete_state(self._state_index).GetAtIndex(0))

    def _calc_mode(self, context, output):
        output.SetFromVector([float(self._mode(context))])

    def _calc_walk(self, context, output):
        output.SetFromVector([1.0 if self._mode(context) == WALK else 0.0])

    def _update(self, context, discrete_state):
        state = context.get_discrete_state(self._state_index).CopyToVector()
        mode, t = int(state[0]), context.get_time()
        if mode == WALK:
            variance = float(eval_finite(self, self._variance_port, context)[0])
            if (self.inside(eval_finite(self, self._p_port, context)) and variance <= self._config.variance_threshold
                    and not eval_finite(self, self._stepping_port, context)[0] > 0.5):
                state[0], state[1] = REACH, t
            else:
                return EventStatus.DidNothing()
        elif mode == REACH:
            if eval_finite(self, self._phase_port, context)[0] < self._config.done_phase:
                state[0], state[2] = DONE, t
            else:
                return EventStatus.DidNothing()
        else:
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(state)
        return EventStatus.Succeeded()


# ---------------------------------------------------------------------------------------------
# Stepping pattern.


@dataclasses.dataclass
class SteppingPatternConfig:
    """A predefined walking pattern of the planar base (x, y, yaw). Metres, radians, seconds.

    Attributes:
        step_duration: duration of one step (a minimum-jerk move of the base).
        pause_duration: standing time between steps (double support); the pattern also starts
            with one pause. The cycle is step_duration + pause_duration.
        step_length: largest translation of the waist per step.
        max_turn: largest yaw change per step (rad).
        min_step: no step is taken when the planned translation is below this and the turn
            below ``min_step`` rad.
        target_C: where the object should end up in the CHEST frame (e.g. the centre of the
            learned workspace); only its x and y matter (the base moves in the plane).
        p_CW: the waist (the base's yaw axis) in the CHEST frame.
    """

    step_duration: float = 0.5
    pause_duration: float = 0.15
    step_length: float = 0.05
    max_turn: float = 0.15
    min_step: float = 0.002
    target_C: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    p_CW: list[float] = dataclasses.field(default_factory=lambda: [-0.035, 0.0, -0.125])


def _validate_stepping(config: SteppingPatternConfig) -> None:
    if not isinstance(config, SteppingPatternConfig):
        raise ValueError(f"expected a SteppingPatternConfig, got {type(config).__name__}")
    for name in ("step_duration", "step_length", "max_turn", "min_step"):
        _positive(getattr(config, name), f"SteppingPatternConfig.{name}")
    if not (math.isfinite(config.pause_duration) and config.pause_duration > 0):
        raise ValueError("SteppingPatternConfig.pause_duration must be > 0, got "
                         f"{config.pause_duration!r}")
    _vec(config.target_C, 3, "SteppingPatternConfig.target_C")
    _vec(config.p_CW, 3, "SteppingPatternConfig.p_CW")


def _rot2(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def plan_step(config: SteppingPatternConfig, base, p_CO) -> np.ndarray:
    """The base pose (x, y, yaw) after one step from ``base`` towards ``p_CO`` (CHEST frame).

    The turn brings the bearing of the object seen from the waist to the bearing of
    ``target_C`` (clipped to ``max_turn``); the translation d (in the chest frame before the
    step) then puts the object at ``target_C`` after the turn about the waist,
    d = (p - w) - R(dpsi) (c - w) in the plane (w the waist, c the target), clipped to
    ``step_length``. The waist moves by R(yaw) d in world. Returns ``base`` unchanged when the
    step would be smaller than ``min_step``.
    """
    base = np.asarray(base, dtype=float)
    p = np.asarray(p_CO, dtype=float)[:2]
    c = np.asarray(config.target_C, dtype=float)[:2]
    w = np.asarray(config.p_CW, dtype=float)[:2]
    bearing = math.atan2(p[1] - w[1], p[0] - w[0]) - math.atan2(c[1] - w[1], c[0] - w[0])
    bearing = (bearing + math.pi) % (2 * math.pi) - math.pi
    turn = float(np.clip(bearing, -config.max_turn, config.max_turn))
    d = (p - w) - _rot2(turn) @ (c - w)
    length = float(np.linalg.norm(d))
    if length > config.step_length:
        d *= config.step_length / length
        length = config.step_length
    if length < config.min_step and abs(turn) < config.min_step:
        return base.copy()
    xy = base[:2] + _rot2(base[2]) @ d
    return np.array([xy[0], xy[1], base[2] + turn])


class SteppingPattern(PortAccessors, LeafSystem):
    """A scripted, smooth stepping pattern for the planar base joints (x, y, yaw).

    .. pydrake_system::

        name: SteppingPattern
        input_ports:
        - walk
        - p_CO_estimated
        output_ports:
        - q_base_desired
        - v_base_desired
        - stepping
        - step_count

    At every cycle start t_k = pause_duration + k (step_duration + pause_duration), if
    ``walk`` > 0.5, a new step starts from the last commanded pose towards the pose of
    :func:`plan_step` for the current ``p_CO_estimated`` (the object tracked by vision);
    otherwise the base stands. During a step the desired pose is the minimum-jerk
    interpolation (zero velocity and acceleration at both ends), so the reference is C2 in
    time; between steps it is constant.

    Discrete state ``[t_start, start (3), goal (3), step_count]``. Outputs
    ``q_base_desired`` (3), ``v_base_desired`` (3) (functions of time and state),
    ``stepping`` (1: 1 while t is inside a step), ``step_count`` (1).
    """

    def __init__(self, config: SteppingPatternConfig, *, initial_base=(0.0, 0.0, 0.0)):
        super().__init__()
        _validate_stepping(config)
        self._config = copy.deepcopy(config)
        base = _vec(initial_base, 3, "SteppingPattern initial_base")
        self._walk_port = self.DeclareVectorInputPort("walk", 1)
        self._p_port = self.DeclareVectorInputPort("p_CO_estimated", 3)
        self._state_index = self.DeclareDiscreteState(
            BasicVector(np.concatenate(([-np.inf], base, base, [0.0]))))
        tickets = {self.discrete_state_ticket(self._state_index), self.time_ticket()}
        self.DeclareVectorOutputPort("q_base_desired", 3, self._calc_q, prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("v_base_desired", 3, self._calc_v, prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("stepping", 1, self._calc_stepping, prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort(
            "step_count", 1, self._calc_count,
            prerequisites_of_calc={self.discrete_state_ticket(self._state_index)})
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=config.step_duration + config.pause_duration,
            offset_sec=config.pause_duration, update=self._cycle)

    @property
    def config(self) -> SteppingPatternConfig:
        return copy.deepcopy(self._config)

    def _state(self, context):
        s = context.get_discrete_state(self._state_index).CopyToVector()
        return s[0], s[1:4], s[4:7], s[7]

    def _profile(self, context):
        t0, start, goal, _ = self._state(context)
        T = self._config.step_duration
        u = (context.get_time() - t0) / T
        if not (0.0 < u < 1.0):
            return (goal if u >= 1.0 else start), np.zeros(3), False
        s = u ** 3 * (10 - 15 * u + 6 * u * u)
        sd = 30 * u * u * (1 - u) ** 2 / T
        return start + s * (goal - start), sd * (goal - start), True

    def _calc_q(self, context, output):
        output.SetFromVector(self._profile(context)[0])

    def _calc_v(self, context, output):
        output.SetFromVector(self._profile(context)[1])

    def _calc_stepping(self, context, output):
        output.SetFromVector([1.0 if self._profile(context)[2] else 0.0])

    def _calc_count(self, context, output):
        output.SetFromVector([self._state(context)[3]])

    def _cycle(self, context, discrete_state):
        if not eval_finite(self, self._walk_port, context)[0] > 0.5:
            return EventStatus.DidNothing()
        _, _, goal, count = self._state(context)
        new_goal = plan_step(self._config, goal, eval_finite(self, self._p_port, context))
        if np.array_equal(new_goal, goal):
            return EventStatus.DidNothing()
        state = np.concatenate(([context.get_time()], goal, new_goal, [count + 1]))
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(state)
        return EventStatus.Succeeded()


# ---------------------------------------------------------------------------------------------
# Object in a body frame.


class PointInBodyFrame(PortAccessors, LeafSystem):
    """The position of a point O in the frame of body B: p_BO = X_WB^-1 p_WO.

    .. pydrake_system::

        name: PointInBodyFrame
        input_ports:
        - body_poses
        - p_WO
        output_ports:
        - p_BO

    Connect ``body_poses`` to ``plant.get_body_poses_output_port()``; ``p_WO`` (3) is the
    point in world (e.g. an :class:`~drake_dmp.systems.sources.ObjectMotionSource`).
    """

    def __init__(self, plant, body):
        super().__init__()
        if isinstance(body, str):
            body = plant.GetBodyByName(body)
        self._body_index = int(body.index())
        self._poses_port = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._p_port = self.DeclareVectorInputPort("p_WO", 3)
        self.DeclareVectorOutputPort(
            "p_BO", 3, self._calc,
            prerequisites_of_calc={self._poses_port.ticket(), self._p_port.ticket()})

    def _calc(self, context, output):
        X_WB = self._poses_port.Eval(context)[self._body_index]
        output.SetFromVector(X_WB.inverse().multiply(eval_finite(self, self._p_port, context)))


# ---------------------------------------------------------------------------------------------
# Scripted vision faults.


class VisionFaultSchedule(PortAccessors, LeafSystem):
    """Forces dropouts and outliers on chosen frames of a NoisyVision.

    .. pydrake_system::

        name: VisionFaultSchedule
        input_ports:
        - uniform_in
        output_ports:
        - uniform

    NoisyVision drops frame k when ``uniform[0] < dropout_probability`` and adds an outlier
    when ``uniform[1] < outlier_probability``. This system sits between the uniform
    RandomSource (``uniform_in``, 2) and the vision's ``uniform`` input: at the frame times
    t = k * period it outputs 0 in component 0 for k in ``dropped_frames`` and 0 in component
    1 for k in ``outlier_frames`` (0 is below any positive probability), and the random draws
    otherwise, so scheduled and random faults combine. ``uniform_in`` unconnected means 1
    (no random faults). The frame index is round(t / period).
    """

    def __init__(self, *, period: float, dropped_frames=(), outlier_frames=()):
        super().__init__()
        self._period = _positive(period, "VisionFaultSchedule period")
        for name, frames in (("dropped_frames", dropped_frames), ("outlier_frames", outlier_frames)):
            if any(int(k) != k or k < 0 for k in frames):
                raise ValueError(f"VisionFaultSchedule.{name} must be frame indices >= 0, got {frames!r}")
        self._dropped = frozenset(int(k) for k in dropped_frames)
        self._outliers = frozenset(int(k) for k in outlier_frames)
        self._in_port = self.DeclareVectorInputPort("uniform_in", 2)
        self.DeclareVectorOutputPort("uniform", 2, self._calc,
                                     prerequisites_of_calc={self.time_ticket(), self._in_port.ticket()})

    @property
    def dropped_frames(self) -> tuple:
        return tuple(sorted(self._dropped))

    @property
    def outlier_frames(self) -> tuple:
        return tuple(sorted(self._outliers))

    def _calc(self, context, output):
        u = (eval_finite(self, self._in_port, context).copy() if self._in_port.HasValue(context)
             else np.ones(2))
        k = int(round(context.get_time() / self._period))
        if k in self._dropped:
            u[0] = 0.0
        if k in self._outliers:
            u[1] = 0.0
        output.SetFromVector(u)


# ---------------------------------------------------------------------------------------------
# Switching between two movement primitives (Sec. 3.3): which side of an object, and the grasp.


class PrimitiveSelector(PortAccessors, LeafSystem):
    """Which of two movement primitives is active: the side of a plane the end effector is on.

    .. pydrake_system::

        name: PrimitiveSelector
        input_ports:
        - p_WE
        - <span style="color:gray">enable</span>
        output_ports:
        - primitive
        - switch_count

    The plane passes through ``p_WO`` with unit normal ``normal_W`` (default +y: the object's
    x-z plane, Sec. 3.3's right (y < y_O) and left sides). With d = (p_WE - p_WO) . normal_W,
    primitive 0 is the side d < 0, primitive 1 the side d >= 0.

    Discrete state [primitive, switch_count]. At initialization ``primitive`` is the side of
    ``p_WE``; then, at t = offset + k ``period``, while ``enable`` > 0.5 (unconnected:
    always), it changes to the other side once the end effector is more than ``hysteresis``
    past the plane (d > hysteresis from side 0, d < -hysteresis from side 1), counting the
    switches. With a stiffness switcher's mode as ``enable`` the side is decided only while
    the arm is pushed, i.e. while a new movement is being computed: while reaching, the plan
    is fixed (and the grasp point ends on the plane) and so is the primitive.

    If only a sampled query reads ``primitive``, decide once per query, one plant step before
    it (``period`` = the query period, ``offset`` = the query period - the plant step): the
    query at t = k period then sees the side at t - 1 step, as it would with a check every
    step, for one Python call per query instead of one per step.

    Args:
        p_WO: a point of the plane (3).
        normal_W: its normal (3, normalized here).
        hysteresis: m, >= 0.
        period, offset: of the periodic decision, s (> 0, >= 0).
        initial_primitive: the default state (other systems' initialization events may read
            ``primitive`` before this system's own one has run: give the start's side).
    """

    def __init__(self, *, p_WO, normal_W=(0.0, 1.0, 0.0), hysteresis: float = 0.01,
                 period: float = 0.001, offset: float = 0.0, initial_primitive: int = 0):
        super().__init__()
        self._o = [float(v) for v in _vec(p_WO, 3, "PrimitiveSelector p_WO")]
        n = _vec(normal_W, 3, "PrimitiveSelector normal_W")
        if not np.linalg.norm(n) > 0:
            raise ValueError("PrimitiveSelector normal_W must not be zero")
        self._n = [float(v) for v in n / np.linalg.norm(n)]
        self._h = float(hysteresis)
        if not (math.isfinite(self._h) and self._h >= 0 and math.isfinite(period) and period > 0
                and math.isfinite(offset) and offset >= 0):
            raise ValueError("PrimitiveSelector: hysteresis must be >= 0, period > 0 and "
                             f"offset >= 0, got {hysteresis!r}, {period!r}, {offset!r}")
        if initial_primitive not in (0, 1):
            raise ValueError(f"PrimitiveSelector initial_primitive must be 0 or 1, got {initial_primitive!r}")
        self._p = self.DeclareVectorInputPort("p_WE", 3)
        self._enable = self.DeclareVectorInputPort("enable", 1)
        self._xd = self.DeclareDiscreteState(BasicVector([float(initial_primitive), 0.0]))
        self.DeclareVectorOutputPort(
            "primitive", 1, lambda c, o: o.SetAtIndex(0, c.get_discrete_state(self._xd)[0]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "switch_count", 1, lambda c, o: o.SetAtIndex(0, c.get_discrete_state(self._xd)[1]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=float(period), offset_sec=float(offset),
                                                update=self._update)

    def distance(self, p_WE) -> float:
        """d, the signed distance of ``p_WE`` from the plane (m)."""
        o, n = self._o, self._n
        return n[0] * (p_WE[0] - o[0]) + n[1] * (p_WE[1] - o[1]) + n[2] * (p_WE[2] - o[2])

    def side(self, p_WE) -> int:
        """The side of ``p_WE`` without hysteresis: 0 (d < 0) or 1."""
        return 0 if self.distance(p_WE) < 0.0 else 1

    def _initialize(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._xd).SetFromVector(
            [float(self.side(eval_finite(self, self._p, context))), 0.0])
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        enable = self._enable
        if enable.HasValue(context) and not eval_finite(self, enable, context)[0] > 0.5:
            return EventStatus.DidNothing()
        index, count = context.get_discrete_state(self._xd).get_value()
        d = self.distance(eval_finite(self, self._p, context))
        if index == 0 and d > self._h:
            index = 1
        elif index == 1 and d < -self._h:
            index = 0
        else:
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self._xd).SetFromVector([float(index), count + 1.0])
        return EventStatus.Succeeded()


class GraspMonitor(PortAccessors, LeafSystem):
    """Closes the gripper at the end of a reach.

    .. pydrake_system::

        name: GraspMonitor
        input_ports:
        - p_WE
        - v_WE
        - mode
        output_ports:
        - gripper_closed
        - grasp

    Every ``period``: if the gripper is open, the stiffness ``mode`` is HIGH (<= 0.5), the
    grasp point ``p_WE`` is within ``tolerance`` (m) of ``p_grasp`` and slower than ``speed``
    (m/s, ||v_WE||), the gripper closes (and stays closed). Discrete state [closed, t_closed,
    error_at_close (m)]; ``gripper_closed`` (1) is the flag, ``grasp`` (3) the whole state
    (t_closed and the error NaN until closed).
    """

    def __init__(self, *, p_grasp, tolerance: float, speed: float, period: float = 0.01):
        super().__init__()
        self._p_grasp = _vec(p_grasp, 3, "GraspMonitor p_grasp")
        self._tol = _positive(tolerance, "GraspMonitor tolerance")
        self._speed = _positive(speed, "GraspMonitor speed")
        self._p = self.DeclareVectorInputPort("p_WE", 3)
        self._v = self.DeclareVectorInputPort("v_WE", 3)
        self._mode = self.DeclareVectorInputPort("mode", 1)
        self._xd = self.DeclareDiscreteState(BasicVector([0.0, np.nan, np.nan]))
        self.DeclareVectorOutputPort(
            "gripper_closed", 1, lambda c, o: o.SetAtIndex(0, c.get_discrete_state(self._xd)[0]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareStateOutputPort("grasp", self._xd)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=_positive(period, "GraspMonitor period"),
                                                offset_sec=0.0, update=self._update)

    def _update(self, context, discrete_state):
        if context.get_discrete_state(self._xd)[0] > 0.5 or eval_finite(self, self._mode, context)[0] > 0.5:
            return EventStatus.DidNothing()
        error = float(np.linalg.norm(eval_finite(self, self._p, context) - self._p_grasp))
        if error > self._tol or np.linalg.norm(eval_finite(self, self._v, context)) > self._speed:
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self._xd).SetFromVector(
            [1.0, context.get_time(), error])
        return EventStatus.Succeeded()


def add_primitive_selector(builder, *, p_WE_port, enable_port=None, name: str = "primitive_selector",
                           **kwargs) -> PrimitiveSelector:
    """Adds a :class:`PrimitiveSelector` (``kwargs`` its arguments) named ``name``, its
    ``p_WE`` from ``p_WE_port`` and, if given, its ``enable`` from ``enable_port``."""
    selector = builder.AddNamedSystem(name, PrimitiveSelector(**kwargs))
    builder.Connect(p_WE_port, selector.GetInputPort("p_WE"))
    if enable_port is not None:
        builder.Connect(enable_port, selector.GetInputPort("enable"))
    return selector


def add_grasp_monitor(builder, *, point, mode_port, name: str = "grasp_monitor", **kwargs) -> GraspMonitor:
    """Adds a :class:`GraspMonitor` (``kwargs`` its arguments) named ``name``, reading
    ``p_WE`` / ``v_WE`` of ``point`` (an :class:`~drake_dmp.systems.points.EndEffectorPoint`)
    and the stiffness ``mode_port``."""
    monitor = builder.AddNamedSystem(name, GraspMonitor(**kwargs))
    builder.Connect(point.GetOutputPort("p_WE"), monitor.GetInputPort("p_WE"))
    builder.Connect(point.GetOutputPort("v_WE"), monitor.GetInputPort("v_WE"))
    builder.Connect(mode_port, monitor.GetInputPort("mode"))
    return monitor
