"""The station's models and wiring without long simulations: the model files of the grasp station's scenario
load offline through package:// URLs, the actuated gripper agrees with the rigid gripper of iiwa14.urdf (masses,
grasp frame), the finger convention (width = q1 - q0 between the pads), collision geometry and filtering, the
control plant's mass factors, the scenario (YAML, the checks of load_scenario and make_station) and the station's
ports (drake_dmp.station.make_station)."""

import copy

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.geometry import Box
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import SharedPointerSystem

from drake_dmp import robots
from drake_dmp.grasp_outcome import OUTCOME_FIELDS
from drake_dmp.station import (ControlModelError, Scenario, TorqueNoiseConfig, grasp_object, load_scenario,
                               make_arm_control_plant, make_station, set_arm_positions)
from drake_dmp.systems import GraspOutcomeMonitor
from drake_dmp.systems._ports import NonFiniteInputError

SCENARIO = load_scenario("grasp_station")
#: The object's cylinder stands on this many 1 mm spheres on its bottom rim (models/scene/grasp_cylinder.sdf).
RIM_SPHERES = 4
URLS = list(dict.fromkeys([robots.IIWA_URL, robots.IIWA_GRIPPER_URL] + [
    d.add_model.file for d in SCENARIO.directives if d.add_model is not None]))


def _exact(scenario):
    """``scenario`` with an exact control model and no torque noise."""
    s = copy.deepcopy(scenario)
    s.arm.control_model.link_mass_error, s.arm.control_model.gripper_mass_known = 0.0, True
    s.arm.torque_noise.std = 0.0
    return s


@pytest.mark.parametrize("url", URLS)
def test_model_files_load_offline_by_package_url(url):
    assert len(URLS) == 5  # the arm (full and without its rigid gripper), the gripper, the pedestal, the object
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
    station = make_station(SCENARIO)
    plant, scene_graph = station.GetSubsystemByName("plant"), station.GetSubsystemByName("scene_graph")
    arm, gripper = (plant.GetModelInstanceByName(name) for name in ("iiwa", "wsg"))
    for i in range(8):
        assert plant.GetCollisionGeometriesForBody(plant.GetBodyByName(f"iiwa_link_{i}", arm))
    for name in (robots.IIWA_PALM_LINK, *robots.IIWA_FINGER_LINKS):
        assert plant.GetCollisionGeometriesForBody(plant.GetBodyByName(name, gripper))
    # Object: the cylinder and the rim spheres it stands on.
    object_body = plant.GetBodyByName("object", plant.GetModelInstanceByName(SCENARIO.grasp.object))
    assert len(plant.GetCollisionGeometriesForBody(object_body)) == 1 + RIM_SPHERES
    context = station.CreateDefaultContext()
    inspector = scene_graph.model_inspector()
    robot = [plant.get_body(b) for b in plant.GetBodyIndices(arm) + plant.GetBodyIndices(gripper)]
    geometries = [g for body in robot for g in plant.GetCollisionGeometriesForBody(body)]
    assert all(inspector.CollisionFiltered(a, b) for a in geometries for b in geometries if a != b)
    # The object is not filtered against the robot or the table; at the default poses (arm straight up,
    # the object standing with its rim spheres touching the table top) nothing penetrates.
    obj = plant.GetCollisionGeometriesForBody(object_body)
    table = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("table", plant.GetModelInstanceByName("table")))
    assert not any(inspector.CollisionFiltered(a, b) for a in obj for b in geometries + table)
    query = station.GetOutputPort("query_object").Eval(context)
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


def test_scenario_yaml_and_checks(tmp_path):
    """The scenario round-trips through YAML; load_scenario names an unknown key and its file; make_station checks
    the scenario before building (the object's and the table's sizes are the model files' now)."""
    scenario = copy.deepcopy(SCENARIO)
    scenario.arm.torque_noise = TorqueNoiseConfig(std=0.3, seed=5)
    text = yaml_dump_typed(scenario)
    back = yaml_load_typed(schema=Scenario, data=text)
    assert yaml_dump_typed(back) == text and back.arm.torque_noise == TorqueNoiseConfig(std=0.3, seed=5)
    np.testing.assert_allclose(grasp_object(SCENARIO).p_WO, [0.55, 0.0, 0.25])
    bad_file = tmp_path / "typo.yaml"
    bad_file.write_text("plant_config: {time_step: 0.001, contact_modle: point}\n")
    with pytest.raises(ValueError, match=r"typo.yaml.*contact_modle"):
        load_scenario(bad_file)

    def edited(edit):
        s = copy.deepcopy(SCENARIO)
        edit(s)
        return s

    bad = [(lambda s: setattr(s.plant_config, "contact_model", "hydro"), RuntimeError, "contact_model: 'hydro'"),
           (lambda s: setattr(s.arm.torque_noise, "std", -1.0), ValueError, "torque_noise.std"),
           (lambda s: setattr(s.arm.control_model, "link_mass_error", 1.5), ValueError, "link_mass_error"),
           (lambda s: setattr(s.grasp.outcome, "hold_time", 0.0), ValueError, "hold_time"),
           (lambda s: setattr(s, "gripper", None), ValueError, "a grasp needs a gripper"),
           (lambda s: s.model_drivers.pop("wsg"), ValueError, "needs a SchunkWsgDriver"),
           (lambda s: setattr(s.arm, "model_instance", "arm"), ValueError, "arm.model_instance")]
    for edit, kind, match in bad:
        with pytest.raises(kind, match=match):
            make_station(edited(edit))


def test_station_ports():
    station = make_station(SCENARIO)
    sizes = {"iiwa.feedforward_torque": 7, "wsg.position": 1, "wsg.force_limit": 1}
    for name, size in sizes.items():
        assert station.GetInputPort(name).size() == size, name
    sizes = {"iiwa.state_estimated": 14, "iiwa.state": 14, "iiwa.position_measured": 7, "iiwa.torque_external": 7,
             "iiwa.torque_commanded": 7, "outcome": len(OUTCOME_FIELDS), "object.state": 13, "wsg.state": 4,
             "wsg.state_measured": 2, "wsg.force_measured": 1, "contact_forces": 4}
    for name, size in sizes.items():
        assert station.GetOutputPort(name).size() == size, name
    # The observer reads the noisy measured torque; no impedance controller is inside: the arm's torque is the
    # caller's (iiwa.feedforward_torque), the driver adds gravity compensation.
    assert station.HasSubsystemNamed("iiwa.observer") and station.HasSubsystemNamed("iiwa.measured_torque")
    assert not station.HasSubsystemNamed("controller")
    assert not make_station(_exact(SCENARIO)).HasSubsystemNamed("iiwa.measured_torque")  # no noise, no adder


def test_monitor_rejects_a_non_finite_object_state():
    station = make_station(SCENARIO)
    monitor, plant = station.GetSubsystemByName("outcome_monitor"), station.GetSubsystemByName("plant")
    assert isinstance(monitor, GraspOutcomeMonitor) and monitor.get_gripper_command_input_port().size() == 1
    context = monitor.CreateDefaultContext()
    monitor.get_contact_results_input_port().FixValue(context, plant.get_contact_results_output_port()
                                                      .Allocate().get_value())
    monitor.get_gripper_command_input_port().FixValue(context, [0.1])
    state = np.zeros(13)
    state[0], state[6] = np.nan, 0.25
    monitor.get_object_state_input_port().FixValue(context, state)
    with pytest.raises(NonFiniteInputError, match="object_state"):
        monitor.EvalUniquePeriodicDiscreteUpdate(context)  # the periodic sample


def test_cpp_impedance_controller_is_the_python_law():
    """CppImpedanceController (Drake C++ systems) against VariableImpedanceController on random states,
    references and gains, including saturated torques: equal to round-off; with ``gravity_by_driver`` its
    actuation plus the driver's gravity compensation is the same torque."""
    from drake_dmp.systems.control import VariableImpedanceController
    from drake_dmp.systems.impedance import CppImpedanceController

    plant = robots.make_iiwa_control_plant()
    cpp, python = CppImpedanceController(plant), VariableImpedanceController(plant)
    by_driver = CppImpedanceController(plant, gravity_by_driver=True)
    contexts = cpp.CreateDefaultContext(), python.CreateDefaultContext()
    driver_context, plant_context = by_driver.CreateDefaultContext(), plant.CreateDefaultContext()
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
        for name, value in values.items():
            by_driver.GetInputPort(name).FixValue(driver_context, value)
        plant.SetPositionsAndVelocities(plant_context, values["state"])
        compensation = -plant.CalcGravityGeneralizedForces(plant_context)  # what the driver adds
        np.testing.assert_allclose(by_driver.GetOutputPort("actuation").Eval(driver_context) + compensation,
                                   python.GetOutputPort("actuation").Eval(contexts[1]), rtol=1e-12, atol=1e-9)
        saturated += int(np.any(np.abs(cpp.GetOutputPort("actuation_unclamped").Eval(contexts[0]))
                                > cpp.effort_limits))
    assert saturated > 5  # the clamp was exercised
    np.testing.assert_array_equal(cpp.effort_limits, python.effort_limits)


def test_station_diagram_outlives_its_parts_and_rejects_a_nan_reference():
    """The control plants live in the diagram (the observer's and the law's InverseDynamics only point to them):
    the Python objects can be dropped. A NaN reference through the C++ law and the driver is stopped by the plant."""
    import gc

    from pydrake.systems.analysis import Simulator
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_dmp.systems.impedance import CppImpedanceController

    scenario = _exact(SCENARIO)

    def build(q_desired):
        builder = DiagramBuilder()
        station = builder.AddNamedSystem("station", make_station(scenario))
        control_plant = make_arm_control_plant(scenario)
        SharedPointerSystem.AddToBuilder(builder, control_plant)
        law = builder.AddSystem(CppImpedanceController(control_plant, gravity_by_driver=True))
        builder.Connect(station.GetOutputPort("iiwa.state_estimated"), law.GetInputPort("state"))
        builder.Connect(law.GetOutputPort("actuation"), station.GetInputPort("iiwa.feedforward_torque"))
        for name, value in (("q_desired", q_desired), ("v_desired", np.zeros(7)),
                            ("stiffness", robots.IIWA_STIFFNESS_HIGH), ("damping", robots.IIWA_DAMPING_HIGH)):
            source = builder.AddSystem(ConstantVectorSource(np.array(value, dtype=float)))
            builder.Connect(source.get_output_port(), law.GetInputPort(name))
        grip = builder.AddSystem(ConstantVectorSource([0.1]))
        builder.Connect(grip.get_output_port(), station.GetInputPort("wsg.position"))
        return builder.Build()

    q0 = np.array(robots.IIWA_NOMINAL_POSITIONS)
    diagram = build(q0)
    gc.collect()  # the control plants' Python objects are gone
    simulator = Simulator(diagram)
    set_arm_positions(diagram.GetSubsystemByName("station"), simulator.get_mutable_context(), q=q0)
    simulator.AdvanceTo(0.02)
    station = diagram.GetSubsystemByName("station")
    tau = station.GetOutputPort("iiwa.torque_external").Eval(station.GetMyContextFromRoot(simulator.get_context()))
    assert np.all(np.isfinite(tau)) and np.linalg.norm(tau) < 1.0
    bad = q0.copy()
    bad[2] = np.nan
    with pytest.raises(RuntimeError, match="(?i)nan"):
        Simulator(build(bad)).AdvanceTo(0.002)
