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
    [plant.generalized_acceleration, net_actuation -> observer]   (inverse_dynamics observer)
    [controller.actuation -> observer.actuation]                  (momentum observer)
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
import math
import os
import pathlib
import time
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, LogVectorOutput

from drake_dmp import robots
from drake_dmp.mpg import MPG
from drake_dmp.systems.control import (
    IIWA_DAMPING_HIGH, IIWA_OBSERVER_GAIN, IIWA_STIFFNESS_HIGH, ExternalTorqueObserver,
    InverseDynamicsTorqueEstimator, StiffnessSwitcher, StiffnessSwitcherConfig,
    VariableImpedanceController, add_inverse_dynamics_torque_estimator,
    default_iiwa_switcher_config, impedance_damping)
from drake_dmp.systems.dmp_system import DmpSystem
from drake_dmp.systems.gpr_query import GprQuerySystem, SampledGprQuerySystem

__all__ = [
    "ROBOTS",
    "OBSERVERS",
    "HOAP3_NOMINAL_POSITIONS",
    "HOAP3_STIFFNESS",
    "JointGains",
    "default_joint_gains",
    "user_arm_gains",
    "USER_ARM_NATURAL_FREQUENCY",
    "USER_ARM_SATURATION_ERROR",
    "ArmHandles",
    "DmpChain",
    "InteractionHandles",
    "ClosedLoopHandles",
    "ClosedLoopConfig",
    "add_robot",
    "add_arm_with_impedance_control",
    "add_dmp_chain",
    "add_interaction_control",
    "add_loggers",
    "build_closed_loop",
    "make_simulator",
    "set_arm_state",
    "AdvanceResult",
    "advance_until",
]

#: Robots the builders know.
ROBOTS = ("iiwa", "hoap3_right_arm", "hoap3_left_arm")

#: Right-arm configuration for the HOAP-3 gains (inside the joint limits): the arm lowered
#: forward, slightly abducted, elbow bent. The left arm uses it negated.
HOAP3_NOMINAL_POSITIONS = (0.3, -0.3, 0.0, -0.8)
#: HOAP-3 arm joint stiffness, N m/rad (pitch, roll, torsion, elbow): 0.1 rad of error asks
#: 2 N m of the 3 N m servos on the shoulder.
HOAP3_STIFFNESS = (20.0, 20.0, 8.0, 10.0)


# ---------------------------------------------------------------------------------------------
# Gains and configuration.


@dataclasses.dataclass
class JointGains:
    """Constant joint impedance gains: stiffness (N m/rad) and damping (N m s/rad), one per
    joint. Empty lists mean the robot's defaults (:func:`default_joint_gains`)."""

    stiffness: list[float] = dataclasses.field(default_factory=list)
    damping: list[float] = dataclasses.field(default_factory=list)


def _is_model_file(robot) -> bool:
    return isinstance(robot, os.PathLike) or (
        isinstance(robot, str) and robot not in ROBOTS
        and pathlib.Path(robot).suffix.lower() in robots.ARM_FILE_SUFFIXES)


def _check_robot(robot) -> None:
    if _is_model_file(robot):
        return
    if not isinstance(robot, str) or robot not in ROBOTS:
        raise ValueError(f"robot must be one of {ROBOTS} or the path of a URDF/SDF file of your own arm, "
                         f"got {robot!r}")


def _hoap3_side(robot: str) -> str:
    return "right" if robot == "hoap3_right_arm" else "left"


#: The default-gain rule of a user's arm (:func:`user_arm_gains`): natural frequency, Hz ...
USER_ARM_NATURAL_FREQUENCY = 4.0
#: ... and the joint error, rad, at which the stiffness alone asks for the effort limit.
USER_ARM_SATURATION_ERROR = 0.2


def user_arm_gains(plant, *, q_nominal=None) -> JointGains:
    """The default reaching gains of an arm loaded from a file (the documented rule).

    Stiffness: each joint, with the others held, gets the natural frequency
    f = :data:`USER_ARM_NATURAL_FREQUENCY` (4 Hz) at ``q_nominal`` (default: zeros):
    K_i = M_ii(q_nominal) (2 pi f)^2, capped at effort_limit_i / :data:`USER_ARM_SATURATION_ERROR`
    so that a 0.2 rad error alone never asks for more than the joint's effort limit (joints
    without a finite limit are not capped). Damping: the critical damping of
    :func:`~drake_dmp.systems.control.impedance_damping` at ``q_nominal``, capped for the
    plant's time step. On our iiwa the rule gives 4 Hz in the stiffness the paper's HIGH mode
    approaches (tests/test_builders.py compares).
    """
    from drake_dmp.systems.control import _effort_limits

    robots.check_fully_actuated_arm(plant, where="user_arm_gains")
    context = plant.CreateDefaultContext()
    q_nominal = np.zeros(plant.num_positions()) if q_nominal is None else np.asarray(q_nominal, dtype=float)
    plant.SetPositions(context, q_nominal)
    inertia = np.diag(plant.CalcMassMatrix(context))
    stiffness = inertia * (2.0 * np.pi * USER_ARM_NATURAL_FREQUENCY) ** 2
    limits = _effort_limits(plant)
    stiffness = np.where(np.isfinite(limits), np.minimum(stiffness, limits / USER_ARM_SATURATION_ERROR), stiffness)
    damping = impedance_damping(plant, stiffness=stiffness, q_nominal=q_nominal, q_stability=[q_nominal],
                                time_step=plant.time_step() or None)
    return JointGains(stiffness=stiffness.tolist(), damping=np.asarray(damping).tolist())


def default_joint_gains(plant, *, robot) -> JointGains:
    """The reaching (HIGH) gains of ``robot`` on ``plant`` (the finalized arm plant).

    iiwa: :data:`~drake_dmp.robots.IIWA_STIFFNESS_HIGH` / ``IIWA_DAMPING_HIGH``.
    HOAP-3 arm: :data:`HOAP3_STIFFNESS` and the critical damping of
    :func:`~drake_dmp.systems.control.impedance_damping` at :data:`HOAP3_NOMINAL_POSITIONS`,
    capped for the plant's time step over the nominal and the zero configuration (the light
    upper-arm torsion, 1e-4 kg m², gets about 0.05 N m s/rad on a 1 ms plant).
    A user's arm (a model file): :func:`user_arm_gains`.
    """
    _check_robot(robot)
    if _is_model_file(robot):
        return user_arm_gains(plant)
    if robot == "iiwa":
        return JointGains(stiffness=list(IIWA_STIFFNESS_HIGH), damping=list(IIWA_DAMPING_HIGH))
    sign = 1.0 if _hoap3_side(robot) == "right" else -1.0
    q_nominal = sign * np.asarray(HOAP3_NOMINAL_POSITIONS)
    damping = impedance_damping(
        plant, stiffness=HOAP3_STIFFNESS, q_nominal=q_nominal, q_stability=[np.zeros(4)],
        time_step=plant.time_step() or None)
    return JointGains(stiffness=list(HOAP3_STIFFNESS), damping=damping.tolist())


def _default_simulator_config() -> SimulatorConfig:
    # The only continuous state is the DMP's; the paper integrates it with Euler's method at
    # the control rate. With a 1 ms discrete plant every simulator step is 1 ms long (the
    # periodic events), so explicit Euler costs one DMP derivative evaluation per step. The
    # DMP's fastest eigenvalue is -alpha_z / (2 tau) (-24/s for tau = 1 s): h |lambda| = 0.024.
    return SimulatorConfig(integration_scheme="explicit_euler", max_step_size=0.001,
                           use_error_control=False)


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
        observer: one of :data:`OBSERVERS`: ``"inverse_dynamics"``
            (:class:`~drake_dmp.systems.control.InverseDynamicsTorqueEstimator`, C++ systems
            only, from the plant's last step) or ``"momentum"``
            (:class:`~drake_dmp.systems.control.ExternalTorqueObserver`, Python, needs no
            acceleration).
        observer_gain: 1/s.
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
    observer: str = "inverse_dynamics"
    observer_gain: float = IIWA_OBSERVER_GAIN
    switcher: StiffnessSwitcherConfig = dataclasses.field(
        default_factory=default_iiwa_switcher_config)
    restart_from_velocity: bool = False
    log_period: float = 0.001
    simulator: SimulatorConfig = dataclasses.field(default_factory=_default_simulator_config)


# ---------------------------------------------------------------------------------------------
# Handles.


@dataclasses.dataclass
class ArmHandles:
    """What :func:`add_arm_with_impedance_control` added.

    ``measured_positions`` / ``measured_velocities`` are the plant state split into q and v
    (a Demultiplexer); ``stiffness_source`` / ``damping_source`` are the constant gain
    sources (None when the gains are left to :func:`add_interaction_control`).
    """

    robot: str
    plant: object
    scene_graph: object
    model_instance: object
    controller: VariableImpedanceController
    state_demux: Demultiplexer
    stiffness_source: ConstantVectorSource | None = None
    damping_source: ConstantVectorSource | None = None

    @property
    def num_joints(self) -> int:
        return self.plant.num_velocities()

    @property
    def time_step(self) -> float:
        return self.plant.time_step()

    @property
    def state_port(self) -> OutputPort:
        return self.plant.get_state_output_port()

    @property
    def measured_positions(self) -> OutputPort:
        return self.state_demux.get_output_port(0)

    @property
    def measured_velocities(self) -> OutputPort:
        return self.state_demux.get_output_port(1)


@dataclasses.dataclass
class DmpChain:
    """What :func:`add_dmp_chain` added: the GPR query system, the DMP, the port that feeds
    the query and, for a constant query, its source."""

    gpr_query: GprQuerySystem | SampledGprQuerySystem
    dmp: DmpSystem
    query_port: OutputPort
    query_source: ConstantVectorSource | None = None


@dataclasses.dataclass
class InteractionHandles:
    """What :func:`add_interaction_control` added."""

    observer: InverseDynamicsTorqueEstimator | ExternalTorqueObserver
    switcher: StiffnessSwitcher

    @property
    def mode_port(self) -> OutputPort:
        """The switcher's mode (0 HIGH, 1 LOW): the DMP restart signal."""
        return self.switcher.GetOutputPort("mode")


@dataclasses.dataclass
class ClosedLoopHandles:
    """The parts of a closed loop and its loggers (name -> VectorLogSink)."""

    arm: ArmHandles
    chain: DmpChain | None = None
    interaction: InteractionHandles | None = None
    loggers: dict = dataclasses.field(default_factory=dict)

    # Shortcuts to the parts (None where the part was not added).

    @property
    def plant(self):
        return self.arm.plant

    @property
    def scene_graph(self):
        return self.arm.scene_graph

    @property
    def model_instance(self):
        return self.arm.model_instance

    @property
    def controller(self) -> VariableImpedanceController:
        return self.arm.controller

    @property
    def dmp(self) -> DmpSystem | None:
        return None if self.chain is None else self.chain.dmp

    @property
    def gpr_query(self):
        return None if self.chain is None else self.chain.gpr_query

    @property
    def observer(self) -> InverseDynamicsTorqueEstimator | ExternalTorqueObserver | None:
        return None if self.interaction is None else self.interaction.observer

    @property
    def switcher(self) -> StiffnessSwitcher | None:
        return None if self.interaction is None else self.interaction.switcher

    def logs(self, root_context) -> dict:
        """name -> VectorLog of every logger, read from the root context."""
        return {name: sink.FindLog(root_context) for name, sink in self.loggers.items()}


# ---------------------------------------------------------------------------------------------
# The arm.


def add_robot(plant, *, robot):
    """Adds ``robot`` to ``plant`` (not finalized); returns its model instance.

    ``robot`` is one of :data:`ROBOTS` -- iiwa: :func:`drake_dmp.robots.add_iiwa` (gripper,
    welded at the origin); HOAP-3 arm: the chest welded at the origin with one arm, the model
    of :func:`drake_dmp.robots.make_hoap3_arm_plant` (instance ``"hoap3"``) -- or the path
    (str or ``os.PathLike``) of a URDF/SDF file of your own fixed-base, fully actuated arm,
    welded at its root body (:func:`drake_dmp.robots.add_arm_from_file`)."""
    _check_robot(robot)
    if _is_model_file(robot):
        return robots.add_arm_from_file(plant, robot)
    if robot == "iiwa":
        return robots.add_iiwa(plant)
    return robots.add_hoap3_arm(plant, side=_hoap3_side(robot))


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
    _check_robot(robot)
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    instance = add_robot(plant, robot=robot)
    plant.Finalize()
    if _is_model_file(robot):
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


def set_arm_state(arm: ArmHandles, root_context, *, q, v=None) -> None:
    """Sets the arm's positions (and velocities, default 0) in the root context."""
    plant_context = arm.plant.GetMyMutableContextFromRoot(root_context)
    arm.plant.SetPositions(plant_context, np.asarray(q, dtype=float))
    arm.plant.SetVelocities(plant_context, np.zeros(arm.num_joints) if v is None
                            else np.asarray(v, dtype=float))


# ---------------------------------------------------------------------------------------------
# The GPR -> DMP chain.


def _as_query(mpg, value, name):
    value = np.asarray(value, dtype=float).reshape(-1)
    if value.shape != (mpg.query_dim,) or not np.all(np.isfinite(value)):
        raise ValueError(f"add_dmp_chain: {name} must be {mpg.query_dim} finite numbers, "
                         f"got {value}")
    return value


def add_dmp_chain(builder: DiagramBuilder, *, arm: ArmHandles, mpg: MPG,
                  query_port: OutputPort | None = None, query=None, initial_query=None,
                  sampled: bool = True,
                  period: float = 0.03, goal_filter_time_constant: float = 0.0,
                  enable_port: OutputPort | None = None, restart_port: OutputPort | None = None,
                  restart_from_velocity: bool = False) -> DmpChain:
    """Adds query -> (Sampled)GprQuerySystem -> DmpSystem -> the arm controller's references.

    Args:
        arm: from :func:`add_arm_with_impedance_control`; the MPG's dof must be its joints.
        mpg: the trained MPG.
        query_port: the output port that gives the query (e.g. vision); or
        query: a constant query (a ConstantVectorSource is added). Exactly one of the two.
        initial_query: with ``query_port``, the query whose generalized start y0 (and goal)
            is the DMP's default state (see below); default: ``query``.
        sampled: SampledGprQuerySystem with ``period`` (True) or GprQuerySystem (False).
        enable_port: (sampled only) a 1-vector port; samples with enable <= 0.5 keep the held
            plan (e.g. the switcher's ``mode``: recompute only while pushed, as in the paper's
            Sec. 3.3).
        goal_filter_time_constant: the DMP's T_g, s.
        restart_port: a 1-vector port (e.g. the switcher's ``mode``); while > 0.5 the DMP is
            held at the measured positions (``y_start``, checked every plant time step) and
            starts from there when it drops. None: no restart ports and no restart event.
        restart_from_velocity: restart with the measured velocity (``yd_start``) instead of
            from rest.

    Start. With a constant ``query`` or an ``initial_query`` the DMP's default state is the
    generalized start, ``initial_params = mpg.query(initial_query)`` (set the arm there with
    :func:`set_arm_state`): the logs at t = 0 show it and the DMP needs no per-step start
    event. Otherwise the DMP takes its start from the first sampled ``dmp_params``
    (``start_from_params_y0``) -- but that happens in an unrestricted update at the first step,
    computed from the same context as the discrete plant's step, so the plant's first 1 ms step
    is controlled towards the DMP's zero default: give ``initial_query``, or set the DMP state
    with ``DmpSystem.SetInitialState`` before initializing.
    """
    if not isinstance(mpg, MPG):
        raise ValueError(f"add_dmp_chain: mpg must be an MPG, got {type(mpg).__name__}")
    if mpg.dof != arm.num_joints:
        raise ValueError(f"add_dmp_chain: the MPG has {mpg.dof} DOF, the {arm.robot} "
                         f"{arm.num_joints} joints")
    if (query_port is None) == (query is None):
        raise ValueError("add_dmp_chain: give exactly one of query_port and query")
    if enable_port is not None and not sampled:
        raise ValueError("add_dmp_chain: enable_port needs sampled=True")
    if restart_from_velocity and restart_port is None:
        raise ValueError("add_dmp_chain: restart_from_velocity needs a restart_port")
    query_source = initial_params = None
    if query_port is None:
        query = _as_query(mpg, query, "query")
        query_source = builder.AddNamedSystem("query_source", ConstantVectorSource(query))
        query_port = query_source.get_output_port()
        initial_query = query if initial_query is None else initial_query
    if initial_query is not None:
        initial_params = mpg.query(_as_query(mpg, initial_query, "initial_query"))
    gpr = builder.AddNamedSystem(
        "gpr_query", SampledGprQuerySystem(mpg, period=period) if sampled else GprQuerySystem(mpg))
    restart_period = None
    if restart_port is not None:
        restart_period = arm.time_step if arm.time_step > 0 else 0.001
    dmp = builder.AddNamedSystem("dmp", DmpSystem(
        n_basis=mpg.n_basis, dof=mpg.dof, config=mpg.config,
        goal_filter_time_constant=goal_filter_time_constant, initial_params=initial_params,
        start_from_params_y0=initial_params is None, restart_period=restart_period))
    builder.Connect(query_port, gpr.GetInputPort("query"))
    if enable_port is not None:
        builder.Connect(enable_port, gpr.GetInputPort("enable"))
    builder.Connect(gpr.GetOutputPort("dmp_params"), dmp.GetInputPort("dmp_params"))
    controller = arm.controller
    builder.Connect(dmp.GetOutputPort("y_desired"), controller.GetInputPort("q_desired"))
    builder.Connect(dmp.GetOutputPort("yd_desired"), controller.GetInputPort("v_desired"))
    if controller.HasInputPort("a_desired"):
        builder.Connect(dmp.GetOutputPort("ydd_desired"), controller.GetInputPort("a_desired"))
    if restart_port is not None:
        builder.Connect(restart_port, dmp.GetInputPort("restart"))
        builder.Connect(arm.measured_positions, dmp.GetInputPort("y_start"))
        if restart_from_velocity:
            builder.Connect(arm.measured_velocities, dmp.GetInputPort("yd_start"))
    return DmpChain(gpr_query=gpr, dmp=dmp, query_port=query_port, query_source=query_source)


# ---------------------------------------------------------------------------------------------
# Interaction control.


#: The external torque observers of :func:`add_interaction_control`.
OBSERVERS = ("inverse_dynamics", "momentum")


def add_interaction_control(builder: DiagramBuilder, *, arm: ArmHandles,
                            switcher_config: StiffnessSwitcherConfig | None = None,
                            observer_gain=IIWA_OBSERVER_GAIN,
                            observer: str = "inverse_dynamics") -> InteractionHandles:
    """Adds the external torque observer and the stiffness switcher and drives the
    controller's gains from the switcher.

    The arm must have been added with ``constant_gains=False``. The observer (named
    ``"observer"``) is ``"inverse_dynamics"``
    (:class:`~drake_dmp.systems.control.InverseDynamicsTorqueEstimator`: the plant's last
    step, all C++, the default) or ``"momentum"``
    (:class:`~drake_dmp.systems.control.ExternalTorqueObserver`, sampled at the plant's time
    step, continuous on a continuous plant; on the iiwa its three callbacks cost about 70 µs
    of Python per 1 ms step, twice the plant's own step). Pass
    ``InteractionHandles.mode_port`` as ``restart_port`` to :func:`add_dmp_chain` to hold the
    DMP while LOW and restart it from the measured configuration on release.

    Args:
        switcher_config: default :func:`default_iiwa_switcher_config` (required for the
            HOAP-3 arm).
        observer_gain: K, 1/s (scalar or one per joint).
        observer: one of :data:`OBSERVERS`.
    """
    if observer not in OBSERVERS:
        raise ValueError(f"add_interaction_control: observer must be one of {OBSERVERS}, "
                         f"got {observer!r}")
    if arm.stiffness_source is not None:
        raise ValueError("add_interaction_control: the arm has constant gains; add it with "
                         "constant_gains=False")
    if switcher_config is None:
        if arm.robot != "iiwa":
            raise ValueError(f"add_interaction_control: give a switcher_config for {arm.robot}")
        switcher_config = default_iiwa_switcher_config()
    plant, controller = arm.plant, arm.controller
    if observer == "inverse_dynamics":
        estimator = add_inverse_dynamics_torque_estimator(builder, plant=plant, gain=observer_gain)
    else:
        estimator = builder.AddNamedSystem("observer", ExternalTorqueObserver(
            plant, gain=observer_gain, time_step=plant.time_step()))
        builder.Connect(plant.get_state_output_port(), estimator.GetInputPort("state"))
        builder.Connect(controller.GetOutputPort("actuation"), estimator.GetInputPort("actuation"))
    switcher = builder.AddNamedSystem(
        "switcher", StiffnessSwitcher(switcher_config, num_joints=arm.num_joints))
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


def add_loggers(builder: DiagramBuilder, handles: ClosedLoopHandles, *,
                publish_period: float | None = None, exclude=()) -> dict:
    """Adds a VectorLogSink (``LogVectorOutput``) on every important signal; returns
    name -> sink.

    Always: ``state`` [q; v], ``actuation`` (clamped, what the plant gets; the controller's
    ``actuation_unclamped`` is not logged: it would compute the control law twice per step);
    ``stiffness`` (constant source or switcher). With a chain:
    ``query``, ``dmp_params``, ``variance`` (normalized GPR variance), ``q_desired``,
    ``v_desired``. With interaction control: ``tau_external``, ``mode``. Each logger costs
    about 2.5 µs per publish (a 1 ms loop steps in about 200 µs); log other ports with
    ``LogVectorOutput`` directly.

    Args:
        publish_period: s; None = the plant's time step (every step for a continuous plant);
            0 = every simulator step.
        exclude: names of signals not to log (e.g. ``("query",)`` when the query is computed
            in Python only for the logger and can be recomputed from the logged state).
    """
    if publish_period is None:
        publish_period = handles.arm.time_step
    if not (np.isfinite(publish_period) and publish_period >= 0):
        raise ValueError(f"add_loggers: publish_period must be >= 0, got {publish_period!r}")
    ports = _logged_ports(handles)
    unknown = sorted(set(exclude) - set(ports))
    if unknown:
        raise ValueError(f"add_loggers: exclude names {unknown} are not logged signals; "
                         f"the signals are {sorted(ports)}")
    return {name: LogVectorOutput(port, builder, publish_period)
            for name, port in ports.items() if name not in exclude}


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
                                              observer_gain=config.observer_gain,
                                              observer=config.observer)
    chain = add_dmp_chain(
        builder, arm=arm, mpg=mpg, query_port=query_port, query=query,
        initial_query=initial_query, sampled=config.sampled_query, period=config.query_period,
        goal_filter_time_constant=config.goal_filter_time_constant,
        restart_port=None if interaction is None else interaction.mode_port,
        restart_from_velocity=config.restart_from_velocity and interaction is not None)
    handles = ClosedLoopHandles(arm=arm, chain=chain, interaction=interaction)
    handles.loggers.update(add_loggers(builder, handles, publish_period=config.log_period))
    return handles


def make_simulator(diagram, *, config: SimulatorConfig | None = None) -> Simulator:
    """A Simulator of ``diagram`` with ``config`` applied (default: fixed-step RK2, 1 ms, the
    setting of :class:`ClosedLoopConfig`)."""
    simulator = Simulator(diagram)
    ApplySimulatorConfig(config if config is not None else _default_simulator_config(), simulator)
    return simulator


@dataclass
class AdvanceResult:
    """What :func:`advance_until` did: the simulated time reached, whether ``done`` stopped it
    (and when), and the wall-clock and process CPU seconds spent in ``Initialize`` and
    ``AdvanceTo``."""

    t: float
    stopped: bool
    t_done: float
    wall_seconds: float
    cpu_seconds: float


def advance_until(simulator: Simulator, *, t_final: float, done=None, check_period: float = 0.1,
                  settle_time: float = 0.0, initialize: bool = True) -> AdvanceResult:
    """Advances ``simulator`` to ``t_final`` in steps of ``check_period``, stopping early once
    ``done(context)`` returns a time (a finite float, the time the task finished; True means
    the current time): then it advances to ``min(t_done + settle_time, t_final)`` and stops.

    ``done`` is called with the root context after each step; ``None`` runs to ``t_final``.
    ``initialize`` calls ``simulator.Initialize()`` first (counted in the timings). Every
    closed loop of the experiments runs through this one loop.
    """
    if not (np.isfinite(t_final) and t_final >= 0):
        raise ValueError(f"advance_until: t_final must be a finite time >= 0, got {t_final!r}")
    if not (np.isfinite(check_period) and check_period > 0):
        raise ValueError(f"advance_until: check_period must be > 0, got {check_period!r}")
    if not (np.isfinite(settle_time) and settle_time >= 0):
        raise ValueError(f"advance_until: settle_time must be >= 0, got {settle_time!r}")
    wall0, cpu0 = time.perf_counter(), time.process_time()
    if initialize:
        simulator.Initialize()
    context = simulator.get_context()
    t = context.get_time()
    stopped, t_done = False, math.nan
    while t < t_final - 1e-12:
        t = min(t + check_period, t_final)
        simulator.AdvanceTo(t)
        if done is None:
            continue
        result = done(context)
        if result is None or result is False:
            continue
        t_done = t if result is True else float(result)
        if not math.isfinite(t_done):
            continue
        stopped = True
        t_end = min(max(t_done + settle_time, t), t_final)
        if t_end > t:
            simulator.AdvanceTo(t_end)
            t = t_end
        break
    return AdvanceResult(t=float(context.get_time()), stopped=stopped, t_done=t_done,
                         wall_seconds=time.perf_counter() - wall0, cpu_seconds=time.process_time() - cpu0)

