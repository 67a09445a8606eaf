"""Leave-one-out cross-validation (Eqs. 17-18) and the choice of N."""

import numpy as np
import pytest

import drake_dmp as dd


def test_closed_form_loo_equals_explicit_refits(grid_db):
    fast = dd.leave_one_out(grid_db, method="mpg", n_basis=[8, 14])
    slow = dd.leave_one_out(grid_db, method="mpg", n_basis=[8, 14], refit=True)
    # The exact identity (same standardization) is tested on the GPR itself. Here each refit
    # standardizes the outputs over the remaining 26 examples, which shifts the prior mean and
    # the kernel's scale in output units a little: measured relative differences below 1e-6.
    np.testing.assert_allclose(fast.errors, slow.errors, rtol=1e-5, atol=1e-10)
    assert fast.chosen_n_basis == slow.chosen_n_basis


def test_loo_result_shapes_scores_and_cartesian_space(grid_db):
    scale = np.array([1.0, 2.0, 0.5])
    result = dd.leave_one_out(grid_db, method="mpg", n_basis=[6, 12, 18], fk=lambda y: y * scale)
    assert result.errors.shape == (3, len(grid_db))
    np.testing.assert_allclose(result.scores, result.errors.mean(axis=1))
    assert result.errors_cartesian.shape == (3, len(grid_db))
    assert not np.allclose(result.errors_cartesian, result.errors)
    assert result.chosen_n_basis in (6, 12, 18)
    # The left-out example is 3 cm from its neighbours; measured scores are 0.3-0.5 mm.
    assert np.all(result.scores < 2e-3)
    assert np.all(result.duration_errors < 0.02)
    assert "chosen N" in result.summary()


def test_rtg_loo_runs_and_is_in_the_same_range(grid_db):
    mpg = dd.leave_one_out(grid_db, method="mpg", n_basis=[12])
    rtg = dd.leave_one_out(grid_db, method="rtg", n_basis=[12])
    assert rtg.scores[0] > 0
    # A zero-order local model extrapolates poorly at the grid's faces: measured RTG/MPG ~ 10-50x.
    assert rtg.scores[0] < 100 * mpg.scores[0]


def test_choose_n_basis_takes_the_smallest_within_tolerance():
    assert dd.choose_n_basis([6, 10, 18, 27], [5.0, 1.03, 1.0, 0.99], tolerance=0.05) == 10
    assert dd.choose_n_basis([6, 10, 18, 27], [5.0, 1.03, 1.0, 0.99], tolerance=0.0) == 27
    with pytest.raises(ValueError, match="equal length"):
        dd.choose_n_basis([6, 10], [1.0])
    with pytest.raises(ValueError, match="finite"):
        dd.choose_n_basis([6, 10], [1.0, np.nan])


def test_trajectory_error_aligns_durations_by_normalized_time():
    params = dd.DmpParams(w=np.random.default_rng(0).normal(scale=50, size=(10, 2)),
                          g=[1.0, -0.5], tau=1.0, y0=[0.0, 0.0])
    t, y, _, _ = dd.rollout(params, dt=1e-4)
    own, _ = dd.trajectory_error(params, t, y, dt=1e-4)
    assert own < 1e-12
    # A DMP with twice the duration traces the same path twice as slowly: compared at equal
    # normalized times the error is only Euler's (dt = 1e-4), far below the path's 1 m size.
    slower, _ = dd.trajectory_error(params.replace(tau=2.0), t, y, dt=1e-4)
    assert slower < 1e-3
    other, _ = dd.trajectory_error(params.replace(g=[0.5, 0.0]), t, y, dt=1e-4)
    assert other > 0.1


def test_loo_rejects_bad_arguments(grid_db):
    with pytest.raises(ValueError, match="method"):
        dd.leave_one_out(grid_db, method="knn")
    with pytest.raises(ValueError, match="fk"):
        dd.leave_one_out(grid_db, select_on="cartesian")
    with pytest.raises(ValueError, match="at least 3"):
        dd.leave_one_out(grid_db.subset([0, 1]))
