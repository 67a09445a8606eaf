"""Position IK with null-space posture control (drake_dmp.kinematics)."""

import numpy as np
import pytest

import drake_dmp as dd
from drake_dmp.kinematics import (IKError, hoap3_fk, hoap3_ik, hoap3_jacobian, hoap3_track_path,
                                  solve_position_ik, track_path_ik)
from drake_dmp.robots import hoap3_arm_limits

REST = np.deg2rad([50.0, -45.0, -60.0, -90.0])
SHOULDER = np.array([0.0, -0.111, 0.0])
LIMITS = hoap3_arm_limits("right")


def _targets(n=40, seed=3):
    """Reachable targets: FK of joint configurations around the rest posture."""
    rng = np.random.default_rng(seed)
    theta = REST + np.deg2rad(15.0) * rng.uniform(-1, 1, size=(n, 4))
    return hoap3_fk(theta)


def test_round_trip_fk_of_ik():
    p = _targets()
    theta = hoap3_ik(p, theta_init=REST)
    assert theta.shape == (len(p), 4)
    np.testing.assert_allclose(hoap3_fk(theta), p, atol=1e-9, rtol=0)
    assert np.all(theta >= LIMITS[:, 0]) and np.all(theta <= LIMITS[:, 1])


def test_generic_solver_matches_hoap3_wrapper():
    p = _targets(5)
    a = solve_position_ik(p, fk=hoap3_fk, jacobian=hoap3_jacobian, theta_init=REST, posture_gain=0.5)
    b = hoap3_ik(p, theta_init=REST, posture_gain=0.5)
    np.testing.assert_allclose(a, b, atol=1e-8)


def test_redundancy_rule_is_a_function_of_the_target():
    """The solution is the one locally closest to the rest posture, whatever the start."""
    p = _targets(10)
    a = hoap3_ik(p, theta_init=REST, theta_rest=REST)
    b = hoap3_ik(p, theta_init=REST + np.deg2rad([6.0, -5.0, 8.0, 4.0]), theta_rest=REST)
    np.testing.assert_allclose(a, b, atol=1e-8)
    # Stationarity: theta_rest - theta lies in the row space of J (null-space component ~ 0).
    J = hoap3_jacobian(a)
    pinv = np.linalg.pinv(J)
    null = np.eye(4) - pinv @ J
    residual = np.einsum("kij,kj->ki", null, REST - a)
    assert np.max(np.abs(residual)) < 1e-8


def test_track_path_is_continuous_and_consistent():
    p_start = hoap3_fk(REST)
    target = p_start + np.array([0.05, -0.03, 0.10])
    t = np.linspace(0.0, 1.2, 601)
    path, _, _ = dd.minimum_jerk(p_start, target, duration=1.2, t=t)
    theta = hoap3_track_path(path, theta_start=REST)
    np.testing.assert_allclose(hoap3_fk(theta), path, atol=1e-9, rtol=0)
    np.testing.assert_allclose(theta[0], REST, atol=1e-8)
    steps = np.abs(np.diff(theta, axis=0)).max(axis=1)
    assert steps.max() < 1.8e-3  # 2 ms steps of a smooth reach: small joint steps (measured 1.48e-3 rad)
    # One consistent solution: the end of the path equals the IK solved directly at the target.
    direct = hoap3_ik(target, theta_init=REST, theta_rest=REST)
    np.testing.assert_allclose(theta[-1], direct, atol=3e-9)  # ~0 (IK convergence): measured 2.5e-10
    # The joint trajectory is smooth: its second differences are small everywhere.
    assert np.abs(np.diff(theta, 2, axis=0)).max() < 1.22e-5  # measured 1.01e-5 rad


def test_limits_respected_or_reported():
    p = _targets(8)
    theta = hoap3_ik(p, theta_init=REST)
    # Narrow the elbow range so that the solution of target 5 falls outside.
    narrow = LIMITS.copy()
    narrow[3] = [theta[5, 3] + 0.01, 0.0]
    with pytest.raises(IKError, match=r"target 5 .*joint 3") as info:
        hoap3_ik(p[5:6].repeat(1, axis=0), theta_init=REST, limits=narrow, index_offset=5)
    assert info.value.index == 5
    # Without limits the same solve succeeds.
    hoap3_ik(p[5], theta_init=REST, limits=None)


def test_path_limit_violation_names_the_sample():
    p_start = hoap3_fk(REST)
    t = np.linspace(0.0, 1.0, 201)
    path, _, _ = dd.minimum_jerk(p_start, p_start + np.array([0.06, 0.0, 0.08]), duration=1.0, t=t)
    theta = hoap3_track_path(path, theta_start=REST)
    lim = LIMITS.copy()
    j = int(np.argmax(np.ptp(theta, axis=0)))  # the joint that moves most
    mid = 0.5 * (theta[0, j] + theta[-1, j])
    if theta[-1, j] > theta[0, j]:
        lim[j, 1] = mid
        first = int(np.argmax(theta[:, j] > mid + 1e-9))
    else:
        lim[j, 0] = mid
        first = int(np.argmax(theta[:, j] < mid - 1e-9))
    with pytest.raises(IKError, match="path sample") as info:
        hoap3_track_path(path, theta_start=REST, limits=lim)
    assert info.value.index == first


def test_unreachable_target_raises_with_index():
    p = _targets(4)
    far = SHOULDER + np.array([0.35, 0.0, 0.0])  # beyond the 0.282 m reach
    p[2] = far
    with pytest.raises(IKError, match="target 2 .*unreachable") as info:
        hoap3_ik(p, theta_init=REST, max_iter=200)
    assert info.value.index == 2


def test_unreachable_path_names_first_bad_sample():
    p_start = hoap3_fk(REST)
    direction = (p_start - SHOULDER) / np.linalg.norm(p_start - SHOULDER)
    s = np.linspace(0.0, 0.15, 151)[:, None]
    path = p_start + s * direction  # straight away from the shoulder, out of reach
    dist = np.linalg.norm(path - SHOULDER, axis=1)
    with pytest.raises(IKError, match="path sample") as info:
        hoap3_track_path(path, theta_start=REST, limits=None, max_iter=300)
    i = info.value.index
    # The named sample is out of reach or within 1 mm of the fully stretched (singular) arm, and
    # every sample before it is reachable.
    assert dist[i] >= 0.282 - 1e-3
    assert dist[i - 1] < 0.282


def test_bad_arguments():
    with pytest.raises(ValueError, match="p_target"):
        hoap3_ik(np.zeros(2), theta_init=REST)
    with pytest.raises(ValueError, match="posture_gain"):
        hoap3_ik(_targets(1)[0], theta_init=REST, posture_gain=0.0)
    with pytest.raises(ValueError, match="path"):
        track_path_ik(np.zeros((3, 2)), fk=hoap3_fk, jacobian=hoap3_jacobian, theta_start=REST)
    with pytest.raises(ValueError, match="limits"):
        hoap3_ik(_targets(1)[0], theta_init=REST, limits=np.zeros((3, 2)))


# ------------------------------------------------------------------ serial-chain kinematics of a plant


def _iiwa_plant():
    from pydrake.multibody.plant import MultibodyPlant

    from drake_dmp import robots
    plant = MultibodyPlant(0.0)
    robots.add_iiwa(plant)
    plant.Finalize()
    return plant


def _compare_with_plant(plant, kin, frame_name, q_chain, p_FQ=np.zeros(3)):
    from pydrake.multibody.tree import JacobianWrtVariable
    context = plant.CreateDefaultContext()
    frame = plant.GetFrameByName(frame_name)
    world = plant.world_frame()
    p, J, axis = kin.fk(q_chain), kin.jacobian(q_chain), kin.frame_axis(q_chain)
    assert p.shape == (len(q_chain), 3) and J.shape == (len(q_chain), 3, kin.dof)
    for i, qi in enumerate(q_chain):
        q = plant.GetPositions(context).copy()
        q[kin.position_indices] = qi
        plant.SetPositions(context, q)
        X = frame.CalcPoseInWorld(context)
        np.testing.assert_allclose(p[i], plant.CalcPointsPositions(context, frame, p_FQ, world)[:, 0], atol=1e-12)
        np.testing.assert_allclose(axis[i], X.rotation().matrix()[:, 0], atol=1e-12)
        np.testing.assert_allclose(kin.pose(qi), X.GetAsMatrix4(), atol=1e-12)
        Jv = plant.CalcJacobianTranslationalVelocity(context, JacobianWrtVariable.kQDot, frame, p_FQ, world, world)
        np.testing.assert_allclose(J[i], Jv[:, kin.position_indices], atol=1e-12)


def test_serial_chain_kinematics_match_the_iiwa_plant():
    from drake_dmp import robots
    from drake_dmp.kinematics import SerialChainKinematics
    plant = _iiwa_plant()
    kin = SerialChainKinematics(plant, frame_name=robots.IIWA_GRASP_FRAME)
    assert kin.dof == 7 and kin.joints == robots.IIWA_JOINTS
    np.testing.assert_array_equal(kin.position_indices, np.arange(7))
    np.testing.assert_array_equal(kin.limits, np.column_stack([plant.GetPositionLowerLimits(),
                                                              plant.GetPositionUpperLimits()]))
    q = np.random.default_rng(3).uniform(-2.0, 2.0, (20, 7))
    _compare_with_plant(plant, kin, robots.IIWA_GRASP_FRAME, q)
    # The cache of the last configuration must not leak between different inputs.
    p = kin.fk(q)
    np.testing.assert_allclose(kin.fk(q[:1])[0], p[0], atol=0)
    np.testing.assert_allclose(kin.fk(q[1]), p[1], atol=0)
    # A point off the frame's origin: the palm push point of link 7.
    push = SerialChainKinematics(plant, frame_name="iiwa_link_7", p_FQ=[0.0, 0.0, 0.08])
    _compare_with_plant(plant, push, "iiwa_link_7", q[:5], p_FQ=np.array([0.0, 0.0, 0.08]))
    # Generic IK with it reaches a grasp-point target.
    target = kin.fk(q[0] * 0.3)
    theta = solve_position_ik(target, fk=kin.fk, jacobian=kin.jacobian, theta_init=np.zeros(7),
                              limits=kin.limits)
    np.testing.assert_allclose(kin.fk(theta), target, atol=1e-9)
    with pytest.raises(ValueError, match="no frame named 'nowhere'"):
        SerialChainKinematics(plant, frame_name="nowhere")
    with pytest.raises(ValueError, match="must have 7 entries"):
        kin.fk(np.zeros(6))


def test_serial_chain_kinematics_with_a_prismatic_joint_welds_and_other_joints():
    """A chain the iiwa does not have: world -weld- base -revolute(x)- link1 -weld- link1b
    -prismatic(tilted axis)- link2 -revolute(z)- link3, and a floating body (not a chain)."""
    from pydrake.math import RigidTransform, RollPitchYaw
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import FixedOffsetFrame, PrismaticJoint, RevoluteJoint, SpatialInertia, WeldJoint

    from drake_dmp.kinematics import SerialChainKinematics
    plant = MultibodyPlant(0.0)
    inertia = SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1)
    bodies = {name: plant.AddRigidBody(name, inertia) for name in ("base", "link1", "link1b", "link2", "link3", "free")}

    def X(rpy, p):
        return RigidTransform(RollPitchYaw(rpy), p)

    plant.AddJoint(WeldJoint("weld_base", plant.world_frame(), bodies["base"].body_frame(),
                             X([0.1, 0.0, 0.3], [0.2, 0.0, 0.5])))
    j1_F = plant.AddFrame(FixedOffsetFrame("j1_F", bodies["base"].body_frame(), X([0.0, 0.2, 0.0], [0.0, 0.1, 0.2])))
    plant.AddJoint(RevoluteJoint("j1", j1_F, bodies["link1"].body_frame(), [1.0, 0.0, 0.0]))
    plant.AddJoint(WeldJoint("weld_1b", bodies["link1"].body_frame(), bodies["link1b"].body_frame(),
                             X([0.0, 0.0, 0.4], [0.3, 0.0, 0.0])))
    plant.AddJoint(PrismaticJoint("j2", bodies["link1b"].body_frame(), bodies["link2"].body_frame(),
                                  np.array([0.6, 0.0, 0.8]), -1.0, 1.0))
    plant.AddJoint(RevoluteJoint("j3", bodies["link2"].body_frame(), bodies["link3"].body_frame(), [0.0, 0.0, 1.0]))
    plant.AddFrame(FixedOffsetFrame("tool", bodies["link3"].body_frame(), X([0.3, -0.2, 0.1], [0.1, 0.05, 0.2])))
    plant.Finalize()
    kin = SerialChainKinematics(plant, frame_name="tool")
    assert kin.joints == ("j1", "j2", "j3") and kin.dof == 3
    np.testing.assert_array_equal(kin.limits[1], [-1.0, 1.0])
    q = np.random.default_rng(0).uniform(-1.0, 1.0, (10, 3))
    _compare_with_plant(plant, kin, "tool", q)
    with pytest.raises(ValueError, match="is not revolute, prismatic or a weld"):
        SerialChainKinematics(plant, frame_name="free")
    with pytest.raises(ValueError, match="no revolute or prismatic joint"):
        SerialChainKinematics(plant, frame_name="base")


def test_end_effector_point_matches_the_kinematics():
    from pydrake.systems.framework import DiagramBuilder

    from drake_dmp import robots
    from drake_dmp.kinematics import SerialChainKinematics
    from drake_dmp.systems.points import EndEffectorPoint, add_end_effector_point
    plant = _iiwa_plant()
    kin = SerialChainKinematics(plant, frame_name=robots.IIWA_GRASP_FRAME)
    point = EndEffectorPoint(plant=plant, frame_name=robots.IIWA_GRASP_FRAME)
    context = point.CreateDefaultContext()
    q, v = np.linspace(-1.0, 1.0, 7), np.linspace(0.5, -0.5, 7)
    point.GetInputPort("state").FixValue(context, np.concatenate([q, v]))
    np.testing.assert_allclose(point.GetOutputPort("p_WE").Eval(context), kin.fk(q), atol=1e-12)
    np.testing.assert_allclose(point.GetOutputPort("v_WE").Eval(context), kin.jacobian(q) @ v, atol=1e-12)
    assert context.num_total_states() == 0
    with pytest.raises(ValueError, match="no frame named"):
        EndEffectorPoint(plant=plant, frame_name="nowhere")
    with pytest.raises(TypeError):
        EndEffectorPoint(plant, robots.IIWA_GRASP_FRAME)  # keyword-only
    builder = DiagramBuilder()
    arm = builder.AddSystem(plant)
    added = add_end_effector_point(builder, plant=arm, frame_name=robots.IIWA_GRASP_FRAME)
    assert added.get_name() == "end_effector"


def test_point_jacobians_of_the_plant_match_the_serial_chain():
    """kinematics.point_jacobians (the plant's CalcJacobianTranslationalVelocity per sample) agrees
    with SerialChainKinematics of the same point, and with finite differences of its position."""
    from drake_dmp import robots
    from drake_dmp.kinematics import SerialChainKinematics, point_jacobians

    plant = _iiwa_plant()
    p_FQ = np.array([0.0, 0.0, 0.08])
    kin = SerialChainKinematics(plant, frame_name="iiwa_link_7", p_FQ=p_FQ)
    rng = np.random.default_rng(1)
    q = np.asarray(robots.IIWA_NOMINAL_POSITIONS) + rng.uniform(-0.5, 0.5, size=(4, 7))
    J = point_jacobians(plant, q, frame_name="iiwa_link_7", p_FQ=p_FQ)
    assert J.shape == (4, 3, 7)
    np.testing.assert_allclose(J, kin.jacobian(q), rtol=0, atol=1e-12)
    h = 1e-6
    fd = np.stack([(kin.fk(q + h * np.eye(7)[j]) - kin.fk(q - h * np.eye(7)[j])) / (2 * h) for j in range(7)], axis=-1)
    np.testing.assert_allclose(J, fd, atol=1e-9)  # central differences, h = 1e-6: measured 1.1e-10
    with pytest.raises(ValueError, match=r"q must be \(n, 7\)"):
        point_jacobians(plant, q[:, :6], frame_name="iiwa_link_7")
    with pytest.raises(ValueError, match="no frame named 'hand'"):
        point_jacobians(plant, q, frame_name="hand")


def test_grasp_posture_ik_puts_the_frame_at_the_point_with_the_approach_axis():
    from drake_dmp import robots
    from drake_dmp.kinematics import SerialChainKinematics, grasp_posture_ik, solve_position_ik

    plant = _iiwa_plant()
    kin = SerialChainKinematics(plant, frame_name=robots.IIWA_GRASP_FRAME)
    p, angle = np.array([0.55, 0.0, 0.25]), np.radians(45.0)
    nominal = np.asarray(robots.IIWA_NOMINAL_POSITIONS)
    for direction in ([0.0, 1.0, 0.0], [0.0, -1.0, 0.0]):
        raw = grasp_posture_ik(plant, frame_name=robots.IIWA_GRASP_FRAME, p_WQ=p, axis_F=[1.0, 0, 0],
                               direction_W=direction, max_angle=angle, q_nominal=nominal)
        q = grasp_posture_ik(plant, frame_name=robots.IIWA_GRASP_FRAME, p_WQ=p, axis_F=[1.0, 0, 0],
                             direction_W=direction, max_angle=angle, q_nominal=nominal, kin=kin)
        np.testing.assert_allclose(kin.fk(raw), p, atol=1e-6)  # the solver's tolerance
        np.testing.assert_allclose(kin.fk(q), p, atol=1e-10)   # polished
        np.testing.assert_allclose(q, raw, atol=1e-5)
        assert np.degrees(np.arccos(kin.frame_axis(q) @ direction)) <= 45.0 + 1e-3
        assert np.all(q >= kin.lower) and np.all(q <= kin.upper)
        # The polished posture is a fixed point of the IK's posture rule with itself as the rest posture.
        again = solve_position_ik(p, fk=kin.fk, jacobian=kin.jacobian, theta_init=q, theta_rest=q, limits=kin.limits)
        np.testing.assert_allclose(again, q, atol=1e-12)
    with pytest.raises(ValueError, match="no posture with frame"):
        grasp_posture_ik(plant, frame_name=robots.IIWA_GRASP_FRAME, p_WQ=[3.0, 0.0, 0.25], axis_F=[1.0, 0, 0],
                         direction_W=[0.0, 1.0, 0.0], max_angle=angle, q_nominal=nominal)
