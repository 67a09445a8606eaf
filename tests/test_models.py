"""Tests of the robot models (models/) and their loader drake_dmp.robots.

Reference numbers come from /work/shared/ROBOT_FACTS.md (iiwa table, HOAP-3 DH table) and
are recomputed by hand here, not read back from the model files.
"""

from __future__ import annotations

import itertools
import re

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from drake_dmp import robots

TIME_STEPS = [0.0, 0.001]
MIRROR = np.array([1.0, -1.0, 1.0])

# ROBOT_FACTS.md, iiwa 14: (limit, velocity, effort) per joint; masses of link_0..link_7.
IIWA_TABLE = [
    (2.96705972839, 1.48353, 320.0),
    (2.09439510239, 1.48353, 320.0),
    (2.96705972839, 1.74533, 176.0),
    (2.09439510239, 1.30900, 176.0),
    (2.96705972839, 2.26893, 110.0),
    (2.09439510239, 2.35619, 40.0),
    (3.05432619099, 2.35619, 40.0),
]
IIWA_LINK_MASSES = [5.0, 5.76, 6.35, 3.5, 3.5, 3.5, 1.8, 1.2]
# Joint offsets along the arm at q = 0 (all vertical): link_0 -> joint 2 (shoulder),
# joint 2 -> joint 4 (elbow), joint 4 -> joint 6 (wrist), joint 6 -> flange.
IIWA_SHOULDER = 0.1575 + 0.2025  # 0.36
IIWA_UPPER = 0.2045 + 0.2155  # 0.42
IIWA_LOWER = 0.1845 + 0.2155  # 0.40
IIWA_WRIST = 0.081 + 0.045  # 0.126
IIWA_FLANGE_HEIGHT = IIWA_SHOULDER + IIWA_UPPER + IIWA_LOWER + IIWA_WRIST  # 1.306

HOAP3_ARM_MASSES = [0.210, 0.234, 0.1965, 0.216]
L1, L2, L3 = 0.111, 0.111, 0.171


# ------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------


def make_plant(add, *, time_step=0.0, **kwargs):
    plant = MultibodyPlant(time_step)
    instance = add(plant, **kwargs)
    plant.Finalize()
    return plant, instance, plant.CreateDefaultContext()


def set_joints(plant, context, instance, names, values):
    """Sets single-dof joints ``names`` of ``instance`` to ``values``."""
    q = plant.GetPositions(context)
    for name, value in zip(names, values):
        q[plant.GetJointByName(name, instance).position_start()] = value
    plant.SetPositions(context, q)


def point_in(plant, context, frame_name, instance, expressed_in):
    return plant.CalcPointsPositions(
        context, plant.GetFrameByName(frame_name, instance), np.zeros(3), expressed_in
    ).ravel()


def random_arm_angles(rng, n, side="right"):
    limits = robots.hoap3_arm_limits(side)
    return rng.uniform(limits[:, 0], limits[:, 1], size=(n, 4))


def instance_joints(plant, instance):
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(instance)]
    return [joint for joint in joints if joint.num_velocities() > 0]


def actuated_joint_names(plant, instance):
    return [
        plant.get_joint_actuator(a).joint().name() for a in plant.GetJointActuatorIndices(instance)
    ]


def all_pairs_filtered(plant, scene_graph, instance):
    """True if every pair of collision geometries of ``instance`` is filtered; also returns the
    number of pairs checked."""
    inspector = scene_graph.model_inspector()
    ids = [
        g
        for b in plant.GetBodyIndices(instance)
        for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))
    ]
    pairs = list(itertools.combinations(ids, 2))
    return all(inspector.CollisionFiltered(a, b) for a, b in pairs), len(pairs)


# ------------------------------------------------------------------------------------------
# files and packages
# ------------------------------------------------------------------------------------------


def test_models_dir_holds_package_xml_named_drake_dmp():
    models = robots.models_dir()
    text = (models / "package.xml").read_text()
    assert re.search(r'<package\s+format="2"', text)
    assert re.search(r"<name>\s*drake_dmp\s*</name>", text)
    assert (models / "iiwa14" / "iiwa14.urdf").is_file()
    assert (models / "hoap3" / "hoap3.urdf").is_file()


# Drake's remote model package, downloaded at run time (fails offline). Spelled in two parts so
# that a repository-wide search for references to it finds only real ones.
REMOTE_MODELS_PACKAGE = "drake" + "_models"


def test_no_model_file_references_the_remote_models_package_or_meshes():
    files = [p for p in robots.models_dir().rglob("*") if p.is_file() and p.suffix != ".pyc"]
    assert len(files) >= 4
    for path in files:
        text = path.read_text()
        assert REMOTE_MODELS_PACKAGE not in text, path
        assert "<mesh" not in text, path  # primitive geometry only


@pytest.mark.parametrize("url, num_positions", [(robots.IIWA_URL, 7 + 7), (robots.HOAP3_URL, 11)])
def test_package_urls_resolve(url, num_positions):
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    robots.add_package_paths(parser)
    robots.add_package_paths(parser)  # idempotent
    parser.AddModelsFromUrl(url)
    plant.Finalize()
    # iiwa from the raw URL is not welded: 7 joints + 7 floating-base positions.
    assert plant.num_positions() == num_positions


# ------------------------------------------------------------------------------------------
# iiwa
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("time_step", TIME_STEPS)
def test_iiwa_parses_with_seven_actuated_joints(time_step):
    plant, instance, _ = make_plant(robots.add_iiwa, time_step=time_step)
    assert plant.num_positions() == robots.IIWA_NUM_JOINTS == 7
    assert plant.num_velocities() == 7
    assert plant.num_actuators() == 7
    assert [j.name() for j in instance_joints(plant, instance)] == list(robots.IIWA_JOINTS)
    assert actuated_joint_names(plant, instance) == list(robots.IIWA_JOINTS)
    links = [f"iiwa_link_{i}" for i in range(8)]
    for name in (robots.IIWA_EE_FRAME, robots.IIWA_GRASP_FRAME, *links):
        assert plant.HasFrameNamed(name, instance)


def test_iiwa_joint_limits_velocities_efforts_damping_match_table():
    plant, instance, _ = make_plant(robots.add_iiwa)
    for name, (limit, velocity, effort) in zip(robots.IIWA_JOINTS, IIWA_TABLE):
        joint = plant.GetJointByName(name, instance)
        assert joint.type_name() == "revolute"
        np.testing.assert_array_equal(joint.position_lower_limits(), [-limit])
        np.testing.assert_array_equal(joint.position_upper_limits(), [limit])
        np.testing.assert_array_equal(joint.velocity_lower_limits(), [-velocity])
        np.testing.assert_array_equal(joint.velocity_upper_limits(), [velocity])
        np.testing.assert_array_equal(joint.revolute_axis(), [0, 0, 1])
        assert joint.default_damping() == 0.5
    for index in plant.GetJointActuatorIndices(instance):
        actuator = plant.get_joint_actuator(index)
        effort = IIWA_TABLE[robots.IIWA_JOINTS.index(actuator.joint().name())][2]
        assert actuator.effort_limit() == effort


def test_iiwa_masses():
    plant, instance, _ = make_plant(robots.add_iiwa)
    link_masses = [plant.GetBodyByName(f"iiwa_link_{i}", instance).default_mass() for i in range(8)]
    np.testing.assert_allclose(link_masses, IIWA_LINK_MASSES, rtol=0, atol=1e-12)
    # The 30.61 kg of the data sheet are the 8 iiwa links only; the gripper adds 0.14 kg.
    assert sum(link_masses) == pytest.approx(30.61, abs=1e-12)
    gripper = sum(
        plant.GetBodyByName(n, instance).default_mass() for n in robots.IIWA_GRIPPER_LINKS
    )
    assert gripper == pytest.approx(0.14, abs=1e-12)
    total = sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(instance))
    assert total == pytest.approx(30.75, abs=1e-12)


def test_iiwa_link2_inertia_matches_table():
    plant, instance, _ = make_plant(robots.add_iiwa)
    inertia = plant.GetBodyByName("iiwa_link_2", instance).default_spatial_inertia()
    np.testing.assert_allclose(inertia.get_com(), [0.0003, 0.059, 0.042], atol=1e-15)
    I_BBcm = inertia.Shift(inertia.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
    np.testing.assert_allclose(I_BBcm, np.diag([0.0305, 0.0304, 0.011]), atol=1e-12)


@pytest.mark.parametrize("time_step", TIME_STEPS)
def test_iiwa_home_flange_height(time_step):
    plant, instance, context = make_plant(robots.add_iiwa, time_step=time_step)
    base = plant.GetFrameByName(robots.IIWA_BASE_FRAME, instance)
    p = point_in(plant, context, robots.IIWA_EE_FRAME, instance, base)
    assert IIWA_FLANGE_HEIGHT == pytest.approx(1.306, abs=1e-15)
    np.testing.assert_allclose(p, [0, 0, 1.306], rtol=0, atol=1e-9)
    # Tool axis (+x of iiwa_link_ee) points straight up at q = 0.
    ee = plant.GetFrameByName(robots.IIWA_EE_FRAME, instance)
    R = plant.CalcRelativeRotationMatrix(context, base, ee)
    np.testing.assert_allclose(R.col(0), [0, 0, 1], atol=1e-12)
    # The grasp frame is 0.10 m beyond the flange along the tool axis.
    p_grasp = point_in(plant, context, robots.IIWA_GRASP_FRAME, instance, base)
    np.testing.assert_allclose(p_grasp, [0, 0, 1.406], rtol=0, atol=1e-9)


# Hand-derived from the joint table: at q = 0 joints 2, 4, 6 rotate about +y, -y, +y of
# link_0 (joint 2: rpy (pi/2, 0, pi) maps z to +y; joint 3 frame is aligned with link_0; joint
# 4: rpy (pi/2, 0, 0) maps z to -y), joints 1, 3, 5, 7 about +z. Rotating the part above the
# shoulder (height 0.36) by +pi/2 about +y lays it along +x; rotating the part above the
# elbow (height 0.78) by +pi/2 about -y lays it along -x.
IIWA_CASES = [
    ({1: np.pi / 2}, [IIWA_FLANGE_HEIGHT - IIWA_SHOULDER, 0.0, IIWA_SHOULDER]),  # (0.946, 0, 0.36)
    ({0: np.pi / 2, 1: np.pi / 2}, [0.0, IIWA_FLANGE_HEIGHT - IIWA_SHOULDER, IIWA_SHOULDER]),
    # (-0.526, 0, 0.78)
    ({3: np.pi / 2}, [-(IIWA_LOWER + IIWA_WRIST), 0.0, IIWA_SHOULDER + IIWA_UPPER]),
    # Upper arm along +x (q2); +pi/2 about -y (q4) then turns the forearm from +x to +z.
    ({1: np.pi / 2, 3: np.pi / 2}, [IIWA_UPPER, 0.0, IIWA_SHOULDER + IIWA_LOWER + IIWA_WRIST]),
    # ... and -pi/2 turns it from +x to -z.
    ({1: np.pi / 2, 3: -np.pi / 2}, [IIWA_UPPER, 0.0, IIWA_SHOULDER - IIWA_LOWER - IIWA_WRIST]),
    ({2: 1.0, 4: -0.7, 6: 2.5}, [0.0, 0.0, IIWA_FLANGE_HEIGHT]),  # twists only
]


@pytest.mark.parametrize("q_nonzero, expected", IIWA_CASES)
def test_iiwa_forward_kinematics_hand_computed(q_nonzero, expected):
    X_WBase = RigidTransform(RollPitchYaw(0.1, -0.2, 0.3), [0.5, -0.4, 0.2])
    plant, instance, context = make_plant(robots.add_iiwa, X_WBase=X_WBase)
    q = np.zeros(7)
    for index, value in q_nonzero.items():
        q[index] = value
    plant.SetPositions(context, instance, q)
    p_WE = point_in(plant, context, robots.IIWA_EE_FRAME, instance, plant.world_frame())
    np.testing.assert_allclose(p_WE, X_WBase @ np.array(expected), rtol=0, atol=1e-9)


def test_iiwa_without_gripper_and_floating():
    plant, instance, _ = make_plant(robots.add_iiwa, with_gripper=False)
    assert not plant.HasFrameNamed(robots.IIWA_GRASP_FRAME, instance)
    assert not any(plant.HasBodyNamed(n, instance) for n in robots.IIWA_GRIPPER_LINKS)
    assert plant.HasFrameNamed(robots.IIWA_EE_FRAME, instance)
    total = sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(instance))
    assert total == pytest.approx(30.61, abs=1e-12)
    assert plant.num_actuators() == 7

    plant, instance, _ = make_plant(robots.add_iiwa, weld_to_world=False)
    assert plant.num_positions() == 7 + 7 and plant.num_velocities() == 7 + 6


def test_iiwa_bad_arguments():
    plant = MultibodyPlant(0.0)
    with pytest.raises(ValueError, match="X_WBase"):
        robots.add_iiwa(plant, weld_to_world=False, X_WBase=RigidTransform())
    with pytest.raises(ValueError, match="X_WBase must be a RigidTransform"):
        robots.add_iiwa(plant, X_WBase=np.eye(4))
    plant.Finalize()
    with pytest.raises(ValueError, match="finalized"):
        robots.add_iiwa(plant)


def test_iiwa_geometry_and_self_collisions_filtered():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
    instance = robots.add_iiwa(plant)
    plant.Finalize()
    for i in range(8):
        body = plant.GetBodyByName(f"iiwa_link_{i}", instance)
        assert len(plant.GetCollisionGeometriesForBody(body)) >= 1
        assert len(plant.GetVisualGeometriesForBody(body)) >= 1
    for name in ("gripper_palm", "gripper_left_finger", "gripper_right_finger"):
        body = plant.GetBodyByName(name, instance)
        assert len(plant.GetCollisionGeometriesForBody(body)) == 1
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    filtered, num_pairs = all_pairs_filtered(plant, scene_graph, instance)
    assert filtered and num_pairs > 100
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    assert query.ComputePointPairPenetration() == []


# ------------------------------------------------------------------------------------------
# HOAP-3
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("time_step", TIME_STEPS)
def test_hoap3_structure(time_step):
    plant, instance, _ = make_plant(robots.add_hoap3, time_step=time_step)
    names = robots.HOAP3_BASE_JOINTS + robots.HOAP3_RIGHT_ARM_JOINTS + robots.HOAP3_LEFT_ARM_JOINTS
    assert plant.num_positions() == plant.num_velocities() == plant.num_actuators() == 11
    assert sorted(j.name() for j in instance_joints(plant, instance)) == sorted(names)
    assert [plant.GetJointByName(n, instance).type_name() for n in robots.HOAP3_BASE_JOINTS] == [
        "prismatic", "prismatic", "revolute"]
    assert sorted(actuated_joint_names(plant, instance)) == sorted(names)
    for frame in (robots.HOAP3_CHEST_FRAME, robots.HOAP3_BASE_FRAME, robots.HOAP3_RIGHT_HAND_FRAME,
                  robots.HOAP3_LEFT_HAND_FRAME):
        assert plant.HasFrameNamed(frame, instance)


def test_hoap3_limits_efforts_masses():
    plant, instance, _ = make_plant(robots.add_hoap3)
    table_deg = [(-91, 151), (-96, 1), (-91, 91), (-115, 1)]
    np.testing.assert_allclose(robots.HOAP3_ARM_LIMITS, np.deg2rad(table_deg), rtol=0, atol=1e-15)
    np.testing.assert_allclose(
        robots.HOAP3_LEFT_ARM_LIMITS, -np.deg2rad(table_deg)[:, ::-1], rtol=0, atol=1e-15
    )
    for side in ("right", "left"):
        limits = robots.hoap3_arm_limits(side)
        for name, (lower, upper) in zip(robots.hoap3_arm_joints(side), limits):
            joint = plant.GetJointByName(name, instance)
            assert joint.position_lower_limits()[0] == pytest.approx(lower, abs=1e-15)
            assert joint.position_upper_limits()[0] == pytest.approx(upper, abs=1e-15)
            assert plant.GetJointActuatorByName(f"{name}_motor", instance).effort_limit() == 3.0
    for prefix in ("r", "l"):
        links = ["shoulder_pitch_link", "shoulder_roll_link", "upper_arm_link", "forearm_link"]
        masses = [plant.GetBodyByName(f"{prefix}_{n}", instance).default_mass() for n in links]
        np.testing.assert_allclose(masses, HOAP3_ARM_MASSES, atol=1e-15)
    total = sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(instance))
    assert total == pytest.approx(8.0, abs=1e-12)
    chest_and_waist = sum(
        plant.GetBodyByName(n, instance).default_mass() for n in ("chest", "base")
    )
    assert chest_and_waist > 0.75 * total  # most of the mass is in the torso


@pytest.mark.parametrize(
    "theta_deg, expected",
    [
        # Straight forward, horizontal: shoulder (0, -L1, 0) plus (L2 + L3) along +x.
        ((0, 0, 0, 0), (L2 + L3, -L1, 0)),
        # Elbow -90 deg: forearm vertical, up.
        ((0, 0, 0, -90), (L2, -L1, L3)),
        # Pitch +90 deg: the straight arm hangs down.
        ((90, 0, 0, 0), (0, -L1, -(L2 + L3))),
        # Pitch -90 deg: the straight arm points up.
        ((-90, 0, 0, 0), (0, -L1, L2 + L3)),
        # Roll -90 deg: the straight arm points to the right side.
        ((0, -90, 0, 0), (0, -L1 - L2 - L3, 0)),
        # Torsion +90 deg about +x_C turns the raised forearm (+z) to -y.
        ((0, 0, 90, -90), (L2, -L1 - L3, 0)),
        # Pitch +90 (arm down), elbow -90: forearm horizontal, forward.
        ((90, 0, 0, -90), (L3, -L1, -L2)),
        # Elbow -60 deg: forearm raised 60 deg above horizontal.
        ((0, 0, 0, -60), (L2 + L3 * np.cos(np.pi / 3), -L1, L3 * np.sin(np.pi / 3))),
    ],
)
def test_hoap3_fk_hand_computed(theta_deg, expected):
    theta = np.deg2rad(theta_deg)
    np.testing.assert_allclose(robots.hoap3_arm_fk(theta), expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(
        robots.hoap3_arm_fk(-theta, side="left"), MIRROR * np.array(expected), rtol=0, atol=1e-15
    )


def test_hoap3_fk_batch_shapes_and_errors():
    rng = np.random.default_rng(1)
    theta = random_arm_angles(rng, 6).reshape(2, 3, 4)
    p = robots.hoap3_arm_fk(theta)
    J = robots.hoap3_arm_jacobian(theta)
    assert p.shape == (2, 3, 3) and J.shape == (2, 3, 3, 4)
    for idx in itertools.product(range(2), range(3)):
        np.testing.assert_array_equal(p[idx], robots.hoap3_arm_fk(theta[idx]))
        np.testing.assert_array_equal(J[idx], robots.hoap3_arm_jacobian(theta[idx]))
    assert robots.hoap3_arm_fk([0, 0, 0, 0]).shape == (3,)
    for bad in (np.zeros(3), np.zeros((5, 3)), 0.0):
        with pytest.raises(ValueError, match=r"theta must have shape \(\.\.\., 4\)"):
            robots.hoap3_arm_fk(bad)
        with pytest.raises(ValueError, match=r"theta must have shape \(\.\.\., 4\)"):
            robots.hoap3_arm_jacobian(bad)
    with pytest.raises(ValueError, match="finite"):
        robots.hoap3_arm_fk([0, np.nan, 0, 0])
    with pytest.raises(ValueError, match="side"):
        robots.hoap3_arm_fk(np.zeros(4), side="up")


@pytest.mark.parametrize("side", ["right", "left"])
def test_hoap3_jacobian_matches_finite_differences(side):
    rng = np.random.default_rng(2)
    theta = random_arm_angles(rng, 20, side)
    J = robots.hoap3_arm_jacobian(theta, side=side)
    h = 1e-6
    for i in range(4):
        step = np.zeros(4)
        step[i] = h
        forward = robots.hoap3_arm_fk(theta + step, side=side)
        backward = robots.hoap3_arm_fk(theta - step, side=side)
        column = (forward - backward) / (2 * h)
        # Central differences: truncation ~ h^2 |p'''| / 6 ~ 1e-13, round-off ~ 1e-16 / h.
        np.testing.assert_allclose(J[..., i], column, rtol=0, atol=1e-9)


def test_hoap3_left_arm_mirrors_right_arm():
    rng = np.random.default_rng(3)
    theta = random_arm_angles(rng, 50)
    np.testing.assert_allclose(
        robots.hoap3_arm_fk(-theta, side="left"), MIRROR * robots.hoap3_arm_fk(theta), atol=1e-15
    )
    np.testing.assert_allclose(
        robots.hoap3_arm_jacobian(-theta, side="left"),
        -MIRROR[:, None] * robots.hoap3_arm_jacobian(theta),
        atol=1e-15,
    )
    # Negated right limits are exactly the left limits.
    right, left = robots.HOAP3_ARM_LIMITS, robots.HOAP3_LEFT_ARM_LIMITS
    assert np.all((theta >= right[:, 0]) & (theta <= right[:, 1]))
    assert np.all((-theta >= left[:, 0]) & (-theta <= left[:, 1]))


@pytest.mark.parametrize("time_step", TIME_STEPS)
def test_hoap3_drake_model_matches_numpy_fk(time_step):
    rng = np.random.default_rng(4)
    plant, instance, context = make_plant(robots.add_hoap3, time_step=time_step)
    chest = plant.GetFrameByName(robots.HOAP3_CHEST_FRAME, instance)
    right = random_arm_angles(rng, 20, "right")
    left = random_arm_angles(rng, 20, "left")
    for k in range(20):
        # The base pose must not matter for positions expressed in CHEST.
        base = rng.uniform([-1, -1, -np.pi], [1, 1, np.pi])
        set_joints(plant, context, instance, robots.HOAP3_BASE_JOINTS, base)
        set_joints(plant, context, instance, robots.HOAP3_RIGHT_ARM_JOINTS, right[k])
        set_joints(plant, context, instance, robots.HOAP3_LEFT_ARM_JOINTS, left[k])
        np.testing.assert_allclose(
            point_in(plant, context, robots.HOAP3_RIGHT_HAND_FRAME, instance, chest),
            robots.hoap3_arm_fk(right[k]), rtol=0, atol=1e-9)
        np.testing.assert_allclose(
            point_in(plant, context, robots.HOAP3_LEFT_HAND_FRAME, instance, chest),
            robots.hoap3_arm_fk(left[k], side="left"), rtol=0, atol=1e-9)
    # Mirror in the Drake model itself: left arm at -theta is the right arm reflected.
    set_joints(plant, context, instance, robots.HOAP3_RIGHT_ARM_JOINTS, right[0])
    set_joints(plant, context, instance, robots.HOAP3_LEFT_ARM_JOINTS, -right[0])
    np.testing.assert_allclose(
        point_in(plant, context, robots.HOAP3_LEFT_HAND_FRAME, instance, chest),
        MIRROR * point_in(plant, context, robots.HOAP3_RIGHT_HAND_FRAME, instance, chest),
        rtol=0,
        atol=1e-12,
    )


@pytest.mark.parametrize("side", ["right", "left"])
def test_hoap3_arm_plant_matches_numpy_fk_and_jacobian(side):
    plant = robots.make_hoap3_arm_plant(side=side, time_step=0.001)
    assert plant.num_positions() == plant.num_actuators() == 4
    instance = plant.GetModelInstanceByName("hoap3")
    joint_names = [j.name() for j in instance_joints(plant, instance)]
    assert joint_names == list(robots.hoap3_arm_joints(side))
    hand_name = robots.HOAP3_RIGHT_HAND_FRAME if side == "right" else robots.HOAP3_LEFT_HAND_FRAME
    hand = plant.GetFrameByName(hand_name)
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(5)
    for theta in random_arm_angles(rng, 10, side):
        plant.SetPositions(context, theta)
        np.testing.assert_allclose(
            point_in(plant, context, hand_name, instance, plant.world_frame()),
            robots.hoap3_arm_fk(theta, side=side), rtol=0, atol=1e-9)
        world = plant.world_frame()
        J = plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kQDot, hand, np.zeros(3), world, world
        )
        J_numpy = robots.hoap3_arm_jacobian(theta, side=side)
        np.testing.assert_allclose(J, J_numpy, rtol=0, atol=1e-9)


def test_hoap3_base_joints_move_chest():
    plant, instance, context = make_plant(robots.add_hoap3)
    chest = plant.GetFrameByName(robots.HOAP3_CHEST_FRAME, instance)
    X_WC = plant.CalcRelativeTransform(context, plant.world_frame(), chest)
    np.testing.assert_allclose(X_WC.translation(), [0.035, 0, 0.30 + 0.125], atol=1e-15)
    assert X_WC.rotation().IsExactlyIdentity()
    x, y, yaw = 0.2, -0.1, np.pi / 2
    set_joints(plant, context, instance, robots.HOAP3_BASE_JOINTS, [x, y, yaw])
    X_WC = plant.CalcRelativeTransform(context, plant.world_frame(), chest)
    # The chest is 0.035 m ahead of the waist; after a quarter turn "ahead" is +y.
    np.testing.assert_allclose(X_WC.translation(), [x, y + 0.035, 0.425], atol=1e-12)
    R_WC = RotationMatrix.MakeZRotation(yaw).matrix()
    np.testing.assert_allclose(X_WC.rotation().matrix(), R_WC, rtol=0, atol=1e-15)
    waist = plant.GetFrameByName(robots.HOAP3_BASE_FRAME, instance)
    X_WWaist = plant.CalcRelativeTransform(context, plant.world_frame(), waist)
    np.testing.assert_allclose(X_WWaist.translation(), [x, y, 0.30], rtol=0, atol=1e-15)
    # The hand follows: at zero arm angles it is L2 + L3 ahead of the shoulder.
    p_WH = point_in(plant, context, robots.HOAP3_RIGHT_HAND_FRAME, instance, plant.world_frame())
    np.testing.assert_allclose(p_WH, X_WC @ np.array([L2 + L3, -L1, 0]), atol=1e-12)


def test_hoap3_chest_and_point_in_world_match_the_plant():
    """robots.hoap3_chest_and_point_in_world (numpy, from the base joints) agrees with the plant's
    chest pose and the right hand (hoap3_arm_fk in the CHEST frame) for several base poses."""
    plant, instance, context = make_plant(robots.add_hoap3)
    chest = plant.GetFrameByName(robots.HOAP3_CHEST_FRAME, instance)
    rng = np.random.default_rng(4)
    base = np.column_stack([rng.uniform(-0.5, 0.5, 5), rng.uniform(-0.5, 0.5, 5), rng.uniform(-np.pi, np.pi, 5)])
    theta = random_arm_angles(rng, 5)
    p_C = robots.hoap3_arm_fk(theta, side="right")
    chest_W, hand_W = robots.hoap3_chest_and_point_in_world(np.column_stack([base, theta]), p_C)
    for i in range(5):
        set_joints(plant, context, instance, robots.HOAP3_BASE_JOINTS, base[i])
        set_joints(plant, context, instance, robots.HOAP3_RIGHT_ARM_JOINTS, theta[i])
        np.testing.assert_allclose(chest_W[i], chest.CalcPoseInWorld(context).translation(), atol=1e-12)
        p_WH = point_in(plant, context, robots.HOAP3_RIGHT_HAND_FRAME, instance, plant.world_frame())
        np.testing.assert_allclose(hand_W[i], np.ravel(p_WH), atol=1e-12)
    with pytest.raises(ValueError, match="q_base must be"):
        robots.hoap3_chest_and_point_in_world(base[:, :2], p_C)


def test_hoap3_two_instances_and_bad_arguments():
    plant = MultibodyPlant(0.0)
    a = robots.add_hoap3(plant)
    b = robots.add_hoap3(plant, name="hoap3_b")
    plant.Finalize()
    assert plant.GetModelInstanceName(a) == "hoap3" and plant.GetModelInstanceName(b) == "hoap3_b"
    assert plant.num_positions() == 22
    with pytest.raises(ValueError, match="finalized"):
        robots.add_hoap3(plant, name="c")
    with pytest.raises(ValueError, match="name"):
        robots.add_hoap3(MultibodyPlant(0.0), name="")
    with pytest.raises(ValueError, match="side"):
        robots.make_hoap3_arm_plant(side="middle")
    with pytest.raises(ValueError, match="time_step"):
        robots.make_hoap3_arm_plant(time_step=-1.0)


def test_hoap3_geometry_and_self_collisions_filtered():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
    instance = robots.add_hoap3(plant)
    plant.Finalize()
    links = ("chest", "r_upper_arm_link", "r_forearm_link", "l_upper_arm_link", "l_forearm_link")
    for name in links:
        assert len(plant.GetCollisionGeometriesForBody(plant.GetBodyByName(name, instance))) >= 1
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    filtered, num_pairs = all_pairs_filtered(plant, scene_graph, instance)
    assert filtered and num_pairs > 50
    # Arm down, upper arm turned inwards, elbow bent: the right forearm passes through the
    # torso (the hand is inside the chest's collision box) ...
    theta = np.deg2rad([90, 0, -90, -90])
    p_CH = robots.hoap3_arm_fk(theta)
    np.testing.assert_allclose(p_CH, [0, 0.06, -0.111], atol=1e-15)
    inspector = scene_graph.model_inspector()
    (torso,) = [
        g
        for g in plant.GetCollisionGeometriesForBody(plant.GetBodyByName("chest", instance))
        if inspector.GetShape(g).__class__.__name__ == "Box"
    ]
    box = inspector.GetShape(torso)
    p_BoxH = inspector.GetPoseInFrame(torso).inverse() @ p_CH
    assert np.all(np.abs(p_BoxH) < 0.5 * np.array([box.width(), box.depth(), box.height()]))
    # ... yet the filter reports no contact.
    plant_context = plant.GetMyMutableContextFromRoot(context)
    set_joints(plant, plant_context, instance, robots.HOAP3_RIGHT_ARM_JOINTS, theta)
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    assert query.ComputePointPairPenetration() == []


# ------------------------------------------------------------------------------------------
# Gravity compensation holds the arms still in a 1 ms discrete simulation
# ------------------------------------------------------------------------------------------


class GravityCompensation(LeafSystem):
    """u = B^T (-tau_g(q)); exact because every velocity is actuated with a unit 0/1 actuation
    matrix B (B B^T = I), so B u = -tau_g."""

    def __init__(self, plant):
        super().__init__()
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._B = plant.MakeActuationMatrix()
        assert np.array_equal(self._B @ self._B.T, np.eye(plant.num_velocities()))
        nx = plant.num_multibody_states()
        self.DeclareVectorInputPort("state", nx)
        self.DeclareVectorOutputPort("actuation", plant.num_actuators(), self._calc)

    def _calc(self, context, output: BasicVector):
        self._plant.SetPositionsAndVelocities(self._context, self.get_input_port().Eval(context))
        tau_g = self._plant.CalcGravityGeneralizedForces(self._context)
        output.SetFromVector(self._B.T @ (-tau_g))


def simulate_drift(add, q0_by_joint, *, compensate, duration=1.0):
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(0.001))
    instance = add(plant)
    plant.Finalize()
    if compensate:
        controller = builder.AddSystem(GravityCompensation(plant))
        builder.Connect(plant.get_state_output_port(), controller.get_input_port())
        builder.Connect(controller.get_output_port(), plant.get_actuation_input_port())
    else:
        builder.ExportInput(plant.get_actuation_input_port(), "u")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    set_joints(plant, plant_context, instance, list(q0_by_joint), list(q0_by_joint.values()))
    if not compensate:
        diagram.get_input_port().FixValue(context, np.zeros(plant.num_actuators()))
    q0 = plant.GetPositions(plant_context).copy()
    simulator.AdvanceTo(duration)
    q = plant.GetPositions(plant_context)
    assert np.all(np.isfinite(q))
    return np.max(np.abs(q - q0)), np.max(np.abs(plant.GetVelocities(plant_context)))


IIWA_Q0 = dict(zip(robots.IIWA_JOINTS, [0.3, 0.8, -0.4, -1.2, 0.5, 0.9, -0.6]))
HOAP3_Q0 = {
    **dict(zip(robots.HOAP3_RIGHT_ARM_JOINTS, np.deg2rad([-20, -30, 40, -70]))),
    **dict(zip(robots.HOAP3_LEFT_ARM_JOINTS, np.deg2rad([30, 45, -20, 60]))),
}


@pytest.mark.parametrize(
    "add, q0", [(robots.add_iiwa, IIWA_Q0), (robots.add_hoap3, HOAP3_Q0)], ids=["iiwa", "hoap3"]
)
def test_gravity_compensation_holds_arm_still(add, q0):
    drift, speed = simulate_drift(add, q0, compensate=True)
    # The compensation is evaluated at the state of each step and cancels gravity exactly; the
    # arms start at rest, far from their joint limits, and nothing else acts on them (no
    # contact, the damping sees zero velocity). Measured with Drake 1.51: drift and speed are
    # exactly 0.0 after 1000 steps. The bound, 1e-6 rad, is 1000 times tighter than the 1e-3
    # rad required and still leaves room for round-off in other Drake versions or solvers.
    assert drift < 1e-6, drift
    assert speed < 1e-6, speed
    # Without compensation the same arm falls visibly within the same second, so the check
    # above is not vacuous (and the 1 ms plant stays finite while falling).
    drift_free, _ = simulate_drift(add, q0, compensate=False)
    assert drift_free > 0.05, drift_free


def test_mirror_database_maps_right_arm_reaches_onto_the_left_arm():
    """robots.mirror_database: the right arm's demonstration negated reaches the mirrored point
    with the left arm; the queries are mirrored; applying it twice gives the database back."""
    from drake_dmp.database import Example, TrajectoryDatabase

    t = np.linspace(0.0, 1.0, 21)
    examples = []
    for k, theta_end in enumerate(([0.6, -0.4, 0.2, -1.0], [0.9, -0.2, -0.3, -0.7])):
        y = np.outer(1 - t, [0.3, -0.3, 0.0, -0.8]) + np.outer(t, theta_end)
        examples.append(Example(query=robots.hoap3_arm_fk(y[-1]), t=t, y=y, yd=np.gradient(y, t, axis=0),
                                label=f"reach{k}"))
    right = TrajectoryDatabase(examples + [Example(query=[0.2, -0.1, 0.0], t=t, y=np.outer(t, [0.1, -0.1, 0, -0.2]))])
    left = robots.mirror_database(right)
    assert len(left) == len(right)
    np.testing.assert_array_equal(robots.HOAP3_MIRROR, MIRROR)
    for r, m in zip(right, left):
        np.testing.assert_array_equal(m.query, MIRROR * r.query)
        np.testing.assert_array_equal(m.y, -r.y)
        np.testing.assert_array_equal(m.t, r.t)
        assert m.label == r.label
        assert (m.yd is None) == (r.yd is None) and (m.ydd is None) == (r.ydd is None)
        if r.yd is not None:
            np.testing.assert_array_equal(m.yd, -r.yd)
    for m in list(left)[:2]:  # the mirrored demonstration ends at its (mirrored) query
        np.testing.assert_allclose(robots.hoap3_arm_fk(m.y[-1], side="left"), m.query, atol=1e-15)
    back = robots.mirror_database(left)
    for r, b in zip(right, back):
        np.testing.assert_array_equal(b.query, r.query)
        np.testing.assert_array_equal(b.y, r.y)
    signs = robots.mirror_database(right, query_reflection=[1, 1, 1], joint_signs=[1, -1, 1, -1])
    np.testing.assert_array_equal(list(signs)[0].y, list(right)[0].y * [1, -1, 1, -1])
    with pytest.raises(ValueError, match="query_reflection"):
        robots.mirror_database(right, query_reflection=[1, -1])
    with pytest.raises(ValueError, match="joint_signs"):
        robots.mirror_database(right, joint_signs=[1, -1])
    with pytest.raises(TypeError, match="TrajectoryDatabase"):
        robots.mirror_database(list(right))
