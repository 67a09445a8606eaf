"""Tests for drake_dmp.systems.vision."""

import dataclasses

import numpy as np
import pytest
from pydrake.common import FindResourceOrThrow
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drake_dmp.systems.vision import (
    BodyPositionExtractor,
    NoisyVision,
    SystematicVisionError,
    VisionConfig,
    VisionFaults,
    add_noisy_vision,
    seed_vision_noise,
)

P_TRUE = np.array([0.10, -0.10, 0.12])


def _box_samples(error, n, rng):
    c, h = error.workspace_center, error.workspace_half_extent
    return c + h * rng.uniform(-1.0, 1.0, size=(n, 3))


def _simulate(config, *, seed, duration, p_true=P_TRUE, faults=None):
    """Simulates vision of a fixed point; returns one row per periodic frame.

    Returns (times, estimates (N, 3), valid (N,)), one entry per frame, deduplicated with the
    sample_count output (the logger publishes every step).
    """
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(np.asarray(p_true, dtype=float)))
    vision = add_noisy_vision(builder, config=config, seed=seed,
                              p_WO_true_port=source.get_output_port(), faults=faults)
    est_log = LogVectorOutput(vision.GetOutputPort("p_WO_estimated"), builder)
    valid_log = LogVectorOutput(vision.GetOutputPort("valid"), builder)
    count_log = LogVectorOutput(vision.GetOutputPort("sample_count"), builder)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    seed_vision_noise(vision, simulator.get_mutable_context())
    simulator.AdvanceTo(duration)
    ctx = simulator.get_context()
    counts = count_log.FindLog(ctx).data()[0]
    keep = np.flatnonzero(np.diff(counts, prepend=0.0) > 0)
    assert np.all(np.diff(counts[keep]) == 1.0)  # no frame missed by the dedup
    times = count_log.FindLog(ctx).sample_times()[keep]
    return (times, est_log.FindLog(ctx).data()[:, keep].T,
            valid_log.FindLog(ctx).data()[0, keep], vision)


# ---------------------------------------------------------------- config


def test_config_yaml_defaults_and_override():
    cfg = yaml_load_typed(schema=VisionConfig, data="{noise_std: 0.003, bias_seed: 7}")
    assert cfg.noise_std == 0.003 and cfg.bias_seed == 7
    assert cfg.period == pytest.approx(1.0 / 30.0)
    assert cfg.bias_mean_magnitude == 0.018
    cfg = yaml_load_typed(schema=VisionConfig, data="{workspace_center: [0.5, 0, 0.3]}")
    assert cfg.workspace_center == [0.5, 0.0, 0.3]


def test_config_yaml_rejects_unknown_key():
    with pytest.raises(RuntimeError, match="bias_sead"):
        yaml_load_typed(schema=VisionConfig, data="{bias_sead: 3}")


@pytest.mark.parametrize("field, value", [
    ("period", 0.0), ("noise_std", -1.0), ("dropout_probability", 1.5),
    ("outlier_probability", -0.1), ("bias_length_scale", 0.0),
    ("workspace_half_extent", [0.1, 0.0, 0.1]), ("workspace_center", [0.0, 0.0]),
    ("bias_num_features", 0), ("outlier_gate", 0.0),
])
def test_bad_config_raises_naming_the_field(field, value):
    cfg = dataclasses.replace(VisionConfig(), **{field: value})
    with pytest.raises(ValueError, match=field):
        NoisyVision(cfg)


# ---------------------------------------------------------------- error field


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("magnitude", [0.018, 0.005])
def test_bias_mean_magnitude_over_workspace(seed, magnitude):
    cfg = VisionConfig(bias_seed=seed, bias_mean_magnitude=magnitude)
    error = SystematicVisionError.from_config(cfg)
    # Exact on the calibration grid, and within 2.2% over uniform random points of the box
    # (seeded; measured at most 1.83%).
    grid = error.calibration_grid()
    assert np.mean(np.linalg.norm(error(grid), axis=1)) == pytest.approx(magnitude, rel=1e-12)
    p = _box_samples(error, 20000, np.random.default_rng(100 + seed))
    assert np.mean(np.linalg.norm(error(p), axis=1)) == pytest.approx(magnitude, rel=0.022)


def test_bias_is_deterministic_and_depends_on_seed():
    p = _box_samples(SystematicVisionError.from_config(VisionConfig()), 50,
                     np.random.default_rng(0))
    e0 = SystematicVisionError.from_config(VisionConfig(bias_seed=3))(p)
    e1 = SystematicVisionError.from_config(VisionConfig(bias_seed=3))(p)
    e2 = SystematicVisionError.from_config(VisionConfig(bias_seed=4))(p)
    np.testing.assert_array_equal(e0, e1)
    assert np.max(np.abs(e0 - e2)) > 0.033  # measured 0.040 m


def test_bias_vectorized_shapes():
    error = SystematicVisionError.from_config(VisionConfig())
    p = _box_samples(error, 24, np.random.default_rng(1)).reshape(2, 3, 4, 3)
    e = error(p)
    assert e.shape == p.shape
    np.testing.assert_allclose(e[1, 2, 3], error(p[1, 2, 3]), rtol=0, atol=1e-15)
    assert error.jacobian(p).shape == (2, 3, 4, 3, 3)
    np.testing.assert_allclose(error.estimate(p), p + e)
    with pytest.raises(ValueError):
        error(np.zeros((4, 2)))


def test_bias_is_smooth():
    """Finite differences never exceed the analytic Lipschitz bound L = sum_k |a_k||w_k|.

    Since de/dp = -sum_k a_k w_k^T sin(.), ||de/dp||_2 <= sum_k |a_k| |w_k| everywhere. For
    K features with w ~ N(0, I/l^2), E|w| ~ sqrt(3)/l; with the mean magnitude m this gives
    L ~ K |a| sqrt(3)/l with |e| ~ |a| sqrt(K/2), i.e. L ~ sqrt(6 K) m / l (about 0.83 for the
    defaults). The default draw (seeded) gives 0.93 of that scale: the bound is 1.2x that.
    """
    cfg = VisionConfig()
    error = SystematicVisionError.from_config(cfg)
    lipschitz = error.lipschitz_bound()
    scale = np.sqrt(6 * cfg.bias_num_features) * cfg.bias_mean_magnitude / cfg.bias_length_scale
    assert 0 < lipschitz < 1.12 * scale  # measured 0.771 = 0.928 x scale
    rng = np.random.default_rng(2)
    p = _box_samples(error, 5000, rng)
    for h in [1e-2, 1e-4]:
        d = rng.normal(size=p.shape)
        d *= h / np.linalg.norm(d, axis=1, keepdims=True)
        ratio = np.linalg.norm(error(p + d) - error(p), axis=1) / h
        assert np.max(ratio) <= lipschitz
    # The analytic Jacobian matches central differences.
    h = 1e-6
    jac_fd = np.stack([(error(p[:20] + h * ei) - error(p[:20] - h * ei)) / (2 * h)
                       for ei in np.eye(3)], axis=-1)
    np.testing.assert_allclose(error.jacobian(p[:20]), jac_fd, atol=1e-8)


def test_zero_bias():
    error = SystematicVisionError.from_config(VisionConfig(bias_mean_magnitude=0.0))
    assert np.all(error(np.ones((5, 3))) == 0.0)


# ---------------------------------------------------------------- the system


def _fixed_context(vision, *, p_true=P_TRUE, noise=(0.0, 0.0, 0.0), uniform=(0.5, 0.5)):
    context = vision.CreateDefaultContext()
    vision.GetInputPort("p_WO_true").FixValue(context, np.asarray(p_true, dtype=float))
    vision.GetInputPort("noise").FixValue(context, np.asarray(noise, dtype=float))
    vision.GetInputPort("uniform").FixValue(context, np.asarray(uniform, dtype=float))
    return context


def _frame(vision, context):
    """Applies one periodic frame to context (as the Simulator would)."""
    update = vision.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(update)


def _outputs(vision, context):
    return (vision.GetOutputPort("p_WO_estimated").Eval(context),
            vision.GetOutputPort("valid").Eval(context)[0],
            vision.GetOutputPort("sample_count").Eval(context)[0])


def test_ports_and_no_direct_feedthrough():
    vision = NoisyVision(VisionConfig())
    assert [vision.get_input_port(i).get_name() for i in range(vision.num_input_ports())] == [
        "p_WO_true", "noise", "uniform"]
    assert [vision.get_output_port(i).get_name() for i in range(vision.num_output_ports())] == [
        "p_WO_estimated", "valid", "sample_count"]
    assert not vision.HasAnyDirectFeedthrough()
    for i in range(vision.num_input_ports()):
        for o in range(vision.num_output_ports()):
            assert not vision.HasDirectFeedthrough(i, o)
    attribute = vision.GetUniquePeriodicDiscreteUpdateAttribute()
    assert attribute.period_sec() == pytest.approx(1.0 / 30.0)


def test_update_reproduces_bias_plus_noise_exactly():
    cfg = VisionConfig(noise_std=0.004)
    vision = NoisyVision(cfg)
    noise = np.array([0.3, -1.2, 2.0])
    context = _fixed_context(vision, noise=noise)
    expected = P_TRUE + vision.systematic_error(P_TRUE) + cfg.noise_std * noise
    # The initialization event (acquisition frame).
    vision.ExecuteInitializationEvents(context)
    estimate, valid, count = _outputs(vision, context)
    np.testing.assert_array_equal(estimate, expected)
    assert valid == 1.0 and count == 0.0
    # A periodic frame.
    noise2 = np.array([-0.5, 0.1, 0.7])
    vision.GetInputPort("noise").FixValue(context, noise2)
    _frame(vision, context)
    estimate, valid, count = _outputs(vision, context)
    np.testing.assert_array_equal(
        estimate, P_TRUE + vision.systematic_error(P_TRUE) + cfg.noise_std * noise2)
    assert valid == 1.0 and count == 1.0
    # The forced discrete update is the same frame.
    values = vision.AllocateDiscreteVariables()
    vision.CalcForcedDiscreteVariableUpdate(context, values)
    np.testing.assert_array_equal(values.get_vector(0).CopyToVector(), estimate)
    assert values.get_vector(2).GetAtIndex(0) == 2.0


def test_simulation_reproduces_bias_plus_noise_exactly():
    """Moving object from a plant: estimate == p + e(p) + std * noise with the source's noise."""
    cfg = VisionConfig()
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    Parser(plant).AddModels(FindResourceOrThrow("drake/examples/acrobot/Acrobot.urdf"))
    plant.Finalize()
    extractor = builder.AddSystem(BodyPositionExtractor(plant, plant.GetBodyByName("lower_link")))
    builder.Connect(plant.get_body_poses_output_port(), extractor.GetInputPort("body_poses"))
    vision = add_noisy_vision(builder, config=cfg, seed=5,
                              p_WO_true_port=extractor.GetOutputPort("p_WB"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(root), [0.4, 0.3])
    plant.SetVelocities(plant.GetMyMutableContextFromRoot(root), [1.0, -1.0])
    seed_vision_noise(vision, root)
    simulator.Initialize()
    noise_source = vision.random_sources[0]
    extractor_ctx = extractor.GetMyContextFromRoot(root)
    moved = []
    for k in [6, 15, 27]:
        # At AdvanceTo(t_k) frame k is not yet taken (Drake handles the updates at t_k at the
        # start of the next step), so this is the position frame k sees. Just after t_k the
        # noise source holds the sample frame k read, and the state holds frame k.
        t_k = k * cfg.period
        simulator.AdvanceTo(t_k)
        p_true = extractor.GetOutputPort("p_WB").Eval(extractor_ctx).copy()
        moved.append(p_true)
        simulator.AdvanceTo(t_k + 1e-4)
        noise = noise_source.get_output_port(0).Eval(noise_source.GetMyContextFromRoot(root))
        estimate = vision.GetOutputPort("p_WO_estimated").Eval(vision.GetMyContextFromRoot(root))
        np.testing.assert_allclose(
            estimate, p_true + vision.systematic_error(p_true) + cfg.noise_std * noise,
            rtol=0, atol=1e-12)
    assert np.linalg.norm(moved[0] - moved[-1]) > 0.48  # the object did move: measured 0.576 m


def test_body_position_extractor():
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    Parser(plant).AddModels(FindResourceOrThrow("drake/examples/acrobot/Acrobot.urdf"))
    plant.Finalize()
    extractor = builder.AddSystem(BodyPositionExtractor(plant, "upper_link"))
    builder.Connect(plant.get_body_poses_output_port(), extractor.GetInputPort("body_poses"))
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    plant_ctx = plant.GetMyMutableContextFromRoot(root)
    plant.SetPositions(plant_ctx, [0.7, -0.2])
    p = extractor.GetOutputPort("p_WB").Eval(extractor.GetMyContextFromRoot(root))
    expected = plant.EvalBodyPoseInWorld(plant_ctx, plant.GetBodyByName("upper_link"))
    np.testing.assert_allclose(p, expected.translation(), atol=1e-15)
    assert extractor.HasDirectFeedthrough(0, 0)


def test_noise_statistics():
    """3000 frames of a fixed point: residual mean and std match the config.

    Residual r = estimate - (p + e(p)) = std * n, n ~ N(0, I) i.i.d. With N = 3000 per axis
    the sample mean has standard error std / sqrt(N) = 3.7e-5 m: we allow 4.5 of them. The
    sample std has relative standard error ~ 1 / sqrt(2 N) = 1.3%: we allow 5% (~3.9 sigma).
    Consecutive frames are independent: lag-1 correlation within 4.5 / sqrt(N) of 0.
    """
    cfg = VisionConfig(noise_std=0.002)
    times, estimates, valid, vision = _simulate(cfg, seed=11, duration=100.0)
    n = len(times)
    assert n == 3000
    assert np.all(valid == 1.0)
    residual = estimates - (P_TRUE + vision.systematic_error(P_TRUE))
    assert np.all(np.abs(residual.mean(axis=0)) < 4.5 * cfg.noise_std / np.sqrt(n))
    np.testing.assert_allclose(residual.std(axis=0, ddof=1), cfg.noise_std, rtol=0.05)
    for axis in range(3):
        r = residual[:, axis]
        lag1 = np.corrcoef(r[:-1], r[1:])[0, 1]
        assert abs(lag1) < 4.5 / np.sqrt(n)


def test_frames_at_30_hz():
    times, _, _, _ = _simulate(VisionConfig(), seed=0, duration=1.0)
    assert len(times) == 30  # frames at 0, 1/30, ..., 29/30 are processed by AdvanceTo(1)
    np.testing.assert_allclose(np.diff(times), 1.0 / 30.0, rtol=1e-9)


def test_same_seed_same_run_different_seed_differs():
    cfg = VisionConfig(dropout_probability=0.2, outlier_probability=0.1)
    _, a, va, _ = _simulate(cfg, seed=42, duration=2.0)
    _, b, vb, _ = _simulate(cfg, seed=42, duration=2.0)
    _, c, _, _ = _simulate(cfg, seed=43, duration=2.0)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(va, vb)
    assert a.shape == c.shape and np.max(np.abs(a - c)) > 0.0069  # measured 0.0084 m


def test_dropouts():
    """Invalid fraction ~ p (binomial std sqrt(p(1-p)/N) = 0.0084 for N=3000: allow 4.5 of
    them); every invalid frame holds the previous estimate exactly."""
    p = 0.3
    cfg = VisionConfig(dropout_probability=p)
    _, estimates, valid, _ = _simulate(cfg, seed=3, duration=100.0)
    n = len(valid)
    assert abs(np.mean(valid == 0.0) - p) < 4.5 * np.sqrt(p * (1 - p) / n)
    invalid = np.flatnonzero(valid[1:] == 0.0) + 1
    np.testing.assert_array_equal(estimates[invalid], estimates[invalid - 1])
    ok = np.flatnonzero(valid[1:] == 1.0) + 1
    assert np.all(np.any(estimates[ok] != estimates[ok - 1], axis=1))


def test_dropout_holds_with_fixed_inputs():
    vision = NoisyVision(VisionConfig(dropout_probability=0.5))
    context = _fixed_context(vision, noise=[1.0, 0.0, 0.0])
    vision.ExecuteInitializationEvents(context)
    first, _, _ = _outputs(vision, context)
    vision.GetInputPort("noise").FixValue(context, np.array([0.0, 1.0, 0.0]))
    vision.GetInputPort("uniform").FixValue(context, np.array([0.1, 0.9]))  # 0.1 < 0.5: drop
    _frame(vision, context)
    estimate, valid, count = _outputs(vision, context)
    np.testing.assert_array_equal(estimate, first)
    assert valid == 0.0 and count == 1.0


def test_non_finite_measurement_is_a_dropped_frame():
    # Nothing seen (NaN true position, e.g. the object left the view): hold, valid = 0.
    vision = NoisyVision(VisionConfig())
    context = _fixed_context(vision)
    vision.ExecuteInitializationEvents(context)
    first, _, _ = _outputs(vision, context)
    vision.GetInputPort("p_WO_true").FixValue(context, np.array([np.nan, 0.0, 0.0]))
    _frame(vision, context)
    estimate, valid, count = _outputs(vision, context)
    np.testing.assert_array_equal(estimate, first)
    assert valid == 0.0 and count == 1.0


def test_outlier_rejected_then_reacquired():
    cfg = VisionConfig(outlier_probability=0.5, outlier_magnitude=0.2, outlier_gate=0.1,
                       max_consecutive_rejections=2)
    vision = NoisyVision(cfg)
    noise = np.array([0.0, 0.0, 1.0])
    context = _fixed_context(vision, noise=noise)
    vision.ExecuteInitializationEvents(context)
    clean = P_TRUE + vision.systematic_error(P_TRUE) + cfg.noise_std * noise
    np.testing.assert_array_equal(_outputs(vision, context)[0], clean)
    # uniform[1] = 0.1 < 0.5: outlier of 0.2 m along the noise direction -> jump > gate.
    vision.GetInputPort("uniform").FixValue(context, np.array([0.9, 0.1]))
    for _ in range(2):
        _frame(vision, context)
        estimate, valid, _ = _outputs(vision, context)
        np.testing.assert_array_equal(estimate, clean)
        assert valid == 0.0
    # Third consecutive jump: accepted as a re-acquisition.
    _frame(vision, context)
    estimate, valid, _ = _outputs(vision, context)
    np.testing.assert_allclose(estimate, clean + [0.0, 0.0, 0.2], atol=1e-15)
    assert valid == 1.0


def test_outlier_passes_without_rejection():
    cfg = VisionConfig(outlier_probability=1.0, outlier_magnitude=0.2, reject_outliers=False)
    vision = NoisyVision(cfg)
    noise = np.array([3.0, 4.0, 0.0])
    context = _fixed_context(vision, noise=noise)
    vision.ExecuteInitializationEvents(context)  # the acquisition frame has no outlier
    clean = P_TRUE + vision.systematic_error(P_TRUE) + cfg.noise_std * noise
    _frame(vision, context)
    estimate, valid, _ = _outputs(vision, context)
    np.testing.assert_allclose(estimate, clean + 0.2 * noise / 5.0, atol=1e-15)
    assert valid == 1.0


def test_outlier_fraction_rejected_in_simulation():
    """With rejection on, the accepted estimates never jump by an outlier."""
    cfg = VisionConfig(outlier_probability=0.1)
    _, estimates, valid, vision = _simulate(cfg, seed=8, duration=20.0)
    clean = P_TRUE + vision.systematic_error(P_TRUE)
    assert np.max(np.linalg.norm(estimates - clean, axis=1)) < 2.9 * cfg.noise_std * np.sqrt(3)  # measured 2.35x
    n = len(valid)
    assert abs(np.mean(valid == 0.0) - 0.1) < 4.5 * np.sqrt(0.1 * 0.9 / n)


def test_seed_requires_helper():
    vision = NoisyVision(VisionConfig())
    with pytest.raises(ValueError, match="add_noisy_vision"):
        seed_vision_noise(vision, vision.CreateDefaultContext())


def test_feedback_through_vision_is_not_an_algebraic_loop():
    """p_WO_true computed from the vision's own output: builds and simulates (no loop)."""
    from pydrake.systems.primitives import Gain

    builder = DiagramBuilder()
    gain = builder.AddSystem(Gain(k=1.0, size=3))
    vision = add_noisy_vision(builder, config=VisionConfig(), seed=1,
                              p_WO_true_port=gain.get_output_port())
    builder.Connect(vision.GetOutputPort("p_WO_estimated"), gain.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    seed_vision_noise(vision, simulator.get_mutable_context())
    simulator.AdvanceTo(0.1)


def test_not_a_config_raises():
    with pytest.raises(ValueError, match="VisionConfig"):
        NoisyVision({"period": 0.1})


# ---------------------------------------------------------------- scheduled faults, set_estimate


def test_scheduled_faults_drop_and_corrupt_exactly_those_frames_with_the_same_noise():
    """add_noisy_vision(faults=...): the scheduled frames are dropped (held) or carry an outlier
    that the gate rejects; every other frame is the fault-free run's, same seed."""
    cfg = VisionConfig(dropout_probability=1e-12, outlier_probability=1e-12)
    faults = VisionFaults(dropped_frames=[5, 6, 7], outlier_frames=[12])
    times, est, valid, vision = _simulate(cfg, seed=4, duration=0.6, faults=faults)
    _, ref, ref_valid, plain = _simulate(cfg, seed=4, duration=0.6)
    assert vision.fault_schedule is not None and plain.fault_schedule is None
    assert vision.fault_schedule.dropped_frames == (5, 6, 7)
    assert len(vision.random_sources) == 2
    np.testing.assert_allclose(np.diff(times), cfg.period, rtol=1e-9)  # row k: periodic frame k
    invalid = np.flatnonzero(valid == 0.0)
    np.testing.assert_array_equal(invalid, [5, 6, 7, 12])  # the outlier of 20 cm is rejected by the gate
    assert np.all(ref_valid == 1.0)
    np.testing.assert_array_equal(est[:5], ref[:5])  # the same noise up to the first fault
    np.testing.assert_array_equal(est[5:8], np.repeat(ref[4:5], 3, axis=0))  # held through the drop
    np.testing.assert_array_equal(est[8:12], ref[8:12])  # then the same frames again
    np.testing.assert_array_equal(est[12], est[11])  # the outlier frame is held
    np.testing.assert_array_equal(est[13:], ref[13:])
    with pytest.raises(ValueError, match="VisionFaults"):
        add_noisy_vision(DiagramBuilder(), config=cfg, seed=0,
                         p_WO_true_port=ConstantVectorSource(P_TRUE).get_output_port(), faults=[5])


def test_set_estimate_sets_the_held_estimate_in_the_context():
    vision = NoisyVision(VisionConfig())
    context = vision.CreateDefaultContext()
    p = np.array([0.2, -0.1, 0.05])
    vision.set_estimate(context, p)
    np.testing.assert_array_equal(vision.GetOutputPort("p_WO_estimated").Eval(context), p)
    other = vision.CreateDefaultContext()  # no state outside the context
    assert not np.array_equal(vision.GetOutputPort("p_WO_estimated").Eval(other), p)
    with pytest.raises(ValueError, match="set_estimate"):
        vision.set_estimate(context, [0.1, np.nan, 0.0])
    with pytest.raises(ValueError, match="set_estimate"):
        vision.set_estimate(context, [0.1, 0.2])

