"""The paper's Sec. 3.3 experiment (drake_dmp.experiments.iiwa_switching) at a small size, on the grasp station.

Small size: 2 x 24 demonstrations (a 2 x 4 x 3 start grid per side instead of 4 x 6 x 3), N = 10, a campaign of
one cross-side run and one push-free run for the paper's scheme and the restarted single DMP, one demonstration
replayed in the contact simulation. Values measured at this size (Drake 1.51, numpy 2.4) for the bounds below:
every demonstration clears the object (7.0 mm gripper clearance, 34.6 mm arm links, 24.9 mm robot-table) and the
fingers straddle it at the end of all 48 (both pads 20.0 mm from it); push-free: the gripper closes at 3.2 s and
the object is held 10 cm up; cross-side run 0 of the campaign's seed 2 (a guided push up, across until the push point
is across_m beyond the object's x-z plane, then down on the other side): the paper's scheme switches to the other
side's primitive and grasps, the restarted single DMP sweeps back through the object (knocked). The runs are seeded.
The accounting (pushed_into, crossed, the campaign's counts) is checked on synthetic logs at the end.
"""

import copy
import dataclasses
import functools
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from drake_dmp.experiments import iiwa_switching as isw
from drake_dmp.experiments.iiwa_switching.config import CampaignConfig
from drake_dmp.experiments.iiwa_switching.metrics import CAMPAIGN_CAUSES
from drake_dmp.report import Report
from drake_dmp.results import load_result, save_result
from drake_dmp.station import load_scenario

REPO = Path(__file__).resolve().parents[1]

SMALL = isw.IiwaSwitchingConfig(grid_shape=[2, 4, 3], n_basis=[10], processes=0, campaign=CampaignConfig(
    variants=["generalized", "single_restart"], cross_side_runs=1, same_side_runs=0, no_push_runs=1, demo_replays=1))
MIRROR = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])  # joint signs mirroring y


def _object_moved_to(scenario, p_WO, *, height):
    """A copy of ``scenario`` with the object's centre at ``p_WO`` and the pedestal under it."""
    moved = copy.deepcopy(scenario)
    for directive in moved.directives:
        if directive.add_model is not None and directive.add_model.name == "object":
            directive.add_model.default_free_body_pose["object"].translation = np.asarray(p_WO, dtype=float)
        if directive.add_weld is not None and directive.add_weld.child == "table::table":
            directive.add_weld.X_PC.translation = np.asarray(p_WO, dtype=float) - [0.0, 0.0, 0.5 * height]
    return moved


@functools.lru_cache(maxsize=1)
def _small_scene():
    return isw.Scene(SMALL)


@pytest.fixture(scope="module")
def trained():
    return isw.train(SMALL)


@pytest.fixture(scope="module")
def result(trained):
    lines = []
    return isw.run(SMALL, progress=lines.append, training=trained), lines


def _record(result, family, variant):
    (record,) = [r for r in result.numbers["runs"] if r["family"] == family and r["variant"] == variant]
    return record


# ------------------------------------------------------------------ the demonstrations


def test_demonstrations_straddle_the_object_without_touching_it(trained, result):
    scene, c = trained.scene, trained.scene.config
    # Mirror-symmetric grasp postures, the approach within the cone, the fingers closing horizontally.
    np.testing.assert_allclose(scene.grasp_postures[isw.LEFT], MIRROR * scene.grasp_postures[isw.RIGHT], atol=1e-4)
    for side, direction in ((isw.RIGHT, [0, 1, 0]), (isw.LEFT, [0, -1, 0])):
        q = scene.grasp_postures[side]
        assert np.degrees(np.arccos(scene.approach_axes[side] @ direction)) <= c.approach_angle_deg + 1e-3
        assert abs(scene.kin.frame_axis(q, axis=(0.0, 1.0, 0.0))[2]) < 1e-9  # the closing axis is horizontal
        np.testing.assert_allclose(scene.kin.fk(q), scene.grasp_point, atol=1e-9)
    for side, demos in enumerate(trained.demos):
        for d in demos:
            np.testing.assert_allclose(d.q[-1], scene.grasp_postures[side], atol=1e-8)
            assert np.sign(d.start[1] - scene.p_WO[1]) == isw.side_sign(side)
    check = result[0].numbers["demonstrations"]["check"]
    geometry, replays = check["geometry"], check["replays"]
    assert geometry["n"] == 48 and geometry["straddle"] == 48
    assert geometry["touch_object_arm"] == geometry["touch_object_gripper"] == geometry["touch_table"] == 0
    assert geometry["min_object_gripper_m"] > 0.005  # measured 7.0 mm (the palm at the end of the approach)
    assert replays["n"] == 1 and replays["touched_object"] == 0 and replays["straddle"] == 1
    assert replays["max_object_displacement_m"] < 1e-4  # measured 1.4e-5 m: the object stands still


def test_the_demonstration_check_sees_a_demonstration_through_the_object(trained):
    """The check can fail: the same demonstration with the object moved onto its path touches it."""
    from drake_dmp.experiments.iiwa_switching.demo_check import check_demonstrations

    scene = trained.scene
    demo = trained.demos[isw.RIGHT][0]
    k = len(demo.q) // 2
    p_mid = scene.kin.fk(demo.q[k])  # the grasp point half-way: the object's centre there
    moved = isw.Scene(scene.config, scenario=_object_moved_to(scene.scenario, p_mid, height=scene.object.height))
    out = check_demonstrations(moved, [[demo]], step=5)
    assert out["touch_object_gripper"] == 1 and out["min_object_gripper_m"] < 0.0


# ------------------------------------------------------------------ the campaign


def test_pushes_are_seeded_shared_by_the_variants_and_cross_the_threshold(trained):
    switcher = SMALL.switcher
    a = isw.sample_run(trained.scene, trained.model, "cross_side", 0, switcher=switcher)
    b = isw.sample_run(trained.scene, trained.model, "cross_side", 0, switcher=switcher)
    np.testing.assert_array_equal(a.p_start, b.p_start)
    assert a.pushes == b.pushes and len(a.pushes) == 3  # up, across, down
    assert a.pushes[0].force_W[2] > 0 and a.pushes[2].force_W[2] < 0
    assert np.sign(a.pushes[1].force_W[1]) == -isw.side_sign(a.side)  # towards the other side
    # Sized by distance: the push ends once its point is across_m beyond the object's x-z plane (its duration: the
    # timeout), the down leg follows its end; same-side pushes end at their time.
    towards = -isw.side_sign(a.side)
    assert a.pushes[1].ends_at_plane and a.pushes[1].end_normal_W == [0.0, towards, 0.0]
    assert 0.15 <= a.across_m <= 0.30 and a.pushes[1].end_offset == pytest.approx(towards * trained.scene.p_WO[1] + a.across_m)
    assert a.pushes[2].follows_previous and not a.pushes[0].ends_at_plane and not a.pushes[2].ends_at_plane
    same = isw.sample_run(trained.scene, trained.model, "same_side", 0, switcher=switcher)
    assert same.across_m == 0.0 and not any(p.ends_at_plane or p.follows_previous for p in same.pushes)
    assert a.planned_torque_nm[0] >= SMALL.campaign.threshold_margin * switcher.threshold_high - 1e-9
    specs = isw.campaign_specs(SMALL)
    assert [(s["family"], s["variant"], s["keep_logs"]) for s in specs] == [
        ("cross_side", "generalized", True), ("cross_side", "single_restart", True),
        ("no_push", "generalized", False), ("no_push", "single_restart", False)]
    assert len(isw.campaign_specs(isw.IiwaSwitchingConfig.full())) == 4 * (100 + 25 + 10)


def test_the_controller_and_the_station_connect_by_port_names_and_grasp(trained):
    """One cross-side run as the experiment builds it -- ``make_station(scenario)`` and ``make_dmp_controller``
    connected by ``connect_by_name`` only, the pushes on ``applied_spatial_force`` -- grasps; every port the
    controller needs finds its partner on the station by its name alone."""
    from pydrake.systems.framework import DiagramBuilder

    from drake_dmp.controller import connect_by_name
    from drake_dmp.experiments.iiwa_switching.loop import noise_seed

    scene, model, c = trained.scene, trained.model, trained.scene.config
    run = isw.sample_run(scene, model, "cross_side", 0, switcher=c.switcher)
    seed = noise_seed(scene, "cross_side", 0)
    new = isw.simulate(scene, model, p_start=run.p_start, q_start=run.q_start, pushes=run.pushes, noise_seed=seed)
    assert new.metrics["cause"] == "success"
    builder = DiagramBuilder()  # the names alone connect the two diagrams: every controller port finds its partner
    names = connect_by_name(builder, builder.AddSystem(_fresh_controller(scene, model, run)),
                            builder.AddSystem(_fresh_station(scene)))
    assert sorted(names) == sorted(["iiwa.feedforward_torque", "wsg.position", "iiwa.position_measured",
                                    "iiwa.velocity_estimated", "iiwa.torque_external"])


def _fresh_controller(scene, model, run):
    from drake_dmp.controller import make_dmp_controller
    from drake_dmp.experiments.iiwa_switching.loop import controller_config
    from drake_dmp.station import make_arm_control_plant

    return make_dmp_controller(controller_config(scene, p_start=run.p_start, q_start=run.q_start,
                                                 variant="generalized"), mpgs=model.mpgs,
                               control_plant=make_arm_control_plant(scene.scenario), query_bounds=model.query_bounds)


def _fresh_station(scene):
    from drake_dmp.station import make_station

    return make_station(scene.scenario)


def test_a_push_free_run_grasps(result):
    """With the inexact observer model (link masses +-10 %, the gripper's mass unknown, 0.5 N m torque noise) the
    switcher never switches without a push (the peak ||tau_ext|| estimate, the lifted object's weight included, stays
    below the 4 N m release threshold: measured 2.5 N m) and switches on the push (next test)."""
    res = result[0]
    arm = load_scenario(SMALL.scenario).arm
    assert arm.control_model.link_mass_error == 0.1 and not arm.control_model.gripper_mass_known
    assert arm.torque_noise.std == 0.5
    for variant in ("generalized", "single_restart"):
        r = _record(res, "no_push", variant)
        assert r["cause"] == "success" and not r["triggered"]  # no false switch
        assert r["peak_tau_ext_nm"] < 4.0
        o = r["outcome"]
        assert o["max_height"] > 0.09 and o["max_held_time"] >= 1.0 - 0.005  # lifted 9.9 cm, held 1 s
        assert o["forbidden_contact"] == 0.0 and o["displacement_before_close"] < 1e-3
        assert 2.5 < r["t_close"] < 4.5  # measured 3.2 s


def test_a_cross_side_push_the_paper_grasps_and_the_single_dmp_knocks(result):
    res = result[0]
    g, s = _record(res, "cross_side", "generalized"), _record(res, "cross_side", "single_restart")
    assert g["pushes"] == s["pushes"] and g["p_start"] == s["p_start"]  # the same push
    assert g["triggered"] and s["triggered"] and g["crossed"] and s["crossed"]
    assert g["push_reached_plane"] and s["push_reached_plane"]  # the push ended with its point across, not by timeout
    assert g["across_at_push_end_m"] > 0.15 and not g["pushed_into"] and not s["pushed_into"]
    assert g["cause"] == "success" and g["primitive_switches"] >= 1 and g["final_active"] != g["start_side"]
    assert s["cause"] in ("knocked", "collided") and s["primitive_switches"] == 0  # measured: knocked


def test_the_summary_keys(result):
    numbers = result[0].numbers
    camp = numbers["campaign"]
    assert set(camp) == {"generalized", "single_restart"}
    for variant, e in camp.items():
        for entry in (e, e["same_side"], e["no_push"]):
            assert {"n_runs", "n_triggered", "success_rate", "failure_causes", "n_crossed", "n_reached_plane",
                    "n_pushed_into", "success_rate_excluding_pushed_into", "pushed_into_causes"} <= set(entry)
            assert set(entry["failure_causes"]) <= set(CAMPAIGN_CAUSES) - {"success"}
            assert set(entry["pushed_into_causes"]) <= {"knocked", "collided"}
        assert e["n_runs"] == 1 and e["no_push"]["n_runs"] == 1 and e["same_side"]["n_runs"] == 0
    assert camp["generalized"]["success_rate"] == 1.0 and camp["single_restart"]["success_rate"] == 0.0
    assert sum(camp["single_restart"]["failure_causes"].values()) == 1
    assert numbers["real_time_factor"]["cpu"]["median"] > 0 and numbers["campaign_seconds"] > 0
    assert numbers["query_loop_us"]["per_sample"]["n"] >= 1


def test_the_report_is_written_from_the_result_alone(result, tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    res, lines = result
    assert any(line.startswith("[3.3] campaign") for line in lines)
    assert res.log("run.cross_side.generalized")["frames"].shape[1:] == (360, 480, 3)
    # The monitor's contact forces on the object (left, right finger, palm, other links): the successful grasp
    # squeezes it with about the gripper's squeeze force per finger and no other link ever touches it.
    forces = res.log("run.cross_side.generalized")["contact_forces"]
    squeeze = load_scenario(isw.load_config().scenario).gripper.squeeze_force
    assert forces.shape[0] == 4 and 0.5 * squeeze < forces[0].max() < 2.0 * squeeze
    assert 0.5 * squeeze < forces[1].max() < 2.0 * squeeze and forces[3].max() == 0.0
    save_result(res, tmp_path / "saved")
    texts = []
    for where, source in (("direct", res), ("loaded", load_result(tmp_path / "saved", "3.3"))):
        report = Report(tmp_path / where)
        isw.write_report(report, source)
        report.write()
        texts.append((tmp_path / where / "report.md").read_text())
        for name in ("fig14_iiwa_demonstrations", "fig_iiwa_campaign", "fig_iiwa_cross_side_paths",
                     "fig_iiwa_frames_generalized", "fig_iiwa_frames_single_restart", "fig_iiwa_cross_side_signals"):
            assert (tmp_path / where / "figures" / f"{name}.png").is_file(), name
        summary = json.loads((tmp_path / where / "summary.json").read_text())
        assert summary["results"]["3.3"]["campaign"]["generalized"]["n_runs"] == 1
    assert texts[0] == texts[1]
    text = texts[0]
    # runs, triggered, hand across at the push's end (the push reached its plane), success, without pushed_into
    assert "| `single_restart` | pushed across to the other side | 1 | 1 | 1 (push reached its plane: 1) | 0 / 1 (0%) | same |" in text
    assert "does NOT hold" not in text  # 1 of 1 here
    assert "`single_restart` failed 1 of 1" in text


# ------------------------------------------------------------------ configuration and CLI


def test_config_yaml_and_validation(tmp_path):
    assert isw.load_config() == isw.IiwaSwitchingConfig()
    full = isw.load_config(full=True)
    assert full == isw.IiwaSwitchingConfig.full() and full.campaign.cross_side_runs >= 100
    assert full.grid_shape == [4, 6, 3]  # the paper's 144 demonstrations in both sizes
    bad = tmp_path / "bad.yaml"
    bad.write_text("campaign:\n  cross_side_runz: 3\n")
    with pytest.raises(ValueError, match="cross_side_runz"):
        isw.load_config(bad)
    with pytest.raises(ValueError, match="variants"):
        dataclasses.replace(SMALL, campaign=CampaignConfig(variants=["sideways"])).validate()
    with pytest.raises(ValueError, match="grid_shape"):
        dataclasses.replace(SMALL, grid_shape=[2, 4]).validate()
    from drake_dmp.experiments.iiwa_switching.config import config_from_dict
    assert config_from_dict(dataclasses.asdict(SMALL)) == SMALL


def test_cli_flags_select_families():
    from drake_dmp.cli import iiwa_switching as cli

    args = cli.parse_args(["--cross-side", "--runs", "3", "--variants", "generalized,goal_only"])
    config = cli._with_options(isw.IiwaSwitchingConfig(), args)
    k = config.campaign
    assert (k.cross_side_runs, k.same_side_runs, k.no_push_runs) == (3, 0, 0)
    assert k.variants == ["generalized", "goal_only"]
    assert cli._with_options(isw.IiwaSwitchingConfig(), cli.parse_args(["--no-baseline"])).campaign.variants == [
        "generalized"]
    with pytest.raises(ValueError, match="variants"):
        cli._with_options(isw.IiwaSwitchingConfig(), cli.parse_args(["--variants", "other"]))


# ------------------------------------------------------------------ the accounting (synthetic logs)


def _logs(*, release=None, fail_at=None, t_end=5.0, across_y=0.3, push=(1.0, 2.0), moved_at_switch=0.0):
    """Logs of a right-side start (hand at y = -0.3 in O) pushed over [push) (LOW from its start until
    ``release``), the hand moving linearly to ``across_y`` during the push; a knock latched at ``fail_at``, the
    object moved ``moved_at_switch`` (m) from the push's start."""
    from drake_dmp.grasp_outcome import OUTCOME_FIELDS, OUTCOME_INDEX

    t = np.round(np.arange(0.0, t_end + 1e-9, 0.01), 6)
    n = t.size
    low = (t >= push[0]) & (t < (release if release is not None else np.inf))
    y = np.interp(t, push, [-0.3, across_y])
    p = np.tile(np.array([0.55, 0.0, 0.25])[:, None], (1, n))  # the shipped scenario's object
    p[1] += y
    force = np.zeros((3, n))
    force[1, (t >= push[0]) & (t < push[1])] = 30.0
    outcome = np.zeros((len(OUTCOME_FIELDS), n))
    outcome[OUTCOME_INDEX["displacement_before_close"], t >= push[0]] = moved_at_switch
    if fail_at is not None:
        outcome[OUTCOME_INDEX["displacement_before_close"], t >= fail_at] = 0.02
    zeros = np.zeros((1, n))
    return {"mode": (t, low[None].astype(float)), "query": (t, p), "primitive": (t, zeros), "active": (t, zeros),
            "tau_external": (t, np.zeros((7, n))), "stage": (t, zeros), "force_W": (t, force),
            "outcome": (t, outcome)}


def _metrics(logs, cause, **kwargs):
    from drake_dmp.experiments.iiwa_switching.metrics import run_metrics
    from drake_dmp.experiments.iiwa_switching.scene import make_push

    pushes = [make_push(t_start=1.0, duration=1.5, force_W=[0.0, 30.0, 0.0])]  # planned to 2.5 s, ended at 2.0
    return run_metrics(_small_scene(), logs, outcome={}, cause=cause, start_side=0, pushes=pushes, **kwargs)


def test_pushed_into_is_a_failure_latched_before_the_first_release():
    before = _metrics(_logs(release=2.5, fail_at=1.5), "knocked")
    assert before["pushed_into"] and before["campaign_cause"] == "pushed_into" and before["cause"] == "knocked"
    assert before["t_failure"] == pytest.approx(1.5) and before["t_push_end"] == pytest.approx(1.99)
    after = _metrics(_logs(release=2.5, fail_at=3.0), "knocked")  # the plan's, after the release
    assert not after["pushed_into"] and after["campaign_cause"] == "knocked"
    never_released = _metrics(_logs(fail_at=2.2, t_end=2.3), "collided")  # still LOW when it failed
    assert never_released["pushed_into"] and never_released["t_release"] == []
    # single_continue's plan runs on while pushed: its failures then are its own.
    assert not _metrics(_logs(release=2.5, fail_at=1.5), "knocked", plan_held_while_pushed=False)["pushed_into"]
    assert not _metrics(_logs(release=2.5), "success")["pushed_into"]
    # The object already moving (5 mm) when the push switched to LOW: the plan was hitting it, not the push.
    assert not _metrics(_logs(release=2.5, fail_at=1.5, moved_at_switch=0.005), "knocked")["pushed_into"]
    assert _metrics(_logs(release=2.5, fail_at=1.5, moved_at_switch=0.0005), "knocked")["pushed_into"]  # rest jitter
    # Knocked 50 ms after the switch (within PUSHED_INTO_AFTER_S = 0.1 s): the motion before the switch did it.
    assert not _metrics(_logs(release=2.5, fail_at=1.05), "knocked")["pushed_into"]
    assert _metrics(_logs(release=2.5, fail_at=1.11), "knocked")["pushed_into"]


def test_crossed_is_where_the_hand_is_at_the_push_end_with_or_without_a_release():
    released = _metrics(_logs(release=2.5), "success")
    # the push's end: its last pushed sample (1.99 s), the hand at -0.3 + 0.6 * 0.99 = 0.294 m across
    assert released["crossed"] and released["across_at_push_end_m"] == pytest.approx(0.294)
    assert released["across_at_release_m"] == pytest.approx(0.3)
    no_release = _metrics(_logs(fail_at=2.2, t_end=2.3), "collided")  # counted as not crossed before
    assert no_release["crossed"] and np.isnan(no_release["across_at_release_m"])
    short = _metrics(_logs(release=2.5, across_y=0.02), "knocked")  # within the 3 cm hysteresis: not across
    assert not short["crossed"] and short["across_at_push_end_m"] == pytest.approx(-0.3 + 0.32 * 0.99)
    ended_during_push = _metrics(_logs(fail_at=1.5, t_end=1.5), "knocked")  # at the run's end: y = 0 (over it)
    assert not ended_during_push["crossed"] and ended_during_push["t_push_end"] == pytest.approx(1.5)


def test_campaign_numbers_count_pushed_into_apart():
    from drake_dmp.experiments.iiwa_switching.metrics import campaign_numbers

    def record(cause, pushed_into=False, crossed=True, triggered=True, reached=True):
        return {"variant": "generalized", "family": "cross_side", "cause": cause, "triggered": triggered,
                "campaign_cause": "pushed_into" if pushed_into else cause, "crossed": crossed,
                "push_reached_plane": reached}

    records = ([record("success")] * 7 + [record("knocked", pushed_into=True), record("collided", pushed_into=True),
                                          record("knocked", crossed=False, reached=False),
                                          record("knocked", triggered=False)])
    e = campaign_numbers(records, ["generalized"])["generalized"]
    assert (e["n_runs"], e["n_triggered"], e["n_success"], e["n_crossed"], e["n_reached_plane"]) == (11, 10, 7, 10, 10)
    assert e["success_rate"] == pytest.approx(7 / 10)  # every triggered run counted
    assert e["n_pushed_into"] == 2 and e["success_rate_excluding_pushed_into"] == pytest.approx(7 / 8)
    assert e["failure_causes"] == {"knocked": 1, "pushed_into": 2}
    assert e["pushed_into_causes"] == {"collided": 1, "knocked": 1} and e["untriggered_causes"] == {"knocked": 1}
