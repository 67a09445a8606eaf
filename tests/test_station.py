"""The grasp station (drake_dmp.systems.builders.station) in simulation: the object rests on the table,
the fingers close on it and hold it while the arm lifts it, driving the gripper through it is a
failure, a forbidden contact is latched, and the switcher on the inexact observer (link-mass error,
a gripper of unknown mass, joint-torque noise) switches on a push and never in a push-free reach.

The arm follows scripted joint paths (Drake's InverseKinematics of the grasp frame on the control
plant, cubic Hermite segments that stop at each waypoint) through the controller's ``q_desired``;
the gripper command is a zero-order hold. Bounds are measured values with a margin (see each test).
"""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_dmp import robots
from drake_dmp.grasp_outcome import classify_grasp, outcome_dict
from drake_dmp.systems import StiffnessMode, add_interaction_control
from drake_dmp.systems.builders.station import (ControlModelError, GraspStationConfig, TorqueNoiseConfig,
                                                add_grasp_station)
from drake_dmp.systems.gains import default_iiwa_switcher_config
from drake_dmp.systems.sources import PushConfig, add_perturbation_source

CONFIG = GraspStationConfig()
P_WO = CONFIG.object_rest_position  # (0.55, 0, 0.25): the object's centre standing on the table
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


def simulate(path, q_start, *, grip_times, grip_widths, t_end, config=CONFIG, object_pose=None, interaction=False):
    """The station following ``path`` with constant HIGH gains (or, with ``interaction``, the observer
    and the iiwa's stiffness switcher, whose mode and estimate are logged too); logs at 10 ms. Returns
    the logs (name -> (t, data)), the station and the final root context."""
    builder = DiagramBuilder()
    station = add_grasp_station(builder, config=config, q_start=q_start, constant_gains=not interaction)
    source = builder.AddSystem(TrajectorySource(path, output_derivative_order=1, zero_derivatives_beyond_limits=True))
    demux = builder.AddSystem(Demultiplexer([7, 7]))
    builder.Connect(source.get_output_port(), demux.get_input_port())
    builder.Connect(demux.get_output_port(0), station.arm.controller.GetInputPort("q_desired"))
    builder.Connect(demux.get_output_port(1), station.arm.controller.GetInputPort("v_desired"))
    grip = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        list(grip_times) + [t_end + 1.0], np.array([list(grip_widths) + [grip_widths[-1]]]))))
    builder.Connect(grip.get_output_port(), station.gripper_command_input)
    ports = {**station.extra_log_ports(), "arm_state": station.arm.state_port}
    if interaction:
        loop = add_interaction_control(builder, arm=station.arm)
        ports.update(mode=loop.mode_port, tau_external=loop.observer.GetOutputPort("tau_external"))
    sinks = {name: LogVectorOutput(port, builder, 0.01) for name, port in ports.items()}
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    station.seed_noise(context)
    if object_pose is not None:
        station.set_object_pose(context, object_pose)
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
    logs, station, context = simulate(path, q, grip_times=[0.0], grip_widths=[0.10], t_end=0.5,
                                      object_pose=RigidTransform(P_WO + [0.0, 0.0, 0.03]))
    x = station.plant.GetPositionsAndVelocities(station.plant.GetMyContextFromRoot(context), station.object_instance)
    rest_height = CONFIG.table.top_z + 0.5 * CONFIG.object.height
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
INEXACT = GraspStationConfig(model_error=ControlModelError(link_mass_error=0.05, gripper_mass_known=False, seed=3),
                             torque_noise=TorqueNoiseConfig(std=0.5, seed=4))


@pytest.fixture(scope="module")
def grasp_run():
    """Above the pre-grasp point -> pre-grasp (10 cm before the object along +y) -> grasp -> close at
    2.1 s -> lift 10 cm from 2.6 to 3.6 s -> hold until 5 s; on the INEXACT control model, with the
    observer and the stiffness switcher driving the gains (HIGH throughout: nothing pushes)."""
    points = [[0, -0.12, 0.05], [0, -0.10, 0], [0, -0.05, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0.05], [0, 0, 0.10]]
    path, q0 = joint_path(points, [0.0, 1.0, 1.5, 2.0, 2.6, 3.1, 3.6])
    return simulate(path, q0, grip_times=[0.0, 2.1], grip_widths=[0.10, 0.0], t_end=5.0, config=INEXACT,
                    interaction=True)


def grasp_positions(station, logs):
    """p_WG (n, 3) of the grasp frame at the logged arm states (the control plant's kinematics: the
    same frame as the gripper model's)."""
    q = logs["arm_state"][1][:7].T
    return station.arm.frame_positions(robots.IIWA_GRASP_FRAME, q)


def test_the_fingers_close_on_the_object_and_hold_it_when_lifted(grasp_run):
    logs, station, context = grasp_run
    times, outcome = logs["outcome"]
    o = outcome_dict(outcome)
    assert classify_grasp(outcome, config=CONFIG.outcome) == "success"
    # Untouched before closing (measured 1.4e-5 m), closed at the command (2.1 s).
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
    p_WG = grasp_positions(station, logs)
    relative = logs["object_state"][1][6] - p_WG[:, 2]
    assert np.ptp(relative[lifting]) < 1e-3, np.ptp(relative[lifting])
    # The pads squeeze with the configured 20 N each: |f| measured 21.0 and 22.1 N (the normal force plus
    # the friction that holds the object up).
    forces = logs["contact_forces"][1]
    held = times > 3.7
    assert np.all(np.abs(forces[0, held] - CONFIG.gripper.squeeze_force) < 3.0), forces[:2, held].min()
    assert np.all(np.abs(forces[1, held] - CONFIG.gripper.squeeze_force) < 3.0)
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
    never closes: the palm pushes the object off its place (measured displacement 0.07 m) -> knocked."""
    path, q0 = joint_path([[0, -0.12, 0.05], [0, -0.10, 0], [0, 0.0, 0], [0, 0.09, 0]], [0.0, 1.0, 2.0, 3.0])
    logs, station, context = simulate(path, q0, grip_times=[0.0], grip_widths=[0.10], t_end=3.2)
    o = outcome_dict(logs["outcome"][1])
    assert classify_grasp(logs["outcome"][1], config=CONFIG.outcome) in ("knocked", "collided")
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
    pose = RigidTransform(p_elbow + [0.0, 0.065 + CONFIG.object.radius - 0.002, 0.0])
    logs, station, _ = simulate(path, q, grip_times=[0.0], grip_widths=[0.0], t_end=0.1, object_pose=pose)
    o = outcome_dict(logs["outcome"][1])
    assert o["forbidden_contact"] == 1 and o["forbidden_contact_time"] == 0.0
    assert o["closing_time"] == 0.0
    assert classify_grasp(logs["outcome"][1], config=CONFIG.outcome) == "collided"


# ---------------------------------------------------------------------------------------------
# The switcher on the inexact observer.

def switching_run(path, q0, *, pushes, t_end):
    builder = DiagramBuilder()
    station = add_grasp_station(builder, config=INEXACT, q_start=q0, constant_gains=False)
    interaction = add_interaction_control(builder, arm=station.arm)
    source = builder.AddSystem(TrajectorySource(path, output_derivative_order=1, zero_derivatives_beyond_limits=True))
    demux = builder.AddSystem(Demultiplexer([7, 7]))
    builder.Connect(source.get_output_port(), demux.get_input_port())
    builder.Connect(demux.get_output_port(0), station.arm.controller.GetInputPort("q_desired"))
    builder.Connect(demux.get_output_port(1), station.arm.controller.GetInputPort("v_desired"))
    grip = builder.AddSystem(ConstantVectorSource([INEXACT.gripper.open_width]))
    builder.Connect(grip.get_output_port(), station.gripper_command_input)
    add_perturbation_source(builder, plant=station.arm.physical_plant, pushes=pushes)
    mode = LogVectorOutput(interaction.mode_port, builder, 0.001)
    tau = LogVectorOutput(interaction.observer.GetOutputPort("tau_external"), builder, 0.001)
    simulator = Simulator(builder.Build())
    station.seed_noise(simulator.get_mutable_context())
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
