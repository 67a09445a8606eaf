"""Tests of drake_dmp.systems.control: external-torque estimator, stiffness switcher, impedance
controller.

The numbers in the comments were measured with Drake 1.51.1 on the iiwa of
drake_dmp.robots.add_iiwa (with its 0.14 kg gripper, welded at the origin) and Drake's
Acrobot.
"""

import dataclasses

import numpy as np
import pytest

from pydrake.common import FindResourceOrThrow
from pydrake.common.value import AbstractValue
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph, ExternallyAppliedSpatialForce, MultibodyPlant)
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_dmp.robots import (
    IIWA_DAMPING_HIGH, IIWA_DAMPING_LOW, IIWA_NOMINAL_POSITIONS, IIWA_OBSERVER_GAIN, IIWA_STIFFNESS_HIGH,
    IIWA_STIFFNESS_LOW, add_iiwa)
from drake_dmp.systems.gains import default_iiwa_switcher_config
from drake_dmp.systems import control
from drake_dmp.systems.control import (
    InverseDynamicsTorqueEstimator, StiffnessSwitcher, StiffnessSwitcherConfig, VariableImpedanceController,
    add_inverse_dynamics_torque_estimator, impedance_damping)

QN = np.array(IIWA_NOMINAL_POSITIONS)
H = 0.001  # the plant's time step


# ---------------------------------------------------------------------------------- helpers


def iiwa_plant(time_step=H, *, with_gripper=True):
    plant = MultibodyPlant(time_step)
    add_iiwa(plant, with_gripper=with_gripper)
    plant.Finalize()
    return plant


def acrobot_plant(time_step=0.0, *, fully_actuated=True):
    """Drake's Acrobot; with a shoulder actuator added its B is a permutation [[0,1],[1,0]]."""
    plant = MultibodyPlant(time_step)
    Parser(plant).AddModels(FindResourceOrThrow("drake/examples/acrobot/Acrobot.urdf"))
    if fully_actuated:
        plant.AddJointActuator("shoulder_actuator", plant.GetJointByName("shoulder"))
    plant.Finalize()
    return plant


class Push(LeafSystem):
    """A constant force f_W at point Q of a body during [t_start, t_end), else nothing."""

    def __init__(self, body, *, p_BQ, f_W, t_start, t_end):
        super().__init__()
        self._body_index = body.index()
        self._p_BQ = np.asarray(p_BQ, dtype=float)
        self._f_W = np.asarray(f_W, dtype=float)
        self._window = (t_start, t_end)
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc, prerequisites_of_calc={self.time_ticket()})

    def _calc(self, context, output):
        force = ExternallyAppliedSpatialForce()
        force.body_index = self._body_index
        force.p_BoBq_B = self._p_BQ
        on = self._window[0] <= context.get_time() < self._window[1]
        force.F_Bq_W = SpatialForce(np.zeros(3), self._f_W if on else np.zeros(3))
        output.set_value([force])


class Sinusoid(LeafSystem):
    """q_d = q0 + A sin(w t) per joint, with its velocity and acceleration."""

    def __init__(self, *, q0, amplitude, omega):
        super().__init__()
        self._q0, self._a, self._w = (np.asarray(x, dtype=float) for x in (q0, amplitude, omega))
        n = self._q0.size
        t = {self.time_ticket()}
        self.DeclareVectorOutputPort(
            "q", n, lambda c, o: o.SetFromVector(
                self._q0 + self._a * np.sin(self._w * c.get_time())), prerequisites_of_calc=t)
        self.DeclareVectorOutputPort(
            "v", n, lambda c, o: o.SetFromVector(
                self._a * self._w * np.cos(self._w * c.get_time())), prerequisites_of_calc=t)
        self.DeclareVectorOutputPort(
            "a", n, lambda c, o: o.SetFromVector(
                -self._a * self._w**2 * np.sin(self._w * c.get_time())), prerequisites_of_calc=t)


@dataclasses.dataclass
class Loop:
    diagram: object
    plant: object
    observer: object
    controller: object
    switcher: object
    logs: dict

    def simulate(self, t_final, *, q0=QN, v0=None):
        simulator = Simulator(self.diagram)
        context = simulator.get_mutable_context()
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        self.plant.SetPositions(plant_context, q0)
        if v0 is not None:
            self.plant.SetVelocities(plant_context, v0)
        simulator.AdvanceTo(t_final)
        self.simulator = simulator
        return {name: log.FindLog(context) for name, log in self.logs.items()}

    def plant_context(self):
        return self.plant.GetMyContextFromRoot(self.simulator.get_context())


def build_loop(*, time_step=H, gains="high", push=None, q_desired=QN, sinusoid=None,
               switcher_config=None, observer_gain=IIWA_OBSERVER_GAIN, log_period=H, plant_config=None):
    """iiwa + observer (InverseDynamicsTorqueEstimator) + impedance controller (+ switcher when
    gains == "switch").

    gains: "high" / "low" (constant sources with the iiwa defaults), a pair
        (stiffness, damping) of constants, or "switch".
    push: keyword arguments of Push on iiwa_link_7, or None.
    sinusoid: keyword arguments of Sinusoid (desired trajectory, with feedforward), or None.
    """
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step)
    add_iiwa(plant)
    plant.Finalize()
    controller = builder.AddSystem(VariableImpedanceController(
        plant, feedforward_acceleration=sinusoid is not None))
    builder.Connect(plant.get_state_output_port(), controller.GetInputPort("state"))
    builder.Connect(controller.GetOutputPort("actuation"), plant.get_actuation_input_port())
    observer = add_inverse_dynamics_torque_estimator(builder, plant=plant, gain=observer_gain)

    def constant(value, port):
        source = builder.AddSystem(ConstantVectorSource(np.asarray(value, dtype=float)))
        builder.Connect(source.get_output_port(), controller.GetInputPort(port))

    if sinusoid is None:
        constant(q_desired, "q_desired")
        constant(np.zeros(7), "v_desired")
    else:
        reference = builder.AddSystem(Sinusoid(**sinusoid))
        for name, port in [("q", "q_desired"), ("v", "v_desired"), ("a", "a_desired")]:
            builder.Connect(reference.GetOutputPort(name), controller.GetInputPort(port))
    switcher = None
    logs = {}
    if gains == "switch":
        switcher = builder.AddSystem(StiffnessSwitcher(
            config=switcher_config or default_iiwa_switcher_config(), num_joints=7))
        builder.Connect(observer.GetOutputPort("tau_external"),
                        switcher.GetInputPort("tau_external"))
        builder.Connect(switcher.GetOutputPort("stiffness"), controller.GetInputPort("stiffness"))
        builder.Connect(switcher.GetOutputPort("damping"), controller.GetInputPort("damping"))
        logs["mode"] = LogVectorOutput(switcher.GetOutputPort("mode"), builder, log_period)
        logs["ended"] = LogVectorOutput(
            switcher.GetOutputPort("perturbation_ended"), builder, log_period)
        logs["stiffness"] = LogVectorOutput(
            switcher.GetOutputPort("stiffness"), builder, log_period)
    else:
        if gains == "high":
            gains = (IIWA_STIFFNESS_HIGH, IIWA_DAMPING_HIGH)
        elif gains == "low":
            gains = (IIWA_STIFFNESS_LOW, IIWA_DAMPING_LOW)
        constant(gains[0], "stiffness")
        constant(gains[1], "damping")
    if push is not None:
        source = builder.AddSystem(Push(plant.GetBodyByName("iiwa_link_7"), **push))
        builder.Connect(source.get_output_port(), plant.get_applied_spatial_force_input_port())
    logs["tau_external"] = LogVectorOutput(
        observer.GetOutputPort("tau_external"), builder, log_period)
    logs["state"] = LogVectorOutput(plant.get_state_output_port(), builder, log_period)
    logs["actuation"] = LogVectorOutput(controller.GetOutputPort("actuation"), builder, log_period)
    return Loop(builder.Build(), plant, observer, controller, switcher, logs)


def jacobian_transpose_force(plant, plant_context, *, p_BQ, f_W):
    """J_Q^T [0; f_W] for point Q of iiwa_link_7, computed independently of the observer."""
    frame = plant.GetBodyByName("iiwa_link_7").body_frame()
    J = plant.CalcJacobianSpatialVelocity(
        plant_context, JacobianWrtVariable.kV, frame, np.asarray(p_BQ, dtype=float),
        plant.world_frame(), plant.world_frame())
    return J.T @ np.concatenate([np.zeros(3), f_W])


PUSH_P_BQ = [0.0, 0.0, 0.1]  # at the gripper, 0.1 m beyond link 7's origin
PUSH_F_W = np.array([0.0, 20.0, 0.0])  # 20 N lateral


# ------------------------------------------------------------- inverse dynamics estimator


def test_estimator_is_cpp_only_with_ports_and_no_feedthrough():
    plant = iiwa_plant()
    estimator = InverseDynamicsTorqueEstimator(plant, gain=IIWA_OBSERVER_GAIN)
    assert [estimator.get_input_port(i).get_name() for i in range(3)] == [
        "state", "generalized_acceleration", "net_actuation"]
    assert estimator.GetOutputPort("tau_external").size() == 7
    assert estimator.time_step == H
    np.testing.assert_array_equal(estimator.gain, np.full(7, IIWA_OBSERVER_GAIN))
    for i in range(3):
        assert not estimator.HasDirectFeedthrough(i, 0)
    # Every subsystem is a Drake C++ system: nothing in the loop calls back into Python.
    assert {type(s).__name__ for s in estimator.GetSystems()} == {
        "InverseDynamics", "Multiplexer", "LinearSystem"}
    context = estimator.CreateDefaultContext()
    np.testing.assert_array_equal(
        estimator.GetOutputPort("tau_external").Eval(context), np.zeros(7))


def test_estimator_rejects_bad_plants_and_gains():
    plant = iiwa_plant()
    for gain in (0.0, -1.0, np.inf, np.ones(3), np.ones((7, 1))):
        with pytest.raises(ValueError, match="gain"):
            InverseDynamicsTorqueEstimator(plant, gain=gain)
    with pytest.raises(ValueError, match="fully actuated"):
        InverseDynamicsTorqueEstimator(acrobot_plant(fully_actuated=False), gain=10.0)
    unfinalized = MultibodyPlant(H)
    add_iiwa(unfinalized)
    with pytest.raises(ValueError, match="finalized"):
        InverseDynamicsTorqueEstimator(unfinalized, gain=10.0)
    unsampled = MultibodyPlant(H)
    add_iiwa(unsampled)
    unsampled.SetUseSampledOutputPorts(False)
    unsampled.Finalize()
    with pytest.raises(ValueError, match="sampled output ports"):
        InverseDynamicsTorqueEstimator(unsampled, gain=10.0)


def test_estimator_acrobot_free_swing_estimates_zero():
    """A swinging, torqued Acrobot (continuous plant, v0 != 0, permuted B) has no external
    force: the estimate stays at round-off (measured 7.6e-15 N m; the filter's input is the
    residual of the plant's own dynamics)."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(acrobot_plant())
    estimator = add_inverse_dynamics_torque_estimator(builder, plant=plant, gain=[50.0, 30.0])
    # Actuation order is [elbow, shoulder]; B maps it to [shoulder, elbow] velocities.
    torque = builder.AddSystem(ConstantVectorSource([0.3, -0.2]))
    builder.Connect(torque.get_output_port(), plant.get_actuation_input_port())
    log = LogVectorOutput(estimator.GetOutputPort("tau_external"), builder, 0.01)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.get_mutable_integrator().set_target_accuracy(1e-8)
    context = simulator.get_mutable_context()
    plant.SetPositionsAndVelocities(
        plant.GetMyMutableContextFromRoot(context), [0.5, -0.3, 1.0, 2.0])
    simulator.AdvanceTo(3.0)
    assert np.abs(log.FindLog(context).data()).max() < 1e-12  # round-off: measured 7.6e-15


def test_estimator_acrobot_wrong_actuation_is_seen_as_external():
    """If the estimator is told zero actuation while 0.3 N m drives the elbow, the estimate
    converges to that torque on the elbow velocity (B maps actuator 0 to velocity 1)."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(acrobot_plant())
    torque = builder.AddSystem(ConstantVectorSource([0.3, 0.0]))
    zero = builder.AddSystem(ConstantVectorSource([0.0, 0.0]))
    builder.Connect(torque.get_output_port(), plant.get_actuation_input_port())
    estimator = add_inverse_dynamics_torque_estimator(builder, plant=plant, gain=50.0,
                                                      net_actuation_port=zero.get_output_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.get_mutable_integrator().set_target_accuracy(1e-8)
    simulator.AdvanceTo(0.5)  # 25 time constants
    r = estimator.GetOutputPort("tau_external").Eval(
        estimator.GetMyContextFromRoot(simulator.get_context()))
    np.testing.assert_allclose(r, [0.0, 0.3], atol=5e-12)  # measured 4.17e-12 = 0.3 exp(-25)


@pytest.mark.parametrize("time_step, bound", [(H, 8.4e-5), (0.0, 8.1e-5)])
def test_estimator_iiwa_push_equals_jacobian_transpose_force(time_step, bound):
    """20 N lateral push at the gripper of the iiwa held by the HIGH impedance: after 1 s
    (50 time constants) tau_external = J^T F (J at the final state, an independent
    computation) within 5% and within ``bound`` (about 1.2x the measured relative error:
    6.9e-5 on the 1 ms plant, 6.7e-5 on the continuous plant). Within 5% 60 ms after the push
    starts (3 time constants). Before the push the estimate is exactly 0 (gravity
    compensation holds the arm still)."""
    loop = build_loop(time_step=time_step, push=dict(
        p_BQ=PUSH_P_BQ, f_W=PUSH_F_W, t_start=0.2, t_end=5.0))
    logs = loop.simulate(1.2)
    r = loop.observer.GetOutputPort("tau_external").Eval(
        loop.observer.GetMyContextFromRoot(loop.simulator.get_context()))
    expected = jacobian_transpose_force(
        loop.plant, loop.plant_context(), p_BQ=PUSH_P_BQ, f_W=PUSH_F_W)
    relative_error = np.linalg.norm(r - expected) / np.linalg.norm(expected)
    assert np.linalg.norm(expected) > 10.0
    assert relative_error < 0.05
    assert relative_error < bound
    tau = logs["tau_external"]
    before = tau.data()[:, tau.sample_times() < 0.2]
    assert np.abs(before).max() < 1e-9


def test_estimator_follows_the_first_order_lag_of_the_push():
    """A step of the external torque at t0 gives r(t) = (1 - exp(-K (t - t0))) J^T F, the
    first-order lag ṙ = K (τ_ext - r): compared at 1, 2 and 3 time constants
    (J^T F at the end of the run; the arm moves under the push, so J^T F changes a little:
    measured errors 0.35%, 0.50% and 0.51% of |J^T F|)."""
    t0 = 0.2
    loop = build_loop(push=dict(
        p_BQ=PUSH_P_BQ, f_W=PUSH_F_W, t_start=t0, t_end=5.0))
    logs = loop.simulate(1.2)
    tau = logs["tau_external"]
    expected = jacobian_transpose_force(
        loop.plant, loop.plant_context(), p_BQ=PUSH_P_BQ, f_W=PUSH_F_W)
    for k in (1, 2, 3):
        t = t0 + k / IIWA_OBSERVER_GAIN
        i = np.searchsorted(tau.sample_times(), t - 1e-9)
        lag = (1.0 - np.exp(-IIWA_OBSERVER_GAIN * (tau.sample_times()[i] - t0))) * expected
        assert np.linalg.norm(tau.data()[:, i] - lag) < 0.0062 * np.linalg.norm(expected)


def test_estimator_iiwa_tracking_sinusoid_stays_near_zero_until_pushed():
    """The iiwa (1 ms plant) tracks q_d = q_n + 0.3 sin(2 t) rad on every joint (0.6 rad/s)
    with feedforward, starting on the trajectory, pushed by a 20 N step on [1, 2) s. Measured
    without the push: max |r_i| 0.0251 N m before it, max ||r|| 0.0323 N m before it and once
    its lag has decayed (the model terms are those of the state after each step: O(h)), far
    below the switcher's threshold_low (4 N m); while the push is steady the mean |r_1| is
    13.7 N m."""
    push = dict(p_BQ=PUSH_P_BQ, f_W=PUSH_F_W, t_start=1.0, t_end=2.0)
    sinusoid = dict(q0=QN, amplitude=0.3 * np.ones(7), omega=2.0 * np.ones(7))
    logs = build_loop(push=push, sinusoid=sinusoid).simulate(3.0, v0=0.6 * np.ones(7))
    t = logs["tau_external"].sample_times()
    r = logs["tau_external"].data()
    before = t < 0.99
    assert np.abs(r[:, before]).max() < 0.031  # measured 0.0251
    unpushed = before | (t > 2.3)
    assert np.linalg.norm(r[:, unpushed], axis=0).max() < 0.039  # measured 0.0323
    assert np.abs(r[0, (t > 1.5) & (t < 2.0)]).mean() > 11.4  # measured 13.7
    q = logs["state"].data()[:7]
    assert np.ptp(q, axis=1).min() > 0.5  # it really moved


# ---------------------------------------------------------------------------------- switcher


def small_config(**overrides):
    config = StiffnessSwitcherConfig(
        stiffness_high=[100.0, 50.0], stiffness_low=[10.0, 5.0],
        damping_high=[10.0, 5.0], damping_low=[1.0, 0.5],
        threshold_high=5.0, threshold_low=2.0, release_dwell=0.005, period=0.001,
        blend_time=0.0)
    return dataclasses.replace(config, **overrides)


def outputs(switcher, context):
    return {port: switcher.GetOutputPort(port).Eval(context).copy() for port in (
        "stiffness", "damping", "mode", "perturbation_ended", "perturbation_count")}


def test_switcher_config_yaml_and_validation():
    config = yaml_load_typed(schema=StiffnessSwitcherConfig, data="""
stiffness_high: [100, 50]
stiffness_low: [10, 5]
damping_high: [10, 5]
damping_low: [1, 0.5]
threshold_high: 5
threshold_low: 2
release_dwell: 0.005
blend_time: 0
""")
    assert config == small_config()
    with pytest.raises(RuntimeError, match="unknown"):
        yaml_load_typed(schema=StiffnessSwitcherConfig, data="threshold_hgih: 3\n")
    # The generic config has no gains (a robot's own): the iiwa's are in drake_dmp.robots, and
    # the switching rule's defaults are theirs.
    iiwa = default_iiwa_switcher_config()
    assert iiwa == dataclasses.replace(StiffnessSwitcherConfig(), stiffness_high=list(IIWA_STIFFNESS_HIGH),
                                       stiffness_low=list(IIWA_STIFFNESS_LOW), damping_high=list(IIWA_DAMPING_HIGH),
                                       damping_low=list(IIWA_DAMPING_LOW))
    assert (iiwa.threshold_high, iiwa.threshold_low, iiwa.release_dwell) == (8.0, 4.0, 0.2)
    assert StiffnessSwitcherConfig().stiffness_high == []
    assert not any(name.startswith("IIWA") or "iiwa" in name for name in vars(control))
    with pytest.raises(ValueError, match=r"stiffness_high must have 7 entries, got 0 \(the gains have no default"):
        StiffnessSwitcher(config=StiffnessSwitcherConfig(), num_joints=7)
    StiffnessSwitcher(config=iiwa, num_joints=7)
    with pytest.raises(TypeError):
        StiffnessSwitcher(iiwa, 7)  # keyword-only
    with pytest.raises(ValueError, match="stiffness_low must have 7"):
        StiffnessSwitcher(config=dataclasses.replace(iiwa, stiffness_low=[1.0]), num_joints=7)
    with pytest.raises(ValueError, match="threshold_low < threshold_high"):
        StiffnessSwitcher(config=small_config(threshold_low=5.0), num_joints=2)
    with pytest.raises(ValueError, match="damping_high"):
        StiffnessSwitcher(config=small_config(damping_high=[-1.0, 1.0]), num_joints=2)
    with pytest.raises(ValueError, match="period"):
        StiffnessSwitcher(config=small_config(period=0.0), num_joints=2)
    with pytest.raises(ValueError, match="release_dwell"):
        StiffnessSwitcher(config=small_config(release_dwell=-1.0), num_joints=2)
    with pytest.raises(ValueError, match="torque_weights"):
        StiffnessSwitcher(config=small_config(torque_weights=[1.0]), num_joints=2)


def test_switcher_has_no_direct_feedthrough():
    switcher = StiffnessSwitcher(config=small_config(), num_joints=2)
    assert switcher.num_input_ports() == 1
    for j in range(switcher.num_output_ports()):
        assert not switcher.HasDirectFeedthrough(0, j)
    assert switcher.release_samples == 5


def test_switcher_steps_with_hysteresis_and_dwell():
    """Step the discrete update by hand over a scripted ||tau_external|| sequence."""
    switcher = StiffnessSwitcher(config=small_config(), num_joints=2)
    context = switcher.CreateDefaultContext()
    port = switcher.GetInputPort("tau_external")
    high = dict(stiffness=[100, 50], damping=[10, 5])
    low = dict(stiffness=[10, 5], damping=[1, 0.5])
    initial = outputs(switcher, context)
    assert initial["mode"][0] == 0.0 and initial["perturbation_ended"][0] == 0.0
    np.testing.assert_array_equal(initial["stiffness"], high["stiffness"])
    # (norm read by the update, mode after, ended after, count after)
    script = [
        (1.0, 0, 0, 0),
        (6.0, 1, 0, 1),  # > threshold_high: LOW
        (4.0, 1, 0, 1),  # between the thresholds: stays LOW
        (1.0, 1, 0, 1),  # below, 1 of 5
        (1.0, 1, 0, 1),  # below, 2 of 5
        (3.0, 1, 0, 1),  # between: the count restarts
        (1.0, 1, 0, 1), (1.0, 1, 0, 1), (1.0, 1, 0, 1), (1.0, 1, 0, 1),  # 4 of 5
        (1.0, 0, 1, 1),  # 5th consecutive sample below: release, ended = 1
        (1.0, 0, 0, 1),  # ended lasts one period
        (4.0, 0, 0, 1),  # between the thresholds in HIGH: stays HIGH
        (5.0, 0, 0, 1),  # at threshold_high (not above): stays HIGH
        (5.1, 1, 0, 2),  # above: LOW again, second perturbation
    ]
    for k, (norm, mode, ended, count) in enumerate(script):
        port.FixValue(context, [0.6 * norm, 0.8 * norm])  # ||.|| = norm
        context.SetDiscreteState(switcher.EvalUniquePeriodicDiscreteUpdate(context))
        out = outputs(switcher, context)
        assert (out["mode"][0], out["perturbation_ended"][0], out["perturbation_count"][0]) == (
            mode, ended, count), f"step {k}"
        gains = low if mode else high
        np.testing.assert_array_equal(out["stiffness"], gains["stiffness"])
        np.testing.assert_array_equal(out["damping"], gains["damping"])


def test_switcher_torque_weights():
    switcher = StiffnessSwitcher(config=small_config(torque_weights=[0.0, 1.0]), num_joints=2)
    assert switcher.torque_measure([100.0, 3.0]) == 3.0
    context = switcher.CreateDefaultContext()
    switcher.GetInputPort("tau_external").FixValue(context, [100.0, 3.0])
    context.SetDiscreteState(switcher.EvalUniquePeriodicDiscreteUpdate(context))
    assert switcher.GetOutputPort("mode").Eval(context)[0] == 0.0


def test_switcher_blends_gains():
    """blend_time = 4 periods: the gains move to the other mode's in 4 equal steps."""
    switcher = StiffnessSwitcher(config=small_config(blend_time=0.004, release_dwell=0.0),
                                 num_joints=2)
    context = switcher.CreateDefaultContext()
    port = switcher.GetInputPort("tau_external")
    seen = []
    for norm in [10.0] * 6 + [0.0] * 5:
        port.FixValue(context, [norm, 0.0])
        context.SetDiscreteState(switcher.EvalUniquePeriodicDiscreteUpdate(context))
        seen.append(switcher.GetOutputPort("stiffness").Eval(context)[0])
    np.testing.assert_allclose(
        seen, [77.5, 55.0, 32.5, 10.0, 10.0, 10.0, 32.5, 55.0, 77.5, 100.0, 100.0])


def test_switcher_timing_in_simulation():
    """A zero-order-hold script of ||tau_external||: 10 N m on [0.1005, 0.3005), 3 N m (between
    the thresholds) until 0.3505, then 0. With release_dwell = 0.05 s (50 samples) the mode is
    LOW from the update at 0.101 and HIGH again from the update that reads the 50th sample
    below, 0.351 + 0.049 = 0.400; perturbation_ended is 1 for one period after it."""
    config = small_config(release_dwell=0.05)
    builder = DiagramBuilder()
    breaks = [0.0, 0.1005, 0.3005, 0.3505, 1.0]
    samples = np.array([[0.0, 10.0, 3.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0]])
    script = builder.AddSystem(TrajectorySource(
        PiecewisePolynomial.ZeroOrderHold(breaks, samples)))
    switcher = builder.AddSystem(StiffnessSwitcher(config=config, num_joints=2))
    builder.Connect(script.get_output_port(), switcher.GetInputPort("tau_external"))
    mode_log = LogVectorOutput(switcher.GetOutputPort("mode"), builder, config.period)
    ended_log = LogVectorOutput(
        switcher.GetOutputPort("perturbation_ended"), builder, config.period)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.6)
    context = simulator.get_context()
    t = mode_log.FindLog(context).sample_times()
    mode = mode_log.FindLog(context).data()[0]
    ended = ended_log.FindLog(context).data()[0]
    # A log at t_k shows the state before the update at t_k, i.e. after the one at t_k - T.
    low = t[mode == 1.0]
    assert low[0] == pytest.approx(0.101 + 0.001)
    assert low[-1] == pytest.approx(0.400)
    assert np.all(np.diff(low) < 0.0015)  # one LOW interval
    assert t[ended == 1.0] == pytest.approx([0.401])


# ---------------------------------------------------------------------------------- controller


def test_controller_ports_and_closed_form():
    plant = iiwa_plant()
    rng = np.random.default_rng(7)
    x = np.concatenate([QN + rng.uniform(-0.5, 0.5, 7), rng.uniform(-1, 1, 7)])
    q_d, v_d, a_d = QN, rng.uniform(-1, 1, 7), rng.uniform(-2, 2, 7)
    kp, kd = np.array(IIWA_STIFFNESS_LOW), np.array(IIWA_DAMPING_LOW)
    # Independent model terms.
    plant_context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(plant_context, x)
    tau_g = plant.CalcGravityGeneralizedForces(plant_context)
    M = plant.CalcMassMatrix(plant_context)
    q, v = x[:7], x[7:]
    base = -tau_g + kp * (q_d - q) + kd * (v_d - v)
    for ff, expected in [(False, base), (True, base + M @ a_d)]:
        controller = VariableImpedanceController(plant, feedforward_acceleration=ff)
        assert controller.num_input_ports() == (6 if ff else 5)
        context = controller.CreateDefaultContext()
        for name, value in [("state", x), ("q_desired", q_d), ("v_desired", v_d),
                            ("stiffness", kp), ("damping", kd)] + (
                                [("a_desired", a_d)] if ff else []):
            controller.GetInputPort(name).FixValue(context, value)
        assert np.all(np.abs(expected) < controller.effort_limits)  # no clamping here
        np.testing.assert_allclose(
            controller.GetOutputPort("actuation").Eval(context), expected, rtol=1e-12,
            atol=1e-10)
        np.testing.assert_allclose(
            controller.GetOutputPort("actuation_unclamped").Eval(context), expected,
            rtol=1e-12, atol=1e-10)
        # Changing the gain inputs changes the output at once (gains are not frozen).
        controller.GetInputPort("stiffness").FixValue(context, 2 * kp)
        np.testing.assert_allclose(
            controller.GetOutputPort("actuation").Eval(context), expected + kp * (q_d - q),
            rtol=1e-12, atol=1e-10)


def test_controller_rejects_an_underactuated_plant():
    with pytest.raises(ValueError, match="fully actuated"):
        VariableImpedanceController(acrobot_plant(fully_actuated=False))


def test_controller_clamps_to_effort_limits():
    plant = iiwa_plant()
    controller = VariableImpedanceController(plant)
    limits = np.array([320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0])
    np.testing.assert_array_equal(controller.effort_limits, limits)
    context = controller.CreateDefaultContext()
    error = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 0.01])
    for name, value in [("state", np.concatenate([QN, np.zeros(7)])),
                        ("q_desired", QN + error), ("v_desired", np.zeros(7)),
                        ("stiffness", 1000.0 * np.ones(7)), ("damping", np.zeros(7))]:
        controller.GetInputPort(name).FixValue(context, value)
    unclamped = controller.GetOutputPort("actuation_unclamped").Eval(context)
    actuation = controller.GetOutputPort("actuation").Eval(context)
    np.testing.assert_array_equal(actuation, np.clip(unclamped, -limits, limits))
    saturated = np.abs(unclamped) > limits
    assert saturated[:6].all() and not saturated[6]
    np.testing.assert_array_equal(np.abs(actuation[:6]), limits[:6])


@pytest.mark.parametrize("gains, bound, velocity_bound", [("high", 1.8e-5, 4.0e-4), ("low", 5.6e-5, 1.8e-4)])
def test_closed_loop_converges_from_offset_and_holds(gains, bound, velocity_bound):
    """1 ms plant + controller with constant gains: from q_n + 0.1 rad on every joint the arm
    converges to q_n and stays there. Measured max |q - q_n| over the last 0.5 s of 3 s:
    HIGH 1.4e-5 rad, LOW 4.6e-5 rad (at 1 s: 6.8e-4 and 7.3e-3 rad); max |v| 3.3e-4 and 1.4e-4
    rad/s. The bounds are 1.2x those."""
    loop = build_loop(gains=gains)
    logs = loop.simulate(3.0, q0=QN + 0.1)
    t = logs["state"].sample_times()
    x = logs["state"].data()
    late = t > 2.5
    assert np.abs(x[:7, late].T - QN).max() < bound
    assert np.abs(x[7:, late]).max() < velocity_bound
    assert np.all(np.isfinite(x))


def test_closed_loop_holds_target_exactly_when_started_there():
    loop = build_loop(gains="high")
    logs = loop.simulate(1.0)
    assert np.abs(logs["state"].data()[:7].T - QN).max() < 1e-9


def linearized_step_matrix(M, kp, kd, *, joint_damping=0.5, h=H):
    """The 1 ms plant's step around a rest pose with a joint impedance: the plant solves
    (M + h D) v⁺ = M v - h (Kp q + Kd v) (joint damping D implicit, the control explicit)
    and q⁺ = q + h v⁺."""
    n = M.shape[0]
    A_inv = np.linalg.inv(M + h * joint_damping * np.eye(n))
    Vq = -h * A_inv @ np.diag(kp)
    Vv = A_inv @ (M - h * np.diag(kd))
    return np.block([[np.eye(n) + h * Vq, h * Vv], [Vq, Vv]])


@pytest.mark.parametrize("with_gripper", [True, False])
def test_default_gains_are_stable_on_the_discrete_plant(with_gripper):
    """Spectral radius of the linearized 1 ms closed loop at 200 random poses and at q = 0 (arm
    straight up, where joint 1's effective inertia is smallest, 0.06 kg m²): < 1 with the
    default HIGH and LOW gains (measured max 0.9972 and 0.9977). Unstable: kd = 2 sqrt(kp)
    (measured spectral radius 8.9; the wrist has kd h / M_77 = 12) and critical damping at
    q_n without the time-step cap (measured 2.03; joint 1 with the arm straight up).
    Without the gripper: 0.9972 and 0.9976."""
    plant = iiwa_plant(with_gripper=with_gripper)
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    poses = [np.zeros(7), QN] + [rng.uniform(lower, upper) for _ in range(200)]
    worst = {"high": 0.0, "low": 0.0, "naive": 0.0, "uncapped": 0.0}
    uncapped = impedance_damping(plant, stiffness=IIWA_STIFFNESS_HIGH, q_nominal=QN)
    for q in poses:
        plant.SetPositions(context, q)
        M = plant.CalcMassMatrix(context)
        for name, kp, kd in [
                ("high", IIWA_STIFFNESS_HIGH, IIWA_DAMPING_HIGH),
                ("low", IIWA_STIFFNESS_LOW, IIWA_DAMPING_LOW),
                ("naive", IIWA_STIFFNESS_HIGH, 2 * np.sqrt(IIWA_STIFFNESS_HIGH)),
                ("uncapped", IIWA_STIFFNESS_HIGH, uncapped)]:
            rho = np.abs(np.linalg.eigvals(linearized_step_matrix(M, kp, kd))).max()
            worst[name] = max(worst[name], rho)
    assert worst["high"] < 1.0 and worst["low"] < 1.0
    assert worst["naive"] > 7.3  # measured 8.86 / 9.64
    assert worst["uncapped"] > 1.64  # measured 2.03 / 1.97


@pytest.mark.parametrize("name", ["default", "naive", "uncapped"])
def test_wrist_and_upright_stability_in_simulation(name):
    """The same finding in the simulation, arm straight up (q = 0, where joints 1, 3, 5, 7 are
    coaxial and joints 1 and 3 have small effective inertias) from a 0.01 rad offset: with
    the default HIGH gains max |v| over the last 0.5 s of 1 s is 1.3e-3 rad/s; kd = 2 sqrt(kp)
    (the wrist, 20 rad/s on joint 7) and the uncapped critical damping (7 rad/s on joint 3)
    keep chattering, bounded only by the effort clamp."""
    plant = iiwa_plant()
    kp = np.array(IIWA_STIFFNESS_HIGH)
    kd = {"default": np.array(IIWA_DAMPING_HIGH), "naive": 2 * np.sqrt(kp),
          "uncapped": impedance_damping(plant, stiffness=kp, q_nominal=QN)}[name]
    q_target = np.zeros(7)
    logs = build_loop(gains=(kp, kd), q_desired=q_target).simulate(1.0, q0=q_target + 0.01)
    late = logs["state"].sample_times() > 0.5
    x = logs["state"].data()
    if name == "default":
        assert np.abs(x[7:, late]).max() < 0.0016  # measured 1.30e-3 rad/s
        assert np.abs(x[:7, -1] - q_target).max() < 1.62e-6  # measured 1.35e-6 rad
    else:
        assert np.abs(x[7:, late]).max() > 6.0  # measured 19.8 (naive) / 7.23 (uncapped) rad/s


def test_default_damping_follows_impedance_damping():
    """The defaults are impedance_damping(...) rounded down, for the arm with and without the
    gripper (the gripper adds inertia at the wrist)."""
    for with_gripper in [True, False]:
        plant = iiwa_plant(with_gripper=with_gripper)
        for kp, kd in [(IIWA_STIFFNESS_HIGH, IIWA_DAMPING_HIGH),
                       (IIWA_STIFFNESS_LOW, IIWA_DAMPING_LOW)]:
            computed = impedance_damping(
                plant, stiffness=kp, damping_ratio=1.0, q_nominal=QN,
                q_stability=[np.zeros(7)], time_step=H)
            assert np.all(np.asarray(kd) <= computed)
            np.testing.assert_allclose(kd, computed, rtol=0.12)
    plant = iiwa_plant()
    # Without a time step there is no cap: critical damping at q_nominal.
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, QN)
    M = plant.CalcMassMatrix(plant_context)
    np.testing.assert_allclose(
        impedance_damping(plant, stiffness=IIWA_STIFFNESS_HIGH, q_nominal=QN),
        2 * np.sqrt(np.array(IIWA_STIFFNESS_HIGH) * np.diag(M)))


# ---------------------------------------------------------------------------------- full loop


def transitions(t, values):
    changes = np.flatnonzero(np.diff(values) != 0.0) + 1
    return [(t[i], values[i]) for i in changes]


def test_push_switches_high_low_high():
    """iiwa (1 ms) + estimator + switcher (iiwa defaults: thresholds 8 / 4 N m, dwell 0.2 s,
    blend 0.05 s) + controller, holding q_n; 20 N lateral push at the gripper on [0.3, 1.3) s.
    The mode goes HIGH -> LOW -> HIGH once, measured LOW from 0.313 s (the estimator's 20 ms
    lag) and HIGH from 1.530 s.

    Timing: the switcher reads exactly the logged estimate, one period before its mode is
    logged: LOW is logged one period after the first log above threshold_high, HIGH
    release_dwell after the first log below threshold_low for good.
    While LOW the arm yields more than 5x as much as the HIGH arm under the same push."""
    config = default_iiwa_switcher_config()
    loop = build_loop(gains="switch", push=dict(p_BQ=PUSH_P_BQ, f_W=PUSH_F_W, t_start=0.3, t_end=1.3))
    logs = loop.simulate(2.5)
    t = logs["mode"].sample_times()
    mode = logs["mode"].data()[0]
    ended = logs["ended"].data()[0]
    norm = np.linalg.norm(logs["tau_external"].data(), axis=0)
    changes = transitions(t, mode)
    assert [value for _, value in changes] == [1.0, 0.0]
    (t_low, _), (t_high, _) = changes
    period = config.period
    tolerance = 1e-9  # measured 0
    # The estimator's r(t) is logged at t and read by the switcher's update at t, whose mode
    # is logged at t + h.
    lag = period
    # HIGH -> LOW: the first logged estimate above threshold_high.
    t_above = t[np.argmax(norm > config.threshold_high)] + lag
    assert 0.3 < t_above < 0.33
    assert abs(t_low - t_above) <= tolerance
    # LOW -> HIGH: release_dwell after the last logged crossing below threshold_low.
    during = (t >= t_low) & (t < t_high)
    not_below = np.flatnonzero(during & (norm >= config.threshold_low))
    t_below = t[not_below[-1] + 1] + lag
    assert 1.3 < t_below < 1.36
    assert abs(t_high - (t_below + config.release_dwell - period)) <= tolerance
    assert t[ended == 1.0] == pytest.approx([t_high])
    # The stiffness output blends to LOW and back over blend_time (50 updates).
    k1 = logs["stiffness"].data()[0]
    assert k1[np.searchsorted(t, t_low + 0.025)] == pytest.approx(440.0, abs=15.0)
    assert k1[np.searchsorted(t, t_low + 0.06)] == pytest.approx(80.0)
    assert k1[np.searchsorted(t, t_high + 0.06)] == pytest.approx(800.0)
    # No re-trigger after the release: the estimate stays well below threshold_low (measured
    # 0.073 N m; the bound is 1.2x).
    assert norm[t > t_high].max() < 0.088
    # Compliance: the deflection of joint 1 during the push, LOW vs the HIGH-only loop.
    q1 = logs["state"].data()[0]
    deflection_low = np.abs(q1[during] - QN[0]).max()
    stiff = build_loop(gains="high", push=dict(
        p_BQ=PUSH_P_BQ, f_W=PUSH_F_W, t_start=0.3, t_end=1.3)).simulate(1.3)
    deflection_high = np.abs(stiff["state"].data()[0] - QN[0]).max()
    assert deflection_low > 5.3 * deflection_high  # measured 6.41x
    # Back near the target 1 s after the release (measured 2.08e-3 .. 2.23e-3 rad, joint 1).
    assert np.abs(logs["state"].data()[:7, -1] - QN).max() < 2.7e-3


@pytest.mark.parametrize("field, value", [("period", float("inf")), ("period", 0.0),
                                          ("release_dwell", float("nan")), ("blend_time", float("inf")),
                                          ("threshold_high", float("inf"))])
def test_switcher_rejects_non_finite_timing_and_thresholds(field, value):
    config = dataclasses.replace(default_iiwa_switcher_config(), **{field: value})
    with pytest.raises(ValueError, match=field):
        StiffnessSwitcher(config=config, num_joints=7)
