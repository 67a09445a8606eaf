"""Scenes as scenario files, and the station a scenario builds (the convention of Drake's
``hardware_sim`` and of the manipulation course's ``MakeHardwareStation``).

A :class:`Scenario` is YAML loaded with ``yaml_load_typed``: Drake's model directives, plant
config and driver configs (``IiwaDriver``, ``SchunkWsgDriver``), plus what only a simulation
has (how inexact the arm's own model is, the noise on its torque sensing, the grasp to watch).
:func:`make_station` turns it into a Diagram whose exported ports carry Drake's names, so a
controller connects to it by name::

    scenario = load_scenario("grasp_station")        # or a path; edit it in Python or in YAML
    station = builder.AddSystem(make_station(scenario))
    builder.Connect(controller.GetOutputPort("iiwa.feedforward_torque"),
                    station.GetInputPort("iiwa.feedforward_torque"))

Ports of the simulated station (``iiwa`` and ``wsg`` are the model instances' names):

* inputs: ``iiwa.position`` / ``iiwa.feedforward_torque`` (as the driver's ``control_mode``
  enables them), ``wsg.position`` (m between the pads), ``wsg.force_limit`` (N, optional),
  ``applied_spatial_force`` (pushes: the plant's input);
* outputs: ``iiwa.position_commanded``, ``iiwa.position_measured``, ``iiwa.velocity_estimated``,
  ``iiwa.state_estimated``, ``iiwa.torque_commanded``, ``iiwa.torque_measured``,
  ``iiwa.torque_external``, ``wsg.state_measured``, ``wsg.force_measured``, ``<instance>.state``
  for every model instance, ``body_poses``, ``contact_results``, ``query_object`` and, with a
  grasp, ``outcome`` and ``contact_forces`` of the
  :class:`~drake_dmp.systems.grasping.GraspOutcomeMonitor`.

Where the station differs from Drake's simulated drivers, and why: ``iiwa.torque_external`` is
the estimate of an observer on the arm's inexact model from noisy joint torques (as the robot
measures it), not the plant's exact contact forces, which miss applied pushes; the gripper is
Drake's ``SchunkWsgPositionController`` with its constraint gains, force limit and the finger
coupler from the scenario, because our gripper squeezes with a set force.
"""

import dataclasses
import math
import typing
from pathlib import Path

import numpy as np
from drake import lcmt_iiwa_command, lcmt_iiwa_status, lcmt_schunk_wsg_command, lcmt_schunk_wsg_status
from pydrake.common import RandomDistribution, RandomGenerator
from pydrake.common.yaml import yaml_load_typed
from pydrake.geometry import CollisionFilterDeclaration, Cylinder, Role
from pydrake.manipulation import (IiwaCommandReceiver, IiwaCommandSender, IiwaControlMode, IiwaDriver,
                                  IiwaStatusReceiver, IiwaStatusSender, MakeMultibodyStateToWsgStateSystem,
                                  ParseIiwaControlMode, SchunkWsgCommandReceiver, SchunkWsgCommandSender,
                                  SchunkWsgDriver, SchunkWsgPositionController, SchunkWsgStatusReceiver,
                                  SchunkWsgStatusSender, SimIiwaDriver, ZeroForceDriver, position_enabled,
                                  torque_enabled)
from pydrake.multibody.parsing import ModelDirective, ModelDirectives, Parser, ProcessModelDirectives
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import Adder, MatrixGain, Multiplexer, RandomSource, SharedPointerSystem
from pydrake.visualization import ApplyVisualizationConfig, VisualizationConfig

from drake_dmp import resources, robots
from drake_dmp.grasp_outcome import GraspOutcomeConfig
from drake_dmp.systems.builders.lcm import IiwaLcmConfig
from drake_dmp.systems.control import add_inverse_dynamics_torque_estimator
from drake_dmp.systems.grasping import GraspOutcomeMonitor
from drake_dmp.systems.lcm import IiwaCommandCheck, IiwaStatusCheck

__all__ = ["SCENARIO_NAMES", "ArmSimulation", "GripperSimulation", "GraspTarget", "Scenario", "load_scenario",
           "ControlModelError", "TorqueNoiseConfig", "make_station", "make_arm_control_plant", "GraspObject",
           "grasp_object", "gripper_open_width", "make_hardware_interface", "make_hardware_sim", "prime_hardware_sim",
           "set_arm_positions", "seed_station_noise"]

#: The scenarios shipped in the package (``drake_dmp/scenes/<name>.yaml``).
SCENARIO_NAMES = ("grasp_station", "iiwa")


@dataclasses.dataclass
class ControlModelError:
    """How the arm's control model (the driver's gravity compensation, the observer, a controller's law) differs
    from the simulated arm.

    Attributes:
        link_mass_error: each link's mass and inertia (``iiwa_link_1`` .. ``_7``) times a factor
            drawn uniformly from [1 - e, 1 + e] (numpy ``default_rng(seed)``, in link order).
        gripper_mass_known: False: the gripper's 0.14 kg are not in the model (massless links).
        seed: of the factors.
    """

    link_mass_error: float = 0.0
    gripper_mass_known: bool = True
    seed: int = 0

    def link_mass_factors(self) -> np.ndarray:
        """The 7 factors (all 1 when ``link_mass_error`` is 0)."""
        e = float(self.link_mass_error)
        if not (math.isfinite(e) and 0.0 <= e < 1.0):
            raise ValueError(f"ControlModelError.link_mass_error must be in [0, 1), got {self.link_mass_error!r}")
        if e == 0.0:
            return np.ones(robots.IIWA_NUM_JOINTS)
        return np.random.default_rng(int(self.seed)).uniform(1.0 - e, 1.0 + e, robots.IIWA_NUM_JOINTS)


@dataclasses.dataclass
class TorqueNoiseConfig:
    """White Gaussian noise on the joint torques the observer measures: ``std`` N m on every
    joint, a new sample every plant step (0 = none); ``seed`` of the RandomSource."""

    std: float = 0.0
    seed: int = 0


@dataclasses.dataclass
class ArmSimulation:
    """How the simulated arm measures and models itself: its model instance, the error of the model
    that its driver's gravity compensation and the observer use (:class:`ControlModelError`), the
    noise on its joint torque sensing (N m) and the observer's gain K (1/s)."""

    model_instance: str = "iiwa"
    control_model: ControlModelError = dataclasses.field(default_factory=ControlModelError)
    torque_noise: TorqueNoiseConfig = dataclasses.field(default_factory=TorqueNoiseConfig)
    observer_gain: float = robots.IIWA_OBSERVER_GAIN


@dataclasses.dataclass
class GripperSimulation:
    """The simulated gripper's controller beyond its driver's PID gains: the squeeze force on each pad
    (N; the force limit is twice it), the PD that keeps the fingers centred, the sampling period of the
    command (s) and the coupler constraint q1 = -q0 (SAP only)."""

    model_instance: str = "wsg"
    squeeze_force: float = 20.0
    kp_constraint: float = 2000.0
    kd_constraint: float = 5.0
    command_period: float = 0.05
    coupler: bool = True


@dataclasses.dataclass
class GraspTarget:
    """The object to grasp and the table it stands on (model instances, one body each), watched by a
    :class:`~drake_dmp.systems.grasping.GraspOutcomeMonitor` with ``outcome``."""

    object: str = "object"
    table: str = "table"
    outcome: GraspOutcomeConfig = dataclasses.field(default_factory=GraspOutcomeConfig)


@dataclasses.dataclass
class Scenario:
    """A station as data (loads with ``yaml_load_typed``; :func:`load_scenario`)."""

    directives: typing.List[ModelDirective] = dataclasses.field(default_factory=list)
    plant_config: MultibodyPlantConfig = dataclasses.field(default_factory=MultibodyPlantConfig)
    model_drivers: typing.Dict[str, typing.Union[IiwaDriver, SchunkWsgDriver, ZeroForceDriver]] = \
        dataclasses.field(default_factory=dict)
    robot_collision_filter: list[str] = dataclasses.field(default_factory=list)
    arm: ArmSimulation = dataclasses.field(default_factory=ArmSimulation)
    gripper: typing.Optional[GripperSimulation] = None
    grasp: typing.Optional[GraspTarget] = None
    visualization: VisualizationConfig = dataclasses.field(default_factory=VisualizationConfig)


def load_scenario(name_or_path) -> Scenario:
    """The :class:`Scenario` of a shipped scene (one of :data:`SCENARIO_NAMES`) or of a YAML file.
    Unknown keys and values of the wrong type are errors that name the file and the key."""
    if isinstance(name_or_path, str) and name_or_path in SCENARIO_NAMES:
        path = resources.scene_path(name_or_path)
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise FileNotFoundError(f"load_scenario: no scenario {str(name_or_path)!r}: not one of {SCENARIO_NAMES} "
                                    f"and no such file")
    try:
        return yaml_load_typed(schema=Scenario, filename=str(path))
    except RuntimeError as error:
        raise ValueError(f"load_scenario: {path}: {error}") from None


def _check(scenario: Scenario) -> None:
    if not isinstance(scenario, Scenario):
        raise TypeError(f"make_station: scenario must be a Scenario, got {type(scenario).__name__}")
    for name, driver in scenario.model_drivers.items():
        if isinstance(driver, IiwaDriver) and name != scenario.arm.model_instance:
            raise ValueError(f"make_station: the IiwaDriver is for {name!r} but arm.model_instance is "
                             f"{scenario.arm.model_instance!r}")
    if scenario.gripper is not None and not isinstance(scenario.model_drivers.get(scenario.gripper.model_instance),
                                                       SchunkWsgDriver):
        raise ValueError(f"make_station: gripper {scenario.gripper.model_instance!r} needs a SchunkWsgDriver in "
                         "model_drivers")
    if scenario.grasp is not None and scenario.gripper is None:
        raise ValueError("make_station: a grasp needs a gripper")
    if scenario.grasp is not None:
        scenario.grasp.outcome.validate()
    scenario.arm.control_model.link_mass_factors()
    noise = scenario.arm.torque_noise.std
    if not (np.isfinite(noise) and noise >= 0):
        raise ValueError(f"make_station: arm.torque_noise.std must be >= 0, got {noise!r}")


def make_arm_control_plant(scenario: Scenario, *, time_step: float | None = None):
    """The arm's inexact model of ``scenario`` (``arm.control_model``): the 7-joint iiwa with its
    gripper lumped, finalized, in no diagram. The station's driver and observer use one; a controller
    gets its own (the same model, another instance), whose ``time_step`` (default the plant's) is its
    loop's period (the status period over LCM)."""
    error = scenario.arm.control_model
    return robots.make_iiwa_control_plant(
        time_step=scenario.plant_config.time_step if time_step is None else float(time_step),
        link_mass_factors=error.link_mass_factors(),
        gripper_mass_factor=1.0 if error.gripper_mass_known else 0.0)


def _add_plant(builder, scenario: Scenario):
    """The scenario's plant and SceneGraph in ``builder``: the directives, the gripper's coupler and
    the robot's collision filter; finalized."""
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    parser = Parser(plant)
    robots.add_package_paths(parser)
    ProcessModelDirectives(ModelDirectives(directives=scenario.directives), plant, parser)
    gripper = scenario.gripper
    if gripper is not None and gripper.coupler:
        left, right = (plant.GetJointByName(name, plant.GetModelInstanceByName(gripper.model_instance))
                       for name in robots.IIWA_FINGER_JOINTS)
        plant.AddCouplerConstraint(joint0=left, joint1=right, gear_ratio=-1.0, offset=0.0)
    plant.Finalize()
    robot_bodies = [plant.get_body(index) for name in scenario.robot_collision_filter
                    for index in plant.GetBodyIndices(plant.GetModelInstanceByName(name))]
    if robot_bodies:
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeWithin(plant.CollectRegisteredGeometries(robot_bodies)))
    return plant, scene_graph


def make_station(scenario: Scenario, *, hardware: bool = False, lcm=None, lcm_config=None,
                 lcm_interface: bool = True, meshcat=None) -> Diagram:
    """The station of ``scenario`` as a Diagram with the ports of the module docstring.

    ``hardware`` False: the simulated station, its plant and SceneGraph (the subsystems ``plant`` and
    ``scene_graph``), the drivers and sensors; ``meshcat``: visualize with the scenario's
    ``visualization`` config. ``hardware`` True: the same robot ports over LCM (:func:`make_hardware_interface`
    with ``lcm``, ``lcm_config`` and ``lcm_interface``), for a robot or :func:`make_hardware_sim`."""
    if hardware:
        return make_hardware_interface(scenario, lcm=lcm, lcm_config=lcm_config, lcm_interface=lcm_interface)
    _check(scenario)
    builder = DiagramBuilder()
    plant, scene_graph = _add_plant(builder, scenario)
    for name, driver in scenario.model_drivers.items():
        if isinstance(driver, IiwaDriver):
            _add_arm(builder, plant, scenario, name, driver)
        elif isinstance(driver, SchunkWsgDriver):
            _add_gripper(builder, plant, scenario, name, driver)
    if scenario.grasp is not None:
        _add_grasp_monitor(builder, plant, scenario)
    for index in map(ModelInstanceIndex, range(plant.num_model_instances())):
        if plant.num_positions(index) + plant.num_velocities(index) > 0:
            builder.ExportOutput(plant.get_state_output_port(index), f"{plant.GetModelInstanceName(index)}.state")
    builder.ExportInput(plant.get_applied_spatial_force_input_port(), "applied_spatial_force")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    if meshcat is not None:
        ApplyVisualizationConfig(scenario.visualization, builder, meshcat=meshcat)
    diagram = builder.Build()
    diagram.set_name("station")
    return diagram


def _add_arm(builder, plant, scenario: Scenario, name: str, driver: IiwaDriver) -> None:
    instance = plant.GetModelInstanceByName(name)
    control_plant = make_arm_control_plant(scenario)
    # The C++ systems built on the control plant only point to it: the diagram holds it.
    SharedPointerSystem.AddToBuilder(builder, control_plant)
    sim_driver = SimIiwaDriver.AddToBuilder(builder, plant, instance, driver, control_plant)
    sim_driver.set_name(f"{name}.driver")
    parsed = ParseIiwaControlMode(driver.control_mode)
    if position_enabled(parsed):
        builder.ExportInput(sim_driver.GetInputPort("position"), f"{name}.position")
    if torque_enabled(parsed):
        builder.ExportInput(sim_driver.GetInputPort("torque"), f"{name}.feedforward_torque")
    for port in ("position_commanded", "position_measured", "velocity_estimated", "state_estimated",
                 "torque_commanded", "torque_measured"):
        builder.ExportOutput(sim_driver.GetOutputPort(port), f"{name}.{port}")
    # The measured joint torque: the plant's net actuation, with the sensor's noise.
    n, measured = plant.num_actuated_dofs(instance), plant.get_net_actuation_output_port(instance)
    noise = scenario.arm.torque_noise
    if noise.std > 0:
        source = builder.AddNamedSystem(f"{name}.torque_noise_source", RandomSource(
            RandomDistribution.kGaussian, n, sampling_interval_sec=plant.time_step()))
        gain = builder.AddNamedSystem(f"{name}.torque_noise_gain", MatrixGain(noise.std * np.eye(n)))
        adder = builder.AddNamedSystem(f"{name}.measured_torque", Adder(2, n))
        builder.Connect(source.get_output_port(0), gain.get_input_port())
        builder.Connect(measured, adder.get_input_port(0))
        builder.Connect(gain.get_output_port(), adder.get_input_port(1))
        measured = adder.get_output_port()
    observer = add_inverse_dynamics_torque_estimator(
        builder, plant=control_plant, gain=scenario.arm.observer_gain, name=f"{name}.observer",
        state_port=plant.get_state_output_port(instance),
        acceleration_port=plant.get_generalized_acceleration_output_port(instance), net_actuation_port=measured)
    builder.ExportOutput(observer.GetOutputPort("tau_external"), f"{name}.torque_external")


def _add_gripper(builder, plant, scenario: Scenario, name: str, driver: SchunkWsgDriver) -> None:
    g = scenario.gripper
    if g is None or g.model_instance != name:
        raise ValueError(f"make_station: the SchunkWsgDriver of {name!r} needs gripper.model_instance {name!r}")
    instance = plant.GetModelInstanceByName(name)
    kp, _, kd = (float(v) for v in driver.pid_gains)
    controller = builder.AddNamedSystem(f"{name}.controller", SchunkWsgPositionController(
        time_step=g.command_period, kp_command=kp, kd_command=kd, kp_constraint=g.kp_constraint,
        kd_constraint=g.kd_constraint, default_force_limit=2.0 * g.squeeze_force))
    builder.Connect(plant.get_state_output_port(instance), controller.GetInputPort("state"))
    builder.Connect(controller.GetOutputPort("generalized_force"), plant.get_actuation_input_port(instance))
    builder.ExportInput(controller.GetInputPort("desired_position"), f"{name}.position")
    builder.ExportInput(controller.GetInputPort("force_limit"), f"{name}.force_limit")
    to_wsg = builder.AddNamedSystem(f"{name}.state_converter", MakeMultibodyStateToWsgStateSystem())
    builder.Connect(plant.get_state_output_port(instance), to_wsg.get_input_port())
    builder.ExportOutput(to_wsg.get_output_port(), f"{name}.state_measured")
    builder.ExportOutput(controller.GetOutputPort("grip_force"), f"{name}.force_measured")


def _add_grasp_monitor(builder, plant, scenario: Scenario) -> None:
    grasp, g = scenario.grasp, scenario.gripper
    gripper = plant.GetModelInstanceByName(g.model_instance)
    (object_body,) = [plant.get_body(i) for i in plant.GetBodyIndices(plant.GetModelInstanceByName(grasp.object))]
    table_bodies = [plant.get_body(i) for i in plant.GetBodyIndices(plant.GetModelInstanceByName(grasp.table))]
    robot_bodies = [plant.get_body(i) for name in scenario.robot_collision_filter
                    for i in plant.GetBodyIndices(plant.GetModelInstanceByName(name))]
    q_fingers = plant.GetDefaultPositions(gripper)
    monitor = builder.AddNamedSystem("outcome_monitor", GraspOutcomeMonitor(
        plant=plant, object_body=object_body,
        finger_bodies=[plant.GetBodyByName(name, gripper) for name in robots.IIWA_FINGER_LINKS],
        palm_body=plant.GetBodyByName(robots.IIWA_PALM_LINK, gripper), robot_bodies=robot_bodies,
        table_body=table_bodies[0], open_width=float(q_fingers[1] - q_fingers[0]), config=grasp.outcome))
    builder.Connect(plant.get_contact_results_output_port(), monitor.GetInputPort("contact_results"))
    builder.Connect(plant.get_state_output_port(object_body.model_instance()), monitor.GetInputPort("object_state"))
    builder.ConnectInput(f"{g.model_instance}.position", monitor.GetInputPort("gripper_command"))
    builder.ExportOutput(monitor.GetOutputPort("outcome"), "outcome")
    builder.ExportOutput(monitor.GetOutputPort("contact_forces"), "contact_forces")


@dataclasses.dataclass(frozen=True)
class GraspObject:
    """The object of a scenario's grasp as its plant holds it: the centre ``p_WO`` of its default
    pose (m), the radius and height of its cylinder (the visual one, m) and its mass (kg)."""

    p_WO: np.ndarray
    radius: float
    height: float
    mass: float


def grasp_object(scenario: Scenario) -> GraspObject:
    """The :class:`GraspObject` of ``scenario.grasp`` (a vertical cylinder)."""
    if scenario.grasp is None:
        raise ValueError("grasp_object: the scenario has no grasp")
    builder = DiagramBuilder()
    plant, scene_graph = _add_plant(builder, scenario)
    (body,) = [plant.get_body(i) for i in plant.GetBodyIndices(plant.GetModelInstanceByName(scenario.grasp.object))]
    inspector = scene_graph.model_inspector()
    cylinders = [inspector.GetShape(g) for g in inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(body.index()),
                                                                        Role.kIllustration)]
    cylinders = [shape for shape in cylinders if isinstance(shape, Cylinder)]
    if len(cylinders) != 1:
        raise ValueError(f"grasp_object: the object {scenario.grasp.object!r} must have one visual cylinder, "
                         f"has {len(cylinders)}")
    p_WO = plant.GetDefaultFloatingBaseBodyPose(body).translation() if body.is_floating_base_body() else \
        plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), body).translation()
    return GraspObject(p_WO=np.array(p_WO), radius=float(cylinders[0].radius()),
                       height=float(cylinders[0].length()), mass=float(body.default_mass()))


def gripper_open_width(scenario: Scenario) -> float:
    """The width between the gripper's pads at the start (the default finger positions, q1 - q0), m."""
    if scenario.gripper is None:
        raise ValueError("gripper_open_width: the scenario has no gripper")
    plant, _ = _add_plant(DiagramBuilder(), scenario)
    q = plant.GetDefaultPositions(plant.GetModelInstanceByName(scenario.gripper.model_instance))
    return float(q[1] - q[0])


def _lcm_parts(scenario: Scenario, lcm, lcm_config, where: str):
    _check(scenario)
    if lcm is None:
        raise ValueError(f"{where}: give lcm (a DrakeLcm, e.g. DrakeLcm('memq://') or the robot's URL)")
    config = (lcm_config or IiwaLcmConfig()).check(where)
    arms = [name for name, d in scenario.model_drivers.items() if isinstance(d, IiwaDriver)]
    if len(arms) != 1:
        raise ValueError(f"{where}: the scenario needs exactly one IiwaDriver, has {arms}")
    return config, arms[0]


def make_hardware_interface(scenario: Scenario, *, lcm, lcm_config=None, lcm_interface: bool = True) -> Diagram:
    """The station of ``scenario`` as the robot's LCM interface: the ports of the simulated station's
    robot, received from ``lcmt_iiwa_status`` / ``lcmt_schunk_wsg_status`` and sent as ``lcmt_iiwa_command``
    (position and torque, every status period, ``command_offset`` after the status tick) /
    ``lcmt_schunk_wsg_command`` (:class:`~drake_dmp.systems.builders.lcm.IiwaLcmConfig`: channels, periods).

    Outputs: ``iiwa.position_commanded``, ``iiwa.position_measured``, ``iiwa.velocity_estimated``,
    ``iiwa.state_estimated``, ``iiwa.torque_commanded``, ``iiwa.torque_measured``, ``iiwa.torque_external`` (the
    robot's own estimate), ``iiwa.time_measured`` (s, the message's), ``iiwa.status_received`` (1 once a valid
    status came), ``wsg.state_measured``, ``wsg.force_measured``. Inputs: ``iiwa.position``,
    ``iiwa.feedforward_torque``, ``wsg.position``, ``wsg.force_limit`` (optional). A malformed status is an
    :class:`~drake_dmp.systems.lcm.LcmMessageError` naming the field (Drake's receiver would abort the process).
    ``lcm_interface``: include the ``LcmInterfaceSystem`` that handles the subscriptions (False when another
    diagram on the same LCM in this process has it: one per LCM)."""
    config, arm = _lcm_parts(scenario, lcm, lcm_config, "make_hardware_interface")
    n = robots.IIWA_NUM_JOINTS
    builder = DiagramBuilder()
    if lcm_interface:
        builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))
    subscriber = builder.AddNamedSystem(f"{arm}.status_subscriber", LcmSubscriberSystem.Make(
        config.status_channel, lcmt_iiwa_status, lcm, use_cpp_serializer=True,
        wait_for_message_on_initialization_timeout=config.wait_for_status))
    check = builder.AddNamedSystem(f"{arm}.status_check", IiwaStatusCheck(num_joints=n, channel=config.status_channel))
    receiver = builder.AddNamedSystem(f"{arm}.status_receiver", IiwaStatusReceiver(n))
    builder.Connect(subscriber.get_output_port(), check.get_input_port(0))
    builder.Connect(check.GetOutputPort("lcmt_iiwa_status"), receiver.get_input_port(0))
    for port in ("position_commanded", "position_measured", "velocity_estimated", "torque_commanded",
                 "torque_measured", "torque_external", "time_measured"):
        builder.ExportOutput(receiver.GetOutputPort(port), f"{arm}.{port}")
    state = builder.AddNamedSystem(f"{arm}.state_estimated", Multiplexer([n, n]))
    builder.Connect(receiver.GetOutputPort("position_measured"), state.get_input_port(0))
    builder.Connect(receiver.GetOutputPort("velocity_estimated"), state.get_input_port(1))
    builder.ExportOutput(state.get_output_port(0), f"{arm}.state_estimated")
    builder.ExportOutput(check.GetOutputPort("received"), f"{arm}.status_received")
    sender = builder.AddNamedSystem(f"{arm}.command_sender", IiwaCommandSender(n, IiwaControlMode.kPositionAndTorque))
    builder.ExportInput(sender.GetInputPort("position"), f"{arm}.position")
    builder.ExportInput(sender.GetInputPort("torque"), f"{arm}.feedforward_torque")
    publisher = builder.AddNamedSystem(f"{arm}.command_publisher", LcmPublisherSystem.Make(
        config.command_channel, lcmt_iiwa_command, lcm, publish_period=config.status_period,
        publish_offset=config.command_offset, use_cpp_serializer=True))
    builder.Connect(sender.get_output_port(), publisher.get_input_port())
    if scenario.gripper is not None:
        g = scenario.gripper.model_instance
        wsg_sender = builder.AddNamedSystem(f"{g}.command_sender", SchunkWsgCommandSender(
            default_force_limit=2.0 * scenario.gripper.squeeze_force))
        builder.ExportInput(wsg_sender.GetInputPort("position"), f"{g}.position")
        builder.ExportInput(wsg_sender.GetInputPort("force_limit"), f"{g}.force_limit")
        wsg_publisher = builder.AddNamedSystem(f"{g}.command_publisher", LcmPublisherSystem.Make(
            config.wsg_command_channel, lcmt_schunk_wsg_command, lcm, publish_period=config.status_period,
            publish_offset=config.command_offset, use_cpp_serializer=True))
        builder.Connect(wsg_sender.get_output_port(), wsg_publisher.get_input_port())
        wsg_subscriber = builder.AddNamedSystem(f"{g}.status_subscriber", LcmSubscriberSystem.Make(
            config.wsg_status_channel, lcmt_schunk_wsg_status, lcm, use_cpp_serializer=True))
        wsg_receiver = builder.AddNamedSystem(f"{g}.status_receiver", SchunkWsgStatusReceiver())
        builder.Connect(wsg_subscriber.get_output_port(), wsg_receiver.get_input_port(0))
        builder.ExportOutput(wsg_receiver.GetOutputPort("state"), f"{g}.state_measured")
        builder.ExportOutput(wsg_receiver.GetOutputPort("force"), f"{g}.force_measured")
    diagram = builder.Build()
    diagram.set_name("station_interface")
    return diagram


def make_hardware_sim(scenario: Scenario, *, lcm, lcm_config=None, lcm_interface: bool = True) -> Diagram:
    """The simulated station of ``scenario`` behind the robot's LCM messages (as Drake's ``hardware_sim``):
    ``lcmt_iiwa_command`` is checked (:class:`~drake_dmp.systems.lcm.IiwaCommandCheck`) and its torque goes to
    ``iiwa.feedforward_torque`` (before the first command: zero, the arm floats gravity-compensated);
    ``lcmt_iiwa_status`` goes out every status period from t = 0 with the station's measurements (the commanded
    position and torque echoed, ``joint_torque_external`` its observer's estimate); the gripper on Drake's WSG
    messages (open and at its force limit before the first command). The station's simulation-only ports
    (``applied_spatial_force``, ``outcome``, ``contact_forces``, ``<instance>.state``, ``body_poses``, ...) are
    exported, and so are the robot's outputs. Call :func:`prime_hardware_sim` before initializing a diagram
    that holds a controller on the same LCM."""
    config, arm = _lcm_parts(scenario, lcm, lcm_config, "make_hardware_sim")
    n = robots.IIWA_NUM_JOINTS
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_station(scenario))
    if lcm_interface:
        builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))
    subscriber = builder.AddNamedSystem(f"{arm}.command_subscriber", LcmSubscriberSystem.Make(
        config.command_channel, lcmt_iiwa_command, lcm, use_cpp_serializer=True))
    check = builder.AddNamedSystem(f"{arm}.command_check", IiwaCommandCheck(num_joints=n,
                                                                           channel=config.command_channel))
    receiver = builder.AddNamedSystem(f"{arm}.command_receiver", IiwaCommandReceiver(
        n, IiwaControlMode.kPositionAndTorque))
    builder.Connect(subscriber.get_output_port(), check.get_input_port(0))
    builder.Connect(check.GetOutputPort("lcmt_iiwa_command"), receiver.GetInputPort("lcmt_iiwa_command"))
    builder.Connect(station.GetOutputPort(f"{arm}.position_measured"), receiver.GetInputPort("position_measured"))
    builder.Connect(receiver.GetOutputPort("torque"), station.GetInputPort(f"{arm}.feedforward_torque"))
    sender = builder.AddNamedSystem(f"{arm}.status_sender", IiwaStatusSender(n))
    for port, source in (("position_commanded", receiver.GetOutputPort("position")),
                         ("torque_commanded", receiver.GetOutputPort("torque"))):
        builder.Connect(source, sender.GetInputPort(port))
    for port in ("position_measured", "velocity_estimated", "torque_measured", "torque_external"):
        builder.Connect(station.GetOutputPort(f"{arm}.{port}"), sender.GetInputPort(port))
    publisher = builder.AddNamedSystem(f"{arm}.status_publisher", LcmPublisherSystem.Make(
        config.status_channel, lcmt_iiwa_status, lcm, publish_period=config.status_period, use_cpp_serializer=True))
    builder.Connect(sender.get_output_port(), publisher.get_input_port())
    used = {f"{arm}.feedforward_torque"}
    if scenario.gripper is not None:
        g = scenario.gripper.model_instance
        wsg_subscriber = builder.AddNamedSystem(f"{g}.command_subscriber", LcmSubscriberSystem.Make(
            config.wsg_command_channel, lcmt_schunk_wsg_command, lcm, use_cpp_serializer=True))
        wsg_receiver = builder.AddNamedSystem(f"{g}.command_receiver", SchunkWsgCommandReceiver(
            initial_position=gripper_open_width(scenario), initial_force=2.0 * scenario.gripper.squeeze_force))
        builder.Connect(wsg_subscriber.get_output_port(), wsg_receiver.get_input_port(0))
        builder.Connect(wsg_receiver.GetOutputPort("position"), station.GetInputPort(f"{g}.position"))
        builder.Connect(wsg_receiver.GetOutputPort("force_limit"), station.GetInputPort(f"{g}.force_limit"))
        wsg_sender = builder.AddNamedSystem(f"{g}.status_sender", SchunkWsgStatusSender())
        builder.Connect(station.GetOutputPort(f"{g}.state_measured"), wsg_sender.get_input_port(0))
        builder.Connect(station.GetOutputPort(f"{g}.force_measured"), wsg_sender.get_input_port(1))
        wsg_publisher = builder.AddNamedSystem(f"{g}.status_publisher", LcmPublisherSystem.Make(
            config.wsg_status_channel, lcmt_schunk_wsg_status, lcm, publish_period=config.wsg_status_period,
            use_cpp_serializer=True))
        builder.Connect(wsg_sender.get_output_port(0), wsg_publisher.get_input_port())
        used |= {f"{g}.position", f"{g}.force_limit"}
    for i in range(station.num_input_ports()):
        if station.get_input_port(i).get_name() not in used:
            builder.ExportInput(station.get_input_port(i), station.get_input_port(i).get_name())
    for i in range(station.num_output_ports()):
        builder.ExportOutput(station.get_output_port(i), station.get_output_port(i).get_name())
    diagram = builder.Build()
    diagram.set_name("hardware_sim")
    return diagram


def prime_hardware_sim(hardware_sim: Diagram, root_context, *, lcm, model_instance: str = "iiwa") -> None:
    """Publishes the hardware sim's status at the initial state and handles ``lcm``'s subscriptions, before
    ``Simulator.Initialize()`` of a diagram that also holds the controller's interface on ``lcm``: the
    controller then starts from the arm's measured state at t = 0, as it does on a robot whose driver runs
    first (there ``IiwaLcmConfig.wait_for_status`` waits for it)."""
    publisher = hardware_sim.GetSubsystemByName(f"{model_instance}.status_publisher")
    publisher.ForcedPublish(publisher.GetMyContextFromRoot(root_context))
    lcm.HandleSubscriptions(0)


def set_arm_positions(station: Diagram, root_context, *, q, model_instance: str = "iiwa") -> None:
    """Puts the station's arm at ``q``, at rest, in ``root_context`` (the station's or a diagram's
    that holds it)."""
    plant = _plant_of(station)
    context = plant.GetMyMutableContextFromRoot(root_context)
    instance = plant.GetModelInstanceByName(model_instance)
    plant.SetPositions(context, instance, np.asarray(q, dtype=float))
    plant.SetVelocities(context, instance, np.zeros(plant.num_velocities(instance)))


def seed_station_noise(station: Diagram, root_context, *, seed: int, model_instance: str = "iiwa") -> None:
    """Seeds the arm's torque noise in ``root_context`` before ``Simulator.Initialize`` (a default
    Context's RandomSource seed depends on how many sources the process made). No-op without noise."""
    name = f"{model_instance}.torque_noise_source"
    inner = station.GetSubsystemByName("station") if station.HasSubsystemNamed("station") else station
    if not inner.HasSubsystemNamed(name):
        return
    source = inner.GetSubsystemByName(name)
    source.SetRandomContext(source.GetMyMutableContextFromRoot(root_context), RandomGenerator(int(seed)))


def _plant_of(station: Diagram):
    """The plant of a simulated station or of a hardware sim (whose station is its subsystem ``station``)."""
    if station.HasSubsystemNamed("station"):
        station = station.GetSubsystemByName("station")
    return station.GetSubsystemByName("plant")
