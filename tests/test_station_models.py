"""The station's models and wiring without long simulations: the gripper and scene files load offline
through package:// URLs, the actuated gripper agrees with the rigid gripper of iiwa14.urdf (masses, grasp
frame), the finger convention (width = q1 - q0 between the pads), collision geometry and filtering, the
control plant's mass factors, the config (YAML, validation) and the station's ports."""

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.geometry import Box
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from drake_dmp import robots
from drake_dmp.grasp_outcome import OUTCOME_FIELDS
from drake_dmp.systems import GraspOutcomeMonitor, add_interaction_control
from drake_dmp.systems._ports import NonFiniteInputError
from drake_dmp.systems.builders.station import (ControlModelError, GraspStationConfig, ObjectConfig, TableConfig,
                                                TorqueNoiseConfig, add_grasp_station)

CONFIG_RIM = GraspStationConfig().object.rim_spheres
URLS = [robots.IIWA_URL, robots.IIWA_GRIPPER_URL, "package://drake_dmp/scene/table.sdf",
        "package://drake_dmp/scene/grasp_object.sdf"]


@pytest.mark.parametrize("url", URLS)
def test_model_files_load_offline_by_package_url(url):
    plant = MultibodyPlant(0.001)
    parser = Parser(plant)
    robots.add_package_paths(parser)  # only our package.xml: nothing is downloaded
    (instance,) = parser.AddModels(url=url)
    assert plant.num_bodies() > 1 and plant.GetModelInstanceName(instance)


def arm_with_gripper(q=None, width=0.10):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
    arm = robots.add_iiwa(plant, with_gripper=False)
    gripper = robots.add_iiwa_gripper(plant, arm_instance=arm)
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, arm, np.zeros(7) if q is None else q)
    plant.SetPositions(plant_context, gripper, [-0.5 * width, 0.5 * width])
    return plant, scene_graph, arm, gripper, plant_context


def test_gripper_matches_the_rigid_gripper_of_the_arm_model():
    rigid = robots.make_iiwa_control_plant()
    rigid_context = rigid.CreateDefaultContext()
    rng = np.random.default_rng(0)
    for q in rng.uniform(-1.5, 1.5, (5, 7)):
        plant, _, _, _, context = arm_with_gripper(q)
        rigid.SetPositions(rigid_context, q)
        X_a = plant.GetFrameByName(robots.IIWA_GRASP_FRAME).CalcPoseInWorld(context)
        X_b = rigid.GetFrameByName(robots.IIWA_GRASP_FRAME).CalcPoseInWorld(rigid_context)
        assert X_a.IsNearlyEqualTo(X_b, 1e-12)
    plant, _, arm, gripper, _ = arm_with_gripper()
    masses = [plant.get_body(b).default_mass() for b in plant.GetBodyIndices(gripper)]
    assert sum(masses) == pytest.approx(0.14, abs=1e-12)  # as the rigid gripper (IIWA_GRIPPER_LINKS)
    assert plant.num_positions(arm) == plant.num_actuated_dofs(arm) == 7
    assert plant.num_positions(gripper) == plant.num_actuated_dofs(gripper) == 2
    assert [plant.get_joint(j).name() for j in plant.GetJointIndices(gripper) if plant.get_joint(j).num_positions()] \
        == list(robots.IIWA_FINGER_JOINTS)
    with pytest.raises(ValueError, match="gripper already"):
        other = MultibodyPlant(0.0)
        robots.add_iiwa_gripper(other, arm_instance=robots.add_iiwa(other))


@pytest.mark.parametrize("width", [0.10, 0.06, 0.0])
def test_width_is_the_gap_between_the_pads_and_the_grasp_frame_is_midway(width):
    plant, scene_graph, _, gripper, context = arm_with_gripper(width=width)
    inspector = scene_graph.model_inspector()
    G = plant.GetFrameByName(robots.IIWA_GRASP_FRAME)
    X_WG = G.CalcPoseInWorld(context)
    faces = []
    for name in robots.IIWA_FINGER_LINKS:
        body = plant.GetBodyByName(name, gripper)
        (pad,) = [g for g in plant.GetCollisionGeometriesForBody(body) if "pad" in inspector.GetName(g)]
        box = inspector.GetShape(pad)
        assert isinstance(box, Box)
        X_WPad = body.EvalPoseInWorld(context) @ inspector.GetPoseInFrame(pad)
        p_GPad = X_WG.inverse() @ X_WPad.translation()
        # The pad's centre is level with the grasp frame along the approach (x_G) and across (z_G).
        assert abs(p_GPad[0]) < 1e-12 and abs(p_GPad[2]) < 1e-12
        faces.append(abs(p_GPad[1]) - 0.5 * box.depth())  # distance of its inner face from the grasp frame
    np.testing.assert_allclose(faces, [0.5 * width] * 2, atol=1e-12)


def test_collision_geometry_and_self_filtering_in_the_station():
    builder = DiagramBuilder()
    station = add_grasp_station(builder)
    plant, scene_graph = station.plant, station.scene_graph
    for i in range(8):
        assert plant.GetCollisionGeometriesForBody(plant.GetBodyByName(f"iiwa_link_{i}", station.arm_instance))
    for name in (robots.IIWA_PALM_LINK, *robots.IIWA_FINGER_LINKS):
        assert plant.GetCollisionGeometriesForBody(plant.GetBodyByName(name, station.gripper_instance))
    # Object: the cylinder and the rim spheres it stands on.
    assert len(plant.GetCollisionGeometriesForBody(station.object_body)) == 1 + CONFIG_RIM
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    inspector = scene_graph.model_inspector()
    robot = [plant.get_body(b) for b in plant.GetBodyIndices(station.arm_instance)
             + plant.GetBodyIndices(station.gripper_instance)]
    geometries = [g for body in robot for g in plant.GetCollisionGeometriesForBody(body)]
    assert all(inspector.CollisionFiltered(a, b) for a in geometries for b in geometries if a != b)
    # The object is not filtered against the robot or the table; at the default poses (arm straight up,
    # the object standing with its rim spheres touching the table top) nothing penetrates.
    obj = plant.GetCollisionGeometriesForBody(station.object_body)
    table = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("table", station.table_instance))
    assert not any(inspector.CollisionFiltered(a, b) for a in obj for b in geometries + table)
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    assert query.ComputePointPairPenetration() == []


def test_control_plant_mass_factors():
    exact = robots.make_iiwa_control_plant()
    factors = ControlModelError(link_mass_error=0.1, seed=7).link_mass_factors()
    assert np.all(np.abs(factors - 1.0) <= 0.1) and np.ptp(factors) > 0.02
    np.testing.assert_array_equal(factors, ControlModelError(link_mass_error=0.1, seed=7).link_mass_factors())
    wrong = robots.make_iiwa_control_plant(link_mass_factors=factors, gripper_mass_factor=0.0)
    for i in range(1, 8):
        a, b = (p.GetBodyByName(f"iiwa_link_{i}") for p in (exact, wrong))
        assert b.default_mass() == pytest.approx(factors[i - 1] * a.default_mass(), rel=1e-14)
        np.testing.assert_allclose(b.default_rotational_inertia().CopyToFullMatrix3(),
                                   factors[i - 1] * a.default_rotational_inertia().CopyToFullMatrix3(), rtol=1e-14)
        np.testing.assert_array_equal(b.default_com(), a.default_com())
    assert all(wrong.GetBodyByName(n).default_mass() == 0.0 for n in robots.IIWA_GRIPPER_LINKS)
    assert wrong.HasFrameNamed(robots.IIWA_GRASP_FRAME)
    with pytest.raises(ValueError, match="link_mass_factors"):
        robots.make_iiwa_control_plant(link_mass_factors=[1.0] * 6)
    with pytest.raises(ValueError, match="link_mass_error"):
        ControlModelError(link_mass_error=1.5).link_mass_factors()


def test_config_yaml_and_validation():
    config = GraspStationConfig(object=ObjectConfig(radius=0.035, height=0.14), torque_noise=TorqueNoiseConfig(std=0.3))
    back = yaml_load_typed(schema=GraspStationConfig, data=yaml_dump_typed(config))
    assert back == config
    np.testing.assert_allclose(GraspStationConfig().object_rest_position, [0.55, 0.0, 0.25])
    bad = [(dict(contact_model="hydro"), "contact_model"),
           (dict(object=ObjectConfig(radius=0.06)), "does not fit|does not stand"),
           (dict(object=ObjectConfig(position_xy=[0.9, 0.0])), "does not stand"),
           (dict(table=TableConfig(top_z=-1.0)), "top_z"),
           (dict(object=ObjectConfig(mass=0.0)), "object.mass"),
           (dict(torque_noise=TorqueNoiseConfig(std=-1.0)), "torque_noise.std")]
    for fields, match in bad:
        with pytest.raises(ValueError, match=match):
            GraspStationConfig(**fields).validate()


def test_station_ports_and_handles():
    builder = DiagramBuilder()
    station = add_grasp_station(builder, config=GraspStationConfig(torque_noise=TorqueNoiseConfig(std=0.2)),
                                constant_gains=False)
    arm = station.arm
    assert arm.plant is station.control_plant and arm.sim_plant is station.plant and arm.num_joints == 7
    assert arm.physical_plant is station.plant and arm.time_step == 0.001
    assert arm.state_port.size() == 14 and arm.generalized_acceleration_port.size() == 7
    assert arm.net_actuation_port.get_system().get_name() == "measured_torque"
    assert station.outcome_port.size() == len(OUTCOME_FIELDS) and station.object_state_port.size() == 13
    assert station.gripper_state_port.size() == 4 and station.gripper_command_input.size() == 1
    assert set(station.extra_log_ports()) == {"outcome", "object_state", "gripper_state", "grip_force",
                                              "contact_forces"}
    assert station.contact_forces_port.size() == 4
    interaction = add_interaction_control(builder, arm=arm)
    assert interaction.observer.get_name() == "observer"
    with pytest.raises(ValueError, match="gains are only used"):
        add_grasp_station(DiagramBuilder(), constant_gains=False, gains=object())
    # Without the arm controller (an LCM driver drives the arm): nothing drives the arm's actuation.
    builder = DiagramBuilder()
    bare = add_grasp_station(builder, arm_controller=False)
    assert bare.arm.controller is None and bare.arm.stiffness_source is None
    assert not builder.HasSubsystemNamed("controller") and bare.arm.actuation_input_port.size() == 7
    assert not builder.IsConnectedOrExported(bare.arm.actuation_input_port)


def test_monitor_rejects_a_non_finite_object_state():
    builder = DiagramBuilder()
    station = add_grasp_station(builder)
    monitor = station.monitor
    assert isinstance(monitor, GraspOutcomeMonitor) and monitor.get_gripper_command_input_port().size() == 1
    context = monitor.CreateDefaultContext()
    monitor.get_contact_results_input_port().FixValue(context, station.plant.get_contact_results_output_port()
                                                      .Allocate().get_value())
    monitor.get_gripper_command_input_port().FixValue(context, [0.1])
    state = np.zeros(13)
    state[0], state[6] = np.nan, 0.25
    monitor.get_object_state_input_port().FixValue(context, state)
    with pytest.raises(NonFiniteInputError, match="object_state"):
        monitor.EvalUniquePeriodicDiscreteUpdate(context)  # the periodic sample


def test_cpp_impedance_controller_is_the_python_law():
    """CppImpedanceController (Drake C++ systems) against VariableImpedanceController on random states,
    references and gains, including saturated torques: equal to round-off."""
    from drake_dmp.systems.control import VariableImpedanceController
    from drake_dmp.systems.impedance import CppImpedanceController

    plant = robots.make_iiwa_control_plant()
    cpp, python = CppImpedanceController(plant), VariableImpedanceController(plant)
    contexts = cpp.CreateDefaultContext(), python.CreateDefaultContext()
    rng = np.random.default_rng(1)
    saturated = 0
    for _ in range(20):
        values = dict(state=rng.uniform(-2, 2, 14), q_desired=rng.uniform(-2, 2, 7), v_desired=rng.uniform(-2, 2, 7),
                      stiffness=rng.uniform(0, 800, 7), damping=rng.uniform(0, 100, 7))
        for system, context in zip((cpp, python), contexts):
            for name, value in values.items():
                system.GetInputPort(name).FixValue(context, value)
        for port in ("actuation", "actuation_unclamped"):
            a, b = (s.GetOutputPort(port).Eval(c) for s, c in zip((cpp, python), contexts))
            np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-10)
        saturated += int(np.any(np.abs(cpp.GetOutputPort("actuation_unclamped").Eval(contexts[0]))
                                > cpp.effort_limits))
    assert saturated > 5  # the clamp was exercised
    np.testing.assert_array_equal(cpp.effort_limits, python.effort_limits)


def test_station_diagram_outlives_its_handles_and_rejects_a_nan_reference():
    """The control plant lives in the diagram (the observer's InverseDynamics only points to it): the
    station's handles can be dropped. A NaN reference through the C++ controller is stopped by the plant."""
    import gc

    from pydrake.systems.analysis import Simulator
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_dmp.systems.control import add_inverse_dynamics_torque_estimator

    def build(q_desired):
        builder = DiagramBuilder()
        station = add_grasp_station(builder, q_start=np.array(robots.IIWA_NOMINAL_POSITIONS))
        arm = station.arm
        add_inverse_dynamics_torque_estimator(builder, plant=station.control_plant, gain=50.0, state_port=arm.state_port,
                                              acceleration_port=arm.generalized_acceleration_port,
                                              net_actuation_port=arm.net_actuation_port)
        for name, value in (("q_desired", q_desired), ("v_desired", np.zeros(7))):
            source = builder.AddSystem(ConstantVectorSource(value))
            builder.Connect(source.get_output_port(), arm.controller.GetInputPort(name))
        grip = builder.AddSystem(ConstantVectorSource([0.1]))
        builder.Connect(grip.get_output_port(), station.gripper_command_input)
        return builder.Build()

    diagram = build(np.array(robots.IIWA_NOMINAL_POSITIONS))
    gc.collect()  # the station's handles and its control plant's Python object are gone
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.02)
    observer = diagram.GetSubsystemByName("observer")
    tau = observer.GetOutputPort("tau_external").Eval(observer.GetMyContextFromRoot(simulator.get_context()))
    assert np.all(np.isfinite(tau)) and np.linalg.norm(tau) < 1.0
    bad = np.array(robots.IIWA_NOMINAL_POSITIONS)
    bad[2] = np.nan
    with pytest.raises(RuntimeError, match="(?i)nan"):
        Simulator(build(bad)).AdvanceTo(0.002)
