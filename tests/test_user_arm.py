"""Your own arm through the public builders: an arm model the project does not ship
(``tests/models/test_arm3.urdf``, a 3-joint yaw-pitch-pitch arm that exists only for these
tests) loaded by path, with the default-gain rule, a GPR -> DMP chain and the stiffness switcher.

Bounds were measured with Drake 1.51.1 (values in the comments).
"""

from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

import drake_dmp as dd
from drake_dmp.systems.builders import (
    ClosedLoopHandles, USER_ARM_NATURAL_FREQUENCY, USER_ARM_SATURATION_ERROR, add_arm_with_impedance_control,
    add_dmp_chain, add_interaction_control, add_loggers, advance_until, default_joint_gains, make_simulator,
    set_arm_state, user_arm_gains)
from drake_dmp.systems.control import StiffnessSwitcherConfig
from drake_dmp.systems.sources import PushConfig, add_perturbation_source

ARM = Path(__file__).parent / "models" / "test_arm3.urdf"
START = np.array([0.0, 0.3, 0.6])


def _database():
    """12 minimum-jerk joint-space reaches; the query is the goal's (yaw, pitch2, pitch3)."""
    rng = np.random.default_rng(3)
    examples = []
    for _ in range(12):
        goal = START + rng.uniform([-0.6, -0.3, -0.5], [0.6, 0.3, 0.5])
        t = np.linspace(0.0, 1.2, 601)
        y, yd, ydd = dd.minimum_jerk(START, goal, duration=1.2, t=t)
        examples.append(dd.Example(query=goal, t=t, y=y, yd=yd, ydd=ydd))
    return dd.TrajectoryDatabase(examples)


@pytest.fixture(scope="module")
def mpg():
    return dd.MPG.fit(_database(), n_basis=10)


def test_user_arm_loads_by_path_with_the_documented_gain_rule():
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot=ARM)
    assert arm.num_joints == 3 and arm.robot == str(ARM)
    plant = arm.plant
    context = plant.CreateDefaultContext()
    M = plant.CalcMassMatrix(context)
    gains = default_joint_gains(plant, robot=str(ARM))
    expected = np.diag(M) * (2 * np.pi * USER_ARM_NATURAL_FREQUENCY) ** 2
    limits = np.array([60.0, 60.0, 30.0]) / USER_ARM_SATURATION_ERROR
    np.testing.assert_allclose(gains.stiffness, np.minimum(expected, limits), rtol=1e-12)
    # Critical damping 2 sqrt(K m) (the time-step cap does not bind on this arm at 1 ms).
    np.testing.assert_allclose(gains.damping, 2 * np.sqrt(np.asarray(gains.stiffness) * np.diag(M)), rtol=1e-9)
    assert gains == user_arm_gains(plant)


def test_user_arm_errors_name_the_problem(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such model file"):
        add_arm_with_impedance_control(DiagramBuilder(), robot=tmp_path / "missing.urdf")
    with pytest.raises(ValueError, match="one of .* or the path of a URDF/SDF"):
        add_arm_with_impedance_control(DiagramBuilder(), robot="my_arm")
    # An arm with an unactuated joint: the controller needs one actuator per joint.
    text = ARM.read_text()
    start = text.index('<transmission name="t3">')
    end = text.index("</transmission>", start) + len("</transmission>")
    bad = tmp_path / "unactuated.urdf"
    bad.write_text(text[:start] + text[end:])
    with pytest.raises(ValueError, match="2 actuators for 3 joints"):
        add_arm_with_impedance_control(DiagramBuilder(), robot=bad)


def test_user_arm_tracks_a_generalized_dmp(mpg):
    query = START + np.array([0.3, -0.2, 0.25])  # inside the demonstrations, not one of them
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot=ARM)
    chain = add_dmp_chain(builder, arm=arm, mpg=mpg, query=query)
    handles = ClosedLoopHandles(arm=arm, chain=chain)
    handles.loggers.update(add_loggers(builder, handles))
    diagram = builder.Build()
    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    set_arm_state(arm, context, q=START)
    advance_until(simulator, t_final=2.0)
    logs = handles.logs(context)
    q = logs["state"].data()[:3]
    q_desired = logs["q_desired"].data()
    n = min(q.shape[1], q_desired.shape[1])
    tracking = np.max(np.abs(q[:, :n] - q_desired[:, :n]))
    final = np.max(np.abs(q[:, -1] - query))
    # Measured: the generalized goal is the query to 1.4e-6 rad (the demonstrated goal is the
    # query, a function the GPR interpolates well); tracking error 0.041 rad on the yaw joint,
    # whose default stiffness is only 2.1 N m/rad (the rule takes the inertia at q = 0, the arm
    # straight up), 0.001 and 0.005 rad on the pitch joints; final error 0.78 mrad after 2 s.
    assert np.max(np.abs(mpg.query(query).g - query)) < 1.71e-6
    assert tracking < 0.05
    assert final < 9.4e-4


@pytest.mark.parametrize("pushed", [False, True])
def test_user_arm_switches_stiffness_under_interaction_control(mpg, pushed):
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot=ARM, constant_gains=False)
    gains = user_arm_gains(arm.plant)
    low = [0.1 * k for k in gains.stiffness]
    config = StiffnessSwitcherConfig(stiffness_high=gains.stiffness, damping_high=gains.damping,
                                     stiffness_low=low, damping_low=[0.3 * d for d in gains.damping])
    interaction = add_interaction_control(builder, arm=arm, switcher_config=config, observer_gain=50.0)
    chain = add_dmp_chain(builder, arm=arm, mpg=mpg, query=START + np.array([0.2, 0.1, -0.2]),
                          restart_port=interaction.mode_port)
    if pushed:  # 30 N sideways at the tool tip, 0.5 s to 0.9 s
        add_perturbation_source(builder, plant=arm.plant, pushes=[PushConfig(
            body_name="link3", t_start=0.5, duration=0.4, force_W=[0.0, 30.0, 0.0], p_BoBq_B=[0.0, 0.0, 0.24],
            ramp=0.05)])
    handles = ClosedLoopHandles(arm=arm, chain=chain, interaction=interaction)
    handles.loggers.update(add_loggers(builder, handles))
    diagram = builder.Build()
    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    set_arm_state(arm, context, q=START)
    advance_until(simulator, t_final=2.0)
    log = handles.logs(context)["mode"]
    t, mode = log.sample_times(), log.data()[0]
    if not pushed:
        # The observer's residual stays below the threshold: the arm stays stiff.
        assert np.all(mode == 0)
        return
    # Measured: the estimated torque peaks at 7.9 / 8.6 / 2.3 N m (yaw, pitch, pitch); LOW from
    # 0.575 s (75 ms into the push, its norm crossing 8 N m) to 1.083 s (the torque falls below
    # 4 N m in the ramp-down that starts at 0.85 s, plus the 0.2 s release dwell), then HIGH.
    low = t[mode == 1]
    assert low.size > 0
    assert 0.55 < low[0] < 0.6
    assert 1.05 < low[-1] < 1.12
    assert mode[-1] == 0


def test_plant_starts_where_the_dmp_starts(mpg):
    """Without set_arm_state the plant's default positions are the generalized start y0, so
    the arm does not jump from q = 0."""
    query = START + np.array([-0.2, 0.1, 0.1])
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot=ARM)
    add_dmp_chain(builder, arm=arm, mpg=mpg, query=query)
    diagram = builder.Build()
    simulator = make_simulator(diagram)
    simulator.Initialize()  # the sampled GPR holds its first plan from here on
    context = simulator.get_context()
    q0 = arm.plant.GetPositions(arm.plant.GetMyContextFromRoot(context))
    np.testing.assert_allclose(q0, mpg.query(query).y0, atol=1e-12)
    # The demonstrations all start at START, so the generalized start is START (the GPR mean
    # of a constant; measured exactly 0 difference).
    np.testing.assert_allclose(q0, START, atol=1e-9)
    # The first commanded torque is then gravity compensation alone (measured 0, -1.60,
    # -0.55 N m); from q = 0 the stiffness would add K (y0 - 0), 28 N m on joint 2.
    controller = diagram.GetSubsystemByName("controller")
    u = controller.GetOutputPort("actuation_unclamped").Eval(controller.GetMyContextFromRoot(context))
    assert np.all(np.abs(u) < 1.92)  # measured 1.60 N m


def test_start_plant_at_rejects_a_start_outside_the_limits():
    from drake_dmp.systems.builders import start_plant_at

    arm = add_arm_with_impedance_control(DiagramBuilder(), robot=ARM)
    with pytest.raises(ValueError, match="joint joint2 is outside its limits"):
        start_plant_at(arm, q=[0.0, 2.5, 0.0])
    with pytest.raises(ValueError, match="3 finite numbers"):
        start_plant_at(arm, q=[0.0, np.nan, 0.0])


def test_loggers_without_handles_are_named_after_their_signals(mpg):
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot=ARM)
    chain = add_dmp_chain(builder, arm=arm, mpg=mpg, query=START)
    sinks = add_loggers(builder, arm=arm, chain=chain, publish_period=0.01)
    again = add_loggers(builder, arm=arm, publish_period=0.01)  # a second set keeps Drake's names
    diagram = builder.Build()
    assert set(sinks) == {"state", "actuation", "stiffness", "query", "dmp_params", "variance", "q_desired",
                          "v_desired"}
    for name, sink in sinks.items():
        assert diagram.GetSubsystemByName(f"log_{name}") is sink
    assert again["state"].get_name() != "log_state"
    with pytest.raises(ValueError, match="give handles or arm="):
        add_loggers(DiagramBuilder())


def test_named_signals_of_the_closed_loop(mpg, tmp_path):
    """The builders name every logged entry; the logs round-trip through npz."""
    from drake_dmp.analysis import NamedSignals, tracking_error

    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot=ARM)
    chain = add_dmp_chain(builder, arm=arm, mpg=mpg, query=START + 0.1)
    handles = ClosedLoopHandles(arm=arm, chain=chain)
    handles.loggers.update(add_loggers(builder, handles))
    diagram = builder.Build()
    simulator = make_simulator(diagram)
    advance_until(simulator, t_final=0.5)
    names = handles.signal_names()
    assert names["state"] == ["joint1", "joint2", "joint3", "joint1_dot", "joint2_dot", "joint3_dot"]
    assert names["dmp_params"][:4] == ["tau", "g[0]", "g[1]", "g[2]"] and names["dmp_params"][-1] == "w[9, 2]"
    signals = handles.named_signals(simulator.get_context())
    raw = handles.logs(simulator.get_context())["state"]
    np.testing.assert_array_equal(signals["state"]["joint2"], raw.data()[1])
    np.testing.assert_array_equal(signals["q_desired"].t, handles.logs(simulator.get_context())["q_desired"].sample_times())
    path = signals["state"].save(tmp_path / "state.npz")
    assert NamedSignals.load(path) == signals["state"]
    # The tracking error from the named logs equals the one computed from the raw arrays.
    error = tracking_error(signals["state"].select(["joint1", "joint2", "joint3"]), signals["q_desired"])
    raw_q, raw_qd = raw.data()[:3], handles.logs(simulator.get_context())["q_desired"].data()
    np.testing.assert_allclose(error.max, np.max(np.abs(raw_q - raw_qd), axis=1), rtol=1e-12)
    assert error.names == ("joint1", "joint2", "joint3")


@pytest.mark.parametrize("text, full, message", [
    ("quick:\n  query_perod: 0.05\n", False, r"c\.yaml: ClosedLoopConfig\.query_perod: .*unknown"),
    ("quick:\n  robot: iiwa\n  query_period: abc\n", False, r"c\.yaml: ClosedLoopConfig\.query_period: .*'abc'"),
    ("robot: [1]\n", False, r"c\.yaml: ClosedLoopConfig\.robot: "),
    ("quick: {}\n", True, r"c\.yaml has no 'full' entry \(it has \['quick'\]\)"),
    ("a: [\n", False, r"c\.yaml: not readable YAML"),
])
def test_yaml_config_errors_name_the_file_and_the_key(tmp_path, text, full, message):
    """Issue 15: a YAML error names the file and the key (the scenario CLIs turn it into a
    one-line usage error)."""
    from drake_dmp.config import load_sized_config
    from drake_dmp.systems import ClosedLoopConfig

    path = tmp_path / "c.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_sized_config(ClosedLoopConfig, path, full=full)


def test_stiffness_mode_enum_equals_the_logged_mode(mpg):
    """StiffnessMode.HIGH / LOW compare equal to the logged mode values."""
    from drake_dmp.analysis import switch_times
    from drake_dmp.systems import StiffnessMode

    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot=ARM, constant_gains=False)
    gains = user_arm_gains(arm.plant)
    config = StiffnessSwitcherConfig(stiffness_high=gains.stiffness, damping_high=gains.damping,
                                     stiffness_low=[0.1 * k for k in gains.stiffness],
                                     damping_low=[0.3 * d for d in gains.damping])
    interaction = add_interaction_control(builder, arm=arm, switcher_config=config)
    chain = add_dmp_chain(builder, arm=arm, mpg=mpg, query=START + 0.1, restart_port=interaction.mode_port)
    add_perturbation_source(builder, plant=arm.plant, pushes=[PushConfig(
        body_name="link3", t_start=0.3, duration=0.4, force_W=[0.0, 30.0, 0.0], p_BoBq_B=[0.0, 0.0, 0.24],
        ramp=0.05)])
    handles = ClosedLoopHandles(arm=arm, chain=chain, interaction=interaction)
    handles.loggers.update(add_loggers(builder, handles))
    simulator = make_simulator(builder.Build())
    advance_until(simulator, t_final=1.5)
    mode = handles.named_signals(simulator.get_context())["mode"]
    switches = switch_times(mode.t, mode["mode"])
    assert [(a, b) for _, a, b in switches] == [(StiffnessMode.HIGH, StiffnessMode.LOW),
                                                (StiffnessMode.LOW, StiffnessMode.HIGH)]
    assert StiffnessMode(int(mode["mode"][-1])) is StiffnessMode.HIGH
