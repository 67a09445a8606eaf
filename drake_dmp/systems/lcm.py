"""Systems for running a controller over Drake's iiwa LCM interface (``lcmt_iiwa_status`` /
``lcmt_iiwa_command``, the messages of the iiwa driver of drake-iiwa-driver).

* :class:`IiwaStatusCheck` / :class:`IiwaCommandCheck` -- stand between an
  ``LcmSubscriberSystem`` and Drake's ``IiwaStatusReceiver`` / ``IiwaCommandReceiver`` and
  reject a malformed message (a joint count other than the arm's, a non-finite entry in a field
  the controller uses) with an :class:`LcmMessageError` naming the channel, the field, the
  counts and the time. Drake's ``IiwaStatusReceiver`` does not throw on a wrong joint count: it
  aborts the process (``DRAKE_DEMAND(status.num_joints == num_joints_)``, in pydrake 1.51.1),
  so the check must come first.
* :class:`StatusWatchdog` -- notices when no new status message has arrived for more than N
  status periods, holds the last measured position and says so (an output flag, a count, a
  logged warning); recovers when the messages return.
* :class:`HoldReference` -- the references and gains the impedance law gets: the DMP's and the
  switcher's, or, while the watchdog holds, the held position, zero velocity and stiff gains.
* :class:`LcmChannelRelay` -- not a system: copies the messages of one LCM channel to another
  and drops those stamped inside given time windows (a lost-message fault between a station
  and a controller, for tests and scenarios).

The checks decode each new message once with the Python LCM type (the C++ message a
``LcmSubscriberSystem(use_cpp_serializer=True)`` holds is not readable from Python; its C++
serializer turns it back into bytes); the result is cached on the input, so a message costs
one decode however many systems read it.
"""

from __future__ import annotations

import logging
import math
import struct

import numpy as np
from drake import lcmt_iiwa_command, lcmt_iiwa_status
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem, ValueProducer
from pydrake.systems.lcm import _Serializer_

from drake_dmp.systems._ports import PortAccessors, eval_finite

__all__ = ["LcmMessageError", "IiwaStatusCheck", "IiwaCommandCheck", "StatusWatchdog", "HoldReference",
           "LcmChannelRelay", "message_utime"]

_log = logging.getLogger("drake_dmp.lcm")


class LcmMessageError(ValueError):
    """A malformed LCM message (wrong joint count, non-finite entry): the message names the
    channel, the field, what was expected and what came, and the time."""


def _cpp_serializer(lcm_type):
    return _Serializer_[lcm_type]()


def message_utime(data: bytes) -> int:
    """The ``utime`` (int64, the first field) of an encoded Drake LCM message such as
    ``lcmt_iiwa_status`` or ``lcmt_schunk_wsg_status``: bytes 8-15 after the 8-byte type
    fingerprint, big-endian."""
    return struct.unpack_from(">q", data, 8)[0]


class _MessageCheck(PortAccessors, LeafSystem):
    """Common part of the two checks: an abstract input of the C++ message, the same message
    out (after validation), the decoded Python message cached on the input."""

    _lcm_type = None
    _port = ""

    def __init__(self, *, channel: str):
        super().__init__()
        self._channel = str(channel)
        self._serializer = _cpp_serializer(self._lcm_type)
        self._input = self.DeclareAbstractInputPort(self._port, self._serializer.CreateDefaultValue())
        self._decoded = self.DeclareCacheEntry(
            "decoded message", ValueProducer(allocate=lambda: AbstractValue.Make(object()), calc=self._decode),
            {self._input.ticket()})
        self.DeclareAbstractOutputPort(self._port, lambda: self._serializer.CreateDefaultValue(), self._calc_message,
                                       prerequisites_of_calc={self._input.ticket()})
        self.DeclareVectorOutputPort("received", 1, self._calc_received,
                                     prerequisites_of_calc={self._decoded.ticket()})

    @property
    def channel(self) -> str:
        return self._channel

    def _decode(self, context, value):
        message = self._lcm_type.decode(self._serializer.Serialize(self._input.EvalAbstract(context)))
        if not self._is_placeholder(message):
            self._validate(message, context)
        value.set_value(message)

    def _calc_message(self, context, output):
        self._decoded.Eval(context)  # validates (once per message)
        output.SetFrom(self._input.EvalAbstract(context))

    def _calc_received(self, context, output):
        output.SetAtIndex(0, 0.0 if self._is_placeholder(self._decoded.Eval(context)) else 1.0)

    def _fail(self, context, message, text):
        name = self.get_name() or type(self).__name__
        raise LcmMessageError(f"{type(self).__name__} '{name}': the {self._channel} message with utime "
                              f"{message.utime} (received by t = {context.get_time():.4f} s) {text}")

    def _check_count(self, context, message, field, expected, arrays):
        got = getattr(message, field)
        if got != expected:
            self._fail(context, message, f"has {field} = {got}, expected {expected} (the arm's joints): "
                                         f"{', '.join(arrays)} must have {expected} entries each, it has {got}")

    def _check_finite(self, context, message, fields):
        for field in fields:
            values = getattr(message, field)
            if not math.isfinite(math.fsum(values)):
                index = next(i for i, v in enumerate(values) if not math.isfinite(v))
                self._fail(context, message, f"has {field}[{index}] = {values[index]}; the controller needs "
                                             "finite values there")


class IiwaStatusCheck(_MessageCheck):
    """Rejects a malformed ``lcmt_iiwa_status`` before Drake's ``IiwaStatusReceiver`` reads it.

    .. pydrake_system::

        name: IiwaStatusCheck
        input_ports:
        - lcmt_iiwa_status
        output_ports:
        - lcmt_iiwa_status
        - received

    ``lcmt_iiwa_status`` (abstract, the C++ message of an
    ``LcmSubscriberSystem(..., use_cpp_serializer=True)``) passes through unchanged when valid:
    ``num_joints`` equals ``num_joints`` given here, and the fields the controller reads
    (``joint_position_measured``, ``joint_velocity_estimated``, ``joint_torque_external``)
    are finite (the iiwa driver sends NaN in ``joint_position_ipo`` when the cabinet does not
    give it: that field is not checked). Otherwise evaluating an output raises
    :class:`LcmMessageError` naming the channel, the field, the counts and the time. The
    subscriber's placeholder before any message (``num_joints`` = 0, ``utime`` = 0) passes,
    with ``received`` (1) = 0; ``received`` is 1 for every real message. No state.

    Args:
        num_joints: the arm's joints (7 for the iiwa).
        channel: the channel name, for the error messages.
    """

    _lcm_type = lcmt_iiwa_status
    _port = "lcmt_iiwa_status"
    FIELDS = ("joint_position_measured", "joint_velocity_estimated", "joint_torque_external")

    def __init__(self, *, num_joints: int = 7, channel: str = "IIWA_STATUS"):
        self._n = _joint_count(num_joints, "IiwaStatusCheck")
        super().__init__(channel=channel)

    @staticmethod
    def _is_placeholder(message) -> bool:
        return message.num_joints == 0 and message.utime == 0

    def _validate(self, message, context):
        self._check_count(context, message, "num_joints", self._n, self.FIELDS)
        self._check_finite(context, message, self.FIELDS)


class IiwaCommandCheck(_MessageCheck):
    """Rejects a malformed ``lcmt_iiwa_command`` before Drake's ``IiwaCommandReceiver`` reads it.

    .. pydrake_system::

        name: IiwaCommandCheck
        input_ports:
        - lcmt_iiwa_command
        output_ports:
        - lcmt_iiwa_command
        - received

    As :class:`IiwaStatusCheck`, for the command: with ``position`` the message must carry
    ``num_joints`` = n finite ``joint_position`` entries, with ``torque`` ``num_torques`` = n
    finite ``joint_torque`` entries (this controller always sends both; Drake's receiver would
    take ``num_torques`` = 0 as zero torque, a silent float of the arm). The placeholder
    (``utime`` = 0, no entries) passes with ``received`` = 0.

    Args:
        num_joints: n.
        position, torque: which fields the control mode uses (position and torque: both).
        channel: the channel name, for the error messages.
    """

    _lcm_type = lcmt_iiwa_command
    _port = "lcmt_iiwa_command"

    def __init__(self, *, num_joints: int = 7, position: bool = True, torque: bool = True,
                 channel: str = "IIWA_COMMAND"):
        self._n = _joint_count(num_joints, "IiwaCommandCheck")
        if not (position or torque):
            raise ValueError("IiwaCommandCheck: a command carries a position, a torque or both")
        self._position, self._torque = bool(position), bool(torque)
        super().__init__(channel=channel)

    @staticmethod
    def _is_placeholder(message) -> bool:
        return message.utime == 0 and message.num_joints == 0 and message.num_torques == 0

    def _validate(self, message, context):
        if self._position:
            self._check_count(context, message, "num_joints", self._n, ["joint_position"])
            self._check_finite(context, message, ["joint_position"])
        if self._torque:
            self._check_count(context, message, "num_torques", self._n, ["joint_torque"])
            self._check_finite(context, message, ["joint_torque"])


def _joint_count(value, who) -> int:
    n = int(value)
    if n != value or n < 1:
        raise ValueError(f"{who}: num_joints must be an integer >= 1, got {value!r}")
    return n


class StatusWatchdog(PortAccessors, LeafSystem):
    """Holds the arm when the status messages stop, and says so.

    .. pydrake_system::

        name: StatusWatchdog
        input_ports:
        - time_measured
        - position_measured
        - received
        output_ports:
        - hold
        - stale
        - q_hold
        - loss_count

    Inputs: the status receiver's ``time_measured`` (1, the message's utime in s) and
    ``position_measured`` (n), the status check's ``received`` (1). Every ``period`` (the
    status period) it looks at the message time: a value it has not seen is a new message.

    * ``stale`` (1) is 1 once no new message has come for more than ``timeout`` s (and before
      the first message).
    * ``hold`` (1) becomes 1 with ``stale`` -- ``q_hold`` (n) is then latched to the last
      measured position and ``loss_count`` (1) counts the event, with a warning on the
      ``drake_dmp.lcm`` logger -- and returns to 0 once ``recovery_periods`` consecutive
      periods were not stale (an info message is logged). A period without a new message but
      within the timeout (a late message, jitter) neither holds nor restarts the count.

    Discrete state (one group): [t_message, t_fresh, seen, stale, hold, fresh_streak,
    loss_count, t_lost, q_hold (n)]: the last message time seen, the time it was seen, whether
    any message was seen, the flags, the count of consecutive periods with a new message, the
    losses, the time of the last loss and the held position (fresh_streak: consecutive periods
    that were not stale). Initialized from the inputs (the time of a message already received counts
    as fresh at the initial time). The update returns DidNothing when nothing changed. A
    non-finite input is a ``NonFiniteInputError`` naming the port.

    Args:
        num_joints: n.
        period: the status period, s (0.005 for the iiwa driver).
        timeout_periods: N; hold when no message came for more than N periods.
        recovery_periods: consecutive periods with a new message that end the hold.
        channel: for the logged messages.
    """

    T_MESSAGE, T_FRESH, SEEN, STALE, HOLD, STREAK, LOSSES, T_LOST = range(8)
    _NS = 8  # the scalars before q_hold

    def __init__(self, *, num_joints: int = 7, period: float = 0.005, timeout_periods: int = 3,
                 recovery_periods: int = 2, channel: str = "IIWA_STATUS"):
        super().__init__()
        self._n = _joint_count(num_joints, "StatusWatchdog")
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"StatusWatchdog: period must be > 0, got {period!r}")
        for name, value in (("timeout_periods", timeout_periods), ("recovery_periods", recovery_periods)):
            if int(value) != value or value < 1:
                raise ValueError(f"StatusWatchdog: {name} must be an integer >= 1, got {value!r}")
        self._period = float(period)
        self._timeout = float(timeout_periods) * self._period
        self._recovery = int(recovery_periods)
        self._channel = str(channel)
        self._time = self.DeclareVectorInputPort("time_measured", 1)
        self._q = self.DeclareVectorInputPort("position_measured", self._n)
        self._received = self.DeclareVectorInputPort("received", 1)
        initial = [0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, -1.0] + [0.0] * self._n
        self._xd = self.DeclareDiscreteState(BasicVector(initial))
        xd = {self.xd_ticket()}
        self.DeclareVectorOutputPort("hold", 1, lambda c, o: o.SetAtIndex(0, self._x(c)[self.HOLD]),
                                     prerequisites_of_calc=xd)
        self.DeclareVectorOutputPort("stale", 1, lambda c, o: o.SetAtIndex(0, self._x(c)[self.STALE]),
                                     prerequisites_of_calc=xd)
        self.DeclareVectorOutputPort("q_hold", self._n, lambda c, o: o.SetFromVector(self._x(c)[self._NS:]),
                                     prerequisites_of_calc=xd)
        self.DeclareVectorOutputPort("loss_count", 1, lambda c, o: o.SetAtIndex(0, self._x(c)[self.LOSSES]),
                                     prerequisites_of_calc=xd)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=self._period, offset_sec=0.0, update=self._update)

    @property
    def timeout(self) -> float:
        """N periods, s."""
        return self._timeout

    def _x(self, context):
        return context.get_discrete_state(self._xd).get_value()

    def _initialize(self, context, discrete_state):
        x = self._x(context).copy()
        if eval_finite(self, self._received, context)[0] > 0.5:
            x[self.T_MESSAGE] = float(eval_finite(self, self._time, context)[0])
            x[self.T_FRESH], x[self.SEEN] = context.get_time(), 1.0
            x[self.STALE] = x[self.HOLD] = 0.0
        else:
            x[self.T_FRESH] = context.get_time()
            x[self._NS:] = eval_finite(self, self._q, context)
        discrete_state.get_mutable_vector(self._xd).SetFromVector(x)
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        old = self._x(context)
        ns = self._NS
        t_message, t_fresh, seen, stale, hold, streak, losses, t_lost = old[:ns].tolist()
        now = context.get_time()
        received = eval_finite(self, self._received, context)[0] > 0.5
        if received:
            t = float(eval_finite(self, self._time, context)[0])
            if t != t_message or seen == 0.0:  # a new message
                t_message, t_fresh, seen = t, now, 1.0
        stale = 1.0 if (not received or now - t_fresh > self._timeout + 1e-9) else 0.0
        # Periods in a row that were not stale (a message within the timeout): a period without a
        # new message (jitter, a late message) does not restart the count.
        streak = 0.0 if stale == 1.0 else min(streak + 1.0, float(self._recovery))  # capped: steady = no change
        q_hold = None
        if hold == 0.0 and stale == 1.0:
            hold, losses, t_lost = 1.0, losses + 1.0, now
            q_hold = eval_finite(self, self._q, context)
            _log.warning("no %s message for %.1f ms at t = %.3f s: holding the last measured position (loss %d)",
                         self._channel, 1e3 * (now - t_fresh), now, int(losses))
        elif hold == 1.0 and stale == 0.0 and streak >= self._recovery:
            hold = 0.0
            _log.info("%s messages back at t = %.3f s (lost at %.3f s): control resumes", self._channel, now, t_lost)
        new = [t_message, t_fresh, seen, stale, hold, streak, losses, t_lost]
        if new == old[:ns].tolist() and q_hold is None:
            return EventStatus.DidNothing()
        vector = discrete_state.get_mutable_vector(self._xd)
        vector.SetFromVector(np.concatenate([new, old[ns:] if q_hold is None else q_hold]))
        return EventStatus.Succeeded()


class HoldReference(PortAccessors, LeafSystem):
    """The references and gains of the impedance law: the planner's, or the watchdog's hold.

    .. pydrake_system::

        name: HoldReference
        input_ports:
        - q_desired
        - v_desired
        - stiffness
        - damping
        - hold
        - stale
        - q_hold
        output_ports:
        - q_desired
        - v_desired
        - stiffness
        - damping

    With ``hold`` <= 0.5 every output is its input (the DMP's references, the switcher's
    gains). While ``hold`` > 0.5: ``q_desired`` = ``q_hold``, ``v_desired`` = 0, ``stiffness``
    = ``stiffness_hold`` and ``damping`` = ``damping_hold`` (stiff: the switcher's HIGH gains),
    except that while ``stale`` > 0.5 (no fresh measurement) the damping is 0: the measured
    velocity is then the last message's, and a damping torque on it would be a constant torque
    for as long as the messages stay away; the stiffness term is K (q_hold - q) with q the last
    measured position, i.e. zero, so the arm gets the gravity compensation of the robot (and,
    on a robot whose joint impedance is stiff, the held position as the command). When the
    messages return the stiff law acts on the fresh measurements at once. No state. Every
    input is read with the non-finite rule (a NaN is a ``NonFiniteInputError`` naming the port).

    Args:
        stiffness_hold, damping_hold: the gains of the hold (n each).
    """

    def __init__(self, *, stiffness_hold, damping_hold):
        super().__init__()
        k = np.asarray(stiffness_hold, dtype=float).reshape(-1)
        d = np.asarray(damping_hold, dtype=float).reshape(-1)
        if k.shape != d.shape or k.size == 0 or not (np.all(np.isfinite(k)) and np.all(np.isfinite(d))) \
                or np.any(k < 0) or np.any(d < 0):
            raise ValueError(f"HoldReference: stiffness_hold and damping_hold must be n finite numbers >= 0 each, "
                             f"got {k.tolist()} and {d.tolist()}")
        n = k.size
        self._k, self._d, self._zero = k, d, np.zeros(n)
        inputs = {}
        for name in ("q_desired", "v_desired", "stiffness", "damping"):
            inputs[name] = self.DeclareVectorInputPort(name, n)
        self._hold = self.DeclareVectorInputPort("hold", 1)
        self._stale = self.DeclareVectorInputPort("stale", 1)
        self._q_hold = self.DeclareVectorInputPort("q_hold", n)
        self._inputs = inputs
        hold = {self._hold.ticket()}
        for name, held in (("q_desired", self._held_q), ("v_desired", lambda c: self._zero),
                           ("stiffness", lambda c: self._k), ("damping", self._held_damping)):
            extra = {self._q_hold.ticket()} if name == "q_desired" else {self._stale.ticket()} \
                if name == "damping" else set()
            self.DeclareVectorOutputPort(name, n, self._selector(inputs[name], held),
                                         prerequisites_of_calc={inputs[name].ticket()} | hold | extra)

    def _selector(self, port, held):
        def calc(context, output):
            if eval_finite(self, self._hold, context)[0] > 0.5:
                output.SetFromVector(held(context))
            else:
                output.SetFromVector(eval_finite(self, port, context))
        return calc

    def _held_q(self, context):
        return eval_finite(self, self._q_hold, context)

    def _held_damping(self, context):
        return self._zero if eval_finite(self, self._stale, context)[0] > 0.5 else self._d


class LcmChannelRelay:
    """Copies every message of the LCM channel ``source`` to ``target`` except those whose
    ``utime`` (the first field, :func:`message_utime`) falls in one of the ``drop`` windows
    [t_start, t_start + duration) (seconds of the sender's clock): a lost-message fault between
    a sender and its receiver, e.g. ``LcmChannelRelay(lcm, source="IIWA_STATUS_STATION",
    target="IIWA_STATUS", drop=[(0.8, 0.05)])`` with the station publishing on the source.

    It subscribes on construction; the messages are relayed when the LCM's subscriptions are
    handled (by an ``LcmInterfaceSystem`` in a simulation), in the same pass on ``memq://``.
    ``relayed`` and ``dropped`` count the messages; ``dropped_utimes`` lists the dropped ones.
    It is a tool outside the diagram (the network between two processes), not a System.
    """

    def __init__(self, lcm, *, source: str, target: str, drop=()):
        if not source or not target or source == target:
            raise ValueError(f"LcmChannelRelay: source and target must be two different channels, got {source!r}, "
                             f"{target!r}")
        self._windows = []
        for i, window in enumerate(drop):
            t0, duration = (float(v) for v in window)
            if not (math.isfinite(t0) and math.isfinite(duration) and duration > 0):
                raise ValueError(f"LcmChannelRelay: drop[{i}] must be (t_start, duration > 0), got {window!r}")
            self._windows.append((round(t0 * 1e6), round((t0 + duration) * 1e6)))
        self._lcm, self._target = lcm, str(target)
        self.relayed, self.dropped, self.dropped_utimes = 0, 0, []
        self._subscription = lcm.Subscribe(channel=str(source), handler=self._handle)

    def _handle(self, data: bytes) -> None:
        utime = message_utime(data)
        if any(start <= utime < end for start, end in self._windows):
            self.dropped += 1
            self.dropped_utimes.append(utime)
            return
        self.relayed += 1
        self._lcm.Publish(channel=self._target, buffer=data)
