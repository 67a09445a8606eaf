"""The paper's Sec. 3.3 experiment (drake_dmp.experiments.iiwa_switching) at a small size.

Small size: 2 x 24 demonstrations (a 2 x 4 x 3 start grid per side instead of 4 x 6 x 3),
N = 10, the paper's closed loop. Values measured at this size (Drake 1.51, numpy 2.4), for
the bounds below: grasp-point error when the gripper closes 0.33-0.40 mm in the three
scenarios (the gripper closes within 10 mm, slower than 2 cm/s); no push: grasp at 2.6 s;
same side: LOW at 0.65 s, released at 1.40 s, grasp 3.0 s later, right primitive; across:
right -> left primitive, grasp 2.6 s after the release, final configuration 2e-3 rad from the
left grasp posture (1.2 rad from the right one); single DMP restarted after the same push: back
across the object, grasp from the right, 191 mm on average from the left demonstrations after
the release (the generalized movement 23 mm). The bounds are a few times the measured values.
"""

import dataclasses
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource,
    LogVectorOutput,
    TrajectorySource,
)
from pydrake.trajectories import PiecewisePolynomial

from drake_dmp import robots
from drake_dmp.experiments import iiwa_switching as isw
from drake_dmp.report import Report
from drake_dmp.systems.control import default_iiwa_switcher_config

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


def test_kinematics_match_the_plant():
    plant = MultibodyPlant(0.0)
    robots.add_iiwa(plant)
    plant.Finalize()
    kin = isw.IiwaKinematics(plant)
    context = plant.CreateDefaultContext()
    frame = plant.GetFrameByName(robots.IIWA_GRASP_FRAME)
    world = plant.world_frame()
    q = np.random.default_rng(3).uniform(-2.0, 2.0, (20, 7))
    p, J, axis = kin.fk(q), kin.jacobian(q), kin.tool_axis(q)
    assert p.shape == (20, 3) and J.shape == (20, 3, 7)
    for i, qi in enumerate(q):
        plant.SetPositions(context, qi)
        X = frame.CalcPoseInWorld(context)
        np.testing.assert_allclose(p[i], X.translation(), atol=1e-12)
        np.testing.assert_allclose(axis[i], X.rotation().matrix()[:, 0], atol=1e-12)
        np.testing.assert_allclose(J[i], plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kV, frame, np.zeros(3), world, world), atol=1e-12)
    # The cache of the last configuration must not leak between different inputs.
    np.testing.assert_allclose(kin.fk(q[:1])[0], p[0], atol=0)
    np.testing.assert_allclose(kin.fk(q[1]), p[1], atol=0)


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
            np.testing.assert_allclose(d.q[-1], scene.grasp_postures[side], atol=1e-7)
            assert np.sign(d.start[1] - scene.p_WO[1]) == isw.side_sign(side)
            assert d.ik_residual < 1e-9
            assert np.ptp(d.q[:, 6]) == 0.0  # the wrist roll does not move the grasp point
            assert 2.0 < d.duration < 3.5
            assert np.all(d.q > scene.kin.lower + np.radians(10))
            assert np.all(d.q < scene.kin.upper - np.radians(10))
            # Rest at both ends (clamped spline, minimum-jerk time scaling).
            assert np.abs(d.qd[[0, -1]]).max() < 1e-12
    # Seeded: the same demonstration again.
    again = scene.demonstration(isw.LEFT, trained.demos[isw.LEFT][5].start,
                                rng=np.random.default_rng([c.seed, isw.LEFT, 5]))
    np.testing.assert_array_equal(again.q, trained.demos[isw.LEFT][5].q)
    assert trained.n_basis == 10 and all(m.n_basis == 10 for m in trained.model.mpgs)
    # LOO scores (measured 4.5 mm at this size; the 5 mm random deviations dominate).
    assert all(r.scores_cartesian[0] < 0.012 for r in trained.loo)


# ------------------------------------------------------------------ systems


def _simulate(builder, t_final):
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(t_final)
    return diagram, simulator.get_context()


def test_primitive_selector_hysteresis_and_enable():
    # y in O goes from -0.1 to +0.1 on [0, 1] s and back to -0.1 on [1, 2] s.
    y = PiecewisePolynomial.FirstOrderHold([0.0, 1.0, 2.0], np.array([[0.5, 0.5, 0.5],
                                                                     [-0.1, 0.1, -0.1],
                                                                     [0.3, 0.3, 0.3]]))
    out = {}
    for enable in (1.0, 0.0):
        builder = DiagramBuilder()
        source = builder.AddSystem(TrajectorySource(y))
        selector = builder.AddSystem(isw.PrimitiveSelector(p_WO=[0.5, 0.0, 0.3], hysteresis=0.03,
                                                           period=0.001))
        builder.Connect(source.get_output_port(), selector.GetInputPort("p_WE"))
        on = builder.AddSystem(ConstantVectorSource([enable]))
        builder.Connect(on.get_output_port(), selector.GetInputPort("enable"))
        log = LogVectorOutput(selector.GetOutputPort("primitive"), builder, 0.001)
        _, context = _simulate(builder, 2.0)
        data = log.FindLog(context)
        out[enable] = _transitions(data.sample_times(), data.data()[0])
        count = selector.GetOutputPort("switch_count").Eval(selector.GetMyContextFromRoot(context))
        out[enable] += (count[0],)
    t, v, count = out[1.0]
    # Right -> left once y > +0.03 (t = 0.65 s), left -> right once y < -0.03 (t = 1.65 s).
    np.testing.assert_allclose(t, [0.651, 1.651], atol=2e-3)
    assert v.tolist() == [isw.LEFT, isw.RIGHT] and count == 2
    t, v, count = out[0.0]
    assert t.size == 0 and count == 0


def test_primitive_selector_decides_at_offset_plus_k_period():
    """With period 0.03 s and offset 0.029 s (the closed loop's: 1 ms before each query) the
    side changes only at t = 0.029 + k 0.03 s: the first such time after y_O passes +0.03 m
    (at 0.65 s) is 0.659 s, logged at 0.660 s."""
    y = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.array([[0.5, 0.5], [-0.1, 0.1],
                                                                 [0.3, 0.3]]))
    builder = DiagramBuilder()
    source = builder.AddSystem(TrajectorySource(y))
    selector = builder.AddSystem(isw.PrimitiveSelector(p_WO=[0.5, 0.0, 0.3], hysteresis=0.03,
                                                       period=0.03, offset=0.029))
    builder.Connect(source.get_output_port(), selector.GetInputPort("p_WE"))
    log = LogVectorOutput(selector.GetOutputPort("primitive"), builder, 0.001)
    _, context = _simulate(builder, 1.0)
    data = log.FindLog(context)
    t, v = _transitions(data.sample_times(), data.data()[0])
    np.testing.assert_allclose(t, [0.660], atol=1e-9)
    assert v.tolist() == [isw.LEFT]
    with pytest.raises(ValueError, match="offset >= 0"):
        isw.PrimitiveSelector(p_WO=[0.5, 0.0, 0.3], offset=-0.001)


def test_switching_gpr_query_system_samples_the_selected_mpg(trained):
    model = trained.model
    lo, hi = model.query_bounds[isw.LEFT]
    inside = 0.5 * (lo + hi)
    outside = hi + [0.1, 0.2, 0.0]
    for enable, query, samples in ((1.0, inside, 5), (0.0, outside, 1)):
        builder = DiagramBuilder()
        system = builder.AddSystem(isw.SwitchingGprQuerySystem(
            model.mpgs, period=0.03, query_bounds=model.query_bounds))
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
        assert 0.0 <= variance < 0.5
        # Initialization, then t = 0, 0.03, 0.06, 0.09 while enabled; only the first otherwise.
        assert len(system.sample_ns) == len(system.mpg_ns) == len(system.sample_cpu_ns) == samples
    from drake_dmp.mpg import MPG
    small = MPG.fit(trained.databases[0], n_basis=6, hyperparams=trained.hyperparams[0])
    with pytest.raises(ValueError, match="n_basis"):
        isw.SwitchingGprQuerySystem([model.mpgs[0], small])


def test_grasp_monitor_closes_once():
    p_grasp = np.array([0.55, 0.0, 0.25])
    # The grasp point approaches at 1 cm/s (slow enough) and passes; mode LOW until 0.5 s.
    times = [0.0, 2.0]
    p = PiecewisePolynomial.FirstOrderHold(times, np.stack([p_grasp - [0.0, 0.015, 0.0],
                                                            p_grasp + [0.0, 0.005, 0.0]], axis=1))
    v = PiecewisePolynomial.ZeroOrderHold(times, np.array([[0.0, 0.0], [0.01, 0.01], [0.0, 0.0]]))
    mode = PiecewisePolynomial.ZeroOrderHold([0.0, 0.5, 2.0], np.array([[1.0, 0.0, 0.0]]))
    builder = DiagramBuilder()
    monitor = builder.AddSystem(isw.GraspMonitor(p_grasp=p_grasp, tolerance=0.01, speed=0.02))
    for port, traj in (("p_WE", p), ("v_WE", v), ("mode", mode)):
        src = builder.AddSystem(TrajectorySource(traj))
        builder.Connect(src.get_output_port(), monitor.GetInputPort(port))
    _, context = _simulate(builder, 2.0)
    closed, t_closed, error = monitor.GetOutputPort("grasp").Eval(monitor.GetMyContextFromRoot(context))
    # Within 10 mm from t = 0.5 s (and HIGH from 0.5 s): closes at the first check there.
    assert closed == 1.0 and t_closed == pytest.approx(0.51, abs=0.011)
    assert error == pytest.approx(0.01 - 0.01 * (t_closed - 0.5), abs=1e-3)


# ------------------------------------------------------------------ scenarios


def test_no_push(scenario_runs):
    m = scenario_runs["no_push"].metrics
    assert m["mode_sequence"] == [0.0]
    assert m["grasped"] and m["grasp_error_m"] < 2e-3  # measured 0.33 mm
    assert 2.0 < m["t_grasp"] < 3.5  # measured 2.6 s
    assert m["final_error_m"] < 8e-3  # the DMP's tail 1 s after closing: 2-3 mm
    assert m["start_side"] == m["final_primitive"] == m["final_active"] == isw.RIGHT
    assert m["primitive_switches"] == 0 and m["n_perturbations"] == 0
    assert m["query_samples"] == 1  # only the initialization: the plan is never recomputed
    # The observer sees no push: measured 0.012 N m, the inverse-dynamics estimator's O(h)
    # model error while the arm reaches.
    assert m["peak_tau_ext_nm"] < 0.5


def test_same_side(scenario_runs):
    run = scenario_runs["same_side"]
    m = run.metrics
    switcher = default_iiwa_switcher_config()
    assert m["mode_sequence"] == [0.0, 1.0, 0.0]
    (push,) = run.pushes
    assert push.t_start < m["t_low"][0] < push.t_start + 0.06
    t_end = push.t_start + push.duration
    assert t_end + switcher.release_dwell - push.ramp < m["t_release"][0] < t_end + switcher.release_dwell + 0.2
    assert m["grasped"] and m["grasp_error_m"] < 2e-3
    assert m["final_active"] == m["final_primitive"] == isw.RIGHT and m["primitive_switches"] == 0
    assert 1.5 < m["release_to_grasp_s"] < 4.0  # measured 3.0 s
    assert m["push_displacement_m"] > 0.2  # compliant while LOW (measured 0.47 m)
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
    assert m["grasped"] and m["grasp_error_m"] < 2e-3  # measured 0.40 mm
    assert 1.5 < m["release_to_grasp_s"] < 4.0  # measured 2.6 s
    # The arm reshaped its configuration into the left side's family (measured 2e-3 rad from
    # the left grasp posture at the end; the right one is 1.2 rad away).
    q_end = run.logs["state"][1][:7, -1]
    assert np.abs(q_end - scene.grasp_postures[isw.LEFT]).max() < 0.02
    assert np.abs(q_end - scene.grasp_postures[isw.RIGHT]).max() > 0.5
    assert not m["crossed_object_after_release"]


def test_single_dmp_is_pulled_back_to_its_old_path(trained, scenario_runs):
    run = isw.run_scenario(trained.scene, trained.model, "cross_side", variant="single_restart")
    m = run.metrics
    assert m["mode_sequence"] == [0.0, 1.0, 0.0]
    assert m["final_active"] == isw.RIGHT and m["primitive_switches"] == 0
    assert m["query_samples"] == 1  # the plan is never recomputed
    assert m["crossed_object_after_release"]  # back across to its old side
    g = scenario_runs["cross_side"].metrics
    assert m["deviation_from_release_side_demos_m"] > 3 * g["deviation_from_release_side_demos_m"]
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


def test_run_writes_the_report_section(trained, tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    report = Report(tmp_path)
    lines = []
    numbers = isw.run(SMALL, report=report, progress=lines.append, training=trained)
    report.write()
    b = numbers["batch"]
    assert b["runs"] == 1 and not b["job_errors"] and b["grasped"] == 1
    assert numbers["loo"]["chosen_n_basis"] == 10
    assert numbers["scenarios"]["no_push"]["grasped"]
    ql = numbers["query_loop_us"]
    assert ql["per_sample"]["n"] >= 1 and ql["per_sample"]["median"] > 0
    assert numbers["real_time_factor"]["wall"]["median"] > 0
    text = (tmp_path / "report.md").read_text()
    assert "## 3.3 Switching between two movement primitives" in text
    assert "Differences from the paper" in text and "Randomized pushes" in text
    for name in ("fig14_iiwa_demonstrations", "fig15_iiwa_scenarios_3d", "fig_iiwa_random_pushes"):
        assert (tmp_path / "figures" / f"{name}.png").is_file()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["results"]["3.3"]["batch"]["runs"] == 1
    # The training was reused, the closed loop ran.
    assert not any(line.startswith("[3.3] demonstrations") for line in lines)
    assert any(line.startswith("[3.3] closed loop") for line in lines)
    with pytest.raises(ValueError, match="another config"):
        isw.run(dataclasses.replace(SMALL, seed=1), training=trained)


# ------------------------------------------------------------------ configuration and CLI


def test_config_yaml_and_validation(tmp_path):
    assert isw.load_config() == isw.IiwaSwitchingConfig()
    full = isw.load_config(full=True)
    assert full == isw.IiwaSwitchingConfig.full() and full.batch_runs >= 50
    assert full.grid_shape == [4, 6, 3]  # the paper's 144 demonstrations in both sizes
    bad = tmp_path / "bad.yaml"
    bad.write_text("batch_runz: 3\n")
    with pytest.raises(RuntimeError, match="batch_runz"):
        isw.load_config(bad)
    with pytest.raises(ValueError, match="scenarios"):
        dataclasses.replace(SMALL, scenarios=["sideways"]).validate()
    with pytest.raises(ValueError, match="grid_shape"):
        dataclasses.replace(SMALL, grid_shape=[2, 4]).validate()


def test_cli_flags_select_scenarios():
    spec = importlib.util.spec_from_file_location("iiwa_switching_cli",
                                                  REPO / "scenarios" / "iiwa_switching.py")
    cli = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cli)
    args = cli.parse_args(["--cross-side", "--two-pushes", "--batch", "3", "--no-baseline"])
    assert [n for n in cli.SCENARIO_FLAGS if getattr(args, n)] == ["cross_side", "two_pushes"]
    assert args.batch == 3 and args.no_baseline and not args.full
    assert set(cli.SCENARIO_FLAGS) == set(isw.SCENARIOS)
