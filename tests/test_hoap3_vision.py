"""drake_dmp.experiments.hoap3_vision (paper Sec. 3.2) at a small size: 30 demonstrations on a
2 x 4 x 4 lattice of the full training box (6 cm apart), N chosen by leave-one-out over {6, 10}.

Every bound below is about 1.2 x the value measured with this configuration (seeded, so the
runs are deterministic up to floating-point differences between machines); the measured
values are given beside each assert.
"""

import dataclasses
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from drake_dmp.experiments import hoap3_vision as hv
from drake_dmp.loo import choose_n_basis
from drake_dmp.robots import hoap3_arm_limits
from drake_dmp.systems.sources import ObjectMotionConfig

REPO = Path(__file__).resolve().parents[1]


def small_config(**changes) -> hv.Hoap3VisionConfig:
    config = hv.Hoap3VisionConfig(
        lattice_shape=[2, 4, 4], n_demos=30, loo_n_basis=[6, 10], loo_approximation=False,
        compare_filters=False, compare_hyperparams_from="", accuracy_spacing=0.02,
        walking=hv.WalkingConfig(object_W=[0.36, -0.24, 0.44]),
        faults=hv.FaultConfig(compare_without_gate=False))
    return dataclasses.replace(config, **changes)


@pytest.fixture(scope="module")
def setup():
    setup = hv.prepare(small_config())
    setup.run_loo()
    return setup


def frame_steps(log: dict, period: float, peaks=None) -> dict:
    """The steps of the commanded velocity and acceleration at the camera frames k >= 1 (where the
    GPR's new goal, duration and weights reach the DMP; drake_dmp.analysis.steps_at_events),
    relative to ``peaks`` = (peak |v_desired|, peak |a_desired|) (default: the run's own):
    ``v_max``, ``v_mean``, ``a_max``, ``a_mean`` over the frames."""
    from drake_dmp.analysis import steps_at_events

    peak_v, peak_a = (np.abs(log["v_desired"]).max(), np.abs(log["a_desired"]).max()) if peaks is None else peaks
    v, a = steps_at_events(log["t"], log["v_desired"], period), steps_at_events(log["t"], log["a_desired"], period)
    return {"v_max": v["max_at_events"] / peak_v, "v_mean": v["mean_at_events"] / peak_v,
            "a_max": a["max_at_events"] / peak_a, "a_mean": a["mean_at_events"] / peak_a}


def test_steps_at_events_sees_a_jump_and_not_a_ramp():
    from drake_dmp.analysis import steps_at_events

    t = np.arange(0, 0.9995, 0.001)  # 0 .. 0.999 s
    ramp = np.column_stack([2.0 * t, -t])  # continuous: 2 mrad per sample everywhere
    out = steps_at_events(t, ramp, 0.1)
    assert out["events"] == 9  # frames k = 1..9 inside [0, 1)
    assert out["max_at_events"] == pytest.approx(0.002) and out["max_between_events"] == pytest.approx(0.002)
    jumps = ramp + 0.05 * np.floor(t / 0.1 + 1e-9)[:, None]  # +50 mrad at every frame
    out = steps_at_events(t, jumps, 0.1)
    assert out["max_at_events"] == pytest.approx(0.052) and out["mean_at_events"] == pytest.approx(0.052)
    assert out["max_between_events"] == pytest.approx(0.002)
    with pytest.raises(ValueError, match="x must be"):
        steps_at_events(t, ramp[:-1], 0.1)


# ------------------------------------------------------------------------------ config


def _scenario():
    from drake_dmp.cli import hoap3_vision

    return hoap3_vision


def test_yaml_config_quick_is_the_default_and_full_loads():
    scenario = _scenario()
    quick = scenario.load_config(full=False)
    full = scenario.load_config(full=True)
    assert quick == hv.Hoap3VisionConfig()
    assert full == hv.Hoap3VisionConfig.full()
    quick.validate()
    full.validate()
    with pytest.raises(ValueError, match="behaviours"):
        small_config(behaviours=["static", "dance"]).validate()
    with pytest.raises(ValueError, match="n_demos"):
        small_config(n_demos=33).validate()
    with pytest.raises(ValueError, match="hyperparams_from"):
        small_config(hyperparams_from="tau").validate()


def test_config_round_trips_through_the_saved_result_dict():
    for config in (hv.Hoap3VisionConfig(), small_config(behaviours=["static"], query_filter_time_constant=0.02)):
        assert hv.config_from_dict(dataclasses.asdict(config)) == config
    assert hv.load_config() == hv.Hoap3VisionConfig()


def test_metrics_are_pure_functions_of_the_logs():
    # frame_indices, path_distance and resample_by_arc_length moved to drake_dmp.analysis
    # (tests/test_analysis.py); the experiment uses those.
    from drake_dmp import analysis
    from drake_dmp.experiments.hoap3_vision import behaviours, figures, metrics

    assert metrics.frame_indices is figures.frame_indices is analysis.frame_indices
    assert behaviours.path_distance is analysis.path_distance
    assert metrics.round_floats({"a": 1.234567, "b": 3, "c": "x"}, 2) == {"a": 1.23, "b": 3, "c": "x"}


# ------------------------------------------------------------------------------ demonstrations


def test_demonstrations_are_seeded_human_like_reaches_through_one_ik(setup):
    c = setup.config
    assert len(setup.demos) == 30 and setup.targets.shape == (30, 3)
    targets, demos = hv.make_demonstrations(c, theta_start=setup.theta_start, theta_rest=setup.theta_rest)
    np.testing.assert_array_equal(targets, setup.targets)
    np.testing.assert_array_equal(demos[7].theta_measured, setup.demos[7].theta_measured)
    lim = hoap3_arm_limits("right")
    assert np.all(setup.targets >= setup.box_lo - c.end_point_jitter - 1e-12)
    assert np.all(setup.targets <= setup.box_hi + c.end_point_jitter + 1e-12)
    noise = []
    for d in setup.demos:
        # One IK: exact start and end, the same start configuration, inside the joint ranges.
        np.testing.assert_allclose(hv.fk_right(d.theta[[0, -1]]), [setup.start, d.target], atol=1e-9)
        np.testing.assert_allclose(d.theta[0], setup.theta_start, atol=1e-9)
        np.testing.assert_allclose(hv.fk_right(d.theta), d.p, atol=1e-9)
        assert np.all(d.theta >= lim[:, 0]) and np.all(d.theta <= lim[:, 1])
        # Duration: nominal x (1 +- duration_jitter), sampled at sample_rate.
        dist = np.linalg.norm(d.target - setup.start)
        nominal = c.duration_offset + c.duration_per_metre * dist
        assert nominal * (1 - c.duration_jitter) - c.dt <= d.duration <= nominal * (1 + c.duration_jitter) + c.dt
        # Bounded, smooth deviation from the straight line: at most arc + random + along.
        e = (d.target - setup.start) / dist
        rel = d.p - setup.start
        perp = rel - np.outer(rel @ e, e)
        bound = (c.arc_fraction + c.deviation_fraction) * dist
        assert np.max(np.linalg.norm(perp, axis=1)) <= bound * (1 + 1e-9)
        # At rest at both ends (velocity from the hand path).
        v = np.diff(d.p, axis=0) / c.dt
        assert np.linalg.norm(v[0]) < 5.9e-6 and np.linalg.norm(v[-1]) < 5.9e-6  # measured 4.8e-6 m/s
        noise.append(d.theta_measured - d.theta)
    noise = np.concatenate(noise)
    assert np.std(noise) == pytest.approx(c.joint_noise_std, rel=0.02)
    # The queries are what vision sees: p + e(p) + one frame of noise.
    residual = setup.queries_vision - setup.vision_error.estimate(setup.targets)
    assert np.std(residual) == pytest.approx(setup.vision_config.noise_std, rel=0.2)  # measured -16%
    assert np.linalg.norm(setup.vision_error(setup.targets), axis=1).mean() == pytest.approx(0.018, rel=0.15)  # +12%
    np.testing.assert_array_equal(setup.db_true.queries, setup.targets)


def test_leave_one_out_chooses_n_by_the_tolerance_rule(setup):
    out, logs = hv.training_and_loo(setup)
    # The figures' demonstrations come back from the log group exactly.
    from drake_dmp.experiments.hoap3_vision.figures import demos_from_log
    back = demos_from_log(logs["training"])
    assert len(back) == len(setup.demos)
    for d, b in zip(setup.demos, back):
        np.testing.assert_array_equal(b.p, d.p)
        np.testing.assert_array_equal(b.theta_measured, d.theta_measured)
        np.testing.assert_array_equal(b.t, d.t)
    loo = out["loo"]
    assert loo["n_basis"] == [6, 10]
    assert out["n_basis_used"] == loo["chosen_n_basis"] == setup.chosen_n_basis()
    assert loo["chosen_n_basis"] == choose_n_basis(loo["n_basis"], loo["score_cartesian_mm"], tolerance=0.05)
    assert all(0 < s < 7.3 for s in loo["score_cartesian_mm"])  # measured 6.06, 6.07 mm


# ------------------------------------------------------------------------------ behaviours


def test_accuracy_map_learns_the_systematic_vision_error(setup):
    out, logs = hv.accuracy_map(setup)
    cases = out["cases"]
    vision = out["vision_systematic_error_mm"]["mean"]
    # Measured: learned 6.3 mm, not learned 17.9 mm, vision 18.6 mm (systematic 18.2), GPR alone 4.0 mm.
    assert cases["learned"]["mean_mm"] < 0.421 * cases["not_learned"]["mean_mm"]  # measured 0.351 x
    assert cases["not_learned"]["mean_mm"] == pytest.approx(vision, rel=0.046)  # measured -3.8%
    assert cases["no_vision"]["mean_mm"] < cases["learned_noise_free"]["mean_mm"] < cases["learned"]["mean_mm"]
    assert cases["learned"]["mean_mm"] < 7.6  # measured 6.29 mm


def test_static_object_reached_like_the_nearest_demonstrations(setup):
    out, logs = hv.static_object(setup)
    assert out["inside_box"]
    assert out["final_error_mm"] < 4.2  # measured 3.49 mm; the vision estimate is 13-18 mm off
    assert out["final_vision_error_mm"] > 4.3 * out["final_error_mm"]  # measured 18.0 mm = 5.17 x
    # The goal filter smooths the command at the camera frames, where the GPR's goal, duration
    # and weights change with the vision noise: against the same reach without it (measured mean
    # acceleration step at the frames 0.097 vs 0.345 of the peak, velocity step 0.0049 vs 0.0114).
    period = setup.vision_config.period
    unfiltered = hv.simulate_arm(setup, motion=ObjectMotionConfig(waypoints=[out["object"]], times=[0.0]),
                                 goal_filter_time_constant=0.0)
    filtered, baseline = frame_steps(logs["static"], period), frame_steps(unfiltered.arrays(), period)
    assert filtered["a_mean"] < 0.117 and filtered["v_max"] < 0.032  # measured 0.097, 0.026
    assert baseline["a_mean"] > 2.8 * filtered["a_mean"]  # measured 3.54 x
    assert baseline["v_mean"] > 1.6 * filtered["v_mean"]  # measured 2.35 x
    assert out["path_distance_to_nearest_mm"] < 0.391 * out["path_distance_to_farthest_mm"]  # measured 0.325 x


def test_smoothness_metrics_fail_for_the_no_filter_baseline(setup):
    """The metrics that replace the q_desired-step ratio (which was 1.000 for any design): the
    no-filter design fails them, the goal filter alone fails the acceleration limit (it smooths g,
    not tau and w), goal filter + query low-pass passes all (static reach of 3.2b, same seeds)."""
    from drake_dmp.experiments.hoap3_vision.behaviours import smoothness_by_design
    from drake_dmp.experiments.hoap3_vision.metrics import reach_metrics

    c, period = setup.config, setup.vision_config.period
    motion = ObjectMotionConfig(waypoints=[c.static_object], times=[0.0])
    designs = {"goal_filter": {}, "no_filter": dict(goal_filter_time_constant=0.0),
               "goal_and_query_filter": dict(query_filter_time_constant=0.05)}
    metrics = {name: reach_metrics(hv.simulate_arm(setup, motion=motion, **kw), c.time_step, period=period)
               for name, kw in designs.items()}
    verdict = smoothness_by_design(metrics, c.smoothness)
    none, goal, both = verdict["no_filter"], verdict["goal_filter"], verdict["goal_and_query_filter"]
    # Measured (small setup; no filter, goal filter, both): a step / peak 1.14, 1.01, 0.050; v step /
    # peak 0.034, 0.026, 0.0068; RMS jerk vs no filter 1, 0.40, 0.034; a step over between 37, 6.9, 0.94.
    assert not none["smooth"] and not none["acceleration_ok"] and not none["jerk_ok"] and not none["velocity_ok"]
    assert none["acceleration_step_over_peak"] > 3 * c.smoothness.acceleration_step_over_peak
    assert not goal["acceleration_ok"] and goal["jerk_ok"]
    assert both["smooth"] and both["acceleration_step_over_peak"] < 0.4 * c.smoothness.acceleration_step_over_peak
    assert both["rms_jerk_vs_baseline"] < 0.1
    # The same numbers at a continuous command and at a jumping one: over the steps between frames.
    assert metrics["goal_and_query_filter"]["acceleration_step_over_between"] < 1.5
    assert metrics["no_filter"]["acceleration_step_over_between"] > 10


def test_moving_object_adapts_without_jumps_and_ends_on_the_object(setup):
    out, logs = hv.moving_object(setup)
    g = out["variants"]["goal_filter"]
    assert out["object_travel_mm"] > 100
    assert out["original_plan_final_error_mm"] > 106  # the plan made at the start would miss it: 128 mm
    assert g["final_error_mm"] < 7.7  # measured 6.37 mm
    # No jumps: the goal filter smooths the command at the camera frames against the same reach
    # without it (measured mean acceleration step 0.095 vs 0.292 of the peak, velocity 0.0035 vs 0.0057).
    period = setup.vision_config.period
    unfiltered = hv.simulate_arm(setup, motion=setup.config.moving, goal_filter_time_constant=0.0)
    filtered, baseline = frame_steps(logs["moving"], period), frame_steps(unfiltered.arrays(), period)
    assert filtered["a_mean"] < 0.115 and filtered["v_max"] < 0.023  # measured 0.095, 0.0193
    assert baseline["a_mean"] > 2.48 * filtered["a_mean"]  # measured 3.07 x
    assert baseline["v_mean"] > 1.3 * filtered["v_mean"]  # measured 1.60 x
    assert g["max_q_desired_step_mrad"] < 1.92  # measured 1.59 mrad per 1 ms step
    assert g["peak_actuation_Nm"] < 0.6  # measured 0.499 N m


def test_walking_ends_inside_the_workspace_then_reaches(setup):
    out, logs = hv.walk_and_reach(setup)
    assert out["start_outside_by_mm"] > 76 and out["start_variance"] > setup.config.walking.variance_threshold  # 92 mm
    assert out["steps"] == 3  # measured 3
    assert out["inside_at_reach"] and out["inside_margin_at_reach_mm"] > 9.9  # measured 12.0 mm
    assert np.isfinite(out["t_done_s"]) and out["t_done_s"] > out["t_reach_s"]
    assert out["base_moved_during_reach_mm"] < 1.91  # the base stands while the arm reaches: 1.59 mm
    assert out["arm_deviation_while_walking_mrad"] < 2.6  # measured 2.14 mrad
    assert out["final_error_mm"] < 9.3  # measured 7.69 mm
    assert out["final_error_world_mm"] == pytest.approx(out["final_error_mm"], abs=1e-6)


def test_left_arm_mirrored_reach_ends_at_the_mirrored_target(setup):
    out, logs = hv.left_arm(setup)
    assert out["target_left"][1] == -out["target_right"][1] > 0
    assert out["database_mirror_identity_rad"] < 1e-9
    assert out["joint_mirror_deviation_rad"] < 1e-9  # the negated right-arm run
    assert out["mirror_of_right_hand_deviation_mm"] < 1e-6
    assert out["left_final_error_mm"] < 8.4  # measured 6.92 mm
    # measured 6.71 vs 32.0 mm
    assert out["accuracy_left_box_mm"]["symmetric_vision"] < 0.252 * out["accuracy_left_box_mm"]["asymmetric_vision"]


def test_vision_faults_do_not_make_the_arm_jump(setup):
    out, logs = hv.vision_faults(setup)
    f = out["faults"]
    assert f["same_noise_as_reference_until_first_fault"] and f["first_fault_s"] > 0.33  # measured 0.401 s
    assert f["frames_dropped"] >= len(setup.config.faults.dropped_frames)
    assert 10 <= f["frames_dropped"] <= 14  # measured 12 (9 scheduled)
    assert f["frames_outlier"] == 3 and f["frames_rejected"] >= f["frames_outlier_not_dropped"]  # measured 3, 3
    assert f["max_q_desired_step_mrad"] < 1.36 * out["reference"]["max_q_desired_step_mrad"]  # 1.79 vs 1.59
    # No jump at the camera frames, relative to the fault-free reach's peaks: the largest velocity
    # step 1.85x the reference's (the catch-up after the burst), where the same faults without the
    # outlier gate step 4.1x more (measured 0.0357, 0.0193, 0.146 of the peak velocity).
    period = setup.vision_config.period
    ref = logs["faults_reference"]
    peaks = (np.abs(ref["v_desired"]).max(), np.abs(ref["a_desired"]).max())
    no_gate = hv.simulate_arm(setup, motion=setup.config.moving, faults=setup.config.faults,
                              vision_config=dataclasses.replace(setup.vision_config, reject_outliers=False))
    gated = frame_steps(logs["faults"], period, peaks)
    assert gated["v_max"] < 2.2 * frame_steps(ref, period, peaks)["v_max"]  # measured 1.85 x
    assert gated["v_max"] < 0.043 and gated["a_mean"] < 0.1  # measured 0.0357, 0.0832
    assert frame_steps(no_gate.arrays(), period, peaks)["v_max"] > 3.4 * gated["v_max"]  # measured 4.08 x
    assert f["final_hand_vs_reference_mm"] < 0.24  # measured 0.199 mm
    assert f["final_error_mm"] < 7.5  # measured 6.17 mm


def test_vision_dmp_chain_builder_mirrors_and_low_passes_the_estimate(setup):
    """add_vision_dmp_chain: reflection gains around the NoisyVision and the query low-pass
    before the GPR (the query port of the chain), as simulate_arm wires them for the left arm."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_dmp.systems.builders import add_arm_with_impedance_control, add_vision_dmp_chain

    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot="hoap3_left_arm", time_step=0.001)
    p_left = np.array([0.2, 0.1, -0.02])
    source = builder.AddSystem(ConstantVectorSource(p_left))
    seen = hv.MIRROR * setup.vision_error.estimate(hv.MIRROR * p_left)
    vision, query_filter, chain = add_vision_dmp_chain(
        builder, arm=arm, mpg=setup.mpg("left"), p_WO_true_port=source.get_output_port(),
        vision_config=setup.vision_config, seed=3, reflection=hv.MIRROR, query_filter_time_constant=0.05,
        initial_query=seen, sampled=False)
    diagram = builder.Build()
    names = {system.get_name() for system in diagram.GetSystems()}
    assert {"mirror_in", "mirror_out", "query_filter", "noisy_vision", "gpr_query", "dmp"} <= names
    assert chain.query_port.get_system() is query_filter
    context = diagram.CreateDefaultContext()
    vision.set_estimate(vision.GetMyMutableContextFromRoot(context), hv.MIRROR * seen)
    mirror_out = diagram.GetSubsystemByName("mirror_out")
    np.testing.assert_allclose(mirror_out.get_output_port().Eval(mirror_out.GetMyContextFromRoot(context)), seen)
    np.testing.assert_allclose(  # the mirrored object enters the vision
        vision.GetInputPort("p_WO_true").Eval(vision.GetMyContextFromRoot(context)), hv.MIRROR * p_left)
    query_filter.set_initial_output_value(query_filter.GetMyMutableContextFromRoot(context), seen)
    np.testing.assert_allclose(chain.query_port.Eval(query_filter.GetMyContextFromRoot(context)), seen)


# ------------------------------------------------------------------------------ report and CLI


def test_scenario_writes_the_report_sections_figures_and_logs(tmp_path):
    scenario = _scenario()
    config = tmp_path / "tiny.yaml"
    config.write_text(
        "lattice_shape: [2, 3, 3]\nn_demos: 15\nloo_n_basis: [6, 8]\nloo_approximation: false\n"
        "compare_filters: false\ncompare_hyperparams_from: ''\naccuracy_spacing: 0.03\n"
        "vision: {noise_std: 0.001}\n")
    out = tmp_path / "paper"
    result = scenario.main(["--out", str(out), "--config", str(config), "--accuracy", "--static"])
    assert set(result["hoap3_vision"]) >= {"training", "accuracy", "static", "seconds"}
    assert "moving" not in result["hoap3_vision"]
    md = (out / "report.md").read_text()
    summary = json.loads((out / "summary.json").read_text())
    keys = [s["key"] for s in summary["report"]["sections"]]
    assert keys == ["3.2a", "3.2b", "3.2c", "3.2-notes"]
    for row in ("| 3.2a | N chosen by leave-one-out | 27 |", "| 3.2c | GPR goal accuracy on a 1 cm grid | 7.3 mm",
                "| 3.2a | vision error (systematic, mean) | 1.8 cm |"):
        assert row in md
    for name in ("fig32a_training_set", "fig32b_static_object", "fig32c_accuracy_map"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 10_000
    log = np.load(out / "logs" / "3.2" / "static.npz")
    assert log["q"].shape[1] == 4 and log["t"].shape[0] == log["q"].shape[0] > 1000
    assert summary["results"]["3.2c"]["cases"]["learned"]["mean_mm"] > 0
    assert summary["results"]["3.2b"]["log"] == "logs/3.2/static.npz"
    # The report again from the saved result, without simulating: the same sections and numbers.
    (out / "report.md").unlink()
    again = scenario.main(["--report-only", str(out)])
    assert again["hoap3_vision"]["static"]["final_error_mm"] == result["hoap3_vision"]["static"]["final_error_mm"]
    assert (out / "report.md").read_text() == md
    assert [s["key"] for s in json.loads((out / "summary.json").read_text())["report"]["sections"]] == keys


# ------------------------------------------------------------------------------ the rendered camera (3.2h)


@pytest.fixture(scope="module")
def camera_run(setup):
    """The camera behaviour at the small size: 30 rendered demonstration queries, a 4 cm
    rendered accuracy map (2 x 5 x 5 points), the static reach with and without the
    fill check (renders at 30 Hz in the loop)."""
    cam = dataclasses.replace(setup.config.camera, accuracy_spacing=0.04, behaviours=["accuracy", "static"],
                              compare_no_filter=[])
    setup.config.camera, saved = cam, setup.config.camera
    try:
        out, logs = hv.camera_behaviour(setup)
    finally:
        setup.config.camera = saved
    return out, logs, cam


def test_camera_loop_reaches_a_static_object(camera_run):
    out, logs, cam = camera_run
    s = out["static"]
    # Measured 4.1 mm: the learned accuracy of this small database (4.9 mm mean over the box, GPR
    # alone 4.0 mm) at this point, where the camera's estimate is 8.5 mm off; the bound is 1.2 x.
    # Without the triangulator's fill check the hand, covering part of the object in the last
    # frames before it hides it, moves the blob's centroid, and the reach ends measured 8.7 mm
    # off (2.1 x): the fill check is what keeps the held estimate clean.
    assert s["final_error_mm"] < 5.0
    no_check = s["variants"]["no_fill_check"]
    assert no_check["final_error_mm"] > 1.8 * s["final_error_mm"]
    # The hand hides the object at the end: invalid frames from 1.10 s on (40 of 71, measured),
    # the query then held (measured peak-to-peak 0.2 mm: the tail of the 50 ms low-pass).
    assert s["ends_invalid"] and s["frames_invalid"] >= 30 and s["first_invalid_s"] > 0.9
    assert s["hidden_at_end_from_s"] == s["first_invalid_s"]  # one run of invalid frames, to the end
    from drake_dmp.experiments.hoap3_vision.camera import invalid_bursts
    assert invalid_bursts([1, 0, 0, 1, 0, 0, 0], [0, 1, 2, 3, 4, 5, 6]) == {
        "frames": 7, "frames_invalid": 5, "longest_invalid_burst": 3, "ends_invalid": True, "hidden_at_end_from_s": 4.0}
    run = logs["camera_static"]
    held = run["t"] > s["first_invalid_s"] + 0.1
    assert np.ptp(run["query"][held], axis=0).max() < 5e-4
    assert s["smoothness"] == {}  # no baseline in this run: no verdict


def test_camera_accuracy_rows_and_summary_keys(camera_run, tmp_path):
    from drake_dmp.experiments.hoap3_vision.report_camera import camera_summary, write_camera_section
    from drake_dmp.report import Report

    out, logs, cam = camera_run
    a = out["accuracy_mm"]
    assert set(a) == {"learned", "not_learned", "recalibrated", "gpr_alone"}
    assert set(out["systematic_error_mm"]) == {"mean", "max"} and out["ms_per_frame"] > 0
    # Measured (4 cm grid, 50 points, 30 demonstrations): learned 4.9, not learned 8.5,
    # recalibrated 16.7, GPR alone 4.0 mm; systematic error 7.2 mm mean, 19.6 mm max (seed 0).
    assert a["gpr_alone"] < a["learned"] < 0.75 * a["not_learned"]
    assert a["recalibrated"] > a["not_learned"]  # the learned correction is the old calibration's
    assert 5.0 < out["systematic_error_mm"]["mean"] < 12.0 and out["systematic_error_mm"]["max"] > 10.0
    # Rendered vs the exact geometry (sphere image centre, believed rig): pixels only.
    assert out["training"]["rendered_vs_geometry_mm"]["mean"] < 1.3  # measured 1.08 mm at 160 x 120
    report = Report(tmp_path, title="t")
    c = dataclasses.replace(hv.Hoap3VisionConfig(), camera=cam)
    write_camera_section(report, c, out, logs, {"box_lo": np.zeros(3), "box_hi": np.ones(3)})
    assert report.results["3.2"]["camera"] == camera_summary(out)
    assert set(report.results["3.2"]["camera"]) >= {"accuracy_mm", "systematic_error_mm", "ms_per_frame",
                                                    "static_final_error_mm", "static_realtime_factor"}
    assert report.results["3.2h"]["accuracy_mm"] == a


def test_camera_config_is_checked():
    with pytest.raises(ValueError, match="recalibration_seed"):
        small_config(camera=hv.CameraConfig(recalibration_seed=0)).validate()
    with pytest.raises(ValueError, match="behaviours"):
        small_config(camera=hv.CameraConfig(behaviours=["static", "juggle"])).validate()
    with pytest.raises(ValueError, match="distractor_times"):
        small_config(camera=hv.CameraConfig(distractor_times=[0.9, 0.5])).validate()
    with pytest.raises(ValueError, match="compare_no_filter"):
        small_config(camera=hv.CameraConfig(compare_no_filter=["walking"])).validate()
    full, quick = hv.load_config(full=True), hv.load_config()
    assert full.camera.accuracy_spacing == 0.01 and quick.camera.accuracy_spacing == 0.02
