"""The grasp station (drake_dmp.station.make_station of the ``grasp_station`` scenario) in simulation: the object
rests on the table, the fingers close on it and hold it while the arm lifts it, driving the gripper through it is
a failure, a forbidden contact is latched, and the switcher on the station's inexact observer (link-mass error, a
gripper of unknown mass, joint-torque noise: ``iiwa.torque_external``) switches on a push and never in a push-free
reach.

The arm follows scripted joint paths (Drake's InverseKinematics of the grasp frame on the control plant, cubic
Hermite segments that stop at each waypoint) through the joint impedance law's ``q_desired``
(``CppImpedanceController(gravity_by_driver=True)`` on ``iiwa.feedforward_torque``: the driver adds the gravity
compensation of the arm's control model); the gripper command (``wsg.position``) is a zero-order hold. Bounds are
measured values with a margin (see each test).
"""

import copy
import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (ConstantVectorSource, Demultiplexer, LogVectorOutput, SharedPointerSystem,
                                        TrajectorySource)
from pydrake.trajectories import PiecewisePolynomial

from drake_dmp import robots
from drake_dmp.grasp_outcome import classify_grasp, outcome_dict
from drake_dmp.station import (ControlModelError, TorqueNoiseConfig, grasp_object, gripper_open_width, load_scenario,
                               make_arm_control_plant, make_station, seed_station_noise, set_arm_positions)
from drake_dmp.systems import StiffnessMode, StiffnessSwitcher
from drake_dmp.systems.gains import default_iiwa_switcher_config
from drake_dmp.systems.impedance import CppImpedanceController
from drake_dmp.systems.sources import PerturbationSource, PushConfig

SHIPPED = load_scenario("grasp_station")
#: The station with an exact control model and no torque noise.
SCENARIO = copy.deepcopy(SHIPPED)
SCENARIO.arm.control_model.link_mass_error, SCENARIO.arm.control_model.gripper_mass_known = 0.0, True
SCENARIO.arm.torque_noise.std = 0.0
OBJECT = grasp_object(SCENARIO)
P_WO = OBJECT.p_WO  # (0.55, 0, 0.25): the object's centre standing on the table
OPEN = gripper_open_width(SCENARIO)  # 0.10 m
#: The grasp frame's orientation: approach (x) along world +y, the fingers' axis (y) along world -x
#: (horizontal: they close across the vertical cylinder), z up.
R_WG = RotationMatrix.MakeZRotation(np.pi / 2)
CONTROL = robots.make_iiwa_control_plant()


def ik(p_WG, q_guess):
    """The control plant's configuration with the grasp frame at p_WG with orientation R_WG."""
    program = InverseKinematics(CONTROL)
    frame = CONTROL.GetFrameByName(robots.IIWA_GRASP_FRAME)
    program.AddPositionConstraint(frame, np.zeros(3), CONTROL.world_frame(), p_WG, p_WG)
    program.AddOrientationConstraint(CONTROL.world_frame(), R_WG, frame, RotationMatrix(), 1e-3)
    prog = program.get_mutable_prog()
    prog.AddQuadraticErrorCost(np.eye(7), q_guess, program.q())
    prog.SetInitialGuess(program.q(), q_guess)
    result = Solve(prog)
    assert result.is_success(), p_WG
    return result.GetSolution(program.q())


def joint_path(points, times):
    """Cubic Hermite joint path through the IK of ``points`` (offsets from P_WO), at rest at each."""
    q, qs = np.array(robots.IIWA_NOMINAL_POSITIONS), []
    for p in points:
        q = ik(P_WO + np.asarray(p, float), q)
        qs.append(q)
    Q = np.array(qs).T
    return PiecewisePolynomial.CubicHermite(times, Q, np.zeros_like(Q)), Q[:, 0]


def add_station_and_law(builder, scenario, path, *, interaction):
    """The station of ``scenario`` and the impedance law on the arm's control model tracking ``path``: constant
    HIGH gains, or (``interaction``) the iiwa's StiffnessSwitcher on the station's ``iiwa.torque_external``
    driving them. Returns (station, switcher or None)."""
    station = builder.AddNamedSystem("station", make_station(scenario))
    control_plant = make_arm_control_plant(scenario)
    SharedPointerSystem.AddToBuilder(builder, control_plant)
    law = builder.AddNamedSystem("controller", CppImpedanceController(control_plant, gravity_by_driver=True))
    builder.Connect(station.GetOutputPort("iiwa.state_estimated"), law.GetInputPort("state"))
    builder.Connect(law.GetOutputPort("actuation"), station.GetInputPort("iiwa.feedforward_torque"))
    source = builder.AddSystem(TrajectorySource(path, output_derivative_order=1, zero_derivatives_beyond_limits=True))
    demux = builder.AddSystem(Demultiplexer([7, 7]))
    builder.Connect(source.get_output_port(), demux.get_input_port())
    builder.Connect(demux.get_output_port(0), law.GetInputPort("q_desired"))
    builder.Connect(demux.get_output_port(1), law.GetInputPort("v_desired"))
    switcher = None
    if interaction:
        switcher = builder.AddNamedSystem("switcher", StiffnessSwitcher(config=default_iiwa_switcher_config(),
                                                                        num_joints=7))
        builder.Connect(station.GetOutputPort("iiwa.torque_external"), switcher.GetInputPort("tau_external"))
        gains = {name: switcher.GetOutputPort(name) for name in ("stiffness", "damping")}
    else:
        gains = {name: builder.AddSystem(ConstantVectorSource(np.array(value))).get_output_port()
                 for name, value in (("stiffness", robots.IIWA_STIFFNESS_HIGH), ("damping", robots.IIWA_DAMPING_HIGH))}
    for name, port in gains.items():
        builder.Connect(port, law.GetInputPort(name))
    return station, switcher


def set_object_pose(station, root_context, X_WO):
    plant = station.GetSubsystemByName("plant")
    plant.SetFreeBodyPose(plant.GetMyMutableContextFromRoot(root_context), plant.GetBodyByName("object"), X_WO)


def simulate(path, q_start, *, grip_times, grip_widths, t_end, scenario=SCENARIO, object_pose=None,
             interaction=False):
    """The station following ``path`` with constant HIGH gains (or, with ``interaction``, the station's observer
    and the iiwa's stiffness switcher, whose mode and estimate are logged too); logs at 10 ms. Returns
    the logs (name -> (t, data)), the station and the final root context."""
    builder = DiagramBuilder()
    station, switcher = add_station_and_law(builder, scenario, path, interaction=interaction)
    grip = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        list(grip_times) + [t_end + 1.0], np.array([list(grip_widths) + [grip_widths[-1]]]))))
    builder.Connect(grip.get_output_port(), station.GetInputPort("wsg.position"))
    ports = {name: station.GetOutputPort(port) for name, port in (
        ("outcome", "outcome"), ("object_state", "object.state"), ("gripper_state", "wsg.state"),
        ("grip_force", "wsg.force_measured"), ("contact_forces", "contact_forces"), ("arm_state", "iiwa.state"))}
    if interaction:
        ports.update(mode=switcher.GetOutputPort("mode"), tau_external=station.GetOutputPort("iiwa.torque_external"))
    sinks = {name: LogVectorOutput(port, builder, 0.01) for name, port in ports.items()}
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    set_arm_positions(station, context, q=q_start)
    seed_station_noise(station, context, seed=scenario.arm.torque_noise.seed)
    if object_pose is not None:
        set_object_pose(station, context, object_pose)
    simulator.AdvanceTo(t_end)
    logs = {name: (sink.FindLog(context).sample_times(), sink.FindLog(context).data()) for name, sink in sinks.items()}
    return logs, station, context


def at(log, t):
    times, data = log
    return data[:, int(np.argmin(np.abs(times - t)))]


# ---------------------------------------------------------------------------------------------
# The object rests.


def test_the_object_falls_on_the_table_and_rests():
    """Dropped from 3 cm above its rest pose with the arm away: 0.5 s later it stands on the table.
    Measured: centre 0.054 mm below table top + half height (the rim spheres' penetration), speed
    1.3e-4 m/s (still settling at 0.5 s), no tilt; the fingers stay open."""
    q = np.array(robots.IIWA_NOMINAL_POSITIONS)
    path = PiecewisePolynomial.ZeroOrderHold([0.0, 1.0], np.column_stack([q, q]))
    logs, station, context = simulate(path, q, grip_times=[0.0], grip_widths=[OPEN], t_end=0.5,
                                      object_pose=RigidTransform(P_WO + [0.0, 0.0, 0.03]))
    x = station.GetOutputPort("object.state").Eval(station.GetMyContextFromRoot(context))
    rest_height = P_WO[2]  # table top 0.19 + half the height
    assert abs(x[6] - rest_height) < 1e-3, x[6] - rest_height
    np.testing.assert_allclose(x[4:6], P_WO[:2], atol=1e-4)
    assert np.linalg.norm(x[10:13]) < 1e-3 and np.linalg.norm(x[7:10]) < 1e-2
    tilt = math.acos(1.0 - 2.0 * (x[1] ** 2 + x[2] ** 2))
    assert tilt < 1e-3
    # It fell (the first log sample is 3 cm up), and the gripper stayed open.
    assert at(logs["object_state"], 0.0)[6] - rest_height == pytest.approx(0.03, abs=1e-3)
    q_fingers = at(logs["gripper_state"], 0.5)[:2]
    assert q_fingers[1] - q_fingers[0] == pytest.approx(0.10, abs=1e-3)


# ---------------------------------------------------------------------------------------------
# A grasp and a lift.


#: The inexact control model: link masses x U(0.95, 1.05) (seed 3), the gripper's 0.14 kg unknown, 0.5 N m
#: of white noise on each measured joint torque.
INEXACT = copy.deepcopy(SCENARIO)
INEXACT.arm.control_model = ControlModelError(link_mass_error=0.05, gripper_mass_known=False, seed=3)
INEXACT.arm.torque_noise = TorqueNoiseConfig(std=0.5, seed=4)


@pytest.fixture(scope="module")
def grasp_run():
    """Above the pre-grasp point -> pre-grasp (10 cm before the object along +y) -> grasp -> close at
    2.1 s -> lift 10 cm from 2.6 to 3.6 s -> hold until 5 s; on the INEXACT control model, with the
    observer and the stiffness switcher driving the gains (HIGH throughout: nothing pushes)."""
    points = [[0, -0.12, 0.05], [0, -0.10, 0], [0, -0.05, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0.05], [0, 0, 0.10]]
    path, q0 = joint_path(points, [0.0, 1.0, 1.5, 2.0, 2.6, 3.1, 3.6])
    return simulate(path, q0, grip_times=[0.0, 2.1], grip_widths=[OPEN, 0.0], t_end=5.0, scenario=INEXACT,
                    interaction=True)


def grasp_positions(logs):
    """p_WG (n, 3) of the grasp frame at the logged arm states (the control plant's kinematics: the
    same frame as the gripper model's)."""
    context, frame = CONTROL.CreateDefaultContext(), CONTROL.GetFrameByName(robots.IIWA_GRASP_FRAME)
    rows = []
    for q in logs["arm_state"][1][:7].T:
        CONTROL.SetPositions(context, q)
        rows.append(frame.CalcPoseInWorld(context).translation())
    return np.array(rows)


def test_the_fingers_close_on_the_object_and_hold_it_when_lifted(grasp_run):
    logs, station, context = grasp_run
    times, outcome = logs["outcome"]
    o = outcome_dict(outcome)
    assert classify_grasp(outcome, config=SCENARIO.grasp.outcome) == "success"
    # Untouched before closing (measured 2.9e-5 m), closed at the command (2.1 s).
    assert o["displacement_before_close"] < 1e-3 and o["tilt_before_close"] < 1e-2
    assert o["closing_time"] == pytest.approx(2.1, abs=0.011)
    assert o["forbidden_contact"] == 0 and o["palm_contact"] == 0
    # Between both pads at the end, 10 cm up (measured 0.0986 m: the arm sags under the object's
    # weight, which the control model does not know), held since about 3.1 s (measured 1.93 s).
    assert o["left_finger_contact"] == 1 and o["right_finger_contact"] == 1
    assert 0.09 < o["height"] < 0.105 and o["max_height"] == pytest.approx(0.10, abs=2e-3)
    assert o["max_held_time"] > 1.5
    # The pads stop on the 0.06 m cylinder: width a little under its diameter (each pad sinks about
    # 0.6 mm into it; measured 0.0587-0.0588 m), the same during the whole lift.
    widths = logs["gripper_state"][1][1] - logs["gripper_state"][1][0]
    lifting = (times > 2.6) & (times < 5.0)
    assert np.all(np.abs(widths[lifting] - 0.0587) < 1e-3), widths[lifting].min()
    # The fingers close at 0.2 m/s each (the joints' 100 N s/m damping against the 20 N squeeze): from
    # 0.10 m to the object in about 0.1 s, not in one step.
    closing = (times > 2.1) & (times < 2.25)
    assert np.all(np.abs(logs["gripper_state"][1][3][closing]) < 0.21)
    assert widths[np.searchsorted(times, 2.15)] > 0.075
    # Slip: the object's height relative to the grasp frame changes by less than 1 mm from the start
    # of the lift to the end (measured 0.03 mm).
    p_WG = grasp_positions(logs)
    relative = logs["object_state"][1][6] - p_WG[:, 2]
    assert np.ptp(relative[lifting]) < 1e-3, np.ptp(relative[lifting])
    # The pads squeeze with the configured 20 N each: |f| measured 21.0 and 22.1 N (the normal force plus
    # the friction that holds the object up).
    forces = logs["contact_forces"][1]
    held = times > 3.7
    assert np.all(np.abs(forces[0, held] - SCENARIO.gripper.squeeze_force) < 3.0), forces[:2, held].min()
    assert np.all(np.abs(forces[1, held] - SCENARIO.gripper.squeeze_force) < 3.0)
    assert np.all(forces[2:, :] == 0.0) and np.all(forces[:2, times < 2.1] == 0.0)
    # Before closing the object rests: every sample until 2.1 s within 0.1 mm of its start.
    z = logs["object_state"][1][6]
    assert np.all(np.abs(z[times < 2.1] - z[0]) < 1e-4)


def test_holding_the_object_does_not_switch_the_inexact_observer(grasp_run):
    """The object (0.3 kg, unknown to the control model) and the model error load the estimate while
    held (measured max ||tau_ext|| 3.5 N m during the lift, 0.01 N m before closing with the exact
    model, 1.6 N m with this one), below the 8 N m switching threshold: the switcher stays HIGH."""
    logs, _, _ = grasp_run
    times, tau = logs["tau_external"]
    norm = np.linalg.norm(tau, axis=0)
    assert np.all(logs["mode"][1][0] == StiffnessMode.HIGH)
    assert norm[times > 2.6].max() < default_iiwa_switcher_config().threshold_high
    assert norm[times > 2.6].mean() > norm[times < 2.1].mean() + 0.5  # the held object shows in the estimate


def test_driving_the_gripper_through_the_object_is_a_failure():
    """The same approach, but the grasp frame goes on 9 cm past the object's centre and the gripper
    never closes: the palm pushes the object off its place (measured displacement 0.051 m) -> knocked."""
    path, q0 = joint_path([[0, -0.12, 0.05], [0, -0.10, 0], [0, 0.0, 0], [0, 0.09, 0]], [0.0, 1.0, 2.0, 3.0])
    logs, station, context = simulate(path, q0, grip_times=[0.0], grip_widths=[OPEN], t_end=3.2)
    o = outcome_dict(logs["outcome"][1])
    assert classify_grasp(logs["outcome"][1], config=SCENARIO.grasp.outcome) in ("knocked", "collided")
    assert o["displacement_before_close"] > 0.02 and o["closing_time"] == -1.0


def test_a_robot_link_touching_the_object_is_latched_as_forbidden():
    """The object starts against the arm's elbow (link 4) while the gripper is commanded closed:
    the first sample sees the contact; nothing about closing counts as a knock; the cause is collided."""
    q = np.array(robots.IIWA_NOMINAL_POSITIONS)
    path = PiecewisePolynomial.ZeroOrderHold([0.0, 1.0], np.column_stack([q, q]))
    plant = robots.make_iiwa_control_plant()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    p_elbow = plant.GetBodyByName("iiwa_link_4").EvalPoseInWorld(context).translation()
    # Beside the elbow sphere (radius 0.065 at link 4's origin), overlapping it by 2 mm.
    pose = RigidTransform(p_elbow + [0.0, 0.065 + OBJECT.radius - 0.002, 0.0])
    logs, station, _ = simulate(path, q, grip_times=[0.0], grip_widths=[0.0], t_end=0.1, object_pose=pose)
    o = outcome_dict(logs["outcome"][1])
    assert o["forbidden_contact"] == 1 and o["forbidden_contact_time"] == 0.0
    assert o["closing_time"] == 0.0
    assert classify_grasp(logs["outcome"][1], config=SCENARIO.grasp.outcome) == "collided"


# ---------------------------------------------------------------------------------------------
# The switcher on the inexact observer.

def switching_run(path, q0, *, pushes, t_end):
    builder = DiagramBuilder()
    station, switcher = add_station_and_law(builder, INEXACT, path, interaction=True)
    grip = builder.AddSystem(ConstantVectorSource([OPEN]))
    builder.Connect(grip.get_output_port(), station.GetInputPort("wsg.position"))
    source = builder.AddSystem(PerturbationSource(plant=station.GetSubsystemByName("plant"), pushes=pushes))
    builder.Connect(source.GetOutputPort("spatial_forces"), station.GetInputPort("applied_spatial_force"))
    if source.HasInputPort("body_poses"):
        builder.Connect(station.GetOutputPort("body_poses"), source.GetInputPort("body_poses"))
    mode = LogVectorOutput(switcher.GetOutputPort("mode"), builder, 0.001)
    tau = LogVectorOutput(station.GetOutputPort("iiwa.torque_external"), builder, 0.001)
    simulator = Simulator(builder.Build())
    set_arm_positions(station, simulator.get_mutable_context(), q=q0)
    seed_station_noise(station, simulator.get_mutable_context(), seed=INEXACT.arm.torque_noise.seed)
    simulator.AdvanceTo(t_end)
    context = simulator.get_context()
    return mode.FindLog(context), tau.FindLog(context), station


def test_the_inexact_observer_switches_on_a_push_and_never_without_one():
    """Model error: link masses x U(0.95, 1.05) (seed 3), the gripper's 0.14 kg unknown, 0.5 N m of
    white noise on each measured joint torque. A push-free approach keeps ||tau_ext|| below the
    iiwa's 8 N m threshold (measured max 1.56 N m; the exact model 0.009 N m) and the switcher HIGH; a 25 N push at the palm
    (0.4 s, 0.05 s ramps) switches it LOW 42 ms after the push's start (bound 100 ms) and it returns HIGH
    0.2 s after the push (the release dwell; measured last LOW sample 1.21 s)."""
    path, q0 = joint_path([[0, -0.12, 0.05], [0, -0.10, 0], [0, -0.05, 0]], [0.0, 1.0, 1.5])
    mode, tau, station = switching_run(path, q0, pushes=[], t_end=2.0)
    norm = np.linalg.norm(tau.data(), axis=0)
    assert np.all(mode.data()[0] == StiffnessMode.HIGH), "switched without a push"
    assert norm.max() < 0.6 * default_iiwa_switcher_config().threshold_high, norm.max()
    # Not the exact model: at rest the estimate carries the model error (measured 1.3 N m).
    assert norm[-1] > 0.3
    push = PushConfig(body_name="iiwa_link_7", t_start=0.6, duration=0.4, force_W=[0.0, 25.0, 0.0],
                      p_BoBq_B=[0.0, 0.0, 0.08], ramp=0.05)
    q_hold = np.column_stack([q0, q0])
    mode, tau, _ = switching_run(PiecewisePolynomial.ZeroOrderHold([0.0, 5.0], q_hold), q0, pushes=[push], t_end=2.0)
    t, m = mode.sample_times(), mode.data()[0]
    low = t[m == StiffnessMode.LOW]
    assert low.size and np.all(m[t < 0.6] == StiffnessMode.HIGH)
    assert 0.6 < low[0] < 0.7, low[0]
    assert m[-1] == StiffnessMode.HIGH and 1.0 < low[-1] < 1.4, low[-1]  # released: dwell 0.2 s
