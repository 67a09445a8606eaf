"""Faults in the loop (issue 7): the closed loops keep running, the commanded motion stays
bounded and continuous, and the outcome is logged, under pushes far beyond the threshold,
a push that never ends, a query that jumps across the training region, and GPR variance
spikes (queries far outside the data).

The iiwa runs use the small Sec. 3.3 configuration of ``test_iiwa_switching.py`` (2 x 24
demonstrations, N = 10), logged every 1 ms (the controller's step) so that a q_desired step
is one control step. The vision run uses the small Sec. 3.2 configuration of
``test_hoap3_vision.py``. Values measured with Drake 1.51, numpy 2.4 are given beside each
bound; bounds are about 1.2x the measured values (the runs are seeded and deterministic).
"""

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from drake_dmp.experiments import hoap3_vision as hv
from drake_dmp.experiments import iiwa_switching as isw

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_hoap3_vision import small_config as hoap3_small_config  # noqa: E402

SMALL = isw.IiwaSwitchingConfig(grid_shape=[2, 4, 3], n_basis=[10], scenarios=["no_push"],
                                baseline=False, batch_runs=1, processes=0, log_period=0.001)
STEP = 0.001  # s, the iiwa's control step and the log period above

# The usual same-side push is [0, -20, 8] N for 0.6 s (scenario "same_side"); 10x that.
PUSH_X10 = [0.0, -200.0, 80.0]


@pytest.fixture(scope="module")
def trained():
    return isw.train(SMALL)


@pytest.fixture(scope="module")
def push_x10(trained):
    scene, model = trained.scene, trained.model
    push = isw.make_push(t_start=0.6, duration=0.6, force_W=PUSH_X10)
    return isw.simulate(scene, model, p_start=isw.scenario_start(scene), pushes=[push],
                        name="push_x10", max_time=8.0)


def _check_loop(run, *, t_final=None):
    """Common checks: every logged signal finite, one log sample per control step, the run
    reached its end. Returns (t, q, q_desired, mode, max |q_desired step| per 1 ms)."""
    logs = run.logs
    for name in ("state", "q_desired", "v_desired", "actuation", "dmp_params", "mode",
                 "tau_external", "query_used"):
        assert np.all(np.isfinite(logs[name][1])), f"{run.name}: {name} is not finite"
    t, q_desired = logs["q_desired"]
    np.testing.assert_allclose(np.diff(t), STEP, atol=1e-9)
    if t_final is not None:
        assert run.metrics["sim_time_s"] == pytest.approx(t_final)
    q = logs["state"][1][:7]
    mode = logs["mode"][1][0]
    step = float(np.abs(np.diff(q_desired, axis=1)).max())
    return t, q, q_desired, mode, step


# ------------------------------------------------------------------ 1. a push 10x the usual


def test_push_far_above_the_threshold(trained, push_x10):
    scene = trained.scene
    m = push_x10.metrics
    t, q, q_desired, mode, step = _check_loop(push_x10)
    # LOW once (measured at 0.618 s, 18 ms after the push starts), released once (1.420 s).
    assert m["mode_sequence"] == [0.0, 1.0, 0.0]
    assert 0.6 < m["t_low"][0] < 0.65 and 1.2 < m["t_release"][0] < 1.6
    # The estimated external torque is far above the 8 N m threshold (measured 136 N m).
    assert m["peak_tau_ext_nm"] > 110.0
    # The plant gets the clamped actuation: within the effort limits at every sample
    # (measured peak 0.42 of the limit, joint 6: the LOW stiffness does not fight the push, so
    # the clamp is not even reached).
    limits = scene.plant.GetEffortUpperLimits()
    u = push_x10.logs["actuation"][1]
    assert np.all(np.abs(u) <= limits[:, None] * (1 + 1e-12))
    assert m["peak_effort_ratio"] < 0.51  # measured 0.423
    # Continuous command: max |q_desired step| = 17.7 mrad per 1 ms (at 0.692 s, in LOW: the DMP
    # is held at the measured configuration, which the 200 N push moves fast). In HIGH (the
    # DMP restarted on release from the still-moving arm): measured 4.0 mrad per ms.
    assert step < 0.022  # measured 17.7 mrad
    high = (mode[1:] < 0.5) & (mode[:-1] < 0.5)
    assert np.abs(np.diff(q_desired, axis=1))[:, high].max() < 0.0049  # measured 4.01 mrad
    # The push moves the grasp point 0.85 m and the joints up to 7.5x their velocity limits
    # (Drake does not enforce velocity limits; logged as peak_speed_ratio).
    assert 0.67 < m["push_displacement_m"] < 1.02  # measured 0.846 m
    assert m["peak_speed_ratio"] > 6.2  # measured 7.53
    # After the release the arm still grasps, from the right (measured: grasp at 4.44 s,
    # 0.2 mm grasp-point error, no primitive switch).
    assert m["grasped"]
    assert m["t_grasp"] < 5.4 and m["grasp_error_m"] < 2.7e-4  # measured 4.44 s, 0.221 mm
    assert m["final_primitive"] == isw.RIGHT


# ------------------------------------------------------------------ 2. a push that never ends


def test_push_that_never_ends(trained):
    scene, model = trained.scene, trained.model
    # The usual same-side push, on from 0.6 s until after the end of the 3 s simulation.
    push = isw.make_push(t_start=0.6, duration=10.0, force_W=[0.0, -20.0, 8.0])
    run = isw.simulate(scene, model, p_start=isw.scenario_start(scene), pushes=[push],
                       name="push_never_ends", max_time=3.0)
    m = run.metrics
    t, q, q_desired, mode, step = _check_loop(run, t_final=3.0)
    # LOW at 0.647 s and for the rest of the run; no grasp (final error 1.1 m from the grasp).
    assert m["mode_sequence"] == [0.0, 1.0]
    assert m["t_release"] == [] and not m["grasped"]
    assert not push_never_grasped_closed(run)
    assert m["final_error_m"] > 0.92  # measured 1.11 m
    # The DMP is held at the measured configuration (restarted from q every step): in LOW
    # max |q_desired - q| = 8.1 mrad (one step of the pushed arm's motion); at rest under the
    # steady push at the end, where the arm still creeps: measured 0.11 mrad over the last 0.5 s.
    low = mode > 0.5
    assert np.abs(q_desired - q)[:, low].max() < 0.0097  # measured 8.06 mrad
    end = t > 2.5
    assert np.all(mode[end] > 0.5)
    assert np.abs(q_desired - q)[:, end].max() < 1.3e-4  # measured 0.108 mrad
    # Continuous command: measured max |q_desired step| 8.1 mrad per 1 ms.
    assert step < 0.0097  # measured 8.06 mrad
    assert m["peak_effort_ratio"] < 0.21  # measured 0.175


def push_never_grasped_closed(run):
    return bool(np.any(run.logs["gripper_closed"][1][0] > 0.5))


# ------------------------------------------------------------------ 3. a query that jumps across


def test_query_jumping_across_the_region(trained):
    scene, model = trained.scene, trained.model
    # A short hard push across the object (100 N for 0.25 s, 4x the cross-side scenario's force
    # in under half its time): the end effector crosses the object's x-z plane in LOW, the
    # selector switches to the left primitive and the held query jumps from one side's region
    # to the other's.
    push = isw.make_push(t_start=0.6, duration=0.25, force_W=[0.0, 100.0, 0.0])
    run = isw.simulate(scene, model, p_start=isw.scenario_start(scene), pushes=[push],
                       name="query_jump", max_time=8.0)
    m = run.metrics
    t, q, q_desired, mode, step = _check_loop(run)
    assert m["mode_sequence"] == [0.0, 1.0, 0.0]
    assert m["primitive_switches"] == 1 and m["final_primitive"] == isw.LEFT
    assert m["final_active"] == isw.LEFT
    used = run.logs["query_used"][1]
    y_O = used[1] - scene.p_WO[1]
    assert y_O[0] < -0.2 and y_O[-1] > 0.0  # the clamped query went from right to left
    # Continuous and bounded command: measured max |q_desired step| 6.3 mrad per 1 ms (in LOW,
    # following the pushed arm); the switch of primitive and the restart on release make no
    # jump (the DMP starts from the measured configuration).
    assert step < 0.0076  # measured 6.26 mrad
    assert np.max(np.abs(run.logs["v_desired"][1])) < 6.6  # measured 5.49 rad/s
    # Grasped from the left (measured at 3.71 s, 0.46 mm error).
    assert m["grasped"] and m["grasp_error_m"] < 5.6e-4 and m["t_grasp"] < 4.5  # measured 0.460 mm, 3.71 s


# ------------------------------------------------------------------ 4. GPR variance spikes


def test_far_query_variance_on_the_iiwa(trained, push_x10):
    """The 10x push carries the end effector 0.85 m, far outside the training region."""
    model = trained.model
    logs = push_x10.logs
    raw, used = logs["query"][1], logs["query_used"][1]
    active = logs["active"][1][0].astype(int)
    # The query is clamped to the side's region + margin before the GPR: the logged
    # 'variance' (normalized, at the clamped query) stays small (measured max 0.006) and the
    # plan stays that of the nearest demonstrated starts ...
    assert np.nanmax(logs["variance"][1][0]) < 0.0073  # measured 0.00603
    # ... so the far query is detectable from the logged raw query instead: its normalized
    # variance reaches 0.62 (> 0.5) while the clamp moves it by up to 0.46 m.
    k = np.arange(0, raw.shape[1], 10)
    raw_variance = np.array([model.mpgs[active[i]].normalized_variance(raw[:, i]) for i in k])
    assert np.all(np.isfinite(raw_variance))
    assert raw_variance.max() > 0.5
    assert np.abs(raw - used).max() > 0.37  # measured 0.455 m
    assert raw_variance[:np.searchsorted(logs["query"][0][k], 0.6)].max() < 0.0015  # before the push; measured 0.00122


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
