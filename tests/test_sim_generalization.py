"""The paper's Sec. 3.1 experiment (the package drake_dmp.experiments.sim_generalization) at a tiny size.

Tiny size: the paper's box with a 6 cm training grid (2 x 3 x 3 = 18 reaches), a 2 cm test grid,
N in {6, 18}. Values measured at this size (numpy 2.4, scipy 1.17), for the bounds below:
goal error mean 3.71 mm, max 11.3 mm inside; 6.7 / 9.3 / 15.9 mm at 0-1 / 1-2 / 3-4 cm outside;
Cartesian trajectory error at N = 18: DMP approximation 0.10 mm, MPG 2.84 mm, RTG 5.99 mm,
goal-only baseline 26.5 mm; leave-one-out MPG 1.44 mm, RTG 15.0 mm. (At the paper's 3 cm spacing
the goal error is 0.81 mm; tests/test_paper_sizes.py checks it.) The run is seeded: the bounds
are about 1.2x the measured values, so they catch a regression in the DMP/GPR math or in the IK
without being sensitive to round-off.
"""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed

from drake_dmp import evaluation as ev
from drake_dmp import resources
from drake_dmp.experiments import sim_generalization as sg
from drake_dmp.results import load_result, save_result
from drake_dmp.experiments.sim_generalization import metrics
from drake_dmp.grids import grid_points
from drake_dmp.report import Report

REPO = Path(__file__).resolve().parents[1]
CONFIG_YAML = resources.config_path("sim_generalization")

TINY = sg.SimGeneralizationConfig(train_spacing=0.06, test_spacing=0.02, n_basis=[6, 18],
                                  timing_repeats_mpg=20, timing_repeats_rtg=2)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    import matplotlib
    matplotlib.use("Agg")
    out = tmp_path_factory.mktemp("sim31")
    report = Report(out)
    lines = []
    result = sg.run(TINY, progress=lines.append)
    assert result.section == sg.SECTION == "3.1"
    sg.write_report(report, result)
    report.write()
    save_result(result, out)
    return result.numbers, out, lines


def test_training_set(tiny):
    results, _, lines = tiny
    tr = results["training"]
    assert tr["n_reaches"] == 18 and tr["grid_shape"] == [2, 3, 3]
    assert tr["n_test_reaches"] == 4
    # Durations grow with the distance: tau really varies.
    assert tr["duration_max_s"] - tr["duration_min_s"] > 0.35  # measured 0.428 s
    # One consistent IK solution within the joint limits.
    assert tr["ik_max_residual_m"] < 1e-10  # ~0 by construction (IK tolerance): measured 2.1e-12 m
    assert tr["goal_path_independence_rad"] < 1e-8  # ~0 by construction: measured 3.4e-10 rad
    assert min(tr["joint_limit_margin_deg"]) > 10.4  # measured 12.56 deg
    assert any(line.startswith("[3.1a]") for line in lines)
    assert any(line.startswith("[3.1f]") for line in lines)


def test_goal_error_inside_and_outside(tiny):
    g = tiny[0]["goal_error"]
    assert g["n_queries"] == 4 * 7 * 7
    assert g["mean_mm"] < 4.5  # measured 3.71 mm
    assert g["max_mm"] < 14.0  # measured 11.3 mm
    bins = g["outside"]["bins"]
    inside = bins[0]
    assert inside["to_m"] == 0.0 and inside["mean_error_mm"] == pytest.approx(g["mean_mm"])
    far = [b for b in bins if b["from_m"] >= 0.02]
    assert far and all(b["mean_error_mm"] > 2.09 * inside["mean_error_mm"] for b in far)  # measured 2.51x
    # ... and the GPR predictive std grows with the distance outside.
    assert far[-1]["mean_std"] > 5.9 * inside["mean_std"]  # measured 7.10x
    # Smallest at the training queries, largest between them (measured 0.91 vs 6.13 mm).
    by_class = g["mean_mm_by_lattice_class"]
    assert by_class["3"] < 0.18 * by_class["0"]  # measured 0.148x


def test_error_ordering_dmp_mpg_goal_only(tiny):
    results = tiny[0]
    tr = results["trajectory_error"]
    i = tr["n_basis"].index(18)
    dmp, mpg = tr["dmp"]["cartesian_mm"][i], tr["mpg"]["cartesian_mm"][i]
    go = results["goal_only"]
    assert dmp < mpg < go["goal_only"]["cartesian_mm"]
    assert dmp < 0.122  # measured 0.1015 mm (Euler at 500 Hz)
    assert mpg < 3.5  # measured 2.84 mm
    assert go["goal_only"]["cartesian_mm"] > 7.8 * go["mpg"]["cartesian_mm"]  # measured 26.5 vs 2.84
    assert tr["rtg"]["cartesian_mm"][i] < 7.2  # measured 5.99 mm
    assert tr["dmp"]["joint_rad"][i] < tr["mpg"]["joint_rad"][i]


def test_query_time_and_loo(tiny):
    results = tiny[0]
    qt = results["query_time"]
    assert len(qt["mpg_s"]) == len(qt["rtg_s"]) == 2
    assert min(qt["ratio_rtg_over_mpg"]) > 1.0  # RTG regresses over all raw samples per query
    loo = results["loo"]
    assert loo["mpg"]["chosen_n_basis"] in (6, 18)
    assert loo["mpg"]["cartesian_mm"][1] < 1.73  # measured 1.44 mm
    assert loo["rtg"]["cartesian_mm"][1] < 18.0  # measured 15.0 mm
    assert loo["dmp"]["cartesian_mm"][1] < loo["mpg"]["cartesian_mm"][1]


def test_figures_and_json(tiny):
    results, out, _ = tiny
    figures = ["fig1_training_set", "fig2_goal_error_slices", "fig2b_goal_error_outside",
               "fig3_trajectory_error", "fig3b_query_time", "fig5_leave_one_out", "fig4_goal_only"]
    for name in figures:
        path = out / "figures" / f"{name}.png"
        assert path.is_file() and path.stat().st_size > 10_000, name
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["results"]) == {"3.1a", "3.1b", "3.1c", "3.1d", "3.1e", "3.1f"}
    assert summary["results"]["3.1b"]["mean_mm"] == pytest.approx(results["goal_error"]["mean_mm"])
    md = (out / "report.md").read_text()
    assert "| 3.1b | mean goal error inside the box (1 cm grid) | 0.8 mm |" in md
    for name in figures:
        assert f"(figures/{name}.png)" in md
    assert not list(out.glob(".*.tmp")) and not list((out / "figures").glob(".*.tmp"))


def test_config_yaml_matches_dataclass():
    quick = yaml_load_typed(schema=sg.SimGeneralizationConfig, filename=str(CONFIG_YAML), child_name="quick")
    full = yaml_load_typed(schema=sg.SimGeneralizationConfig, filename=str(CONFIG_YAML), child_name="full")
    assert quick == sg.SimGeneralizationConfig()
    assert full == sg.SimGeneralizationConfig.full()
    assert full.n_basis == list(range(6, 41, 2))
    quick.validate()
    with pytest.raises(RuntimeError, match="train_spasing"):
        yaml_load_typed(schema=sg.SimGeneralizationConfig, data="{train_spasing: 0.03}")


@pytest.mark.parametrize("change, match", [
    (dict(methods=["rtg"]), "methods"),
    (dict(train_spacing=0.05), "whole number"),
    (dict(box_hi=[0.10, -0.07, 0.20]), "box_hi"),
    (dict(experiments=["goal"]), "experiments"),
    (dict(gpr_hyperparams_from="weights"), "gpr_hyperparams_from"),
    (dict(n_basis=[1]), "n_basis"),
    (dict(p_CR=[0.09, 0.0]), "SimGeneralizationConfig.p_CR"),
    (dict(test_spacing=0.0), "SimGeneralizationConfig.test_spacing"),
    (dict(extension_margin=-0.01), "SimGeneralizationConfig.extension_margin"),
    (dict(compare_n_basis=1), "SimGeneralizationConfig.compare_n_basis"),
])
def test_config_validation(change, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(sg.SimGeneralizationConfig(), **change).validate()


def test_frame_choice_paper_box_unreachable_in_chest_frame():
    """The module's reason for the task frame: the box's near corner is too close to the
    shoulder in CHEST coordinates, while in R every box point is in the reach shell."""
    cfg = sg.SimGeneralizationConfig()
    corners = np.array([[x, y, z] for x in (cfg.box_lo[0], cfg.box_hi[0])
                        for y in (cfg.box_lo[1], cfg.box_hi[1]) for z in (cfg.box_lo[2], cfg.box_hi[2])])
    shoulder = np.array([0.0, -0.111, 0.0])
    grid = grid_points(cfg.box_lo, cfg.box_hi, 0.01)
    r_chest = np.linalg.norm(grid - shoulder, axis=1)
    r_task = np.linalg.norm(grid + np.asarray(cfg.p_CR) - shoulder, axis=1)
    assert r_chest.min() < 0.16  # the elbow range keeps the hand >= 0.1597 m from the shoulder
    assert 0.17 < r_task.min() and r_task.max() < 0.27
    assert corners.shape == (8, 3)


def test_report_rewritten_from_the_saved_result(tiny, tmp_path):
    """write_report reads only the result: the report from the saved numbers and logs equals
    the one written from the run."""
    import matplotlib
    matplotlib.use("Agg")
    _, out, _ = tiny
    result = load_result(out, sg.SECTION)
    assert {"training", "goal_error", "goal_only", "loo"} <= set(result.logs)
    report = Report(tmp_path)
    sg.write_report(report, result)
    report.write()
    first = json.loads((out / "summary.json").read_text())
    again = json.loads((tmp_path / "summary.json").read_text())
    assert again["results"] == first["results"]
    blocks = [s["blocks"][0] for s in first["report"]["sections"]]
    assert [s["blocks"][0] for s in again["report"]["sections"]] == blocks
    md = (tmp_path / "report.md").read_text()
    assert "## 3.1a Training set: 18 minimum-jerk reaches (Fig. 1)" in md  # the size, not the paper's 75


def test_report_findings_follow_the_numbers(tiny):
    """The sentences that state a finding are printed only when the numbers support them."""
    _, out, _ = tiny
    md = (out / "report.md").read_text()
    # At this size MPG is within 10% of its best from N = 6 on, so 18 is enough ...
    assert "for every N >= 6, so 18 is enough as in the paper" in md
    # ... and the DMP approximation does not level off between N = 6 and 18: no floor claim.
    assert "levels off" not in md
    assert "Leave-one-out picks" in md and "MPG N = 18" in md


def test_finding_helpers():
    ns = [6, 10, 14, 18, 27]
    assert ev.stable_from(ns, [3.0, 1.2, 1.05, 1.0, 1.02], tolerance=0.1) == 14
    # A later N that leaves the tolerance again moves the point beyond it.
    assert ev.stable_from(ns, [3.0, 1.0, 1.2, 1.05, 1.02], tolerance=0.1) == 18
    assert ev.stable_from(ns, [1.0, 1.0, 1.0, 1.0, 2.0], tolerance=0.1) is None
    assert ev.is_flat([2.24, 2.25, 2.246]) and not ev.is_flat([1.0, 1.2])
    assert ev.is_increasing([1, 2, 3]) and not ev.is_increasing([1, 3, 2]) and not ev.is_increasing([1])
    # The paper's box in CHEST coordinates: nearest point 0.128 m from the shoulder, inside the
    # 0.160 m the elbow range allows.
    cfg = sg.SimGeneralizationConfig()
    near = ev.distance_outside_box(metrics.shoulder_position(), lo=cfg.box_lo, hi=cfg.box_hi)
    assert near == pytest.approx(np.hypot(0.10, 0.08))
    r_min, r_max = metrics.reach_shell()
    assert near < r_min and r_min == pytest.approx(0.1597, abs=1e-3) and r_max == pytest.approx(0.282, abs=1e-3)
    assert ev.farthest_point_subset(np.array([[0.0, 0, 0], [1, 1, 1], [0.1, 0, 0], [0.9, 1, 1]]), k=2) == [0, 1]
    assert ev.lattice_class(np.array([[0.1, 0.1, 0.1], [0.1, 0.115, 0.1]]), origin=np.zeros(3),
                            spacing=0.05).tolist() == [3, 2]


def test_load_config_default_file():
    assert sg.load_config() == sg.SimGeneralizationConfig()
    assert sg.load_config(full=True) == sg.SimGeneralizationConfig.full()
    assert sg.load_config(CONFIG_YAML, full=True).n_basis == list(range(6, 41, 2))


def test_check_fields_names_type_and_field():
    """drake_dmp._validate.check_fields: the shared field checks of the configs' validate()."""
    from drake_dmp._validate import check_fields

    cfg = sg.SimGeneralizationConfig()
    check_fields(cfg, vectors={"p_CR": 3}, positive=("train_spacing",), non_negative=("extension_margin",),
                 at_least={"compare_n_basis": 2})
    cases = [(dict(p_CR=[0.0, float("nan"), 0.0]), dict(vectors={"p_CR": 3}), "SimGeneralizationConfig.p_CR"),
             (dict(p_CR=[[0.0, 0.0, 0.0]]), dict(vectors={"p_CR": 3}), "p_CR must be 3 finite numbers"),
             (dict(train_spacing=True), dict(positive=("train_spacing",)), "train_spacing must be a finite number > 0"),
             (dict(extension_margin=-1e-3), dict(non_negative=("extension_margin",)), "extension_margin"),
             (dict(compare_n_basis=2.5), dict(at_least={"compare_n_basis": 2}), "an integer >= 2, got 2.5"),
             (dict(compare_n_basis=True), dict(at_least={"compare_n_basis": 0}), "compare_n_basis")]
    for change, checks, match in cases:
        with pytest.raises(ValueError, match=match):
            check_fields(dataclasses.replace(cfg, **change), **checks)
