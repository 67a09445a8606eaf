"""drake_dmp.station: scenarios as data, the station a scenario builds, its ports."""

import copy
import dataclasses
import typing

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import ModelDirective
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex

from drake_dmp import robots, station


@dataclasses.dataclass
class _Directives:
    directives: typing.List[ModelDirective] = dataclasses.field(default_factory=list)


@pytest.fixture(scope="module")
def scenario():
    return station.load_scenario("grasp_station")


def _exact(scenario):
    """The scenario with an exact control model and no torque noise."""
    s = copy.deepcopy(scenario)
    s.arm.control_model.link_mass_error, s.arm.control_model.gripper_mass_known = 0.0, True
    s.arm.torque_noise.std = 0.0
    return s


#: The bodies of the grasp station's plant in order (those the removed station builder assembled).
BODIES = ["world", *(f"iiwa_link_{i}" for i in range(8)), "iiwa_link_ee", "gripper_palm", "gripper_left_finger",
          "gripper_right_finger", "grasp_frame", "table", "object"]


def test_the_scenario_builds_the_grasp_stations_plant(scenario):
    """The model files of the scenario (arm without its rigid gripper, the pedestal, the cylinder with its rim
    spheres) make the plant the station builder used to assemble from its config: the same bodies in the same
    order, the arm and gripper of :func:`drake_dmp.robots.add_iiwa` / ``add_iiwa_gripper`` (inertias, poses at a
    random configuration), the 0.3 kg solid cylinder, the geometries, collision pairs and the finger coupler."""
    new = station.make_station(_exact(scenario))
    plant = new.GetSubsystemByName("plant")
    assert (plant.num_bodies(), plant.num_positions(), plant.num_velocities()) == (16, 16, 15)
    assert [plant.get_body(i).name() for i in map(BodyIndex, range(plant.num_bodies()))] == BODIES
    context = plant.CreateDefaultContext()
    # Arm straight up, fingers open 0.10 m, the object upright on the table.
    np.testing.assert_array_equal(plant.GetPositions(context), [0.0] * 7 + [-0.05, 0.05, 1, 0, 0, 0, 0.55, 0.0, 0.25])
    reference = MultibodyPlant(0.001)
    robots.add_iiwa_gripper(reference, arm_instance=robots.add_iiwa(reference, with_gripper=False))
    reference.Finalize()
    ref_context = reference.CreateDefaultContext()
    q = plant.GetPositions(context)
    q[:7] = np.random.default_rng(0).uniform(-1.0, 1.0, 7)
    plant.SetPositions(context, q)
    reference.SetPositions(ref_context, q[:9])
    for index in map(BodyIndex, range(reference.num_bodies())):
        b0, b1 = reference.get_body(index), plant.get_body(index)
        assert b0.name() == b1.name()
        np.testing.assert_allclose(plant.EvalBodyPoseInWorld(context, b1).GetAsMatrix4(),
                                   reference.EvalBodyPoseInWorld(ref_context, b0).GetAsMatrix4(), rtol=0, atol=1e-14)
        np.testing.assert_allclose(b1.CalcSpatialInertiaInBodyFrame(context).CopyToFullMatrix6(),
                                   b0.CalcSpatialInertiaInBodyFrame(ref_context).CopyToFullMatrix6(), rtol=0, atol=1e-14)
    np.testing.assert_array_equal(plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("object")).translation(),
                                  [0.55, 0.0, 0.25])
    m, r, h = 0.3, 0.03, 0.12  # a solid cylinder about its centre
    inertia = plant.GetBodyByName("object").CalcSpatialInertiaInBodyFrame(context)
    assert inertia.get_mass() == m and np.array_equal(inertia.get_com(), np.zeros(3))
    np.testing.assert_allclose(inertia.CalcRotationalInertia().CopyToFullMatrix3(),
                               np.diag([m * (3 * r * r + h * h) / 12, m * (3 * r * r + h * h) / 12, 0.5 * m * r * r]),
                               rtol=1e-15, atol=0)
    table = plant.GetBodyByName("table").CalcSpatialInertiaInBodyFrame(context)
    assert table.get_mass() == 20.0 and np.array_equal(table.CalcRotationalInertia().CopyToFullMatrix3(), np.eye(3))
    inspector = new.GetSubsystemByName("scene_graph").model_inspector()
    assert inspector.num_geometries() == 48
    assert len(inspector.GetCollisionCandidates()) == 123
    assert plant.num_constraints() == 1  # the finger coupler


def test_the_arm_file_is_the_arm_of_the_full_model():
    """models/iiwa14/iiwa14_arm.urdf: the links and joints of iiwa14.urdf without its rigid gripper."""
    full, arm = MultibodyPlant(0.0), MultibodyPlant(0.0)
    robots.add_iiwa(full, with_gripper=False)
    from pydrake.multibody.parsing import Parser

    parser = Parser(arm)
    robots.add_package_paths(parser)
    (instance,) = parser.AddModelsFromUrl("package://drake_dmp/iiwa14/iiwa14_arm.urdf")
    arm.WeldFrames(arm.world_frame(), arm.GetFrameByName("iiwa_link_0", instance))
    full.Finalize()
    arm.Finalize()
    assert [full.get_body(i).name() for i in map(BodyIndex, range(full.num_bodies()))] == \
        [arm.get_body(i).name() for i in map(BodyIndex, range(arm.num_bodies()))]
    np.testing.assert_array_equal(full.GetEffortUpperLimits(), arm.GetEffortUpperLimits())
    np.testing.assert_array_equal(full.GetPositionUpperLimits(), arm.GetPositionUpperLimits())
    c0, c1 = full.CreateDefaultContext(), arm.CreateDefaultContext()
    q = np.linspace(-0.5, 0.7, 7)
    full.SetPositions(c0, q)
    arm.SetPositions(c1, q)
    np.testing.assert_allclose(arm.CalcMassMatrix(c1), full.CalcMassMatrix(c0), rtol=0, atol=1e-14)


def test_an_edited_scenario_moves_the_object_and_adds_an_obstacle(scenario):
    """Moving the object 3 cm and adding a box are edits of the scenario's data; the plant has them."""
    s = copy.deepcopy(scenario)
    for directive in s.directives:
        if directive.add_model is not None and directive.add_model.name == "object":
            pose = directive.add_model.default_free_body_pose["object"]
            pose.translation = pose.translation + [0.03, 0.0, 0.0]
        if directive.add_weld is not None and directive.add_weld.child == "table::table":
            directive.add_weld.X_PC.translation = directive.add_weld.X_PC.translation + [0.03, 0.0, 0.0]
    s.directives += yaml_load_typed(schema=_Directives, data="""
directives:
- add_model: {name: box, file: package://drake_dmp/scene/obstacle_box.sdf}
- add_weld: {parent: world, child: box::box, X_PC: {translation: [0.45, 0.25, 0.05], rotation: !Rpy {deg: [0, 0, 30]}}}
""").directives
    diagram = station.make_station(s)
    plant = diagram.GetSubsystemByName("plant")
    context = plant.CreateDefaultContext()
    X_WO = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("object"))
    np.testing.assert_allclose(X_WO.translation(), [0.58, 0.0, 0.25], atol=1e-15)
    X_WB = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("box"))
    np.testing.assert_allclose(X_WB.translation(), [0.45, 0.25, 0.05], atol=1e-15)
    np.testing.assert_allclose(X_WB.rotation().ToRollPitchYaw().vector(), [0, 0, np.radians(30)], atol=1e-14)
    assert station.grasp_object(s).p_WO.tolist() == pytest.approx([0.58, 0.0, 0.25])
    # The box is in the SceneGraph and collides with the arm (it is not in the robot's filter).
    inspector = diagram.GetSubsystemByName("scene_graph").model_inspector()
    assert len(inspector.GetCollisionCandidates()) > 123


def test_the_station_ports_carry_drakes_names(scenario):
    diagram = station.make_station(scenario)
    inputs = {diagram.get_input_port(i).get_name() for i in range(diagram.num_input_ports())}
    outputs = {diagram.get_output_port(i).get_name() for i in range(diagram.num_output_ports())}
    assert inputs == {"iiwa.feedforward_torque", "wsg.position", "wsg.force_limit", "applied_spatial_force"}
    assert outputs >= {"iiwa.position_commanded", "iiwa.position_measured", "iiwa.velocity_estimated",
                       "iiwa.state_estimated", "iiwa.torque_commanded", "iiwa.torque_measured",
                       "iiwa.torque_external", "wsg.state_measured", "wsg.force_measured", "outcome",
                       "contact_forces", "object.state", "body_poses", "contact_results", "query_object"}
    arm = station.make_station(station.load_scenario("iiwa"))
    assert {arm.get_input_port(i).get_name() for i in range(arm.num_input_ports())} == {
        "iiwa.feedforward_torque", "applied_spatial_force"}


def test_the_driver_compensates_gravity_with_the_arms_model(scenario):
    """The driver adds the gravity compensation of the arm's model to the commanded torque: with zero
    torque an exact model holds the arm nearly still (the model lumps the gripper, whose fingers are
    open in the plant: measured 2.6 mrad of drift in 0.5 s, 3.0e-3 N m seen by the observer), the
    scenario's inexact model (link masses off by up to 10 %, the gripper's mass unknown) lets it sag
    (measured 0.13 rad, 0.61 N m)."""
    from pydrake.systems.analysis import Simulator

    q0 = np.array(robots.IIWA_NOMINAL_POSITIONS)
    drift, seen = {}, {}
    for name, s in (("exact", _exact(scenario)), ("inexact", scenario)):
        diagram = station.make_station(s)
        simulator = Simulator(diagram)
        context = simulator.get_mutable_context()
        station.set_arm_positions(diagram, context, q=q0)
        diagram.GetInputPort("iiwa.feedforward_torque").FixValue(context, np.zeros(7))
        diagram.GetInputPort("wsg.position").FixValue(context, [0.1])
        simulator.AdvanceTo(0.5)
        drift[name] = float(np.abs(diagram.GetOutputPort("iiwa.position_measured").Eval(context) - q0).max())
        seen[name] = float(np.abs(diagram.GetOutputPort("iiwa.torque_external").Eval(context)).max())
    assert drift["exact"] < 4e-3 and seen["exact"] < 5e-3, (drift, seen)
    assert drift["inexact"] > 0.08 and seen["inexact"] > 0.4, (drift, seen)


def test_scenario_errors_name_the_problem(tmp_path, scenario):
    with pytest.raises(FileNotFoundError, match="no scenario 'nope'"):
        station.load_scenario("nope")
    bad = tmp_path / "bad.yaml"
    bad.write_text("directives: []\nplant_config: {time_step: 0.001}\narm: {model_instanse: iiwa}\n")
    with pytest.raises(ValueError, match=r"bad.yaml.*model_instanse"):
        station.load_scenario(bad)
    s = copy.deepcopy(scenario)
    s.gripper = None
    with pytest.raises(ValueError, match="a grasp needs a gripper"):
        station.make_station(s)
    s = copy.deepcopy(scenario)
    s.arm.torque_noise.std = -1.0
    with pytest.raises(ValueError, match="torque_noise.std must be >= 0"):
        station.make_station(s)
    with pytest.raises(TypeError, match="scenario must be a Scenario"):
        station.make_station({"directives": []})


def test_the_shipped_scenario_places_the_object_on_the_pedestal(scenario):
    obj = station.grasp_object(scenario)
    assert obj.p_WO.tolist() == [0.55, 0.0, 0.25] and (obj.radius, obj.height, obj.mass) == (0.03, 0.12, 0.3)
    diagram = station.make_station(scenario)
    plant = diagram.GetSubsystemByName("plant")
    X_WT = plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), plant.GetBodyByName("table"))
    assert X_WT.IsExactlyEqualTo(RigidTransform([0.55, 0.0, 0.19]))  # the object's bottom on the top face
