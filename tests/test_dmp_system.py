"""Tests for drake_dmp.systems.dmp_system.DmpSystem."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

import drake_dmp as dd
from drake_dmp.dmp import dmp_time_derivatives, param_vector_size
from drake_dmp.systems.dmp_system import DmpSystem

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
    dmp = DmpSystem(n_basis=N_BASIS, dof=DOF)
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


def test_time_derivatives_equal_core(params):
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
    dmp = DmpSystem(n_basis=N_BASIS, dof=DOF, goal_filter_time_constant=0.05)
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

    _, sim, logs = _simulate(params.to_vector(), duration=t_r + TAU, connect=connect)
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
    dmp = DmpSystem(n_basis=N_BASIS, dof=DOF, goal_filter_time_constant=0.1)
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
    dmp.set_initial_state(context, y0=[0.3, 0.1])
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
