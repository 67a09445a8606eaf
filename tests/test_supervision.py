"""drake_dmp.systems.supervision: the supervisor's modes, the stepping pattern's geometry and
profile, the point in a body frame, and scripted vision faults through a NoisyVision."""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_dmp import robots
from drake_dmp.systems.supervision import (DONE, REACH, WALK, PointInBodyFrame, ReachSupervisor,
                                           ReachSupervisorConfig, SteppingPattern, SteppingPatternConfig,
                                           VisionFaultSchedule, plan_step)
from drake_dmp.systems.vision import NoisyVision, VisionConfig

BOX = dict(box_lo=[0.1, -0.2, -0.1], box_hi=[0.3, 0.0, 0.1])


# ------------------------------------------------------------------------- supervisor


class _Supervised:
    """A ReachSupervisor alone in a Simulator, with fixed inputs that the test changes."""

    def __init__(self, config, **inputs):
        self.system = ReachSupervisor(config)
        self.simulator = Simulator(self.system)
        self.set(**inputs)
        self.simulator.Initialize()

    def set(self, **inputs):
        context = self.simulator.get_mutable_context()
        for name, value in inputs.items():
            self.system.GetInputPort(name).FixValue(context, np.atleast_1d(np.asarray(value, dtype=float)))

    def mode_at(self, t):
        self.simulator.AdvanceTo(t)
        return int(self.system.GetOutputPort("mode").Eval(self.simulator.get_context())[0])

    def output(self, name):
        return self.system.GetOutputPort(name).Eval(self.simulator.get_context())[0]

    def state(self):
        return self.simulator.get_context().get_discrete_state(0).CopyToVector()


def test_supervisor_walks_until_inside_and_standing_then_reaches_then_done():
    config = ReachSupervisorConfig(**BOX, inside_margin=0.02, variance_threshold=0.1, done_phase=0.05)
    sup = _Supervised(config, p_CO_estimated=[0.5, -0.1, 0.0], variance=0.01, stepping=0.0, phase=1.0)
    assert sup.mode_at(0.0) == WALK
    assert sup.output("walk") == 1.0 == sup.output("hold")
    assert sup.mode_at(0.05) == WALK  # outside the box
    sup.set(p_CO_estimated=[0.11, -0.1, 0.0])
    assert sup.mode_at(0.1) == WALK  # inside the box, but not by the margin
    sup.set(p_CO_estimated=[0.2, -0.1, 0.0], variance=0.5)
    assert sup.mode_at(0.15) == WALK  # variance too high
    sup.set(variance=0.01, stepping=1.0)
    assert sup.mode_at(0.2) == WALK  # a step is never cut short
    sup.set(stepping=0.0)
    assert sup.mode_at(0.2101) == REACH  # the update at 0.205
    assert sup.output("walk") == 0.0 == sup.output("hold")
    state = sup.state()
    assert state[1] == pytest.approx(0.205) and math.isnan(state[2])
    assert sup.mode_at(0.5) == REACH  # phase still 1
    sup.set(phase=0.01)
    assert sup.mode_at(0.5101) == DONE
    sup.set(p_CO_estimated=[0.9, 0.9, 0.9], phase=1.0)
    assert sup.mode_at(0.6) == DONE  # stays
    assert sup.state()[2] == pytest.approx(0.505)


def test_supervisor_config_is_validated():
    with pytest.raises(ValueError, match="shrunk by inside_margin"):
        ReachSupervisor(ReachSupervisorConfig(**BOX, inside_margin=0.1))
    with pytest.raises(ValueError, match="variance_threshold"):
        ReachSupervisor(ReachSupervisorConfig(**BOX, variance_threshold=0.0))
    with pytest.raises(ValueError, match="box_lo"):
        ReachSupervisor(ReachSupervisorConfig(box_lo=[0, 0], box_hi=[1, 1, 1]))


# ------------------------------------------------------------------------- stepping


def _after_step(config, base, p_CO, new_base):
    """Where the object is seen from the chest after the base moved from base to new_base."""
    w = np.asarray(config.p_CW)
    yaw0, yaw1 = base[2], new_base[2]

    def R(a):
        return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])

    # The chest frame is the waist frame shifted by -w (same axes); world = waist + R(yaw) (p_C - w).
    p_W = np.asarray(base[:2]) + R(yaw0) @ (np.asarray(p_CO[:2]) - w[:2])
    return R(yaw1).T @ (p_W - np.asarray(new_base[:2])) + w[:2]


def test_plan_step_puts_the_object_on_the_target_when_not_clipped():
    config = SteppingPatternConfig(step_length=1.0, max_turn=1.0, target_C=[0.2, -0.13, 0.0])
    base = np.array([0.3, -0.1, 0.2])
    p = np.array([0.28, -0.2, 0.05])
    new = plan_step(config, base, p)
    np.testing.assert_allclose(_after_step(config, base, p, new), config.target_C[:2], atol=1e-12)
    # Clipped: at most step_length and max_turn, and closer than before.
    config = SteppingPatternConfig(step_length=0.03, max_turn=0.05, target_C=[0.2, -0.13, 0.0])
    p = np.array([0.5, -0.4, 0.0])
    new = plan_step(config, base, p)
    assert np.linalg.norm(new[:2] - base[:2]) == pytest.approx(0.03)
    assert abs(new[2] - base[2]) <= 0.05 + 1e-12
    seen = _after_step(config, base, p, new)
    assert np.linalg.norm(seen - [0.2, -0.13]) < np.linalg.norm(p[:2] - [0.2, -0.13]) - 0.02
    # At the target: no step.
    np.testing.assert_array_equal(plan_step(config, base, [0.2, -0.13, 0.3]), base)


def _stepper_diagram(walk, p_CO, config):
    builder = DiagramBuilder()
    stepper = builder.AddSystem(SteppingPattern(config, initial_base=[0.1, 0.0, 0.0]))
    for name, value in (("walk", [walk]), ("p_CO_estimated", p_CO)):
        source = builder.AddSystem(ConstantVectorSource(np.asarray(value, dtype=float)))
        builder.Connect(source.get_output_port(), stepper.GetInputPort(name))
    logs = {name: LogVectorOutput(stepper.GetOutputPort(name), builder, 0.001)
            for name in ("q_base_desired", "v_base_desired", "stepping", "step_count")}
    return builder.Build(), logs


def test_stepping_pattern_steps_smoothly_towards_the_object_and_stands_without_walk():
    config = SteppingPatternConfig(step_duration=0.4, pause_duration=0.1, step_length=0.05, max_turn=0.1,
                                   target_C=[0.2, 0.0, 0.0])
    diagram, logs = _stepper_diagram(1.0, [0.6, 0.0, 0.0], config)  # straight ahead, 0.4 m (constant)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(1.6)
    context = simulator.get_context()
    t = logs["q_base_desired"].FindLog(context).sample_times()
    q = logs["q_base_desired"].FindLog(context).data().T
    v = logs["v_base_desired"].FindLog(context).data().T
    stepping = logs["stepping"].FindLog(context).data()[0]
    count = logs["step_count"].FindLog(context).data()[0]
    # Cycles start at 0.1, 0.6, 1.1 (a first pause, then step + pause): three steps of 5 cm in x.
    assert count[-1] == 3
    np.testing.assert_allclose(q[-1], [0.1 + 0.15, 0.0, 0.0], atol=1e-12)
    assert np.all(np.diff(q[:, 0]) >= -1e-15)
    # Minimum jerk within a step: velocity zero at both ends, peak 1.875 L / T at mid-step.
    np.testing.assert_allclose(np.max(v[:, 0]), 1.875 * 0.05 / 0.4, rtol=1e-3)
    i = np.searchsorted(t, 0.1 + 0.2)
    assert stepping[i] == 1.0 and stepping[np.searchsorted(t, 0.55)] == 0.0
    # The reference is continuous: at most v_max dt per sample.
    assert np.max(np.abs(np.diff(q[:, 0]))) <= 1.875 * 0.05 / 0.4 * 0.001 * 1.001
    # walk = 0: the base stands.
    diagram, logs = _stepper_diagram(0.0, [0.6, -0.13, 0.0], config)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(1.0)
    q = logs["q_base_desired"].FindLog(simulator.get_context()).data().T
    np.testing.assert_array_equal(q, np.tile([0.1, 0.0, 0.0], (len(q), 1)))


# ------------------------------------------------------------------------- point in body frame


def test_point_in_body_frame_matches_the_chest_pose():
    plant = MultibodyPlant(0.0)
    robots.add_hoap3(plant)
    plant.Finalize()
    system = PointInBodyFrame(plant, robots.HOAP3_CHEST_FRAME)
    plant_context = plant.CreateDefaultContext()
    q = np.zeros(plant.num_positions())
    q[:3] = [0.3, -0.2, 0.4]
    plant.SetPositions(plant_context, q)
    poses = plant.get_body_poses_output_port().Eval(plant_context)
    context = system.CreateDefaultContext()
    system.GetInputPort("body_poses").FixValue(context, poses)
    p_WO = np.array([0.7, -0.5, 0.45])
    system.GetInputPort("p_WO").FixValue(context, p_WO)
    X_WC = RigidTransform(RollPitchYaw(0, 0, 0.4), [0.3 + 0.035 * np.cos(0.4), -0.2 + 0.035 * np.sin(0.4), 0.425])
    np.testing.assert_allclose(system.GetOutputPort("p_BO").Eval(context), X_WC.inverse().multiply(p_WO),
                               atol=1e-12)


# ------------------------------------------------------------------------- scripted faults


def test_vision_fault_schedule_drops_and_rejects_the_scheduled_frames():
    config = VisionConfig(noise_std=0.0, bias_mean_magnitude=0.0, dropout_probability=0.5,
                          outlier_probability=0.5, outlier_magnitude=0.3, outlier_gate=0.1)
    builder = DiagramBuilder()
    vision = builder.AddSystem(NoisyVision(config))
    schedule = builder.AddSystem(VisionFaultSchedule(period=config.period, dropped_frames=[3, 4], outlier_frames=[7]))
    builder.Connect(schedule.GetOutputPort("uniform"), vision.GetInputPort("uniform"))
    noise = builder.AddSystem(ConstantVectorSource([1.0, 0.0, 0.0]))
    builder.Connect(noise.get_output_port(), vision.GetInputPort("noise"))
    # The object moves along x at 0.3 m/s, 1 cm per frame.
    path = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.array([[0.0, 0.3], [0.0, 0.0], [0.0, 0.0]]))
    source = builder.AddSystem(TrajectorySource(path))
    builder.Connect(source.get_output_port(), vision.GetInputPort("p_WO_true"))
    estimate = LogVectorOutput(vision.GetOutputPort("p_WO_estimated"), builder, 0.001)
    valid = LogVectorOutput(vision.GetOutputPort("valid"), builder, 0.001)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.35)
    context = simulator.get_context()
    t = estimate.FindLog(context).sample_times()
    x = estimate.FindLog(context).data()[0]
    ok = valid.FindLog(context).data()[0]
    assert schedule.dropped_frames == (3, 4) and schedule.outlier_frames == (7,)

    def after(k):  # first sample after frame k
        return int(np.searchsorted(t, k * config.period + 1e-7))

    for k in range(10):
        expected_valid = 0.0 if k in (3, 4, 7) else 1.0
        assert ok[after(k)] == expected_valid, k
    # Held through the dropped frames and the rejected outlier; otherwise the true position.
    assert x[after(4)] == pytest.approx(0.3 * 2 * config.period)
    assert x[after(7)] == pytest.approx(0.3 * 6 * config.period)
    assert x[after(8)] == pytest.approx(0.3 * 8 * config.period)
    with pytest.raises(ValueError, match="frame indices"):
        VisionFaultSchedule(period=0.1, dropped_frames=[-1])


# ------------------------------------------------------------------ Sec. 3.3: primitive selector, grasp monitor


def _run(builder, t_final):
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(t_final)
    return diagram, simulator.get_context()


def _transitions(t, values):
    k = np.flatnonzero(np.diff(values) != 0) + 1
    return t[k], values[k]


def test_primitive_selector_hysteresis_and_enable():
    from drake_dmp.systems.supervision import PrimitiveSelector
    # y in O goes from -0.1 to +0.1 on [0, 1] s and back to -0.1 on [1, 2] s.
    y = PiecewisePolynomial.FirstOrderHold([0.0, 1.0, 2.0], np.array([[0.5, 0.5, 0.5],
                                                                     [-0.1, 0.1, -0.1],
                                                                     [0.3, 0.3, 0.3]]))
    out = {}
    for enable in (1.0, 0.0):
        builder = DiagramBuilder()
        source = builder.AddSystem(TrajectorySource(y))
        selector = builder.AddSystem(PrimitiveSelector(p_WO=[0.5, 0.0, 0.3], hysteresis=0.03, period=0.001))
        builder.Connect(source.get_output_port(), selector.GetInputPort("p_WE"))
        on = builder.AddSystem(ConstantVectorSource([enable]))
        builder.Connect(on.get_output_port(), selector.GetInputPort("enable"))
        log = LogVectorOutput(selector.GetOutputPort("primitive"), builder, 0.001)
        _, context = _run(builder, 2.0)
        data = log.FindLog(context)
        out[enable] = _transitions(data.sample_times(), data.data()[0])
        count = selector.GetOutputPort("switch_count").Eval(selector.GetMyContextFromRoot(context))
        out[enable] += (count[0],)
    t, v, count = out[1.0]
    # Right -> left once y > +0.03 (t = 0.65 s), left -> right once y < -0.03 (t = 1.65 s).
    np.testing.assert_allclose(t, [0.651, 1.651], atol=1.2e-3)  # measured 1.0e-3 s (the 1 ms grid)
    assert v.tolist() == [1, 0] and count == 2
    t, v, count = out[0.0]
    assert t.size == 0 and count == 0


def test_primitive_selector_decides_at_offset_plus_k_period_and_takes_any_plane():
    """With period 0.03 s and offset 0.029 s (the closed loop's: 1 ms before each query) the
    side changes only at t = 0.029 + k 0.03 s: the first such time after y_O passes +0.03 m
    (at 0.65 s) is 0.659 s, logged at 0.660 s. The same motion against the plane x = 0.5
    (normal -x) never switches: x stays on it."""
    from drake_dmp.systems.supervision import PrimitiveSelector, add_primitive_selector
    y = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.array([[0.5, 0.5], [-0.1, 0.1], [0.3, 0.3]]))
    results = {}
    for normal in ((0.0, 2.0, 0.0), (-1.0, 0.0, 0.0)):
        builder = DiagramBuilder()
        source = builder.AddSystem(TrajectorySource(y))
        selector = add_primitive_selector(builder, p_WE_port=source.get_output_port(), p_WO=[0.5, 0.0, 0.3],
                                          normal_W=normal, hysteresis=0.03, period=0.03, offset=0.029)
        log = LogVectorOutput(selector.GetOutputPort("primitive"), builder, 0.001)
        _, context = _run(builder, 1.0)
        data = log.FindLog(context)
        results[normal] = _transitions(data.sample_times(), data.data()[0])
        assert selector.distance([0.5, 0.2, 0.3]) == pytest.approx(0.2 * normal[1] / np.linalg.norm(normal))
    t, v = results[(0.0, 2.0, 0.0)]
    np.testing.assert_allclose(t, [0.660], atol=1e-9)
    assert v.tolist() == [1]
    assert results[(-1.0, 0.0, 0.0)][0].size == 0
    with pytest.raises(ValueError, match="offset >= 0"):
        PrimitiveSelector(p_WO=[0.5, 0.0, 0.3], offset=-0.001)
    with pytest.raises(ValueError, match="normal_W must not be zero"):
        PrimitiveSelector(p_WO=[0.5, 0.0, 0.3], normal_W=[0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="initial_primitive must be 0 or 1"):
        PrimitiveSelector(p_WO=[0.5, 0.0, 0.3], initial_primitive=2)
    with pytest.raises(ValueError, match="p_WO must be 3 finite numbers"):
        PrimitiveSelector(p_WO=[0.5, 0.0])


def test_grasp_monitor_closes_once():
    from drake_dmp.systems.supervision import GraspMonitor
    p_grasp = np.array([0.55, 0.0, 0.25])
    # The grasp point approaches at 1 cm/s (slow enough) and passes; mode LOW until 0.5 s.
    times = [0.0, 2.0]
    p = PiecewisePolynomial.FirstOrderHold(times, np.stack([p_grasp - [0.0, 0.015, 0.0],
                                                            p_grasp + [0.0, 0.005, 0.0]], axis=1))
    v = PiecewisePolynomial.ZeroOrderHold(times, np.array([[0.0, 0.0], [0.01, 0.01], [0.0, 0.0]]))
    mode = PiecewisePolynomial.ZeroOrderHold([0.0, 0.5, 2.0], np.array([[1.0, 0.0, 0.0]]))
    builder = DiagramBuilder()
    monitor = builder.AddSystem(GraspMonitor(p_grasp=p_grasp, tolerance=0.01, speed=0.02))
    for port, traj in (("p_WE", p), ("v_WE", v), ("mode", mode)):
        src = builder.AddSystem(TrajectorySource(traj))
        builder.Connect(src.get_output_port(), monitor.GetInputPort(port))
    _, context = _run(builder, 2.0)
    closed, t_closed, error = monitor.GetOutputPort("grasp").Eval(monitor.GetMyContextFromRoot(context))
    # Within 10 mm from t = 0.5 s (and HIGH from 0.5 s): closes at the first check there.
    assert closed == 1.0 and t_closed == pytest.approx(0.51, abs=0.011)
    assert error == pytest.approx(0.01 - 0.01 * (t_closed - 0.5), abs=1e-3)
    with pytest.raises(ValueError, match="GraspMonitor tolerance must be > 0"):
        GraspMonitor(p_grasp=p_grasp, tolerance=0.0, speed=0.02)
