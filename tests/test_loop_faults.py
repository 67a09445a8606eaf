"""Faults in the loop: the closed loops keep running, the commanded motion stays
bounded and continuous, and the outcome is logged, under pushes far beyond the threshold,
a push that never ends, a query that jumps across the training region, and GPR variance
spikes (queries far outside the data).

The iiwa runs are the Sec. 3.3 loop on the grasp station (SAP plant with the gripper, the
table and the free object; the inexact observer model and the seeded torque noise of the
default config; ``isw.simulate``), trained on 2 x 12 demonstrations (a 2 x 3 x 2 start grid
per side, N = 10: the station is slower than the old arm-only loop, so the training is smaller
than ``test_iiwa_switching.py``'s to keep this file's run time), with a 0.3 s hold for success
(the campaign: 1 s) and logged every 1 ms (the controller's step) so that a q_command step is
one control step. Every run starts at rest at START_O (in O: the middle of the right side's
start region). Each run's outcome is the station's monitor classified by ``classify_grasp``.
The vision run uses the small Sec. 3.2 configuration of ``test_hoap3_vision.py``. Values
measured with Drake 1.51, numpy 2.4 are given beside each bound; bounds are about 1.2x the
measured values (the runs are seeded and deterministic).
"""

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from drake_dmp.experiments import hoap3_vision as hv
from drake_dmp.experiments import iiwa_switching as isw
from drake_dmp.grasp_outcome import GRASP_CAUSES, classify_grasp
from drake_dmp.station import load_scenario
from drake_dmp.systems.grasp_sequence import GraspStage

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_hoap3_vision import small_config as hoap3_small_config  # noqa: E402

SMALL = isw.IiwaSwitchingConfig(grid_shape=[2, 3, 2], n_basis=[10], processes=0, log_period=0.001)
HOLD_TIME = 0.3  # s held lifted for success (the scenario's 1 s, shortened for the test's runs)
STEP = 0.001  # s, the iiwa's control step and the log period above
START_O = (0.0, -0.30, 0.05)  # in O: the middle of the right side's start region

# The usual same-side push: [0, -20, 8] N (21.5 N away from the object, 22 deg up: in the
# campaign's same_side range of 15-30 N, 0-30 deg) at the palm; 10x that, for 0.6 s.
PUSH_X10 = [0.0, -200.0, 80.0]
T_PUSH = 0.4  # s, the pushes' start (the arm is reaching)


def _scenario():
    """The shipped station with the success's hold time shortened to :data:`HOLD_TIME`."""
    scenario = load_scenario(SMALL.scenario)
    scenario.grasp.outcome.hold_time = HOLD_TIME
    return scenario


@pytest.fixture(scope="module")
def trained():
    return isw.train(SMALL, scenario=_scenario())


def _simulate(trained, pushes, *, name, max_time=None):
    scene = trained.scene
    p_start = scene.p_WO + np.asarray(START_O)
    return isw.simulate(scene, trained.model, p_start=p_start, q_start=isw.start_configuration(scene, p_start),
                        pushes=pushes, name=name, max_time=max_time)


@pytest.fixture(scope="module")
def push_x10(trained):
    return _simulate(trained, [isw.make_push(t_start=T_PUSH, duration=0.6, force_W=PUSH_X10)], name="push_x10")


def _check_loop(run, *, t_final=None):
    """Common checks: every logged signal finite, one log sample per control step, the run
    reached its end (``t_final``, or ended by its outcome before ``max_time``), the outcome
    logged: the monitor's logged outcome classifies to the run's cause. Returns (t, q,
    q_desired, q_command, mode, max |q_command step| per 1 ms)."""
    logs, m = run.logs, run.metrics
    for name, (_, data) in logs.items():
        assert data.size and np.all(np.isfinite(data)), f"{run.name}: {name} is not finite"
    t, q_desired = logs["q_desired"]
    np.testing.assert_allclose(np.diff(t), STEP, atol=1e-9)
    if t_final is not None:
        assert m["sim_time_s"] == pytest.approx(t_final)
    else:
        assert m["sim_time_s"] < SMALL.max_time  # decided by the outcome monitor
    assert t[-1] > m["sim_time_s"] - 2 * STEP
    t_outcome, outcome = logs["outcome"]
    assert t_outcome[-1] > m["sim_time_s"] - 0.02  # the monitor logged to the end
    assert m["cause"] in GRASP_CAUSES
    assert classify_grasp(outcome, config=_scenario().grasp.outcome) == m["cause"]
    q = logs["state"][1][:7]
    q_command = logs["q_command"][1]  # the sequencer's reference to the controller (the DMP's while reaching)
    mode = logs["mode"][1][0]
    step = float(np.abs(np.diff(q_command, axis=1)).max())
    return t, q, q_desired, q_command, mode, step


def _held(m):
    """The outcome of a success: held between both fingers, lifted, the object not moved before closing."""
    o = m["outcome"]
    return (m["cause"] == "success" and o["left_finger_contact"] > 0.5 and o["right_finger_contact"] > 0.5
            and o["forbidden_contact"] == 0.0 and o["max_held_time"] >= HOLD_TIME - 0.005)


# ------------------------------------------------------------------ 1. a push 10x the usual


def test_push_far_above_the_threshold(trained, push_x10):
    scene = trained.scene
    m, logs = push_x10.metrics, push_x10.logs
    t, q, q_desired, q_command, mode, step = _check_loop(push_x10)
    # LOW once (measured at 0.418 s, 18 ms after the push starts), released once (1.228 s: the
    # 0.2 s dwell below 4 N m after the push ends at 1.0 s, plus 28 ms).
    assert m["mode_sequence"] == [0.0, 1.0, 0.0]
    assert 0.0 < m["t_low"][0] - T_PUSH < 0.022  # measured 18 ms
    assert 1.2 <= m["t_release"][0] < 1.0 + 0.274  # measured 1.228 s
    # The estimated external torque is far above the 8 N m threshold (measured 161 N m).
    assert m["peak_tau_ext_nm"] > 134.0
    # The plant gets the clamped actuation: within the effort limits at every sample
    # (measured peak 0.43 of the limit: the LOW stiffness does not fight the push, so the
    # clamp is not even reached).
    limits = scene.plant.GetEffortUpperLimits()
    u = logs["actuation"][1]
    assert np.all(np.abs(u) <= limits[:, None] * (1 + 1e-12))
    assert np.abs(u / limits[:, None]).max() < 0.52  # measured 0.433
    # Continuous command: max |q_command step| = 17.9 mrad per 1 ms (at 0.501 s, in LOW: the
    # DMP is held at the measured configuration, which the 215 N push moves fast). In HIGH (the
    # DMP restarted on release from the still-moving arm; the lift): measured 4.3 mrad per ms.
    assert step < 0.0215  # measured 17.9 mrad
    high = (mode[1:] < 0.5) & (mode[:-1] < 0.5)
    assert np.abs(np.diff(q_command, axis=1))[:, high].max() < 0.0052  # measured 4.32 mrad
    # The push carries the grasp point 1.03 m from where it was at the push's start and the
    # joints to 7.6x their velocity limits (Drake does not enforce velocity limits).
    p = logs["query"][1]  # the grasp point, from the logged state
    displacement = np.linalg.norm(p - p[:, [np.searchsorted(t, T_PUSH)]], axis=0).max()
    assert 0.86 < displacement < 1.24  # measured 1.032 m
    speed_ratio = np.abs(logs["state"][1][7:] / scene.plant.GetVelocityUpperLimits()[:, None]).max()
    assert speed_ratio > 6.3  # measured 7.60
    # After the release the arm still grasps, from the right, without a primitive switch: the
    # gripper closes at 4.41 s, the object is held between both fingers and lifted (9.7 cm when
    # the 0.3 s hold is reached); it had not moved before closing (measured 0.03 mm: SAP's
    # settling on the table).
    assert _held(m) and m["t_close"] < 5.3  # measured 4.41 s
    assert m["outcome"]["max_height"] > 0.08  # measured 0.0966 m
    assert m["outcome"]["displacement_before_close"] < 3.5e-5  # measured 2.85e-5 m
    assert m["primitive_switches"] == 0 and m["final_active"] == isw.RIGHT
    assert logs["primitive"][1][0][-1] == isw.RIGHT


# ------------------------------------------------------------------ 2. a push that never ends


def test_push_that_never_ends(trained):
    scene = trained.scene
    # The usual same-side push, on from 0.4 s until after the end of the 2 s simulation.
    push = isw.make_push(t_start=T_PUSH, duration=10.0, force_W=[0.0, -20.0, 8.0])
    run = _simulate(trained, [push], name="push_never_ends", max_time=2.0)
    m, logs = run.metrics, run.logs
    t, q, q_desired, q_command, mode, step = _check_loop(run, t_final=2.0)
    # LOW at 0.443 s (43 ms after the push starts) and for the rest of the run; the gripper
    # never closes (the sequencer stays in REACH, the command open): a timeout, 1.08 m from the
    # grasp point at the end.
    assert m["mode_sequence"] == [0.0, 1.0]
    assert 0.0 < m["t_low"][0] - T_PUSH < 0.052  # measured 43 ms
    assert m["t_release"] == [] and m["cause"] == "timeout"
    assert m["outcome"]["closing_time"] == -1.0 and np.isnan(m["t_close"])
    assert np.all(logs["stage"][1][0] == GraspStage.REACH)
    assert np.all(logs["gripper_command"][1][0] == SMALL.grasp.open_command)
    assert np.linalg.norm(logs["query"][1][:, -1] - scene.grasp_point) > 0.90  # measured 1.080 m
    # The DMP is held at the measured configuration (restarted from q every step): in LOW
    # max |q_desired - q| = 5.9 mrad (the tracking error at the switch to LOW); at rest under
    # the steady push at the end, where the arm still creeps: measured 0.32 mrad over the last
    # 0.5 s. The sequencer passes the DMP's reference through.
    low = mode > 0.5
    assert np.abs(q_desired - q)[:, low].max() < 0.0071  # measured 5.93 mrad
    end = t > 1.5
    assert np.all(mode[end] > 0.5)
    assert np.abs(q_desired - q)[:, end].max() < 3.9e-4  # measured 0.321 mrad
    np.testing.assert_array_equal(q_command, q_desired)
    # Continuous command: measured max |q_command step| 5.9 mrad per 1 ms (at the switch).
    assert step < 0.0071  # measured 5.93 mrad
    assert np.abs(logs["actuation"][1] / scene.plant.GetEffortUpperLimits()[:, None]).max() < 0.22  # measured 0.183


# ------------------------------------------------------------------ 3. a query that jumps across


def test_query_jumping_across_the_region(trained):
    scene = trained.scene
    # A short hard guided push across the object (as the campaign's cross-side pushes: up,
    # across, down; here 100 N across for 0.25 s, 2.5-3.3x their 30-40 N in under half their
    # 0.5-0.8 s, the up and down legs 40 N): the grasp point crosses the object's x-z plane in
    # LOW, the selector switches to the left primitive and the held query jumps from one side's
    # region to the other's.
    pushes = [isw.make_push(t_start=0.3, duration=0.3, force_W=[0.0, 0.0, 40.0]),
              isw.make_push(t_start=0.55, duration=0.25, force_W=[0.0, 100.0, 0.0]),
              isw.make_push(t_start=0.75, duration=0.45, force_W=[0.0, 0.0, -40.0])]
    run = _simulate(trained, pushes, name="query_jump")
    m, logs = run.metrics, run.logs
    t, q, q_desired, q_command, mode, step = _check_loop(run)
    assert m["mode_sequence"] == [0.0, 1.0, 0.0] and m["crossed"]
    assert m["primitive_switches"] == 1 and m["final_active"] == isw.LEFT
    assert logs["primitive"][1][0][-1] == isw.LEFT
    y_O = logs["query_used"][1][1] - scene.p_WO[1]
    # The clamped query went from the right region to the left one (grown by query_margin):
    # measured y in O -0.300 -> 0.146 m.
    assert y_O[0] < -0.2 and y_O[-1] > SMALL.region_lo[1] - SMALL.query_margin
    # Continuous and bounded command: measured max |q_command step| 6.5 mrad per 1 ms and max
    # |v_desired| 6.48 rad/s (joint 7, 0.1 s after the restart on release: the demonstrations
    # keep joint 7 at the grasp posture, so the DMP's spring alone turns it from the right
    # posture's value towards the left's). The switch of primitive (in LOW, measured step
    # 2.4 mrad) and the restart on release (the DMP starts from the measured configuration:
    # |q_desired - q| 0.096 mrad there) make no jump.
    assert step < 0.0078  # measured 6.48 mrad
    assert np.max(np.abs(logs["v_desired"][1])) < 7.8  # measured 6.48 rad/s
    k_switch = np.flatnonzero(np.diff(logs["primitive"][1][0]))[0]
    assert np.abs(np.diff(q_command, axis=1))[:, k_switch:k_switch + 2].max() < 0.0029  # measured 2.42 mrad
    k_release = np.searchsorted(t, m["t_release"][0] - 1e-9)
    assert np.abs(q_desired[:, k_release] - q[:, k_release]).max() < 1.2e-4  # measured 0.096 mrad
    # Grasped from the left: the gripper closes at 4.20 s, held, lifted.
    assert _held(m) and m["t_close"] < 5.04  # measured 4.20 s
    assert np.abs(logs["actuation"][1] / scene.plant.GetEffortUpperLimits()[:, None]).max() < 0.27  # measured 0.218


# ------------------------------------------------------------------ 4. GPR variance spikes


def test_far_query_variance_on_the_iiwa(trained, push_x10):
    """The 10x push carries the grasp point 1.03 m, far outside the training region."""
    model = trained.model
    logs = push_x10.logs
    raw, used = logs["query"][1], logs["query_used"][1]  # the grasp point (from the state), the GPR's query
    active = logs["active"][1][0].astype(int)
    # The query is clamped to the side's region + margin before the GPR: the logged
    # 'variance' (normalized, at the clamped query) stays small (measured max 0.0054) and the
    # plan stays that of the nearest demonstrated starts ...
    assert np.nanmax(logs["variance"][1][0]) < 0.0065  # measured 0.00544
    # ... so the far query is detectable from the raw query instead: its normalized variance
    # reaches 0.70 (> 0.5) while the clamp moves it by up to 0.49 m.
    k = np.arange(0, raw.shape[1], 10)
    raw_variance = np.array([model.mpgs[active[i]].normalized_variance(raw[:, i]) for i in k])
    assert np.all(np.isfinite(raw_variance))
    assert raw_variance.max() > 0.58  # measured 0.700
    assert np.abs(raw - used).max() > 0.40  # measured 0.485 m
    before = raw_variance[:np.searchsorted(logs["query"][0][k], T_PUSH)]
    assert before.max() < 0.00126  # before the push; measured 0.00105


@pytest.fixture(scope="module")
def hoap3_setup():
    return hv.prepare(hoap3_small_config())


def test_vision_outlier_burst_without_gate_spikes_the_variance(hoap3_setup):
    setup = hoap3_setup
    period = setup.vision_config.period
    burst = list(range(27, 31))  # 4 frames, 0.90 .. 1.03 s, while the object moves
    # A positive outlier probability is needed for the scheduled frames to fire (the schedule
    # forces the draw to 0); 1e-12 adds no random outliers.
    faults = hv.FaultConfig(dropped_frames=[], outlier_frames=burst, outlier_magnitude=0.3,
                            dropout_probability=0.0, outlier_probability=1e-12,
                            compare_without_gate=False)
    no_gate = dataclasses.replace(setup.vision_config, reject_outliers=False)
    run = hv.simulate_arm(setup, motion=setup.config.moving, faults=faults, vision_config=no_gate)
    # The loop runs to its end (2.508 s) with finite signals.
    assert run.t[-1] > 2.4
    for name in ("q", "q_desired", "v_desired", "query", "goal", "tau", "variance", "actuation"):
        assert np.all(np.isfinite(getattr(run, name))), name
    during = (run.t >= burst[0] * period) & (run.t < (burst[-1] + 1) * period + 1e-9)
    # The outliers reach the GPR (0.31 m from the object) and the logged normalized variance
    # spikes: measured 0.91 during the burst (> 0.5 for about 100 ms), at most
    # 0.0013 outside it. The first sample above 0.5 is at 0.901 s, the burst's first frame.
    assert np.abs(run.query - run.p_true)[during].max() > 0.26  # measured 0.312 m
    assert run.variance[during].max() > 0.75  # measured 0.911
    assert run.variance[~during].max() < 0.0016  # measured 0.00133
    assert np.all(run.variance[~during] < 0.5)
    # The generalized duration moves (measured 1.15 .. 1.58 s) but stays positive.
    assert run.tau.min() > 0.96  # measured 1.15 s
    # Continuous command: measured max |q_desired step| 2.4 mrad per 1 ms (1 ms logs).
    np.testing.assert_allclose(np.diff(run.t), setup.config.time_step, atol=1e-9)
    assert np.abs(np.diff(run.q_desired, axis=0)).max() < 0.0029  # measured 2.40 mrad
    # After the burst the arm still reaches its plan (measured |q - q_desired| 0.18 mrad at the end).
    assert np.abs(run.q[-1] - run.q_desired[-1]).max() < 2.2e-4  # measured 0.178 mrad
