"""The grasp at the end of a reach (Forte et al. 2012, Sec. 3.3: "the object is grasped once the end of the
reach is reached"): close the gripper, lift, hold.

* :class:`GraspSequencer` -- a discrete stage REACH -> CLOSING -> LIFTING -> HOLDING. While REACH it passes the
  DMP's references through to the arm controller and keeps the gripper open; at the end of the reach (the DMP's
  phase has decayed below ``phase_end``, the grasp point is slower than ``speed``, the stiffness mode is HIGH) it
  closes the gripper; ``close_duration`` later it lifts: a minimum-jerk joint-space move
  (:func:`drake_dmp.minjerk.minimum_jerk`) from the DMP's reference to the IK solution
  (:func:`drake_dmp.kinematics.solve_position_ik`, computed once when the lift starts) of the grasp point
  ``lift_W`` higher; then it holds the lifted configuration.

No randomness, no state outside the Context: the stage, its start time and the lift's two configurations are the
discrete state.
"""

import dataclasses
import enum
import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, InputPortIndex, LeafSystem

from drake_dmp._validate import check_fields
from drake_dmp.kinematics import IKError, solve_position_ik
from drake_dmp.minjerk import minimum_jerk
from drake_dmp.systems._ports import PortAccessors, eval_finite

__all__ = ["GraspStage", "GraspSequenceConfig", "GraspSequencer", "add_grasp_sequencer"]


class GraspStage(enum.IntEnum):
    """Stages of :class:`GraspSequencer` (the value of its ``stage`` output and of its state's first entry)."""

    REACH = 0
    CLOSING = 1
    LIFTING = 2
    HOLDING = 3


@dataclass
class GraspSequenceConfig:
    """When the gripper closes and how the object is lifted (loads with ``yaml_load_typed``).

    ``phase_end``: the DMP's phase x below which the reach has ended (x = exp(-alpha_x t / tau): 0.135 at t = tau
    for alpha_x = 2); ``speed``: m/s, the grasp point must be slower; ``close_duration``: s from the close command to
    the lift; ``lift_W``: m, the grasp point's displacement (world); ``lift_duration``: s, of the minimum-jerk lift;
    ``open_command`` / ``closed_command``: the ``gripper_command`` values; ``period``: s, of the stage update (a
    multiple of the plant step); ``ik_posture_gain``: of the lift's IK (towards the configuration at its start).
    """

    phase_end: float = 0.1
    speed: float = 0.02
    close_duration: float = 0.5
    lift_W: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.10])
    lift_duration: float = 1.0
    open_command: float = 0.0
    closed_command: float = 1.0
    period: float = 0.01
    ik_posture_gain: float = 0.5

    def validate(self) -> None:
        kind = "GraspSequenceConfig"
        check_fields(self, positive=("phase_end", "speed", "close_duration", "lift_duration", "period"),
                     vectors={"lift_W": 3})
        if not self.phase_end < 1.0:
            raise ValueError(f"{kind}.phase_end must be < 1 (the phase starts at 1), got {self.phase_end!r}")
        for name in ("open_command", "closed_command", "ik_posture_gain"):
            if not math.isfinite(float(getattr(self, name))):
                raise ValueError(f"{kind}.{name} must be finite, got {getattr(self, name)!r}")
        if not 0 < self.ik_posture_gain <= 1:
            raise ValueError(f"{kind}.ik_posture_gain must be in (0, 1], got {self.ik_posture_gain!r}")


class GraspSequencer(PortAccessors, LeafSystem):
    """Closes the gripper at the end of a reach, lifts, holds.

    .. pydrake_system::

        name: GraspSequencer
        input_ports:
        - q_dmp
        - v_dmp
        - a_dmp
        - phase
        - v_WE
        - mode
        output_ports:
        - q_desired
        - v_desired
        - a_desired
        - gripper_command
        - stage
        - <span style="color:gray">reference_selector</span>

    Inputs: the DMP's references ``q_dmp``, ``v_dmp``, ``a_dmp`` (n; ``a_dmp`` optional, unconnected = 0), its
    ``phase`` (1), the grasp point's velocity ``v_WE`` (3, m/s) and the stiffness ``mode`` (1, 0 HIGH / 1 LOW).

    Outputs: ``q_desired`` / ``v_desired`` / ``a_desired`` (n) for the arm controller: the DMP's while REACH;
    q_lift_start (the DMP's reference when the gripper was commanded to close) and zeros while CLOSING (so a DMP
    restarted by a stiffness switch, e.g. from the squeeze's torques, does not move the closing hand); q(t), v(t),
    a(t) of the minimum-jerk move from q_lift_start to q_lift_end while LIFTING; q_lift_end and zeros while
    HOLDING. ``gripper_command`` (1): ``open_command`` while REACH, else ``closed_command``.
    ``stage`` (1): the :class:`GraspStage`. ``reference_selector`` (abstract ``InputPortIndex``, only with
    ``selector_indices`` = (i_dmp, i_sequence)): i_dmp while REACH, i_sequence after -- the selector of Drake
    ``PortSwitch``es that pass the DMP's references to the controller in C++ while reaching (the reference outputs
    here are then evaluated only after the gripper closes, and by loggers; it changes only with the stage, so it is
    computed once per stage).

    Discrete state (one vector, 2 + 2n): [stage, t_stage (s, when the stage began; NaN at REACH),
    q_lift_start (n; NaN until the gripper closes), q_lift_end (n; NaN until the lift starts)]. A periodic update
    every ``config.period``:

    * REACH -> CLOSING when ``phase < phase_end``, ``||v_WE|| < speed`` and ``mode <= 0.5`` (once; the gripper then
      stays closed): q_lift_start = ``q_dmp`` now;
    * CLOSING -> LIFTING ``close_duration`` later: q_lift_end = the IK of the grasp
      point at fk(q_lift_start) + ``lift_W`` (``kin``: the arm's :class:`~drake_dmp.kinematics.SerialChainKinematics`
      of the grasp point; joints outside the IK's reach (``fixed_joints``) keep their value). An unreachable lift
      is an ``IKError`` naming the time;
    * LIFTING -> HOLDING ``lift_duration`` after the lift began.

    The reference outputs read the DMP's ports only while REACH / CLOSING (every plant step: the controller reads
    them), the stored lift after.
    """

    def __init__(self, *, kin, config: GraspSequenceConfig | None = None, fixed_joints=(), selector_indices=None):
        super().__init__()
        config = dataclasses.replace(config) if config is not None else GraspSequenceConfig()
        config.validate()
        self._config, self._kin = config, kin
        n = int(kin.dof)
        self._n = n
        self._fixed = np.asarray(fixed_joints, dtype=int)
        if self._fixed.size and (self._fixed.min() < 0 or self._fixed.max() >= n):
            raise ValueError(f"GraspSequencer: fixed_joints must be joint indices in 0 .. {n - 1}, got {fixed_joints!r}")
        self._lift = np.asarray(config.lift_W, dtype=float)
        self._q = self.DeclareVectorInputPort("q_dmp", n)
        self._v = self.DeclareVectorInputPort("v_dmp", n)
        self._a = self.DeclareVectorInputPort("a_dmp", n)
        self._phase = self.DeclareVectorInputPort("phase", 1)
        self._v_WE = self.DeclareVectorInputPort("v_WE", 3)
        self._mode = self.DeclareVectorInputPort("mode", 1)
        self._xd = self.DeclareDiscreteState(BasicVector(np.concatenate([[0.0, np.nan], np.full(2 * n, np.nan)])))
        every = {self.xd_ticket(), self.time_ticket()}
        self.DeclareVectorOutputPort("q_desired", n, self._calc_q,
                                     prerequisites_of_calc=every | {self._q.ticket()})
        self.DeclareVectorOutputPort("v_desired", n, self._calc_v,
                                     prerequisites_of_calc=every | {self._v.ticket()})
        self.DeclareVectorOutputPort("a_desired", n, self._calc_a,
                                     prerequisites_of_calc=every | {self._a.ticket()})
        self.DeclareVectorOutputPort("gripper_command", 1, self._calc_gripper, prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("stage", 1, lambda c, o: o.SetAtIndex(0, c.get_discrete_state(self._xd)[0]),
                                     prerequisites_of_calc={self.xd_ticket()})
        if selector_indices is not None:
            reach, sequence = (InputPortIndex(int(i)) for i in selector_indices)
            self.DeclareAbstractOutputPort(
                "reference_selector", lambda: AbstractValue.Make(InputPortIndex(0)),
                lambda c, o: o.set_value(reach if c.get_discrete_state(self._xd)[0] == GraspStage.REACH else sequence),
                prerequisites_of_calc={self.xd_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=config.period, offset_sec=0.0, update=self._update)

    @property
    def config(self) -> GraspSequenceConfig:
        return dataclasses.replace(self._config)

    # ---- stage updates

    def _update(self, context, discrete_state):
        x = context.get_discrete_state(self._xd).get_value()
        stage, t = GraspStage(int(x[0])), context.get_time()
        c = self._config
        if stage == GraspStage.REACH:
            if (eval_finite(self, self._phase, context)[0] >= c.phase_end
                    or eval_finite(self, self._mode, context)[0] > 0.5
                    or np.linalg.norm(eval_finite(self, self._v_WE, context)) >= c.speed):
                return EventStatus.DidNothing()
            new = x.copy()  # the reference freezes at the DMP's now: a restart of the DMP no longer moves the arm
            new[:2] = [GraspStage.CLOSING, t]
            new[2:2 + self._n] = eval_finite(self, self._q, context)
        elif stage == GraspStage.CLOSING:
            if t < x[1] + c.close_duration - 1e-9:
                return EventStatus.DidNothing()
            q0 = x[2:2 + self._n].copy()
            new = np.concatenate([[GraspStage.LIFTING, t], q0, self._lift_end(q0, t)])
        elif stage == GraspStage.LIFTING:
            if t < x[1] + c.lift_duration - 1e-9:
                return EventStatus.DidNothing()
            new = x.copy()
            new[:2] = [GraspStage.HOLDING, t]
        else:
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self._xd).SetFromVector(new)
        return EventStatus.Succeeded()

    def _lift_end(self, q0, t) -> np.ndarray:
        kin = self._kin
        try:
            q1 = solve_position_ik(kin.fk(q0) + self._lift, fk=kin.fk, jacobian=kin.jacobian, theta_init=q0,
                                   theta_rest=q0, limits=kin.limits, posture_gain=self._config.ik_posture_gain)
        except IKError as err:
            raise IKError(f"GraspSequencer '{self.get_name()}': the lift by {self._lift.tolist()} m at t = {t:.3f} s "
                          f"is not reachable: {err}") from None
        q1[self._fixed] = q0[self._fixed]
        return q1

    # ---- outputs

    def _lift_sample(self, context, k: int) -> np.ndarray:
        """Derivative ``k`` (0 q, 1 v, 2 a) of the lift at the context's time (LIFTING or HOLDING)."""
        x = context.get_discrete_state(self._xd).get_value()
        n, t0 = self._n, x[1]
        q0, q1 = x[2:2 + n], x[2 + n:]
        if x[0] == GraspStage.CLOSING:
            return q0 if k == 0 else np.zeros(n)
        if x[0] == GraspStage.HOLDING:
            return q1 if k == 0 else np.zeros(n)
        return minimum_jerk(q0, q1, duration=self._config.lift_duration, t=context.get_time() - t0)[k][0]

    def _pass_through(self, context) -> bool:
        return context.get_discrete_state(self._xd)[0] == GraspStage.REACH

    def _calc_q(self, context, output):
        output.SetFromVector(self._q.Eval(context) if self._pass_through(context) else self._lift_sample(context, 0))

    def _calc_v(self, context, output):
        output.SetFromVector(self._v.Eval(context) if self._pass_through(context) else self._lift_sample(context, 1))

    def _calc_a(self, context, output):
        if self._pass_through(context):
            output.SetFromVector(self._a.Eval(context) if self._a.HasValue(context) else np.zeros(self._n))
        else:
            output.SetFromVector(self._lift_sample(context, 2))

    def _calc_gripper(self, context, output):
        closed = context.get_discrete_state(self._xd)[0] >= GraspStage.CLOSING
        output.SetAtIndex(0, self._config.closed_command if closed else self._config.open_command)


def add_grasp_sequencer(builder, *, kin, config: GraspSequenceConfig | None = None, fixed_joints=(),
                        name: str = "grasp_sequencer") -> GraspSequencer:
    """Adds a :class:`GraspSequencer` named ``name`` (the caller connects its ports)."""
    return builder.AddNamedSystem(name, GraspSequencer(kin=kin, config=config, fixed_joints=fixed_joints))
