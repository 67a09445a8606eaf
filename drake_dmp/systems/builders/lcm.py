"""The Sec. 3.3 controller over Drake's iiwa LCM interface, in two halves that talk only LCM.

* :func:`add_iiwa_controller_lcm` -- the controller half: ``lcmt_iiwa_status`` in (the arm's
  measured q, v and its own external torque estimate ``joint_torque_external``), the query ->
  GPR / primitive selection -> DMP -> stiffness switcher -> impedance law on its own control
  plant, ``lcmt_iiwa_command`` out (position and feedforward torque). The same diagram runs
  against the real arm (the iiwa driver of drake-iiwa-driver) or a simulated station.
* :func:`add_iiwa_station_lcm` -- the station half: the simulated plant receives
  ``lcmt_iiwa_command``, applies it as the iiwa's cabinet does in torque mode (gravity
  compensation of its own model + the commanded torque, Drake's ``SimIiwaDriver``) and
  publishes ``lcmt_iiwa_status`` every status period, ``joint_torque_external`` filled from
  the station's own observer of the external torque, so the controller half cannot tell it
  from a robot.

Both use Drake's ``IiwaStatusReceiver`` / ``IiwaStatusSender`` / ``IiwaCommandReceiver`` /
``IiwaCommandSender`` and ``LcmSubscriberSystem`` / ``LcmPublisherSystem``, with the checks of
:mod:`drake_dmp.systems.lcm` in front of the receivers, and one ``LcmInterfaceSystem`` per
diagram (:func:`add_lcm_interface`; both halves in one diagram share it).

Wiring of the controller half (system names in quotes)::

    "iiwa_status_subscriber" -> "iiwa_status_check" -> "iiwa_status_receiver"
        position_measured, velocity_estimated -> "measured_state" [q; v]
        torque_external -> "switcher" (StiffnessSwitcher, period = status period)
        time_measured, position_measured, check.received -> "status_watchdog"
    "measured_state" -> "end_effector" (control plant) .p_WE -> "primitive_selector", "gpr_query"
    "gpr_query" -> "dmp" (restart = "restart": switcher mode + watchdog hold; y_start = measured q)
    dmp refs, switcher gains, watchdog hold -> "hold_reference" -> "controller"
        (VariableImpedanceController on the control plant; state = measured)
    controller.actuation - "gravity_compensation" (InverseDynamics) -> "torque_command"
    hold_reference.q_desired -> "iiwa_command_sender".position;  torque_command -> .torque
    "iiwa_command_sender" -> "iiwa_command_publisher" (every status period, command_offset after
        the status tick)

Wiring of the station half::

    "iiwa_command_subscriber" -> "iiwa_command_check" -> "iiwa_command_receiver"
        .torque -> "iiwa_driver" (SimIiwaDriver, torque_only: gravity compensation + torque)
        -> plant actuation (iiwa instance)
    plant -> "observer" (the station's estimate of the external torque)
    receiver.position, .torque, plant q, v, driver.torque_measured, observer.tau_external
        -> "iiwa_status_sender" -> "iiwa_status_publisher" (every status period)
    "perturbation_source" (pushes) -> plant
"""

import dataclasses

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, Demultiplexer, LogVectorOutput, MatrixGain, \
    Multiplexer

from drake_dmp.mpg import MPG
from drake_dmp.robots import IIWA_OBSERVER_GAIN
from drake_dmp.systems.gains import default_iiwa_switcher_config
from drake_dmp.systems.control import StiffnessSwitcher, StiffnessSwitcherConfig, VariableImpedanceController
from drake_dmp.systems.handles import LoggedHandles

__all__ = ["IiwaLcmConfig", "IiwaControllerLcmHandles", "IiwaStationLcmHandles", "IiwaLcmLoopHandles",
           "add_lcm_interface", "add_iiwa_controller_lcm", "add_iiwa_station_lcm", "add_iiwa_lcm_loop", "prime_status"]

#: The name of the LcmInterfaceSystem :func:`add_lcm_interface` adds.
LCM_INTERFACE_NAME = "lcm_interface"


@dataclasses.dataclass
class IiwaLcmConfig:
    """The LCM side of the two halves (loads with ``yaml_load_typed``).

    Attributes:
        status_channel, command_channel: the iiwa driver's channels.
        status_period: s; the driver publishes a status every FRI step (drake-iiwa-driver:
            5 ms, Drake's ``kIiwaLcmStatusPeriod``). The controller runs its impedance law and
            sends a command once per status period; the station publishes at this period.
        command_offset: s after each status tick at which the controller sends its command
            (it must have received that tick's status: in one diagram a message published at
            t is read by the subscribers at t, after that time's other updates, so a command
            at the same t would use the previous status). One plant step.
        timeout_periods: the watchdog holds after more than this many status periods without
            a new status message.
        recovery_periods: consecutive status periods without staleness that end the hold (20:
            0.1 s of the stiff hold on fresh measurements stops an arm that coasted while the
            messages were away, before the DMP restarts from rest where the arm is).
        wait_for_status: s of wall-clock time ``Simulator.Initialize()`` waits for the first
            status message (the controller half against a robot or another process; 0 in one
            process, where :func:`prime_status` delivers the first one).
        wsg_command_channel, wsg_status_channel: the gripper's channels (Drake's
            ``SchunkWsgDriver`` names), used with a grasp sequence / a grasp station.
        wsg_status_period: s, the gripper status (Drake's WSG driver and firmware: 50 ms); the
            gripper command goes out with the arm's command, every status period.
    """

    status_channel: str = "IIWA_STATUS"
    command_channel: str = "IIWA_COMMAND"
    status_period: float = 0.005
    command_offset: float = 0.001
    timeout_periods: int = 3
    recovery_periods: int = 20
    wait_for_status: float = 0.0
    wsg_command_channel: str = "SCHUNK_WSG_COMMAND"
    wsg_status_channel: str = "SCHUNK_WSG_STATUS"
    wsg_status_period: float = 0.05

    def check(self, where: str) -> "IiwaLcmConfig":
        if not self.status_channel or not self.command_channel or self.status_channel == self.command_channel:
            raise ValueError(f"{where}: status_channel and command_channel must be two different names, got "
                             f"{self.status_channel!r}, {self.command_channel!r}")
        if not (np.isfinite(self.status_period) and self.status_period > 0):
            raise ValueError(f"{where}: status_period must be > 0, got {self.status_period!r}")
        if not (0.0 <= self.command_offset < self.status_period):
            raise ValueError(f"{where}: command_offset must be in [0, status_period = {self.status_period}), got "
                             f"{self.command_offset!r}")
        channels = [self.status_channel, self.command_channel, self.wsg_command_channel, self.wsg_status_channel]
        if len(set(channels)) != 4 or not all(channels):
            raise ValueError(f"{where}: the four channels must be different names, got {channels}")
        if not (np.isfinite(self.wsg_status_period) and self.wsg_status_period > 0):
            raise ValueError(f"{where}: wsg_status_period must be > 0, got {self.wsg_status_period!r}")
        if not (self.wait_for_status >= 0.0):
            raise ValueError(f"{where}: wait_for_status must be >= 0 s, got {self.wait_for_status!r}")
        return self


@dataclasses.dataclass
class IiwaControllerLcmHandles(LoggedHandles):
    """What :func:`add_iiwa_controller_lcm` added (the systems by their role) and its loggers."""

    config: IiwaLcmConfig
    control_plant: object
    lcm_interface: object
    status_subscriber: object
    status_check: object
    status_receiver: object
    watchdog: object
    switcher: object
    point: object
    selector: object
    gpr_query: object
    dmp: object
    hold_reference: object
    controller: object
    command_sender: object
    command_publisher: object
    measured_state_port: object
    torque_command_port: object
    sequencer: object = None
    loggers: dict = dataclasses.field(default_factory=dict)



@dataclasses.dataclass
class IiwaStationLcmHandles(LoggedHandles):
    """What :func:`add_iiwa_station_lcm` added and its loggers."""

    config: IiwaLcmConfig
    plant: object
    scene_graph: object
    model_instance: object
    control_plant: object
    lcm_interface: object
    command_subscriber: object
    command_check: object
    command_receiver: object
    driver: object
    observer: object
    perturbation: object
    status_sender: object
    status_publisher: object
    grasp_station: object = None
    loggers: dict = dataclasses.field(default_factory=dict)


    @property
    def num_joints(self) -> int:
        return self.plant.num_velocities(self.model_instance)


def add_lcm_interface(builder: DiagramBuilder, lcm):
    """The diagram's ``LcmInterfaceSystem`` on ``lcm`` (named :data:`LCM_INTERFACE_NAME`):
    added on the first call, the same one afterwards (both halves in one diagram share one;
    a second on the same LCM would find its messages already handled). ValueError if the one
    in the builder wraps another LCM URL."""
    from pydrake.systems.lcm import LcmInterfaceSystem

    if builder.HasSubsystemNamed(LCM_INTERFACE_NAME):
        interface = builder.GetSubsystemByName(LCM_INTERFACE_NAME)
        if interface.get_lcm_url() != lcm.get_lcm_url():
            raise ValueError(f"add_lcm_interface: the builder's {LCM_INTERFACE_NAME!r} is on "
                             f"{interface.get_lcm_url()!r}, not {lcm.get_lcm_url()!r}")
        return interface
    return builder.AddNamedSystem(LCM_INTERFACE_NAME, LcmInterfaceSystem(lcm))


def _control_plant(robot, time_step):
    from pydrake.multibody.plant import MultibodyPlant

    from drake_dmp.systems.builders.closed_loop import add_robot

    plant = MultibodyPlant(time_step)
    add_robot(plant, robot=robot)
    plant.Finalize()
    return plant


def _log(builder, sinks, name, port, period, prefix=""):
    sinks[name] = LogVectorOutput(port, builder, period)
    sinks[name].set_name(f"log_{prefix}{name}")


def add_iiwa_controller_lcm(builder: DiagramBuilder, *, lcm, mpgs, p_WO, frame_name: str, initial_query, q_start,
                            query_bounds=None, normal_W=(0.0, 1.0, 0.0), query_period: float = 0.03,
                            hysteresis: float = 0.03, variant: str = "generalized", grasp_sequence=None,
                            gripper_force_limit: float = 40.0,
                            switcher_config: StiffnessSwitcherConfig | None = None,
                            config: IiwaLcmConfig | None = None, robot: str = "iiwa",
                            log_period: float | None = None) -> IiwaControllerLcmHandles:
    """Adds the controller half of the Sec. 3.3 loop; it talks only LCM (``lcm``, a
    ``DrakeLcmInterface``: ``DrakeLcm("memq://")`` in one process, the robot's LCM URL
    otherwise). The arguments of the loop are those of
    :func:`~drake_dmp.systems.builders.add_switching_primitives`; the arm's state and external
    torque come from ``lcmt_iiwa_status``, the joint torques go out as ``lcmt_iiwa_command``.

    Control mode: position and torque (``IiwaControlMode.kPositionAndTorque``). The torque is
    the whole impedance law, Kp (q_d - q) + Kd (v_d - v) with the switcher's gains, without
    gravity: the robot's cabinet (and the station) compensates gravity in torque mode. The
    position field carries q_d: the iiwa driver needs it in every command (it copies it to FRI
    and clamps it to the joint limits), a cabinet running a joint impedance of its own tracks
    it, and while the watchdog holds it is the held position.

    The control plant (``robot``'s model, not in the diagram) computes the controller's
    gravity term, the end effector point and the DMP's joint limits; its time step is the
    status period (the DMP's restart check runs at that period). The switcher runs at the
    status period (``switcher_config.period`` is replaced: the external torque changes only
    with the messages); its dwell stays in seconds.

    ``grasp_sequence`` (a :class:`~drake_dmp.systems.grasp_sequence.GraspSequenceConfig`): the
    GraspSequencer of ``add_switching_primitives`` between the DMP and the hold reference
    closes the gripper at the end of the reach, lifts and holds; its ``gripper_command`` (the
    width between the fingers, m) goes out as ``lcmt_schunk_wsg_command`` (Drake's
    ``SchunkWsgCommandSender``, force limit ``gripper_force_limit`` N) with every arm command,
    and ``lcmt_schunk_wsg_status`` is received (``SchunkWsgStatusReceiver``) and logged.

    Logged (every ``log_period``, default the status period): ``state`` (measured [q; v]),
    ``q_desired``, ``v_desired`` (what the impedance law tracks), ``mode``, ``stiffness``,
    ``tau_external`` (from the status), ``torque_command``, ``hold``, ``stale``,
    ``primitive``, ``active``, ``query_used``, ``phase``; with a grasp sequence also
    ``gripper_command``, ``stage``, ``wsg_state`` ([width, speed] from the gripper's status)
    and ``wsg_force``.
    """
    from drake import lcmt_iiwa_command, lcmt_iiwa_status
    from pydrake.manipulation import IiwaCommandSender, IiwaControlMode, IiwaStatusReceiver
    from pydrake.systems.controllers import InverseDynamics
    from pydrake.systems.lcm import LcmPublisherSystem, LcmSubscriberSystem

    from drake_dmp._validate import check_vector
    from drake_dmp.systems.builders import switching as sw
    from drake_dmp.systems.builders.closed_loop import add_dmp_chain
    from drake_dmp.systems.gpr_query import SampledGprQuerySystem
    from drake_dmp.systems.handles import ArmHandles
    from drake_dmp.systems.lcm import HoldReference, IiwaStatusCheck, StatusWatchdog
    from drake_dmp.systems.points import EndEffectorPoint
    from drake_dmp.systems.supervision import add_primitive_selector

    where = "add_iiwa_controller_lcm"
    config = (config or IiwaLcmConfig()).check(where)
    kind = sw.switching_variant(variant)
    mpgs = list(mpgs)
    if len(mpgs) != 2 or not all(isinstance(m, MPG) and m.query_dim == 3 for m in mpgs):
        raise ValueError(f"{where}: mpgs must be two MPGs with 3-D queries (one per side), got {mpgs!r}")
    period = config.status_period
    plant = _control_plant(robot, period)
    n = plant.num_velocities()
    p_WO = check_vector(p_WO, 3, f"{where}: p_WO")
    initial_query = check_vector(initial_query, 3, f"{where}: initial_query")
    q_start = check_vector(q_start, n, f"{where}: q_start")
    if switcher_config is None:
        if robot != "iiwa":
            raise ValueError(f"{where}: give a switcher_config for {robot}")
        switcher_config = default_iiwa_switcher_config()
    switcher_config = dataclasses.replace(switcher_config, period=period)
    interface = add_lcm_interface(builder, lcm)

    # Status in.
    subscriber = builder.AddNamedSystem("iiwa_status_subscriber", LcmSubscriberSystem.Make(
        config.status_channel, lcmt_iiwa_status, lcm, use_cpp_serializer=True,
        wait_for_message_on_initialization_timeout=config.wait_for_status))
    check = builder.AddNamedSystem("iiwa_status_check", IiwaStatusCheck(num_joints=n, channel=config.status_channel))
    receiver = builder.AddNamedSystem("iiwa_status_receiver", IiwaStatusReceiver(n))
    builder.Connect(subscriber.get_output_port(), check.get_input_port(0))
    builder.Connect(check.GetOutputPort("lcmt_iiwa_status"), receiver.get_input_port(0))
    q_port, v_port = receiver.GetOutputPort("position_measured"), receiver.GetOutputPort("velocity_estimated")
    state = builder.AddNamedSystem("measured_state", Multiplexer([n, n]))
    builder.Connect(q_port, state.get_input_port(0))
    builder.Connect(v_port, state.get_input_port(1))
    state_port = state.get_output_port(0)
    watchdog = builder.AddNamedSystem("status_watchdog", StatusWatchdog(
        num_joints=n, period=period, timeout_periods=config.timeout_periods,
        recovery_periods=config.recovery_periods, channel=config.status_channel))
    builder.Connect(receiver.GetOutputPort("time_measured"), watchdog.GetInputPort("time_measured"))
    builder.Connect(q_port, watchdog.GetInputPort("position_measured"))
    builder.Connect(check.GetOutputPort("received"), watchdog.GetInputPort("received"))

    # The switcher on the robot's own estimate of the external torque.
    switcher = builder.AddNamedSystem("switcher", StiffnessSwitcher(config=switcher_config, num_joints=n))
    builder.Connect(receiver.GetOutputPort("torque_external"), switcher.GetInputPort("tau_external"))
    mode = switcher.GetOutputPort("mode")

    # Query -> primitive selection -> GPR -> DMP, as add_switching_primitives wires them.
    point = builder.AddNamedSystem("end_effector", EndEffectorPoint(plant=plant, frame_name=frame_name))
    builder.Connect(state_port, point.GetInputPort("state"))
    p_WE = point.GetOutputPort("p_WE")
    enable = mode if kind.regenerate else builder.AddNamedSystem("never", ConstantVectorSource([0.0])).get_output_port()
    side = int(np.dot(initial_query - p_WO, check_vector(normal_W, 3, f"{where}: normal_W")) >= 0.0)
    selector = add_primitive_selector(
        builder, p_WE_port=p_WE, enable_port=enable, p_WO=p_WO, normal_W=normal_W, hysteresis=hysteresis,
        period=query_period, offset=max(0.0, query_period - period), initial_primitive=side)
    mpgs = sw.variant_mpgs(kind, mpgs)
    gpr = SampledGprQuerySystem(mpgs=mpgs, period=query_period, query_bounds=query_bounds)
    if query_bounds is not None:
        initial_query = np.clip(initial_query, *gpr.query_bounds[side])
    initial = mpgs[side].query(initial_query).replace(y0=q_start)
    hold = builder.AddNamedSystem("hold_reference", HoldReference(
        stiffness_hold=switcher_config.stiffness_high, damping_hold=switcher_config.damping_high))
    restart = None
    if kind.restart_on_release:
        restart = builder.AddNamedSystem("restart", Adder(2, 1))  # > 0.5 while LOW or holding
        builder.Connect(mode, restart.get_input_port(0))
        builder.Connect(watchdog.GetOutputPort("hold"), restart.get_input_port(1))
    # The DMP chain sees an arm whose controller is the hold reference and whose measured
    # positions are the status message's.
    demux = builder.AddNamedSystem("measured_state_demux", Demultiplexer([n, n]))
    builder.Connect(state_port, demux.get_input_port(0))
    seen = ArmHandles(robot=robot, plant=plant, scene_graph=None, model_instance=None, controller=hold,
                      state_demux=demux)
    sequencer = None
    if grasp_sequence is not None:  # dmp -> grasp_sequencer -> hold_reference, as add_switching_primitives
        from drake_dmp.kinematics import SerialChainKinematics

        kin = SerialChainKinematics(plant, frame_name=frame_name)
        seen, sequencer = sw.sequencer_arm(builder, arm=seen, kin=kin, config=grasp_sequence,
                                           fixed_joints=sw.fixed_joints_of(kin, q_start))
    chain = add_dmp_chain(builder, arm=seen, query_system=gpr, query_port=p_WE,
                          primitive_port=selector.GetOutputPort("primitive"), initial_params=initial,
                          enable_port=enable, restart_port=None if restart is None else restart.get_output_port())
    for name in ("stiffness", "damping"):
        builder.Connect(switcher.GetOutputPort(name), hold.GetInputPort(name))
    for name in ("hold", "stale", "q_hold"):
        builder.Connect(watchdog.GetOutputPort(name), hold.GetInputPort(name))

    # The impedance law on the control plant, without the gravity term the robot adds itself.
    controller = builder.AddNamedSystem("controller", VariableImpedanceController(plant))
    builder.Connect(state_port, controller.GetInputPort("state"))
    for name in ("q_desired", "v_desired", "stiffness", "damping"):
        builder.Connect(hold.GetOutputPort(name), controller.GetInputPort(name))
    gravity = builder.AddNamedSystem("gravity_compensation", InverseDynamics(
        plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
    builder.Connect(state_port, gravity.get_input_port_estimated_state())
    both = builder.AddNamedSystem("torque_terms", Multiplexer([n, n]))
    builder.Connect(controller.GetOutputPort("actuation"), both.get_input_port(0))
    builder.Connect(gravity.get_output_port_generalized_force(), both.get_input_port(1))
    torque = builder.AddNamedSystem("torque_command", MatrixGain(np.hstack([np.eye(n), -np.eye(n)])))
    builder.Connect(both.get_output_port(0), torque.get_input_port())

    # Command out.
    sender = builder.AddNamedSystem("iiwa_command_sender", IiwaCommandSender(n, IiwaControlMode.kPositionAndTorque))
    builder.Connect(hold.GetOutputPort("q_desired"), sender.GetInputPort("position"))
    builder.Connect(torque.get_output_port(), sender.GetInputPort("torque"))
    publisher = builder.AddNamedSystem("iiwa_command_publisher", LcmPublisherSystem.Make(
        config.command_channel, lcmt_iiwa_command, lcm, publish_period=period, publish_offset=config.command_offset,
        use_cpp_serializer=True))
    builder.Connect(sender.get_output_port(), publisher.get_input_port())
    logged = {}
    if sequencer is not None:
        logged = sw.add_grasp_sequence_between(builder, sequencer=sequencer, dmp=chain.dmp, point=point,
                                               mode_port=mode)
        logged.pop("q_command", None)
        logged.update(_add_gripper_controller(builder, lcm=lcm, config=config, sequencer=sequencer,
                                              force_limit=gripper_force_limit))

    handles = IiwaControllerLcmHandles(
        config=config, control_plant=plant, lcm_interface=interface, status_subscriber=subscriber,
        status_check=check, status_receiver=receiver, watchdog=watchdog, switcher=switcher, point=point,
        selector=selector, gpr_query=chain.gpr_query, dmp=chain.dmp, hold_reference=hold, controller=controller,
        command_sender=sender, command_publisher=publisher, measured_state_port=state_port,
        torque_command_port=torque.get_output_port())
    log_period = period if log_period is None else log_period
    for name, port in (("state", state_port), ("q_desired", hold.GetOutputPort("q_desired")),
                       ("v_desired", hold.GetOutputPort("v_desired")), ("mode", mode),
                       ("stiffness", hold.GetOutputPort("stiffness")),
                       ("tau_external", receiver.GetOutputPort("torque_external")),
                       ("torque_command", torque.get_output_port()), ("hold", watchdog.GetOutputPort("hold")),
                       ("stale", watchdog.GetOutputPort("stale")), ("primitive", selector.GetOutputPort("primitive")),
                       ("active", chain.gpr_query.GetOutputPort("active")),
                       ("query_used", chain.gpr_query.GetOutputPort("query_used")),
                       ("phase", chain.dmp.GetOutputPort("phase")), *logged.items()):
        _log(builder, handles.loggers, name, port, log_period)
    handles.sequencer = sequencer
    return handles


def _add_gripper_controller(builder, *, lcm, config, sequencer, force_limit) -> dict:
    """The controller's gripper on Drake's WSG messages; returns the received status ports."""
    from drake import lcmt_schunk_wsg_command, lcmt_schunk_wsg_status
    from pydrake.manipulation import SchunkWsgCommandSender, SchunkWsgStatusReceiver
    from pydrake.systems.lcm import LcmPublisherSystem, LcmSubscriberSystem

    sender = builder.AddNamedSystem("wsg_command_sender", SchunkWsgCommandSender(default_force_limit=force_limit))
    builder.Connect(sequencer.GetOutputPort("gripper_command"), sender.GetInputPort("position"))
    publisher = builder.AddNamedSystem("wsg_command_publisher", LcmPublisherSystem.Make(
        config.wsg_command_channel, lcmt_schunk_wsg_command, lcm, publish_period=config.status_period,
        publish_offset=config.command_offset, use_cpp_serializer=True))
    builder.Connect(sender.get_output_port(), publisher.get_input_port())
    subscriber = builder.AddNamedSystem("wsg_status_subscriber", LcmSubscriberSystem.Make(
        config.wsg_status_channel, lcmt_schunk_wsg_status, lcm, use_cpp_serializer=True))
    receiver = builder.AddNamedSystem("wsg_status_receiver", SchunkWsgStatusReceiver())
    builder.Connect(subscriber.get_output_port(), receiver.get_input_port(0))
    return {"wsg_state": receiver.GetOutputPort("state"), "wsg_force": receiver.GetOutputPort("force")}


def _arm_only(builder, *, robot, time_step, q_start, where):
    """The arm-only scene: (plant, scene_graph, arm instance, control plant, None)."""
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph

    from drake_dmp._validate import check_vector
    from drake_dmp.systems.builders.closed_loop import add_robot

    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    instance = add_robot(plant, robot=robot)
    plant.Finalize()
    plant.SetDefaultPositions(instance, check_vector(q_start, plant.num_velocities(instance), f"{where}: q_start"))
    return plant, scene_graph, instance, _control_plant(robot, time_step), None


def _grasp_station(builder, *, station_config, q_start):
    """The grasp station (``add_grasp_station(arm_controller=False)``: the arm's
    actuation is left for the LCM driver). (plant, scene_graph, arm instance, control plant,
    the GraspStationHandles.)"""
    from drake_dmp.systems.builders.station import add_grasp_station

    station = add_grasp_station(builder, config=station_config, q_start=q_start, arm_controller=False)
    return station.plant, station.scene_graph, station.arm_instance, station.control_plant, station


def add_iiwa_station_lcm(builder: DiagramBuilder, *, lcm, q_start, pushes=(), config: IiwaLcmConfig | None = None,
                         station_config=None, robot: str = "iiwa", time_step: float = 0.001,
                         observer_gain=IIWA_OBSERVER_GAIN, log_period: float | None = None) -> IiwaStationLcmHandles:
    """Adds the station half: the simulated arm (a discrete MultibodyPlant of ``time_step``,
    starting at rest at ``q_start``) that speaks the iiwa driver's messages -- the arm alone
    (``robot``), or, with ``station_config`` (a
    :class:`~drake_dmp.systems.builders.station.GraspStationConfig`), the grasp station of the
    physical Sec. 3.3 (iiwa + actuated gripper + table + object in a SAP plant, a control plant
    with the configured model error, joint-torque noise, the outcome monitor).

    ``lcmt_iiwa_command`` (position and torque) is received, checked and applied as the
    cabinet applies a torque-mode command: Drake's ``SimIiwaDriver`` in ``torque_only`` mode,
    actuation = gravity compensation of the control plant (the station's model, with its model
    error) + the commanded torque; the commanded position is reported back (a cabinet whose
    joint impedance is zero, as drake-iiwa-driver's DrakeFRITorqueOnlyDriver, does not track
    it). Before the first command the torque is zero (the arm floats, gravity-compensated).
    ``lcmt_iiwa_status`` goes out every ``status_period`` (from t = 0) with the plant's q, v,
    the commanded position and torque, the applied actuation as ``joint_torque_measured`` and
    the station's own estimate of the external torque as ``joint_torque_external``
    (``InverseDynamicsTorqueEstimator`` on the control plant, from the simulated arm's last
    step and its measured -- with the grasp station noisy -- joint torques, gain
    ``observer_gain``); ``SimIiwaDriver``'s own ``torque_external`` is the plant's generalized
    contact force, which does not see the pushes. ``pushes`` (PushConfig) act on the plant.

    With the grasp station the gripper speaks Drake's WSG messages: ``lcmt_schunk_wsg_command``
    (target width, force limit) -> ``SchunkWsgCommandReceiver`` -> the station's gripper
    command and its WSG controller's force limit (open and 2 x squeeze force before the first
    command); ``lcmt_schunk_wsg_status`` (width, speed, grip force) every
    ``wsg_status_period``.

    Logged (every ``log_period``, default the plant step; the sinks are named
    ``log_station_<signal>``): ``state`` (the arm's [q; v]), ``actuation`` (applied),
    ``tau_external`` (the station's estimate), ``force_W`` (the pushes' total force); with the
    grasp station ``outcome`` (every ``outcome.period``), ``object_state``, ``gripper_state``.
    """
    from drake import lcmt_iiwa_command, lcmt_iiwa_status
    from pydrake.manipulation import IiwaCommandReceiver, IiwaControlMode, IiwaDriver, IiwaStatusSender, \
        SimIiwaDriver
    from pydrake.systems.lcm import LcmPublisherSystem, LcmSubscriberSystem

    from drake_dmp.systems.control import add_inverse_dynamics_torque_estimator
    from drake_dmp.systems.lcm import IiwaCommandCheck
    from drake_dmp.systems.sources import add_perturbation_source

    where = "add_iiwa_station_lcm"
    config = (config or IiwaLcmConfig()).check(where)
    if station_config is None:
        plant, scene_graph, instance, control_plant, grasp = _arm_only(
            builder, robot=robot, time_step=time_step, q_start=q_start, where=where)
        state_port, acceleration_port, torque_port = (
            plant.get_state_output_port(), plant.get_generalized_acceleration_output_port(),
            plant.get_net_actuation_output_port())
    else:
        if robot != "iiwa":
            raise ValueError(f"{where}: the grasp station holds the iiwa, got robot={robot!r}")
        plant, scene_graph, instance, control_plant, grasp = _grasp_station(
            builder, station_config=station_config, q_start=q_start)
        arm = grasp.arm
        state_port, acceleration_port, torque_port = (
            arm.state_port, arm.generalized_acceleration_port, arm.net_actuation_port)
        time_step = plant.time_step()
    n = plant.num_velocities(instance)
    interface = add_lcm_interface(builder, lcm)

    subscriber = builder.AddNamedSystem("iiwa_command_subscriber", LcmSubscriberSystem.Make(
        config.command_channel, lcmt_iiwa_command, lcm, use_cpp_serializer=True))
    check = builder.AddNamedSystem("iiwa_command_check", IiwaCommandCheck(num_joints=n, channel=config.command_channel))
    receiver = builder.AddNamedSystem("iiwa_command_receiver", IiwaCommandReceiver(n, IiwaControlMode.kPositionAndTorque))
    builder.Connect(subscriber.get_output_port(), check.get_input_port(0))
    builder.Connect(check.GetOutputPort("lcmt_iiwa_command"), receiver.GetInputPort("lcmt_iiwa_command"))
    split = builder.AddNamedSystem("station_state_demux", Demultiplexer([n, n]))
    builder.Connect(plant.get_state_output_port(instance), split.get_input_port(0))
    builder.Connect(split.get_output_port(0), receiver.GetInputPort("position_measured"))

    driver = builder.AddNamedSystem("iiwa_driver", SimIiwaDriver(IiwaDriver(control_mode="torque_only"),
                                                                 control_plant))
    builder.Connect(plant.get_state_output_port(instance), driver.GetInputPort("state"))
    builder.Connect(plant.get_generalized_contact_forces_output_port(instance),
                    driver.GetInputPort("generalized_contact_forces"))
    builder.Connect(receiver.GetOutputPort("torque"), driver.GetInputPort("torque"))
    builder.Connect(driver.GetOutputPort("actuation"), plant.get_actuation_input_port(instance))

    observer = add_inverse_dynamics_torque_estimator(builder, plant=control_plant, gain=observer_gain,
                                                     state_port=state_port, acceleration_port=acceleration_port,
                                                     net_actuation_port=torque_port)
    source = add_perturbation_source(builder, plant=plant, pushes=list(pushes))

    sender = builder.AddNamedSystem("iiwa_status_sender", IiwaStatusSender(n))
    for port, name in ((receiver.GetOutputPort("position"), "position_commanded"),
                       (split.get_output_port(0), "position_measured"),
                       (split.get_output_port(1), "velocity_estimated"),
                       (receiver.GetOutputPort("torque"), "torque_commanded"),
                       (driver.GetOutputPort("torque_measured"), "torque_measured"),
                       (observer.GetOutputPort("tau_external"), "torque_external")):
        builder.Connect(port, sender.GetInputPort(name))
    publisher = builder.AddNamedSystem("iiwa_status_publisher", LcmPublisherSystem.Make(
        config.status_channel, lcmt_iiwa_status, lcm, publish_period=config.status_period, use_cpp_serializer=True))
    builder.Connect(sender.get_output_port(), publisher.get_input_port())

    handles = IiwaStationLcmHandles(
        config=config, plant=plant, scene_graph=scene_graph, model_instance=instance, control_plant=control_plant,
        lcm_interface=interface, command_subscriber=subscriber, command_check=check, command_receiver=receiver,
        driver=driver, observer=observer, perturbation=source, status_sender=sender, status_publisher=publisher,
        grasp_station=grasp)
    log_period = time_step if log_period is None else log_period
    logged = [("state", plant.get_state_output_port(instance)), ("actuation", driver.GetOutputPort("actuation")),
              ("tau_external", observer.GetOutputPort("tau_external")), ("force_W", source.GetOutputPort("force_W"))]
    if grasp is not None:
        _add_gripper_station(builder, lcm=lcm, config=config, grasp=grasp)
        _log(builder, handles.loggers, "outcome", grasp.outcome_port, grasp.config.outcome.period, prefix="station_")
        logged += [("object_state", grasp.object_state_port), ("gripper_state", grasp.gripper_state_port)]
    for name, port in logged:
        _log(builder, handles.loggers, name, port, log_period, prefix="station_")
    return handles


def _add_gripper_station(builder, *, lcm, config, grasp) -> None:
    """The grasp station's gripper on Drake's WSG messages (see :func:`add_iiwa_station_lcm`)."""
    from drake import lcmt_schunk_wsg_command, lcmt_schunk_wsg_status
    from pydrake.manipulation import MakeMultibodyStateToWsgStateSystem, SchunkWsgCommandReceiver, \
        SchunkWsgStatusSender
    from pydrake.systems.lcm import LcmPublisherSystem, LcmSubscriberSystem

    g = grasp.config.gripper
    subscriber = builder.AddNamedSystem("wsg_command_subscriber", LcmSubscriberSystem.Make(
        config.wsg_command_channel, lcmt_schunk_wsg_command, lcm, use_cpp_serializer=True))
    receiver = builder.AddNamedSystem("wsg_command_receiver", SchunkWsgCommandReceiver(
        initial_position=g.open_width, initial_force=2.0 * g.squeeze_force))
    builder.Connect(subscriber.get_output_port(), receiver.get_input_port(0))
    builder.Connect(receiver.GetOutputPort("position"), grasp.gripper_command_input)
    builder.Connect(receiver.GetOutputPort("force_limit"), grasp.gripper_controller.GetInputPort("force_limit"))
    to_wsg = builder.AddNamedSystem("wsg_state", MakeMultibodyStateToWsgStateSystem())
    builder.Connect(grasp.gripper_state_port, to_wsg.get_input_port())
    sender = builder.AddNamedSystem("wsg_status_sender", SchunkWsgStatusSender())
    builder.Connect(to_wsg.get_output_port(), sender.get_input_port(0))
    builder.Connect(grasp.grip_force_port, sender.get_input_port(1))
    publisher = builder.AddNamedSystem("wsg_status_publisher", LcmPublisherSystem.Make(
        config.wsg_status_channel, lcmt_schunk_wsg_status, lcm, publish_period=config.wsg_status_period,
        use_cpp_serializer=True))
    builder.Connect(sender.get_output_port(0), publisher.get_input_port())


def prime_status(station: IiwaStationLcmHandles, root_context) -> None:
    """Publishes the station's status at the initial state and handles the LCM's
    subscriptions, before ``Simulator.Initialize()`` of a diagram holding both halves: the
    controller then starts from the arm's measured state at t = 0, as it does on a robot whose
    driver runs before the controller (there ``IiwaLcmConfig.wait_for_status`` waits for it).
    With the grasp station it also seeds the torque noise (``seed_noise``)."""
    if station.grasp_station is not None:
        station.grasp_station.seed_noise(root_context)
    publisher = station.status_publisher
    publisher.ForcedPublish(publisher.GetMyContextFromRoot(root_context))
    station.lcm_interface.HandleSubscriptions(0)


@dataclasses.dataclass
class IiwaLcmLoopHandles:
    """The two halves of :func:`add_iiwa_lcm_loop` in one diagram, and the relay between
    them (None without dropped messages)."""

    station: IiwaStationLcmHandles
    controller: IiwaControllerLcmHandles
    relay: object = None

    def prime(self, root_context) -> None:
        """:func:`prime_status` (call before ``Simulator.Initialize()``)."""
        prime_status(self.station, root_context)


def add_iiwa_lcm_loop(builder: DiagramBuilder, *, lcm, q_start, pushes=(), config: IiwaLcmConfig | None = None,
                      station_config=None, status_drop=(), time_step: float = 0.001,
                      station_log_period: float | None = None, **loop) -> IiwaLcmLoopHandles:
    """Both halves in one diagram on one LCM (``DrakeLcm("memq://")``), sharing one
    ``LcmInterfaceSystem``: the station (:func:`add_iiwa_station_lcm`, ``pushes``, the grasp
    station with ``station_config``) and the
    controller (:func:`add_iiwa_controller_lcm`, ``loop`` its Sec. 3.3 arguments). They share
    nothing but the LCM. ``status_drop``: (t_start, duration) windows whose status messages
    are lost -- the station then publishes on ``<status_channel>_STATION`` and an
    :class:`~drake_dmp.systems.lcm.LcmChannelRelay` copies the others to the controller's
    channel. Call ``handles.prime(context)`` before initializing the simulator."""
    from drake_dmp.systems.lcm import LcmChannelRelay

    config = (config or IiwaLcmConfig()).check("add_iiwa_lcm_loop")
    station_lcm, relay = config, None
    if status_drop:
        station_lcm = dataclasses.replace(config, status_channel=f"{config.status_channel}_STATION")
        relay = LcmChannelRelay(lcm, source=station_lcm.status_channel, target=config.status_channel,
                                drop=status_drop)
    station = add_iiwa_station_lcm(builder, lcm=lcm, q_start=q_start, pushes=pushes, config=station_lcm,
                                   station_config=station_config, time_step=time_step,
                                   log_period=station_log_period)
    controller = add_iiwa_controller_lcm(builder, lcm=lcm, q_start=q_start, config=config, **loop)
    return IiwaLcmLoopHandles(station=station, controller=controller, relay=relay)
