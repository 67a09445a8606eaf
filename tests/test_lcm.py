"""The Sec. 3.3 controller over Drake's iiwa LCM interface, against the simulated station, on
DrakeLcm("memq://") only (no network): the station behind the LCM messages
(drake_dmp.station.make_hardware_sim), the robot's ports over LCM (make_station(scenario,
hardware=True)) and the controller (drake_dmp.controller.make_dmp_controller) on them, connected
by port names -- the pattern of experiments.iiwa_switching.over_lcm.build_over_lcm.

Lockstep: the hardware sim, the interface and the controller in ONE diagram under one Simulator,
sharing one LcmInterfaceSystem on one memq LCM. They share nothing else: the controller has its
own control plant and sees only lcmt_iiwa_status (through the interface); the hardware sim sees
only lcmt_iiwa_command. One simulator makes the run deterministic (memq is synchronous: a message
published at the end of a step is handled by the subscribers at that time, after its other
updates) at no extra AdvanceTo calls.

The scenario is the shipped "iiwa" (load_scenario("iiwa"): the iiwa 14 with its rigid gripper,
torque mode, an exact model, no torque noise), the scene the small one of test_controller
(robots.iiwa_two_side_mpgs): per side 12 minimum-jerk joint reaches of the iiwa (1.5 s) to that
side's goal (joint 1 at -+0.4 rad from the nominal posture), the query the grasp point at the
start; the plane y = 0; the start on the right (joint 1 at -0.1 rad); the cross-side push 30 N
towards +y at the palm for 0.5 s from 0.3 s. Directly the controller runs at the plant's 1 ms
(make_station + make_dmp_controller); over LCM at the 5 ms status period (its switcher and
control plant too) with a status hold. Values measured with Drake 1.51.1, numpy 2.4 over 3 s:

    run          switch to LOW / release   primitive 0 -> 1   final error to the side's goal
    direct free  none                      none               0.401 mrad (right)
    LCM free     none                      none               0.397 mrad (right)
    direct push  0.334 s / 1.013 s         0.510 s            0.968 mrad (left)
    LCM push     0.341 s / 1.016 s         0.536 s            1.215 mrad (left)

The LCM loop switches later by up to the status period plus the switcher's own 5 ms period and
the message's 1 ms delay (7 ms measured); the primitive can then be decided one query period
(30 ms) later. The bounds below are those plus a margin of about 1.2x on the errors.
"""

import logging
import sys
from pathlib import Path

import numpy as np
import pytest
from drake import lcmt_iiwa_command, lcmt_iiwa_status
from pydrake.lcm import DrakeLcm
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from drake_dmp import robots
from drake_dmp.analysis import switch_times
from drake_dmp.controller import DmpControllerConfig
from drake_dmp.kinematics import SerialChainKinematics
from drake_dmp.station import load_scenario as load_station_scenario  # (load_scenario: conftest's CLI fixture)
from drake_dmp.station import prime_hardware_sim, seed_station_noise, set_arm_positions
from drake_dmp.station_loop import add_station_loop
from drake_dmp.systems import make_simulator
from drake_dmp.systems.builders.lcm import IiwaLcmConfig
from drake_dmp.systems.lcm import IiwaCommandCheck, IiwaStatusCheck, LcmMessageError

sys.path.insert(0, str(Path(__file__).resolve().parent))
# The arm-only scene of test_controller.py (two goals, one start, the cross-side push).
from test_controller import GOALS, NOMINAL, P_WO, PUSH, Q_START  # noqa: F401

T_FINAL = 3.0
PERIOD = IiwaLcmConfig().status_period  # 5 ms
DROP = (0.6, 0.05)  # the status messages stamped in [0.600, 0.650) s are lost
SCENARIO = load_station_scenario("iiwa")  # the arm alone with its rigid gripper, exact model, no noise


@pytest.fixture(scope="module")
def loop_args():
    plant = MultibodyPlant(0.0)
    robots.add_iiwa(plant)
    plant.Finalize()
    kin = SerialChainKinematics(plant, frame_name=robots.IIWA_GRASP_FRAME)
    mpgs = robots.iiwa_two_side_mpgs(kin, goals=GOALS)
    return dict(mpgs=mpgs, initial_query=kin.fk(Q_START), q_start=Q_START)


def _controller_config(loop_args, **fields) -> DmpControllerConfig:
    """The Sec. 3.3 controller of the small scene (no grasp; ``fields``: the switcher, the status hold, ...)."""
    return DmpControllerConfig(frame_name=robots.IIWA_GRASP_FRAME, p_WO=P_WO.tolist(),
                               initial_query=[float(v) for v in loop_args["initial_query"]],
                               q_start=[float(v) for v in loop_args["q_start"]], **fields)


def _logs(sinks, context) -> dict:
    return {name: sink.FindLog(context) for name, sink in sinks.items()}


def _direct(loop_args, pushes):
    builder = DiagramBuilder()
    loop = add_station_loop(builder, scenario=SCENARIO, controller_config=_controller_config(loop_args),
                            mpgs=loop_args["mpgs"], pushes=pushes)
    station, controller = loop.station, loop.controller
    sinks = {"state": LogVectorOutput(station.GetOutputPort("iiwa.state"), builder, 0.001)}
    for name in ("mode", "primitive"):
        sinks[name] = LogVectorOutput(controller.GetOutputPort(name), builder, 0.001)
    simulator = make_simulator(builder.Build())
    context = simulator.get_mutable_context()
    set_arm_positions(station, context, q=Q_START)
    simulator.AdvanceTo(T_FINAL)
    logs = _logs(sinks, context)
    return {"x": logs["state"].data(), "t": logs["state"].sample_times(),
            "mode": switch_times(logs["mode"].sample_times(), logs["mode"].data()[0]),
            "primitive": switch_times(logs["primitive"].sample_times(), logs["primitive"].data()[0])}


def _build_over_lcm(lcm, *, scenario, controller_config, mpgs, pushes=(), config=None, drop=(), log_period=0.001,
                    station_log_period=0.001):
    """``station_loop.add_station_loop`` over LCM on ``scenario`` (the hardware sim and the interface, the
    controller at the status period with a status hold; ``drop``: status windows lost through a relay) and the
    test's loggers. Returns (diagram, parts: hardware_sim, interface, controller, relay, sinks)."""
    builder = DiagramBuilder()
    loop = add_station_loop(builder, scenario=scenario, controller_config=controller_config, mpgs=mpgs, pushes=pushes,
                            lcm=lcm, lcm_config=config, status_drop=drop)
    sim, interface, controller, relay = loop.station, loop.interface, loop.controller, loop.relay
    sinks = {"state": LogVectorOutput(sim.GetOutputPort("iiwa.state"), builder, station_log_period)}
    for name, (system, port) in {
            "mode": (controller, "mode"), "primitive": (controller, "primitive"), "hold": (controller, "hold"),
            "stale": (controller, "stale"), "q_command": (controller, "iiwa.position"),
            "torque_command": (controller, "iiwa.feedforward_torque")}.items():
        sinks[name] = LogVectorOutput(system.GetOutputPort(port), builder, log_period)
    if controller.HasOutputPort("wsg.position"):
        sinks["gripper_command"] = LogVectorOutput(controller.GetOutputPort("wsg.position"), builder, log_period)
        sinks["wsg_state"] = LogVectorOutput(interface.GetOutputPort("wsg.state_measured"), builder, log_period)
    return builder.Build(), {"hardware_sim": sim, "interface": interface, "controller": controller, "relay": relay,
                             "sinks": sinks}


def _lcm(loop_args, pushes, *, config=None, drop=(), t_final=T_FINAL, until=None):
    lcm = DrakeLcm("memq://")
    diagram, parts = _build_over_lcm(lcm, scenario=SCENARIO, controller_config=_controller_config(loop_args),
                                     mpgs=loop_args["mpgs"], pushes=pushes, config=config, drop=drop)
    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    set_arm_positions(parts["hardware_sim"], context, q=Q_START)
    prime_hardware_sim(parts["hardware_sim"], context, lcm=lcm)
    if until is not None:
        until(simulator, lcm)
    simulator.AdvanceTo(t_final)
    c = _logs(parts["sinks"], context)
    return {"x": c["state"].data(), "t": c["state"].sample_times(), "controller": c,
            "mode": switch_times(c["mode"].sample_times(), c["mode"].data()[0]),
            "primitive": switch_times(c["primitive"].sample_times(), c["primitive"].data()[0]),
            "parts": parts, "context": context}


def _error(run, side):
    return float(np.abs(run["x"][:7, -1] - GOALS[side]).max())


def test_push_free_and_cross_side_push_give_the_outcome_of_the_direct_diagram(loop_args):
    # Push-free: no switch, the right goal, the same final error to 0.1 mrad (0.401 / 0.397).
    direct, lcm = _direct(loop_args, []), _lcm(loop_args, [])
    assert direct["mode"] == [] and lcm["mode"] == [] and lcm["primitive"] == []
    assert _error(direct, 0) < 0.5e-3 and _error(lcm, 0) < 0.5e-3
    assert abs(_error(direct, 0) - _error(lcm, 0)) < 0.1e-3
    # No message was held back: the controller saw a status every period and never held.
    assert lcm["controller"]["hold"].data().max() == 0.0
    # Cross-side push: HIGH -> LOW -> HIGH once in both, the primitive 0 -> 1 once, the left goal.
    direct, lcm = _direct(loop_args, [PUSH]), _lcm(loop_args, [PUSH])
    for run in (direct, lcm):
        assert [(a, b) for _, a, b in run["mode"]] == [(0.0, 1.0), (1.0, 0.0)]
        assert [(a, b) for _, a, b in run["primitive"]] == [(0.0, 1.0)]
        assert _error(run, 1) < 1.5e-3 and _error(run, 0) > 0.79  # 0.968 / 1.215 mrad from the left goal
    (low_d, _, _), (release_d, _, _) = direct["mode"]
    (low_l, _, _), (release_l, _, _) = lcm["mode"]
    assert 0.0 <= low_l - low_d <= 2 * PERIOD  # 7 ms measured: the status period + the message delay
    assert abs(release_l - release_d) <= 2 * PERIOD  # 3 ms
    assert abs(lcm["primitive"][0][0] - direct["primitive"][0][0]) <= 0.03 + PERIOD  # 26 ms: one query period


def test_a_lost_status_holds_the_arm_and_says_so(loop_args, caplog):
    with caplog.at_level(logging.WARNING, logger="drake_dmp.lcm"):
        run = _lcm(loop_args, [], drop=[DROP])
    parts, c = run["parts"], run["controller"]
    assert parts["relay"].dropped == 10 and parts["relay"].dropped_utimes[0] == 600000  # 0.600 ... 0.645 s
    hold, stale, t = c["hold"].data()[0], c["stale"].data()[0], c["hold"].sample_times()
    (t_hold, _, _), (t_resume, _, _) = switch_times(t, hold)  # once on, once off
    # The last status (0.595 s) is seen at 0.600 s; more than 3 periods later (0.620 s) the
    # watchdog holds (logged one step later).
    assert DROP[0] + 3 * PERIOD < t_hold <= DROP[0] + 5 * PERIOD  # 0.621 s
    assert any("no iiwa status message" in r.getMessage() and "holding" in r.getMessage() for r in caplog.records)
    watchdog = parts["controller"].GetSubsystemByName("status_watchdog")
    assert watchdog.GetOutputPort("loss_count").Eval(watchdog.GetMyContextFromRoot(run["context"]))[0] == 1.0
    # The held position is the last measured one: the station's q at 0.595 s.
    k_hold = np.flatnonzero(hold > 0.5)
    k_last = int(np.searchsorted(run["t"], DROP[0] - PERIOD - 1e-9))
    q_hold = c["q_command"].data()[:, k_hold]  # the position the command carries
    assert np.abs(q_hold - run["x"][:7, [k_last]]).max() < 1e-12
    # While no status comes, the command is the held position and zero torque (the robot's
    # gravity compensation only): the controller does not push an arm it cannot see.
    blind = np.flatnonzero((hold > 0.5) & (stale > 0.5) & (t <= DROP[0] + DROP[1]))  # 0.621 ... 0.650 s
    assert blind.size >= 25 and np.all(c["torque_command"].data()[:, blind] == 0.0)
    # 20 periods of stiff hold on fresh measurements after the messages return, then the DMP
    # restarts where the arm is and the reach ends at its goal.
    assert DROP[0] + DROP[1] + 20 * PERIOD <= t_resume <= DROP[0] + DROP[1] + 23 * PERIOD  # 0.751 s
    assert _error(run, 0) < 1e-3  # 0.717 mrad
    # Safely: every joint stays below 75% of its velocity limit (largest 0.69, joint 3) --
    # without the watchdog (a timeout never reached) the controller pushes on from the stale
    # status and joints 3 and 5 exceed their limits (1.07x, 1.35x).
    limits = parts["hardware_sim"].GetSubsystemByName("station").GetSubsystemByName("plant").GetVelocityUpperLimits()
    window = (run["t"] >= DROP[0]) & (run["t"] < DROP[0] + 0.2)
    ratio = np.abs(run["x"][7:, window]).max(axis=1) / limits
    assert ratio.max() < 0.75
    blind_run = _lcm(loop_args, [], drop=[DROP], config=IiwaLcmConfig(timeout_periods=10 ** 6))
    assert blind_run["controller"]["hold"].data().max() == 0.0
    blind_ratio = np.abs(blind_run["x"][7:, window]).max(axis=1) / limits
    assert blind_ratio.max() > 1.2 and np.sum(blind_ratio > 1.0) >= 2


def test_a_malformed_status_over_lcm_is_rejected_naming_the_field_and_the_counts(loop_args):
    def inject(simulator, lcm):
        simulator.AdvanceTo(0.1)
        bad = lcmt_iiwa_status()
        bad.utime, bad.num_joints = 100000, 6
        for field in ("joint_position_measured", "joint_position_commanded", "joint_position_ipo",
                      "joint_velocity_estimated", "joint_torque_measured", "joint_torque_commanded",
                      "joint_torque_external"):
            setattr(bad, field, [0.0] * 6)
        lcm.Publish(channel="IIWA_STATUS", buffer=bad.encode())

    with pytest.raises(LcmMessageError, match=r"IIWA_STATUS message with utime 100000 .*num_joints = 6, expected 7"
                                              r".*joint_position_measured"):
        _lcm(loop_args, [], t_final=0.12, until=inject)


def _check_context(check, message, serializer):
    value = serializer.CreateDefaultValue()
    serializer.Deserialize(message.encode(), value)
    context = check.CreateDefaultContext()
    check.get_input_port(0).FixValue(context, value)
    return context


def test_the_message_checks_pass_good_messages_and_name_what_is_wrong():
    from pydrake.systems.lcm import _Serializer_

    status, command = _Serializer_[lcmt_iiwa_status](), _Serializer_[lcmt_iiwa_command]()
    check = IiwaStatusCheck(num_joints=7)
    # The subscriber's placeholder before any message passes, flagged as not received.
    context = _check_context(check, lcmt_iiwa_status(), status)
    assert check.GetOutputPort("received").Eval(context)[0] == 0.0
    good = lcmt_iiwa_status()
    good.utime, good.num_joints = 5000, 7
    for field in ("joint_position_measured", "joint_position_commanded", "joint_position_ipo",
                  "joint_velocity_estimated", "joint_torque_measured", "joint_torque_commanded",
                  "joint_torque_external"):
        setattr(good, field, [0.1 * i for i in range(7)])
    good.joint_position_ipo = [float("nan")] * 7  # the driver's NaN where the cabinet gives none: not used
    context = _check_context(check, good, status)
    assert check.GetOutputPort("received").Eval(context)[0] == 1.0
    check.GetOutputPort("lcmt_iiwa_status").EvalAbstract(context)  # passes
    good.joint_torque_external = [0.0, 0.0, float("inf"), 0.0, 0.0, 0.0, 0.0]
    with pytest.raises(LcmMessageError, match=r"joint_torque_external\[2\] = inf"):
        check.GetOutputPort("lcmt_iiwa_status").EvalAbstract(_check_context(check, good, status))
    check = IiwaCommandCheck(num_joints=7)
    bad = lcmt_iiwa_command()
    bad.utime, bad.num_joints, bad.joint_position, bad.num_torques, bad.joint_torque = 1000, 7, [0.0] * 7, 0, []
    with pytest.raises(LcmMessageError, match=r"IIWA_COMMAND .*num_torques = 0, expected 7.*joint_torque"):
        check.GetOutputPort("lcmt_iiwa_command").EvalAbstract(_check_context(check, bad, command))


def _saved_model(loop_args, directory):
    import dataclasses
    import json

    from drake_dmp.systems.grasp_sequence import GraspSequenceConfig

    for mpg, name in zip(loop_args["mpgs"], ("mpg_right.npz", "mpg_left.npz")):
        mpg.save(directory / name)
    box = [[[-10.0, -10.0, -10.0], [10.0, 10.0, 10.0]]] * 2
    (directory / "model.json").write_text(json.dumps({
        "p_WO": P_WO.tolist(), "query_bounds": box, "query_period": 0.03, "hysteresis": 0.03,
        "grasp_sequence": dataclasses.asdict(GraspSequenceConfig())}))
    return directory


def test_the_controller_command_line_waits_for_the_robot_and_says_what_is_missing(loop_args, load_scenario, tmp_path,
                                                                                   capsys):
    cli = load_scenario("iiwa_controller")
    with pytest.raises(SystemExit):  # usage errors before any work
        cli.main(["--lcm-url", "memq://"])
    assert "give --model DIR" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["--lcm-url", "memq://", "--model", str(tmp_path)])
    assert "missing ['mpg_right.npz', 'mpg_left.npz', 'model.json']" in capsys.readouterr().err
    model = _saved_model(loop_args, tmp_path)
    argv = ["--lcm-url", "memq://", "--model", str(model), "--wait", "0.05", "--realtime-rate", "0", "--duration",
            "0.1"]
    with pytest.raises(SystemExit, match=r"no lcmt_iiwa_status on IIWA_STATUS at memq:// within 0.05 s"):
        cli.main(argv, lcm=DrakeLcm("memq://"))
    # One status, then silence: the controller starts from it, waits for the next one and stops without commanding.
    lcm, commands = DrakeLcm("memq://"), []
    subscription = lcm.Subscribe(channel="IIWA_COMMAND", handler=commands.append)
    queued = lcm.Subscribe(channel="IIWA_STATUS", handler=lambda data: None)  # memq queues for subscribed channels
    status = lcmt_iiwa_status()
    status.utime, status.num_joints = 1, 7
    for field in ("joint_position_measured", "joint_position_commanded", "joint_position_ipo",
                  "joint_velocity_estimated", "joint_torque_measured", "joint_torque_commanded",
                  "joint_torque_external"):
        setattr(status, field, [0.0] * 7)
    status.joint_position_measured = Q_START.tolist()
    lcm.Publish(channel="IIWA_STATUS", buffer=status.encode())
    with pytest.raises(SystemExit, match="the status stopped after the first message"):
        cli.main(argv, lcm=lcm)
    lcm.HandleSubscriptions(0)
    assert commands == []  # nothing was commanded
    del subscription, queued


def test_on_the_grasp_station_the_arm_and_the_gripper_talk_lcm(loop_args):
    """The hardware sim of the grasp_station scenario (no arm controller in the station: its SimIiwaDriver applies
    the commanded torque) and the gripper on Drake's WSG messages, the controller with a grasp sequence on the
    interface: after 0.2 s the controller has the gripper's status (open: the station's open width), the sequencer
    commands it open (REACH) and the arm follows the controller's reference.
    (The grasp itself, direct against LCM with the trained small 3.3 config: tests/test_lcm_station.py.)"""
    from drake_dmp.station import gripper_open_width
    from drake_dmp.systems.grasp_sequence import GraspSequenceConfig

    scenario = load_station_scenario("grasp_station")
    open_width = gripper_open_width(scenario)
    lcm = DrakeLcm("memq://")
    diagram, parts = _build_over_lcm(
        lcm, scenario=scenario, mpgs=loop_args["mpgs"], log_period=0.005,
        controller_config=_controller_config(loop_args, grasp=GraspSequenceConfig(open_command=open_width,
                                                                                  closed_command=0.0)))
    sim, interface, controller = parts["hardware_sim"], parts["interface"], parts["controller"]
    station = sim.GetSubsystemByName("station")
    for system, names in ((sim, ("iiwa.command_subscriber", "wsg.command_subscriber", "wsg.status_publisher")),
                          (interface, ("iiwa.status_subscriber", "wsg.command_publisher", "wsg.status_subscriber")),
                          (controller, ("grasp_sequencer",)), (station, ("iiwa.driver", "outcome_monitor"))):
        for name in names:
            assert system.HasSubsystemNamed(name), name
    assert not station.HasSubsystemNamed("controller")  # the only impedance law is the controller's, over LCM
    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    set_arm_positions(sim, context, q=Q_START)
    seed_station_noise(sim, context, seed=scenario.arm.torque_noise.seed)
    prime_hardware_sim(sim, context, lcm=lcm)
    simulator.AdvanceTo(0.2)
    logs = _logs(parts["sinks"], simulator.get_context())
    width = logs["wsg_state"].data()[0]
    assert width[0] == 0.0 and abs(width[-1] - open_width) < 1e-3  # the WSG status came
    assert logs["gripper_command"].data()[0, -1] == open_width  # REACH: open
    # The arm follows the reference the controller sends (the station logs every 1 ms, the controller every 5 ms):
    # 2.0 mrad at most while it has moved 5.3 mrad.
    x, q_command = logs["state"].data(), logs["q_command"].data()
    assert np.abs(x[:7, ::5] - q_command).max() < 2.5e-3 and np.abs(x[:7, -1] - Q_START).max() > 4e-3


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_the_watchdog_and_the_hold_follow_the_non_finite_rule():
    """A NaN on any input port of StatusWatchdog / HoldReference is a NonFiniteInputError naming the port, once the
    port is read: the planner's references and gains while not holding, the held position and the staleness while
    holding (the other ones are then not read: documented)."""
    from pydrake.systems.analysis import Simulator

    from drake_dmp.systems._ports import NonFiniteInputError
    from drake_dmp.systems.lcm import HoldReference, StatusWatchdog

    nominal = {"time_measured": [0.0], "position_measured": np.zeros(7), "received": [1.0], "q_desired": np.zeros(7),
               "v_desired": np.zeros(7), "stiffness": np.ones(7), "damping": np.ones(7), "stale": [1.0],
               "q_hold": np.zeros(7)}
    holding = {"hold": [1.0], "stale": [1.0], "q_hold": [1.0]}  # the ports read while holding
    for make in (lambda: StatusWatchdog(num_joints=7), lambda: HoldReference(stiffness_hold=np.ones(7),
                                                                             damping_hold=np.ones(7))):
        names = [make().get_input_port(i).get_name() for i in range(make().num_input_ports())]
        for bad_port in names:
            system = make()
            context = system.CreateDefaultContext()
            for name in names:
                value = np.array(nominal.get(name, holding.get(bad_port, [0.0])), dtype=float)
                if name == "hold":
                    value = np.array(holding.get(bad_port, [0.0]))
                if name == bad_port:
                    value[-1] = np.nan
                system.GetInputPort(name).FixValue(context, value)
            with pytest.raises(NonFiniteInputError, match=f"'{bad_port}'"):
                Simulator(system, context).AdvanceTo(0.03)  # the watchdog holds after 15 ms: reads q then
                for i in range(system.num_output_ports()):
                    system.get_output_port(i).Eval(context)
