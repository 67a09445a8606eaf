"""drake_dmp.evaluation: the evaluation of a generalizer over queries, against hand-computed values."""

import time

import numpy as np
import pytest

from drake_dmp import evaluation as ev
from drake_dmp.database import Example, TrajectoryDatabase
from drake_dmp.dmp import fit_dmp
from drake_dmp.gpr import GprHyperparams
from drake_dmp.minjerk import minimum_jerk
from drake_dmp.mpg import MPG


class _ShiftedGoal:
    """A model whose goal is the query shifted by (3, 0, 4) mm and whose tau is 1 + q_x."""

    dof = 3

    def query_vector(self, q):
        q = np.asarray(q, dtype=float)
        return np.concatenate([[1.0 + q[0]], q + [0.003, 0.0, 0.004], np.zeros(3), np.zeros(6)])


def _reach(start, goal, duration=1.0, dt=0.01):
    t = np.arange(int(round(duration / dt)) + 1) * dt
    return t, minimum_jerk(np.asarray(start, float), np.asarray(goal, float), duration=t[-1], t=t)[0]


@pytest.fixture(scope="module")
def mpg():
    """A small MPG whose 3 DOF are the Cartesian query itself (so fk is the identity)."""
    queries = [np.array([x, y, 0.1]) for x in (0.0, 0.1) for y in (0.0, 0.1)]
    db = TrajectoryDatabase([Example(query=q, t=t, y=y) for q in queries for t, y in [_reach(np.zeros(3), q)]])
    hp = GprHyperparams(length_scales=np.full(3, 0.1), sigma_f=1.0, sigma_n=1e-3)
    return MPG.fit(db, n_basis=6, hyperparams=hp)


def test_goal_errors_of_a_model_and_of_an_mpg(mpg):
    Q = np.array([[0.0, 0.0, 0.0], [0.2, 0.1, 0.3]])
    g = ev.goal_errors(model=_ShiftedGoal(), queries=Q, fk=lambda y: y)
    np.testing.assert_allclose(g.errors, [0.005, 0.005], rtol=1e-12)  # 3-4-5 mm
    np.testing.assert_allclose(g.tau, [1.0, 1.2])
    assert g.std is None
    # The batched MPG prediction: the goal of each single query, and the GPR's predictive std.
    Q = np.array([[0.05, 0.05, 0.1], [0.0, 0.1, 0.1], [0.3, 0.3, 0.1]])
    g = ev.goal_errors(model=mpg, queries=Q, fk=lambda y: y, with_std=True)
    expected = [np.linalg.norm(mpg.query(q).g - q) for q in Q]
    np.testing.assert_allclose(g.errors, expected, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(g.std, [np.sqrt(mpg.normalized_variance(q)) for q in Q], rtol=1e-9)
    assert g.errors[1] < 1e-3 < g.errors[2]  # at a training query vs far outside
    with pytest.raises(ValueError, match="with_std needs an MPG"):
        ev.goal_errors(model=_ShiftedGoal(), queries=Q, fk=lambda y: y, with_std=True)
    with pytest.raises(ValueError, match="fk gave points of shape"):
        ev.goal_errors(model=_ShiftedGoal(), queries=Q, fk=lambda y: y[:, :2])
    with pytest.raises(ValueError, match="queries"):
        ev.goal_errors(model=_ShiftedGoal(), queries=[0.0, 0.0, 0.0], fk=lambda y: y)


def test_error_statistics():
    stats = ev.error_statistics([0.001, 0.002, 0.003, 0.010], scale=1e3, suffix="_mm", percentiles=(50, 100),
                                below=0.0025)
    assert stats == pytest.approx({"mean_mm": 4.0, "median_mm": 2.5, "max_mm": 10.0, "p50_mm": 2.5, "p100_mm": 10.0,
                                   "fraction_below": 0.5})
    with pytest.raises(ValueError, match="no errors"):
        ev.error_statistics([])
    with pytest.raises(ValueError, match="percentiles"):
        ev.error_statistics([1.0], percentiles=(101,))


def test_lattice_classes_and_distance_outside():
    points = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.5, 0.5], [1.0, 2.0, 3.0]])
    assert ev.lattice_class(points, origin=np.zeros(3), spacing=1.0).tolist() == [3, 2, 1, 0, 3]
    assert ev.mean_by_lattice_class(points, [1.0, 2.0, 3.0, 4.0, 5.0], origin=np.zeros(3), spacing=1.0) == {
        0: 4.0, 1: 3.0, 2: 2.0, 3: 3.0}
    box = dict(lo=np.zeros(3), hi=np.ones(3))
    np.testing.assert_allclose(ev.distance_outside_box([[2.0, 0.5, 0.5], [2.0, 2.0, 0.5], [0.5, 0.5, 0.5]], **box),
                               [1.0, np.sqrt(2.0), 0.0])
    assert ev.distance_outside_box([-3.0, 0.5, 5.0], **box) == pytest.approx(5.0)  # one point: (3, 0, 4)
    with pytest.raises(ValueError, match="spacing"):
        ev.lattice_class(points, origin=np.zeros(3), spacing=0.0)


def test_errors_by_distance():
    bins = ev.errors_by_distance(distances=[0.0, 0.0, 0.005, 0.015, 0.016], errors=[1.0, 3.0, 5.0, 7.0, 9.0],
                                 std=[0.1, 0.1, 0.2, 0.3, 0.5], width=0.01, max_distance=0.03)
    assert [(b["from"], b["to"], b["n"]) for b in bins] == [(0.0, 0.0, 2), (0.0, 0.01, 1), (0.01, 0.02, 2)]
    assert [b["mean"] for b in bins] == [2.0, 5.0, 8.0] and [b["max"] for b in bins] == [3.0, 5.0, 9.0]
    assert [b["mean_std"] for b in bins] == pytest.approx([0.1, 0.2, 0.4])  # the empty 2-3 cm bin is left out
    assert "mean_std" not in ev.errors_by_distance(distances=[0.0], errors=[1.0], width=0.01, max_distance=0.01)[0]
    with pytest.raises(ValueError, match="errors"):
        ev.errors_by_distance(distances=[0.0, 0.1], errors=[1.0], width=0.01, max_distance=0.1)


def test_trajectory_errors_vs_n():
    t, y = _reach([0.0], [0.2])
    lines = []
    out = ev.trajectory_errors_vs_n(
        n_basis=[4, 12], references=[(np.array([0.2]), t, y)], dt=0.01, fk=lambda x: x,
        generalizers={"fit": lambda n, q: fit_dmp(t, y, n_basis=n),
                      "far": lambda n, q: fit_dmp(t, y, n_basis=n).replace(g=np.array([0.21]), tau=1.5)},
        progress=lambda n, means, seconds: lines.append((n, sorted(means))))
    fit, far = out["fit"], out["far"]
    assert fit.n_basis == (4, 12) and fit.joint.shape == (2, 1)
    np.testing.assert_allclose(fit.cartesian, fit.joint)  # fk is the identity of the one DOF
    np.testing.assert_allclose(fit.goal, 0.0, atol=1e-12)  # fit_dmp keeps the demonstrated goal and tau
    np.testing.assert_allclose(fit.tau, 0.0, atol=1e-12)
    np.testing.assert_allclose(far.goal, 0.01, rtol=1e-9)
    np.testing.assert_allclose(far.tau, 0.5, rtol=1e-12)
    assert fit.joint[1, 0] < fit.joint[0, 0] < far.joint[1, 0]  # more basis functions fit better
    assert lines == [(4, ["far", "fit"]), (12, ["far", "fit"])]
    no_fk = ev.trajectory_errors_vs_n(n_basis=[4], references=[(np.array([0.2]), t, y)], dt=0.01,
                                      generalizers={"fit": lambda n, q: fit_dmp(t, y, n_basis=n)})
    assert no_fk["fit"].cartesian is None and no_fk["fit"].goal is None
    with pytest.raises(ValueError, match="not a DmpParams"):
        ev.trajectory_errors_vs_n(n_basis=[4], references=[(np.array([0.2]), t, y)], dt=0.01,
                                  generalizers={"bad": lambda n, q: None})


def test_stable_from_flat_and_increasing():
    ns = [6, 10, 14, 18, 27]
    assert ev.stable_from(ns, [3.0, 1.2, 1.05, 1.0, 1.02], tolerance=0.1) == 14
    assert ev.stable_from(ns, [3.0, 1.0, 1.2, 1.05, 1.02], tolerance=0.1) == 18
    assert ev.stable_from(ns, [1.0, 1.0, 1.0, 1.0, 2.0], tolerance=0.1) is None
    with pytest.raises(ValueError, match="errors"):
        ev.stable_from(ns, [1.0, 2.0], tolerance=0.1)
    assert ev.is_flat([2.24, 2.25, 2.246]) and not ev.is_flat([1.0, 1.2]) and ev.is_flat([1.0, 1.2], tolerance=0.2)
    assert ev.is_increasing([1, 2, 3]) and not ev.is_increasing([1, 3, 2]) and not ev.is_increasing([1])


def test_query_timing():
    calls = []
    seconds = ev.median_query_time(query=lambda q: (calls.append(q), time.sleep(0.002)), queries=[1, 2], repeats=5)
    assert calls == [1, 2, 1, 2, 1, 2, 1]  # 2 warm-up calls (3 asked, 2 queries), then 5 cycling
    assert 0.002 <= seconds < 0.5
    count = []
    assert ev.median_call_time(call=lambda: count.append(1), repeats=3, warmup=2) >= 0.0 and len(count) == 5
    times = ev.query_times_vs_n(n_basis=[2, 3], queriers={"a": lambda n: (lambda q: q * n)}, queries=[1.0],
                                repeats={"a": 2})
    assert list(times) == ["a"] and len(times["a"]) == 2
    with pytest.raises(ValueError, match="no repeats for"):
        ev.query_times_vs_n(n_basis=[2], queriers={"a": lambda n: abs}, queries=[1.0], repeats={})
    with pytest.raises(ValueError, match="repeats"):
        ev.median_query_time(query=abs, queries=[1.0], repeats=0)


def test_goal_only_baseline_and_spread():
    (t, y1), (_, y2) = _reach([0.0], [0.1]), _reach([0.0], [0.3], duration=1.0)
    dmps = [fit_dmp(t, y1, n_basis=5), fit_dmp(t, y2, n_basis=5)]
    out = ev.goal_only_baseline(train_queries=[[0.1], [0.3]], train_params=dmps, query=[0.25], goal=np.array([0.5]))
    np.testing.assert_array_equal(out.w, dmps[1].w)  # the nearest example's weights and duration
    assert out.tau == dmps[1].tau and out.g.tolist() == [0.5]
    with pytest.raises(ValueError, match="train_params"):
        ev.goal_only_baseline(train_queries=[[0.1]], train_params=dmps, query=[0.25], goal=np.array([0.5]))
    points = np.array([[0.0, 0, 0], [1, 1, 1], [0.1, 0, 0], [0.9, 1, 1]])
    assert ev.farthest_point_subset(points, k=2) == [0, 1]
    assert sorted(ev.farthest_point_subset(points, k=10)) == [0, 1, 2, 3]


def test_execution_errors():
    p = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.02, 0.0, 0.0]])
    e = ev.execution_errors(query=[0.02, 0.0, 0.003], q=np.zeros((3, 2)), q_desired=[[0, 0], [0.1, 0], [0, -0.2]],
                            p=p, p_desired=p + [0, 0.001, 0], p_goal=[0.02, 0.004, 0.0], p_true=p + [0, 0, 0.002])
    np.testing.assert_allclose(e["joint_max_abs_error_rad"], [0.1, 0.2])
    np.testing.assert_allclose(e["joint_rms_error_rad"], [np.sqrt(0.01 / 3), np.sqrt(0.04 / 3)])
    expected = {"hand_tracking_max_mm": 1.0, "hand_tracking_rms_mm": 1.0, "final_error_vs_query_mm": 3.0,
                "final_error_vs_dmp_final_mm": 1.0, "final_error_vs_goal_mm": 4.0, "dmp_final_vs_goal_mm": 3.0,
                "goal_error_mm": 5.0, "final_joint_error_vs_dmp_rad": 0.2, "path_error_vs_true_max_mm": 2.0,
                "path_error_vs_true_rms_mm": 2.0, "desired_path_error_vs_true_max_mm": np.sqrt(5.0)}
    assert {k: e[k] for k in expected} == pytest.approx(expected)
    with pytest.raises(ValueError, match="must match"):
        ev.execution_errors(query=[0.0, 0.0, 0.0], q=np.zeros((3, 2)), q_desired=np.zeros((2, 2)), p=p, p_desired=p,
                            p_goal=[0.0, 0.0, 0.0], p_true=p)
