"""The Sec. 3.3 controller as one Diagram that connects to a station by port names.

:func:`make_dmp_controller` holds the whole controller on its own control plant (as Drake's
``InverseDynamicsController`` does): the grasp point's position from the measured joints, the
selector of the primitive (the side of a plane through the object), the GPR query every
``query_period``, the DMP (held while the arm is pushed, restarted from the measured
configuration on release), the stiffness switcher on the measured external torque, the grasp
sequence at the end of the reach and the joint impedance law. Its ports carry the names of the
station's (:mod:`drake_dmp.station`), so the same diagram runs against the simulated station, the
station's LCM interface or a robot::

    controller = builder.AddSystem(make_dmp_controller(config, mpgs=mpgs, control_plant=plant))
    station = builder.AddSystem(make_station(scenario))
    connect_by_name(builder, controller, station)

Inputs: ``<arm>.position_measured``, ``<arm>.velocity_estimated``, ``<arm>.torque_external``.
With a status hold also ``<arm>.time_measured`` and ``<arm>.status_received``.
Outputs: ``<arm>.position`` (the joint reference), ``<arm>.feedforward_torque`` (the impedance
law's torque without the gravity compensation that the arm's driver adds), ``<gripper>.position``
(with a grasp) and, to log, ``mode``, ``stiffness``, ``damping`` (the law's gains), ``primitive``,
``active``, ``query_used``, ``dmp_params``, ``variance``, ``q_desired``, ``v_desired`` (the DMP's),
``phase``, ``p_WE``, ``v_WE``, (with a grasp) ``stage`` and (with a status hold) ``hold``, ``stale``.
"""

import dataclasses
import typing

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, Multiplexer, PortSwitch, SharedPointerSystem

from drake_dmp import robots
from drake_dmp._validate import check_vector
from drake_dmp.kinematics import SerialChainKinematics
from drake_dmp.mpg import MPG, GoalOnlyMPG
from drake_dmp.systems.control import StiffnessSwitcher, StiffnessSwitcherConfig
from drake_dmp.systems.dmp_system import DmpSystem
from drake_dmp.systems.gains import default_iiwa_switcher_config
from drake_dmp.systems.gpr_query import SampledGprQuerySystem
from drake_dmp.systems.grasp_sequence import GraspSequenceConfig, GraspSequencer
from drake_dmp.systems.impedance import CppImpedanceController
from drake_dmp.systems.lcm import HoldReference, StatusWatchdog
from drake_dmp.systems.points import EndEffectorPoint
from drake_dmp.systems.supervision import PrimitiveSelector

__all__ = ["SWITCHING_VARIANTS", "SwitchingVariant", "switching_variant", "StatusHoldConfig", "DmpControllerConfig",
           "make_dmp_controller", "connect_by_name"]

#: The variants of the Sec. 3.3 loop, all with the same observer, switcher and pushes:
#:
#: * ``generalized`` -- the paper's scheme: while the arm is pushed (LOW) a new movement is generalized every query
#:   period from the MPG of the side the hand is on; on release the newest one starts from the measured
#:   configuration.
#: * ``single_restart`` -- one DMP generalized at the start (its side's MPG), never recomputed; held while pushed,
#:   restarted from the measured configuration on release.
#: * ``single_continue`` -- the same plan, never held: it runs on while the arm is pushed.
#: * ``goal_only`` -- the start's side's MPG with every forcing weight zero (:class:`~drake_dmp.mpg.GoalOnlyMPG`:
#:   the DMP's goal attractor only), generalized at the start, held and restarted on release.
SWITCHING_VARIANTS = ("generalized", "single_restart", "single_continue", "goal_only")


@dataclasses.dataclass(frozen=True)
class SwitchingVariant:
    """What a variant of :data:`SWITCHING_VARIANTS` changes in the loop."""

    name: str
    regenerate: bool  # the query is enabled while LOW (the selector picks the side)
    restart_on_release: bool  # the DMP is held while LOW and restarted from the measured q
    goal_only: bool  # zero forcing weights


def switching_variant(name: str) -> SwitchingVariant:
    """The :class:`SwitchingVariant` named ``name`` (one of :data:`SWITCHING_VARIANTS`)."""
    if name not in SWITCHING_VARIANTS:
        raise ValueError(f"make_dmp_controller: variant must be one of {SWITCHING_VARIANTS}, got {name!r}")
    return SwitchingVariant(name=name, regenerate=name == "generalized",
                            restart_on_release=name != "single_continue", goal_only=name == "goal_only")


def variant_mpgs(variant: SwitchingVariant, mpgs) -> list:
    """The MPGs the variant's query system uses (:class:`GoalOnlyMPG` of each for ``goal_only``)."""
    return [GoalOnlyMPG(m) for m in mpgs] if variant.goal_only else list(mpgs)


def fixed_joints_of(kin, q) -> np.ndarray:
    """The joints that do not move the grasp point at ``q`` (e.g. the iiwa's last joint): their Jacobian columns
    are zero."""
    return np.flatnonzero(np.abs(kin.jacobian(np.asarray(q, dtype=float))).max(axis=0) < 1e-12)



@dataclasses.dataclass
class StatusHoldConfig:
    """The controller's safe state when the arm's status stops (over LCM): hold the last measured
    position, stiff, after more than ``timeout_periods`` status ``period`` s without a new status, until
    ``recovery_periods`` periods in a row bring one (:class:`~drake_dmp.systems.lcm.StatusWatchdog`)."""

    period: float = 0.005
    timeout_periods: int = 3
    recovery_periods: int = 20


@dataclasses.dataclass
class DmpControllerConfig:
    """The controller (loads with ``yaml_load_typed``). Metres, seconds.

    Attributes:
        arm, gripper: the prefixes of the ports (the station's model instances); ``gripper`` is
            used only with a ``grasp``.
        frame_name: the control plant's frame whose position is the query (the grasp point).
        variant: ``generalized`` (the paper's scheme), ``single_restart``, ``single_continue`` or
            ``goal_only`` (:data:`SWITCHING_VARIANTS`).
        p_WO, normal_W: the plane between the two primitives (primitive 0 where
            (p_WE - p_WO) . normal_W < 0) and ``hysteresis`` beyond it to switch.
        query_period: s between GPR queries while the arm is pushed (the paper's 0.03 s).
        initial_query: where the reach starts (its side picks the first primitive); ``q_start``:
            the arm's configuration there (the DMP's y0).
        switcher: the stiffness switcher's gains and rule.
        grasp: close, lift and hold at the end of the reach (None: the DMP drives the law).
        status_hold: with a :class:`StatusHoldConfig`, the inputs ``<arm>.time_measured`` and
            ``<arm>.status_received`` (the LCM interface's) drive a watchdog that holds the arm when
            the status stops (the DMP restarts from where the arm is when it returns); output ``hold``.
    """

    arm: str = "iiwa"
    gripper: str = "wsg"
    frame_name: str = robots.IIWA_GRASP_FRAME
    variant: str = "generalized"
    p_WO: typing.List[float] = dataclasses.field(default_factory=lambda: [0.55, 0.0, 0.25])
    normal_W: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 1.0, 0.0])
    hysteresis: float = 0.03
    query_period: float = 0.03
    initial_query: typing.List[float] = dataclasses.field(default_factory=list)
    q_start: typing.List[float] = dataclasses.field(default_factory=list)
    switcher: StiffnessSwitcherConfig = dataclasses.field(default_factory=default_iiwa_switcher_config)
    grasp: typing.Optional[GraspSequenceConfig] = None
    status_hold: typing.Optional[StatusHoldConfig] = None


def make_dmp_controller(config: DmpControllerConfig, *, mpgs, control_plant, query_bounds=None) -> Diagram:
    """The controller Diagram of ``config`` with the ports of the module docstring.

    Args:
        mpgs: two MPGs of the arm's joints with 3-D queries (the grasp point), indexed by side.
        control_plant: the arm's model (finalized, in no diagram; the controller keeps it alive).
        query_bounds: per side, the (lo, hi) box the queries are clamped to (None: no clamping).
    """
    where, kind = "make_dmp_controller", switching_variant(config.variant)
    mpgs = list(mpgs)
    if len(mpgs) != 2 or not all(isinstance(m, MPG) and m.query_dim == 3 for m in mpgs):
        raise ValueError(f"{where}: mpgs must be two MPGs with 3-D queries (one per side), got {mpgs!r}")
    n = control_plant.num_positions()
    p_WO = check_vector(config.p_WO, 3, f"{where}: config.p_WO")
    normal_W = check_vector(config.normal_W, 3, f"{where}: config.normal_W")
    initial_query = check_vector(config.initial_query, 3, f"{where}: config.initial_query")
    q_start = check_vector(config.q_start, n, f"{where}: config.q_start")
    time_step = control_plant.time_step()
    if not time_step > 0:
        raise ValueError(f"{where}: the control plant must be discrete (its time step is the loop's), "
                         f"got {time_step}")
    arm = config.arm
    builder = DiagramBuilder()
    SharedPointerSystem.AddToBuilder(builder, control_plant)
    state = builder.AddNamedSystem("measured_state", Multiplexer([n, n]))
    builder.ExportInput(state.get_input_port(0), f"{arm}.position_measured")
    builder.ExportInput(state.get_input_port(1), f"{arm}.velocity_estimated")

    switcher = builder.AddNamedSystem("switcher", StiffnessSwitcher(config=config.switcher, num_joints=n))
    builder.ExportInput(switcher.GetInputPort("tau_external"), f"{arm}.torque_external")
    mode = switcher.GetOutputPort("mode")
    point = builder.AddNamedSystem("end_effector", EndEffectorPoint(plant=control_plant, frame_name=config.frame_name))
    builder.Connect(state.get_output_port(0), point.GetInputPort("state"))
    p_WE = point.GetOutputPort("p_WE")
    enable = mode if kind.regenerate else builder.AddNamedSystem(
        "never", ConstantVectorSource([0.0])).get_output_port()
    side = int(np.dot(initial_query - p_WO, normal_W) >= 0.0)
    selector = builder.AddNamedSystem("primitive_selector", PrimitiveSelector(
        p_WO=p_WO, normal_W=normal_W, hysteresis=config.hysteresis, period=config.query_period,
        offset=max(0.0, config.query_period - time_step), initial_primitive=side))
    builder.Connect(p_WE, selector.GetInputPort("p_WE"))
    builder.Connect(enable, selector.GetInputPort("enable"))
    mpgs = variant_mpgs(kind, mpgs)
    gpr = builder.AddNamedSystem("gpr_query", SampledGprQuerySystem(
        mpgs=mpgs, period=config.query_period, query_bounds=query_bounds))
    if query_bounds is not None:
        initial_query = np.clip(initial_query, *gpr.query_bounds[side])
    initial = mpgs[side].query(initial_query).replace(y0=q_start)
    dmp = builder.AddNamedSystem("dmp", DmpSystem(
        n_basis=mpgs[side].n_basis, dof=n, config=mpgs[side].config, initial_params=initial, start_from_params_y0=False,
        restart_period=time_step if kind.restart_on_release else None))
    builder.Connect(p_WE, gpr.GetInputPort("query"))
    builder.Connect(enable, gpr.GetInputPort("enable"))
    builder.Connect(selector.GetOutputPort("primitive"), gpr.GetInputPort("primitive"))
    builder.Connect(gpr.GetOutputPort("dmp_params"), dmp.GetInputPort("dmp_params"))
    watchdog = None
    if config.status_hold is not None:
        h = config.status_hold
        watchdog = builder.AddNamedSystem("status_watchdog", StatusWatchdog(
            num_joints=n, period=h.period, timeout_periods=h.timeout_periods, recovery_periods=h.recovery_periods,
            channel=f"{arm} status"))
        builder.ExportInput(watchdog.GetInputPort("time_measured"), f"{arm}.time_measured")
        builder.ExportInput(watchdog.GetInputPort("received"), f"{arm}.status_received")
        builder.ConnectInput(f"{arm}.position_measured", watchdog.GetInputPort("position_measured"))
    if kind.restart_on_release:
        restart = mode
        if watchdog is not None:  # restart (from the measured q) after a hold as after a push
            adder = builder.AddNamedSystem("restart", Adder(2, 1))
            builder.Connect(mode, adder.get_input_port(0))
            builder.Connect(watchdog.GetOutputPort("hold"), adder.get_input_port(1))
            restart = adder.get_output_port()
        builder.Connect(restart, dmp.GetInputPort("restart"))
        builder.ConnectInput(f"{arm}.position_measured", dmp.GetInputPort("y_start"))

    law = builder.AddNamedSystem("controller", CppImpedanceController(control_plant, gravity_by_driver=True))
    builder.Connect(state.get_output_port(0), law.GetInputPort("state"))
    references = {"q_desired": dmp.GetOutputPort("y_desired"), "v_desired": dmp.GetOutputPort("yd_desired")}
    if config.grasp is not None:
        references = _add_grasp_sequence(builder, config=config, control_plant=control_plant, q_start=q_start,
                                         dmp=dmp, point=point, mode=mode, references=references)
    references.update(stiffness=switcher.GetOutputPort("stiffness"), damping=switcher.GetOutputPort("damping"))
    if watchdog is not None:
        hold = builder.AddNamedSystem("hold_reference", HoldReference(
            stiffness_hold=config.switcher.stiffness_high, damping_hold=config.switcher.damping_high))
        for name, port in references.items():
            builder.Connect(port, hold.GetInputPort(name))
        for name in ("hold", "stale", "q_hold"):
            builder.Connect(watchdog.GetOutputPort(name), hold.GetInputPort(name))
        references = {name: hold.GetOutputPort(name) for name in references}
        builder.ExportOutput(watchdog.GetOutputPort("hold"), "hold")
        builder.ExportOutput(watchdog.GetOutputPort("stale"), "stale")
    for name, port in references.items():
        builder.Connect(port, law.GetInputPort(name))
    builder.ExportOutput(references["q_desired"], f"{arm}.position")
    builder.ExportOutput(law.GetOutputPort("actuation"), f"{arm}.feedforward_torque")
    for name, port in (("mode", mode), ("stiffness", references["stiffness"]), ("damping", references["damping"]),
                       ("primitive", selector.GetOutputPort("primitive")), ("active", gpr.GetOutputPort("active")),
                       ("query_used", gpr.GetOutputPort("query_used")), ("dmp_params", gpr.GetOutputPort("dmp_params")),
                       ("variance", gpr.GetOutputPort("variance")), ("q_desired", dmp.GetOutputPort("y_desired")),
                       ("v_desired", dmp.GetOutputPort("yd_desired")), ("phase", dmp.GetOutputPort("phase")),
                       ("p_WE", p_WE), ("v_WE", point.GetOutputPort("v_WE"))):
        builder.ExportOutput(port, name)
    diagram = builder.Build()
    diagram.set_name("dmp_controller")
    return diagram


def _add_grasp_sequence(builder, *, config, control_plant, q_start, dmp, point, mode, references) -> dict:
    """A GraspSequencer and, per reference, a PortSwitch between the DMP's (while reaching: C++ only)
    and the sequencer's (after the close command); returns the switched references."""
    grasp = config.grasp
    kin = SerialChainKinematics(control_plant, frame_name=config.frame_name)
    n = control_plant.num_positions()
    switches = {}
    for name in references:
        switch = builder.AddNamedSystem(f"{name}_switch", PortSwitch(n))
        switches[name] = (switch, switch.DeclareInputPort("dmp"), switch.DeclareInputPort("sequencer"))
    _, dmp_in, sequence_in = switches["q_desired"]
    sequencer = builder.AddNamedSystem("grasp_sequencer", GraspSequencer(
        kin=kin, config=grasp, fixed_joints=fixed_joints_of(kin, q_start),
        selector_indices=(dmp_in.get_index(), sequence_in.get_index())))
    for name, port in (("q_dmp", "y_desired"), ("v_dmp", "yd_desired"), ("a_dmp", "ydd_desired"),
                       ("phase", "phase")):
        builder.Connect(dmp.GetOutputPort(port), sequencer.GetInputPort(name))
    builder.Connect(point.GetOutputPort("v_WE"), sequencer.GetInputPort("v_WE"))
    builder.Connect(mode, sequencer.GetInputPort("mode"))
    switched = {}
    for name, (switch, dmp_input, sequence_input) in switches.items():
        builder.Connect(references[name], dmp_input)
        builder.Connect(sequencer.GetOutputPort(name), sequence_input)
        builder.Connect(sequencer.GetOutputPort("reference_selector"), switch.get_port_selector_input_port())
        switched[name] = switch.get_output_port()
    builder.ExportOutput(sequencer.GetOutputPort("gripper_command"), f"{config.gripper}.position")
    builder.ExportOutput(sequencer.GetOutputPort("stage"), "stage")
    return switched


def connect_by_name(builder: DiagramBuilder, source, sink) -> list[str]:
    """Connects every output port of ``source`` to the input port of ``sink`` with the same name,
    and every output of ``sink`` to the same-named input of ``source``; returns the names connected.
    Ports without a partner stay unconnected (e.g. a station's sim-only outputs)."""
    connected = []
    for a, b in ((source, sink), (sink, source)):
        for i in range(a.num_output_ports()):
            name = a.get_output_port(i).get_name()
            if b.HasInputPort(name):
                builder.Connect(a.get_output_port(i), b.GetInputPort(name))
                connected.append(name)
    return connected
