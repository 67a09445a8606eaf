"""The paper's Sec. 3.3 experiment (drake_dmp.experiments.iiwa_switching) at a small size.

Small size: 2 x 24 demonstrations (a 2 x 4 x 3 start grid per side instead of 4 x 6 x 3),
N = 10, the paper's closed loop. Values measured at this size (Drake 1.51, numpy 2.4), for
the bounds below: grasp-point error when the gripper closes 0.33-0.40 mm in the three
scenarios (the gripper closes within 10 mm, slower than 2 cm/s); no push: grasp at 2.6 s;
same side: LOW at 0.65 s, released at 1.40 s, grasp 3.0 s later, right primitive; across:
right -> left primitive, grasp 2.6 s after the release, final configuration 2e-3 rad from the
left grasp posture (1.2 rad from the right one); single DMP restarted after the same push: back
across the object, grasp from the right, 191 mm on average from the left demonstrations after
the release (the generalized movement 23 mm). The runs are seeded: the bounds are about 1.2x the
measured values.
"""

import contextlib
import dataclasses
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_dmp.experiments import iiwa_switching as isw
from drake_dmp.results import ExperimentResult, load_result, save_result
from drake_dmp.report import Report
from drake_dmp.robots import default_iiwa_switcher_config
from drake_dmp.systems.gpr_query import SampledGprQuerySystem

REPO = Path(__file__).resolve().parents[1]

SMALL = isw.IiwaSwitchingConfig(grid_shape=[2, 4, 3], n_basis=[10], scenarios=["no_push"],
                                baseline=False, batch_runs=1, processes=0)
MIRROR = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])  # joint signs mirroring y


@pytest.fixture(scope="module")
def trained():
    return isw.train(SMALL)


@pytest.fixture(scope="module")
def scenario_runs(trained):
    scene, model = trained.scene, trained.model
    return {name: isw.run_scenario(scene, model, name)
            for name in ("no_push", "same_side", "cross_side")}


def _transitions(t, values):
    k = np.flatnonzero(np.diff(values) != 0) + 1
    return t[k], values[k]


# ------------------------------------------------------------------ kinematics and demonstrations


def test_demonstrations(trained):
    scene = trained.scene
    c = scene.config
    assert [len(d) for d in trained.demos] == [24, 24]
    # Mirror-symmetric grasp postures, approach axes within the configured angle of -+y.
    np.testing.assert_allclose(scene.grasp_postures[isw.LEFT], MIRROR * scene.grasp_postures[isw.RIGHT],
                               atol=1e-4)
    for side, direction in ((isw.RIGHT, [0, 1, 0]), (isw.LEFT, [0, -1, 0])):
        angle = np.degrees(np.arccos(scene.approach_axes[side] @ direction))
        assert angle <= c.approach_angle_deg + 1e-3
        np.testing.assert_allclose(scene.kin.fk(scene.grasp_postures[side]), scene.grasp_point, atol=1e-9)
    for side, demos in enumerate(trained.demos):
        db = trained.databases[side]
        for d, ex in zip(demos, db):
            # The query is the Cartesian start point; every reach ends in the side's grasp posture.
            np.testing.assert_allclose(ex.query, scene.kin.fk(d.q[0]), atol=1e-9)
            np.testing.assert_allclose(d.q[-1], scene.grasp_postures[side], atol=1e-8)  # ~0: measured 6.5e-10
            assert np.sign(d.start[1] - scene.p_WO[1]) == isw.side_sign(side)
            assert d.ik_residual < 1e-9
            assert np.ptp(d.q[:, 6]) == 0.0  # the wrist roll does not move the grasp point
            assert 2.0 < d.duration < 3.5
            assert np.all(d.q > scene.kin.lower + np.radians(10))
            assert np.all(d.q < scene.kin.upper - np.radians(10))
            # Rest at both ends (clamped spline, minimum-jerk time scaling).
            assert np.abs(d.qd[[0, -1]]).max() < 1e-12
    # The start grid is drake_dmp.grids.lattice of the side's region.
    np.testing.assert_array_equal(np.array([d.start for d in trained.demos[isw.RIGHT]])[[0, -1]],
                                  np.stack(scene.regions[isw.RIGHT]))
    # Seeded: the same demonstration again.
    again = scene.demonstration(isw.LEFT, trained.demos[isw.LEFT][5].start,
                                rng=np.random.default_rng([c.seed, isw.LEFT, 5]))
    np.testing.assert_array_equal(again.q, trained.demos[isw.LEFT][5].q)
    assert trained.n_basis == 10 and all(m.n_basis == 10 for m in trained.model.mpgs)
    # LOO scores (measured 4.2 / 4.9 mm at this size; the 5 mm random deviations dominate).
    assert all(r.scores_cartesian[0] < 0.006 for r in trained.loo)


# ------------------------------------------------------------------ the loop's query timing


def _simulate(builder, t_final):
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(t_final)
    return diagram, simulator.get_context()


def test_sample_timer_times_every_sample_outside_the_system(trained):
    """The switching SampledGprQuerySystem of the loop samples the selected MPG; the
    experiment's SampleTimer (not the system) records each sample's wall and CPU time and its
    MPG call: initialization + t = 0, 0.03, 0.06, 0.09 s while enabled, only the first
    otherwise."""
    model = trained.model
    lo, hi = model.query_bounds[isw.LEFT]
    inside = 0.5 * (lo + hi)
    outside = hi + [0.1, 0.2, 0.0]
    for enable, query, samples in ((1.0, inside, 5), (0.0, outside, 1)):
        builder = DiagramBuilder()
        system = builder.AddSystem(SampledGprQuerySystem(
            mpgs=model.mpgs, period=0.03, query_bounds=model.query_bounds))
        timer = isw.SampleTimer(system)
        for port, value in (("query", query), ("primitive", [float(isw.LEFT)]), ("enable", [enable])):
            src = builder.AddSystem(ConstantVectorSource(np.asarray(value, float)))
            builder.Connect(src.get_output_port(), system.GetInputPort(port))
        _, context = _simulate(builder, 0.1)
        sc = system.GetMyContextFromRoot(context)
        expected_query = np.clip(query, lo, hi)
        np.testing.assert_allclose(system.GetOutputPort("query_used").Eval(sc), expected_query, atol=0)
        np.testing.assert_allclose(system.GetOutputPort("dmp_params").Eval(sc),
                                   model.mpgs[isw.LEFT].query_vector(expected_query), rtol=0, atol=1e-12)
        assert system.GetOutputPort("active").Eval(sc)[0] == isw.LEFT
        variance = system.GetOutputPort("variance").Eval(sc)[0]
        assert 0.0 <= variance < 0.023  # measured 0.018 / 0.019
        assert len(timer.sample_ns) == len(timer.mpg_ns) == len(timer.sample_cpu_ns) == samples
        assert all(0 < m < s for m, s in zip(timer.mpg_ns, timer.sample_ns))
        assert not any(hasattr(system, name) for name in ("sample_ns", "mpg_ns", "sample_cpu_ns"))


def test_the_loop_is_built_from_the_library_systems(trained):
    scene, model = trained.scene, trained.model
    p_start = isw.scenario_start(scene)
    diagram, loop = isw.build_closed_loop(scene, model, p_start=p_start,
                                          q_start=isw.start_configuration(scene, p_start))
    names = {diagram.GetSubsystemByName(n).__class__.__module__ for n in (
        "end_effector", "primitive_selector", "gpr_query", "dmp", "grasp_monitor", "switcher", "controller")}
    assert all(m.startswith("drake_dmp.systems.") or m.startswith("pydrake") for m in names)
    assert loop.gpr_query.mpgs == model.mpgs and loop.gpr_query.HasInputPort("primitive")
    assert set(loop.loggers) >= {"state", "mode", "primitive", "active", "query_used", "gripper_closed",
                                 "force_W", "q_desired", "tau_external"}
    assert "query" not in loop.loggers  # recomputed from the state by simulate()
    with pytest.raises(ValueError, match="variant must be one of"):
        isw.build_closed_loop(scene, model, p_start=p_start, q_start=np.zeros(7), variant="other")


# ------------------------------------------------------------------ scenarios


def test_no_push(scenario_runs):
    m = scenario_runs["no_push"].metrics
    assert m["mode_sequence"] == [0.0]
    assert m["grasped"] and m["grasp_error_m"] < 4.0e-4  # measured 0.327 mm
    assert 2.07 < m["t_grasp"] < 3.1  # measured 2.58 s
    assert m["final_error_m"] < 2.5e-3  # the DMP's tail 1 s after closing: 2.07 mm
    assert m["start_side"] == m["final_primitive"] == m["final_active"] == isw.RIGHT
    assert m["primitive_switches"] == 0 and m["n_perturbations"] == 0
    assert m["query_samples"] == 1  # only the initialization: the plan is never recomputed
    # The observer sees no push: measured 0.012 N m, the inverse-dynamics estimator's O(h)
    # model error while the arm reaches.
    assert m["peak_tau_ext_nm"] < 0.0145


def test_same_side(scenario_runs):
    run = scenario_runs["same_side"]
    m = run.metrics
    switcher = default_iiwa_switcher_config()
    assert m["mode_sequence"] == [0.0, 1.0, 0.0]
    (push,) = run.pushes
    assert push.t_start < m["t_low"][0] < push.t_start + 0.06
    t_end = push.t_start + push.duration
    assert t_end + switcher.release_dwell - push.ramp < m["t_release"][0] < t_end + switcher.release_dwell + 0.2
    assert m["grasped"] and m["grasp_error_m"] < 4.4e-4  # measured 0.362 mm
    assert m["final_active"] == m["final_primitive"] == isw.RIGHT and m["primitive_switches"] == 0
    assert 2.4 < m["release_to_grasp_s"] < 3.62  # measured 3.01 s
    assert m["push_displacement_m"] > 0.38  # compliant while LOW (measured 0.466 m)
    # While LOW the DMP is held at the previous step's measured configuration and a new
    # movement is generalized every 0.03 s (from the initialization on).
    # (Logs every 2 ms; the previous 1 ms step's q is exactly q - h v: the discrete plant steps
    # q+ = q + h v+. Measured 1e-17 rad.)
    x = run.logs["state"][1]
    mode = run.logs["mode"][1][0]
    qd, vd = run.logs["q_desired"][1], run.logs["v_desired"][1]
    low = np.flatnonzero(mode > 0.5)[5:]
    assert np.abs(qd[:, low] - (x[:7, low] - 0.001 * x[7:, low])).max() < 1e-12
    assert np.abs(vd[:, low]).max() == 0.0
    duration_low = m["t_release"][0] - m["t_low"][0]
    assert abs(m["query_samples"] - 1 - duration_low / 0.03) <= 2


def test_cross_side_switches_primitive_and_reshapes(scenario_runs, trained):
    run = scenario_runs["cross_side"]
    m = run.metrics
    scene = trained.scene
    assert m["mode_sequence"] == [0.0, 1.0, 0.0]
    assert m["start_side"] == isw.RIGHT
    assert m["primitive_at_release"] == m["final_primitive"] == m["final_active"] == isw.LEFT
    assert m["primitive_switches"] == 1
    assert m["grasped"] and m["grasp_error_m"] < 4.8e-4  # measured 0.400 mm
    assert 2.05 < m["release_to_grasp_s"] < 3.08  # measured 2.56 s
    # The arm reshaped its configuration into the left side's family (measured 2.27e-3 rad from
    # the left grasp posture at the end; the right one is 1.19 rad away).
    q_end = run.logs["state"][1][:7, -1]
    assert np.abs(q_end - scene.grasp_postures[isw.LEFT]).max() < 2.8e-3
    assert np.abs(q_end - scene.grasp_postures[isw.RIGHT]).max() > 0.99
    assert not m["crossed_object_after_release"]


def test_single_dmp_is_pulled_back_to_its_old_path(trained, scenario_runs):
    run = isw.run_scenario(trained.scene, trained.model, "cross_side", variant="single_restart")
    m = run.metrics
    assert m["mode_sequence"] == [0.0, 1.0, 0.0]
    assert m["final_active"] == isw.RIGHT and m["primitive_switches"] == 0
    assert m["query_samples"] == 1  # the plan is never recomputed
    assert m["crossed_object_after_release"]  # back across to its old side
    g = scenario_runs["cross_side"].metrics
    assert m["deviation_from_release_side_demos_m"] > 6.9 * g["deviation_from_release_side_demos_m"]  # 191 vs 23 mm
    assert m["grasped"]


def test_random_runs_are_seeded_and_run_as_batch_jobs(trained):
    scene = trained.scene
    a = isw.random_run(scene, np.random.default_rng(5))
    b = isw.random_run(scene, np.random.default_rng(5))
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1][0] == b[1][0]
    side = int(scene.side_of(a[0]))
    lo, hi = scene.regions[side]
    assert np.all(a[0] >= lo) and np.all(a[0] <= hi)
    r = SMALL.random_push
    force = np.linalg.norm(a[1][0].force_W)
    assert r.force_n[0] <= force <= r.force_n[1]
    specs = isw.job_specs(SMALL)
    assert specs == [{"kind": "scenario", "name": "no_push", "variant": "generalized"},
                     {"kind": "random", "index": 0}]
    full_specs = isw.job_specs(isw.IiwaSwitchingConfig())
    assert len(full_specs) == 5 + 4 + 12


@pytest.fixture(scope="module")
def small_result(trained):
    lines = []
    return isw.run(SMALL, progress=lines.append, training=trained), lines


def test_run_returns_a_result_and_the_report_is_written_from_it_alone(trained, small_result, tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    result, lines = small_result
    assert result.section == isw.SECTION == "3.3"
    numbers = result.numbers
    b = numbers["batch"]
    assert b["runs"] == 1 and not b["job_errors"] and b["grasped"] == 1
    assert numbers["loo"]["chosen_n_basis"] == 10
    assert numbers["scenarios"]["no_push"]["grasped"]
    ql = numbers["query_loop_us"]
    assert ql["per_sample"]["n"] >= 1 and ql["per_sample"]["median"] > 0
    assert numbers["real_time_factor"]["wall"]["median"] > 0
    # The figures' arrays are logs, not numbers.
    run_log = result.log("run.no_push.generalized")
    assert run_log["p"].shape == (3, run_log["t"].size) and run_log["q"].shape == (7, run_log["t"].size)
    np.testing.assert_allclose(run_log["p"][:, -1], trained.scene.grasp_point, atol=1.9e-3)  # measured 1.57e-3
    assert result.log("demos")["start"].shape == (48, 3) and result.log("random")["grasped"].tolist() == [1.0]
    assert result.config == dataclasses.asdict(SMALL)
    # The training was reused, the closed loop ran; no report was touched.
    assert not any(line.startswith("[3.3] demonstrations") for line in lines)
    assert any(line.startswith("[3.3] closed loop") and "grasped 1/1 random pushes" in line for line in lines)
    assert not (tmp_path / "report.md").exists()
    # Saved and loaded back, the report is written without simulating, and equals the direct one.
    save_result(result, tmp_path / "saved")
    texts = []
    for where, source in (("direct", result), ("loaded", load_result(tmp_path / "saved", "3.3"))):
        report = Report(tmp_path / where)
        isw.write_report(report, source)
        report.write()
        texts.append((tmp_path / where / "report.md").read_text())
        for name in ("fig14_iiwa_demonstrations", "fig15_iiwa_scenarios_3d", "fig_iiwa_random_pushes"):
            assert (tmp_path / where / "figures" / f"{name}.png").is_file()
        summary = json.loads((tmp_path / where / "summary.json").read_text())
        assert summary["results"]["3.3"]["batch"]["runs"] == 1
    assert texts[0] == texts[1]
    text = texts[0]
    assert "## 3.3 Switching between two movement primitives" in text
    assert "Differences from the paper" in text and "Randomized pushes" in text
    assert "nan" not in text.replace("nanoseconds", "")
    # A finding is printed only when the data support it: all runs grasped here.
    assert "(all 2 random and scenario runs grasped)" in text
    # The scenario table prints each scenario's pushes from the config.
    assert "| no push | none | HIGH |" in text
    with pytest.raises(ValueError, match="another config"):
        isw.run(dataclasses.replace(SMALL, seed=1), training=trained)


def test_report_states_findings_only_when_the_data_support_them(small_result, tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    result, _ = small_result
    numbers = json.loads(json.dumps(result.numbers, default=float))
    numbers["batch"]["grasped"] = 0
    numbers["batch"]["runs_detail"][0]["grasped"] = False
    report = Report(tmp_path)
    isw.write_report(report, ExperimentResult(section="3.3", numbers=numbers, logs=result.logs,
                                                  config=result.config))
    report.write()
    text = (tmp_path / "report.md").read_text()
    assert "random and scenario runs grasped" not in text
    assert "0 of 1 random runs grasped" in text


# ------------------------------------------------------------------ configuration and CLI


def test_config_yaml_and_validation(tmp_path):
    assert isw.load_config() == isw.IiwaSwitchingConfig()
    full = isw.load_config(full=True)
    assert full == isw.IiwaSwitchingConfig.full() and full.batch_runs >= 50
    assert full.grid_shape == [4, 6, 3]  # the paper's 144 demonstrations in both sizes
    bad = tmp_path / "bad.yaml"
    bad.write_text("batch_runz: 3\n")
    with pytest.raises(ValueError, match="batch_runz"):
        isw.load_config(bad)
    with pytest.raises(ValueError, match="scenarios"):
        dataclasses.replace(SMALL, scenarios=["sideways"]).validate()
    with pytest.raises(ValueError, match="grid_shape"):
        dataclasses.replace(SMALL, grid_shape=[2, 4]).validate()
    # The scripted pushes are config data: t = t_start + t_start_tau * tau, the rest as given.
    from drake_dmp.experiments.iiwa_switching.loop import scenario_pushes
    (final,) = scenario_pushes(SMALL, "final_approach", tau=2.0)
    assert final.t_start == 1.5 and final.duration == 0.5 and list(final.force_W) == [-15.0, -5.0, 15.0]
    two = scenario_pushes(SMALL, "two_pushes", tau=2.0)
    assert [(p.t_start, p.duration, p.force_W[1]) for p in two] == [(0.5, 0.4, -15.0), (2.0, 0.8, 30.0)]
    assert scenario_pushes(SMALL, "no_push", tau=2.0) == []
    other = tmp_path / "pushes.yaml"
    other.write_text("scenario_pushes:\n  cross_side:\n    - {force_W: [0.0, 12.0, 0.0], t_start: 0.3}\n")
    changed = isw.load_config(other)
    (push,) = scenario_pushes(changed, "cross_side", tau=2.0)
    assert (push.t_start, push.duration, push.force_W[1]) == (0.3, 0.5, 12.0)
    assert scenario_pushes(changed, "same_side", tau=2.0)[0].force_W[2] == 8.0  # the other scenarios keep theirs
    from drake_dmp.experiments.iiwa_switching.config import config_from_dict
    assert config_from_dict(dataclasses.asdict(changed)) == changed
    with pytest.raises(ValueError, match="scenario_pushes: no pushes for"):
        dataclasses.replace(SMALL, scenario_pushes={"no_push": []}).validate()
    with pytest.raises(ValueError, match="ScenarioPush.duration"):
        dataclasses.replace(SMALL, scenario_pushes={**SMALL.scenario_pushes, "cross_side": [
            isw.ScenarioPush(force_W=[0.0, 1.0, 0.0], duration=0.0)]}).validate()
    with pytest.raises(ValueError, match="unknown scenario"):
        scenario_pushes(SMALL, "sideways", tau=1.0)


def test_cli_flags_select_scenarios():
    spec = importlib.util.spec_from_file_location("iiwa_switching_cli",
                                                  REPO / "scenarios" / "iiwa_switching.py")
    cli = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cli)
    args = cli.parse_args(["--cross-side", "--two-pushes", "--batch", "3", "--no-baseline"])
    assert [n for n in cli.SCENARIO_FLAGS if getattr(args, n)] == ["cross_side", "two_pushes"]
    assert args.batch == 3 and args.no_baseline and not args.full
    assert set(cli.SCENARIO_FLAGS) == set(isw.SCENARIOS)


def test_cli_dask_flags_and_the_subset_summary(monkeypatch):
    spec = importlib.util.spec_from_file_location("iiwa_switching_cli2", REPO / "scenarios" / "iiwa_switching.py")
    cli = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cli)
    with pytest.raises(SystemExit):  # one way to reach a cluster
        cli.parse_args(["--scheduler", "tcp://h:8786", "--workers", "2"])
    with cli._client(cli.parse_args([])) as client:
        assert client is None  # local processes; dask is not imported for that
    import drake_dmp.batch
    calls = []

    @contextlib.contextmanager
    def fake(**kwargs):
        calls.append(kwargs)
        yield "client"

    monkeypatch.setattr(drake_dmp.batch, "dask_client", fake)
    for argv, expected in ((["--workers", "3"], {"scheduler": None, "workers": 3}),
                           (["--scheduler", "tcp://h:8786"], {"scheduler": "tcp://h:8786", "workers": None})):
        with cli._client(cli.parse_args(argv)) as client:
            assert client == "client"
        assert calls[-1] == expected
    # A subset run (--no-push --batch 0 --no-baseline) reports that scenario, not "grasped 0/0".
    numbers = {"scenarios": {"no_push": {"grasped": True, "t_grasp": 2.58, "mode_sequence": [0.0]}},
               "baseline": {}, "batch": {"runs": 0, "grasped": 0}}
    line = cli._summary_line(numbers)
    assert line == "iiwa_switching: no_push: grasped at 2.58 s, modes H"
    finished = isw._finished_line(numbers, type("B", (), {"seconds": 3.0})())
    assert finished == "[3.3] closed loop ... 3.0 s; scenarios grasped 1/1 (no_push at 2.58 s)"
    assert "0/0" not in line + finished
