"""Tests for drake_dmp.systems.sources."""

import dataclasses

import numpy as np
import pytest
from pydrake.common import FindResourceOrThrow
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from drake_dmp.systems.sources import (
    ObjectMotionConfig,
    ObjectMotionSource,
    PerturbationSource,
    PushConfig,
    add_perturbation_source,
    push_envelope,
)

ACROBOT = "drake/examples/acrobot/Acrobot.urdf"


def _acrobot():
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(FindResourceOrThrow(ACROBOT))
    plant.Finalize()
    return plant


PUSH = PushConfig(body_name="lower_link", t_start=1.0, duration=2.0, force_W=[3.0, -2.0, 5.0],
                  p_BoBq_B=[0.05, 0.02, -0.6], ramp=0.5)


# ------------------------------------------------------------------ configs


@dataclasses.dataclass
class _Scenario:
    pushes: list[PushConfig] = dataclasses.field(default_factory=list)
    motion: ObjectMotionConfig = dataclasses.field(default_factory=ObjectMotionConfig)


def test_configs_load_from_yaml():
    data = """
pushes:
- body_name: lower_link
  t_start: 1.0
  duration: 2.0
  force_W: [3, -2, 5]
  p_BoBq_B: [0.05, 0.02, -0.6]
  ramp: 0.5
motion:
  waypoints: [[0, 0, 0], [0.1, 0.2, 0.3]]
  times: [0, 1.5]
  profile: linear
"""
    scenario = yaml_load_typed(schema=_Scenario, data=data)
    assert scenario.pushes == [PUSH]
    assert scenario.motion == ObjectMotionConfig(
        waypoints=[[0.0, 0.0, 0.0], [0.1, 0.2, 0.3]], times=[0.0, 1.5], profile="linear")
    assert yaml_load_typed(schema=PushConfig, data="{}") == PushConfig()
    assert yaml_load_typed(schema=ObjectMotionConfig, data="{}") == ObjectMotionConfig()


@pytest.mark.parametrize("schema, key", [(PushConfig, "forceW"), (ObjectMotionConfig, "time")])
def test_configs_reject_unknown_keys(schema, key):
    with pytest.raises(RuntimeError, match=key):
        yaml_load_typed(schema=schema, data=f"{{{key}: 1}}")


# ------------------------------------------------------------------ pushes


def test_bad_body_name_lists_the_bodies():
    plant = _acrobot()
    with pytest.raises(ValueError) as info:
        PerturbationSource(plant=plant, pushes=[PUSH, dataclasses.replace(PUSH, body_name="forearm")])
    message = str(info.value)
    assert "pushes[1].body_name" in message and "'forearm'" in message
    for name in ["base_link", "upper_link", "lower_link"]:
        assert name in message


def test_model_instance_scoping():
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    first = parser.AddModels(FindResourceOrThrow(ACROBOT))[0]
    second = parser.AddModels(FindResourceOrThrow(ACROBOT))[0]
    plant.Finalize()
    with pytest.raises(ValueError, match="ambiguous"):
        PerturbationSource(plant=plant, pushes=[PUSH])
    name = plant.GetModelInstanceName(second)
    source = PerturbationSource(plant=plant, pushes=[dataclasses.replace(PUSH, model_instance=name)])
    context = source.CreateDefaultContext()
    context.SetTime(2.0)
    (force,) = source.GetOutputPort("spatial_forces").Eval(context)
    assert force.body_index == plant.GetBodyByName("lower_link", second).index()
    assert force.body_index != plant.GetBodyByName("lower_link", first).index()


@pytest.mark.parametrize("field, value", [
    ("duration", -1.0), ("ramp", -0.1), ("ramp", 1.5), ("force_W", [1.0, 2.0]),
    ("p_BoBq_B", [0.0, 0.0, float("nan")]), ("t_start", float("inf")),
])
def test_bad_push_raises(field, value):
    with pytest.raises(ValueError, match=f"pushes\\[0\\].{field}"):
        PerturbationSource(plant=_acrobot(), pushes=[dataclasses.replace(PUSH, **{field: value})])


def test_ramp_is_half_cosine():
    t0, t1, ramp = PUSH.t_start, PUSH.t_start + PUSH.duration, PUSH.ramp
    for s in [0.0, 0.1, 0.25, 0.4]:
        expected = 0.5 * (1.0 - np.cos(np.pi * s / ramp))
        assert push_envelope(PUSH, t0 + s) == pytest.approx(expected, abs=1e-15)
        assert push_envelope(PUSH, t1 - s) == pytest.approx(expected, abs=1e-12)
    assert push_envelope(PUSH, t0 + ramp / 2) == pytest.approx(0.5)
    for t in [t0 + ramp, 2.0, t1 - ramp]:
        assert push_envelope(PUSH, t) == 1.0
    for t in [0.0, t0 - 1e-9, t1, t1 + 1.0]:
        assert push_envelope(PUSH, t) == 0.0
    # C1: the slope vanishes at both ends of each ramp (one-sided differences).
    h = 1e-6
    for t in [t0, t0 + ramp, t1 - ramp, t1 - h]:
        slope = (push_envelope(PUSH, t + h) - push_envelope(PUSH, t)) / h
        assert abs(slope) < 1.2e-5  # O(h): measured 9.9e-6
    # A rectangular pulse when ramp = 0.
    square = dataclasses.replace(PUSH, ramp=0.0)
    assert push_envelope(square, t0) == 1.0 and push_envelope(square, t1 - 1e-12) == 1.0


def _generalized_force(plant, plant_context, forces):
    """tau = M (vdot_with - vdot_without): the generalized force the plant sees."""
    port = plant.get_applied_spatial_force_input_port()
    port.FixValue(plant_context, [])
    vdot0 = plant.EvalTimeDerivatives(plant_context).get_generalized_velocity().CopyToVector()
    port.FixValue(plant_context, forces)
    vdot = plant.EvalTimeDerivatives(plant_context).get_generalized_velocity().CopyToVector()
    return plant.CalcMassMatrix(plant_context) @ (vdot - vdot0)


@pytest.mark.parametrize("t", [1.2, 2.0, 2.9])
def test_generalized_force_is_jacobian_transpose_times_force(t):
    plant = _acrobot()
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, [0.7, -1.1])
    plant.SetVelocities(plant_context, [0.3, 0.2])
    second = dataclasses.replace(PUSH, body_name="upper_link", t_start=0.0, duration=4.0,
                                 force_W=[0.0, 1.0, -2.0], p_BoBq_B=[0.0, 0.0, -0.3], ramp=1.0)
    source = PerturbationSource(plant=plant, pushes=[PUSH, second])
    source_context = source.CreateDefaultContext()
    source_context.SetTime(t)
    forces = source.GetOutputPort("spatial_forces").Eval(source_context)
    assert len(forces) == 2
    tau = _generalized_force(plant, plant_context, forces)

    expected = np.zeros(plant.num_velocities())
    total_f_W = np.zeros(3)
    for push in [PUSH, second]:
        frame_B = plant.GetBodyByName(push.body_name).body_frame()
        J = plant.CalcJacobianSpatialVelocity(
            plant_context, JacobianWrtVariable.kV, frame_B, np.asarray(push.p_BoBq_B),
            plant.world_frame(), plant.world_frame())  # rows [w_WBq; v_WBq]
        f_W = push_envelope(push, t) * np.asarray(push.force_W)
        total_f_W += f_W
        expected += J.T @ np.concatenate([np.zeros(3), f_W])
    assert np.linalg.norm(expected) > 0.1
    np.testing.assert_allclose(tau, expected, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(source.GetOutputPort("force_W").Eval(source_context), total_f_W)


@pytest.mark.parametrize("t", [0.0, 0.999, 3.0, 10.0])
def test_zero_outside_pushes(t):
    plant = _acrobot()
    source = PerturbationSource(plant=plant, pushes=[PUSH])
    source_context = source.CreateDefaultContext()
    source_context.SetTime(t)
    forces = source.GetOutputPort("spatial_forces").Eval(source_context)
    assert forces == []
    np.testing.assert_array_equal(source.GetOutputPort("force_W").Eval(source_context),
                                  np.zeros(3))
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, [0.7, -1.1])
    np.testing.assert_array_equal(_generalized_force(plant, plant_context, forces), [0.0, 0.0])


def test_add_perturbation_source_in_a_simulation():
    """Wired to the plant: the logged force follows the envelope and the push moves the arm."""
    def run(pushes):
        builder = DiagramBuilder()
        plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        Parser(plant).AddModels(FindResourceOrThrow(ACROBOT))
        plant.Finalize()
        source = add_perturbation_source(builder, plant=plant, pushes=pushes)
        log = LogVectorOutput(source.GetOutputPort("force_W"), builder, publish_period=0.25)
        diagram = builder.Build()
        simulator = Simulator(diagram)
        simulator.AdvanceTo(3.5)
        context = simulator.get_context()
        q = plant.GetPositions(plant.GetMyContextFromRoot(context))
        return q, log.FindLog(context)

    q_pushed, log = run([PUSH])
    q_free, _ = run([])
    for t, f in zip(log.sample_times(), log.data().T):
        np.testing.assert_allclose(f, push_envelope(PUSH, t) * np.asarray(PUSH.force_W),
                                   atol=1e-12)
    assert np.linalg.norm(q_pushed - q_free) > 0.033  # measured 0.0404 rad


# ------------------------------------------------------------------ object motion


WAYPOINTS = [[0.1, -0.1, 0.1], [0.3, 0.2, 0.15], [0.3, 0.2, 0.15], [-0.2, 0.05, 0.3]]
TIMES = [0.5, 1.7, 2.0, 3.3]


def _eval(source, t):
    context = source.CreateDefaultContext()
    context.SetTime(t)
    return (source.GetOutputPort("p_WO").Eval(context),
            source.GetOutputPort("v_WO").Eval(context))


@pytest.mark.parametrize("profile", ["minimum_jerk", "linear"])
def test_object_motion_hits_waypoints_exactly(profile):
    source = ObjectMotionSource(ObjectMotionConfig(waypoints=WAYPOINTS, times=TIMES,
                                                   profile=profile))
    for waypoint, t in zip(WAYPOINTS, TIMES):
        p, _ = _eval(source, t)
        np.testing.assert_array_equal(p, waypoint)
    # Rests before the first and after the last waypoint.
    for t, waypoint in [(0.0, WAYPOINTS[0]), (10.0, WAYPOINTS[-1])]:
        p, v = _eval(source, t)
        np.testing.assert_array_equal(p, waypoint)
        np.testing.assert_array_equal(v, np.zeros(3))


def test_minimum_jerk_velocity_zero_at_waypoints_and_continuous():
    source = ObjectMotionSource(ObjectMotionConfig(waypoints=WAYPOINTS, times=TIMES))
    for t in TIMES:
        np.testing.assert_array_equal(_eval(source, t)[1], np.zeros(3))
        # Just before the waypoint the velocity is already small (~ 30 (h/T)^2 |dp| / T).
        assert np.linalg.norm(_eval(source, t - 1e-4)[1]) < 9e-8  # measured 7.4e-8 m/s
    t = np.linspace(0.0, 4.0, 4001)
    h = t[1] - t[0]
    p = np.array([_eval(source, ti)[0] for ti in t])
    v = np.array([_eval(source, ti)[1] for ti in t])
    # Continuity: steps bounded by the peak speed (15/8 |dp| / T per segment) times h.
    v_peak = max(15 / 8 * np.linalg.norm(np.subtract(b, a)) / (t1 - t0)
                 for a, b, t0, t1 in zip(WAYPOINTS, WAYPOINTS[1:], TIMES, TIMES[1:]))
    assert np.max(np.linalg.norm(np.diff(p, axis=0), axis=1)) <= v_peak * h * (1 + 1e-9)
    assert np.max(np.linalg.norm(v, axis=1)) <= v_peak * (1 + 1e-9)
    # v_WO is the derivative of p_WO (central differences).
    np.testing.assert_allclose((p[2:] - p[:-2]) / (2 * h), v[1:-1], atol=2.8e-6)  # measured 2.3e-6
    # The velocity itself is continuous (bounded acceleration).
    assert np.max(np.linalg.norm(np.diff(v, axis=0), axis=1)) < 2.3e-3  # measured 1.86e-3 m/s


def test_linear_profile_constant_velocity():
    source = ObjectMotionSource(ObjectMotionConfig(waypoints=WAYPOINTS, times=TIMES,
                                                   profile="linear"))
    p, v = _eval(source, 1.1)
    expected_v = (np.subtract(WAYPOINTS[1], WAYPOINTS[0])) / (TIMES[1] - TIMES[0])
    np.testing.assert_allclose(v, expected_v)
    np.testing.assert_allclose(p, np.asarray(WAYPOINTS[0]) + expected_v * 0.6)


def test_single_waypoint_holds():
    source = ObjectMotionSource(ObjectMotionConfig())
    for t in [0.0, 1.0]:
        p, v = _eval(source, t)
        np.testing.assert_array_equal(p, ObjectMotionConfig().waypoints[0])
        np.testing.assert_array_equal(v, np.zeros(3))


@pytest.mark.parametrize("kwargs, match", [
    (dict(times=[0.0, 1.0, 1.0, 2.0]), "strictly increasing"),
    (dict(times=[0.0, 1.0, 0.5, 2.0]), "strictly increasing"),
    (dict(times=[0.0, 1.0]), "times has 2 entries"),
    (dict(profile="cubic"), "profile"),
    (dict(waypoints=[[0, 0, 0], [1, 1], [0, 0, 0], [1, 1, 1]]), r"waypoints\[1\]"),
    (dict(waypoints=[], times=[]), "empty"),
])
def test_bad_motion_config_raises(kwargs, match):
    config = dataclasses.replace(ObjectMotionConfig(waypoints=WAYPOINTS, times=TIMES), **kwargs)
    with pytest.raises(ValueError, match=match):
        ObjectMotionSource(config)


def test_sources_have_no_inputs_and_depend_on_time_only():
    plant = _acrobot()
    for system in [PerturbationSource(plant=plant, pushes=[PUSH]), ObjectMotionSource(ObjectMotionConfig())]:
        assert system.num_input_ports() == 0
        assert system.num_continuous_states() == 0
        assert system.num_discrete_state_groups() == 0


def test_perturbation_source_takes_keywords_only():
    plant = _acrobot()
    with pytest.raises(TypeError):
        PerturbationSource(plant, [PUSH])
    assert PerturbationSource(plant=plant, pushes=[PUSH]).pushes == [PUSH]


# ------------------------------------------------------------------ pushes that end at a plane


def _free_ball(mass):
    """A free ball without gravity in a continuous plant (its position under a force: a closed form)."""
    from pydrake.multibody.tree import SpatialInertia

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    plant.AddRigidBody("ball", SpatialInertia.SolidSphereWithMass(mass, 0.05))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    return builder, plant


def _x_under_push(s, *, accel, ramp):
    """Distance after s seconds of a push of full acceleration ``accel`` ramped up over ``ramp`` by a half cosine
    (from rest): the double integral of accel * 0.5 (1 - cos(pi s / ramp)), then of accel."""
    if s < ramp:
        return accel * 0.5 * (s * s / 2 + (ramp / np.pi) ** 2 * (np.cos(np.pi * s / ramp) - 1.0))
    x_r = accel * (ramp ** 2 / 4 - ramp ** 2 / np.pi ** 2)
    return x_r + accel * ramp / 2 * (s - ramp) + accel / 2 * (s - ramp) ** 2


def test_a_push_that_ends_at_a_plane_ends_at_the_first_check_beyond_it():
    """A 2 kg ball pushed along +x by 10 N (ramp 0.02 s) until its centre is 0.13 m beyond x = 0, checked every 5 ms;
    a second push (-z, following the first) moves with its end. Closed forms: the ball crosses the plane at t_c
    (solved from the ramped double integral), the first check at or after t_c (a multiple of 5 ms) ends the push one
    ramp later, the follower moves by as much, and the ball's final speed is F / m (t1 - t0 - ramp) along x (the
    envelope's integral) and F_z / m (its duration - ramp) along -z."""
    from scipy.optimize import brentq

    mass, force, ramp, period, t0, d = 2.0, 10.0, 0.02, 0.005, 0.1, 0.13
    builder, plant = _free_ball(mass)
    across = PushConfig(body_name="ball", t_start=t0, duration=1.0, force_W=[force, 0.0, 0.0], ramp=ramp,
                        end_normal_W=[1.0, 0.0, 0.0], end_offset=d)
    follower = PushConfig(body_name="ball", t_start=t0 + 1.0 - ramp, duration=0.3, force_W=[0.0, 0.0, -4.0],
                          ramp=ramp, follows_previous=True)
    source = add_perturbation_source(builder, plant=plant, pushes=[across, follower])
    assert source.ends_at_plane and source.check_period == period
    assert source.get_body_poses_input_port().get_name() == "body_poses"
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    context = simulator.get_mutable_context()
    simulator.AdvanceTo(1.0)
    t_c = t0 + brentq(lambda s: _x_under_push(s, accel=force / mass, ramp=ramp) - d, ramp, 1.0)
    t_check = np.ceil(t_c / period) * period
    assert t_check - t_c > 1e-3  # the crossing is not at a check (t_c = 0.3380 s, 2.0 ms before one)
    source_context = source.GetMyContextFromRoot(context)
    (w0, w1) = source.windows(source_context)
    assert source.reached_plane(source_context) == [True, False]
    assert w0 == pytest.approx((t0, t_check + ramp), abs=1e-9)
    shift = (t_check + ramp) - (t0 + 1.0)
    assert w1 == pytest.approx((follower.t_start + shift, follower.t_start + follower.duration + shift), abs=1e-9)
    plant_context = plant.GetMyContextFromRoot(context)
    v = plant.GetVelocities(plant_context)[3:]  # [w, v] of the free body
    np.testing.assert_allclose(v, [force / mass * (w0[1] - w0[0] - ramp), 0.0,
                                   -4.0 / mass * (follower.duration - ramp)], rtol=1e-6, atol=1e-9)


def test_a_push_that_never_reaches_its_plane_ends_at_its_timeout():
    mass = 2.0
    builder, plant = _free_ball(mass)
    push = PushConfig(body_name="ball", t_start=0.05, duration=0.2, force_W=[0.0, 5.0, 0.0], ramp=0.02,
                      end_normal_W=[0.0, 1.0, 0.0], end_offset=10.0)  # 10 m: never
    source = add_perturbation_source(builder, plant=plant, pushes=[push])
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.5)
    source_context = source.GetMyContextFromRoot(simulator.get_context())
    assert source.windows(source_context) == [(0.05, 0.25)] and source.reached_plane(source_context) == [False]
    v = plant.GetVelocities(plant.GetMyContextFromRoot(simulator.get_context()))[3:]
    np.testing.assert_allclose(v, [0.0, 5.0 / mass * (0.2 - 0.02), 0.0], rtol=1e-6)


@pytest.mark.parametrize("kwargs, match", [
    (dict(end_normal_W=[0.0, 2.0, 0.0]), "unit vector"),
    (dict(end_normal_W=[0.0, np.nan, 0.0]), "end_normal_W"),
    (dict(end_offset=np.inf), "end_offset"),
])
def test_bad_plane_push_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PerturbationSource(plant=_acrobot(), pushes=[dataclasses.replace(PUSH, **kwargs)])


def test_the_first_push_cannot_follow_another():
    with pytest.raises(ValueError, match=r"pushes\[0\].follows_previous"):
        PerturbationSource(plant=_acrobot(), pushes=[dataclasses.replace(PUSH, follows_previous=True)])
