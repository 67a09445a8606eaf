"""Tests for drake_dmp.systems.gpr_query: GprQuerySystem and SampledGprQuerySystem."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

import drake_dmp as dd
from conftest import minjerk_2dof_database
from drake_dmp.systems.dmp_system import DmpSystem
from drake_dmp.systems.gpr_query import GprQuerySystem, SampledGprQuerySystem

N_BASIS = 8
PERIOD = 0.03
OUTPUTS = ("dmp_params", "variance", "param_variance")
# Scripted query: a straight line through the training box, from q(0) to q(2).
QUERY_PATH = PiecewisePolynomial.FirstOrderHold([0.0, 2.0], np.array([[0.3, 0.7], [-0.2, 0.2]]))


@pytest.fixture(scope="module")
def mpg():
    """2-DOF minimum-jerk reaches; query = goal q (2,), start 0.1 q[::-1], duration 0.8 + 0.5 q0^2.

    Fixed hyperparameters keep the fit fast and the normalized variance informative.
    """
    db = mpg_database()
    hp = dd.GprHyperparams(length_scales=[0.3, 0.3], sigma_f=1.0, sigma_n=1e-3)
    return dd.MPG.fit(db, n_basis=N_BASIS, hyperparams=hp)


class _Spy:
    """Counts calls of the MPG's query_vector_with_variance (wrapped on the instance)."""

    def __init__(self, monkeypatch, mpg):
        self.calls = 0
        original = mpg.query_vector_with_variance

        def spy(q):
            self.calls += 1
            return original(q)

        monkeypatch.setattr(mpg, "query_vector_with_variance", spy)


def _query_at(t):
    return QUERY_PATH.value(t).ravel()


def test_gpr_query_ports(mpg):
    system = GprQuerySystem(mpg)
    assert system.GetInputPort("query").size() == 2
    assert [system.get_output_port(i).get_name() for i in range(3)] == list(OUTPUTS)
    assert system.GetOutputPort("dmp_params").size() == mpg.param_size
    assert system.GetOutputPort("variance").size() == 1
    assert system.GetOutputPort("param_variance").size() == mpg.param_size
    for name in OUTPUTS:
        assert system.HasDirectFeedthrough(0, system.GetOutputPort(name).get_index())


def test_gpr_query_values_equal_mpg(mpg):
    system = GprQuerySystem(mpg)
    context = system.CreateDefaultContext()
    for q in (np.array([0.45, 0.05]), np.array([0.3, -0.2]), np.array([2.0, 1.0])):
        system.GetInputPort("query").FixValue(context, q)
        mean, var, normalized = mpg.query_vector_with_variance(q)
        np.testing.assert_array_equal(system.GetOutputPort("dmp_params").Eval(context),
                                      mpg.query_vector(q))
        np.testing.assert_array_equal(system.GetOutputPort("param_variance").Eval(context), var)
        np.testing.assert_array_equal(system.GetOutputPort("variance").Eval(context),
                                      [mpg.normalized_variance(q)])
        params, pvar = mpg.query(q, return_var=True)
        np.testing.assert_array_equal(system.GetOutputPort("dmp_params").Eval(context),
                                      params.to_vector())
        np.testing.assert_array_equal(system.GetOutputPort("param_variance").Eval(context), pvar.vector)
        assert 0.0 <= system.GetOutputPort("variance").Eval(context)[0] <= 1.0
    # Far outside the data the normalized variance approaches 1.
    assert system.GetOutputPort("variance").Eval(context)[0] > 0.99


def test_gpr_query_predicts_once_per_query(mpg, monkeypatch):
    spy = _Spy(monkeypatch, mpg)
    system = GprQuerySystem(mpg)
    context = system.CreateDefaultContext()
    system.GetInputPort("query").FixValue(context, [0.4, 0.1])
    for _ in range(2):
        for name in OUTPUTS:
            system.GetOutputPort(name).Eval(context)
    assert spy.calls == 1
    system.GetInputPort("query").FixValue(context, [0.5, 0.1])
    for name in reversed(OUTPUTS):
        system.GetOutputPort(name).Eval(context)
    assert spy.calls == 2


def test_query_dimension_mismatch(mpg):
    for cls in (GprQuerySystem, SampledGprQuerySystem):
        with pytest.raises(ValueError, match="expected an MPG"):
            cls(object())
        builder = DiagramBuilder()
        source = builder.AddSystem(ConstantVectorSource(np.zeros(3)))
        system = builder.AddSystem(cls(mpg))
        with pytest.raises(RuntimeError, match="size"):
            builder.Connect(source.get_output_port(), system.GetInputPort("query"))
    system = GprQuerySystem(mpg)
    with pytest.raises(Exception, match="size|dimension"):
        system.GetInputPort("query").FixValue(system.CreateDefaultContext(), np.zeros(3))


def test_sampled_ports_and_no_direct_feedthrough(mpg):
    system = SampledGprQuerySystem(mpg)
    assert [system.get_input_port(i).get_name() for i in range(2)] == ["query", "enable"]
    assert [system.get_output_port(i).get_name() for i in range(3)] == list(OUTPUTS)
    assert system.num_input_ports() == 2 and system.num_output_ports() == 4  # + query_used
    assert not system.HasOutputPort("active") and system.mpgs == [mpg]
    assert (system.period, system.offset) == (PERIOD, 0.0)
    for i in range(system.num_input_ports()):
        for j in range(system.num_output_ports()):
            assert not system.HasDirectFeedthrough(i, j)
    context = system.CreateDefaultContext()
    assert np.all(np.isnan(system.GetOutputPort("dmp_params").Eval(context)))  # not sampled yet
    with pytest.raises(ValueError, match="period"):
        SampledGprQuerySystem(mpg, period=0.0)
    with pytest.raises(ValueError, match="offset"):
        SampledGprQuerySystem(mpg, offset=-1.0)


def _sampled_diagram(mpg, *, enable=None, **kwargs):
    builder = DiagramBuilder()
    source = builder.AddSystem(TrajectorySource(QUERY_PATH))
    system = builder.AddSystem(SampledGprQuerySystem(mpg, **kwargs))
    builder.Connect(source.get_output_port(), system.GetInputPort("query"))
    if enable is not None:
        builder.Connect(builder.AddSystem(TrajectorySource(enable)).get_output_port(),
                        system.GetInputPort("enable"))
    loggers = {name: LogVectorOutput(system.GetOutputPort(name), builder, publish_period=0.01)
               for name in OUTPUTS}
    return system, builder.Build(), loggers


def _expected(mpg, t_sample):
    q = _query_at(t_sample)
    mean, var, normalized = mpg.query_vector_with_variance(q)
    return {"dmp_params": mean, "variance": np.array([normalized]), "param_variance": var}


def test_sampled_holds_between_samples(mpg, monkeypatch):
    """Samples at t = 0, 0.03, ..., 0.99 (34 in 1 s) plus one at Initialize: 35 predictions.

    Between samples the outputs are the prediction at the last sample, exactly (rtol 1e-12
    allows for the query trajectory being evaluated at a time one ulp away). A publish at a
    sample time t_k runs at the end of the step that reaches t_k, before the update at t_k,
    so the logger sees the previous sample there (the left limit).
    """
    spy = _Spy(monkeypatch, mpg)
    system, diagram, loggers = _sampled_diagram(mpg)
    sim = Simulator(diagram)
    sim.Initialize()
    assert spy.calls == 1
    context = system.GetMyContextFromRoot(sim.get_context())
    for name, value in _expected(mpg, 0.0).items():  # (one more call)
        np.testing.assert_array_equal(system.GetOutputPort(name).Eval(context), value)
    calls = spy.calls
    sim.AdvanceTo(1.0)
    assert spy.calls - calls == 34

    logs = {name: lg.FindLog(sim.get_context()) for name, lg in loggers.items()}
    times = logs["dmp_params"].sample_times()
    assert len(times) == 101
    distinct = set()
    for j, t in enumerate(times):
        k = int(np.floor(t / PERIOD + 1e-9))
        # At t = k * period a publish sees sample k - 1 (it runs before the update at t_k) --
        # unless the logger's time 0.01 j and the sample time rounded apart by an ulp.
        candidates = [k - 1, k] if k > 0 and abs(t - k * PERIOD) < 1e-9 else [k]
        matches = [c for c in candidates
                   if all(np.allclose(logs[name].data()[:, j], value, rtol=1e-12, atol=1e-15)
                          for name, value in _expected(mpg, c * PERIOD).items())]
        assert len(matches) == 1, (t, candidates, matches)
        distinct.add(matches[0])
    assert distinct == set(range(34))


def test_sampled_offset(mpg, monkeypatch):
    spy = _Spy(monkeypatch, mpg)
    _, diagram, _ = _sampled_diagram(mpg, period=0.1, offset=0.05)
    sim = Simulator(diagram)
    sim.AdvanceTo(1.0)
    assert spy.calls == 1 + 10  # Initialize, then 0.05, 0.15, ..., 0.95


def test_sampled_enable_freezes_the_plan(mpg, monkeypatch):
    enable = PiecewisePolynomial.ZeroOrderHold([0.0, 0.5, 10.0], [[1.0, 0.0, 0.0]])
    spy = _Spy(monkeypatch, mpg)
    system, diagram, loggers = _sampled_diagram(mpg, enable=enable)
    sim = Simulator(diagram)
    sim.AdvanceTo(1.0)
    assert spy.calls == 1 + 17  # Initialize and t = 0, 0.03, ..., 0.48
    context = system.GetMyContextFromRoot(sim.get_context())
    frozen = _expected(mpg, 16 * PERIOD)
    for name in OUTPUTS:
        np.testing.assert_allclose(system.GetOutputPort(name).Eval(context), frozen[name], rtol=1e-12)
    log = loggers["dmp_params"].FindLog(sim.get_context())
    after = log.sample_times() > 0.49
    np.testing.assert_array_equal(log.data()[:, after],
                                  np.repeat(log.data()[:, after][:, :1], after.sum(), axis=1))


def test_sampled_forced_update(mpg):
    system = SampledGprQuerySystem(mpg)
    context = system.CreateDefaultContext()
    q = np.array([0.6, -0.1])
    system.GetInputPort("query").FixValue(context, q)
    update = system.AllocateDiscreteVariables()
    system.CalcForcedDiscreteVariableUpdate(context, update)
    context.SetDiscreteState(update)
    np.testing.assert_array_equal(system.GetOutputPort("dmp_params").Eval(context), mpg.query_vector(q))


def test_dmp_system_starts_from_sampled_plan(mpg):
    """SampledGprQuerySystem -> DmpSystem: the DMP starts from the y0 and g of the first sample.

    Simulator.Initialize applies DmpSystem's (unrestricted) initialization event before the
    sampler's (discrete) one, so DmpSystem applies its start again at the first step.
    """
    builder = DiagramBuilder()
    source = builder.AddSystem(TrajectorySource(QUERY_PATH))
    sampler = builder.AddSystem(SampledGprQuerySystem(mpg))
    dmp = builder.AddSystem(DmpSystem(n_basis=N_BASIS, dof=mpg.dof, goal_filter_time_constant=0.05))
    builder.Connect(source.get_output_port(), sampler.GetInputPort("query"))
    builder.Connect(sampler.GetOutputPort("dmp_params"), dmp.GetInputPort("dmp_params"))
    sim = Simulator(builder.Build())
    sim.get_mutable_integrator().set_target_accuracy(1e-8)
    first = mpg.query(_query_at(0.0))
    sim.AdvanceTo(1e-6)
    context = dmp.GetMyContextFromRoot(sim.get_context())
    np.testing.assert_allclose(dmp.GetOutputPort("y_desired").Eval(context), first.y0, atol=1e-11)  # ~0: 8.5e-13
    np.testing.assert_allclose(dmp.GetOutputPort("filtered_goal").Eval(context), first.g, atol=1e-12)
    sim.AdvanceTo(3.0)  # the goal moves with the query until t = 2 and the DMP follows it
    last = mpg.query(_query_at(2.0))
    np.testing.assert_allclose(dmp.GetOutputPort("y_desired").Eval(context), last.g, atol=1.5e-4)  # measured 1.2e-4


# ------------------------------------------------------------------ several MPGs (primitives)


@pytest.fixture(scope="module")
def mpg_shifted(mpg):
    """A second primitive: the same reaches with every goal moved by +0.2 (same N, dof, query)."""
    base = list(mpg_database())
    db = dd.TrajectoryDatabase.from_arrays(queries=[ex.query for ex in base], t=[ex.t for ex in base],
                                           y=[ex.y + 0.2 for ex in base])
    return dd.MPG.fit(db, n_basis=N_BASIS, hyperparams=mpg.hyperparams)


def mpg_database():
    """2-DOF minimum-jerk reaches on a 3 x 3 grid of goals (see :func:`mpg`)."""
    return minjerk_2dof_database()


def _switching_diagram(mpgs, primitive, *, query, enable=None, **kwargs):
    builder = DiagramBuilder()
    system = builder.AddSystem(SampledGprQuerySystem(mpgs=mpgs, **kwargs))
    for port, value in (("query", query), ("enable", enable)):
        if value is None:
            continue
        source = (builder.AddSystem(TrajectorySource(value)) if isinstance(value, PiecewisePolynomial)
                  else builder.AddSystem(ConstantVectorSource(np.asarray(value, float))))
        builder.Connect(source.get_output_port(), system.GetInputPort(port))
    source = builder.AddSystem(TrajectorySource(primitive))
    builder.Connect(source.get_output_port(), system.GetInputPort("primitive"))
    loggers = {name: LogVectorOutput(system.GetOutputPort(name), builder, publish_period=0.01)
               for name in ("dmp_params", "active", "query_used", "variance")}
    return system, builder.Build(), loggers


def test_several_mpgs_sample_the_selected_one(mpg, mpg_shifted):
    """primitive 0 on [0, 0.5) s, 1 after: every sample predicts with the MPG it selects (and
    says which in ``active``); the query is clamped to that MPG's box."""
    primitive = PiecewisePolynomial.ZeroOrderHold([0.0, 0.5, 2.0], np.array([[0.0, 1.0, 1.0]]))
    bounds = [([0.3, -0.2], [0.7, 0.2]), ([0.4, -0.1], [0.6, 0.1])]
    system, diagram, loggers = _switching_diagram([mpg, mpg_shifted], primitive, query=QUERY_PATH,
                                                  query_bounds=bounds)
    assert system.num_input_ports() == 3 and system.HasOutputPort("active")
    assert system.mpg is mpg and system.mpgs == [mpg, mpg_shifted]
    np.testing.assert_array_equal(system.query_bounds[1][0], [0.4, -0.1])
    simulator = Simulator(diagram)
    simulator.AdvanceTo(1.0)
    context = simulator.get_context()
    logs = {name: sink.FindLog(context) for name, sink in loggers.items()}
    t = logs["active"].sample_times()
    active = logs["active"].data()[0]
    # The sample at 0.51 s (0.5 + 1 ms is the first after the switch: 0.51 = 17 x 0.03) is MPG 1's.
    assert np.all(active[t < 0.5] == 0.0) and np.all(active[t > 0.52] == 1.0)
    for k in (10, 80):  # t = 0.1 s (sampled at 0.09 s) and 0.8 s (sampled at 0.78 s)
        t_sample = 0.03 * np.floor(t[k] / 0.03 + 1e-9)
        index = int(active[k])
        lo, hi = (np.asarray(b) for b in bounds[index])
        q = np.clip(_query_at(t_sample), lo, hi)
        np.testing.assert_allclose(logs["query_used"].data()[:, k], q, rtol=1e-12, atol=1e-15)
        mean, _, normalized = [mpg, mpg_shifted][index].query_vector_with_variance(q)
        np.testing.assert_allclose(logs["dmp_params"].data()[:, k], mean, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(logs["variance"].data()[0, k], normalized, rtol=1e-12, atol=1e-15)
    # The shifted primitive's goals are 0.2 higher: the held goal jumped at the switch.
    goal = logs["dmp_params"].data()[1:3]
    assert goal[:, t > 0.6].mean() - goal[:, t < 0.4].mean() > 0.27  # measured 0.324


def test_several_mpgs_enable_and_bad_inputs(mpg, mpg_shifted):
    primitive = PiecewisePolynomial.ZeroOrderHold([0.0, 2.0], np.array([[1.0, 1.0]]))
    system, diagram, _ = _switching_diagram([mpg, mpg_shifted], primitive, query=[0.5, 0.0], enable=[0.0])
    calls = []
    sample = system._sample
    system._sample = lambda c, s: calls.append(c.get_time()) or sample(c, s)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.1)
    assert calls == [0.0]  # the initialization only: enable = 0 keeps the held plan
    assert system.GetOutputPort("active").Eval(system.GetMyContextFromRoot(simulator.get_context()))[0] == 1.0
    bad = PiecewisePolynomial.ZeroOrderHold([0.0, 2.0], np.array([[2.0, 2.0]]))
    _, diagram, _ = _switching_diagram([mpg, mpg_shifted], bad, query=[0.5, 0.0])
    with pytest.raises(ValueError, match=r"input 'primitive' at t = 0 s is 2.0; it selects one of 2 MPGs"):
        Simulator(diagram).Initialize()
    small = dd.MPG.fit(mpg_database(), n_basis=N_BASIS - 2, hyperparams=mpg.hyperparams)
    with pytest.raises(ValueError, match=r"mpgs\[1\] has n_basis=6"):
        SampledGprQuerySystem(mpgs=[mpg, small])
    with pytest.raises(ValueError, match="exactly one of mpg and mpgs"):
        SampledGprQuerySystem(mpg, mpgs=[mpg])
    with pytest.raises(ValueError, match="mpgs is empty"):
        SampledGprQuerySystem(mpgs=[])
    with pytest.raises(ValueError, match=r"mpgs\[0\]: expected an MPG"):
        SampledGprQuerySystem(mpgs=["not an MPG"])
    with pytest.raises(ValueError, match="one \\(lo, hi\\) per MPG \\(2\\), got 1"):
        SampledGprQuerySystem(mpgs=[mpg, mpg_shifted], query_bounds=[([0, 0], [1, 1])])
    with pytest.raises(ValueError, match=r"query_bounds\[0\] has lo > hi"):
        SampledGprQuerySystem(mpg, query_bounds=[([1, 0], [0, 1])])
    with pytest.raises(ValueError, match=r"query_bounds\[0\] must be two vectors of 2 numbers"):
        SampledGprQuerySystem(mpg, query_bounds=[([0, 0, 0], [1, 1, 1])])
