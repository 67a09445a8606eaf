"""drake_dmp.controller.make_dmp_controller: the Sec. 3.3 controller as one diagram, connected by port
names to the station of the arm-alone scenario (``load_scenario("iiwa")``), with a small two-MPG database
(robots.iiwa_two_side_mpgs; no experiment code).

The database: per side 12 minimum-jerk joint reaches of the iiwa (1.5 s) from starts around the
nominal posture (joint 1 at -+0.05 .. 0.25 rad, joints 2 and 4 +-0.1 rad) to that side's goal
(joint 1 at -+0.4 rad); the query is the grasp point at the start. The plane is y = 0 (right:
y < 0, MPG 0). The arm starts on the right (joint 1 at -0.1 rad, grasp point at y = -7 cm) and
is pushed at the palm towards +y with 30 N for 0.5 s from 0.3 s. Values measured with Drake
1.51, numpy 2.4: LOW at 0.334 s, released at 1.013 s, grasp point pushed to y = 0.483 m, primitive
0 -> 1 at 0.51 s, the configuration 0.59e-3 rad from the left goal when the GraspSequencer closes the
gripper (2.74 s: the DMP's phase below 0.1, slower than 2 cm/s, HIGH), the lift 0.3 s later raises the
grasp point by 101 mm; a single DMP generalized at the start (variant single_restart) ends 3.1e-4
rad from the right goal. The run is seeded: the bounds are about 1.2x the measured values. (The
physical grasp, with an object in the plant, is tested in tests/test_iiwa_switching.py.)
"""

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from drake_dmp import robots
from drake_dmp.analysis import switch_times
from drake_dmp.controller import DmpControllerConfig, make_dmp_controller
from drake_dmp.kinematics import SerialChainKinematics
from drake_dmp.station import load_scenario, make_arm_control_plant, set_arm_positions
from drake_dmp.station_loop import add_station_loop
from drake_dmp.systems import PushConfig, make_simulator
from drake_dmp.systems.grasp_sequence import GraspSequenceConfig

NOMINAL = np.array(robots.IIWA_NOMINAL_POSITIONS)
GOALS = [NOMINAL + [-0.4, 0, 0, 0, 0, 0, 0], NOMINAL + [0.4, 0, 0, 0, 0, 0, 0]]  # right, left
Q_START = NOMINAL + [-0.1, 0, 0, 0, 0, 0, 0]
P_WO = np.array([0.74, 0.0, 0.42])
PUSH = PushConfig(body_name="iiwa_link_7", t_start=0.3, duration=0.5, force_W=[0.0, 30.0, 0.0],
                  p_BoBq_B=[0.0, 0.0, 0.08], ramp=0.05)
STEP = 0.001
GRASP = GraspSequenceConfig(lift_W=[0.0, 0.0, 0.10], lift_duration=1.0, close_duration=0.3)
#: What a run logs: name -> ("station" | "controller" | "perturbation", output port).
LOGGED = {"state": ("station", "iiwa.state_estimated"), "tau_external": ("station", "iiwa.torque_external"),
          "mode": ("controller", "mode"), "q_desired": ("controller", "q_desired"),
          "primitive": ("controller", "primitive"), "active": ("controller", "active"),
          "query_used": ("controller", "query_used"), "gripper_command": ("controller", "wsg.position"),
          "stage": ("controller", "stage"), "phase": ("controller", "phase"), "q_command": ("controller", "iiwa.position"),
          "dmp_params": ("controller", "dmp_params"), "force_W": ("perturbation", "force_W")}


@pytest.fixture(scope="module")
def kin():
    plant = MultibodyPlant(0.0)
    robots.add_iiwa(plant)
    plant.Finalize()
    return SerialChainKinematics(plant, frame_name=robots.IIWA_GRASP_FRAME)


@pytest.fixture(scope="module")
def mpgs(kin):
    return robots.iiwa_two_side_mpgs(kin, goals=GOALS)


def _config(kin, **options) -> DmpControllerConfig:
    return DmpControllerConfig(p_WO=P_WO.tolist(), initial_query=kin.fk(Q_START).tolist(), q_start=Q_START.tolist(),
                               grasp=GRASP, **options)


def _build(kin, mpgs, **options):
    scenario = load_scenario("iiwa")
    builder = DiagramBuilder()
    loop = add_station_loop(builder, scenario=scenario, controller_config=_config(kin, **options), mpgs=mpgs,
                            pushes=[PUSH])
    station, controller, source, connected = loop.station, loop.controller, loop.perturbation, loop.connected
    systems = {"station": station, "controller": controller, "perturbation": source}
    sinks = {name: LogVectorOutput(systems[system].GetOutputPort(port), builder, STEP)
             for name, (system, port) in LOGGED.items()}
    return builder.Build(), station, controller, sinks, connected


def _run(kin, mpgs, t_final=2.6, **options):
    diagram, station, controller, sinks, _ = _build(kin, mpgs, **options)
    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    set_arm_positions(station, context, q=Q_START)
    simulator.AdvanceTo(t_final)
    logs = {name: sink.FindLog(context).data() for name, sink in sinks.items()}
    return controller, sinks["mode"].FindLog(context).sample_times(), logs


@pytest.fixture(scope="module")
def switching(kin, mpgs):
    return _run(kin, mpgs, t_final=4.1)


def test_the_controller_holds_the_documented_systems_and_connects_by_name(kin, mpgs):
    diagram, station, controller, _, connected = _build(kin, mpgs)
    for name in ("switcher", "end_effector", "primitive_selector", "gpr_query", "dmp", "grasp_sequencer",
                 "controller", "measured_state"):
        assert controller.HasSubsystemNamed(name), name
    assert station.HasSubsystemNamed("iiwa.observer") and diagram.HasSubsystemNamed("perturbation_source")
    gpr, dmp = controller.GetSubsystemByName("gpr_query"), controller.GetSubsystemByName("dmp")
    assert gpr.mpgs == mpgs and dmp.HasInputPort("restart")
    # The arm alone has no gripper: the controller's wsg.position finds no partner and stays unconnected.
    assert sorted(connected) == ["iiwa.feedforward_torque", "iiwa.position_measured", "iiwa.torque_external",
                                 "iiwa.velocity_estimated"]
    outputs = {controller.get_output_port(i).get_name() for i in range(controller.num_output_ports())}
    assert outputs >= {"iiwa.position", "iiwa.feedforward_torque", "wsg.position", "mode", "stiffness", "damping",
                       "primitive", "active", "query_used", "dmp_params", "variance", "q_desired", "v_desired",
                       "phase", "p_WE", "v_WE", "stage"}
    continuing = make_dmp_controller(_config(kin, variant="single_continue"), mpgs=mpgs,
                                     control_plant=make_arm_control_plant(load_scenario("iiwa")))
    assert not continuing.GetSubsystemByName("dmp").HasInputPort("restart")
    with pytest.raises(ValueError, match="variant must be one of"):
        make_dmp_controller(_config(kin, variant="switching"), mpgs=mpgs,
                            control_plant=make_arm_control_plant(load_scenario("iiwa")))


def test_a_push_across_switches_the_primitive_and_the_dmp_restarts_on_release(kin, switching):
    _, t, logs = switching
    mode, x, q_desired = logs["mode"][0], logs["state"], logs["q_desired"]
    (t_low, _, _), (t_release, _, _) = switch_times(t, mode)  # HIGH -> LOW -> HIGH, once
    assert PUSH.t_start < t_low < PUSH.t_start + 0.06  # measured 0.334 s
    assert PUSH.t_start + PUSH.duration < t_release < PUSH.t_start + PUSH.duration + 0.4  # measured 1.013 s
    # Pushed across (y = 0.48 m), beyond the hysteresis: primitive 0 -> 1 once, while LOW; the
    # query system holds the left MPG's movement from then on.
    p = kin.fk(x[:7].T)
    assert p[0, 1] < -0.05 and p[:, 1].max() > 0.40  # measured 0.483 m
    switches = switch_times(t, logs["primitive"][0])
    assert [(a, b) for _, a, b in switches] == [(0.0, 1.0)] and t_low < switches[0][0] < t_release
    assert logs["active"][0][0] == 0.0 and logs["active"][0][-1] == 1.0
    assert len(switch_times(t, logs["query_used"][1])) >= 18  # re-generalized every 0.03 s while LOW: 22
    # While LOW the DMP is held at the previous step's measured q (q - h v, exactly) ...
    low = np.flatnonzero(mode > 0.5)[5:]
    assert np.abs(q_desired[:, low] - (x[:7, low] - STEP * x[7:, low])).max() < 1e-12
    # ... and restarts from there on release: the reference leaves the measured state smoothly,
    k = int(np.searchsorted(t, t_release))
    assert np.abs(q_desired[:, k] - x[:7, k]).max() < 3.0e-4  # measured 2.45e-4 rad
    # to the left goal; the gripper closes at the end of the reach (the DMP's phase below 0.1, slower
    # than 2 cm/s, HIGH: measured at 2.741 s, 0.59e-3 rad from the left goal; the right goal is 0.80 rad away),
    stages = switch_times(t, logs["stage"][0])
    assert [(a, b) for _, a, b in stages] == [(0, 1), (1, 2), (2, 3)]
    (t_close, _, _), (t_lift, _, _), (t_hold, _, _) = stages
    k_close = int(np.searchsorted(t, t_close))
    assert 2.4 < t_close < 3.2 and logs["phase"][0][k_close] < GRASP.phase_end
    assert np.abs(x[:7, k_close] - GOALS[1]).max() < 0.75e-3 and np.abs(x[:7, k_close] - GOALS[0]).max() > 0.66
    assert abs(t_lift - t_close - GRASP.close_duration) < 0.011 and abs(t_hold - t_lift - GRASP.lift_duration) < 0.011
    gripper = logs["gripper_command"][0]
    assert np.all(gripper[t < t_close] == 0.0) and np.all(gripper[t > t_close + 0.01] == 1.0)
    # then lifts the grasp point 10 cm (world z: the planned lift by the IK, to its 1e-10 m tolerance) and
    # holds; the arm follows (measured 101.4 mm up, 0.3 mm sideways, 60 ms into the hold).
    k_lift = int(np.searchsorted(t, t_lift))
    planned = kin.fk(logs["q_command"][:, -1]) - kin.fk(logs["q_command"][:, k_lift])
    np.testing.assert_allclose(planned, GRASP.lift_W, atol=1e-8)
    lift = p[-1] - p[k_lift]
    assert abs(lift[2] - 0.10) < 2.0e-3 and np.linalg.norm(lift[:2]) < 1.0e-3


def test_a_single_dmp_generalized_once_returns_to_its_side(kin, mpgs):
    _, t, logs = _run(kin, mpgs, variant="single_restart")
    x = logs["state"]
    assert len(switch_times(t, logs["mode"][0])) == 2  # pushed and released as before
    assert kin.fk(x[:7].T)[:, 1].max() > 0.40  # pushed across as far (measured 0.483 m) ...
    assert not switch_times(t, logs["primitive"][0]) and np.all(logs["active"][0] == 0.0)  # ... no switch
    assert np.ptp(logs["query_used"], axis=1).max() == 0.0  # the start's plan only
    assert np.abs(x[:7, -1] - GOALS[0]).max() < 3.8e-4  # measured 3.1e-4 rad from the right goal


def test_a_dmp_that_is_not_held_keeps_running_while_pushed(kin, mpgs):
    _, t, logs = _run(kin, mpgs, variant="single_continue", t_final=1.5)
    mode, x, q_desired = logs["mode"][0], logs["state"], logs["q_desired"]
    low = np.flatnonzero(mode > 0.5)
    assert low.size > 560  # measured 681 samples
    # The plan runs on (it moves while LOW) and pulls the arm: pushed by 30 N it gets to
    # y = 0.12 m, not 0.48 m (measured).
    assert np.abs(np.diff(q_desired[:, low], axis=1)).max() > 3.3e-4  # measured 4.04e-4 rad
    assert np.abs(q_desired[:, low[-1]] - x[:7, low[-1]]).max() > 0.148  # measured 0.178 rad
    assert kin.fk(x[:7].T)[:, 1].max() < 0.15  # measured 0.124 m


def test_errors_name_the_argument(kin, mpgs):
    plant = make_arm_control_plant(load_scenario("iiwa"))
    with pytest.raises(ValueError, match="make_dmp_controller: mpgs must be two MPGs"):
        make_dmp_controller(_config(kin), mpgs=mpgs[:1], control_plant=plant)
    with pytest.raises(ValueError, match="make_dmp_controller: config.q_start"):
        make_dmp_controller(DmpControllerConfig(p_WO=P_WO.tolist(), initial_query=kin.fk(Q_START).tolist(),
                                                q_start=Q_START[:6].tolist()), mpgs=mpgs, control_plant=plant)
    with pytest.raises(ValueError, match="make_dmp_controller: config.initial_query"):
        make_dmp_controller(DmpControllerConfig(p_WO=P_WO.tolist(), q_start=Q_START.tolist()), mpgs=mpgs,
                            control_plant=plant)
    with pytest.raises(ValueError, match="the control plant must be discrete"):
        make_dmp_controller(_config(kin), mpgs=mpgs, control_plant=robots.make_iiwa_control_plant(time_step=0.0))


def test_the_goal_only_variant_is_the_single_dmp_without_its_forcing_term(kin, mpgs):
    """goal_only: the start's plan of single_restart (same tau, g, y0) with every weight zero (GoalOnlyMPG)."""
    _, _, single = _run(kin, mpgs, variant="single_restart", t_final=0.05)
    _, t, goal = _run(kin, mpgs, variant="goal_only", t_final=0.05)
    head = 1 + 2 * 7  # [tau, g, y0]
    np.testing.assert_array_equal(goal["dmp_params"][:head], single["dmp_params"][:head])
    assert np.all(goal["dmp_params"][head:] == 0.0) and np.abs(single["dmp_params"][head:]).max() > 1.0
    assert np.abs(goal["q_desired"][:, -1] - single["q_desired"][:, -1]).max() > 1e-4  # the forcing term differs
