"""Builders: a robot arm with its impedance controller, the GPR -> DMP chain, interaction
control and loggers, added to a DiagramBuilder; each returns a small dataclass of handles.

The pieces compose (every function adds systems and connections, none builds the diagram)::

    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot="iiwa", constant_gains=False)
    interaction = add_interaction_control(builder, arm=arm)
    chain = add_dmp_chain(builder, arm=arm, mpg=mpg, query=q,
                          restart_port=interaction.switcher.GetOutputPort("mode"))
    handles = ClosedLoopHandles(arm=arm, chain=chain, interaction=interaction)
    handles.loggers.update(add_loggers(builder, handles))
    diagram = builder.Build()

or, from a :class:`ClosedLoopConfig`, ``build_closed_loop(builder, config=..., mpg=...)``.

Wiring (ports in brackets only with the option)::

    query --> gpr_query.query
    gpr_query.dmp_params -> dmp.dmp_params
    dmp.y_desired ------> controller.q_desired
    dmp.yd_desired -----> controller.v_desired
    [dmp.ydd_desired ---> controller.a_desired]         feedforward_acceleration
    plant.state -> demux -> q -> dmp.y_start             restart_port given
                         [-> v -> dmp.yd_start]          restart_from_velocity
    restart_port -------> dmp.restart
    plant.state --------> controller.state, [observer.state]
    controller.actuation -> plant.actuation
    [plant.generalized_acceleration, net_actuation -> observer]
    [observer.tau_external -> switcher.tau_external]
    [switcher.stiffness / damping -> controller.stiffness / damping]
    or constant stiffness / damping sources -> controller

With the switcher's ``mode`` as the restart: while LOW (mode = 1) the DMP is held at the
measured configuration, so the compliant arm is not pulled back along the old plan; when the
push ends (mode = 0) the movement starts again from where the arm is, with the parameters the
GPR holds then.

The plant holds the arm only (the controller and observer need a fully actuated plant with
q̇ = v). The HOAP-3 arm is the chest (welded: its frame is the world frame, as in
:func:`drake_dmp.robots.make_hoap3_arm_plant`) and one 4-joint arm.
"""

import dataclasses

import numpy as np
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, StartMeshcat
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import (ConstantVectorSource, Demultiplexer, FirstOrderLowPassFilter, LogVectorOutput,
                                        MatrixGain, Multiplexer, PassThrough)

from drake_dmp import robots
from drake_dmp.mpg import MPG
from drake_dmp.robots import HOAP3_NOMINAL_POSITIONS, HOAP3_STIFFNESS, IIWA_OBSERVER_GAIN
from drake_dmp.systems.control import (
    impedance_damping, StiffnessSwitcher, StiffnessSwitcherConfig, VariableImpedanceController,
    add_inverse_dynamics_torque_estimator)
from drake_dmp.systems.dmp_system import DmpSystem
from drake_dmp.systems._plant_checks import check_robot, hoap3_side, is_model_file
from drake_dmp.systems.gains import (ROBOTS, USER_ARM_NATURAL_FREQUENCY, USER_ARM_SATURATION_ERROR, JointGains,
                                     default_iiwa_switcher_config, default_joint_gains, user_arm_gains)
from drake_dmp.systems.gpr_query import GprQuerySystem, SampledGprQuerySystem
from drake_dmp.systems.handles import (HOAP3_BODY_PARTS, ArmHandles, ClosedLoopHandles, DmpChain, Hoap3BodyHandles,
                                       InteractionHandles, LimbHandles, MeshcatReplay, set_arm_state)
from drake_dmp.systems.simulation import AdvanceResult, advance_until, default_simulator_config, make_simulator
from drake_dmp.systems.supervision import ReachSupervisor, SteppingPattern
from drake_dmp.systems.vision import add_noisy_vision

# The builders' own names; the gains, handles and simulator helpers they return or use are
# defined in drake_dmp.systems.gains / .handles / .simulation (and importable from here too).
__all__ = [
    "ClosedLoopConfig",
    "add_robot",
    "add_arm_with_impedance_control",
    "set_arm_state",
    "start_plant_at",
    "add_hoap3_with_base_control",
    "add_dmp_chain",
    "add_vision_dmp_chain",
    "add_walk_then_reach",
    "add_interaction_control",
    "add_loggers",
   
    "build_closed_loop",
    "add_meshcat_replay",
]

_REEXPORTED = (ROBOTS, USER_ARM_NATURAL_FREQUENCY, USER_ARM_SATURATION_ERROR, JointGains, default_joint_gains,
               user_arm_gains, HOAP3_BODY_PARTS, ArmHandles, ClosedLoopHandles, DmpChain, Hoap3BodyHandles,
               InteractionHandles, LimbHandles, MeshcatReplay, AdvanceResult, advance_until, make_simulator,
               HOAP3_NOMINAL_POSITIONS, HOAP3_STIFFNESS)



# ---------------------------------------------------------------------------------------------
# Robots and configuration.


@dataclasses.dataclass
class ClosedLoopConfig:
    """The common parameters of a closed loop (loads with ``yaml_load_typed``).

    Attributes:
        robot: one of :data:`ROBOTS`.
        time_step: the plant's discrete time step, s (0 = continuous plant).
        gains: constant gains (empty = robot default); unused with ``interaction_control``.
        feedforward_acceleration: add M(q) ydd_desired in the controller.
        sampled_query: query the GPR every ``query_period`` (SampledGprQuerySystem) instead of
            continuously (GprQuerySystem).
        query_period: s; the paper recomputes every 0.03 s.
        goal_filter_time_constant: the DMP's goal filter T_g, s (0 = off).
        interaction_control: add the observer and the stiffness switcher; the switcher's mode
            restarts the DMP.
        observer_gain: 1/s, of the
            :class:`~drake_dmp.systems.control.InverseDynamicsTorqueEstimator`.
        switcher: the switcher's gains and rule (default: the iiwa's).
        restart_from_velocity: restart the DMP with the measured velocity (else from rest).
        log_period: period of the loggers, s (0 = every simulator step).
        simulator: integrator settings, applied by :func:`make_simulator`. The default
            (explicit Euler, fixed 1 ms steps) is for a discrete plant, whose periodic step
            bounds every simulator step; a continuous plant needs an error-controlled
            integrator here.
    """

    robot: str = "iiwa"
    time_step: float = 0.001
    gains: JointGains = dataclasses.field(default_factory=JointGains)
    feedforward_acceleration: bool = False
    sampled_query: bool = True
    query_period: float = 0.03
    goal_filter_time_constant: float = 0.0
    interaction_control: bool = False
    observer_gain: float = IIWA_OBSERVER_GAIN
    switcher: StiffnessSwitcherConfig = dataclasses.field(
        default_factory=default_iiwa_switcher_config)
    restart_from_velocity: bool = False
    log_period: float = 0.001
    simulator: SimulatorConfig = dataclasses.field(default_factory=default_simulator_config)


# ---------------------------------------------------------------------------------------------
# Handles.


# ---------------------------------------------------------------------------------------------
# The arm.


def add_robot(plant, *, robot):
    """Adds ``robot`` to ``plant`` (not finalized); returns its model instance.

    ``robot`` is one of :data:`ROBOTS` -- iiwa: :func:`drake_dmp.robots.add_iiwa` (gripper,
    welded at the origin); HOAP-3 arm: the chest welded at the origin with one arm, the model
    of :func:`drake_dmp.robots.make_hoap3_arm_plant` (instance ``"hoap3"``) -- or the path
    (str or ``os.PathLike``) of a URDF/SDF file of your own fixed-base, fully actuated arm,
    welded at its root body (:func:`drake_dmp.robots.add_arm_from_file`)."""
    check_robot(robot)
    if is_model_file(robot):
        return robots.add_arm_from_file(plant, robot)
    if robot == "iiwa":
        return robots.add_iiwa(plant)
    return robots.add_hoap3_arm(plant, side=hoap3_side(robot))


def _as_gains(gains, plant, robot) -> JointGains:
    default = default_joint_gains(plant, robot=robot)
    if gains is None:
        return default
    if not isinstance(gains, JointGains):
        raise ValueError(f"gains must be a JointGains or None, got {type(gains).__name__}")
    n = plant.num_velocities()
    out = JointGains(stiffness=list(gains.stiffness) or default.stiffness,
                     damping=list(gains.damping) or default.damping)
    for name in ("stiffness", "damping"):
        value = np.asarray(getattr(out, name), dtype=float)
        if value.shape != (n,) or not np.all(np.isfinite(value)) or np.any(value < 0):
            raise ValueError(f"gains.{name} must be {n} finite numbers >= 0, got "
                             f"{getattr(out, name)}")
    return out


def add_arm_with_impedance_control(builder: DiagramBuilder, *, robot: str = "iiwa",
                                   time_step: float = 0.001, gains: JointGains | None = None,
                                   constant_gains: bool = True,
                                   feedforward_acceleration: bool = False) -> ArmHandles:
    """Adds a MultibodyPlant + SceneGraph holding ``robot`` and its impedance controller.

    The plant is finalized; its state drives the controller, whose ``actuation`` drives the
    plant. The controller's ``q_desired`` / ``v_desired`` (and ``a_desired`` with
    ``feedforward_acceleration``) are left for :func:`add_dmp_chain`.

    Args:
        robot: ``"iiwa"`` (:func:`drake_dmp.robots.add_iiwa`, with its gripper, welded at the
            origin), ``"hoap3_right_arm"`` / ``"hoap3_left_arm"`` (chest welded at the
            origin, one arm), or the path of a URDF/SDF file of your own fixed-base, fully
            actuated arm (welded at its root body; default gains from :func:`user_arm_gains`;
            ValueError if it is not fully actuated with q̇ = v).
        time_step: the plant's discrete time step, s (0 for a continuous plant).
        gains: constant gains (None or empty fields: :func:`default_joint_gains`).
        constant_gains: connect ``gains`` through ConstantVectorSources; False leaves the
            controller's ``stiffness`` / ``damping`` for :func:`add_interaction_control`.
        feedforward_acceleration: passed to :class:`VariableImpedanceController`.
    """
    check_robot(robot)
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    instance = add_robot(plant, robot=robot)
    plant.Finalize()
    if is_model_file(robot):
        robots.check_fully_actuated_arm(plant, where=f"add_arm_with_impedance_control: {robot}")
        robot = str(robot)
    controller = builder.AddNamedSystem("controller", VariableImpedanceController(
        plant, feedforward_acceleration=feedforward_acceleration))
    builder.Connect(plant.get_state_output_port(), controller.GetInputPort("state"))
    builder.Connect(controller.GetOutputPort("actuation"), plant.get_actuation_input_port())
    nq, nv = plant.num_positions(), plant.num_velocities()
    demux = builder.AddNamedSystem("state_demux", Demultiplexer([nq, nv]))
    builder.Connect(plant.get_state_output_port(), demux.get_input_port(0))
    arm = ArmHandles(robot=robot, plant=plant, scene_graph=scene_graph, model_instance=instance,
                     controller=controller, state_demux=demux)
    if constant_gains:
        values = _as_gains(gains, plant, robot)
        for name in ("stiffness", "damping"):
            source = builder.AddNamedSystem(
                f"{name}_source", ConstantVectorSource(np.asarray(getattr(values, name))))
            builder.Connect(source.get_output_port(), controller.GetInputPort(name))
            setattr(arm, f"{name}_source", source)
    elif gains is not None:
        raise ValueError("gains are only used with constant_gains=True")
    return arm


# ---------------------------------------------------------------------------------------------
# The full-body HOAP-3: planar base and both arms under one impedance controller.


def _reference_interface(builder: DiagramBuilder, *, name: str, size: int):
    """A diagram ``name`` passing ``q_desired`` / ``v_desired`` (``size`` each) through."""
    inner = DiagramBuilder()
    for port in ("q_desired", "v_desired"):
        through = inner.AddNamedSystem(port, PassThrough(size))
        inner.ExportInput(through.get_input_port(), port)
        inner.ExportOutput(through.get_output_port(), port)
    diagram = inner.Build()
    diagram.set_name(name)
    return builder.AddSystem(diagram)


def add_hoap3_with_base_control(builder: DiagramBuilder, *, time_step: float = 0.001, base_stiffness,
                                arm_stiffness=HOAP3_STIFFNESS) -> Hoap3BodyHandles:
    """Adds the full-body HOAP-3 (:func:`drake_dmp.robots.add_hoap3`: planar base joints x, y,
    yaw and both arms) and one joint impedance controller on all 11 joints.

    The base joints are position-controlled with ``base_stiffness`` (N/m, N/m, N m/rad: a
    scripted walking pattern drives them, there are no legs); each arm gets ``arm_stiffness``
    (N m/rad, the left arm the same values). Damping: the critical damping of
    :func:`~drake_dmp.systems.control.impedance_damping` at the base at zero and the arms at
    :data:`HOAP3_NOMINAL_POSITIONS` (negated for the left arm), capped for the time step over
    that and the zero configuration.

    Wiring::

        <part>_references.q_desired / v_desired  (one diagram per part, the LimbHandles' inputs)
          -> q_desired_mux / v_desired_mux [3, 4, 4] -> [q/v_desired_order: P] -> controller
        plant.state -> controller.state;  controller.actuation -> plant.actuation
        plant.state -> state_demux -> q, v (the body's ArmHandles)
        plant.state -> parts_state (P^T on q and v) -> parts_state_demux -> each part's q, v

    Every part's references must be connected (e.g. a DMP through :func:`add_dmp_chain` with
    ``arm=handles.part("right_arm")``, a stepping pattern to the base, a constant posture).
    """
    base_stiffness = np.asarray(base_stiffness, dtype=float).reshape(-1)
    arm_stiffness = np.asarray(arm_stiffness, dtype=float).reshape(-1)
    if base_stiffness.shape != (3,) or not np.all(np.isfinite(base_stiffness)) or np.any(base_stiffness <= 0):
        raise ValueError(f"add_hoap3_with_base_control: base_stiffness must be 3 finite numbers > 0 (x, y, yaw), "
                         f"got {base_stiffness}")
    if arm_stiffness.shape != (4,) or not np.all(np.isfinite(arm_stiffness)) or np.any(arm_stiffness < 0):
        raise ValueError(f"add_hoap3_with_base_control: arm_stiffness must be 4 finite numbers >= 0, "
                         f"got {arm_stiffness}")
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    instance = robots.add_hoap3(plant)
    plant.Finalize()
    nq = plant.num_positions()
    names = robots.HOAP3_BASE_JOINTS + robots.HOAP3_RIGHT_ARM_JOINTS + robots.HOAP3_LEFT_ARM_JOINTS
    order = np.array([plant.GetJointByName(name).position_start() for name in names])
    P = np.zeros((nq, nq))
    P[order, np.arange(nq)] = 1.0  # plant vector = P @ [base, right, left]
    stiffness = P @ np.concatenate([base_stiffness, arm_stiffness, arm_stiffness])
    q_nominal = P @ np.concatenate([np.zeros(3), HOAP3_NOMINAL_POSITIONS, -np.asarray(HOAP3_NOMINAL_POSITIONS)])
    damping = impedance_damping(plant, stiffness=stiffness, q_nominal=q_nominal, q_stability=[np.zeros(nq)],
                                time_step=time_step or None)
    controller = builder.AddNamedSystem("controller", VariableImpedanceController(plant))
    builder.Connect(plant.get_state_output_port(), controller.GetInputPort("state"))
    builder.Connect(controller.GetOutputPort("actuation"), plant.get_actuation_input_port())
    sources = {}
    for name, value in (("stiffness", stiffness), ("damping", damping)):
        sources[name] = builder.AddNamedSystem(f"{name}_source", ConstantVectorSource(value))
        builder.Connect(sources[name].get_output_port(), controller.GetInputPort(name))
    # The parts' state, for the parts' measured positions / velocities.
    parts_state = builder.AddNamedSystem("parts_state", MatrixGain(np.kron(np.eye(2), P.T)))
    builder.Connect(plant.get_state_output_port(), parts_state.get_input_port())
    sizes = [3, 4, 4]
    parts_demux = builder.AddNamedSystem("parts_state_demux", Demultiplexer(sizes + sizes))
    builder.Connect(parts_state.get_output_port(), parts_demux.get_input_port(0))
    state_demux = builder.AddNamedSystem("state_demux", Demultiplexer([nq, plant.num_velocities()]))
    builder.Connect(plant.get_state_output_port(), state_demux.get_input_port(0))
    body = ArmHandles(robot="hoap3", plant=plant, scene_graph=scene_graph, model_instance=instance,
                      controller=controller, state_demux=state_demux, stiffness_source=sources["stiffness"],
                      damping_source=sources["damping"])
    parts = {}
    refs = {}
    for kind in ("q", "v"):
        mux = builder.AddNamedSystem(f"{kind}_desired_mux", Multiplexer(sizes))
        port = mux.get_output_port(0)
        if not np.array_equal(P, np.eye(nq)):
            gain = builder.AddNamedSystem(f"{kind}_desired_order", MatrixGain(P))
            builder.Connect(port, gain.get_input_port())
            port = gain.get_output_port()
        builder.Connect(port, controller.GetInputPort(f"{kind}_desired"))
        refs[kind] = (mux, port)
    for i, (part, size) in enumerate(zip(HOAP3_BODY_PARTS, sizes)):
        interface = _reference_interface(builder, name=f"{part}_references", size=size)
        for kind in ("q", "v"):
            builder.Connect(interface.GetOutputPort(f"{kind}_desired"), refs[kind][0].get_input_port(i))
        parts[part] = LimbHandles(robot=f"hoap3_{part}", plant=plant,
                                  controller=interface, measured_positions=parts_demux.get_output_port(i),
                                  measured_velocities=parts_demux.get_output_port(3 + i), num_joints=size)
    return Hoap3BodyHandles(body=body, parts=parts, plant_from_parts=P, q_desired=refs["q"][1],
                            v_desired=refs["v"][1])


def start_plant_at(arm: ArmHandles, *, q) -> None:
    """Makes ``q`` the arm's default positions (velocities zero), so that a context made after
    this starts the plant where the DMP starts. :func:`add_dmp_chain` calls it with the
    generalized start y0 whenever that is known when building (a constant ``query`` or an
    ``initial_query``): forgetting :func:`set_arm_state` then does not leave the plant at
    q = 0 while the DMP starts at y0 (which saturates the actuation in the first steps).
    Positions outside the joint limits are a ValueError naming the joint."""
    plant = arm.plant
    q = np.asarray(q, dtype=float).reshape(-1)
    if q.shape != (plant.num_positions(),) or not np.all(np.isfinite(q)):
        raise ValueError(f"start_plant_at: q must be {plant.num_positions()} finite numbers, got {q}")
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    outside = np.flatnonzero((q < lower - 1e-9) | (q > upper + 1e-9))
    if outside.size:
        i = int(outside[0])
        joint = next((plant.get_joint(j).name() for j in plant.GetJointIndices()
                      if plant.get_joint(j).num_positions() and plant.get_joint(j).position_start() == i), str(i))
        raise ValueError(f"start_plant_at: the start {q[i]:.4f} of joint {joint} is outside its limits "
                         f"[{lower[i]:.4f}, {upper[i]:.4f}]")
    plant.SetDefaultPositions(q)


# ---------------------------------------------------------------------------------------------
# The GPR -> DMP chain.


def _as_query(mpg, value, name):
    value = np.asarray(value, dtype=float).reshape(-1)
    if value.shape != (mpg.query_dim,) or not np.all(np.isfinite(value)):
        raise ValueError(f"add_dmp_chain: {name} must be {mpg.query_dim} finite numbers, "
                         f"got {value}")
    return value


def add_dmp_chain(builder: DiagramBuilder, *, arm: ArmHandles, mpg: MPG | None = None,
                  query_system=None, query_port: OutputPort | None = None, query=None,
                  initial_query=None, initial_params=None, sampled: bool | None = None,
                  period: float | None = None, goal_filter_time_constant: float = 0.0,
                  enable_port: OutputPort | None = None, restart_port: OutputPort | None = None,
                  restart_from_velocity: bool = False,
                  y_start_port: OutputPort | None = None, primitive_port: OutputPort | None = None,
                  gpr_name: str = "gpr_query", dmp_name: str = "dmp") -> DmpChain:
    """Adds query -> (Sampled)GprQuerySystem -> DmpSystem -> the arm controller's references.

    Args:
        arm: from :func:`add_arm_with_impedance_control`; the MPG's dof must be its joints.
        mpg: the trained MPG (default with ``query_system``: its ``mpg``).
        query_system: a prebuilt query system to add instead of making one (any system with a
            ``query`` input and a ``dmp_params`` output: e.g. a SampledGprQuerySystem of
            several MPGs, whose ``primitive`` input the caller connects, or a filtered one);
            ``sampled`` and ``period`` are then not used (ValueError if given).
        query_port: the output port that gives the query (e.g. vision); or
        query: a constant query (a ConstantVectorSource is added). Exactly one of the two.
        initial_query: with ``query_port``, the query whose generalized start y0 (and goal)
            is the DMP's default state (see below); default: ``query``.
        initial_params: the DMP's default state as DmpParams (instead of ``initial_query``;
            e.g. the generalized movement with y0 replaced by the measured start).
        sampled: SampledGprQuerySystem with ``period`` (True, the default; 0.03 s) or
            GprQuerySystem (False).
        enable_port: (sampled only) a 1-vector port; samples with enable <= 0.5 keep the held
            plan (e.g. the switcher's ``mode``: recompute only while pushed, as in the paper's
            Sec. 3.3).
        goal_filter_time_constant: the DMP's T_g, s.
        restart_port: a 1-vector port (e.g. the switcher's ``mode``); while > 0.5 the DMP is
            held at the measured positions (``y_start``, checked every plant time step) and
            starts from there when it drops. None: no restart ports and no restart event.
        restart_from_velocity: restart with the measured velocity (``yd_start``) instead of
            from rest.
        y_start_port: with ``restart_port``, the configuration the DMP is held at and
            restarts from (default: the arm's measured positions; e.g. a constant posture
            the arm holds while the robot walks, as in Sec. 3.2).
        primitive_port: with a ``query_system`` of several MPGs, the 1-vector port that
            selects the MPG (its ``primitive`` input; e.g. a PrimitiveSelector).
        gpr_name, dmp_name: the names of the query system and the DMP in the diagram.

    Start. With a constant ``query`` or an ``initial_query`` the DMP's default state is the
    generalized start, ``initial_params = mpg.query(initial_query)`` (set the arm there with
    :func:`set_arm_state`): the logs at t = 0 show it and the DMP needs no per-step start
    event. Otherwise the DMP takes its start from the first sampled ``dmp_params``
    (``start_from_params_y0``) -- but that happens in an unrestricted update at the first step,
    computed from the same context as the discrete plant's step, so the plant's first 1 ms step
    is controlled towards the DMP's zero default: give ``initial_query``, or set the DMP state
    with ``DmpSystem.SetInitialState`` before initializing.
    """
    if query_system is not None:
        if sampled is not None or period is not None:
            raise ValueError("add_dmp_chain: sampled and period describe the query system it makes; "
                             "they are not used with query_system")
        for kind, port in (("input", "query"), ("output", "dmp_params")):
            if not getattr(query_system, f"Has{kind.capitalize()}Port")(port):
                raise ValueError(f"add_dmp_chain: query_system {type(query_system).__name__} has no "
                                 f"{kind} port {port!r}")
        for port, name in ((enable_port, "enable"), (primitive_port, "primitive")):
            if port is not None and not query_system.HasInputPort(name):
                raise ValueError(f"add_dmp_chain: query_system {type(query_system).__name__} has no "
                                 f"{name!r} input for {name}_port")
        mpg = getattr(query_system, "mpg", None) if mpg is None else mpg
    sampled = True if sampled is None else sampled
    period = 0.03 if period is None else period
    if not isinstance(mpg, MPG):
        raise ValueError(f"add_dmp_chain: mpg must be an MPG, got {type(mpg).__name__}")
    if initial_query is not None and initial_params is not None:
        raise ValueError("add_dmp_chain: give at most one of initial_query and initial_params")
    if mpg.dof != arm.num_joints:
        raise ValueError(f"add_dmp_chain: the MPG has {mpg.dof} DOF, the {arm.robot} "
                         f"{arm.num_joints} joints")
    if (query_port is None) == (query is None):
        raise ValueError("add_dmp_chain: give exactly one of query_port and query")
    if enable_port is not None and not sampled and query_system is None:
        raise ValueError("add_dmp_chain: enable_port needs sampled=True")
    if primitive_port is not None and query_system is None:
        raise ValueError("add_dmp_chain: primitive_port needs a query_system of several MPGs")
    if restart_from_velocity and restart_port is None:
        raise ValueError("add_dmp_chain: restart_from_velocity needs a restart_port")
    if y_start_port is not None and restart_port is None:
        raise ValueError("add_dmp_chain: y_start_port needs a restart_port")
    query_source = None
    if query_port is None:
        query = _as_query(mpg, query, "query")
        query_source = builder.AddNamedSystem("query_source", ConstantVectorSource(query))
        query_port = query_source.get_output_port()
        if initial_params is None:
            initial_query = query if initial_query is None else initial_query
    if initial_query is not None:
        initial_params = mpg.query(_as_query(mpg, initial_query, "initial_query"))
    if initial_params is not None:
        start_plant_at(arm, q=initial_params.y0)
    if query_system is None:
        query_system = SampledGprQuerySystem(mpg, period=period) if sampled else GprQuerySystem(mpg)
    gpr = builder.AddNamedSystem(gpr_name, query_system)
    restart_period = None
    if restart_port is not None:
        restart_period = arm.time_step if arm.time_step > 0 else 0.001
    dmp = builder.AddNamedSystem(dmp_name, DmpSystem(
        n_basis=mpg.n_basis, dof=mpg.dof, config=mpg.config,
        goal_filter_time_constant=goal_filter_time_constant, initial_params=initial_params,
        start_from_params_y0=initial_params is None, restart_period=restart_period))
    builder.Connect(query_port, gpr.GetInputPort("query"))
    if enable_port is not None:
        builder.Connect(enable_port, gpr.GetInputPort("enable"))
    if primitive_port is not None:
        builder.Connect(primitive_port, gpr.GetInputPort("primitive"))
    builder.Connect(gpr.GetOutputPort("dmp_params"), dmp.GetInputPort("dmp_params"))
    controller = arm.controller
    builder.Connect(dmp.GetOutputPort("y_desired"), controller.GetInputPort("q_desired"))
    builder.Connect(dmp.GetOutputPort("yd_desired"), controller.GetInputPort("v_desired"))
    if controller.HasInputPort("a_desired"):
        builder.Connect(dmp.GetOutputPort("ydd_desired"), controller.GetInputPort("a_desired"))
    if restart_port is not None:
        builder.Connect(restart_port, dmp.GetInputPort("restart"))
        builder.Connect(arm.measured_positions if y_start_port is None else y_start_port,
                        dmp.GetInputPort("y_start"))
        if restart_from_velocity:
            builder.Connect(arm.measured_velocities, dmp.GetInputPort("yd_start"))
    return DmpChain(gpr_query=gpr, dmp=dmp, query_port=query_port, query_source=query_source)


def add_vision_dmp_chain(builder: DiagramBuilder, *, arm, mpg: MPG, p_WO_true_port: OutputPort, vision_config,
                         seed: int, faults=None, reflection=None, query_filter_time_constant: float = 0.0,
                         **chain_options):
    """Adds p_WO_true -> [reflection "mirror_in"] -> NoisyVision (``add_noisy_vision`` with the
    scheduled ``faults``) -> [reflection "mirror_out"] -> [FirstOrderLowPassFilter "query_filter",
    if ``query_filter_time_constant`` > 0] -> :func:`add_dmp_chain` (``chain_options``).
    ``reflection`` (3 numbers, e.g. (1, -1, 1)): a vision symmetric about a plane (the object's
    mirror image is seen and its estimate mirrored back). Returns (vision, query_filter or
    None, chain); set the filter's start with ``set_initial_output_value``."""
    def reflect(port, name):
        if reflection is None:
            return port
        gain = builder.AddNamedSystem(name, MatrixGain(np.diag(np.asarray(reflection, dtype=float))))
        builder.Connect(port, gain.get_input_port())
        return gain.get_output_port()

    vision = add_noisy_vision(builder, config=vision_config, seed=seed, faults=faults,
                              p_WO_true_port=reflect(p_WO_true_port, "mirror_in"))
    query_port, query_filter = reflect(vision.GetOutputPort("p_WO_estimated"), "mirror_out"), None
    if query_filter_time_constant > 0:
        query_filter = builder.AddNamedSystem("query_filter", FirstOrderLowPassFilter(query_filter_time_constant, 3))
        builder.Connect(query_port, query_filter.get_input_port())
        query_port = query_filter.get_output_port()
    return vision, query_filter, add_dmp_chain(builder, arm=arm, mpg=mpg, query_port=query_port, **chain_options)


def add_walk_then_reach(builder: DiagramBuilder, *, robot: Hoap3BodyHandles, mpg: MPG, estimate_port: OutputPort,
                        supervisor_config, stepping_config, arm_start, **chain_options):
    """On a HOAP-3 of :func:`add_hoap3_with_base_control`: a ReachSupervisor (WALK -> REACH ->
    DONE; its ``hold`` restarts the right arm's GPR -> DMP chain, held at ``arm_start``) and a
    SteppingPattern on the base; the left arm holds -``arm_start``. ``estimate_port`` (the
    object in the CHEST frame) feeds the GPR, supervisor and stepper; the GPR variance, the
    DMP phase and ``stepping`` feed the supervisor, its ``walk`` the stepper. Returns
    (supervisor, stepper, chain)."""
    arm_start = np.asarray(arm_start, dtype=float)
    supervisor = builder.AddNamedSystem("supervisor", ReachSupervisor(supervisor_config))
    start = builder.AddNamedSystem("arm_start", ConstantVectorSource(arm_start))
    chain = add_dmp_chain(builder, arm=robot.part("right_arm"), mpg=mpg, query_port=estimate_port,
                          restart_port=supervisor.GetOutputPort("hold"), y_start_port=start.get_output_port(),
                          **chain_options)
    stepper = builder.AddNamedSystem("stepping_pattern", SteppingPattern(stepping_config))
    base, left = robot.part("base"), robot.part("left_arm")
    hold = builder.AddNamedSystem("left_arm_hold", ConstantVectorSource(-arm_start))
    zeros = builder.AddNamedSystem("left_arm_zero_velocity", ConstantVectorSource(np.zeros(left.num_joints)))
    sup, step = supervisor.GetInputPort, stepper.GetInputPort
    for source, sink in ((estimate_port, sup("p_CO_estimated")), (chain.gpr_query.GetOutputPort("variance"),
                         sup("variance")), (stepper.GetOutputPort("stepping"), sup("stepping")),
                         (chain.dmp.GetOutputPort("phase"), sup("phase")), (supervisor.GetOutputPort("walk"),
                         step("walk")), (estimate_port, step("p_CO_estimated")),
                         (stepper.GetOutputPort("q_base_desired"), base.q_desired_input),
                         (stepper.GetOutputPort("v_base_desired"), base.v_desired_input),
                         (hold.get_output_port(), left.q_desired_input), (zeros.get_output_port(), left.v_desired_input)):
        builder.Connect(source, sink)
    return supervisor, stepper, chain


# ---------------------------------------------------------------------------------------------
# Interaction control.


def add_interaction_control(builder: DiagramBuilder, *, arm: ArmHandles,
                            switcher_config: StiffnessSwitcherConfig | None = None,
                            observer_gain=IIWA_OBSERVER_GAIN) -> InteractionHandles:
    """Adds the external torque observer and the stiffness switcher and drives the
    controller's gains from the switcher.

    The arm must have been added with ``constant_gains=False``. The observer (named
    ``"observer"``) is an :class:`~drake_dmp.systems.control.InverseDynamicsTorqueEstimator`
    (the plant's last step, all C++) of the arm's model, reading the simulated arm's ports. Pass
    ``InteractionHandles.mode_port`` as ``restart_port`` to :func:`add_dmp_chain` to hold the
    DMP while LOW and restart it from the measured configuration on release.

    Args:
        switcher_config: default :func:`default_iiwa_switcher_config` (required for the
            HOAP-3 arm).
        observer_gain: K, 1/s (scalar or one per joint).
    """
    if arm.stiffness_source is not None:
        raise ValueError("add_interaction_control: the arm has constant gains; add it with "
                         "constant_gains=False")
    if switcher_config is None:
        if arm.robot != "iiwa":
            raise ValueError(f"add_interaction_control: give a switcher_config for {arm.robot}")
        switcher_config = default_iiwa_switcher_config()
    plant, controller = arm.plant, arm.controller
    # The arm's model (a station's control plant), the simulated arm's ports.
    estimator = add_inverse_dynamics_torque_estimator(
        builder, plant=plant, gain=observer_gain, state_port=arm.state_port,
        acceleration_port=arm.generalized_acceleration_port, net_actuation_port=arm.net_actuation_port)
    switcher = builder.AddNamedSystem(
        "switcher", StiffnessSwitcher(config=switcher_config, num_joints=arm.num_joints))
    builder.Connect(estimator.GetOutputPort("tau_external"), switcher.GetInputPort("tau_external"))
    builder.Connect(switcher.GetOutputPort("stiffness"), controller.GetInputPort("stiffness"))
    builder.Connect(switcher.GetOutputPort("damping"), controller.GetInputPort("damping"))
    return InteractionHandles(observer=estimator, switcher=switcher)


# ---------------------------------------------------------------------------------------------
# Loggers.


def _logged_ports(handles: ClosedLoopHandles) -> dict:
    arm, chain, interaction = handles.arm, handles.chain, handles.interaction
    ports = {"state": arm.state_port,
             "actuation": arm.controller.GetOutputPort("actuation")}
    if arm.stiffness_source is not None:
        ports["stiffness"] = arm.stiffness_source.get_output_port()
    if chain is not None:
        dmp, gpr = chain.dmp, chain.gpr_query
        ports.update(query=chain.query_port,
                     dmp_params=gpr.GetOutputPort("dmp_params"),
                     variance=gpr.GetOutputPort("variance"),
                     q_desired=dmp.GetOutputPort("y_desired"),
                     v_desired=dmp.GetOutputPort("yd_desired"))
    if interaction is not None:
        switcher = interaction.switcher
        ports.update(tau_external=interaction.observer.GetOutputPort("tau_external"),
                     mode=switcher.GetOutputPort("mode"),
                     stiffness=switcher.GetOutputPort("stiffness"))
    return ports


def add_loggers(builder: DiagramBuilder, handles: ClosedLoopHandles | None = None, *,
                arm: ArmHandles | None = None, chain: DmpChain | None = None,
                interaction: InteractionHandles | None = None,
                publish_period: float | None = None, exclude=(), extra=None) -> dict:
    """Adds a VectorLogSink (``LogVectorOutput``) on every important signal; returns
    name -> sink. Each sink is named ``log_<signal>`` (e.g. ``log_q_desired``), so it can be
    found in the diagram by the signal it logs.

    Give the parts either as ``handles`` or as ``arm=`` (and ``chain=``, ``interaction=``):
    ``add_loggers(builder, arm=arm, chain=chain)`` needs no :class:`ClosedLoopHandles`.

    Always: ``state`` [q; v], ``actuation`` (clamped, what the plant gets; the controller's
    ``actuation_unclamped`` is not logged: it would compute the control law twice per step);
    ``stiffness`` (constant source or switcher). With a chain:
    ``query``, ``dmp_params``, ``variance`` (normalized GPR variance), ``q_desired``,
    ``v_desired``. With interaction control: ``tau_external``, ``mode``. Each logger costs a
    publish every period; log other ports with ``LogVectorOutput`` directly.

    Args:
        publish_period: s; None = the plant's time step (every step for a continuous plant);
            0 = every simulator step.
        exclude: names of signals not to log (e.g. ``("query",)`` when the query is computed
            in Python only for the logger and can be recomputed from the logged state).
        extra: more signals to log, name -> vector output port (a name must not be one of
            the signals above).
    """
    if handles is None:
        if arm is None:
            raise ValueError("add_loggers: give handles or arm=")
        handles = ClosedLoopHandles(arm=arm, chain=chain, interaction=interaction)
    elif arm is not None or chain is not None or interaction is not None:
        raise ValueError("add_loggers: give handles or arm= / chain= / interaction=, not both")
    if publish_period is None:
        publish_period = handles.arm.time_step
    if not (np.isfinite(publish_period) and publish_period >= 0):
        raise ValueError(f"add_loggers: publish_period must be >= 0, got {publish_period!r}")
    ports = _logged_ports(handles)
    unknown = sorted(set(exclude) - set(ports))
    if unknown:
        raise ValueError(f"add_loggers: exclude names {unknown} are not logged signals; "
                         f"the signals are {sorted(ports)}")
    ports = {name: port for name, port in ports.items() if name not in exclude}
    clash = sorted(set(extra or {}) & set(ports))
    if clash:
        raise ValueError(f"add_loggers: extra names {clash} are already logged signals")
    ports.update(extra or {})
    sinks = {}
    for name, port in ports.items():
        sinks[name] = LogVectorOutput(port, builder, publish_period)
        if not builder.HasSubsystemNamed(f"log_{name}"):  # a second call keeps Drake's names
            sinks[name].set_name(f"log_{name}")
    return sinks


# ---------------------------------------------------------------------------------------------
# Everything from a config.


def build_closed_loop(builder: DiagramBuilder, *, config: ClosedLoopConfig, mpg: MPG,
                      query_port: OutputPort | None = None, query=None,
                      initial_query=None) -> ClosedLoopHandles:
    """Arm, controller, [interaction control], GPR -> DMP chain and loggers from ``config``.

    ``query_port`` / ``query`` / ``initial_query`` as in :func:`add_dmp_chain`. With
    interaction control the switcher's mode restarts the DMP. Simulate with
    ``make_simulator(diagram, config=config.simulator)``.
    """
    if not isinstance(config, ClosedLoopConfig):
        raise ValueError(f"build_closed_loop: config must be a ClosedLoopConfig, "
                         f"got {type(config).__name__}")
    gains = None if config.interaction_control else config.gains
    arm = add_arm_with_impedance_control(
        builder, robot=config.robot, time_step=config.time_step, gains=gains,
        constant_gains=not config.interaction_control,
        feedforward_acceleration=config.feedforward_acceleration)
    interaction = None
    if config.interaction_control:
        interaction = add_interaction_control(builder, arm=arm, switcher_config=config.switcher,
                                              observer_gain=config.observer_gain)
    chain = add_dmp_chain(
        builder, arm=arm, mpg=mpg, query_port=query_port, query=query,
        initial_query=initial_query, sampled=config.sampled_query, period=config.query_period,
        goal_filter_time_constant=config.goal_filter_time_constant,
        restart_port=None if interaction is None else interaction.mode_port,
        restart_from_velocity=config.restart_from_velocity and interaction is not None)
    handles = ClosedLoopHandles(arm=arm, chain=chain, interaction=interaction)
    handles.loggers.update(add_loggers(builder, handles, publish_period=config.log_period))
    return handles


# ---------------------------------------------------------------------------------------------
# Meshcat replay.


def add_meshcat_replay(builder: DiagramBuilder, *, scene_graph, meshcat=None,
                       publish_period: float = 1.0 / 64.0,
                       previous: MeshcatReplay | None = None) -> MeshcatReplay:
    """Adds a MeshcatVisualizer of ``scene_graph`` whose publishes are recorded into an
    animation (:meth:`MeshcatReplay.save_html` writes it as a page after the simulation).

    Args:
        meshcat: the Meshcat to record into (a new recording: ``StartRecording`` discards an
            earlier one); None starts one (``StartMeshcat``: a RuntimeError where no local port
            can be opened).
        publish_period: s, also the animation's frame period. On a discrete plant make it a
            whole number of plant steps: a publish between two steps would split a simulator
            step (and change an explicit-Euler integration of continuous state).
        previous: the replay of a diagram simulated before this one: its Meshcat and
            recording go on (give ``t_start`` of this diagram's context past the previous
            one's end), so several diagrams play one after the other in one animation. Its
            ``publish_period`` is used; ``meshcat`` must then be None.

    The visualizer keeps its scene on the initialization event
    (``delete_on_initialization_event=False``), so objects drawn with the Meshcat before the
    simulation (targets, paths) stay in the recording.
    """
    if previous is not None:
        if meshcat is not None:
            raise ValueError("add_meshcat_replay: give meshcat or previous, not both")
        meshcat, publish_period = previous.meshcat, previous.publish_period
    if not (np.isfinite(publish_period) and publish_period > 0):
        raise ValueError(f"add_meshcat_replay: publish_period must be > 0, got {publish_period!r}")
    if meshcat is None:
        meshcat = StartMeshcat()
    visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, MeshcatVisualizerParams(
        publish_period=publish_period, delete_on_initialization_event=False))
    if previous is None:
        meshcat.StartRecording(frames_per_second=1.0 / publish_period, set_visualizations_while_recording=False)
    return MeshcatReplay(meshcat=meshcat, visualizer=visualizer, publish_period=publish_period)

