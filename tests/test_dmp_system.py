"""Tests for drake_dmp.systems.dmp_system.DmpSystem."""

import contextlib
import signal

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

import drake_dmp as dd
from conftest import minjerk_2dof_database
from drake_dmp.dmp import dmp_time_derivatives, param_vector_size
from drake_dmp.systems._ports import NonFiniteInputError
from drake_dmp.systems.dmp_system import DmpSystem
from drake_dmp.systems.gpr_query import SampledGprQuerySystem

N_BASIS = 12
DOF = 2
TAU = 1.2
CFG = dd.DmpConfig()


@pytest.fixture(scope="module")
def params():
    """A DMP encoding a 2-DOF minimum-jerk reach of duration TAU."""
    t = np.linspace(0.0, TAU, 601)
    y, yd, ydd = dd.minimum_jerk([0.0, 0.2], [0.5, -0.3], duration=TAU, t=t)
    return dd.fit_dmp(t, y, yd=yd, ydd=ydd, n_basis=N_BASIS)


def _simulate(params_source, *, duration, accuracy=1e-8, publish_period=0.01, connect=None, **kwargs):
    """Simulates a DmpSystem fed by ``params_source`` (a vector or a Trajectory).

    Returns (dmp, sim, logs) with logs a dict port name -> VectorLog.
    """
    builder = DiagramBuilder()
    if isinstance(params_source, np.ndarray):
        source = builder.AddSystem(ConstantVectorSource(params_source))
    else:
        source = builder.AddSystem(TrajectorySource(params_source))
    dmp = builder.AddSystem(DmpSystem(n_basis=N_BASIS, dof=DOF, **kwargs))
    builder.Connect(source.get_output_port(), dmp.GetInputPort("dmp_params"))
    if connect is not None:
        connect(builder, dmp)
    names = ["y_desired", "ydd_desired", "state"]
    if kwargs.get("goal_filter_time_constant", 0.0) > 0:
        names.append("filtered_goal")
    loggers = {name: LogVectorOutput(dmp.GetOutputPort(name), builder, publish_period=publish_period)
               for name in names}
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.get_mutable_integrator().set_target_accuracy(accuracy)
    sim.AdvanceTo(duration)
    return dmp, sim, {name: lg.FindLog(sim.get_context()) for name, lg in loggers.items()}


def _goal_step(params, g_new):
    """Zero-order hold of the parameter vector: params until TAU/2, then params with g_new."""
    v1, v2 = params.to_vector(), params.replace(g=g_new).to_vector()
    return PiecewisePolynomial.ZeroOrderHold([0.0, TAU / 2, 100.0], np.stack([v1, v2, v2], axis=1))


def test_ports_and_state_layout(params):
    bare = DmpSystem(n_basis=N_BASIS, dof=DOF)  # restart_period defaults to None: no restart ports
    assert [bare.get_input_port(i).get_name() for i in range(bare.num_input_ports())] == ["dmp_params"]
    dmp = DmpSystem(n_basis=N_BASIS, dof=DOF, restart_period=0.001)
    inputs = [dmp.get_input_port(i).get_name() for i in range(dmp.num_input_ports())]
    outputs = [dmp.get_output_port(i).get_name() for i in range(dmp.num_output_ports())]
    assert inputs == ["dmp_params", "restart", "y_start", "yd_start"]
    assert outputs == ["y_desired", "yd_desired", "ydd_desired", "phase", "state"]
    assert dmp.GetInputPort("dmp_params").size() == param_vector_size(N_BASIS, DOF)
    assert dmp.GetOutputPort("state").size() == 2 * DOF + 1
    context = dmp.CreateDefaultContext()
    np.testing.assert_array_equal(context.get_continuous_state_vector().CopyToVector(),
                                  [0, 0, 0, 0, 1])

    filtered = DmpSystem(n_basis=N_BASIS, dof=DOF, goal_filter_time_constant=0.05,
                         initial_params=params, restart_period=None)
    assert filtered.num_input_ports() == 1
    assert filtered.GetOutputPort("filtered_goal").size() == DOF
    xc = filtered.CreateDefaultContext().get_continuous_state_vector().CopyToVector()
    np.testing.assert_array_equal(xc, np.concatenate(([0, 0], params.y0, [1], params.g)))


def _as_on_the_port(params):
    """``params`` as the system holds them (unpacked from the vector: a C-ordered w, whose
    products round like the system's, while fit_dmp's w is Fortran-ordered)."""
    return dd.DmpParams.from_vector(params.to_vector(), n_basis=params.n_basis, dof=params.dof,
                                    config=params.config)


def test_time_derivatives_equal_core(params):
    params = _as_on_the_port(params)
    dmp = DmpSystem(n_basis=N_BASIS, dof=DOF)
    context = dmp.CreateDefaultContext()
    dmp.GetInputPort("dmp_params").FixValue(context, params.to_vector())
    z, y, x = np.array([0.3, -0.2]), np.array([0.1, 0.05]), 0.7
    context.SetContinuousState(np.concatenate((z, y, [x])))
    c, h = dd.basis_centers_widths(N_BASIS, alpha_x=CFG.alpha_x)
    zd, yd, xd = dmp_time_derivatives(z, y, x, w=params.w, g=params.g, tau=params.tau,
                                      centers=c, widths=h, config=CFG)
    derivatives = dmp.EvalTimeDerivatives(context).CopyToVector()
    np.testing.assert_array_equal(derivatives, np.concatenate((zd, yd, [xd])))
    np.testing.assert_array_equal(dmp.GetOutputPort("y_desired").Eval(context), y)
    np.testing.assert_array_equal(dmp.GetOutputPort("yd_desired").Eval(context), yd)
    np.testing.assert_array_equal(dmp.GetOutputPort("yd_desired").Eval(context), z / params.tau)
    np.testing.assert_array_equal(dmp.GetOutputPort("ydd_desired").Eval(context), zd / params.tau)
    np.testing.assert_array_equal(dmp.GetOutputPort("phase").Eval(context), [x])
    np.testing.assert_array_equal(dmp.GetOutputPort("state").Eval(context),
                                  np.concatenate((z, y, [x])))


def test_time_derivatives_with_goal_filter(params):
    params = _as_on_the_port(params)
    t_g = 0.05
    dmp = DmpSystem(n_basis=N_BASIS, dof=DOF, goal_filter_time_constant=t_g)
    context = dmp.CreateDefaultContext()
    dmp.GetInputPort("dmp_params").FixValue(context, params.to_vector())
    z, y, x, g_f = np.array([0.3, -0.2]), np.array([0.1, 0.05]), 0.7, np.array([0.2, 0.1])
    context.SetContinuousState(np.concatenate((z, y, [x], g_f)))
    c, h = dd.basis_centers_widths(N_BASIS, alpha_x=CFG.alpha_x)
    zd, yd, xd = dmp_time_derivatives(z, y, x, w=params.w, g=g_f, tau=params.tau,
                                      centers=c, widths=h, config=CFG)
    np.testing.assert_array_equal(dmp.EvalTimeDerivatives(context).CopyToVector(),
                                  np.concatenate((zd, yd, [xd], (params.g - g_f) / t_g)))
    np.testing.assert_array_equal(dmp.GetOutputPort("filtered_goal").Eval(context), g_f)


def test_no_direct_feedthrough_to_state_outputs():
    dmp = DmpSystem(n_basis=N_BASIS, dof=DOF, goal_filter_time_constant=0.05, restart_period=0.001)
    for output in ("y_desired", "phase", "state", "filtered_goal"):
        out = dmp.GetOutputPort(output).get_index()
        for name in ("dmp_params", "restart", "y_start", "yd_start"):
            assert not dmp.HasDirectFeedthrough(dmp.GetInputPort(name).get_index(), out), (name, output)
    params_index = dmp.GetInputPort("dmp_params").get_index()
    for output in ("yd_desired", "ydd_desired"):
        assert dmp.HasDirectFeedthrough(params_index, dmp.GetOutputPort(output).get_index())
    assert not dmp.HasDirectFeedthrough(dmp.GetInputPort("y_start").get_index(),
                                        dmp.GetOutputPort("ydd_desired").get_index())


def test_simulation_matches_core_rollout(params):
    """Drake's RK3 (target accuracy 1e-8) against the core's Euler rollout.

    Euler's global error is first order, e(dt) ~ C dt; Richardson's estimate of it at
    dt = 1e-4 is 2 |y(dt) - y(dt/2)| (4.2e-5 here). Drake's result must be within that
    estimate (plus 1e-6) of Euler at dt = 1e-4, and within 1e-7 of the Richardson-extrapolated
    Euler solution 2 y(dt/2) - y(dt) (second-order accurate; measured 3e-9).
    """
    _, sim, logs = _simulate(params.to_vector(), duration=TAU)
    y_drake = logs["y_desired"].data().T
    n = y_drake.shape[0]
    _, y_1, *_ = dd.rollout(params, dt=1e-4)
    _, y_2, *_ = dd.rollout(params, dt=5e-5)
    y_1, y_2 = y_1[::100][:n], y_2[::200][:n]
    np.testing.assert_allclose(logs["y_desired"].sample_times(), 0.01 * np.arange(n), atol=1e-12)
    euler_error = 2 * np.abs(y_1 - y_2).max()
    assert 1e-5 < euler_error < 1e-4
    assert np.abs(y_drake - y_1).max() <= euler_error + 1e-6
    assert np.abs(y_drake - (2 * y_2 - y_1)).max() < 1e-7


def test_converges_to_goal(params):
    _, sim, logs = _simulate(params.to_vector(), duration=3 * TAU, accuracy=1e-6)
    # At 3 tau the phase is exp(-6) = 2.5e-3 and the forcing term residual is 5e-5.
    np.testing.assert_allclose(logs["y_desired"].data()[:, -1], params.g, atol=2e-4)
    t_end = logs["state"].sample_times()[-1]
    np.testing.assert_allclose(logs["state"].data()[-1, -1], np.exp(-CFG.alpha_x * t_end / TAU),
                               rtol=1e-6)


@pytest.mark.parametrize("t_g", [0.0, 0.05])
def test_goal_step_reaches_new_goal(params, t_g):
    g_new = params.g + np.array([0.1, 0.15])
    _, _, logs = _simulate(_goal_step(params, g_new), duration=3 * TAU, accuracy=1e-6,
                           publish_period=0.001, goal_filter_time_constant=t_g)
    np.testing.assert_allclose(logs["y_desired"].data()[:, -1], g_new, atol=2e-4)
    if t_g > 0:
        np.testing.assert_allclose(logs["filtered_goal"].data()[:, -1], g_new, atol=1e-12)


def test_goal_filter_bounds_commanded_acceleration(params):
    """A goal step dg makes ydd jump by alpha_z beta_z dg / tau^2 (40 and 60 rad/s^2 here).

    Measured with 1 ms samples: without a filter the largest sample-to-sample change is that
    jump and max |ydd| is 40 / 60; with T_g = 0.05 s the largest change is 0.8 / 1.2 and
    max |ydd| is 8.9 / 14.2 (before the step max |ydd| is 2.2).
    """
    dg = np.array([0.1, 0.15])
    jump = CFG.alpha_z * CFG.beta_z * dg / TAU ** 2
    results = {}
    for t_g in (0.0, 0.05):
        _, _, logs = _simulate(_goal_step(params, params.g + dg), duration=TAU, accuracy=1e-6,
                               publish_period=0.001, goal_filter_time_constant=t_g)
        ydd = logs["ydd_desired"].data().T
        results[t_g] = (np.abs(np.diff(ydd, axis=0)).max(axis=0), np.abs(ydd).max(axis=0))
    max_change, max_ydd = results[0.0]
    np.testing.assert_allclose(max_change, jump, rtol=0.01)
    max_change_f, max_ydd_f = results[0.05]
    assert np.all(max_change_f < 0.03 * jump)
    assert np.all(max_ydd_f < 0.3 * max_ydd)


def test_restart_holds_then_starts_like_fresh_rollout(params):
    """restart = 1 until t_r: y is held at y_start; afterwards y(t) = rollout from y_start at t - t_r.

    The bound is that of test_simulation_matches_core_rollout (Euler's error at dt = 1e-4,
    Richardson-estimated) plus 1e-6 for the release inside an integration step.
    """
    t_r = 0.3
    y_start = np.array([-0.1, 0.4])

    def connect(builder, dmp):
        restart = PiecewisePolynomial.ZeroOrderHold([0.0, t_r, 100.0], [[1.0, 0.0, 0.0]])
        builder.Connect(builder.AddSystem(TrajectorySource(restart)).get_output_port(),
                        dmp.GetInputPort("restart"))
        builder.Connect(builder.AddSystem(ConstantVectorSource(y_start)).get_output_port(),
                        dmp.GetInputPort("y_start"))

    _, sim, logs = _simulate(params.to_vector(), duration=t_r + TAU, connect=connect, restart_period=0.001)
    times = logs["y_desired"].sample_times()
    y = logs["y_desired"].data().T
    ydd = logs["ydd_desired"].data().T
    held = times < t_r - 1e-9
    np.testing.assert_array_equal(y[held], np.broadcast_to(y_start, y[held].shape))
    np.testing.assert_array_equal(ydd[held], 0.0)
    np.testing.assert_array_equal(logs["state"].data()[-1, held], 1.0)

    after = times >= t_r - 1e-9
    n = int(after.sum())
    fresh = params.replace(y0=y_start)
    _, y_1, *_ = dd.rollout(fresh, dt=1e-4)
    _, y_2, *_ = dd.rollout(fresh, dt=5e-5)
    y_1, y_2 = y_1[::100][:n], y_2[::200][:n]
    euler_error = 2 * np.abs(y_1 - y_2).max()
    assert np.abs(y[after] - y_1).max() <= euler_error + 1e-6
    assert np.abs(y[after] - (2 * y_2 - y_1)).max() < 1e-6


def test_restart_hold_state_with_start_velocity(params):
    dmp = DmpSystem(n_basis=N_BASIS, dof=DOF, goal_filter_time_constant=0.1, restart_period=0.001)
    builder = DiagramBuilder()
    builder.AddSystem(dmp)
    diagram = builder.Build()
    sim = Simulator(diagram)
    context = dmp.GetMyContextFromRoot(sim.get_mutable_context())
    y_start, yd_start = np.array([0.2, 0.3]), np.array([0.5, -1.0])
    dmp.GetInputPort("dmp_params").FixValue(context, params.to_vector())
    dmp.GetInputPort("restart").FixValue(context, [1.0])
    dmp.GetInputPort("y_start").FixValue(context, y_start)
    dmp.GetInputPort("yd_start").FixValue(context, yd_start)
    sim.AdvanceTo(0.0105)
    xc = context.get_continuous_state_vector().CopyToVector()
    np.testing.assert_array_equal(xc, np.concatenate((params.tau * yd_start, y_start, [1.0], params.g)))
    np.testing.assert_array_equal(dmp.EvalTimeDerivatives(context).CopyToVector(), 0.0)
    np.testing.assert_array_equal(dmp.GetOutputPort("yd_desired").Eval(context), yd_start)
    np.testing.assert_array_equal(dmp.GetOutputPort("ydd_desired").Eval(context), 0.0)


def test_start_from_params_y0(params):
    for flag, expected in ((True, params.y0), (False, np.zeros(DOF))):
        dmp = DmpSystem(n_basis=N_BASIS, dof=DOF, start_from_params_y0=flag)
        builder = DiagramBuilder()
        builder.AddSystem(dmp)
        sim = Simulator(builder.Build())
        context = dmp.GetMyContextFromRoot(sim.get_mutable_context())
        dmp.GetInputPort("dmp_params").FixValue(context, params.to_vector())
        np.testing.assert_array_equal(dmp.GetOutputPort("y_desired").Eval(context), np.zeros(DOF))
        sim.Initialize()
        np.testing.assert_array_equal(dmp.GetOutputPort("y_desired").Eval(context), expected)


def test_set_initial_state(params):
    dmp = DmpSystem(n_basis=N_BASIS, dof=DOF, goal_filter_time_constant=0.1)
    builder = DiagramBuilder()
    builder.AddSystem(dmp)
    sim = Simulator(builder.Build())
    context = dmp.GetMyContextFromRoot(sim.get_mutable_context())
    dmp.GetInputPort("dmp_params").FixValue(context, params.to_vector())
    y0, yd0, goal = np.array([0.3, 0.1]), np.array([0.2, -0.4]), np.array([1.0, 2.0])
    dmp.SetInitialState(context, y0=y0, yd0=yd0, x0=0.5, goal=goal)
    expected = np.concatenate((params.tau * yd0, y0, [0.5], goal))
    np.testing.assert_array_equal(context.get_continuous_state_vector().CopyToVector(), expected)
    sim.Initialize()  # the explicit start wins over start_from_params_y0 and the goal start
    np.testing.assert_array_equal(context.get_continuous_state_vector().CopyToVector(), expected)
    with pytest.raises(ValueError, match="x0"):
        dmp.SetInitialState(context, y0=y0, x0=0.0)
    with pytest.raises(ValueError, match="y0"):
        dmp.SetInitialState(context, y0=[1.0, 2.0, 3.0])
    unfiltered = DmpSystem(n_basis=N_BASIS, dof=DOF)
    with pytest.raises(ValueError, match="goal filter"):
        unfiltered.SetInitialState(unfiltered.CreateDefaultContext(), y0=y0, goal=goal)


def test_set_initial_state_without_filter(params):
    dmp = DmpSystem(n_basis=N_BASIS, dof=DOF)
    context = dmp.CreateDefaultContext()
    dmp.SetInitialState(context, y0=[0.3, 0.1])
    np.testing.assert_array_equal(context.get_continuous_state_vector().CopyToVector(),
                                  [0, 0, 0.3, 0.1, 1])


def test_initial_params_used_when_unconnected(params):
    dmp = DmpSystem(n_basis=N_BASIS, dof=DOF, initial_params=params)
    context = dmp.CreateDefaultContext()
    np.testing.assert_array_equal(dmp.GetOutputPort("y_desired").Eval(context), params.y0)
    assert dmp.GetOutputPort("ydd_desired").Eval(context).shape == (DOF,)
    with pytest.raises(ValueError, match="dmp_params.*not connected"):
        bare = DmpSystem(n_basis=N_BASIS, dof=DOF)
        bare.GetOutputPort("yd_desired").Eval(bare.CreateDefaultContext())


def test_invalid_arguments_and_inputs(params):
    with pytest.raises(ValueError, match="n_basis"):
        DmpSystem(n_basis=1, dof=DOF)
    with pytest.raises(ValueError, match="dof"):
        DmpSystem(n_basis=N_BASIS, dof=0)
    with pytest.raises(ValueError, match="goal_filter_time_constant"):
        DmpSystem(n_basis=N_BASIS, dof=DOF, goal_filter_time_constant=-1.0)
    with pytest.raises(ValueError, match="restart_period"):
        DmpSystem(n_basis=N_BASIS, dof=DOF, restart_period=0.0)
    with pytest.raises(ValueError, match="n_basis=12, dof=3"):
        DmpSystem(n_basis=N_BASIS, dof=3, initial_params=params)
    with pytest.raises(ValueError, match="config"):
        DmpSystem(n_basis=N_BASIS, dof=DOF, config=dd.DmpConfig(alpha_z=40.0, beta_z=10.0),
                  initial_params=params)
    dmp = DmpSystem(n_basis=N_BASIS, dof=DOF)
    context = dmp.CreateDefaultContext()
    bad = params.to_vector()
    bad[0] = -1.0
    dmp.GetInputPort("dmp_params").FixValue(context, bad)
    with pytest.raises(ValueError, match="tau"):
        dmp.EvalTimeDerivatives(context)


# ---------------------------------------------------------------------- API and defaults


def test_default_has_no_restart_ports_and_few_steps(params):
    """restart_period defaults to None: no restart ports and no 1 ms periodic event, so a bare
    2 s run under the default integrator takes 165 steps (2002 with a 1 ms restart period)."""
    steps = {}
    for period in (None, 0.001):
        builder = DiagramBuilder()
        dmp = builder.AddSystem(DmpSystem(n_basis=N_BASIS, dof=DOF, restart_period=period))
        builder.Connect(builder.AddSystem(ConstantVectorSource(params.to_vector())).get_output_port(),
                        dmp.get_dmp_params_input_port())
        simulator = Simulator(builder.Build())
        simulator.AdvanceTo(2.0)
        steps[period] = simulator.get_num_steps_taken()
    assert DmpSystem(n_basis=N_BASIS, dof=DOF).num_input_ports() == 1
    assert 130 <= steps[None] <= 200
    assert steps[0.001] >= 2000


def test_port_accessors_match_the_names():
    dmp = DmpSystem(n_basis=N_BASIS, dof=DOF, goal_filter_time_constant=0.05, restart_period=0.001)
    for name in ("dmp_params", "restart", "y_start", "yd_start"):
        port = getattr(dmp, f"get_{name}_input_port")()
        assert port.get_index() == dmp.GetInputPort(name).get_index(), name
        assert port.get_name() == name
    for name in ("y_desired", "yd_desired", "ydd_desired", "phase", "state", "filtered_goal"):
        port = getattr(dmp, f"get_{name}_output_port")()
        assert port.get_index() == dmp.GetOutputPort(name).get_index(), name
        assert port.get_name() == name
    bare = DmpSystem(n_basis=N_BASIS, dof=DOF)
    bare.set_name("dmp")
    for name in ("restart", "y_start", "yd_start"):
        with pytest.raises(RuntimeError, match=f"DmpSystem 'dmp' has no '{name}' port: it exists only "
                                               r"with restart_period \(not None\)"):
            getattr(bare, f"get_{name}_input_port")()
    with pytest.raises(RuntimeError, match="no 'filtered_goal' port: it exists only with "
                                           "goal_filter_time_constant > 0"):
        bare.get_filtered_goal_output_port()


@pytest.fixture(scope="module")
def mpg():
    """2-DOF minimum-jerk reaches: query = goal q (2,), start 0.1 q[::-1], duration 0.8 + 0.5 q0^2."""
    db = minjerk_2dof_database()
    hp = dd.GprHyperparams(length_scales=[0.3, 0.3], sigma_f=1.0, sigma_n=1e-3)
    return dd.MPG.fit(db, n_basis=8, hyperparams=hp)


def test_from_mpg_sizes_the_system(mpg):
    dmp = DmpSystem.from_mpg(mpg)
    assert (dmp.n_basis, dmp.dof, dmp.config) == (8, 2, mpg.config)
    other = dd.MPG(gpr=mpg.gpr, n_basis=8, dof=2, config=dd.DmpConfig(alpha_z=20.0, beta_z=5.0))
    assert DmpSystem.from_mpg(other).config == dd.DmpConfig(alpha_z=20.0, beta_z=5.0)
    assert dmp.get_dmp_params_input_port().size() == mpg.param_size
    assert dmp.num_input_ports() == 1 and dmp.goal_filter_time_constant == 0.0
    options = DmpSystem.from_mpg(mpg, goal_filter_time_constant=0.05, restart_period=0.002,
                                 initial_params=mpg.query([0.5, 0.0]), start_from_params_y0=False)
    assert options.goal_filter_time_constant == 0.05
    assert options.num_input_ports() == 4
    np.testing.assert_array_equal(options.get_y_desired_output_port().Eval(options.CreateDefaultContext()),
                                  mpg.query([0.5, 0.0]).y0)
    with pytest.raises(TypeError, match="from_mpg: mpg must be an MPG, got DmpParams"):
        DmpSystem.from_mpg(mpg.query([0.5, 0.0]))
    with pytest.raises(TypeError, match=r"from_mpg: dof, n_basis come from the MPG \(n_basis=8, dof=2\)"):
        DmpSystem.from_mpg(mpg, n_basis=8, dof=2)
    with pytest.raises(TypeError, match="goal_filter"):
        DmpSystem.from_mpg(mpg, goal_filter=0.1)


def test_explicit_euler_reproduces_core_rollout(params):
    """The recipe of the docstring: explicit Euler at rollout's dt, no goal filter -> 1e-12."""
    dt = 0.002
    t, y, yd, ydd = dd.rollout(params, dt=dt)
    builder = DiagramBuilder()
    dmp = builder.AddSystem(DmpSystem(n_basis=params.n_basis, dof=params.dof, config=params.config))
    source = builder.AddSystem(ConstantVectorSource(params.to_vector()))
    builder.Connect(source.get_output_port(), dmp.get_dmp_params_input_port())
    loggers = [LogVectorOutput(port, builder, publish_period=dt) for port in (
        dmp.get_y_desired_output_port(), dmp.get_yd_desired_output_port(), dmp.get_ydd_desired_output_port())]
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(SimulatorConfig(integration_scheme="explicit_euler", max_step_size=dt,
                                         use_error_control=False), simulator)
    simulator.AdvanceTo(t[-1])
    logs = [logger.FindLog(simulator.get_context()) for logger in loggers]
    assert logs[0].num_samples() == t.size == 601
    np.testing.assert_allclose(logs[0].sample_times(), t, rtol=0, atol=1e-12)
    for log, expected in zip(logs, (y, yd, ydd)):
        np.testing.assert_allclose(log.data().T, expected, rtol=0, atol=1e-12)
    assert np.abs(y[-1] - y[0]).max() > 0.4  # a real movement, not a constant


def _start_acceleration(params, *, y=None, goal=None):
    """ydd at (z, y, x) = (0, y0, 1) towards ``goal`` (default g): dmp_time_derivatives / tau."""
    c, h = dd.basis_centers_widths(params.n_basis, alpha_x=params.config.alpha_x)
    zd, _, _ = dmp_time_derivatives(np.zeros(params.dof), params.y0 if y is None else y, 1.0, w=params.w,
                                    g=params.g if goal is None else goal, tau=params.tau, centers=c,
                                    widths=h, config=params.config)
    return zd / params.tau


def test_no_spurious_acceleration_at_t0_with_sampled_plan(mpg):
    """SampledGprQuerySystem(period=0.03) -> DmpSystem(T_g = 0.05), ydd logged every 1 ms.

    Simulator.Initialize publishes after the sampler's first sample but before the DMP's start
    (the first step): ydd(0) was computed from the default state (y = 0, g_f = 0), -331 and
    -44 here, against -1.82 / -0.24 one sample later. Now it is the start's acceleration
    (-2.17 / -0.29): the DMP's ydd at t = 0. y_desired's t = 0 sample is still the default
    state (a state output, documented); with initial_params it is the start too.
    """
    q = np.array([0.5, 0.1])
    start = dd.DmpParams.from_vector(mpg.query_vector(q), n_basis=8, dof=2, config=mpg.config)
    results = {}
    for initial in (None, start):
        builder = DiagramBuilder()
        source = builder.AddSystem(ConstantVectorSource(q))
        gpr = builder.AddSystem(SampledGprQuerySystem(mpg, period=0.03))
        dmp = builder.AddSystem(DmpSystem.from_mpg(mpg, goal_filter_time_constant=0.05, initial_params=initial))
        builder.Connect(source.get_output_port(), gpr.GetInputPort("query"))
        builder.Connect(gpr.GetOutputPort("dmp_params"), dmp.get_dmp_params_input_port())
        ydd_log = LogVectorOutput(dmp.get_ydd_desired_output_port(), builder, publish_period=0.001)
        y_log = LogVectorOutput(dmp.get_y_desired_output_port(), builder, publish_period=0.001)
        simulator = Simulator(builder.Build())
        simulator.AdvanceTo(0.01)
        context = simulator.get_context()
        results[initial is None] = (ydd_log.FindLog(context).data().T, y_log.FindLog(context).data().T)
    ydd, y = results[True]
    expected = _start_acceleration(start)
    np.testing.assert_allclose(ydd[0], expected, rtol=1e-12)
    np.testing.assert_allclose(ydd[0], [-2.17, -0.290], rtol=0.01)
    # The sample at t = 0 continues the next ones: |ydd(0) - ydd(1 ms)| = 0.35, 0.047 (was 329, 44).
    assert np.all(np.abs(ydd[0] - ydd[1]) < 0.2 * np.abs(ydd[0]))
    assert np.all(np.abs(ydd[1] - ydd[2]) < 0.2 * np.abs(ydd[1]))
    # What the old computation gave at t = 0: from the default state y = 0, g_f = 0.
    assert np.all(np.abs(_start_acceleration(start, y=np.zeros(2), goal=np.zeros(2))) > 40)
    np.testing.assert_array_equal(y[0], [0.0, 0.0])  # state output: the default at Initialize's publish
    np.testing.assert_allclose(y[1], start.y0, atol=1e-4)
    ydd_i, y_i = results[False]
    np.testing.assert_array_equal(y_i[0], start.y0)
    np.testing.assert_allclose(ydd_i[0], expected, rtol=1e-12)
    np.testing.assert_allclose(ydd_i, ydd, rtol=0, atol=1e-12)


class _InitializedParams(LeafSystem):
    """A parameter vector held as discrete state: ``before`` by default, ``after`` once a
    discrete initialization event ran (like a sampler whose default is finite)."""

    def __init__(self, before, after):
        super().__init__()
        self._after = np.asarray(after, float)
        index = self.DeclareDiscreteState(BasicVector(np.asarray(before, float)))
        self.DeclareStateOutputPort("dmp_params", index)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)

    def _initialize(self, context, discrete_state):
        discrete_state.get_mutable_vector(0).SetFromVector(self._after)


def test_t0_acceleration_follows_params_changed_by_initialization(params):
    """The DMP's initialization event sees ``before`` (finite) and starts from it; the upstream
    discrete initialization then gives ``after``; the publish at Initialize shows the start
    that the first step applies (from ``after``), and the first step applies it."""
    after = params.replace(y0=params.y0 + np.array([0.1, -0.2]), g=params.g + np.array([0.05, 0.1]))
    after = _as_on_the_port(after)
    builder = DiagramBuilder()
    source = builder.AddSystem(_InitializedParams(params.to_vector(), after.to_vector()))
    dmp = builder.AddSystem(DmpSystem(n_basis=N_BASIS, dof=DOF, goal_filter_time_constant=0.05))
    builder.Connect(source.get_output_port(), dmp.get_dmp_params_input_port())
    ydd_log = LogVectorOutput(dmp.get_ydd_desired_output_port(), builder, publish_period=0.001)
    y_log = LogVectorOutput(dmp.get_y_desired_output_port(), builder, publish_period=0.001)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.002)
    ydd = ydd_log.FindLog(simulator.get_context()).data().T
    y = y_log.FindLog(simulator.get_context()).data().T
    np.testing.assert_allclose(ydd[0], _start_acceleration(after), rtol=1e-12)
    np.testing.assert_array_equal(y[0], params.y0)  # the state the initialization event wrote
    np.testing.assert_allclose(y[1], after.y0, atol=1e-4)  # the first step started from `after`
    assert np.abs(y[1] - params.y0).max() > 0.15
    assert np.all(np.abs(ydd[1] - ydd[0]) < 0.2 * np.abs(ydd[0]))


# ---------------------------------------------------------------------- non-finite inputs


@contextlib.contextmanager
def _deadline(seconds=10):
    """Fails (TimeoutError) instead of hanging if the block runs longer than ``seconds``."""
    def expire(signum, frame):
        raise TimeoutError(f"did not finish within {seconds} s: the simulation hangs")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _held_restart_diagram(params, *, restart=1.0, y_start=(0.1, 0.2), yd_start=(0.0, 0.0), release=None):
    """DmpSystem (restart_period 1 ms, goal filter) with constant (or released) restart inputs."""
    builder = DiagramBuilder()
    dmp = builder.AddSystem(DmpSystem(n_basis=N_BASIS, dof=DOF, goal_filter_time_constant=0.05,
                                      restart_period=0.001))
    dmp.set_name("dmp")
    builder.Connect(builder.AddSystem(ConstantVectorSource(params.to_vector())).get_output_port(),
                    dmp.get_dmp_params_input_port())
    if release is None:
        restart_source = ConstantVectorSource([restart])
    else:
        restart_source = TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
            [0.0, release, 100.0], [[restart, 0.0, 0.0]]))
    builder.Connect(builder.AddSystem(restart_source).get_output_port(), dmp.get_restart_input_port())
    builder.Connect(builder.AddSystem(ConstantVectorSource(np.asarray(y_start, float))).get_output_port(),
                    dmp.get_y_start_input_port())
    builder.Connect(builder.AddSystem(ConstantVectorSource(np.asarray(yd_start, float))).get_output_port(),
                    dmp.get_yd_start_input_port())
    return dmp, Simulator(builder.Build())


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("port", ["y_start", "yd_start"])
def test_non_finite_start_while_restart_is_held_raises(params, port, bad):
    """Under the default integrator: a NaN yd_start made the integrator loop (a hang), a NaN
    y_start came out silently on y_desired. Now: NonFiniteInputError at the first step."""
    values = {"y_start": (0.1, 0.2), "yd_start": (0.0, 0.0)}
    values[port] = (0.1, bad)
    _, simulator = _held_restart_diagram(params, **values)
    with _deadline(), pytest.raises(NonFiniteInputError) as info:
        simulator.AdvanceTo(0.05)
    assert isinstance(info.value, RuntimeError)
    assert str(info.value) == (f"DmpSystem 'dmp': input port '{port}' entry 1 is {bad} at t = 0 s; "
                               "the port needs finite values")


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_start_after_release_is_not_read(params, bad):
    """y_start and yd_start are read only while restart is held: after the release (t = 0.02)
    they are not read, and the movement goes on from the held start."""
    builder = DiagramBuilder()
    dmp = builder.AddSystem(DmpSystem(n_basis=N_BASIS, dof=DOF, restart_period=0.001))
    builder.Connect(builder.AddSystem(ConstantVectorSource(params.to_vector())).get_output_port(),
                    dmp.get_dmp_params_input_port())
    builder.Connect(builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        [0.0, 0.02, 100.0], [[1.0, 0.0, 0.0]]))).get_output_port(), dmp.get_restart_input_port())
    y_start = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        [0.0, 0.03, 100.0], [[0.1, bad, bad], [0.2, bad, bad]])))
    builder.Connect(y_start.get_output_port(), dmp.get_y_start_input_port())
    log = LogVectorOutput(dmp.get_y_desired_output_port(), builder, publish_period=0.01)
    simulator = Simulator(builder.Build())
    with _deadline():
        simulator.AdvanceTo(0.3)
    y = log.FindLog(simulator.get_context()).data().T
    assert np.all(np.isfinite(y))
    np.testing.assert_array_equal(y[:2], [[0.1, 0.2], [0.1, 0.2]])
    assert np.abs(y[-1] - [0.1, 0.2]).max() > 0.01  # it moved after the release


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_restart_raises(params, bad):
    """A NaN restart read as 'not restarting' (the DMP ran on silently)."""
    _, simulator = _held_restart_diagram(params, restart=bad)
    with _deadline(), pytest.raises(NonFiniteInputError,
                                    match=rf"DmpSystem 'dmp': input port 'restart' entry 0 is {bad} at t = 0 s"):
        simulator.AdvanceTo(0.05)
    # In the middle of a run too: restart held until 0.02, then NaN.
    builder = DiagramBuilder()
    dmp = builder.AddSystem(DmpSystem(n_basis=N_BASIS, dof=DOF, restart_period=0.001))
    builder.Connect(builder.AddSystem(ConstantVectorSource(params.to_vector())).get_output_port(),
                    dmp.get_dmp_params_input_port())
    builder.Connect(builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        [0.0, 0.02, 100.0], [[1.0, bad, bad]]))).get_output_port(), dmp.get_restart_input_port())
    builder.Connect(builder.AddSystem(ConstantVectorSource([0.1, 0.2])).get_output_port(),
                    dmp.get_y_start_input_port())
    simulator = Simulator(builder.Build())
    with _deadline(), pytest.raises(NonFiniteInputError, match=r"'restart' entry 0 is .* at t = 0.02 s"):
        simulator.AdvanceTo(0.05)
    assert simulator.get_context().get_time() == pytest.approx(0.02, abs=1e-3)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
@pytest.mark.parametrize("entry", [0, 2, 4, 9])
def test_non_finite_params_in_a_run_raise(params, entry, bad):
    """dmp_params: constant from t = 0, and stepping to a bad vector at t = 0.1 s (read first
    by the integrator's stage inside the step across 0.1 s: t = 0.10288 s here)."""
    vector = params.to_vector()
    vector[entry] = bad
    names = {0: "tau", 2: r"g\[1\]", 4: r"y0\[1\]", 9: r"w\[2, 0\]"}
    message = (rf"DmpSystem: input 'dmp_params' at t = {{t}} s is not a valid DMP: DMP parameter "
               rf"vector\[{entry}\] \({names[entry]}\) is not finite \({bad}\) \(system 'dmp'\)")
    for t_bad in (0.0, 0.1):
        builder = DiagramBuilder()
        dmp = builder.AddSystem(DmpSystem(n_basis=N_BASIS, dof=DOF, goal_filter_time_constant=0.05))
        dmp.set_name("dmp")
        if t_bad == 0.0:
            source = ConstantVectorSource(vector)
        else:
            source = TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
                [0.0, t_bad, 100.0], np.stack([params.to_vector(), vector, vector], axis=1)))
        builder.Connect(builder.AddSystem(source).get_output_port(), dmp.get_dmp_params_input_port())
        simulator = Simulator(builder.Build())
        with _deadline(), pytest.raises(NonFiniteInputError,
                                        match=message.format(t="0" if t_bad == 0 else r"0\.1\d*")) as info:
            simulator.AdvanceTo(0.3)
        assert isinstance(info.value, ValueError)  # as an invalid dmp_params always was
        assert simulator.get_context().get_time() == pytest.approx(t_bad, abs=0.01)


def test_non_finite_params_at_initialize_are_skipped(params):
    """The initialization event skips a NaN dmp_params (a sampled plan before its first
    sample): the state stays the default, and the first step starts from the finite sample."""
    nan = np.full(params.to_vector().size, np.nan)
    builder = DiagramBuilder()
    source = builder.AddSystem(_InitializedParams(nan, params.to_vector()))
    dmp = builder.AddSystem(DmpSystem(n_basis=N_BASIS, dof=DOF, goal_filter_time_constant=0.05,
                                      restart_period=0.001))
    builder.Connect(source.get_output_port(), dmp.get_dmp_params_input_port())
    simulator = Simulator(builder.Build())
    with _deadline():
        simulator.AdvanceTo(0.01)
    context = dmp.GetMyContextFromRoot(simulator.get_context())
    y = dmp.get_y_desired_output_port().Eval(context)
    assert np.all(np.isfinite(y))
    np.testing.assert_allclose(y, params.y0, atol=1e-4)


def test_restart_held_at_initialize_with_non_finite_start_waits_for_the_first_step(params):
    """y_start from a discrete source that is NaN until its initialization event: the DMP's
    initialization skips it, the first step holds at the initialized value."""
    builder = DiagramBuilder()
    dmp = builder.AddSystem(DmpSystem(n_basis=N_BASIS, dof=DOF, restart_period=0.001))
    builder.Connect(builder.AddSystem(ConstantVectorSource(params.to_vector())).get_output_port(),
                    dmp.get_dmp_params_input_port())
    builder.Connect(builder.AddSystem(ConstantVectorSource([1.0])).get_output_port(), dmp.get_restart_input_port())
    start = builder.AddSystem(_InitializedParams([np.nan, np.nan], [0.3, -0.1]))
    builder.Connect(start.get_output_port(), dmp.get_y_start_input_port())
    simulator = Simulator(builder.Build())
    with _deadline():
        simulator.AdvanceTo(0.01)
    context = dmp.GetMyContextFromRoot(simulator.get_context())
    np.testing.assert_array_equal(dmp.get_y_desired_output_port().Eval(context), [0.3, -0.1])
