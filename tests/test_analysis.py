"""Tests for drake_dmp.analysis: named signals from Drake logs, and the run analysis functions."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_dmp._io import FormatError, atomic_save_npz
from drake_dmp.analysis import NamedSignals, TrackingError, named_signals, settling_time, switch_times, tracking_error

JOINTS = ("iiwa_joint_1", "iiwa_joint_2", "iiwa_joint_3")


@pytest.fixture(scope="module")
def logged():
    """A TrajectorySource ramping [t, 2 t, 1 - t] (and its 3 derivatives) on [0, 1] s, logged
    every 0.1 s by LogVectorOutput; returns (logger, simulator)."""
    builder = DiagramBuilder()
    ramp = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.array([[0.0, 1.0], [0.0, 2.0], [1.0, 0.0]]))
    source = builder.AddSystem(TrajectorySource(ramp, output_derivative_order=1))
    logger = LogVectorOutput(source.get_output_port(), builder, publish_period=0.1)
    logger.set_name("q_logger")
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.5)
    return logger, simulator


def _names():
    return list(JOINTS) + [f"{j}_velocity" for j in JOINTS]


def test_named_signals_from_a_drake_logger(logged):
    logger, simulator = logged
    signals = named_signals(logger, simulator.get_context(), _names())
    np.testing.assert_allclose(signals.t, 0.1 * np.arange(6), atol=1e-12)
    assert signals.names == tuple(_names())
    assert signals.num_samples == 6
    np.testing.assert_allclose(signals["iiwa_joint_1"], signals.t, atol=1e-12)
    np.testing.assert_allclose(signals.signals["iiwa_joint_2"], 2 * signals.t, atol=1e-12)
    np.testing.assert_allclose(signals["iiwa_joint_3"], 1 - signals.t, atol=1e-12)
    np.testing.assert_allclose(signals["iiwa_joint_3_velocity"], -1.0, atol=1e-12)
    assert signals.data.shape == (6, 6)
    np.testing.assert_array_equal(signals.data.T, logger.FindLog(simulator.get_context()).data())
    assert "iiwa_joint_2" in signals and "iiwa_joint_9" not in signals
    assert list(signals.signals) == _names() and len(signals.signals) == 6
    # The log itself, without a context.
    same = named_signals(logger.FindLog(simulator.get_context()), None, _names())
    assert same == signals
    assert "6 samples, t in [0, 0.5] s; 6 signals: iiwa_joint_1" in repr(signals)
    with pytest.raises(ValueError):
        signals["iiwa_joint_1"][0] = 5.0  # read-only: a NamedSignals never changes


def test_named_signals_errors(logged):
    logger, simulator = logged
    context = simulator.get_context()
    with pytest.raises(ValueError, match=r"named_signals \(logger 'q_logger', 6 signals\): 3 names for 6 "
                                         "signals; give one name per signal"):
        named_signals(logger, context, JOINTS)
    duplicate = _names()
    duplicate[4] = "iiwa_joint_2"
    with pytest.raises(ValueError, match=r"duplicate name 'iiwa_joint_2' \(names\[1\] and names\[4\]\)"):
        named_signals(logger, context, duplicate)
    with pytest.raises(TypeError, match="names must be a sequence of strings"):
        named_signals(logger, context, "iiwa_joint_1")
    with pytest.raises(TypeError, match=r"names\[2\] must be a non-empty string, got 3"):
        named_signals(logger, context, ["a", "b", 3, "d", "e", "f"])
    with pytest.raises(TypeError, match="needs the context"):
        named_signals(logger, None, _names())
    with pytest.raises(TypeError, match="pass context=None"):
        named_signals(logger.FindLog(context), context, _names())
    with pytest.raises(TypeError, match="must be a VectorLogSink .* got ndarray"):
        named_signals(np.zeros((6, 6)), None, _names())
    signals = named_signals(logger, context, _names())
    with pytest.raises(KeyError, match="no signal named 'joint_1'; the signals are: iiwa_joint_1, iiwa_joint_2, "
                                       "iiwa_joint_3, iiwa_joint_1_velocity"):
        signals["joint_1"]
    with pytest.raises(KeyError, match="no signal named 'x'"):
        signals.signals["x"]


def test_between_select_and_join():
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    signals = NamedSignals(t, np.arange(10.0).reshape(5, 2), ["a", "b"])
    part = signals.between(0.1, 0.3)
    np.testing.assert_array_equal(part.t, [0.1, 0.2, 0.3])  # both ends included
    np.testing.assert_array_equal(part["b"], [3.0, 5.0, 7.0])
    np.testing.assert_array_equal(signals.between(0.35, 9.0)["a"], [8.0])
    with pytest.raises(ValueError, match=r"no sample in \[0.45, 0.5\] s; the log spans \[0, 0.4\] s"):
        signals.between(0.45, 0.5)
    with pytest.raises(ValueError, match="t1 = 0.1 is before t0 = 0.2"):
        signals.between(0.2, 0.1)
    with pytest.raises(ValueError, match="t0 must be a finite real number"):
        signals.between(float("nan"), 0.1)
    swapped = signals.select(["b", "a"])
    assert swapped.names == ("b", "a")
    np.testing.assert_array_equal(swapped.data, signals.data[:, ::-1])
    with pytest.raises(KeyError, match="the signals are: a, b"):
        signals.select(["c"])
    joined = NamedSignals.join(signals, NamedSignals(t, -np.ones((5, 1)), ["mode"]))
    assert joined.names == ("a", "b", "mode")
    np.testing.assert_array_equal(joined["mode"], -1.0)
    with pytest.raises(ValueError, match=r"duplicate name 'a'"):
        NamedSignals.join(signals, signals.select(["a"]))
    with pytest.raises(ValueError, match=r"parts\[1\] is sampled at other times"):
        NamedSignals.join(signals, NamedSignals(t[:3], np.zeros((3, 1)), ["c"]))


def test_constructor_checks():
    with pytest.raises(ValueError, match="data has 3 samples .* but t has 2"):
        NamedSignals([0.0, 1.0], np.zeros((3, 1)), ["a"])
    with pytest.raises(ValueError, match=r"times must be non-decreasing: t\[2\] = 0.5 < t\[1\] = 1"):
        NamedSignals([0.0, 1.0, 0.5], np.zeros((3, 1)), ["a"])
    with pytest.raises(ValueError, match=r"t\[1\] is not finite \(nan\)"):
        NamedSignals([0.0, np.nan], np.zeros((2, 1)), ["a"])
    with pytest.raises(ValueError, match=r"must be 2-D, got shape \(3,\) \(samples along the first axis"):
        NamedSignals([0.0, 1.0, 2.0], np.zeros(3), ["a"])
    with pytest.raises(ValueError, match="must hold real numbers, got dtype complex128"):
        NamedSignals([0.0], np.zeros((1, 1), dtype=complex), ["a"])
    # NaN in a signal is kept (e.g. a sampled plan before its first sample).
    assert np.isnan(NamedSignals([0.0, 1.0], [[np.nan], [1.0]], ["a"])["a"][0])


def test_save_and_load_round_trip(tmp_path):
    t = np.linspace(0.0, 1.0, 11)
    data = np.stack([np.sin(t), np.cos(t), np.where(t > 0.5, 1.0, 0.0)], axis=1)
    data[0, 1] = np.nan
    signals = NamedSignals(t, data, ["iiwa_joint_1", "iiwa_joint_2", "mode"])
    path = signals.save(tmp_path / "run.npz")
    assert path == tmp_path / "run.npz"
    loaded = NamedSignals.load(path)
    assert loaded == signals
    assert loaded.names == ("iiwa_joint_1", "iiwa_joint_2", "mode")
    np.testing.assert_array_equal(loaded["iiwa_joint_1"], np.sin(t))
    np.testing.assert_array_equal(loaded.between(0.55, 1.0)["mode"], 1.0)
    # Not a named-signals file, and a file whose arrays disagree: FormatError naming the file.
    atomic_save_npz(tmp_path / "other.npz", {"x": np.zeros(2)}, format_name="drake_dmp.mpg", version=1)
    with pytest.raises(FormatError, match="holds a 'drake_dmp.mpg', expected a 'drake_dmp.named_signals'"):
        NamedSignals.load(tmp_path / "other.npz")
    atomic_save_npz(tmp_path / "bad.npz", {"t": t, "data": data, "names": np.array(["a", "b"])},
                    format_name="drake_dmp.named_signals", version=1)
    with pytest.raises(FormatError, match=r"bad.npz: NamedSignals: 2 names for 3 signals"):
        NamedSignals.load(tmp_path / "bad.npz")
    atomic_save_npz(tmp_path / "missing.npz", {"t": t, "data": data},
                    format_name="drake_dmp.named_signals", version=1)
    with pytest.raises(FormatError, match="missing array 'names'"):
        NamedSignals.load(tmp_path / "missing.npz")
    with pytest.raises(FileNotFoundError):
        NamedSignals.load(tmp_path / "absent.npz")


def test_tracking_error_by_hand():
    actual = np.array([[1.0, 2.0], [3.0, 5.0], [0.0, 1.0]])
    desired = np.array([[1.0, 1.0], [2.0, 5.0], [0.0, -1.0]])
    # errors: [[0, 1], [1, 0], [0, 2]]
    result = tracking_error(actual, desired)
    assert isinstance(result, TrackingError)
    np.testing.assert_allclose(result.max, [1.0, 2.0], rtol=1e-15)
    np.testing.assert_allclose(result.rms, [math.sqrt(1 / 3), math.sqrt(5 / 3)], rtol=1e-15)
    assert result.names is None
    assert result.as_dict() == {"0": {"max": 1.0, "rms": pytest.approx(math.sqrt(1 / 3))},
                                "1": {"max": 2.0, "rms": pytest.approx(math.sqrt(5 / 3))}}
    one = tracking_error([0.0, 0.3, -0.4], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(one.max, [0.4])
    np.testing.assert_allclose(one.rms, [math.sqrt(0.25 / 3)])
    t = np.array([0.0, 0.1, 0.2])
    named = tracking_error(NamedSignals(t, actual, ["q1", "q2"]), NamedSignals(t, desired, ["q1_d", "q2_d"]))
    assert named.names == ("q1", "q2")
    assert named.as_dict()["q2"]["max"] == 2.0
    # The Drake run's joint numbers: max |q - q_d| and RMS per joint.
    rng = np.random.default_rng(0)
    q, q_d = rng.normal(size=(50, 4)), rng.normal(size=(50, 4))
    e = q - q_d
    result = tracking_error(q, q_d)
    np.testing.assert_array_equal(result.max, np.abs(e).max(axis=0))
    np.testing.assert_array_equal(result.rms, np.sqrt(np.mean(e ** 2, axis=0)))


def test_tracking_error_errors():
    with pytest.raises(ValueError, match=r"actual has shape \(3, 2\) and desired \(2, 3\)"):
        tracking_error(np.zeros((3, 2)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"desired\[1, 0\] is not finite \(nan\)"):
        tracking_error(np.zeros((3, 2)), [[0, 0], [np.nan, 0], [0, 0]])
    with pytest.raises(ValueError, match="no samples"):
        tracking_error(np.zeros((0, 2)), np.zeros((0, 2)))
    with pytest.raises(ValueError, match="sampled at different times"):
        tracking_error(NamedSignals([0.0, 1.0], np.zeros((2, 1)), ["a"]),
                       NamedSignals([0.0, 2.0], np.zeros((2, 1)), ["a"]))


def test_switch_times_by_hand():
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    mode = np.array([0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 2.0])
    assert switch_times(t, mode) == [(0.2, 0.0, 1.0), (0.4, 1.0, 0.0), (0.6, 0.0, 2.0)]
    assert switch_times(t, np.ones(7)) == []
    # As iiwa_switching's private _transitions: (time, new value) of each change.
    changes = np.flatnonzero(np.diff(mode) != 0.0) + 1
    assert [(tt, new) for tt, _, new in switch_times(t, mode)] == [(float(t[i]), float(mode[i])) for i in changes]
    with pytest.raises(ValueError, match=r"mode\[3\] is not finite \(nan\)"):
        switch_times(t, [0, 0, 1, np.nan, 1, 0, 0])
    with pytest.raises(ValueError, match="t has 6 samples but the signal has 7"):
        switch_times(t[:6], mode)
    with pytest.raises(ValueError, match=r"must be 1-D, got shape \(1, 7\).*log.data\(\)\[0\]"):
        switch_times(t, mode[None])


def test_switch_times_from_a_drake_mode_log():
    """A 0 -> 1 -> 0 mode (HIGH, LOW, HIGH) from a zero-order hold, logged every 10 ms."""
    builder = DiagramBuilder()
    mode = PiecewisePolynomial.ZeroOrderHold([0.0, 0.25, 0.6, 10.0], [[0.0, 1.0, 0.0, 0.0]])
    source = builder.AddSystem(TrajectorySource(mode))
    logger = LogVectorOutput(source.get_output_port(), builder, publish_period=0.01)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(1.0)
    log = named_signals(logger, simulator.get_context(), ["mode"])
    switches = switch_times(log.t, log["mode"])
    assert [(round(t, 9), a, b) for t, a, b in switches] == [(0.25, 0.0, 1.0), (0.6, 1.0, 0.0)]


def test_settling_time_by_hand():
    t = 0.1 * np.arange(10)
    x = np.array([1.0, 0.5, 0.2, 0.05, 0.12, 0.08, 0.03, 0.01, 0.0, 0.0])
    # outside |x| > 0.1 at samples 0, 1, 2, 4: settled from sample 5.
    assert settling_time(t, x, 0.0, tolerance=0.1) == pytest.approx(0.5)
    assert settling_time(t, x, 0.0, tolerance=0.15) == pytest.approx(0.3)
    assert settling_time(t, x, 0.0, tolerance=1.0) == 0.0
    assert settling_time(t, x, 1.0, tolerance=0.1) is None  # ends outside: does not settle
    # A vector (Euclidean norm per sample) against a fixed and a moving target.
    p = np.stack([x, np.zeros(10)], axis=1)
    assert settling_time(t, p, [0.0, 0.0], tolerance=0.1) == pytest.approx(0.5)
    moving = np.stack([x + 0.2, np.zeros(10)], axis=1)
    assert settling_time(t, p, moving, tolerance=0.25) == 0.0
    assert settling_time(t, p, moving, tolerance=0.1) is None
    # As hoap3_vision's time_within_1cm_s when the signal settles.
    rng = np.random.default_rng(1)
    dist = np.concatenate((0.05 * rng.random(30) + 0.011, 0.009 * rng.random(20)))
    tt = 0.001 * np.arange(50)
    within = np.flatnonzero(dist > 0.01)
    assert settling_time(tt, dist, 0.0, tolerance=0.01) == float(tt[min(within[-1] + 1, len(tt) - 1)]) == 0.03


def test_settling_time_errors():
    t = np.array([0.0, 0.1, 0.2])
    with pytest.raises(ValueError, match="tolerance must be a finite number >= 0, got -0.1"):
        settling_time(t, [1.0, 0.0, 0.0], 0.0, tolerance=-0.1)
    with pytest.raises(ValueError, match="tolerance must be a finite number >= 0, got None"):
        settling_time(t, [1.0, 0.0, 0.0], 0.0, tolerance=None)
    with pytest.raises(ValueError, match=r"x\[1\] is not finite \(inf\)"):
        settling_time(t, [1.0, np.inf, 0.0], 0.0, tolerance=0.1)
    with pytest.raises(ValueError, match=r"target must be \(2,\) or \(3, 2\) for x of shape \(3, 2\), got shape \(3,\)"):
        settling_time(t, np.zeros((3, 2)), [0.0, 0.0, 0.0], tolerance=0.1)
    with pytest.raises(ValueError, match="times must be non-decreasing"):
        settling_time([0.0, 0.2, 0.1], [1.0, 0.0, 0.0], 0.0, tolerance=0.1)
    with pytest.raises(ValueError, match="no samples"):
        settling_time([], [], 0.0, tolerance=0.1)


# ---------------------------------------------------------------------- numbers of runs and paths


def test_summary_statistics_skips_missing_values_and_scales():
    from drake_dmp.analysis import summary_statistics

    s = summary_statistics([0.004, None, 0.001, float("nan"), 0.002, 0.003, float("inf")], scale=1e3)
    assert s == pytest.approx({"n": 4, "mean": 2.5, "median": 2.5, "p90": 3.7, "min": 1.0, "max": 4.0}, abs=1e-12)
    assert isinstance(s["n"], int)
    empty = summary_statistics([None, float("nan")])
    assert empty["n"] == 0 and all(math.isnan(empty[k]) for k in ("mean", "median", "p90", "min", "max"))
    with pytest.raises(ValueError, match="scale"):
        summary_statistics([1.0], scale=float("nan"))


def test_point_force_from_torques_recovers_a_push_through_the_jacobian():
    from drake_dmp.analysis import point_force_from_torques

    rng = np.random.default_rng(0)
    J = rng.normal(size=(4, 3, 7))  # full row rank: J^T f = tau has the unique solution f
    f = rng.normal(size=(4, 3)) * 20.0
    tau = np.einsum("nij,ni->nj", J, f)
    np.testing.assert_allclose(point_force_from_torques(J, tau), f, rtol=0, atol=1e-12)
    # Torques that no force at the point explains: the least-squares force, J J^T f = J tau.
    tau_off = tau + rng.normal(size=tau.shape)
    f_ls = point_force_from_torques(J, tau_off)
    for Ji, fi, ti in zip(J, f_ls, tau_off):
        np.testing.assert_allclose(Ji @ Ji.T @ fi, Ji @ ti, atol=1e-10)
    assert point_force_from_torques(np.zeros((0, 3, 7)), np.zeros((0, 7))).shape == (0, 3)
    with pytest.raises(ValueError, match=r"\(n, 3, nv\) and tau \(n, nv\)"):
        point_force_from_torques(J, tau[:, :6])


def test_limit_ratio_and_largest_excursion():
    from drake_dmp.analysis import largest_excursion, limit_ratio

    v = np.array([[1.0, -3.0], [-2.0, 0.5]])
    np.testing.assert_array_equal(limit_ratio(v, [2.0, 4.0]), [[0.5, 0.75], [1.0, 0.125]])
    with pytest.raises(ValueError, match="2 positive numbers"):
        limit_ratio(v, [2.0, 0.0])
    # Two spans of flag: [1, 3) moves 0.3 from p[1]; [4, 6) (to the end) moves 0.5 from p[4].
    p = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.3, 0, 0], [9.0, 0, 0], [2.0, 0, 0], [2.0, 0.5, 0]])
    flag = np.array([False, True, True, False, True, True])
    assert largest_excursion(p, flag) == pytest.approx(0.5, abs=1e-15)
    assert largest_excursion(p, flag & (np.arange(6) < 3)) == pytest.approx(0.3, abs=1e-15)
    assert largest_excursion(p, np.zeros(6, bool)) == 0.0
    assert largest_excursion(p, np.ones(6, bool)) == pytest.approx(9.0)  # a span from the first sample
    with pytest.raises(ValueError, match="one entry per sample"):
        largest_excursion(p, flag[:5])


def test_cylinder_signed_distance_outside_inside_and_at_the_rim():
    from drake_dmp.analysis import cylinder_signed_distance

    c = np.array([0.5, 0.0, 0.2])
    p = c + np.array([[0.1, 0.0, 0.0],     # to the side: 0.1 - r
                      [0.0, 0.0, 0.2],     # above the cap: 0.2 - h/2
                      [0.03, 0.04, 0.09],  # beyond the rim: hypot(0.05 - r, 0.09 - h/2)
                      [0.0, 0.0, 0.0],     # at the centre: minus the smaller depth (r)
                      [0.0, 0.03, 0.0]])   # inside, 0.005 from the side
    d = cylinder_signed_distance(p, center=c, radius=0.035, height=0.14)
    np.testing.assert_allclose(d, [0.065, 0.13, math.hypot(0.015, 0.02), -0.035, -0.005], atol=1e-15)
    with pytest.raises(ValueError, match="radius"):
        cylinder_signed_distance(p, center=c, radius=0.0, height=0.14)


def test_mean_nearest_distance_and_paths_by_arc_length():
    from drake_dmp.analysis import mean_nearest_distance, path_distance, resample_by_arc_length

    reference = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    assert mean_nearest_distance([[0.0, 0.5, 0], [1.0, 0, 0.2]], reference) == pytest.approx(0.35, abs=1e-15)
    assert math.isnan(mean_nearest_distance(np.zeros((0, 3)), reference))
    # (from tests/test_hoap3_vision.py, where these were private to the experiment)
    path = np.column_stack([np.linspace(0, 0.1, 50), np.zeros(50), np.zeros(50)])
    assert path_distance(path, path + [0.0, 0.003, 0.004]) == pytest.approx(0.005, abs=1e-15)
    r = resample_by_arc_length(path, n=11)
    np.testing.assert_allclose(np.diff(r[:, 0]), 0.01, atol=1e-15)
    # The same curve at another speed is at distance 0; a zero-length path repeats its point.
    slow = np.column_stack([0.1 * np.linspace(0, 1, 300) ** 2, np.zeros(300), np.zeros(300)])
    assert path_distance(path, slow) < 1e-6
    np.testing.assert_array_equal(resample_by_arc_length(np.ones((4, 2)), n=3), np.ones((3, 2)))


def test_frame_indices_first_sample_after_each_frame():
    from drake_dmp.analysis import frame_indices

    t = np.arange(0, 201) * 0.001
    fr = frame_indices(t, 1.0 / 30.0)
    # Frames at 0, 33.3, ..., 166.7 ms: the first sample strictly after each frame time (the frame
    # at 200 ms, the last sample, has no sample after it).
    np.testing.assert_array_equal(fr, [1, 34, 67, 101, 134, 167])
    with pytest.raises(ValueError, match="period"):
        frame_indices(t, 0.0)


def test_method_timer_call_times_and_ragged_logs():
    from drake_dmp.analysis import MethodTimer, call_times_ns, pack_ragged, unpack_ragged

    class Thing:
        def work(self, x):
            return 2 * x

    thing, other = Thing(), Thing()
    timer = MethodTimer(thing, "work", cpu=True)
    assert [thing.work(k) for k in range(3)] == [0, 2, 4] and other.work(1) == 2
    assert len(timer.wall_ns) == len(timer.cpu_ns) == 3 and all(ns > 0 for ns in timer.wall_ns)
    assert MethodTimer(other, "work").cpu_ns is None
    calls = []
    ns = call_times_ns(calls.append, [1, 2, 3], warmup=2)
    assert calls == [1, 2, 1, 2, 3] and ns.shape == (3,) and np.all(ns > 0)
    arrays = [np.ones((2, 3)), np.zeros((0, 3)), np.arange(3.0)[None]]
    rows, offsets = pack_ragged(arrays)
    assert rows.shape == (3, 3) and offsets.tolist() == [0, 2, 2, 3] and offsets.dtype == np.int64
    for a, b in zip(unpack_ragged(rows, offsets), arrays):
        np.testing.assert_array_equal(a, b)
    assert pack_ragged([])[0].shape == (0, 3)
