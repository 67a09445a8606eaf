"""Tests of drake_dmp.systems.builders: closed loops of robot + controller + GPR -> DMP chain.

The bounds were measured with Drake 1.51.1 (the measured values are in the comments; the runs are
seeded) and set about 1.2x above them (round-off-level values: a measured absolute tolerance).
"""

import dataclasses

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

import drake_dmp as dd
from drake_dmp import robots
from drake_dmp.systems.builders import (
    HOAP3_NOMINAL_POSITIONS, ClosedLoopConfig, ClosedLoopHandles, JointGains,
    add_arm_with_impedance_control, add_dmp_chain, add_interaction_control, add_loggers,
    build_closed_loop, default_joint_gains, make_simulator, set_arm_state)
from drake_dmp.robots import IIWA_NOMINAL_POSITIONS
from drake_dmp.systems.gains import default_iiwa_switcher_config
from drake_dmp.systems.sources import PushConfig, add_perturbation_source

H = 0.001
N_BASIS = 10
RATE_HZ = 500.0


def _grid(shape, lo, hi):
    """Points of a grid in the box [lo, hi] and their coordinates u in [-1, 1]^3."""
    axes = [np.linspace(-1.0, 1.0, k) for k in shape]
    u = np.stack([a.ravel() for a in np.meshgrid(*axes, indexing="ij")], axis=1)
    lo, hi = np.asarray(lo), np.asarray(hi)
    return lo + (u + 1.0) * 0.5 * (hi - lo), u


def _reaches(queries, u, *, start, goal_of, duration_of):
    examples = []
    for q, uu in zip(queries, u):
        duration = duration_of(uu)
        t = np.linspace(0.0, duration, int(round(duration * RATE_HZ)) + 1)
        y, yd, ydd = dd.minimum_jerk(start, goal_of(uu), duration=duration, t=t)
        examples.append(dd.Example(query=q, t=t, y=y, yd=yd, ydd=ydd))
    return dd.TrajectoryDatabase(examples)


# HOAP-3: 12 reaches (3 x 2 x 2 targets in the paper's test box) from one start configuration,
# goals inside the joint limits and a smooth function of the target.
HOAP3_LO, HOAP3_HI = [0.10, -0.19, 0.08], [0.16, -0.07, 0.20]
HOAP3_QUERY = np.array([0.125, -0.12, 0.15])


def _hoap3_goal(u):
    ux, uy, uz = u
    return np.array([-0.2 + 0.4 * uz + 0.1 * ux * uz + 0.1 * np.sin(uy),
                     -0.5 + 0.2 * np.tanh(1.2 * uy) + 0.1 * ux,
                     0.2 * np.sin(0.8 * uy + 0.4 * uz),
                     -1.2 + 0.3 * ux + 0.1 * uy ** 2 - 0.1 * uz ** 2])


@pytest.fixture(scope="module")
def hoap3_mpg():
    queries, u = _grid((3, 2, 2), HOAP3_LO, HOAP3_HI)
    db = _reaches(queries, u, start=np.asarray(HOAP3_NOMINAL_POSITIONS), goal_of=_hoap3_goal,
                  duration_of=lambda uu: 1.0 + 0.15 * uu[0] + 0.1 * uu[1])
    return dd.MPG.fit(db, n_basis=N_BASIS)


# iiwa: 8 reaches (2 x 2 x 2 queries) from the nominal configuration.
IIWA_LO, IIWA_HI = [0.45, -0.2, 0.25], [0.65, 0.2, 0.45]
IIWA_QUERY = np.array([0.55, 0.05, 0.35])
_IIWA_A = np.array([[0.3, 0.1, 0.0], [0.0, 0.15, 0.1], [0.1, 0.0, 0.2], [0.2, 0.1, 0.0],
                    [0.0, 0.2, 0.1], [0.1, 0.0, 0.1], [0.0, 0.1, 0.2]])


@pytest.fixture(scope="module")
def iiwa_mpg():
    queries, u = _grid((2, 2, 2), IIWA_LO, IIWA_HI)
    start = np.asarray(IIWA_NOMINAL_POSITIONS)
    offset = np.array([0.4, -0.2, 0.3, 0.3, 0.0, -0.2, 0.2])
    db = _reaches(queries, u, start=start,
                  goal_of=lambda uu: start + offset + _IIWA_A @ uu + 0.05 * np.sin(uu).sum(),
                  duration_of=lambda uu: 1.5 + 0.1 * uu[0])
    return dd.MPG.fit(db, n_basis=N_BASIS)


def _simulate(handles, diagram, q0, t_final):
    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    set_arm_state(handles.arm, context, q=q0)
    simulator.AdvanceTo(t_final)
    return simulator, handles.logs(context)


def _switched_once_by(push, t, mode):
    """(t_low, t_release): the mode went HIGH -> LOW -> HIGH once, LOW within 50 ms of the push's start,
    HIGH again after the push and the switcher's release dwell (within 0.1 s of it)."""
    changes = _transitions(t, mode)
    assert [value for _, value in changes] == [1.0, 0.0]
    (t_low, _), (t_release, _) = changes
    config = default_iiwa_switcher_config()
    assert push.t_start < t_low < push.t_start + 0.05
    t_end = push.t_start + push.duration
    assert t_end + config.release_dwell - push.ramp < t_release < t_end + config.release_dwell + 0.1
    return t_low, t_release


def _transitions(t, values):
    changes = np.flatnonzero(np.diff(values) != 0.0) + 1
    return [(t[i], values[i]) for i in changes]


# ---------------------------------------------------------------------------------- HOAP-3


def test_hoap3_arm_is_the_model_of_make_hoap3_arm_plant():
    """The builder's HOAP-3 arm (in a plant with a SceneGraph) has the dynamics and the hand
    kinematics of robots.make_hoap3_arm_plant / hoap3_arm_fk."""
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot="hoap3_right_arm")
    reference = robots.make_hoap3_arm_plant(time_step=H)
    plant = arm.plant
    assert plant.num_positions() == plant.num_actuated_dofs() == 4
    assert [plant.get_joint(i).name() for i in plant.GetJointIndices(arm.model_instance)
            if plant.get_joint(i).num_positions() == 1] == list(robots.HOAP3_RIGHT_ARM_JOINTS)
    theta = np.array([0.3, -0.4, 0.2, -1.1])
    contexts = []
    for p in (plant, reference):
        context = p.CreateDefaultContext()
        p.SetPositions(context, theta)
        contexts.append(context)
    np.testing.assert_allclose(plant.CalcMassMatrix(contexts[0]),
                               reference.CalcMassMatrix(contexts[1]), rtol=0, atol=1e-15)
    hand = plant.GetFrameByName(robots.HOAP3_RIGHT_HAND_FRAME)
    np.testing.assert_allclose(hand.CalcPoseInWorld(contexts[0]).translation(),
                               robots.hoap3_arm_fk(theta), rtol=0, atol=1e-12)
    # Default gains: HOAP3_STIFFNESS, damping capped by the 1 ms step (torsion 1.1e-4 kg m2).
    gains = default_joint_gains(plant, robot="hoap3_right_arm")
    assert gains.damping[2] * H / 1.1e-4 < 0.55


def test_hoap3_closed_loop_reaches_the_generalized_goal(hoap3_mpg):
    """HOAP-3 right arm, 1 ms plant, constant gains, the composable builders:
    constant query -> SampledGprQuerySystem (30 Hz) -> DmpSystem -> controller.

    The plan is the core's Euler rollout at the plant step (measured difference 4e-16 rad),
    starting at the arm's configuration (no first-step kick). Measured: largest tracking error
    1.8e-3 rad, 5e-8 rad at the end (tau + 2 s), where the joint error vs the generalized goal
    is 6.8e-5 rad -- the DMP's own convergence (the rollout's is the same)."""
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot="hoap3_right_arm", time_step=H)
    chain = add_dmp_chain(builder, arm=arm, mpg=hoap3_mpg, query=HOAP3_QUERY)
    handles = ClosedLoopHandles(arm=arm, chain=chain)
    handles.loggers.update(add_loggers(builder, handles))
    diagram = builder.Build()
    params = hoap3_mpg.query(HOAP3_QUERY)
    t_final = params.tau + 2.0
    _, logs = _simulate(handles, diagram, params.y0, t_final)
    q = logs["state"].data()[:4]
    q_desired = logs["q_desired"].data()
    _, y_rollout, _, _ = dd.rollout(params, dt=H, duration=t_final)
    n = min(q_desired.shape[1], y_rollout.shape[0])
    np.testing.assert_allclose(q_desired[:, :n], y_rollout[:n].T, rtol=0, atol=1e-12)
    assert np.abs(q - q_desired).max() < 2.11e-3  # measured 1.75e-3 rad
    assert np.abs(q[:, -1] - q_desired[:, -1]).max() < 6.2e-8  # measured 5.09e-8 rad
    assert np.abs(q[:, -1] - params.g).max() < 8.2e-5  # measured 6.77e-5 rad
    # The hand went to the generalized goal's hand position (FK of the joints).
    assert np.linalg.norm(robots.hoap3_arm_fk(q[:, -1]) - robots.hoap3_arm_fk(params.g)) < 3.2e-5  # measured 2.60e-5 m
    # The effort limit (3 N m) was never reached (measured 0.577 N m = 0.192 x).
    assert np.abs(logs["actuation"].data()).max() < 0.231 * robots.HOAP3_ARM_EFFORT_LIMIT


@pytest.mark.parametrize("initial_query", [True, False])
def test_query_port_initial_query_and_enable(hoap3_mpg, initial_query):
    """A query from a port (here a step at 0.05 s) with ``enable`` = 0: the GPR keeps the plan
    it sampled at Initialize. With ``initial_query`` the DMP starts at its y0; without it the
    DMP's default state (0) is what the first plant step sees (the first log), and the start
    is applied one step later."""
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot="hoap3_right_arm")
    other = HOAP3_QUERY + [0.02, -0.03, 0.02]
    step = PiecewisePolynomial.ZeroOrderHold([0.0, 0.05, 1.0],
                                             np.stack([HOAP3_QUERY, other, other], axis=1))
    query = builder.AddSystem(TrajectorySource(step))
    enable = builder.AddSystem(ConstantVectorSource([0.0]))
    chain = add_dmp_chain(builder, arm=arm, mpg=hoap3_mpg, query_port=query.get_output_port(),
                          initial_query=HOAP3_QUERY if initial_query else None,
                          enable_port=enable.get_output_port())
    handles = ClosedLoopHandles(arm=arm, chain=chain)
    handles.loggers.update(add_loggers(builder, handles))
    params = hoap3_mpg.query(HOAP3_QUERY)
    _, logs = _simulate(handles, builder.Build(), params.y0, 0.2)
    np.testing.assert_array_equal(logs["query"].data()[:, -1], other)
    np.testing.assert_allclose(logs["dmp_params"].data()[:, -1], params.to_vector(),
                               rtol=0, atol=1e-12)
    q_desired = logs["q_desired"].data()
    np.testing.assert_allclose(q_desired[:, 1], params.y0, rtol=0, atol=1e-9)
    if initial_query:
        np.testing.assert_allclose(q_desired[:, 0], params.y0, rtol=0, atol=1e-12)
    else:
        np.testing.assert_array_equal(q_desired[:, 0], np.zeros(4))
    with pytest.raises(ValueError, match="enable_port needs sampled"):
        add_dmp_chain(DiagramBuilder(), arm=arm, mpg=hoap3_mpg, query=HOAP3_QUERY,
                      sampled=False, enable_port=enable.get_output_port())


# ---------------------------------------------------------------------------------- iiwa


PUSH = PushConfig(body_name="iiwa_link_7", t_start=0.5, duration=0.6, force_W=[0.0, 25.0, 0.0],
                  p_BoBq_B=[0.0, 0.0, 0.1], ramp=0.02)


@pytest.fixture(scope="module")
def pushed_iiwa(iiwa_mpg):
    """iiwa from build_closed_loop with interaction control, pushed on [0.5, 1.1) s."""
    config = ClosedLoopConfig(robot="iiwa", interaction_control=True)
    builder = DiagramBuilder()
    handles = build_closed_loop(builder, config=config, mpg=iiwa_mpg, query=IIWA_QUERY)
    add_perturbation_source(builder, plant=handles.plant, pushes=[PUSH])
    diagram = builder.Build()
    params = iiwa_mpg.query(IIWA_QUERY)
    _, logs = _simulate(handles, diagram, params.y0, 3.4)
    return handles, logs, params


def test_iiwa_push_switches_and_restarts_the_dmp_from_the_measured_configuration(pushed_iiwa):
    """HIGH -> LOW -> HIGH once (measured LOW logged at 0.521 s, HIGH at 1.316 s).

    Log timing: a sample at t shows the continuous state integrated to t and the discrete
    state of the updates at t - h. The switcher released at its update of t_r - h; the DMP's
    restart check of that time (an unrestricted update, before the switcher's discrete one)
    still saw LOW and wrote the hold y = q(t_r - h), z = 0; from t_r - h the DMP runs from
    there. So: while LOW, y_desired is the previous step's measured q (exactly); at t_r it is
    q(t_r - h) (|q(t_r) - q(t_r - h)| = |v| h, measured 1.6e-4 rad); and from t_r - h on it is
    the core's rollout from (q(t_r - h), rest) with the phase restarted (measured 4e-16 rad).
    """
    handles, logs, params = pushed_iiwa
    t = logs["mode"].sample_times()
    mode = logs["mode"].data()[0]
    t_low, t_release = _switched_once_by(PUSH, t, mode)
    q = logs["state"].data()[:7]
    q_desired = logs["q_desired"].data()
    v_desired = logs["v_desired"].data()
    # The push moved the compliant arm far from where LOW began (measured 0.65 rad).
    during = (t > t_low + 0.01) & (t < t_release)
    assert np.abs(q[:, during] - q[:, [np.searchsorted(t, t_low)]]).max() > 0.54
    # While LOW: held at the measured configuration of the previous step, at rest.
    held = np.flatnonzero(during)
    np.testing.assert_allclose(q_desired[:, held], q[:, held - 1], rtol=0, atol=1e-12)
    assert np.abs(v_desired[:, held]).max() == 0.0
    # At the release the DMP starts from the measured configuration ...
    k = np.searchsorted(t, t_release)
    np.testing.assert_allclose(q_desired[:, k], q[:, k - 1], rtol=0, atol=1e-12)
    assert np.abs(q_desired[:, k] - q[:, k]).max() < 2.0e-4  # measured 1.62e-4 rad
    # ... at rest, with the phase restarted: the rollout of the same parameters from there.
    # The log at t_r - h + i h (index k - 1 + i, i >= 1) is the rollout's sample i.
    _, y_rollout, _, _ = dd.rollout(params, dt=H, y0=q[:, k - 1], duration=t[-1] - t[k - 1])
    n = min(y_rollout.shape[0] - 1, q_desired.shape[1] - k)
    np.testing.assert_allclose(q_desired[:, k:k + n], y_rollout[1:1 + n].T, rtol=0, atol=1e-13)  # round-off: 1.8e-15
    # The arm follows it to the generalized goal (measured 1.6e-3 rad at 3.4 s = release +
    # tau + 0.6 s, where the DMP itself is still 1.6e-3 rad from it; 1.2e-5 rad behind it).
    # A restart this far from the demonstrations' start y0 makes the DMP's first acceleration
    # jump (the forcing term at x = 1 is tuned to y0): the paper queries the GPR with the
    # current start point instead; the tracking error after the release is not checked here.
    assert np.abs(q[:, -1] - q_desired[:, -1]).max() < 5.6e-5  # measured 4.66e-5 rad
    assert np.abs(q[:, -1] - params.g).max() < 2.0e-3  # measured 1.63e-3 rad


def test_iiwa_observer_and_gains_follow_the_mode(pushed_iiwa):
    handles, logs, _ = pushed_iiwa
    config = default_iiwa_switcher_config()
    t = logs["mode"].sample_times()
    mode = logs["mode"].data()[0]
    norm = np.linalg.norm(logs["tau_external"].data(), axis=0)
    # Before the push the observer sees nothing while the arm reaches (measured 4.1e-3 N m);
    # after the release nothing re-triggers (measured 0.92 N m, while the restarted DMP
    # accelerates the arm: the estimator's O(h) model error).
    assert norm[t < PUSH.t_start].max() < 0.005
    assert norm.max() > config.threshold_high
    assert norm[t > t[np.flatnonzero(np.diff(mode))[-1] + 1]].max() < 1.11  # < threshold_low = 4 N m
    k1 = logs["stiffness"].data()[0]
    assert k1[mode == 0.0].max() == pytest.approx(config.stiffness_high[0])
    assert k1[np.searchsorted(t, 1.0)] == pytest.approx(config.stiffness_low[0])


# ---------------------------------------------------------------------------------- loggers


def test_loggers_have_the_expected_signals_and_sizes(pushed_iiwa, iiwa_mpg):
    handles, logs, _ = pushed_iiwa
    p = iiwa_mpg.param_size
    expected = {"state": 14, "actuation": 7, "stiffness": 7, "query": 3, "dmp_params": p,
                "variance": 1, "q_desired": 7, "v_desired": 7, "tau_external": 7, "mode": 1}
    assert {name: log.data().shape[0] for name, log in logs.items()} == expected
    n = int(round(3.4 / H)) + 1
    for name, log in logs.items():
        assert log.data().shape[1] == n, name
        np.testing.assert_allclose(log.sample_times()[[0, -1]], [0.0, 3.4], atol=1e-9)
    np.testing.assert_array_equal(logs["query"].data()[:, -1], IIWA_QUERY)
    np.testing.assert_allclose(logs["dmp_params"].data()[:, -1],
                               iiwa_mpg.query_vector(IIWA_QUERY), rtol=0, atol=1e-12)
    assert 0.0 <= logs["variance"].data().min() <= logs["variance"].data().max() < 1.1e-9  # measured 9.0e-10


def test_loggers_exclude_names_and_rejects_unknown_ones(iiwa_mpg):
    builder = DiagramBuilder()
    handles = build_closed_loop(builder, config=ClosedLoopConfig(robot="iiwa"), mpg=iiwa_mpg,
                                query=IIWA_QUERY)
    loggers = add_loggers(builder, handles, publish_period=0.01, exclude=("query", "variance"))
    assert "query" not in loggers and "variance" not in loggers
    assert {"state", "actuation", "q_desired", "dmp_params"} <= set(loggers)
    with pytest.raises(ValueError, match=r"\['qurey'\] are not logged signals"):
        add_loggers(builder, handles, exclude=("qurey",))


def test_interaction_control_from_yaml_adds_the_estimator(iiwa_mpg):
    config = yaml_load_typed(schema=ClosedLoopConfig, data="""
robot: iiwa
interaction_control: true
""")
    builder = DiagramBuilder()
    handles = build_closed_loop(builder, config=config, mpg=iiwa_mpg, query=IIWA_QUERY)
    assert type(handles.observer).__name__ == "InverseDynamicsTorqueEstimator"
    assert handles.observer.get_name() == "observer"
    diagram = builder.Build()
    params = iiwa_mpg.query(IIWA_QUERY)
    _, logs = _simulate(handles, diagram, params.y0, 0.2)
    # Unpushed reach: the estimate stays far below the switching threshold (4 N m).
    assert np.abs(logs["tau_external"].data()).max() < 7.0e-4  # measured 5.65e-4 N m


def test_interaction_control_on_a_continuous_plant():
    """The estimator on a continuous plant (time_step 0, the acceleration port is v̇(x, u)),
    under Drake's error-controlled default integrator: the iiwa holding q_n, a 25 N push on
    [0.1, 0.4) s switches HIGH -> LOW -> HIGH once (measured LOW logged at 0.121 s, HIGH at
    0.625 s); the estimate is exactly 0 before the push and 1.7e-4 N m at most after the release."""
    push = PushConfig(body_name="iiwa_link_7", t_start=0.1, duration=0.3, force_W=[0.0, 25.0, 0.0],
                      p_BoBq_B=[0.0, 0.0, 0.1], ramp=0.02)
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot="iiwa", time_step=0.0, constant_gains=False)
    interaction = add_interaction_control(builder, arm=arm)
    q_n = np.asarray(IIWA_NOMINAL_POSITIONS)
    for value, port in ((q_n, "q_desired"), (np.zeros(7), "v_desired")):
        builder.Connect(builder.AddSystem(ConstantVectorSource(value)).get_output_port(),
                        arm.controller.GetInputPort(port))
    add_perturbation_source(builder, plant=arm.plant, pushes=[push])
    handles = ClosedLoopHandles(arm=arm, interaction=interaction)
    handles.loggers.update(add_loggers(builder, handles, publish_period=H))
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    set_arm_state(arm, context, q=q_n)
    simulator.AdvanceTo(0.8)
    logs = handles.logs(context)
    t = logs["mode"].sample_times()
    t_low, t_release = _switched_once_by(push, t, logs["mode"].data()[0])
    norm = np.linalg.norm(logs["tau_external"].data(), axis=0)
    assert norm[t < push.t_start].max() < 1e-9
    assert norm.max() > default_iiwa_switcher_config().threshold_high
    assert norm[t > t_release].max() < 2.1e-4  # measured 1.71e-4 N m


def test_arm_only_loggers_and_publish_period():
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot="hoap3_left_arm")
    loggers = add_loggers(builder, ClosedLoopHandles(arm=arm), publish_period=0.01)
    assert sorted(loggers) == ["actuation", "state", "stiffness"]
    assert loggers["state"].get_input_port().size() == 8


# ---------------------------------------------------------------------------------- API


def test_config_loads_from_yaml():
    config = yaml_load_typed(schema=ClosedLoopConfig, data="""
robot: hoap3_right_arm
gains: {stiffness: [10, 10, 5, 5]}
interaction_control: false
query_period: 0.05
switcher: {threshold_high: 9.0}
simulator: {integration_scheme: runge_kutta2}
""")
    assert config.robot == "hoap3_right_arm" and config.gains.stiffness == [10, 10, 5, 5]
    assert config.switcher.threshold_high == 9.0 and config.switcher.threshold_low == 4.0
    assert config.simulator.integration_scheme == "runge_kutta2"
    assert config.simulator.max_step_size == ClosedLoopConfig().simulator.max_step_size
    with pytest.raises(RuntimeError, match="query_perod"):
        yaml_load_typed(schema=ClosedLoopConfig, data="query_perod: 0.05")


def test_bad_arguments_raise(hoap3_mpg, iiwa_mpg):
    builder = DiagramBuilder()
    with pytest.raises(ValueError, match="robot must be one of"):
        add_arm_with_impedance_control(builder, robot="kuka")
    arm = add_arm_with_impedance_control(builder, robot="hoap3_right_arm",
                                         gains=JointGains(stiffness=[5.0, 5.0, 2.0, 2.0]))
    assert arm.stiffness_source.get_output_port().Eval(
        arm.stiffness_source.CreateDefaultContext()).tolist() == [5.0, 5.0, 2.0, 2.0]
    with pytest.raises(ValueError, match="3 finite numbers|entries"):
        add_dmp_chain(builder, arm=arm, mpg=hoap3_mpg, query=[0.1, 0.2])
    with pytest.raises(ValueError, match="exactly one"):
        add_dmp_chain(builder, arm=arm, mpg=hoap3_mpg)
    with pytest.raises(ValueError, match="7 DOF"):
        add_dmp_chain(builder, arm=arm, mpg=iiwa_mpg, query=IIWA_QUERY)
    with pytest.raises(ValueError, match="constant_gains=False"):
        add_interaction_control(builder, arm=arm)
    with pytest.raises(ValueError, match="gains.damping"):
        add_arm_with_impedance_control(DiagramBuilder(), robot="iiwa",
                                       gains=JointGains(damping=[1.0]))
    free = add_arm_with_impedance_control(DiagramBuilder(), robot="hoap3_right_arm",
                                          constant_gains=False)
    with pytest.raises(ValueError, match="switcher_config"):
        add_interaction_control(DiagramBuilder(), arm=free)
    with pytest.raises(ValueError, match="ClosedLoopConfig"):
        build_closed_loop(DiagramBuilder(), config=dataclasses.asdict(ClosedLoopConfig()),
                          mpg=hoap3_mpg, query=HOAP3_QUERY)


def test_full_body_hoap3_holds_its_references_and_splits_the_state_by_part():
    """add_hoap3_with_base_control: 11 joints under one controller; each part's references go to
    its joints (the permutation P), its measured ports are its joints; held references are held."""
    from pydrake.systems.primitives import LogVectorOutput

    from drake_dmp.systems.builders import HOAP3_BODY_PARTS, add_hoap3_with_base_control

    builder = DiagramBuilder()
    robot = add_hoap3_with_base_control(builder, time_step=H, base_stiffness=[4000.0, 4000.0, 300.0])
    plant = robot.plant
    assert plant.num_positions() == plant.num_velocities() == 11 == plant.num_actuated_dofs()
    P = robot.plant_from_parts
    np.testing.assert_array_equal(P @ P.T, np.eye(11))
    names = robots.HOAP3_BASE_JOINTS + robots.HOAP3_RIGHT_ARM_JOINTS + robots.HOAP3_LEFT_ARM_JOINTS
    for i, name in enumerate(names):
        assert P[plant.GetJointByName(name).position_start(), i] == 1.0
    target = {"base": [0.03, -0.02, 0.1], "right_arm": [0.4, -0.3, 0.1, -0.9], "left_arm": [-0.2, 0.4, 0.0, 0.6]}
    measured = {}
    for part in HOAP3_BODY_PARTS:
        limb = robot.part(part)
        assert limb.num_joints == len(target[part]) and limb.robot == f"hoap3_{part}"
        q_ref = builder.AddSystem(ConstantVectorSource(np.asarray(target[part])))
        v_ref = builder.AddSystem(ConstantVectorSource(np.zeros(limb.num_joints)))
        builder.Connect(q_ref.get_output_port(), limb.q_desired_input)
        builder.Connect(v_ref.get_output_port(), limb.v_desired_input)
        measured[part] = LogVectorOutput(limb.measured_positions, builder, 0.01)
    refs = LogVectorOutput(robot.q_desired, builder, 0.01)
    diagram = builder.Build()
    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    start = {"base": [0.0, 0.0, 0.0], "right_arm": [0.3, -0.3, 0.0, -0.8], "left_arm": [-0.3, 0.3, 0.0, 0.8]}
    robot.set_state(context, base=start["base"], right_arm=start["right_arm"], left_arm=start["left_arm"])
    q_plant = plant.GetPositions(plant.GetMyContextFromRoot(context))
    np.testing.assert_array_equal(robot.to_parts(q_plant), np.concatenate([start[p] for p in HOAP3_BODY_PARTS]))
    simulator.AdvanceTo(1.5)
    q = robot.to_parts(plant.GetPositions(plant.GetMyContextFromRoot(context)))
    np.testing.assert_array_equal(robot.to_parts(refs.FindLog(context).data()[:, -1]),
                                  np.concatenate([target[p] for p in HOAP3_BODY_PARTS]))
    # At rest on its references after 1.5 s (gravity compensated): measured 2e-13 from them.
    np.testing.assert_allclose(q[:3], target["base"], atol=1e-12)  # measured 9.6e-14
    np.testing.assert_allclose(q[3:], target["right_arm"] + target["left_arm"], atol=1e-12)  # measured 2.4e-13
    offsets = {"base": 0, "right_arm": 3, "left_arm": 7}
    for part, log in measured.items():
        n = len(target[part])
        np.testing.assert_allclose(log.FindLog(context).data()[:, -1], q[offsets[part]:offsets[part] + n], atol=1e-9)
    with pytest.raises(ValueError, match="base_stiffness"):
        add_hoap3_with_base_control(DiagramBuilder(), base_stiffness=[1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="part"):
        robot.part("head")


def test_arm_frame_positions_are_the_plant_kinematics():
    """ArmHandles.frame_positions: the HOAP-3 hand by the plant equals the numpy model of
    drake_dmp.robots (the chest is the plant's world)."""
    arm = add_arm_with_impedance_control(DiagramBuilder(), robot="hoap3_right_arm")
    q = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, -0.8, -1.1, -1.5], [0.3, -0.3, 0.0, -0.8]])
    p = arm.frame_positions(robots.HOAP3_RIGHT_HAND_FRAME, q)
    np.testing.assert_allclose(p, robots.hoap3_arm_fk(q), atol=1e-12)
    with pytest.raises(ValueError, match="no frame"):
        arm.frame_positions("no_such_frame", q)
    with pytest.raises(ValueError, match=r"\(n, 4\)"):
        arm.frame_positions(robots.HOAP3_RIGHT_HAND_FRAME, q[0])


def test_meshcat_replay_records_two_diagrams_into_one_page(tmp_path):
    """add_meshcat_replay: a second diagram given the first one's replay (``previous``) goes on
    with its recording, so the page holds both (it is larger than the page of one); the
    visualizer does not change the simulation."""
    from drake_dmp.systems.builders import add_meshcat_replay

    try:
        from pydrake.geometry import StartMeshcat
        meshcat = StartMeshcat()
    except Exception as err:  # noqa: BLE001 -- no local port in this environment
        pytest.skip(f"Meshcat unavailable: {err}")
    with pytest.raises(ValueError, match="publish_period"):
        add_meshcat_replay(DiagramBuilder(), scene_graph=None, meshcat=meshcat, publish_period=0.0)

    def simulate(t_start, **replay_args):
        builder = DiagramBuilder()
        arm = add_arm_with_impedance_control(builder, robot="hoap3_right_arm")
        q_ref = builder.AddSystem(ConstantVectorSource(np.array([0.3, -0.3, 0.0, -0.8])))
        v_ref = builder.AddSystem(ConstantVectorSource(np.zeros(4)))
        builder.Connect(q_ref.get_output_port(), arm.controller.GetInputPort("q_desired"))
        builder.Connect(v_ref.get_output_port(), arm.controller.GetInputPort("v_desired"))
        replay = (add_meshcat_replay(builder, scene_graph=arm.scene_graph, **replay_args)
                  if replay_args else None)
        simulator = make_simulator(builder.Build())
        context = simulator.get_mutable_context()
        context.SetTime(t_start)
        simulator.Initialize()
        simulator.AdvanceTo(t_start + 0.5)
        if replay is not None:
            replay.publish(context)
        return arm.plant.GetPositions(arm.plant.GetMyContextFromRoot(context)), replay

    q_one, one = simulate(0.0, meshcat=meshcat, publish_period=0.016)
    size_one = one.save_html(tmp_path / "one.html")
    _, first = simulate(0.0, meshcat=meshcat, publish_period=0.016)  # a new recording
    _, second = simulate(1.0, previous=first)
    assert second.meshcat is meshcat and second.publish_period == 0.016
    size_two = second.save_html(tmp_path / "two.html")
    text = (tmp_path / "two.html").read_text(encoding="utf-8")
    assert size_two == (tmp_path / "two.html").stat().st_size and "meshcat" in text.lower()
    assert size_one > 100_000 and size_two > size_one + 1000
    q_plain, _ = simulate(0.0)
    np.testing.assert_allclose(q_one, q_plain, atol=1e-12)  # the visualizer changes nothing
    with pytest.raises(ValueError, match="not both"):
        add_meshcat_replay(DiagramBuilder(), scene_graph=None, meshcat=meshcat, previous=first)
