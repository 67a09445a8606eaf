"""The Drake run of Sec. 3.1 (the package drake_dmp.experiments.sim_drake_run) at the tiny 3.1 size.

Tiny size as in tests/test_sim_generalization.py (6 cm training grid, 18 reaches; 4 cell-centre
test queries), N = 18, the 2 spread queries (0.13, -0.16, 0.11) and (0.13, -0.10, 0.17) m in R,
the builders' default HOAP-3 gains, 1 ms plant. Measured (drake 1.51, numpy 2.4): largest joint
tracking error 1.12 mrad, hand tracking 0.33 mm; final hand 9.00 / 4.33 mm from the query,
which is the MPG's goal error at this coarse spacing (9.03 / 4.41 mm: the hand stops 0.08 / 0.13
mm short of p(g) at tau + 0.5 s, the DMP's own convergence) and 1.0e-4 / 1.4e-4 mm from the
DMP's final point; DmpSystem vs dd.rollout 1.1e-15 rad; largest torque 0.47 N m; the Meshcat
replay repeats the runs to 3e-15 rad. The runs are seeded: the bounds are about 1.2x the measured
values (round-off-level values: about 100x, a measured absolute tolerance).
"""

import dataclasses

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed

from drake_dmp.experiments import sim_drake_run as sdr
from drake_dmp.experiments import sim_generalization as sg
from drake_dmp.results import load_result, save_result
from drake_dmp.experiments.sim_drake_run import loop as sdr_loop
from drake_dmp.experiments.sim_drake_run import metrics as sdr_metrics
from drake_dmp.systems.builders import ClosedLoopConfig
from drake_dmp.report import Report, to_jsonable
from drake_dmp.robots import HOAP3_ARM_EFFORT_LIMIT

TINY = sg.SimGeneralizationConfig(train_spacing=0.06, test_spacing=0.02, n_basis=[6, 18],
                                  timing_repeats_mpg=20, timing_repeats_rtg=2)


@pytest.fixture(scope="module")
def setup():
    return sg.prepare(TINY)


@pytest.fixture(scope="module")
def drake_run(setup, tmp_path_factory):
    import matplotlib
    matplotlib.use("Agg")
    out_dir = tmp_path_factory.mktemp("sim_drake_run")
    report = Report(out_dir)
    lines = []
    result = sdr.run(sdr.SimDrakeRunConfig(n_queries=2), setup=setup, progress=lines.append, meshcat_dir=out_dir)
    assert result.section == sdr.SECTION == "3.1-drake"
    sdr.write_report(report, result)
    report.write()
    save_result(result, out_dir)
    return result.numbers, report, out_dir, lines


def test_queries_are_spread_cell_centres(setup, drake_run):
    results = drake_run[0]
    assert results["n_queries"] == 2
    queries = np.array([p["query_R"] for p in results["queries"]])
    for q in queries:
        assert np.min(np.linalg.norm(setup.test_queries - q, axis=1)) < 1e-12
    assert np.linalg.norm(queries[0] - queries[1]) > 0.05


def test_tracking_and_final_errors(drake_run):
    results = drake_run[0]
    s = results["summary"]
    assert max(s["joint_max_abs_error_rad"]) < 1.35e-3  # measured 1.12e-3 rad
    assert s["hand_tracking_max_mm"] < 0.40  # measured 0.333 mm
    assert s["max_abs_actuation_Nm"] < 0.19 * HOAP3_ARM_EFFORT_LIMIT  # measured 0.469 N m = 0.156 x
    for p in results["queries"]:
        # The arm ends where the DMP ends (measured 1.04e-4 / 1.39e-4 mm, 0.88 / 1.34 urad) ...
        assert p["final_error_vs_dmp_final_mm"] < 1.7e-4
        assert p["final_joint_error_vs_dmp_rad"] < 1.61e-6
        # ... and the DMP near its generalized goal (measured 0.08 / 0.13 mm after tau + 0.5 s),
        assert p["final_error_vs_goal_mm"] < 0.154  # measured 0.077 / 0.128 mm
        # so the final error vs the query is the MPG's goal error (measured 9.00 / 4.33 mm).
        assert p["final_error_vs_query_mm"] < 10.8  # measured 9.00 / 4.33 mm
        assert abs(p["final_error_vs_query_mm"] - p["goal_error_mm"]) < 0.096  # measured 0.029 / 0.079 mm
        assert p["simulated_s"] == pytest.approx(p["tau_s"] + 0.5, abs=1e-3)
        assert p["realtime_factor"] > 0  # speed is measured in bench/, never asserted


def test_drake_desired_equals_core_rollout(drake_run):
    s = drake_run[0]["summary"]
    assert s["desired_vs_rollout_max_rad"] < 1e-13  # ~0 by construction (round-off): measured 8.9e-16 rad
    assert s["params_logged_vs_query_max"] < 1e-12
    assert s["plant_vs_numpy_fk_max_m"] < 1e-14  # ~0 by construction (round-off): measured 8.3e-17 m
    assert all(p["y0_vs_start_max_rad"] < 1e-9 for p in drake_run[0]["queries"])


def test_simulate_query_logs(setup):
    config = sdr.SimDrakeRunConfig(settle_time=0.1)
    run = sdr.simulate_query(setup, setup.test_queries[0], config=config)
    n = len(run.t)
    assert n == int(round((run.params.tau + 0.1) / 0.001)) + 1
    for a in (run.q, run.q_desired, run.q_rollout, run.actuation):
        assert a.shape == (n, 4) and np.all(np.isfinite(a))
    np.testing.assert_allclose(run.q[0], setup.theta_start, atol=1e-12)
    np.testing.assert_allclose(run.p[0], setup.start, atol=1e-9)
    np.testing.assert_allclose(run.p_true[-1], setup.test_queries[0], atol=1e-9)


def test_meshcat_replay(drake_run):
    results, _, out_dir, _ = drake_run
    m = results["meshcat"]
    if not m["available"]:
        pytest.skip(f"Meshcat unavailable in this environment: {m['note']}")
    path = out_dir / "meshcat_sim_reaches.html"
    assert path.is_file() and m["file"] == path.name
    assert path.stat().st_size > 100_000 and m["valid"]
    assert "meshcat" in path.read_text(encoding="utf-8").lower()
    # The replay's diagrams (with the visualizer, offset in time) repeat the runs.
    assert m["replay_vs_run_max_joint_diff_rad"] < 1e-12  # ~0 by construction (round-off): measured 2.7e-15 rad
    assert m["start_times_s"][0] == 0.0 and m["start_times_s"][1] > results["queries"][0]["simulated_s"]
    assert "(meshcat_sim_reaches.html)" in (out_dir / "report.md").read_text(encoding="utf-8")
    assert not list(out_dir.glob(".*.tmp"))


def test_report_section_and_results(drake_run):
    results, report, out_dir, lines = drake_run
    section = report.section(sdr.SECTION_KEY)
    assert section.title.startswith("3.1 in Drake")
    assert {"figures/sim_drake_joints.png", "figures/sim_drake_hand_paths.png",
            "figures/sim_drake_errors.png"} <= set(section.figures)
    for fig in section.figures:
        assert (out_dir / fig).is_file()
    assert report.results[sdr.RESULTS_KEY]["n_queries"] == 2
    assert any(r.section == sdr.SECTION_KEY for r in report.rows)
    assert sum(line.startswith("[sim_drake_run] query") for line in lines) == 2
    md = (out_dir / "report.md").read_text(encoding="utf-8")
    assert "| (0.130, -0.160, 0.110) |" in md
    gains = results["gains"]
    assert gains["stiffness"] == [20.0, 20.0, 8.0, 10.0] and all(d > 0 for d in gains["damping"])


def test_run_with_explicit_queries(setup, tmp_path):
    """Explicit queries, a continuous GPR query, no meshcat_dir: no Meshcat; the report says
    the queries are the config's (not cell centres)."""
    import matplotlib
    matplotlib.use("Agg")
    config = sdr.SimDrakeRunConfig(queries=[[0.13, -0.13, 0.14]], settle_time=0.2, meshcat=True,
                                   loop=ClosedLoopConfig(robot="hoap3_right_arm", sampled_query=False))
    result = sdr.run(config, setup=setup)
    results = result.numbers
    assert results["n_queries"] == 1 and results["queries"][0]["query_R"] == [0.13, -0.13, 0.14]
    assert results["meshcat"]["available"] is None  # no meshcat_dir: nothing written
    assert results["summary"]["desired_vs_rollout_max_rad"] < 1e-13  # round-off: measured 4.4e-16 rad
    assert not results["sampled_query"]
    report = Report(tmp_path)
    sdr.write_report(report, result)
    report.write()
    md = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "1 queries given in the config" in md and "GprQuerySystem" in md and "cell centres" not in md
    assert "Meshcat replay:** not written" in md


def test_run_needs_a_setup():
    with pytest.raises(ValueError, match="setup"):
        sdr.run(sdr.SimDrakeRunConfig(), setup=TINY)


def test_report_rewritten_from_the_saved_result(drake_run, tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    _, report, out_dir, _ = drake_run
    result = load_result(out_dir, sdr.SECTION)
    assert {"scene", "query_0", "query_1"} <= set(result.logs)
    again = Report(tmp_path)
    sdr.write_report(again, result)
    assert again.section(sdr.SECTION_KEY).blocks[0] == report.section(sdr.SECTION_KEY).blocks[0]
    assert to_jsonable(again.results[sdr.RESULTS_KEY]) == to_jsonable(report.results[sdr.RESULTS_KEY])


def test_on_steps_resamples_and_marks_missing_steps():
    times = np.array([0.0, 0.001, 0.003, 0.003])
    data = np.array([[1.0, 2.0, 3.0, 4.0]])
    out = sdr_metrics.on_steps(times, data, 0.0, 0.001, 4)
    assert out[:, 0].tolist()[:2] == [1.0, 2.0] and np.isnan(out[2, 0]) and out[3, 0] == 4.0


def test_config_yaml_and_validation():
    config = yaml_load_typed(schema=sdr.SimDrakeRunConfig, data="""
n_basis: 10
n_queries: 3
settle_time: 0.25
loop:
  gains:
    stiffness: [10, 10, 5, 5]
meshcat: false
""")
    assert config.n_basis == 10 and config.loop.gains.stiffness == [10, 10, 5, 5] and not config.meshcat
    assert config.loop.robot == "hoap3_right_arm"  # the defaults of the loop are kept
    config.validate()
    # (SimulatorConfig has no ==: compare as plain data.) The YAML file holds the defaults.
    default = sdr.config_dict(sdr.SimDrakeRunConfig())
    assert sdr.config_dict(sdr.load_config()) == default
    assert sdr.config_dict(sdr.load_config(full=True)) == default
    assert default["loop"]["simulator"]["integration_scheme"] == "explicit_euler"
    with pytest.raises(RuntimeError):
        yaml_load_typed(schema=sdr.SimDrakeRunConfig, data="no_such_key: 1\n")
    loop = sdr.SimDrakeRunConfig().loop
    bad = [dict(n_basis=1), dict(n_queries=0), dict(loop=dataclasses.replace(loop, time_step=0.0)),
           dict(loop=dataclasses.replace(loop, robot="iiwa")), dict(loop=dataclasses.replace(loop, log_period=0.01)),
           dict(loop=dataclasses.replace(loop, interaction_control=True)), dict(settle_time=-1.0),
           dict(meshcat_file="../x.html"), dict(meshcat_file="x.txt"), dict(queries=[[0.1, 0.2]])]
    for kwargs in bad:
        with pytest.raises(ValueError, match="SimDrakeRunConfig"):
            dataclasses.replace(sdr.SimDrakeRunConfig(), **kwargs).validate()


def test_meshcat_unavailable_is_skipped_with_a_note(setup, tmp_path, monkeypatch):
    monkeypatch.setattr(sdr_loop, "_start_meshcat", lambda: (None, "RuntimeError: no free port"))
    lines = []
    out = sdr.record_replay(setup, [], sdr.SimDrakeRunConfig(), tmp_path / "replay.html",
                            progress=lines.append)
    assert out["available"] is False and "no free port" in out["note"]
    assert not (tmp_path / "replay.html").exists()
    assert lines and "Meshcat could not start" in lines[0]
